//! Pattern synthesis (paper 1 §2.2, §3.1; docs/models.md M5) on the default knee model:
//! exact derivatives against finite differences, paper 1's findings, bounds and the
//! supervisor, and bad input.
//!
//! The default model's quadriceps holds the knee at about 39° at most (420 µs,
//! docs/knee-model.md), so paper 1's target of 30° is out of its reach; these tests move
//! the knee from rest (90°) to 45° in 5 s, and use 30° and 10° as unreachable targets.

use std::sync::OnceLock;

use myostim_core::knee::KneeParams;
use myostim_host::supervise;
use myostim_host::synthesis::problem::Plant;
use myostim_host::synthesis::{
    synthesize, Status, Strategy, Synthesis, SynthesisOptions, Weights, WEIGHTING1, WEIGHTING2,
};

const TARGET_DEG: f64 = 45.0;

fn options(strategy: Strategy, weights: Weights) -> SynthesisOptions {
    let mut o = SynthesisOptions {
        strategy,
        weights,
        ..Default::default()
    };
    o.task.final_angle_deg = TARGET_DEG;
    o
}

fn run(strategy: Strategy, weights: Weights) -> Synthesis {
    synthesize(
        &KneeParams::default(),
        &options(strategy, weights),
        &mut |_| {},
    )
    .unwrap()
}

fn cached(slot: &'static OnceLock<Synthesis>, s: Strategy, w: Weights) -> &'static Synthesis {
    slot.get_or_init(|| run(s, w))
}

fn tracking() -> &'static Synthesis {
    static S: OnceLock<Synthesis> = OnceLock::new();
    cached(&S, Strategy::Tracking, WEIGHTING1)
}
fn tracking_w2() -> &'static Synthesis {
    static S: OnceLock<Synthesis> = OnceLock::new();
    cached(&S, Strategy::Tracking, WEIGHTING2)
}
fn optimal_trajectory() -> &'static Synthesis {
    static S: OnceLock<Synthesis> = OnceLock::new();
    cached(&S, Strategy::OptimalTrajectory, WEIGHTING1)
}
fn point_to_point() -> &'static Synthesis {
    static S: OnceLock<Synthesis> = OnceLock::new();
    cached(&S, Strategy::PointToPoint, WEIGHTING1)
}
fn quad_tracking() -> &'static Synthesis {
    static S: OnceLock<Synthesis> = OnceLock::new();
    cached(&S, Strategy::QuadTracking, WEIGHTING1)
}

fn plant(hamstrings: bool) -> Plant {
    Plant {
        params: KneeParams::default(),
        n: 20,
        hamstrings,
        duration_us: 5_000_000,
        pw_max_us: [420.0, 420.0],
        amplitude_ma: 40.0,
        frequency_hz: 20.0,
        step_us: 1000,
        grid_steps: 10,
        off: Vec::new(),
        threads: 0,
    }
}

/// The dual-number Jacobian of the angle and velocity on the grid against central
/// differences of the f64 simulation (h = 1e-6 in x, i.e. 4.2·10⁻⁴ µs), at a point
/// where both muscles work: agreement within 1e-4 of the largest entry of each
/// output, entry by entry, over all 501 × 40 entries.
#[test]
fn derivatives_match_finite_differences() {
    let p = plant(true);
    let m = p.m();
    let x: Vec<f64> = (0..m)
        .map(|i| {
            let j = (i % 20) as f64;
            if i < 20 {
                0.3 + 0.4 * (j / 19.0)
            } else {
                0.35 - 0.25 * (j / 19.0)
            }
        })
        .collect();
    let exact = p.outputs_with_jacobian(&x).unwrap();
    let rows = exact.t_s.len();
    assert_eq!(rows, 501);
    let h = 1e-6;
    let mut fd_angle = vec![0.0; rows * m];
    let mut fd_vel = vec![0.0; rows * m];
    for i in 0..m {
        let mut up = x.clone();
        let mut down = x.clone();
        up[i] += h;
        down[i] -= h;
        let a = p.outputs(&up).unwrap();
        let b = p.outputs(&down).unwrap();
        for k in 0..rows {
            fd_angle[k * m + i] = (a.angle_deg[k] - b.angle_deg[k]) / (2.0 * h);
            fd_vel[k * m + i] = (a.velocity_deg_s[k] - b.velocity_deg_s[k]) / (2.0 * h);
        }
    }
    for (name, ex, fd) in [
        ("angle", &exact.d_angle, &fd_angle),
        ("velocity", &exact.d_velocity, &fd_vel),
    ] {
        let scale = ex.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        assert!(scale > 1.0, "{name}: derivatives vanish ({scale})");
        let worst = ex
            .iter()
            .zip(fd.iter())
            .fold(0.0f64, |a, (e, f)| a.max((e - f).abs()));
        assert!(
            worst <= 1e-4 * scale,
            "{name}: worst |exact − FD| = {worst} against scale {scale}"
        );
    }
    // The values of the dual run are the f64 run's, bit for bit, and the grid times
    // are the ones `grid_times` gives without a run.
    let plain = p.outputs(&x).unwrap();
    assert_eq!(plain.angle_deg, exact.angle_deg);
    assert_eq!(p.grid_times(), plain.t_s);
    let odd = Plant {
        duration_us: 1_234_500,
        n: 4,
        ..plant(true)
    };
    assert_eq!(odd.grid_times(), odd.outputs(&[0.3; 8]).unwrap().t_s);
}

