//! The decision variables, the simulation they drive, and its exact derivatives.
//!
//! The variables are the normalised pulse widths `x = PW/PWmax ∈ [0, 1]`, `n` per
//! stimulated muscle (quadriceps first, then hamstrings), each held for `t_end/n`. They
//! become a [`Pattern`] at a fixed frequency and amplitude, and the core's fixed-step
//! simulation ([`myostim_core::knee::simulate`]) gives the knee angle and velocity on
//! an output grid. Running the same simulation in [`Dual<K>`] with `K` variables
//! seeded gives those outputs' exact derivatives with respect to the `K` variables; the
//! Jacobian is assembled from `⌈m/K⌉` such runs.

use myostim_core::knee::{self, KneeParams, MuscleInputs, SimConfig};
use myostim_core::pattern::{Channel, Pattern, Sample};
use myostim_core::units::{Current, Frequency, Micros, PulseWidth};
use myostim_core::Real;

use crate::dual::Dual;
use crate::{Error, Result};

/// Derivative directions carried per dual run.
pub const CHUNK: usize = 16;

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
}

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

    /// The muscle (0 quadriceps, 1 hamstrings) of variable `i`.
    pub fn muscle_of(&self, i: usize) -> usize {
        i / self.n
    }

    /// Runs the simulation in `T` with pulse widths `x·PWmax` (x as given in `T`).
    fn run<T: Real>(&self, x: &[T], mut row: impl FnMut(f64, T, T)) -> Result<()> {
        let params: KneeParams<T> = self.params.cast();
        let amp = Current::new(T::from_f64(self.amplitude_ma))
            .map_err(|e| Error::Synthesis(format!("amplitude: {e}")))?;
        let freq = Frequency::new(T::from_f64(self.frequency_hz))
            .map_err(|e| Error::Synthesis(format!("frequency: {e}")))?;
        let channels_n = if self.hamstrings { 2 } else { 1 };
        let samples: Vec<Vec<Sample<T>>> = (0..channels_n)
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
            .collect();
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
        knee::simulate(
            &params,
            &pattern,
            inputs,
            &config,
            Micros(self.duration_us),
            self.grid_steps,
            |o| row(o.t.as_seconds_f64(), o.theta, o.theta_dot),
        )
        .map_err(Error::Simulation)?;
        Ok(())
    }

    /// The outputs at `x`, without derivatives.
    pub fn outputs(&self, x: &[f64]) -> Result<Outputs> {
        let mut o = Outputs::default();
        self.run::<f64>(x, |t, th, w| {
            o.t_s.push(t);
            o.angle_deg.push(th.to_degrees());
            o.velocity_deg_s.push(w.to_degrees());
        })?;
        Ok(o)
    }

    /// The outputs at `x` and their exact Jacobians (dual-number runs, `CHUNK`
    /// variables at a time).
    pub fn outputs_with_jacobian(&self, x: &[f64]) -> Result<Outputs> {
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
            self.run::<Dual<CHUNK>>(&xd, |t, th, w| {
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
