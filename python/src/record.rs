//! Recordings (MCAP) read into numpy arrays: `myostim.read_recording`.

use std::path::PathBuf;

use myostim_host::record::{Column, Recording};
use numpy::PyArray1;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::errors::to_py;

/// Reads an MCAP recording: per topic, a dict with `log_time_ns` (uint64, ns since the
/// start) and one entry per field of its schema (float64 arrays for numbers, integers
/// and nulls as NaN; lists of str for text, made arrays by the Python wrapper); and the
/// summary (channels, schemas, counts, metadata) as JSON text.
#[pyfunction]
fn _read_recording<'py>(py: Python<'py>, path: PathBuf) -> PyResult<(Bound<'py, PyDict>, String)> {
    let rec = py.detach(|| Recording::read(&path)).map_err(to_py)?;
    let summary = rec.summary_json().to_string();
    let out = PyDict::new(py);
    for c in rec.channels {
        let d = PyDict::new(py);
        d.set_item("log_time_ns", PyArray1::from_vec(py, c.log_time_ns))?;
        for (name, col) in c.fields {
            match col {
                Column::Numbers(v) => d.set_item(name, PyArray1::from_vec(py, v))?,
                Column::Texts(v) => d.set_item(name, v)?,
            }
        }
        out.set_item(c.topic, d)?;
    }
    Ok((out, summary))
}

/// Adds the recording functions to the native module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(_read_recording, m)?)
}
