//! The Hill-type contraction of Thelen 2003 exactly as OpenSim 4.6's
//! `Thelen2003Muscle` computes it (docs/models.md M3; Thelen, J Biomech Eng 125:70, 2003).
//!
//! Notation: `l̃ = lce/lopt` (normalised fibre length), tendon strain `x = lT/lTs − 1`,
//! `ṽ = vce/(vmax·lopt)` (normalised fibre velocity), `F0` the maximal isometric force.
//!
//! ## Curves (normalised forces)
//!
//! ```text
//! active force–length   fal(l̃) = exp(−(l̃ − 1)²/KshapeActive)
//! passive force–length  fpe(l̃) = (exp(KshapePassive·(l̃ − 1)/FmaxMuscleStrain) − 1)
//!                                 / (exp(KshapePassive) − 1)              for l̃ > 1, else 0
//! tendon                eToe = 99·e0·e³/(166·e³ − 67),  klin = 0.67/(e0 − eToe)
//!                       fse(x) = 0.33/(e³ − 1)·(exp(3x/eToe) − 1)          0 < x ≤ eToe
//!                              = klin·(x − eToe) + 0.33                    x > eToe
//!                              = 0                                         x ≤ 0
//! ```
//!
//! (`e0` = FmaxTendonStrain; the toe constants are the exact values OpenSim uses, not
//! the paper's rounded 0.609·e0.)
//!
//! ## Force–velocity (Thelen eqs. 6–7, solved for the velocity)
//!
//! With `F̄ = a·fal·fv` (the active fibre force, normalised), `afl = a·fal` and
//! `k = 0.25 + 0.75·a`:
//!
//! ```text
//! ṽ = k·(F̄ − afl)/b,   b = afl + F̄/Af                         (concentric, 0 < F̄ ≤ afl)
//!                      b = (2 + 2/Af)·(afl·Flen − F̄)/(Flen − 1)  (eccentric, F̄ < 0.95·Flen·afl)
//! ```
//!
//! and, outside `0 < F̄ < fv_linear_extrap_threshold·Flen·afl`, the straight line tangent to
//! that curve at the boundary it crossed (OpenSim's `calcdlceN`). The inverse (`fv` from
//! `ṽ`, needed with a rigid tendon) is solved here in closed form on each branch, where
//! OpenSim iterates Newton's method to a tolerance of 1e-6 in `ṽ` (`calcfvInv`); both
//! then clamp `fv ≥ 0`.
//!
//! ## Pennation: constant-height parallelogram (`MuscleFixedWidthPennationModel`)
//!
//! `h = lopt·sin φopt`, `φ = asin(h/lce)` (at most `maximum_pennation_angle`; 0 for a muscle
//! with `φopt = 0`). The fibre cannot be shorter than `lmin = h/sin φmax` (for `φmax > 0`;
//! `0.01·lopt` otherwise); the fibre length is clamped there, as OpenSim does.
//! `lT = lMT − lce·cos φ`.
//!
//! ## Compliant and rigid tendon
//!
//! * Compliant: the fibre length is a state. Force balance along the tendon,
//!   `fse = (a·fal·fv + fpe)·cos φ`, gives `F̄ = fse/cos φ − fpe`, hence `ṽ` and
//!   `dlce/dt = ṽ·vmax·lopt` (OpenSim's `calcFiberVelocityInfo`). The fibre velocity does
//!   not depend on the musculotendon velocity. When the fibre sits at `lmin` and would
//!   shorten further, it is held (velocity 0, `fv = 1`), as OpenSim does.
//!   Tendon force `fse·F0`.
//! * Rigid: `lT = lTs`, `lce = √(h² + (lMT − lTs)²)` (`lmin` if shorter),
//!   `vce = vMT·cos φ`, `fv` from the inverted curve; tendon force
//!   `(a·fal·fv + fpe)·F0·cos φ` (OpenSim's `calcInextensibleTendonActiveFiberForce` plus
//!   the passive part; OpenSim 4.6's Thelen2003Muscle refuses `ignore_tendon_compliance`
//!   but uses this force in static optimization).
//!
//! ## Activation dynamics (`MuscleFirstOrderActivationDynamicModel`)
//!
//! `ȧ = (u − a)/τ`, `τ = τact·(0.5 + 1.5·a)` when `u > a`, `τdeact/(0.5 + 1.5·a)`
//! otherwise, with `a` clamped to `[minimum_activation, 1]` in the rate and wherever
//! the activation is used (the state itself is not clamped).
//!
//! ## Integration ([`ThelenSimulator`])
//!
//! The inputs are samples `(t, drive, lMT, vMT)`; between two samples the drive
//! (activation or excitation) is linear in time and the length is the cubic Hermite
//! interpolant of the lengths and velocities. The states (fibre length; activation when
//! the drive is an excitation) are integrated by the classical fourth-order Runge–Kutta
//! method with a fixed substep (at most [`ThelenSimulator::max_substep`] s; the
//! interval is split into equal substeps). The fibre ODE is stiff where the tendon is
//! stiff and the activation low (its rate reaches 10⁴ s⁻¹): before each substep the
//! local rate `|∂(dlce/dt)/∂lce|` is estimated by a finite difference and, where RK4
//! would be unstable (`h·|J| > 2`), the substep is split further (up to
//! [`MAX_STIFF_SPLITS`] parts). All of this depends only on the inputs and the state,
//! so a run is deterministic. The fibre length is kept within `[lmin, lMT]` (a fibre
//! longer than the whole musculotendon unit would need a negative tendon length);
//! both clamps are counted in [`HillStats`]. Agreement with OpenSim 4.6 (its own
//! integrator at accuracy 1e-10): see `tests/tests/muscle_models.rs`.

// `!(x > y)` is deliberate here: it is true for NaN, which must fail every such test.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use crate::muscle::{check_range, ParamError};
use crate::Real;

/// The most parts one substep may be split into where the fibre ODE is stiff.
pub const MAX_STIFF_SPLITS: u32 = 4096;

