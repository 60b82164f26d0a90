//! The seated knee moved by stimulated quadriceps and hamstrings (paper 1 §2.1.1;
//! docs/models.md M1), and its deterministic fixed-step simulation.
//!
//! θ is knee flexion (rad, 0 = full extension), θ0 the rest angle (π/2 seated, shank
//! vertical), θr = θ0 − θ. The MTU lengths (eq. 1) are `Lq = Lq,ext + r1·θ` and
//! `Lh = Lh,ext − r2·θ`, and the joint (eq. 2) obeys
//!
//! ```text
//! Tq − Th = J·θ̈r + B·θ̇r + K·sin θr,   Tq = Fq·r1,  Th = Fh·r2,
//! ```
//!
//! K lumping gravity and passive elasticity. In θ: `θ̈ = (Th − Tq − B·θ̇ + K·sin θr)/J`.
//!
//! ## Integration
//!
//! The state `(θ, θ̇, Kc, Fc, εc of each muscle)` is integrated by the classical
//! fourth-order Runge–Kutta method on a fixed grid of `step` µs (default 1 ms).
//!
//! * **Stiffness.** The fastest modes of this model are the CE force relaxation
//!   (rate `u·ks/(ks+Kc)` ≤ Uc, 12 s⁻¹ by default), the joint oscillation under a fully
//!   active muscle (ω ≈ √((K + Kc·r²)/J), below 30 rad/s) and the CE strain rate
//!   coupling (rate ≈ u, since ks·Lc0 ≫ Fc). All give |λ·h| < 0.05 at h = 1 ms, far
//!   inside RK4's stability region (|λ·h| < 2.78 on the real axis): the model is not
//!   stiff at this step, and an explicit method is exact enough and cheap.
//! * **Pulse events.** Πc is discontinuous at a pulse and has kinks at `τc` and
//!   `τc + τr` after it. A step is split at every pulse instant inside it (integer µs,
//!   exact), where the pulse is applied (Πc restarts at 1, α set from its width) before
//!   integrating on: RK4 never integrates across a jump. A step with no pulse inside is
//!   also split at the first kink of Πc inside it, so that RK4 integrates over intervals
//!   where Πc is a polynomial of degree ≤ 1. Πc is continuous at a kink (only its slope
//!   changes, by ∓1/τr), so a kink that is not split at — a second kink in the same
//!   step, or a kink in a step that holds a pulse (rare: a kink is τc or τc + τr after
//!   the channel's last pulse) — only lowers that one step's local error to order h³;
//!   the rule bounds the work per step at two RK4 sub-intervals plus one per pulse
//!   inside it (the firmware's budget, docs/firmware.md). A kink within
//!   [`KINK_SNAP_S`] of a sub-interval's end is not split at either: an `f32` kink time
//!   `τ − (t − t_pulse)` is only known to a few ns, and splitting there would integrate
//!   a sub-interval of a few ns. The sub-interval ends come from the pattern only, never
//!   from the state, so the sequence of operations is fixed for a given pattern: the
//!   run is deterministic.
//! * **Guards.** No allocation, no panic. The CE strain-rate denominator is floored
//!   (see [`crate::muscle`]); a slack series element is set back to `Fc = 0` after a step;
//!   both are counted in [`SimStats`]. A non-finite state stops the run with
//!   [`SimError::Diverged`].

use crate::muscle::{self, check_range, Drive, MuscleParams, MuscleState, ParamError};
use crate::pattern::{Channel, Pattern, PatternError, Pulse, PulseTimes, TrainShape};
use crate::units::{Micros, PulseWidth};
use crate::Real;

/// Parameters of the knee joint and shank (eq. 2).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointParams<T = f64> {
    /// Inertia of the shank–foot about the knee, J (kg·m²).
    pub inertia: T,
    /// Viscous damping, B (N·m·s/rad).
    pub damping: T,
    /// Static torque coefficient K (N·m): gravity and passive elasticity, `K·sin θr`.
    pub static_torque: T,
    /// Rest angle θ0 (rad of flexion; π/2 seated with the shank vertical).
    pub rest_angle: T,
}

impl<T: Real> JointParams<T> {
    /// Checks every parameter against its range.
    pub fn validate(&self) -> Result<(), ParamError> {
        let g = "joint";
        check_range(g, "inertia_kg_m2", self.inertia, 0.0, true, 10.0)?;
        check_range(g, "damping_N_m_s_per_rad", self.damping, 0.0, false, 100.0)?;
        check_range(
            g,
            "static_torque_N_m",
            self.static_torque,
            0.0,
            false,
            1000.0,
        )?;
        check_range(
            g,
            "rest_angle_rad",
            self.rest_angle,
            0.0,
            false,
            core::f64::consts::PI,
        )?;
        Ok(())
    }
}

/// The whole knee model: the joint and its two antagonists.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KneeParams<T = f64> {
    /// The joint and shank.
    pub joint: JointParams<T>,
    /// The knee extensors (moment arm r1; lengthen with flexion).
    pub quadriceps: MuscleParams<T>,
    /// The knee flexors (moment arm r2; shorten with flexion).
    pub hamstrings: MuscleParams<T>,
}

impl<T: Real> KneeParams<T> {
    /// Checks every parameter; the error names the table, key, value and range.
    pub fn validate(&self) -> Result<(), ParamError> {
        self.joint.validate()?;
        self.quadriceps.validate("quadriceps")?;
        self.hamstrings.validate("hamstrings")?;
        Ok(())
    }

