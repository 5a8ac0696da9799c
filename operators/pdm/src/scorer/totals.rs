//! The totals of a batch from its stored sub-scores: NAVSIM v1's multiplicative and weighted
//! aggregation and v2's EPDMS, in NAVSIM's order of operations (what `rescore` and the
//! `pdm_totals` SQL macro re-derive bit for bit).

use super::ScorerConfig;

/// The per-proposal sub-scores a batch's totals are derived from, proposal order.
pub struct SubScores<'a> {
    pub no_at_fault_collisions: &'a [f64],
    pub drivable_area_compliance: &'a [f64],
    /// DDC as the configuration defines it.
    pub driving_direction_compliance: &'a [f64],
    pub time_to_collision_within_bound: &'a [f64],
    pub comfort: &'a [f64],
    pub progress_raw_m: &'a [f64],
    /// v2's sub-scores, which an extended configuration's totals need.
    pub extended: Option<ExtendedSubScores<'a>>,
}

/// v2's sub-scores of a batch, proposal order.
#[derive(Clone, Copy)]
pub struct ExtendedSubScores<'a> {
    pub traffic_light_compliance: &'a [f64],
    pub lane_keeping: &'a [f64],
    pub history_comfort: &'a [f64],
    /// NaN where a row has no previous frame: EC's weight drops out of that row's total.
    pub two_frame_extended_comfort: &'a [f64],
}

/// The multiplicative product, EP and PDM score of a batch.
#[derive(Debug, Clone, PartialEq)]
pub struct Totals {
    pub multiplicative: Vec<f64>,
    pub ego_progress: Vec<f64>,
    pub score: Vec<f64>,
}

/// The batch totals from stored sub-scores: what [`super::aggregate`] computes after DDC, in the same
/// order of operations, so that totals re-derived under another formula (weights, DDC
/// multiplicative or not, the EP threshold) equal a fresh scoring's to the last bit.
pub fn totals(s: &SubScores, config: &ScorerConfig) -> Totals {
    if config.extended {
        return extended_totals(s, config);
    }
    let n = s.no_at_fault_collisions.len();
    let multiplicative: Vec<f64> = (0..n)
        .map(|i| {
            let base = s.no_at_fault_collisions[i] * s.drivable_area_compliance[i];
            if config.ddc_multiplicative { base * s.driving_direction_compliance[i] } else { base }
        })
        .collect();
    let raw: Vec<f64> = (0..n).map(|i| s.progress_raw_m[i] * multiplicative[i]).collect();
    let max_raw = raw.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let ego_progress: Vec<f64> = if max_raw > config.progress_distance_threshold {
        raw.iter().map(|r| r / max_raw).collect()
    } else {
        multiplicative.iter().map(|m| if *m == 0.0 { 0.0 } else { 1.0 }).collect()
    };
    let (weighted_ddc, ddc_weight) =
        if config.ddc_multiplicative { (false, 0.0) } else { (true, config.driving_direction_weight) };
    let weight_sum = config.progress_weight + config.ttc_weight + config.comfortable_weight + ddc_weight;
    let score = (0..n)
        .map(|i| {
            let mut weighted = config.progress_weight * ego_progress[i]
                + config.ttc_weight * s.time_to_collision_within_bound[i]
                + config.comfortable_weight * s.comfort[i];
            if weighted_ddc {
                weighted += ddc_weight * s.driving_direction_compliance[i];
            }
            multiplicative[i] * (weighted / weight_sum)
        })
        .collect();
    Totals { multiplicative, ego_progress, score }
}

/// v2's totals, in navsim's order of operations: the product NC·DAC·TLC·DDC (`MultiMetricIndex`
/// order), EP = clip(raw / max(raw · product), 0, 1) (1 for all when that maximum is at most the
/// threshold), and the weighted sum 5·EP + 5·TTC + 2·LK + 2·HC (+ 2·EC) added left to right, as
/// `compute_final_scores` does per row, over the weights of the metrics present.
fn extended_totals(s: &SubScores, config: &ScorerConfig) -> Totals {
    let n = s.no_at_fault_collisions.len();
    let v2 = s.extended.expect("an extended configuration's totals need v2's sub-scores");
    let multiplicative: Vec<f64> = (0..n)
        .map(|i| {
            s.no_at_fault_collisions[i]
                * s.drivable_area_compliance[i]
                * v2.traffic_light_compliance[i]
                * s.driving_direction_compliance[i]
        })
        .collect();
    let masked_max = (0..n).map(|i| s.progress_raw_m[i] * multiplicative[i]).fold(f64::NEG_INFINITY, f64::max);
    let ego_progress: Vec<f64> = if masked_max > config.progress_distance_threshold {
        s.progress_raw_m.iter().map(|r| (r / masked_max).clamp(0.0, 1.0)).collect()
    } else {
        vec![1.0; n]
    };
    let score = (0..n)
        .map(|i| {
            let ec = Some(v2.two_frame_extended_comfort[i]).filter(|ec| !ec.is_nan());
            let (ttc, lk, hc) = (s.time_to_collision_within_bound[i], v2.lane_keeping[i], v2.history_comfort[i]);
            multiplicative[i] * epdms_weighted(config, ego_progress[i], ttc, lk, hc, ec)
        })
        .collect();
    Totals { multiplicative, ego_progress, score }
}

/// v2's weighted average: 5·EP + 5·TTC + 2·LK + 2·HC (+ 2·EC) added left to right, as navsim's
/// `compute_final_scores` does per row, over the weights of the metrics present (EC `None`: its
/// weight drops out).
pub fn epdms_weighted(config: &ScorerConfig, ep: f64, ttc: f64, lk: f64, hc: f64, ec: Option<f64>) -> f64 {
    let mut weighted = config.progress_weight * ep
        + config.ttc_weight * ttc
        + config.lane_keeping_weight * lk
        + config.history_comfort_weight * hc;
    let mut weight_sum =
        config.progress_weight + config.ttc_weight + config.lane_keeping_weight + config.history_comfort_weight;
    if let Some(ec) = ec {
        weighted += config.two_frame_extended_comfort_weight * ec;
        weight_sum += config.two_frame_extended_comfort_weight;
    }
    weighted / weight_sum
}
