//! `myostim coactuate`.

use anyhow::{Context, Result};
use myostim_core::activation::Hammerstein;
use myostim_core::fatigue::{ExponentialFatigue, RienerFatigue};
use myostim_core::inversion::Modulation;
use myostim_host::coactuation::fatigue::{solve_fatigue, FatigueModel, FatigueOptions};
use myostim_host::coactuation::fes::{fes_profiles, FesOptions};
use myostim_host::coactuation::output::{
    cycle_summary, fatigue_summary, write_cycle, write_fatigue,
};
use myostim_host::coactuation::{capacity, solve_cycle, CoactOptions, Cost, Dataset, ForceModel};

use myostim_host::record::{record_coactuation, CoactuationSeries, Recorder};

use crate::cli::{CoactuateArgs, CostKind, FatigueKind, ForceModelKind};

pub fn run(args: &CoactuateArgs, quiet: bool) -> Result<()> {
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
        limits: match &args.limits {
            Some(p) => Some(myostim_host::limits::load(Some(p))?),
            None => None,
        },
    };
    model
        .validate()
        .map_err(|e| anyhow::anyhow!("FES recruitment: {e}"))?;
    let cap = capacity(&data);
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create the output directory {}", args.out.display()))?;
    let fes_limited;
    let (summary, unsolved, frames) = match args.fatigue {
        None => {
            let r = solve_cycle(&data, &cap, &opts)?;
            let fes = fes_profiles(&r.muscles, &r.t_s, &r.activation, &fes_opts)?;
            fes_limited = Some(Limited::of(&fes));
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
            write_cycle(&args.out, &r, &opts, Some(&fes))?;
            if let Some((path, bytes)) = recording {
                myostim_host::io::write_atomic(path, |w| w.write_all(&bytes))?;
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
            fes_limited = Some(Limited::of(&fes));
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
            write_fatigue(&args.out, &run, &opts, Some(&fes))?;
            if let Some((path, bytes)) = recording {
                myostim_host::io::write_atomic(path, |w| w.write_all(&bytes))?;
            }
            let unsolved: Vec<usize> = (0..run.status.len())
                .filter(|&g| !run.status[g].is_solved())
                .collect();
            (fatigue_summary(&run, &opts), unsolved, run.status.len())
        }
    };
    if let Some(fes) = &fes_limited {
        warn_limited(fes);
    }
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
    if !unsolved.is_empty() {
        let shown: Vec<String> = unsolved.iter().take(20).map(|i| i.to_string()).collect();
        eprintln!(
            "warning: {} frame(s) have no solution (nothing within the bounds meets the torque equality): {}{}",
            unsolved.len(),
            shown.join(", "),
            if unsolved.len() > 20 { ", …" } else { "" }
        );
        if args.fail_on_infeasible {
            anyhow::bail!(
                "{} frame(s) have no solution (--fail-on-infeasible); the outputs were written to {}",
                unsolved.len(),
                args.out.display()
            );
        }
    }
    Ok(())
}

/// The recording of a co-actuation run, in memory (so that a failure leaves no file).
fn recording(series: &CoactuationSeries<'_>) -> myostim_host::Result<Vec<u8>> {
    let mut rec = Recorder::new("coactuate")?;
    record_coactuation(&mut rec, series)?;
    rec.finish_bytes()
}

/// The FES samples held to the ceiling, for the warning.
struct Limited {
    counts: Vec<(String, usize)>,
    ceiling: f64,
    unit: &'static str,
}

impl Limited {
    fn of(f: &myostim_host::coactuation::fes::FesProfiles) -> Self {
        Limited {
            counts: f
                .muscles
                .iter()
                .cloned()
                .zip(f.limited.iter().copied())
                .filter(|(_, n)| *n > 0)
                .collect(),
            ceiling: f.ceiling,
            unit: f.unit,
        }
    }
}

fn warn_limited(l: &Limited) {
    if l.counts.is_empty() {
        return;
    }
    let total: usize = l.counts.iter().map(|(_, n)| n).sum();
    let each: Vec<String> = l.counts.iter().map(|(m, n)| format!("{m} {n}")).collect();
    eprintln!(
        "warning: {total} FES sample(s) asked for more than {} {} and were held to it (per muscle: {}; summary 'fes_limited')",
        l.ceiling,
        l.unit,
        myostim_host::text::printable(&each.join(", "))
    );
}
