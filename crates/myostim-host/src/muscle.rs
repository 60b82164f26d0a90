//! Runs of the core's muscle models over whole histories (docs/models.md M3, M4): the
//! Thelen 2003 muscle driven by an activation (or excitation) and a musculotendon
//! length history, and the Ding family's force under a pulse train. The CLI's
//! `myostim muscle …` and Python's `thelen2003_simulate` / `ding_force` call these.

// `!(x > y)` is deliberate here: it is true for NaN, which must fail every such test.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use std::io::Write;

use myostim_core::ding::{DingModel, DingParams, DingPulse, DingSimulator};
use myostim_core::hill::{Drive, HillInput, HillStats, Tendon, ThelenParams, ThelenSimulator};
use myostim_core::units::{Current, PulseWidth};

use crate::bounds::Interval;
use crate::csvtable::{write_columns, CsvTable};
use crate::{Error, Result};

/// The Thelen parameters that may be overridden by name, with their units.
pub const THELEN_OVERRIDES: [&str; 12] = [
    "max_contraction_velocity",
    "fmax_tendon_strain",
    "fmax_muscle_strain",
    "kshape_active",
    "kshape_passive",
    "af",
    "flen",
    "fv_linear_extrap_threshold",
    "maximum_pennation_angle",
    "activation_time_constant",
    "deactivation_time_constant",
    "minimum_activation",
];

/// A Thelen muscle from its four main parameters (N, m, m, rad) and overrides of the
/// others by name ([`THELEN_OVERRIDES`]; OpenSim's property names and units: lopt/s,
/// dimensionless, rad, s), validated.
pub fn thelen_params(
    max_isometric_force_n: f64,
    optimal_fiber_length_m: f64,
    tendon_slack_length_m: f64,
    pennation_angle_rad: f64,
    overrides: &[(String, f64)],
) -> Result<ThelenParams<f64>> {
    let mut p = ThelenParams::new(
        max_isometric_force_n,
        optimal_fiber_length_m,
        tendon_slack_length_m,
        pennation_angle_rad,
    );
    for (name, v) in overrides {
        let slot = match name.as_str() {
            "max_contraction_velocity" => &mut p.max_contraction_velocity,
            "fmax_tendon_strain" => &mut p.fmax_tendon_strain,
            "fmax_muscle_strain" => &mut p.fmax_muscle_strain,
            "kshape_active" => &mut p.kshape_active,
            "kshape_passive" => &mut p.kshape_passive,
            "af" => &mut p.af,
            "flen" => &mut p.flen,
            "fv_linear_extrap_threshold" => &mut p.fv_linear_extrap_threshold,
            "maximum_pennation_angle" => &mut p.maximum_pennation_angle,
            "activation_time_constant" => &mut p.activation_time_constant,
            "deactivation_time_constant" => &mut p.deactivation_time_constant,
            "minimum_activation" => &mut p.minimum_activation,
            other => {
                return Err(Error::Muscle(format!(
                    "unknown Thelen 2003 parameter '{other}' (known: {})",
                    THELEN_OVERRIDES.join(", ")
                )))
            }
        };
        *slot = *v;
    }
    p.validate().map_err(|e| Error::Muscle(e.to_string()))?;
    Ok(p)
}

/// What drives the muscle and how its tendon behaves.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ThelenOptions {
    /// Compliant or rigid tendon.
    pub tendon: Tendon,
    /// The input is the activation (imposed) or the excitation (first-order dynamics).
    pub drive: Drive,
    /// Initial fibre length (m); default the equilibrium.
    pub initial_fiber_length_m: Option<f64>,
    /// Largest integration substep (s); default [`ThelenSimulator::default_max_substep`].
    pub max_substep_s: Option<f64>,
}

impl Default for ThelenOptions {
    fn default() -> Self {
        ThelenOptions {
            tendon: Tendon::Compliant,
            drive: Drive::Activation,
            initial_fiber_length_m: None,
            max_substep_s: None,
        }
    }
}

