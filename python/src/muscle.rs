//! Python faces of the muscle models (docs/models.md M2–M4): `thelen2003_simulate`,
//! `ding_force`, `invert_activation`, `fit_activation_scaling`. Conversion only; the
//! work is myostim-host's.

use myostim_core::hill::{Drive, Tendon};
use myostim_core::inversion::Modulation;
use myostim_host::invert::{
    fit_activation_scaling as fit, hammerstein, invert_activation as inv, reach_code,
};
use myostim_host::muscle::{
    ding_force as ding, ding_model, thelen_params, thelen_simulate, ThelenOptions,
};
use numpy::PyArray1;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::args;
use crate::errors::{to_py, InversionError, MuscleError};

type Arr<'py> = crate::arrays::Reals<'py>;

fn vec(a: &Arr<'_>) -> Vec<f64> {
    a.as_array().to_vec()
}

/// Simulates a Thelen 2003 muscle (as OpenSim 4.6's `Thelen2003Muscle`) along the
/// samples `t` (s): activation imposed as given (or, with `drive="excitation"`, the
/// excitation through OpenSim's first-order activation dynamics), musculotendon length
/// (m) and optionally its velocity (m/s). `overrides`: any other Thelen parameter by
/// OpenSim's name. Returns a dict of numpy arrays keyed by unit-carrying names.
#[pyfunction]
#[pyo3(signature = (t, activation, mtu_length, *, max_isometric_force, optimal_fiber_length,
    tendon_slack_length, pennation_angle=0.0, tendon="compliant", drive="activation",
    mtu_velocity=None, max_substep=None, **overrides))]
#[allow(clippy::too_many_arguments)]
fn thelen2003_simulate<'py>(
    py: Python<'py>,
    t: Arr<'py>,
    activation: Arr<'py>,
    mtu_length: Arr<'py>,
    max_isometric_force: f64,
    optimal_fiber_length: f64,
    tendon_slack_length: f64,
    pennation_angle: f64,
    tendon: &str,
    drive: &str,
    mtu_velocity: Option<Arr<'py>>,
    max_substep: Option<f64>,
    overrides: Option<&Bound<'py, PyDict>>,
) -> PyResult<Bound<'py, PyDict>> {
    let tendon = match tendon {
        "compliant" => Tendon::Compliant,
        "rigid" => Tendon::Rigid,
        other => {
            return Err(MuscleError::new_err(format!(
                "muscle model: tendon = '{other}': expected 'compliant' or 'rigid'"
            )))
        }
    };
    let drive = match drive {
        "activation" => Drive::Activation,
        "excitation" => Drive::Excitation,
        other => {
            return Err(MuscleError::new_err(format!(
                "muscle model: drive = '{other}': expected 'activation' or 'excitation'"
            )))
        }
    };
    let mut over = Vec::new();
    if let Some(d) = overrides {
        for (k, v) in d.iter() {
            let k: String = k.extract()?;
            let v: f64 = v
                .extract()
                .map_err(|_| MuscleError::new_err(format!("muscle model: {k} must be a number")))?;
            over.push((k, v));
        }
    }
    let params = thelen_params(
        max_isometric_force,
        optimal_fiber_length,
        tendon_slack_length,
        pennation_angle,
        &over,
    )
    .map_err(to_py)?;
    let options = ThelenOptions {
        tendon,
        drive,
        initial_fiber_length_m: None,
        max_substep_s: max_substep,
    };
    let (t, a, l) = (vec(&t), vec(&activation), vec(&mtu_length));
    let v = mtu_velocity.as_ref().map(vec);
    let tr = py
        .detach(|| thelen_simulate(&params, &options, &t, &a, &l, v.as_deref()))
        .map_err(to_py)?;
    let out = PyDict::new(py);
    for (name, col) in tr.columns() {
        out.set_item(name, PyArray1::from_slice(py, col))?;
    }
    // The short names the issue lists, as aliases of the unit-carrying ones.
    for (short, long) in [
        ("fiber_length", "fiber_length_m"),
        ("fiber_velocity", "fiber_velocity_m_s"),
        ("tendon_force", "tendon_force_N"),
        ("active_fiber_force", "active_fiber_force_N"),
        ("passive_fiber_force", "passive_fiber_force_N"),
        ("pennation_angle", "pennation_angle_rad"),
    ] {
        if let Some(x) = out.get_item(long)? {
            out.set_item(short, x)?;
        }
    }
    Ok(out)
}

/// The force (N) of a Ding-family model at `t_eval_s` (s) under pulses at
/// `pulse_times_s` (s). `pulse_widths_s` (s, one per pulse) is needed by "ding2007",
/// `intensities_mA` (mA, one per pulse) by "hmed2018".
#[pyfunction]
#[pyo3(signature = (pulse_times_s, t_eval_s, model="ding2003", fatigue=false,
    pulse_widths_s=None, intensities_mA=None))]
