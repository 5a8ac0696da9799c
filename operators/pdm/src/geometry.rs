//! Exact predicates on the shapes the scorer meets: convex boxes (ego, agents), arbitrary map
//! polygons, line segments, polylines. Semantics follow shapely: `intersects` counts touching,
//! point-in-polygon (`contains`, `within`) is the strict interior.

use crate::trig;

pub type Point = [f64; 2];

/// An axis-aligned bounding box, for pruning before exact tests.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Aabb {
    pub min: Point,
    pub max: Point,
}

/// The empty box (that of no points), which overlaps nothing.
impl Default for Aabb {
    fn default() -> Self {
        Self::of(&[])
    }
}

impl Aabb {
    pub fn of(points: &[Point]) -> Self {
        let mut min = [f64::INFINITY; 2];
        let mut max = [f64::NEG_INFINITY; 2];
        for p in points {
            min = [min[0].min(p[0]), min[1].min(p[1])];
            max = [max[0].max(p[0]), max[1].max(p[1])];
        }
        Self { min, max }
    }

    #[inline]
    pub fn overlaps(&self, other: &Aabb) -> bool {
        self.min[0] <= other.max[0]
            && other.min[0] <= self.max[0]
            && self.min[1] <= other.max[1]
            && other.min[1] <= self.max[1]
    }

    #[inline]
    pub fn contains_point(&self, p: Point) -> bool {
        p[0] >= self.min[0] && p[0] <= self.max[0] && p[1] >= self.min[1] && p[1] <= self.max[1]
    }

    /// The box holding every box of `boxes` (each coordinate an exact min or max of theirs;
    /// the empty box when there are none).
    pub fn union_of<'a>(boxes: impl IntoIterator<Item = &'a Aabb>) -> Self {
        let mut union = Self::default();
        for b in boxes {
            union.min = [union.min[0].min(b.min[0]), union.min[1].min(b.min[1])];
            union.max = [union.max[0].max(b.max[0]), union.max[1].max(b.max[1])];
        }
        union
    }

    pub fn expanded(&self, by: f64) -> Self {
        Self { min: [self.min[0] - by, self.min[1] - by], max: [self.max[0] + by, self.max[1] + by] }
    }
}

/// ⌊v⌋ clamped to `0..=last`, for grid cell indices (NaN gives 0). A cast truncates toward
/// zero, which is ⌊v⌋ for v ≥ 0, and needs no call to libm's `floor` in the hot loops. The
/// clamp comes first, so the conversion needs none of the range fix-ups of a saturating `as`
/// (a scene's scorer asks this about a thousand times per proposal; the fix-ups were two
/// thirds of its instructions). Grids have far fewer than 2³² cells a side.
#[inline]
pub fn clamped_cell(v: f64, last: usize) -> usize {
    debug_assert!(last <= u32::MAX as usize);
    if v > 0.0 {
        // SAFETY: v > 0 is not NaN, and min keeps it in (0, last] with last < 2³², so its
        // truncation is a u32.
        unsafe { v.min(last as u32 as f64).to_int_unchecked::<u32>() as usize }
    } else {
        0
    }
}

#[inline]
fn orient(a: Point, b: Point, c: Point) -> f64 {
    (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])
}

/// Whether `p` lies on the closed segment a–b (exactly).
/// How a ring edge (a, b) meets the rightward ray from `p` in the crossing-number test.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RayEdge {
    /// `p` lies on the edge.
    Boundary,
    /// The ray crosses the edge: the inside flag flips.
    Crossing,
    Miss,
}

#[inline]
pub fn ray_edge(p: Point, a: Point, b: Point) -> RayEdge {
    if on_segment(p, a, b) {
        return RayEdge::Boundary;
    }
    if (b[1] > p[1]) != (a[1] > p[1]) {
        let x = b[0] + (p[1] - b[1]) * (a[0] - b[0]) / (a[1] - b[1]);
        if p[0] < x {
            return RayEdge::Crossing;
        }
    }
    RayEdge::Miss
}

#[inline]
fn on_segment(p: Point, a: Point, b: Point) -> bool {
    orient(a, b, p) == 0.0
        && p[0] >= a[0].min(b[0])
        && p[0] <= a[0].max(b[0])
        && p[1] >= a[1].min(b[1])
        && p[1] <= a[1].max(b[1])
}

