//! The PDM simulator (`docs/spec/pdm.md` §3): nuPlan's batched LQR tracker with its regularised
//! reference fit, and the kinematic bicycle model with its actuator lags and limits. Each
//! proposal of 41 poses becomes 41 simulated states.
//!
//! The two least-squares fits NAVSIM solves with `pinv` of a 40 × 40 matrix per proposal are
//! solved here by Cholesky on the same normal equations, built in O(M²) from suffix sums
//! (the matrices are products of a triangular pattern and per-row weights). The equations are
//! symmetric positive definite, so both give the same solution up to rounding.

use crate::state::{
    NUM_POSES, NUM_STATES, State, Vehicle, idx, normalize_angle_fast as normalize_angle, principal_value,
};
use crate::trajectory::Pose;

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
    /// Solve the curvature fit in O(M) where the speeds determine it well (see
    /// [`NEAR_STANDSTILL_SPEED_SUM`]); `false` always uses Cholesky on the normal matrix.
    pub fast_curvature_fit: bool,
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
            fast_curvature_fit: true,
        }
    }
}

const M: usize = NUM_POSES;

/// Below this Σ v_i² (m²/s² over the 40 reference velocities, i.e. a mean speed under about
/// 1.6 m/s) the curvature fit uses Cholesky instead of the O(M) solve.
pub const NEAR_STANDSTILL_SPEED_SUM: f64 = 100.0;

/// Dot product of two equally long slices with four accumulators (the order of the sum
/// differs from a plain loop only in rounding).
#[inline(always)]
fn dot(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().min(b.len());
    let (mut s0, mut s1, mut s2, mut s3) = (0.0, 0.0, 0.0, 0.0);
    let mut i = 0;
    while i + 4 <= n {
        s0 += a[i] * b[i];
        s1 += a[i + 1] * b[i + 1];
        s2 += a[i + 2] * b[i + 2];
        s3 += a[i + 3] * b[i + 3];
        i += 4;
    }
    while i < n {
        s0 += a[i] * b[i];
        i += 1;
    }
    (s0 + s1) + (s2 + s3)
}

/// Cholesky factor of a symmetric positive definite M × M matrix, in place: N = UᵀU with U
/// upper-triangular in N's upper triangle (row-major; the strict lower triangle is neither read
/// nor written). Right-looking, so each update is one contiguous row scaled and subtracted, a
/// loop the compiler vectorises; the order of the subtractions differs from a dot-product
/// (left-looking) factorisation in rounding only.
fn cholesky_factor(n: &mut [f64; M * M]) {
    for j in 0..M {
        let (done, trailing) = n.split_at_mut((j + 1) * M);
        let row_j = &mut done[j * M..];
        let d = row_j[j].max(f64::MIN_POSITIVE).sqrt();
        row_j[j] = d;
        for u in &mut row_j[j + 1..] {
            *u /= d;
        }
        let row_j = &*row_j;
        for (offset, row_i) in trailing.chunks_exact_mut(M).enumerate() {
            let i = j + 1 + offset;
            let u_ji = row_j[i];
            for (a, u) in row_i[i..].iter_mut().zip(&row_j[i..]) {
                *a -= u_ji * u;
            }
        }
    }
}

/// Solves UᵀU x = b in place for a factor from [`cholesky_factor`].
fn cholesky_substitute(u: &[f64; M * M], b: &mut [f64; M]) {
    // Uᵀ y = b, column by column: each solved entry is subtracted from the rest at once.
    for i in 0..M {
        let row = &u[i * M..(i + 1) * M];
        b[i] /= row[i];
        let y_i = b[i];
        for (rest, u_ik) in b[i + 1..].iter_mut().zip(&row[i + 1..]) {
            *rest -= y_i * u_ik;
        }
    }
    // U x = y, row by row.
    for i in (0..M).rev() {
        let row = &u[i * M..(i + 1) * M];
        b[i] = (b[i] - dot(&row[i + 1..], &b[i + 1..])) / row[i];
    }
}

