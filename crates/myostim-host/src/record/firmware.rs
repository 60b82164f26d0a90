//! The firmware's semihosting log (docs/firmware.md, "The log") read back, and turned
//! into a recording with the channels `pattern supervise --record` writes.
//!
//! The log's pulses (`p` lines) and events (`e` lines) become the core's
//! [`BiphasicPulse`] and [`Event`] values exactly (integers, and event values raw as the
//! supervisor recorded them), and are recorded by the same [`record_pulses`] and
//! [`record_events`] as a host run, so a firmware run and a host run of the same pattern
//! give the same `/stim/pulses` and `/safety/events` messages. The other lines go into
//! the recording's metadata (`i`: channels, end and tick; `s`, `m`, `q`: the run's end,
//! stack peak and exit status; `z`: outputs zeroed; `x`, `w`: messages and warnings);
//! knee observer states (`k`) are not recorded (they are f32 states of the device's
//! observer, not what the host's `/knee/state` carries).

use std::path::Path;

use myostim_core::safety::{Event, Raw, Reason};
use myostim_core::stim::{BiphasicPulse, Phase};

use super::{record_events, record_pulses, Recorder};
use crate::{Error, Result};

/// A firmware log, parsed.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct FirmwareLog {
    /// From the `i` line: output channels of the accepted pattern.
    pub channels: u8,
    /// From the `i` line: the pattern's end (µs).
    pub end_us: u64,
    /// From the `i` line: the tick (µs).
    pub tick_us: u64,
    /// The pulses, in log order.
    pub pulses: Vec<BiphasicPulse>,
    /// The supervisor's events, in log order.
    pub events: Vec<Event>,
    /// Outputs driven to zero: when (µs; `None` for a panic) and why.
    pub zeroed: Vec<(Option<u64>, String)>,
    /// `x` lines: why nothing (more) was played.
    pub messages: Vec<String>,
    /// `w` lines: warnings (log lines lost, observer stopped).
    pub warnings: Vec<String>,
    /// From the `s` line: pulses emitted, and whether the outputs were enabled at the end.
    pub end: Option<(u64, bool)>,
    /// From the `m` line: the stack's high-water mark (bytes).
    pub stack_peak_bytes: Option<u64>,
    /// From the `q` line: the exit status.
    pub exit_status: Option<i64>,
}

fn parse_raw(text: &str) -> Option<Raw> {
    let (tag, rest) = (text.get(..1)?, text.get(1..)?);
    match tag {
        "u" => rest.parse().ok().map(Raw::Unsigned),
        "s" => rest.parse().ok().map(Raw::Signed),
        "m" => rest.parse().ok().map(Raw::Milli),
        "x" if rest.len() == 16 => u64::from_str_radix(rest, 16)
            .ok()
            .map(|b| Raw::Real(f64::from_bits(b))),
        _ => None,
    }
}

/// `key value` of an `i`/`s`/`m` field, e.g. `channels 2`.
fn keyed<'a>(field: &'a str, key: &str) -> Option<&'a str> {
    field.strip_prefix(key)?.strip_prefix(' ')
}

