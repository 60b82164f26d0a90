//! Stimulation patterns as JSON files (the human form; the device form is a later,
//! binary encoding of the same content).
//!
//! ```json
//! {
//!   "format": "myostim-pattern",
//!   "version": 1,
//!   "duration_s": 5.0,
//!   "channels": [
//!     {
//!       "muscle": "quadriceps",
//!       "t_s":            [0.0, 0.1, 0.2, 3.0],
//!       "pulse_width_us": [42, 84, 126, 0],
//!       "amplitude_mA":   40,
//!       "frequency_Hz":   20
//!     }
//!   ]
//! }
//! ```
//!
//! Per channel, `t_s` gives each sample's start (s; the first must be 0, strictly
//! increasing, rounded to whole µs), and `pulse_width_us`, `amplitude_mA`,
//! `frequency_Hz` either one value per sample or a single value for all. A sample holds
//! until the next one starts, the last one until `duration_s`. Optional per channel:
//! `burst` (1, 2 or 3 pulses per group: doublets, triplets), `burst_spacing_us` (5000),
//! `ramp_up_pulses` and `ramp_down_pulses` (0: amplitude ramps over that many groups at
//! a train's start and end), `interphase_gap_us` (100). Unknown keys are errors.
//! Validation names the channel, the sample index, the field, the value and the limit.

use myostim_core::pattern::{Channel, Pattern, Sample, TrainShape};
use myostim_core::units::{Current, Frequency, Micros, PulseWidth, UnitError};
use myostim_core::Real;
use serde::{Deserialize, Serialize};

use crate::{Error, Result};

/// The `format` value of a pattern file.
pub const FORMAT: &str = "myostim-pattern";
/// The `version` this library reads and writes.
pub const VERSION: u32 = 1;

/// One channel of a pattern: the muscle it stimulates and its samples.
#[derive(Debug, Clone, PartialEq)]
pub struct ChannelData {
    /// The stimulated muscle (for the knee model: `quadriceps` or `hamstrings`).
    pub muscle: String,
    /// The samples, validated.
    pub samples: Vec<Sample<f64>>,
    /// Bursts, ramps and interphase gap of its trains.
    pub train: TrainShape,
}

/// A validated stimulation pattern that owns its samples.
#[derive(Debug, Clone, PartialEq)]
pub struct StimPattern {
    /// When the pattern ends (µs).
    pub end: Micros,
    /// The channels, in output order.
    pub channels: Vec<ChannelData>,
}

/// The arrays of one channel, as given by a file or by Python.
#[derive(Debug, Clone, PartialEq)]
pub struct ChannelArrays {
    /// The muscle's name.
    pub muscle: String,
    /// Sample start times (s).
    pub t_s: Vec<f64>,
    /// Pulse widths (µs), one per sample or one for all.
    pub pulse_width_us: Vec<f64>,
    /// Amplitudes (mA), one per sample or one for all.
    pub amplitude_ma: Vec<f64>,
    /// Frequencies (Hz), one per sample or one for all.
    pub frequency_hz: Vec<f64>,
    /// Bursts, ramps and interphase gap.
    pub train: TrainShape,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(untagged)]
enum OneOrMany {
    One(f64),
    Many(Vec<f64>),
}

