//! One proposal's sub-scores, stage by stage as the data moves: the ego boxes, what the map
//! says under them, NC, DAC, DDC, EP's raw progress, TTC, comfort and v2's metrics.

use super::areas::{Settle, SpecialAreas, ego_areas};
use super::by_object::score_few_objects;
use super::{ProposalMetrics, ScorerConfig, ScoringContext, ddc_from_progress, window_len};
use crate::comfort;
use crate::extended;
use crate::geometry::{Aabb, Point, segment_intersects_convex};
use crate::map::DrivableMap;
use crate::observation::{Observation, OccupiedBox};
use crate::reach::{Candidates, ttc_projection_steps, ttc_steps};
use crate::state::{
    CENTER, FRONT_LEFT, FRONT_RIGHT, NUM_STATES, State, ego_coords_with_left, idx, left_sin_cos_of_states,
};
use crate::trig;

/// The ego box of every step: four corners (front-left, rear-left, rear-right, front-right)
/// and the centre.
pub(super) type StepBoxes = [[Point; 5]; NUM_STATES];

/// nuPlan's `get_agent_relative_angle`: the angle between the ego heading and the vector to
/// the agent (NaN when they coincide, so neither ahead nor behind).
#[inline]
fn relative_angle(ego: &State, target: Point) -> f64 {
    let (vx, vy) = (target[0] - ego[idx::X], target[1] - ego[idx::Y]);
    let norm = (vx * vx + vy * vy).sqrt();
    let (ex, ey) = (trig::cos(ego[idx::HEADING]), trig::sin(ego[idx::HEADING]));
    trig::acos(ex * (vx / norm) + ey * (vy / norm))
}

const AHEAD_RAD: f64 = 30.0 * std::f64::consts::PI / 180.0;
const BEHIND_RAD: f64 = 150.0 * std::f64::consts::PI / 180.0;

fn is_agent_ahead(ego: &State, target: Point) -> bool {
    relative_angle(ego, target) < AHEAD_RAD
}

fn is_agent_behind(ego: &State, target: Point) -> bool {
    relative_angle(ego, target) > BEHIND_RAD
}

/// Speeds at or below this count as stopped in the collision classifier.
const CLASSIFIER_STOPPED_SPEED: f64 = 5e-2;

/// Scores one simulated proposal.
pub fn score_proposal(ctx: &ScoringContext, states: &[State; NUM_STATES]) -> ProposalMetrics {
    score_proposal_with(ctx, states, &std::array::from_fn(|t| trig::sin_cos(states[t][idx::HEADING])))
}

/// [`score_proposal`] given every state's `trig::sin_cos(heading)`
/// ([`crate::simulate::simulate_with_headings`] returns them).
pub fn score_proposal_with(
    ctx: &ScoringContext,
    states: &[State; NUM_STATES],
    heading_sin_cos: &[(f64, f64); NUM_STATES],
) -> ProposalMetrics {
    score_proposal_settling(ctx, states, heading_sin_cos, Settle::EveryStep)
}

/// [`score_proposal_with`] as a batch's streamed scoring makes it: the same sub-scores, the
/// several-lanes area settled only where the map answers it in passing ([`super::MultipleLanes`]).
pub(crate) fn score_proposal_streamed(
    ctx: &ScoringContext,
    states: &[State; NUM_STATES],
    heading_sin_cos: &[(f64, f64); NUM_STATES],
) -> ProposalMetrics {
    score_proposal_settling(ctx, states, heading_sin_cos, Settle::InPassing)
}

#[inline(always)]
fn score_proposal_settling(
    ctx: &ScoringContext,
    states: &[State; NUM_STATES],
    heading_sin_cos: &[(f64, f64); NUM_STATES],
    settle: Settle,
) -> ProposalMetrics {
    let boxes = EgoBoxes::new(ctx, states, heading_sin_cos);
    let mut metrics = score_ego(ctx, states, &boxes, settle);
    score_objects(ctx, states, heading_sin_cos, &boxes, &mut metrics);
    metrics
}

/// [`score_proposal_with`] where every sub-score but NC and TTC is known: `metrics` holds what
/// the same simulated proposal gave on a scene with the same ego, map, route and v2 inputs
/// (they read nothing else), and gets this scene's NC and TTC, with their steps. `left_sin_cos`
/// holds every state's [`crate::state::left_sin_cos`], kept with the states.
pub fn rescore_objects(
    ctx: &ScoringContext,
    states: &[State; NUM_STATES],
    heading_sin_cos: &[(f64, f64); NUM_STATES],
    left_sin_cos: &[(f64, f64); NUM_STATES],
    metrics: &mut ProposalMetrics,
) {
    let coords: StepBoxes = std::array::from_fn(|t| {
        let s = &states[t];
        ego_coords_with_left(s[idx::X], s[idx::Y], heading_sin_cos[t], left_sin_cos[t], &ctx.vehicle)
    });
    score_objects(ctx, states, heading_sin_cos, &EgoBoxes::of(coords), metrics);
}

