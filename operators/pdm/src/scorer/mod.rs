//! NAVSIM's PDM scorer (`docs/spec/pdm.md` §4): ego areas, NC with the at-fault rules, DAC, DDC,
//! EP with its batch normalisation, TTC with the forward projections, comfort, and the
//! multiplicative and weighted aggregation.
//!
//! Every sub-score of one proposal depends on that proposal alone ([`score_proposal`]); only EP's
//! normaliser (and v1.0's DDC quirk) look across the batch ([`aggregate`]). Sub-scores are kept
//! raw so that totals can be re-derived under any formula.

use crate::trig;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

mod areas;
mod by_object;
mod proposal;
mod totals;

pub use areas::MultipleLanes;
pub(crate) use proposal::score_proposal_streamed;
pub use proposal::{rescore_objects, score_proposal, score_proposal_with};
pub use totals::{ExtendedSubScores, SubScores, Totals, epdms_weighted, totals};

use crate::extended::ExtendedContext;
use crate::geometry::{Point, Polyline};
use crate::map::DrivableMap;
use crate::observation::Observation;
use crate::state::{CENTER, NUM_STATES, State, Vehicle, ego_coords_with, idx};

/// The scorer's settings. Defaults are NAVSIM v1.1's `PDMScorerConfig`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct ScorerConfig {
    pub progress_weight: f64,
    pub ttc_weight: f64,
    pub comfortable_weight: f64,
    /// Weight of DDC in the weighted average (0 in v1.1: reported, no effect).
    pub driving_direction_weight: f64,
    pub driving_direction_horizon: f64,
    pub driving_direction_compliance_threshold: f64,
    pub driving_direction_violation_threshold: f64,
    pub stopped_speed_threshold: f64,
    pub progress_distance_threshold: f64,
    /// DDC multiplies the score (v1.0 and the paper's formula) instead of being weighted.
    pub ddc_multiplicative: bool,
    /// Compatibility with v1.0's DDC, whose 1 s window slides over the proposal axis.
    pub ddc_v10_window_bug: bool,
    /// NAVSIM v2's extended PDM score (`crate::extended`): TLC multiplies, LK, HC and EC are
    /// weighted, C is reported but not weighted, DDC multiplies and skips intersections, TTC
    /// looks at steps 0 … 31, EP is clipped and not zeroed by the product.
    pub extended: bool,
    pub lane_keeping_weight: f64,
    pub history_comfort_weight: f64,
    pub two_frame_extended_comfort_weight: f64,
    /// LK's band around the centerline, metres, and how long the ego may stay outside it.
    pub lane_keeping_deviation_limit: f64,
    pub lane_keeping_horizon_window: f64,
    /// TTC's projection horizon, seconds (v1 hard-codes 1 s).
    pub future_collision_horizon_window: f64,
}

impl Default for ScorerConfig {
    fn default() -> Self {
        Self::navsim_v1_1()
    }
}

impl ScorerConfig {
    pub fn navsim_v1_1() -> Self {
        Self {
            progress_weight: 5.0,
            ttc_weight: 5.0,
            comfortable_weight: 2.0,
            driving_direction_weight: 0.0,
            driving_direction_horizon: 1.0,
            driving_direction_compliance_threshold: 2.0,
            driving_direction_violation_threshold: 6.0,
            stopped_speed_threshold: 5e-3,
            progress_distance_threshold: 5.0,
            ddc_multiplicative: false,
            ddc_v10_window_bug: false,
            extended: false,
            lane_keeping_weight: 2.0,
            history_comfort_weight: 2.0,
            two_frame_extended_comfort_weight: 2.0,
            lane_keeping_deviation_limit: 0.5,
            lane_keeping_horizon_window: 2.0,
            future_collision_horizon_window: 1.0,
        }
    }

    /// NAVSIM v2's EPDMS: NC·DAC·DDC·TLC·(5·EP + 5·TTC + 2·LK + 2·HC + 2·EC)/16 (navsim v2.1.2
    /// and v2.2 `PDMScorerConfig` defaults).
    pub fn navsim_v2_epdms() -> Self {
        Self { extended: true, ddc_multiplicative: true, comfortable_weight: 0.0, ..Self::navsim_v1_1() }
    }

    /// NAVSIM v1.0: DDC multiplicative with its proposal-axis window, EP threshold 0.1 m.
    pub fn navsim_v1_0() -> Self {
        Self {
            progress_distance_threshold: 0.1,
            ddc_multiplicative: true,
            ddc_v10_window_bug: true,
            ..Self::navsim_v1_1()
        }
    }

    /// The paper's formula NC·DAC·DDC·(5·TTC + 2·C + 5·EP)/12, with v1.1's time-window DDC.
    pub fn paper() -> Self {
        Self { ddc_multiplicative: true, ..Self::navsim_v1_1() }
    }
}