    /// Quadriceps MTU length Lq(θ) = Lq,ext + r1·θ (m).
    #[inline]
    pub fn quadriceps_length(&self, theta: T) -> T {
        self.quadriceps.l_ext + self.quadriceps.moment_arm * theta
    }

    /// Hamstrings MTU length Lh(θ) = Lh,ext − r2·θ (m).
    #[inline]
    pub fn hamstrings_length(&self, theta: T) -> T {
        self.hamstrings.l_ext - self.hamstrings.moment_arm * theta
    }

    /// Converts every value to another float type (for example f64 → f32 for the MCU).
    pub fn cast<U: Real>(&self) -> KneeParams<U> {
        fn c<T: Real, U: Real>(x: T) -> U {
            U::from_f64(x.to_f64())
        }
        fn m<T: Real, U: Real>(p: &MuscleParams<T>) -> MuscleParams<U> {
            MuscleParams {
                c1: c(p.c1),
                c2: c(p.c2),
                c3: c(p.c3),
                // A validated width stays finite and ≥ 0 in any float type.
                pw_max: PulseWidth::new(c(p.pw_max.us())).unwrap_or(PulseWidth::zero()),
                tau_c: c(p.tau_c),
                tau_r: c(p.tau_r),
                u_c: c(p.u_c),
                u_r: c(p.u_r),
                f_cm: c(p.f_cm),
                k_cm: c(p.k_cm),
                b: c(p.b),
                l_c0: c(p.l_c0),
                l0: c(p.l0),
                k_s: c(p.k_s),
                l_ext: c(p.l_ext),
                moment_arm: c(p.moment_arm),
            }
        }
        KneeParams {
            joint: JointParams {
                inertia: c(self.joint.inertia),
                damping: c(self.joint.damping),
                static_torque: c(self.joint.static_torque),
                rest_angle: c(self.joint.rest_angle),
            },
            quadriceps: m(&self.quadriceps),
            hamstrings: m(&self.hamstrings),
        }
    }
}

impl<T: Real> Default for KneeParams<T> {
    /// **Illustrative** parameters of an adult seated knee (docs/models.md M1). The papers'
    /// identified values are not public; these were chosen so that the model behaves
    /// like paper 1's subjects, with typical adult magnitudes:
    ///
    /// * Shank + foot 4.5 kg with its centre of mass 0.25 m below the knee:
    ///   J = 4.5·0.25² + 0.06 ≈ 0.34 kg·m²; gravity torque m·g·l = 11.0 N·m, plus
    ///   0.5 N·m of passive elasticity, K = 11.5 N·m. B = 1.0 N·m·s/rad gives a
    ///   pendulum damping ratio ζ = B/(2√(JK)) ≈ 0.25, within the range of pendulum tests of
    ///   paraplegic legs. θ0 = 90°.
    /// * Quadriceps: r1 = 0.045 m, Fcm = 330 N (paper 1 Table 2: 100–500 N identified),
    ///   CE optimum at 60° of flexion (L0 = Lext + r1·60°), Lc0 = 0.09 m, b = 0.45 (so the
    ///   torque falls by a third at ±30° from the optimum), ks = 50 kN/m. Recruitment
    ///   c1 = 0.95, c2 = 8, c3 = 0.45 (half recruitment at 189 µs, near-plateau at 420 µs).
    /// * Hamstrings: r2 = 0.03 m, Fcm = 250 N, CE optimum at 90° (hip flexed in the seated
    ///   posture), Lc0 = 0.10 m, b = 0.5, ks = 40 kN/m, c1 = 0.9, c2 = 8, c3 = 0.5.
    /// * Chemical control: τc = 20 ms, τr = 20 ms, so successive pulses at 20 Hz
    ///   (50 ms apart) give a partly fused tetanus; Uc = 12 s⁻¹ and Ur = 4 s⁻¹ give a
    ///   force rise over ≈ 300 ms and a relaxation time of ≈ 250 ms after the train.
    ///   Kcm = 4000 N/m (quadriceps) and 3500 N/m (hamstrings) set the Huxley
    ///   force–velocity: tetanic force vanishes at a CE shortening rate of about 5 Lc0/s.
    ///
    /// With these, 20 Hz stimulation at 420 µs takes the knee from 90° to about 35° and it
    /// falls back once the train stops; hamstring stimulation flexes it (see the tests).
    fn default() -> Self {
        let f = T::from_f64;
        let deg = |d: f64| d.to_radians();
        let pw = |us: f64| PulseWidth::new(f(us)).unwrap_or(PulseWidth::zero());
        let q_ext = 0.40;
        let q_arm = 0.045;
        let h_ext = 0.52;
        let h_arm = 0.03;
        KneeParams {
            joint: JointParams {
                inertia: f(0.34),
                damping: f(1.0),
                static_torque: f(11.5),
                rest_angle: f(deg(90.0)),
            },
            quadriceps: MuscleParams {
                c1: f(0.95),
                c2: f(8.0),
                c3: f(0.45),
                pw_max: pw(420.0),
                tau_c: f(0.020),
                tau_r: f(0.020),
                u_c: f(12.0),
                u_r: f(4.0),
                f_cm: f(330.0),
                k_cm: f(4000.0),
                b: f(0.45),
                l_c0: f(0.09),
                l0: f(q_ext + q_arm * deg(60.0)),
                k_s: f(5.0e4),
                l_ext: f(q_ext),
                moment_arm: f(q_arm),
            },
            hamstrings: MuscleParams {
                c1: f(0.9),
                c2: f(8.0),
                c3: f(0.5),
                pw_max: pw(420.0),
                tau_c: f(0.020),
                tau_r: f(0.020),
                u_c: f(12.0),
                u_r: f(4.0),
                f_cm: f(250.0),
                k_cm: f(3500.0),
                b: f(0.5),
                l_c0: f(0.10),
                l0: f(h_ext - h_arm * deg(90.0)),
                k_s: f(4.0e4),
                l_ext: f(h_ext),
                moment_arm: f(h_arm),
            },
        }
    }
}

