//! Co-actuation under fatigue (paper 3 §2.6, eqs. 17–19; docs/models.md M4 and M7).
//!
//! The gait cycle is repeated for [`FatigueOptions::duration_s`] (whole cycles: the
//! last cycle is completed). A cycle is the data's frames 0 … n−2 (frame n−1 is the
//! next heel strike, i.e. frame 0 of the next cycle), at global times
//! `t = c·T + (t_i − t_0)`, T the cycle period (s).
//!
//! At every frame the force each muscle delivers per unit activation is its unfatigued
//! capacity times ψ_j(t) (the passive part of the strict force model is not
//! fatigued), and the muscle term of the cost (CF1–CF3) is weighted by ψ_j as paper 3's
//! eq. 17 writes it, `δ·Σ h1(a_j)ⁿ·ψ_j + (1 − δ)·Σ h2(To,k)ⁿ`, `h1` on the activation
//! and the unfatigued capacity. Per newton delivered, a muscle then costs `1/ψ_j` times
//! more than unfatigued: its activation rises (by less than `1/ψ_j`) and the orthosis
//! takes a growing share. CF4's ratios stay those of the unfatigued capacity.
//!
//! * Exponential (eq. 18): ψ(t) = exp(−C1·t − C2) + C3, the same for every muscle,
//!   a function of the time since the start (s).
//! * Riener (eq. 19): each muscle's ψ_j starts at 1 and is advanced over each frame
//!   interval by the core's exact step ([`RienerFatigue::step`]) with the activation
//!   just solved for that frame held over the interval. At a frame without a solution
//!   the previous frame's activation is held (0 before the first solution).

use myostim_core::fatigue::{ExponentialFatigue, RienerFatigue};

use super::{Capacity, CoactOptions, Dataset, Filler, FrameData, FrameStatus, Problem};
use crate::{Error, Result};

/// The fatigue law.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FatigueModel {
    /// Paper 3 eq. 18.
    Exponential(ExponentialFatigue<f64>),
    /// Paper 3 eq. 19 (Riener et al. 1996), driven by each muscle's activation.
    Riener(RienerFatigue<f64>),
}

impl FatigueModel {
    /// `exponential` or `riener` with the core's default constants.
    pub fn parse(s: &str) -> Result<Self> {
        match s.to_ascii_lowercase().as_str() {
            "exponential" | "exp" => Ok(FatigueModel::Exponential(ExponentialFatigue::default())),
            "riener" => Ok(FatigueModel::Riener(RienerFatigue::default())),
            other => Err(Error::Coactuation(format!(
                "unknown fatigue model '{other}' (known: exponential, riener)"
            ))),
        }
    }

    /// `exponential` or `riener`.
    pub fn name(&self) -> &'static str {
        match self {
            FatigueModel::Exponential(_) => "exponential",
            FatigueModel::Riener(_) => "riener",
        }
    }
}

/// Settings of a fatigue run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FatigueOptions {
    /// The law.
    pub model: FatigueModel,
    /// How long the gait is repeated (s; default 180 s, paper 3). Whole cycles are run.
    pub duration_s: f64,
}

impl Default for FatigueOptions {
    fn default() -> Self {
        FatigueOptions {
            model: FatigueModel::Exponential(ExponentialFatigue::default()),
            duration_s: 180.0,
        }
    }
}

/// The history of a fatigue run, over all frames of all cycles ("global" frames).
#[derive(Debug, Clone, PartialEq)]
pub struct FatigueRun {
    /// The law's name.
    pub model: &'static str,
    /// Muscle names.
    pub muscles: Vec<String>,
    /// Joint names.
    pub joints: Vec<String>,
    /// Frames per cycle (the data's frames minus the closing heel strike).
    pub frames_per_cycle: usize,
    /// Number of cycles run.
    pub cycles: usize,
    /// The cycle period T (s).
    pub period_s: f64,
    /// Global time of each frame (s).
    pub t_s: Vec<f64>,
    /// Status per global frame.
    pub status: Vec<FrameStatus>,
    /// Fatigue factor ψ_j used at each frame (dimensionless), `[muscle][frame]`.
    pub psi: Vec<Vec<f64>>,
    /// Activations (dimensionless), `[muscle][frame]`; NaN at unsolved frames.
    pub activation: Vec<Vec<f64>>,
    /// Muscle forces (N), `[muscle][frame]`; NaN at unsolved frames.
    pub force_n: Vec<Vec<f64>>,
    /// Orthosis torques (N·m), `[joint][frame]`; NaN at unsolved frames.
    pub orthosis_nm: Vec<Vec<f64>>,
    /// Muscles' torque (N·m), `[joint][frame]`; NaN at unsolved frames.
    pub muscle_torque_nm: Vec<Vec<f64>>,
    /// The largest torque-equality residual over solved frames (N·m).
    pub max_equality_residual_nm: f64,
}

