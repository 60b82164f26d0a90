//! Reference trajectories of the synthesis (paper 1 §2.2.2, §2.3.1; docs/models.md M5).
//!
//! Angles are knee flexion in degrees (0 = full extension), times in seconds.
//!
//! * [`quintic`]: the fifth-order polynomial from rest to the target with zero velocity
//!   and acceleration at both ends (strategy 1; the robotics point-to-point profile).
//! * [`EnergyOptimal`]: the trajectory of strategy 2 minimising eq. 12,
//!   `F_traj = ∫ |Γa·θ̇ref| dt`, where `Γa = Tq − Th` is the net muscular torque that
//!   the trajectory needs by eq. 2: `Γa = J·θ̈r + B·θ̇r + K·sin θr`, `θr = θ0 − θ`.
//!   The trajectory is the quintic plus `τ³(1 − τ)³·Σ cj·τ^j` (τ = t/t_end, j < 4),
//!   which keeps the boundary conditions for any `c`; `c` is found by a sequential
//!   linear program (Clarabel) with a trust region, fed by the exact derivatives of
//!   `Γa·θ̇` with respect to `c`.
//! * [`repetitive`]: the repetitive reference of the quadriceps-only validation
//!   (§2.3.1, eq. 18). The paper shows it only as a figure (Fig. 6c); here it is a
//!   sequence of extension–flexion cycles between the rest angle and a peak angle, each
//!   half-cycle a quintic, so that position, velocity and acceleration are continuous.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, NonnegativeConeT, SolverStatus,
};
use myostim_core::knee::JointParams;

use crate::{Error, Result};

/// A reference sampled on a time grid: angle (°), velocity (°/s), acceleration (°/s²).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Reference {
    /// Sample times (s).
    pub t_s: Vec<f64>,
    /// Knee flexion (degrees).
    pub angle_deg: Vec<f64>,
    /// Knee flexion velocity (degrees/s).
    pub velocity_deg_s: Vec<f64>,
    /// Knee flexion acceleration (degrees/s²).
    pub acceleration_deg_s2: Vec<f64>,
}

impl Reference {
    fn push(&mut self, t: f64, (a, v, acc): (f64, f64, f64)) {
        self.t_s.push(t);
        self.angle_deg.push(a);
        self.velocity_deg_s.push(v);
        self.acceleration_deg_s2.push(acc);
    }

    /// The angle (°) at `t_s`, linearly interpolated (held beyond the ends).
    pub fn angle_at(&self, t_s: f64) -> f64 {
        let i = self.t_s.partition_point(|&t| t < t_s);
        match (i.checked_sub(1), self.t_s.get(i)) {
            (None, _) => self.angle_deg.first().copied().unwrap_or(f64::NAN),
            (Some(j), None) => self.angle_deg.get(j).copied().unwrap_or(f64::NAN),
            (Some(j), Some(&t1)) => {
                let t0 = self.t_s[j];
                let (a0, a1) = (self.angle_deg[j], self.angle_deg[i]);
                if t1 > t0 {
                    a0 + (a1 - a0) * (t_s - t0) / (t1 - t0)
                } else {
                    a1
                }
            }
        }
    }
}

/// The normalised quintic s(τ) = 10τ³ − 15τ⁴ + 6τ⁵ and its first two derivatives.
fn s5(tau: f64) -> (f64, f64, f64) {
    let t2 = tau * tau;
    let t3 = t2 * tau;
    (
        t3 * (10.0 - 15.0 * tau + 6.0 * t2),
        30.0 * t2 * (1.0 - tau) * (1.0 - tau),
        60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau),
    )
}

