//! Every evaluation row's totals under the paper's formula and NAVSIM v1.1's, derived from the
//! stored sub-scores of the row and of the `pdm_closed` row of the same scene (the pair's
//! reference), with `pdm::scorer::totals`: the code step 2 and the evaluation score with, so a
//! total derived here equals a fresh scoring's under that formula.
//!
//! The paper ranks planners by NC · DAC · DDC · (5·TTC + 2·C + 5·EP) / 12; NAVSIM v1.1 by
//! NC · DAC · (5·TTC + 2·C + 5·EP) / 12, which does not charge driving into oncoming lanes. EP
//! depends on the formula too: it normalises progress times the multiplicative product over the
//! pair.

use std::collections::HashMap;

use anyhow::Result;
use pdm::scorer::{Formula, SubScores, totals};
use schemas::EvaluationRow;

/// One evaluation row with its totals under both formulas.
#[derive(Debug, Clone, PartialEq)]
pub struct Scored<'a> {
    pub row: &'a EvaluationRow,
    /// EP and total under the paper's formula.
    pub paper_ep: f64,
    pub paper: f64,
    /// EP and total under NAVSIM v1.1.
    pub navsim_ep: f64,
    pub navsim: f64,
}

/// Derives both totals for every row.
pub fn score_rows(rows: &[EvaluationRow]) -> Result<Vec<Scored<'_>>> {
    let reference: HashMap<&str, &EvaluationRow> =
        rows.iter().filter(|r| r.planner == "pdm_closed").map(|r| (r.scenario_id.as_str(), r)).collect();
    let (paper, navsim) = (Formula::Paper.config(), Formula::NavsimV1_1.config());
    rows.iter()
        .map(|row| {
            let closed = reference.get(row.scenario_id.as_str()).ok_or_else(|| {
                anyhow::anyhow!(
                    "scenario {}: no pdm_closed row, the pair's reference every total is derived from; \
                     run `safefusion eval` again (it always evaluates pdm_closed)",
                    row.scenario_id
                )
            })?;
            let progress = |r: &EvaluationRow| {
                r.progress_m.ok_or_else(|| {
                    anyhow::anyhow!(
                        "planner {} on {}: the evaluation has no progress_m (written by an older safefusion); \
                         run `safefusion eval` again",
                        r.planner,
                        r.scenario_id
                    )
                })
            };
            let pair = |f: fn(&EvaluationRow) -> f64| [f(closed), f(row)];
            let nc = pair(|r| r.no_at_fault_collisions);
            let dac = pair(|r| r.drivable_area_compliance);
            let ddc = pair(|r| r.driving_direction_compliance);
            let ttc = pair(|r| r.time_to_collision_within_bound);
            let comfort = pair(|r| r.comfort);
            let progress_raw_m = [progress(closed)?, progress(row)?];
            let sub = SubScores {
                no_at_fault_collisions: &nc,
                drivable_area_compliance: &dac,
                driving_direction_compliance: &ddc,
                time_to_collision_within_bound: &ttc,
                comfort: &comfort,
                progress_raw_m: &progress_raw_m,
                extended: None,
            };
            let (p, n) = (totals(&sub, &paper), totals(&sub, &navsim));
            Ok(Scored {
                row,
                paper_ep: p.ego_progress[1],
                paper: p.score[1],
                navsim_ep: n.ego_progress[1],
                navsim: n.score[1],
            })
        })
        .collect()
}

/// How a column is read off a scored row.
pub type Column = fn(&Scored) -> f64;

/// The columns of the report's tables, in order, with their headers.
pub const COLUMNS: [(&str, Column); 8] = [
    ("NC", |s| s.row.no_at_fault_collisions),
    ("DAC", |s| s.row.drivable_area_compliance),
    ("DDC", |s| s.row.driving_direction_compliance),
    ("TTC", |s| s.row.time_to_collision_within_bound),
    ("EP", |s| s.paper_ep),
    ("C", |s| s.row.comfort),
    ("Total (paper)", |s| s.paper),
    ("Total (NAVSIM v1.1)", |s| s.navsim),
];

/// What each of [`COLUMNS`] measures, in words, for the charts' captions.
pub const MEANINGS: [&str; 8] = [
    "NC: no at-fault collision (1), an at-fault one with a static object (0.5) or with an agent (0)",
    "DAC: drivable area compliance, the ego's corners stay on the drivable area (1) or not (0)",
    "DDC: driving direction compliance, progress against traffic in any 1 s under 2 m (1), 6 m (0.5), more (0)",
    "TTC: time to collision within bound, the ego projected ahead meets no agent within 1 s (1) or does (0)",
    "EP: ego progress along the route, over the better of the pair [PDM-Closed, planner]",
    "C: comfort, acceleration, jerk, yaw rate and yaw acceleration within NAVSIM's bounds (1) or not (0)",
    "NC · DAC · DDC · (5·TTC + 2·C + 5·EP) / 12: the paper's total, which charges oncoming lanes",
    "NC · DAC · (5·TTC + 2·C + 5·EP) / 12: NAVSIM v1.1's total, which does not charge DDC",
];

/// The index of the paper's total in [`COLUMNS`].
pub const PAPER_TOTAL: usize = 6;
