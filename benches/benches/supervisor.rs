//! The safety supervisor and the output-stage scheduler: cost per emitted pulse, and
//! the decode of a device pattern.
//!
//! * `supervise_play`: a 2-channel, 10 s pattern at 50 Hz (300 µs, 30 mA, both channels
//!   due at the same instants, so the scheduler moves every second pulse) played by
//!   `stimulator::play` with 1 ms ticks: pattern player + scheduler + supervisor +
//!   the tick loop; throughput in emitted pulses.
//! * `supervisor_submit`: the supervisor alone, the same 1000 pulses as commands.
//! * `device_decode`: CRC, postcard and validation of the device form of that pattern,
//!   and of a full one (8 channels × 64 samples); throughput in bytes.
//!
//! Run: `cargo bench -p myostim-benches --bench supervisor`.

use std::hint::black_box;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use myostim_core::device::{self, DevicePattern, MAX_SAMPLES};
use myostim_core::pattern::{Channel, Pattern, Sample};
use myostim_core::safety::{Event, Limits, Supervisor};
use myostim_core::stim::PulseCommand;
use myostim_core::stimulator::play;
use myostim_core::units::{Current, Frequency, Micros, PulseWidth};
use myostim_core::Real;

const END_US: u64 = 10_000_000;

fn sample<T: Real>(start: u64, pw: f64, ma: f64, hz: f64) -> Sample<T> {
    Sample {
        start: Micros(start),
        pulse_width: PulseWidth::new(T::from_f64(pw)).unwrap(),
        amplitude: Current::new(T::from_f64(ma)).unwrap(),
        frequency: Frequency::new(T::from_f64(hz)).unwrap(),
    }
}

fn play_pulses<T: Real>(pattern: &Pattern<'_, T>) -> u64 {
    let mut n = 0u64;
    play(
        pattern,
        Limits::default(),
        1_000,
        |_| n += 1,
        |_: &Event| {},
    )
    .unwrap();
    n
}

fn bench_play<T: Real>(c: &mut Criterion, name: &str) {
    let s = [sample::<T>(0, 300.0, 30.0, 50.0)];
    let channels = [Channel::new(&s), Channel::new(&s)];
    let pattern = Pattern {
        channels: &channels,
        end: Micros(END_US),
    };
    let pulses = play_pulses(&pattern);
    assert_eq!(pulses, 1000, "every pulse of the pattern is emitted");
    let mut g = c.benchmark_group("supervise_play");
    g.throughput(Throughput::Elements(pulses));
    g.bench_function(format!("2ch_10s_50Hz_{name}"), |b| {
        b.iter(|| black_box(play_pulses(black_box(&pattern))))
    });
    g.finish();
}

fn bench_submit(c: &mut Criterion) {
    // The scheduled instants of the played pattern: channel 1 is 800 µs after channel 0
    // (the 700 µs pulse and the 100 µs gap).
    let cmds: Vec<(u64, PulseCommand<f32>)> = (0..500u64)
        .flat_map(|k| {
            (0..2u8).map(move |ch| {
                (
                    k * 20_000 + u64::from(ch) * 800,
                    PulseCommand {
                        channel: ch,
                        phase_width_us: 300.0,
                        amplitude_ma: 30.0,
                        interphase_gap_us: 100.0,
                        biphasic: true,
                    },
                )
            })
        })
        .collect();
    let run = || {
        let mut s = Supervisor::new(Limits::default(), 0).unwrap();
        let mut n = 0u64;
        for (t, cmd) in &cmds {
            s.feed(*t);
            if s.submit(black_box(cmd), *t, &mut |_: &Event| {}).is_some() {
                n += 1;
            }
        }
        n
    };
    assert_eq!(run(), 1000);
    let mut g = c.benchmark_group("supervisor_submit");
    g.throughput(Throughput::Elements(1000));
    g.bench_function("2ch_10s_50Hz_f32", |b| b.iter(|| black_box(run())));
    g.finish();
}

fn encoded(pattern: &Pattern<'_, f32>) -> Vec<u8> {
    let dp = DevicePattern::from_pattern(pattern, Some(Limits::default())).unwrap();
    let mut buf = vec![0u8; 64 + 40 * MAX_SAMPLES];
    let n = device::encode(&dp, &mut buf).unwrap();
    buf.truncate(n);
    buf
}

fn bench_decode(c: &mut Criterion) {
    let s = [sample::<f32>(0, 300.0, 30.0, 50.0)];
    let small = [Channel::new(&s), Channel::new(&s)];
    let full: Vec<Sample<f32>> = (0..64u64)
        .map(|k| {
            sample(
                k * 100_000,
                (k % 43) as f64 * 10.0,
                40.0,
                20.0 + (k % 5) as f64,
            )
        })
        .collect();
    let full = [Channel::new(&full); 8];
    let mut g = c.benchmark_group("device_decode");
    for (name, channels) in [("2ch_1_sample", &small[..]), ("8ch_512_samples", &full[..])] {
        let bytes = encoded(&Pattern {
            channels,
            end: Micros(END_US),
        });
        assert!(device::decode(&bytes).is_ok());
        g.throughput(Throughput::Bytes(bytes.len() as u64));
        g.bench_function(format!("{name}_{}B", bytes.len()), |b| {
            b.iter(|| black_box(device::decode(black_box(&bytes)).unwrap()))
        });
    }
    g.finish();
}

fn benches_all(c: &mut Criterion) {
    bench_play::<f32>(c, "f32");
    bench_play::<f64>(c, "f64");
    bench_submit(c);
    bench_decode(c);
}

criterion_group! {
    name = benches;
    config = Criterion::default().measurement_time(Duration::from_secs(3)).warm_up_time(Duration::from_secs(1));
    targets = benches_all
}
criterion_main!(benches);
