//! Events: every clamp, refusal and trip, with its reason and values.

/// Defines [`Reason`] and its lists from one table: each row is a variant's doc, name,
/// stable snake_case name, the unit of its values, and whether it is a clamp (the pulse
/// went out, changed) rather than a refusal or a trip.
macro_rules! reasons {
    ($($(#[doc = $doc:literal])* $variant:ident, $name:literal, $unit:literal, $clamp:literal;)*) => {
        /// Why an event happened. The discriminant indexes the counters.
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
        #[repr(u8)]
        pub enum Reason {
            $($(#[doc = $doc])* $variant,)*
        }

        impl Reason {
            /// How many reasons there are.
            pub const COUNT: usize = [$(Reason::$variant),*].len();

            /// Every reason, in discriminant order.
            pub const ALL: [Reason; Reason::COUNT] = [$(Reason::$variant),*];

            /// A stable snake_case name (CSV, MCAP, logs).
            pub fn name(self) -> &'static str {
                match self {
                    $(Reason::$variant => $name,)*
                }
            }

            /// The unit of the event's `requested`, `applied` and `limit` values ("" if
            /// none).
            pub fn unit(self) -> &'static str {
                match self {
                    $(Reason::$variant => $unit,)*
                }
            }

            /// True for a clamp (the pulse went out, changed); false for a refusal or a
            /// trip.
            pub fn is_clamp(self) -> bool {
                match self {
                    $(Reason::$variant => $clamp,)*
                }
            }
        }
    };
}

reasons! {
    /// Amplitude clamped to the channel maximum (values in mA).
    AmplitudeClamped, "amplitude_clamped", "mA", true;
    /// Width clamped to the channel maximum (µs).
    WidthClamped, "width_clamped", "us", true;
    /// Interphase gap clamped to the maximum (µs).
    GapClamped, "gap_clamped", "us", true;
    /// Amplitude change limited to the per-pulse step (mA).
    AmplitudeRateLimited, "amplitude_rate_limited", "mA", true;
    /// Width change limited to the per-pulse step (µs).
    WidthRateLimited, "width_rate_limited", "us", true;
    /// Width shortened to respect the charge or charge-density limit (µs; limit in nC).
    ChargeClamped, "charge_clamped", "us", true;
    /// Refused: a width, amplitude or gap was NaN or ±∞; the channel is faulted.
    NonFinite, "non_finite", "", false;
    /// Refused: a width, amplitude or gap was negative; the channel is faulted.
    Negative, "negative", "", false;
    /// Refused: a monophasic pulse was asked for.
    Monophasic, "monophasic", "", false;
    /// Refused: no such channel, or not in use.
    UnknownChannel, "unknown_channel", "", false;
    /// Refused: the channel is faulted until re-armed.
    ChannelFaulted, "channel_faulted", "", false;
    /// Refused: earlier than the previous command.
    OutOfOrder, "out_of_order", "", false;
    /// Refused: closer than the minimum interval to the channel's previous pulse (µs).
    TooSoon, "too_soon", "us", false;
    /// Refused: the train has lasted its maximum (µs).
    TrainTooLong, "train_too_long", "us", false;
    /// Refused: the on-time in the last second would exceed its maximum (µs).
    DutyExceeded, "duty_exceeded", "us", false;
    /// Refused: would overlap another channel's pulse on the output stage (µs).
    Overlap, "overlap", "us", false;
    /// Dropped by the scheduler: keeping channels apart would delay it too much (µs).
    ScheduleDelayExceeded, "schedule_delay_exceeded", "us", false;
    /// Refused: the emergency stop is latched.
    EmergencyStopActive, "emergency_stop_active", "", false;
    /// Refused: the watchdog has tripped.
    WatchdogTripped, "watchdog_tripped", "", false;
    /// The watchdog timed out: all outputs stop (values in µs since the last feed).
    WatchdogTrip, "watchdog_trip", "us", false;
    /// The emergency stop was pressed: all outputs stop.
    EmergencyStop, "emergency_stop", "", false;
    /// The emergency stop was reset.
    EmergencyStopReset, "emergency_stop_reset", "", false;
    /// Re-armed after a watchdog trip or channel faults.
    Rearmed, "rearmed", "", false;
    /// A re-arm was refused because the emergency stop is latched.
    RearmRefused, "rearm_refused", "", false;
    /// Refused: a pause longer than the ramp break but within the train (limits
    /// tightened from two sets) restarts the ramp from zero, and no amplitude or width
    /// is within the step both of zero and of the previous pulse (µs: the pause, the
    /// ramp break).
    RampConflict, "ramp_conflict", "us", false;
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
