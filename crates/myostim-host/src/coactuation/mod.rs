//! Hybrid-orthosis co-actuation (paper 3 §2.3–2.6; docs/models.md M7): how much of each
//! joint's net moment the orthosis motors give and how much the stimulated muscles
//! give, per frame of a gait cycle, then each muscle's stimulation profile, with
//! fatigue.
//!
//! * Step 1 ([`capacity`]): the maximal achievable force `f*_j(t)` (N) of each muscle
//!   along the measured kinematics at full activation, from the core's Thelen 2003
//!   model with a rigid tendon ([`myostim_core::hill::ThelenParams::rigid`]): the force
//!   along the tendon `(a·fal·fv + fpe)·F0·cos φ` at `a = 1`, split into its active and
//!   passive parts.
//! * Step 2 ([`solve_cycle`]), per frame: activations `a_j ∈ [0, 1]` and orthosis
//!   torques `To,k ∈ [−To,max,k, To,max,k]` (N·m) with the torque equality
//!   `Σ_j r_jk(t)·F_j + To,k = T_k(t)` at every joint, and by default each `To,k` of the
//!   sign of `T_k` (the paper's "assist each other"; [`CoactOptions::assist`]). The
//!   muscle force is, by default as the paper does, `F_j = a_j·f*_j` (the passive part
//!   scaled with the active one, [`ForceModel::Scaled`]); or, strictly,
//!   `F_j = a_j·F_active,j + F_passive,j` ([`ForceModel::Strict`]). The costs
//!   ([`Cost`], n = 2) are paper 3's eqs. 6–9:
//!   - CF1: `δ·Σ(a_j·c_j/F0_j)² + (1−δ)·Σ(To,k/To,max,k)²`;
//!   - CF2: `δ·Σ(a_j·c_j·v_j)² + (1−δ)·Σ(To,k·θ̇_k)²` (powers in W; `v_j` the
//!     musculotendon velocity, m/s, `θ̇_k` the joint velocity, rad/s);
//!   - CF3: CF1 with `F0_j` replaced by `max_t c_j(t)`;
//!   - CF4: `min max{a_j·c_j/max_t c_j, |To,k|/To,max,k}`, an LP in epigraph form.
//!
//!   `c_j` is the force per unit activation: `f*_j` (scaled) or `F_active,j` (strict).
//!   Each frame of CF1–CF3 is solved by a dual Newton method warm-started from the
//!   previous frame (`dense`), with Clarabel ([`qp`]) as the reference and the fallback
//!   whenever that does not certify the optimum; CF4 by an exact dual pair search
//!   warm-started from the previous frame's optimal pair (`minimax`), Clarabel again the
//!   fallback. A frame that nothing can meet is reported as [`FrameStatus::Infeasible`]
//!   (a Farkas direction found by the fast path, or Clarabel's certificate), never
//!   relaxed.
//! * Fatigue ([`fatigue`]): the cycle repeated for a duration with the delivered
//!   force per unit activation scaled by ψ(t) (exponential, paper 3 eq. 18, or
//!   Riener-type driven by each muscle's own activation, eq. 19), the split recomputed
//!   frame by frame, the muscle term of the cost weighted by ψ as in eq. 17: per unit
//!   of delivered force a fatigued muscle costs more (∝ 1/ψ), so the activations rise
//!   and the orthosis takes a growing share.
//! * FES profiles ([`fes`]): each activation history inverted through the Hammerstein
//!   activation (M2) into an intensity profile at a fixed frequency or a frequency
//!   profile at a fixed intensity.
//! * Input ([`data`]) from the CSV layout of `data/gait2392_walk/`; outputs
//!   ([`output`]) as CSV and a summary JSON.

// Index loops over muscles × joints × frames read as the equations do.
#![allow(clippy::needless_range_loop)]
// `!(x > y)` is deliberate here: it is true for NaN, which must fail every such test.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod data;
pub(crate) mod dense;
pub mod fatigue;
pub mod fes;
pub(crate) mod minimax;
pub mod output;
pub mod qp;
pub mod run;

pub use data::{Dataset, GaitCycle, MuscleKinematics, MuscleSpec, JOINTS};
pub use qp::{FrameAnswer, FrameData, FrameSolver, FrameStatus};

use crate::{Error, Result};

/// The load-sharing cost (paper 3 eqs. 6–9).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Cost {
    /// CF1: forces normalised by F0, torques by To,max.
    Cf1,
    /// CF2: muscle and motor powers.
    Cf2,
    /// CF3: forces normalised by the cycle's largest capacity, torques by To,max.
    Cf3,
    /// CF4: the largest normalised effort (minimax, LP).
    Cf4,
}

