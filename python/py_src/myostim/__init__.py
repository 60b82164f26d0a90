"""myostim: functional electrical stimulation toolkit.

The seated knee moved by electrically stimulated quadriceps and hamstrings
(Benoussaad et al.; multi-scale Huxley-based muscle), stimulation patterns, and their
simulation. Everything is computed by the Rust core; this package converts.

Units: time in s, angles in degrees in results (rad in model files), forces in N,
torques in N·m, pulse width in µs, amplitude in mA, frequency in Hz; supervised pulses
and events in µs, mA and nC (the unit is in every column name).

Stimulation safety: ``Limits`` (defaults, presets, TOML files), ``validate`` (every
violation of a pattern), ``supervise`` (the core's scheduler and safety supervisor run
over a pattern: every emitted pulse and every event), ``Pattern.encode``/``decode``
(the device form).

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
    MAX_CHANNELS,
    PULSE_WIDTH_CEILING_US,
    Limits,
    supervise,
    validate,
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
    FileError,
    KneeModel,
    ModelError,
    MyostimError,
    Pattern,
    PatternError,
    SimulationError,
    __version__,
    thelen2003_simulate,
    ding_force,
    invert_activation,
    fit_activation_scaling,
)

__all__ = [
    "MAX_CHANNELS",
    "PULSE_WIDTH_CEILING_US",
    "Limits",
    "supervise",
    "validate",
    "LimitsError",
    "DeviceError",
    "ViolationError",
    "TableError",
    "MuscleError",
    "InversionError",
    "SynthesisError",
    "IdentificationError",
    "CoactuationError",
    "RecordingError",
    "FileError",
    "KneeModel",
    "ModelError",
    "MyostimError",
    "Pattern",
    "PatternError",
    "SimulationError",
    "__version__",
    "thelen2003_simulate",
    "ding_force",
    "invert_activation",
    "fit_activation_scaling",
]
