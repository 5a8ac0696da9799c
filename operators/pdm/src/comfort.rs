//! NAVSIM's comfort metric (spec `pdm.md` §4.7) with scipy's Savitzky–Golay filter,
//! `mode='interp'`, reproduced here because no maintained Rust crate implements scipy's edge
//! handling and its even-window alignment, which the scores depend on.

use crate::state::{NUM_STATES, State, idx};

/// Bounds of the six checks (nuPlan's comfort thresholds), strict on both sides.
pub const MAX_ABS_MAG_JERK: f64 = 8.37;
pub const MAX_ABS_LAT_ACCEL: f64 = 4.89;
pub const MAX_LON_ACCEL: f64 = 2.40;
pub const MIN_LON_ACCEL: f64 = -4.05;
pub const MAX_ABS_YAW_ACCEL: f64 = 1.93;
pub const MAX_ABS_LON_JERK: f64 = 4.13;
pub const MAX_ABS_YAW_RATE: f64 = 0.95;

/// Solves a small dense system by Gaussian elimination with partial pivoting.
fn solve_small(mut a: Vec<Vec<f64>>, mut b: Vec<f64>) -> Vec<f64> {
    let n = b.len();
    for col in 0..n {
        let pivot = (col..n).max_by(|&i, &j| a[i][col].abs().total_cmp(&a[j][col].abs())).unwrap_or(col);
        a.swap(col, pivot);
        b.swap(col, pivot);
        for row in col + 1..n {
            let f = a[row][col] / a[col][col];
            for k in col..n {
                a[row][k] -= f * a[col][k];
            }
            b[row] -= f * b[col];
        }
    }
    let mut x = vec![0.0; n];
    for row in (0..n).rev() {
        let s: f64 = (row + 1..n).map(|k| a[row][k] * x[k]).sum();
        x[row] = (b[row] - s) / a[row][row];
    }
    x
}

fn factorial(n: usize) -> f64 {
    (1..=n).map(|k| k as f64).product()
}

/// Filter weights for offsets `j − pos`, j = 0 … window−1 (scipy `savgol_coeffs` with
/// `use='dot'`): the minimum-norm solution of Σ_j h_j (j − pos)^k = k!/δ^k · [k = deriv].
fn savgol_weights(window: usize, polyorder: usize, deriv: usize, delta: f64) -> Vec<f64> {
    let pos = if window % 2 == 0 { window as f64 / 2.0 - 0.5 } else { (window / 2) as f64 };
    let offsets: Vec<f64> = (0..window).map(|j| j as f64 - pos).collect();
    let m = polyorder + 1;
    // h = Vᵀ (V Vᵀ)⁻¹ e with V[k][j] = offset_j^k.
    let gram: Vec<Vec<f64>> = (0..m).map(|k| (0..m).map(|l| offsets.iter().map(|o| o.powi((k + l) as i32)).sum()).collect()).collect();
    let mut e = vec![0.0; m];
    if deriv < m {
        e[deriv] = factorial(deriv) / delta.powi(deriv as i32);
    }
    let z = solve_small(gram, e);
    offsets.iter().map(|o| (0..m).map(|k| z[k] * o.powi(k as i32)).sum()).collect()
}

