//! A deterministic randomized run ("fuzzing" that `cargo test` executes) of the device
//! form's decoder and of what plays a decoded pattern: mutations of valid encodings
//! (bit flips, byte changes, insertions, deletions, truncations, small-integer and
//! length tweaks, floats replaced by NaN, ±∞, negative or enormous values, version
//! bytes, splices of two encodings) and random bytes, most with the CRC re-computed
//! over the mutated payload so that the postcard and validation layers are reached.
//!
//! For every input: `decode` (core) and `supervise::decode` (host) never panic and
//! agree; a single corrupted byte without a re-computed CRC is always rejected; a
//! decoded pattern re-encodes to an equal pattern, and is played through the
//! stimulator (scheduler + supervisor) within the stricter of the default limits and
//! the pattern's own, every emitted pulse and event checked by the invariant checker
//! of the property tests (`support/checker.rs`).
//!
//! `MYOSTIM_FUZZ_INPUTS` (default [`DEFAULT_INPUTS`]) and `MYOSTIM_FUZZ_SEED` set the
//! run; the counts are printed (`cargo test --test fuzz_device -- --nocapture`).

#[macro_use]
#[path = "support/checker.rs"]
mod checker;

use checker::Checker;
use myostim_core::device::{self, crc32, DecodeError, DevicePattern, MAX_SAMPLES, VERSION};
use myostim_core::pattern::{Channel, Pattern, Sample, TrainShape};
use myostim_core::safety::{Event, Limits, MAX_CHANNELS};
use myostim_core::stim::BiphasicPulse;
use myostim_core::stimulator::Stimulator;
use myostim_core::units::{Current, Frequency, Micros, PulseWidth};
use myostim_host::supervise;
use proptest::test_runner::TestCaseError;

/// Inputs of a default run.
const DEFAULT_INPUTS: u64 = 30_000;
/// How much of a decoded pattern is played (µs).
const PLAY_US: u64 = 2_000_000;
/// The player's tick (µs).
const TICK_US: u32 = 1_000;

#[path = "support/rng.rs"]
mod rng;

use rng::{env_u64, Rng};

/// A valid pattern (within the surface defaults most of the time) and its limits.
fn random_pattern(r: &mut Rng) -> DevicePattern {
    let n_ch = 1 + r.below(4) as usize;
    let mut storage: Vec<Vec<Sample<f32>>> = Vec::new();
    let mut shapes = Vec::new();
    let mut end = u64::MAX;
    for _ in 0..n_ch {
        let burst = 1 + r.below(3) as u8;
        let spacing = 5_000 + 1_000 * r.below(6) as u32;
        let span = u64::from(burst - 1) * u64::from(spacing) + 5_000;
        let f_max = (1.0e6 / span as f64).min(100.0);
        let shape = TrainShape {
            burst,
            burst_spacing_us: spacing,
            ramp_up_pulses: r.below(8) as u8,
            ramp_down_pulses: r.below(8) as u8,
            interphase_gap_us: r.below(201) as u32,
        };
        let mut t = 0u64;
        let mut v = Vec::new();
        for _ in 0..1 + r.below(8) {
            let w = r.below(421) as f32;
            let a_max = if w > 0.0 {
                (42_000.0 / w).min(100.0)
            } else {
                100.0
            };
            let a = (r.unit() * f64::from(a_max) * 0.999) as f32;
            let f = if r.chance(1, 5) {
                0.0
            } else {
                (1.0 + r.unit() * (f_max - 1.0)) as f32
            };
            v.push(Sample {
                start: Micros(t),
                pulse_width: PulseWidth::new(w).unwrap(),
                amplitude: Current::new(a).unwrap(),
                frequency: Frequency::new(f).unwrap(),
            });
            t += 1_000 * (5 + r.below(1_500));
        }
        end = end.min(t);
        storage.push(v);
        shapes.push(shape);
    }
    for s in &mut storage {
        s.retain(|x| x.start.0 < end);
    }
    let channels: Vec<Channel<'_, f32>> = storage
        .iter()
        .zip(&shapes)
        .map(|(s, &train)| Channel { samples: s, train })
        .collect();
    let limits = match r.below(3) {
        0 => None,
        1 => Some(Limits::default()),
        _ => {
            let mut l = Limits::default();
            for c in l.channels.iter_mut() {
                c.max_amplitude_ua = 20_000 + r.below(110_001) as u32;
                c.max_amplitude_step_ua = 1_000 + r.below(50_000) as u32;
                c.max_on_time_per_s_us = r.below(200_000) as u32;
                c.max_train_us = 100_000 + r.below(3_000_000);
                timing_fields(c, r);
            }
            l.channel_count = 1 + r.below(MAX_CHANNELS as u64) as u8;
            Some(l)
        }
    };
    DevicePattern::from_pattern(
        &Pattern {
            channels: &channels,
            end: Micros(end),
        },
        limits,
    )
    .unwrap()
}

