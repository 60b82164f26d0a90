//! One pattern synthesis on the default knee (n = 20 samples per muscle, 5 s, 20 Hz):
//! strategy 1 (tracking, weighting1) and strategy 3 (point-to-point), target 45°, as
//! configured by default and with the alternatives (secant updates, Gauss–Newton without
//! the quasi-Newton term, paper 1's 10 % start); and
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
use myostim_host::synthesis::{
    synthesize, InitialGuess, QuasiNewton, Secant, Strategy, SynthesisOptions, WEIGHTING1,
};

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
    // Each strategy as configured by default (strategy 1: static-inverse start, exact
    // Jacobians, Gauss–Newton; strategy 3: 10 % start, exact Jacobians, quasi-Newton
    // term) and, side by side in the same run, the alternatives.
    let variant = |s: Strategy, secant: Option<Secant>, guess: Option<InitialGuess>| {
        let mut o = options(s);
        if let Some(x) = secant {
            o.solver.secant_updates = x;
        }
        if let Some(g) = guess {
            o.initial_guess = g;
        }
        o
    };
    let variants = [
        ("tracking", variant(Strategy::Tracking, None, None)),
        (
            "tracking_secant",
            variant(Strategy::Tracking, Some(Secant::Always), None),
        ),
        (
            "tracking_10_percent_start",
            variant(Strategy::Tracking, None, Some(InitialGuess::Fraction)),
        ),
        (
            "point-to-point",
            variant(Strategy::PointToPoint, None, None),
        ),
        ("point-to-point_gauss_newton", {
            let mut o = variant(Strategy::PointToPoint, None, None);
            o.solver.quasi_newton = QuasiNewton::Never;
            o
        }),
        ("point-to-point_secant", {
            // The previous default: Gauss–Newton with secant updates.
            let mut o = variant(Strategy::PointToPoint, Some(Secant::WithConstraints), None);
            o.solver.quasi_newton = QuasiNewton::Never;
            o
        }),
    ];
    for (name, o) in variants {
        let r = synthesize(&params, &o, &mut |_| {}).unwrap();
        eprintln!(
            "{name}: status {}, {} iterations, cost {:.6}, simulations {:?}, qp {:.3} s",
            r.status.name(),
            r.iterations,
            r.cost,
            r.evaluations,
            r.qp_seconds
        );
        g.bench_function(name, |b| {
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
        threads: 0,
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
    let one_thread = Plant {
        threads: 1,
        ..plant.clone()
    };
    g.bench_function("jacobian_5s_40_variables_1_thread", |b| {
        b.iter(|| {
            one_thread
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
