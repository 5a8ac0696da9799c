//! Temporary probe: score every shared case with its given PDM-Closed row.
use pdm::case;
use pdm::scene::{Normalisation, evaluate};
use pdm::state::NUM_STATES;

fn shared(rel: &str) -> std::path::PathBuf {
    std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/spec/pdm_cases").join(rel)
}

#[test]
fn probe() {
    for name in ["empty_road.v1.1.json", "slow_lead_vehicle.v1.1.json", "static_obstacle.v1.1.json", "empty_road.v1.0.json", "slow_lead_vehicle.v1.0.json", "static_obstacle.v1.0.json", "random/random_000.v1.1.json", "random/random_001.v1.1.json", "random/random_002.v1.1.json", "random/random_003.v1.1.json", "random/random_004.v1.1.json", "random/random_005.v1.1.json", "random/random_006.v1.1.json", "random/random_007.v1.1.json"] {
        let c = case::read(&shared(name)).unwrap();
        let doc = &c.document;
        let interp: Vec<Vec<Vec<f64>>> = serde_json::from_value(doc["intermediate"]["interpolated_states"].clone()).unwrap();
        let reference: [[f64; 11]; NUM_STATES] = std::array::from_fn(|t| std::array::from_fn(|k| interp[0][t][k]));
        let obs = c.scene.logged_observation();
        let ev = evaluate(&c.scene, &obs, &reference, &c.proposals, c.config, Normalisation::Batch);
        let ours = case::states_json(&ev.interpolated);
        let d = case::max_difference(&doc["intermediate"]["interpolated_states"], &ours);
        let s = case::max_difference(&doc["intermediate"]["simulated_states"], &case::states_json(&ev.simulated));
        println!("{name}: interpolated {d:?} simulated {s:?}");
        let m = case::metrics_json(&ev.scores);
        for diff in case::compare_metrics("batch", &doc["outputs"]["batch"]["metrics"], &m, 1e-9) {
            if !diff.ok() { println!("   {diff:?}"); }
        }
        let ev = evaluate(&c.scene, &obs, &reference, &c.proposals, c.config, Normalisation::Pairwise);
        let m = case::metrics_json(&ev.scores);
        for diff in case::compare_metrics("pairwise", &doc["outputs"]["pairwise_with_pdm_closed"], &m, 1e-9) {
            if !diff.ok() { println!("   {diff:?}"); }
        }
    }
}
