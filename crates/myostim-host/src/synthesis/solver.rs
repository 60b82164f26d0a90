//! A sequential convex solver for bound-constrained nonlinear least squares with
//! nonlinear equality and inequality constraints, whose subproblems Clarabel solves.
//!
//! The problem: `min Σ rᵢ(x)²` subject to `h(x) = 0`, `g(x) ≤ 0`, `lo ≤ x ≤ hi`. Each
//! iteration linearises `r`, `h` and `g` at `x` (exact Jacobians from the caller) and
//! solves the convex QP of the ℓ1-penalty SQP method (Sℓ1QP, Fletcher):
//!
//! ```text
//! min  dᵀ(JᵀJ + λI)d + 2(Jᵀr)ᵀd + ρ·(Σ (s⁺ + s⁻) + Σ t)
//! s.t. h + H·d = s⁺ − s⁻,   g + G·d ≤ t,   s⁺, s⁻, t ≥ 0,
//!      max(lo − x, −Δ) ≤ d ≤ min(hi − x, Δ)
//! ```
//!
//! (Gauss–Newton Hessian, trust region Δ in the ∞-norm). The QP is always feasible, so
//! a linearisation that cannot meet the constraints still gives a step that reduces
//! their violation. A step is accepted when the merit `φ = Σ r² + ρ·(Σ|h| + Σ max(0, g))`
//! falls by at least a tenth of what the linear model predicts; the radius grows after
//! good steps and shrinks after poor ones. Inequality rows that cannot become active
//! within the trust region (`g + Σ|G|·Δ ≤ 0`) are left out of the QP.
//!
//! Termination is a [`Status`], never a panic: `Converged` when the predicted decrease
//! is negligible and every constraint is met within its tolerance (constraints are
//! scaled so that 1 is the tolerance); `Infeasible` when it is negligible but the
//! violation stays above tolerance at the largest penalty; `Stalled` when the trust
//! region collapses; `MaxIterations` at the iteration limit; `SubproblemFailed` when
//! Clarabel cannot solve a QP.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, NonnegativeConeT, SolverStatus,
    SupportedConeT, ZeroConeT,
};

use super::reference::csc_from_rows;
use crate::{Error, Result};

/// How a solve ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Status {
    /// Stationary, and every constraint met within its tolerance.
    Converged,
    /// Stationary at the largest penalty, with constraints still violated: the target
    /// cannot be reached under the constraints (at least from this start).
    Infeasible,
    /// The trust region collapsed before the stationarity test was met.
    Stalled,
    /// The iteration limit was reached.
    MaxIterations,
    /// Clarabel could not solve a subproblem.
    SubproblemFailed,
}

impl Status {
    /// The lower-case name used in reports.
    pub fn name(self) -> &'static str {
        match self {
            Status::Converged => "converged",
            Status::Infeasible => "infeasible",
            Status::Stalled => "stalled",
            Status::MaxIterations => "max_iterations",
            Status::SubproblemFailed => "subproblem_failed",
        }
    }
}

/// A linearisation (or, without Jacobians, an evaluation) of the problem at a point.
/// Jacobians are row-major with `m` columns; empty when not asked for.
#[derive(Debug, Clone, Default)]
pub struct Linearization {
    /// Residuals r (cost Σ r²).
    pub r: Vec<f64>,
    /// ∂r/∂x.
    pub jr: Vec<f64>,
    /// Equality constraints h (scaled: 1 = tolerance).
    pub h: Vec<f64>,
    /// ∂h/∂x.
    pub jh: Vec<f64>,
    /// Inequality constraints g ≤ 0 (scaled: 1 = tolerance).
    pub g: Vec<f64>,
    /// ∂g/∂x.
    pub jg: Vec<f64>,
}

