//! Simulation runs of the knee model, collected as columns with unit-carrying names.

use std::io::Write;

use myostim_core::knee::{self, KneeOutput, KneeParams, MuscleInputs, SimConfig, SimStats};
use myostim_core::units::Micros;
use myostim_core::Real;

use crate::bounds::Interval;
use crate::pattern::StimPattern;
use crate::{Error, Result};

/// The muscles of the knee model, by the names patterns use.
pub const KNEE_MUSCLES: [&str; 2] = ["quadriceps", "hamstrings"];

/// Settings of a run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimOptions {
    /// Integration step (µs).
    pub step_us: u64,
    /// Keep one output row every this many steps (the first and last rows are always kept).
    pub output_every: u32,
    /// Initial knee flexion (degrees); `None`: the model's rest angle.
    pub initial_angle_deg: Option<f64>,
}

impl Default for SimOptions {
    fn default() -> Self {
        SimOptions {
            step_us: 1000,
            output_every: 1,
            initial_angle_deg: None,
        }
    }
}

/// The time series of one muscle.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct MuscleSeries {
    /// Force (N).
    pub force_n: Vec<f64>,
    /// Recruitment commanded by the pattern (fraction of fibres).
    pub recruitment: Vec<f64>,
    /// Torque about the knee (N·m).
    pub torque_n_m: Vec<f64>,
    /// Chemical control Πc (0–1).
    pub pi_c: Vec<f64>,
    /// CE stiffness (N/m).
    pub stiffness_n_per_m: Vec<f64>,
    /// CE strain (dimensionless).
    pub ce_strain: Vec<f64>,
}

/// A simulated knee trajectory.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Trajectory {
    /// Time (s).
    pub t_s: Vec<f64>,
    /// Knee flexion (degrees; 0 = full extension).
    pub knee_flexion_deg: Vec<f64>,
    /// Knee flexion velocity (degrees/s).
    pub knee_velocity_deg_s: Vec<f64>,
    /// The quadriceps.
    pub quadriceps: MuscleSeries,
    /// The hamstrings.
    pub hamstrings: MuscleSeries,
    /// The run's counters.
    pub stats: SimStats,
}

impl MuscleSeries {
    fn push<T: Real>(&mut self, m: &knee::MuscleOutput<T>) {
        self.force_n.push(m.force.to_f64());
        self.recruitment.push(m.recruitment.to_f64());
        self.torque_n_m.push(m.torque.to_f64());
        self.pi_c.push(m.pi_c.to_f64());
        self.stiffness_n_per_m.push(m.stiffness.to_f64());
        self.ce_strain.push(m.ce_strain.to_f64());
    }
}

impl Trajectory {
    fn push<T: Real>(&mut self, o: &KneeOutput<T>) {
        self.t_s.push(o.t.as_seconds_f64());
        self.knee_flexion_deg.push(o.theta.to_f64().to_degrees());
        self.knee_velocity_deg_s
            .push(o.theta_dot.to_f64().to_degrees());
        self.quadriceps.push(&o.quadriceps);
        self.hamstrings.push(&o.hamstrings);
    }

    /// The columns in output order, each with its unit-carrying name.
    pub fn columns(&self) -> Vec<(String, &[f64])> {
        let mut cols: Vec<(String, &[f64])> = vec![
            ("t_s".into(), &self.t_s),
            ("knee_flexion_deg".into(), &self.knee_flexion_deg),
            ("knee_velocity_deg_s".into(), &self.knee_velocity_deg_s),
        ];
        for (name, m) in [
            ("quadriceps", &self.quadriceps),
            ("hamstrings", &self.hamstrings),
        ] {
            cols.push((format!("{name}_force_N"), &m.force_n));
            cols.push((format!("{name}_recruitment"), &m.recruitment));
            cols.push((format!("{name}_torque_N_m"), &m.torque_n_m));
            cols.push((format!("{name}_pi_c"), &m.pi_c));
            cols.push((format!("{name}_stiffness_N_per_m"), &m.stiffness_n_per_m));
            cols.push((format!("{name}_ce_strain"), &m.ce_strain));
        }
        cols
    }

    /// Writes the trajectory as CSV: one header line of unit-carrying names, then one
    /// row per output instant (shortest round-trip decimal form of each `f64`).
    pub fn write_csv(&self, w: &mut dyn Write) -> std::io::Result<()> {
        let cols = self.columns();
        let header: Vec<&str> = cols.iter().map(|(n, _)| n.as_str()).collect();
        writeln!(w, "{}", header.join(","))?;
        for i in 0..self.t_s.len() {
            let mut first = true;
            for (_, c) in &cols {
                if !first {
                    w.write_all(b",")?;
                }
                first = false;
                write!(w, "{}", c[i])?;
            }
            w.write_all(b"\n")?;
        }
        Ok(())
    }

    /// The trajectory as a JSON object: `columns` (name → array), `summary`, `stats`.
    pub fn to_json(&self) -> serde_json::Value {
        let mut columns = serde_json::Map::new();
        for (name, c) in self.columns() {
            columns.insert(name, serde_json::json!(c));
        }
        serde_json::json!({
            "columns": columns,
            "summary": self.summary().to_json(),
            "stats": stats_json(&self.stats),
        })
    }

