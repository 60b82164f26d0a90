//! FES activation: the Hammerstein model of Gföhler et al. 2004 (papers 2 and 3;
//! docs/models.md M2) and the first-order activation of Nagano & Gerritsen 2001.
//!
//! ## The static nonlinearity: excitation `e = Su·Sf`
//!
//! * Intensity recruitment ([`Recruitment`]; paper 3 eq. 12, paper 2 eq. 5), for an
//!   amplitude (mA) or a pulse width (µs), `U`:
//!
//!   ```text
//!   Su = 0                          U < Uthr
//!      = (U − Uthr)/(Usat − Uthr)   Uthr ≤ U ≤ Usat
//!      = 1                          U > Usat
//!   ```
//!
//! * Frequency (Watanabe et al. 1999; [`FrequencyResponse`]; paper 3 eq. 13):
//!
//!   ```text
//!   Sf(f) = (a1 − a2)/(1 + exp((f − f0)/R)) + a2,
//!   a1 = −a2·exp(−f0/R)                       (so that Sf(0) = 0)
//!   f0 = R·ln((a2 − 1)·exp(fCF/R) − a2)       (so that Sf(fCF) = 1)
//!   ```
//!
//!   `a2 = Fmax/F_CF` is the force at infinite frequency over the force at the critical
//!   fusion frequency fCF, so `Sf` rises from 0 to `a2` and the excitation may exceed 1
//!   above fCF. Paper 3 prints the constants as "k1, k2"; they are a1, a2 here (k1, k2
//!   are the linear block's coefficients).
//!
//! ## The linear dynamics ([`LinearActivation`]; paper 3 eq. 16, paper 2 eq. 9)
//!
//! ```text
//! k1·ä + k2·ȧ + a = e,   k1 = Te·Tr,   k2 = Tr + Te,
//! ```
//!
//! i.e. two first-order lags in series, `Te` (excitation) and `Tr` (activation). `Tr` is
//! `Trise` while the activation is being driven up and `Tfall` otherwise. The papers say
//! "while the excitation rises"; this code reads it as: `Tr = Trise` when `ȧ > 0` (or
//! `ȧ = 0` and `e > a`), `Tfall` otherwise. Unlike a switch on `ė`, that rule makes the
//! model invertible sample by sample ([`crate::inversion`]) and uses `Trise` throughout a
//! rise after a step in `e` (where `ė = 0`). The state `(a, ȧ)` is continuous across the
//! switch. Integration: classical RK4 with the excitation held over the step (the
//! stimulation is piecewise constant); the fastest rate is `1/min(Te, Tr)` ≤ 100 s⁻¹ for
//! the defaults, so `h = 1 ms` is far inside RK4's stability region and accurate to
//! better than 1e-6 (see the tests).
//!
//! ## First-order activation ([`FirstOrderActivation`]; Nagano & Gerritsen 2001)
//!
//! ```text
//! ȧ = (u − a)·(t1·u + t2),   t2 = 1/Tfall,   t1 = 1/Trise − t2
//! ```
//!
//! (papers 2 and 3 print `t1 = 1/(Trise − t2)`, a typo: with it the rate at `u = 1` would
//! not be `1/Trise`). For an excitation held constant over a step the equation is linear
//! in `a` and is stepped exactly: `a(t + h) = u + (a − u)·exp(−(t1·u + t2)·h)`.
//!
//! ## Defaults (illustrative; every value is settable)
//!
//! * `Te = 25 ms` (docs/models.md M2: typical Te).
//! * `Trise = 15 ms`, `Tfall = 50 ms`: the activation and deactivation time constants of
//!   Thelen 2003 / OpenSim's Thelen2003Muscle, the usual literature values for these
//!   lags; neither paper gives numbers.
//! * `R = 15 Hz` (paper 3), `a2 = 2.5` (public re-implementations of Gföhler's model),
//!   `fCF = 30 Hz` (a typical fusion frequency of electrically stimulated quadriceps;
//!   illustrative): `f0 ≈ 32.2 Hz`, `a1 ≈ −0.291`, `Sf(20 Hz) ≈ 0.564`, `Sf(40 Hz) ≈ 1.46`.
//! * Recruitment: threshold 20 mA, saturation 60 mA (paper 3: "values of Ustim may range
//!   from 10 to 50 mA"; illustrative); for pulse-width modulation use µs.

