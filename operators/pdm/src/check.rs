//! `pdm check`: compute everything of a reference case from its inputs alone, in its layout,
//! and compare with the expected outputs it holds.

use serde_json::{Value, json};

use crate::case::{Case, Difference, compare_metrics, max_difference, metrics_json, states_json};
use crate::comfort;
use crate::pdm_closed::{PdmClosedConfig, plan};
use crate::scene::{Normalisation, evaluate};
use crate::scorer::{BatchScores, ProposalMetrics, ScorerConfig, aggregate};

/// Tolerance for states, EP, raw progress and scores; discrete sub-scores must match exactly.
pub const TOLERANCE: f64 = 1e-9;

/// Tolerance for the comfort signals, which NAVSIM rounds to 8 decimals.
pub const SIGNAL_TOLERANCE: f64 = 1e-8 + 1e-12;

/// Our outputs for a case and their differences to the expected ones.
#[derive(Debug, Clone)]
pub struct CheckReport {
    /// The case layout: `pdm_closed`, `intermediate`, `outputs`.
    pub output: Value,
    /// Empty when the case holds no expected outputs.
    pub differences: Vec<Difference>,
}

impl CheckReport {
    pub fn ok(&self) -> bool {
        self.differences.iter().all(Difference::ok)
    }
}

const COMFORT_KEYS: [&str; 6] =
    ["lon_acceleration", "lat_acceleration", "jerk_magnitude", "lon_jerk", "yaw_accel", "yaw_rate"];

fn comfort_detail(simulated: &[[crate::state::State; crate::state::NUM_STATES]]) -> Value {
    let signals: Vec<comfort::ComfortSignals> = simulated.iter().map(comfort::signals).collect();
    let flags: Vec<comfort::ComfortFlags> = signals.iter().map(comfort::flags).collect();
    let mut flag_map = serde_json::Map::new();
    let mut signal_map = serde_json::Map::new();
    for (k, key) in COMFORT_KEYS.iter().enumerate() {
        flag_map.insert(key.to_string(), json!(flags.iter().map(|f| f[k] as u8).collect::<Vec<_>>()));
        let series: Vec<&[f64; crate::state::NUM_STATES]> = signals
            .iter()
            .map(|s| match k {
                0 => &s.lon_acceleration,
                1 => &s.lat_acceleration,
                2 => &s.jerk_magnitude,
                3 => &s.lon_jerk,
                4 => &s.yaw_acceleration,
                _ => &s.yaw_rate,
            })
            .collect();
        signal_map.insert(key.to_string(), json!(series.iter().map(|s| s.to_vec()).collect::<Vec<_>>()));
    }
    json!({ "flags": flag_map, "filtered_signals": signal_map })
}

/// v2's two totals: navsim's per-frame `pdm_score` (EC left out, every row) and, per proposal
/// (PDM-Closed's row excluded), EC and EPDMS with it.
fn extended_outputs(scores: &BatchScores, config: &ScorerConfig) -> (Value, Value) {
    let without: Vec<_> =
        scores.proposals.iter().map(|p| ProposalMetrics { two_frame_extended_comfort: None, ..p.clone() }).collect();
    let without_ec = aggregate(without, config).score;
    let proposals = &scores.proposals[1..];
    let ec: Vec<Value> =
        proposals.iter().map(|p| p.two_frame_extended_comfort.map_or(Value::Null, |v| json!(v))).collect();
    (json!(without_ec), json!({ "two_frame_extended_comfort": ec, "epdms": scores.score[1..] }))
}

fn compare(differences: &mut Vec<Difference>, key: &str, expected: Option<&Value>, actual: &Value, tolerance: f64) {
    if let Some(expected) = expected.filter(|v| !v.is_null()) {
        differences.push(Difference { key: key.to_string(), max_abs: max_difference(expected, actual), tolerance });
    }
}

