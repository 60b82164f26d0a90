//! Model inversion over whole histories (docs/models.md M2; paper 3 §2.5.2): an activation
//! history → excitation → stimulus profile, with the unreachable samples reported, and
//! paper 2's activation scaling fit (eq. 10).

// `!(x > y)` is deliberate here: it is true for NaN, which must fail every such test.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use std::io::Write;

use myostim_core::activation::{FrequencyResponse, Hammerstein, LinearActivation, Recruitment};
use myostim_core::inversion::{
    excitation_from_activation, stimulus_from_excitation, InversionOptions, Modulation, Reach,
    ReachSummary,
};

use myostim_core::safety::{ChannelLimits, Limits};
use myostim_core::units::{DEVICE_MAX_CURRENT_MA, FREQUENCY_CEILING_HZ, PULSE_WIDTH_CEILING_US};

use crate::csvtable::{write_columns, CsvTable};
use crate::{Error, Result};

/// The Hammerstein model from its parameters: recruitment threshold and saturation (mA,
/// or µs for pulse-width modulation), fusion frequency fCF (Hz), a2, R (Hz), Te, Trise,
/// Tfall (s); validated.
#[allow(clippy::too_many_arguments)]
pub fn hammerstein(
    threshold: f64,
    saturation: f64,
    fusion_frequency_hz: f64,
    a2: f64,
    r_hz: f64,
    te_s: f64,
    t_rise_s: f64,
    t_fall_s: f64,
) -> Result<Hammerstein<f64>> {
    let m = Hammerstein {
        recruitment: Recruitment {
            threshold,
            saturation,
        },
        frequency: FrequencyResponse {
            fusion_frequency: fusion_frequency_hz,
            a2,
            r: r_hz,
        },
        dynamics: LinearActivation {
            te: te_s,
            t_rise: t_rise_s,
            t_fall: t_fall_s,
        },
    };
    m.validate().map_err(|e| Error::Inversion(e.to_string()))?;
    Ok(m)
}

/// The result of an inversion, one entry per sample.
#[derive(Debug, Clone, PartialEq)]
pub struct Inversion {
    /// Time (s).
    pub t_s: Vec<f64>,
    /// The activation inverted (dimensionless).
    pub activation: Vec<f64>,
    /// The excitation it needs (dimensionless; may be < 0 or above what is reachable).
    pub excitation: Vec<f64>,
    /// The stimulus: intensity (mA or µs) at the fixed frequency, or frequency (Hz) at
    /// the fixed intensity; clamped where unreachable.
    pub stimulus: Vec<f64>,
    /// Whether each sample was reachable.
    pub reach: Vec<Reach>,
    /// Counts and the first unreachable sample.
    pub summary: ReachSummary,
    /// Whether each sample's stimulus was lowered to the ceiling ([`Inversion::limit`]).
    pub limited: Vec<bool>,
    /// The ceiling the stimulus was held to (mA, µs or Hz; ∞ until [`Inversion::limit`]).
    pub ceiling: f64,
}

/// What a profile's stimulus is, for its ceiling.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StimulusKind {
    /// Amplitude (mA).
    AmplitudeMa,
    /// Pulse width (µs).
    PulseWidthUs,
    /// Frequency (Hz).
    FrequencyHz,
}

impl StimulusKind {
    /// The stimulus of `modulation`: the intensity (`pulse_width`: in µs, else mA) at a
    /// fixed frequency, or the frequency at a fixed intensity.
    pub fn of(modulation: &Modulation<f64>, pulse_width: bool) -> Self {
        match (modulation, pulse_width) {
            (Modulation::Frequency { .. }, _) => StimulusKind::FrequencyHz,
            (Modulation::Intensity { .. }, true) => StimulusKind::PulseWidthUs,
            (Modulation::Intensity { .. }, false) => StimulusKind::AmplitudeMa,
        }
    }

