//! v2's comfort: history comfort (HC) and two-frame extended comfort (EC).
//!
//! v2's `pdm_comfort_metrics.py` differs from v1.1's in ways the scores depend on: the
//! longitudinal and lateral acceleration checks read the acceleration at the box centre
//! (`state_array_to_center_state_array`: x gains 1.461 · (ω² + α), y is unchanged) and filter it
//! with the extractor's default window of 8 instead of the whole horizon; the jerk paths
//! differentiate with a window of 15 instead of the whole horizon. The yaw paths still fall back
//! to scipy's default window of 5. Means are numpy's pairwise sums ([`numpy_mean`]).

use crate::comfort::{
    MAX_ABS_LAT_ACCEL, MAX_ABS_LON_JERK, MAX_ABS_MAG_JERK, MAX_ABS_YAW_ACCEL, MAX_ABS_YAW_RATE, MAX_LON_ACCEL,
    MIN_LON_ACCEL, SavgolPlan, round8,
};
use crate::extended::PastPose;
use crate::state::{NUM_STATES, STATE_SIZE, State, Vehicle, idx};

/// EC's bounds on the RMS differences between the two frames.
pub const EC_MAX_ACCELERATION_RMS: f64 = 0.7;
pub const EC_MAX_JERK_RMS: f64 = 0.5;
pub const EC_MAX_YAW_RATE_RMS: f64 = 0.1;
pub const EC_MAX_YAW_ACCELERATION_RMS: f64 = 0.1;

/// Steps by which the previous frame (0.5 s earlier) is shifted against the current one.
pub const FRAME_SHIFT_STEPS: usize = 5;
/// Steps the two frames share: the current plan's first 36, the previous plan's last 36.
pub const OVERLAP_STEPS: usize = NUM_STATES - FRAME_SHIFT_STEPS;

/// numpy's pairwise summation (`pairwise_sum` in `loops_utils.h`) for float64: eight running
/// sums over blocks of up to 128 values, halves above that. `np.sum` and `np.mean` of the
/// signals NAVSIM reduces are computed this way, not left to right.
pub fn numpy_sum(values: &[f64]) -> f64 {
    let n = values.len();
    if n < 8 {
        let mut sum = 0.0;
        for v in values {
            sum += v;
        }
        sum
    } else if n <= 128 {
        let mut r: [f64; 8] = std::array::from_fn(|j| values[j]);
        let blocks_end = n - n % 8;
        let mut i = 8;
        while i < blocks_end {
            for j in 0..8 {
                r[j] += values[i + j];
            }
            i += 8;
        }
        let mut sum = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]));
        for v in &values[blocks_end..] {
            sum += v;
        }
        sum
    } else {
        let half = n / 2;
        let half = half - half % 8;
        numpy_sum(&values[..half]) + numpy_sum(&values[half..])
    }
}

/// `np.mean` of a 1-D float64 array.
pub fn numpy_mean(values: &[f64]) -> f64 {
    numpy_sum(values) / values.len() as f64
}

/// `np.diff(np.arange(n) * 0.1).mean()`: the spacing the derivative filters divide by.
fn time_step(n: usize) -> f64 {
    let times: Vec<f64> = (0..n).map(|k| k as f64 * 0.1).collect();
    let differences: Vec<f64> = times.windows(2).map(|w| w[1] - w[0]).collect();
    numpy_mean(&differences)
}

/// The filters of v2's comfort signals for one signal length.
#[derive(Debug, Clone)]
pub struct Filters {
    n: usize,
    acceleration: SavgolPlan,
    jerk: SavgolPlan,
    yaw_rate: SavgolPlan,
    /// HC's yaw acceleration (polyorder 3, as v1).
    yaw_acceleration_cubic: SavgolPlan,
    /// EC's yaw acceleration (`extract_features` leaves polyorder at 2).
    yaw_acceleration_quadratic: SavgolPlan,
}

impl Filters {
    pub fn new(n: usize) -> Self {
        let delta = time_step(n);
        Self {
            n,
            acceleration: SavgolPlan::new(n, 8, 2, 0, 1.0),
            jerk: SavgolPlan::new(n, 15, 2, 1, delta),
            yaw_rate: SavgolPlan::new(n, 5, 2, 1, delta),
            yaw_acceleration_cubic: SavgolPlan::new(n, 5, 3, 2, delta),
            yaw_acceleration_quadratic: SavgolPlan::new(n, 5, 2, 2, delta),
        }
    }
}

fn filtered(plan: &SavgolPlan, x: &[f64]) -> Vec<f64> {
    let mut y = vec![0.0; x.len()];
    plan.apply(x, &mut y);
    for v in &mut y {
        *v = round8(*v);
    }
    y
}

