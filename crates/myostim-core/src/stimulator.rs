//! The pattern player: a stimulation pattern played through the scheduler and the
//! safety supervisor, tick by tick. The firmware runs exactly this, with a hardware
//! timer for the tick and a real output stage; the host's `pattern supervise` runs it
//! with a simulated clock. Same pattern, same limits, same ticks: the same pulses, bit
//! for bit.
//!
//! Each [`Stimulator::tick`] covering `[now, now + tick)`:
//! 1. lets the supervisor check its watchdog (outputs stop on a trip);
//! 2. takes, in order of nominal time (ties: lower channel first), every pulse the
//!    pattern asks for before `now + tick` ([`crate::pattern::PulseTimes`]: trains,
//!    bursts, ramps);
//! 3. places each on the shared output stage ([`Scheduler`]) and passes it to the
//!    supervisor at its placed time; what the supervisor lets out goes to the sink.
//!
//! A pattern is checked whole against the limits before anything plays
//! ([`check_pattern`]); one violation and it is refused.

use crate::pattern::{Channel, Pattern, Pulse, PulseCursor, Sample};
use crate::safety::{
    check_pattern, Event, EventSink, Limits, Quantized, Scheduler, Supervisor, MAX_CHANNELS,
};
use crate::stim::{quantize, BiphasicPulse, PulseCommand};
use crate::units::Micros;
use crate::Real;

/// Why a pattern cannot be played.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PlayError {
    /// The limits are unusable.
    Limits(crate::safety::LimitError),
    /// The pattern breaks the limits or its own structure; the first violation found
    /// and how many there are.
    Pattern {
        /// The first violation.
        first: crate::safety::Violation,
        /// How many violations in all.
        count: usize,
    },
}

impl core::error::Error for PlayError {}

impl core::fmt::Display for PlayError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            PlayError::Limits(e) => write!(f, "invalid limits: {e}"),
            PlayError::Pattern { first, count } => {
                write!(
                    f,
                    "the pattern breaks the limits ({count} violations; first: {first})"
                )
            }
        }
    }
}

/// The channels' samples a [`Player`] plays, given to it at each tick: a pattern's
/// channels, or any store that keeps the same samples for the whole play.
pub trait ChannelSamples<T> {
    /// The samples of channel `channel` (empty if there is no such channel).
    fn samples(&self, channel: usize) -> &[Sample<T>];
}

impl<T> ChannelSamples<T> for [Channel<'_, T>] {
    #[inline]
    fn samples(&self, channel: usize) -> &[Sample<T>] {
        self.get(channel).map_or(&[], |c| c.samples)
    }
}

/// The state of a pattern being played, without a borrow of the pattern: each
/// [`Player::tick`] is given the pattern's samples ([`ChannelSamples`], always the same
/// ones). A device that owns its pattern storage keeps a `Player` next to it;
/// [`Stimulator`] is a `Player` with its pattern borrowed.
#[derive(Debug, Clone)]
pub struct Player<T: Real = f32> {
    cursors: [Option<PulseCursor<T>>; MAX_CHANNELS],
    heads: [Option<Pulse<T>>; MAX_CHANNELS],
    /// How many of `heads` are the pattern's channels (the others stay `None`).
    channels: usize,
    /// Each channel's interphase gap (µs), and quantized (a channel's gap is constant).
    gaps: [(T, Option<u32>); MAX_CHANNELS],
    end: Micros,
    scheduler: Scheduler,
    supervisor: Supervisor,
}

impl<T: Real> Player<T> {
    /// Checks the pattern against the limits and prepares to play it from time 0; the
    /// watchdog is fed at 0.
    pub fn new(pattern: &Pattern<'_, T>, limits: Limits) -> Result<Self, PlayError> {
        limits.check().map_err(PlayError::Limits)?;
        let mut first = None;
        let count = check_pattern(pattern, &limits, |v| {
            if first.is_none() {
                first = Some(v);
            }
        });
        if let Some(first) = first {
            return Err(PlayError::Pattern { first, count });
        }
        let supervisor = Supervisor::new(limits, 0).map_err(PlayError::Limits)?;
        let mut cursors: [Option<PulseCursor<T>>; MAX_CHANNELS] = Default::default();
        let mut heads: [Option<Pulse<T>>; MAX_CHANNELS] = [None; MAX_CHANNELS];
        let mut gaps = [(T::zero(), Some(0)); MAX_CHANNELS];
        for (i, c) in pattern.channels.iter().enumerate().take(MAX_CHANNELS) {
            let mut p = c.cursor(pattern.end);
            if let Some(h) = heads.get_mut(i) {
                *h = p.next_pulse(c.samples);
            }
            if let Some(g) = gaps.get_mut(i) {
                let gap = T::from_f64(f64::from(c.train.interphase_gap_us));
                *g = (gap, quantize(gap, 1.0));
            }
            if let Some(s) = cursors.get_mut(i) {
                *s = Some(p);
            }
        }
        Ok(Player {
            cursors,
            heads,
            channels: pattern.channels.len().min(MAX_CHANNELS),
            gaps,
            end: pattern.end,
            scheduler: Scheduler::new(&limits),
            supervisor,
        })
    }

    /// The supervisor (to feed its watchdog, press the emergency stop, re-arm, read the
    /// counters).
    pub fn supervisor(&mut self) -> &mut Supervisor {
        &mut self.supervisor
    }

    /// The supervisor, read-only.
    pub fn supervisor_ref(&self) -> &Supervisor {
        &self.supervisor
    }

    /// The pattern's end.
    pub fn end(&self) -> Micros {
        self.end
    }

    /// True once every pulse the pattern asks for has been offered.
    pub fn finished(&self) -> bool {
        self.heads.iter().all(Option::is_none)
    }

