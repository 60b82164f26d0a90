//! The Ding force–fatigue family, the standard model of the FES optimal-control field
//! (docs/models.md M4), with pyomeca/cocofest's constants.
//!
//! ## Ding 2003 (Ding, Wexler & Binder-Macleod, J Electromyogr Kinesiol 13:575)
//!
//! ```text
//! dCN/dt = (1/τc)·Σᵢ λᵢ·Rᵢ·exp(−(t − tᵢ)/τc) − CN/τc                 (pulses tᵢ ≤ t)
//! Rᵢ     = 1 + (R0 − 1)·exp(−(tᵢ − tᵢ₋₁)/τc),  R₁ = 1,  R0 = Km,rest + 1.04
//! dF/dt  = A·CN/(Km + CN) − F/(τ1 + τ2·CN/(Km + CN))
//! ```
//!
//! with fatigue (`fatigue = true`):
//!
//! ```text
//! dA/dt  = −(A − Arest)/τfat + αA·F
//! dτ1/dt = −(τ1 − τ1,rest)/τfat + ατ1·F
//! dKm/dt = −(Km − Km,rest)/τfat + αKm·F
//! ```
//!
//! `λᵢ = 1` here. As in cocofest, R0 is computed from Km,rest (not the fatiguing Km) and
//! the sum runs over every pulse (cocofest truncates it to the last 20, whose
//! neglected terms are below e^{−20·period/τc}).
//!
//! ## Ding 2007 (pulse width; Ding et al., Muscle Nerve 36:214)
//!
//! The same equations with `A` replaced by `A(PD) = A·(1 − exp(−(PD − PD0)/PDt))`, PD the
//! width of the latest pulse (µs) and `A` the (fatiguing) scale `A_scale`. Below PD0 the
//! formula turns negative; a pulse that short recruits nothing, so `A(PD)` is clamped at
//! 0.
//!
//! ## Hmed 2018 (intensity; Hmed et al., Comput Biol Med 101:218)
//!
//! Ding 2003 with each pulse weighted by its intensity I (mA):
//! `λᵢ = ar·(tanh(bs·(Iᵢ − Is)) + cr)`, clamped at 0 below the intensity where it
//! vanishes (`Is + atanh(−cr)/bs ≈ 17.03 mA` for the defaults).
//!
//! ## Constants (cocofest defaults, SI)
//!
//! Ding 2003 and Hmed 2018: τc 0.020 s, Arest 3009 N/s, τ1,rest 0.050957 s, τ2 0.060 s,
//! Km,rest 0.103; Hmed: ar 0.586, bs 0.026 mA⁻¹, Is 63.1 mA, cr 0.833.
//! Ding 2007: A_scale 4920 N/s, PD0 131.405 µs, PDt 194.138 µs, τ1,rest 0.060601 s,
//! τ2 0.001 s, Km,rest 0.137, τc 0.011 s. Fatigue (all three): αA −0.4 s⁻²,
//! ατ1 2.1·10⁻⁵ N⁻¹, αKm 1.9·10⁻⁵ s⁻¹N⁻¹, τfat 127 s.
//!
//! ## Integration ([`DingSimulator`])
//!
//! The calcium part is linear and is advanced exactly: with the drive
//! `S = (1/τc)·Σ λᵢRᵢ·exp(−(t − tᵢ)/τc)` (which jumps by `λᵢRᵢ/τc` at a pulse), over `Δ`
//! without a pulse `S ← S·e^{−Δ/τc}` and `CN ← (CN + S·Δ)·e^{−Δ/τc}`. The force and the
//! fatigue states are integrated by classical RK4 on a fixed grid of at most
//! [`DingSimulator::DEFAULT_STEP`] (0.25 ms; each interval between events split into
//! equal steps), with CN evaluated exactly at every stage; steps end on every pulse, so
//! the right-hand side is smooth within each step. Halving the step changes the force
//! by less than 1e-7 relative (tests/tests/muscle_models.rs). The run is deterministic.
//! Guards: A is used as `max(A, 0)`, τ1 as at least 0.1 ms and Km as at least 10⁻⁶
//! (fatigue can drive them there only far outside the published protocols).

// `!(x > y)` is deliberate here: it is true for NaN, which must fail every such test.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use crate::muscle::{check_range, ParamError};
use crate::units::{Current, PulseWidth};
use crate::Real;