/// The full state of the knee model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KneeState<T = f64> {
    /// Knee flexion θ (rad).
    pub theta: T,
    /// Knee flexion velocity θ̇ (rad/s).
    pub theta_dot: T,
    /// Quadriceps CE state.
    pub quadriceps: MuscleState<T>,
    /// Hamstrings CE state.
    pub hamstrings: MuscleState<T>,
}

impl<T: Real> KneeState<T> {
    /// At rest at angle `theta` (rad) with velocity `theta_dot` (rad/s), both muscles
    /// relaxed with slack series elements.
    pub fn relaxed(p: &KneeParams<T>, theta: T, theta_dot: T) -> Self {
        KneeState {
            theta,
            theta_dot,
            quadriceps: MuscleState::relaxed(&p.quadriceps, p.quadriceps_length(theta)),
            hamstrings: MuscleState::relaxed(&p.hamstrings, p.hamstrings_length(theta)),
        }
    }

    fn is_finite(&self) -> bool {
        self.theta.is_finite()
            && self.theta_dot.is_finite()
            && self.quadriceps.is_finite()
            && self.hamstrings.is_finite()
    }

    /// self + h·d
    fn axpy(&self, h: T, d: &Self) -> Self {
        let m = |a: &MuscleState<T>, b: &MuscleState<T>| MuscleState {
            k_c: a.k_c + h * b.k_c,
            f_c: a.f_c + h * b.f_c,
            eps_c: a.eps_c + h * b.eps_c,
        };
        KneeState {
            theta: self.theta + h * d.theta,
            theta_dot: self.theta_dot + h * d.theta_dot,
            quadriceps: m(&self.quadriceps, &d.quadriceps),
            hamstrings: m(&self.hamstrings, &d.hamstrings),
        }
    }
}

/// Which pattern channel drives which muscle (`None`: the muscle is not stimulated).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct MuscleInputs {
    /// The channel index for the quadriceps.
    pub quadriceps: Option<usize>,
    /// The channel index for the hamstrings.
    pub hamstrings: Option<usize>,
}

/// Settings of a simulation run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimConfig<T = f64> {
    /// Integration step (µs); 1000 by default.
    pub step: Micros,
    /// Initial knee flexion (rad); `None`: the model's rest angle.
    pub initial_angle: Option<T>,
    /// Initial knee flexion velocity (rad/s).
    pub initial_velocity: T,
}

impl<T: Real> Default for SimConfig<T> {
    fn default() -> Self {
        SimConfig {
            step: Micros(1000),
            initial_angle: None,
            initial_velocity: T::zero(),
        }
    }
}

/// The largest integration step accepted (µs): 20 ms, below every time constant.
pub const MAX_STEP_US: u64 = 20_000;

/// Why a simulation did not run or stopped.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SimError {
    /// A model parameter is out of range.
    Model(ParamError),
    /// The pattern is malformed.
    Pattern(PatternError),
    /// A muscle is mapped to a channel the pattern does not have.
    NoSuchChannel {
        /// The channel index asked for.
        channel: usize,
        /// How many channels the pattern has.
        channels: usize,
    },
    /// The pattern ends before the requested duration.
    PatternTooShort {
        /// The pattern's end (µs).
        pattern_end_us: u64,
        /// The duration asked for (µs).
        duration_us: u64,
    },
    /// The step is 0 or above [`MAX_STEP_US`].
    BadStep {
        /// The step asked for (µs).
        step_us: u64,
    },
    /// The initial angle or velocity is not finite.
    BadInitialState,
    /// The state became non-finite at this time (µs).
    Diverged {
        /// Time of the step that produced the non-finite state (µs).
        t_us: u64,
    },
}

impl core::error::Error for SimError {}

impl core::fmt::Display for SimError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            SimError::Model(e) => write!(f, "invalid model: {e}"),
            SimError::Pattern(e) => write!(f, "invalid pattern: {e}"),
            SimError::NoSuchChannel { channel, channels } => {
                write!(f, "channel {channel} asked for, the pattern has {channels}")
            }
            SimError::PatternTooShort {
                pattern_end_us,
                duration_us,
            } => write!(
                f,
                "the pattern lasts {} s, shorter than the requested duration of {} s",
                *pattern_end_us as f64 * 1e-6,
                *duration_us as f64 * 1e-6
            ),
            SimError::BadStep { step_us } => write!(
                f,
                "integration step {step_us} µs is outside the allowed range [1, {MAX_STEP_US}] µs"
            ),
            SimError::BadInitialState => write!(f, "the initial angle or velocity is not finite"),
            SimError::Diverged { t_us } => write!(
                f,
                "the model diverged (non-finite state) at t = {} s",
                *t_us as f64 * 1e-6
            ),
        }
    }
}

