//! Scoring scene after scene with the ego's part carried (`pdm::carry`) gives the bits of
//! scoring every scene afresh, on the real scenes of `tests/pdm_cases/real` whose objects are
//! moved, removed or kept, under NAVSIM v1.1 and v2's EPDMS.

use pdm::carry::{Next, VocabularyScorer};
use pdm::map::DrivableMap;
use pdm::observation::AgentTrack;
use pdm::scene::{Normalisation, Scene, evaluate_vocabulary_on};
use pdm::scorer::{BatchScores, ScorerConfig};
use pdm::state::idx;
use pdm::vocab::{Vocabulary, from_npy};

fn repository() -> std::path::PathBuf {
    std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// Every other proposal of the Hydra vocabulary (4,096: enough of them reach the objects).
fn vocabulary() -> Vocabulary {
    let proposals = from_npy(&repository().join("data/vocab/hydra_8192.npy")).unwrap();
    Vocabulary::new(proposals.into_iter().step_by(2).collect())
}

/// The real scenes: the logged Argoverse 2 scene and three generated intersection candidates.
fn real_scenes() -> Vec<Scene> {
    let dir = repository().join("tests/pdm_cases/real");
    let mut files: Vec<_> = std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().path()).collect();
    files.sort();
    files.iter().map(|f| pdm::case::read(f).unwrap().scene).collect()
}

/// The scene with every object moved by (dx, dy) metres.
fn moved(scene: &Scene, dx: f64, dy: f64) -> Scene {
    let mut scene = scene.clone();
    for agent in &mut scene.agents {
        for state in &mut agent.states {
            state[1] += dx;
            state[2] += dy;
        }
    }
    scene
}

fn without_objects(scene: &Scene) -> Scene {
    Scene { agents: Vec::<AgentTrack>::new(), ..scene.clone() }
}

/// Scores exactly as a run does: PDM-Closed planned on the scene's map, then the vocabulary.
fn score(
    scene: &Scene,
    vocabulary: &Vocabulary,
    config: ScorerConfig,
    carrier: Option<(&mut VocabularyScorer, Next)>,
) -> BatchScores {
    score_on(&scene.drivable_map_for_proposals(vocabulary), scene, vocabulary, config, carrier)
}

/// [`score`] on a given map.
fn score_on(
    map: &DrivableMap,
    scene: &Scene,
    vocabulary: &Vocabulary,
    config: ScorerConfig,
    carrier: Option<(&mut VocabularyScorer, Next)>,
) -> BatchScores {
    let closed = pdm::pdm_closed::plan_on(scene, &Default::default(), map);
    let observation = scene.logged_observation();
    let reference = &closed.states_41;
    match carrier {
        Some((carrier, next)) => carrier.score(map, scene, &observation, reference, Normalisation::Batch, next),
        None => evaluate_vocabulary_on(map, scene, &observation, reference, vocabulary, config, Normalisation::Batch),
    }
}

/// Bit for bit: `Debug` writes every float's shortest round trip, -0.0 and NaN included.
fn bits(scores: &BatchScores) -> String {
    format!("{scores:?}")
}

