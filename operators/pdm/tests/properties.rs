//! Properties of the scorer over random scenes and vocabulary proposals, and its answers to
//! bad input.

use pdm::geometry::Aabb;
use pdm::map::{Layer, MapPolygon};
use pdm::observation::{AgentTrack, ObjectType, from_logged_tracks};
use pdm::reach::{Candidates, FEW_OBJECTS, MAX_NEAR_OBJECTS, ObjectReach};
use pdm::scene::{Normalisation, Proposal, Scene, evaluate, evaluate_scores, validate_proposal};
use pdm::scorer::{BatchScores, ScorerConfig, ScoringContext, aggregate, score_proposal};
use pdm::simulate::{SimulatorConfig, simulate};
use pdm::state::{STATE_SIZE, State, Vehicle, ego_coords_with, idx};
use pdm::trajectory::proposal_states;
use proptest::prelude::*;

/// `streamed` with each proposal's open several-lanes steps settled from `settled`'s, which
/// settles every step and agrees on each step both settle.
fn settled_from(streamed: &BatchScores, settled: &BatchScores) -> Result<BatchScores, TestCaseError> {
    let mut out = streamed.clone();
    prop_assert_eq!(out.proposals.len(), settled.proposals.len());
    for (p, s) in out.proposals.iter_mut().zip(&settled.proposals) {
        prop_assert!(s.ego_area_multiple_lanes.is_settled());
        p.ego_area_multiple_lanes = p
            .ego_area_multiple_lanes
            .settled_from(&s.ego_area_multiple_lanes)
            .ok_or_else(|| TestCaseError::fail("a step both settle differs"))?;
    }
    Ok(out)
}

fn vocabulary() -> &'static [Proposal] {
    static VOCAB: std::sync::OnceLock<Vec<Proposal>> = std::sync::OnceLock::new();
    VOCAB.get_or_init(|| {
        let path = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../data/vocab/hydra_8192.npy");
        pdm::vocab::from_npy(&path).expect("the shipped vocabulary")
    })
}

fn scene(speed: f64, agents: Vec<AgentTrack>) -> Scene {
    let rect = |y0: f64, y1: f64| vec![[-60.0, y0], [260.0, y0], [260.0, y1], [-60.0, y1]];
    let mut ego: State = [0.0; STATE_SIZE];
    ego[idx::VX] = speed;
    Scene {
        ego,
        ego_time_us: 0,
        map_polygons: vec![
            MapPolygon::new("rb", Layer::Roadblock, rect(-5.25, 5.25)),
            MapPolygon::new("right", Layer::Lane, rect(-5.25, -1.75)),
            MapPolygon::new("ego", Layer::Lane, rect(-1.75, 1.75)),
            MapPolygon::new("left", Layer::Lane, rect(1.75, 5.25)),
            MapPolygon::new("box", Layer::Intersection, vec![[40.0, -5.25], [60.0, -5.25], [60.0, 5.25], [40.0, 5.25]]),
        ],
        route_lane_ids: vec!["ego".into(), "right".into()],
        centerline_xyh: (0..=600).map(|i| [-50.0 + 0.5 * i as f64, 0.0, 0.0]).collect(),
        speed_limit_mps: Some(15.0),
        agents,
        vehicle: Vehicle::PACIFICA,
        extended: Default::default(),
    }
}

const TYPES: [ObjectType; 5] = [
    ObjectType::Vehicle,
    ObjectType::Pedestrian,
    ObjectType::Bicycle,
    ObjectType::TrafficCone,
    ObjectType::GenericObject,
];

fn agents() -> impl Strategy<Value = Vec<AgentTrack>> {
    prop::collection::vec((0usize..5, -20.0..80.0f64, -6.0..6.0f64, -12.0..12.0f64, -3.0..3.0f64, 0usize..6), 0..12)
        .prop_map(|specs| {
            specs
                .into_iter()
                .enumerate()
                .map(|(i, (kind, x, y, vx, vy, start))| {
                    let object_type = TYPES[kind];
                    let (vx, vy) = if object_type.is_agent() { (vx, vy) } else { (0.0, 0.0) };
                    AgentTrack {
                        token: format!("a{i}"),
                        object_type,
                        length: if object_type == ObjectType::Vehicle { 4.5 } else { 0.8 },
                        width: if object_type == ObjectType::Vehicle { 2.0 } else { 0.8 },
                        height: 1.5,
                        // Some tracks start late: absent before their first sample.
                        states: (start..=10)
                            .map(|j| {
                                let t = 0.5 * j as f64;
                                [t, x + vx * t, y + vy * t, vy.atan2(vx.max(1e-9)), vx, vy]
                            })
                            .collect(),
                    }
                })
                .collect()
        })
}