/// Which member of the family.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DingModel {
    /// Ding 2003: pulse times only.
    Ding2003,
    /// Ding 2007: pulse width scales A.
    Ding2007,
    /// Hmed 2018: pulse intensity weights each pulse.
    Hmed2018,
}

/// Parameters of a Ding-family model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DingParams<T = f64> {
    /// The variant.
    pub model: DingModel,
    /// Whether A, τ1 and Km fatigue.
    pub fatigue: bool,
    /// Calcium time constant τc (s).
    pub tau_c: T,
    /// R0 − Km,rest (dimensionless; 1.04).
    pub r0_km_relationship: T,
    /// A at rest (N/s); for Ding 2007 the scale A_scale.
    pub a_rest: T,
    /// τ1 at rest (s).
    pub tau1_rest: T,
    /// τ2 (s).
    pub tau2: T,
    /// Km at rest (dimensionless).
    pub km_rest: T,
    /// αA (1/s²).
    pub alpha_a: T,
    /// ατ1 (1/N).
    pub alpha_tau1: T,
    /// αKm (1/(s·N)).
    pub alpha_km: T,
    /// Fatigue recovery time constant τfat (s).
    pub tau_fat: T,
    /// Ding 2007: pulse width threshold PD0 (µs).
    pub pd0_us: T,
    /// Ding 2007: pulse width scale PDt (µs).
    pub pdt_us: T,
    /// Hmed 2018: ar (dimensionless).
    pub ar: T,
    /// Hmed 2018: bs (1/mA).
    pub bs_per_ma: T,
    /// Hmed 2018: saturation intensity Is (mA).
    pub is_ma: T,
    /// Hmed 2018: cr (dimensionless).
    pub cr: T,
}

impl<T: Real> DingParams<T> {
    fn base(model: DingModel) -> Self {
        let f = T::from_f64;
        DingParams {
            model,
            fatigue: false,
            tau_c: f(0.020),
            r0_km_relationship: f(1.04),
            a_rest: f(3009.0),
            tau1_rest: f(0.050957),
            tau2: f(0.060),
            km_rest: f(0.103),
            alpha_a: f(-0.4),
            alpha_tau1: f(2.1e-5),
            alpha_km: f(1.9e-5),
            tau_fat: f(127.0),
            pd0_us: f(131.405),
            pdt_us: f(194.138),
            ar: f(0.586),
            bs_per_ma: f(0.026),
            is_ma: f(63.1),
            cr: f(0.833),
        }
    }

    /// Ding 2003 with cocofest's constants.
    pub fn ding2003() -> Self {
        Self::base(DingModel::Ding2003)
    }

    /// Ding 2007 with cocofest's constants.
    pub fn ding2007() -> Self {
        let f = T::from_f64;
        DingParams {
            a_rest: f(4920.0),
            tau1_rest: f(0.060601),
            tau2: f(0.001),
            km_rest: f(0.137),
            tau_c: f(0.011),
            ..Self::base(DingModel::Ding2007)
        }
    }

    /// Hmed 2018 with cocofest's constants.
    pub fn hmed2018() -> Self {
        Self::base(DingModel::Hmed2018)
    }

    /// The defaults of `model`.
    pub fn of(model: DingModel) -> Self {
        match model {
            DingModel::Ding2003 => Self::ding2003(),
            DingModel::Ding2007 => Self::ding2007(),
            DingModel::Hmed2018 => Self::hmed2018(),
        }
    }

    /// The same with fatigue switched on or off.
    pub fn with_fatigue(self, fatigue: bool) -> Self {
        DingParams { fatigue, ..self }
    }

