//! Map regions as LCTGen crops them (`docs/spec/lctgen.md` §2): a square around an ego pose on a
//! lane, lane centerlines cut into vectors of about 5 m, the vectors inside the square kept
//! nearest first up to S.
//!
//! Centre poses are taken along every vehicle lane at a fixed spacing, so a map with
//! intersections yields both intersection and open-road regions.

use rayon::prelude::*;
use rstar::{AABB, RTree};
use schemas::regions::LaneVector;
use schemas::{LaneRow, RegionRow};

use crate::geom::{Pose2, TaggedSegment, cumulative_length, point_at};

/// How regions are cut. Defaults are LCTGen's (`RANGE` 50 m, `LANE_NUM` 384, ~5 m vectors).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RegionParams {
    /// Half the side of the square, metres.
    pub half_size_m: f64,
    /// Target length of a lane vector, metres; each centerline is cut into equal pieces of
    /// about this length.
    pub vector_length_m: f64,
    /// At most this many vectors (S) are kept, nearest first.
    pub max_vectors: usize,
    /// Distance between consecutive centre poses along a lane, metres.
    pub spacing_m: f64,
}

impl Default for RegionParams {
    fn default() -> Self {
        Self { half_size_m: 50.0, vector_length_m: 5.0, max_vectors: 384, spacing_m: 10.0 }
    }
}

/// Lanes whose centerlines take part in regions: every lane but pedestrian ones (LCTGen keeps
/// the centerlines of freeway, surface-street and bike lanes).
pub fn is_region_lane(lane: &LaneRow) -> bool {
    lane.lane_type != "PEDESTRIAN"
}

/// Lanes centre poses are taken on: vehicle and bus lanes.
pub fn is_vehicle_lane(lane: &LaneRow) -> bool {
    lane.lane_type == "VEHICLE" || lane.lane_type == "BUS"
}

/// What a lane vector of the index belongs to.
#[derive(Debug, Clone, Copy)]
struct VectorOf {
    lane_id: i64,
    /// Position of the vector along its lane, for a stable order among equal distances.
    ordinal: usize,
    in_intersection: bool,
}

type MapVector = TaggedSegment<VectorOf>;

/// Cuts a centerline into `max(1, round(length / target))` pieces of equal arc length.
pub fn cut_into_vectors(centerline: &[[f64; 2]], target_m: f64) -> Vec<[f64; 4]> {
    let cumulative = cumulative_length(centerline);
    let total = *cumulative.last().unwrap_or(&0.0);
    if total <= 0.0 {
        return Vec::new();
    }
    let pieces = ((total / target_m).round() as usize).max(1);
    let points: Vec<[f64; 2]> =
        (0..=pieces).map(|i| point_at(centerline, &cumulative, total * i as f64 / pieces as f64).0).collect();
    points.windows(2).map(|w| [w[0][0], w[0][1], w[1][0], w[1][1]]).collect()
}

/// The centre poses along one lane: every `spacing` metres, starting half a spacing in, and at
/// least one (the middle) on a short lane.
pub fn centre_poses(lane: &LaneRow, spacing_m: f64) -> Vec<Pose2> {
    let cumulative = cumulative_length(&lane.centerline);
    let total = *cumulative.last().unwrap_or(&0.0);
    let mut out = Vec::new();
    let mut s = spacing_m / 2.0;
    while s < total {
        let (p, heading) = point_at(&lane.centerline, &cumulative, s);
        out.push(Pose2::new(p[0], p[1], heading));
        s += spacing_m;
    }
    if out.is_empty() && total > 0.0 {
        let (p, heading) = point_at(&lane.centerline, &cumulative, total / 2.0);
        out.push(Pose2::new(p[0], p[1], heading));
    }
    out
}

/// Content id of a region: the first 8 bytes of a BLAKE3 over its map, pose and vectors.
pub fn region_id(map_id: &str, pose: &Pose2, vectors: &[LaneVector], lane_ids: &[i64]) -> String {
    let mut hasher = blake3::Hasher::new();
    hasher.update(map_id.as_bytes());
    for v in [pose.x, pose.y, pose.heading] {
        hasher.update(&v.to_le_bytes());
    }
    for (v, id) in vectors.iter().zip(lane_ids) {
        for c in v {
            hasher.update(&c.to_le_bytes());
        }
        hasher.update(&id.to_le_bytes());
    }
    let hash = hasher.finalize();
    hash.as_bytes()[..8].iter().map(|b| format!("{b:02x}")).collect()
}

/// The lane-vector index of one map.
pub struct MapVectors {
    map_id: String,
    tree: RTree<MapVector>,
}

impl MapVectors {
    pub fn build(map_id: &str, lanes: &[LaneRow], params: &RegionParams) -> Self {
        let vectors: Vec<MapVector> = lanes
            .iter()
            .filter(|l| is_region_lane(l))
            .flat_map(|l| {
                cut_into_vectors(&l.centerline, params.vector_length_m).into_iter().enumerate().map(|(ordinal, v)| {
                    MapVector {
                        a: [v[0], v[1]],
                        b: [v[2], v[3]],
                        tag: VectorOf { lane_id: l.lane_id, ordinal, in_intersection: l.is_intersection },
                    }
                })
            })
            .collect();
        Self { map_id: map_id.to_string(), tree: RTree::bulk_load(vectors) }
    }

