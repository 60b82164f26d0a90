//! The fast path for CF1–CF3: a dual semismooth Newton method for one frame's QP.
//!
//! CF1–CF3 are separable, strictly convex QPs with box bounds and m (= 3) equality rows:
//!
//! ```text
//! min Σ_i ½·h_i·x_i²   s.t.   Σ_i A_i·x_i = b,   l_i ≤ x_i ≤ u_i
//! ```
//!
//! with `x = [a, To]`, `h_i = 2·w_i`, `A_i` the column of x_i in the torque equalities
//! (`r_jk·c_j` for a muscle, the unit vector `e_k` for orthosis torque k) and `b` the
//! net moments less the unscaled passive torque (N·m). For multipliers λ ∈ Rᵐ (one per
//! joint, cost per N·m) the Lagrangian is minimised over the box in closed form,
//! `x_i(λ) = clamp(A_iᵀλ / h_i, l_i, u_i)`, and the dual function
//! `g(λ) = Σ_i (½h_i·x_i(λ)² − A_iᵀλ·x_i(λ)) + λᵀb` is concave, once differentiable,
//! with gradient `b − A·x(λ)`. Its maximiser solves the m×m piecewise-linear system
//! `A·x(λ) = b`; Newton's method on it uses the generalised Jacobian
//! `H = Σ_{i free} A_i·A_iᵀ / h_i` (the free variables are those strictly inside their
//! box), with an Armijo backtracking line search on g.
//!
//! Certificate: x(λ) satisfies stationarity, the box and complementary slackness by
//! construction, so it is the optimum as soon as the equality residual is zero; the
//! method reports success only when `‖A·x(λ) − b‖∞ ≤ 1e-10·(1 + ‖b‖∞)` N·m. Anything
//! else (a weight h_i ≤ 0 on a variable with a non-degenerate box, no convergence in
//! [`MAX_NEWTON`] steps — which is what an infeasible frame produces, its λ running
//! off — or a non-finite number) returns `None` and the caller falls back to Clarabel,
//! which certifies infeasibility or solves. The previous frame's certified λ warm-starts
//! the next. A step without ascent is never taken: the ridge is raised instead.

use crate::linalg::spd_solve;

/// Newton steps before giving up (the caller then runs Clarabel).
pub const MAX_NEWTON: u32 = 40;

/// The dual Newton solver with its warm start and work buffers.
#[derive(Debug, Clone)]
pub struct DualNewton {
    m: usize,
    /// The last certified multipliers (warm start), one per equality row.
    lambda: Vec<f64>,
    trial: Vec<f64>,
    base: Vec<f64>,
    residual: Vec<f64>,
    step: Vec<f64>,
    /// The Newton system H·d = residual: H's lower triangle, row-major.
    hess: Vec<f64>,
}

/// One problem in the dense form above. Columns are stored row-major per variable:
/// `cols[i*m + k]` is A_ki.
#[derive(Debug)]
pub struct SeparableQp<'a> {
    pub h: &'a [f64],
    pub cols: &'a [f64],
    pub b: &'a [f64],
    pub lower: &'a [f64],
    pub upper: &'a [f64],
}

impl DualNewton {
    /// A solver for `m` equality rows, warm start λ = 0.
    pub fn new(m: usize) -> Self {
        DualNewton {
            m,
            lambda: vec![0.0; m],
            trial: vec![0.0; m],
            base: vec![0.0; m],
            residual: vec![0.0; m],
            step: vec![0.0; m],
            hess: vec![0.0; m * m],
        }
    }

