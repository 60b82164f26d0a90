//! Inversion of the Hammerstein activation (paper 3 §2.5.2; docs/models.md M2): from an
//! activation history back to the excitation, then to a stimulus profile.
//!
//! ## Activation → excitation ([`excitation_from_activation`])
//!
//! The linear block `k1·ä + k2·ȧ + a = e` ([`LinearActivation`]) is solved for `e`
//! sample by sample, `ȧ` and `ä` estimated from the sampled history `a_n` (interval `h`
//! seconds):
//!
//! 1. optional smoothing: a centred moving average of `2w + 1` samples (`w` =
//!    [`InversionOptions::smoothing_half_width`], shrunk near the ends so it stays
//!    centred), because differentiation amplifies noise (the paper smooths too);
//! 2. finite differences: central differences inside (`ȧ ≈ (a₊ − a₋)/2h`,
//!    `ä ≈ (a₊ − 2a + a₋)/h²`), the second-order one-sided formulas at the two ends.
//!    The paper differentiates by backward differences and interpolates the last values
//!    with splines so that none is lost; for a recorded (offline) history the central
//!    differences are the same stencil shifted by one sample, their error is O(h²)
//!    instead of O(h) with no half-sample lag, and the one-sided formulas keep every
//!    sample. A history of fewer than three samples is refused.
//! 3. the regime (`Tr = Trise` or `Tfall`) from the sign of `ȧ` (as
//!    [`LinearActivation::excitation`]).
//!
//! ## Excitation → stimulus ([`stimulus_from_excitation`])
//!
//! `e = Su(U)·Sf(f)` with one of the two held:
//!
//! * fixed frequency `f` (amplitude in mA, or pulse width in µs, modulation):
//!   `Su = e/Sf(f)`, `U = Uthr + Su·(Usat − Uthr)`;
//! * fixed intensity `U`: `Sf = e/Su(U)`, `f = Sf⁻¹` ([`FrequencyResponse::frequency`]),
//!   at most `max_frequency` (Hz).
//!
//! Unreachable requests are clamped and reported per sample ([`Reach`]), never NaN:
//! `e < 0` (the history falls faster than the relaxation allows) gives the lowest
//! stimulus (`U = Uthr`, or `f = 0`) and [`Reach::BelowZero`]; an `e` above what the
//! held parameter allows (`Su > 1`, or `Sf` beyond `Sf(max_frequency)`) gives the
//! saturating stimulus and [`Reach::AboveSaturation`]. A fixed intensity at or below
//! threshold (`Su = 0`) can only give `e = 0`: every positive request is then reported
//! above saturation, at `max_frequency`.
//!
//! Round-trip accuracy (simulate a stimulus through [`LinearActivation::step`], invert):
//! see `tests/tests/muscle_models.rs` and `docs/muscle-models.md`.
//!
//! Everything works on caller-provided slices: no allocation.

// `!(x > y)` is deliberate here: it is true for NaN, which must fail every such test.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use crate::activation::{FrequencyResponse, Hammerstein, LinearActivation};
use crate::Real;

/// Whether a requested excitation could be produced.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Reach {
    /// Produced exactly (within the model).
    #[default]
    Reached,
    /// The excitation asked for is negative: the lowest stimulus is given instead.
    BelowZero,
    /// The excitation asked for is beyond saturation (or, at fixed intensity, beyond
    /// what `max_frequency` gives): the saturating stimulus is given instead.
    AboveSaturation,
}

/// How to differentiate the activation history.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct InversionOptions {
    /// Half-width `w` (samples) of the centred moving average applied before
    /// differentiating; 0 for none.
    pub smoothing_half_width: usize,
}

/// Which stimulus parameter is modulated.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Modulation<T = f64> {
    /// Intensity (amplitude in mA or pulse width in µs, as the recruitment's units)
    /// modulated at this fixed frequency (Hz).
    Intensity {
        /// The fixed frequency (Hz).
        frequency_hz: T,
    },
    /// Frequency modulated at this fixed intensity (mA or µs).
    Frequency {
        /// The fixed intensity (mA or µs).
        intensity: T,
        /// The highest frequency allowed (Hz).
        max_frequency_hz: T,
    },
}

