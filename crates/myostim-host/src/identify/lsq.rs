//! The least-squares engines of the identification, on Clarabel.
//!
//! * [`box_qp`]: `min ½·xᵀHx + gᵀx` subject to `lo ≤ x ≤ hi`, solved by Clarabel's
//!   interior-point method (the box is two nonnegative cones).
//! * [`linear_lsq`]: bounded linear least squares `min ½‖Ax − b‖²`, `lo ≤ x ≤ hi`, as a
//!   [`box_qp`] on column-scaled variables.
//! * [`levenberg_marquardt`]: bounded nonlinear least squares. Each iteration
//!   linearises the residuals with their exact Jacobian (forward-mode [`Dual`] numbers
//!   through the simulation) and solves the bounded, damped Gauss–Newton subproblem
//!   `min ½‖J·δ + r‖² + ½·λ‖δ‖²`, `lo − x ≤ δ ≤ hi − x` with Clarabel, in variables
//!   scaled by the starting point's magnitudes. A step that lowers the cost is taken and
//!   λ shrinks; otherwise λ grows. The run ends when the cost stops falling
//!   (relative decrease below 1e-12, or a step below 1e-10 in scaled units) or after
//!   the iteration limit; not converging is a status, not an error.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSolver, IPSolver, NonnegativeConeT, SolverStatus, SupportedConeT,
};

use crate::dual::Dual;
use crate::{Error, Result};

/// `min ½·xᵀHx + gᵀx` subject to `lo ≤ x ≤ hi` (`h` dense, symmetric, row-major).
pub(crate) fn box_qp(h: &[Vec<f64>], g: &[f64], lo: &[f64], hi: &[f64]) -> Result<Vec<f64>> {
    let n = g.len();
    // Upper triangle of H, column by column (Clarabel reads only the upper triangle).
    let mut colptr = Vec::with_capacity(n + 1);
    let mut rowval = Vec::new();
    let mut nzval = Vec::new();
    colptr.push(0);
    for j in 0..n {
        for (i, row) in h.iter().enumerate().take(j + 1) {
            rowval.push(i);
            nzval.push(row[j]);
        }
        colptr.push(rowval.len());
    }
    let p = CscMatrix::new(n, n, colptr, rowval, nzval);
    // x ≤ hi (rows 0..n) and −x ≤ −lo (rows n..2n); only finite bounds become rows.
    let mut rows: Vec<(usize, f64, f64)> = Vec::new(); // (variable, sign, bound)
    for j in 0..n {
        if hi[j].is_finite() {
            rows.push((j, 1.0, hi[j]));
        }
        if lo[j].is_finite() {
            rows.push((j, -1.0, -lo[j]));
        }
    }
    let m = rows.len();
    let mut a_col: Vec<Vec<(usize, f64)>> = vec![Vec::new(); n];
    let mut b = Vec::with_capacity(m);
    for (r, &(j, s, bound)) in rows.iter().enumerate() {
        a_col[j].push((r, s));
        b.push(bound);
    }
    let mut colptr = vec![0];
    let mut rowval = Vec::new();
    let mut nzval = Vec::new();
    for col in &a_col {
        for &(r, s) in col {
            rowval.push(r);
            nzval.push(s);
        }
        colptr.push(rowval.len());
    }
    let a = CscMatrix::new(m, n, colptr, rowval, nzval);
    let cones: Vec<SupportedConeT<f64>> = if m > 0 {
        vec![NonnegativeConeT(m)]
    } else {
        Vec::new()
    };
    let settings = DefaultSettings {
        verbose: false,
        ..DefaultSettings::default()
    };
    let mut solver = DefaultSolver::new(&p, g, &a, &b, &cones, settings).map_err(|e| {
        Error::Identification(format!("the least-squares subproblem is malformed: {e}"))
    })?;
    solver.solve();
    match solver.solution.status {
        SolverStatus::Solved | SolverStatus::AlmostSolved => Ok(solver.solution.x.clone()),
        s => Err(Error::Identification(format!(
            "the least-squares subproblem was not solved (Clarabel status {s:?})"
        ))),
    }
}

