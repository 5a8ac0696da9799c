//! NAVSIM's comfort metric (`docs/spec/pdm.md` §4.7) with scipy's Savitzky–Golay filter,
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
#[allow(clippy::needless_range_loop)] // index arithmetic reads as the textbook algorithm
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
    let pos = if window.is_multiple_of(2) { window as f64 / 2.0 - 0.5 } else { (window / 2) as f64 };
    let offsets: Vec<f64> = (0..window).map(|j| j as f64 - pos).collect();
    let m = polyorder + 1;
    // h = Vᵀ (V Vᵀ)⁻¹ e with V[k][j] = offset_j^k.
    let gram: Vec<Vec<f64>> =
        (0..m).map(|k| (0..m).map(|l| offsets.iter().map(|o| o.powi((k + l) as i32)).sum()).collect()).collect();
    let mut e = vec![0.0; m];
    if deriv < m {
        e[deriv] = factorial(deriv) / delta.powi(deriv as i32);
    }
    let z = solve_small(gram, e);
    offsets.iter().map(|o| (0..m).map(|k| z[k] * o.powi(k as i32)).sum()).collect()
}

/// The abscissae 0, 1, …, n−1 centred and scaled to about [−1, 1], and the Gram matrix of
/// the monomials up to `polyorder` on them.
struct CentredBasis {
    centre: f64,
    scale: f64,
    u: Vec<f64>,
    gram: Vec<Vec<f64>>,
}

impl CentredBasis {
    fn new(n: usize, polyorder: usize) -> Self {
        let centre = (n as f64 - 1.0) / 2.0;
        let scale = centre.max(1.0);
        let u: Vec<f64> = (0..n).map(|i| (i as f64 - centre) / scale).collect();
        let m = polyorder + 1;
        let gram: Vec<Vec<f64>> =
            (0..m).map(|k| (0..m).map(|l| u.iter().map(|x| x.powi((k + l) as i32)).sum()).collect()).collect();
        Self { centre, scale, u, gram }
    }
}