impl Linearization {
    /// Σ r².
    pub fn cost(&self) -> f64 {
        self.r.iter().map(|r| r * r).sum()
    }
    /// The largest scaled violation (0 when feasible).
    pub fn violation(&self) -> f64 {
        let e = self.h.iter().fold(0.0f64, |m, h| m.max(h.abs()));
        self.g.iter().fold(e, |m, g| m.max(*g))
    }
    /// Σ|h| + Σ max(0, g).
    fn l1(&self) -> f64 {
        self.h.iter().map(|h| h.abs()).sum::<f64>() + self.g.iter().map(|g| g.max(0.0)).sum::<f64>()
    }
    fn merit(&self, rho: f64) -> f64 {
        self.cost() + rho * self.l1()
    }
}

/// What the solver needs from a problem.
pub trait Problem {
    /// Number of variables.
    fn m(&self) -> usize;
    /// Evaluates at `x` (with Jacobians when `jacobian`).
    fn evaluate(&self, x: &[f64], jacobian: bool) -> Result<Linearization>;
}

/// Solver settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Settings {
    /// Most iterations (QPs solved).
    pub max_iterations: usize,
    /// Initial trust-region radius (units of x).
    pub initial_radius: f64,
    /// Largest radius.
    pub max_radius: f64,
    /// Stationarity: stop when the predicted merit decrease is below this fraction of
    /// (1 + merit).
    pub tolerance: f64,
    /// Initial penalty ρ on the scaled constraint violation.
    pub initial_penalty: f64,
    /// Largest penalty.
    pub max_penalty: f64,
    /// When to update the last exact Jacobian with the secant of each step between
    /// exact ones (sparse Broyden, see [`solve`]) instead of evaluating it again.
    /// Stationarity is only ever declared on an exact Jacobian.
    pub secant_updates: Secant,
}

/// When the solver uses secant updates between exact Jacobians.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Secant {
    /// Never: an exact Jacobian after every accepted step.
    Never,
    /// After every well-predicted accepted step.
    Always,
    /// Only for problems with constraints (h or g not empty), whose QPs and more
    /// numerous iterations make exact Jacobians the larger cost; without constraints
    /// the secant model's extra rejected steps cost more than the Jacobians saved
    /// (docs/PERFORMANCE.md, "Synthesis").
    WithConstraints,
}

impl Default for Settings {
    fn default() -> Self {
        Settings {
            max_iterations: 60,
            initial_radius: 0.25,
            max_radius: 1.0,
            tolerance: 1e-6,
            initial_penalty: 10.0,
            max_penalty: 1e5,
            secant_updates: Secant::WithConstraints,
        }
    }
}

/// One iteration, as reported to a progress callback.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Iteration {
    /// Iteration number (from 1).
    pub iteration: usize,
    /// Σ r² at the current point.
    pub cost: f64,
    /// Largest scaled constraint violation at the current point.
    pub violation: f64,
    /// Largest component of this iteration's step, |Δx|∞ (normalised widths, x = PW/PWmax;
    /// the step proposed, whether accepted or not).
    pub step: f64,
    /// Trust-region radius after this iteration.
    pub radius: f64,
    /// Penalty ρ.
    pub penalty: f64,
    /// Whether the step was accepted.
    pub accepted: bool,
}

/// The outcome of a solve.
#[derive(Debug, Clone)]
pub struct Solution {
    /// The final point.
    pub x: Vec<f64>,
    /// How it ended.
    pub status: Status,
    /// Iterations (QPs) used.
    pub iterations: usize,
    /// Σ r² at the final point.
    pub cost: f64,
    /// Largest scaled constraint violation at the final point.
    pub violation: f64,
    /// Problem evaluations with Jacobians, and without.
    pub evaluations: (usize, usize),
    /// Wall time spent setting up and solving the QPs (s).
    pub qp_seconds: f64,
    /// The linearization at the final point; exact (not secant-updated) when the
    /// status is `Converged` or `Infeasible`.
    pub linearization: Linearization,
}

