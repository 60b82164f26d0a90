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

use serde::{Deserialize, Serialize};

use super::fatigue::FatigueRun;
use super::fes::FesProfiles;
use super::{CoactOptions, CycleResult, FrameStatus};
use crate::io::write_atomic;
use crate::{Error, Result};

/// `activations.csv` of a cycle run: `t_s`, `pct`, `status`, one column per muscle (0–1).
pub const ACTIVATIONS_CSV: &str = "activations.csv";
/// `forces.csv`: `t_s`, `pct`, `status`, `<muscle>_N`.
pub const FORCES_CSV: &str = "forces.csv";
/// `max_force.csv`: `t_s`, `pct`, `<muscle>_N` (step 1's f*).
pub const MAX_FORCE_CSV: &str = "max_force.csv";
/// `orthosis.csv`: `t_s`, `pct`, `status`, per joint `<joint>_moment_Nm`,
/// `<joint>_orthosis_Nm`, `<joint>_muscle_Nm`, then `max_effort`.
pub const ORTHOSIS_CSV: &str = "orthosis.csv";
/// `fes.csv`: `t_s`, `<muscle>_<unit>` (mA or Hz), `<muscle>_reach`.
pub const FES_CSV: &str = "fes.csv";
/// The summary of a cycle run ([`CycleSummary`]).
pub const CYCLE_SUMMARY: &str = "summary.json";
/// `fatigue_cycles.csv`: `start_s`, `mean_activation`, `mean_psi`, `unsolved_frames`,
/// `<joint>_orthosis_share` per cycle.
pub const FATIGUE_CYCLES_CSV: &str = "fatigue_cycles.csv";
/// `fatigue_activations.csv`: `t_s`, `status`, one column per muscle.
pub const FATIGUE_ACTIVATIONS_CSV: &str = "fatigue_activations.csv";
/// `fatigue_psi.csv`: `t_s`, one column per muscle (ψ, 0–1).
pub const FATIGUE_PSI_CSV: &str = "fatigue_psi.csv";
/// `fatigue_orthosis.csv`: `t_s`, `status`, per joint `<joint>_orthosis_Nm`,
/// `<joint>_muscle_Nm`.
pub const FATIGUE_ORTHOSIS_CSV: &str = "fatigue_orthosis.csv";
/// `fatigue_fes.csv`: as [`FES_CSV`] over the whole run.
pub const FATIGUE_FES_CSV: &str = "fatigue_fes.csv";
/// The summary of a fatigue run ([`FatigueSummary`]).
pub const FATIGUE_SUMMARY: &str = "fatigue_summary.json";

/// One joint in [`CycleSummary`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct JointSummary {
    /// The joint's name.
    pub joint: String,
    /// To,max (N·m).
    #[serde(rename = "orthosis_max_Nm")]
    pub orthosis_max_nm: f64,
    /// The largest |To| over solved frames (N·m).
    #[serde(rename = "orthosis_peak_abs_Nm")]
    pub orthosis_peak_abs_nm: Option<f64>,
    /// Σ|To| / (Σ|To| + Σ|muscle torque|) over solved frames (0–1).
    pub orthosis_share: Option<f64>,
}

/// One muscle's FES figures in [`MuscleSummary`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MuscleFesSummary {
    /// The largest stimulus (mA or Hz).
    pub fes_peak: Option<f64>,
    /// Frames below zero excitation (clamped).
    pub fes_below_zero: usize,
    /// Frames above saturation (clamped).
    pub fes_above_saturation: usize,
    /// Samples whose stimulus was lowered to the ceiling (`fes_ceiling`).
    pub fes_limited: Option<usize>,
}

/// One muscle in [`CycleSummary`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MuscleSummary {
    /// The muscle's name.
    pub muscle: String,
    /// Its largest activation (0–1).
    pub peak_activation: Option<f64>,
    /// Its largest force (N).
    #[serde(rename = "peak_force_N")]
    pub peak_force_n: Option<f64>,
    /// Its largest f* (N).
    #[serde(rename = "peak_max_force_N")]
    pub peak_max_force_n: Option<f64>,
    /// With FES profiles.
    #[serde(flatten)]
    pub fes: Option<MuscleFesSummary>,
}

