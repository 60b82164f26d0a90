//! Hybrid-orthosis co-actuation (paper 3, docs/models.md M7) on the gait2392 cycle in
//! `data/gait2392_walk`: step 1 against the dataset's own rigid-tendon geometry; step 2's
//! torque equality (1e-6 N·m), bounds and assist sign at every frame for CF1–CF4; CF4
//! against CF1; δ's direction; the strict force model's infeasible frames; fatigue and
//! FES trends; errors that name the problem. (The independent check of the optimum by
//! another solver is `python/tests/test_coactuation.py`.)

use std::fs;
use std::path::{Path, PathBuf};

use myostim_host::coactuation::fatigue::{solve_fatigue, FatigueModel, FatigueOptions};
use myostim_host::coactuation::fes::{fes_profiles, FesOptions};
use myostim_host::coactuation::{
    capacity, solve_cycle, Capacity, CoactOptions, Cost, CycleResult, Dataset, ForceModel,
};

fn data_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../data/gait2392_walk")
}

fn load() -> (Dataset, Capacity) {
    let d = Dataset::load_csv_dir(&data_dir(), None, None).unwrap();
    let c = capacity(&d);
    (d, c)
}

fn opts(cost: Cost) -> CoactOptions {
    CoactOptions {
        cost,
        ..CoactOptions::default()
    }
}

const COSTS: [Cost; 4] = [Cost::Cf1, Cost::Cf2, Cost::Cf3, Cost::Cf4];

/// Checks the equality (1e-6 N·m), a ∈ [0, 1], |To| ≤ To,max and, when `assist`, the
/// sign of To, at every solved frame, recomputing everything from the data.
fn check_frames(d: &Dataset, c: &Capacity, o: &CoactOptions, r: &CycleResult) {
    let nm = d.muscles.len();
    for i in 0..d.frames() {
        if !r.status[i].is_solved() {
            assert!(r.activation.iter().all(|a| a[i].is_nan()), "frame {i}");
            continue;
        }
        for j in 0..nm {
            let a = r.activation[j][i];
            assert!((0.0..=1.0).contains(&a), "frame {i} muscle {j}: a = {a}");
            let f = match o.force_model {
                ForceModel::Scaled => a * c.max_force_n[j][i],
                ForceModel::Strict => a * c.active_n[j][i] + c.passive_n[j][i],
            };
            assert!((f - r.force_n[j][i]).abs() <= 1e-9 * f.abs().max(1.0));
        }
        for k in 0..3 {
            let t = d.gait.moment_nm[k][i];
            let to = r.orthosis_nm[k][i];
            let muscle: f64 = (0..nm)
                .map(|j| d.kinematics.moment_arm_m[j][k][i] * r.force_n[j][i])
                .sum();
            let res = (muscle + to - t).abs();
            assert!(res <= 1e-6, "frame {i} joint {k}: residual {res:e} N·m");
            assert!(
                to.abs() <= o.orthosis_max_nm[k],
                "frame {i} joint {k}: To = {to}"
            );
            if o.assist {
                assert!(to * t >= 0.0, "frame {i} joint {k}: To = {to}, T = {t}");
            }
        }
    }
}

#[test]
fn step1_capacity_follows_the_datasets_rigid_tendon_geometry() {
    let (d, c) = load();
    // The dataset's derived column fiber_length_norm_rigid (6 significant digits).
    let text = fs::read_to_string(data_dir().join("muscle_kinematics.csv")).unwrap();
    let mut lines = text.lines();
    let head: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |n: &str| head.iter().position(|h| *h == n).unwrap();
    let (cf, cm, cl) = (col("frame"), col("muscle"), col("fiber_length_norm_rigid"));
    let mut checked = 0;
    for l in lines {
        let f: Vec<&str> = l.split(',').collect();
        let i: usize = f[cf].parse().unwrap();
        let j = d.muscles.iter().position(|m| m.name == f[cm]).unwrap();
        let want: f64 = f[cl].parse().unwrap();
        let got = c.norm_fiber_length[j][i];
        assert!(
            (got - want).abs() <= 1e-5 * want,
            "{} frame {i}: {got} vs {want}",
            f[cm]
        );
        checked += 1;
    }
    assert_eq!(checked, 15 * 101);
    for j in 0..15 {
        for i in 0..101 {
            let (t, a, p) = (c.max_force_n[j][i], c.active_n[j][i], c.passive_n[j][i]);
            assert!(t > 0.0 && a >= 0.0 && p >= 0.0);
            assert!((a + p - t).abs() <= 1e-9 * t);
            // At full activation no fibre exceeds its eccentric ceiling Flen·F0 plus passive.
            let pr = &d.muscles[j].params;
            assert!(a <= pr.flen * pr.max_isometric_force * 1.000_001);
        }
    }
    // The README: rectus femoris reaches ~1.85 lopt in swing (rigid tendon).
    let rf = d
        .muscles
        .iter()
        .position(|m| m.name == "rect_fem_r")
        .unwrap();
    let peak = c.norm_fiber_length[rf].iter().copied().fold(0.0, f64::max);
    assert!((peak - 1.85).abs() < 0.01, "rectus femoris peak {peak}");
}