/// The most substeps between two samples (a gap longer than this many max substeps
/// is integrated with longer substeps).
pub const MAX_SUBSTEPS_PER_SAMPLE: u64 = 10_000_000;

/// Parameters of a Thelen 2003 muscle; the defaults of [`ThelenParams::new`] are
/// OpenSim 4.6's (`Thelen2003Muscle::constructProperties`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ThelenParams<T = f64> {
    /// Maximal isometric force F0 (N).
    pub max_isometric_force: T,
    /// Optimal fibre length lopt (m).
    pub optimal_fiber_length: T,
    /// Tendon slack length lTs (m).
    pub tendon_slack_length: T,
    /// Pennation angle at the optimal fibre length φopt (rad).
    pub pennation_angle: T,
    /// Maximal contraction velocity vmax (optimal fibre lengths per second; OpenSim 10).
    pub max_contraction_velocity: T,
    /// Tendon strain at F0, e0 (dimensionless; OpenSim 0.04).
    pub fmax_tendon_strain: T,
    /// Passive fibre strain at F0 (dimensionless; OpenSim 0.6).
    pub fmax_muscle_strain: T,
    /// Width of the active force–length Gaussian (dimensionless; OpenSim 0.45).
    pub kshape_active: T,
    /// Exponential shape of the passive force–length (dimensionless; OpenSim 5).
    pub kshape_passive: T,
    /// Force–velocity shape Af (dimensionless; OpenSim 0.25).
    pub af: T,
    /// Maximal eccentric force over the isometric force, Flen (dimensionless; OpenSim 1.4).
    pub flen: T,
    /// Fraction of Flen·a·fal beyond which the force–velocity is extrapolated linearly
    /// (dimensionless; OpenSim 0.95).
    pub fv_linear_extrap_threshold: T,
    /// Largest pennation angle (rad; OpenSim acos 0.1 ≈ 84.26°).
    pub maximum_pennation_angle: T,
    /// Activation time constant τact (s; OpenSim 0.015).
    pub activation_time_constant: T,
    /// Deactivation time constant τdeact (s; OpenSim 0.050).
    pub deactivation_time_constant: T,
    /// Smallest activation used by the model (dimensionless; OpenSim 0.01).
    pub minimum_activation: T,
}

/// The model group name in parameter errors.
const GROUP: &str = "thelen2003";

impl<T: Real> ThelenParams<T> {
    /// A muscle of maximal isometric force `f0` (N), optimal fibre length `lopt` (m),
    /// tendon slack length `lts` (m) and pennation angle at optimum `phi` (rad); every
    /// other parameter is OpenSim 4.6's default.
    pub fn new(f0: T, lopt: T, lts: T, phi: T) -> Self {
        let f = T::from_f64;
        ThelenParams {
            max_isometric_force: f0,
            optimal_fiber_length: lopt,
            tendon_slack_length: lts,
            pennation_angle: phi,
            max_contraction_velocity: f(10.0),
            fmax_tendon_strain: f(0.04),
            fmax_muscle_strain: f(0.6),
            kshape_active: f(0.45),
            kshape_passive: f(5.0),
            af: f(0.25),
            flen: f(1.4),
            fv_linear_extrap_threshold: f(0.95),
            maximum_pennation_angle: f(libm::acos(0.1)),
            activation_time_constant: f(0.015),
            deactivation_time_constant: f(0.050),
            minimum_activation: f(0.01),
        }
    }

    /// Checks every parameter against its range (OpenSim's checks, and physiological
    /// bounds); the error names the key (with its unit), the value and the range.
    pub fn validate(&self) -> Result<(), ParamError> {
        let g = GROUP;
        check_range(
            g,
            "max_isometric_force_N",
            self.max_isometric_force,
            0.1,
            false,
            1.0e5,
        )?;
        check_range(
            g,
            "optimal_fiber_length_m",
            self.optimal_fiber_length,
            0.001,
            false,
            2.0,
        )?;
        check_range(
            g,
            "tendon_slack_length_m",
            self.tendon_slack_length,
            0.001,
            false,
            3.0,
        )?;
        check_range(
            g,
            "pennation_angle_rad",
            self.pennation_angle,
            0.0,
            false,
            self.maximum_pennation_angle.to_f64().min(1.5),
        )?;
        check_range(
            g,
            "max_contraction_velocity_lopt_per_s",
            self.max_contraction_velocity,
            0.0,
            true,
            100.0,
        )?;
        check_range(
            g,
            "fmax_tendon_strain",
            self.fmax_tendon_strain,
            0.0,
            true,
            1.0,
        )?;
        check_range(
            g,
            "fmax_muscle_strain",
            self.fmax_muscle_strain,
            0.0,
            true,
            10.0,
        )?;
        check_range(g, "kshape_active", self.kshape_active, 0.0, true, 10.0)?;
        check_range(g, "kshape_passive", self.kshape_passive, 0.0, true, 50.0)?;
        check_range(g, "af", self.af, 0.0, true, 10.0)?;
        check_range(g, "flen", self.flen, 1.0, true, 10.0)?;
        check_range(
            g,
            "fv_linear_extrap_threshold",
            self.fv_linear_extrap_threshold,
            1.0 / self.flen.to_f64(),
            true,
            1.0,
        )?;
        check_range(
            g,
            "maximum_pennation_angle_rad",
            self.maximum_pennation_angle,
            0.0,
            false,
            core::f64::consts::FRAC_PI_2 - 1.0e-3,
        )?;
        check_range(
            g,
            "activation_time_constant_s",
            self.activation_time_constant,
            0.0,
            true,
            10.0,
        )?;
        check_range(
            g,
            "deactivation_time_constant_s",
            self.deactivation_time_constant,
            0.0,
            true,
            10.0,
        )?;
        check_range(
            g,
            "minimum_activation",
            self.minimum_activation,
            // OpenSim's floor, 0.01, less a margin for its f32 rounding (0.00999999977).
            0.01 - 1.0e-8,
            false,
            0.5,
        )?;
        Ok(())
    }

