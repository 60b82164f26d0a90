//! The muscle models of the core against references (docs/models.md M2–M4): Thelen 2003
//! against OpenSim 4.6 (`tests/golden/opensim/`, made by `tools/opensim_reference.py`),
//! the Ding family's published behaviour, fatigue time constants, inversion round
//! trips; f32 and f64.

use myostim_core::activation::{ActivationState, FrequencyResponse, Hammerstein};
use myostim_core::ding::{DingModel, DingParams, DingPulse, DingSimulator};
use myostim_core::fatigue::{ExponentialFatigue, RienerFatigue};
use myostim_core::hill::{Drive, HillInput, Tendon, ThelenParams, ThelenSimulator};
use myostim_core::inversion::{
    excitation_from_activation, stimulus_from_excitation, InversionOptions, Modulation, Reach,
};
use myostim_core::units::{Current, PulseWidth};
use myostim_core::Real;
use std::path::PathBuf;

// ------------------------------------------------------------------------------------
// OpenSim references

struct Case {
    name: String,
    kind: String,
    params: [f64; 4],
    rows: Vec<Vec<f64>>,
}

fn golden_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("golden/opensim")
}

fn load(name: &str) -> Case {
    let path = golden_dir().join(format!("{name}.csv"));
    let text = std::fs::read_to_string(&path).expect("reference file");
    let mut kind = String::new();
    let mut params = [f64::NAN; 4];
    let mut rows = Vec::new();
    let mut header_seen = false;
    for line in text.lines() {
        if let Some(c) = line.strip_prefix("# ") {
            if let Some((k, v)) = c.split_once('=') {
                match k {
                    "kind" => kind = v.to_string(),
                    "max_isometric_force_N" => params[0] = v.parse().unwrap(),
                    "optimal_fiber_length_m" => params[1] = v.parse().unwrap(),
                    "tendon_slack_length_m" => params[2] = v.parse().unwrap(),
                    "pennation_angle_rad" => params[3] = v.parse().unwrap(),
                    _ => {}
                }
            }
        } else if !header_seen {
            header_seen = true;
            // The column indices below rely on this order.
            let input = if kind == "compliant_excitation" {
                "excitation"
            } else {
                "activation"
            };
            let want = format!(
                "t_s,{input},mtu_length_m,mtu_velocity_m_s,opensim_activation,fiber_length_m,\
                 fiber_velocity_m_s,pennation_angle_rad,tendon_force_N,active_fiber_force_N,\
                 passive_fiber_force_N"
            );
            assert_eq!(line, want, "{name}: header");
        } else {
            rows.push(line.split(',').map(|x| x.parse().unwrap()).collect());
        }
    }
    assert!(params.iter().all(|p| p.is_finite()), "{name}: parameters");
    Case {
        name: name.into(),
        kind,
        params,
        rows,
    }
}

const CASES: [&str; 6] = [
    "compliant_isometric_excitation_steps",
    "compliant_sine_length_pennated",
    "compliant_fast_stretch",
    "compliant_imposed_activation",
    "rigid_sine",
    "rigid_fast",
];

/// Columns of the reference files.
const T: usize = 0;
const INPUT: usize = 1;
const LMT: usize = 2;
const VMT: usize = 3;
const ACT: usize = 4;
const LCE: usize = 5;
const TENDON_FORCE: usize = 8;
const ACTIVE: usize = 9;
const PASSIVE: usize = 10;