/// The segment-wise Jacobian (dual runs resumed at every sample start, chained by the
/// state transitions) against the plain forward-mode one (the whole run in dual
/// numbers), with samples fixed off (some widths 0: no pulses), every hamstrings
/// sample off (an inert muscle, whose state is not seeded), every sample before the
/// last four off (leading segments without derivatives), and for the quadriceps
/// alone: equal
/// within 1e-9 of the largest entry (only the order of the sums differs).
#[test]
fn segment_jacobian_equals_the_forward_one() {
    for (hamstrings, off) in [
        (true, vec![]),
        (true, vec![0, 3, 4, 21, 22, 39]),
        (true, (20..40).chain([1, 2]).collect()),
        // Strategy 3's polished pattern: the hamstrings and the first 16 quadriceps
        // samples off (leading segments in which nothing acts, not run in dual numbers).
        (true, (0..16).chain(20..40).collect()),
        (false, vec![2]),
    ] {
        let mut p = plant(hamstrings);
        let m = p.m();
        p.off = (0..m).map(|i| off.contains(&i)).collect();
        let x: Vec<f64> = (0..m)
            .map(|i| 0.2 + 0.6 * ((i * 7 % 20) as f64 / 19.0))
            .collect();
        let seg = p.outputs_with_jacobian(&x).unwrap();
        let fwd = p.outputs_with_jacobian_forward(&x).unwrap();
        assert_eq!(seg.angle_deg, fwd.angle_deg);
        assert_eq!(seg.velocity_deg_s, fwd.velocity_deg_s);
        for (name, a, b) in [
            ("angle", &seg.d_angle, &fwd.d_angle),
            ("velocity", &seg.d_velocity, &fwd.d_velocity),
        ] {
            assert_eq!(a.len(), b.len());
            let scale = b.iter().fold(0.0f64, |s, v| s.max(v.abs()));
            let worst = a
                .iter()
                .zip(b)
                .fold(0.0f64, |s, (u, v)| s.max((u - v).abs()));
            assert!(scale > 1.0, "{name}: {scale}");
            assert!(
                worst <= 1e-9 * scale,
                "{name} (hamstrings {hamstrings}, off {off:?}): worst {worst}, scale {scale}"
            );
        }
    }
}