#[allow(non_snake_case)]
fn ding_force<'py>(
    py: Python<'py>,
    pulse_times_s: Arr<'py>,
    t_eval_s: Arr<'py>,
    model: &str,
    fatigue: bool,
    pulse_widths_s: Option<Arr<'py>>,
    intensities_mA: Option<Arr<'py>>,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let m = ding_model(model).map_err(to_py)?;
    let (p, t) = (vec(&pulse_times_s), vec(&t_eval_s));
    let pw_us: Option<Vec<f64>> = pulse_widths_s
        .as_ref()
        .map(|a| a.as_array().iter().map(|x| x * 1.0e6).collect());
    let ma = intensities_mA.as_ref().map(vec);
    let run = py
        .detach(|| ding(m, fatigue, &p, &t, pw_us.as_deref(), ma.as_deref()))
        .map_err(to_py)?;
    Ok(PyArray1::from_vec(py, run.force_n))
}

/// Inverts an activation history (uniformly sampled at `t_s`, s) into the excitation
/// and a stimulus profile: give `frequency_hz` to modulate the intensity (mA, or µs
/// with pulse-width thresholds), or `intensity` to modulate the frequency (Hz, at most
/// `max_frequency_hz`). Returns a dict: `excitation`, `stimulus`, `reach` (0 reached,
/// −1 below zero, +1 above saturation), `reachable` (bool) and the counts.
#[pyfunction]
#[pyo3(signature = (t_s, activation, *, frequency_hz=None, intensity=None,
    max_frequency_hz=100.0, threshold=20.0, saturation=60.0, fusion_frequency_hz=30.0,
    a2=2.5, r_hz=15.0, te_s=0.025, t_rise_s=0.015, t_fall_s=0.050, smoothing=None),
    text_signature = "(t_s, activation, *, frequency_hz=None, intensity=None, \
    max_frequency_hz=100.0, threshold=20.0, saturation=60.0, fusion_frequency_hz=30.0, \
    a2=2.5, r_hz=15.0, te_s=0.025, t_rise_s=0.015, t_fall_s=0.05, smoothing=0)")]
#[allow(clippy::too_many_arguments)]
fn invert_activation<'py>(
    py: Python<'py>,
    t_s: Arr<'py>,
    activation: Arr<'py>,
    frequency_hz: Option<f64>,
    intensity: Option<f64>,
    max_frequency_hz: f64,
    threshold: f64,
    saturation: f64,
    fusion_frequency_hz: f64,
    a2: f64,
    r_hz: f64,
    te_s: f64,
    t_rise_s: f64,
    t_fall_s: f64,
    smoothing: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    // Any half-width is valid (the window shrinks near the ends): out of usize is a
    // plain ValueError.
    let smoothing: usize = args::unsigned_or(smoothing, "smoothing", 0, args::value_error)?;
    let model = hammerstein(
        threshold,
        saturation,
        fusion_frequency_hz,
        a2,
        r_hz,
        te_s,
        t_rise_s,
        t_fall_s,
    )
    .map_err(to_py)?;
    let modulation = match (frequency_hz, intensity) {
        (Some(f), None) => Modulation::Intensity { frequency_hz: f },
        (None, Some(i)) => Modulation::Frequency {
            intensity: i,
            max_frequency_hz,
        },
        _ => {
            return Err(InversionError::new_err(
                "inversion: give exactly one of frequency_hz (intensity modulated) and intensity (frequency modulated)",
            ))
        }
    };
    let (t, a) = (vec(&t_s), vec(&activation));
    let r = py
        .detach(|| inv(&model, modulation, &t, &a, smoothing))
        .map_err(to_py)?;
    let out = PyDict::new(py);
    out.set_item("t_s", PyArray1::from_slice(py, &r.t_s))?;
    out.set_item("excitation", PyArray1::from_slice(py, &r.excitation))?;
    out.set_item("stimulus", PyArray1::from_slice(py, &r.stimulus))?;
    let codes: Vec<f64> = r.reach.iter().map(|x| reach_code(*x)).collect();
    out.set_item("reach", PyArray1::from_vec(py, codes))?;
    let ok: Vec<bool> = r.reach.iter().map(|x| reach_code(*x) == 0.0).collect();
    out.set_item("reachable", PyArray1::from_vec(py, ok))?;
    out.set_item("reached", r.summary.reached)?;
    out.set_item("below_zero", r.summary.below_zero)?;
    out.set_item("above_saturation", r.summary.above_saturation)?;
    out.set_item("first_unreachable", r.summary.first_unreachable)?;
    Ok(out)
}

/// Paper 2's activation scaling (eq. 10): C1, C2 minimising
/// Σ (a_ref − (a_model − C1)/C2)². Returns a dict: c1, c2, residual, rms.
#[pyfunction]
fn fit_activation_scaling<'py>(
    py: Python<'py>,
    a_ref: Arr<'py>,
    a_model: Arr<'py>,
) -> PyResult<Bound<'py, PyDict>> {
    let (r, m) = (vec(&a_ref), vec(&a_model));
    let f = py.detach(|| fit(&r, &m)).map_err(to_py)?;
    let out = PyDict::new(py);
    out.set_item("c1", f.c1)?;
    out.set_item("c2", f.c2)?;
    out.set_item("residual", f.residual)?;
    out.set_item("rms", f.rms)?;
    Ok(out)
}

/// Adds the functions to the module.
pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(thelen2003_simulate, m)?)?;
    m.add_function(wrap_pyfunction!(ding_force, m)?)?;
    m.add_function(wrap_pyfunction!(invert_activation, m)?)?;
    m.add_function(wrap_pyfunction!(fit_activation_scaling, m)?)?;
    Ok(())
}