// `!(x > y)` is deliberate here: it is true for NaN, which must fail every such test.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use crate::muscle::{check_range, ParamError};
use crate::Real;

/// The intensity recruitment curve Su (stimulus units: mA for amplitude, µs for pulse
/// width modulation).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Recruitment<T = f64> {
    /// Threshold Uthr (mA or µs): no fibre recruited below.
    pub threshold: T,
    /// Saturation Usat (mA or µs): every fibre recruited above.
    pub saturation: T,
}

impl<T: Real> Default for Recruitment<T> {
    /// Threshold 20 mA, saturation 60 mA (illustrative, see the module docs).
    fn default() -> Self {
        Recruitment {
            threshold: T::from_f64(20.0),
            saturation: T::from_f64(60.0),
        }
    }
}

impl<T: Real> Recruitment<T> {
    /// Checks `0 ≤ Uthr < Usat` (finite).
    pub fn validate(&self) -> Result<(), ParamError> {
        check_range(
            "recruitment",
            "threshold",
            self.threshold,
            0.0,
            false,
            1.0e6,
        )?;
        check_range(
            "recruitment",
            "saturation",
            self.saturation,
            self.threshold.to_f64(),
            true,
            1.0e6,
        )
    }

    /// Su(U) (dimensionless, 0–1) at stimulus intensity `u` (mA or µs).
    #[inline]
    pub fn su(&self, u: T) -> T {
        if !(u > self.threshold) {
            T::zero()
        } else if u >= self.saturation {
            T::one()
        } else {
            (u - self.threshold) / (self.saturation - self.threshold)
        }
    }

    /// The intensity (mA or µs) giving `su` ∈ [0, 1]: `Uthr + su·(Usat − Uthr)`.
    #[inline]
    pub fn intensity(&self, su: T) -> T {
        self.threshold + su * (self.saturation - self.threshold)
    }
}

/// The Watanabe frequency factor Sf, defined by fCF, a2 and R.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrequencyResponse<T = f64> {
    /// Critical fusion frequency fCF (Hz), where Sf = 1.
    pub fusion_frequency: T,
    /// a2 = Fmax/F_CF (dimensionless, > 1): the limit of Sf at high frequency.
    pub a2: T,
    /// Slope constant R (Hz).
    pub r: T,
}

impl<T: Real> Default for FrequencyResponse<T> {
    /// fCF 30 Hz, a2 2.5, R 15 Hz (see the module docs).
    fn default() -> Self {
        FrequencyResponse {
            fusion_frequency: T::from_f64(30.0),
            a2: T::from_f64(2.5),
            r: T::from_f64(15.0),
        }
    }
}

impl<T: Real> FrequencyResponse<T> {
    /// Checks the ranges and that f0 exists: `(a2 − 1)·exp(fCF/R) > a2`.
    pub fn validate(&self) -> Result<(), ParamError> {
        let g = "frequency_response";
        check_range(
            g,
            "fusion_frequency_Hz",
            self.fusion_frequency,
            0.0,
            true,
            500.0,
        )?;
        check_range(g, "a2", self.a2, 1.0, true, 100.0)?;
        check_range(g, "r_Hz", self.r, 0.0, true, 500.0)?;
        let arg = (self.a2.to_f64() - 1.0)
            * libm::exp(self.fusion_frequency.to_f64() / self.r.to_f64())
            - self.a2.to_f64();
        if !(arg > 0.0) {
            // The smallest fCF for which f0 exists, with this a2 and R.
            let min = self.r.to_f64() * libm::log(self.a2.to_f64() / (self.a2.to_f64() - 1.0));
            return Err(ParamError {
                group: g,
                field: "fusion_frequency_Hz",
                value: self.fusion_frequency.to_f64(),
                min,
                min_exclusive: true,
                max: 500.0,
            });
        }
        Ok(())
    }

    /// f0 = R·ln((a2 − 1)·exp(fCF/R) − a2) (Hz).
    #[inline]
    pub fn f0(&self) -> T {
        self.r * ((self.a2 - T::one()) * (self.fusion_frequency / self.r).exp() - self.a2).ln()
    }

    /// a1 = −a2·exp(−f0/R) (dimensionless).
    #[inline]
    pub fn a1(&self) -> T {
        -self.a2 * (-self.f0() / self.r).exp()
    }

