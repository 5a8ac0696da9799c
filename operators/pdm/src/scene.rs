//! A scoring scene, independent of any file format, and the evaluation of proposals on it.

use crate::trig;
use rayon::prelude::*;

use crate::carry::Recording;
use crate::extended::{ExtendedContext, ExtendedInputs, comfort::two_frame_extended_comfort, previous_frame_start};
use crate::geometry::{Aabb, Point, Polyline};
use crate::map::{DrivableMap, MapPolygon};
use crate::observation::{AgentTrack, Observation, from_logged_tracks};
use crate::reach::ObjectReach;
use crate::scorer::{
    BatchScores, ProposalMetrics, ScorerConfig, ScoringContext, aggregate, score_proposal, score_proposal_streamed,
};
use crate::simulate::{
    LANES, NO_SIMULATION, ReferenceFit, Simulated, SimulatorConfig, simulate, simulate_fitted, simulate_lanes,
};
use crate::state::{NUM_POSES, NUM_STATES, State, Vehicle, idx};
use crate::tracker_input::{Fit, TrackerInput};
use crate::trajectory::{Pose, SamplingPlan, proposal_states, relative_headings_cos_sin};
use crate::vocab::Vocabulary;
use crate::{PdmError, invalid};

/// A proposal: 40 poses (x, y, heading) in the initial rear-axle frame at 0.1 … 4.0 s.
pub type Proposal = [[f64; 3]; NUM_POSES];

/// Everything scoring needs: the ego, the map, the route and the logged agents.
#[derive(Debug, Clone)]
pub struct Scene {
    pub ego: State,
    pub ego_time_us: i64,
    pub map_polygons: Vec<MapPolygon>,
    pub route_lane_ids: Vec<String>,
    /// The progress centerline (x, y, heading), also PDM-Closed's path.
    pub centerline_xyh: Vec<[f64; 3]>,
    pub speed_limit_mps: Option<f64>,
    pub agents: Vec<AgentTrack>,
    pub vehicle: Vehicle,
    /// The ego past, red lights and previous frame NAVSIM v2's metrics read (empty for v1).
    pub extended: ExtendedInputs,
}

fn finite(values: &[f64]) -> bool {
    values.iter().all(|v| v.is_finite())
}

impl Scene {
    /// Refuses input the scorer cannot give a meaningful answer for.
    pub fn validate(&self) -> Result<(), PdmError> {
        if !finite(&self.ego) {
            return Err(invalid("the ego initial state has a non-finite value"));
        }
        if self.map_polygons.is_empty() {
            return Err(invalid("the map has no polygons: drivable area and lanes are unknown"));
        }
        for p in &self.map_polygons {
            if p.ring.len() < 3 || !p.ring.iter().all(|q| finite(q)) {
                return Err(invalid(format!("map polygon `{}` has fewer than 3 points or a non-finite one", p.token)));
            }
        }
        if self.centerline_xyh.len() < 2 || !self.centerline_xyh.iter().all(|p| finite(p)) {
            return Err(invalid("the centerline needs at least two finite points"));
        }
        if self.centerline().length() <= 0.0 {
            return Err(invalid("the centerline has zero length"));
        }
        for a in &self.agents {
            if a.states.is_empty() {
                return Err(invalid(format!("agent `{}` has no states", a.token)));
            }
            // `!(x > 0)` also refuses NaN sizes.
            #[allow(clippy::nonminimal_bool)]
            let bad_size = !(a.length > 0.0 && a.width > 0.0);
            if !a.states.iter().all(|s| finite(s)) || bad_size {
                return Err(invalid(format!("agent `{}` has a non-finite state or a non-positive size", a.token)));
            }
            if a.states.windows(2).any(|w| w[1][0] <= w[0][0]) {
                return Err(invalid(format!("agent `{}`: state times must increase", a.token)));
            }
        }
        Ok(())
    }

    pub fn centerline(&self) -> Polyline {
        Polyline::new(self.centerline_xyh.iter().map(|p| [p[0], p[1]]).collect::<Vec<Point>>())
    }

