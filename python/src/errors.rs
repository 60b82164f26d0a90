//! myostim's exception classes and the mapping of the host's errors onto them. The
//! match is exhaustive on purpose: a new host error must choose its Python class.

use myostim_host::Error;
use pyo3::create_exception;
use pyo3::exceptions::PyException;
use pyo3::prelude::*;

create_exception!(
    myostim._native,
    MyostimError,
    PyException,
    "Base class of myostim's errors."
);
create_exception!(
    myostim._native,
    ModelError,
    MyostimError,
    "An invalid model (file or parameter)."
);
create_exception!(
    myostim._native,
    PatternError,
    MyostimError,
    "An invalid stimulation pattern."
);
create_exception!(
    myostim._native,
    SimulationError,
    MyostimError,
    "A simulation that could not run or diverged."
);
create_exception!(
    myostim._native,
    FileError,
    MyostimError,
    "A file that could not be read or written."
);
create_exception!(
    myostim._native,
    LimitsError,
    MyostimError,
    "An invalid limits file or limit value."
);
create_exception!(
    myostim._native,
    DeviceError,
    PatternError,
    "Device-form bytes that were rejected (version, CRC, content)."
);
create_exception!(
    myostim._native,
    ViolationError,
    PatternError,
    "A pattern that breaks the safety limits; the message lists every violation."
);
create_exception!(
    myostim._native,
    TableError,
    MyostimError,
    "A malformed CSV or OpenSim table (line, column, value)."
);
create_exception!(
    myostim._native,
    MuscleError,
    MyostimError,
    "An invalid muscle-model setting or input."
);
create_exception!(
    myostim._native,
    InversionError,
    MyostimError,
    "An invalid inversion request."
);
create_exception!(
    myostim._native,
    SynthesisError,
    MyostimError,
    "An invalid synthesis request."
);
create_exception!(
    myostim._native,
    IdentificationError,
    MyostimError,
    "Data that cannot determine a model parameter, or invalid data."
);
create_exception!(
    myostim._native,
    CoactuationError,
    MyostimError,
    "An invalid co-actuation request or dataset."
);
create_exception!(
    myostim._native,
    RecordingError,
    MyostimError,
    "A recording (MCAP) that cannot be written or read."
);

/// The Python exception for a host error, carrying its whole message.
pub(crate) fn to_py(e: Error) -> PyErr {
    let msg = e.to_string();
    match e {
        Error::Io { .. } => FileError::new_err(msg),
        Error::ModelSyntax { .. } | Error::ModelValue { .. } => ModelError::new_err(msg),
        Error::PatternSyntax { .. } | Error::PatternValue { .. } | Error::PatternCore { .. } => {
            PatternError::new_err(msg)
        }
        Error::LimitsSyntax { .. } | Error::LimitsValue { .. } => LimitsError::new_err(msg),
        Error::Device { .. } | Error::Link { .. } => DeviceError::new_err(msg),
        Error::Violations { .. } => ViolationError::new_err(msg),
        Error::Settings(_) | Error::Simulation(_) => SimulationError::new_err(msg),
        Error::Table { .. } => TableError::new_err(msg),
        Error::Muscle(_) => MuscleError::new_err(msg),
        Error::Inversion(_) => InversionError::new_err(msg),
        Error::Synthesis(_) => SynthesisError::new_err(msg),
        Error::Identification(_) => IdentificationError::new_err(msg),
        Error::Coactuation(_) => CoactuationError::new_err(msg),
        Error::Recording { .. } => RecordingError::new_err(msg),
    }
}

/// Adds every exception class to the module.
pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("MyostimError", py.get_type::<MyostimError>())?;
    m.add("ModelError", py.get_type::<ModelError>())?;
    m.add("PatternError", py.get_type::<PatternError>())?;
    m.add("SimulationError", py.get_type::<SimulationError>())?;
    m.add("FileError", py.get_type::<FileError>())?;
    m.add("LimitsError", py.get_type::<LimitsError>())?;
    m.add("DeviceError", py.get_type::<DeviceError>())?;
    m.add("ViolationError", py.get_type::<ViolationError>())?;
    m.add("TableError", py.get_type::<TableError>())?;
    m.add("MuscleError", py.get_type::<MuscleError>())?;
    m.add("InversionError", py.get_type::<InversionError>())?;
    m.add("SynthesisError", py.get_type::<SynthesisError>())?;
    m.add("IdentificationError", py.get_type::<IdentificationError>())?;
    m.add("CoactuationError", py.get_type::<CoactuationError>())?;
    m.add("RecordingError", py.get_type::<RecordingError>())?;
    Ok(())
}
