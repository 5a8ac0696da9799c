//! What the scorer collides the ego with: one occupancy map of object boxes per 0.1 s step, and
//! each object as it was first seen (`docs/spec/pdm.md` §1, "Observation").

use crate::cells::CellLists;
use crate::geometry::{Aabb, Point, QuadAxes, centroid, convex_quad_meets};
use crate::state::{normalize_angle, unwrap};
use crate::trig;

/// nuPlan's tracked-object types. Agents (`AGENT_TYPES`) give NC = 0 on an at-fault collision,
/// everything else 0.5.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ObjectType {
    Vehicle,
    Pedestrian,
    Bicycle,
    Ego,
    TrafficCone,
    Barrier,
    CzoneSign,
    GenericObject,
}

impl ObjectType {
    /// nuPlan's `TrackedObjectType` names.
    const NAMED: [(&'static str, ObjectType); 8] = [
        ("VEHICLE", Self::Vehicle),
        ("PEDESTRIAN", Self::Pedestrian),
        ("BICYCLE", Self::Bicycle),
        ("EGO", Self::Ego),
        ("TRAFFIC_CONE", Self::TrafficCone),
        ("BARRIER", Self::Barrier),
        ("CZONE_SIGN", Self::CzoneSign),
        ("GENERIC_OBJECT", Self::GenericObject),
    ];

    pub fn parse(name: &str) -> Option<Self> {
        let name = name.to_ascii_uppercase();
        Self::NAMED.iter().find(|(n, _)| *n == name).map(|(_, t)| *t)
    }

    pub fn name(self) -> &'static str {
        Self::NAMED.iter().find(|(_, t)| *t == self).map_or("GENERIC_OBJECT", |(n, _)| n)
    }

    pub fn is_agent(self) -> bool {
        matches!(self, Self::Vehicle | Self::Pedestrian | Self::Bicycle | Self::Ego)
    }
}

/// An object's logged track: states `(t, x, y, heading, vx, vy)` of its box centre at 2 Hz.
#[derive(Debug, Clone, PartialEq)]
pub struct AgentTrack {
    pub token: String,
    pub object_type: ObjectType,
    pub length: f64,
    pub width: f64,
    pub height: f64,
    pub states: Vec<[f64; 6]>,
}

/// An object as first seen: what the collision classifier looks at.
#[derive(Debug, Clone, PartialEq)]
pub struct TrackedObject {
    pub token: String,
    pub object_type: ObjectType,
    /// Box heading when first seen.
    pub heading: f64,
    /// Velocity when first seen (zero for non-agents).
    pub velocity: [f64; 2],
    pub length: f64,
    pub width: f64,
}

impl TrackedObject {
    /// nuPlan's `is_track_stopped`: not an agent, or first-seen speed ≤ 0.05 m/s.
    pub fn is_stopped(&self) -> bool {
        !self.object_type.is_agent()
            || (self.velocity[0] * self.velocity[0] + self.velocity[1] * self.velocity[1]).sqrt() <= 0.05
    }
}

/// One object's box in one occupancy map.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OccupiedBox {
    /// Index into [`Observation::objects`].
    pub object: u32,
    /// Front-left, rear-left, rear-right, front-right.
    pub corners: [Point; 4],
    pub centroid: Point,
    pub aabb: Aabb,
    /// The box's half of the separating-axis test, made once for the thousands of ego boxes
    /// tested against it ([`crate::geometry::convex_quad_meets`]).
    pub axes: QuadAxes,
}

impl OccupiedBox {
    pub fn new(object: u32, corners: [Point; 4]) -> Self {
        Self { object, corners, centroid: centroid(&corners), aabb: Aabb::of(&corners), axes: QuadAxes::of(&corners) }
    }

    /// Whether the ego box `ego` shares a point with this box ([`crate::geometry::convex_quads_intersect`]).
    #[inline]
    pub fn meets(&self, ego: &[Point; 4]) -> bool {
        convex_quad_meets(ego, &self.corners, &self.axes)
    }
}

