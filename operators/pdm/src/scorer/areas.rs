//! NAVSIM's ego areas of every step (several lanes, off the drivable area, oncoming), from
//! what the map says under the ego box's corners and centre.
//!
//! Off the drivable area and oncoming are read for every step (DAC and DDC sum over them).
//! Several lanes is read only where NC or TTC classify a contact at that step, and it is the
//! costly one: where a lane's boundary crosses a corner's raster cell, only that lane's polygon
//! test tells whether it holds the corner. Streamed scoring therefore settles it only where the
//! map answers it in passing (all four corners share one settled cell answer: most steps, as
//! 82 % of the AV2 bench scene's corners lie in settled cells) and leaves the other steps open
//! ([`MultipleLanes`]), settling a step when a classification asks for it
//! ([`SpecialAreas::multiple_lanes`]); the answers are the same, so the sub-scores are the same
//! bits, and on a pool's scenes the polygon tests were about a tenth of scoring.

use std::cell::Cell;

use crate::geometry::Point;
use crate::map::DrivableMap;
use crate::state::{CENTER, NUM_STATES};

use super::proposal::StepBoxes;

/// NAVSIM's several-lanes ego area at each step: more than one lane holds a corner of the ego
/// box and none holds all four. Each step is held, not held, or open (not asked of the map
/// yet); [`crate::scene::evaluate`] and [`super::score_proposal`] settle every step, the
/// streamed scoring of a batch only the steps it answers in passing.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct MultipleLanes {
    /// Bit t: step t is settled and several lanes hold the ego there.
    held: u64,
    /// Bit t: step t is open.
    open: u64,
}

const _: () = assert!(NUM_STATES <= 64);

impl MultipleLanes {
    /// Step `t`'s answer, `None` where it is open.
    pub fn at(&self, t: usize) -> Option<bool> {
        (self.open >> t & 1 == 0).then_some(self.held >> t & 1 == 1)
    }

    /// Whether every step is settled.
    pub fn is_settled(&self) -> bool {
        self.open == 0
    }

    /// Settles the open steps from `other`, the same proposal's areas with more steps settled;
    /// `None` where the two disagree on a step both settled.
    pub fn settled_from(&self, other: &MultipleLanes) -> Option<MultipleLanes> {
        let both = !self.open & !other.open;
        (self.held & both == other.held & both).then_some(MultipleLanes {
            held: (self.held & !self.open) | (other.held & self.open),
            open: self.open & other.open,
        })
    }

    fn set(&mut self, t: usize, held: Option<bool>) {
        let bit = 1u64 << t;
        self.held &= !bit;
        self.open &= !bit;
        match held {
            Some(true) => self.held |= bit,
            Some(false) => {}
            None => self.open |= bit,
        }
    }
}

/// How much of [`MultipleLanes`] a scoring settles.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Settle {
    /// Every step (what `pdm check` and the single-proposal scorer report).
    EveryStep,
    /// The steps the map answers without a lane polygon test; the rest is settled on demand.
    InPassing,
}

/// NAVSIM's ego areas of every step.
pub(super) struct EgoAreas {
    pub multiple_lanes: MultipleLanes,
    pub non_drivable: [bool; NUM_STATES],
    pub oncoming: [bool; NUM_STATES],
}

pub(super) fn ego_areas(map: &DrivableMap, coords: &StepBoxes, settle: Settle) -> EgoAreas {
    let mut areas = EgoAreas {
        multiple_lanes: MultipleLanes::default(),
        non_drivable: [false; NUM_STATES],
        oncoming: [false; NUM_STATES],
    };
    for (t, ego_box) in coords.iter().enumerate() {
        let corners = &[ego_box[0], ego_box[1], ego_box[2], ego_box[3]];
        let cells = map.corner_cells(corners);
        // Mostly the four corners lie inside the same lanes, away from every boundary: each
        // lane then holds all four, so the step is not in several lanes.
        if let Some((_, drivable)) = DrivableMap::shared_answer_of(&cells) {
            areas.non_drivable[t] = !drivable;
        } else if settle == Settle::EveryStep {
            let under = areas_corner_by_corner(map, corners);
            areas.multiple_lanes.set(t, Some(under.multiple_lanes()));
            areas.non_drivable[t] = under.off_drivable;
        } else {
            areas.multiple_lanes.set(t, None);
            areas.non_drivable[t] = corners.iter().zip(cells).any(|(c, cell)| !map.in_drivable_area_at(*c, cell));
        }
        areas.oncoming[t] = !map.in_route_lane(ego_box[CENTER]);
    }
    areas
}

