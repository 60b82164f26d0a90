//! Subject-specific identification of the knee model (paper 1 §2.3.3; docs/models.md M6),
//! with the Fcm update between sessions (paper 1 Table 2).
//!
//! The protocol (folder layout and CSV formats in [`protocol`] and
//! `docs/identification.md`) is identified in steps, each of which changes only its
//! own parameters of a starting ("prior") model and returns a [`StepReport`]:
//!
//! * **(a) geometry** — `Lq,ext` and `r1` (eq. 1) by bounded linear least squares on
//!   (angle, length) pairs; without `geometry.csv` the model's geometry is given.
//! * **(b) passive** — static torques of the relaxed leg, `T = K·sin(θ0 − θ)`, are
//!   linear in `(K·sin θ0, K·cos θ0)`: bounded linear least squares gives `K` and the
//!   rest angle `θ0`. Then the free pendulum drop: the natural frequency and the damping
//!   ratio of the decaying oscillation (period between swings, logarithmic decrement)
//!   give `J = K/ωn²` and `B = 2ζ·√(J·K)` as the linearised estimate, refined by
//!   bounded nonlinear least squares of the simulated drop (J, B and the release
//!   angle), because a drop of tens of degrees is not linear (`sin θr ≠ θr`).
//! * **(c) force–length** — isometric plateau torques at several angles at one
//!   stimulation level. The paper's linear least squares (ln T quadratic in θ, since
//!   `Flc = exp(−(εc/b)²)` with εc linear in θ) gives the start; the exact isometric
//!   model (series element stretch included) is then fitted for `b`, the muscle-tendon
//!   rest length `L0` (which sets the optimal angle) and the torque scale `Fcm`.
//! * **(d) recruitment** — isometric plateau torques at several pulse widths at the
//!   optimal angle: `c2`, `c3` and the scale `Fcm`. The measured widths must span the
//!   fitted curve, from at most 20 % of its plateau to at least 80 %, or the step is
//!   refused ([`RECRUITMENT_FOOT`]).
//! * **(e) mechanical** — the dynamic trial (knee free, a stimulation profile, the
//!   goniometer's angle): bounded nonlinear least squares of the simulated trajectory
//!   for `Fcm`, `Kcm`, `Uc`, `Ur`.
//! * **(f) Fcm update** — the same stimulation repeated in a later session: `Fcm` alone
//!   is refitted, and the trajectory error before and after is reported.
//!
//! **What the data cannot determine.** Recruitment `c1` multiplies `Fcm` and `Kcm`
//! everywhere in the model (eq. 6 has only `α·Fcm` and `α·Kcm`), so `(c1, Fcm, Kcm)` and
//! `(λ·c1, Fcm/λ, Kcm/λ)` give identical torques and trajectories: no trial can
//! separate them. The identification keeps the prior model's `c1` and identifies `Fcm`
//! and `Kcm` given it (a product, reported as such). The chemical times `τc`, `τr`,
//! the CE rest length `Lc0` and the series stiffness `ks` are literature values the
//! protocol does not excite separately; they are kept from the prior model too.
//!
//! **Derivatives.** Every nonlinear fit uses the exact Jacobian of the fixed-step
//! simulation, by forward-mode dual numbers ([`crate::dual::Dual`]) through the core's own
//! knee simulation and muscle right-hand side: no finite differences.
//!
//! **Fit quality.** Each step reports the residual (RMS of model − data, in the data's
//! unit), the NRMSD of the refit (paper 1 eq. 19: RMS deviation over the data's range,
//! %), and for nonlinear fits the Gauss–Newton standard error of each estimate.

pub mod data;
pub(crate) mod lsq;
pub mod protocol;
pub mod sim;

use myostim_core::knee::KneeParams;

use crate::dual::Dual;
pub use lsq::FitStatus;
use protocol::{AngleTrial, IsometricTrial, Protocol};
use sim::{isometric_plateau, knee_angles, knee_angles_with_stats, pattern_from_columns};

use crate::{Error, Result};

/// The steps of the protocol, as the CLI names them.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Step {
    /// (a) geometry from angle/length pairs.
    Geometry,
    /// (b) K and θ0 from static torques; J and B from the pendulum drop.
    Passive,
    /// (c) force–length shape b and MTU rest length L0.
    ForceLength,
    /// (d) recruitment c2, c3.
    Recruitment,
    /// (e) Fcm, Kcm, Uc, Ur from the dynamic trial.
    Mechanical,
    /// (f) Fcm alone from the repeat of the dynamic trial.
    FcmUpdate,
    /// (a)–(e) in order, then (c)–(e) once more with the updated dynamics.
    All,
}