/// The boxes of one step, with a uniform grid over their bounding boxes for overlap queries.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct OccupancyMap {
    pub boxes: Vec<OccupiedBox>,
    /// Each box's bounding box, by index, packed: a query's overlap tests read 32 bytes a box
    /// instead of striding through the boxes' 280 (on the tenth pool the overlap tests were a
    /// fifth of `score_objects`' perf samples, its two hottest instructions waiting on these
    /// loads).
    aabbs: Vec<Aabb>,
    grid: BoxGrid,
}

/// Box indices by grid cell.
#[derive(Debug, Clone, Default, PartialEq)]
struct BoxGrid {
    nx: usize,
    ny: usize,
    boxes: CellLists,
    /// Per box (by index), the cell of its bounding box's lower-left corner. The cell map is
    /// monotone, so the cell of max(box min, query min) is the larger of the two cells: the
    /// query's de-duplication compares integers instead of mapping a coordinate per box.
    min_cells: Vec<(u32, u32)>,
    /// The bounding box of every box the grid holds, its lower-left corner the grid's origin: a
    /// query outside it meets none (in a scene of a few agents most ego boxes are), and is
    /// answered without looking at a cell.
    bounds: Aabb,
    /// One bit per cell, set where the cell lists a box; rows of `words_per_row` words. A
    /// query meets no box unless a cell of its range is set: most ego boxes of a real scene
    /// lie among the agents' bounds but in empty cells, and these bits (a few hundred bytes
    /// per step, where the lists' offsets are kilobytes) answer them from the L1 cache.
    occupied: Vec<u64>,
    words_per_row: usize,
}

/// Whether all four coordinates of a box are finite. v − v is 0 for a finite v and NaN
/// otherwise, so the sum is 0 just when all four are: one test without branches, where
/// `is_finite` four times over an iterator was a quarter of an occupancy query's cost.
#[inline]
#[allow(clippy::eq_op)]
pub(crate) fn all_finite(aabb: &Aabb) -> bool {
    let [x0, y0] = aabb.min;
    let [x1, y1] = aabb.max;
    (x0 - x0) + (y0 - y0) + (x1 - x1) + (y1 - y1) == 0.0
}

/// Grid cell size, metres: about a car's length, so an ego box meets two to four cells.
const BOX_CELL_M: f64 = 6.0;

/// Grids at most this many cells on a side; boxes farther apart share the border cells.
const MAX_BOX_CELLS: usize = 256;

impl BoxGrid {
    fn new(boxes: &[OccupiedBox]) -> Self {
        let finite = boxes.iter().map(|b| &b.aabb).filter(|aabb| all_finite(aabb));
        let bounds = Aabb::union_of(finite);
        if !all_finite(&bounds) {
            return Self::default(); // no finite box
        }
        let cells = |extent: f64| (((extent / BOX_CELL_M).floor() as usize) + 1).min(MAX_BOX_CELLS);
        let mut grid = Self {
            nx: cells(bounds.max[0] - bounds.min[0]),
            ny: cells(bounds.max[1] - bounds.min[1]),
            bounds,
            ..Self::default()
        };
        let mut pairs: Vec<(u32, u32)> = Vec::new();
        grid.min_cells = vec![(0, 0); boxes.len()];
        for (i, b) in boxes.iter().enumerate() {
            if let Some((x0, x1, y0, y1)) = grid.cells_of(&b.aabb) {
                grid.min_cells[i] = (x0 as u32, y0 as u32);
                for y in y0..=y1 {
                    for x in x0..=x1 {
                        pairs.push(((y * grid.nx + x) as u32, i as u32));
                    }
                }
            }
        }
        grid.words_per_row = grid.nx.div_ceil(64);
        grid.occupied = vec![0; grid.words_per_row * grid.ny];
        for &(cell, _) in &pairs {
            let (y, x) = (cell as usize / grid.nx, cell as usize % grid.nx);
            grid.occupied[y * grid.words_per_row + x / 64] |= 1 << (x % 64);
        }
        grid.boxes = CellLists::from_pairs(pairs, grid.nx * grid.ny);
        grid
    }