/// The velocity fit's normal matrix AᵀA + λRᵀR does not depend on the proposal: column j of A
/// holds w_j (cos θ_i, sin θ_i) in the rows i ≥ j, so (AᵀA)_{jk} = w_j w_k Σ_{i ≥ max(j,k)}
/// (cos² + sin²) = w_j w_k (M − max(j, k)). Its Cholesky factor is computed once per
/// configuration. (NAVSIM forms the sum from the actual cos² + sin², which differs from 1 by
/// rounding only: the solutions agree to about 1e-13.)
fn velocity_factor(config: &SimulatorConfig) -> Box<[f64; M * M]> {
    let dt = TRACKER_DT;
    let weight = |j: usize| if j == 0 { dt } else { dt * dt };
    let mut n = Box::new([0.0; M * M]);
    for j in 0..M {
        for k in 0..M {
            n[j * M + k] = weight(j) * weight(k) * (M - j.max(k)) as f64;
        }
    }
    add_jerk_penalty(&mut n, config.jerk_penalty);
    cholesky_factor(&mut n);
    n
}

/// "Jerk" penalty λ RᵀR with R = [0 | D], D nuPlan's `_make_banded_difference_matrix(M − 2)`.
/// That helper writes `+I` one column right and then `−I` over the columns before the last,
/// which wipes every `+1` but the last row's: D is −1 on the diagonal plus one `+1` in its
/// bottom-right corner. The penalty is therefore a ridge on a_0 … a_{M−3} and a true difference
/// only for the last pair; reproduced as NAVSIM computes it.
fn add_jerk_penalty(n: &mut [f64; M * M], jerk_penalty: f64) {
    for r in 0..M - 2 {
        n[(r + 1) * M + (r + 1)] += jerk_penalty;
    }
    let (a, c) = (M - 2, M - 1);
    n[c * M + c] += jerk_penalty;
    n[a * M + c] -= jerk_penalty;
    n[c * M + a] -= jerk_penalty;
}

/// The velocity fit as one linear map: the reference velocities are `H c` with c_i = cos θ_i
/// dx_i + sin θ_i dy_i. The fit solves N x = W U c (U upper-triangular ones: the suffix sums,
/// W the row weights) against the proposal-independent normal matrix N and integrates x, so
/// H = J N⁻¹ W U with J the integration; its columns are 40 solves against the factor, once
/// per configuration. One dense 40 × 40 product per proposal replaces two triangular solves
/// and the integration (same solution up to rounding, about 1e-13).
/// Stored column by column (`map[column * M + row]`), as [`velocity_map_times`] reads it.
fn velocity_map(config: &SimulatorConfig) -> Box<[f64; M * M]> {
    let factor = velocity_factor(config);
    let weight = |j: usize| if j == 0 { TRACKER_DT } else { TRACKER_DT * TRACKER_DT };
    let mut map = Box::new([0.0; M * M]);
    for column in 0..M {
        // W U e_column: rows j ≤ column hold w_j.
        let mut x: [f64; M] = std::array::from_fn(|j| if j <= column { weight(j) } else { 0.0 });
        cholesky_substitute(&factor, &mut x);
        let mut velocity = [0.0; M];
        integrate_profile(x[0], &x[1..], &mut velocity);
        map[column * M..(column + 1) * M].copy_from_slice(&velocity);
    }
    map
}

/// `H · along` for the velocity map H stored by column (`map[column * M + row]`): every row's
/// dot product at once, each summed in [`dot`]'s four interleaved partial sums (same order,
/// same bits), so that the loop runs across rows and vectorises.
#[inline]
fn velocity_map_times(map: &[f64; M * M], along: &[f64; M]) -> [f64; M] {
    // With M a multiple of four `dot` has no remainder loop to mirror.
    const _: () = assert!(M.is_multiple_of(4));
    let mut partial = [[0.0; M]; 4];
    for (j, (column, a)) in map.chunks_exact(M).zip(along).enumerate() {
        for (p, h) in partial[j % 4].iter_mut().zip(column) {
            *p += h * a;
        }
    }
    std::array::from_fn(|i| (partial[0][i] + partial[1][i]) + (partial[2][i] + partial[3][i]))
}

