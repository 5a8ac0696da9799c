//! The impact of a clause (who strikes whom, and the parts that meet), speeds said of several
//! vehicles at once, and the conclusions drawn once every sentence is read.

use super::{Actor, Hint, Mention, Reading, Side, Who};
use crate::interpret::ImpactSide;
use crate::interpret::rules::lexicon::patterns;
use crate::interpret::rules::words::{PARTS, words};
use crate::z::{Action, Direction};

/// Auxiliaries that make the next impact verb passive ("is struck", "was hit").
const AUXILIARIES: [&str; 10] = ["is", "was", "were", "are", "gets", "got", "get", "been", "being", "be"];
/// Verbs that say only that two vehicles met, not which one drove into the other.
const RECIPROCAL: [&str; 4] = ["collid", "collision", "crash", "meet"];

fn is_word_at(s: &str, at: usize, len: usize) -> bool {
    let before = s[..at].chars().next_back();
    let after = s[at + len..].chars().next();
    !before.is_some_and(|c| c.is_alphanumeric() || c == '-') && !after.is_some_and(|c| c.is_alphanumeric() || c == '-')
}

impl Reading {
    /// Reads the first impact verb of a clause. Returns the byte ranges of the parts it names
    /// (so that "the ego's left side" is not read as a place), or none without an impact.
    pub(super) fn read_impact(
        &mut self,
        clause: &str,
        mentions: &[Mention],
        subject: Option<Who>,
    ) -> Option<Vec<(usize, usize)>> {
        let verb = words().impact_verb.find(clause).or_else(|| {
            // "changes lanes into a sedan": the ego drives into the vehicle named after "into".
            let at = clause.find("into ")?;
            mentions
                .iter()
                .any(|m| m.start == at + 5 && m.who != Who::Ego)
                .then(|| regex::Regex::new("into").unwrap().find_at(clause, at))
                .flatten()
        })?;
        let after = clause[verb.end()..].trim_start();
        if verb.as_str().starts_with("into ") && (after.starts_with("'s") || after.starts_with("lane")) {
            return None;
        }
        // "veers into the ego's lane" is a lane change.
        if verb.as_str().ends_with("into")
            && ["the ego's lane", "my lane", "its lane", "the lane", "the ego's path", "lane"]
                .iter()
                .any(|l| after.starts_with(l))
        {
            return None;
        }
        self.used.push(verb.as_str().to_string());
        let before_verb: Vec<&str> = clause[..verb.start()].split_whitespace().rev().take(2).collect();
        let past = verb.as_str().ends_with("ed") || ["struck", "hit", "sideswiped", "t-boned"].contains(&verb.as_str());
        let by_at = clause[verb.end()..].find(" by ").map(|i| i + verb.end());
        let agent_after_by = by_at.and_then(|b| mentions.iter().find(|m| m.start >= b).map(|m| m.who));
        // The doer is the last vehicle before the verb that is neither a possessive nor after a
        // preposition ("a bus behind the ego hits it": the bus).
        let first_before = mentions
            .iter()
            .rev()
            .find(|m| m.end <= verb.start() && !m.possessive && !m.oblique)
            .or_else(|| mentions.iter().find(|m| m.end <= verb.start() && !m.possessive))
            .map(|m| m.who);
        let object_after = mentions
            .iter()
            .find(|m| m.start >= verb.end() && !m.possessive)
            .map(|m| m.who)
            .or_else(|| mentions.iter().find(|m| m.start >= verb.end()).map(|m| m.who));
        let pronoun_after = words().pronoun.find(&clause[verb.end()..]).is_some();
        let passive = before_verb.iter().any(|w| AUXILIARIES.contains(w))
            || (past && agent_after_by.is_some())
            || (past && object_after.is_none() && !pronoun_after);
        let reciprocal = RECIPROCAL.iter().any(|r| verb.as_str().starts_with(r));
        let (agent, patient) = if passive {
            (agent_after_by, Some(first_before.or(subject).unwrap_or(Who::Ego)))
        } else {
            let agent = first_before.or(subject);
            let patient = object_after.or_else(|| {
                pronoun_after.then_some(match agent {
                    Some(Who::Other(_)) | None => Who::Ego,
                    Some(Who::Ego) => self.last_other().unwrap_or(Who::Ego),
                })
            });
            (agent, patient)
        };
        let parts = self.parts_of(clause, mentions, verb.start(), passive, agent, patient);
        let ranges: Vec<(usize, usize)> = parts.iter().map(|p| (p.0, p.1)).collect();
        if self.impact_read {
            // A report may open with "This collision occurred …": the impact it implied gives
            // way to the first one that names the vehicles.
            let implied = self.others.iter().position(|a| a.strikes && a.implied);
            let names_one = [agent, patient].iter().any(|w| matches!(w, Some(Who::Other(i)) if Some(*i) != implied));
            match implied {
                Some(i) if names_one => self.forget(i),
                _ => return Some(ranges),
            }
            return self.read_impact(
                clause,
                &self.renumbered(mentions, i_of(implied)),
                subject.map(|s| shift(s, i_of(implied))),
            );
        }
        let other = match (agent, patient) {
            (Some(Who::Other(a)), Some(Who::Other(b))) if a != b => return Some(ranges),
            (Some(Who::Other(i)), _) | (_, Some(Who::Other(i))) => i,
            _ => match self.last_other() {
                Some(Who::Other(i)) if passive => i,
                _ => {
                    let Who::Other(i) = self.new_other("vehicle") else { unreachable!() };
                    self.others[i].implied = true;
                    i
                }
            },
        };
        let ego_is_agent = agent == Some(Who::Ego) && !reciprocal;
        self.impact_read = true;
        self.others[other].strikes = true;
        self.ego_strikes = ego_is_agent;
        let ego_part = parts.iter().find(|p| p.2 == Who::Ego).map(|p| p.3);
        let other_part = parts.iter().find(|p| p.2 == Who::Other(other)).map(|p| p.3);
        let head_on = ["head-on", "front to front", "front-to-front", "head on"].iter().any(|h| clause.contains(h));
        let from_behind = ["from behind", "from the rear", "in the rear"].iter().any(|h| clause.contains(h));
        let side = ego_part.or_else(|| {
            if verb.as_str().starts_with("rear-end") {
                Some(if ego_is_agent { ImpactSide::Front } else { ImpactSide::Rear })
            } else if from_behind && !ego_is_agent {
                Some(ImpactSide::Rear)
            } else if head_on || ego_is_agent {
                Some(ImpactSide::Front)
            } else {
                None
            }
        });
        self.impact_side = side;
        self.impact_side_stated = ego_part.is_some();
        if verb.as_str().starts_with("t-bon") {
            self.hint = Some(Hint::Broadside);
        } else if verb.as_str().starts_with("side") {
            self.hint = Some(Hint::Sideswipe);
        }
        let struck = &mut self.others[other];
        if head_on {
            struck.direction.get_or_insert(Direction::Opposite);
            self.used.push("head-on".into());
        }
        if verb.as_str().starts_with("rear-end") && ego_is_agent
            || other_part == Some(ImpactSide::Rear) && side == Some(ImpactSide::Front)
        {
            struck.longitudinal.get_or_insert(1.0);
            struck.direction.get_or_insert(Direction::Same);
        }
        if other_part == Some(ImpactSide::Front) && side == Some(ImpactSide::Front) && struck.compass.is_none() {
            struck.direction.get_or_insert(Direction::Opposite);
        }
        if from_behind && !ego_is_agent {
            struck.longitudinal.get_or_insert(-1.0);
        }
        Some(ranges)
    }