/// Solves from `x0` within `lo ≤ x ≤ hi`, calling `progress` after each iteration.
pub fn solve(
    problem: &dyn Problem,
    x0: &[f64],
    lo: &[f64],
    hi: &[f64],
    settings: &Settings,
    progress: &mut dyn FnMut(&Iteration),
) -> Result<Solution> {
    solve_from(problem, x0, None, lo, hi, settings, progress)
}

/// [`solve`], given the exact linearization at `x0` if it is known (for example a
/// previous solve's final one, [`Solution::linearization`], to continue it with a
/// tighter tolerance): it saves one Jacobian. It must be exact and at `x0` (which must
/// lie within the bounds).
pub fn solve_from(
    problem: &dyn Problem,
    x0: &[f64],
    lin0: Option<Linearization>,
    lo: &[f64],
    hi: &[f64],
    settings: &Settings,
    progress: &mut dyn FnMut(&Iteration),
) -> Result<Solution> {
    let m = problem.m();
    if x0.len() != m || lo.len() != m || hi.len() != m {
        return Err(Error::Synthesis(format!(
            "solver: {m} variables, but x0, lo, hi have {}, {}, {}",
            x0.len(),
            lo.len(),
            hi.len()
        )));
    }
    let clamp = |x: &mut [f64]| {
        for ((v, l), h) in x.iter_mut().zip(lo).zip(hi) {
            *v = v.clamp(*l, *h);
        }
    };
    let mut x = x0.to_vec();
    clamp(&mut x);
    let known = lin0.filter(|l| x.as_slice() == x0 && l.jr.len() == l.r.len() * m);
    let mut evals = (usize::from(known.is_none()), 0);
    let mut lin = match known {
        Some(l) => l,
        None => problem.evaluate(&x, true)?,
    };
    let use_secant = match settings.secant_updates {
        Secant::Never => false,
        Secant::Always => true,
        Secant::WithConstraints => !(lin.h.is_empty() && lin.g.is_empty()),
    };
    // True while `lin`'s Jacobians are exact (not secant-updated).
    let mut exact = true;
    // Secant-model steps rejected in a row.
    let mut secant_rejections = 0;
    let mut rho = settings.initial_penalty;
    let mut radius = settings.initial_radius;
    let mut status = Status::MaxIterations;
    let mut iterations = 0;
    let mut qp_failures = 0;
    let mut qp_seconds = 0.0;
    for it in 1..=settings.max_iterations {
        iterations = it;
        let merit = lin.merit(rho);
        let qp_started = std::time::Instant::now();
        let qp = qp_step(&lin, &x, lo, hi, radius, rho, m);
        qp_seconds += qp_started.elapsed().as_secs_f64();
        let step = match qp {
            Ok(d) => {
                qp_failures = 0;
                d
            }
            Err(_) => {
                // A QP Clarabel cannot solve to accuracy: retry with a smaller region,
                // give up after three in a row.
                qp_failures += 1;
                if qp_failures >= 3 {
                    status = Status::SubproblemFailed;
                    break;
                }
                radius *= 0.25;
                continue;
            }
        };
        let predicted = merit - model_merit(&lin, &step, rho, m);
        let step_norm = step.iter().fold(0.0f64, |a, d| a.max(d.abs()));
        if predicted <= settings.tolerance * (1.0 + merit.abs()) || step_norm < 1e-9 {
            if !exact {
                // Stationary on a secant model: decide on the exact one.
                lin = problem.evaluate(&x, true)?;
                evals.0 += 1;
                exact = true;
                continue;
            }
            if lin.violation() <= 1.0 {
                status = Status::Converged;
                progress(&Iteration {
                    iteration: it,
                    cost: lin.cost(),
                    violation: lin.violation(),
                    step: step_norm,
                    radius,
                    penalty: rho,
                    accepted: false,
                });
                break;
            }
            if rho >= settings.max_penalty {
                status = Status::Infeasible;
                break;
            }
            rho = (rho * 10.0).min(settings.max_penalty);
            continue;
        }
        let mut trial = x.clone();
        for (t, d) in trial.iter_mut().zip(&step) {
            *t += d;
        }
        clamp(&mut trial);
        let trial_lin = problem.evaluate(&trial, false);
        evals.1 += 1;
        let actual = match &trial_lin {
            Ok(t) => merit - t.merit(rho),
            Err(_) => f64::NEG_INFINITY,
        };
        let ratio = actual / predicted;
        let accepted = ratio > 0.1;
        let was_exact = exact;
        if accepted {
            // A step the model predicted well keeps the model, secant-updated; a
            // poorly predicted one (or secant updates off) gets an exact Jacobian.
            let secant = use_secant && ratio >= SECANT_RATIO;
            let taken: Vec<f64> = trial.iter().zip(&x).map(|(t, v)| t - v).collect();
            x = trial;
            match trial_lin {
                Ok(mut t) if secant => {
                    t.jr = std::mem::take(&mut lin.jr);
                    t.jh = std::mem::take(&mut lin.jh);
                    t.jg = std::mem::take(&mut lin.jg);
                    secant_update(&mut t.jr, &lin.r, &t.r, &taken, m);
                    secant_update(&mut t.jh, &lin.h, &t.h, &taken, m);
                    secant_update(&mut t.jg, &lin.g, &t.g, &taken, m);
                    lin = t;
                    exact = false;
                }
                _ => {
                    lin = problem.evaluate(&x, true)?;
                    evals.0 += 1;
                    exact = true;
                }
            }
            secant_rejections = 0;
            // The region grows only on an exact model's good steps (a secant model is
            // trusted no further than the region it was built in).
            if ratio > 0.75 && step_norm > 0.8 * radius && was_exact {
                radius = (2.0 * radius).min(settings.max_radius);
            } else if ratio < 0.25 {
                radius = 0.5 * step_norm;
            }
        } else if !exact && secant_rejections == 0 {
            // Rejected on a secant model: learn the secant of the rejected step and
            // retry in a smaller region; a second rejection in a row gets the exact
            // Jacobian.
            if let Ok(t) = &trial_lin {
                let tried: Vec<f64> = trial.iter().zip(&x).map(|(t, v)| t - v).collect();
                secant_update(&mut lin.jr, &lin.r, &t.r, &tried, m);
                secant_update(&mut lin.jh, &lin.h, &t.h, &tried, m);
                secant_update(&mut lin.jg, &lin.g, &t.g, &tried, m);
            }
            secant_rejections += 1;
            radius = 0.5 * step_norm;
        } else if !exact {
            lin = problem.evaluate(&x, true)?;
            evals.0 += 1;
            exact = true;
            secant_rejections = 0;
            radius = 0.5 * step_norm;
        } else {
            radius = 0.25 * step_norm;
        }
        progress(&Iteration {
            iteration: it,
            cost: lin.cost(),
            violation: lin.violation(),
            step: step_norm,
            radius,
            penalty: rho,
            accepted,
        });
        if radius < 1e-8 {
            status = if lin.violation() <= 1.0 {
                Status::Stalled
            } else {
                Status::Infeasible
            };
            break;
        }
    }
    Ok(Solution {
        cost: lin.cost(),
        violation: lin.violation(),
        x,
        status,
        iterations,
        evaluations: evals,
        qp_seconds,
        linearization: lin,
    })
}

