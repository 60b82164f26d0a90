//! Stimulation limits, the check of a pattern against them and the supervised run:
//! `Limits`, `validate` and `supervise` of `myostim._native`. Everything is computed by
//! myostim-host (`limits`, `supervise`), which runs the core's scheduler and safety
//! supervisor; this file only converts.

use std::path::PathBuf;

use myostim_core::safety::{Event, Limits as CoreLimits, Reason, MAX_CHANNELS};
use myostim_core::stim::BiphasicPulse;
use myostim_host::limits;
use myostim_host::supervise::{self, DEFAULT_TICK_US};
use numpy::PyArray1;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use crate::args;
use crate::errors::{to_py, LimitsError};
use crate::Pattern;

/// Stimulation limits: device-wide values and one table per output channel.
#[pyclass(name = "Limits", module = "myostim._native", frozen)]
#[derive(Debug, Clone)]
pub(crate) struct PyLimits {
    pub(crate) inner: CoreLimits,
}

impl PyLimits {
    /// One value of every channel in use, by its file key.
    fn per_channel(&self, key: &str) -> Vec<f64> {
        self.inner
            .channels
            .iter()
            .take(usize::from(self.inner.channel_count))
            .map(|c| {
                limits::channel_values(c)
                    .into_iter()
                    .find(|(k, _)| *k == key)
                    .map_or(f64::NAN, |(_, v)| v)
            })
            .collect()
    }

    fn device(&self, key: &str) -> f64 {
        limits::device_values(&self.inner)
            .into_iter()
            .find(|(k, _)| *k == key)
            .map_or(f64::NAN, |(_, v)| v)
    }
}

/// The limits to use: the given ones, or the built-in defaults (surface electrodes).
pub(crate) fn or_default(limits: Option<&PyLimits>) -> CoreLimits {
    limits.map_or_else(CoreLimits::default, |l| l.inner)
}

#[pymethods]
impl PyLimits {
    /// The built-in defaults: eight surface channels (as `Limits.default()`).
    #[new]
    fn new() -> Self {
        PyLimits {
            inner: CoreLimits::default(),
        }
    }

    /// The built-in defaults: eight surface channels, a 1 s watchdog.
    #[staticmethod]
    fn default() -> Self {
        Self::new()
    }

    /// The defaults with every channel set to a preset: `"surface"` or `"implanted"`.
    #[staticmethod]
    fn preset(kind: &str) -> PyResult<Self> {
        limits::preset_limits(kind)
            .map(|inner| PyLimits { inner })
            .map_err(to_py)
    }

