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
//! it is where its speed puts it at the impact time. On a road the text says is open, no road
//! crosses: a vehicle "from the left" comes over from the lane on that side (a cut-in), unless
//! the text says it crosses or T-bones. Phrases it cannot use are reported; it never invents an
//! agent.

use super::{ImpactSide, InterpretError, Interpretation, Interpreter};
use crate::z::{Bins, Z};

mod assemble;
mod lexicon;
mod reading;
mod words;

/// Seconds from the first frame to the impact when the text does not say.
pub const DEFAULT_IMPACT_TIME_S: f64 = 3.0;
/// Speed of a vehicle "driving normally" when the text gives none, m/s.
pub const DEFAULT_SPEED_MPS: f64 = 10.0;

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

/// Text to z in four stages: read the sentences, place the other vehicles (the striker first),
/// describe the road, and say what was read.
pub fn interpret(prompt: &str) -> Result<Interpretation, InterpretError> {
    let mut reading = reading::read(prompt);
    if reading.others.is_empty() {
        let unplaced = if reading.unused.is_empty() { vec![prompt.trim().to_string()] } else { reading.unused.clone() };
        let quoted: Vec<String> = unplaced.iter().map(|w| format!("\"{w}\"")).collect();
        return Err(InterpretError::NoOtherVehicle(quoted.join(", ")));
    }
    // The striker is V2: move it to the front of the other agents.
    let striker = reading.others.iter().position(|a| a.strikes).unwrap_or(0);
    let striker_actor = reading.others.remove(striker);
    reading.others.insert(0, striker_actor);

    let time = reading.impact_time_s.unwrap_or(DEFAULT_IMPACT_TIME_S);
    let bins = Bins::TEXT;
    let (agents, mut explanation) = assemble::agent_rows(&reading, time, bins);
    let striker_row = reading.others.first().filter(|a| a.strikes).map(|_| 1);
    let ego_speed = reading.ego.speed_mps.unwrap_or(DEFAULT_SPEED_MPS);
    let map = assemble::map_vector(&reading, striker_row.and(agents.get(1)), ego_speed * time, bins);
    explanation.push(assemble::map_explanation(&map, reading.road.intersection, ego_speed * time));
    let z = Z { agents, map, bins };
    z.validate().map_err(|e| InterpretError::Invalid(e.to_string()))?;
    let defaults = defaults_of(&reading);
    let mut used = reading.used;
    used.sort();
    used.dedup();
    Ok(Interpretation {
        summary: assemble::summary(striker_row, reading.impact_side, time, reading.road.intersection),
        z,
        explanation,
        striker: striker_row,
        impact_side: reading.impact_side,
        impact_time_s: Some(time),
        used,
        unused: reading.unused,
        defaults,
    })
}

/// The z fields the text left to defaults, so a user sees what was not read.
fn defaults_of(reading: &reading::Reading) -> Vec<String> {
    let mut out = Vec::new();
    if reading.ego.speed_mps.is_none() {
        out.push(format!("V1 speed: {DEFAULT_SPEED_MPS} m/s"));
    }
    if reading.ego.actions.is_empty() {
        out.push("V1 actions: keep speed".into());
    }
    for (k, a) in reading.others.iter().enumerate() {
        let v = k + 2;
        if a.speed_mps.is_none() {
            out.push(format!("V{v} speed: {DEFAULT_SPEED_MPS} m/s"));
        }
        if a.direction.is_none() && (a.compass.is_none() || reading.ego.compass.is_none()) {
            out.push(format!("V{v} heading: from where it is"));
        }
        if a.longitudinal.is_none() && a.side.is_none() {
            out.push(format!("V{v} place: where its heading and speed put it at the impact"));
        }
        if a.distance_m.is_none() {
            out.push(format!("V{v} distance: from speeds and the impact time"));
        }
    }
    if reading.impact_side.is_none() {
        out.push("impact side: none named".into());
    }
    if reading.impact_time_s.is_none() {
        out.push(format!("impact time: {DEFAULT_IMPACT_TIME_S} s"));
    }
    if reading.road.lanes.is_none() {
        out.push("lane counts: the region's".into());
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::z::{Action, Direction, Quadrant};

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
    fn from_the_left_on_the_open_road_comes_over_from_the_lane_on_that_side() {
        for (prompt, quadrant, change, side) in [
            (
                "A sedan from the left hits the ego's left front on the open road.",
                Quadrant::FrontLeft,
                Action::RightLaneChange,
                ImpactSide::FrontLeft,
            ),
            (
                "A van from the right hits the ego's right front on the open road.",
                Quadrant::FrontRight,
                Action::LeftLaneChange,
                ImpactSide::FrontRight,
            ),
        ] {
            let i = z(prompt);
            let v2 = i.z.agents[1];
            assert_eq!(
                (v2.quadrant, v2.direction, v2.actions[0]),
                (Some(quadrant), Direction::Same, Some(change)),
                "{prompt}"
            );
            assert_eq!(i.impact_side, Some(side), "{prompt}");
            assert!(!i.z.map.has_intersection(), "{prompt}");
        }
        // A vehicle that does not strike is in that lane, and stays there.
        let i =
            z("A truck from the left drives beside the ego. A sedan from behind rear-ends the ego on the open road.");
        let truck =
            i.z.agents
                .iter()
                .find(|a| a.quadrant == Some(Quadrant::FrontLeft) || a.quadrant == Some(Quadrant::BackLeft));
        let truck = truck.unwrap_or_else(|| panic!("no vehicle on the left: {:?}", i.explanation));
        assert_eq!(truck.direction, Direction::Same, "{:?}", i.explanation);
        assert!(!truck.actions.contains(&Some(Action::RightLaneChange)), "{:?}", i.explanation);
        // At a junction, or where the text says it crosses, it still crosses.
        for prompt in [
            "A sedan from the left hits the ego's left front at an intersection.",
            "A truck crossing from the left hits the ego's left side on the open road.",
            "A car from the left T-bones the ego on the open road.",
        ] {
            assert_eq!(z(prompt).z.agents[1].direction, Direction::PerpendicularDown, "{prompt}");
        }
    }

    #[test]
    fn descriptions_need_not_be_ascii() {
        let i = z("A car ééééééééé from the left hits the ego's left front.");
        assert_eq!(i.impact_side, Some(ImpactSide::FrontLeft));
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
        assert!(stopped.z.map.has_intersection(), "a red light stands at a junction");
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
        let refused = interpret("The ego drives at 10 m/s past a flock of geese.").unwrap_err();
        assert!(matches!(refused, InterpretError::NoOtherVehicle(_)), "{refused}");
        let i = z("The ego drives at 10 m/s. The weather is lovely today. A car ahead brakes and the ego hits it.");
        assert!(i.unused.iter().any(|u| u.contains("weather")), "{:?}", i.unused);
        assert_eq!(i.z.agents.len(), 2, "no agent is invented");
        assert_eq!(
            interpret("A car behind rear-ends the ego at 5 m/s.").unwrap(),
            interpret("A car behind rear-ends the ego at 5 m/s.").unwrap()
        );
    }
}