/// A simulated history: unit-carrying columns, one row per input sample.
#[derive(Debug, Clone, PartialEq)]
pub struct ThelenTrajectory {
    /// Time (s).
    pub t_s: Vec<f64>,
    /// Activation (dimensionless, as the model used it: at least its minimum).
    pub activation: Vec<f64>,
    /// Musculotendon length (m).
    pub mtu_length_m: Vec<f64>,
    /// Musculotendon lengthening velocity (m/s), given or differentiated.
    pub mtu_velocity_m_s: Vec<f64>,
    /// Fibre length (m).
    pub fiber_length_m: Vec<f64>,
    /// Fibre velocity (m/s, positive lengthening).
    pub fiber_velocity_m_s: Vec<f64>,
    /// Pennation angle (rad).
    pub pennation_angle_rad: Vec<f64>,
    /// Tendon length (m).
    pub tendon_length_m: Vec<f64>,
    /// Tendon force (N).
    pub tendon_force_n: Vec<f64>,
    /// Active fibre force (N).
    pub active_fiber_force_n: Vec<f64>,
    /// Passive fibre force (N).
    pub passive_fiber_force_n: Vec<f64>,
    /// Integrator counters.
    pub stats: HillStats,
}

impl ThelenTrajectory {
    /// The columns with their unit-carrying names (the CSV header and Python's keys).
    pub fn columns(&self) -> Vec<(&'static str, &[f64])> {
        vec![
            ("t_s", &self.t_s),
            ("activation", &self.activation),
            ("mtu_length_m", &self.mtu_length_m),
            ("mtu_velocity_m_s", &self.mtu_velocity_m_s),
            ("fiber_length_m", &self.fiber_length_m),
            ("fiber_velocity_m_s", &self.fiber_velocity_m_s),
            ("pennation_angle_rad", &self.pennation_angle_rad),
            ("tendon_length_m", &self.tendon_length_m),
            ("tendon_force_N", &self.tendon_force_n),
            ("active_fiber_force_N", &self.active_fiber_force_n),
            ("passive_fiber_force_N", &self.passive_fiber_force_n),
        ]
    }

    /// Writes the trajectory as CSV.
    pub fn write_csv(&self, w: &mut dyn Write) -> std::io::Result<()> {
        write_columns(w, &self.columns())
    }
}

/// The derivative of `y(t)` by central differences (second-order one-sided at the
/// ends; non-uniform spacing allowed). `t` strictly increasing, at least 2 samples.
pub fn differentiate(t: &[f64], y: &[f64]) -> Vec<f64> {
    let n = t.len().min(y.len());
    if n < 2 {
        return vec![0.0; n];
    }
    if n == 2 {
        let d = (y[1] - y[0]) / (t[1] - t[0]);
        return vec![d, d];
    }
    // Three-point formula for the derivative at x_k using x_i, x_j, x_k (Lagrange).
    let three = |i: usize, j: usize, k: usize, at: usize| {
        let (x0, x1, x2) = (t[i], t[j], t[k]);
        let x = t[at];
        y[i] * (2.0 * x - x1 - x2) / ((x0 - x1) * (x0 - x2))
            + y[j] * (2.0 * x - x0 - x2) / ((x1 - x0) * (x1 - x2))
            + y[k] * (2.0 * x - x0 - x1) / ((x2 - x0) * (x2 - x1))
    };
    (0..n)
        .map(|m| {
            if m == 0 {
                three(0, 1, 2, 0)
            } else if m == n - 1 {
                three(n - 3, n - 2, n - 1, n - 1)
            } else {
                three(m - 1, m, m + 1, m)
            }
        })
        .collect()
}

