//! Hybrid-orthosis co-actuation (paper 3) on data/gait2392_walk: one gait cycle
//! (101 frames) for CF1–CF4 with the 15 muscles + 3 orthosis torques and with all 43
//! right-leg muscles, step 1 (the capacity), and the 180 s fatigue run (146 cycles).
//! The baselines (scipy SLSQP and quadprog per frame for CF1–CF3, scipy linprog with
//! HiGHS per frame for CF4) are `benches/python/coactuation_baseline.sh`.
//!
//! Run: `cargo bench -p myostim-benches --bench coactuation`.

use std::hint::black_box;
use std::path::Path;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use myostim_host::coactuation::fatigue::{solve_fatigue, FatigueModel, FatigueOptions};
use myostim_host::coactuation::{capacity, solve_cycle, CoactOptions, Cost, Dataset};

fn dataset(muscles: Option<&str>) -> Dataset {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../data/gait2392_walk");
    let m = muscles.map(|f| dir.join(f));
    Dataset::load_csv_dir(&dir, m.as_deref(), None).expect("the dataset loads")
}

const COSTS: [Cost; 4] = [Cost::Cf1, Cost::Cf2, Cost::Cf3, Cost::Cf4];

fn cycles(c: &mut Criterion) {
    for (label, file) in [
        ("15", None),
        ("43", Some("extra_all_right_leg_muscles.csv")),
    ] {
        let d = dataset(file);
        let cap = capacity(&d);
        let mut g = c.benchmark_group(format!("coactuation_cycle_{label}_muscles"));
        g.throughput(Throughput::Elements(d.frames() as u64));
        for cost in COSTS {
            let o = CoactOptions {
                cost,
                ..CoactOptions::default()
            };
            g.bench_function(cost.name(), |b| {
                b.iter(|| {
                    let r = solve_cycle(black_box(&d), &cap, &o).expect("solves");
                    assert!(r.unsolved().is_empty());
                    r
                })
            });
        }
        g.bench_function("step1_capacity", |b| b.iter(|| capacity(black_box(&d))));
        g.finish();
    }
}

fn fatigue(c: &mut Criterion) {
    let d = dataset(None);
    let cap = capacity(&d);
    let o = CoactOptions::default();
    let mut g = c.benchmark_group("coactuation_fatigue_180s_cf1");
    g.sample_size(10).measurement_time(Duration::from_secs(20));
    for name in ["exponential", "riener"] {
        let f = FatigueOptions {
            model: FatigueModel::parse(name).expect("known"),
            duration_s: 180.0,
        };
        g.bench_function(name, |b| {
            b.iter(|| solve_fatigue(black_box(&d), &cap, &o, &f).expect("runs"))
        });
    }
    g.finish();
}

criterion_group!(benches, cycles, fatigue);
criterion_main!(benches);