/// Least-squares polynomial through `values` at abscissae 0, 1, …; evaluates its `deriv`-th
/// derivative at the positions `at`, divided by δ^deriv (scipy's `_fit_edge`). Fitted on a
/// centred and scaled abscissa, which gives the same polynomial with better conditioning.
fn fit_edge(values: &[f64], polyorder: usize, deriv: usize, delta: f64, at: std::ops::Range<usize>) -> Vec<f64> {
    let n = values.len();
    let centre = (n as f64 - 1.0) / 2.0;
    let scale = centre.max(1.0);
    let u: Vec<f64> = (0..n).map(|i| (i as f64 - centre) / scale).collect();
    let m = polyorder + 1;
    let gram: Vec<Vec<f64>> = (0..m).map(|k| (0..m).map(|l| u.iter().map(|x| x.powi((k + l) as i32)).sum()).collect()).collect();
    let rhs: Vec<f64> = (0..m).map(|k| u.iter().zip(values).map(|(x, v)| x.powi(k as i32) * v).sum()).collect();
    let c = solve_small(gram, rhs);
    at.map(|i| {
        let x = (i as f64 - centre) / scale;
        // d^deriv/di^deriv of Σ c_k ((i − centre)/scale)^k.
        let mut value = 0.0;
        for (k, ck) in c.iter().enumerate().skip(deriv) {
            let falling: f64 = (0..deriv).map(|q| (k - q) as f64).product();
            value += ck * falling * x.powi((k - deriv) as i32) / scale.powi(deriv as i32);
        }
        value / delta.powi(deriv as i32)
    })
    .collect()
}

/// scipy's `savgol_filter(x, window, polyorder, deriv, delta, mode='interp')`.
pub fn savgol_filter(x: &[f64], window: usize, polyorder: usize, deriv: usize, delta: f64) -> Vec<f64> {
    let n = x.len();
    let window = window.min(n);
    let weights = savgol_weights(window, polyorder, deriv, delta);
    // convolve1d with an even kernel shifts it by one sample: the first sample used for output
    // i is i − (window/2 − 1); for an odd kernel, i − window/2.
    let start = if window % 2 == 0 { window / 2 - 1 } else { window / 2 };
    let mut y = vec![0.0; n];
    for (i, out) in y.iter_mut().enumerate() {
        let mut s = 0.0;
        for (j, w) in weights.iter().enumerate() {
            let k = i as isize - start as isize + j as isize;
            if k >= 0 && (k as usize) < n {
                s += w * x[k as usize];
            }
        }
        *out = s;
    }
    let half = window / 2;
    let head = fit_edge(&x[..window], polyorder, deriv, delta, 0..half);
    y[..half].copy_from_slice(&head);
    let tail = fit_edge(&x[n - window..], polyorder, deriv, delta, window - half..window);
    y[n - half..].copy_from_slice(&tail);
    y
}

/// `np.round(x, 8)`: scale, round half to even, unscale.
pub fn round8(x: f64) -> f64 {
    (x * 1e8).round_ties_even() / 1e8
}

/// The six filtered signals the comfort checks compare against their bounds.
#[derive(Debug, Clone, PartialEq)]
pub struct ComfortSignals {
    pub lon_acceleration: Vec<f64>,
    pub lat_acceleration: Vec<f64>,
    pub jerk_magnitude: Vec<f64>,
    pub lon_jerk: Vec<f64>,
    pub yaw_acceleration: Vec<f64>,
    pub yaw_rate: Vec<f64>,
}

/// Outcome of the six checks, in the order of [`ComfortSignals`].
pub type ComfortFlags = [bool; 6];

fn within(values: &[f64], min: f64, max: f64) -> bool {
    values.iter().all(|v| *v > min && *v < max)
}

