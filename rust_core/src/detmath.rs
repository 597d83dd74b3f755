//! Sine, cosine and arcsine in plain IEEE-754 arithmetic: the same bits on every CPU and OS.
//!
//! The dynamics need six trigonometric values and two arcsines per step, and with the
//! platform's libm those calls were about 40% of a batch step. The platform's libm is also not
//! the same everywhere: glibc picks an FMA or a non-FMA variant at run time, and macOS and
//! Windows ship other implementations, so "the same seed gives the same trajectory" held only
//! per libm. These functions are the fdlibm algorithms (the kernels of FreeBSD's and musl's
//! `sin`, `cos` and `asin`, errors under 1 ulp) written without branches on the argument's
//! value in the common range, with multiplications and additions only (Rust never fuses them
//! into FMAs), so:
//!
//! - every build gives the same bits, whether the compiler keeps them scalar or vectorises
//!   them (SSE2 or AVX2 lanes round exactly like scalar operations);
//! - they inline, and a loop of them over arrays vectorises.
//!
//! [`sin_cos`] reduces its argument by Cody-Waite with pi/2 in three 33-bit parts (118 bits),
//! exact enough for `|x| <= REDUCE_LIMIT`; beyond that (never reached by the dynamics, whose
//! angles stay within a few radians) it falls back to the platform's `sin_cos`.

// The constants are fdlibm's, digit for digit as published (more digits than a double holds).
#![allow(clippy::excessive_precision)]

/// Largest `|x|` that [`sin_cos`] reduces itself (about 1.6 million radians).
pub const REDUCE_LIMIT: f64 = (1u64 << 20) as f64 * std::f64::consts::FRAC_PI_2;

// Cody-Waite pi/2 (fdlibm's __rem_pio2): first 33 bits, next 33 bits, and their tails.
const INV_PIO2: f64 = std::f64::consts::FRAC_2_PI; // fdlibm's invpio2, the same double
const PIO2_1: f64 = 1.57079632673412561417e+00;
const PIO2_2: f64 = 6.07710050630396597660e-11;
const PIO2_2T: f64 = 2.02226624879595063154e-21;
/// 1.5 * 2^52: adding it rounds to an integer held in the low bits of the mantissa.
const TOINT: f64 = 6755399441055744.0;

// fdlibm __kernel_sin, on [-pi/4, pi/4].
const S1: f64 = -1.666_666_666_666_663_243_48e-01;
const S2: f64 = 8.333_333_333_322_489_461_24e-03;
const S3: f64 = -1.984_126_982_985_794_931_34e-04;
const S4: f64 = 2.755_731_370_707_006_767_89e-06;
const S5: f64 = -2.505_076_025_340_686_341_95e-08;
const S6: f64 = 1.589_690_995_211_550_102_21e-10;

// fdlibm __kernel_cos, on [-pi/4, pi/4].
const C1: f64 = 4.166_666_666_666_660_190_37e-02;
const C2: f64 = -1.388_888_888_887_410_957_49e-03;
const C3: f64 = 2.480_158_728_947_672_941_78e-05;
const C4: f64 = -2.755_731_435_139_066_330_35e-07;
const C5: f64 = 2.087_572_321_298_174_827_90e-09;
const C6: f64 = -1.135_964_755_778_819_482_65e-11;

/// `sin(x + y)` for `|x + y| <= pi/4`, `y` the tail of `x`.
#[inline(always)]
fn kernel_sin(x: f64, y: f64) -> f64 {
    let z = x * x;
    let w = z * z;
    let r = S2 + z * (S3 + z * S4) + z * w * (S5 + z * S6);
    let v = z * x;
    x - ((z * (0.5 * y - v * r) - y) - v * S1)
}

/// `cos(x + y)` for `|x + y| <= pi/4`, `y` the tail of `x`.
#[inline(always)]
fn kernel_cos(x: f64, y: f64) -> f64 {
    let z = x * x;
    let w = z * z;
    let r = z * (C1 + z * (C2 + z * C3)) + w * w * (C4 + z * (C5 + z * C6));
    let hz = 0.5 * z;
    let w = 1.0 - hz;
    w + (((1.0 - w) - hz) + (z * r - x * y))
}

