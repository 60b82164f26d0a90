//! Cross-crate integration tests of myostim live in `tests/tests/*.rs`; this library
//! only holds helpers they share.
#![deny(missing_docs)]

use std::ffi::OsStr;

use myostim_host::pattern::StimPattern;
use myostim_host::simulate::Ramp;

/// The environment variable that asks the golden-file tests to rewrite their files.
pub const BLESS_VAR: &str = "MYOSTIM_BLESS";

/// Whether the golden-file tests rewrite their files instead of comparing: the one rule
/// for every golden file, read from [`BLESS_VAR`] by [`bless_requested`].
///
/// # Panics
/// When the variable holds anything but `1`, `0` or nothing (see [`bless_requested`]), so
/// that a mistyped request neither rewrites nor silently compares.
pub fn bless() -> bool {
    bless_requested(std::env::var_os(BLESS_VAR).as_deref()).unwrap_or_else(|e| panic!("{e}"))
}

/// The blessing rule for a value of [`BLESS_VAR`]: exactly `1` rewrites the golden files;
/// unset, empty or `0` compares with them; any other value is an error naming it.
pub fn bless_requested(value: Option<&OsStr>) -> Result<bool, String> {
    let Some(v) = value else {
        return Ok(false);
    };
    match v.to_str() {
        Some("" | "0") => Ok(false),
        Some("1") => Ok(true),
        _ => Err(format!(
            "{BLESS_VAR}={}: set it to 1 to rewrite the golden files, or to 0 (or leave it \
             unset) to compare with them",
            v.to_string_lossy()
        )),
    }
}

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

#[cfg(test)]
mod tests {
    use super::bless_requested;
    use std::ffi::OsStr;

    #[test]
    fn only_one_blesses() {
        assert_eq!(bless_requested(Some(OsStr::new("1"))), Ok(true));
        for compare in [None, Some(""), Some("0")] {
            assert_eq!(
                bless_requested(compare.map(OsStr::new)),
                Ok(false),
                "{compare:?}"
            );
        }
        for bad in ["true", "yes", "2", " 1", "01", "on"] {
            let e = bless_requested(Some(OsStr::new(bad))).unwrap_err();
            assert!(e.starts_with(&format!("MYOSTIM_BLESS={bad}: ")), "{e}");
        }
    }
}
