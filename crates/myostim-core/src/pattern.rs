//! The stimulation pattern: the one input form that the simulation, the synthesis, the
//! safety supervisor and the firmware's pattern player all consume.
//!
//! A [`Pattern`] has one [`Channel`] per output (one per stimulated muscle). A channel
//! is a sequence of piecewise-constant [`Sample`]s: from its `start` until the next
//! sample's start (the last one until the pattern's `end`), the channel asks for pulses
//! of the sample's pulse width and amplitude at the sample's frequency. A sample whose
//! pulse width, amplitude or frequency is zero asks for no pulses.
//!
//! Times are integer µs ([`Micros`]) so that pulse instants are exact and identical on
//! the MCU and on the host. The pattern borrows its samples, so it needs no allocator:
//! the firmware decodes into fixed buffers, the host borrows from its `Vec`s.
//!
//! ## Pulse timing ([`PulseTimes`])
//!
//! * The first pulse of a channel is at the start of its first active sample.
//! * After a pulse at `t` the next is due at `t + period`, `period` being that of the
//!   sample in force at `t` (rounded to whole µs); a stimulator sets its period at each
//!   pulse, so a frequency change takes effect from the next pulse on.
//! * A pulse that falls in an inactive sample is not emitted; the next active sample
//!   then starts its train at its own start.
//! * A *train* is a run of pulses without a pause (each at exactly the previous one's
//!   period). With a [`TrainShape`] of `burst` 2 or 3 each pulse of the train becomes a
//!   doublet or triplet (pulses `burst_spacing_us` apart, 5 ms by default, as
//!   commercial stimulators do); with `ramp_up_pulses = n` the amplitude of the train's
//!   k-th pulse group (k ≤ n) is scaled by k/(n + 1), and with `ramp_down_pulses = m`
//!   the last m groups of a train are scaled down the same way (the pattern is known
//!   ahead, so the player looks ahead to the train's end).

use crate::units::{
    Current, Frequency, Micros, PulseWidth, DEVICE_MAX_CURRENT_MA, FREQUENCY_CEILING_HZ,
    PULSE_WIDTH_CEILING_US,
};
use crate::Real;

/// One piecewise-constant stimulation sample of a channel.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(bound(
    serialize = "T: serde::Serialize",
    deserialize = "T: Real + serde::Deserialize<'de>"
))]
pub struct Sample<T = f64> {
    /// When the sample takes effect (µs since the pattern's start).
    pub start: Micros,
    /// Pulse width of each phase (µs).
    pub pulse_width: PulseWidth<T>,
    /// Current amplitude (mA).
    pub amplitude: Current<T>,
    /// Pulse frequency (Hz).
    pub frequency: Frequency<T>,
}

impl<T: Real> Sample<T> {
    /// True when this sample asks for pulses (width, amplitude and frequency all > 0).
    #[inline]
    pub fn is_active(&self) -> bool {
        !self.pulse_width.is_zero() && !self.amplitude.is_zero() && !self.frequency.is_zero()
    }
}

/// The most pulses a burst may have (a triplet).
pub const MAX_BURST: u8 = 3;
/// The most pulse groups a ramp may span.
pub const MAX_RAMP_PULSES: u8 = 50;
/// The longest interphase gap a pulse may have (µs).
pub const INTERPHASE_GAP_CEILING_US: u32 = 1000;
/// The shortest spacing of the pulses of a burst (µs).
pub const MIN_BURST_SPACING_US: u32 = 1000;

/// How a channel shapes its trains: bursts, ramps and the pulses' interphase gap.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub struct TrainShape {
    /// Pulses per group: 1 (single pulses), 2 (doublets) or 3 (triplets).
    pub burst: u8,
    /// Spacing of the pulses within a group (µs); 5000 by default.
    pub burst_spacing_us: u32,
    /// Pulse groups over which a train's amplitude ramps up (0: none).
    pub ramp_up_pulses: u8,
    /// Pulse groups over which a train's amplitude ramps down at its end (0: none).
    pub ramp_down_pulses: u8,
    /// Gap between the two phases of each biphasic pulse (µs); 100 by default.
    pub interphase_gap_us: u32,
}

impl Default for TrainShape {
    fn default() -> Self {
        TrainShape {
            burst: 1,
            burst_spacing_us: 5000,
            ramp_up_pulses: 0,
            ramp_down_pulses: 0,
            interphase_gap_us: 100,
        }
    }
}

