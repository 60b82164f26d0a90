//! Limits: the device-wide and per-channel settings, their check and their tightening.

use super::fields::{channel_max, CHANNEL_FIELDS, DEVICE_FIELDS};
use crate::units::{DEVICE_MAX_CURRENT_MA, PULSE_WIDTH_CEILING_US};

/// How many output channels the device has (and a pattern may use).
pub const MAX_CHANNELS: usize = 8;

/// The absolute ceiling of a phase's width (µs), as an integer.
pub const WIDTH_CEILING_US: u32 = PULSE_WIDTH_CEILING_US as u32;
/// The device's absolute maximum current (µA), as an integer.
pub const CURRENT_CEILING_UA: u32 = (DEVICE_MAX_CURRENT_MA * 1000.0) as u32;

/// The limits of one output channel. Integer units, each stated.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub struct ChannelLimits {
    /// Largest amplitude (µA); at most [`CURRENT_CEILING_UA`].
    pub max_amplitude_ua: u32,
    /// Largest phase width (µs); at most [`WIDTH_CEILING_US`].
    pub max_phase_width_us: u32,
    /// Lowest frequency a pattern sample may ask for (mHz).
    pub min_frequency_mhz: u32,
    /// Highest frequency a pattern sample may ask for (mHz).
    pub max_frequency_mhz: u32,
    /// Shortest time between two pulses of the channel (µs); 5000 allows doublets.
    pub min_interval_us: u32,
    /// A pause longer than this ends a train (µs): the train's length, limited by
    /// `max_train_us`, counts again from the next pulse.
    pub train_break_us: u32,
    /// A pause longer than this restarts the ramp (µs): the next pulse counts its steps
    /// up from zero. At most `train_break_us` (equal in the presets); a shorter ramp
    /// break comes from tightening two sets, which keeps the longer train break and the
    /// shorter ramp break.
    pub ramp_break_us: u32,
    /// Longest continuous train (µs).
    pub max_train_us: u64,
    /// Largest charge per phase (nC).
    pub max_charge_per_phase_nc: u32,
    /// Electrode area (mm²) for the charge-density limit.
    pub electrode_area_mm2: u32,
    /// Largest charge density per phase (nC/cm²).
    pub max_charge_density_nc_per_cm2: u32,
    /// Largest amplitude change from one pulse to the next (µA).
    pub max_amplitude_step_ua: u32,
    /// Largest width change from one pulse to the next (µs).
    pub max_width_step_us: u32,
    /// Largest interphase gap (µs).
    pub max_interphase_gap_us: u32,
    /// Largest stimulation on-time (both phases of every pulse) in any second (µs).
    pub max_on_time_per_s_us: u32,
}

impl ChannelLimits {
    /// Defaults for surface electrodes (see `docs/SAFETY.md` of the project for the
    /// sources): 100 mA, 420 µs, 1–100 Hz, pulses ≥ 5 ms apart, trains ≤ 60 s ended
    /// by pauses over 1 s, 42 µC per phase, 25 cm² electrodes at ≤ 2 µC/cm², steps of
    /// ≤ 10 mA and ≤ 100 µs per pulse, gap ≤ 200 µs, on-time ≤ 100 ms per second.
    pub const SURFACE: ChannelLimits = ChannelLimits {
        max_amplitude_ua: 100_000,
        max_phase_width_us: 420,
        min_frequency_mhz: 1_000,
        max_frequency_mhz: 100_000,
        min_interval_us: 5_000,
        train_break_us: 1_000_000,
        ramp_break_us: 1_000_000,
        max_train_us: 60_000_000,
        max_charge_per_phase_nc: 42_000,
        electrode_area_mm2: 2_500,
        max_charge_density_nc_per_cm2: 2_000,
        max_amplitude_step_ua: 10_000,
        max_width_step_us: 100,
        max_interphase_gap_us: 200,
        max_on_time_per_s_us: 100_000,
    };

    /// Defaults for implanted (neural) electrodes: 20 mA, 420 µs, 1–50 Hz, 4 µC per
    /// phase, 0.2 cm² contacts at ≤ 30 µC/cm², steps of ≤ 2 mA and ≤ 50 µs.
    pub const IMPLANTED: ChannelLimits = ChannelLimits {
        max_amplitude_ua: 20_000,
        max_phase_width_us: 420,
        min_frequency_mhz: 1_000,
        max_frequency_mhz: 50_000,
        min_interval_us: 5_000,
        train_break_us: 1_000_000,
        ramp_break_us: 1_000_000,
        max_train_us: 60_000_000,
        max_charge_per_phase_nc: 4_000,
        electrode_area_mm2: 20,
        max_charge_density_nc_per_cm2: 30_000,
        max_amplitude_step_ua: 2_000,
        max_width_step_us: 50,
        max_interphase_gap_us: 200,
        max_on_time_per_s_us: 50_000,
    };