impl FirmwareLog {
    /// Parses a log; `origin` names it in errors, which give the line (1-based) and the
    /// problem.
    pub fn parse(text: &str, origin: Option<&Path>) -> Result<Self> {
        let err = |line: usize, m: String| Error::Recording {
            origin: origin.map(|p| p.display().to_string()),
            message: format!("line {line}: {m}"),
        };
        let mut log = FirmwareLog::default();
        let mut started = false;
        for (i, raw_line) in text.lines().enumerate() {
            let n = i + 1;
            let line = raw_line.trim_end_matches('\r');
            if line.is_empty() {
                continue;
            }
            let fields: Vec<&str> = line.split(',').collect();
            let want = |k: usize| -> Result<()> {
                if fields.len() == k {
                    Ok(())
                } else {
                    Err(err(
                        n,
                        format!(
                            "'{}' line with {} fields, expected {k}: {line}",
                            fields[0],
                            fields.len()
                        ),
                    ))
                }
            };
            match fields[0] {
                "i" => {
                    want(4)?;
                    if started {
                        return Err(err(n, "a second 'i' line".into()));
                    }
                    let bad = || err(n, format!("malformed 'i' line: {line}"));
                    log.channels = keyed(fields[1], "channels")
                        .and_then(|v| v.parse().ok())
                        .ok_or_else(bad)?;
                    log.end_us = keyed(fields[2], "end_us")
                        .and_then(|v| v.parse().ok())
                        .ok_or_else(bad)?;
                    log.tick_us = keyed(fields[3], "tick_us")
                        .and_then(|v| v.parse().ok())
                        .ok_or_else(bad)?;
                    started = true;
                }
                "p" => {
                    want(8)?;
                    if !started {
                        return Err(err(n, "a pulse before the 'i' line".into()));
                    }
                    let int = |k: usize, what: &str| -> Result<u64> {
                        fields[k].parse().map_err(|_| {
                            err(n, format!("{what} {:?} is not a whole number", fields[k]))
                        })
                    };
                    let small = |k: usize, what: &str| -> Result<u32> {
                        u32::try_from(int(k, what)?)
                            .map_err(|_| err(n, format!("{what} {} is too large", fields[k])))
                    };
                    let t_us = int(1, "time (µs)")?;
                    let channel = u8::try_from(int(2, "channel")?)
                        .map_err(|_| err(n, format!("channel {} is too large", fields[2])))?;
                    let first = Phase {
                        width_us: small(3, "first phase width (µs)")?,
                        amplitude_ua: small(4, "first phase amplitude (µA)")?,
                    };
                    let gap = small(5, "interphase gap (µs)")?;
                    let second = Phase {
                        width_us: small(6, "second phase width (µs)")?,
                        amplitude_ua: small(7, "second phase amplitude (µA)")?,
                    };
                    if first != second {
                        return Err(err(
                            n,
                            format!("unbalanced pulse (the second phase does not mirror the first): {line}"),
                        ));
                    }
                    if channel >= log.channels {
                        return Err(err(
                            n,
                            format!(
                                "pulse on channel {channel}, but the pattern has {} channels",
                                log.channels
                            ),
                        ));
                    }
                    if let Some(prev) = log.pulses.last() {
                        if t_us < prev.t_us {
                            return Err(err(
                                n,
                                format!(
                                    "pulse at {t_us} µs after one at {} µs: out of order",
                                    prev.t_us
                                ),
                            ));
                        }
                    }
                    log.pulses.push(BiphasicPulse {
                        t_us,
                        channel,
                        first,
                        interphase_gap_us: gap,
                        second,
                    });
                }
                "e" => {
                    want(8)?;
                    if !started {
                        return Err(err(n, "an event before the 'i' line".into()));
                    }
                    let t_us = fields[1].parse().map_err(|_| {
                        err(
                            n,
                            format!("time {:?} is not a whole number of µs", fields[1]),
                        )
                    })?;
                    let channel = match fields[2] {
                        "" => None,
                        c => Some(c.parse::<u8>().map_err(|_| {
                            err(n, format!("channel {c:?} is neither empty nor 0–255"))
                        })?),
                    };
                    let reason = Reason::ALL
                        .into_iter()
                        .find(|r| r.name() == fields[3])
                        .ok_or_else(|| err(n, format!("unknown event {:?}", fields[3])))?;
                    let raw = |k: usize, what: &str| -> Result<Raw> {
                        parse_raw(fields[k]).ok_or_else(|| {
                            err(
                                n,
                                format!(
                                    "{what} {:?} is not a raw value (uN, sN, mN or x + 16 hex digits)",
                                    fields[k]
                                ),
                            )
                        })
                    };
                    let event = Event {
                        t_us,
                        channel,
                        reason,
                        requested_raw: raw(4, "requested")?,
                        applied_raw: raw(5, "applied")?,
                        limit_raw: raw(6, "limit")?,
                    };
                    if fields[7] != reason.unit() {
                        return Err(err(
                            n,
                            format!(
                                "unit {:?} of a {} event, expected {:?}",
                                fields[7],
                                reason.name(),
                                reason.unit()
                            ),
                        ));
                    }
                    log.events.push(event);
                }
                "z" => {
                    want(3)?;
                    let t = match fields[1] {
                        "" => None,
                        t => Some(t.parse().map_err(|_| {
                            err(n, format!("time {t:?} is not a whole number of µs"))
                        })?),
                    };
                    log.zeroed.push((t, fields[2].to_string()));
                }
                "k" => {}
                "x" | "w" => {
                    let msg = line.get(2..).unwrap_or("").to_string();
                    if fields[0] == "x" {
                        log.messages.push(msg);
                    } else {
                        log.warnings.push(msg);
                    }
                }
                "s" => {
                    want(3)?;
                    let emitted = keyed(fields[1], "emitted")
                        .and_then(|v| v.parse().ok())
                        .ok_or_else(|| err(n, format!("malformed 's' line: {line}")))?;
                    let enabled = match fields[2] {
                        "outputs enabled" => true,
                        "outputs disabled" => false,
                        _ => return Err(err(n, format!("malformed 's' line: {line}"))),
                    };
                    log.end = Some((emitted, enabled));
                }
                "m" => {
                    want(2)?;
                    log.stack_peak_bytes = Some(
                        keyed(fields[1], "stack_peak_bytes")
                            .and_then(|v| v.parse().ok())
                            .ok_or_else(|| err(n, format!("malformed 'm' line: {line}")))?,
                    );
                }
                "q" => {
                    want(2)?;
                    log.exit_status = Some(fields[1].parse().map_err(|_| {
                        err(n, format!("exit status {:?} is not a number", fields[1]))
                    })?);
                }
                other => {
                    return Err(err(
                        n,
                        format!(
                            "unknown record {other:?} (expected i, p, e, z, k, x, w, s, m or q)"
                        ),
                    ))
                }
            }
        }
        let whole = |m: String| Error::Recording {
            origin: origin.map(|p| p.display().to_string()),
            message: m,
        };
        if !started {
            return Err(whole(match log.messages.first() {
                Some(m) => format!("the firmware played nothing: {m}"),
                None => "no 'i' line: not a firmware log, or the pattern was not accepted".into(),
            }));
        }
        if let Some((emitted, _)) = log.end {
            if emitted != log.pulses.len() as u64 {
                return Err(whole(format!(
                    "the 's' line says {emitted} pulses were emitted, the log has {}: lines are missing",
                    log.pulses.len()
                )));
            }
        }
        Ok(log)
    }

