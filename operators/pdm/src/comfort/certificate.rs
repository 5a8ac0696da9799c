//! Proofs that a comfort check holds (or fails), found without running its filter.
//!
//! Each comfort check filters a signal linearly (Savitzky–Golay, then rounded to 1e-8) and
//! asks whether every output lies strictly inside an interval. Two kinds of proof stand in
//! for the filter here, each with a margin that covers the rounding of the filter, of its
//! weights and of the proof itself many times over, so that a check's answer is the same bit
//! with or without them (the filter runs wherever a proof is not sure):
//!
//! * [`Certificate`], for the yaw checks' five-sample windows. Output i of a linear filter W,
//!   rewritten over the signal's differences of order q, is
//!
//!   ```text
//!   y_i = a_i x_0 + b_i Δ_0 + Σ_l c_il δ_l        (δ = Δ for q = 1, ΔΔ for q = 2)
//!   ```
//!
//!   with a, b, c sums of W's weights. Differentiating filters cancel the lower orders (a_i,
//!   b_i vanish up to the weights' rounding), and for δ between its smallest and largest value
//!   every y_i lies within bounds read from a few per-filter constants: as tight as the signal
//!   is smooth (a constant turn rate gives the yaw rate's bound exactly). It only proves
//!   "inside".
//! * [`PolynomialBound`], for the full-window filters (the accelerations, and the jerks after
//!   their smoothing): their outputs are one polynomial of degree ≤ 2 at the 41 abscissae,
//!   whose coefficients cost one pass over the samples and whose extremes lie at the ends or
//!   beside the vertex. It decides both ways.
//!
//! Tests: `certificates_never_pass_a_failing_check` (each proof against its filter, on signals
//! scaled to a hair inside and outside the bounds) and the comfort tests of the parent module.

use super::SavgolPlan;
use crate::state::NUM_STATES as N;

/// The differences a certificate bounds the signal by (the full-window filters, which only
/// smooth or differentiate once, have [`PolynomialBound`] instead).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Order {
    /// Steps x_{m+1} − x_m (q = 1): for first derivatives.
    Steps,
    /// Changes of the steps (q = 2): for second derivatives.
    StepChanges,
}

/// Rounding of the filter, of its weights and of the bound, per unit of the filter's
/// absolute gain and of the signal's largest magnitude. The rounding is below 1e-12 of that
/// (at most a few hundred operations of relative error 1.1e-16 each); 1e-9 leaves a margin
/// of a thousand.
const ROUNDING_PER_GAIN: f64 = 1e-9;

/// Slack for what rounding to 1e-8 can move a filtered value: 5e-9 per rounding, with room.
const ROUND8_SLACK: f64 = 1e-8;

/// Bounds on every output of one linear filter, from the range of the signal's differences of
/// one [`Order`]. Per output i, Σ_l c_il δ_l = K_i hi − N_i (hi − lo) … K_i lo + … for δ in
/// [lo, hi], with K_i = Σ_l c_il (the filter's response to the polynomial whose differences are
/// all 1, the same for every output up to rounding) and N_i the sum of the negative c_il; so
/// the extremes over the outputs need only K's extremes and N's largest, and checking a signal
/// costs its differences' range and a few operations, not a pass per output.
#[derive(Debug, Clone)]
pub(super) struct Certificate {
    order: Order,
    /// min_i a_i, max_i a_i and max_i |b_i|.
    first_min: f64,
    first_max: f64,
    of_first_step: f64,
    /// min_i K_i and max_i K_i.
    sum_min: f64,
    sum_max: f64,
    /// max_i N_i.
    spread: f64,
    /// Rounding slack per unit of the signal's largest magnitude.
    rounding_per_magnitude: f64,
}

