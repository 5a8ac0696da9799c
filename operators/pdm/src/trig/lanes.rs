//! msun's sine and cosine, tangent and arc tangent of `L` values at once, each lane bit for
//! bit the scalar function of [`super`] (the `libm` crate's).
//!
//! The tracker steps four proposals in lockstep and the scorer takes the angles of 40 poses and
//! the left normals of 41 states per proposal: the same function of many values, which the
//! scalar functions compute one after another through branches. Here each lane does the
//! scalar function's operations in the scalar function's order, its branches turned into
//! selects (both sides computed, one kept per lane; `lane_ops`), so that the compiler puts the
//! lanes into vector registers. The lanes cover the arguments the crate meets: |x| ≤ 9π/4 for
//! the sine, cosine and tangent (headings, their left normals, steering angles), finite
//! non-zero vectors for the arc tangent. A lane outside them (near a multiple
//! of π/2, where msun's reduction takes its slower exact path, a zero, an infinity, a NaN) is
//! handed to the scalar function, so every lane is the scalar function's answer
//! (`tests/trig.rs` checks them bit for bit, on random values and beside every threshold).
//!
//! The algorithms and constants are msun's (FreeBSD's `k_sin.c`, `k_cos.c`, `k_tan.c`,
//! `e_rem_pio2.c`, `s_atan.c`, `e_atan2.c`), as the `libm` crate (MIT or Apache-2.0) has them,
//! the constants written by their bits. Their notice, which their licence asks to keep:
//!
//! > Copyright (C) 1993 by Sun Microsystems, Inc. All rights reserved.
//! >
//! > Developed at SunPro, a Sun Microsystems, Inc. business.
//! > Permission to use, copy, modify, and distribute this
//! > software is freely granted, provided that this notice
//! > is preserved.

/// One value per lane.
pub type Lanes<const L: usize> = [f64; L];

mod lane_ops;
use lane_ops::{F, Mask};

const PIO2_1: f64 = f64::from_bits(0x3FF9_21FB_5440_0000);
const PIO2_1T: f64 = f64::from_bits(0x3DD0_B461_1A62_6331);

const S1: f64 = f64::from_bits(0xBFC5_5555_5555_5549);
const S2: f64 = f64::from_bits(0x3F81_1111_1110_F8A6);
const S3: f64 = f64::from_bits(0xBF2A_01A0_19C1_61D5);
const S4: f64 = f64::from_bits(0x3EC7_1DE3_57B1_FE7D);
const S5: f64 = f64::from_bits(0xBE5A_E5E6_8A2B_9CEB);
const S6: f64 = f64::from_bits(0x3DE5_D93A_5ACF_D57C);

const C1: f64 = f64::from_bits(0x3FA5_5555_5555_554C);
const C2: f64 = f64::from_bits(0xBF56_C16C_16C1_5177);
const C3: f64 = f64::from_bits(0x3EFA_01A0_19CB_1590);
const C4: f64 = f64::from_bits(0xBE92_7E4F_809C_52AD);
const C5: f64 = f64::from_bits(0x3E21_EE9E_BDB4_B1C4);
const C6: f64 = f64::from_bits(0xBDA8_FAE9_BE88_38D4);

const T: [f64; 13] = [
    f64::from_bits(0x3FD5_5555_5555_5563),
    f64::from_bits(0x3FC1_1111_1110_FE7A),
    f64::from_bits(0x3FAB_A1BA_1BB3_41FE),
    f64::from_bits(0x3F96_64F4_8406_D637),
    f64::from_bits(0x3F82_26E3_E96E_8493),
    f64::from_bits(0x3F6D_6D22_C956_0328),
    f64::from_bits(0x3F57_DBC8_FEE0_8315),
    f64::from_bits(0x3F43_44D8_F2F2_6501),
    f64::from_bits(0x3F30_26F7_1A8D_1068),
    f64::from_bits(0x3F14_7E88_A037_92A6),
    f64::from_bits(0x3F12_B80F_32F0_A7E9),
    f64::from_bits(0xBEF3_75CB_DB60_5373),
    f64::from_bits(0x3EFB_2A70_74BF_7AD4),
];
const PIO4: f64 = f64::from_bits(0x3FE9_21FB_5444_2D18);
const PIO4_LO: f64 = f64::from_bits(0x3C81_A626_3314_5C07);

