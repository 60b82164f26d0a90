//! `myostim device info | upload | run | estop`: the stimulator over its serial link.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use anyhow::{bail, Result};
use myostim_core::link::{Command, Reply};
use myostim_core::safety::Limits;
use myostim_host::link::{self, Client, LinkError, RunOptions, SimDevice};
use myostim_host::record::{record_events, record_pulses, Recorder};
use myostim_host::supervise;

use crate::cli::{DeviceCommand, DeviceTarget};

/// The connection: the client, the port's name for messages, and a simulated device
/// kept alive while it is used.
struct Connection {
    client: Client,
    name: String,
    _sim: Option<SimDevice>,
}

fn connect(t: &DeviceTarget) -> Result<Connection> {
    let (port, sim) = match (&t.port, t.sim) {
        (Some(p), false) => (p.clone(), None),
        (None, true) => {
            let s = SimDevice::start(Limits::default())
                .map_err(|e| myostim_host::Error::from(("simulated device".to_string(), e)))?;
            (s.port().to_string(), Some(s))
        }
        _ => bail!("give the device with --port PORT or --sim"),
    };
    let p = link::open_port(&port).map_err(|e| myostim_host::Error::from((port.clone(), e)))?;
    Ok(Connection {
        client: Client::new(p),
        name: port,
        _sim: sim,
    })
}

fn link_err(name: &str) -> impl Fn(LinkError) -> myostim_host::Error + '_ {
    move |e| myostim_host::Error::from((name.to_string(), e))
}

pub fn run(cmd: &DeviceCommand, quiet: bool) -> Result<()> {
    match cmd {
        DeviceCommand::Info { target } => {
            let mut c = connect(target)?;
            let e = link_err(&c.name);
            let info = c.client.hello().map_err(&e)?;
            let status = match c.client.call(Command::Status).map_err(&e)? {
                Reply::Status(s) => s,
                other => bail!("device on {}: unexpected answer {other:?}", c.name),
            };
            let dl = match c.client.call(Command::GetDeviceLimits).map_err(&e)? {
                Reply::DeviceLimits(d) => d,
                other => bail!("device on {}: unexpected answer {other:?}", c.name),
            };
            let [a, b, v] = info.firmware;
            println!("device on {}", c.name);
            println!("  firmware {a}.{b}.{v}, protocol {}", info.protocol);
            println!(
                "  {} channels ({} in use), at most {} samples, {} bytes per upload, tick {} µs",
                info.channels, dl.channel_count, info.max_samples, info.max_upload, info.tick_us
            );
            println!(
                "  watchdog {} µs, channel gap {} µs, schedule delay at most {} µs",
                dl.watchdog_timeout_us, dl.min_channel_gap_us, dl.max_schedule_delay_us
            );
            for ch in 0..info.channels {
                if let Reply::ChannelLimits { limits: l, .. } = c
                    .client
                    .call(Command::GetChannelLimits { channel: ch })
                    .map_err(&e)?
                {
                    println!(
                        "  channel {ch}: ≤ {} µA, ≤ {} µs, {}–{} mHz, ≤ {} nC per phase",
                        l.max_amplitude_ua,
                        l.max_phase_width_us,
                        l.min_frequency_mhz,
                        l.max_frequency_mhz,
                        l.max_charge_per_phase_nc
                    );
                }
            }
            println!("  state {:?}, clock {} µs", status.state, status.now_us);
            Ok(())
        }
        DeviceCommand::Upload {
            file,
            limits,
            target,
        } => {
            let (bytes, _) = link::load_pattern(file, limits.as_deref())?;
            let mut c = connect(target)?;
            let e = link_err(&c.name);
            c.client.hello().map_err(&e)?;
            let r = link::upload(&mut c.client, &bytes).map_err(&e)?;
            if !quiet {
                if let Reply::Committed {
                    channels,
                    samples,
                    end_us,
                } = r
                {
                    println!(
                        "{}: {} bytes uploaded to {}, committed ({channels} channels, {samples} samples, {end_us} µs)",
                        file.display(),
                        bytes.len(),
                        c.name
                    );
                }
            }
            Ok(())
        }
        DeviceCommand::Estop { target } => {
            let mut c = connect(target)?;
            let latency = c.client.emergency_stop().map_err(link_err(&c.name))?;
            if !quiet {
                println!(
                    "emergency stop acknowledged by {} after {:.3} ms",
                    c.name,
                    latency.as_secs_f64() * 1e3
                );
            }
            Ok(())
        }
        DeviceCommand::Run {
            file,
            limits,
            out,
            events,
            record,
            heartbeat_ms,
            target,
        } => {
            crate::cmd::check_paths(
                &[("FILE", Some(file)), ("--limits", limits.as_deref())],
                &[
                    ("--out", Some(out)),
                    ("--events", events.as_deref()),
                    ("--record", record.as_deref()),
                ],
                false,
            )?;
            let (bytes, pattern) = link::load_pattern(file, limits.as_deref())?;
            let mut c = connect(target)?;
            let stop = Arc::new(AtomicBool::new(false));
            let flag = stop.clone();
            // A second Ctrl-C while the stop is sent ends the program at once.
            let _ = ctrlc::set_handler(move || {
                if flag.swap(true, Ordering::SeqCst) {
                    std::process::exit(130);
                }
            });
            let options = RunOptions {
                heartbeat: std::time::Duration::from_millis(*heartbeat_ms),
                ..RunOptions::default()
            };
            let r = link::run(&mut c.client, &bytes, pattern.end.0, &options, &stop)
                .map_err(link_err(&c.name))?;
            if r.interrupted {
                bail!(
                    "interrupted: emergency stop sent to {} and acknowledged; no output written",
                    c.name
                );
            }
            let t = &r.telemetry;
            if t.lost > 0 {
                bail!(
                    "device on {}: {} telemetry records lost: no output written",
                    c.name,
                    t.lost
                );
            }
            let recording = match record {
                Some(path) => {
                    let muscles: Vec<String> = pattern
                        .channels
                        .iter()
                        .map(|ch| ch.muscle.clone())
                        .collect();
                    let mut rec = Recorder::new("device run")?;
                    rec.set_metadata("pattern", &file.display().to_string());
                    rec.set_metadata("port", &c.name);
                    record_pulses(&mut rec, &t.pulses, &muscles)
                        .and_then(|()| record_events(&mut rec, &t.events))
                        .map_err(|e| e.with_origin(path))?;
                    Some((path, rec.finish_bytes().map_err(|e| e.with_origin(path))?))
                }
                None => None,
            };
            // Every output prepared before any is put in place: all of them or none.
            let mut outputs = myostim_host::io::Outputs::new();
            outputs.file(out, |w| supervise::write_pulses_csv(&t.pulses, w))?;
            if let Some(ev) = events {
                outputs.file(ev, |w| supervise::write_events_csv(&t.events, w))?;
            }
            if let Some((path, b)) = &recording {
                outputs.file(path, |w| w.write_all(b))?;
            }
            outputs.commit()?;
            if !quiet {
                let (why, at) = t
                    .ended
                    .unwrap_or((myostim_core::link::EndReason::Stopped, 0));
                println!(
                    "{} pulses, {} events from {}; the run ended at {at} µs: {why:?}",
                    t.pulses.len(),
                    t.events.len(),
                    c.name
                );
                println!("wrote {}", out.display());
                if let Some(ev) = events {
                    println!("wrote {}", ev.display());
                }
                if let Some((p, _)) = &recording {
                    println!("wrote {}", p.display());
                }
            }
            Ok(())
        }
    }
}
