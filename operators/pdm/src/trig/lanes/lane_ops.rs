//! The few lane-wise operations the kernels are written in: each a loop over the lanes with no
//! branch, which the compiler turns into one vector instruction (or a few), and masks as
//! all-ones or all-zeros words, so that a select is three bit operations instead of a branch.
//!
//! Written here rather than taken from a SIMD crate because the kernels need exactly IEEE
//! addition, subtraction, multiplication and division lane by lane, never a fused
//! multiply-add, on any target (`wide`'s `mul_add`, for one, fuses where the CPU can); plain
//! arrays give the compiler nothing else to choose.

use std::ops::{Add, BitAnd, BitOr, Div, Mul, Not, Sub};

const SIGN: u64 = 0x8000_0000_0000_0000;

/// `L` floats.
#[derive(Clone, Copy)]
pub struct F<const L: usize>(pub [f64; L]);

/// `L` unsigned words (the bits of floats, or parts of them).
#[derive(Clone, Copy)]
pub struct U<const L: usize>([u64; L]);

/// `L` lanes' truth: all ones or all zeros.
#[derive(Clone, Copy)]
pub struct Mask<const L: usize>([u64; L]);

#[inline(always)]
fn lanes<const L: usize, T: Copy + Default>(value: impl Fn(usize) -> T) -> [T; L] {
    let mut out = [T::default(); L];
    for (l, slot) in out.iter_mut().enumerate() {
        *slot = value(l);
    }
    out
}

#[inline(always)]
fn truth(b: bool) -> u64 {
    u64::from(b).wrapping_neg()
}

impl<const L: usize> F<L> {
    #[inline(always)]
    pub fn splat(value: f64) -> Self {
        Self([value; L])
    }

    #[inline(always)]
    fn bits(self) -> [u64; L] {
        lanes(|l| self.0[l].to_bits())
    }

    #[inline(always)]
    fn from_bits(bits: [u64; L]) -> Self {
        Self(lanes(|l| f64::from_bits(bits[l])))
    }

    /// `if_true` where `mask`, else `if_false`.
    #[inline(always)]
    pub fn select(mask: Mask<L>, if_true: Self, if_false: Self) -> Self {
        let (t, f) = (if_true.bits(), if_false.bits());
        Self::from_bits(lanes(|l| (t[l] & mask.0[l]) | (f[l] & !mask.0[l])))
    }

    /// 1 where `mask`, else 0.
    #[inline(always)]
    pub fn one_where(mask: Mask<L>) -> Self {
        Self::from_bits(lanes(|l| 1.0f64.to_bits() & mask.0[l]))
    }

    #[inline(always)]
    pub fn abs(self) -> Self {
        let bits = self.bits();
        Self::from_bits(lanes(|l| bits[l] & !SIGN))
    }

    /// The bits of |x|.
    #[inline(always)]
    pub fn abs_bits(self) -> U<L> {
        let bits = self.bits();
        U(lanes(|l| bits[l] & !SIGN))
    }

    /// |self| with the sign of `sign` (`copysign`).
    #[inline(always)]
    pub fn with_sign_of(self, sign: Self) -> Self {
        let (m, s) = (self.bits(), sign.bits());
        Self::from_bits(lanes(|l| (m[l] & !SIGN) | (s[l] & SIGN)))
    }

    /// Where the sign bit is set (−0 included).
    #[inline(always)]
    pub fn sign_mask(self) -> Mask<L> {
        let bits = self.bits();
        Mask(lanes(|l| truth(bits[l] & SIGN != 0)))
    }

    /// −x where `mask`, else x (the sign bit flipped: exact).
    #[inline(always)]
    pub fn negated_where(self, mask: Mask<L>) -> Self {
        let bits = self.bits();
        Self::from_bits(lanes(|l| bits[l] ^ (mask.0[l] & SIGN)))
    }

    /// The float with its 32 low bits cleared.
    #[inline(always)]
    pub fn with_low_word_zeroed(self) -> Self {
        let bits = self.bits();
        Self::from_bits(lanes(|l| bits[l] & 0xffff_ffff_0000_0000))
    }

    #[inline(always)]
    pub fn is_nan(self) -> Mask<L> {
        Mask(lanes(|l| truth(self.0[l].is_nan())))
    }

    /// Where the value equals `value` (as floats: −0 equals 0).
    #[inline(always)]
    pub fn eq(self, value: f64) -> Mask<L> {
        Mask(lanes(|l| truth(self.0[l] == value)))
    }
}

macro_rules! float_op {
    ($trait:ident, $method:ident, $op:tt) => {
        impl<const L: usize> $trait for F<L> {
            type Output = Self;
            #[inline(always)]
            fn $method(self, other: Self) -> Self {
                Self(lanes(|l| self.0[l] $op other.0[l]))
            }
        }
    };
}
float_op!(Add, add, +);
float_op!(Sub, sub, -);
float_op!(Mul, mul, *);
float_op!(Div, div, /);

impl<const L: usize> U<L> {
    /// Where the word exceeds `bound`. The words compared are below 2^63 (magnitudes' bits,
    /// high words), so the signed comparison the vector units have is the unsigned one.
    #[inline(always)]
    pub fn gt(self, bound: u64) -> Mask<L> {
        Mask(lanes(|l| truth(self.0[l] as i64 > bound as i64)))
    }

    /// Where the word exceeds the other's, as [`U::gt`].
    #[inline(always)]
    pub fn gt_lanes(self, other: Self) -> Mask<L> {
        Mask(lanes(|l| truth(self.0[l] as i64 > other.0[l] as i64)))
    }

    /// Where `word & bits == value`.
    #[inline(always)]
    pub fn masked_eq(self, bits: u64, value: u64) -> Mask<L> {
        Mask(lanes(|l| truth(self.0[l] & bits == value)))
    }

    #[inline(always)]
    pub fn shifted_right(self, by: u32) -> Self {
        Self(lanes(|l| self.0[l] >> by))
    }

    #[inline(always)]
    pub fn plus(self, value: u64) -> Self {
        Self(lanes(|l| self.0[l].wrapping_add(value)))
    }
}

impl<const L: usize> Mask<L> {
    /// `if_true` where `mask`, else `if_false`.
    #[inline(always)]
    pub fn select(mask: Self, if_true: Self, if_false: Self) -> Self {
        Self(lanes(|l| (if_true.0[l] & mask.0[l]) | (if_false.0[l] & !mask.0[l])))
    }

    #[inline(always)]
    pub fn any(self) -> bool {
        self.0.iter().fold(0, |any, m| any | m) != 0
    }

    /// The lanes where the mask holds.
    pub fn lanes(self) -> impl Iterator<Item = usize> {
        (0..L).filter(move |&l| self.0[l] != 0)
    }
}

impl<const L: usize> BitAnd for Mask<L> {
    type Output = Self;
    #[inline(always)]
    fn bitand(self, other: Self) -> Self {
        Self(lanes(|l| self.0[l] & other.0[l]))
    }
}

impl<const L: usize> BitOr for Mask<L> {
    type Output = Self;
    #[inline(always)]
    fn bitor(self, other: Self) -> Self {
        Self(lanes(|l| self.0[l] | other.0[l]))
    }
}

impl<const L: usize> Not for Mask<L> {
    type Output = Self;
    #[inline(always)]
    fn not(self) -> Self {
        Self(lanes(|l| !self.0[l]))
    }
}
