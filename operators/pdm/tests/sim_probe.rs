use pdm::case;
use pdm::scene::{Normalisation, evaluate};
use pdm::state::NUM_STATES;
#[test]
fn sim_probe() {
    let p = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/spec/pdm_cases/empty_road.v1.1.json");
    let c = case::read(&p).unwrap();
    let doc = &c.document;
    let interp: Vec<Vec<Vec<f64>>> = serde_json::from_value(doc["intermediate"]["interpolated_states"].clone()).unwrap();
    let sim: Vec<Vec<Vec<f64>>> = serde_json::from_value(doc["intermediate"]["simulated_states"].clone()).unwrap();
    let reference: [[f64; 11]; NUM_STATES] = std::array::from_fn(|t| std::array::from_fn(|k| interp[0][t][k]));
    let obs = c.scene.logged_observation();
    let ev = evaluate(&c.scene, &obs, &reference, &c.proposals, c.config, Normalisation::Batch);
    for p in 0..ev.simulated.len() {
        let mut first = None;
        let mut worst = 0.0f64;
        for t in 0..41 { for k in 0..11 { let d = (ev.simulated[p][t][k]-sim[p][t][k]).abs(); worst = worst.max(d); if d > 1e-9 && first.is_none() { first = Some((t,k)); } } }
        println!("p{p} worst {worst:e} first {first:?}");
        if let Some((t, _)) = first { println!("  ours {:?}\n  navs {:?}\n  prev ours {:?}\n  prev navs {:?}", ev.simulated[p][t], sim[p][t], ev.simulated[p][t-1], sim[p][t-1]); }
    }
}
