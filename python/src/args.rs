//! Python ints to the host's unsigned integers (counts, steps in µs, seeds, indices),
//! naming the argument when the value is wrong. pyo3's own conversion of a `usize`,
//! `u64` or `u32` parameter raises a bare `OverflowError: can't convert negative int to
//! unsigned` or `TypeError: 'float' object cannot be interpreted as an integer`, which
//! names neither the argument nor the value. Conversion only: the ranges the host
//! checks (`n_samples` in [1, 500], a step of at most 20 ms, …) stay the host's.

use pyo3::exceptions::{PyOverflowError, PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyInt};

/// An unsigned integer type a Python argument converts to.
pub(crate) trait Unsigned: TryFrom<u64> + Copy {
    /// The type's largest value.
    const MAX: u64;
}

impl Unsigned for u8 {
    const MAX: u64 = u8::MAX as u64;
}

impl Unsigned for u32 {
    const MAX: u64 = u32::MAX as u64;
}

impl Unsigned for u64 {
    const MAX: u64 = u64::MAX;
}

impl Unsigned for usize {
    // usize is at most 64 bits on every target Python runs on.
    const MAX: u64 = usize::MAX as u64;
}

/// `value`, the Python argument `name`, as a `T`:
/// - an int, or an object with `__index__` (numpy's integers), from 0 to `T::MAX`
///   converts;
/// - anything else is `TypeError("{name} must be an int, not float")`. That includes
///   `bool`, although Python counts it an int: `True` where a count, a step or a seed
///   belongs is a mistake, not the number 1;
/// - a negative int is `out_of_range("{name} = -1: must be ≥ 0")`, one above `T::MAX`
///   `out_of_range("{name} = 18446744073709551616: must be ≤ 18446744073709551615")`.
///
/// `out_of_range` makes the exception: the area's own class where the host already
/// reports that argument's range errors in it (`SynthesisError`, `SimulationError`, …,
/// through `to_py`), else [`value_error`].
pub(crate) fn unsigned<T: Unsigned>(
    value: &Bound<'_, PyAny>,
    name: &str,
    out_of_range: impl FnOnce(String) -> PyErr,
) -> PyResult<T> {
    let py = value.py();
    if value.is_instance_of::<PyBool>() {
        return Err(not_an_int(value, name));
    }
    match value.extract::<u64>() {
        Ok(v) => T::try_from(v).map_err(|_| out_of_range(too_large::<T>(name, &v.to_string()))),
        Err(e) if e.is_instance_of::<PyOverflowError>(py) => {
            // An int beyond u64 either way; `operator.index` gives it as a Python int
            // (also for numpy's integers) to compare and to print.
            let int = py
                .import("operator")?
                .getattr("index")?
                .call1((value,))?
                .cast_into::<PyInt>()?;
            // Python refuses to print an int of more than 4300 digits by default.
            let shown = int.str().map_or_else(
                |_| "(an int too long to print)".to_owned(),
                |s| s.to_string(),
            );
            Err(out_of_range(if int.lt(0)? {
                format!("{name} = {shown}: must be ≥ 0")
            } else {
                too_large::<T>(name, &shown)
            }))
        }
        Err(e) if e.is_instance_of::<PyTypeError>(py) => Err(not_an_int(value, name)),
        Err(e) => Err(e),
    }
}

/// [`unsigned`] for an optional argument: `default` when it is not given (the Python
/// signature then shows `default` through a `text_signature`).
pub(crate) fn unsigned_or<T: Unsigned>(
    value: Option<&Bound<'_, PyAny>>,
    name: &str,
    default: T,
    out_of_range: impl FnOnce(String) -> PyErr,
) -> PyResult<T> {
    value.map_or(Ok(default), |v| unsigned(v, name, out_of_range))
}

/// A `ValueError` with `message`: the range error of an argument whose area has no
/// exception class for it.
pub(crate) fn value_error(message: String) -> PyErr {
    PyValueError::new_err(message)
}

fn too_large<T: Unsigned>(name: &str, shown: &str) -> String {
    format!("{name} = {shown}: must be ≤ {}", T::MAX)
}

fn not_an_int(value: &Bound<'_, PyAny>, name: &str) -> PyErr {
    match value.get_type().name() {
        Ok(t) => PyTypeError::new_err(format!("{name} must be an int, not {t}")),
        Err(e) => e,
    }
}
