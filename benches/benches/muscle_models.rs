//! One step of each muscle model of docs/models.md M2–M4 (f32 as on the MCU, f64 as on the
//! host), and the inversion of a 1 s activation history.
//!
//! Run: `cargo bench -p myostim-benches --bench muscle_models`.

use std::hint::black_box;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use myostim_core::activation::{ActivationState, FirstOrderActivation, LinearActivation};
use myostim_core::ding::{DingParams, DingPulse, DingSimulator};
use myostim_core::fatigue::RienerFatigue;
use myostim_core::hill::{Drive, HillInput, Tendon, ThelenParams, ThelenSimulator};
use myostim_core::inversion::{excitation_from_activation, InversionOptions};
use myostim_core::units::{Current, PulseWidth};
use myostim_core::Real;

fn activation<T: Real>(c: &mut Criterion, ty: &str) {
    let f = T::from_f64;
    let lin = LinearActivation::<T>::default();
    let first = FirstOrderActivation::<T>::default();
    let mut g = c.benchmark_group("activation_step_1ms");
    g.bench_function(format!("hammerstein_linear_rk4_{ty}"), |b| {
        let mut s = ActivationState::<T> {
            a: f(0.2),
            a_dot: f(1.0),
        };
        b.iter(|| {
            s = lin.step(black_box(&s), black_box(f(0.6)), f(1e-3));
            s.a
        })
    });
    g.bench_function(format!("nagano_gerritsen_exact_{ty}"), |b| {
        let mut a = f(0.2);
        b.iter(|| {
            a = first.step(black_box(a), black_box(f(0.6)), f(1e-3));
            a
        })
    });
    let fat = RienerFatigue::<T>::default();
    g.bench_function(format!("riener_fatigue_exact_{ty}"), |b| {
        let mut p = T::one();
        b.iter(|| {
            p = fat.step(black_box(p), black_box(f(0.6)), f(1e-3));
            p
        })
    });
    g.finish();
}

fn thelen<T: Real>(c: &mut Criterion, ty: &str) {
    let f = T::from_f64;
    let p = ThelenParams::<T>::new(f(1000.0), f(0.1), f(0.2), f(0.2));
    let lmt = 0.2 * 1.02 + 0.1 * 0.2f64.cos();
    let mut g = c.benchmark_group("thelen_sample_1ms");
    for (tendon, name) in [(Tendon::Compliant, "compliant"), (Tendon::Rigid, "rigid")] {
        g.bench_function(format!("{name}_{ty}"), |b| {
            let first = HillInput {
                t: T::zero(),
                drive: f(0.5),
                mtu_length: f(lmt),
                mtu_velocity: T::zero(),
            };
            let mut sim = ThelenSimulator::new(&p, tendon, Drive::Excitation, first, None).unwrap();
            let mut k = 0u64;
            b.iter(|| {
                k += 1;
                let t = k as f64 * 1e-3;
                // A slow 1 Hz length oscillation of ±5 mm and a constant excitation.
                let w = 2.0 * std::f64::consts::PI;
                let o = sim
                    .advance(HillInput {
                        t: f(t),
                        drive: f(0.5),
                        mtu_length: f(lmt + 0.005 * (w * t).sin()),
                        mtu_velocity: f(0.005 * w * (w * t).cos()),
                    })
                    .unwrap();
                black_box(o.tendon_force)
            })
        });
    }
    g.bench_function(format!("compliant_derivative_only_{ty}"), |b| {
        b.iter(|| {
            black_box(p.compliant(black_box(f(0.5)), black_box(f(0.1)), f(lmt))).fiber_velocity
        })
    });
    g.finish();
}

fn ding<T: Real>(c: &mut Criterion, ty: &str) {
    let f = T::from_f64;
    let mut g = c.benchmark_group("ding_1ms");
    for (params, name) in [
        (
            DingParams::<T>::ding2003().with_fatigue(true),
            "ding2003_fatigue",
        ),
        (DingParams::<T>::ding2007(), "ding2007"),
    ] {
        g.bench_function(format!("{name}_{ty}"), |b| {
            let mut sim = DingSimulator::new(&params).unwrap();
            let mut k = 0u64;
            b.iter(|| {
                k += 1;
                let t = f(k as f64 * 1e-3);
                // A pulse every 30 ms (33 Hz).
                if k % 30 == 0 {
                    sim.pulse(DingPulse {
                        t,
                        pulse_width: PulseWidth::new(f(300.0)).unwrap(),
                        intensity: Current::new(f(80.0)).unwrap(),
                    })
                    .unwrap();
                }
                sim.advance_to(t).unwrap();
                black_box(sim.force())
            })
        });
    }
    g.finish();
}

fn inversion(c: &mut Criterion) {
    let d = LinearActivation::<f64>::default();
    let a: Vec<f64> = (0..1000)
        .map(|i| 0.4 + 0.2 * (i as f64 * 2e-3 * std::f64::consts::PI).sin())
        .collect();
    let mut e = vec![0.0; a.len()];
    let mut g = c.benchmark_group("inversion_1s_at_1ms");
    g.throughput(Throughput::Elements(a.len() as u64));
    for w in [0usize, 5] {
        g.bench_function(format!("excitation_smoothing_{w}_f64"), |b| {
            b.iter(|| {
                excitation_from_activation(
                    &d,
                    1e-3,
                    black_box(&a),
                    InversionOptions {
                        smoothing_half_width: w,
                    },
                    &mut e,
                )
                .unwrap();
                black_box(e[500])
            })
        });
    }
    g.finish();
}

fn all(c: &mut Criterion) {
    activation::<f32>(c, "f32");
    activation::<f64>(c, "f64");
    thelen::<f32>(c, "f32");
    thelen::<f64>(c, "f64");
    ding::<f32>(c, "f32");
    ding::<f64>(c, "f64");
    inversion(c);
}

criterion_group! {
    name = benches;
    config = Criterion::default().measurement_time(Duration::from_secs(2)).warm_up_time(Duration::from_millis(500));
    targets = all
}
criterion_main!(benches);
