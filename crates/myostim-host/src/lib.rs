//! # myostim-host
//!
//! The `std` side of myostim, shared by the `myostim` CLI and the Python package (they
//! only parse, convert and report; every computation is here or in `myostim-core`).
//!
//! * [`model`]: the knee model's parameters as a TOML file, validated on load.
//! * [`pattern`]: stimulation patterns as JSON files, validated on load, and their
//!   conversion to the core's borrowed [`myostim_core::pattern::Pattern`].
//! * [`simulate`]: runs of the core's knee simulation, collected as a [`simulate::Trajectory`]
//!   with unit-carrying column names, written as CSV or JSON.
//! * [`synthesis`]: optimal stimulation-pattern synthesis (paper 1's strategies) on
//!   Clarabel, with exact derivatives of the simulation through dual numbers.
//! * [`io`]: reading files with errors that name them, and atomic writes (a temporary
//!   file renamed into place, so that a failed run never leaves a half-written output).
#![deny(missing_docs)]

pub mod error;
pub mod io;
pub mod limits;
pub mod model;
pub mod pattern;
pub mod simulate;
pub mod supervise;
pub mod synthesis;

pub use error::{Error, Result};