    /// Converts every value to another float type.
    pub fn cast<U: Real>(&self) -> ThelenParams<U> {
        let c = |x: T| U::from_f64(x.to_f64());
        ThelenParams {
            max_isometric_force: c(self.max_isometric_force),
            optimal_fiber_length: c(self.optimal_fiber_length),
            tendon_slack_length: c(self.tendon_slack_length),
            pennation_angle: c(self.pennation_angle),
            max_contraction_velocity: c(self.max_contraction_velocity),
            fmax_tendon_strain: c(self.fmax_tendon_strain),
            fmax_muscle_strain: c(self.fmax_muscle_strain),
            kshape_active: c(self.kshape_active),
            kshape_passive: c(self.kshape_passive),
            af: c(self.af),
            flen: c(self.flen),
            fv_linear_extrap_threshold: c(self.fv_linear_extrap_threshold),
            maximum_pennation_angle: c(self.maximum_pennation_angle),
            activation_time_constant: c(self.activation_time_constant),
            deactivation_time_constant: c(self.deactivation_time_constant),
            minimum_activation: c(self.minimum_activation),
        }
    }

    /// Active force–length multiplier fal(l̃) (dimensionless, in (0, 1]).
    #[inline]
    pub fn active_force_length(&self, norm_fiber_length: T) -> T {
        let x = norm_fiber_length - T::one();
        (-(x * x) / self.kshape_active).exp()
    }

    /// Passive force–length multiplier fpe(l̃) (dimensionless; 0 for l̃ ≤ 1).
    #[inline]
    pub fn passive_force_length(&self, norm_fiber_length: T) -> T {
        if norm_fiber_length > T::one() {
            let num = (self.kshape_passive * (norm_fiber_length - T::one())
                / self.fmax_muscle_strain)
                .exp()
                - T::one();
            num / (self.kshape_passive.exp() - T::one())
        } else {
            T::zero()
        }
    }

    /// The tendon's toe strain eToe = 99·e0·e³/(166·e³ − 67) (dimensionless).
    #[inline]
    pub fn toe_strain(&self) -> T {
        let e3 = T::from_f64(3.0).exp();
        T::from_f64(99.0) * self.fmax_tendon_strain * e3
            / (T::from_f64(166.0) * e3 - T::from_f64(67.0))
    }

    /// Normalised tendon force fse at tendon strain `x` (dimensionless).
    #[inline]
    pub fn tendon_force_length(&self, tendon_strain: T) -> T {
        let f = T::from_f64;
        let e_toe = self.toe_strain();
        let f_toe = f(0.33);
        if tendon_strain > e_toe {
            let klin = f(0.67) / (self.fmax_tendon_strain - e_toe);
            klin * (tendon_strain - e_toe) + f_toe
        } else if tendon_strain > T::zero() {
            f_toe / (f(3.0).exp() - T::one()) * ((f(3.0) * tendon_strain / e_toe).exp() - T::one())
        } else {
            T::zero()
        }
    }

    /// The force–velocity curve's branch constants at activation `a` and `afl = a·fal`:
    /// (`k`, eccentric-`b` factor `c = (2 + 2/Af)/(Flen − 1)`).
    #[inline]
    fn fv_constants(&self, a: T) -> (T, T) {
        let f = T::from_f64;
        let k = f(0.25) + f(0.75) * a;
        let c = (f(2.0) + f(2.0) / self.af) / (self.flen - T::one());
        (k, c)
    }

    /// Normalised fibre velocity ṽ from the normalised active fibre force
    /// `a_fal_fv = a·fal·fv` (Thelen eqs. 6–7 with linear extrapolation; OpenSim's
    /// `calcdlceN`), in optimal fibre lengths per vmax·s (positive: lengthening).
    pub fn norm_fiber_velocity(&self, a: T, fal: T, a_fal_fv: T) -> T {
        let afl = a * fal;
        let fm = a_fal_fv;
        let (k, c) = self.fv_constants(a);
        let asy_e = afl * self.flen * self.fv_linear_extrap_threshold;
        if fm > T::zero() && fm < asy_e {
            let b = if fm <= afl {
                afl + fm / self.af
            } else {
                c * (afl * self.flen - fm)
            };
            k * (fm - afl) / b
        } else {
            let (fm0, b, db) = if fm <= T::zero() {
                (T::zero(), afl, T::one() / self.af)
            } else {
                (asy_e, c * (afl * self.flen - asy_e), -c)
            };
            let v0 = k * (fm0 - afl) / b;
            let slope = k / b - (k * (fm0 - afl) / (b * b)) * db;
            v0 + slope * (fm - fm0)
        }
    }

    /// The force–velocity multiplier fv ≥ 0 at normalised fibre velocity `v` (the
    /// inverse of [`Self::norm_fiber_velocity`], in closed form on each branch; OpenSim's
    /// `calcfvInv` clamps the same way).
    pub fn force_velocity(&self, a: T, fal: T, v: T) -> T {
        let afl = a * fal;
        let (k, c) = self.fv_constants(a);
        let fm0 = afl * self.flen * self.fv_linear_extrap_threshold;
        // The curve's velocities at its two extrapolation boundaries.
        let v_c = -k; // at F̄ = 0
        let v_e = k * (fm0 - afl) / (c * (afl * self.flen - fm0));
        let fm = if v <= v_c {
            // Below the concentric boundary: the tangent line at F̄ = 0.
            let slope = k / afl + k / (afl * self.af);
            (v - v_c) / slope
        } else if v <= T::zero() {
            // v·(afl + F̄/Af) = k·(F̄ − afl)  ⇒  F̄ = afl·(k + v)/(k − v/Af).
            afl * (k + v) / (k - v / self.af)
        } else if v < v_e {
            // v·c·(afl·Flen − F̄) = k·(F̄ − afl)  ⇒  F̄ = afl·(k + c·Flen·v)/(k + c·v).
            afl * (k + c * self.flen * v) / (k + c * v)
        } else {
            let b = c * (afl * self.flen - fm0);
            let slope = k / b + (k * (fm0 - afl) / (b * b)) * c;
            fm0 + (v - v_e) / slope
        };
        (fm / afl).max(T::zero())
    }

