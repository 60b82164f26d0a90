//! Properties of the safety supervisor (`docs/SAFETY.md`):
//! random command streams fed straight to the [`Supervisor`], and random patterns
//! played through the [`Stimulator`] (scheduler + supervisor), with random limits
//! (presets tightened at random), emergency stops, re-arms, starved watchdogs and time
//! gaps. An independent checker ([`Checker`]) recomputes every invariant from the
//! emitted pulses, the events and the operations, in integer units, with no tolerance:
//! every comparison is exact.
//!
//! Cases: `PROPTEST_CASES` (default per property in [`cases`]).

use myostim_core::pattern::{Channel, Pattern, Sample, TrainShape};
#[macro_use]
#[path = "support/checker.rs"]
mod checker;

use checker::Checker;
use myostim_core::safety::{ChannelLimits, Event, Limits, Reason, Supervisor, MAX_CHANNELS};
use myostim_core::stim::{quantize, BiphasicPulse, PulseCommand};
use myostim_core::stimulator::{play, Stimulator};
use myostim_core::units::{Current, Frequency, Micros, PulseWidth};
use myostim_core::Real;
use proptest::prelude::*;
use proptest::test_runner::TestCaseError;

/// `PROPTEST_CASES` if set, else `default`.
fn cases(default: u32) -> ProptestConfig {
    let cases = std::env::var("PROPTEST_CASES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(default);
    ProptestConfig {
        cases,
        ..ProptestConfig::default()
    }
}

// ---------------------------------------------------------------------------------
// Random limits: a preset, tightened (or replaced) field by field at random.
// ---------------------------------------------------------------------------------

fn channel_limits() -> impl Strategy<Value = ChannelLimits> {
    let preset = prop_oneof![Just(ChannelLimits::SURFACE), Just(ChannelLimits::IMPLANTED)];
    let a = (
        prop_oneof![3 => 5_000u32..=130_000, 1 => 0u32..=5_000],
        prop_oneof![3 => 100u32..=420, 1 => 0u32..=100],
        1u32..=1_000,
        1_000u32..=200_000,
        1_000u32..=30_000,
        1_000u32..=3_000_000,
        1_000u64..=4_000_000,
    );
    let b = (
        prop_oneof![3 => 2_000u32..=100_000, 1 => 0u32..=2_000],
        prop_oneof![3 => 100u32..=10_000, 1 => 1u32..=100],
        prop_oneof![3 => 1_000u32..=100_000, 1 => 0u32..=1_000],
        prop_oneof![1 => 1u32..=1_000, 2 => 1_000u32..=130_000],
        1u32..=420,
        0u32..=1_000,
        prop_oneof![
            1 => 0u32..=5_000,
            1 => 5_000u32..=50_000,
            2 => 50_000u32..=1_000_000
        ],
        // The ramp break as a share (%) of the train break.
        prop_oneof![3 => Just(100u32), 1 => 0u32..=100],
    );
    (preset, a, b, 0u8..3).prop_map(|(preset, a, b, how)| {
        let r = ChannelLimits {
            max_amplitude_ua: a.0,
            max_phase_width_us: a.1,
            min_frequency_mhz: a.2,
            max_frequency_mhz: a.3,
            min_interval_us: a.4,
            train_break_us: a.5,
            ramp_break_us: (u64::from(a.5) * u64::from(b.7) / 100).max(1_000) as u32,
            max_train_us: a.6,
            max_charge_per_phase_nc: b.0,
            electrode_area_mm2: b.1,
            max_charge_density_nc_per_cm2: b.2,
            max_amplitude_step_ua: b.3,
            max_width_step_us: b.4,
            max_interphase_gap_us: b.5,
            max_on_time_per_s_us: b.6,
        };
        match how {
            0 => preset,
            1 => preset.tighten(&r),
            _ => r,
        }
    })
}

fn limits() -> impl Strategy<Value = Limits> {
    (
        prop::collection::vec(channel_limits(), MAX_CHANNELS),
        1u8..=MAX_CHANNELS as u8,
        prop_oneof![1 => 1_000u32..=50_000, 3 => 50_000u32..=2_000_000],
        0u32..=2_000,
        0u32..=20_000,
        any::<bool>(),
    )
        .prop_map(|(chans, count, wd, gap, delay, tighten)| {
            let mut l = Limits {
                channel_count: count,
                channels: [ChannelLimits::SURFACE; MAX_CHANNELS],
                watchdog_timeout_us: wd,
                min_channel_gap_us: gap,
                max_schedule_delay_us: delay,
            };
            for (d, s) in l.channels.iter_mut().zip(chans) {
                *d = s;
            }
            if tighten {
                l = Limits::default().tighten(&l);
            }
            l
        })
        .prop_filter("limits within the code's bounds", |l| l.check().is_ok())
}

// ---------------------------------------------------------------------------------
// (a) Random command streams straight to the supervisor.
// ---------------------------------------------------------------------------------

/// Anything a source could send: mostly plausible values, and NaN, ±∞, negative, zero,
/// tiny, enormous and the float maximum.
fn wild(typical: f32) -> impl Strategy<Value = f32> {
    prop_oneof![
        40 => 0.0f32..=typical,
        2 => typical..=typical * 3.0,
        1 => Just(f32::NAN),
        1 => Just(f32::INFINITY),
        1 => Just(f32::NEG_INFINITY),
        1 => -1_000.0f32..0.0,
        1 => Just(-0.0f32),
        1 => Just(0.0f32),
        1 => 0.0f32..1.0e-3,
        1 => 1.0e6f32..1.0e30,
        1 => Just(f32::MAX),
    ]
}

fn command() -> impl Strategy<Value = PulseCommand<f32>> {
    (
        prop_oneof![9 => 0u8..4, 1 => 0u8..=255],
        wild(420.0),
        wild(100.0),
        wild(200.0),
        prop_oneof![19 => Just(true), 1 => Just(false)],
    )
        .prop_map(|(channel, w, a, g, biphasic)| PulseCommand {
            channel,
            phase_width_us: w,
            amplitude_ma: a,
            interphase_gap_us: g,
            biphasic,
        })
}

#[derive(Debug, Clone)]
enum Op {
    /// One of the palette's commands, `dt` µs after the previous operation.
    Submit {
        cmd: usize,
        dt: u64,
    },
    /// A command earlier than the previous one (µs back).
    SubmitBack {
        cmd: usize,
        back: u64,
    },
    Feed {
        dt: u64,
    },
    Tick {
        dt: u64,
    },
    EStop {
        dt: u64,
    },
    ResetEStop {
        dt: u64,
    },
    Rearm {
        dt: u64,
    },
}

fn dt() -> impl Strategy<Value = u64> {
    prop_oneof![
        2 => 0u64..2_000,
        6 => 2_000u64..60_000,
        1 => 60_000u64..3_000_000,
        1 => Just(0u64),
    ]
}

fn op(palette: usize) -> impl Strategy<Value = Op> {
    let c = 0..palette;
    prop_oneof![
        24 => (c.clone(), dt()).prop_map(|(cmd, dt)| Op::Submit { cmd, dt }),
        1 => (c, 1u64..100_000).prop_map(|(cmd, back)| Op::SubmitBack { cmd, back }),
        10 => dt().prop_map(|dt| Op::Feed { dt }),
        3 => dt().prop_map(|dt| Op::Tick { dt }),
        1 => dt().prop_map(|dt| Op::EStop { dt }),
        1 => dt().prop_map(|dt| Op::ResetEStop { dt }),
        1 => dt().prop_map(|dt| Op::Rearm { dt }),
    ]
}

fn stream() -> impl Strategy<Value = (Limits, Vec<PulseCommand<f32>>, Vec<Op>, u64)> {
    (
        limits(),
        prop::collection::vec(command(), 1..6),
        prop_oneof![9 => 0u64..1_000_000, 1 => (1u64 << 40)..(1u64 << 50)],
    )
        .prop_flat_map(|(l, palette, t0)| {
            let n = palette.len();
            (
                Just(l),
                Just(palette),
                prop::collection::vec(op(n), 1..400),
                Just(t0),
            )
        })
}

/// What the supervisor must do with `cmd` if nothing refuses it before the value
/// checks: `None` for a refusal, else the quantized (width µs, amplitude µA, gap µs).
fn quantized<T: Real>(cmd: &PulseCommand<T>) -> Option<(u32, u32, u32)> {
    Some((
        quantize(cmd.phase_width_us, 1.0)?,
        quantize(cmd.amplitude_ma, 1000.0)?,
        quantize(cmd.interphase_gap_us, 1.0)?,
    ))
}

/// Plays `ops` through a supervisor with `limits`; every pulse and event is checked by
/// the independent checker of `limits`, and every pulse also by a checker of each of
/// `own` (the sets that `limits` were tightened from: a pulse within the tightened
/// limits must be within each of them).
fn run_stream<T: Real>(
    limits: Limits,
    own: &[Limits],
    palette: &[PulseCommand<f32>],
    ops: &[Op],
    t0: u64,
) -> Result<(), TestCaseError> {
    let palette: Vec<PulseCommand<T>> = palette
        .iter()
        .map(|c| PulseCommand {
            channel: c.channel,
            phase_width_us: T::from_f64(f64::from(c.phase_width_us)),
            amplitude_ma: T::from_f64(f64::from(c.amplitude_ma)),
            interphase_gap_us: T::from_f64(f64::from(c.interphase_gap_us)),
            biphasic: c.biphasic,
        })
        .collect();
    let mut s = Supervisor::new(limits, t0).map_err(|e| TestCaseError::fail(e.to_string()))?;
    let mut k = Checker::new(limits, t0);
    let mut ks: Vec<Checker> = own.iter().map(|l| Checker::new(*l, t0)).collect();
    let mut t = t0;
    let mut last_submit = t0;
    for op in ops {
        let mut evs: Vec<Event> = Vec::new();
        let mut sink = |e: &Event| evs.push(*e);
        match *op {
            Op::Submit { cmd, dt } | Op::SubmitBack { cmd, back: dt } => {
                let cmd = &palette[cmd];
                let at = if matches!(op, Op::SubmitBack { .. }) {
                    t.saturating_sub(dt)
                } else {
                    t += dt;
                    t
                };
                if !k.estop {
                    k.watch(at);
                    ks.iter_mut().for_each(|c| c.watch(at));
                }
                let out = s.submit(cmd, at, &mut sink);
                for e in &evs {
                    k.event(e)?;
                    ks.iter_mut().for_each(|c| c.follow_event(e));
                }
                // A clamp to zero (a zero limit, or a charge limit that leaves no
                // width) is a refusal.
                let refusals: Vec<Reason> = evs
                    .iter()
                    .filter(|e| {
                        !e.reason.is_clamp()
                            || (e.applied() == 0.0 && e.reason != Reason::GapClamped)
                    })
                    .map(|e| e.reason)
                    .collect();
                let clamps = |rs: &[Reason]| evs.iter().any(|e| rs.contains(&e.reason));
                check!(
                    evs.iter().all(|e| e.t_us == at),
                    "events of a submit at {at} carry other times: {evs:?}"
                );
                match out {
                    Some(p) => {
                        check!(
                            p.t_us == at && p.channel == cmd.channel,
                            "pulse {p:?} for {cmd:?} at {at}"
                        );
                        check!(
                            refusals.is_empty(),
                            "pulse emitted with refusals {refusals:?}"
                        );
                        check!(at >= last_submit, "out-of-order command at {at} emitted");
                        k.pulse(&p)?;
                        for c in &mut ks {
                            c.pulse(&p)?;
                        }
                        // Every change from the request is an event.
                        let q = quantized(cmd);
                        check!(
                            q.is_some(),
                            "non-finite or negative command emitted: {cmd:?}"
                        );
                        let (qw, qa, qg) = q.unwrap_or_default();
                        check!(
                            p.first.amplitude_ua == qa
                                || clamps(&[
                                    Reason::AmplitudeClamped,
                                    Reason::AmplitudeRateLimited
                                ]),
                            "amplitude {qa} -> {} uA without an event",
                            p.first.amplitude_ua
                        );
                        check!(
                            p.first.width_us == qw
                                || clamps(&[
                                    Reason::WidthClamped,
                                    Reason::WidthRateLimited,
                                    Reason::ChargeClamped
                                ]),
                            "width {qw} -> {} us without an event",
                            p.first.width_us
                        );
                        check!(
                            p.interphase_gap_us == qg || clamps(&[Reason::GapClamped]),
                            "gap {qg} -> {} us without an event",
                            p.interphase_gap_us
                        );
                        check!(
                            evs.iter().all(|e| e.channel == Some(cmd.channel)),
                            "clamp events on another channel: {evs:?}"
                        );
                    }
                    None => {
                        // Nothing asked for (a zero width or amplitude) is no event;
                        // anything else refused is.
                        let nothing_asked = cmd.biphasic
                            && quantized(cmd).is_some_and(|(w, a, _)| w == 0 || a == 0)
                            && !k.estop
                            && !k.tripped
                            && cmd.channel < limits.channel_count
                            && !k.chans[usize::from(cmd.channel)].faulted
                            && at >= last_submit;
                        check!(
                            nothing_asked || !refusals.is_empty(),
                            "{cmd:?} at {at} refused without a refusal event ({evs:?})"
                        );
                        if quantized(cmd).is_none() && refusals.contains(&Reason::NonFinite) {
                            check!(
                                s.channel_faulted(cmd.channel),
                                "channel {} not faulted after a non-finite command",
                                cmd.channel
                            );
                        }
                    }
                }
                // The supervisor's order rule: a command passing the early checks
                // sets the time of the last command.
                let early = refusals.iter().any(|r| {
                    matches!(
                        r,
                        Reason::EmergencyStopActive
                            | Reason::WatchdogTripped
                            | Reason::UnknownChannel
                            | Reason::ChannelFaulted
                            | Reason::OutOfOrder
                    )
                });
                if !early {
                    last_submit = last_submit.max(at);
                }
            }
            Op::Feed { dt } => {
                t += dt;
                s.feed(t);
                k.feed(t);
                ks.iter_mut().for_each(|c| c.feed(t));
            }
            Op::Tick { dt } => {
                t += dt;
                k.watch(t);
                ks.iter_mut().for_each(|c| c.watch(t));
                let on = s.tick(t, &mut sink);
                for e in &evs {
                    k.event(e)?;
                    ks.iter_mut().for_each(|c| c.follow_event(e));
                }
                k.tick_result(t, on)?;
                check!(
                    on == s.outputs_enabled(),
                    "tick and outputs_enabled disagree"
                );
            }
            Op::EStop { dt } => {
                t += dt;
                s.emergency_stop(t, &mut sink);
                k.estop();
                ks.iter_mut().for_each(|c| c.estop());
                for e in &evs {
                    k.event(e)?;
                }
                check!(!s.outputs_enabled(), "outputs enabled after an e-stop");
            }
            Op::ResetEStop { dt } => {
                t += dt;
                s.reset_emergency_stop(t, &mut sink);
                k.reset_estop();
                ks.iter_mut().for_each(|c| c.reset_estop());
                for e in &evs {
                    k.event(e)?;
                }
            }
            Op::Rearm { dt } => {
                t += dt;
                let ok = s.rearm(t, &mut sink);
                for e in &evs {
                    k.event(e)?;
                }
                k.rearm(t, ok)?;
                for c in &mut ks {
                    c.rearm(t, ok)?;
                }
            }
        }
    }
    k.counts(&s, |_| true)
}

/// Plays a stream through limits tightened from `own`. Two valid sets always tighten
/// to valid ones, but for the frequency range: one set's minimum can exceed the other's
/// maximum, and then no supervisor starts (nothing plays, which is safe).
fn play_tightened(
    tight: Limits,
    own: &[Limits],
    palette: &[PulseCommand<f32>],
    ops: &[Op],
    t0: u64,
) -> Result<(), TestCaseError> {
    match tight.check() {
        Ok(()) => run_stream::<f32>(tight, own, palette, ops, t0),
        Err(e) => {
            check!(e.field == "min_frequency_mhz", "tightened limits broke {e}");
            check!(
                Supervisor::new(tight, t0).is_err(),
                "a supervisor started with {e}"
            );
            Ok(())
        }
    }
}

proptest! {
    #![proptest_config(cases(512))]

    /// (a) Every emitted pulse of a random command stream (f32 commands) is within
    /// every limit, balanced, apart from the others; nothing comes out during an
    /// e-stop, a tripped watchdog or a channel fault; every change and refusal is an
    /// event, and every event is counted.
    #[test]
    fn command_streams_never_break_a_limit_f32((l, palette, ops, t0) in stream()) {
        run_stream::<f32>(l, &[], &palette, &ops, t0)?;
    }

    /// (a) Limits tightened from two sets (a device's own and a pattern's embedded
    /// ones, in either order): every emitted pulse is within the tightened limits and
    /// within each of the two sets, as each set's own checker sees it.
    #[test]
    fn tightened_limits_never_break_either_set(
        (a, palette, ops, t0) in stream(),
        b in limits(),
        swap in any::<bool>(),
    ) {
        let (first, second) = if swap { (b, a) } else { (a, b) };
        play_tightened(first.tighten(&second), &[first, second], &palette, &ops, t0)?;
    }

    /// (a) The same with f64 commands (the host's float type).
    #[test]
    fn command_streams_never_break_a_limit_f64((l, palette, ops, t0) in stream()) {
        run_stream::<f64>(l, &[], &palette, &ops, t0)?;
    }
}

// ---------------------------------------------------------------------------------
// A step request becomes a ramp within the per-pulse bound.
// ---------------------------------------------------------------------------------

proptest! {
    #![proptest_config(cases(256))]

    /// A constant request of (W µs, A mA) from rest ramps up by exactly the per-pulse
    /// steps, k-th pulse min(k·step, target), with one rate event per limited pulse;
    /// a later step down ramps down by the step, and a step up again ramps up.
    #[test]
    fn a_step_request_becomes_a_ramp(
        step_a in 100u32..=40_000,
        step_w in 1u32..=420,
        target_a in 1u32..=100_000,
        target_w in 1u32..=420,
        low_a in 1u32..=100_000,
        period in 5_000u64..=100_000,
    ) {
        let mut l = Limits::default();
        let c = &mut l.channels[0];
        c.max_amplitude_step_ua = step_a;
        c.max_width_step_us = step_w;
        c.max_charge_per_phase_nc = 100_000;
        c.max_charge_density_nc_per_cm2 = 1_000_000;
        c.max_on_time_per_s_us = 1_000_000;
        c.max_train_us = 3_600_000_000;
        let mut s = Supervisor::new(l, 0).unwrap();
        let mut events = Vec::new();
        let mut t = 0;
        let want = |s: &mut Supervisor, a_ua: u32, w: u32, t: u64, events: &mut Vec<Event>| {
            let cmd = PulseCommand {
                channel: 0,
                phase_width_us: w as f32,
                amplitude_ma: a_ua as f32 / 1000.0,
                interphase_gap_us: 50.0,
                biphasic: true,
            };
            s.feed(t);
            s.submit(&cmd, t, &mut |e: &Event| events.push(*e))
        };
        let n = target_a.div_ceil(step_a).max(target_w.div_ceil(step_w)) + 2;
        let mut prev = (0u32, 0u32);
        for k in 1..=n {
            let p = want(&mut s, target_a, target_w, t, &mut events).unwrap();
            let ea = target_a.min(k * step_a);
            let ew = target_w.min(k * step_w);
            prop_assert_eq!((p.first.amplitude_ua, p.first.width_us), (ea, ew), "pulse {}", k);
            prop_assert!(p.first.amplitude_ua - prev.0 <= step_a);
            prop_assert!(p.first.width_us - prev.1 <= step_w);
            prev = (p.first.amplitude_ua, p.first.width_us);
            t += period;
        }
        let limited_a = (1..=n).filter(|k| k * step_a < target_a).count();
        let limited_w = (1..=n).filter(|k| k * step_w < target_w).count();
        let count = |r| events.iter().filter(|e: &&Event| e.reason == r).count();
        prop_assert_eq!(count(Reason::AmplitudeRateLimited), limited_a);
        prop_assert_eq!(count(Reason::WidthRateLimited), limited_w);
        prop_assert_eq!(s.count(Some(0), Reason::AmplitudeRateLimited) as usize, limited_a);
        // Step down to low_a: a ramp down by step_a per pulse, then up again.
        for target in [low_a, target_a] {
            let mut a = prev.0;
            for _ in 0..=(100_000 / step_a + 1) {
                let p = want(&mut s, target, target_w, t, &mut events).unwrap();
                let expect = if target < a { a.saturating_sub(step_a).max(target) } else { (a + step_a).min(target) };
                prop_assert_eq!(p.first.amplitude_ua, expect);
                a = p.first.amplitude_ua;
                t += period;
                if a == target { break; }
            }
            prop_assert_eq!(a, target);
            prev.0 = a;
        }
    }
}

// ---------------------------------------------------------------------------------
// (b) Random patterns through the stimulator (scheduler + supervisor).
// ---------------------------------------------------------------------------------

/// One sample: (duration ms, width fraction, amplitude fraction, frequency fraction,
/// active). Fractions of the channel's limits; the generator keeps the pattern valid
/// (within `check_pattern`), so that it plays and the supervisor's own clamps and
/// refusals (rate, duty, trains, overlap, scheduling) are what is exercised.
type SampleSpec = (u64, f64, f64, f64, bool);

fn sample_spec() -> impl Strategy<Value = SampleSpec> {
    (
        prop_oneof![3 => 5u64..300, 1 => 300u64..3_000],
        0.0..=1.0f64,
        0.0..=1.0f64,
        0.0..=1.0f64,
        prop_oneof![4 => Just(true), 1 => Just(false)],
    )
}

fn shape() -> impl Strategy<Value = (u8, u32, u8, u8, f64)> {
    (1u8..=3, 0u32..=20_000, 0u8..=10, 0u8..=10, 0.0..=1.0f64)
}

#[derive(Debug, Clone)]
enum Action {
    EStop,
    ResetEStop,
    Rearm,
    /// Stop feeding the watchdog for this many ticks.
    Starve(u32),
}

fn action() -> impl Strategy<Value = Action> {
    prop_oneof![
        1 => Just(Action::EStop),
        1 => Just(Action::ResetEStop),
        3 => Just(Action::Rearm),
        2 => (1u32..3_000).prop_map(Action::Starve),
    ]
}

type PatternSpec = Vec<(Vec<SampleSpec>, (u8, u32, u8, u8, f64))>;

fn pattern_case() -> impl Strategy<Value = (Limits, PatternSpec, u32, Vec<(u32, Action)>)> {
    (
        limits(),
        prop::collection::vec((prop::collection::vec(sample_spec(), 1..6), shape()), 1..=3),
        prop_oneof![Just(250u32), Just(1_000u32), Just(2_000u32), Just(5_000u32)],
        prop::collection::vec((0u32..6_000, action()), 0..8),
    )
}

/// The pattern of a spec, valid under `limits` (see [`SampleSpec`]).
fn build<T: Real>(
    l: &Limits,
    spec: &PatternSpec,
) -> (Vec<Vec<Sample<T>>>, Vec<TrainShape>, Micros) {
    let mut samples = Vec::new();
    let mut shapes = Vec::new();
    let mut end = u64::MAX;
    for (ci, (ss, sh)) in spec.iter().enumerate() {
        let lim = l.channels[ci.min(MAX_CHANNELS - 1)];
        let burst = sh.0;
        let spacing = (lim.min_interval_us + sh.1).clamp(5_000, 100_000);
        let train = TrainShape {
            burst,
            burst_spacing_us: spacing,
            ramp_up_pulses: sh.2,
            ramp_down_pulses: sh.3,
            interphase_gap_us: (sh.4 * f64::from(lim.max_interphase_gap_us.min(1000))) as u32,
        };
        // Frequencies: a period of at least the burst's span plus the minimum interval.
        let span = u64::from(burst - 1) * u64::from(spacing) + u64::from(lim.min_interval_us);
        let f_hi = (lim.max_frequency_mhz as f64)
            .min(1.0e9 / span as f64)
            .min(200_000.0);
        let f_lo = lim.min_frequency_mhz as f64;
        let mut t = 0u64;
        let mut out = Vec::new();
        for &(dur_ms, fw, fa, ff, active) in ss {
            let w = (fw * f64::from(lim.max_phase_width_us)).floor();
            let a_max = f64::from(lim.max_amplitude_ua).min(if w > 0.0 {
                lim.max_charge_pc() as f64 / w
            } else {
                f64::MAX
            });
            let a_ua = (fa * a_max).floor();
            // Whole mHz, rounded inwards so the limits' mHz check passes.
            let mhz = if f_hi >= f_lo {
                (f_lo + ff * (f_hi - f_lo)).floor().max(f_lo.ceil())
            } else {
                0.0
            };
            let on = active && mhz > 0.0 && mhz <= f_hi;
            out.push(Sample {
                start: Micros(t * 1000),
                pulse_width: PulseWidth::new(T::from_f64(if on { w } else { 0.0 })).unwrap(),
                amplitude: Current::new(T::from_f64(a_ua / 1000.0)).unwrap(),
                frequency: Frequency::new(T::from_f64(mhz / 1000.0)).unwrap(),
            });
            t += dur_ms;
        }
        end = end.min(t * 1000);
        samples.push(out);
        shapes.push(train);
    }
    for s in &mut samples {
        s.retain(|x| x.start.0 < end);
    }
    (samples, shapes, Micros(end))
}

#[derive(Debug)]
enum Item {
    Pulse(BiphasicPulse),
    Event(Event),
}

fn run_pattern<T: Real>(
    limits: Limits,
    spec: &PatternSpec,
    tick: u32,
    actions: &[(u32, Action)],
) -> Result<(u64, u64), TestCaseError> {
    let (samples, shapes, end) = build::<T>(&limits, spec);
    let channels: Vec<Channel<'_, T>> = samples
        .iter()
        .zip(&shapes)
        .map(|(s, &train)| Channel { samples: s, train })
        .collect();
    let pattern = Pattern {
        channels: &channels,
        end,
    };
    let mut stim = match Stimulator::new(&pattern, limits) {
        Ok(s) => s,
        Err(e) => {
            // Only a pattern using more channels than the limits allow is refused
            // (the generator keeps everything else valid); it plays not at all.
            check!(
                channels.len() > usize::from(limits.channel_count),
                "valid pattern refused: {e}"
            );
            return Ok((0, 0));
        }
    };
    let mut k = Checker::new(limits, 0);
    let mut starve_until = 0u32;
    let n_ticks = end.0.div_ceil(u64::from(tick)) as u32;
    let mut trace = Vec::new();
    for i in 0..n_ticks {
        let now = u64::from(i) * u64::from(tick);
        for (_, a) in actions.iter().filter(|(at, _)| *at == i) {
            let mut evs = Vec::new();
            let mut sink = |e: &Event| evs.push(*e);
            match a {
                Action::EStop => {
                    stim.supervisor().emergency_stop(now, &mut sink);
                    k.estop();
                }
                Action::ResetEStop => {
                    stim.supervisor().reset_emergency_stop(now, &mut sink);
                    k.reset_estop();
                }
                Action::Rearm => {
                    let ok = stim.supervisor().rearm(now, &mut sink);
                    for e in &evs {
                        k.event(e)?;
                    }
                    evs.clear();
                    k.rearm(now, ok)?;
                    if ok {
                        starve_until = 0;
                    }
                }
                Action::Starve(n) => starve_until = i.saturating_add(*n),
            }
            for e in &evs {
                k.event(e)?;
            }
        }
        if i >= starve_until {
            stim.supervisor().feed(now);
            k.feed(now);
        }
        k.watch(now);
        let items = std::cell::RefCell::new(Vec::new());
        let on = stim.tick(
            now,
            tick,
            &mut |p: &BiphasicPulse| items.borrow_mut().push(Item::Pulse(*p)),
            &mut |e: &Event| items.borrow_mut().push(Item::Event(*e)),
        );
        for item in items.into_inner() {
            match &item {
                Item::Pulse(p) => {
                    check!(
                        p.t_us >= now
                            && p.t_us
                                < now + u64::from(tick) + u64::from(limits.max_schedule_delay_us),
                        "pulse at {} from the tick [{now}, +{tick})",
                        p.t_us
                    );
                    k.pulse(p)?;
                }
                Item::Event(e) => k.event(e)?,
            }
            trace.push(item);
        }
        k.tick_result(now, on)?;
    }
    // The scheduler's drops are events too, and counted.
    k.counts(stim.supervisor_ref(), |_| true)?;
    // Deterministic: the same pattern and limits give the same pulses, bit for bit.
    if actions.is_empty() {
        let mut a = Vec::new();
        let mut b = Vec::new();
        play(&pattern, limits, tick, |p| a.push(*p), |_| {})
            .map_err(|e| TestCaseError::fail(e.to_string()))?;
        play(&pattern, limits, tick, |p| b.push(*p), |_| {})
            .map_err(|e| TestCaseError::fail(e.to_string()))?;
        check!(a == b, "two plays of one pattern differ");
        let here: Vec<BiphasicPulse> = trace
            .iter()
            .filter_map(|i| match i {
                Item::Pulse(p) => Some(*p),
                Item::Event(_) => None,
            })
            .collect();
        check!(a == here, "play() and the tick loop differ");
    }
    Ok((k.pulses, k.events.len() as u64))
}

proptest! {
    #![proptest_config(cases(128))]

    /// (b) Random valid patterns under random limits, with e-stops, re-arms and starved
    /// watchdogs between ticks: every emitted pulse keeps every invariant, and the
    /// result of every tick says whether the outputs are enabled.
    #[test]
    fn patterns_never_break_a_limit_f32((l, spec, tick, actions) in pattern_case()) {
        run_pattern::<f32>(l, &spec, tick, &actions)?;
    }

    /// (b) The same with f64 patterns.
    #[test]
    fn patterns_never_break_a_limit_f64((l, spec, tick, actions) in pattern_case()) {
        run_pattern::<f64>(l, &spec, tick, &actions)?;
    }
}

/// The generators are not vacuous: over a fixed sample of cases, pulses are emitted
/// and the checker sees clamps and refusals of many kinds.
#[test]
fn the_generators_reach_the_supervisors_decisions() {
    use proptest::strategy::ValueTree;
    use proptest::test_runner::{Config, TestRng, TestRunner};
    let mut runner = TestRunner::new_with_rng(
        Config::default(),
        TestRng::deterministic_rng(proptest::test_runner::RngAlgorithm::ChaCha),
    );
    let mut pulses = 0u64;
    let mut seen = std::collections::HashSet::new();
    for _ in 0..64 {
        let (l, spec, tick, actions) = pattern_case().new_tree(&mut runner).unwrap().current();
        let (p, _) = run_pattern::<f32>(l, &spec, tick, &actions).unwrap();
        pulses += p;
    }
    for _ in 0..512 {
        let (l, palette, ops, t0) = stream().new_tree(&mut runner).unwrap().current();
        let mut s = Supervisor::new(l, t0).unwrap();
        let mut t = t0;
        for op in &ops {
            let mut sink = |e: &Event| {
                seen.insert(e.reason);
            };
            match *op {
                Op::Submit { cmd, dt } => {
                    t += dt;
                    s.submit(&palette[cmd], t, &mut sink);
                }
                Op::SubmitBack { cmd, back } => {
                    s.submit(&palette[cmd], t.saturating_sub(back), &mut sink);
                }
                Op::Feed { dt } => {
                    t += dt;
                    s.feed(t);
                }
                Op::Tick { dt } => {
                    t += dt;
                    s.tick(t, &mut sink);
                }
                Op::EStop { dt } => {
                    t += dt;
                    s.emergency_stop(t, &mut sink);
                }
                Op::ResetEStop { dt } => {
                    t += dt;
                    s.reset_emergency_stop(t, &mut sink);
                }
                Op::Rearm { dt } => {
                    t += dt;
                    s.rearm(t, &mut sink);
                }
            }
        }
    }
    assert!(pulses > 1_000, "patterns emitted only {pulses} pulses");
    let missing: Vec<&str> = Reason::ALL
        .into_iter()
        .filter(|r| !seen.contains(r) && *r != Reason::ScheduleDelayExceeded)
        .map(Reason::name)
        .collect();
    assert!(
        missing.is_empty(),
        "command streams never reached {missing:?}"
    );
}

// ---------------------------------------------------------------------------------
// Limits files: random TOML read by the host, checked against a hand-written table of
// ranges and stricter sides, then combined (device file and embedded file, either
// order) and played.
// ---------------------------------------------------------------------------------

#[path = "support/limits_files.rs"]
mod limits_files;

use limits_files::{limits_file, read_checked};

proptest! {
    #![proptest_config(cases(256))]

    /// Limits files: the host reads every value toward its stricter side (or refuses
    /// it, naming key, value and range), and a device file combined with an embedded
    /// file, in either order, never lets a pulse out that breaks either file's limits.
    #[test]
    fn limits_files_convert_toward_safety_and_combine_safely(
        (dev_text, dev_written, dev_implanted) in limits_file(),
        (emb_text, emb_written, emb_implanted) in limits_file(),
        (_, palette, ops, t0) in stream(),
    ) {
        let dev = read_checked(&dev_text, &dev_written, dev_implanted)?;
        let emb = read_checked(&emb_text, &emb_written, emb_implanted)?;
        if let (Some(d), Some(e)) = (dev, emb) {
            for tight in [d.tighten(&e), e.tighten(&d)] {
                play_tightened(tight, &[d, e], &palette, &ops, t0)?;
            }
        }
    }
}
