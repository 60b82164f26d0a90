//! 1-D arrays of real numbers as arguments. numpy's forced cast (what
//! `PyArrayLike1<f64, AllowTypeChange>` does) turns `b"\x00\xff"` into numbers and a
//! complex array into its real part, silently; here both are a `TypeError` that pyo3
//! prefixes with the argument's name (`argument 't_s': …`). Conversion only.

use std::ops::Deref;

use numpy::{AllowTypeChange, PyArrayLike1};
use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;
use pyo3::types::{PyByteArray, PyBytes, PyMemoryView, PyString};

/// A 1-D array of real numbers (ints, unsigned ints, floats), as f64.
pub(crate) struct Reals<'py>(PyArrayLike1<'py, f64, AllowTypeChange>);

impl<'py> Deref for Reals<'py> {
    type Target = PyArrayLike1<'py, f64, AllowTypeChange>;

    fn deref(&self) -> &Self::Target {
        &self.0
    }
}

impl<'a, 'py> FromPyObject<'a, 'py> for Reals<'py> {
    type Error = PyErr;

    fn extract(ob: Borrowed<'a, 'py, PyAny>) -> PyResult<Self> {
        let type_name = || {
            ob.get_type()
                .name()
                .map_or_else(|_| "?".to_string(), |n| n.to_string())
        };
        if ob.is_instance_of::<PyBytes>()
            || ob.is_instance_of::<PyByteArray>()
            || ob.is_instance_of::<PyMemoryView>()
            || ob.is_instance_of::<PyString>()
        {
            return Err(PyTypeError::new_err(format!(
                "expected a 1-D array of real numbers, not {}",
                type_name()
            )));
        }
        // What numpy makes of it must be of a real kind: not complex, bytes, text,
        // objects, dates or booleans.
        let py = ob.py();
        let array = py.import("numpy")?.call_method1("asarray", (ob,))?;
        let dtype = array.getattr("dtype")?;
        let kind: String = dtype.getattr("kind")?.extract()?;
        if !matches!(kind.as_str(), "i" | "u" | "f") {
            return Err(PyTypeError::new_err(format!(
                "expected a 1-D array of real numbers, not an array of {} ({})",
                dtype.str()?,
                type_name()
            )));
        }
        Ok(Reals(array.extract()?))
    }
}