/// Least-squares polynomial through `values` at abscissae 0, 1, …; evaluates its `deriv`-th
/// derivative at the positions `at`, divided by δ^deriv (scipy's `_fit_edge`). Fitted on a
/// centred and scaled abscissa, which gives the same polynomial with better conditioning.
fn fit_edge(values: &[f64], polyorder: usize, deriv: usize, delta: f64, at: std::ops::Range<usize>) -> Vec<f64> {
    let CentredBasis { centre, scale, u, gram } = CentredBasis::new(values.len(), polyorder);
    let m = polyorder + 1;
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

/// Polynomial orders a plan supports, plus one (the comfort filters use up to 3).
const MAX_LOW_RANK: usize = 4;

/// scipy's `savgol_filter` for one signal length and one set of parameters, precomputed: the
/// filter is linear, so the interior weights and the edge fits become fixed matrices.
///
/// Every matrix is stored by input sample (column-major), so that [`SavgolPlan::apply`] adds
/// one sample's contribution to all the outputs it reaches at once: the loops run across
/// outputs, which the compiler vectorises, while each output still sums its terms in sample
/// order, as a row-by-row dot product does, so the results are the same to the bit.
#[derive(Debug, Clone)]
pub struct SavgolPlan {
    n: usize,
    window: usize,
    start: usize,
    weights: Vec<f64>,
    /// Outputs 0 … half−1 from samples 0 … window−1: `head[j * half + r]` weighs sample j
    /// in output r.
    head: Vec<f64>,
    /// Outputs n−half … n−1 from the last `window` samples, laid out as `head`.
    tail: Vec<f64>,
    half: usize,
    /// For window = n: outputs = basis · (projection · x).
    low_rank: Option<LowRank>,
}

/// A full-window filter as a rank-(p+1) product.
#[derive(Debug, Clone)]
struct LowRank {
    /// p + 1.
    rank: usize,
    /// `projection[i][k]` weighs sample i in coefficient k (zero for k ≥ rank).
    projection: Vec<[f64; MAX_LOW_RANK]>,
    /// `basis[k * n + i]` weighs coefficient k in output i.
    basis: Vec<f64>,
}

impl SavgolPlan {
    pub fn new(n: usize, window: usize, polyorder: usize, deriv: usize, delta: f64) -> Self {
        let window = window.min(n);
        let weights = savgol_weights(window, polyorder, deriv, delta);
        // convolve1d with an even kernel shifts it by one sample: the first sample used for
        // output i is i − (window/2 − 1); for an odd kernel, i − window/2.
        let start = if window.is_multiple_of(2) { window / 2 - 1 } else { window / 2 };
        let half = window / 2;
        // The edge fits are linear in the samples: fit each unit vector, whose outputs are
        // that sample's column.
        let edge = |at: std::ops::Range<usize>| -> Vec<f64> {
            (0..window)
                .flat_map(|j| {
                    let unit: Vec<f64> = (0..window).map(|i| if i == j { 1.0 } else { 0.0 }).collect();
                    fit_edge(&unit, polyorder, deriv, delta, at.clone())
                })
                .collect()
        };
        assert!(
            polyorder < MAX_LOW_RANK,
            "polyorder {polyorder}: the comfort filters use at most {}",
            MAX_LOW_RANK - 1
        );
        let low_rank = (window == n).then(|| {
            // Fit on the centred, scaled abscissa u_i; derivative factors fold into the basis.
            let CentredBasis { scale, u, gram, .. } = CentredBasis::new(n, polyorder);
            let rank = polyorder + 1;
            // projection = (VᵀV)⁻¹ Vᵀ, column by column.
            let projection: Vec<[f64; MAX_LOW_RANK]> = (0..n)
                .map(|i| {
                    let column = solve_small(gram.clone(), (0..rank).map(|k| u[i].powi(k as i32)).collect());
                    std::array::from_fn(|k| if k < rank { column[k] } else { 0.0 })
                })
                .collect();
            let basis: Vec<f64> = (0..rank)
                .flat_map(|k| {
                    let u = &u;
                    (0..n).map(move |i| {
                        if k < deriv {
                            return 0.0;
                        }
                        let falling: f64 = (0..deriv).map(|q| (k - q) as f64).product();
                        falling * u[i].powi((k - deriv) as i32) / scale.powi(deriv as i32) / delta.powi(deriv as i32)
                    })
                })
                .collect();
            LowRank { rank, projection, basis }
        });
        Self { n, window, start, weights, head: edge(0..half), tail: edge(window - half..window), half, low_rank }
    }

    /// Filters `x` (of the plan's length) into `y`.
    pub fn apply(&self, x: &[f64], y: &mut [f64]) {
        debug_assert_eq!(x.len(), self.n);
        let n = self.n;
        let y = &mut y[..n];
        if let Some(LowRank { rank, projection, basis }) = &self.low_rank {
            // window = n: every output is the one least-squares polynomial through all samples.
            // (Fixed arrays, not Vecs: this runs several times per scored proposal.)
            // −0.0, the neutral element `Iterator::sum` starts from.
            let mut coefficients = [-0.0; MAX_LOW_RANK];
            for (weights, v) in projection.iter().zip(x) {
                for (c, w) in coefficients.iter_mut().zip(weights) {
                    *c += w * v;
                }
            }
            sum_of_scaled_columns(y, basis.chunks_exact(n).zip(coefficients).take(*rank));
            return;
        }
        let (window, half) = (self.window, self.half);
        // Interior: output i sums weights[j] · x[i − start + j] over j.
        let interior = &mut y[half..n - half];
        let (first, len) = (half - self.start, interior.len());
        sum_of_scaled_columns(
            interior,
            self.weights.iter().enumerate().map(|(j, w)| (&x[first + j..first + j + len], *w)),
        );
        let (head, rest) = y.split_at_mut(half);
        let edge_columns = half.max(1);
        sum_of_scaled_columns(head, self.head.chunks_exact(edge_columns).zip(x[..window].iter().copied()));
        let tail_samples = x[n - window..].iter().copied();
        sum_of_scaled_columns(&mut rest[n - 2 * half..], self.tail.chunks_exact(edge_columns).zip(tail_samples));
    }
}

/// `outputs[r] = Σ_j scale_j · column_j[r]`, the terms added in j order, as a dot product of
/// row r sums them (so the same bits), but one column at a time across all outputs, a loop the
/// compiler vectorises.
#[inline]
fn sum_of_scaled_columns<'a>(outputs: &mut [f64], terms: impl IntoIterator<Item = (&'a [f64], f64)>) {
    let mut terms = terms.into_iter();
    let Some((column, scale)) = terms.next() else { return };
    for (out, w) in outputs.iter_mut().zip(column) {
        *out = w * scale;
    }
    for (column, scale) in terms {
        for (out, w) in outputs.iter_mut().zip(column) {
            *out += w * scale;
        }
    }
}

/// scipy's `savgol_filter(x, window, polyorder, deriv, delta, mode='interp')`.
pub fn savgol_filter(x: &[f64], window: usize, polyorder: usize, deriv: usize, delta: f64) -> Vec<f64> {
    let plan = SavgolPlan::new(x.len(), window, polyorder, deriv, delta);
    let mut y = vec![0.0; x.len()];
    plan.apply(x, &mut y);
    y
}

