//! The PDM simulator (spec `pdm.md` §3): nuPlan's batched LQR tracker with its regularised
//! reference fit, and the kinematic bicycle model with its actuator lags and limits. Each
//! proposal of 41 poses becomes 41 simulated states.
//!
//! The two least-squares fits NAVSIM solves with `pinv` of a 40 × 40 matrix per proposal are
//! solved here by Cholesky on the same normal equations, built in O(M²) from suffix sums
//! (the matrices are products of a triangular pattern and per-row weights). The equations are
//! symmetric positive definite, so both give the same solution up to rounding.

use crate::state::{NUM_POSES, NUM_STATES, State, Vehicle, idx, normalize_angle, principal_value};

/// The tracker's discretisation time, s (`discretization_time`).
pub const TRACKER_DT: f64 = 0.1;
/// The bicycle model's step: nuPlan takes it from two `TimePoint`s 100 000 µs apart, and
/// `time_s` is `time_us * 1e-6`, i.e. 0.09999999999999999.
pub const SIM_DT: f64 = 100_000.0 * 1e-6;

/// LQR and bicycle parameters (NAVSIM `batch_lqr.py` and `batch_kinematic_bicycle.py` defaults).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimulatorConfig {
    pub q_longitudinal: f64,
    pub r_longitudinal: f64,
    pub q_lateral: [f64; 3],
    pub r_lateral: f64,
    pub tracking_horizon: usize,
    pub jerk_penalty: f64,
    pub curvature_rate_penalty: f64,
    pub initial_curvature_penalty: f64,
    pub stopping_proportional_gain: f64,
    pub stopping_velocity: f64,
    pub max_steering_angle: f64,
    pub accel_time_constant: f64,
    pub steering_angle_time_constant: f64,
}

impl Default for SimulatorConfig {
    fn default() -> Self {
        Self {
            q_longitudinal: 10.0,
            r_longitudinal: 1.0,
            q_lateral: [1.0, 10.0, 0.0],
            r_lateral: 1.0,
            tracking_horizon: 10,
            jerk_penalty: 1e-4,
            curvature_rate_penalty: 1e-2,
            initial_curvature_penalty: 1e-10,
            stopping_proportional_gain: 0.5,
            stopping_velocity: 0.2,
            max_steering_angle: std::f64::consts::PI / 3.0,
            accel_time_constant: 0.2,
            steering_angle_time_constant: 0.05,
        }
    }
}

const M: usize = NUM_POSES;

/// Solves `N x = b` for a symmetric positive definite `N` (row-major M × M) in place.
fn cholesky_solve(n: &mut [f64; M * M], b: &mut [f64; M]) {
    for j in 0..M {
        let mut d = n[j * M + j];
        for k in 0..j {
            d -= n[j * M + k] * n[j * M + k];
        }
        let d = d.max(f64::MIN_POSITIVE).sqrt();
        n[j * M + j] = d;
        for i in j + 1..M {
            let mut s = n[i * M + j];
            for k in 0..j {
                s -= n[i * M + k] * n[j * M + k];
            }
            n[i * M + j] = s / d;
        }
    }
    for i in 0..M {
        let mut s = b[i];
        for k in 0..i {
            s -= n[i * M + k] * b[k];
        }
        b[i] = s / n[i * M + i];
    }
    for i in (0..M).rev() {
        let mut s = b[i];
        for k in i + 1..M {
            s -= n[k * M + i] * b[k];
        }
        b[i] = s / n[i * M + i];
    }
}

/// `initial + [0, cumsum(derivatives · dt)]`, as NAVSIM's profile integration.
fn integrate_profile(initial: f64, derivatives: &[f64], out: &mut [f64]) {
    out[0] = initial;
    let mut sum = 0.0;
    for (i, d) in derivatives.iter().enumerate() {
        sum += d * TRACKER_DT;
        out[i + 1] = initial + sum;
    }
}