    /// Whether any cell of the range lists a box.
    #[inline]
    fn any_occupied(&self, x0: usize, x1: usize, y0: usize, y1: usize) -> bool {
        let (first_word, last_word) = (x0 / 64, x1 / 64);
        if first_word == last_word {
            // The range's columns within one word of each row: one mask for all rows.
            let mask = (u64::MAX >> (63 - x1 % 64)) & (u64::MAX << (x0 % 64));
            let mut index = y0 * self.words_per_row + first_word;
            for _ in y0..=y1 {
                if self.occupied[index] & mask != 0 {
                    return true;
                }
                index += self.words_per_row;
            }
            return false;
        }
        for y in y0..=y1 {
            let row = &self.occupied[y * self.words_per_row..(y + 1) * self.words_per_row];
            for (w, word) in row.iter().enumerate().take(last_word + 1).skip(first_word) {
                let low = if w == first_word { x0 % 64 } else { 0 };
                let high = if w == last_word { x1 % 64 } else { 63 };
                if word & (u64::MAX >> (63 - high)) & (u64::MAX << low) != 0 {
                    return true;
                }
            }
        }
        false
    }

    #[inline]
    fn cell(&self, v: f64, axis: usize) -> usize {
        let cells = if axis == 0 { self.nx } else { self.ny };
        crate::geometry::clamped_cell((v - self.bounds.min[axis]) * (1.0 / BOX_CELL_M), cells - 1)
    }

    /// The cell ranges an AABB meets (border cells take whatever lies beyond the grid).
    #[inline]
    fn cells_of(&self, aabb: &Aabb) -> Option<(usize, usize, usize, usize)> {
        if self.nx == 0 || !all_finite(aabb) {
            return None;
        }
        Some((
            self.cell(aabb.min[0], 0),
            self.cell(aabb.max[0], 0),
            self.cell(aabb.min[1], 1),
            self.cell(aabb.max[1], 1),
        ))
    }
}

impl OccupancyMap {
    pub fn new(boxes: Vec<OccupiedBox>) -> Self {
        let grid = BoxGrid::new(&boxes);
        let aabbs = boxes.iter().map(|b| b.aabb).collect();
        Self { boxes, aabbs, grid }
    }

    /// Calls `f` with every box whose bounding box overlaps `aabb` (the candidates for an exact
    /// test), each once, in the grid's order: callers whose result depends on order must not
    /// rely on it.
    #[inline]
    pub fn for_each_candidate(&self, aabb: &Aabb, mut f: impl FnMut(&OccupiedBox)) {
        let grid = &self.grid;
        if !grid.bounds.overlaps(aabb) {
            return;
        }
        let Some((x0, x1, y0, y1)) = grid.cells_of(aabb) else { return };
        if !grid.any_occupied(x0, x1, y0, y1) {
            return;
        }
        let single = x0 == x1 && y0 == y1;
        for y in y0..=y1 {
            for x in x0..=x1 {
                let cell = y * grid.nx + x;
                for &i in grid.boxes.get(cell) {
                    // A box meeting several of the query's cells is reported from the cell
                    // holding the lower-left corner of the overlap only.
                    let (bx, by) = grid.min_cells[i as usize];
                    if self.aabbs[i as usize].overlaps(aabb)
                        && (single || ((bx as usize).max(x0) == x && (by as usize).max(y0) == y))
                    {
                        f(&self.boxes[i as usize]);
                    }
                }
            }
        }
    }

    pub fn get(&self, object: u32) -> Option<&OccupiedBox> {
        self.boxes.iter().find(|b| b.object == object)
    }
}

/// The occupancy maps over time and the objects they hold.
#[derive(Debug, Clone, PartialEq)]
pub struct Observation {
    pub objects: Vec<TrackedObject>,
    pub maps: Vec<OccupancyMap>,
    /// Step index → index into `maps` (`idx // observation_sample_res`).
    pub global_to_local: Vec<usize>,
    /// Objects already touching the ego at the start (ignored by NC and TTC).
    pub collided: Vec<u32>,
}

