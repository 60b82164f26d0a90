//! The independent checker of the safety invariants, shared by the property tests
//! (`safety_properties.rs`) and the device-form fuzz run (`fuzz_device.rs`): it
//! recomputes every invariant of SAFETY.md from the operations, the emitted pulses and
//! the events, in order, in integer units, with no tolerance.

// Each test target uses part of it.
#![allow(dead_code)]

use std::collections::VecDeque;

use myostim_core::safety::{
    Event, Limits, Reason, Supervisor, CURRENT_CEILING_UA, MAX_CHANNELS, WIDTH_CEILING_US,
};
use myostim_core::stim::BiphasicPulse;
use proptest::test_runner::TestCaseError;

/// Fails the test case with a message unless the condition holds.
macro_rules! check {
    ($cond:expr, $($fmt:tt)*) => {
        if !$cond {
            return Err(TestCaseError::fail(format!($($fmt)*)));
        }
    };
}

// ---------------------------------------------------------------------------------
// The independent checker.
// ---------------------------------------------------------------------------------

pub const SECOND_US: u64 = 1_000_000;

#[derive(Debug, Clone, Default)]
pub struct ChanState {
    /// The last emitted pulse: (start µs, amplitude µA, width µs).
    pub last: Option<(u64, u32, u32)>,
    pub train_start: u64,
    /// A re-arm since the last pulse: the next pulse ramps up from zero.
    pub ramp_reset: bool,
    /// A NonFinite/Negative refusal since the last re-arm.
    pub faulted: bool,
    /// (start µs, on-time µs) of the pulses of the last second.
    pub on: VecDeque<(u64, u64)>,
}

/// Recomputes the invariants of SAFETY.md from what happened, in order.
pub struct Checker {
    pub limits: Limits,
    pub chans: Vec<ChanState>,
    /// End of the last emitted pulse on the output stage (µs).
    pub stage_end: Option<u64>,
    pub estop: bool,
    pub tripped: bool,
    pub last_feed: u64,
    /// A ChargeClamped event for (t, channel) not yet matched by its pulse.
    pub charge_clamped: Option<(u64, u8)>,
    /// Every event seen, for the counts.
    pub events: Vec<Event>,
    pub pulses: u64,
}

impl Checker {
    pub fn new(limits: Limits, t0: u64) -> Self {
        Checker {
            limits,
            chans: vec![ChanState::default(); MAX_CHANNELS],
            stage_end: None,
            estop: false,
            tripped: false,
            last_feed: t0,
            charge_clamped: None,
            events: Vec::new(),
            pulses: 0,
        }
    }

    pub fn starved(&self, t: u64) -> bool {
        t.saturating_sub(self.last_feed) > u64::from(self.limits.watchdog_timeout_us)
    }

    pub fn feed(&mut self, t: u64) {
        self.last_feed = self.last_feed.max(t);
    }

    pub fn estop(&mut self) {
        self.estop = true;
    }

    pub fn reset_estop(&mut self) {
        self.estop = false;
    }

    pub fn rearm(&mut self, t: u64, ok: bool) -> Result<(), TestCaseError> {
        check!(
            ok != self.estop,
            "rearm at {t} returned {ok} with the e-stop {}",
            self.estop
        );
        if ok {
            self.tripped = false;
            self.last_feed = t;
            for c in &mut self.chans {
                c.faulted = false;
                c.ramp_reset = true;
            }
        }
        Ok(())
    }

    /// The watchdog as the supervisor must see it at `t` (a tick, or a submit that got
    /// past the e-stop check).
    pub fn watch(&mut self, t: u64) {
        if self.starved(t) {
            self.tripped = true;
        }
    }

    /// After a tick: its result must be "outputs enabled" exactly when neither the
    /// e-stop is latched nor the watchdog tripped.
    pub fn tick_result(&self, t: u64, enabled: bool) -> Result<(), TestCaseError> {
        check!(
            enabled != (self.estop || self.tripped),
            "tick at {t}: outputs enabled = {enabled}, e-stop {}, watchdog tripped {}",
            self.estop,
            self.tripped
        );
        Ok(())
    }