/// Accepted steps whose actual/predicted merit decrease is at least this keep the
/// secant-updated model; below it the Jacobian is evaluated exactly.
const SECANT_RATIO: f64 = 0.5;

/// The sparse Broyden (Schubert) update of a row-major Jacobian `j` (`m` columns) after
/// the step `s` took the rows from `f_old` to `f_new`: each row is corrected, within its
/// own non-zero pattern, by the least change that makes it reproduce its secant
/// `f_new − f_old = J·s`. The non-zero pattern is that of the last exact Jacobian (an
/// output at time t does not depend on samples that start after t: those entries stay
/// 0).
fn secant_update(j: &mut [f64], f_old: &[f64], f_new: &[f64], s: &[f64], m: usize) {
    for ((ji, fo), fnew) in j.chunks_exact_mut(m).zip(f_old).zip(f_new) {
        let mut pred = 0.0;
        let mut ss = 0.0;
        for (a, d) in ji.iter().zip(s) {
            if *a != 0.0 {
                pred += a * d;
                ss += d * d;
            }
        }
        if ss <= 0.0 {
            continue;
        }
        let c = (fnew - fo - pred) / ss;
        for (a, d) in ji.iter_mut().zip(s) {
            if *a != 0.0 {
                *a += c * d;
            }
        }
    }
}