    /// The unit's name.
    pub fn unit(self) -> &'static str {
        match self {
            StimulusKind::AmplitudeMa => "mA",
            StimulusKind::PulseWidthUs => "µs",
            StimulusKind::FrequencyHz => "Hz",
        }
    }

    /// The most a stimulator may be asked for: the code's ceiling (130 mA, 420 µs,
    /// 200 Hz), lowered by `limits` if given (the strictest of its channels in use).
    pub fn ceiling(self, limits: Option<&Limits>) -> f64 {
        let channels = limits.map_or(&[][..], |l| {
            &l.channels[..usize::from(l.channel_count).min(l.channels.len())]
        });
        let strictest =
            |f: fn(&ChannelLimits) -> f64| channels.iter().map(f).fold(f64::INFINITY, f64::min);
        match self {
            StimulusKind::AmplitudeMa => {
                DEVICE_MAX_CURRENT_MA.min(strictest(|c| f64::from(c.max_amplitude_ua) / 1000.0))
            }
            StimulusKind::PulseWidthUs => {
                PULSE_WIDTH_CEILING_US.min(strictest(|c| f64::from(c.max_phase_width_us)))
            }
            StimulusKind::FrequencyHz => {
                FREQUENCY_CEILING_HZ.min(strictest(|c| f64::from(c.max_frequency_mhz) / 1000.0))
            }
        }
    }
}

/// The ceilings of a profile under `modulation` (`pulse_width`: intensities in µs, else
/// mA): the stimulus's ceiling ([`StimulusKind::ceiling`]), after checking that the
/// fixed frequency or intensity is itself within its ceiling (an error naming it and the
/// ceiling otherwise).
pub fn profile_ceiling(
    modulation: &Modulation<f64>,
    pulse_width: bool,
    limits: Option<&Limits>,
) -> Result<f64> {
    let intensity_kind = if pulse_width {
        StimulusKind::PulseWidthUs
    } else {
        StimulusKind::AmplitudeMa
    };
    let over = |what: &str, v: f64, kind: StimulusKind| -> Result<()> {
        let c = kind.ceiling(limits);
        if v.is_finite() && v > 0.0 && v <= c {
            Ok(())
        } else {
            Err(Error::Inversion(format!(
                "{what} = {v} {u} is outside (0, {c}] {u} (the stimulator's ceiling{})",
                if limits.is_some() {
                    " and the limits"
                } else {
                    ""
                },
                u = kind.unit()
            )))
        }
    };
    match *modulation {
        Modulation::Intensity { frequency_hz } => {
            over(
                "the fixed frequency",
                frequency_hz,
                StimulusKind::FrequencyHz,
            )?;
        }
        Modulation::Frequency {
            intensity,
            max_frequency_hz,
        } => {
            over("the fixed intensity", intensity, intensity_kind)?;
            over(
                "the highest frequency",
                max_frequency_hz,
                StimulusKind::FrequencyHz,
            )?;
        }
    }
    Ok(StimulusKind::of(modulation, pulse_width).ceiling(limits))
}

/// Lowers every stimulus above `ceiling` to it; returns how many were (each is flagged
/// in `limited`, and counted as unreachable in the summary's first unreachable sample).
pub fn limit_stimulus(stimulus: &mut [f64], limited: &mut [bool], ceiling: f64) -> usize {
    let mut n = 0;
    for (s, l) in stimulus.iter_mut().zip(limited.iter_mut()) {
        if *s > ceiling {
            *s = ceiling;
            *l = true;
            n += 1;
        }
    }
    n
}

impl Inversion {
    /// Holds the stimulus to `ceiling` (see [`limit_stimulus`]); returns how many
    /// samples were lowered.
    pub fn limit(&mut self, ceiling: f64) -> usize {
        self.ceiling = ceiling;
        limit_stimulus(&mut self.stimulus, &mut self.limited, ceiling)
    }

    /// How many samples were lowered to the ceiling.
    pub fn limited_count(&self) -> usize {
        self.limited.iter().filter(|l| **l).count()
    }
}

impl Inversion {
    /// Writes the result as CSV; `stimulus_name` is the stimulus column's name
    /// (`amplitude_mA`, `pulse_width_us` or `frequency_Hz`); the `reach` column holds
    /// [`reach_code`], the `limited` column 1 where the stimulus was lowered to the
    /// ceiling ([`Inversion::limit`]), else 0.
    pub fn write_csv(&self, w: &mut dyn Write, stimulus_name: &str) -> std::io::Result<()> {
        let codes: Vec<f64> = self.reach.iter().map(|r| reach_code(*r)).collect();
        let limited: Vec<f64> = self
            .limited
            .iter()
            .map(|&l| f64::from(u8::from(l)))
            .collect();
        write_columns(
            w,
            &[
                ("t_s", &self.t_s),
                ("activation", &self.activation),
                ("excitation", &self.excitation),
                (stimulus_name, &self.stimulus),
                ("reach", &codes),
                ("limited", &limited),
            ],
        )
    }
}

