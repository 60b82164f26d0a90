//! One pattern synthesis on the default knee (n = 20 samples per muscle, 5 s, 20 Hz):
//! strategy 1 (tracking, weighting1) and strategy 3 (point-to-point), target 45°; and
//! one exact Jacobian of the simulation (40 variables, dual numbers), the unit of work
//! of every solver iteration. The scipy baseline is `benches/python/synthesis_baseline.py`.
//!
//! Run: `cargo bench -p myostim-benches --bench synthesis`.

use std::hint::black_box;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, Criterion};
use myostim_core::knee::KneeParams;
use myostim_host::synthesis::problem::Plant;
use myostim_host::synthesis::{synthesize, Strategy, SynthesisOptions, WEIGHTING1};

fn options(strategy: Strategy) -> SynthesisOptions {
    let mut o = SynthesisOptions {
        strategy,
        weights: WEIGHTING1,
        ..Default::default()
    };
    o.task.final_angle_deg = 45.0;
    o
}

fn bench_synthesis(c: &mut Criterion) {
    let params = KneeParams::default();
    let mut g = c.benchmark_group("synthesis_n20_5s");
    g.sample_size(10);
    g.measurement_time(Duration::from_secs(20));
    for s in [Strategy::Tracking, Strategy::PointToPoint] {
        let o = options(s);
        let r = synthesize(&params, &o, &mut |_| {}).unwrap();
        eprintln!(
            "{}: status {}, {} iterations, cost {:.6}, simulations {:?}",
            s.name(),
            r.status.name(),
            r.iterations,
            r.cost,
            r.evaluations
        );
        g.bench_function(s.name(), |b| {
            b.iter(|| {
                synthesize(&params, black_box(&o), &mut |_| {})
                    .unwrap()
                    .cost
            })
        });
    }
    g.finish();
    let plant = Plant {
        params,
        n: 20,
        hamstrings: true,
        duration_us: 5_000_000,
        pw_max_us: [420.0, 420.0],
        amplitude_ma: 40.0,
        frequency_hz: 20.0,
        step_us: 1000,
        grid_steps: 10,
        off: Vec::new(),
    };
    let x = vec![0.3; 40];
    let mut g = c.benchmark_group("synthesis_parts");
    g.sample_size(20);
    g.bench_function("simulation_5s_f64", |b| {
        b.iter(|| plant.outputs(black_box(&x)).unwrap().angle_deg.len())
    });
    g.bench_function("jacobian_5s_40_variables", |b| {
        b.iter(|| {
            plant
                .outputs_with_jacobian(black_box(&x))
                .unwrap()
                .d_angle
                .len()
        })
    });
    g.finish();
}

criterion_group!(benches, bench_synthesis);
criterion_main!(benches);
