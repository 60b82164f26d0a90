//! Bounds on what an input may ask of the host: the physical range of a setting, and the
//! most work and memory a run may take. Every size, duration and step derived from an
//! input is checked against them before anything is allocated, so that a value such as
//! `--duration-s 1e308` or `--dt-s 1e-320` is a clear error, not a "capacity overflow"
//! panic, gigabytes of memory or minutes of work.

use crate::{Error, Result};

/// The most samples (rows, time points, integration steps kept) a run may produce:
/// 10⁷ (80 MB per f64 column).
pub const MAX_SAMPLES: u64 = 10_000_000;

/// The most integration steps a run may take: 10⁹ (a few minutes of the Thelen
/// integrator).
pub const MAX_STEPS: u64 = 1_000_000_000;

/// A closed or half-open interval of allowed values, shown as `[min, max]`, `(min, max]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Interval {
    /// Lower bound.
    pub min: f64,
    /// Whether the lower bound itself is excluded.
    pub min_open: bool,
    /// Upper bound (included).
    pub max: f64,
}

impl Interval {
    /// `[min, max]`.
    pub const fn closed(min: f64, max: f64) -> Self {
        Interval {
            min,
            min_open: false,
            max,
        }
    }

    /// `(min, max]`.
    pub const fn above(min: f64, max: f64) -> Self {
        Interval {
            min,
            min_open: true,
            max,
        }
    }

    /// Whether `x` is in the interval (NaN never is; nor is a subnormal value).
    pub fn contains(&self, x: f64) -> bool {
        let lo = if self.min_open {
            x > self.min
        } else {
            x >= self.min
        };
        lo && x <= self.max && (x == 0.0 || x.is_normal())
    }

    /// `x`, or an error naming `what` (the setting, with its unit in `unit`), the value
    /// and the interval.
    pub fn check(&self, what: &str, unit: &str, x: f64) -> Result<f64> {
        if self.contains(x) {
            Ok(x)
        } else {
            Err(Error::Settings(format!(
                "{what} = {x} is outside {self}{}",
                if unit.is_empty() {
                    String::new()
                } else {
                    format!(" {unit}")
                }
            )))
        }
    }
}

impl std::fmt::Display for Interval {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let open = if self.min_open { '(' } else { '[' };
        write!(f, "{open}{}, {}]", self.min, self.max)
    }
}

/// The number of samples of a uniform grid from 0 to `duration` with spacing `step`
/// (both in the same unit; `duration/step + 1`, rounded), refused above `max` with
/// the settings named.
pub fn grid_len(
    duration_name: &str,
    duration: f64,
    step_name: &str,
    step: f64,
    max: u64,
) -> Result<usize> {
    let n = (duration / step).round();
    if !(n.is_finite() && n >= 0.0 && n < max as f64) {
        return Err(Error::Settings(format!(
            "{duration_name} = {duration} with {step_name} = {step} makes {n:e} samples, above the maximum of {max} (a longer step or a shorter duration)"
        )));
    }
    Ok(n as usize + 1)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn intervals_refuse_nan_subnormals_and_the_open_bound() {
        let i = Interval::above(0.0, 10.0);
        assert!(i.contains(1e-300) && i.contains(10.0));
        for x in [0.0, 1e-320, -1.0, 10.000001, f64::NAN, f64::INFINITY] {
            assert!(!i.contains(x), "{x}");
        }
        assert!(Interval::closed(0.0, 1.0).contains(0.0));
        let e = i.check("dt_s", "s", 20.0).unwrap_err().to_string();
        assert_eq!(e, "simulation: dt_s = 20 is outside (0, 10] s");
    }

    #[test]
    fn grid_length_is_bounded_before_anything_is_allocated() {
        assert_eq!(grid_len("d", 1.0, "dt", 0.001, MAX_SAMPLES).unwrap(), 1001);
        for (d, dt) in [(1e308, 0.001), (1.0, 1e-320), (1e5, 0.001), (1e6, 1e-9)] {
            let e = grid_len("duration_s", d, "dt_s", dt, MAX_SAMPLES)
                .unwrap_err()
                .to_string();
            assert!(
                e.contains("duration_s") && e.contains("dt_s") && e.contains("10000000"),
                "{e}"
            );
        }
    }
}