/// Why an inversion was refused.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum InversionError {
    /// Fewer than three samples.
    TooShort {
        /// Samples given.
        len: usize,
    },
    /// An output slice is not as long as the input.
    LengthMismatch {
        /// Input samples.
        expected: usize,
        /// Output slice length.
        got: usize,
    },
    /// The sample interval is not positive and finite.
    BadInterval,
    /// A sample is NaN or infinite.
    NotFinite {
        /// Its index.
        index: usize,
    },
    /// The fixed frequency or intensity (or the maximum frequency) is not finite and
    /// non-negative, or a model parameter is out of range.
    BadSetting,
}

impl core::error::Error for InversionError {}

impl core::fmt::Display for InversionError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match *self {
            InversionError::TooShort { len } => write!(
                f,
                "an activation history needs at least 3 samples to be differentiated, got {len}"
            ),
            InversionError::LengthMismatch { expected, got } => write!(
                f,
                "output slice has {got} entries, the input has {expected}"
            ),
            InversionError::BadInterval => {
                write!(f, "the sample interval must be positive and finite (s)")
            }
            InversionError::NotFinite { index } => write!(f, "sample {index} is not finite"),
            InversionError::BadSetting => write!(
                f,
                "the fixed frequency/intensity or a model parameter is out of range"
            ),
        }
    }
}

/// Counts of a stimulus inversion.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ReachSummary {
    /// Samples reached.
    pub reached: usize,
    /// Samples below zero (clamped to the lowest stimulus).
    pub below_zero: usize,
    /// Samples above saturation (clamped to the saturating stimulus).
    pub above_saturation: usize,
    /// Index of the first unreachable sample, if any.
    pub first_unreachable: Option<usize>,
}

impl ReachSummary {
    fn count(&mut self, i: usize, r: Reach) {
        match r {
            Reach::Reached => self.reached += 1,
            Reach::BelowZero => self.below_zero += 1,
            Reach::AboveSaturation => self.above_saturation += 1,
        }
        if r != Reach::Reached && self.first_unreachable.is_none() {
            self.first_unreachable = Some(i);
        }
    }
}

/// The (possibly smoothed) activation at sample `i`.
fn smoothed<T: Real>(a: &[T], i: usize, w: usize) -> T {
    let n = a.len();
    // Shrink the window near the ends so that it stays centred.
    let half = w.min(i).min(n.saturating_sub(1).saturating_sub(i));
    let lo = i - half;
    let hi = i + half;
    let mut sum = T::zero();
    let mut count = 0u32;
    for x in a.iter().take(hi + 1).skip(lo) {
        sum += *x;
        count += 1;
    }
    if count == 0 {
        T::zero()
    } else {
        sum / T::from_f64(f64::from(count))
    }
}

/// The excitation `e_n` (dimensionless) that produces the activation history
/// `activation` sampled every `dt` seconds, written into `excitation` (same length).
pub fn excitation_from_activation<T: Real>(
    dynamics: &LinearActivation<T>,
    dt: T,
    activation: &[T],
    options: InversionOptions,
    excitation: &mut [T],
) -> Result<(), InversionError> {
    let n = activation.len();
    if n < 3 {
        return Err(InversionError::TooShort { len: n });
    }
    if excitation.len() != n {
        return Err(InversionError::LengthMismatch {
            expected: n,
            got: excitation.len(),
        });
    }
    if !(dt.is_finite() && dt > T::zero()) {
        return Err(InversionError::BadInterval);
    }
    if dynamics.validate().is_err() {
        return Err(InversionError::BadSetting);
    }
    if let Some(index) = activation.iter().position(|x| !x.is_finite()) {
        return Err(InversionError::NotFinite { index });
    }
    let w = options.smoothing_half_width;
    let s = |i: usize| smoothed(activation, i, w);
    let two = T::from_f64(2.0);
    let half = T::from_f64(0.5);
    let dt2 = dt * dt;
    for (i, e) in excitation.iter_mut().enumerate() {
        let (a, a_dot, a_ddot) = if i == 0 {
            let (a0, a1, a2, a3) = (s(0), s(1), s(2), s(3.min(n - 1)));
            let d1 = (-T::from_f64(3.0) * a0 + T::from_f64(4.0) * a1 - a2) * half / dt;
            // Second-order one-sided second derivative needs four points.
            let d2 = if n >= 4 {
                (two * a0 - T::from_f64(5.0) * a1 + T::from_f64(4.0) * a2 - a3) / dt2
            } else {
                (a0 - two * a1 + a2) / dt2
            };
            (a0, d1, d2)
        } else if i == n - 1 {
            let (a0, a1, a2) = (s(i), s(i - 1), s(i - 2));
            let a3 = if n >= 4 { s(i - 3) } else { a2 };
            let d1 = (T::from_f64(3.0) * a0 - T::from_f64(4.0) * a1 + a2) * half / dt;
            let d2 = if n >= 4 {
                (two * a0 - T::from_f64(5.0) * a1 + T::from_f64(4.0) * a2 - a3) / dt2
            } else {
                (a0 - two * a1 + a2) / dt2
            };
            (a0, d1, d2)
        } else {
            let (am, a0, ap) = (s(i - 1), s(i), s(i + 1));
            (a0, (ap - am) * half / dt, (ap - two * a0 + am) / dt2)
        };
        *e = dynamics.excitation(a, a_dot, a_ddot);
    }
    Ok(())
}

