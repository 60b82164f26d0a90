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
    /// Stimulation patterns: check against limits, supervise, encode for the device.
    #[command(subcommand)]
    Pattern(PatternCommand),
    /// Stimulation limits: print the defaults as an editable file.
    #[command(subcommand)]
    Limits(LimitsCommand),
    /// Synthesise an optimal stimulation pattern (paper 1's strategies).
    Synthesize(SynthesizeArgs),
    /// Print the criteria of synthesis reports side by side (paper 1 Fig. 5).
    SynthesisTable {
        /// Reports written by `synthesize --report`.
        #[arg(required = true)]
        reports: Vec<PathBuf>,
    },
}

/// The synthesis strategies (paper 1 §2.2.2, §2.3.1).
#[derive(Debug, Clone, Copy, ValueEnum, PartialEq, Eq)]
pub enum StrategyArg {
    /// Strategy 1: track the quintic from rest to the target (eq. 11).
    Tracking,
    /// Strategy 2: track the energy-optimal trajectory of eq. 12.
    OptimalTrajectory,
    /// Strategy 3: reach the target at rest with the least effort (eqs. 13–14).
    PointToPoint,
    /// Quadriceps only, hamstrings passive, repetitive reference (eq. 18).
    QuadTracking,
}

/// `myostim synthesize …`
#[derive(Debug, clap::Args)]
#[command(after_help = EXIT_CODES)]
pub struct SynthesizeArgs {
    /// The strategy.
    #[arg(long, value_enum)]
    pub strategy: StrategyArg,
    /// The model: a TOML file, or `default` for the built-in knee.
    #[arg(long, default_value = "default")]
    pub model: String,
    /// Weights W_ERR,W_Q,W_H of the cost (error in deg²·s, effort in s), or
    /// `weighting1` (1,1,1) / `weighting2` (1,10,10).
    #[arg(long, default_value = "weighting1")]
    pub weights: String,
    /// Pulse-width samples per muscle.
    #[arg(long, default_value_t = 20)]
    pub samples: usize,
    /// Movement duration (s).
    #[arg(long, default_value_t = 5.0)]
    pub duration: f64,
    /// Target knee flexion (degrees) of strategies 1–3; the default model holds 39° at
    /// most, so paper 1's 30° is out of its reach.
    #[arg(long, default_value_t = 45.0)]
    pub target_deg: f64,
    /// Stimulation limits (TOML); the defaults (surface electrodes) if absent.
    #[arg(long)]
    pub limits: Option<PathBuf>,
    /// Most solver iterations.
    #[arg(long, default_value_t = 60)]
    pub max_iterations: usize,
    /// Write the synthesised pattern (JSON) here.
    #[arg(long)]
    pub out: PathBuf,
    /// Write the report (JSON: status, criteria, widths, supervisor, history) here.
    #[arg(long)]
    pub report: Option<PathBuf>,
    /// Write the simulated trajectory (CSV, 1 ms) here.
    #[arg(long)]
    pub trajectory: Option<PathBuf>,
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

/// `myostim pattern …`
#[derive(Debug, Subcommand)]
pub enum PatternCommand {
    /// Check a pattern (JSON or device form) against limits; every violation is listed.
    #[command(after_help = EXIT_CODES)]
    Validate {
        /// The pattern (JSON, or the device form written by `pattern encode`).
        file: PathBuf,
        /// Limits file (TOML); default: the built-in surface limits.
        #[arg(long)]
        limits: Option<PathBuf>,
    },
    /// Run the core's scheduler and safety supervisor over a pattern and write every
    /// emitted pulse and every event.
    #[command(after_help = EXIT_CODES)]
    Supervise {
        /// The pattern (JSON or device form).
        file: PathBuf,
        /// Limits file (TOML); default: the built-in surface limits.
        #[arg(long)]
        limits: Option<PathBuf>,
        /// Where to write the pulses (CSV: t_us, channel, phase_width_us,
        /// interphase_gap_us, amplitude_mA, charge_nC).
        #[arg(long)]
        out: PathBuf,
        /// Where to write the events (CSV: t_us, channel, event, requested, applied,
        /// limit, unit).
        #[arg(long)]
        events: Option<PathBuf>,
        /// The player's tick (µs).
        #[arg(long, default_value_t = 1000)]
        tick_us: u32,
        /// Print the run's summary as JSON on standard output.
        #[arg(long)]
        json: bool,
    },
    /// Write the device form of a pattern (postcard, version byte, CRC-32).
    #[command(after_help = EXIT_CODES)]
    Encode {
        /// The pattern (JSON).
        file: PathBuf,
        /// Limits to embed (TOML); the device plays within the stricter of these and
        /// its own. Default: none embedded.
        #[arg(long)]
        limits: Option<PathBuf>,
        /// Where to write the bytes.
        #[arg(long)]
        out: PathBuf,
    },
    /// Decode and validate the device form; print it as JSON.
    #[command(after_help = EXIT_CODES)]
    Decode {
        /// The device-form file.
        file: PathBuf,
        /// Write the JSON here instead of standard output.
        #[arg(long)]
        out: Option<PathBuf>,
    },
}

/// `myostim limits …`
#[derive(Debug, Subcommand)]
pub enum LimitsCommand {
    /// Print limits as TOML: the built-in defaults, or a file's after its presets and
    /// overrides are resolved.
    Show {
        /// A limits file to resolve; default: the built-in surface limits.
        #[arg(long)]
        limits: Option<PathBuf>,
        /// Write to this file instead of standard output.
        #[arg(long)]
        out: Option<PathBuf>,
    },
}
