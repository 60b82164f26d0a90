//! The check of a whole pattern against limits before it plays.

use super::limits::{ChannelLimits, Limits, MAX_CHANNELS};
use super::supervisor::ua_to_ma;
use crate::pattern::{Pattern, PatternError, Sample};
use crate::stim::quantize;
use crate::Real;

/// One way a pattern breaks the limits (see [`check_pattern`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Violation {
    /// Channel index.
    pub channel: usize,
    /// Sample index, when the violation is a sample's.
    pub sample: Option<usize>,
    /// What is wrong.
    pub kind: ViolationKind,
    /// The value found (unit: [`ViolationKind::unit`]).
    pub value: f64,
    /// The limit it breaks (same unit).
    pub limit: f64,
}

/// What a [`Violation`] is about.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ViolationKind {
    /// The pattern's own structure or the code's ceilings ([`PatternError`]).
    Structure(PatternError),
    /// More channels than the limits allow.
    ChannelNotInUse,
    /// Pulse width above the channel's maximum (µs).
    PulseWidth,
    /// Amplitude above the channel's maximum (mA).
    Amplitude,
    /// Frequency above the channel's maximum (Hz).
    FrequencyHigh,
    /// Frequency of an active sample below the channel's minimum (Hz).
    FrequencyLow,
    /// Charge per phase above the channel's charge or charge-density limit (nC).
    Charge,
    /// Interphase gap above the channel's maximum (µs).
    InterphaseGap,
    /// Pulses of a burst closer than the channel's minimum interval (µs).
    BurstSpacing,
    /// A burst that does not fit in the sample's period (µs).
    BurstTooLong,
}

impl ViolationKind {
    /// A stable snake_case name.
    pub fn name(&self) -> &'static str {
        match self {
            ViolationKind::Structure(_) => "structure",
            ViolationKind::ChannelNotInUse => "channel_not_in_use",
            ViolationKind::PulseWidth => "pulse_width",
            ViolationKind::Amplitude => "amplitude",
            ViolationKind::FrequencyHigh => "frequency_high",
            ViolationKind::FrequencyLow => "frequency_low",
            ViolationKind::Charge => "charge",
            ViolationKind::InterphaseGap => "interphase_gap",
            ViolationKind::BurstSpacing => "burst_spacing",
            ViolationKind::BurstTooLong => "burst_too_long",
        }
    }

    /// Words for messages.
    pub fn label(&self) -> &'static str {
        match self {
            ViolationKind::Structure(_) => "structure",
            ViolationKind::ChannelNotInUse => "channel not in use",
            ViolationKind::PulseWidth => "pulse width",
            ViolationKind::Amplitude => "amplitude",
            ViolationKind::FrequencyHigh => "frequency",
            ViolationKind::FrequencyLow => "frequency",
            ViolationKind::Charge => "charge per phase",
            ViolationKind::InterphaseGap => "interphase gap",
            ViolationKind::BurstSpacing => "burst spacing",
            ViolationKind::BurstTooLong => "burst length",
        }
    }

    /// The unit of the value and the limit.
    pub fn unit(&self) -> &'static str {
        match self {
            ViolationKind::PulseWidth
            | ViolationKind::InterphaseGap
            | ViolationKind::BurstSpacing
            | ViolationKind::BurstTooLong => "us",
            ViolationKind::Amplitude => "mA",
            ViolationKind::FrequencyHigh | ViolationKind::FrequencyLow => "Hz",
            ViolationKind::Charge => "nC",
            ViolationKind::Structure(_) | ViolationKind::ChannelNotInUse => "",
        }
    }
}

impl core::fmt::Display for Violation {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        if let ViolationKind::Structure(e) = self.kind {
            return write!(f, "{e}");
        }
        write!(f, "channel {}", self.channel)?;
        if let Some(s) = self.sample {
            write!(f, ", sample {s}")?;
        }
        let u = self.kind.unit();
        match self.kind {
            ViolationKind::ChannelNotInUse => {
                write!(f, ": the limits allow {} channels", self.limit)
            }
            _ => write!(
                f,
                ": {} {} {u} breaks the limit of {} {u}",
                self.kind.label(),
                self.value,
                self.limit
            ),
        }
    }
}

