//! One frame's load-sharing problem on Clarabel (step 2 of M7).
//!
//! Variables `x = [a_1 … a_N, To_1 … To_m]` (and `s` for CF4). Clarabel's form is
//! `min ½xᵀPx + qᵀx` s.t. `Ax + s_c = b`, `s_c ∈ K`, with the rows:
//!
//! * zero cone (m rows): `Σ_j r_jk·ψ_j·c_j·a_j + To_k = T_k − Σ_j r_jk·p_j`, where
//!   `c_j` (N) is the force per unit activation, `p_j` (N) the unscaled passive force
//!   (0 unless the strict force model is chosen) and ψ_j the fatigue factor;
//! * non-negative cone: `−a_j ≤ 0`, `a_j ≤ 1`, `To_k ≤ ub_k`, `−To_k ≤ −lb_k`; for CF4
//!   also `w_j·a_j − s ≤ 0` and `±To_k/To,max,k − s ≤ 0`.
//!
//! The sparsity structure depends only on which joints each muscle spans (a moment arm
//! non-zero somewhere in the cycle) and on the cost, so one solver is set up per run and
//! its data are replaced frame by frame (`update_P/q/A/b`), which skips the symbolic
//! factorisation after the first frame.
//!
//! CF1–CF3 first go through the fast path ([`super::dense`], a dual Newton method
//! warm-started from the previous frame); Clarabel runs only when the fast path does not
//! certify the optimum (an infeasible frame, a zero weight), and stays the reference
//! ([`FrameSolver::set_fast_path`] turns the fast paths off). CF4 first goes through
//! its own fast path ([`super::minimax`], an exact dual pair search warm-started from the
//! previous frame's optimal pair), which also certifies infeasible frames by a Farkas
//! direction; Clarabel runs when it certifies neither.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};

use super::dense::{DualNewton, SeparableQp};
use super::minimax::{MinimaxLp, Outcome, PairSearch};
use crate::{Error, Result};

/// The numbers of one frame's problem.
#[derive(Debug, Clone, PartialEq)]
pub struct FrameData {
    /// Net moments T_k (N·m).
    pub moment_nm: Vec<f64>,
    /// Moment arms r_jk (m), `[muscle][joint]`.
    pub arm_m: Vec<Vec<f64>>,
    /// Force per unit activation c_j·ψ_j as delivered (N).
    pub force_per_activation_n: Vec<f64>,
    /// Unscaled passive force p_j (N).
    pub passive_n: Vec<f64>,
    /// Orthosis torque bounds (lb_k, ub_k) (N·m).
    pub bounds_nm: Vec<(f64, f64)>,
    /// Quadratic weight of each activation in the cost, `w_a,j` in `Σ w_a,j·a_j²`
    /// (dimensionless; CF1–CF3), or the ratio weight `w_j` in `w_j·a_j ≤ s` (CF4).
    pub activation_weight: Vec<f64>,
    /// Quadratic weight of each orthosis torque, `w_o,k` in `Σ w_o,k·To_k²`
    /// ((N·m)⁻²; CF1–CF3), or `1/To,max,k` in `|To_k|/To,max,k ≤ s` (CF4; 0 for a joint
    /// without a motor).
    pub torque_weight: Vec<f64>,
}

/// How a frame ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FrameStatus {
    /// Solved: certified by the fast path (equality residual ≤ 1e-10·(1 + ‖b‖∞) N·m
    /// with the KKT conditions exact by construction) or to Clarabel's full accuracy.
    Solved,
    /// Solved to Clarabel's reduced accuracy.
    AlmostSolved,
    /// No activations in [0, 1] and orthosis torques within their bounds meet the
    /// torque equality (certified: a Farkas direction from the fast path, along which
    /// the bounded actuators fall short of the net moment by more than 1e-7 N·m, or
    /// Clarabel's primal infeasibility certificate).
    Infeasible,
    /// The solver stopped without a solution or a certificate (iteration limit,
    /// numerical trouble).
    Failed,
}

impl FrameStatus {
    /// Whether the frame has a solution.
    pub fn is_solved(self) -> bool {
        matches!(self, FrameStatus::Solved | FrameStatus::AlmostSolved)
    }