const ATANHI: [f64; 4] = [
    f64::from_bits(0x3FDD_AC67_0561_BB4F),
    f64::from_bits(0x3FE9_21FB_5444_2D18),
    f64::from_bits(0x3FEF_730B_D281_F69B),
    f64::from_bits(0x3FF9_21FB_5444_2D18),
];
const ATANLO: [f64; 4] = [
    f64::from_bits(0x3C7A_2B7F_222F_65E2),
    f64::from_bits(0x3C81_A626_3314_5C07),
    f64::from_bits(0x3C70_0788_7AF0_CBBD),
    f64::from_bits(0x3C91_A626_3314_5C07),
];
const AT: [f64; 11] = [
    f64::from_bits(0x3FD5_5555_5555_550D),
    f64::from_bits(0xBFC9_9999_9998_EBC4),
    f64::from_bits(0x3FC2_4924_9200_83FF),
    f64::from_bits(0xBFBC_71C6_FE23_1671),
    f64::from_bits(0x3FB7_45CD_C54C_206E),
    f64::from_bits(0xBFB3_B0F2_AF74_9A6D),
    f64::from_bits(0x3FB1_0D66_A0D0_3D51),
    f64::from_bits(0xBFAD_DE2D_52DE_FD9A),
    f64::from_bits(0x3FA9_7B4B_2476_0DEB),
    f64::from_bits(0xBFA2_B444_2C6A_6C2F),
    f64::from_bits(0x3F90_AD3A_E322_DA11),
];
const PI: f64 = f64::from_bits(0x4009_21FB_5444_2D18);
const PI_LO: f64 = f64::from_bits(0x3CA1_A626_3314_5C07);

/// `high` as the bits of |x| it bounds from above: |x|'s high word ≤ `high` exactly when |x|'s
/// bits ≤ this (the tests run on whole 64-bit lanes, which vectorise).
const fn at_most(high: u64) -> u64 {
    (high << 32) | 0xffff_ffff
}

const HIGH_WORD: u64 = 0xffff_ffff_0000_0000;

/// msun's reduction of `L` values by multiples of π/2 where it takes one of its short paths
/// (|x| ≤ 9π/4 away from the multiples it sends to its exact path), lane by lane as
/// `rem_pio2` writes it for each multiple k: the remainders `y0 + y1`, the quadrant's parts,
/// and the lanes left to the scalar function.
struct Reduced<const L: usize> {
    y0: F<L>,
    y1: F<L>,
    /// |x| ≤ π/4: the remainder is x itself (msun's kernels take their `iy = 0` form).
    unreduced: Mask<L>,
    /// `n` is odd: the sine is the kernel's cosine and the cosine its sine.
    odd: Mask<L>,
    sin_negated: Mask<L>,
    cos_negated: Mask<L>,
    scalar: Mask<L>,
}

#[inline(always)]
fn reduce<const L: usize>(x: F<L>) -> Reduced<L> {
    let magnitude = x.abs_bits();
    let beyond = |high: u64| magnitude.gt(at_most(high));
    // The multiple k of π/2 is how many of these |x| passes (msun's thresholds, nested).
    let (k1, k2, k3, k4) = (beyond(0x3fe9_21fb), beyond(0x4002_d97c), beyond(0x400f_6a7a), beyond(0x4015_fdbc));
    let scalar = beyond(0x401c_463b)
        | (k1 & !k3 & magnitude.masked_eq(0x000f_ffff_0000_0000, 0x0009_21fb_0000_0000))
        | magnitude.masked_eq(HIGH_WORD, 0x4012_d97c_0000_0000)
        | magnitude.masked_eq(HIGH_WORD, 0x4019_21fb_0000_0000);
    let k = F::one_where(k1) + F::one_where(k2) + F::one_where(k3) + F::one_where(k4);
    // x ∓ k·(π/2) in two parts (k·PIO2_1 is exact; subtracting a negated part is adding it).
    let toward_zero = F::splat(1.0).with_sign_of(x);
    let (head, tail) = (toward_zero * (k * F::splat(PIO2_1)), toward_zero * (k * F::splat(PIO2_1T)));
    let z = x - head;
    let y0 = z - tail;
    let y1 = (z - y0) - tail;
    // n = ±k; n & 3 is k & 3 for x > 0 and (4 − k) & 3 for x < 0.
    let negative = x.sign_mask();
    let (two_or_three, one_or_two) = (k2 & !k4, k1 & !k3);
    Reduced {
        y0,
        y1,
        unreduced: !k1,
        odd: (k1 & !k2) | (k3 & !k4),
        sin_negated: Mask::select(negative, one_or_two, two_or_three),
        cos_negated: Mask::select(negative, two_or_three, one_or_two),
        scalar,
    }
}

