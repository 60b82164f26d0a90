//! Co-actuation outputs: CSV tables (one row per frame, unit-carrying column names;
//! a frame without a solution has `status` ≠ 0 and empty value fields, never a made-up
//! number) and a summary JSON. Every file is written atomically
//! ([`crate::io::write_atomic`]).
//!
//! Files of a cycle run ([`write_cycle`]): `activations.csv`, `forces.csv`,
//! `orthosis.csv`, `fes.csv`, `max_force.csv`, `summary.json`. Of a fatigue run
//! ([`write_fatigue`]): `fatigue_cycles.csv`, `fatigue_activations.csv`,
//! `fatigue_psi.csv`, `fatigue_orthosis.csv`, `fatigue_fes.csv`, `fatigue_summary.json`.
//! Beside them, OpenSim `.sto` tables of the activations and FES profiles
//! ([`write_sto`]): `activations.sto`, `fes.sto` (`fatigue_activations.sto`,
//! `fatigue_fes.sto`), a `time` column (s) and one column per muscle named as the
//! muscle (activation 0–1, NaN at unsolved frames; stimulus in the unit the header's
//! `stimulus_unit` gives, mA or Hz), as OpenSim's controls and states files have them.

use std::io::Write;
use std::path::Path;

use serde_json::json;

use super::fatigue::FatigueRun;
use super::fes::FesProfiles;
use super::{CoactOptions, CycleResult, FrameStatus};
use crate::io::write_atomic;
use crate::Result;

/// Every file a co-actuation output directory can hold (one cycle and fatigue runs): an
/// existing directory holding nothing else may be replaced by a new run's
/// ([`crate::io::Outputs::dir`]).
pub const FILES: [&str; 16] = [
    "activations.csv",
    "forces.csv",
    "orthosis.csv",
    "max_force.csv",
    "fes.csv",
    "summary.json",
    "activations.sto",
    "fes.sto",
    "fatigue_cycles.csv",
    "fatigue_activations.csv",
    "fatigue_psi.csv",
    "fatigue_orthosis.csv",
    "fatigue_fes.csv",
    "fatigue_summary.json",
    "fatigue_activations.sto",
    "fatigue_fes.sto",
];

/// Writes columns as CSV; NaN is written as an empty field (no value).
pub fn write_table(w: &mut dyn Write, names: &[String], cols: &[&[f64]]) -> std::io::Result<()> {
    writeln!(w, "{}", names.join(","))?;
    let n = cols.iter().map(|c| c.len()).min().unwrap_or(0);
    let mut line = String::new();
    for i in 0..n {
        line.clear();
        for (j, c) in cols.iter().enumerate() {
            if j > 0 {
                line.push(',');
            }
            let v = c[i];
            if v.is_finite() {
                line.push_str(&format!("{v:?}"));
            }
        }
        writeln!(w, "{line}")?;
    }
    Ok(())
}

fn status_codes(s: &[FrameStatus]) -> Vec<f64> {
    s.iter().map(|x| x.code()).collect()
}

/// Writes `name` in `dir` with leading columns `lead` then per-item columns.
fn write_matrix(
    dir: &Path,
    name: &str,
    lead: &[(&str, &[f64])],
    items: &[String],
    suffix: &str,
    data: &[Vec<f64>],
) -> Result<()> {
    let mut names: Vec<String> = lead.iter().map(|(n, _)| n.to_string()).collect();
    names.extend(items.iter().map(|m| format!("{m}{suffix}")));
    let mut cols: Vec<&[f64]> = lead.iter().map(|(_, c)| *c).collect();
    cols.extend(data.iter().map(|c| c.as_slice()));
    write_atomic(&dir.join(name), |w| write_table(w, &names, &cols))
}

fn finite_max(v: impl Iterator<Item = f64>) -> Option<f64> {
    v.filter(|x| x.is_finite())
        .fold(None, |m, x| Some(m.map_or(x, |m: f64| m.max(x))))
}