    /// The parts an impact clause names: (start, end, whose, sector). A part belongs to the
    /// vehicle it is "of", or whose possessive precedes it ("the ego's", "my", "its"), else to
    /// the vehicle that is hit.
    fn parts_of(
        &mut self,
        clause: &str,
        mentions: &[Mention],
        verb_at: usize,
        passive: bool,
        agent: Option<Who>,
        patient: Option<Who>,
    ) -> Vec<(usize, usize, Who, ImpactSide)> {
        static OF: std::sync::OnceLock<regex::Regex> = std::sync::OnceLock::new();
        let of = OF.get_or_init(|| {
            regex::Regex::new(
                r"^(?:\s+(?:corner|side|plane|bumper|door|fender|quarter panel|quarter|end|wheel))?\s+of\s+",
            )
            .unwrap()
        });
        let it = |at: usize| if passive || at > verb_at { patient } else { agent };
        let mut out: Vec<(usize, usize, Who, ImpactSide)> = Vec::new();
        for (phrases, side) in PARTS {
            for p in phrases.iter() {
                for (at, _) in clause.match_indices(p) {
                    let end = at + p.len();
                    if !is_word_at(clause, at, p.len()) || out.iter().any(|o| at < o.1 && o.0 < end) {
                        continue;
                    }
                    let before = &clause[..at];
                    let rest = &clause[end..];
                    if before.ends_with("in ")
                        || rest.starts_with(" lane")
                        || rest.starts_with(" turn")
                        || rest.starts_with("-turn")
                    {
                        continue;
                    }
                    let owner_of = of.find(rest).and_then(|m| {
                        let target = end + m.end();
                        if clause[target..].starts_with("it") {
                            return it(at);
                        }
                        mentions.iter().find(|x| x.start == target).map(|x| x.who)
                    });
                    let possessive = mentions
                        .iter()
                        .rev()
                        .find(|x| {
                            x.end <= at
                                && clause[x.end..at].split_whitespace().count() <= 1
                                && (x.end == at
                                    || clause[x.end..at].starts_with(' ')
                                    || clause[x.end..at].starts_with("'s"))
                        })
                        .filter(|x| {
                            clause[..x.end].ends_with("'s")
                                || clause[x.end..at].trim_start().starts_with("'s")
                                || matches!(&clause[x.start..x.end], "my" | "our")
                        })
                        .map(|x| x.who)
                        .or_else(|| {
                            let b = before.trim_end();
                            (b.ends_with(" its") || b == "its" || b.ends_with(" its left") || b.ends_with(" its right"))
                                .then(|| it(at))
                                .flatten()
                        });
                    let bare = matches!(*p, "left" | "right");
                    let owner = match (owner_of.or(possessive), bare) {
                        (Some(o), _) => o,
                        (None, true) => continue,
                        (None, false) => match patient {
                            Some(p) if passive || at > verb_at => p,
                            _ => match agent {
                                Some(a) if at < verb_at => a,
                                _ => continue,
                            },
                        },
                    };
                    self.used.push(p.to_string());
                    out.push((at, end, owner, side));
                }
            }
        }
        out.sort_by_key(|o| o.0);
        out
    }