/// Bounded linear least squares `min ½‖Ax − b‖²`, `lo ≤ x ≤ hi` (`a` row-major).
pub(crate) fn linear_lsq(a: &[Vec<f64>], b: &[f64], lo: &[f64], hi: &[f64]) -> Result<Vec<f64>> {
    let n = lo.len();
    // Column scaling: z = s·x with s_j = ‖A_j‖, so that the QP is well conditioned.
    let mut s = vec![0.0; n];
    for row in a {
        for j in 0..n {
            s[j] += row[j] * row[j];
        }
    }
    for v in &mut s {
        *v = if *v > 0.0 { v.sqrt() } else { 1.0 };
    }
    let mut h = vec![vec![0.0; n]; n];
    let mut g = vec![0.0; n];
    for (row, &bi) in a.iter().zip(b) {
        for i in 0..n {
            let ai = row[i] / s[i];
            g[i] -= ai * bi;
            for j in 0..n {
                h[i][j] += ai * row[j] / s[j];
            }
        }
    }
    let lo_z: Vec<f64> = lo.iter().zip(&s).map(|(l, s)| l * s).collect();
    let hi_z: Vec<f64> = hi.iter().zip(&s).map(|(u, s)| u * s).collect();
    let z = box_qp(&h, &g, &lo_z, &hi_z)?;
    Ok(z.iter().zip(&s).map(|(z, s)| z / s).collect())
}

/// How a nonlinear fit ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FitStatus {
    /// The cost stopped falling: a (local) minimum within the bounds.
    Converged,
    /// The iteration limit was reached first.
    MaxIterations,
    /// Clarabel could not solve a damped subproblem even with more damping; the last
    /// accepted point is returned (typically already at the minimum, where the
    /// subproblem's data are at rounding level).
    Stalled,
}

impl FitStatus {
    /// The status as a word for reports.
    pub fn as_str(self) -> &'static str {
        match self {
            FitStatus::Converged => "converged",
            FitStatus::MaxIterations => "max_iterations",
            FitStatus::Stalled => "stalled",
        }
    }
}

/// The result of a nonlinear fit.
#[derive(Debug, Clone)]
pub(crate) struct Fit<const N: usize> {
    /// The estimate.
    pub x: [f64; N],
    /// The residuals (model − data) at the estimate.
    pub residuals: Vec<f64>,
    /// Standard errors from the Gauss–Newton covariance σ²·(JᵀJ)⁻¹, σ² = Σr²/(m − n).
    pub std_errors: [f64; N],
    /// Iterations taken.
    pub iterations: usize,
    /// How it ended.
    pub status: FitStatus,
}

fn cost<const N: usize>(r: &[Dual<N>]) -> f64 {
    0.5 * r.iter().map(|x| x.v * x.v).sum::<f64>()
}

