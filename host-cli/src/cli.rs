//! The command line: clap types only; their doc comments are the help text.

use std::path::PathBuf;

use clap::{Parser, Subcommand, ValueEnum};

/// The exit codes, shown under every help screen.
pub const EXIT_CODES: &str = "\
Exit codes:
  0  success
  1  the command failed (unreadable file, invalid model or pattern, failed simulation);
     the message names the problem and where, and no output file is written
  2  the command line itself is wrong";

/// myostim: functional electrical stimulation toolkit — models, patterns, simulation.
#[derive(Debug, Parser)]
#[command(name = "myostim", version, after_help = EXIT_CODES)]
pub struct Cli {
    /// Print nothing but errors (and what --json asks for).
    #[arg(long, short, global = true)]
    pub quiet: bool,
    /// The command.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Models: print the built-in ones as editable files.
    #[command(subcommand)]
    Model(ModelCommand),
    /// Simulate the seated knee under a stimulation pattern.
    Simulate(SimulateArgs),
}

/// `myostim model …`
#[derive(Debug, Subcommand)]
pub enum ModelCommand {
    /// Print a built-in model as TOML (edit it and pass it to --model).
    Show {
        /// Which model.
        #[arg(value_enum)]
        which: ModelKind,
        /// Write to this file instead of standard output.
        #[arg(long)]
        out: Option<PathBuf>,
    },
}

/// The built-in models.
#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum ModelKind {
    /// The seated knee with quadriceps and hamstrings (illustrative parameters).
    Knee,
}

/// Output formats of a trajectory.
#[derive(Debug, Clone, Copy, ValueEnum, PartialEq, Eq)]
pub enum Format {
    /// Comma-separated values, unit-carrying headers.
    Csv,
    /// A JSON object of columns, summary and counters.
    Json,
}

/// `myostim simulate …`
#[derive(Debug, clap::Args)]
#[command(after_help = EXIT_CODES)]
pub struct SimulateArgs {
    /// The model: a TOML file, or `default` for the built-in knee.
    #[arg(long, default_value = "default")]
    pub model: String,
    /// The stimulation pattern (JSON file).
    #[arg(long)]
    pub pattern: PathBuf,
    /// How long to simulate (s); the pattern must last at least this long.
    #[arg(long)]
    pub duration: f64,
    /// Where to write the trajectory (written atomically).
    #[arg(long)]
    pub out: PathBuf,
    /// Output format.
    #[arg(long, value_enum, default_value = "csv")]
    pub format: Format,
    /// Integration step (µs).
    #[arg(long, default_value_t = 1000)]
    pub step_us: u64,
    /// Keep one row every N integration steps.
    #[arg(long, default_value_t = 1)]
    pub output_every: u32,
    /// Initial knee flexion (degrees); default: the model's rest angle.
    #[arg(long)]
    pub initial_angle_deg: Option<f64>,
    /// Print the run's summary as JSON on standard output.
    #[arg(long)]
    pub json: bool,
}