    /// Solves `qp` into `x`, returning the Newton steps taken, or `None` when the
    /// optimum is not certified (the warm start is then left as it was).
    pub fn solve(&mut self, qp: &SeparableQp<'_>, x: &mut [f64]) -> Option<u32> {
        let m = self.m;
        let n = qp.h.len();
        for i in 0..n {
            if !(qp.h[i] > 0.0 && qp.h[i].is_finite()) && qp.lower[i] < qp.upper[i] {
                return None;
            }
        }
        let bscale = qp.b.iter().fold(0.0f64, |s, v| s.max(v.abs()));
        let tol = 1e-10 * (1.0 + bscale);
        self.trial.copy_from_slice(&self.lambda);
        let mut g = dual(qp, m, &self.trial, x, &mut self.residual);
        // The ridge, relative to the mean curvature: tiny (Newton) while steps succeed,
        // raised (Levenberg–Marquardt) when the line search finds no ascent, as when
        // too few variables are free for H to be well conditioned.
        let mut ridge_scale = 1e-14;
        for it in 0..=MAX_NEWTON {
            let rmax = self.residual.iter().fold(0.0f64, |s, v| s.max(v.abs()));
            if !(rmax.is_finite() && g.is_finite()) {
                return None;
            }
            if rmax <= tol {
                self.lambda.copy_from_slice(&self.trial);
                return Some(it);
            }
            if it == MAX_NEWTON {
                return None;
            }
            // H over the free variables, counting a variable whose unclamped value
            // sits exactly on a bound as free (λ = 0 puts every activation there), plus
            // a small ridge, scaled on all variables, so that H is invertible when too
            // few are free.
            self.hess.iter_mut().for_each(|v| *v = 0.0);
            let mut all = 0.0;
            for i in 0..n {
                if qp.lower[i] >= qp.upper[i] {
                    continue;
                }
                let a = &qp.cols[i * m..(i + 1) * m];
                let inv = 1.0 / qp.h[i];
                let norm2: f64 = a.iter().map(|v| v * v).sum();
                all += norm2 * inv;
                let alpha: f64 = (0..m).map(|k| a[k] * self.trial[k]).sum();
                let u = alpha * inv;
                if u >= qp.lower[i] && u <= qp.upper[i] {
                    for r in 0..m {
                        for c in 0..=r {
                            self.hess[r * m + c] += a[r] * a[c] * inv;
                        }
                    }
                }
            }
            let ridge = ridge_scale * all / m as f64 + 1e-300;
            for r in 0..m {
                self.hess[r * m + r] += ridge;
            }
            // ∇g = residual = b − A·x(λ) and the generalised Hessian of g is −H, so
            // the Newton step d solves H·d = residual.
            self.step.copy_from_slice(&self.residual);
            if !spd_solve(&self.hess, m, &mut self.step) {
                return None;
            }
            let slope: f64 = (0..m).map(|k| self.residual[k] * self.step[k]).sum();
            if !(slope > 0.0) {
                return None;
            }
            // Armijo backtracking on the concave dual; a step that finds no ascent is
            // retried with a larger ridge, never accepted.
            self.base.copy_from_slice(&self.trial);
            let mut t = 1.0;
            let accepted = loop {
                for k in 0..m {
                    self.trial[k] = self.base[k] + t * self.step[k];
                }
                let gt = dual(qp, m, &self.trial, x, &mut self.residual);
                if gt >= g + 1e-4 * t * slope {
                    g = gt;
                    break true;
                }
                if t < 1e-8 {
                    break false;
                }
                t *= 0.5;
            };
            if accepted {
                if t == 1.0 {
                    ridge_scale = (ridge_scale * 1e-4).max(1e-14);
                }
            } else {
                ridge_scale *= 1e4;
                if ridge_scale > 1e2 {
                    return None;
                }
                self.trial.copy_from_slice(&self.base);
                g = dual(qp, m, &self.trial, x, &mut self.residual);
            }
        }
        None
    }
}

/// g(λ), x(λ) into `x` and the residual b − A·x(λ) into `residual`.
fn dual(
    qp: &SeparableQp<'_>,
    m: usize,
    lambda: &[f64],
    x: &mut [f64],
    residual: &mut [f64],
) -> f64 {
    residual.copy_from_slice(qp.b);
    let mut g: f64 = (0..m).map(|k| lambda[k] * qp.b[k]).sum();
    for i in 0..qp.h.len() {
        let a = &qp.cols[i * m..(i + 1) * m];
        let alpha: f64 = (0..m).map(|k| a[k] * lambda[k]).sum();
        let xi = if qp.lower[i] < qp.upper[i] {
            (alpha / qp.h[i]).clamp(qp.lower[i], qp.upper[i])
        } else {
            qp.lower[i]
        };
        x[i] = xi;
        g += 0.5 * qp.h[i] * xi * xi - alpha * xi;
        for k in 0..m {
            residual[k] -= a[k] * xi;
        }
    }
    g
}

#[cfg(test)]
mod tests {
    use super::*;

    /// min ½(x0² + x1²) s.t. x0 + x1 = 1, x ∈ [0, 0.3] × [0, 1]: x = (0.3, 0.7).
    #[test]
    fn a_bound_becomes_active() {
        let mut s = DualNewton::new(1);
        let qp = SeparableQp {
            h: &[1.0, 1.0],
            cols: &[1.0, 1.0],
            b: &[1.0],
            lower: &[0.0, 0.0],
            upper: &[0.3, 1.0],
        };
        let mut x = [0.0; 2];
        assert!(s.solve(&qp, &mut x).is_some());
        assert!(
            (x[0] - 0.3).abs() < 1e-10 && (x[1] - 0.7).abs() < 1e-10,
            "{x:?}"
        );
    }

    /// x0 + x1 = 3 with both in [0, 1] is infeasible: not certified.
    #[test]
    fn an_infeasible_problem_is_not_certified() {
        let mut s = DualNewton::new(1);
        let qp = SeparableQp {
            h: &[1.0, 2.0],
            cols: &[1.0, 1.0],
            b: &[3.0],
            lower: &[0.0, 0.0],
            upper: &[1.0, 1.0],
        };
        let mut x = [0.0; 2];
        assert!(s.solve(&qp, &mut x).is_none());
    }
}