    /// The stricter of each value of `self` and `other`, by the field table's
    /// [`Stricter`](super::fields::Stricter) rule: the lower of each maximum, timeout,
    /// electrode area and ramp break, the higher of each minimum and the train break.
    ///
    /// The train break tightens upward: a longer break ends fewer trains, so the train
    /// length that `max_train_us` limits runs on; the shorter break of the other set
    /// survives as the ramp break, so a pause that restarts one set's ramp restarts the
    /// combined ramp too. The result satisfies `ramp_break_us ≤ train_break_us` when
    /// both inputs do.
    pub fn tighten(&self, other: &ChannelLimits) -> ChannelLimits {
        let mut out = *self;
        for f in &CHANNEL_FIELDS {
            (f.set)(&mut out, f.stricter.pick((f.get)(self), (f.get)(other)));
        }
        out
    }

    /// The largest charge per phase the channel allows (pC), from both the charge and
    /// the charge-density limits.
    pub fn max_charge_pc(&self) -> u64 {
        let by_charge = u64::from(self.max_charge_per_phase_nc) * 1000;
        // density (nC/cm²) × area (mm²) / 100 (mm² per cm²) × 1000 (pC per nC)
        let by_density =
            u64::from(self.max_charge_density_nc_per_cm2) * u64::from(self.electrode_area_mm2) * 10;
        by_charge.min(by_density)
    }
}

/// Device-wide limits and the per-channel ones.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub struct Limits {
    /// How many channels are in use (1–[`MAX_CHANNELS`]); commands for others are
    /// refused.
    pub channel_count: u8,
    /// Per channel.
    pub channels: [ChannelLimits; MAX_CHANNELS],
    /// The watchdog's timeout (µs).
    pub watchdog_timeout_us: u32,
    /// Smallest gap between the end of one pulse and the start of the next on the
    /// shared output stage (µs).
    pub min_channel_gap_us: u32,
    /// The most the scheduler may delay a pulse to keep channels apart (µs); a pulse
    /// that would need more is dropped, with an event.
    pub max_schedule_delay_us: u32,
}

impl Default for Limits {
    /// Eight surface channels, a 1 s watchdog, 100 µs between pulses of different
    /// channels, 2 ms of scheduling delay at most.
    fn default() -> Self {
        Limits {
            channel_count: MAX_CHANNELS as u8,
            channels: [ChannelLimits::SURFACE; MAX_CHANNELS],
            watchdog_timeout_us: 1_000_000,
            min_channel_gap_us: 100,
            max_schedule_delay_us: 2_000,
        }
    }
}

/// A limit configuration that cannot be used.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LimitError {
    /// The channel, or `None` for a device-wide setting.
    pub channel: Option<u8>,
    /// The setting (as the limits file names it).
    pub field: &'static str,
    /// Its value.
    pub value: u64,
    /// Smallest allowed.
    pub min: u64,
    /// Largest allowed.
    pub max: u64,
}

impl core::error::Error for LimitError {}

impl core::fmt::Display for LimitError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self.channel {
            Some(c) => write!(f, "channel {c}: ")?,
            None => write!(f, "device: ")?,
        }
        write!(
            f,
            "{} = {} is outside the allowed range [{}, {}]",
            self.field, self.value, self.min, self.max
        )
    }
}

impl Limits {
    /// Checks every value against its range in the field table
    /// ([`DEVICE_FIELDS`], [`CHANNEL_FIELDS`]): the code's ceilings and sane bounds,
    /// with a minimum frequency at most the maximum and a ramp break at most the train
    /// break. The first value out of range is the error.
    pub fn check(&self) -> Result<(), LimitError> {
        for f in &DEVICE_FIELDS {
            let value = (f.get)(self);
            if value < f.min || value > f.max {
                return Err(LimitError {
                    channel: None,
                    field: f.name,
                    value,
                    min: f.min,
                    max: f.max,
                });
            }
        }
        for (i, c) in self.channels.iter().enumerate() {
            for f in &CHANNEL_FIELDS {
                let value = (f.get)(c);
                let max = channel_max(f, c);
                if value < f.min || value > max {
                    return Err(LimitError {
                        channel: Some(i as u8),
                        field: f.name,
                        value,
                        min: f.min,
                        max,
                    });
                }
            }
        }
        Ok(())
    }

    /// The stricter of each value of `self` and `other` (see
    /// [`ChannelLimits::tighten`]; device-wide: the fewer channels, the shorter
    /// watchdog timeout and scheduling delay, the larger gap between channels).
    pub fn tighten(&self, other: &Limits) -> Limits {
        let mut out = *self;
        for f in &DEVICE_FIELDS {
            (f.set)(&mut out, f.stricter.pick((f.get)(self), (f.get)(other)));
        }
        for (c, o) in out.channels.iter_mut().zip(other.channels.iter()) {
            *c = c.tighten(o);
        }
        out
    }

    /// The limits of channel `c`, if it is in use.
    pub fn channel(&self, c: u8) -> Option<&ChannelLimits> {
        if c < self.channel_count {
            self.channels.get(usize::from(c))
        } else {
            None
        }
    }
}