impl Cost {
    /// Parses `cf1` … `cf4`.
    pub fn parse(s: &str) -> Result<Self> {
        match s.to_ascii_lowercase().as_str() {
            "cf1" => Ok(Cost::Cf1),
            "cf2" => Ok(Cost::Cf2),
            "cf3" => Ok(Cost::Cf3),
            "cf4" => Ok(Cost::Cf4),
            other => Err(Error::Coactuation(format!(
                "unknown cost '{other}' (known: cf1, cf2, cf3, cf4)"
            ))),
        }
    }

    /// `cf1` … `cf4`.
    pub fn name(self) -> &'static str {
        match self {
            Cost::Cf1 => "cf1",
            Cost::Cf2 => "cf2",
            Cost::Cf3 => "cf3",
            Cost::Cf4 => "cf4",
        }
    }
}

/// How the muscle force depends on the activation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ForceModel {
    /// `F = a·f*`, f* the force at full activation, passive part included (paper 3).
    #[default]
    Scaled,
    /// `F = a·F_active + F_passive`, the passive force unscaled.
    Strict,
}

/// Settings of step 2.
#[derive(Debug, Clone, PartialEq)]
pub struct CoactOptions {
    /// The cost.
    pub cost: Cost,
    /// Weight δ of the muscle term (dimensionless, in [0, 1]; paper 3: 0.5). Unused by
    /// CF4.
    pub delta: f64,
    /// Largest orthosis torque magnitude per joint, To,max,k (N·m, ≥ 0; 0 = no motor
    /// at that joint, as in an AFO or KAFO). Default 80 N·m each.
    pub orthosis_max_nm: Vec<f64>,
    /// Each orthosis torque of the sign of its joint's net moment (default true).
    pub assist: bool,
    /// The muscle force model.
    pub force_model: ForceModel,
}

impl Default for CoactOptions {
    fn default() -> Self {
        CoactOptions {
            cost: Cost::Cf1,
            delta: 0.5,
            orthosis_max_nm: vec![80.0; JOINTS.len()],
            assist: true,
            force_model: ForceModel::Scaled,
        }
    }
}

impl CoactOptions {
    /// Checks δ ∈ [0, 1] and one finite, non-negative To,max per joint.
    pub fn validate(&self, joints: usize) -> Result<()> {
        if !(0.0..=1.0).contains(&self.delta) {
            return Err(Error::Coactuation(format!(
                "delta = {} is outside [0, 1]",
                self.delta
            )));
        }
        if self.orthosis_max_nm.len() != joints {
            return Err(Error::Coactuation(format!(
                "{} orthosis maxima given, the dataset has {joints} joints ({})",
                self.orthosis_max_nm.len(),
                JOINTS.join(", ")
            )));
        }
        for (k, t) in self.orthosis_max_nm.iter().enumerate() {
            if !(t.is_finite() && *t >= 0.0 && *t <= 1.0e4) {
                return Err(Error::Coactuation(format!(
                    "orthosis maximum for {} = {t} N·m is outside [0, 10000] N·m",
                    JOINTS.get(k).copied().unwrap_or("?")
                )));
            }
        }
        Ok(())
    }
}

/// Step 1: each muscle's force at full activation along the kinematics, `[muscle][frame]`.
#[derive(Debug, Clone, PartialEq)]
pub struct Capacity {
    /// f*: total force along the tendon at a = 1 (N).
    pub max_force_n: Vec<Vec<f64>>,
    /// Its active part, `fal·fv·F0·cos φ` (N).
    pub active_n: Vec<Vec<f64>>,
    /// Its passive part, `fpe·F0·cos φ` (N).
    pub passive_n: Vec<Vec<f64>>,
    /// Rigid-tendon fibre length over lopt (dimensionless).
    pub norm_fiber_length: Vec<Vec<f64>>,
}

/// Step 1 for every muscle and frame (rigid tendon, each muscle's own parameters).
pub fn capacity(data: &Dataset) -> Capacity {
    let nm = data.muscles.len();
    let n = data.frames();
    let mut c = Capacity {
        max_force_n: vec![vec![0.0; n]; nm],
        active_n: vec![vec![0.0; n]; nm],
        passive_n: vec![vec![0.0; n]; nm],
        norm_fiber_length: vec![vec![0.0; n]; nm],
    };
    for (j, m) in data.muscles.iter().enumerate() {
        for i in 0..n {
            let o = m.params.rigid(
                1.0,
                data.kinematics.length_m[j][i],
                data.kinematics.velocity_m_s[j][i],
            );
            let cos = o.pennation_angle.cos();
            c.max_force_n[j][i] = o.tendon_force;
            c.active_n[j][i] = o.active_fiber_force * cos;
            c.passive_n[j][i] = o.passive_fiber_force * cos;
            c.norm_fiber_length[j][i] = o.norm_fiber_length;
        }
    }
    c
}

