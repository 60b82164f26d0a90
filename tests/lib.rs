//! Cross-crate integration tests of myostim live in `tests/tests/*.rs`; this library
//! only holds helpers they share.
#![deny(missing_docs)]

use myostim_host::pattern::StimPattern;
use myostim_host::simulate::ramp_pattern;

/// The demo's pattern: 20 Hz quadriceps train ramping in ten 0.1 s steps to 420 µs,
/// held until 3 s, off until 5 s (40 mA).
pub fn demo_pattern() -> StimPattern {
    ramp_pattern("quadriceps", 420.0, 40.0, 20.0, 1.0, 10, 3.0, 5.0).expect("valid demo pattern")
}
