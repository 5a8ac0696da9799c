//! NAVSIM v2's extended PDM score (EPDMS): the metrics v2 adds to v1's and the inputs they read.
//!
//! EPDMS = NC · DAC · DDC · TLC · (5·EP + 5·TTC + 2·LK + 2·HC + 2·EC) / 16 (navsim v2.1.2 and
//! v2.2, `docs/metrics.md`). Described from navsim's `pdm_scorer.py`, `pdm_comfort_metrics.py`,
//! `scene_aggregator.py` and `navsim/evaluate/pdm_score.py`; matched against the cases of
//! `tests/pdm_cases/v2/` (navsim's own outputs):
//!
//! * **TLC** (traffic-light compliance, multiplicative): 0 when the ego box touches, at any step
//!   0 … 40, an on-route lane connector whose light is red at that step ([`RedLights`]).
//! * **LK** (lane keeping, weight 2): 0 when the box centre stays more than 0.5 m from the
//!   progress centerline for 2 s in a row; steps inside an intersection polygon neither count
//!   nor break the run.
//! * **HC** (history comfort, weight 2): v2's six comfort checks on the recorded ego past
//!   (14 states at 0.1 s) followed by the 41 simulated states ([`comfort`]). 1 without a past.
//! * **EC** (two-frame extended comfort, weight 2): the plan and the same plan made 0.5 s earlier
//!   compared on their 36 shared steps (RMS differences of acceleration, jerk, yaw rate and yaw
//!   acceleration). Without a previous frame EC is absent and its weight drops out, as navsim's
//!   one-stage scoring does: (5·EP + 5·TTC + 2·LK + 2·HC) / 14.
//!
//! v2 also changes three v1 metrics (in [`crate::scorer`]): DDC skips steps whose box centre is
//! in an intersection, TTC looks only at steps 0 … 31 (its 1 s projection must stay inside the
//! 4 s horizon), and EP is `clip(raw / max(raw · product), 0, 1)`, not zeroed where the product
//! is 0.
//!
//! A scene without red lights has none: TLC is 1. Argoverse 2 logs record no signal states.

pub mod comfort;

use crate::geometry::{Point, Polyline, convex_intersects_ring};
use crate::map::DrivableMap;
use crate::state::{CENTER, EgoCoords, NUM_STATES, State};

/// One recorded ego pose of the past (rear axle), `t_s` seconds relative to the current frame
/// (≤ 0). Lateral velocity and acceleration are 0, as navsim's ego past carries them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PastPose {
    pub t_s: f64,
    pub x: f64,
    pub y: f64,
    pub heading: f64,
    pub vx: f64,
    pub ax: f64,
}

/// Red lights over the horizon: the on-route lane connectors that carry a light, and for each
/// step 0 … 40 those whose light is red then.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RedLights {
    /// Connector id and polygon (exterior ring, no repeated first point).
    pub connectors: Vec<(String, Vec<Point>)>,
    /// Per step, indices into `connectors` that are red; shorter than 41 steps means no red
    /// light at the later steps.
    pub red_at_step: Vec<Vec<usize>>,
}

impl RedLights {
    pub fn is_empty(&self) -> bool {
        self.red_at_step.iter().all(Vec::is_empty)
    }

    fn red(&self, step: usize) -> impl Iterator<Item = &[Point]> {
        self.red_at_step.get(step).into_iter().flatten().map(|&i| self.connectors[i].1.as_slice())
    }
}

/// What v2's metrics read beyond a v1 scene; every part optional.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ExtendedInputs {
    /// The recorded ego past at 2 Hz, oldest first, ending at (or before) the current frame.
    /// Fewer than two poses: no past, HC = 1.
    pub ego_past: Vec<PastPose>,
    pub red_lights: RedLights,
    /// The ego 0.5 s before the current frame, where the previous frame's plans start (EC).
    pub previous_ego: Option<PastPose>,
}