/// Per-run constants derived from the data, capacity and options, shared by the
/// single-cycle and fatigue runs.
#[derive(Debug)]
pub(crate) struct Problem<'a> {
    pub data: &'a Dataset,
    pub opts: &'a CoactOptions,
    /// Force per unit activation, unfatigued (N), `[muscle][frame]`.
    pub per_activation: Vec<Vec<f64>>,
    /// Unscaled passive force (N), `[muscle][frame]` (0 for the scaled model).
    pub passive: Vec<Vec<f64>>,
    /// max_t of per_activation (N) per muscle (CF3/CF4 normalisation).
    pub cycle_max: Vec<f64>,
    /// Joints each muscle spans.
    pub spans: Vec<Vec<usize>>,
}

impl<'a> Problem<'a> {
    pub(crate) fn new(data: &'a Dataset, cap: &Capacity, opts: &'a CoactOptions) -> Result<Self> {
        opts.validate(data.joints.len())?;
        let nm = data.muscles.len();
        if cap.max_force_n.len() != nm {
            return Err(Error::Coactuation(format!(
                "the capacity has {} muscles, the dataset {nm}",
                cap.max_force_n.len()
            )));
        }
        let (per_activation, passive) = match opts.force_model {
            ForceModel::Scaled => (cap.max_force_n.clone(), vec![vec![0.0; data.frames()]; nm]),
            ForceModel::Strict => (cap.active_n.clone(), cap.passive_n.clone()),
        };
        let mut cycle_max = Vec::with_capacity(nm);
        for (j, c) in per_activation.iter().enumerate() {
            let m = c.iter().copied().fold(0.0, f64::max);
            if !(m > 0.0) {
                return Err(Error::Coactuation(format!(
                    "muscle '{}' has no force capacity anywhere in the cycle",
                    data.muscles[j].name
                )));
            }
            cycle_max.push(m);
        }
        let spans = (0..nm)
            .map(|j| {
                (0..data.joints.len())
                    .filter(|&k| data.kinematics.moment_arm_m[j][k].iter().any(|r| *r != 0.0))
                    .collect()
            })
            .collect();
        Ok(Problem {
            data,
            opts,
            per_activation,
            passive,
            cycle_max,
            spans,
        })
    }

    pub(crate) fn solver(&self) -> FrameSolver {
        FrameSolver::new(
            self.spans.clone(),
            self.data.joints.len(),
            self.opts.cost == Cost::Cf4,
        )
    }

    /// Frame `i`'s problem with fatigue factors `psi` (one per muscle).
    pub(crate) fn frame(&self, i: usize, psi: &[f64], out: &mut FrameData) {
        let d = self.data;
        let o = self.opts;
        let nm = d.muscles.len();
        let nj = d.joints.len();
        out.moment_nm.clear();
        out.moment_nm
            .extend((0..nj).map(|k| d.gait.moment_nm[k][i]));
        out.arm_m.resize(nm, Vec::new());
        for j in 0..nm {
            out.arm_m[j].clear();
            out.arm_m[j].extend((0..nj).map(|k| d.kinematics.moment_arm_m[j][k][i]));
        }
        out.force_per_activation_n.clear();
        out.force_per_activation_n
            .extend((0..nm).map(|j| self.per_activation[j][i] * psi[j]));
        out.passive_n.clear();
        out.passive_n.extend((0..nm).map(|j| self.passive[j][i]));
        out.bounds_nm.clear();
        out.bounds_nm.extend((0..nj).map(|k| {
            let t = o.orthosis_max_nm[k];
            let m = d.gait.moment_nm[k][i];
            if o.assist && m > 0.0 {
                (0.0, t)
            } else if o.assist && m < 0.0 {
                (-t, 0.0)
            } else {
                (-t, t)
            }
        }));
        let delta = o.delta;
        out.activation_weight.clear();
        out.torque_weight.clear();
        let inv_tmax = |k: usize| {
            let t = o.orthosis_max_nm[k];
            if t > 0.0 {
                1.0 / t
            } else {
                0.0
            }
        };
        for j in 0..nm {
            let c = self.per_activation[j][i];
            // Paper 3 eq. 17: the muscle term of CF1–CF3 weighted by ψ_j (1 unfatigued).
            let w = match o.cost {
                Cost::Cf1 => delta * psi[j] * (c / d.muscles[j].params.max_isometric_force).powi(2),
                Cost::Cf2 => delta * psi[j] * (c * d.kinematics.velocity_m_s[j][i]).powi(2),
                Cost::Cf3 => delta * psi[j] * (c / self.cycle_max[j]).powi(2),
                Cost::Cf4 => c / self.cycle_max[j],
            };
            out.activation_weight.push(w);
        }
        for k in 0..nj {
            let w = match o.cost {
                Cost::Cf1 | Cost::Cf3 => (1.0 - delta) * inv_tmax(k).powi(2),
                Cost::Cf2 => (1.0 - delta) * d.gait.velocity_rad_s[k][i].powi(2),
                Cost::Cf4 => inv_tmax(k),
            };
            out.torque_weight.push(w);
        }
    }

