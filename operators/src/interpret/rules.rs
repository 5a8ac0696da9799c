//! The `rules` interpreter: English collision descriptions to z, offline and deterministic.
//!
//! The text is split into sentences; each sentence is about its first-named actor (the ego —
//! "the ego", "V1", "Vehicle 1", "our car" — or another vehicle — "a car", "V2", "another
//! truck", "it" for the last one named). From each sentence it reads speeds (m/s, km/h, mph or
//! words like "slowly"), distances, relative positions (front, behind, left, right, left-front,
//! …), headings (same direction, oncoming, crossing from the left or right, compass headings of
//! crash reports), actions, the road (intersection or open road, lane counts) and the impact:
//! which vehicle strikes the ego, where, and roughly when.
//!
//! As in LCTGen, z describes the first frame, seconds before the impact: a striker "coming from
//! the right" starts front-right, heading to the ego's left; unless the text gives a distance,
//! it is where its speed puts it at the impact time. Phrases it cannot use are reported; it
//! never invents an agent.

use super::{ImpactSide, InterpretError, Interpretation, Interpreter};
use crate::z::{Action, AgentVector, Bins, Direction, MapVector, Quadrant, Z};

mod lexicon;
use lexicon::{
    IMPACT_VERBS, actions_in, compass, contains_any, four, mentions_impact, patterns, sentences, word_number,
};

/// Seconds from the first frame to the impact when the text does not say.
pub const DEFAULT_IMPACT_TIME_S: f64 = 3.0;
/// Speed of a vehicle "driving normally" when the text gives none, m/s.
pub const DEFAULT_SPEED_MPS: f64 = 10.0;

/// Lateral intent of a position ("directly ahead" vs "ahead on the left").
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Side {
    Left,
    Centre,
    Right,
}

#[derive(Debug, Clone, Default)]
struct Actor {
    speed_mps: Option<f64>,
    distance_m: Option<f64>,
    /// Ahead (+1) or behind (−1).
    longitudinal: Option<f64>,
    side: Option<Side>,
    direction: Option<Direction>,
    /// Compass heading of crash-report style text (radians, east = 0, north = π/2).
    compass: Option<f64>,
    actions: Vec<Action>,
    strikes: bool,
}

/// The rules interpreter.
#[derive(Debug, Clone, Default)]
pub struct Rules;

impl Interpreter for Rules {
    fn name(&self) -> &'static str {
        "rules"
    }

    fn interpret(&self, prompt: &str) -> Result<Interpretation, InterpretError> {
        interpret(prompt)
    }
}

