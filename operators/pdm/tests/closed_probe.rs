use pdm::case;
use pdm::pdm_closed::{PdmClosedConfig, plan};
#[test]
fn closed_probe() {
    let only = std::env::var("PDM_CASE").ok();
    for name in ["empty_road.v1.1.json", "slow_lead_vehicle.v1.1.json", "static_obstacle.v1.1.json", "static_obstacle.v1.0.json", "random/random_000.v1.1.json", "random/random_001.v1.1.json", "random/random_002.v1.1.json", "random/random_003.v1.1.json", "random/random_004.v1.1.json", "random/random_005.v1.1.json", "random/random_006.v1.1.json", "random/random_007.v1.1.json"] {
        if only.as_deref().is_some_and(|o| !name.contains(o)) { continue; }
        let p = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/spec/pdm_cases").join(name);
        let c = case::read(&p).unwrap();
        let doc = &c.document["pdm_closed"];
        let config = PdmClosedConfig { scorer: c.config, ..Default::default() };
        let r = plan(&c.scene, &config);
        let unrolled: Vec<Vec<[f64; 11]>> = r.unroll.states.iter().map(|s| s[..41].to_vec()).collect();
        let du = case::max_difference(&doc["idm_unrolled_states"], &serde_json::json!(unrolled));
        let ds = case::max_difference(&doc["simulated_states"], &case::states_json(&r.simulated));
        let dt = case::max_difference(&doc["trajectory_states_51"], &serde_json::json!(r.trajectory_51));
        let d41 = case::max_difference(&c.document["intermediate"]["interpolated_states"][0], &serde_json::json!(r.states_41.to_vec()));
        println!("{name}: unrolled {du:?} sim {ds:?} traj {dt:?} row0 {d41:?} selected {} vs {}", r.selected, doc["selected_proposal"]);
        let m = case::metrics_json(&r.scores);
        for diff in case::compare_metrics("closed", &doc["metrics"], &m, 1e-9) { if !diff.ok() { println!("   {diff:?}"); } }
        if du.unwrap_or(1.0) > 1e-9 {
            let exp: Vec<Vec<Vec<f64>>> = serde_json::from_value(doc["idm_unrolled_states"].clone()).unwrap();
            'o: for p in 0..15 { for t in 0..41 { for k in 0..3 { if (exp[p][t][k] - unrolled[p][t][k]).abs() > 1e-9 { println!("   first unroll diff p{p} t{t} k{k}: {} vs {}", unrolled[p][t][k], exp[p][t][k]); break 'o; } } } }
        }
    }
}
