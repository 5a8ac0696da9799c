//! Attribute draws from the mixtures `fit` learns on the real logs (LCTGen's K = 5 GMMs).
//!
//! The decoder draws each background agent's across-lane offset, its size and its speed within
//! the speed bin z gives, and the striker's size, from these mixtures. Decisions:
//! * The lateral offset is clamped to ±[`MAX_LATERAL_OFFSET_M`]: the logs include vehicles
//!   mid-lane-change, and an agent whose actions hold no lane change keeps its box inside its
//!   lane (a 1.9 m car in a 3.5 m lane has 0.8 m to either side).
//! * The heading offset of `lane_offset` is not applied: a decoded agent's heading follows the
//!   path it drives, and a constant offset would point its box away from its motion.
//! * The speed is drawn from the speed mixture restricted to the bin by rejection (16 tries),
//!   then uniformly within the bin, so z's speed bin always holds.
//! * Sizes are clamped to [2.5, 20] × [1.2, 3.0] m.

use crate::fit::Mixture;

/// The largest across-lane offset a background agent is drawn with, metres.
pub const MAX_LATERAL_OFFSET_M: f64 = 0.8;

/// The three attribute mixtures a decoder draws from.
#[derive(Debug, Clone, PartialEq)]
pub struct AttributeModel {
    pub lane_offset: Mixture,
    pub size: Mixture,
    pub speed: Mixture,
}

impl AttributeModel {
    /// From `fit::fit_attributes`' output; `None` unless it holds all three mixtures with 1- or
    /// 2-dimensional components.
    pub fn from_mixtures(mixtures: &[Mixture]) -> Option<Self> {
        let find = |name: &str| {
            mixtures
                .iter()
                .find(|m| m.attribute == name && (1..=2).contains(&m.dimensions.len()) && !m.weights.is_empty())
                .cloned()
        };
        Some(Self { lane_offset: find("lane_offset")?, size: find("size")?, speed: find("speed")? })
    }
}

/// A draw from a mixture: a component by weight, then its Gaussian through the Cholesky factor
/// of its covariance. `unit` yields uniform numbers in [0, 1).
pub fn sample(mixture: &Mixture, unit: &mut dyn FnMut() -> f64) -> Vec<f64> {
    let u = unit();
    let total: f64 = mixture.weights.iter().sum();
    let mut acc = 0.0;
    let mut component = mixture.weights.len() - 1;
    for (c, w) in mixture.weights.iter().enumerate() {
        acc += w / total;
        if u < acc {
            component = c;
            break;
        }
    }
    let mean = &mixture.means[component];
    let cov = &mixture.covariances[component];
    let mut normal = || {
        // Box–Muller; 1 − u keeps the logarithm finite.
        let (u1, u2) = (1.0 - unit(), unit());
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    };
    match mean.len() {
        1 => vec![mean[0] + cov[0].max(0.0).sqrt() * normal()],
        _ => {
            let l11 = cov[0].max(1e-12).sqrt();
            let l21 = cov[2] / l11;
            let l22 = (cov[3] - l21 * l21).max(0.0).sqrt();
            let (z1, z2) = (normal(), normal());
            vec![mean[0] + l11 * z1, mean[1] + l21 * z1 + l22 * z2]
        }
    }
}

impl AttributeModel {
    pub fn lateral_offset_m(&self, unit: &mut dyn FnMut() -> f64) -> f64 {
        sample(&self.lane_offset, unit)[0].clamp(-MAX_LATERAL_OFFSET_M, MAX_LATERAL_OFFSET_M)
    }

    pub fn size_m(&self, unit: &mut dyn FnMut() -> f64) -> (f64, f64) {
        let s = sample(&self.size, unit);
        (s[0].clamp(2.5, 20.0), s[1].clamp(1.2, 3.0))
    }

    /// A speed in `[lo, hi)`.
    pub fn speed_within(&self, lo: f64, hi: f64, unit: &mut dyn FnMut() -> f64) -> f64 {
        for _ in 0..16 {
            let v = sample(&self.speed, unit)[0];
            if v >= lo && v < hi {
                return v;
            }
        }
        lo + (hi - lo) * unit()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn mixture(attribute: &'static str, means: Vec<Vec<f64>>, covariances: Vec<Vec<f64>>) -> Mixture {
        let d = means[0].len();
        Mixture {
            attribute,
            dimensions: vec!["x"; d],
            weights: vec![1.0 / means.len() as f64; means.len()],
            means,
            covariances,
            samples: 1000,
        }
    }

    #[test]
    fn draws_follow_the_mixture() {
        let m = mixture("size", vec![vec![4.5, 1.9], vec![10.0, 2.5]], vec![vec![0.04, 0.01, 0.01, 0.01]; 2]);
        let mut state = 1u64;
        let mut unit = move || {
            state = crate::prompts::splitmix(state, 17);
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        let draws: Vec<Vec<f64>> = (0..4000).map(|_| sample(&m, &mut unit)).collect();
        let short: Vec<&Vec<f64>> = draws.iter().filter(|d| d[0] < 7.0).collect();
        let share = short.len() as f64 / draws.len() as f64;
        assert!((share - 0.5).abs() < 0.03, "{share}");
        let mean_length = short.iter().map(|d| d[0]).sum::<f64>() / short.len() as f64;
        let var_length = short.iter().map(|d| (d[0] - mean_length).powi(2)).sum::<f64>() / short.len() as f64;
        assert!((mean_length - 4.5).abs() < 0.02 && (var_length - 0.04).abs() < 0.006, "{mean_length} {var_length}");
        let covariance = short.iter().map(|d| (d[0] - mean_length) * (d[1] - 1.9)).sum::<f64>() / short.len() as f64;
        assert!((covariance - 0.01).abs() < 0.003, "{covariance}");
    }

    #[test]
    fn speeds_stay_in_their_bin() {
        let model = AttributeModel {
            lane_offset: mixture("lane_offset", vec![vec![0.0, 0.0]], vec![vec![0.25, 0.0, 0.0, 0.01]]),
            size: mixture("size", vec![vec![4.5, 1.9]], vec![vec![0.04, 0.0, 0.0, 0.01]]),
            speed: mixture("speed", vec![vec![12.0]], vec![vec![4.0]]),
        };
        let mut n = 0u64;
        let mut unit = move || {
            n += 1;
            (crate::prompts::splitmix(9, n) >> 11) as f64 / (1u64 << 53) as f64
        };
        for (lo, hi) in [(0.0, 2.5), (10.0, 12.5), (40.0, 42.5)] {
            for _ in 0..200 {
                let v = model.speed_within(lo, hi, &mut unit);
                assert!(v >= lo && v < hi);
            }
        }
        for _ in 0..200 {
            assert!(model.lateral_offset_m(&mut unit).abs() <= MAX_LATERAL_OFFSET_M);
        }
    }
}
