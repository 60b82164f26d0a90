//! The multi-scale (Huxley-based) muscle of Benoussaad et al. 2013 (paper 1 §2.1.2;
//! docs/models.md M1), after El Makssoud et al. 2011.
//!
//! Per muscle, the stimulation drives two things:
//!
//! * **Recruitment** (eq. 3): the fraction of fibres a pulse of width PW activates,
//!   `α(PW) = c1 / (1 + exp(c2·(c3 − PW/PWmax)))`. It is set at each pulse from that
//!   pulse's width and holds while the pulse's chemical cycle lasts (see below).
//! * **Chemical control** (eqs. 4–5): after each pulse, `Πc = 1` for `τc`, then falls
//!   linearly, `Πc = (τr − tr)/τr`, over `τr`, then is 0. A pulse that arrives before
//!   `τc + τr` have passed restarts the cycle at `Πc = 1` (overlapping pulses: tetanic
//!   fusion). `u = Πc·Uc + (1 − Πc)·Ur`.
//!
//! The contractile element (CE) has state `(Kc, Fc, εc)` (eq. 6):
//!
//! ```text
//! K̇c = −(u + |ε̇c|)·Kc + α·Kcm·Flc(εc)·Πc·Uc
//! Ḟc = −(u + |ε̇c|)·Fc + α·Fcm·Flc(εc)·Πc·Uc + Kc·Lc0·ε̇c
//! Flc(εc) = exp(−(εc/b)²),   εc = (Lc − Lc0)/Lc0                          (eq. 7)
//! ```
//!
//! and sits in series with an elastic element of stiffness `ks`, so the muscle's force
//! is `Fc` and `Ḟc = ks·(L0·ε̇ − Lc0·ε̇c)`. Eliminating `Ḟc` gives the CE strain rate
//! (eqs. 8–9):
//!
//! ```text
//! ε̇c = N / D,  N = ks·L0·ε̇ + Fc·u − α·Fcm·Flc·Πc·Uc,  D = ks·Lc0 + Kc·Lc0 − sv·Fc,
//! sv = sign(N),  ε = (L − L0)/L0  (so ks·L0·ε̇ = ks·L̇).
//! ```
//!
//! ## The guard on `D`
//!
//! With `sv = −1` (shortening) `D = Lc0·(ks + Kc) + Fc > 0`. With `sv = +1`
//! (lengthening) `D` vanishes when `Fc` reaches `Lc0·(ks + Kc)`: the equation then has
//! no lengthening solution and `ε̇c` would blow up. The code never divides by a `D`
//! below `DENOMINATOR_FLOOR·ks·Lc0`; when the floor is used, the step is flagged
//! ([`Derivatives::guarded`]) and counted by the simulation, so a caller can tell that
//! the model left its valid range (SAFETY.md: a model near its singularity must not
//! drive a stimulation controller). With the default parameters `D` stays above
//! `0.9·ks·Lc0`.
//!
//! ## A unilateral series element
//!
//! A tendon cannot push. When the MTU shortens faster than the CE, eq. 6 lets `Fc` go
//! below 0; the simulation then sets `Fc` back to 0 at the end of the step (a slack
//! series element carries no force) and counts it. The force on the joint is `Fc ≥ 0`.
//!
//! The parallel element is lumped into the joint's `K` and `B` (paper 1 §2.1.2).

use crate::units::{PulseWidth, PULSE_WIDTH_CEILING_US};
use crate::Real;

/// The floor of the CE strain-rate denominator, as a fraction of `ks·Lc0`.
pub const DENOMINATOR_FLOOR: f64 = 1.0e-3;

