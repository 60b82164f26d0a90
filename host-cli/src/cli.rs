//! The command line: clap types only; their doc comments are the help text.

use std::path::PathBuf;

use clap::builder::{RangedU64ValueParser, TypedValueParser};
use clap::{Parser, Subcommand, ValueEnum};

/// A value parser for a real number in `[min, max]` (or `(min, max]` when `min_open`),
/// the interval its help states; NaN, ±∞ and subnormal values are refused. clap's error
/// then names the option, the value and the interval.
#[derive(Debug, Clone, Copy)]
pub struct Real {
    min: f64,
    min_open: bool,
    max: f64,
}

/// `[min, max]`.
pub const fn closed(min: f64, max: f64) -> Real {
    Real {
        min,
        min_open: false,
        max,
    }
}

/// `(min, max]`.
pub const fn above(min: f64, max: f64) -> Real {
    Real {
        min,
        min_open: true,
        max,
    }
}

impl TypedValueParser for Real {
    type Value = f64;

    fn parse_ref(
        &self,
        cmd: &clap::Command,
        arg: Option<&clap::Arg>,
        value: &std::ffi::OsStr,
    ) -> Result<f64, clap::Error> {
        let i = myostim_host::bounds::Interval {
            min: self.min,
            min_open: self.min_open,
            max: self.max,
        };
        let text = value.to_string_lossy();
        let x: Option<f64> = text.trim().parse().ok();
        match x {
            Some(x) if i.contains(x) => Ok(x),
            _ => {
                let name = arg.map_or_else(|| "the value".to_string(), |a| a.to_string());
                let why = match x {
                    Some(_) => format!("{} is outside {i}", text.trim()),
                    None => "not a number".to_string(),
                };
                let mut e = clap::Error::raw(
                    clap::error::ErrorKind::ValueValidation,
                    format!("invalid value '{text}' for '{name}': {why}\n"),
                );
                e = e.with_cmd(cmd);
                Err(e)
            }
        }
    }
}

/// The exit codes, shown under every help screen.
pub const EXIT_CODES: &str = "\
Outputs: a regular file or new path is written to a temporary file beside it
(.NAME.tmp-PID-N) and renamed into place; a character device or FIFO (/dev/null, a
named pipe) is written in place; - is standard output (the summary is then left out);
a symbolic link is followed. A command writes all of its outputs or none; an output
that names an input, or two outputs that name one path, are refused before anything
runs. SIGINT and SIGTERM remove the temporary files; one left by a killed run is
removed by the next run that writes the same path.

Progress: synthesis rounds, identification steps, fatigue cycles, simulations,
supervisions and recordings show a bar (fraction, rate, time left) on stderr, only
when stderr is a terminal and --quiet is off; it is erased when the step ends.

Exit codes:
  0  success
  1  the command failed (unreadable file, invalid model, pattern, table or recording,
     failed simulation, refused output); the message names the problem and where, and
     nothing is written at any output path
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
    /// Muscle models: Thelen 2003 (OpenSim 4.6) and the Ding force–fatigue family.
    #[command(subcommand)]
    Muscle(MuscleCommand),
    /// Invert the Hammerstein activation: activation history → excitation → stimulus.
    ///
    /// Input columns: t_s (uniform sampling), activation. Output columns: t_s,
    /// activation, excitation, the stimulus (amplitude_mA, pulse_width_us or
    /// frequency_Hz), reach (0 reached, −1 below zero: lowest stimulus given, +1 above
    /// saturation: saturating stimulus given). Unreachable samples are reported on
    /// standard output; they are not an error.
    Invert(InvertArgs),
    /// Identify a subject's knee model from a protocol folder (paper 1 §2.3.3), or
    /// simulate a whole protocol from a known model.
    #[command(subcommand)]
    Identify(IdentifyCommand),
    /// Recordings (MCAP files written by --record): summarise one, convert a firmware log.
    #[command(subcommand)]
    Record(RecordCommand),
    /// Draw a trajectory, a pattern, a supervised pulse list, an OpenSim .sto/.mot
    /// table, synthesis reports or a co-actuation result as a PNG or SVG picture.
    #[command(after_help = EXIT_CODES)]
    Plot(PlotArgs),
    /// Synthesise an optimal stimulation pattern (paper 1's strategies).
    Synthesize(SynthesizeArgs),
    /// Print the criteria of synthesis reports side by side (paper 1 Fig. 5).
    SynthesisTable {
        /// Reports written by `synthesize --report`.
        #[arg(required = true)]
        reports: Vec<PathBuf>,
    },
    /// Share a gait cycle's joint moments between stimulated muscles and orthosis motors
    /// (paper 3), with FES profiles and optionally fatigue.
    Coactuate(CoactuateArgs),
    /// The stimulator over its serial link: info, upload, run, emergency stop.
    #[command(subcommand)]
    Device(DeviceCommand),
}