    /// Checks every parameter's range.
    pub fn validate(&self) -> Result<(), ParamError> {
        let g = "ding";
        check_range(g, "tau_c_s", self.tau_c, 0.0, true, 10.0)?;
        check_range(
            g,
            "r0_km_relationship",
            self.r0_km_relationship,
            -1.0,
            false,
            100.0,
        )?;
        check_range(g, "a_rest_N_per_s", self.a_rest, 0.0, true, 1.0e6)?;
        check_range(g, "tau1_rest_s", self.tau1_rest, 0.0, true, 10.0)?;
        check_range(g, "tau2_s", self.tau2, 0.0, false, 10.0)?;
        check_range(g, "km_rest", self.km_rest, 0.0, true, 100.0)?;
        check_range(g, "alpha_a_per_s2", self.alpha_a, -1.0e3, false, 1.0e3)?;
        check_range(g, "alpha_tau1_per_N", self.alpha_tau1, -1.0, false, 1.0)?;
        check_range(g, "alpha_km_per_s_N", self.alpha_km, -1.0, false, 1.0)?;
        check_range(g, "tau_fat_s", self.tau_fat, 0.0, true, 1.0e6)?;
        check_range(g, "pd0_us", self.pd0_us, 0.0, false, 1.0e4)?;
        check_range(g, "pdt_us", self.pdt_us, 0.0, true, 1.0e4)?;
        check_range(g, "ar", self.ar, 0.0, false, 100.0)?;
        check_range(g, "bs_per_mA", self.bs_per_ma, 0.0, true, 100.0)?;
        check_range(g, "is_mA", self.is_ma, 0.0, false, 1.0e3)?;
        check_range(g, "cr", self.cr, -1.0, false, 100.0)?;
        Ok(())
    }

    /// Converts every value to another float type.
    pub fn cast<U: Real>(&self) -> DingParams<U> {
        let c = |x: T| U::from_f64(x.to_f64());
        DingParams {
            model: self.model,
            fatigue: self.fatigue,
            tau_c: c(self.tau_c),
            r0_km_relationship: c(self.r0_km_relationship),
            a_rest: c(self.a_rest),
            tau1_rest: c(self.tau1_rest),
            tau2: c(self.tau2),
            km_rest: c(self.km_rest),
            alpha_a: c(self.alpha_a),
            alpha_tau1: c(self.alpha_tau1),
            alpha_km: c(self.alpha_km),
            tau_fat: c(self.tau_fat),
            pd0_us: c(self.pd0_us),
            pdt_us: c(self.pdt_us),
            ar: c(self.ar),
            bs_per_ma: c(self.bs_per_ma),
            is_ma: c(self.is_ma),
            cr: c(self.cr),
        }
    }

    /// Hmed 2018's pulse weight λ(I) (dimensionless, ≥ 0) at intensity `i` (mA).
    #[inline]
    pub fn lambda(&self, intensity: Current<T>) -> T {
        (self.ar * ((self.bs_per_ma * (intensity.ma() - self.is_ma)).tanh() + self.cr))
            .max(T::zero())
    }

    /// Ding 2007's pulse-width factor `1 − exp(−(PD − PD0)/PDt)` (dimensionless, ≥ 0).
    #[inline]
    pub fn pulse_width_factor(&self, pw: PulseWidth<T>) -> T {
        (T::one() - (-(pw.us() - self.pd0_us) / self.pdt_us).exp()).max(T::zero())
    }
}

/// One stimulation pulse.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DingPulse<T = f64> {
    /// When (s).
    pub t: T,
    /// Its phase width (µs; used by Ding 2007).
    pub pulse_width: PulseWidth<T>,
    /// Its intensity (mA; used by Hmed 2018).
    pub intensity: Current<T>,
}

/// The state of a Ding model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DingState<T = f64> {
    /// Calcium drive S = (1/τc)·Σ λᵢRᵢ·exp(−(t − tᵢ)/τc) (1/s).
    pub drive: T,
    /// Ca²⁺–troponin complex CN (dimensionless).
    pub cn: T,
    /// Force F (N).
    pub force: T,
    /// A (N/s; Ding 2007: the scale A_scale).
    pub a: T,
    /// τ1 (s).
    pub tau1: T,
    /// Km (dimensionless).
    pub km: T,
}

/// Why a Ding simulation refused an input.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum DingError {
    /// A parameter is out of range.
    Params(ParamError),
    /// A time is NaN or infinite.
    NotFinite,
    /// A pulse or target time before the current time.
    TimeGoesBack {
        /// The time asked for (s).
        t: f64,
        /// The current time (s).
        now: f64,
    },
    /// The step is not positive and finite.
    BadStep,
    /// The state became non-finite (reported, never output).
    Diverged {
        /// When (s).
        t: f64,
    },
}

impl core::error::Error for DingError {}

impl core::fmt::Display for DingError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match *self {
            DingError::Params(e) => write!(f, "invalid Ding model: {e}"),
            DingError::NotFinite => write!(f, "a time is not finite"),
            DingError::TimeGoesBack { t, now } => {
                write!(
                    f,
                    "time {t} s is before the simulation's current time {now} s"
                )
            }
            DingError::BadStep => write!(f, "the integration step must be positive and finite"),
            DingError::Diverged { t } => write!(f, "the Ding model diverged at t = {t} s"),
        }
    }
}

