//! Plane geometry on polylines and poses, in f64.

use schemas::Point2;

/// A pose in a plane: position in metres, heading in radians counter-clockwise from +x.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose2 {
    pub x: f64,
    pub y: f64,
    pub heading: f64,
}

impl Pose2 {
    pub fn new(x: f64, y: f64, heading: f64) -> Self {
        Self { x, y, heading }
    }

    /// Expresses a point given in the map frame in this pose's frame (x forward, y left).
    pub fn to_local(&self, p: Point2) -> Point2 {
        self.to_local_rotated(self.heading.sin_cos(), p)
    }

    /// [`Pose2::to_local`] of every point, the heading's sine and cosine taken once.
    pub fn to_local_all(&self, points: &[Point2]) -> Vec<Point2> {
        let sin_cos = self.heading.sin_cos();
        points.iter().map(|p| self.to_local_rotated(sin_cos, *p)).collect()
    }

    /// [`Pose2::to_local`] given `self.heading.sin_cos()`, for a loop over many points.
    pub fn to_local_rotated(&self, (s, c): (f64, f64), p: Point2) -> Point2 {
        let (dx, dy) = (p[0] - self.x, p[1] - self.y);
        [c * dx + s * dy, -s * dx + c * dy]
    }

    /// Maps a point given in this pose's frame to the map frame.
    pub fn to_global(&self, p: Point2) -> Point2 {
        let (s, c) = self.heading.sin_cos();
        [self.x + c * p[0] - s * p[1], self.y + s * p[0] + c * p[1]]
    }
}

/// Wraps an angle to (−π, π].
pub fn wrap_angle(a: f64) -> f64 {
    let w = a.sin().atan2(a.cos());
    if w == -std::f64::consts::PI { std::f64::consts::PI } else { w }
}

pub fn dist(a: Point2, b: Point2) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

/// Cumulative arc length at every vertex, starting at 0.
pub fn cumulative_length(line: &[Point2]) -> Vec<f64> {
    let mut out = Vec::with_capacity(line.len());
    let mut total = 0.0;
    for (i, p) in line.iter().enumerate() {
        if i > 0 {
            total += dist(line[i - 1], *p);
        }
        out.push(total);
    }
    out
}

pub fn polyline_length(line: &[Point2]) -> f64 {
    line.windows(2).map(|w| dist(w[0], w[1])).sum()
}

/// The point at arc length `s` (clamped to the line) and the direction of the segment it lies on.
pub fn point_at(line: &[Point2], cumulative: &[f64], s: f64) -> (Point2, f64) {
    debug_assert_eq!(line.len(), cumulative.len());
    if line.len() < 2 {
        return (line.first().copied().unwrap_or([0.0, 0.0]), 0.0);
    }
    let total = *cumulative.last().unwrap_or(&0.0);
    let s = s.clamp(0.0, total);
    // First segment whose end lies at or beyond s.
    let seg = cumulative.partition_point(|&c| c < s).clamp(1, line.len() - 1) - 1;
    let (a, b) = (line[seg], line[seg + 1]);
    let len = cumulative[seg + 1] - cumulative[seg];
    let t = if len > 0.0 { (s - cumulative[seg]) / len } else { 0.0 };
    let heading = (b[1] - a[1]).atan2(b[0] - a[0]);
    ([a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])], heading)
}

/// Resamples a polyline to `n ≥ 2` points equally spaced in arc length, as Argoverse's
/// `interp_arc` does (linear interpolation of the chordal parametrisation).
pub fn resample_equal_arc(line: &[Point2], n: usize) -> Vec<Point2> {
    let cumulative = cumulative_length(line);
    let total = *cumulative.last().unwrap_or(&0.0);
    (0..n)
        .map(|i| {
            let s = if n > 1 { total * i as f64 / (n - 1) as f64 } else { 0.0 };
            point_at(line, &cumulative, s).0
        })
        .collect()
}

