//! The lanes a striker can come from: beside the ego's path (same direction on one side, or
//! oncoming on its left) and across it (from one side), and what a region offers of them.

use schemas::RegionRow;

use super::Requirement;
use crate::decode::path::{LaneGraph, Path};
use crate::geom::{Pose2, wrap_angle};

/// A neighbour lane's centreline lies this far from the ego's, metres.
const NEIGHBOUR_OFFSET_M: (f64, f64) = (2.2, 6.5);
/// Lane vectors this close to a point are candidates for its neighbour lanes, metres.
const NEIGHBOUR_SEARCH_M: f64 = 20.0;
/// A neighbour lane heads within this of the ego's heading (or its reverse), degrees.
const NEIGHBOUR_HEADING_DEG: f64 = 25.0;
/// A crossing lane's direction lies within this of perpendicular to the ego's, radians (45°:
/// z's perpendicular bins).
const CROSSING_HEADING_RAD: f64 = std::f64::consts::FRAC_PI_4;
/// Crossings this far ahead of the ego's start are reachable in a scene, metres.
const CROSSING_AHEAD_M: (f64, f64) = (3.0, 80.0);

/// A lane a striker drives, as a path in its own direction.
pub(super) struct Lane {
    pub path: Path,
    pub id: i64,
}

/// A lane crossing the ego's path: where, on both.
pub(super) struct Crossing {
    pub lane: Lane,
    /// Arc of the crossing point on the ego's path and on the lane's.
    pub s_ego: f64,
    pub s_lane: f64,
}

/// The lanes beside the ego's path at `at`, nearest first: same direction on one side, or
/// oncoming (on the ego's left).
pub(super) fn neighbour_lanes(
    graph: &LaneGraph,
    region: &RegionRow,
    ego_lanes: &[i64],
    at: Pose2,
    left: bool,
    oncoming: bool,
) -> Vec<Lane> {
    let mut lanes: Vec<(f64, Lane)> = neighbour_candidates(graph, region, ego_lanes, at, left, oncoming).collect();
    lanes.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.id.cmp(&b.1.id)));
    lanes.into_iter().map(|(_, lane)| lane).take(3).collect()
}

/// The lanes beside the ego at `at`, lazily, each with the ego's distance from it, in lane id
/// order.
fn neighbour_candidates<'a>(
    graph: &'a LaneGraph,
    region: &RegionRow,
    ego_lanes: &[i64],
    at: Pose2,
    left: bool,
    oncoming: bool,
) -> impl Iterator<Item = (f64, Lane)> + 'a {
    let wanted_heading = if oncoming { at.heading + std::f64::consts::PI } else { at.heading };
    let mut ids: Vec<i64> = region
        .lane_vectors
        .iter()
        .zip(&region.lane_vector_lane_ids)
        // The cheap tests first, the arc tangent last: a conjunction without side effects, so
        // the same vectors pass in any order. A point whose offset exceeds the radius along one
        // axis lies beyond it (hypot(x, y) ≥ max(|x|, |y|), rounding included), so most
        // vectors of a region skip the hypot too.
        .filter(|(v, id)| {
            let mid = [(v[0] + v[2]) / 2.0, (v[1] + v[3]) / 2.0];
            let (dx, dy) = (mid[0] - at.x, mid[1] - at.y);
            !ego_lanes.contains(id)
                && dx.abs() < NEIGHBOUR_SEARCH_M
                && dy.abs() < NEIGHBOUR_SEARCH_M
                && dx.hypot(dy) < NEIGHBOUR_SEARCH_M
                && wrap_angle((v[3] - v[1]).atan2(v[2] - v[0]) - wanted_heading).abs()
                    < NEIGHBOUR_HEADING_DEG.to_radians()
        })
        .map(|(_, id)| *id)
        .collect();
    ids.sort_unstable();
    ids.dedup();
    ids.into_iter().filter_map(move |id| {
        let path = graph.path_from(id, None, 160.0, 160.0)?;
        // Where the ego is, seen from the neighbour: a same-direction lane on the ego's left
        // has the ego on its right; an oncoming lane on the ego's left has it on its left.
        let (s, ego_offset) = path.project_signed([at.x, at.y]);
        let (_, lane_heading) = path.pose_at(s);
        let parallel = wrap_angle(lane_heading - wanted_heading).abs() < NEIGHBOUR_HEADING_DEG.to_radians();
        let expected_sign = if oncoming || !left { 1.0 } else { -1.0 };
        let magnitude = ego_offset * expected_sign;
        (parallel && (NEIGHBOUR_OFFSET_M.0..=NEIGHBOUR_OFFSET_M.1).contains(&magnitude))
            .then_some((magnitude, Lane { path, id }))
    })
}

