//! PDM-Closed (`docs/spec/pdm.md` §6): 3 lateral paths × 5 IDM target speeds, unrolled against a
//! constant-velocity forecast, simulated, scored, the best one chosen and unrolled to 5 s.
//! Also [`Path`], NAVSIM's `PDMPath`, and a plain IDM planner along the centerline.

use crate::extended::ExtendedContext;
use crate::geometry::{Aabb, Point, Polyline, convex_distance, convex_intersects, point_segment_distance};
use crate::idm::{IdmPolicy, Leader, step};
use crate::map::DrivableMap;
use crate::observation::{Observation, OccupancyMap, OccupiedBox, TrackedObject, box_corners};
use crate::scene::Scene;
use crate::scorer::{BatchScores, ScorerConfig, ScoringContext, score_batch};
use crate::simulate::{SimulatorConfig, simulate};
use crate::state::{NUM_STATES, STATE_SIZE, State, Vehicle, ego_coords, idx, normalize_angle, unwrap};
use crate::trajectory::{TimedState, sample_41, sample_into};
use crate::trig;

/// NAVSIM's `PDMPath`: a discrete path of (x, y, heading), heading unwrapped, with arc length.
#[derive(Debug, Clone, PartialEq)]
pub struct Path {
    pub xyh: Vec<[f64; 3]>,
    pub line: Polyline,
}

impl Path {
    pub fn new(mut xyh: Vec<[f64; 3]>) -> Self {
        let mut headings: Vec<f64> = xyh.iter().map(|p| p[2]).collect();
        unwrap(&mut headings);
        for (p, h) in xyh.iter_mut().zip(headings) {
            p[2] = h;
        }
        let line = Polyline::new(xyh.iter().map(|p| [p[0], p[1]]).collect());
        Self { xyh, line }
    }

    pub fn length(&self) -> f64 {
        self.line.length()
    }

    /// The path shifted sideways by `offset` (positive to the left), point by point.
    pub fn parallel(&self, offset: f64) -> Path {
        let shifted = self
            .xyh
            .iter()
            .map(|p| {
                let theta = p[2] + std::f64::consts::PI / 2.0;
                [p[0] + trig::cos(theta) * offset, p[1] + trig::sin(theta) * offset, p[2]]
            })
            .collect();
        // NAVSIM builds the parallel path from the original (wrapped) headings; unwrapping the
        // unwrapped ones again is a no-op.
        Path::new(shifted)
    }

    /// (x, y, heading) at arc length `s`, clipped to [1e-5, length] (scipy `interp1d`).
    pub fn interpolate(&self, s: f64) -> [f64; 3] {
        let progress = &self.line.progress;
        let s = s.clamp(1e-5, self.length());
        let hi = progress.partition_point(|&x| x < s).clamp(1, progress.len() - 1);
        let lo = hi - 1;
        let span = progress[hi] - progress[lo];
        let mut out = [0.0; 3];
        for (c, o) in out.iter_mut().enumerate() {
            let slope = (self.xyh[hi][c] - self.xyh[lo][c]) / span;
            *o = slope * (s - progress[lo]) + self.xyh[lo][c];
        }
        out[2] = normalize_angle(out[2]);
        for v in &mut out {
            if v.is_nan() {
                *v = 0.0;
            }
        }
        out
    }

    /// The vertices with arc length in [start, end] (NAVSIM's `substring` keeps whole
    /// vertices; with fewer than two it cuts the line exactly, as shapely's `substring`).
    pub fn substring(&self, start: f64, end: f64) -> Vec<Point> {
        let (start, end) = (start.clamp(0.0, self.length()), end.clamp(0.0, self.length()));
        let inside: Vec<Point> = self
            .line
            .progress
            .iter()
            .zip(&self.line.points)
            .filter(|(s, _)| start <= **s && **s <= end)
            .map(|(_, p)| *p)
            .collect();
        if inside.len() > 1 {
            return inside;
        }
        let a = self.interpolate(start.max(1e-5));
        let b = self.interpolate(end.max(1e-5));
        vec![[a[0], a[1]], [b[0], b[1]]]
    }
}