/// A running Ding-family simulation: pulses are applied as they come, the states are
/// advanced to any later time (no allocation).
#[derive(Debug, Clone)]
pub struct DingSimulator<T: Real = f64> {
    params: DingParams<T>,
    state: DingState<T>,
    t: T,
    step: T,
    last_pulse: Option<T>,
    /// Ding 2007's factor of the latest pulse (1 for the others).
    pw_factor: T,
    pulses: u64,
}

impl<T: Real> DingSimulator<T> {
    /// The default largest integration step (s).
    pub const DEFAULT_STEP: f64 = 2.5e-4;

    /// A rested muscle at t = 0 (CN = F = 0, A, τ1, Km at rest).
    pub fn new(params: &DingParams<T>) -> Result<Self, DingError> {
        params.validate().map_err(DingError::Params)?;
        Ok(DingSimulator {
            params: *params,
            state: DingState {
                drive: T::zero(),
                cn: T::zero(),
                force: T::zero(),
                a: params.a_rest,
                tau1: params.tau1_rest,
                km: params.km_rest,
            },
            t: T::zero(),
            step: T::from_f64(Self::DEFAULT_STEP),
            last_pulse: None,
            pw_factor: match params.model {
                DingModel::Ding2007 => T::zero(),
                _ => T::one(),
            },
            pulses: 0,
        })
    }

    /// Sets the largest integration step (s).
    pub fn set_step(&mut self, h: T) -> Result<(), DingError> {
        if h.is_finite() && h > T::zero() {
            self.step = h;
            Ok(())
        } else {
            Err(DingError::BadStep)
        }
    }

    /// The current time (s).
    pub fn time(&self) -> T {
        self.t
    }

    /// The current state.
    pub fn state(&self) -> &DingState<T> {
        &self.state
    }

    /// The force (N).
    pub fn force(&self) -> T {
        self.state.force
    }

    /// Pulses applied so far.
    pub fn pulses(&self) -> u64 {
        self.pulses
    }

    /// (dF/dt, dA/dt, dτ1/dt, dKm/dt) at force `f`, CN `cn` and fatigue states.
    #[inline]
    fn rates(&self, cn: T, f: T, a: T, tau1: T, km: T) -> (T, T, T, T) {
        let p = &self.params;
        let km_g = km.max(T::from_f64(1.0e-6));
        let tau1_g = tau1.max(T::from_f64(1.0e-4));
        let x = cn / (km_g + cn);
        let a_eff = a.max(T::zero()) * self.pw_factor;
        let f_dot = a_eff * x - f / (tau1_g + p.tau2 * x);
        if p.fatigue {
            (
                f_dot,
                -(a - p.a_rest) / p.tau_fat + p.alpha_a * f,
                -(tau1 - p.tau1_rest) / p.tau_fat + p.alpha_tau1 * f,
                -(km - p.km_rest) / p.tau_fat + p.alpha_km * f,
            )
        } else {
            (f_dot, T::zero(), T::zero(), T::zero())
        }
    }