fn check_sample<T: Real>(
    channel: usize,
    sample: usize,
    s: &Sample<T>,
    lim: &ChannelLimits,
    shape: &crate::pattern::TrainShape,
    report: &mut impl FnMut(Violation),
) -> usize {
    let mut n = 0;
    let mut v = |kind, value: f64, limit: f64| {
        report(Violation {
            channel,
            sample: Some(sample),
            kind,
            value,
            limit,
        });
        n += 1;
    };
    if !s.is_active() {
        return 0;
    }
    let pw = s.pulse_width.us().to_f64();
    let amp = s.amplitude.ma().to_f64();
    let hz = s.frequency.hz().to_f64();
    let w = quantize(s.pulse_width.us(), 1.0).unwrap_or(u32::MAX);
    let a = quantize(s.amplitude.ma(), 1000.0).unwrap_or(u32::MAX);
    if w > lim.max_phase_width_us {
        v(
            ViolationKind::PulseWidth,
            pw,
            f64::from(lim.max_phase_width_us),
        );
    }
    if a > lim.max_amplitude_ua {
        v(
            ViolationKind::Amplitude,
            amp,
            ua_to_ma(lim.max_amplitude_ua),
        );
    }
    let mhz = libm::round(hz * 1000.0);
    if mhz > f64::from(lim.max_frequency_mhz) {
        v(
            ViolationKind::FrequencyHigh,
            hz,
            f64::from(lim.max_frequency_mhz) / 1000.0,
        );
    }
    if mhz < f64::from(lim.min_frequency_mhz) {
        v(
            ViolationKind::FrequencyLow,
            hz,
            f64::from(lim.min_frequency_mhz) / 1000.0,
        );
    }
    let charge_pc = u64::from(a) * u64::from(w);
    if charge_pc > lim.max_charge_pc() {
        v(
            ViolationKind::Charge,
            charge_pc as f64 / 1000.0,
            lim.max_charge_pc() as f64 / 1000.0,
        );
    }
    if shape.burst > 1 {
        let span = u64::from(shape.burst - 1) * u64::from(shape.burst_spacing_us);
        if let Some(period) = s.frequency.period_us() {
            if span + u64::from(lim.min_interval_us) > period {
                v(
                    ViolationKind::BurstTooLong,
                    span as f64,
                    period as f64 - f64::from(lim.min_interval_us),
                );
            }
        }
    }
    n
}

/// Checks a pattern against limits, calling `report` for **every** violation found
/// (structure, channels, each sample's width, amplitude, frequency and charge, and the
/// train shape). Returns how many there were; a pattern with any is played not at all.
pub fn check_pattern<T: Real>(
    pattern: &Pattern<'_, T>,
    limits: &Limits,
    mut report: impl FnMut(Violation),
) -> usize {
    let mut n = 0;
    let structure = |channel: usize, e: PatternError, report: &mut dyn FnMut(Violation)| {
        report(Violation {
            channel,
            sample: None,
            kind: ViolationKind::Structure(e),
            value: 0.0,
            limit: 0.0,
        });
    };
    if pattern.channels.is_empty() {
        structure(0, PatternError::NoChannels, &mut report);
        return 1;
    }
    if pattern.end.0 == 0 {
        structure(0, PatternError::ZeroDuration, &mut report);
        n += 1;
    }
    for (ci, c) in pattern.channels.iter().enumerate() {
        if let Err(e) = c.validate(ci, pattern.end) {
            structure(ci, e, &mut report);
            n += 1;
        }
        let Some(lim) = limits
            .channel(ci.min(255) as u8)
            .filter(|_| ci < MAX_CHANNELS)
        else {
            report(Violation {
                channel: ci,
                sample: None,
                kind: ViolationKind::ChannelNotInUse,
                value: ci as f64,
                limit: f64::from(limits.channel_count),
            });
            n += 1;
            continue;
        };
        if c.train.interphase_gap_us > lim.max_interphase_gap_us {
            report(Violation {
                channel: ci,
                sample: None,
                kind: ViolationKind::InterphaseGap,
                value: f64::from(c.train.interphase_gap_us),
                limit: f64::from(lim.max_interphase_gap_us),
            });
            n += 1;
        }
        if c.train.burst > 1 && c.train.burst_spacing_us < lim.min_interval_us {
            report(Violation {
                channel: ci,
                sample: None,
                kind: ViolationKind::BurstSpacing,
                value: f64::from(c.train.burst_spacing_us),
                limit: f64::from(lim.min_interval_us),
            });
            n += 1;
        }
        for (si, s) in c.samples.iter().enumerate() {
            n += check_sample(ci, si, s, lim, &c.train, &mut report);
        }
    }
    n
}