/// `KneeSimulator::resume` from the state a run reached at a step boundary continues
/// that run bit for bit (the segment Jacobian relies on it), at boundaries on, just
/// after and between pulses of a 20 Hz pattern of both muscles.
#[test]
fn a_resumed_simulation_continues_the_run_exactly() {
    use myostim_core::knee::{KneeSimulator, MuscleInputs, SimConfig};
    use myostim_core::pattern::{Channel, Pattern, Sample};
    use myostim_core::units::{Current, Frequency, Micros, PulseWidth};
    let params = KneeParams::<f64>::default();
    let sample = |start: u64, pw: f64| Sample {
        start: Micros(start),
        pulse_width: PulseWidth::new(pw).unwrap(),
        amplitude: Current::new(40.0).unwrap(),
        frequency: Frequency::new(20.0).unwrap(),
    };
    let q = [sample(0, 300.0), sample(400_000, 150.0)];
    let h = [
        sample(0, 80.0),
        sample(250_000, 0.0),
        sample(600_000, 200.0),
    ];
    let ch = [Channel::new(&q), Channel::new(&h)];
    let pattern = Pattern {
        channels: &ch,
        end: Micros(1_000_000),
    };
    let inputs = MuscleInputs {
        quadriceps: Some(0),
        hamstrings: Some(1),
    };
    let config = SimConfig::default();
    let mut full = KneeSimulator::new(&params, &pattern, inputs, &config).unwrap();
    let mut states = vec![*full.state()];
    while full.step().unwrap() {
        states.push(*full.state());
    }
    for at_ms in [1usize, 50, 250, 262, 400, 401, 630, 999] {
        let mut r = KneeSimulator::resume(
            &params,
            &pattern,
            inputs,
            &config,
            Micros(at_ms as u64 * 1000),
            states[at_ms],
        )
        .unwrap();
        let mut k = at_ms;
        while r.step().unwrap() {
            k += 1;
            assert_eq!(
                *r.state(),
                states[k],
                "resumed at {at_ms} ms, step to {k} ms"
            );
        }
        assert_eq!(k, 1000);
    }
}

/// Every pattern respects 0 ≤ PW ≤ PWmax, passes the limits and the supervisor with
/// no pulse refused.
#[test]
fn every_pattern_respects_the_bounds_and_passes_the_supervisor() {
    let limits = myostim_core::safety::Limits::default();
    for s in [
        tracking(),
        tracking_w2(),
        optimal_trajectory(),
        point_to_point(),
        quad_tracking(),
    ] {
        let name = s.strategy.name();
        assert_eq!(s.status, Status::Converged, "{name}");
        for (c, widths) in s.pulse_widths_us.iter().enumerate() {
            for &w in widths {
                assert!((0.0..=s.pw_max_us[c]).contains(&w), "{name}: width {w}");
            }
        }
        assert!(s.pw_max_us.iter().all(|&p| p <= 420.0));
        supervise::validate(&s.pattern, &limits).unwrap();
        let sup = supervise::supervise(&s.pattern, &limits, 1000).unwrap();
        assert_eq!(s.supervisor.refusals, 0, "{name}: {:?}", s.supervisor);
        assert!(!sup.pulses.is_empty(), "{name}");
    }
}

/// Tracking follows its reference: NRMSD under 2 % (paper 1 Fig. 3g, "good agreement").
#[test]
fn tracking_strategies_follow_their_references() {
    for s in [tracking(), optimal_trajectory(), quad_tracking()] {
        let nrmsd = s.criteria.nrmsd_percent.unwrap();
        assert!(nrmsd < 2.0, "{}: NRMSD {nrmsd} %", s.strategy.name());
    }
}

/// Strategy 3 reaches 45° at rest within its tolerances (0.5°, 2 °/s), moves one way
/// only and within the speed bound.
#[test]
fn point_to_point_meets_its_end_conditions() {
    let s = point_to_point();
    let c = &s.criteria;
    assert_eq!(s.end_conditions_met, Some(true), "{c:?}");
    assert!((c.final_angle_deg - TARGET_DEG).abs() <= 0.5, "{c:?}");
    assert!(c.final_velocity_deg_s.abs() <= 2.0, "{c:?}");
    assert!(c.max_speed_deg_s <= 150.0 + 2.0, "{c:?}");
    for w in s.trajectory.knee_velocity_deg_s.iter() {
        assert!(*w <= 2.0, "moves back (flexes) at {w} °/s");
    }
}

/// Paper 1 Fig. 5: strategy 3 spends far less muscular effort (E_mus) than tracking,
/// at a comparable joint-level energy (E_art within a factor 1.5), and no more
/// co-contraction.
#[test]
fn point_to_point_has_the_lowest_effort_at_comparable_joint_energy() {
    let p = &point_to_point().criteria;
    for s in [tracking(), optimal_trajectory()] {
        let t = &s.criteria;
        let name = s.strategy.name();
        assert!(
            p.e_mus < 0.5 * t.e_mus,
            "{name}: E_mus {} vs {}",
            p.e_mus,
            t.e_mus
        );
        let ratio = p.e_art_w / t.e_art_w;
        assert!(
            (1.0 / 1.5..=1.5).contains(&ratio),
            "{name}: E_art ratio {ratio}"
        );
        assert!(p.mean_r_co <= t.mean_r_co + 1e-12, "{name}");
    }
}