/// Headings unwrapped by whole turns (nuPlan's `_phase_unwrap`).
fn unwrapped_headings(states: &[State]) -> Vec<f64> {
    let two_pi = 2.0 * std::f64::consts::PI;
    let mut out = Vec::with_capacity(states.len());
    let mut adjustment = 0.0;
    for (k, s) in states.iter().enumerate() {
        if k > 0 {
            adjustment += crate::comfort::round_ties_even((s[idx::HEADING] - states[k - 1][idx::HEADING]) / two_pi);
        }
        out.push(s[idx::HEADING] - two_pi * adjustment);
    }
    out
}

fn acceleration_magnitude(states: &[State]) -> Vec<f64> {
    states.iter().map(|s| crate::state::planar_norm(s[idx::AX], s[idx::AY])).collect()
}

/// The six checks of v2's `ego_is_comfortable` on one state sequence (length `filters.n`).
pub fn is_comfortable(states: &[State], filters: &Filters, vehicle: &Vehicle) -> bool {
    debug_assert_eq!(states.len(), filters.n);
    let within = |values: &[f64], min: f64, max: f64| values.iter().all(|v| *v > min && *v < max);
    let r = vehicle.rear_axle_to_center();
    // Centre acceleration: a + d·ω² + d·α with the displacement d = (1.461, 0).
    let lon: Vec<f64> = states
        .iter()
        .map(|s| {
            let w = s[idx::ANGULAR_VELOCITY];
            s[idx::AX] + r * (w * w) + r * s[idx::ANGULAR_ACCELERATION]
        })
        .collect();
    // The displacement has no lateral part: the lateral acceleration is the rear axle's.
    let lat: Vec<f64> = states.iter().map(|s| s[idx::AY]).collect();
    let lon_filtered = filtered(&filters.acceleration, &lon);
    if !within(&lon_filtered, MIN_LON_ACCEL, MAX_LON_ACCEL) {
        return false;
    }
    if !within(&filtered(&filters.acceleration, &lat), -MAX_ABS_LAT_ACCEL, MAX_ABS_LAT_ACCEL) {
        return false;
    }
    let magnitude = filtered(&filters.acceleration, &acceleration_magnitude(states));
    if !within(&filtered(&filters.jerk, &magnitude), -MAX_ABS_MAG_JERK, MAX_ABS_MAG_JERK) {
        return false;
    }
    if !within(&filtered(&filters.jerk, &lon_filtered), -MAX_ABS_LON_JERK, MAX_ABS_LON_JERK) {
        return false;
    }
    let headings = unwrapped_headings(states);
    within(&filtered(&filters.yaw_acceleration_cubic, &headings), -MAX_ABS_YAW_ACCEL, MAX_ABS_YAW_ACCEL)
        && within(&filtered(&filters.yaw_rate, &headings), -MAX_ABS_YAW_RATE, MAX_ABS_YAW_RATE)
}

/// A past pose as the state nuPlan's `EgoState.build_from_rear_axle` gives it (steering,
/// lateral terms and angular rates 0).
pub fn past_state(pose: &PastPose) -> State {
    let mut s = [0.0; STATE_SIZE];
    s[idx::X] = pose.x;
    s[idx::Y] = pose.y;
    s[idx::HEADING] = pose.heading;
    s[idx::VX] = pose.vx;
    s[idx::AX] = pose.ax;
    s
}

/// The ego past as HC reads it, with the filters for the padded length.
#[derive(Debug, Clone)]
pub struct History {
    /// navsim's `human_past_trajectory` sampled every 0.1 s from its start, the last sample
    /// (and the current frame) left out: `arange(start, end, 0.1 s)[:-1]`.
    pub states: Vec<State>,
    pub filters: Filters,
}

impl History {
    /// `None` without a past of at least two poses (navsim: no `human_past_trajectory`, HC = 1).
    pub fn new(past: &[PastPose], current_time_us: i64) -> Option<Self> {
        if past.len() < 2 {
            return None;
        }
        let times_us: Vec<i64> = past.iter().map(|p| current_time_us + (p.t_s * 1e6).round() as i64).collect();
        if times_us.windows(2).any(|w| w[1] <= w[0]) {
            return None;
        }
        let (start, end) = (times_us[0], times_us[times_us.len() - 1]);
        let mut sample_times: Vec<i64> = (0..).map(|k| start + k * 100_000).take_while(|t| *t < end).collect();
        sample_times.pop();
        let times: Vec<f64> = times_us.iter().map(|t| *t as f64).collect();
        let column = |f: &dyn Fn(&PastPose) -> f64| past.iter().map(f).collect::<Vec<f64>>();
        let (xs, ys, vxs, axs) = (column(&|p| p.x), column(&|p| p.y), column(&|p| p.vx), column(&|p| p.ax));
        let mut headings = column(&|p| p.heading);
        crate::state::unwrap(&mut headings);
        let states = sample_times
            .iter()
            .map(|t| {
                let t = *t as f64;
                let at = |values: &[f64]| crate::observation::interp_linear(&times, values, t);
                past_state(&PastPose {
                    t_s: 0.0,
                    x: at(&xs),
                    y: at(&ys),
                    heading: crate::state::principal_value(at(&headings)),
                    vx: at(&vxs),
                    ax: at(&axs),
                })
            })
            .collect::<Vec<_>>();
        let filters = Filters::new(states.len() + NUM_STATES);
        Some(Self { states, filters })
    }