/// The fifth-order polynomial from `from_deg` at t = 0 to `to_deg` at `duration_s`,
/// with zero velocity and acceleration at both ends: (angle °, °/s, °/s²) at `t_s`.
pub fn quintic(t_s: f64, duration_s: f64, from_deg: f64, to_deg: f64) -> (f64, f64, f64) {
    let tau = (t_s / duration_s).clamp(0.0, 1.0);
    let (s, ds, dds) = s5(tau);
    let span = to_deg - from_deg;
    (
        from_deg + span * s,
        span * ds / duration_s,
        span * dds / (duration_s * duration_s),
    )
}

/// The quintic of [`quintic`] sampled at `times`.
pub fn quintic_reference(times: &[f64], duration_s: f64, from_deg: f64, to_deg: f64) -> Reference {
    let mut r = Reference::default();
    for &t in times {
        r.push(t, quintic(t, duration_s, from_deg, to_deg));
    }
    r
}

/// The repetitive reference of the quadriceps-only validation: `cycles` cycles, each
/// a quintic from `rest_deg` to `peak_deg` then one back, over `duration_s`.
pub fn repetitive(
    times: &[f64],
    duration_s: f64,
    rest_deg: f64,
    peak_deg: f64,
    cycles: usize,
) -> Reference {
    let halves = (2 * cycles.max(1)) as f64;
    let half = duration_s / halves;
    let mut r = Reference::default();
    for &t in times {
        let k = ((t / half).floor()).clamp(0.0, halves - 1.0);
        let local = t - k * half;
        let up = (k as usize) % 2 == 0;
        let (a, b) = if up {
            (rest_deg, peak_deg)
        } else {
            (peak_deg, rest_deg)
        };
        r.push(t, quintic(local, half, a, b));
    }
    r
}

/// Coefficients of the shape terms of the energy-optimal trajectory.
pub const SHAPE_TERMS: usize = 4;

/// The energy-optimal trajectory of strategy 2 (eq. 12) and how it was found.
#[derive(Debug, Clone, PartialEq)]
pub struct EnergyOptimal {
    /// The shape coefficients `c` (dimensionless).
    pub coefficients: [f64; SHAPE_TERMS],
    /// F_traj of the quintic (J): the start of the search.
    pub f_traj_quintic_j: f64,
    /// F_traj of the result (J).
    pub f_traj_j: f64,
    /// Sequential-LP iterations.
    pub iterations: usize,
}

/// τ³(1 − τ)³·τ^j and its first two τ-derivatives.
fn shape(tau: f64, j: usize) -> (f64, f64, f64) {
    // g(τ) = τ^(3+j)·(1 − τ)³
    let p = 3 + j as i32;
    let pf = f64::from(p);
    let u = 1.0 - tau;
    let tp = |e: i32| if e < 0 { 0.0 } else { tau.powi(e) };
    let g = tp(p) * u * u * u;
    let dg = pf * tp(p - 1) * u * u * u - 3.0 * tp(p) * u * u;
    let ddg =
        pf * (pf - 1.0) * tp(p - 2) * u * u * u - 6.0 * pf * tp(p - 1) * u * u + 6.0 * tp(p) * u;
    (g, dg, ddg)
}

/// Angle (°), velocity (°/s), acceleration (°/s²).
type State = (f64, f64, f64);

/// The trajectory with shape coefficients `c`: (angle °, °/s, °/s²) and the partials
/// of each with respect to `c`.
fn shaped(
    t_s: f64,
    duration_s: f64,
    from_deg: f64,
    to_deg: f64,
    c: &[f64; SHAPE_TERMS],
) -> (State, [State; SHAPE_TERMS]) {
    let tau = (t_s / duration_s).clamp(0.0, 1.0);
    let (s, ds, dds) = s5(tau);
    let span = to_deg - from_deg;
    let (t1, t2) = (duration_s, duration_s * duration_s);
    let mut value = (s, ds, dds);
    let mut partials = [(0.0, 0.0, 0.0); SHAPE_TERMS];
    for (j, (cj, pj)) in c.iter().zip(partials.iter_mut()).enumerate() {
        let (g, dg, ddg) = shape(tau, j);
        value.0 += cj * g;
        value.1 += cj * dg;
        value.2 += cj * ddg;
        *pj = (span * g, span * dg / t1, span * ddg / t2);
    }
    (
        (
            from_deg + span * value.0,
            span * value.1 / t1,
            span * value.2 / t2,
        ),
        partials,
    )
}

