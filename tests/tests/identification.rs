//! Identification of the knee model (docs/models.md M6; paper 1 §2.3.3): recovery of a
//! known model from simulated protocols, noise-free and with realistic noise, the Fcm
//! update, and the errors for data that cannot determine a parameter.

use myostim_core::knee::KneeParams;
use myostim_host::identify::protocol::{simulate_protocol, Noise, Protocol, ProtocolOptions};
use myostim_host::identify::sim::{knee_angles, pattern_from_columns};
use myostim_host::identify::{identify, Identified, Step};
use myostim_host::model::{get_param, param_names};
use myostim_host::simulate::{simulate_knee, SimOptions};
use myostim_host::synthesis::criteria::criteria;
use myostim_host::synthesis::reference::quintic_reference;
use myostim_host::synthesis::{synthesize, Status, Strategy, SynthesisOptions, WEIGHTING1};
use myostim_integration_tests::identification_subject as subject;

fn protocol(noise: Noise, seed: u64) -> Protocol {
    simulate_protocol(
        &subject(),
        &ProtocolOptions {
            noise,
            seed,
            ..ProtocolOptions::default()
        },
    )
    .unwrap()
}

fn rel_errors(id: &Identified) -> Vec<(String, f64, f64, f64)> {
    let truth = subject();
    param_names()
        .into_iter()
        .filter_map(|n| {
            let t = get_param(&truth, &n).unwrap();
            let e = get_param(&id.model, &n).unwrap();
            (t != 0.0).then(|| (n, t, e, (e - t).abs() / t.abs()))
        })
        .collect()
}

/// Every identified parameter of the protocol (c1, τc, τr, Lc0, ks, PWmax and the
/// hamstrings are kept from the prior, which equals the subject there).
const IDENTIFIED: [&str; 14] = [
    "quadriceps.length_at_extension_m",
    "quadriceps.moment_arm_m",
    "joint.static_torque_N_m",
    "joint.rest_angle_rad",
    "joint.inertia_kg_m2",
    "joint.damping_N_m_s_per_rad",
    "quadriceps.force_length_shape_b",
    "quadriceps.mtu_rest_length_m",
    "quadriceps.recruitment_slope_c2",
    "quadriceps.recruitment_inflexion_c3",
    "quadriceps.max_isometric_force_N",
    "quadriceps.max_stiffness_N_per_m",
    "quadriceps.contraction_rate_u_c_per_s",
    "quadriceps.relaxation_rate_u_r_per_s",
];

fn error_of(id: &Identified, name: &str) -> f64 {
    rel_errors(id)
        .into_iter()
        .find(|(n, ..)| n == name)
        .map(|(.., r)| r)
        .unwrap()
}

#[test]
fn noise_free_protocol_recovers_every_parameter_within_1_percent() {
    let id = identify(Step::All, &protocol(Noise::NONE, 1), &KneeParams::default()).unwrap();
    // The prior differs from the subject by 0.7–33 % in each identified parameter.
    let prior = Identified {
        model: KneeParams::default(),
        steps: Vec::new(),
    };
    for name in IDENTIFIED {
        assert!(error_of(&prior, name) > 0.005, "{name} starts at the truth");
        let e = error_of(&id, name);
        assert!(e < 0.01, "{name}: relative error {e:.2e}");
    }
    // Every other parameter is untouched.
    for (n, _, _, r) in rel_errors(&id) {
        if !IDENTIFIED.contains(&n.as_str()) {
            assert_eq!(r, 0.0, "{n} changed");
        }
    }
    for s in &id.steps {
        assert!(
            s.nrmsd_percent < 0.05,
            "{}: NRMSD {} %",
            s.step,
            s.nrmsd_percent
        );
        assert_eq!(
            s.status,
            if s.iterations == 0 {
                "linear"
            } else {
                "converged"
            }
        );
    }
}

/// Stated bounds at the realistic noise levels ([`Noise::REALISTIC`]: goniometer 0.5°,
/// static torque 0.5 N·m, isometric plateau 0.2 N·m, length 1 mm). They are about 1.5×
/// the largest error seen over seeds 1–6 (docs/identification.md lists them); Kcm is
/// only weakly determined by the dynamic trial.
const NOISY_BOUNDS: [(&str, f64); 14] = [
    ("quadriceps.length_at_extension_m", 0.005),
    ("quadriceps.moment_arm_m", 0.03),
    ("joint.static_torque_N_m", 0.04),
    ("joint.rest_angle_rad", 0.002),
    ("joint.inertia_kg_m2", 0.04),
    ("joint.damping_N_m_s_per_rad", 0.04),
    ("quadriceps.force_length_shape_b", 0.08),
    ("quadriceps.mtu_rest_length_m", 0.005),
    ("quadriceps.recruitment_slope_c2", 0.08),
    ("quadriceps.recruitment_inflexion_c3", 0.05),
    ("quadriceps.max_isometric_force_N", 0.07),
    ("quadriceps.max_stiffness_N_per_m", 0.8),
    ("quadriceps.contraction_rate_u_c_per_s", 0.3),
    ("quadriceps.relaxation_rate_u_r_per_s", 0.06),
];

