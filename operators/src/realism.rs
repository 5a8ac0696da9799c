//! Realism of decoded scenes against real logged scenes (`docs/spec/lctgen.md` §7).
//!
//! The protocol is LCTGen's reconstruction test: a 5 s window of a real log is encoded into z
//! (the ego frame at the window's first step, LCTGen's action labelling), decoded again on the
//! region cropped around the real ego, and the decoded agents are compared with the real ones:
//! MMD (Gaussian kernel, mean-squared-distance bandwidth, biased estimator, one value per
//! window, mean over windows) on frame-0 position, heading in [0, 2π), velocity vector and
//! size; and ADE / FDE after Hungarian matching of frame-0 positions, each trajectory in its
//! own frame-0 frame, mean over matched pairs.

use pathfinding::kuhn_munkres::kuhn_munkres;
use pathfinding::matrix::Matrix;
use schemas::{RegionRow, SceneRow};

use crate::decode::{DecodedAgent, STEPS};
use crate::geom::{Pose2, wrap_angle};
use crate::lane_index::LaneIndex;
use crate::z::{Action, AgentVector, Bins, Direction, MAX_AGENTS, MapVector, Quadrant, Z};

/// One agent of a real window, in the ego frame at the window's first step.
#[derive(Debug, Clone, PartialEq)]
pub struct WindowAgent {
    pub length_m: f64,
    pub width_m: f64,
    pub x: Vec<f64>,
    pub y: Vec<f64>,
    pub heading: Vec<f64>,
    /// Velocity at step 0, ego frame.
    pub vx0: f64,
    pub vy0: f64,
    pub valid: Vec<bool>,
}

/// A 50-step window of a real scene: the ego first, then the vehicles near it.
#[derive(Debug, Clone, PartialEq)]
pub struct RealWindow {
    pub scene_id: String,
    pub map_id: String,
    /// The track the window is seen from (the scene's ego unless more viewpoints were asked).
    pub viewpoint_track_id: String,
    pub start_step: usize,
    /// The ego's pose at the first step, map frame: the frame of `agents`.
    pub ego_pose: Pose2,
    pub agents: Vec<WindowAgent>,
}

/// The fold (of `folds`) a scene's windows are held out in: a hash of its id, so the folds of
/// `collisiongen realism` and of the learned generator's training are the same.
pub fn fold_of(scene_id: &str, folds: u64) -> u64 {
    let mut hasher = blake3::Hasher::new();
    hasher.update(scene_id.as_bytes());
    hasher.update(&[0]);
    let digest = hasher.finalize();
    u64::from_be_bytes(digest.as_bytes()[..8].try_into().expect("8 bytes")) % folds.max(1)
}

/// Cuts non-overlapping 50-step windows from a 10 Hz scene, each seen from up to `viewpoints`
/// vehicles valid throughout it: the scene's ego first, then the other vehicles in track order.
/// Agents are the vehicles valid at the first step within `radius_m` of the viewpoint, nearest
/// first, at most 31 besides it.
///
/// Why more than one viewpoint: most logged scenes here (NGSIM, CommonRoad) were filmed from
/// above, so no vehicle is "the" ego and each fully observed one is as good a centre as the
/// one ingest picked; LCTGen's single-ego windows are `viewpoints = 1`.
pub fn real_windows(scene: &SceneRow, radius_m: f64, viewpoints: usize) -> Vec<RealWindow> {
    real_windows_every(scene, radius_m, viewpoints, STEPS)
}

/// [`real_windows`] starting every `stride_steps` (overlapping windows when it is below 50):
/// the learned generator's training windows.
pub fn real_windows_every(scene: &SceneRow, radius_m: f64, viewpoints: usize, stride_steps: usize) -> Vec<RealWindow> {
    if (scene.dt_s - 0.1).abs() > 1e-6 || scene.ego_index < 0 || stride_steps == 0 {
        return Vec::new();
    }
    let ego_index = scene.ego_index as usize;
    let steps = scene.num_steps as usize;
    let mut windows = Vec::new();
    let mut t0 = 0;
    while t0 + STEPS <= steps {
        let observed_throughout =
            |track: &schemas::TrackRow| track.valid.get(t0..t0 + STEPS).is_some_and(|v| v.iter().all(|v| *v));
        let centres = std::iter::once(ego_index)
            .chain((0..scene.tracks.len()).filter(|&i| i != ego_index && scene.tracks[i].object_type == "VEHICLE"))
            .filter(|&i| scene.tracks.get(i).is_some_and(observed_throughout))
            .take(viewpoints);
        for centre in centres {
            windows.push(window_around(scene, centre, t0, radius_m));
        }
        t0 += stride_steps;
    }
    windows
}

