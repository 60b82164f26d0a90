//! One pattern synthesis on the default knee (n = 20 samples per muscle, 5 s, 20 Hz):
//! strategy 1 (tracking, weighting1) and strategy 3 (point-to-point), target 45°, each
//! with secant updates between exact Jacobians (the default) and with an exact Jacobian
//! at every accepted step (`_exact_jacobians`); and
//! one exact Jacobian of the simulation (40 variables, dual numbers), the unit of work
//! of every solver iteration: by segments (the solver's) and by plain forward mode
//! (`_forward`, the previous method). The scipy baseline is `benches/python/synthesis_baseline.py`.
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
    // Each strategy as configured by default (secant updates between exact Jacobians)
    // and, side by side in the same run, with an exact Jacobian at every accepted step.
    for (s, secant) in [
        (Strategy::Tracking, true),
        (Strategy::Tracking, false),
        (Strategy::PointToPoint, true),
        (Strategy::PointToPoint, false),
    ] {
        let mut o = options(s);
        o.solver.secant_updates = secant;
        let name = if secant {
            s.name().to_string()
        } else {
            format!("{}_exact_jacobians", s.name())
        };
        let r = synthesize(&params, &o, &mut |_| {}).unwrap();
        eprintln!(
            "{name}: status {}, {} iterations, cost {:.6}, simulations {:?}, qp {:.3} s",
            r.status.name(),
            r.iterations,
            r.cost,
            r.evaluations,
            r.qp_seconds
        );
        g.bench_function(name.as_str(), |b| {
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
    g.bench_function("jacobian_5s_40_variables_forward", |b| {
        b.iter(|| {
            plant
                .outputs_with_jacobian_forward(black_box(&x))
                .unwrap()
                .d_angle
                .len()
        })
    });
    g.finish();
}

criterion_group!(benches, bench_synthesis);
criterion_main!(benches);
