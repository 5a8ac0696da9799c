//! The `fit` step: LCTGen's generator draws each agent's attributes from K = 5 Gaussian mixtures
//! and its motion from K′ = 12 modes (`docs/spec/lctgen.md` §1). Here both are fitted on the real
//! logs: mixtures (linfa-clustering's EM, seeded) over every logged vehicle relative to its
//! nearest lane segment, and motion modes ([`motion`]: k-means over 4 s windows of how the same
//! vehicles drift across their lane).
//!
//! Attributes, one mixture each:
//! * `lane_offset`: (signed lateral offset from the lane centerline m, heading offset rad), of
//!   the vehicles within half a lane (1.75 m) of the centerline;
//! * `size`: (length m, width m);
//! * `speed`: speed m/s.
//!
//! The lane decoder draws from the mixtures ([`crate::decode::attributes`]) and gives moving
//! background agents the lateral residual of a drawn motion mode.

pub mod motion;

use linfa::DatasetBase;
use linfa::traits::Fit;
use linfa_clustering::GaussianMixtureModel;
use ndarray::Array2;
use rand_xoshiro::Xoshiro256Plus;
use rand_xoshiro::rand_core::SeedableRng;
use rayon::prelude::*;
use schemas::{LaneRow, SceneRow};

use crate::geom::wrap_angle;
use crate::lane_index::LaneIndex;
use crate::regions::is_vehicle_lane;

/// LCTGen's mixture components and motion modes.
pub const ATTRIBUTE_COMPONENTS: usize = 5;
pub const MOTION_MODES: usize = 12;

/// One fitted mixture.
#[derive(Debug, Clone, PartialEq)]
pub struct Mixture {
    pub attribute: &'static str,
    /// Names of the dimensions, in order.
    pub dimensions: Vec<&'static str>,
    pub weights: Vec<f64>,
    /// `weights.len()` means of `dimensions.len()` values.
    pub means: Vec<Vec<f64>>,
    /// Row-major covariance matrices, `dimensions.len()²` values each.
    pub covariances: Vec<Vec<f64>>,
    /// Samples the mixture was fitted on.
    pub samples: usize,
}

/// Per logged vehicle, every `stride` steps: (lateral offset, heading offset, length, width,
/// speed), where a vehicle lane lies within 5 m and the heading is within 45° of it.
pub fn attribute_samples(
    scenes: &[SceneRow],
    lanes_by_map: &std::collections::BTreeMap<String, Vec<LaneRow>>,
    stride: usize,
) -> Vec<[f64; 5]> {
    let mut samples = Vec::new();
    for scene in scenes {
        let Some(lanes) = lanes_by_map.get(&scene.map_id) else { continue };
        let index = LaneIndex::build(lanes, is_vehicle_lane);
        for track in scene.tracks.iter().filter(|t| matches!(t.object_type.as_str(), "VEHICLE" | "EGO")) {
            for k in (0..track.valid.len()).step_by(stride.max(1)).filter(|&k| track.valid[k]) {
                let p = [track.x[k], track.y[k]];
                let Some(nearest) = index.nearest(p) else { continue };
                let heading_offset = wrap_angle(track.heading[k] - nearest.segment.heading());
                if nearest.distance_m > 5.0 || heading_offset.abs() > std::f64::consts::FRAC_PI_4 {
                    continue;
                }
                let (a, b) = (nearest.segment.a, nearest.segment.b);
                let side = ((b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0])).signum();
                let speed = track.vx[k].hypot(track.vy[k]);
                samples.push([side * nearest.distance_m, heading_offset, track.length_m, track.width_m, speed]);
            }
        }
    }
    samples
}

