//! The decision variables, the simulation they drive, and its exact derivatives.
//!
//! The variables are the normalised pulse widths `x = PW/PWmax ∈ [0, 1]`, `n` per
//! stimulated muscle (quadriceps first, then hamstrings), each held for `t_end/n`. They
//! become a [`Pattern`] at a fixed frequency and amplitude, and the core's fixed-step
//! simulation ([`myostim_core::knee::simulate`]) gives the knee angle and velocity on
//! an output grid. Running the same simulation in [`Dual<K>`] with `K` variables
//! seeded gives those outputs' exact derivatives with respect to the `K` variables; the
//! Jacobian is assembled from `⌈m/K⌉` such runs.

use myostim_core::knee::{KneeParams, KneeSimulator, KneeState, MuscleInputs, SimConfig};
use myostim_core::muscle::MuscleState;
use myostim_core::pattern::{Channel, Pattern, Sample};
use myostim_core::units::{Current, Frequency, Micros, PulseWidth};
use myostim_core::Real;

use super::MIN_WIDTH_US;
use crate::dual::Dual;
use crate::{Error, Result};

/// A width below (1 + FLOOR_BAND)·[`MIN_WIDTH_US`] rounds to `MIN_WIDTH_US`: it rests on
/// the floor ([`Plant::at_floor`]).
pub const FLOOR_BAND: f64 = 0.5;

/// Derivative directions carried per dual run of the forward method
/// ([`Plant::outputs_with_jacobian_forward`]).
pub const CHUNK: usize = 16;

/// The knee model's state components: θ, θ̇, then Kc, Fc, εc of the quadriceps and
/// of the hamstrings.
const STATE: usize = 8;

/// Derivative directions carried per dual run of a segment
/// ([`Plant::outputs_with_jacobian`]): the 8 state components and 2 widths.
pub const SEGMENT_K: usize = STATE + 2;

/// The directions of a segment whose run has one muscle inert (see
/// [`Plant::outputs_with_jacobian`]): its 5 remaining state components and 1 width.
const SMALL_K: usize = 6;

/// One grid row of a segment: ∂(θ, θ̇)/∂(state at the segment's start), and
/// ∂(θ, θ̇)/∂x of each acting width (direct effect).
type SegmentRow = ([[f64; STATE]; 2], Vec<[f64; 2]>);

/// One segment's derivatives (θ and θ̇ in rad, rad/s; state components in their
/// units).
struct Segment {
    /// Per grid row.
    rows: Vec<SegmentRow>,
    /// Φ: ∂(state at the end)/∂(state at the start), `phi[out][in]`.
    phi: [[f64; STATE]; STATE],
    /// ∂(state at the end)/∂x of each acting width (direct effect).
    s: Vec<[f64; STATE]>,
}

fn state_components<T: Real>(s: &KneeState<T>) -> [T; STATE] {
    [
        s.theta,
        s.theta_dot,
        s.quadriceps.k_c,
        s.quadriceps.f_c,
        s.quadriceps.eps_c,
        s.hamstrings.k_c,
        s.hamstrings.f_c,
        s.hamstrings.eps_c,
    ]
}

fn state_from_components<T: Real>(c: &[T; STATE]) -> KneeState<T> {
    KneeState {
        theta: c[0],
        theta_dot: c[1],
        quadriceps: MuscleState {
            k_c: c[2],
            f_c: c[3],
            eps_c: c[4],
        },
        hamstrings: MuscleState {
            k_c: c[5],
            f_c: c[6],
            eps_c: c[7],
        },
    }
}

/// What the variables drive.
#[derive(Debug, Clone)]
pub struct Plant {
    /// The knee model.
    pub params: KneeParams<f64>,
    /// Sample count per muscle.
    pub n: usize,
    /// True when the hamstrings are stimulated (false: quadriceps only, hamstrings
    /// passive).
    pub hamstrings: bool,
    /// Pattern duration (µs).
    pub duration_us: u64,
    /// PWmax of each muscle (µs): x = 1 is this width.
    pub pw_max_us: [f64; 2],
    /// Amplitude (mA).
    pub amplitude_ma: f64,
    /// Frequency (Hz).
    pub frequency_hz: f64,
    /// Integration step (µs).
    pub step_us: u64,
    /// Output grid: one row every this many steps.
    pub grid_steps: u32,
    /// Variables fixed off: their samples deliver no pulses (width exactly 0).
    pub off: Vec<bool>,
    /// Threads for the segments of [`Plant::outputs_with_jacobian`] (independent once
    /// the f64 run has given their start states); 0: the machine's available
    /// parallelism, at most [`MAX_THREADS`]. The result does not depend on it.
    pub threads: usize,
}