/// The stimulus for excitation `e` (dimensionless) under `modulation`: the intensity
/// (mA or µs) at the fixed frequency, or the frequency (Hz) at the fixed intensity, and
/// whether it was reachable. The settings are not checked here
/// ([`stimulus_from_excitation`] checks them once for a whole history).
pub fn stimulus_for<T: Real>(
    model: &Hammerstein<T>,
    modulation: Modulation<T>,
    e: T,
) -> (T, Reach) {
    let rec = &model.recruitment;
    match modulation {
        Modulation::Intensity { frequency_hz } => {
            let sf = model.frequency.sf(frequency_hz);
            if !(e > T::zero()) {
                // e = 0 is reached by any intensity at or below threshold.
                let reach = if e < T::zero() {
                    Reach::BelowZero
                } else {
                    Reach::Reached
                };
                return (rec.threshold, reach);
            }
            if !(sf > T::zero()) {
                return (rec.saturation, Reach::AboveSaturation);
            }
            let su = e / sf;
            if su > T::one() {
                (rec.saturation, Reach::AboveSaturation)
            } else {
                (rec.intensity(su), Reach::Reached)
            }
        }
        Modulation::Frequency {
            intensity,
            max_frequency_hz,
        } => {
            if !(e > T::zero()) {
                let reach = if e < T::zero() {
                    Reach::BelowZero
                } else {
                    Reach::Reached
                };
                return (T::zero(), reach);
            }
            let su = rec.su(intensity);
            if !(su > T::zero()) {
                return (max_frequency_hz, Reach::AboveSaturation);
            }
            frequency_for(&model.frequency, e / su, max_frequency_hz)
        }
    }
}

fn frequency_for<T: Real>(fr: &FrequencyResponse<T>, sf: T, max_frequency_hz: T) -> (T, Reach) {
    if sf >= fr.sf(max_frequency_hz) {
        return (max_frequency_hz, Reach::AboveSaturation);
    }
    match fr.frequency(sf) {
        Some(f) if f <= max_frequency_hz => (f, Reach::Reached),
        _ => (max_frequency_hz, Reach::AboveSaturation),
    }
}

