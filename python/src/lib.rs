//! `myostim._native`: the thin pyo3 layer over myostim-host. It converts numpy arrays
//! and Python values to the host's types and back, and turns the host's errors into
//! myostim's exception classes; it computes nothing itself.

mod args;
mod arrays;
mod coactuation;
mod device;
mod errors;
mod identify;
mod muscle;
mod opensim;
mod record;
mod safety;
mod synthesis;

use errors::{to_py, PatternError};

use std::collections::BTreeMap;
use std::path::PathBuf;

use myostim_core::knee::KneeParams;
use myostim_core::pattern::TrainShape;
use myostim_host::pattern::{ChannelArrays, StimPattern};
use myostim_host::simulate::{simulate_knee_in, SimOptions, Trajectory};
use numpy::{AllowTypeChange, PyArray1, PyArrayLike1};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict, PyMapping};

/// The seated knee model (quadriceps, hamstrings, shank; docs/models.md M1).
#[pyclass(module = "myostim._native", frozen)]
#[derive(Debug, Clone)]
struct KneeModel {
    params: KneeParams<f64>,
}

#[pymethods]
impl KneeModel {
    /// The built-in illustrative model.
    #[staticmethod]
    fn default() -> Self {
        KneeModel {
            params: KneeParams::default(),
        }
    }

    /// A model from TOML text (the form `to_toml` and `myostim model show knee` give).
    #[staticmethod]
    fn from_toml(text: &str) -> PyResult<Self> {
        myostim_host::model::from_toml(text)
            .map(|params| KneeModel { params })
            .map_err(to_py)
    }

    /// A model from a TOML file.
    #[staticmethod]
    fn load(path: PathBuf) -> PyResult<Self> {
        myostim_host::model::load_file(&path)
            .map(|params| KneeModel { params })
            .map_err(to_py)
    }

    /// The model as TOML text.
    fn to_toml(&self) -> String {
        myostim_host::model::to_toml(&self.params)
    }

    /// The names of every parameter (`table.key`).
    #[staticmethod]
    fn param_names() -> Vec<String> {
        myostim_host::model::param_names()
    }

    /// One parameter's value by its `table.key` name.
    fn get(&self, name: &str) -> PyResult<f64> {
        myostim_host::model::get_param(&self.params, name).map_err(to_py)
    }

    /// A copy with one parameter changed (validated).
    fn with_param(&self, name: &str, value: f64) -> PyResult<Self> {
        myostim_host::model::with_param(&self.params, name, value)
            .map(|params| KneeModel { params })
            .map_err(to_py)
    }

    /// Simulates `duration_s` seconds under `pattern`; returns a dict of numpy arrays
    /// keyed by unit-carrying column names (as the CLI's CSV).
    // The arguments are the Python signature's keywords.
    #[allow(clippy::too_many_arguments)]
    #[pyo3(
        signature = (pattern, duration_s, *, step_us=None, output_every=None, initial_angle_deg=None, precision="f64"),
        text_signature = "($self, pattern, duration_s, *, step_us=1000, output_every=1, initial_angle_deg=None, precision='f64')"
    )]
    fn simulate<'py>(
        &self,
        py: Python<'py>,
        pattern: &Pattern,
        duration_s: f64,
        step_us: Option<&Bound<'py, PyAny>>,
        output_every: Option<&Bound<'py, PyAny>>,
        initial_angle_deg: Option<f64>,
        precision: &str,
    ) -> PyResult<Bound<'py, PyDict>> {
        // The host reports these settings' range errors as SimulationError.
        let settings = |m| to_py(myostim_host::Error::Settings(m));
        let d = SimOptions::default();
        let options = SimOptions {
            step_us: args::unsigned_or(step_us, "step_us", d.step_us, settings)?,
            output_every: args::unsigned_or(
                output_every,
                "output_every",
                d.output_every,
                settings,
            )?,
            initial_angle_deg,
        };
        let params = self.params;
        let pat = pattern.inner.clone();
        let traj: Trajectory = match precision {
            "f64" => py.detach(|| simulate_knee_in::<f64>(&params, &pat, duration_s, &options)),
            "f32" => py.detach(|| simulate_knee_in::<f32>(&params, &pat, duration_s, &options)),
            other => {
                return Err(PyValueError::new_err(format!(
                    "precision = '{other}': expected 'f64' or 'f32'"
                )))
            }
        }
        .map_err(to_py)?;
        let out = PyDict::new(py);
        for (name, col) in traj.columns() {
            out.set_item(name, PyArray1::from_slice(py, col))?;
        }
        Ok(out)
    }

    fn __repr__(&self) -> String {
        format!(
            "KneeModel(quadriceps Fcm = {} N, hamstrings Fcm = {} N, J = {} kg·m²)",
            self.params.quadriceps.f_cm, self.params.hamstrings.f_cm, self.params.joint.inertia
        )
    }

    fn __eq__(&self, other: &Self) -> bool {
        self.params == other.params
    }

    /// Pickling: `myostim._restore("KneeModel", TOML text)`, exact.
    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyAny>)> {
        let text = myostim_host::model::to_toml(&self.params);
        reduce(py, "KneeModel", text.into_pyobject(py)?.into_any())
    }
}