/// The six filters of the comfort metric on 41 states, built once.
struct ComfortPlans {
    acceleration: SavgolPlan,
    acceleration_for_jerk: SavgolPlan,
    jerk: SavgolPlan,
    yaw_rate: SavgolPlan,
    yaw_acceleration: SavgolPlan,
}

fn time_step() -> f64 {
    // NAVSIM: mean of the differences of arange(0, 41) * 0.1.
    let time: Vec<f64> = (0..NUM_STATES).map(|k| k as f64 * 0.1).collect();
    time.windows(2).map(|w| w[1] - w[0]).sum::<f64>() / (NUM_STATES - 1) as f64
}

fn plans() -> &'static ComfortPlans {
    static PLANS: std::sync::OnceLock<ComfortPlans> = std::sync::OnceLock::new();
    PLANS.get_or_init(|| {
        let n = NUM_STATES;
        let delta = time_step();
        ComfortPlans {
            // Acceleration checks: window = horizon (41). Inside the jerk path the extractor's
            // default window of 8 applies.
            acceleration: SavgolPlan::new(n, n, 2, 0, 1.0),
            acceleration_for_jerk: SavgolPlan::new(n, 8, 2, 0, 1.0),
            jerk: SavgolPlan::new(n, n, 2, 1, delta),
            // The yaw paths pass a window that is not forwarded: scipy's default of 5 applies.
            yaw_rate: SavgolPlan::new(n, 5, 2, 1, delta),
            yaw_acceleration: SavgolPlan::new(n, 5, 3, 2, delta),
        }
    })
}

/// `np.round(x, 8)`: scale, round half to even, unscale.
pub fn round8(x: f64) -> f64 {
    round_ties_even(x * 1e8) / 1e8
}

/// `x.round_ties_even()`, bit for bit. Without SSE4.1's `roundsd` (the baseline x86-64 target)
/// the standard library calls libm's `rint`, and the comfort filters round some 300 values per
/// proposal. Adding and subtracting 2⁵² rounds to an integer in the current rounding mode
/// (to nearest, ties to even) for |x| < 2⁵²; from 2⁵² on every f64 is an integer already.
#[inline]
pub fn round_ties_even(x: f64) -> f64 {
    const TWO_POW_52: f64 = 4_503_599_627_370_496.0;
    let magnitude = x.abs();
    let rounded = ((magnitude + TWO_POW_52) - TWO_POW_52).copysign(x);
    // A select rather than a branch, so that loops of roundings vectorise.
    if magnitude < TWO_POW_52 { rounded } else { x } // integers, infinities and NaN
}

/// The six filtered signals the comfort checks compare against their bounds.
#[derive(Debug, Clone, PartialEq)]
pub struct ComfortSignals {
    pub lon_acceleration: [f64; NUM_STATES],
    pub lat_acceleration: [f64; NUM_STATES],
    pub jerk_magnitude: [f64; NUM_STATES],
    pub lon_jerk: [f64; NUM_STATES],
    pub yaw_acceleration: [f64; NUM_STATES],
    pub yaw_rate: [f64; NUM_STATES],
}

/// Outcome of the six checks, in the order of [`ComfortSignals`].
pub type ComfortFlags = [bool; 6];

/// Each check's open interval, (min, max): one owner for [`flags`] and [`is_comfortable`].
const LON_ACCEL_BOUNDS: (f64, f64) = (MIN_LON_ACCEL, MAX_LON_ACCEL);
const LAT_ACCEL_BOUNDS: (f64, f64) = (-MAX_ABS_LAT_ACCEL, MAX_ABS_LAT_ACCEL);
const MAG_JERK_BOUNDS: (f64, f64) = (-MAX_ABS_MAG_JERK, MAX_ABS_MAG_JERK);
const LON_JERK_BOUNDS: (f64, f64) = (-MAX_ABS_LON_JERK, MAX_ABS_LON_JERK);
const YAW_ACCEL_BOUNDS: (f64, f64) = (-MAX_ABS_YAW_ACCEL, MAX_ABS_YAW_ACCEL);
const YAW_RATE_BOUNDS: (f64, f64) = (-MAX_ABS_YAW_RATE, MAX_ABS_YAW_RATE);

fn within(values: &[f64], (min, max): (f64, f64)) -> bool {
    values.iter().all(|v| *v > min && *v < max)
}

fn filtered(plan: &SavgolPlan, x: &[f64; NUM_STATES]) -> [f64; NUM_STATES] {
    let mut y = [0.0; NUM_STATES];
    plan.apply(x, &mut y);
    for v in &mut y {
        *v = round8(*v);
    }
    y
}