impl Step {
    /// The step's name in reports and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Step::Geometry => "geometry",
            Step::Passive => "passive",
            Step::ForceLength => "force-length",
            Step::Recruitment => "recruitment",
            Step::Mechanical => "mechanical",
            Step::FcmUpdate => "fcm-update",
            Step::All => "all",
        }
    }

    /// Parses a step name.
    pub fn parse(name: &str) -> Result<Step> {
        [
            Step::Geometry,
            Step::Passive,
            Step::ForceLength,
            Step::Recruitment,
            Step::Mechanical,
            Step::FcmUpdate,
            Step::All,
        ]
        .into_iter()
        .find(|s| s.name() == name)
        .ok_or_else(|| {
            Error::Identification(format!(
                "no step '{name}' (the steps are geometry, passive, force-length, recruitment, mechanical, fcm-update, all)"
            ))
        })
    }
}

/// One identified parameter.
#[derive(Debug, Clone, PartialEq)]
pub struct Estimate {
    /// The model file's `table.key` (carrying the unit).
    pub name: String,
    /// The estimate, in the key's unit.
    pub value: f64,
    /// Gauss–Newton standard error (same unit); `None` for a closed-form estimate.
    pub std_error: Option<f64>,
}

/// What one step found.
#[derive(Debug, Clone, PartialEq)]
pub struct StepReport {
    /// The step (`passive`, `force-length`, …).
    pub step: String,
    /// The estimates it wrote into the model.
    pub estimates: Vec<Estimate>,
    /// RMS of model − data over the step's main trial, in `residual_unit`.
    pub residual_rms: f64,
    /// The unit of the residual (`deg`, `N·m`, `m`).
    pub residual_unit: &'static str,
    /// NRMSD of the refit against the data (%, paper 1 eq. 19).
    pub nrmsd_percent: f64,
    /// For the Fcm update: the NRMSD with the model before the update (%).
    pub nrmsd_before_percent: Option<f64>,
    /// Data points fitted.
    pub points: usize,
    /// Iterations of the nonlinear fit (0 for a linear one).
    pub iterations: usize,
    /// `converged`, `max_iterations`, or `linear`.
    pub status: &'static str,
    /// Further findings (the pendulum's frequency and damping ratio, …).
    pub notes: Vec<String>,
}

impl StepReport {
    /// As JSON with unit-carrying keys.
    pub fn to_json(&self) -> serde_json::Value {
        let est: Vec<serde_json::Value> = self
            .estimates
            .iter()
            .map(
                |e| serde_json::json!({"name": e.name, "value": e.value, "std_error": e.std_error}),
            )
            .collect();
        serde_json::json!({
            "step": self.step,
            "estimates": est,
            "residual_rms": self.residual_rms,
            "residual_unit": self.residual_unit,
            "nrmsd_percent": self.nrmsd_percent,
            "nrmsd_before_percent": self.nrmsd_before_percent,
            "points": self.points,
            "iterations": self.iterations,
            "status": self.status,
            "notes": self.notes,
        })
    }
}

/// The identified model and what each step found.
#[derive(Debug, Clone, PartialEq)]
pub struct Identified {
    /// The model with every identified parameter replaced.
    pub model: KneeParams<f64>,
    /// One report per step run, in order.
    pub steps: Vec<StepReport>,
}

impl Identified {
    /// The report as JSON: `{"steps": [...], "model": {table.key: value}}`.
    pub fn report_json(&self) -> serde_json::Value {
        let mut model = serde_json::Map::new();
        for n in crate::model::param_names() {
            if let Ok(v) = crate::model::get_param(&self.model, &n) {
                model.insert(n, serde_json::json!(v));
            }
        }
        serde_json::json!({
            "format": "myostim-identification-report",
            "steps": self.steps.iter().map(StepReport::to_json).collect::<Vec<_>>(),
            "model": model,
        })
    }
}

/// Runs `step` on `protocol`, starting from `prior` (the parameters a step does not
/// identify are kept from it).
pub fn identify(step: Step, protocol: &Protocol, prior: &KneeParams<f64>) -> Result<Identified> {
    prior.validate().map_err(|error| Error::ModelValue {
        origin: None,
        error,
    })?;
    let mut model = *prior;
    let mut steps = Vec::new();
    // `all`: geometry, passive, then (c)–(e) twice.
    let total = if step == Step::All { 8 } else { 1 };
    let task = crate::progress::Task::start("identification", total, "steps");
    let mut done = 0;
    let mut run = |s: Step, model: &mut KneeParams<f64>, pass: Option<u32>| -> Result<()> {
        task.set(done);
        done += 1;
        let mut r = match s {
            Step::Geometry => match &protocol.geometry {
                Some(g) => geometry(g, model)?,
                None => return Ok(()),
            },
            Step::Passive => passive(protocol, model)?,
            Step::ForceLength => force_length(
                need(&protocol.force_length, protocol::files::FORCE_LENGTH, s)?,
                model,
            )?,
            Step::Recruitment => recruitment(
                need(&protocol.recruitment, protocol::files::RECRUITMENT, s)?,
                model,
            )?,
            Step::Mechanical => {
                mechanical(need(&protocol.dynamic, protocol::files::DYNAMIC, s)?, model)?
            }
            Step::FcmUpdate => fcm_update(
                need(&protocol.dynamic_repeat, protocol::files::DYNAMIC_REPEAT, s)?,
                model,
            )?,
            // Expanded below into its single steps; never passed here.
            Step::All => return Err(Error::Identification("'all' is not a single step".into())),
        };
        if let Some(p) = pass {
            r.notes.push(format!("pass {p} of 2"));
        }
        steps.push(r);
        Ok(())
    };
    match step {
        Step::All => {
            // (a) is optional: without geometry.csv the prior's geometry is given.
            run(Step::Geometry, &mut model, None)?;
            run(Step::Passive, &mut model, None)?;
            for pass in 1..=2 {
                run(Step::ForceLength, &mut model, Some(pass))?;
                run(Step::Recruitment, &mut model, Some(pass))?;
                run(Step::Mechanical, &mut model, Some(pass))?;
            }
        }
        Step::Geometry if protocol.geometry.is_none() => {
            return Err(Error::Identification(format!(
                "geometry: the protocol has no {} (without it the model's geometry is taken as given)",
                protocol::files::GEOMETRY
            )))
        }
        s => run(s, &mut model, None)?,
    }
    Ok(Identified { model, steps })
}