impl Observation {
    #[inline]
    pub fn at(&self, step: usize) -> &OccupancyMap {
        &self.maps[self.global_to_local[step]]
    }

    pub fn steps(&self) -> usize {
        self.global_to_local.len()
    }
}

/// Box corners in nuPlan's `OrientedBox.all_corners` order and arithmetic.
pub fn box_corners(x: f64, y: f64, heading: f64, length: f64, width: f64) -> [Point; 4] {
    let (cos, sin) = (trig::cos(heading), trig::sin(heading));
    let left = heading + std::f64::consts::FRAC_PI_2;
    let (cos_left, sin_left) = (trig::cos(left), trig::sin(left));
    let corner = |lon: f64, lat: f64| [x + (lat * cos_left + lon * cos), y + (lat * sin_left + lon * sin)];
    let (hl, hw) = (length / 2.0, width / 2.0);
    [corner(hl, hw), corner(-hl, hw), corner(-hl, -hw), corner(hl, -hw)]
}

/// Number of 0.1 s occupancy maps NAVSIM's metric cache builds (t = 0.0 … 5.0 s).
pub const GT_STEPS: usize = 51;

/// scipy `interp1d(kind='linear')` evaluated at one point inside the range.
pub(crate) fn interp_linear(times: &[f64], values: &[f64], t: f64) -> f64 {
    let hi = times.partition_point(|&x| x < t).clamp(1, times.len() - 1);
    let lo = hi - 1;
    let slope = (values[hi] - values[lo]) / (times[hi] - times[lo]);
    slope * (t - times[lo]) + values[lo]
}

/// The observation of NAVSIM's non-reactive evaluation: logged 2 Hz boxes interpolated to
/// 10 Hz (heading unwrapped first, re-wrapped after), absent outside each track's time range,
/// a single-sample track repeated at every step, sizes and `unique_objects` from the first
/// sample; no collided ids, no red lights.
pub fn from_logged_tracks(tracks: &[AgentTrack]) -> Observation {
    let mut objects = Vec::with_capacity(tracks.len());
    let mut steps: Vec<Vec<OccupiedBox>> = vec![Vec::new(); GT_STEPS];
    for track in tracks {
        let Some(first) = track.states.first() else { continue };
        let id = objects.len() as u32;
        let velocity = if track.object_type.is_agent() { [first[4], first[5]] } else { [0.0, 0.0] };
        objects.push(TrackedObject {
            token: track.token.clone(),
            object_type: track.object_type,
            heading: first[3],
            velocity,
            length: track.length,
            width: track.width,
        });
        let times: Vec<f64> = track.states.iter().map(|s| s[0]).collect();
        let (start, end) = (times[0], *times.last().unwrap_or(&times[0]));
        if start == end {
            let corners = box_corners(first[1], first[2], first[3], track.length, track.width);
            for step in &mut steps {
                step.push(OccupiedBox::new(id, corners));
            }
            continue;
        }
        let xs: Vec<f64> = track.states.iter().map(|s| s[1]).collect();
        let ys: Vec<f64> = track.states.iter().map(|s| s[2]).collect();
        let mut headings: Vec<f64> = track.states.iter().map(|s| s[3]).collect();
        unwrap(&mut headings);
        for (k, step) in steps.iter_mut().enumerate() {
            let t = k as f64 * 0.1;
            if start <= t && t <= end {
                let x = interp_linear(&times, &xs, t);
                let y = interp_linear(&times, &ys, t);
                let h = normalize_angle(interp_linear(&times, &headings, t));
                step.push(OccupiedBox::new(id, box_corners(x, y, h, track.length, track.width)));
            }
        }
    }
    let maps = steps.into_iter().map(OccupancyMap::new).collect();
    Observation { objects, maps, global_to_local: (0..GT_STEPS).collect(), collided: Vec::new() }
}