    pub fn drivable_map(&self) -> DrivableMap {
        DrivableMap::new(self.map_polygons.clone(), &self.route_lane_ids)
    }

    /// The map indexed for scoring `[reference…, proposals…]`: with its rasters over the area
    /// the batch reaches when the batch is large enough for them to pay off.
    pub fn drivable_map_for(&self, reference: &[State], proposals: &[Proposal]) -> DrivableMap {
        let mut map = self.drivable_map();
        if proposals.len() + 1 >= RASTER_FROM_PROPOSALS
            && let Some(window) = reach(self, reference, proposals)
        {
            map.index_window(&window, crate::map::raster_cell_m(proposals.len() + 1));
        }
        map
    }

    /// Whether this scene's [`Self::drivable_map_for_proposals`] is `other`'s for the same
    /// proposals: the map reads the polygons, the route lanes and the ego's pose alone (its
    /// rasters' window is where the proposals reach from that pose), compared bit for bit.
    /// A run's scenes with one ego and map one after another (`carry`) build it once.
    pub fn builds_the_map_of(&self, other: &Scene) -> bool {
        let pose = |s: &Scene| [s.ego[idx::X], s.ego[idx::Y], s.ego[idx::HEADING]].map(f64::to_bits);
        let same_points = |a: &[Point], b: &[Point]| {
            a.len() == b.len() && a.iter().zip(b).all(|(p, q)| p.map(f64::to_bits) == q.map(f64::to_bits))
        };
        let same_polygon = |a: &MapPolygon, b: &MapPolygon| {
            a.token == b.token
                && a.layer == b.layer
                && same_points(&a.ring, &b.ring)
                && same_points(&[a.aabb.min, a.aabb.max], &[b.aabb.min, b.aabb.max])
        };
        pose(self) == pose(other)
            && self.route_lane_ids == other.route_lane_ids
            && self.map_polygons.len() == other.map_polygons.len()
            && self.map_polygons.iter().zip(&other.map_polygons).all(|(a, b)| same_polygon(a, b))
    }

    /// The map indexed for PDM-Closed and then `[PDM-Closed, proposals…]`, built before
    /// PDM-Closed has planned: its rasters cover the ego and the proposals (PDM-Closed's states
    /// beyond them are asked of the polygons, with the same answers).
    pub fn drivable_map_for_proposals(&self, proposals: &[Proposal]) -> DrivableMap {
        self.drivable_map_for(&[], proposals)
    }

    /// The observation of NAVSIM's non-reactive evaluation.
    pub fn logged_observation(&self) -> Observation {
        from_logged_tracks(&self.agents)
    }

    /// What v2's metrics read of this scene under `config` (nothing unless it is extended).
    pub fn extended_context(&self, config: &ScorerConfig) -> ExtendedContext {
        if config.extended { ExtendedContext::new(&self.extended, self.ego_time_us) } else { ExtendedContext::NONE }
    }

    /// The previous frame's simulated plan of `proposal` (v2's EC), when the scene has a
    /// previous frame and the configuration is extended.
    pub fn previous_frame_simulation(
        &self,
        proposal: &Proposal,
        config: &ScorerConfig,
        simulator: &SimulatorConfig,
    ) -> Option<[State; NUM_STATES]> {
        let previous = self.extended.previous_ego.as_ref().filter(|_| config.extended)?;
        let (start, start_time_us) = previous_frame_start(previous, self.ego_time_us);
        let interpolated = proposal_states(&start, start_time_us, proposal);
        Some(simulate(&start, &interpolated, &self.vehicle, simulator))
    }
}

/// Batches of at least this many proposals get the map's rasters (`DrivableMap::index_window`):
/// building them costs about as much as scoring a few dozen proposals without them.
pub const RASTER_FROM_PROPOSALS: usize = 64;

/// Checks a proposal before simulation.
pub fn validate_proposal(i: usize, proposal: &[[f64; 3]]) -> Result<(), PdmError> {
    if proposal.len() != NUM_POSES {
        return Err(invalid(format!(
            "proposal {i} has {} poses; a proposal is {NUM_POSES} poses at 0.1 … 4.0 s",
            proposal.len()
        )));
    }
    if !proposal.iter().all(|p| finite(p)) {
        return Err(invalid(format!("proposal {i} has a non-finite pose")));
    }
    Ok(())
}