    /// Sf(f) (dimensionless, in [0, a2)) at frequency `f` (Hz); 0 for f ≤ 0.
    #[inline]
    pub fn sf(&self, f: T) -> T {
        if !(f > T::zero()) {
            return T::zero();
        }
        let f0 = self.f0();
        let a1 = -self.a2 * (-f0 / self.r).exp();
        (a1 - self.a2) / (T::one() + ((f - f0) / self.r).exp()) + self.a2
    }

    /// The frequency (Hz) at which Sf = `sf`, for `sf` in (0, a2); `None` outside.
    /// `f = f0 + R·ln((a1 − a2)/(sf − a2) − 1)`.
    #[inline]
    pub fn frequency(&self, sf: T) -> Option<T> {
        if !(sf > T::zero() && sf < self.a2) {
            return None;
        }
        let f0 = self.f0();
        let a1 = self.a1();
        let arg = (a1 - self.a2) / (sf - self.a2) - T::one();
        if !(arg > T::zero()) {
            return None;
        }
        let f = f0 + self.r * arg.ln();
        if f.is_finite() {
            Some(f.max(T::zero()))
        } else {
            None
        }
    }
}

/// The second-order linear activation block `k1·ä + k2·ȧ + a = e`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinearActivation<T = f64> {
    /// Excitation time constant Te (s).
    pub te: T,
    /// Activation time constant while rising, Trise (s).
    pub t_rise: T,
    /// Activation time constant while falling, Tfall (s).
    pub t_fall: T,
}

impl<T: Real> Default for LinearActivation<T> {
    /// Te 25 ms, Trise 15 ms, Tfall 50 ms (see the module docs).
    fn default() -> Self {
        LinearActivation {
            te: T::from_f64(0.025),
            t_rise: T::from_f64(0.015),
            t_fall: T::from_f64(0.050),
        }
    }
}

/// State of the second-order activation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ActivationState<T = f64> {
    /// Activation a (dimensionless).
    pub a: T,
    /// Its rate ȧ (1/s).
    pub a_dot: T,
}

impl<T: Real> Default for ActivationState<T> {
    /// At rest: a = 0, ȧ = 0.
    fn default() -> Self {
        ActivationState {
            a: T::zero(),
            a_dot: T::zero(),
        }
    }
}

impl<T: Real> LinearActivation<T> {
    /// Checks that every time constant is in (0, 10] s.
    pub fn validate(&self) -> Result<(), ParamError> {
        let g = "linear_activation";
        check_range(g, "te_s", self.te, 0.0, true, 10.0)?;
        check_range(g, "t_rise_s", self.t_rise, 0.0, true, 10.0)?;
        check_range(g, "t_fall_s", self.t_fall, 0.0, true, 10.0)
    }

    /// True when the activation is being driven up (Tr = Trise): `ȧ > 0`, or `ȧ = 0`
    /// and `e > a`.
    #[inline]
    pub fn rising(a: T, a_dot: T, e: T) -> bool {
        a_dot > T::zero() || (a_dot == T::zero() && e > a)
    }

    /// (k1 (s²), k2 (s)) for the regime.
    #[inline]
    pub fn coefficients(&self, rising: bool) -> (T, T) {
        let tr = if rising { self.t_rise } else { self.t_fall };
        (self.te * tr, tr + self.te)
    }

    /// ä (1/s²) at state `s` and excitation `e`.
    #[inline]
    pub fn acceleration(&self, s: &ActivationState<T>, e: T) -> T {
        let (k1, k2) = self.coefficients(Self::rising(s.a, s.a_dot, e));
        (e - s.a - k2 * s.a_dot) / k1
    }

    /// One RK4 step of `h` seconds with the excitation `e` held.
    pub fn step(&self, s: &ActivationState<T>, e: T, h: T) -> ActivationState<T> {
        let half = T::from_f64(0.5);
        let two = T::from_f64(2.0);
        let f = |x: &ActivationState<T>| (x.a_dot, self.acceleration(x, e));
        let add = |x: &ActivationState<T>, k: (T, T), c: T| ActivationState {
            a: x.a + c * k.0,
            a_dot: x.a_dot + c * k.1,
        };
        let k1 = f(s);
        let k2 = f(&add(s, k1, h * half));
        let k3 = f(&add(s, k2, h * half));
        let k4 = f(&add(s, k3, h));
        let sixth = h / T::from_f64(6.0);
        ActivationState {
            a: s.a + sixth * (k1.0 + two * k2.0 + two * k3.0 + k4.0),
            a_dot: s.a_dot + sixth * (k1.1 + two * k2.1 + two * k3.1 + k4.1),
        }
    }