/// `summary.json` of a cycle run: written by [`write_cycle`], read by
/// [`CycleSummary::read`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CycleSummary {
    /// The cost's name (`cf1`, …).
    pub cost: String,
    /// δ (0–1).
    pub delta: f64,
    /// Orthosis torques of the sign of the net moments.
    pub assist: bool,
    /// `scaled` or `strict`.
    pub force_model: String,
    /// Frames.
    pub frames: usize,
    /// Frames solved.
    pub solved: usize,
    /// Frames certified infeasible.
    pub infeasible_frames: Vec<usize>,
    /// Frames without a solution.
    pub unsolved_frames: Vec<usize>,
    /// The largest torque-equality residual (N·m).
    #[serde(rename = "max_equality_residual_Nm", with = "crate::serde_nan")]
    pub max_equality_residual_nm: f64,
    /// CF4's largest normalised effort (dimensionless).
    pub max_effort_peak: Option<f64>,
    /// Solver iterations summed over frames.
    pub iterations: u64,
    /// `mA` or `Hz`, with FES profiles.
    pub fes_unit: Option<String>,
    /// The ceiling every stimulus is held to (mA or Hz), with FES profiles.
    pub fes_ceiling: Option<f64>,
    /// Frames the FES inversion filled by interpolation.
    pub fes_filled_frames: Option<Vec<usize>>,
    /// Per joint.
    pub joints: Vec<JointSummary>,
    /// Per muscle.
    pub muscles: Vec<MuscleSummary>,
}

/// A joint's orthosis share in [`FatigueSummary`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct JointShare {
    /// The joint's name.
    pub joint: String,
    /// The orthosis share of the cycle (0–1; NaN without a solved frame).
    #[serde(with = "crate::serde_nan")]
    pub share: f64,
}

/// `fatigue_summary.json` of a fatigue run: written by [`write_fatigue`], read by
/// [`FatigueSummary::read`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FatigueSummary {
    /// The fatigue law (`exponential`, `riener`).
    pub model: String,
    /// The cost's name.
    pub cost: String,
    /// δ (0–1).
    pub delta: f64,
    /// Cycles run.
    pub cycles: usize,
    /// One cycle's period (s).
    pub period_s: f64,
    /// cycles × period (s).
    pub duration_s: f64,
    /// Frames over all cycles.
    pub frames: usize,
    /// Frames without a solution.
    pub unsolved_frames: usize,
    /// The first of them (s).
    pub first_unsolved_t_s: Option<f64>,
    /// The largest torque-equality residual (N·m).
    #[serde(rename = "max_equality_residual_Nm", with = "crate::serde_nan")]
    pub max_equality_residual_nm: f64,
    /// Mean activation over the first cycle (0–1).
    #[serde(with = "crate::serde_nan")]
    pub mean_activation_first_cycle: f64,
    /// Mean activation over the last cycle (0–1).
    #[serde(with = "crate::serde_nan")]
    pub mean_activation_last_cycle: f64,
    /// Mean ψ over the first cycle (0–1).
    #[serde(with = "crate::serde_nan")]
    pub mean_psi_first_cycle: f64,
    /// Mean ψ over the last cycle (0–1).
    #[serde(with = "crate::serde_nan")]
    pub mean_psi_last_cycle: f64,
    /// Per joint, the first cycle's orthosis share.
    pub orthosis_share_first_cycle: Vec<JointShare>,
    /// Per joint, the last cycle's orthosis share.
    pub orthosis_share_last_cycle: Vec<JointShare>,
}

/// Reads the JSON file `path` as `T`; an error names the file.
fn read_summary<T: serde::de::DeserializeOwned>(path: &Path) -> Result<T> {
    let text = crate::io::read_text(path)?;
    serde_json::from_str(&text).map_err(|e| Error::Table {
        origin: Some(path.display().to_string()),
        message: format!("not a co-actuation summary: {e}"),
    })
}

/// Writes `v` as pretty JSON and a newline into `path`, atomically.
fn write_summary<T: Serialize>(path: &Path, v: &T) -> Result<()> {
    write_atomic(path, |w| {
        serde_json::to_writer_pretty(&mut *w, v)?;
        writeln!(w)
    })
}

impl CycleSummary {
    /// Reads `summary.json` of the directory `dir`.
    pub fn read(dir: &Path) -> Result<Self> {
        read_summary(&dir.join(CYCLE_SUMMARY))
    }
}

impl FatigueSummary {
    /// Reads `fatigue_summary.json` of the directory `dir`.
    pub fn read(dir: &Path) -> Result<Self> {
        read_summary(&dir.join(FATIGUE_SUMMARY))
    }
}