/// Net muscular torque Γa (N·m) and its power Γa·θ̇ (W) for a reference state (°),
/// with the partials of the power with respect to the state's (°, °/s, °/s²).
fn power(j: &JointParams<f64>, (a, v, acc): (f64, f64, f64)) -> (f64, [f64; 3]) {
    let r = core::f64::consts::PI / 180.0;
    let (th, thd, thdd) = (a * r, v * r, acc * r);
    let theta_r = j.rest_angle - th;
    // θr = θ0 − θ: θ̇r = −θ̇, θ̈r = −θ̈.
    let gamma = -j.inertia * thdd - j.damping * thd + j.static_torque * theta_r.sin();
    let p = gamma * thd;
    let d_gamma_th = -j.static_torque * theta_r.cos();
    (
        p,
        [
            d_gamma_th * thd * r,
            (-j.damping * thd + gamma) * r,
            -j.inertia * thd * r,
        ],
    )
}

/// F_traj (eq. 12, J) of the quintic, on a grid of `points` intervals.
pub fn f_traj(
    joint: &JointParams<f64>,
    duration_s: f64,
    from_deg: f64,
    to_deg: f64,
    c: &[f64; SHAPE_TERMS],
    points: usize,
) -> f64 {
    let dt = duration_s / points as f64;
    (0..points)
        .map(|k| {
            let t = (k as f64 + 0.5) * dt;
            let (st, _) = shaped(t, duration_s, from_deg, to_deg, c);
            power(joint, st).0.abs() * dt
        })
        .sum()
}

impl EnergyOptimal {
    /// Finds the energy-optimal trajectory from `from_deg` to `to_deg` in `duration_s`
    /// for the joint `joint` (eq. 12), by sequential linear programming on the shape
    /// coefficients, each LP solved by Clarabel.
    pub fn solve(
        joint: &JointParams<f64>,
        duration_s: f64,
        from_deg: f64,
        to_deg: f64,
    ) -> Result<Self> {
        const POINTS: usize = 200;
        const BOUND: f64 = 20.0;
        let dt = duration_s / POINTS as f64;
        let times: Vec<f64> = (0..POINTS).map(|k| (k as f64 + 0.5) * dt).collect();
        let mut c = [0.0; SHAPE_TERMS];
        let start = f_traj(joint, duration_s, from_deg, to_deg, &c, POINTS);
        let mut f = start;
        let mut radius: f64 = 1.0;
        let mut iterations = 0;
        for _ in 0..40 {
            if radius < 1e-6 {
                break;
            }
            iterations += 1;
            // Linearise P_k(c + δ) ≈ P_k + ∇P_k·δ; LP in (δ, t):
            //   min Σ t_k·dt  s.t.  ±(P_k + ∇P_k·δ) ≤ t_k,  |δ| ≤ radius, |c + δ| ≤ BOUND.
            let nv = SHAPE_TERMS + POINTS;
            let mut rows: Vec<(Vec<(usize, f64)>, f64)> = Vec::with_capacity(2 * POINTS + 4);
            for (k, &t) in times.iter().enumerate() {
                let (st, partials) = shaped(t, duration_s, from_deg, to_deg, &c);
                let (p, dp) = power(joint, st);
                let grad: Vec<f64> = partials
                    .iter()
                    .map(|q| dp[0] * q.0 + dp[1] * q.1 + dp[2] * q.2)
                    .collect();
                for sign in [1.0, -1.0] {
                    // sign·(∇P·δ) − t_k ≤ −sign·P
                    let mut row: Vec<(usize, f64)> = grad
                        .iter()
                        .enumerate()
                        .map(|(j, g)| (j, sign * g))
                        .collect();
                    row.push((SHAPE_TERMS + k, -1.0));
                    rows.push((row, -sign * p));
                }
            }
            for (j, &cj) in c.iter().enumerate() {
                let hi = radius.min(BOUND - cj);
                let lo = radius.min(BOUND + cj);
                rows.push((vec![(j, 1.0)], hi));
                rows.push((vec![(j, -1.0)], lo));
            }
            let q: Vec<f64> = (0..nv)
                .map(|i| if i < SHAPE_TERMS { 0.0 } else { dt })
                .collect();
            let x = solve_lp(nv, &q, &rows)?;
            let mut trial = c;
            for (t, d) in trial.iter_mut().zip(&x) {
                *t += d;
            }
            let ft = f_traj(joint, duration_s, from_deg, to_deg, &trial, POINTS);
            let predicted = f - x[SHAPE_TERMS..].iter().sum::<f64>() * dt;
            let step = x[..SHAPE_TERMS].iter().fold(0.0f64, |m, d| m.max(d.abs()));
            if ft < f {
                let ratio = (f - ft) / predicted.max(1e-300);
                c = trial;
                let converged = f - ft < 1e-10 * f.max(1e-12);
                f = ft;
                if ratio > 0.75 && step > 0.9 * radius {
                    radius *= 2.0;
                } else if ratio < 0.25 {
                    radius = 0.5 * step.max(1e-7);
                }
                if converged {
                    break;
                }
            } else {
                radius = 0.25 * step.max(1e-7).min(radius);
            }
        }
        Ok(EnergyOptimal {
            coefficients: c,
            f_traj_quintic_j: start,
            f_traj_j: f,
            iterations,
        })
    }

