//! From a trajectory to the 41 states the tracker follows (`docs/spec/pdm.md` §2): ego-frame poses
//! to the global frame, nuPlan's `InterpolatedTrajectory` sampled at 0.0 … 4.0 s.

use crate::state::{NUM_POSES, NUM_STATES, STATE_SIZE, State, idx};
use crate::trig;

/// The pose the tracker follows: x, y, heading.
pub type Pose = [f64; 3];

/// A timed value of an interpolated trajectory: a full state, or only its pose.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Timed<T> {
    pub time_us: i64,
    pub value: T,
}

/// A timed state of an interpolated trajectory.
pub type TimedState = Timed<State>;

/// What nuPlan's `InterpolatedTrajectory` interpolates: every field linearly, the heading by
/// the shortest angle (as its `AngularInterpolator` does on unwrapped angles). A pose is
/// interpolated by the same arithmetic as the state it is part of, so sampling poses gives
/// the samples' poses bit for bit.
pub trait Interpolated: Copy {
    fn lerp(a: &Self, b: &Self, f: f64) -> Self;
}

#[inline]
fn lerp_heading(a: f64, b: f64, f: f64) -> f64 {
    let mut headings = [a, b];
    crate::state::unwrap(&mut headings);
    crate::state::normalize_angle(headings[0] + f * (headings[1] - headings[0]))
}

impl Interpolated for State {
    fn lerp(a: &Self, b: &Self, f: f64) -> Self {
        let mut out = [0.0; STATE_SIZE];
        #[allow(clippy::needless_range_loop)]
        for i in 0..STATE_SIZE {
            out[i] = a[i] + f * (b[i] - a[i]);
        }
        out[idx::HEADING] = lerp_heading(a[idx::HEADING], b[idx::HEADING], f);
        out
    }
}

impl Interpolated for Pose {
    fn lerp(a: &Self, b: &Self, f: f64) -> Self {
        [a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1]), lerp_heading(a[2], b[2], f)]
    }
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
        Self { origin, cos: trig::cos(origin[2]), sin: trig::sin(origin[2]) }
    }

    #[inline]
    fn apply(&self, r: &[f64; 3]) -> [f64; 3] {
        self.apply_with(r, relative_cos_sin(r))
    }

    /// [`Self::apply`] given the cos and sin of the relative heading.
    #[inline]
    fn apply_with(&self, r: &[f64; 3], relative_cos_sin: (f64, f64)) -> [f64; 3] {
        let [x, y] = self.position(r);
        let (m10, m00) = self.rotation_sin_cos(relative_cos_sin);
        [x, y, trig::atan2(m10, m00)]
    }

    /// The position of the relative pose `r`.
    #[inline]
    fn position(&self, r: &[f64; 3]) -> [f64; 2] {
        let (c, s, origin) = (self.cos, self.sin, self.origin);
        [c * r[0] + -s * r[1] + origin[0], s * r[0] + c * r[1] + origin[1]]
    }

    /// The first column of the composed rotation, (m10, m00): the sin and cos of the absolute
    /// heading, up to the rounding of the product.
    #[inline]
    fn rotation_sin_cos(&self, (cr, sr): (f64, f64)) -> (f64, f64) {
        let (c, s) = (self.cos, self.sin);
        (s * cr + c * sr, c * cr + -s * sr)
    }
}

/// The sin and cos of the headings of a proposal's first 40 tracker-input poses, for a plan
/// whose samples fall on the knots ([`SamplingPlan::samples_on_knots`]): the initial
/// heading's from libm, then each pose's from the rotation the transform out of the ego's
/// frame composes (nuPlan's 3 × 3 product, whose atan2 is the pose's heading), so without a
/// call to libm. The rotation's column has norm 1 to within an ulp or two, so these differ
/// from libm's sin and cos of the heading by rounding only; the tracker reads them for the
/// lateral error, where such a difference moves nothing beyond 1e-15 (proposals fitted in
/// the scene's frame take libm's, [`crate::simulate::GivenReference`]).
pub fn knot_headings_sin_cos(initial: &State, relative_cos_sin: &RelativeCosSin, out: &mut [(f64, f64); NUM_POSES]) {
    let transform = RelativeToAbsolute::new([initial[idx::X], initial[idx::Y], initial[idx::HEADING]]);
    out[0] = trig::sin_cos(initial[idx::HEADING]);
    for (slot, cos_sin) in out[1..].iter_mut().zip(relative_cos_sin) {
        *slot = transform.rotation_sin_cos(*cos_sin);
    }
}