/// The summary of a cycle run as JSON.
pub fn cycle_summary(
    r: &CycleResult,
    opts: &CoactOptions,
    fes: Option<&FesProfiles>,
) -> serde_json::Value {
    let n = r.t_s.len();
    let solved = r.status.iter().filter(|s| s.is_solved()).count();
    let per_joint: Vec<_> = r
        .joints
        .iter()
        .enumerate()
        .map(|(k, j)| {
            let o: f64 = r.orthosis_nm[k]
                .iter()
                .filter(|x| x.is_finite())
                .map(|x| x.abs())
                .sum();
            let m: f64 = r.muscle_torque_nm[k]
                .iter()
                .filter(|x| x.is_finite())
                .map(|x| x.abs())
                .sum();
            json!({
                "joint": j,
                "orthosis_max_Nm": opts.orthosis_max_nm[k],
                "orthosis_peak_abs_Nm": finite_max(r.orthosis_nm[k].iter().map(|x| x.abs())),
                "orthosis_share": if o + m > 0.0 { Some(o / (o + m)) } else { None },
            })
        })
        .collect();
    let per_muscle: Vec<_> = r
        .muscles
        .iter()
        .enumerate()
        .map(|(j, m)| {
            let mut v = json!({
                "muscle": m,
                "peak_activation": finite_max(r.activation[j].iter().copied()),
                "peak_force_N": finite_max(r.force_n[j].iter().copied()),
                "peak_max_force_N": finite_max(r.max_force_n[j].iter().copied()),
            });
            if let Some(f) = fes {
                let s = f.summary[j];
                v["fes_peak"] = json!(finite_max(f.stimulus[j].iter().copied()));
                v["fes_below_zero"] = json!(s.below_zero);
                v["fes_above_saturation"] = json!(s.above_saturation);
            }
            v
        })
        .collect();
    json!({
        "cost": opts.cost.name(),
        "delta": opts.delta,
        "assist": opts.assist,
        "force_model": match opts.force_model { super::ForceModel::Scaled => "scaled", super::ForceModel::Strict => "strict" },
        "frames": n,
        "solved": solved,
        "infeasible_frames": r.infeasible(),
        "unsolved_frames": r.unsolved(),
        "max_equality_residual_Nm": r.max_equality_residual_nm,
        "max_effort_peak": finite_max(r.max_effort.iter().copied()),
        "iterations": r.iterations,
        "fes_unit": fes.map(|f| f.unit),
        "fes_filled_frames": fes.map(|f| f.filled_frames.clone()),
        "joints": per_joint,
        "muscles": per_muscle,
    })
}

/// Writes a cycle run's tables and `summary.json` into `dir` (which must exist).
pub fn write_cycle(
    dir: &Path,
    r: &CycleResult,
    opts: &CoactOptions,
    fes: Option<&FesProfiles>,
) -> Result<()> {
    let status = status_codes(&r.status);
    let lead = [
        ("t_s", r.t_s.as_slice()),
        ("pct", r.pct.as_slice()),
        ("status", &status),
    ];
    write_matrix(dir, "activations.csv", &lead, &r.muscles, "", &r.activation)?;
    write_matrix(dir, "forces.csv", &lead, &r.muscles, "_N", &r.force_n)?;
    write_matrix(
        dir,
        "max_force.csv",
        &lead[..2],
        &r.muscles,
        "_N",
        &r.max_force_n,
    )?;
    let mut names: Vec<String> = lead.iter().map(|(n, _)| n.to_string()).collect();
    let mut cols: Vec<&[f64]> = lead.iter().map(|(_, c)| *c).collect();
    for (k, j) in r.joints.iter().enumerate() {
        names.push(format!("{j}_moment_Nm"));
        cols.push(&r.moment_nm[k]);
        names.push(format!("{j}_orthosis_Nm"));
        cols.push(&r.orthosis_nm[k]);
        names.push(format!("{j}_muscle_Nm"));
        cols.push(&r.muscle_torque_nm[k]);
    }
    names.push("max_effort".into());
    cols.push(&r.max_effort);
    write_atomic(&dir.join("orthosis.csv"), |w| write_table(w, &names, &cols))?;
    if let Some(f) = fes {
        write_fes(dir, "fes.csv", f)?;
    }
    write_sto(dir, "", &r.muscles, &r.t_s, &r.activation, fes)?;
    let s = cycle_summary(r, opts, fes);
    write_atomic(&dir.join("summary.json"), |w| {
        serde_json::to_writer_pretty(&mut *w, &s)?;
        writeln!(w)
    })
}

fn write_fes(dir: &Path, name: &str, f: &FesProfiles) -> Result<()> {
    let mut names = vec!["t_s".to_string()];
    let mut cols: Vec<&[f64]> = vec![&f.t_s];
    for (j, m) in f.muscles.iter().enumerate() {
        names.push(format!("{m}_{}", f.unit));
        cols.push(&f.stimulus[j]);
    }
    for (j, m) in f.muscles.iter().enumerate() {
        names.push(format!("{m}_reach"));
        cols.push(&f.reach[j]);
    }
    write_atomic(&dir.join(name), |w| write_table(w, &names, &cols))
}