/// The window from `t0` in the frame of track `centre` at `t0`.
fn window_around(scene: &SceneRow, centre: usize, t0: usize, radius_m: f64) -> RealWindow {
    let ego = &scene.tracks[centre];
    let pose = Pose2::new(ego.x[t0], ego.y[t0], ego.heading[t0]);
    let take = |track: &schemas::TrackRow| {
        let range = t0..t0 + STEPS;
        let local: Vec<[f64; 2]> = range.clone().map(|k| pose.to_local([track.x[k], track.y[k]])).collect();
        let (c, s) = (pose.heading.cos(), pose.heading.sin());
        WindowAgent {
            length_m: track.length_m,
            width_m: track.width_m,
            x: local.iter().map(|p| p[0]).collect(),
            y: local.iter().map(|p| p[1]).collect(),
            heading: range.clone().map(|k| wrap_angle(track.heading[k] - pose.heading)).collect(),
            vx0: c * track.vx[t0] + s * track.vy[t0],
            vy0: -s * track.vx[t0] + c * track.vy[t0],
            valid: track.valid[range].to_vec(),
        }
    };
    let mut others: Vec<(f64, WindowAgent)> = scene
        .tracks
        .iter()
        .enumerate()
        .filter(|(i, t)| *i != centre && t.object_type == "VEHICLE" && t.valid[t0])
        .map(|(_, t)| take(t))
        .map(|a| (a.x[0].hypot(a.y[0]), a))
        .filter(|(d, _)| *d <= radius_m)
        .collect();
    others.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut agents = vec![take(ego)];
    agents.extend(others.into_iter().take(MAX_AGENTS - 1).map(|(_, a)| a));
    RealWindow {
        scene_id: scene.scene_id.clone(),
        map_id: scene.map_id.clone(),
        viewpoint_track_id: ego.track_id.clone(),
        start_step: t0,
        ego_pose: pose,
        agents,
    }
}

/// The region a window is decoded on: the crop around its ego's first pose, on the lane
/// nearest to it (none when the map has no lane there).
pub fn window_region(
    window: &RealWindow,
    lanes: &[schemas::LaneRow],
    index: &LaneIndex,
    vectors: &crate::regions::MapVectors,
    params: &crate::regions::RegionParams,
) -> Option<RegionRow> {
    let pose = window.ego_pose;
    let nearest = index.nearest([pose.x, pose.y])?;
    vectors.crop(pose, lanes[nearest.segment.tag.lane].lane_id, params)
}

/// LCTGen's action labels of one agent (spec §1 "Action labelling"): frames 0, 10, …, 40 of
/// its own frame-0 frame, one action per second. Decision: validity is checked at frame
/// 10·(i+1), not LCTGen's frame i+1 (a quirk the spec flags).
pub fn label_actions(agent: &WindowAgent) -> [Option<Action>; 4] {
    let own = Pose2::new(agent.x[0], agent.y[0], agent.heading[0]);
    let point = |k: usize| own.to_local([agent.x[k], agent.y[k]]);
    let mut previous_angle = 0.0;
    let mut previous_speed = agent.vx0.hypot(agent.vy0);
    std::array::from_fn(|i| {
        let (a, b) = (point(10 * i), point(10 * (i + 1)));
        let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
        let angle = dy.atan2(dx).to_degrees();
        let (deg, speed) = (angle - previous_angle, dx.hypot(dy));
        let accel = speed - previous_speed;
        previous_angle = angle;
        previous_speed = speed;
        if !agent.valid[(10 * (i + 1)).min(agent.valid.len() - 1)] {
            return None;
        }
        Some(if speed <= 1.0 {
            Action::Stop
        } else if deg.abs() >= 3.0 {
            match (deg.abs() >= 12.0, deg > 0.0) {
                (true, true) => Action::TurnLeft,
                (true, false) => Action::TurnRight,
                (false, true) => Action::LeftLaneChange,
                (false, false) => Action::RightLaneChange,
            }
        } else if accel >= 0.5 {
            Action::Accelerate
        } else if accel <= -1.0 {
            Action::Decelerate
        } else {
            Action::KeepSpeed
        })
    })
}

