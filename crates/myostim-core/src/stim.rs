//! Biphasic, charge-balanced pulses in integer units, and the commands that ask for
//! them.
//!
//! What leaves the safety supervisor is a [`BiphasicPulse`]: two phases of opposite
//! polarity separated by an interphase gap. Widths are whole µs and amplitudes whole
//! µA, so a phase's charge is an exact integer in pC (µA·µs) and the balance of the two
//! phases is checked exactly, with no floating-point drift. What enters the supervisor
//! is a [`PulseCommand`] in the float type of its source (a pattern player, a
//! controller, a host link), which may hold anything, NaN included.

use crate::Real;

/// One phase of a pulse.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Hash, Default, serde::Serialize, serde::Deserialize,
)]
pub struct Phase {
    /// Current amplitude (µA).
    pub amplitude_ua: u32,
    /// Width (µs).
    pub width_us: u32,
}

impl Phase {
    /// The phase's charge (pC = µA·µs), exact.
    #[inline]
    pub fn charge_pc(&self) -> u64 {
        u64::from(self.amplitude_ua) * u64::from(self.width_us)
    }
}

/// A biphasic pulse as the output stage delivers it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub struct BiphasicPulse {
    /// Leading-edge time (µs on the stimulation clock).
    pub t_us: u64,
    /// Output channel.
    pub channel: u8,
    /// The first (cathodic, stimulating) phase.
    pub first: Phase,
    /// Gap between the phases (µs).
    pub interphase_gap_us: u32,
    /// The second (anodic, balancing) phase.
    pub second: Phase,
}

impl BiphasicPulse {
    /// A symmetric pulse: the second phase mirrors the first, so the charge balances
    /// exactly.
    pub fn symmetric(t_us: u64, channel: u8, phase: Phase, interphase_gap_us: u32) -> Self {
        BiphasicPulse {
            t_us,
            channel,
            first: phase,
            interphase_gap_us,
            second: phase,
        }
    }

    /// True when both phases carry exactly the same charge.
    #[inline]
    pub fn is_balanced(&self) -> bool {
        self.first.charge_pc() == self.second.charge_pc()
    }

    /// Total duration, first edge to last (µs).
    #[inline]
    pub fn duration_us(&self) -> u64 {
        u64::from(self.first.width_us)
            + u64::from(self.interphase_gap_us)
            + u64::from(self.second.width_us)
    }

    /// The end of the pulse (µs on the stimulation clock).
    #[inline]
    pub fn end_us(&self) -> u64 {
        self.t_us.saturating_add(self.duration_us())
    }

    /// The charge of the stimulating phase (pC).
    #[inline]
    pub fn charge_pc(&self) -> u64 {
        self.first.charge_pc()
    }
}

/// What a source asks the supervisor for: one pulse on one channel.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PulseCommand<T = f32> {
    /// Output channel.
    pub channel: u8,
    /// Width of each phase (µs).
    pub phase_width_us: T,
    /// Amplitude (mA).
    pub amplitude_ma: T,
    /// Interphase gap (µs).
    pub interphase_gap_us: T,
    /// False for a monophasic request, which the supervisor refuses.
    pub biphasic: bool,
}

/// The nearest whole number of units to `x·scale`, or `None` for NaN, ±∞ or a
/// negative value; values beyond `u32::MAX` saturate (every limit is far below).
#[inline(always)]
pub fn quantize<T: Real>(x: T, scale: f64) -> Option<u32> {
    // f32: exact integer arithmetic, the same value as the f64 formulation (real.rs).
    x.round_scaled_u32(scale)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn charge_is_exact_and_balanced() {
        let ph = Phase {
            amplitude_ua: 40_000,
            width_us: 420,
        };
        assert_eq!(ph.charge_pc(), 16_800_000); // 16.8 µC
        let p = BiphasicPulse::symmetric(1000, 2, ph, 100);
        assert!(p.is_balanced());
        assert_eq!(p.duration_us(), 940);
        assert_eq!(p.end_us(), 1940);
        let mut q = p;
        q.second.width_us += 1;
        assert!(!q.is_balanced());
    }

    #[test]
    fn quantize_refuses_non_finite_and_negative() {
        assert_eq!(quantize(40.0_f32, 1000.0), Some(40_000));
        assert_eq!(quantize(0.0404_f64, 1000.0), Some(40));
        assert_eq!(quantize(419.6_f32, 1.0), Some(420));
        assert_eq!(quantize(f32::NAN, 1.0), None);
        assert_eq!(quantize(f64::INFINITY, 1.0), None);
        assert_eq!(quantize(-0.5_f32, 1.0), None);
        assert_eq!(quantize(1.0e30_f32, 1000.0), Some(u32::MAX));
    }
}