/// Counters of a run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct SimStats {
    /// Integration steps taken.
    pub steps: u64,
    /// RK4 sub-intervals integrated (steps split at pulse events count several).
    pub substeps: u64,
    /// Pulses applied to the muscles.
    pub pulses: u64,
    /// Right-hand-side evaluations where the CE strain-rate denominator was floored.
    pub denominator_guards: u64,
    /// Steps after which a slack series element was reset to Fc = 0.
    pub slack_resets: u64,
}

/// What a muscle does at an output instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MuscleOutput<T = f64> {
    /// Force Fc (N).
    pub force: T,
    /// Recruitment α(PW) commanded by the sample in force (0 when the channel asks
    /// for no pulses); the model applies it at each pulse.
    pub recruitment: T,
    /// Chemical control Πc (0–1).
    pub pi_c: T,
    /// CE stiffness Kc (N/m).
    pub stiffness: T,
    /// CE strain εc (dimensionless).
    pub ce_strain: T,
    /// Torque about the knee, force × moment arm (N·m).
    pub torque: T,
}

/// One output row of a simulation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KneeOutput<T = f64> {
    /// Time (µs since the start).
    pub t: Micros,
    /// Knee flexion θ (rad).
    pub theta: T,
    /// Knee flexion velocity θ̇ (rad/s).
    pub theta_dot: T,
    /// Quadriceps.
    pub quadriceps: MuscleOutput<T>,
    /// Hamstrings.
    pub hamstrings: MuscleOutput<T>,
}

/// The stimulation as one muscle sees it: its pulse stream and the running pulse.
#[derive(Debug, Clone)]
struct MuscleDriver<'a, T: Real> {
    channel: Option<Channel<'a, T>>,
    end: Micros,
    pulses: Option<PulseTimes<'a, T>>,
    next: Option<Pulse<T>>,
    /// The index of the sample `next` comes from ([`PulseTimes::sample`]).
    next_sample: usize,
    last: Option<Micros>,
    alpha: T,
    /// The sample whose width `alpha` was computed from: a pulse of the same sample
    /// reuses it (one `exp` less per pulse of a train). Keyed on the sample, not on the
    /// width's value: two samples' widths may compare equal and still differ (the host's
    /// dual numbers compare their values only).
    alpha_sample: Option<usize>,
    /// `(t0, seconds from the last pulse to t0)` for the current `last`, so that the
    /// eight evaluations of an RK4 sub-interval convert the µs offset once (the
    /// conversion, `Real::micros_to_seconds`); the same value as computed afresh.
    since0: Option<(Micros, T)>,
}

impl<'a, T: Real> MuscleDriver<'a, T> {
    fn new(channel: Option<Channel<'a, T>>, end: Micros) -> Self {
        // The model uses the pulses' instants and widths only: the amplitude ramps (which
        // scale amplitudes, never move or drop a pulse) are left out of its stream, so
        // finding the next pulse skips the ramp's look-ahead.
        let mut pulses = channel.map(|c| {
            Channel {
                samples: c.samples,
                train: TrainShape {
                    ramp_up_pulses: 0,
                    ramp_down_pulses: 0,
                    ..c.train
                },
            }
            .pulses(end)
        });
        let next = pulses.as_mut().and_then(Iterator::next);
        let next_sample = pulses.as_ref().map_or(0, PulseTimes::sample);
        MuscleDriver {
            channel,
            end,
            pulses,
            next,
            next_sample,
            last: None,
            alpha: T::zero(),
            alpha_sample: None,
            since0: None,
        }
    }

    /// Seconds from the last pulse to `t0` (`None`: no pulse yet); negative for a pulse
    /// inside the step from `t0`, so that `since_t0 + local` is the time since the pulse
    /// in the rest of the step (exactly 0 at the pulse: `local` is then the same
    /// conversion of the same µs offset).
    #[inline]
    fn since_t0(&self, t0: Micros) -> Option<T> {
        let tp = self.last?;
        Some(match self.since0 {
            Some((t, s)) if t == t0 => s,
            _ => {
                let (d, inside) = match t0.0.checked_sub(tp.0) {
                    Some(d) => (d, false),
                    None => (tp.0 - t0.0, true),
                };
                let s = T::micros_to_seconds(d);
                if inside {
                    -s
                } else {
                    s
                }
            }
        })
    }

    /// Caches [`MuscleDriver::since_t0`] for the sub-intervals of a step from `t0`, and
    /// returns it.
    #[inline]
    fn prepare(&mut self, t0: Micros) -> Option<T> {
        let since = self.since_t0(t0);
        self.since0 = since.map(|s| (t0, s));
        since
    }

    #[inline]
    fn drive(&self, p: &MuscleParams<T>, t0: Micros, local: T) -> Drive<T> {
        self.drive_from(p, self.since_t0(t0), local)
    }

    /// [`MuscleDriver::drive`] with `since0 = self.since_t0(t0)` given (the eight
    /// evaluations of an RK4 sub-interval share it): Πc at `since0 + local` seconds
    /// after the last pulse (none yet: Πc = 0).
    #[inline]
    fn drive_from(&self, p: &MuscleParams<T>, since0: Option<T>, local: T) -> Drive<T> {
        let since = match since0 {
            Some(s0) => s0 + local,
            None => -T::one(),
        };
        let pi = p.pi_c(since);
        Drive {
            alpha: if pi > T::zero() {
                self.alpha
            } else {
                T::zero()
            },
            pi_c: pi,
        }
    }

