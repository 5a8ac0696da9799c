//! Scene decoders: z and a region to a scenario of T = 50 steps at 10 Hz.
//!
//! [`LaneDecoder`] is the default, placing agents on the region's real lanes in three stages:
//! 1. the ego at the region's centre pose on its lane, following z's actions at a speed of its
//!    bin (its trajectory is its nominal future);
//! 2. the striker (V2) by collision intent ([`strike`]): a [`Manoeuvre`] of z's striker row and
//!    the intended impact sector (rear-end, sideswipe, swerve into a front corner, cut-in or a
//!    braking lead, head-on over the centre line, crossing), timed so that it reaches the ego
//!    from that sector at the impact time, and checked against z; when no lane of the region
//!    realises it, decoding fails with the reason ([`DecodeError::Unrealisable`]);
//! 3. every other row of z on a lane vector that agrees with its quadrant, distance bin and
//!    direction, clear of the other agents ([`background`]).
//!
//! Motion follows the lane graph ([`path`], [`motion`]): turns take the left- or right-most
//! successor, lane changes and swerves keep their heading within 7° of the lane, speeds follow
//! z's actions within the comfort limits.
//!
//! Every draw comes from a counter-based generator keyed by (seed, agent row, draw number).
//! With an [`attributes::AttributeModel`] (the K = 5 mixtures `fit` learns on the real logs),
//! background agents draw their across-lane offset, size and in-bin speed from it and the
//! striker its size; without one, sizes come from the logged vehicles and offsets and speeds
//! uniformly. With [`MotionModes`] (K′ = 12, [`crate::fit::motion`]), each moving background
//! agent also draws a mode and drifts across its lane by that mode's residual.

pub mod attributes;
mod background;
pub mod motion;
pub mod path;
pub mod scene;
pub mod strike;

pub use background::overlaps;
use schemas::{LaneRow, Point2, RegionRow};

use crate::fit::motion::MotionModes;
use crate::geom::Pose2;
use crate::interpret::rules::DEFAULT_IMPACT_TIME_S;
use crate::interpret::{ImpactSide, Interpretation};
use crate::prompts::splitmix;
use crate::z::{Action, Direction, Z};
use motion::{SpeedPlan, drive};
use path::{LaneGraph, Path};
use strike::{EgoMotion, Manoeuvre};

/// The ego's box (length, width), metres: the nuPlan Pacifica NAVSIM scores.
pub const EGO_SIZE_M: (f64, f64) = (4.9, 2.0);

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
    /// The row of z the agent was decoded from (0 = the ego); none for agents of no z (a
    /// baseline's, a log's).
    pub z_row: Option<usize>,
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
    #[error(
        "region {region}: the ego's lane ends {mapped_ahead_m:.0} m ahead, before the {ego_travel_m:.0} m it drives"
    )]
    LaneEnds { region: String, mapped_ahead_m: f64, ego_travel_m: f64 },
    /// No placement on the region realises the striker of z (the reason says what failed).
    #[error("cannot realise the striker: {0}")]
    Unrealisable(String),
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

/// Places the rows of z besides the ego and the striker (a decoder's third stage): the lane
/// decoder's own [`background`] placement, or a learned model's.
pub trait BackgroundPlacer: Send + Sync {
    /// The agents of `rows` (rows of z), in the region frame; `placed` holds the ego and the
    /// striker. A row the placer cannot put anywhere clear is left out.
    fn place(
        &self,
        interpretation: &Interpretation,
        rows: &[usize],
        region: &RegionRow,
        placed: &[DecodedAgent],
        seed: u64,
    ) -> Vec<DecodedAgent>;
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
        // The attribute mixtures and the motion modes are independent seeded fits: fitted side
        // by side, with the same results.
        let (mixtures, modes) = rayon::join(
            || {
                let samples = crate::fit::attribute_samples(scenes, lanes_by_map, FIT_STRIDE_STEPS);
                crate::fit::fit_attributes(&samples, crate::fit::ATTRIBUTE_COMPONENTS, FIT_SEED).ok()
            },
            || {
                let windows = crate::fit::motion::lateral_residual_windows(scenes, lanes_by_map, FIT_STRIDE_STEPS);
                crate::fit::motion::fit_motion_modes(&windows, crate::fit::MOTION_MODES, FIT_SEED).ok()
            },
        );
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

