//! Optimal stimulation-pattern synthesis (paper 1 §2.2, §2.3.1; docs/models.md M5).
//!
//! Finds the quadriceps and hamstrings pulse-width patterns (n samples per muscle, each
//! held for `t_end/n`, at a fixed frequency and amplitude) that move the knee model as
//! asked with the least muscular effort:
//!
//! | strategy | cost | constraints |
//! |---|---|---|
//! | [`Strategy::Tracking`] (1) | eq. 11 against the quintic from rest to the target | bounds |
//! | [`Strategy::OptimalTrajectory`] (2) | eq. 11 against the eq. 12 optimum | bounds |
//! | [`Strategy::PointToPoint`] (3) | eq. 13 | bounds and eq. 14 |
//! | [`Strategy::QuadTracking`] (§2.3.1) | eq. 18 against the repetitive reference | bounds |
//!
//! with the pulse-width bounds `0 ≤ PW ≤ PWmax` (PWmax ≤ 420 µs, and no more than the
//! model's and the limits' maxima). Eq. 11 is
//! `F = ∫ w_err·(θs − θref)² dt + ∫ w_q·αq² + w_h·αh² dt`, with **θ in degrees and t in
//! seconds** (the paper leaves the units of the error term open): with weighting1
//! (`w_err = w_q = w_h = 1`) an RMS tracking error of 1° over the movement costs as much
//! as holding one muscle fully recruited throughout. The error integral is a sum over
//! the output grid (10 ms by default); the effort integral is exact for the
//! piecewise-constant samples, `Σ (t_end/n)·w·α(PWj)²`.
//!
//! Eq. 14 (strategy 3), angles in degrees: final angle and velocity equal to the target
//! (within `angle_tolerance_deg` and `velocity_tolerance_deg_s`), `θmin ≤ θ ≤ θmax`,
//! `|θ̇| ≤ θ̇max` and one direction of motion (`θ̇·sign(θf − θi) ≥ 0`) every 50 ms
//! (every fifth grid instant); the verified 1 ms trajectory is checked at every row.
//!
//! The solver ([`solver`]) is a Gauss–Newton ℓ1-penalty SQP with a trust region whose
//! QPs Clarabel solves, fed by exact derivatives of the fixed-step simulation (dual
//! numbers through the core model, [`crate::dual`], [`problem`]). The quadriceps
//! samples start from the static inverse of the reference (strategies with one;
//! [`InitialGuess`]), every other sample at 10 % of PWmax, as in the paper (all at 10 %
//! with [`InitialGuess::Fraction`]). The result's pulse widths are rounded to whole
//! µs, as the safety supervisor delivers them (a sample is off, width 0 and no pulse,
//! or at least [`MIN_WIDTH_US`]); the reported trajectory and criteria come from simulating that pattern at
//! 1 ms, and the pattern is checked against the limits and played through the
//! supervisor.

pub mod criteria;
pub mod problem;
pub mod reference;
pub mod report;
pub mod solver;

use myostim_core::knee::KneeParams;
use myostim_core::safety::Limits;

use crate::pattern::{ChannelArrays, StimPattern};
use crate::simulate::{simulate_knee, SimOptions, Trajectory};
use crate::supervise;
use crate::{Error, Result};

pub use criteria::Criteria;
pub use reference::{EnergyOptimal, Reference};
pub use solver::{Iteration, QuasiNewton, Secant, Settings, Status};

use problem::{Plant, FLOOR_BAND};
use solver::Linearization;

/// The synthesis strategies of paper 1.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Strategy {
    /// Strategy 1: track the quintic from rest to the target (eq. 11).
    Tracking,
    /// Strategy 2: track the energy-optimal trajectory of eq. 12 (eq. 11).
    OptimalTrajectory,
    /// Strategy 3: reach the target with the least effort, no reference (eqs. 13–14).
    PointToPoint,
    /// The reduced system of §2.3.1: quadriceps only, hamstrings passive, repetitive
    /// reference (eq. 18).
    QuadTracking,
}

impl Strategy {
    /// Every strategy.
    pub const ALL: [Strategy; 4] = [
        Strategy::Tracking,
        Strategy::OptimalTrajectory,
        Strategy::PointToPoint,
        Strategy::QuadTracking,
    ];

    /// The name used by the CLI and Python.
    pub fn name(self) -> &'static str {
        match self {
            Strategy::Tracking => "tracking",
            Strategy::OptimalTrajectory => "optimal-trajectory",
            Strategy::PointToPoint => "point-to-point",
            Strategy::QuadTracking => "quad-tracking",
        }
    }

    /// Parses a name (`tracking`, `optimal-trajectory`, `point-to-point`,
    /// `quad-tracking`; `_` for `-` accepted).
    pub fn parse(name: &str) -> Result<Self> {
        let n = name.replace('_', "-");
        Strategy::ALL
            .into_iter()
            .find(|s| s.name() == n)
            .ok_or_else(|| {
                Error::Synthesis(format!(
                    "unknown strategy '{name}' (expected one of: {})",
                    Strategy::ALL.map(|s| s.name()).join(", ")
                ))
            })
    }

    /// True when the hamstrings are stimulated.
    pub fn uses_hamstrings(self) -> bool {
        self != Strategy::QuadTracking
    }
}

/// The weights of eq. 11 (dimensionless multipliers of the error term in deg²·s and of
/// the effort terms in s).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Weights {
    /// w_err, on ∫(θs − θref)² dt (θ in degrees).
    pub w_err: f64,
    /// w_q, on ∫αq² dt.
    pub w_q: f64,
    /// w_h, on ∫αh² dt.
    pub w_h: f64,
}

