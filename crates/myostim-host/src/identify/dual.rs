//! Forward-mode dual numbers: exact first derivatives of the core's fixed-step
//! simulation with respect to a few model parameters.
//!
//! `Dual<N>` carries a value and its gradient with respect to `N` seeded inputs. It
//! implements the core's [`Real`] trait, so the core's knee simulation (RK4 split at
//! pulses) runs on it unchanged and every output carries d(output)/d(parameter),
//! propagated through the same sequence of operations as the `f64` run: these are the
//! derivatives of the discrete simulation itself, not of the continuous model, and
//! they need no step size (unlike finite differences).
//!
//! Comparisons (`<`, `==`) look at the value only, so every branch (Πc phases, the
//! sign in the CE strain-rate denominator, the slack reset) is taken as in the `f64`
//! run; at a branch the derivative is that of the branch taken.

use core::ops::{Add, AddAssign, Div, Mul, MulAssign, Neg, Sub, SubAssign};

use myostim_core::Real;

/// A value and its derivatives with respect to `N` inputs.
#[derive(Debug, Clone, Copy)]
pub struct Dual<const N: usize> {
    /// The value.
    pub v: f64,
    /// d(value)/d(input i).
    pub d: [f64; N],
}

impl<const N: usize> Dual<N> {
    /// A constant (zero derivatives).
    pub fn constant(v: f64) -> Self {
        Dual { v, d: [0.0; N] }
    }

    /// Input `i` with value `v` (derivative 1 with respect to itself).
    pub fn input(v: f64, i: usize) -> Self {
        let mut d = [0.0; N];
        if let Some(s) = d.get_mut(i) {
            *s = 1.0;
        }
        Dual { v, d }
    }

    #[inline]
    fn chain(self, v: f64, dv: f64) -> Self {
        let mut d = self.d;
        for x in &mut d {
            *x *= dv;
        }
        Dual { v, d }
    }
}

impl<const N: usize> PartialEq for Dual<N> {
    fn eq(&self, other: &Self) -> bool {
        self.v == other.v
    }
}

impl<const N: usize> PartialOrd for Dual<N> {
    fn partial_cmp(&self, other: &Self) -> Option<core::cmp::Ordering> {
        self.v.partial_cmp(&other.v)
    }
}

impl<const N: usize> Add for Dual<N> {
    type Output = Self;
    #[inline]
    fn add(mut self, o: Self) -> Self {
        self.v += o.v;
        for (a, b) in self.d.iter_mut().zip(o.d) {
            *a += b;
        }
        self
    }
}

impl<const N: usize> Sub for Dual<N> {
    type Output = Self;
    #[inline]
    fn sub(mut self, o: Self) -> Self {
        self.v -= o.v;
        for (a, b) in self.d.iter_mut().zip(o.d) {
            *a -= b;
        }
        self
    }
}

impl<const N: usize> Mul for Dual<N> {
    type Output = Self;
    #[inline]
    fn mul(self, o: Self) -> Self {
        let mut d = [0.0; N];
        for (i, x) in d.iter_mut().enumerate() {
            *x = self.d[i] * o.v + self.v * o.d[i];
        }
        Dual { v: self.v * o.v, d }
    }
}

impl<const N: usize> Div for Dual<N> {
    type Output = Self;
    #[inline]
    fn div(self, o: Self) -> Self {
        let v = self.v / o.v;
        let mut d = [0.0; N];
        for (i, x) in d.iter_mut().enumerate() {
            *x = (self.d[i] - v * o.d[i]) / o.v;
        }
        Dual { v, d }
    }
}

impl<const N: usize> Neg for Dual<N> {
    type Output = Self;
    #[inline]
    fn neg(self) -> Self {
        self.chain(-self.v, -1.0)
    }
}

impl<const N: usize> AddAssign for Dual<N> {
    fn add_assign(&mut self, o: Self) {
        *self = *self + o;
    }
}

impl<const N: usize> SubAssign for Dual<N> {
    fn sub_assign(&mut self, o: Self) {
        *self = *self - o;
    }
}