fn need<'a, T>(t: &'a Option<T>, file: &str, s: Step) -> Result<&'a T> {
    t.as_ref()
        .ok_or_else(|| Error::Identification(format!("{}: the protocol has no {file}", s.name())))
}

/// NRMSD (paper 1 eq. 19) of `model` against `data` (%); and the RMS of the residual.
pub fn nrmsd(model: &[f64], data: &[f64]) -> (f64, f64) {
    let n = data.len().max(1) as f64;
    let rms = (model
        .iter()
        .zip(data)
        .map(|(m, d)| (m - d) * (m - d))
        .sum::<f64>()
        / n)
        .sqrt();
    let (lo, hi) = data
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &d| {
            (l.min(d), h.max(d))
        });
    let range = (hi - lo).abs();
    (
        if range > 0.0 {
            100.0 * rms / range
        } else {
            f64::INFINITY
        },
        rms,
    )
}

fn distinct(v: &[f64], tol: f64) -> usize {
    let mut s: Vec<f64> = v.to_vec();
    s.sort_by(f64::total_cmp);
    let mut n = 0;
    let mut last = f64::NEG_INFINITY;
    for x in s {
        if x - last > tol {
            n += 1;
            last = x;
        }
    }
    n
}

fn est(name: &str, value: f64, se: Option<f64>) -> Estimate {
    Estimate {
        name: name.into(),
        value,
        std_error: se,
    }
}

/// (a) `L = Lext + r1·θ` by bounded linear least squares.
fn geometry(g: &protocol::GeometryTrial, model: &mut KneeParams<f64>) -> Result<StepReport> {
    if distinct(&g.angle_deg, 0.5) < 2 {
        return Err(Error::Identification(
            "quadriceps.moment_arm_m: the geometry trial has fewer than 2 distinct angles, so the slope of length against angle cannot be determined".into(),
        ));
    }
    let a: Vec<Vec<f64>> = g
        .angle_deg
        .iter()
        .map(|d| vec![1.0, d.to_radians()])
        .collect();
    let x = lsq::linear_lsq(&a, &g.length_m, &[0.01, 0.001], &[2.0, 0.2])?;
    model.quadriceps.l_ext = x[0];
    model.quadriceps.moment_arm = x[1];
    let fit: Vec<f64> = g
        .angle_deg
        .iter()
        .map(|d| x[0] + x[1] * d.to_radians())
        .collect();
    let (nr, rms) = nrmsd(&fit, &g.length_m);
    Ok(StepReport {
        step: "geometry".into(),
        estimates: vec![
            est("quadriceps.length_at_extension_m", x[0], None),
            est("quadriceps.moment_arm_m", x[1], None),
        ],
        residual_rms: rms,
        residual_unit: "m",
        nrmsd_percent: nr,
        nrmsd_before_percent: None,
        points: g.angle_deg.len(),
        iterations: 0,
        status: "linear",
        notes: Vec::new(),
    })
}