/// Paper 1's weighting1: w_err = w_q = w_h = 1.
pub const WEIGHTING1: Weights = Weights {
    w_err: 1.0,
    w_q: 1.0,
    w_h: 1.0,
};
/// Paper 1's weighting2: w_err = 1, w_q = w_h = 10.
pub const WEIGHTING2: Weights = Weights {
    w_err: 1.0,
    w_q: 10.0,
    w_h: 10.0,
};

impl Default for Weights {
    fn default() -> Self {
        WEIGHTING1
    }
}

impl Weights {
    /// Parses `W_ERR,W_Q,W_H`, `weighting1` or `weighting2`.
    pub fn parse(text: &str) -> Result<Self> {
        match text.trim() {
            "weighting1" => return Ok(WEIGHTING1),
            "weighting2" => return Ok(WEIGHTING2),
            _ => {}
        }
        let parts: Vec<&str> = text.split(',').map(str::trim).collect();
        let bad = || {
            Error::Synthesis(format!(
                "weights '{text}': expected W_ERR,W_Q,W_H (three numbers ≥ 0), weighting1 or weighting2"
            ))
        };
        if parts.len() != 3 {
            return Err(bad());
        }
        let mut v = [0.0; 3];
        for (slot, p) in v.iter_mut().zip(&parts) {
            *slot = p.parse::<f64>().map_err(|_| bad())?;
        }
        let w = Weights {
            w_err: v[0],
            w_q: v[1],
            w_h: v[2],
        };
        w.validate()?;
        Ok(w)
    }

    fn validate(&self) -> Result<()> {
        for (name, v) in [("w_err", self.w_err), ("w_q", self.w_q), ("w_h", self.w_h)] {
            if !v.is_finite() || !(0.0..=1e6).contains(&v) {
                return Err(Error::Synthesis(format!(
                    "weight {name} = {v}: must be a finite number in [0, 1e6]"
                )));
            }
        }
        Ok(())
    }
}

/// The movement asked for (angles: knee flexion in degrees; it starts at the model's
/// rest angle, at rest).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Task {
    /// Target (final) knee flexion θf (degrees); 45 by default. Paper 1 §3.1 moves the
    /// knee to 30°, but the default model's quadriceps holds it at about 39° at most
    /// (420 µs; docs/knee-model.md), so 30° is out of its reach.
    pub final_angle_deg: f64,
    /// Target final velocity (degrees/s); 0 by default.
    pub final_velocity_deg_s: f64,
    /// Lower angle bound θmin of strategy 3 (degrees); `None`: 5° below the lower of
    /// the start and the target.
    pub min_angle_deg: Option<f64>,
    /// Upper angle bound θmax of strategy 3 (degrees); `None`: 5° above the higher.
    pub max_angle_deg: Option<f64>,
    /// Speed bound θ̇max of strategy 3 (degrees/s); 150 by default.
    pub max_speed_deg_s: f64,
    /// Tolerance on the angle constraints (degrees); 0.5 by default.
    pub angle_tolerance_deg: f64,
    /// Tolerance on the velocity constraints (degrees/s); 2 by default.
    pub velocity_tolerance_deg_s: f64,
}

impl Default for Task {
    fn default() -> Self {
        Task {
            final_angle_deg: 45.0,
            final_velocity_deg_s: 0.0,
            min_angle_deg: None,
            max_angle_deg: None,
            max_speed_deg_s: 150.0,
            angle_tolerance_deg: 0.5,
            velocity_tolerance_deg_s: 2.0,
        }
    }
}

/// The repetitive reference of the quadriceps-only strategy.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Repetitive {
    /// The most extended angle of each cycle (degrees); 50 by default.
    pub peak_angle_deg: f64,
    /// Extension–flexion cycles over the duration; 2 by default.
    pub cycles: usize,
}

impl Default for Repetitive {
    fn default() -> Self {
        Repetitive {
            peak_angle_deg: 50.0,
            cycles: 2,
        }
    }
}

/// Everything a synthesis needs besides the model.
#[derive(Debug, Clone, PartialEq)]
pub struct SynthesisOptions {
    /// The strategy.
    pub strategy: Strategy,
    /// The weights of eqs. 11, 13 and 18.
    pub weights: Weights,
    /// Samples per muscle, n (20 in the paper).
    pub n_samples: usize,
    /// Movement duration t_end (s).
    pub duration_s: f64,
    /// Stimulation frequency (Hz); 20 in the paper.
    pub frequency_hz: f64,
    /// Stimulation amplitude (mA), fixed (paper 1 modulates the width only).
    pub amplitude_ma: f64,
    /// PWmax (µs); `None`: the smaller of each muscle's model PWmax and the limits'
    /// maximum phase width. A larger value is an error.
    pub pw_max_us: Option<f64>,
    /// The initial guess as a fraction of PWmax (0.1 in the paper): every width with
    /// [`InitialGuess::Fraction`], the hamstrings' with [`InitialGuess::StaticInverse`].
    pub initial_fraction: f64,
    /// How the widths are initialised.
    pub initial_guess: InitialGuess,
    /// The movement (target, strategy 3's constraints).
    pub task: Task,
    /// The repetitive reference of [`Strategy::QuadTracking`].
    pub repetitive: Repetitive,
    /// Output grid of the error integral and the path constraints (ms).
    pub grid_ms: u32,
    /// Solver settings.
    pub solver: Settings,
    /// The stimulation limits the pattern must respect.
    pub limits: Limits,
}

