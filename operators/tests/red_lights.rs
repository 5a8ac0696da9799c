//! NAVSIM v2's traffic-light compliance on a real log: the NGSIM Lankershim scenario
//! USA_Lanker-1_11 (CommonRoad, 2020a) carries its signal programs. Seen from each of its
//! vehicles, the scoring scene holds the red on-route connectors of the log's time; scored under
//! EPDMS, some vocabulary trajectories enter one while it is red (TLC = 0), and the same scenes
//! without the signal table give TLC = 1 throughout. (Seen from vehicle 1, approaching a red
//! connector, 69 of 256 sampled entries enter it from step 0 and 149 from step 16; vehicle 0
//! is inside a connector whose light is red, so every entry fails.)

use operators::ingest::{IngestOptions, ingest_dir};
use operators::pdm_scene::{MapContext, scene_at, with_intersection_areas};
use pdm::scene::{Normalisation, evaluate_scores};
use pdm::scorer::ScorerConfig;

#[test]
fn a_logged_approach_to_a_red_light_fails_tlc_and_only_with_the_signals() {
    let data = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../data/commonroad");
    let ingested = ingest_dir(&data, &IngestOptions::default()).unwrap();
    let map = "commonroad:USA_Lanker-1_11_T-1";
    let scene = ingested.scenes.iter().find(|s| s.map_id == map).expect("the Lankershim log");
    let lanes: Vec<_> = ingested.lanes.iter().filter(|l| l.map_id == map).cloned().collect();
    let areas: Vec<_> = ingested.drivable_areas.iter().filter(|a| a.map_id == map).cloned().collect();
    let lights: Vec<_> = ingested.traffic_lights.iter().filter(|l| l.map_id == map).cloned().collect();
    let with_signals = MapContext::new(&lanes, &areas).with_traffic_lights(&lights);
    let without = MapContext::new(&lanes, &areas);
    let vocabulary = pdm::vocab::from_npy(
        &std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../data/vocab/hydra_8192.npy"),
    )
    .unwrap();
    let proposals: Vec<_> = vocabulary.iter().step_by(32).copied().collect();
    let config = ScorerConfig::navsim_v2_epdms();
    let (mut scenes_with_red, mut failing) = (0, 0);
    for ego in 0..scene.tracks.len() {
        // The log is 1.7 s long: every 0.4 s of each track.
        for step in (0..scene.num_steps as usize).step_by(4) {
            let Ok(lit) = scene_at(scene, ego, step, &with_signals) else { continue };
            if lit.extended.red_lights.is_empty() {
                continue;
            }
            scenes_with_red += 1;
            let score = |s: &pdm::scene::Scene| {
                let s = with_intersection_areas(s.clone());
                let closed = pdm::pdm_closed::plan(
                    &s,
                    &pdm::pdm_closed::PdmClosedConfig { scorer: config, ..Default::default() },
                );
                evaluate_scores(
                    &s,
                    &s.logged_observation(),
                    &closed.states_41,
                    &proposals,
                    config,
                    Normalisation::Batch,
                )
            };
            let red = score(&lit);
            let tlc_failures = red.proposals[1..].iter().filter(|p| p.traffic_light_compliance == 0.0).count();
            failing += tlc_failures;
            // The same scene without signal states: the same sub-scores, TLC 1 everywhere.
            let dark = scene_at(scene, ego, step, &without).unwrap();
            assert!(dark.extended.red_lights.is_empty());
            let unlit = score(&dark);
            assert!(unlit.proposals.iter().all(|p| p.traffic_light_compliance == 1.0));
            for (a, b) in red.proposals.iter().zip(&unlit.proposals) {
                assert_eq!(a.no_at_fault_collisions, b.no_at_fault_collisions);
                assert_eq!(a.lane_keeping, b.lane_keeping);
            }
            if scenes_with_red >= 12 && failing > 0 {
                return;
            }
        }
    }
    assert!(scenes_with_red > 0, "no scene of the log sees a red on-route connector");
    assert!(failing > 0, "{scenes_with_red} scenes with red lights, no trajectory entering one");
}