/// Simulates the Thelen muscle over the samples `t_s` (s, strictly increasing), drive
/// (dimensionless, 0–1), musculotendon length (m) and, optionally, its velocity (m/s;
/// differentiated from the lengths when absent).
pub fn thelen_simulate(
    params: &ThelenParams<f64>,
    options: &ThelenOptions,
    t_s: &[f64],
    drive: &[f64],
    mtu_length_m: &[f64],
    mtu_velocity_m_s: Option<&[f64]>,
) -> Result<ThelenTrajectory> {
    let n = t_s.len();
    if n == 0 {
        return Err(Error::Muscle("no samples".into()));
    }
    for (name, len) in [
        ("activation/excitation", drive.len()),
        ("mtu_length_m", mtu_length_m.len()),
    ]
    .into_iter()
    .chain(mtu_velocity_m_s.map(|v| ("mtu_velocity_m_s", v.len())))
    {
        if len != n {
            return Err(Error::Muscle(format!(
                "{name} has {len} samples, t_s has {n}"
            )));
        }
    }
    let velocity = match mtu_velocity_m_s {
        Some(v) => v.to_vec(),
        None => {
            if let Some(k) = t_s.windows(2).position(|w| !(w[1] > w[0])) {
                return Err(Error::Muscle(format!(
                    "sample {}: time {} s is not after the previous sample's {} s",
                    k + 1,
                    t_s[k + 1],
                    t_s[k]
                )));
            }
            differentiate(t_s, mtu_length_m)
        }
    };
    let input = |i: usize| HillInput {
        t: t_s[i],
        drive: drive[i],
        mtu_length: mtu_length_m[i],
        mtu_velocity: velocity[i],
    };
    let muscle_err = |e: myostim_core::hill::HillError| Error::Muscle(e.to_string());
    let mut sim = ThelenSimulator::new(
        params,
        options.tendon,
        options.drive,
        input(0),
        options.initial_fiber_length_m,
    )
    .map_err(muscle_err)?;
    if let Some(h) = options.max_substep_s {
        MAX_SUBSTEP_S
            .check("max_substep_s", "s", h)
            .map_err(|e| Error::Muscle(e.to_string().replace("simulation: ", "")))?;
        let span = t_s[t_s.len() - 1] - t_s[0];
        let steps = span / h;
        if !(steps <= crate::bounds::MAX_STEPS as f64) {
            return Err(Error::Muscle(format!(
                "max_substep_s = {h} s over the input's {span} s is {steps:e} substeps, above the maximum of {} (a longer substep)",
                crate::bounds::MAX_STEPS
            )));
        }
        sim.set_max_substep(h);
    }
    let mut tr = ThelenTrajectory {
        t_s: Vec::with_capacity(n),
        activation: Vec::with_capacity(n),
        mtu_length_m: Vec::with_capacity(n),
        mtu_velocity_m_s: Vec::with_capacity(n),
        fiber_length_m: Vec::with_capacity(n),
        fiber_velocity_m_s: Vec::with_capacity(n),
        pennation_angle_rad: Vec::with_capacity(n),
        tendon_length_m: Vec::with_capacity(n),
        tendon_force_n: Vec::with_capacity(n),
        active_fiber_force_n: Vec::with_capacity(n),
        passive_fiber_force_n: Vec::with_capacity(n),
        stats: HillStats::default(),
    };
    let mut out = sim.output();
    for i in 0..n {
        if i > 0 {
            out = sim.advance(input(i)).map_err(muscle_err)?;
        }
        tr.t_s.push(t_s[i]);
        tr.activation.push(out.activation);
        tr.mtu_length_m.push(mtu_length_m[i]);
        tr.mtu_velocity_m_s.push(velocity[i]);
        tr.fiber_length_m.push(out.fiber_length);
        tr.fiber_velocity_m_s.push(out.fiber_velocity);
        tr.pennation_angle_rad.push(out.pennation_angle);
        tr.tendon_length_m.push(out.tendon_length);
        tr.tendon_force_n.push(out.tendon_force);
        tr.active_fiber_force_n.push(out.active_fiber_force);
        tr.passive_fiber_force_n.push(out.passive_fiber_force);
    }
    tr.stats = sim.stats();
    Ok(tr)
}

/// Reads the input table of `myostim muscle simulate`: `t_s`, `activation` (or
/// `excitation`, per `drive`), `mtu_length_m`, and optionally `mtu_velocity_m_s`, then
/// simulates.
pub fn thelen_simulate_table(
    params: &ThelenParams<f64>,
    options: &ThelenOptions,
    table: &CsvTable,
) -> Result<ThelenTrajectory> {
    let t = table.require_increasing("t_s")?;
    let drive_name = match options.drive {
        Drive::Activation => "activation",
        Drive::Excitation => "excitation",
    };
    let drive = table.require(drive_name)?;
    if let Some(k) = drive.iter().position(|x| !(0.0..=1.0).contains(x)) {
        return Err(Error::Table {
            origin: table.origin(),
            message: format!(
                "data row {}: {drive_name} = {} is outside [0, 1]",
                k + 1,
                drive[k]
            ),
        });
    }
    let lmt = table.require("mtu_length_m")?;
    if let Some(k) = lmt.iter().position(|x| !(*x > 0.0)) {
        return Err(Error::Table {
            origin: table.origin(),
            message: format!(
                "data row {}: mtu_length_m = {} is not positive",
                k + 1,
                lmt[k]
            ),
        });
    }
    let vmt = table.get("mtu_velocity_m_s");
    thelen_simulate(params, options, t, drive, lmt, vmt)
}

