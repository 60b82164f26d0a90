//! # myostim-core
//!
//! The physiology and stimulation code of myostim, written once for every face of the
//! project: the stimulator firmware (Cortex-M4F, `f32`), the host library, the CLI and
//! the Python package (`f64`).
//!
//! * `#![no_std]`, no allocator, `#![forbid(unsafe_code)]`.
//! * Generic over the float type through [`Real`] (implemented for `f32` and `f64`
//!   with `libm`, so results do not depend on the platform's maths library).
//! * Units: typed where safety depends on them ([`units`]: pulse width in µs, current in
//!   mA, frequency in Hz, time in integer µs); SI everywhere else, stated in each doc.
//!
//! Modules:
//! * [`units`]: typed stimulation quantities and their absolute ceilings.
//! * [`pattern`]: the stimulation pattern (channels of piecewise-constant samples) and
//!   the pulse timing it implies.
//! * [`muscle`]: the multi-scale (Huxley-based) muscle of Benoussaad et al. (docs/models.md M1).
//! * [`knee`]: the seated knee joint moved by quadriceps and hamstrings, its default
//!   parameter set and its deterministic fixed-step simulation.
//! * [`stim`]: biphasic, charge-balanced pulses in integer units, and pulse commands.
//! * [`safety`]: limits, the safety supervisor (SAFETY.md), the output-stage scheduler,
//!   and the check of a pattern against limits.
//! * [`stimulator`]: a pattern played through the scheduler and the supervisor.
//! * [`device`]: the device form of a pattern (postcard, version byte, CRC-32).
//! * [`link`]: the device link: framed messages between a host and the stimulator,
//!   and the stimulator's side of it ([`link::LinkDevice`]).
//! * [`activation`]: the Hammerstein FES activation (recruitment Su, Watanabe frequency
//!   factor Sf, second-order linear dynamics) and the Nagano–Gerritsen first-order
//!   activation (docs/models.md M2).
//! * [`hill`]: the Thelen 2003 Hill-type muscle as OpenSim 4.6 computes it (M3).
//! * [`fatigue`]: the Riener-type fitness ODE and paper 3's exponential fatigue (M4).
//! * [`ding`]: the Ding force–fatigue family: Ding 2003, Ding 2007 (pulse width),
//!   Hmed 2018 (intensity) (M4).
//! * [`inversion`]: activation history → excitation → stimulus profile, unreachable
//!   requests clamped and reported (M2).
#![cfg_attr(not(test), no_std)]
#![forbid(unsafe_code)]
#![deny(missing_docs)]
// The real-time path must not panic: no unwrap, expect, panic or
// indexing that can fail outside tests.
#![cfg_attr(
    not(test),
    deny(
        clippy::unwrap_used,
        clippy::expect_used,
        clippy::panic,
        clippy::indexing_slicing
    )
)]

pub mod activation;
pub mod device;
pub mod ding;
pub mod fatigue;
pub mod hill;
pub mod inversion;
pub mod knee;
pub mod link;
pub mod muscle;
pub mod pattern;
mod real;
pub mod safety;
pub mod stim;
pub mod stimulator;
pub mod units;

pub use real::Real;
