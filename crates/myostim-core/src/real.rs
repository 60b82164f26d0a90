//! The umbrella float trait of the core.

use core::fmt::Debug;
use core::ops::{Add, AddAssign, Div, Mul, MulAssign, Neg, Sub, SubAssign};

/// The float type the core computes in: `f32` on the MCU, `f64` on the host.
///
/// Every transcendental function goes through `libm`, so an `f32` run gives the same
/// bits on x86_64 and on the Cortex-M4F. The trait is deliberately small so that a
/// host crate can implement it for a dual-number type and differentiate the simulation
/// exactly (forward mode).
pub trait Real:
    Copy
    + Debug
    + PartialOrd
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + AddAssign
    + SubAssign
    + MulAssign
    + 'static
{
    /// Converts a constant (rounding to nearest for `f32`).
    fn from_f64(x: f64) -> Self;
    /// The value as `f64` (for reporting and for comparisons with constants).
    fn to_f64(self) -> f64;
    /// e^self.
    fn exp(self) -> Self;
    /// Sine (argument in radians).
    fn sin(self) -> Self;
    /// Cosine (argument in radians).
    fn cos(self) -> Self;
    /// Absolute value.
    fn abs(self) -> Self;
    /// Square root.
    fn sqrt(self) -> Self;
    /// True unless NaN or ±∞.
    fn is_finite(self) -> bool;
    /// Natural logarithm (NaN for negative arguments, −∞ at 0).
    fn ln(self) -> Self;
    /// Hyperbolic tangent.
    fn tanh(self) -> Self;
    /// Arcsine (radians, for arguments in [−1, 1]).
    fn asin(self) -> Self;
    /// The machine epsilon of the type (2⁻²³ for `f32`, 2⁻⁵² for `f64`).
    fn epsilon() -> Self;

    /// 0.
    #[inline]
    fn zero() -> Self {
        Self::from_f64(0.0)
    }
    /// 1.
    #[inline]
    fn one() -> Self {
        Self::from_f64(1.0)
    }
    /// The larger of the two (`self` when they compare equal or unordered).
    #[inline]
    fn max(self, other: Self) -> Self {
        if other > self {
            other
        } else {
            self
        }
    }
    /// The smaller of the two (`self` when they compare equal or unordered).
    #[inline]
    fn min(self, other: Self) -> Self {
        if other < self {
            other
        } else {
            self
        }
    }

    // ---- Exact integer helpers (f32-friendly: no soft-float f64 on the Cortex-M4F) ----

    /// The nearest whole number (ties away from zero) to `self × scale`, the product
    /// taken in `f64`; `None` for NaN, ±∞ or a value below zero; values beyond
    /// `u32::MAX` saturate. `scale` is a small whole number in practice (1: µs, 1000:
    /// mA → µA). The default computes in `f64`; `f32` overrides it with an exact integer
    /// computation of the same value (an `f32` times a whole number below 2^29 is exact
    /// in `f64`), which costs tens of instructions instead of hundreds of soft-float ones.
    #[inline]
    fn round_scaled_u32(self, scale: f64) -> Option<u32> {
        round_scaled_u32_f64(self.to_f64(), scale)
    }

    /// The period (whole µs, nearest, ties away from zero, at least 1) of a frequency
    /// of `self` Hz, the quotient 10^6/`self` taken in `f64`; `None` unless `self > 0`.
    /// The default computes in `f64`; `f32` overrides it with an exact integer
    /// computation of the same value.
    #[inline]
    fn period_us(self) -> Option<u64> {
        period_us_f64(self.to_f64())
    }

    /// A time of `us` µs in seconds: `us × 10^-6` taken in `f64`, then rounded to the
    /// type (the value of `Micros::seconds`). The default computes in `f64`; `f32`
    /// overrides it below 2^24 µs (16.7 s) with one hardware division of the same value
    /// ([`micros_to_seconds_f32_exact`]).
    #[inline]
    fn micros_to_seconds(us: u64) -> Self {
        Self::from_f64(us as f64 * 1.0e-6)
    }
}