/// `(sin x, cos x)` with no branch on `x`, valid for `|x| <= REDUCE_LIMIT` (and NaN in, NaN
/// out). This is what [`sin_cos`] computes in that range, bit for bit; a loop of it vectorises.
#[inline(always)]
pub fn sin_cos_reduced(x: f64) -> (f64, f64) {
    // n = round(x * 2/pi), also as an integer in the low bits of `t`.
    let t = x * INV_PIO2 + TOINT;
    let q = t.to_bits();
    let n = t - TOINT;
    // x - n pi/2 to 118 bits (fdlibm's second round, done unconditionally).
    let r = x - n * PIO2_1;
    let w = n * PIO2_2;
    let hi = r - w;
    let w = n * PIO2_2T - ((r - hi) - w);
    let y0 = hi - w;
    let y1 = (hi - y0) - w;
    let s = kernel_sin(y0, y1);
    let c = kernel_cos(y0, y1);
    // Quadrant n mod 4: (s, c), (c, -s), (-s, -c), (-c, s).
    let odd = q & 1 == 1;
    let (sv, cv) = if odd { (c, s) } else { (s, c) };
    let sin_sign = (q & 2) << 62;
    let cos_sign = (q.wrapping_add(1) & 2) << 62;
    (
        f64::from_bits(sv.to_bits() ^ sin_sign),
        f64::from_bits(cv.to_bits() ^ cos_sign),
    )
}

/// `(sin x, cos x)`, each within 1 ulp, the same bits on every platform for
/// `|x| <= REDUCE_LIMIT`.
#[inline(always)]
pub fn sin_cos(x: f64) -> (f64, f64) {
    if x.abs() <= REDUCE_LIMIT || x.is_nan() {
        sin_cos_reduced(x)
    } else {
        x.sin_cos()
    }
}

// fdlibm __ieee754_asin.
const PIO2_HI: f64 = std::f64::consts::FRAC_PI_2; // fdlibm's pio2_hi, the same double
const PIO2_LO: f64 = 6.123_233_995_736_766_035_87e-17;
const PS0: f64 = 1.666_666_666_666_666_574_15e-01;
const PS1: f64 = -3.255_658_186_224_009_154_05e-01;
const PS2: f64 = 2.012_125_321_348_629_258_81e-01;
const PS3: f64 = -4.005_553_450_067_941_140_27e-02;
const PS4: f64 = 7.915_349_942_898_145_321_76e-04;
const PS5: f64 = 3.479_331_075_960_211_675_70e-05;
const QS1: f64 = -2.403_394_911_734_414_218_78e+00;
const QS2: f64 = 2.020_945_760_233_505_694_71e+00;
const QS3: f64 = -6.882_839_716_054_532_930_30e-01;
const QS4: f64 = 7.703_815_055_590_193_527_91e-02;

#[inline(always)]
fn asin_r(z: f64) -> f64 {
    let p = z * (PS0 + z * (PS1 + z * (PS2 + z * (PS3 + z * (PS4 + z * PS5)))));
    let q = 1.0 + z * (QS1 + z * (QS2 + z * (QS3 + z * QS4)));
    p / q
}

/// [`asin`] for `|x| < 0.5`, bit for bit (its first range, with no sqrt and one division).
/// Outside that range its result is wrong.
#[inline(always)]
pub fn asin_small(x: f64) -> f64 {
    x + x * asin_r(x * x)
}

/// `asin x`, within 1 ulp, for `x` in [-1, 1] (NaN outside). The two ranges of fdlibm are
/// plain `if`s over pure arithmetic: scalar code branches, and a vectorised loop computes both
/// and selects, with the same bits.
#[inline(always)]
pub fn asin(x: f64) -> f64 {
    let ax = x.abs();
    if ax < 0.5 {
        // x + x R(x^2): x itself for tiny x (the correction is under half an ulp).
        asin_small(x)
    } else {
        // pi/2 - 2 asin(sqrt((1 - |x|) / 2)), with the sqrt split for |x| <= 0.975. |x| > 1
        // takes the sqrt of a negative number: NaN, as asin.
        let z = (1.0 - ax) * 0.5;
        let s = z.sqrt();
        let r = asin_r(z);
        let v = if ax > 0.975 {
            PIO2_HI - (2.0 * (s + s * r) - PIO2_LO)
        } else {
            let f = f64::from_bits(s.to_bits() & 0xffff_ffff_0000_0000);
            let c = (z - f * f) / (s + f);
            0.5 * PIO2_HI - (2.0 * s * r - (PIO2_LO - 2.0 * c) - (0.5 * PIO2_HI - 2.0 * f))
        };
        f64::from_bits(v.to_bits() | (x.to_bits() & (1 << 63)))
    }
}