/// A Ding model's name as the faces spell it.
pub fn ding_model(name: &str) -> Result<DingModel> {
    match name {
        "ding2003" => Ok(DingModel::Ding2003),
        "ding2007" => Ok(DingModel::Ding2007),
        "hmed2018" => Ok(DingModel::Hmed2018),
        other => Err(Error::Muscle(format!(
            "unknown Ding model '{other}' (known: ding2003, ding2007, hmed2018)"
        ))),
    }
}

/// The Ding force and states at the evaluation times.
#[derive(Debug, Clone, PartialEq)]
pub struct DingRun {
    /// Evaluation times (s).
    pub t_s: Vec<f64>,
    /// Force (N).
    pub force_n: Vec<f64>,
    /// CN (dimensionless).
    pub cn: Vec<f64>,
    /// A (N/s; Ding 2007: the scale).
    pub a_n_per_s: Vec<f64>,
    /// τ1 (s).
    pub tau1_s: Vec<f64>,
    /// Km (dimensionless).
    pub km: Vec<f64>,
}

/// The range of the Thelen integrator's largest substep (s).
pub const MAX_SUBSTEP_S: Interval = Interval::closed(1e-6, 0.1);

/// The range of a Ding run's duration (s): up to a day.
pub const DING_DURATION_S: Interval = Interval::above(0.0, 86_400.0);

/// The range of a Ding run's output interval (s).
pub const DING_DT_S: Interval = Interval::closed(1e-6, 1.0);

/// The output times of a Ding run, `0, dt, 2·dt, …` up to `duration_s` (s): both in
/// their ranges ([`DING_DURATION_S`], [`DING_DT_S`]), `dt_s` at most the duration, and
/// at most [`crate::bounds::MAX_SAMPLES`] times, checked before anything is allocated.
pub fn ding_grid(duration_s: f64, dt_s: f64) -> Result<Vec<f64>> {
    let m = |e: Error| Error::Muscle(e.to_string().replace("simulation: ", ""));
    DING_DURATION_S
        .check("duration_s", "s", duration_s)
        .map_err(m)?;
    DING_DT_S.check("dt_s", "s", dt_s).map_err(m)?;
    if dt_s > duration_s {
        return Err(Error::Muscle(format!(
            "dt_s = {dt_s} s is longer than duration_s = {duration_s} s"
        )));
    }
    let n = crate::bounds::grid_len(
        "duration_s",
        duration_s,
        "dt_s",
        dt_s,
        crate::bounds::MAX_SAMPLES,
    )
    .map_err(m)?;
    Ok((0..n).map(|k| k as f64 * dt_s).collect())
}