/// Largest relative errors in (tendon force, fibre length, active, passive) over a case;
/// forces relative to max(|reference|, 1e-3·F0).
fn compare<R: Real>(case: &Case) -> [f64; 4] {
    let [f0, lopt, lts, phi] = case.params;
    let p = ThelenParams::<R>::new(
        R::from_f64(f0),
        R::from_f64(lopt),
        R::from_f64(lts),
        R::from_f64(phi),
    );
    let (tendon, drive) = match case.kind.as_str() {
        "compliant_excitation" => (Tendon::Compliant, Drive::Excitation),
        "compliant_activation" => (Tendon::Compliant, Drive::Activation),
        "rigid" => (Tendon::Rigid, Drive::Activation),
        k => panic!("kind {k}"),
    };
    let input = |r: &[f64]| HillInput {
        t: R::from_f64(r[T]),
        drive: R::from_f64(r[INPUT]),
        mtu_length: R::from_f64(r[LMT]),
        mtu_velocity: R::from_f64(r[VMT]),
    };
    let first = &case.rows[0];
    // Start from OpenSim's equilibrium fibre length so that only the dynamics are
    // compared (the equilibrium itself is checked separately).
    let l0 = (tendon == Tendon::Compliant).then(|| R::from_f64(first[LCE]));
    let mut sim = ThelenSimulator::new(&p, tendon, drive, input(first), l0).unwrap();
    if drive == Drive::Excitation {
        assert!((first[ACT] - first[INPUT]).abs() < 1e-12);
    }
    let mut worst = [0.0f64; 4];
    let floor = 1e-3 * f0;
    let mut check = |o: &myostim_core::hill::HillOutput<R>, r: &[f64]| {
        let rel = |got: R, want: f64, scale: f64| (got.to_f64() - want).abs() / scale;
        let e = [
            rel(
                o.tendon_force,
                r[TENDON_FORCE],
                r[TENDON_FORCE].abs().max(floor),
            ),
            rel(o.fiber_length, r[LCE], r[LCE]),
            rel(o.active_fiber_force, r[ACTIVE], r[ACTIVE].abs().max(floor)),
            rel(
                o.passive_fiber_force,
                r[PASSIVE],
                r[PASSIVE].abs().max(floor),
            ),
        ];
        for (w, x) in worst.iter_mut().zip(e) {
            *w = w.max(x);
        }
    };
    check(&sim.output(), first);
    for r in &case.rows[1..] {
        let o = sim.advance(input(r)).unwrap();
        assert!(o.tendon_force.is_finite());
        check(&o, r);
    }
    worst
}

#[test]
fn thelen_matches_opensim_f64() {
    for name in CASES {
        let case = load(name);
        let w = compare::<f64>(&case);
        println!(
            "{} ({}, {} rows): max rel err tendon force {:.2e}, fibre length {:.2e}, active {:.2e}, passive {:.2e}",
            case.name,
            case.kind,
            case.rows.len(),
            w[0],
            w[1],
            w[2],
            w[3]
        );
        assert!(w[0] < 1e-3, "{name}: tendon force {:.3e}", w[0]);
        assert!(w[1] < 1e-3, "{name}: fibre length {:.3e}", w[1]);
        assert!(w[2] < 1e-3 && w[3] < 1e-3, "{name}: fibre forces {w:?}");
    }
}

#[test]
fn thelen_matches_opensim_f32() {
    // f32 carries ~1e-7 relative per operation; the stiff compliant cases accumulate it
    // over thousands of steps. The bound here is 1e-2 (what f32 on the MCU is for).
    for name in CASES {
        let case = load(name);
        let w = compare::<f32>(&case);
        println!("{name} f32: max rel err tendon force {:.2e}", w[0]);
        assert!(w[0] < 1e-2, "{name}: tendon force {:.3e}", w[0]);
    }
}

#[test]
fn thelen_equilibrium_matches_opensim() {
    // OpenSim's equilibrateMuscles at t = 0 (activation = first excitation).
    for name in CASES {
        let case = load(name);
        if case.kind != "compliant_excitation" {
            continue;
        }
        let [f0, lopt, lts, phi] = case.params;
        let p = ThelenParams::new(f0, lopt, lts, phi);
        let r = &case.rows[0];
        let l = p.equilibrium_fiber_length(r[INPUT], r[LMT], r[VMT]);
        let rel = (l - r[LCE]).abs() / r[LCE];
        println!("{name}: equilibrium fibre length rel err {rel:.2e}");
        assert!(rel < 1e-3, "{name}: {l} vs {}", r[LCE]);
    }
}