    /// Advances the states to time `t` (s) with no pulse in between.
    pub fn advance_to(&mut self, t: T) -> Result<(), DingError> {
        if !t.is_finite() {
            return Err(DingError::NotFinite);
        }
        if t < self.t {
            return Err(DingError::TimeGoesBack {
                t: t.to_f64(),
                now: self.t.to_f64(),
            });
        }
        let span = t - self.t;
        if span == T::zero() {
            return Ok(());
        }
        let n = libm::ceil((span / self.step).to_f64()).max(1.0);
        // Bounded work per call whatever the span (10⁹ steps ≈ 70 h at 0.25 ms).
        let n = n.min(1.0e9) as u64;
        let h = span / T::from_f64(n as f64);
        let tau_c = self.params.tau_c;
        let half = T::from_f64(0.5);
        let two = T::from_f64(2.0);
        let sixth = T::from_f64(1.0 / 6.0);
        for _ in 0..n {
            let s0 = self.state;
            // CN at a step-local time τ, exactly.
            let cn_at = |tau: T| (s0.cn + s0.drive * tau) * (-tau / tau_c).exp();
            let (c0, ch, c1) = (s0.cn, cn_at(h * half), cn_at(h));
            let y = (s0.force, s0.a, s0.tau1, s0.km);
            let add = |y: (T, T, T, T), k: (T, T, T, T), c: T| {
                (y.0 + c * k.0, y.1 + c * k.1, y.2 + c * k.2, y.3 + c * k.3)
            };
            let r = |cn: T, y: (T, T, T, T)| self.rates(cn, y.0, y.1, y.2, y.3);
            let k1 = r(c0, y);
            let k2 = r(ch, add(y, k1, h * half));
            let k3 = r(ch, add(y, k2, h * half));
            let k4 = r(c1, add(y, k3, h));
            let comb = |a: T, b: T, c: T, d: T| sixth * h * (a + two * b + two * c + d);
            let e = (-h / tau_c).exp();
            self.state = DingState {
                drive: s0.drive * e,
                cn: c1,
                force: y.0 + comb(k1.0, k2.0, k3.0, k4.0),
                a: y.1 + comb(k1.1, k2.1, k3.1, k4.1),
                tau1: y.2 + comb(k1.2, k2.2, k3.2, k4.2),
                km: y.3 + comb(k1.3, k2.3, k3.3, k4.3),
            };
        }
        self.t = t;
        let s = &self.state;
        let finite = s.force.is_finite()
            && s.cn.is_finite()
            && s.a.is_finite()
            && s.tau1.is_finite()
            && s.km.is_finite();
        if !finite {
            return Err(DingError::Diverged { t: t.to_f64() });
        }
        Ok(())
    }

    /// Advances to the pulse's time and applies it (its calcium release and, for Ding
    /// 2007, its width's scaling of A from then on).
    pub fn pulse(&mut self, pulse: DingPulse<T>) -> Result<(), DingError> {
        self.advance_to(pulse.t)?;
        let p = &self.params;
        let r = match self.last_pulse {
            None => T::one(),
            Some(prev) => {
                let r0 = p.km_rest + p.r0_km_relationship;
                T::one() + (r0 - T::one()) * (-(pulse.t - prev) / p.tau_c).exp()
            }
        };
        let lambda = match p.model {
            DingModel::Hmed2018 => p.lambda(pulse.intensity),
            _ => T::one(),
        };
        if p.model == DingModel::Ding2007 {
            self.pw_factor = p.pulse_width_factor(pulse.pulse_width);
        }
        self.state.drive += lambda * r / p.tau_c;
        self.last_pulse = Some(pulse.t);
        self.pulses += 1;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pulse(t: f64) -> DingPulse<f64> {
        DingPulse {
            t,
            pulse_width: PulseWidth::new(300.0).unwrap(),
            intensity: Current::new(80.0).unwrap(),
        }
    }

    #[test]
    fn calcium_after_one_pulse_is_the_closed_form() {
        // CN(t) = (t/τc)·e^{−t/τc} after a single pulse at 0 (R1 = λ1 = 1).
        let mut s = DingSimulator::new(&DingParams::ding2003()).unwrap();
        s.pulse(pulse(0.0)).unwrap();
        s.advance_to(0.013).unwrap();
        let want = 0.013 / 0.02 * (-0.013f64 / 0.02).exp();
        assert!((s.state().cn - want).abs() < 1e-14);
        assert!(s.force() > 0.0);
    }

    #[test]
    fn lambda_threshold_and_pulse_width_factor() {
        let p = DingParams::<f64>::hmed2018();
        let thr = 63.1 + (-0.833f64).atanh() / 0.026;
        assert!((thr - 17.0285).abs() < 1e-4, "{thr}");
        assert_eq!(p.lambda(Current::new(thr - 1.0).unwrap()), 0.0);
        assert!(p.lambda(Current::new(thr + 1.0).unwrap()) > 0.0);
        let q = DingParams::<f64>::ding2007();
        assert_eq!(q.pulse_width_factor(PulseWidth::new(100.0).unwrap()), 0.0);
        let w = 331.405;
        let want = 1.0 - (-200.0f64 / 194.138).exp();
        assert!((q.pulse_width_factor(PulseWidth::new(w).unwrap()) - want).abs() < 1e-12);
    }

    #[test]
    fn refuses_time_going_back() {
        let mut s = DingSimulator::new(&DingParams::ding2003()).unwrap();
        s.advance_to(0.5).unwrap();
        assert!(matches!(
            s.pulse(pulse(0.4)),
            Err(DingError::TimeGoesBack { .. })
        ));
        assert_eq!(s.advance_to(f64::NAN), Err(DingError::NotFinite));
    }
}