    /// The largest normalised effort of CF4 at a solution (dimensionless).
    pub(crate) fn max_effort(&self, i: usize, a: &[f64], to: &[f64]) -> f64 {
        let mut m = 0.0f64;
        for (j, aj) in a.iter().enumerate() {
            m = m.max(aj * self.per_activation[j][i] / self.cycle_max[j]);
        }
        for (k, t) in to.iter().enumerate() {
            let tm = self.opts.orthosis_max_nm[k];
            if tm > 0.0 {
                m = m.max(t.abs() / tm);
            }
        }
        m
    }
}

/// The solution over one gait cycle.
#[derive(Debug, Clone, PartialEq)]
pub struct CycleResult {
    /// Muscle names.
    pub muscles: Vec<String>,
    /// Joint names.
    pub joints: Vec<String>,
    /// Frame times (s).
    pub t_s: Vec<f64>,
    /// Percentage of the cycle (%).
    pub pct: Vec<f64>,
    /// Status per frame.
    pub status: Vec<FrameStatus>,
    /// Activations (dimensionless), `[muscle][frame]`; NaN at unsolved frames.
    pub activation: Vec<Vec<f64>>,
    /// Muscle forces along the tendon (N), `[muscle][frame]`; NaN at unsolved frames.
    pub force_n: Vec<Vec<f64>>,
    /// Orthosis torques (N·m), `[joint][frame]`; NaN at unsolved frames.
    pub orthosis_nm: Vec<Vec<f64>>,
    /// Muscles' torque Σ r·F (N·m), `[joint][frame]`; NaN at unsolved frames.
    pub muscle_torque_nm: Vec<Vec<f64>>,
    /// Net moments (N·m), `[joint][frame]` (the input).
    pub moment_nm: Vec<Vec<f64>>,
    /// Step 1's f* (N), `[muscle][frame]`.
    pub max_force_n: Vec<Vec<f64>>,
    /// CF4's largest normalised effort per frame (dimensionless; NaN when unsolved),
    /// whatever the cost.
    pub max_effort: Vec<f64>,
    /// The largest |Σ r·F + To − T| over solved frames and joints (N·m).
    pub max_equality_residual_nm: f64,
    /// Solver iterations summed over frames: Newton steps (CF1–CF3) or pivots (CF4) of
    /// the fast paths, and Clarabel's interior-point iterations where it ran.
    pub iterations: u64,
}

impl CycleResult {
    /// Frames without a solution (infeasible or failed), in order.
    pub fn unsolved(&self) -> Vec<usize> {
        (0..self.status.len())
            .filter(|&i| !self.status[i].is_solved())
            .collect()
    }

    /// Frames certified infeasible.
    pub fn infeasible(&self) -> Vec<usize> {
        (0..self.status.len())
            .filter(|&i| self.status[i] == FrameStatus::Infeasible)
            .collect()
    }
}

/// The state of a run in progress, filled frame by frame (shared with the fatigue run).
#[derive(Debug)]
pub(crate) struct Filler {
    pub status: Vec<FrameStatus>,
    pub activation: Vec<Vec<f64>>,
    pub force: Vec<Vec<f64>>,
    pub orthosis: Vec<Vec<f64>>,
    pub muscle_torque: Vec<Vec<f64>>,
    pub max_effort: Vec<f64>,
    pub residual: f64,
    pub iterations: u64,
}

impl Filler {
    pub(crate) fn new(nm: usize, nj: usize, frames: usize) -> Self {
        let nan = f64::NAN;
        Filler {
            status: Vec::with_capacity(frames),
            activation: vec![vec![nan; frames]; nm],
            force: vec![vec![nan; frames]; nm],
            orthosis: vec![vec![nan; frames]; nj],
            muscle_torque: vec![vec![nan; frames]; nj],
            max_effort: vec![nan; frames],
            residual: 0.0,
            iterations: 0,
        }
    }