#[test]
fn thelen_no_nan_over_its_input_range() {
    // Activation 0..1, lengths from very short (fibre at its minimum) to long, fast
    // velocities: every output finite, both tendons, both float types.
    fn run<R: Real>() {
        let p = ThelenParams::<R>::new(
            R::from_f64(1000.0),
            R::from_f64(0.1),
            R::from_f64(0.2),
            R::from_f64(0.3),
        );
        for tendon in [Tendon::Compliant, Tendon::Rigid] {
            for (i, lmt) in [0.12, 0.25, 0.4].into_iter().enumerate() {
                for a in [0.0, 1.0] {
                    let first = HillInput {
                        t: R::zero(),
                        drive: R::from_f64(a),
                        mtu_length: R::from_f64(lmt),
                        mtu_velocity: R::zero(),
                    };
                    let mut s =
                        ThelenSimulator::new(&p, tendon, Drive::Excitation, first, None).unwrap();
                    for k in 1..=50 {
                        let t = k as f64 * 2e-3;
                        let w = 2.0 * std::f64::consts::PI * (1.0 + i as f64);
                        let o = s
                            .advance(HillInput {
                                t: R::from_f64(t),
                                drive: R::from_f64(((k * 7) % 11) as f64 / 10.0),
                                mtu_length: R::from_f64(lmt + 0.05 * (w * t).sin()),
                                mtu_velocity: R::from_f64(0.05 * w * (w * t).cos()),
                            })
                            .unwrap();
                        for x in [
                            o.tendon_force,
                            o.fiber_length,
                            o.fiber_velocity,
                            o.active_fiber_force,
                            o.passive_fiber_force,
                            o.pennation_angle,
                        ] {
                            assert!(x.is_finite(), "{tendon:?} lmt {lmt} a {a} t {t}: {o:?}");
                        }
                    }
                }
            }
        }
    }
    run::<f64>();
    run::<f32>();
}

// ------------------------------------------------------------------------------------
// Ding family

fn train_with_state<R: Real>(
    params: &DingParams<R>,
    times: &[f64],
    pw_us: f64,
    ma: f64,
    until: f64,
    dt: f64,
) -> (Vec<f64>, myostim_core::ding::DingState<f64>) {
    let mut s = DingSimulator::new(params).unwrap();
    let mut out = Vec::new();
    let mut next = times.iter().peekable();
    let n = (until / dt).round() as usize;
    for k in 0..=n {
        let t = k as f64 * dt;
        while let Some(&&tp) = next.peek() {
            if tp <= t {
                s.pulse(DingPulse {
                    t: R::from_f64(tp),
                    pulse_width: PulseWidth::new(R::from_f64(pw_us)).unwrap(),
                    intensity: Current::new(R::from_f64(ma)).unwrap(),
                })
                .unwrap();
                next.next();
            } else {
                break;
            }
        }
        s.advance_to(R::from_f64(t)).unwrap();
        out.push(s.force().to_f64());
    }
    let st = s.state();
    let c = |x: R| x.to_f64();
    let state = myostim_core::ding::DingState {
        drive: c(st.drive),
        cn: c(st.cn),
        force: c(st.force),
        a: c(st.a),
        tau1: c(st.tau1),
        km: c(st.km),
    };
    (out, state)
}

fn train<R: Real>(
    params: &DingParams<R>,
    times: &[f64],
    pw_us: f64,
    ma: f64,
    until: f64,
    dt: f64,
) -> Vec<f64> {
    train_with_state(params, times, pw_us, ma, until, dt).0
}

fn pulses(freq: f64, n: usize) -> Vec<f64> {
    (0..n).map(|i| i as f64 / freq).collect()
}