    /// Height of the pennation parallelogram h = lopt·sin φopt (m).
    #[inline]
    pub fn parallelogram_height(&self) -> T {
        self.optimal_fiber_length * self.pennation_angle.sin()
    }

    /// The shortest fibre length lmin (m): `h/sin φmax`, or `0.01·lopt` when φmax = 0.
    #[inline]
    pub fn minimum_fiber_length(&self) -> T {
        if self.maximum_pennation_angle.to_f64() > 1.0e-14 {
            self.parallelogram_height() / self.maximum_pennation_angle.sin()
        } else {
            T::from_f64(0.01) * self.optimal_fiber_length
        }
    }

    /// Pennation angle φ (rad) at fibre length `lce` (m), with its sine and cosine.
    pub fn pennation(&self, fiber_length: T) -> (T, T, T) {
        if self.pennation_angle.to_f64() > f64::EPSILON {
            let sin_max = self.maximum_pennation_angle.sin();
            let phi = if fiber_length > self.minimum_fiber_length() {
                let s = self.parallelogram_height() / fiber_length;
                if s < sin_max {
                    s.asin()
                } else {
                    self.maximum_pennation_angle
                }
            } else {
                self.maximum_pennation_angle
            };
            (phi, phi.sin(), phi.cos())
        } else {
            (T::zero(), T::zero(), T::one())
        }
    }

    /// The fibre length (m) of a rigid tendon at musculotendon length `lmt` (m):
    /// `√(h² + (lMT − lTs)²)`, or lmin when the fibre would be shorter.
    pub fn rigid_fiber_length(&self, mtu_length: T) -> T {
        let along = mtu_length - self.tendon_slack_length;
        let lmin = self.minimum_fiber_length();
        let min_along = lmin * self.maximum_pennation_angle.cos();
        if along >= min_along {
            let h = self.parallelogram_height();
            (h * h + along * along).sqrt()
        } else {
            lmin
        }
    }

    /// The activation as the model uses it: clamped to `[minimum_activation, 1]`.
    #[inline]
    pub fn clamp_activation(&self, a: T) -> T {
        a.max(self.minimum_activation).min(T::one())
    }

    /// ȧ (1/s) for activation `a` and excitation `u` (both dimensionless).
    #[inline]
    pub fn activation_rate(&self, a: T, u: T) -> T {
        let f = T::from_f64;
        let a = self.clamp_activation(a);
        let tau = if u > a {
            self.activation_time_constant * (f(0.5) + f(1.5) * a)
        } else {
            self.deactivation_time_constant / (f(0.5) + f(1.5) * a)
        };
        (u - a) / tau
    }

    /// The muscle with a compliant tendon at activation `a`, fibre length `lce` (m) and
    /// musculotendon length `lmt` (m): forces, and the fibre velocity the force balance
    /// implies (OpenSim's `calcMuscleLengthInfo` + `calcFiberVelocityInfo` +
    /// `calcMuscleDynamicsInfo`).
    pub fn compliant(&self, a: T, fiber_length: T, mtu_length: T) -> HillOutput<T> {
        let a = self.clamp_activation(a);
        let lmin = self.minimum_fiber_length();
        let lce = fiber_length.max(lmin);
        let (phi, _sin, cos) = self.pennation(lce);
        let lt = mtu_length - lce * cos;
        let strain = lt / self.tendon_slack_length - T::one();
        let fse = self.tendon_force_length(strain);
        let ln = lce / self.optimal_fiber_length;
        let fal = self.active_force_length(ln);
        let fpe = self.passive_force_length(ln);
        let a_fal_fv = fse / cos - fpe;
        let afl = (a * fal).max(T::epsilon());
        let mut fv = a_fal_fv / afl;
        let mut v_n = self.norm_fiber_velocity(a, fal.max(T::epsilon() / a), a_fal_fv);
        let clamped = fiber_length <= lmin && v_n <= T::zero();
        if clamped {
            v_n = T::zero();
            fv = T::one();
        }
        let f0 = self.max_isometric_force;
        HillOutput {
            activation: a,
            fiber_length: lce,
            fiber_velocity: v_n * self.max_contraction_velocity * self.optimal_fiber_length,
            norm_fiber_length: ln,
            norm_fiber_velocity: v_n,
            pennation_angle: phi,
            tendon_length: lt,
            tendon_strain: strain,
            tendon_force: fse * f0,
            active_fiber_force: a_fal_fv * f0,
            passive_fiber_force: fpe * f0,
            active_force_length: fal,
            passive_force_length: fpe,
            force_velocity: fv,
            fiber_clamped: clamped,
        }
    }

    /// The muscle with a rigid tendon at activation `a`, musculotendon length `lmt` (m)
    /// and lengthening velocity `vmt` (m/s).
    pub fn rigid(&self, a: T, mtu_length: T, mtu_velocity: T) -> HillOutput<T> {
        let a = self.clamp_activation(a);
        let lce = self.rigid_fiber_length(mtu_length);
        let (phi, _sin, cos) = self.pennation(lce);
        let ln = lce / self.optimal_fiber_length;
        let fal = self.active_force_length(ln).max(T::epsilon());
        let fpe = self.passive_force_length(ln);
        let v = mtu_velocity * cos;
        let v_n = v / (self.max_contraction_velocity * self.optimal_fiber_length);
        let clamped = lce <= self.minimum_fiber_length();
        let fv = if clamped {
            T::zero()
        } else {
            self.force_velocity(a, fal, v_n)
        };
        let f0 = self.max_isometric_force;
        let active = a * fal * fv * f0;
        let passive = fpe * f0;
        HillOutput {
            activation: a,
            fiber_length: lce,
            fiber_velocity: v,
            norm_fiber_length: ln,
            norm_fiber_velocity: v_n,
            pennation_angle: phi,
            tendon_length: self.tendon_slack_length,
            tendon_strain: T::zero(),
            tendon_force: (active + passive) * cos,
            active_fiber_force: active,
            passive_fiber_force: passive,
            active_force_length: fal,
            passive_force_length: fpe,
            force_velocity: fv,
            fiber_clamped: clamped,
        }
    }