/// The cos and sin of a relative pose's heading, as the transform out of the origin's frame
/// takes them.
#[inline]
fn relative_cos_sin(r: &[f64; 3]) -> (f64, f64) {
    (trig::cos(r[2]), trig::sin(r[2]))
}

/// The cos and sin of each relative heading of a proposal: all the transform to a scene's
/// frame needs of it that does not depend on the scene, so a vocabulary computes them once
/// ([`crate::vocab::Vocabulary`]) instead of once per scene. Slots past the proposal's poses
/// are (1, 0) and unread.
pub type RelativeCosSin = [(f64, f64); NUM_POSES];

/// [`RelativeCosSin`] of `relative_poses`.
pub fn relative_headings_cos_sin(relative_poses: &[[f64; 3]]) -> RelativeCosSin {
    std::array::from_fn(|k| relative_poses.get(k).map_or((1.0, 0.0), relative_cos_sin))
}

/// The value at `time_us` between two knots.
#[inline]
fn interpolate<T: Interpolated>(a: &Timed<T>, b: &Timed<T>, time_us: i64) -> T {
    if time_us == a.time_us {
        return a.value;
    }
    if time_us == b.time_us {
        return b.value;
    }
    let f = (time_us - a.time_us) as f64 / (b.time_us - a.time_us) as f64;
    T::lerp(&a.value, &b.value, f)
}

/// Samples an interpolated trajectory at `t0 + k · 0.1 s`, k = 0 … 40, with NAVSIM's
/// µs rounding (`int(t · 1e6)`) and clipping to the trajectory's span.
pub fn sample_41(trajectory: &[TimedState], t0_us: i64) -> [State; NUM_STATES] {
    let mut out = [[0.0; STATE_SIZE]; NUM_STATES];
    sample_into(trajectory, t0_us, &mut out);
    out
}

/// [`sample_41`] for any number of 0.1 s steps (one per slot of `out`), of states or poses.
/// The trajectory's times increase, as nuPlan's interpolated trajectory requires.
pub fn sample_into<T: Interpolated>(trajectory: &[Timed<T>], t0_us: i64, out: &mut [T]) {
    let last = trajectory.len() - 1;
    if last == 0 {
        // A single knot: every sample is its value.
        out.fill(trajectory[0].value);
        return;
    }
    let (start, end) = (trajectory[0].time_us, trajectory[last].time_us);
    let t0_s = t0_us as f64 * 1e-6;
    sample_at(trajectory, (0..out.len()).map(|k| sample_time_us(t0_s, k, start, end)), out);
}

/// The time of sample `k` of [`sample_into`]: `t0 + k · 0.1 s` in µs as NAVSIM rounds it,
/// clipped to the trajectory's span.
#[inline]
fn sample_time_us(t0_s: f64, k: usize, start: i64, end: i64) -> i64 {
    let t_s = k as f64 * 0.1 + t0_s;
    ((t_s * 1e6) as i64).clamp(start, end)
}

/// Samples a trajectory of at least two knots at non-decreasing times within its span.
#[inline]
fn sample_at<T: Interpolated>(trajectory: &[Timed<T>], times_us: impl Iterator<Item = i64>, out: &mut [T]) {
    let last = trajectory.len() - 1;
    // The knot after each sample time: the first state at or after it, at least the second
    // and at most the last (a search over the times). The sample times never decrease, so the
    // walk resumes where the previous sample's ended.
    let mut hi = 1;
    for (slot, t_us) in out.iter_mut().zip(times_us) {
        while hi < last && trajectory[hi].time_us < t_us {
            hi += 1;
        }
        *slot = interpolate(&trajectory[hi - 1], &trajectory[hi], t_us);
    }
}