/// A line buffered by `radius` with square caps and round joins, as shapely's
/// `buffer(r, cap_style=square)`: the rectangles along its segments (the first and last pushed
/// out by `radius` at the ends) and discs at the inner vertices.
#[derive(Debug, Clone)]
pub struct Corridor {
    rectangles: Vec<[Point; 4]>,
    /// Each rectangle's box, widened by [`PIECE_MARGIN_M`]: a box apart from it cannot meet
    /// the rectangle, not even by rounding, so the exact test is skipped.
    rectangle_aabbs: Vec<Aabb>,
    joints: Vec<Point>,
    /// Each joint's disc of `radius`, as a box widened by [`PIECE_MARGIN_M`].
    joint_aabbs: Vec<Aabb>,
    radius: f64,
    aabb: Aabb,
}

/// How far apart a corridor piece's box and an object's box must be for the exact test to be
/// skipped, metres: far above any rounding of the exact tests at map coordinates.
const PIECE_MARGIN_M: f64 = 1e-6;

impl Corridor {
    pub fn new(line: &[Point], radius: f64) -> Self {
        let n = line.len();
        let mut rectangles = Vec::new();
        for i in 0..n.saturating_sub(1) {
            let (mut a, mut b) = (line[i], line[i + 1]);
            let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
            let len = (dx * dx + dy * dy).sqrt();
            if len == 0.0 {
                continue;
            }
            let (ux, uy) = (dx / len, dy / len);
            if i == 0 {
                a = [a[0] - ux * radius, a[1] - uy * radius];
            }
            if i + 2 == n {
                b = [b[0] + ux * radius, b[1] + uy * radius];
            }
            let (nx, ny) = (-uy * radius, ux * radius);
            rectangles.push([
                [a[0] + nx, a[1] + ny],
                [a[0] - nx, a[1] - ny],
                [b[0] - nx, b[1] - ny],
                [b[0] + nx, b[1] + ny],
            ]);
        }
        let joints: Vec<Point> = if n > 2 { line[1..n - 1].to_vec() } else { Vec::new() };
        let all: Vec<Point> = rectangles.iter().flatten().copied().collect();
        let aabb = if all.is_empty() { Aabb::of(line).expanded(radius) } else { Aabb::of(&all) };
        let rectangle_aabbs = rectangles.iter().map(|r| Aabb::of(r).expanded(PIECE_MARGIN_M)).collect();
        let joint_aabbs = joints.iter().map(|j| Aabb::of(&[*j]).expanded(radius + PIECE_MARGIN_M)).collect();
        Self { rectangles, rectangle_aabbs, joints, joint_aabbs, radius, aabb }
    }

    pub fn intersects(&self, b: &OccupiedBox) -> bool {
        if !self.aabb.overlaps(&b.aabb) {
            return false;
        }
        let meets_rectangle = self
            .rectangles
            .iter()
            .zip(&self.rectangle_aabbs)
            .any(|(r, aabb)| aabb.overlaps(&b.aabb) && convex_intersects(r, &b.corners));
        if meets_rectangle {
            return true;
        }
        self.joints.iter().zip(&self.joint_aabbs).any(|(j, aabb)| {
            aabb.overlaps(&b.aabb)
                && (crate::geometry::point_in_convex_closed(*j, &b.corners)
                    || (0..4).any(|k| point_segment_distance(*j, b.corners[k], b.corners[(k + 1) % 4]) <= self.radius))
        })
    }
}

/// PDM-Closed's settings (NAVSIM's metric-cache planner).
#[derive(Debug, Clone, PartialEq)]
pub struct PdmClosedConfig {
    pub speed_limit_fractions: [f64; 5],
    /// Used when the starting lane has no speed limit.
    pub fallback_target_velocity: f64,
    pub lateral_offsets: [f64; 2],
    pub map_radius: f64,
    /// Poses of the final trajectory (5 s at 10 Hz).
    pub trajectory_poses: usize,
    pub leading_agent_update_rate: usize,
    /// The planner's own scorer.
    pub scorer: ScorerConfig,
}

impl Default for PdmClosedConfig {
    fn default() -> Self {
        Self {
            speed_limit_fractions: [0.2, 0.4, 0.6, 0.8, 1.0],
            fallback_target_velocity: 15.0,
            lateral_offsets: [-1.0, 1.0],
            map_radius: 100.0,
            trajectory_poses: 50,
            leading_agent_update_rate: 2,
            scorer: ScorerConfig::navsim_v1_1(),
        }
    }
}

/// (object id, corners at t = 0, velocity along the heading, distance to the ego centre).
type Forecast = (u32, [Point; 4], [f64; 2], f64);