    /// The fibre length (m) in equilibrium with the tendon at activation `a`,
    /// musculotendon length `lmt` (m) and velocity `vmt` (m/s), the velocity shared
    /// between fibre and tendon in proportion to their compliances (the heuristic of
    /// OpenSim's `computeInitialFiberEquilibrium`). Solved by bisection on
    /// `(a·fal·fv + fpe)·cos φ = fse` between lmin and the rigid-tendon fibre length
    /// (where the tendon is slack), alternated four times with the velocity split.
    pub fn equilibrium_fiber_length(&self, a: T, mtu_length: T, mtu_velocity: T) -> T {
        let a = self.clamp_activation(a);
        let lmin = self.minimum_fiber_length();
        let lmax = self.rigid_fiber_length(mtu_length);
        if lmax <= lmin {
            return lmin;
        }
        let mut fv = T::one();
        let mut lce = lmax;
        for _ in 0..4 {
            lce = self.bisect_equilibrium(a, mtu_length, fv, lmin, lmax);
            if mtu_velocity == T::zero() {
                break;
            }
            // Stiffnesses (N/m) of the fibre along the tendon and of the tendon, by
            // central differences, and the fibre's share of the MTU velocity.
            let d = (self.optimal_fiber_length * T::from_f64(1.0e-6))
                .max(self.optimal_fiber_length * T::epsilon().sqrt());
            let f_at = |l: T| self.fiber_force_along_tendon(a, l, fv);
            let k_m = (f_at(lce + d) - f_at(lce - d)) / (d + d);
            let strain = |l: T| {
                let (_, _, c) = self.pennation(l);
                (mtu_length - l * c) / self.tendon_slack_length - T::one()
            };
            let k_t = (self.tendon_force_length(strain(lce - d))
                - self.tendon_force_length(strain(lce + d)))
                * self.max_isometric_force
                / (d + d);
            let share = if (k_m + k_t).abs() > T::epsilon() && strain(lce) > T::zero() {
                k_t / (k_m + k_t)
            } else {
                T::one()
            };
            let (_, _, cos) = self.pennation(lce);
            let v_n = mtu_velocity * share * cos
                / (self.max_contraction_velocity * self.optimal_fiber_length);
            let ln = lce / self.optimal_fiber_length;
            fv = self.force_velocity(a, self.active_force_length(ln).max(T::epsilon()), v_n);
        }
        lce
    }

    /// Fibre force along the tendon (N) at fibre length `lce` with multiplier `fv`.
    fn fiber_force_along_tendon(&self, a: T, lce: T, fv: T) -> T {
        let (_, _, cos) = self.pennation(lce);
        let ln = lce / self.optimal_fiber_length;
        (a * self.active_force_length(ln) * fv + self.passive_force_length(ln))
            * cos
            * self.max_isometric_force
    }

    fn bisect_equilibrium(&self, a: T, lmt: T, fv: T, lo: T, hi: T) -> T {
        let err = |l: T| {
            let (_, _, cos) = self.pennation(l);
            let strain = (lmt - l * cos) / self.tendon_slack_length - T::one();
            self.fiber_force_along_tendon(a, l, fv)
                - self.tendon_force_length(strain) * self.max_isometric_force
        };
        let (mut lo, mut hi) = (lo, hi);
        if err(lo) >= T::zero() {
            return lo;
        }
        let half = T::from_f64(0.5);
        for _ in 0..200 {
            let mid = (lo + hi) * half;
            if !(mid > lo && mid < hi) {
                break;
            }
            if err(mid) < T::zero() {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        (lo + hi) * half
    }
}

/// Everything the model computes at one instant (OpenSim's length, velocity and
/// dynamics infos). Forces along the fibre unless stated.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HillOutput<T = f64> {
    /// Activation as used, clamped to `[minimum_activation, 1]` (dimensionless).
    pub activation: T,
    /// Fibre length (m), at least lmin.
    pub fiber_length: T,
    /// Fibre velocity (m/s; positive lengthening).
    pub fiber_velocity: T,
    /// Fibre length over lopt (dimensionless).
    pub norm_fiber_length: T,
    /// Fibre velocity over vmax·lopt (dimensionless).
    pub norm_fiber_velocity: T,
    /// Pennation angle (rad).
    pub pennation_angle: T,
    /// Tendon length (m; lTs with a rigid tendon).
    pub tendon_length: T,
    /// Tendon strain (dimensionless; 0 with a rigid tendon).
    pub tendon_strain: T,
    /// Tendon force (N), the force the muscle exerts.
    pub tendon_force: T,
    /// Active fibre force a·fal·fv·F0 (N).
    pub active_fiber_force: T,
    /// Passive fibre force fpe·F0 (N).
    pub passive_fiber_force: T,
    /// fal (dimensionless).
    pub active_force_length: T,
    /// fpe (dimensionless).
    pub passive_force_length: T,
    /// fv (dimensionless).
    pub force_velocity: T,
    /// True when the fibre is at its minimum length (held, or rigid geometry below it).
    pub fiber_clamped: bool,
}

/// The tendon model.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Tendon {
    /// Elastic tendon; the fibre length is a state.
    Compliant,
    /// Inextensible tendon; the fibre length follows the geometry.
    Rigid,
}

/// What the drive input of a sample is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Drive {
    /// The activation itself, imposed (dimensionless).
    Activation,
    /// The excitation; the activation follows the first-order dynamics.
    Excitation,
}