/// How EP is normalised across proposals.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Normalisation {
    /// One call over `[PDM-Closed, proposals…]` (Hydra-style vocabulary scoring).
    Batch,
    /// Each proposal scored with PDM-Closed alone, `[PDM-Closed, proposal]` (NAVSIM evaluation).
    Pairwise,
}

/// Tracker inputs, simulated states and scores of an evaluation.
#[derive(Debug, Clone)]
pub struct Evaluation {
    pub interpolated: Vec<[State; NUM_STATES]>,
    pub simulated: Vec<[State; NUM_STATES]>,
    /// v2: each proposal's plan made 0.5 s earlier, simulated (empty without a previous frame).
    pub previous_simulated: Vec<[State; NUM_STATES]>,
    /// Batch mode: one entry per row of `[PDM-Closed, proposals…]`. Pairwise mode: one per
    /// proposal (PDM-Closed's own row of each pair dropped).
    pub scores: BatchScores,
}

/// Simulates and scores `[reference, proposals…]` on the scene, keeping every tracker input
/// and simulated state (what `pdm check` compares). [`evaluate_scores`] gives the same scores
/// without keeping the states, faster for large batches.
pub fn evaluate(
    scene: &Scene,
    observation: &Observation,
    reference: &[State; NUM_STATES],
    proposals: &[Proposal],
    config: ScorerConfig,
    mode: Normalisation,
) -> Evaluation {
    let simulator = SimulatorConfig::default();
    let mut interpolated = Vec::with_capacity(proposals.len() + 1);
    interpolated.push(*reference);
    interpolated
        .extend(proposals.par_iter().map(|p| proposal_states(&scene.ego, scene.ego_time_us, p)).collect::<Vec<_>>());
    // The reference is fitted as given, in the global frame; each proposal as the streamed
    // path makes it ready (`TrackerInput`).
    let plan = SamplingPlan::at(scene.ego_time_us);
    let simulated: Vec<[State; NUM_STATES]> = interpolated
        .par_iter()
        .enumerate()
        .map(|(row, states)| match row {
            0 => simulate(&scene.ego, states, &scene.vehicle, &simulator),
            _ => {
                let proposal = &proposals[row - 1];
                let poses: [Pose; NUM_STATES] =
                    std::array::from_fn(|k| [states[k][idx::X], states[k][idx::Y], states[k][idx::HEADING]]);
                let fit = Fit::of_proposal(&plan, proposal, &simulator);
                let input = TrackerInput::with_poses(scene, &plan, poses, &relative_headings_cos_sin(proposal), fit);
                simulate_fitted(&scene.ego, &input.poses, input.given(), &scene.vehicle, &simulator).0
            }
        })
        .collect();
    let previous_simulated: Vec<[State; NUM_STATES]> =
        proposals.par_iter().filter_map(|p| scene.previous_frame_simulation(p, &config, &simulator)).collect();
    let map = scene.drivable_map_for(reference, proposals);
    let inputs = BatchInputs::new(scene, observation, &config);
    let ctx = inputs.context(scene, &map, observation, config);
    let mut metrics: Vec<_> = simulated.par_iter().map(|s| score_proposal(&ctx, s)).collect();
    if !previous_simulated.is_empty() {
        for (m, (now, before)) in metrics[1..].iter_mut().zip(simulated[1..].iter().zip(&previous_simulated)) {
            m.two_frame_extended_comfort = Some(two_frame_extended_comfort(now, before));
        }
    }
    let scores = normalise(metrics, &config, mode);
    Evaluation { interpolated, simulated, previous_simulated, scores }
}

/// What scoring one batch on a scene reads besides the observation and the map, built once per
/// batch: the centerline, v2's red lights and ego past, and the objects' reach.
pub(crate) struct BatchInputs {
    centerline: Polyline,
    extended: ExtendedContext,
    reach: Option<ObjectReach>,
}

