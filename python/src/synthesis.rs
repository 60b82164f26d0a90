//! Pattern synthesis (paper 1's strategies) for Python: `synthesize` and
//! `SynthesisCost` (the same cost, evaluated without derivatives, for baselines).

use std::path::{Path, PathBuf};

use myostim_host::synthesis::report::{Report, ReportCriteria};
use myostim_host::synthesis::{self, CostFunction, Strategy, Synthesis, SynthesisOptions, Weights};
use numpy::{AllowTypeChange, PyArray1, PyArrayLike1};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::args;
use crate::errors::to_py;
use crate::{KneeModel, Pattern};

/// Weights from `"weighting1"`, `"weighting2"` or a 3-sequence (w_err, w_q, w_h).
fn weights(obj: &Bound<'_, PyAny>) -> PyResult<Weights> {
    if let Ok(s) = obj.extract::<String>() {
        return Weights::parse(&s).map_err(to_py);
    }
    let v: Vec<f64> = obj.extract().map_err(|_| {
        to_py(myostim_host::Error::Synthesis(
            "weights must be 'weighting1', 'weighting2' or (w_err, w_q, w_h)".into(),
        ))
    })?;
    let text = v
        .iter()
        .map(|x| x.to_string())
        .collect::<Vec<_>>()
        .join(",");
    Weights::parse(&text).map_err(to_py)
}

/// The host's range errors of these arguments are SynthesisError.
fn synthesis_error(message: String) -> PyErr {
    to_py(myostim_host::Error::Synthesis(message))
}

/// The options from the Python arguments; `n_samples` and `max_iterations` not given
/// are the host's defaults (20 and 60, as the text signatures show).
fn options(
    strategy: &str,
    w: &Bound<'_, PyAny>,
    n_samples: Option<&Bound<'_, PyAny>>,
    duration_s: f64,
    target_deg: f64,
    max_iterations: Option<&Bound<'_, PyAny>>,
) -> PyResult<SynthesisOptions> {
    let d = SynthesisOptions::default();
    let mut o = SynthesisOptions {
        strategy: Strategy::parse(strategy).map_err(to_py)?,
        weights: weights(w)?,
        n_samples: args::unsigned_or(n_samples, "n_samples", d.n_samples, synthesis_error)?,
        duration_s,
        ..d
    };
    o.task.final_angle_deg = target_deg;
    o.solver.max_iterations = args::unsigned_or(
        max_iterations,
        "max_iterations",
        o.solver.max_iterations,
        synthesis_error,
    )?;
    Ok(o)
}

fn result<'py>(py: Python<'py>, s: Synthesis) -> PyResult<Bound<'py, PyDict>> {
    let out = PyDict::new(py);
    out.set_item("status", s.status.name())?;
    out.set_item("iterations", s.iterations)?;
    out.set_item("cost", s.cost)?;
    out.set_item("violation", s.violation)?;
    out.set_item("end_conditions_met", s.end_conditions_met)?;
    let traj = PyDict::new(py);
    for (name, col) in s.trajectory.columns() {
        traj.set_item(name, PyArray1::from_slice(py, col))?;
    }
    out.set_item("trajectory", traj)?;
    out.set_item(
        "reference_deg",
        s.reference
            .as_ref()
            .map(|r| PyArray1::from_slice(py, &r.angle_deg)),
    )?;
    let crit = criteria_dict(py, &(&s.criteria).into())?;
    crit.set_item(
        "R_co",
        PyArray1::from_vec(py, synthesis::criteria::r_co_series(&s.trajectory)),
    )?;
    out.set_item("criteria", crit)?;
    let pw = PyDict::new(py);
    pw.set_item(
        "quadriceps",
        PyArray1::from_slice(py, &s.pulse_widths_us[0]),
    )?;
    if !s.pulse_widths_us[1].is_empty() {
        pw.set_item(
            "hamstrings",
            PyArray1::from_slice(py, &s.pulse_widths_us[1]),
        )?;
    }
    out.set_item("pulse_width_us", pw)?;
    let sup = PyDict::new(py);
    sup.set_item("pulses", s.supervisor.pulses)?;
    sup.set_item("clamped_or_rate_limited", s.supervisor.clamps)?;
    sup.set_item("refused", s.supervisor.refusals)?;
    out.set_item("supervisor", sup)?;
    let polish = match s.polish {
        Some(p) => {
            let d = PyDict::new(py);
            d.set_item("first_cost", p.first.0)?;
            d.set_item("first_violation", p.first.1)?;
            d.set_item("polished_cost", p.polished.0)?;
            d.set_item("polished_violation", p.polished.1)?;
            d.set_item("polished_samples_off", p.samples_off)?;
            d.set_item("kept", if p.kept_polished { "polished" } else { "first" })?;
            Some(d)
        }
        None => None,
    };
    out.set_item("polish", polish)?;
    out.set_item("pattern", Pattern { inner: s.pattern })?;
    Ok(out)
}

