//! Forward-mode dual numbers implementing the core's [`Real`] trait, so that the core's
//! fixed-step knee simulation differentiates itself exactly (no finite differences).
//!
//! A [`Dual<K>`] carries a value and `K` partial derivatives. Every arithmetic
//! operation and every function of [`Real`] applies the chain rule, so running
//! [`myostim_core::knee::simulate`] in `Dual<K>` with `K` seeded inputs gives the exact
//! derivatives of the discrete simulation (RK4 steps, pulse splits and all) with respect
//! to those inputs. Comparisons look at the value only: a branch of the model (the sign
//! of the CE strain-rate numerator, the slack reset, the `max` in the torque) takes the
//! same path as the `f64` run and differentiates the branch it took.
//!
//! `|x|` at exactly 0 and the kinks of `max`/`min` get the derivative of the branch the
//! code takes (a subgradient); the simulation only meets them on sets of measure zero.
//!
//! A dual also knows whether its derivatives can be non-zero: operations on constants
//! then cost what `f64` costs. In the simulation everything is constant until the
//! first pulse of a seeded sample, so a run seeded with late samples is cheap until
//! they start.

use core::ops::{Add, AddAssign, Div, Mul, MulAssign, Neg, Sub, SubAssign};

use myostim_core::Real;

/// A value and `K` partial derivatives.
#[derive(Clone, Copy, Debug)]
pub struct Dual<const K: usize> {
    /// The value.
    pub v: f64,
    /// The partial derivatives with respect to the `K` seeded inputs.
    pub d: [f64; K],
    /// False when every derivative is known to be 0.
    nz: bool,
}

impl<const K: usize> Dual<K> {
    /// A constant (all derivatives 0).
    #[inline(always)]
    pub fn constant(v: f64) -> Self {
        Dual {
            v,
            d: [0.0; K],
            nz: false,
        }
    }

    /// An input: value `v`, derivative 1 with respect to input `i` (`i < K`; an `i` out
    /// of range gives a constant).
    #[inline(always)]
    pub fn variable(v: f64, i: usize) -> Self {
        let mut d = [0.0; K];
        let nz = match d.get_mut(i) {
            Some(x) => {
                *x = 1.0;
                true
            }
            None => false,
        };
        Dual { v, d, nz }
    }

    /// `f(v)` with derivative `df = f'(v)`.
    #[inline(always)]
    fn chain(self, f: f64, df: f64) -> Self {
        let mut d = self.d;
        if self.nz {
            for x in &mut d {
                *x *= df;
            }
        }
        Dual {
            v: f,
            d,
            nz: self.nz,
        }
    }
}

impl<const K: usize> PartialEq for Dual<K> {
    #[inline(always)]
    fn eq(&self, other: &Self) -> bool {
        self.v == other.v
    }
}

impl<const K: usize> PartialOrd for Dual<K> {
    #[inline(always)]
    fn partial_cmp(&self, other: &Self) -> Option<core::cmp::Ordering> {
        self.v.partial_cmp(&other.v)
    }
}

impl<const K: usize> Add for Dual<K> {
    type Output = Self;
    #[inline(always)]
    fn add(mut self, o: Self) -> Self {
        self.v += o.v;
        if o.nz {
            if self.nz {
                for (a, b) in self.d.iter_mut().zip(o.d) {
                    *a += b;
                }
            } else {
                self.d = o.d;
                self.nz = true;
            }
        }
        self
    }
}

impl<const K: usize> Sub for Dual<K> {
    type Output = Self;
    #[inline(always)]
    fn sub(mut self, o: Self) -> Self {
        self.v -= o.v;
        if o.nz {
            if self.nz {
                for (a, b) in self.d.iter_mut().zip(o.d) {
                    *a -= b;
                }
            } else {
                for (a, b) in self.d.iter_mut().zip(o.d) {
                    *a = -b;
                }
                self.nz = true;
            }
        }
        self
    }
}

impl<const K: usize> Mul for Dual<K> {
    type Output = Self;
    #[inline(always)]
    fn mul(self, o: Self) -> Self {
        let v = self.v * o.v;
        match (self.nz, o.nz) {
            (false, false) => Dual::constant(v),
            (true, false) => self.chain(v, o.v),
            (false, true) => o.chain(v, self.v),
            (true, true) => {
                let mut d = [0.0; K];
                for ((r, a), b) in d.iter_mut().zip(self.d).zip(o.d) {
                    *r = a * o.v + self.v * b;
                }
                Dual { v, d, nz: true }
            }
        }
    }
}

impl<const K: usize> Div for Dual<K> {
    type Output = Self;
    #[inline(always)]
    fn div(self, o: Self) -> Self {
        // The value as f64 computes it, so that a dual run's values are the f64 run's.
        let v = self.v / o.v;
        if !o.nz {
            return self.chain(v, 1.0 / o.v);
        }
        let inv = 1.0 / o.v;
        let mut d = [0.0; K];
        for ((r, a), b) in d.iter_mut().zip(self.d).zip(o.d) {
            *r = (a - v * b) * inv;
        }
        Dual { v, d, nz: true }
    }
}

impl<const K: usize> Neg for Dual<K> {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        self.chain(-self.v, -1.0)
    }
}

