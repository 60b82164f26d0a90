//! The synthesis report (`myostim synthesize --report`): [`Report`], the one type that
//! writes the file ([`Synthesis::report`]) and reads it back ([`Report::read`], for
//! `myostim plot`, `myostim synthesis-table` and Python's `myostim.plot`).
//!
//! Its `series` ([`Series`]) are the verification trajectory's rows (1 ms apart) thinned
//! to at most [`SERIES_MAX_ROWS`] (every k-th row, k the smallest that fits, the last
//! row kept): a picture needs no more, and the report stays small. The criteria in the
//! report are computed on every row, so a mean taken over these rows can differ from
//! them slightly.

use std::path::Path;

use serde::de::{MapAccess, Visitor};
use serde::ser::SerializeMap;
use serde::{Deserialize, Deserializer, Serialize, Serializer};
use serde_json::Value;

use super::criteria::{r_co_series, Criteria};
use super::Synthesis;
use crate::{Error, Result};

/// The most rows of a report's `series`.
pub const SERIES_MAX_ROWS: usize = 1001;

/// The suffix of a pulse-width column of [`Series`].
const WIDTH_SUFFIX: &str = "_pulse_width_us";

/// A synthesis report. Fields a plot does not need may be absent when it is read
/// (they are then zero or empty); a report written by [`Synthesis::report`] has them
/// all.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Report {
    /// The strategy's name (`tracking`, …).
    pub strategy: String,
    /// The weights (w_err, w_q, w_h).
    #[serde(default)]
    pub weights: ReportWeights,
    /// How the solver ended (`converged`, …).
    pub status: String,
    /// Solver iterations.
    #[serde(default)]
    pub iterations: usize,
    /// The solver's final cost.
    #[serde(default, with = "crate::serde_nan")]
    pub cost: f64,
    /// The largest constraint violation at the end (in tolerances).
    #[serde(
        default,
        rename = "constraint_violation_tolerances",
        with = "crate::serde_nan"
    )]
    pub violation: f64,
    /// Simulations run.
    #[serde(default)]
    pub simulations: ReportSimulations,
    /// Wall time in the QPs (s).
    #[serde(default)]
    pub qp_seconds: f64,
    /// The criteria of the simulated movement.
    pub criteria: ReportCriteria,
    /// Strategy 3: whether the end conditions are met.
    #[serde(default)]
    pub end_conditions_met: Option<bool>,
    /// PWmax of the quadriceps and the hamstrings (µs).
    #[serde(default, rename = "pulse_width_max_us")]
    pub pulse_width_max_us: [f64; 2],
    /// The quadriceps' pulse widths per sample (µs).
    #[serde(default)]
    pub quadriceps_pulse_width_us: Vec<f64>,
    /// The hamstrings' pulse widths per sample (µs; empty when not stimulated).
    #[serde(default)]
    pub hamstrings_pulse_width_us: Vec<f64>,
    /// The supervisor's verdict on the pattern.
    #[serde(default)]
    pub supervisor: ReportSupervisor,
    /// The zero-width polish, if any.
    #[serde(default)]
    pub zero_width_polish: Option<ReportPolish>,
    /// Strategy 2's reference optimisation.
    #[serde(default)]
    pub energy_optimal_reference: Option<ReportEnergyOptimal>,
    /// Every iteration.
    #[serde(default)]
    pub history: Vec<ReportIteration>,
    /// The time series.
    pub series: Series,
    /// Wall time of the whole synthesis (s), as the CLI measures it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub elapsed_s: Option<f64>,
}

/// The weights of a [`Report`].
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct ReportWeights {
    /// Tracking error weight.
    pub w_err: f64,
    /// Quadriceps weight.
    pub w_q: f64,
    /// Hamstrings weight.
    pub w_h: f64,
}

/// The simulation counts of a [`Report`].
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct ReportSimulations {
    /// With derivatives.
    pub with_derivatives: usize,
    /// Values only.
    pub values_only: usize,
}