impl TrainShape {
    /// Checks the shape against the code's bounds; `channel` names it in the error.
    pub fn validate(&self, channel: usize) -> Result<(), PatternError> {
        let bad = |field, value: u64, min: u64, max: u64| {
            if value < min || value > max {
                Err(PatternError::BadTrainShape {
                    channel,
                    field,
                    value,
                    min,
                    max,
                })
            } else {
                Ok(())
            }
        };
        bad("burst", u64::from(self.burst), 1, u64::from(MAX_BURST))?;
        bad(
            "burst_spacing_us",
            u64::from(self.burst_spacing_us),
            u64::from(MIN_BURST_SPACING_US),
            100_000,
        )?;
        bad(
            "ramp_up_pulses",
            u64::from(self.ramp_up_pulses),
            0,
            u64::from(MAX_RAMP_PULSES),
        )?;
        bad(
            "ramp_down_pulses",
            u64::from(self.ramp_down_pulses),
            0,
            u64::from(MAX_RAMP_PULSES),
        )?;
        bad(
            "interphase_gap_us",
            u64::from(self.interphase_gap_us),
            0,
            u64::from(INTERPHASE_GAP_CEILING_US),
        )?;
        Ok(())
    }
}

/// One output channel: its samples, in increasing order of start, the first at 0, and
/// the shape of its trains.
#[derive(Debug, Clone, Copy)]
pub struct Channel<'a, T = f64> {
    /// The samples, strictly increasing in `start`, the first starting at 0 µs.
    pub samples: &'a [Sample<T>],
    /// Bursts, ramps and interphase gap.
    pub train: TrainShape,
}

/// A whole stimulation pattern.
#[derive(Debug, Clone, Copy)]
pub struct Pattern<'a, T = f64> {
    /// One channel per output; the index is the output's number.
    pub channels: &'a [Channel<'a, T>],
    /// The end of the pattern (µs): no channel asks for anything from then on.
    pub end: Micros,
}

/// What is wrong with a pattern. Every variant names where (channel, sample index).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PatternError {
    /// The pattern has no channel.
    NoChannels,
    /// The pattern's end is at 0 µs: it lasts no time.
    ZeroDuration,
    /// A channel has no sample.
    EmptyChannel {
        /// Channel index.
        channel: usize,
    },
    /// A channel's first sample does not start at 0 µs.
    FirstSampleNotAtZero {
        /// Channel index.
        channel: usize,
        /// Its start (µs).
        start_us: u64,
    },
    /// A sample does not start strictly after the one before it.
    NotIncreasing {
        /// Channel index.
        channel: usize,
        /// Sample index.
        sample: usize,
        /// Its start (µs).
        start_us: u64,
        /// The previous sample's start (µs).
        previous_us: u64,
    },
    /// A sample starts at or after the pattern's end.
    StartsAfterEnd {
        /// Channel index.
        channel: usize,
        /// Sample index.
        sample: usize,
        /// Its start (µs).
        start_us: u64,
        /// The pattern's end (µs).
        end_us: u64,
    },
    /// A pulse width above the code's ceiling of 420 µs.
    PulseWidthAboveCeiling {
        /// Channel index.
        channel: usize,
        /// Sample index.
        sample: usize,
        /// The width asked for (µs).
        value_us: f64,
        /// The ceiling (µs).
        ceiling_us: f64,
    },
    /// An amplitude above the device's absolute maximum.
    CurrentAboveDeviceMax {
        /// Channel index.
        channel: usize,
        /// Sample index.
        sample: usize,
        /// The amplitude asked for (mA).
        value_ma: f64,
        /// The device maximum (mA).
        max_ma: f64,
    },
    /// A train-shape setting out of its bounds.
    BadTrainShape {
        /// Channel index.
        channel: usize,
        /// The setting.
        field: &'static str,
        /// Its value.
        value: u64,
        /// Smallest allowed.
        min: u64,
        /// Largest allowed.
        max: u64,
    },
    /// A frequency above the code's ceiling.
    FrequencyAboveCeiling {
        /// Channel index.
        channel: usize,
        /// Sample index.
        sample: usize,
        /// The frequency asked for (Hz).
        value_hz: f64,
        /// The ceiling (Hz).
        ceiling_hz: f64,
    },
}

impl core::error::Error for PatternError {}

impl core::fmt::Display for PatternError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        use PatternError::*;
        match *self {
            NoChannels => write!(f, "the pattern has no channel"),
            ZeroDuration => write!(f, "the pattern lasts 0 s"),
            EmptyChannel { channel } => write!(f, "channel {channel} has no sample"),
            FirstSampleNotAtZero { channel, start_us } => write!(
                f,
                "channel {channel}: the first sample starts at {start_us} µs, it must start at 0"
            ),
            NotIncreasing { channel, sample, start_us, previous_us } => write!(
                f,
                "channel {channel}, sample {sample}: starts at {start_us} µs, not after the previous sample ({previous_us} µs)"
            ),
            StartsAfterEnd { channel, sample, start_us, end_us } => write!(
                f,
                "channel {channel}, sample {sample}: starts at {start_us} µs, at or after the pattern's end ({end_us} µs)"
            ),
            PulseWidthAboveCeiling { channel, sample, value_us, ceiling_us } => write!(
                f,
                "channel {channel}, sample {sample}: pulse width {value_us} µs is above the ceiling of {ceiling_us} µs"
            ),
            CurrentAboveDeviceMax { channel, sample, value_ma, max_ma } => write!(
                f,
                "channel {channel}, sample {sample}: amplitude {value_ma} mA is above the device maximum of {max_ma} mA"
            ),
            BadTrainShape { channel, field, value, min, max } => write!(
                f,
                "channel {channel}: {field} = {value} is outside the allowed range [{min}, {max}]"
            ),
            FrequencyAboveCeiling { channel, sample, value_hz, ceiling_hz } => write!(
                f,
                "channel {channel}, sample {sample}: frequency {value_hz} Hz is above the ceiling of {ceiling_hz} Hz"
            ),
        }
    }
}

