//! Paths along the lane graph in a region's frame, and motion along them.

use std::collections::HashMap;

use schemas::{LaneRow, Point2};

use crate::geom::{Pose2, cumulative_length, point_at, wrap_angle};
use crate::z::Action;

/// A polyline with arc lengths, in the region frame.
#[derive(Debug, Clone)]
pub struct Path {
    pub points: Vec<Point2>,
    pub cumulative: Vec<f64>,
    /// Lanes the path follows, in order.
    pub lanes: Vec<i64>,
}

impl Path {
    pub fn new(points: Vec<Point2>, lanes: Vec<i64>) -> Self {
        let cumulative = cumulative_length(&points);
        Self { points, cumulative, lanes }
    }

    pub fn length(&self) -> f64 {
        *self.cumulative.last().unwrap_or(&0.0)
    }

    /// Position and heading at arc length `s`, extrapolated straight beyond both ends.
    pub fn pose_at(&self, s: f64) -> (Point2, f64) {
        let total = self.length();
        if self.points.len() < 2 {
            return (self.points.first().copied().unwrap_or([0.0, 0.0]), 0.0);
        }
        let clamped = s.clamp(0.0, total);
        let (p, h) = point_at(&self.points, &self.cumulative, clamped);
        let extra = s - clamped;
        ([p[0] + extra * h.cos(), p[1] + extra * h.sin()], h)
    }

    /// Arc length of the point of the path nearest `p`, and the distance to it. The path goes
    /// on straight beyond both ends, as [`Path::pose_at`] does, so a point past an end projects
    /// onto that extension (an arc below 0 or above the length).
    pub fn project(&self, p: Point2) -> (f64, f64) {
        let mut best = (f64::INFINITY, 0.0);
        for (i, w) in self.points.windows(2).enumerate() {
            let (d, t) = crate::geom::point_segment_distance(p, w[0], w[1]);
            if d < best.0 {
                best = (d, self.cumulative[i] + t * (self.cumulative[i + 1] - self.cumulative[i]));
            }
        }
        if self.points.len() >= 2 {
            let total = self.length();
            for (arc, sign) in [(0.0, -1.0), (total, 1.0)] {
                let (q, h) = self.pose_at(arc);
                // Along the extension (outwards from the end) and across it.
                let (dx, dy) = (p[0] - q[0], p[1] - q[1]);
                let along = sign * (dx * h.cos() + dy * h.sin());
                if along > 0.0 {
                    let across = (-dx * h.sin() + dy * h.cos()).abs();
                    if across < best.0 {
                        best = (across, arc + sign * along);
                    }
                }
            }
        }
        (best.1, best.0)
    }

    /// How far the mapped path reaches beyond arc `s`, metres.
    pub fn ahead_of(&self, s: f64) -> f64 {
        self.length() - s
    }

    /// Arc length of the point of the path nearest `p` and the signed distance of `p` from it,
    /// positive to the left of the path's direction.
    pub fn project_signed(&self, p: Point2) -> (f64, f64) {
        let (s, d) = self.project(p);
        let (q, h) = self.pose_at(s);
        let side = (p[1] - q[1]) * h.cos() - (p[0] - q[0]) * h.sin();
        (s, if side >= 0.0 { d } else { -d })
    }

    /// Where this path first crosses `other` at or beyond arc `from` of this path: (arc on this
    /// path, arc on `other`).
    pub fn first_crossing(&self, other: &Path, from: f64) -> Option<(f64, f64)> {
        let mut best: Option<(f64, f64)> = None;
        for (i, a) in self.points.windows(2).enumerate() {
            if self.cumulative[i + 1] < from {
                continue;
            }
            for (j, b) in other.points.windows(2).enumerate() {
                if let Some((t, u)) = crate::geom::segment_intersection(a[0], a[1], b[0], b[1]) {
                    let s = self.cumulative[i] + t * (self.cumulative[i + 1] - self.cumulative[i]);
                    let r = other.cumulative[j] + u * (other.cumulative[j + 1] - other.cumulative[j]);
                    if s >= from && best.is_none_or(|(bs, _)| s < bs) {
                        best = Some((s, r));
                    }
                }
            }
            if best.is_some() {
                break;
            }
        }
        best
    }

