//! Scene decoders: z and a region to a scenario of T = 50 steps at 10 Hz.
//!
//! [`LaneDecoder`] is the default, placing agents on the region's real lanes:
//! * every agent other than the striker goes on a lane vector that agrees with its quadrant,
//!   distance bin and direction, with seeded along- and across-lane offsets;
//! * motion follows the lane graph from the actions (turns take the left- or right-most
//!   successor, lane changes move to the neighbour lane's offset, speeds follow accelerate /
//!   decelerate / stop / keep profiles within the comfort limits);
//! * the striker (V2) is placed by collision intent: its route and start are chosen so that its
//!   box reaches the ego's nominal path from the described side at the impact time — from
//!   behind on the ego's lane, head-on from the opposite lane, crossing on a lane that crosses
//!   the ego's path, or swiping in from the neighbour lane.
//!
//! Every draw comes from a counter-based generator keyed by (seed, agent row, draw number).
//! With an [`attributes::AttributeModel`] (the K = 5 mixtures `fit` learns on the real logs),
//! background agents draw their across-lane offset, size and in-bin speed from it and the
//! striker its size; without one, sizes come from the logged vehicles and offsets and speeds
//! uniformly. With [`MotionModes`] (K′ = 12, [`crate::fit::motion`]), each moving background
//! agent also draws a mode and drifts across its lane by that mode's residual. The ego (its
//! nominal future is the lane it was given) and the striker (placed by intent) follow their
//! paths exactly.

pub mod attributes;
pub mod path;
pub mod scene;

use schemas::{LaneRow, Point2, RegionRow};

use crate::fit::motion::{MOVING_MPS, MotionModes, residual_at};
use crate::geom::Pose2;
use crate::interpret::{ImpactSide, Interpretation};
use crate::prompts::splitmix;
use crate::z::{Action, Direction, Quadrant, Z};
use attributes::MAX_LATERAL_OFFSET_M;
use path::{LaneGraph, Path, speed_profile};

/// Steps of a scenario (LCTGen's T) and its step length.
pub const STEPS: usize = 50;
pub const DT_S: f64 = 0.1;

/// What an agent is in the scenario.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Role {
    Ego,
    Striker,
    Other,
}

impl Role {
    /// `ego`, `striker` or `other`, as the tables name roles.
    pub fn name(self) -> &'static str {
        match self {
            Role::Ego => "ego",
            Role::Striker => "striker",
            Role::Other => "other",
        }
    }

    /// The role named by [`Role::name`]; anything else is `Other`.
    pub fn from_name(name: &str) -> Self {
        match name {
            "ego" => Role::Ego,
            "striker" => Role::Striker,
            _ => Role::Other,
        }
    }
}

/// One decoded agent, in the region frame (x along the region's centre heading, y left).
#[derive(Debug, Clone, PartialEq)]
pub struct DecodedAgent {
    pub role: Role,
    pub length_m: f64,
    pub width_m: f64,
    pub x: Vec<f64>,
    pub y: Vec<f64>,
    pub heading: Vec<f64>,
    pub vx: Vec<f64>,
    pub vy: Vec<f64>,
    /// Lane the agent starts on (none when no lane fitted and it was placed off-lane).
    pub start_lane: Option<i64>,
}

impl DecodedAgent {
    pub fn corners(&self, k: usize) -> [Point2; 4] {
        crate::geom::box_corners(self.x[k], self.y[k], self.heading[k], self.length_m, self.width_m)
    }
}