#[test]
fn carried_scores_are_the_scores_afresh() {
    let vocabulary = vocabulary();
    for config in [ScorerConfig::default(), ScorerConfig::navsim_v2_epdms()] {
        for (s, scene) in real_scenes().iter().enumerate() {
            let nudged = {
                let mut scene = scene.clone();
                scene.ego[idx::X] = scene.ego[idx::X].next_up();
                scene
            };
            let sequence = [
                (scene.clone(), Next::SameEgo),
                (moved(scene, 1.5, -0.8), Next::SameEgo),
                (moved(scene, -2.0, 1.0), Next::SameEgo),
                (without_objects(scene), Next::SameEgo),
                // One ulp of the ego's x is another ego: scored afresh, nothing carried.
                (nudged, Next::Other),
            ];
            let mut carrier = VocabularyScorer::new(&vocabulary, config);
            let mut fresh = Vec::new();
            for (k, (variant, next)) in sequence.iter().enumerate() {
                let expected = score(variant, &vocabulary, config, None);
                let carried = score(variant, &vocabulary, config, Some((&mut carrier, *next)));
                assert!(bits(&expected) == bits(&carried), "scene {s}, variant {k}, {config:?}: carried scores differ");
                assert_eq!(carrier.scenes_carried(), k.min(3) as u64, "scene {s}, variant {k}");
                fresh.push(expected);
            }
            assert!(!carrier.carries(), "Next::Other keeps nothing");
            // The objects matter to these scenes, so the carried part met other NC and TTC.
            {
                let collisions = |b: &BatchScores| -> Vec<(f64, f64)> {
                    b.proposals.iter().map(|m| (m.no_at_fault_collisions, m.time_to_collision_within_bound)).collect()
                };
                assert_ne!(collisions(&fresh[0]), collisions(&fresh[3]), "scene {s}: the objects decide nothing");
                assert_ne!(
                    collisions(&fresh[0]),
                    collisions(&fresh[1]),
                    "scene {s}: moving the objects changes nothing"
                );
            }
        }
    }
}

/// A scene whose ego differs from the carried one is scored afresh even where the caller said
/// it would be the same (the key decides, not the caller).
#[test]
fn a_wrong_promise_costs_time_not_bits() {
    let vocabulary = vocabulary();
    let scenes = real_scenes();
    let config = ScorerConfig::default();
    let mut carrier = VocabularyScorer::new(&vocabulary, config);
    for (s, scene) in scenes.iter().enumerate() {
        let expected = score(scene, &vocabulary, config, None);
        let carried = score(scene, &vocabulary, config, Some((&mut carrier, Next::SameEgo)));
        assert!(bits(&expected) == bits(&carried), "scene {s}");
    }
    assert_eq!(carrier.scenes_carried(), 0);
    assert!(carrier.carries());
}

/// A scene that builds the map of the one before (`Scene::builds_the_map_of`: the polygons,
/// the route lanes and the ego's pose) scores on that scene's map as on its own, whatever its
/// objects, its ego's speed or its centerline; one ulp of the pose, of a polygon's point or a
/// route lane fewer is another map.
#[test]
fn a_kept_map_scores_as_the_scenes_own() {
    let vocabulary = vocabulary();
    for config in [ScorerConfig::default(), ScorerConfig::navsim_v2_epdms()] {
        for (s, scene) in real_scenes().iter().enumerate() {
            let kept = scene.drivable_map_for_proposals(&vocabulary);
            let faster = {
                let mut scene = moved(scene, 1.5, -0.8);
                scene.ego[idx::VX] += 1.0;
                scene.centerline_xyh.pop();
                scene
            };
            for (k, variant) in [moved(scene, -2.0, 1.0), without_objects(scene), faster].iter().enumerate() {
                assert!(variant.builds_the_map_of(scene), "scene {s}, variant {k}");
                let on_kept = score_on(&kept, variant, &vocabulary, config, None);
                let on_own = score(variant, &vocabulary, config, None);
                assert!(
                    bits(&on_kept) == bits(&on_own),
                    "scene {s}, variant {k}, {config:?}: the kept map scores otherwise"
                );
            }
        }
    }
    let scene = &real_scenes()[0];
    let mut nudged_ego = scene.clone();
    nudged_ego.ego[idx::HEADING] = nudged_ego.ego[idx::HEADING].next_up();
    let mut nudged_polygon = scene.clone();
    nudged_polygon.map_polygons[0].ring[0][1] = nudged_polygon.map_polygons[0].ring[0][1].next_down();
    let mut fewer_route_lanes = scene.clone();
    fewer_route_lanes.route_lane_ids.pop();
    for (k, other) in [nudged_ego, nudged_polygon, fewer_route_lanes].iter().enumerate() {
        assert!(!other.builds_the_map_of(scene), "variant {k} builds another map");
    }
}