#[test]
fn every_cost_meets_the_torque_equality_and_bounds_at_every_frame() {
    let (d, c) = load();
    for cost in COSTS {
        let o = opts(cost);
        let r = solve_cycle(&d, &c, &o).unwrap();
        assert!(
            r.unsolved().is_empty(),
            "{cost:?}: unsolved {:?}",
            r.unsolved()
        );
        assert!(r.max_equality_residual_nm <= 1e-6);
        check_frames(&d, &c, &o, &r);
        // Both actuators work: neither share is trivially 0.
        let so: f64 = r.orthosis_nm.iter().flatten().map(|x| x.abs()).sum();
        let sm: f64 = r.muscle_torque_nm.iter().flatten().map(|x| x.abs()).sum();
        assert!(
            so > 100.0 && sm > 100.0,
            "{cost:?}: orthosis {so}, muscles {sm} N·m"
        );
    }
}

#[test]
fn without_the_assist_constraint_bounds_still_hold_and_cf1_cost_is_no_higher() {
    let (d, c) = load();
    let with = opts(Cost::Cf1);
    let without = CoactOptions {
        assist: false,
        ..opts(Cost::Cf1)
    };
    let a = solve_cycle(&d, &c, &with).unwrap();
    let b = solve_cycle(&d, &c, &without).unwrap();
    check_frames(&d, &c, &without, &b);
    // CF1 objective recomputed; the feasible set without the sign constraint is larger.
    let cost = |r: &CycleResult, i: usize| {
        let m: f64 = (0..15)
            .map(|j| (r.force_n[j][i] / d.muscles[j].params.max_isometric_force).powi(2))
            .sum();
        let t: f64 = (0..3).map(|k| (r.orthosis_nm[k][i] / 80.0).powi(2)).sum();
        0.5 * m + 0.5 * t
    };
    for i in 0..d.frames() {
        assert!(cost(&b, i) <= cost(&a, i) + 1e-7, "frame {i}");
    }
}

#[test]
fn cf4_largest_effort_is_no_larger_than_cf1s() {
    let (d, c) = load();
    let r1 = solve_cycle(&d, &c, &opts(Cost::Cf1)).unwrap();
    let r4 = solve_cycle(&d, &c, &opts(Cost::Cf4)).unwrap();
    let mut strictly = 0;
    for i in 0..d.frames() {
        let (e1, e4) = (r1.max_effort[i], r4.max_effort[i]);
        assert!(e4 <= e1 + 1e-7, "frame {i}: CF4 {e4} > CF1 {e1}");
        if e4 < e1 - 1e-3 {
            strictly += 1;
        }
    }
    // The bound is not vacuous: CF4 is strictly lower at most frames.
    assert!(strictly > 50, "{strictly} frames strictly lower");
}

/// δ weights the muscle term of eq. 5 (`δ·Σh1ⁿ + (1 − δ)·Σh2ⁿ`), so raising δ makes
/// muscle effort dearer and moves torque to the motors. (Paper 3's prose,
/// say the opposite, "a higher value of δ prioritizes muscle actuation"; the equation
/// as printed and docs/models.md M7 are what is implemented. See docs/coactuation.md.)
#[test]
fn raising_delta_shifts_torque_from_the_muscles_to_the_motors_as_eq5_weights_it() {
    let (d, c) = load();
    for cost in [Cost::Cf1, Cost::Cf2, Cost::Cf3] {
        let total = |delta: f64| {
            let o = CoactOptions {
                delta,
                ..opts(cost)
            };
            let r = solve_cycle(&d, &c, &o).unwrap();
            assert!(r.unsolved().is_empty());
            let so: f64 = r.orthosis_nm.iter().flatten().map(|x| x.abs()).sum();
            let sm: f64 = r.muscle_torque_nm.iter().flatten().map(|x| x.abs()).sum();
            (so, sm)
        };
        let (o3, m3) = total(0.3);
        let (o5, m5) = total(0.5);
        let (o7, m7) = total(0.7);
        assert!(o3 < o5 && o5 < o7, "{cost:?}: orthosis {o3} {o5} {o7} N·m");
        assert!(m3 > m5 && m5 > m7, "{cost:?}: muscles {m3} {m5} {m7} N·m");
    }
}