fn proposals() -> impl Strategy<Value = Vec<Proposal>> {
    prop::collection::vec(0usize..8192, 2..12).prop_map(|ids| ids.into_iter().map(|i| vocabulary()[i]).collect())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, ..ProptestConfig::default() })]

    #[test]
    fn scores_lie_in_their_ranges(speed in 0.0..15.0f64, agents in agents(), proposals in proposals()) {
        let scene = scene(speed, agents);
        let observation = from_logged_tracks(&scene.agents);
        let reference = proposal_states(&scene.ego, 0, &proposals[0]);
        let s = evaluate(&scene, &observation, &reference, &proposals, ScorerConfig::default(), Normalisation::Batch).scores;
        for (i, p) in s.proposals.iter().enumerate() {
            prop_assert!([0.0, 0.5, 1.0].contains(&p.no_at_fault_collisions));
            prop_assert!([0.0, 1.0].contains(&p.drivable_area_compliance));
            prop_assert!([0.0, 0.5, 1.0].contains(&s.driving_direction_compliance[i]));
            prop_assert!([0.0, 1.0].contains(&p.time_to_collision_within_bound));
            prop_assert!([0.0, 1.0].contains(&p.comfort));
            prop_assert!((0.0..=1.0).contains(&s.ego_progress[i]));
            prop_assert!((0.0..=1.0).contains(&s.score[i]));
            prop_assert!(p.progress_raw_m >= 0.0);
        }
    }

    #[test]
    fn permuting_the_agents_changes_nothing(speed in 0.0..15.0f64, agents in agents(), proposals in proposals(), seed in 0u64..1000) {
        let a = scene(speed, agents.clone());
        let mut shuffled = agents;
        // A deterministic permutation from the seed.
        let n = shuffled.len();
        for i in 0..n {
            let j = ((seed as usize).wrapping_mul(2654435761).wrapping_add(i * 40503)) % n.max(1);
            shuffled.swap(i, j);
        }
        let b = scene(speed, shuffled);
        let reference = proposal_states(&a.ego, 0, &proposals[0]);
        let sa = evaluate(&a, &from_logged_tracks(&a.agents), &reference, &proposals, ScorerConfig::default(), Normalisation::Batch).scores;
        let sb = evaluate(&b, &from_logged_tracks(&b.agents), &reference, &proposals, ScorerConfig::default(), Normalisation::Batch).scores;
        prop_assert_eq!(sa.score, sb.score);
        for (x, y) in sa.proposals.iter().zip(&sb.proposals) {
            prop_assert_eq!(x.no_at_fault_collisions, y.no_at_fault_collisions);
            prop_assert_eq!(x.time_to_collision_within_bound, y.time_to_collision_within_bound);
            prop_assert_eq!(x.collision_time_idx, y.collision_time_idx);
            prop_assert_eq!(x.ttc_time_idx, y.ttc_time_idx);
        }
    }

    #[test]
    fn batch_and_single_scoring_agree_under_the_same_normaliser(speed in 0.0..15.0f64, agents in agents(), proposals in proposals()) {
        let scene = scene(speed, agents);
        let observation = from_logged_tracks(&scene.agents);
        let map = scene.drivable_map();
        let centerline = scene.centerline();
        let config = ScorerConfig::default();
        let ctx = ScoringContext { observation: &observation, map: &map, centerline: &centerline, vehicle: scene.vehicle, config, extended: &pdm::extended::ExtendedContext::NONE, start_progress: None, reach: None };
        let simulated: Vec<_> = proposals
            .iter()
            .map(|p| simulate(&scene.ego, &proposal_states(&scene.ego, 0, p), &scene.vehicle, &SimulatorConfig::default()))
            .collect();
        let batch = aggregate(simulated.iter().map(|s| score_proposal(&ctx, s)).collect(), &config);
        let normaliser = batch.proposals.iter().zip(&batch.multiplicative_product).map(|(p, m)| p.progress_raw_m * m).fold(f64::NEG_INFINITY, f64::max);
        for (i, s) in simulated.iter().enumerate() {
            let alone = score_proposal(&ctx, s);
            prop_assert_eq!(&alone, &batch.proposals[i]);
            if normaliser > config.progress_distance_threshold {
                let ep = alone.progress_raw_m * batch.multiplicative_product[i] / normaliser;
                prop_assert!((ep - batch.ego_progress[i]).abs() < 1e-15);
            }
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]

    /// NC and TTC testing the few objects within a proposal's reach directly, or following
    /// them object by object, give the scores of every query walking the grid, bit for bit,
    /// wherever the agents are; with at most `MAX_NEAR_OBJECTS` agents every stretch of steps
    /// takes the direct path, with at most `FEW_OBJECTS` the objects go one by one.
    #[test]
    fn the_objects_reach_changes_no_score(
        speed in 0.0..15.0f64,
        agents in agents(),
        ids in prop::collection::vec(0usize..8192, 24..48),
        extended in any::<bool>(),
    ) {
        let scene = scene(speed, agents);
        let observation = from_logged_tracks(&scene.agents);
        let reach = ObjectReach::new(&observation).expect("one box per object and step");
        let map = scene.drivable_map();
        let centerline = scene.centerline();
        let config = if extended { ScorerConfig::navsim_v2_epdms() } else { ScorerConfig::default() };
        let plain = ScoringContext { observation: &observation, map: &map, centerline: &centerline, vehicle: scene.vehicle, config, extended: &pdm::extended::ExtendedContext::NONE, start_progress: None, reach: None };
        let direct = ScoringContext { reach: Some(&reach), ..plain };
        for i in ids {
            let states = simulate(&scene.ego, &proposal_states(&scene.ego, 0, &vocabulary()[i]), &scene.vehicle, &SimulatorConfig::default());
            prop_assert_eq!(score_proposal(&direct, &states), score_proposal(&plain, &states));
            if scene.agents.len() <= MAX_NEAR_OBJECTS {
                let ego_aabbs = std::array::from_fn(|t| {
                    let s = &states[t];
                    Aabb::of(&ego_coords_with(s[idx::X], s[idx::Y], s[idx::HEADING], s[idx::HEADING].sin_cos(), &scene.vehicle)[..4])
                });
                let candidates = Candidates::for_proposal(&observation, Some(&reach), &config, &states, &ego_aabbs);
                prop_assert!(candidates.direct_stretches() > 0);
                // With at most FEW_OBJECTS agents NC and TTC go object by object.
                prop_assert!(candidates.few_objects().is_some() || scene.agents.len() > FEW_OBJECTS);
            }
        }
    }
}