/// The most threads [`Plant::outputs_with_jacobian`] uses by default.
pub const MAX_THREADS: usize = 4;

/// The simulated outputs on the grid and, if asked, their Jacobians (row-major,
/// `rows × m`).
#[derive(Debug, Clone, Default)]
pub struct Outputs {
    /// Grid times (s), starting at 0.
    pub t_s: Vec<f64>,
    /// Knee flexion (degrees).
    pub angle_deg: Vec<f64>,
    /// Knee flexion velocity (degrees/s).
    pub velocity_deg_s: Vec<f64>,
    /// ∂angle/∂x (degrees per unit of x), row-major.
    pub d_angle: Vec<f64>,
    /// ∂velocity/∂x (degrees/s per unit of x), row-major.
    pub d_velocity: Vec<f64>,
}

impl Outputs {
    /// Appends the simulator's current output as a row (no derivatives).
    fn push_row(&mut self, sim: &KneeSimulator<'_, f64>) {
        let out = sim.output();
        self.t_s.push(out.t.as_seconds_f64());
        self.angle_deg.push(out.theta.to_degrees());
        self.velocity_deg_s.push(out.theta_dot.to_degrees());
    }
}

/// A plain (f64) run of a [`Plant`], recorded for [`Plant::jacobian_of`].
#[derive(Debug, Clone)]
pub struct Recorded {
    /// The widths it ran (normalised).
    x: Vec<f64>,
    /// Its outputs (no derivatives).
    outputs: Outputs,
    /// The state at every segment start.
    checkpoints: Vec<KneeState<f64>>,
    /// The segment of every grid row (`usize::MAX` for row 0).
    row_segment: Vec<usize>,
}

impl Recorded {
    /// The widths it ran (normalised, x = PW/PWmax).
    pub fn x(&self) -> &[f64] {
        &self.x
    }
    /// Its outputs, without derivatives.
    pub fn outputs(&self) -> &Outputs {
        &self.outputs
    }
}

impl Plant {
    /// The number of variables.
    pub fn m(&self) -> usize {
        self.n * if self.hamstrings { 2 } else { 1 }
    }

    /// The start of sample `j` (µs).
    pub fn sample_start_us(&self, j: usize) -> u64 {
        // j·D/n rounded down; exact in u128.
        ((j as u128 * self.duration_us as u128) / self.n as u128) as u64
    }

    /// True when variable `i` is fixed off.
    pub fn is_off(&self, i: usize) -> bool {
        self.off.get(i).copied().unwrap_or(false)
    }

    /// The least x of variable `i` when it is not off: [`MIN_WIDTH_US`]/PWmax.
    pub fn floor(&self, i: usize) -> f64 {
        MIN_WIDTH_US / self.pw_max_us[self.muscle_of(i)]
    }

    /// Whether `x` of variable `i` rests on its floor: below (1 + [`FLOOR_BAND`]) times
    /// it, a width that rounds to [`MIN_WIDTH_US`].
    pub fn at_floor(&self, i: usize, x: f64) -> bool {
        x < self.floor(i) * (1.0 + FLOOR_BAND)
    }

    /// The solver's bounds on x: [floor, 1] for a variable that is not off, [0, 0] for
    /// one that is.
    pub fn bounds(&self) -> (Vec<f64>, Vec<f64>) {
        (0..self.m())
            .map(|i| {
                if self.is_off(i) {
                    (0.0, 0.0)
                } else {
                    (self.floor(i), 1.0)
                }
            })
            .unzip()
    }

    /// The muscle (0 quadriceps, 1 hamstrings) of variable `i`.
    pub fn muscle_of(&self, i: usize) -> usize {
        i / self.n
    }