    /// The name written in outputs.
    pub fn name(self) -> &'static str {
        match self {
            FrameStatus::Solved => "solved",
            FrameStatus::AlmostSolved => "almost_solved",
            FrameStatus::Infeasible => "infeasible",
            FrameStatus::Failed => "failed",
        }
    }

    /// The numeric code written in CSV `status` columns: 0 solved, 1 almost solved,
    /// 2 infeasible, 3 failed.
    pub fn code(self) -> f64 {
        match self {
            FrameStatus::Solved => 0.0,
            FrameStatus::AlmostSolved => 1.0,
            FrameStatus::Infeasible => 2.0,
            FrameStatus::Failed => 3.0,
        }
    }
}

/// One frame's answer.
#[derive(Debug, Clone, PartialEq)]
pub struct FrameAnswer {
    /// How it ended.
    pub status: FrameStatus,
    /// Activations (dimensionless, in [0, 1]; NaN when not solved).
    pub activation: Vec<f64>,
    /// Orthosis torques (N·m, within bounds; NaN when not solved).
    pub orthosis_nm: Vec<f64>,
    /// Solver iterations: Newton steps (CF1–CF3) or pivots (CF4) of the fast path, or
    /// Clarabel's interior-point iterations (see [`FrameAnswer::fast`]).
    pub iterations: u32,
    /// Whether a fast path (dual Newton for CF1–CF3, pair search for CF4) certified
    /// this answer; false when it came from Clarabel.
    pub fast: bool,
}

/// A reusable frame solver for a fixed structure.
pub struct FrameSolver {
    n_muscles: usize,
    n_joints: usize,
    minimax: bool,
    /// Structural pattern: for each muscle the joints it spans.
    spans: Vec<Vec<usize>>,
    solver: Option<DefaultSolver<f64>>,
    cones: Vec<SupportedConeT<f64>>,
    // Work buffers.
    p_vals: Vec<f64>,
    q: Vec<f64>,
    a_vals: Vec<f64>,
    b: Vec<f64>,
    a_colptr: Vec<usize>,
    a_rowval: Vec<usize>,
    p_colptr: Vec<usize>,
    p_rowval: Vec<usize>,
    /// The fast path (CF1–CF3) and whether it is used.
    fast: DualNewton,
    use_fast: bool,
    f_h: Vec<f64>,
    f_cols: Vec<f64>,
    f_b: Vec<f64>,
    f_lower: Vec<f64>,
    f_upper: Vec<f64>,
    f_x: Vec<f64>,
    /// The pair search and its effort weights: CF4's fast path, or on CF1–CF3 frames
    /// the dual Newton method does not certify, the test of whether the frame is
    /// infeasible (a solver serves one cost, so one warm start).
    pairs: PairSearch,
    f_w: Vec<f64>,
}

impl std::fmt::Debug for FrameSolver {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("FrameSolver")
            .field("n_muscles", &self.n_muscles)
            .field("n_joints", &self.n_joints)
            .field("minimax", &self.minimax)
            .field("spans", &self.spans)
            .finish_non_exhaustive()
    }
}

fn settings() -> Result<DefaultSettings<f64>> {
    // Presolve off so that the data may be replaced between frames. Iterative
    // refinement off: on these small, well-scaled KKT systems it cost about a quarter
    // of the time. The absolute gap tolerance far below the default 1e-8 because a
    // frame's optimal cost can be ~1e-3 (CF1), where 1e-8 absolute would be only 1e-5
    // relative; the relative one 1e-9. The torque equality does not rest on these:
    // `solve` takes the orthosis torque from it.
    DefaultSettingsBuilder::default()
        .verbose(false)
        .presolve_enable(false)
        .iterative_refinement_enable(false)
        .tol_gap_abs(1e-13)
        .tol_gap_rel(1e-9)
        .max_iter(200)
        .build()
        .map_err(|e| Error::Coactuation(format!("solver settings: {e}")))
}