/// A named score formula: the base of every scorer configuration a job, `rescore` or the
/// training crate uses, by the name `pdm_scores.scorer` stores.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub enum Formula {
    /// NAVSIM v1.1: NC·DAC·(5·EP + 5·TTC + 2·C)/12, DDC reported but weighted 0.
    #[serde(rename = "navsim_v1_1")]
    NavsimV1_1,
    /// NAVSIM v1.0: DDC multiplicative with its proposal-axis window, EP threshold 0.1 m.
    #[serde(rename = "navsim_v1_0")]
    NavsimV1_0,
    /// The paper's NC·DAC·DDC·(5·TTC + 2·C + 5·EP)/12.
    #[serde(rename = "paper")]
    Paper,
    /// NAVSIM v2's extended PDM score, NC·DAC·DDC·TLC·(5·EP + 5·TTC + 2·LK + 2·HC + 2·EC)/16.
    #[serde(rename = "navsim_v2_epdms")]
    NavsimV2Epdms,
}

impl Formula {
    pub const ALL: [Formula; 4] = [Formula::NavsimV1_1, Formula::NavsimV1_0, Formula::Paper, Formula::NavsimV2Epdms];

    /// The name tables and specs use (`navsim_v1_1`, `navsim_v1_0`, `paper`, `navsim_v2_epdms`).
    pub fn name(self) -> &'static str {
        match self {
            Formula::NavsimV1_1 => "navsim_v1_1",
            Formula::NavsimV1_0 => "navsim_v1_0",
            Formula::Paper => "paper",
            Formula::NavsimV2Epdms => "navsim_v2_epdms",
        }
    }

    /// The formula a name gives, or an error listing the names.
    pub fn parse(name: &str) -> Result<Self, String> {
        Self::ALL.into_iter().find(|f| f.name() == name).ok_or_else(|| {
            format!("unknown score formula `{name}`: use navsim_v1_1, navsim_v1_0, paper or navsim_v2_epdms")
        })
    }

    /// Its scorer configuration.
    pub fn config(self) -> ScorerConfig {
        match self {
            Formula::NavsimV1_1 => ScorerConfig::navsim_v1_1(),
            Formula::NavsimV1_0 => ScorerConfig::navsim_v1_0(),
            Formula::Paper => ScorerConfig::paper(),
            Formula::NavsimV2Epdms => ScorerConfig::navsim_v2_epdms(),
        }
    }
}

impl std::fmt::Display for Formula {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Everything the scorer looks at besides the proposals.
pub struct ScoringContext<'a> {
    pub observation: &'a Observation,
    pub map: &'a DrivableMap,
    pub centerline: &'a Polyline,
    pub vehicle: Vehicle,
    pub config: ScorerConfig,
    /// Red lights and the ego past, for v2's metrics ([`ExtendedContext::NONE`] otherwise).
    pub extended: &'a ExtendedContext,
    /// A point and its progress along the centerline: every proposal of a batch starts at the
    /// ego's box centre, so EP's first projection is taken once ([`start_progress`]); a
    /// proposal starting elsewhere is projected as usual.
    pub start_progress: Option<(Point, f64)>,
    /// The objects' reach over the scene ([`crate::reach::ObjectReach::new`] of `observation`):
    /// NC and TTC test the few objects a proposal can reach directly. `None`: every query
    /// walks the step's grid (the same scores).
    pub reach: Option<&'a crate::reach::ObjectReach>,
}

/// The [`ScoringContext::start_progress`] of proposals starting at `ego`.
pub fn start_progress(centerline: &Polyline, ego: &State, vehicle: &Vehicle) -> (Point, f64) {
    let heading = ego[idx::HEADING];
    let centre = ego_coords_with(ego[idx::X], ego[idx::Y], heading, trig::sin_cos(heading), vehicle)[CENTER];
    (centre, centerline.project(centre))
}

/// The sub-scores of one proposal, before batch normalisation.
#[derive(Debug, Clone, PartialEq)]
pub struct ProposalMetrics {
    pub no_at_fault_collisions: f64,
    pub drivable_area_compliance: f64,
    /// DDC with v1.1's per-proposal time window.
    pub driving_direction_compliance: f64,
    pub time_to_collision_within_bound: f64,
    pub comfort: f64,
    /// Progress along the centerline in metres, clipped at 0, before the multiplicative mask.
    pub progress_raw_m: f64,
    pub collision_time_idx: Option<usize>,
    pub ttc_time_idx: Option<usize>,
    /// Several lanes under the ego box, per step: every step settled by [`score_proposal`]
    /// and [`crate::scene::evaluate`], only those the map answers in passing by a batch's
    /// streamed scoring (NC and TTC settle the others they read).
    pub ego_area_multiple_lanes: MultipleLanes,
    pub ego_area_non_drivable: [bool; NUM_STATES],
    pub ego_area_oncoming: [bool; NUM_STATES],
    /// Distance driven in oncoming lanes per step, kept only where the configuration's DDC
    /// reads it across the batch (v1.0's window, `ddc_v10_window_bug`): elsewhere DDC is the
    /// proposal's own, and without these 41 floats a batch's metrics are 60 % smaller to copy.
    pub oncoming_progress: Option<Box<[f64; NUM_STATES]>>,
    /// v2's metrics; 1 (and EC absent) when the configuration is not extended.
    pub traffic_light_compliance: f64,
    pub lane_keeping: f64,
    pub history_comfort: f64,
    /// EC against the previous frame's plan; `None` without a previous frame (its weight then
    /// drops out of the total).
    pub two_frame_extended_comfort: Option<f64>,
}