/// Parameters of one stimulated muscle (docs/models.md M1). All are settable and
/// identifiable; see [`crate::knee::KneeParams::default`] for the illustrative values.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MuscleParams<T = f64> {
    /// Recruitment plateau c1 (fraction of fibres, 0–1).
    pub c1: T,
    /// Recruitment slope c2 (dimensionless, per unit of PW/PWmax).
    pub c2: T,
    /// Recruitment inflexion point c3 (fraction of PWmax).
    pub c3: T,
    /// The pulse width that normalises recruitment, PWmax (µs; at most 420).
    pub pw_max: PulseWidth<T>,
    /// Contraction phase of the chemical control after a pulse, τc (s).
    pub tau_c: T,
    /// Transition (linear fall) phase of the chemical control, τr (s).
    pub tau_r: T,
    /// Rate constant during contraction, Uc (1/s).
    pub u_c: T,
    /// Rate constant during relaxation, Ur (1/s).
    pub u_r: T,
    /// Maximal isometric force, Fcm (N).
    pub f_cm: T,
    /// Maximal CE stiffness, Kcm (N/m).
    pub k_cm: T,
    /// Force–length shape parameter b (dimensionless, in CE strain).
    pub b: T,
    /// CE rest (optimal) length, Lc0 (m).
    pub l_c0: T,
    /// Muscle-tendon rest length L0 (m): the MTU length at which the CE is at Lc0 with
    /// a slack series element. L0 − Lc0 is the series element's slack length.
    pub l0: T,
    /// Series elastic element stiffness, ks (N/m).
    pub k_s: T,
    /// Muscle-tendon length at full knee extension, Lext (m) (eq. 1).
    pub l_ext: T,
    /// Constant moment arm about the knee (m) (eq. 1: r1 for quadriceps, r2 hamstrings).
    pub moment_arm: T,
}

/// A parameter outside its allowed range. `group` and `field` are the model file's
/// table and key (for example `quadriceps`, `max_isometric_force_N`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ParamError {
    /// The table of the model file (`joint`, `quadriceps`, `hamstrings`).
    pub group: &'static str,
    /// The key, which carries the unit.
    pub field: &'static str,
    /// The value found.
    pub value: f64,
    /// Lower bound of the allowed range.
    pub min: f64,
    /// True when the lower bound itself is not allowed (the range is `(min, max]`).
    pub min_exclusive: bool,
    /// Upper bound of the allowed range (inclusive).
    pub max: f64,
}

impl core::error::Error for ParamError {}

impl core::fmt::Display for ParamError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        let open = if self.min_exclusive { '(' } else { '[' };
        if is_subnormal(self.value) {
            return write!(
                f,
                "{}.{} = {:e} is subnormal (of magnitude below {:e}), not a physical value; the allowed range is {}{}, {}]",
                self.group, self.field, self.value, f64::MIN_POSITIVE, open, self.min, self.max
            );
        }
        write!(
            f,
            "{}.{} = {} is outside the allowed range {}{}, {}]",
            self.group, self.field, self.value, open, self.min, self.max
        )
    }
}

/// Whether `v` is a subnormal f64 (non-zero, of magnitude below `f64::MIN_POSITIVE`).
fn is_subnormal(v: f64) -> bool {
    v != 0.0 && v.is_finite() && !v.is_normal()
}

/// Checks `value` against `[min, max]` (or `(min, max]`), NaN failing; a subnormal
/// value (e.g. 1e-320 for a time constant that must be positive) fails too: no
/// parameter has a physical meaning there, and dividing by it overflows.
pub(crate) fn check_range<T: Real>(
    group: &'static str,
    field: &'static str,
    value: T,
    min: f64,
    min_exclusive: bool,
    max: f64,
) -> Result<(), ParamError> {
    let v = value.to_f64();
    let above_min = if min_exclusive { v > min } else { v >= min };
    if v.is_finite() && above_min && v <= max && !is_subnormal(v) {
        Ok(())
    } else {
        Err(ParamError {
            group,
            field,
            value: v,
            min,
            min_exclusive,
            max,
        })
    }
}

impl<T: Real> MuscleParams<T> {
    /// Checks every parameter against its physiological range; `group` names the
    /// muscle in the error (`quadriceps`, `hamstrings`).
    pub fn validate(&self, group: &'static str) -> Result<(), ParamError> {
        let g = group;
        check_range(g, "recruitment_plateau_c1", self.c1, 0.0, true, 1.0)?;
        check_range(g, "recruitment_slope_c2", self.c2, 0.0, true, 100.0)?;
        check_range(g, "recruitment_inflexion_c3", self.c3, 0.0, false, 1.0)?;
        check_range(
            g,
            "pulse_width_max_us",
            self.pw_max.us(),
            0.0,
            true,
            PULSE_WIDTH_CEILING_US,
        )?;
        check_range(g, "contraction_time_tau_c_s", self.tau_c, 0.0, true, 1.0)?;
        check_range(g, "transition_time_tau_r_s", self.tau_r, 0.0, false, 1.0)?;
        check_range(g, "contraction_rate_u_c_per_s", self.u_c, 0.0, true, 1000.0)?;
        check_range(g, "relaxation_rate_u_r_per_s", self.u_r, 0.0, true, 1000.0)?;
        check_range(g, "max_isometric_force_N", self.f_cm, 0.0, true, 10_000.0)?;
        check_range(g, "max_stiffness_N_per_m", self.k_cm, 0.0, false, 1.0e7)?;
        check_range(g, "force_length_shape_b", self.b, 0.0, true, 10.0)?;
        check_range(g, "ce_rest_length_m", self.l_c0, 0.0, true, 1.0)?;
        check_range(
            g,
            "mtu_rest_length_m",
            self.l0,
            self.l_c0.to_f64(),
            true,
            2.0,
        )?;
        check_range(g, "series_stiffness_N_per_m", self.k_s, 0.0, true, 1.0e8)?;
        check_range(g, "length_at_extension_m", self.l_ext, 0.0, true, 2.0)?;
        check_range(g, "moment_arm_m", self.moment_arm, 0.0, true, 0.2)?;
        Ok(())
    }