    /// The preset names `preset` and a file's `kind` accept.
    #[staticmethod]
    fn presets() -> Vec<&'static str> {
        limits::PRESETS.to_vec()
    }

    /// Limits from TOML text (the form `to_toml` and `myostim limits show` give).
    #[staticmethod]
    fn from_toml(text: &str) -> PyResult<Self> {
        limits::from_toml(text)
            .map(|inner| PyLimits { inner })
            .map_err(to_py)
    }

    /// Limits from a TOML file.
    #[staticmethod]
    fn load(path: PathBuf) -> PyResult<Self> {
        limits::load(Some(&path))
            .map(|inner| PyLimits { inner })
            .map_err(to_py)
    }

    /// The limits embedded in device-form bytes (`Pattern.encode(limits)`), or None;
    /// bytes that do not decode whole raise `DeviceError`.
    #[staticmethod]
    fn from_device(data: &[u8]) -> PyResult<Option<Self>> {
        supervise::decode(data)
            .map(|(_, l)| l.map(|inner| PyLimits { inner }))
            .map_err(to_py)
    }

    /// The stricter of each value of these limits and `other` (how a device combines
    /// its own limits with those a pattern carries).
    fn tighten(&self, other: &Self) -> Self {
        PyLimits {
            inner: self.inner.tighten(&other.inner),
        }
    }

    /// The limits as TOML text; `from_toml` reads it back exactly.
    fn to_toml(&self) -> String {
        limits::to_toml(&self.inner)
    }

    /// Pickling: `myostim._restore("Limits", TOML text)`, exact.
    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyAny>)> {
        let text = limits::to_toml(&self.inner);
        crate::reduce(py, "Limits", text.into_pyobject(py)?.into_any())
    }

    /// Writes the limits as a TOML file (atomically).
    fn save(&self, path: PathBuf) -> PyResult<()> {
        let text = limits::to_toml(&self.inner);
        myostim_host::io::write_atomic(&path, |w| w.write_all(text.as_bytes())).map_err(to_py)
    }

    /// The number of output channels in use (channels 0 to `channel_count - 1`).
    #[getter]
    fn channel_count(&self) -> u8 {
        self.inner.channel_count
    }

    /// The watchdog timeout (ms): outputs stop when the supervisor is not fed for this long.
    #[getter]
    fn watchdog_timeout_ms(&self) -> f64 {
        self.device("watchdog_timeout_ms")
    }

    /// The smallest gap between pulses of different channels on the output stage (µs).
    #[getter]
    fn min_channel_gap_us(&self) -> f64 {
        self.device("min_channel_gap_us")
    }

    /// The longest delay the scheduler may add to keep channels apart (µs).
    #[getter]
    fn max_schedule_delay_us(&self) -> f64 {
        self.device("max_schedule_delay_us")
    }

    /// Per channel in use: the largest amplitude (mA).
    #[getter(max_amplitude_mA)]
    fn max_amplitude_ma(&self) -> Vec<f64> {
        self.per_channel("max_amplitude_mA")
    }

    /// Per channel in use: the largest phase width (µs), at most 420.
    #[getter]
    fn max_phase_width_us(&self) -> Vec<f64> {
        self.per_channel("max_phase_width_us")
    }

    /// Per channel in use: the lowest frequency a pattern sample may ask for (Hz).
    #[getter(min_frequency_Hz)]
    fn min_frequency_hz(&self) -> Vec<f64> {
        self.per_channel("min_frequency_Hz")
    }

    /// Per channel in use: the highest frequency a pattern sample may ask for (Hz).
    #[getter(max_frequency_Hz)]
    fn max_frequency_hz(&self) -> Vec<f64> {
        self.per_channel("max_frequency_Hz")
    }

    /// Per channel in use: the largest charge per phase (µC).
    #[getter(max_charge_per_phase_uC)]
    fn max_charge_per_phase_uc(&self) -> Vec<f64> {
        self.per_channel("max_charge_per_phase_uC")
    }

    /// One channel's limits as a dict keyed by the file's keys (units in the names:
    /// `max_amplitude_mA`, `max_phase_width_us`, `max_train_s`, …).
    fn channel<'py>(
        &self,
        py: Python<'py>,
        index: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let n = usize::from(self.inner.channel_count);
        let out_of_range = || {
            LimitsError::new_err(format!(
                "channel {index}: the limits have {n} channels in use (0–{})",
                n.saturating_sub(1)
            ))
        };
        let i: usize = args::unsigned(index, "index", |_| out_of_range())?;
        let c = self
            .inner
            .channels
            .get(i)
            .filter(|_| i < n)
            .ok_or_else(out_of_range)?;
        let out = PyDict::new(py);
        for (k, v) in limits::channel_values(c) {
            out.set_item(k, v)?;
        }
        Ok(out)
    }

    /// The device-wide limits as a dict keyed by the file's keys (`channel_count`,
    /// `watchdog_timeout_ms`, `min_channel_gap_us`, `max_schedule_delay_us`).
    fn device_values<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let out = PyDict::new(py);
        for (k, v) in limits::device_values(&self.inner) {
            out.set_item(k, v)?;
        }
        Ok(out)
    }

    fn __repr__(&self) -> String {
        format!(
            "Limits(channel_count={}, max_amplitude_mA={:?}, max_phase_width_us={:?})",
            self.inner.channel_count,
            self.max_amplitude_ma(),
            self.max_phase_width_us()
        )
    }

    fn __eq__(&self, other: &Self) -> bool {
        self.inner == other.inner
    }
}

/// Every way `pattern` breaks `limits` (default: the built-in surface limits), as a
/// list of dicts: `channel` (index), `muscle`, `sample` (index, or None for a
/// channel-wide finding), `quantity` (e.g. "amplitude", "pulse_width",
/// "frequency_high", "charge"), `value` and `limit` (in `unit`: "mA", "us", "Hz",
/// "nC", or "" for structural findings) and `message`. Empty: the pattern may be played.
#[pyfunction]
#[pyo3(name = "validate", signature = (pattern, limits=None))]
fn py_validate<'py>(
    py: Python<'py>,
    pattern: &Pattern,
    limits: Option<&PyLimits>,
) -> PyResult<Bound<'py, PyList>> {
    let l = or_default(limits);
    let found = supervise::check(&pattern.inner, &l);
    let out = PyList::empty(py);
    for n in found {
        let d = PyDict::new(py);
        let v = n.violation;
        d.set_item("channel", v.channel)?;
        d.set_item("muscle", n.muscle)?;
        d.set_item("sample", v.sample)?;
        d.set_item("quantity", v.kind.name())?;
        d.set_item("value", v.value)?;
        d.set_item("limit", v.limit)?;
        d.set_item("unit", v.kind.unit())?;
        d.set_item("message", n.message)?;
        out.append(d)?;
    }
    Ok(out)
}