impl FrameSolver {
    /// A solver for `spans[j]` = the joints muscle j spans (sorted), `n_joints` joints,
    /// a quadratic cost (CF1–CF3) or the minimax LP (CF4).
    pub fn new(spans: Vec<Vec<usize>>, n_joints: usize, minimax: bool) -> Self {
        let n_muscles = spans.len();
        let (nm, nj) = (n_muscles, n_joints);
        // Row layout.
        let row_eq = |k: usize| k;
        let row_a = |j: usize| nj + 2 * j;
        let row_t = |k: usize| nj + 2 * nm + 2 * k;
        let row_sa = |j: usize| nj + 2 * nm + 2 * nj + j;
        let row_st = |k: usize| nj + 2 * nm + 2 * nj + nm + 2 * k;
        let mut colptr = vec![0usize];
        let mut rowval = Vec::new();
        for span in &spans {
            let j = colptr.len() - 1;
            for &k in span {
                rowval.push(row_eq(k));
            }
            rowval.push(row_a(j));
            rowval.push(row_a(j) + 1);
            if minimax {
                rowval.push(row_sa(j));
            }
            colptr.push(rowval.len());
        }
        for k in 0..nj {
            rowval.push(row_eq(k));
            rowval.push(row_t(k));
            rowval.push(row_t(k) + 1);
            if minimax {
                rowval.push(row_st(k));
                rowval.push(row_st(k) + 1);
            }
            colptr.push(rowval.len());
        }
        if minimax {
            for j in 0..nm {
                rowval.push(row_sa(j));
            }
            for k in 0..nj {
                rowval.push(row_st(k));
                rowval.push(row_st(k) + 1);
            }
            colptr.push(rowval.len());
        }
        let nvar = nm + nj + usize::from(minimax);
        let (p_colptr, p_rowval) = if minimax {
            (vec![0; nvar + 1], Vec::new())
        } else {
            ((0..=nvar).collect(), (0..nvar).collect())
        };
        let m_ineq = 2 * nm + 2 * nj + if minimax { nm + 2 * nj } else { 0 };
        FrameSolver {
            n_muscles,
            n_joints,
            minimax,
            spans,
            solver: None,
            cones: vec![
                SupportedConeT::ZeroConeT(nj),
                SupportedConeT::NonnegativeConeT(m_ineq),
            ],
            p_vals: vec![0.0; p_rowval.len()],
            q: vec![0.0; nvar],
            a_vals: vec![0.0; rowval.len()],
            b: vec![0.0; nj + m_ineq],
            a_colptr: colptr,
            a_rowval: rowval,
            p_colptr,
            p_rowval,
            fast: DualNewton::new(nj),
            use_fast: true,
            f_h: vec![0.0; nm + nj],
            f_cols: vec![0.0; (nm + nj) * nj],
            f_b: vec![0.0; nj],
            f_lower: vec![0.0; nm + nj],
            f_upper: vec![0.0; nm + nj],
            f_x: vec![0.0; nm + nj],
            pairs: PairSearch::new(),
            f_w: vec![0.0; nm + nj],
        }
    }

    /// Uses the fast paths (`true`, the default: the dual Newton method for CF1–CF3,
    /// the pair search for CF4) or Clarabel alone (`false`, the reference).
    pub fn set_fast_path(&mut self, on: bool) {
        self.use_fast = on;
    }

    /// The dense data shared by both fast paths: columns, right-hand side, bounds.
    fn fill_dense(&mut self, d: &FrameData) {
        let (nm, nj) = (self.n_muscles, self.n_joints);
        for j in 0..nm {
            let c = d.force_per_activation_n[j];
            for k in 0..nj {
                self.f_cols[j * nj + k] = d.arm_m[j][k] * c;
            }
            self.f_lower[j] = 0.0;
            self.f_upper[j] = 1.0;
        }
        for k in 0..nj {
            let i = nm + k;
            for r in 0..nj {
                self.f_cols[i * nj + r] = if r == k { 1.0 } else { 0.0 };
            }
            let (lb, ub) = d.bounds_nm[k];
            self.f_lower[i] = lb;
            self.f_upper[i] = ub;
            let passive: f64 = (0..nm).map(|j| d.arm_m[j][k] * d.passive_n[j]).sum();
            self.f_b[k] = d.moment_nm[k] - passive;
        }
    }

    /// The CF1–CF3 fast path on frame `d`: the activations and orthosis torques (before
    /// the equality projection) in `f_x`, and the Newton steps, or `None` if not
    /// certified.
    fn solve_fast(&mut self, d: &FrameData) -> Option<u32> {
        let (nm, nj) = (self.n_muscles, self.n_joints);
        self.fill_dense(d);
        for j in 0..nm {
            self.f_h[j] = 2.0 * d.activation_weight[j];
        }
        for k in 0..nj {
            self.f_h[nm + k] = 2.0 * d.torque_weight[k];
        }
        let qp = SeparableQp {
            h: &self.f_h,
            cols: &self.f_cols,
            b: &self.f_b,
            lower: &self.f_lower,
            upper: &self.f_upper,
        };
        self.fast.solve(&qp, &mut self.f_x)
    }