/// Writes `<prefix>activations.sto` and, with FES profiles, `<prefix>fes.sto` in `dir`.
pub fn write_sto(
    dir: &Path,
    prefix: &str,
    muscles: &[String],
    t_s: &[f64],
    activation: &[Vec<f64>],
    fes: Option<&FesProfiles>,
) -> Result<()> {
    use crate::opensim::StoTable;
    let table = |title: &str, cols: &[Vec<f64>]| -> Result<StoTable> {
        let mut labels = vec!["time".to_string()];
        labels.extend(muscles.iter().cloned());
        let mut c = vec![t_s.to_vec()];
        c.extend(cols.iter().cloned());
        StoTable::new(Some(title.into()), false, labels, c)
    };
    table("activations", activation)?.save(&dir.join(format!("{prefix}activations.sto")))?;
    if let Some(f) = fes {
        let mut t = table("fes", &f.stimulus)?;
        t.metadata.push(("stimulus_unit".into(), f.unit.into()));
        t.save(&dir.join(format!("{prefix}fes.sto")))?;
    }
    Ok(())
}

/// The summary of a fatigue run as JSON.
pub fn fatigue_summary(run: &FatigueRun, opts: &CoactOptions) -> serde_json::Value {
    let s = run.summary();
    let unsolved: Vec<usize> = (0..run.status.len())
        .filter(|&g| !run.status[g].is_solved())
        .collect();
    let last = run.cycles - 1;
    json!({
        "model": run.model,
        "cost": opts.cost.name(),
        "delta": opts.delta,
        "cycles": run.cycles,
        "period_s": run.period_s,
        "duration_s": run.cycles as f64 * run.period_s,
        "frames": run.status.len(),
        "unsolved_frames": unsolved.len(),
        "first_unsolved_t_s": unsolved.first().map(|&g| run.t_s[g]),
        "max_equality_residual_Nm": run.max_equality_residual_nm,
        "mean_activation_first_cycle": s.mean_activation[0],
        "mean_activation_last_cycle": s.mean_activation[last],
        "mean_psi_first_cycle": s.mean_psi[0],
        "mean_psi_last_cycle": s.mean_psi[last],
        "orthosis_share_first_cycle": run.joints.iter().enumerate().map(|(k, j)| json!({"joint": j, "share": s.orthosis_share[k][0]})).collect::<Vec<_>>(),
        "orthosis_share_last_cycle": run.joints.iter().enumerate().map(|(k, j)| json!({"joint": j, "share": s.orthosis_share[k][last]})).collect::<Vec<_>>(),
    })
}

/// Writes a fatigue run's tables and `fatigue_summary.json` into `dir`.
pub fn write_fatigue(
    dir: &Path,
    run: &FatigueRun,
    opts: &CoactOptions,
    fes: Option<&FesProfiles>,
) -> Result<()> {
    let s = run.summary();
    let unsolved: Vec<f64> = s.unsolved.iter().map(|&u| u as f64).collect();
    let mut names = vec![
        "start_s".to_string(),
        "mean_activation".into(),
        "mean_psi".into(),
        "unsolved_frames".into(),
    ];
    let mut cols: Vec<&[f64]> = vec![&s.start_s, &s.mean_activation, &s.mean_psi, &unsolved];
    for (k, j) in run.joints.iter().enumerate() {
        names.push(format!("{j}_orthosis_share"));
        cols.push(&s.orthosis_share[k]);
    }
    write_atomic(&dir.join("fatigue_cycles.csv"), |w| {
        write_table(w, &names, &cols)
    })?;
    let status = status_codes(&run.status);
    let lead = [("t_s", run.t_s.as_slice()), ("status", &status)];
    write_matrix(
        dir,
        "fatigue_activations.csv",
        &lead,
        &run.muscles,
        "",
        &run.activation,
    )?;
    write_matrix(
        dir,
        "fatigue_psi.csv",
        &lead[..1],
        &run.muscles,
        "",
        &run.psi,
    )?;
    let mut names: Vec<String> = lead.iter().map(|(n, _)| n.to_string()).collect();
    let mut cols: Vec<&[f64]> = lead.iter().map(|(_, c)| *c).collect();
    for (k, j) in run.joints.iter().enumerate() {
        names.push(format!("{j}_orthosis_Nm"));
        cols.push(&run.orthosis_nm[k]);
        names.push(format!("{j}_muscle_Nm"));
        cols.push(&run.muscle_torque_nm[k]);
    }
    write_atomic(&dir.join("fatigue_orthosis.csv"), |w| {
        write_table(w, &names, &cols)
    })?;
    if let Some(f) = fes {
        write_fes(dir, "fatigue_fes.csv", f)?;
    }
    write_sto(
        dir,
        "fatigue_",
        &run.muscles,
        &run.t_s,
        &run.activation,
        fes,
    )?;
    let js = fatigue_summary(run, opts);
    write_atomic(&dir.join("fatigue_summary.json"), |w| {
        serde_json::to_writer_pretty(&mut *w, &js)?;
        writeln!(w)
    })
}
