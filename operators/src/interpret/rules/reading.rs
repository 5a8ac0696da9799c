//! The first stage of the rules interpreter: the text read into facts about the ego, the other
//! vehicles, the road and the impact.
//!
//! Sentences are cut into clauses at conjunctions and relative pronouns. In a clause every
//! vehicle named is a mention (the ego: "the ego", "V1", "I"; others: "a pickup", "V2", "the
//! van"); a fact (a speed, a heading, an action, a place) belongs to the mention it is part of
//! ("an oncoming SUV"), else to the nearest one before it ("a truck at 20 m/s"), else to the
//! first one after it ("Going 5 m/s, the ego …"), else to the clause's subject. Places ("behind",
//! "in the left lane") are always of another vehicle relative to the ego. An impact verb gives
//! an agent and a patient (passive voice and "by" included); the one that is not the ego is the
//! striker, V2.

use super::lexicon::{ONE_WAY_WORDS, OPEN_ROAD_WORDS, POSITIONS, SPEED_WORDS, patterns, word_number};
use super::words::{
    ACTIONS, JUNCTION_WORDS, LANE_CHANGES, LANE_CHANGES_TOWARDS, ONCOMING, STANDING, clauses, is_after_the_crash,
    normalise, words,
};
use crate::interpret::ImpactSide;
use crate::z::{Action, Direction};
use mentions::Mention;

/// Lateral place of a vehicle relative to the ego.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Side {
    Left,
    Centre,
    Right,
}

/// What the text says of one vehicle.
#[derive(Debug, Clone, Default)]
pub(super) struct Actor {
    pub(super) speed_mps: Option<f64>,
    pub(super) distance_m: Option<f64>,
    /// Ahead (+1), level (0) or behind (−1).
    pub(super) longitudinal: Option<f64>,
    pub(super) side: Option<Side>,
    pub(super) direction: Option<Direction>,
    /// Compass heading of crash-report style text (radians, east = 0, north = π/2).
    pub(super) compass: Option<f64>,
    pub(super) actions: Vec<Action>,
    pub(super) strikes: bool,
    /// The noun it was named by ("pickup"), for "the pickup" later.
    pub(super) noun: String,
    /// It comes over to the ego's lane without saying from which side ("merges into the ego").
    pub(super) changes_lane_towards_the_ego: bool,
    /// The lane it is in, as the text names it (`left`, `right`, `middle`).
    pub(super) lane: Option<&'static str>,
    /// The text implies it without naming it ("rear-ended.").
    pub(super) implied: bool,
    /// A bare "from the left / right" made it a crossing vehicle: what that phrase set, so that
    /// [`Reading::finish`] can read it as coming from the lane on that side where the road is
    /// said to be open.
    pub(super) bare_from_side: Option<CrossingPhrase>,
}

impl Actor {
    /// It turns (turns happen at junctions).
    pub(super) fn turns(&self) -> bool {
        self.actions.iter().any(|x| matches!(x, Action::TurnLeft | Action::TurnRight))
    }
}

/// What a bare "from the left / right" set of a vehicle (each only where the text had not).
#[derive(Debug, Clone, Copy)]
pub(super) struct CrossingPhrase {
    /// Its heading, perpendicular to the ego's.
    pub(super) heading: bool,
    /// Its place, ahead of the ego.
    pub(super) ahead: bool,
}

/// What the text says of the road.
#[derive(Debug, Clone, Default)]
pub(super) struct Road {
    pub(super) intersection: bool,
    /// The text says the road is open ("on the open road", "highway").
    pub(super) open: bool,
    /// A lane count and whether it is per direction.
    pub(super) lanes: Option<(i32, bool)>,
    pub(super) one_way: bool,
    /// `left`, `right` or `middle`, where the text puts the ego.
    pub(super) ego_lane: Option<&'static str>,
}

/// Sides of an impact that follow from the striker's place.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Hint {
    /// "T-boned": the side the striker comes from.
    Broadside,
    /// "Sideswiped": the side the striker is on.
    Sideswipe,
}