/// One input sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HillInput<T = f64> {
    /// Time (s).
    pub t: T,
    /// Activation or excitation (dimensionless, 0–1), see [`Drive`].
    pub drive: T,
    /// Musculotendon length (m).
    pub mtu_length: T,
    /// Musculotendon lengthening velocity (m/s).
    pub mtu_velocity: T,
}

impl<T: Real> HillInput<T> {
    fn is_finite(&self) -> bool {
        self.t.is_finite()
            && self.drive.is_finite()
            && self.mtu_length.is_finite()
            && self.mtu_velocity.is_finite()
    }
}

/// Why a Thelen simulation refused a sample or stopped.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum HillError {
    /// A parameter is out of range.
    Params(ParamError),
    /// A sample has a NaN or infinite value.
    NotFinite {
        /// Index of the sample (0 = the first).
        index: u64,
    },
    /// A sample's time is not after the previous one.
    TimeNotIncreasing {
        /// Index of the sample.
        index: u64,
        /// Its time (s).
        t: f64,
        /// The previous time (s).
        previous: f64,
    },
    /// A drive value outside [0, 1].
    DriveOutOfRange {
        /// Index of the sample.
        index: u64,
        /// The value.
        value: f64,
    },
    /// A non-positive musculotendon length.
    LengthNotPositive {
        /// Index of the sample.
        index: u64,
        /// The value (m).
        value: f64,
    },
    /// The given initial fibre length is not positive and finite.
    BadInitialFiberLength {
        /// The value (m).
        value: f64,
    },
    /// The state became non-finite (should not happen; reported, never output).
    Diverged {
        /// Time (s).
        t: f64,
    },
}

impl core::error::Error for HillError {}

impl core::fmt::Display for HillError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match *self {
            HillError::Params(e) => write!(f, "invalid muscle: {e}"),
            HillError::NotFinite { index } => {
                write!(f, "sample {index}: a value is not finite")
            }
            HillError::TimeNotIncreasing { index, t, previous } => write!(
                f,
                "sample {index}: time {t} s is not after the previous sample's {previous} s"
            ),
            HillError::DriveOutOfRange { index, value } => write!(
                f,
                "sample {index}: activation/excitation {value} is outside [0, 1]"
            ),
            HillError::LengthNotPositive { index, value } => write!(
                f,
                "sample {index}: musculotendon length {value} m is not positive"
            ),
            HillError::BadInitialFiberLength { value } => {
                write!(
                    f,
                    "initial fibre length {value} m is not positive and finite"
                )
            }
            HillError::Diverged { t } => {
                write!(f, "the muscle state became non-finite at t = {t} s")
            }
        }
    }
}

/// Counters of a run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct HillStats {
    /// Samples processed.
    pub samples: u64,
    /// RK4 steps taken (after stiffness splitting).
    pub rk4_steps: u64,
    /// Substeps that were split because the fibre ODE was stiff there.
    pub stiff_splits: u64,
    /// Substeps still stiffer than the split limit allows (taken with the limit).
    pub stiffness_limit_reached: u64,
    /// Times the fibre length was brought back into `[lmin, lMT]`.
    pub fiber_length_clamps: u64,
}

/// A running Thelen 2003 simulation fed one input sample at a time (no allocation).
#[derive(Debug, Clone)]
pub struct ThelenSimulator<T: Real = f64> {
    params: ThelenParams<T>,
    tendon: Tendon,
    drive: Drive,
    max_substep: T,
    last: HillInput<T>,
    activation: T,
    fiber_length: T,
    index: u64,
    stats: HillStats,
}

impl<T: Real> ThelenSimulator<T> {
    /// The default largest substep (s): 0.1 ms, which keeps RK4 within 1e-5 of its
    /// converged result on the OpenSim reference cases.
    pub fn default_max_substep() -> T {
        T::from_f64(1.0e-4)
    }

    /// Starts at the first sample. The activation starts at the first sample's drive;
    /// the fibre length (compliant tendon) at `initial_fiber_length` (m) or, when `None`,
    /// at equilibrium ([`ThelenParams::equilibrium_fiber_length`]).
    pub fn new(
        params: &ThelenParams<T>,
        tendon: Tendon,
        drive: Drive,
        first: HillInput<T>,
        initial_fiber_length: Option<T>,
    ) -> Result<Self, HillError> {
        params.validate().map_err(HillError::Params)?;
        check_sample(&first, 0)?;
        let a0 = first.drive;
        let lce0 = match (tendon, initial_fiber_length) {
            (Tendon::Rigid, _) => params.rigid_fiber_length(first.mtu_length),
            (Tendon::Compliant, Some(l)) => {
                if !(l.is_finite() && l > T::zero()) {
                    return Err(HillError::BadInitialFiberLength { value: l.to_f64() });
                }
                l
            }
            (Tendon::Compliant, None) => {
                params.equilibrium_fiber_length(a0, first.mtu_length, first.mtu_velocity)
            }
        };
        Ok(ThelenSimulator {
            params: *params,
            tendon,
            drive,
            max_substep: Self::default_max_substep(),
            last: first,
            activation: a0,
            fiber_length: lce0,
            index: 0,
            stats: HillStats {
                samples: 1,
                ..HillStats::default()
            },
        })
    }

    /// Sets the largest substep (s); values that are not positive and finite are
    /// ignored.
    pub fn set_max_substep(&mut self, h: T) {
        if h.is_finite() && h > T::zero() {
            self.max_substep = h;
        }
    }

    /// The largest substep (s).
    pub fn max_substep(&self) -> T {
        self.max_substep
    }

    /// The counters so far.
    pub fn stats(&self) -> HillStats {
        self.stats
    }

