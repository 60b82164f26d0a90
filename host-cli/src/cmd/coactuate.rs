//! `myostim coactuate`.

use anyhow::{Context, Result};
use myostim_core::activation::Hammerstein;
use myostim_core::fatigue::{ExponentialFatigue, RienerFatigue};
use myostim_core::inversion::Modulation;
use myostim_host::coactuation::fatigue::{solve_fatigue, FatigueModel, FatigueOptions};
use myostim_host::coactuation::fes::{fes_profiles, FesOptions};
use myostim_host::coactuation::output::{
    cycle_summary, fatigue_summary, write_cycle, write_fatigue, FILES,
};
use myostim_host::coactuation::{capacity, solve_cycle, CoactOptions, Cost, Dataset, ForceModel};
use myostim_host::io::Outputs;

use myostim_host::record::{record_coactuation, CoactuationSeries, Recorder};

use crate::cli::{CoactuateArgs, CostKind, FatigueKind, ForceModelKind};

pub fn run(args: &CoactuateArgs, quiet: bool) -> Result<()> {
    crate::cmd::check_paths(
        &[
            ("--data", Some(&args.data)),
            ("--muscles", args.muscles.as_deref()),
            ("--kinematics", args.kinematics.as_deref()),
            ("--sto", args.sto.as_deref()),
        ],
        &[
            ("--out", Some(&args.out)),
            ("--record", args.record.as_deref()),
        ],
        args.json,
    )?;
    let quiet = quiet || crate::cmd::to_stdout(&[args.record.as_deref()]);
    // The directory is filled as a temporary sibling and renamed whole at the end; every
    // output is put in place only if the run succeeds (and, with --fail-on-infeasible,
    // solves every frame).
    let mut outputs = Outputs::new();
    let out_dir = outputs.dir(&args.out, &FILES)?;
    let data = match &args.sto {
        Some(dir) => {
            let muscles = args
                .muscles
                .clone()
                .unwrap_or_else(|| args.data.join("muscles.csv"));
            Dataset::load_sto_dir(dir, &muscles)
                .with_context(|| format!("OpenSim files in {}", dir.display()))?
        }
        None => Dataset::load_csv_dir(
            &args.data,
            args.muscles.as_deref(),
            args.kinematics.as_deref(),
        )
        .with_context(|| format!("dataset {}", args.data.display()))?,
    };
    let opts = CoactOptions {
        cost: match args.cost {
            CostKind::Cf1 => Cost::Cf1,
            CostKind::Cf2 => Cost::Cf2,
            CostKind::Cf3 => Cost::Cf3,
            CostKind::Cf4 => Cost::Cf4,
        },
        delta: args.delta,
        orthosis_max_nm: args.orthosis_max.clone(),
        assist: !args.no_assist,
        force_model: match args.force_model {
            ForceModelKind::Scaled => ForceModel::Scaled,
            ForceModelKind::Strict => ForceModel::Strict,
        },
    };
    opts.validate(data.joints.len())?;
    let mut model = Hammerstein::default();
    model.recruitment.threshold = args.threshold;
    model.recruitment.saturation = args.saturation;
    let modulation = match (args.frequency_hz, args.intensity) {
        (_, Some(i)) => Modulation::Frequency {
            intensity: i,
            max_frequency_hz: args.max_frequency_hz,
        },
        (f, None) => Modulation::Intensity {
            frequency_hz: f.unwrap_or(30.0),
        },
    };
    let fes_opts = FesOptions {
        model,
        recruitment: Vec::new(),
        modulation,
        smoothing_half_width: 0,
    };
    model
        .validate()
        .map_err(|e| anyhow::anyhow!("FES recruitment: {e}"))?;
    let cap = capacity(&data);
    let (summary, unsolved, frames) = match args.fatigue {
        None => {
            let r = solve_cycle(&data, &cap, &opts)?;
            let fes = fes_profiles(&r.muscles, &r.t_s, &r.activation, &fes_opts)?;
            let recording = match &args.record {
                Some(path) => Some((
                    path,
                    recording(&CoactuationSeries {
                        joints: &r.joints,
                        muscles: &r.muscles,
                        t_s: &r.t_s,
                        status: &r.status,
                        moment_nm: &r.moment_nm,
                        orthosis_nm: &r.orthosis_nm,
                        muscle_torque_nm: &r.muscle_torque_nm,
                        activation: &r.activation,
                        force_n: &r.force_n,
                        psi: None,
                        fes: Some(&fes),
                    })
                    .map_err(|e| e.with_origin(path))?,
                )),
                None => None,
            };
            write_cycle(&out_dir, &r, &opts, Some(&fes))?;
            if let Some((path, bytes)) = recording {
                outputs.file(path, |w| w.write_all(&bytes))?;
            }
            (
                cycle_summary(&r, &opts, Some(&fes)),
                r.unsolved(),
                r.t_s.len(),
            )
        }
        Some(kind) => {
            let model = match kind {
                FatigueKind::Exponential => {
                    FatigueModel::Exponential(ExponentialFatigue::default())
                }
                FatigueKind::Riener => FatigueModel::Riener(RienerFatigue::default()),
            };
            let run = solve_fatigue(
                &data,
                &cap,
                &opts,
                &FatigueOptions {
                    model,
                    duration_s: args.duration,
                },
            )?;
            let fes = fes_profiles(&run.muscles, &run.t_s, &run.activation, &fes_opts)?;
            let recording = match &args.record {
                Some(path) => {
                    // The net moments of each global frame: its cycle's frame.
                    let per = run.frames_per_cycle.max(1);
                    let moment: Vec<Vec<f64>> = data
                        .gait
                        .moment_nm
                        .iter()
                        .map(|m| (0..run.t_s.len()).map(|k| m[k % per]).collect())
                        .collect();
                    Some((
                        path,
                        recording(&CoactuationSeries {
                            joints: &run.joints,
                            muscles: &run.muscles,
                            t_s: &run.t_s,
                            status: &run.status,
                            moment_nm: &moment,
                            orthosis_nm: &run.orthosis_nm,
                            muscle_torque_nm: &run.muscle_torque_nm,
                            activation: &run.activation,
                            force_n: &run.force_n,
                            psi: Some(&run.psi),
                            fes: Some(&fes),
                        })
                        .map_err(|e| e.with_origin(path))?,
                    ))
                }
                None => None,
            };
            write_fatigue(&out_dir, &run, &opts, Some(&fes))?;
            if let Some((path, bytes)) = recording {
                outputs.file(path, |w| w.write_all(&bytes))?;
            }
            let unsolved: Vec<usize> = (0..run.status.len())
                .filter(|&g| !run.status[g].is_solved())
                .collect();
            (fatigue_summary(&run, &opts), unsolved, run.status.len())
        }
    };
    if !unsolved.is_empty() {
        let shown: Vec<String> = unsolved.iter().take(20).map(|i| i.to_string()).collect();
        eprintln!(
            "warning: {} frame(s) have no solution (nothing within the bounds meets the torque equality): {}{}",
            unsolved.len(),
            shown.join(", "),
            if unsolved.len() > 20 { ", …" } else { "" }
        );
        if args.fail_on_infeasible {
            // `outputs` is dropped uncommitted: its temporaries go, nothing is written.
            anyhow::bail!(
                "{} frame(s) have no solution (--fail-on-infeasible); nothing was written",
                unsolved.len()
            );
        }
    }
    outputs.commit()?;
    if args.json {
        println!("{summary}");
    } else if !quiet {
        println!(
            "{} frames, {} solved; cost {}, delta {}; wrote {}",
            frames,
            frames - unsolved.len(),
            opts.cost.name(),
            opts.delta,
            args.out.display()
        );
    }
    Ok(())
}

/// The recording of a co-actuation run, in memory (so that a failure leaves no file).
fn recording(series: &CoactuationSeries<'_>) -> myostim_host::Result<Vec<u8>> {
    let mut rec = Recorder::new("coactuate")?;
    record_coactuation(&mut rec, series)?;
    rec.finish_bytes()
}