/// A jerk signal: the acceleration smoothed with the extractor's window of 8, then derived.
fn jerk(plans: &ComfortPlans, signal: &[f64; NUM_STATES]) -> [f64; NUM_STATES] {
    filtered(&plans.jerk, &filtered(&plans.acceleration_for_jerk, signal))
}

/// Headings unwrapped by rounding differences to whole turns (nuPlan's `_phase_unwrap`).
fn unwrapped_headings(states: &[State; NUM_STATES]) -> [f64; NUM_STATES] {
    let two_pi = 2.0 * std::f64::consts::PI;
    let mut heading = [0.0; NUM_STATES];
    heading[0] = states[0][idx::HEADING];
    let mut adjustment = 0.0;
    for k in 1..NUM_STATES {
        adjustment += round_ties_even((states[k][idx::HEADING] - states[k - 1][idx::HEADING]) / two_pi);
        heading[k] = states[k][idx::HEADING] - two_pi * adjustment;
    }
    heading
}

/// The comfort signals of one simulated proposal.
pub fn signals(states: &[State; NUM_STATES]) -> ComfortSignals {
    let plans = plans();
    let ax: [f64; NUM_STATES] = std::array::from_fn(|k| states[k][idx::AX]);
    let ay: [f64; NUM_STATES] = std::array::from_fn(|k| states[k][idx::AY]);
    let magnitude: [f64; NUM_STATES] =
        std::array::from_fn(|k| crate::state::planar_norm(states[k][idx::AX], states[k][idx::AY]));
    let heading = unwrapped_headings(states);
    ComfortSignals {
        lon_acceleration: filtered(&plans.acceleration, &ax),
        lat_acceleration: filtered(&plans.acceleration, &ay),
        jerk_magnitude: jerk(plans, &magnitude),
        lon_jerk: jerk(plans, &ax),
        yaw_acceleration: filtered(&plans.yaw_acceleration, &heading),
        yaw_rate: filtered(&plans.yaw_rate, &heading),
    }
}

/// The six checks: lon accel, lat accel, jerk magnitude, lon jerk, yaw accel, yaw rate.
pub fn flags(s: &ComfortSignals) -> ComfortFlags {
    [
        within(&s.lon_acceleration, LON_ACCEL_BOUNDS),
        within(&s.lat_acceleration, LAT_ACCEL_BOUNDS),
        within(&s.jerk_magnitude, MAG_JERK_BOUNDS),
        within(&s.lon_jerk, LON_JERK_BOUNDS),
        within(&s.yaw_acceleration, YAW_ACCEL_BOUNDS),
        within(&s.yaw_rate, YAW_RATE_BOUNDS),
    ]
}

