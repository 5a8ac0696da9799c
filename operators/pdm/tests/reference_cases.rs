//! Every shared NAVSIM reference case reproduces, from its inputs alone, in both modes.

use pdm::check::check;
use pdm::scene::Normalisation;

fn cases_dir() -> std::path::PathBuf {
    // NAVSIM's own outputs, kept in the repository (tests/pdm_cases/README.md says how they
    // were made).
    std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../tests/pdm_cases")
}

fn all_cases() -> Vec<std::path::PathBuf> {
    let mut files = Vec::new();
    for dir in [cases_dir(), cases_dir().join("random")] {
        for entry in std::fs::read_dir(&dir).unwrap_or_else(|e| panic!("{}: {e}", dir.display())) {
            let path = entry.unwrap().path();
            if path.extension().is_some_and(|e| e == "json") {
                files.push(path);
            }
        }
    }
    files.sort();
    files
}

#[test]
fn every_reference_case_reproduces_in_both_modes() {
    let files = all_cases();
    assert!(files.len() >= 14, "found only {} cases", files.len());
    let mut versions = std::collections::BTreeSet::new();
    for file in files {
        let case = pdm::case::read(&file).unwrap();
        versions.insert(case.navsim_version.clone());
        let report = check(&case, &[Normalisation::Batch, Normalisation::Pairwise]);
        assert!(report.differences.len() > 20, "{}: too few compared keys", file.display());
        for d in &report.differences {
            assert!(d.ok(), "{}: {} differs by {:?} (tolerance {})", file.display(), d.key, d.max_abs, d.tolerance);
        }
    }
    assert_eq!(versions.into_iter().collect::<Vec<_>>(), vec!["v1.0".to_string(), "v1.1".to_string()]);
}

/// NAVSIM v2's EPDMS cases (tests/pdm_cases/v2: red lights, lane keeping, history comfort,
/// two-frame extended comfort, seeded random scenes with intersections and agents; v2/real:
/// the logged Argoverse 2 scene with its ego past and previous frame and three generated
/// intersection candidates, scored by navsim v2.2 through tests/pdm_cases/navsim_v2_cases.py):
/// every sub-score, both totals, PDM-Closed's 15 totals and every simulated state, the previous
/// frame's included, reproduce from the inputs alone.
#[test]
fn every_v2_reference_case_reproduces() {
    let mut files = Vec::new();
    for dir in [cases_dir().join("v2"), cases_dir().join("v2/random"), cases_dir().join("v2/real")] {
        for entry in std::fs::read_dir(&dir).unwrap_or_else(|e| panic!("{}: {e}", dir.display())) {
            let path = entry.unwrap().path();
            if path.extension().is_some_and(|e| e == "json") {
                files.push(path);
            }
        }
    }
    files.sort();
    assert_eq!(files.len(), 9, "{files:?}");
    let (mut red_light_failures, mut lane_keeping_failures, mut history_failures, mut ec_failures) = (0, 0, 0, 0);
    for file in files {
        let case = pdm::case::read(&file).unwrap();
        assert!(case.navsim_version.starts_with("v2.") && case.config.extended, "{}", file.display());
        let report = check(&case, &[Normalisation::Batch]);
        let keys: Vec<&str> = report.differences.iter().map(|d| d.key.as_str()).collect();
        // The real scenes' PDM-Closed row is ours (navsim scored the batch behind it); a scene
        // without a previous frame has no EC.
        let real = file.parent().is_some_and(|d| d.ends_with("real"));
        let has_previous_frame = case.scene.extended.previous_ego.is_some();
        for key in [
            "pdm_closed.scores",
            "outputs.batch.metrics.traffic_light_compliance",
            "outputs.batch.metrics.lane_keeping",
            "outputs.batch.metrics.history_comfort",
            "outputs.batch.metrics.epdms_without_ec",
            "outputs.batch.proposals_only.two_frame_extended_comfort",
            "outputs.batch.proposals_only.epdms",
            "intermediate.previous_frame_simulated_states",
        ] {
            let expected = !(real && key.starts_with("pdm_closed"))
                && (has_previous_frame || !(key.contains("proposals_only") || key.contains("previous_frame")));
            if expected {
                assert!(keys.contains(&key), "{}: {key} not compared", file.display());
            }
        }
        for d in &report.differences {
            assert!(d.ok(), "{}: {} differs by {:?} (tolerance {})", file.display(), d.key, d.max_abs, d.tolerance);
        }
        let metrics = &report.output["outputs"]["batch"]["metrics"];
        let zeros = |v: &serde_json::Value| v.as_array().unwrap().iter().filter(|x| x.as_f64() == Some(0.0)).count();
        red_light_failures += zeros(&metrics["traffic_light_compliance"]);
        lane_keeping_failures += zeros(&metrics["lane_keeping"]);
        history_failures += zeros(&metrics["history_comfort"]);
        ec_failures += zeros(&report.output["outputs"]["batch"]["proposals_only"]["two_frame_extended_comfort"]);
    }
    // The cases exercise every new metric both ways, so a metric stuck at 1 cannot pass.
    for (name, failures) in
        [("TLC", red_light_failures), ("LK", lane_keeping_failures), ("HC", history_failures), ("EC", ec_failures)]
    {
        assert!(failures > 0, "no trajectory fails {name}");
    }
}