/// The map for `config`: shared for the default jerk penalty, computed afresh otherwise.
fn with_velocity_map<R>(config: &SimulatorConfig, f: impl FnOnce(&[f64; M * M]) -> R) -> R {
    static DEFAULT: std::sync::OnceLock<Box<[f64; M * M]>> = std::sync::OnceLock::new();
    if config.jerk_penalty == SimulatorConfig::default().jerk_penalty {
        f(DEFAULT.get_or_init(|| velocity_map(&SimulatorConfig::default())))
    } else {
        f(&velocity_map(config))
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
    reference_profiles_with(poses, &std::array::from_fn(|i| poses[i][2].sin_cos()), config)
}

/// [`reference_profiles`] given the sin and cos of the first 40 poses' headings (the tracker
/// needs them again).
fn reference_profiles_with(
    poses: &[[f64; 3]; NUM_STATES],
    heading_sin_cos: &[(f64, f64); M],
    config: &SimulatorConfig,
) -> ([f64; M], [f64; M]) {
    let dt = TRACKER_DT;
    let dt2 = dt * dt;
    let sin: [f64; M] = std::array::from_fn(|i| heading_sin_cos[i].0);
    let cos: [f64; M] = std::array::from_fn(|i| heading_sin_cos[i].1);
    let dx: [f64; M] = std::array::from_fn(|i| poses[i + 1][0] - poses[i][0]);
    let dy: [f64; M] = std::array::from_fn(|i| poses[i + 1][1] - poses[i][1]);
    let dheading: [f64; M] = std::array::from_fn(|i| normalize_angle(poses[i + 1][2] - poses[i][2]));
    let weight = |j: usize| if j == 0 { dt } else { dt2 };

    // Velocity fit: (Aᵀy)_j = w_j Σ_{i ≥ j} c_i, c_i = cos dx + sin dy, solved and integrated
    // by the shared linear map.
    let along: [f64; M] = std::array::from_fn(|i| cos[i] * dx[i] + sin[i] * dy[i]);
    let velocity: [f64; M] = with_velocity_map(config, |map| velocity_map_times(map, &along));

    // Curvature fit: A = V L W with V = diag(v), L lower-triangular ones, W = diag(dt, dt², …).
    // With z = L W x the ridge problem ‖y − A x‖² + xᵀQx becomes ‖y − V z‖² + zᵀ T z, T =
    // L⁻ᵀ W⁻¹ Q W⁻¹ L⁻¹ tridiagonal, so (V² + T) z = V y is solved in O(M) and
    // x_j = (z_j − z_{j−1}) / w_j. Same minimiser as NAVSIM's pinv of (AᵀA + Q), to rounding.
    let speed_sum: f64 = velocity.iter().map(|v| v * v).sum();
    if !config.fast_curvature_fit || speed_sum < NEAR_STANDSTILL_SPEED_SUM {
        // Near standstill the data hardly determine κ0 and NAVSIM's pinv of the normal matrix
        // returns whatever its rounding gives; Cholesky on the same normal matrix reproduces
        // that much more closely than the exact O(M) solve.
        let mut n = [0.0; M * M];
        let mut b = [0.0; M];
        let mut suffix_v2 = [0.0; M + 1];
        let mut suffix_vy = [0.0; M + 1];
        for i in (0..M).rev() {
            suffix_v2[i] = suffix_v2[i + 1] + velocity[i] * velocity[i];
            suffix_vy[i] = suffix_vy[i + 1] + velocity[i] * dheading[i];
        }
        for j in 0..M {
            b[j] = weight(j) * suffix_vy[j];
            // The factorisation reads the upper triangle only.
            for k in j..M {
                n[j * M + k] = weight(j) * weight(k) * suffix_v2[k];
            }
            n[j * M + j] += if j == 0 { config.initial_curvature_penalty } else { config.curvature_rate_penalty };
        }
        cholesky_factor(&mut n);
        cholesky_substitute(&n, &mut b);
        let mut curvature = [0.0; M];
        integrate_profile(b[0], &b[1..], &mut curvature);
        return (velocity, curvature);
    }
    let q = |j: usize| if j == 0 { config.initial_curvature_penalty } else { config.curvature_rate_penalty };
    let g: [f64; M] = std::array::from_fn(|j| q(j) / (weight(j) * weight(j)));
    let diag: [f64; M] =
        std::array::from_fn(|j| velocity[j] * velocity[j] + g[j] + if j + 1 < M { g[j + 1] } else { 0.0 });
    // off[j] = T[j][j+1] = T[j+1][j]
    let off: [f64; M] = std::array::from_fn(|j| if j + 1 < M { -g[j + 1] } else { 0.0 });
    let rhs: [f64; M] = std::array::from_fn(|j| velocity[j] * dheading[j]);
    // Thomas algorithm (the matrix is symmetric positive definite: no pivoting needed).
    let mut c_prime = [0.0; M];
    let mut d_prime = [0.0; M];
    c_prime[0] = off[0] / diag[0];
    d_prime[0] = rhs[0] / diag[0];
    for j in 1..M {
        let denominator = diag[j] - off[j - 1] * c_prime[j - 1];
        c_prime[j] = if j + 1 < M { off[j] / denominator } else { 0.0 };
        d_prime[j] = (rhs[j] - off[j - 1] * d_prime[j - 1]) / denominator;
    }
    let mut z = [0.0; M];
    z[M - 1] = d_prime[M - 1];
    for j in (0..M - 1).rev() {
        z[j] = d_prime[j] - c_prime[j] * z[j + 1];
    }
    let b: [f64; M] = std::array::from_fn(|j| (z[j] - if j > 0 { z[j - 1] } else { 0.0 }) / weight(j));
    let mut curvature = [0.0; M];
    integrate_profile(b[0], &b[1..], &mut curvature);
    (velocity, curvature)
}

/// One LQR step: the acceleration and steering-rate commands at iteration `k`.
#[allow(clippy::too_many_arguments)]
fn track(
    k: usize,
    state: &State,
    reference: &Pose,
    reference_sin_cos: (f64, f64),
    velocity: &[f64; M],
    curvature: &[f64; M],
    config: &SimulatorConfig,
    wheel_base: f64,
) -> (f64, f64) {
    let dt = TRACKER_DT;
    let horizon = config.tracking_horizon;
    let [x_ref, y_ref, heading_ref] = *reference;
    let x_error = state[idx::X] - x_ref;
    let y_error = state[idx::Y] - y_ref;
    let (sin_ref, cos_ref) = reference_sin_cos;
    let lateral_error = -x_error * sin_ref + y_error * cos_ref;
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

    // Lateral: compose the affine dynamics of the horizon, x_N = A x_0 + B u + g. Every S is
    // unit upper-triangular, so A = S_{N-1} ⋯ S_0 is too and only its three entries above the
    // diagonal change: S applied to A's columns leaves column 0 at e_0, takes column 1 to
    // (a01 + s01, 1, 0) and column 2 to (a02 + s01·a12, a12 + s12, 1), the same values the full
    // product gives (the other terms are exact multiplications by 0 and 1).
    let (mut a01, mut a02, mut a12) = (0.0, 0.0, 0.0);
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
        a01 += s01;
        a02 += s01 * a12;
        a12 += s12;
        let nb = apply(bm);
        bm = [nb[0], nb[1], nb[2] + dt];
        let ng = apply(g);
        g = [ng[0], ng[1] + affine, ng[2]];
    }
    let a = [[1.0, a01, a02], [0.0, 1.0, a12], [0.0, 0.0, 1.0]];
    let x0 = [lateral_error, heading_error, state[idx::STEERING_ANGLE]];
    let mut e = [0.0; 3];
    for (i, ei) in e.iter_mut().enumerate() {
        *ei = a[i][0] * x0[0] + a[i][1] * x0[1] + a[i][2] * x0[2] + g[i];
    }
    e[1] = normalize_angle(e[1]);
    e[2] = normalize_angle(e[2]);
    let q = config.q_lateral;
    let btq = [bm[0] * q[0], bm[1] * q[1], bm[2] * q[2]];
    let inv = -1.0 / (btq[0] * bm[0] + btq[1] * bm[1] + btq[2] * bm[2] + config.r_lateral);
    let tail = btq[0] * e[0] + btq[1] * e[1] + btq[2] * e[2];
    (accel, inv * tail)
}

