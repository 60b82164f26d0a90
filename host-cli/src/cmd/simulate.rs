//! `myostim simulate`.

use anyhow::{Context, Result};
use myostim_host::pattern::StimPattern;
use myostim_host::record::{record_trajectory, Recorder};
use myostim_host::simulate::{simulate_knee, SimOptions};

use crate::cli::{Format, SimulateArgs};

pub fn run(args: &SimulateArgs, quiet: bool) -> Result<()> {
    let model = myostim_host::model::load(&args.model)?;
    let pattern = StimPattern::load(&args.pattern)?;
    let options = SimOptions {
        step_us: args.step_us,
        output_every: args.output_every,
        initial_angle_deg: args.initial_angle_deg,
    };
    let progress = crate::progress::Progress::start("simulating", quiet);
    let traj = simulate_knee(&model, &pattern, args.duration, &options)
        .with_context(|| format!("pattern {}", args.pattern.display()));
    progress.finish();
    let traj = traj?;
    // The recording is made in memory first, so that a failure leaves no file at all.
    let recording = match &args.record {
        Some(path) => {
            let mut rec = Recorder::new("simulate")?;
            rec.set_metadata("pattern", &args.pattern.display().to_string());
            rec.set_metadata("model", &args.model);
            record_trajectory(&mut rec, &traj).map_err(|e| e.with_origin(path))?;
            Some((path, rec.finish_bytes().map_err(|e| e.with_origin(path))?))
        }
        None => None,
    };
    match args.format {
        Format::Csv => myostim_host::io::write_atomic(&args.out, |w| traj.write_csv(w))?,
        Format::Json => {
            let v = traj.to_json();
            myostim_host::io::write_atomic(&args.out, |w| {
                serde_json::to_writer(&mut *w, &v)?;
                w.write_all(b"\n")
            })?
        }
        Format::Mot => traj.to_opensim()?.save(&args.out)?,
    }
    if let Some((path, bytes)) = &recording {
        if let Err(e) = myostim_host::io::write_atomic(path, |w| w.write_all(bytes)) {
            // A failed command leaves no output: take back the trajectory just written.
            let _ = std::fs::remove_file(&args.out);
            return Err(e.into());
        }
    }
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
        if let Some((path, _)) = &recording {
            println!("wrote {}", path.display());
        }
    }
    Ok(())
}