/// The linearised pendulum analysis: (J, B, ωn, ζ) from the swings of `x = θ − θ0`.
fn pendulum_guess(p: &AngleTrial, rest_deg: f64, k: f64) -> Result<(f64, f64, f64, f64)> {
    let fail = |why: &str| {
        Error::Identification(format!(
            "joint.inertia_kg_m2, joint.damping_N_m_s_per_rad: {why}, so the natural frequency and damping ratio (hence J and B) cannot be determined"
        ))
    };
    let n = p.angle_deg.len();
    if n < 10 {
        return Err(fail("the pendulum trial has fewer than 10 samples"));
    }
    // 5-sample moving average of the deviation from rest (degrees).
    let x: Vec<f64> = (0..n)
        .map(|i| {
            let (a, b) = (i.saturating_sub(2), (i + 3).min(n));
            p.angle_deg[a..b].iter().map(|v| v - rest_deg).sum::<f64>() / (b - a) as f64
        })
        .collect();
    let amp0 = x.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let hyst = (0.05 * amp0).max(1.0);
    if x[0].abs() < 2.0 * hyst {
        return Err(fail("the leg was released at (or near) its rest angle"));
    }
    // Extrema between crossings of the rest angle (with hysteresis).
    let mut extrema: Vec<(f64, f64)> = Vec::new(); // (time, |x|)
    let mut side = x[0].signum();
    let mut best = (p.t_s[0], x[0].abs());
    for (&xi, &ti) in x.iter().zip(&p.t_s).skip(1) {
        if xi * side > best.1 {
            best = (ti, xi.abs());
        }
        if xi * side < -hyst {
            extrema.push(best);
            side = -side;
            best = (ti, xi.abs());
        }
    }
    if !extrema.is_empty() && best.0 < p.t_s[n - 1] - 0.05 && best.1 > 2.0 * hyst {
        extrema.push(best);
    }
    if extrema.len() < 2 {
        return Err(fail(
            "the pendulum trial shows no swing through the rest angle and back",
        ));
    }
    let half_period = (extrema[extrema.len() - 1].0 - extrema[0].0) / (extrema.len() - 1) as f64;
    let d = (extrema[0].1 / extrema[1].1).ln().max(1e-6);
    let zeta = d / (core::f64::consts::PI * core::f64::consts::PI + d * d).sqrt();
    let wd = core::f64::consts::PI / half_period;
    let wn = wd / (1.0 - zeta * zeta).sqrt();
    let j = k / (wn * wn);
    let b = 2.0 * zeta * (j * k).sqrt();
    Ok((j, b, wn, zeta))
}

/// (b) K and θ0 from static torques, then J and B from the pendulum.
fn passive(protocol: &Protocol, model: &mut KneeParams<f64>) -> Result<StepReport> {
    let s = need(
        &protocol.passive_static,
        protocol::files::PASSIVE_STATIC,
        Step::Passive,
    )?;
    if distinct(&s.angle_deg, 0.5) < 2 {
        return Err(Error::Identification(
            "joint.static_torque_N_m, joint.rest_angle_rad: the static torques are at fewer than 2 distinct angles, so K·sin(θ0 − θ) cannot be determined".into(),
        ));
    }
    // T = K·sinθ0·cosθ − K·cosθ0·sinθ: linear in (K·sinθ0 ≥ 0, K·cosθ0).
    let a: Vec<Vec<f64>> = s
        .angle_deg
        .iter()
        .map(|d| vec![d.to_radians().cos(), -d.to_radians().sin()])
        .collect();
    let x = lsq::linear_lsq(&a, &s.torque_n_m, &[0.0, -1000.0], &[1000.0, 1000.0])?;
    let k = x[0].hypot(x[1]);
    let rest = x[0].atan2(x[1]);
    let static_rest = rest;
    if k.is_nan() || k <= 1e-6 {
        return Err(Error::Identification(
            "joint.static_torque_N_m: the static torques are all zero, so K and the rest angle cannot be determined".into(),
        ));
    }

    let p = need(&protocol.pendulum, protocol::files::PENDULUM, Step::Passive)?;
    let (j0, b0, wn, zeta) = pendulum_guess(p, rest.to_degrees(), k)?;
    let pattern = pattern_from_columns(
        &p.t_s,
        &vec![0.0; p.t_s.len()],
        &vec![20.0; p.t_s.len()],
        &vec![0.0; p.t_s.len()],
    )?;
    let release = p.angle_deg[0].to_radians();
    let mut base = *model;
    base.joint.static_torque = k;
    base.joint.rest_angle = rest;
    // The goniometer sees the rest angle directly (where the swing settles), far more
    // precisely than the static torques do: θ0 is refitted with J, B and the release
    // angle (K fixed), and K is then refitted given θ0.
    let fit = lsq::levenberg_marquardt(
        [
            "joint.inertia_kg_m2",
            "joint.damping_N_m_s_per_rad",
            "pendulum release angle (rad)",
            "joint.rest_angle_rad",
        ],
        [j0.clamp(0.011, 9.9), b0.clamp(0.0, 99.0), release, rest],
        [0.01, 0.0, 0.0, 0.0],
        [10.0, 100.0, core::f64::consts::PI, core::f64::consts::PI],
        60,
        |x| {
            let mut m: KneeParams<Dual<4>> = base.cast();
            m.joint.inertia = Dual::variable(x[0], 0);
            m.joint.damping = Dual::variable(x[1], 1);
            m.joint.rest_angle = Dual::variable(x[3], 3);
            let th = knee_angles(&m, &pattern, Some(Dual::variable(x[2], 2)), &p.t_s)?;
            Ok(th
                .iter()
                .zip(&p.angle_deg)
                .map(|(m, d)| *m - Dual::constant(*d))
                .collect())
        },
    )?;
    let rest = fit.x[3];
    // K given θ0: one-parameter bounded linear least squares on the static torques.
    let a: Vec<Vec<f64>> = s
        .angle_deg
        .iter()
        .map(|d| vec![(rest - d.to_radians()).sin()])
        .collect();
    let k_new = lsq::linear_lsq(&a, &s.torque_n_m, &[0.0], &[1000.0])?[0];
    if k_new.is_nan() || k_new <= 1e-6 {
        return Err(Error::Identification(
            "joint.static_torque_N_m: the static torques do not pull the leg towards the rest angle the pendulum shows, so K cannot be determined".into(),
        ));
    }
    // The pendulum determines K/J and B/J: J and B scale with K.
    let ratio = k_new / k;
    let k = k_new;
    model.joint.static_torque = k;
    model.joint.rest_angle = rest;
    model.joint.inertia = fit.x[0] * ratio;
    model.joint.damping = fit.x[1] * ratio;
    let fit_static: Vec<f64> = s
        .angle_deg
        .iter()
        .map(|d| k * (rest - d.to_radians()).sin())
        .collect();
    let (static_nr, static_rms) = nrmsd(&fit_static, &s.torque_n_m);
    let (static_rest, fit) = (static_rest, fit);
    let sim: Vec<f64> = fit
        .residuals
        .iter()
        .zip(&p.angle_deg)
        .map(|(r, d)| r + d)
        .collect();
    let (nr, rms) = nrmsd(&sim, &p.angle_deg);
    Ok(StepReport {
        step: "passive".into(),
        estimates: vec![
            est("joint.static_torque_N_m", k, None),
            est("joint.rest_angle_rad", rest, Some(fit.std_errors[3])),
            est("joint.inertia_kg_m2", fit.x[0] * ratio, Some(fit.std_errors[0] * ratio)),
            est(
                "joint.damping_N_m_s_per_rad",
                fit.x[1] * ratio,
                Some(fit.std_errors[1] * ratio),
            ),
        ],
        residual_rms: rms,
        residual_unit: "deg",
        nrmsd_percent: nr,
        nrmsd_before_percent: None,
        points: p.t_s.len(),
        iterations: fit.iterations,
        status: fit.status.as_str(),
        notes: vec![
            format!(
                "static torques: residual {static_rms:.4} N·m RMS, NRMSD {static_nr:.3} % over {} angles",
                s.angle_deg.len()
            ),
            format!(
                "pendulum, linearised analysis: natural frequency {wn:.4} rad/s, damping ratio {zeta:.4}, giving J = {j0:.4} kg·m², B = {b0:.4} N·m·s/rad before the nonlinear refinement"
            ),
            format!(
                "pendulum release angle {:.3}° (fitted); rest angle from the static torques alone {:.3}°, from the pendulum {:.3}° (kept)",
                fit.x[2].to_degrees(),
                static_rest.to_degrees(),
                rest.to_degrees()
            ),
        ],
    })
}

