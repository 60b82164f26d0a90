//! The whole identification protocol (docs/models.md M6; budget: at most 1 s):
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

use myostim_integration_tests::identification_subject as subject;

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