    /// The same path driven the other way.
    pub fn reversed(&self) -> Path {
        let mut points = self.points.clone();
        points.reverse();
        let mut lanes = self.lanes.clone();
        lanes.reverse();
        Path::new(points, lanes)
    }
}

/// The lanes of a map by id, seen from a region's centre pose.
pub struct LaneGraph<'a> {
    pub lanes: HashMap<i64, &'a LaneRow>,
    pub frame: Pose2,
}

impl<'a> LaneGraph<'a> {
    pub fn new(lanes: &'a [LaneRow], frame: Pose2) -> Self {
        Self { lanes: lanes.iter().map(|l| (l.lane_id, l)).collect(), frame }
    }

    fn local(&self, lane: &LaneRow) -> Vec<Point2> {
        self.frame.to_local_all(&lane.centerline)
    }

    fn heading_change(&self, from: &LaneRow, to: &LaneRow) -> f64 {
        let end =
            crate::geom::overall_heading(&from.centerline[from.centerline.len().saturating_sub(2)..]).unwrap_or(0.0);
        let next = crate::geom::overall_heading(&to.centerline).unwrap_or(end);
        wrap_angle(next - end)
    }

    /// A path starting on `lane`, `back` metres before its start and `ahead` metres beyond it,
    /// taking at each fork the successor the turn asks for (left-most, right-most or
    /// straightest).
    pub fn path_from(&self, lane: i64, turn: Option<Action>, ahead: f64, back: f64) -> Option<Path> {
        let first = self.lanes.get(&lane)?;
        let mut chain: Vec<&LaneRow> = vec![first];
        let mut length = first.length_m;
        while length < ahead && chain.len() < 32 {
            let current = chain[chain.len() - 1];
            let next = current
                .successors
                .iter()
                .filter_map(|id| self.lanes.get(id).copied())
                .filter(|l| !chain.iter().any(|c| c.lane_id == l.lane_id))
                .min_by(|a, b| {
                    let key = |l: &LaneRow| {
                        let change = self.heading_change(current, l);
                        match turn {
                            Some(Action::TurnLeft) => -change,
                            Some(Action::TurnRight) => change,
                            _ => change.abs(),
                        }
                    };
                    key(a).total_cmp(&key(b)).then(a.lane_id.cmp(&b.lane_id))
                });
            let Some(next) = next else { break };
            length += next.length_m;
            chain.push(next);
        }
        let mut before: Vec<&LaneRow> = Vec::new();
        let mut back_length = 0.0;
        let mut current: &LaneRow = first;
        while back_length < back && before.len() < 16 {
            let previous = current
                .predecessors
                .iter()
                .filter_map(|id| self.lanes.get(id).copied())
                .filter(|l| l.lane_id != first.lane_id && !before.iter().any(|b| b.lane_id == l.lane_id))
                .min_by(|a, b| {
                    self.heading_change(a, current)
                        .abs()
                        .total_cmp(&self.heading_change(b, current).abs())
                        .then(a.lane_id.cmp(&b.lane_id))
                });
            let Some(previous) = previous else { break };
            back_length += previous.length_m;
            before.push(previous);
            current = previous;
        }
        before.reverse();
        let mut points: Vec<Point2> = Vec::new();
        let mut ids = Vec::new();
        for lane in before.iter().chain(chain.iter()) {
            ids.push(lane.lane_id);
            for p in self.local(lane) {
                // A point more than 1e-6 away along an axis is more than that away (hypot(x, y)
                // ≥ max(|x|, |y|)): the hypot decides only the nearly repeated points.
                let apart = |q: &Point2| {
                    let (dx, dy) = (q[0] - p[0], q[1] - p[1]);
                    dx.abs() > 1e-6 || dy.abs() > 1e-6 || dx.hypot(dy) > 1e-6
                };
                if points.last().is_none_or(apart) {
                    points.push(p);
                }
            }
        }
        (points.len() >= 2).then(|| Path::new(points, ids))
    }