    /// "Both at 20 m/s": the speed read for the first vehicle named is every named vehicle's.
    pub(super) fn read_both(&mut self, sentence: &str, named: &[Who]) {
        if words().both.find(sentence).is_none() || !patterns().speed.is_match(sentence) {
            return;
        }
        let speed_of = |r: &Self, w: &Who| match w {
            Who::Ego => r.ego.speed_mps,
            Who::Other(i) => r.others[*i].speed_mps,
        };
        let Some(mps) = named.iter().find_map(|w| speed_of(self, w)) else { return };
        for who in named.iter().copied().chain([Who::Ego]) {
            self.actor(who).speed_mps.get_or_insert(mps);
        }
    }

    /// On a road the text says is open (and not a junction) no road crosses it: a vehicle a bare
    /// "from the left / right" made a crossing one comes over from the lane on that side, as
    /// "merges from the left" does. "A sedan from the left hits the ego's left front on the open
    /// road" was a perpendicular striker, which only a junction can give, so its scenarios
    /// were decoded in the junctions near open-road regions: the opposite of what it asked.
    /// A broadside ("T-boned") or a stated crossing keeps the crossing.
    fn no_crossing_on_an_open_road(&mut self) {
        let at_a_junction = self.road.intersection || self.anyone_turns();
        if !self.road.open || at_a_junction || self.hint == Some(Hint::Broadside) {
            return;
        }
        for a in &mut self.others {
            let Some(phrase) = a.bare_from_side.take() else { continue };
            if phrase.heading {
                a.direction = Some(Direction::Same);
            }
            if phrase.ahead {
                a.longitudinal = None;
            }
            // The striker comes over into the ego; any other vehicle is only in that lane.
            a.changes_lane_towards_the_ego |= a.strikes;
        }
    }

    /// Whether the ego or another vehicle turns: the scene is at a junction.
    fn anyone_turns(&self) -> bool {
        self.ego.turns() || self.others.iter().any(Actor::turns)
    }