impl Default for SynthesisOptions {
    fn default() -> Self {
        SynthesisOptions {
            strategy: Strategy::Tracking,
            weights: WEIGHTING1,
            n_samples: 20,
            duration_s: 5.0,
            frequency_hz: 20.0,
            amplitude_ma: 40.0,
            pw_max_us: None,
            initial_fraction: 0.1,
            initial_guess: InitialGuess::StaticInverse,
            task: Task::default(),
            repetitive: Repetitive::default(),
            grid_ms: 10,
            solver: Settings::default(),
            limits: Limits::default(),
        }
    }
}

/// How the solver's widths are initialised.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum InitialGuess {
    /// Every width at `initial_fraction` of PWmax (paper 1: 10 %).
    Fraction,
    /// The quadriceps' width of each sample from the static inverse of the reference
    /// (strategies with a reference; strategy 3 starts as `Fraction`: from this start
    /// it took some 200 iterations to a 3 % higher cost): the width whose constant train
    /// holds the knee, at rest, at the reference's angle at the sample's end (from a
    /// table of held angles of constant trains at 9 widths, 0 to PWmax, interpolated
    /// linearly); the hamstrings' at `initial_fraction` of PWmax.
    StaticInverse,
}

/// What the supervisor did with the pattern.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct SupervisorCheck {
    /// Pulses delivered.
    pub pulses: usize,
    /// Pulses changed (clamped or rate-limited), by count of events.
    pub clamps: usize,
    /// Pulses refused and faults (0 for a pattern that passes).
    pub refusals: usize,
}

/// The result of a synthesis.
#[derive(Debug, Clone)]
pub struct Synthesis {
    /// The strategy used.
    pub strategy: Strategy,
    /// The weights used.
    pub weights: Weights,
    /// The synthesised pattern (validated against the limits).
    pub pattern: StimPattern,
    /// Its simulation at 1 ms.
    pub trajectory: Trajectory,
    /// The reference on the trajectory's times (strategies 1, 2 and quad-tracking).
    pub reference: Option<Reference>,
    /// The criteria of the simulated movement.
    pub criteria: Criteria,
    /// How the solver ended.
    pub status: Status,
    /// Solver iterations.
    pub iterations: usize,
    /// The solver's final cost (eq. 11, 13 or 18 on its grid; deg²·s + s).
    pub cost: f64,
    /// The largest constraint violation at the solver's end, in tolerances (≤ 1: met).
    pub violation: f64,
    /// Simulations run: (with derivatives, without).
    pub evaluations: (usize, usize),
    /// Wall time in Clarabel's QPs (s), of the whole synthesis.
    pub qp_seconds: f64,
    /// The pulse widths per sample (µs): quadriceps, then hamstrings (empty when not
    /// stimulated).
    pub pulse_widths_us: [Vec<f64>; 2],
    /// PWmax of each muscle (µs).
    pub pw_max_us: [f64; 2],
    /// Every iteration.
    pub history: Vec<Iteration>,
    /// The supervisor's verdict on the pattern.
    pub supervisor: SupervisorCheck,
    /// Strategy 3: whether the simulated pattern meets eq. 14 within the tolerances.
    pub end_conditions_met: Option<bool>,
    /// Strategy 2: the reference's optimisation.
    pub energy_optimal: Option<EnergyOptimal>,
    /// The zero-width polish: its candidate and which one was kept (`None` when no
    /// width rested on its lower bound).
    pub polish: Option<Polish>,
}

/// The zero-width polish of a synthesis ([`synthesize`]): the first solve, every
/// sample not off (each at least [`MIN_WIDTH_US`]), against the polished solve, the
/// samples whose widths rested on that floor fixed off (no pulses).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Polish {
    /// The first solve's cost and largest constraint violation (in tolerances).
    pub first: (f64, f64),
    /// The polished solve's cost and largest constraint violation (in tolerances).
    pub polished: (f64, f64),
    /// Samples (of all muscles) the polished solve has off.
    pub samples_off: usize,
    /// Whether the polished solve was kept (else the first).
    pub kept_polished: bool,
}

