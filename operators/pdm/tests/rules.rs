//! Each scoring rule in isolation, on small hand-built scenes (`docs/spec/pdm.md` §4).

use pdm::comfort;
use pdm::map::{Layer, MapPolygon};
use pdm::observation::{AgentTrack, ObjectType, from_logged_tracks};
use pdm::scene::{Normalisation, Proposal, Scene, evaluate};
use pdm::scorer::ScorerConfig;
use pdm::state::{NUM_STATES, STATE_SIZE, State, Vehicle, idx};
use pdm::trajectory::proposal_states;

/// A straight two-lane road along +x: the ego lane y ∈ [−1.75, 1.75] (on the route) and a
/// left lane y ∈ [1.75, 5.25], both under one roadblock.
fn road(ego_y: f64, speed: f64, agents: Vec<AgentTrack>) -> Scene {
    let rect = |y0: f64, y1: f64| vec![[-60.0, y0], [260.0, y0], [260.0, y1], [-60.0, y1]];
    let mut ego: State = [0.0; STATE_SIZE];
    ego[idx::Y] = ego_y;
    ego[idx::VX] = speed;
    Scene {
        ego,
        ego_time_us: 0,
        map_polygons: vec![
            MapPolygon::new("roadblock", Layer::Roadblock, rect(-1.75, 5.25)),
            MapPolygon::new("lane_ego", Layer::Lane, rect(-1.75, 1.75)),
            MapPolygon::new("lane_left", Layer::Lane, rect(1.75, 5.25)),
        ],
        route_lane_ids: vec!["lane_ego".into()],
        centerline_xyh: (0..=600).map(|i| [-50.0 + 0.5 * i as f64, 0.0, 0.0]).collect(),
        speed_limit_mps: Some(15.0),
        agents,
        vehicle: Vehicle::PACIFICA,
        extended: Default::default(),
    }
}

/// A proposal at constant speed with a lateral profile `y(t)` relative to the start.
fn proposal(speed: f64, lateral: impl Fn(f64) -> f64) -> Proposal {
    std::array::from_fn(|k| {
        let t = 0.1 * (k + 1) as f64;
        [speed * t, lateral(t), 0.0]
    })
}

/// An agent moving at constant velocity from (x, y) for 5 s.
#[allow(clippy::too_many_arguments)]
fn agent(token: &str, kind: ObjectType, x: f64, y: f64, vx: f64, vy: f64, length: f64, width: f64) -> AgentTrack {
    let heading = if vx == 0.0 && vy == 0.0 { 0.0 } else { vy.atan2(vx) };
    AgentTrack {
        token: token.into(),
        object_type: kind,
        length,
        width,
        height: 1.5,
        states: (0..=10)
            .map(|j| {
                let t = 0.5 * j as f64;
                [t, x + vx * t, y + vy * t, heading, vx, vy]
            })
            .collect(),
    }
}

/// Scores `proposals` against the scene with PDM-Closed's row replaced by the first proposal
/// (the rules do not depend on the reference).
fn score(scene: &Scene, proposals: &[Proposal], config: ScorerConfig) -> pdm::scorer::BatchScores {
    let observation = from_logged_tracks(&scene.agents);
    let reference = proposal_states(&scene.ego, 0, &proposals[0]);
    let evaluation = evaluate(scene, &observation, &reference, proposals, config, Normalisation::Batch);
    let mut scores = evaluation.scores;
    scores.proposals.remove(0);
    scores.driving_direction_compliance.remove(0);
    scores.multiplicative_product.remove(0);
    scores.ego_progress.remove(0);
    scores.score.remove(0);
    scores
}

#[test]
fn rear_end_hit_on_the_ego_is_not_at_fault() {
    // A faster car from behind drives into the ego: ACTIVE_REAR, ignored.
    let scene = road(0.0, 8.0, vec![agent("rear", ObjectType::Vehicle, -10.0, 0.0, 14.0, 0.0, 4.5, 2.0)]);
    let s = score(&scene, &[proposal(8.0, |_| 0.0)], ScorerConfig::default());
    assert_eq!(s.proposals[0].no_at_fault_collisions, 1.0);
}