#[test]
fn the_strict_force_model_reports_the_frames_nothing_can_meet() {
    let (d, c) = load();
    let o = CoactOptions {
        force_model: ForceModel::Strict,
        ..opts(Cost::Cf1)
    };
    let r = solve_cycle(&d, &c, &o).unwrap();
    let inf = r.infeasible();
    assert_eq!(
        inf,
        r.unsolved(),
        "only certified infeasibility, no solver failure"
    );
    // Swing frames (rectus femoris far beyond lopt) are among them; most frames solve.
    assert!(inf.iter().any(|&i| (60..=75).contains(&i)), "{inf:?}");
    assert!(inf.len() < 60, "{inf:?}");
    check_frames(&d, &c, &o, &r);
    // With motors that can give anything (and may oppose the moment), every frame
    // solves: the infeasibility is the bounds', not a solver artefact.
    let big = CoactOptions {
        orthosis_max_nm: vec![1.0e4; 3],
        assist: false,
        ..o.clone()
    };
    let rb = solve_cycle(&d, &c, &big).unwrap();
    assert!(rb.unsolved().is_empty(), "{:?}", rb.unsolved());
    check_frames(&d, &c, &big, &rb);
    // Each reported frame is infeasible only because of the bounds: the same frame
    // solves once they are lifted.
    let i = inf[0];
    assert!(!r.status[i].is_solved() && rb.status[i].is_solved());
}

#[test]
fn a_joint_without_a_motor_gets_no_orthosis_torque() {
    let (d, c) = load();
    let o = CoactOptions {
        orthosis_max_nm: vec![0.0, 80.0, 80.0],
        ..opts(Cost::Cf1)
    };
    let r = solve_cycle(&d, &c, &o).unwrap();
    for i in 0..d.frames() {
        if r.status[i].is_solved() {
            assert_eq!(r.orthosis_nm[0][i], 0.0);
        }
    }
    check_frames(&d, &c, &o, &r);
    // The README: rectus femoris alone cannot flex the hip at pre-swing (frames 55–59).
    let inf = r.infeasible();
    assert!(inf.iter().any(|i| (55..=59).contains(i)), "{inf:?}");
}

#[test]
fn the_43_muscle_set_solves_every_frame() {
    let dir = data_dir();
    let d = Dataset::load_csv_dir(
        &dir,
        Some(&dir.join("extra_all_right_leg_muscles.csv")),
        None,
    )
    .unwrap();
    assert_eq!(d.muscles.len(), 43);
    let c = capacity(&d);
    for cost in [Cost::Cf1, Cost::Cf4] {
        let o = opts(cost);
        let r = solve_cycle(&d, &c, &o).unwrap();
        assert!(r.unsolved().is_empty());
        check_frames(&d, &c, &o, &r);
    }
}

/// Mean of a slice's finite values.
fn mean(v: &[f64]) -> f64 {
    let f: Vec<f64> = v.iter().copied().filter(|x| x.is_finite()).collect();
    f.iter().sum::<f64>() / f.len() as f64
}