/// Simulates a Ding-family model (cocofest's constants) under pulses at `pulse_times_s`
/// (s, non-decreasing, ≥ 0) and returns the states at `t_eval_s` (s, non-decreasing).
/// Ding 2007 needs `pulse_widths_us` (µs, one per pulse), Hmed 2018 `intensities_ma`
/// (mA, one per pulse); the other models ignore them.
pub fn ding_force(
    model: DingModel,
    fatigue: bool,
    pulse_times_s: &[f64],
    t_eval_s: &[f64],
    pulse_widths_us: Option<&[f64]>,
    intensities_ma: Option<&[f64]>,
) -> Result<DingRun> {
    let np = pulse_times_s.len();
    let per_pulse = |name: &str, v: Option<&[f64]>, needed: bool| -> Result<Vec<f64>> {
        match v {
            Some(v) if v.len() != np => Err(Error::Muscle(format!(
                "{name} has {} values, there are {np} pulses",
                v.len()
            ))),
            Some(v) => Ok(v.to_vec()),
            None if needed => Err(Error::Muscle(format!(
                "{} needs {name} (one per pulse)",
                match model {
                    DingModel::Ding2007 => "ding2007",
                    _ => "hmed2018",
                }
            ))),
            None => Ok(vec![0.0; np]),
        }
    };
    let pw = per_pulse(
        "pulse widths (µs)",
        pulse_widths_us,
        model == DingModel::Ding2007,
    )?;
    let ma = per_pulse(
        "intensities (mA)",
        intensities_ma,
        model == DingModel::Hmed2018,
    )?;
    let check_sorted = |name: &str, v: &[f64]| -> Result<()> {
        if let Some(k) = v.iter().position(|x| !(x.is_finite() && *x >= 0.0)) {
            return Err(Error::Muscle(format!(
                "{name}[{k}] = {} is not a finite time ≥ 0 s",
                v[k]
            )));
        }
        if let Some(k) = v.windows(2).position(|w| w[1] < w[0]) {
            return Err(Error::Muscle(format!(
                "{name}[{}] = {} s is before {name}[{k}] = {} s",
                k + 1,
                v[k + 1],
                v[k]
            )));
        }
        Ok(())
    };
    check_sorted("pulse_times_s", pulse_times_s)?;
    check_sorted("t_eval_s", t_eval_s)?;
    if t_eval_s.len() as u64 > crate::bounds::MAX_SAMPLES {
        return Err(Error::Muscle(format!(
            "t_eval_s has {} times, above the maximum of {}",
            t_eval_s.len(),
            crate::bounds::MAX_SAMPLES
        )));
    }
    if let Some(&end) = t_eval_s.last() {
        if end > DING_DURATION_S.max {
            return Err(Error::Muscle(format!(
                "t_eval_s ends at {end} s, beyond the longest run of {} s",
                DING_DURATION_S.max
            )));
        }
    }
    let params = DingParams::of(model).with_fatigue(fatigue);
    let err = |e: myostim_core::ding::DingError| Error::Muscle(e.to_string());
    let mut sim = DingSimulator::new(&params).map_err(err)?;
    let mut run = DingRun {
        t_s: t_eval_s.to_vec(),
        force_n: Vec::with_capacity(t_eval_s.len()),
        cn: Vec::with_capacity(t_eval_s.len()),
        a_n_per_s: Vec::with_capacity(t_eval_s.len()),
        tau1_s: Vec::with_capacity(t_eval_s.len()),
        km: Vec::with_capacity(t_eval_s.len()),
    };
    let mut next = 0usize;
    for &t in t_eval_s {
        // A pulse at exactly an evaluation time acts before it is evaluated.
        while next < np && pulse_times_s[next] <= t {
            let pulse_width = PulseWidth::new(pw[next]).map_err(|e| {
                Error::Muscle(format!("pulse {next}: pulse width {} µs: {e}", pw[next]))
            })?;
            let intensity = Current::new(ma[next]).map_err(|e| {
                Error::Muscle(format!("pulse {next}: intensity {} mA: {e}", ma[next]))
            })?;
            sim.pulse(DingPulse {
                t: pulse_times_s[next],
                pulse_width,
                intensity,
            })
            .map_err(err)?;
            next += 1;
        }
        sim.advance_to(t).map_err(err)?;
        let s = sim.state();
        run.force_n.push(s.force);
        run.cn.push(s.cn);
        run.a_n_per_s.push(s.a);
        run.tau1_s.push(s.tau1);
        run.km.push(s.km);
    }
    Ok(run)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn overrides_and_their_errors() {
        let p = thelen_params(1000.0, 0.1, 0.2, 0.0, &[("flen".into(), 1.8)]).unwrap();
        assert_eq!(p.flen, 1.8);
        let e = thelen_params(1000.0, 0.1, 0.2, 0.0, &[("fln".into(), 1.8)]).unwrap_err();
        assert!(e
            .to_string()
            .contains("unknown Thelen 2003 parameter 'fln'"));
        let e = thelen_params(-1.0, 0.1, 0.2, 0.0, &[]).unwrap_err();
        assert!(e.to_string().contains("max_isometric_force_N"), "{e}");
    }

    #[test]
    fn differentiation_exact_on_quadratics() {
        let t = [0.0, 0.1, 0.25, 0.3, 0.5];
        let y: Vec<f64> = t.iter().map(|x| 1.0 + 2.0 * x + 3.0 * x * x).collect();
        for (d, x) in differentiate(&t, &y).iter().zip(t) {
            assert!((d - (2.0 + 6.0 * x)).abs() < 1e-12);
        }
    }

    #[test]
    fn ding_requires_per_pulse_values() {
        let e = ding_force(DingModel::Ding2007, false, &[0.0], &[0.1], None, None).unwrap_err();
        assert!(e.to_string().contains("ding2007 needs pulse widths"), "{e}");
        let e =
            ding_force(DingModel::Ding2003, false, &[0.1, 0.0], &[0.1], None, None).unwrap_err();
        assert!(
            e.to_string().contains("pulse_times_s[1] = 0 s is before"),
            "{e}"
        );
        let r = ding_force(DingModel::Ding2003, false, &[0.0], &[0.0, 0.05], None, None).unwrap();
        assert!(r.force_n[1] > 0.0);
    }
}