/// A decoded scenario; agent 0 is the ego (its trajectory is its nominal future, what it does
/// if it does not react), agent 1 the intended striker when there is one.
#[derive(Debug, Clone, PartialEq)]
pub struct Scenario {
    pub agents: Vec<DecodedAgent>,
    pub striker: Option<usize>,
    pub intended_side: Option<ImpactSide>,
    pub impact_time_s: f64,
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DecodeError {
    #[error("region {0}: the centre lane {1} is not in the map")]
    NoCentreLane(String, i64),
}

/// z and a region to a scenario.
pub trait SceneDecoder: Send + Sync {
    fn decode(
        &self,
        interpretation: &Interpretation,
        region: &RegionRow,
        lanes: &[LaneRow],
        seed: u64,
    ) -> Result<Scenario, DecodeError>;
}

/// The default decoder: agents on the region's lanes, the striker by collision intent.
#[derive(Debug, Clone)]
pub struct LaneDecoder {
    /// Real vehicle sizes (length, width) to draw from when there is no attribute model.
    pub sizes: Vec<(f64, f64)>,
    /// The fitted attribute mixtures, when the logs were enough to fit them.
    pub attributes: Option<attributes::AttributeModel>,
    /// The fitted motion modes, when the logs were enough to fit them.
    pub motion: Option<MotionModes>,
}

impl Default for LaneDecoder {
    fn default() -> Self {
        Self { sizes: vec![(4.6, 1.9)], attributes: None, motion: None }
    }
}

impl LaneDecoder {
    /// A decoder drawing sizes from `sizes`, or the default size where there are none.
    pub fn with_sizes(sizes: Vec<(f64, f64)>) -> Self {
        if sizes.is_empty() { Self::default() } else { Self { sizes, ..Self::default() } }
    }

    /// A decoder drawing attributes from fitted mixtures.
    pub fn with_attributes(mut self, attributes: Option<attributes::AttributeModel>) -> Self {
        self.attributes = attributes;
        self
    }

    /// A decoder giving moving background agents the drift of fitted motion modes.
    pub fn with_motion_modes(mut self, motion: Option<MotionModes>) -> Self {
        self.motion = motion;
        self
    }

    /// The data-driven decoder for a set of logs: the mixtures (K = 5) and motion modes
    /// (K′ = 12) fitted on them, seeded; logged sizes, uniform draws and no drift where the
    /// logs are too few to fit.
    pub fn fitted_on(
        scenes: &[schemas::SceneRow],
        lanes_by_map: &std::collections::BTreeMap<String, Vec<LaneRow>>,
    ) -> Self {
        let samples = crate::fit::attribute_samples(scenes, lanes_by_map, FIT_STRIDE_STEPS);
        let mixtures = crate::fit::fit_attributes(&samples, crate::fit::ATTRIBUTE_COMPONENTS, FIT_SEED).ok();
        let windows = crate::fit::motion::lateral_residual_windows(scenes, lanes_by_map, FIT_STRIDE_STEPS);
        let modes = crate::fit::motion::fit_motion_modes(&windows, crate::fit::MOTION_MODES, FIT_SEED).ok();
        Self::with_sizes(real_vehicle_sizes(scenes))
            .with_attributes(mixtures.as_deref().and_then(attributes::AttributeModel::from_mixtures))
            .with_motion_modes(modes)
    }

    /// What the decoder draws from, as `generator_fit` rows: its mixtures and motion modes.
    pub fn fit_rows(&self) -> Vec<schemas::GeneratorFitRow> {
        let mut rows = Vec::new();
        if let Some(model) = &self.attributes {
            rows = crate::fit::mixture_rows([&model.lane_offset, &model.size, &model.speed]);
        }
        rows.extend(self.motion.iter().flat_map(MotionModes::rows));
        rows
    }
}

/// The sampling stride and seed of the fit a pipeline decoder draws from (`collisiongen fit`'s
/// defaults, so its table shows the mixtures the decoder uses).
pub const FIT_STRIDE_STEPS: usize = 5;
pub const FIT_SEED: u64 = 7;

/// (length, width) of every car-sized vehicle of the logged scenes, the sizes a decoder draws.
pub fn real_vehicle_sizes(scenes: &[schemas::SceneRow]) -> Vec<(f64, f64)> {
    scenes
        .iter()
        .flat_map(|s| &s.tracks)
        .filter(|t| t.object_type == "VEHICLE" && (3.0..6.0).contains(&t.length_m))
        .map(|t| (t.length_m, t.width_m))
        .collect()
}

struct Draws {
    seed: u64,
    row: u64,
    n: u64,
}

impl Draws {
    fn unit(&mut self) -> f64 {
        self.n += 1;
        (splitmix(self.seed, self.row.wrapping_mul(7919).wrapping_add(self.n)) >> 11) as f64 / (1u64 << 53) as f64
    }
    fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.unit()
    }
}