const MAX_VEHICLES: usize = 50;
const MAX_PEDESTRIANS: usize = 25;
const MAX_BICYCLES: usize = 10;
const MAX_STATIC: usize = 50;

/// PDM-Closed's observation: the objects present at t = 0 (within the map radius of the ego
/// centre, the nearest 50 vehicles, 25 pedestrians, 10 bicycles and 50 static objects), moved
/// at constant velocity along their heading, one map every 0.2 s; objects already touching the
/// ego are collided.
pub fn forecast_observation(scene: &Scene, config: &PdmClosedConfig) -> Observation {
    use crate::observation::ObjectType;
    let center =
        ego_coords(scene.ego[idx::X], scene.ego[idx::Y], scene.ego[idx::HEADING], &scene.vehicle)[crate::state::CENTER];
    let mut objects = Vec::new();
    // (object id, corners at t=0, dxy, distance) per category.
    let mut groups: [Vec<Forecast>; 4] = Default::default();
    for agent in &scene.agents {
        let Some(first) = agent.states.iter().find(|s| s[0] == 0.0) else { continue };
        if agent.object_type == ObjectType::Ego {
            continue;
        }
        let (x, y, heading) = (first[1], first[2], first[3]);
        let distance = ((x - center[0]).powi(2) + (y - center[1]).powi(2)).sqrt();
        if distance > config.map_radius {
            continue;
        }
        let is_agent = agent.object_type.is_agent();
        let velocity = if is_agent { [first[4], first[5]] } else { [0.0, 0.0] };
        let id = objects.len() as u32;
        objects.push(TrackedObject {
            token: agent.token.clone(),
            object_type: agent.object_type,
            heading,
            velocity,
            length: agent.length,
            width: agent.width,
        });
        let corners = box_corners(x, y, heading, agent.length, agent.width);
        let group = match agent.object_type {
            ObjectType::Vehicle => 0,
            ObjectType::Pedestrian => 1,
            ObjectType::Bicycle => 2,
            _ => 3,
        };
        let dxy = if is_agent {
            let speed = (velocity[0] * velocity[0] + velocity[1] * velocity[1]).sqrt();
            let velocity_angle = trig::atan2(velocity[1], velocity[0]);
            let forward = normalize_angle(heading - velocity_angle).abs() < std::f64::consts::PI / 2.0;
            let track_heading = if forward { heading } else { normalize_angle(heading + std::f64::consts::PI) };
            [trig::cos(track_heading) * speed, trig::sin(track_heading) * speed]
        } else {
            [0.0, 0.0]
        };
        groups[group].push((id, corners, dxy, distance));
    }
    for (group, limit) in groups.iter_mut().zip([MAX_VEHICLES, MAX_PEDESTRIANS, MAX_BICYCLES, MAX_STATIC]) {
        // np.argsort is a stable quicksort on distinct keys; ties keep insertion order here.
        group.sort_by(|a, b| a.3.total_cmp(&b.3));
        group.truncate(limit);
    }
    let samples = config.trajectory_poses;
    let step = config.leading_agent_update_rate.max(1);
    let mut maps = Vec::new();
    for sample in (0..samples + step).step_by(step) {
        let delta_t = sample as f64 * crate::state::DT;
        let mut boxes = Vec::new();
        for (id, corners, _, _) in &groups[3] {
            boxes.push(OccupiedBox::new(*id, *corners));
        }
        for group in &groups[..3] {
            for (id, corners, dxy, _) in group {
                let moved = corners.map(|c| [c[0] + delta_t * dxy[0], c[1] + delta_t * dxy[1]]);
                boxes.push(OccupiedBox::new(*id, moved));
            }
        }
        maps.push(OccupancyMap::new(boxes));
    }
    let global_to_local: Vec<usize> = (0..samples + step).map(|i| i / step).collect();
    let ego = ego_coords(scene.ego[idx::X], scene.ego[idx::Y], scene.ego[idx::HEADING], &scene.vehicle);
    let ego_box = [ego[0], ego[1], ego[2], ego[3]];
    let collided = maps[0].boxes.iter().filter(|b| convex_intersects(&ego_box, &b.corners)).map(|b| b.object).collect();
    Observation { objects, maps, global_to_local, collided }
}