/// The time of knot `k + 1` of a proposal's interpolated trajectory (its pose `k`): nuPlan's
/// `_get_fixed_timesteps`, arange(0, horizon, dt) + dt + the start time in seconds, then
/// `TimePoint(int(t · 1e6))`.
#[inline]
fn knot_time_us(initial_time_s: f64, k: usize) -> i64 {
    let interval = 0.1;
    let t = (k as f64 * interval + interval) + initial_time_s;
    (t * 1e6) as i64
}

/// Where the 41 tracker-input samples of a 40-pose proposal fall among its knots, for one start
/// time: every knot's and every sample's time, in µs after the start. Interpolation reads only
/// differences of these times, so two start times with the same plan sample every proposal by
/// the same fractions, and what depends on a proposal's sampled poses in its own frame (its
/// reference fit, [`relative_tracker_poses`]) is the same for both. Start times round
/// differently when they are large (µs since an epoch), so plans differ between scenes; within
/// a generated pool's scenes they are one.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct SamplingPlan {
    knot_offsets_us: [i64; NUM_STATES],
    sample_offsets_us: [i64; NUM_STATES],
}

impl SamplingPlan {
    /// Whether every sample falls on a knot (sample k at knot k), so the tracker input's
    /// poses are the knots' own: true for start times that round evenly, 0 among them.
    pub fn samples_on_knots(&self) -> bool {
        self.sample_offsets_us == self.knot_offsets_us
    }

    /// The plan of a proposal whose first knot (the initial state) is at `initial_time_us`.
    pub fn at(initial_time_us: i64) -> Self {
        let initial_time_s = initial_time_us as f64 * 1e-6;
        let knot_offsets_us = std::array::from_fn(|knot| match knot {
            0 => 0,
            _ => knot_time_us(initial_time_s, knot - 1) - initial_time_us,
        });
        let end = initial_time_us + knot_offsets_us[NUM_POSES];
        let sample_offsets_us =
            std::array::from_fn(|k| sample_time_us(initial_time_s, k, initial_time_us, end) - initial_time_us);
        Self { knot_offsets_us, sample_offsets_us }
    }
}

/// A 40-pose proposal's tracker-input poses in its own frame: the samples of `plan` of the
/// trajectory that starts at the origin (0, 0, 0) and passes through the proposal's relative
/// poses. The same interpolation as [`proposal_poses`] of the same proposal from an ego state
/// whose start time has this plan, only without the transform to the ego's frame: each pose
/// is that pose moved into the ego's frame, up to rounding.
pub fn relative_tracker_poses(plan: &SamplingPlan, relative_poses: &[[f64; 3]; NUM_POSES]) -> [Pose; NUM_STATES] {
    let knots: [Timed<Pose>; NUM_STATES] = std::array::from_fn(|knot| Timed {
        time_us: plan.knot_offsets_us[knot],
        value: if knot == 0 { [0.0; 3] } else { relative_poses[knot - 1] },
    });
    let mut out = [[0.0; 3]; NUM_STATES];
    sample_at(&knots, plan.sample_offsets_us.into_iter(), &mut out);
    out
}

/// The knots of a proposal's interpolated trajectory: `first` at the initial time, then each
/// relative pose in the global frame at 0.1 … 4.0 s, made a knot value by `value`. Slots past
/// the proposal's poses hold `first` and are not part of the trajectory.
///
/// # Panics
/// If `relative_poses` holds more than [`NUM_POSES`] poses ([`crate::scene::validate_proposal`]
/// refuses such proposals first).
#[inline]
fn proposal_knots<T: Copy>(
    initial: &State,
    initial_time_us: i64,
    relative_poses: &[[f64; 3]],
    relative_cos_sin: impl Fn(usize, &[f64; 3]) -> (f64, f64),
    first: T,
    value: impl Fn(Pose) -> T,
) -> [Timed<T>; NUM_STATES] {
    assert!(relative_poses.len() <= NUM_POSES, "a proposal has at most {NUM_POSES} poses");
    let transform = RelativeToAbsolute::new([initial[idx::X], initial[idx::Y], initial[idx::HEADING]]);
    let initial_time_s = initial_time_us as f64 * 1e-6;
    // On the stack: this runs once per proposal, tens of thousands of times per scene.
    let mut knots = [Timed { time_us: initial_time_us, value: first }; NUM_STATES];
    for (k, relative) in relative_poses.iter().enumerate() {
        let pose = transform.apply_with(relative, relative_cos_sin(k, relative));
        knots[k + 1] = Timed { time_us: knot_time_us(initial_time_s, k), value: value(pose) };
    }
    knots
}