/// The linear model of the merit at step `d`: Σ (r + J·d)² + ρ·(Σ|h + H·d| + Σ max(0, g + G·d)).
fn model_merit(lin: &Linearization, d: &[f64], rho: f64, m: usize) -> f64 {
    let lin_rows = |v: &[f64], j: &[f64]| -> Vec<f64> {
        v.iter()
            .enumerate()
            .map(|(i, vi)| vi + row(j, i, m).iter().zip(d).map(|(a, b)| a * b).sum::<f64>())
            .collect()
    };
    let r = lin_rows(&lin.r, &lin.jr);
    let h = lin_rows(&lin.h, &lin.jh);
    let g = lin_rows(&lin.g, &lin.jg);
    r.iter().map(|v| v * v).sum::<f64>()
        + rho * (h.iter().map(|v| v.abs()).sum::<f64>() + g.iter().map(|v| v.max(0.0)).sum::<f64>())
}

fn row(j: &[f64], i: usize, m: usize) -> &[f64] {
    j.get(i * m..(i + 1) * m).unwrap_or(&[])
}

/// Solves the QP of one iteration; returns the step d.
fn qp_step(
    lin: &Linearization,
    x: &[f64],
    lo: &[f64],
    hi: &[f64],
    radius: f64,
    rho: f64,
    m: usize,
) -> Result<Vec<f64>> {
    let ne = lin.h.len();
    // The inequality rows that could become active within the trust region.
    let active: Vec<usize> = (0..lin.g.len())
        .filter(|&i| {
            let reach: f64 = row(&lin.jg, i, m).iter().map(|a| a.abs()).sum::<f64>() * radius;
            lin.g[i] + reach > 0.0
        })
        .collect();
    let ni = active.len();
    let nv = m + 2 * ne + ni;
    // P: 2·(JᵀJ + λI) on the d block (upper triangle), λ a small regularisation.
    let mut jtj = vec![0.0; m * m];
    for i in 0..lin.r.len() {
        let ri = row(&lin.jr, i, m);
        for a in 0..m {
            let va = ri[a];
            if va == 0.0 {
                continue;
            }
            for b in a..m {
                jtj[a * m + b] += va * ri[b];
            }
        }
    }
    let trace: f64 = (0..m).map(|a| jtj[a * m + a]).sum();
    let lambda = 1e-9 * (trace / m as f64).max(1e-12) + 1e-12;
    let mut colptr = vec![0usize];
    let mut rowval = Vec::new();
    let mut nzval = Vec::new();
    for b in 0..nv {
        if b < m {
            for a in 0..=b {
                let v = 2.0 * jtj[a * m + b] + if a == b { 2.0 * lambda } else { 0.0 };
                if v != 0.0 {
                    rowval.push(a);
                    nzval.push(v);
                }
            }
        }
        colptr.push(rowval.len());
    }
    let p = CscMatrix::new(nv, nv, colptr, rowval, nzval);
    // q: 2·Jᵀr on d, ρ on the slacks.
    let mut q = vec![rho; nv];
    for (qa, a) in q.iter_mut().zip(0..m) {
        *qa = 2.0
            * (0..lin.r.len())
                .map(|i| lin.jr[i * m + a] * lin.r[i])
                .sum::<f64>();
    }
    // Rows: equalities (zero cone), then inequalities, slack signs and the box
    // (non-negative cone): A·z + s = b.
    let mut rows: Vec<Vec<(usize, f64)>> = Vec::with_capacity(ne + ni + 2 * m + 2 * ne + ni);
    let mut b: Vec<f64> = Vec::with_capacity(rows.capacity());
    for (i, hi_) in lin.h.iter().enumerate() {
        let mut r: Vec<(usize, f64)> = row(&lin.jh, i, m)
            .iter()
            .enumerate()
            .filter(|(_, v)| **v != 0.0)
            .map(|(j, v)| (j, *v))
            .collect();
        r.push((m + i, -1.0));
        r.push((m + ne + i, 1.0));
        rows.push(r);
        b.push(-hi_);
    }
    for (k, &i) in active.iter().enumerate() {
        let mut r: Vec<(usize, f64)> = row(&lin.jg, i, m)
            .iter()
            .enumerate()
            .filter(|(_, v)| **v != 0.0)
            .map(|(j, v)| (j, *v))
            .collect();
        r.push((m + 2 * ne + k, -1.0));
        rows.push(r);
        b.push(-lin.g[i]);
    }
    for s in m..nv {
        rows.push(vec![(s, -1.0)]);
        b.push(0.0);
    }
    for a in 0..m {
        let up = (hi[a] - x[a]).min(radius).max(0.0);
        let down = (x[a] - lo[a]).min(radius).max(0.0);
        rows.push(vec![(a, 1.0)]);
        b.push(up);
        rows.push(vec![(a, -1.0)]);
        b.push(down);
    }
    let a_mat = csc_from_rows(nv, rows.iter().map(|r| r.as_slice()));
    let cones: Vec<SupportedConeT<f64>> = if ne > 0 {
        vec![ZeroConeT(ne), NonnegativeConeT(rows.len() - ne)]
    } else {
        vec![NonnegativeConeT(rows.len())]
    };
    let settings = DefaultSettingsBuilder::default()
        .verbose(false)
        .max_iter(100)
        .build()
        .map_err(|e| Error::Synthesis(format!("QP settings: {e}")))?;
    let mut solver = DefaultSolver::new(&p, &q, &a_mat, &b, &cones, settings)
        .map_err(|e| Error::Synthesis(format!("QP setup: {e}")))?;
    solver.solve();
    match solver.solution.status {
        SolverStatus::Solved | SolverStatus::AlmostSolved => Ok(solver.solution.x[..m].to_vec()),
        s => Err(Error::Synthesis(format!("QP ended with status {s:?}"))),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Rosenbrock as least squares, with an equality constraint x0 + x1 = 1.5 and the
    /// bound x1 ≤ 0.8.
    struct Rosen {
        constrained: bool,
    }

    impl Problem for Rosen {
        fn m(&self) -> usize {
            2
        }
        fn evaluate(&self, x: &[f64], jacobian: bool) -> Result<Linearization> {
            let mut l = Linearization {
                r: vec![10.0 * (x[1] - x[0] * x[0]), 1.0 - x[0]],
                ..Default::default()
            };
            if jacobian {
                l.jr = vec![-20.0 * x[0], 10.0, -1.0, 0.0];
            }
            if self.constrained {
                l.h = vec![(x[0] + x[1] - 1.5) / 1e-3];
                if jacobian {
                    l.jh = vec![1e3, 1e3];
                }
            }
            Ok(l)
        }
    }

    #[test]
    fn unconstrained_rosenbrock_reaches_its_minimum() {
        let s = solve(
            &Rosen { constrained: false },
            &[-1.2, 1.0],
            &[-5.0; 2],
            &[5.0; 2],
            &Settings {
                max_radius: 5.0,
                max_iterations: 200,
                tolerance: 1e-14,
                ..Default::default()
            },
            &mut |_| {},
        )
        .unwrap();
        assert_eq!(s.status, Status::Converged, "{s:?}");
        assert!(
            (s.x[0] - 1.0).abs() < 1e-5 && (s.x[1] - 1.0).abs() < 1e-5,
            "{s:?}"
        );
    }

    #[test]
    fn constrained_rosenbrock_meets_its_constraints() {
        let s = solve(
            &Rosen { constrained: true },
            &[-1.2, 0.5],
            &[-5.0, -5.0],
            &[5.0, 0.8],
            &Settings {
                max_radius: 5.0,
                max_iterations: 200,
                initial_penalty: 1.0,
                ..Default::default()
            },
            &mut |_| {},
        )
        .unwrap();
        assert_eq!(s.status, Status::Converged, "{s:?}");
        // On the line, within the bound, and at least as good as the feasible point
        // where the first residual vanishes (x0 = (√7 − 1)/2, cost (1 − x0)²).
        assert!((s.x[0] + s.x[1] - 1.5).abs() <= 1e-3, "{s:?}");
        assert!(s.x[1] <= 0.8 + 1e-12, "{s:?}");
        let x0 = (7f64.sqrt() - 1.0) / 2.0;
        assert!(s.cost <= (1.0 - x0) * (1.0 - x0) + 1e-3, "{s:?}");
    }

    #[test]
    fn secant_update_reproduces_the_step_and_keeps_the_zeros() {
        // Two rows, three columns; row 1 does not depend on column 2 (a structural 0).
        let mut j = vec![1.0, 2.0, 3.0, 4.0, 5.0, 0.0];
        let s = [0.5, -1.0, 2.0];
        let (f_old, f_new) = ([1.0, 2.0], [8.0, -3.0]);
        secant_update(&mut j, &f_old, &f_new, &s, 3);
        for i in 0..2 {
            let js: f64 = j[i * 3..i * 3 + 3].iter().zip(&s).map(|(a, b)| a * b).sum();
            assert!((js - (f_new[i] - f_old[i])).abs() < 1e-12, "row {i}: {js}");
        }
        assert_eq!(j[5], 0.0);
    }

    #[test]
    fn secant_and_exact_jacobians_reach_the_same_minimum() {
        let run = |secant: bool| {
            solve(
                &Rosen { constrained: true },
                &[-1.2, 0.5],
                &[-5.0, -5.0],
                &[5.0, 0.8],
                &Settings {
                    max_radius: 5.0,
                    max_iterations: 200,
                    initial_penalty: 1.0,
                    secant_updates: if secant {
                        Secant::Always
                    } else {
                        Secant::Never
                    },
                    ..Default::default()
                },
                &mut |_| {},
            )
            .unwrap()
        };
        let (a, b) = (run(true), run(false));
        assert_eq!((a.status, b.status), (Status::Converged, Status::Converged));
        assert!((a.cost - b.cost).abs() < 1e-6, "{a:?} {b:?}");
    }

    /// x0 = 1 and x0 = 2 at once: infeasible, reported as a status.
    struct Contradiction;
    impl Problem for Contradiction {
        fn m(&self) -> usize {
            1
        }
        fn evaluate(&self, x: &[f64], jacobian: bool) -> Result<Linearization> {
            Ok(Linearization {
                r: vec![x[0]],
                jr: if jacobian { vec![1.0] } else { vec![] },
                h: vec![(x[0] - 1.0) / 0.01, (x[0] - 2.0) / 0.01],
                jh: if jacobian { vec![100.0, 100.0] } else { vec![] },
                ..Default::default()
            })
        }
    }

    #[test]
    fn contradictory_constraints_end_as_infeasible() {
        let s = solve(
            &Contradiction,
            &[0.0],
            &[-5.0],
            &[5.0],
            &Settings::default(),
            &mut |_| {},
        )
        .unwrap();
        assert_eq!(s.status, Status::Infeasible, "{s:?}");
        assert!(s.violation > 1.0);
    }
}
