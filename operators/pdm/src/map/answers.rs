//! Per-cell answers of a map raster: what a point anywhere in a cell gets from the scorer's map
//! queries, settled once when the raster is built, for the cells where no polygon test is needed.
//!
//! A raster cell lists the polygons that matter there ([`Entry`]). An ego corner asks which
//! lanes hold it and whether the drivable area does; when no lane's boundary crosses the cell and
//! the drivable answer does not hang on a boundary either, the answer is the same for every point
//! of the cell and fits one word: flags, the number of lanes (none, one, several) and the lane or
//! the set of lanes. Four cells in five are like that on real maps (82 % of the ego corners of
//! the Argoverse 2 bench scene at k = 8192, 80 % on the demo run), and such a corner then reads
//! one word instead of unpacking every entry and looking up its layers. The route-lane and
//! intersection questions get the same treatment, each with its own "known" flag.
//!
//! Where a boundary does matter the word says "not known" and the caller reads the cell's
//! entries as before; so every answer is the entries' answer (`tests/indexes.rs` checks them
//! against the polygons).

use super::layer_bits;
use super::raster::{Entry, Raster};

/// One cell's answers, packed: [`flags`] in the low byte, then the lane or set index.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct CellAnswer(u32);

mod flags {
    /// The lanes holding a point and whether the drivable area holds it are the same for
    /// every point of the cell.
    pub const CORNER_KNOWN: u32 = 1;
    pub const DRIVABLE: u32 = 1 << 1;
    pub const ROUTE_KNOWN: u32 = 1 << 2;
    pub const ROUTE: u32 = 1 << 3;
    pub const INTERSECTION_KNOWN: u32 = 1 << 4;
    pub const INTERSECTION: u32 = 1 << 5;
    /// Two bits: how many lanes hold the cell (0, 1, or 2 for several).
    pub const LANE_COUNT_SHIFT: u32 = 6;
    pub const ONE_LANE: u32 = 1 << LANE_COUNT_SHIFT;
    pub const SEVERAL_LANES: u32 = 2 << LANE_COUNT_SHIFT;
    /// Whether the drivable area holds a point is the same for every point of the cell, as
    /// where a lane boundary crosses the cell inside a roadblock (set wherever
    /// [`CORNER_KNOWN`] is).
    pub const DRIVABLE_KNOWN: u32 = 1 << 8;
    /// The lane (one lane) or the index of the lane set (several) above the flags.
    pub const PAYLOAD_SHIFT: u32 = 9;
    pub const PAYLOAD_LIMIT: usize = 1 << (32 - PAYLOAD_SHIFT);
}

impl CellAnswer {
    /// Whether [`CellAnswers::for_each_lane`] and [`CellAnswer::drivable`] answer an ego corner
    /// in this cell.
    #[inline]
    pub fn corner_known(self) -> bool {
        self.0 & flags::CORNER_KNOWN != 0
    }

    /// The bits an ego corner reads (lanes, drivable), when they are known: cells with equal
    /// parts answer every corner alike, whatever their route and intersection answers.
    #[inline]
    pub fn corner_part(self) -> Option<u32> {
        const OTHER_QUESTIONS: u32 =
            flags::ROUTE_KNOWN | flags::ROUTE | flags::INTERSECTION_KNOWN | flags::INTERSECTION;
        self.corner_known().then_some(self.0 & !OTHER_QUESTIONS)
    }

    /// How many lanes hold the cell: 0, 1, or 2 for several (meaningful when the corner is
    /// known).
    #[inline]
    pub fn lane_count(self) -> u8 {
        ((self.0 >> flags::LANE_COUNT_SHIFT) & 3) as u8
    }

    /// Whether the drivable area holds the cell (meaningful when the corner is known).
    #[inline]
    pub fn drivable(self) -> bool {
        self.0 & flags::DRIVABLE != 0
    }

    /// Whether the drivable area holds every point of the cell (`Some(true)`) or none
    /// (`Some(false)`); `None` where a drivable polygon's boundary decides.
    #[inline]
    pub fn drivable_area(self) -> Option<bool> {
        (self.0 & flags::DRIVABLE_KNOWN != 0).then_some(self.drivable())
    }

    /// Whether a route lane holds the cell, when that is the same for all its points.
    #[inline]
    pub fn route_lane(self) -> Option<bool> {
        (self.0 & flags::ROUTE_KNOWN != 0).then_some(self.0 & flags::ROUTE != 0)
    }

