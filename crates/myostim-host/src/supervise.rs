//! The safety supervisor and scheduler run over a pattern on the host — exactly the
//! core code the firmware runs ([`myostim_core::stimulator`]) — plus the check of a
//! pattern against limits with every violation listed, and the device (binary) form.
//!
//! The device computes in `f32`: a pattern is converted to `f32` once, here as on the
//! way to the device, so that what the host reports is what the stimulator does.

use std::io::Write;

use myostim_core::device::{self, DevicePattern};
use myostim_core::pattern::{Channel, Pattern, Sample};
use myostim_core::safety::{
    check_pattern, Event, Limits, Reason, Supervisor, Violation, MAX_CHANNELS,
};
use myostim_core::stim::BiphasicPulse;
use myostim_core::stimulator::{self, PlayError};
use myostim_core::units::{Current, Frequency, PulseWidth};

use crate::pattern::{ChannelData, StimPattern};
use crate::{Error, Result};

/// The default tick of the player (µs), as the firmware's timer.
pub const DEFAULT_TICK_US: u32 = 1000;

/// A pattern's channels in `f32`, as the device holds them.
#[derive(Debug)]
pub struct F32Pattern {
    samples: Vec<Vec<Sample<f32>>>,
    trains: Vec<myostim_core::pattern::TrainShape>,
    end: myostim_core::units::Micros,
}

impl F32Pattern {
    /// Converts (each value rounded to the nearest `f32`).
    pub fn new(p: &StimPattern) -> Self {
        F32Pattern {
            samples: p.cast_samples::<f32>(),
            trains: p.channels.iter().map(|c| c.train).collect(),
            end: p.end,
        }
    }