    /// The model's output at the current (last) sample.
    pub fn output(&self) -> HillOutput<T> {
        let s = &self.last;
        let a = match self.drive {
            Drive::Activation => s.drive,
            Drive::Excitation => self.activation,
        };
        match self.tendon {
            Tendon::Compliant => self.params.compliant(a, self.fiber_length, s.mtu_length),
            Tendon::Rigid => self.params.rigid(a, s.mtu_length, s.mtu_velocity),
        }
    }

    /// The activation state (dimensionless; the imposed one in [`Drive::Activation`]).
    pub fn activation(&self) -> T {
        match self.drive {
            Drive::Activation => self.last.drive,
            Drive::Excitation => self.activation,
        }
    }

    /// Advances to the next sample and returns the output there.
    pub fn advance(&mut self, next: HillInput<T>) -> Result<HillOutput<T>, HillError> {
        let index = self.index + 1;
        check_sample(&next, index)?;
        if !(next.t > self.last.t) {
            return Err(HillError::TimeNotIncreasing {
                index,
                t: next.t.to_f64(),
                previous: self.last.t.to_f64(),
            });
        }
        let prev = self.last;
        let big_h = next.t - prev.t;
        let ratio = (big_h / self.max_substep).to_f64();
        // ratio is finite and > 0; the cast saturates. The bound keeps one call's work
        // finite whatever the gap between samples.
        let n = (libm::ceil(ratio).max(1.0) as u64).min(MAX_SUBSTEPS_PER_SAMPLE);
        let h = big_h / T::from_f64(n as f64);
        let needs_fiber = self.tendon == Tendon::Compliant;
        let needs_act = self.drive == Drive::Excitation;
        if needs_fiber || needs_act {
            for i in 0..n {
                let t0 = prev.t + h * T::from_f64(i as f64);
                self.substep(&prev, &next, t0, h);
            }
        }
        if !(self.activation.is_finite() && self.fiber_length.is_finite()) {
            return Err(HillError::Diverged { t: next.t.to_f64() });
        }
        self.last = next;
        self.index = index;
        self.stats.samples += 1;
        Ok(self.output())
    }

    /// The interpolated inputs at `t` between samples `p` and `q`: (drive, lMT).
    fn inputs_at(p: &HillInput<T>, q: &HillInput<T>, t: T) -> (T, T) {
        let big_h = q.t - p.t;
        let s = ((t - p.t) / big_h).max(T::zero()).min(T::one());
        let drive = p.drive + (q.drive - p.drive) * s;
        let one = T::one();
        let two = T::from_f64(2.0);
        let three = T::from_f64(3.0);
        let s2 = s * s;
        let s3 = s2 * s;
        let h00 = two * s3 - three * s2 + one;
        let h10 = s3 - two * s2 + s;
        let h01 = three * s2 - two * s3;
        let h11 = s3 - s2;
        let l = h00 * p.mtu_length
            + h10 * big_h * p.mtu_velocity
            + h01 * q.mtu_length
            + h11 * big_h * q.mtu_velocity;
        (drive, l)
    }

    /// (ȧ, dlce/dt) at time `t` and state `(a, lce)`.
    fn rates(&self, p: &HillInput<T>, q: &HillInput<T>, t: T, a: T, lce: T) -> (T, T) {
        let (drive, lmt) = Self::inputs_at(p, q, t);
        let (a_dot, a_use) = match self.drive {
            Drive::Excitation => (self.params.activation_rate(a, drive), a),
            Drive::Activation => (T::zero(), drive),
        };
        let l_dot = match self.tendon {
            Tendon::Compliant => self.params.compliant(a_use, lce, lmt).fiber_velocity,
            Tendon::Rigid => T::zero(),
        };
        (a_dot, l_dot)
    }

    /// The compliant muscle at time `t` and the current state.
    fn compliant_now(&self, p: &HillInput<T>, q: &HillInput<T>, t: T) -> HillOutput<T> {
        let (drive, lmt) = Self::inputs_at(p, q, t);
        let a = match self.drive {
            Drive::Excitation => self.activation,
            Drive::Activation => drive,
        };
        self.params.compliant(a, self.fiber_length, lmt)
    }

    fn substep(&mut self, p: &HillInput<T>, q: &HillInput<T>, t0: T, h: T) {
        let mut parts: u32 = 1;
        let now = match self.tendon {
            Tendon::Compliant => Some(self.compliant_now(p, q, t0)),
            Tendon::Rigid => None,
        };
        // A fibre held at lmin has velocity 0 while its neighbour above lmin shortens:
        // that jump is not stiffness, and probing it would split every substep to the
        // limit. So only a free fibre is probed.
        if let Some(o) = now.filter(|o| !o.fiber_clamped) {
            // Local stiffness of the fibre ODE by a one-sided difference.
            let d = self.params.optimal_fiber_length * T::epsilon().sqrt();
            let v0 = o.fiber_velocity;
            let (_, v1) = self.rates(p, q, t0, self.activation, self.fiber_length + d);
            let j = ((v1 - v0) / d).abs();
            let hj = (h * j).to_f64();
            if hj.is_finite() && hj > 2.0 {
                let want = libm::ceil(hj / 2.0);
                if want > f64::from(MAX_STIFF_SPLITS) {
                    parts = MAX_STIFF_SPLITS;
                    self.stats.stiffness_limit_reached += 1;
                } else {
                    parts = want as u32;
                }
                self.stats.stiff_splits += 1;
            }
        }
        let hp = h / T::from_f64(f64::from(parts));
        let half = T::from_f64(0.5);
        let sixth = T::from_f64(1.0 / 6.0);
        let two = T::from_f64(2.0);
        for k in 0..parts {
            let t = t0 + hp * T::from_f64(f64::from(k));
            let (a, l) = (self.activation, self.fiber_length);
            let (ka1, kl1) = self.rates(p, q, t, a, l);
            let (ka2, kl2) = self.rates(
                p,
                q,
                t + hp * half,
                a + hp * half * ka1,
                l + hp * half * kl1,
            );
            let (ka3, kl3) = self.rates(
                p,
                q,
                t + hp * half,
                a + hp * half * ka2,
                l + hp * half * kl2,
            );
            let (ka4, kl4) = self.rates(p, q, t + hp, a + hp * ka3, l + hp * kl3);
            self.activation = a + hp * sixth * (ka1 + two * ka2 + two * ka3 + ka4);
            let mut l_new = l + hp * sixth * (kl1 + two * kl2 + two * kl3 + kl4);
            if self.tendon == Tendon::Compliant {
                let (_, lmt) = Self::inputs_at(p, q, t + hp);
                let lmin = self.params.minimum_fiber_length();
                let lmax = lmt.max(lmin);
                // NaN compares false and stays NaN: `advance` reports it as diverged.
                if l_new < lmin || l_new > lmax {
                    l_new = if l_new > lmax { lmax } else { lmin };
                    self.stats.fiber_length_clamps += 1;
                }
            }
            self.fiber_length = l_new;
            self.stats.rk4_steps += 1;
        }
    }
}

