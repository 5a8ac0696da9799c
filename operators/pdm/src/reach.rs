//! The objects a proposal can reach, for NC's and TTC's box queries.
//!
//! NC and TTC ask a step's occupancy map for the boxes near an ego box about 170 times per
//! proposal. Most of a real scene's objects are nowhere near a given proposal: an AV2 scene
//! holds 86 of them, and a proposal's whole path, its TTC projections included, passes a few.
//! [`ObjectReach`] keeps, once per scene, each object's bounding box over every stretch of 10
//! steps and where its box lies in every step's map; [`Candidates::for_proposal`] takes, per
//! stretch, the objects whose bounding box there meets what the proposal's queries landing in
//! the stretch can reach, and where they are few, such a query tests their boxes at its step
//! directly instead of walking the map's grid. Either way a query reports exactly
//! the boxes whose bounding box overlaps the query's (the grid's contract), so the scores are
//! the same bits; only the order of the boxes within one query may differ, which NC and TTC
//! do not depend on (`OccupancyMap::for_each_candidate`).

use crate::geometry::Aabb;
use crate::observation::{Observation, OccupiedBox, all_finite};
use crate::scorer::ScorerConfig;
use crate::state::{DT, NUM_STATES, State, idx};

/// At most this many objects within one stretch of a proposal's reach are tested directly;
/// with more, that stretch's queries walk the map's grid (testing a dozen boxes per query
/// costs what the grid does). On the AV2 bench scene 4 costs more than 8; 12 and 16 the same.
pub const MAX_NEAR_OBJECTS: usize = 8;

/// At most this many objects within the proposal's whole reach are sorted into its stretches.
const MAX_REACHED_OBJECTS: usize = 32;

/// The steps are taken in stretches of this many: a stretch's objects are those its own
/// queries can meet, far fewer than the whole path's where objects move.
const STRETCH_STEPS: usize = 10;

/// Observations of at most this many stretches (80 steps) get the objects' reach.
const MAX_STRETCHES: usize = 8;

/// No box of the object in that map.
const NO_BOX: u32 = u32::MAX;

/// Each object's bounding box over every stretch of steps and the index of its box in every
/// step's map, built once per scene.
#[derive(Debug, Clone)]
pub struct ObjectReach {
    objects: usize,
    stretches: usize,
    /// Per object, the union of its finite boxes' bounding boxes over all steps (the empty box
    /// if none).
    bounds: Vec<Aabb>,
    /// `stretch_bounds[stretch * objects + object]`: the same over the stretch's steps.
    stretch_bounds: Vec<Aabb>,
    /// `box_index[map * objects + object]`: the object's box in that map, or [`NO_BOX`].
    box_index: Vec<u32>,
    /// `box_aabbs[map * objects + object]`: that box's bounding box (the empty box, which
    /// overlaps nothing, where there is none), so a query reads no box record it rejects.
    box_aabbs: Vec<Aabb>,
    /// `window_bounds[step * objects + object]`: the union of the object's bounding boxes
    /// over the [`TTC_WINDOW_STEPS`] steps from `step` (those of the observation), so that TTC
    /// can pass over a step none of whose projections can meet the object.
    window_bounds: Vec<Aabb>,
}

/// The steps [`ObjectReach`]'s window bounds span: TTC's projections 0 … 9 steps ahead.
pub const TTC_WINDOW_STEPS: usize = 10;