    /// The trajectory sampled at `times`.
    pub fn reference(
        &self,
        times: &[f64],
        duration_s: f64,
        from_deg: f64,
        to_deg: f64,
    ) -> Reference {
        let mut r = Reference::default();
        for &t in times {
            r.push(
                t,
                shaped(t, duration_s, from_deg, to_deg, &self.coefficients).0,
            );
        }
        r
    }
}

/// Solves `min qᵀx s.t. row·x ≤ b` for every (row, b) with Clarabel.
fn solve_lp(n: usize, q: &[f64], rows: &[(Vec<(usize, f64)>, f64)]) -> Result<Vec<f64>> {
    let a = csc_from_rows(n, rows.iter().map(|(r, _)| r.as_slice()));
    let b: Vec<f64> = rows.iter().map(|(_, b)| *b).collect();
    let p = CscMatrix::zeros((n, n));
    let cones = [NonnegativeConeT(rows.len())];
    let settings = DefaultSettingsBuilder::default()
        .verbose(false)
        .max_iter(200)
        .build()
        .map_err(|e| Error::Synthesis(format!("LP settings: {e}")))?;
    let mut solver = DefaultSolver::new(&p, q, &a, &b, &cones, settings)
        .map_err(|e| Error::Synthesis(format!("LP setup: {e}")))?;
    solver.solve();
    match solver.solution.status {
        SolverStatus::Solved | SolverStatus::AlmostSolved => Ok(solver.solution.x.clone()),
        s => Err(Error::Synthesis(format!(
            "the energy-optimal trajectory's LP ended with status {s:?}"
        ))),
    }
}