/// z's row of one agent of a window (`index` 0 is the ego): quadrant, distance, direction and
/// speed at the first step in the ego's frame, and the labelled actions.
pub fn encode_agent(index: usize, a: &WindowAgent, bins: Bins) -> AgentVector {
    let (x, y) = (a.x[0], a.y[0]);
    let quadrant = (index > 0).then_some(match (x > 0.0, y > 0.0) {
        (true, true) => Quadrant::FrontLeft,
        (false, true) => Quadrant::BackLeft,
        (false, false) => Quadrant::BackRight,
        (true, false) => Quadrant::FrontRight,
    });
    let direction = Direction::of_relative_heading(a.heading[0]);
    AgentVector {
        quadrant,
        distance_bin: if index == 0 { 0 } else { bins.distance_bin(x.hypot(y)).min(bins.max_distance_bin()) },
        direction: if index == 0 { Direction::Same } else { direction },
        speed_bin: bins.speed_bin(a.vx0.hypot(a.vy0)).min(bins.max_speed_bin()),
        actions: label_actions(a),
    }
}

/// z of a real window: each agent's row ([`encode_agent`]); the map vector is the region's.
pub fn encode_window(window: &RealWindow, map: MapVector, bins: Bins) -> Z {
    let agents = window.agents.iter().enumerate().map(|(i, a)| encode_agent(i, a, bins)).collect();
    Z { agents, map, bins }
}

impl WindowAgent {
    /// A decoded agent seen from the decoded ego's pose at the first step, as a window agent.
    pub fn from_decoded(agent: &DecodedAgent, ego: &DecodedAgent) -> Self {
        let pose = Pose2::new(ego.x[0], ego.y[0], ego.heading[0]);
        let local: Vec<[f64; 2]> = (0..agent.x.len()).map(|k| pose.to_local([agent.x[k], agent.y[k]])).collect();
        let (c, s) = (pose.heading.cos(), pose.heading.sin());
        WindowAgent {
            length_m: agent.length_m,
            width_m: agent.width_m,
            x: local.iter().map(|p| p[0]).collect(),
            y: local.iter().map(|p| p[1]).collect(),
            heading: agent.heading.iter().map(|h| wrap_angle(h - pose.heading)).collect(),
            vx0: c * agent.vx[0] + s * agent.vy[0],
            vy0: -s * agent.vx[0] + c * agent.vy[0],
            valid: vec![true; agent.x.len()],
        }
    }
}

/// Biased MMD² with LCTGen's single Gaussian kernel and mean-squared-distance bandwidth.
pub fn mmd(real: &[Vec<f64>], generated: &[Vec<f64>]) -> f64 {
    let all: Vec<&Vec<f64>> = real.iter().chain(generated).collect();
    let n = all.len();
    if real.is_empty() || generated.is_empty() || n < 2 {
        return f64::NAN;
    }
    let d = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum::<f64>();
    let total: f64 = (0..n).flat_map(|i| (0..n).map(move |j| (i, j))).map(|(i, j)| d(all[i], all[j])).sum();
    let bandwidth = total / (n * n - n) as f64;
    let k = |a: &[f64], b: &[f64]| if bandwidth > 0.0 { (-d(a, b) / bandwidth).exp() } else { 1.0 };
    let mean = |xs: &[Vec<f64>], ys: &[Vec<f64>]| {
        xs.iter().flat_map(|x| ys.iter().map(move |y| k(x, y))).sum::<f64>() / (xs.len() * ys.len()) as f64
    };
    mean(real, real) + mean(generated, generated) - 2.0 * mean(real, generated)
}

/// The four MMD features of one set of agents at frame 0.
fn features(agents: &[(f64, f64, f64, f64, f64, f64, f64)]) -> [Vec<Vec<f64>>; 4] {
    let tau = std::f64::consts::TAU;
    [
        agents.iter().map(|a| vec![a.0, a.1]).collect(),
        agents.iter().map(|a| vec![a.2.rem_euclid(tau)]).collect(),
        agents.iter().map(|a| vec![a.3, a.4]).collect(),
        agents.iter().map(|a| vec![a.5, a.6]).collect(),
    ]
}

