//! exp, sin/cos on a half turn and the normal CDF Φ without branches or library calls, so that
//! a loop over quadrature nodes made of them compiles to SIMD lanes
//! ([`crate::quadrature_lanes`]).
//!
//! The C library's `erfc`, `exp` and `sin_cos` are calls the compiler cannot vectorize, and they
//! were two thirds of a quadrature's time. These are polynomials (Horner) and selects, in
//! plain multiplies and adds: no fused multiply-add, so a loop compiled for AVX2 gives the bits
//! of the same loop compiled for the baseline, and every build the same P. Their errors (the
//! tests measure them against the C library's): exp 2 ulp, sin and cos 4e-16, Φ 5e-16 absolute
//! (the tail Φ(−|x|) to 3e-14 of itself), against the quadrature's own error of about 1e-5.

/// ⌊x·log₂e⌉ lands in the low bits of x·log₂e + this (1.5·2⁵²): the rounding of the sum.
const ROUNDING_SHIFT: f64 = 6_755_399_441_055_744.0;
/// ln 2 in two parts (the first with 21 trailing zero bits, so n·LN2_HI is exact for |n| < 2²¹).
const LN2_HI: f64 = 0.693_147_180_369_123_8;
const LN2_LO: f64 = 1.908_214_929_270_587_7e-10;
/// Below this exp is taken here (e⁻⁷⁰⁸ ≈ 3e-308, still a normal number).
const EXP_FLOOR: f64 = -708.0;

/// eˣ for x ≤ 0 (at x below −708, e⁻⁷⁰⁸; NaN stays NaN): x = n·ln 2 + r with |r| ≤ ½ ln 2,
/// e^r by its Taylor series to r¹³ (the next term is below 4e-18), times 2ⁿ built in the
/// exponent bits.
#[inline(always)]
pub fn exp(x: f64) -> f64 {
    let x = if x > EXP_FLOOR || x.is_nan() {
        x
    } else {
        EXP_FLOOR
    };
    let shifted = x * std::f64::consts::LOG2_E + ROUNDING_SHIFT;
    let n = shifted - ROUNDING_SHIFT;
    let r = (x - n * LN2_HI) - n * LN2_LO;
    let mut p = 1.0 / 6_227_020_800.0; // 1/13!
    for k in (0..13).rev() {
        p = p * r + INVERSE_FACTORIALS[k];
    }
    let power = (shifted.to_bits() as i64 - ROUNDING_SHIFT.to_bits() as i64 + 1023) << 52;
    p * f64::from_bits(power as u64)
}

/// 1/k! for k = 0..=12.
const INVERSE_FACTORIALS: [f64; 13] = [
    1.0,
    1.0,
    1.0 / 2.0,
    1.0 / 6.0,
    1.0 / 24.0,
    1.0 / 120.0,
    1.0 / 720.0,
    1.0 / 5040.0,
    1.0 / 40_320.0,
    1.0 / 362_880.0,
    1.0 / 3_628_800.0,
    1.0 / 39_916_800.0,
    1.0 / 479_001_600.0,
];

/// (sin t, cos t) for |t| ≤ π/2 (asin's range), by their Taylor series to t²¹ and t²⁰ (the
/// next terms are below 2e-17 there).
#[inline(always)]
pub fn sin_cos(t: f64) -> (f64, f64) {
    let t2 = t * t;
    // sin: t·Σ (−t²)ᵏ/(2k+1)!; cos: Σ (−t²)ᵏ/(2k)!; k = 10 down to 0.
    let (mut s, mut c) = (SIN_TERMS[10], COS_TERMS[10]);
    for k in (0..10).rev() {
        s = s * t2 + SIN_TERMS[k];
        c = c * t2 + COS_TERMS[k];
    }
    (t * s, c)
}

