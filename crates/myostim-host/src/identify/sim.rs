//! The model's predictions of each trial, generic over the float type so that the same
//! code gives plain values (`f64`) and exact derivatives ([`crate::dual::Dual`]).
//!
//! * Isometric contractions: the knee is held by the dynamometer, so the quadriceps'
//!   muscle-tendon length is fixed at `Lq(θ)` and its rate is 0. The core's knee
//!   simulator has no fixed-joint mode, so this module integrates the core's own muscle
//!   right-hand side ([`myostim_core::muscle::derivatives`]) at `L̇ = 0`, the same way
//!   the knee simulator does: RK4 on a 1 ms grid, each step split at the pulses and at
//!   the kinks of Πc, the pulse's recruitment held for its chemical cycle, and a slack
//!   series element reset to `Fc = 0` after a step.
//! * Free-knee trials (pendulum, dynamic): the core's knee simulation, unchanged.

use myostim_core::knee::{self, KneeParams, MuscleInputs, SimConfig, SimStats};
use myostim_core::muscle::{self, Drive, MuscleParams, MuscleState};
use myostim_core::units::{Micros, PulseWidth};
use myostim_core::Real;

use crate::pattern::{ChannelArrays, StimPattern};
use crate::{Error, Result};

/// Duration of an isometric contraction's stimulation train (s).
pub const ISOMETRIC_TRAIN_S: f64 = 1.5;
/// The plateau window over which the isometric torque is averaged: from this time (s)
/// to the end of the train.
pub const PLATEAU_FROM_S: f64 = 1.0;
/// Integration step of the isometric simulation (s), as the knee simulator's default.
const STEP_S: f64 = 1.0e-3;

/// Mean quadriceps torque (N·m) over the plateau window of an isometric contraction at
/// knee flexion `theta_rad`, under a train of `pw_us` µs pulses at `freq_hz` Hz
/// starting at t = 0. Samples are taken every 1 ms in `[PLATEAU_FROM_S, ISOMETRIC_TRAIN_S)`.
pub fn isometric_plateau<T: Real>(
    p: &MuscleParams<T>,
    theta_rad: f64,
    pw_us: f64,
    freq_hz: f64,
) -> Result<T> {
    if !(freq_hz > 0.0 && freq_hz <= 100.0) {
        return Err(Error::Identification(format!(
            "isometric contraction at {freq_hz} Hz: the frequency must be in (0, 100] Hz"
        )));
    }
    let pw = PulseWidth::new(T::from_f64(pw_us))
        .map_err(|e| Error::Identification(format!("isometric contraction at {pw_us} µs: {e}")))?;
    let alpha_pulse = if pw_us > 0.0 {
        p.recruitment(pw)
    } else {
        T::zero()
    };
    let period = (1.0e6 / freq_hz).round() * 1e-6;
    let tau_c = p.tau_c.to_f64();
    let tau_r = p.tau_r.to_f64();
    let l = p.l_ext + p.moment_arm * T::from_f64(theta_rad);
    let mut s = MuscleState::relaxed(p, l);
    let n_steps = (ISOMETRIC_TRAIN_S / STEP_S).round() as usize;
    let from = (PLATEAU_FROM_S / STEP_S).round() as usize;
    let mut sum = T::zero();
    let mut count = 0usize;
    let mut last_pulse: Option<f64> = None;
    let mut next_pulse = 0usize; // index k of the next pulse at k·period
    let rhs = |s: &MuscleState<T>, t: f64, last: Option<f64>| {
        let since = last.map_or(-1.0, |tp| t - tp);
        let pi = p.pi_c(T::from_f64(since));
        let drive = Drive {
            alpha: if pi > T::zero() {
                alpha_pulse
            } else {
                T::zero()
            },
            pi_c: pi,
        };
        muscle::derivatives(p, s, drive, T::zero())
    };
    let mut breaks: Vec<f64> = Vec::with_capacity(8);
    for k in 0..n_steps {
        if k >= from {
            sum += s.f_c * p.moment_arm;
            count += 1;
        }
        let t0 = k as f64 * STEP_S;
        let t1 = (k + 1) as f64 * STEP_S;
        // Sub-interval ends: pulses in [t0, t1) and the Πc kinks of the running pulse.
        let mut t = t0;
        loop {
            let tp = next_pulse as f64 * period;
            if pw_us > 0.0 && tp <= t + 1e-12 && tp < t1 - 1e-12 {
                last_pulse = Some(tp);
                next_pulse += 1;
                continue;
            }
            breaks.clear();
            breaks.push(t1);
            if pw_us > 0.0 && tp > t + 1e-12 && tp < t1 {
                breaks.push(tp);
            }
            if let Some(lp) = last_pulse {
                for kink in [lp + tau_c, lp + tau_c + tau_r] {
                    if kink > t + 1e-12 && kink < t1 - 1e-12 {
                        breaks.push(kink);
                    }
                }
            }
            let end = breaks.iter().copied().fold(f64::INFINITY, f64::min);
            let h = end - t;
            let ht = T::from_f64(h);
            let half = T::from_f64(0.5 * h);
            let ax = |y: &MuscleState<T>, c: T, d: &muscle::Derivatives<T>| MuscleState {
                k_c: y.k_c + c * d.k_c,
                f_c: y.f_c + c * d.f_c,
                eps_c: y.eps_c + c * d.eps_c,
            };
            let k1 = rhs(&s, t, last_pulse);
            let k2 = rhs(&ax(&s, half, &k1), t + 0.5 * h, last_pulse);
            let k3 = rhs(&ax(&s, half, &k2), t + 0.5 * h, last_pulse);
            let k4 = rhs(&ax(&s, ht, &k3), end, last_pulse);
            let sixth = ht / T::from_f64(6.0);
            let two = T::from_f64(2.0);
            s = MuscleState {
                k_c: s.k_c + sixth * (k1.k_c + two * k2.k_c + two * k3.k_c + k4.k_c),
                f_c: s.f_c + sixth * (k1.f_c + two * k2.f_c + two * k3.f_c + k4.f_c),
                eps_c: s.eps_c + sixth * (k1.eps_c + two * k2.eps_c + two * k3.eps_c + k4.eps_c),
            };
            t = end;
            if t >= t1 - 1e-12 {
                break;
            }
        }
        if s.f_c < T::zero() {
            s.f_c = T::zero();
        }
        if !s.is_finite() {
            return Err(Error::Identification(format!(
                "the isometric simulation at {:.1}° diverged",
                theta_rad.to_degrees()
            )));
        }
    }
    Ok(sum / T::from_f64(count.max(1) as f64))
}

