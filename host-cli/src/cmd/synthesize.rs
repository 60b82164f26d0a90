//! `myostim synthesize`.

use std::path::{Path, PathBuf};

use anyhow::{bail, Result};
use myostim_host::io::Outputs;
use myostim_host::plot::normalised_energies;
use myostim_host::record::{
    record_pulses, record_synthesis_iterations, record_trajectory, Recorder,
};
use myostim_host::supervise;
use myostim_host::synthesis::report::Report;
use myostim_host::synthesis::{self, Status, Strategy, SynthesisOptions, Weights};

use crate::cli::{StrategyArg, SynthesizeArgs};

pub fn run(args: &SynthesizeArgs, quiet: bool) -> Result<()> {
    let model_path = Path::new(&args.model);
    crate::cmd::check_paths(
        &[
            ("--model", Some(model_path)),
            ("--limits", args.limits.as_deref()),
        ],
        &[
            ("--out", Some(&args.out)),
            ("--report", args.report.as_deref()),
            ("--trajectory", args.trajectory.as_deref()),
            ("--record", args.record.as_deref()),
            ("--report-on-failure", args.report_on_failure.as_deref()),
        ],
        false,
    )?;
    let quiet = quiet
        || crate::cmd::to_stdout(&[
            Some(&args.out),
            args.report.as_deref(),
            args.trajectory.as_deref(),
            args.record.as_deref(),
        ]);
    let model = myostim_host::model::load(&args.model)?;
    let strategy = match args.strategy {
        StrategyArg::Tracking => Strategy::Tracking,
        StrategyArg::OptimalTrajectory => Strategy::OptimalTrajectory,
        StrategyArg::PointToPoint => Strategy::PointToPoint,
        StrategyArg::QuadTracking => Strategy::QuadTracking,
    };
    let mut options = SynthesisOptions {
        strategy,
        weights: Weights::parse(&args.weights)?,
        n_samples: args.samples,
        duration_s: args.duration,
        limits: myostim_host::limits::load(args.limits.as_deref())?,
        ..Default::default()
    };
    options.task.final_angle_deg = args.target_deg;
    options.solver.max_iterations = args.max_iterations;
    let started = std::time::Instant::now();
    let mut iteration_ns: Vec<u64> = Vec::new();
    let s = synthesis::synthesize(&model, &options, &mut |_| {
        iteration_ns.push(u64::try_from(started.elapsed().as_nanos()).unwrap_or(u64::MAX));
    })?;
    let elapsed = started.elapsed().as_secs_f64();
    let mut report = s.report();
    report.elapsed_s = Some(elapsed);
    let write_report = |outputs: &mut Outputs, path: &Path| outputs.file(path, |w| report.write(w));
    let c = &s.criteria;
    if s.status != Status::Converged {
        // Nothing at the requested paths; the report only where asked for explicitly.
        let mut outputs = Outputs::new();
        if let Some(path) = &args.report_on_failure {
            write_report(&mut outputs, path)?;
        }
        outputs.commit()?;
        bail!(
            "synthesis ({}) ended with status {} after {} iterations (constraint violation {:.3} tolerances, final angle {:.2}°); nothing written{}",
            strategy.name(),
            s.status.name(),
            s.iterations,
            s.violation,
            c.final_angle_deg,
            args.report_on_failure
                .as_ref()
                .map(|p| format!(" but the report, to {}", p.display()))
                .unwrap_or_default()
        );
    }
    // Every output is prepared before any is put in place: a failure leaves none.
    let mut outputs = Outputs::new();
    let text = s.pattern.to_json();
    outputs.file(&args.out, |w| w.write_all(text.as_bytes()))?;
    if let Some(path) = &args.report {
        write_report(&mut outputs, path)?;
    }
    if let Some(path) = &args.trajectory {
        outputs.file(path, |w| s.trajectory.write_csv(w))?;
    }
    if let Some(path) = &args.record {
        let mut rec = Recorder::new("synthesize")?;
        rec.set_metadata("model", &args.model);
        rec.set_metadata("strategy", strategy.name());
        rec.set_metadata("status", s.status.name());
        rec.set_metadata(
            "synthesis_iterations_time",
            "wall-clock ns since the synthesis started",
        );
        let supervised =
            supervise::supervise(&s.pattern, &options.limits, supervise::DEFAULT_TICK_US)?;
        let muscles: Vec<String> = s
            .pattern
            .channels
            .iter()
            .map(|c| c.muscle.clone())
            .collect();
        record_synthesis_iterations(&mut rec, &s.history, &iteration_ns)
            .and_then(|()| record_trajectory(&mut rec, &s.trajectory))
            .and_then(|()| record_pulses(&mut rec, &supervised.pulses, &muscles))
            .map_err(|e| e.with_origin(path))?;
        let bytes = rec.finish_bytes().map_err(|e| e.with_origin(path))?;
        outputs.file(path, |w| w.write_all(&bytes))?;
    }
    outputs.commit()?;
    if !quiet {
        println!(
            "{}: {} in {} iterations ({:.2} s); E_art {:.4} W, E_mus {:.4}, mean R_co {:.4}{}; final {:.2}° at {:.2} °/s; supervisor: {} pulses, {} refused",
            strategy.name(),
            s.status.name(),
            s.iterations,
            elapsed,
            c.e_art_w,
            c.e_mus,
            c.mean_r_co,
            c.nrmsd_percent
                .map(|n| format!(", NRMSD {n:.2} %"))
                .unwrap_or_default(),
            c.final_angle_deg,
            c.final_velocity_deg_s,
            s.supervisor.pulses,
            s.supervisor.refusals
        );
        println!("wrote {}", args.out.display());
        for path in [&args.report, &args.trajectory, &args.record]
            .into_iter()
            .flatten()
        {
            println!("wrote {}", path.display());
        }
    }
    Ok(())
}

/// Prints the criteria of synthesis reports as a table: raw values, and E_art and E_mus
/// normalised by their largest value over the rows (as paper 1 Fig. 5b shows them).
pub fn table(reports: &[PathBuf]) -> Result<()> {
    let rows = reports
        .iter()
        .map(|p| Report::read(p))
        .collect::<myostim_host::Result<Vec<_>>>()?;
    println!(
        "{:<20} {:<10} {:>9} {:>8} {:>7} {:>8} {:>9} {:>9} {:>9} {:>9}",
        "strategy",
        "status",
        "E_art/W",
        "E_art n",
        "E_mus",
        "E_mus n",
        "mean R_co",
        "max R_co",
        "NRMSD/%",
        "final/deg"
    );
    for (r, (art, mus)) in rows.iter().zip(normalised_energies(&rows)) {
        println!(
            "{:<20} {:<10} {:>9.4} {:>8.3} {:>7.4} {:>8.3} {:>9.4} {:>9.4} {:>9} {:>9.2}",
            r.strategy,
            r.status,
            r.criteria.e_art_w,
            art,
            r.criteria.e_mus,
            mus,
            r.criteria.mean_r_co,
            r.criteria.max_r_co,
            r.criteria
                .nrmsd_percent
                .map(|n| format!("{n:.2}"))
                .unwrap_or_else(|| "-".into()),
            r.criteria.final_angle_deg
        );
    }
    Ok(())
}