/// The order in which a GEOS `STRtree` (shapely's, node capacity 10) visits its items in a
/// depth-first query: NAVSIM takes the first of equally near leading objects in that order.
///
/// GEOS builds the tree bottom-up: sort the level's nodes by the x of their envelope centre,
/// cut them into ⌈√⌈n/10⌉⌉ vertical slices, sort each slice by y and group it into parents of
/// ten. Returns, for each box, its rank in the full traversal; a query visits its hits in rank
/// order. (GEOS sorts with `std::sort`; here the sort is stable, which differs only for boxes
/// whose envelope centres tie exactly.)
pub fn str_tree_ranks(aabbs: &[Aabb]) -> Vec<usize> {
    const CAPACITY: usize = 10;
    struct Node {
        aabb: Aabb,
        children: Vec<usize>,
        item: Option<usize>,
    }
    let mut nodes: Vec<Node> =
        aabbs.iter().enumerate().map(|(i, a)| Node { aabb: *a, children: Vec::new(), item: Some(i) }).collect();
    if nodes.is_empty() {
        return Vec::new();
    }
    let mut level: Vec<usize> = (0..nodes.len()).collect();
    let x = |a: &Aabb| a.min[0] + a.max[0];
    let y = |a: &Aabb| a.min[1] + a.max[1];
    while level.len() > 1 {
        let n = level.len();
        let slices = ((n as f64 / CAPACITY as f64).ceil().sqrt()).ceil() as usize;
        let per_slice = (n as f64 / slices as f64).ceil() as usize;
        level.sort_by(|&a, &b| x(&nodes[a].aabb).total_cmp(&x(&nodes[b].aabb)));
        let mut parents = Vec::new();
        for slice in level.chunks_mut(per_slice.max(1)) {
            slice.sort_by(|&a, &b| y(&nodes[a].aabb).total_cmp(&y(&nodes[b].aabb)));
            for group in slice.chunks(CAPACITY) {
                let mut aabb = nodes[group[0]].aabb;
                for &c in group {
                    let b = nodes[c].aabb;
                    aabb = Aabb {
                        min: [aabb.min[0].min(b.min[0]), aabb.min[1].min(b.min[1])],
                        max: [aabb.max[0].max(b.max[0]), aabb.max[1].max(b.max[1])],
                    };
                }
                nodes.push(Node { aabb, children: group.to_vec(), item: None });
                parents.push(nodes.len() - 1);
            }
        }
        level = parents;
    }
    let mut ranks = vec![0; aabbs.len()];
    let mut next = 0;
    let mut stack = vec![nodes.len() - 1];
    while let Some(node) = stack.pop() {
        if let Some(item) = nodes[node].item {
            ranks[item] = next;
            next += 1;
        } else {
            stack.extend(nodes[node].children.iter().rev());
        }
    }
    ranks
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The branch-free test says what `is_finite` says of all four coordinates, at the
    /// extremes of the finite range too; a query box that is not finite meets no box.
    #[test]
    fn a_box_is_finite_when_its_four_coordinates_are() {
        let values =
            [0.0, -0.0, 1.5, -7e3, f64::MAX, f64::MIN, f64::MIN_POSITIVE, f64::INFINITY, f64::NEG_INFINITY, f64::NAN];
        for &a in &values {
            for &b in &values {
                let aabb = Aabb { min: [a, 1.0], max: [2.0, b] };
                assert_eq!(all_finite(&aabb), a.is_finite() && b.is_finite(), "{a} {b}");
            }
        }
        let map = OccupancyMap::new(vec![OccupiedBox::new(0, box_corners(0.0, 0.0, 0.3, 4.0, 2.0))]);
        let mut met = 0;
        map.for_each_candidate(&Aabb { min: [-1.0, -1.0], max: [1.0, 1.0] }, |_| met += 1);
        map.for_each_candidate(&Aabb { min: [f64::NEG_INFINITY, -1.0], max: [1.0, 1.0] }, |_| met += 10);
        map.for_each_candidate(&Aabb { min: [-1.0, -1.0], max: [f64::NAN, 1.0] }, |_| met += 100);
        // Outside the boxes' bounds: answered before any cell is read.
        map.for_each_candidate(&Aabb { min: [50.0, 50.0], max: [51.0, 51.0] }, |_| met += 1000);
        assert_eq!(met, 1);
    }
}