/// What the bicycle model computes of a state that the next step, or the scorer, needs again.
#[derive(Debug, Clone, Copy)]
struct StateTrig {
    heading_sin_cos: (f64, f64),
    steering_tan: f64,
}

/// One kinematic-bicycle step from `state`, whose steering angle's tangent is `steering_tan`;
/// returns the next state and its steering angle's tangent. The heading's sin and cos are the
/// caller's, who keeps them.
fn propagate(
    state: &State,
    (heading_sin, heading_cos): (f64, f64),
    steering_tan: f64,
    accel_cmd: f64,
    steering_rate_cmd: f64,
    config: &SimulatorConfig,
    wheel_base: f64,
) -> (State, f64) {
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
    out[idx::X] = state[idx::X] + v * heading_cos * dt;
    out[idx::Y] = state[idx::Y] + v * heading_sin * dt;
    out[idx::HEADING] = principal_value(heading + v * steering_tan / wheel_base * dt);
    out[idx::VX] = v + updated_accel * dt;
    out[idx::VY] = 0.0;
    out[idx::STEERING_ANGLE] =
        (steering + updated_steering_rate * dt).clamp(-config.max_steering_angle, config.max_steering_angle);
    let next_steering_tan = out[idx::STEERING_ANGLE].tan();
    out[idx::ANGULAR_VELOCITY] = out[idx::VX] * next_steering_tan / wheel_base;
    out[idx::AX] = updated_accel;
    out[idx::AY] = 0.0;
    out[idx::ANGULAR_ACCELERATION] = (out[idx::ANGULAR_VELOCITY] - state[idx::ANGULAR_VELOCITY]) / dt;
    out[idx::STEERING_RATE] = updated_steering_rate;
    (out, next_steering_tan)
}