/// The isometric residuals (model − data, N·m) of `trial` for the model `m`.
fn iso_residuals<const N: usize>(
    trial: &IsometricTrial,
    m: &myostim_core::muscle::MuscleParams<Dual<N>>,
) -> Result<Vec<Dual<N>>> {
    let mut r = Vec::with_capacity(trial.angle_deg.len());
    for i in 0..trial.angle_deg.len() {
        let t = isometric_plateau(
            m,
            trial.angle_deg[i].to_radians(),
            trial.pulse_width_us[i],
            trial.frequency_hz[i],
        )?;
        r.push(t - Dual::constant(trial.torque_n_m[i]));
    }
    Ok(r)
}

fn iso_report(
    step: &str,
    trial: &IsometricTrial,
    fit: &lsq::Fit<3>,
    names: [&str; 3],
    notes: Vec<String>,
) -> StepReport {
    let sim: Vec<f64> = fit
        .residuals
        .iter()
        .zip(&trial.torque_n_m)
        .map(|(r, d)| r + d)
        .collect();
    let (nr, rms) = nrmsd(&sim, &trial.torque_n_m);
    StepReport {
        step: step.into(),
        estimates: (0..3)
            .map(|i| est(names[i], fit.x[i], Some(fit.std_errors[i])))
            .collect(),
        residual_rms: rms,
        residual_unit: "N·m",
        nrmsd_percent: nr,
        nrmsd_before_percent: None,
        points: trial.angle_deg.len(),
        iterations: fit.iterations,
        status: fit.status.as_str(),
        notes,
    }
}