fn ding_behaviour<R: Real>() {
    let d = DingParams::<R>::ding2003();
    // One pulse: a twitch that rises and relaxes back.
    let twitch = train(&d, &[0.0], 300.0, 80.0, 0.5, 1e-3);
    let peak = twitch.iter().cloned().fold(0.0, f64::max);
    assert!(peak > 10.0, "twitch peak {peak} N");
    assert!(*twitch.last().unwrap() < 0.05 * peak);
    // Summation and build-up: at 33 Hz the force rises pulse after pulse well above the
    // twitch, and the force just before each pulse grows.
    let times = pulses(33.0, 33);
    let tet = train(&d, &times, 300.0, 80.0, 1.0, 1e-3);
    let tpeak = tet.iter().cloned().fold(0.0, f64::max);
    assert!(tpeak > 2.0 * peak, "tetanus {tpeak} vs twitch {peak}");
    let before: Vec<f64> = times[1..10]
        .iter()
        .map(|t| tet[((t * 1000.0).round() as usize) - 1])
        .collect();
    assert!(before.windows(2).all(|w| w[1] > w[0]), "{before:?}");
    // Higher frequency, more force (summation), over the same 1 s.
    let f10 = train(&d, &pulses(10.0, 10), 300.0, 80.0, 1.0, 1e-3);
    let f20 = train(&d, &pulses(20.0, 20), 300.0, 80.0, 1.0, 1e-3);
    let max = |v: &[f64]| v.iter().cloned().fold(0.0, f64::max);
    assert!(max(&f10) < max(&f20) && max(&f20) < tpeak);

    // Ding 2007: a wider pulse gives more force; at PD0 nothing.
    let d7 = DingParams::<R>::ding2007();
    let w = |pw| max(&train(&d7, &pulses(33.0, 33), pw, 80.0, 1.0, 1e-3));
    let (w150, w250, w400) = (w(150.0), w(250.0), w(400.0));
    assert!(w150 < w250 && w250 < w400, "{w150} {w250} {w400}");
    assert!(w(131.0) == 0.0);

    // Hmed 2018: a stronger pulse gives more force; below ~17 mA nothing.
    let h = DingParams::<R>::hmed2018();
    let i = |ma| max(&train(&h, &pulses(33.0, 33), 300.0, ma, 1.0, 1e-3));
    let (i30, i60, i100) = (i(30.0), i(60.0), i(100.0));
    assert!(i30 < i60 && i60 < i100, "{i30} {i60} {i100}");
    assert!(i(15.0) == 0.0);
}

#[test]
fn ding_calcium_summation_is_the_closed_form() {
    // Two pulses 10 ms apart: CN(t) = Σ Rᵢ·((t − tᵢ)/τc)·e^{−(t − tᵢ)/τc}, R₁ = 1,
    // R₂ = 1 + (R0 − 1)·e^{−0.01/τc}, R0 = Km + 1.04 (Ding 2003 eq. 1, λ = 1).
    fn check<R: Real>(tol: f64) {
        let p = DingParams::<R>::ding2003();
        let mut s = DingSimulator::new(&p).unwrap();
        for t in [0.0, 0.01] {
            s.pulse(DingPulse {
                t: R::from_f64(t),
                pulse_width: PulseWidth::new(R::from_f64(300.0)).unwrap(),
                intensity: Current::new(R::from_f64(80.0)).unwrap(),
            })
            .unwrap();
        }
        s.advance_to(R::from_f64(0.025)).unwrap();
        let tc = 0.02;
        let r2 = 1.0 + (0.103 + 1.04 - 1.0) * (-0.01f64 / tc).exp();
        let term = |dt: f64| dt / tc * (-dt / tc).exp();
        let want = term(0.025) + r2 * term(0.015);
        let got = s.state().cn.to_f64();
        assert!((got - want).abs() < tol, "{got} vs {want}");
    }
    check::<f64>(1e-12);
    check::<f32>(1e-5);
}

#[test]
fn ding_published_behaviour_f64() {
    ding_behaviour::<f64>();
}

#[test]
fn ding_published_behaviour_f32() {
    ding_behaviour::<f32>();
}