/// Which device: a serial port, or a simulated one.
#[derive(Debug, clap::Args)]
pub struct DeviceTarget {
    /// The device's serial port (e.g. /dev/ttyACM0, /dev/pts/3).
    #[arg(long, value_name = "PORT")]
    pub port: Option<String>,
    /// A simulated device instead (the firmware's link code on a pseudo-terminal).
    #[arg(long, conflicts_with = "port")]
    pub sim: bool,
}

/// `myostim device …`
#[derive(Debug, Subcommand)]
pub enum DeviceCommand {
    /// Print the device's versions, limits and state.
    #[command(after_help = EXIT_CODES)]
    Info {
        #[command(flatten)]
        target: DeviceTarget,
    },
    /// Upload a pattern (JSON or device form); the device checks it whole and commits it.
    #[command(after_help = EXIT_CODES)]
    Upload {
        /// The pattern (JSON or device form).
        file: PathBuf,
        /// Limits to embed in a JSON pattern (TOML).
        #[arg(long)]
        limits: Option<PathBuf>,
        #[command(flatten)]
        target: DeviceTarget,
    },
    /// Upload, start, feed the watchdog and collect what the device delivered, until the
    /// pattern's end (Ctrl-C or SIGTERM: emergency stop, nothing written). Outputs as
    /// `pattern supervise` writes them.
    #[command(after_help = EXIT_CODES)]
    Run {
        /// The pattern (JSON or device form).
        file: PathBuf,
        /// Limits to embed in a JSON pattern (TOML).
        #[arg(long)]
        limits: Option<PathBuf>,
        /// Where to write the delivered pulses (CSV, as `pattern supervise --out`).
        #[arg(long)]
        out: PathBuf,
        /// Where to write the safety events (CSV, as `pattern supervise --events`).
        #[arg(long)]
        events: Option<PathBuf>,
        /// Also write the run as an MCAP recording (/stim/pulses, /safety/events).
        #[arg(long, value_name = "FILE.mcap")]
        record: Option<PathBuf>,
        /// Heartbeat period (ms), in [10, 5000]; the device's watchdog stops it after
        /// its timeout without one (a period at least the timeout is refused).
        #[arg(long, default_value_t = 100, value_parser = RangedU64ValueParser::<u64>::new().range(10..=5_000))]
        heartbeat_ms: u64,
        #[command(flatten)]
        target: DeviceTarget,
    },
    /// Send the emergency stop and wait for its acknowledgement.
    #[command(after_help = EXIT_CODES)]
    Estop {
        #[command(flatten)]
        target: DeviceTarget,
    },
}

/// `myostim record …`
#[derive(Debug, Subcommand)]
pub enum RecordCommand {
    /// Summarise a recording: its channels, schemas, message counts and time spans.
    #[command(after_help = EXIT_CODES)]
    Info {
        /// The MCAP file.
        file: PathBuf,
        /// Print the summary as JSON.
        #[arg(long)]
        json: bool,
    },
    /// Convert the firmware's semihosting log (docs/firmware.md) into a recording with
    /// the /stim/pulses and /safety/events channels of `pattern supervise --record`.
    #[command(after_help = EXIT_CODES)]
    ConvertFirmware {
        /// The log (the firmware's semihosting standard output).
        log: PathBuf,
        /// The recording to write (written atomically; nothing on error).
        #[arg(long, value_name = "FILE.mcap")]
        out: PathBuf,
        /// The pattern the firmware played (JSON or device form), to name the channels'
        /// muscles; without it they are named channel0, channel1, …
        #[arg(long)]
        pattern: Option<PathBuf>,
        /// Print the summary as JSON.
        #[arg(long)]
        json: bool,
    },
}