impl Real for f32 {
    #[inline]
    fn from_f64(x: f64) -> Self {
        x as f32
    }
    #[inline]
    fn to_f64(self) -> f64 {
        f64::from(self)
    }
    #[inline]
    fn exp(self) -> Self {
        libm::expf(self)
    }
    /// In f32 arithmetic (`sin_or_cos_f32`); `libm::sinf` (which computes in f64) only
    /// beyond |x| = 8192 rad.
    #[inline]
    fn sin(self) -> Self {
        match sin_or_cos_f32(self, false) {
            Some(s) => s,
            None => sinf_beyond(self),
        }
    }
    /// As [`Real::sin`].
    #[inline]
    fn cos(self) -> Self {
        match sin_or_cos_f32(self, true) {
            Some(c) => c,
            None => libm::cosf(self),
        }
    }
    #[inline]
    fn abs(self) -> Self {
        libm::fabsf(self)
    }
    #[inline]
    fn sqrt(self) -> Self {
        libm::sqrtf(self)
    }
    #[inline]
    fn is_finite(self) -> bool {
        f32::is_finite(self)
    }
    #[inline]
    fn ln(self) -> Self {
        libm::logf(self)
    }
    #[inline]
    fn tanh(self) -> Self {
        libm::tanhf(self)
    }
    #[inline]
    fn asin(self) -> Self {
        libm::asinf(self)
    }
    #[inline]
    fn epsilon() -> Self {
        f32::EPSILON
    }

    #[inline(always)]
    fn round_scaled_u32(self, scale: f64) -> Option<u32> {
        // A constant after inlining: the test folds away.
        if (1.0..=1_048_576.0).contains(&scale) && libm::trunc(scale) == scale {
            round_scaled_u32_f32_exact(self, scale as u32)
        } else {
            round_scaled_u32_f64(f64::from(self), scale)
        }
    }
    #[inline]
    fn period_us(self) -> Option<u64> {
        period_us_f32_exact(self).or_else(|| period_us_f64(f64::from(self)))
    }
    #[inline]
    fn micros_to_seconds(us: u64) -> Self {
        match micros_to_seconds_f32_exact(us) {
            Some(s) => s,
            None => (us as f64 * 1.0e-6) as f32,
        }
    }
}

impl Real for f64 {
    #[inline]
    fn from_f64(x: f64) -> Self {
        x
    }
    #[inline]
    fn to_f64(self) -> f64 {
        self
    }
    #[inline]
    fn exp(self) -> Self {
        libm::exp(self)
    }
    #[inline]
    fn sin(self) -> Self {
        libm::sin(self)
    }
    #[inline]
    fn cos(self) -> Self {
        libm::cos(self)
    }
    #[inline]
    fn abs(self) -> Self {
        libm::fabs(self)
    }
    #[inline]
    fn sqrt(self) -> Self {
        libm::sqrt(self)
    }
    #[inline]
    fn is_finite(self) -> bool {
        f64::is_finite(self)
    }
    #[inline]
    fn ln(self) -> Self {
        libm::log(self)
    }
    #[inline]
    fn tanh(self) -> Self {
        libm::tanh(self)
    }
    #[inline]
    fn asin(self) -> Self {
        libm::asin(self)
    }
    #[inline]
    fn epsilon() -> Self {
        f64::EPSILON
    }
}

// ---- f32-friendly formulations (the firmware's budgets; docs/firmware.md) ----
//
// On the Cortex-M4F, f32 arithmetic is in hardware and f64 is emulated (hundreds of
// instructions per operation). These replace f64 detours of the `f32` path by f32 or
// integer code that is exact (the rounding helpers) or within a stated error (sine and
// cosine); being plain f32 and integer arithmetic, they give the same bits on every
// platform, so the host's f32 and the MCU's f32 agree bit for bit.