// fdlibm __ieee754_log (musl's log.c).
const LN2_HI: f64 = 6.931_471_803_691_238_164_90e-01;
const LN2_LO: f64 = 1.908_214_929_270_587_700_02e-10;
const LG1: f64 = 6.666_666_666_666_735_130_00e-01;
const LG2: f64 = 3.999_999_999_940_941_908_00e-01;
const LG3: f64 = 2.857_142_874_366_239_149_00e-01;
const LG4: f64 = 2.222_219_843_214_978_396_00e-01;
const LG5: f64 = 1.818_357_216_161_805_012_00e-01;
const LG6: f64 = 1.531_383_769_920_937_332_00e-01;
const LG7: f64 = 1.479_819_860_511_658_591_00e-01;

/// `ln x`, within 1 ulp, for positive normal `x` (fdlibm's algorithm in plain arithmetic,
/// so the same bits on every CPU; the observation noise's Box-Muller uses it). Zero,
/// subnormals, negative numbers, infinities and NaN are outside its domain: the result is
/// then unspecified (but never undefined behaviour).
#[inline]
pub fn ln(x: f64) -> f64 {
    let bits = x.to_bits();
    let mut hx = (bits >> 32) as u32;
    // Reduce x into [sqrt(2)/2, sqrt(2)]: x = 2^k (1 + f).
    hx = hx.wrapping_add(0x3ff0_0000 - 0x3fe6_a09e);
    let k = (hx >> 20) as i32 - 0x3ff;
    hx = (hx & 0x000f_ffff) + 0x3fe6_a09e;
    let m = f64::from_bits(((hx as u64) << 32) | (bits & 0xffff_ffff));
    let f = m - 1.0;
    let hfsq = 0.5 * f * f;
    let s = f / (2.0 + f);
    let z = s * s;
    let w = z * z;
    let t1 = w * (LG2 + w * (LG4 + w * LG6));
    let t2 = z * (LG1 + w * (LG3 + w * (LG5 + w * LG7)));
    let r = t2 + t1;
    let dk = k as f64;
    s * (hfsq + r) + dk * LN2_LO - hfsq + f + dk * LN2_HI
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ulps(a: f64, b: f64) -> u64 {
        if a == b {
            return 0;
        }
        let key = |v: f64| {
            let i = v.to_bits() as i64;
            if i < 0 {
                i64::MIN - i
            } else {
                i
            }
        };
        key(a).abs_diff(key(b))
    }

    /// A deterministic spread of points (splitmix64).
    fn points(n: usize, lo: f64, hi: f64, seed: u64) -> impl Iterator<Item = f64> {
        let mut z = seed;
        (0..n).map(move |_| {
            z = z.wrapping_add(0x9e37_79b9_7f4a_7c15);
            let mut v = z;
            v = (v ^ (v >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
            v = (v ^ (v >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
            v ^= v >> 31;
            lo + (hi - lo) * ((v >> 11) as f64 / (1u64 << 53) as f64)
        })
    }

    fn check_sin_cos(xs: impl Iterator<Item = f64>) {
        for x in xs {
            let (s, c) = sin_cos(x);
            assert!(
                ulps(s, x.sin()) <= 1,
                "sin({x:e}) = {s:e}, libm {:e}",
                x.sin()
            );
            assert!(
                ulps(c, x.cos()) <= 1,
                "cos({x:e}) = {c:e}, libm {:e}",
                x.cos()
            );
        }
    }

    /// The next double up (`f64::next_up`, which needs Rust 1.86), for finite `x`.
    fn next_up(x: f64) -> f64 {
        if x == 0.0 {
            f64::from_bits(1)
        } else if x > 0.0 {
            f64::from_bits(x.to_bits() + 1)
        } else {
            f64::from_bits(x.to_bits() - 1)
        }
    }

    #[test]
    #[allow(clippy::approx_constant)] // the point: fdlibm's digits give std's doubles
    fn fdlibm_constants_are_the_std_doubles() {
        assert_eq!(6.36619772367581382433e-01, INV_PIO2);
        assert_eq!(1.57079632679489655800e+00, PIO2_HI);
    }

    #[test]
    fn sin_cos_within_one_ulp_of_libm_over_the_dynamics_range() {
        check_sin_cos(points(400_000, -8.0, 8.0, 1));
    }

    #[test]
    fn sin_cos_within_one_ulp_for_small_and_large_arguments() {
        check_sin_cos(points(100_000, -1e-3, 1e-3, 2));
        check_sin_cos(points(100_000, -1e4, 1e4, 3));
        check_sin_cos(points(50_000, -REDUCE_LIMIT, REDUCE_LIMIT, 4));
        // Near multiples of pi/2, where the reduction cancels most bits.
        for k in -2000i32..=2000 {
            let m = k as f64 * std::f64::consts::FRAC_PI_2;
            let mut x = m;
            for _ in 0..4 {
                check_sin_cos([x, -x].into_iter());
                x = next_up(x);
            }
        }
    }

    #[test]
    fn sin_cos_special_values() {
        assert_eq!(sin_cos(0.0), (0.0, 1.0));
        let (s, c) = sin_cos(-0.0);
        assert!(s == 0.0 && s.is_sign_negative() && c == 1.0);
        for x in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            let (s, c) = sin_cos(x);
            assert!(s.is_nan() && c.is_nan(), "{x}");
        }
        let tiny = 1e-300;
        assert_eq!(sin_cos(tiny), (tiny, 1.0));
        // Beyond the reduction limit the platform's result is returned.
        let big = 1e9;
        assert_eq!(sin_cos(big), big.sin_cos());
    }

    #[test]
    fn reduced_and_checked_agree_bit_for_bit_in_range() {
        for x in points(100_000, -REDUCE_LIMIT, REDUCE_LIMIT, 5) {
            let (a, b) = sin_cos(x);
            let (c, d) = sin_cos_reduced(x);
            assert_eq!((a.to_bits(), b.to_bits()), (c.to_bits(), d.to_bits()));
        }
    }

    #[test]
    fn asin_within_one_ulp_of_libm() {
        for x in points(400_000, -1.0, 1.0, 6)
            .chain(points(100_000, -1e-4, 1e-4, 7))
            .chain(points(100_000, 0.97, 1.0, 8))
            .chain(points(100_000, -0.51, -0.49, 9))
        {
            let a = asin(x);
            assert!(
                ulps(a, x.asin()) <= 1,
                "asin({x:e}) = {a:e}, libm {:e}",
                x.asin()
            );
        }
    }

    #[test]
    fn asin_small_is_asin_below_one_half() {
        for x in points(200_000, -0.5, 0.5, 10).filter(|x| x.abs() < 0.5) {
            assert_eq!(asin_small(x).to_bits(), asin(x).to_bits(), "{x:e}");
        }
        let below = f64::from_bits(0.5f64.to_bits() - 1);
        assert_eq!(asin_small(below), asin(below));
        assert_eq!(asin_small(-below), asin(-below));
    }

    #[test]
    fn asin_special_values() {
        assert_eq!(asin(1.0), std::f64::consts::FRAC_PI_2);
        assert_eq!(asin(-1.0), -std::f64::consts::FRAC_PI_2);
        assert_eq!(asin(0.5), 0.5f64.asin());
        assert_eq!(asin(-0.975), (-0.975f64).asin());
        let z = asin(-0.0);
        assert!(z == 0.0 && z.is_sign_negative());
        assert_eq!(asin(1e-300), 1e-300);
        for x in [next_up(1.0), -2.0, f64::NAN, f64::INFINITY] {
            assert!(asin(x).is_nan(), "{x}");
        }
    }

    #[test]
    fn ln_is_within_one_ulp_of_std() {
        for x in points(100_000, 1e-16, 1.0, 3)
            .chain(points(10_000, 1.0, 1e6, 4))
            .chain([
                1.0,
                0.5,
                2.0,
                f64::MIN_POSITIVE,
                1.0 / (1u64 << 53) as f64,
                std::f64::consts::FRAC_1_SQRT_2,
            ])
        {
            assert!(ulps(ln(x), x.ln()) <= 1, "{x}: {} vs {}", ln(x), x.ln());
        }
        assert_eq!(ln(1.0), 0.0);
    }
}