/// Bounded Levenberg–Marquardt on residuals `eval(x)` (model − data, with their
/// derivatives with respect to `x`). `names` name the parameters in errors.
pub(crate) fn levenberg_marquardt<const N: usize>(
    names: [&str; N],
    x0: [f64; N],
    lo: [f64; N],
    hi: [f64; N],
    max_iterations: usize,
    mut eval: impl FnMut(&[f64; N]) -> Result<Vec<Dual<N>>>,
) -> Result<Fit<N>> {
    let mut x = x0;
    for j in 0..N {
        x[j] = x[j].clamp(lo[j], hi[j]);
    }
    // Scale of each variable: its starting magnitude (bounded away from 0).
    let mut scale = [1.0; N];
    for j in 0..N {
        let span = if (hi[j] - lo[j]).is_finite() {
            hi[j] - lo[j]
        } else {
            1.0
        };
        scale[j] = x[j].abs().max(1e-3 * span).max(1e-12);
    }
    let mut r = eval(&x)?;
    if r.len() < N {
        return Err(Error::Identification(format!(
            "{} data points for {} parameters ({}): too few points",
            r.len(),
            N,
            names.join(", ")
        )));
    }
    let mut c = cost(&r);
    let mut lambda = -1.0;
    let mut status = FitStatus::MaxIterations;
    let mut iterations = 0;
    while iterations < max_iterations {
        iterations += 1;
        // Normal equations in scaled variables.
        let mut h = vec![vec![0.0; N]; N];
        let mut g = vec![0.0; N];
        for ri in &r {
            for i in 0..N {
                let ji = ri.d[i] * scale[i];
                g[i] += ji * ri.v;
                for k in 0..N {
                    h[i][k] += ji * ri.d[k] * scale[k];
                }
            }
        }
        if lambda < 0.0 {
            let dmax = (0..N).map(|i| h[i][i]).fold(0.0, f64::max);
            lambda = 1e-6 * dmax.max(1e-300);
        }
        if c == 0.0 {
            status = FitStatus::Converged;
            break;
        }
        let mut accepted = false;
        let mut tiny_step = false;
        let mut subproblem_failures = 0;
        for _ in 0..40 {
            let mut hd = h.clone();
            for (i, row) in hd.iter_mut().enumerate() {
                row[i] += lambda;
            }
            let lo_d: Vec<f64> = (0..N).map(|j| (lo[j] - x[j]) / scale[j]).collect();
            let hi_d: Vec<f64> = (0..N).map(|j| (hi[j] - x[j]) / scale[j]).collect();
            let delta = match box_qp(&hd, &g, &lo_d, &hi_d) {
                Ok(d) => d,
                Err(_) => {
                    subproblem_failures += 1;
                    lambda *= 5.0;
                    continue;
                }
            };
            let step = delta.iter().fold(0.0f64, |m, d| m.max(d.abs()));
            if step < 1e-10 {
                tiny_step = true;
                break;
            }
            let mut xt = x;
            for j in 0..N {
                xt[j] = (x[j] + delta[j] * scale[j]).clamp(lo[j], hi[j]);
            }
            // A trial point where the model cannot run counts as a rejected step.
            if let Ok(rt) = eval(&xt) {
                let ct = cost(&rt);
                if ct.is_finite() && ct < c {
                    let decrease = (c - ct) / c;
                    x = xt;
                    r = rt;
                    c = ct;
                    lambda = (lambda / 3.0).max(1e-300);
                    accepted = true;
                    if decrease < 1e-12 {
                        tiny_step = true;
                    }
                    break;
                }
            }
            lambda *= 5.0;
        }
        if tiny_step || !accepted {
            status = if !accepted && !tiny_step && subproblem_failures > 0 {
                FitStatus::Stalled
            } else {
                FitStatus::Converged
            };
            break;
        }
    }
    let std_errors = identifiability(&names, &x, &r)?;
    Ok(Fit {
        x,
        residuals: r.iter().map(|d| d.v).collect(),
        std_errors,
        iterations,
        status,
    })
}