/// The per-scene part of v2 scoring: red lights, and the ego past as the 0.1 s states HC pads
/// every plan with, with the filters for that padded length.
#[derive(Debug, Clone)]
pub struct ExtendedContext {
    pub red_lights: RedLights,
    pub history: Option<comfort::History>,
}

impl ExtendedContext {
    /// A context with no red light and no past (v1 scoring, and PDM-Closed's own batch).
    pub const NONE: ExtendedContext =
        ExtendedContext { red_lights: RedLights { connectors: Vec::new(), red_at_step: Vec::new() }, history: None };

    pub fn new(inputs: &ExtendedInputs, current_time_us: i64) -> Self {
        Self {
            red_lights: inputs.red_lights.clone(),
            history: comfort::History::new(&inputs.ego_past, current_time_us),
        }
    }
}

/// TLC ∈ {0, 1}: whether the ego box stays off every red connector at every step.
pub fn traffic_light_compliance(coords: &[EgoCoords; NUM_STATES], red_lights: &RedLights) -> f64 {
    for (t, step) in coords.iter().enumerate() {
        let ego = &step[..4];
        if red_lights.red(t).any(|ring| convex_intersects_ring(ego, ring)) {
            return 0.0;
        }
    }
    1.0
}

/// LK ∈ {0, 1}: 0 once the box centre has been more than `deviation_limit_m` from the
/// centerline for `steps_required` consecutive steps outside intersections.
pub fn lane_keeping(
    coords: &[EgoCoords; NUM_STATES],
    map: &DrivableMap,
    centerline: &Polyline,
    deviation_limit_m: f64,
    steps_required: usize,
) -> f64 {
    let mut consecutive = 0;
    for step in coords {
        let centre = step[CENTER];
        if map.in_intersection(centre) {
            continue;
        }
        if !centerline.within(centre, deviation_limit_m) {
            consecutive += 1;
        } else {
            consecutive = 0;
        }
        if consecutive >= steps_required {
            return 0.0;
        }
    }
    1.0
}

/// navsim's `int(np.ceil(window / interval_length))`.
pub fn lane_keeping_steps(horizon_window_s: f64) -> usize {
    (horizon_window_s / crate::state::DT).ceil() as usize
}

/// The previous frame's tracker input of a plan: the same ego-frame poses from the ego 0.5 s
/// earlier (its time `current_time_us − 500 ms`).
pub fn previous_frame_start(previous: &PastPose, current_time_us: i64) -> (State, i64) {
    (comfort::past_state(previous), current_time_us + (previous.t_s * 1e6).round() as i64)
}

/// One trajectory's EPDMS and the sub-scores it is made of, as navsim v2's evaluation reports
/// them for the pair `[PDM-Closed, planner]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Epdms {
    pub no_at_fault_collisions: f64,
    pub drivable_area_compliance: f64,
    pub driving_direction_compliance: f64,
    pub traffic_light_compliance: f64,
    pub ego_progress: f64,
    pub time_to_collision_within_bound: f64,
    pub lane_keeping: f64,
    pub history_comfort: f64,
    /// `None`: no previous frame, EC's weight drops out.
    pub two_frame_extended_comfort: Option<f64>,
    pub multiplicative: f64,
    pub score: f64,
}

impl Epdms {
    /// Row `i` of a batch scored under an extended configuration.
    pub fn of(scores: &crate::scorer::BatchScores, i: usize) -> Self {
        let p = &scores.proposals[i];
        Self {
            no_at_fault_collisions: p.no_at_fault_collisions,
            drivable_area_compliance: p.drivable_area_compliance,
            driving_direction_compliance: scores.driving_direction_compliance[i],
            traffic_light_compliance: p.traffic_light_compliance,
            ego_progress: scores.ego_progress[i],
            time_to_collision_within_bound: p.time_to_collision_within_bound,
            lane_keeping: p.lane_keeping,
            history_comfort: p.history_comfort,
            two_frame_extended_comfort: p.two_frame_extended_comfort,
            multiplicative: scores.multiplicative_product[i],
            score: scores.score[i],
        }
    }

