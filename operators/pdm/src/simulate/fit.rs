//! The tracker's reference: the velocity and curvature profiles nuPlan's batched LQR tracker
//! fits to a proposal's poses by regularised least squares (`docs/spec/pdm.md` §3).
//!
//! The two least-squares fits NAVSIM solves with `pinv` of a 40 × 40 matrix per proposal are
//! solved here by Cholesky on the same normal equations, built in O(M²) from suffix sums
//! (the matrices are products of a triangular pattern and per-row weights). The equations are
//! symmetric positive definite, so both give the same solution up to rounding.

use super::{M, SimulatorConfig, TRACKER_DT};
use crate::state::{NUM_STATES, normalize_angle_fast as normalize_angle};
use crate::trig;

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

/// Entries of a row [`cholesky_factor`] holds in registers while the earlier rows are
/// subtracted from them: M is a multiple of it, so every chunk is whole.
const FACTOR_CHUNK: usize = 8;
const _: () = assert!(M.is_multiple_of(FACTOR_CHUNK));

/// Cholesky factor of a symmetric positive definite M × M matrix, in place: N = UᵀU with U
/// upper-triangular in N's upper triangle (row-major; the strict lower triangle is read as
/// part of whole chunks but never written, and plays no part in the result).
///
/// Row by row ("up-looking"): entry (i, k), k ≥ i, loses u_ji · u_jk for j = 0, 1, …, i − 1 in
/// that order, then the row is scaled by its pivot's square root. That is each entry's exact
/// sequence of operations in the right-looking order too (where row j's update reaches every
/// later row before row j + 1's), so both give the same bits; here a chunk of the row stays in
/// registers through all its updates, one load and store per entry instead of one per update.
fn cholesky_factor(n: &mut [f64; M * M]) {
    for i in 0..M {
        let (done, rest) = n.split_at_mut(i * M);
        let row_i = &mut rest[..M];
        // Whole chunks from the one holding the diagonal: the entries left of it are lower
        // triangle, computed along (from finite values) but not stored.
        for start in (i - i % FACTOR_CHUNK..M).step_by(FACTOR_CHUNK) {
            let mut chunk: [f64; FACTOR_CHUNK] = std::array::from_fn(|l| row_i[start + l]);
            for row_j in done.chunks_exact(M) {
                let u_ji = row_j[i];
                for (a, u) in chunk.iter_mut().zip(&row_j[start..start + FACTOR_CHUNK]) {
                    *a -= u_ji * u;
                }
            }
            for (l, value) in chunk.into_iter().enumerate() {
                if start + l >= i {
                    row_i[start + l] = value;
                }
            }
        }
        let d = row_i[i].max(f64::MIN_POSITIVE).sqrt();
        row_i[i] = d;
        for u in &mut row_i[i + 1..] {
            *u /= d;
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
/// Stored row by row (`map[row * M + column]`), as [`velocity_map_times`] reads it.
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
        for (row, v) in velocity.iter().enumerate() {
            map[row * M + column] = *v;
        }
    }
    map
}

/// `H · along` for the velocity map H stored by row (`map[row * M + column]`): each row's
/// [`dot`] with `along`, its four interleaved partial sums held in registers.
#[inline]
fn velocity_map_times(map: &[f64; M * M], along: &[f64; M]) -> [f64; M] {
    std::array::from_fn(|row| dot(&map[row * M..(row + 1) * M], along))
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
    reference_profiles_with(poses, &std::array::from_fn(|i| trig::sin_cos(poses[i][2])), config)
}

/// [`reference_profiles`] given the sin and cos of the first 40 poses' headings (the tracker
/// needs them again).
pub(super) fn reference_profiles_with(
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

#[cfg(test)]
mod tests {
    use super::*;

    /// The right-looking factorisation the up-looking one replaced, as the reference.
    fn right_looking(n: &mut [f64; M * M]) {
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

    /// Both orders give every entry of the factor the same bits: on the curvature fit's normal
    /// matrices of near-standstill and moving speed profiles (the ones Cholesky solves) and on
    /// random symmetric positive definite matrices.
    #[test]
    fn up_looking_factor_is_the_right_looking_one() {
        let config = SimulatorConfig::default();
        let mut rng = 0x9e37_79b9_7f4a_7c15u64;
        let mut unit = || {
            rng ^= rng << 13;
            rng ^= rng >> 7;
            rng ^= rng << 17;
            (rng >> 11) as f64 / (1u64 << 53) as f64
        };
        let mut matrices = Vec::new();
        for scale in [1e-6, 1e-3, 0.05, 0.3, 1.2] {
            let velocity: [f64; M] = std::array::from_fn(|_| scale * unit());
            let mut suffix = [0.0; M + 1];
            for i in (0..M).rev() {
                suffix[i] = suffix[i + 1] + velocity[i] * velocity[i];
            }
            let weight = |j: usize| if j == 0 { TRACKER_DT } else { TRACKER_DT * TRACKER_DT };
            let mut n = [0.0; M * M];
            for j in 0..M {
                for k in j..M {
                    n[j * M + k] = weight(j) * weight(k) * suffix[k];
                }
                n[j * M + j] += if j == 0 { config.initial_curvature_penalty } else { config.curvature_rate_penalty };
            }
            matrices.push(n);
        }
        for _ in 0..20 {
            // BᵀB + I, upper triangle only.
            let b: Vec<f64> = (0..M * M).map(|_| unit() - 0.5).collect();
            let mut n = [0.0; M * M];
            for j in 0..M {
                for k in j..M {
                    n[j * M + k] =
                        (0..M).map(|r| b[r * M + j] * b[r * M + k]).sum::<f64>() + if j == k { 1.0 } else { 0.0 };
                }
            }
            matrices.push(n);
        }
        for n in matrices {
            let (mut ours, mut reference) = (n, n);
            cholesky_factor(&mut ours);
            right_looking(&mut reference);
            for j in 0..M {
                for k in j..M {
                    assert_eq!(ours[j * M + k].to_bits(), reference[j * M + k].to_bits(), "entry ({j}, {k})");
                }
            }
        }
    }
}
