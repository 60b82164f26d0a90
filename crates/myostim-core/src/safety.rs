//! The safety supervisor: the last gate between any source of stimulation commands and
//! the output stage (SAFETY.md). Whatever a source asks, what leaves
//! [`Supervisor::submit`] is within the limits; every clamp, refusal and trip becomes an
//! [`Event`] with its reason, time and channel, and is counted.
//!
//! ## Limits
//!
//! [`Limits`] hold one [`ChannelLimits`] per output channel and the device-wide
//! settings. The absolute ceilings are constants of the code ([`PULSE_WIDTH_CEILING_US`],
//! [`DEVICE_MAX_CURRENT_MA`]); [`Limits::check`] refuses any configuration above them,
//! so configuration can only lower them, and [`Limits::tighten`] combines two sets by
//! keeping the stricter value of each.
//!
//! ## What `submit` does to a command, in order
//!
//! 1. Refuses it while the emergency stop is latched, while the watchdog is tripped (a
//!    watchdog that timed out trips now), for an unknown or faulted channel, for a time
//!    before the previous command's, and for a monophasic request.
//! 2. Refuses a non-finite or negative width, amplitude or gap, and puts the channel in
//!    its safe state (faulted: no output until [`Supervisor::rearm`]).
//! 3. Quantizes to whole µs and µA; a zero width or amplitude is no pulse (not an event).
//! 4. Refuses a pulse closer than `min_interval_us` to the channel's previous one.
//! 5. Starts a new train after a pause longer than `train_break_us` (the ramp state
//!    restarts from zero); refuses pulses once a train has lasted `max_train_us`.
//! 6. Clamps amplitude, width and interphase gap to their maxima.
//! 7. Limits the change from the channel's previous pulse to `max_amplitude_step_ua` and
//!    `max_width_step_us` (a step request becomes a ramp; at a train's start the
//!    previous pulse counts as zero, so every train ramps up).
//! 8. Shortens the width so the phase's charge and charge density stay within their
//!    limits (a width of 0 left is a refusal).
//! 9. Refuses a pulse that would take the channel's on-time (both phases) in the last
//!    second above `max_on_time_per_s_us`, or that would overlap the previous pulse of
//!    any channel on the output stage (less than `min_channel_gap_us` after its end).
//! 10. Emits a symmetric biphasic pulse: the second phase mirrors the first, so the
//!     charge balances exactly.
//!
//! ## Faults
//!
//! * Watchdog: if [`Supervisor::feed`] is not called within `watchdog_timeout_us`, the
//!   next [`Supervisor::tick`] or `submit` trips it: all outputs stop until
//!   [`Supervisor::rearm`].
//! * Emergency stop ([`Supervisor::emergency_stop`]): latches at once; only
//!   [`Supervisor::reset_emergency_stop`] clears it (and a re-arm is then needed if the
//!   watchdog had tripped meanwhile).
//!
//! Everything here is integer arithmetic on the quantized command, allocation-free and
//! panic-free, so the host and the MCU take the same decisions bit for bit.