/// Everything the sentences said.
#[derive(Debug, Clone, Default)]
pub(super) struct Reading {
    pub(super) ego: Actor,
    pub(super) others: Vec<Actor>,
    pub(super) impact_side: Option<ImpactSide>,
    pub(super) impact_time_s: Option<f64>,
    pub(super) road: Road,
    pub(super) used: Vec<String>,
    pub(super) unused: Vec<String>,
    /// The ego drives into the other vehicle (not the other way round).
    pub(super) ego_strikes: bool,
    /// (vehicle number, index in `others`) of "V2", "Vehicle 3", …
    numbered: Vec<(usize, usize)>,
    hint: Option<Hint>,
    impact_read: bool,
    /// A vehicle crosses "from the left / right" (a junction, unless the road says otherwise).
    crossing_phrase: bool,
    /// An implied vehicle dropped while reading the current clause (its index).
    forgotten: Option<usize>,
    /// The text names the ego's part that is hit (not inferred from the verb).
    impact_side_stated: bool,
    /// Whoever was named last, for "it".
    last_named: Option<Who>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Who {
    Ego,
    Other(usize),
}

/// Reads every sentence of a description.
pub(super) fn read(text: &str) -> Reading {
    let text = normalise(text);
    let mut reading = Reading::default();
    for sentence in super::lexicon::sentences(&text) {
        if is_after_the_crash(&sentence) {
            continue;
        }
        let before = reading.used.len();
        reading.read_road(&sentence);
        let mut subject: Option<Who> = None;
        let mut named_in_sentence: Vec<Who> = Vec::new();
        for (clause, relative) in clauses(&sentence) {
            let mentions = reading.mentions(&clause);
            if relative {
                subject = reading.last_named.or(subject);
            }
            // A clause's subject is its first vehicle, unless an impact verb comes first
            // ("… and hits the ego": the subject goes on from the clause before).
            let verb_at = words().impact_verb.find(&clause).map_or(usize::MAX, |m| m.start());
            let before_verb = |m: &&Mention| m.start < verb_at && !m.possessive;
            let first = mentions.iter().filter(before_verb).find(|m| !m.oblique).or(mentions.iter().find(before_verb));
            if let Some(first) = first.filter(|_| !relative) {
                subject = Some(first.who);
            } else if subject.is_none() && !relative {
                subject = mentions.iter().find(|m| !m.possessive).map(|m| m.who);
            }
            named_in_sentence.extend(mentions.iter().map(|m| m.who));
            let clause_before = reading.used.len();
            let mut mentions = mentions;
            if let Some(removed) = reading.read_clause(&clause, &mentions, subject) {
                mentions = reading.renumbered(&mentions, removed);
                subject = subject.map(|s| impact::shift(s, removed));
                named_in_sentence = named_in_sentence.into_iter().map(|w| impact::shift(w, removed)).collect();
            }
            if let Some(last) = mentions.last() {
                reading.last_named = Some(last.who);
            }
            if reading.used.len() == clause_before && mentions.is_empty() && !clause.trim().is_empty() {
                reading.unused.push(clause.clone());
            }
        }
        reading.read_both(&sentence, &named_in_sentence);
        if let Some(c) = patterns().time.captures(&sentence) {
            // A time in a sentence about the impact is the impact's.
            if words().impact_verb.is_match(&sentence) {
                reading.impact_time_s = c[1].parse().ok();
                reading.used.push(c[0].to_string());
            }
        }
        if reading.used.len() == before {
            reading.unused.push(sentence.clone());
        }
    }
    for w in ["pedestrian", "cyclist", "bicycle", "rain", "snow", "fog", "night", "wet", "icy"] {
        if text.contains(w) {
            reading.unused.push(w.to_string());
        }
    }
    reading.finish();
    reading
}

impl Reading {
    fn actor(&mut self, who: Who) -> &mut Actor {
        match who {
            Who::Ego => &mut self.ego,
            Who::Other(i) => &mut self.others[i],
        }
    }

    pub(super) fn last_other(&self) -> Option<Who> {
        (!self.others.is_empty()).then(|| Who::Other(self.others.len() - 1))
    }

    fn new_other(&mut self, noun: &str) -> Who {
        self.others.push(Actor { noun: noun.to_string(), ..Actor::default() });
        Who::Other(self.others.len() - 1)
    }

    /// Road context, wherever it is said.
    fn read_road(&mut self, s: &str) {
        if let Some(w) = JUNCTION_WORDS.iter().find(|w| s.contains(*w)) {
            self.road.intersection = true;
            self.used.push(w.to_string());
        }
        if let Some(w) = OPEN_ROAD_WORDS.iter().find(|w| s.contains(*w)) {
            self.road.open = true;
            self.used.push(w.to_string());
        }
        if let Some(c) = patterns().lanes.captures(s) {
            let per_direction =
                s.contains("each direction") || s.contains("per direction") || s.contains("in each way");
            if let Some(n) = word_number(&c[1]) {
                self.road.lanes.get_or_insert((n, per_direction));
                self.used.push(c[0].to_string());
            }
        }
        if let Some(w) = ONE_WAY_WORDS.iter().find(|w| s.contains(*w)) {
            self.road.one_way = true;
            self.used.push(w.to_string());
        }
    }