/// Checks the options; every problem names the setting and its allowed range.
fn check(params: &KneeParams<f64>, o: &SynthesisOptions) -> Result<()> {
    let bad = |m: String| Err(Error::Synthesis(m));
    if !o.duration_s.is_finite() || o.duration_s <= 0.0 || o.duration_s > 60.0 {
        return bad(format!(
            "duration_s = {}: must be a number of seconds in (0, 60]",
            o.duration_s
        ));
    }
    if !o.frequency_hz.is_finite() || o.frequency_hz <= 0.0 || o.frequency_hz > 100.0 {
        return bad(format!(
            "frequency_Hz = {}: must be in (0, 100]",
            o.frequency_hz
        ));
    }
    if o.n_samples == 0 || o.n_samples > 500 {
        return bad(format!("n_samples = {}: must be in [1, 500]", o.n_samples));
    }
    let sample_s = o.duration_s / o.n_samples as f64;
    if sample_s * o.frequency_hz < 1.0 {
        return bad(format!(
            "n_samples = {} over {} s gives samples of {:.4} s, shorter than one pulse period \
             at {} Hz: use fewer samples or a longer duration",
            o.n_samples, o.duration_s, sample_s, o.frequency_hz
        ));
    }
    if !o.amplitude_ma.is_finite() || o.amplitude_ma <= 0.0 {
        return bad(format!(
            "amplitude_mA = {}: must be above 0",
            o.amplitude_ma
        ));
    }
    if !o.initial_fraction.is_finite() || !(0.0..=1.0).contains(&o.initial_fraction) {
        return bad(format!(
            "initial_fraction = {}: must be in [0, 1]",
            o.initial_fraction
        ));
    }
    if o.grid_ms == 0 || o.grid_ms > 100 {
        return bad(format!("grid_ms = {}: must be in [1, 100]", o.grid_ms));
    }
    o.weights.validate()?;
    if o.solver.max_iterations == 0 {
        return bad("max_iterations = 0: must be at least 1".into());
    }
    let t = &o.task;
    crate::simulate::INITIAL_ANGLE_DEG
        .check("final_angle_deg", "deg", t.final_angle_deg)
        .map_err(|e| Error::Synthesis(e.to_string().replace("simulation: ", "")))?;
    let rest = params.joint.rest_angle.to_degrees();
    for (name, v) in [
        ("final_angle_deg", t.final_angle_deg),
        ("final_velocity_deg_s", t.final_velocity_deg_s),
    ] {
        if !v.is_finite() {
            return bad(format!("{name} = {v}: not finite"));
        }
    }
    for (name, v) in [
        ("max_speed_deg_s", t.max_speed_deg_s),
        ("angle_tolerance_deg", t.angle_tolerance_deg),
        ("velocity_tolerance_deg_s", t.velocity_tolerance_deg_s),
    ] {
        if !v.is_finite() || v <= 0.0 {
            return bad(format!("{name} = {v}: must be above 0"));
        }
    }
    if o.strategy != Strategy::QuadTracking {
        if (t.final_angle_deg - rest).abs() < t.angle_tolerance_deg {
            return bad(format!(
                "final_angle_deg = {}: equal to the start ({rest}°): no movement to synthesise",
                t.final_angle_deg
            ));
        }
        let (lo, hi) = angle_bounds(t, rest);
        if lo >= hi {
            return bad(format!(
                "contradictory constraints: min_angle_deg = {lo} is not below max_angle_deg = {hi}"
            ));
        }
        for (what, a) in [("the start", rest), ("final_angle_deg", t.final_angle_deg)] {
            if a < lo || a > hi {
                return bad(format!(
                    "contradictory constraints: {what} ({a}°) is outside [min_angle_deg, max_angle_deg] = [{lo}, {hi}]"
                ));
            }
        }
        let dir = (t.final_angle_deg - rest).signum();
        if t.final_velocity_deg_s * dir < 0.0 {
            return bad(format!(
                "contradictory constraints: final_velocity_deg_s = {} is against the one direction of motion (from {rest}° to {}°)",
                t.final_velocity_deg_s, t.final_angle_deg
            ));
        }
        if t.final_velocity_deg_s.abs() > t.max_speed_deg_s {
            return bad(format!(
                "contradictory constraints: |final_velocity_deg_s| = {} exceeds max_speed_deg_s = {}",
                t.final_velocity_deg_s.abs(),
                t.max_speed_deg_s
            ));
        }
    } else {
        let r = &o.repetitive;
        if r.cycles == 0 || r.cycles > 20 || !r.peak_angle_deg.is_finite() {
            return bad(format!(
                "repetitive reference: cycles = {} must be in [1, 20] and peak_angle_deg = {} finite",
                r.cycles, r.peak_angle_deg
            ));
        }
    }
    Ok(())
}

fn angle_bounds(t: &Task, rest: f64) -> (f64, f64) {
    (
        t.min_angle_deg.unwrap_or(rest.min(t.final_angle_deg) - 5.0),
        t.max_angle_deg.unwrap_or(rest.max(t.final_angle_deg) + 5.0),
    )
}

/// PWmax per muscle (µs) from the options, the model and the limits.
fn pw_max(params: &KneeParams<f64>, o: &SynthesisOptions) -> Result<[f64; 2]> {
    let mut out = [0.0; 2];
    for (c, (slot, mp)) in out
        .iter_mut()
        .zip([&params.quadriceps, &params.hamstrings])
        .enumerate()
    {
        let lim = o
            .limits
            .channels
            .get(c)
            .map(|l| f64::from(l.max_phase_width_us))
            .unwrap_or(0.0);
        let ceiling = mp.pw_max.us().min(lim);
        *slot = match o.pw_max_us {
            None => ceiling,
            Some(p) if p.is_finite() && p > 0.0 && p <= ceiling => p,
            Some(p) => {
                return Err(Error::Synthesis(format!(
                    "pw_max_us = {p}: must be in (0, {ceiling}] µs (the model's PWmax and the limits' max_phase_width_us for channel {c})"
                )))
            }
        };
        if *slot <= 0.0 {
            return Err(Error::Synthesis(format!(
                "channel {c}: the limits allow no pulse width (max_phase_width_us = 0)"
            )));
        }
    }
    Ok(out)
}

/// The synthesis problem handed to the solver.
#[derive(Debug, Clone)]
struct Synth {
    plant: Plant,
    /// Reference angle (°) on the grid rows (strategies with a reference).
    reference: Option<Vec<f64>>,
    weights: Weights,
    /// Strategy 3's constraints: (θf, θ̇f, θmin, θmax, θ̇max, dir, tol_a, tol_v).
    constraints: Option<PointConstraints>,
    /// The last evaluation without derivatives, recorded: the solver evaluates a trial
    /// point without them and, when it accepts the step, again with them at the same
    /// point, which then needs no second f64 run.
    last: LastRun,
}

/// [`Synth::last`]: empty again in a clone (whose plant may differ).
#[derive(Debug, Default)]
struct LastRun(std::sync::Mutex<Option<problem::Recorded>>);

impl Clone for LastRun {
    fn clone(&self) -> Self {
        LastRun::default()
    }
}

