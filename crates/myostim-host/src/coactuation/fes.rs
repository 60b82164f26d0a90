//! FES profiles from the co-actuation activations (paper 3 §2.5.2; docs/models.md M2): each
//! muscle's activation history inverted through the Hammerstein activation by the
//! host's [`crate::invert::invert_activation`] (activation → excitation by the linear
//! block, excitation → stimulus at a fixed frequency or a fixed intensity).
//!
//! Every muscle shares the activation dynamics and the frequency response; the
//! recruitment threshold and saturation may differ per muscle (default: the same for
//! all, as in paper 3). Frames without a solution have no activation: for the
//! inversion they are filled by linear interpolation between the nearest solved frames
//! (the nearest one at the ends) and listed in [`FesProfiles::filled_frames`]. Every
//! stimulus is held to the stimulator's ceiling (130 mA, 200 Hz), lowered by the limits
//! given ([`FesOptions::limits`]); the samples held are counted per muscle
//! ([`FesProfiles::limited`]).

use myostim_core::activation::{Hammerstein, Recruitment};
use myostim_core::inversion::{Modulation, ReachSummary};

use crate::invert::{invert_activation, profile_ceiling, reach_code};
use crate::{Error, Result};

/// Settings of the FES inversion.
#[derive(Debug, Clone, PartialEq)]
pub struct FesOptions {
    /// The Hammerstein model (its recruitment is the default for every muscle).
    pub model: Hammerstein<f64>,
    /// Per-muscle recruitment (threshold, saturation in mA or µs), in the muscles'
    /// order; empty = the model's for every muscle.
    pub recruitment: Vec<Recruitment<f64>>,
    /// Fixed frequency (intensity profile) or fixed intensity (frequency profile).
    pub modulation: Modulation<f64>,
    /// Moving-average half-width before differentiating (samples).
    pub smoothing_half_width: usize,
    /// Stimulation limits the profiles must stay within, besides the code's ceilings
    /// (130 mA, 200 Hz); the strictest channel in use applies to every muscle.
    pub limits: Option<myostim_core::safety::Limits>,
}

impl Default for FesOptions {
    /// The core's default Hammerstein model, intensity modulated at 30 Hz.
    fn default() -> Self {
        FesOptions {
            model: Hammerstein::default(),
            recruitment: Vec::new(),
            modulation: Modulation::Intensity { frequency_hz: 30.0 },
            smoothing_half_width: 0,
            limits: None,
        }
    }
}

impl FesOptions {
    /// The stimulus column's unit suffix: `mA` for intensity profiles (amplitude), `Hz`
    /// for frequency profiles.
    pub fn stimulus_unit(&self) -> &'static str {
        match self.modulation {
            Modulation::Intensity { .. } => "mA",
            Modulation::Frequency { .. } => "Hz",
        }
    }
}

/// The FES profiles, `[muscle][frame]`.
#[derive(Debug, Clone, PartialEq)]
pub struct FesProfiles {
    /// Muscle names.
    pub muscles: Vec<String>,
    /// Times (s).
    pub t_s: Vec<f64>,
    /// The stimulus: intensity (mA, or µs) or frequency (Hz), see
    /// [`FesOptions::stimulus_unit`]; clamped where unreachable.
    pub stimulus: Vec<Vec<f64>>,
    /// The excitation (dimensionless).
    pub excitation: Vec<Vec<f64>>,
    /// Reach codes ([`reach_code`]: 0 reached, −1 below zero, +1 above saturation).
    pub reach: Vec<Vec<f64>>,
    /// Counts per muscle.
    pub summary: Vec<ReachSummary>,
    /// Per muscle, the samples whose stimulus was lowered to [`FesProfiles::ceiling`].
    pub limited: Vec<usize>,
    /// The ceiling every stimulus is held to (mA or Hz): the code's (130 mA, 200 Hz),
    /// lowered by [`FesOptions::limits`].
    pub ceiling: f64,
    /// Frames filled by interpolation (no solution there).
    pub filled_frames: Vec<usize>,
    /// `mA` or `Hz`.
    pub unit: &'static str,
}