/// The unrolled IDM states of the proposals: `[proposal][step]` (x, y, heading; the rest 0).
#[derive(Debug, Clone)]
pub struct Unroll {
    pub lateral_idx: Vec<usize>,
    pub longitudinal_idx: Vec<usize>,
    pub target_velocities: Vec<f64>,
    pub states: Vec<Vec<State>>,
    progress: Vec<Vec<f64>>,
    velocity: Vec<Vec<f64>>,
    leaders: Vec<Vec<Leader>>,
}

/// The outcome of PDM-Closed on a scene.
#[derive(Debug, Clone)]
pub struct PdmClosedResult {
    pub unroll: Unroll,
    pub simulated: Vec<[State; NUM_STATES]>,
    pub scores: BatchScores,
    pub selected: usize,
    /// The chosen trajectory at 0.0 … 5.0 s (x, y, heading; the rest 0).
    pub trajectory_51: Vec<State>,
    /// The chosen trajectory re-sampled at 0.0 … 4.0 s: row 0 of an evaluation batch.
    pub states_41: [State; NUM_STATES],
}

struct Generator<'a> {
    paths: Vec<Path>,
    corridors: Vec<Option<Corridor>>,
    policies: Vec<IdmPolicy>,
    observation: &'a Observation,
    vehicle: Vehicle,
    update_rate: usize,
    max_target_velocity: f64,
    trajectory_poses: usize,
}

impl Generator<'_> {
    fn corridor(&mut self, lateral: usize, start_progress: f64) -> &Corridor {
        if self.corridors[lateral].is_none() {
            let path = &self.paths[lateral];
            let end = start_progress + self.max_target_velocity.abs() * self.trajectory_poses as f64 * crate::state::DT;
            let line = path.substring(start_progress, end);
            self.corridors[lateral] = Some(Corridor::new(&line, self.vehicle.width / 2.0));
        }
        self.corridors[lateral].as_ref().expect("set above")
    }

    /// Leaders of the proposals `batch` (all on path `lateral`) at step `t`, with NAVSIM's quirk:
    /// one leader record per step is reused across the batch, so fields an earlier proposal set
    /// survive into a later one that does not overwrite them.
    fn update_leaders(&mut self, unroll: &mut Unroll, lateral: usize, batch: &[usize], t: usize) {
        if !t.is_multiple_of(self.update_rate) {
            for &p in batch {
                unroll.leaders[p][t] = unroll.leaders[p][t - 1];
            }
            return;
        }
        let start = unroll.progress[batch[0]][0];
        let map = self.observation.at(t);
        let corridor = self.corridor(lateral, start).clone();
        let path = &self.paths[lateral];
        // Candidates in the order shapely's STRtree query returns them: the first of equally
        // near objects wins the argmin below.
        let ranks = crate::observation::str_tree_ranks(&map.boxes.iter().map(|b| b.aabb).collect::<Vec<_>>());
        let mut order: Vec<usize> = (0..map.boxes.len()).collect();
        order.sort_by_key(|&i| ranks[i]);
        let mut objects: Vec<(&OccupiedBox, f64)> = Vec::new();
        for b in order.into_iter().map(|i| &map.boxes[i]) {
            if corridor.intersects(b) && !self.observation.collided.contains(&b.object) {
                objects.push((b, path.line.project(b.centroid)));
            }
        }
        let mut leader = Leader::default();
        for &p in batch {
            let ego_progress = unroll.progress[p][t - 1];
            let ahead: Vec<&(&OccupiedBox, f64)> =
                objects.iter().filter(|(_, progress)| *progress > ego_progress).collect();
            if !ahead.is_empty() {
                let s = &unroll.states[p][t - 1];
                let ego = ego_coords(s[idx::X], s[idx::Y], s[idx::HEADING], &self.vehicle);
                let ego_box = [ego[0], ego[1], ego[2], ego[3]];
                let mut best = (f64::INFINITY, 0usize);
                for (i, (b, _)) in ahead.iter().enumerate() {
                    let d = convex_distance(&ego_box, &b.corners);
                    if d < best.0 {
                        best = (d, i);
                    }
                }
                let nearest = ahead[best.1].0;
                leader.progress = ego_progress + best.0;
                let object = &self.observation.objects[nearest.object as usize];
                leader.velocity = if object.object_type.is_agent() {
                    let speed = (object.velocity[0].powi(2) + object.velocity[1].powi(2)).sqrt();
                    let relative = normalize_angle(object.heading - s[idx::HEADING]);
                    trig::cos(relative) * speed - trig::sin(relative) * 0.0 + 0.0
                } else {
                    0.0
                };
            } else {
                leader.progress = self.paths[lateral].length();
                leader.length_rear = self.vehicle.length / 2.0;
            }
            unroll.leaders[p][t] = leader;
        }
    }

    fn step_batch(&mut self, unroll: &mut Unroll, lateral: usize, batch: &[usize], t: usize) {
        self.update_leaders(unroll, lateral, batch, t);
        for &p in batch {
            let policy = &self.policies[unroll.longitudinal_idx[p]];
            let (s, v) = step(
                policy,
                unroll.progress[p][t - 1],
                unroll.velocity[p][t - 1],
                &unroll.leaders[p][t],
                crate::state::DT,
            );
            unroll.progress[p][t] = s;
            unroll.velocity[p][t] = v;
            let pose = self.paths[lateral].interpolate(s);
            let mut state = [0.0; STATE_SIZE];
            state[idx::X] = pose[0];
            state[idx::Y] = pose[1];
            state[idx::HEADING] = pose[2];
            unroll.states[p][t] = state;
        }
    }
}

