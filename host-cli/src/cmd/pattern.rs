//! `myostim pattern validate | supervise | encode | decode`.

use std::path::Path;

use anyhow::{Context, Result};
use myostim_core::safety::Limits;
use myostim_host::io::Outputs;
use myostim_host::pattern::StimPattern;
use myostim_host::record::{record_events, record_pulses, Recorder};
use myostim_host::supervise;

use crate::cli::PatternCommand;

/// The limits file's (or the defaults'), tightened by the ones a device-form pattern
/// carries.
fn limits_for(file: Option<&Path>, embedded: Option<Limits>) -> Result<Limits> {
    let l = myostim_host::limits::load(file)?;
    Ok(match embedded {
        Some(e) => l.tighten(&e),
        None => l,
    })
}

pub fn run(cmd: &PatternCommand, quiet: bool) -> Result<()> {
    match cmd {
        PatternCommand::Validate { file, limits, json } => {
            crate::cmd::check_paths(&[], &[], *json)?;
            let (p, embedded) = supervise::load_any(file)?;
            let l = limits_for(limits.as_deref(), embedded)?;
            supervise::validate(&p, &l).map_err(|e| e.with_origin(file))?;
            if *json {
                let v = serde_json::json!({
                    "file": file.display().to_string(),
                    "valid": true,
                    "channels": p.channels.iter().map(|c| c.muscle.clone()).collect::<Vec<_>>(),
                    "duration_s": p.duration_s(),
                });
                println!(
                    "{}",
                    serde_json::to_string(&v).context("cannot format the summary")?
                );
            } else if !quiet {
                println!(
                    "{}: valid ({} channels, {} s) within the limits",
                    file.display(),
                    p.channels.len(),
                    p.duration_s()
                );
            }
            Ok(())
        }
        PatternCommand::Supervise {
            file,
            limits,
            out,
            events,
            tick_us,
            record,
            json,
        } => {
            crate::cmd::check_paths(
                &[("FILE", Some(file)), ("--limits", limits.as_deref())],
                &[
                    ("--out", Some(out)),
                    ("--events", events.as_deref()),
                    ("--record", record.as_deref()),
                ],
                *json,
            )?;
            let quiet =
                quiet || crate::cmd::to_stdout(&[Some(out), events.as_deref(), record.as_deref()]);
            let (p, embedded) = supervise::load_any(file)?;
            let l = limits_for(limits.as_deref(), embedded)?;
            let r = supervise::supervise(&p, &l, *tick_us).map_err(|e| e.with_origin(file))?;
            // Every output is prepared before any is put in place: a failure leaves none.
            let mut outputs = Outputs::new();
            outputs.file(out, |w| supervise::write_pulses_csv(&r.pulses, w))?;
            if let Some(ev) = events {
                outputs.file(ev, |w| supervise::write_events_csv(&r.events, w))?;
            }
            let recording = match record {
                Some(path) => {
                    let muscles: Vec<String> =
                        p.channels.iter().map(|c| c.muscle.clone()).collect();
                    let mut rec = Recorder::new("pattern supervise")?;
                    rec.set_metadata("pattern", &file.display().to_string());
                    rec.set_metadata("tick_us", &tick_us.to_string());
                    record_pulses(&mut rec, &r.pulses, &muscles)
                        .and_then(|()| record_events(&mut rec, &r.events))
                        .map_err(|e| e.with_origin(path))?;
                    let bytes = rec.finish_bytes().map_err(|e| e.with_origin(path))?;
                    outputs.file(path, |w| w.write_all(&bytes))?;
                    Some(path)
                }
                None => None,
            };
            outputs.commit()?;
            let counts = supervise::counts(&r.supervisor);
            if *json {
                let c: Vec<_> = counts
                    .iter()
                    .map(|(ch, reason, n)| {
                        serde_json::json!({"channel": ch, "event": reason.name(), "count": n})
                    })
                    .collect();
                let v = serde_json::json!({
                    "pulses": r.pulses.len(),
                    "events": r.events.len(),
                    "counts": c,
                });
                println!(
                    "{}",
                    serde_json::to_string(&v).context("cannot format the summary")?
                );
            } else if !quiet {
                println!(
                    "{} pulses emitted, {} events ({})",
                    r.pulses.len(),
                    r.events.len(),
                    if counts.is_empty() {
                        "none".to_string()
                    } else {
                        counts
                            .iter()
                            .map(|(ch, reason, n)| match ch {
                                Some(c) => format!("channel {c} {}: {n}", reason.name()),
                                None => format!("device {}: {n}", reason.name()),
                            })
                            .collect::<Vec<_>>()
                            .join(", ")
                    }
                );
                println!("wrote {}", out.display());
                if let Some(ev) = events {
                    println!("wrote {}", ev.display());
                }
                if let Some(path) = &recording {
                    println!("wrote {}", path.display());
                }
            }
            Ok(())
        }
        PatternCommand::Encode { file, limits, out } => {
            crate::cmd::check_paths(
                &[("FILE", Some(file)), ("--limits", limits.as_deref())],
                &[("--out", Some(out))],
                false,
            )?;
            let quiet = quiet || crate::cmd::to_stdout(&[Some(out)]);
            let p = StimPattern::load(file)?;
            let l = match limits {
                Some(path) => Some(myostim_host::limits::load(Some(path))?),
                None => None,
            };
            if let Some(l) = &l {
                supervise::validate(&p, l).map_err(|e| e.with_origin(file))?;
            }
            let bytes = supervise::encode(&p, l.as_ref()).map_err(|e| e.with_origin(file))?;
            myostim_host::io::write_atomic(out, |w| w.write_all(&bytes))?;
            if !quiet {
                println!("wrote {} ({} bytes)", out.display(), bytes.len());
            }
            Ok(())
        }
        PatternCommand::Decode { file, out } => {
            crate::cmd::check_paths(&[("FILE", Some(file))], &[("--out", out.as_deref())], false)?;
            let bytes =
                std::fs::read(file).with_context(|| format!("cannot read {}", file.display()))?;
            let (p, _limits) = supervise::decode(&bytes).map_err(|e| e.with_origin(file))?;
            let text = p.to_json();
            match out {
                Some(path) => {
                    myostim_host::io::write_atomic(path, |w| w.write_all(text.as_bytes()))?
                }
                None => print!("{text}"),
            }
            Ok(())
        }
    }
}