impl<'a, T: Real> Channel<'a, T> {
    /// A channel of single pulses with the default [`TrainShape`].
    pub fn new(samples: &'a [Sample<T>]) -> Self {
        Channel {
            samples,
            train: TrainShape::default(),
        }
    }

    /// Checks the channel's own structure and the absolute ceilings of each sample.
    /// `channel` is the channel's index (for the error), `end` the pattern's end.
    pub fn validate(&self, channel: usize, end: Micros) -> Result<(), PatternError> {
        self.train.validate(channel)?;
        let first = self
            .samples
            .first()
            .ok_or(PatternError::EmptyChannel { channel })?;
        if first.start.0 != 0 {
            return Err(PatternError::FirstSampleNotAtZero {
                channel,
                start_us: first.start.0,
            });
        }
        let mut previous: Option<u64> = None;
        for (sample, s) in self.samples.iter().enumerate() {
            if let Some(previous_us) = previous {
                if s.start.0 <= previous_us {
                    return Err(PatternError::NotIncreasing {
                        channel,
                        sample,
                        start_us: s.start.0,
                        previous_us,
                    });
                }
            }
            previous = Some(s.start.0);
            if s.start >= end {
                return Err(PatternError::StartsAfterEnd {
                    channel,
                    sample,
                    start_us: s.start.0,
                    end_us: end.0,
                });
            }
            let pw = s.pulse_width.us().to_f64();
            if pw > PULSE_WIDTH_CEILING_US {
                return Err(PatternError::PulseWidthAboveCeiling {
                    channel,
                    sample,
                    value_us: pw,
                    ceiling_us: PULSE_WIDTH_CEILING_US,
                });
            }
            let amp = s.amplitude.ma().to_f64();
            if amp > DEVICE_MAX_CURRENT_MA {
                return Err(PatternError::CurrentAboveDeviceMax {
                    channel,
                    sample,
                    value_ma: amp,
                    max_ma: DEVICE_MAX_CURRENT_MA,
                });
            }
            let hz = s.frequency.hz().to_f64();
            if hz > FREQUENCY_CEILING_HZ {
                return Err(PatternError::FrequencyAboveCeiling {
                    channel,
                    sample,
                    value_hz: hz,
                    ceiling_hz: FREQUENCY_CEILING_HZ,
                });
            }
        }
        Ok(())
    }

    /// The sample in force at `t`, or `None` before 0 (never) or at/after `end`.
    pub fn sample_at(&self, t: Micros, end: Micros) -> Option<&'a Sample<T>> {
        if t >= end {
            return None;
        }
        self.samples.iter().rev().find(|s| s.start <= t)
    }

    /// The pulses this channel asks for, in time order, up to `end`.
    pub fn pulses(&self, end: Micros) -> PulseTimes<'a, T> {
        PulseTimes {
            samples: self.samples,
            state: self.cursor(end),
        }
    }

    /// The same pulses as a [`PulseCursor`], which does not borrow the samples (each
    /// [`PulseCursor::next_pulse`] is given them).
    pub fn cursor(&self, end: Micros) -> PulseCursor<T> {
        PulseCursor {
            shape: self.train,
            end: end.0,
            cursor: 0,
            candidate: self.samples.first().map(|s| s.start.0),
            last_onset: None,
            group_in_train: 0,
            group: None,
            period: None,
            ahead: Ahead {
                t: 0,
                period: 0,
                from: 0,
                count: 0,
                ended: true,
            },
        }
    }
}

impl<'a, T: Real> Pattern<'a, T> {
    /// Checks every channel; the first problem found is returned.
    pub fn validate(&self) -> Result<(), PatternError> {
        if self.channels.is_empty() {
            return Err(PatternError::NoChannels);
        }
        if self.end.0 == 0 {
            return Err(PatternError::ZeroDuration);
        }
        for (i, c) in self.channels.iter().enumerate() {
            c.validate(i, self.end)?;
        }
        Ok(())
    }

    /// The pulses of channel `index`, or `None` if there is no such channel.
    pub fn pulses(&self, index: usize) -> Option<PulseTimes<'a, T>> {
        self.channels.get(index).map(|c| c.pulses(self.end))
    }
}

/// One pulse asked for by a pattern (the timing of its leading edge and its shape).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pulse<T = f64> {
    /// Leading-edge time (µs since the pattern's start).
    pub t: Micros,
    /// Pulse width of each phase (µs).
    pub pulse_width: PulseWidth<T>,
    /// Current amplitude (mA), after the train's ramp.
    pub amplitude: Current<T>,
    /// Position within its burst (0 for the first or only pulse).
    pub burst_index: u8,
}