/// The ego box of every step, as corners and centre and as bounding boxes.
struct EgoBoxes {
    coords: StepBoxes,
    aabbs: [Aabb; NUM_STATES],
}

impl EgoBoxes {
    fn new(ctx: &ScoringContext, states: &[State; NUM_STATES], heading_sin_cos: &[(f64, f64); NUM_STATES]) -> Self {
        let left_sin_cos = left_sin_cos_of_states(states);
        let coords: StepBoxes = std::array::from_fn(|t| {
            let s = &states[t];
            ego_coords_with_left(s[idx::X], s[idx::Y], heading_sin_cos[t], left_sin_cos[t], &ctx.vehicle)
        });
        Self::of(coords)
    }

    fn of(coords: StepBoxes) -> Self {
        let aabbs = std::array::from_fn(|t| Aabb::of(&coords[t][..4]));
        Self { coords, aabbs }
    }
}

/// Every sub-score the ego, the map, the route and v2's inputs decide alone (NC and TTC,
/// which the objects decide, are left at 1 without a step, for [`score_objects`]).
fn score_ego(ctx: &ScoringContext, states: &[State; NUM_STATES], boxes: &EgoBoxes, settle: Settle) -> ProposalMetrics {
    let (config, coords) = (&ctx.config, &boxes.coords);
    let areas = ego_areas(ctx.map, coords, settle);
    let dac = if areas.non_drivable.iter().any(|x| *x) { 0.0 } else { 1.0 };
    let (ddc, oncoming_progress) = driving_direction(ctx.map, config, coords, &areas.oncoming);
    let progress_raw_m = progress(ctx, coords);
    let comfort = if comfort::is_comfortable(states) { 1.0 } else { 0.0 };

    let (traffic_light_compliance, lane_keeping, history_comfort) = if config.extended {
        let steps = extended::lane_keeping_steps(config.lane_keeping_horizon_window);
        (
            extended::traffic_light_compliance(coords, &ctx.extended.red_lights),
            extended::lane_keeping(coords, ctx.map, ctx.centerline, config.lane_keeping_deviation_limit, steps),
            ctx.extended.history.as_ref().map_or(1.0, |h| h.comfort(states, &ctx.vehicle)),
        )
    } else {
        (1.0, 1.0, 1.0)
    };

    ProposalMetrics {
        no_at_fault_collisions: 1.0,
        drivable_area_compliance: dac,
        driving_direction_compliance: ddc,
        time_to_collision_within_bound: 1.0,
        comfort,
        progress_raw_m,
        collision_time_idx: None,
        ttc_time_idx: None,
        ego_area_multiple_lanes: areas.multiple_lanes,
        ego_area_non_drivable: areas.non_drivable,
        ego_area_oncoming: areas.oncoming,
        oncoming_progress: config.ddc_v10_window_bug.then(|| Box::new(oncoming_progress)),
        traffic_light_compliance,
        lane_keeping,
        history_comfort,
        two_frame_extended_comfort: None,
    }
}

/// NC and TTC, with their steps, into `metrics` (whose ego areas NAVSIM's collision classes
/// and TTC read).
fn score_objects(
    ctx: &ScoringContext,
    states: &[State; NUM_STATES],
    heading_sin_cos: &[(f64, f64); NUM_STATES],
    boxes: &EgoBoxes,
    metrics: &mut ProposalMetrics,
) {
    let candidates = Candidates::for_proposal(ctx.observation, ctx.reach, &ctx.config, states, &boxes.aabbs);
    // Where no object lies within the proposal's reach, every query would find nothing.
    if candidates.reach_nothing() {
        (metrics.no_at_fault_collisions, metrics.collision_time_idx) = (1.0, None);
        (metrics.time_to_collision_within_bound, metrics.ttc_time_idx) = (1.0, None);
        return;
    }
    let areas =
        SpecialAreas::new(ctx.map, &boxes.coords, metrics.ego_area_multiple_lanes, &metrics.ego_area_non_drivable);
    let few = candidates.few_objects();
    let by_object =
        few.and_then(|few| score_few_objects(ctx, &few, states, heading_sin_cos, &boxes.coords, &boxes.aabbs, &areas));
    if let Some(scores) = by_object {
        (metrics.no_at_fault_collisions, metrics.collision_time_idx) = (scores.nc, scores.collision_time_idx);
        (metrics.time_to_collision_within_bound, metrics.ttc_time_idx) = (scores.ttc, scores.ttc_time_idx);
        return;
    }
    let collisions = no_at_fault_collisions(&candidates, states, &boxes.coords, &boxes.aabbs, &areas);
    let (ttc, ttc_time_idx) = time_to_collision(ctx, &candidates, states, heading_sin_cos, boxes, &areas, &collisions);
    (metrics.no_at_fault_collisions, metrics.collision_time_idx) = (collisions.nc, collisions.collision_time_idx);
    (metrics.time_to_collision_within_bound, metrics.ttc_time_idx) = (ttc, ttc_time_idx);
}

