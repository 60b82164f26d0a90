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
//! (Gauss–Newton Hessian, trust region Δ in the ∞-norm; for constrained problems plus a
//! structured BFGS term `½dᵀBd` for the curvature Gauss–Newton leaves out, above all the
//! constraints' times their multipliers, see [`QuasiNewton`]). The QP is always feasible, so
//! a linearisation that cannot meet the constraints still gives a step that reduces
//! their violation. A step is accepted when the merit `φ = Σ r² + ρ·(Σ|h| + Σ max(0, g))`
//! falls by at least a tenth of what the linear model predicts; the radius grows after
//! good steps and shrinks after poor ones. Inequality rows that cannot become active
//! within the trust region (`g + Σ|G|·Δ ≤ 0`) are left out of the QP, and the others
//! enter lazily (`qp_step`): the QP's solution is that of the full QP.
//!
//! Termination is a [`Status`], never a panic: `Converged` when the predicted decrease
//! is negligible and every constraint is met within its tolerance (constraints are
//! scaled so that 1 is the tolerance); `Infeasible` when it is negligible but the
//! violation stays above tolerance at the largest penalty; `Stalled` when the trust
//! region collapses; `MaxIterations` at the iteration limit; `SubproblemFailed` when
//! Clarabel cannot solve a QP; `AtLowerBound` when asked to stop as a variable reaches
//! its lower bound ([`Settings::stop_near_lower_bound`]).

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
    /// An accepted step brought a variable onto its lower bound
    /// ([`Settings::stop_near_lower_bound`]); the final linearization has no Jacobians.
    /// (Only ever the status of an intermediate round, never of a synthesis.)
    AtLowerBound,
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
            Status::AtLowerBound => "at_lower_bound",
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
    /// When to add to the QPs' Gauss–Newton Hessian a structured BFGS approximation of
    /// the rest of the Lagrangian's Hessian (the residuals' and the constraints'
    /// curvature), updated after every accepted step between exact Jacobians (see
    /// [`solve`]).
    pub quasi_newton: QuasiNewton,
    /// `Some(f)`: stop (status [`Status::AtLowerBound`]) after an accepted step that
    /// brings a variable with a positive lower bound `lo` from at least `lo·(1 + f)` to
    /// below it, before the Jacobian at the new point is evaluated. (The synthesis'
    /// zero-width polish rounds: such a sample is fixed off in the next round, so the
    /// rest of the round would be spent on a problem about to change.) `None`: never.
    pub stop_near_lower_bound: Option<f64>,
}

/// When the solver adds the quasi-Newton curvature term to its QPs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum QuasiNewton {
    /// Never: Gauss–Newton only.
    Never,
    /// Always.
    Always,
    /// Only for problems with constraints (h or g not empty): there the multipliers'
    /// share of the curvature (`Σ λ∇²h + Σ μ∇²g`), which Gauss–Newton leaves out, makes
    /// its convergence linear and slow; without constraints the term costs iterations
    /// (docs/PERFORMANCE.md, "Synthesis").
    WithConstraints,
}

/// When the solver uses secant updates between exact Jacobians.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Secant {
    /// Never: an exact Jacobian after every accepted step.
    Never,
    /// After every well-predicted accepted step.
    Always,
    /// Only for problems with constraints (h or g not empty). (The default was this
    /// until the quasi-Newton term: on strategy 3 nearly every secant step is then
    /// rejected, and it saves no Jacobian; docs/PERFORMANCE.md, "Synthesis".)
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
            secant_updates: Secant::Never,
            quasi_newton: QuasiNewton::WithConstraints,
            stop_near_lower_bound: None,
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