fn check_sample<T: Real>(s: &HillInput<T>, index: u64) -> Result<(), HillError> {
    if !s.is_finite() {
        return Err(HillError::NotFinite { index });
    }
    if s.drive < T::zero() || s.drive > T::one() {
        return Err(HillError::DriveOutOfRange {
            index,
            value: s.drive.to_f64(),
        });
    }
    if !(s.mtu_length > T::zero()) {
        return Err(HillError::LengthNotPositive {
            index,
            value: s.mtu_length.to_f64(),
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p() -> ThelenParams<f64> {
        ThelenParams::new(1000.0, 0.1, 0.2, 0.0)
    }

    #[test]
    fn curves_hand_values() {
        let m = p();
        assert_eq!(m.active_force_length(1.0), 1.0);
        assert!((m.active_force_length(1.5) - (-0.25f64 / 0.45).exp()).abs() < 1e-15);
        assert_eq!(m.passive_force_length(0.9), 0.0);
        // At l̃ = 1 + FmaxMuscleStrain the passive force is F0.
        assert!((m.passive_force_length(1.6) - 1.0).abs() < 1e-12);
        // Tendon: F0 at e0, 0.33 at the toe, continuous there.
        assert!((m.tendon_force_length(0.04) - 1.0).abs() < 1e-12);
        let et = m.toe_strain();
        assert!((et - 0.609 * 0.04).abs() < 1e-4);
        assert!((m.tendon_force_length(et) - 0.33).abs() < 1e-12);
        assert!((m.tendon_force_length(et + 1e-12) - 0.33).abs() < 1e-9);
        assert_eq!(m.tendon_force_length(-0.01), 0.0);
    }

    #[test]
    fn force_velocity_inverse_round_trips_on_every_branch() {
        let m = p();
        for &a in &[0.01, 0.2, 0.7, 1.0] {
            for &fal in &[0.3, 1.0] {
                let afl = a * fal;
                for i in -40..=60 {
                    let fbar = afl * f64::from(i) * 0.03; // −1.2·afl … 1.8·afl
                    let v = m.norm_fiber_velocity(a, fal, fbar);
                    let fv = m.force_velocity(a, fal, v);
                    let want = (fbar / afl).max(0.0);
                    assert!(
                        (fv - want).abs() < 1e-10,
                        "a {a} fal {fal} F̄ {fbar}: {fv} vs {want}"
                    );
                }
            }
        }
        // Isometric: fv = 1 at v = 0; the velocity curve is monotone.
        assert!((m.force_velocity(0.5, 1.0, 0.0) - 1.0).abs() < 1e-14);
    }

    #[test]
    fn rigid_isometric_at_optimum_gives_activation_times_f0() {
        let m = ThelenParams::new(1000.0, 0.1, 0.2, 0.3);
        let lmt = 0.2 + 0.1 * 0.3f64.cos();
        let o = m.rigid(0.5, lmt, 0.0);
        assert!((o.fiber_length - 0.1).abs() < 1e-12);
        assert!((o.pennation_angle - 0.3).abs() < 1e-12);
        assert!((o.tendon_force - 500.0 * 0.3f64.cos()).abs() < 1e-9);
        // Activation is clamped at the minimum.
        assert!((m.rigid(0.0, lmt, 0.0).activation - 0.01).abs() < 1e-15);
    }

    #[test]
    fn compliant_equilibrium_balances_forces() {
        let m = ThelenParams::new(800.0, 0.09, 0.25, 0.35);
        let lmt = 0.25 * 1.02 + 0.09 * 0.35f64.cos();
        let l = m.equilibrium_fiber_length(0.6, lmt, 0.0);
        let o = m.compliant(0.6, l, lmt);
        assert!(o.fiber_velocity.abs() < 1e-6, "{o:?}");
        let along = (o.active_fiber_force + o.passive_fiber_force) * o.pennation_angle.cos();
        assert!((along - o.tendon_force).abs() < 1e-6);
    }

    #[test]
    fn activation_rate_matches_opensim_form() {
        let m = p();
        // Rising from 0.2 to 1: τ = 0.015·(0.5 + 0.3).
        assert!((m.activation_rate(0.2, 1.0) - 0.8 / (0.015 * 0.8)).abs() < 1e-9);
        // Falling from 0.6 to 0: τ = 0.05/(0.5 + 0.9).
        assert!((m.activation_rate(0.6, 0.0) + 0.6 / (0.05 / 1.4)).abs() < 1e-9);
        // The state is clamped to 0.01 in the rate.
        assert!((m.activation_rate(0.0, 0.0) + 0.01 / (0.05 / 0.515)).abs() < 1e-12);
    }

    #[test]
    fn validation_names_the_field() {
        let mut m = p();
        m.flen = 1.0;
        assert_eq!(m.validate().unwrap_err().field, "flen");
        let mut m = p();
        m.minimum_activation = 0.0;
        assert_eq!(m.validate().unwrap_err().field, "minimum_activation");
        assert!(p().validate().is_ok());
    }
}