fn desired_heading(direction: Direction) -> f64 {
    use std::f64::consts::{FRAC_PI_2, PI};
    match direction {
        Direction::Same => 0.0,
        Direction::Opposite => PI,
        Direction::PerpendicularUp => FRAC_PI_2,
        Direction::PerpendicularDown => -FRAC_PI_2,
    }
}

fn smoothstep(x: f64) -> f64 {
    let x = x.clamp(0.0, 1.0);
    x * x * (3.0 - 2.0 * x)
}

/// Lays an agent out along a path from arc length `s0` with speed `v0`, its actions, and a
/// lateral offset profile `lateral(t, travelled)` of the time and the arc length travelled
/// since `s0` (left positive).
fn drive(
    path: &Path,
    s0: f64,
    v0: f64,
    actions: &[Option<Action>; 4],
    lateral: &dyn Fn(f64, f64) -> f64,
    backwards: bool,
) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let (s, _) = speed_profile(0.0, v0, actions, STEPS);
    let mut x = Vec::with_capacity(STEPS);
    let mut y = Vec::with_capacity(STEPS);
    let mut heading = Vec::with_capacity(STEPS);
    for (k, ds) in s.iter().enumerate() {
        let arc = if backwards { s0 - ds } else { s0 + ds };
        let (p, h) = path.pose_at(arc);
        let h = if backwards { h + std::f64::consts::PI } else { h };
        let offset = lateral(k as f64 * DT_S, *ds);
        // The offset is to the left of the direction of travel.
        x.push(p[0] - offset * h.sin());
        y.push(p[1] + offset * h.cos());
        heading.push(h);
    }
    // Heading follows the motion where the agent moves, so lane changes turn the box.
    #[allow(clippy::needless_range_loop)]
    for k in 0..STEPS {
        let (a, b) = if k + 1 < STEPS { (k, k + 1) } else { (k - 1, k) };
        let (dx, dy) = (x[b] - x[a], y[b] - y[a]);
        if dx.hypot(dy) > 0.05 {
            heading[k] = dy.atan2(dx);
        }
    }
    (x, y, heading)
}

fn velocities(x: &[f64], y: &[f64]) -> (Vec<f64>, Vec<f64>) {
    let n = x.len();
    let d = |v: &[f64], k: usize| {
        let (a, b) = if k == 0 {
            (0, 1)
        } else if k + 1 == n {
            (n - 2, n - 1)
        } else {
            (k - 1, k + 1)
        };
        (v[b] - v[a]) / ((b - a) as f64 * DT_S)
    };
    ((0..n).map(|k| d(x, k)).collect(), (0..n).map(|k| d(y, k)).collect())
}

fn agent(role: Role, size: (f64, f64), xyh: (Vec<f64>, Vec<f64>, Vec<f64>), start_lane: Option<i64>) -> DecodedAgent {
    let (x, y, heading) = xyh;
    let (vx, vy) = velocities(&x, &y);
    DecodedAgent { role, length_m: size.0, width_m: size.1, x, y, heading, vx, vy, start_lane }
}

impl LaneDecoder {
    fn size(&self, draws: &mut Draws) -> (f64, f64) {
        if let Some(model) = &self.attributes {
            return model.size_m(&mut || draws.unit());
        }
        let i = ((draws.unit() * self.sizes.len() as f64) as usize).min(self.sizes.len() - 1);
        self.sizes[i]
    }

    fn across_lane_offset(&self, draws: &mut Draws) -> f64 {
        match &self.attributes {
            Some(model) => model.lateral_offset_m(&mut || draws.unit()),
            None => draws.range(-0.3, 0.3),
        }
    }