#[test]
fn under_fatigue_activations_and_fes_rise_and_the_orthosis_takes_over() {
    let (d, c) = load();
    let o = opts(Cost::Cf1);
    let fes_opts = FesOptions::default();
    for model in [
        FatigueModel::parse("exponential").unwrap(),
        FatigueModel::parse("riener").unwrap(),
    ] {
        let run = solve_fatigue(
            &d,
            &c,
            &o,
            &FatigueOptions {
                model,
                duration_s: 60.0,
            },
        )
        .unwrap();
        assert_eq!(run.cycles, 49);
        assert!(run.max_equality_residual_nm <= 1e-6);
        let s = run.summary();
        let last = run.cycles - 1;
        assert_eq!(s.unsolved[0], 0);
        assert!(
            s.mean_activation[last] > s.mean_activation[0] * 1.02,
            "{}: mean activation {} → {}",
            run.model,
            s.mean_activation[0],
            s.mean_activation[last]
        );
        assert!(s.mean_psi[last] < s.mean_psi[0]);
        // The exponential law loses ~40 % of capacity in 60 s; Riener's, driven by
        // this cycle's low mean activations (~0.05), only a few %.
        let margin = if run.model == "exponential" {
            0.05
        } else {
            0.001
        };
        for k in 0..3 {
            assert!(
                s.orthosis_share[k][last] > s.orthosis_share[k][0] + margin,
                "{} joint {k}: share {} → {}",
                run.model,
                s.orthosis_share[k][0],
                s.orthosis_share[k][last]
            );
        }
        // Monotone over the run (cycle to cycle, within rounding).
        for w in s.mean_psi.windows(2) {
            assert!(w[1] <= w[0] + 1e-12);
        }
        let fes = fes_profiles(&run.muscles, &run.t_s, &run.activation, &fes_opts).unwrap();
        let first = run.cycle_range(0);
        let lastr = run.cycle_range(last);
        let m0: f64 = fes.stimulus.iter().map(|s| mean(&s[first.clone()])).sum();
        let m1: f64 = fes.stimulus.iter().map(|s| mean(&s[lastr.clone()])).sum();
        assert!(
            m1 > m0,
            "{}: FES {m0} → {m1} mA (sum of muscle means)",
            run.model
        );
    }
}

#[test]
fn riener_fatigue_hits_the_most_active_muscles_hardest() {
    let (d, c) = load();
    let run = solve_fatigue(
        &d,
        &c,
        &opts(Cost::Cf1),
        &FatigueOptions {
            model: FatigueModel::parse("riener").unwrap(),
            duration_s: 30.0,
        },
    )
    .unwrap();
    let n = run.t_s.len();
    let act: Vec<f64> = run.activation.iter().map(|a| mean(a)).collect();
    let psi: Vec<f64> = run.psi.iter().map(|p| p[n - 1]).collect();
    let most = (0..15).max_by(|&a, &b| act[a].total_cmp(&act[b])).unwrap();
    let least = (0..15).min_by(|&a, &b| act[a].total_cmp(&act[b])).unwrap();
    assert!(
        psi[most] < psi[least],
        "ψ most active {} vs least {}",
        psi[most],
        psi[least]
    );
    // ψ of every muscle is the core's exact step of its own held activations.
    let m = myostim_core::fatigue::RienerFatigue::<f64>::default();
    let dt = d.dt();
    for j in [most, least] {
        let mut p = 1.0;
        for g in 0..n {
            assert!((run.psi[j][g] - p).abs() <= 1e-12);
            p = m.step(p, run.activation[j][g], dt);
        }
    }
}

#[test]
fn fes_profiles_stay_between_threshold_and_saturation() {
    let (d, c) = load();
    let r = solve_cycle(&d, &c, &opts(Cost::Cf1)).unwrap();
    let f = fes_profiles(&r.muscles, &r.t_s, &r.activation, &FesOptions::default()).unwrap();
    assert_eq!(f.unit, "mA");
    assert!(f.filled_frames.is_empty());
    for s in &f.stimulus {
        assert_eq!(s.len(), 101);
        assert!(s.iter().all(|u| (20.0..=60.0).contains(u)));
    }
    // A more active muscle gets a higher mean intensity (monotone chain a → e → U).
    let act: Vec<f64> = r.activation.iter().map(|a| mean(a)).collect();
    let most = (0..15).max_by(|&a, &b| act[a].total_cmp(&act[b])).unwrap();
    let least = (0..15).min_by(|&a, &b| act[a].total_cmp(&act[b])).unwrap();
    assert!(mean(&f.stimulus[most]) > mean(&f.stimulus[least]));
    // At a fixed intensity the profile is a frequency (Hz), within [0, max].
    let fixed = FesOptions {
        modulation: myostim_core::inversion::Modulation::Frequency {
            intensity: 50.0,
            max_frequency_hz: 100.0,
        },
        ..FesOptions::default()
    };
    let g = fes_profiles(&r.muscles, &r.t_s, &r.activation, &fixed).unwrap();
    assert_eq!(g.unit, "Hz");
    for s in &g.stimulus {
        assert!(s.iter().all(|f| (0.0..=100.0).contains(f)));
    }
    assert!(mean(&g.stimulus[most]) > mean(&g.stimulus[least]));
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("myostim-coact-{}-{name}", std::process::id()));
    let _ = fs::remove_dir_all(&d);
    fs::create_dir_all(&d).unwrap();
    for f in ["gait_cycle.csv", "muscles.csv", "muscle_kinematics.csv"] {
        fs::copy(data_dir().join(f), d.join(f)).unwrap();
    }
    d
}

