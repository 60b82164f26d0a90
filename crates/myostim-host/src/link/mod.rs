//! The host's side of the device link (the protocol is the core's
//! [`myostim_core::link`]): a serial transport on the `serialport` crate, a [`Client`]
//! with sequence numbers, retransmission on timeout and refusals reported with their
//! reason, the telemetry collected as `pattern supervise` reports it ([`Telemetry`]),
//! a whole run ([`run`]), and a simulated device ([`SimDevice`]: the core's
//! `LinkDevice` behind a pseudo-terminal, for tests and demos without a board).

mod client;
mod sim;

pub use client::{open_port, Client, LinkError, Port};
pub use sim::SimDevice;

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use myostim_core::link::{Command, EndReason, Info, Reply, Report, MAX_CHUNK};
use myostim_core::safety::Event;
use myostim_core::stim::BiphasicPulse;

/// What a run's telemetry says, in the form `pattern supervise` reports.
#[derive(Debug, Clone, Default)]
pub struct Telemetry {
    /// Every pulse the device emitted, in order.
    pub pulses: Vec<BiphasicPulse>,
    /// Every safety event, in order.
    pub events: Vec<Event>,
    /// How the run ended (time on the pattern's clock, µs), once it has.
    pub ended: Option<(EndReason, u64)>,
    /// The next telemetry number expected.
    next: Option<u32>,
    /// Records lost (a gap in the numbers, or the device's own count).
    pub lost: u64,
    /// Events of a reason this code does not know.
    pub unknown_events: u64,
}

impl Telemetry {
    /// Expects the run's first record to be number `n` ([`Reply::Started`]).
    pub fn starting_at(n: u32) -> Self {
        Telemetry {
            next: Some(n),
            ..Telemetry::default()
        }
    }

    /// Takes one report (answers are ignored).
    pub fn absorb(&mut self, r: &Report) {
        let n = match *r {
            Report::Pulse { n, pulse } => {
                self.pulses.push(pulse);
                n
            }
            Report::Event { n, event } => {
                match event.to_event() {
                    Some(e) => self.events.push(e),
                    None => self.unknown_events += 1,
                }
                n
            }
            Report::Ended { n, t_us, why, .. } => {
                self.ended = Some((why, t_us));
                n
            }
            Report::Lost { n, count } => {
                self.lost += u64::from(count);
                self.next = Some(n);
                return;
            }
            Report::Ack { .. } | Report::Refused { .. } => return,
        };
        if let Some(m) = self.next {
            if n != m {
                self.lost += u64::from(n.wrapping_sub(m));
            }
        }
        self.next = Some(n.wrapping_add(1));
    }
}

/// How a run is driven.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// Heartbeat period.
    pub heartbeat: Duration,
    /// Stop waiting for the end this long after the pattern's end.
    pub grace: Duration,
}

impl Default for RunOptions {
    fn default() -> Self {
        RunOptions {
            heartbeat: Duration::from_millis(100),
            grace: Duration::from_secs(5),
        }
    }
}

/// What [`run`] gives.
#[derive(Debug, Clone)]
pub struct RunResult {
    /// The device.
    pub info: Info,
    /// The run's telemetry.
    pub telemetry: Telemetry,
    /// True when `stop` was raised and the run ended by an emergency stop.
    pub interrupted: bool,
}

/// Uploads the device-form `pattern` (whole: the device checks and commits it).
pub fn upload(client: &mut Client, pattern: &[u8]) -> Result<Reply, LinkError> {
    let len =
        u32::try_from(pattern.len()).map_err(|_| LinkError::TooLarge { len: pattern.len() })?;
    client.call(Command::Begin { len })?;
    for (k, chunk) in pattern.chunks(MAX_CHUNK).enumerate() {
        client.call(Command::Chunk {
            offset: (k * MAX_CHUNK) as u32,
            data: chunk,
        })?;
    }
    client.call(Command::Commit)
}

/// The whole run: hello, upload, start, heartbeats, telemetry until the device says
/// the run ended; when `stop` is raised (Ctrl-C), an emergency stop.
pub fn run(
    client: &mut Client,
    pattern: &[u8],
    end_us: u64,
    options: &RunOptions,
    stop: &AtomicBool,
) -> Result<RunResult, LinkError> {
    let info = client.hello()?;
    // A device left stopped by an earlier session starts afresh.
    client.call(Command::Stop)?;
    client.call(Command::Rearm)?;
    upload(client, pattern)?;
    let first = match client.call(Command::Start)? {
        Reply::Started { n } => n,
        other => return Err(LinkError::Unexpected(format!("{other:?}"))),
    };
    let mut t = Telemetry::starting_at(first);
    let started = Instant::now();
    let deadline = started + Duration::from_micros(end_us) + options.grace;
    let mut last_beat = Instant::now();
    let mut interrupted = false;
    while t.ended.is_none() {
        if stop.load(Ordering::SeqCst) && !interrupted {
            client.emergency_stop()?;
            interrupted = true;
        }
        if last_beat.elapsed() >= options.heartbeat {
            client.call(Command::Heartbeat)?;
            last_beat = Instant::now();
        }
        for r in client.take_reports() {
            t.absorb(&r);
        }
        if t.ended.is_some() {
            break;
        }
        if Instant::now() > deadline {
            return Err(LinkError::Timeout {
                what: "the end of the run".into(),
            });
        }
        client.poll(Duration::from_millis(5))?;
    }
    // What the device sent after the end (nothing is sent after it within a run).
    for r in client.take_reports() {
        t.absorb(&r);
    }
    Ok(RunResult {
        info,
        telemetry: t,
        interrupted,
    })
}

/// A pattern file in the form the device takes: a device-form file as it is (the same
/// bytes `pattern supervise` reads), a JSON pattern encoded with the limits file
/// `limits` embedded (if any). Also the pattern itself (channel names, end).
pub fn load_pattern(
    path: &std::path::Path,
    limits: Option<&std::path::Path>,
) -> crate::Result<(Vec<u8>, crate::pattern::StimPattern)> {
    let (p, embedded) = crate::supervise::load_any(path)?;
    let bytes = if embedded.is_some() || !is_json(path)? {
        if limits.is_some() {
            return Err(crate::Error::Settings(format!(
                "{}: a device-form pattern carries its own limits; --limits is for JSON patterns",
                path.display()
            )));
        }
        read_bytes(path)?
    } else {
        let l = match limits {
            Some(f) => Some(crate::limits::load(Some(f))?),
            None => None,
        };
        crate::supervise::encode(&p, l.as_ref()).map_err(|e| e.with_origin(path))?
    };
    Ok((bytes, p))
}

fn read_bytes(path: &std::path::Path) -> crate::Result<Vec<u8>> {
    std::fs::read(path).map_err(|error| crate::Error::Io {
        action: "cannot read",
        path: path.to_path_buf(),
        error,
    })
}

fn is_json(path: &std::path::Path) -> crate::Result<bool> {
    let bytes = read_bytes(path)?;
    Ok(bytes.iter().find(|b| !b.is_ascii_whitespace()) == Some(&b'{'))
}

impl From<(String, LinkError)> for crate::Error {
    fn from((port, e): (String, LinkError)) -> Self {
        crate::Error::Link {
            port,
            message: e.to_string(),
        }
    }
}
