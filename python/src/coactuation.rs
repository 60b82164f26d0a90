//! `myostim.coactuate` and `myostim.coactuation_frame`: hybrid-orthosis co-actuation
//! (paper 3) over myostim-host's `coactuation` module.

use std::path::PathBuf;

use myostim_core::fatigue::{ExponentialFatigue, RienerFatigue};
use myostim_host::coactuation::fatigue::{FatigueModel, FatigueOptions};
use myostim_host::coactuation::fes::FesProfiles;
use myostim_host::coactuation::run::{self, CoactRun, FesSettings, RunOptions};
use myostim_host::coactuation::{
    capacity, frame_data, CoactOptions, Cost, Dataset, ForceModel, FrameStatus,
};
use numpy::{PyArray1, PyArray2};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::args;
use crate::errors::to_py;

/// `[item][frame]` → a (frames, items) array.
fn by_frame<'py>(py: Python<'py>, m: &[Vec<f64>]) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let frames = m.first().map_or(0, Vec::len);
    let rows: Vec<Vec<f64>> = (0..frames)
        .map(|i| m.iter().map(|c| c[i]).collect())
        .collect();
    if rows.is_empty() {
        return Ok(PyArray2::zeros(py, [0, m.len()], false));
    }
    PyArray2::from_vec2(py, &rows).map_err(|e| PyValueError::new_err(e.to_string()))
}

fn codes(s: &[FrameStatus]) -> Vec<f64> {
    s.iter().map(|x| x.code()).collect()
}

fn options(
    cost: &str,
    delta: f64,
    orthosis_max_nm: Vec<f64>,
    assist: bool,
    force_model: &str,
) -> PyResult<CoactOptions> {
    Ok(CoactOptions {
        cost: Cost::parse(cost).map_err(to_py)?,
        delta,
        orthosis_max_nm,
        assist,
        force_model: match force_model {
            "scaled" => ForceModel::Scaled,
            "strict" => ForceModel::Strict,
            other => {
                return Err(PyValueError::new_err(format!(
                    "force_model = '{other}': expected 'scaled' or 'strict'"
                )))
            }
        },
    })
}

fn load(data: PathBuf, muscles: Option<PathBuf>, kinematics: Option<PathBuf>) -> PyResult<Dataset> {
    Dataset::load_csv_dir(&data, muscles.as_deref(), kinematics.as_deref()).map_err(to_py)
}

fn put_fes(py: Python<'_>, out: &Bound<'_, PyDict>, f: &FesProfiles) -> PyResult<()> {
    out.set_item("fes_unit", f.unit)?;
    out.set_item("fes", by_frame(py, &f.stimulus)?)?;
    out.set_item("fes_reach", by_frame(py, &f.reach)?)?;
    out.set_item("excitation", by_frame(py, &f.excitation)?)?;
    Ok(())
}