#[test]
fn a_stopped_ego_is_never_at_fault() {
    let scene = road(0.0, 0.0, vec![agent("hitter", ObjectType::Vehicle, 20.0, 0.0, -8.0, 0.0, 4.5, 2.0)]);
    let s = score(&scene, &[proposal(0.0, |_| 0.0)], ScorerConfig::default());
    assert_eq!(s.proposals[0].no_at_fault_collisions, 1.0);
    // The same hit on a moving ego (front collision) is at fault.
    let moving = road(0.0, 5.0, vec![agent("hitter", ObjectType::Vehicle, 25.0, 0.0, -8.0, 0.0, 4.5, 2.0)]);
    let s = score(&moving, &[proposal(5.0, |_| 0.0)], ScorerConfig::default());
    assert_eq!(s.proposals[0].no_at_fault_collisions, 0.0);
    assert!(s.proposals[0].collision_time_idx.is_some());
}

#[test]
fn hitting_a_static_object_scores_one_half() {
    let scene = road(0.0, 10.0, vec![agent("cone", ObjectType::GenericObject, 25.0, 0.0, 0.0, 0.0, 1.0, 1.0)]);
    let s = score(&scene, &[proposal(10.0, |_| 0.0)], ScorerConfig::default());
    assert_eq!(s.proposals[0].no_at_fault_collisions, 0.5);
    assert_eq!(s.multiplicative_product[0], 0.5);
    // A stopped vehicle is an agent: NC = 0.
    let scene = road(0.0, 10.0, vec![agent("parked", ObjectType::Vehicle, 25.0, 0.0, 0.0, 0.0, 4.5, 2.0)]);
    assert_eq!(
        score(&scene, &[proposal(10.0, |_| 0.0)], ScorerConfig::default()).proposals[0].no_at_fault_collisions,
        0.0
    );
}

#[test]
fn a_lateral_hit_is_at_fault_only_while_straddling_lanes() {
    // A car alongside, overlapping the ego's left side, both at 10 m/s.
    let alongside = |ego_y: f64, agent_y: f64| {
        road(ego_y, 10.0, vec![agent("side", ObjectType::Vehicle, 1.461, agent_y, 10.0, 0.0, 4.0, 2.0)])
    };
    // Ego inside its lane (y ∈ [−1.15, 1.15]); the car reaches y = 1.0: lateral, single lane.
    let s = score(&alongside(0.0, 2.0), &[proposal(10.0, |_| 0.0)], ScorerConfig::default());
    assert_eq!(s.proposals[0].no_at_fault_collisions, 1.0, "single lane: not at fault");
    assert_eq!(s.proposals[0].ego_area_multiple_lanes.at(0), Some(false));
    // Ego straddling the lane line (y ∈ [−0.15, 2.15]): the same contact is at fault.
    let s = score(&alongside(1.0, 3.0), &[proposal(10.0, |_| 0.0)], ScorerConfig::default());
    assert_eq!(s.proposals[0].ego_area_multiple_lanes.at(0), Some(true));
    assert_eq!(s.proposals[0].no_at_fault_collisions, 0.0, "multiple lanes: at fault");
}

#[test]
fn an_agent_ahead_within_a_second_breaks_ttc() {
    let scene = road(0.0, 10.0, vec![agent("slow", ObjectType::Vehicle, 16.0, 0.0, 6.0, 0.0, 4.5, 2.0)]);
    let s = score(&scene, &[proposal(10.0, |_| 0.0)], ScorerConfig::default());
    assert_eq!(s.proposals[0].time_to_collision_within_bound, 0.0);
    // Far enough ahead and as fast: no infraction.
    let scene = road(0.0, 10.0, vec![agent("away", ObjectType::Vehicle, 40.0, 0.0, 10.0, 0.0, 4.5, 2.0)]);
    assert_eq!(
        score(&scene, &[proposal(10.0, |_| 0.0)], ScorerConfig::default()).proposals[0].time_to_collision_within_bound,
        1.0
    );
}

#[test]
fn an_off_road_corner_fails_dac() {
    let scene = road(0.0, 8.0, vec![]);
    // Swerving right by 2 m puts the right corners below y = −1.75.
    let s =
        score(&scene, &[proposal(8.0, |t| -2.0 * (t / 4.0).min(1.0)), proposal(8.0, |_| 0.0)], ScorerConfig::default());
    assert_eq!(s.proposals[0].drivable_area_compliance, 0.0);
    assert!(s.proposals[0].ego_area_non_drivable.iter().any(|b| *b));
    assert_eq!(s.proposals[1].drivable_area_compliance, 1.0);
}