    /// The next kink of Πc more than [`KINK_SNAP_S`] after `local` and before `h` (s,
    /// step-local); `since0` is [`MuscleDriver::since_t0`] at the step's start.
    #[inline]
    fn next_kink(p: &MuscleParams<T>, since0: Option<T>, local: T, h: T) -> Option<T> {
        let since0 = since0?;
        let snap = T::from_f64(KINK_SNAP_S);
        for k in [p.tau_c, p.tau_c + p.tau_r] {
            let at = k - since0;
            if at > local + snap && at < h - snap {
                return Some(at);
            }
        }
        None
    }

    /// The next pulse's offset from `t0` (µs) if it falls within `[t0, t0 + h_us]`.
    #[inline]
    fn pulse_offset(&self, t0: Micros, h_us: u64) -> Option<u64> {
        self.next.and_then(|p| {
            let off = p.t.0.checked_sub(t0.0)?;
            (off <= h_us).then_some(off)
        })
    }

    /// α(PW) of the sample in force at `t`, 0 when the channel asks for no pulses.
    fn commanded_recruitment(&self, p: &MuscleParams<T>, t: Micros) -> T {
        match self.channel.and_then(|c| c.sample_at(t, self.end)) {
            Some(s) if s.is_active() => p.recruitment(s.pulse_width),
            _ => T::zero(),
        }
    }

    fn apply_pulse(&mut self, p: &MuscleParams<T>) {
        if let Some(pulse) = self.next {
            self.last = Some(pulse.t);
            self.since0 = None;
            if self.alpha_sample != Some(self.next_sample) {
                self.alpha = p.recruitment(pulse.pulse_width);
                self.alpha_sample = Some(self.next_sample);
            }
            self.next = self.pulses.as_mut().and_then(Iterator::next);
            self.next_sample = self.pulses.as_ref().map_or(0, PulseTimes::sample);
        }
    }
}

/// A running simulation of the knee under a stimulation pattern.
#[derive(Debug, Clone)]
pub struct KneeSimulator<'a, T: Real = f64> {
    params: KneeParams<T>,
    state: KneeState<T>,
    t: Micros,
    step_us: u64,
    end: Micros,
    quadriceps: MuscleDriver<'a, T>,
    hamstrings: MuscleDriver<'a, T>,
    stats: SimStats,
}

/// The most sub-intervals one step may be split into; a bound on the work per step.
const MAX_SPLITS: usize = 32;

/// A kink of Πc closer than this (s) to a sub-interval's ends does not split it: 0.1 µs,
/// below the µs resolution of the pulse clock and above the `f32` rounding of a kink's
/// time (a few ns for kinks up to 2 s after a pulse).
pub const KINK_SNAP_S: f64 = 1.0e-7;

