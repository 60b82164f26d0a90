//! One simulated second of the knee model (f32 as on the MCU, f64 as on the host), and
//! the 5 s movement that synthesis will simulate thousands of times.
//!
//! Run: `cargo bench -p myostim-benches --bench knee_simulation`.

use std::hint::black_box;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use myostim_core::knee::{self, KneeParams, MuscleInputs, SimConfig};
use myostim_core::pattern::{Channel, Pattern, Sample};
use myostim_core::units::{Current, Frequency, Micros, PulseWidth};
use myostim_core::Real;
use myostim_host::simulate::{simulate_knee, Ramp, SimOptions};

/// Both muscles stimulated at 20 Hz, the quadriceps at 420 µs, the hamstrings at 150 µs.
fn samples<T: Real>(pw: f64) -> [Sample<T>; 1] {
    let f = T::from_f64;
    [Sample {
        start: Micros(0),
        pulse_width: PulseWidth::new(f(pw)).unwrap(),
        amplitude: Current::new(f(40.0)).unwrap(),
        frequency: Frequency::new(f(20.0)).unwrap(),
    }]
}

fn one_second<T: Real>(c: &mut Criterion, name: &str) {
    let params: KneeParams<T> = KneeParams::default();
    let q = samples::<T>(420.0);
    let h = samples::<T>(150.0);
    let channels = [Channel::new(&q), Channel::new(&h)];
    let pattern = Pattern {
        channels: &channels,
        end: Micros(1_000_000),
    };
    let inputs = MuscleInputs {
        quadriceps: Some(0),
        hamstrings: Some(1),
    };
    let config = SimConfig::default();
    let mut g = c.benchmark_group("knee_1s");
    g.throughput(Throughput::Elements(1000)); // steps of 1 ms
    g.bench_function(name, |b| {
        b.iter(|| {
            let mut last = T::zero();
            knee::simulate(
                &params,
                &pattern,
                inputs,
                &config,
                Micros(1_000_000),
                1000,
                |o| last = o.theta,
            )
            .unwrap();
            black_box(last)
        })
    });
    g.finish();
}

fn bench_one_second(c: &mut Criterion) {
    one_second::<f64>(c, "f64");
    one_second::<f32>(c, "f32");
}

/// The demo's 5 s movement through the host API (rows collected at every 1 ms step).
fn bench_movement(c: &mut Criterion) {
    let pattern = Ramp::demo().to_pattern().unwrap();
    let params = KneeParams::default();
    let mut g = c.benchmark_group("knee_5s_movement");
    g.throughput(Throughput::Elements(5000));
    g.bench_function("host_f64_all_rows", |b| {
        b.iter(|| black_box(simulate_knee(&params, &pattern, 5.0, &SimOptions::default()).unwrap()))
    });
    g.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().measurement_time(Duration::from_secs(3)).warm_up_time(Duration::from_secs(1));
    targets = bench_one_second, bench_movement
}
criterion_main!(benches);