/// (−1)ᵏ/(2k+1)! for k = 0..=10.
const SIN_TERMS: [f64; 11] = [
    1.0,
    -1.0 / 6.0,
    1.0 / 120.0,
    -1.0 / 5040.0,
    1.0 / 362_880.0,
    -1.0 / 39_916_800.0,
    1.0 / 6_227_020_800.0,
    -1.0 / 1_307_674_368_000.0,
    1.0 / 355_687_428_096_000.0,
    -1.0 / 121_645_100_408_832_000.0,
    1.0 / 51_090_942_171_709_440_000.0,
];

/// (−1)ᵏ/(2k)! for k = 0..=10.
const COS_TERMS: [f64; 11] = [
    1.0,
    -1.0 / 2.0,
    1.0 / 24.0,
    -1.0 / 720.0,
    1.0 / 40_320.0,
    -1.0 / 3_628_800.0,
    1.0 / 479_001_600.0,
    -1.0 / 87_178_291_200.0,
    1.0 / 20_922_789_888_000.0,
    -1.0 / 6_402_373_705_728_000.0,
    1.0 / 2_432_902_008_176_640_000.0,
];

/// From |x| = this up Φ is taken as 0 or 1 (Φ(−8.5) ≈ 1e-17).
pub const PHI_SATURATED: f64 = 8.5;

/// erfc(y)·e^{y²} (the scaled complementary error function) for y ∈ [0, ERFCX_Y_MAX], as a
/// polynomial in v = t·ERFCX_V_SCALE + ERFCX_V_OFFSET ∈ [−1, 1], t = 2/(2 + y): a Chebyshev
/// fit of degree 19 in v (error 3.5e-17; `grasper/fit/erfcx.py` computes it with mpmath), the
/// highest degree first.
const ERFCX_IN_V: [f64; 20] = [
    1.041_906_903_571_055_3e-10,
    -3.321_514_516_710_688e-10,
    -2.860_947_219_617_218_7e-10,
    3.622_124_659_400_657e-9,
    -8.030_874_283_768_867e-9,
    -6.419_729_746_846_507_5e-9,
    9.156_522_851_329_142e-8,
    -2.132_708_112_342_684_6e-7,
    -2.849_986_993_570_422_4e-7,
    2.970_206_669_018_062_5e-6,
    -4.553_406_821_590_591_6e-6,
    -2.329_263_097_142_093_8e-5,
    1.042_405_934_322_191_8e-4,
    1.339_372_390_938_810_5e-4,
    -1.703_244_534_730_680_1e-3,
    -1.663_039_764_265_504_9e-3,
    3.342_998_315_501_731_5e-2,
    1.703_939_054_359_914_5e-1,
    4.225_266_256_550_1e-1,
    3.768_028_860_983_922_4e-1,
];
/// The fit's range of y: |x| up to 6.1·√2 ≈ 8.63, beyond [`PHI_SATURATED`].
const ERFCX_Y_MAX: f64 = 6.1;
/// v = t·scale + offset maps t ∈ [2/(2 + 6.1), 1] onto [−1, 1].
const ERFCX_V_SCALE: f64 = 2.655_737_704_918_032_6;
const ERFCX_V_OFFSET: f64 = -1.655_737_704_918_032_8;

/// The standard normal CDF: Φ(−|x|) = ½ erfc(|x|/√2) = ½ e^{−y²} erfcx(y), y = |x|/√2; 0 and 1
/// from |x| ≥ [`PHI_SATURATED`]; NaN stays NaN.
#[inline(always)]
pub fn phi(x: f64) -> f64 {
    let magnitude = x.abs();
    let y = magnitude * std::f64::consts::FRAC_1_SQRT_2;
    let y = if y < ERFCX_Y_MAX { y } else { ERFCX_Y_MAX };
    let v = 2.0 / (2.0 + y) * ERFCX_V_SCALE + ERFCX_V_OFFSET;
    let mut scaled = ERFCX_IN_V[0];
    for &c in &ERFCX_IN_V[1..] {
        scaled = scaled * v + c;
    }
    let tail = 0.5 * exp(-(y * y)) * scaled;
    let tail = if magnitude < PHI_SATURATED { tail } else { 0.0 };
    let p = if x < 0.0 { tail } else { 1.0 - tail };
    if x.is_nan() {
        x
    } else {
        p
    }
}