    /// Speeds, headings, places, actions and the impact of one clause.
    /// Returns the index of an implied vehicle the clause replaced, if any.
    fn read_clause(&mut self, clause: &str, mentions: &[Mention], subject: Option<Who>) -> Option<usize> {
        let impact = self.read_impact(clause, mentions, subject);
        let forgotten = self.forgotten.take();
        let renumbered;
        let (mentions, subject) = match forgotten {
            Some(r) => {
                renumbered = self.renumbered(mentions, r);
                (&renumbered[..], subject.map(|s| impact::shift(s, r)))
            }
            None => (mentions, subject),
        };
        // What an impact clause says of the parts hit is not a place: "the ego's left side".
        let places = match &impact {
            Some(parts) => blank(clause, parts),
            None => clause.to_string(),
        };
        // A clause with no subject is about the ego ("Left turn collision …"); facts that can
        // only be another vehicle's go to the one last named (or implied by the impact).
        let subject = subject.or(Some(Who::Ego));
        let other = match subject {
            Some(Who::Other(i)) => Some(Who::Other(i)),
            _ if mentions.iter().all(|m| m.who == Who::Ego) => self.last_other(),
            _ => subject,
        };
        let rest = self.read_speed(clause, mentions, subject);
        self.read_distance(&rest, mentions, other);
        self.read_compass(clause, mentions, subject);
        self.read_actions(&places, mentions, subject);
        let places = blank_lane_changes(&places);
        self.read_places(&places, mentions, other);
        self.read_heading(&places, mentions, other);
        forgotten
    }

    /// A speed with its unit, or a speed word; the first speed said of a vehicle is its speed.
    /// Returns the clause without its speeds, so that their numbers are not read as distances.
    fn read_speed(&mut self, clause: &str, mentions: &[Mention], subject: Option<Who>) -> String {
        let mut rest = clause.to_string();
        for c in patterns().speed.captures_iter(clause) {
            let m = c.get(0).unwrap();
            let v: f64 = c[1].parse().unwrap_or(0.0);
            let mps = match &c[2] {
                u if u.starts_with("km") || u == "kph" => v / 3.6,
                u if u.starts_with("mph") || u.starts_with("miles") => v * 0.447_04,
                _ => v,
            };
            if let Some(who) = Self::owner(mentions, m.start(), subject, false) {
                let actor = self.actor(who);
                actor.speed_mps.get_or_insert(mps);
                self.used.push(m.as_str().to_string());
            }
            rest = rest.replace(m.as_str(), " ");
        }
        for (phrases, mps) in SPEED_WORDS {
            for p in phrases {
                for (at, _) in clause.match_indices(p) {
                    if let Some(who) = Self::owner(mentions, at, subject, false) {
                        let actor = self.actor(who);
                        if actor.speed_mps.is_none() {
                            actor.speed_mps = Some(mps);
                            self.used.push(p.to_string());
                        }
                    }
                }
            }
        }
        rest
    }

    fn read_distance(&mut self, rest: &str, mentions: &[Mention], subject: Option<Who>) {
        if let Some(c) = patterns().distance.captures(rest) {
            let v: f64 = c[1].parse().unwrap_or(0.0);
            if let Some(who) = Self::owner(mentions, c.get(0).unwrap().start(), subject, true) {
                self.actor(who).distance_m.get_or_insert(if c[2].starts_with('f') { v * 0.3048 } else { v });
                self.used.push(c[0].to_string());
            }
        }
    }

    fn read_compass(&mut self, clause: &str, mentions: &[Mention], subject: Option<Who>) {
        use std::f64::consts::{FRAC_PI_2, PI};
        for c in words().compass.captures_iter(clause) {
            let m = c.get(0).unwrap();
            let heading = match c.get(1).or(c.get(2)).map(|g| g.as_str()) {
                Some("north") => FRAC_PI_2,
                Some("south") => -FRAC_PI_2,
                Some("east") => 0.0,
                _ => PI,
            };
            if let Some(who) = Self::owner(mentions, m.start(), subject, false) {
                self.actor(who).compass.get_or_insert(heading);
                self.used.push(m.as_str().to_string());
            }
        }
    }