/// Synthesises a pattern; returns a dict with `pattern`, `trajectory`, `criteria`,
/// `status`, `iterations`, and more (see the stubs).
#[allow(clippy::too_many_arguments)]
#[pyfunction]
#[pyo3(
    signature = (model, *, strategy="tracking", weights=None, n_samples=None, duration_s=5.0, target_deg=45.0, max_iterations=None),
    text_signature = "(model, *, strategy='tracking', weights=None, n_samples=20, duration_s=5.0, target_deg=45.0, max_iterations=60)"
)]
fn synthesize<'py>(
    py: Python<'py>,
    model: &KneeModel,
    strategy: &str,
    weights: Option<&Bound<'py, PyAny>>,
    n_samples: Option<&Bound<'py, PyAny>>,
    duration_s: f64,
    target_deg: f64,
    max_iterations: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    let default_w = "weighting1".into_pyobject(py)?.into_any();
    let w = weights.unwrap_or(&default_w);
    let o = options(
        strategy,
        w,
        n_samples,
        duration_s,
        target_deg,
        max_iterations,
    )?;
    let params = model.params;
    let s = py
        .detach(|| synthesis::synthesize(&params, &o, &mut |_| {}))
        .map_err(to_py)?;
    result(py, s)
}

/// The cost a synthesis minimises (eq. 11, 13 or 18; deg²·s + s), evaluated by the
/// same Rust simulation without derivatives: for baselines (scipy) and checks.
#[pyclass(module = "myostim._native", frozen)]
#[derive(Debug)]
struct SynthesisCost {
    inner: CostFunction,
    /// What it was made from (pickling, equality): the model and the options.
    params: myostim_core::knee::KneeParams<f64>,
    strategy: Strategy,
    weights: Weights,
    n_samples: usize,
    duration_s: f64,
    target_deg: f64,
}

#[pymethods]
impl SynthesisCost {
    #[allow(clippy::too_many_arguments)]
    #[new]
    #[pyo3(
        signature = (model, *, strategy="tracking", weights=None, n_samples=None, duration_s=5.0, target_deg=45.0),
        text_signature = "(model, *, strategy='tracking', weights=None, n_samples=20, duration_s=5.0, target_deg=45.0)"
    )]
    fn new(
        py: Python<'_>,
        model: &KneeModel,
        strategy: &str,
        weights: Option<&Bound<'_, PyAny>>,
        n_samples: Option<&Bound<'_, PyAny>>,
        duration_s: f64,
        target_deg: f64,
    ) -> PyResult<Self> {
        let default_w = "weighting1".into_pyobject(py)?.into_any();
        let w = weights.unwrap_or(&default_w);
        // The cost does not iterate: the solver's settings stay the defaults.
        let o = options(strategy, w, n_samples, duration_s, target_deg, None)?;
        let params = model.params;
        py.detach(|| CostFunction::new(&params, &o))
            .map(|inner| SynthesisCost {
                inner,
                params,
                strategy: o.strategy,
                weights: o.weights,
                n_samples: o.n_samples,
                duration_s,
                target_deg,
            })
            .map_err(to_py)
    }

    /// Pickling: `myostim._restore("SynthesisCost", (model TOML, keywords))`.
    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyAny>)> {
        let kw = PyDict::new(py);
        kw.set_item("strategy", self.strategy.name())?;
        let w = self.weights;
        kw.set_item("weights", (w.w_err, w.w_q, w.w_h))?;
        kw.set_item("n_samples", self.n_samples)?;
        kw.set_item("duration_s", self.duration_s)?;
        kw.set_item("target_deg", self.target_deg)?;
        let state = (myostim_host::model::to_toml(&self.params), kw);
        crate::reduce(py, "SynthesisCost", state.into_pyobject(py)?.into_any())
    }

    fn __eq__(&self, other: &Self) -> bool {
        (
            self.params,
            self.strategy,
            self.weights,
            self.n_samples,
            self.duration_s,
            self.target_deg,
        ) == (
            other.params,
            other.strategy,
            other.weights,
            other.n_samples,
            other.duration_s,
            other.target_deg,
        )
    }

    /// Number of pulse widths (n per stimulated muscle, quadriceps first).
    #[getter]
    fn n_variables(&self) -> usize {
        self.inner.n_variables()
    }

    /// PWmax per variable (µs).
    #[getter]
    fn pw_max_us<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        let v: Vec<f64> = (0..self.inner.n_variables())
            .map(|i| self.inner.pw_max_of(i))
            .collect();
        PyArray1::from_vec(py, v)
    }

    /// The solver's starting point (µs): 10 % of PWmax.
    #[getter]
    fn initial_us<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        let v: Vec<f64> = (0..self.inner.n_variables())
            .map(|i| self.inner.pw_max_of(i) * self.inner.x0[i])
            .collect();
        PyArray1::from_vec(py, v)
    }

    /// The smallest width (µs) the solver uses (a width of exactly 0 is no pulse).
    #[getter]
    fn lower_us(&self) -> f64 {
        self.inner.lower_bound_us()
    }

    /// The cost at pulse widths `pw_us` (µs).
    fn __call__(
        &self,
        py: Python<'_>,
        pw_us: PyArrayLike1<'_, f64, AllowTypeChange>,
    ) -> PyResult<f64> {
        let v = pw_us.as_array().to_vec();
        py.detach(|| self.inner.cost(&v)).map_err(to_py)
    }
}

