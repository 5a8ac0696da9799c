//! CollisionGen on the real regions: decoded strikers collide with the ego from the side the
//! prompt describes, agents lie on lanes, and the same seed gives the same scenario.

use std::collections::BTreeMap;

use collisiongen_tests::shipped;
use operators::decode::{LaneDecoder, Role, SceneDecoder, impact_side};
use operators::interpret::rules::interpret;
use operators::lane_index::LaneIndex;
use operators::prompts::{PromptSet, StrikeDirection, library};
use operators::regions::{RegionParams, enumerate_map_regions};
use schemas::{LaneRow, RegionRow};

fn regions() -> &'static Vec<(RegionRow, Vec<LaneRow>)> {
    static R: std::sync::OnceLock<Vec<(RegionRow, Vec<LaneRow>)>> = std::sync::OnceLock::new();
    R.get_or_init(|| {
        let ingested = shipped();
        let params = RegionParams { spacing_m: 40.0, ..Default::default() };
        let mut out = Vec::new();
        for map in ingested.maps.iter().filter(|m| m.source == "av2") {
            let lanes: Vec<LaneRow> = ingested.lanes_of(&map.map_id).cloned().collect();
            for region in enumerate_map_regions(&map.map_id, &lanes, &params) {
                out.push((region, lanes.clone()));
            }
        }
        out
    })
}

/// The pipeline's decoder: attributes and motion modes fitted on the shipped logs.
fn decoder() -> LaneDecoder {
    let mut lanes_by_map: BTreeMap<String, Vec<LaneRow>> = BTreeMap::new();
    for lane in &shipped().lanes {
        lanes_by_map.entry(lane.map_id.clone()).or_default().push(lane.clone());
    }
    let decoder = LaneDecoder::fitted_on(&shipped().scenes, &lanes_by_map);
    assert!(decoder.attributes.is_some(), "the shipped logs are enough to fit the attribute mixtures");
    assert_eq!(decoder.motion.as_ref().map(|m| m.residuals.len()), Some(12), "and the K′ = 12 motion modes");
    decoder
}

#[test]
fn strikers_hit_from_the_intended_side() {
    let decoder = decoder();
    let prompts = library(PromptSet::Ours, 120, 11);
    let mut outcomes: BTreeMap<&str, (usize, usize)> = BTreeMap::new();
    for (i, prompt) in prompts.iter().enumerate() {
        let interpretation = interpret(&prompt.text).unwrap();
        let pool: Vec<&(RegionRow, Vec<LaneRow>)> =
            regions().iter().filter(|(r, _)| r.has_intersection == prompt.intersection).collect();
        for j in 0..4 {
            let (region, lanes) = pool[(i * 7 + j * 13) % pool.len()];
            let scenario = decoder.decode(&interpretation, region, lanes, (i * 10 + j) as u64).unwrap();
            let striker = &scenario.agents[scenario.striker.unwrap()];
            assert_eq!(striker.role, Role::Striker);
            let hit = impact_side(&scenario.agents[0], striker).is_some_and(|(_, side)| prompt.direction.accepts(side));
            let e = outcomes.entry(prompt.direction.name()).or_default();
            e.0 += hit as usize;
            e.1 += 1;
        }
    }
    for (direction, (hits, total)) in &outcomes {
        let rate = *hits as f64 / *total as f64;
        println!("{direction}: {hits} / {total} = {rate:.2} collide from the intended side");
        assert!(rate >= 0.7, "{direction}: only {rate:.2} of decoded scenarios collide from the intended side");
    }
    assert_eq!(outcomes.len(), StrikeDirection::ALL.len());
}