/// Whether `p` lies in the strict interior of the ring (first point not repeated).
pub fn point_strictly_inside(p: Point, ring: &[Point]) -> bool {
    let n = ring.len();
    if n < 3 {
        return false;
    }
    let mut inside = false;
    let mut j = n - 1;
    for i in 0..n {
        let (a, b) = (ring[j], ring[i]);
        j = i;
        // An edge whose y-range misses p.y can neither hold p nor cross its ray.
        if (p[1] < a[1] && p[1] < b[1]) || (p[1] > a[1] && p[1] > b[1]) {
            continue;
        }
        match ray_edge(p, a, b) {
            RayEdge::Boundary => return false,
            RayEdge::Crossing => inside = !inside,
            RayEdge::Miss => {}
        }
    }
    inside
}

/// Whether two segments share a point (touching included).
pub fn segments_intersect(p1: Point, p2: Point, q1: Point, q2: Point) -> bool {
    let (d1, d2) = (orient(q1, q2, p1), orient(q1, q2, p2));
    let (d3, d4) = (orient(p1, p2, q1), orient(p1, p2, q2));
    if ((d1 > 0.0 && d2 < 0.0) || (d1 < 0.0 && d2 > 0.0)) && ((d3 > 0.0 && d4 < 0.0) || (d3 < 0.0 && d4 > 0.0)) {
        return true;
    }
    (d1 == 0.0 && on_segment(p1, q1, q2))
        || (d2 == 0.0 && on_segment(p2, q1, q2))
        || (d3 == 0.0 && on_segment(q1, p1, p2))
        || (d4 == 0.0 && on_segment(q2, p1, p2))
}

/// Whether a point lies inside or on a convex polygon (either orientation).
pub fn point_in_convex_closed(p: Point, poly: &[Point]) -> bool {
    let n = poly.len();
    let mut sign = 0.0f64;
    for i in 0..n {
        let o = orient(poly[i], poly[(i + 1) % n], p);
        if o != 0.0 {
            if sign == 0.0 {
                sign = o.signum();
            } else if o.signum() != sign {
                return false;
            }
        }
    }
    // A degenerate (collinear) polygon has no interior; its edges are tested separately.
    sign != 0.0
}

/// Whether an edge of ring `a` crosses or touches an edge of ring `b`.
fn edges_meet(a: &[Point], b: &[Point]) -> bool {
    let (na, nb) = (a.len(), b.len());
    (0..na).any(|i| {
        let (a1, a2) = (a[i], a[(i + 1) % na]);
        (0..nb).any(|j| segments_intersect(a1, a2, b[j], b[(j + 1) % nb]))
    })
}

/// Whether two convex polygons share a point (touching counts): an edge pair crosses or
/// touches, or one lies inside the other.
pub fn convex_intersects(a: &[Point], b: &[Point]) -> bool {
    edges_meet(a, b) || point_in_convex_closed(a[0], b) || point_in_convex_closed(b[0], a)
}

/// Whether a convex polygon (the ego box) and any simple ring share a point, as shapely's
/// `intersects`: an edge pair crosses or touches, or one lies inside the other. For red-light
/// connector polygons, which need not be convex.
pub fn convex_intersects_ring(convex: &[Point], ring: &[Point]) -> bool {
    if ring.len() < 3 || !Aabb::of(convex).overlaps(&Aabb::of(ring)) {
        return false;
    }
    // No edges meet: either one holds the other whole, or they are apart.
    edges_meet(convex, ring) || point_strictly_inside(convex[0], ring) || point_in_convex_closed(ring[0], convex)
}

/// How clearly the separating-axis pre-test of [`convex_quads_intersect`] must decide before
/// the exact test is skipped, in metres: far above the rounding of either test at map
/// coordinates, far below anything a box's size could make matter.
const SAT_MARGIN_M: f64 = 1e-6;

/// [`convex_intersects`] for two convex quadrilaterals (ego and agent boxes), with the same
/// answer: a separating-axis test over the eight edge normals decides when the boxes lie
/// clearly apart or clearly overlap (by more than [`SAT_MARGIN_M`] on every axis); the exact
/// edge test decides the rest (touching, near-touching, degenerate boxes).
#[inline]
pub fn convex_quads_intersect(a: &[Point; 4], b: &[Point; 4]) -> bool {
    convex_quad_meets(a, b, &QuadAxes::of(b))
}