/// Runs PDM-Closed on a scene with the planner's own forecast observation.
pub fn plan(scene: &Scene, config: &PdmClosedConfig) -> PdmClosedResult {
    plan_on(scene, config, &scene.drivable_map())
}

/// [`plan`] scoring its proposals on `map`, the scene's map indexed by the caller (a scene
/// scored afterwards builds its map, rasters included, once for both: the answers are the
/// same with or without them).
pub fn plan_on(scene: &Scene, config: &PdmClosedConfig, map: &DrivableMap) -> PdmClosedResult {
    let observation = forecast_observation(scene, config);
    let centerline = Path::new(scene.centerline_xyh.clone());
    let mut paths = vec![centerline.clone()];
    paths.extend(config.lateral_offsets.iter().map(|o| centerline.parallel(*o)));
    let speed_limit = scene.speed_limit_mps.unwrap_or(config.fallback_target_velocity);
    let target_velocities: Vec<f64> = config.speed_limit_fractions.iter().map(|f| f * speed_limit).collect();
    let policies: Vec<IdmPolicy> = target_velocities.iter().map(|v| IdmPolicy::pdm_closed(*v)).collect();
    let n_lat = paths.len();
    let n_lon = policies.len();
    let n = n_lat * n_lon;
    let steps = config.trajectory_poses + 1;
    let mut unroll = Unroll {
        lateral_idx: (0..n).map(|i| i / n_lon).collect(),
        longitudinal_idx: (0..n).map(|i| i % n_lon).collect(),
        target_velocities: target_velocities.clone(),
        states: vec![vec![[0.0; STATE_SIZE]; steps]; n],
        progress: vec![vec![0.0; steps]; n],
        velocity: vec![vec![0.0; steps]; n],
        leaders: vec![vec![Leader::default(); steps]; n],
    };
    let max_target_velocity = target_velocities.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let mut generator = Generator {
        paths,
        corridors: vec![None; n_lat],
        policies,
        observation: &observation,
        vehicle: scene.vehicle,
        update_rate: config.leading_agent_update_rate.max(1),
        max_target_velocity,
        trajectory_poses: config.trajectory_poses,
    };
    let rear_axle = [scene.ego[idx::X], scene.ego[idx::Y]];
    for lateral in 0..n_lat {
        let batch: Vec<usize> = (0..n).filter(|p| unroll.lateral_idx[*p] == lateral).collect();
        let progress = generator.paths[lateral].line.project(rear_axle);
        let pose = generator.paths[lateral].interpolate(progress);
        for &p in &batch {
            unroll.progress[p][0] = progress;
            unroll.velocity[p][0] = scene.ego[idx::VX];
            let mut state = [0.0; STATE_SIZE];
            state[idx::X] = pose[0];
            state[idx::Y] = pose[1];
            state[idx::HEADING] = pose[2];
            unroll.states[p][0] = state;
        }
        for t in 1..NUM_STATES {
            generator.step_batch(&mut unroll, lateral, &batch, t);
        }
    }
    let simulator = SimulatorConfig::default();
    let simulated: Vec<[State; NUM_STATES]> = unroll
        .states
        .iter()
        .map(|s| {
            let proposal: [State; NUM_STATES] = std::array::from_fn(|t| s[t]);
            simulate(&scene.ego, &proposal, &scene.vehicle, &simulator)
        })
        .collect();
    let line = centerline.line.clone();
    // Under v2 the planner scores its proposals with no red light, no ego past (HC = 1) and no
    // previous frame: that is how the v2 reference cases were made (their PDM-Closed drives
    // through a red connector that the scorer then charges), so PDM-Closed is v1's planner with
    // v2's sub-scores and totals.
    let extended = ExtendedContext::NONE;
    let ctx = ScoringContext {
        observation: &observation,
        map,
        centerline: &line,
        vehicle: scene.vehicle,
        config: config.scorer,
        extended: &extended,
        start_progress: Some(crate::scorer::start_progress(&line, &scene.ego, &scene.vehicle)),
        // A handful of proposals: the objects' reach would cost more than it saves.
        reach: None,
    };
    let scores = score_batch(&ctx, &simulated);
    let mut selected = 0;
    for (i, s) in scores.score.iter().enumerate() {
        if *s > scores.score[selected] {
            selected = i;
        }
    }
    let lateral = unroll.lateral_idx[selected];
    for t in NUM_STATES..steps {
        generator.step_batch(&mut unroll, lateral, &[selected], t);
    }
    let timed: Vec<TimedState> = unroll.states[selected]
        .iter()
        .enumerate()
        .map(|(k, s)| TimedState { time_us: scene.ego_time_us + k as i64 * 100_000, value: *s })
        .collect();
    let states_41 = sample_41(&timed, scene.ego_time_us);
    // NAVSIM reads the planner's trajectory back at int((k · 0.1 + t0) · 1e6) µs: off the
    // unrolled states by a microsecond where that product rounds down.
    let mut trajectory_51 = vec![[0.0; STATE_SIZE]; steps];
    sample_into(&timed, scene.ego_time_us, &mut trajectory_51);
    PdmClosedResult { unroll, simulated, scores, selected, trajectory_51, states_41 }
}