#[test]
fn ding_fatigue_lowers_force_over_a_long_train() {
    // 33 Hz trains of 1 s every 2 s for 120 s (a common fatigue protocol), 300 µs, 80 mA.
    // Ding 2003 and Hmed 2018: the peak of the last train is clearly below the first.
    // Ding 2007 with the same (cocofest) fatigue constants: A falls but τ1 grows, and with
    // its τ2 of 1 ms the slower relaxation more than compensates: the peak rises. That is
    // what these constants give (reported in docs/muscle-models.md), so it is asserted
    // on the states and the per-pulse force gain is not.
    for fatigue in [false, true] {
        for model in [
            DingModel::Ding2003,
            DingModel::Ding2007,
            DingModel::Hmed2018,
        ] {
            let p = DingParams::<f64>::of(model).with_fatigue(fatigue);
            let mut times = Vec::new();
            for train in 0..60 {
                for k in 0..33 {
                    times.push(train as f64 * 2.0 + k as f64 / 33.0);
                }
            }
            let (f, s) = train_with_state(&p, &times, 300.0, 80.0, 120.0, 5e-3);
            let peak = |from: f64, to: f64| {
                f[(from / 5e-3) as usize..(to / 5e-3) as usize]
                    .iter()
                    .cloned()
                    .fold(0.0, f64::max)
            };
            let (first, last) = (peak(0.0, 1.5), peak(118.0, 119.5));
            println!(
                "{model:?} fatigue {fatigue}: first train {first:.1} N, last {last:.1} N; \
                 A {:.0} N/s, tau1 {:.4} s, Km {:.4}",
                s.a, s.tau1, s.km
            );
            if !fatigue {
                assert!(
                    (last - first).abs() < 1e-6 * first,
                    "{model:?}: {first} → {last}"
                );
            } else if model == DingModel::Ding2007 {
                assert!(s.a < 0.8 * p.a_rest && s.tau1 > p.tau1_rest && s.km > p.km_rest);
            } else {
                assert!(last < 0.8 * first, "{model:?}: {first} → {last}");
                assert!(s.a < 0.8 * p.a_rest);
            }
        }
    }
}

#[test]
fn ding_step_convergence() {
    // Halving the integration step changes the force by less than 1e-7 relative.
    let p = DingParams::<f64>::ding2003().with_fatigue(true);
    let run = |h: f64| {
        let mut s = DingSimulator::new(&p).unwrap();
        s.set_step(h).unwrap();
        let mut out = Vec::new();
        for (k, t) in pulses(40.0, 40).into_iter().enumerate() {
            s.pulse(DingPulse {
                t,
                pulse_width: PulseWidth::new(300.0).unwrap(),
                intensity: Current::new(80.0).unwrap(),
            })
            .unwrap();
            s.advance_to(t + 0.0125).unwrap();
            if k > 2 {
                out.push(s.force());
            }
        }
        out
    };
    let (a, b) = (run(2.5e-4), run(1.25e-4));
    let worst = a
        .iter()
        .zip(&b)
        .map(|(x, y)| (x - y).abs() / y.abs())
        .fold(0.0, f64::max);
    println!("Ding 2003 step halving: max rel change {worst:.2e}");
    assert!(worst < 1e-7, "{worst}");
}

// ------------------------------------------------------------------------------------
// Fatigue

fn fatigue_time_constants<R: Real>(tol: f64) {
    let m = RienerFatigue::<R>::default();
    // Full activation: ψ − ψmin decays with time constant Tfat.
    let psi = m.step(R::one(), R::one(), R::from_f64(30.0)).to_f64();
    let want = 0.2 + 0.8 * (-1.0f64).exp();
    assert!((psi - want).abs() < tol, "{psi} vs {want}");
    // Long sustained activation: down to ψmin.
    let mut p = R::one();
    for _ in 0..600 {
        p = m.step(p, R::one(), R::one());
    }
    assert!((p.to_f64() - 0.2).abs() < tol.max(1e-6));
    // Rest: 1 − ψ decays with time constant Trec.
    let back = m
        .step(R::from_f64(0.2), R::zero(), R::from_f64(50.0))
        .to_f64();
    let want = 1.0 - 0.8 * (-1.0f64).exp();
    assert!((back - want).abs() < tol, "{back} vs {want}");
    // Monotone fall under activation, rise at rest.
    let a = m.step(R::from_f64(0.9), R::from_f64(0.7), R::from_f64(1.0));
    assert!(a < R::from_f64(0.9));
    let b = m.step(R::from_f64(0.5), R::zero(), R::from_f64(1.0));
    assert!(b > R::from_f64(0.5));
}

#[test]
fn riener_fatigue_time_constants() {
    fatigue_time_constants::<f64>(1e-12);
    fatigue_time_constants::<f32>(1e-6);
}

