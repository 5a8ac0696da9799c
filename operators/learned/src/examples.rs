//! Training windows: 5 s windows of the real logs encoded into z with the realism encoder,
//! paired with the region cropped around their ego and the logged agents as targets.
//!
//! The window, its frame (the ego's first pose, which is also the region's frame), its z and its
//! region are exactly those `collisiongen realism` decodes, so a model is held out by scene in
//! the same folds.

use std::collections::BTreeMap;

use operators::decode::STEPS;
use operators::geom::{Pose2, wrap_angle};
use operators::lane_index::LaneIndex;
use operators::realism::{RealWindow, WindowAgent, encode_window, fold_of, real_windows_every, window_region};
use operators::regions::{MapVectors, RegionParams, is_vehicle_lane};
use operators::retrieval::region_map_vector;
use operators::z::{Bins, Z};
use schemas::{LaneRow, RegionRow, SceneRow};

use crate::config::{DataConfig, ModelConfig};

/// Columns of a z row (LCTGen's 8: quadrant, distance, direction, speed, four actions).
pub const Z_COLUMNS: usize = 8;
/// Sinusoidal features per z column (UniAD's `pos2posemb` with 32 frequencies).
pub const SINUSOID_FEATURES: usize = 32;
pub const QUERY_FEATURES: usize = Z_COLUMNS * SINUSOID_FEATURES;
/// Per lane vector: both end points divided by the crop's half size, and whether it lies in an
/// intersection.
pub const LANE_FEATURES: usize = 5;
/// Future positions the motion head predicts (frames 1 … 49).
pub const MOTION_STEPS: usize = STEPS - 1;
/// Coordinates are divided by this (LCTGen's `RANGE`, the crop's half size).
pub const COORDINATE_SCALE_M: f64 = 50.0;

/// What the model reads of one scene: z's rows and the region's lane vectors.
#[derive(Debug, Clone, PartialEq)]
pub struct SceneInputs {
    /// z's rows as LCTGen's integers (−1 padding), at most `queries`.
    pub z_rows: Vec<[i32; Z_COLUMNS]>,
    /// The region's vectors, nearest first, at most `lanes`.
    pub lanes: Vec<[f32; LANE_FEATURES]>,
    /// The same vectors in metres, region frame, `(x1, y1, x2, y2)`, for decoding positions.
    pub lane_vectors: Vec<[f64; 4]>,
}

impl SceneInputs {
    pub fn of(z: &Z, region: &RegionRow, model: &ModelConfig) -> Self {
        let z_rows = z.agents.iter().take(model.queries).map(|a| a.to_ints()).collect();
        let kept = region.lane_vectors.len().min(model.lanes);
        let lane_vectors: Vec<[f64; 4]> = region.lane_vectors[..kept].to_vec();
        let lanes = lane_vectors
            .iter()
            .zip(&region.lane_vector_in_intersection)
            .map(|(v, &junction)| {
                let s = |x: f64| (x / COORDINATE_SCALE_M) as f32;
                [s(v[0]), s(v[1]), s(v[2]), s(v[3]), f32::from(u8::from(junction))]
            })
            .collect();
        Self { z_rows, lanes, lane_vectors }
    }

    /// The sinusoidal features of every z row, `[rows, QUERY_FEATURES]` flattened.
    pub fn query_features(&self) -> Vec<f32> {
        self.z_rows.iter().flat_map(|row| row.iter().flat_map(|&v| sinusoid(v as f32))).collect()
    }
}

/// UniAD's `pos2posemb` of one value: `v·2π / 10000^(2⌊j/2⌋/32)`, sine on even j, cosine on odd.
pub fn sinusoid(value: f32) -> [f32; SINUSOID_FEATURES] {
    std::array::from_fn(|j| {
        let exponent = 2.0 * (j / 2) as f32 / SINUSOID_FEATURES as f32;
        let angle = value * std::f32::consts::TAU / 10000f32.powf(exponent);
        if j % 2 == 0 { angle.sin() } else { angle.cos() }
    })
}

/// A lane vector's frame: midpoint, direction and length.
#[derive(Debug, Clone, Copy)]
pub struct VectorFrame {
    pub mid: [f64; 2],
    pub heading: f64,
    pub length_m: f64,
}

impl VectorFrame {
    pub fn of(v: &[f64; 4]) -> Self {
        let (dx, dy) = (v[2] - v[0], v[3] - v[1]);
        Self { mid: [(v[0] + v[2]) / 2.0, (v[1] + v[3]) / 2.0], heading: dy.atan2(dx), length_m: dx.hypot(dy).max(0.1) }
    }