/// The lanes crossing the ego's path from one side between `from` and `to` (arcs on the ego's
/// path), nearest crossing first.
pub(super) fn crossing_lanes(
    graph: &LaneGraph,
    region: &RegionRow,
    ego_path: &Path,
    from: f64,
    to: f64,
    from_left: bool,
) -> Vec<Crossing> {
    // Heading towards the ego's right when coming from its left.
    let wanted = if from_left { -std::f64::consts::FRAC_PI_2 } else { std::f64::consts::FRAC_PI_2 };
    let mut ids: Vec<i64> = region
        .lane_vectors
        .iter()
        .zip(&region.lane_vector_lane_ids)
        // The arc tangent last (as in `neighbour_candidates`: the same vectors pass).
        .filter(|(v, id)| {
            v[0].max(v[2]) > 0.0
                && !ego_path.lanes.contains(id)
                && wrap_angle((v[3] - v[1]).atan2(v[2] - v[0]) - wanted).abs() < 0.9
        })
        .map(|(_, id)| *id)
        .collect();
    ids.sort_unstable();
    ids.dedup();
    let mut crossings: Vec<Crossing> = ids
        .into_iter()
        .filter_map(|id| {
            let path = graph.path_from(id, None, 80.0, 140.0)?;
            let (s_ego, s_lane) = ego_path.first_crossing(&path, from)?;
            let (_, h_lane) = path.pose_at(s_lane);
            let (_, h_ego) = ego_path.pose_at(s_ego);
            (s_ego <= to && wrap_angle(h_lane - h_ego - wanted).abs() <= CROSSING_HEADING_RAD).then_some(Crossing {
                lane: Lane { path, id },
                s_ego,
                s_lane,
            })
        })
        .collect();
    crossings.sort_by(|a, b| a.s_ego.total_cmp(&b.s_ego).then(a.lane.id.cmp(&b.lane.id)));
    crossings
}

/// How much of the ego's lane a scene needs ahead of the ego's start (it drives on it for the
/// whole scene) and behind it (a rear-ending striker starts there), metres.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LaneNeeds {
    pub ahead_m: f64,
    pub behind_m: f64,
    /// For a crossing strike, how far ahead of the ego's start the crossing may lie: what the
    /// ego's speed bin covers over the impact times tried, metres.
    pub crossing_within_m: Option<(f64, f64)>,
}

/// The lane lengths an interpretation needs: the ego at the top of its speed bin for 4.9 s; a
/// rear-ending striker closing in from behind at the least speed difference its bin allows,
/// over the shortest impact time tried.
pub fn lane_needs(interpretation: &crate::interpret::Interpretation) -> LaneNeeds {
    let z = &interpretation.z;
    let speed = z.bins.speed_mps;
    let ego = &z.agents[0];
    let ahead_m = (ego.speed_bin + 1) as f64 * speed * crate::decode::STEPS as f64 * crate::decode::DT_S;
    let time = interpretation.impact_time_s.unwrap_or(3.0);
    let (t_lo, t_hi) = (
        (time - super::IMPACT_TIME_SLACK_S).max(super::IMPACT_TIME_RANGE_S.0),
        (time + super::IMPACT_TIME_SLACK_S).min(super::IMPACT_TIME_RANGE_S.1),
    );
    let manoeuvre = super::manoeuvre_of(interpretation);
    let crossing_within_m = match manoeuvre {
        // The ego's centre stops a few metres short of the crossing point: allow for it.
        Some(Ok((super::Manoeuvre::Crossing { .. }, _))) => {
            Some((ego.speed_bin as f64 * speed * t_lo, (ego.speed_bin + 1) as f64 * speed * t_hi + 6.0))
        }
        _ => None,
    };
    let behind_m = match manoeuvre {
        Some(Ok((super::Manoeuvre::RearEnd, _))) => {
            let striker = &z.agents[interpretation.striker.unwrap_or(1)];
            let closing = ((striker.speed_bin - ego.speed_bin) as f64 * speed).max(1.0);
            closing * t_lo + 5.0
        }
        _ => 0.0,
    };
    LaneNeeds { ahead_m, behind_m, crossing_within_m }
}