/// The tracker input for a proposal of 40 ego-frame poses at 0.1 … 4.0 s: the initial ego
/// state, then every pose as a state with zero velocity, acceleration and steering.
///
/// # Panics
/// If `relative_poses` holds more than [`NUM_POSES`] poses ([`crate::scene::validate_proposal`]
/// refuses such proposals first).
pub fn proposal_states(initial: &State, initial_time_us: i64, relative_poses: &[[f64; 3]]) -> [State; NUM_STATES] {
    // nuPlan's interpolated trajectory carries pose, velocity, acceleration and steering angle;
    // steering rate and angular velocity / acceleration come back as 0.
    let mut first = *initial;
    first[idx::STEERING_RATE] = 0.0;
    first[idx::ANGULAR_VELOCITY] = 0.0;
    first[idx::ANGULAR_ACCELERATION] = 0.0;
    let knots = proposal_knots(
        initial,
        initial_time_us,
        relative_poses,
        |_, r| relative_cos_sin(r),
        first,
        |pose| {
            let mut state = [0.0; STATE_SIZE];
            state[idx::X] = pose[0];
            state[idx::Y] = pose[1];
            state[idx::HEADING] = pose[2];
            state
        },
    );
    sample_41(&knots[..relative_poses.len() + 1], initial_time_us)
}

/// The poses of [`proposal_states`] (x, y and heading of each state, the same bits): all the
/// tracker follows ([`crate::simulate::simulate_poses_with_headings`]), at a fraction of the
/// cost of whole states.
///
/// # Panics
/// As [`proposal_states`].
pub fn proposal_poses(initial: &State, initial_time_us: i64, relative_poses: &[[f64; 3]]) -> [Pose; NUM_STATES] {
    poses_of_knots(initial, initial_time_us, relative_poses, |_, r| relative_cos_sin(r))
}

/// [`proposal_poses`] given the relative headings' cos and sin
/// ([`relative_headings_cos_sin`] of `relative_poses`): the same bits.
///
/// # Panics
/// As [`proposal_states`].
pub fn proposal_poses_with(
    initial: &State,
    initial_time_us: i64,
    relative_poses: &[[f64; 3]],
    cos_sin: &RelativeCosSin,
) -> [Pose; NUM_STATES] {
    let mut out = [[0.0; 3]; NUM_STATES];
    proposal_poses_into(
        initial,
        initial_time_us,
        &SamplingPlan::at(initial_time_us),
        relative_poses,
        cos_sin,
        &mut out,
    );
    out
}

/// [`proposal_poses_with`] into `out`, given the start time's plan (`SamplingPlan::at
/// (initial_time_us)`).
///
/// Where every sample falls on its knot (most start times, [`SamplingPlan::samples_on_knots`])
/// and the proposal has all 40 poses, the samples are the knots' poses themselves: the
/// interpolation returns a knot's value at the knot's own time, so the knots' times and the
/// walk among them are skipped, with the same bits.
///
/// # Panics
/// As [`proposal_states`].
pub fn proposal_poses_into(
    initial: &State,
    initial_time_us: i64,
    plan: &SamplingPlan,
    relative_poses: &[[f64; 3]],
    cos_sin: &RelativeCosSin,
    out: &mut [Pose; NUM_STATES],
) {
    debug_assert_eq!(*plan, SamplingPlan::at(initial_time_us));
    let first = [initial[idx::X], initial[idx::Y], initial[idx::HEADING]];
    if plan.samples_on_knots() && relative_poses.len() == NUM_POSES {
        let transform = RelativeToAbsolute::new(first);
        out[0] = first;
        // Four poses at a time, their headings' atan2 in lanes ([`trig::lanes`], the same bits).
        for ((slots, relative), cos_sin) in
            out[1..].chunks_exact_mut(4).zip(relative_poses.chunks_exact(4)).zip(cos_sin.chunks_exact(4))
        {
            let mut m10 = [0.0; 4];
            let mut m00 = [0.0; 4];
            for l in 0..4 {
                let [x, y] = transform.position(&relative[l]);
                slots[l] = [x, y, 0.0];
                (m10[l], m00[l]) = transform.rotation_sin_cos(cos_sin[l]);
            }
            let headings = trig::lanes::atan2(&m10, &m00);
            for (slot, heading) in slots.iter_mut().zip(headings) {
                slot[2] = heading;
            }
        }
        return;
    }
    let knots = proposal_knots(initial, initial_time_us, relative_poses, |k, _| cos_sin[k], first, |pose| pose);
    sample_into(&knots[..relative_poses.len() + 1], initial_time_us, out);
}

