//! `myostim record info`.

use anyhow::{Context, Result};
use myostim_host::record::Recording;

use crate::cli::RecordCommand;

pub fn run(cmd: &RecordCommand, quiet: bool) -> Result<()> {
    match cmd {
        RecordCommand::Info { file, json } => {
            let progress = crate::progress::Progress::start("reading", quiet);
            let rec = Recording::read(file);
            progress.finish();
            let rec = rec?;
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
