//! `myostim muscle simulate` and `myostim muscle ding`.

use anyhow::{Context, Result};
use myostim_core::ding::DingModel;
use myostim_core::hill::{Drive, Tendon};
use myostim_host::csvtable::{write_columns, CsvTable};
use myostim_host::muscle::{
    ding_force, ding_grid, thelen_params, thelen_simulate_table, ThelenOptions,
};
use myostim_host::Error;

use crate::cli::{DingArgs, DingKind, DriveKind, MuscleCommand, MuscleSimulateArgs, TendonKind};

pub fn run(cmd: &MuscleCommand, quiet: bool) -> Result<()> {
    match cmd {
        MuscleCommand::Simulate(args) => simulate(args, quiet),
        MuscleCommand::Ding(args) => ding(args, quiet),
    }
}

/// `NAME=VALUE` pairs.
fn parse_overrides(items: &[String]) -> Result<Vec<(String, f64)>> {
    items
        .iter()
        .map(|s| {
            let (k, v) = s
                .split_once('=')
                .ok_or_else(|| Error::Muscle(format!("--set {s}: expected NAME=VALUE")))?;
            let v: f64 = v
                .trim()
                .parse()
                .map_err(|_| Error::Muscle(format!("--set {s}: '{}' is not a number", v.trim())))?;
            Ok((k.trim().to_string(), v))
        })
        .collect()
}

fn simulate(args: &MuscleSimulateArgs, quiet: bool) -> Result<()> {
    crate::cmd::check_paths(
        &[("--input", Some(&args.input))],
        &[("--out", Some(&args.out))],
        false,
    )?;
    let quiet = quiet || crate::cmd::to_stdout(&[Some(&args.out)]);
    let overrides = parse_overrides(&args.overrides)?;
    let params = thelen_params(
        args.max_isometric_force_n,
        args.optimal_fiber_length_m,
        args.tendon_slack_length_m,
        args.pennation_angle_rad,
        &overrides,
    )?;
    let options = ThelenOptions {
        tendon: match args.tendon {
            TendonKind::Compliant => Tendon::Compliant,
            TendonKind::Rigid => Tendon::Rigid,
        },
        drive: match args.drive {
            DriveKind::Activation => Drive::Activation,
            DriveKind::Excitation => Drive::Excitation,
        },
        initial_fiber_length_m: None,
        max_substep_s: args.max_substep_s,
    };
    let table = CsvTable::load(&args.input)?;
    let tr = thelen_simulate_table(&params, &options, &table)
        .with_context(|| format!("input {}", args.input.display()))?;
    myostim_host::io::write_atomic(&args.out, |w| tr.write_csv(w))?;
    if !quiet {
        let peak = tr.tendon_force_n.iter().cloned().fold(0.0, f64::max);
        println!(
            "simulated {} samples ({} RK4 steps): peak tendon force {:.3} N",
            tr.t_s.len(),
            tr.stats.rk4_steps,
            peak
        );
        if tr.stats.stiffness_limit_reached > 0 {
            println!(
                "warning: {} substeps were stiffer than the integrator's split limit; pass a smaller --max-substep-s",
                tr.stats.stiffness_limit_reached
            );
        }
        println!("wrote {}", args.out.display());
    }
    Ok(())
}

fn ding(args: &DingArgs, quiet: bool) -> Result<()> {
    crate::cmd::check_paths(
        &[("--pulses", Some(&args.pulses))],
        &[("--out", Some(&args.out))],
        false,
    )?;
    let quiet = quiet || crate::cmd::to_stdout(&[Some(&args.out)]);
    let model = match args.model {
        DingKind::Ding2003 => DingModel::Ding2003,
        DingKind::Ding2007 => DingModel::Ding2007,
        DingKind::Hmed2018 => DingModel::Hmed2018,
    };
    let table = CsvTable::load(&args.pulses)?;
    let times = table.require("t_s")?;
    let pw = match model {
        DingModel::Ding2007 => Some(table.require("pulse_width_us")?),
        _ => None,
    };
    let ma = match model {
        DingModel::Hmed2018 => Some(table.require("intensity_mA")?),
        _ => None,
    };
    let t_eval = ding_grid(args.duration_s, args.dt_s)?;
    let run = ding_force(model, args.fatigue, times, &t_eval, pw, ma)
        .with_context(|| format!("pulses {}", args.pulses.display()))?;
    myostim_host::io::write_atomic(&args.out, |w| {
        write_columns(
            w,
            &[
                ("t_s", &run.t_s),
                ("force_N", &run.force_n),
                ("cn", &run.cn),
                ("a_N_per_s", &run.a_n_per_s),
                ("tau1_s", &run.tau1_s),
                ("km", &run.km),
            ],
        )
    })?;
    if !quiet {
        let peak = run.force_n.iter().cloned().fold(0.0, f64::max);
        println!(
            "simulated {:.3} s, {} pulses: peak force {:.3} N",
            args.duration_s,
            times.len(),
            peak
        );
        println!("wrote {}", args.out.display());
    }
    Ok(())
}
