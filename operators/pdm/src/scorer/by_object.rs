//! NC and TTC object by object, for a proposal whose reach holds few objects
//! ([`crate::reach::Candidates::few_objects`]).
//!
//! Both metrics are a first event per object, folded over the objects:
//! - NC: an object counts from the first step the ego box touches it. An at-fault touch gives
//!   its value (0 with an agent, 0.5 with a static object) at that step; otherwise NC ignores
//!   the object from then on. Later touches of an object touched at fault add no lower value
//!   and no earlier step. NC is the least value and its step the earliest at-fault step.
//! - TTC: an object counts from the first (step, projection), in that order, whose projected
//!   box touches it. Either that is an infraction at the step, or TTC ignores the object from
//!   then on. TTC's step is the earliest infraction's.
//!
//! The step-by-step search ([`super::proposal`]) visits the same events in another order and
//! stops where nothing later can change its answer, so both give the same values and steps.
//! Here each object is followed through its own steps alone, and only in the stretches whose
//! queries can meet it; no step's query walks a list of boxes.

use super::areas::SpecialAreas;
use super::proposal::{StepBoxes, at_fault_value, is_ttc_infraction};
use super::{ScorerConfig, ScoringContext};
use crate::geometry::{Aabb, Point};
use crate::reach::{FEW_OBJECTS, FewObjects, TTC_WINDOW_STEPS, ttc_projection_steps, ttc_steps};
use crate::state::{DT, NUM_STATES, State, idx, planar_norm};

/// TTC's projections ([`ttc_projection_steps`]), each with its time ahead, seconds.
struct Projections {
    steps: [(usize, f64); MAX_PROJECTIONS],
    count: usize,
    /// The last projection's time ahead, where every projection lands within
    /// [`TTC_WINDOW_STEPS`] of its step.
    within_window: Option<f64>,
}

/// More projections than this (a horizon past 4.5 s) are taken one at a time.
const MAX_PROJECTIONS: usize = 16;

impl Projections {
    /// `None` where the configuration has more than [`MAX_PROJECTIONS`].
    fn of(config: &ScorerConfig) -> Option<Self> {
        if ttc_projection_steps(config).len() > MAX_PROJECTIONS {
            return None;
        }
        let mut projections = Self { steps: [(0, 0.0); MAX_PROJECTIONS], count: 0, within_window: None };
        for (slot, f) in projections.steps.iter_mut().zip(ttc_projection_steps(config)) {
            *slot = (f, f as f64 * DT);
            projections.count += 1;
        }
        let last = projections.steps().last().copied();
        projections.within_window = last.filter(|(f, _)| *f < TTC_WINDOW_STEPS).map(|(_, delta_t)| delta_t);
        Some(projections)
    }

    fn steps(&self) -> &[(usize, f64)] {
        &self.steps[..self.count]
    }
}

/// NC and its first at-fault step, and TTC and its step, of one proposal.
pub(super) struct ObjectScores {
    pub nc: f64,
    pub collision_time_idx: Option<usize>,
    pub ttc: f64,
    pub ttc_time_idx: Option<usize>,
}

/// NC and TTC of a proposal with ego boxes `coords` (bounding boxes `ego_aabbs`), object by
/// object; `None` for a configuration with more TTC projections than this takes.
pub(super) fn score_few_objects(
    ctx: &ScoringContext,
    few: &FewObjects,
    states: &[State; NUM_STATES],
    heading_sin_cos: &[(f64, f64); NUM_STATES],
    coords: &StepBoxes,
    ego_aabbs: &[Aabb; NUM_STATES],
    areas: &SpecialAreas,
) -> Option<ObjectScores> {
    let projections = Projections::of(&ctx.config)?;
    let ego = EgoSteps { states, heading_sin_cos, coords, ego_aabbs, areas };
    let nc = no_at_fault_collisions(ctx, few, &ego);
    let ttc_time_idx = time_to_collision(ctx, few, &ego, &projections, &nc.untouched_before);
    Some(ObjectScores {
        nc: nc.value,
        collision_time_idx: nc.collision_time_idx,
        ttc: if ttc_time_idx.is_some() { 0.0 } else { 1.0 },
        ttc_time_idx,
    })
}

/// What NC and TTC read of the ego, step by step.
struct EgoSteps<'a> {
    states: &'a [State; NUM_STATES],
    heading_sin_cos: &'a [(f64, f64); NUM_STATES],
    coords: &'a StepBoxes,
    ego_aabbs: &'a [Aabb; NUM_STATES],
    areas: &'a SpecialAreas<'a>,
}