/// Arrays of one channel: a float, a sequence or a numpy array.
fn values(obj: &Bound<'_, PyAny>, what: &str, muscle: &str) -> PyResult<Vec<f64>> {
    if let Ok(x) = obj.extract::<f64>() {
        return Ok(vec![x]);
    }
    let arr: PyArrayLike1<'_, f64, AllowTypeChange> = obj.extract().map_err(|_| {
        PatternError::new_err(format!(
            "pattern: channel '{muscle}': {what} must be a number or a 1-D array of numbers"
        ))
    })?;
    Ok(arr.as_array().to_vec())
}

/// One of a channel's train integers (`burst`, `interphase_gap_us`, …), `default` when
/// absent; wrong, it is named with its channel (PatternError for a value out of the
/// type's range, TypeError for a non-int).
fn train_int<T: args::Unsigned>(
    spec: &Bound<'_, PyMapping>,
    muscle: &str,
    k: &str,
    default: T,
) -> PyResult<T> {
    if !spec.contains(k)? {
        return Ok(default);
    }
    let name = format!("pattern: channel '{muscle}': {k}");
    args::unsigned(&spec.get_item(k)?, &name, PatternError::new_err)
}

/// A stimulation pattern: per muscle, piecewise-constant samples of pulse width (µs),
/// amplitude (mA) and frequency (Hz) starting at `t_s` (s), until `duration_s`.
#[pyclass(module = "myostim._native", frozen)]
#[derive(Debug, Clone)]
struct Pattern {
    inner: StimPattern,
}

#[pymethods]
impl Pattern {
    /// `Pattern(duration_s, {"quadriceps": {"t_s": …, "pulse_width_us": …,
    /// "amplitude_mA": …, "frequency_Hz": …}, …})`; each value a number (for every
    /// sample) or an array (one per sample).
    #[new]
    fn new(duration_s: f64, channels: &Bound<'_, PyAny>) -> PyResult<Self> {
        let channels = channels.cast::<PyMapping>().map_err(|_| {
            PatternError::new_err("pattern: channels must be a mapping of muscle name to arrays")
        })?;
        let mut arrays = Vec::new();
        for item in channels.items()?.iter() {
            let (name, spec): (Bound<'_, PyAny>, Bound<'_, PyAny>) = item.extract()?;
            let muscle: String = name
                .extract()
                .map_err(|_| PatternError::new_err("pattern: channel names must be strings"))?;
            let spec = spec.cast::<PyMapping>().map_err(|_| {
                PatternError::new_err(format!(
                    "pattern: channel '{muscle}': expected a mapping of field name to values"
                ))
            })?;
            let keys = [
                "t_s",
                "pulse_width_us",
                "amplitude_mA",
                "frequency_Hz",
                "burst",
                "burst_spacing_us",
                "ramp_up_pulses",
                "ramp_down_pulses",
                "interphase_gap_us",
            ];
            for k in spec.keys()?.iter() {
                let k: String = k.extract()?;
                if !keys.contains(&k.as_str()) {
                    return Err(PatternError::new_err(format!(
                        "pattern: channel '{muscle}': unknown key '{k}' (expected {})",
                        keys.join(", ")
                    )));
                }
            }
            let get = |k: &str| -> PyResult<Vec<f64>> {
                if !spec.contains(k)? {
                    return Err(PatternError::new_err(format!(
                        "pattern: channel '{muscle}': missing '{k}'"
                    )));
                }
                let v = spec.get_item(k)?;
                values(&v, k, &muscle)
            };
            let d = TrainShape::default();
            let train = TrainShape {
                burst: train_int(spec, &muscle, "burst", d.burst)?,
                burst_spacing_us: train_int(spec, &muscle, "burst_spacing_us", d.burst_spacing_us)?,
                ramp_up_pulses: train_int(spec, &muscle, "ramp_up_pulses", d.ramp_up_pulses)?,
                ramp_down_pulses: train_int(spec, &muscle, "ramp_down_pulses", d.ramp_down_pulses)?,
                interphase_gap_us: train_int(
                    spec,
                    &muscle,
                    "interphase_gap_us",
                    d.interphase_gap_us,
                )?,
            };
            arrays.push(ChannelArrays {
                train,
                t_s: get("t_s")?,
                pulse_width_us: get("pulse_width_us")?,
                amplitude_ma: get("amplitude_mA")?,
                frequency_hz: get("frequency_Hz")?,
                muscle,
            });
        }
        StimPattern::from_arrays(duration_s, arrays)
            .map(|inner| Pattern { inner })
            .map_err(to_py)
    }

