//! The time series of a synthesis report (`series`, as `myostim plot` draws it with the
//! criteria: paper 1 Figs. 3–5).
//!
//! Rows are the verification trajectory's rows (1 ms apart) thinned to at most
//! [`SERIES_MAX_ROWS`] (every k-th row, k the smallest that fits, the last row kept): a
//! picture needs no more, and the report stays small. The criteria in the report are
//! computed on every row, so a mean taken over these rows can differ from them slightly.

use serde_json::{json, Value};

use super::criteria::r_co_series;
use super::Synthesis;

/// The most rows of a report's `series`.
pub const SERIES_MAX_ROWS: usize = 1001;

impl Synthesis {
    /// The report's `series`: `t_s` (s), `knee_flexion_deg`, `reference_knee_flexion_deg`
    /// (degrees; `null` for strategy 3, which tracks no reference), `R_co` (0–1),
    /// `quadriceps_torque_N_m`, `hamstrings_torque_N_m` (N·m), and per stimulated muscle
    /// `<muscle>_pulse_width_us` (µs, the width of the pattern's sample that holds at that
    /// time), plus `every_rows` (the stride over the 1 ms trajectory).
    pub fn report_series(&self) -> Value {
        let tr = &self.trajectory;
        let n = tr.t_s.len();
        let every = n.div_ceil(SERIES_MAX_ROWS).max(1);
        let mut rows: Vec<usize> = (0..n).step_by(every).collect();
        if n > 0 && rows.last() != Some(&(n - 1)) {
            rows.push(n - 1);
        }
        let pick = |v: &[f64]| -> Vec<f64> { rows.iter().map(|&i| v[i]).collect() };
        let rco = r_co_series(tr);
        let t: Vec<f64> = pick(&tr.t_s);
        let mut out = json!({
            "every_rows": every,
            "t_s": t,
            "knee_flexion_deg": pick(&tr.knee_flexion_deg),
            "reference_knee_flexion_deg": self.reference.as_ref().map(|r| {
                t.iter().map(|&x| r.angle_at(x)).collect::<Vec<_>>()
            }),
            "R_co": pick(&rco),
            "quadriceps_torque_N_m": pick(&tr.quadriceps.torque_n_m),
            "hamstrings_torque_N_m": pick(&tr.hamstrings.torque_n_m),
        });
        for c in self.pattern.to_arrays() {
            let w: Vec<f64> = t
                .iter()
                .map(|&x| {
                    // The sample that holds at x: the last one starting at or before it.
                    let j = c.t_s.partition_point(|&s| s <= x + 1e-9).saturating_sub(1);
                    c.pulse_width_us
                        .get(j)
                        .or(c.pulse_width_us.last())
                        .copied()
                        .unwrap_or(0.0)
                })
                .collect();
            out[format!("{}_pulse_width_us", c.muscle)] = json!(w);
        }
        out
    }
}