fn err_of(dir: &Path) -> String {
    Dataset::load_csv_dir(dir, None, None)
        .unwrap_err()
        .to_string()
}

#[test]
fn bad_inputs_name_the_problem_and_where() {
    // A non-number in the kinematics: line and column named.
    let d = scratch("num");
    let p = d.join("muscle_kinematics.csv");
    let text = fs::read_to_string(&p).unwrap();
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    let mut f: Vec<String> = lines[5].split(',').map(String::from).collect();
    f[4] = format!("x{}", f[4]);
    lines[5] = f.join(",");
    fs::write(&p, lines.join("\n")).unwrap();
    let e = err_of(&d);
    assert!(
        e.contains("muscle_kinematics.csv") && e.contains("line 6, column 5 (mtu_length_m)"),
        "{e}"
    );
    // A missing frame of one muscle.
    let d = scratch("frame");
    let p = d.join("muscle_kinematics.csv");
    let text = fs::read_to_string(&p).unwrap();
    let kept: Vec<&str> = text
        .lines()
        .filter(|l| !l.starts_with("7,") || !l.contains(",tib_ant_r,"))
        .collect();
    fs::write(&p, kept.join("\n")).unwrap();
    let e = err_of(&d);
    assert!(e.contains("'tib_ant_r' has no row for frame 7"), "{e}");
    // A muscle parameter out of range: file, line, muscle named.
    let d = scratch("param");
    let p = d.join("muscles.csv");
    let text = fs::read_to_string(&p).unwrap();
    fs::write(&p, text.replacen(",1169,", ",-1169,", 1)).unwrap();
    let e = err_of(&d);
    assert!(
        e.contains("muscles.csv") && e.contains("line 2, muscle 'rect_fem_r'"),
        "{e}"
    );
    // A missing file.
    let d = scratch("missing");
    fs::remove_file(d.join("gait_cycle.csv")).unwrap();
    let e = err_of(&d);
    assert!(e.contains("gait_cycle.csv"), "{e}");
    // Options.
    let (ds, c) = load();
    let bad = CoactOptions {
        delta: 1.5,
        ..opts(Cost::Cf1)
    };
    let e = solve_cycle(&ds, &c, &bad).unwrap_err().to_string();
    assert!(e.contains("delta = 1.5 is outside [0, 1]"), "{e}");
    let bad = CoactOptions {
        orthosis_max_nm: vec![80.0, 80.0],
        ..opts(Cost::Cf1)
    };
    let e = solve_cycle(&ds, &c, &bad).unwrap_err().to_string();
    assert!(e.contains("2 orthosis maxima given"), "{e}");
    let e = ds.select_muscles(&["soleus_r"]).unwrap_err().to_string();
    assert!(e.contains("no muscle 'soleus_r'"), "{e}");
}

/// The cost `Σ w_a·a² + Σ w_o·To²` of a CF1–CF3 answer (dimensionless).
fn qp_cost(fd: &myostim_host::coactuation::FrameData, a: &[f64], to: &[f64]) -> f64 {
    let m: f64 = a
        .iter()
        .zip(&fd.activation_weight)
        .map(|(x, w)| w * x * x)
        .sum();
    let o: f64 = to
        .iter()
        .zip(&fd.torque_weight)
        .map(|(x, w)| w * x * x)
        .sum();
    m + o
}

/// The largest torque-equality residual of an answer (N·m).
fn residual(fd: &myostim_host::coactuation::FrameData, a: &[f64], to: &[f64]) -> f64 {
    (0..fd.moment_nm.len())
        .map(|k| {
            let m: f64 = (0..a.len())
                .map(|j| fd.arm_m[j][k] * (a[j] * fd.force_per_activation_n[j] + fd.passive_n[j]))
                .sum();
            (m + to[k] - fd.moment_nm[k]).abs()
        })
        .fold(0.0, f64::max)
}

