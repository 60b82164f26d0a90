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
//! * [`io`]: reading files with errors that name them, and safe outputs (a temporary
//!   file renamed into place for regular files, devices and FIFOs written in place,
//!   several outputs all or nothing, temporaries removed on SIGINT/SIGTERM).
//! * [`progress`]: progress of long steps, reported to a [`progress::Reporter`] that
//!   the CLI draws as a bar.
//! * [`muscle`]: Thelen 2003 and Ding-family runs over whole histories; [`invert`]:
//!   activation → excitation → stimulus, and paper 2's activation scaling fit;
//!   [`csvtable`]: the numeric CSV tables they read and write.
//! * [`coactuation`]: hybrid-orthosis co-actuation (paper 3, M7) on Clarabel.
//! * [`bounds`]: the ranges of settings and the most work and memory a run may take.
//! * [`text`]: text from inputs made safe to show on a terminal and in SVG (control and
//!   bidirectional-override characters escaped).
//! * [`link`]: the device link: a serial client of the stimulator, and a simulated
//!   device on a pseudo-terminal.
#![deny(missing_docs)]

pub mod bounds;
pub mod coactuation;
pub mod csvtable;
pub mod dual;
pub mod error;
pub mod identify;
pub mod invert;
pub mod io;
pub mod limits;
pub mod linalg;
pub mod link;
pub mod model;
pub mod muscle;
pub mod opensim;
pub mod pattern;
pub mod plot;
pub mod progress;
pub mod record;
mod serde_nan;
pub mod simulate;
pub mod supervise;
pub mod synthesis;
pub mod text;

pub use error::{Error, Result};