    /// Key figures of the run.
    pub fn summary(&self) -> Summary {
        let mut s = Summary {
            duration_s: self.t_s.last().copied().unwrap_or(0.0),
            final_angle_deg: self.knee_flexion_deg.last().copied().unwrap_or(f64::NAN),
            min_angle_deg: f64::INFINITY,
            t_min_angle_s: 0.0,
            max_angle_deg: f64::NEG_INFINITY,
            peak_quadriceps_force_n: 0.0,
            peak_hamstrings_force_n: 0.0,
        };
        for (i, &a) in self.knee_flexion_deg.iter().enumerate() {
            if a < s.min_angle_deg {
                s.min_angle_deg = a;
                s.t_min_angle_s = self.t_s[i];
            }
            s.max_angle_deg = s.max_angle_deg.max(a);
        }
        s.peak_quadriceps_force_n = self.quadriceps.force_n.iter().copied().fold(0.0, f64::max);
        s.peak_hamstrings_force_n = self.hamstrings.force_n.iter().copied().fold(0.0, f64::max);
        s
    }

    /// Knee flexion (degrees) at time `t_s`, linearly interpolated between rows.
    pub fn angle_at(&self, t_s: f64) -> Option<f64> {
        let i = self.t_s.partition_point(|&t| t < t_s);
        if i == 0 {
            return self
                .knee_flexion_deg
                .first()
                .copied()
                .filter(|_| self.t_s[0] == t_s);
        }
        let (t0, t1) = (self.t_s[i - 1], *self.t_s.get(i)?);
        let (a0, a1) = (self.knee_flexion_deg[i - 1], self.knee_flexion_deg[i]);
        Some(a0 + (a1 - a0) * (t_s - t0) / (t1 - t0))
    }
}

fn stats_json(s: &SimStats) -> serde_json::Value {
    serde_json::json!({
        "steps": s.steps,
        "substeps": s.substeps,
        "pulses": s.pulses,
        "denominator_guards": s.denominator_guards,
        "slack_resets": s.slack_resets,
    })
}

/// Key figures of a trajectory.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Summary {
    /// Simulated duration (s).
    pub duration_s: f64,
    /// Knee flexion at the end (degrees).
    pub final_angle_deg: f64,
    /// Smallest flexion reached, i.e. the most extended (degrees).
    pub min_angle_deg: f64,
    /// When it was reached (s).
    pub t_min_angle_s: f64,
    /// Largest flexion reached (degrees).
    pub max_angle_deg: f64,
    /// Peak quadriceps force (N).
    pub peak_quadriceps_force_n: f64,
    /// Peak hamstrings force (N).
    pub peak_hamstrings_force_n: f64,
}

impl Summary {
    /// As a JSON object with unit-carrying keys.
    pub fn to_json(&self) -> serde_json::Value {
        serde_json::json!({
            "duration_s": self.duration_s,
            "final_angle_deg": self.final_angle_deg,
            "min_angle_deg": self.min_angle_deg,
            "t_min_angle_s": self.t_min_angle_s,
            "max_angle_deg": self.max_angle_deg,
            "peak_quadriceps_force_N": self.peak_quadriceps_force_n,
            "peak_hamstrings_force_N": self.peak_hamstrings_force_n,
        })
    }
}

/// Maps the pattern's channels onto the knee's muscles; a channel for any other
/// muscle is an error (the knee model would silently ignore it otherwise).
pub fn knee_inputs(pattern: &StimPattern) -> Result<MuscleInputs> {
    for c in &pattern.channels {
        if !KNEE_MUSCLES.contains(&c.muscle.as_str()) {
            return Err(Error::PatternValue {
                origin: None,
                message: format!(
                    "channel '{}': the knee model has no such muscle (it has {})",
                    c.muscle,
                    KNEE_MUSCLES.join(", ")
                ),
            });
        }
    }
    Ok(MuscleInputs {
        quadriceps: pattern.channel_of("quadriceps"),
        hamstrings: pattern.channel_of("hamstrings"),
    })
}

/// The range of a knee simulation's duration (s): up to an hour.
pub const DURATION_S: Interval = Interval::above(0.0, 3600.0);

/// The range of a knee simulation's initial flexion (deg): the model's rest-angle range,
/// 0° (full extension) to 180°.
pub const INITIAL_ANGLE_DEG: Interval = Interval::closed(0.0, 180.0);