pub fn interpret(prompt: &str) -> Result<Interpretation, InterpretError> {
    let p = patterns();
    let text = prompt.to_lowercase();
    let mut used: Vec<String> = Vec::new();
    let mut unused: Vec<String> = Vec::new();
    let mut ego = Actor::default();
    let mut others: Vec<Actor> = Vec::new();
    let mut numbered: Vec<(usize, usize)> = Vec::new(); // (vehicle number, index in others)
    let mut impact_side: Option<ImpactSide> = None;
    let mut impact_time: Option<f64> = None;
    let mut intersection = false;
    let mut lanes: Option<(i32, bool)> = None; // (count, per direction)
    let mut one_way = false;
    let mut ego_lane: Option<&'static str> = None;

    for sentence in sentences(&text) {
        let before = used.len();
        let s = sentence.as_str();
        // Which actor is the sentence about: the first one named.
        let ego_at = p.ego.find(s).map(|m| m.start());
        // The ego's own name ("the ego vehicle") is not another vehicle.
        let vehicle_match = p.vehicle.find_iter(s).find(|m| !m.as_str().contains("ego"));
        let subject_is_ego = match (ego_at, vehicle_match.map(|m| m.start())) {
            (Some(e), Some(v)) => e < v,
            (Some(_), None) => true,
            _ => false,
        };
        let mut subject: Option<usize> = None; // index into others
        if !subject_is_ego && let Some(m) = vehicle_match {
            let name = m.as_str();
            used.push(name.to_string());
            subject = if let Some(c) = p.numbered.captures(name) {
                let n: usize = c[1].parse().unwrap_or(2);
                match numbered.iter().find(|(k, _)| *k == n) {
                    Some((_, i)) => Some(*i),
                    None => {
                        others.push(Actor::default());
                        numbered.push((n, others.len() - 1));
                        Some(others.len() - 1)
                    }
                }
            } else if name.starts_with("the ") || name == "it" {
                if others.is_empty() {
                    others.push(Actor::default());
                }
                Some(others.len() - 1)
            } else {
                others.push(Actor::default());
                Some(others.len() - 1)
            };
        }
        // Road context, wherever it is said.
        if let Some(w) = contains_any(s, &["intersection", "junction", "crossroads", "crossing street", "cross street"])
        {
            intersection = true;
            used.push(w);
        }
        if let Some(w) = contains_any(s, &["open road", "highway", "freeway", "straight road", "motorway"]) {
            used.push(w);
        }
        if let Some(c) = p.lanes.captures(s) {
            let per_direction =
                s.contains("each direction") || s.contains("per direction") || s.contains("in each way");
            if let Some(n) = word_number(&c[1]) {
                lanes = Some((n, per_direction));
                used.push(c[0].to_string());
            }
        }
        if let Some(w) = contains_any(s, &["one-way", "one way"]) {
            one_way = true;
            used.push(w);
        }
        for (w, lane) in [
            ("left lane", "left"),
            ("leftmost lane", "left"),
            ("right lane", "right"),
            ("rightmost lane", "right"),
            ("middle lane", "middle"),
            ("center lane", "middle"),
        ] {
            if subject_is_ego && s.contains(w) {
                ego_lane = Some(lane);
                used.push(w.to_string());
            }
        }

        let actor: &mut Actor = if subject_is_ego {
            &mut ego
        } else if let Some(i) = subject {
            &mut others[i]
        } else {
            if !sentence.trim().is_empty() && used.len() == before {
                unused.push(sentence.clone());
            }
            continue;
        };
        // Speeds first, so their numbers are not read as distances.
        let mut rest = s.to_string();
        if let Some(c) = p.speed.captures(s) {
            let v: f64 = c[1].parse().unwrap_or(0.0);
            let mps = match &c[2] {
                u if u.starts_with("km") || u == "kph" => v / 3.6,
                u if u.starts_with("mph") || u.starts_with("miles") => v * 0.447_04,
                _ => v,
            };
            actor.speed_mps = Some(mps);
            used.push(c[0].to_string());
            rest = rest.replace(&c[0], " ");
        } else if let Some(w) = contains_any(s, &["very fast", "speeding", "high speed", "at speed"]) {
            actor.speed_mps = Some(18.0);
            used.push(w);
        } else if let Some(w) = contains_any(s, &["fast", "quickly", "rapidly"]) {
            actor.speed_mps = Some(14.0);
            used.push(w);
        } else if let Some(w) = contains_any(s, &["moderate speed", "normal speed"]) {
            actor.speed_mps = Some(8.0);
            used.push(w);
        } else if let Some(w) = contains_any(s, &["slowly", "slow speed", "crawling", "slow"]) {
            actor.speed_mps = Some(3.0);
            used.push(w);
        } else if let Some(w) = contains_any(s, &["stationary", "stopped", "standing still", "parked", "at rest"]) {
            actor.speed_mps = Some(0.0);
            used.push(w);
        }
        if let Some(c) = p.time.captures(&rest) {
            if mentions_impact(s) {
                impact_time = c[1].parse().ok();
                used.push(c[0].to_string());
            }
            rest = rest.replace(&c[0], " ");
        }
        if let Some(c) = p.distance.captures(&rest) {
            let v: f64 = c[1].parse().unwrap_or(0.0);
            actor.distance_m = Some(if c[2].starts_with('f') { v * 0.3048 } else { v });
            used.push(c[0].to_string());
        }
        // Relative position (longest phrases first).
        let positions: [(&[&str], f64, Side); 8] = [
            (
                &[
                    "front-left",
                    "left-front",
                    "front left",
                    "left front",
                    "ahead on the left",
                    "ahead to the left",
                    "ahead and to the left",
                ],
                1.0,
                Side::Left,
            ),
            (
                &[
                    "front-right",
                    "right-front",
                    "front right",
                    "right front",
                    "ahead on the right",
                    "ahead to the right",
                    "ahead and to the right",
                ],
                1.0,
                Side::Right,
            ),
            (
                &[
                    "rear-left",
                    "left-rear",
                    "rear left",
                    "left rear",
                    "behind on the left",
                    "behind to the left",
                    "back left",
                ],
                -1.0,
                Side::Left,
            ),
            (
                &[
                    "rear-right",
                    "right-rear",
                    "rear right",
                    "right rear",
                    "behind on the right",
                    "behind to the right",
                    "back right",
                ],
                -1.0,
                Side::Right,
            ),
            (&["from the left", "coming from the left", "approaching from the left"], 1.0, Side::Left),
            (&["from the right", "coming from the right", "approaching from the right"], 1.0, Side::Right),
            (&["ahead", "in front", "directly in front", "leading"], 1.0, Side::Centre),
            (&["behind", "following", "from behind", "from the rear"], -1.0, Side::Centre),
        ];
        // Where a vehicle moves to is not where it is: "changes lanes to the left" says nothing
        // of its position.
        let mut position_text = s.to_string();
        for motion in ["lanes to the", "lane to the", "change to the", "moves to the", "merges to the"] {
            for side in ["left", "right"] {
                position_text = position_text.replace(&format!("{motion} {side}"), " ");
            }
        }
        let s_position = position_text.as_str();
        if !subject_is_ego {
            for (phrases, lon, side) in positions {
                if let Some(w) = contains_any(s_position, phrases) {
                    if actor.longitudinal.is_none() {
                        actor.longitudinal = Some(lon);
                        actor.side = Some(side);
                    }
                    used.push(w);
                    break;
                }
            }
            if actor.side.is_none() || actor.side == Some(Side::Centre) {
                if let Some(w) = contains_any(
                    s_position,
                    &["on the left", "to the left", "left lane", "left of the ego", "alongside on the left"],
                ) {
                    actor.side = Some(Side::Left);
                    actor.longitudinal.get_or_insert(0.0);
                    used.push(w);
                } else if let Some(w) = contains_any(
                    s_position,
                    &["on the right", "to the right", "right lane", "right of the ego", "alongside on the right"],
                ) {
                    actor.side = Some(Side::Right);
                    actor.longitudinal.get_or_insert(0.0);
                    used.push(w);
                }
            }
            // Heading relative to the ego.
            if let Some(w) = contains_any(
                s,
                &[
                    "oncoming",
                    "opposite direction",
                    "head-on",
                    "towards the ego",
                    "toward the ego",
                    "wrong way",
                    "wrong-way",
                ],
            ) {
                actor.direction = Some(Direction::Opposite);
                used.push(w);
            } else if let Some(w) =
                contains_any(s, &["crossing from the left", "crosses from the left", "from the left"])
            {
                if intersection || s.contains("cross") {
                    actor.direction = Some(Direction::PerpendicularDown);
                    used.push(w);
                }
            } else if let Some(w) =
                contains_any(s, &["crossing from the right", "crosses from the right", "from the right"])
            {
                if intersection || s.contains("cross") {
                    actor.direction = Some(Direction::PerpendicularUp);
                    used.push(w);
                }
            } else if let Some(w) = contains_any(s, &["same direction", "same lane", "in the same way"]) {
                actor.direction = Some(Direction::Same);
                used.push(w);
            }
        }
        if let Some((a, w)) = compass(s) {
            actor.compass = Some(a);
            used.push(w);
        }
        let actions = actions_in(s, &mut used);
        actor.actions.extend(actions);
        // The impact.
        // "veers into the ego's lane" is a lane change, not a collision.
        let strikes_the_ego = |v: &str| {
            s.match_indices(v).any(|(at, _)| {
                let rest = &s[at + v.len()..];
                !v.ends_with("the ego") || !(rest.starts_with("'s lane") || rest.starts_with("'s path"))
            })
        };
        if let Some(v) = IMPACT_VERBS.iter().copied().find(|v| strikes_the_ego(v)).map(str::to_string) {
            used.push(v.clone());
            let after = &s[s.find(&v).unwrap_or(0)..];
            let side = if v == "rear-ends" {
                Some(ImpactSide::Rear)
            } else if let Some(w) =
                contains_any(after, &["left side", "left front", "left rear", "driver side", "driver's side", "left"])
            {
                used.push(w);
                Some(ImpactSide::Left)
            } else if let Some(w) = contains_any(
                after,
                &["right side", "right front", "right rear", "passenger side", "passenger's side", "right"],
            ) {
                used.push(w);
                Some(ImpactSide::Right)
            } else if let Some(w) = contains_any(after, &["rear", "back", "from behind", "tail"]) {
                used.push(w);
                Some(ImpactSide::Rear)
            } else if let Some(w) = contains_any(after, &["front", "head-on", "nose"]) {
                used.push(w);
                Some(ImpactSide::Front)
            } else {
                None
            };
            if subject_is_ego {
                // "The ego hits V2": the other vehicle named after the verb is struck by the ego.
                if let Some(m) = p.vehicle.find_iter(after).find(|m| !m.as_str().contains("ego")) {
                    used.push(m.as_str().to_string());
                    if others.is_empty() {
                        others.push(Actor::default());
                    }
                    let i = others.len() - 1;
                    others[i].strikes = true;
                    impact_side = impact_side.or(Some(ImpactSide::Front));
                }
            } else {
                actor.strikes = true;
                impact_side = impact_side.or(side);
            }
        }
        if used.len() == before {
            unused.push(sentence.clone());
        }
    }
    for w in ["pedestrian", "cyclist", "bicycle", "traffic light", "red light", "rain", "snow", "fog", "night", "wet"] {
        if text.contains(w) {
            unused.push(w.to_string());
        }
    }
    if others.is_empty() {
        return Err(InterpretError::NoOtherVehicle);
    }
    // The striker is V2: move it to the front of the other agents.
    let striker = others.iter().position(|a| a.strikes).unwrap_or(0);
    let striker_actor = others.remove(striker);
    others.insert(0, striker_actor);

    let time = impact_time.unwrap_or(DEFAULT_IMPACT_TIME_S);
    let ego_speed = ego.speed_mps.unwrap_or(DEFAULT_SPEED_MPS);
    let bins = Bins::TEXT;
    let ego_actions = four(&ego.actions, if ego_speed == 0.0 { Action::Stop } else { Action::KeepSpeed });
    let mut agents = vec![AgentVector {
        quadrant: None,
        distance_bin: 0,
        direction: Direction::Same,
        speed_bin: bins.speed_bin(ego_speed),
        actions: ego_actions,
    }];
    let mut explanation = vec![format!(
        "V1 (ego): {:.1} m/s, {}",
        ego_speed,
        ego_actions.iter().flatten().map(|a| a.name()).collect::<Vec<_>>().join(", ")
    )];

    for (k, a) in others.iter().enumerate() {
        let speed = a.speed_mps.unwrap_or(DEFAULT_SPEED_MPS);
        // Heading: stated, from compass headings (relative to the ego's), or from the position.
        let direction = a.direction.or_else(|| {
            let (ego_h, h) = (ego.compass?, a.compass?);
            let rel = crate::geom::wrap_angle(h - ego_h).to_degrees();
            Some(if rel.abs() < 45.0 {
                Direction::Same
            } else if rel.abs() > 135.0 {
                Direction::Opposite
            } else if rel > 0.0 {
                Direction::PerpendicularUp
            } else {
                Direction::PerpendicularDown
            })
        });
        let direction = direction.unwrap_or(match (a.side, intersection, a.longitudinal) {
            (Some(Side::Left), true, Some(l)) if l > 0.0 => Direction::PerpendicularDown,
            (Some(Side::Right), true, Some(l)) if l > 0.0 => Direction::PerpendicularUp,
            _ => Direction::Same,
        });
        // Where it starts: its stated place, or where it must be to reach the impact point.
        let side = a.side.unwrap_or(match direction {
            Direction::PerpendicularDown => Side::Left,
            Direction::PerpendicularUp => Side::Right,
            Direction::Opposite => Side::Left,
            Direction::Same => Side::Centre,
        });
        let longitudinal = a.longitudinal.unwrap_or(match (a.strikes.then_some(impact_side).flatten(), direction) {
            (Some(ImpactSide::Rear), _) => -1.0,
            (_, Direction::Same) if speed > ego_speed && a.strikes => -1.0,
            _ => 1.0,
        });
        let implied = |lon: f64| match direction {
            Direction::Opposite => (ego_speed + speed) * time,
            Direction::Same if lon < 0.0 => ((speed - ego_speed) * time).max(5.0),
            Direction::Same => ((ego_speed - speed) * time).max(5.0),
            _ => (ego_speed * time).hypot(speed * time),
        };
        let distance = a.distance_m.unwrap_or_else(|| if a.strikes || k == 0 { implied(longitudinal) } else { 15.0 });
        // LCTGen's quadrant rule: x > 0 is front, y > 0 left; zero falls to back / right.
        let quadrant = match (longitudinal > 0.0, side == Side::Left) {
            (true, true) => Quadrant::FrontLeft,
            (true, false) => Quadrant::FrontRight,
            (false, true) => Quadrant::BackLeft,
            (false, false) => Quadrant::BackRight,
        };
        let default_action = if speed == 0.0 { Action::Stop } else { Action::KeepSpeed };
        let actions = four(&a.actions, default_action);
        agents.push(AgentVector {
            quadrant: Some(quadrant),
            distance_bin: bins.distance_bin(distance),
            direction,
            speed_bin: bins.speed_bin(speed),
            actions,
        });
        explanation.push(format!(
            "V{} ({}): {:?} of the ego, {:.0} m away, heading {:?}, {:.1} m/s, {}",
            k + 2,
            if k == 0 && a.strikes { "striker" } else { "other vehicle" },
            quadrant,
            distance,
            direction,
            speed,
            actions.iter().flatten().map(|x| x.name()).collect::<Vec<_>>().join(", ")
        ));
    }
    let (same, opposite) = match (lanes, one_way) {
        (Some((n, _)), true) => (n, 0),
        (Some((n, true)), false) => (n, n),
        (Some((n, false)), false) => (((n + 1) / 2).max(1), n / 2),
        (None, true) => (1, 0),
        (None, false) => (1, 1),
    };
    let ego_lane_stated = ego_lane.is_some();
    let mut ego_lane = match ego_lane {
        Some("left") => same,
        Some("middle") => (same + 1) / 2,
        _ => 1,
    };
    // A striker beside the ego in the same direction drives in the lane next to it, so the map
    // must have that lane: the default ego lane, the rightmost, has none on its right. A lane
    // the text gives the ego is kept.
    let mut same = same;
    let striker_vector = agents.get(1).filter(|_| others.first().is_some_and(|a| a.strikes));
    if let Some(v2) = striker_vector.filter(|v| v.direction == Direction::Same && !ego_lane_stated) {
        let on_the_right = match impact_side {
            Some(ImpactSide::Right) => Some(true),
            Some(ImpactSide::Left) => Some(false),
            Some(ImpactSide::Front) => v2.quadrant.map(|q| matches!(q, Quadrant::FrontRight | Quadrant::BackRight)),
            _ => None,
        };
        match on_the_right {
            Some(true) => {
                same = same.max(2);
                ego_lane = ego_lane.max(2);
            }
            Some(false) if same >= 2 => ego_lane = ego_lane.min(same - 1),
            _ => {}
        }
    }
    let (perpendicular, intersection_bin) = if intersection {
        // LCTGen's rule for crashes at intersections: the ego reaches it at the impact.
        (same.max(1), bins.distance_bin(ego_speed * time).min(14))
    } else {
        (0, -1)
    };
    let map = MapVector {
        same_direction_lanes: same,
        opposite_direction_lanes: opposite,
        perpendicular_up_lanes: perpendicular,
        perpendicular_down_lanes: perpendicular,
        intersection_distance_bin: intersection_bin,
        ego_lane,
    };
    explanation.push(format!(
        "Map: {same} lane(s) the ego's way, {opposite} the other way, {}",
        if intersection {
            format!("an intersection about {:.0} m ahead", ego_speed * time)
        } else {
            "open road".to_string()
        }
    ));
    let z = Z { agents, map, bins };
    z.validate().map_err(|e| InterpretError::Invalid(e.to_string()))?;
    let striker_row = others.first().filter(|a| a.strikes).map(|_| 1);
    used.sort();
    used.dedup();
    let summary = match (striker_row, impact_side) {
        (Some(_), Some(side)) => format!(
            "V2 strikes the ego's {} after about {time:.0} s{}",
            side.name(),
            if intersection { " at an intersection" } else { " on open road" }
        ),
        (Some(_), None) => format!("V2 strikes the ego after about {time:.0} s"),
        _ => "A scene with the ego and other vehicles".to_string(),
    };
    Ok(Interpretation {
        z,
        summary,
        explanation,
        striker: striker_row,
        impact_side,
        impact_time_s: Some(time),
        used,
        unused,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn z(prompt: &str) -> Interpretation {
        interpret(prompt).unwrap_or_else(|e| panic!("{prompt}: {e}"))
    }

    #[test]
    fn a_striker_from_the_right_starts_front_right_heading_left() {
        let i = z(
            "The ego drives straight at 10 m/s towards an intersection. A car coming from the right at 36 km/h strikes the ego's right side after about 3 seconds.",
        );
        let v2 = i.z.agents[1];
        assert_eq!(v2.quadrant, Some(Quadrant::FrontRight));
        assert_eq!(v2.direction, Direction::PerpendicularUp);
        assert_eq!(v2.speed_bin, 4, "36 km/h = 10 m/s");
        assert_eq!(i.striker, Some(1));
        assert_eq!(i.impact_side, Some(ImpactSide::Right));
        assert!(i.z.map.has_intersection());
        // 3 s at 10 m/s each: √(30² + 30²) ≈ 42 m → bin 8.
        assert_eq!(v2.distance_bin, 8);
    }

    #[test]
    fn every_direction_and_side() {
        let cases = [
            (
                "A truck crossing from the left at 12 m/s hits the ego's left side at the intersection.",
                Quadrant::FrontLeft,
                Direction::PerpendicularDown,
                ImpactSide::Left,
            ),
            (
                "An oncoming car in the opposite direction at 15 m/s crashes head-on into the ego's front.",
                Quadrant::FrontLeft,
                Direction::Opposite,
                ImpactSide::Front,
            ),
            ("A car from behind at 20 m/s rear-ends the ego.", Quadrant::BackRight, Direction::Same, ImpactSide::Rear),
            (
                "A van ahead on the right in the same direction changes lanes to the left and strikes the ego's front.",
                Quadrant::FrontRight,
                Direction::Same,
                ImpactSide::Front,
            ),
            (
                "A car on the left at 12 m/s swerves right and sideswipes the ego's left side.",
                Quadrant::BackLeft,
                Direction::Same,
                ImpactSide::Left,
            ),
            (
                "A car in the left lane at 14 m/s swerves into the ego's left side after about 3 seconds.",
                Quadrant::BackLeft,
                Direction::Same,
                ImpactSide::Left,
            ),
            (
                "A car on the right at 9 m/s veers into the ego's lane and then veers into the ego's right side.",
                Quadrant::BackRight,
                Direction::Same,
                ImpactSide::Right,
            ),
            (
                "A pickup on the right at 9 m/s clips the ego's right side.",
                Quadrant::BackRight,
                Direction::Same,
                ImpactSide::Right,
            ),
            (
                "A motorcycle in the rear-right lane accelerates and hits the ego's right side.",
                Quadrant::BackRight,
                Direction::Same,
                ImpactSide::Right,
            ),
        ];
        for (text, quadrant, direction, side) in cases {
            let i = z(&format!("The ego is driving normally at 8 m/s. {text}"));
            assert_eq!(
                (i.z.agents[1].quadrant, i.z.agents[1].direction, i.impact_side),
                (Some(quadrant), direction, Some(side)),
                "{text}"
            );
        }
    }

    #[test]
    fn a_lane_change_to_the_left_is_no_position_on_the_left() {
        let i = z(
            "The ego vehicle drives straight at 25 km/h on a six-lane road, an open road. A van on the right in the same direction at 7 m/s changes lanes to the left and sideswipes the ego's right side after about 4 seconds.",
        );
        assert_eq!(i.z.agents[1].quadrant, Some(Quadrant::BackRight));
        assert_eq!(i.z.agents[1].actions[0], Some(Action::LeftLaneChange));
        assert_eq!(i.impact_time_s, Some(4.0), "a sideswipe is an impact, and so is its time");
        assert_eq!((i.z.map.same_direction_lanes, i.z.map.opposite_direction_lanes), (3, 3));
    }

    #[test]
    fn a_striker_beside_the_ego_gets_its_lane() {
        let right = z(
            "The ego drives at 10 m/s on a two-lane road. A car on the right in the same direction at 10 m/s changes lanes to the left and sideswipes the ego's right side.",
        );
        assert_eq!((right.z.map.same_direction_lanes, right.z.map.ego_lane), (2, 2), "a lane on the ego's right");
        let left = z(
            "The ego drives at 10 m/s on a six-lane road. A car on the left in the same direction at 10 m/s changes lanes to the right and sideswipes the ego's left side.",
        );
        assert_eq!(
            (left.z.map.same_direction_lanes, left.z.map.ego_lane),
            (3, 1),
            "the rightmost lane has one on its left"
        );
        let stated = z(
            "The ego drives at 10 m/s in the right lane of a four-lane road. A car on the right in the same direction at 10 m/s sideswipes the ego's right side.",
        );
        assert_eq!(stated.z.map.ego_lane, 1, "the lane the text gives is kept");
        let rear = z("The ego drives at 10 m/s on a two-lane road. A car from behind at 16 m/s rear-ends the ego.");
        assert_eq!((rear.z.map.same_direction_lanes, rear.z.map.ego_lane), (1, 1), "no neighbour needed");
    }

    #[test]
    fn drifting_into_the_ego_lane_is_no_collision() {
        let i =
            interpret("The ego drives at 10 m/s. A car on the left at 10 m/s drifts into the ego's lane ahead of it.");
        assert_eq!(i.unwrap().striker, None, "a lane change read as a strike");
    }

    #[test]
    fn units_and_words_for_speeds() {
        for (phrase, bin) in [
            ("at 10 m/s", 4),
            ("at 36 km/h", 4),
            ("at 22.4 mph", 4),
            ("slowly", 1),
            ("fast", 5),
            ("at a very fast pace", 7),
        ] {
            let i = z(&format!("The ego drives straight {phrase}. A car behind hits the ego's rear."));
            assert_eq!(i.z.agents[0].speed_bin, bin, "{phrase}");
        }
        let stopped = z("The ego is stopped at a red light. A car from behind at 10 m/s rear-ends the ego.");
        assert_eq!(stopped.z.agents[0].speed_bin, 0);
        assert_eq!(stopped.z.agents[0].actions, [Some(Action::Stop); 4]);
        assert!(stopped.unused.iter().any(|u| u == "red light"), "{:?}", stopped.unused);
    }

    #[test]
    fn manoeuvres_lanes_and_numbered_vehicles() {
        let i = z(
            "Vehicle 1 was turning left on a four-lane road, in the left lane. Vehicle 2 was heading in the opposite direction at 30 mph. V2 struck the left side of V1 after 2 seconds.",
        );
        assert_eq!(i.z.agents[0].actions, [Some(Action::TurnLeft); 4]);
        assert_eq!(i.z.agents.len(), 2);
        assert_eq!(i.z.agents[1].direction, Direction::Opposite);
        assert_eq!((i.z.map.same_direction_lanes, i.z.map.opposite_direction_lanes, i.z.map.ego_lane), (2, 2, 2));
        assert_eq!(i.impact_time_s, Some(2.0));
        // Compass headings of crash reports give the relative direction.
        let report = z(
            "V1 was traveling northbound at 35 mph approaching the intersection. V2 was traveling westbound at 40 mph. The front of V2 struck the right side of V1.",
        );
        assert_eq!(
            report.z.agents[1].direction,
            Direction::PerpendicularUp,
            "westbound across a northbound ego: from its right, heading to its left"
        );
        assert_eq!(report.impact_side, Some(ImpactSide::Right));
    }

    #[test]
    fn no_vehicle_no_scene_and_unknown_sentences_are_reported() {
        assert_eq!(interpret("The ego drives at 10 m/s."), Err(InterpretError::NoOtherVehicle));
        let i = z("The ego drives at 10 m/s. The weather is lovely today. A car ahead brakes and the ego hits it.");
        assert!(i.unused.iter().any(|u| u.contains("weather")), "{:?}", i.unused);
        assert_eq!(i.z.agents.len(), 2, "no agent is invented");
        assert_eq!(
            interpret("A car behind rear-ends the ego at 5 m/s.").unwrap(),
            interpret("A car behind rear-ends the ego at 5 m/s.").unwrap()
        );
    }
}