fn encode(p: &DevicePattern) -> Vec<u8> {
    let mut buf = vec![0u8; 64 + 40 * MAX_SAMPLES];
    let n = device::encode(p, &mut buf).unwrap();
    buf.truncate(n);
    buf
}

/// The corpus of valid encodings: random patterns, and the golden corpus.
fn corpus(r: &mut Rng) -> Vec<Vec<u8>> {
    let mut v: Vec<Vec<u8>> = (0..48).map(|_| encode(&random_pattern(r))).collect();
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("golden/supervise");
    let mut golden: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "json"))
        .collect();
    golden.sort();
    for g in golden {
        let p = myostim_host::pattern::StimPattern::load(&g).unwrap();
        v.push(supervise::encode(&p, Some(&Limits::default())).unwrap());
    }
    v
}

const FLOATS: [f32; 9] = [
    f32::NAN,
    f32::INFINITY,
    f32::NEG_INFINITY,
    -1.0,
    1.0e30,
    0.0,
    420.5,
    130.5,
    f32::MAX,
];

/// Applies one random mutation; returns false if it was a flip of bits in one byte
/// (which the CRC must catch when it is not re-computed).
fn mutate(r: &mut Rng, b: &mut Vec<u8>, other: &[u8]) -> bool {
    let len = b.len() as u64;
    match r.below(12) {
        0 if len > 0 => {
            let i = r.below(len) as usize;
            b[i] ^= (1 + r.below(255)) as u8;
            return false;
        }
        1 if len > 0 => {
            let i = r.below(len) as usize;
            b[i] = r.next() as u8;
        }
        2 => {
            let i = r.below(len + 1) as usize;
            for _ in 0..1 + r.below(8) {
                b.insert(i, r.next() as u8);
            }
        }
        3 if len > 0 => {
            let i = r.below(len) as usize;
            let n = (1 + r.below(8) as usize).min(b.len() - i);
            b.drain(i..i + n);
        }
        4 => b.truncate(r.below(len + 1) as usize),
        5 => {
            for _ in 0..1 + r.below(16) {
                b.push(r.next() as u8);
            }
        }
        6 if len > 0 => {
            b[0] = if r.chance(1, 2) {
                VERSION + 1
            } else {
                r.next() as u8
            }
        }
        7 => {
            // A varint (lengths, counts, times, enum tags): a small byte nudged.
            let small: Vec<usize> = (1..b.len()).filter(|&i| b[i] < 0x80).collect();
            if !small.is_empty() {
                let i = small[r.below(small.len() as u64) as usize];
                b[i] = match r.below(5) {
                    0 => b[i].wrapping_add(1),
                    1 => b[i].wrapping_sub(1),
                    2 => 0,
                    3 => 0x7f,
                    _ => 0xff,
                };
            }
        }
        8 if len > 8 => {
            let i = 1 + r.below(len - 8) as usize;
            let f = FLOATS[r.below(FLOATS.len() as u64) as usize];
            b[i..i + 4].copy_from_slice(&f.to_le_bytes());
        }
        9 => {
            let cut = r.below(len + 1) as usize;
            let from = r.below(other.len() as u64 + 1) as usize;
            b.truncate(cut);
            b.extend_from_slice(&other[from..]);
        }
        10 if len > 2 => {
            let i = r.below(len) as usize;
            let n = (1 + r.below(32) as usize).min(b.len() - i);
            let chunk: Vec<u8> = b[i..i + n].to_vec();
            let at = r.below(b.len() as u64 + 1) as usize;
            b.splice(at..at, chunk);
        }
        _ => {
            let n = r.below(700) as usize;
            *b = (0..n).map(|_| r.next() as u8).collect();
            if !b.is_empty() && r.chance(1, 2) {
                b[0] = VERSION;
            }
        }
    }
    true
}