/// What a region offers a striker, from its lanes around the ego's straight path: the lanes
/// retrieval checks before a manoeuvre is tried on it.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Affordances {
    /// How far the ego's lanes reach straight ahead of the centre pose, and behind it, metres.
    pub lane_ahead_m: f64,
    pub lane_behind_m: f64,
    /// A same-direction lane beside the ego's, within 50 m ahead, on its left / right.
    pub neighbour_left: bool,
    pub neighbour_right: bool,
    /// An oncoming lane on the ego's left within 50 m ahead.
    pub oncoming: bool,
    /// How far ahead of the ego's start lanes cross its path 3–80 m ahead, coming from its left
    /// / right, metres.
    pub crossings_from_left_m: Vec<f64>,
    pub crossings_from_right_m: Vec<f64>,
}

impl Affordances {
    /// Whether the region offers what a manoeuvre needs and the lane lengths `needs` asks for.
    pub fn meets_all(&self, requirement: Requirement, needs: LaneNeeds) -> bool {
        let crossing_in_reach = match (requirement, needs.crossing_within_m) {
            (Requirement::CrossingLane { from_left }, Some((lo, hi))) => {
                let crossings = if from_left { &self.crossings_from_left_m } else { &self.crossings_from_right_m };
                crossings.iter().any(|d| (lo..=hi).contains(d))
            }
            _ => true,
        };
        self.meets(requirement)
            && crossing_in_reach
            && self.lane_ahead_m >= needs.ahead_m
            && self.lane_behind_m >= needs.behind_m
    }

    pub fn meets(&self, requirement: Requirement) -> bool {
        match requirement {
            Requirement::EgoLane => true,
            Requirement::NeighbourLane { left: true } => self.neighbour_left,
            Requirement::NeighbourLane { left: false } => self.neighbour_right,
            Requirement::OncomingLane => self.oncoming,
            Requirement::CrossingLane { from_left: true } => !self.crossings_from_left_m.is_empty(),
            Requirement::CrossingLane { from_left: false } => !self.crossings_from_right_m.is_empty(),
        }
    }
}

/// The affordances of a region for an ego that drives straight on from its centre pose: the
/// same lane searches the striker's placement makes, at a few distances ahead.
pub fn region_affordances(graph: &LaneGraph, region: &RegionRow) -> Affordances {
    let mut found = Affordances::default();
    let Some(path) = graph.path_from(region.center_lane_id, None, 150.0, 160.0) else { return found };
    let (s0, _) = path.project([0.0, 0.0]);
    found.lane_ahead_m = path.ahead_of(s0);
    found.lane_behind_m = s0;
    for ahead in [5.0, 15.0, 25.0, 35.0, 50.0] {
        let (p, h) = path.pose_at(s0 + ahead);
        let at = Pose2::new(p[0], p[1], h);
        let any = // The first neighbour that qualifies answers: the rest's paths are never built.
            |left: bool, oncoming: bool| neighbour_candidates(graph, region, &path.lanes, at, left, oncoming).next().is_some();
        found.neighbour_left = found.neighbour_left || any(true, false);
        found.neighbour_right = found.neighbour_right || any(false, false);
        found.oncoming = found.oncoming || any(true, true);
    }
    let (from, to) = (s0 + CROSSING_AHEAD_M.0, s0 + CROSSING_AHEAD_M.1);
    let distances = |left: bool| -> Vec<f64> {
        crossing_lanes(graph, region, &path, from, to, left).iter().map(|c| c.s_ego - s0).collect()
    };
    found.crossings_from_left_m = distances(true);
    found.crossings_from_right_m = distances(false);
    found
}