#[derive(Debug, thiserror::Error)]
pub enum FitError {
    #[error("{attribute}: {samples} samples for {components} components; add logs")]
    TooFew { attribute: &'static str, samples: usize, components: usize },
    #[error("{attribute}: {message}")]
    Em { attribute: &'static str, message: String },
}

fn fit_mixture(
    attribute: &'static str,
    dimensions: Vec<&'static str>,
    rows: &[Vec<f64>],
    components: usize,
    seed: u64,
) -> Result<Mixture, FitError> {
    let d = dimensions.len();
    if rows.len() < components * 10 {
        return Err(FitError::TooFew { attribute, samples: rows.len(), components });
    }
    let data = Array2::from_shape_vec((rows.len(), d), rows.iter().flatten().copied().collect()).expect("rows of d");
    let model = GaussianMixtureModel::params_with_rng(components, Xoshiro256Plus::seed_from_u64(seed))
        .n_runs(1)
        .tolerance(1e-4)
        .max_n_iterations(300)
        // A floor on the variances keeps a component on a repeated value (a common car size)
        // from collapsing.
        .reg_covariance(1e-4)
        .fit(&DatasetBase::from(data))
        .map_err(|e| FitError::Em { attribute, message: e.to_string() })?;
    let covariances = model.covariances();
    Ok(Mixture {
        attribute,
        dimensions,
        weights: model.weights().to_vec(),
        means: model.means().rows().into_iter().map(|r| r.to_vec()).collect(),
        covariances: (0..components)
            .map(|c| (0..d).flat_map(|i| (0..d).map(move |j| (i, j))).map(|(i, j)| covariances[[c, i, j]]).collect())
            .collect(),
        samples: rows.len(),
    })
}

/// The three attribute mixtures of [`attribute_samples`].
pub fn fit_attributes(samples: &[[f64; 5]], components: usize, seed: u64) -> Result<Vec<Mixture>, FitError> {
    let pick =
        |idx: &[usize]| -> Vec<Vec<f64>> { samples.iter().map(|s| idx.iter().map(|&i| s[i]).collect()).collect() };
    // A decoded agent is placed in a lane, so its offset is fitted on the vehicles within their
    // lane (half a lane of the centerline): the rest are parked at the kerb or in the next lane.
    let in_lane: Vec<Vec<f64>> =
        pick(&[0, 1]).into_iter().filter(|row| row[0].abs() <= motion::MAX_LANE_DISTANCE_M).collect();
    // Three independent seeded fits, so fitting them on three threads gives the same mixtures.
    let jobs = [
        (ATTRIBUTES[0], vec![DIMENSIONS[0], DIMENSIONS[1]], in_lane),
        (ATTRIBUTES[1], vec![DIMENSIONS[2], DIMENSIONS[3]], pick(&[2, 3])),
        (ATTRIBUTES[2], vec![DIMENSIONS[4]], pick(&[4])),
    ];
    jobs.into_par_iter()
        .map(|(attribute, dimensions, rows)| fit_mixture(attribute, dimensions, &rows, components, seed))
        .collect()
}

/// The attributes [`fit_attributes`] fits a mixture of, in its order, with their dimensions.
pub const ATTRIBUTES: [&str; 3] = ["lane_offset", "size", "speed"];
const DIMENSIONS: [&str; 5] = ["lateral_offset_m", "heading_offset_rad", "length_m", "width_m", "speed_mps"];

impl Mixture {
    /// The mixture whose [`mixture_rows`] are `components` (every row of one attribute, in
    /// component order); `None` where they are not one.
    pub fn from_rows(attribute: &str, components: &[&schemas::GeneratorFitRow]) -> Option<Self> {
        let attribute = *ATTRIBUTES.iter().find(|a| **a == attribute)?;
        let first = components.first()?;
        let dimensions: Vec<&'static str> = first
            .dimensions
            .iter()
            .map(|d| DIMENSIONS.iter().find(|known| *known == d).copied())
            .collect::<Option<_>>()?;
        let d = dimensions.len();
        let consistent = components.iter().enumerate().all(|(c, row)| {
            row.component as usize == c
                && row.dimensions == first.dimensions
                && row.mean.len() == d
                && row.covariance.len() == d * d
                && row.samples == first.samples
        });
        consistent.then(|| Self {
            attribute,
            dimensions,
            weights: components.iter().map(|r| r.weight).collect(),
            means: components.iter().map(|r| r.mean.clone()).collect(),
            covariances: components.iter().map(|r| r.covariance.clone()).collect(),
            samples: first.samples as usize,
        })
    }
}

/// `generator_fit` rows of mixtures: one per component.
pub fn mixture_rows<'a>(mixtures: impl IntoIterator<Item = &'a Mixture>) -> Vec<schemas::GeneratorFitRow> {
    mixtures
        .into_iter()
        .flat_map(|mixture| {
            (0..mixture.weights.len()).map(move |c| schemas::GeneratorFitRow {
                model: mixture.attribute.to_string(),
                component: c as u32,
                weight: mixture.weights[c],
                dimensions: mixture.dimensions.iter().map(|s| s.to_string()).collect(),
                mean: mixture.means[c].clone(),
                covariance: mixture.covariances[c].clone(),
                samples: mixture.samples as u64,
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mixtures_recover_two_clusters() {
        // Cars and trucks: two sizes with a little spread, speeds around 5 and 15 m/s.
        let samples: Vec<[f64; 5]> = (0..400)
            .map(|i| {
                let jitter = ((i * 37) % 100) as f64 / 100.0 - 0.5;
                if i % 2 == 0 {
                    [0.1 * jitter, 0.01 * jitter, 4.5 + 0.2 * jitter, 1.9 + 0.05 * jitter, 5.0 + jitter]
                } else {
                    [-0.1 * jitter, -0.01 * jitter, 10.0 + 0.5 * jitter, 2.5 + 0.05 * jitter, 15.0 + jitter]
                }
            })
            .collect();
        let mixtures = fit_attributes(&samples, 2, 1).unwrap();
        let size = &mixtures[1];
        let mut lengths: Vec<f64> = size.means.iter().map(|m| m[0]).collect();
        lengths.sort_by(f64::total_cmp);
        assert!((lengths[0] - 4.5).abs() < 0.1 && (lengths[1] - 10.0).abs() < 0.2, "{lengths:?}");
        assert!((size.weights.iter().sum::<f64>() - 1.0).abs() < 1e-9);
        assert_eq!(size.covariances[0].len(), 4);
        assert!(matches!(fit_attributes(&samples[..5], 2, 1), Err(FitError::TooFew { .. })));
    }
}