/// A numpy array of strings (dtype `<U…`, also when empty).
fn str_array<'py>(py: Python<'py>, items: Vec<&str>) -> PyResult<Bound<'py, PyAny>> {
    let np = py.import("numpy")?;
    let kwargs = PyDict::new(py);
    kwargs.set_item("dtype", np.getattr("str_")?)?;
    np.call_method("array", (items,), Some(&kwargs))
}

/// Runs the core's scheduler and safety supervisor over `pattern` (within `limits`,
/// default the built-in surface limits; a simulated clock ticking every `tick_us` µs
/// and feeding the watchdog), exactly as the stimulator does.
#[pyfunction]
#[pyo3(
    name = "supervise",
    signature = (pattern, limits=None, *, tick_us=None),
    text_signature = "(pattern, limits=None, *, tick_us=1000)"
)]
fn py_supervise<'py>(
    py: Python<'py>,
    pattern: &Pattern,
    limits: Option<&PyLimits>,
    tick_us: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    let tick_us = args::unsigned_or(tick_us, "tick_us", DEFAULT_TICK_US, |m| {
        to_py(myostim_host::Error::Settings(m))
    })?;
    let l = or_default(limits);
    let p = pattern.inner.clone();
    let r = py
        .detach(|| supervise::supervise(&p, &l, tick_us))
        .map_err(to_py)?;

    let pulses = PyDict::new(py);
    let col = |f: &dyn Fn(&BiphasicPulse) -> i64| -> Vec<i64> { r.pulses.iter().map(f).collect() };
    let t_us = col(&|p| i64::try_from(p.t_us).unwrap_or(i64::MAX));
    pulses.set_item("t_us", PyArray1::from_vec(py, t_us))?;
    pulses.set_item(
        "channel",
        PyArray1::from_vec(py, col(&|p| i64::from(p.channel))),
    )?;
    pulses.set_item(
        "phase_width_us",
        PyArray1::from_vec(py, col(&|p| i64::from(p.first.width_us))),
    )?;
    pulses.set_item(
        "interphase_gap_us",
        PyArray1::from_vec(py, col(&|p| i64::from(p.interphase_gap_us))),
    )?;
    // µA and pC are integers; one correctly rounded division gives the double nearest
    // to the exact mA and nC (the CSV's decimals).
    let amplitude: Vec<f64> = r
        .pulses
        .iter()
        .map(|p| f64::from(p.first.amplitude_ua) / 1000.0)
        .collect();
    pulses.set_item("amplitude_mA", PyArray1::from_vec(py, amplitude))?;
    let charge: Vec<f64> = r
        .pulses
        .iter()
        .map(|p| p.charge_pc() as f64 / 1000.0)
        .collect();
    pulses.set_item("charge_nC", PyArray1::from_vec(py, charge))?;

    let events = PyDict::new(py);
    let ev_t: Vec<i64> = r
        .events
        .iter()
        .map(|e| i64::try_from(e.t_us).unwrap_or(i64::MAX))
        .collect();
    events.set_item("t_us", PyArray1::from_vec(py, ev_t))?;
    let ev_ch: Vec<i64> = r
        .events
        .iter()
        .map(|e| e.channel.map_or(-1, i64::from))
        .collect();
    events.set_item("channel", PyArray1::from_vec(py, ev_ch))?;
    events.set_item(
        "reason",
        str_array(py, r.events.iter().map(|e| e.reason.name()).collect())?,
    )?;
    for (name, f) in [
        ("requested", Event::requested as fn(&Event) -> f64),
        ("applied", Event::applied),
        ("limit", Event::limit),
    ] {
        let v: Vec<f64> = r.events.iter().map(f).collect();
        events.set_item(name, PyArray1::from_vec(py, v))?;
    }
    events.set_item(
        "unit",
        str_array(py, r.events.iter().map(|e| e.reason.unit()).collect())?,
    )?;

    let counts = PyDict::new(py);
    for reason in Reason::ALL {
        let n = r.supervisor.total(reason);
        if n > 0 {
            counts.set_item(reason.name(), n)?;
        }
    }
    let by_channel = PyList::empty(py);
    for (ch, reason, n) in supervise::counts(&r.supervisor) {
        let d = PyDict::new(py);
        d.set_item("channel", ch)?;
        d.set_item("reason", reason.name())?;
        d.set_item("count", n)?;
        by_channel.append(d)?;
    }

    let out = PyDict::new(py);
    out.set_item("pulses", pulses)?;
    out.set_item("events", events)?;
    out.set_item("counts", counts)?;
    out.set_item("counts_by_channel", by_channel)?;
    Ok(out)
}

/// Adds `Limits`, `validate`, `supervise` and `MAX_CHANNELS` to the module.
pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyLimits>()?;
    m.add_function(wrap_pyfunction!(py_validate, m)?)?;
    m.add_function(wrap_pyfunction!(py_supervise, m)?)?;
    m.add("MAX_CHANNELS", MAX_CHANNELS)?;
    Ok(())
}