/// NC, its first at-fault step, and per object the step before which the unprojected ego box
/// touches it nowhere (TTC's first projection is that box, so it need not test those steps
/// again).
struct Collisions {
    value: f64,
    collision_time_idx: Option<usize>,
    untouched_before: [usize; FEW_OBJECTS],
}

fn no_at_fault_collisions(ctx: &ScoringContext, few: &FewObjects, ego: &EgoSteps) -> Collisions {
    let observation = ctx.observation;
    let mut collisions = Collisions { value: 1.0, collision_time_idx: None, untouched_before: [0; FEW_OBJECTS] };
    for (k, &(object, stretches)) in few.objects().iter().enumerate() {
        if observation.collided.contains(&object) {
            continue;
        }
        // Once an agent is hit at fault, only an earlier step can change NC's answer.
        let steps =
            if collisions.value == 0.0 { collisions.collision_time_idx.unwrap_or(NUM_STATES) } else { NUM_STATES };
        collisions.untouched_before[k] = steps;
        for t in 0..steps {
            if stretches & FewObjects::stretch_bit(t) == 0 {
                continue;
            }
            let Some(b) = few.box_meeting(object, t, &ego.ego_aabbs[t]) else { continue };
            let corners: [Point; 4] = [ego.coords[t][0], ego.coords[t][1], ego.coords[t][2], ego.coords[t][3]];
            if !b.meets(&corners) {
                continue;
            }
            collisions.untouched_before[k] = t;
            if let Some(value) = at_fault_value(observation, ego.states, ego.coords, ego.areas, t, b) {
                collisions.value = collisions.value.min(value);
                collisions.collision_time_idx = Some(collisions.collision_time_idx.map_or(t, |c| c.min(t)));
            }
            break;
        }
    }
    collisions
}

/// TTC's step: the earliest infraction over the objects.
fn time_to_collision(
    ctx: &ScoringContext,
    few: &FewObjects,
    ego: &EgoSteps,
    projections: &Projections,
    untouched_before: &[usize; FEW_OBJECTS],
) -> Option<usize> {
    let config = &ctx.config;
    let mut ttc_time_idx: Option<usize> = None;
    for (k, &(object, stretches)) in few.objects().iter().enumerate() {
        if ctx.observation.collided.contains(&object) {
            continue;
        }
        // Only an earlier infraction can change TTC's step.
        let steps = ttc_time_idx.unwrap_or(ttc_steps(config));
        'steps: for t in 0..steps {
            let s = &ego.states[t];
            let speed = planar_norm(s[idx::VX], s[idx::VY]);
            if speed < config.stopped_speed_threshold {
                continue; // a stopped ego is never in a TTC infraction
            }
            let (sin, cos) = ego.heading_sin_cos[t];
            let (dx_per_s, dy_per_s) = (cos * speed, sin * speed);
            let ego_aabb = &ego.ego_aabbs[t];
            if let Some(last_delta_t) = projections.within_window {
                // Every projected box lies between the box and its last projection (the moves
                // grow with Δt, and rounding is monotone): where none of the object's boxes
                // of the window meets that sweep, no projection of this step finds it.
                let (dx, dy) = (dx_per_s * last_delta_t, dy_per_s * last_delta_t);
                let sweep = Aabb {
                    min: [ego_aabb.min[0].min(ego_aabb.min[0] + dx), ego_aabb.min[1].min(ego_aabb.min[1] + dy)],
                    max: [ego_aabb.max[0].max(ego_aabb.max[0] + dx), ego_aabb.max[1].max(ego_aabb.max[1] + dy)],
                };
                if !few.window_may_meet(object, t, &sweep) {
                    continue;
                }
            }
            for &(f, delta_t) in projections.steps() {
                if stretches & FewObjects::stretch_bit(t + f) == 0 || (f == 0 && t < untouched_before[k]) {
                    continue;
                }
                let (dx, dy) = (dx_per_s * delta_t, dy_per_s * delta_t);
                // The projected corners' bounding box is the ego box's moved by the same
                // step, bit for bit (a translation; rounding is monotone).
                let aabb = Aabb {
                    min: [ego_aabb.min[0] + dx, ego_aabb.min[1] + dy],
                    max: [ego_aabb.max[0] + dx, ego_aabb.max[1] + dy],
                };
                let Some(b) = few.box_meeting(object, t + f, &aabb) else { continue };
                let projected: [Point; 4] =
                    std::array::from_fn(|c| [ego.coords[t][c][0] + dx, ego.coords[t][c][1] + dy]);
                if !b.meets(&projected) {
                    continue;
                }
                if is_ttc_infraction(ctx.map, s, t, b, ego.areas, &mut None) {
                    ttc_time_idx = Some(t);
                }
                break 'steps;
            }
        }
    }
    ttc_time_idx
}