    /// The excitation that produces `a`, `ȧ`, `ä` (the inverse of the block):
    /// `e = k1·ä + k2·ȧ + a`, with the regime from the sign of `ȧ` (for `ȧ = 0`, the
    /// rising regime when `ä > 0`).
    #[inline]
    pub fn excitation(&self, a: T, a_dot: T, a_ddot: T) -> T {
        let rising = a_dot > T::zero() || (a_dot == T::zero() && a_ddot > T::zero());
        let (k1, k2) = self.coefficients(rising);
        k1 * a_ddot + k2 * a_dot + a
    }
}

/// The Hammerstein activation: recruitment × frequency, then the linear block.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hammerstein<T = f64> {
    /// Su.
    pub recruitment: Recruitment<T>,
    /// Sf.
    pub frequency: FrequencyResponse<T>,
    /// The linear dynamics.
    pub dynamics: LinearActivation<T>,
}

impl<T: Real> Default for Hammerstein<T> {
    /// Every part's defaults.
    fn default() -> Self {
        Hammerstein {
            recruitment: Recruitment::default(),
            frequency: FrequencyResponse::default(),
            dynamics: LinearActivation::default(),
        }
    }
}

impl<T: Real> Hammerstein<T> {
    /// Checks every part.
    pub fn validate(&self) -> Result<(), ParamError> {
        self.recruitment.validate()?;
        self.frequency.validate()?;
        self.dynamics.validate()
    }

    /// e = Su(U)·Sf(f) (dimensionless) for intensity `u` (mA or µs) at `f` (Hz).
    #[inline]
    pub fn excitation(&self, u: T, f: T) -> T {
        self.recruitment.su(u) * self.frequency.sf(f)
    }
}

/// The Nagano–Gerritsen first-order activation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FirstOrderActivation<T = f64> {
    /// Rise time constant Trise (s): the rate at full excitation is 1/Trise.
    pub t_rise: T,
    /// Fall time constant Tfall (s): the rate at zero excitation is 1/Tfall.
    pub t_fall: T,
}

impl<T: Real> Default for FirstOrderActivation<T> {
    /// Trise 15 ms, Tfall 50 ms (see the module docs).
    fn default() -> Self {
        FirstOrderActivation {
            t_rise: T::from_f64(0.015),
            t_fall: T::from_f64(0.050),
        }
    }
}

impl<T: Real> FirstOrderActivation<T> {
    /// Checks the time constants are in (0, 10] s.
    pub fn validate(&self) -> Result<(), ParamError> {
        check_range(
            "first_order_activation",
            "t_rise_s",
            self.t_rise,
            0.0,
            true,
            10.0,
        )?;
        check_range(
            "first_order_activation",
            "t_fall_s",
            self.t_fall,
            0.0,
            true,
            10.0,
        )
    }

    /// (t1 (1/s), t2 (1/s)): `t2 = 1/Tfall`, `t1 = 1/Trise − t2`.
    #[inline]
    pub fn coefficients(&self) -> (T, T) {
        let t2 = T::one() / self.t_fall;
        (T::one() / self.t_rise - t2, t2)
    }

    /// ȧ (1/s) at activation `a` and excitation `u`.
    #[inline]
    pub fn rate(&self, a: T, u: T) -> T {
        let (t1, t2) = self.coefficients();
        (u - a) * (t1 * u + t2)
    }