/// `myostim plot …`
#[derive(Debug, clap::Args)]
pub struct PlotArgs {
    /// What to draw: a trajectory (CSV or JSON from `simulate`; a
    /// `reference_knee_flexion_deg` column is drawn dashed), a pattern (JSON), a pulse
    /// list (CSV from `pattern supervise`), an OpenSim .sto/.mot, a synthesis report
    /// (JSON from `synthesize --report`; several reports are drawn side by side) or a
    /// co-actuation output directory (`coactuate --out`, one cycle or --fatigue); told
    /// from the content unless --kind says.
    #[arg(required = true, value_name = "INPUT")]
    pub inputs: Vec<PathBuf>,
    /// The picture: FILE.png or FILE.svg (written atomically).
    #[arg(long)]
    pub out: PathBuf,
    /// What the input is (default: told from the content).
    #[arg(long, value_enum)]
    pub kind: Option<PlotKindArg>,
    /// The title; default: the input's file name.
    #[arg(long)]
    pub title: Option<String>,
    /// Print what was drawn as JSON.
    #[arg(long)]
    pub json: bool,
}

/// The kinds of input `myostim plot` draws.
#[derive(Debug, Clone, Copy, ValueEnum, PartialEq, Eq)]
pub enum PlotKindArg {
    /// A trajectory (CSV or JSON columns from `simulate`).
    Trajectory,
    /// A stimulation pattern (JSON).
    Pattern,
    /// A supervised pulse list (CSV from `pattern supervise --out`).
    Pulses,
    /// An OpenSim .sto/.mot table.
    Opensim,
    /// A synthesis report (JSON from `synthesize --report`).
    Synthesis,
    /// A co-actuation output directory of one cycle.
    Coactuation,
    /// A co-actuation output directory of a fatigue run (--fatigue).
    CoactuationFatigue,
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
    /// Pulse-width samples per muscle, in [1, 500].
    #[arg(long, default_value_t = 20, value_parser = RangedU64ValueParser::<usize>::new().range(1..=500))]
    pub samples: usize,
    /// Movement duration (s), in (0, 60].
    #[arg(long, default_value_t = 5.0, value_parser = above(0.0, 60.0))]
    pub duration: f64,
    /// Target knee flexion (degrees) of strategies 1–3; the default model holds 39° at
    /// most, so paper 1's 30° is out of tracking's reach (strategy 3 reaches it only at
    /// the peak of an overshoot). In [0, 180].
    #[arg(long, default_value_t = 45.0, value_parser = closed(0.0, 180.0))]
    pub target_deg: f64,
    /// Stimulation limits (TOML); the defaults (surface electrodes) if absent.
    #[arg(long)]
    pub limits: Option<PathBuf>,
    /// Most solver iterations, in [1, 10000].
    #[arg(long, default_value_t = 60, value_parser = RangedU64ValueParser::<usize>::new().range(1..=10_000))]
    pub max_iterations: usize,
    /// Write the synthesised pattern (JSON) here. A run that does not converge exits 1
    /// and writes nothing here, nor at --report, --trajectory or --record.
    #[arg(long)]
    pub out: PathBuf,
    /// Write the report (JSON: status, criteria, widths, supervisor, history) here.
    #[arg(long)]
    pub report: Option<PathBuf>,
    /// Write the report of a synthesis that does not converge here (a converged run
    /// writes nothing here; a failed one writes nothing else).
    #[arg(long, value_name = "PATH")]
    pub report_on_failure: Option<PathBuf>,
    /// Write the simulated trajectory (CSV, 1 ms) here.
    #[arg(long)]
    pub trajectory: Option<PathBuf>,
    /// Also write an MCAP recording (/synthesis/iterations; with a converged pattern also
    /// /knee/state, /muscle/<name>/state and /stim/pulses).
    #[arg(long, value_name = "FILE.mcap")]
    pub record: Option<PathBuf>,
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
    /// An OpenSim motion (.mot/.sto): `time`, `knee_angle_r` (degrees, negative in
    /// flexion as in OpenSim's gait models), then every column above.
    Mot,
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
    /// How long to simulate (s), in (0, 3600]; the pattern must last at least this long.
    #[arg(long, value_parser = above(0.0, 3600.0))]
    pub duration: f64,
    /// Where to write the trajectory (written atomically).
    #[arg(long)]
    pub out: PathBuf,
    /// Output format.
    #[arg(long, value_enum, default_value = "csv")]
    pub format: Format,
    /// Integration step (µs), in [1, 20000] (and at most 10^7 rows kept).
    #[arg(long, default_value_t = 1000, value_parser = clap::value_parser!(u64).range(1..=20_000))]
    pub step_us: u64,
    /// Keep one row every N integration steps, N in [1, 1000000].
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..=1_000_000))]
    pub output_every: u32,
    /// Initial knee flexion (degrees), in [0, 180]; default: the model's rest angle.
    #[arg(long, value_parser = closed(0.0, 180.0))]
    pub initial_angle_deg: Option<f64>,
    /// Also write the run as an MCAP recording (/knee/state, /muscle/<name>/state).
    #[arg(long, value_name = "FILE.mcap")]
    pub record: Option<PathBuf>,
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
        /// Print the result as JSON on standard output.
        #[arg(long)]
        json: bool,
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
        /// The player's tick (µs), in [1, 100000].
        #[arg(long, default_value_t = 1000, value_parser = clap::value_parser!(u32).range(1..=100_000))]
        tick_us: u32,
        /// Also write the run as an MCAP recording (/stim/pulses, /safety/events).
        #[arg(long, value_name = "FILE.mcap")]
        record: Option<PathBuf>,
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