impl Certificate {
    /// The certificate of `plan` over 41 samples (its weights read by applying it to unit
    /// vectors), for outputs then rounded to 1e-8.
    pub(super) fn new(order: Order, plan: &SavgolPlan) -> Self {
        // columns[j][i]: sample j's weight in output i.
        let columns: [[f64; N]; N] = std::array::from_fn(|j| applied(plan)(&unit(j)));
        let weights: [[f64; N]; N] = std::array::from_fn(|i| std::array::from_fn(|j| columns[j][i]));
        let mut certificate = Self {
            order,
            first_min: f64::INFINITY,
            first_max: f64::NEG_INFINITY,
            of_first_step: 0.0,
            sum_min: f64::INFINITY,
            sum_max: f64::NEG_INFINITY,
            spread: 0.0,
            rounding_per_magnitude: 0.0,
        };
        let mut largest_term_gain = plan.abs_gain();
        for w in &weights {
            let (of_first, of_first_step, c): (f64, f64, Vec<f64>) = match order {
                Order::Steps => (w.iter().sum(), 0.0, suffix_sums_after(w)),
                Order::StepChanges => {
                    let steps = suffix_sums_after(w);
                    (w.iter().sum(), steps.iter().sum(), suffix_sums_after(&steps))
                }
            };
            let positive: f64 = c.iter().filter(|v| **v > 0.0).sum();
            let negative: f64 = -c.iter().filter(|v| **v < 0.0).sum::<f64>();
            certificate.first_min = certificate.first_min.min(of_first);
            certificate.first_max = certificate.first_max.max(of_first);
            certificate.of_first_step = certificate.of_first_step.max(of_first_step.abs());
            certificate.sum_min = certificate.sum_min.min(positive - negative);
            certificate.sum_max = certificate.sum_max.max(positive - negative);
            certificate.spread = certificate.spread.max(negative);
            // |δ| ≤ 2^q max |x|: the terms of the bound stay within this gain times max |x|.
            let term_gain = of_first.abs() + 2.0 * of_first_step.abs() + 4.0 * (positive + negative);
            largest_term_gain = largest_term_gain.max(term_gain);
        }
        certificate.rounding_per_magnitude = ROUNDING_PER_GAIN * largest_term_gain;
        certificate
    }

    /// The differences it bounds the signal by.
    #[cfg(test)]
    pub(super) fn order(&self) -> Order {
        self.order
    }

    /// Whether every filtered value of `x` provably lies strictly inside `(min, max)`;
    /// `false` when the bounds do not show it (or `x` is not finite).
    #[inline]
    pub(super) fn proves_within(&self, x: &[f64; N], (min, max): (f64, f64)) -> bool {
        let Some((x_lo, x_hi)) = finite_range(x) else { return false };
        let (lo, hi) = match self.order {
            Order::Steps => finite_range(&steps(x)).unwrap_or((f64::NAN, f64::NAN)),
            Order::StepChanges => finite_range(&step_changes(x)).unwrap_or((f64::NAN, f64::NAN)),
        };
        let magnitude = x_hi.max(-x_lo);
        let slack = self.rounding_per_magnitude * magnitude + ROUND8_SLACK;
        // The a_i x_0 + b_i Δ_0 terms, then the differences' terms, each at its extreme.
        let (first_lo, first_hi) = (self.first_min * x[0], self.first_max * x[0]);
        let first_step = self.of_first_step * (x[1] - x[0]).abs();
        let spread = self.spread * (hi - lo);
        let upper = first_lo.max(first_hi)
            + first_step
            + if hi >= 0.0 { self.sum_max * hi } else { self.sum_min * hi }
            + spread;
        let lower = first_lo.min(first_hi) - first_step + if lo >= 0.0 { self.sum_min * lo } else { self.sum_max * lo }
            - spread;
        // A NaN bound fails both comparisons.
        upper + slack < max && lower - slack > min
    }
}

/// Four running minima and maxima, so that the pass vectorises.
const RANGE_LANES: usize = 4;

/// The smallest and largest value of `x`, or `None` where one is not finite.
#[inline(always)]
fn finite_range<const L: usize>(x: &[f64; L]) -> Option<(f64, f64)> {
    let (mut lo, mut hi) = ([f64::INFINITY; RANGE_LANES], [f64::NEG_INFINITY; RANGE_LANES]);
    let mut not_finite = [false; RANGE_LANES];
    let chunks = x.chunks_exact(RANGE_LANES);
    let rest = chunks.remainder();
    for chunk in chunks {
        for l in 0..RANGE_LANES {
            let v = chunk[l];
            not_finite[l] |= !v.is_finite();
            lo[l] = if v < lo[l] { v } else { lo[l] };
            hi[l] = if v > hi[l] { v } else { hi[l] };
        }
    }
    for (l, &v) in rest.iter().enumerate() {
        not_finite[l] |= !v.is_finite();
        lo[l] = if v < lo[l] { v } else { lo[l] };
        hi[l] = if v > hi[l] { v } else { hi[l] };
    }
    if not_finite.iter().any(|b| *b) {
        return None;
    }
    let lo = lo.iter().fold(f64::INFINITY, |a, b| a.min(*b));
    let hi = hi.iter().fold(f64::NEG_INFINITY, |a, b| a.max(*b));
    Some((lo, hi))
}