impl LastRun {
    /// The recorded run at exactly `x`, if it is the last one (taken out).
    fn take_at(&self, x: &[f64]) -> Option<problem::Recorded> {
        let mut last = self.0.lock().ok()?;
        match last.take() {
            Some(r) if r.x() == x => Some(r),
            _ => None,
        }
    }
    fn put(&self, run: problem::Recorded) {
        if let Ok(mut last) = self.0.lock() {
            *last = Some(run);
        }
    }
}

#[derive(Debug, Clone, Copy)]
struct PointConstraints {
    final_angle: f64,
    final_velocity: f64,
    min_angle: f64,
    max_angle: f64,
    max_speed: f64,
    direction: f64,
    tol_a: f64,
    tol_v: f64,
}

impl solver::Problem for Synth {
    fn m(&self) -> usize {
        self.plant.m()
    }

    fn evaluate(&self, x: &[f64], jacobian: bool) -> Result<Linearization> {
        let m = self.plant.m();
        let with_jacobian;
        let mut run = None;
        let o = if jacobian {
            let rec = match self.last.take_at(x) {
                Some(r) => r,
                None => self.plant.recorded(x)?,
            };
            with_jacobian = self.plant.jacobian_of(rec)?;
            &with_jacobian
        } else {
            run.insert(self.plant.recorded(x)?).outputs()
        };
        let rows = o.t_s.len();
        let mut l = Linearization::default();
        let grad = |j: &Vec<f64>, k: usize, s: f64| -> Vec<f64> {
            j.get(k * m..(k + 1) * m)
                .map(|r| r.iter().map(|v| v * s).collect())
                .unwrap_or_default()
        };
        if let Some(r) = &self.reference {
            for k in 1..rows {
                let dt = o.t_s[k] - o.t_s[k - 1];
                let s = (self.weights.w_err * dt).sqrt();
                l.r.push(s * (o.angle_deg[k] - r.get(k).copied().unwrap_or(f64::NAN)));
                if jacobian {
                    l.jr.extend(grad(&o.d_angle, k, s));
                }
            }
        }
        let sample_s = self.plant.duration_us as f64 * 1e-6 / self.plant.n as f64;
        for (i, &xi) in x.iter().enumerate() {
            let w = if self.plant.muscle_of(i) == 0 {
                self.weights.w_q
            } else {
                self.weights.w_h
            };
            let s = (w * sample_s).sqrt();
            // A sample fixed off commands no recruitment.
            let (a, da) = if self.plant.is_off(i) {
                (0.0, 0.0)
            } else {
                self.plant.recruitment(i, xi)
            };
            l.r.push(s * a);
            if jacobian {
                let mut row = vec![0.0; m];
                row[i] = s * da;
                l.jr.extend(row);
            }
        }
        if let Some(c) = &self.constraints {
            let last = rows - 1;
            l.h.push((o.angle_deg[last] - c.final_angle) / c.tol_a);
            l.h.push((o.velocity_deg_s[last] - c.final_velocity) / c.tol_v);
            if jacobian {
                l.jh.extend(grad(&o.d_angle, last, 1.0 / c.tol_a));
                l.jh.extend(grad(&o.d_velocity, last, 1.0 / c.tol_v));
            }
            // Path constraints every PATH_STRIDE grid rows (and at the last one).
            for k in (1..rows).filter(|k| k % PATH_STRIDE == 0 || *k == rows - 1) {
                let (a, v) = (o.angle_deg[k], o.velocity_deg_s[k]);
                l.g.push((c.min_angle - a) / c.tol_a);
                l.g.push((a - c.max_angle) / c.tol_a);
                l.g.push(-c.direction * v / c.tol_v);
                l.g.push((c.direction * v - c.max_speed) / c.tol_v);
                if jacobian {
                    l.jg.extend(grad(&o.d_angle, k, -1.0 / c.tol_a));
                    l.jg.extend(grad(&o.d_angle, k, 1.0 / c.tol_a));
                    l.jg.extend(grad(&o.d_velocity, k, -c.direction / c.tol_v));
                    l.jg.extend(grad(&o.d_velocity, k, c.direction / c.tol_v));
                }
            }
        }
        if let Some(r) = run {
            self.last.put(r);
        }
        Ok(l)
    }
}

/// The synthesis problem of a model and options, set up (references computed) and
/// ready to be evaluated or solved.
#[derive(Debug)]
pub struct CostFunction {
    problem: Synth,
    /// The initial guess (normalised widths x = PW/PWmax).
    pub x0: Vec<f64>,
    /// PWmax per muscle (µs).
    pub pw_max_us: [f64; 2],
    energy_optimal: Option<EnergyOptimal>,
    rest_deg: f64,
}