/// The criteria of a [`Report`] ([`Criteria`], the angle range as two numbers).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[allow(non_snake_case)]
pub struct ReportCriteria {
    /// E_art (W).
    #[serde(rename = "E_art_W")]
    pub e_art_w: f64,
    /// E_mus (dimensionless).
    #[serde(rename = "E_mus")]
    pub e_mus: f64,
    /// Mean R_co (0–1).
    #[serde(rename = "mean_R_co")]
    pub mean_r_co: f64,
    /// Peak R_co (0–1).
    #[serde(rename = "max_R_co")]
    pub max_r_co: f64,
    /// NRMSD (%); `None` without a reference.
    #[serde(default, rename = "NRMSD_percent")]
    pub nrmsd_percent: Option<f64>,
    /// RMS tracking error (degrees); `None` without a reference.
    #[serde(default)]
    pub rms_error_deg: Option<f64>,
    /// Final knee flexion (degrees).
    pub final_angle_deg: f64,
    /// Final angular velocity (°/s).
    #[serde(default)]
    pub final_velocity_deg_s: f64,
    /// Smallest knee flexion (degrees).
    #[serde(default)]
    pub min_angle_deg: f64,
    /// Largest knee flexion (degrees).
    #[serde(default)]
    pub max_angle_deg: f64,
    /// Largest angular speed (°/s).
    #[serde(default)]
    pub max_speed_deg_s: f64,
}

impl From<&Criteria> for ReportCriteria {
    fn from(c: &Criteria) -> Self {
        ReportCriteria {
            e_art_w: c.e_art_w,
            e_mus: c.e_mus,
            mean_r_co: c.mean_r_co,
            max_r_co: c.max_r_co,
            nrmsd_percent: c.nrmsd_percent,
            rms_error_deg: c.rms_error_deg,
            final_angle_deg: c.final_angle_deg,
            final_velocity_deg_s: c.final_velocity_deg_s,
            min_angle_deg: c.angle_range_deg.0,
            max_angle_deg: c.angle_range_deg.1,
            max_speed_deg_s: c.max_speed_deg_s,
        }
    }
}

/// The supervisor's counts in a [`Report`].
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct ReportSupervisor {
    /// Pulses delivered.
    pub pulses: usize,
    /// Pulses clamped or rate-limited.
    pub clamped_or_rate_limited: usize,
    /// Pulses refused.
    pub refused: usize,
}

/// The zero-width polish in a [`Report`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ReportPolish {
    /// The first solve's cost.
    #[serde(with = "crate::serde_nan")]
    pub first_cost: f64,
    /// Its largest constraint violation (tolerances).
    #[serde(with = "crate::serde_nan")]
    pub first_violation_tolerances: f64,
    /// The polished solve's cost.
    #[serde(with = "crate::serde_nan")]
    pub polished_cost: f64,
    /// Its largest constraint violation (tolerances).
    #[serde(with = "crate::serde_nan")]
    pub polished_violation_tolerances: f64,
    /// Samples the polished solve has off.
    pub polished_samples_off: usize,
    /// `polished` or `first`.
    pub kept: String,
}

/// Strategy 2's reference optimisation in a [`Report`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[allow(non_snake_case)]
pub struct ReportEnergyOptimal {
    /// The shape coefficients.
    pub coefficients: Vec<f64>,
    /// F_traj of the quintic (J).
    #[serde(rename = "F_traj_quintic_J")]
    pub f_traj_quintic_j: f64,
    /// F_traj of the optimum (J).
    #[serde(rename = "F_traj_J")]
    pub f_traj_j: f64,
    /// Iterations.
    pub iterations: usize,
}

/// One solver iteration in a [`Report`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ReportIteration {
    /// Its number.
    pub iteration: usize,
    /// The cost.
    #[serde(with = "crate::serde_nan")]
    pub cost: f64,
    /// The largest constraint violation (tolerances).
    #[serde(with = "crate::serde_nan")]
    pub violation: f64,
    /// The step length.
    #[serde(with = "crate::serde_nan")]
    pub step: f64,
    /// The trust radius.
    #[serde(with = "crate::serde_nan")]
    pub radius: f64,
    /// The penalty.
    #[serde(with = "crate::serde_nan")]
    pub penalty: f64,
    /// Whether the step was taken.
    pub accepted: bool,
}

