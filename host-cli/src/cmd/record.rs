//! `myostim record info`, `myostim record convert-firmware`.

use anyhow::{Context, Result};
use myostim_host::record::Recording;

use crate::cli::RecordCommand;

pub fn run(cmd: &RecordCommand, quiet: bool) -> Result<()> {
    match cmd {
        RecordCommand::ConvertFirmware {
            log,
            out,
            pattern,
            json,
        } => {
            crate::cmd::check_paths(
                &[("LOG", Some(log)), ("--pattern", pattern.as_deref())],
                &[("--out", Some(out))],
                *json,
            )?;
            let quiet = quiet || crate::cmd::to_stdout(&[Some(out)]);
            let converted = myostim_host::record::convert_firmware(log, pattern.as_deref())?;
            let fw = converted.log;
            let mut rec = converted.recorder;
            rec.set_metadata("firmware_log", &log.display().to_string());
            if let Some(p) = pattern {
                rec.set_metadata("pattern", &p.display().to_string());
            }
            rec.finish(out)?;
            if *json {
                let v = serde_json::json!({
                    "log": log.display().to_string(),
                    "out": out.display().to_string(),
                    "pulses": fw.pulses.len(),
                    "events": fw.events.len(),
                    "channels": fw.channels,
                    "exit_status": fw.exit_status,
                    "warnings": fw.warnings,
                });
                println!(
                    "{}",
                    serde_json::to_string(&v).context("cannot format the summary")?
                );
            } else if !quiet {
                for w in &fw.warnings {
                    eprintln!(
                        "warning: the firmware logged: {}",
                        myostim_host::text::printable(w)
                    );
                }
                println!(
                    "{}: {} pulses, {} events on {} channels{}",
                    log.display(),
                    fw.pulses.len(),
                    fw.events.len(),
                    fw.channels,
                    fw.exit_status
                        .map(|q| format!(", firmware exit status {q}"))
                        .unwrap_or_default()
                );
                println!("wrote {}", out.display());
            }
            Ok(())
        }
        RecordCommand::Info { file, json } => {
            let rec = Recording::read(file)?;
            if *json {
                println!(
                    "{}",
                    serde_json::to_string(&rec.summary_json())
                        .context("cannot format the summary")?
                );
                return Ok(());
            }
            if quiet {
                return Ok(());
            }
            let total: usize = rec.channels.iter().map(|c| c.log_time_ns.len()).sum();
            println!(
                "{}: {} channels, {} messages (written by {}{})",
                file.display(),
                rec.channels.len(),
                total,
                rec.library,
                rec.metadata
                    .get("command")
                    .map(|c| format!(", command {c}"))
                    .unwrap_or_default()
            );
            if let Some(tb) = rec.metadata.get("time_base") {
                println!("log times: {tb}");
            }
            for c in &rec.channels {
                let span = match (c.log_time_ns.first(), c.log_time_ns.last()) {
                    (Some(a), Some(b)) => {
                        format!("{:.6} s to {:.6} s", *a as f64 / 1e9, *b as f64 / 1e9)
                    }
                    _ => "no messages".into(),
                };
                println!(
                    "  {:<28} {:<28} {:>7} messages  {}",
                    c.topic,
                    format!("{} ({})", c.schema_name, c.schema_encoding),
                    c.log_time_ns.len(),
                    span
                );
                if !c.fields.is_empty() {
                    let names: Vec<&str> = c.fields.iter().map(|(f, _)| f.as_str()).collect();
                    println!("      fields: {}", names.join(", "));
                }
            }
            Ok(())
        }
    }
}
