//! Planning vocabularies the paper's way: 4 s windows of real vehicle trajectories (40 poses at
//! 10 Hz in the rear-axle frame of the window's first pose), clustered with k-means.
//!
//! k-means is linfa-clustering's (k-means++ initialisation, seeded Xoshiro256+); a window is
//! clustered as the 80 numbers of its positions, so the centroid distance is the L2 norm over
//! all positions, and a centroid's heading is the mean heading of its members (unwrapped
//! around 0, which is where every window starts). Coverage is measured as the mean
//! displacement (ADE over the 40 positions) of a window to its nearest vocabulary entry.

use linfa::DatasetBase;
use linfa::traits::Fit;
use linfa_clustering::KMeans;
use ndarray::Array2;
use rand_xoshiro::Xoshiro256Plus;
use rand_xoshiro::rand_core::SeedableRng;
use schemas::{SceneRow, TrackRow};

use crate::geom::wrap_angle;

/// Poses of a window (and of a vocabulary entry).
pub const POSES: usize = 40;
/// Rear axle to box centre of the Pacifica, the ego every window is placed as (metres).
const REAR_AXLE_TO_CENTRE_M: f64 = 1.461;

pub type Window = [[f64; 3]; POSES];

/// The track's rear-axle poses at `step + 1 …= step + 40` in the frame of its rear axle at
/// `step`; none when a step is unobserved.
pub fn track_window(track: &TrackRow, step: usize) -> Option<Window> {
    if !(step..=step + POSES).all(|k| track.valid.get(k).copied().unwrap_or(false)) {
        return None;
    }
    let rear_axle = |k: usize| {
        let h = track.heading[k];
        [track.x[k] - REAR_AXLE_TO_CENTRE_M * h.cos(), track.y[k] - REAR_AXLE_TO_CENTRE_M * h.sin(), h]
    };
    let origin = rear_axle(step);
    let (sin, cos) = origin[2].sin_cos();
    Some(std::array::from_fn(|i| {
        let p = rear_axle(step + 1 + i);
        let (dx, dy) = (p[0] - origin[0], p[1] - origin[1]);
        [cos * dx + sin * dy, -sin * dx + cos * dy, wrap_angle(p[2] - origin[2])]
    }))
}

/// A window with where it came from.
#[derive(Debug, Clone)]
pub struct SourcedWindow {
    pub scene_id: String,
    pub track_id: String,
    pub step: usize,
    pub window: Window,
}

/// Every window of every vehicle of the 10 Hz logs, starting every `stride` steps.
pub fn real_windows(scenes: &[SceneRow], stride: usize) -> Vec<SourcedWindow> {
    let mut out = Vec::new();
    for scene in scenes.iter().filter(|s| (s.dt_s - 0.1).abs() < 1e-6) {
        for track in scene.tracks.iter().filter(|t| matches!(t.object_type.as_str(), "VEHICLE" | "EGO")) {
            for step in (0..(scene.num_steps as usize).saturating_sub(POSES)).step_by(stride.max(1)) {
                if let Some(window) = track_window(track, step) {
                    out.push(SourcedWindow {
                        scene_id: scene.scene_id.clone(),
                        track_id: track.track_id.clone(),
                        step,
                        window,
                    });
                }
            }
        }
    }
    out
}

/// Mean distance between the positions of two windows (ADE), metres.
pub fn displacement(a: &Window, b: &Window) -> f64 {
    a.iter().zip(b).map(|(p, q)| (p[0] - q[0]).hypot(p[1] - q[1])).sum::<f64>() / POSES as f64
}

#[derive(Debug, thiserror::Error)]
pub enum VocabError {
    #[error("k = {k}, but there are only {windows} windows to cluster; lower k or add logs")]
    TooFew { k: usize, windows: usize },
    #[error("k-means: {0}")]
    KMeans(String),
}