    /// LCTGen's `get_agent_pos_from_vec`: `mid + long·L·(cos φ, sin φ) + lat·L·(sin φ, −cos φ)`.
    pub fn position(&self, long: f64, lat: f64) -> [f64; 2] {
        let (c, s) = (self.heading.cos(), self.heading.sin());
        let l = self.length_m;
        [self.mid[0] + long * l * c + lat * l * s, self.mid[1] + long * l * s - lat * l * c]
    }

    /// The inverse of [`VectorFrame::position`].
    pub fn offsets(&self, p: [f64; 2]) -> (f64, f64) {
        let (c, s) = (self.heading.cos(), self.heading.sin());
        let (dx, dy) = (p[0] - self.mid[0], p[1] - self.mid[1]);
        ((dx * c + dy * s) / self.length_m, (dx * s - dy * c) / self.length_m)
    }
}

/// What supervises one query: the logged agent of its z row.
#[derive(Debug, Clone, PartialEq)]
pub struct AgentTarget {
    /// The lane vector it starts on (nearest midpoint among vectors within 90° of its heading).
    pub lane: usize,
    /// `(long, lat)` on that vector, in vector lengths ([`VectorFrame::offsets`]).
    pub position: [f32; 2],
    /// Heading relative to the vector.
    pub heading: f32,
    pub size: [f32; 2],
    pub speed: f32,
    /// Direction of the velocity relative to the heading.
    pub velocity_heading: f32,
    /// Positions at frames 1 … 49 in its own first-frame frame, metres.
    pub motion: Vec<[f32; 2]>,
    pub motion_valid: Vec<bool>,
}

/// One training or evaluation window.
#[derive(Debug, Clone, PartialEq)]
pub struct Example {
    pub scene_id: String,
    pub inputs: SceneInputs,
    /// Parallel to `inputs.z_rows`.
    pub targets: Vec<Option<AgentTarget>>,
}

/// The target of one agent of a window, or none when no lane vector is near it.
pub fn agent_target(agent: &WindowAgent, lane_vectors: &[[f64; 4]], lane_snap_m: f64) -> Option<AgentTarget> {
    let p = [agent.x[0], agent.y[0]];
    let heading = agent.heading[0];
    let frames: Vec<VectorFrame> = lane_vectors.iter().map(VectorFrame::of).collect();
    let distance = |f: &VectorFrame| (f.mid[0] - p[0]).hypot(f.mid[1] - p[1]);
    let nearest = |aligned: bool| {
        frames
            .iter()
            .enumerate()
            .filter(|(_, f)| !aligned || wrap_angle(heading - f.heading).abs() <= std::f64::consts::FRAC_PI_2)
            .filter(|(_, f)| distance(f) <= lane_snap_m)
            .min_by(|a, b| distance(a.1).total_cmp(&distance(b.1)))
            .map(|(i, _)| i)
    };
    let lane = nearest(true).or_else(|| nearest(false))?;
    let frame = frames[lane];
    let (long, lat) = frame.offsets(p);
    let own = Pose2::new(p[0], p[1], heading);
    let motion = (1..STEPS)
        .map(|k| {
            let q = own.to_local([agent.x[k], agent.y[k]]);
            [q[0] as f32, q[1] as f32]
        })
        .collect();
    let speed = agent.vx0.hypot(agent.vy0);
    let velocity_heading = if speed > 0.5 { wrap_angle(agent.vy0.atan2(agent.vx0) - heading) } else { 0.0 };
    Some(AgentTarget {
        lane,
        position: [long as f32, lat as f32],
        heading: wrap_angle(heading - frame.heading) as f32,
        size: [agent.length_m as f32, agent.width_m as f32],
        speed: speed as f32,
        velocity_heading: velocity_heading as f32,
        motion,
        motion_valid: agent.valid[1..STEPS].to_vec(),
    })
}