use crate::pattern::{Pattern, PatternError, Sample};
use crate::stim::{quantize, BiphasicPulse, Phase, PulseCommand};
use crate::units::{DEVICE_MAX_CURRENT_MA, PULSE_WIDTH_CEILING_US};
use crate::Real;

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
    /// A pause longer than this ends a train (µs).
    pub train_break_us: u32,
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
        max_train_us: 60_000_000,
        max_charge_per_phase_nc: 4_000,
        electrode_area_mm2: 20,
        max_charge_density_nc_per_cm2: 30_000,
        max_amplitude_step_ua: 2_000,
        max_width_step_us: 50,
        max_interphase_gap_us: 200,
        max_on_time_per_s_us: 50_000,
    };

    /// The stricter of each value of `self` and `other`.
    pub fn tighten(&self, other: &ChannelLimits) -> ChannelLimits {
        ChannelLimits {
            max_amplitude_ua: self.max_amplitude_ua.min(other.max_amplitude_ua),
            max_phase_width_us: self.max_phase_width_us.min(other.max_phase_width_us),
            min_frequency_mhz: self.min_frequency_mhz.max(other.min_frequency_mhz),
            max_frequency_mhz: self.max_frequency_mhz.min(other.max_frequency_mhz),
            min_interval_us: self.min_interval_us.max(other.min_interval_us),
            train_break_us: self.train_break_us.min(other.train_break_us),
            max_train_us: self.max_train_us.min(other.max_train_us),
            max_charge_per_phase_nc: self
                .max_charge_per_phase_nc
                .min(other.max_charge_per_phase_nc),
            // A smaller area means a higher density for the same charge: stricter.
            electrode_area_mm2: self.electrode_area_mm2.min(other.electrode_area_mm2),
            max_charge_density_nc_per_cm2: self
                .max_charge_density_nc_per_cm2
                .min(other.max_charge_density_nc_per_cm2),
            max_amplitude_step_ua: self.max_amplitude_step_ua.min(other.max_amplitude_step_ua),
            max_width_step_us: self.max_width_step_us.min(other.max_width_step_us),
            max_interphase_gap_us: self.max_interphase_gap_us.min(other.max_interphase_gap_us),
            max_on_time_per_s_us: self.max_on_time_per_s_us.min(other.max_on_time_per_s_us),
        }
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
    /// Checks every value against the code's ceilings and sane bounds.
    pub fn check(&self) -> Result<(), LimitError> {
        let dev = |field, value: u64, min: u64, max: u64| {
            if value < min || value > max {
                Err(LimitError {
                    channel: None,
                    field,
                    value,
                    min,
                    max,
                })
            } else {
                Ok(())
            }
        };
        dev(
            "channel_count",
            u64::from(self.channel_count),
            1,
            MAX_CHANNELS as u64,
        )?;
        dev(
            "watchdog_timeout_us",
            u64::from(self.watchdog_timeout_us),
            1_000,
            10_000_000,
        )?;
        dev(
            "min_channel_gap_us",
            u64::from(self.min_channel_gap_us),
            0,
            10_000,
        )?;
        dev(
            "max_schedule_delay_us",
            u64::from(self.max_schedule_delay_us),
            0,
            20_000,
        )?;
        for (i, c) in self.channels.iter().enumerate() {
            let ch = Some(i as u8);
            let chk = |field, value: u64, min: u64, max: u64| {
                if value < min || value > max {
                    Err(LimitError {
                        channel: ch,
                        field,
                        value,
                        min,
                        max,
                    })
                } else {
                    Ok(())
                }
            };
            chk(
                "max_amplitude_ua",
                u64::from(c.max_amplitude_ua),
                0,
                u64::from(CURRENT_CEILING_UA),
            )?;
            chk(
                "max_phase_width_us",
                u64::from(c.max_phase_width_us),
                0,
                u64::from(WIDTH_CEILING_US),
            )?;
            chk(
                "max_frequency_mhz",
                u64::from(c.max_frequency_mhz),
                1,
                200_000,
            )?;
            chk(
                "min_frequency_mhz",
                u64::from(c.min_frequency_mhz),
                1,
                u64::from(c.max_frequency_mhz),
            )?;
            chk(
                "min_interval_us",
                u64::from(c.min_interval_us),
                1_000,
                1_000_000,
            )?;
            chk(
                "train_break_us",
                u64::from(c.train_break_us),
                1_000,
                60_000_000,
            )?;
            chk("max_train_us", c.max_train_us, 1_000, 3_600_000_000)?;
            chk(
                "max_charge_per_phase_nc",
                u64::from(c.max_charge_per_phase_nc),
                0,
                100_000,
            )?;
            chk(
                "electrode_area_mm2",
                u64::from(c.electrode_area_mm2),
                1,
                1_000_000,
            )?;
            chk(
                "max_charge_density_nc_per_cm2",
                u64::from(c.max_charge_density_nc_per_cm2),
                0,
                1_000_000,
            )?;
            chk(
                "max_amplitude_step_ua",
                u64::from(c.max_amplitude_step_ua),
                1,
                u64::from(CURRENT_CEILING_UA),
            )?;
            chk(
                "max_width_step_us",
                u64::from(c.max_width_step_us),
                1,
                u64::from(WIDTH_CEILING_US),
            )?;
            chk(
                "max_interphase_gap_us",
                u64::from(c.max_interphase_gap_us),
                0,
                1_000,
            )?;
            chk(
                "max_on_time_per_s_us",
                u64::from(c.max_on_time_per_s_us),
                0,
                1_000_000,
            )?;
        }
        Ok(())
    }

    /// The stricter of each value of `self` and `other`.
    pub fn tighten(&self, other: &Limits) -> Limits {
        let mut channels = self.channels;
        for (c, o) in channels.iter_mut().zip(other.channels.iter()) {
            *c = c.tighten(o);
        }
        Limits {
            channel_count: self.channel_count.min(other.channel_count),
            channels,
            watchdog_timeout_us: self.watchdog_timeout_us.min(other.watchdog_timeout_us),
            min_channel_gap_us: self.min_channel_gap_us.max(other.min_channel_gap_us),
            max_schedule_delay_us: self.max_schedule_delay_us.min(other.max_schedule_delay_us),
        }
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

/// Why an event happened. The discriminant indexes the counters.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum Reason {
    /// Amplitude clamped to the channel maximum (values in mA).
    AmplitudeClamped = 0,
    /// Width clamped to the channel maximum (µs).
    WidthClamped,
    /// Interphase gap clamped to the maximum (µs).
    GapClamped,
    /// Amplitude change limited to the per-pulse step (mA).
    AmplitudeRateLimited,
    /// Width change limited to the per-pulse step (µs).
    WidthRateLimited,
    /// Width shortened to respect the charge or charge-density limit (µs; limit in nC).
    ChargeClamped,
    /// Refused: a width, amplitude or gap was NaN or ±∞; the channel is faulted.
    NonFinite,
    /// Refused: a width, amplitude or gap was negative; the channel is faulted.
    Negative,
    /// Refused: a monophasic pulse was asked for.
    Monophasic,
    /// Refused: no such channel, or not in use.
    UnknownChannel,
    /// Refused: the channel is faulted until re-armed.
    ChannelFaulted,
    /// Refused: earlier than the previous command.
    OutOfOrder,
    /// Refused: closer than the minimum interval to the channel's previous pulse (µs).
    TooSoon,
    /// Refused: the train has lasted its maximum (µs).
    TrainTooLong,
    /// Refused: the on-time in the last second would exceed its maximum (µs).
    DutyExceeded,
    /// Refused: would overlap another channel's pulse on the output stage (µs).
    Overlap,
    /// Dropped by the scheduler: keeping channels apart would delay it too much (µs).
    ScheduleDelayExceeded,
    /// Refused: the emergency stop is latched.
    EmergencyStopActive,
    /// Refused: the watchdog has tripped.
    WatchdogTripped,
    /// The watchdog timed out: all outputs stop (values in µs since the last feed).
    WatchdogTrip,
    /// The emergency stop was pressed: all outputs stop.
    EmergencyStop,
    /// The emergency stop was reset.
    EmergencyStopReset,
    /// Re-armed after a watchdog trip or channel faults.
    Rearmed,
    /// A re-arm was refused because the emergency stop is latched.
    RearmRefused,
}

impl Reason {
    /// How many reasons there are.
    pub const COUNT: usize = 24;

    /// Every reason, in discriminant order.
    pub const ALL: [Reason; Reason::COUNT] = [
        Reason::AmplitudeClamped,
        Reason::WidthClamped,
        Reason::GapClamped,
        Reason::AmplitudeRateLimited,
        Reason::WidthRateLimited,
        Reason::ChargeClamped,
        Reason::NonFinite,
        Reason::Negative,
        Reason::Monophasic,
        Reason::UnknownChannel,
        Reason::ChannelFaulted,
        Reason::OutOfOrder,
        Reason::TooSoon,
        Reason::TrainTooLong,
        Reason::DutyExceeded,
        Reason::Overlap,
        Reason::ScheduleDelayExceeded,
        Reason::EmergencyStopActive,
        Reason::WatchdogTripped,
        Reason::WatchdogTrip,
        Reason::EmergencyStop,
        Reason::EmergencyStopReset,
        Reason::Rearmed,
        Reason::RearmRefused,
    ];

    /// A stable snake_case name (CSV, MCAP, logs).
    pub fn name(self) -> &'static str {
        match self {
            Reason::AmplitudeClamped => "amplitude_clamped",
            Reason::WidthClamped => "width_clamped",
            Reason::GapClamped => "gap_clamped",
            Reason::AmplitudeRateLimited => "amplitude_rate_limited",
            Reason::WidthRateLimited => "width_rate_limited",
            Reason::ChargeClamped => "charge_clamped",
            Reason::NonFinite => "non_finite",
            Reason::Negative => "negative",
            Reason::Monophasic => "monophasic",
            Reason::UnknownChannel => "unknown_channel",
            Reason::ChannelFaulted => "channel_faulted",
            Reason::OutOfOrder => "out_of_order",
            Reason::TooSoon => "too_soon",
            Reason::TrainTooLong => "train_too_long",
            Reason::DutyExceeded => "duty_exceeded",
            Reason::Overlap => "overlap",
            Reason::ScheduleDelayExceeded => "schedule_delay_exceeded",
            Reason::EmergencyStopActive => "emergency_stop_active",
            Reason::WatchdogTripped => "watchdog_tripped",
            Reason::WatchdogTrip => "watchdog_trip",
            Reason::EmergencyStop => "emergency_stop",
            Reason::EmergencyStopReset => "emergency_stop_reset",
            Reason::Rearmed => "rearmed",
            Reason::RearmRefused => "rearm_refused",
        }
    }

    /// The unit of the event's `requested`, `applied` and `limit` values ("" if none).
    pub fn unit(self) -> &'static str {
        match self {
            Reason::AmplitudeClamped | Reason::AmplitudeRateLimited => "mA",
            Reason::WidthClamped
            | Reason::WidthRateLimited
            | Reason::ChargeClamped
            | Reason::GapClamped
            | Reason::TooSoon
            | Reason::TrainTooLong
            | Reason::DutyExceeded
            | Reason::Overlap
            | Reason::ScheduleDelayExceeded
            | Reason::WatchdogTrip => "us",
            _ => "",
        }
    }

    /// True for a clamp (the pulse went out, changed); false for a refusal or a trip.
    pub fn is_clamp(self) -> bool {
        matches!(
            self,
            Reason::AmplitudeClamped
                | Reason::WidthClamped
                | Reason::GapClamped
                | Reason::AmplitudeRateLimited
                | Reason::WidthRateLimited
                | Reason::ChargeClamped
        )
    }
}