fn fix_crc(b: &mut [u8]) {
    if b.len() >= 5 {
        let n = b.len() - 4;
        let c = crc32(&b[..n]);
        b[n..].copy_from_slice(&c.to_le_bytes());
    }
}

#[derive(Debug, Default)]
struct Stats {
    inputs: u64,
    crc_fixed: u64,
    decoded: u64,
    played: u64,
    refused_by_limits: u64,
    pulses: u64,
    events: u64,
    rejected: [u64; 8],
}

fn reject_index(e: &DecodeError) -> usize {
    match e {
        DecodeError::TooShort { .. } => 0,
        DecodeError::BadCrc { .. } => 1,
        DecodeError::BadVersion { .. } => 2,
        DecodeError::Malformed => 3,
        DecodeError::TrailingBytes { .. } => 4,
        DecodeError::SampleCountMismatch { .. } => 5,
        DecodeError::Pattern(_) => 6,
        DecodeError::Limits(_) => 7,
    }
}

/// Draws the timing and rate fields of a channel's limits at and near the ends of
/// their ranges: the train and ramp breaks (the ramp break at most the train break),
/// the minimum interval and the width step.
fn timing_fields(c: &mut myostim_core::safety::ChannelLimits, r: &mut Rng) {
    let pick = |r: &mut Rng, lo: u64, hi: u64| -> u64 {
        match r.below(4) {
            0 => lo,
            1 => hi,
            2 => lo + r.below(hi - lo + 1).min(r.below(50_000)),
            _ => lo + r.below(hi - lo + 1),
        }
    };
    if r.chance(1, 2) {
        c.train_break_us = pick(r, 1_000, 3_000_000) as u32;
        c.ramp_break_us = if r.chance(1, 2) {
            c.train_break_us
        } else {
            pick(r, 1_000, u64::from(c.train_break_us)) as u32
        };
    }
    if r.chance(1, 3) {
        c.min_interval_us = pick(r, 5_000, 30_000) as u32;
    }
    if r.chance(1, 3) {
        c.max_width_step_us = pick(r, 1, 420) as u32;
    }
}

/// The device's own limits for an input: the defaults, or (from a seed of the bytes)
/// channels with random timing and rate fields, so that the device's and the
/// pattern's limits combine in every direction of tightening.
fn device_limits(bytes: &[u8]) -> Limits {
    let mut l = Limits::default();
    let mut r = Rng(u64::from(crc32(bytes)) | 1);
    if r.chance(1, 2) {
        for c in l.channels.iter_mut() {
            timing_fields(c, &mut r);
            c.max_amplitude_step_ua = 1_000 + r.below(30_000) as u32;
        }
    }
    l
}

/// Plays the first [`PLAY_US`] of a decoded pattern under the stricter of the device's
/// limits ([`device_limits`]) and its own, every pulse and event through the checker of
/// the tightened limits, and every pulse also through a checker of each of the two.
fn play_checked(
    dp: &DevicePattern,
    device: Limits,
    stats: &mut Stats,
) -> Result<(), TestCaseError> {
    let own: Vec<Limits> = [Some(device), dp.limits].into_iter().flatten().collect();
    let limits = dp.limits.map_or(device, |l| device.tighten(&l));
    let channels = dp.core_channels();
    let pattern = Pattern {
        channels: &channels,
        end: dp.end,
    };
    let Ok(mut stim) = Stimulator::new(&pattern, limits) else {
        stats.refused_by_limits += 1;
        return Ok(());
    };
    stats.played += 1;
    let mut k = Checker::new(limits, 0);
    let mut ks: Vec<Checker> = own.iter().map(|l| Checker::new(*l, 0)).collect();
    let mut now = 0u64;
    while now < dp.end.0.min(PLAY_US) {
        stim.supervisor().feed(now);
        k.feed(now);
        k.watch(now);
        for c in &mut ks {
            c.feed(now);
            c.watch(now);
        }
        let items = std::cell::RefCell::new(Vec::new());
        let on = stim.tick(
            now,
            TICK_US,
            &mut |p: &BiphasicPulse| items.borrow_mut().push(Ok(*p)),
            &mut |e: &Event| items.borrow_mut().push(Err(*e)),
        );
        for item in items.into_inner() {
            match item {
                Ok(p) => {
                    k.pulse(&p)?;
                    for c in &mut ks {
                        c.pulse(&p)?;
                    }
                }
                Err(e) => {
                    k.event(&e)?;
                    ks.iter_mut().for_each(|c| c.follow_event(&e));
                }
            }
        }
        k.tick_result(now, on)?;
        now += u64::from(TICK_US);
    }
    k.counts(stim.supervisor_ref(), |_| true)?;
    stats.pulses += k.pulses;
    stats.events += k.events.len() as u64;
    Ok(())
}