/// Per-cycle summaries of a [`FatigueRun`].
#[derive(Debug, Clone, PartialEq)]
pub struct CycleSummary {
    /// Start time of each cycle (s).
    pub start_s: Vec<f64>,
    /// Mean activation over muscles and solved frames (dimensionless).
    pub mean_activation: Vec<f64>,
    /// Mean ψ over muscles and frames (dimensionless).
    pub mean_psi: Vec<f64>,
    /// Orthosis share per joint: Σ|To| / (Σ|To| + Σ|muscle torque|) over the cycle's
    /// solved frames (dimensionless), `[joint][cycle]`.
    pub orthosis_share: Vec<Vec<f64>>,
    /// Unsolved frames per cycle.
    pub unsolved: Vec<usize>,
}

impl FatigueRun {
    /// The global frame range of cycle `c`.
    pub fn cycle_range(&self, c: usize) -> std::ops::Range<usize> {
        c * self.frames_per_cycle..(c + 1) * self.frames_per_cycle
    }

    /// Per-cycle summaries.
    pub fn summary(&self) -> CycleSummary {
        let nj = self.joints.len();
        let mut s = CycleSummary {
            start_s: Vec::with_capacity(self.cycles),
            mean_activation: Vec::with_capacity(self.cycles),
            mean_psi: Vec::with_capacity(self.cycles),
            orthosis_share: vec![Vec::with_capacity(self.cycles); nj],
            unsolved: Vec::with_capacity(self.cycles),
        };
        for c in 0..self.cycles {
            let r = self.cycle_range(c);
            s.start_s.push(self.t_s[r.start]);
            let solved: Vec<usize> = r.clone().filter(|&g| self.status[g].is_solved()).collect();
            s.unsolved.push(r.len() - solved.len());
            let mut sa = 0.0;
            let mut na = 0usize;
            for a in &self.activation {
                for &g in &solved {
                    sa += a[g];
                    na += 1;
                }
            }
            s.mean_activation
                .push(if na > 0 { sa / na as f64 } else { f64::NAN });
            let sp: f64 = self
                .psi
                .iter()
                .map(|p| p[r.clone()].iter().sum::<f64>())
                .sum();
            s.mean_psi
                .push(sp / (self.psi.len() * r.len()).max(1) as f64);
            for k in 0..nj {
                let o: f64 = solved.iter().map(|&g| self.orthosis_nm[k][g].abs()).sum();
                let m: f64 = solved
                    .iter()
                    .map(|&g| self.muscle_torque_nm[k][g].abs())
                    .sum();
                s.orthosis_share[k].push(if o + m > 0.0 { o / (o + m) } else { f64::NAN });
            }
        }
        s
    }
}

/// Runs the fatigue simulation.
pub fn solve_fatigue(
    data: &Dataset,
    cap: &Capacity,
    opts: &CoactOptions,
    fatigue: &FatigueOptions,
) -> Result<FatigueRun> {
    run(data, cap, opts, fatigue, true)
}