/// The criteria under the report's keys (E_art_W, E_mus, mean_R_co, max_R_co,
/// NRMSD_percent, rms_error_deg, final_angle_deg, final_velocity_deg_s, min_angle_deg,
/// max_angle_deg, max_speed_deg_s).
fn criteria_dict<'py>(py: Python<'py>, c: &ReportCriteria) -> PyResult<Bound<'py, PyDict>> {
    let crit = PyDict::new(py);
    crit.set_item("E_art_W", c.e_art_w)?;
    crit.set_item("E_mus", c.e_mus)?;
    crit.set_item("mean_R_co", c.mean_r_co)?;
    crit.set_item("max_R_co", c.max_r_co)?;
    crit.set_item("NRMSD_percent", c.nrmsd_percent)?;
    crit.set_item("rms_error_deg", c.rms_error_deg)?;
    crit.set_item("final_angle_deg", c.final_angle_deg)?;
    crit.set_item("final_velocity_deg_s", c.final_velocity_deg_s)?;
    crit.set_item("min_angle_deg", c.min_angle_deg)?;
    crit.set_item("max_angle_deg", c.max_angle_deg)?;
    crit.set_item("max_speed_deg_s", c.max_speed_deg_s)?;
    Ok(crit)
}

/// A synthesis report as the host reads it: `strategy`, `status`, `criteria` (the
/// file's keys) and `series` (name → array; `reference_knee_flexion_deg` None without
/// a reference).
fn report_dict<'py>(py: Python<'py>, r: &Report) -> PyResult<Bound<'py, PyDict>> {
    let out = PyDict::new(py);
    out.set_item("strategy", &r.strategy)?;
    out.set_item("status", &r.status)?;
    out.set_item("criteria", criteria_dict(py, &r.criteria)?)?;
    let series = PyDict::new(py);
    series.set_item("reference_knee_flexion_deg", py.None())?;
    for (name, col) in r.series.columns() {
        series.set_item(name, PyArray1::from_slice(py, col))?;
    }
    out.set_item("series", series)?;
    Ok(out)
}

/// Reads a synthesis report (`myostim synthesize --report`); see the stub.
#[pyfunction]
fn read_synthesis_report(py: Python<'_>, path: PathBuf) -> PyResult<Bound<'_, PyDict>> {
    report_dict(py, &Report::read(&path).map_err(to_py)?)
}

/// Reads a synthesis report from its JSON text; see the stub.
#[pyfunction]
fn parse_synthesis_report<'py>(py: Python<'py>, text: &str) -> PyResult<Bound<'py, PyDict>> {
    report_dict(
        py,
        &Report::parse(text, Path::new("<report>")).map_err(to_py)?,
    )
}

/// Each (E_art, E_mus) divided by the largest of its kind; see the stub.
#[pyfunction]
fn normalised_energies(energies: Vec<(f64, f64)>) -> Vec<(f64, f64)> {
    myostim_host::plot::normalise_energies(&energies)
}

/// Registers the synthesis functions and classes.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(synthesize, m)?)?;
    m.add_function(wrap_pyfunction!(read_synthesis_report, m)?)?;
    m.add_function(wrap_pyfunction!(parse_synthesis_report, m)?)?;
    m.add_function(wrap_pyfunction!(normalised_energies, m)?)?;
    m.add_class::<SynthesisCost>()?;
    Ok(())
}