/// The comfort signals of one simulated proposal.
pub fn signals(states: &[State; NUM_STATES]) -> ComfortSignals {
    let n = NUM_STATES;
    let time: Vec<f64> = (0..n).map(|k| k as f64 * 0.1).collect();
    let delta = time.windows(2).map(|w| w[1] - w[0]).sum::<f64>() / (n - 1) as f64;
    let ax: Vec<f64> = states.iter().map(|s| s[idx::AX]).collect();
    let ay: Vec<f64> = states.iter().map(|s| s[idx::AY]).collect();
    let magnitude: Vec<f64> = states.iter().map(|s| s[idx::AX].hypot(s[idx::AY])).collect();
    let rounded = |v: Vec<f64>| v.into_iter().map(round8).collect::<Vec<_>>();
    // Acceleration for the checks: window = horizon (41); inside the jerk path the extractor's
    // default window of 8 applies.
    let lon_acceleration = rounded(savgol_filter(&ax, n, 2, 0, 1.0));
    let lat_acceleration = rounded(savgol_filter(&ay, n, 2, 0, 1.0));
    let jerk = |signal: &[f64]| {
        let acceleration = rounded(savgol_filter(signal, 8, 2, 0, 1.0));
        rounded(savgol_filter(&acceleration, n, 2, 1, delta))
    };
    let jerk_magnitude = jerk(&magnitude);
    let lon_jerk = jerk(&ax);
    // Headings unwrapped by rounding differences to whole turns (nuPlan's `_phase_unwrap`).
    let two_pi = 2.0 * std::f64::consts::PI;
    let mut heading: Vec<f64> = states.iter().map(|s| s[idx::HEADING]).collect();
    let mut adjustment = 0.0;
    let original = heading.clone();
    for k in 1..n {
        adjustment += ((original[k] - original[k - 1]) / two_pi).round_ties_even();
        heading[k] = original[k] - two_pi * adjustment;
    }
    // The yaw paths pass a window that is not forwarded: scipy's default of 5 applies.
    let yaw_rate = rounded(savgol_filter(&heading, 5, 2, 1, delta));
    let yaw_acceleration = rounded(savgol_filter(&heading, 5, 3, 2, delta));
    ComfortSignals { lon_acceleration, lat_acceleration, jerk_magnitude, lon_jerk, yaw_acceleration, yaw_rate }
}

/// The six checks: lon accel, lat accel, jerk magnitude, lon jerk, yaw accel, yaw rate.
pub fn flags(s: &ComfortSignals) -> ComfortFlags {
    [
        within(&s.lon_acceleration, MIN_LON_ACCEL, MAX_LON_ACCEL),
        within(&s.lat_acceleration, -MAX_ABS_LAT_ACCEL, MAX_ABS_LAT_ACCEL),
        within(&s.jerk_magnitude, -MAX_ABS_MAG_JERK, MAX_ABS_MAG_JERK),
        within(&s.lon_jerk, -MAX_ABS_LON_JERK, MAX_ABS_LON_JERK),
        within(&s.yaw_acceleration, -MAX_ABS_YAW_ACCEL, MAX_ABS_YAW_ACCEL),
        within(&s.yaw_rate, -MAX_ABS_YAW_RATE, MAX_ABS_YAW_RATE),
    ]
}

/// C ∈ {0, 1}: all six checks hold at every step.
pub fn is_comfortable(states: &[State; NUM_STATES]) -> bool {
    flags(&signals(states)).iter().all(|f| *f)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn savgol_reproduces_polynomials() {
        // A quadratic is reproduced exactly by an odd window with polyorder 2, edges included.
        let q = |t: f64| 0.5 * t * t - 3.0 * t + 2.0;
        let x: Vec<f64> = (0..41).map(|i| q(i as f64)).collect();
        for window in [5, 41] {
            let y = savgol_filter(&x, window, 2, 0, 1.0);
            for (a, b) in x.iter().zip(&y) {
                assert!((a - b).abs() < 1e-9, "window {window}: {a} vs {b}");
            }
        }
        // scipy centres an even kernel half a sample late: the interior holds the fit at i + ½,
        // the edges (from the polynomial fits) the fit at i.
        let y = savgol_filter(&x, 8, 2, 0, 1.0);
        for (i, v) in y.iter().enumerate() {
            let expected = if (4..37).contains(&i) { q(i as f64 + 0.5) } else { q(i as f64) };
            assert!((v - expected).abs() < 1e-9, "{i}: {v} vs {expected}");
        }
        let d = savgol_filter(&x, 5, 2, 1, 0.1);
        for (i, v) in d.iter().enumerate() {
            assert!((v - (i as f64 - 3.0) / 0.1).abs() < 1e-8, "{i}: {v}");
        }
    }

    #[test]
    fn round8_is_half_even() {
        assert_eq!(round8(0.123456785), 0.12345678);
        assert_eq!(round8(-1.5e-9), -0.0);
    }
}
