//! Step 1 of the paper's filtering (§III-A): lane compliance, collision involvement, and the
//! agreement of the decoded scene with its z.
//!
//! Measures are raw — the largest distance of each agent to its nearest lane segment over all
//! steps, the largest angle between its heading and that segment's direction (the paper's
//! literal alignment) and between its heading and the lane it follows, its first contact with
//! the ego and the sector of the ego it touches, the fields of its row of z it disagrees with —
//! and verdicts are a cheap join of measures with thresholds, so a threshold change never
//! needs a new measurement.
//!
//! **The lane a vehicle follows.** The paper measures heading against the nearest lane
//! segment. Where lanes of other directions lie close — inside intersections, and next to a
//! vehicle that has crossed the centre line — the nearest segment is often not the lane the
//! vehicle drives: a car following its lane through a junction is 80° "off" a crossing lane a
//! few centimetres nearer, and an oncoming car over the centre line is 180° off the ego's lane.
//! The followed-lane measure takes, at each step, the best-aligned segment among those within
//! [`FOLLOWED_LANE_MARGIN_M`] of the nearest one (one lane width and a half: a vehicle that has
//! crossed into the next lane still follows its own). It is still a real measure: a car driving
//! across an open road, or the wrong way with no lane of its direction beside it, is as far off
//! as under the literal rule. Both are stored; `filter.alignment` chooses.

use serde::{Deserialize, Serialize};

use crate::consistency::{ZField, row_mismatches};
use crate::contact::first_contact;
use crate::decode::{DecodedAgent, Role, Scenario};
use crate::geom::Pose2;
use crate::interpret::ImpactSide;
use crate::lane_index::LaneIndex;
use crate::z::Z;

/// Lane segments this much farther than the nearest one still count as the lane a vehicle may
/// follow, metres.
pub const FOLLOWED_LANE_MARGIN_M: f64 = 5.0;

/// The raw measures of one agent.
#[derive(Debug, Clone, PartialEq)]
pub struct AgentMeasures {
    pub agent: usize,
    pub role: Role,
    /// max_t of the distance from the box centre to the nearest lane segment, metres.
    pub max_lane_deviation_m: f64,
    /// max_t of the angle between the heading and that segment's direction, degrees in [0, 180].
    pub max_heading_deviation_deg: f64,
    /// max_t of the angle between the heading and the lane it follows (the best-aligned segment
    /// within [`FOLLOWED_LANE_MARGIN_M`] of the nearest), degrees in [0, 180].
    pub max_heading_deviation_followed_deg: f64,
    /// First step at which the agent's box overlaps the ego's (none for the ego itself).
    pub first_collision_step: Option<usize>,
    /// The sector of the ego it touches first.
    pub impact_side: Option<ImpactSide>,
    /// The contact point in the ego's frame at that step, metres.
    pub contact_point: Option<[f64; 2]>,
    /// The row of z the agent was decoded from.
    pub z_row: Option<usize>,
    /// The fields of that row the decoded agent disagrees with (for the striker, also
    /// `impact_side` when it touches another sector than the intended one, or none).
    pub z_mismatches: Vec<ZField>,
}

/// Measures every agent of a scenario decoded from `z` against the lanes of its map (`index`,
/// map frame); `frame` is the region's centre pose, the frame of the scenario.
pub fn measure(scenario: &Scenario, z: &Z, frame: &Pose2, index: &LaneIndex) -> Vec<AgentMeasures> {
    let ego = &scenario.agents[0];
    scenario
        .agents
        .iter()
        .enumerate()
        .map(|(i, agent)| {
            let compliance = lane_compliance(agent, frame, index);
            let contact = (i > 0).then(|| first_contact(ego, agent)).flatten();
            let mut z_mismatches = match agent.z_row.and_then(|row| z.agents.get(row).map(|r| (row, r))) {
                Some((row, vector)) => row_mismatches(ego, agent, vector, row == 0, z.bins),
                None => Vec::new(),
            };
            if agent.role == Role::Striker && contact.map(|c| c.sector) != scenario.intended_side {
                z_mismatches.push(ZField::ImpactSide);
            }
            AgentMeasures {
                agent: i,
                role: agent.role,
                max_lane_deviation_m: compliance.lane_deviation_m,
                max_heading_deviation_deg: compliance.nearest_heading_deg,
                max_heading_deviation_followed_deg: compliance.followed_heading_deg,
                first_collision_step: contact.map(|c| c.step),
                impact_side: contact.map(|c| c.sector),
                contact_point: contact.map(|c| c.point),
                z_row: agent.z_row,
                z_mismatches,
            }
        })
        .collect()
}

/// The worst lane compliance of an agent over its steps.
struct Compliance {
    lane_deviation_m: f64,
    nearest_heading_deg: f64,
    followed_heading_deg: f64,
}

