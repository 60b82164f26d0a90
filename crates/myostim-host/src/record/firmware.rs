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

use myostim_core::safety::{
    Event, Limits, Raw, Reason, CURRENT_CEILING_UA, MAX_CHANNELS, WIDTH_CEILING_US,
};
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
    /// The log line (1-based) of each pulse, for [`FirmwareLog::check_limits`]'s errors.
    pub pulse_lines: Vec<usize>,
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

/// A whole number written as the firmware writes it: decimal digits only (no sign, no
/// spaces, no leading zero but for 0 itself).
fn whole(text: &str) -> Option<u64> {
    let digits = !text.is_empty() && text.bytes().all(|b| b.is_ascii_digit());
    if !digits || (text.len() > 1 && text.starts_with('0')) {
        return None;
    }
    text.parse().ok()
}

/// A signed whole number: [`whole`] with an optional `-`.
fn signed(text: &str) -> Option<i64> {
    match text.strip_prefix('-') {
        Some(rest) if rest != "0" => whole(rest).and_then(|v| i64::try_from(-i128::from(v)).ok()),
        Some(_) => None,
        None => whole(text).and_then(|v| i64::try_from(v).ok()),
    }
}

/// `n` hexadecimal digits (lower case, as the firmware's `{:0nx}` writes them).
fn hex(text: &str, n: usize) -> Option<u64> {
    let ok = text.len() == n
        && text
            .bytes()
            .all(|b| b.is_ascii_digit() || (b'a'..=b'f').contains(&b));
    if ok {
        u64::from_str_radix(text, 16).ok()
    } else {
        None
    }
}

fn parse_raw(text: &str) -> Option<Raw> {
    let (tag, rest) = (text.get(..1)?, text.get(1..)?);
    match tag {
        "u" => whole(rest).map(Raw::Unsigned),
        "s" => signed(rest).map(Raw::Signed),
        "m" => whole(rest).map(Raw::Milli),
        "x" => hex(rest, 16).map(|b| Raw::Real(f64::from_bits(b))),
        _ => None,
    }
}

/// `key value` of an `i`/`s`/`m` field, e.g. `channels 2`.
fn keyed<'a>(field: &'a str, key: &str) -> Option<&'a str> {
    field.strip_prefix(key)?.strip_prefix(' ')
}

/// What may come next in a log: the firmware writes `x` lines (and nothing else) before
/// `i`; then pulses, events, observer states, outputs zeroed, warnings and messages; then
/// `s`; then `m` and `q`, `q` last. A panic writes `z,,panic`, `x` and `q` at any point.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
enum Stage {
    BeforeStart,
    Playing,
    Ended,
    Panicked,
    Exited,
}