#[test]
fn decoded_agents_start_on_lanes_and_respect_z() {
    let decoder = decoder();
    let prompt = "The ego drives straight at 10 m/s on a four-lane road. A car from behind at 16 m/s rear-ends the ego after about 3 seconds. Another car drives ahead in the same direction at 10 m/s.";
    let interpretation = interpret(prompt).unwrap();
    assert_eq!(interpretation.z.agents.len(), 3);
    for (region, lanes) in regions().iter().take(30) {
        let scenario = decoder.decode(&interpretation, region, lanes, 5).unwrap();
        let frame = operators::geom::Pose2::new(region.center_x, region.center_y, region.center_heading);
        let index = LaneIndex::build(lanes, |_| true);
        for agent in &scenario.agents {
            let p = frame.to_global([agent.x[0], agent.y[0]]);
            let nearest = index.nearest(p).unwrap();
            assert!(nearest.distance_m < 1.5, "an agent starts {:.2} m off its lane", nearest.distance_m);
        }
        if let Some(other) = scenario.agents.iter().find(|a| a.role == Role::Other) {
            // V3 is ahead, same direction, distance bin 3 (15–20 m) of the 5 m text bins.
            assert!(other.x[0] > 0.0, "V3 must start ahead");
            let d = other.x[0].hypot(other.y[0]);
            assert!((5.0..=30.0).contains(&d), "V3 starts {d:.1} m away");
            // Its speed, drawn from the fitted speed mixture, stays in z's speed bin.
            let bins = interpretation.z.bins;
            let low = interpretation.z.agents[2].speed_bin as f64 * bins.speed_mps;
            let v = other.vx[0].hypot(other.vy[0]);
            assert!(v > low - 0.3 && v < low + bins.speed_mps + 0.3, "V3 drives {v:.2} m/s, bin starts at {low}");
        }
        assert_eq!(decoder.decode(&interpretation, region, lanes, 5).unwrap(), scenario, "same seed, same scenario");
    }
}

#[test]
fn step1_verdicts_join_measures_with_thresholds() {
    use operators::decode::STEPS;
    use operators::step1::{Involvement, Thresholds, measure, verdict};
    let decoder = decoder();
    let interpretation = interpret("The ego drives straight at 10 m/s on a four-lane road. A car from behind at 16 m/s rear-ends the ego after about 3 seconds.").unwrap();
    let (region, lanes) = regions().iter().find(|(r, _)| !r.has_intersection).unwrap();
    let scenario = decoder.decode(&interpretation, region, lanes, 2).unwrap();
    let frame = operators::geom::Pose2::new(region.center_x, region.center_y, region.center_heading);
    let index = LaneIndex::build(lanes, operators::regions::is_vehicle_lane);
    let measures = measure(&scenario, &frame, &index);
    assert_eq!(measures.len(), scenario.agents.len());
    let striker = &measures[1];
    assert!(striker.first_collision_step.is_some_and(|k| k < STEPS));
    // A threshold is applied at verdict time only: tightening it to just below the measured
    // worst deviation rejects, just above passes.
    let worst = measures.iter().map(|m| m.max_lane_deviation_m).fold(0.0, f64::max);
    let worst_heading = measures.iter().map(|m| m.max_heading_deviation_deg).fold(0.0, f64::max);
    let at = |d: f64| Thresholds {
        lane_deviation_m: d,
        heading_deviation_deg: worst_heading + 1.0,
        involvement: Involvement::Striker,
    };
    assert!(verdict(&measures, &at(worst + 1e-9)).passed);
    let rejected = verdict(&measures, &at(worst - 1e-9));
    assert!(!rejected.passed && rejected.reasons[0].contains("strays"));
}