/// Paper 1 Fig. 4: weighting2 (w_q = w_h = 10) raises the tracking error and does not
/// raise co-contraction or effort.
#[test]
fn weighting2_trades_tracking_error_for_effort() {
    let (w1, w2) = (&tracking().criteria, &tracking_w2().criteria);
    assert!(
        w2.rms_error_deg.unwrap() > 1.2 * w1.rms_error_deg.unwrap(),
        "{w1:?} {w2:?}"
    );
    assert!(w2.e_mus <= w1.e_mus, "{w1:?} {w2:?}");
    assert!(w2.mean_r_co <= w1.mean_r_co + 1e-12);
}

/// The energy-optimal reference of strategy 2 has no more F_traj than the quintic.
#[test]
fn strategy_2_reference_lowers_f_traj() {
    let e = optimal_trajectory().energy_optimal.as_ref().unwrap();
    assert!(e.f_traj_j <= e.f_traj_quintic_j, "{e:?}");
}

/// Mean R_co over `[from, to)` s of a synthesis's 1 ms trajectory.
fn mean_r_co(s: &Synthesis, from: f64, to: f64) -> f64 {
    use myostim_host::synthesis::criteria;
    let r = criteria::r_co_series(&s.trajectory);
    let v: Vec<f64> = s
        .trajectory
        .t_s
        .iter()
        .zip(&r)
        .filter(|(t, _)| **t >= from && **t < to)
        .map(|(_, r)| *r)
        .collect();
    v.iter().sum::<f64>() / v.len() as f64
}

/// Paper 1 Fig. 3d and 5a (docs/synthesis.md, "Co-contraction"): tracking the quintic
/// co-contracts, the two torques close at first and the quadriceps' then bigger. The
/// quintic needs less than 0.2 N·m for its first 0.56 s, less than the quadriceps' floor
/// (α(1 µs) = 0.025 already: about 0.2 N·m near 90°); the hamstrings balance the excess.
/// Measured: R_co 0.82 over 0–0.5 s, 0.02 over 3–5 s, mean 0.159; hamstrings 36 µs in
/// the first sample; cost 1.29225 against 1.31600 with the floor samples off.
#[test]
fn tracking_co_contracts_where_the_quadriceps_floor_exceeds_the_need() {
    let t = tracking();
    let early = mean_r_co(t, 0.0, 0.5);
    let late = mean_r_co(t, 3.0, 5.0);
    assert!(early > 0.6, "R_co over the first 0.5 s {early}");
    assert!(late < 0.1 && late < 0.2 * early, "R_co over 3-5 s {late}");
    assert!(t.criteria.mean_r_co > 0.1, "{:?}", t.criteria);
    assert!(
        t.pulse_widths_us[1][0] >= 10.0,
        "{:?}",
        t.pulse_widths_us[1]
    );
    // The polished candidate (floor samples off, hamstrings off) costs more.
    let p = t.polish.expect("tracking has widths on the floor");
    assert!(!p.kept_polished, "{p:?}");
    assert!(p.polished.0 > 1.01 * p.first.0, "{p:?}");
    assert!(p.samples_off >= 20, "{p:?}");
}

/// Paper 1 Fig. 4: weighting2 lowers the co-contraction (to none here: the effort
/// weighted 10× makes the floor pulses dearer than the error they remove).
#[test]
fn weighting2_lowers_co_contraction() {
    let (w1, w2) = (tracking(), tracking_w2());
    assert!(
        w2.criteria.mean_r_co < 0.5 * w1.criteria.mean_r_co,
        "{} against {}",
        w2.criteria.mean_r_co,
        w1.criteria.mean_r_co
    );
}

/// Not paper 1's finding (it reports strategy 2's torques close over the first
/// 0.5 s): strategy 2's energy-optimal reference leaves 90° sooner than the quintic
/// (it needs 0.2 N·m from 0.385 s, the quintic from 0.56 s), so its optimum turns the
/// quadriceps' first sample off instead and leaves the hamstrings off; the
/// co-contracting candidate costs more (measured 1.15282 against 1.12942). Strategy 3
/// has no reference to follow near 90° and leaves them off too.
#[test]
fn strategy_2_and_3_leave_the_hamstrings_off() {
    for s in [optimal_trajectory(), point_to_point()] {
        let name = s.strategy.name();
        assert!(
            s.pulse_widths_us[1].iter().all(|&w| w == 0.0),
            "{name}: {:?}",
            s.pulse_widths_us[1]
        );
        assert_eq!(s.criteria.max_r_co, 0.0, "{name}");
        let p = s.polish.expect("widths on the floor");
        assert!(p.kept_polished && p.polished.0 < p.first.0, "{name}: {p:?}");
    }
}

