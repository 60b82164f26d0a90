//! Events: every clamp, refusal and trip, with its reason and values.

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