/// `myostim muscle …`
#[derive(Debug, Subcommand)]
pub enum MuscleCommand {
    /// Simulate a Thelen 2003 muscle (as OpenSim 4.6 computes it) over a CSV history.
    ///
    /// Input columns: t_s, activation (or excitation with --drive excitation),
    /// mtu_length_m, and optionally mtu_velocity_m_s (else differentiated from the
    /// lengths). Output columns: t_s, activation, mtu_length_m, mtu_velocity_m_s,
    /// fiber_length_m, fiber_velocity_m_s, pennation_angle_rad, tendon_length_m,
    /// tendon_force_N, active_fiber_force_N, passive_fiber_force_N.
    #[command(after_help = EXIT_CODES)]
    Simulate(MuscleSimulateArgs),
    /// The force of a Ding-family model under a pulse train (CSV in and out).
    ///
    /// Input columns: t_s (pulse times), plus pulse_width_us (ding2007) or
    /// intensity_mA (hmed2018). Output columns: t_s, force_N, cn, a_N_per_s, tau1_s, km.
    #[command(after_help = EXIT_CODES)]
    Ding(DingArgs),
}

/// The tendon model.
#[derive(Debug, Clone, Copy, ValueEnum, PartialEq, Eq)]
pub enum TendonKind {
    /// Elastic tendon (the fibre length is a state).
    Compliant,
    /// Inextensible tendon.
    Rigid,
}

/// What the input's drive column is.
#[derive(Debug, Clone, Copy, ValueEnum, PartialEq, Eq)]
pub enum DriveKind {
    /// The activation, imposed (column `activation`).
    Activation,
    /// The excitation; OpenSim's first-order activation dynamics (column `excitation`).
    Excitation,
}

/// `myostim muscle simulate …`
#[derive(Debug, clap::Args)]
pub struct MuscleSimulateArgs {
    /// The input history (CSV).
    #[arg(long)]
    pub input: PathBuf,
    /// Where to write the result (CSV, written atomically).
    #[arg(long)]
    pub out: PathBuf,
    /// Maximal isometric force (N), in [0.1, 100000].
    #[arg(long, value_parser = closed(0.1, 1.0e5))]
    pub max_isometric_force_n: f64,
    /// Optimal fibre length (m), in [0.001, 2].
    #[arg(long, value_parser = closed(0.001, 2.0))]
    pub optimal_fiber_length_m: f64,
    /// Tendon slack length (m), in [0.001, 3].
    #[arg(long, value_parser = closed(0.001, 3.0))]
    pub tendon_slack_length_m: f64,
    /// Pennation angle at the optimal fibre length (rad), in [0, 1.5] (and at most the
    /// maximum pennation angle).
    #[arg(long, default_value_t = 0.0, value_parser = closed(0.0, 1.5))]
    pub pennation_angle_rad: f64,
    /// Tendon model.
    #[arg(long, value_enum, default_value = "compliant")]
    pub tendon: TendonKind,
    /// What the drive column is.
    #[arg(long, value_enum, default_value = "activation")]
    pub drive: DriveKind,
    /// Another Thelen parameter, NAME=VALUE (OpenSim's names and units, e.g.
    /// flen=1.8, max_contraction_velocity=8); repeatable.
    #[arg(long = "set", value_name = "NAME=VALUE")]
    pub overrides: Vec<String>,
    /// Largest integration substep (s), in [0.000001, 0.1] (and at most 10^9 substeps
    /// over the input); default 0.0001.
    #[arg(long, value_parser = closed(1e-6, 0.1))]
    pub max_substep_s: Option<f64>,
}