/// Scores of a batch, every list in proposal order.
#[derive(Debug, Clone, PartialEq)]
pub struct BatchScores {
    pub proposals: Vec<ProposalMetrics>,
    /// DDC as the configuration defines it (v1.0's quirk included when asked for).
    pub driving_direction_compliance: Vec<f64>,
    pub multiplicative_product: Vec<f64>,
    pub ego_progress: Vec<f64>,
    pub score: Vec<f64>,
}

fn ddc_from_progress(max_window_progress: f64, config: &ScorerConfig) -> f64 {
    if max_window_progress < config.driving_direction_compliance_threshold {
        1.0
    } else if max_window_progress < config.driving_direction_violation_threshold {
        0.5
    } else {
        0.0
    }
}

/// A proposal's oncoming progress per step, which metrics scored under v1.0's DDC keep.
fn oncoming_progress(metrics: &ProposalMetrics) -> &[f64; NUM_STATES] {
    metrics.oncoming_progress.as_deref().expect("metrics scored under v1.0's DDC keep their oncoming progress")
}

fn window_len(config: &ScorerConfig) -> usize {
    (config.driving_direction_horizon / crate::state::DT) as usize
}

/// Combines per-proposal metrics into the batch's scores: DDC (with v1.0's quirk when
/// configured), the multiplicative product, EP normalised by the batch maximum, the total.
pub fn aggregate(proposals: Vec<ProposalMetrics>, config: &ScorerConfig) -> BatchScores {
    let n = proposals.len();
    let ddc: Vec<f64> = if config.ddc_v10_window_bug {
        // v1.0 sums rows i−10 … i of the [proposal × time] oncoming-progress matrix, i.e. over
        // neighbouring proposals, then takes the maximum over time.
        let horizon = window_len(config);
        (0..n)
            .map(|i| {
                let mut best = f64::NEG_INFINITY;
                for t in 0..NUM_STATES {
                    let s: f64 = (i.saturating_sub(horizon)..=i).map(|j| oncoming_progress(&proposals[j])[t]).sum();
                    best = best.max(s);
                }
                ddc_from_progress(best, config)
            })
            .collect()
    } else {
        proposals.iter().map(|p| p.driving_direction_compliance).collect()
    };
    let column = |f: fn(&ProposalMetrics) -> f64| proposals.iter().map(f).collect::<Vec<f64>>();
    let (nc, dac) = (column(|p| p.no_at_fault_collisions), column(|p| p.drivable_area_compliance));
    let (ttc, comfort) = (column(|p| p.time_to_collision_within_bound), column(|p| p.comfort));
    let progress = column(|p| p.progress_raw_m);
    let (tlc, lk) = (column(|p| p.traffic_light_compliance), column(|p| p.lane_keeping));
    let (hc, ec) = (column(|p| p.history_comfort), column(|p| p.two_frame_extended_comfort.unwrap_or(f64::NAN)));
    let sub_scores = SubScores {
        no_at_fault_collisions: &nc,
        drivable_area_compliance: &dac,
        driving_direction_compliance: &ddc,
        time_to_collision_within_bound: &ttc,
        comfort: &comfort,
        progress_raw_m: &progress,
        extended: Some(ExtendedSubScores {
            traffic_light_compliance: &tlc,
            lane_keeping: &lk,
            history_comfort: &hc,
            two_frame_extended_comfort: &ec,
        }),
    };
    let Totals { multiplicative, ego_progress, score } = totals(&sub_scores, config);
    BatchScores {
        proposals,
        driving_direction_compliance: ddc,
        multiplicative_product: multiplicative,
        ego_progress,
        score,
    }
}

/// Scores a batch of simulated proposals in one call (EP normalised over all of them).
pub fn score_batch(ctx: &ScoringContext, simulated: &[[State; NUM_STATES]]) -> BatchScores {
    let proposals: Vec<ProposalMetrics> = simulated.iter().map(|s| score_proposal(ctx, s)).collect();
    aggregate(proposals, &ctx.config)
}

/// [`score_batch`] with the per-proposal work spread over rayon's pool.
pub fn score_batch_parallel(ctx: &ScoringContext, simulated: &[[State; NUM_STATES]]) -> BatchScores {
    let proposals: Vec<ProposalMetrics> = simulated.par_iter().map(|s| score_proposal(ctx, s)).collect();
    aggregate(proposals, &ctx.config)
}