    /// Whether an intersection holds the cell, when that is the same for all its points.
    #[inline]
    pub fn intersection(self) -> Option<bool> {
        (self.0 & flags::INTERSECTION_KNOWN != 0).then_some(self.0 & flags::INTERSECTION != 0)
    }
}

/// The answers of every cell of one raster, and the lane sets of cells several lanes hold.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct CellAnswers {
    cells: Vec<CellAnswer>,
    /// Set `s` holds `set_lanes[set_offsets[s]..set_offsets[s + 1]]`, in increasing order.
    set_offsets: Vec<u32>,
    set_lanes: Vec<u32>,
}

impl CellAnswers {
    /// Settles each cell of `raster` from its entries, `layers` giving each polygon's
    /// [`layer_bits`].
    pub fn new(raster: &Raster, layers: &[u8]) -> Self {
        let mut answers =
            Self { cells: Vec::with_capacity(raster.cell_count()), set_offsets: vec![0], set_lanes: Vec::new() };
        let mut lanes: Vec<u32> = Vec::new();
        for cell in 0..raster.cell_count() {
            let answer = answers.settle(raster.entries(cell), layers, &mut lanes);
            answers.cells.push(answer);
        }
        answers
    }

    /// One cell's answer; `lanes` is scratch space.
    fn settle(&mut self, entries: &[u32], layers: &[u8], lanes: &mut Vec<u32>) -> CellAnswer {
        lanes.clear();
        let (mut inside, mut boundary) = (0u8, 0u8);
        for &e in entries {
            match Entry::unpack(e) {
                Entry::Inside(i) => {
                    let bits = layers[i as usize];
                    inside |= bits;
                    if bits & layer_bits::LANE != 0 {
                        lanes.push(i);
                    }
                }
                Entry::Boundary(i) => boundary |= layers[i as usize],
            }
        }
        // A layer's answer is known when an Inside entry says yes, or when no boundary of it
        // can say yes.
        let known = |bit: u8| inside & bit != 0 || boundary & bit == 0;
        let mut word = 0;
        if known(layer_bits::ROUTE_LANE) {
            word |= flags::ROUTE_KNOWN | if inside & layer_bits::ROUTE_LANE != 0 { flags::ROUTE } else { 0 };
        }
        if known(layer_bits::INTERSECTION) {
            word |= flags::INTERSECTION_KNOWN
                | if inside & layer_bits::INTERSECTION != 0 { flags::INTERSECTION } else { 0 };
        }
        if inside & layer_bits::DRIVABLE != 0 {
            word |= flags::DRIVABLE;
        }
        if known(layer_bits::DRIVABLE) {
            word |= flags::DRIVABLE_KNOWN;
        }
        // Every lane holding a point must be named, so no lane boundary may cross the cell.
        if boundary & layer_bits::LANE == 0 && known(layer_bits::DRIVABLE) {
            let payload = match lanes.len() {
                0 => Some(0),
                1 => ((lanes[0] as usize) < flags::PAYLOAD_LIMIT)
                    .then(|| flags::ONE_LANE | lanes[0] << flags::PAYLOAD_SHIFT),
                _ => self.set_of(lanes).map(|set| flags::SEVERAL_LANES | (set as u32) << flags::PAYLOAD_SHIFT),
            };
            if let Some(payload) = payload {
                word |= flags::CORNER_KNOWN | payload;
            }
        }
        CellAnswer(word)
    }

    /// The index of a lane set: the last one when it is the same (neighbouring cells mostly
    /// share their lanes), else a new one; `None` past what the payload holds.
    fn set_of(&mut self, lanes: &[u32]) -> Option<usize> {
        let sets = self.set_offsets.len() - 1;
        if sets > 0 && self.set(sets - 1) == lanes {
            return Some(sets - 1);
        }
        if sets >= flags::PAYLOAD_LIMIT {
            return None;
        }
        self.set_lanes.extend_from_slice(lanes);
        self.set_offsets.push(self.set_lanes.len() as u32);
        Some(sets)
    }

    fn set(&self, set: usize) -> &[u32] {
        &self.set_lanes[self.set_offsets[set] as usize..self.set_offsets[set + 1] as usize]
    }

    #[inline]
    pub fn get(&self, cell: usize) -> CellAnswer {
        self.cells[cell]
    }