    /// After the dual Newton method failed on the frame whose dense data `fill_dense`
    /// left: whether the pair search finds a Farkas direction, i.e. no activations and
    /// orthosis torques within their bounds meet the torque equality. The feasible set
    /// does not depend on the cost, so the search runs CF4's LP with each variable's
    /// effort relative to its range (any positive weights would do).
    fn farkas_infeasible(&mut self) -> bool {
        if self.n_joints != 3 {
            return false;
        }
        for (w, (l, u)) in self
            .f_w
            .iter_mut()
            .zip(self.f_lower.iter().zip(self.f_upper.iter()))
        {
            *w = if u > l { 1.0 / (u - l) } else { 0.0 };
        }
        matches!(self.pair_search(), Outcome::Infeasible { .. })
    }

    /// The CF4 fast path on frame `d` (the point in `f_x`).
    fn solve_fast_minimax(&mut self, d: &FrameData) -> Outcome {
        let (nm, nj) = (self.n_muscles, self.n_joints);
        if nj != 3 {
            return Outcome::Unknown;
        }
        self.fill_dense(d);
        self.f_w[..nm].copy_from_slice(&d.activation_weight);
        self.f_w[nm..].copy_from_slice(&d.torque_weight);
        self.pair_search()
    }

    /// The pair search on the dense data `fill_dense` left and the weights in `f_w`
    /// (the point in `f_x`).
    fn pair_search(&mut self) -> Outcome {
        let lp = MinimaxLp {
            cols: &self.f_cols,
            b: &self.f_b,
            lower: &self.f_lower,
            upper: &self.f_upper,
            weight: &self.f_w,
        };
        self.pairs.solve(&lp, &mut self.f_x)
    }

    /// Fills the work buffers from a frame, in the structure's order.
    fn fill(&mut self, d: &FrameData) {
        let (nm, nj) = (self.n_muscles, self.n_joints);
        let mut v = 0usize;
        let mut put = |vals: &mut Vec<f64>, x: f64| {
            vals[v] = x;
            v += 1;
        };
        for j in 0..nm {
            let c = d.force_per_activation_n[j];
            for &k in &self.spans[j] {
                put(&mut self.a_vals, d.arm_m[j][k] * c);
            }
            put(&mut self.a_vals, -1.0);
            put(&mut self.a_vals, 1.0);
            if self.minimax {
                put(&mut self.a_vals, d.activation_weight[j]);
            }
        }
        for k in 0..nj {
            put(&mut self.a_vals, 1.0);
            put(&mut self.a_vals, 1.0);
            put(&mut self.a_vals, -1.0);
            if self.minimax {
                put(&mut self.a_vals, d.torque_weight[k]);
                put(&mut self.a_vals, -d.torque_weight[k]);
            }
        }
        if self.minimax {
            for _ in 0..nm + 2 * nj {
                put(&mut self.a_vals, -1.0);
            }
        }
        // b.
        for k in 0..nj {
            let passive: f64 = (0..nm).map(|j| d.arm_m[j][k] * d.passive_n[j]).sum();
            self.b[k] = d.moment_nm[k] - passive;
        }
        for j in 0..nm {
            self.b[nj + 2 * j] = 0.0;
            self.b[nj + 2 * j + 1] = 1.0;
        }
        for k in 0..nj {
            let (lb, ub) = d.bounds_nm[k];
            self.b[nj + 2 * nm + 2 * k] = ub;
            self.b[nj + 2 * nm + 2 * k + 1] = -lb;
        }
        for x in self.b.iter_mut().skip(nj + 2 * nm + 2 * nj) {
            *x = 0.0;
        }
        // P and q: ½xᵀPx with P = 2·diag(w).
        if self.minimax {
            self.q.iter_mut().for_each(|x| *x = 0.0);
            if let Some(last) = self.q.last_mut() {
                *last = 1.0;
            }
        } else {
            for j in 0..nm {
                self.p_vals[j] = 2.0 * d.activation_weight[j];
            }
            for k in 0..nj {
                self.p_vals[nm + k] = 2.0 * d.torque_weight[k];
            }
            self.q.iter_mut().for_each(|x| *x = 0.0);
        }
    }