/// Realism of one window: four MMD values and the (ADE, FDE) of every matched pair.
#[derive(Debug, Clone, PartialEq)]
pub struct WindowRealism {
    /// Position, heading, velocity, size.
    pub mmd: [f64; 4],
    pub displacement: Vec<(f64, f64)>,
}

/// Compares decoded agents (in the same ego frame as the window) with the real ones.
pub fn window_realism(window: &RealWindow, generated: &[DecodedAgent]) -> WindowRealism {
    let real_rows: Vec<_> =
        window.agents.iter().map(|a| (a.x[0], a.y[0], a.heading[0], a.vx0, a.vy0, a.length_m, a.width_m)).collect();
    let generated_rows: Vec<_> =
        generated.iter().map(|a| (a.x[0], a.y[0], a.heading[0], a.vx[0], a.vy[0], a.length_m, a.width_m)).collect();
    let (r, g) = (features(&real_rows), features(&generated_rows));
    let mmd_values = std::array::from_fn(|i| mmd(&r[i], &g[i]));
    WindowRealism { mmd: mmd_values, displacement: matched_displacements(window, generated) }
}

/// How the moving vehicles besides the ego drift across their lanes over the window's first
/// 4 s, real and decoded: the feature the motion modes are fitted on ([`crate::fit::motion`]).
/// Agents whose window leaves its lane are left out, as in the fit.
pub fn lane_drifts(window: &RealWindow, generated: &[DecodedAgent], index: &LaneIndex) -> [Vec<Vec<f64>>; 2] {
    use crate::fit::motion::{KNOT_STEPS, KNOTS, MOVING_MPS, lane_drift};
    let frame = window.ego_pose;
    let in_map = |x: f64, y: f64, heading: f64| (frame.to_global([x, y]), heading + frame.heading);
    let real = window
        .agents
        .iter()
        .skip(1)
        .filter(|a| a.vx0.hypot(a.vy0) >= MOVING_MPS && (0..=KNOTS).all(|i| a.valid[i * KNOT_STEPS]))
        .filter_map(|a| {
            lane_drift(index, |i| in_map(a.x[i * KNOT_STEPS], a.y[i * KNOT_STEPS], a.heading[i * KNOT_STEPS]))
        })
        .map(|d| d.to_vec())
        .collect();
    let decoded = generated
        .iter()
        .filter(|a| a.role != crate::decode::Role::Ego && a.vx[0].hypot(a.vy[0]) >= MOVING_MPS)
        .filter_map(|a| {
            lane_drift(index, |i| in_map(a.x[i * KNOT_STEPS], a.y[i * KNOT_STEPS], a.heading[i * KNOT_STEPS]))
        })
        .map(|d| d.to_vec())
        .collect();
    [real, decoded]
}

/// Hungarian matching on frame-0 distance; ADE over the valid real frames 1..49, FDE at the
/// last valid one, both trajectories in their own frame-0 frame.
fn matched_displacements(window: &RealWindow, generated: &[DecodedAgent]) -> Vec<(f64, f64)> {
    let (n, m) = (window.agents.len(), generated.len());
    if n == 0 || m == 0 {
        return Vec::new();
    }
    // kuhn_munkres maximises integer weights and needs rows ≤ columns: negated millimetres.
    let cost = |i: usize, j: usize| {
        let (a, b) = (&window.agents[i], &generated[j]);
        -((a.x[0] - b.x[0]).hypot(a.y[0] - b.y[0]) * 1000.0).round() as i64
    };
    let pairs: Vec<(usize, usize)> = if n <= m {
        let matrix = Matrix::from_fn(n, m, |(i, j)| cost(i, j));
        kuhn_munkres(&matrix).1.into_iter().enumerate().collect()
    } else {
        let matrix = Matrix::from_fn(m, n, |(j, i)| cost(i, j));
        kuhn_munkres(&matrix).1.into_iter().enumerate().map(|(j, i)| (i, j)).collect()
    };
    pairs
        .into_iter()
        .filter_map(|(i, j)| {
            let (real, generated) = (&window.agents[i], &generated[j]);
            let real_frame = Pose2::new(real.x[0], real.y[0], real.heading[0]);
            let generated_frame = Pose2::new(generated.x[0], generated.y[0], generated.heading[0]);
            let errors: Vec<f64> = (1..STEPS)
                .filter(|&k| real.valid[k])
                .map(|k| {
                    let p = real_frame.to_local([real.x[k], real.y[k]]);
                    let q = generated_frame.to_local([generated.x[k], generated.y[k]]);
                    (p[0] - q[0]).hypot(p[1] - q[1])
                })
                .collect();
            let last = *errors.last()?;
            Some((errors.iter().sum::<f64>() / errors.len() as f64, last))
        })
        .collect()
}