/// NAVSIM v1.1's own scorer on real scenes (tests/pdm_cases/real: the logged Argoverse 2 scene of
/// `pdm bench` and three generated intersection candidates, exported by `pdm bench --export` and
/// scored by NAVSIM through tests/pdm_speed/navsim_timing.py): ours gives the same numbers.
#[test]
fn navsim_scores_of_real_scenes_reproduce() {
    let mut files: Vec<_> = std::fs::read_dir(cases_dir().join("real")).unwrap().map(|e| e.unwrap().path()).collect();
    files.sort();
    assert_eq!(files.len(), 4, "{files:?}");
    for file in files {
        let case = pdm::case::read(&file).unwrap();
        assert!(case.scene.map_polygons.len() > 100 && case.proposals.len() == 32, "{}", file.display());
        let report = check(&case, &[Normalisation::Batch]);
        assert_eq!(report.differences.len(), 11, "{}: every batch metric compared", file.display());
        for d in &report.differences {
            assert!(d.ok(), "{}: {} differs by {:?} (tolerance {})", file.display(), d.key, d.max_abs, d.tolerance);
        }
    }
}

/// A scene written as a case document (what `pdm bench --export` gives NAVSIM's own code) reads
/// back as the same scene, bit for bit, and scores the same.
#[test]
fn a_scene_written_as_a_case_document_reads_back_unchanged() {
    for file in all_cases().iter().filter(|f| f.to_string_lossy().contains("v1.1")) {
        let case = pdm::case::read(file).unwrap();
        let closed = pdm::pdm_closed::plan(&case.scene, &Default::default());
        let document = pdm::case::scene_document(&case.name, &case.scene, &closed.states_41);
        let text = serde_json::to_string(&document).unwrap();
        let again = pdm::case::parse(serde_json::from_str(&text).unwrap()).unwrap();
        let (a, b) = (&case.scene, &again.scene);
        assert_eq!(a.ego.map(f64::to_bits), b.ego.map(f64::to_bits), "{}", file.display());
        assert_eq!((a.ego_time_us, &a.route_lane_ids, &a.agents), (b.ego_time_us, &b.route_lane_ids, &b.agents));
        assert_eq!(a.centerline_xyh, b.centerline_xyh);
        assert_eq!(a.speed_limit_mps, b.speed_limit_mps);
        assert_eq!(a.map_polygons.len(), b.map_polygons.len());
        for (p, q) in a.map_polygons.iter().zip(&b.map_polygons) {
            assert_eq!((&p.token, p.layer, &p.ring), (&q.token, q.layer, &q.ring));
        }
        assert_eq!(pdm::case::scene_document(&again.name, b, &closed.states_41), document);
        let reference: Vec<Vec<f64>> =
            serde_json::from_value(document["pdm_closed"]["interpolated_states_41"].clone()).unwrap();
        assert_eq!(reference.len(), 41);
        assert!(reference.iter().zip(&closed.states_41).all(|(r, s)| r.as_slice() == s.as_slice()));
    }
}