/// Two frame solvers for `d`'s muscles (CF4's if `minimax`): with the fast paths, and
/// on Clarabel alone (the reference).
fn fast_and_reference(
    d: &Dataset,
    minimax: bool,
) -> (
    myostim_host::coactuation::FrameSolver,
    myostim_host::coactuation::FrameSolver,
) {
    use myostim_host::coactuation::FrameSolver;
    let spans: Vec<Vec<usize>> = (0..d.muscles.len())
        .map(|j| {
            (0..3)
                .filter(|&k| d.kinematics.moment_arm_m[j][k].iter().any(|r| *r != 0.0))
                .collect()
        })
        .collect();
    let fast = FrameSolver::new(spans.clone(), 3, minimax);
    let mut reference = FrameSolver::new(spans, 3, minimax);
    reference.set_fast_path(false);
    (fast, reference)
}

#[test]
fn the_fast_path_agrees_with_clarabel_at_every_frame() {
    use myostim_host::coactuation::frame_data;
    // CF1–CF3 through the fast path (dual Newton, warm-started frame to frame) against
    // Clarabel alone, frame by frame over the cycle, both force models, with and
    // without the assist constraint, 15 and 43 muscles. Same status at every frame;
    // at solved frames the cost to 1e-5 relative and never above Clarabel's beyond its
    // relative gap tolerance 1e-9 plus 1e-10 (the rounding of a cost ~1e-3),
    // for CF1 and CF3 (unique optima) activations to 2e-4 and orthosis torques to
    // 2e-3 N·m. CF4 is always Clarabel.
    let dir = data_dir();
    let all = dir.join("extra_all_right_leg_muscles.csv");
    let mut fast_frames = 0usize;
    let mut fast_infeasible = 0usize;
    let mut fallback_solved = 0usize;
    let mut cases = 0usize;
    let (mut worst_cost, mut worst_a, mut worst_to) = (0.0f64, 0.0f64, 0.0f64);
    for muscles in [None, Some(all.as_path())] {
        let d = Dataset::load_csv_dir(&dir, muscles, None).unwrap();
        let c = capacity(&d);
        for cost in [Cost::Cf1, Cost::Cf2, Cost::Cf3] {
            for force_model in [ForceModel::Scaled, ForceModel::Strict] {
                if muscles.is_some() && force_model == ForceModel::Strict {
                    continue;
                }
                for assist in [true, false] {
                    let o = CoactOptions {
                        cost,
                        force_model,
                        assist,
                        ..CoactOptions::default()
                    };
                    let (mut fast, mut reference) = fast_and_reference(&d, false);
                    for i in 0..d.frames() {
                        let fd = frame_data(&d, &c, &o, i).unwrap();
                        let x = fast.solve(&fd).unwrap();
                        let y = reference.solve(&fd).unwrap();
                        assert!(!y.fast);
                        let at = format!("{cost:?} {force_model:?} assist {assist} frame {i}");
                        assert_eq!(x.status.is_solved(), y.status.is_solved(), "{at}");
                        assert_eq!(x.status, y.status, "{at}");
                        cases += 1;
                        if !x.status.is_solved() {
                            if x.fast {
                                fast_infeasible += 1;
                            }
                            continue;
                        }
                        if x.fast {
                            fast_frames += 1;
                        } else {
                            fallback_solved += 1;
                        }
                        let (cx, cy) = (
                            qp_cost(&fd, &x.activation, &x.orthosis_nm),
                            qp_cost(&fd, &y.activation, &y.orthosis_nm),
                        );
                        let rel = (cx - cy).abs() / cy.abs().max(1e-12);
                        worst_cost = worst_cost.max(rel);
                        assert!(rel <= 1e-5, "{at}: cost {cx} vs Clarabel {cy}");
                        // Never worse than the interior point beyond its own gap.
                        assert!(
                            cx <= cy * (1.0 + 1e-9) + 1e-10,
                            "{at}: cost {cx} > {cy}; residuals {:e} vs {:e}; a {:?} vs {:?}; To {:?} vs {:?}",
                            residual(&fd, &x.activation, &x.orthosis_nm),
                            residual(&fd, &y.activation, &y.orthosis_nm),
                            x.activation, y.activation, x.orthosis_nm, y.orthosis_nm
                        );
                        if cost == Cost::Cf2 {
                            // CF2's weights vanish with the velocities, so its optimum
                            // is not unique there: the cost is what must agree.
                            continue;
                        }
                        for (p, q) in x.activation.iter().zip(&y.activation) {
                            worst_a = worst_a.max((p - q).abs());
                            assert!((p - q).abs() <= 2e-4, "{at}: a {p} vs {q}");
                        }
                        for (p, q) in x.orthosis_nm.iter().zip(&y.orthosis_nm) {
                            worst_to = worst_to.max((p - q).abs());
                            assert!((p - q).abs() <= 2e-3, "{at}: To {p} vs {q} N·m");
                        }
                    }
                }
            }
        }
    }
    eprintln!(
        "{cases} frames compared; {fast_frames} solved by the fast path, {fallback_solved} by the fallback, \
         {fast_infeasible} certified infeasible by the fast path (Farkas direction); \
         worst relative cost difference {worst_cost:.2e}, activation {worst_a:.2e}, torque {worst_to:.2e} N·m"
    );
    // The fast path carries the solved frames of the scaled model: it must not be
    // falling back silently.
    assert!(
        fast_frames > 10 * fallback_solved.max(1),
        "{fast_frames} vs {fallback_solved}"
    );
}