/// [`convex_quads_intersect`] with `b`'s half of the separating-axis test made ahead
/// ([`QuadAxes::of`] of `b`), for a box tested against many: the same axes in the same order,
/// the same values, so the same answer.
#[inline]
pub fn convex_quad_meets(a: &[Point; 4], b: &[Point; 4], b_axes: &QuadAxes) -> bool {
    let mut clearly_overlapping = true;
    for i in 0..4 {
        let normal = edge_normal(a, i);
        let length2 = normal[0] * normal[0] + normal[1] * normal[1];
        match axis_verdict(project(a, normal), project(b, normal), length2) {
            Axis::Apart => return false,
            Axis::ClearlyOverlapping => {}
            Axis::Unclear => clearly_overlapping = false,
        }
    }
    for i in 0..4 {
        let (normal, length2) = (b_axes.normals[i], b_axes.length2[i]);
        match axis_verdict(b_axes.extents[i], project(a, normal), length2) {
            Axis::Apart => return false,
            Axis::ClearlyOverlapping => {}
            Axis::Unclear => clearly_overlapping = false,
        }
    }
    clearly_overlapping || convex_intersects(a, b)
}

/// A quadrilateral's edge normals, their squared lengths and its own extent along each: its
/// half of [`convex_quad_meets`], made once for a box tested against many.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct QuadAxes {
    normals: [[f64; 2]; 4],
    length2: [f64; 4],
    extents: [(f64, f64); 4],
}

impl QuadAxes {
    #[inline]
    pub fn of(quad: &[Point; 4]) -> Self {
        let normals: [[f64; 2]; 4] = std::array::from_fn(|i| edge_normal(quad, i));
        Self {
            normals,
            length2: std::array::from_fn(|i| normals[i][0] * normals[i][0] + normals[i][1] * normals[i][1]),
            extents: std::array::from_fn(|i| project(quad, normals[i])),
        }
    }
}

/// The (unnormalised) normal of edge `i` of `poly`.
#[inline(always)]
fn edge_normal(poly: &[Point; 4], i: usize) -> [f64; 2] {
    let (p, q) = (poly[i], poly[(i + 1) % 4]);
    [p[1] - q[1], q[0] - p[0]]
}

/// The extent of `points` along `normal` (scaled by its length).
#[inline(always)]
fn project(points: &[Point; 4], normal: [f64; 2]) -> (f64, f64) {
    let d = |k: usize| points[k][0] * normal[0] + points[k][1] * normal[1];
    let (d0, d1, d2, d3) = (d(0), d(1), d(2), d(3));
    (d0.min(d1).min(d2.min(d3)), d0.max(d1).max(d2.max(d3)))
}

/// What one axis of the separating-axis pre-test says.
enum Axis {
    Apart,
    ClearlyOverlapping,
    Unclear,
}

/// The verdict of the axis along which the edge's own polygon spans `own` and the other
/// `other` (a zero-length edge decides nothing).
#[inline(always)]
fn axis_verdict((own_min, own_max): (f64, f64), (other_min, other_max): (f64, f64), length2: f64) -> Axis {
    if length2 == 0.0 {
        return Axis::Unclear;
    }
    let gap = (other_min - own_max).max(own_min - other_max);
    let margin2 = SAT_MARGIN_M * SAT_MARGIN_M * length2;
    if gap > 0.0 && gap * gap > margin2 {
        Axis::Apart
    } else if gap < 0.0 && gap * gap > margin2 {
        Axis::ClearlyOverlapping
    } else {
        Axis::Unclear
    }
}

/// Whether a segment shares a point with a convex polygon.
pub fn segment_intersects_convex(p1: Point, p2: Point, poly: &[Point]) -> bool {
    let n = poly.len();
    (0..n).any(|j| segments_intersect(p1, p2, poly[j], poly[(j + 1) % n])) || point_in_convex_closed(p1, poly)
}