impl ObjectReach {
    /// `None` where a map holds two boxes of one object (each query then walks the grid, which
    /// reports both) or the observation is longer than [`MAX_STRETCHES`] stretches.
    pub fn new(observation: &Observation) -> Option<Self> {
        let objects = observation.objects.len();
        let stretches = observation.steps().div_ceil(STRETCH_STEPS);
        if stretches > MAX_STRETCHES {
            return None;
        }
        let mut box_index = vec![NO_BOX; observation.maps.len() * objects];
        for (m, map) in observation.maps.iter().enumerate() {
            for (i, b) in map.boxes.iter().enumerate() {
                // The grid holds finite boxes only: a box it leaves out is never a candidate.
                if !all_finite(&b.aabb) {
                    continue;
                }
                let slot = box_index.get_mut(m * objects + b.object as usize)?;
                if *slot != NO_BOX {
                    return None;
                }
                *slot = i as u32;
            }
        }
        let mut stretch_bounds = vec![Aabb::default(); stretches * objects];
        for (step, &m) in observation.global_to_local.iter().enumerate() {
            let map = &observation.maps[m];
            for (object, &i) in box_index[m * objects..(m + 1) * objects].iter().enumerate() {
                if i != NO_BOX {
                    let bounds = &mut stretch_bounds[step / STRETCH_STEPS * objects + object];
                    *bounds = Aabb::union_of([&*bounds, &map.boxes[i as usize].aabb]);
                }
            }
        }
        let bounds =
            (0..objects).map(|o| Aabb::union_of((0..stretches).map(|s| &stretch_bounds[s * objects + o]))).collect();
        let box_aabbs: Vec<Aabb> =
            box_index
                .iter()
                .enumerate()
                .map(|(slot, &i)| {
                    if i == NO_BOX { Aabb::default() } else { observation.maps[slot / objects].boxes[i as usize].aabb }
                })
                .collect();
        let steps = observation.steps();
        let mut window_bounds = vec![Aabb::default(); steps * objects];
        for step in (0..steps).rev() {
            let m = observation.global_to_local[step];
            for object in 0..objects {
                let mut bounds = box_aabbs[m * objects + object];
                for later in step + 1..(step + TTC_WINDOW_STEPS).min(steps) {
                    let m = observation.global_to_local[later];
                    bounds = Aabb::union_of([&bounds, &box_aabbs[m * objects + object]]);
                }
                window_bounds[step * objects + object] = bounds;
            }
        }
        Some(Self { objects, stretches, bounds, stretch_bounds, box_index, box_aabbs, window_bounds })
    }
}

/// Where a proposal's queries find their candidate boxes.
pub struct Candidates<'a> {
    observation: &'a Observation,
    near: Option<Near<'a>>,
}

/// The few objects within each stretch of a proposal's reach.
struct Near<'a> {
    reach: &'a ObjectReach,
    objects: [[u32; MAX_NEAR_OBJECTS]; MAX_STRETCHES],
    /// Per stretch, how many objects it lists, or `None`: too many, its queries walk the grid.
    counts: [Option<u8>; MAX_STRETCHES],
}

impl<'a> Near<'a> {
    /// No object within the proposal's reach: every stretch lists none.
    fn none_in_reach(reach: &'a ObjectReach) -> Self {
        let counts = std::array::from_fn(|stretch| (stretch < reach.stretches).then_some(0));
        Near { reach, objects: [[0; MAX_NEAR_OBJECTS]; MAX_STRETCHES], counts }
    }
}

impl<'a> Candidates<'a> {
    /// The candidates of a proposal whose ego boxes are `ego_aabbs` at `states`: NC asks about
    /// the boxes themselves, TTC about them moved along the heading at the step's speed for
    /// up to [`ttc_lookahead_s`]; a stretch's reach is the union of the boxes whose queries
    /// land in it, grown by the farthest such move.
    pub fn for_proposal(
        observation: &'a Observation,
        reach: Option<&'a ObjectReach>,
        config: &ScorerConfig,
        states: &[State; NUM_STATES],
        ego_aabbs: &[Aabb; NUM_STATES],
    ) -> Self {
        let near = reach.and_then(|reach| {
            if reach.objects == 0 {
                return Some(Near::none_in_reach(reach));
            }
            // The root of the largest squared speed, not the largest of 41 `hypot` calls: the
            // two differ by a rounding, which the growth's margin covers; an overflow to
            // infinity leaves the reach unbounded, and the queries then walk the grid.
            let max_speed_squared = states
                .iter()
                .map(|s| s[idx::VX] * s[idx::VX] + s[idx::VY] * s[idx::VY])
                .fold(0.0, |a, b| if b > a { b } else { a });
            let max_speed = max_speed_squared.sqrt();
            let lookahead_s = ttc_lookahead_s(config);
            // A projection moves a box by (cos, sin)·speed·Δt, each factor at most 1, the
            // speed or Δt: the margin covers their rounding many times over.
            let grow = max_speed * lookahead_s * (1.0 + 1e-9) + 1e-6;
            let own = own_stretch_hulls(ego_aabbs);
            let whole = Aabb::union_of(own.iter()).expanded(grow);
            if !all_finite(&whole) {
                return None;
            }
            let mut reached = [0u32; MAX_REACHED_OBJECTS];
            let mut count = 0;
            for (object, bounds) in reach.bounds.iter().enumerate() {
                if bounds.overlaps(&whole) {
                    if count == MAX_REACHED_OBJECTS {
                        return None;
                    }
                    reached[count] = object as u32;
                    count += 1;
                }
            }
            if count == 0 {
                return Some(Near::none_in_reach(reach));
            }
            // A stretch's queries come from its own steps' boxes and, projected, from those
            // up to `projected_steps` before it: the hulls of as many stretches back cover them.
            let stretches_back = ttc_last_projection_step(config).div_ceil(STRETCH_STEPS);
            let mut near =
                Near { reach, objects: [[0; MAX_NEAR_OBJECTS]; MAX_STRETCHES], counts: [None; MAX_STRETCHES] };
            for stretch in 0..reach.stretches {
                let queries =
                    Aabb::union_of(own[stretch.saturating_sub(stretches_back)..=stretch].iter()).expanded(grow);
                let bounds = &reach.stretch_bounds[stretch * reach.objects..(stretch + 1) * reach.objects];
                let mut listed = 0;
                near.counts[stretch] = Some(0);
                for &object in &reached[..count] {
                    if bounds[object as usize].overlaps(&queries) {
                        if listed == MAX_NEAR_OBJECTS {
                            near.counts[stretch] = None;
                            break;
                        }
                        near.objects[stretch][listed] = object;
                        listed += 1;
                        near.counts[stretch] = Some(listed as u8);
                    }
                }
            }
            Some(near)
        });
        Self { observation, near }
    }