/// A CSC matrix (`rows.len()` × `n`) from sparse rows of (column, value).
pub(crate) fn csc_from_rows<'a>(
    n: usize,
    rows: impl Iterator<Item = &'a [(usize, f64)]> + Clone,
) -> CscMatrix<f64> {
    let m = rows.clone().count();
    let mut count = vec![0usize; n];
    for r in rows.clone() {
        for &(j, _) in r {
            count[j] += 1;
        }
    }
    let mut colptr = vec![0usize; n + 1];
    for j in 0..n {
        colptr[j + 1] = colptr[j] + count[j];
    }
    let nnz = colptr[n];
    let mut rowval = vec![0usize; nnz];
    let mut nzval = vec![0.0; nnz];
    let mut next = colptr.clone();
    for (i, r) in rows.enumerate() {
        for &(j, v) in r {
            rowval[next[j]] = i;
            nzval[next[j]] = v;
            next[j] += 1;
        }
    }
    CscMatrix::new(m, n, colptr, rowval, nzval)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quintic_meets_its_boundary_conditions() {
        let (a, v, acc) = quintic(0.0, 5.0, 90.0, 30.0);
        assert_eq!((a, v, acc), (90.0, 0.0, 0.0));
        let (a, v, acc) = quintic(5.0, 5.0, 90.0, 30.0);
        assert!((a - 30.0).abs() < 1e-12 && v.abs() < 1e-12 && acc.abs() < 1e-12);
        // Peak velocity of the quintic: 1.875·span/T.
        let (_, v, _) = quintic(2.5, 5.0, 90.0, 30.0);
        assert!((v + 1.875 * 60.0 / 5.0).abs() < 1e-12);
    }

    #[test]
    fn shape_terms_keep_the_boundary_conditions_and_have_exact_derivatives() {
        let c = [0.7, -1.3, 2.1, -0.4];
        for t in [0.0, 5.0] {
            let ((a, v, acc), _) = shaped(t, 5.0, 90.0, 30.0, &c);
            let (qa, qv, qacc) = quintic(t, 5.0, 90.0, 30.0);
            assert!((a - qa).abs() < 1e-9 && (v - qv).abs() < 1e-9 && (acc - qacc).abs() < 1e-9);
        }
        // Velocity is the time derivative of the angle (central difference, 1e-6 °/s).
        let h = 1e-6;
        for t in [0.7, 2.2, 4.1] {
            let ((_, v, acc), _) = shaped(t, 5.0, 90.0, 30.0, &c);
            let f = |t| shaped(t, 5.0, 90.0, 30.0, &c).0;
            let dv = (f(t + h).0 - f(t - h).0) / (2.0 * h);
            let dacc = (f(t + h).1 - f(t - h).1) / (2.0 * h);
            assert!((v - dv).abs() < 1e-5, "{v} {dv}");
            assert!((acc - dacc).abs() < 1e-4, "{acc} {dacc}");
        }
    }

    #[test]
    fn repetitive_reference_is_continuous_and_cycles() {
        let times: Vec<f64> = (0..=5000).map(|k| k as f64 * 1e-3).collect();
        let r = repetitive(&times, 5.0, 90.0, 45.0, 2);
        assert_eq!(r.angle_deg[0], 90.0);
        assert!((r.angle_at(1.25) - 45.0).abs() < 1e-9);
        assert!((r.angle_at(2.5) - 90.0).abs() < 1e-9);
        assert!((r.angle_at(3.75) - 45.0).abs() < 1e-9);
        for w in r.angle_deg.windows(2) {
            assert!((w[1] - w[0]).abs() < 0.1, "jump {w:?}");
        }
    }

    #[test]
    fn the_energy_optimal_trajectory_lowers_f_traj() {
        let joint = myostim_core::knee::KneeParams::<f64>::default().joint;
        let e = EnergyOptimal::solve(&joint, 5.0, 90.0, 30.0).unwrap();
        // Lifting the shank from 90° to 30° needs at least the potential energy
        // K·(1 − cos 60°) = 5.75 J; the optimum is within [that, quintic's].
        let pe = joint.static_torque * (1.0 - (60f64).to_radians().cos());
        assert!(e.f_traj_j <= e.f_traj_quintic_j + 1e-12, "{e:?}");
        assert!(e.f_traj_j >= pe - 1e-6, "{e:?} {pe}");
    }
}