/// The reference velocity and curvature profiles of one proposal (length 40 each).
pub fn reference_profiles(poses: &[[f64; 3]; NUM_STATES], config: &SimulatorConfig) -> ([f64; M], [f64; M]) {
    let dt = TRACKER_DT;
    let dt2 = dt * dt;
    let mut cos = [0.0; M];
    let mut sin = [0.0; M];
    let mut dx = [0.0; M];
    let mut dy = [0.0; M];
    let mut dheading = [0.0; M];
    for i in 0..M {
        cos[i] = poses[i][2].cos();
        sin[i] = poses[i][2].sin();
        dx[i] = poses[i + 1][0] - poses[i][0];
        dy[i] = poses[i + 1][1] - poses[i][1];
        dheading[i] = normalize_angle(poses[i + 1][2] - poses[i][2]);
    }
    let weight = |j: usize| if j == 0 { dt } else { dt2 };

    // Velocity fit: columns j of A hold w_j (cos, sin) in the rows i ≥ j, so AᵀA[j][k] =
    // w_j w_k Σ_{i ≥ max(j,k)} (cos² + sin²) and (Aᵀy)_j = w_j Σ_{i ≥ j} (cos dx + sin dy).
    let mut suffix_norm = [0.0; M + 1];
    let mut suffix_proj = [0.0; M + 1];
    for i in (0..M).rev() {
        suffix_norm[i] = suffix_norm[i + 1] + (cos[i] * cos[i] + sin[i] * sin[i]);
        suffix_proj[i] = suffix_proj[i + 1] + (cos[i] * dx[i] + sin[i] * dy[i]);
    }
    let mut n = [0.0; M * M];
    let mut b = [0.0; M];
    for j in 0..M {
        b[j] = weight(j) * suffix_proj[j];
        for k in 0..M {
            n[j * M + k] = weight(j) * weight(k) * suffix_norm[j.max(k)];
        }
    }
    // "Jerk" penalty λ RᵀR with R = [0 | D], D nuPlan's `_make_banded_difference_matrix(M − 2)`.
    // That helper writes `+I` one column right and then `−I` over the columns before the last,
    // which wipes every `+1` but the last row's: D is −1 on the diagonal plus one `+1` in its
    // bottom-right corner. The penalty is therefore a ridge on a_0 … a_{M−3} and a true
    // difference only for the last pair; reproduced as NAVSIM computes it.
    for r in 0..M - 2 {
        n[(r + 1) * M + (r + 1)] += config.jerk_penalty;
    }
    let (a, c) = (M - 2, M - 1);
    n[c * M + c] += config.jerk_penalty;
    n[a * M + c] -= config.jerk_penalty;
    n[c * M + a] -= config.jerk_penalty;
    cholesky_solve(&mut n, &mut b);
    let mut velocity = [0.0; M];
    integrate_profile(b[0], &b[1..], &mut velocity);

    // Curvature fit: A[i][0] = v_i dt, A[i][j] = v_i dt² for 1 ≤ j ≤ i.
    let mut suffix_v2 = [0.0; M + 1];
    let mut suffix_vy = [0.0; M + 1];
    for i in (0..M).rev() {
        suffix_v2[i] = suffix_v2[i + 1] + velocity[i] * velocity[i];
        suffix_vy[i] = suffix_vy[i + 1] + velocity[i] * dheading[i];
    }
    let mut n = [0.0; M * M];
    let mut b = [0.0; M];
    for j in 0..M {
        b[j] = weight(j) * suffix_vy[j];
        for k in 0..M {
            n[j * M + k] = weight(j) * weight(k) * suffix_v2[j.max(k)];
        }
        n[j * M + j] += if j == 0 { config.initial_curvature_penalty } else { config.curvature_rate_penalty };
    }
    cholesky_solve(&mut n, &mut b);
    let mut curvature = [0.0; M];
    integrate_profile(b[0], &b[1..], &mut curvature);
    (velocity, curvature)
}

