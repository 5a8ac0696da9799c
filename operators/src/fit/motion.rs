//! K′ motion modes: the shapes by which real vehicles drift across their lane.
//!
//! LCTGen decodes each agent's motion as one of K′ = 12 trajectory modes. Our lane decoder
//! already drives every agent along the lane graph by its actions, so what the real logs add is
//! the residual: how a driven path departs from the lane centerline. A mode is the k-means
//! centroid (linfa-clustering, seeded) of 4 s windows of that residual, sampled every 0.5 s:
//! the signed across-lane offset at 0.5 … 4 s minus the offset at 0 s.
//!
//! Decisions:
//! * Windows that cross into another lane are left out (a knot-to-knot jump over
//!   [`MAX_KNOT_JUMP_M`], or no lane of the vehicle's heading within [`MAX_LANE_DISTANCE_M`]):
//!   lane changes come from z's actions, and a mode is what happens within a lane.
//! * Only moving windows (at least [`MOVING_MPS`] at the start) are clustered, and the decoder
//!   applies modes only to agents that fast: a parked car's "drift" is detection noise, and a
//!   slow agent given a fast car's drift would turn its box across the lane.
//! * The decoder follows a mode along the agent's own progress (time × its initial speed), so
//!   a car that stops stops drifting too.

use linfa::DatasetBase;
use linfa::traits::{Fit, Predict};
use linfa_clustering::KMeans;
use ndarray::Array2;
use rand_xoshiro::Xoshiro256Plus;
use rand_xoshiro::rand_core::SeedableRng;
use schemas::{LaneRow, SceneRow};

use super::FitError;
use crate::lane_index::LaneIndex;
use crate::regions::is_vehicle_lane;

/// Knots of a mode: the offset change at 0.5, 1.0, …, 4.0 s.
pub const KNOTS: usize = 8;
/// Steps between knots at 10 Hz.
pub const KNOT_STEPS: usize = 5;
pub const KNOT_S: f64 = 0.5;
/// Slowest start speed of a clustered window and of an agent given a mode, m/s.
pub const MOVING_MPS: f64 = 2.0;
/// Farthest a lane centerline may be for the vehicle to count as in that lane, m: half a
/// 3.5 m lane.
pub const MAX_LANE_DISTANCE_M: f64 = 1.75;
/// Largest offset change between knots within a lane, m (a change of lane jumps about 3.5 m).
pub const MAX_KNOT_JUMP_M: f64 = 1.0;

/// The offset change at each knot, m (left of travel positive).
pub type LateralResidual = [f64; KNOTS];

/// Fitted motion modes.
#[derive(Debug, Clone, PartialEq)]
pub struct MotionModes {
    pub residuals: Vec<LateralResidual>,
    /// Share of the windows nearest each mode.
    pub weights: Vec<f64>,
    /// Windows the modes were fitted on.
    pub samples: usize,
}

/// The signed offset of `p` from the nearest centerline segment whose direction is within 45°
/// of `heading` and within [`MAX_LANE_DISTANCE_M`].
fn lane_offset(index: &LaneIndex, p: [f64; 2], heading: f64) -> Option<f64> {
    index.within(p, MAX_LANE_DISTANCE_M).into_iter().find_map(|nearest| {
        let along = crate::geom::wrap_angle(heading - nearest.segment.heading()).abs();
        (along <= std::f64::consts::FRAC_PI_4).then(|| {
            let (a, b) = (nearest.segment.a, nearest.segment.b);
            let side = ((b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0])).signum();
            side * nearest.distance_m
        })
    })
}

/// The drift of one 4 s window: `pose_at(i)` gives the position and heading (map frame) at
/// knot `i` = 0 … 8. None when a knot is not in a lane of its heading or the window changes lane.
pub fn lane_drift(index: &LaneIndex, pose_at: impl Fn(usize) -> ([f64; 2], f64)) -> Option<LateralResidual> {
    let mut offsets = [0.0; KNOTS + 1];
    for (i, offset) in offsets.iter_mut().enumerate() {
        let (p, heading) = pose_at(i);
        *offset = lane_offset(index, p, heading)?;
    }
    if offsets.windows(2).any(|w| (w[1] - w[0]).abs() > MAX_KNOT_JUMP_M) {
        return None;
    }
    Some(std::array::from_fn(|i| offsets[i + 1] - offsets[0]))
}

/// Every moving in-lane 4 s window of the logged vehicles of 10 Hz scenes, starting every
/// `stride` steps.
pub fn lateral_residual_windows(
    scenes: &[SceneRow],
    lanes_by_map: &std::collections::BTreeMap<String, Vec<LaneRow>>,
    stride: usize,
) -> Vec<LateralResidual> {
    let span = KNOTS * KNOT_STEPS;
    let mut windows = Vec::new();
    for scene in scenes.iter().filter(|s| (s.dt_s - 0.1).abs() < 1e-6) {
        let Some(lanes) = lanes_by_map.get(&scene.map_id) else { continue };
        let index = LaneIndex::build(lanes, is_vehicle_lane);
        for track in scene.tracks.iter().filter(|t| matches!(t.object_type.as_str(), "VEHICLE" | "EGO")) {
            for start in (0..track.valid.len().saturating_sub(span)).step_by(stride.max(1)) {
                if !(start..=start + span).all(|k| track.valid[k])
                    || track.vx[start].hypot(track.vy[start]) < MOVING_MPS
                {
                    continue;
                }
                let pose_at = |i: usize| {
                    let k = start + i * KNOT_STEPS;
                    ([track.x[k], track.y[k]], track.heading[k])
                };
                windows.extend(lane_drift(&index, pose_at));
            }
        }
    }
    windows
}