    /// Arc length on the path where `lane` (the path's lane) starts.
    pub fn lane_start_on(&self, path: &Path, lane: i64) -> f64 {
        let Some(l) = self.lanes.get(&lane) else { return 0.0 };
        path.project(self.frame.to_local(l.centerline[0])).0
    }

    /// Signed lateral distance (left positive) from `lane` to its neighbour on one side, or the
    /// usual lane width where there is none.
    pub fn neighbour_offset(&self, lane: i64, left: bool) -> f64 {
        let fallback = if left { 3.5 } else { -3.5 };
        let Some(l) = self.lanes.get(&lane) else { return fallback };
        let neighbour = if left { l.left_neighbor_id } else { l.right_neighbor_id };
        let Some(n) = neighbour.and_then(|id| self.lanes.get(&id)) else { return fallback };
        let mid = l.centerline[l.centerline.len() / 2];
        let heading = crate::geom::overall_heading(&l.centerline).unwrap_or(0.0);
        let pose = Pose2::new(mid[0], mid[1], heading);
        let nearest = n.centerline.iter().map(|p| pose.to_local(*p)).min_by(|a, b| a[0].abs().total_cmp(&b[0].abs()));
        nearest.map(|p| p[1]).filter(|d| d.abs() > 1.0 && d.abs() < 8.0).unwrap_or(fallback)
    }
}

/// Accelerations of the one-second actions, m/s² (bounded by the comfort limits).
pub fn acceleration_of(action: Action, speed: f64) -> f64 {
    match action {
        Action::Accelerate => 1.0,
        Action::Decelerate => -1.5,
        Action::Stop if speed > 0.0 => -3.0,
        _ => 0.0,
    }
}

/// Arc lengths and speeds at 10 Hz for `steps` steps, from the actions of each second (the
/// last action holds after the fourth second).
pub fn speed_profile(s0: f64, v0: f64, actions: &[Option<Action>; 4], steps: usize) -> (Vec<f64>, Vec<f64>) {
    let dt = 0.1;
    let mut s = Vec::with_capacity(steps);
    let mut v = Vec::with_capacity(steps);
    let (mut si, mut vi) = (s0, v0.max(0.0));
    for k in 0..steps {
        s.push(si);
        v.push(vi);
        let second = (k / 10).min(3);
        let action = actions[second].unwrap_or(Action::KeepSpeed);
        let a = acceleration_of(action, vi);
        let next = (vi + a * dt).max(0.0);
        si += 0.5 * (vi + next) * dt;
        vi = next;
    }
    (s, v)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_point_past_an_end_projects_onto_the_straight_extension() {
        let path = Path::new(vec![[0.0, 0.0], [10.0, 0.0]], vec![1]);
        assert_eq!(path.project([4.0, 1.0]), (4.0, 1.0));
        // 20 m beyond the end, 0.5 m to the right: where `pose_at` puts arc 30.
        let (s, d) = path.project([30.0, -0.5]);
        assert!((s - 30.0).abs() < 1e-12 && (d - 0.5).abs() < 1e-12, "{s} {d}");
        assert_eq!(path.pose_at(s).0, [30.0, 0.0]);
        let (s, _) = path.project([-5.0, 0.0]);
        assert!((s + 5.0).abs() < 1e-12);
        let (_, signed) = path.project_signed([30.0, -0.5]);
        assert!((signed + 0.5).abs() < 1e-12, "right of the path is negative");
        assert_eq!(path.ahead_of(4.0), 6.0);
    }

    #[test]
    fn paths_cross_where_their_segments_do() {
        let a = Path::new(vec![[0.0, 0.0], [50.0, 0.0]], vec![1]);
        let b = Path::new(vec![[20.0, 30.0], [20.0, -30.0]], vec![2]);
        let (s_a, s_b) = a.first_crossing(&b, 0.0).unwrap();
        assert!((s_a - 20.0).abs() < 1e-9 && (s_b - 30.0).abs() < 1e-9);
        assert_eq!(a.first_crossing(&b, 25.0), None, "only crossings from `from` on");
    }
}