/// (c) b, L0 and the scale Fcm from isometric torques at several angles.
fn force_length(trial: &IsometricTrial, model: &mut KneeParams<f64>) -> Result<StepReport> {
    if distinct(&trial.pulse_width_us, 0.5) != 1 || distinct(&trial.frequency_hz, 1e-6) != 1 {
        return Err(Error::Identification(
            "quadriceps.force_length_shape_b: the force-length contractions must all be at one stimulation level (one pulse width, one frequency)".into(),
        ));
    }
    if distinct(&trial.angle_deg, 0.5) < 3 {
        return Err(Error::Identification(
            "quadriceps.force_length_shape_b: the force-length trial has fewer than 3 distinct angles, so the width of the force-length curve cannot be determined".into(),
        ));
    }
    let q = model.quadriceps;
    // The paper's linear least squares: ln T = a0 + a1·θ + a2·θ² on positive torques.
    let pos: Vec<usize> = (0..trial.torque_n_m.len())
        .filter(|&i| trial.torque_n_m[i] > 0.0)
        .collect();
    if distinct(
        &pos.iter().map(|&i| trial.angle_deg[i]).collect::<Vec<_>>(),
        0.5,
    ) < 3
    {
        return Err(Error::Identification(
            "quadriceps.force_length_shape_b: fewer than 3 angles with a positive active torque"
                .into(),
        ));
    }
    let a: Vec<Vec<f64>> = pos
        .iter()
        .map(|&i| {
            let t = trial.angle_deg[i].to_radians();
            vec![1.0, t, t * t]
        })
        .collect();
    let y: Vec<f64> = pos.iter().map(|&i| trial.torque_n_m[i].ln()).collect();
    let c = lsq::linear_lsq(&a, &y, &[-1e3, -1e3, -1e3], &[1e3, 1e3, 1e3])?;
    if c[2].is_nan() || c[2] >= 0.0 {
        return Err(Error::Identification(
            "quadriceps.force_length_shape_b: the torques do not fall off on both sides of a peak (ln torque is not concave in the angle); take angles on both sides of the optimum".into(),
        ));
    }
    let b0 = q.moment_arm / (q.l_c0 * (-c[2]).sqrt());
    let opt0 = -c[1] / (2.0 * c[2]);
    let l0_0 = q.l_ext + q.moment_arm * opt0;
    // Scale Fcm so that the start matches the largest torque.
    let mut start = q;
    start.b = b0.clamp(0.02, 9.0);
    start.l0 = l0_0.clamp(q.l_c0 + 1e-3, 1.99);
    let imax = (0..trial.torque_n_m.len())
        .max_by(|&i, &j| trial.torque_n_m[i].total_cmp(&trial.torque_n_m[j]))
        .unwrap_or(0);
    let t_start = isometric_plateau(
        &start,
        trial.angle_deg[imax].to_radians(),
        trial.pulse_width_us[imax],
        trial.frequency_hz[imax],
    )?;
    let fcm0 = if t_start > 0.0 {
        (q.f_cm * trial.torque_n_m[imax] / t_start).clamp(2.0, 9000.0)
    } else {
        q.f_cm
    };
    let names = [
        "quadriceps.max_isometric_force_N",
        "quadriceps.force_length_shape_b",
        "quadriceps.mtu_rest_length_m",
    ];
    let fit = lsq::levenberg_marquardt(
        names,
        [fcm0, start.b, start.l0],
        [1.0, 0.01, q.l_c0 + 1e-4],
        [1.0e4, 10.0, 2.0],
        60,
        |x| {
            let mut m: myostim_core::muscle::MuscleParams<Dual<3>> =
                model.cast::<Dual<3>>().quadriceps;
            m.f_cm = Dual::variable(x[0], 0);
            m.b = Dual::variable(x[1], 1);
            m.l0 = Dual::variable(x[2], 2);
            iso_residuals(trial, &m)
        },
    )?;
    model.quadriceps.f_cm = fit.x[0];
    model.quadriceps.b = fit.x[1];
    model.quadriceps.l0 = fit.x[2];
    let opt = (fit.x[2] - q.l_ext) / q.moment_arm;
    Ok(iso_report(
        "force-length",
        trial,
        &fit,
        names,
        vec![
            format!(
                "linear least squares on ln torque (the paper's method): b = {b0:.4}, optimal angle {:.2}°",
                opt0.to_degrees()
            ),
            format!(
                "optimal angle (CE at rest length, slack series element) {:.2}°; Fcm here is the torque scale given c1 = {}, refined by the mechanical step",
                opt.to_degrees(),
                q.c1
            ),
        ],
    ))
}

/// (d) c2, c3 and the scale Fcm from isometric torques at several pulse widths.
fn recruitment(trial: &IsometricTrial, model: &mut KneeParams<f64>) -> Result<StepReport> {
    if distinct(&trial.angle_deg, 0.5) != 1 {
        return Err(Error::Identification(
            "quadriceps.recruitment_slope_c2, quadriceps.recruitment_inflexion_c3: the recruitment contractions must all be at one angle (the optimal one)".into(),
        ));
    }
    let active: Vec<f64> = trial
        .pulse_width_us
        .iter()
        .copied()
        .filter(|&w| w > 0.0)
        .collect();
    if distinct(&active, 0.5) < 3 {
        return Err(Error::Identification(
            "quadriceps.recruitment_slope_c2, quadriceps.recruitment_inflexion_c3: the recruitment trial has fewer than 3 distinct non-zero pulse widths, so the recruitment curve cannot be determined".into(),
        ));
    }
    let q = model.quadriceps;
    let names = [
        "quadriceps.max_isometric_force_N",
        "quadriceps.recruitment_slope_c2",
        "quadriceps.recruitment_inflexion_c3",
    ];
    let fit = lsq::levenberg_marquardt(
        names,
        [q.f_cm, q.c2, q.c3],
        [1.0, 0.1, 0.0],
        [1.0e4, 100.0, 1.0],
        60,
        |x| {
            let mut m: myostim_core::muscle::MuscleParams<Dual<3>> =
                model.cast::<Dual<3>>().quadriceps;
            m.f_cm = Dual::variable(x[0], 0);
            m.c2 = Dual::variable(x[1], 1);
            m.c3 = Dual::variable(x[2], 2);
            iso_residuals(trial, &m)
        },
    )?;
    check_recruitment_span(&active, fit.x[1], fit.x[2], q.pw_max.us())?;
    model.quadriceps.f_cm = fit.x[0];
    model.quadriceps.c2 = fit.x[1];
    model.quadriceps.c3 = fit.x[2];
    Ok(iso_report(
        "recruitment",
        trial,
        &fit,
        names,
        vec![format!(
            "recruitment plateau c1 = {} kept from the starting model: it multiplies Fcm and Kcm everywhere, so torque data determine only c1·Fcm and c1·Kcm",
            q.c1
        )],
    ))
}