/// x_{m+1} − x_m.
#[inline(always)]
fn steps(x: &[f64; N]) -> [f64; N - 1] {
    std::array::from_fn(|m| x[m + 1] - x[m])
}

/// (x_{m+2} − x_{m+1}) − (x_{m+1} − x_m).
#[inline(always)]
fn step_changes(x: &[f64; N]) -> [f64; N - 2] {
    let d = steps(x);
    std::array::from_fn(|m| d[m + 1] - d[m])
}

/// `out[m] = Σ_{j > m} w_j` for m = 0 … len − 2.
fn suffix_sums_after(w: &[f64]) -> Vec<f64> {
    let mut out = vec![0.0; w.len() - 1];
    let mut sum = 0.0;
    for m in (0..w.len() - 1).rev() {
        sum += w[m + 1];
        out[m] = sum;
    }
    out
}

/// The signal that is 1 at sample `j` and 0 elsewhere.
fn unit(j: usize) -> [f64; N] {
    std::array::from_fn(|i| if i == j { 1.0 } else { 0.0 })
}

/// A plan applied to 41 samples, as a function of fixed arrays.
fn applied(plan: &SavgolPlan) -> impl Fn(&[f64; N]) -> [f64; N] + '_ {
    move |x| {
        let mut y = [0.0; N];
        plan.apply(x, &mut y);
        y
    }
}

/// What a check's filter would say of a signal, told without running it where that is sure.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Verdict {
    /// Every filtered value lies inside the bounds.
    Inside,
    /// Some filtered value lies outside.
    Outside,
    /// Too close to a bound to tell: run the filter.
    Unsure,
}

/// For a check whose last filter fits one polynomial through all 41 samples (window = n, the
/// accelerations' and the jerks'): the outputs are that polynomial's derivative at the 41
/// abscissae, a polynomial of degree at most 2 in the centred abscissa u. Its coefficients
/// are linear in the signal (through the jerk's smoothing too, composed into the weights), so
/// they cost one pass over the samples, and its extremes over the 41 abscissae lie at the
/// ends or beside the vertex. Both directions are decided: bounds proven kept, or a value
/// proven beyond them; only within the rounding margin of a bound does the filter run.
#[derive(Debug, Clone)]
pub(super) struct PolynomialBound {
    /// `weights[j][m]`: sample j's weight in the coefficient of u^m.
    weights: [[f64; 3]; N],
    degree: usize,
    u: [f64; N],
    error_per_magnitude: f64,
    fixed_error: f64,
}

impl PolynomialBound {
    /// The bound of `last` (a full-window plan) applied to `before`'s output when given, as
    /// the jerk's two filters, with the rounding to 1e-8 between them.
    ///
    /// # Panics
    /// If `last` is not a full-window plan of 41 samples whose derivative has degree ≤ 2.
    pub(super) fn new(last: &SavgolPlan, before: Option<&SavgolPlan>) -> Self {
        let low_rank = last.low_rank.as_ref().expect("a full-window plan");
        let (rank, deriv) = (low_rank.rank, low_rank.deriv);
        assert!(rank > deriv && rank - 1 - deriv <= 2 && low_rank.u.len() == N, "a quadratic at most, of 41 samples");
        let degree = rank - 1 - deriv;
        let direct: [[f64; 3]; N] = std::array::from_fn(|j| {
            std::array::from_fn(|m| {
                if m <= degree { low_rank.projection[j][m + deriv] * low_rank.factor[m + deriv] } else { 0.0 }
            })
        });
        let direct_gain = last.abs_gain();
        let (weights, filter_gain, fixed_error) = match before {
            None => (direct, direct_gain, ROUND8_SLACK),
            Some(first) => {
                let mut composed = [[0.0; 3]; N];
                for (j, weights) in composed.iter_mut().enumerate() {
                    for (column, d) in applied(first)(&unit(j)).iter().zip(&direct) {
                        for m in 0..3 {
                            weights[m] += column * d[m];
                        }
                    }
                }
                // The first filter's rounding to 1e-8 moves its outputs by 5e-9 each, the
                // second's by at most its gain times that.
                (composed, direct_gain * first.abs_gain(), ROUND8_SLACK * (1.0 + direct_gain))
            }
        };
        let weights_gain: f64 = weights.iter().flatten().map(|w| w.abs()).sum();
        Self {
            weights,
            degree,
            u: std::array::from_fn(|i| low_rank.u[i]),
            error_per_magnitude: ROUNDING_PER_GAIN * (filter_gain + weights_gain),
            fixed_error,
        }
    }