/// The `reach` column's code: 0 reached, −1 below zero (the lowest stimulus given),
/// +1 above saturation (the saturating stimulus given).
pub fn reach_code(r: Reach) -> f64 {
    match r {
        Reach::Reached => 0.0,
        Reach::BelowZero => -1.0,
        Reach::AboveSaturation => 1.0,
    }
}

/// Inverts an activation history sampled uniformly at `t_s` (s; the spacing may vary
/// by at most 1e-6 relative).
pub fn invert_activation(
    model: &Hammerstein<f64>,
    modulation: Modulation<f64>,
    t_s: &[f64],
    activation: &[f64],
    smoothing_half_width: usize,
) -> Result<Inversion> {
    let n = t_s.len();
    if activation.len() != n {
        return Err(Error::Inversion(format!(
            "activation has {} samples, t_s has {n}",
            activation.len()
        )));
    }
    if n < 3 {
        return Err(Error::Inversion(format!(
            "an activation history needs at least 3 samples, got {n}"
        )));
    }
    let dt = (t_s[n - 1] - t_s[0]) / (n - 1) as f64;
    if !(dt.is_finite() && dt > 0.0) {
        return Err(Error::Inversion(
            "t_s must increase (uniform sampling)".into(),
        ));
    }
    let first = t_s[1] - t_s[0];
    if let Some(k) = t_s
        .windows(2)
        .position(|w| ((w[1] - w[0]) - first).abs() > 1e-6 * first.abs())
    {
        return Err(Error::Inversion(format!(
            "t_s is not uniformly sampled: sample {} is {} s after the previous, the first step is {first} s",
            k + 1,
            t_s[k + 1] - t_s[k]
        )));
    }
    let err = |e: myostim_core::inversion::InversionError| Error::Inversion(e.to_string());
    let mut excitation = vec![0.0; n];
    excitation_from_activation(
        &model.dynamics,
        dt,
        activation,
        InversionOptions {
            smoothing_half_width,
        },
        &mut excitation,
    )
    .map_err(err)?;
    let mut stimulus = vec![0.0; n];
    let mut reach = vec![Reach::Reached; n];
    let summary =
        stimulus_from_excitation(model, modulation, &excitation, &mut stimulus, &mut reach)
            .map_err(err)?;
    Ok(Inversion {
        t_s: t_s.to_vec(),
        activation: activation.to_vec(),
        excitation,
        stimulus,
        reach,
        summary,
        limited: vec![false; n],
        ceiling: f64::INFINITY,
    })
}

/// Reads `t_s` and `activation` from a table and inverts.
pub fn invert_table(
    model: &Hammerstein<f64>,
    modulation: Modulation<f64>,
    table: &CsvTable,
    smoothing_half_width: usize,
) -> Result<Inversion> {
    let t = table.require_increasing("t_s")?;
    let a = table.require("activation")?;
    invert_activation(model, modulation, t, a, smoothing_half_width).map_err(|e| match e {
        Error::Inversion(m) => match table.origin() {
            Some(o) => Error::Inversion(format!("{o}: {m}")),
            None => Error::Inversion(m),
        },
        other => other,
    })
}

/// Paper 2's activation scaling (eq. 10): `a_ref ≈ (a_model − C1)/C2`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScalingFit {
    /// Offset C1 (dimensionless).
    pub c1: f64,
    /// Scale C2 (dimensionless).
    pub c2: f64,
    /// Σ (a_ref − (a_model − C1)/C2)² at the optimum.
    pub residual: f64,
    /// √(residual/n).
    pub rms: f64,
}