/// NC, its first at-fault step, and what TTC reuses of the search.
struct Collisions {
    nc: f64,
    collision_time_idx: Option<usize>,
    /// Per step, whether NC looked at it and whether a box TTC does not ignore from the start
    /// may touch the ego there: TTC's first projection is the ego box itself, so it can skip
    /// a step where none does. A box NC had already ignored is not tested again; it counts as
    /// touching, and TTC tests it (unless it ignores it by then).
    examined: [bool; NUM_STATES],
    contact: [bool; NUM_STATES],
}

/// NAVSIM's collision classes for the ego at step `t` touching box `b`: NC's value for an
/// at-fault collision (0 with an agent, 0.5 with a static object), `None` where the ego is not
/// at fault (NC then ignores the object from there on).
#[inline]
pub(super) fn at_fault_value(
    observation: &Observation,
    states: &[State; NUM_STATES],
    coords: &StepBoxes,
    areas: &SpecialAreas,
    t: usize,
    b: &OccupiedBox,
) -> Option<f64> {
    let object = &observation.objects[b.object as usize];
    let s = &states[t];
    let ego_speed = crate::state::planar_norm(s[idx::VX], s[idx::VY]);
    #[derive(PartialEq)]
    enum Collision {
        StoppedEgo,
        StoppedTrack,
        ActiveRear,
        ActiveFront,
        ActiveLateral,
    }
    let kind = if ego_speed <= CLASSIFIER_STOPPED_SPEED {
        Collision::StoppedEgo
    } else if object.is_stopped() {
        Collision::StoppedTrack
    } else if is_agent_behind(s, b.centroid) {
        Collision::ActiveRear
    } else if segment_intersects_convex(coords[t][FRONT_LEFT], coords[t][FRONT_RIGHT], &b.corners) {
        Collision::ActiveFront
    } else {
        Collision::ActiveLateral
    };
    let at_fault = kind == Collision::ActiveFront
        || kind == Collision::StoppedTrack
        || (kind == Collision::ActiveLateral && (areas.multiple_lanes(t) || areas.non_drivable(t)));
    at_fault.then(|| if object.object_type.is_agent() { 0.0 } else { 0.5 })
}

/// NC. Once an agent is hit at fault (NC = 0) nothing later can change NC or the first
/// collision step, so the search stops there.
fn no_at_fault_collisions(
    candidates: &Candidates,
    states: &[State; NUM_STATES],
    coords: &StepBoxes,
    ego_aabbs: &[Aabb; NUM_STATES],
    areas: &SpecialAreas,
) -> Collisions {
    let observation = candidates.observation();
    let mut ignored: Vec<u32> = observation.collided.clone();
    let mut nc = 1.0f64;
    let mut collision_time_idx = None;
    let mut examined = [false; NUM_STATES];
    let mut contact = [false; NUM_STATES];
    for t in 0..NUM_STATES {
        let ego: [Point; 4] = [coords[t][0], coords[t][1], coords[t][2], coords[t][3]];
        examined[t] = true;
        candidates.for_each(t, &ego_aabbs[t], |b| {
            // nc is 0 only after an at-fault contact at this very step (the loop stops there).
            if nc == 0.0 {
                return;
            }
            if ignored.contains(&b.object) {
                // Nothing NC has left to learn of it, so it is not tested; an object touching
                // from the start TTC ignores too.
                contact[t] |= !observation.collided.contains(&b.object);
                return;
            }
            let touching = b.meets(&ego);
            contact[t] |= touching;
            if !touching {
                return;
            }
            if let Some(value) = at_fault_value(observation, states, coords, areas, t, b) {
                nc = nc.min(value);
                collision_time_idx = Some(collision_time_idx.map_or(t, |c: usize| c.min(t)));
            } else {
                ignored.push(b.object);
            }
        });
        if nc == 0.0 {
            break;
        }
    }
    Collisions { nc, collision_time_idx, examined, contact }
}

