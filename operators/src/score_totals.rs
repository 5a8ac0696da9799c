//! Totals of a stored `pdm_scores` row: the multiplicative product, EP and the PDM score of
//! PDM-Closed and of every vocabulary entry, derived from the row's sub-scores and aggregation
//! by the PDM crate's [`pdm::scorer::totals`], so a derived total is the bit-for-bit number a
//! fresh scoring gives.
//!
//! `pdm_scores` stores sub-scores only (see `schemas::scores`); this module is where the jobs,
//! `rescore` and the training crate turn them into totals, and `docs/sql/pdm_totals.sql` is
//! the same derivation for DuckDB (a test checks the two agree to the bit).

use pdm::scorer::{ExtendedSubScores, Formula, ScorerConfig, SubScores, Totals};
use schemas::{Aggregation, PdmScoreRow};

/// The aggregation a scorer configuration applies, as `pdm_scores` stores it.
pub fn aggregation_of(config: &ScorerConfig) -> Aggregation {
    Aggregation {
        progress_weight: config.progress_weight,
        ttc_weight: config.ttc_weight,
        comfort_weight: config.comfortable_weight,
        ddc_weight: config.driving_direction_weight,
        ddc_multiplicative: config.ddc_multiplicative,
        ep_threshold_m: config.progress_distance_threshold,
        extended: config.extended,
        lane_keeping_weight: config.lane_keeping_weight,
        history_comfort_weight: config.history_comfort_weight,
        two_frame_extended_comfort_weight: config.two_frame_extended_comfort_weight,
    }
}

/// The scorer configuration of a stored row: its formula with its aggregation applied. A row
/// whose `scorer` names no formula reads as NAVSIM v1.1 for the settings aggregation does not
/// use (the simulation-time ones), which cannot change a total.
pub fn scorer_config(row: &PdmScoreRow) -> ScorerConfig {
    let mut config = Formula::parse(&row.scorer).map(Formula::config).unwrap_or_default();
    let a = row.aggregation;
    config.progress_weight = a.progress_weight;
    config.ttc_weight = a.ttc_weight;
    config.comfortable_weight = a.comfort_weight;
    config.driving_direction_weight = a.ddc_weight;
    config.ddc_multiplicative = a.ddc_multiplicative;
    config.progress_distance_threshold = a.ep_threshold_m;
    config.extended = a.extended;
    config.lane_keeping_weight = a.lane_keeping_weight;
    config.history_comfort_weight = a.history_comfort_weight;
    config.two_frame_extended_comfort_weight = a.two_frame_extended_comfort_weight;
    config
}

/// The row's totals over its batch `[PDM-Closed, entry 0 … k−1]`: index 0 is PDM-Closed,
/// index i + 1 vocabulary entry i.
pub fn totals(row: &PdmScoreRow) -> Totals {
    let with_reference =
        |closed: f64, values: &[f64]| std::iter::once(closed).chain(values.iter().copied()).collect::<Vec<_>>();
    let (c, t) = (&row.pdm_closed, &row.trajectories);
    let nc = with_reference(c.no_at_fault_collisions, &t.no_at_fault_collisions);
    let dac = with_reference(c.drivable_area_compliance, &t.drivable_area_compliance);
    let ddc = with_reference(c.driving_direction_compliance, &t.driving_direction_compliance);
    let ttc = with_reference(c.time_to_collision_within_bound, &t.time_to_collision_within_bound);
    let comfort = with_reference(c.comfort, &t.comfort);
    let progress = with_reference(c.progress_raw_m, &t.progress_raw_m);
    // v2's sub-scores, EC NaN where a row (PDM-Closed's always) has none.
    let extended = row.pdm_closed_extended.as_ref().zip(row.extended.as_ref()).map(|(c, t)| {
        let ec = |closed: Option<f64>, values: Option<&Vec<f64>>| match values {
            Some(v) => with_reference(closed.unwrap_or(f64::NAN), v),
            None => vec![f64::NAN; t.lane_keeping.len() + 1],
        };
        [
            with_reference(c.traffic_light_compliance, &t.traffic_light_compliance),
            with_reference(c.lane_keeping, &t.lane_keeping),
            with_reference(c.history_comfort, &t.history_comfort),
            ec(c.two_frame_extended_comfort, t.two_frame_extended_comfort.as_ref()),
        ]
    });
    pdm::scorer::totals(
        &SubScores {
            no_at_fault_collisions: &nc,
            drivable_area_compliance: &dac,
            driving_direction_compliance: &ddc,
            time_to_collision_within_bound: &ttc,
            comfort: &comfort,
            progress_raw_m: &progress,
            extended: extended.as_ref().map(|[tlc, lk, hc, ec]| ExtendedSubScores {
                traffic_light_compliance: tlc,
                lane_keeping: lk,
                history_comfort: hc,
                two_frame_extended_comfort: ec,
            }),
        },
        &scorer_config(row),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use schemas::Metrics;

    #[test]
    fn a_stored_row_gives_the_totals_of_its_aggregation() {
        let mut row = PdmScoreRow {
            scorer: "navsim_v1_1".into(),
            aggregation: aggregation_of(&ScorerConfig::navsim_v1_1()),
            pdm_closed: Metrics {
                no_at_fault_collisions: 1.0,
                drivable_area_compliance: 1.0,
                driving_direction_compliance: 1.0,
                time_to_collision_within_bound: 1.0,
                comfort: 1.0,
                progress_raw_m: 20.0,
            },
            pdm_closed_score: 0.0,
            trajectories: Metrics {
                no_at_fault_collisions: vec![1.0, 0.5],
                drivable_area_compliance: vec![1.0, 1.0],
                driving_direction_compliance: vec![0.5, 1.0],
                time_to_collision_within_bound: vec![0.0, 1.0],
                comfort: vec![1.0, 1.0],
                progress_raw_m: vec![40.0, 10.0],
            },
            ..Default::default()
        };
        let v11 = totals(&row);
        assert_eq!(v11.ego_progress, vec![0.5, 1.0, 0.125]);
        assert_eq!(v11.score[1], (5.0 * 1.0 + 2.0) / 12.0);
        assert_eq!(v11.score[2], 0.5 * ((5.0 * 0.125 + 5.0 + 2.0) / 12.0));
        // The paper's aggregation multiplies DDC: entry 0 loses half its score and its progress.
        row.aggregation = aggregation_of(&ScorerConfig::paper());
        let paper = totals(&row);
        assert_eq!(paper.multiplicative, vec![1.0, 0.5, 0.5]);
        assert_eq!(paper.ego_progress, vec![1.0, 1.0, 0.25]);
    }
}