fn angle_between_deg(a: f64, b: f64) -> f64 {
    (a.cos() * b.cos() + a.sin() * b.sin()).clamp(-1.0, 1.0).acos().to_degrees()
}

fn lane_compliance(agent: &DecodedAgent, frame: &Pose2, index: &LaneIndex) -> Compliance {
    let mut worst = Compliance { lane_deviation_m: 0.0, nearest_heading_deg: 0.0, followed_heading_deg: 0.0 };
    for k in 0..agent.x.len() {
        let p = frame.to_global([agent.x[k], agent.y[k]]);
        let Some(nearest) = index.nearest(p) else {
            return Compliance {
                lane_deviation_m: f64::INFINITY,
                nearest_heading_deg: 180.0,
                followed_heading_deg: 180.0,
            };
        };
        let heading = agent.heading[k] + frame.heading;
        let literal = angle_between_deg(heading, nearest.segment.heading());
        let followed = index
            .within(p, nearest.distance_m + FOLLOWED_LANE_MARGIN_M)
            .iter()
            .map(|n| angle_between_deg(heading, n.segment.heading()))
            .fold(literal, f64::min);
        worst.lane_deviation_m = worst.lane_deviation_m.max(nearest.distance_m);
        worst.nearest_heading_deg = worst.nearest_heading_deg.max(literal);
        worst.followed_heading_deg = worst.followed_heading_deg.max(followed);
    }
    worst
}

/// Which collisions make a scenario "involve" a collision.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Involvement {
    /// The intended striker's box overlaps the ego's (default).
    #[default]
    Striker,
    /// Any agent's box overlaps the ego's.
    AnyAgent,
}

impl Involvement {
    pub const ALL: [Involvement; 2] = [Involvement::Striker, Involvement::AnyAgent];

    /// `striker` or `any_agent`, as specs and `step1_verdicts.involvement` name it.
    pub fn name(self) -> &'static str {
        match self {
            Involvement::Striker => "striker",
            Involvement::AnyAgent => "any_agent",
        }
    }

    /// The involvement [`Involvement::name`] names, or an error listing the names.
    pub fn parse(name: &str) -> Result<Self, String> {
        Self::ALL
            .into_iter()
            .find(|i| i.name() == name)
            .ok_or_else(|| format!("unknown involvement `{name}`: use striker or any_agent"))
    }
}

/// Which heading measure Θ_thres judges (see the module doc).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Alignment {
    /// Against the lane the vehicle follows (default: every direction the paper names passes).
    #[default]
    Followed,
    /// Against the nearest lane segment, the paper's literal rule (no head-on passes it).
    Nearest,
}

impl Alignment {
    pub const ALL: [Alignment; 2] = [Alignment::Followed, Alignment::Nearest];

    pub fn name(self) -> &'static str {
        match self {
            Alignment::Followed => "followed",
            Alignment::Nearest => "nearest",
        }
    }

    pub fn parse(name: &str) -> Result<Self, String> {
        Self::ALL
            .into_iter()
            .find(|a| a.name() == name)
            .ok_or_else(|| format!("unknown alignment `{name}`: use followed or nearest"))
    }
}

/// How closely the decoded scene must show its z.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ZConsistency {
    /// No check.
    Off,
    /// The striker touches the intended sector of the ego.
    Impact,
    /// The striker touches the intended sector, and its first frame agrees with its row of z
    /// (quadrant, direction, speed bin). The default.
    #[default]
    Striker,
    /// As `striker`, and also the striker's distance bin and actions.
    StrikerAll,
    /// As `striker`, and every other agent's first frame agrees with its row.
    AllAgents,
}

impl ZConsistency {
    pub const ALL: [ZConsistency; 5] = [
        ZConsistency::Off,
        ZConsistency::Impact,
        ZConsistency::Striker,
        ZConsistency::StrikerAll,
        ZConsistency::AllAgents,
    ];

    pub fn name(self) -> &'static str {
        match self {
            ZConsistency::Off => "off",
            ZConsistency::Impact => "impact",
            ZConsistency::Striker => "striker",
            ZConsistency::StrikerAll => "striker_all",
            ZConsistency::AllAgents => "all_agents",
        }
    }

    pub fn parse(name: &str) -> Result<Self, String> {
        Self::ALL.into_iter().find(|c| c.name() == name).ok_or_else(|| {
            format!("unknown z-consistency `{name}`: use off, impact, striker, striker_all or all_agents")
        })
    }

    /// The mismatches of an agent that fail this check.
    fn fails(self, role: Role, field: ZField) -> bool {
        match (self, role) {
            (ZConsistency::Off, _) | (_, Role::Ego) => false,
            (ZConsistency::Impact, Role::Striker) => field == ZField::ImpactSide,
            (ZConsistency::Striker | ZConsistency::AllAgents, Role::Striker) => {
                field == ZField::ImpactSide || field.first_frame()
            }
            (ZConsistency::StrikerAll, Role::Striker) => true,
            (ZConsistency::AllAgents, Role::Other) => field.first_frame(),
            _ => false,
        }
    }
}