/// `libm::sinf` (computed in `f64`), out of line: the fallback of [`Real::sin`] beyond
/// |x| = 8192 rad, kept out of the callers' code (the knee's right-hand side is inlined
/// into its RK4).
#[cold]
#[inline(never)]
fn sinf_beyond(x: f32) -> f32 {
    libm::sinf(x)
}

/// [`Real::round_scaled_u32`] in `f64`: the reference formulation.
#[inline]
pub(crate) fn round_scaled_u32_f64(v: f64, scale: f64) -> Option<u32> {
    if !v.is_finite() || v < 0.0 {
        return None;
    }
    let q = libm::round(v * scale);
    Some(if q >= 4_294_967_295.0 {
        u32::MAX
    } else {
        q as u32
    })
}

/// [`Real::round_scaled_u32`] for `f32` in integers: `x = m·2^e` exactly, so
/// `x·scale = (m·scale)·2^e` with `m·scale < 2^44`, rounded half up by a shift (in 32
/// bits when the odd part of `scale` is below 256). Equal
/// to the `f64` formulation for every `f32` and every whole `scale` in 1..=2^20 (the
/// `f64` product is then exact, and so is this).
// Always inlined: `scale` is then a constant and only one path is compiled.
#[inline(always)]
fn round_scaled_u32_f32_exact(x: f32, scale: u32) -> Option<u32> {
    let bits = x.to_bits();
    let exp = (bits >> 23) & 0xff;
    let frac = bits & 0x007f_ffff;
    if exp == 0xff {
        return None; // NaN or ±∞
    }
    if bits >> 31 != 0 {
        // -0.0 is zero; anything else below zero is refused.
        return if bits << 1 == 0 { Some(0) } else { None };
    }
    let (m, e) = if exp == 0 {
        (frac, -149i32)
    } else {
        (frac | 0x0080_0000, exp as i32 - 150)
    };
    // scale = odd·2^tz: with odd < 256, m·odd < 2^32 and the whole computation stays in
    // 32 bits (scale 1: odd 1; scale 1000: odd 125, tz 3). A constant after inlining.
    let tz = scale.trailing_zeros();
    let odd = scale.checked_shr(tz).unwrap_or(0);
    if scale != 0 && odd < 256 {
        let p = m * odd;
        let e2 = e + tz as i32;
        if e2 >= 0 {
            if e2 >= 32 || p > u32::MAX >> e2 {
                return Some(if p == 0 { 0 } else { u32::MAX });
            }
            return Some(p << e2);
        }
        let s = e2.unsigned_abs();
        return Some(match s {
            1..=31 => (p >> s) + ((p >> (s - 1)) & 1), // ⌊p/2^s + ½⌋
            32 => u32::from(p >= 0x8000_0000),
            _ => 0,
        });
    }
    let prod = u64::from(m) * u64::from(scale);
    if e >= 0 {
        if e >= 32 || prod > u64::from(u32::MAX) >> e {
            return Some(if prod == 0 { 0 } else { u32::MAX });
        }
        return Some((prod << e) as u32);
    }
    let s = e.unsigned_abs();
    if s >= 46 {
        return Some(0); // prod < 2^44: below one half
    }
    let q = (prod + (1u64 << (s - 1))) >> s;
    Some(if q >= u64::from(u32::MAX) {
        u32::MAX
    } else {
        q as u32
    })
}

/// [`Real::micros_to_seconds`] for `f32` in one `f32` division, where that is the same
/// value: below 2^24 both `us` and 10^6 are exact in `f32`, so `us / 10^6` is the
/// correctly rounded quotient `q`. The `f64` product `us × 10^-6` is within `2^-52·q` of
/// `q`, while `q` is at least `2^-39·q` from every rounding midpoint of `f32` (a
/// midpoint `m = odd·2^(E-24)` with `q < 2^(E+1) ≤ 2^5` gives
/// `us − m·10^6 = (us·2^(18-E) − odd·5^6)·2^(E-18)`, a non-zero multiple of
/// `2^(E-18)`), so rounding the `f64` product to `f32` also gives the correctly rounded
/// `q`. `None` from 2^24 µs: the caller uses `f64`.
#[inline]
fn micros_to_seconds_f32_exact(us: u64) -> Option<f32> {
    (us < 1 << 24).then(|| us as u32 as f32 / 1.0e6)
}