/// One clamp, refusal or trip.
///
/// The supervisor records its three values as it found them, in integers (no f64
/// arithmetic on the MCU, whose FPU is single precision): see [`Raw`]. The methods
/// [`Event::requested`], [`Event::applied`] and [`Event::limit`] give them as f64 in the
/// unit of [`Reason::unit`] (nC for a charge limit).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Event {
    /// When (µs on the stimulation clock).
    pub t_us: u64,
    /// The channel, or `None` for a device-wide event.
    pub channel: Option<u8>,
    /// Why.
    pub reason: Reason,
    /// What was asked: see [`Event::requested`].
    pub requested_raw: Raw,
    /// What was applied: see [`Event::applied`].
    pub applied_raw: Raw,
    /// The limit involved: see [`Event::limit`].
    pub limit_raw: Raw,
}

/// One value of an [`Event`] as the supervisor found it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Raw {
    /// A whole number of the reason's unit (µs, a channel number, …).
    Unsigned(u64),
    /// A signed whole number of the reason's unit (µs).
    Signed(i64),
    /// Thousandths of the reason's unit (µA for mA, pC for nC).
    Milli(u64),
    /// A value as commanded (a non-finite or negative input), in the reason's unit.
    Real(f64),
}

impl Raw {
    /// Zero (no value).
    pub const ZERO: Raw = Raw::Unsigned(0);

    /// The value in the reason's unit, as f64: `n as f64`, or `n as f64 / 1000.0` for
    /// thousandths (correctly rounded, so exact for whole units).
    pub fn to_f64(self) -> f64 {
        match self {
            Raw::Unsigned(n) => n as f64,
            Raw::Signed(n) => n as f64,
            Raw::Milli(n) => n as f64 / 1000.0,
            Raw::Real(x) => x,
        }
    }
}

impl Event {
    /// What was asked (unit: [`Reason::unit`]; NaN where it was not a number).
    pub fn requested(&self) -> f64 {
        self.requested_raw.to_f64()
    }

    /// What was applied (same unit; 0 for a refusal).
    pub fn applied(&self) -> f64 {
        self.applied_raw.to_f64()
    }

    /// The limit involved (same unit, or nC for a charge limit; 0 if none).
    pub fn limit(&self) -> f64 {
        self.limit_raw.to_f64()
    }
}

/// The on-time of a channel in the last second, in buckets of 100 ms: the current
/// bucket and the ten before it, so the total covers at least the last full second
/// (between 1.0 and 1.1 s: conservative; with ten buckets it would cover only 0.9–1 s
/// and let up to one bucket's on-time more through in a sliding second).
///
/// Bucket `b` holds the on-time of `[b·100 ms, (b + 1)·100 ms)` in slot `b mod 11`. The
/// window keeps its total and the start of its current bucket, so that a pulse costs no
/// 64-bit division (emulated on the MCU, about 45 instructions each): crossing into
/// later buckets steps slot by slot (at most eleven), and only a pause of more than
/// 1.1 s, after which every bucket is empty, divides to find the new bucket.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct DutyWindow {
    buckets: [u32; DutyWindow::BUCKETS],
    /// The slot of the current bucket `b`, `b mod 11`.
    slot: usize,
    /// The start of the current bucket, `b·100 ms` (µs).
    start_us: u64,
    /// The sum of the buckets (µs).
    total_us: u64,
}

impl DutyWindow {
    const BUCKET_US: u64 = 100_000;
    const BUCKETS: usize = 11;

    fn new() -> Self {
        DutyWindow {
            buckets: [0; DutyWindow::BUCKETS],
            slot: 0,
            start_us: 0,
            total_us: 0,
        }
    }

    /// Moves the window to the bucket of `t_us` (µs), emptying the buckets it passes;
    /// an earlier time leaves it where it is.
    fn advance(&mut self, t_us: u64) {
        let mut passed = 0;
        // `start_us + BUCKET_US ≤ t_us` without overflow.
        while t_us.saturating_sub(self.start_us) >= Self::BUCKET_US {
            if passed == Self::BUCKETS {
                // Every bucket emptied: move straight to the bucket of `t_us`.
                let (b, slot) = match u32::try_from(t_us) {
                    // Hardware divisions below 2^32 µs (71 min).
                    Ok(t) => {
                        let b = t / Self::BUCKET_US as u32;
                        (u64::from(b), (b % Self::BUCKETS as u32) as usize)
                    }
                    Err(_) => {
                        let b = t_us / Self::BUCKET_US;
                        (b, (b % Self::BUCKETS as u64) as usize)
                    }
                };
                self.slot = slot;
                self.start_us = b * Self::BUCKET_US;
                return;
            }
            passed += 1;
            self.slot = if self.slot + 1 == Self::BUCKETS {
                0
            } else {
                self.slot + 1
            };
            if let Some(b) = self.buckets.get_mut(self.slot) {
                self.total_us = self.total_us.saturating_sub(u64::from(*b));
                *b = 0;
            }
            self.start_us += Self::BUCKET_US;
        }
    }

    /// The on-time in the window (µs).
    fn total(&self) -> u64 {
        self.total_us
    }