#[test]
fn realistic_noise_recovers_within_stated_bounds_at_the_noise_floor() {
    let noise = Noise::REALISTIC;
    for seed in 1..=3 {
        let id = identify(Step::All, &protocol(noise, seed), &KneeParams::default()).unwrap();
        for (name, bound) in NOISY_BOUNDS {
            let e = error_of(&id, name);
            assert!(
                e < bound,
                "seed {seed}, {name}: relative error {e:.3} above {bound}"
            );
        }
        // The refits' residuals sit near the noise floor: RMS within 0.85–1.35 σ (the
        // excess is the error of the earlier steps' estimates).
        for s in &id.steps {
            let sigma = match s.step.as_str() {
                "passive" | "mechanical" => noise.angle_deg,
                "force-length" | "recruitment" => noise.plateau_torque_n_m,
                "geometry" => noise.length_m,
                other => panic!("step {other}"),
            };
            let ratio = s.residual_rms / sigma;
            // 9–21 isometric points give a wider spread of the sample RMS.
            let (lo, hi) = if s.points < 30 {
                (0.5, 1.3)
            } else {
                (0.85, 1.35)
            };
            assert!(
                (lo..hi).contains(&ratio),
                "seed {seed}, {}: residual {} {} is {ratio:.2} σ",
                s.step,
                s.residual_rms,
                s.residual_unit
            );
        }
    }
}

#[test]
fn fcm_update_recovers_the_changed_fcm_and_lowers_the_trajectory_error() {
    // Noise-free: the update on the identified model finds the later session's Fcm.
    let p = protocol(Noise::NONE, 1);
    let session1 = identify(Step::All, &p, &KneeParams::default()).unwrap();
    let up = identify(Step::FcmUpdate, &p, &session1.model).unwrap();
    let truth = 0.75 * subject().quadriceps.f_cm;
    let f = up.model.quadriceps.f_cm;
    assert!((f - truth).abs() < 0.01 * truth, "Fcm {f} vs {truth}");
    let r = &up.steps[0];
    let before = r.nrmsd_before_percent.unwrap();
    assert!(
        before > 10.0 && r.nrmsd_percent < 0.05,
        "{before} → {}",
        r.nrmsd_percent
    );
    // Only Fcm changes.
    let mut back = up.model;
    back.quadriceps.f_cm = session1.model.quadriceps.f_cm;
    assert_eq!(back, session1.model);

    // With noise: Fcm within 6 %, NRMSD at least 5× lower (paper 1 Table 2: the update
    // took the average synthesis NRMSD from 31.4 % to 14.0 %).
    for seed in 1..=2 {
        let p = protocol(Noise::REALISTIC, seed);
        let session1 = identify(Step::All, &p, &KneeParams::default()).unwrap();
        let up = identify(Step::FcmUpdate, &p, &session1.model).unwrap();
        let f = up.model.quadriceps.f_cm;
        assert!(
            (f - truth).abs() < 0.06 * truth,
            "seed {seed}: Fcm {f} vs {truth}"
        );
        let r = &up.steps[0];
        let before = r.nrmsd_before_percent.unwrap();
        assert!(
            before > 5.0 * r.nrmsd_percent,
            "seed {seed}: {before} → {}",
            r.nrmsd_percent
        );
    }
}

#[test]
fn c1_is_confounded_with_fcm_and_kcm_so_it_is_kept() {
    // (c1, Fcm, Kcm) → (λ·c1, Fcm/λ, Kcm/λ) leaves the trajectory unchanged.
    let p = protocol(Noise::NONE, 1);
    let d = p.dynamic.as_ref().unwrap();
    let pattern =
        pattern_from_columns(&d.t_s, &d.pulse_width_us, &d.frequency_hz, &d.amplitude_ma).unwrap();
    let a = knee_angles(&subject(), &pattern, None, &d.t_s).unwrap();
    let mut scaled = subject();
    let lambda = 0.8;
    scaled.quadriceps.c1 *= lambda;
    scaled.quadriceps.f_cm /= lambda;
    scaled.quadriceps.k_cm /= lambda;
    let b = knee_angles(&scaled, &pattern, None, &d.t_s).unwrap();
    let worst = a
        .iter()
        .zip(&b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max);
    assert!(worst < 1e-9, "{worst}°");
    // The identification leaves c1 at the prior's value.
    let id = identify(Step::Recruitment, &p, &KneeParams::default()).unwrap();
    assert_eq!(
        id.model.quadriceps.c1,
        KneeParams::<f64>::default().quadriceps.c1
    );
}

