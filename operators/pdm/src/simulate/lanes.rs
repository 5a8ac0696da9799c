//! The LQR tracker and the kinematic bicycle model, stepping `L` proposals in lockstep.
//!
//! Every proposal of a batch starts from the same ego state and runs the same 40 steps, so the
//! arithmetic of one step is the same for all of them: here it is written once over `L` lanes,
//! a value per proposal in each `[f64; L]`, and the compiler turns the lane loops into vector
//! instructions. A step's chain of dependent operations (the horizon's composition, the
//! bicycle's integration) then advances `L` proposals at the latency of one.
//!
//! Each lane does exactly the operations, in exactly the order, of a proposal simulated alone:
//! `L = 1` is the single-proposal simulator, and a lane's states are the same bits whatever
//! else shares its batch. Branches become selects (both sides computed, one kept per lane),
//! and the sines, cosines and tangents are [`trig::lanes`]' (each lane the scalar function's
//! bits).

use super::{M, ReferenceFit, SIM_DT, Simulated, SimulatorConfig, TRACKER_DT};
use crate::state::{NUM_POSES, NUM_STATES, STATE_SIZE, State, idx, normalize_angle_fast, principal_value};
use crate::trajectory::Pose;
use crate::trig;

/// One value per lane.
type Lanes<const L: usize> = [f64; L];

/// The lanes' values of `value(lane)`.
#[inline(always)]
fn per_lane<const L: usize>(mut value: impl FnMut(usize) -> f64) -> Lanes<L> {
    let mut out = [0.0; L];
    for (lane, slot) in out.iter_mut().enumerate() {
        *slot = value(lane);
    }
    out
}

/// What one lane's proposal gives the tracker: its 41 poses, the sin and cos of the first 40
/// headings, and the reference velocity and curvature profiles fitted to it.
pub(super) struct Reference<'a> {
    pub poses: &'a [Pose; NUM_STATES],
    pub sin_cos: &'a [(f64, f64); M],
    pub fit: &'a ReferenceFit,
}

/// The fields of the current state the next step reads, per lane, with the trigonometry of the
/// state that the bicycle model computed for it.
#[derive(Clone, Copy)]
struct Carried<const L: usize> {
    x: Lanes<L>,
    y: Lanes<L>,
    heading: Lanes<L>,
    speed: Lanes<L>,
    accel: Lanes<L>,
    steering: Lanes<L>,
    angular_velocity: Lanes<L>,
    heading_sin: Lanes<L>,
    heading_cos: Lanes<L>,
    steering_tan: Lanes<L>,
}

impl<const L: usize> Carried<L> {
    fn initial(state: &State) -> Self {
        let (sin, cos) = trig::sin_cos(state[idx::HEADING]);
        Self {
            x: [state[idx::X]; L],
            y: [state[idx::Y]; L],
            heading: [state[idx::HEADING]; L],
            speed: [state[idx::VX]; L],
            accel: [state[idx::AX]; L],
            steering: [state[idx::STEERING_ANGLE]; L],
            angular_velocity: [state[idx::ANGULAR_VELOCITY]; L],
            heading_sin: [sin; L],
            heading_cos: [cos; L],
            steering_tan: [trig::tan(state[idx::STEERING_ANGLE]); L],
        }
    }
}

/// Simulates `L` proposals from `initial`: lane `l`'s 41 states and the sin and cos of each
/// state's heading into `out[l]`.
pub(super) fn simulate<const L: usize>(
    initial: &State,
    references: &[Reference; L],
    config: &SimulatorConfig,
    wheel_base: f64,
    out: &mut [Simulated; L],
) {
    let mut carried = Carried::<L>::initial(initial);
    for (states, _) in out.iter_mut() {
        states[0] = *initial;
    }
    for k in 0..NUM_POSES {
        for (lane, (_, headings)) in out.iter_mut().enumerate() {
            headings[k] = (carried.heading_sin[lane], carried.heading_cos[lane]);
        }
        let (accel_cmd, steering_rate_cmd) = track(k, &carried, references, config, wheel_base);
        let (next, next_states) = propagate(&carried, accel_cmd, steering_rate_cmd, config, wheel_base);
        for ((states, _), state) in out.iter_mut().zip(next_states) {
            states[k + 1] = state;
        }
        carried = next;
    }
    for (lane, (_, headings)) in out.iter_mut().enumerate() {
        headings[NUM_POSES] = (carried.heading_sin[lane], carried.heading_cos[lane]);
    }
}