/// The paper's lane deviation threshold D_thres, metres: the default everywhere.
pub const DEFAULT_LANE_DEVIATION_M: f64 = 3.0;
/// The paper's heading deviation threshold Θ_thres, degrees: the default everywhere.
pub const DEFAULT_HEADING_DEVIATION_DEG: f64 = 10.0;

/// Step-1 thresholds (the paper: D_thres = 3 m, Θ_thres = 10°) and rules.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Thresholds {
    pub lane_deviation_m: f64,
    pub heading_deviation_deg: f64,
    pub involvement: Involvement,
    pub alignment: Alignment,
    pub z_consistency: ZConsistency,
}

impl Default for Thresholds {
    fn default() -> Self {
        Self {
            lane_deviation_m: DEFAULT_LANE_DEVIATION_M,
            heading_deviation_deg: DEFAULT_HEADING_DEVIATION_DEG,
            involvement: Involvement::Striker,
            alignment: Alignment::Followed,
            z_consistency: ZConsistency::Striker,
        }
    }
}

/// A numeric step-1 threshold.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ThresholdField {
    /// D_thres.
    LaneDeviation,
    /// Θ_thres.
    HeadingDeviation,
}

impl ThresholdField {
    /// The key in a job spec's `[filter]` section.
    pub fn spec_key(self) -> &'static str {
        match self {
            ThresholdField::LaneDeviation => "lane_deviation_m",
            ThresholdField::HeadingDeviation => "heading_deviation_deg",
        }
    }
}

/// A threshold outside the values it can take.
#[derive(Debug, Clone, PartialEq)]
pub struct ThresholdOutOfRange {
    pub field: ThresholdField,
    pub value: f64,
    /// The allowed values, in words.
    pub allowed: &'static str,
}

impl Thresholds {
    /// The first threshold outside its range: a deviation bound must be a finite positive
    /// number (a negative or NaN one silently rejects, or keeps, everything), a heading bound
    /// at most 180°.
    pub fn out_of_range(&self) -> Option<ThresholdOutOfRange> {
        let lane = self.lane_deviation_m;
        let heading = self.heading_deviation_deg;
        if !(lane.is_finite() && lane > 0.0) {
            return Some(ThresholdOutOfRange {
                field: ThresholdField::LaneDeviation,
                value: lane,
                allowed: "a finite distance in metres, > 0 (the paper: 3)",
            });
        }
        if !(heading.is_finite() && heading > 0.0 && heading <= 180.0) {
            return Some(ThresholdOutOfRange {
                field: ThresholdField::HeadingDeviation,
                value: heading,
                allowed: "an angle in degrees, > 0 and ≤ 180 (the paper: 10)",
            });
        }
        None
    }
}

/// The verdict of one scenario.
#[derive(Debug, Clone, PartialEq)]
pub struct Verdict {
    pub passed: bool,
    /// Why it was rejected (empty when it passed).
    pub reasons: Vec<String>,
}

/// Joins the measures of one scenario with the thresholds.
pub fn verdict(measures: &[AgentMeasures], thresholds: &Thresholds) -> Verdict {
    let mut reasons = Vec::new();
    for m in measures {
        if m.max_lane_deviation_m > thresholds.lane_deviation_m {
            reasons.push(format!(
                "agent {} strays {:.2} m from its lane (> {} m)",
                m.agent, m.max_lane_deviation_m, thresholds.lane_deviation_m
            ));
        }
        let heading = match thresholds.alignment {
            Alignment::Followed => m.max_heading_deviation_followed_deg,
            Alignment::Nearest => m.max_heading_deviation_deg,
        };
        if heading > thresholds.heading_deviation_deg {
            reasons.push(format!(
                "agent {} heads {:.1}° off its lane (> {}°)",
                m.agent, heading, thresholds.heading_deviation_deg
            ));
        }
        let failed: Vec<&str> =
            m.z_mismatches.iter().filter(|f| thresholds.z_consistency.fails(m.role, **f)).map(|f| f.name()).collect();
        if !failed.is_empty() {
            reasons.push(format!("agent {} ({}) disagrees with z: {}", m.agent, m.role.name(), failed.join(", ")));
        }
    }
    let involved = match thresholds.involvement {
        Involvement::Striker => measures.iter().any(|m| m.role == Role::Striker && m.first_collision_step.is_some()),
        Involvement::AnyAgent => measures.iter().any(|m| m.first_collision_step.is_some()),
    };
    if !involved {
        reasons.push(match thresholds.involvement {
            Involvement::Striker => "the striker never touches the ego".to_string(),
            Involvement::AnyAgent => "no agent touches the ego".to_string(),
        });
    }
    Verdict { passed: reasons.is_empty(), reasons }
}