    /// Reads and parses the log at `path`.
    pub fn read(path: &Path) -> Result<Self> {
        Self::parse(&crate::io::read_text(path)?, Some(path))
    }

    /// The recording: `/stim/pulses` and `/safety/events` as `pattern supervise
    /// --record` writes them (`muscles` names the channels, index = channel; empty:
    /// `channel<N>`), the rest in the metadata.
    pub fn to_recorder(&self, muscles: &[String]) -> Result<Recorder> {
        if !muscles.is_empty() && muscles.len() != usize::from(self.channels) {
            return Err(Error::Recording {
                origin: None,
                message: format!(
                    "the pattern has {} channels, the log's 'i' line says {}",
                    muscles.len(),
                    self.channels
                ),
            });
        }
        let mut rec = Recorder::new("record convert-firmware")?;
        rec.set_metadata("tick_us", &self.tick_us.to_string());
        rec.set_metadata("firmware_channels", &self.channels.to_string());
        rec.set_metadata("firmware_end_us", &self.end_us.to_string());
        if let Some(q) = self.exit_status {
            rec.set_metadata("firmware_exit_status", &q.to_string());
        }
        if let Some((_, enabled)) = self.end {
            rec.set_metadata(
                "firmware_outputs_at_end",
                if enabled { "enabled" } else { "disabled" },
            );
        }
        if let Some(m) = self.stack_peak_bytes {
            rec.set_metadata("firmware_stack_peak_bytes", &m.to_string());
        }
        if !self.zeroed.is_empty() {
            let z: Vec<String> = self
                .zeroed
                .iter()
                .map(|(t, why)| match t {
                    Some(t) => format!("{t} us {why}"),
                    None => why.clone(),
                })
                .collect();
            rec.set_metadata("firmware_outputs_zeroed", &z.join("; "));
        }
        if !self.messages.is_empty() {
            rec.set_metadata("firmware_messages", &self.messages.join("; "));
        }
        if !self.warnings.is_empty() {
            rec.set_metadata("firmware_warnings", &self.warnings.join("; "));
        }
        record_pulses(&mut rec, &self.pulses, muscles)?;
        record_events(&mut rec, &self.events)?;
        Ok(rec)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const LOG: &str = "i,channels 2,end_us 2000000,tick_us 1000\n\
k,0,3fc90fdb,00000000,00000000,00000000\n\
p,0,0,100,10000,100,100,10000\n\
e,0,0,amplitude_rate_limited,m70000,m10000,m10000,mA\n\
p,1100,1,100,10000,100,100,10000\n\
e,1100,,watchdog_trip,u5000,u0,u4000,us\n\
e,1200,1,non_finite,x7ff8000000000000,u0,u0,\n\
z,1200,watchdog\n\
s,emitted 2,outputs disabled\n\
m,stack_peak_bytes 15260\n\
q,3\n";

    #[test]
    fn every_line_is_read_exactly() {
        let l = FirmwareLog::parse(LOG, None).unwrap();
        assert_eq!((l.channels, l.end_us, l.tick_us), (2, 2_000_000, 1000));
        assert_eq!(l.pulses.len(), 2);
        assert_eq!(l.pulses[1].t_us, 1100);
        assert_eq!(l.pulses[1].channel, 1);
        assert_eq!(l.pulses[1].first.amplitude_ua, 10_000);
        assert_eq!(l.events.len(), 3);
        assert_eq!(l.events[0].reason, Reason::AmplitudeRateLimited);
        assert_eq!(l.events[0].requested(), 70.0);
        assert_eq!(l.events[1].channel, None);
        assert_eq!(l.events[1].limit(), 4000.0);
        assert!(l.events[2].requested().is_nan());
        assert_eq!(l.zeroed, vec![(Some(1200), "watchdog".to_string())]);
        assert_eq!(l.end, Some((2, false)));
        assert_eq!((l.stack_peak_bytes, l.exit_status), (Some(15260), Some(3)));
    }

    fn error_of(text: &str) -> String {
        FirmwareLog::parse(text, Some(Path::new("fw.log")))
            .unwrap_err()
            .to_string()
    }

    #[test]
    fn bad_lines_are_named() {
        let head = "i,channels 1,end_us 100,tick_us 1000\n";
        for (body, line, want) in [
            ("p,0,0,100,10000,100,90,10000\n", 2, "unbalanced pulse"),
            ("p,0,0,100,10000,100\n", 2, "6 fields, expected 8"),
            (
                "p,0,0,1x0,10000,100,100,10000\n",
                2,
                "first phase width (µs) \"1x0\"",
            ),
            (
                "p,0,3,100,10000,100,100,10000\n",
                2,
                "channel 3, but the pattern has 1",
            ),
            (
                "p,50,0,100,10000,100,100,10000\np,10,0,100,10000,100,100,10000\n",
                3,
                "out of order",
            ),
            ("e,0,0,bogus,u0,u0,u0,\n", 2, "unknown event \"bogus\""),
            ("e,0,0,width_clamped,y5,u0,u0,us\n", 2, "requested \"y5\""),
            ("e,0,0,width_clamped,u5,u0,u0,mA\n", 2, "unit \"mA\""),
            ("e,0,x,width_clamped,u5,u0,u0,us\n", 2, "channel \"x\""),
            ("y,1\n", 2, "unknown record \"y\""),
        ] {
            let e = error_of(&format!("{head}{body}"));
            assert!(e.contains("fw.log"), "{e}");
            assert!(e.contains(&format!("line {line}: ")), "{body}: {e}");
            assert!(e.contains(want), "{body}: {e}");
        }
        let e = error_of("p,0,0,100,10000,100,100,10000\n");
        assert!(e.contains("line 1: a pulse before the 'i' line"), "{e}");
        let e = error_of("x,pattern refused: bad CRC\nq,2\n");
        assert!(
            e.contains("played nothing: pattern refused: bad CRC"),
            "{e}"
        );
        let e = error_of(&format!("{head}s,emitted 3,outputs enabled\n"));
        assert!(
            e.contains("says 3 pulses were emitted, the log has 0"),
            "{e}"
        );
    }
}