#[derive(Debug, Clone, Copy)]
struct Group<T> {
    onset: u64,
    next: u8,
    pulse_width: PulseWidth<T>,
    amplitude: Current<T>,
}

/// The look-ahead of a ramp-down: the group onsets known to follow the current one in
/// its train, counted up to the ramp's length. It is kept from one onset to the next of
/// the same train (each onset then steps it by one group at most), so a group costs
/// O(1) look-ahead instead of O(`ramp_down_pulses`).
#[derive(Debug, Clone, Copy)]
struct Ahead {
    /// The last onset counted (µs since the pattern's start).
    t: u64,
    /// The period at that onset (µs).
    period: u64,
    /// The index of the sample in force at that onset.
    from: usize,
    /// Onsets counted after the current group's.
    count: u8,
    /// True when no onset of the train follows the last one counted.
    ended: bool,
}

/// Iterator over the pulses of one channel (see the module docs for the timing rule):
/// the channel's samples and a [`PulseCursor`].
#[derive(Debug, Clone)]
pub struct PulseTimes<'a, T = f64> {
    samples: &'a [Sample<T>],
    state: PulseCursor<T>,
}

impl<'a, T: Real> PulseTimes<'a, T> {
    /// The index (in the channel's samples) of the sample the last pulse returned by
    /// `next` comes from: its width is that sample's. 0 before the first pulse.
    pub fn sample(&self) -> usize {
        self.state.cursor
    }

    /// The position in the channel, without the borrow of its samples: continue with
    /// [`PulseCursor::next_pulse`] on the same samples.
    pub fn into_cursor(self) -> PulseCursor<T> {
        self.state
    }
}

impl<'a, T: Real> Iterator for PulseTimes<'a, T> {
    type Item = Pulse<T>;

    fn next(&mut self) -> Option<Pulse<T>> {
        self.state.next_pulse(self.samples)
    }
}

/// The position of [`PulseTimes`] in a channel, without the borrow of its samples:
/// each [`PulseCursor::next_pulse`] is given them (always the same ones). A player that
/// holds cursors instead of iterators can own the pattern it plays, or swap it while
/// stopped. Allocation-free; each call advances a cursor, so a whole channel costs
/// O(pulses + samples): a sample's period is computed once, and the ramp-down's
/// look-ahead steps one group per group ([`Ahead`]).
#[derive(Debug, Clone)]
pub struct PulseCursor<T = f64> {
    shape: TrainShape,
    end: u64,
    cursor: usize,
    candidate: Option<u64>,
    /// The last group onset and its period: a new onset exactly one period later
    /// continues the train.
    last_onset: Option<(u64, u64)>,
    group_in_train: u32,
    group: Option<Group<T>>,
    /// `(index, Frequency::period_us)` of the last sample whose period was needed.
    period: Option<(usize, Option<u64>)>,
    /// The ramp-down's look-ahead (meaningful from the first onset on, when the shape
    /// has a ramp-down).
    ahead: Ahead,
}

impl<T: Real> PulseCursor<T> {
    /// The active sample in force at `t` (from cursor `from` on), with its index.
    fn active_at<'s>(
        &self,
        samples: &'s [Sample<T>],
        from: usize,
        t: u64,
    ) -> Option<(usize, &'s Sample<T>)> {
        if t >= self.end {
            return None;
        }
        let mut i = from;
        while let Some(next) = samples.get(i + 1) {
            if next.start.0 <= t {
                i += 1;
            } else {
                break;
            }
        }
        samples.get(i).filter(|s| s.is_active()).map(|s| (i, s))
    }

    /// The index (in the channel's samples) of the sample the last pulse returned by
    /// `next` comes from: its width is that sample's. 0 before the first pulse.
    pub fn sample(&self) -> usize {
        self.cursor
    }

    /// The period (µs) of sample `i` (`Frequency::period_us`), computed once per sample.
    fn period_of(&mut self, i: usize, s: &Sample<T>) -> Option<u64> {
        match self.period {
            Some((j, p)) if j == i => p,
            _ => {
                let p = s.frequency.period_us();
                self.period = Some((i, p));
                p
            }
        }
    }

    /// How many further group onsets the current train has after the group onset at
    /// `t` (period `period`, in the cursor's sample), counting at most `cap`.
    /// `continues`: the onset continues the train of the previous one, whose look-ahead
    /// counted it first (the same onsets follow, with the same periods and samples), so
    /// the look-ahead carries on from where it stopped.
    fn remaining_in_train(
        &mut self,
        samples: &[Sample<T>],
        t: u64,
        period: u64,
        continues: bool,
        cap: u8,
    ) -> u8 {
        let mut a = if continues {
            Ahead {
                count: self.ahead.count.saturating_sub(1),
                ..self.ahead
            }
        } else {
            Ahead {
                t,
                period,
                from: self.cursor,
                count: 0,
                ended: false,
            }
        };
        while !a.ended && a.count < cap {
            a.t = a.t.saturating_add(a.period);
            match self.active_at(samples, a.from, a.t) {
                Some((i, s)) => {
                    a.count += 1;
                    // The same sample has the same period: computed again only for a
                    // new sample.
                    if i != a.from {
                        match s.frequency.period_us() {
                            Some(p) => a.period = p,
                            None => a.ended = true,
                        }
                    }
                    a.from = i;
                }
                None => a.ended = true,
            }
        }
        self.ahead = a;
        a.count
    }

    fn ramp_scale(
        &mut self,
        samples: &[Sample<T>],
        t: u64,
        period: u64,
        continues: bool,
    ) -> Option<(u32, u32)> {
        let k = self.group_in_train;
        let up = u32::from(self.shape.ramp_up_pulses);
        let down = self.shape.ramp_down_pulses;
        let mut scale: Option<(u32, u32)> = None;
        if k <= up {
            scale = Some((k, up + 1));
        }
        if down > 0 {
            let r = u32::from(self.remaining_in_train(samples, t, period, continues, down));
            if r < u32::from(down) {
                let d = (r + 1, u32::from(down) + 1);
                // Keep the smaller of the two fractions.
                scale = match scale {
                    Some((a, b))
                        if u64::from(a) * u64::from(d.1) <= u64::from(d.0) * u64::from(b) =>
                    {
                        Some((a, b))
                    }
                    _ => Some(d),
                };
            }
        }
        scale
    }
}