/// Simulates one proposal (41 tracker-input states) from the real initial ego state.
pub fn simulate(
    initial: &State,
    proposal: &[State; NUM_STATES],
    vehicle: &Vehicle,
    config: &SimulatorConfig,
) -> [State; NUM_STATES] {
    simulate_with_headings(initial, proposal, vehicle, config).0
}

/// [`simulate`], with the sin and cos of every simulated state's heading (`f64::sin_cos`),
/// which the bicycle model computes anyway and the scorer's ego boxes need.
pub fn simulate_with_headings(
    initial: &State,
    proposal: &[State; NUM_STATES],
    vehicle: &Vehicle,
    config: &SimulatorConfig,
) -> ([State; NUM_STATES], [(f64, f64); NUM_STATES]) {
    let poses = std::array::from_fn(|k| [proposal[k][idx::X], proposal[k][idx::Y], proposal[k][idx::HEADING]]);
    simulate_poses_with_headings(initial, &poses, vehicle, config)
}

/// [`simulate_with_headings`] given only the tracker input's poses (x, y, heading): the rest
/// of its states plays no part ([`crate::trajectory::proposal_poses`] makes them).
pub fn simulate_poses_with_headings(
    initial: &State,
    poses: &[Pose; NUM_STATES],
    vehicle: &Vehicle,
    config: &SimulatorConfig,
) -> ([State; NUM_STATES], [(f64, f64); NUM_STATES]) {
    let reference_sin_cos: [(f64, f64); M] = std::array::from_fn(|k| poses[k][2].sin_cos());
    let (velocity, curvature) = reference_profiles_with(poses, &reference_sin_cos, config);
    let mut out = [[0.0; crate::state::STATE_SIZE]; NUM_STATES];
    let mut heading_sin_cos = [(0.0, 0.0); NUM_STATES];
    out[0] = *initial;
    let mut trig = StateTrig {
        heading_sin_cos: initial[idx::HEADING].sin_cos(),
        steering_tan: initial[idx::STEERING_ANGLE].tan(),
    };
    for k in 0..NUM_POSES {
        heading_sin_cos[k] = trig.heading_sin_cos;
        let (accel, steering_rate) =
            track(k, &out[k], &poses[k], reference_sin_cos[k], &velocity, &curvature, config, vehicle.wheel_base);
        let (next, steering_tan) = propagate(
            &out[k],
            trig.heading_sin_cos,
            trig.steering_tan,
            accel,
            steering_rate,
            config,
            vehicle.wheel_base,
        );
        out[k + 1] = next;
        trig = StateTrig { heading_sin_cos: next[idx::HEADING].sin_cos(), steering_tan };
    }
    heading_sin_cos[NUM_POSES] = trig.heading_sin_cos;
    (out, heading_sin_cos)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::trajectory::proposal_states;

    /// The O(M) curvature solve and Cholesky on the normal matrix agree wherever the fast path
    /// is taken: over the whole Hydra vocabulary, from several ego speeds.
    #[test]
    fn fast_and_exact_curvature_fits_agree() {
        let path = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../data/vocab/hydra_8192.npy");
        let vocab = crate::vocab::from_npy(&path).unwrap();
        let fast = SimulatorConfig::default();
        let exact = SimulatorConfig { fast_curvature_fit: false, ..fast };
        let mut worst: f64 = 0.0;
        for v0 in [0.0, 1.0, 3.0, 8.0, 15.0] {
            let mut ego = [0.0; crate::state::STATE_SIZE];
            ego[idx::VX] = v0;
            for p in vocab.iter().step_by(7) {
                let states = proposal_states(&ego, 0, p);
                let a = simulate(&ego, &states, &Vehicle::PACIFICA, &fast);
                let b = simulate(&ego, &states, &Vehicle::PACIFICA, &exact);
                for (x, y) in a.iter().flatten().zip(b.iter().flatten()) {
                    worst = worst.max((x - y).abs());
                }
            }
        }
        assert!(worst < 1e-10, "the two solves differ by {worst}");
    }
}