    /// Calls `f` with each lane holding a cell whose corner answer is known, in increasing
    /// order (as the cell's entries list them).
    #[inline]
    pub fn for_each_lane(&self, answer: CellAnswer, mut f: impl FnMut(u32)) {
        debug_assert!(answer.corner_known());
        let payload = answer.0 >> flags::PAYLOAD_SHIFT;
        match answer.0 & (3 << flags::LANE_COUNT_SHIFT) {
            flags::ONE_LANE => f(payload),
            flags::SEVERAL_LANES => self.set(payload as usize).iter().for_each(|&l| f(l)),
            _ => {}
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Aabb;
    use crate::map::MapPolygon;

    fn square(x0: f64, y0: f64, x1: f64, y1: f64) -> Vec<[f64; 2]> {
        vec![[x0, y0], [x1, y0], [x1, y1], [x0, y1]]
    }

    fn lanes_of(answers: &CellAnswers, answer: CellAnswer) -> Vec<u32> {
        let mut lanes = Vec::new();
        answers.for_each_lane(answer, |l| lanes.push(l));
        lanes
    }

    /// Two overlapping lanes over a drivable area, one lane on the route, and an intersection:
    /// a cell inside both lanes names both (a set shared by its neighbours), a cell in one lane
    /// names it alone, a cell outside every lane but on the drivable area names none, and a cell
    /// a lane's edge crosses is left to the entries.
    #[test]
    fn cells_settle_what_every_point_of_them_gets() {
        let layers = [
            layer_bits::LANE | layer_bits::ROUTE_LANE,
            layer_bits::LANE,
            layer_bits::DRIVABLE,
            layer_bits::INTERSECTION,
        ];
        let polygons = vec![
            MapPolygon::new("a", super::super::Layer::Lane, square(0.0, 0.0, 6.0, 4.0)),
            MapPolygon::new("b", super::super::Layer::Lane, square(3.0, 0.0, 9.0, 4.0)),
            MapPolygon::new("road", super::super::Layer::Roadblock, square(-2.0, -2.0, 12.0, 6.0)),
            MapPolygon::new("x", super::super::Layer::Intersection, square(8.0, -2.0, 12.0, 6.0)),
        ];
        let window = Aabb { min: [-3.0, -1.0], max: [11.0, 5.0] };
        let raster = Raster::new(&polygons, &[0, 1, 2, 3], &window, 0.5);
        let answers = CellAnswers::new(&raster, &layers);
        let at = |p: [f64; 2]| answers.get(raster.cell_of(p).unwrap());

        let both = at([4.2, 2.2]);
        assert!(both.corner_known() && both.drivable());
        assert_eq!(lanes_of(&answers, both), [0, 1]);
        assert_eq!((both.route_lane(), both.intersection()), (Some(true), Some(false)));
        // The neighbouring cell shares the set.
        assert_eq!(at([4.7, 2.2]), both);

        let one = at([1.2, 2.2]);
        assert!(one.corner_known());
        assert_eq!(lanes_of(&answers, one), [0]);
        let other = at([7.2, 2.2]);
        assert_eq!(lanes_of(&answers, other), [1]);
        assert_eq!(other.route_lane(), Some(false));

        let shoulder = at([1.2, -0.7]);
        assert!(shoulder.corner_known() && shoulder.drivable());
        assert!(lanes_of(&answers, shoulder).is_empty());
        let junction = at([10.2, 2.2]);
        assert_eq!(junction.intersection(), Some(true));

        // Lane a's left edge x = 0 borders the cell [0, 0.5) × [2, 2.5): the entries decide.
        let edge = at([0.1, 2.2]);
        assert!(!edge.corner_known());
        assert_eq!(edge.route_lane(), None);
        assert_eq!(edge.intersection(), Some(false));
        // ... but the road holds all of it.
        assert_eq!(edge.drivable_area(), Some(true));
        assert_eq!(both.drivable_area(), Some(true));

        // The road's own edge x = -2 borders the cells on both sides of it; beyond them nothing
        // is drivable.
        assert_eq!(at([-1.9, 2.2]).drivable_area(), None);
        assert_eq!(at([-2.1, 2.2]).drivable_area(), None);
        assert_eq!(at([-2.9, 2.2]).drivable_area(), Some(false));
        assert!(at([-2.9, 2.2]).corner_known());
    }
}