    /// Conclusions that need the whole text: the side a vehicle changes lanes to, where a
    /// striker the text does not place must be, the side a broadside or sideswipe hits.
    pub(super) fn finish(&mut self) {
        self.no_crossing_on_an_open_road();
        let ego_lane = self.ego.lane;
        let impact_side = self.impact_side;
        let ego_strikes = self.ego_strikes;
        let intersection = self.road.intersection;
        let ego_compass = self.ego.compass;
        let ego_lane_change =
            self.ego.actions.iter().copied().find(|x| matches!(x, Action::LeftLaneChange | Action::RightLaneChange));
        let mut striker_side = None;
        for a in &mut self.others {
            if a.side.is_none() {
                a.side = side_from_lanes(a.lane, ego_lane);
            }
            let moves_towards = a.changes_lane_towards_the_ego
                && !a.actions.iter().any(|x| matches!(x, Action::LeftLaneChange | Action::RightLaneChange));
            if moves_towards {
                let change = match (a.direction, a.side) {
                    (Some(Direction::Opposite), _) => Some(Action::LeftLaneChange),
                    (Some(Direction::PerpendicularUp | Direction::PerpendicularDown), _) => None,
                    (_, Some(Side::Left)) => Some(Action::RightLaneChange),
                    (_, Some(Side::Right)) => Some(Action::LeftLaneChange),
                    _ => match impact_side.map(|s| s.lateral()) {
                        Some(1) => {
                            a.side = Some(Side::Left);
                            Some(Action::RightLaneChange)
                        }
                        // Merging traffic comes from the right (on-ramps are on the right).
                        _ => {
                            a.side = Some(Side::Right);
                            Some(Action::LeftLaneChange)
                        }
                    },
                };
                if let Some(change) = change {
                    a.actions.insert(0, change);
                }
            }
            let changes_lane = a.actions.iter().any(|x| matches!(x, Action::LeftLaneChange | Action::RightLaneChange));
            if (changes_lane || a.lane.is_some()) && a.compass.is_none() && a.direction.is_none() {
                a.direction = Some(Direction::Same);
            }
            if a.direction.is_none() {
                a.direction = relative_heading(ego_compass, a.compass);
            }
            if a.strikes {
                place_the_striker(a, impact_side, ego_strikes, intersection, ego_lane_change);
                striker_side = a.side;
            }
        }
        if self.ego.changes_lane_towards_the_ego
            && !self.ego.actions.iter().any(|x| matches!(x, Action::LeftLaneChange | Action::RightLaneChange))
        {
            let change = if striker_side == Some(Side::Right)
                && !self.others.iter().any(|a| a.direction == Some(Direction::Opposite))
            {
                Action::RightLaneChange
            } else {
                Action::LeftLaneChange
            };
            self.ego.actions.insert(0, change);
        }
        // Turns happen at junctions.
        // A vehicle "coming from the right" crosses at a junction too; compass headings alone
        // do not say so (a report may describe a crossing out of a driveway).
        if self.anyone_turns() || (self.crossing_phrase && !self.road.open) {
            self.road.intersection = true;
        }
        if self.ego_strikes && !self.impact_side_stated && self.impact_side == Some(ImpactSide::Front) {
            // The ego changing lanes meets the other vehicle with the corner it leads with.
            match self.ego.actions.iter().find(|x| matches!(x, Action::LeftLaneChange | Action::RightLaneChange)) {
                Some(Action::LeftLaneChange) => self.impact_side = Some(ImpactSide::FrontLeft),
                Some(Action::RightLaneChange) => self.impact_side = Some(ImpactSide::FrontRight),
                _ => {}
            }
        }
        if self.impact_side.is_none() {
            // A vehicle that changes lanes into the ego hits the side it comes from.
            if let Some(striker) = self.others.iter().find(|a| {
                a.strikes
                    && (a.changes_lane_towards_the_ego
                        || a.actions.iter().any(|x| matches!(x, Action::LeftLaneChange | Action::RightLaneChange)))
            }) {
                self.impact_side = match (striker.side, striker.longitudinal) {
                    (Some(Side::Left), Some(l)) if l >= 0.0 => Some(ImpactSide::Left),
                    (Some(Side::Right), Some(l)) if l >= 0.0 => Some(ImpactSide::Right),
                    _ => None,
                };
            }
        }
        if self.impact_side.is_none() {
            if let (Some(hint), Some(striker)) = (self.hint, self.others.iter().find(|a| a.strikes)) {
                let side = match (hint, striker.side, striker.direction) {
                    (_, Some(Side::Left), _) | (Hint::Broadside, _, Some(Direction::PerpendicularDown)) => {
                        Some(ImpactSide::Left)
                    }
                    (_, Some(Side::Right), _) | (Hint::Broadside, _, Some(Direction::PerpendicularUp)) => {
                        Some(ImpactSide::Right)
                    }
                    _ => None,
                };
                self.impact_side = side;
            } else if let Some(striker) = self.others.iter().find(|a| a.strikes)
                && striker.longitudinal == Some(-1.0)
                && matches!(striker.side, None | Some(Side::Centre))
            {
                self.impact_side = Some(ImpactSide::Rear);
            }
        }
    }
}

fn i_of(implied: Option<usize>) -> usize {
    implied.unwrap_or(usize::MAX)
}

