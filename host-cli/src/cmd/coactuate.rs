//! `myostim coactuate`.

use anyhow::{Context, Result};
use myostim_core::fatigue::{ExponentialFatigue, RienerFatigue};
use myostim_host::coactuation::fatigue::{FatigueModel, FatigueOptions};
use myostim_host::coactuation::output::FILES;
use myostim_host::coactuation::run::{self, FesSettings, RunOptions};
use myostim_host::coactuation::{CoactOptions, Cost, Dataset, ForceModel};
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
    let coact = CoactOptions {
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
    let mut fes = FesSettings {
        threshold: args.threshold,
        saturation: args.saturation,
        frequency_hz: args.frequency_hz,
        intensity: args.intensity,
        max_frequency_hz: args.max_frequency_hz,
    }
    .options()?;
    fes.limits = match &args.limits {
        Some(p) => Some(myostim_host::limits::load(Some(p))?),
        None => None,
    };
    let opts = RunOptions {
        coact,
        fes,
        fatigue: args.fatigue.map(|kind| FatigueOptions {
            model: match kind {
                FatigueKind::Exponential => {
                    FatigueModel::Exponential(ExponentialFatigue::default())
                }
                FatigueKind::Riener => FatigueModel::Riener(RienerFatigue::default()),
            },
            duration_s: args.duration,
        }),
    };
    opts.validate(&data)?;
    let r = run::run(&data, &opts)?;
    let recording = match &args.record {
        Some(path) => Some((
            path,
            recording(&r.series()).map_err(|e| e.with_origin(path))?,
        )),
        None => None,
    };
    r.write(&out_dir, &opts.coact)?;
    if let Some((path, bytes)) = recording {
        outputs.file(path, |w| w.write_all(&bytes))?;
    }
    warn_limited(&Limited::of(r.fes()));
    let summary = r.summary(&opts.coact);
    let unsolved = r.unsolved();
    let frames = r.status().len();
    let opts = &opts.coact;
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
        println!("{}", serde_json::to_string(&summary)?);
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
