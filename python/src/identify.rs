//! Identification (docs/models.md M6): `identify` and `simulate_protocol`, over
//! `myostim_host::identify`. Conversion only; the GIL is released while computing.

use std::path::PathBuf;

use myostim_core::knee::KneeParams;
use myostim_host::identify::protocol::{simulate_protocol, Noise, Protocol, ProtocolOptions};
use myostim_host::identify::{identify, Step};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::args;
use crate::errors::to_py;
use crate::KneeModel;

/// Runs an identification step (`geometry`, `passive`, `force-length`, `recruitment`,
/// `mechanical`, `fcm-update`, `all`) on a protocol folder, starting from `model`
/// (default: the built-in model). Returns the identified model and the report as JSON
/// text.
#[pyfunction]
#[pyo3(name = "identify", signature = (step, data, model=None))]
fn identify_py(
    py: Python<'_>,
    step: &str,
    data: PathBuf,
    model: Option<&KneeModel>,
) -> PyResult<(KneeModel, String)> {
    let step = Step::parse(step).map_err(to_py)?;
    let prior = model.map_or_else(KneeParams::default, |m| m.params);
    let id = py
        .detach(|| Protocol::load(&data).and_then(|p| identify(step, &p, &prior)))
        .map_err(to_py)?;
    // serde_json's Display of a value is its compact JSON text.
    let report = id.report_json().to_string();
    Ok((KneeModel { params: id.model }, report))
}

/// Writes every trial of the protocol into the folder `out`, simulated from `model`.
/// `noise` is `"none"`, `"realistic"`, or a dict overriding some of `angle_deg`,
/// `torque_N_m`, `plateau_torque_N_m`, `length_m` (standard deviations) of no noise.
#[pyfunction]
#[pyo3(
    name = "simulate_protocol",
    signature = (model, out, *, noise=None, seed=None, later_fcm_factor=0.75),
    text_signature = "(model, out, *, noise=None, seed=1, later_fcm_factor=0.75)"
)]
fn simulate_protocol_py(
    py: Python<'_>,
    model: &KneeModel,
    out: PathBuf,
    noise: Option<&Bound<'_, PyAny>>,
    seed: Option<&Bound<'_, PyAny>>,
    later_fcm_factor: f64,
) -> PyResult<()> {
    // Every u64 is a seed: out of that range is a plain ValueError.
    let seed = args::unsigned_or(
        seed,
        "seed",
        ProtocolOptions::default().seed,
        args::value_error,
    )?;
    let mut n = Noise::NONE;
    if let Some(spec) = noise {
        if let Ok(name) = spec.extract::<String>() {
            n = match name.as_str() {
                "none" => Noise::NONE,
                "realistic" => Noise::REALISTIC,
                other => {
                    return Err(PyValueError::new_err(format!(
                        "noise = '{other}': expected 'none', 'realistic' or a dict"
                    )))
                }
            };
        } else if let Ok(d) = spec.cast::<PyDict>() {
            for (k, v) in d.iter() {
                let key: String = k.extract()?;
                let value: f64 = v.extract()?;
                if !(value.is_finite() && value >= 0.0) {
                    return Err(PyValueError::new_err(format!(
                        "noise['{key}'] = {value}: a noise level must be a finite standard deviation ≥ 0"
                    )));
                }
                match key.as_str() {
                    "angle_deg" => n.angle_deg = value,
                    "torque_N_m" => n.torque_n_m = value,
                    "plateau_torque_N_m" => n.plateau_torque_n_m = value,
                    "length_m" => n.length_m = value,
                    other => {
                        return Err(PyValueError::new_err(format!(
                            "noise['{other}']: unknown level (expected angle_deg, torque_N_m, plateau_torque_N_m, length_m)"
                        )))
                    }
                }
            }
        } else {
            return Err(PyValueError::new_err(
                "noise: expected 'none', 'realistic' or a dict of levels",
            ));
        }
    }
    if !(later_fcm_factor.is_finite() && later_fcm_factor > 0.0) {
        return Err(PyValueError::new_err(format!(
            "later_fcm_factor = {later_fcm_factor}: must be a finite fraction above 0"
        )));
    }
    let options = ProtocolOptions {
        noise: n,
        seed,
        later_session_fcm_factor: later_fcm_factor,
    };
    let params = model.params;
    py.detach(|| simulate_protocol(&params, &options).and_then(|p| p.save(&out)))
        .map_err(to_py)
}

/// Registers this file's functions.
pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(identify_py, m)?)?;
    m.add_function(wrap_pyfunction!(simulate_protocol_py, m)?)?;
    Ok(())
}