/// Ding-family model names.
#[derive(Debug, Clone, Copy, ValueEnum, PartialEq, Eq)]
pub enum DingKind {
    /// Ding 2003 (pulse times).
    Ding2003,
    /// Ding 2007 (pulse width).
    Ding2007,
    /// Hmed 2018 (intensity).
    Hmed2018,
}

/// `myostim muscle ding …`
#[derive(Debug, clap::Args)]
pub struct DingArgs {
    /// The pulses (CSV).
    #[arg(long)]
    pub pulses: PathBuf,
    /// Where to write the force (CSV, written atomically).
    #[arg(long)]
    pub out: PathBuf,
    /// Which model.
    #[arg(long, value_enum, default_value = "ding2003")]
    pub model: DingKind,
    /// Include fatigue (A, τ1, Km vary).
    #[arg(long)]
    pub fatigue: bool,
    /// Simulated duration (s), in (0, 86400] (and at most 10^7 output times).
    #[arg(long, value_parser = above(0.0, 86_400.0))]
    pub duration_s: f64,
    /// Output interval (s), in [0.000001, 1], at most the duration.
    #[arg(long, default_value_t = 0.001, value_parser = closed(1e-6, 1.0))]
    pub dt_s: f64,
}

/// `myostim invert …`
#[derive(Debug, clap::Args)]
#[command(after_help = EXIT_CODES)]
pub struct InvertArgs {
    /// The activation history (CSV).
    #[arg(long)]
    pub input: PathBuf,
    /// Where to write the stimulus profile (CSV, written atomically).
    #[arg(long)]
    pub out: PathBuf,
    /// Modulate the intensity at this fixed frequency (Hz), in (0, 200] (and within
    /// --limits).
    #[arg(
        long,
        conflicts_with = "intensity",
        required_unless_present = "intensity",
        value_parser = above(0.0, 200.0)
    )]
    pub frequency_hz: Option<f64>,
    /// Modulate the frequency at this fixed intensity (mA, or µs with --unit us), in
    /// (0, 420], and at most 130 mA, 420 µs and --limits.
    #[arg(long, value_parser = above(0.0, 420.0))]
    pub intensity: Option<f64>,
    /// The highest frequency allowed when the frequency is modulated (Hz), in (0, 200].
    #[arg(long, default_value_t = 100.0, value_parser = above(0.0, 200.0))]
    pub max_frequency_hz: f64,
    /// Stimulation limits (TOML): the profile stays within the strictest channel's
    /// amplitude, pulse width and frequency (and always within 130 mA, 420 µs, 200 Hz);
    /// samples held to the ceiling are flagged in the `limited` column.
    #[arg(long)]
    pub limits: Option<PathBuf>,
    /// The intensity's unit: amplitude (mA) or pulse width (us).
    #[arg(long, value_enum, default_value = "ma")]
    pub unit: IntensityUnit,
    /// Recruitment threshold Uthr (mA or µs), in [0, 1000].
    #[arg(long, default_value_t = 20.0, value_parser = closed(0.0, 1000.0))]
    pub threshold: f64,
    /// Recruitment saturation Usat (mA or µs), in (0, 1000], above the threshold; a
    /// stimulus above the stimulator's ceiling is held to it and flagged.
    #[arg(long, default_value_t = 60.0, value_parser = above(0.0, 1000.0))]
    pub saturation: f64,
    /// Critical fusion frequency fCF (Hz), where Sf = 1, in (0, 500].
    #[arg(long, default_value_t = 30.0, value_parser = above(0.0, 500.0))]
    pub fusion_frequency_hz: f64,
    /// a2 = Fmax/F_CF (dimensionless), in (1, 100].
    #[arg(long, default_value_t = 2.5, value_parser = above(1.0, 100.0))]
    pub a2: f64,
    /// Watanabe's R (Hz), in (0, 500].
    #[arg(long, default_value_t = 15.0, value_parser = above(0.0, 500.0))]
    pub r_hz: f64,
    /// Excitation time constant Te (s), in (0, 10].
    #[arg(long, default_value_t = 0.025, value_parser = above(0.0, 10.0))]
    pub te_s: f64,
    /// Activation rise time constant Trise (s), in (0, 10].
    #[arg(long, default_value_t = 0.015, value_parser = above(0.0, 10.0))]
    pub t_rise_s: f64,
    /// Activation fall time constant Tfall (s), in (0, 10].
    #[arg(long, default_value_t = 0.050, value_parser = above(0.0, 10.0))]
    pub t_fall_s: f64,
    /// Half-width of the moving average applied before differentiating (samples), in
    /// [0, 100000].
    #[arg(long, default_value_t = 0, value_parser = RangedU64ValueParser::<usize>::new().range(0..=100_000))]
    pub smoothing: usize,
    /// Print the reach summary as JSON on standard output.
    #[arg(long)]
    pub json: bool,
}