    /// HC ∈ {0, 1} of one simulated plan.
    pub fn comfort(&self, simulated: &[State; NUM_STATES], vehicle: &Vehicle) -> f64 {
        let mut padded = Vec::with_capacity(self.states.len() + NUM_STATES);
        padded.extend_from_slice(&self.states);
        padded.extend_from_slice(simulated);
        if is_comfortable(&padded, &self.filters, vehicle) { 1.0 } else { 0.0 }
    }
}

fn overlap_filters() -> &'static Filters {
    static FILTERS: std::sync::OnceLock<Filters> = std::sync::OnceLock::new();
    FILTERS.get_or_init(|| Filters::new(OVERLAP_STEPS))
}

/// The four signals EC compares (`extract_features`).
fn ec_features(states: &[State], filters: &Filters) -> [Vec<f64>; 4] {
    let acceleration = filtered(&filters.acceleration, &acceleration_magnitude(states));
    let jerk = filtered(&filters.jerk, &acceleration);
    let headings = unwrapped_headings(states);
    [
        acceleration,
        jerk,
        filtered(&filters.yaw_rate, &headings),
        filtered(&filters.yaw_acceleration_quadratic, &headings),
    ]
}

/// EC ∈ {0, 1}: the current plan's first 36 simulated states against the previous frame's last
/// 36, every RMS difference within its bound (`ego_is_two_frame_extended_comfort`).
pub fn two_frame_extended_comfort(current: &[State; NUM_STATES], previous: &[State; NUM_STATES]) -> f64 {
    let filters = overlap_filters();
    let now = ec_features(&current[..OVERLAP_STEPS], filters);
    let before = ec_features(&previous[FRAME_SHIFT_STEPS..], filters);
    let bounds = [EC_MAX_ACCELERATION_RMS, EC_MAX_JERK_RMS, EC_MAX_YAW_RATE_RMS, EC_MAX_YAW_ACCELERATION_RMS];
    let comfortable = (0..4).all(|k| {
        let squares: Vec<f64> = now[k].iter().zip(&before[k]).map(|(a, b)| (a - b) * (a - b)).collect();
        numpy_mean(&squares).sqrt() <= bounds[k]
    });
    if comfortable { 1.0 } else { 0.0 }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pairwise_sum_groups_as_numpy_does() {
        // 0.1 + 0.2 + 0.3 left to right is 0.6000000000000001; the eight-lane blocks of numpy
        // sum other pairs first, so the two orders can differ in the last bit.
        let values: Vec<f64> = (0..40).map(|k| (k as f64 * 0.1 + 0.1) - k as f64 * 0.1).collect();
        let mut lanes = [0.0f64; 8];
        for (i, v) in values.iter().enumerate() {
            if i < 8 {
                lanes[i] = *v;
            } else {
                lanes[i % 8] += v;
            }
        }
        let expected =
            ((lanes[0] + lanes[1]) + (lanes[2] + lanes[3])) + ((lanes[4] + lanes[5]) + (lanes[6] + lanes[7]));
        assert_eq!(numpy_sum(&values), expected);
        assert_eq!(numpy_sum(&[1.0, 2.0, 3.0]), 6.0);
        let long: Vec<f64> = (0..300).map(|k| k as f64).collect();
        assert_eq!(numpy_sum(&long), 299.0 * 300.0 / 2.0);
    }

    #[test]
    fn history_samples_the_past_every_tenth_of_a_second_without_its_last() {
        let pose = |t_s: f64, x: f64| PastPose { t_s, x, y: 0.0, heading: 0.0, vx: 10.0, ax: 0.0 };
        let past = [pose(-1.5, -15.0), pose(-1.0, -10.0), pose(-0.5, -5.0), pose(0.0, 0.0)];
        let history = History::new(&past, 2_000_000).expect("a past");
        // arange(0.5 s, 2.0 s, 0.1 s) has 15 samples; the last is dropped.
        assert_eq!(history.states.len(), 14);
        assert!((history.states[13][idx::X] - -2.0).abs() < 1e-12);
        assert!(History::new(&past[..1], 2_000_000).is_none());
    }
}