/// The report's time series, one value per row.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[allow(non_snake_case)]
pub struct Series {
    /// The stride over the 1 ms trajectory.
    #[serde(default)]
    pub every_rows: usize,
    /// Times (s).
    pub t_s: Vec<f64>,
    /// Knee flexion (degrees).
    pub knee_flexion_deg: Vec<f64>,
    /// The reference (degrees); `None` for strategy 3, which tracks no reference.
    #[serde(default)]
    pub reference_knee_flexion_deg: Option<Vec<f64>>,
    /// R_co (0–1).
    #[serde(rename = "R_co")]
    pub r_co: Vec<f64>,
    /// Quadriceps torque (N·m).
    #[serde(
        default,
        rename = "quadriceps_torque_N_m",
        skip_serializing_if = "Option::is_none"
    )]
    pub quadriceps_torque_n_m: Option<Vec<f64>>,
    /// Hamstrings torque (N·m).
    #[serde(
        default,
        rename = "hamstrings_torque_N_m",
        skip_serializing_if = "Option::is_none"
    )]
    pub hamstrings_torque_n_m: Option<Vec<f64>>,
    /// Per stimulated muscle, `<muscle>_pulse_width_us` (µs): the width of the
    /// pattern's sample that holds at each time.
    #[serde(flatten)]
    pub pulse_width_us: PulseWidths,
}

/// The `<muscle>_pulse_width_us` columns of [`Series`], in the pattern's order.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PulseWidths(pub Vec<(String, Vec<f64>)>);

impl Serialize for PulseWidths {
    fn serialize<S: Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        let mut m = s.serialize_map(Some(self.0.len()))?;
        for (muscle, w) in &self.0 {
            m.serialize_entry(&format!("{muscle}{WIDTH_SUFFIX}"), w)?;
        }
        m.end()
    }
}

impl<'de> Deserialize<'de> for PulseWidths {
    fn deserialize<D: Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = PulseWidths;
            fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                write!(f, "<muscle>{WIDTH_SUFFIX} columns")
            }
            fn visit_map<A: MapAccess<'de>>(
                self,
                mut map: A,
            ) -> std::result::Result<PulseWidths, A::Error> {
                let mut out = Vec::new();
                while let Some(key) = map.next_key::<String>()? {
                    match key.strip_suffix(WIDTH_SUFFIX) {
                        Some(m) => out.push((m.to_string(), map.next_value::<Vec<f64>>()?)),
                        None => {
                            return Err(serde::de::Error::custom(format!(
                                "unknown series column '{key}'"
                            )))
                        }
                    }
                }
                Ok(PulseWidths(out))
            }
        }
        d.deserialize_map(V)
    }
}

impl Series {
    /// The columns by name, in the file's order (the reference, when there is one,
    /// after the knee flexion).
    pub fn columns(&self) -> Vec<(String, &[f64])> {
        let mut out: Vec<(String, &[f64])> = vec![
            ("t_s".into(), &self.t_s),
            ("knee_flexion_deg".into(), &self.knee_flexion_deg),
        ];
        if let Some(r) = &self.reference_knee_flexion_deg {
            out.push(("reference_knee_flexion_deg".into(), r));
        }
        out.push(("R_co".into(), &self.r_co));
        if let Some(q) = &self.quadriceps_torque_n_m {
            out.push(("quadriceps_torque_N_m".into(), q));
        }
        if let Some(h) = &self.hamstrings_torque_n_m {
            out.push(("hamstrings_torque_N_m".into(), h));
        }
        for (m, w) in &self.pulse_width_us.0 {
            out.push((format!("{m}{WIDTH_SUFFIX}"), w));
        }
        out
    }
}

fn report_error(origin: &Path, message: impl Into<String>) -> Error {
    Error::Table {
        origin: Some(origin.display().to_string()),
        message: message.into(),
    }
}

impl Report {
    /// Reads the report file at `path`.
    pub fn read(path: &Path) -> Result<Self> {
        Self::parse(&crate::io::read_text(path)?, path)
    }

    /// Reads a report from its JSON text; `origin` names it in errors.
    pub fn parse(text: &str, origin: &Path) -> Result<Self> {
        let v: Value = serde_json::from_str(text)
            .map_err(|e| report_error(origin, format!("not valid JSON: {e}")))?;
        Self::from_value(v, origin)
    }

    /// Reads a report from its JSON value; `origin` names the file in errors. Every
    /// series has as many values as `t_s`.
    pub fn from_value(v: Value, origin: &Path) -> Result<Self> {
        if v.get("criteria").is_none() {
            return Err(report_error(origin, "synthesis report without 'criteria'"));
        }
        if v.get("series").is_none() {
            return Err(report_error(
                origin,
                "synthesis report without 'series' (written by an older myostim: run \
                 `myostim synthesize --report` again)",
            ));
        }
        let r: Report = serde_json::from_value(v)
            .map_err(|e| report_error(origin, format!("not a synthesis report: {e}")))?;
        let n = r.series.t_s.len();
        if let Some((name, c)) = r.series.columns().iter().find(|(_, c)| c.len() != n) {
            return Err(report_error(
                origin,
                format!("series.{name}: {} values, series.t_s has {n}", c.len()),
            ));
        }
        Ok(r)
    }