/// The sines and cosines of `x`, each lane bit for bit [`super::sin_cos`].
#[inline]
pub fn sin_cos<const L: usize>(x: &Lanes<L>) -> (Lanes<L>, Lanes<L>) {
    let x = F(*x);
    let reduced = reduce(x);
    let (x0, y) = (reduced.y0, reduced.y1);
    let z = x0 * x0;
    let w = z * z;
    // k_sin: its `iy == 0` (unreduced) and `iy == 1` (reduced) forms round differently.
    let r = F::splat(S2) + z * (F::splat(S3) + z * F::splat(S4)) + z * w * (F::splat(S5) + z * F::splat(S6));
    let v = z * x0;
    let sin_unreduced = x0 + v * (F::splat(S1) + z * r);
    let sin_reduced = x0 - ((z * (F::splat(0.5) * y - v * r) - y) - v * F::splat(S1));
    let s = F::select(reduced.unreduced, sin_unreduced, sin_reduced);
    // k_cos.
    let r = z * (F::splat(C1) + z * (F::splat(C2) + z * F::splat(C3)))
        + w * w * (F::splat(C4) + z * (F::splat(C5) + z * F::splat(C6)));
    let hz = F::splat(0.5) * z;
    let w = F::splat(1.0) - hz;
    let c = w + (((F::splat(1.0) - w) - hz) + (z * r - x0 * y));
    let (s, c) = (F::select(reduced.odd, c, s), F::select(reduced.odd, s, c));
    // Below 2^-27·√2 msun answers x and 1.
    let tiny = !x.abs_bits().gt(at_most(0x3e46_a09d));
    let mut sin = F::select(tiny, x, s.negated_where(reduced.sin_negated)).0;
    let mut cos = F::select(tiny, F::splat(1.0), c.negated_where(reduced.cos_negated)).0;
    if reduced.scalar.any() {
        for l in reduced.scalar.lanes() {
            (sin[l], cos[l]) = super::sin_cos(x.0[l]);
        }
    }
    (sin, cos)
}

/// The tangents of `x`, each lane bit for bit [`super::tan`].
#[inline]
pub fn tan<const L: usize>(x: &Lanes<L>) -> Lanes<L> {
    let x = F(*x);
    let reduced = reduce(x);
    // Below 2^-27 msun answers x.
    let tiny = !x.abs_bits().gt(at_most(0x3e3f_ffff));
    let mut out = F::select(tiny, x, k_tan(reduced.y0, reduced.y1, reduced.odd)).0;
    if reduced.scalar.any() {
        for l in reduced.scalar.lanes() {
            out[l] = super::tan(x.0[l]);
        }
    }
    out
}

/// msun's `__kernel_tan`, its branches as selects.
#[inline(always)]
fn k_tan<const L: usize>(x0: F<L>, y0: F<L>, odd: Mask<L>) -> F<L> {
    let big = x0.abs_bits().gt(at_most(0x3FE5_9427)); // |x| ≥ 0.6744
    let negative = x0.sign_mask();
    let (xs, ys) = (x0.negated_where(negative), y0.negated_where(negative));
    let x = F::select(big, (F::splat(PIO4) - xs) + (F::splat(PIO4_LO) - ys), x0);
    let y = F::select(big, F::splat(0.0), y0);
    let t = |i: usize| F::splat(T[i]);
    let z = x * x;
    let w = z * z;
    let r = t(1) + w * (t(3) + w * (t(5) + w * (t(7) + w * (t(9) + w * t(11)))));
    let v = z * (t(2) + w * (t(4) + w * (t(6) + w * (t(8) + w * (t(10) + w * t(12))))));
    let s = z * x;
    let r = y + z * (s * (r + v) + y) + s * t(0);
    let w = x + r;
    let sign = F::select(odd, F::splat(-1.0), F::splat(1.0)); // 1 − 2·odd
    let two = F::splat(2.0);
    let from_big = (sign - two * (x + (r - w * w / (w + sign)))).negated_where(negative);
    // −1/(x + r) to within an ulp, as msun takes it.
    let w0 = w.with_low_word_zeroed();
    let v = r - (w0 - x);
    let a = F::splat(-1.0) / w;
    let a0 = a.with_low_word_zeroed();
    let from_odd = a0 + a * (F::splat(1.0) + a0 * w0 + a0 * v);
    F::select(big, from_big, F::select(odd, from_odd, w))
}