    /// Records global frame `g` (data frame `i`) from its answer. A solved answer
    /// that misses the torque equality by more than 1e-6 N·m at some joint (or a
    /// bound) is recorded as [`FrameStatus::Failed`], without values.
    pub(crate) fn record(
        &mut self,
        p: &Problem<'_>,
        g: usize,
        i: usize,
        fd: &FrameData,
        ans: &FrameAnswer,
    ) {
        self.iterations += u64::from(ans.iterations);
        if !ans.status.is_solved() {
            self.status.push(ans.status);
            return;
        }
        let nm = fd.arm_m.len();
        let force = |j: usize| ans.activation[j] * fd.force_per_activation_n[j] + fd.passive_n[j];
        let mut worst = 0.0f64;
        let mut ok = true;
        for (k, &t) in fd.moment_nm.iter().enumerate() {
            let mt: f64 = (0..nm).map(|j| fd.arm_m[j][k] * force(j)).sum();
            let to = ans.orthosis_nm[k];
            let r = (mt + to - t).abs();
            worst = worst.max(r);
            let (lb, ub) = fd.bounds_nm[k];
            if !(r <= 1e-6 && to >= lb && to <= ub) {
                ok = false;
            }
        }
        if !ok {
            self.status.push(FrameStatus::Failed);
            return;
        }
        self.status.push(ans.status);
        self.residual = self.residual.max(worst);
        for j in 0..nm {
            self.activation[j][g] = ans.activation[j];
            self.force[j][g] = force(j);
        }
        for k in 0..fd.moment_nm.len() {
            self.orthosis[k][g] = ans.orthosis_nm[k];
            self.muscle_torque[k][g] = (0..nm).map(|j| fd.arm_m[j][k] * force(j)).sum();
        }
        self.max_effort[g] = p.max_effort(i, &ans.activation, &ans.orthosis_nm);
    }
}

/// Step 2 over the cycle, unfatigued.
pub fn solve_cycle(data: &Dataset, cap: &Capacity, opts: &CoactOptions) -> Result<CycleResult> {
    let p = Problem::new(data, cap, opts)?;
    let n = data.frames();
    let nm = data.muscles.len();
    let nj = data.joints.len();
    let mut solver = p.solver();
    let psi = vec![1.0; nm];
    let mut fd = FrameData {
        moment_nm: Vec::new(),
        arm_m: Vec::new(),
        force_per_activation_n: Vec::new(),
        passive_n: Vec::new(),
        bounds_nm: Vec::new(),
        activation_weight: Vec::new(),
        torque_weight: Vec::new(),
    };
    let mut fill = Filler::new(nm, nj, n);
    for i in 0..n {
        p.frame(i, &psi, &mut fd);
        let ans = solver.solve(&fd)?;
        fill.record(&p, i, i, &fd, &ans);
    }
    Ok(CycleResult {
        muscles: data.muscles.iter().map(|m| m.name.clone()).collect(),
        joints: data.joints.clone(),
        t_s: data.gait.t_s.clone(),
        pct: data.gait.pct.clone(),
        status: fill.status,
        activation: fill.activation,
        force_n: fill.force,
        orthosis_nm: fill.orthosis,
        muscle_torque_nm: fill.muscle_torque,
        moment_nm: data.gait.moment_nm.clone(),
        max_force_n: cap.max_force_n.clone(),
        max_effort: fill.max_effort,
        max_equality_residual_nm: fill.residual,
        iterations: fill.iterations,
    })
}

/// One frame's problem data, for checking a solution independently (tests, baselines).
pub fn frame_data(
    data: &Dataset,
    cap: &Capacity,
    opts: &CoactOptions,
    frame: usize,
) -> Result<FrameData> {
    let p = Problem::new(data, cap, opts)?;
    if frame >= data.frames() {
        return Err(Error::Coactuation(format!(
            "frame {frame} is beyond the cycle's {} frames",
            data.frames()
        )));
    }
    let mut fd = FrameData {
        moment_nm: Vec::new(),
        arm_m: Vec::new(),
        force_per_activation_n: Vec::new(),
        passive_n: Vec::new(),
        bounds_nm: Vec::new(),
        activation_weight: Vec::new(),
        torque_weight: Vec::new(),
    };
    p.frame(frame, &vec![1.0; data.muscles.len()], &mut fd);
    Ok(fd)
}