#[test]
fn exponential_fatigue_is_paper_3() {
    let m = ExponentialFatigue::<f64>::default();
    assert_eq!((m.c1, m.c2, m.c3), (0.02, 0.3, 0.2));
    // ψ(t) = exp(−0.02 t − 0.3) + 0.2 at the paper's 180 s of gait.
    for t in [0.0, 10.0, 60.0, 180.0] {
        let want = (-0.02 * t - 0.3f64).exp() + 0.2;
        assert!((m.psi(t) - want).abs() < 1e-15);
    }
    assert!((m.psi(180.0) - 0.22024).abs() < 1e-5);
    let m32 = ExponentialFatigue::<f32>::default();
    assert!((m32.psi(180.0) - 0.22024).abs() < 1e-5);
}

// ------------------------------------------------------------------------------------
// Inversion

fn round_trip<R: Real>(tol_ma: f64) {
    let m = Hammerstein::<R>::default();
    let h = 1e-3;
    let f = 25.0;
    // A slow amplitude profile away from threshold (20 mA) and saturation (60 mA).
    let n = 3000;
    let u: Vec<f64> = (0..n)
        .map(|i| 40.0 + 12.0 * (2.0 * std::f64::consts::PI * 0.5 * i as f64 * h).sin())
        .collect();
    // The excitation is held over each step: sample i of the activation responds to
    // u[0..i]. Start from the steady state of u[0] so there is no start-up transient.
    let mut s = ActivationState::<R> {
        a: m.excitation(R::from_f64(u[0]), R::from_f64(f)),
        a_dot: R::zero(),
    };
    let mut a = vec![s.a];
    for ui in &u[..n - 1] {
        s = m.dynamics.step(
            &s,
            m.excitation(R::from_f64(*ui), R::from_f64(f)),
            R::from_f64(h),
        );
        a.push(s.a);
    }
    let mut e = vec![R::zero(); n];
    excitation_from_activation(
        &m.dynamics,
        R::from_f64(h),
        &a,
        InversionOptions::default(),
        &mut e,
    )
    .unwrap();
    let mut stim = vec![R::zero(); n];
    let mut reach = vec![Reach::Reached; n];
    let sum = stimulus_from_excitation(
        &m,
        Modulation::Intensity {
            frequency_hz: R::from_f64(f),
        },
        &e,
        &mut stim,
        &mut reach,
    )
    .unwrap();
    assert_eq!(sum.reached, n, "{sum:?}");
    // Sample i's derivatives are centred on it while the held input u[i−1] acted over
    // the interval before: compare with the input at the half-sample, (u[i−1]+u[i])/2.
    let mut worst = 0.0f64;
    for i in 2..n - 2 {
        let want = 0.5 * (u[i - 1] + u[i]);
        worst = worst.max((stim[i].to_f64() - want).abs());
    }
    println!("round trip amplitude: max error {worst:.2e} mA");
    assert!(worst < tol_ma, "{worst}");
}

#[test]
fn inversion_round_trip_amplitude() {
    round_trip::<f64>(0.1);
    round_trip::<f32>(0.5);
}

