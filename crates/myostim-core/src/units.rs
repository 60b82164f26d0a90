//! Typed stimulation quantities.
//!
//! Each quantity is a newtype around the float type whose constructor refuses
//! non-finite and negative values, so that a NaN or a negative width can never reach
//! the model or, later, the output stage. The absolute ceilings of SAFETY.md are
//! constants here: configuration may lower them, nothing can raise them.

use crate::Real;

/// The absolute ceiling of a pulse's phase width (µs). A constant of the code, not a
/// setting (SAFETY.md, "Limits"; paper 1 §2.3.2: PWmax = 420 µs for patient safety).
pub const PULSE_WIDTH_CEILING_US: f64 = 420.0;

/// The device's absolute maximum current (mA): commercial surface stimulators stop at
/// 100–130 mA (SAFETY.md; Hasomed ScienceMode ≤ 130 mA).
pub const DEVICE_MAX_CURRENT_MA: f64 = 130.0;

/// The highest stimulation frequency a pattern sample may ask for (Hz). 200 Hz is the
/// instantaneous rate of a doublet (5 ms spacing); configured limits are lower.
pub const FREQUENCY_CEILING_HZ: f64 = 200.0;

/// Why a quantity was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum UnitError {
    /// NaN or ±∞.
    NotFinite,
    /// Below zero.
    Negative,
}

impl core::error::Error for UnitError {}

impl core::fmt::Display for UnitError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            UnitError::NotFinite => f.write_str("value is not finite"),
            UnitError::Negative => f.write_str("value is negative"),
        }
    }
}

#[inline]
fn checked<T: Real>(value: T) -> Result<T, UnitError> {
    if !value.is_finite() {
        Err(UnitError::NotFinite)
    } else if value < T::zero() {
        Err(UnitError::Negative)
    } else {
        Ok(value)
    }
}

macro_rules! quantity {
    ($(#[$doc:meta])* $name:ident, $unit:literal, $getter:ident) => {
        $(#[$doc])*
        #[derive(Debug, Clone, Copy, PartialEq, PartialOrd, serde::Serialize)]
        #[serde(transparent)]
        pub struct $name<T = f64>(T);

        /// Deserializing goes through the constructor: NaN, ±∞ and negative values
        /// are refused.
        impl<'de, T: Real + serde::Deserialize<'de>> serde::Deserialize<'de> for $name<T> {
            fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
                let v = T::deserialize(d)?;
                Self::new(v).map_err(serde::de::Error::custom)
            }
        }

        impl<T: Real> $name<T> {
            #[doc = concat!("A value in ", $unit, "; refuses NaN, ±∞ and negative values.")]
            #[inline]
            pub fn new(value: T) -> Result<Self, UnitError> {
                checked(value).map(Self)
            }
            /// Zero.
            #[inline]
            pub fn zero() -> Self {
                Self(T::zero())
            }
            #[doc = concat!("The value in ", $unit, ".")]
            #[inline]
            pub fn $getter(self) -> T {
                self.0
            }
            /// True when the value is exactly zero.
            #[inline]
            pub fn is_zero(self) -> bool {
                self.0 == T::zero()
            }
        }
    };
}

quantity!(
    /// Pulse width of one phase (µs).
    PulseWidth,
    "µs",
    us
);
quantity!(
    /// Stimulation current amplitude (mA).
    Current,
    "mA",
    ma
);
quantity!(
    /// Stimulation frequency (Hz).
    Frequency,
    "Hz",
    hz
);

impl<T: Real> Frequency<T> {
    /// The pulse period in whole µs (rounded to nearest), or `None` for 0 Hz.
    /// Pulse timing is integer µs so that it is exact and identical in `f32` and `f64`.
    #[inline]
    pub fn period_us(self) -> Option<u64> {
        // f32: exact integer arithmetic, the same value as the f64 formulation (real.rs).
        self.0.period_us()
    }
}

/// A time on the stimulation clock (µs since the start of the pattern). Integer, so
/// that pulse instants are exact and the same on every platform and float type.
#[derive(
    Debug,
    Clone,
    Copy,
    PartialEq,
    Eq,
    PartialOrd,
    Ord,
    Hash,
    Default,
    serde::Serialize,
    serde::Deserialize,
)]
#[serde(transparent)]
pub struct Micros(pub u64);

impl Micros {
    /// The time in seconds, in the float type `T`.
    #[inline]
    pub fn seconds<T: Real>(self) -> T {
        T::from_f64(self.0 as f64 * 1.0e-6)
    }

    /// The time in seconds as the `f64` nearest to the exact decimal value.
    #[inline]
    pub fn as_seconds_f64(self) -> f64 {
        self.0 as f64 / 1.0e6
    }

    /// The nearest whole µs to a time in seconds; `None` for a negative, non-finite or
    /// too large (> 2^53 µs) time.
    #[inline]
    pub fn from_seconds(t_s: f64) -> Option<Self> {
        if !t_s.is_finite() || t_s < 0.0 {
            return None;
        }
        let us = libm::round(t_s * 1.0e6);
        if us > 9.007_199_254_740_992e15 {
            None
        } else {
            Some(Micros(us as u64))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn constructors_refuse_non_finite_and_negative() {
        for q in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            assert_eq!(PulseWidth::new(q), Err(UnitError::NotFinite));
            assert_eq!(Current::new(q), Err(UnitError::NotFinite));
            assert_eq!(Frequency::new(q), Err(UnitError::NotFinite));
            assert_eq!(PulseWidth::<f32>::new(q as f32), Err(UnitError::NotFinite));
        }
        assert_eq!(PulseWidth::new(-1e-9), Err(UnitError::Negative));
        assert_eq!(Current::new(-3.0), Err(UnitError::Negative));
        assert_eq!(Frequency::<f32>::new(-20.0), Err(UnitError::Negative));
        assert_eq!(PulseWidth::new(250.0).map(|p| p.us()), Ok(250.0));
        assert!(PulseWidth::<f64>::zero().is_zero());
    }

    #[test]
    fn period_is_whole_microseconds() {
        assert_eq!(Frequency::new(20.0).unwrap().period_us(), Some(50_000));
        assert_eq!(Frequency::new(33.0).unwrap().period_us(), Some(30_303));
        assert_eq!(
            Frequency::<f32>::new(40.0).unwrap().period_us(),
            Some(25_000)
        );
        assert_eq!(Frequency::new(0.0).unwrap().period_us(), None);
    }

    #[test]
    fn micros_from_seconds() {
        assert_eq!(Micros::from_seconds(0.25), Some(Micros(250_000)));
        assert_eq!(Micros::from_seconds(1.0e-7), Some(Micros(0)));
        assert_eq!(Micros::from_seconds(-0.1), None);
        assert_eq!(Micros::from_seconds(f64::NAN), None);
        assert!((Micros(1_500_000).seconds::<f64>() - 1.5).abs() < 1e-15);
    }
}