/// Φ(b) − Φ(a).
#[inline(always)]
pub fn phi_between(a: f64, b: f64) -> f64 {
    phi(b) - phi(a)
}

/// The standard normal density.
#[inline(always)]
pub fn density(x: f64) -> f64 {
    exp(-0.5 * x * x) * FRAC_1_SQRT_2PI
}

/// 1/√(2π).
const FRAC_1_SQRT_2PI: f64 = 0.398_942_280_401_432_7;

#[cfg(test)]
mod tests {
    use super::*;

    /// Φ by the C library's erfc.
    fn phi_libm(x: f64) -> f64 {
        0.5 * crate::probability::erfc(-x / std::f64::consts::SQRT_2)
    }

    fn grid(lo: f64, hi: f64, n: usize) -> impl Iterator<Item = f64> {
        (0..=n).map(move |i| lo + (hi - lo) * i as f64 / n as f64)
    }

    #[test]
    fn exp_is_within_two_ulps_of_the_c_library() {
        let mut worst: f64 = 0.0;
        for x in grid(-708.0, 0.0, 400_000).chain(grid(-1.0, 0.0, 100_000)) {
            let (got, want) = (exp(x), x.exp());
            worst = worst.max((got - want).abs() / want);
        }
        assert!(worst <= 2.0 * f64::EPSILON, "relative error {worst:e}");
        assert_eq!(exp(0.0), 1.0);
        assert_eq!(exp(-800.0), exp(EXP_FLOOR));
        assert!(exp(-800.0) < 1e-307 && exp(-800.0) > 0.0);
        assert!(exp(f64::NAN).is_nan());
    }

    #[test]
    fn sin_and_cos_are_the_c_librarys_within_4e_16_on_a_half_turn() {
        let half = std::f64::consts::FRAC_PI_2;
        let (mut ws, mut wc): (f64, f64) = (0.0, 0.0);
        for t in grid(-half, half, 200_000) {
            let (s, c) = sin_cos(t);
            ws = ws.max((s - t.sin()).abs());
            wc = wc.max((c - t.cos()).abs());
        }
        assert!(ws <= 4e-16 && wc <= 4e-16, "sin {ws:e}, cos {wc:e}");
        assert_eq!(sin_cos(0.0), (0.0, 1.0));
    }

    #[test]
    fn phi_is_the_c_librarys_within_5e_16_and_its_tail_within_3e_14_of_itself() {
        let (mut absolute, mut tail): (f64, f64) = (0.0, 0.0);
        for x in grid(-40.0, 40.0, 400_000).chain(grid(-9.0, 9.0, 400_000)) {
            let (got, want) = (phi(x), phi_libm(x));
            absolute = absolute.max((got - want).abs());
            if x < 0.0 && x > -PHI_SATURATED {
                tail = tail.max((got - want).abs() / want);
            }
        }
        assert!(absolute <= 5e-16, "absolute error {absolute:e}");
        assert!(tail <= 3e-14, "relative error of the tail {tail:e}");
        // Saturated ends, the centre, and NaN.
        assert_eq!(
            (
                phi(8.5),
                phi(-8.5),
                phi(f64::INFINITY),
                phi(f64::NEG_INFINITY)
            ),
            (1.0, 0.0, 1.0, 0.0)
        );
        assert!((phi(0.0) - 0.5).abs() <= f64::EPSILON);
        assert!(phi(f64::NAN).is_nan() && phi_between(0.0, f64::NAN).is_nan());
        assert!((density(0.0) - 1.0 / (2.0 * std::f64::consts::PI).sqrt()).abs() <= 1e-16);
    }
}
