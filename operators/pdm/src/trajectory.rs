//! From a trajectory to the 41 states the tracker follows (`docs/spec/pdm.md` §2): ego-frame poses
//! to the global frame, nuPlan's `InterpolatedTrajectory` sampled at 0.0 … 4.0 s.

use crate::state::{NUM_POSES, NUM_STATES, STATE_SIZE, State, idx};

/// A timed state of an interpolated trajectory.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TimedState {
    pub time_us: i64,
    pub state: State,
}

/// Maps relative poses (x, y, heading in the frame of `origin`) to the global frame, as nuPlan's
/// `relative_to_absolute_poses` does through 3×3 transforms (heading via atan2 of the result).
pub fn relative_to_absolute(origin: [f64; 3], relative: &[[f64; 3]]) -> Vec<[f64; 3]> {
    let transform = RelativeToAbsolute::new(origin);
    relative.iter().map(|r| transform.apply(r)).collect()
}

/// nuPlan's pose transform out of `origin`'s frame, its cos and sin taken once.
struct RelativeToAbsolute {
    origin: [f64; 3],
    cos: f64,
    sin: f64,
}

impl RelativeToAbsolute {
    fn new(origin: [f64; 3]) -> Self {
        Self { origin, cos: origin[2].cos(), sin: origin[2].sin() }
    }

    #[inline]
    fn apply(&self, r: &[f64; 3]) -> [f64; 3] {
        let (c, s, origin) = (self.cos, self.sin, self.origin);
        let (cr, sr) = (r[2].cos(), r[2].sin());
        let x = c * r[0] + -s * r[1] + origin[0];
        let y = s * r[0] + c * r[1] + origin[1];
        let m00 = c * cr + -s * sr;
        let m10 = s * cr + c * sr;
        [x, y, m10.atan2(m00)]
    }
}

/// Linear interpolation between two states in time (heading by the shortest angle, as
/// nuPlan's `AngularInterpolator` does on unwrapped angles).
fn interpolate(a: &TimedState, b: &TimedState, time_us: i64) -> State {
    if time_us == a.time_us {
        return a.state;
    }
    if time_us == b.time_us {
        return b.state;
    }
    let f = (time_us - a.time_us) as f64 / (b.time_us - a.time_us) as f64;
    let mut out = [0.0; STATE_SIZE];
    #[allow(clippy::needless_range_loop)]
    for i in 0..STATE_SIZE {
        out[i] = a.state[i] + f * (b.state[i] - a.state[i]);
    }
    let mut headings = [a.state[idx::HEADING], b.state[idx::HEADING]];
    crate::state::unwrap(&mut headings);
    out[idx::HEADING] = crate::state::normalize_angle(headings[0] + f * (headings[1] - headings[0]));
    out
}

/// Samples an interpolated trajectory at `t0 + k · 0.1 s`, k = 0 … 40, with NAVSIM's
/// µs rounding (`int(t · 1e6)`) and clipping to the trajectory's span.
pub fn sample_41(trajectory: &[TimedState], t0_us: i64) -> [State; NUM_STATES] {
    let mut out = [[0.0; STATE_SIZE]; NUM_STATES];
    sample_into(trajectory, t0_us, &mut out);
    out
}

/// [`sample_41`] for any number of 0.1 s steps (one per slot of `out`). The trajectory's
/// times increase, as nuPlan's interpolated trajectory requires.
pub fn sample_into(trajectory: &[TimedState], t0_us: i64, out: &mut [State]) {
    let last = trajectory.len() - 1;
    if last == 0 {
        // A single state: every sample is that state.
        out.fill(trajectory[0].state);
        return;
    }
    let (start, end) = (trajectory[0].time_us, trajectory[last].time_us);
    let t0_s = t0_us as f64 * 1e-6;
    // The knot after each sample time: the first state at or after it, at least the second
    // and at most the last (a search over the times). The sample times never decrease, so the
    // walk resumes where the previous sample's ended.
    let mut hi = 1;
    for (k, slot) in out.iter_mut().enumerate() {
        let t_s = k as f64 * 0.1 + t0_s;
        let t_us = ((t_s * 1e6) as i64).clamp(start, end);
        while hi < last && trajectory[hi].time_us < t_us {
            hi += 1;
        }
        *slot = interpolate(&trajectory[hi - 1], &trajectory[hi], t_us);
    }
}

/// The tracker input for a proposal of 40 ego-frame poses at 0.1 … 4.0 s: the initial ego
/// state, then every pose as a state with zero velocity, acceleration and steering.
///
/// # Panics
/// If `relative_poses` holds more than [`NUM_POSES`] poses ([`crate::scene::validate_proposal`]
/// refuses such proposals first).
pub fn proposal_states(initial: &State, initial_time_us: i64, relative_poses: &[[f64; 3]]) -> [State; NUM_STATES] {
    assert!(relative_poses.len() <= NUM_POSES, "a proposal has at most {NUM_POSES} poses");
    let transform = RelativeToAbsolute::new([initial[idx::X], initial[idx::Y], initial[idx::HEADING]]);
    let interval = 0.1;
    // On the stack: this runs once per proposal, tens of thousands of times per scene.
    let mut trajectory = [TimedState { time_us: 0, state: [0.0; STATE_SIZE] }; NUM_STATES];
    // nuPlan's interpolated trajectory carries pose, velocity, acceleration and steering angle;
    // steering rate and angular velocity / acceleration come back as 0.
    let mut first = *initial;
    first[idx::STEERING_RATE] = 0.0;
    first[idx::ANGULAR_VELOCITY] = 0.0;
    first[idx::ANGULAR_ACCELERATION] = 0.0;
    trajectory[0] = TimedState { time_us: initial_time_us, state: first };
    let initial_time_s = initial_time_us as f64 * 1e-6;
    for (k, relative) in relative_poses.iter().enumerate() {
        let pose = transform.apply(relative);
        // nuPlan's `_get_fixed_timesteps`: arange(0, horizon, dt) + dt + the start time in
        // seconds, then `TimePoint(int(t · 1e6))`.
        let t = (k as f64 * interval + interval) + initial_time_s;
        let slot = &mut trajectory[k + 1];
        slot.time_us = (t * 1e6) as i64;
        slot.state[idx::X] = pose[0];
        slot.state[idx::Y] = pose[1];
        slot.state[idx::HEADING] = pose[2];
    }
    sample_41(&trajectory[..relative_poses.len() + 1], initial_time_us)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A proposal without poses is the initial state held (steering rate and angular terms
    /// zeroed, as every interpolated state has them), not a panic.
    #[test]
    fn a_one_state_trajectory_samples_as_that_state() {
        let mut ego = [0.5; STATE_SIZE];
        ego[idx::HEADING] = 0.3;
        let states = proposal_states(&ego, 7_000_000, &[]);
        let mut held = ego;
        held[idx::STEERING_RATE] = 0.0;
        held[idx::ANGULAR_VELOCITY] = 0.0;
        held[idx::ANGULAR_ACCELERATION] = 0.0;
        assert!(states.iter().all(|s| *s == held));
    }
}
