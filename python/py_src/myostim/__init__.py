"""myostim: functional electrical stimulation toolkit.

The seated knee moved by electrically stimulated quadriceps and hamstrings
(Benoussaad et al.; multi-scale Huxley-based muscle), stimulation patterns, and their
simulation. Everything is computed by the Rust core; this package converts.

Units: time in s, angles in degrees in results (rad in model files), forces in N,
torques in N·m, pulse width in µs, amplitude in mA, frequency in Hz.

>>> import myostim
>>> model = myostim.KneeModel.default()
>>> pattern = myostim.Pattern(5.0, {"quadriceps": {
...     "t_s": [0.0, 3.0], "pulse_width_us": [420.0, 0.0],
...     "amplitude_mA": 40.0, "frequency_Hz": 20.0}})
>>> result = model.simulate(pattern, 5.0)
>>> bool(25.0 < result["knee_flexion_deg"].min() < 45.0)
True
"""

from myostim._native import (
    PULSE_WIDTH_CEILING_US,
    LimitsError,
    DeviceError,
    ViolationError,
    TableError,
    MuscleError,
    InversionError,
    SynthesisError,
    IdentificationError,
    CoactuationError,
    RecordingError,
    coactuate,
    coactuation_frame,
    FileError,
    KneeModel,
    ModelError,
    MyostimError,
    Pattern,
    PatternError,
    SimulationError,
    __version__,
)

__all__ = [
    "PULSE_WIDTH_CEILING_US",
    "LimitsError",
    "DeviceError",
    "ViolationError",
    "TableError",
    "MuscleError",
    "InversionError",
    "SynthesisError",
    "IdentificationError",
    "CoactuationError",
    "coactuate",
    "coactuation_frame",
    "RecordingError",
    "FileError",
    "KneeModel",
    "ModelError",
    "MyostimError",
    "Pattern",
    "PatternError",
    "SimulationError",
    "__version__",
]