/// The fitted recruitment curve must lie at or below [`RECRUITMENT_FOOT`] of its plateau
/// at the smallest measured pulse width and at or above [`RECRUITMENT_PLATEAU`] at the
/// largest: otherwise the data do not span the curve (only its foot, or only its top,
/// was measured) and c2, c3 (and the scale Fcm) are extrapolations. From widths on the
/// foot alone, noisy torques can be fitted by a steep curve that saturates within the
/// data (seen: widths 20–100 µs of a subject with c2 = 7, c3 = 0.5 gave c2 = 22.7,
/// c3 = 0.056, Fcm = 30 N), which this check refuses because that curve is already at
/// 45 % of its plateau at 20 µs.
pub const RECRUITMENT_FOOT: f64 = 0.2;
/// See [`RECRUITMENT_FOOT`].
pub const RECRUITMENT_PLATEAU: f64 = 0.8;

/// Refuses a recruitment fit (c2, c3; widths in µs) whose curve the measured non-zero
/// widths `active` do not span, from its foot to its plateau.
fn check_recruitment_span(active: &[f64], c2: f64, c3: f64, pw_max_us: f64) -> Result<()> {
    let lo = active.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = active.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let frac = |w: f64| myostim_core::muscle::recruitment(w, pw_max_us, 1.0, c2, c3);
    let (f_lo, f_hi) = (frac(lo), frac(hi));
    let foot = f_lo <= RECRUITMENT_FOOT;
    let top = f_hi >= RECRUITMENT_PLATEAU;
    if foot && top {
        return Ok(());
    }
    let mut why = Vec::new();
    if !foot {
        why.push(format!(
            "at the smallest width ({lo} µs) it is already at {:.0} % of its plateau (at most {:.0} % needed: measure below the motor threshold too)",
            100.0 * f_lo,
            100.0 * RECRUITMENT_FOOT
        ));
    }
    if !top {
        why.push(format!(
            "at the largest width ({hi} µs) it is at {:.0} % of its plateau (at least {:.0} % needed: measure up to where the torque stops rising)",
            100.0 * f_hi,
            100.0 * RECRUITMENT_PLATEAU
        ));
    }
    Err(Error::Identification(format!(
        "quadriceps.recruitment_slope_c2, quadriceps.recruitment_inflexion_c3: the recruitment trial's pulse widths ({lo}–{hi} µs) do not span the recruitment curve, so c2 and c3 would be extrapolated: the fitted curve (c2 = {c2:.3}, c3 = {c3:.3}, inflexion at {:.0} µs): {}",
        c3 * pw_max_us,
        why.join("; and ")
    )))
}

fn dynamic_pattern(d: &AngleTrial) -> Result<crate::pattern::StimPattern> {
    pattern_from_columns(&d.t_s, &d.pulse_width_us, &d.frequency_hz, &d.amplitude_ma).map_err(|e| {
        Error::Identification(format!(
            "the dynamic trial's stimulation columns do not form a valid pattern: {e}"
        ))
    })
}

fn check_dynamic(d: &AngleTrial, params: &str) -> Result<()> {
    let stimulated = (0..d.t_s.len())
        .any(|i| d.pulse_width_us[i] > 0.0 && d.frequency_hz[i] > 0.0 && d.amplitude_ma[i] > 0.0);
    if !stimulated {
        return Err(Error::Identification(format!(
            "{params}: the dynamic trial has no stimulation (pulse width, frequency or amplitude 0 throughout), so the muscle is not excited and these cannot be determined"
        )));
    }
    let (lo, hi) = d
        .angle_deg
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &a| {
            (l.min(a), h.max(a))
        });
    if hi - lo < 2.0 {
        return Err(Error::Identification(format!(
            "{params}: the knee angle stays within {:.2}° during the dynamic trial (constant angle), so the trajectory carries no information about these",
            hi - lo
        )));
    }
    Ok(())
}

fn angle_residuals<const N: usize>(
    m: &KneeParams<Dual<N>>,
    pattern: &crate::pattern::StimPattern,
    d: &AngleTrial,
) -> Result<Vec<Dual<N>>> {
    let th = knee_angles(m, pattern, None, &d.t_s)?;
    Ok(th
        .iter()
        .zip(&d.angle_deg)
        .map(|(m, a)| *m - Dual::constant(*a))
        .collect())
}