    /// Where another vehicle is: ahead, behind, beside, in a lane, coming from a side.
    fn read_places(&mut self, text: &str, mentions: &[Mention], subject: Option<Who>) {
        let w = words();
        let mut text = text.to_string();
        // "The ego follows a van" / "waits behind a bus": the van, the bus are ahead.
        for verb in ["follows ", "following ", "followed ", "behind ", "tailgating "] {
            for (at, _) in text.clone().match_indices(verb) {
                let after = at + verb.len();
                let object = mentions.iter().find(|m| m.start == after && m.who != Who::Ego);
                let subject_before = mentions.iter().rev().find(|m| m.end <= at).map(|m| m.who).or(subject);
                if let (Some(object), Some(Who::Ego)) = (object, subject_before) {
                    let actor = self.actor(object.who);
                    actor.longitudinal.get_or_insert(1.0);
                    actor.direction.get_or_insert(Direction::Same);
                    self.used.push(verb.trim().to_string());
                    text.replace_range(at..after, &" ".repeat(verb.len()));
                }
            }
        }
        for c in w.passing_side.captures_iter(&text.clone()) {
            let m = c.get(0).unwrap();
            let side = if c.iter().flatten().skip(1).any(|g| g.as_str() == "left") { Side::Left } else { Side::Right };
            if let Some(who) = Self::owner(mentions, m.start(), subject, true) {
                let actor = self.actor(who);
                actor.longitudinal.get_or_insert(-1.0);
                actor.side.get_or_insert(side);
                actor.direction.get_or_insert(Direction::Same);
                self.used.push(m.as_str().to_string());
                text.replace_range(m.range(), &" ".repeat(m.len()));
            }
        }
        for c in w.from_side.captures_iter(&text.clone()) {
            let m = c.get(0).unwrap();
            let side = if &c[1] == "left" { Side::Left } else { Side::Right };
            let Some(who) = Self::owner(mentions, m.start(), subject, true) else { continue };
            // "merges from the right", "cut-in from the left lane": a lane, not a crossing.
            let window = before(&text, m.start(), 16);
            let lane =
                c.get(2).is_some() || ["merg", "cut", "pass", "swerv", "lane"].iter().any(|v| window.contains(v));
            // "Crossing from the left" says so whatever the road; a bare "from the left" is
            // read again once the whole text has said what road it is.
            let says_crossing = window.contains("cross");
            let actor = self.actor(who);
            actor.side.get_or_insert(side);
            if lane {
                actor.direction.get_or_insert(Direction::Same);
            } else {
                self.crossing_phrase = true;
                let actor = self.actor(who);
                if !says_crossing {
                    actor.bare_from_side = Some(CrossingPhrase {
                        heading: actor.direction.is_none(),
                        ahead: actor.longitudinal.is_none(),
                    });
                }
                actor.longitudinal.get_or_insert(1.0);
                actor.direction.get_or_insert(if side == Side::Left {
                    Direction::PerpendicularDown
                } else {
                    Direction::PerpendicularUp
                });
            }
            self.used.push(m.as_str().to_string());
            text.replace_range(m.range(), &" ".repeat(m.len()));
        }
        for c in w.lane_side.captures_iter(&text.clone()) {
            let m = c.get(0).unwrap();
            let named = c.iter().skip(1).flatten().next().map_or("", |g| g.as_str());
            let lane: &'static str = match named {
                "left" => "left",
                "right" => "right",
                _ => "middle",
            };
            let is_lane = m.as_str().contains("lane");
            let owner = if is_lane {
                Self::owner(mentions, m.start(), subject, false)
            } else {
                Self::owner(mentions, m.start(), subject, true)
            };
            match owner {
                Some(Who::Ego) if is_lane => {
                    self.road.ego_lane.get_or_insert(lane);
                    self.ego.lane.get_or_insert(lane);
                }
                Some(who @ Who::Other(_)) => {
                    let actor = self.actor(who);
                    if is_lane {
                        actor.lane.get_or_insert(lane);
                    } else if lane != "middle" {
                        actor.side.get_or_insert(if lane == "left" { Side::Left } else { Side::Right });
                    }
                }
                _ => continue,
            }
            self.used.push(m.as_str().to_string());
            text.replace_range(m.range(), &" ".repeat(m.len()));
        }
        for (phrases, longitudinal, side) in POSITIONS {
            for p in phrases {
                for (at, _) in text.match_indices(p) {
                    if let Some(who) = Self::owner(mentions, at, subject, true) {
                        let actor = self.actor(who);
                        if actor.longitudinal.is_none() {
                            actor.longitudinal = Some(longitudinal);
                            // "Ahead" says nothing of the side: a lane named elsewhere may.
                            if side != Side::Centre {
                                actor.side.get_or_insert(side);
                            }
                        }
                        self.used.push(p.to_string());
                    }
                }
            }
        }
    }