/// Distance from `p` to segment `a`–`b`.
pub fn point_segment_distance(p: Point, a: Point, b: Point) -> f64 {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let len2 = dx * dx + dy * dy;
    let t = if len2 > 0.0 { (((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / len2).clamp(0.0, 1.0) } else { 0.0 };
    let (qx, qy) = (a[0] + t * dx, a[1] + t * dy);
    ((p[0] - qx).powi(2) + (p[1] - qy).powi(2)).sqrt()
}

fn segment_distance(p1: Point, p2: Point, q1: Point, q2: Point) -> f64 {
    if segments_intersect(p1, p2, q1, q2) {
        return 0.0;
    }
    point_segment_distance(p1, q1, q2)
        .min(point_segment_distance(p2, q1, q2))
        .min(point_segment_distance(q1, p1, p2))
        .min(point_segment_distance(q2, p1, p2))
}

/// Distance between two convex polygons (0 when they intersect), as shapely's `distance`.
pub fn convex_distance(a: &[Point], b: &[Point]) -> f64 {
    if convex_intersects(a, b) {
        return 0.0;
    }
    let (na, nb) = (a.len(), b.len());
    let mut best = f64::INFINITY;
    for i in 0..na {
        for j in 0..nb {
            best = best.min(segment_distance(a[i], a[(i + 1) % na], b[j], b[(j + 1) % nb]));
        }
    }
    best
}

/// Distance from a convex polygon to a polyline.
pub fn convex_polyline_distance(poly: &[Point], line: &[Point]) -> f64 {
    let n = poly.len();
    let mut best = f64::INFINITY;
    for w in line.windows(2) {
        if segment_intersects_convex(w[0], w[1], poly) {
            return 0.0;
        }
        for j in 0..n {
            best = best.min(segment_distance(w[0], w[1], poly[j], poly[(j + 1) % n]));
        }
    }
    if line.len() == 1 {
        if point_in_convex_closed(line[0], poly) {
            return 0.0;
        }
        for j in 0..n {
            best = best.min(point_segment_distance(line[0], poly[j], poly[(j + 1) % n]));
        }
    }
    best
}

/// Area centroid of a simple polygon (shapely's `centroid`); the vertex mean for degenerate ones.
pub fn centroid(ring: &[Point]) -> Point {
    let n = ring.len();
    // Shifting to the first vertex keeps the sums well conditioned, as GEOS does.
    let origin = ring[0];
    let (mut area2, mut cx, mut cy) = (0.0, 0.0, 0.0);
    for i in 0..n {
        let (a, b) = (ring[i], ring[(i + 1) % n]);
        let (ax, ay, bx, by) = (a[0] - origin[0], a[1] - origin[1], b[0] - origin[0], b[1] - origin[1]);
        let cross = ax * by - bx * ay;
        area2 += cross;
        cx += (ax + bx) * cross;
        cy += (ay + by) * cross;
    }
    if area2 == 0.0 {
        let m = ring.iter().fold([0.0, 0.0], |s, p| [s[0] + p[0], s[1] + p[1]]);
        return [m[0] / n as f64, m[1] / n as f64];
    }
    [cx / (3.0 * area2) + origin[0], cy / (3.0 * area2) + origin[1]]
}

/// Segments per chunk of a polyline's pruning index.
const CHUNK: usize = 16;

/// Chunks per group of a polyline's pruning index.
const GROUP: usize = 16;

/// A polyline with arc lengths: shapely's `project` (line_locate_point) and NAVSIM's
/// `PDMPath.interpolate`.
#[derive(Debug, Clone, PartialEq)]
pub struct Polyline {
    pub points: Vec<Point>,
    /// Cumulative arc length at each vertex (NAVSIM's `calculate_progress`).
    pub progress: Vec<f64>,
    /// Bounding box of every run of [`CHUNK`] segments, to skip runs that cannot hold the
    /// nearest segment.
    chunks: Vec<Aabb>,
    /// Bounding box of every [`GROUP`] runs: a long line (a route's centerline has hundreds
    /// of runs) skips most of its runs a group at a time.
    groups: Vec<Aabb>,
    /// Segment lengths as GEOS sums them.
    segment_lengths: Vec<f64>,
    /// Arc length at each segment start, summed as GEOS does while walking the line.
    segment_starts: Vec<f64>,
}

impl Polyline {
    pub fn new(points: Vec<Point>) -> Self {
        let mut progress = Vec::with_capacity(points.len());
        let mut total = 0.0;
        for (i, p) in points.iter().enumerate() {
            if i > 0 {
                let (dx, dy) = (p[0] - points[i - 1][0], p[1] - points[i - 1][1]);
                total += (dx * dx + dy * dy).sqrt();
            }
            progress.push(total);
        }
        let segment_lengths: Vec<f64> = points
            .windows(2)
            .map(|w| {
                let (dx, dy) = (w[1][0] - w[0][0], w[1][1] - w[0][1]);
                (dx * dx + dy * dy).sqrt()
            })
            .collect();
        let mut segment_starts = Vec::with_capacity(segment_lengths.len());
        let mut along = 0.0;
        for l in &segment_lengths {
            segment_starts.push(along);
            along += l;
        }
        let chunks = (0..segment_lengths.len())
            .step_by(CHUNK)
            .map(|start| Aabb::of(&points[start..(start + CHUNK + 1).min(points.len())]))
            .collect::<Vec<Aabb>>();
        let groups = chunks.chunks(GROUP).map(Aabb::union_of).collect();
        Self { points, progress, chunks, groups, segment_lengths, segment_starts }
    }

    pub fn length(&self) -> f64 {
        *self.progress.last().unwrap_or(&0.0)
    }

    /// Whether some point of the line lies within `limit` of `p` (shapely's
    /// `distance(p, line) <= limit`). Runs of segments whose bounding box is farther than the
    /// limit are skipped, and the first segment within it answers.
    pub fn within(&self, p: Point, limit: f64) -> bool {
        if self.points.len() < 2 {
            return self.points.first().is_some_and(|q| trig::hypot(p[0] - q[0], p[1] - q[1]) <= limit);
        }
        self.chunks.iter().enumerate().any(|(c, aabb)| {
            let dx = (aabb.min[0] - p[0]).max(p[0] - aabb.max[0]).max(0.0);
            let dy = (aabb.min[1] - p[1]).max(p[1] - aabb.max[1]).max(0.0);
            if (dx * dx + dy * dy).sqrt() > limit {
                return false;
            }
            let first = c * CHUNK;
            (first..(first + CHUNK).min(self.segment_lengths.len()))
                .any(|i| point_segment_distance(p, self.points[i], self.points[i + 1]) <= limit)
        })
    }

    /// Arc length of the point of the line nearest to `p` (first nearest segment wins, as GEOS
    /// walks the line).
    ///
    /// A run of segments near `p` is searched first, so that the best distance is small from
    /// the start: the nearest run (by bounding box) of the nearest group. Then every other run
    /// whose box is not farther than the best so far, in line order, groups farther than the
    /// best skipped whole (a group's box holds its runs', so it is never farther than they
    /// are). A run farther than the best cannot hold a nearer or equally near segment; an
    /// earlier segment as near as the best wins the tie, as it would in GEOS's single walk.
    pub fn project(&self, p: Point) -> f64 {
        if self.points.len() < 2 {
            return 0.0;
        }
        let box_distance = |aabb: &Aabb| {
            let dx = (aabb.min[0] - p[0]).max(p[0] - aabb.max[0]).max(0.0);
            let dy = (aabb.min[1] - p[1]).max(p[1] - aabb.max[1]).max(0.0);
            (dx * dx + dy * dy).sqrt()
        };
        // (distance, segment, arc length) of the best segment so far.
        let mut best = (f64::INFINITY, usize::MAX, 0.0);
        let search_run = |c: usize, best: &mut (f64, usize, f64)| {
            let first = c * CHUNK;
            for i in first..(first + CHUNK).min(self.segment_lengths.len()) {
                let (a, b) = (self.points[i], self.points[i + 1]);
                let (sx, sy) = (b[0] - a[0], b[1] - a[1]);
                let len2 = sx * sx + sy * sy;
                let t =
                    if len2 > 0.0 { (((p[0] - a[0]) * sx + (p[1] - a[1]) * sy) / len2).clamp(0.0, 1.0) } else { 0.0 };
                let (qx, qy) = (a[0] + t * sx, a[1] + t * sy);
                let d = ((p[0] - qx).powi(2) + (p[1] - qy).powi(2)).sqrt();
                if d < best.0 || (d == best.0 && i < best.1) {
                    *best = (d, i, self.segment_starts[i] + t * self.segment_lengths[i]);
                }
            }
        };
        // The first box at the least distance (any box would do: it only seeds the search).
        let nearest = |boxes: &[Aabb]| {
            let distances = boxes.iter().map(box_distance).enumerate();
            distances.fold((0, f64::INFINITY), |best, (i, d)| if d < best.1 { (i, d) } else { best }).0
        };
        let group_runs = |g: usize| g * GROUP..((g + 1) * GROUP).min(self.chunks.len());
        let nearest_group = group_runs(nearest(&self.groups));
        let nearest_run = nearest_group.start + nearest(&self.chunks[nearest_group]);
        search_run(nearest_run, &mut best);
        for (g, group) in self.groups.iter().enumerate() {
            if box_distance(group) > best.0 {
                continue;
            }
            for c in group_runs(g) {
                if c == nearest_run || box_distance(&self.chunks[c]) > best.0 {
                    continue;
                }
                search_run(c, &mut best);
            }
        }
        best.2
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn clamped_cell_is_the_clamped_floor() {
        let reference = |v: f64, last: usize| if v > 0.0 { (v as usize).min(last) } else { 0 };
        let values = [0.0, -0.0, 0.999, 1.0, 7.5, 8.0, 8.5, 1e300, -1e300, f64::INFINITY, f64::NEG_INFINITY, f64::NAN];
        for last in [0, 1, 8, 255, 100_000] {
            for v in values.iter().copied().chain((0..2000).map(|i| i as f64 * 0.37 - 50.0)) {
                assert_eq!(super::clamped_cell(v, last), reference(v, last), "{v} {last}");
            }
        }
    }

    use super::*;

    #[test]
    fn boundary_is_outside_for_points_but_touching_intersects() {
        let square = [[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [0.0, 2.0]];
        assert!(point_strictly_inside([1.0, 1.0], &square));
        assert!(!point_strictly_inside([2.0, 1.0], &square));
        assert!(!point_strictly_inside([0.0, 0.0], &square));
        let touching = [[2.0, 0.0], [3.0, 0.0], [3.0, 1.0], [2.0, 1.0]];
        assert!(convex_intersects(&square, &touching));
        let apart = [[2.1, 0.0], [3.0, 0.0], [3.0, 1.0], [2.1, 1.0]];
        assert!(!convex_intersects(&square, &apart));
        assert!((convex_distance(&square, &apart) - 0.1).abs() < 1e-12);
        let inner = [[0.5, 0.5], [1.0, 0.5], [1.0, 1.0], [0.5, 1.0]];
        assert!(convex_intersects(&square, &inner));
        assert!(segment_intersects_convex([-1.0, 1.0], [0.0, 1.0], &square));
        assert_eq!(centroid(&square), [1.0, 1.0]);
    }

    #[test]
    fn projection_on_a_polyline() {
        let line = Polyline::new(vec![[0.0, 0.0], [10.0, 0.0], [10.0, 10.0]]);
        assert_eq!(line.length(), 20.0);
        assert_eq!(line.project([5.0, 3.0]), 5.0);
        assert_eq!(line.project([12.0, 4.0]), 14.0);
        assert_eq!(line.project([-3.0, 0.0]), 0.0);
    }

    /// GEOS's walk: every segment in order, the first of the nearest wins.
    fn project_by_walking(line: &Polyline, p: Point) -> f64 {
        let mut best = (f64::INFINITY, 0.0);
        for i in 0..line.segment_lengths.len() {
            let (a, b) = (line.points[i], line.points[i + 1]);
            let (sx, sy) = (b[0] - a[0], b[1] - a[1]);
            let len2 = sx * sx + sy * sy;
            let t = if len2 > 0.0 { (((p[0] - a[0]) * sx + (p[1] - a[1]) * sy) / len2).clamp(0.0, 1.0) } else { 0.0 };
            let (qx, qy) = (a[0] + t * sx, a[1] + t * sy);
            let d = ((p[0] - qx).powi(2) + (p[1] - qy).powi(2)).sqrt();
            if d < best.0 {
                best = (d, line.segment_starts[i] + t * line.segment_lengths[i]);
            }
        }
        best.1
    }

    proptest::proptest! {
        /// The pruned search answers as the walk does, ties included: a line that comes back
        /// over itself (equally near segments in different runs and groups), on its vertices
        /// and far off.
        #[test]
        fn projection_matches_the_walk(
            steps in proptest::collection::vec((-3.0..3.0f64, -3.0..3.0f64), 1..400),
            retrace in proptest::bool::ANY,
            probes in proptest::collection::vec((-60.0..60.0f64, -60.0..60.0f64), 1..40),
        ) {
            let mut points = vec![[0.0, 0.0]];
            for (dx, dy) in &steps {
                let last = *points.last().unwrap();
                points.push([last[0] + dx.round(), last[1] + dy.round()]);
            }
            if retrace {
                let back: Vec<Point> = points.iter().rev().skip(1).copied().collect();
                points.extend(back);
            }
            let line = Polyline::new(points.clone());
            for p in probes.iter().map(|&(x, y)| [x, y]).chain(points.iter().copied()).chain([[f64::NAN, 0.0]]) {
                let (fast, walked) = (line.project(p), project_by_walking(&line, p));
                proptest::prop_assert!(fast.to_bits() == walked.to_bits(), "{:?}: {} vs {}", p, fast, walked);
            }
        }
    }
}