    /// Solves one frame. A frame whose data do not fit the structure (a moment arm
    /// about a joint the muscle was not declared to span) is an error.
    pub fn solve(&mut self, d: &FrameData) -> Result<FrameAnswer> {
        let (nm, nj) = (self.n_muscles, self.n_joints);
        for (j, span) in self.spans.iter().enumerate() {
            for k in 0..nj {
                if !span.contains(&k) && d.arm_m[j][k] != 0.0 {
                    return Err(Error::Coactuation(format!(
                        "muscle {j} has a moment arm about joint {k}, which its structure does not include"
                    )));
                }
            }
        }
        if self.use_fast && self.minimax {
            match self.solve_fast_minimax(d) {
                Outcome::Optimal { pivots, .. } => {
                    let activation = self.f_x[..nm].to_vec();
                    return Ok(FrameAnswer::solved(d, activation, pivots, true));
                }
                Outcome::Infeasible { pivots } => {
                    return Ok(FrameAnswer::unsolved(
                        FrameStatus::Infeasible,
                        nm,
                        nj,
                        pivots,
                        true,
                    ));
                }
                Outcome::Unknown => {}
            }
        } else if self.use_fast {
            let solved = self.solve_fast(d);
            if solved.is_none() && self.farkas_infeasible() {
                let steps = crate::coactuation::dense::MAX_NEWTON;
                return Ok(FrameAnswer::unsolved(
                    FrameStatus::Infeasible,
                    nm,
                    nj,
                    steps,
                    true,
                ));
            }
            if let Some(steps) = solved {
                let activation = self.f_x[..nm].to_vec();
                return Ok(FrameAnswer::solved(d, activation, steps, true));
            }
        }
        self.fill(d);
        let nvar = self.q.len();
        let m = self.b.len();
        let solver = match self.solver.as_mut() {
            Some(s) => {
                let upd = (|| {
                    s.update_P(&self.p_vals)?;
                    s.update_q(&self.q)?;
                    s.update_A(&self.a_vals)?;
                    s.update_b(&self.b)
                })();
                upd.map_err(|e| Error::Coactuation(format!("solver data update: {e}")))?;
                s
            }
            None => {
                let p = CscMatrix::new(
                    nvar,
                    nvar,
                    self.p_colptr.clone(),
                    self.p_rowval.clone(),
                    self.p_vals.clone(),
                );
                let a = CscMatrix::new(
                    m,
                    nvar,
                    self.a_colptr.clone(),
                    self.a_rowval.clone(),
                    self.a_vals.clone(),
                );
                let s = DefaultSolver::new(&p, &self.q, &a, &self.b, &self.cones, settings()?)
                    .map_err(|e| Error::Coactuation(format!("solver setup: {e}")))?;
                self.solver.insert(s)
            }
        };
        solver.solve();
        let sol = &solver.solution;
        let status = match sol.status {
            SolverStatus::Solved => FrameStatus::Solved,
            SolverStatus::AlmostSolved => FrameStatus::AlmostSolved,
            SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => {
                FrameStatus::Infeasible
            }
            _ => FrameStatus::Failed,
        };
        if !status.is_solved() {
            return Ok(FrameAnswer::unsolved(status, nm, nj, sol.iterations, false));
        }
        // Clamp the activations into [0, 1] (interior-point iterates may sit a rounding
        // error outside), then take each orthosis torque from the torque equality, so
        // that the equality holds to rounding; clamp it into its bounds, which moves it
        // by at most the solver's residual (checked by the caller).
        let activation: Vec<f64> = sol.x[..nm].iter().map(|a| a.clamp(0.0, 1.0)).collect();
        let mut answer = FrameAnswer::solved(d, activation, sol.iterations, false);
        answer.status = status;
        Ok(answer)
    }
}

impl FrameAnswer {
    /// A solved frame: the activations, and the orthosis torques from the equality.
    fn solved(d: &FrameData, activation: Vec<f64>, iterations: u32, fast: bool) -> Self {
        FrameAnswer {
            status: FrameStatus::Solved,
            orthosis_nm: project_orthosis(d, &activation),
            activation,
            iterations,
            fast,
        }
    }

    /// A frame without a solution (`status` says why): NaN activations and torques.
    fn unsolved(status: FrameStatus, nm: usize, nj: usize, iterations: u32, fast: bool) -> Self {
        FrameAnswer {
            status,
            activation: vec![f64::NAN; nm],
            orthosis_nm: vec![f64::NAN; nj],
            iterations,
            fast,
        }
    }
}

/// Each orthosis torque from the torque equality given the activations, clamped into
/// its bounds (which moves it by at most the solver's residual, checked by the caller).
fn project_orthosis(d: &FrameData, activation: &[f64]) -> Vec<f64> {
    let nm = activation.len();
    (0..d.moment_nm.len())
        .map(|k| {
            let muscle: f64 = (0..nm)
                .map(|j| {
                    d.arm_m[j][k] * (activation[j] * d.force_per_activation_n[j] + d.passive_n[j])
                })
                .sum();
            let (lb, ub) = d.bounds_nm[k];
            (d.moment_nm[k] - muscle).clamp(lb, ub)
        })
        .collect()
}