    /// Writes the report as pretty JSON and a newline.
    pub fn write(&self, w: &mut dyn std::io::Write) -> std::io::Result<()> {
        serde_json::to_writer_pretty(&mut *w, self)?;
        w.write_all(b"\n")
    }
}

impl Synthesis {
    /// The report: settings, status, criteria, widths, supervisor, history and the time
    /// series ([`Synthesis::report_series`]); without `elapsed_s`.
    pub fn report(&self) -> Report {
        Report {
            strategy: self.strategy.name().into(),
            weights: ReportWeights {
                w_err: self.weights.w_err,
                w_q: self.weights.w_q,
                w_h: self.weights.w_h,
            },
            status: self.status.name().into(),
            iterations: self.iterations,
            cost: self.cost,
            violation: self.violation,
            simulations: ReportSimulations {
                with_derivatives: self.evaluations.0,
                values_only: self.evaluations.1,
            },
            qp_seconds: self.qp_seconds,
            criteria: (&self.criteria).into(),
            end_conditions_met: self.end_conditions_met,
            pulse_width_max_us: self.pw_max_us,
            quadriceps_pulse_width_us: self.pulse_widths_us[0].clone(),
            hamstrings_pulse_width_us: self.pulse_widths_us[1].clone(),
            supervisor: ReportSupervisor {
                pulses: self.supervisor.pulses,
                clamped_or_rate_limited: self.supervisor.clamps,
                refused: self.supervisor.refusals,
            },
            zero_width_polish: self.polish.map(|p| ReportPolish {
                first_cost: p.first.0,
                first_violation_tolerances: p.first.1,
                polished_cost: p.polished.0,
                polished_violation_tolerances: p.polished.1,
                polished_samples_off: p.samples_off,
                kept: if p.kept_polished { "polished" } else { "first" }.into(),
            }),
            energy_optimal_reference: self.energy_optimal.as_ref().map(|e| ReportEnergyOptimal {
                coefficients: e.coefficients.to_vec(),
                f_traj_quintic_j: e.f_traj_quintic_j,
                f_traj_j: e.f_traj_j,
                iterations: e.iterations,
            }),
            history: self
                .history
                .iter()
                .map(|h| ReportIteration {
                    iteration: h.iteration,
                    cost: h.cost,
                    violation: h.violation,
                    step: h.step,
                    radius: h.radius,
                    penalty: h.penalty,
                    accepted: h.accepted,
                })
                .collect(),
            series: self.report_series(),
            elapsed_s: None,
        }
    }