/// k centroids of the windows' positions, each with its members' mean heading profile.
pub fn kmeans(windows: &[Window], k: usize, seed: u64, max_iterations: u64) -> Result<Vec<Window>, VocabError> {
    if k == 0 || windows.len() < k {
        return Err(VocabError::TooFew { k, windows: windows.len() });
    }
    let flat: Vec<f64> = windows.iter().flat_map(|w| w.iter().flat_map(|p| [p[0], p[1]])).collect();
    let observations = Array2::from_shape_vec((windows.len(), 2 * POSES), flat).expect("rows of 80");
    let model = KMeans::params_with_rng(k, Xoshiro256Plus::seed_from_u64(seed))
        .max_n_iterations(max_iterations)
        .tolerance(1e-4)
        .n_runs(1)
        .fit(&DatasetBase::from(observations))
        .map_err(|e| VocabError::KMeans(e.to_string()))?;
    let centroids = model.centroids();
    let positions: Vec<Window> =
        (0..k).map(|c| std::array::from_fn(|i| [centroids[[c, 2 * i]], centroids[[c, 2 * i + 1]], 0.0])).collect();
    // Headings: the mean over the members nearest each centroid (positions only decide).
    let mut sums = vec![[0.0; POSES]; k];
    let mut counts = vec![0usize; k];
    for window in windows {
        let c = nearest(&positions, window).0;
        counts[c] += 1;
        for (sum, pose) in sums[c].iter_mut().zip(window) {
            *sum += pose[2];
        }
    }
    Ok(positions
        .into_iter()
        .enumerate()
        .map(|(c, mut centroid)| {
            for (i, pose) in centroid.iter_mut().enumerate() {
                pose[2] = if counts[c] > 0 { sums[c][i] / counts[c] as f64 } else { 0.0 };
            }
            centroid
        })
        .collect())
}

/// Index of and displacement to the nearest vocabulary entry.
pub fn nearest(vocabulary: &[Window], window: &Window) -> (usize, f64) {
    vocabulary
        .iter()
        .enumerate()
        .map(|(i, v)| (i, displacement(v, window)))
        .fold((0, f64::INFINITY), |best, (i, d)| if d < best.1 { (i, d) } else { best })
}

/// Mean and 95th percentile of each window's displacement to its nearest vocabulary entry.
pub fn coverage(vocabulary: &[Window], windows: &[Window]) -> (f64, f64) {
    use rayon::prelude::*;
    let mut distances: Vec<f64> = windows.par_iter().map(|w| nearest(vocabulary, w).1).collect();
    if distances.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    distances.sort_by(f64::total_cmp);
    let mean = distances.iter().sum::<f64>() / distances.len() as f64;
    let p95 = distances[((distances.len() as f64 * 0.95).ceil() as usize).clamp(1, distances.len()) - 1];
    (mean, p95)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn straight(speed: f64, lateral: f64) -> Window {
        std::array::from_fn(|i| {
            let t = (i + 1) as f64 * 0.1;
            [speed * t, lateral * t * t, 0.0]
        })
    }

    #[test]
    fn kmeans_finds_the_clusters_and_coverage_measures_them() {
        let mut windows = Vec::new();
        for j in 0..30 {
            let jitter = j as f64 * 0.01;
            windows.push(straight(5.0 + jitter, 0.0));
            windows.push(straight(15.0 + jitter, 0.5));
        }
        let vocabulary = kmeans(&windows, 2, 3, 100).unwrap();
        let mut speeds: Vec<f64> = vocabulary.iter().map(|v| v[POSES - 1][0] / 4.0).collect();
        speeds.sort_by(f64::total_cmp);
        assert!((speeds[0] - 5.145).abs() < 0.01 && (speeds[1] - 15.145).abs() < 0.01, "{speeds:?}");
        let (mean, p95) = coverage(&vocabulary, &windows);
        assert!(mean < 0.2 && p95 < 0.4, "{mean} {p95}");
        // A one-entry vocabulary covers the two clusters far worse.
        let (coarse, _) = coverage(&vocabulary[..1], &windows);
        assert!(coarse > 5.0, "{coarse}");
        assert!(matches!(kmeans(&windows[..1], 2, 3, 10), Err(VocabError::TooFew { .. })));
    }

    #[test]
    fn a_window_starts_at_the_rear_axle_heading_zero() {
        let n = 50;
        let track = TrackRow {
            track_id: "t".into(),
            object_type: "VEHICLE".into(),
            source_category: "car".into(),
            length_m: 4.5,
            width_m: 1.9,
            height_m: 1.5,
            x: (0..n).map(|k| 100.0 + k as f64).collect(),
            y: vec![7.0; n],
            heading: vec![std::f64::consts::FRAC_PI_2; n],
            vx: vec![10.0; n],
            vy: vec![0.0; n],
            valid: vec![true; n],
        };
        let window = track_window(&track, 3).unwrap();
        // Moving +x while heading +y: the motion is to the ego's right.
        assert!((window[0][0]).abs() < 1e-9 && (window[0][1] + 1.0).abs() < 1e-9, "{:?}", window[0]);
        assert!(track_window(&track, 20).is_none(), "needs 40 future steps");
    }
}