/// K′ modes of the windows (k-means++, seeded).
pub fn fit_motion_modes(windows: &[LateralResidual], modes: usize, seed: u64) -> Result<MotionModes, FitError> {
    if modes == 0 || windows.len() < modes * 10 {
        return Err(FitError::TooFew { attribute: MotionModes::MODEL, samples: windows.len(), components: modes });
    }
    let observations =
        Array2::from_shape_vec((windows.len(), KNOTS), windows.iter().flatten().copied().collect()).expect("rows");
    let dataset = DatasetBase::from(observations);
    let model = KMeans::params_with_rng(modes, Xoshiro256Plus::seed_from_u64(seed))
        .max_n_iterations(300)
        .tolerance(1e-6)
        .n_runs(1)
        .fit(&dataset)
        .map_err(|e| FitError::Em { attribute: MotionModes::MODEL, message: e.to_string() })?;
    let mut counts = vec![0usize; modes];
    for &c in model.predict(dataset.records()).iter() {
        counts[c] += 1;
    }
    let centroids = model.centroids();
    Ok(MotionModes {
        residuals: (0..modes).map(|c| std::array::from_fn(|i| centroids[[c, i]])).collect(),
        weights: counts.iter().map(|&n| n as f64 / windows.len() as f64).collect(),
        samples: windows.len(),
    })
}

impl MotionModes {
    /// The `generator_fit` model name of a mode.
    pub const MODEL: &str = "motion_mode";

    fn dimensions() -> Vec<String> {
        (1..=KNOTS).map(|i| format!("lateral_residual_m_at_{:.1}s", i as f64 * KNOT_S)).collect()
    }

    /// The modes whose [`MotionModes::rows`] are `rows` (in mode order); `None` where they are
    /// not.
    pub fn from_rows(rows: &[&schemas::GeneratorFitRow]) -> Option<Self> {
        let dimensions = Self::dimensions();
        let first = rows.first()?;
        let consistent = rows.iter().enumerate().all(|(c, row)| {
            row.model == Self::MODEL
                && row.component as usize == c
                && row.dimensions == dimensions
                && row.covariance.is_empty()
                && row.samples == first.samples
        });
        let residuals = rows.iter().map(|r| r.mean.as_slice().try_into().ok()).collect::<Option<Vec<_>>>()?;
        consistent.then(|| Self {
            residuals,
            weights: rows.iter().map(|r| r.weight).collect(),
            samples: first.samples as usize,
        })
    }

    /// `generator_fit` rows: one per mode, its knots as the mean.
    pub fn rows(&self) -> Vec<schemas::GeneratorFitRow> {
        let dimensions = Self::dimensions();
        self.residuals
            .iter()
            .zip(&self.weights)
            .enumerate()
            .map(|(c, (residual, &weight))| schemas::GeneratorFitRow {
                model: Self::MODEL.into(),
                component: c as u32,
                weight,
                dimensions: dimensions.clone(),
                mean: residual.to_vec(),
                covariance: Vec::new(),
                samples: self.samples as u64,
            })
            .collect()
    }

    /// A mode by weight; `u` uniform in [0, 1).
    pub fn pick(&self, u: f64) -> &LateralResidual {
        let total: f64 = self.weights.iter().sum();
        let mut acc = 0.0;
        for (residual, w) in self.residuals.iter().zip(&self.weights) {
            acc += w / total;
            if u < acc {
                return residual;
            }
        }
        self.residuals.last().expect("at least one mode")
    }
}

/// The residual at progress `tau_s` (seconds at the initial speed) by linear interpolation
/// between knots, 0 at 0 s, and continued at the last knots' slope beyond 4 s.
pub fn residual_at(residual: &LateralResidual, tau_s: f64) -> f64 {
    let knot = |i: usize| if i == 0 { 0.0 } else { residual[i - 1] };
    let position = (tau_s / KNOT_S).max(0.0);
    let i = (position.floor() as usize).min(KNOTS - 1);
    let fraction = position - i as f64;
    knot(i) + (knot(i + 1) - knot(i)) * fraction
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn residuals_interpolate_and_continue() {
        let residual: LateralResidual = std::array::from_fn(|i| 0.1 * (i + 1) as f64);
        assert_eq!(residual_at(&residual, 0.0), 0.0);
        assert!((residual_at(&residual, 0.25) - 0.05).abs() < 1e-12);
        assert!((residual_at(&residual, 4.0) - 0.8).abs() < 1e-12);
        assert!((residual_at(&residual, 4.5) - 0.9).abs() < 1e-12);
    }

    #[test]
    fn modes_separate_drifts_and_weigh_them() {
        // 300 windows drifting left 0.4 m over 4 s, 100 drifting right 0.6 m, with jitter.
        let windows: Vec<LateralResidual> = (0..400)
            .map(|n| {
                let jitter = ((n * 37) % 11) as f64 * 0.002;
                let end = if n % 4 == 3 { -0.6 } else { 0.4 };
                std::array::from_fn(|i| end * (i + 1) as f64 / KNOTS as f64 + jitter)
            })
            .collect();
        let modes = fit_motion_modes(&windows, 2, 3).unwrap();
        let (left, right) = if modes.residuals[0][7] > 0.0 { (0, 1) } else { (1, 0) };
        assert!((modes.residuals[left][7] - 0.41).abs() < 0.02 && (modes.residuals[right][7] + 0.59).abs() < 0.02);
        assert!((modes.weights[left] - 0.75).abs() < 1e-12 && (modes.weights[right] - 0.25).abs() < 1e-12);
        assert!(std::ptr::eq(modes.pick(0.1), &modes.residuals[0]));
        assert_eq!(modes.rows().len(), 2);
        assert!(matches!(fit_motion_modes(&windows[..5], 2, 3), Err(FitError::TooFew { .. })));
    }
}