impl<T: Real> PulseCursor<T> {
    /// The next pulse of the channel whose samples are `samples` (those the cursor was
    /// made for: [`Channel::cursor`] or [`PulseTimes::into_cursor`]).
    pub fn next_pulse(&mut self, samples: &[Sample<T>]) -> Option<Pulse<T>> {
        loop {
            if let Some(g) = self.group.as_mut() {
                if g.next < self.shape.burst {
                    let t = g
                        .onset
                        .saturating_add(u64::from(g.next) * u64::from(self.shape.burst_spacing_us));
                    let idx = g.next;
                    g.next += 1;
                    if t >= self.end {
                        self.group = None;
                        self.candidate = None;
                        return None;
                    }
                    return Some(Pulse {
                        t: Micros(t),
                        pulse_width: g.pulse_width,
                        amplitude: g.amplitude,
                        burst_index: idx,
                    });
                }
                self.group = None;
            }
            let t = self.candidate?;
            if t >= self.end {
                self.candidate = None;
                return None;
            }
            while let Some(next) = samples.get(self.cursor + 1) {
                if next.start.0 <= t {
                    self.cursor += 1;
                } else {
                    break;
                }
            }
            let s = *samples.get(self.cursor)?;
            let period = match s.is_active().then(|| self.period_of(self.cursor, &s)) {
                Some(Some(p)) => p,
                _ => {
                    // Inactive: the next chance is the next sample's start.
                    self.candidate = samples.get(self.cursor + 1).map(|n| n.start.0);
                    self.last_onset = None;
                    continue;
                }
            };
            let continues = self
                .last_onset
                .is_some_and(|(lo, lp)| lo.saturating_add(lp) == t);
            self.group_in_train = if continues {
                self.group_in_train.saturating_add(1)
            } else {
                1
            };
            let amplitude = match self.ramp_scale(samples, t, period, continues) {
                Some((num, den)) => {
                    // num ≤ den ≤ 256 are exact in T, and their quotient in T is the
                    // f64 quotient rounded to T (f32: the test
                    // `ramp_fraction_in_f32_equals_the_f64_quotient_rounded`), without
                    // an f64 division (emulated on the MCU).
                    let f = T::from_f64(f64::from(num)) / T::from_f64(f64::from(den));
                    Current::new(s.amplitude.ma() * f).unwrap_or(Current::zero())
                }
                None => s.amplitude,
            };
            self.last_onset = Some((t, period));
            self.candidate = Some(t.saturating_add(period));
            self.group = Some(Group {
                onset: t,
                next: 0,
                pulse_width: s.pulse_width,
                amplitude,
            });
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The ramp fraction `num/den` (whole numbers up to 256) divided in f32 is the f64
    /// quotient rounded to f32, for every fraction up to 1024/1024: a correctly
    /// rounded f32 quotient of small whole numbers is never within the f64 rounding
    /// error (2^-53, relative) of an f32 rounding midpoint.
    #[test]
    fn ramp_fraction_in_f32_equals_the_f64_quotient_rounded() {
        for den in 1u32..=1024 {
            for num in 0..=den {
                let f32_quotient = num as f32 / den as f32;
                let f64_rounded = (f64::from(num) / f64::from(den)) as f32;
                assert_eq!(f32_quotient.to_bits(), f64_rounded.to_bits(), "{num}/{den}");
            }
        }
    }

    fn s(start_us: u64, pw: f64, amp: f64, hz: f64) -> Sample<f64> {
        Sample {
            start: Micros(start_us),
            pulse_width: PulseWidth::new(pw).unwrap(),
            amplitude: Current::new(amp).unwrap(),
            frequency: Frequency::new(hz).unwrap(),
        }
    }

    #[test]
    fn constant_train_has_exact_period() {
        let samples = [s(0, 300.0, 40.0, 20.0)];
        let ch = Channel::new(&samples);
        let times: Vec<u64> = ch.pulses(Micros(200_000)).map(|p| p.t.0).collect();
        assert_eq!(times, vec![0, 50_000, 100_000, 150_000]);
    }

    #[test]
    fn inactive_sample_stops_and_next_active_restarts_at_its_start() {
        let samples = [
            s(0, 300.0, 40.0, 20.0),
            s(120_000, 0.0, 40.0, 20.0),
            s(300_000, 200.0, 40.0, 40.0),
        ];
        let ch = Channel::new(&samples);
        let p: Vec<(u64, f64)> = ch
            .pulses(Micros(360_000))
            .map(|p| (p.t.0, p.pulse_width.us()))
            .collect();
        assert_eq!(
            p,
            vec![
                (0, 300.0),
                (50_000, 300.0),
                (100_000, 300.0),
                (300_000, 200.0),
                (325_000, 200.0),
                (350_000, 200.0)
            ]
        );
    }

    #[test]
    fn frequency_change_applies_from_the_next_pulse() {
        // 10 Hz until 150 ms, then 50 Hz: the pulse at 100 ms still waits 100 ms.
        let samples = [s(0, 100.0, 30.0, 10.0), s(150_000, 100.0, 30.0, 50.0)];
        let ch = Channel::new(&samples);
        let t: Vec<u64> = ch.pulses(Micros(260_000)).map(|p| p.t.0).collect();
        assert_eq!(t, vec![0, 100_000, 200_000, 220_000, 240_000]);
    }

    #[test]
    fn validation_names_channel_sample_and_value() {
        let bad = [s(0, 100.0, 30.0, 20.0), s(1000, 421.0, 30.0, 20.0)];
        let good = [s(0, 420.0, 30.0, 20.0)];
        let chans = [Channel::new(&good), Channel::new(&bad)];
        let p = Pattern {
            channels: &chans,
            end: Micros(5_000),
        };
        assert_eq!(
            p.validate(),
            Err(PatternError::PulseWidthAboveCeiling {
                channel: 1,
                sample: 1,
                value_us: 421.0,
                ceiling_us: 420.0
            })
        );
        let unordered = [s(0, 100.0, 30.0, 20.0), s(0, 100.0, 30.0, 20.0)];
        let chans = [Channel::new(&unordered)];
        let p = Pattern {
            channels: &chans,
            end: Micros(5_000),
        };
        assert!(matches!(
            p.validate(),
            Err(PatternError::NotIncreasing {
                channel: 0,
                sample: 1,
                ..
            })
        ));
        let late = [s(10, 100.0, 30.0, 20.0)];
        let chans = [Channel::new(&late)];
        let p = Pattern {
            channels: &chans,
            end: Micros(5_000),
        };
        assert!(matches!(
            p.validate(),
            Err(PatternError::FirstSampleNotAtZero { .. })
        ));
        let chans = [Channel::new(&good)];
        let p = Pattern {
            channels: &chans,
            end: Micros(5_000),
        };
        assert_eq!(p.validate(), Ok(()));
        let hot = [s(0, 100.0, 131.0, 20.0)];
        let chans = [Channel::new(&hot)];
        let p = Pattern {
            channels: &chans,
            end: Micros(5_000),
        };
        assert!(matches!(
            p.validate(),
            Err(PatternError::CurrentAboveDeviceMax { .. })
        ));
    }

    #[test]
    fn sample_at_finds_the_sample_in_force() {
        let samples = [s(0, 100.0, 30.0, 20.0), s(1000, 200.0, 30.0, 20.0)];
        let ch = Channel::new(&samples);
        assert_eq!(
            ch.sample_at(Micros(999), Micros(2000))
                .unwrap()
                .pulse_width
                .us(),
            100.0
        );
        assert_eq!(
            ch.sample_at(Micros(1000), Micros(2000))
                .unwrap()
                .pulse_width
                .us(),
            200.0
        );
        assert!(ch.sample_at(Micros(2000), Micros(2000)).is_none());
    }
}

#[cfg(test)]
mod train_tests {
    use super::*;

    fn s(start_us: u64, pw: f64, amp: f64, hz: f64) -> Sample<f64> {
        Sample {
            start: Micros(start_us),
            pulse_width: PulseWidth::new(pw).unwrap(),
            amplitude: Current::new(amp).unwrap(),
            frequency: Frequency::new(hz).unwrap(),
        }
    }

    fn collect(samples: &[Sample<f64>], train: TrainShape, end: u64) -> Vec<(u64, f64, u8)> {
        Channel { samples, train }
            .pulses(Micros(end))
            .map(|p| (p.t.0, p.amplitude.ma(), p.burst_index))
            .collect()
    }

    #[test]
    fn doublets_are_5ms_apart_in_each_period() {
        let train = TrainShape {
            burst: 2,
            ..TrainShape::default()
        };
        let p = collect(&[s(0, 300.0, 40.0, 20.0)], train, 120_000);
        let t: Vec<u64> = p.iter().map(|x| x.0).collect();
        assert_eq!(t, vec![0, 5_000, 50_000, 55_000, 100_000, 105_000]);
        assert_eq!(p[1].2, 1);
        let train = TrainShape {
            burst: 3,
            burst_spacing_us: 4_000,
            ..TrainShape::default()
        };
        let t: Vec<u64> = collect(&[s(0, 300.0, 40.0, 10.0)], train, 150_000)
            .iter()
            .map(|x| x.0)
            .collect();
        assert_eq!(t, vec![0, 4_000, 8_000, 100_000, 104_000, 108_000]);
    }

    #[test]
    fn ramps_scale_the_first_and_last_groups_of_each_train() {
        let train = TrainShape {
            ramp_up_pulses: 3,
            ramp_down_pulses: 2,
            ..TrainShape::default()
        };
        // Two trains of 6 pulses at 20 Hz (0–300 ms and 500–800 ms), 40 mA.
        let samples = [
            s(0, 300.0, 40.0, 20.0),
            s(300_000, 0.0, 40.0, 20.0),
            s(500_000, 300.0, 40.0, 20.0),
        ];
        let amps: Vec<f64> = collect(&samples, train, 800_000)
            .iter()
            .map(|x| x.1)
            .collect();
        let expect = [10.0, 20.0, 30.0, 40.0, 80.0 / 3.0, 40.0 / 3.0];
        assert_eq!(amps.len(), 12);
        for (a, e) in amps.iter().zip(expect.iter().chain(expect.iter())) {
            assert!((a - e).abs() < 1e-12, "{amps:?}");
        }
    }

    #[test]
    fn a_short_train_takes_the_smaller_of_both_ramps() {
        let train = TrainShape {
            ramp_up_pulses: 4,
            ramp_down_pulses: 4,
            ..TrainShape::default()
        };
        let amps: Vec<f64> = collect(&[s(0, 300.0, 50.0, 20.0)], train, 150_000)
            .iter()
            .map(|x| x.1)
            .collect();
        // Three groups: up 1/5, 2/5, 3/5; down (from the end) 1/5, 2/5, 3/5.
        assert_eq!(amps.len(), 3);
        for (a, e) in amps.iter().zip([10.0, 20.0, 10.0]) {
            assert!((a - e).abs() < 1e-12, "{amps:?}");
        }
    }

    #[test]
    fn bad_shape_is_refused() {
        let samples = [s(0, 300.0, 40.0, 20.0)];
        let c = Channel {
            samples: &samples,
            train: TrainShape {
                burst: 4,
                ..TrainShape::default()
            },
        };
        assert!(matches!(
            c.validate(0, Micros(1000)),
            Err(PatternError::BadTrainShape {
                field: "burst",
                value: 4,
                ..
            })
        ));
        let c = Channel {
            samples: &samples,
            train: TrainShape {
                interphase_gap_us: 5000,
                ..TrainShape::default()
            },
        };
        assert!(c.validate(0, Micros(1000)).is_err());
    }
}

/// [`PulseTimes`] (with its period cache and its incremental look-ahead) against a
/// reference written from the module docs' rule alone: all group onsets first, each
/// with its train, then the ramps from each onset's position in its train and the
/// number of onsets after it, then the bursts.
#[cfg(test)]
mod reference_tests {
    use super::*;
    use std::vec::Vec;

    /// The pulses and the index of the sample each comes from.
    fn reference<T: Real>(
        samples: &[Sample<T>],
        shape: TrainShape,
        end: u64,
    ) -> Vec<(Pulse<T>, usize)> {
        // (onset, sample index, train number)
        let mut onsets: Vec<(u64, usize, u32)> = Vec::new();
        let mut candidate = Some(0u64);
        let mut last: Option<(u64, u64)> = None;
        let mut train = 0u32;
        while let Some(t) = candidate {
            if t >= end {
                break;
            }
            let i = samples.iter().rposition(|s| s.start.0 <= t).unwrap();
            let s = &samples[i];
            match s.frequency.period_us() {
                Some(p) if s.is_active() => {
                    if last.is_none_or(|(lo, lp)| lo + lp != t) {
                        train += 1;
                    }
                    onsets.push((t, i, train));
                    last = Some((t, p));
                    candidate = Some(t + p);
                }
                _ => {
                    last = None;
                    candidate = samples.get(i + 1).map(|n| n.start.0);
                }
            }
        }
        let mut out = Vec::new();
        for (n, &(t, i, train)) in onsets.iter().enumerate() {
            let k = onsets[..n].iter().filter(|o| o.2 == train).count() as u32 + 1;
            let after = onsets[n + 1..].iter().filter(|o| o.2 == train).count() as u32;
            let (up, down) = (
                u32::from(shape.ramp_up_pulses),
                u32::from(shape.ramp_down_pulses),
            );
            let mut fractions = Vec::new();
            if k <= up {
                fractions.push((k, up + 1));
            }
            if down > 0 && after < down {
                fractions.push((after + 1, down + 1));
            }
            // The smaller fraction (the ramp-up's on a tie).
            let scale = fractions
                .into_iter()
                .reduce(|a, d| if a.0 * d.1 <= d.0 * a.1 { a } else { d });
            let s = &samples[i];
            let amplitude = match scale {
                Some((num, den)) => {
                    let f = T::from_f64(f64::from(num)) / T::from_f64(f64::from(den));
                    Current::new(s.amplitude.ma() * f).unwrap_or(Current::zero())
                }
                None => s.amplitude,
            };
            for b in 0..shape.burst {
                let tb = t + u64::from(b) * u64::from(shape.burst_spacing_us);
                if tb >= end {
                    return out;
                }
                out.push((
                    Pulse {
                        t: Micros(tb),
                        pulse_width: s.pulse_width,
                        amplitude,
                        burst_index: b,
                    },
                    i,
                ));
            }
        }
        out
    }

    /// xorshift64*: a fixed, seeded sequence (no dependency).
    struct Rng(u64);
    impl Rng {
        fn next(&mut self) -> u64 {
            self.0 ^= self.0 >> 12;
            self.0 ^= self.0 << 25;
            self.0 ^= self.0 >> 27;
            self.0.wrapping_mul(0x2545_f491_4f6c_dd1d)
        }
        fn below(&mut self, n: u64) -> u64 {
            self.next() % n
        }
    }

    fn random_channel<T: Real>(r: &mut Rng) -> (Vec<Sample<T>>, TrainShape, u64) {
        let n = 1 + r.below(6) as usize;
        let mut t = 0u64;
        let mut samples = Vec::new();
        for _ in 0..n {
            let pick = |r: &mut Rng, zero_one_in: u64, max: f64| {
                if r.below(zero_one_in) == 0 {
                    0.0
                } else {
                    // Whole, halves and arbitrary values.
                    match r.below(3) {
                        0 => (1 + r.below(max as u64)) as f64,
                        1 => (1 + r.below(2 * max as u64)) as f64 / 2.0,
                        _ => (r.below(1 << 20) as f64 / (1 << 20) as f64) * max,
                    }
                }
            };
            let hz = match r.below(4) {
                0 => 1.0e6 / (1000 + r.below(200_000)) as f64, // off-grid periods
                _ => pick(r, 8, 100.0),
            };
            samples.push(Sample {
                start: Micros(t),
                pulse_width: PulseWidth::new(T::from_f64(pick(r, 8, 420.0))).unwrap(),
                amplitude: Current::new(T::from_f64(pick(r, 8, 100.0))).unwrap(),
                frequency: Frequency::new(T::from_f64(hz)).unwrap(),
            });
            // Sample lengths from 0.1 ms to 0.8 s, on and off the ms grid.
            t += match r.below(3) {
                0 => 1000 * (1 + r.below(800)),
                1 => 100 + r.below(800_000),
                _ => 50_000 * (1 + r.below(8)),
            };
        }
        let shape = TrainShape {
            burst: 1 + r.below(3) as u8,
            burst_spacing_us: 1000 + r.below(12_000) as u32,
            ramp_up_pulses: r.below(6) as u8,
            ramp_down_pulses: if r.below(4) == 0 {
                r.below(51) as u8
            } else {
                r.below(6) as u8
            },
            interphase_gap_us: 100,
        };
        let last = samples.last().unwrap().start.0;
        let end = last + 1 + r.below(1_000_000);
        (samples, shape, end)
    }

    fn check<T: Real>(seed: u64, cases: usize) -> usize {
        let mut r = Rng(seed);
        let mut pulses = 0;
        for case in 0..cases {
            let (samples, shape, end) = random_channel::<T>(&mut r);
            let want = reference(&samples, shape, end);
            let mut stream = Channel {
                samples: &samples,
                train: shape,
            }
            .pulses(Micros(end));
            let got: Vec<(Pulse<T>, usize)> = core::iter::from_fn(|| {
                let p = stream.next()?;
                Some((p, stream.sample()))
            })
            .collect();
            assert_eq!(got, want, "case {case}: {samples:?} {shape:?} end {end}");
            pulses += got.len();
        }
        pulses
    }

    #[test]
    fn pulse_times_equal_the_reference_rule_f32_and_f64() {
        // 4000 random channels per float type; the pulses compare with `==` (widths and
        // amplitudes exactly equal), and so do the indices of their samples.
        let n32 = check::<f32>(0x9e37_79b9_7f4a_7c15, 4000);
        let n64 = check::<f64>(0xd1b5_4a32_d192_ed03, 4000);
        assert!(n32 > 100_000 && n64 > 100_000, "{n32} {n64}");
        eprintln!("pulses compared: {n32} (f32), {n64} (f64)");
    }
}