/// Simulates the free knee under `pattern` from `initial_angle` (rad; `None`: the
/// model's rest angle) and returns knee flexion (degrees) at each of `times_s`, linearly
/// interpolated between the 1 ms outputs.
pub fn knee_angles<T: Real>(
    params: &KneeParams<T>,
    pattern: &StimPattern,
    initial_angle: Option<T>,
    times_s: &[f64],
) -> Result<Vec<T>> {
    knee_angles_with_stats(params, pattern, initial_angle, times_s).map(|(a, _)| a)
}

/// [`knee_angles`] and the run's counters (denominator guards, slack resets).
pub fn knee_angles_with_stats<T: Real>(
    params: &KneeParams<T>,
    pattern: &StimPattern,
    initial_angle: Option<T>,
    times_s: &[f64],
) -> Result<(Vec<T>, SimStats)> {
    let t_end = times_s.last().copied().unwrap_or(0.0);
    let duration = Micros::from_seconds(t_end)
        .filter(|d| d.0 > 0)
        .ok_or_else(|| Error::Identification(format!("trial of {t_end} s: too short")))?;
    let inputs = MuscleInputs {
        quadriceps: pattern.channel_of("quadriceps"),
        hamstrings: pattern.channel_of("hamstrings"),
    };
    let config = SimConfig {
        step: Micros(1000),
        initial_angle,
        initial_velocity: T::zero(),
    };
    let mut t_out = Vec::with_capacity(duration.0 as usize / 1000 + 2);
    let mut th = Vec::with_capacity(duration.0 as usize / 1000 + 2);
    let stats = pattern
        .with_core(|core| {
            knee::simulate(params, core, inputs, &config, duration, 1, |o| {
                t_out.push(o.t.as_seconds_f64());
                th.push(o.theta);
            })
        })
        .map_err(Error::Simulation)?;
    let deg = T::from_f64(180.0 / core::f64::consts::PI);
    let mut out = Vec::with_capacity(times_s.len());
    let mut i = 0usize;
    for &t in times_s {
        while i + 2 < t_out.len() && t_out[i + 1] < t {
            i += 1;
        }
        let (t0, t1) = (t_out[i], t_out[(i + 1).min(t_out.len() - 1)]);
        let w = if t1 > t0 {
            ((t - t0) / (t1 - t0)).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let a = th[i] + (th[(i + 1).min(th.len() - 1)] - th[i]) * T::from_f64(w);
        out.push(a * deg);
    }
    Ok((out, stats))
}

/// The quadriceps pattern that a dynamic trial's stimulation columns describe: each
/// row's pulse width, frequency and amplitude hold from its time to the next row's.
pub fn pattern_from_columns(
    t_s: &[f64],
    pw_us: &[f64],
    freq_hz: &[f64],
    amp_ma: &[f64],
) -> Result<StimPattern> {
    let mut t = Vec::new();
    let (mut pw, mut hz, mut amp) = (Vec::new(), Vec::new(), Vec::new());
    for i in 0..t_s.len() {
        let same = i > 0
            && pw_us[i] == pw_us[i - 1]
            && freq_hz[i] == freq_hz[i - 1]
            && amp_ma[i] == amp_ma[i - 1];
        if !same {
            t.push(t_s[i]);
            pw.push(pw_us[i]);
            hz.push(freq_hz[i]);
            amp.push(amp_ma[i]);
        }
    }
    let duration = t_s.last().copied().unwrap_or(0.0);
    StimPattern::from_arrays(
        duration,
        vec![ChannelArrays {
            muscle: "quadriceps".into(),
            t_s: t,
            pulse_width_us: pw,
            amplitude_ma: amp,
            frequency_hz: hz,
            train: Default::default(),
        }],
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dual::Dual;

    #[test]
    fn isometric_torque_follows_recruitment_and_its_derivative_is_exact() {
        let p = KneeParams::<f64>::default().quadriceps;
        let lo = isometric_plateau(&p, 60f64.to_radians(), 100.0, 20.0).unwrap();
        let hi = isometric_plateau(&p, 60f64.to_radians(), 400.0, 20.0).unwrap();
        assert!(hi > 3.0 * lo && lo > 0.0, "{lo} {hi}");
        // d(torque)/d(Fcm) from the dual run against a central difference.
        let mut pd: MuscleParams<Dual<1>> =
            KneeParams::<f64>::default().cast::<Dual<1>>().quadriceps;
        pd.f_cm = Dual::variable(p.f_cm, 0);
        let d = isometric_plateau(&pd, 60f64.to_radians(), 300.0, 20.0).unwrap();
        let f = |fcm: f64| {
            let mut q = p;
            q.f_cm = fcm;
            isometric_plateau(&q, 60f64.to_radians(), 300.0, 20.0).unwrap()
        };
        let fd = (f(p.f_cm + 1e-3) - f(p.f_cm - 1e-3)) / 2e-3;
        assert_eq!(d.v, f(p.f_cm), "the dual run's value is the f64 run's");
        assert!((d.d[0] - fd).abs() < 1e-6 * fd.abs(), "{} vs {fd}", d.d[0]);
    }

    #[test]
    fn a_dual_knee_run_has_the_f64_values_and_exact_derivatives() {
        // The pendulum drop (sin of the angle on every step) and d(angle)/d(J).
        let t: Vec<f64> = (0..=200).map(|i| i as f64 * 0.01).collect();
        let off = vec![0.0; t.len()];
        let pattern = pattern_from_columns(&t, &off, &vec![20.0; t.len()], &off).unwrap();
        let p = KneeParams::<f64>::default();
        let a = knee_angles(&p, &pattern, Some(0.5), &t).unwrap();
        let mut pd: KneeParams<Dual<1>> = p.cast();
        pd.joint.inertia = Dual::variable(p.joint.inertia, 0);
        let ad = knee_angles(&pd, &pattern, Some(Dual::constant(0.5)), &t).unwrap();
        let h = 1e-6;
        let mut plus = p;
        plus.joint.inertia += h;
        let mut minus = p;
        minus.joint.inertia -= h;
        let ap = knee_angles(&plus, &pattern, Some(0.5), &t).unwrap();
        let am = knee_angles(&minus, &pattern, Some(0.5), &t).unwrap();
        for i in 0..t.len() {
            assert_eq!(ad[i].v, a[i], "value at {} s", t[i]);
            let fd = (ap[i] - am[i]) / (2.0 * h);
            assert!(
                (ad[i].d[0] - fd).abs() < 1e-5 * (1.0 + fd.abs()),
                "{} s: {} vs {fd}",
                t[i],
                ad[i].d[0]
            );
        }
    }
}