    pub fn observation(&self) -> &'a Observation {
        self.observation
    }

    /// Whether every query of the proposal finds no box: no object lies within its reach, so
    /// NC and TTC have nothing to test.
    pub fn reach_nothing(&self) -> bool {
        self.near.as_ref().is_some_and(|near| near.counts[..near.reach.stretches].iter().all(|c| *c == Some(0)))
    }

    /// The proposal's objects one by one, where every stretch lists its objects and they are
    /// at most [`FEW_OBJECTS`] in all (`None` otherwise: ask [`Self::for_each`]).
    pub fn few_objects(&self) -> Option<FewObjects<'a>> {
        let near = self.near.as_ref()?;
        let mut few =
            FewObjects { observation: self.observation, reach: near.reach, objects: [(0, 0); FEW_OBJECTS], count: 0 };
        for (stretch, count) in near.counts[..near.reach.stretches].iter().enumerate() {
            for &object in &near.objects[stretch][..(*count)? as usize] {
                let bit = 1u8 << stretch;
                if let Some((_, stretches)) = few.objects[..few.count].iter_mut().find(|(o, _)| *o == object) {
                    *stretches |= bit;
                } else if few.count < FEW_OBJECTS {
                    few.objects[few.count] = (object, bit);
                    few.count += 1;
                } else {
                    return None;
                }
            }
        }
        Some(few)
    }

    /// How many stretches of steps test their objects directly (the rest walk the grid).
    pub fn direct_stretches(&self) -> usize {
        self.near.as_ref().map_or(0, |near| near.counts.iter().filter(|c| c.is_some()).count())
    }

    /// Calls `f` with every box of step `step` whose bounding box overlaps `aabb`, each once
    /// (`OccupancyMap::for_each_candidate`'s answer, perhaps in another order).
    #[inline]
    pub fn for_each(&self, step: usize, aabb: &Aabb, mut f: impl FnMut(&OccupiedBox)) {
        let stretch = step / STRETCH_STEPS;
        let listed = match &self.near {
            Some(near) if stretch < MAX_STRETCHES => near.counts[stretch].map(|count| (near, count as usize)),
            _ => None,
        };
        let Some((near, count)) = listed else {
            return self.observation.at(step).for_each_candidate(aabb, f);
        };
        if count == 0 || !all_finite(aabb) {
            return;
        }
        let m = self.observation.global_to_local[step];
        let map = &self.observation.maps[m];
        let row = m * near.reach.objects..(m + 1) * near.reach.objects;
        let (indices, aabbs) = (&near.reach.box_index[row.clone()], &near.reach.box_aabbs[row]);
        for &object in &near.objects[stretch][..count] {
            if aabbs[object as usize].overlaps(aabb) {
                f(&map.boxes[indices[object as usize] as usize]);
            }
        }
    }
}