impl<const K: usize> AddAssign for Dual<K> {
    #[inline(always)]
    fn add_assign(&mut self, o: Self) {
        *self = *self + o;
    }
}

impl<const K: usize> SubAssign for Dual<K> {
    #[inline(always)]
    fn sub_assign(&mut self, o: Self) {
        *self = *self - o;
    }
}

impl<const K: usize> MulAssign for Dual<K> {
    #[inline(always)]
    fn mul_assign(&mut self, o: Self) {
        *self = *self * o;
    }
}

impl<const K: usize> Real for Dual<K> {
    #[inline(always)]
    fn from_f64(x: f64) -> Self {
        Dual::constant(x)
    }
    #[inline(always)]
    fn to_f64(self) -> f64 {
        self.v
    }
    #[inline(always)]
    fn exp(self) -> Self {
        let e = libm::exp(self.v);
        self.chain(e, e)
    }
    #[inline(always)]
    fn sin(self) -> Self {
        self.chain(libm::sin(self.v), libm::cos(self.v))
    }
    #[inline(always)]
    fn cos(self) -> Self {
        self.chain(libm::cos(self.v), -libm::sin(self.v))
    }
    #[inline(always)]
    fn abs(self) -> Self {
        if self.v < 0.0 {
            -self
        } else {
            self
        }
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        let s = libm::sqrt(self.v);
        // d√x = 1/(2√x); at 0 the derivative is infinite, reported as such.
        self.chain(s, 0.5 / s)
    }
    #[inline(always)]
    fn is_finite(self) -> bool {
        self.v.is_finite() && (!self.nz || self.d.iter().all(|x| x.is_finite()))
    }
    #[inline(always)]
    fn ln(self) -> Self {
        self.chain(libm::log(self.v), 1.0 / self.v)
    }
    #[inline(always)]
    fn tanh(self) -> Self {
        let t = libm::tanh(self.v);
        self.chain(t, 1.0 - t * t)
    }
    #[inline(always)]
    fn asin(self) -> Self {
        // d asin x = 1/√(1 − x²); infinite at ±1, reported as such.
        self.chain(libm::asin(self.v), 1.0 / libm::sqrt(1.0 - self.v * self.v))
    }
    #[inline(always)]
    fn epsilon() -> Self {
        Dual::constant(f64::EPSILON)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn derivatives_of_elementary_functions_match_analytic_ones() {
        let x = Dual::<2>::variable(0.7, 0);
        let y = Dual::<2>::variable(-1.3, 1);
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
        // Values exactly as the f64 code computes them.
        assert_eq!(x.ln().v, <f64 as Real>::ln(0.7));
        assert_eq!(x.tanh().v, <f64 as Real>::tanh(0.7));
        assert_eq!(x.asin().v, <f64 as Real>::asin(0.7));
    }

    type D = Dual<2>;

    fn fd(f: impl Fn(f64) -> f64, x: f64) -> f64 {
        let h = 1e-6 * x.abs().max(1.0);
        (f(x + h) - f(x - h)) / (2.0 * h)
    }

    #[test]
    fn derivatives_of_every_operation_match_central_differences() {
        // f(x, y) built from every operation of the trait; ∂f/∂x against a central
        // difference, tolerance 1e-7 relative.
        fn f<T: Real>(x: T, y: T) -> T {
            let mut a = (x * y).exp() / (x + T::from_f64(3.0)) - y.sin() * x.cos();
            a += x.abs().sqrt() * -y;
            a -= (x - y).abs();
            a *= T::from_f64(1.5);
            a
        }
        for &(x, y) in &[(0.3, -0.7), (1.2, 0.4), (-0.5, 2.0)] {
            let r = f(D::variable(x, 0), D::variable(y, 1));
            assert!((r.v - f(x, y)).abs() < 1e-14);
            let dx = fd(|x| f(x, y), x);
            let dy = fd(|y| f(x, y), y);
            assert!(
                (r.d[0] - dx).abs() < 1e-7 * dx.abs().max(1.0),
                "{} {dx}",
                r.d[0]
            );
            assert!(
                (r.d[1] - dy).abs() < 1e-7 * dy.abs().max(1.0),
                "{} {dy}",
                r.d[1]
            );
        }
    }

    #[test]
    fn comparisons_use_the_value() {
        let a = D::variable(1.0, 0);
        let b = D::constant(1.0);
        assert!(a == b);
        assert!(D::constant(0.5) < a);
        let mut nan = D::variable(1.0, 0);
        nan.d[1] = f64::NAN;
        assert!(!nan.is_finite());
    }

    #[test]
    fn constants_stay_constants_and_mix_exactly_with_variables() {
        let c = D::constant(2.0) * D::constant(3.0) - D::constant(1.0);
        assert!(!c.nz && c.v == 5.0 && c.d == [0.0; 2]);
        let x = D::variable(0.5, 1);
        let y = D::constant(4.0) - x / D::constant(2.0) + c * x;
        assert_eq!((y.v, y.d), (4.0 - 0.25 + 2.5, [0.0, -0.5 + 5.0]));
        let z = D::constant(1.0) / x;
        assert_eq!(z.d, [0.0, -4.0]);
        assert!((-x).nz && !(-c).nz);
    }
}