/// [`Real::period_us`] in `f64`: the reference formulation.
#[inline]
pub(crate) fn period_us_f64(f: f64) -> Option<u64> {
    if f > 0.0 {
        // f ≥ tiny positive ⇒ the quotient is finite; `as` saturates for huge values.
        let p = libm::round(1.0e6 / f);
        Some(if p < 1.0 { 1 } else { p as u64 })
    } else {
        None
    }
}

/// [`Real::period_us`] for `f32` in integers, where that is the same value: with
/// `f = m·2^e`, `10^6/f = N/D` exactly (`N = 10^6·2^-e`, `D = m`), rounded half up as
/// `⌊(2N + D) / 2D⌋`. The `f64` quotient differs from
/// `N/D` by at most `N/D·2^-53`, and `N/D` is either a half-integer (then exact in `f64`
/// too) or at least `1/2D` from one; so for `N < 2^52` both round alike. `None` outside
/// that range (f < 2^-9 Hz, NaN, ±∞, f ≤ 0): the caller uses `f64`.
#[inline]
fn period_us_f32_exact(f: f32) -> Option<u64> {
    let bits = f.to_bits();
    if bits >> 31 != 0 || bits == 0 {
        return None;
    }
    let exp = ((bits >> 23) & 0xff) as i32;
    if exp == 0 || exp == 0xff {
        return None; // subnormal (far below 2^-9 Hz), NaN, ∞
    }
    let m = (bits & 0x007f_ffff) | 0x0080_0000;
    let e = exp - 150;
    if e > 0 {
        // f ≥ 2^24 Hz: 10^6/f < 0.06 rounds to 0, so the period is the minimum, 1 µs.
        return Some(1);
    }
    if e < -32 {
        return None;
    }
    // 10^6/f = N/D with N = 10^6·2^-e < 2^52, D = m < 2^24; p = ⌊(2N + D) / 2D⌋ < 2^30.
    let x = (1_000_000u64 << e.unsigned_abs()) * 2 + u64::from(m);
    let y = 2 * m;
    // p from the hardware f32 quotient, corrected with exact 32×32-bit products (a u64
    // division is a few hundred instructions on the MCU; the estimate is off by at most
    // p·2^-23 + 1, so a few steps at most).
    let mut p = (1.0e6f32 / f) as u32;
    let above = |p: u32| u64::from(p) * u64::from(y) > x;
    for _ in 0..128 {
        if p > 0 && above(p) {
            p -= 1;
        } else if !above(p + 1) {
            p += 1;
        } else {
            return Some(u64::from(p.max(1)));
        }
    }
    Some((x / u64::from(y)).max(1))
}