/// Simulates the knee model in the float type `T` (`f64` on the host, `f32` as on the
/// MCU) for `duration_s` seconds under `pattern`.
///
/// `duration_s` is in [`DURATION_S`], `step_us` in [1, [`knee::MAX_STEP_US`]] µs, the
/// initial angle in [`INITIAL_ANGLE_DEG`] (the range of the model's rest angle), and
/// the run keeps at most [`crate::bounds::MAX_SAMPLES`] rows: each checked before
/// anything is allocated.
pub fn simulate_knee_in<T: Real>(
    params: &KneeParams<f64>,
    pattern: &StimPattern,
    duration_s: f64,
    options: &SimOptions,
) -> Result<Trajectory> {
    DURATION_S.check("duration_s", "s", duration_s)?;
    let duration = match Micros::from_seconds(duration_s) {
        Some(d) if d.0 > 0 => d,
        _ => {
            return Err(Error::Settings(format!(
                "duration {duration_s} s: must be a finite number of seconds above 0"
            )))
        }
    };
    if options.output_every == 0 {
        return Err(Error::Settings("output_every must be at least 1".into()));
    }
    if !(1..=knee::MAX_STEP_US).contains(&options.step_us) {
        return Err(Error::Simulation(knee::SimError::BadStep {
            step_us: options.step_us,
        }));
    }
    let rows = (duration.0 / options.step_us) / u64::from(options.output_every) + 2;
    if rows > crate::bounds::MAX_SAMPLES {
        return Err(Error::Settings(format!(
            "duration_s = {duration_s} with step_us = {} and output_every = {} makes {rows} rows, above the maximum of {}",
            options.step_us,
            options.output_every,
            crate::bounds::MAX_SAMPLES
        )));
    }
    if let Some(a) = options.initial_angle_deg {
        if !a.is_finite() {
            return Err(Error::Settings(format!("initial angle {a}°: not finite")));
        }
        INITIAL_ANGLE_DEG.check("initial angle initial_angle_deg", "deg", a)?;
    }
    let inputs = knee_inputs(pattern)?;
    let params_t: KneeParams<T> = params.cast();
    let initial_angle = match options.initial_angle_deg {
        Some(a) if !a.is_finite() => {
            return Err(Error::Settings(format!("initial angle {a}°: not finite")))
        }
        Some(a) => Some(T::from_f64(a.to_radians())),
        None => None,
    };
    let config = SimConfig {
        step: Micros(options.step_us),
        initial_angle,
        initial_velocity: T::zero(),
    };
    let mut traj = Trajectory::default();
    traj.t_s.reserve(rows as usize);
    // Reported in simulated milliseconds.
    let task = crate::progress::Task::start("simulating", duration.0 / 1000, "ms");
    let stats = pattern
        .with_core(|core| {
            knee::simulate(
                &params_t,
                core,
                inputs,
                &config,
                duration,
                options.output_every,
                |o| {
                    traj.push(o);
                    if task.reported() {
                        if let Some(t) = traj.t_s.last() {
                            task.set((t * 1000.0) as u64);
                        }
                    }
                },
            )
        })
        .map_err(Error::Simulation)?;
    traj.stats = stats;
    Ok(traj)
}

/// Simulates the knee model in `f64`.
pub fn simulate_knee(
    params: &KneeParams<f64>,
    pattern: &StimPattern,
    duration_s: f64,
    options: &SimOptions,
) -> Result<Trajectory> {
    simulate_knee_in::<f64>(params, pattern, duration_s, options)
}

/// A one-channel train whose pulse width ramps up in equal steps, holds, and stops: the
/// demo's and the tests' input.
#[derive(Debug, Clone, PartialEq)]
pub struct Ramp {
    /// The stimulated muscle.
    pub muscle: String,
    /// The pulse width reached at the end of the ramp (µs).
    pub pulse_width_us: f64,
    /// Amplitude (mA).
    pub amplitude_ma: f64,
    /// Frequency (Hz).
    pub frequency_hz: f64,
    /// Duration of the ramp (s).
    pub ramp_s: f64,
    /// Number of equal steps of the ramp (the first is already at width/steps).
    pub ramp_steps: usize,
    /// When the train stops (s).
    pub stop_s: f64,
    /// The pattern's duration (s).
    pub duration_s: f64,
}

impl Ramp {
    /// The demo's train: 20 Hz quadriceps stimulation at 40 mA whose pulse width ramps
    /// in ten 0.1 s steps to 420 µs, holds until 3 s, then stops; 5 s in all.
    pub fn demo() -> Self {
        Ramp {
            muscle: "quadriceps".into(),
            pulse_width_us: 420.0,
            amplitude_ma: 40.0,
            frequency_hz: 20.0,
            ramp_s: 1.0,
            ramp_steps: 10,
            stop_s: 3.0,
            duration_s: 5.0,
        }
    }

    /// The pattern (validated).
    pub fn to_pattern(&self) -> Result<StimPattern> {
        let n = self.ramp_steps.max(1);
        let mut t_s = Vec::with_capacity(n + 1);
        let mut pw = Vec::with_capacity(n + 1);
        for i in 0..n {
            t_s.push(self.ramp_s * i as f64 / n as f64);
            pw.push(self.pulse_width_us * (i + 1) as f64 / n as f64);
        }
        if self.stop_s < self.duration_s {
            t_s.push(self.stop_s);
            pw.push(0.0);
        }
        StimPattern::from_arrays(
            self.duration_s,
            vec![crate::pattern::ChannelArrays {
                muscle: self.muscle.clone(),
                t_s,
                pulse_width_us: pw,
                amplitude_ma: vec![self.amplitude_ma],
                frequency_hz: vec![self.frequency_hz],
                train: Default::default(),
            }],
        )
    }
}