/// [`solve_fatigue`] with the fast paths on or off (off: Clarabel at every frame, the
/// reference).
fn run(
    data: &Dataset,
    cap: &Capacity,
    opts: &CoactOptions,
    fatigue: &FatigueOptions,
    fast: bool,
) -> Result<FatigueRun> {
    match fatigue.model {
        FatigueModel::Exponential(m) => m
            .validate()
            .map_err(|e| Error::Coactuation(format!("exponential fatigue: {e}")))?,
        FatigueModel::Riener(m) => m
            .validate()
            .map_err(|e| Error::Coactuation(format!("Riener fatigue: {e}")))?,
    }
    if !(fatigue.duration_s.is_finite()
        && fatigue.duration_s > 0.0
        && fatigue.duration_s <= 86_400.0)
    {
        return Err(Error::Coactuation(format!(
            "fatigue duration {} s is outside (0, 86400] s",
            fatigue.duration_s
        )));
    }
    let p = Problem::new(data, cap, opts)?;
    let n = data.frames();
    let fpc = n - 1;
    let period = data.gait.t_s[n - 1] - data.gait.t_s[0];
    let dt = data.dt();
    let cycles = (fatigue.duration_s / period).ceil().max(1.0) as usize;
    let total = cycles * fpc;
    let nm = data.muscles.len();
    let nj = data.joints.len();
    let mut solver = p.solver();
    solver.set_fast_path(fast);
    let mut fill = Filler::new(nm, nj, total);
    let mut psi_hist = vec![vec![0.0; total]; nm];
    let mut t_hist = Vec::with_capacity(total);
    let mut psi = vec![1.0; nm];
    let mut held = vec![0.0; nm];
    let mut fd = FrameData {
        moment_nm: Vec::new(),
        arm_m: Vec::new(),
        force_per_activation_n: Vec::new(),
        passive_n: Vec::new(),
        bounds_nm: Vec::new(),
        activation_weight: Vec::new(),
        torque_weight: Vec::new(),
    };
    let task = crate::progress::Task::start("fatigue cycles", cycles as u64, "cycles");
    for c in 0..cycles {
        task.set(c as u64);
        for i in 0..fpc {
            let g = c * fpc + i;
            let t = c as f64 * period + (data.gait.t_s[i] - data.gait.t_s[0]);
            t_hist.push(t);
            if let FatigueModel::Exponential(m) = fatigue.model {
                psi.iter_mut().for_each(|x| *x = m.psi(t));
            }
            for j in 0..nm {
                psi_hist[j][g] = psi[j];
            }
            p.frame(i, &psi, &mut fd);
            let ans = solver.solve(&fd)?;
            fill.record(&p, g, i, &fd, &ans);
            if fill.status[g].is_solved() {
                held.copy_from_slice(&ans.activation);
            }
            if let FatigueModel::Riener(m) = fatigue.model {
                for j in 0..nm {
                    psi[j] = m.step(psi[j], held[j], dt);
                }
            }
        }
    }
    Ok(FatigueRun {
        model: fatigue.model.name(),
        muscles: data.muscles.iter().map(|m| m.name.clone()).collect(),
        joints: data.joints.clone(),
        frames_per_cycle: fpc,
        cycles,
        period_s: period,
        t_s: t_hist,
        status: fill.status,
        psi: psi_hist,
        activation: fill.activation,
        force_n: fill.force,
        orthosis_nm: fill.orthosis,
        muscle_torque_nm: fill.muscle_torque,
        max_equality_residual_nm: fill.residual,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::coactuation::capacity;

    /// The exponential run's infeasible frames (from 40.2 s on, around push-off) are
    /// decided by the fast paths (dual Newton, then the pair search's Farkas direction)
    /// exactly as Clarabel decides them: the same status at every frame of a 60 s run
    /// (49 cycles), CF1 and CF4; at solved frames CF1's activations to 2e-4 and CF4's
    /// largest effort to 1e-7 (CF4's activations are not unique).
    #[test]
    fn the_fast_paths_decide_the_fatigued_frames_as_clarabel_does() {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/gait2392_walk");
        let d = Dataset::load_csv_dir(&dir, None, None).unwrap();
        let c = capacity(&d);
        let f = FatigueOptions {
            model: FatigueModel::parse("exponential").unwrap(),
            duration_s: 60.0,
        };
        for cost in [super::super::Cost::Cf1, super::super::Cost::Cf4] {
            let o = CoactOptions {
                cost,
                ..CoactOptions::default()
            };
            let x = run(&d, &c, &o, &f, true).unwrap();
            let y = run(&d, &c, &o, &f, false).unwrap();
            let infeasible = y
                .status
                .iter()
                .filter(|s| **s == FrameStatus::Infeasible)
                .count();
            assert!(infeasible > 10, "{cost:?}: {infeasible} infeasible frames");
            let cmax: Vec<f64> = c
                .max_force_n
                .iter()
                .map(|f| f.iter().copied().fold(0.0, f64::max))
                .collect();
            let effort = |r: &FatigueRun, g: usize| {
                let i = g % r.frames_per_cycle;
                let m = (0..cmax.len())
                    .map(|j| r.activation[j][g] * c.max_force_n[j][i] / cmax[j])
                    .fold(0.0, f64::max);
                (0..3)
                    .map(|k| r.orthosis_nm[k][g].abs() / 80.0)
                    .fold(m, f64::max)
            };
            let mut worst = 0.0f64;
            for g in 0..y.status.len() {
                assert_eq!(x.status[g], y.status[g], "{cost:?} frame {g}");
                if y.status[g].is_solved() && cost == super::super::Cost::Cf4 {
                    let e = (effort(&x, g) - effort(&y, g)).abs();
                    worst = worst.max(e);
                    assert!(e <= 1e-7, "{cost:?} frame {g}: effort differs by {e:e}");
                } else if y.status[g].is_solved() {
                    for j in 0..x.activation.len() {
                        let e = (x.activation[j][g] - y.activation[j][g]).abs();
                        worst = worst.max(e);
                        assert!(e <= 2e-4, "{cost:?} frame {g} muscle {j}: {e:e}");
                    }
                }
            }
            eprintln!(
                "{cost:?}: {infeasible} infeasible frames of {}; largest difference {worst:.1e}",
                y.status.len()
            );
        }
    }
}
