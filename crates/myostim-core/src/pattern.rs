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

use crate::units::{
    Current, Frequency, Micros, PulseWidth, DEVICE_MAX_CURRENT_MA, FREQUENCY_CEILING_HZ,
    PULSE_WIDTH_CEILING_US,
};
use crate::Real;

/// One piecewise-constant stimulation sample of a channel.
#[derive(Debug, Clone, Copy, PartialEq)]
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

/// One output channel: its samples, in increasing order of start, the first at 0.
#[derive(Debug, Clone, Copy)]
pub struct Channel<'a, T = f64> {
    /// The samples, strictly increasing in `start`, the first starting at 0 µs.
    pub samples: &'a [Sample<T>],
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
            FrequencyAboveCeiling { channel, sample, value_hz, ceiling_hz } => write!(
                f,
                "channel {channel}, sample {sample}: frequency {value_hz} Hz is above the ceiling of {ceiling_hz} Hz"
            ),
        }
    }
}

impl<'a, T: Real> Channel<'a, T> {
    /// Checks the channel's own structure and the absolute ceilings of each sample.
    /// `channel` is the channel's index (for the error), `end` the pattern's end.
    pub fn validate(&self, channel: usize, end: Micros) -> Result<(), PatternError> {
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
            end: end.0,
            cursor: 0,
            candidate: self.samples.first().map(|s| s.start.0),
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
    /// Current amplitude (mA).
    pub amplitude: Current<T>,
}

/// Iterator over the pulses of one channel (see the module docs for the timing rule).
/// Allocation-free; each call advances a cursor, so a whole channel costs O(pulses +
/// samples).
#[derive(Debug, Clone)]
pub struct PulseTimes<'a, T = f64> {
    samples: &'a [Sample<T>],
    end: u64,
    cursor: usize,
    candidate: Option<u64>,
}

impl<'a, T: Real> Iterator for PulseTimes<'a, T> {
    type Item = Pulse<T>;

    fn next(&mut self) -> Option<Pulse<T>> {
        loop {
            let t = self.candidate?;
            if t >= self.end {
                self.candidate = None;
                return None;
            }
            while let Some(next) = self.samples.get(self.cursor + 1) {
                if next.start.0 <= t {
                    self.cursor += 1;
                } else {
                    break;
                }
            }
            let s = self.samples.get(self.cursor)?;
            if s.is_active() {
                self.candidate = s.frequency.period_us().map(|p| t.saturating_add(p));
                return Some(Pulse {
                    t: Micros(t),
                    pulse_width: s.pulse_width,
                    amplitude: s.amplitude,
                });
            }
            // Inactive: the next chance is the next sample's start.
            self.candidate = self.samples.get(self.cursor + 1).map(|n| n.start.0);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
        let ch = Channel { samples: &samples };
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
        let ch = Channel { samples: &samples };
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
        let ch = Channel { samples: &samples };
        let t: Vec<u64> = ch.pulses(Micros(260_000)).map(|p| p.t.0).collect();
        assert_eq!(t, vec![0, 100_000, 200_000, 220_000, 240_000]);
    }

    #[test]
    fn validation_names_channel_sample_and_value() {
        let bad = [s(0, 100.0, 30.0, 20.0), s(1000, 421.0, 30.0, 20.0)];
        let good = [s(0, 420.0, 30.0, 20.0)];
        let chans = [Channel { samples: &good }, Channel { samples: &bad }];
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
        let chans = [Channel {
            samples: &unordered,
        }];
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
        let chans = [Channel { samples: &late }];
        let p = Pattern {
            channels: &chans,
            end: Micros(5_000),
        };
        assert!(matches!(
            p.validate(),
            Err(PatternError::FirstSampleNotAtZero { .. })
        ));
        let chans = [Channel { samples: &good }];
        let p = Pattern {
            channels: &chans,
            end: Micros(5_000),
        };
        assert_eq!(p.validate(), Ok(()));
        let hot = [s(0, 100.0, 131.0, 20.0)];
        let chans = [Channel { samples: &hot }];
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
        let ch = Channel { samples: &samples };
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