#[test]
fn bad_input_is_a_clear_error() {
    let mut nan = vocabulary()[3];
    nan[7][1] = f64::NAN;
    let error = validate_proposal(0, &nan).unwrap_err().to_string();
    assert!(error.contains("non-finite"), "{error}");
    let short: Vec<[f64; 3]> = vocabulary()[3][..39].to_vec();
    assert!(validate_proposal(1, &short).unwrap_err().to_string().contains("39 poses"));

    let mut empty = scene(5.0, vec![]);
    empty.map_polygons.clear();
    assert!(empty.validate().unwrap_err().to_string().contains("no polygons"));
    let mut flat = scene(5.0, vec![]);
    flat.centerline_xyh = vec![[0.0, 0.0, 0.0], [0.0, 0.0, 0.0]];
    assert!(flat.validate().unwrap_err().to_string().contains("zero length"));
    let mut nan_ego = scene(5.0, vec![]);
    nan_ego.ego[idx::X] = f64::NAN;
    assert!(nan_ego.validate().is_err());

    // A case file with a proposal of the wrong length is refused with the proposal named.
    let case =
        std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../tests/pdm_cases/static_obstacle.v1.1.json");
    let mut document: serde_json::Value = serde_json::from_slice(&std::fs::read(case).unwrap()).unwrap();
    document["inputs"]["proposals_local_xyh"][2].as_array_mut().unwrap().pop();
    let error = pdm::case::parse(document).unwrap_err().to_string();
    assert!(error.contains("proposal 2 has 39 poses"), "{error}");
    assert!(pdm::case::parse(serde_json::json!({"inputs": {}})).is_err());
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 6, ..ProptestConfig::default() })]

    /// Large batches take the map's rasters and, streamed, chunks of proposals simulated four
    /// in lockstep (a prepared vocabulary or not): the scores stay those of the plain polygon
    /// tests on the kept states, bit for bit.
    #[test]
    fn streamed_and_rastered_scoring_equals_the_plain_scoring(
        speed in 0.0..15.0f64,
        agents in agents(),
        ids in prop::collection::vec(0usize..8192, 140..300),
        pairwise in any::<bool>(),
        // At 0 every sample falls on its knot; µs since the epoch round apart (another
        // sampling plan, another set of the vocabulary's fits).
        ego_time_us in prop_oneof![Just(0i64), 1_600_000_000_000_000..1_700_000_000_000_000i64],
    ) {
        let mut scene = scene(speed, agents);
        scene.ego_time_us = ego_time_us;
        let proposals: Vec<Proposal> = ids.into_iter().map(|i| vocabulary()[i]).collect();
        let observation = from_logged_tracks(&scene.agents);
        let reference = proposal_states(&scene.ego, ego_time_us, &proposals[0]);
        let mode = if pairwise { Normalisation::Pairwise } else { Normalisation::Batch };
        let config = ScorerConfig::default();
        let kept = evaluate(&scene, &observation, &reference, &proposals, config, mode);
        let streamed = evaluate_scores(&scene, &observation, &reference, &proposals, config, mode);
        // Streamed scoring leaves several-lanes steps open that only a lane polygon test
        // settles; every sub-score and every step it settled are the kept scoring's.
        let settled = settled_from(&streamed, &kept.scores)?;
        prop_assert_eq!(&kept.scores, &settled);
        let vocabulary = pdm::vocab::Vocabulary::new(proposals.clone());
        let prepared = pdm::scene::evaluate_vocabulary(&scene, &observation, &reference, &vocabulary, config, mode);
        prop_assert_eq!(&prepared, &streamed);
        let map = scene.drivable_map();
        let centerline = scene.centerline();
        let ctx = ScoringContext { observation: &observation, map: &map, centerline: &centerline, vehicle: scene.vehicle, config, extended: &pdm::extended::ExtendedContext::NONE, start_progress: None, reach: None };
        let plain = aggregate(kept.simulated.iter().map(|s| score_proposal(&ctx, s)).collect(), &config);
        if !pairwise {
            prop_assert_eq!(&plain, &settled);
        }
    }
}
