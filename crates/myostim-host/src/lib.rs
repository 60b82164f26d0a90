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
//! * [`io`]: reading files with errors that name them, and atomic writes (a temporary
//!   file renamed into place, so that a failed run never leaves a half-written output).
//! * [`muscle`]: Thelen 2003 and Ding-family runs over whole histories; [`invert`]:
//!   activation → excitation → stimulus, and paper 2's activation scaling fit;
//!   [`csvtable`]: the numeric CSV tables they read and write.
//! * [`coactuation`]: hybrid-orthosis co-actuation (paper 3, M7) on Clarabel.
#![deny(missing_docs)]

pub mod coactuation;
pub mod csvtable;
pub mod error;
pub mod invert;
pub mod io;
pub mod limits;
pub mod model;
pub mod muscle;
pub mod pattern;
pub mod simulate;
pub mod supervise;

pub use error::{Error, Result};