/// `who` after vehicle `removed` left the list.
pub(super) fn shift(who: Who, removed: usize) -> Who {
    match who {
        Who::Other(i) if i > removed => Who::Other(i - 1),
        other => other,
    }
}

impl Reading {
    /// Drops an implied vehicle and renumbers the rest.
    fn forget(&mut self, removed: usize) {
        self.others.remove(removed);
        self.forgotten = Some(removed);
        self.impact_read = false;
        self.impact_side = None;
        self.ego_strikes = false;
        self.hint = None;
        for (_, i) in &mut self.numbered {
            if *i > removed {
                *i -= 1;
            }
        }
        self.last_named = self.last_named.map(|w| shift(w, removed));
    }

    pub(super) fn renumbered(&self, mentions: &[Mention], removed: usize) -> Vec<Mention> {
        mentions.iter().map(|m| Mention { who: shift(m.who, removed), ..*m }).collect()
    }
}

/// The heading of a vehicle relative to the ego's, from both compass headings.
fn relative_heading(ego: Option<f64>, other: Option<f64>) -> Option<Direction> {
    Some(Direction::of_relative_heading(other? - ego?))
}

/// The side of the ego a vehicle in `lane` is on, when the ego's lane is known.
fn side_from_lanes(lane: Option<&'static str>, ego_lane: Option<&'static str>) -> Option<Side> {
    Some(match (lane?, ego_lane) {
        ("left", Some("left")) | ("right", Some("right")) | ("middle", Some("middle")) => Side::Centre,
        ("left", _) => Side::Left,
        ("right", _) => Side::Right,
        ("middle", Some("left")) => Side::Right,
        ("middle", Some("right")) => Side::Left,
        _ => return None,
    })
}

/// Where a striker the text leaves unplaced starts: behind for a rear impact, ahead when the
/// ego drives into it, level beside for a side impact, ahead when it cuts in.
fn place_the_striker(
    a: &mut Actor,
    impact: Option<ImpactSide>,
    ego_strikes: bool,
    intersection: bool,
    ego_lane_change: Option<Action>,
) {
    // Oncoming traffic keeps to its own side of the road; a crossing vehicle starts ahead on
    // the side it comes from.
    match a.direction {
        Some(Direction::Opposite) => {
            a.side.get_or_insert(Side::Left);
            a.longitudinal.get_or_insert(1.0);
        }
        Some(Direction::PerpendicularUp) => {
            a.side.get_or_insert(Side::Right);
            a.longitudinal.get_or_insert(1.0);
        }
        Some(Direction::PerpendicularDown) => {
            a.side.get_or_insert(Side::Left);
            a.longitudinal.get_or_insert(1.0);
        }
        _ => {}
    }
    if a.side.is_none() {
        // The ego changing lanes meets the vehicle in the lane it moves to.
        match ego_lane_change {
            Some(Action::LeftLaneChange) => a.side = Some(Side::Left),
            Some(Action::RightLaneChange) => a.side = Some(Side::Right),
            _ => {}
        }
        if a.side.is_some() && a.longitudinal.is_none() && impact.is_none_or(|s| s.signs().0 != -1) {
            a.longitudinal = Some(1.0);
        }
    }
    if a.side.is_none() && a.longitudinal.is_none() {
        if ego_strikes {
            a.longitudinal = Some(1.0);
            a.side = Some(match impact {
                Some(ImpactSide::FrontLeft) => Side::Left,
                Some(ImpactSide::FrontRight) => Side::Right,
                _ => Side::Centre,
            });
            return;
        }
        if let Some(side) = impact {
            let (lon, lat) = side.signs();
            a.side = Some(match lat {
                1 => Side::Left,
                -1 => Side::Right,
                _ => Side::Centre,
            });
            if lon == -1 {
                a.longitudinal = Some(-1.0);
            } else if lon == 1 || (lat != 0 && intersection) {
                a.longitudinal = Some(1.0);
            }
        }
    }
    if a.longitudinal.is_none() && matches!(a.side, Some(Side::Left | Side::Right)) {
        // Beside the ego: a vehicle that strikes a front sector starts ahead, one that strikes a
        // rear sector behind; one that hits the side starts level, which LCTGen's quadrant rule
        // (x = 0 falls back) files as back. Changing lanes says nothing more: to hit the side it
        // must be level when it arrives.
        a.longitudinal = Some(match impact.map(|s| s.signs().0) {
            Some(1) => 1.0,
            Some(-1) => -1.0,
            _ => 0.0,
        });
    }
}
