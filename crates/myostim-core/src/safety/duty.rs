//! The per-channel duty window (on-time in the last second).

/// The on-time of a channel in the last second, in buckets of 100 ms: the current
/// bucket and the ten before it, so the total covers at least the last full second
/// (between 1.0 and 1.1 s: conservative; with ten buckets it would cover only 0.9–1 s
/// and let up to one bucket's on-time more through in a sliding second).
///
/// Bucket `b` holds the on-time of `[b·100 ms, (b + 1)·100 ms)` in slot `b mod 11`. The
/// window keeps its total and the start of its current bucket, so that a pulse costs no
/// 64-bit division (emulated on the MCU, about 45 instructions each): crossing into
/// later buckets steps slot by slot (at most eleven), and only a pause of more than
/// 1.1 s, after which every bucket is empty, divides to find the new bucket.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) struct DutyWindow {
    pub(super) buckets: [u32; DutyWindow::BUCKETS],
    /// The slot of the current bucket `b`, `b mod 11`.
    pub(super) slot: usize,
    /// The start of the current bucket, `b·100 ms` (µs).
    start_us: u64,
    /// The sum of the buckets (µs).
    total_us: u64,
}

impl DutyWindow {
    const BUCKET_US: u64 = 100_000;
    const BUCKETS: usize = 11;

    pub(super) fn new() -> Self {
        DutyWindow {
            buckets: [0; DutyWindow::BUCKETS],
            slot: 0,
            start_us: 0,
            total_us: 0,
        }
    }

    /// Moves the window to the bucket of `t_us` (µs), emptying the buckets it passes;
    /// an earlier time leaves it where it is.
    pub(super) fn advance(&mut self, t_us: u64) {
        let mut passed = 0;
        // `start_us + BUCKET_US ≤ t_us` without overflow.
        while t_us.saturating_sub(self.start_us) >= Self::BUCKET_US {
            if passed == Self::BUCKETS {
                // Every bucket emptied: move straight to the bucket of `t_us`.
                let (b, slot) = match u32::try_from(t_us) {
                    // Hardware divisions below 2^32 µs (71 min).
                    Ok(t) => {
                        let b = t / Self::BUCKET_US as u32;
                        (u64::from(b), (b % Self::BUCKETS as u32) as usize)
                    }
                    Err(_) => {
                        let b = t_us / Self::BUCKET_US;
                        (b, (b % Self::BUCKETS as u64) as usize)
                    }
                };
                self.slot = slot;
                self.start_us = b * Self::BUCKET_US;
                return;
            }
            passed += 1;
            self.slot = if self.slot + 1 == Self::BUCKETS {
                0
            } else {
                self.slot + 1
            };
            if let Some(b) = self.buckets.get_mut(self.slot) {
                self.total_us = self.total_us.saturating_sub(u64::from(*b));
                *b = 0;
            }
            self.start_us += Self::BUCKET_US;
        }
    }

    /// The on-time in the window (µs).
    pub(super) fn total(&self) -> u64 {
        self.total_us
    }

    /// Adds `on_us` (µs) to the current bucket (saturating at `u32::MAX`).
    pub(super) fn add(&mut self, on_us: u32) {
        if let Some(b) = self.buckets.get_mut(self.slot) {
            let new = b.saturating_add(on_us);
            self.total_us += u64::from(new - *b);
            *b = new;
        }
    }
}