    pub fn event(&mut self, e: &Event) -> Result<(), TestCaseError> {
        match e.reason {
            Reason::NonFinite | Reason::Negative => {
                let c = e.channel.map_or(MAX_CHANNELS, usize::from);
                check!(c < MAX_CHANNELS, "{:?} without a channel", e.reason);
                self.chans[c].faulted = true;
            }
            Reason::WatchdogTrip => {
                check!(
                    self.starved(e.t_us),
                    "watchdog trip at {} though fed at {}",
                    e.t_us,
                    self.last_feed
                );
                self.tripped = true;
            }
            Reason::ChargeClamped => {
                self.charge_clamped = e.channel.map(|c| (e.t_us, c));
            }
            _ => {}
        }
        self.events.push(*e);
        Ok(())
    }

    /// Follows an event's effect on the state (a fault, a charge clamp) without
    /// checking it: for a checker of one of the sets that the supervisor's limits were
    /// tightened from, whose watchdog may be slower than the supervisor's.
    pub fn follow_event(&mut self, e: &Event) {
        match e.reason {
            Reason::NonFinite | Reason::Negative => {
                if let Some(c) = e.channel.filter(|&c| usize::from(c) < MAX_CHANNELS) {
                    self.chans[usize::from(c)].faulted = true;
                }
            }
            Reason::ChargeClamped => self.charge_clamped = e.channel.map(|c| (e.t_us, c)),
            _ => {}
        }
    }