/// Fits C1, C2 in `min Σ (a_ref − (a_model − C1)/C2)²`. With `p = 1/C2`, `q = −C1/C2`
/// the model is `a_ref ≈ p·a_model + q`, linear in (p, q): the ordinary least-squares
/// line of a_ref on a_model is the exact minimiser of the same objective, and
/// `C2 = 1/p`, `C1 = −q/p`. Refused when a_model is constant (no slope to fit) or the
/// fitted slope is 0 (C2 infinite).
pub fn fit_activation_scaling(a_ref: &[f64], a_model: &[f64]) -> Result<ScalingFit> {
    let n = a_ref.len();
    if a_model.len() != n {
        return Err(Error::Identification(format!(
            "a_ref has {n} samples, a_model has {}",
            a_model.len()
        )));
    }
    if n < 2 {
        return Err(Error::Identification(format!(
            "the scaling fit needs at least 2 samples, got {n}"
        )));
    }
    for (name, v) in [("a_ref", a_ref), ("a_model", a_model)] {
        if let Some(k) = v.iter().position(|x| !x.is_finite()) {
            return Err(Error::Identification(format!("{name}[{k}] is not finite")));
        }
    }
    let nf = n as f64;
    let mx = a_model.iter().sum::<f64>() / nf;
    let my = a_ref.iter().sum::<f64>() / nf;
    let sxx: f64 = a_model.iter().map(|x| (x - mx) * (x - mx)).sum();
    let sxy: f64 = a_model
        .iter()
        .zip(a_ref)
        .map(|(x, y)| (x - mx) * (y - my))
        .sum();
    let scale = a_model.iter().fold(0.0f64, |m, x| m.max(x.abs())).max(1.0);
    if !(sxx > 1e-24 * nf * scale * scale) {
        return Err(Error::Identification(
            "a_model is constant: C1 and C2 cannot be told apart".into(),
        ));
    }
    let p = sxy / sxx;
    let q = my - p * mx;
    if !(p.abs() > 1e-12) {
        return Err(Error::Identification(
            "a_ref does not vary with a_model: C2 would be infinite".into(),
        ));
    }
    let c2 = 1.0 / p;
    let c1 = -q / p;
    let residual: f64 = a_model
        .iter()
        .zip(a_ref)
        .map(|(x, y)| {
            let r = y - (x - c1) / c2;
            r * r
        })
        .sum();
    Ok(ScalingFit {
        c1,
        c2,
        residual,
        rms: (residual / nf).sqrt(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scaling_fit_recovers_known_constants() {
        let a_ref: Vec<f64> = (0..50).map(|i| (i as f64 * 0.13).sin().abs()).collect();
        let (c1, c2) = (0.07, 1.35);
        let a_model: Vec<f64> = a_ref.iter().map(|a| c2 * a + c1).collect();
        let f = fit_activation_scaling(&a_ref, &a_model).unwrap();
        assert!(
            (f.c1 - c1).abs() < 1e-12 && (f.c2 - c2).abs() < 1e-12,
            "{f:?}"
        );
        assert!(f.residual < 1e-24);
        let e = fit_activation_scaling(&a_ref, &[0.5; 50]).unwrap_err();
        assert!(e.to_string().contains("a_model is constant"));
    }

    #[test]
    fn scaling_fit_is_the_least_squares_optimum() {
        // With noise the residual is smallest at the fit: perturbing C1 or C2 raises it.
        let a_ref: Vec<f64> = (0..80)
            .map(|i| 0.5 + 0.4 * (i as f64 * 0.1).sin())
            .collect();
        let a_model: Vec<f64> = a_ref
            .iter()
            .enumerate()
            .map(|(i, a)| 1.2 * a + 0.05 + 0.01 * ((i * 7919 % 13) as f64 - 6.0) / 6.0)
            .collect();
        let f = fit_activation_scaling(&a_ref, &a_model).unwrap();
        let cost = |c1: f64, c2: f64| -> f64 {
            a_model
                .iter()
                .zip(&a_ref)
                .map(|(x, y)| (y - (x - c1) / c2).powi(2))
                .sum()
        };
        assert!((cost(f.c1, f.c2) - f.residual).abs() < 1e-15);
        for (d1, d2) in [(1e-4, 0.0), (-1e-4, 0.0), (0.0, 1e-4), (0.0, -1e-4)] {
            assert!(cost(f.c1 + d1, f.c2 + d2) > f.residual);
        }
    }

    #[test]
    fn refuses_non_uniform_sampling() {
        let m = Hammerstein::default();
        let md = Modulation::Intensity { frequency_hz: 30.0 };
        let e = invert_activation(&m, md, &[0.0, 0.001, 0.003, 0.004], &[0.1; 4], 0).unwrap_err();
        assert!(
            e.to_string().contains("not uniformly sampled: sample 2"),
            "{e}"
        );
    }
}
