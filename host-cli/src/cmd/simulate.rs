//! `myostim simulate`.

use std::path::Path;

use anyhow::{Context, Result};
use myostim_host::io::Outputs;
use myostim_host::pattern::StimPattern;
use myostim_host::record::{record_trajectory, Recorder};
use myostim_host::simulate::{simulate_knee, SimOptions};

use crate::cli::{Format, SimulateArgs};

pub fn run(args: &SimulateArgs, quiet: bool) -> Result<()> {
    let model_path = Path::new(&args.model);
    crate::cmd::check_paths(
        &[
            ("--model", Some(model_path)),
            ("--pattern", Some(&args.pattern)),
        ],
        &[
            ("--out", Some(&args.out)),
            ("--record", args.record.as_deref()),
        ],
        args.json,
    )?;
    let quiet = quiet || crate::cmd::to_stdout(&[Some(&args.out), args.record.as_deref()]);
    let model = myostim_host::model::load(&args.model)?;
    let pattern = StimPattern::load(&args.pattern)?;
    let options = SimOptions {
        step_us: args.step_us,
        output_every: args.output_every,
        initial_angle_deg: args.initial_angle_deg,
    };
    let traj = simulate_knee(&model, &pattern, args.duration, &options)
        .with_context(|| format!("pattern {}", args.pattern.display()))?;
    // Every output is prepared before any is put in place: a failure leaves none.
    let mut outputs = Outputs::new();
    match args.format {
        Format::Csv => outputs.file(&args.out, |w| traj.write_csv(w))?,
        Format::Json => {
            let v = traj.to_json();
            outputs.file(&args.out, |w| {
                serde_json::to_writer(&mut *w, &v)?;
                w.write_all(b"\n")
            })?
        }
        Format::Mot => traj.to_opensim()?.save_to(&mut outputs, &args.out)?,
    }
    if let Some(path) = &args.record {
        let mut rec = Recorder::new("simulate")?;
        rec.set_metadata("pattern", &args.pattern.display().to_string());
        rec.set_metadata("model", &args.model);
        record_trajectory(&mut rec, &traj).map_err(|e| e.with_origin(path))?;
        let bytes = rec.finish_bytes().map_err(|e| e.with_origin(path))?;
        outputs.file(path, |w| w.write_all(&bytes))?;
    }
    outputs.commit()?;
    let s = traj.summary();
    if args.json {
        println!(
            "{}",
            serde_json::to_string(&s.to_json()).context("cannot format the summary")?
        );
    } else if !quiet {
        println!(
            "simulated {:.3} s ({} steps, {} pulses): final knee flexion {:.2}°, most extended {:.2}° at {:.3} s; peak forces quadriceps {:.1} N, hamstrings {:.1} N",
            s.duration_s,
            traj.stats.steps,
            traj.stats.pulses,
            s.final_angle_deg,
            s.min_angle_deg,
            s.t_min_angle_s,
            s.peak_quadriceps_force_n,
            s.peak_hamstrings_force_n
        );
        if traj.stats.denominator_guards > 0 {
            println!(
                "warning: the CE strain-rate denominator guard engaged {} times: the model left its valid range",
                traj.stats.denominator_guards
            );
        }
        println!("wrote {}", args.out.display());
        if let Some(path) = &args.record {
            println!("wrote {}", path.display());
        }
    }
    Ok(())
}
