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