impl<const N: usize> MulAssign for Dual<N> {
    fn mul_assign(&mut self, o: Self) {
        *self = *self * o;
    }
}

impl<const N: usize> Real for Dual<N> {
    fn from_f64(x: f64) -> Self {
        Dual::constant(x)
    }
    fn to_f64(self) -> f64 {
        self.v
    }
    fn exp(self) -> Self {
        let e = libm_exp(self.v);
        self.chain(e, e)
    }
    fn sin(self) -> Self {
        self.chain(<f64 as Real>::sin(self.v), <f64 as Real>::cos(self.v))
    }
    fn cos(self) -> Self {
        self.chain(<f64 as Real>::cos(self.v), -<f64 as Real>::sin(self.v))
    }
    fn abs(self) -> Self {
        // The value is |v| exactly, as libm's fabs.
        if self.v < 0.0 {
            -self
        } else {
            self
        }
    }
    fn sqrt(self) -> Self {
        let s = <f64 as Real>::sqrt(self.v);
        // At 0 the derivative is infinite; report 0 rather than NaN (sqrt only appears
        // in the core's reporting paths, never on a parameter's path to the output).
        let ds = if s > 0.0 { 0.5 / s } else { 0.0 };
        self.chain(s, ds)
    }
    fn is_finite(self) -> bool {
        self.v.is_finite() && self.d.iter().all(|x| x.is_finite())
    }
    fn ln(self) -> Self {
        self.chain(<f64 as Real>::ln(self.v), 1.0 / self.v)
    }
    fn tanh(self) -> Self {
        let t = <f64 as Real>::tanh(self.v);
        self.chain(t, 1.0 - t * t)
    }
    fn asin(self) -> Self {
        let d = 1.0 - self.v * self.v;
        // At ±1 the derivative is infinite; as for sqrt, report 0 rather than NaN.
        let ds = if d > 0.0 {
            1.0 / <f64 as Real>::sqrt(d)
        } else {
            0.0
        };
        self.chain(<f64 as Real>::asin(self.v), ds)
    }
    fn epsilon() -> Self {
        Dual::constant(f64::EPSILON)
    }
}

/// `exp` with the same bits as the core's `f64` (which goes through libm). With sin,
/// cos and sqrt also taken from the `f64` implementation, the value of a dual run
/// equals the plain `f64` run's bit for bit (tested in `sim`).
#[inline]
fn libm_exp(x: f64) -> f64 {
    <f64 as Real>::exp(x)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn derivatives_of_elementary_functions_match_analytic_ones() {
        let x = Dual::<2>::input(0.7, 0);
        let y = Dual::<2>::input(-1.3, 1);
        let f = (x * y).exp() / (x + Dual::constant(2.0)) - y.sin() * x.cos();
        let (xv, yv) = (0.7f64, -1.3f64);
        let dfdx = yv * (xv * yv).exp() / (xv + 2.0) - (xv * yv).exp() / (xv + 2.0).powi(2)
            + yv.sin() * xv.sin();
        let dfdy = xv * (xv * yv).exp() / (xv + 2.0) - yv.cos() * xv.cos();
        assert!((f.d[0] - dfdx).abs() < 1e-14, "{} vs {dfdx}", f.d[0]);
        assert!((f.d[1] - dfdy).abs() < 1e-14, "{} vs {dfdy}", f.d[1]);
        assert_eq!(y.abs().d[1], -1.0);
        assert!((x.sqrt().d[0] - 0.5 / 0.7f64.sqrt()).abs() < 1e-15);
        // ln, tanh, asin: against their analytic derivatives at 0.7.
        assert!((x.ln().d[0] - 1.0 / 0.7).abs() < 1e-14);
        assert!((x.tanh().d[0] - (1.0 - 0.7f64.tanh().powi(2))).abs() < 1e-14);
        assert!((x.asin().d[0] - 1.0 / (1.0 - 0.49f64).sqrt()).abs() < 1e-14);
        assert_eq!(x.ln().v, 0.7f64.ln());
    }
}