/// One LQR step: the acceleration and steering-rate commands at iteration `k`.
#[allow(clippy::too_many_arguments)]
fn track(
    k: usize,
    state: &State,
    reference: &State,
    velocity: &[f64; M],
    curvature: &[f64; M],
    config: &SimulatorConfig,
    wheel_base: f64,
) -> (f64, f64) {
    let dt = TRACKER_DT;
    let horizon = config.tracking_horizon;
    let x_error = state[idx::X] - reference[idx::X];
    let y_error = state[idx::Y] - reference[idx::Y];
    let heading_ref = reference[idx::HEADING];
    let lateral_error = -x_error * heading_ref.sin() + y_error * heading_ref.cos();
    let heading_error = normalize_angle(state[idx::HEADING] - heading_ref);
    let v = state[idx::VX];
    let r = (k + horizon).min(M - 1);
    let v_ref = velocity[r];
    if v_ref <= config.stopping_velocity && v <= config.stopping_velocity {
        return (-config.stopping_proportional_gain * (v - v_ref), 0.0);
    }
    let b_lon = horizon as f64 * dt;
    let error = 1.0 * v + 0.0 - v_ref;
    let inverse = -1.0 / (b_lon * config.q_longitudinal * b_lon + config.r_longitudinal);
    let accel = inverse * b_lon * config.q_longitudinal * error;

    // Lateral: compose the affine dynamics of the horizon, x_N = A x_0 + B u + g.
    let mut a = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    let mut bm = [0.0; 3];
    let mut g = [0.0; 3];
    let mut v_j = v;
    let mut cumulative = 0.0;
    for j in 0..horizon {
        if j > 0 {
            cumulative += accel * dt;
            v_j = v + cumulative;
        }
        let kappa = if k + j < r { curvature[k + j] } else { curvature[r] };
        let s01 = v_j * dt;
        let s12 = v_j * dt / wheel_base;
        let affine = -v_j * kappa * dt;
        // S = [[1, s01, 0], [0, 1, s12], [0, 0, 1]].
        let apply = |m: [f64; 3]| [m[0] + s01 * m[1], m[1] + s12 * m[2], m[2]];
        for col in 0..3 {
            let column = apply([a[0][col], a[1][col], a[2][col]]);
            a[0][col] = column[0];
            a[1][col] = column[1];
            a[2][col] = column[2];
        }
        let nb = apply(bm);
        bm = [nb[0], nb[1], nb[2] + dt];
        let ng = apply(g);
        g = [ng[0], ng[1] + affine, ng[2]];
    }
    let x0 = [lateral_error, heading_error, state[idx::STEERING_ANGLE]];
    let mut e = [0.0; 3];
    for (i, ei) in e.iter_mut().enumerate() {
        *ei = a[i][0] * x0[0] + a[i][1] * x0[1] + a[i][2] * x0[2] + g[i];
    }
    e[1] = e[1].sin().atan2(e[1].cos());
    e[2] = e[2].sin().atan2(e[2].cos());
    let q = config.q_lateral;
    let btq = [bm[0] * q[0], bm[1] * q[1], bm[2] * q[2]];
    let inv = -1.0 / (btq[0] * bm[0] + btq[1] * bm[1] + btq[2] * bm[2] + config.r_lateral);
    let tail = btq[0] * e[0] + btq[1] * e[1] + btq[2] * e[2];
    (accel, inv * tail)
}

/// One kinematic-bicycle step.
fn propagate(state: &State, accel_cmd: f64, steering_rate_cmd: f64, config: &SimulatorConfig, wheel_base: f64) -> State {
    let dt = SIM_DT;
    let accel = state[idx::AX];
    let steering = state[idx::STEERING_ANGLE];
    let ideal_steering = dt * steering_rate_cmd + steering;
    let updated_accel = dt / (dt + config.accel_time_constant) * (accel_cmd - accel) + accel;
    let updated_steering = dt / (dt + config.steering_angle_time_constant) * (ideal_steering - steering) + steering;
    let updated_steering_rate = (updated_steering - steering) / dt;
    let v = state[idx::VX];
    let heading = state[idx::HEADING];
    let mut out = *state;
    out[idx::X] = state[idx::X] + v * heading.cos() * dt;
    out[idx::Y] = state[idx::Y] + v * heading.sin() * dt;
    out[idx::HEADING] = principal_value(heading + v * steering.tan() / wheel_base * dt);
    out[idx::VX] = v + updated_accel * dt;
    out[idx::VY] = 0.0;
    out[idx::STEERING_ANGLE] = (steering + updated_steering_rate * dt).clamp(-config.max_steering_angle, config.max_steering_angle);
    out[idx::ANGULAR_VELOCITY] = out[idx::VX] * out[idx::STEERING_ANGLE].tan() / wheel_base;
    out[idx::AX] = updated_accel;
    out[idx::AY] = 0.0;
    out[idx::ANGULAR_ACCELERATION] = (out[idx::ANGULAR_VELOCITY] - state[idx::ANGULAR_VELOCITY]) / dt;
    out[idx::STEERING_RATE] = updated_steering_rate;
    out
}

/// Simulates one proposal (41 tracker-input states) from the real initial ego state.
pub fn simulate(initial: &State, proposal: &[State; NUM_STATES], vehicle: &Vehicle, config: &SimulatorConfig) -> [State; NUM_STATES] {
    let mut poses = [[0.0; 3]; NUM_STATES];
    for (pose, s) in poses.iter_mut().zip(proposal) {
        *pose = [s[idx::X], s[idx::Y], s[idx::HEADING]];
    }
    let (velocity, curvature) = reference_profiles(&poses, config);
    let mut out = [[0.0; crate::state::STATE_SIZE]; NUM_STATES];
    out[0] = *initial;
    for k in 0..NUM_POSES {
        let (accel, steering_rate) = track(k, &out[k], &proposal[k], &velocity, &curvature, config, vehicle.wheel_base);
        out[k + 1] = propagate(&out[k], accel, steering_rate, config, vehicle.wheel_base);
    }
    out
}