/// One LQR step: each lane's acceleration and steering-rate commands at iteration `k`.
fn track<const L: usize>(
    k: usize,
    state: &Carried<L>,
    references: &[Reference; L],
    config: &SimulatorConfig,
    wheel_base: f64,
) -> (Lanes<L>, Lanes<L>) {
    let dt = TRACKER_DT;
    let horizon = config.tracking_horizon;
    let r = (k + horizon).min(M - 1);
    let x_error = per_lane::<L>(|l| state.x[l] - references[l].poses[k][0]);
    let y_error = per_lane::<L>(|l| state.y[l] - references[l].poses[k][1]);
    let lateral_error = per_lane::<L>(|l| {
        let (sin_ref, cos_ref) = references[l].sin_cos[k];
        -x_error[l] * sin_ref + y_error[l] * cos_ref
    });
    let heading_error = per_lane::<L>(|l| normalize_angle_fast(state.heading[l] - references[l].poses[k][2]));
    let v = state.speed;
    let v_ref = per_lane::<L>(|l| references[l].fit.velocity[r]);

    let b_lon = horizon as f64 * dt;
    let inverse = -1.0 / (b_lon * config.q_longitudinal * b_lon + config.r_longitudinal);
    let accel = per_lane::<L>(|l| {
        let error = 1.0 * v[l] + 0.0 - v_ref[l];
        inverse * b_lon * config.q_longitudinal * error
    });

    // Lateral: compose the affine dynamics of the horizon, x_N = A x_0 + B u + g. Every S is
    // unit upper-triangular, so A = S_{N-1} ⋯ S_0 is too and only its three entries above the
    // diagonal change: S applied to A's columns leaves column 0 at e_0, takes column 1 to
    // (a01 + s01, 1, 0) and column 2 to (a02 + s01·a12, a12 + s12, 1), the same values the full
    // product gives (the other terms are exact multiplications by 0 and 1).
    let (mut a01, mut a02, mut a12) = ([0.0; L], [0.0; L], [0.0; L]);
    let mut bm = [[0.0; L]; 3];
    let mut g = [[0.0; L]; 3];
    let mut v_j = v;
    let mut cumulative = [0.0; L];
    for j in 0..horizon {
        if j > 0 {
            for l in 0..L {
                cumulative[l] += accel[l] * dt;
                v_j[l] = v[l] + cumulative[l];
            }
        }
        let kappa_at = if k + j < r { k + j } else { r };
        for l in 0..L {
            let kappa = references[l].fit.curvature[kappa_at];
            let s01 = v_j[l] * dt;
            let s12 = v_j[l] * dt / wheel_base;
            let affine = -v_j[l] * kappa * dt;
            // S = [[1, s01, 0], [0, 1, s12], [0, 0, 1]] applied to B's and g's columns.
            a01[l] += s01;
            a02[l] += s01 * a12[l];
            a12[l] += s12;
            let b = [bm[0][l] + s01 * bm[1][l], bm[1][l] + s12 * bm[2][l], bm[2][l]];
            (bm[0][l], bm[1][l], bm[2][l]) = (b[0], b[1], b[2] + dt);
            let c = [g[0][l] + s01 * g[1][l], g[1][l] + s12 * g[2][l], g[2][l]];
            (g[0][l], g[1][l], g[2][l]) = (c[0], c[1] + affine, c[2]);
        }
    }
    let q = config.q_lateral;
    let steering_rate = per_lane::<L>(|l| {
        let a = [[1.0, a01[l], a02[l]], [0.0, 1.0, a12[l]], [0.0, 0.0, 1.0]];
        let x0 = [lateral_error[l], heading_error[l], state.steering[l]];
        let mut e = [0.0; 3];
        for (i, ei) in e.iter_mut().enumerate() {
            *ei = a[i][0] * x0[0] + a[i][1] * x0[1] + a[i][2] * x0[2] + g[i][l];
        }
        e[1] = normalize_angle_fast(e[1]);
        e[2] = normalize_angle_fast(e[2]);
        let b = [bm[0][l], bm[1][l], bm[2][l]];
        let btq = [b[0] * q[0], b[1] * q[1], b[2] * q[2]];
        let inv = -1.0 / (btq[0] * b[0] + btq[1] * b[1] + btq[2] * b[2] + config.r_lateral);
        let tail = btq[0] * e[0] + btq[1] * e[1] + btq[2] * e[2];
        inv * tail
    });

    // Near a stop on both sides the tracker only brakes proportionally and does not steer.
    let mut accel_cmd = accel;
    let mut steering_rate_cmd = steering_rate;
    for l in 0..L {
        if v_ref[l] <= config.stopping_velocity && v[l] <= config.stopping_velocity {
            accel_cmd[l] = -config.stopping_proportional_gain * (v[l] - v_ref[l]);
            steering_rate_cmd[l] = 0.0;
        }
    }
    (accel_cmd, steering_rate_cmd)
}