/// DDC (v1.1: a 1 s window over time, per proposal; v2 leaves intersections out) and the
/// distance driven in oncoming lanes per step.
fn driving_direction(
    map: &DrivableMap,
    config: &ScorerConfig,
    coords: &StepBoxes,
    oncoming: &[bool; NUM_STATES],
) -> (f64, [f64; NUM_STATES]) {
    let mut oncoming_progress = [0.0; NUM_STATES];
    for t in 1..NUM_STATES {
        if oncoming[t] && !(config.extended && map.in_intersection(coords[t][CENTER])) {
            let (a, b) = (coords[t - 1][CENTER], coords[t][CENTER]);
            oncoming_progress[t] = ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt();
        }
    }
    let horizon = window_len(config);
    let max_window = (0..NUM_STATES)
        .map(|t| oncoming_progress[t.saturating_sub(horizon)..=t].iter().sum::<f64>())
        .fold(f64::NEG_INFINITY, f64::max);
    (ddc_from_progress(max_window, config), oncoming_progress)
}

/// EP's raw progress along the centerline, metres, clipped at 0.
fn progress(ctx: &ScoringContext, coords: &StepBoxes) -> f64 {
    let start = match ctx.start_progress {
        Some((point, progress)) if point == coords[0][CENTER] => progress,
        _ => ctx.centerline.project(coords[0][CENTER]),
    };
    let end = ctx.centerline.project(coords[NUM_STATES - 1][CENTER]);
    (end - start).max(0.0)
}

/// Whether the ego at step `t` (state `s`), its box projected onto box `b`, is in a TTC
/// infraction: the object lies ahead, or not behind where the ego is in a special area
/// (several lanes, off the drivable area, an intersection: asked of the map once per step,
/// `in_intersection`). Otherwise TTC ignores the object from there on.
#[inline]
pub(super) fn is_ttc_infraction(
    map: &DrivableMap,
    s: &State,
    t: usize,
    b: &OccupiedBox,
    areas: &SpecialAreas,
    in_intersection: &mut Option<bool>,
) -> bool {
    let special_area = areas.multiple_lanes(t)
        || areas.non_drivable(t)
        || *in_intersection.get_or_insert_with(|| map.in_intersection([s[idx::X], s[idx::Y]]));
    is_agent_ahead(s, b.centroid) || (special_area && !is_agent_behind(s, b.centroid))
}

/// TTC and its step. The first infraction decides both: the search stops there.
fn time_to_collision(
    ctx: &ScoringContext,
    candidates: &Candidates,
    states: &[State; NUM_STATES],
    heading_sin_cos: &[(f64, f64); NUM_STATES],
    boxes: &EgoBoxes,
    areas: &SpecialAreas,
    collisions: &Collisions,
) -> (f64, Option<usize>) {
    let (config, observation, map) = (&ctx.config, ctx.observation, ctx.map);
    let (coords, ego_aabbs) = (&boxes.coords, &boxes.aabbs);
    let mut ttc = 1.0f64;
    let mut ttc_time_idx = None;
    let mut ttc_ignored: Vec<u32> = observation.collided.clone();
    for t in 0..ttc_steps(config) {
        let s = &states[t];
        let speed = crate::state::planar_norm(s[idx::VX], s[idx::VY]);
        if speed < config.stopped_speed_threshold {
            continue; // a stopped ego is never in a TTC infraction
        }
        let (sin, cos) = heading_sin_cos[t];
        let (dx_per_s, dy_per_s) = (cos * speed, sin * speed);
        let mut in_intersection: Option<bool> = None;
        for f in ttc_projection_steps(config) {
            if f == 0 && collisions.examined[t] && !collisions.contact[t] {
                // The unprojected box, against the same step's boxes: NC found none touching.
                continue;
            }
            let delta_t = f as f64 * crate::state::DT;
            let (dx, dy) = (dx_per_s * delta_t, dy_per_s * delta_t);
            // The projection is a translation, and rounding is monotone: the projected
            // corners' bounding box is the ego box's moved by the same step, bit for bit. The
            // corners themselves are made only for a box that may touch.
            let ego_aabb = &ego_aabbs[t];
            let aabb = Aabb {
                min: [ego_aabb.min[0] + dx, ego_aabb.min[1] + dy],
                max: [ego_aabb.max[0] + dx, ego_aabb.max[1] + dy],
            };
            let mut projected: Option<[Point; 4]> = None;
            candidates.for_each(t + f, &aabb, |b| {
                if ttc == 0.0 || ttc_ignored.contains(&b.object) {
                    return;
                }
                let projected = projected
                    .get_or_insert_with(|| std::array::from_fn(|c| [coords[t][c][0] + dx, coords[t][c][1] + dy]));
                if !b.meets(projected) {
                    return;
                }
                if is_ttc_infraction(map, s, t, b, areas, &mut in_intersection) {
                    ttc = 0.0;
                    ttc_time_idx = Some(t);
                } else {
                    ttc_ignored.push(b.object);
                }
            });
            if ttc == 0.0 {
                break;
            }
        }
        if ttc == 0.0 {
            break;
        }
    }
    (ttc, ttc_time_idx)
}