#[cfg(test)]
mod tests {
    use super::*;
    use schemas::LaneRow;

    fn moving(y: f64, heading: f64) -> DecodedAgent {
        let (c, s) = (heading.cos(), heading.sin());
        DecodedAgent {
            role: Role::Other,
            length_m: 4.6,
            width_m: 1.9,
            x: (0..10).map(|k| 10.0 + c * k as f64).collect(),
            y: (0..10).map(|k| y + s * k as f64).collect(),
            heading: vec![heading; 10],
            vx: vec![c * 10.0; 10],
            vy: vec![s * 10.0; 10],
            start_lane: None,
            z_row: None,
        }
    }

    #[test]
    fn the_followed_lane_is_the_best_aligned_one_nearby() {
        // A two-way road: the ego's lane heading +x at y = 0, the oncoming lane at y = 3.5.
        let ours = LaneRow::along("m", 1, vec![[-100.0, 0.0], [100.0, 0.0]]);
        let theirs = LaneRow::along("m", 2, vec![[100.0, 3.5], [-100.0, 3.5]]);
        let two_way = LaneIndex::build(&[ours.clone(), theirs], |_| true);
        let frame = Pose2::new(0.0, 0.0, 0.0);
        // An oncoming car over the centre line, 0.5 m from the ego's lane centre.
        let head_on = moving(0.5, std::f64::consts::PI);
        let c = lane_compliance(&head_on, &frame, &two_way);
        assert!((c.nearest_heading_deg - 180.0).abs() < 1e-6, "the nearest lane is the ego's");
        assert!(c.followed_heading_deg < 1e-6, "it follows its own lane");
        assert!((c.lane_deviation_m - 0.5).abs() < 1e-9);
        // The same car on a one-way road drives the wrong way under either rule.
        let one_way = LaneIndex::build(&[ours], |_| true);
        let c = lane_compliance(&head_on, &frame, &one_way);
        assert!(c.followed_heading_deg > 179.0 && c.nearest_heading_deg > 179.0);
        // A car driving across the road follows no lane.
        let across = moving(-5.0, std::f64::consts::FRAC_PI_2);
        assert!(lane_compliance(&across, &frame, &two_way).followed_heading_deg > 89.0);
    }

    fn striker_measures(mismatches: Vec<ZField>) -> Vec<AgentMeasures> {
        let base = AgentMeasures {
            agent: 0,
            role: Role::Ego,
            max_lane_deviation_m: 0.1,
            max_heading_deviation_deg: 30.0,
            max_heading_deviation_followed_deg: 2.0,
            first_collision_step: None,
            impact_side: None,
            contact_point: None,
            z_row: Some(0),
            z_mismatches: vec![ZField::Actions],
        };
        let striker = AgentMeasures {
            agent: 1,
            role: Role::Striker,
            first_collision_step: Some(30),
            impact_side: Some(ImpactSide::Rear),
            z_row: Some(1),
            z_mismatches: mismatches,
            ..base.clone()
        };
        vec![base, striker]
    }

    #[test]
    fn verdicts_judge_alignment_and_z_consistency_late() {
        let with = |alignment, z_consistency| Thresholds { alignment, z_consistency, ..Thresholds::default() };
        let clean = striker_measures(vec![]);
        assert!(verdict(&clean, &with(Alignment::Followed, ZConsistency::Striker)).passed);
        let nearest = verdict(&clean, &with(Alignment::Nearest, ZConsistency::Striker));
        assert!(!nearest.passed && nearest.reasons[0].contains("30.0°"), "{nearest:?}");
        let wrong_side = striker_measures(vec![ZField::ImpactSide]);
        assert!(!verdict(&wrong_side, &with(Alignment::Followed, ZConsistency::Impact)).passed);
        assert!(!verdict(&wrong_side, &with(Alignment::Followed, ZConsistency::Striker)).passed);
        assert!(verdict(&wrong_side, &with(Alignment::Followed, ZConsistency::Off)).passed);
        let other_actions = striker_measures(vec![ZField::Actions]);
        assert!(verdict(&other_actions, &with(Alignment::Followed, ZConsistency::Striker)).passed);
        let strict = verdict(&other_actions, &with(Alignment::Followed, ZConsistency::StrikerAll));
        assert!(!strict.passed && strict.reasons[0].contains("disagrees with z: actions"), "{strict:?}");
        // The ego's own row (its actions here) never rejects a scenario.
        assert!(verdict(&clean, &with(Alignment::Followed, ZConsistency::AllAgents)).passed);
    }
}
