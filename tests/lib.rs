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