/// The naive baseline: every agent of z placed uniformly on the region's lane vectors (the ego
/// at the origin), heading along its vector, driving straight at its speed bin's value.
pub fn naive_baseline(z: &Z, region: &RegionRow, sizes: &[(f64, f64)], seed: u64) -> Vec<DecodedAgent> {
    use crate::decode::{DT_S, Role};
    use crate::prompts::splitmix;
    let unit = |key: u64| (splitmix(seed, key) >> 11) as f64 / (1u64 << 53) as f64;
    z.agents
        .iter()
        .enumerate()
        .map(|(i, a)| {
            let (x0, y0, heading) = if i == 0 || region.lane_vectors.is_empty() {
                (0.0, 0.0, 0.0)
            } else {
                let v = region.lane_vectors[((unit(4 * i as u64) * region.lane_vectors.len() as f64) as usize)
                    .min(region.lane_vectors.len() - 1)];
                let t = unit(4 * i as u64 + 1);
                (v[0] + t * (v[2] - v[0]), v[1] + t * (v[3] - v[1]), (v[3] - v[1]).atan2(v[2] - v[0]))
            };
            let (length_m, width_m) = if i == 0 || sizes.is_empty() {
                (4.9, 2.0)
            } else {
                sizes[((unit(4 * i as u64 + 2) * sizes.len() as f64) as usize).min(sizes.len() - 1)]
            };
            let speed = z.bins.speed_of(a.speed_bin);
            let (vx, vy) = (speed * heading.cos(), speed * heading.sin());
            DecodedAgent {
                role: if i == 0 { Role::Ego } else { Role::Other },
                length_m,
                width_m,
                x: (0..STEPS).map(|k| x0 + vx * k as f64 * DT_S).collect(),
                y: (0..STEPS).map(|k| y0 + vy * k as f64 * DT_S).collect(),
                heading: vec![heading; STEPS],
                vx: vec![vx; STEPS],
                vy: vec![vy; STEPS],
                start_lane: None,
                z_row: Some(i),
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mmd_is_zero_for_identical_sets_and_grows_with_a_shift() {
        let a: Vec<Vec<f64>> = (0..10).map(|i| vec![i as f64, (i * i) as f64 / 10.0]).collect();
        assert!(mmd(&a, &a).abs() < 1e-12);
        let near: Vec<Vec<f64>> = a.iter().map(|p| vec![p[0] + 0.5, p[1]]).collect();
        let far: Vec<Vec<f64>> = a.iter().map(|p| vec![p[0] + 20.0, p[1]]).collect();
        assert!(mmd(&a, &near) > 0.0 && mmd(&a, &far) > mmd(&a, &near));
    }

    fn lane_track(id: &str, y: f64, observed_steps: usize) -> schemas::TrackRow {
        let steps = 60;
        schemas::TrackRow {
            track_id: id.into(),
            object_type: "VEHICLE".into(),
            source_category: "car".into(),
            length_m: 4.5,
            width_m: 1.8,
            height_m: 1.5,
            x: (0..steps).map(|k| k as f64).collect(),
            y: vec![y; steps],
            heading: vec![0.0; steps],
            vx: vec![10.0; steps],
            vy: vec![0.0; steps],
            valid: (0..steps).map(|k| k < observed_steps).collect(),
        }
    }

    #[test]
    fn windows_are_seen_from_the_ego_first_then_from_fully_observed_vehicles() {
        let scene = SceneRow {
            scene_id: "s".into(),
            map_id: "m".into(),
            source: "commonroad".into(),
            source_file: "s.xml".into(),
            dt_s: 0.1,
            num_steps: 60,
            start_time_s: 0.0,
            step_time_s: (0..60).map(|k| k as f64 * 0.1).collect(),
            ego_index: 1,
            tracks: vec![lane_track("a", 0.0, 60), lane_track("ego", 3.5, 60), lane_track("short", 7.0, 30)],
        };
        let one = real_windows(&scene, 50.0, 1);
        assert_eq!(one.len(), 1);
        assert_eq!(one[0].viewpoint_track_id, "ego");
        // Seen from three, only two qualify: "short" leaves before the window ends.
        let more = real_windows(&scene, 50.0, 3);
        let centres: Vec<&str> = more.iter().map(|w| w.viewpoint_track_id.as_str()).collect();
        assert_eq!(centres, ["ego", "a"]);
        // Each window is in its viewpoint's frame: the other lane is 3.5 m to the right.
        assert!((more[1].agents[0].y[0]).abs() < 1e-12);
        assert!(more[1].agents.iter().any(|a| (a.y[0] - 3.5).abs() < 1e-12));
    }

    fn straight(speed: f64, turn_rate: f64) -> WindowAgent {
        let mut heading = 0.0f64;
        let (mut x, mut y) = (0.0, 0.0);
        let (mut xs, mut ys, mut hs) = (vec![], vec![], vec![]);
        for _ in 0..STEPS {
            xs.push(x);
            ys.push(y);
            hs.push(heading);
            x += speed * 0.1 * heading.cos();
            y += speed * 0.1 * heading.sin();
            heading += turn_rate * 0.1;
        }
        WindowAgent {
            length_m: 4.5,
            width_m: 1.9,
            x: xs,
            y: ys,
            heading: hs,
            vx0: speed,
            vy0: 0.0,
            valid: vec![true; STEPS],
        }
    }

    #[test]
    fn actions_follow_lctgen_labelling() {
        assert_eq!(label_actions(&straight(10.0, 0.0)), [Some(Action::KeepSpeed); 4]);
        assert_eq!(label_actions(&straight(0.5, 0.0)), [Some(Action::Stop); 4]);
        // 0.5 rad/s ≈ 28.6° per second: a turn every second.
        assert_eq!(label_actions(&straight(8.0, 0.5))[1..], [Some(Action::TurnLeft); 3]);
        assert_eq!(label_actions(&straight(8.0, -0.5))[1..], [Some(Action::TurnRight); 3]);
        let mut gone = straight(10.0, 0.0);
        gone.valid[25..].iter_mut().for_each(|v| *v = false);
        assert_eq!(label_actions(&gone), [Some(Action::KeepSpeed), Some(Action::KeepSpeed), None, None]);
    }

    #[test]
    fn windows_encode_into_z_in_the_ego_frame() {
        let ego = straight(10.0, 0.0);
        let mut oncoming = straight(7.6, 0.0);
        // 12 m ahead, 3.5 m to the left, heading back towards the ego.
        for k in 0..STEPS {
            oncoming.x[k] = 12.0 - 0.76 * k as f64;
            oncoming.y[k] = 3.5;
            oncoming.heading[k] = std::f64::consts::PI;
        }
        oncoming.vx0 = -7.6;
        let window = RealWindow {
            scene_id: "s".into(),
            map_id: "m".into(),
            viewpoint_track_id: "ego".into(),
            start_step: 0,
            ego_pose: Pose2::new(0.0, 0.0, 0.0),
            agents: vec![ego, oncoming],
        };
        let map = MapVector {
            same_direction_lanes: 1,
            opposite_direction_lanes: 1,
            perpendicular_up_lanes: 0,
            perpendicular_down_lanes: 0,
            intersection_distance_bin: -1,
            ego_lane: 1,
        };
        let z = encode_window(&window, map, Bins::TEXT);
        assert!(z.validate().is_ok());
        assert_eq!(z.agents[0].quadrant, None);
        assert_eq!(z.agents[0].speed_bin, 4); // 10 m/s in 2.5 m/s bins
        let v2 = z.agents[1];
        assert_eq!(v2.quadrant, Some(Quadrant::FrontLeft));
        assert_eq!(v2.direction, Direction::Opposite);
        assert_eq!(v2.distance_bin, 2); // 12.5 m in 5 m bins
        assert_eq!(v2.speed_bin, 3);
        assert_eq!(v2.actions, [Some(Action::KeepSpeed); 4]);
    }
}
