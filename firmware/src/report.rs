//! The firmware's wording of the core's errors. The core's `Display` impls print their
//! floats with `core::fmt`'s float formatting, which is 16 KiB of code; here a value is
//! printed to 3 decimals with integer arithmetic, and everything else as the core words
//! it, so that the log still says what was wrong and where.

use core::fmt::{Display, Formatter, Result};

use myostim_core::device::DecodeError;
use myostim_core::knee::SimError;
use myostim_core::pattern::PatternError;
use myostim_core::safety::{Violation, ViolationKind};
use myostim_core::stimulator::PlayError;

/// A value to 3 decimals (display only: the data stays exact elsewhere).
struct Milli(f64);

impl Display for Milli {
    fn fmt(&self, f: &mut Formatter<'_>) -> Result {
        let x = self.0;
        if x.is_nan() || x.abs() >= 1.0e12 {
            return f.write_str(if x.is_nan() { "NaN" } else { "(huge)" });
        }
        let m = libm_round(x * 1000.0) as i64;
        let sign = if m < 0 { "-" } else { "" };
        let a = m.unsigned_abs();
        write!(f, "{sign}{}.{:03}", a / 1000, a % 1000)
    }
}

/// Round half away from zero (|x| < 2^52).
fn libm_round(x: f64) -> f64 {
    let t = x as i64 as f64; // truncation
    if (x - t).abs() >= 0.5 {
        t + if x > 0.0 { 1.0 } else { -1.0 }
    } else {
        t
    }
}

/// A pattern error, worded as the core's `Display` does.
pub struct Pattern<'e>(pub &'e PatternError);

impl Display for Pattern<'_> {
    fn fmt(&self, f: &mut Formatter<'_>) -> Result {
        use PatternError::*;
        match *self.0 {
            NoChannels => write!(f, "the pattern has no channel"),
            ZeroDuration => write!(f, "the pattern lasts 0 s"),
            EmptyChannel { channel } => write!(f, "channel {channel} has no sample"),
            FirstSampleNotAtZero { channel, start_us } => write!(
                f,
                "channel {channel}: the first sample starts at {start_us} µs, it must start at 0"
            ),
            NotIncreasing {
                channel,
                sample,
                start_us,
                previous_us,
            } => write!(
                f,
                "channel {channel}, sample {sample}: starts at {start_us} µs, not after the previous sample ({previous_us} µs)"
            ),
            StartsAfterEnd {
                channel,
                sample,
                start_us,
                end_us,
            } => write!(
                f,
                "channel {channel}, sample {sample}: starts at {start_us} µs, at or after the pattern's end ({end_us} µs)"
            ),
            PulseWidthAboveCeiling {
                channel,
                sample,
                value_us,
                ceiling_us,
            } => write!(
                f,
                "channel {channel}, sample {sample}: pulse width {} µs is above the ceiling of {} µs",
                Milli(value_us),
                Milli(ceiling_us)
            ),
            CurrentAboveDeviceMax {
                channel,
                sample,
                value_ma,
                max_ma,
            } => write!(
                f,
                "channel {channel}, sample {sample}: amplitude {} mA is above the device maximum of {} mA",
                Milli(value_ma),
                Milli(max_ma)
            ),
            BadTrainShape {
                channel,
                field,
                value,
                min,
                max,
            } => write!(
                f,
                "channel {channel}: {field} = {value} is outside the allowed range [{min}, {max}]"
            ),
            FrequencyAboveCeiling {
                channel,
                sample,
                value_hz,
                ceiling_hz,
            } => write!(
                f,
                "channel {channel}, sample {sample}: frequency {} Hz is above the ceiling of {} Hz",
                Milli(value_hz),
                Milli(ceiling_hz)
            ),
        }
    }
}

/// A violation of the limits, worded as the core's `Display` does.
pub struct Viol<'e>(pub &'e Violation);

impl Display for Viol<'_> {
    fn fmt(&self, f: &mut Formatter<'_>) -> Result {
        let v = self.0;
        if let ViolationKind::Structure(e) = &v.kind {
            return write!(f, "{}", Pattern(e));
        }
        write!(f, "channel {}", v.channel)?;
        if let Some(s) = v.sample {
            write!(f, ", sample {s}")?;
        }
        let u = v.kind.unit();
        match v.kind {
            ViolationKind::ChannelNotInUse => {
                write!(f, ": the limits allow {} channels", Milli(v.limit))
            }
            _ => write!(
                f,
                ": {} {} {u} breaks the limit of {} {u}",
                v.kind.label(),
                Milli(v.value),
                Milli(v.limit)
            ),
        }
    }
}

/// Why a device-form pattern was refused.
pub struct Decode<'e>(pub &'e DecodeError);

impl Display for Decode<'_> {
    fn fmt(&self, f: &mut Formatter<'_>) -> Result {
        match *self.0 {
            DecodeError::TooShort { len } => write!(f, "{len} bytes: too short for a pattern"),
            DecodeError::BadCrc { saved, computed } => write!(
                f,
                "bad CRC: the data says {saved:#010x}, the bytes give {computed:#010x}"
            ),
            DecodeError::BadVersion { found, expected } => {
                write!(f, "version {found}: this code reads version {expected}")
            }
            DecodeError::Malformed => write!(f, "malformed payload"),
            DecodeError::TrailingBytes { count } => write!(f, "{count} bytes after the payload"),
            DecodeError::SampleCountMismatch { declared, present } => write!(
                f,
                "the channels declare {declared} samples, {present} are present"
            ),
            DecodeError::Pattern(ref e) => write!(f, "invalid pattern: {}", Pattern(e)),
            // Integers only.
            DecodeError::Limits(ref e) => write!(f, "invalid limits: {e}"),
        }
    }
}

/// Why a pattern cannot be played.
pub struct Play<'e>(pub &'e PlayError);

impl Display for Play<'_> {
    fn fmt(&self, f: &mut Formatter<'_>) -> Result {
        match self.0 {
            PlayError::Limits(e) => write!(f, "invalid limits: {e}"),
            PlayError::Pattern { first, count } => write!(
                f,
                "the pattern breaks the limits ({count} violations; first: {})",
                Viol(first)
            ),
        }
    }
}

/// Why the knee observer stopped or did not start.
pub struct Sim<'e>(pub &'e SimError);

impl Display for Sim<'_> {
    fn fmt(&self, f: &mut Formatter<'_>) -> Result {
        match *self.0 {
            SimError::Model(_) => f.write_str("invalid model parameters"),
            SimError::Pattern(ref e) => write!(f, "invalid pattern: {}", Pattern(e)),
            SimError::NoSuchChannel { channel, channels } => {
                write!(f, "channel {channel} asked for, the pattern has {channels}")
            }
            SimError::PatternTooShort {
                pattern_end_us,
                duration_us,
            } => write!(
                f,
                "the pattern lasts {pattern_end_us} µs, shorter than the requested {duration_us} µs"
            ),
            SimError::BadStep { step_us } => {
                write!(f, "integration step {step_us} µs out of range")
            }
            SimError::BadInitialState => f.write_str("the initial angle or velocity is not finite"),
            SimError::Diverged { t_us } => {
                write!(f, "the model diverged (non-finite state) at {t_us} µs")
            }
        }
    }
}