#[test]
fn inversion_round_trip_frequency_and_unreachable() {
    let m = Hammerstein::<f64>::default();
    let h = 1e-3;
    // Frequency profile at fixed 50 mA (Su = 0.75): 15–35 Hz.
    let n = 3000;
    let fr: Vec<f64> = (0..n)
        .map(|i| 25.0 + 10.0 * (2.0 * std::f64::consts::PI * 0.5 * i as f64 * h).sin())
        .collect();
    let su = m.recruitment.su(50.0);
    let mut s = ActivationState {
        a: su * m.frequency.sf(fr[0]),
        a_dot: 0.0,
    };
    let mut a = vec![s.a];
    for f in &fr[..n - 1] {
        s = m.dynamics.step(&s, su * m.frequency.sf(*f), h);
        a.push(s.a);
    }
    let mut e = vec![0.0; n];
    excitation_from_activation(&m.dynamics, h, &a, InversionOptions::default(), &mut e).unwrap();
    let mut stim = vec![0.0; n];
    let mut reach = vec![Reach::Reached; n];
    let md = Modulation::Frequency {
        intensity: 50.0,
        max_frequency_hz: 100.0,
    };
    let sum = stimulus_from_excitation(&m, md, &e, &mut stim, &mut reach).unwrap();
    assert_eq!(sum.reached, n);
    let worst = (2..n - 2)
        .map(|i| (stim[i] - 0.5 * (fr[i - 1] + fr[i])).abs())
        .fold(0.0, f64::max);
    println!("round trip frequency: max error {worst:.2e} Hz");
    assert!(worst < 0.15, "{worst}");

    // An activation that rises to 1.2 (above what 60 mA at 25 Hz gives) and then drops
    // faster than relaxation allows: the excess is reported, never NaN.
    let a: Vec<f64> = (0..n)
        .map(|i| {
            let t = i as f64 * h;
            if t < 1.0 {
                0.3
            } else if t < 2.0 {
                1.2
            } else {
                0.0
            }
        })
        .collect();
    excitation_from_activation(&m.dynamics, h, &a, InversionOptions::default(), &mut e).unwrap();
    let md = Modulation::Intensity { frequency_hz: 25.0 };
    let sum = stimulus_from_excitation(&m, md, &e, &mut stim, &mut reach).unwrap();
    assert!(stim.iter().all(|x| x.is_finite()));
    assert!(sum.above_saturation > 900 && sum.below_zero > 0, "{sum:?}");
    assert_eq!(reach[1500], Reach::AboveSaturation);
    assert_eq!(stim[1500], 60.0);
    assert_eq!(reach[500], Reach::Reached);
    assert!(sum
        .first_unreachable
        .is_some_and(|i| (995..=1001).contains(&i)));
}

#[test]
fn watanabe_constants_for_other_fusion_frequencies() {
    // Sf(0) = 0 and Sf(fCF) = 1 for a range of fCF, a2, R (f64 and f32).
    for (fcf, a2, r) in [(20.0, 2.5, 15.0), (40.0, 2.0, 10.0), (30.0, 1.5, 20.0)] {
        let fr = FrequencyResponse {
            fusion_frequency: fcf,
            a2,
            r,
        };
        fr.validate().unwrap();
        assert!((fr.sf(fcf) - 1.0).abs() < 1e-12);
        assert!(fr.sf(1e-9).abs() < 1e-9);
        let f32m = FrequencyResponse::<f32> {
            fusion_frequency: fcf as f32,
            a2: a2 as f32,
            r: r as f32,
        };
        assert!((f32m.sf(fcf as f32) - 1.0).abs() < 1e-5);
    }
}

// ------------------------------------------------------------------------------------
// No NaN over the documented input ranges

fn sweep_activation_and_fatigue<R: Real>() {
    let f = R::from_f64;
    let m = Hammerstein::<R>::default();
    let first = myostim_core::activation::FirstOrderActivation::<R>::default();
    let fat = RienerFatigue::<R>::default();
    let exp = ExponentialFatigue::<R>::default();
    let mut s = ActivationState::<R>::default();
    let (mut a1, mut psi) = (R::zero(), R::one());
    // Intensity 0–200 mA, frequency 0–200 Hz, switched every 7 ms for 20 s.
    for k in 0..20_000u32 {
        let u = f(f64::from((k / 7 * 37) % 201));
        let fr = f(f64::from((k / 7 * 53) % 201));
        let e = m.excitation(u, fr);
        assert!(
            e.is_finite() && e >= R::zero() && e <= m.frequency.a2,
            "{k}: {e:?}"
        );
        s = m.dynamics.step(&s, e, f(1e-3));
        let ex = e.min(R::one());
        a1 = first.step(a1, ex, f(1e-3));
        psi = fat.step(psi, a1, f(1e-3));
        assert!(s.a.is_finite() && s.a_dot.is_finite() && a1.is_finite() && psi.is_finite());
        assert!(psi >= f(0.2 - 1e-6) && psi <= f(1.0 + 1e-6));
        assert!(exp.psi(f(f64::from(k))).is_finite());
    }
}

#[test]
fn activation_and_fatigue_no_nan() {
    sweep_activation_and_fatigue::<f64>();
    sweep_activation_and_fatigue::<f32>();
}