    /// The decoder whose [`LaneDecoder::fit_rows`] are `rows`, drawing sizes from `sizes` (as
    /// [`LaneDecoder::fitted_on`] takes them from the logs): the inverse of `fit_rows`, value
    /// for value, so a fit kept as rows (`collisiongen run`'s fit cache) decodes as the fit
    /// did. `None` where the rows are not a decoder's (an unknown model or dimension, a
    /// component out of place, a mode of the wrong length).
    pub fn from_fit_rows(sizes: Vec<(f64, f64)>, rows: &[schemas::GeneratorFitRow]) -> Option<Self> {
        let mut mixtures = Vec::new();
        for attribute in crate::fit::ATTRIBUTES {
            let components: Vec<&schemas::GeneratorFitRow> = rows.iter().filter(|r| r.model == attribute).collect();
            if !components.is_empty() {
                mixtures.push(crate::fit::Mixture::from_rows(attribute, &components)?);
            }
        }
        let modes: Vec<&schemas::GeneratorFitRow> = rows.iter().filter(|r| r.model == MotionModes::MODEL).collect();
        let known = mixtures.iter().map(|m| m.weights.len()).sum::<usize>() + modes.len();
        if known != rows.len() {
            return None;
        }
        // `from_mixtures` needs all three: `fit_rows` writes all or none.
        let attributes =
            if mixtures.is_empty() { None } else { Some(attributes::AttributeModel::from_mixtures(&mixtures)?) };
        let motion = if modes.is_empty() { None } else { Some(MotionModes::from_rows(&modes)?) };
        Some(Self::with_sizes(sizes).with_attributes(attributes).with_motion_modes(motion))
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

/// Seeded uniform draws of one row of z: the n-th draw is a function of (seed, row, n) only, so
/// a decode does not depend on which worker runs it or on what was decoded before.
pub struct Draws {
    seed: u64,
    row: u64,
    n: u64,
}

impl Draws {
    pub fn new(seed: u64, row: u64) -> Self {
        Self { seed, row, n: 0 }
    }

    /// The next draw, uniform in [0, 1).
    pub fn unit(&mut self) -> f64 {
        self.n += 1;
        (splitmix(self.seed, self.row.wrapping_mul(7919).wrapping_add(self.n)) >> 11) as f64 / (1u64 << 53) as f64
    }

    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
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

    /// A striker's speed in z's bin (at least 1 m/s above bin 0: a striker moves).
    fn striker_speed(&self, bin: i32, bins: &crate::z::Bins, draws: &mut Draws) -> f64 {
        let (lo, hi) = (bin as f64 * bins.speed_mps, (bin + 1) as f64 * bins.speed_mps);
        draws.range(lo + 0.1, hi - 0.1).max(if bin == 0 { 1.0 } else { 0.0 }).min(hi - 0.05)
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
        self.decode_with(interpretation, region, lanes, seed, None)
    }
}

impl LaneDecoder {
    /// Decodes as [`SceneDecoder::decode`] does, with the rows besides the ego and the striker
    /// placed by `background` when one is given (the learned generator's), by the lane decoder
    /// otherwise. The ego and the striker are always this decoder's: the ego's nominal future on
    /// its lanes and the collision intent, which no model trained on collision-free logs learns.
    pub fn decode_with(
        &self,
        interpretation: &Interpretation,
        region: &RegionRow,
        lanes: &[LaneRow],
        seed: u64,
        background: Option<&dyn BackgroundPlacer>,
    ) -> Result<Scenario, DecodeError> {
        let z: &Z = &interpretation.z;
        let frame = Pose2::new(region.center_x, region.center_y, region.center_heading);
        let graph = LaneGraph::new(lanes, frame);
        let ego_turn =
            z.agents[0].actions.iter().flatten().find(|a| matches!(a, Action::TurnLeft | Action::TurnRight)).copied();
        let ego_path = graph
            .path_from(region.center_lane_id, ego_turn, 150.0, 160.0)
            .ok_or_else(|| DecodeError::NoCentreLane(region.region_id.clone(), region.center_lane_id))?;
        let ego = self.ego_motion(z, region, &ego_path, seed);
        // The ego drives on its lanes for the whole scene: a lane that ends at a map's edge
        // would send it off the map.
        let ego_travel_m = SpeedPlan::Actions { v0: ego.speed_range.1.max(ego.speed), actions: ego.actions }
            .travel()
            .last()
            .copied()
            .unwrap_or(0.0);
        let mapped_ahead_m = ego_path.ahead_of(ego.s0);
        if mapped_ahead_m < ego_travel_m {
            return Err(DecodeError::LaneEnds { region: region.region_id.clone(), mapped_ahead_m, ego_travel_m });
        }
        let mut agents = vec![ego.agent.clone()];
        let mut impact_time = interpretation.impact_time_s.unwrap_or(DEFAULT_IMPACT_TIME_S).clamp(1.0, 4.5);
        let mut intended_side = None;
        let striker = interpretation.striker.filter(|&r| r < z.agents.len());
        if let Some(row) = striker {
            let (strike, sector) = self.strike(interpretation, row, impact_time, &ego, &graph, region, seed)?;
            if let Some(retimed) = strike.ego {
                agents[0] = retimed;
            }
            agents.push(strike.striker);
            impact_time = strike.impact_time_s;
            intended_side = Some(sector);
        }
        let rows: Vec<usize> = (1..z.agents.len()).filter(|&row| Some(row) != striker).collect();
        match background {
            Some(placer) => {
                let placed = placer.place(interpretation, &rows, region, &agents, seed);
                agents.extend(placed);
            }
            None => {
                for row in rows {
                    if let Some(agent) = self.background_agent(row, z, region, &graph, seed, &agents) {
                        agents.push(agent);
                    }
                }
            }
        }
        Ok(Scenario { striker: striker.map(|_| 1), intended_side, impact_time_s: impact_time, agents })
    }
}

impl LaneDecoder {
    /// The ego: at the region's centre pose, on its lane, following z's actions at a speed of
    /// its bin. Its trajectory is its nominal future.
    fn ego_motion<'a>(&self, z: &Z, region: &RegionRow, path: &'a Path, seed: u64) -> EgoMotion<'a> {
        let mut draws = Draws::new(seed, 0);
        let ego_z = z.agents[0];
        let stopped = ego_z.actions.iter().all(|a| *a == Some(Action::Stop));
        let bins = z.bins;
        let speed = if stopped { 0.0 } else { (ego_z.speed_bin as f64 + draws.range(0.2, 0.8)) * bins.speed_mps };
        let speed_range = if stopped {
            (0.0, 0.0)
        } else {
            (ego_z.speed_bin as f64 * bins.speed_mps + 0.05, (ego_z.speed_bin + 1) as f64 * bins.speed_mps - 0.05)
        };
        let (s0, _) = path.project([0.0, 0.0]);
        let plan = SpeedPlan::Actions { v0: speed, actions: ego_z.actions };
        let agent = motion::agent(
            Role::Ego,
            EGO_SIZE_M,
            drive(path, s0, &plan, &|_| 0.0, false),
            Some(region.center_lane_id),
            Some(0),
        );
        EgoMotion { agent, path, s0, actions: ego_z.actions, speed, speed_range, lane: region.center_lane_id }
    }