/// Shares the dataset's joint moments between muscles and orthosis; see the stub.
#[allow(clippy::too_many_arguments)]
#[pyfunction]
#[pyo3(signature = (data, *, cost="cf1", delta=0.5, orthosis_max_nm=vec![80.0, 80.0, 80.0], muscles=None, kinematics=None, assist=true, force_model="scaled", fatigue=None, duration_s=180.0, frequency_hz=None, intensity=None, max_frequency_hz=100.0, threshold=20.0, saturation=60.0))]
fn coactuate<'py>(
    py: Python<'py>,
    data: PathBuf,
    cost: &str,
    delta: f64,
    orthosis_max_nm: Vec<f64>,
    muscles: Option<PathBuf>,
    kinematics: Option<PathBuf>,
    assist: bool,
    force_model: &str,
    fatigue: Option<&str>,
    duration_s: f64,
    frequency_hz: Option<f64>,
    intensity: Option<f64>,
    max_frequency_hz: f64,
    threshold: f64,
    saturation: f64,
) -> PyResult<Bound<'py, PyDict>> {
    let opts = options(cost, delta, orthosis_max_nm, assist, force_model)?;
    let ds = load(data, muscles, kinematics)?;
    let fatigue = match fatigue {
        None => None,
        Some("exponential") => Some(FatigueModel::Exponential(ExponentialFatigue::default())),
        Some("riener") => Some(FatigueModel::Riener(RienerFatigue::default())),
        Some(other) => {
            return Err(PyValueError::new_err(format!(
                "fatigue = '{other}': expected None, 'exponential' or 'riener'"
            )))
        }
    };
    let opts = RunOptions {
        coact: opts,
        fes: FesSettings {
            threshold,
            saturation,
            frequency_hz,
            intensity,
            max_frequency_hz,
        }
        .options()
        .map_err(to_py)?,
        fatigue: fatigue.map(|model| FatigueOptions { model, duration_s }),
    };
    let run = py.detach(|| run::run(&ds, &opts)).map_err(to_py)?;
    let out = PyDict::new(py);
    out.set_item(
        "muscles",
        ds.muscles
            .iter()
            .map(|m| m.name.clone())
            .collect::<Vec<_>>(),
    )?;
    out.set_item("joints", ds.joints.clone())?;
    match &run {
        CoactRun::Cycle { result: r, fes } => {
            out.set_item("t_s", PyArray1::from_slice(py, &r.t_s))?;
            out.set_item("pct", PyArray1::from_slice(py, &r.pct))?;
            out.set_item("status", PyArray1::from_vec(py, codes(&r.status)))?;
            out.set_item("activation", by_frame(py, &r.activation)?)?;
            out.set_item("force_N", by_frame(py, &r.force_n)?)?;
            out.set_item("max_force_N", by_frame(py, &r.max_force_n)?)?;
            out.set_item("orthosis_Nm", by_frame(py, &r.orthosis_nm)?)?;
            out.set_item("muscle_torque_Nm", by_frame(py, &r.muscle_torque_nm)?)?;
            out.set_item("moment_Nm", by_frame(py, &r.moment_nm)?)?;
            out.set_item("max_effort", PyArray1::from_slice(py, &r.max_effort))?;
            out.set_item("infeasible_frames", r.infeasible())?;
            out.set_item("max_equality_residual_Nm", r.max_equality_residual_nm)?;
            put_fes(py, &out, fes)?;
        }
        CoactRun::Fatigue {
            run,
            fes,
            moment_nm,
        } => {
            let s = run.summary();
            out.set_item("t_s", PyArray1::from_slice(py, &run.t_s))?;
            out.set_item("status", PyArray1::from_vec(py, codes(&run.status)))?;
            out.set_item("psi", by_frame(py, &run.psi)?)?;
            out.set_item("activation", by_frame(py, &run.activation)?)?;
            out.set_item("force_N", by_frame(py, &run.force_n)?)?;
            out.set_item("orthosis_Nm", by_frame(py, &run.orthosis_nm)?)?;
            out.set_item("muscle_torque_Nm", by_frame(py, &run.muscle_torque_nm)?)?;
            out.set_item("moment_Nm", by_frame(py, moment_nm)?)?;
            out.set_item("frames_per_cycle", run.frames_per_cycle)?;
            out.set_item("cycles", run.cycles)?;
            out.set_item("cycle_start_s", PyArray1::from_slice(py, &s.start_s))?;
            out.set_item(
                "cycle_mean_activation",
                PyArray1::from_slice(py, &s.mean_activation),
            )?;
            out.set_item("cycle_orthosis_share", by_frame(py, &s.orthosis_share)?)?;
            out.set_item("max_equality_residual_Nm", run.max_equality_residual_nm)?;
            put_fes(py, &out, fes)?;
        }
    }
    Ok(out)
}

/// One frame's problem data (for checking the optimum independently); see the stub.
#[allow(clippy::too_many_arguments)]
#[pyfunction]
#[pyo3(signature = (data, frame, *, cost="cf1", delta=0.5, orthosis_max_nm=vec![80.0, 80.0, 80.0], muscles=None, kinematics=None, assist=true, force_model="scaled"))]
fn coactuation_frame<'py>(
    py: Python<'py>,
    data: PathBuf,
    frame: &Bound<'py, PyAny>,
    cost: &str,
    delta: f64,
    orthosis_max_nm: Vec<f64>,
    muscles: Option<PathBuf>,
    kinematics: Option<PathBuf>,
    assist: bool,
    force_model: &str,
) -> PyResult<Bound<'py, PyDict>> {
    // The host reports a frame beyond the cycle as a co-actuation error.
    let frame = args::unsigned(frame, "frame", |m| {
        to_py(myostim_host::Error::Coactuation(m))
    })?;
    let opts = options(cost, delta, orthosis_max_nm, assist, force_model)?;
    let fd = py.detach(|| {
        let ds = load(data, muscles, kinematics)?;
        let cap = capacity(&ds);
        frame_data(&ds, &cap, &opts, frame).map_err(to_py)
    })?;
    let out = PyDict::new(py);
    out.set_item("moment_Nm", PyArray1::from_slice(py, &fd.moment_nm))?;
    out.set_item(
        "moment_arm_m",
        PyArray2::from_vec2(py, &fd.arm_m).map_err(|e| PyValueError::new_err(e.to_string()))?,
    )?;
    out.set_item(
        "force_per_activation_N",
        PyArray1::from_slice(py, &fd.force_per_activation_n),
    )?;
    out.set_item("passive_N", PyArray1::from_slice(py, &fd.passive_n))?;
    let lb: Vec<f64> = fd.bounds_nm.iter().map(|b| b.0).collect();
    let ub: Vec<f64> = fd.bounds_nm.iter().map(|b| b.1).collect();
    out.set_item("orthosis_lower_Nm", PyArray1::from_vec(py, lb))?;
    out.set_item("orthosis_upper_Nm", PyArray1::from_vec(py, ub))?;
    out.set_item(
        "activation_weight",
        PyArray1::from_slice(py, &fd.activation_weight),
    )?;
    out.set_item("torque_weight", PyArray1::from_slice(py, &fd.torque_weight))?;
    Ok(out)
}

/// Registers the co-actuation functions.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(coactuate, m)?)?;
    m.add_function(wrap_pyfunction!(coactuation_frame, m)?)?;
    Ok(())
}