/// The unit of the modulated (or fixed) intensity.
#[derive(Debug, Clone, Copy, ValueEnum, PartialEq, Eq)]
pub enum IntensityUnit {
    /// Amplitude (mA).
    Ma,
    /// Pulse width (µs).
    Us,
}

/// `myostim identify …` (protocol folder layout and CSV formats: docs/identification.md).
#[derive(Debug, Subcommand)]
pub enum IdentifyCommand {
    /// (a) Quadriceps length at extension and moment arm from geometry.csv.
    #[command(after_help = EXIT_CODES)]
    Geometry(IdentifyArgs),
    /// (b) K and rest angle from passive_static.csv, J and B from pendulum.csv.
    #[command(after_help = EXIT_CODES)]
    Passive(IdentifyArgs),
    /// (c) Force–length shape b and MTU rest length from force_length.csv.
    #[command(after_help = EXIT_CODES)]
    ForceLength(IdentifyArgs),
    /// (d) Recruitment slope c2 and inflexion c3 from recruitment.csv.
    #[command(after_help = EXIT_CODES)]
    Recruitment(IdentifyArgs),
    /// (e) Fcm, Kcm, Uc, Ur from the dynamic trial dynamic.csv.
    #[command(after_help = EXIT_CODES)]
    Mechanical(IdentifyArgs),
    /// (f) Fcm alone from dynamic_repeat.csv, the dynamic trial in a later session.
    #[command(after_help = EXIT_CODES)]
    FcmUpdate(IdentifyArgs),
    /// (a)–(e) in order, then (c)–(e) again with the updated dynamics.
    #[command(after_help = EXIT_CODES)]
    All(IdentifyArgs),
    /// Write every trial of the protocol, simulated from a known model.
    #[command(after_help = EXIT_CODES)]
    SimulateProtocol(SimulateProtocolArgs),
}

/// Arguments of an identification step.
#[derive(Debug, clap::Args)]
pub struct IdentifyArgs {
    /// The protocol folder (one CSV file per trial).
    #[arg(long)]
    pub data: PathBuf,
    /// The starting model (TOML file, or `default`): parameters a step does not
    /// identify are kept from it.
    #[arg(long, default_value = "default")]
    pub model: String,
    /// Where to write the identified model (TOML, written atomically).
    #[arg(long)]
    pub out: PathBuf,
    /// Where to write the report (JSON: per step the estimates, residual, NRMSD).
    #[arg(long)]
    pub report: Option<PathBuf>,
}

/// Noise presets of a simulated protocol.
#[derive(Debug, Clone, Copy, ValueEnum, PartialEq, Eq)]
pub enum NoisePreset {
    /// No noise.
    None,
    /// Goniometer 0.5°, static torque 0.5 N·m, isometric plateau 0.2 N·m, length 1 mm.
    Realistic,
}