#[test]
fn map_vector_retrieval_finds_roads_like_the_prompts() {
    use operators::retrieval::{rank_regions, region_map_vector};
    let library: Vec<(&RegionRow, operators::z::MapVector)> =
        regions().iter().map(|(r, _)| (r, region_map_vector(r))).collect();
    let crossing = interpret("The ego drives straight at 10 m/s towards an intersection. A car coming from the right at 10 m/s strikes the ego's right side after about 3 seconds.").unwrap();
    let open = interpret("The ego drives straight at 10 m/s on a four-lane road. A car from behind at 16 m/s rear-ends the ego after about 3 seconds.").unwrap();
    assert!(crossing.z.map.has_intersection() && !open.z.map.has_intersection());
    let top = |query: &operators::z::MapVector| -> Vec<operators::z::MapVector> {
        rank_regions(query, &library).into_iter().take(20).map(|(r, _)| region_map_vector(r)).collect()
    };
    // The weighted L1 distance can rank a road without crossing lanes but with the right
    // intersection distance near one with them, so the promise is about shares, not each region.
    let crossing_share = |vs: &[operators::z::MapVector]| {
        vs.iter().filter(|v| v.perpendicular_up_lanes + v.perpendicular_down_lanes > 0).count() as f64 / vs.len() as f64
    };
    let (for_crossing, for_open) = (top(&crossing.z.map), top(&open.z.map));
    println!(
        "share with crossing lanes: {:.2} for the crossing prompt, {:.2} for the open road",
        crossing_share(&for_crossing),
        crossing_share(&for_open)
    );
    assert!(crossing_share(&for_crossing) >= 0.5);
    assert_eq!(crossing_share(&for_open), 0.0);
    for v in &for_open {
        assert!((v.same_direction_lanes - open.z.map.same_direction_lanes).abs() <= 1, "{v:?}");
    }
    // Real regions differ: the library holds more than a handful of distinct vectors.
    let distinct: std::collections::BTreeSet<[i32; 6]> = library.iter().map(|(_, v)| v.to_ints()).collect();
    assert!(distinct.len() > 20, "only {} distinct map vectors", distinct.len());
}

#[test]
fn moving_background_agents_drift_by_their_motion_mode() {
    use operators::fit::motion::{KNOT_S, KNOTS, MotionModes};
    // One mode drifting steadily 0.3 m to the left over 4 s, small enough never to reach the
    // offset clamp from the ±0.3 m uniform across-lane offsets of a decoder without mixtures.
    let drift_per_s = 0.3 / 4.0;
    let mode = MotionModes {
        residuals: vec![std::array::from_fn(|i| drift_per_s * (i + 1) as f64 * KNOT_S)],
        weights: vec![1.0],
        samples: 1,
    };
    assert_eq!(mode.residuals[0][KNOTS - 1], 0.3);
    let plain = LaneDecoder::with_sizes(vec![(4.6, 1.9)]);
    let drifting = plain.clone().with_motion_modes(Some(mode));
    let (mut moving, mut slow) = (0, 0);
    for speed in [10, 1] {
        let prompt = format!(
            "The ego drives straight at 10 m/s on a four-lane road. A car from behind at 16 m/s rear-ends the ego after about 3 seconds. Another car drives ahead in the same direction at {speed} m/s."
        );
        let interpretation = interpret(&prompt).unwrap();
        assert_eq!(interpretation.z.agents[2].actions, [Some(operators::z::Action::KeepSpeed); 4]);
        for (n, (region, lanes)) in regions().iter().take(40).enumerate() {
            let without = plain.decode(&interpretation, region, lanes, n as u64).unwrap();
            let with = drifting.decode(&interpretation, region, lanes, n as u64).unwrap();
            assert_eq!(with.agents.len(), without.agents.len());
            // The ego and the striker follow their paths exactly.
            assert_eq!(with.agents[..2], without.agents[..2]);
            for (a, b) in with.agents.iter().zip(&without.agents).skip(2) {
                let speed = b.vx[0].hypot(b.vy[0]);
                if (1.9..2.1).contains(&speed) {
                    continue; // too close to the threshold to tell from the velocity
                }
                let expected_per_s = if speed >= 2.0 { drift_per_s } else { 0.0 };
                moving += (speed >= 2.0) as usize;
                slow += (speed < 2.0) as usize;
                for k in 0..operators::decode::STEPS {
                    // The drift moves the box along the path's normal: its size is exact, and
                    // it points left of the direction of travel.
                    let (dx, dy) = (a.x[k] - b.x[k], a.y[k] - b.y[k]);
                    let expected = expected_per_s * k as f64 * operators::decode::DT_S;
                    let size = dx.hypot(dy);
                    assert!(
                        (size - expected).abs() < 1e-9,
                        "step {k} at {speed:.1} m/s: {size:.3} m, not {expected:.3}"
                    );
                    let (sin, cos) = b.heading[k].sin_cos();
                    assert!(expected < 0.01 || -dx * sin + dy * cos > 0.0, "step {k}: the drift points right");
                }
            }
        }
    }
    assert!(moving > 10 && slow > 3, "{moving} moving and {slow} slow agents checked");
}
