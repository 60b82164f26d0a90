//! Cross-crate integration tests of myostim live in `tests/tests/*.rs`; this library
//! only holds helpers they share.
#![deny(missing_docs)]

use myostim_host::pattern::StimPattern;
use myostim_host::simulate::Ramp;

/// The demo's pattern: 20 Hz quadriceps train ramping in ten 0.1 s steps to 420 µs,
/// held until 3 s, off until 5 s (40 mA).
pub fn demo_pattern() -> StimPattern {
    Ramp::demo().to_pattern().expect("valid demo pattern")
}

/// A ramp on `muscle` (see [`Ramp`]).
#[allow(clippy::too_many_arguments)]
pub fn ramp(
    muscle: &str,
    pulse_width_us: f64,
    frequency_hz: f64,
    ramp_s: f64,
    ramp_steps: usize,
    stop_s: f64,
    duration_s: f64,
) -> StimPattern {
    Ramp {
        muscle: muscle.into(),
        pulse_width_us,
        amplitude_ma: 40.0,
        frequency_hz,
        ramp_s,
        ramp_steps,
        stop_s,
        duration_s,
    }
    .to_pattern()
    .expect("valid ramp")
}

/// The "subject" of the identification tests and benchmark: the default model with every
/// identified parameter moved away from the default (which serves as the prior, the
/// starting point of the identification).
pub fn identification_subject() -> myostim_core::knee::KneeParams<f64> {
    let mut m = myostim_core::knee::KneeParams::<f64>::default();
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