#[test]
fn oncoming_progress_thresholds_of_ddc() {
    // Driving in the left lane, which is not on the route: every step counts as oncoming.
    let ddc = |speed: f64| {
        let scene = road(3.5, speed, vec![]);
        score(&scene, &[proposal(speed, |_| 0.0)], ScorerConfig::default()).proposals[0].driving_direction_compliance
    };
    // The window holds 11 samples, i.e. 1.1 s of travel: 1.7 m/s → 1.87 m, 1.9 → 2.09 m.
    assert_eq!(ddc(1.7), 1.0, "1.87 m oncoming in the window");
    assert_eq!(ddc(1.9), 0.5, "2.09 m");
    assert_eq!(ddc(5.3), 0.5, "5.83 m");
    assert_eq!(ddc(5.6), 0.0, "6.16 m");
    // v1.1 reports DDC without weighting it; the paper's formula multiplies by it.
    let scene = road(3.5, 6.1, vec![]);
    let p = [proposal(6.1, |_| 0.0)];
    assert!(score(&scene, &p, ScorerConfig::default()).score[0] > 0.0);
    assert_eq!(score(&scene, &p, ScorerConfig::paper()).score[0], 0.0);
}

/// 41 states with the given per-step acceleration and heading.
fn states(ax: impl Fn(f64) -> f64, ay: impl Fn(f64) -> f64, heading: impl Fn(f64) -> f64) -> [State; NUM_STATES] {
    std::array::from_fn(|k| {
        let t = 0.1 * k as f64;
        let mut s = [0.0; STATE_SIZE];
        s[idx::AX] = ax(t);
        s[idx::AY] = ay(t);
        s[idx::HEADING] = heading(t);
        s
    })
}

fn flags(s: &[State; NUM_STATES]) -> comfort::ComfortFlags {
    comfort::flags(&comfort::signals(s))
}

#[test]
fn each_comfort_bound_just_inside_and_outside() {
    let zero = |_: f64| 0.0;
    // [lon accel, lat accel, jerk magnitude, lon jerk, yaw accel, yaw rate]
    assert!(flags(&states(|_| 2.39, zero, zero))[0]);
    assert!(!flags(&states(|_| 2.41, zero, zero))[0]);
    assert!(flags(&states(|_| -4.04, zero, zero))[0]);
    assert!(!flags(&states(|_| -4.06, zero, zero))[0]);
    assert!(flags(&states(zero, |_| 4.88, zero))[1]);
    assert!(!flags(&states(zero, |_| 4.90, zero))[1]);
    // A linear acceleration ramp j·t: the window-8 filter shifts its interior half a sample, so
    // the quadratic fit behind the jerk peaks at 1.0507 j; ramps just under and over the bound.
    let peak = 1.050_737_69;
    assert!(flags(&states(|t| (4.13 / peak - 0.005) * t - 8.0, zero, zero))[3]);
    assert!(!flags(&states(|t| (4.13 / peak + 0.005) * t - 8.0, zero, zero))[3]);
    // Jerk magnitude on |a| of a lateral ramp (no longitudinal jerk at all).
    assert!(flags(&states(zero, |t| 1.0 + (8.37 / peak - 0.005) * t, zero))[2]);
    assert!(!flags(&states(zero, |t| 1.0 + (8.37 / peak + 0.005) * t, zero))[2]);
    assert!(flags(&states(zero, zero, |t| 0.94 * t))[5]);
    assert!(!flags(&states(zero, zero, |t| 0.96 * t))[5]);
    assert!(flags(&states(zero, zero, |t| 0.5 * 1.92 * t * t - 0.95 * t))[4]);
    assert!(!flags(&states(zero, zero, |t| 0.5 * 1.94 * t * t - 0.95 * t))[4]);
}

#[test]
fn ep_normalises_by_the_best_progress_of_the_batch() {
    let scene = road(0.0, 10.0, vec![]);
    let s = score(&scene, &[proposal(10.0, |_| 0.0), proposal(5.0, |_| 0.0)], ScorerConfig::default());
    let raw: Vec<f64> = s.proposals.iter().map(|p| p.progress_raw_m).collect();
    assert!(raw[0] > raw[1] && raw[1] > 5.0);
    // The batch also holds the reference row (a copy of the first proposal).
    assert!((s.ego_progress[0] - 1.0).abs() < 1e-12);
    assert!((s.ego_progress[1] - raw[1] / raw[0]).abs() < 1e-12);
}