    /// Adds `on_us` (µs) to the current bucket (saturating at `u32::MAX`).
    fn add(&mut self, on_us: u32) {
        if let Some(b) = self.buckets.get_mut(self.slot) {
            let new = b.saturating_add(on_us);
            self.total_us += u64::from(new - *b);
            *b = new;
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct ChannelState {
    last_pulse_us: Option<u64>,
    train_start_us: u64,
    last_amplitude_ua: u32,
    last_width_us: u32,
    /// Set by a re-arm: the next pulse ramps up from zero. The timing state (last
    /// pulse, train start, duty) is kept, so a re-arm cannot shorten the minimum
    /// interval, lengthen the longest train or reset the duty window.
    ramp_from_zero: bool,
    faulted: bool,
    duty: DutyWindow,
}

impl ChannelState {
    fn new() -> Self {
        ChannelState {
            last_pulse_us: None,
            train_start_us: 0,
            last_amplitude_ua: 0,
            last_width_us: 0,
            ramp_from_zero: false,
            faulted: false,
            duty: DutyWindow::new(),
        }
    }
}

/// Receives events (implemented for every `FnMut(&Event)`).
pub trait EventSink {
    /// One event.
    fn event(&mut self, e: &Event);
}

impl<F: FnMut(&Event)> EventSink for F {
    fn event(&mut self, e: &Event) {
        self(e)
    }
}

/// Events counted per channel (the last row: device-wide).
pub type Counts = [[u32; Reason::COUNT]; MAX_CHANNELS + 1];

/// A command's width, amplitude and interphase gap quantized to whole µs, µA and µs
/// ([`quantize`]; `None` for NaN, ±∞ or a negative value).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Quantized {
    /// Phase width (µs).
    pub(crate) width_us: Option<u32>,
    /// Amplitude (µA).
    pub(crate) amplitude_ua: Option<u32>,
    /// Interphase gap (µs).
    pub(crate) gap_us: Option<u32>,
}

impl Quantized {
    /// `cmd` quantized.
    #[inline]
    pub(crate) fn of<T: Real>(cmd: &PulseCommand<T>) -> Self {
        Quantized {
            width_us: quantize(cmd.phase_width_us, 1.0),
            amplitude_ua: quantize(cmd.amplitude_ma, 1000.0),
            gap_us: quantize(cmd.interphase_gap_us, 1.0),
        }
    }
}

/// The safety supervisor (see the module docs).
#[derive(Debug, Clone)]
pub struct Supervisor {
    limits: Limits,
    channels: [ChannelState; MAX_CHANNELS],
    last_feed_us: u64,
    last_command_us: u64,
    watchdog_tripped: bool,
    estop: bool,
    stage_free_at: Option<u64>,
    counts: Counts,
    emitted: u64,
}

fn ev(
    t_us: u64,
    channel: Option<u8>,
    reason: Reason,
    requested: Raw,
    applied: Raw,
    limit: Raw,
) -> Event {
    Event {
        t_us,
        channel,
        reason,
        requested_raw: requested,
        applied_raw: applied,
        limit_raw: limit,
    }
}

/// A count of µs (or another whole unit) from a `u32` limit.
fn uint(x: u32) -> Raw {
    Raw::Unsigned(u64::from(x))
}

fn ua_to_ma(x: u32) -> f64 {
    // Whole mA (the usual case) without the division, emulated on the MCU: the same
    // value, as x/1000 is then exact.
    if x % 1000 == 0 {
        f64::from(x / 1000)
    } else {
        f64::from(x) / 1000.0
    }
}

/// µA, shown in mA.
fn ua(x: u32) -> Raw {
    Raw::Milli(u64::from(x))
}

impl Supervisor {
    /// A supervisor with these limits, its watchdog fed at `now_us`.
    pub fn new(limits: Limits, now_us: u64) -> Result<Self, LimitError> {
        limits.check()?;
        Ok(Supervisor {
            limits,
            channels: [ChannelState::new(); MAX_CHANNELS],
            last_feed_us: now_us,
            // Nothing before the supervisor's start is in order.
            last_command_us: now_us,
            watchdog_tripped: false,
            estop: false,
            stage_free_at: None,
            counts: [[0; Reason::COUNT]; MAX_CHANNELS + 1],
            emitted: 0,
        })
    }

    /// The limits in force.
    pub fn limits(&self) -> &Limits {
        &self.limits
    }

    /// The event counters, per channel and device-wide (last row).
    pub fn counts(&self) -> &Counts {
        &self.counts
    }

    /// How many times `reason` happened on `channel` (`None`: device-wide).
    pub fn count(&self, channel: Option<u8>, reason: Reason) -> u32 {
        let row = channel.map_or(MAX_CHANNELS, usize::from).min(MAX_CHANNELS);
        self.counts
            .get(row)
            .and_then(|r| r.get(reason as usize))
            .copied()
            .unwrap_or(0)
    }

    /// The total of one reason over all channels and the device.
    pub fn total(&self, reason: Reason) -> u64 {
        self.counts
            .iter()
            .map(|r| u64::from(r.get(reason as usize).copied().unwrap_or(0)))
            .sum()
    }

    /// Pulses emitted so far.
    pub fn emitted(&self) -> u64 {
        self.emitted
    }

    /// False while the emergency stop is latched or the watchdog is tripped: the output
    /// stage must then be held at zero.
    pub fn outputs_enabled(&self) -> bool {
        !self.estop && !self.watchdog_tripped
    }

    /// True while the emergency stop is latched.
    pub fn emergency_stopped(&self) -> bool {
        self.estop
    }

    /// True while the watchdog is tripped.
    pub fn watchdog_tripped(&self) -> bool {
        self.watchdog_tripped
    }

    /// True while channel `c` is faulted.
    pub fn channel_faulted(&self, c: u8) -> bool {
        self.channels.get(usize::from(c)).is_some_and(|s| s.faulted)
    }

    fn record(&mut self, sink: &mut impl EventSink, e: Event) {
        let row = e
            .channel
            .map_or(MAX_CHANNELS, usize::from)
            .min(MAX_CHANNELS);
        if let Some(c) = self
            .counts
            .get_mut(row)
            .and_then(|r| r.get_mut(e.reason as usize))
        {
            *c = c.saturating_add(1);
        }
        sink.event(&e);
    }

    /// The host link or controller is alive: resets the watchdog's timer.
    pub fn feed(&mut self, now_us: u64) {
        self.last_feed_us = self.last_feed_us.max(now_us);
    }

    /// Checks the watchdog at `now_us`; returns [`Supervisor::outputs_enabled`].
    pub fn tick(&mut self, now_us: u64, sink: &mut impl EventSink) -> bool {
        self.check_watchdog(now_us, sink);
        self.outputs_enabled()
    }

    fn check_watchdog(&mut self, now_us: u64, sink: &mut impl EventSink) {
        let silent = now_us.saturating_sub(self.last_feed_us);
        if !self.watchdog_tripped && silent > u64::from(self.limits.watchdog_timeout_us) {
            self.watchdog_tripped = true;
            let limit = uint(self.limits.watchdog_timeout_us);
            self.record(
                sink,
                ev(
                    now_us,
                    None,
                    Reason::WatchdogTrip,
                    Raw::Unsigned(silent),
                    Raw::ZERO,
                    limit,
                ),
            );
        }
    }

    /// Latches the emergency stop: nothing is emitted until
    /// [`Supervisor::reset_emergency_stop`].
    pub fn emergency_stop(&mut self, now_us: u64, sink: &mut impl EventSink) {
        if !self.estop {
            self.estop = true;
            self.record(
                sink,
                ev(
                    now_us,
                    None,
                    Reason::EmergencyStop,
                    Raw::ZERO,
                    Raw::ZERO,
                    Raw::ZERO,
                ),
            );
        }
    }

    /// Clears a latched emergency stop (an explicit act; nothing else clears it).
    pub fn reset_emergency_stop(&mut self, now_us: u64, sink: &mut impl EventSink) {
        if self.estop {
            self.estop = false;
            self.record(
                sink,
                ev(
                    now_us,
                    None,
                    Reason::EmergencyStopReset,
                    Raw::ZERO,
                    Raw::ZERO,
                    Raw::ZERO,
                ),
            );
        }
    }

    /// Re-arms after a watchdog trip or channel faults: clears them, feeds the
    /// watchdog, and makes every channel ramp up again from zero. The channels' timing
    /// (minimum interval, train length, duty window) carries on across it. Refused
    /// (returns false, with an event) while the emergency stop is latched.
    pub fn rearm(&mut self, now_us: u64, sink: &mut impl EventSink) -> bool {
        if self.estop {
            self.record(
                sink,
                ev(
                    now_us,
                    None,
                    Reason::RearmRefused,
                    Raw::ZERO,
                    Raw::ZERO,
                    Raw::ZERO,
                ),
            );
            return false;
        }
        self.watchdog_tripped = false;
        self.last_feed_us = now_us;
        for c in self.channels.iter_mut() {
            c.faulted = false;
            c.last_amplitude_ua = 0;
            c.last_width_us = 0;
            c.ramp_from_zero = true;
        }
        self.record(
            sink,
            ev(
                now_us,
                None,
                Reason::Rearmed,
                Raw::ZERO,
                Raw::ZERO,
                Raw::ZERO,
            ),
        );
        true
    }

    /// An upper bound of the duration (µs) of the pulse `cmd` would give, used by the
    /// scheduler to keep channels apart before the supervisor has decided.
    pub fn duration_bound<T: Real>(&self, cmd: &PulseCommand<T>) -> u64 {
        self.duration_bound_quantized(cmd.channel, &Quantized::of(cmd))
    }

    /// [`Supervisor::duration_bound`] of a command already quantized.
    pub(crate) fn duration_bound_quantized(&self, channel: u8, q: &Quantized) -> u64 {
        let Some(lim) = self.limits.channel(channel) else {
            return 0;
        };
        let w = q.width_us.unwrap_or(0).min(lim.max_phase_width_us);
        let g = q.gap_us.unwrap_or(0).min(lim.max_interphase_gap_us);
        2 * u64::from(w) + u64::from(g)
    }

    /// Decides what, if anything, goes out for `cmd` at `t_us` (see the module docs).
    pub fn submit<T: Real>(
        &mut self,
        cmd: &PulseCommand<T>,
        t_us: u64,
        sink: &mut impl EventSink,
    ) -> Option<BiphasicPulse> {
        self.submit_quantized(cmd, &Quantized::of(cmd), t_us, sink)
    }

    /// [`Supervisor::submit`] with `q = Quantized::of(cmd)` given (the pattern player
    /// quantizes each command once for both the scheduler's bound and the decision).
    pub(crate) fn submit_quantized<T: Real>(
        &mut self,
        cmd: &PulseCommand<T>,
        q: &Quantized,
        t_us: u64,
        sink: &mut impl EventSink,
    ) -> Option<BiphasicPulse> {
        let ch = cmd.channel;
        let chan = Some(ch);
        if self.estop {
            self.record(
                sink,
                ev(
                    t_us,
                    chan,
                    Reason::EmergencyStopActive,
                    Raw::ZERO,
                    Raw::ZERO,
                    Raw::ZERO,
                ),
            );
            return None;
        }
        self.check_watchdog(t_us, sink);
        if self.watchdog_tripped {
            self.record(
                sink,
                ev(
                    t_us,
                    chan,
                    Reason::WatchdogTripped,
                    Raw::ZERO,
                    Raw::ZERO,
                    Raw::ZERO,
                ),
            );
            return None;
        }
        let Some(lim) = self.limits.channel(ch).copied() else {
            self.record(
                sink,
                ev(
                    t_us,
                    None,
                    Reason::UnknownChannel,
                    uint(u32::from(ch)),
                    Raw::ZERO,
                    Raw::ZERO,
                ),
            );
            return None;
        };
        let idx = usize::from(ch);
        if self.channels.get(idx).is_some_and(|s| s.faulted) {
            self.record(
                sink,
                ev(
                    t_us,
                    chan,
                    Reason::ChannelFaulted,
                    Raw::ZERO,
                    Raw::ZERO,
                    Raw::ZERO,
                ),
            );
            return None;
        }
        if t_us < self.last_command_us {
            let last = Raw::Unsigned(self.last_command_us);
            self.record(
                sink,
                ev(
                    t_us,
                    chan,
                    Reason::OutOfOrder,
                    Raw::Unsigned(t_us),
                    Raw::ZERO,
                    last,
                ),
            );
            return None;
        }
        self.last_command_us = t_us;
        if !cmd.biphasic {
            self.record(
                sink,
                ev(
                    t_us,
                    chan,
                    Reason::Monophasic,
                    Raw::ZERO,
                    Raw::ZERO,
                    Raw::ZERO,
                ),
            );
            return None;
        }
        // Non-finite or negative: refuse and put the channel in its safe state.
        let raw = [cmd.phase_width_us, cmd.amplitude_ma, cmd.interphase_gap_us];
        if let Some(bad) = raw.iter().find(|x| !x.is_finite()) {
            let v = bad.to_f64();
            self.fault(idx);
            self.record(
                sink,
                ev(
                    t_us,
                    chan,
                    Reason::NonFinite,
                    Raw::Real(v),
                    Raw::ZERO,
                    Raw::ZERO,
                ),
            );
            return None;
        }
        if let Some(bad) = raw.iter().find(|x| **x < T::zero()) {
            let v = bad.to_f64();
            self.fault(idx);
            self.record(
                sink,
                ev(
                    t_us,
                    chan,
                    Reason::Negative,
                    Raw::Real(v),
                    Raw::ZERO,
                    Raw::ZERO,
                ),
            );
            return None;
        }
        let (Some(mut width), Some(mut amp), Some(mut gap)) =
            (q.width_us, q.amplitude_ua, q.gap_us)
        else {
            return None; // unreachable: checked above
        };
        if width == 0 || amp == 0 {
            return None; // no pulse asked for
        }
        // The channel's timing and ramp state (its duty window is updated in place below,
        // not copied).
        let (last_pulse_us, train_start_us, last_amplitude_ua, last_width_us, ramp_from_zero) =
            self.channels.get(idx).map_or((None, 0, 0, 0, false), |s| {
                (
                    s.last_pulse_us,
                    s.train_start_us,
                    s.last_amplitude_ua,
                    s.last_width_us,
                    s.ramp_from_zero,
                )
            });
        // Minimum interval between pulses of the channel.
        if let Some(last) = last_pulse_us {
            let since = t_us.saturating_sub(last);
            if since < u64::from(lim.min_interval_us) {
                let limit = uint(lim.min_interval_us);
                self.record(
                    sink,
                    ev(
                        t_us,
                        chan,
                        Reason::TooSoon,
                        Raw::Unsigned(since),
                        Raw::ZERO,
                        limit,
                    ),
                );
                return None;
            }
        }
        // Trains: a long pause starts a new one, which ramps up from zero.
        let new_train = last_pulse_us
            .is_none_or(|last| t_us.saturating_sub(last) > u64::from(lim.train_break_us));
        let (train_start, prev_amp, prev_width) = if new_train {
            (t_us, 0, 0)
        } else if ramp_from_zero {
            (train_start_us, 0, 0)
        } else {
            (train_start_us, last_amplitude_ua, last_width_us)
        };
        let train_len = t_us.saturating_sub(train_start);
        if train_len >= lim.max_train_us {
            let limit = Raw::Unsigned(lim.max_train_us);
            self.record(
                sink,
                ev(
                    t_us,
                    chan,
                    Reason::TrainTooLong,
                    Raw::Unsigned(train_len),
                    Raw::ZERO,
                    limit,
                ),
            );
            return None;
        }
        // Absolute clamps.
        if amp > lim.max_amplitude_ua {
            let (r, l) = (ua(amp), ua(lim.max_amplitude_ua));
            self.record(sink, ev(t_us, chan, Reason::AmplitudeClamped, r, l, l));
            amp = lim.max_amplitude_ua;
        }
        if width > lim.max_phase_width_us {
            let (r, l) = (uint(width), uint(lim.max_phase_width_us));
            self.record(sink, ev(t_us, chan, Reason::WidthClamped, r, l, l));
            width = lim.max_phase_width_us;
        }
        if gap > lim.max_interphase_gap_us {
            let (r, l) = (uint(gap), uint(lim.max_interphase_gap_us));
            self.record(sink, ev(t_us, chan, Reason::GapClamped, r, l, l));
            gap = lim.max_interphase_gap_us;
        }
        // Rate of change per pulse.
        let step = |prev: u32, want: u32, max_step: u32| -> u32 {
            if want > prev.saturating_add(max_step) {
                prev.saturating_add(max_step)
            } else if want.saturating_add(max_step) < prev {
                prev - max_step
            } else {
                want
            }
        };
        let a2 = step(prev_amp, amp, lim.max_amplitude_step_ua);
        if a2 != amp {
            let l = ua(lim.max_amplitude_step_ua);
            self.record(
                sink,
                ev(t_us, chan, Reason::AmplitudeRateLimited, ua(amp), ua(a2), l),
            );
            amp = a2;
        }
        let w2 = step(prev_width, width, lim.max_width_step_us);
        if w2 != width {
            let l = uint(lim.max_width_step_us);
            self.record(
                sink,
                ev(
                    t_us,
                    chan,
                    Reason::WidthRateLimited,
                    uint(width),
                    uint(w2),
                    l,
                ),
            );
            width = w2;
        }
        if amp == 0 || width == 0 {
            return None; // a downward ramp reached zero: the train ends
        }
        // Charge and charge density per phase.
        let max_pc = lim.max_charge_pc();
        if u64::from(amp) * u64::from(width) > max_pc {
            let w3 = (max_pc / u64::from(amp)).min(u64::from(width)) as u32;
            let limit_nc = Raw::Milli(max_pc);
            self.record(
                sink,
                ev(
                    t_us,
                    chan,
                    Reason::ChargeClamped,
                    uint(width),
                    uint(w3),
                    limit_nc,
                ),
            );
            width = w3;
            if width == 0 {
                return None;
            }
        }
        let pulse = BiphasicPulse::symmetric(
            t_us,
            ch,
            Phase {
                amplitude_ua: amp,
                width_us: width,
            },
            gap,
        );
        // Duty: on-time in the last second. The window is moved to `t_us` in place even
        // if the pulse is then refused: moving it to a time and later to a later one is
        // the same as moving it to the later one (and commands come in time order).
        let duty_us = self.channels.get_mut(idx).map_or(0, |s| {
            s.duty.advance(t_us);
            s.duty.total()
        });
        let on = 2 * u64::from(width);
        if duty_us + on > u64::from(lim.max_on_time_per_s_us) {
            let limit = uint(lim.max_on_time_per_s_us);
            self.record(
                sink,
                ev(
                    t_us,
                    chan,
                    Reason::DutyExceeded,
                    Raw::Unsigned(duty_us + on),
                    Raw::ZERO,
                    limit,
                ),
            );
            return None;
        }
        // Channel timing on the shared output stage.
        if let Some(free) = self.stage_free_at {
            let earliest = free.saturating_add(u64::from(self.limits.min_channel_gap_us));
            if t_us < earliest {
                let limit = uint(self.limits.min_channel_gap_us);
                // Negative (t_us < free); exact as today's `t as f64 - free as f64` below
                // 2^53 µs (285 years).
                let gap_now = Raw::Signed(t_us.wrapping_sub(free) as i64);
                self.record(
                    sink,
                    ev(t_us, chan, Reason::Overlap, gap_now, Raw::ZERO, limit),
                );
                return None;
            }
        }
        // Emit.
        if let Some(s) = self.channels.get_mut(idx) {
            s.duty.add(on as u32);
            s.last_pulse_us = Some(t_us);
            s.train_start_us = train_start;
            s.last_amplitude_ua = amp;
            s.last_width_us = width;
            s.ramp_from_zero = false;
        }
        self.stage_free_at = Some(pulse.end_us());
        self.emitted += 1;
        Some(pulse)
    }

    /// Records that the scheduler dropped a pulse of `channel` due at `t_us` because
    /// keeping the channels apart would have delayed it by `delay_us` (more than
    /// `max_schedule_delay_us`): an event, counted like the supervisor's own.
    pub fn schedule_dropped(
        &mut self,
        t_us: u64,
        channel: u8,
        delay_us: u64,
        sink: &mut impl EventSink,
    ) {
        let limit = uint(self.limits.max_schedule_delay_us);
        self.record(
            sink,
            ev(
                t_us,
                Some(channel),
                Reason::ScheduleDelayExceeded,
                Raw::Unsigned(delay_us),
                Raw::ZERO,
                limit,
            ),
        );
    }

    fn fault(&mut self, idx: usize) {
        if let Some(s) = self.channels.get_mut(idx) {
            s.faulted = true;
        }
    }
}

/// The scheduler of the shared output stage: gives each pulse a start at or after its
/// nominal time so that it begins at least `min_channel_gap_us` after the previous
/// pulse's end; a pulse that would be delayed more than `max_schedule_delay_us` is
/// dropped. Pulses must be offered in order of nominal time, ties in channel order.
/// Deterministic: the result depends on the sequence offered only.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Scheduler {
    free_at: Option<u64>,
    min_gap_us: u64,
    max_delay_us: u64,
}

impl Scheduler {
    /// A scheduler for the device settings of `limits`.
    pub fn new(limits: &Limits) -> Self {
        Scheduler {
            free_at: None,
            min_gap_us: u64::from(limits.min_channel_gap_us),
            max_delay_us: u64::from(limits.max_schedule_delay_us),
        }
    }