    /// Recruitment α(PW) (eq. 3), a fraction of fibres in `(0, c1)`.
    #[inline]
    pub fn recruitment(&self, pw: PulseWidth<T>) -> T {
        recruitment(pw.us(), self.pw_max.us(), self.c1, self.c2, self.c3)
    }

    /// Chemical control Πc at `since_pulse` seconds after the last pulse (eq. 5).
    #[inline]
    pub fn pi_c(&self, since_pulse: T) -> T {
        pi_c(since_pulse, self.tau_c, self.tau_r)
    }

    /// Force–length relation Flc(εc) (eq. 7), in `(0, 1]`.
    #[inline]
    pub fn force_length(&self, eps_c: T) -> T {
        force_length(eps_c, self.b)
    }
}

/// Recruitment (eq. 3): `c1 / (1 + exp(c2·(c3 − pw/pw_max)))`; `pw`, `pw_max` in µs.
#[inline]
pub fn recruitment<T: Real>(pw_us: T, pw_max_us: T, c1: T, c2: T, c3: T) -> T {
    c1 / (T::one() + (c2 * (c3 - pw_us / pw_max_us)).exp())
}

/// Chemical control Πc (eq. 5) at `since` seconds after a pulse: 1 for `tau_c`, a linear
/// fall to 0 over `tau_r`, then 0. Negative `since` (no pulse yet) gives 0.
#[inline]
pub fn pi_c<T: Real>(since: T, tau_c: T, tau_r: T) -> T {
    if since < T::zero() {
        T::zero()
    } else if since < tau_c {
        T::one()
    } else {
        let tr = since - tau_c;
        if tr < tau_r {
            (tau_r - tr) / tau_r
        } else {
            T::zero()
        }
    }
}

/// Force–length relation (eq. 7): `exp(−(εc/b)²)`.
#[inline]
pub fn force_length<T: Real>(eps_c: T, b: T) -> T {
    let x = eps_c / b;
    (-(x * x)).exp()
}

/// State of one muscle's contractile element.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MuscleState<T = f64> {
    /// CE stiffness Kc (N/m).
    pub k_c: T,
    /// CE force Fc (N), equal to the series element's and the muscle's force.
    pub f_c: T,
    /// CE strain εc = (Lc − Lc0)/Lc0 (dimensionless).
    pub eps_c: T,
}

impl<T: Real> MuscleState<T> {
    /// A relaxed muscle (no force, no stiffness) whose series element is at its slack
    /// length for the MTU length `l` (m): `εc = (L − L0)/Lc0`.
    pub fn relaxed(p: &MuscleParams<T>, l: T) -> Self {
        MuscleState {
            k_c: T::zero(),
            f_c: T::zero(),
            eps_c: (l - p.l0) / p.l_c0,
        }
    }

    /// True when every component is finite.
    pub fn is_finite(&self) -> bool {
        self.k_c.is_finite() && self.f_c.is_finite() && self.eps_c.is_finite()
    }
}

/// What the stimulation imposes on a muscle at an instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Drive<T = f64> {
    /// Recruitment α of the pulse whose chemical cycle is running (0–c1).
    pub alpha: T,
    /// Chemical control Πc (0–1).
    pub pi_c: T,
}

/// Time derivatives of a [`MuscleState`], and the CE strain rate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Derivatives<T = f64> {
    /// dKc/dt (N/m/s).
    pub k_c: T,
    /// dFc/dt (N/s).
    pub f_c: T,
    /// dεc/dt (1/s).
    pub eps_c: T,
    /// True when the denominator guard was used (the model is near its singularity).
    pub guarded: bool,
}