impl CostFunction {
    /// Checks the options and sets up the problem.
    pub fn new(params: &KneeParams<f64>, options: &SynthesisOptions) -> Result<Self> {
        params.validate().map_err(|error| Error::ModelValue {
            origin: None,
            error,
        })?;
        check(params, options)?;
        let o = options;
        let pw_max_us = pw_max(params, o)?;
        let duration_us = myostim_core::units::Micros::from_seconds(o.duration_s)
            .map(|m| m.0)
            .unwrap_or(0);
        let step_us = 1000u64;
        let grid_steps = o.grid_ms;
        let plant = Plant {
            params: *params,
            n: o.n_samples,
            hamstrings: o.strategy.uses_hamstrings(),
            duration_us,
            pw_max_us,
            amplitude_ma: o.amplitude_ma,
            frequency_hz: o.frequency_hz,
            step_us,
            grid_steps,
            off: Vec::new(),
            threads: 0,
        };
        let m = plant.m();
        let rest = params.joint.rest_angle.to_degrees();
        let t = &o.task;
        // The grid times of the simulation's output (as the solver sees them).
        let mut x0: Vec<f64> = (0..m)
            .map(|i| o.initial_fraction.max(plant.floor(i)))
            .collect();
        let grid_t = plant.grid_times();
        let mut energy_optimal = None;
        let mut grid_ref = fixed_reference(o, rest, &grid_t);
        if o.strategy == Strategy::OptimalTrajectory {
            let e = EnergyOptimal::solve(&params.joint, o.duration_s, rest, t.final_angle_deg)?;
            grid_ref = Some(e.reference(&grid_t, o.duration_s, rest, t.final_angle_deg));
            energy_optimal = Some(e);
        }
        if let (InitialGuess::StaticInverse, Some(r)) = (o.initial_guess, &grid_ref) {
            let guide = &r.angle_deg;
            let held = held_angles(&plant)?;
            for (j, slot) in x0.iter_mut().take(plant.n).enumerate() {
                let end_s = plant.sample_start_us(j + 1).min(plant.duration_us) as f64 * 1e-6;
                let k = grid_t
                    .iter()
                    .position(|&g| g >= end_s - 1e-9)
                    .unwrap_or(grid_t.len().saturating_sub(1));
                if let Some(&target) = guide.get(k) {
                    *slot = static_inverse(&held, target);
                }
            }
        }
        let constraints = (o.strategy == Strategy::PointToPoint).then(|| {
            let (lo, hi) = angle_bounds(t, rest);
            PointConstraints {
                final_angle: t.final_angle_deg,
                final_velocity: t.final_velocity_deg_s,
                min_angle: lo,
                max_angle: hi,
                max_speed: t.max_speed_deg_s,
                direction: (t.final_angle_deg - rest).signum(),
                tol_a: t.angle_tolerance_deg,
                tol_v: t.velocity_tolerance_deg_s,
            }
        });
        let problem = Synth {
            plant,
            reference: grid_ref.as_ref().map(|r| r.angle_deg.clone()),
            weights: o.weights,
            constraints,
            last: LastRun::default(),
        };
        Ok(CostFunction {
            problem,
            x0,
            pw_max_us,
            energy_optimal,
            rest_deg: rest,
        })
    }

    /// Number of variables (n per stimulated muscle, quadriceps first).
    pub fn n_variables(&self) -> usize {
        self.problem.plant.m()
    }

    /// PWmax (µs) of variable `i`.
    pub fn pw_max_of(&self, i: usize) -> f64 {
        self.pw_max_us[self.problem.plant.muscle_of(i).min(1)]
    }

    /// The solver's lower bound on the width of a sample that is not off (µs): the
    /// smallest width the pattern delivers (see [`MIN_WIDTH_US`]).
    pub fn lower_bound_us(&self) -> f64 {
        MIN_WIDTH_US
    }

    /// The cost (eq. 11, 13 or 18; deg²·s + s) at the pulse widths `pw_us` (µs,
    /// quadriceps then hamstrings), without derivatives: what the solver minimises.
    pub fn cost(&self, pw_us: &[f64]) -> Result<f64> {
        let m = self.n_variables();
        if pw_us.len() != m {
            return Err(Error::Synthesis(format!(
                "{} pulse widths given, the problem has {m}",
                pw_us.len()
            )));
        }
        let x: Vec<f64> = pw_us
            .iter()
            .enumerate()
            .map(|(i, &w)| w / self.pw_max_us[self.problem.plant.muscle_of(i)])
            .collect();
        if x.iter().any(|v| !v.is_finite() || *v < 0.0 || *v > 1.0) {
            return Err(Error::Synthesis(
                "pulse widths must be finite and within [0, PWmax]".into(),
            ));
        }
        Ok(solver::Problem::evaluate(&self.problem, &x, false)?.cost())
    }
}

/// Widths of the static-inverse table, as fractions of PWmax.
const HELD_WIDTHS: usize = 9;

/// The knee angle (degrees) held by constant quadriceps trains of widths
/// `i/(HELD_WIDTHS − 1)·PWmax` (the plant's frequency and amplitude, hamstrings
/// passive): the mean over the last 0.5 s of 2.5 s from rest. Pairs (x, angle).
fn held_angles(plant: &Plant) -> Result<Vec<(f64, f64)>> {
    let hold = Plant {
        n: 1,
        hamstrings: false,
        duration_us: 2_500_000,
        off: Vec::new(),
        ..plant.clone()
    };
    (0..HELD_WIDTHS)
        .map(|i| {
            let x = (i as f64 / (HELD_WIDTHS - 1) as f64).max(plant.floor(0));
            let o = hold.outputs(&[x])?;
            let tail: Vec<f64> = o
                .t_s
                .iter()
                .zip(&o.angle_deg)
                .filter(|(t, _)| **t >= 2.0)
                .map(|(_, a)| *a)
                .collect();
            let mean = tail.iter().sum::<f64>() / tail.len().max(1) as f64;
            Ok((x, mean))
        })
        .collect()
}

/// The width x whose constant train holds `target_deg`, by linear interpolation in the
/// table of [`held_angles`] (held angles fall with x); the table's ends beyond it.
fn static_inverse(held: &[(f64, f64)], target_deg: f64) -> f64 {
    let (Some(first), Some(last)) = (held.first(), held.last()) else {
        return 0.0;
    };
    if target_deg >= first.1 {
        return first.0;
    }
    for w in held.windows(2) {
        let ((x0, a0), (x1, a1)) = (w[0], w[1]);
        if target_deg >= a1 && target_deg <= a0 && a0 > a1 {
            return x0 + (x1 - x0) * (a0 - target_deg) / (a0 - a1);
        }
    }
    last.0
}