fn id_error(step: Step, p: &Protocol) -> String {
    identify(step, p, &KneeParams::default())
        .unwrap_err()
        .to_string()
}

#[test]
fn data_that_cannot_determine_a_parameter_give_an_error_naming_it() {
    let good = protocol(Noise::NONE, 1);

    let mut p = good.clone();
    let d = p.dynamic.as_mut().unwrap();
    d.pulse_width_us.iter_mut().for_each(|w| *w = 0.0);
    let e = id_error(Step::Mechanical, &p);
    assert!(
        e.contains("quadriceps.max_isometric_force_N") && e.contains("no stimulation"),
        "{e}"
    );

    let mut p = good.clone();
    let d = p.dynamic.as_mut().unwrap();
    d.angle_deg.iter_mut().for_each(|a| *a = 88.0);
    let e = id_error(Step::Mechanical, &p);
    assert!(e.contains("constant angle"), "{e}");

    let mut p = good.clone();
    let fl = p.force_length.as_mut().unwrap();
    for v in [
        &mut fl.angle_deg,
        &mut fl.pulse_width_us,
        &mut fl.frequency_hz,
        &mut fl.torque_n_m,
    ] {
        v.truncate(2);
    }
    let e = id_error(Step::ForceLength, &p);
    assert!(
        e.contains("quadriceps.force_length_shape_b") && e.contains("fewer than 3"),
        "{e}"
    );

    let mut p = good.clone();
    let r = p.recruitment.as_mut().unwrap();
    r.pulse_width_us
        .iter_mut()
        .enumerate()
        .for_each(|(i, w)| *w = if i % 2 == 0 { 100.0 } else { 200.0 });
    let e = id_error(Step::Recruitment, &p);
    assert!(
        e.contains("quadriceps.recruitment_slope_c2") && e.contains("fewer than 3 distinct"),
        "{e}"
    );

    let mut p = good.clone();
    let s = p.passive_static.as_mut().unwrap();
    s.angle_deg.iter_mut().for_each(|a| *a = 45.0);
    let e = id_error(Step::Passive, &p);
    assert!(
        e.contains("joint.static_torque_N_m") && e.contains("fewer than 2 distinct angles"),
        "{e}"
    );

    let mut p = good.clone();
    let pe = p.pendulum.as_mut().unwrap();
    pe.angle_deg.iter_mut().for_each(|a| *a = 88.0);
    let e = id_error(Step::Passive, &p);
    assert!(
        e.contains("joint.inertia_kg_m2") && e.contains("cannot be determined"),
        "{e}"
    );

    let mut p = good.clone();
    p.dynamic_repeat = None;
    let e = id_error(Step::FcmUpdate, &p);
    assert!(e.contains("dynamic_repeat.csv"), "{e}");
}