    /// The region around `pose`; `None` when no vector lies inside the square.
    pub fn crop(&self, pose: Pose2, center_lane_id: i64, params: &RegionParams) -> Option<RegionRow> {
        let half = params.half_size_m;
        let reach = half * std::f64::consts::SQRT_2;
        let envelope = AABB::from_corners([pose.x - reach, pose.y - reach], [pose.x + reach, pose.y + reach]);
        let inside = |p: [f64; 2]| p[0].abs() < half && p[1].abs() < half;
        let rotation = pose.heading.sin_cos();
        let mut kept: Vec<(f64, i64, usize, LaneVector, bool)> = self
            .tree
            .locate_in_envelope_intersecting(envelope)
            .filter_map(|v| {
                let (a, b) = (pose.to_local_rotated(rotation, v.a), pose.to_local_rotated(rotation, v.b));
                (inside(a) && inside(b)).then(|| {
                    (
                        a[0] * a[0] + a[1] * a[1],
                        v.tag.lane_id,
                        v.tag.ordinal,
                        [a[0], a[1], b[0], b[1]],
                        v.tag.in_intersection,
                    )
                })
            })
            .collect();
        if kept.is_empty() {
            return None;
        }
        kept.sort_by(|x, y| x.0.total_cmp(&y.0).then((x.1, x.2).cmp(&(y.1, y.2))));
        kept.truncate(params.max_vectors);
        let lane_vectors: Vec<LaneVector> = kept.iter().map(|k| k.3).collect();
        let lane_vector_lane_ids: Vec<i64> = kept.iter().map(|k| k.1).collect();
        let lane_vector_in_intersection: Vec<bool> = kept.iter().map(|k| k.4).collect();
        Some(RegionRow {
            region_id: region_id(&self.map_id, &pose, &lane_vectors, &lane_vector_lane_ids),
            map_id: self.map_id.clone(),
            center_x: pose.x,
            center_y: pose.y,
            center_heading: pose.heading,
            center_lane_id,
            half_size_m: half,
            vector_length_m: params.vector_length_m,
            has_intersection: lane_vector_in_intersection.iter().any(|b| *b),
            lane_vectors,
            lane_vector_lane_ids,
            lane_vector_in_intersection,
        })
    }
}

/// Every region of one map, in a deterministic order (by lane id, then along the lane), with
/// duplicate ids removed.
pub fn enumerate_map_regions(map_id: &str, lanes: &[LaneRow], params: &RegionParams) -> Vec<RegionRow> {
    let vectors = MapVectors::build(map_id, lanes, params);
    let mut centre_lanes: Vec<&LaneRow> = lanes.iter().filter(|l| is_vehicle_lane(l)).collect();
    centre_lanes.sort_by_key(|l| l.lane_id);
    let poses: Vec<(Pose2, i64)> = centre_lanes
        .iter()
        .flat_map(|l| centre_poses(l, params.spacing_m).into_iter().map(move |p| (p, l.lane_id)))
        .collect();
    let regions: Vec<RegionRow> =
        poses.par_iter().filter_map(|(pose, lane)| vectors.crop(*pose, *lane, params)).collect();
    let mut seen = std::collections::HashSet::new();
    regions.into_iter().filter(|r| seen.insert(r.region_id.clone())).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn straight_lane(id: i64, y: f64, length: f64) -> LaneRow {
        LaneRow::along("m", id, vec![[0.0, y], [length, y]])
    }

    #[test]
    fn crops_vectors_inside_the_square_nearest_first() {
        let lanes = vec![straight_lane(1, 0.0, 200.0), straight_lane(2, 3.5, 200.0), straight_lane(3, 80.0, 200.0)];
        let params = RegionParams::default();
        let regions = enumerate_map_regions("m", &lanes, &params);
        assert!(!regions.is_empty());
        let r = regions.iter().find(|r| (r.center_x - 100.0).abs() < 6.0 && r.center_lane_id == 1).unwrap();
        // Two lanes of 200 m in 40 vectors of 5 m; those fully inside |x| < 50 are kept.
        assert!(r.lane_vectors.iter().all(|v| v.iter().all(|c| c.abs() < 50.0)));
        assert!(!r.lane_vector_lane_ids.contains(&3));
        let d: Vec<f64> = r.lane_vectors.iter().map(|v| v[0] * v[0] + v[1] * v[1]).collect();
        assert!(d.windows(2).all(|w| w[0] <= w[1]));
        assert_eq!(r.region_id.len(), 16);
        // Determinism: the same input gives the same ids.
        let again = enumerate_map_regions("m", &lanes, &params);
        assert_eq!(regions, again);
    }

    #[test]
    fn cap_on_vectors_holds() {
        let lanes: Vec<LaneRow> = (0..30).map(|i| straight_lane(i, i as f64 * 3.0 - 45.0, 200.0)).collect();
        let params = RegionParams { max_vectors: 50, ..Default::default() };
        for r in enumerate_map_regions("m", &lanes, &params) {
            assert!(r.lane_vectors.len() <= 50);
        }
    }
}