/// Checks that every parameter moves the residuals (a Jacobian column of zero means
/// the data carry no information about it) and that JᵀJ is invertible; returns the
/// Gauss–Newton standard errors.
fn identifiability<const N: usize>(
    names: &[&str; N],
    x: &[f64; N],
    r: &[Dual<N>],
) -> Result<[f64; N]> {
    // Relative sensitivities: ∂r/∂ln x_j.
    let mut h = [[0.0; N]; N];
    for ri in r {
        for i in 0..N {
            for k in 0..N {
                h[i][k] += ri.d[i] * x[i] * ri.d[k] * x[k];
            }
        }
    }
    let hmax = (0..N).map(|i| h[i][i]).fold(0.0, f64::max);
    for i in 0..N {
        if h[i][i].is_nan() || h[i][i] <= 1e-18 * hmax || hmax == 0.0 {
            return Err(Error::Identification(format!(
                "{}: the data do not depend on this parameter (no excitation of it in this trial), so it cannot be determined",
                names[i]
            )));
        }
    }
    // Invert the normalised matrix (unit diagonal) by Cholesky; a vanishing pivot
    // means two parameters are confounded.
    let mut a = [[0.0; N]; N];
    for i in 0..N {
        for k in 0..N {
            a[i][k] = h[i][k] / (h[i][i] * h[k][k]).sqrt();
        }
    }
    let inv = crate::linalg::spd_inverse(&a, 1e-12).map_err(|col| {
        Error::Identification(format!(
            "{}: confounded with the other fitted parameters in this trial (the data determine only a combination of them)",
            names[col]
        ))
    })?;
    for (i, row) in inv.iter().enumerate() {
        // The variance inflation factor: how much the correlation with the other
        // parameters inflates this one's variance.
        if row[i].is_nan() || row[i] >= 1e10 {
            return Err(Error::Identification(format!(
                "{}: confounded with the other fitted parameters in this trial (variance inflation {:.1e}; the data determine only a combination of them)",
                names[i], row[i]
            )));
        }
    }
    let m = r.len();
    let dof = m.saturating_sub(N).max(1) as f64;
    let sigma2 = r.iter().map(|d| d.v * d.v).sum::<f64>() / dof;
    let mut se = [0.0; N];
    for i in 0..N {
        // Var(ln x_i) = σ²·inv_ii/h_ii, so se(x_i) = |x_i|·sqrt(that).
        se[i] = x[i].abs() * (sigma2 * inv[i][i] / h[i][i]).max(0.0).sqrt();
        if se[i].is_nan() || se[i] > x[i].abs() {
            return Err(Error::Identification(format!(
                "{}: the data determine it only to ±{:.0} % (relative standard error above 100 %): too little excitation of it in this trial",
                names[i],
                100.0 * se[i] / x[i].abs().max(1e-300)
            )));
        }
    }
    Ok(se)
}

#[cfg(test)]
mod tests {
    use super::*;
    use myostim_core::Real;

    #[test]
    fn box_qp_clamps_at_the_bound() {
        // min ½(x0² + x1²) − 2x0 − x1 → (2, 1); with x0 ≤ 1.5 → (1.5, 1).
        let h = vec![vec![1.0, 0.0], vec![0.0, 1.0]];
        let x = box_qp(&h, &[-2.0, -1.0], &[-10.0, -10.0], &[1.5, 10.0]).unwrap();
        assert!(
            (x[0] - 1.5).abs() < 1e-7 && (x[1] - 1.0).abs() < 1e-7,
            "{x:?}"
        );
    }

    #[test]
    fn lm_fits_an_exponential_exactly() {
        let t: Vec<f64> = (0..20).map(|i| i as f64 * 0.1).collect();
        let y: Vec<f64> = t.iter().map(|t| 3.0 * (-1.7 * t).exp()).collect();
        let fit = levenberg_marquardt(["a", "k"], [1.0, 0.5], [0.0, 0.0], [10.0, 10.0], 100, |x| {
            let a = Dual::<2>::variable(x[0], 0);
            let k = Dual::<2>::variable(x[1], 1);
            Ok(t.iter()
                .zip(&y)
                .map(|(&t, &y)| a * (-(k * Dual::constant(t))).exp() - Dual::constant(y))
                .collect())
        })
        .unwrap();
        assert!(
            (fit.x[0] - 3.0).abs() < 1e-8 && (fit.x[1] - 1.7).abs() < 1e-8,
            "{:?}",
            fit.x
        );
        assert_eq!(fit.status, FitStatus::Converged);
    }

    #[test]
    fn a_parameter_without_effect_is_named() {
        let e = levenberg_marquardt(
            ["a", "ghost"],
            [1.0, 1.0],
            [0.0, 0.0],
            [5.0, 5.0],
            20,
            |x| {
                let a = Dual::<2>::variable(x[0], 0);
                Ok((0..5).map(|i| a - Dual::constant(i as f64)).collect())
            },
        )
        .unwrap_err()
        .to_string();
        assert!(
            e.contains("ghost") && e.contains("cannot be determined"),
            "{e}"
        );
    }
}