impl<'a, T: Real> KneeSimulator<'a, T> {
    /// Checks the model, the pattern, the channel mapping and the settings, and sets the
    /// knee at rest (or at the configured initial angle) with relaxed muscles.
    pub fn new(
        params: &KneeParams<T>,
        pattern: &Pattern<'a, T>,
        inputs: MuscleInputs,
        config: &SimConfig<T>,
    ) -> Result<Self, SimError> {
        params.validate().map_err(SimError::Model)?;
        pattern.validate().map_err(SimError::Pattern)?;
        let channels = pattern.channels.len();
        let pulses = |c: Option<usize>| -> Result<Option<Channel<'a, T>>, SimError> {
            match c {
                None => Ok(None),
                Some(channel) => pattern
                    .channels
                    .get(channel)
                    .copied()
                    .map(Some)
                    .ok_or(SimError::NoSuchChannel { channel, channels }),
            }
        };
        let q = pulses(inputs.quadriceps)?;
        let h = pulses(inputs.hamstrings)?;
        if config.step.0 == 0 || config.step.0 > MAX_STEP_US {
            return Err(SimError::BadStep {
                step_us: config.step.0,
            });
        }
        let theta = config.initial_angle.unwrap_or(params.joint.rest_angle);
        if !theta.is_finite() || !config.initial_velocity.is_finite() {
            return Err(SimError::BadInitialState);
        }
        let mut sim = KneeSimulator {
            params: *params,
            state: KneeState::relaxed(params, theta, config.initial_velocity),
            t: Micros(0),
            step_us: config.step.0,
            end: pattern.end,
            quadriceps: MuscleDriver::new(q, pattern.end),
            hamstrings: MuscleDriver::new(h, pattern.end),
            stats: SimStats::default(),
        };
        sim.apply_pulses_now();
        Ok(sim)
    }

    /// Applies the pulses due exactly now, so that the output at a pulse instant shows
    /// that pulse (Πc = 1, its recruitment).
    fn apply_pulses_now(&mut self) {
        let now = self.t;
        if self.quadriceps.next.is_some_and(|p| p.t == now) {
            self.quadriceps.apply_pulse(&self.params.quadriceps);
            self.stats.pulses += 1;
        }
        if self.hamstrings.next.is_some_and(|p| p.t == now) {
            self.hamstrings.apply_pulse(&self.params.hamstrings);
            self.stats.pulses += 1;
        }
    }

    /// The current time.
    pub fn time(&self) -> Micros {
        self.t
    }

    /// The current state.
    pub fn state(&self) -> &KneeState<T> {
        &self.state
    }

    /// The counters so far.
    pub fn stats(&self) -> SimStats {
        self.stats
    }

    /// The time derivative of the state at step-local time `local` (s after `t0`), and
    /// how many of the two muscles' strain-rate denominators were floored (counted into
    /// [`SimStats`] once per RK4 sub-interval). `since` holds each muscle's
    /// [`MuscleDriver::since_t0`] at the step's start.
    // Always inlined into `rk4`: the stages' states stay in FPU registers instead of
    // being returned through memory (about 250 instructions per RK4 on the MCU).
    #[inline(always)]
    fn rhs(
        &self,
        s: &KneeState<T>,
        since: (Option<T>, Option<T>),
        local: T,
    ) -> (KneeState<T>, u32) {
        let p = &self.params;
        let theta_dot = s.theta_dot;
        let dq = self.quadriceps.drive_from(&p.quadriceps, since.0, local);
        let dh = self.hamstrings.drive_from(&p.hamstrings, since.1, local);
        // L̇q = r1·θ̇, L̇h = −r2·θ̇.
        let q = muscle::derivatives(
            &p.quadriceps,
            &s.quadriceps,
            dq,
            p.quadriceps.moment_arm * theta_dot,
        );
        let h = muscle::derivatives(
            &p.hamstrings,
            &s.hamstrings,
            dh,
            -p.hamstrings.moment_arm * theta_dot,
        );
        let guarded = u32::from(q.guarded) + u32::from(h.guarded);
        let tq = s.quadriceps.f_c.max(T::zero()) * p.quadriceps.moment_arm;
        let th = s.hamstrings.f_c.max(T::zero()) * p.hamstrings.moment_arm;
        let j = &p.joint;
        let theta_r = j.rest_angle - s.theta;
        let acc = (th - tq - j.damping * theta_dot + j.static_torque * theta_r.sin()) / j.inertia;
        let d = KneeState {
            theta: theta_dot,
            theta_dot: acc,
            quadriceps: MuscleState {
                k_c: q.k_c,
                f_c: q.f_c,
                eps_c: q.eps_c,
            },
            hamstrings: MuscleState {
                k_c: h.k_c,
                f_c: h.f_c,
                eps_c: h.eps_c,
            },
        };
        (d, guarded)
    }

    /// One RK4 sub-interval from step-local `a` to `b` (s); `since` holds each
    /// muscle's [`MuscleDriver::since_t0`] at the step's start.
    fn rk4(&mut self, since: (Option<T>, Option<T>), a: T, b: T) {
        let h = b - a;
        let half = h * T::from_f64(0.5);
        let mid = a + half;
        let y = self.state;
        let (k1, g1) = self.rhs(&y, since, a);
        let (k2, g2) = self.rhs(&y.axpy(half, &k1), since, mid);
        let (k3, g3) = self.rhs(&y.axpy(half, &k2), since, mid);
        let (k4, g4) = self.rhs(&y.axpy(h, &k3), since, b);
        self.stats.denominator_guards += u64::from(g1 + g2 + g3 + g4);
        let sixth = h / T::from_f64(6.0);
        let two = T::from_f64(2.0);
        let sum = k1.axpy(two, &k2).axpy(two, &k3).axpy(T::one(), &k4);
        self.state = y.axpy(sixth, &sum);
        self.stats.substeps += 1;
    }

    /// Advances one step (the last step of a pattern is shortened to end on it).
    /// Returns `Ok(false)` without doing anything once the pattern's end is reached.
    pub fn step(&mut self) -> Result<bool, SimError> {
        self.step_until(self.end)
    }

    /// Advances one step, shortened if needed so as not to pass `limit` (µs).
    fn step_until(&mut self, limit: Micros) -> Result<bool, SimError> {
        let stop = if limit < self.end { limit } else { self.end };
        if self.t >= stop {
            return Ok(false);
        }
        let t0 = self.t;
        let h_us = self.step_us.min(stop.0 - t0.0);
        let h = T::micros_to_seconds(h_us);
        let tiny = T::from_f64(1.0e-9);
        // Step-local time (s) and the µs offset of the last pulse instant reached.
        let mut local = T::zero();
        let mut reached_us: u64 = 0;
        // At most one kink split, and none in a step with a pulse inside (module docs).
        let inside = |o: Option<u64>| o.is_some_and(|o| o > 0 && o < h_us);
        let mut kink_split = !(inside(self.quadriceps.pulse_offset(t0, h_us))
            || inside(self.hamstrings.pulse_offset(t0, h_us)));
        for _ in 0..MAX_SPLITS {
            // Apply the pulses due at the instant reached (a pulse at the step's end
            // belongs to the next step, where its offset is 0).
            let due = |o: Option<u64>| o.is_some_and(|o| o <= reached_us && o < h_us);
            if due(self.quadriceps.pulse_offset(t0, h_us)) {
                self.quadriceps.apply_pulse(&self.params.quadriceps);
                self.stats.pulses += 1;
                continue;
            }
            if due(self.hamstrings.pulse_offset(t0, h_us)) {
                self.hamstrings.apply_pulse(&self.params.hamstrings);
                self.stats.pulses += 1;
                continue;
            }
            if local >= h - tiny {
                break;
            }
            let since = (self.quadriceps.prepare(t0), self.hamstrings.prepare(t0));
            // The end of this sub-interval: the nearest of the step's end, the next
            // pulse inside the step, and (once per step, in a step without a pulse
            // inside) the first kink of Πc.
            let mut end = h;
            if kink_split {
                for k in [
                    MuscleDriver::next_kink(&self.params.quadriceps, since.0, local, h),
                    MuscleDriver::next_kink(&self.params.hamstrings, since.1, local, h),
                ]
                .into_iter()
                .flatten()
                {
                    end = end.min(k);
                    kink_split = false;
                }
            }
            let next_pulse = [
                self.quadriceps.pulse_offset(t0, h_us),
                self.hamstrings.pulse_offset(t0, h_us),
            ]
            .into_iter()
            .flatten()
            .filter(|&o| o > reached_us && o < h_us)
            .min();
            let mut at_pulse = None;
            if let Some(o) = next_pulse {
                let at = T::micros_to_seconds(o);
                if at <= end {
                    end = at;
                    at_pulse = Some(o);
                }
            }
            if end - local > tiny {
                self.rk4(since, local, end);
            }
            local = end;
            if let Some(o) = at_pulse {
                reached_us = o;
            }
        }
        self.t = Micros(t0.0 + h_us);
        self.stats.steps += 1;
        if self.t < self.end {
            self.apply_pulses_now();
        }
        // A slack series element carries no force (module docs of `muscle`).
        for m in [&mut self.state.quadriceps, &mut self.state.hamstrings] {
            if m.f_c < T::zero() {
                m.f_c = T::zero();
                self.stats.slack_resets += 1;
            }
        }
        if !self.state.is_finite() {
            return Err(SimError::Diverged { t_us: self.t.0 });
        }
        Ok(true)
    }

    /// What the model does now.
    pub fn output(&self) -> KneeOutput<T> {
        let p = &self.params;
        let m = |d: &MuscleDriver<'a, T>, mp: &MuscleParams<T>, s: &MuscleState<T>| {
            let drive = d.drive(mp, self.t, T::zero());
            MuscleOutput {
                force: s.f_c,
                recruitment: d.commanded_recruitment(mp, self.t),
                pi_c: drive.pi_c,
                stiffness: s.k_c,
                ce_strain: s.eps_c,
                torque: s.f_c * mp.moment_arm,
            }
        };
        KneeOutput {
            t: self.t,
            theta: self.state.theta,
            theta_dot: self.state.theta_dot,
            quadriceps: m(&self.quadriceps, &p.quadriceps, &self.state.quadriceps),
            hamstrings: m(&self.hamstrings, &p.hamstrings, &self.state.hamstrings),
        }
    }

    /// A simulation that starts at time `t` (µs) in `state`, as [`KneeSimulator::new`]
    /// would be once it had reached `t` in that state: every pulse of the pattern
    /// before `t`, and at `t` if `t` is before the pattern's end, is applied (each
    /// muscle's last pulse and its recruitment, on which Πc and the drive depend), none
    /// integrated. Stepping on from a state a run reached at `t` (a step boundary)
    /// repeats that run's operations from `t` exactly. `config.initial_angle` and
    /// `initial_velocity` are not used; the step is `config.step`. The counters start
    /// at 0 except `pulses`, which counts the pulses applied.
    pub fn resume(
        params: &KneeParams<T>,
        pattern: &Pattern<'a, T>,
        inputs: MuscleInputs,
        config: &SimConfig<T>,
        t: Micros,
        state: KneeState<T>,
    ) -> Result<Self, SimError> {
        let mut sim = Self::new(params, pattern, inputs, config)?;
        if t > sim.end {
            return Err(SimError::PatternTooShort {
                pattern_end_us: sim.end.0,
                duration_us: t.0,
            });
        }
        if !state.is_finite() {
            return Err(SimError::BadInitialState);
        }
        // `new` applied the pulses at 0; a run applies a pulse at its instant when that
        // is before the pattern's end.
        let due = |p: Option<Pulse<T>>, end: Micros| p.is_some_and(|p| p.t <= t && p.t < end);
        while due(sim.quadriceps.next, sim.end) {
            sim.quadriceps.apply_pulse(&sim.params.quadriceps);
            sim.stats.pulses += 1;
        }
        while due(sim.hamstrings.next, sim.end) {
            sim.hamstrings.apply_pulse(&sim.params.hamstrings);
            sim.stats.pulses += 1;
        }
        sim.t = t;
        sim.state = state;
        Ok(sim)
    }
}

