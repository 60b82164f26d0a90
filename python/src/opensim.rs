//! OpenSim `.sto`/`.mot` tables for Python: `read_sto` and `write_sto` of
//! `myostim._native`, on myostim-host's reader and writer (`opensim::StoTable`); this
//! file only converts a table to and from a dict.
//!
//! The dict: `columns` (label → numpy array, in file order, `time` first, s), `name`
//! (str or None), `version` (int), `in_degrees` (bool), `metadata` (other `key=value`
//! header pairs, str → str, in file order) and `description` (other header lines).

use std::path::PathBuf;

use myostim_host::opensim::StoTable;
use numpy::{AllowTypeChange, PyArray1, PyArrayLike1};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyMapping};

use crate::errors::{to_py, TableError};

/// Reads an OpenSim storage or motion file into a dict (see the module).
#[pyfunction]
fn read_sto<'py>(py: Python<'py>, path: PathBuf) -> PyResult<Bound<'py, PyDict>> {
    let t = py.detach(|| StoTable::load(&path)).map_err(to_py)?;
    let out = PyDict::new(py);
    let columns = PyDict::new(py);
    for (label, col) in t.labels.iter().zip(&t.columns) {
        columns.set_item(label, PyArray1::from_slice(py, col))?;
    }
    out.set_item("columns", columns)?;
    out.set_item("name", t.name.as_deref())?;
    out.set_item("version", t.version)?;
    out.set_item("in_degrees", t.in_degrees)?;
    let metadata = PyDict::new(py);
    for (k, v) in &t.metadata {
        metadata.set_item(k, v)?;
    }
    out.set_item("metadata", metadata)?;
    out.set_item("description", PyList::new(py, &t.description)?)?;
    Ok(out)
}

fn table_err(message: String) -> PyErr {
    TableError::new_err(format!("write_sto: {message}"))
}

/// Writes a dict of the form `read_sto` returns (only `columns` is required; `version`
/// defaults to 1, `in_degrees` to False) as an OpenSim file, atomically. The host checks
/// it first (time first, strictly increasing, columns of one length).
#[pyfunction]
fn write_sto(py: Python<'_>, path: PathBuf, table: &Bound<'_, PyAny>) -> PyResult<()> {
    let table = table
        .cast::<PyMapping>()
        .map_err(|_| table_err("the table must be a dict (as read_sto returns)".into()))?;
    let get = |k: &str| -> PyResult<Option<Bound<'_, PyAny>>> {
        if table.contains(k)? {
            let v = table.get_item(k)?;
            Ok((!v.is_none()).then_some(v))
        } else {
            Ok(None)
        }
    };
    let columns = get("columns")?
        .ok_or_else(|| table_err("no 'columns' (a dict of label to array)".into()))?;
    let columns = columns
        .cast::<PyMapping>()
        .map_err(|_| table_err("'columns' must be a dict of label to array".into()))?;
    let mut labels = Vec::new();
    let mut cols = Vec::new();
    for item in columns.items()?.iter() {
        let (k, v): (Bound<'_, PyAny>, Bound<'_, PyAny>) = item.extract()?;
        let label: String = k
            .extract()
            .map_err(|_| table_err("column labels must be strings".into()))?;
        let arr: PyArrayLike1<'_, f64, AllowTypeChange> = v.extract().map_err(|_| {
            table_err(format!(
                "column '{label}' is not a one-dimensional array of numbers"
            ))
        })?;
        cols.push(arr.as_array().to_vec());
        labels.push(label);
    }
    let name: Option<String> = get("name")?.map(|v| v.extract()).transpose()?;
    let version: u32 = get("version")?
        .map(|v| v.extract())
        .transpose()?
        .unwrap_or(1);
    let in_degrees: bool = get("in_degrees")?
        .map(|v| v.extract())
        .transpose()?
        .unwrap_or(false);
    let metadata: Vec<(String, String)> = match get("metadata")? {
        Some(m) => {
            let m = m
                .cast::<PyMapping>()
                .map_err(|_| table_err("'metadata' must be a dict of str to str".into()))?;
            m.items()?
                .iter()
                .map(|i| i.extract::<(String, String)>())
                .collect::<PyResult<_>>()
                .map_err(|_| table_err("'metadata' must be a dict of str to str".into()))?
        }
        None => Vec::new(),
    };
    let description: Vec<String> = get("description")?
        .map(|v| v.extract())
        .transpose()
        .map_err(|_| table_err("'description' must be a list of str".into()))?
        .unwrap_or_default();
    let mut t = StoTable::new(name, in_degrees, labels, cols).map_err(to_py)?;
    t.version = version;
    t.metadata = metadata;
    t.description = description;
    py.detach(|| t.save(&path)).map_err(to_py)
}

/// Registers the functions.
pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(read_sto, m)?)?;
    m.add_function(wrap_pyfunction!(write_sto, m)?)?;
    Ok(())
}