    /// Runs `f` on the core's borrowed form.
    pub fn with<R>(&self, f: impl FnOnce(&Pattern<'_, f32>) -> R) -> R {
        let channels: Vec<Channel<'_, f32>> = self
            .samples
            .iter()
            .zip(&self.trains)
            .map(|(s, t)| Channel {
                samples: s,
                train: *t,
            })
            .collect();
        f(&Pattern {
            channels: &channels,
            end: self.end,
        })
    }
}

/// One way a pattern breaks the limits, with its channel's muscle and its message.
#[derive(Debug, Clone, PartialEq)]
pub struct NamedViolation {
    /// The core's finding (channel index, sample index, kind, value and limit in the
    /// kind's unit, [`myostim_core::safety::ViolationKind::unit`]).
    pub violation: Violation,
    /// The muscle of the violation's channel (`None` if the pattern has no such
    /// channel, e.g. for an empty pattern).
    pub muscle: Option<String>,
    /// The message `violations` lists (channel, sample, value, limit).
    pub message: String,
}

/// Every way the pattern breaks the limits (empty: it may be played), structured.
pub fn check(pattern: &StimPattern, limits: &Limits) -> Vec<NamedViolation> {
    let f = F32Pattern::new(pattern);
    let mut out = Vec::new();
    f.with(|p| {
        check_pattern(p, limits, |v: Violation| {
            out.push(NamedViolation {
                violation: v,
                muscle: pattern.channels.get(v.channel).map(|c| c.muscle.clone()),
                message: name_channel(&v.to_string(), v.channel, pattern),
            });
        });
    });
    out
}

/// Every way the pattern breaks the limits (empty: it may be played), with the
/// channel named by its muscle.
pub fn violations(pattern: &StimPattern, limits: &Limits) -> Vec<String> {
    check(pattern, limits)
        .into_iter()
        .map(|v| v.message)
        .collect()
}

fn name_channel(text: &str, channel: usize, pattern: &StimPattern) -> String {
    match pattern.channels.get(channel) {
        Some(c) => text.replacen(
            &format!("channel {channel}"),
            &format!("channel {channel} ('{}')", c.muscle),
            1,
        ),
        None => text.to_string(),
    }
}

/// Checks a pattern against limits: `Ok` or every violation.
pub fn validate(pattern: &StimPattern, limits: &Limits) -> Result<()> {
    let v = violations(pattern, limits);
    if v.is_empty() {
        Ok(())
    } else {
        Err(Error::Violations {
            origin: None,
            violations: v,
        })
    }
}

/// What a supervised run emitted.
#[derive(Debug, Clone)]
pub struct Supervised {
    /// Every pulse that left the supervisor, in time order.
    pub pulses: Vec<BiphasicPulse>,
    /// Every clamp, refusal and trip, in order.
    pub events: Vec<Event>,
    /// The supervisor at the end (its counters).
    pub supervisor: Supervisor,
}

/// Plays the pattern through the core's scheduler and supervisor with a simulated
/// clock of `tick_us` (the watchdog fed at every tick). A pattern that breaks the
/// limits is refused whole, with every violation listed.
pub fn supervise(pattern: &StimPattern, limits: &Limits, tick_us: u32) -> Result<Supervised> {
    if tick_us == 0 {
        return Err(Error::Settings(
            "player tick 0 µs: it must be at least 1 µs".into(),
        ));
    }
    validate(pattern, limits)?;
    let f = F32Pattern::new(pattern);
    let mut pulses = Vec::new();
    let mut events = Vec::new();
    // Reported in pattern milliseconds, at each pulse.
    let task =
        crate::progress::Task::start("supervising", (pattern.duration_s() * 1000.0) as u64, "ms");
    let supervisor = f
        .with(|p| {
            stimulator::play(
                p,
                *limits,
                tick_us,
                |x| {
                    pulses.push(*x);
                    task.set(x.t_us / 1000);
                },
                |e| events.push(*e),
            )
        })
        .map_err(|e: PlayError| Error::Violations {
            origin: None,
            violations: vec![e.to_string()],
        })?;
    Ok(Supervised {
        pulses,
        events,
        supervisor,
    })
}

/// The CSV header of a pulse list.
pub const PULSES_HEADER: &str =
    "t_us,channel,phase_width_us,interphase_gap_us,amplitude_mA,charge_nC";
/// The CSV header of an event list.
pub const EVENTS_HEADER: &str = "t_us,channel,event,requested,applied,limit,unit";

/// Writes pulses as CSV (exact: integers, and mA and nC as exact decimals).
pub fn write_pulses_csv(pulses: &[BiphasicPulse], w: &mut dyn Write) -> std::io::Result<()> {
    writeln!(w, "{PULSES_HEADER}")?;
    for p in pulses {
        let a = p.first.amplitude_ua;
        let q = p.charge_pc();
        writeln!(
            w,
            "{},{},{},{},{}.{:03},{}.{:03}",
            p.t_us,
            p.channel,
            p.first.width_us,
            p.interphase_gap_us,
            a / 1000,
            a % 1000,
            q / 1000,
            q % 1000
        )?;
    }
    Ok(())
}

/// Writes events as CSV (`channel` empty for device-wide events).
pub fn write_events_csv(events: &[Event], w: &mut dyn Write) -> std::io::Result<()> {
    writeln!(w, "{EVENTS_HEADER}")?;
    for e in events {
        let ch = e.channel.map(|c| c.to_string()).unwrap_or_default();
        writeln!(
            w,
            "{},{},{},{},{},{},{}",
            e.t_us,
            ch,
            e.reason.name(),
            e.requested(),
            e.applied(),
            e.limit(),
            e.reason.unit()
        )?;
    }
    Ok(())
}

/// The event counts of a run: (channel or `None`, reason, count), non-zero ones only.
pub fn counts(s: &Supervisor) -> Vec<(Option<u8>, Reason, u32)> {
    let mut out = Vec::new();
    for ch in (0..MAX_CHANNELS as u8).map(Some).chain([None]) {
        for r in Reason::ALL {
            let n = s.count(ch, r);
            if n > 0 {
                out.push((ch, r, n));
            }
        }
    }
    out
}

/// The device form of a pattern and the limits it was made for.
pub fn encode(pattern: &StimPattern, limits: Option<&Limits>) -> Result<Vec<u8>> {
    let f = F32Pattern::new(pattern);
    let dp = f
        .with(|p| DevicePattern::from_pattern(p, limits.copied()))
        .map_err(|e| Error::Device {
            origin: None,
            message: e.to_string(),
        })?;
    let mut buf = vec![0u8; 64 + 32 * dp.samples.len() + 512];
    let n = device::encode(&dp, &mut buf).map_err(|e| Error::Device {
        origin: None,
        message: e.to_string(),
    })?;
    buf.truncate(n);
    Ok(buf)
}

/// Decodes and validates the device form. The channels are named `channel0`, … (the
/// device form carries no muscle names); values are the `f32` the device holds.
pub fn decode(bytes: &[u8]) -> Result<(StimPattern, Option<Limits>)> {
    let dp = device::decode(bytes).map_err(|e| Error::Device {
        origin: None,
        message: e.to_string(),
    })?;
    let channels = dp
        .core_channels()
        .iter()
        .enumerate()
        .map(|(i, c)| ChannelData {
            muscle: format!("channel{i}"),
            samples: c
                .samples
                .iter()
                .map(|s| Sample {
                    start: s.start,
                    pulse_width: PulseWidth::new(f64::from(s.pulse_width.us()))
                        .unwrap_or(PulseWidth::zero()),
                    amplitude: Current::new(f64::from(s.amplitude.ma())).unwrap_or(Current::zero()),
                    frequency: Frequency::new(f64::from(s.frequency.hz()))
                        .unwrap_or(Frequency::zero()),
                })
                .collect(),
            train: c.train,
        })
        .collect();
    let p = StimPattern {
        end: dp.end,
        channels,
    };
    // Bytes that pass the core's checks but not the host's are still device bytes
    // rejected whole.
    p.validate().map_err(|e| Error::Device {
        origin: None,
        message: e.to_string(),
    })?;
    Ok((p, dp.limits))
}

/// Whether a pattern file's bytes are text (JSON, perhaps malformed) rather than the
/// device form: UTF-8 without control characters other than whitespace. The device
/// form starts with its version byte (1), a control character, so it is never text.
fn is_text(bytes: &[u8]) -> bool {
    std::str::from_utf8(bytes).is_ok_and(|t| {
        !t.chars()
            .any(|c| c.is_control() && !c.is_ascii_whitespace())
    })
}

/// Reads a pattern file in either form: JSON (text starting with `{`) or device bytes.
/// Text that is not a JSON object (`[…]`, an empty file, a typo before the `{`) is
/// reported as malformed JSON, with the parser's line and column, not as device bytes.
pub fn load_any(path: &std::path::Path) -> Result<(StimPattern, Option<Limits>)> {
    let bytes = std::fs::read(path).map_err(|error| Error::Io {
        action: "cannot read",
        path: path.to_path_buf(),
        error,
    })?;
    let is_json = bytes.iter().find(|b| !b.is_ascii_whitespace()) == Some(&b'{') || is_text(&bytes);
    if is_json {
        let text = String::from_utf8(bytes).map_err(|_| Error::PatternSyntax {
            origin: Some(path.display().to_string()),
            message: "not UTF-8 text".into(),
        })?;
        let p = StimPattern::from_json(&text).map_err(|e| e.with_origin(path))?;
        Ok((p, None))
    } else {
        decode(&bytes).map_err(|e| e.with_origin(path))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::simulate::Ramp;

    #[test]
    fn text_that_is_not_a_json_object_is_bad_json_not_a_device_form() {
        let dir = std::env::temp_dir().join(format!("myostim-sniff-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let json = Ramp::demo().to_pattern().unwrap().to_json();
        for (name, text) in [
            ("array.json", "[1, 2, 3]".to_string()),
            ("empty.json", String::new()),
            ("typo.json", format!("x{json}")),
            ("string.json", "\"pattern\"".to_string()),
        ] {
            let p = dir.join(name);
            std::fs::write(&p, text).unwrap();
            let e = load_any(&p).unwrap_err();
            assert!(matches!(e, Error::PatternSyntax { .. }), "{name}: {e:?}");
            let m = e.to_string();
            assert!(m.contains(name) && m.contains("line 1"), "{name}: {m}");
            assert!(!m.contains("CRC") && !m.contains("device"), "{name}: {m}");
        }
        // The device form is still read as such, and a corrupted one is a device error.
        let mut bytes = encode(&Ramp::demo().to_pattern().unwrap(), None).unwrap();
        let p = dir.join("p.bin");
        std::fs::write(&p, &bytes).unwrap();
        load_any(&p).unwrap();
        let last = bytes.len() - 1;
        bytes[last] ^= 1;
        std::fs::write(&p, &bytes).unwrap();
        assert!(matches!(load_any(&p).unwrap_err(), Error::Device { .. }));
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn demo_pattern_supervised_ramps_and_balances() {
        let p = Ramp::demo().to_pattern().unwrap();
        let r = supervise(&p, &Limits::default(), DEFAULT_TICK_US).unwrap();
        assert_eq!(r.pulses.len(), 60);
        // 40 mA ramps up in 10 mA steps over the first pulses (rate limit).
        let amps: Vec<u32> = r
            .pulses
            .iter()
            .take(5)
            .map(|p| p.first.amplitude_ua)
            .collect();
        assert_eq!(amps, vec![10_000, 20_000, 30_000, 40_000, 40_000]);
        assert!(r
            .pulses
            .iter()
            .all(|p| p.is_balanced() && p.first.width_us <= 420));
        assert_eq!(r.supervisor.count(Some(0), Reason::AmplitudeRateLimited), 3);
    }

    #[test]
    fn encode_decode_round_trip_in_f32() {
        let p = Ramp::demo().to_pattern().unwrap();
        let bytes = encode(&p, Some(&Limits::default())).unwrap();
        let (q, l) = decode(&bytes).unwrap();
        assert_eq!(l, Some(Limits::default()));
        assert_eq!(q.end, p.end);
        assert_eq!(q.channels[0].samples, p.channels[0].samples); // values exact in f32
                                                                  // Same pulses from either form.
        let a = supervise(&p, &Limits::default(), 1000).unwrap().pulses;
        let b = supervise(&q, &Limits::default(), 1000).unwrap().pulses;
        assert_eq!(a, b);
    }

    #[test]
    fn every_violation_is_listed() {
        let text = r#"{"format": "myostim-pattern", "version": 1, "duration_s": 1.0,
            "channels": [{"muscle": "quadriceps", "t_s": [0, 0.5], "pulse_width_us": [300, 410],
                          "amplitude_mA": [120, 50], "frequency_Hz": [20, 150]}]}"#;
        let p = StimPattern::from_json(text).unwrap();
        let v = violations(&p, &Limits::default());
        assert_eq!(v.len(), 2, "{v:?}"); // 120 mA and 150 Hz (charge 120 mA × 300 µs = 36 µC is within 42)
        assert!(v
            .iter()
            .any(|s| s.contains("sample 0") && s.contains("amplitude 120")));
        assert!(v
            .iter()
            .any(|s| s.contains("sample 1") && s.contains("frequency 150")));
        assert!(supervise(&p, &Limits::default(), 1000).is_err());
        let c = check(&p, &Limits::default());
        let found: Vec<_> = c
            .iter()
            .map(|n| {
                (
                    n.violation.channel,
                    n.violation.sample,
                    n.violation.kind.name(),
                    n.violation.value,
                    n.violation.limit,
                    n.muscle.as_deref(),
                )
            })
            .collect();
        assert_eq!(
            found,
            vec![
                (0, Some(0), "amplitude", 120.0, 100.0, Some("quadriceps")),
                (
                    0,
                    Some(1),
                    "frequency_high",
                    150.0,
                    100.0,
                    Some("quadriceps")
                ),
            ]
        );
        assert_eq!(c.iter().map(|n| n.message.clone()).collect::<Vec<_>>(), v);
    }
}