    /// The start for a pulse due at `nominal_us` lasting at most `duration_us`, or
    /// `Err(delay)` when it would need more than the allowed delay (then nothing is
    /// reserved).
    pub fn place(&mut self, nominal_us: u64, duration_us: u64) -> Result<u64, u64> {
        let start = match self.free_at {
            Some(free) => nominal_us.max(free.saturating_add(self.min_gap_us)),
            None => nominal_us,
        };
        let delay = start - nominal_us;
        if delay > self.max_delay_us {
            return Err(delay);
        }
        self.free_at = Some(start.saturating_add(duration_us));
        Ok(start)
    }
}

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

#[cfg(test)]
mod tests {
    use super::*;

    fn cmd(ch: u8, w: f32, ma: f32) -> PulseCommand<f32> {
        PulseCommand {
            channel: ch,
            phase_width_us: w,
            amplitude_ma: ma,
            interphase_gap_us: 100.0,
            biphasic: true,
        }
    }

    fn sup() -> Supervisor {
        Supervisor::new(Limits::default(), 0).unwrap()
    }

    #[test]
    fn a_step_request_becomes_a_ramp() {
        let mut s = sup();
        let mut ev = Vec::new();
        let mut amps = Vec::new();
        for k in 0..6u64 {
            let p = s.submit(&cmd(0, 300.0, 40.0), k * 50_000, &mut |e: &Event| {
                ev.push(*e)
            });
            amps.push(p.map(|p| p.first.amplitude_ua).unwrap_or(0));
        }
        assert_eq!(amps, vec![10_000, 20_000, 30_000, 40_000, 40_000, 40_000]);
        let widths_limited = ev
            .iter()
            .filter(|e| e.reason == Reason::WidthRateLimited)
            .count();
        assert_eq!(widths_limited, 2); // 100, 200, 300 µs
        assert_eq!(s.count(Some(0), Reason::AmplitudeRateLimited), 3);
    }