impl BatchInputs {
    pub(crate) fn new(scene: &Scene, observation: &Observation, config: &ScorerConfig) -> Self {
        Self {
            centerline: scene.centerline(),
            extended: scene.extended_context(config),
            reach: ObjectReach::new(observation),
        }
    }

    pub(crate) fn context<'a>(
        &'a self,
        scene: &Scene,
        map: &'a DrivableMap,
        observation: &'a Observation,
        config: ScorerConfig,
    ) -> ScoringContext<'a> {
        ScoringContext {
            observation,
            map,
            centerline: &self.centerline,
            vehicle: scene.vehicle,
            config,
            extended: &self.extended,
            start_progress: Some(crate::scorer::start_progress(&self.centerline, &scene.ego, &scene.vehicle)),
            reach: self.reach.as_ref(),
        }
    }
}

/// Proposals simulated and scored together by [`evaluate_scores`]: a chunk's states stay in
/// the core's cache between conversion, simulation and scoring.
const CHUNK: usize = 128;

/// The scores [`evaluate`] gives, bit for bit, without keeping the states: each chunk of
/// proposals is converted, simulated and scored before the next, so an 8192-proposal batch
/// never holds its 2 × 29 MB of states.
pub fn evaluate_scores(
    scene: &Scene,
    observation: &Observation,
    reference: &[State; NUM_STATES],
    proposals: &[Proposal],
    config: ScorerConfig,
    mode: Normalisation,
) -> BatchScores {
    let map = scene.drivable_map_for(reference, proposals);
    evaluate_scores_on(&map, scene, observation, reference, proposals, config, mode)
}

/// [`evaluate_scores`] on a map the caller built for the scene (with
/// [`Scene::drivable_map_for_proposals`], say, shared with PDM-Closed's
/// [`crate::pdm_closed::plan_on`]).
pub fn evaluate_scores_on(
    map: &DrivableMap,
    scene: &Scene,
    observation: &Observation,
    reference: &[State; NUM_STATES],
    proposals: &[Proposal],
    config: ScorerConfig,
    mode: Normalisation,
) -> BatchScores {
    evaluate_with_cos_sin(map, scene, observation, reference, proposals, None, config, mode, false).0
}

/// [`evaluate_scores_on`] for a prepared vocabulary (its relative headings' cos and sin and its
/// reference fits taken once for every scene it is scored on): the same scores.
// Never inlined: its name is what `--toggle-collect` counts the streamed path by (pdm/README;
// `crate::carry` reaches the same path without it).
#[inline(never)]
pub fn evaluate_vocabulary_on(
    map: &DrivableMap,
    scene: &Scene,
    observation: &Observation,
    reference: &[State; NUM_STATES],
    vocabulary: &Vocabulary,
    config: ScorerConfig,
    mode: Normalisation,
) -> BatchScores {
    evaluate_recording(map, scene, observation, reference, vocabulary, config, mode, false).0
}

/// [`evaluate_vocabulary_on`], keeping (when `record`) what [`crate::carry`] carries to the
/// next scene.
#[allow(clippy::too_many_arguments)]
pub(crate) fn evaluate_recording(
    map: &DrivableMap,
    scene: &Scene,
    observation: &Observation,
    reference: &[State; NUM_STATES],
    vocabulary: &Vocabulary,
    config: ScorerConfig,
    mode: Normalisation,
    record: bool,
) -> (BatchScores, Option<Recording>) {
    let fits = vocabulary.reference_fits(&SamplingPlan::at(scene.ego_time_us), &SimulatorConfig::default());
    let prepared = PreparedParts { cos_sin: vocabulary.relative_cos_sin(), fits: &fits };
    let proposals = vocabulary.proposals();
    evaluate_with_cos_sin(map, scene, observation, reference, proposals, Some(prepared), config, mode, record)
}

/// [`evaluate_scores`] for a prepared vocabulary.
pub fn evaluate_vocabulary(
    scene: &Scene,
    observation: &Observation,
    reference: &[State; NUM_STATES],
    vocabulary: &Vocabulary,
    config: ScorerConfig,
    mode: Normalisation,
) -> BatchScores {
    let map = scene.drivable_map_for(reference, vocabulary);
    evaluate_vocabulary_on(&map, scene, observation, reference, vocabulary, config, mode)
}