/// The angles of the vectors (`x`, `y`), each lane bit for bit [`super::atan2`]`(y, x)`.
#[inline]
pub fn atan2<const L: usize>(y: &Lanes<L>, x: &Lanes<L>) -> Lanes<L> {
    let (y, x) = (F(*y), F(*x));
    let (iy, ix) = (y.abs_bits().shifted_right(32), x.abs_bits().shifted_right(32));
    let t = (y / x).abs();
    // msun's special cases: a NaN, x = 1 (atan(y) directly), a zero, an infinity, and ratios
    // beyond 2^64 either way.
    let scalar = x.is_nan()
        | y.is_nan()
        | x.eq(1.0)
        | y.eq(0.0)
        | x.eq(0.0)
        | ix.gt(0x7fef_ffff)
        | iy.gt(0x7fef_ffff)
        | iy.gt_lanes(ix.plus(64 << 20))
        | (x.sign_mask() & ix.gt_lanes(iy.plus(64 << 20)))
        | t.abs_bits().gt(at_most(0x440f_ffff));
    let z = atan_of_non_negative(t);
    let right = z.negated_where(y.sign_mask());
    let pi = F::splat(PI);
    let pi_lo = F::splat(PI_LO);
    let left = F::select(y.sign_mask(), (z - pi_lo) - pi, pi - (z - pi_lo));
    let mut out = F::select(x.sign_mask(), left, right).0;
    if scalar.any() {
        for l in scalar.lanes() {
            out[l] = super::atan2(y.0[l], x.0[l]);
        }
    }
    out
}

/// msun's `atan` of `t` ≥ 0 below 2^66, its intervals as selects.
#[inline(always)]
fn atan_of_non_negative<const L: usize>(t: F<L>) -> F<L> {
    let bits = t.abs_bits();
    let near_zero = !bits.gt(at_most(0x3fdb_ffff)); // t < 7/16
    let (past_11_16, past_19_16, past_39_16) =
        (bits.gt(at_most(0x3fe5_ffff)), bits.gt(at_most(0x3ff2_ffff)), bits.gt(at_most(0x4003_7fff)));
    let by_interval =
        |v: [F<L>; 4]| F::select(past_39_16, v[3], F::select(past_19_16, v[2], F::select(past_11_16, v[1], v[0])));
    let c = F::splat;
    // Each interval's argument as msun writes it (t / 1 is t).
    let numerator = F::select(near_zero, t, by_interval([c(2.) * t - c(1.), t - c(1.), t - c(1.5), c(-1.)]));
    let denominator = F::select(near_zero, c(1.0), by_interval([c(2.) + t, t + c(1.), c(1.) + c(1.5) * t, t]));
    let x = numerator / denominator;
    let z = x * x;
    let w = z * z;
    let at = |i: usize| c(AT[i]);
    let s1 = z * (at(0) + w * (at(2) + w * (at(4) + w * (at(6) + w * (at(8) + w * at(10))))));
    let s2 = w * (at(1) + w * (at(3) + w * (at(5) + w * (at(7) + w * at(9)))));
    let (hi, lo) = (by_interval(ATANHI.map(c)), by_interval(ATANLO.map(c)));
    let from_table = hi - (x * (s1 + s2) - lo - x);
    let from_zero = x - x * (s1 + s2);
    // Below 2^-27 msun returns t itself.
    F::select(!bits.gt(at_most(0x3e3f_ffff)), t, F::select(near_zero, from_zero, from_table))
}
