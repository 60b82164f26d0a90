//! The supervisor: the decision on every command.

use super::duty::DutyWindow;
use super::events::{Event, Raw, Reason};
use super::limits::{LimitError, Limits, MAX_CHANNELS};
use crate::stim::{quantize, BiphasicPulse, Phase, PulseCommand};
use crate::Real;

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

pub(super) fn ua_to_ma(x: u32) -> f64 {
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
        // Trains: a pause longer than the train break starts a new one, which ramps up
        // from zero. A pause longer than the ramp break (shorter only in tightened
        // limits) restarts the ramp within the train: increases then count from zero,
        // decreases still from the previous pulse.
        let pause = last_pulse_us.map(|last| t_us.saturating_sub(last));
        let new_train = pause.is_none_or(|p| p > u64::from(lim.train_break_us));
        let (train_start, prev_amp, prev_width) = if new_train {
            (t_us, 0, 0)
        } else if ramp_from_zero {
            (train_start_us, 0, 0)
        } else {
            (train_start_us, last_amplitude_ua, last_width_us)
        };
        let ramp_restart = pause.is_some_and(|p| p > u64::from(lim.ramp_break_us));
        let (up_amp, up_width) = if ramp_restart {
            (0, 0)
        } else {
            (prev_amp, prev_width)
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
        // After a ramp restart within a train, no value may be within the step both of
        // zero and of the previous pulse (checked only then: the rare case).
        if ramp_restart
            && (prev_amp.saturating_sub(lim.max_amplitude_step_ua) > lim.max_amplitude_step_ua
                || prev_width.saturating_sub(lim.max_width_step_us) > lim.max_width_step_us)
        {
            let (p, l) = (Raw::Unsigned(pause.unwrap_or(0)), uint(lim.ramp_break_us));
            self.record(sink, ev(t_us, chan, Reason::RampConflict, p, Raw::ZERO, l));
            return None;
        }
        // Rate of change per pulse: at most a step above `up` and below `down` (the
        // two are the previous pulse but after a ramp restart, where `up` is zero;
        // `down - step ≤ up + step` by the check above).
        let step = |up: u32, down: u32, want: u32, max_step: u32| -> u32 {
            let hi = up.saturating_add(max_step);
            if want > hi {
                hi
            } else if want.saturating_add(max_step) < down {
                down - max_step
            } else {
                want
            }
        };
        let a2 = step(up_amp, prev_amp, amp, lim.max_amplitude_step_ua);
        let w2 = step(up_width, prev_width, width, lim.max_width_step_us);
        if a2 != amp {
            let l = ua(lim.max_amplitude_step_ua);
            self.record(
                sink,
                ev(t_us, chan, Reason::AmplitudeRateLimited, ua(amp), ua(a2), l),
            );
            amp = a2;
        }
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
