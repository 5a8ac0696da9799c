//! Who a clause names: its mentions of the ego and of other vehicles (new vehicles are added
//! to the reading as they are named), and whom a fact at a place in the clause is about.

use super::super::words::words;
use super::{Reading, Who};

/// A vehicle named in a clause, with its byte span.
#[derive(Debug, Clone, Copy)]
pub(super) struct Mention {
    pub(super) start: usize,
    pub(super) end: usize,
    pub(super) who: Who,
    /// "my", "the ego's": part of a phrase about something else, never a fact's owner.
    pub(super) possessive: bool,
    /// After a preposition ("behind the ego", "the front of V1"): never the clause's subject.
    pub(super) oblique: bool,
}

/// Words that make the vehicle after them an oblique, not a subject.
const PREPOSITIONS: [&str; 19] = [
    "behind",
    "of",
    "to",
    "from",
    "with",
    "at",
    "near",
    "beside",
    "past",
    "into",
    "onto",
    "toward",
    "towards",
    "ahead",
    "by",
    "for",
    "following",
    "passing",
    "than",
];

/// Words a vehicle's modifiers never include: a determiner or preposition starts a new phrase.
const PHRASE_BREAKS: [&str; 14] =
    ["a", "an", "the", "ego", "and", "with", "at", "in", "on", "to", "of", "is", "was", "from"];

impl Reading {
    /// The vehicles a clause names, in order; new vehicles are added.
    pub(super) fn mentions(&mut self, clause: &str) -> Vec<Mention> {
        let w = words();
        let mut found: Vec<Mention> = Vec::new();
        for m in w.ego.find_iter(clause) {
            found.push(Mention { start: m.start(), end: m.end(), who: Who::Ego, possessive: false, oblique: false });
        }
        let overlaps = |found: &[Mention], s: usize, e: usize| found.iter().any(|m| s < m.end && m.start < e);
        for c in w.numbered.captures_iter(clause) {
            let m = c.get(0).unwrap();
            if overlaps(&found, m.start(), m.end()) {
                continue;
            }
            let n: usize = c[1].parse().unwrap_or(2);
            let who = match self.numbered.iter().find(|(k, _)| *k == n) {
                Some((_, i)) => Who::Other(*i),
                None => {
                    let who = self.new_other(&format!("v{n}"));
                    if let Who::Other(i) = who {
                        self.numbered.push((n, i));
                    }
                    who
                }
            };
            self.used.push(m.as_str().to_string());
            found.push(Mention { start: m.start(), end: m.end(), who, possessive: false, oblique: false });
        }
        let mut from = 0;
        while let Some(c) = w.vehicle.captures_at(clause, from) {
            let m = c.get(0).unwrap();
            from = m.end();
            let rest = &clause[m.end()..];
            let modifiers: Vec<&str> = m.as_str().split_whitespace().collect();
            if modifiers.len() > 2 && modifiers[1..modifiers.len() - 1].iter().any(|w| PHRASE_BREAKS.contains(w)) {
                // "the ego overtakes a tractor": look again from the next word.
                from = m.start() + modifiers[0].len();
                continue;
            }
            // "the driver side" is a part of a vehicle, not a driver.
            if overlaps(&found, m.start(), m.end())
                || m.as_str().contains("ego")
                || rest.starts_with(" side")
                || rest.starts_with("'s side")
                || rest.starts_with(" door")
                || rest.starts_with("'s door")
                || rest.starts_with(" seat")
            {
                continue;
            }
            let noun = c.get(1).or(c.get(2)).or(c.get(3)).map_or("vehicle", |g| g.as_str());
            let definite = m.as_str().starts_with("the ") || m.as_str().starts_with("that ");
            let generic = matches!(noun, "vehicle" | "car" | "driver" | "motorist" | "striker");
            let existing = self.others.iter().rposition(|a| a.noun == noun);
            let who = match (definite, existing) {
                (true, Some(i)) => Who::Other(i),
                (true, None) if generic && !self.others.is_empty() => Who::Other(self.others.len() - 1),
                _ => self.new_other(noun),
            };
            self.used.push(m.as_str().to_string());
            found.push(Mention { start: m.start(), end: m.end(), who, possessive: false, oblique: false });
        }
        found.sort_by_key(|m| m.start);
        for m in &mut found {
            let text = &clause[m.start..m.end];
            m.possessive = matches!(text, "my" | "our") || text.ends_with("'s") || clause[m.end..].starts_with("'s");
            m.oblique = clause[..m.start].split_whitespace().next_back().is_some_and(|w| PREPOSITIONS.contains(&w));
        }
        found
    }

    /// Whom a fact at byte `at` of the clause is about: the mention it is part of, the nearest
    /// before it, the first after it, or the clause's subject.
    pub(super) fn owner(mentions: &[Mention], at: usize, subject: Option<Who>, others_only: bool) -> Option<Who> {
        let eligible = |m: &&Mention| !m.possessive && (!others_only || m.who != Who::Ego);
        if let Some(m) = mentions.iter().filter(eligible).find(|m| m.start <= at && at < m.end) {
            return Some(m.who);
        }
        mentions
            .iter()
            .filter(eligible)
            .rev()
            .find(|m| m.end <= at && !(m.oblique && m.who == Who::Ego))
            .map(|m| m.who)
            .or(subject.filter(|s| !others_only || *s != Who::Ego))
            .or_else(|| mentions.iter().filter(eligible).find(|m| m.start > at).map(|m| m.who))
    }
}
