//! `myostim identify …`.

use std::path::Path;

use anyhow::{bail, Result};
use myostim_host::identify::protocol::{simulate_protocol, Noise, Protocol, ProtocolOptions};
use myostim_host::identify::{identify, Step};
use myostim_host::io::Outputs;

use crate::cli::{IdentifyArgs, IdentifyCommand, NoisePreset, SimulateProtocolArgs};

pub fn run(cmd: &IdentifyCommand, quiet: bool) -> Result<()> {
    let (step, args) = match cmd {
        IdentifyCommand::Geometry(a) => (Step::Geometry, a),
        IdentifyCommand::Passive(a) => (Step::Passive, a),
        IdentifyCommand::ForceLength(a) => (Step::ForceLength, a),
        IdentifyCommand::Recruitment(a) => (Step::Recruitment, a),
        IdentifyCommand::Mechanical(a) => (Step::Mechanical, a),
        IdentifyCommand::FcmUpdate(a) => (Step::FcmUpdate, a),
        IdentifyCommand::All(a) => (Step::All, a),
        IdentifyCommand::SimulateProtocol(a) => return simulate(a, quiet),
    };
    run_step(step, args, quiet)
}

fn run_step(step: Step, args: &IdentifyArgs, quiet: bool) -> Result<()> {
    let model_path = Path::new(&args.model);
    crate::cmd::check_paths(
        &[("--model", Some(model_path)), ("--data", Some(&args.data))],
        &[
            ("--out", Some(&args.out)),
            ("--report", args.report.as_deref()),
        ],
        false,
    )?;
    let quiet = quiet || crate::cmd::to_stdout(&[Some(&args.out), args.report.as_deref()]);
    let prior = myostim_host::model::load(&args.model)?;
    let protocol = Protocol::load(&args.data)?;
    let id = identify(step, &protocol, &prior)?;
    // Everything is computed, then prepared, before anything is put in place.
    let text = myostim_host::model::to_toml(&id.model);
    let mut outputs = Outputs::new();
    outputs.file(&args.out, |w| w.write_all(text.as_bytes()))?;
    if let Some(r) = &args.report {
        let v = id.report_json();
        outputs.file(r, |w| {
            serde_json::to_writer_pretty(&mut *w, &v)?;
            w.write_all(b"\n")
        })?;
    }
    outputs.commit()?;
    if !quiet {
        for s in &id.steps {
            println!(
                "{}: NRMSD {:.3} %, residual {:.4} {} RMS over {} points ({}, {} iterations)",
                s.step,
                s.nrmsd_percent,
                s.residual_rms,
                s.residual_unit,
                s.points,
                s.status,
                s.iterations
            );
            for e in &s.estimates {
                match e.std_error {
                    Some(se) => println!("  {} = {} ± {:.3e}", e.name, e.value, se),
                    None => println!("  {} = {}", e.name, e.value),
                }
            }
            if let Some(b) = s.nrmsd_before_percent {
                println!("  trajectory NRMSD before the update {b:.3} %");
            }
        }
        println!("wrote {}", args.out.display());
        if let Some(r) = &args.report {
            println!("wrote {}", r.display());
        }
    }
    Ok(())
}

fn simulate(args: &SimulateProtocolArgs, quiet: bool) -> Result<()> {
    let model_path = Path::new(&args.model);
    crate::cmd::check_paths(
        &[("--model", Some(model_path))],
        &[("--out", Some(&args.out))],
        false,
    )?;
    let model = myostim_host::model::load(&args.model)?;
    let mut noise = match args.noise {
        NoisePreset::None => Noise::NONE,
        NoisePreset::Realistic => Noise::REALISTIC,
    };
    for (flag, value, slot) in [
        (
            "--angle-noise-deg",
            args.angle_noise_deg,
            &mut noise.angle_deg,
        ),
        (
            "--torque-noise-n-m",
            args.torque_noise_n_m,
            &mut noise.torque_n_m,
        ),
        (
            "--plateau-noise-n-m",
            args.plateau_noise_n_m,
            &mut noise.plateau_torque_n_m,
        ),
        ("--length-noise-m", args.length_noise_m, &mut noise.length_m),
    ] {
        if let Some(v) = value {
            if !(v.is_finite() && v >= 0.0) {
                bail!("{flag} {v}: a noise level must be a finite standard deviation ≥ 0");
            }
            *slot = v;
        }
    }
    if !(args.later_fcm_factor.is_finite() && args.later_fcm_factor > 0.0) {
        bail!(
            "--later-fcm-factor {}: must be a finite fraction above 0",
            args.later_fcm_factor
        );
    }
    let protocol = simulate_protocol(
        &model,
        &ProtocolOptions {
            noise,
            seed: args.seed,
            later_session_fcm_factor: args.later_fcm_factor,
        },
    )?;
    // The folder is filled as a temporary sibling and renamed whole.
    let mut outputs = Outputs::new();
    let dir = outputs.dir(&args.out, &myostim_host::identify::protocol::files::ALL)?;
    protocol.save(&dir)?;
    outputs.commit()?;
    if !quiet {
        println!(
            "wrote the protocol's trials to {} (noise: angle {}°, static torque {} N·m, plateau {} N·m, length {} m; seed {})",
            args.out.display(),
            noise.angle_deg,
            noise.torque_n_m,
            noise.plateau_torque_n_m,
            noise.length_m,
            args.seed
        );
    }
    Ok(())
}