    /// The filter's verdict on `x` against the open interval `(min, max)`.
    #[inline]
    pub(super) fn verdict(&self, x: &[f64; N], (min, max): (f64, f64)) -> Verdict {
        let mut e = [0.0; 3];
        for (w, v) in self.weights.iter().zip(x) {
            for m in 0..3 {
                e[m] += w[m] * v;
            }
        }
        let Some((x_lo, x_hi)) = finite_range(x) else { return Verdict::Unsure };
        if !(e[0] + e[1] + e[2]).is_finite() {
            return Verdict::Unsure;
        }
        let error = self.error_per_magnitude * x_hi.max(-x_lo) + self.fixed_error;
        let at = |i: usize| {
            let u = self.u[i];
            e[0] + (e[1] + e[2] * u) * u
        };
        let (mut lo, mut hi) = (at(0).min(at(N - 1)), at(0).max(at(N - 1)));
        if self.degree == 2 && e[2] != 0.0 {
            // The vertex's abscissa as a fractional index; the grid's extreme is one of the
            // two samples around it, and its neighbours cover the index's rounding.
            let position = (-e[1] / (2.0 * e[2]) - self.u[0]) / (self.u[1] - self.u[0]);
            if position > -1.0 && position < N as f64 {
                let first = (position.floor() as isize - 1).clamp(0, N as isize - 1) as usize;
                for i in first..(first + 4).min(N) {
                    (lo, hi) = (lo.min(at(i)), hi.max(at(i)));
                }
            }
        }
        if hi + error < max && lo - error > min {
            Verdict::Inside
        } else if hi - error >= max || lo + error <= min {
            Verdict::Outside
        } else {
            Verdict::Unsure
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::tests::wobbly_states;
    use super::super::*;
    use super::*;

    /// A check's filter, rounded as the check rounds it.
    type Filter<'a> = &'a dyn Fn(&[f64; N]) -> [f64; N];

    /// A check: its name, what proves it, its bounds and its filter.
    type Check<'a, P> = (&'static str, &'a P, (f64, f64), Filter<'a>);

    /// Signals to judge: wobbly ones (accelerations and headings that straddle the bounds) and
    /// the vocabulary simulated from three ego states.
    fn signals() -> Vec<[f64; N]> {
        let mut signals: Vec<[f64; N]> = Vec::new();
        for seed in 0..300 {
            let states = wobbly_states(seed);
            signals.push(std::array::from_fn(|k| states[k][idx::AX]));
            signals.push(std::array::from_fn(|k| states[k][idx::AY]));
            signals.push(unwrapped_headings(&states));
        }
        let vocab = crate::vocab::hydra_8192();
        let config = crate::simulate::SimulatorConfig::default();
        for (v0, heading) in [(0.0, 0.3), (6.0, 3.1), (14.0, -2.0)] {
            let mut ego = [0.0; crate::state::STATE_SIZE];
            (ego[idx::X], ego[idx::Y], ego[idx::HEADING], ego[idx::VX]) = (312.5, -77.25, heading, v0);
            for proposal in vocab.iter().step_by(29) {
                let input = crate::trajectory::proposal_states(&ego, 0, proposal);
                let states = crate::simulate::simulate(&ego, &input, &crate::state::Vehicle::PACIFICA, &config);
                signals.push(std::array::from_fn(|k| states[k][idx::AX]));
                signals.push(unwrapped_headings(&states));
            }
        }
        signals
    }

    /// Each signal, and the signal scaled so that its filtered extreme sits a hair inside or
    /// outside either bound, where a certificate without its margin would be wrong.
    fn variants(signal: &[f64; N], filter: Filter, (min, max): (f64, f64)) -> Vec<[f64; N]> {
        let mut variants = vec![*signal];
        let extreme = filter(signal).iter().fold(0.0f64, |m, v| m.max(v.abs()));
        if extreme > 0.0 {
            for target in [max, -min] {
                for hair in [-2e-8, -1e-9, 0.0, 1e-9, 2e-8] {
                    let scale = (target + hair) / extreme;
                    variants.push(signal.map(|v| v * scale));
                }
            }
        }
        variants
    }

    /// A certificate says "inside" only where the filter puts every value inside, and a
    /// polynomial says "outside" only where it puts one outside; each proves some of the
    /// checks it is asked (none is dead weight).
    #[test]
    fn certificates_never_pass_a_failing_check() {
        let plans = plans();
        let c = &plans.certificates;
        let signals = signals();
        let differences: [Check<Certificate>; 2] = [
            ("yaw rate", &c.yaw_rate, YAW_RATE_BOUNDS, &|x| filtered(&plans.yaw_rate, x)),
            ("yaw accel", &c.yaw_acceleration, YAW_ACCEL_BOUNDS, &|x| filtered(&plans.yaw_acceleration, x)),
        ];
        for (name, certificate, bounds, filter) in differences {
            let mut proven = 0;
            for signal in &signals {
                for x in variants(signal, filter, bounds) {
                    if certificate.proves_within(&x, bounds) {
                        assert!(
                            within(&filter(&x), bounds),
                            "{name}: a certificate by {:?} passes a failing check",
                            certificate.order()
                        );
                        proven += 1;
                    }
                }
            }
            assert!(proven > 0, "{name}: the certificate proves some checks");
        }
        let jerk_of = |x: &[f64; N]| jerk(plans, x);
        let polynomials: [Check<PolynomialBound>; 4] = [
            ("lon accel", &c.acceleration, LON_ACCEL_BOUNDS, &|x| filtered(&plans.acceleration, x)),
            ("lat accel", &c.acceleration, LAT_ACCEL_BOUNDS, &|x| filtered(&plans.acceleration, x)),
            ("lon jerk", &c.jerk, LON_JERK_BOUNDS, &jerk_of),
            ("mag jerk", &c.jerk, MAG_JERK_BOUNDS, &jerk_of),
        ];
        for (name, polynomial, bounds, filter) in polynomials {
            // Verdicts on the signals as they are, then on all variants.
            let (mut counts, mut unscaled) = ([0usize; 3], [0usize; 3]);
            for signal in &signals {
                for (k, x) in variants(signal, filter, bounds).into_iter().enumerate() {
                    let inside = within(&filter(&x), bounds);
                    let verdict = polynomial.verdict(&x, bounds);
                    match verdict {
                        Verdict::Inside => assert!(inside, "{name}: inside, but the filter says outside"),
                        Verdict::Outside => assert!(!inside, "{name}: outside, but the filter says inside"),
                        Verdict::Unsure => {}
                    }
                    counts[verdict as usize] += 1;
                    if k == 0 {
                        unscaled[verdict as usize] += 1;
                    }
                }
            }
            assert!(counts[0] > 0 && counts[1] > 0, "{name}: both verdicts given: {counts:?}");
            // Away from the bounds' hairs nearly every signal is decided.
            assert!(unscaled[2] * 100 < signals.len(), "{name}: decided: {unscaled:?}");
        }
    }

    /// A signal with a NaN or an infinity is never decided.
    #[test]
    fn a_signal_that_is_not_finite_is_never_decided() {
        let c = &plans().certificates;
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            for at in [0, 17, N - 1] {
                let mut x = [0.1; N];
                x[at] = bad;
                assert!(!c.yaw_rate.proves_within(&x, YAW_RATE_BOUNDS));
                assert!(!c.yaw_acceleration.proves_within(&x, YAW_ACCEL_BOUNDS));
                assert_eq!(c.acceleration.verdict(&x, LON_ACCEL_BOUNDS), Verdict::Unsure);
                assert_eq!(c.jerk.verdict(&x, LON_JERK_BOUNDS), Verdict::Unsure);
            }
        }
    }
}