/// A note when the refitted model, run on the trial, left its valid range (the CE
/// strain-rate denominator guard engaged; SAFETY.md: such a model must not drive a
/// stimulation controller).
fn guard_note(
    model: &KneeParams<f64>,
    pattern: &crate::pattern::StimPattern,
    d: &AngleTrial,
) -> Result<Option<String>> {
    let (_, stats) = knee_angles_with_stats(model, pattern, None, &d.t_s)?;
    Ok((stats.denominator_guards > 0).then(|| {
        format!(
            "warning: with the identified parameters the CE strain-rate denominator guard engaged {} times on this trial: the model left its valid range",
            stats.denominator_guards
        )
    }))
}

/// (e) Fcm, Kcm, Uc, Ur from the dynamic trial.
fn mechanical(d: &AngleTrial, model: &mut KneeParams<f64>) -> Result<StepReport> {
    let names = [
        "quadriceps.max_isometric_force_N",
        "quadriceps.max_stiffness_N_per_m",
        "quadriceps.contraction_rate_u_c_per_s",
        "quadriceps.relaxation_rate_u_r_per_s",
    ];
    check_dynamic(d, &names.join(", "))?;
    let pattern = dynamic_pattern(d)?;
    let q = model.quadriceps;
    let base = *model;
    let fit = lsq::levenberg_marquardt(
        names,
        [q.f_cm, q.k_cm.max(1.0), q.u_c, q.u_r],
        [1.0, 1.0, 0.1, 0.1],
        [1.0e4, 1.0e6, 1000.0, 1000.0],
        60,
        |x| {
            let mut m: KneeParams<Dual<4>> = base.cast();
            m.quadriceps.f_cm = Dual::variable(x[0], 0);
            m.quadriceps.k_cm = Dual::variable(x[1], 1);
            m.quadriceps.u_c = Dual::variable(x[2], 2);
            m.quadriceps.u_r = Dual::variable(x[3], 3);
            angle_residuals(&m, &pattern, d)
        },
    )?;
    model.quadriceps.f_cm = fit.x[0];
    model.quadriceps.k_cm = fit.x[1];
    model.quadriceps.u_c = fit.x[2];
    model.quadriceps.u_r = fit.x[3];
    let sim: Vec<f64> = fit
        .residuals
        .iter()
        .zip(&d.angle_deg)
        .map(|(r, a)| r + a)
        .collect();
    let (nr, rms) = nrmsd(&sim, &d.angle_deg);
    Ok(StepReport {
        step: "mechanical".into(),
        estimates: (0..4)
            .map(|i| est(names[i], fit.x[i], Some(fit.std_errors[i])))
            .collect(),
        residual_rms: rms,
        residual_unit: "deg",
        nrmsd_percent: nr,
        nrmsd_before_percent: None,
        points: d.t_s.len(),
        iterations: fit.iterations,
        status: fit.status.as_str(),
        notes: [format!(
            "Fcm and Kcm are given c1 = {} (only c1·Fcm and c1·Kcm are determined)",
            q.c1
        )]
        .into_iter()
        .chain(guard_note(model, &pattern, d)?)
        .collect(),
    })
}

/// (f) Fcm alone from the repeat of the dynamic trial in a later session.
fn fcm_update(d: &AngleTrial, model: &mut KneeParams<f64>) -> Result<StepReport> {
    let name = "quadriceps.max_isometric_force_N";
    check_dynamic(d, name)?;
    let pattern = dynamic_pattern(d)?;
    let base = *model;
    let before = knee_angles(&base, &pattern, None, &d.t_s)?;
    let (nr_before, _) = nrmsd(&before, &d.angle_deg);
    let fit = lsq::levenberg_marquardt([name], [base.quadriceps.f_cm], [1.0], [1.0e4], 60, |x| {
        let mut m: KneeParams<Dual<1>> = base.cast();
        m.quadriceps.f_cm = Dual::variable(x[0], 0);
        angle_residuals(&m, &pattern, d)
    })?;
    model.quadriceps.f_cm = fit.x[0];
    let sim: Vec<f64> = fit
        .residuals
        .iter()
        .zip(&d.angle_deg)
        .map(|(r, a)| r + a)
        .collect();
    let (nr, rms) = nrmsd(&sim, &d.angle_deg);
    Ok(StepReport {
        step: "fcm-update".into(),
        estimates: vec![est(name, fit.x[0], Some(fit.std_errors[0]))],
        residual_rms: rms,
        residual_unit: "deg",
        nrmsd_percent: nr,
        nrmsd_before_percent: Some(nr_before),
        points: d.t_s.len(),
        iterations: fit.iterations,
        status: fit.status.as_str(),
        notes: [format!(
            "Fcm {:.2} N → {:.2} N; trajectory NRMSD {nr_before:.3} % → {nr:.3} %",
            base.quadriceps.f_cm, fit.x[0]
        )]
        .into_iter()
        .chain(guard_note(model, &pattern, d)?)
        .collect(),
    })
}