impl Iteration {
    /// Iteration `iteration` at linearization `lin`: its cost and violation, the step
    /// proposed, the radius after it, the penalty, whether it was accepted.
    fn at(
        iteration: usize,
        lin: &Linearization,
        step: f64,
        radius: f64,
        penalty: f64,
        accepted: bool,
    ) -> Self {
        Iteration {
            iteration,
            cost: lin.cost(),
            violation: lin.violation(),
            step,
            radius,
            penalty,
            accepted,
        }
    }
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
    let constrained = !(lin.h.is_empty() && lin.g.is_empty());
    let use_secant = match settings.secant_updates {
        Secant::Never => false,
        Secant::Always => true,
        Secant::WithConstraints => constrained,
    };
    let use_quasi_newton = match settings.quasi_newton {
        QuasiNewton::Never => false,
        QuasiNewton::Always => true,
        QuasiNewton::WithConstraints => constrained,
    };
    // True while `lin`'s Jacobians are exact (not secant-updated).
    let mut exact = true;
    // Secant-model steps rejected in a row.
    let mut secant_rejections = 0;
    let mut rho = settings.initial_penalty;
    let mut radius = settings.initial_radius;
    // The last step's size: half of it is the reach of the first inequality rows of the
    // next QP (smaller working sets and a few more lazy re-solves cost less than larger
    // ones).
    let mut last_step = radius;
    // The quasi-Newton approximation B of the Lagrangian's Hessian beyond Gauss–Newton
    // (m × m, symmetric; 0 until the first update).
    let mut hessian = vec![0.0; m * m];
    let mut status = Status::MaxIterations;
    let mut iterations = 0;
    let mut qp_failures = 0;
    let mut qp_seconds = 0.0;
    for it in 1..=settings.max_iterations {
        iterations = it;
        let merit = lin.merit(rho);
        let qp_started = std::time::Instant::now();
        let qp = qp_step(&lin, &x, lo, hi, radius, 0.5 * last_step, rho, m, &hessian);
        qp_seconds += qp_started.elapsed().as_secs_f64();
        let (step, multipliers) = match qp {
            Ok(q) => {
                qp_failures = 0;
                (q.d, (q.lambda, q.mu_active))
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
        let predicted = merit - model_merit(&lin, &step, rho, m, &hessian);
        let step_norm = step.iter().fold(0.0f64, |a, d| a.max(d.abs()));
        last_step = step_norm;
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
                progress(&Iteration::at(it, &lin, step_norm, radius, rho, false));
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
            let onto_bound = settings.stop_near_lower_bound.is_some_and(|f| {
                (0..m).any(|a| {
                    lo[a] > 0.0 && x[a] >= lo[a] * (1.0 + f) && trial[a] < lo[a] * (1.0 + f)
                })
            });
            x = trial;
            if onto_bound {
                if let Ok(t) = trial_lin {
                    lin = t;
                }
                status = Status::AtLowerBound;
                progress(&Iteration::at(it, &lin, step_norm, radius, rho, true));
                break;
            }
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
                    let old = std::mem::replace(&mut lin, problem.evaluate(&x, true)?);
                    evals.0 += 1;
                    if use_quasi_newton && was_exact {
                        quasi_newton_update(&mut hessian, &old, &lin, &multipliers, &taken, m);
                    }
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
        progress(&Iteration::at(it, &lin, step_norm, radius, rho, accepted));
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

/// The structured BFGS update (Dennis, Gay and Welsch) of `b`, the part of the
/// Lagrangian's Hessian that Gauss–Newton leaves out (`Σ 2rᵢ∇²rᵢ + Σ λ∇²h + Σ μ∇²g`),
/// after the step `s` from `old` to `new` (both exact linearizations), with the
/// multipliers (λ, μ) of the step's QP: `y = 2(J₊ − J)ᵀr₊ + (H₊ − H)ᵀλ + (G₊ − G)ᵀμ`,
/// Powell-damped so that `b` stays positive semi-definite (the QP convex).
fn quasi_newton_update(
    b: &mut [f64],
    old: &Linearization,
    new: &Linearization,
    multipliers: &(Vec<f64>, Vec<f64>),
    s: &[f64],
    m: usize,
) {
    if old.jr.len() != new.jr.len() || old.jh.len() != new.jh.len() || old.jg.len() != new.jg.len()
    {
        return;
    }
    let mut y = vec![0.0; m];
    let mut add = |j_new: &[f64], j_old: &[f64], w: &[f64], scale: f64| {
        for (i, wi) in w.iter().enumerate() {
            if *wi == 0.0 {
                continue;
            }
            for (a, ya) in y.iter_mut().enumerate() {
                if let (Some(jn), Some(jo)) = (j_new.get(i * m + a), j_old.get(i * m + a)) {
                    *ya += scale * (jn - jo) * wi;
                }
            }
        }
    };
    add(&new.jr, &old.jr, &new.r, 2.0);
    add(&new.jh, &old.jh, &multipliers.0, 1.0);
    add(&new.jg, &old.jg, &multipliers.1, 1.0);
    let bs: Vec<f64> = (0..m)
        .map(|a| (0..m).map(|c| b[a * m + c] * s[c]).sum())
        .collect();
    let sbs: f64 = s.iter().zip(&bs).map(|(x, y)| x * y).sum();
    let mut sy: f64 = s.iter().zip(&y).map(|(x, y)| x * y).sum();
    if sbs > 0.0 && sy < 0.2 * sbs {
        let theta = 0.8 * sbs / (sbs - sy);
        for (ya, ba) in y.iter_mut().zip(&bs) {
            *ya = theta * *ya + (1.0 - theta) * ba;
        }
        sy = s.iter().zip(&y).map(|(x, y)| x * y).sum();
    }
    let ss: f64 = s.iter().map(|v| v * v).sum();
    if sy <= 1e-12 * ss.max(1e-300) {
        return;
    }
    for a in 0..m {
        for c in 0..m {
            let mut v = b[a * m + c] + y[a] * y[c] / sy;
            if sbs > 0.0 {
                v -= bs[a] * bs[c] / sbs;
            }
            b[a * m + c] = v;
        }
    }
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

/// The QP's model of the merit at step `d`:
/// Σ (r + J·d)² + ½dᵀBd + ρ·(Σ|h + H·d| + Σ max(0, g + G·d)), B the quasi-Newton term.
fn model_merit(lin: &Linearization, d: &[f64], rho: f64, m: usize, hessian: &[f64]) -> f64 {
    let lin_rows = |v: &[f64], j: &[f64]| -> Vec<f64> {
        v.iter()
            .enumerate()
            .map(|(i, vi)| vi + row(j, i, m).iter().zip(d).map(|(a, b)| a * b).sum::<f64>())
            .collect()
    };
    let r = lin_rows(&lin.r, &lin.jr);
    let h = lin_rows(&lin.h, &lin.jh);
    let g = lin_rows(&lin.g, &lin.jg);
    let mut curvature = 0.0;
    for (a, da) in d.iter().enumerate() {
        for (b, db) in d.iter().enumerate() {
            curvature += da * hessian.get(a * m + b).copied().unwrap_or(0.0) * db;
        }
    }
    r.iter().map(|v| v * v).sum::<f64>()
        + 0.5 * curvature
        + rho * (h.iter().map(|v| v.abs()).sum::<f64>() + g.iter().map(|v| v.max(0.0)).sum::<f64>())
}

fn row(j: &[f64], i: usize, m: usize) -> &[f64] {
    j.get(i * m..(i + 1) * m).unwrap_or(&[])
}

/// Solves the QP of one iteration; returns the step d.
///
/// The inequality rows enter lazily. Rows that cannot become active within the trust
/// region (`g + Σ|G|·Δ ≤ 0`) are left out for good; of the others, the QP is first
/// solved with those that could become active within `reach` (≤ Δ: about the size of
/// the last step), then every left-out row that the solution violates (`g + G·d > 0`,
/// to [`LAZY_SLACK`]) is added and the QP solved again, until none is. The last QP is
/// then the full one's relaxation whose solution meets every left-out row with a zero
/// slack, so it is the full QP's solution: the result is that of the full QP, at the
/// cost of QPs with the near-active rows only.
#[allow(clippy::too_many_arguments)]
fn qp_step(
    lin: &Linearization,
    x: &[f64],
    lo: &[f64],
    hi: &[f64],
    radius: f64,
    reach: f64,
    rho: f64,
    m: usize,
    hessian: &[f64],
) -> Result<QpStep> {
    let spread = |i: usize| row(&lin.jg, i, m).iter().map(|a| a.abs()).sum::<f64>();
    // The inequality rows that could become active within the trust region.
    let candidates: Vec<usize> = (0..lin.g.len())
        .filter(|&i| lin.g[i] + spread(i) * radius > 0.0)
        .collect();
    let reach = reach.clamp(0.0, radius);
    let mut working: Vec<usize> = candidates
        .iter()
        .copied()
        .filter(|&i| lin.g[i] + spread(i) * reach > 0.0)
        .collect();
    // P: 2·(JᵀJ + λI) on the d block (upper triangle), λ a small regularisation;
    // q: 2·Jᵀr on d.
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
    // The quasi-Newton term: P/2 = JᵀJ + B/2.
    for a in 0..m {
        for b in a..m {
            jtj[a * m + b] += 0.5 * hessian.get(a * m + b).copied().unwrap_or(0.0);
        }
    }
    let trace: f64 = (0..m).map(|a| jtj[a * m + a]).sum();
    let lambda = 1e-9 * (trace / m as f64).max(1e-12) + 1e-12;
    let grad: Vec<f64> = (0..m)
        .map(|a| {
            2.0 * (0..lin.r.len())
                .map(|i| lin.jr[i * m + a] * lin.r[i])
                .sum::<f64>()
        })
        .collect();
    loop {
        let qp = qp_solve(
            lin, x, lo, hi, radius, rho, m, &jtj, lambda, &grad, &working,
        )?;
        let d = &qp.d;
        let missing: Vec<usize> = candidates
            .iter()
            .copied()
            .filter(|i| !working.contains(i))
            .filter(|&i| {
                let gd: f64 = row(&lin.jg, i, m).iter().zip(d).map(|(a, b)| a * b).sum();
                lin.g[i] + gd > LAZY_SLACK
            })
            .collect();
        if missing.is_empty() {
            let mut mu = vec![0.0; lin.g.len()];
            for (&i, &z) in working.iter().zip(&qp.mu_active) {
                mu[i] = z;
            }
            return Ok(QpStep {
                mu_active: mu,
                ..qp
            });
        }
        working.extend(missing);
        working.sort_unstable();
    }
}

/// A QP's step and multipliers.
struct QpStep {
    /// The step d.
    d: Vec<f64>,
    /// Multipliers of the linearized equalities (λ of `∇f + Hᵀλ + Gᵀμ = 0`, f = Σ r²).
    lambda: Vec<f64>,
    /// Multipliers of the inequalities (of the working set inside [`qp_solve`]; of every
    /// row, 0 for those left out, from [`qp_step`]).
    mu_active: Vec<f64>,
}

/// A left-out inequality row counts as met by a QP's step when its linearization is at
/// most this (scaled constraints: 1 is the tolerance).
const LAZY_SLACK: f64 = 1e-7;

/// The QP of one iteration with the inequality rows `active` (see [`qp_step`]).
#[allow(clippy::too_many_arguments)]
fn qp_solve(
    lin: &Linearization,
    x: &[f64],
    lo: &[f64],
    hi: &[f64],
    radius: f64,
    rho: f64,
    m: usize,
    jtj: &[f64],
    lambda: f64,
    grad: &[f64],
    active: &[usize],
) -> Result<QpStep> {
    let ne = lin.h.len();
    let ni = active.len();
    let nv = m + 2 * ne + ni;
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
    q[..m].copy_from_slice(grad);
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
    // Without iterative refinement of the KKT solves: the step need not be more accurate
    // than the actual merit decrease can tell, and on strategy 3 the refinement took
    // about a third of the QP time for the same iterations and cost
    // (docs/PERFORMANCE.md, "Synthesis").
    let settings = DefaultSettingsBuilder::default()
        .verbose(false)
        .max_iter(100)
        .iterative_refinement_enable(false)
        .build()
        .map_err(|e| Error::Synthesis(format!("QP settings: {e}")))?;
    let mut solver = DefaultSolver::new(&p, &q, &a_mat, &b, &cones, settings)
        .map_err(|e| Error::Synthesis(format!("QP setup: {e}")))?;
    solver.solve();
    match solver.solution.status {
        SolverStatus::Solved | SolverStatus::AlmostSolved => {
            let z = &solver.solution.z;
            Ok(QpStep {
                d: solver.solution.x[..m].to_vec(),
                lambda: z[..ne].to_vec(),
                mu_active: z[ne..ne + ni].to_vec(),
            })
        }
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

    /// Σ (xᵢ − 2)² over 6 variables with 40 dense inequality rows
    /// `cᵢ·x ≤ 1 + i/10` (cᵢ of mixed signs) and the equality x0² + x1² = 1 (curved: its
    /// multiplier's curvature is what Gauss–Newton leaves out): enough rows that the
    /// lazy QP leaves some out.
    struct ManyRows;
    impl Problem for ManyRows {
        fn m(&self) -> usize {
            6
        }
        fn evaluate(&self, x: &[f64], jacobian: bool) -> Result<Linearization> {
            let coef = |i: usize, a: usize| (((i * 7 + a * 3) % 11) as f64 - 4.0) / 4.0;
            let mut l = Linearization {
                r: x.iter().map(|v| v - 2.0).collect(),
                h: vec![(x[0] * x[0] + x[1] * x[1] - 1.0) / 1e-3],
                ..Default::default()
            };
            for i in 0..40 {
                l.g.push(
                    ((0..6).map(|a| coef(i, a) * x[a]).sum::<f64>() - 1.0 - i as f64 / 10.0) / 1e-3,
                );
            }
            if jacobian {
                for a in 0..6 {
                    l.jr.extend((0..6).map(|b| if a == b { 1.0 } else { 0.0 }));
                }
                l.jh = vec![2.0 * x[0] / 1e-3, 2.0 * x[1] / 1e-3, 0.0, 0.0, 0.0, 0.0];
                for i in 0..40 {
                    l.jg.extend((0..6).map(|a| coef(i, a) / 1e-3));
                }
            }
            Ok(l)
        }
    }

    #[test]
    fn the_lazy_qp_equals_the_full_one() {
        // From a few points and radii, the QP with rows added lazily from an empty
        // working set (reach 0) gives the step of the QP with every candidate row from
        // the start (reach = radius), within Clarabel's accuracy (components at the
        // trust region's edge agree to some 10⁻⁵ of it).
        let m = 6;
        let (lo, hi) = (vec![-5.0; m], vec![5.0; m]);
        let zero = vec![0.0; m * m];
        let mut compared = 0;
        for (k, radius) in [0.05, 0.3, 1.0, 3.0].into_iter().enumerate() {
            let x: Vec<f64> = (0..m).map(|a| ((a + k) % 4) as f64 * 0.4 - 0.5).collect();
            let lin = ManyRows.evaluate(&x, true).unwrap();
            let full = qp_step(&lin, &x, &lo, &hi, radius, radius, 100.0, m, &zero).unwrap();
            let lazy = qp_step(&lin, &x, &lo, &hi, radius, 0.0, 100.0, m, &zero).unwrap();
            // The ℓ1 terms can make the minimiser a face, so compare the QP's optimal
            // value (its model of the merit), and check that the lazy step stays in the
            // region.
            let (vf, vl) = (
                model_merit(&lin, &full.d, 100.0, m, &zero),
                model_merit(&lin, &lazy.d, 100.0, m, &zero),
            );
            assert!(
                (vf - vl).abs() <= 1e-6 * (1.0 + vf.abs()),
                "radius {radius}: {vf} {vl}"
            );
            assert!(lazy.d.iter().all(|v| v.abs() <= radius * (1.0 + 1e-9)));
            compared += 1;
        }
        assert_eq!(compared, 4);
    }

    /// Σ (xᵢ − 2)² over 3 variables on the circle x0² + x1² = 1: the multiplier's
    /// curvature (2λ·I on x0, x1) is what Gauss–Newton leaves out.
    struct Circle;
    impl Problem for Circle {
        fn m(&self) -> usize {
            3
        }
        fn evaluate(&self, x: &[f64], jacobian: bool) -> Result<Linearization> {
            Ok(Linearization {
                r: x.iter().map(|v| v - 2.0).collect(),
                jr: if jacobian {
                    vec![1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
                } else {
                    vec![]
                },
                h: vec![(x[0] * x[0] + x[1] * x[1] - 1.0) / 1e-2],
                jh: if jacobian {
                    vec![2.0 * x[0] / 1e-2, 2.0 * x[1] / 1e-2, 0.0]
                } else {
                    vec![]
                },
                ..Default::default()
            })
        }
    }

    #[test]
    fn quasi_newton_reaches_a_curved_constrained_minimum_that_gauss_newton_does_not() {
        let run = |q: QuasiNewton| {
            solve(
                &Circle,
                &[1.0, 0.0, 0.0],
                &[-5.0; 3],
                &[5.0; 3],
                &Settings {
                    max_iterations: 200,
                    max_radius: 5.0,
                    quasi_newton: q,
                    ..Default::default()
                },
                &mut |_| {},
            )
            .unwrap()
        };
        let (gn, qn) = (run(QuasiNewton::Never), run(QuasiNewton::Always));
        // The minimum: x0 = x1 = 1/√2, x2 = 2; cost 2·(2 − 1/√2)².
        let exact = 2.0 * (2.0 - 0.5f64.sqrt()).powi(2);
        assert_eq!(qn.status, Status::Converged, "{qn:?}");
        assert!(qn.violation <= 1.0, "{qn:?}");
        assert!((qn.cost - exact).abs() <= 1e-6 * exact, "{qn:?}");
        // Gauss–Newton, which leaves out the constraint's curvature, is still far from
        // it after as many iterations.
        assert!(
            gn.cost - exact > 100.0 * (qn.cost - exact).abs(),
            "Gauss–Newton {gn:?}"
        );
    }

    /// Σ (xᵢ − cᵢ)² with c = (−1, 0.5): x0 is driven onto its lower bound 0.1.
    struct ToTheFloor;
    impl Problem for ToTheFloor {
        fn m(&self) -> usize {
            2
        }
        fn evaluate(&self, x: &[f64], jacobian: bool) -> Result<Linearization> {
            Ok(Linearization {
                r: vec![x[0] + 1.0, x[1] - 0.5],
                jr: if jacobian {
                    vec![1.0, 0.0, 0.0, 1.0]
                } else {
                    vec![]
                },
                ..Default::default()
            })
        }
    }

    #[test]
    fn a_step_onto_the_lower_bound_stops_the_solve_when_asked() {
        let (lo, hi) = ([0.1, 0.1], [1.0, 1.0]);
        let run = |stop: Option<f64>| {
            let mut accepted = 0;
            let s = solve(
                &ToTheFloor,
                &[0.9, 0.9],
                &lo,
                &hi,
                &Settings {
                    initial_radius: 0.2,
                    stop_near_lower_bound: stop,
                    ..Default::default()
                },
                &mut |it| accepted += usize::from(it.accepted),
            )
            .unwrap();
            (s, accepted)
        };
        let (free, _) = run(None);
        assert_eq!(free.status, Status::Converged, "{free:?}");
        assert!((free.x[0] - 0.1).abs() < 1e-9 && (free.x[1] - 0.5).abs() < 1e-6);
        // Stops at the first accepted step that brings x0 below 1.5·lo = 0.15, without
        // evaluating the Jacobian there (one fewer than accepted steps plus the start).
        let (stopped, accepted) = run(Some(0.5));
        assert_eq!(stopped.status, Status::AtLowerBound, "{stopped:?}");
        assert!(stopped.x[0] < 0.15, "{stopped:?}");
        assert!(stopped.linearization.jr.is_empty(), "{stopped:?}");
        assert_eq!(stopped.evaluations.0, accepted, "{stopped:?}");
        assert!(stopped.iterations < free.iterations, "{stopped:?} {free:?}");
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