fn sweep_ding<R: Real>() {
    // 100 Hz continuous for 120 s with fatigue (far beyond the published protocols),
    // pulse widths 0–1000 µs, intensities 0–200 mA: every state finite.
    for model in [
        DingModel::Ding2003,
        DingModel::Ding2007,
        DingModel::Hmed2018,
    ] {
        let p = DingParams::<R>::of(model).with_fatigue(true);
        let mut s = DingSimulator::new(&p).unwrap();
        for k in 0..12_000u32 {
            let t = R::from_f64(f64::from(k) * 0.01);
            s.pulse(DingPulse {
                t,
                pulse_width: PulseWidth::new(R::from_f64(f64::from((k * 37) % 1001))).unwrap(),
                intensity: Current::new(R::from_f64(f64::from((k * 53) % 201))).unwrap(),
            })
            .unwrap();
            let st = s.state();
            for x in [st.force, st.cn, st.a, st.tau1, st.km, st.drive] {
                assert!(x.is_finite(), "{model:?} pulse {k}: {st:?}");
            }
        }
        s.advance_to(R::from_f64(200.0)).unwrap();
        assert!(s.force().is_finite());
    }
}

#[test]
fn ding_no_nan() {
    sweep_ding::<f64>();
    sweep_ding::<f32>();
}

fn sweep_inversion<R: Real>() {
    // Noisy, stepped, out-of-range activations: every output finite, every sample
    // classified.
    let m = Hammerstein::<R>::default();
    let n = 2000;
    let a: Vec<R> = (0..n)
        .map(|i| {
            let noise = ((i * 7919) % 101) as f64 / 100.0 - 0.5;
            R::from_f64(if i % 400 < 200 { 1.5 } else { 0.2 } + 0.3 * noise)
        })
        .collect();
    for w in [0usize, 3] {
        let mut e = vec![R::zero(); n];
        excitation_from_activation(
            &m.dynamics,
            R::from_f64(1e-3),
            &a,
            InversionOptions {
                smoothing_half_width: w,
            },
            &mut e,
        )
        .unwrap();
        for md in [
            Modulation::Intensity {
                frequency_hz: R::from_f64(20.0),
            },
            Modulation::Intensity {
                frequency_hz: R::zero(),
            },
            Modulation::Frequency {
                intensity: R::from_f64(40.0),
                max_frequency_hz: R::from_f64(100.0),
            },
            Modulation::Frequency {
                intensity: R::from_f64(5.0),
                max_frequency_hz: R::from_f64(100.0),
            },
        ] {
            let mut stim = vec![R::zero(); n];
            let mut reach = vec![Reach::Reached; n];
            let sum = stimulus_from_excitation(&m, md, &e, &mut stim, &mut reach).unwrap();
            assert_eq!(sum.reached + sum.below_zero + sum.above_saturation, n);
            assert!(stim.iter().all(|x| x.is_finite()), "{md:?}");
        }
    }
}

#[test]
fn inversion_no_nan() {
    sweep_inversion::<f64>();
    sweep_inversion::<f32>();
}

#[test]
fn thelen_fibre_held_at_minimum_is_not_mistaken_for_stiffness() {
    // A musculotendon shorter than the tendon's slack length: the tendon is slack and
    // the fibre is held at lmin. The stiffness probe must not split the substeps there
    // (it once split every one 4096 times: 4.2 million RK4 steps for 0.1 s).
    let p = ThelenParams::<f64>::new(1000.0, 0.1, 0.2, 0.3);
    let first = HillInput {
        t: 0.0,
        drive: 0.5,
        mtu_length: 0.12,
        mtu_velocity: 0.0,
    };
    let mut s =
        ThelenSimulator::new(&p, Tendon::Compliant, Drive::Excitation, first, None).unwrap();
    for k in 1..=50 {
        let o = s
            .advance(HillInput {
                t: k as f64 * 2e-3,
                drive: 0.5,
                mtu_length: 0.12,
                mtu_velocity: 0.0,
            })
            .unwrap();
        assert!(o.fiber_clamped && o.tendon_force == 0.0, "{o:?}");
    }
    let st = s.stats();
    assert_eq!(st.stiffness_limit_reached, 0, "{st:?}");
    assert!(st.rk4_steps <= 1100, "{st:?}");
}