/// The reference of strategy 1 (the quintic) or of quad-tracking (the repetitive one)
/// at `times`; `None` for the others (strategy 2's comes from [`EnergyOptimal`]).
fn fixed_reference(o: &SynthesisOptions, rest_deg: f64, times: &[f64]) -> Option<Reference> {
    match o.strategy {
        Strategy::Tracking => Some(reference::quintic_reference(
            times,
            o.duration_s,
            rest_deg,
            o.task.final_angle_deg,
        )),
        Strategy::QuadTracking => Some(reference::repetitive(
            times,
            o.duration_s,
            rest_deg,
            o.repetitive.peak_angle_deg,
            o.repetitive.cycles,
        )),
        Strategy::OptimalTrajectory | Strategy::PointToPoint => None,
    }
}

/// The solver rounds of one synthesis (first solve, polish rounds, tight
/// continuation), their iterations numbered on from round to round, and their totals.
#[derive(Default)]
struct Rounds {
    history: Vec<Iteration>,
    iterations: usize,
    evaluations: (usize, usize),
    qp_seconds: f64,
    /// The rounds run so far.
    rounds: usize,
}

impl Rounds {
    /// One more round: [`solver::solve_from`], its iterations added to the totals.
    fn solve(
        &mut self,
        problem: &dyn solver::Problem,
        x0: &[f64],
        lin0: Option<solver::Linearization>,
        (lo, hi): (&[f64], &[f64]),
        settings: &Settings,
        progress: &mut dyn FnMut(&Iteration),
    ) -> Result<solver::Solution> {
        let offset = self.iterations;
        let history = &mut self.history;
        self.rounds += 1;
        // The round's bound on iterations is its fraction's denominator.
        let task = crate::progress::Task::start(
            &format!("synthesis round {}", self.rounds),
            settings.max_iterations as u64,
            "iterations",
        );
        let sol = solver::solve_from(problem, x0, lin0, lo, hi, settings, &mut |it| {
            task.set(it.iteration as u64);
            let mut it = *it;
            it.iteration += offset;
            history.push(it);
            progress(&it);
        })?;
        self.iterations += sol.iterations;
        self.evaluations.0 += sol.evaluations.0;
        self.evaluations.1 += sol.evaluations.1;
        self.qp_seconds += sol.qp_seconds;
        Ok(sol)
    }
}