    /// The pattern's samples in `T` for widths `x·PWmax`, one vector per stimulated
    /// muscle.
    fn samples<T: Real>(&self, x: &[T]) -> Result<Vec<Vec<Sample<T>>>> {
        let amp = Current::new(T::from_f64(self.amplitude_ma))
            .map_err(|e| Error::Synthesis(format!("amplitude: {e}")))?;
        let freq = Frequency::new(T::from_f64(self.frequency_hz))
            .map_err(|e| Error::Synthesis(format!("frequency: {e}")))?;
        let channels_n = if self.hamstrings { 2 } else { 1 };
        Ok((0..channels_n)
            .map(|c| {
                (0..self.n)
                    .map(|j| {
                        let i = c * self.n + j;
                        let pw = if self.is_off(i) {
                            T::zero()
                        } else {
                            x[i] * T::from_f64(self.pw_max_us[c])
                        };
                        Sample {
                            start: Micros(self.sample_start_us(j)),
                            pulse_width: PulseWidth::new(pw).unwrap_or(PulseWidth::zero()),
                            amplitude: amp,
                            frequency: freq,
                        }
                    })
                    .collect()
            })
            .collect())
    }

    /// Runs `f` on a simulator of the pattern of widths `x·PWmax` (x as given in `T`),
    /// started at rest (`from` = `None`) or resumed at a time and state
    /// ([`KneeSimulator::resume`]).
    fn with_simulator<T: Real, R>(
        &self,
        x: &[T],
        from: Option<(Micros, KneeState<T>)>,
        f: impl FnOnce(KneeSimulator<'_, T>) -> Result<R>,
    ) -> Result<R> {
        let params: KneeParams<T> = self.params.cast();
        let samples = self.samples(x)?;
        let channels: Vec<Channel<'_, T>> = samples.iter().map(|s| Channel::new(s)).collect();
        let pattern = Pattern {
            channels: &channels,
            end: Micros(self.duration_us),
        };
        let inputs = MuscleInputs {
            quadriceps: Some(0),
            hamstrings: self.hamstrings.then_some(1),
        };
        let config = SimConfig {
            step: Micros(self.step_us),
            ..SimConfig::default()
        };
        let sim = match from {
            None => KneeSimulator::new(&params, &pattern, inputs, &config),
            Some((t, state)) => KneeSimulator::resume(&params, &pattern, inputs, &config, t, state),
        }
        .map_err(Error::Simulation)?;
        f(sim)
    }

    /// Runs the whole simulation in `T`, calling `each` at the start and after every
    /// integration step with the simulator and whether that instant is a grid row (0,
    /// every `grid_steps` steps, and the end).
    fn run<T: Real>(
        &self,
        x: &[T],
        mut each: impl FnMut(&KneeSimulator<'_, T>, bool),
    ) -> Result<()> {
        self.with_simulator(x, None, |mut sim| {
            let every = u64::from(self.grid_steps.max(1));
            each(&sim, true);
            let mut steps: u64 = 0;
            while sim.step().map_err(Error::Simulation)? {
                steps += 1;
                each(&sim, steps % every == 0 || sim.time().0 >= self.duration_us);
            }
            Ok(())
        })
    }

    /// The times (s) of the output grid rows, as [`Plant::outputs`] gives them: 0, every
    /// `grid_steps` steps, and the end.
    pub fn grid_times(&self) -> Vec<f64> {
        let every_us = self.step_us.max(1) * u64::from(self.grid_steps.max(1));
        let mut t: Vec<f64> = (0..)
            .map(|k| k * every_us)
            .take_while(|&us| us < self.duration_us)
            .map(|us| Micros(us).as_seconds_f64())
            .collect();
        t.push(Micros(self.duration_us).as_seconds_f64());
        t
    }

    /// The outputs at `x`, without derivatives.
    pub fn outputs(&self, x: &[f64]) -> Result<Outputs> {
        let mut o = Outputs::default();
        self.run::<f64>(x, |sim, row| {
            if row {
                o.push_row(sim);
            }
        })?;
        Ok(o)
    }

    /// The outputs at `x` and their exact Jacobians, by segments.
    ///
    /// The samples' starts cut the run into segments. A sample's width acts on the
    /// trajectory only through the pulses it delivers, and a pulse only for τc + τr
    /// after it (Πc = 0 afterwards); before the segment of its first pulse, the
    /// derivative is 0. So one f64 run records the state at every segment start, and
    /// each segment is run once in [`Dual<SEGMENT_K>`], resumed at its start
    /// ([`KneeSimulator::resume`]) with the 8 state components and the widths whose
    /// pulses act in it (usually the segment's own 2) seeded. That gives, on the
    /// segment, `∂y/∂(state at its start)` and the widths' direct effect, and at its end
    /// the state transition Φ and the widths' direct effect on the state; the chain
    /// rule across segments, `∂s_{k+1}/∂x = Φ_k·∂s_k/∂x + S_k`, assembles the
    /// Jacobian. The work is about one run of 10 directions over the whole movement,
    /// against 40 directions for [`Plant::outputs_with_jacobian_forward`]; the values are
    /// those of the f64 run. Falls back to the forward method when a sample start is
    /// not on the integration step grid.
    pub fn outputs_with_jacobian(&self, x: &[f64]) -> Result<Outputs> {
        self.jacobian_of(self.recorded(x)?)
    }

    /// The segment boundaries of [`Plant::outputs_with_jacobian`] (the sample starts
    /// and the end, µs), or `None` when a sample start is not on the integration step
    /// grid.
    fn segment_bounds(&self) -> Option<Vec<u64>> {
        let step = self.step_us.max(1);
        let starts: Vec<u64> = (0..self.n).map(|j| self.sample_start_us(j)).collect();
        if starts.iter().any(|s| s % step != 0) {
            return None;
        }
        let mut bounds = starts;
        bounds.push(self.duration_us);
        bounds.dedup();
        Some(bounds)
    }

    /// The f64 run at `x` with what [`Plant::jacobian_of`] needs to add the exact
    /// Jacobians (the state at every segment start): its outputs
    /// ([`Recorded::outputs`]) are those of [`Plant::outputs`], bit for bit. A solver
    /// that evaluates a trial point without derivatives and then, the step accepted,
    /// with them, runs the simulation in f64 once.
    pub fn recorded(&self, x: &[f64]) -> Result<Recorded> {
        let bounds = self.segment_bounds().unwrap_or_default();
        let segments = bounds.len().saturating_sub(1);
        // The f64 run: outputs, the state at every segment start, and each row's
        // segment.
        let mut o = Outputs::default();
        let mut checkpoints: Vec<KneeState<f64>> = Vec::with_capacity(segments);
        let mut row_segment: Vec<usize> = Vec::new();
        let mut k = 0;
        self.run::<f64>(x, |sim, row| {
            if checkpoints.is_empty() {
                // The start: row 0, the first segment's state.
                o.push_row(sim);
                row_segment.push(usize::MAX);
                checkpoints.push(*sim.state());
                return;
            }
            if row {
                o.push_row(sim);
                row_segment.push(k);
            }
            if k + 1 < segments && sim.time().0 == bounds[k + 1] {
                k += 1;
                checkpoints.push(*sim.state());
            }
        })?;
        Ok(Recorded {
            x: x.to_vec(),
            outputs: o,
            checkpoints,
            row_segment,
        })
    }

    /// The outputs of a [`Plant::recorded`] run of this plant with their exact
    /// Jacobians, by segments (see [`Plant::outputs_with_jacobian`]).
    pub fn jacobian_of(&self, run: Recorded) -> Result<Outputs> {
        let Some(bounds) = self.segment_bounds() else {
            return self.outputs_with_jacobian_forward(&run.x);
        };
        let m = self.m();
        let segments = bounds.len() - 1;
        let Recorded {
            x,
            outputs: mut o,
            checkpoints,
            row_segment,
        } = run;
        if x.len() != m || checkpoints.len() != segments {
            return Err(Error::Synthesis(format!(
                "internal: a recorded run of {} variables and {} segments for a plant of {m} and {segments}",
                x.len(),
                checkpoints.len()
            )));
        }
        let x = x.as_slice();
        let deg = 180.0 / core::f64::consts::PI;
        let rows = o.t_s.len();
        o.d_angle = vec![0.0; rows * m];
        o.d_velocity = vec![0.0; rows * m];

        // Which widths act in each segment: those of the pulses in
        // [start − (τc + τr), end) (f64 pulse times; a width fixed off has none).
        let act = self.acting_widths(x, &bounds)?;

        // The segments' dual runs, spread over threads (segment k on thread k mod T).
        let threads = match self.threads {
            0 => std::thread::available_parallelism()
                .map(|n| n.get())
                .unwrap_or(1)
                .min(MAX_THREADS),
            t => t,
        }
        .clamp(1, segments.max(1));
        // The state components seeded after the first segment: all 8, less those of a
        // muscle that delivers no pulse in the whole run. Such a muscle starts relaxed
        // (Kc = Fc = 0) and is never driven, so its Kc and Fc stay exactly 0 and its
        // state never reaches θ: its columns of ∂y/∂state and Φ are 0.
        let inert = self.inert_muscles(x)?;
        let seeded: Vec<usize> = (0..STATE)
            .filter(|&c| !(c >= 2 && inert[(c - 2) / 3]))
            .collect();
        // The leading segments in which no width acts (every sample before the first
        // pulse fixed off, as after strategy 3's zero-width polish) have no derivatives
        // at all: ∂state/∂x is 0 at their start and nothing acts in them, so it stays 0.
        // Their rows are 0 and they are not run in dual numbers.
        let quiet = act.iter().take_while(|a| a.is_empty()).count();
        let run = |k: usize| {
            if k < quiet {
                let rows = row_segment.iter().filter(|&&s| s == k).count();
                return Ok(Segment {
                    rows: vec![([[0.0; STATE]; 2], Vec::new()); rows],
                    phi: [[0.0; STATE]; STATE],
                    s: Vec::new(),
                });
            }
            let seeded: &[usize] = if k > 0 { &seeded } else { &[] };
            let most = act[k].len().max(1);
            if seeded.len() + most <= SMALL_K {
                self.segment::<SMALL_K>(x, k, &bounds, &checkpoints[k], &act[k], seeded)
            } else {
                self.segment::<SEGMENT_K>(x, k, &bounds, &checkpoints[k], &act[k], seeded)
            }
        };
        let mut done: Vec<Option<Result<Segment>>> = (0..segments).map(|_| None).collect();
        if threads == 1 {
            for (k, d) in done.iter_mut().enumerate() {
                *d = Some(run(k));
            }
        } else {
            let results: Vec<Vec<(usize, Result<Segment>)>> = std::thread::scope(|scope| {
                let handles: Vec<_> = (0..threads)
                    .map(|t| {
                        let run = &run;
                        scope.spawn(move || {
                            (t..segments)
                                .step_by(threads)
                                .map(|k| (k, run(k)))
                                .collect::<Vec<_>>()
                        })
                    })
                    .collect();
                handles
                    .into_iter()
                    .map(|h| {
                        h.join().unwrap_or_else(|_| {
                            vec![(
                                usize::MAX,
                                Err(Error::Synthesis("a Jacobian thread panicked".into())),
                            )]
                        })
                    })
                    .collect()
            });
            for (k, r) in results.into_iter().flatten() {
                match done.get_mut(k) {
                    Some(slot) => *slot = Some(r),
                    None => r.map(|_| ())?,
                }
            }
        }

        // ∂state/∂x at the current segment's start (8 × m).
        let mut p = vec![[0.0f64; STATE]; m];
        let mut rows_done = 1; // row 0 (t = 0) has no derivatives
        for (k, seg) in done.into_iter().enumerate() {
            let seg = seg.ok_or_else(|| {
                Error::Synthesis(format!("internal: segment {k} of the Jacobian was not run"))
            })??;
            // Rows of this segment.
            let first_row = rows_done;
            let seg_rows = seg.rows.len();
            for (r, (g, direct)) in seg.rows.iter().enumerate() {
                let row = first_row + r;
                if row_segment.get(row) != Some(&k) {
                    return Err(Error::Synthesis(format!(
                        "internal: segment {k} produced row {row} out of step with the f64 run"
                    )));
                }
                for (i, pi) in p.iter().enumerate() {
                    let mut a = 0.0;
                    let mut v = 0.0;
                    for s in 0..STATE {
                        a += g[0][s] * pi[s];
                        v += g[1][s] * pi[s];
                    }
                    o.d_angle[row * m + i] = a * deg;
                    o.d_velocity[row * m + i] = v * deg;
                }
                for (c, &i) in act[k].iter().enumerate() {
                    o.d_angle[row * m + i] += direct[c][0] * deg;
                    o.d_velocity[row * m + i] += direct[c][1] * deg;
                }
            }
            rows_done += seg_rows;
            // ∂s_{k+1}/∂x = Φ·∂s_k/∂x + S.
            for pi in p.iter_mut() {
                let old = *pi;
                for (s, v) in pi.iter_mut().enumerate() {
                    *v = (0..STATE).map(|u| seg.phi[s][u] * old[u]).sum();
                }
            }
            for (c, &i) in act[k].iter().enumerate() {
                for (v, d) in p[i].iter_mut().zip(seg.s[c]) {
                    *v += d;
                }
            }
        }
        if rows_done != rows {
            return Err(Error::Synthesis(format!(
                "internal: the segments produced {rows_done} rows, the f64 run {rows}"
            )));
        }
        Ok(o)
    }

    /// For each segment `[bounds[k], bounds[k+1])`, the free variables whose pulses act
    /// in it: a pulse at `tp` acts on `[tp, tp + τc + τr)` (Πc = 0 afterwards), with the
    /// recruitment of the sample in force at `tp`.
    fn acting_widths(&self, x: &[f64], bounds: &[u64]) -> Result<Vec<Vec<usize>>> {
        let samples = self.samples(x)?;
        let end = Micros(self.duration_us);
        let segments = bounds.len() - 1;
        let mut act: Vec<Vec<usize>> = vec![Vec::new(); segments];
        for (c, s) in samples.iter().enumerate() {
            let mp = if c == 0 {
                &self.params.quadriceps
            } else {
                &self.params.hamstrings
            };
            let live_us = ((mp.tau_c + mp.tau_r) * 1e6).ceil().max(0.0) as u64 + 1;
            for pulse in Channel::new(s).pulses(end) {
                let tp = pulse.t.0;
                let j = (0..self.n)
                    .rev()
                    .find(|&j| self.sample_start_us(j) <= tp)
                    .unwrap_or(0);
                let i = c * self.n + j;
                if self.is_off(i) {
                    continue;
                }
                for (k, a) in act.iter_mut().enumerate() {
                    if tp < bounds[k + 1] && tp + live_us > bounds[k] && !a.contains(&i) {
                        a.push(i);
                    }
                }
            }
        }
        Ok(act)
    }

    /// Per muscle (quadriceps, hamstrings): true when it delivers no pulse in the run
    /// (not stimulated, or every sample fixed off).
    fn inert_muscles(&self, x: &[f64]) -> Result<[bool; 2]> {
        let samples = self.samples(x)?;
        let end = Micros(self.duration_us);
        let mut inert = [true; 2];
        for (slot, s) in inert.iter_mut().zip(&samples) {
            *slot = Channel::new(s).pulses(end).next().is_none();
        }
        Ok(inert)
    }

    /// Runs segment `k` in dual numbers of `K` directions from its f64 start state,
    /// with the state components `seeded` (indices into the 8) and the widths
    /// `widths` seeded (the widths in further chunks when they do not fit).
    #[allow(clippy::too_many_arguments)]
    fn segment<const K: usize>(
        &self,
        x: &[f64],
        k: usize,
        bounds: &[u64],
        start: &KneeState<f64>,
        widths: &[usize],
        seeded: &[usize],
    ) -> Result<Segment> {
        let state_seeded = !seeded.is_empty();
        let every = u64::from(self.grid_steps.max(1));
        let step = self.step_us.max(1);
        let (t0, t1) = (bounds[k], bounds[k + 1]);
        let mut seg = Segment {
            rows: Vec::new(),
            phi: [[0.0; STATE]; STATE],
            s: vec![[0.0; STATE]; widths.len()],
        };
        // Direction layout of a chunk: the state (first chunk only, when seeded), then
        // widths.
        let mut w_at = 0;
        let mut first = true;
        while first || w_at < widths.len() {
            let with_state = first && state_seeded;
            let base = if with_state { seeded.len() } else { 0 };
            let take = (K - base).min(widths.len() - w_at);
            let chunk = &widths[w_at..w_at + take];
            let mut xd: Vec<Dual<K>> = x.iter().map(|&v| Dual::constant(v)).collect();
            for (c, &i) in chunk.iter().enumerate() {
                xd[i] = Dual::variable(x[i], base + c);
            }
            let comp = state_components(start);
            let seed = |s: usize| match seeded.iter().position(|&c| c == s) {
                Some(pos) if with_state => Dual::variable(comp[s], pos),
                _ => Dual::constant(comp[s]),
            };
            let state0 = state_from_components(&core::array::from_fn(seed));
            let mut r = 0;
            let first_chunk = first;
            self.with_simulator::<Dual<K>, ()>(&xd, Some((Micros(t0), state0)), |mut sim| {
                let mut steps = t0 / step;
                let record =
                    |sim: &KneeSimulator<'_, Dual<K>>, seg: &mut Segment, r: &mut usize| {
                        let st = sim.state();
                        if first_chunk {
                            seg.rows
                                .push(([[0.0; STATE]; 2], vec![[0.0; 2]; widths.len()]));
                        }
                        if let Some((g, direct)) = seg.rows.get_mut(*r) {
                            if with_state {
                                for (pos, &c) in seeded.iter().enumerate() {
                                    g[0][c] = st.theta.d[pos];
                                    g[1][c] = st.theta_dot.d[pos];
                                }
                            }
                            for c in 0..take {
                                direct[w_at + c] = [st.theta.d[base + c], st.theta_dot.d[base + c]];
                            }
                        }
                        *r += 1;
                    };
                while sim.time().0 < t1 && sim.step().map_err(Error::Simulation)? {
                    steps += 1;
                    let t = sim.time().0;
                    if steps % every == 0 || t >= self.duration_us {
                        record(&sim, &mut seg, &mut r);
                    }
                }
                let end = state_components(sim.state());
                for (s, e) in end.iter().enumerate() {
                    if with_state {
                        for (pos, &c) in seeded.iter().enumerate() {
                            seg.phi[s][c] = e.d[pos];
                        }
                    }
                    for c in 0..take {
                        seg.s[w_at + c][s] = e.d[base + c];
                    }
                }
                Ok(())
            })?;
            w_at += take;
            first = false;
        }
        Ok(seg)
    }
    /// The outputs at `x` and their exact Jacobians by plain forward mode: the whole
    /// run in dual numbers, `CHUNK` variables at a time (the method before
    /// [`Plant::outputs_with_jacobian`]; kept as its reference in the tests and the
    /// benchmark).
    pub fn outputs_with_jacobian_forward(&self, x: &[f64]) -> Result<Outputs> {
        let m = self.m();
        let mut o = Outputs::default();
        let mut first = true;
        // Only the free variables are seeded (a variable fixed off has no effect), in
        // the order of their samples' start (both muscles' sample j together): a run
        // whose samples start late costs little until they do (see `dual`).
        let mut free: Vec<usize> = (0..m).filter(|&i| !self.is_off(i)).collect();
        free.sort_by_key(|&i| (i % self.n, i / self.n));
        let mut start = 0;
        loop {
            let chunk: &[usize] = free
                .get(start..(start + CHUNK).min(free.len()))
                .unwrap_or(&[]);
            if chunk.is_empty() && !first {
                break;
            }
            let mut xd: Vec<Dual<CHUNK>> = x.iter().map(|&v| Dual::constant(v)).collect();
            for (c, &i) in chunk.iter().enumerate() {
                xd[i] = Dual::variable(x[i], c);
            }
            let mut k = 0;
            let deg = 180.0 / core::f64::consts::PI;
            self.run::<Dual<CHUNK>>(&xd, |sim, row| {
                if !row {
                    return;
                }
                let out = sim.output();
                let (t, th, w) = (out.t.as_seconds_f64(), out.theta, out.theta_dot);
                if first {
                    o.t_s.push(t);
                    o.angle_deg.push(th.v * deg);
                    o.velocity_deg_s.push(w.v * deg);
                    o.d_angle.extend(std::iter::repeat_n(0.0, m));
                    o.d_velocity.extend(std::iter::repeat_n(0.0, m));
                }
                for (c, &i) in chunk.iter().enumerate() {
                    if let Some(slot) = o.d_angle.get_mut(k * m + i) {
                        *slot = th.d[c] * deg;
                    }
                    if let Some(slot) = o.d_velocity.get_mut(k * m + i) {
                        *slot = w.d[c] * deg;
                    }
                }
                k += 1;
            })?;
            first = false;
            start += CHUNK;
        }
        Ok(o)
    }

    /// Recruitment α(x·PWmax) of variable `i` and dα/dx.
    pub fn recruitment(&self, i: usize, x: f64) -> (f64, f64) {
        let c = self.muscle_of(i);
        let p = if c == 0 {
            &self.params.quadriceps
        } else {
            &self.params.hamstrings
        };
        // α = c1/(1 + e^{c2(c3 − pw/pwmax_model)}), pw = x·PWmax.
        let scale = self.pw_max_us[c] / p.pw_max.us();
        let e = (p.c2 * (p.c3 - x * scale)).exp();
        let a = p.c1 / (1.0 + e);
        let da = p.c1 * e * p.c2 * scale / ((1.0 + e) * (1.0 + e));
        (a, da)
    }
}
