//! Muscle fatigue as a fitness factor ψ that scales the force capacity (papers 3;
//! docs/models.md M4).
//!
//! * [`RienerFatigue`] (Riener et al. 1996; paper 3 eq. 19):
//!
//!   ```text
//!   ψ̇ = (ψmin − ψ)·a/Tfat + (1 − ψ)·(1 − a)/Trec
//!   ```
//!
//!   For an activation held over a step the equation is linear in ψ,
//!   `ψ̇ = −λ·(ψ − ψ∞)` with `λ = a/Tfat + (1 − a)/Trec` and
//!   `ψ∞ = (ψmin·a/Tfat + (1 − a)/Trec)/λ`, and is stepped exactly:
//!   `ψ(t + h) = ψ∞ + (ψ − ψ∞)·exp(−λ·h)` (no step-size error, unconditionally stable;
//!   with a sampled activation, the sample is held over its interval). Under full
//!   activation ψ falls to ψmin with time constant Tfat; at rest it recovers to 1 with
//!   time constant Trec. Defaults ψmin 0.2, Tfat 30 s, Trec 50 s (docs/models.md M4: the
//!   values in use elsewhere; paper 3 takes Riener's constants, which it does not print).
//!   The activation is clamped to [0, 1].
//! * [`ExponentialFatigue`] (paper 3 eq. 18): `ψ(t) = exp(−C1·t − C2) + C3` with
//!   C1 = 0.02 s⁻¹, C2 = 0.3, C3 = 0.2 (paper 3's values: a gentle decay towards
//!   C3 = 0.2, i.e. some 80 % loss of peak force, from ψ(0) = e^{−0.3} + 0.2 ≈ 0.941).
//!   A closed form of the time since the start of stimulation; nothing to integrate.

use crate::muscle::{check_range, ParamError};
use crate::Real;

/// The Riener-type fitness ODE.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RienerFatigue<T = f64> {
    /// Fitness reached under sustained full activation, ψmin (dimensionless).
    pub psi_min: T,
    /// Fatigue time constant Tfat (s).
    pub t_fat: T,
    /// Recovery time constant Trec (s).
    pub t_rec: T,
}

impl<T: Real> Default for RienerFatigue<T> {
    /// ψmin 0.2, Tfat 30 s, Trec 50 s.
    fn default() -> Self {
        RienerFatigue {
            psi_min: T::from_f64(0.2),
            t_fat: T::from_f64(30.0),
            t_rec: T::from_f64(50.0),
        }
    }
}

impl<T: Real> RienerFatigue<T> {
    /// Checks 0 ≤ ψmin < 1 and the time constants in (0, 10⁵] s.
    pub fn validate(&self) -> Result<(), ParamError> {
        let g = "riener_fatigue";
        check_range(g, "psi_min", self.psi_min, 0.0, false, 0.999_999)?;
        check_range(g, "t_fat_s", self.t_fat, 0.0, true, 1.0e5)?;
        check_range(g, "t_rec_s", self.t_rec, 0.0, true, 1.0e5)
    }

    /// ψ̇ (1/s) at fitness `psi` and activation `a` (clamped to [0, 1]).
    #[inline]
    pub fn rate(&self, psi: T, a: T) -> T {
        let a = a.max(T::zero()).min(T::one());
        (self.psi_min - psi) * a / self.t_fat + (T::one() - psi) * (T::one() - a) / self.t_rec
    }

    /// The fitness after `h` seconds (h ≥ 0) at activation `a` held (exact).
    #[inline]
    pub fn step(&self, psi: T, a: T, h: T) -> T {
        let a = a.max(T::zero()).min(T::one());
        let lambda = a / self.t_fat + (T::one() - a) / self.t_rec;
        let target = (self.psi_min * a / self.t_fat + (T::one() - a) / self.t_rec) / lambda;
        target + (psi - target) * (-(lambda * h.max(T::zero()))).exp()
    }
}

/// Paper 3's exponential fatigue factor.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ExponentialFatigue<T = f64> {
    /// Decay rate C1 (1/s).
    pub c1: T,
    /// Offset C2 (dimensionless).
    pub c2: T,
    /// Floor C3 (dimensionless).
    pub c3: T,
}

impl<T: Real> Default for ExponentialFatigue<T> {
    /// Paper 3's C1 = 0.02 s⁻¹, C2 = 0.3, C3 = 0.2.
    fn default() -> Self {
        ExponentialFatigue {
            c1: T::from_f64(0.02),
            c2: T::from_f64(0.3),
            c3: T::from_f64(0.2),
        }
    }
}

impl<T: Real> ExponentialFatigue<T> {
    /// Checks C1 ≥ 0, C2 and C3 finite and in range.
    pub fn validate(&self) -> Result<(), ParamError> {
        let g = "exponential_fatigue";
        check_range(g, "c1_per_s", self.c1, 0.0, false, 100.0)?;
        check_range(g, "c2", self.c2, -10.0, false, 100.0)?;
        check_range(g, "c3", self.c3, 0.0, false, 1.0)
    }

    /// ψ(t) = exp(−C1·t − C2) + C3 at `t` seconds of stimulation (t < 0 is taken as 0).
    #[inline]
    pub fn psi(&self, t: T) -> T {
        (-(self.c1 * t.max(T::zero())) - self.c2).exp() + self.c3
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn riener_exact_step_matches_rk4() {
        let m = RienerFatigue::<f64>::default();
        let mut psi = 0.9;
        let h = 0.01;
        for _ in 0..1000 {
            let k1 = m.rate(psi, 0.6);
            let k2 = m.rate(psi + h / 2.0 * k1, 0.6);
            let k3 = m.rate(psi + h / 2.0 * k2, 0.6);
            let k4 = m.rate(psi + h * k3, 0.6);
            psi += h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
        }
        assert!((m.step(0.9, 0.6, 10.0) - psi).abs() < 1e-12);
    }

    #[test]
    fn exponential_hand_values() {
        let m = ExponentialFatigue::<f64>::default();
        assert!((m.psi(0.0) - ((-0.3f64).exp() + 0.2)).abs() < 1e-15);
        assert!((m.psi(50.0) - ((-1.3f64).exp() + 0.2)).abs() < 1e-15);
        assert!((m.psi(1e6) - 0.2).abs() < 1e-15);
    }
}