/// Runs a synthesis: `progress` is called after every solver iteration.
pub fn synthesize(
    params: &KneeParams<f64>,
    options: &SynthesisOptions,
    progress: &mut dyn FnMut(&Iteration),
) -> Result<Synthesis> {
    let o = options;
    let setup = CostFunction::new(params, options)?;
    let CostFunction {
        mut problem,
        x0,
        pw_max_us,
        energy_optimal,
        rest_deg: rest,
    } = setup;
    let t = &o.task;
    let constraints = problem.constraints;
    let mut rounds = Rounds::default();
    // The first solve and the polish rounds stop at a looser tolerance (at most
    // POLISH_TOLERANCE); the last round is then continued at the asked one from its
    // final (exact) linearization.
    let loose = Settings {
        tolerance: o.solver.tolerance.max(POLISH_TOLERANCE),
        ..o.solver
    };
    // Every sample on: at least MIN_WIDTH_US.
    let (lo, hi) = problem.plant.bounds();
    let mut sol = rounds.solve(&problem, &x0, None, (&lo, &hi), &loose, progress)?;
    // Polish: the model jumps at 0 (a sample of width 0 delivers no pulse, one of
    // MIN_WIDTH_US already recruits α(0⁺) > 0), so a width resting on its floor may do
    // better off. Fix every such sample off and solve again from where the solver
    // ended, until the set of samples off no longer grows (at most three rounds). A
    // polish round but the last ends as soon as a step brings a free sample down onto
    // the floor (`Settings::stop_near_lower_bound`, the same test as `Plant::at_floor`),
    // so the next round fixes it off (strategy 3: the first polish round otherwise spent
    // 3 Jacobians and the penalty's rise to 10⁵ stuck on such floor pulses before ending
    // infeasible). Then keep whichever of the first solve and the polished one is
    // better: turning floor pulses off can cost more than it saves (a tracking
    // quadriceps that needs less torque than its floor gives is balanced by the
    // hamstrings instead).
    let mut polished: Option<(Synth, solver::Solution)> = None;
    for round in 0..POLISH_ROUNDS {
        let (p, last) = match &polished {
            Some((p, s)) => (p, s),
            None => (&problem, &sol),
        };
        let off: Vec<bool> = last
            .x
            .iter()
            .enumerate()
            .map(|(i, &xi)| p.plant.is_off(i) || p.plant.at_floor(i, xi))
            .collect();
        if off == p.plant.off || off.iter().all(|&f| !f) {
            break;
        }
        let mut trial = p.clone();
        trial.plant.off = off;
        let (lo, hi) = trial.plant.bounds();
        let x_start: Vec<f64> = last
            .x
            .iter()
            .enumerate()
            .map(|(i, &xi)| if trial.plant.is_off(i) { 0.0 } else { xi })
            .collect();
        // A round stopped at the floor leaves a free sample on it, which the next round
        // fixes off: the set grows, so only the last round must run to its end.
        let polish = Settings {
            initial_radius: 0.05,
            stop_near_lower_bound: (round + 1 < POLISH_ROUNDS).then_some(FLOOR_BAND),
            ..loose
        };
        let next = rounds.solve(&trial, &x_start, None, (&lo, &hi), &polish, progress)?;
        polished = Some((trial, next));
    }
    let mut polish = None;
    if let Some((p, s)) = polished {
        debug_assert_ne!(s.status, Status::AtLowerBound);
        // Better: within the constraints' tolerances where the other is not, or as
        // feasible (or not) and lower in cost.
        let feasible = |s: &solver::Solution| s.violation <= 1.0;
        let better = match (feasible(&s), feasible(&sol)) {
            (true, false) => true,
            (false, true) => false,
            _ => s.cost < sol.cost,
        };
        polish = Some(Polish {
            first: (sol.cost, sol.violation),
            polished: (s.cost, s.violation),
            samples_off: p.plant.off.iter().filter(|&&f| f).count(),
            kept_polished: better,
        });
        if better {
            (problem, sol) = (p, s);
        }
    }
    if sol.status == Status::Converged && loose.tolerance > o.solver.tolerance {
        let x_last = sol.x.clone();
        let lin = std::mem::take(&mut sol.linearization);
        let tight = Settings {
            initial_radius: 0.05,
            ..o.solver
        };
        let (lo, hi) = problem.plant.bounds();
        sol = rounds.solve(&problem, &x_last, Some(lin), (&lo, &hi), &tight, progress)?;
    }
    let Rounds {
        history,
        iterations,
        evaluations,
        qp_seconds,
        ..
    } = rounds;

    // The pattern, with whole-µs widths as the supervisor delivers them.
    let n = o.n_samples;
    let mut widths: [Vec<f64>; 2] = [Vec::new(), Vec::new()];
    for (i, &xi) in sol.x.iter().enumerate() {
        let c = problem.plant.muscle_of(i);
        let w = if problem.plant.is_off(i) {
            0.0
        } else {
            (xi * pw_max_us[c]).round().clamp(0.0, pw_max_us[c].floor())
        };
        widths[c].push(w);
    }
    let starts: Vec<f64> = (0..n)
        .map(|j| problem.plant.sample_start_us(j) as f64 * 1e-6)
        .collect();
    let names = ["quadriceps", "hamstrings"];
    let channels: Vec<ChannelArrays> = widths
        .iter()
        .zip(names)
        .filter(|(w, _)| !w.is_empty())
        .map(|(w, name)| ChannelArrays {
            muscle: name.into(),
            t_s: starts.clone(),
            pulse_width_us: w.clone(),
            amplitude_ma: vec![o.amplitude_ma],
            frequency_hz: vec![o.frequency_hz],
            train: Default::default(),
        })
        .collect();
    let pattern = StimPattern::from_arrays(o.duration_s, channels)?;
    supervise::validate(&pattern, &o.limits)?;
    let supervised = supervise::supervise(&pattern, &o.limits, supervise::DEFAULT_TICK_US)?;
    let mut check = SupervisorCheck {
        pulses: supervised.pulses.len(),
        ..Default::default()
    };
    for e in &supervised.events {
        if e.reason.is_clamp() {
            check.clamps += 1;
        } else {
            check.refusals += 1;
        }
    }

    let trajectory = simulate_knee(params, &pattern, o.duration_s, &SimOptions::default())?;
    let reference = match (&energy_optimal, o.strategy) {
        (Some(e), _) => Some(e.reference(&trajectory.t_s, o.duration_s, rest, t.final_angle_deg)),
        _ => fixed_reference(o, rest, &trajectory.t_s),
    };
    let crit = criteria::criteria(&trajectory, reference.as_ref());
    let end_conditions_met = constraints.map(|c| {
        let ok_a = |a: f64| a >= c.min_angle - c.tol_a && a <= c.max_angle + c.tol_a;
        (crit.final_angle_deg - c.final_angle).abs() <= c.tol_a
            && (crit.final_velocity_deg_s - c.final_velocity).abs() <= c.tol_v
            && trajectory.knee_flexion_deg.iter().all(|&a| ok_a(a))
            && trajectory
                .knee_velocity_deg_s
                .iter()
                .all(|&v| c.direction * v >= -c.tol_v && c.direction * v <= c.max_speed + c.tol_v)
    });
    Ok(Synthesis {
        strategy: o.strategy,
        weights: o.weights,
        pattern,
        trajectory,
        reference,
        criteria: crit,
        status: sol.status,
        iterations,
        cost: sol.cost,
        violation: sol.violation,
        evaluations,
        qp_seconds,
        pulse_widths_us: widths,
        pw_max_us,
        history,
        supervisor: check,
        end_conditions_met,
        energy_optimal,
        polish,
    })
}

/// The most zero-width polish rounds of [`synthesize`].
const POLISH_ROUNDS: usize = 3;

/// The stationarity tolerance of the first solve and the zero-width polish rounds
/// (see [`synthesize`]); the last round is continued at the solver's own.
const POLISH_TOLERANCE: f64 = 1e-3;

/// Strategy 3's path constraints are imposed every this many grid rows (the default
/// 10 ms grid: every 50 ms). Each row is dense in the widths, so the QP's cost grows
/// with their number; the verified 1 ms trajectory is checked at every row.
const PATH_STRIDE: usize = 5;

/// The smallest width (µs) of a sample that is not off: the pattern's widths are whole
/// µs, as the supervisor delivers them, so 1 µs is the least pulse there is. A width of
/// exactly 0 is no pulse (the model jumps there: α(0⁺) > 0); which samples are off is
/// decided by the polish rounds of [`synthesize`].
pub const MIN_WIDTH_US: f64 = 1.0;

#[cfg(test)]
mod tests;