    /// The report's series: `t_s` (s), `knee_flexion_deg`, `reference_knee_flexion_deg`
    /// (degrees; `None` for strategy 3, which tracks no reference), `R_co` (0–1),
    /// `quadriceps_torque_N_m`, `hamstrings_torque_N_m` (N·m), and per stimulated muscle
    /// `<muscle>_pulse_width_us` (µs, the width of the pattern's sample that holds at that
    /// time), plus `every_rows` (the stride over the 1 ms trajectory).
    pub fn report_series(&self) -> Series {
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
        let widths = self
            .pattern
            .to_arrays()
            .into_iter()
            .map(|c| {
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
                (c.muscle, w)
            })
            .collect();
        Series {
            every_rows: every,
            knee_flexion_deg: pick(&tr.knee_flexion_deg),
            reference_knee_flexion_deg: self
                .reference
                .as_ref()
                .map(|r| t.iter().map(|&x| r.angle_at(x)).collect()),
            r_co: pick(&rco),
            quadriceps_torque_n_m: Some(pick(&tr.quadriceps.torque_n_m)),
            hamstrings_torque_n_m: Some(pick(&tr.hamstrings.torque_n_m)),
            t_s: t,
            pulse_width_us: PulseWidths(widths),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn report() -> Report {
        Report {
            strategy: "optimal-trajectory".into(),
            weights: ReportWeights {
                w_err: 1.0,
                w_q: 0.5,
                w_h: 0.25,
            },
            status: "converged".into(),
            iterations: 7,
            cost: f64::NAN,
            violation: 0.125,
            simulations: ReportSimulations {
                with_derivatives: 3,
                values_only: 9,
            },
            qp_seconds: 0.01,
            criteria: ReportCriteria {
                e_art_w: 0.7,
                e_mus: 0.2,
                mean_r_co: 0.1,
                max_r_co: 0.9,
                nrmsd_percent: None,
                rms_error_deg: Some(0.3),
                final_angle_deg: 45.0,
                final_velocity_deg_s: -0.5,
                min_angle_deg: 44.0,
                max_angle_deg: 90.0,
                max_speed_deg_s: 60.0,
            },
            end_conditions_met: None,
            pulse_width_max_us: [500.0, 400.0],
            quadriceps_pulse_width_us: vec![0.0, 120.5],
            hamstrings_pulse_width_us: vec![],
            supervisor: ReportSupervisor {
                pulses: 100,
                clamped_or_rate_limited: 2,
                refused: 0,
            },
            zero_width_polish: Some(ReportPolish {
                first_cost: 1.5,
                first_violation_tolerances: 0.5,
                polished_cost: 1.25,
                polished_violation_tolerances: 0.75,
                polished_samples_off: 4,
                kept: "polished".into(),
            }),
            energy_optimal_reference: Some(ReportEnergyOptimal {
                coefficients: vec![0.1, -0.2],
                f_traj_quintic_j: 3.0,
                f_traj_j: 2.5,
                iterations: 11,
            }),
            history: vec![ReportIteration {
                iteration: 1,
                cost: 2.0,
                violation: 1.0,
                step: f64::INFINITY,
                radius: 0.5,
                penalty: 10.0,
                accepted: true,
            }],
            series: Series {
                every_rows: 5,
                t_s: vec![0.0, 1.0],
                knee_flexion_deg: vec![90.0, 45.0],
                reference_knee_flexion_deg: None,
                r_co: vec![0.0, 0.5],
                quadriceps_torque_n_m: Some(vec![1.0, 2.0]),
                hamstrings_torque_n_m: Some(vec![0.0, 0.0]),
                pulse_width_us: PulseWidths(vec![
                    ("quadriceps".into(), vec![0.0, 120.5]),
                    ("hamstrings".into(), vec![0.0, 0.0]),
                ]),
            },
            elapsed_s: Some(1.5),
        }
    }

    /// A written report reads back to the same report (NaN and infinities as NaN)
    /// and is written again to the same bytes; the keys keep the writer's order.
    #[test]
    fn a_report_reads_back_to_the_same_bytes() {
        let r = report();
        let mut text = Vec::new();
        r.write(&mut text).unwrap();
        let text = String::from_utf8(text).unwrap();
        let back = Report::parse(&text, Path::new("r.json")).unwrap();
        assert!(back.cost.is_nan() && back.history[0].step.is_nan());
        let mut again = Vec::new();
        back.write(&mut again).unwrap();
        assert_eq!(text, String::from_utf8(again).unwrap());
        let at = |k: &str| text.find(k).unwrap_or_else(|| panic!("{k}"));
        assert!(at("\"strategy\"") < at("\"weights\"") && at("\"history\"") < at("\"series\""));
        assert!(at("\"every_rows\"") < at("\"t_s\""));
        assert!(
            at("\"quadriceps_pulse_width_us\": [\n      0.0")
                < at("\"hamstrings_pulse_width_us\": [\n      0.0")
        );
        assert!(text.contains("\"reference_knee_flexion_deg\": null"));
        assert!(text.ends_with("\"elapsed_s\": 1.5\n}\n"), "{text}");
    }

    #[test]
    fn a_broken_report_is_named() {
        let mut v = serde_json::to_value(report()).unwrap();
        v["series"]["knee_flexion_deg"] = serde_json::json!([1.0]);
        let e = Report::from_value(v, Path::new("r.json"))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("r.json")
                && e.contains("series.knee_flexion_deg: 1 values, series.t_s has 2"),
            "{e}"
        );
        let mut v = serde_json::to_value(report()).unwrap();
        v["series"]["oops"] = serde_json::json!([1.0, 2.0]);
        let e = Report::from_value(v, Path::new("r.json"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("unknown series column 'oops'"), "{e}");
        let mut v = serde_json::to_value(report()).unwrap();
        v.as_object_mut().unwrap().remove("series");
        let e = Report::from_value(v, Path::new("r.json"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("without 'series'"), "{e}");
    }
}