/// CF4's largest normalised effort of an answer (dimensionless).
fn cf4_effort(fd: &myostim_host::coactuation::FrameData, a: &[f64], to: &[f64]) -> f64 {
    let m = a
        .iter()
        .zip(&fd.activation_weight)
        .map(|(x, w)| w * x)
        .fold(0.0, f64::max);
    to.iter()
        .zip(&fd.torque_weight)
        .map(|(x, w)| w * x.abs())
        .fold(m, f64::max)
}

#[test]
fn the_cf4_fast_path_agrees_with_clarabel_at_every_frame() {
    use myostim_host::coactuation::{frame_data, FrameStatus};
    // CF4 through the pair search (warm-started frame to frame) against Clarabel alone,
    // frame by frame over the cycle: 15 and 43 muscles, both force models, with and
    // without the assist constraint. Same status at every frame (the strict model's
    // infeasible frames certified by the fast path's Farkas direction where it finds
    // one); at solved frames the largest effort within 1e-7 of Clarabel's (absolute;
    // the effort is in [0, 1]) and never above it beyond 1e-9 (Clarabel's gap).
    let dir = data_dir();
    let all = dir.join("extra_all_right_leg_muscles.csv");
    let (mut cases, mut fast_solved, mut fast_infeasible, mut fallback) = (0usize, 0, 0, 0);
    let mut pivots = 0u64;
    let mut worst = 0.0f64;
    for muscles in [None, Some(all.as_path())] {
        let d = Dataset::load_csv_dir(&dir, muscles, None).unwrap();
        let c = capacity(&d);
        for force_model in [ForceModel::Scaled, ForceModel::Strict] {
            for assist in [true, false] {
                let o = CoactOptions {
                    cost: Cost::Cf4,
                    force_model,
                    assist,
                    ..CoactOptions::default()
                };
                let (mut fast, mut reference) = fast_and_reference(&d, true);
                for i in 0..d.frames() {
                    let fd = frame_data(&d, &c, &o, i).unwrap();
                    let x = fast.solve(&fd).unwrap();
                    let y = reference.solve(&fd).unwrap();
                    assert!(!y.fast);
                    let at = format!(
                        "{} muscles {force_model:?} assist {assist} frame {i}",
                        d.muscles.len()
                    );
                    assert_eq!(x.status, y.status, "{at}");
                    cases += 1;
                    match (x.fast, x.status) {
                        (true, FrameStatus::Solved) => {
                            fast_solved += 1;
                            pivots += u64::from(x.iterations);
                        }
                        (true, FrameStatus::Infeasible) => fast_infeasible += 1,
                        _ => fallback += 1,
                    }
                    if !x.status.is_solved() {
                        continue;
                    }
                    assert!(residual(&fd, &x.activation, &x.orthosis_nm) <= 1e-6, "{at}");
                    let (sx, sy) = (
                        cf4_effort(&fd, &x.activation, &x.orthosis_nm),
                        cf4_effort(&fd, &y.activation, &y.orthosis_nm),
                    );
                    worst = worst.max((sx - sy).abs());
                    assert!(
                        (sx - sy).abs() <= 1e-7,
                        "{at}: effort {sx} vs Clarabel {sy}"
                    );
                    assert!(sx <= sy + 1e-9, "{at}: effort {sx} > Clarabel's {sy}");
                }
            }
        }
    }
    eprintln!(
        "CF4: {cases} frames compared; fast path: {fast_solved} solved ({pivots} pivots), \
         {fast_infeasible} certified infeasible; {fallback} to Clarabel; \
         worst effort difference {worst:.2e}"
    );
    assert!(
        fast_solved + fast_infeasible > 10 * fallback.max(1),
        "{fast_solved} + {fast_infeasible} vs {fallback}"
    );
}