/// What the map says of the ego box's corners, asked corner by corner (where
/// [`DrivableMap::shared_corner_answer`] has none): whether more than one lane holds a corner,
/// whether one lane holds all four (the two facts NAVSIM's multiple-lanes area is made of), and
/// whether a corner is off the drivable area; each corner asked of the map once.
fn areas_corner_by_corner(map: &DrivableMap, corners: &[Point]) -> CornerAreas {
    // Each lane holding a corner, with one bit per corner it holds.
    let mut held: [(u32, u8); 32] = [(0, 0); 32];
    let mut count = 0;
    let mut overflow = false;
    let mut off_drivable = false;
    for (k, corner) in corners.iter().enumerate() {
        off_drivable |= !map.lanes_and_drivable_at(*corner, |lane| {
            if let Some((_, corners_held)) = held[..count].iter_mut().find(|(l, _)| *l == lane) {
                *corners_held |= 1 << k;
            } else if count < held.len() {
                held[count] = (lane, 1 << k);
                count += 1;
            } else {
                overflow = true;
            }
        });
    }
    if overflow {
        // More lanes than the list holds: a lane holding all four holds the first corner.
        let mut holds_all = false;
        map.for_each_lane_containing(corners[0], |lane| {
            let polygon = &map.polygons[lane as usize];
            holds_all |= corners[1..].iter().all(|c| polygon.contains(*c));
        });
        return CornerAreas { several_lanes: true, one_lane_holds_all: holds_all, off_drivable };
    }
    let all = (1u8 << corners.len()) - 1;
    CornerAreas {
        several_lanes: count > 1,
        one_lane_holds_all: held[..count].iter().any(|(_, corners_held)| *corners_held == all),
        off_drivable,
    }
}

struct CornerAreas {
    several_lanes: bool,
    one_lane_holds_all: bool,
    off_drivable: bool,
}

impl CornerAreas {
    fn multiple_lanes(&self) -> bool {
        self.several_lanes && !self.one_lane_holds_all
    }
}

/// The ego areas in which NAVSIM holds a lateral collision, or an object not behind within
/// TTC's reach, against the ego: open several-lanes steps are asked of the map when a
/// classification reads them (and kept for the rest of the proposal's scoring).
pub(super) struct SpecialAreas<'a> {
    map: &'a DrivableMap,
    coords: &'a StepBoxes,
    multiple_lanes: Cell<MultipleLanes>,
    non_drivable: &'a [bool; NUM_STATES],
}

impl<'a> SpecialAreas<'a> {
    pub fn new(
        map: &'a DrivableMap,
        coords: &'a StepBoxes,
        multiple_lanes: MultipleLanes,
        non_drivable: &'a [bool; NUM_STATES],
    ) -> Self {
        Self { map, coords, multiple_lanes: Cell::new(multiple_lanes), non_drivable }
    }

    #[inline]
    pub fn multiple_lanes(&self, t: usize) -> bool {
        let mut known = self.multiple_lanes.get();
        known.at(t).unwrap_or_else(|| {
            // Open: the step's corners have no shared answer.
            let held = areas_corner_by_corner(self.map, &self.coords[t][..4]).multiple_lanes();
            known.set(t, Some(held));
            self.multiple_lanes.set(known);
            held
        })
    }

    #[inline]
    pub fn non_drivable(&self, t: usize) -> bool {
        self.non_drivable[t]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn open_steps_settle_from_a_settled_mask() {
        let mut streamed = MultipleLanes::default();
        streamed.set(3, None);
        streamed.set(5, Some(true));
        let mut settled = MultipleLanes::default();
        settled.set(3, Some(true));
        settled.set(5, Some(true));
        assert_eq!((streamed.at(3), streamed.at(5), streamed.at(4)), (None, Some(true), Some(false)));
        assert!(!streamed.is_settled());
        assert_eq!(streamed.settled_from(&settled), Some(settled));
        // A step both settled, answered differently.
        settled.set(5, Some(false));
        assert_eq!(streamed.settled_from(&settled), None);
    }
}