    /// Whether another vehicle comes the other way or goes the ego's way.
    fn read_heading(&mut self, text: &str, mentions: &[Mention], subject: Option<Who>) {
        for p in ONCOMING {
            if let Some(at) = text.find(p)
                && let Some(who) = Self::owner(mentions, at, subject, true)
            {
                self.actor(who).direction.get_or_insert(Direction::Opposite);
                self.used.push(p.to_string());
            }
        }
        for p in [
            "same direction",
            "same lane",
            "same travel",
            "also northbound",
            "also southbound",
            "also eastbound",
            "also westbound",
            "also traveling",
        ] {
            if let Some(at) = text.find(p)
                && let Some(who) = Self::owner(mentions, at, subject, true)
            {
                self.actor(who).direction.get_or_insert(Direction::Same);
                self.used.push(p.to_string());
            }
        }
    }

    fn read_actions(&mut self, text: &str, mentions: &[Mention], subject: Option<Who>) {
        let mut found: Vec<(usize, Who, Action)> = Vec::new();
        let mut taken = text.to_string();
        let standing = [(STANDING, Action::Stop)];
        for (phrases, action) in LANE_CHANGES.iter().chain(ACTIONS.iter()).chain(standing.iter()) {
            for p in phrases.iter() {
                while let Some(at) = taken.find(p) {
                    let whole = !taken[at + p.len()..].starts_with(|c: char| c.is_alphanumeric())
                        || p.ends_with("accelerat")
                        || p.ends_with("decelerat");
                    if let Some(who) = Self::owner(mentions, at, subject, false).filter(|_| whole) {
                        found.push((at, who, *action));
                        self.used.push(p.to_string());
                        if *action == Action::Stop && STANDING.contains(p) {
                            self.actor(who).speed_mps.get_or_insert(0.0);
                        }
                    }
                    taken.replace_range(at..at + p.len(), &" ".repeat(p.len()));
                }
            }
        }
        for p in LANE_CHANGES_TOWARDS {
            if let Some(at) = taken.find(p)
                && let Some(who) = Self::owner(mentions, at, subject, false)
            {
                self.actor(who).changes_lane_towards_the_ego = true;
                found.push((at, who, Action::KeepSpeed));
                self.used.push(p.to_string());
            }
        }
        found.sort_by_key(|f| f.0);
        for (_, who, action) in found {
            let actor = self.actor(who);
            if action == Action::KeepSpeed && actor.changes_lane_towards_the_ego && !actor.actions.is_empty() {
                continue;
            }
            if actor.actions.last() != Some(&action) {
                actor.actions.push(action);
            }
        }
    }
}

/// Up to `bytes` bytes of `text` before byte `at` (fewer where a character straddles the cut:
/// descriptions need not be ASCII).
fn before(text: &str, at: usize, bytes: usize) -> &str {
    let start = (at.saturating_sub(bytes)..=at).find(|&i| text.is_char_boundary(i)).unwrap_or(at);
    &text[start..at]
}

/// Where a vehicle moves to is not where it is: "changes lanes to the left" says nothing of its
/// place.
fn blank_lane_changes(text: &str) -> String {
    static MOVES: std::sync::OnceLock<regex::Regex> = std::sync::OnceLock::new();
    let moves = MOVES.get_or_init(|| {
        regex::Regex::new(r"\b(?:lanes?|change|changes|changed|moves?|moved|merges?|merged|swerves?|swerved|veers?|veered|pulls?|pulled|cuts?|turns?|turned|drifts?|drifted|over) to the (?:left|right)\b").unwrap()
    });
    moves.replace_all(text, |c: &regex::Captures| " ".repeat(c[0].len())).into_owned()
}

/// `text` with the byte ranges blanked.
fn blank(text: &str, ranges: &[(usize, usize)]) -> String {
    let mut out = text.to_string();
    for &(s, e) in ranges {
        if e <= out.len() && out.is_char_boundary(s) && out.is_char_boundary(e) {
            out.replace_range(s..e, &" ".repeat(e - s));
        }
    }
    out
}

mod impact;
mod mentions;