#[test]
fn a_protocol_folder_round_trips_and_bad_files_are_named_by_line_and_column() {
    let dir = std::env::temp_dir().join(format!("myostim-ident-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let p = protocol(Noise::REALISTIC, 7);
    p.save(&dir).unwrap();
    assert_eq!(Protocol::load(&dir).unwrap(), p);
    let path = dir.join("force_length.csv");
    let text = std::fs::read_to_string(&path).unwrap();
    let bad = text.replacen(",400,", ",4x0,", 1);
    std::fs::write(&path, bad).unwrap();
    let e = Protocol::load(&dir).unwrap_err().to_string();
    assert!(
        e.contains("force_length.csv") && e.contains("line 2, column 2 ('pulse_width_us')"),
        "{e}"
    );
    std::fs::write(&path, text.replacen(",400,", ",500,", 1)).unwrap();
    let e = Protocol::load(&dir).unwrap_err().to_string();
    assert!(e.contains("column 2 ('pulse_width_us'): 500"), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Strategy 1 (tracking from rest to 45° in 5 s, weighting1, n = 20, 20 Hz) synthesised
/// on `model`, its pattern then played on the subject at 1 ms: the NRMSD (%, eq. 19) and
/// RMS error (°) of the subject's trajectory against the quintic from the subject's own
/// rest angle (88°) to the target, and the synthesis status.
fn tracking_on_subject(model: &KneeParams<f64>) -> (f64, f64, Status) {
    let mut o = SynthesisOptions {
        strategy: Strategy::Tracking,
        weights: WEIGHTING1,
        ..Default::default()
    };
    o.task.final_angle_deg = CLOSED_LOOP_TARGET_DEG;
    let s = synthesize(model, &o, &mut |_| {}).unwrap();
    let truth = subject();
    let traj = simulate_knee(&truth, &s.pattern, o.duration_s, &SimOptions::default()).unwrap();
    let reference = quintic_reference(
        &traj.t_s,
        o.duration_s,
        truth.joint.rest_angle.to_degrees(),
        CLOSED_LOOP_TARGET_DEG,
    );
    let c = criteria(&traj, Some(&reference));
    (c.nrmsd_percent.unwrap(), c.rms_error_deg.unwrap(), s.status)
}

const CLOSED_LOOP_TARGET_DEG: f64 = 45.0;

/// Closing the loop with the synthesis: identify the subject from a noisy
/// protocol ([`Noise::REALISTIC`], seed 1), synthesise tracking on the identified model,
/// play the pattern on the subject. Seen (docs/identification.md): 1.34 % (seeds 1–5 and
/// 11: 1.34–1.70 %), against 1.30 % for the same synthesis on the subject itself and
/// 22.0 % on the default model (the prior, i.e. no identification).
#[test]
fn tracking_synthesised_on_the_identified_model_tracks_the_subject() {
    let p = protocol(Noise::REALISTIC, 1);
    let id = identify(Step::All, &p, &KneeParams::default()).unwrap();
    let (identified, rms, status) = tracking_on_subject(&id.model);
    let (prior, prior_rms, prior_status) = tracking_on_subject(&KneeParams::default());
    let (oracle, _, oracle_status) = tracking_on_subject(&subject());
    for s in [status, prior_status, oracle_status] {
        assert_eq!(s, Status::Converged);
    }
    // Bound: about 1.5× the worst NRMSD seen over seven seeds.
    assert!(
        identified < 2.5,
        "identified model: NRMSD {identified:.2} % (RMS {rms:.2}°) on the subject"
    );
    // Within 0.6 percentage points of a synthesis that knows the subject exactly.
    assert!(
        identified - oracle < 0.6,
        "identified {identified:.2} % vs the subject's own model {oracle:.2} %"
    );
    // The prior model tracks the subject far worse.
    assert!(
        prior > 5.0 * identified,
        "prior model: NRMSD {prior:.2} % (RMS {prior_rms:.2}°) vs identified {identified:.2} %"
    );
}

/// Keeps the recruitment contractions whose width is within `range` (µs).
fn recruitment_widths(mut p: Protocol, range: std::ops::RangeInclusive<f64>) -> Protocol {
    let r = p.recruitment.as_mut().unwrap();
    let keep: Vec<usize> = (0..r.pulse_width_us.len())
        .filter(|&i| range.contains(&r.pulse_width_us[i]))
        .collect();
    for v in [
        &mut r.angle_deg,
        &mut r.pulse_width_us,
        &mut r.frequency_hz,
        &mut r.torque_n_m,
    ] {
        *v = keep.iter().map(|&i| v[i]).collect();
    }
    p
}

#[test]
fn recruitment_widths_that_do_not_span_the_curve_are_refused() {
    // The subject's curve: c2 = 7, c3 = 0.5 (inflexion at 210 µs of 420 µs).
    // Widths 20–100 µs with noise: an unchecked fit gives c2 ≈ 22.7, c3 ≈ 0.056,
    // Fcm ≈ 30 N, a curve that is at 45 % of its plateau at 20 µs.
    let foot_only = recruitment_widths(protocol(Noise::REALISTIC, 1), 20.0..=100.0);
    let e = id_error(Step::Recruitment, &foot_only);
    assert!(
        e.contains("quadriceps.recruitment_slope_c2")
            && e.contains("quadriceps.recruitment_inflexion_c3")
            && e.contains("(20–100 µs) do not span")
            && e.contains("smallest width (20 µs)"),
        "{e}"
    );
    // Noise-free up to 200 µs: the fit is exact, but the plateau was not measured.
    let no_plateau = recruitment_widths(protocol(Noise::NONE, 1), 20.0..=200.0);
    let e = id_error(Step::Recruitment, &no_plateau);
    assert!(
        e.contains("do not span") && e.contains("largest width (200 µs) it is at 4"),
        "{e}"
    );
    // Only the top of the curve (from 240 µs, where it is at 62 % of its plateau).
    let top_only = recruitment_widths(protocol(Noise::NONE, 1), 240.0..=420.0);
    let e = id_error(Step::Recruitment, &top_only);
    assert!(
        e.contains("smallest width (240 µs)") && !e.contains("largest width"),
        "{e}"
    );
    // 60–360 µs spans it (7.6 % → 92 % of the plateau): accepted, c2 and c3 within 1 %.
    let spanning = recruitment_widths(protocol(Noise::NONE, 1), 60.0..=360.0);
    let q = identify(Step::Recruitment, &spanning, &KneeParams::default())
        .unwrap()
        .model
        .quadriceps;
    assert!(
        (q.c2 - 7.0).abs() < 0.07 && (q.c3 - 0.5).abs() < 0.005,
        "{q:?}"
    );
}
