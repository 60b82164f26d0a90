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
//! * [`identify`]: subject-specific identification of the knee model from a protocol
//!   folder (paper 1 §2.3.3), and the simulation of a whole protocol from a known model.
//! * [`opensim`]: OpenSim `.sto`/`.mot` tables, read and written in OpenSim's layout.
//! * [`plot`]: pictures (PNG, SVG) of trajectories, patterns, pulse lists and tables.
//! * [`record`]: MCAP recordings with JSON-schema channels, written and read back.
//! * [`dual`]: forward-mode dual numbers implementing the core's `Real`, so that the
//!   core's simulation gives exact derivatives (synthesis and identification).
//! * [`synthesis`]: optimal stimulation-pattern synthesis (paper 1's strategies) on
//!   Clarabel, with exact derivatives of the simulation through dual numbers.
//! * [`io`]: reading files with errors that name them, and atomic writes (a temporary
//!   file renamed into place, so that a failed run never leaves a half-written output).
//! * [`muscle`]: Thelen 2003 and Ding-family runs over whole histories; [`invert`]:
//!   activation → excitation → stimulus, and paper 2's activation scaling fit;
//!   [`csvtable`]: the numeric CSV tables they read and write.
//! * [`coactuation`]: hybrid-orthosis co-actuation (paper 3, M7) on Clarabel.
//! * [`link`]: the device link: a serial client of the stimulator, and a simulated
//!   device on a pseudo-terminal.
#![deny(missing_docs)]

pub mod coactuation;
pub mod csvtable;
pub mod dual;
pub mod error;
pub mod identify;
pub mod invert;
pub mod io;
pub mod limits;
pub mod link;
pub mod model;
pub mod muscle;
pub mod opensim;
pub mod pattern;
pub mod plot;
pub mod record;
pub mod simulate;
pub mod supervise;
pub mod synthesis;

pub use error::{Error, Result};
