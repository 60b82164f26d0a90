"""myostim: functional electrical stimulation toolkit.

The seated knee moved by electrically stimulated quadriceps and hamstrings
(Benoussaad et al.; multi-scale Huxley-based muscle), stimulation patterns, and their
simulation. Everything is computed by the Rust core; this package converts.

Recordings (MCAP, written by the CLI's ``--record``) read back as numpy arrays with
``read_recording``; OpenSim ``.sto``/``.mot`` tables with ``read_sto`` and
``write_sto`` (a dict: ``columns`` of numpy arrays and the header); ``myostim.plot``
draws results with matplotlib (optional).

Every value class and every exception pickles exactly (multiprocessing, Dask, Ray),
and long calls release the GIL.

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

import json as _json
from os import PathLike as _PathLike
from typing import Any as _Any, Optional as _Optional, Union as _Union

from myostim import _native
from myostim._native import (
    MAX_CHANNELS,
    PULSE_WIDTH_CEILING_US,
    Limits,
    Device,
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
    coactuate,
    coactuation_frame,
    FileError,
    KneeModel,
    ModelError,
    MyostimError,
    Pattern,
    PatternError,
    SimulationError,
    SynthesisCost,
    synthesize,
    read_synthesis_report,
    normalised_energies,
    __version__,
    thelen2003_simulate,
    ding_force,
    invert_activation,
    fit_activation_scaling,
    simulate_protocol,
    read_sto,
    write_sto,
)
from myostim._record import read_recording, recording_info


def _restore(kind: str, state: _Any) -> _Any:
    """Rebuilds a pickled value (what the classes' ``__reduce__`` names): a model,
    pattern or limits from their exact text form, a cost from its model and options."""
    if kind == "KneeModel":
        return KneeModel.from_toml(state)
    if kind == "Pattern":
        return Pattern.from_json(state)
    if kind == "Limits":
        return Limits.from_toml(state)
    if kind == "SynthesisCost":
        model, keywords = state
        return SynthesisCost(KneeModel.from_toml(model), **keywords)
    raise MyostimError(f"cannot unpickle a myostim value of kind {kind!r}")


def identify(
    step: str,
    data: _Union[str, "_PathLike[str]"],
    model: _Optional[KneeModel] = None,
) -> tuple[KneeModel, dict[str, _Any]]:
    """Identifies the knee model from a protocol folder (paper 1 §2.3.3; see
    docs/identification.md for the folder layout and CSV formats).

    ``step`` is ``"geometry"``, ``"passive"``, ``"force-length"``, ``"recruitment"``,
    ``"mechanical"``, ``"fcm-update"`` or ``"all"``; ``model`` is the starting model
    (default: the built-in one), whose other parameters are kept. Returns the
    identified model and the report: ``report["steps"]`` lists per step its
    ``estimates`` (name, value, std_error), ``residual_rms`` in ``residual_unit``,
    ``nrmsd_percent`` and, for the Fcm update, ``nrmsd_before_percent``. Data that
    cannot determine a parameter raise :class:`IdentificationError`; a malformed CSV
    raises :class:`TableError` naming the line and column.
    """
    fitted, report = _native.identify(step, data, model)
    return fitted, _json.loads(report)


__all__ = [
    "MAX_CHANNELS",
    "PULSE_WIDTH_CEILING_US",
    "Limits",
    "Device",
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
    "SynthesisCost",
    "synthesize",
    "read_synthesis_report",
    "normalised_energies",
    "__version__",
    "thelen2003_simulate",
    "ding_force",
    "invert_activation",
    "fit_activation_scaling",
    "identify",
    "simulate_protocol",
    "read_recording",
    "recording_info",
    "read_sto",
    "write_sto",
]