/// What a prepared vocabulary gives the streamed scoring, one entry per proposal.
#[derive(Clone, Copy)]
struct PreparedParts<'a> {
    cos_sin: &'a [crate::trajectory::RelativeCosSin],
    fits: &'a [Option<ReferenceFit>],
}

/// The streamed scoring of both: the proposals' relative-heading cos and sin and their fits
/// from a prepared vocabulary when given, computed with each proposal's poses otherwise (the
/// same bits).
#[allow(clippy::too_many_arguments)]
fn evaluate_with_cos_sin(
    map: &DrivableMap,
    scene: &Scene,
    observation: &Observation,
    reference: &[State; NUM_STATES],
    proposals: &[Proposal],
    prepared: Option<PreparedParts>,
    config: ScorerConfig,
    mode: Normalisation,
    record: bool,
) -> (BatchScores, Option<Recording>) {
    let simulator = SimulatorConfig::default();
    let inputs = BatchInputs::new(scene, observation, &config);
    let ctx = inputs.context(scene, map, observation, config);
    let reference_metrics = score_proposal(&ctx, &simulate(&scene.ego, reference, &scene.vehicle, &simulator));
    let plan = SamplingPlan::at(scene.ego_time_us);
    let order = locality_order(proposals);
    let chunks: Vec<(Vec<_>, Vec<Simulated>)> = order
        .par_chunks(CHUNK)
        .map(|chunk| {
            let score = |i: u32, (simulated, heading_sin_cos): &Simulated| {
                let mut metrics = score_proposal_streamed(&ctx, simulated, heading_sin_cos);
                metrics.two_frame_extended_comfort = scene
                    .previous_frame_simulation(&proposals[i as usize], &config, &simulator)
                    .map(|before| two_frame_extended_comfort(simulated, &before));
                metrics
            };
            let mut metrics = Vec::with_capacity(chunk.len());
            let mut kept: Vec<Simulated> = Vec::with_capacity(if record { chunk.len() } else { 0 });
            let mut groups = chunk.chunks_exact(LANES);
            let mut simulated = [NO_SIMULATION; LANES];
            let mut inputs: [TrackerInput; LANES] = Default::default();
            for group in &mut groups {
                for (input, &i) in inputs.iter_mut().zip(group) {
                    make_input(input, scene, &plan, proposals, prepared, &simulator, i);
                }
                let poses = std::array::from_fn(|lane| &inputs[lane].poses);
                let given = std::array::from_fn(|lane| inputs[lane].given());
                simulate_lanes(&scene.ego, poses, given, &scene.vehicle, &simulator, &mut simulated);
                metrics.extend(group.iter().zip(&simulated).map(|(&i, s)| score(i, s)));
                if record {
                    kept.extend_from_slice(&simulated);
                }
            }
            for &i in groups.remainder() {
                let input = &mut inputs[0];
                make_input(input, scene, &plan, proposals, prepared, &simulator, i);
                let simulated = simulate_fitted(&scene.ego, &input.poses, input.given(), &scene.vehicle, &simulator);
                metrics.push(score(i, &simulated));
                if record {
                    kept.push(simulated);
                }
            }
            (metrics, kept)
        })
        .collect();
    let (visited, simulated): (Vec<Vec<ProposalMetrics>>, Vec<_>) = chunks.into_iter().unzip();
    let scores = assemble(reference_metrics, &order, visited.iter().flatten(), &config, mode);
    (scores, record.then_some(Recording { order, simulated, metrics: visited }))
}

