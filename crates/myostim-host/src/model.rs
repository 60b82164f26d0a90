//! The knee model as a TOML file.
//!
//! Every key carries its unit (SI, except the stimulation quantity `pulse_width_max_us`).
//! Unknown keys and missing keys are errors (a subject's model never silently falls back
//! to a default), and every value is checked against its range by the core's
//! [`KneeParams::validate`], whose error names the table, the key, the value and the
//! allowed range.
//!
//! ```toml
//! [joint]
//! inertia_kg_m2 = 0.34
//! damping_N_m_s_per_rad = 1.0
//! static_torque_N_m = 11.5
//! rest_angle_rad = 1.5707963267948966
//!
//! [quadriceps]
//! recruitment_plateau_c1 = 0.95
//! # … every key of the table below …
//! ```

use myostim_core::knee::{JointParams, KneeParams};
use myostim_core::muscle::MuscleParams;
use myostim_core::units::PulseWidth;
use serde::{Deserialize, Serialize};

use crate::{Error, Result};

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct JointFile {
    inertia_kg_m2: f64,
    #[serde(rename = "damping_N_m_s_per_rad")]
    damping: f64,
    #[serde(rename = "static_torque_N_m")]
    static_torque: f64,
    rest_angle_rad: f64,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct MuscleFile {
    recruitment_plateau_c1: f64,
    recruitment_slope_c2: f64,
    recruitment_inflexion_c3: f64,
    pulse_width_max_us: f64,
    contraction_time_tau_c_s: f64,
    transition_time_tau_r_s: f64,
    contraction_rate_u_c_per_s: f64,
    relaxation_rate_u_r_per_s: f64,
    #[serde(rename = "max_isometric_force_N")]
    max_isometric_force: f64,
    #[serde(rename = "max_stiffness_N_per_m")]
    max_stiffness: f64,
    force_length_shape_b: f64,
    ce_rest_length_m: f64,
    mtu_rest_length_m: f64,
    #[serde(rename = "series_stiffness_N_per_m")]
    series_stiffness: f64,
    length_at_extension_m: f64,
    moment_arm_m: f64,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct KneeFile {
    joint: JointFile,
    quadriceps: MuscleFile,
    hamstrings: MuscleFile,
}

impl MuscleFile {
    fn from_params(p: &MuscleParams<f64>) -> Self {
        MuscleFile {
            recruitment_plateau_c1: p.c1,
            recruitment_slope_c2: p.c2,
            recruitment_inflexion_c3: p.c3,
            pulse_width_max_us: p.pw_max.us(),
            contraction_time_tau_c_s: p.tau_c,
            transition_time_tau_r_s: p.tau_r,
            contraction_rate_u_c_per_s: p.u_c,
            relaxation_rate_u_r_per_s: p.u_r,
            max_isometric_force: p.f_cm,
            max_stiffness: p.k_cm,
            force_length_shape_b: p.b,
            ce_rest_length_m: p.l_c0,
            mtu_rest_length_m: p.l0,
            series_stiffness: p.k_s,
            length_at_extension_m: p.l_ext,
            moment_arm_m: p.moment_arm,
        }
    }

    fn to_params(&self, group: &'static str) -> Result<MuscleParams<f64>> {
        let pw_max = PulseWidth::new(self.pulse_width_max_us).map_err(|_| Error::ModelValue {
            origin: None,
            error: myostim_core::muscle::ParamError {
                group,
                field: "pulse_width_max_us",
                value: self.pulse_width_max_us,
                min: 0.0,
                min_exclusive: true,
                max: myostim_core::units::PULSE_WIDTH_CEILING_US,
            },
        })?;
        Ok(MuscleParams {
            c1: self.recruitment_plateau_c1,
            c2: self.recruitment_slope_c2,
            c3: self.recruitment_inflexion_c3,
            pw_max,
            tau_c: self.contraction_time_tau_c_s,
            tau_r: self.transition_time_tau_r_s,
            u_c: self.contraction_rate_u_c_per_s,
            u_r: self.relaxation_rate_u_r_per_s,
            f_cm: self.max_isometric_force,
            k_cm: self.max_stiffness,
            b: self.force_length_shape_b,
            l_c0: self.ce_rest_length_m,
            l0: self.mtu_rest_length_m,
            k_s: self.series_stiffness,
            l_ext: self.length_at_extension_m,
            moment_arm: self.moment_arm_m,
        })
    }
}

const HEADER: &str = "\
# myostim knee model: the seated knee moved by stimulated quadriceps and hamstrings
# (multi-scale Huxley-based muscle, Benoussaad et al.; docs/models.md M1).
# Units are in the key names (SI; pulse width in µs). Every key is required.
";

/// The model as TOML text (with a header comment); `from_toml` reads it back exactly.
pub fn to_toml(p: &KneeParams<f64>) -> String {
    let file = KneeFile {
        joint: JointFile {
            inertia_kg_m2: p.joint.inertia,
            damping: p.joint.damping,
            static_torque: p.joint.static_torque,
            rest_angle_rad: p.joint.rest_angle,
        },
        quadriceps: MuscleFile::from_params(&p.quadriceps),
        hamstrings: MuscleFile::from_params(&p.hamstrings),
    };
    // Serialising plain f64 tables cannot fail.
    let body = toml::to_string_pretty(&file).unwrap_or_default();
    format!("{HEADER}\n{body}")
}

/// Parses and validates a model from TOML text.
pub fn from_toml(text: &str) -> Result<KneeParams<f64>> {
    let file: KneeFile = toml::from_str(text).map_err(|e| Error::ModelSyntax {
        origin: None,
        message: e.to_string().trim_end().to_string(),
    })?;
    let params = KneeParams {
        joint: JointParams {
            inertia: file.joint.inertia_kg_m2,
            damping: file.joint.damping,
            static_torque: file.joint.static_torque,
            rest_angle: file.joint.rest_angle_rad,
        },
        quadriceps: file.quadriceps.to_params("quadriceps")?,
        hamstrings: file.hamstrings.to_params("hamstrings")?,
    };
    params.validate().map_err(|error| Error::ModelValue {
        origin: None,
        error,
    })?;
    Ok(params)
}

/// Loads a model: the word `default` gives the built-in illustrative model, anything
/// else is a path to a TOML file.
pub fn load(spec: &str) -> Result<KneeParams<f64>> {
    if spec == "default" {
        return Ok(KneeParams::default());
    }
    load_file(std::path::Path::new(spec))
}

/// Loads a model from a TOML file.
pub fn load_file(path: &std::path::Path) -> Result<KneeParams<f64>> {
    let text = crate::io::read_text(path)?;
    from_toml(&text).map_err(|e| e.with_origin(path))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_round_trips_exactly() {
        let p = KneeParams::<f64>::default();
        let text = to_toml(&p);
        assert_eq!(from_toml(&text).unwrap(), p);
        assert!(text.contains("max_isometric_force_N = 330.0"));
    }

    #[test]
    fn unknown_key_is_named() {
        let text = to_toml(&KneeParams::default()).replace("[joint]\n", "[joint]\nmass_kg = 4.5\n");
        let e = from_toml(&text).unwrap_err().to_string();
        assert!(e.contains("mass_kg"), "{e}");
    }

    #[test]
    fn missing_key_is_named() {
        let text = to_toml(&KneeParams::default()).replace("inertia_kg_m2 = 0.34\n", "");
        let e = from_toml(&text).unwrap_err().to_string();
        assert!(e.contains("inertia_kg_m2"), "{e}");
    }

    #[test]
    fn nan_and_negative_values_are_refused_with_field_value_and_range() {
        let base = to_toml(&KneeParams::default());
        let nan = base.replacen(
            "max_isometric_force_N = 330.0",
            "max_isometric_force_N = nan",
            1,
        );
        let e = from_toml(&nan).unwrap_err().to_string();
        assert!(e.contains("quadriceps.max_isometric_force_N = NaN"), "{e}");
        assert!(e.contains("(0, 10000]"), "{e}");
        let neg = base.replace("moment_arm_m = 0.03\n", "moment_arm_m = -0.03\n");
        let e = from_toml(&neg).unwrap_err().to_string();
        assert!(e.contains("hamstrings.moment_arm_m = -0.03"), "{e}");
        let pw = base.replacen(
            "pulse_width_max_us = 420.0",
            "pulse_width_max_us = 500.0",
            1,
        );
        let e = from_toml(&pw).unwrap_err().to_string();
        assert!(
            e.contains("pulse_width_max_us = 500") && e.contains("420]"),
            "{e}"
        );
    }
}

/// The names of every parameter, as `table.key` (for example
/// `quadriceps.max_isometric_force_N`), in file order.
pub fn param_names() -> Vec<String> {
    let table = as_table(&KneeParams::default());
    let mut names = Vec::new();
    for (group, v) in &table {
        if let Some(t) = v.as_table() {
            for key in t.keys() {
                names.push(format!("{group}.{key}"));
            }
        }
    }
    names
}

fn as_table(p: &KneeParams<f64>) -> toml::Table {
    // The text comes from `to_toml`, which always parses.
    to_toml(p).parse::<toml::Table>().unwrap_or_default()
}

fn split_name(name: &str) -> Result<(&str, &str)> {
    name.split_once('.').ok_or_else(|| Error::ModelSyntax {
        origin: None,
        message: format!(
            "parameter '{name}': expected 'table.key', for example 'quadriceps.max_isometric_force_N'"
        ),
    })
}

/// One parameter's value by its `table.key` name.
pub fn get_param(p: &KneeParams<f64>, name: &str) -> Result<f64> {
    let (group, key) = split_name(name)?;
    as_table(p)
        .get(group)
        .and_then(|t| t.get(key))
        .and_then(|v| v.as_float())
        .ok_or_else(|| Error::ModelSyntax {
            origin: None,
            message: format!("no parameter '{name}' (see the names `model show knee` prints)"),
        })
}

/// A copy of the model with one parameter changed, validated like a file.
pub fn with_param(p: &KneeParams<f64>, name: &str, value: f64) -> Result<KneeParams<f64>> {
    let (group, key) = split_name(name)?;
    let mut table = as_table(p);
    let slot = table
        .get_mut(group)
        .and_then(|t| t.as_table_mut())
        .and_then(|t| t.get_mut(key))
        .ok_or_else(|| Error::ModelSyntax {
            origin: None,
            message: format!("no parameter '{name}' (see the names `model show knee` prints)"),
        })?;
    *slot = toml::Value::Float(value);
    from_toml(&table.to_string())
}

#[cfg(test)]
mod param_tests {
    use super::*;

    #[test]
    fn get_and_set_by_name() {
        let p = KneeParams::default();
        assert_eq!(
            get_param(&p, "quadriceps.max_isometric_force_N").unwrap(),
            330.0
        );
        let q = with_param(&p, "hamstrings.moment_arm_m", 0.035).unwrap();
        assert_eq!(q.hamstrings.moment_arm, 0.035);
        assert!(with_param(&p, "joint.inertia_kg_m2", -1.0)
            .unwrap_err()
            .to_string()
            .contains("joint.inertia_kg_m2 = -1"));
        assert!(get_param(&p, "joint.mass").is_err());
        assert_eq!(param_names().len(), 4 + 2 * 16);
    }
}