impl OneOrMany {
    fn into_vec(self) -> Vec<f64> {
        match self {
            OneOrMany::One(x) => vec![x],
            OneOrMany::Many(v) => v,
        }
    }
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct ChannelFile {
    muscle: String,
    t_s: Vec<f64>,
    pulse_width_us: OneOrMany,
    #[serde(rename = "amplitude_mA")]
    amplitude_ma: OneOrMany,
    #[serde(rename = "frequency_Hz")]
    frequency_hz: OneOrMany,
    #[serde(default = "one")]
    burst: u8,
    #[serde(default = "default_spacing")]
    burst_spacing_us: u32,
    #[serde(default)]
    ramp_up_pulses: u8,
    #[serde(default)]
    ramp_down_pulses: u8,
    #[serde(default = "default_gap")]
    interphase_gap_us: u32,
}

fn one() -> u8 {
    1
}
fn default_spacing() -> u32 {
    TrainShape::default().burst_spacing_us
}
fn default_gap() -> u32 {
    TrainShape::default().interphase_gap_us
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct PatternFile {
    format: String,
    version: u32,
    duration_s: f64,
    channels: Vec<ChannelFile>,
}

fn value_error(message: String) -> Error {
    Error::PatternValue {
        origin: None,
        message,
    }
}

fn unit_error(muscle: &str, sample: usize, field: &str, value: f64, e: UnitError) -> Error {
    value_error(format!(
        "channel '{muscle}', sample {sample}: {field} = {value}: {e}"
    ))
}

impl StimPattern {
    /// Builds and validates a pattern from per-channel arrays.
    pub fn from_arrays(duration_s: f64, channels: Vec<ChannelArrays>) -> Result<Self> {
        let end = match Micros::from_seconds(duration_s) {
            Some(e) if e.0 > 0 => e,
            _ => {
                return Err(value_error(format!(
                    "duration_s = {duration_s}: must be a finite number of seconds above 0"
                )))
            }
        };
        let mut out: Vec<ChannelData> = Vec::with_capacity(channels.len());
        for c in channels {
            if out.iter().any(|o| o.muscle == c.muscle) {
                return Err(value_error(format!("channel '{}' appears twice", c.muscle)));
            }
            let n = c.t_s.len();
            if n == 0 {
                return Err(value_error(format!("channel '{}': t_s is empty", c.muscle)));
            }
            let pick = |field: &str, v: &[f64]| -> Result<Vec<f64>> {
                match v.len() {
                    1 => Ok(vec![v[0]; n]),
                    m if m == n => Ok(v.to_vec()),
                    m => Err(value_error(format!(
                        "channel '{}': {field} has {m} values, t_s has {n} (give one per sample, or one for all)",
                        c.muscle
                    ))),
                }
            };
            let pw = pick("pulse_width_us", &c.pulse_width_us)?;
            let amp = pick("amplitude_mA", &c.amplitude_ma)?;
            let hz = pick("frequency_Hz", &c.frequency_hz)?;
            let mut samples = Vec::with_capacity(n);
            for i in 0..n {
                let t = c.t_s[i];
                let start = Micros::from_seconds(t).ok_or_else(|| {
                    value_error(format!(
                        "channel '{}', sample {i}: t_s = {t}: must be a finite time ≥ 0 s",
                        c.muscle
                    ))
                })?;
                samples.push(Sample {
                    start,
                    pulse_width: PulseWidth::new(pw[i])
                        .map_err(|e| unit_error(&c.muscle, i, "pulse_width_us", pw[i], e))?,
                    amplitude: Current::new(amp[i])
                        .map_err(|e| unit_error(&c.muscle, i, "amplitude_mA", amp[i], e))?,
                    frequency: Frequency::new(hz[i])
                        .map_err(|e| unit_error(&c.muscle, i, "frequency_Hz", hz[i], e))?,
                });
            }
            out.push(ChannelData {
                muscle: c.muscle,
                samples,
                train: c.train,
            });
        }
        let pattern = StimPattern { end, channels: out };
        pattern.validate()?;
        Ok(pattern)
    }

    /// Runs the core's validation (ordering, ceilings) and names the channel.
    pub fn validate(&self) -> Result<()> {
        if self.channels.is_empty() {
            return Err(value_error("the pattern has no channel".into()));
        }
        let core = self.core_channels();
        Pattern {
            channels: &core,
            end: self.end,
        }
        .validate()
        .map_err(|error| {
            let idx = channel_index(&error).unwrap_or(0);
            Error::PatternCore {
                origin: None,
                channel: self
                    .channels
                    .get(idx)
                    .map(|c| c.muscle.clone())
                    .unwrap_or_default(),
                error,
            }
        })
    }

    /// The channels as the core's borrowed form (build a [`Pattern`] from them with
    /// `end`).
    pub fn core_channels(&self) -> Vec<Channel<'_, f64>> {
        self.channels
            .iter()
            .map(|c| Channel {
                samples: &c.samples,
                train: c.train,
            })
            .collect()
    }

    /// The samples of every channel converted to another float type.
    pub fn cast_samples<T: Real>(&self) -> Vec<Vec<Sample<T>>> {
        let conv = |x: f64| T::from_f64(x);
        self.channels
            .iter()
            .map(|c| {
                c.samples
                    .iter()
                    .map(|s| Sample {
                        start: s.start,
                        // Validated values stay finite and ≥ 0 when rounded to T.
                        pulse_width: PulseWidth::new(conv(s.pulse_width.us()))
                            .unwrap_or(PulseWidth::zero()),
                        amplitude: Current::new(conv(s.amplitude.ma())).unwrap_or(Current::zero()),
                        frequency: Frequency::new(conv(s.frequency.hz()))
                            .unwrap_or(Frequency::zero()),
                    })
                    .collect()
            })
            .collect()
    }

    /// Runs `f` on the core's borrowed form of the pattern, its values converted to `T`
    /// (as [`StimPattern::cast_samples`] converts them).
    pub fn with_core<T: Real, R>(&self, f: impl FnOnce(&Pattern<'_, T>) -> R) -> R {
        let samples = self.cast_samples::<T>();
        let channels: Vec<Channel<'_, T>> = samples
            .iter()
            .zip(&self.channels)
            .map(|(s, c)| Channel {
                samples: s,
                train: c.train,
            })
            .collect();
        f(&Pattern {
            channels: &channels,
            end: self.end,
        })
    }

    /// The channel index of a muscle, if the pattern stimulates it.
    pub fn channel_of(&self, muscle: &str) -> Option<usize> {
        self.channels.iter().position(|c| c.muscle == muscle)
    }

    /// The duration (s).
    pub fn duration_s(&self) -> f64 {
        self.end.as_seconds_f64()
    }

    /// The arrays of every channel (the inverse of [`StimPattern::from_arrays`]).
    pub fn to_arrays(&self) -> Vec<ChannelArrays> {
        self.channels
            .iter()
            .map(|c| ChannelArrays {
                muscle: c.muscle.clone(),
                t_s: c.samples.iter().map(|s| s.start.as_seconds_f64()).collect(),
                pulse_width_us: c.samples.iter().map(|s| s.pulse_width.us()).collect(),
                amplitude_ma: c.samples.iter().map(|s| s.amplitude.ma()).collect(),
                frequency_hz: c.samples.iter().map(|s| s.frequency.hz()).collect(),
                train: c.train,
            })
            .collect()
    }

    /// Parses and validates a pattern from JSON text.
    pub fn from_json(text: &str) -> Result<Self> {
        let file: PatternFile = serde_json::from_str(text).map_err(|e| Error::PatternSyntax {
            origin: None,
            message: e.to_string(),
        })?;
        if file.format != FORMAT {
            return Err(value_error(format!(
                "format = '{}': expected '{FORMAT}'",
                file.format
            )));
        }
        if file.version != VERSION {
            return Err(value_error(format!(
                "version = {}: this myostim reads version {VERSION}",
                file.version
            )));
        }
        let channels = file
            .channels
            .into_iter()
            .map(|c| ChannelArrays {
                muscle: c.muscle,
                t_s: c.t_s,
                pulse_width_us: c.pulse_width_us.into_vec(),
                amplitude_ma: c.amplitude_ma.into_vec(),
                frequency_hz: c.frequency_hz.into_vec(),
                train: TrainShape {
                    burst: c.burst,
                    burst_spacing_us: c.burst_spacing_us,
                    ramp_up_pulses: c.ramp_up_pulses,
                    ramp_down_pulses: c.ramp_down_pulses,
                    interphase_gap_us: c.interphase_gap_us,
                },
            })
            .collect();
        Self::from_arrays(file.duration_s, channels)
    }

    /// The pattern as JSON text (every array in full); `from_json` reads it back exactly.
    pub fn to_json(&self) -> String {
        let file = PatternFile {
            format: FORMAT.into(),
            version: VERSION,
            duration_s: self.duration_s(),
            channels: self
                .to_arrays()
                .into_iter()
                .map(|c| ChannelFile {
                    muscle: c.muscle,
                    t_s: c.t_s,
                    pulse_width_us: OneOrMany::Many(c.pulse_width_us),
                    amplitude_ma: OneOrMany::Many(c.amplitude_ma),
                    frequency_hz: OneOrMany::Many(c.frequency_hz),
                    burst: c.train.burst,
                    burst_spacing_us: c.train.burst_spacing_us,
                    ramp_up_pulses: c.train.ramp_up_pulses,
                    ramp_down_pulses: c.train.ramp_down_pulses,
                    interphase_gap_us: c.train.interphase_gap_us,
                })
                .collect(),
        };
        // Plain numbers and strings: serialising cannot fail.
        serde_json::to_string_pretty(&file).unwrap_or_default() + "\n"
    }

    /// Loads a pattern file.
    pub fn load(path: &std::path::Path) -> Result<Self> {
        let text = crate::io::read_text(path)?;
        Self::from_json(&text).map_err(|e| e.with_origin(path))
    }

    /// Writes the pattern file atomically.
    pub fn save(&self, path: &std::path::Path) -> Result<()> {
        let text = self.to_json();
        crate::io::write_atomic(path, |w| w.write_all(text.as_bytes()))
    }
}

fn channel_index(e: &myostim_core::pattern::PatternError) -> Option<usize> {
    use myostim_core::pattern::PatternError::*;
    match *e {
        NoChannels | ZeroDuration => None,
        EmptyChannel { channel }
        | FirstSampleNotAtZero { channel, .. }
        | NotIncreasing { channel, .. }
        | StartsAfterEnd { channel, .. }
        | PulseWidthAboveCeiling { channel, .. }
        | CurrentAboveDeviceMax { channel, .. }
        | FrequencyAboveCeiling { channel, .. }
        | BadTrainShape { channel, .. } => Some(channel),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ramp() -> &'static str {
        r#"{"format": "myostim-pattern", "version": 1, "duration_s": 1.0,
            "channels": [{"muscle": "quadriceps", "t_s": [0, 0.25, 0.5],
                          "pulse_width_us": [100, 200, 0], "amplitude_mA": 40, "frequency_Hz": 20}]}"#
    }

    #[test]
    fn parses_scalars_and_round_trips() {
        let p = StimPattern::from_json(ramp()).unwrap();
        assert_eq!(p.end, Micros(1_000_000));
        assert_eq!(p.channels[0].samples[1].start, Micros(250_000));
        assert_eq!(p.channels[0].samples[2].amplitude.ma(), 40.0);
        let again = StimPattern::from_json(&p.to_json()).unwrap();
        assert_eq!(again, p);
    }

    #[test]
    fn above_ceiling_is_named() {
        let bad = ramp().replace("[100, 200, 0]", "[100, 421, 0]");
        let e = StimPattern::from_json(&bad).unwrap_err().to_string();
        assert!(
            e.contains("'quadriceps'") && e.contains("sample 1") && e.contains("421"),
            "{e}"
        );
        assert!(e.contains("420"), "{e}");
    }

    #[test]
    fn negative_and_wrong_lengths_and_unknown_keys_are_named() {
        let neg = ramp().replace("[100, 200, 0]", "[100, -2, 0]");
        let e = StimPattern::from_json(&neg).unwrap_err().to_string();
        assert!(
            e.contains("sample 1") && e.contains("pulse_width_us = -2") && e.contains("negative"),
            "{e}"
        );
        let len = ramp().replace("[100, 200, 0]", "[100, 200]");
        let e = StimPattern::from_json(&len).unwrap_err().to_string();
        assert!(e.contains("pulse_width_us has 2 values"), "{e}");
        let unk = ramp().replace("\"version\": 1,", "\"version\": 1, \"colour\": 3,");
        let e = StimPattern::from_json(&unk).unwrap_err().to_string();
        assert!(e.contains("colour"), "{e}");
        let ver = ramp().replace("\"version\": 1", "\"version\": 7");
        assert!(StimPattern::from_json(&ver)
            .unwrap_err()
            .to_string()
            .contains("version = 7"));
        let order = ramp().replace("[0, 0.25, 0.5]", "[0, 0.5, 0.25]");
        let e = StimPattern::from_json(&order).unwrap_err().to_string();
        assert!(e.contains("sample 2") && e.contains("not after"), "{e}");
    }
}