    /// navsim v2.2's human-penalty filter for an original (logged) scene: each sub-score the
    /// logged human trajectory fails (is 0 when scored alone, without the ego past, so never HC)
    /// is set to 1; the product and the total follow, EP keeps its pair normalisation
    /// (`navsim/evaluate/pdm_score.py`, v2.2). `human` is the human trajectory's row.
    pub fn forgiving(self, human: &Epdms, config: &crate::scorer::ScorerConfig) -> Self {
        let forgive = |own: f64, theirs: f64| if theirs == 0.0 { 1.0 } else { own };
        let mut out = Self {
            no_at_fault_collisions: forgive(self.no_at_fault_collisions, human.no_at_fault_collisions),
            drivable_area_compliance: forgive(self.drivable_area_compliance, human.drivable_area_compliance),
            driving_direction_compliance: forgive(
                self.driving_direction_compliance,
                human.driving_direction_compliance,
            ),
            traffic_light_compliance: forgive(self.traffic_light_compliance, human.traffic_light_compliance),
            ego_progress: forgive(self.ego_progress, human.ego_progress),
            time_to_collision_within_bound: forgive(
                self.time_to_collision_within_bound,
                human.time_to_collision_within_bound,
            ),
            lane_keeping: forgive(self.lane_keeping, human.lane_keeping),
            ..self
        };
        out.multiplicative = out.no_at_fault_collisions
            * out.drivable_area_compliance
            * out.driving_direction_compliance
            * out.traffic_light_compliance;
        out.score = out.multiplicative
            * crate::scorer::epdms_weighted(
                config,
                out.ego_progress,
                out.time_to_collision_within_bound,
                out.lane_keeping,
                out.history_comfort,
                out.two_frame_extended_comfort,
            );
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(ddc: f64, ttc: f64, hc: f64) -> Epdms {
        Epdms {
            no_at_fault_collisions: 1.0,
            drivable_area_compliance: 1.0,
            driving_direction_compliance: ddc,
            traffic_light_compliance: 1.0,
            ego_progress: 0.5,
            time_to_collision_within_bound: ttc,
            lane_keeping: 1.0,
            history_comfort: hc,
            two_frame_extended_comfort: None,
            multiplicative: ddc,
            score: 0.0,
        }
    }

    #[test]
    fn the_human_filter_forgives_what_the_human_fails_and_never_history_comfort() {
        let config = crate::scorer::ScorerConfig::navsim_v2_epdms();
        // The human drove into oncoming traffic (DDC 0) and had a TTC infraction; so did the planner.
        let human = row(0.0, 0.0, 0.0);
        let forgiven = row(0.0, 0.0, 0.0).forgiving(&human, &config);
        assert_eq!((forgiven.driving_direction_compliance, forgiven.time_to_collision_within_bound), (1.0, 1.0));
        assert_eq!(forgiven.history_comfort, 0.0, "HC is scored without the past for the human: never forgiven");
        assert_eq!(forgiven.multiplicative, 1.0);
        assert_eq!(forgiven.score, (5.0 * 0.5 + 5.0 * 1.0 + 2.0 * 1.0 + 2.0 * 0.0) / 14.0);
        // A human that fails nothing forgives nothing; 0.5 is not a failure.
        let clean = row(0.5, 1.0, 1.0);
        let kept = row(0.5, 0.0, 1.0).forgiving(&clean, &config);
        assert_eq!((kept.driving_direction_compliance, kept.time_to_collision_within_bound), (0.5, 0.0));
        assert_eq!(kept.score, 0.5 * ((5.0 * 0.5 + 2.0 * 1.0 + 2.0 * 1.0) / 14.0));
    }
}