/// Runs PDM-Closed and the proposals of a case in the given modes.
pub fn check(case: &Case, modes: &[Normalisation]) -> CheckReport {
    let closed_config = PdmClosedConfig { scorer: case.config, ..Default::default() };
    let closed = plan(&case.scene, &closed_config);
    let observation = case.scene.logged_observation();
    let doc = &case.document;
    let mut differences = Vec::new();

    let unrolled: Vec<Vec<crate::state::State>> =
        closed.unroll.states.iter().map(|s| s[..crate::state::NUM_STATES].to_vec()).collect();
    let closed_metrics = metrics_json(&closed.scores);
    let pdm_closed = json!({
        "proposal_lateral_idx": closed.unroll.lateral_idx,
        "proposal_longitudinal_idx": closed.unroll.longitudinal_idx,
        "target_velocities": closed.unroll.target_velocities,
        "idm_unrolled_states": unrolled,
        "simulated_states": states_json(&closed.simulated),
        "metrics": closed_metrics,
        "selected_proposal": closed.selected,
        "trajectory_states_51": closed.trajectory_51,
    });
    let expected_closed = doc.get("pdm_closed");
    if let Some(e) = expected_closed {
        for key in ["idm_unrolled_states", "simulated_states", "trajectory_states_51"] {
            compare(&mut differences, &format!("pdm_closed.{key}"), e.get(key), &pdm_closed[key], TOLERANCE);
        }
        compare(
            &mut differences,
            "pdm_closed.selected_proposal",
            e.get("selected_proposal"),
            &pdm_closed["selected_proposal"],
            0.0,
        );
        if let Some(m) = e.get("metrics") {
            differences.extend(compare_metrics("pdm_closed.metrics", m, &closed_metrics, TOLERANCE));
        }
        // v2 cases keep the planner's 15 totals only.
        compare(&mut differences, "pdm_closed.scores", e.get("scores"), &json!(closed.scores.score), TOLERANCE);
    }

    let mut outputs = serde_json::Map::new();
    let mut intermediate = Value::Null;
    for mode in modes {
        let evaluation = evaluate(&case.scene, &observation, &closed.states_41, &case.proposals, case.config, *mode);
        let mut metrics = metrics_json(&evaluation.scores);
        match mode {
            Normalisation::Batch if case.config.extended => {
                let (without_ec, proposals_only) = extended_outputs(&evaluation.scores, &case.config);
                metrics["epdms_without_ec"] = without_ec;
                let expected = doc.pointer("/outputs/batch");
                if let Some(e) = expected.and_then(|e| e.get("metrics")) {
                    differences.extend(compare_metrics("outputs.batch.metrics", e, &metrics, TOLERANCE));
                }
                if let Some(e) = expected.and_then(|e| e.get("proposals_only")) {
                    differences.extend(compare_metrics("outputs.batch.proposals_only", e, &proposals_only, TOLERANCE));
                }
                outputs.insert("batch".into(), json!({ "metrics": metrics, "proposals_only": proposals_only }));
                intermediate = json!({
                    "interpolated_states": states_json(&evaluation.interpolated),
                    "simulated_states": states_json(&evaluation.simulated),
                    "previous_frame_simulated_states": states_json(&evaluation.previous_simulated),
                });
                if let Some(e) = doc.get("intermediate") {
                    for key in ["interpolated_states", "simulated_states", "previous_frame_simulated_states"] {
                        let (expected, ours) = (e.get(key), &intermediate[key]);
                        compare(&mut differences, &format!("intermediate.{key}"), expected, ours, TOLERANCE);
                    }
                }
            }
            Normalisation::Batch => {
                let detail = comfort_detail(&evaluation.simulated);
                let expected = doc.pointer("/outputs/batch");
                if let Some(e) = expected.and_then(|e| e.get("metrics")) {
                    differences.extend(compare_metrics("outputs.batch.metrics", e, &metrics, TOLERANCE));
                }
                if let Some(e) = expected.and_then(|e| e.get("comfort_detail")) {
                    compare(
                        &mut differences,
                        "outputs.batch.comfort_detail.flags",
                        e.get("flags"),
                        &detail["flags"],
                        0.0,
                    );
                    // The signals are rounded to 8 decimals; a value within 1e-16 of a rounding
                    // boundary may land one unit of the 8th decimal apart.
                    compare(
                        &mut differences,
                        "outputs.batch.comfort_detail.filtered_signals",
                        e.get("filtered_signals"),
                        &detail["filtered_signals"],
                        SIGNAL_TOLERANCE,
                    );
                }
                outputs.insert("batch".into(), json!({ "metrics": metrics, "comfort_detail": detail }));
                intermediate = json!({
                    "interpolated_states": states_json(&evaluation.interpolated),
                    "simulated_states": states_json(&evaluation.simulated),
                });
                if let Some(e) = doc.get("intermediate") {
                    for key in ["interpolated_states", "simulated_states"] {
                        compare(
                            &mut differences,
                            &format!("intermediate.{key}"),
                            e.get(key),
                            &intermediate[key],
                            TOLERANCE,
                        );
                    }
                }
            }
            Normalisation::Pairwise => {
                if let Some(e) = doc.pointer("/outputs/pairwise_with_pdm_closed") {
                    differences.extend(compare_metrics("outputs.pairwise_with_pdm_closed", e, &metrics, TOLERANCE));
                }
                outputs.insert("pairwise_with_pdm_closed".into(), metrics);
            }
        }
    }
    let output = json!({
        "name": case.name,
        "navsim_version": case.navsim_version,
        "proposal_names": case.proposal_names,
        "pdm_closed": pdm_closed,
        "intermediate": intermediate,
        "outputs": outputs,
    });
    CheckReport { output, differences }
}
