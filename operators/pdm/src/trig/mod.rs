//! The elementary functions of the simulator and the scorer, the same bits on every machine.
//!
//! Every sine, cosine, tangent, arc tangent, arc cosine, hypotenuse and power of this crate goes
//! through here, to the [`libm`] crate: FreeBSD msun's algorithms (Sun's fdlibm, as musl has
//! them) in plain Rust arithmetic, which Rust never contracts into fused multiply-adds. So a
//! state, a sub-score or a progress is the same bits on any CPU and under any C library,
//! whichever of glibc's builds (FMA or not) or versions a machine has, and whether the
//! workspace is built for x86-64-v3 or plain x86-64.
//!
//! Why not the platform's libm (what `f64::sin` calls): until 2026-12-24 the crate called
//! glibc, and its rows then depended on the machine: glibc picks an FMA or an SSE2 build of
//! each function at load time (compiled with different contractions, so free to round
//! differently), and its versions changed the functions' last bits; NAVSIM itself computes with
//! numpy, which on AVX-512 CPUs calls Intel's SVML instead of the C library (numpy issue
//! #23523: `np.sin` and `math.sin` differ by 2^-53 there). So neither glibc's bits nor any one
//! machine's are "NAVSIM's numbers"; the reference cases are, and msun's functions (errors
//! below one ulp) match them as closely as glibc's did (`pdm check`, `tests/reference_cases.rs`).
//! msun's are also cheaper here: `sincos` shares one argument reduction between the sine and
//! the cosine, and the calls inline. Where the crate takes the same function of many values
//! (the tracker's four lanes, the 40 poses' headings, the 41 states' left normals) it calls
//! [`lanes`], which computes them in vector registers with each lane's bits the scalar
//! function's. Callgrind, streamed path of `pdm bench`'s AV2 scene and the 300-candidate
//! pool's first six candidates: 4,093 M instructions with glibc, 3,890 M with msun's scalar
//! functions, 3,469 M with the lanes.
//!
//! [`VERSION`] names this choice in the score context (`jobs`' `keys::score_context`), so that
//! rows scored with another library's bits are scored again rather than reused.

pub mod lanes;

/// The arithmetic the rows' bits depend on: part of the score context.
pub const VERSION: &str = "msun-libm-0.2";

/// The sine and cosine of `x` (one argument reduction for both).
#[inline]
pub fn sin_cos(x: f64) -> (f64, f64) {
    libm::sincos(x)
}

/// The sine of `x`: bit for bit the first of [`sin_cos`]`(x)`.
#[inline]
pub fn sin(x: f64) -> f64 {
    libm::sin(x)
}

/// The cosine of `x`: bit for bit the second of [`sin_cos`]`(x)`.
#[inline]
pub fn cos(x: f64) -> f64 {
    libm::cos(x)
}

/// The tangent of `x`.
#[inline]
pub fn tan(x: f64) -> f64 {
    libm::tan(x)
}

/// The angle of the vector (`x`, `y`) in (−π, π].
#[inline]
pub fn atan2(y: f64, x: f64) -> f64 {
    libm::atan2(y, x)
}

/// The arc cosine of `x`.
#[inline]
pub fn acos(x: f64) -> f64 {
    libm::acos(x)
}

/// √(x² + y²) without undue overflow or underflow.
#[inline]
pub fn hypot(x: f64, y: f64) -> f64 {
    libm::hypot(x, y)
}

/// `x` to the power `y`.
#[inline]
pub fn pow(x: f64, y: f64) -> f64 {
    libm::pow(x, y)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A spread of the angles the crate takes the sine and cosine of: headings in (−π, π],
    /// their left normals up to 3π/2, steering angles, and the edges of msun's reduction.
    fn angles() -> impl Iterator<Item = f64> {
        let golden = 0.754_877_666_246_692_7_f64;
        (0..200_000).map(move |i| (i as f64 * golden).fract() * 10.0 - 5.0).chain([
            0.0,
            -0.0,
            std::f64::consts::FRAC_PI_4,
            std::f64::consts::FRAC_PI_2,
            std::f64::consts::PI,
            -std::f64::consts::PI,
            1.5 * std::f64::consts::PI,
            1e-300,
            -1e-9,
        ])
    }

    #[test]
    fn sin_and_cos_are_the_halves_of_sin_cos() {
        for x in angles() {
            let (s, c) = sin_cos(x);
            assert_eq!((sin(x).to_bits(), cos(x).to_bits()), (s.to_bits(), c.to_bits()), "x = {x:e}");
        }
    }

    #[test]
    fn within_an_ulp_of_the_platform_functions() {
        let ulps = |a: f64, b: f64| (a.to_bits() as i64 - b.to_bits() as i64).unsigned_abs();
        let mut differing = 0;
        for x in angles() {
            let (s, c) = sin_cos(x);
            let (ps, pc) = x.sin_cos();
            assert!(ulps(s, ps) <= 1 && ulps(c, pc) <= 1, "x = {x:e}: {s:e} {c:e} against {ps:e} {pc:e}");
            assert!(ulps(tan(x / 4.0), (x / 4.0).tan()) <= 1, "tan {x:e}");
            assert!(ulps(atan2(s, c), s.atan2(c)) <= 1, "atan2 of {x:e}");
            assert!(ulps(acos(c), c.acos()) <= 1 && ulps(hypot(s, x), s.hypot(x)) <= 1, "acos, hypot {x:e}");
            differing += usize::from(s != ps || c != pc);
        }
        // The two libraries do round differently somewhere: this test compares two things.
        assert!(differing > 0);
    }
}