    /// The striker of z's row `row`, placed by the intent of the interpretation.
    #[allow(clippy::too_many_arguments)]
    fn strike(
        &self,
        interpretation: &Interpretation,
        row: usize,
        impact_time_s: f64,
        ego: &EgoMotion,
        graph: &LaneGraph,
        region: &RegionRow,
        seed: u64,
    ) -> Result<(strike::Strike, ImpactSide), DecodeError> {
        let z = &interpretation.z;
        let striker_z = &z.agents[row];
        let sector = interpretation.impact_side.unwrap_or_else(|| strike::implied_sector(striker_z));
        let manoeuvre = Manoeuvre::of(striker_z, sector).map_err(DecodeError::Unrealisable)?;
        let mut draws = Draws::new(seed, row as u64);
        let size = self.size(&mut draws);
        let drawn = self.striker_speed(striker_z.speed_bin, &z.bins, &mut draws);
        // Alongside the ego in the same speed bin, a swiping striker keeps the ego's pace.
        let same_pace = matches!(manoeuvre, Manoeuvre::Sideswipe { .. } | Manoeuvre::CornerSwipe { .. })
            && striker_z.speed_bin == z.agents[0].speed_bin;
        let request = strike::StrikeRequest {
            manoeuvre,
            sector,
            row: striker_z,
            row_index: row,
            size,
            speed: if same_pace { ego.speed } else { drawn },
            impact_time_s,
            bins: z.bins,
        };
        let strike = strike::place(&request, ego, graph, region)
            .map_err(|why| DecodeError::Unrealisable(format!("{} ({}): {why}", manoeuvre.name(), sector.name())))?;
        Ok((strike, sector))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fit::motion::{KNOTS, LateralResidual, fit_motion_modes};

    /// A decoder fitted on synthetic attribute samples and drift windows.
    fn fitted() -> LaneDecoder {
        let samples: Vec<[f64; 5]> = (0..400)
            .map(|i| {
                let jitter = ((i * 37) % 100) as f64 / 100.0 - 0.5;
                let truck = i % 3 == 0;
                [0.2 * jitter, 0.02 * jitter, if truck { 10.0 } else { 4.5 } + 0.3 * jitter, 2.0, 8.0 + 3.0 * jitter]
            })
            .collect();
        let windows: Vec<LateralResidual> = (0..400)
            .map(|n| {
                let end = if n % 4 == 3 { -0.6 } else { 0.4 } + ((n * 37) % 11) as f64 * 0.002;
                std::array::from_fn(|i| end * (i + 1) as f64 / KNOTS as f64)
            })
            .collect();
        let mixtures = crate::fit::fit_attributes(&samples, 3, 5).unwrap();
        LaneDecoder::with_sizes(vec![(4.5, 1.9), (10.0, 2.5)])
            .with_attributes(attributes::AttributeModel::from_mixtures(&mixtures))
            .with_motion_modes(Some(fit_motion_modes(&windows, 4, 5).unwrap()))
    }

    /// `from_fit_rows` inverts `fit_rows` value for value (what the fit cache relies on), with
    /// or without either model, and refuses rows that are not a decoder's.
    #[test]
    fn a_decoder_is_its_fit_rows() {
        let decoder = fitted();
        assert!(decoder.attributes.is_some() && decoder.motion.is_some());
        let without_motion = LaneDecoder { motion: None, ..decoder.clone() };
        let without_either = LaneDecoder { attributes: None, ..without_motion.clone() };
        for original in [&decoder, &without_motion, &without_either] {
            let back =
                LaneDecoder::from_fit_rows(original.sizes.clone(), &original.fit_rows()).expect("a decoder's rows");
            assert_eq!(back.attributes, original.attributes);
            assert_eq!(back.motion, original.motion);
            assert_eq!(back.sizes, original.sizes);
            assert_eq!(back.fit_rows(), original.fit_rows());
        }

        let rows = decoder.fit_rows();
        let spoiled = |spoil: &dyn Fn(&mut Vec<schemas::GeneratorFitRow>)| {
            let mut rows = rows.clone();
            spoil(&mut rows);
            LaneDecoder::from_fit_rows(Vec::new(), &rows).is_none()
        };
        assert!(spoiled(&|rows| rows[0].model = "colour".into()), "an unknown model");
        assert!(spoiled(&|rows| rows[1].component = 7), "a component out of place");
        assert!(spoiled(&|rows| rows[0].dimensions[0] = "depth_m".into()), "an unknown dimension");
        assert!(
            spoiled(&|rows| {
                rows[0].covariance.pop();
            }),
            "a short covariance"
        );
        assert!(spoiled(&|rows| rows.last_mut().unwrap().mean.push(0.0)), "a mode of nine knots");
        assert!(spoiled(&|rows| rows.retain(|r| r.model != "size")), "two of the three mixtures");
    }
}