/// At most this many objects within a proposal's reach are taken object by object
/// ([`Candidates::few_objects`]).
pub const FEW_OBJECTS: usize = 4;

/// The objects a proposal's queries can meet, where they are few, each with the stretches
/// whose queries can meet it (bit `k` for stretch `k`): NC and TTC can then follow each object
/// through the steps instead of asking every step's query for its boxes.
pub struct FewObjects<'a> {
    observation: &'a Observation,
    reach: &'a ObjectReach,
    objects: [(u32, u8); FEW_OBJECTS],
    count: usize,
}

impl<'a> FewObjects<'a> {
    /// Each object and the stretches whose queries can meet it.
    pub fn objects(&self) -> &[(u32, u8)] {
        &self.objects[..self.count]
    }

    /// The stretch bit of a step.
    #[inline]
    pub fn stretch_bit(step: usize) -> u8 {
        1 << (step / STRETCH_STEPS)
    }

    /// Whether any of the object's boxes over the [`TTC_WINDOW_STEPS`] steps from `step` may
    /// meet `aabb`: where not, no query of those steps with a box inside `aabb` finds it.
    #[inline]
    pub fn window_may_meet(&self, object: u32, step: usize, aabb: &Aabb) -> bool {
        self.reach.window_bounds[step * self.reach.objects + object as usize].overlaps(aabb)
    }

    /// The object's box at `step` where its bounding box overlaps `aabb` (the query
    /// [`Candidates::for_each`] would report it to), else `None`.
    #[inline]
    pub fn box_meeting(&self, object: u32, step: usize, aabb: &Aabb) -> Option<&'a OccupiedBox> {
        let m = self.observation.global_to_local[step];
        let slot = m * self.reach.objects + object as usize;
        // A query box that is not finite finds nothing, as in `Candidates::for_each`.
        if !self.reach.box_aabbs[slot].overlaps(aabb) || !all_finite(aabb) {
            return None;
        }
        Some(&self.observation.maps[m].boxes[self.reach.box_index[slot] as usize])
    }
}

/// Per stretch, the bounding box of the ego boxes of its own steps (the empty box past the
/// last; `Aabb::union_of` leaves a NaN coordinate out, and such a box's queries find nothing).
fn own_stretch_hulls(ego_aabbs: &[Aabb; NUM_STATES]) -> [Aabb; MAX_STRETCHES] {
    const { assert!(NUM_STATES <= MAX_STRETCHES * STRETCH_STEPS) };
    let mut hulls = [Aabb::default(); MAX_STRETCHES];
    for (hull, steps) in hulls.iter_mut().zip(ego_aabbs.chunks(STRETCH_STEPS)) {
        *hull = Aabb::union_of(steps);
    }
    hulls
}

/// The steps TTC projects the ego box ahead by: NAVSIM projects it 0, 0.3, 0.6 and 0.9 s
/// ahead; v2 takes its horizon window.
pub fn ttc_projection_steps(config: &ScorerConfig) -> std::iter::StepBy<std::ops::Range<usize>> {
    let projection_steps = ((config.future_collision_horizon_window * 10.0) as usize).max(1);
    (0..if config.extended { projection_steps } else { 10 }).step_by(3)
}

/// The last of [`ttc_projection_steps`].
pub fn ttc_last_projection_step(config: &ScorerConfig) -> usize {
    let projection_steps = ((config.future_collision_horizon_window * 10.0) as usize).max(1);
    (if config.extended { projection_steps } else { 10 } - 1) / 3 * 3
}

/// The steps TTC looks at: NAVSIM projects the box 0, 0.3, 0.6 and 0.9 s ahead; v2 stops
/// where the last projection would leave the horizon, v1 reads the observation's 5 s.
pub fn ttc_steps(config: &ScorerConfig) -> usize {
    if config.extended { NUM_STATES - ttc_last_projection_step(config) } else { NUM_STATES }
}

/// How far ahead TTC's last projection lies, seconds.
pub fn ttc_lookahead_s(config: &ScorerConfig) -> f64 {
    ttc_last_projection_step(config) as f64 * DT
}