    #[test]
    fn clamps_to_limits_and_balances() {
        let mut limits = Limits::default();
        limits.channels[1].max_amplitude_ua = 30_000;
        limits.channels[1].max_amplitude_step_ua = 100_000;
        limits.channels[1].max_width_step_us = 420;
        let mut s = Supervisor::new(limits, 0).unwrap();
        let mut ev = Vec::new();
        let p = s
            .submit(&cmd(1, 500.0, 45.5), 0, &mut |e: &Event| ev.push(*e))
            .unwrap();
        assert_eq!(
            p.first,
            Phase {
                amplitude_ua: 30_000,
                width_us: 420
            }
        );
        assert!(p.is_balanced());
        assert_eq!(ev.len(), 2);
        assert_eq!(ev[0].reason, Reason::AmplitudeClamped);
        assert_eq!((ev[0].requested(), ev[0].applied()), (45.5, 30.0));
        assert_eq!(ev[1].reason, Reason::WidthClamped);
    }

    #[test]
    fn non_finite_faults_the_channel_until_rearm() {
        let mut s = sup();
        let mut ev = Vec::new();
        let mut sink = |e: &Event| ev.push(e.reason);
        assert!(s.submit(&cmd(2, f32::NAN, 10.0), 0, &mut sink).is_none());
        assert!(s.channel_faulted(2));
        assert!(s.submit(&cmd(2, 100.0, 10.0), 100_000, &mut sink).is_none());
        assert!(s.submit(&cmd(3, 100.0, 10.0), 200_000, &mut sink).is_some());
        assert!(s.rearm(300_000, &mut sink));
        assert!(s.submit(&cmd(2, 100.0, 10.0), 400_000, &mut sink).is_some());
        assert_eq!(
            ev,
            vec![Reason::NonFinite, Reason::ChannelFaulted, Reason::Rearmed]
        );
    }