/// Distance from `p` to segment `a`–`b`, and the parameter t ∈ [0, 1] of the closest point.
pub fn point_segment_distance(p: Point2, a: Point2, b: Point2) -> (f64, f64) {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let len2 = dx * dx + dy * dy;
    let t = if len2 > 0.0 { (((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / len2).clamp(0.0, 1.0) } else { 0.0 };
    let q = [a[0] + t * dx, a[1] + t * dy];
    (dist(p, q), t)
}

/// Point-in-polygon by the even-odd rule (ring without a repeated first point).
pub fn point_in_polygon(p: Point2, ring: &[Point2]) -> bool {
    let mut inside = false;
    let n = ring.len();
    if n < 3 {
        return false;
    }
    let mut j = n - 1;
    for i in 0..n {
        let (a, b) = (ring[i], ring[j]);
        if (a[1] > p[1]) != (b[1] > p[1]) {
            let x = a[0] + (p[1] - a[1]) * (b[0] - a[0]) / (b[1] - a[1]);
            if p[0] < x {
                inside = !inside;
            }
        }
        j = i;
    }
    inside
}

/// Whether segments p1–p2 and q1–q2 cross at a point interior to both (touching ends excluded).
pub fn segments_cross(p1: Point2, p2: Point2, q1: Point2, q2: Point2) -> bool {
    let orient = |a: Point2, b: Point2, c: Point2| (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]);
    let (d1, d2) = (orient(q1, q2, p1), orient(q1, q2, p2));
    let (d3, d4) = (orient(p1, p2, q1), orient(p1, p2, q2));
    d1 * d2 < 0.0 && d3 * d4 < 0.0
}

/// Where segments p1–p2 and q1–q2 meet: the fractions (t along p, u along q) of the point,
/// both in [0, 1]; none for parallel or disjoint segments.
pub fn segment_intersection(p1: Point2, p2: Point2, q1: Point2, q2: Point2) -> Option<(f64, f64)> {
    let (rx, ry) = (p2[0] - p1[0], p2[1] - p1[1]);
    let (sx, sy) = (q2[0] - q1[0], q2[1] - q1[1]);
    let denominator = rx * sy - ry * sx;
    if denominator.abs() < 1e-12 {
        return None;
    }
    let (qx, qy) = (q1[0] - p1[0], q1[1] - p1[1]);
    let t = (qx * sy - qy * sx) / denominator;
    let u = (qx * ry - qy * rx) / denominator;
    ((0.0..=1.0).contains(&t) && (0.0..=1.0).contains(&u)).then_some((t, u))
}

/// Mean direction of a polyline (from its first to its last point), radians.
pub fn overall_heading(line: &[Point2]) -> Option<f64> {
    let (a, b) = (line.first()?, line.last()?);
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    (dx != 0.0 || dy != 0.0).then(|| dy.atan2(dx))
}

/// Signed area of a ring (positive when counter-clockwise).
pub fn signed_area(ring: &[Point2]) -> f64 {
    let n = ring.len();
    (0..n)
        .map(|i| {
            let (a, b) = (ring[i], ring[(i + 1) % n]);
            a[0] * b[1] - b[0] * a[1]
        })
        .sum::<f64>()
        / 2.0
}

/// The four corners of an oriented box (centre, heading, length, width): front-left, rear-left,
/// rear-right, front-right.
pub fn box_corners(cx: f64, cy: f64, heading: f64, length: f64, width: f64) -> [Point2; 4] {
    let (s, c) = heading.sin_cos();
    let (hl, hw) = (length / 2.0, width / 2.0);
    let corner = |lon: f64, lat: f64| [cx + lon * c - lat * s, cy + lon * s + lat * c];
    [corner(hl, hw), corner(-hl, hw), corner(-hl, -hw), corner(hl, -hw)]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pose_round_trip() {
        let pose = Pose2::new(10.0, -3.0, 0.7);
        let p = [4.0, 5.0];
        let back = pose.to_global(pose.to_local(p));
        assert!((back[0] - p[0]).abs() < 1e-12 && (back[1] - p[1]).abs() < 1e-12);
        let ahead = pose.to_local(pose.to_global([2.0, 0.0]));
        assert!((ahead[0] - 2.0).abs() < 1e-12 && ahead[1].abs() < 1e-12);
    }

    #[test]
    fn resample_keeps_ends_and_spacing() {
        let line = [[0.0, 0.0], [1.0, 0.0], [1.0, 3.0]];
        let r = resample_equal_arc(&line, 5);
        assert_eq!(r[0], [0.0, 0.0]);
        assert!((r[4][1] - 3.0).abs() < 1e-12);
        assert!((r[2][0] - 1.0).abs() < 1e-12 && (r[2][1] - 1.0).abs() < 1e-12);
    }

    #[test]
    fn polygon_and_segments() {
        let square = [[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [0.0, 2.0]];
        assert!(point_in_polygon([1.0, 1.0], &square));
        assert!(!point_in_polygon([3.0, 1.0], &square));
        assert!(segments_cross([0.0, 0.0], [2.0, 2.0], [0.0, 2.0], [2.0, 0.0]));
        assert!(!segments_cross([0.0, 0.0], [1.0, 1.0], [1.0, 1.0], [2.0, 0.0]));
        assert_eq!(signed_area(&square), 4.0);
        let (d, t) = point_segment_distance([1.0, 1.0], [0.0, 0.0], [2.0, 0.0]);
        assert_eq!((d, t), (1.0, 0.5));
        assert!((wrap_angle(3.0 * std::f64::consts::PI) - std::f64::consts::PI).abs() < 1e-12);
    }
}

/// A segment with what it belongs to (`tag`), as the element of an R-tree of segments: lane
/// centerlines, lane vectors.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TaggedSegment<T> {
    pub a: Point2,
    pub b: Point2,
    pub tag: T,
}

impl<T> TaggedSegment<T> {
    /// Direction from `a` to `b`, radians.
    pub fn heading(&self) -> f64 {
        (self.b[1] - self.a[1]).atan2(self.b[0] - self.a[0])
    }
}

impl<T> rstar::RTreeObject for TaggedSegment<T> {
    type Envelope = rstar::AABB<[f64; 2]>;
    fn envelope(&self) -> Self::Envelope {
        rstar::AABB::from_corners(self.a, self.b)
    }
}

impl<T> rstar::PointDistance for TaggedSegment<T> {
    fn distance_2(&self, point: &[f64; 2]) -> f64 {
        let (d, _) = point_segment_distance(*point, self.a, self.b);
        d * d
    }
}
