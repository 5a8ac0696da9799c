//! The report's NAVSIM v2 tables: EPDMS and its sub-scores per planner, when the evaluation
//! scored them (`safefusion eval --epdms`).

use std::collections::BTreeMap;
use std::fmt::Write;

use schemas::{EpdmsScores, EvaluationRow};

use super::planner_of;
use super::stats::MeanSd;

/// How a column is read off a row's v2 scores.
type Column = fn(&EpdmsScores) -> f64;

/// The v2 columns, with their headers.
const COLUMNS: [(&str, Column); 9] = [
    ("NC", |e| e.no_at_fault_collisions),
    ("DAC", |e| e.drivable_area_compliance),
    ("DDC", |e| e.driving_direction_compliance),
    ("TLC", |e| e.traffic_light_compliance),
    ("EP", |e| e.ego_progress),
    ("TTC", |e| e.time_to_collision_within_bound),
    ("LK", |e| e.lane_keeping),
    ("HC", |e| e.history_comfort),
    ("EPDMS", |e| e.score),
];

/// Appends the two EPDMS tables (collision and regular test) for `planners`, or nothing when no
/// row carries EPDMS.
pub fn section(out: &mut String, planners: &[String], test: &[EvaluationRow]) {
    if !test.iter().any(|r| r.epdms.is_some()) {
        return;
    }
    let _ = writeln!(out, "## NAVSIM v2's extended score (EPDMS)\n");
    let _ = writeln!(
        out,
        "NC · DAC · DDC · TLC · (5·EP + 5·TTC + 2·LK + 2·HC) / 14, each planner paired with PDM-Closed planning \
         under EPDMS, with v2's DDC (intersections skipped), TTC (steps 0 … 31), lane keeping and history comfort \
         (the logged ego past), and on logged scenes navsim v2.2's human-penalty filter (a sub-score the logged \
         trajectory fails is forgiven). EC needs the planner's plan of the previous frame, which is not made here: \
         its weight drops out, as in navsim's one-stage scoring.\n"
    );
    for (dataset, title) in [("collision", "collision test"), ("regular", "regular test")] {
        let _ = writeln!(out, "### EPDMS, {title}\n");
        let headers: Vec<&str> = COLUMNS.iter().map(|(h, _)| *h).collect();
        let _ = writeln!(out, "| planner | seeds | scenes | {} |", headers.join(" | "));
        let _ = writeln!(out, "|---|---:|---:|{}", "---:|".repeat(COLUMNS.len()));
        for planner in planners {
            let mut by_seed: BTreeMap<&str, Vec<&EpdmsScores>> = BTreeMap::new();
            for row in test.iter().filter(|r| r.dataset == dataset && planner_of(&r.planner) == planner) {
                if let Some(e) = &row.epdms {
                    by_seed.entry(row.planner.as_str()).or_default().push(e);
                }
            }
            let Some(first) = by_seed.values().next() else { continue };
            let scenes = first.len();
            let cells: Vec<String> = COLUMNS
                .iter()
                .map(|(_, column)| {
                    let per_seed: Vec<f64> = by_seed
                        .values()
                        .map(|rows| rows.iter().map(|e| column(e)).sum::<f64>() / rows.len() as f64)
                        .collect();
                    MeanSd::of(&per_seed).show(by_seed.len())
                })
                .collect();
            let _ = writeln!(out, "| {planner} | {} | {scenes} | {} |", by_seed.len(), cells.join(" | "));
        }
        out.push('\n');
    }
}