/// The batch's scores from the reference's metrics and the proposals' in visiting `order`.
/// Each proposal's metrics are copied once, straight into their slot: a batch's metrics are
/// megabytes, and copying them through a list of slots first was a few per cent of step 2.
pub(crate) fn assemble<'m>(
    reference_metrics: ProposalMetrics,
    order: &[u32],
    visited: impl IntoIterator<Item = &'m ProposalMetrics>,
    config: &ScorerConfig,
    mode: Normalisation,
) -> BatchScores {
    let mut by_proposal: Vec<Option<&ProposalMetrics>> = vec![None; order.len()];
    for (&i, m) in order.iter().zip(visited) {
        by_proposal[i as usize] = Some(m);
    }
    let mut metrics = Vec::with_capacity(order.len() + 1);
    metrics.push(reference_metrics);
    metrics.extend(by_proposal.into_iter().map(|m| m.expect("every proposal is scored once").clone()));
    normalise(metrics, config, mode)
}

/// Makes proposal `i`'s tracker input in `input`: its relative headings' cos and sin and its
/// fit from the prepared vocabulary when given, computed here otherwise.
fn make_input<'p>(
    input: &mut TrackerInput<'p>,
    scene: &Scene,
    plan: &SamplingPlan,
    proposals: &[Proposal],
    prepared: Option<PreparedParts<'p>>,
    simulator: &SimulatorConfig,
    i: u32,
) {
    let (i, proposal) = (i as usize, &proposals[i as usize]);
    match prepared {
        Some(p) => input.make(scene, plan, proposal, &p.cos_sin[i], Fit::shared(p.fits[i].as_ref())),
        None => {
            let fit = Fit::of_proposal(plan, proposal, simulator);
            input.make(scene, plan, proposal, &relative_headings_cos_sin(proposal), fit);
        }
    }
}

/// Cell of [`locality_order`]'s grid, metres.
const LOCALITY_CELL_M: f64 = 1.0;

/// The order in which [`evaluate_scores_on`] visits the proposals: by the Morton code of
/// their end points on a [`LOCALITY_CELL_M`] grid, so that consecutive proposals (which then
/// drive nearly the same path) ask the same raster and occupancy cells, still in cache,
/// instead of each its own (a vocabulary's trajectories come in no spatial order, and the map
/// lookups were the scorer's cache misses). A proposal's metrics depend on it alone and go
/// back to its own slot, so the order changes no result; the sort is stable, so it is
/// deterministic, and a non-finite end point just sorts somewhere.
fn locality_order(proposals: &[Proposal]) -> Vec<u32> {
    let key = |p: &Proposal| {
        let last = p[NUM_POSES - 1];
        // 2¹⁵ m either way; farther (or non-finite) end points share the border cells.
        let cell = |v: f64| ((v / LOCALITY_CELL_M).clamp(-32_768.0, 32_767.0) as i32 + 32_768) as u32;
        morton(cell(last[0]), cell(last[1]))
    };
    let mut order: Vec<u32> = (0..proposals.len() as u32).collect();
    order.sort_by_cached_key(|&i| key(&proposals[i as usize]));
    order
}

/// The Morton (Z-order) code of two 16-bit cell coordinates: their bits interleaved.
fn morton(x: u32, y: u32) -> u32 {
    let spread = |v: u32| {
        let mut v = v & 0xffff;
        v = (v | (v << 8)) & 0x00ff_00ff;
        v = (v | (v << 4)) & 0x0f0f_0f0f;
        v = (v | (v << 2)) & 0x3333_3333;
        (v | (v << 1)) & 0x5555_5555
    };
    spread(x) | (spread(y) << 1)
}

/// How far beyond the proposals' poses the map's rasters reach, metres: the box's farthest
/// corner plus a tracking error no LQR run comes near. Simulated states are only known after
/// simulation, which streamed scoring does chunk by chunk; a point beyond the rasters is asked
/// of the polygons, with the same answer.
pub const REACH_MARGIN_M: f64 = 10.0;

