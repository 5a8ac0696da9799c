//! Seeds and uncertainty: mean ± standard deviation over seeds, and a paired bootstrap interval
//! of the difference between two planners on the same scenes.
//!
//! Written here rather than taken from a crate: a percentile bootstrap of a mean is a dozen
//! lines, and the statistics crates on crates.io bring a linear-algebra stack for it.

use std::collections::BTreeMap;

use rand_xoshiro::Xoshiro256PlusPlus;
use rand_xoshiro::rand_core::{RngCore, SeedableRng};

use super::{Scored, planner_of};

/// A mean over seeds and the sample standard deviation (0 for one seed).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MeanSd {
    pub mean: f64,
    pub sd: f64,
}

impl MeanSd {
    pub fn of(values: &[f64]) -> Self {
        let n = values.len().max(1) as f64;
        let mean = values.iter().sum::<f64>() / n;
        let sd = if values.len() > 1 {
            (values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt()
        } else {
            0.0
        };
        Self { mean, sd }
    }

    /// `0.737` for one seed, `0.737 ± 0.012` for several.
    pub fn show(&self, seeds: usize) -> String {
        if seeds > 1 { format!("{:.3} ± {:.3}", self.mean, self.sd) } else { format!("{:.3}", self.mean) }
    }
}

/// Candidate − baseline in the paper's total on the scenes both were evaluated on.
#[derive(Debug, Clone, PartialEq)]
pub struct Comparison {
    pub candidate: String,
    pub baseline: String,
    pub scenes: usize,
    pub difference: f64,
    /// The bootstrap's 2.5 % and 97.5 % quantiles.
    pub low: f64,
    pub high: f64,
    /// Candidate mean / baseline mean.
    pub ratio: f64,
}

/// Resamples of the paired bootstrap.
pub const RESAMPLES: usize = 10_000;

/// Compares two planners (seedless names) on `rows` (one test dataset): per scene, each
/// planner's paper total averaged over its seeds; the mean difference and its percentile
/// bootstrap interval over scenes (seeded, so a report is reproducible). `None` when they share
/// no scene.
pub fn compare<'a>(rows: impl Iterator<Item = &'a Scored<'a>>, candidate: &str, baseline: &str) -> Option<Comparison> {
    let mut totals: BTreeMap<&str, [(f64, usize); 2]> = BTreeMap::new();
    for s in rows {
        let side = match planner_of(&s.row.planner) {
            p if p == candidate => 0,
            p if p == baseline => 1,
            _ => continue,
        };
        let entry = &mut totals.entry(s.row.scenario_id.as_str()).or_default()[side];
        entry.0 += s.paper;
        entry.1 += 1;
    }
    let pairs: Vec<(f64, f64)> = totals
        .values()
        .filter(|[c, b]| c.1 > 0 && b.1 > 0)
        .map(|[c, b]| (c.0 / c.1 as f64, b.0 / b.1 as f64))
        .collect();
    if pairs.is_empty() {
        return None;
    }
    let n = pairs.len();
    let differences: Vec<f64> = pairs.iter().map(|(c, b)| c - b).collect();
    let mean = |values: &[f64]| values.iter().sum::<f64>() / values.len() as f64;
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(0xb007_5742);
    let mut resampled: Vec<f64> = (0..RESAMPLES)
        .map(|_| (0..n).map(|_| differences[(rng.next_u64() % n as u64) as usize]).sum::<f64>() / n as f64)
        .collect();
    resampled.sort_by(f64::total_cmp);
    let quantile = |q: f64| resampled[((q * (RESAMPLES - 1) as f64).round() as usize).min(RESAMPLES - 1)];
    let (candidate_mean, baseline_mean) =
        (pairs.iter().map(|p| p.0).sum::<f64>() / n as f64, pairs.iter().map(|p| p.1).sum::<f64>() / n as f64);
    Some(Comparison {
        candidate: candidate.to_string(),
        baseline: baseline.to_string(),
        scenes: n,
        difference: mean(&differences),
        low: quantile(0.025),
        high: quantile(0.975),
        ratio: if baseline_mean > 0.0 { candidate_mean / baseline_mean } else { f64::INFINITY },
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mean_and_sample_deviation() {
        let m = MeanSd::of(&[0.5, 0.7, 0.9]);
        assert!((m.mean - 0.7).abs() < 1e-12 && (m.sd - 0.2).abs() < 1e-12);
        assert_eq!(MeanSd::of(&[0.4]).sd, 0.0);
        assert_eq!(m.show(3), "0.700 ± 0.200");
        assert_eq!(m.show(1), "0.700");
    }
}