/// One window as an example: its z, its region and the targets. Agents besides the ego that no
/// lane vector is near are left out of z and the targets together (LCTGen filters them the
/// same way). Windows without a region never get here: `window_set` counts them apart.
pub fn window_example(window: &RealWindow, region: &RegionRow, data: &DataConfig, model: &ModelConfig) -> Example {
    let kept: Vec<&WindowAgent> = window
        .agents
        .iter()
        .enumerate()
        .filter(|(i, a)| {
            *i == 0
                || agent_target(a, &region.lane_vectors[..region.lane_vectors.len().min(model.lanes)], data.lane_snap_m)
                    .is_some()
        })
        .map(|(_, a)| a)
        .take(model.queries)
        .collect();
    let filtered = RealWindow { agents: kept.into_iter().cloned().collect(), ..window.clone() };
    let z = encode_window(&filtered, region_map_vector(region), Bins::TEXT);
    let inputs = SceneInputs::of(&z, region, model);
    let targets = filtered.agents.iter().map(|a| agent_target(a, &inputs.lane_vectors, data.lane_snap_m)).collect();
    Example { scene_id: window.scene_id.clone(), inputs, targets }
}

/// Which scenes a set of examples is cut from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Split {
    /// Every scene outside the held-out fold (every scene when none is held out).
    Train,
    /// The held-out fold's scenes.
    HeldOut,
}

/// Every window of the logs in `split`, with the digest of what they hold.
pub struct WindowSet {
    pub examples: Vec<Example>,
    /// The (window, region) pairs, for realism.
    pub windows: Vec<(RealWindow, RegionRow)>,
    pub digest: String,
    pub windows_without_region: usize,
}

pub fn window_set(
    scenes: &[SceneRow],
    lanes_by_map: &BTreeMap<String, Vec<LaneRow>>,
    data: &DataConfig,
    model: &ModelConfig,
    split: Split,
) -> WindowSet {
    let params = RegionParams::default();
    let in_split = |scene: &SceneRow| match (data.held_out_fold, split) {
        (None, Split::Train) => true,
        (None, Split::HeldOut) => false,
        (Some(fold), Split::Train) => fold_of(&scene.scene_id, data.folds) != fold,
        (Some(fold), Split::HeldOut) => fold_of(&scene.scene_id, data.folds) == fold,
    };
    let per_scene: Vec<(Vec<(RealWindow, RegionRow)>, usize)> = {
        use rayon::prelude::*;
        scenes
            .par_iter()
            .filter(|s| in_split(s))
            .map(|scene| {
                let Some(lanes) = lanes_by_map.get(&scene.map_id) else { return (Vec::new(), 0) };
                let index = LaneIndex::build(lanes, is_vehicle_lane);
                let vectors = MapVectors::build(&scene.map_id, lanes, &params);
                let windows = real_windows_every(scene, params.half_size_m, data.viewpoints, data.stride_steps);
                let total = windows.len();
                let pairs: Vec<(RealWindow, RegionRow)> = windows
                    .into_iter()
                    .filter_map(|w| window_region(&w, lanes, &index, &vectors, &params).map(|r| (w, r)))
                    .collect();
                let missing = total - pairs.len();
                (pairs, missing)
            })
            .collect()
    };
    let windows_without_region = per_scene.iter().map(|p| p.1).sum();
    let windows: Vec<(RealWindow, RegionRow)> = per_scene.into_iter().flat_map(|p| p.0).collect();
    let examples: Vec<Example> = {
        use rayon::prelude::*;
        windows.par_iter().map(|(w, r)| window_example(w, r, data, model)).collect()
    };
    let mut hasher = blake3::Hasher::new();
    for (w, r) in &windows {
        hasher.update(w.scene_id.as_bytes());
        hasher.update(&(w.start_step as u64).to_le_bytes());
        hasher.update(w.viewpoint_track_id.as_bytes());
        hasher.update(r.region_id.as_bytes());
    }
    let digest = hasher.finalize().to_hex()[..16].to_string();
    WindowSet { examples, windows, digest, windows_without_region }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn vector_offsets_invert_lctgen_positions() {
        let frame = VectorFrame::of(&[2.0, 1.0, 6.0, 4.0]);
        let p = frame.position(0.3, -0.7);
        let (long, lat) = frame.offsets(p);
        assert!((long - 0.3).abs() < 1e-12 && (lat + 0.7).abs() < 1e-12);
        // lat is positive to the right of the vector.
        let right = VectorFrame::of(&[0.0, 0.0, 5.0, 0.0]).position(0.0, 1.0);
        assert!((right[1] + 5.0).abs() < 1e-12);
    }

    #[test]
    fn sinusoids_separate_the_values_z_takes() {
        let a = sinusoid(3.0);
        let b = sinusoid(4.0);
        assert!(a.iter().zip(&b).map(|(x, y)| (x - y).abs()).sum::<f32>() > 0.5);
        assert_eq!(sinusoid(0.0)[0], 0.0);
        assert_eq!(sinusoid(0.0)[1], 1.0);
    }
}