    /// Every invariant of one emitted pulse.
    pub fn pulse(&mut self, p: &BiphasicPulse) -> Result<(), TestCaseError> {
        let t = p.t_us;
        let ch = p.channel;
        // Faults: nothing while the e-stop is latched, the watchdog tripped or starved,
        // or the channel faulted.
        check!(
            !self.estop,
            "pulse at {t} while the emergency stop is latched"
        );
        check!(
            !self.tripped,
            "pulse at {t} after a watchdog trip, before a re-arm"
        );
        check!(
            !self.starved(t),
            "pulse at {t}: the watchdog was last fed at {} (timeout {} us)",
            self.last_feed,
            self.limits.watchdog_timeout_us
        );
        check!(
            ch < self.limits.channel_count,
            "pulse on channel {ch}, only {} in use",
            self.limits.channel_count
        );
        let lim = self.limits.channels[usize::from(ch)];
        let s = &self.chans[usize::from(ch)];
        check!(!s.faulted, "pulse at {t} on faulted channel {ch}");
        // Charge balance: exact, integer.
        check!(
            p.first == p.second,
            "unbalanced pulse at {t}: {:?} vs {:?}",
            p.first,
            p.second
        );
        let q = u64::from(p.first.amplitude_ua) * u64::from(p.first.width_us);
        check!(
            q == p.second.charge_pc() && q == p.charge_pc(),
            "charge mismatch at {t}"
        );
        let (a, w, g) = (p.first.amplitude_ua, p.first.width_us, p.interphase_gap_us);
        check!(a > 0 && w > 0, "empty pulse emitted at {t}: {a} uA, {w} us");
        // Absolute limits.
        check!(
            w <= lim.max_phase_width_us.min(WIDTH_CEILING_US) && w <= 420,
            "width {w} us at {t} above min({}, 420)",
            lim.max_phase_width_us
        );
        check!(
            a <= lim.max_amplitude_ua && a <= CURRENT_CEILING_UA,
            "amplitude {a} uA at {t} above {}",
            lim.max_amplitude_ua
        );
        check!(
            g <= lim.max_interphase_gap_us,
            "gap {g} us at {t} above {}",
            lim.max_interphase_gap_us
        );
        // Charge per phase (pC vs nC) and density (pC·100/mm² = pC/cm² vs nC/cm²).
        check!(
            q <= u64::from(lim.max_charge_per_phase_nc) * 1000,
            "charge {q} pC at {t} above {} nC",
            lim.max_charge_per_phase_nc
        );
        check!(
            q * 100
                <= u64::from(lim.max_charge_density_nc_per_cm2)
                    * 1000
                    * u64::from(lim.electrode_area_mm2),
            "charge density of {q} pC on {} mm2 at {t} above {} nC/cm2",
            lim.electrode_area_mm2,
            lim.max_charge_density_nc_per_cm2
        );
        // Minimum interval on the channel.
        if let Some((lt, _, _)) = s.last {
            check!(
                t - lt >= u64::from(lim.min_interval_us),
                "channel {ch}: pulses at {lt} and {t}, less than {} us apart",
                lim.min_interval_us
            );
        }
        // No overlap on the output stage, and the minimum gap.
        if let Some(end) = self.stage_end {
            check!(
                t >= end + u64::from(self.limits.min_channel_gap_us),
                "pulse at {t} (channel {ch}) starts before {end} + {} us",
                self.limits.min_channel_gap_us
            );
        }
        // Trains: a pause longer than train_break ends one; none lasts max_train_us.
        let pause = s.last.map(|(lt, _, _)| t - lt);
        let same_train = pause.is_some_and(|p| p <= u64::from(lim.train_break_us));
        let train_start = if same_train { s.train_start } else { t };
        check!(
            t - train_start < lim.max_train_us,
            "channel {ch}: train from {train_start} still going at {t} (max {} us)",
            lim.max_train_us
        );
        // Rate of change per pulse: from zero at a train's start and after a re-arm;
        // after a pause longer than ramp_break, increases from zero while decreases
        // still count from the previous pulse of the train.
        let (pa, pw) = match s.last {
            Some((_, la, lw)) if same_train && !s.ramp_reset => (la, lw),
            _ => (0, 0),
        };
        let ramp_restart = pause.is_some_and(|p| p > u64::from(lim.ramp_break_us));
        let (ua, uw) = if ramp_restart { (0, 0) } else { (pa, pw) };
        check!(
            a <= ua + lim.max_amplitude_step_ua && a + lim.max_amplitude_step_ua >= pa,
            "channel {ch} at {t}: amplitude {pa} -> {a} uA (up from {ua}), step limit {}",
            lim.max_amplitude_step_ua
        );
        let charge_clamped = self.charge_clamped == Some((t, ch));
        check!(
            w <= uw + lim.max_width_step_us,
            "channel {ch} at {t}: width {pw} -> {w} us (up from {uw}), step limit {}",
            lim.max_width_step_us
        );
        check!(
            charge_clamped || pw <= w + lim.max_width_step_us,
            "channel {ch} at {t}: width {pw} -> {w} us, step limit {} (no charge clamp)",
            lim.max_width_step_us
        );
        // Duty: on-time (both phases) of the pulses started in the last second.
        let s = &mut self.chans[usize::from(ch)];
        while s.on.front().is_some_and(|&(st, _)| st + SECOND_US <= t) {
            s.on.pop_front();
        }
        let this = 2 * u64::from(w);
        let total: u64 = s.on.iter().map(|&(_, x)| x).sum::<u64>() + this;
        check!(
            total <= u64::from(lim.max_on_time_per_s_us),
            "channel {ch}: {total} us of stimulation in the second up to {t} (max {})",
            lim.max_on_time_per_s_us
        );
        s.on.push_back((t, this));
        s.last = Some((t, a, w));
        s.train_start = train_start;
        s.ramp_reset = false;
        self.stage_end = Some(p.end_us());
        self.charge_clamped = None;
        self.pulses += 1;
        Ok(())
    }

    /// The supervisor's counters hold exactly the events seen, per channel and reason.
    pub fn counts(
        &self,
        s: &Supervisor,
        include: impl Fn(Reason) -> bool,
    ) -> Result<(), TestCaseError> {
        check!(
            s.emitted() == self.pulses,
            "supervisor says {} pulses, {} seen",
            s.emitted(),
            self.pulses
        );
        for r in Reason::ALL.into_iter().filter(|&r| include(r)) {
            for row in 0..=MAX_CHANNELS {
                let chan = (row < MAX_CHANNELS).then_some(row as u8);
                // Events of channels beyond MAX_CHANNELS (unknown) count device-wide.
                let row_of = |e: &Event| {
                    e.channel
                        .map_or(MAX_CHANNELS, |c| usize::from(c).min(MAX_CHANNELS))
                };
                let seen = self
                    .events
                    .iter()
                    .filter(|e| e.reason == r && row_of(e) == row)
                    .count();
                let counted = s.count(chan, r) as usize;
                check!(
                    seen == counted,
                    "{}: {seen} events on {chan:?}, {counted} counted",
                    r.name()
                );
            }
        }
        Ok(())
    }
}
