//! `pdm::trig::lanes` against the scalar functions it stands in for, bit for bit: on random
//! arguments, on every threshold of msun's branches give or take a few ulps, on the multiples
//! of π/2 that msun reduces exactly, and on zeros, infinities, NaNs and huge values.

use pdm::trig::{self, lanes};

/// A deterministic stream of uniform values in [0, 1) (SplitMix64).
fn uniform(seed: u64) -> impl Iterator<Item = f64> {
    let mut state = seed;
    std::iter::repeat_with(move || {
        state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        (z ^ (z >> 31)) as f64 / 2f64.powi(64)
    })
}

/// Values a few ulps either side of `x`, both signs.
fn beside(x: f64) -> impl Iterator<Item = f64> {
    (-3i64..=3).flat_map(move |d| {
        let v = f64::from_bits((x.to_bits() as i64 + d) as u64);
        [v, -v]
    })
}

/// The arguments to try: random ones over the ranges the crate uses and beyond, and the edges.
fn arguments() -> Vec<f64> {
    let mut xs: Vec<f64> = uniform(1).take(400_000).map(|u| u * 16.0 - 8.0).collect();
    xs.extend(uniform(2).take(50_000).map(|u| (u * 2.0 - 1.0) * 1e-6));
    // Every high-word threshold of msun's sin, cos, tan and rem_pio2, with low words 0 and all ones.
    for high in [
        0x3e40_0000u64,
        0x3e46_a09e,
        0x3fe5_9428,
        0x3fe9_21fb,
        0x3ff9_21fb,
        0x4002_d97c,
        0x4009_21fb,
        0x400f_6a7a,
        0x4012_d97c,
        0x4015_fdbc,
        0x4019_21fb,
        0x401c_463b,
        0x4139_21fb,
    ] {
        for low in [0u64, 0xffff_ffff, 0x8000_0000] {
            xs.extend(beside(f64::from_bits((high << 32) | low)));
        }
    }
    for k in 1..=12 {
        xs.extend(beside(k as f64 * std::f64::consts::FRAC_PI_4));
    }
    xs.extend([0.0, -0.0, 1e-310, -1e-310, 1e300, f64::INFINITY, f64::NEG_INFINITY, f64::NAN, f64::MIN_POSITIVE]);
    xs
}

/// `values` four at a time, the last four padded with 0.5 (so no value is left out).
fn in_fours(values: &[f64]) -> Vec<[f64; 4]> {
    values.chunks(4).map(|chunk| std::array::from_fn(|l| chunk.get(l).copied().unwrap_or(0.5))).collect()
}

fn same(a: f64, b: f64) -> bool {
    a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan())
}

#[test]
fn sin_cos_lanes_are_the_scalar_sin_cos() {
    for x in in_fours(&arguments()) {
        let (sin, cos) = lanes::sin_cos(&x);
        for l in 0..4 {
            let (s, c) = trig::sin_cos(x[l]);
            assert!(
                same(sin[l], s) && same(cos[l], c),
                "x = {:e}: ({:e}, {:e}) against ({s:e}, {c:e})",
                x[l],
                sin[l],
                cos[l]
            );
        }
    }
}

#[test]
fn tan_lanes_are_the_scalar_tan() {
    for x in in_fours(&arguments()) {
        let tan = lanes::tan(&x);
        for l in 0..4 {
            assert!(same(tan[l], trig::tan(x[l])), "x = {:e}: {:e} against {:e}", x[l], tan[l], trig::tan(x[l]));
        }
    }
}

#[test]
fn atan2_lanes_are_the_scalar_atan2() {
    let xs = arguments();
    let mut vectors: Vec<(f64, f64)> = xs.iter().map(|&a| trig::sin_cos(a)).collect();
    // Any pair of the arguments, magnitudes far apart included, and the axes.
    vectors.extend(xs.iter().zip(xs.iter().rev()).map(|(&y, &x)| (y, x)));
    vectors.extend(uniform(3).zip(uniform(4)).take(100_000).map(|(a, b)| ((a - 0.5) * 1e3, (b - 0.5) * 1e-3)));
    for (y, x) in [(0.0, 1.0), (1.0, 0.0), (-0.0, -1.0), (0.3, 1.0), (-0.3, 1.0), (1e-300, -1.0), (1.0, 1e-300)] {
        vectors.push((y, x));
    }
    let ys: Vec<f64> = vectors.iter().map(|v| v.0).collect();
    let xs: Vec<f64> = vectors.iter().map(|v| v.1).collect();
    for (y, x) in in_fours(&ys).into_iter().zip(in_fours(&xs)) {
        let angle = lanes::atan2(&y, &x);
        for l in 0..4 {
            let scalar = trig::atan2(y[l], x[l]);
            assert!(same(angle[l], scalar), "atan2({:e}, {:e}): {:e} against {scalar:e}", y[l], x[l], angle[l]);
        }
    }
}