    #[test]
    fn watchdog_and_emergency_stop() {
        let mut s = sup();
        let mut ev = Vec::new();
        let mut sink = |e: &Event| ev.push(e.reason);
        assert!(s.submit(&cmd(0, 100.0, 5.0), 10_000, &mut sink).is_some());
        // Not fed for more than 1 s: trips.
        assert!(!s.tick(1_000_001 + 1, &mut sink));
        assert!(s
            .submit(&cmd(0, 100.0, 5.0), 1_100_000, &mut sink)
            .is_none());
        s.feed(1_200_000); // feeding alone does not re-arm
        assert!(s
            .submit(&cmd(0, 100.0, 5.0), 1_300_000, &mut sink)
            .is_none());
        assert!(s.rearm(1_400_000, &mut sink));
        assert!(s
            .submit(&cmd(0, 100.0, 5.0), 1_500_000, &mut sink)
            .is_some());
        s.emergency_stop(1_600_000, &mut sink);
        assert!(
            !s.rearm(1_700_000, &mut sink),
            "re-arm does not clear an e-stop"
        );
        assert!(s
            .submit(&cmd(0, 100.0, 5.0), 1_800_000, &mut sink)
            .is_none());
        s.reset_emergency_stop(1_900_000, &mut sink);
        s.feed(1_900_000);
        assert!(s
            .submit(&cmd(0, 100.0, 5.0), 2_000_000, &mut sink)
            .is_some());
        assert_eq!(
            ev,
            vec![
                Reason::WatchdogTrip,
                Reason::WatchdogTripped,
                Reason::WatchdogTripped,
                Reason::Rearmed,
                Reason::EmergencyStop,
                Reason::RearmRefused,
                Reason::EmergencyStopActive,
                Reason::EmergencyStopReset,
            ]
        );
    }

    #[test]
    fn charge_density_shortens_the_width() {
        let mut limits = Limits::default();
        let c = &mut limits.channels[0];
        c.max_amplitude_step_ua = 100_000;
        c.max_width_step_us = 420;
        c.electrode_area_mm2 = 500; // 5 cm² at 2 µC/cm²: 10 µC
        let mut s = Supervisor::new(limits, 0).unwrap();
        let mut ev = Vec::new();
        let p = s
            .submit(&cmd(0, 400.0, 50.0), 0, &mut |e: &Event| ev.push(*e))
            .unwrap();
        assert_eq!(p.first.width_us, 200); // 50 mA × 200 µs = 10 µC
        assert_eq!(ev[0].reason, Reason::ChargeClamped);
        assert_eq!(ev[0].limit(), 10_000.0);
    }

    #[test]
    fn too_soon_overlap_and_train_length() {
        let mut limits = Limits::default();
        limits.channels[0].max_train_us = 200_000;
        let mut s = Supervisor::new(limits, 0).unwrap();
        let mut ev = Vec::new();
        let mut sink = |e: &Event| ev.push(e.reason);
        assert!(s.submit(&cmd(0, 100.0, 5.0), 0, &mut sink).is_some());
        // The first pulse ramped to 100 µs: the stage is free from 300 + 100 µs on.
        assert!(s.submit(&cmd(1, 100.0, 5.0), 350, &mut sink).is_none());
        assert!(s.submit(&cmd(0, 100.0, 5.0), 4_000, &mut sink).is_none()); // < 5 ms
        assert!(s.submit(&cmd(1, 100.0, 5.0), 3_000, &mut sink).is_none()); // out of order
        assert!(s.submit(&cmd(1, 100.0, 5.0), 4_250, &mut sink).is_some());
        for k in 1..=4u64 {
            s.feed(k * 50_000);
            s.submit(&cmd(0, 100.0, 5.0), k * 50_000, &mut sink);
        }
        assert!(s
            .submit(&cmd(0, 100.0, 5.0), 200_000 + 50_000, &mut sink)
            .is_none());
        assert!(ev.contains(&Reason::TooSoon));
        assert!(ev.contains(&Reason::Overlap));
        assert!(ev.contains(&Reason::OutOfOrder));
        assert!(ev.contains(&Reason::TrainTooLong));
    }

