//! The whole identification protocol (MODELS.md M6; issue 7's budget: at most 1 s):
//! steps (a)–(e) with the second pass of (c)–(e), from a prior (the default model) to a
//! subject that differs from it in every identified parameter; the Fcm update; and the
//! CLI's path (the protocol folder read from disk, then identified).
//!
//! Run: `cargo bench -p myostim-benches --bench identification`.

use std::hint::black_box;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, Criterion};
use myostim_core::knee::KneeParams;
use myostim_host::identify::protocol::{simulate_protocol, Noise, Protocol, ProtocolOptions};
use myostim_host::identify::{identify, Step};

/// The subject of the integration tests (tests/tests/identification.rs).
fn subject() -> KneeParams<f64> {
    let mut m = KneeParams::<f64>::default();
    m.quadriceps.l_ext = 0.41;
    m.quadriceps.moment_arm = 0.042;
    m.joint.static_torque = 12.4;
    m.joint.rest_angle = 88f64.to_radians();
    m.joint.inertia = 0.30;
    m.joint.damping = 1.25;
    m.quadriceps.b = 0.52;
    m.quadriceps.l0 = 0.41 + 0.042 * 55f64.to_radians();
    m.quadriceps.c2 = 7.0;
    m.quadriceps.c3 = 0.5;
    m.quadriceps.f_cm = 300.0;
    m.quadriceps.k_cm = 3000.0;
    m.quadriceps.u_c = 10.0;
    m.quadriceps.u_r = 5.0;
    m
}

fn protocol(noise: Noise) -> Protocol {
    simulate_protocol(
        &subject(),
        &ProtocolOptions {
            noise,
            seed: 1,
            ..ProtocolOptions::default()
        },
    )
    .unwrap()
}

fn bench(c: &mut Criterion) {
    let prior = KneeParams::default();
    let mut g = c.benchmark_group("identification");
    g.sample_size(20).measurement_time(Duration::from_secs(10));
    for (name, noise) in [
        ("noise_free", Noise::NONE),
        ("realistic_noise", Noise::REALISTIC),
    ] {
        let p = protocol(noise);
        g.bench_function(format!("all/{name}"), |b| {
            b.iter(|| identify(Step::All, black_box(&p), &prior).unwrap())
        });
    }
    let p = protocol(Noise::REALISTIC);
    let session1 = identify(Step::All, &p, &prior).unwrap().model;
    g.bench_function("fcm_update/realistic_noise", |b| {
        b.iter(|| identify(Step::FcmUpdate, black_box(&p), &session1).unwrap())
    });
    let dir = std::env::temp_dir().join(format!("myostim-bench-ident-{}", std::process::id()));
    p.save(&dir).unwrap();
    g.bench_function("all_from_folder/realistic_noise", |b| {
        b.iter(|| {
            let p = Protocol::load(black_box(&dir)).unwrap();
            identify(Step::All, &p, &prior).unwrap()
        })
    });
    g.finish();
    let _ = std::fs::remove_dir_all(&dir);
}

criterion_group!(benches, bench);
criterion_main!(benches);