    /// A pattern from JSON text (the file form).
    #[staticmethod]
    fn from_json(text: &str) -> PyResult<Self> {
        StimPattern::from_json(text)
            .map(|inner| Pattern { inner })
            .map_err(to_py)
    }

    /// A pattern from a JSON file.
    #[staticmethod]
    fn load(path: PathBuf) -> PyResult<Self> {
        StimPattern::load(&path)
            .map(|inner| Pattern { inner })
            .map_err(to_py)
    }

    /// The pattern as JSON text.
    fn to_json(&self) -> String {
        self.inner.to_json()
    }

    /// Writes the pattern as a JSON file (atomically).
    fn save(&self, path: PathBuf) -> PyResult<()> {
        self.inner.save(&path).map_err(to_py)
    }

    /// The device form (bytes: version byte, postcard, CRC-32), with `limits` embedded
    /// when given (the device then plays within the stricter of those and its own; the
    /// pattern must meet them, else `ViolationError` lists every violation).
    #[pyo3(signature = (limits=None))]
    fn encode<'py>(
        &self,
        py: Python<'py>,
        limits: Option<&safety::PyLimits>,
    ) -> PyResult<Bound<'py, PyBytes>> {
        let l = limits.map(|l| l.inner);
        if let Some(l) = &l {
            myostim_host::supervise::validate(&self.inner, l).map_err(to_py)?;
        }
        let bytes = myostim_host::supervise::encode(&self.inner, l.as_ref()).map_err(to_py)?;
        Ok(PyBytes::new(py, &bytes))
    }

    /// A pattern from its device form; anything malformed (version, CRC, length,
    /// content) raises `DeviceError`. The channels are named `channel0`, `channel1`, …
    /// (the device form carries no muscle names), the values are the `f32` the device
    /// holds. Limits embedded in the bytes: `Limits.from_device(data)`.
    #[staticmethod]
    fn decode(data: &[u8]) -> PyResult<Self> {
        myostim_host::supervise::decode(data)
            .map(|(inner, _limits)| Pattern { inner })
            .map_err(to_py)
    }

    /// The duration (s).
    #[getter]
    fn duration_s(&self) -> f64 {
        self.inner.duration_s()
    }

    /// The stimulated muscles, in channel order.
    #[getter]
    fn muscles(&self) -> Vec<String> {
        self.inner
            .channels
            .iter()
            .map(|c| c.muscle.clone())
            .collect()
    }

    /// One channel's samples as a dict of numpy arrays.
    fn channel<'py>(&self, py: Python<'py>, muscle: &str) -> PyResult<Bound<'py, PyDict>> {
        let arrays = self.inner.to_arrays();
        let c = arrays
            .into_iter()
            .find(|c| c.muscle == muscle)
            .ok_or_else(|| {
                PatternError::new_err(format!("the pattern has no channel '{muscle}'"))
            })?;
        let out = PyDict::new(py);
        let cols: BTreeMap<&str, Vec<f64>> = [
            ("t_s", c.t_s),
            ("pulse_width_us", c.pulse_width_us),
            ("amplitude_mA", c.amplitude_ma),
            ("frequency_Hz", c.frequency_hz),
        ]
        .into_iter()
        .collect();
        for (k, v) in cols {
            out.set_item(k, PyArray1::from_vec(py, v))?;
        }
        Ok(out)
    }

    fn __repr__(&self) -> String {
        format!(
            "Pattern(duration_s={}, muscles={:?})",
            self.inner.duration_s(),
            self.muscles()
        )
    }

    fn __eq__(&self, other: &Self) -> bool {
        self.inner == other.inner
    }

    /// Pickling: `myostim._restore("Pattern", JSON text)`, exact.
    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyAny>)> {
        reduce(
            py,
            "Pattern",
            self.inner.to_json().into_pyobject(py)?.into_any(),
        )
    }
}

/// What `__reduce__` returns: `myostim._restore` (a function of the package, found by
/// name when unpickling) and its arguments `(kind, state)`.
pub(crate) fn reduce<'py>(
    py: Python<'py>,
    kind: &str,
    state: Bound<'py, PyAny>,
) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyAny>)> {
    let restore = py.import("myostim")?.getattr("_restore")?;
    let args = (kind, state).into_pyobject(py)?.into_any();
    Ok((restore, args))
}

/// The native module.
#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<KneeModel>()?;
    m.add_class::<Pattern>()?;
    errors::register(m)?;
    safety::register(m)?;
    muscle::register(m)?;
    identify::register(m)?;
    record::register(m)?;
    synthesis::register(m)?;
    coactuation::register(m)?;
    opensim::register(m)?;
    device::register(m)?;
    m.add(
        "PULSE_WIDTH_CEILING_US",
        myostim_core::units::PULSE_WIDTH_CEILING_US,
    )?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