/// Simulates `duration` of the knee under `pattern`, calling `sink` with the initial
/// state and then after every `output_every` steps (and at the end). Allocation-free.
///
/// The pattern must last at least `duration`. Returns the run's counters.
pub fn simulate<T: Real>(
    params: &KneeParams<T>,
    pattern: &Pattern<'_, T>,
    inputs: MuscleInputs,
    config: &SimConfig<T>,
    duration: Micros,
    output_every: u32,
    mut sink: impl FnMut(&KneeOutput<T>),
) -> Result<SimStats, SimError> {
    if pattern.end < duration {
        return Err(SimError::PatternTooShort {
            pattern_end_us: pattern.end.0,
            duration_us: duration.0,
        });
    }
    let mut sim = KneeSimulator::new(params, pattern, inputs, config)?;
    let every = u64::from(output_every.max(1));
    sink(&sim.output());
    let mut n: u64 = 0;
    while sim.step_until(duration)? {
        n += 1;
        if n % every == 0 || sim.time() >= duration {
            sink(&sim.output());
        }
    }
    Ok(sim.stats())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pattern::{Channel, Sample};
    use crate::units::{Current, Frequency, PulseWidth};

    fn sample(hz: f32) -> Sample<f32> {
        Sample {
            start: Micros(0),
            pulse_width: PulseWidth::new(300.0).unwrap(),
            amplitude: Current::new(40.0).unwrap(),
            frequency: Frequency::new(hz).unwrap(),
        }
    }

    /// Per step: (sub-intervals, pulses applied inside or at its end) of the f32 model.
    fn steps(hz: [f32; 2], end_us: u64) -> std::vec::Vec<(u64, u64)> {
        let s = [[sample(hz[0])], [sample(hz[1])]];
        let ch = [Channel::new(&s[0]), Channel::new(&s[1])];
        let pattern = Pattern {
            channels: &ch,
            end: Micros(end_us),
        };
        let inputs = MuscleInputs {
            quadriceps: Some(0),
            hamstrings: Some(1),
        };
        let mut k = KneeSimulator::new(
            &KneeParams::<f32>::default(),
            &pattern,
            inputs,
            &SimConfig::default(),
        )
        .unwrap();
        let mut out = std::vec::Vec::new();
        loop {
            let before = k.stats();
            if !k.step().unwrap() {
                break;
            }
            let after = k.stats();
            out.push((
                after.substeps - before.substeps,
                after.pulses - before.pulses,
            ));
        }
        out
    }

    /// On-grid trains (20 Hz, 25 Hz: pulses and the kinks of Πc on the 1 ms grid) never
    /// split a step, although the f32 kink times miss the grid by a few ns.
    #[test]
    fn on_grid_kinks_do_not_split_steps() {
        let s = steps([20.0, 25.0], 1_000_000);
        assert_eq!(s.len(), 1000);
        assert!(s.iter().all(|&(n, _)| n == 1), "{s:?}");
    }

    /// Off-grid trains (33 Hz and 1e6/25 200 Hz: pulses and kinks between grid points;
    /// in the step from 50 ms the hamstrings pulse at 50.400 ms, 97 µs after the
    /// quadriceps' Πc kink 20 ms after its pulse at 30.303 ms): at most two
    /// sub-intervals per step plus one per further pulse, and there are steps split at a
    /// pulse and steps split at a kink.
    #[test]
    fn work_per_step_is_bounded_by_the_pulses_inside() {
        let s = steps([33.0, 1.0e6 / 25_200.0], 1_000_000);
        assert_eq!(s[50], (2, 1));
        assert!(
            s.iter().all(|&(n, p)| n <= 2 + p.saturating_sub(1)),
            "{s:?}"
        );
        assert!(s.iter().any(|&(n, p)| n == 2 && p == 0));
        assert!(s.iter().any(|&(n, p)| n == 2 && p >= 1));
        assert!(s.iter().all(|&(n, p)| n <= 2 || p >= 2));
    }
}

