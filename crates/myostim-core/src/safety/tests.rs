//! Unit tests of the supervisor, the scheduler and the pattern check.

use super::duty::DutyWindow;
use super::*;
use crate::stim::{Phase, PulseCommand};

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

#[test]
fn tightening_keeps_the_stricter_side_of_every_field() {
    let a = ChannelLimits::SURFACE;
    let mut b = ChannelLimits::SURFACE;
    b.train_break_us = 1_000;
    b.ramp_break_us = 1_000;
    b.max_amplitude_ua = 50_000;
    b.min_interval_us = 8_000;
    b.electrode_area_mm2 = 100;
    let t = a.tighten(&b);
    // The longer train break (fewer trains end, so the train length runs on) and the
    // shorter ramp break (a pause that restarts one set's ramp restarts this one's).
    assert_eq!((t.train_break_us, t.ramp_break_us), (1_000_000, 1_000));
    assert_eq!(t.max_amplitude_ua, 50_000);
    assert_eq!(t.min_interval_us, 8_000);
    assert_eq!(t.electrode_area_mm2, 100);
    assert_eq!(t, b.tighten(&a));
    let mut l = Limits::default();
    l.channels[2] = b;
    l.channel_count = 3;
    l.min_channel_gap_us = 500;
    let lt = Limits::default().tighten(&l);
    assert_eq!(lt.channel_count, 3);
    assert_eq!(lt.min_channel_gap_us, 500);
    assert_eq!(lt.channels[2], t);
    assert!(lt.check().is_ok());
}

#[test]
fn a_pause_past_the_ramp_break_ramps_up_again_within_the_train() {
    let mut limits = Limits::default();
    let c = &mut limits.channels[0];
    c.train_break_us = 2_000_000;
    c.ramp_break_us = 100_000;
    c.max_train_us = 1_000_000;
    c.max_amplitude_step_ua = 30_000;
    let mut s = Supervisor::new(limits, 0).unwrap();
    let mut ev = Vec::new();
    let mut amp = |s: &mut Supervisor, t: u64, ma: f32| {
        s.feed(t);
        s.submit(&cmd(0, 200.0, ma), t, &mut |e: &Event| ev.push(*e))
            .map_or(0, |p| p.first.amplitude_ua)
    };
    assert_eq!(amp(&mut s, 0, 25.0), 25_000);
    assert_eq!(amp(&mut s, 50_000, 25.0), 25_000);
    // 150 ms pause (> ramp break): increases count from zero again.
    assert_eq!(amp(&mut s, 200_000, 40.0), 30_000);
    assert_eq!(amp(&mut s, 250_000, 50.0), 50_000);
    // From 50 mA, a pause past the ramp break allows at most 30 mA up from zero and
    // at least 20 mA down from 50: 25 mA goes out as asked.
    assert_eq!(amp(&mut s, 400_000, 25.0), 25_000);
    assert_eq!(amp(&mut s, 450_000, 60.0), 55_000);
    // Decreases still count from the previous pulse: from 55 mA at least 25 mA.
    assert_eq!(amp(&mut s, 600_000, 20.0), 25_000);
    assert_eq!(amp(&mut s, 650_000, 70.0), 55_000);
    assert_eq!(amp(&mut s, 700_000, 70.0), 70_000);
    // From 70 mA no value is within 30 mA of both zero and 70 mA: refused.
    assert_eq!(amp(&mut s, 850_000, 20.0), 0);
    assert_eq!(s.count(Some(0), Reason::RampConflict), 1);
    // The train did not end (pauses < 2 s): it is refused once it has lasted 1 s.
    assert_eq!(amp(&mut s, 1_000_000, 10.0), 0);
    assert_eq!(s.count(Some(0), Reason::TrainTooLong), 1);
    // After a pause longer than the train break, a new train ramps from zero.
    assert_eq!(amp(&mut s, 3_500_000, 50.0), 30_000);
}

#[test]
fn the_ramp_break_is_at_most_the_train_break() {
    let mut l = Limits::default();
    l.channels[1].ramp_break_us = l.channels[1].train_break_us + 1;
    let e = l.check().unwrap_err();
    assert_eq!((e.channel, e.field), (Some(1), "ramp_break_us"));
    assert_eq!(e.max, u64::from(l.channels[1].train_break_us));
}

#[test]
fn reasons_come_from_one_table() {
    for (i, r) in Reason::ALL.iter().enumerate() {
        assert_eq!(*r as usize, i);
        assert!(!r.name().is_empty());
        assert!(Reason::ALL[i + 1..].iter().all(|o| o.name() != r.name()));
    }
    assert_eq!(Reason::COUNT, 25);
    assert!(Reason::ChargeClamped.is_clamp() && !Reason::TooSoon.is_clamp());
    assert_eq!(Reason::RampConflict.name(), "ramp_conflict");
}