/// The box around the reference's states and every proposal's poses (in the scene's frame),
/// widened by [`REACH_MARGIN_M`].
fn reach(scene: &Scene, reference: &[State], proposals: &[Proposal]) -> Option<Aabb> {
    let (x0, y0, h0) =
        (scene.ego[crate::state::idx::X], scene.ego[crate::state::idx::Y], scene.ego[crate::state::idx::HEADING]);
    let (sin, cos) = trig::sin_cos(h0);
    let (mut min, mut max) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    let mut add = |x: f64, y: f64| {
        if x.is_finite() && y.is_finite() {
            min = [min[0].min(x), min[1].min(y)];
            max = [max[0].max(x), max[1].max(y)];
        }
    };
    add(x0, y0);
    for s in reference {
        add(s[crate::state::idx::X], s[crate::state::idx::Y]);
    }
    for proposal in proposals {
        for pose in proposal {
            add(x0 + cos * pose[0] - sin * pose[1], y0 + sin * pose[0] + cos * pose[1]);
        }
    }
    (min[0] <= max[0]).then(|| Aabb { min, max }.expanded(REACH_MARGIN_M))
}

/// EP normalised over the batch, or each proposal paired with the reference.
fn normalise(metrics: Vec<ProposalMetrics>, config: &ScorerConfig, mode: Normalisation) -> BatchScores {
    match mode {
        Normalisation::Batch => aggregate(metrics, config),
        Normalisation::Pairwise => {
            let pairs: Vec<BatchScores> =
                (1..metrics.len()).map(|i| aggregate(vec![metrics[0].clone(), metrics[i].clone()], config)).collect();
            let pick = |f: &dyn Fn(&BatchScores) -> f64| pairs.iter().map(f).collect::<Vec<_>>();
            BatchScores {
                proposals: pairs.iter().map(|p| p.proposals[1].clone()).collect(),
                driving_direction_compliance: pick(&|p| p.driving_direction_compliance[1]),
                multiplicative_product: pick(&|p| p.multiplicative_product[1]),
                ego_progress: pick(&|p| p.ego_progress[1]),
                score: pick(&|p| p.score[1]),
            }
        }
    }
}

/// A trajectory of 41 global states (t = 0 … 4 s) as a proposal: its poses at 0.1 … 4.0 s in
/// the frame of the ego's initial rear axle.
pub fn to_proposal(ego: &State, states: &[State; NUM_STATES]) -> Proposal {
    let (x0, y0, h0) = (ego[crate::state::idx::X], ego[crate::state::idx::Y], ego[crate::state::idx::HEADING]);
    let (s, c) = trig::sin_cos(h0);
    std::array::from_fn(|t| {
        let state = &states[t + 1];
        let (dx, dy) = (state[crate::state::idx::X] - x0, state[crate::state::idx::Y] - y0);
        [c * dx + s * dy, -s * dx + c * dy, crate::state::normalize_angle(state[crate::state::idx::HEADING] - h0)]
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The visiting order is a permutation of the proposals that brings neighbours together:
    /// on the Hydra vocabulary (which comes in no spatial order) consecutive end points lie far
    /// closer in it than in the vocabulary's own order.
    #[test]
    fn locality_order_is_a_permutation_of_nearby_neighbours() {
        let vocab = crate::vocab::hydra_8192();
        let order = locality_order(&vocab);
        let mut seen = vec![false; vocab.len()];
        for &i in &order {
            assert!(!std::mem::replace(&mut seen[i as usize], true), "proposal {i} visited twice");
        }
        assert!(seen.iter().all(|s| *s));
        let mean_step = |indices: &mut dyn Iterator<Item = usize>| {
            let ends: Vec<[f64; 3]> = indices.map(|i| vocab[i][NUM_POSES - 1]).collect();
            let total: f64 = ends.windows(2).map(|w| trig::hypot(w[1][0] - w[0][0], w[1][1] - w[0][1])).sum();
            total / (ends.len() - 1) as f64
        };
        let (given, ordered) = (mean_step(&mut (0..vocab.len())), mean_step(&mut order.iter().map(|&i| i as usize)));
        assert!(ordered * 5.0 < given, "mean step between end points {ordered:.2} m ordered, {given:.2} m given");
        // Non-finite end points are ordered too (the scorer refuses them later, or not).
        let mut odd = vocab[..3].to_vec();
        odd[1][NUM_POSES - 1] = [f64::NAN, f64::INFINITY, 0.0];
        assert_eq!(locality_order(&odd).len(), 3);
    }
}