/// Sine (`cosine == false`) or cosine of `x` (rad) in `f32` arithmetic only, for
/// |x| ≤ 8192 (Cody–Waite reduction by π/2 in three parts, then the Cephes minimax
/// polynomial on [−π/4, π/4] that the quadrant asks for: only one of the two is
/// evaluated); `None` beyond (or for NaN, ±∞), where the caller falls back to `libm`.
/// Error within 2 ulp plus 2^-27 absolute of the correctly rounded value over the range
/// (test below).
#[inline]
fn sin_or_cos_f32(x: f32, cosine: bool) -> Option<f32> {
    if x.is_nan() || x.abs() > 8192.0 {
        return None;
    }
    const FRAC_2_PI: f32 = core::f32::consts::FRAC_2_PI;
    // π/2 = P1 + P2 + P3, P1 and P2 with few enough bits that k·P1 and k·P2 are exact.
    const P1: f32 = 1.570_312_5;
    const P2: f32 = 4.837_513e-4; // = 4.837512969970703125e-4 exactly
    const P3: f32 = 7.549_79e-8;
    // Round to nearest by the 1.5·2^23 trick (|x·2/π| < 2^22 here).
    const MAGIC: f32 = 12_582_912.0;
    let k = (x * FRAC_2_PI + MAGIC) - MAGIC;
    let r = ((x - k * P1) - k * P2) - k * P3;
    let z = r * r;
    // cos x = sin(x + π/2): the cosine is the sine one quadrant on.
    let q = (k as i32).wrapping_add(i32::from(cosine));
    let v = if q & 1 == 0 {
        r + r * z * (-1.666_665_5e-1 + z * (8.332_161e-3 + z * -1.951_529_6e-4))
    } else {
        1.0 - 0.5 * z + z * z * (4.166_664_6e-2 + z * (-1.388_731_6e-3 + z * 2.443_315_7e-5))
    };
    Some(if q & 2 == 0 { v } else { -v })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The `f32` division against the `f64` reference on every µs below 2^24 (16.7 s),
    /// and the fallback above.
    #[test]
    fn f32_micros_to_seconds_matches_the_f64_reference_bit_for_bit() {
        let reference = |us: u64| (us as f64 * 1.0e-6) as f32;
        for us in 0..(1u64 << 24) {
            let fast = micros_to_seconds_f32_exact(us);
            assert_eq!(
                fast.map(f32::to_bits),
                Some(reference(us).to_bits()),
                "{us} µs"
            );
        }
        for us in [1 << 24, (1 << 24) + 1, 123_456_789_012, u64::MAX] {
            assert_eq!(micros_to_seconds_f32_exact(us), None);
            assert_eq!(
                <f32 as Real>::micros_to_seconds(us).to_bits(),
                reference(us).to_bits()
            );
        }
        assert_eq!(<f64 as Real>::micros_to_seconds(30_303), 30_303.0 * 1.0e-6);
    }

    /// The exact integer path of `f32` against the `f64` reference, on every `f32` of a
    /// stride through the whole bit space (NaNs, infinities, subnormals, negatives and
    /// the values around every half-integer of the stimulation range included), and
    /// densely over 0–1024 (widths in µs, amplitudes in mA).
    #[test]
    fn f32_rounding_matches_the_f64_reference_bit_for_bit() {
        let check = |x: f32| {
            for scale in [1.0, 1000.0, 999.0, 1_048_576.0] {
                assert_eq!(
                    round_scaled_u32_f32_exact(x, scale as u32),
                    round_scaled_u32_f64(f64::from(x), scale),
                    "x = {x:e} ({:#010x}), scale {scale}",
                    x.to_bits()
                );
            }
        };
        let mut bits: u32 = 0;
        loop {
            check(f32::from_bits(bits));
            match bits.checked_add(65_521) {
                Some(b) => bits = b,
                None => break,
            }
        }
        // Every f32 in [0, 1024) whose spacing is at least 2^-14 (all values a pattern
        // or a controller gives), and the halves around each whole number.
        let mut x = 0.0f32;
        while x < 1024.0 {
            check(x);
            x = f32::from_bits(x.to_bits() + 997);
        }
        for k in 0..=1_000_000u32 {
            let h = k as f32 / 1000.0 + 0.0005;
            for d in [-1i32, 0, 1] {
                check(f32::from_bits((h.to_bits() as i32 + d) as u32));
            }
            check(k as f32 + 0.5);
        }
        for x in [
            0.0,
            -0.0,
            f32::MIN_POSITIVE,
            4.294_967e9,
            4.3e9,
            1.0e30,
            f32::MAX,
        ] {
            check(x);
        }
        // Through the trait, with its scale test.
        assert_eq!(40.0f32.round_scaled_u32(1000.0), Some(40_000));
        assert_eq!(0.5f32.round_scaled_u32(1.0), Some(1));
        assert_eq!((-0.0f32).round_scaled_u32(1.0), Some(0));
        assert_eq!((-1.0e-30f32).round_scaled_u32(1.0), None);
        assert_eq!(0.25f32.round_scaled_u32(0.5), Some(0)); // the f64 fallback: round(0.125)
    }

    /// The f32 sine and cosine against the correctly rounded value (f64 `libm`, rounded
    /// to f32): within 2 ulp on a dense sweep of ±2π (the knee's range), within 2 ulp +
    /// 2^-27 absolute on a stride through ±8192 (near the zeros of large arguments the
    /// reduction's absolute error dominates); `libm` beyond; NaN stays NaN.
    #[test]
    fn f32_sine_and_cosine_are_within_two_ulp() {
        fn ulp(y: f32) -> f32 {
            let a = y.abs();
            f32::from_bits(a.to_bits() + 1) - a
        }
        // The largest error in ulp, and in ulp beyond the absolute allowance.
        let check = |x: f32, abs: f32, worst: &mut f32| {
            for (got, want) in [
                (Real::sin(x), libm::sin(f64::from(x)) as f32),
                (Real::cos(x), libm::cos(f64::from(x)) as f32),
            ] {
                let err = ((got - want).abs() - abs).max(0.0);
                *worst = worst.max(err / ulp(want));
            }
        };
        let mut dense = 0.0f32;
        let mut x = -6.3f32;
        while x < 6.3 {
            check(x, 0.0, &mut dense);
            x += 1.0e-5;
        }
        for x in [
            0.0,
            -0.0,
            1.0e-30,
            core::f32::consts::PI,
            -core::f32::consts::FRAC_PI_2,
        ] {
            check(x, 0.0, &mut dense);
        }
        assert!(dense <= 2.0, "worst {dense} ulp within ±2π");
        let mut wide = 0.0f32;
        let mut x = -8192.0f32;
        while x <= 8192.0 {
            check(x, 1.0 / 134_217_728.0, &mut wide); // 2^-27
            x += 0.0137;
        }
        assert!(wide <= 2.0, "worst {wide} ulp + 2^-27 within ±8192");
        assert_eq!(Real::sin(1.0e5f32), libm::sinf(1.0e5));
        assert!(Real::sin(f32::NAN).is_nan() && Real::cos(f32::INFINITY).is_nan());
    }

    /// The f32 period against the f64 reference, bit for bit: every f32 of a stride
    /// through the positive range, densely over 0.5–1000 Hz, and at the exact
    /// half-integer quotients (10^6/f = k + ½ for f = 2·10^6/(2k+1) when that is an f32).
    #[test]
    fn f32_period_matches_the_f64_reference() {
        let check = |f: f32| {
            assert_eq!(
                Real::period_us(f),
                period_us_f64(f64::from(f)),
                "f = {f:e} ({:#010x})",
                f.to_bits()
            );
        };
        let mut bits: u32 = 0;
        loop {
            check(f32::from_bits(bits));
            match bits.checked_add(32_749) {
                Some(b) => bits = b,
                None => break,
            }
        }
        let mut f = 0.5f32;
        while f < 1000.0 {
            check(f);
            f = f32::from_bits(f.to_bits() + 101);
        }
        for k in 0..2_000_000u32 {
            let f = 2.0e6 / (2.0 * f64::from(k) + 1.0);
            check(f as f32);
            check(f32::from_bits((f as f32).to_bits() + 1));
        }
        assert_eq!(Real::period_us(20.0f32), Some(50_000));
        assert_eq!(Real::period_us(33.0f32), Some(30_303));
        assert_eq!(Real::period_us(0.0f32), None);
        assert_eq!(Real::period_us(4.0e6f32), Some(1)); // 0.25 µs rounds to 0: at least 1
    }
}