/// A plain IDM planner along the route centerline (one policy at the speed limit): the
/// trajectory at 0.0 … 4.0 s, following the nearest object ahead in the corridor.
pub fn idm_planner(scene: &Scene, config: &PdmClosedConfig) -> [State; NUM_STATES] {
    let single = PdmClosedConfig { speed_limit_fractions: [1.0; 5], lateral_offsets: [0.0, 0.0], ..config.clone() };
    // With identical policies and paths every proposal is the same: take the first.

    plan_without_scoring(scene, &single)
}

fn plan_without_scoring(scene: &Scene, config: &PdmClosedConfig) -> [State; NUM_STATES] {
    let observation = forecast_observation(scene, config);
    let path = Path::new(scene.centerline_xyh.clone());
    let speed_limit = scene.speed_limit_mps.unwrap_or(config.fallback_target_velocity);
    let policy = IdmPolicy::pdm_closed(speed_limit);
    let steps = config.trajectory_poses + 1;
    let mut unroll = Unroll {
        lateral_idx: vec![0],
        longitudinal_idx: vec![0],
        target_velocities: vec![speed_limit],
        states: vec![vec![[0.0; STATE_SIZE]; steps]],
        progress: vec![vec![0.0; steps]],
        velocity: vec![vec![0.0; steps]],
        leaders: vec![vec![Leader::default(); steps]],
    };
    let mut generator = Generator {
        paths: vec![path],
        corridors: vec![None],
        policies: vec![policy],
        observation: &observation,
        vehicle: scene.vehicle,
        update_rate: config.leading_agent_update_rate.max(1),
        max_target_velocity: speed_limit,
        trajectory_poses: config.trajectory_poses,
    };
    let progress = generator.paths[0].line.project([scene.ego[idx::X], scene.ego[idx::Y]]);
    let pose = generator.paths[0].interpolate(progress);
    unroll.progress[0][0] = progress;
    unroll.velocity[0][0] = scene.ego[idx::VX];
    unroll.states[0][0][idx::X] = pose[0];
    unroll.states[0][0][idx::Y] = pose[1];
    unroll.states[0][0][idx::HEADING] = pose[2];
    for t in 1..steps {
        generator.step_batch(&mut unroll, 0, &[0], t);
    }
    let timed: Vec<TimedState> = unroll.states[0]
        .iter()
        .enumerate()
        .map(|(k, s)| TimedState { time_us: scene.ego_time_us + k as i64 * 100_000, value: *s })
        .collect();
    sample_41(&timed, scene.ego_time_us)
}