/// `myostim identify simulate-protocol …`
#[derive(Debug, clap::Args)]
pub struct SimulateProtocolArgs {
    /// The known model (TOML file, or `default`).
    #[arg(long, default_value = "default")]
    pub model: String,
    /// Measurement noise preset.
    #[arg(long, value_enum, default_value = "none")]
    pub noise: NoisePreset,
    /// Override the preset's goniometer noise (degrees, standard deviation), in [0, 10].
    #[arg(long, value_parser = closed(0.0, 10.0))]
    pub angle_noise_deg: Option<f64>,
    /// Override the preset's static torque noise (N·m, standard deviation), in [0, 50].
    #[arg(long, value_parser = closed(0.0, 50.0))]
    pub torque_noise_n_m: Option<f64>,
    /// Override the preset's isometric plateau torque noise (N·m, standard deviation),
    /// in [0, 50].
    #[arg(long, value_parser = closed(0.0, 50.0))]
    pub plateau_noise_n_m: Option<f64>,
    /// Override the preset's length noise (m, standard deviation), in [0, 0.05].
    #[arg(long, value_parser = closed(0.0, 0.05))]
    pub length_noise_m: Option<f64>,
    /// Seed of the noise (the same seed writes the same files), in
    /// [0, 18446744073709551615].
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Fcm of the later session (dynamic_repeat.csv) as a fraction of the model's, in
    /// (0, 2].
    #[arg(long, default_value_t = 0.75, value_parser = above(0.0, 2.0))]
    pub later_fcm_factor: f64,
    /// The folder to write the trials into: new, or holding only trial files, which the
    /// run replaces whole.
    #[arg(long)]
    pub out: PathBuf,
}
/// The load-sharing cost (paper 3 eqs. 6–9).
#[derive(Debug, Clone, Copy, ValueEnum, PartialEq, Eq)]
pub enum CostKind {
    /// Forces over F0, torques over To,max (quadratic).
    Cf1,
    /// Muscle and motor powers (quadratic).
    Cf2,
    /// Forces over the cycle's largest capacity, torques over To,max (quadratic).
    Cf3,
    /// The largest normalised effort (minimax LP).
    Cf4,
}

/// How the muscle force depends on the activation.
#[derive(Debug, Clone, Copy, ValueEnum, PartialEq, Eq)]
pub enum ForceModelKind {
    /// F = a·f* (f* at full activation, passive part included; paper 3).
    Scaled,
    /// F = a·F_active + F_passive (the passive force unscaled).
    Strict,
}

/// The fatigue law.
#[derive(Debug, Clone, Copy, ValueEnum, PartialEq, Eq)]
pub enum FatigueKind {
    /// ψ(t) = exp(−C1·t − C2) + C3 (paper 3 eq. 18).
    Exponential,
    /// Riener-type ψ̇ driven by each muscle's activation (paper 3 eq. 19).
    Riener,
}