fn one_input(bytes: &[u8], single_flip: bool, stats: &mut Stats) -> Result<(), TestCaseError> {
    let core = device::decode(bytes);
    let host = supervise::decode(bytes);
    check!(
        core.is_ok() == host.is_ok(),
        "core and host disagree: {:?} vs {:?}",
        core.as_ref().err(),
        host.as_ref().err()
    );
    match core {
        Err(e) => {
            stats.rejected[reject_index(&e)] += 1;
            // Whatever was rejected has a message naming the problem.
            check!(!e.to_string().is_empty(), "empty message for {e:?}");
        }
        Ok(dp) => {
            check!(!single_flip, "a corrupted byte passed the CRC");
            stats.decoded += 1;
            // Decoded means valid: it re-encodes to the same pattern.
            let again = device::decode(&encode(&dp));
            check!(
                again.as_ref() == Ok(&dp),
                "re-encoding changed the pattern: {again:?}"
            );
            play_checked(&dp, device_limits(bytes), stats)?;
        }
    }
    Ok(())
}

#[test]
fn mutated_and_random_device_bytes_never_get_past_the_checks() {
    let inputs = env_u64("MYOSTIM_FUZZ_INPUTS", DEFAULT_INPUTS);
    let seed = env_u64("MYOSTIM_FUZZ_SEED", 0x6d79_6f73_7469_6d31) | 1;
    let mut r = Rng(seed);
    let corpus = corpus(&mut r);
    for c in &corpus {
        assert!(device::decode(c).is_ok(), "a corpus entry does not decode");
    }
    let mut stats = Stats::default();
    for _ in 0..inputs {
        let base = &corpus[r.below(corpus.len() as u64) as usize];
        let other = &corpus[r.below(corpus.len() as u64) as usize];
        let mut b = base.clone();
        let mut single_flip = true;
        let n = 1 + r.below(3);
        for k in 0..n {
            let flip_only = !mutate(&mut r, &mut b, other);
            single_flip &= flip_only && k == 0 && n == 1;
        }
        if r.chance(3, 4) {
            fix_crc(&mut b);
            stats.crc_fixed += 1;
            single_flip = false;
        }
        stats.inputs += 1;
        let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            one_input(&b, single_flip, &mut stats)
        }));
        match result {
            Ok(Ok(())) => {}
            Ok(Err(e)) => panic!("{e}\ninput ({} bytes): {b:02x?}", b.len()),
            Err(_) => panic!("panic on input ({} bytes): {b:02x?}", b.len()),
        }
    }
    eprintln!("fuzz_device (seed {seed:#x}): {stats:?}");
    eprintln!(
        "rejected as: too_short, bad_crc, bad_version, malformed, trailing, count_mismatch, pattern, limits"
    );
    // The run reaches every layer: each rejection kind, decoded patterns, and pulses
    // played from them.
    assert_eq!(stats.inputs, inputs);
    if inputs >= 10_000 {
        assert!(
            stats.rejected.iter().all(|&n| n > 0),
            "some rejection never seen: {stats:?}"
        );
        assert!(
            stats.played > 0 && stats.pulses > 0,
            "nothing played: {stats:?}"
        );
    }
}
