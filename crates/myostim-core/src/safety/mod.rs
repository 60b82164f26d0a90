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

mod check;
mod duty;
mod events;
pub mod fields;
mod limits;
mod scheduler;
mod supervisor;
#[cfg(test)]
mod tests;

pub use check::{check_pattern, Violation, ViolationKind};
pub use events::{Event, Raw, Reason};
pub use limits::{
    ChannelLimits, LimitError, Limits, CURRENT_CEILING_UA, MAX_CHANNELS, WIDTH_CEILING_US,
};
pub use scheduler::Scheduler;
pub(crate) use supervisor::Quantized;
pub use supervisor::{Counts, EventSink, Supervisor};