/// Inverts an excitation history into a stimulus profile: `stimulus[i]` is the
/// intensity (mA or µs) or frequency (Hz) per `modulation`, `reach[i]` whether it was
/// reachable. Returns the counts.
pub fn stimulus_from_excitation<T: Real>(
    model: &Hammerstein<T>,
    modulation: Modulation<T>,
    excitation: &[T],
    stimulus: &mut [T],
    reach: &mut [Reach],
) -> Result<ReachSummary, InversionError> {
    let n = excitation.len();
    for got in [stimulus.len(), reach.len()] {
        if got != n {
            return Err(InversionError::LengthMismatch { expected: n, got });
        }
    }
    if model.validate().is_err() {
        return Err(InversionError::BadSetting);
    }
    let ok = |x: T| x.is_finite() && x >= T::zero();
    let valid = match modulation {
        Modulation::Intensity { frequency_hz } => ok(frequency_hz),
        Modulation::Frequency {
            intensity,
            max_frequency_hz,
        } => ok(intensity) && ok(max_frequency_hz),
    };
    if !valid {
        return Err(InversionError::BadSetting);
    }
    if let Some(index) = excitation.iter().position(|x| !x.is_finite()) {
        return Err(InversionError::NotFinite { index });
    }
    let mut summary = ReachSummary::default();
    for (i, ((e, s), r)) in excitation
        .iter()
        .zip(stimulus.iter_mut())
        .zip(reach.iter_mut())
        .enumerate()
    {
        let (value, rr) = stimulus_for(model, modulation, *e);
        *s = value;
        *r = rr;
        summary.count(i, rr);
    }
    Ok(summary)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stimulus_regions_at_fixed_frequency() {
        let m = Hammerstein::<f64>::default();
        let f = 30.0; // Sf = 1 at fCF
        let md = Modulation::Intensity { frequency_hz: f };
        assert_eq!(stimulus_for(&m, md, -0.1), (20.0, Reach::BelowZero));
        assert_eq!(stimulus_for(&m, md, 0.0), (20.0, Reach::Reached));
        let (u, r) = stimulus_for(&m, md, 0.25);
        assert!((u - 30.0).abs() < 1e-9 && r == Reach::Reached, "{u}");
        assert_eq!(stimulus_for(&m, md, 1.2), (60.0, Reach::AboveSaturation));
    }

    #[test]
    fn stimulus_regions_at_fixed_intensity() {
        let m = Hammerstein::<f64>::default();
        let md = Modulation::Frequency {
            intensity: 60.0,
            max_frequency_hz: 100.0,
        };
        let (f, r) = stimulus_for(&m, md, 1.0);
        assert!((f - 30.0).abs() < 1e-9 && r == Reach::Reached, "{f}");
        assert_eq!(stimulus_for(&m, md, 2.6), (100.0, Reach::AboveSaturation));
        assert_eq!(stimulus_for(&m, md, -1.0), (0.0, Reach::BelowZero));
        // Below threshold nothing positive is reachable.
        let md = Modulation::Frequency {
            intensity: 10.0,
            max_frequency_hz: 100.0,
        };
        assert_eq!(stimulus_for(&m, md, 0.1), (100.0, Reach::AboveSaturation));
    }

    #[test]
    fn differentiation_is_exact_on_a_quadratic() {
        // a(t) = 0.2 + 0.5t + 3t² on the falling regime is absent (ȧ > 0 throughout):
        // e = k1·6 + k2·(0.5 + 6t) + a exactly with second-order stencils.
        let d = LinearActivation::<f64>::default();
        let h = 1e-3;
        let a: [f64; 20] = core::array::from_fn(|i| {
            let t = i as f64 * h;
            0.2 + 0.5 * t + 3.0 * t * t
        });
        let mut e = [0.0; 20];
        excitation_from_activation(&d, h, &a, InversionOptions::default(), &mut e).unwrap();
        let (k1, k2) = d.coefficients(true);
        for (i, ei) in e.iter().enumerate() {
            let t = i as f64 * h;
            let want = k1 * 6.0 + k2 * (0.5 + 6.0 * t) + a[i];
            assert!((ei - want).abs() < 1e-9, "{i}: {ei} vs {want}");
        }
    }

    #[test]
    fn refusals() {
        let d = LinearActivation::<f64>::default();
        let mut e = [0.0; 2];
        assert_eq!(
            excitation_from_activation(&d, 1e-3, &[0.0, 0.1], InversionOptions::default(), &mut e),
            Err(InversionError::TooShort { len: 2 })
        );
        let mut e = [0.0; 3];
        assert_eq!(
            excitation_from_activation(
                &d,
                1e-3,
                &[0.0, f64::NAN, 0.1],
                InversionOptions::default(),
                &mut e
            ),
            Err(InversionError::NotFinite { index: 1 })
        );
        assert_eq!(
            excitation_from_activation(&d, 0.0, &[0.0; 3], InversionOptions::default(), &mut e),
            Err(InversionError::BadInterval)
        );
    }
}