#[derive(Debug, clap::Args)]
#[command(after_help = COACTUATE_HELP)]
pub struct CoactuateArgs {
    /// The dataset directory (CSV layout of data/gait2392_walk: gait_cycle.csv,
    /// muscles.csv, muscle_kinematics.csv).
    #[arg(long)]
    pub data: PathBuf,
    /// Where to write the outputs (a directory: new, or holding only the files listed
    /// below, which the run replaces whole).
    #[arg(long)]
    pub out: PathBuf,
    /// The cost.
    #[arg(long, value_enum, default_value = "cf1")]
    pub cost: CostKind,
    /// Weight δ of the muscle term (dimensionless; unused by cf4), in [0, 1].
    #[arg(long, default_value_t = 0.5, value_parser = closed(0.0, 1.0))]
    pub delta: f64,
    /// Largest orthosis torque per joint, hip,knee,ankle (N·m; 0 = no motor there), each
    /// in [0, 10000].
    #[arg(long, value_delimiter = ',', num_args = 3, default_value = "80,80,80", allow_negative_numbers = true, value_parser = closed(0.0, 10_000.0))]
    pub orthosis_max: Vec<f64>,
    /// Another muscles table (muscles.csv layout), e.g. the 43-muscle one.
    #[arg(long)]
    pub muscles: Option<PathBuf>,
    /// The kinematics that go with --muscles (default: X_muscle_kinematics.csv beside
    /// X_muscles.csv).
    #[arg(long)]
    pub kinematics: Option<PathBuf>,
    /// Let the orthosis torque oppose the net moment (default: same sign).
    #[arg(long)]
    pub no_assist: bool,
    /// The muscle force model.
    #[arg(long, value_enum, default_value = "scaled")]
    pub force_model: ForceModelKind,
    /// Repeat the cycle under fatigue (instead of one unfatigued cycle).
    #[arg(long, value_enum)]
    pub fatigue: Option<FatigueKind>,
    /// Duration of the fatigue run (s), in (0, 86400].
    #[arg(long, default_value_t = 180.0, requires = "fatigue", value_parser = above(0.0, 86_400.0))]
    pub duration: f64,
    /// FES: modulate the intensity at this fixed frequency (Hz), in (0, 200] (and
    /// within --limits) [default 30 Hz].
    #[arg(long, conflicts_with = "intensity", value_parser = above(0.0, 200.0))]
    pub frequency_hz: Option<f64>,
    /// FES: modulate the frequency at this fixed intensity (mA), in (0, 130] (and
    /// within --limits).
    #[arg(long, value_parser = above(0.0, 130.0))]
    pub intensity: Option<f64>,
    /// FES: the highest frequency allowed when the frequency is modulated (Hz), in
    /// (0, 200].
    #[arg(long, default_value_t = 100.0, value_parser = above(0.0, 200.0))]
    pub max_frequency_hz: f64,
    /// FES: recruitment threshold, the same for every muscle (mA), in [0, 1000].
    #[arg(long, default_value_t = 20.0, value_parser = closed(0.0, 1000.0))]
    pub threshold: f64,
    /// FES: recruitment saturation, the same for every muscle (mA), in (0, 1000]; a
    /// profile above the stimulator's ceiling is held to it and counted.
    #[arg(long, default_value_t = 60.0, value_parser = above(0.0, 1000.0))]
    pub saturation: f64,
    /// FES: stimulation limits (TOML); the profiles stay within the strictest channel's
    /// amplitude and frequency (and always within 130 mA, 200 Hz); the samples held to
    /// the ceiling are counted per muscle (summary `fes_limited`).
    #[arg(long)]
    pub limits: Option<PathBuf>,
    /// Exit with code 1, writing nothing, if any frame has no solution.
    #[arg(long)]
    pub fail_on_infeasible: bool,
    /// Read the gait cycle and muscle kinematics from OpenSim files in this directory
    /// instead (inverse_dynamics.sto, coordinates.sto, MuscleAnalysis_Length.sto,
    /// MuscleAnalysis_MomentArm_<joint>.sto; optional speeds.sto,
    /// MuscleAnalysis_LengtheningSpeed.sto, else central differences); the muscles'
    /// parameters still come from --muscles or DATA/muscles.csv.
    #[arg(long, value_name = "DIR", conflicts_with = "kinematics")]
    pub sto: Option<PathBuf>,
    /// Also write an MCAP recording (/coactuation/frame, /muscle/<name>/state).
    #[arg(long, value_name = "FILE.mcap")]
    pub record: Option<PathBuf>,
    /// Print the summary JSON on standard output.
    #[arg(long)]
    pub json: bool,
}

/// Extra help of `myostim coactuate`.
pub const COACTUATE_HELP: &str = "\
Outputs (CSV; frames without a solution have status 2 = infeasible or 3 = failed and
empty value fields):
  one cycle:  activations.csv, forces.csv, orthosis.csv, max_force.csv, fes.csv,
              summary.json; OpenSim activations.sto, fes.sto
  --fatigue:  fatigue_cycles.csv, fatigue_activations.csv, fatigue_psi.csv,
              fatigue_orthosis.csv, fatigue_fes.csv, fatigue_summary.json;
              OpenSim fatigue_activations.sto, fatigue_fes.sto

The directory --out is filled as a temporary sibling and renamed whole; an existing
one is replaced only if it holds nothing but the files above.

Exit codes:
  0  success (frames that nothing can meet are reported, not an error, unless
     --fail-on-infeasible); everything written
  1  the command failed (unreadable or malformed dataset, invalid option, refused
     output), or --fail-on-infeasible and a frame has no solution; the message names
     the problem and where, and nothing is written (neither --out nor --record)
  2  the command line itself is wrong";