#[test]
fn riener_fatigue_is_slower_than_the_exponential_law_here_and_why() {
    // Paper 3 (§3) reports that Riener's law (eq. 19) "presents a sharp decline in the
    // first 50 s", faster than the exponential law (eq. 18). On this dataset the model
    // shows the opposite, and this test pins down why (docs/coactuation.md, "Fatigue").
    use myostim_core::fatigue::{ExponentialFatigue, RienerFatigue};
    let (d, c) = load();
    let run = |name: &str| {
        solve_fatigue(
            &d,
            &c,
            &opts(Cost::Cf1),
            &FatigueOptions {
                model: FatigueModel::parse(name).unwrap(),
                duration_s: 50.0,
            },
        )
        .unwrap()
    };
    let (e, r) = (run("exponential"), run("riener"));
    let (se, sr) = (e.summary(), r.summary());
    let last = e.cycles - 1;
    // 1. Over the first 50 s the orthosis share grows more under the exponential law at
    //    every joint, and every muscle keeps more capacity under Riener's.
    for k in 0..3 {
        let ge = se.orthosis_share[k][last] - se.orthosis_share[k][0];
        let gr = sr.orthosis_share[k][last] - sr.orthosis_share[k][0];
        assert!(
            ge > gr,
            "joint {k}: share gain exponential {ge} vs Riener {gr}"
        );
    }
    let n = e.t_s.len();
    for j in 0..e.psi.len() {
        assert!(r.psi[j][n - 1] > e.psi[j][n - 1], "muscle {j}");
    }
    // 2. Why: Riener's law is driven by each muscle's own activation, and these are
    //    low. Its initial rate, (1 − ψmin)·a/Tfat, beats the exponential law's
    //    C1·e^(−C2) only above a* = Tfat·C1·e^(−C2)/(1 − ψmin) = 0.556; the most active
    //    muscle (medial gastrocnemius) averages 0.244 over the first cycle.
    let rf = RienerFatigue::<f64>::default();
    let ef = ExponentialFatigue::<f64>::default();
    let a_star = rf.t_fat * ef.c1 * (-ef.c2).exp() / (1.0 - rf.psi_min);
    assert!((a_star - 0.5556).abs() < 1e-4, "{a_star}");
    let fpc = r.frames_per_cycle;
    let first: Vec<f64> = r.activation.iter().map(|a| mean(&a[..fpc])).collect();
    let most = (0..first.len())
        .max_by(|&a, &b| first[a].total_cmp(&first[b]))
        .unwrap();
    assert_eq!(r.muscles[most], "med_gas_r");
    assert!(
        (first[most] - 0.244).abs() < 0.005,
        "most active {}",
        first[most]
    );
    assert!(first[most] < a_star);
    // The threshold is the right one: held at a* ± 5 % for 0.1 s, Riener's law falls
    // faster / slower than the exponential one does over its first 0.1 s.
    let drop_e = ef.psi(0.0) - ef.psi(0.1);
    for (f, faster) in [(1.05, true), (0.95, false)] {
        let drop_r = 1.0 - rf.step(1.0, f * a_star, 0.1);
        assert_eq!(drop_r > drop_e, faster, "a = {}", f * a_star);
    }
    // 3. Level, not rate: ψ_exp starts at e^(−C2) + C3 = 0.941 and is 0.473 at 50 s;
    //    Riener's ψ held at a constant a is below that at 50 s only for a ≥ 0.767. The
    //    medial gastrocnemius ends the 50 s at ψ = 0.80 (0.808 for its mean 0.244 held).
    let psi50 = |a: f64| rf.step(1.0, a, 50.0);
    assert!(psi50(0.77) < ef.psi(50.0) && psi50(0.76) > ef.psi(50.0));
    let end = r.psi[most][n - 1];
    assert!((end - psi50(first[most])).abs() < 0.02, "{end}");
}
