//! The scheduler of the shared output stage.

use super::limits::Limits;

/// The scheduler of the shared output stage: gives each pulse a start at or after its
/// nominal time so that it begins at least `min_channel_gap_us` after the previous
/// pulse's end; a pulse that would be delayed more than `max_schedule_delay_us` is
/// dropped. Pulses must be offered in order of nominal time, ties in channel order.
/// Deterministic: the result depends on the sequence offered only.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Scheduler {
    free_at: Option<u64>,
    min_gap_us: u64,
    max_delay_us: u64,
}

impl Scheduler {
    /// A scheduler for the device settings of `limits`.
    pub fn new(limits: &Limits) -> Self {
        Scheduler {
            free_at: None,
            min_gap_us: u64::from(limits.min_channel_gap_us),
            max_delay_us: u64::from(limits.max_schedule_delay_us),
        }
    }

    /// The start for a pulse due at `nominal_us` lasting at most `duration_us`, or
    /// `Err(delay)` when it would need more than the allowed delay (then nothing is
    /// reserved).
    pub fn place(&mut self, nominal_us: u64, duration_us: u64) -> Result<u64, u64> {
        let start = match self.free_at {
            Some(free) => nominal_us.max(free.saturating_add(self.min_gap_us)),
            None => nominal_us,
        };
        let delay = start - nominal_us;
        if delay > self.max_delay_us {
            return Err(delay);
        }
        self.free_at = Some(start.saturating_add(duration_us));
        Ok(start)
    }
}