impl FirmwareLog {
    /// Parses a log strictly; `origin` names it in errors, which give the line (1-based)
    /// and the problem. Every field of every line is read as the firmware writes it
    /// (docs/firmware.md, "The log"): whole numbers as decimal digits, observer states
    /// and event values as hexadecimal bits, the lines in the firmware's order (`x` lines
    /// only before `i`; `s` once, after the play, then only `m` and `q`; `q` last), and
    /// the `s` line required unless the firmware panicked (`z,,panic`). The pulses are
    /// not checked against limits here: see [`FirmwareLog::check_limits`].
    pub fn parse(text: &str, origin: Option<&Path>) -> Result<Self> {
        let err = |line: usize, m: String| Error::Recording {
            origin: origin.map(|p| p.display().to_string()),
            message: format!("line {line}: {m}"),
        };
        let mut log = FirmwareLog::default();
        let mut stage = Stage::BeforeStart;
        for (i, raw_line) in text.lines().enumerate() {
            let n = i + 1;
            let line = raw_line.trim_end_matches('\r');
            if line.is_empty() {
                continue;
            }
            let fields: Vec<&str> = line.split(',').collect();
            let kind = fields[0];
            let want = |k: usize| -> Result<()> {
                if fields.len() == k {
                    Ok(())
                } else {
                    Err(err(
                        n,
                        format!(
                            "'{kind}' line with {} fields, expected {k}: {line}",
                            fields.len()
                        ),
                    ))
                }
            };
            let int = |k: usize, what: &str| -> Result<u64> {
                whole(fields[k])
                    .ok_or_else(|| err(n, format!("{what} {:?} is not a whole number", fields[k])))
            };
            let small = |k: usize, what: &str| -> Result<u32> {
                u32::try_from(int(k, what)?)
                    .map_err(|_| err(n, format!("{what} {} is too large", fields[k])))
            };
            // Where each kind of line may come.
            let allowed = match kind {
                "x" => stage != Stage::Exited,
                "i" => stage == Stage::BeforeStart,
                "p" | "e" | "k" | "w" | "s" => stage == Stage::Playing,
                "z" => {
                    stage == Stage::Playing
                        || (stage < Stage::Panicked && fields.get(1) == Some(&""))
                }
                "m" => stage == Stage::Ended || stage == Stage::BeforeStart,
                "q" => stage != Stage::Exited,
                _ => true,
            };
            if !allowed {
                let why = match stage {
                    Stage::BeforeStart => "before the 'i' line".to_string(),
                    Stage::Playing => "before the 's' line".to_string(),
                    Stage::Ended => "after the 's' line".to_string(),
                    Stage::Panicked => "after the panic".to_string(),
                    Stage::Exited => "after the 'q' line".to_string(),
                };
                let what = match kind {
                    "i" => "a second 'i' line".to_string(),
                    "p" => "a pulse".to_string(),
                    "e" => "an event".to_string(),
                    "s" if stage == Stage::Ended => "a second 's' line".to_string(),
                    k => format!("a '{k}' line"),
                };
                return Err(err(n, format!("{what} {why}")));
            }
            match kind {
                "i" => {
                    want(4)?;
                    let bad = || err(n, format!("malformed 'i' line: {line}"));
                    log.channels = keyed(fields[1], "channels")
                        .and_then(whole)
                        .and_then(|c| u8::try_from(c).ok())
                        .ok_or_else(bad)?;
                    log.end_us = keyed(fields[2], "end_us").and_then(whole).ok_or_else(bad)?;
                    log.tick_us = keyed(fields[3], "tick_us")
                        .and_then(whole)
                        .ok_or_else(bad)?;
                    if log.channels == 0 || usize::from(log.channels) > MAX_CHANNELS {
                        return Err(err(
                            n,
                            format!(
                                "{} channels: a pattern has 1 to {MAX_CHANNELS}",
                                log.channels
                            ),
                        ));
                    }
                    if log.tick_us == 0 {
                        return Err(err(n, "tick_us 0: the tick must be at least 1 µs".into()));
                    }
                    stage = Stage::Playing;
                }
                "p" => {
                    want(8)?;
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
                    log.pulse_lines.push(n);
                }
                "e" => {
                    want(8)?;
                    let t_us = whole(fields[1]).ok_or_else(|| {
                        err(
                            n,
                            format!("time {:?} is not a whole number of µs", fields[1]),
                        )
                    })?;
                    let channel =
                        match fields[2] {
                            "" => None,
                            c => Some(whole(c).and_then(|c| u8::try_from(c).ok()).ok_or_else(
                                || err(n, format!("channel {c:?} is neither empty nor 0–255")),
                            )?),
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
                    if let Some(prev) = log.events.last() {
                        if t_us < prev.t_us {
                            return Err(err(
                                n,
                                format!(
                                    "event at {t_us} µs after one at {} µs: out of order",
                                    prev.t_us
                                ),
                            ));
                        }
                    }
                    log.events.push(event);
                }
                "z" => {
                    want(3)?;
                    let t = match fields[1] {
                        "" => None,
                        t => Some(whole(t).ok_or_else(|| {
                            err(n, format!("time {t:?} is not a whole number of µs"))
                        })?),
                    };
                    match (t, fields[2]) {
                        (Some(_), "watchdog" | "estop") => {}
                        (None, "panic") => stage = Stage::Panicked,
                        (_, why) => {
                            return Err(err(
                                n,
                                format!(
                                    "outputs zeroed for {why:?}: expected z,T,watchdog, z,T,estop or z,,panic"
                                ),
                            ))
                        }
                    }
                    log.zeroed.push((t, fields[2].to_string()));
                }
                "k" => {
                    want(6)?;
                    int(1, "observer time (µs)")?;
                    for (k, what) in [
                        (2, "angle"),
                        (3, "angular velocity"),
                        (4, "quadriceps force"),
                        (5, "hamstrings force"),
                    ] {
                        hex(fields[k], 8).ok_or_else(|| {
                            err(
                                n,
                                format!(
                                    "observer {what} {:?} is not 8 hexadecimal digits (f32 bits)",
                                    fields[k]
                                ),
                            )
                        })?;
                    }
                }
                "x" | "w" => {
                    if fields.len() < 2 {
                        return Err(err(n, format!("'{kind}' line without a message")));
                    }
                    let msg = line.get(2..).unwrap_or("").to_string();
                    if kind == "x" {
                        log.messages.push(msg);
                    } else {
                        log.warnings.push(msg);
                    }
                }
                "s" => {
                    want(3)?;
                    let emitted = keyed(fields[1], "emitted")
                        .and_then(whole)
                        .ok_or_else(|| err(n, format!("malformed 's' line: {line}")))?;
                    let enabled = match fields[2] {
                        "outputs enabled" => true,
                        "outputs disabled" => false,
                        _ => return Err(err(n, format!("malformed 's' line: {line}"))),
                    };
                    log.end = Some((emitted, enabled));
                    stage = Stage::Ended;
                }
                "m" => {
                    want(2)?;
                    if log.stack_peak_bytes.is_some() {
                        return Err(err(n, "a second 'm' line".into()));
                    }
                    log.stack_peak_bytes = Some(
                        keyed(fields[1], "stack_peak_bytes")
                            .and_then(whole)
                            .ok_or_else(|| err(n, format!("malformed 'm' line: {line}")))?,
                    );
                }
                "q" => {
                    want(2)?;
                    log.exit_status = Some(signed(fields[1]).ok_or_else(|| {
                        err(n, format!("exit status {:?} is not a number", fields[1]))
                    })?);
                    stage = Stage::Exited;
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
        let whole_err = |m: String| Error::Recording {
            origin: origin.map(|p| p.display().to_string()),
            message: m,
        };
        if log.channels == 0 {
            return Err(whole_err(match log.messages.first() {
                Some(m) => format!("the firmware played nothing: {m}"),
                None => "no 'i' line: not a firmware log, or the pattern was not accepted".into(),
            }));
        }
        let panicked = log.zeroed.iter().any(|(t, _)| t.is_none());
        match log.end {
            Some((emitted, _)) if emitted != log.pulses.len() as u64 => {
                return Err(whole_err(format!(
                    "the 's' line says {emitted} pulses were emitted, the log has {}: lines are missing",
                    log.pulses.len()
                )));
            }
            None if !panicked => {
                return Err(whole_err(
                    "no 's' line (the end of the run): the log is cut short".into(),
                ));
            }
            _ => {}
        }
        Ok(log)
    }

    /// Reads and parses the log at `path`.
    pub fn read(path: &Path) -> Result<Self> {
        Self::parse(&crate::io::read_text(path)?, Some(path))
    }

    /// Re-checks every pulse of the log against `limits` (the device's limits, tightened
    /// by those the pattern carries: what the firmware played within), independently of
    /// the supervisor that emitted them, in integer units: the channel in use; width and
    /// amplitude within the limits and the code's ceilings (420 µs, 130 mA); not empty;
    /// the interphase gap; the charge per phase and its density; the channel's minimum
    /// interval; no overlap on the output stage (with its minimum gap); no train longer
    /// than `max_train_us`; amplitude and width rising by at most their step per pulse
    /// (from zero at a train's start); the on-time within any second. The first pulse
    /// that breaks one is refused with its line, value and limit.
    pub fn check_limits(&self, limits: &Limits, origin: Option<&Path>) -> Result<()> {
        struct Last {
            t: u64,
            a: u32,
            w: u32,
            train_start: u64,
        }
        let mut last: [Option<Last>; MAX_CHANNELS] = Default::default();
        let mut on: Vec<std::collections::VecDeque<(u64, u64)>> =
            vec![Default::default(); MAX_CHANNELS];
        let mut stage_end: Option<u64> = None;
        for (k, p) in self.pulses.iter().enumerate() {
            let line = self.pulse_lines.get(k).copied().unwrap_or(0);
            let refuse = |m: String| Error::Recording {
                origin: origin.map(|o| o.display().to_string()),
                message: format!(
                    "line {line}: the pulse at {} µs on channel {} breaks the device's limits: {m}",
                    p.t_us, p.channel
                ),
            };
            let c = usize::from(p.channel);
            let lim = limits.channel(p.channel).ok_or_else(|| {
                refuse(format!("only {} channels are in use", limits.channel_count))
            })?;
            let (t, a, w, g) = (
                p.t_us,
                p.first.amplitude_ua,
                p.first.width_us,
                p.interphase_gap_us,
            );
            if p.first != p.second {
                return Err(refuse("unbalanced phases".into()));
            }
            if a == 0 || w == 0 {
                return Err(refuse(format!("an empty pulse ({a} µA, {w} µs)")));
            }
            let max_w = lim.max_phase_width_us.min(WIDTH_CEILING_US);
            if w > max_w {
                return Err(refuse(format!("phase width {w} µs above {max_w} µs")));
            }
            let max_a = lim.max_amplitude_ua.min(CURRENT_CEILING_UA);
            if a > max_a {
                return Err(refuse(format!("amplitude {a} µA above {max_a} µA")));
            }
            if g > lim.max_interphase_gap_us {
                return Err(refuse(format!(
                    "interphase gap {g} µs above {} µs",
                    lim.max_interphase_gap_us
                )));
            }
            let q = p.first.charge_pc();
            if q > lim.max_charge_pc() {
                return Err(refuse(format!(
                    "charge {q} pC per phase above {} pC (charge and charge-density limits)",
                    lim.max_charge_pc()
                )));
            }
            if let Some(end) = stage_end {
                let earliest = end.saturating_add(u64::from(limits.min_channel_gap_us));
                if t < earliest {
                    return Err(refuse(format!(
                        "it starts before {earliest} µs (the previous pulse's end {end} µs + the {} µs channel gap)",
                        limits.min_channel_gap_us
                    )));
                }
            }
            let prev = last[c].as_ref();
            if let Some(l) = prev {
                if t - l.t < u64::from(lim.min_interval_us) {
                    return Err(refuse(format!(
                        "{} µs after the channel's previous pulse, less than {} µs",
                        t - l.t,
                        lim.min_interval_us
                    )));
                }
            }
            let same_train = prev.filter(|l| t - l.t <= u64::from(lim.train_break_us));
            let train_start = same_train.map_or(t, |l| l.train_start);
            if t - train_start >= lim.max_train_us {
                return Err(refuse(format!(
                    "a train running since {train_start} µs, {} µs or more (max_train)",
                    lim.max_train_us
                )));
            }
            let (pa, pw) = same_train.map_or((0, 0), |l| (l.a, l.w));
            if a > pa.saturating_add(lim.max_amplitude_step_ua) {
                return Err(refuse(format!(
                    "amplitude {pa} → {a} µA, more than the {} µA step",
                    lim.max_amplitude_step_ua
                )));
            }
            if w > pw.saturating_add(lim.max_width_step_us) {
                return Err(refuse(format!(
                    "phase width {pw} → {w} µs, more than the {} µs step",
                    lim.max_width_step_us
                )));
            }
            let window = &mut on[c];
            while window.front().is_some_and(|&(st, _)| st + 1_000_000 <= t) {
                window.pop_front();
            }
            let this = 2 * u64::from(w);
            let total = window.iter().map(|&(_, x)| x).sum::<u64>() + this;
            if total > u64::from(lim.max_on_time_per_s_us) {
                return Err(refuse(format!(
                    "{total} µs of stimulation in the second up to it, above {} µs",
                    lim.max_on_time_per_s_us
                )));
            }
            window.push_back((t, this));
            last[c] = Some(Last {
                t,
                a,
                w,
                train_start,
            });
            stage_end = Some(p.end_us());
        }
        Ok(())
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

/// A firmware log converted: read strictly, checked against the limits it was played
/// within, and turned into a recording (see [`FirmwareLog::to_recorder`]).
#[derive(Debug)]
pub struct Converted {
    /// The log.
    pub log: FirmwareLog,
    /// The recording, not yet written.
    pub recorder: Recorder,
}

/// Reads the firmware log at `log_path` and checks every pulse against the limits the
/// firmware played within: the device's built-in limits ([`Limits::default`], as the
/// firmware is built) tightened by those the pattern carries (`pattern`, a device form
/// with embedded limits); `pattern` also names the channels. Errors name the file and
/// the line.
pub fn convert(log_path: &Path, pattern: Option<&Path>) -> Result<Converted> {
    let log = FirmwareLog::read(log_path)?;
    let (muscles, embedded) = match pattern {
        Some(p) => {
            let (pat, embedded) = crate::supervise::load_any(p)?;
            (
                pat.channels.iter().map(|c| c.muscle.clone()).collect(),
                embedded,
            )
        }
        None => (Vec::new(), None),
    };
    let device = Limits::default();
    let limits = match embedded {
        Some(e) => device.tighten(&e),
        None => device,
    };
    log.check_limits(&limits, Some(log_path))?;
    let recorder = log
        .to_recorder(&muscles)
        .map_err(|e| e.with_origin(log_path))?;
    Ok(Converted { log, recorder })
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

    #[test]
    fn every_field_and_the_order_of_lines_are_checked() {
        let head = "i,channels 1,end_us 100,tick_us 1000\n";
        let end = "s,emitted 0,outputs enabled\n";
        for (body, line, want) in [
            ("p,+5,0,100,10000,0,100,10000\n", 2, "time (µs) \"+5\""),
            ("p,05,0,100,10000,0,100,10000\n", 2, "time (µs) \"05\""),
            ("e,0,0,width_clamped,u 5,u0,u0,us\n", 2, "requested \"u 5\""),
            (
                "e,0,0,width_clamped,xABCDEF0123456789,u0,u0,us\n",
                2,
                "requested",
            ),
            (
                "k,0,3fc90fdb,0000000,00000000,00000000\n",
                2,
                "angular velocity",
            ),
            ("k,0,3fc90fdb,00000000\n", 2, "4 fields, expected 6"),
            ("z,5,boom\n", 2, "outputs zeroed for \"boom\""),
            ("z,,watchdog\n", 2, "outputs zeroed for \"watchdog\""),
            (
                "m,stack_peak_bytes 9\n",
                2,
                "a 'm' line before the 's' line",
            ),
            (
                "i,channels 1,end_us 100,tick_us 1000\n",
                2,
                "a second 'i' line",
            ),
            (
                "s,emitted 0,outputs enabled\np,0,0,100,10000,0,100,10000\n",
                3,
                "a pulse after the 's' line",
            ),
            (
                "s,emitted 0,outputs enabled\ns,emitted 0,outputs enabled\n",
                3,
                "a second 's' line",
            ),
            (
                "q,0\np,0,0,100,10000,0,100,10000\n",
                3,
                "a pulse after the 'q' line",
            ),
        ] {
            let e = error_of(&format!("{head}{body}{end}"));
            assert!(e.contains(&format!("line {line}: ")), "{body}: {e}");
            assert!(e.contains(want), "{body}: {e}");
        }
        assert!(error_of("i,channels 0,end_us 1,tick_us 1000\n").contains("0 channels"));
        assert!(error_of("i,channels 1,end_us 1,tick_us 0\n").contains("tick_us 0"));
        // The end of the run is required, unless the firmware panicked.
        let e = error_of(&format!("{head}p,0,0,100,10000,0,100,10000\n"));
        assert!(e.contains("no 's' line"), "{e}");
        FirmwareLog::parse(&format!("{head}z,,panic\nx,panic: at 0.3 s\nq,101\n"), None).unwrap();
        // Negative signed values and the extreme ones are read exactly.
        let l = FirmwareLog::parse(
            &format!("{head}e,0,0,too_soon,s-9223372036854775808,u0,u0,us\n{end}"),
            None,
        )
        .unwrap();
        assert_eq!(l.events[0].requested_raw, Raw::Signed(i64::MIN));
    }

    fn limits_error(pulses: &str) -> String {
        let n = pulses.lines().count();
        let text = format!(
            "i,channels 2,end_us 100000000,tick_us 1000\n{pulses}s,emitted {n},outputs enabled\n"
        );
        let log = FirmwareLog::parse(&text, None).unwrap();
        log.check_limits(&Limits::default(), Some(Path::new("fw.log")))
            .unwrap_err()
            .to_string()
    }

    #[test]
    fn every_pulse_is_checked_against_the_limits() {
        // Limits::default(): 100 mA, 420 µs, gap 200 µs, 5 ms interval, steps of 10 mA
        // and 100 µs, 42 µC per phase, 100 ms on-time per second, trains under 60 s.
        for (pulses, line, want) in [
            (
                "p,0,0,1000000000,10000,0,1000000000,10000\n",
                2,
                "phase width 1000000000 µs above 420 µs",
            ),
            (
                "p,0,0,100,200000,0,100,200000\n",
                2,
                "amplitude 200000 µA above 100000 µA",
            ),
            (
                "p,0,0,100,10000,900,100,10000\n",
                2,
                "interphase gap 900 µs above 200 µs",
            ),
            ("p,0,0,100,0,0,100,0\n", 2, "an empty pulse"),
            (
                "p,0,0,100,20000,0,100,20000\n",
                2,
                "amplitude 0 → 20000 µA, more than the 10000 µA step",
            ),
            ("p,0,0,200,10000,0,200,10000\n", 2, "phase width 0 → 200 µs"),
            (
                "p,0,0,100,10000,0,100,10000\np,4000,0,100,10000,0,100,10000\n",
                3,
                "4000 µs after the channel's previous pulse, less than 5000 µs",
            ),
            (
                "p,0,0,100,10000,0,100,10000\np,150,1,100,10000,0,100,10000\n",
                3,
                "starts before 300 µs (the previous pulse's end 200 µs + the 100 µs channel gap)",
            ),
            (
                "p,0,2,100,10000,0,100,10000\n",
                2,
                "pulse on channel 2, but the pattern has 2",
            ),
        ] {
            let e = if want.starts_with("pulse on channel") {
                error_of(&format!("i,channels 2,end_us 1,tick_us 1000\n{pulses}"))
            } else {
                limits_error(pulses)
            };
            assert!(e.contains(&format!("line {line}: ")), "{pulses}: {e}");
            assert!(e.contains(want), "{pulses}: {e}");
        }
        // A ramp within the steps, then a train held past 60 s (pulses 1 s apart, under
        // the train break of 1 s: one train).
        let mut ramp = String::new();
        for k in 0..=60u64 {
            ramp += &format!("p,{},0,100,10000,0,100,10000\n", k * 1_000_000);
        }
        let e = limits_error(&ramp);
        assert!(e.contains("line 62: ") && e.contains("(max_train)"), "{e}");
        // The same ramp, 59 s: accepted.
        let ok: String = ramp.lines().take(60).map(|l| format!("{l}\n")).collect();
        let text = format!(
            "i,channels 1,end_us 100000000,tick_us 1000\n{ok}s,emitted 60,outputs enabled\n"
        );
        FirmwareLog::parse(&text, None)
            .unwrap()
            .check_limits(&Limits::default(), None)
            .unwrap();
        // On-time: 420 µs phases every 5 ms ramping up are 168 ms of stimulation per
        // second, above the 100 ms allowed.
        let mut busy = String::new();
        for k in 0..200u64 {
            let w = (100 * (k + 1)).min(420);
            busy += &format!("p,{},0,{w},10000,0,{w},10000\n", k * 5000);
        }
        let e = limits_error(&busy);
        assert!(
            e.contains("of stimulation in the second up to it, above 100000 µs"),
            "{e}"
        );
    }
}