/// Moving 90° → 45° in 1 s (n = 20) must brake harder than gravity does, yet strategy 3
/// leaves the hamstrings off: the solver (exact Jacobians, quasi-Newton curvature)
/// reaches a lower effort without them (cost 0.236069) than the co-contracting pattern
/// (mean R_co 0.15, cost 0.242433) that an earlier secant-update solver stopped at,
/// a local minimum. Tracking the quintic in 1 s leaves them off too: its torque need
/// exceeds the quadriceps' floor almost at once.
#[test]
fn a_fast_movement_leaves_the_hamstrings_off() {
    let run = |s: Strategy| {
        let mut o = options(s, WEIGHTING1);
        o.duration_s = 1.0;
        synthesize(&KneeParams::default(), &o, &mut |_| {}).unwrap()
    };
    let (p2p, track) = (run(Strategy::PointToPoint), run(Strategy::Tracking));
    assert_eq!(p2p.status, Status::Converged);
    assert_eq!(p2p.end_conditions_met, Some(true));
    assert_eq!(track.status, Status::Converged);
    assert!(
        p2p.pulse_widths_us[1].iter().all(|&w| w == 0.0),
        "{:?}",
        p2p.pulse_widths_us
    );
    assert_eq!(p2p.criteria.max_r_co, 0.0, "{:?}", p2p.criteria);
    assert_eq!(track.criteria.max_r_co, 0.0, "{:?}", track.criteria);
    assert!(p2p.cost < 0.2365, "{}", p2p.cost);
}

/// An unreachable target ends as a status, not an error or a hang.
#[test]
fn unreachable_target_is_a_status() {
    let mut o = options(Strategy::PointToPoint, WEIGHTING1);
    o.task.final_angle_deg = 10.0;
    let t0 = std::time::Instant::now();
    let s = synthesize(&KneeParams::default(), &o, &mut |_| {}).unwrap();
    assert_ne!(s.status, Status::Converged, "{:?}", s.criteria);
    assert!(s.violation > 1.0);
    assert_eq!(s.end_conditions_met, Some(false));
    assert!(t0.elapsed().as_secs() < 120);
}

/// Bad input is an error naming the setting.
#[test]
fn bad_input_is_a_clear_error() {
    let p = KneeParams::default();
    let err = |f: &dyn Fn(&mut SynthesisOptions)| {
        let mut o = options(Strategy::PointToPoint, WEIGHTING1);
        f(&mut o);
        synthesize(&p, &o, &mut |_| {}).unwrap_err().to_string()
    };
    let e = err(&|o| o.duration_s = 0.0);
    assert!(e.contains("duration_s = 0"), "{e}");
    let e = err(&|o| {
        o.task.min_angle_deg = Some(80.0);
        o.task.max_angle_deg = Some(60.0);
    });
    assert!(e.contains("contradictory constraints"), "{e}");
    let e = err(&|o| o.task.final_velocity_deg_s = 10.0);
    assert!(
        e.contains("contradictory constraints") && e.contains("direction"),
        "{e}"
    );
    let e = err(&|o| o.task.final_angle_deg = 90.0);
    assert!(e.contains("no movement"), "{e}");
    let e = err(&|o| o.n_samples = 0);
    assert!(e.contains("n_samples = 0"), "{e}");
    let e = err(&|o| o.n_samples = 200);
    assert!(e.contains("shorter than one pulse period"), "{e}");
    let e = err(&|o| o.pw_max_us = Some(500.0));
    assert!(e.contains("pw_max_us = 500"), "{e}");
    let e = err(&|o| o.weights.w_q = -1.0);
    assert!(e.contains("w_q = -1"), "{e}");
    assert!(Weights::parse("1,2").is_err());
    assert_eq!(Weights::parse("1, 10, 10").unwrap(), WEIGHTING2);
    assert!(Strategy::parse("zigzag")
        .unwrap_err()
        .to_string()
        .contains("tracking"));
}