/// Fills NaN entries by linear interpolation; `None` when every entry is NaN.
fn fill_gaps(a: &[f64]) -> Option<Vec<f64>> {
    let known: Vec<usize> = (0..a.len()).filter(|&i| a[i].is_finite()).collect();
    let (&first, &last) = (known.first()?, known.last()?);
    let mut out = a.to_vec();
    for i in 0..a.len() {
        if a[i].is_finite() {
            continue;
        }
        out[i] = if i < first {
            a[first]
        } else if i > last {
            a[last]
        } else {
            let p = known.partition_point(|&k| k < i);
            let (lo, hi) = (known[p - 1], known[p]);
            let w = (i - lo) as f64 / (hi - lo) as f64;
            a[lo] * (1.0 - w) + a[hi] * w
        };
    }
    Some(out)
}

/// Inverts each muscle's activation history (`activation[j]`, sampled at `t_s`, which
/// must be uniform to within 1e-4 of the step; the inversion uses the exact uniform
/// grid from the first to the last time).
pub fn fes_profiles(
    muscles: &[String],
    t_s: &[f64],
    activation: &[Vec<f64>],
    opts: &FesOptions,
) -> Result<FesProfiles> {
    if !opts.recruitment.is_empty() && opts.recruitment.len() != muscles.len() {
        return Err(Error::Inversion(format!(
            "{} recruitment entries for {} muscles",
            opts.recruitment.len(),
            muscles.len()
        )));
    }
    let n = t_s.len();
    if n < 3 || activation.iter().any(|a| a.len() != n) {
        return Err(Error::Inversion(format!(
            "the activation histories must have one value per time, at least 3 ({n} times)"
        )));
    }
    let dt = (t_s[n - 1] - t_s[0]) / (n - 1) as f64;
    if let Some(k) = t_s
        .windows(2)
        .position(|w| ((w[1] - w[0]) - dt).abs() > 1e-4 * dt.abs())
    {
        return Err(Error::Inversion(format!(
            "times are not uniform: sample {} is {} s after the previous, the mean step is {dt} s",
            k + 1,
            t_s[k + 1] - t_s[k]
        )));
    }
    let ceiling = profile_ceiling(&opts.modulation, false, opts.limits.as_ref())?;
    let grid: Vec<f64> = (0..n).map(|i| t_s[0] + i as f64 * dt).collect();
    let filled_frames: Vec<usize> = (0..t_s.len())
        .filter(|&i| activation.iter().any(|a| !a[i].is_finite()))
        .collect();
    let mut out = FesProfiles {
        muscles: muscles.to_vec(),
        t_s: t_s.to_vec(),
        stimulus: Vec::with_capacity(muscles.len()),
        excitation: Vec::with_capacity(muscles.len()),
        reach: Vec::with_capacity(muscles.len()),
        summary: Vec::with_capacity(muscles.len()),
        limited: Vec::with_capacity(muscles.len()),
        ceiling,
        filled_frames,
        unit: opts.stimulus_unit(),
    };
    for (j, name) in muscles.iter().enumerate() {
        let mut model = opts.model;
        if let Some(r) = opts.recruitment.get(j) {
            model.recruitment = *r;
        }
        model
            .validate()
            .map_err(|e| Error::Inversion(format!("muscle '{name}': {e}")))?;
        let a = fill_gaps(&activation[j]).ok_or_else(|| {
            Error::Inversion(format!(
                "muscle '{name}' has no solved frame, so no activation history to invert"
            ))
        })?;
        let mut inv = invert_activation(
            &model,
            opts.modulation,
            &grid,
            &a,
            opts.smoothing_half_width,
        )
        .map_err(|e| Error::Inversion(format!("muscle '{name}': {e}")))?;
        out.limited.push(inv.limit(ceiling));
        out.reach
            .push(inv.reach.iter().map(|r| reach_code(*r)).collect());
        out.stimulus.push(inv.stimulus);
        out.excitation.push(inv.excitation);
        out.summary.push(inv.summary);
    }
    Ok(out)
}