    /// The activation after `h` seconds with `u` held (exact).
    #[inline]
    pub fn step(&self, a: T, u: T, h: T) -> T {
        let (t1, t2) = self.coefficients();
        // The rate constant is positive for u in [0, 1] (t1·u + t2 ≥ min(1/Trise, 1/Tfall)).
        let k = (t1 * u + t2).max(T::zero());
        u + (a - u) * (-(k * h)).exp()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sf_meets_its_two_conditions() {
        let fr = FrequencyResponse::<f64>::default();
        assert!(fr.validate().is_ok());
        // Sf(0+) → 0 and Sf(fCF) = 1 exactly as the derivation of a1 and f0 requires.
        let a1 = fr.a1();
        let at0 = (a1 - fr.a2) / (1.0 + (-fr.f0() / fr.r).exp()) + fr.a2;
        assert!(at0.abs() < 1e-12, "{at0}");
        assert!((fr.sf(30.0) - 1.0).abs() < 1e-12);
        assert!((fr.f0() - 15.0 * (1.5 * 2.0f64.exp() - 2.5).ln()).abs() < 1e-12);
        // Hand value: f0 = 15·ln(1.5·e² − 2.5) = 32.248 Hz, a1 = −0.29126.
        assert!((fr.sf(20.0) - 0.56427).abs() < 1e-5, "{}", fr.sf(20.0));
        assert!((fr.sf(1000.0) - 2.5).abs() < 1e-12 && fr.sf(100.0) < 2.5);
        for f in [1.0, 10.0, 25.0, 60.0, 120.0] {
            let back = fr.frequency(fr.sf(f)).unwrap();
            assert!((back - f).abs() < 1e-9 * f.max(1.0), "{f} → {back}");
        }
        assert_eq!(fr.frequency(2.5), None);
        assert_eq!(fr.frequency(0.0), None);
    }

    #[test]
    fn sf_without_f0_is_refused() {
        // (a2 − 1)·e^{fCF/R} > a2 fails for a small fCF: a2 = 2.5, R = 15 → fCF > 7.66 Hz.
        let fr = FrequencyResponse {
            fusion_frequency: 5.0,
            a2: 2.5,
            r: 15.0,
        };
        let e = fr.validate().unwrap_err();
        assert_eq!(e.field, "fusion_frequency_Hz");
        assert!((e.min - 15.0 * (2.5f64 / 1.5).ln()).abs() < 1e-12);
    }

    #[test]
    fn su_three_regions() {
        let r = Recruitment::<f64>::default();
        assert_eq!(r.su(10.0), 0.0);
        assert_eq!(r.su(20.0), 0.0);
        assert!((r.su(30.0) - 0.25).abs() < 1e-15);
        assert_eq!(r.su(60.0), 1.0);
        assert_eq!(r.su(100.0), 1.0);
        assert_eq!(r.su(f64::NAN), 0.0);
        assert!((r.intensity(0.25) - 30.0).abs() < 1e-12);
    }

    #[test]
    fn first_order_rates_are_the_documented_time_constants() {
        let m = FirstOrderActivation::<f64>::default();
        // At u = 1 the rate constant is 1/Trise; at u = 0 it is 1/Tfall (the typo'd
        // t1 = 1/(Trise − t2) would give neither).
        assert!((m.rate(0.0, 1.0) - 1.0 / 0.015).abs() < 1e-9);
        assert!((m.rate(1.0, 0.0) + 1.0 / 0.05).abs() < 1e-9);
        // The exact step agrees with a fine RK4 integration of the ODE.
        let mut a = 0.1;
        let h = 1e-5;
        for _ in 0..2000 {
            let k1 = m.rate(a, 0.7);
            let k2 = m.rate(a + h / 2.0 * k1, 0.7);
            let k3 = m.rate(a + h / 2.0 * k2, 0.7);
            let k4 = m.rate(a + h * k3, 0.7);
            a += h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
        }
        assert!((m.step(0.1, 0.7, 0.02) - a).abs() < 1e-12);
    }

    #[test]
    fn linear_block_steady_state_and_inverse() {
        let m = LinearActivation::<f64>::default();
        let mut s = ActivationState::default();
        for _ in 0..2000 {
            s = m.step(&s, 0.8, 1e-3);
        }
        assert!((s.a - 0.8).abs() < 1e-9 && s.a_dot.abs() < 1e-8);
        // The inverse of the block reproduces the excitation from the exact state.
        let s = ActivationState { a: 0.3, a_dot: 2.0 };
        let a_dd = m.acceleration(&s, 0.9);
        assert!((m.excitation(s.a, s.a_dot, a_dd) - 0.9).abs() < 1e-12);
        let s = ActivationState {
            a: 0.5,
            a_dot: -1.0,
        };
        let a_dd = m.acceleration(&s, 0.1);
        assert!((m.excitation(s.a, s.a_dot, a_dd) - 0.1).abs() < 1e-12);
    }
}