    /// A speed in z's bin.
    fn speed_in_bin(&self, bin: i32, bins: &crate::z::Bins, draws: &mut Draws) -> f64 {
        let (lo, hi) = (bin as f64 * bins.speed_mps, (bin + 1) as f64 * bins.speed_mps);
        match &self.attributes {
            Some(model) => model.speed_within(lo, hi, &mut || draws.unit()),
            None => (bins.speed_of(bin) + draws.range(-0.5, 0.5) * bins.speed_mps).max(0.0),
        }
    }
}

impl SceneDecoder for LaneDecoder {
    fn decode(
        &self,
        interpretation: &Interpretation,
        region: &RegionRow,
        lanes: &[LaneRow],
        seed: u64,
    ) -> Result<Scenario, DecodeError> {
        let z: &Z = &interpretation.z;
        let frame = Pose2::new(region.center_x, region.center_y, region.center_heading);
        let graph = LaneGraph::new(lanes, frame);
        let bins = z.bins;
        let impact_time = interpretation.impact_time_s.unwrap_or(3.0).clamp(1.0, 4.5);
        let mut agents = Vec::new();

        // The ego: at the centre pose, on its lane, following its actions.
        let mut draws = Draws { seed, row: 0, n: 0 };
        let ego_z = z.agents[0];
        let stopped = ego_z.actions.iter().all(|a| *a == Some(Action::Stop));
        let ego_speed = if stopped { 0.0 } else { (ego_z.speed_bin as f64 + draws.range(0.2, 0.8)) * bins.speed_mps };
        let ego_turn =
            ego_z.actions.iter().flatten().find(|a| matches!(a, Action::TurnLeft | Action::TurnRight)).copied();
        let ego_path = graph
            .path_from(region.center_lane_id, ego_turn, 150.0, 80.0)
            .ok_or_else(|| DecodeError::NoCentreLane(region.region_id.clone(), region.center_lane_id))?;
        let (ego_s0, _) = ego_path.project([0.0, 0.0]);
        let ego_size = (4.9, 2.0);
        let ego_lateral = |_t: f64, _travelled: f64| 0.0;
        let ego = agent(
            Role::Ego,
            ego_size,
            drive(&ego_path, ego_s0, ego_speed, &ego_z.actions, &ego_lateral, false),
            Some(region.center_lane_id),
        );
        let (ego_track_s, _) = speed_profile(ego_s0, ego_speed, &ego_z.actions, STEPS);
        let impact_step = ((impact_time / DT_S).round() as usize).min(STEPS - 1);
        agents.push(ego);

        // The striker, by collision intent.
        let striker = interpretation.striker.filter(|&r| r < z.agents.len());
        if let Some(row) = striker {
            let mut draws = Draws { seed, row: row as u64, n: 0 };
            let s_z = z.agents[row];
            let size = self.size(&mut draws);
            let speed = (bins.speed_of(s_z.speed_bin) + draws.range(-0.5, 0.5) * bins.speed_mps).max(1.0);
            let side = interpretation.impact_side.unwrap_or(match s_z.quadrant {
                Some(Quadrant::BackLeft | Quadrant::BackRight) => ImpactSide::Rear,
                Some(Quadrant::FrontLeft) if s_z.direction == Direction::PerpendicularDown => ImpactSide::Left,
                Some(Quadrant::FrontRight) if s_z.direction == Direction::PerpendicularUp => ImpactSide::Right,
                _ => ImpactSide::Front,
            });
            let ego_at = &agents[0];
            let (ex, ey, eh) = (ego_at.x[impact_step], ego_at.y[impact_step], ego_at.heading[impact_step]);
            let ego_pose = Pose2::new(ex, ey, eh);
            let front_corner =
                s_z.quadrant.map(|q| matches!(q, Quadrant::FrontLeft | Quadrant::FrontRight)).unwrap_or(false)
                    && matches!(side, ImpactSide::Left | ImpactSide::Right | ImpactSide::Front);
            let left = matches!(s_z.quadrant, Some(Quadrant::FrontLeft | Quadrant::BackLeft));
            // The contact point on the ego's box at the impact.
            let (hl, hw) = (ego_size.0 / 2.0, ego_size.1 / 2.0);
            let target_local = match side {
                ImpactSide::Front if front_corner && s_z.direction != Direction::Opposite => {
                    [hl, if left { hw } else { -hw }]
                }
                ImpactSide::Front => [hl, 0.0],
                ImpactSide::Rear => [-hl, 0.0],
                ImpactSide::Left => [if front_corner { hl * 0.5 } else { 0.0 }, hw],
                ImpactSide::Right => [if front_corner { hl * 0.5 } else { 0.0 }, -hw],
            };
            let target = ego_pose.to_global(target_local);
            let ego_lane = region.center_lane_id;
            let striker_agent = match (s_z.direction, side) {
                (Direction::PerpendicularUp | Direction::PerpendicularDown, _) => {
                    // A lane crossing the ego's path near the contact point.
                    let heading = desired_heading(s_z.direction);
                    let mut best: Option<(f64, Path, f64, i64)> = None;
                    let mut candidates: Vec<i64> = region
                        .lane_vectors
                        .iter()
                        .zip(&region.lane_vector_lane_ids)
                        .filter(|(v, _)| {
                            crate::geom::wrap_angle((v[3] - v[1]).atan2(v[2] - v[0]) - heading).abs() < 0.7
                        })
                        .map(|(_, id)| *id)
                        .filter(|id| !ego_path.lanes.contains(id))
                        .collect();
                    candidates.sort_unstable();
                    candidates.dedup();
                    for lane in candidates {
                        let Some(path) = graph.path_from(lane, None, 120.0, 80.0) else { continue };
                        let (s_hit, d) = path.project(target);
                        if d < 3.0 && best.as_ref().is_none_or(|b| d < b.0) {
                            best = Some((d, path, s_hit, lane));
                        }
                    }
                    let (path, s_hit, lane) = match best {
                        Some((_, p, s, l)) => (p, s, Some(l)),
                        None => {
                            // No real lane crosses there: a straight path through the contact
                            // point (step 1 will judge its lane compliance).
                            let h = eh + heading;
                            let a = [target[0] - 60.0 * h.cos(), target[1] - 60.0 * h.sin()];
                            let b = [target[0] + 40.0 * h.cos(), target[1] + 40.0 * h.sin()];
                            (Path::new(vec![a, b], vec![]), 60.0, None)
                        }
                    };
                    let centre_at_impact = s_hit - size.0 / 2.0 + 0.6;
                    // Start on the lane: slow down rather than begin before the path.
                    let speed = if centre_at_impact - speed * impact_time < 0.0 {
                        (centre_at_impact / impact_time).max(2.0)
                    } else {
                        speed
                    };
                    let s0 = centre_at_impact - speed * impact_time;
                    let keep = [Some(Action::KeepSpeed); 4];
                    agent(Role::Striker, size, drive(&path, s0, speed, &keep, &|_, _| 0.0, false), lane)
                }
                (Direction::Opposite, _) => {
                    // Head-on: from the opposite lane, drifting into the ego's lane.
                    let offset = graph.neighbour_offset(ego_lane, true);
                    let (s_hit, _) = ego_path.project(target);
                    let centre_at_impact = s_hit + size.0 / 2.0 - 0.6;
                    // Start on the lane graph: slow down rather than begin beyond the path.
                    let room = ego_path.length() - centre_at_impact;
                    let speed = if speed * impact_time > room { (room / impact_time).max(2.0) } else { speed };
                    let s0 = centre_at_impact + speed * impact_time;
                    let start = (impact_time - 2.0).max(0.0);
                    // Driving backwards along the ego path, left of travel is the ego path's right.
                    let lateral =
                        move |t: f64, _| -offset * (1.0 - smoothstep((t - start) / (impact_time - start).max(0.5)));
                    let keep = [Some(Action::KeepSpeed); 4];
                    agent(Role::Striker, size, drive(&ego_path, s0, speed, &keep, &lateral, true), None)
                }
                (Direction::Same, ImpactSide::Rear) => {
                    let v = speed.max(ego_speed + 3.0);
                    let centre_at_impact = ego_track_s[impact_step] - ego_size.0 / 2.0 - size.0 / 2.0 + 0.6;
                    // Closer behind (it then strikes earlier) rather than off the lane graph.
                    let s0 = (centre_at_impact - v * impact_time).max(0.0);
                    let keep = [Some(Action::KeepSpeed); 4];
                    agent(Role::Striker, size, drive(&ego_path, s0, v, &keep, &|_, _| 0.0, false), Some(ego_lane))
                }
                (Direction::Same, _) => {
                    // Swiping in from the neighbour lane on the struck side.
                    let from_left = match side {
                        ImpactSide::Left => true,
                        ImpactSide::Right => false,
                        _ => left,
                    };
                    let offset = graph.neighbour_offset(ego_lane, from_left);
                    let contact = if from_left { hw + size.1 / 2.0 - 0.3 } else { -(hw + size.1 / 2.0 - 0.3) };
                    let along = match side {
                        ImpactSide::Front => ego_size.0 / 2.0 + size.0 / 2.0 - 1.0,
                        _ if front_corner => ego_size.0 * 0.35,
                        _ => 0.0,
                    };
                    let contact = if side == ImpactSide::Front { contact * 0.4 } else { contact };
                    let v = ego_speed.max(1.0);
                    let centre_at_impact = ego_track_s[impact_step] + along;
                    let s0 = (centre_at_impact - v * impact_time).max(0.0);
                    let start = (impact_time - 2.5).max(0.0);
                    let lateral = move |t: f64, _| {
                        offset + (contact - offset) * smoothstep((t - start) / (impact_time - start).max(0.5))
                    };
                    let keep = [Some(Action::KeepSpeed); 4];
                    agent(Role::Striker, size, drive(&ego_path, s0, v, &keep, &lateral, false), Some(ego_lane))
                }
            };
            agents.push(striker_agent);
        }

        // Every other agent on a lane vector that agrees with its row of z.
        let mut taken: Vec<Point2> = agents.iter().map(|a| [a.x[0], a.y[0]]).collect();
        for (row, a) in z.agents.iter().enumerate().skip(1) {
            if Some(row) == striker {
                continue;
            }
            let mut draws = Draws { seed, row: row as u64, n: 0 };
            let (lo, hi) = (a.distance_bin as f64 * bins.distance_m, (a.distance_bin + 1) as f64 * bins.distance_m);
            let heading = desired_heading(a.direction);
            let fits = |v: &[f64; 4], slack: f64| {
                let m = [(v[0] + v[2]) / 2.0, (v[1] + v[3]) / 2.0];
                let d = m[0].hypot(m[1]);
                let quadrant_ok = match a.quadrant {
                    Some(Quadrant::FrontLeft) => m[0] > 0.0 && m[1] > 0.0,
                    Some(Quadrant::BackLeft) => m[0] <= 0.0 && m[1] > 0.0,
                    Some(Quadrant::BackRight) => m[0] <= 0.0 && m[1] <= 0.0,
                    Some(Quadrant::FrontRight) => m[0] > 0.0 && m[1] <= 0.0,
                    None => true,
                };
                let direction_ok = crate::geom::wrap_angle((v[3] - v[1]).atan2(v[2] - v[0]) - heading).abs()
                    < std::f64::consts::FRAC_PI_4;
                quadrant_ok
                    && direction_ok
                    && d >= lo - slack
                    && d < hi + slack
                    && taken.iter().all(|t| (t[0] - m[0]).hypot(t[1] - m[1]) > 7.0)
            };
            let mut options: Vec<usize> =
                (0..region.lane_vectors.len()).filter(|&i| fits(&region.lane_vectors[i], 0.0)).collect();
            if options.is_empty() {
                options = (0..region.lane_vectors.len()).filter(|&i| fits(&region.lane_vectors[i], 10.0)).collect();
            }
            if options.is_empty() {
                continue; // nowhere to put it on this region: the agent is left out, not invented elsewhere
            }
            let pick = options[((draws.unit() * options.len() as f64) as usize).min(options.len() - 1)];
            let v = region.lane_vectors[pick];
            let lane = region.lane_vector_lane_ids[pick];
            let along = draws.range(0.1, 0.9);
            let point = [v[0] + along * (v[2] - v[0]), v[1] + along * (v[3] - v[1])];
            let turn = a.actions.iter().flatten().find(|x| matches!(x, Action::TurnLeft | Action::TurnRight)).copied();
            let Some(path) = graph.path_from(lane, turn, 120.0, 0.0) else { continue };
            let (s0, _) = path.project(point);
            let across = self.across_lane_offset(&mut draws);
            let speed = self.speed_in_bin(a.speed_bin, &bins, &mut draws);
            let size = self.size(&mut draws);
            // Drawn after the attributes, so a decoder without modes draws them the same.
            let mode = self.motion.as_ref().filter(|_| speed >= MOVING_MPS).map(|m| *m.pick(draws.unit()));
            let (left_offset, right_offset) = (graph.neighbour_offset(lane, true), graph.neighbour_offset(lane, false));
            let actions = a.actions;
            let lateral = move |t: f64, travelled_m: f64| {
                // The mode is followed along the agent's progress: a car that stops stops drifting.
                let drift = mode.map_or(0.0, |residual| residual_at(&residual, travelled_m / speed));
                let mut offset = (across + drift).clamp(-MAX_LATERAL_OFFSET_M, MAX_LATERAL_OFFSET_M);
                for (second, action) in actions.iter().enumerate() {
                    let shift = match action {
                        Some(Action::LeftLaneChange) => left_offset,
                        Some(Action::RightLaneChange) => right_offset,
                        _ => continue,
                    };
                    offset += shift * smoothstep((t - second as f64) / 2.0);
                    break;
                }
                offset
            };
            let decoded = agent(Role::Other, size, drive(&path, s0, speed, &a.actions, &lateral, false), Some(lane));
            taken.push([decoded.x[0], decoded.y[0]]);
            agents.push(decoded);
        }
        Ok(Scenario {
            striker: striker.map(|_| 1),
            intended_side: interpretation.impact_side,
            impact_time_s: impact_time,
            agents,
        })
    }
}