#[cfg(test)]
mod pulse_inside_step_tests {
    use super::*;
    use crate::pattern::{Channel, Sample};
    use crate::units::{Current, Frequency, PulseWidth};

    /// The quadriceps force (N) after `end_us` of a 10 Hz train whose first pulse is at
    /// 3.3 ms, with τc = 8 ms (shorter than a 10 ms step), simulated with steps of
    /// `step_us`.
    fn force(step_us: u64, end_us: u64) -> f64 {
        let s = |start: u64, pw: f64| Sample {
            start: Micros(start),
            pulse_width: PulseWidth::new(pw).unwrap(),
            amplitude: Current::new(40.0).unwrap(),
            frequency: Frequency::new(10.0).unwrap(),
        };
        let samples = [s(0, 0.0), s(3_300, 300.0)];
        let ch = [Channel::new(&samples)];
        let pattern = Pattern {
            channels: &ch,
            end: Micros(end_us),
        };
        let mut p = KneeParams::<f64>::default();
        p.quadriceps.tau_c = 0.008;
        let inputs = MuscleInputs {
            quadriceps: Some(0),
            hamstrings: None,
        };
        let config = SimConfig {
            step: Micros(step_us),
            ..SimConfig::default()
        };
        let mut k = KneeSimulator::new(&p, &pattern, inputs, &config).unwrap();
        while k.step().unwrap() {}
        k.state().quadriceps.f_c
    }

    /// Πc restarts at a pulse inside a step, not at the step's start: with the pulse
    /// 0.3 ms into a 1 ms step and 3.3 ms into a 10 ms one, the force at 30 ms is that of
    /// 100 µs steps, on whose grid the pulse falls, within 1e-4 relative (seen: 7.7e-10
    /// and 6.7e-6; counting Πc from the step's start gave 5.7e-3 too little at 10 ms).
    #[test]
    fn chemical_control_counts_from_a_pulse_inside_a_step() {
        let reference = force(100, 30_000);
        assert!(reference > 1.0, "{reference}");
        for step in [1_000, 10_000] {
            let f = force(step, 30_000);
            assert!(
                ((f - reference) / reference).abs() < 1e-4,
                "step {step} µs: {f} N, 100 µs steps: {reference} N"
            );
        }
    }
}