/// Every file a co-actuation output directory can hold (one cycle and fatigue runs): an
/// existing directory holding nothing else may be replaced by a new run's
/// ([`crate::io::Outputs::dir`]).
pub const FILES: [&str; 16] = [
    ACTIVATIONS_CSV,
    FORCES_CSV,
    ORTHOSIS_CSV,
    MAX_FORCE_CSV,
    FES_CSV,
    CYCLE_SUMMARY,
    "activations.sto",
    "fes.sto",
    FATIGUE_CYCLES_CSV,
    FATIGUE_ACTIVATIONS_CSV,
    FATIGUE_PSI_CSV,
    FATIGUE_ORTHOSIS_CSV,
    FATIGUE_FES_CSV,
    FATIGUE_SUMMARY,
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

/// The summary of a cycle run.
pub fn cycle_summary(
    r: &CycleResult,
    opts: &CoactOptions,
    fes: Option<&FesProfiles>,
) -> CycleSummary {
    let n = r.t_s.len();
    let solved = r.status.iter().filter(|s| s.is_solved()).count();
    let joints = r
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
            JointSummary {
                joint: j.clone(),
                orthosis_max_nm: opts.orthosis_max_nm[k],
                orthosis_peak_abs_nm: finite_max(r.orthosis_nm[k].iter().map(|x| x.abs())),
                orthosis_share: if o + m > 0.0 { Some(o / (o + m)) } else { None },
            }
        })
        .collect();
    let muscles = r
        .muscles
        .iter()
        .enumerate()
        .map(|(j, m)| MuscleSummary {
            muscle: m.clone(),
            peak_activation: finite_max(r.activation[j].iter().copied()),
            peak_force_n: finite_max(r.force_n[j].iter().copied()),
            peak_max_force_n: finite_max(r.max_force_n[j].iter().copied()),
            fes: fes.map(|f| MuscleFesSummary {
                fes_peak: finite_max(f.stimulus[j].iter().copied()),
                fes_below_zero: f.summary[j].below_zero,
                fes_above_saturation: f.summary[j].above_saturation,
                fes_limited: f.limited.get(j).copied(),
            }),
        })
        .collect();
    CycleSummary {
        cost: opts.cost.name().into(),
        delta: opts.delta,
        assist: opts.assist,
        force_model: match opts.force_model {
            super::ForceModel::Scaled => "scaled",
            super::ForceModel::Strict => "strict",
        }
        .into(),
        frames: n,
        solved,
        infeasible_frames: r.infeasible(),
        unsolved_frames: r.unsolved(),
        max_equality_residual_nm: r.max_equality_residual_nm,
        max_effort_peak: finite_max(r.max_effort.iter().copied()),
        iterations: r.iterations,
        fes_unit: fes.map(|f| f.unit.to_string()),
        fes_ceiling: fes.map(|f| f.ceiling),
        fes_filled_frames: fes.map(|f| f.filled_frames.clone()),
        joints,
        muscles,
    }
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
    write_matrix(dir, ACTIVATIONS_CSV, &lead, &r.muscles, "", &r.activation)?;
    write_matrix(dir, FORCES_CSV, &lead, &r.muscles, "_N", &r.force_n)?;
    write_matrix(
        dir,
        MAX_FORCE_CSV,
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
    write_atomic(&dir.join(ORTHOSIS_CSV), |w| write_table(w, &names, &cols))?;
    if let Some(f) = fes {
        write_fes(dir, FES_CSV, f)?;
    }
    write_sto(dir, "", &r.muscles, &r.t_s, &r.activation, fes)?;
    write_summary(&dir.join(CYCLE_SUMMARY), &cycle_summary(r, opts, fes))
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

/// The summary of a fatigue run.
pub fn fatigue_summary(run: &FatigueRun, opts: &CoactOptions) -> FatigueSummary {
    let s = run.summary();
    let unsolved: Vec<usize> = (0..run.status.len())
        .filter(|&g| !run.status[g].is_solved())
        .collect();
    let last = run.cycles - 1;
    let shares = |c: usize| -> Vec<JointShare> {
        run.joints
            .iter()
            .enumerate()
            .map(|(k, j)| JointShare {
                joint: j.clone(),
                share: s.orthosis_share[k][c],
            })
            .collect()
    };
    FatigueSummary {
        model: run.model.into(),
        cost: opts.cost.name().into(),
        delta: opts.delta,
        cycles: run.cycles,
        period_s: run.period_s,
        duration_s: run.cycles as f64 * run.period_s,
        frames: run.status.len(),
        unsolved_frames: unsolved.len(),
        first_unsolved_t_s: unsolved.first().map(|&g| run.t_s[g]),
        max_equality_residual_nm: run.max_equality_residual_nm,
        mean_activation_first_cycle: s.mean_activation[0],
        mean_activation_last_cycle: s.mean_activation[last],
        mean_psi_first_cycle: s.mean_psi[0],
        mean_psi_last_cycle: s.mean_psi[last],
        orthosis_share_first_cycle: shares(0),
        orthosis_share_last_cycle: shares(last),
    }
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
    write_atomic(&dir.join(FATIGUE_CYCLES_CSV), |w| {
        write_table(w, &names, &cols)
    })?;
    let status = status_codes(&run.status);
    let lead = [("t_s", run.t_s.as_slice()), ("status", &status)];
    write_matrix(
        dir,
        FATIGUE_ACTIVATIONS_CSV,
        &lead,
        &run.muscles,
        "",
        &run.activation,
    )?;
    write_matrix(dir, FATIGUE_PSI_CSV, &lead[..1], &run.muscles, "", &run.psi)?;
    let mut names: Vec<String> = lead.iter().map(|(n, _)| n.to_string()).collect();
    let mut cols: Vec<&[f64]> = lead.iter().map(|(_, c)| *c).collect();
    for (k, j) in run.joints.iter().enumerate() {
        names.push(format!("{j}_orthosis_Nm"));
        cols.push(&run.orthosis_nm[k]);
        names.push(format!("{j}_muscle_Nm"));
        cols.push(&run.muscle_torque_nm[k]);
    }
    write_atomic(&dir.join(FATIGUE_ORTHOSIS_CSV), |w| {
        write_table(w, &names, &cols)
    })?;
    if let Some(f) = fes {
        write_fes(dir, FATIGUE_FES_CSV, f)?;
    }
    write_sto(
        dir,
        "fatigue_",
        &run.muscles,
        &run.t_s,
        &run.activation,
        fes,
    )?;
    write_summary(&dir.join(FATIGUE_SUMMARY), &fatigue_summary(run, opts))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The summaries read back to what was written (NaN as NaN), from the files the
    /// writers name.
    #[test]
    fn summaries_read_back() {
        let dir = std::env::temp_dir().join(format!("myostim-summary-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let c = CycleSummary {
            cost: "cf1".into(),
            delta: 0.5,
            assist: true,
            force_model: "scaled".into(),
            frames: 3,
            solved: 2,
            infeasible_frames: vec![1],
            unsolved_frames: vec![1],
            max_equality_residual_nm: 1e-12,
            max_effort_peak: None,
            iterations: 9,
            fes_unit: Some("mA".into()),
            fes_ceiling: Some(130.0),
            fes_filled_frames: Some(vec![1]),
            joints: vec![JointSummary {
                joint: "knee_angle_r".into(),
                orthosis_max_nm: 80.0,
                orthosis_peak_abs_nm: Some(3.5),
                orthosis_share: None,
            }],
            muscles: vec![
                MuscleSummary {
                    muscle: "vas_lat_r".into(),
                    peak_activation: Some(0.5),
                    peak_force_n: Some(100.0),
                    peak_max_force_n: Some(400.0),
                    fes: Some(MuscleFesSummary {
                        fes_peak: Some(40.0),
                        fes_below_zero: 0,
                        fes_above_saturation: 2,
                        fes_limited: Some(0),
                    }),
                },
                MuscleSummary {
                    muscle: "bifemsh_r".into(),
                    peak_activation: None,
                    peak_force_n: None,
                    peak_max_force_n: None,
                    fes: None,
                },
            ],
        };
        write_summary(&dir.join(CYCLE_SUMMARY), &c).unwrap();
        assert_eq!(CycleSummary::read(&dir).unwrap(), c);
        let text = std::fs::read_to_string(dir.join(CYCLE_SUMMARY)).unwrap();
        assert!(text.contains("\"orthosis_max_Nm\": 80.0"), "{text}");
        // The muscle without FES has no FES keys.
        assert_eq!(text.matches("\"fes_peak\"").count(), 1, "{text}");
        let f = FatigueSummary {
            model: "riener".into(),
            cost: "cf1".into(),
            delta: 0.5,
            cycles: 2,
            period_s: 1.25,
            duration_s: 2.5,
            frames: 200,
            unsolved_frames: 0,
            first_unsolved_t_s: None,
            max_equality_residual_nm: f64::NAN,
            mean_activation_first_cycle: 0.1,
            mean_activation_last_cycle: 0.2,
            mean_psi_first_cycle: 1.0,
            mean_psi_last_cycle: 0.9,
            orthosis_share_first_cycle: vec![JointShare {
                joint: "knee_angle_r".into(),
                share: f64::NAN,
            }],
            orthosis_share_last_cycle: vec![JointShare {
                joint: "knee_angle_r".into(),
                share: 0.5,
            }],
        };
        write_summary(&dir.join(FATIGUE_SUMMARY), &f).unwrap();
        let back = FatigueSummary::read(&dir).unwrap();
        assert!(
            back.max_equality_residual_nm.is_nan()
                && back.orthosis_share_first_cycle[0].share.is_nan()
        );
        assert_eq!(back.orthosis_share_last_cycle, f.orthosis_share_last_cycle);
        assert_eq!(back.period_s, 1.25);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