/// The first step at which two agents' boxes overlap (touching counts).
pub fn first_overlap(a: &DecodedAgent, b: &DecodedAgent) -> Option<usize> {
    (0..a.x.len().min(b.x.len())).find(|&k| {
        let (ca, cb) = (a.corners(k), b.corners(k));
        pdm::geometry::convex_intersects(&ca, &cb)
    })
}

/// Which side of the ego `other` touches first: from the position of its centre in the ego's
/// frame at the first overlap.
pub fn impact_side(ego: &DecodedAgent, other: &DecodedAgent) -> Option<(usize, ImpactSide)> {
    let k = first_overlap(ego, other)?;
    let local = Pose2::new(ego.x[k], ego.y[k], ego.heading[k]).to_local([other.x[k], other.y[k]]);
    let (hl, hw) = (ego.length_m / 2.0, ego.width_m / 2.0);
    let side = if local[0] > hl && local[1].abs() <= hw + other.width_m / 2.0 && local[0] - hl >= local[1].abs() - hw {
        ImpactSide::Front
    } else if local[0] < -hl && -local[0] - hl >= local[1].abs() - hw {
        ImpactSide::Rear
    } else if local[1] > 0.0 {
        ImpactSide::Left
    } else {
        ImpactSide::Right
    };
    Some((k, side))
}
