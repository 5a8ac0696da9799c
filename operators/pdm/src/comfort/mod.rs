//! NAVSIM's comfort metric (`docs/spec/pdm.md` §4.7) with scipy's Savitzky–Golay filter,
//! `mode='interp'`, reproduced here because no maintained Rust crate implements scipy's edge
//! handling and its even-window alignment, which the scores depend on.

mod certificate;
mod savgol;

use crate::state::{NUM_STATES, State, idx};
use certificate::{Certificate, Order, PolynomialBound, Verdict};
pub use savgol::{SavgolPlan, savgol_filter};

/// Bounds of the six checks (nuPlan's comfort thresholds), strict on both sides.
pub const MAX_ABS_MAG_JERK: f64 = 8.37;
pub const MAX_ABS_LAT_ACCEL: f64 = 4.89;
pub const MAX_LON_ACCEL: f64 = 2.40;
pub const MIN_LON_ACCEL: f64 = -4.05;
pub const MAX_ABS_YAW_ACCEL: f64 = 1.93;
pub const MAX_ABS_LON_JERK: f64 = 4.13;
pub const MAX_ABS_YAW_RATE: f64 = 0.95;

/// The six filters of the comfort metric on 41 states, built once.
struct ComfortPlans {
    acceleration: SavgolPlan,
    acceleration_for_jerk: SavgolPlan,
    jerk: SavgolPlan,
    yaw_rate: SavgolPlan,
    yaw_acceleration: SavgolPlan,
    certificates: Certificates,
}

/// For each check, what [`is_comfortable`] asks before running its filter ([`certificate`]):
/// the yaw checks' bounds from the headings' differences, of the order their filter
/// differentiates, and the full-window filters' polynomials.
struct Certificates {
    yaw_rate: Certificate,
    acceleration: PolynomialBound,
    yaw_acceleration: Certificate,
    /// The jerk's two filters as one linear map, the rounding between them in the margin.
    jerk: PolynomialBound,
}

impl Certificates {
    fn new(
        acceleration: &SavgolPlan,
        for_jerk: &SavgolPlan,
        jerk: &SavgolPlan,
        yaw_rate: &SavgolPlan,
        yaw_acceleration: &SavgolPlan,
    ) -> Self {
        Self {
            yaw_rate: Certificate::new(Order::Steps, yaw_rate),
            acceleration: PolynomialBound::new(acceleration, None),
            yaw_acceleration: Certificate::new(Order::StepChanges, yaw_acceleration),
            jerk: PolynomialBound::new(jerk, Some(for_jerk)),
        }
    }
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
        // Acceleration checks: window = horizon (41). Inside the jerk path the extractor's
        // default window of 8 applies.
        let acceleration = SavgolPlan::new(n, n, 2, 0, 1.0);
        let acceleration_for_jerk = SavgolPlan::new(n, 8, 2, 0, 1.0);
        let jerk = SavgolPlan::new(n, n, 2, 1, delta);
        // The yaw paths pass a window that is not forwarded: scipy's default of 5 applies.
        let yaw_rate = SavgolPlan::new(n, 5, 2, 1, delta);
        let yaw_acceleration = SavgolPlan::new(n, 5, 3, 2, delta);
        let certificates =
            Certificates::new(&acceleration, &acceleration_for_jerk, &jerk, &yaw_rate, &yaw_acceleration);
        ComfortPlans { acceleration, acceleration_for_jerk, jerk, yaw_rate, yaw_acceleration, certificates }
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

/// Whether every value of `filtered` lies inside `bounds`, asked of the certificate first:
/// the filter runs only when it does not prove it.
#[inline]
fn holds(
    certificate: &Certificate,
    signal: &[f64; NUM_STATES],
    bounds: (f64, f64),
    filtered: impl FnOnce(&[f64; NUM_STATES]) -> [f64; NUM_STATES],
) -> bool {
    certificate.proves_within(signal, bounds) || within(&filtered(signal), bounds)
}

/// [`holds`] for a full-window filter, decided by its polynomial unless a value lies within
/// the rounding margin of a bound.
#[inline]
fn settles(
    polynomial: &PolynomialBound,
    signal: &[f64; NUM_STATES],
    bounds: (f64, f64),
    filtered: impl FnOnce(&[f64; NUM_STATES]) -> [f64; NUM_STATES],
) -> bool {
    match polynomial.verdict(signal, bounds) {
        Verdict::Inside => true,
        Verdict::Outside => false,
        Verdict::Unsure => within(&filtered(signal), bounds),
    }
}

/// C ∈ {0, 1}: all six checks hold at every step. The same signals and bounds as
/// [`signals`] and [`flags`], computed one check at a time and stopping at the first that
/// fails (the scorer asks this of every proposal; cheap filters first, the jerks last); a
/// check its certificate decides skips its filter.
pub fn is_comfortable(states: &[State; NUM_STATES]) -> bool {
    let plans = plans();
    let certificates = &plans.certificates;
    let heading = unwrapped_headings(states);
    if !holds(&certificates.yaw_rate, &heading, YAW_RATE_BOUNDS, |h| filtered(&plans.yaw_rate, h)) {
        return false;
    }
    let ax: [f64; NUM_STATES] = std::array::from_fn(|k| states[k][idx::AX]);
    if !settles(&certificates.acceleration, &ax, LON_ACCEL_BOUNDS, |a| filtered(&plans.acceleration, a)) {
        return false;
    }
    let ay: [f64; NUM_STATES] = std::array::from_fn(|k| states[k][idx::AY]);
    // The bicycle model's states have no lateral acceleration: a filtered zero signal is ±0,
    // inside the bounds.
    let no_lateral_acceleration = ay.iter().all(|a| *a == 0.0);
    if !no_lateral_acceleration
        && !settles(&certificates.acceleration, &ay, LAT_ACCEL_BOUNDS, |a| filtered(&plans.acceleration, a))
    {
        return false;
    }
    if !holds(&certificates.yaw_acceleration, &heading, YAW_ACCEL_BOUNDS, |h| filtered(&plans.yaw_acceleration, h)) {
        return false;
    }
    if !settles(&certificates.jerk, &ax, LON_JERK_BOUNDS, |a| jerk(plans, a)) {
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
    settles(&certificates.jerk, &magnitude, MAG_JERK_BOUNDS, |m| jerk(plans, m))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// States whose accelerations, jerks and yaw rates straddle the bounds.
    pub(super) fn wobbly_states(seed: u64) -> [State; NUM_STATES] {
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