    /// The nominal time (µs) of the next pulse the pattern asks for, if any: a tick
    /// `[now, now + tick)` offers a pulse exactly when this is before `now + tick`.
    pub fn next_pulse_us(&self) -> Option<u64> {
        self.earliest().map(|(_, t)| t)
    }

    /// The earliest pending pulse: its channel and nominal time.
    fn earliest(&self) -> Option<(usize, u64)> {
        let mut best: Option<(usize, u64)> = None;
        for (i, h) in self.heads.iter().enumerate().take(self.channels) {
            if let Some(p) = h {
                if best.is_none_or(|(_, t)| p.t.0 < t) {
                    best = Some((i, p.t.0));
                }
            }
        }
        best
    }

    /// Plays `[now_us, now_us + tick_us)` of the pattern whose samples are `samples`
    /// (those it was made from); emitted pulses go to `pulses`, events to `events`.
    /// Returns false when the outputs are disabled (e-stop or watchdog).
    pub fn tick<S: ChannelSamples<T> + ?Sized>(
        &mut self,
        samples: &S,
        now_us: u64,
        tick_us: u32,
        pulses: &mut impl FnMut(&BiphasicPulse),
        events: &mut impl EventSink,
    ) -> bool {
        let enabled = self.supervisor.tick(now_us, events);
        let until = now_us.saturating_add(u64::from(tick_us));
        // Bounded: each iteration consumes one pending pulse.
        while let Some((ch, t)) = self.earliest() {
            if t >= until {
                break;
            }
            let Some(pulse) = self.heads.get_mut(ch).and_then(Option::take) else {
                break;
            };
            if let (Some(cursor), Some(head)) = (self.cursors.get_mut(ch), self.heads.get_mut(ch)) {
                *head = cursor
                    .as_mut()
                    .and_then(|c| c.next_pulse(samples.samples(ch)));
            }
            let (gap, gap_q) = self.gaps.get(ch).copied().unwrap_or((T::zero(), Some(0)));
            let cmd = PulseCommand {
                channel: ch as u8,
                phase_width_us: pulse.pulse_width.us(),
                amplitude_ma: pulse.amplitude.ma(),
                interphase_gap_us: gap,
                biphasic: true,
            };
            // Quantized once, for the scheduler's bound and the supervisor's decision
            // (the channel's gap once for all its pulses): `Quantized::of(&cmd)`.
            let q = Quantized {
                width_us: quantize(cmd.phase_width_us, 1.0),
                amplitude_ua: quantize(cmd.amplitude_ma, 1000.0),
                gap_us: gap_q,
            };
            let duration = self.supervisor.duration_bound_quantized(cmd.channel, &q);
            match self.scheduler.place(t, duration) {
                Ok(start) => {
                    if let Some(p) = self.supervisor.submit_quantized(&cmd, &q, start, events) {
                        pulses(&p);
                    }
                }
                Err(delay) => {
                    self.supervisor.schedule_dropped(t, ch as u8, delay, events);
                }
            }
        }
        enabled && self.supervisor.outputs_enabled()
    }
}

/// A pattern being played (see the module docs): a [`Player`] and the pattern it
/// borrows.
#[derive(Debug, Clone)]
pub struct Stimulator<'a, T: Real = f32> {
    channels: &'a [Channel<'a, T>],
    player: Player<T>,
}

impl<'a, T: Real> Stimulator<'a, T> {
    /// Checks the pattern against the limits and prepares to play it from time 0; the
    /// watchdog is fed at 0.
    pub fn new(pattern: &Pattern<'a, T>, limits: Limits) -> Result<Self, PlayError> {
        Ok(Stimulator {
            channels: pattern.channels,
            player: Player::new(pattern, limits)?,
        })
    }

    /// The supervisor (to feed its watchdog, press the emergency stop, re-arm, read the
    /// counters).
    pub fn supervisor(&mut self) -> &mut Supervisor {
        self.player.supervisor()
    }

    /// The supervisor, read-only.
    pub fn supervisor_ref(&self) -> &Supervisor {
        self.player.supervisor_ref()
    }

    /// The pattern's end.
    pub fn end(&self) -> Micros {
        self.player.end()
    }

    /// True once every pulse the pattern asks for has been offered.
    pub fn finished(&self) -> bool {
        self.player.finished()
    }

    /// Plays `[now_us, now_us + tick_us)`; emitted pulses go to `pulses`, events to
    /// `events`. Returns false when the outputs are disabled (e-stop or watchdog).
    pub fn tick(
        &mut self,
        now_us: u64,
        tick_us: u32,
        pulses: &mut impl FnMut(&BiphasicPulse),
        events: &mut impl EventSink,
    ) -> bool {
        self.player
            .tick(self.channels, now_us, tick_us, pulses, events)
    }
}

/// Plays a whole pattern with a simulated clock: ticks of `tick_us` from 0 until the
/// pattern's end, the watchdog fed at every tick (a live host link). Returns the
/// supervisor's final state (its counters).
pub fn play<T: Real>(
    pattern: &Pattern<'_, T>,
    limits: Limits,
    tick_us: u32,
    mut pulses: impl FnMut(&BiphasicPulse),
    mut events: impl FnMut(&Event),
) -> Result<Supervisor, PlayError> {
    let mut s = Stimulator::new(pattern, limits)?;
    let tick = u64::from(tick_us.max(1));
    let mut now = 0u64;
    while now < s.end().0 {
        s.supervisor().feed(now);
        s.tick(now, tick_us.max(1), &mut pulses, &mut events);
        now += tick;
    }
    Ok(s.supervisor_ref().clone())
}
