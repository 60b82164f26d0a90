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
    /// Muscle models: Thelen 2003 (OpenSim 4.6) and the Ding force–fatigue family.
    #[command(subcommand)]
    Muscle(MuscleCommand),
    /// Invert the Hammerstein activation: activation history → excitation → stimulus.
    Invert(InvertArgs),
    /// Share a gait cycle's joint moments between stimulated muscles and orthosis motors
    /// (paper 3), with FES profiles and optionally fatigue.
    Coactuate(CoactuateArgs),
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
    /// Maximal isometric force (N).
    #[arg(long)]
    pub max_isometric_force_n: f64,
    /// Optimal fibre length (m).
    #[arg(long)]
    pub optimal_fiber_length_m: f64,
    /// Tendon slack length (m).
    #[arg(long)]
    pub tendon_slack_length_m: f64,
    /// Pennation angle at the optimal fibre length (rad).
    #[arg(long, default_value_t = 0.0)]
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
    /// Largest integration substep (s).
    #[arg(long)]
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
    /// Simulated duration (s).
    #[arg(long)]
    pub duration_s: f64,
    /// Output interval (s).
    #[arg(long, default_value_t = 0.001)]
    pub dt_s: f64,
}

/// `myostim invert …`
///
/// Input columns: t_s (uniform sampling), activation. Output columns: t_s, activation,
/// excitation, the stimulus (amplitude_mA, pulse_width_us or frequency_Hz), reach
/// (0 reached, −1 below zero: lowest stimulus given, +1 above saturation: saturating
/// stimulus given). Unreachable samples are reported on standard output, not an error.
#[derive(Debug, clap::Args)]
#[command(after_help = EXIT_CODES)]
pub struct InvertArgs {
    /// The activation history (CSV).
    #[arg(long)]
    pub input: PathBuf,
    /// Where to write the stimulus profile (CSV, written atomically).
    #[arg(long)]
    pub out: PathBuf,
    /// Modulate the intensity at this fixed frequency (Hz).
    #[arg(
        long,
        conflicts_with = "intensity",
        required_unless_present = "intensity"
    )]
    pub frequency_hz: Option<f64>,
    /// Modulate the frequency at this fixed intensity (mA, or µs with --unit us).
    #[arg(long)]
    pub intensity: Option<f64>,
    /// The highest frequency allowed when the frequency is modulated (Hz).
    #[arg(long, default_value_t = 100.0)]
    pub max_frequency_hz: f64,
    /// The intensity's unit: amplitude (mA) or pulse width (us).
    #[arg(long, value_enum, default_value = "ma")]
    pub unit: IntensityUnit,
    /// Recruitment threshold Uthr (mA or µs).
    #[arg(long, default_value_t = 20.0)]
    pub threshold: f64,
    /// Recruitment saturation Usat (mA or µs).
    #[arg(long, default_value_t = 60.0)]
    pub saturation: f64,
    /// Critical fusion frequency fCF (Hz), where Sf = 1.
    #[arg(long, default_value_t = 30.0)]
    pub fusion_frequency_hz: f64,
    /// a2 = Fmax/F_CF (dimensionless).
    #[arg(long, default_value_t = 2.5)]
    pub a2: f64,
    /// Watanabe's R (Hz).
    #[arg(long, default_value_t = 15.0)]
    pub r_hz: f64,
    /// Excitation time constant Te (s).
    #[arg(long, default_value_t = 0.025)]
    pub te_s: f64,
    /// Activation rise time constant Trise (s).
    #[arg(long, default_value_t = 0.015)]
    pub t_rise_s: f64,
    /// Activation fall time constant Tfall (s).
    #[arg(long, default_value_t = 0.050)]
    pub t_fall_s: f64,
    /// Half-width of the moving average applied before differentiating (samples).
    #[arg(long, default_value_t = 0)]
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
    /// Where to write the outputs (a directory, created if absent; every file written
    /// atomically).
    #[arg(long)]
    pub out: PathBuf,
    /// The cost.
    #[arg(long, value_enum, default_value = "cf1")]
    pub cost: CostKind,
    /// Weight δ of the muscle term (dimensionless, 0–1; unused by cf4).
    #[arg(long, default_value_t = 0.5)]
    pub delta: f64,
    /// Largest orthosis torque per joint, hip,knee,ankle (N·m; 0 = no motor there).
    #[arg(long, value_delimiter = ',', num_args = 3, default_value = "80,80,80")]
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
    /// Duration of the fatigue run (s).
    #[arg(long, default_value_t = 180.0, requires = "fatigue")]
    pub duration: f64,
    /// FES: modulate the intensity at this fixed frequency (Hz) [default 30 Hz].
    #[arg(long, conflicts_with = "intensity")]
    pub frequency_hz: Option<f64>,
    /// FES: modulate the frequency at this fixed intensity (mA).
    #[arg(long)]
    pub intensity: Option<f64>,
    /// FES: the highest frequency allowed when the frequency is modulated (Hz).
    #[arg(long, default_value_t = 100.0)]
    pub max_frequency_hz: f64,
    /// FES: recruitment threshold, the same for every muscle (mA).
    #[arg(long, default_value_t = 20.0)]
    pub threshold: f64,
    /// FES: recruitment saturation, the same for every muscle (mA).
    #[arg(long, default_value_t = 60.0)]
    pub saturation: f64,
    /// Exit with code 1 (after writing the outputs) if any frame has no solution.
    #[arg(long)]
    pub fail_on_infeasible: bool,
    /// Print the summary JSON on standard output.
    #[arg(long)]
    pub json: bool,
}

/// Extra help of `myostim coactuate`.
pub const COACTUATE_HELP: &str = "\
Outputs (CSV; frames without a solution have status 2 = infeasible or 3 = failed and
empty value fields):
  one cycle:  activations.csv, forces.csv, orthosis.csv, max_force.csv, fes.csv,
              summary.json
  --fatigue:  fatigue_cycles.csv, fatigue_activations.csv, fatigue_psi.csv,
              fatigue_orthosis.csv, fatigue_fes.csv, fatigue_summary.json

Exit codes:
  0  success (frames that nothing can meet are reported, not an error, unless
     --fail-on-infeasible)
  1  the command failed (unreadable or malformed dataset, invalid option); the message
     names the problem and where
  2  the command line itself is wrong";