    #[test]
    fn a_rearm_keeps_the_channels_timing_and_ramps_up_again() {
        let mut limits = Limits::default();
        limits.channels[0].max_train_us = 100_000;
        let mut s = Supervisor::new(limits, 0).unwrap();
        let mut sink = |_: &Event| {};
        assert!(s.submit(&cmd(0, 100.0, 5.0), 0, &mut sink).is_some());
        assert!(s.rearm(1_000, &mut sink));
        // 2 ms after the last pulse: still too soon for a 5 ms minimum interval.
        assert!(s.submit(&cmd(0, 100.0, 5.0), 2_000, &mut sink).is_none());
        assert_eq!(s.count(Some(0), Reason::TooSoon), 1);
        // The train started at 0 goes on across the re-arm (max 100 ms), ramping
        // up from zero again.
        let p = s.submit(&cmd(0, 100.0, 25.0), 50_000, &mut sink).unwrap();
        assert_eq!(p.first.amplitude_ua, 10_000);
        assert!(s.rearm(60_000, &mut sink));
        assert!(s.submit(&cmd(0, 100.0, 5.0), 100_000, &mut sink).is_none());
        assert_eq!(s.count(Some(0), Reason::TrainTooLong), 1);
    }

    #[test]
    fn the_duty_window_covers_a_whole_sliding_second() {
        let mut limits = Limits::default();
        let c = &mut limits.channels[0];
        c.max_on_time_per_s_us = 8_400; // ten pulses of 2 × 420 µs
        c.max_width_step_us = 420;
        c.max_amplitude_step_ua = 100_000;
        let mut s = Supervisor::new(limits, 0).unwrap();
        let mut sink = |_: &Event| {};
        // Ten pulses late in the first 100 ms bucket, 5 ms apart.
        for k in 0..10u64 {
            s.feed(50_000 + k * 5_000);
            assert!(s
                .submit(&cmd(0, 420.0, 5.0), 50_000 + k * 5_000, &mut sink)
                .is_some());
        }
        // 1.06 s: the second up to now holds the pulses at 0.065–0.095 s.
        s.feed(1_060_000);
        assert!(s
            .submit(&cmd(0, 420.0, 5.0), 1_060_000, &mut sink)
            .is_none());
        assert_eq!(s.count(Some(0), Reason::DutyExceeded), 1);
    }

    /// The division-free window against the definition (bucket `t / 100 ms` in slot
    /// `bucket mod 11`, the buckets passed emptied, the total summed afresh), on random
    /// time sequences: steps within a bucket, across a few, and pauses beyond 1.1 s,
    /// near 2^32 µs and at the end of the u64 range.
    #[test]
    fn the_duty_window_keeps_the_definitions_buckets_and_total() {
        struct Reference {
            buckets: [u32; 11],
            current: u64,
        }
        impl Reference {
            fn advance(&mut self, t: u64) {
                let b = t / 100_000;
                if b > self.current {
                    for k in 1..=(b - self.current).min(11) {
                        self.buckets[((self.current + k) % 11) as usize] = 0;
                    }
                    self.current = b;
                }
            }
            fn add(&mut self, on: u32) {
                let slot = &mut self.buckets[(self.current % 11) as usize];
                *slot = slot.saturating_add(on);
            }
        }
        let mut x = 0x2545_f491_4f6c_dd1du64;
        let mut next = move || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            x
        };
        let mut checks = 0;
        for start in [0u64, (1 << 32) - 3_000_000, u64::MAX - 5_000_000] {
            for _ in 0..200 {
                let (mut w, mut r) = (
                    DutyWindow::new(),
                    Reference {
                        buckets: [0; 11],
                        current: 0,
                    },
                );
                let mut t = start;
                for _ in 0..300 {
                    t = t.saturating_add(match next() % 8 {
                        0..=3 => next() % 20_000,
                        4 | 5 => next() % 400_000,
                        6 => 1_000_000 + next() % 1_500_000,
                        _ => 0,
                    });
                    w.advance(t);
                    r.advance(t);
                    if next() % 2 == 0 {
                        let on = if next() % 50 == 0 {
                            u32::MAX - 7
                        } else {
                            (next() % 841) as u32
                        };
                        w.add(on);
                        r.add(on);
                    }
                    assert_eq!(
                        w.buckets[w.slot],
                        r.buckets[(r.current % 11) as usize],
                        "t {t}"
                    );
                    assert_eq!(
                        w.total(),
                        r.buckets.iter().map(|&b| u64::from(b)).sum::<u64>()
                    );
                    // Slot by slot, from the current one back.
                    for k in 0..11 {
                        assert_eq!(
                            w.buckets[(w.slot + 11 - k) % 11],
                            r.buckets[((r.current + 11 - k as u64) % 11) as usize]
                        );
                    }
                    checks += 1;
                }
            }
        }
        assert_eq!(checks, 3 * 200 * 300);
    }

    #[test]
    fn nothing_before_the_supervisors_start_is_in_order() {
        let mut s = Supervisor::new(Limits::default(), 10_000).unwrap();
        let mut ev = Vec::new();
        assert!(s
            .submit(&cmd(0, 100.0, 5.0), 5_000, &mut |e: &Event| ev
                .push(e.reason))
            .is_none());
        assert_eq!(ev, vec![Reason::OutOfOrder]);
    }

    #[test]
    fn scheduler_keeps_channels_apart() {
        let mut sch = Scheduler::new(&Limits::default());
        assert_eq!(sch.place(0, 940), Ok(0));
        assert_eq!(sch.place(0, 940), Ok(1040));
        assert_eq!(sch.place(1500, 500), Ok(2080));
        assert_eq!(sch.place(2100, 940), Ok(2680));
        assert_eq!(sch.place(2100, 940), Ok(3720));
        assert_eq!(sch.place(2100, 940), Err(2660)); // would start at 4760
    }

    #[test]
    fn limits_cannot_exceed_the_ceilings() {
        let mut l = Limits::default();
        l.channels[3].max_phase_width_us = 421;
        let e = l.check().unwrap_err();
        assert_eq!(
            (e.channel, e.field, e.value, e.max),
            (Some(3), "max_phase_width_us", 421, 420)
        );
        let mut l = Limits::default();
        l.channels[0].max_amplitude_ua = 130_001;
        assert!(l.check().is_err());
        let mut a = Limits::default();
        a.channels[0].max_amplitude_ua = 50_000;
        let mut b = Limits::default();
        b.channels[0].max_phase_width_us = 300;
        let t = a.tighten(&b);
        assert_eq!(
            (
                t.channels[0].max_amplitude_ua,
                t.channels[0].max_phase_width_us
            ),
            (50_000, 300)
        );
    }
}
