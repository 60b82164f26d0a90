//! The knee model of docs/models.md M1 as a whole: the default model's behaviour against
//! paper 1's subjects, f32 against f64, and convergence as the step halves.

use myostim_core::knee::KneeParams;
use myostim_host::pattern::StimPattern;
use myostim_host::simulate::{simulate_knee, simulate_knee_in, Ramp, SimOptions, Trajectory};
use myostim_integration_tests::{demo_pattern, ramp};

fn run(pattern: &StimPattern, duration_s: f64, step_us: u64) -> Trajectory {
    let opts = SimOptions {
        step_us,
        ..SimOptions::default()
    };
    simulate_knee(&KneeParams::default(), pattern, duration_s, &opts).unwrap()
}

/// Largest |Δθ| (degrees) between two runs, compared at the instants both have.
fn max_angle_diff(a: &Trajectory, b: &Trajectory) -> f64 {
    let mut worst: f64 = 0.0;
    let mut j = 0;
    for (i, &t) in a.t_s.iter().enumerate() {
        while j < b.t_s.len() && b.t_s[j] < t - 1e-12 {
            j += 1;
        }
        if j < b.t_s.len() && (b.t_s[j] - t).abs() < 1e-12 {
            worst = worst.max((a.knee_flexion_deg[i] - b.knee_flexion_deg[j]).abs());
        }
    }
    worst
}

fn print_env(label: &str, v: f64) {
    eprintln!("{label}: {v:.6e}");
}

#[test]
fn default_knee_extends_under_quadriceps_and_falls_back() {
    let t = run(&demo_pattern(), 5.0, 1000);
    let s = t.summary();
    // Paper 1: from rest at 90° towards about 30–40° under 20 Hz quadriceps stimulation.
    assert!(
        (28.0..=42.0).contains(&s.min_angle_deg),
        "most extended {}",
        s.min_angle_deg
    );
    let at_stop = t.angle_at(3.0).unwrap();
    assert!(
        (30.0..=45.0).contains(&at_stop),
        "angle at end of train {at_stop}"
    );
    // It falls back once the train stops (pendulum around the rest angle).
    assert!(t.angle_at(5.0).unwrap() > 80.0);
    assert!(t.angle_at(3.8).unwrap() > 70.0);
    // Tetanic force builds over a few hundred ms: under half its peak at 0.3 s, then
    // relaxes to under 15 % of it 0.6 s after the train.
    let peak = s.peak_quadriceps_force_n;
    let f_at = |ts: f64| t.quadriceps.force_n[t.t_s.iter().position(|&x| x >= ts).unwrap()];
    assert!(
        f_at(0.3) < 0.5 * peak && f_at(1.0) > 0.6 * peak,
        "{} {}",
        f_at(0.3),
        peak
    );
    assert!(
        f_at(3.6) < 0.15 * peak,
        "relaxation {} of {peak}",
        f_at(3.6)
    );
    // No guard, no slack, the hamstrings idle.
    assert_eq!(t.stats.denominator_guards, 0);
    assert!(t.hamstrings.force_n.iter().all(|&f| f == 0.0));
    assert_eq!(t.stats.pulses, 60);
}

#[test]
fn knee_at_rest_stays_at_rest() {
    let p = ramp("quadriceps", 0.0, 20.0, 1.0, 1, 5.0, 2.0);
    let t = run(&p, 2.0, 1000);
    assert!(t.knee_flexion_deg.iter().all(|&a| (a - 90.0).abs() < 1e-12));
    assert!(t.quadriceps.force_n.iter().all(|&f| f == 0.0));
}

#[test]
fn hamstring_stimulation_flexes() {
    let p = ramp("hamstrings", 420.0, 20.0, 0.5, 5, 2.0, 3.0);
    let t = run(&p, 3.0, 1000);
    let s = t.summary();
    assert!(s.max_angle_deg > 100.0, "max flexion {}", s.max_angle_deg);
    assert!(
        s.min_angle_deg > 85.0,
        "it should not extend: {}",
        s.min_angle_deg
    );
}

#[test]
fn f32_and_f64_trajectories_agree() {
    let p = demo_pattern();
    let opts = SimOptions::default();
    let a = simulate_knee_in::<f64>(&KneeParams::default(), &p, 5.0, &opts).unwrap();
    let b = simulate_knee_in::<f32>(&KneeParams::default(), &p, 5.0, &opts).unwrap();
    let d = max_angle_diff(&a, &b);
    print_env("f32 vs f64 max |Δθ| (deg)", d);
    // Tolerance: 0.02° over 5 s (f32 round-off, ~1e-7 relative, grows through the
    // oscillatory dynamics; measured 5.7e-5°).
    assert!(d < 0.02, "f32 and f64 differ by {d}°");
    let fd = a
        .quadriceps
        .force_n
        .iter()
        .zip(&b.quadriceps.force_n)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max);
    assert!(fd < 0.05, "forces differ by {fd} N");
}

/// A 33 Hz train: pulse instants (every 30 303 µs) and the Πc kinks fall between grid
/// points, so the steps are split at events.
fn off_grid_pattern() -> StimPattern {
    ramp("quadriceps", 400.0, 33.0, 0.8, 8, 2.2, 3.0)
}

#[test]
fn converges_as_the_step_halves() {
    for p in [demo_pattern(), off_grid_pattern()] {
        let dur = p.duration_s().min(3.0);
        let reference = run(&p, dur, 125);
        let mut errors = Vec::new();
        for step in [4000, 2000, 1000, 500] {
            let e = max_angle_diff(&run(&p, dur, step), &reference);
            print_env(&format!("step {step} µs: max |Δθ| vs 125 µs (deg)"), e);
            errors.push(e);
        }
        // Each halving must cut the error at least 2.5× (observed order of accuracy
        // above 1.3; RK4 is fourth order where the model is smooth, the |ε̇c| and sign
        // terms make it piecewise smooth) and the 1 ms default is within 0.01°.
        for w in errors.windows(2) {
            assert!(w[1] < w[0] / 2.5, "errors {errors:?}");
        }
        assert!(errors[2] < 0.01, "1 ms step error {}°", errors[2]);
    }
}

#[test]
fn off_grid_pulses_split_steps() {
    let t = run(&off_grid_pattern(), 3.0, 1000);
    assert!(t.stats.substeps > t.stats.steps, "{:?}", t.stats);
    // 33 Hz for 2.2 s: pulses at k·30 303 µs < 2.2 s.
    assert_eq!(t.stats.pulses, 73);
}

#[test]
fn shipped_demo_pattern_is_the_documented_ramp() {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../examples/patterns/quadriceps_ramp_20hz.json"
    );
    let shipped = StimPattern::load(std::path::Path::new(path)).unwrap();
    assert_eq!(shipped, Ramp::demo().to_pattern().unwrap());
}

#[test]
fn docs_table_matches_the_default_model() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../docs/knee-model.md");
    let text = std::fs::read_to_string(path).unwrap();
    let p = KneeParams::default();
    let mut seen = 0;
    for line in text.lines() {
        let cells: Vec<&str> = line.split('|').map(str::trim).collect();
        if cells.len() < 4 || !cells[1].contains('.') || cells[1].contains(' ') {
            continue;
        }
        let value: f64 = cells[2]
            .parse()
            .unwrap_or_else(|_| panic!("bad value in {line}"));
        let actual = myostim_host::model::get_param(&p, cells[1]).unwrap();
        assert_eq!(value, actual, "docs/knee-model.md row {}", cells[1]);
        seen += 1;
    }
    assert_eq!(
        seen,
        myostim_host::model::param_names().len(),
        "every parameter has a row"
    );
}