/// The right-hand side of eqs. 6–9 for one muscle whose MTU lengthens at `l_dot` (m/s).
#[inline]
pub fn derivatives<T: Real>(
    p: &MuscleParams<T>,
    s: &MuscleState<T>,
    drive: Drive<T>,
    l_dot: T,
) -> Derivatives<T> {
    let u = drive.pi_c * p.u_c + (T::one() - drive.pi_c) * p.u_r;
    // Flc only matters while the muscle is driven; its exp() is skipped when α·Πc = 0
    // (between trains, and for an idle muscle). The product is formed as (α·Πc)·Flc·Uc.
    let drive_level = drive.alpha * drive.pi_c;
    let act = if drive_level > T::zero() {
        drive_level * force_length(s.eps_c, p.b) * p.u_c
    } else {
        T::zero()
    };
    let drive_f = act * p.f_cm;
    let drive_k = act * p.k_cm;
    // N = ks·L0·ε̇ + Fc·u − α·Fcm·Flc·Πc·Uc, with L0·ε̇ = L̇.
    let num = p.k_s * l_dot + s.f_c * u - drive_f;
    let sv = if num > T::zero() {
        T::one()
    } else if num < T::zero() {
        -T::one()
    } else {
        T::zero()
    };
    let den = p.l_c0 * (p.k_s + s.k_c) - sv * s.f_c;
    let floor = T::from_f64(DENOMINATOR_FLOOR) * p.k_s * p.l_c0;
    let (den, guarded) = if den < floor {
        (floor, true)
    } else {
        (den, false)
    };
    let eps_c_dot = num / den;
    let decay = u + eps_c_dot.abs();
    Derivatives {
        k_c: -decay * s.k_c + drive_k,
        f_c: -decay * s.f_c + drive_f + s.k_c * p.l_c0 * eps_c_dot,
        eps_c: eps_c_dot,
        guarded,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn subnormal_parameters_and_unphysical_lengths_are_refused() {
        // tau_c = 1e-320 is in (0, 10] but subnormal.
        let mut d = crate::ding::DingParams::<f64>::ding2003();
        d.tau_c = 1e-320;
        let e = d.validate().unwrap_err().to_string();
        assert!(e.contains("tau_c_s = 1e-320 is subnormal"), "{e}");
        d.tau_c = f64::MIN_POSITIVE;
        d.validate().unwrap();
        let e = check_range("g", "x_s", -1e-320, 0.0, false, 1.0)
            .unwrap_err()
            .to_string();
        assert!(e.contains("subnormal"), "{e}");
        check_range("g", "x_s", 0.0, 0.0, false, 1.0).unwrap();
        // Thelen: an optimal fibre length of 1e-320 m (it gave 20.7 kN from F0 = 1 kN).
        let p = crate::hill::ThelenParams::<f64>::new(1000.0, 1e-320, 0.2, 0.0);
        let e = p.validate().unwrap_err().to_string();
        assert!(e.contains("optimal_fiber_length_m"), "{e}");
        let p = crate::hill::ThelenParams::<f64>::new(1000.0, 0.0005, 0.2, 0.0);
        let e = p.validate().unwrap_err().to_string();
        assert!(e.contains("[0.001, 2]"), "{e}");
        crate::hill::ThelenParams::<f64>::new(1000.0, 0.1, 0.2, 0.0)
            .validate()
            .unwrap();
    }

    #[test]
    fn recruitment_at_inflexion_and_limits() {
        // At PW = c3·PWmax the sigmoid is at half its plateau.
        let a = recruitment(0.5 * 420.0, 420.0, 0.9, 8.0, 0.5);
        assert!((a - 0.45_f64).abs() < 1e-15);
        // Hand value: c1/(1+e^{c2·c3}) at PW = 0: 0.9/(1+e^4) = 0.016 19…
        let a0 = recruitment(0.0, 420.0, 0.9, 8.0, 0.5);
        assert!((a0 - 0.9 / (1.0 + 4.0_f64.exp())).abs() < 1e-15);
        assert!((a0 - 0.016_187_6).abs() < 1e-7);
        // Far above: the plateau.
        let a_big = recruitment(1.0e4, 420.0, 0.9, 8.0, 0.5);
        assert!((a_big - 0.9).abs() < 1e-12);
        // f32 agrees.
        let a32 = recruitment(210.0_f32, 420.0, 0.9, 8.0, 0.5);
        assert!((a32 - 0.45).abs() < 1e-7);
    }

    #[test]
    fn pi_c_over_one_pulse() {
        let (tc, tr) = (0.02_f64, 0.03_f64);
        assert_eq!(pi_c(-0.001, tc, tr), 0.0);
        assert_eq!(pi_c(0.0, tc, tr), 1.0);
        assert_eq!(pi_c(0.019_999, tc, tr), 1.0);
        // Halfway through the transition: (τr − tr)/τr = 0.5.
        assert!((pi_c(0.035, tc, tr) - 0.5).abs() < 1e-12);
        assert!((pi_c(0.044, tc, tr) - 0.2).abs() < 1e-12);
        assert_eq!(pi_c(0.050, tc, tr), 0.0);
        assert_eq!(pi_c(1.0, tc, tr), 0.0);
        // τr = 0: a step down after τc.
        assert_eq!(pi_c(0.0200001, tc, 0.0), 0.0);
    }

    #[test]
    fn force_length_hand_values() {
        assert_eq!(force_length(0.0_f64, 0.5), 1.0);
        // εc = b: e^{-1}.
        assert!((force_length(0.5_f64, 0.5) - (-1.0_f64).exp()).abs() < 1e-15);
        // εc = −0.25, b = 0.5: e^{-0.25}.
        assert!((force_length(-0.25_f64, 0.5) - 0.778_800_783_071_404_9).abs() < 1e-15);
    }

    fn params() -> MuscleParams<f64> {
        crate::knee::KneeParams::<f64>::default().quadriceps
    }

    #[test]
    fn relaxed_unstimulated_muscle_follows_the_mtu_without_force() {
        let p = params();
        let s = MuscleState::relaxed(&p, p.l0 + 0.01);
        let d = derivatives(
            &p,
            &s,
            Drive {
                alpha: 0.0,
                pi_c: 0.0,
            },
            0.05,
        );
        // No force, no stiffness: the CE takes all the MTU's motion.
        assert_eq!(d.f_c, 0.0);
        assert_eq!(d.k_c, 0.0);
        assert!((d.eps_c - 0.05 / p.l_c0).abs() < 1e-12);
        assert!(!d.guarded);
    }

    #[test]
    fn isometric_activation_builds_force_and_series_balance_holds() {
        let p = params();
        let s = MuscleState {
            k_c: 1000.0,
            f_c: 50.0,
            eps_c: 0.0,
        };
        let d = derivatives(
            &p,
            &s,
            Drive {
                alpha: 0.8,
                pi_c: 1.0,
            },
            0.0,
        );
        assert!(d.f_c > 0.0 && d.k_c > 0.0);
        // Isometric MTU: Ḟc = −ks·Lc0·ε̇c (the series element's law).
        assert!((d.f_c + p.k_s * p.l_c0 * d.eps_c).abs() < 1e-9 * p.k_s);
    }

    #[test]
    fn denominator_guard_engages_instead_of_dividing_by_zero() {
        let mut p = params();
        p.k_s = 100.0; // soft series element: ks·Lc0 ≈ 9 N
        let s = MuscleState {
            k_c: 0.0,
            f_c: p.k_s * p.l_c0,
            eps_c: 0.0,
        }; // D = 0 when lengthening
        let d = derivatives(
            &p,
            &s,
            Drive {
                alpha: 0.0,
                pi_c: 0.0,
            },
            1.0,
        );
        assert!(d.guarded);
        assert!(d.eps_c.is_finite() && d.f_c.is_finite());
    }

    #[test]
    fn validation_names_field_value_and_range() {
        let mut p = params();
        p.f_cm = -5.0;
        let e = p.validate("quadriceps").unwrap_err();
        assert_eq!(e.field, "max_isometric_force_N");
        assert_eq!(e.value, -5.0);
        p = params();
        p.b = f64::NAN;
        assert_eq!(
            p.validate("hamstrings").unwrap_err().field,
            "force_length_shape_b"
        );
        p = params();
        p.l0 = p.l_c0 * 0.5;
        assert_eq!(
            p.validate("quadriceps").unwrap_err().field,
            "mtu_rest_length_m"
        );
        assert!(params().validate("quadriceps").is_ok());
    }
}