/// One kinematic-bicycle step of every lane: the carried fields of the next states and the
/// next states themselves.
fn propagate<const L: usize>(
    state: &Carried<L>,
    accel_cmd: Lanes<L>,
    steering_rate_cmd: Lanes<L>,
    config: &SimulatorConfig,
    wheel_base: f64,
) -> (Carried<L>, [State; L]) {
    let dt = SIM_DT;
    let accel_gain = dt / (dt + config.accel_time_constant);
    let steering_gain = dt / (dt + config.steering_angle_time_constant);
    let updated_accel = per_lane::<L>(|l| accel_gain * (accel_cmd[l] - state.accel[l]) + state.accel[l]);
    let updated_steering_rate = per_lane::<L>(|l| {
        let steering = state.steering[l];
        let ideal_steering = dt * steering_rate_cmd[l] + steering;
        let updated_steering = steering_gain * (ideal_steering - steering) + steering;
        (updated_steering - steering) / dt
    });
    let v = state.speed;
    let x = per_lane::<L>(|l| state.x[l] + v[l] * state.heading_cos[l] * dt);
    let y = per_lane::<L>(|l| state.y[l] + v[l] * state.heading_sin[l] * dt);
    let heading = per_lane::<L>(|l| principal_value(state.heading[l] + v[l] * state.steering_tan[l] / wheel_base * dt));
    let speed = per_lane::<L>(|l| v[l] + updated_accel[l] * dt);
    let max = config.max_steering_angle;
    let steering = per_lane::<L>(|l| (state.steering[l] + updated_steering_rate[l] * dt).clamp(-max, max));
    let steering_tan = trig::lanes::tan(&steering);
    let angular_velocity = per_lane::<L>(|l| speed[l] * steering_tan[l] / wheel_base);
    let angular_accel = per_lane::<L>(|l| (angular_velocity[l] - state.angular_velocity[l]) / dt);
    let (heading_sin, heading_cos) = trig::lanes::sin_cos(&heading);
    let states = std::array::from_fn(|l| {
        let mut s = [0.0; STATE_SIZE];
        s[idx::X] = x[l];
        s[idx::Y] = y[l];
        s[idx::HEADING] = heading[l];
        s[idx::VX] = speed[l];
        s[idx::VY] = 0.0;
        s[idx::AX] = updated_accel[l];
        s[idx::AY] = 0.0;
        s[idx::STEERING_ANGLE] = steering[l];
        s[idx::STEERING_RATE] = updated_steering_rate[l];
        s[idx::ANGULAR_VELOCITY] = angular_velocity[l];
        s[idx::ANGULAR_ACCELERATION] = angular_accel[l];
        s
    });
    let next = Carried {
        x,
        y,
        heading,
        speed,
        accel: updated_accel,
        steering,
        angular_velocity,
        heading_sin,
        heading_cos,
        steering_tan,
    };
    (next, states)
}