#[inline]
fn poses_of_knots(
    initial: &State,
    initial_time_us: i64,
    relative_poses: &[[f64; 3]],
    relative_cos_sin: impl Fn(usize, &[f64; 3]) -> (f64, f64),
) -> [Pose; NUM_STATES] {
    let first = [initial[idx::X], initial[idx::Y], initial[idx::HEADING]];
    let knots = proposal_knots(initial, initial_time_us, relative_poses, relative_cos_sin, first, |pose| pose);
    let mut out = [[0.0; 3]; NUM_STATES];
    sample_into(&knots[..relative_poses.len() + 1], initial_time_us, &mut out);
    out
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
        assert!(proposal_poses(&ego, 7_000_000, &[]).iter().all(|p| *p == [0.5, 0.5, 0.3]));
    }

    /// A proposal's poses are its states' poses, bit for bit, with and without the cached
    /// relative headings' cos and sin: on the whole Hydra vocabulary
    /// from an ego at a µs time that makes knots and samples fall apart, and at two where the
    /// samples fall on the knots (where the cached path skips the interpolation).
    #[test]
    fn poses_are_the_states_poses() {
        let vocab = crate::vocab::hydra_8192();
        let mut ego = [0.0; STATE_SIZE];
        (ego[idx::X], ego[idx::Y], ego[idx::HEADING], ego[idx::VX]) = (312.7, -45.1, 3.1, 7.0);
        assert!(SamplingPlan::at(0).samples_on_knots() && !SamplingPlan::at(1_000_001).samples_on_knots());
        for time_us in [0, 1_234_567_891, 1_000_001] {
            for proposal in vocab.iter().step_by(5) {
                let (states, poses) =
                    (proposal_states(&ego, time_us, proposal), proposal_poses(&ego, time_us, proposal));
                let cached = proposal_poses_with(&ego, time_us, proposal, &relative_headings_cos_sin(proposal));
                for ((s, p), c) in states.iter().zip(&poses).zip(&cached) {
                    let pose = [s[idx::X], s[idx::Y], s[idx::HEADING]];
                    assert_eq!(pose.map(f64::to_bits), p.map(f64::to_bits));
                    assert_eq!(c.map(f64::to_bits), p.map(f64::to_bits));
                }
            }
        }
    }

    /// A proposal's poses in its own frame are its poses from an ego at the origin: x and y
    /// bit for bit (the transform out of the origin's frame is exact), the heading to
    /// atan2's rounding; at start times whose samples fall on the knots and apart from them.
    #[test]
    fn relative_poses_are_the_poses_from_the_origin() {
        let vocab = crate::vocab::hydra_8192();
        let origin = [0.0; STATE_SIZE];
        let plans: Vec<i64> = vec![0, 1_234_567_891, 1_666_000_000_123_457];
        assert_ne!(SamplingPlan::at(plans[0]), SamplingPlan::at(plans[2]));
        assert_eq!(SamplingPlan::at(0), SamplingPlan::at(10_000_000));
        assert_ne!(SamplingPlan::at(0), SamplingPlan::at(2_000_000));
        for time_us in plans {
            let plan = SamplingPlan::at(time_us);
            for proposal in vocab.iter().step_by(9) {
                let from_origin = proposal_poses(&origin, time_us, proposal);
                let own = relative_tracker_poses(&plan, proposal);
                for (a, b) in from_origin.iter().zip(&own) {
                    assert_eq!([a[0], a[1]].map(f64::to_bits), [b[0], b[1]].map(f64::to_bits), "{time_us}");
                    assert!((a[2] - b[2]).abs() < 1e-15, "{time_us}: {} vs {}", a[2], b[2]);
                }
            }
        }
    }
}