/// C ∈ {0, 1}: all six checks hold at every step. The same signals and bounds as
/// [`signals`] and [`flags`], computed one check at a time and stopping at the first that
/// fails (the scorer asks this of every proposal; cheap filters first, the jerks last).
pub fn is_comfortable(states: &[State; NUM_STATES]) -> bool {
    let plans = plans();
    let heading = unwrapped_headings(states);
    if !within(&filtered(&plans.yaw_rate, &heading), YAW_RATE_BOUNDS) {
        return false;
    }
    let ax: [f64; NUM_STATES] = std::array::from_fn(|k| states[k][idx::AX]);
    if !within(&filtered(&plans.acceleration, &ax), LON_ACCEL_BOUNDS) {
        return false;
    }
    let ay: [f64; NUM_STATES] = std::array::from_fn(|k| states[k][idx::AY]);
    // The bicycle model's states have no lateral acceleration: a filtered zero signal is ±0,
    // inside the bounds.
    let no_lateral_acceleration = ay.iter().all(|a| *a == 0.0);
    if !no_lateral_acceleration && !within(&filtered(&plans.acceleration, &ay), LAT_ACCEL_BOUNDS) {
        return false;
    }
    if !within(&filtered(&plans.yaw_acceleration, &heading), YAW_ACCEL_BOUNDS) {
        return false;
    }
    if !within(&jerk(plans, &ax), LON_JERK_BOUNDS) {
        return false;
    }
    if no_lateral_acceleration && (ax.iter().all(|a| *a >= 0.0) || ax.iter().all(|a| *a <= 0.0)) {
        // The magnitude is then ±ax at every step (a generated scene's initial state has no
        // lateral acceleration either), and its jerk ±the lon jerk to the bit: the filters
        // and the rounding are odd, negation is exact, and a zero's sign, the one thing |ax|
        // can change, moves no sum that is not itself zero. Inside the tighter lon-jerk
        // bound, it is inside the magnitude's.
        const { assert!(MAX_ABS_MAG_JERK >= MAX_ABS_LON_JERK) };
        return true;
    }
    let magnitude: [f64; NUM_STATES] =
        std::array::from_fn(|k| crate::state::planar_norm(states[k][idx::AX], states[k][idx::AY]));
    within(&jerk(plans, &magnitude), MAG_JERK_BOUNDS)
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

    /// States whose accelerations, jerks and yaw rates straddle the bounds.
    fn wobbly_states(seed: u64) -> [State; NUM_STATES] {
        let mut rng = seed.wrapping_mul(0x9e37_79b9_7f4a_7c15) | 1;
        let mut unit = || {
            rng ^= rng << 13;
            rng ^= rng >> 7;
            rng ^= rng << 17;
            (rng >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        let (amplitude, wobble, yaw) = (unit() * 8.0, unit() * 6.0, unit() * 2.0);
        std::array::from_fn(|k| {
            let t = k as f64 * 0.1;
            let mut s: State = [0.0; crate::state::STATE_SIZE];
            s[idx::AX] = amplitude * (t * wobble).sin();
            s[idx::AY] = amplitude * 0.5 * (t * wobble * 0.7).cos();
            s[idx::HEADING] = yaw * t * t + 3.1 * (t * wobble).sin() * 0.1;
            s
        })
    }

    #[test]
    fn round_ties_even_is_the_standard_librarys() {
        let mut values = vec![0.0, -0.0, 0.5, -0.5, 1.5, 2.5, -2.5, 0.49999999999999994, 4503599627370495.5];
        values.extend([4503599627370496.0, 9007199254740993.0, 1e300, -1e-300, f64::MIN_POSITIVE]);
        values.extend([f64::INFINITY, f64::NEG_INFINITY, f64::MAX, -f64::MAX]);
        let mut rng = 0x2545_f491_4f6c_dd1du64;
        for _ in 0..100_000 {
            rng ^= rng << 13;
            rng ^= rng >> 7;
            rng ^= rng << 17;
            // Random bit patterns cover every exponent; scaled ones the comfort signals' range.
            values.push(f64::from_bits(rng));
            values.push(((rng >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 2e9);
            values.push(((rng >> 40) as f64) * 0.5 - 4e6);
        }
        for x in values {
            let (ours, std) = (round_ties_even(x), x.round_ties_even());
            assert!(ours.to_bits() == std.to_bits() || (ours.is_nan() && std.is_nan()), "{x:e}: {ours:e} vs {std:e}");
        }
    }

    #[test]
    fn the_short_circuit_check_agrees_with_the_six_flags() {
        let (mut comfortable, mut not) = (0, 0);
        for seed in 0..400 {
            let states = wobbly_states(seed);
            let all = flags(&signals(&states)).iter().all(|f| *f);
            assert_eq!(is_comfortable(&states), all, "seed {seed}");
            if all { comfortable += 1 } else { not += 1 }
        }
        assert!(comfortable > 20 && not > 20, "both outcomes exercised: {comfortable} / {not}");
    }

    /// Without lateral acceleration and with ax of one sign (zeros of either sign among it),
    /// the magnitude's jerk is ±the lon jerk exactly, so the check that stops at the lon jerk
    /// still agrees with the six flags.
    #[test]
    fn a_magnitude_that_is_signed_ax_has_the_lon_jerk() {
        let (mut comfortable, mut not) = (0, 0);
        for seed in 0..400 {
            let mut states = wobbly_states(seed);
            let sign = if seed % 2 == 0 { 1.0 } else { -1.0 };
            for (k, s) in states.iter_mut().enumerate() {
                s[idx::AY] = 0.0;
                s[idx::AX] = match k % 7 {
                    3 => 0.0,
                    5 => -0.0,
                    _ => sign * s[idx::AX].abs(),
                };
            }
            let signals = signals(&states);
            for (magnitude, lon) in signals.jerk_magnitude.iter().zip(&signals.lon_jerk) {
                assert_eq!(*magnitude, sign * lon, "seed {seed}");
            }
            let all = flags(&signals).iter().all(|f| *f);
            assert_eq!(is_comfortable(&states), all, "seed {seed}");
            if all { comfortable += 1 } else { not += 1 }
        }
        assert!(comfortable > 20 && not > 20, "both outcomes exercised: {comfortable} / {not}");
    }

    #[test]
    fn round8_is_half_even() {
        assert_eq!(round8(0.123456785), 0.12345678);
        assert_eq!(round8(-1.5e-9), -0.0);
    }
}
