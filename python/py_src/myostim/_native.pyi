"""Type stubs of myostim's native module."""

from os import PathLike
from typing import Any, Literal, Mapping, Optional, Sequence, Union

import numpy as np
import numpy.typing as npt

__version__: str
PULSE_WIDTH_CEILING_US: float
"""The code's absolute ceiling of a phase's pulse width (µs)."""

class MyostimError(Exception):
    """Base class of myostim's errors."""

class ModelError(MyostimError):
    """An invalid model (file or parameter)."""

class PatternError(MyostimError):
    """An invalid stimulation pattern."""

class SimulationError(MyostimError):
    """A simulation that could not run or diverged."""

class FileError(MyostimError):
    """A file that could not be read or written."""

class LimitsError(MyostimError):
    """An invalid limits file or limit value."""

class DeviceError(PatternError):
    """Device-form bytes that were rejected (version, CRC, content)."""

class ViolationError(PatternError):
    """A pattern that breaks the safety limits; the message lists every violation."""

class TableError(MyostimError):
    """A malformed CSV or OpenSim table (line, column, value)."""

class MuscleError(MyostimError):
    """An invalid muscle-model setting or input."""

class InversionError(MyostimError):
    """An invalid inversion request."""

class SynthesisError(MyostimError):
    """An invalid synthesis request."""

class IdentificationError(MyostimError):
    """Data that cannot determine a model parameter, or invalid data."""

class CoactuationError(MyostimError):
    """An invalid co-actuation request or dataset."""

class RecordingError(MyostimError):
    """A recording (MCAP) that cannot be written or read."""

_Values = Union[float, Sequence[float], npt.NDArray[np.floating]]

class Pattern:
    """Per muscle, piecewise-constant samples of pulse width (µs), amplitude (mA) and
    frequency (Hz) starting at ``t_s`` (s), until ``duration_s``."""

    def __init__(self, duration_s: float, channels: Mapping[str, Mapping[str, _Values]]) -> None: ...
    @staticmethod
    def from_json(text: str) -> "Pattern": ...
    @staticmethod
    def load(path: Union[str, PathLike[str]]) -> "Pattern": ...
    def to_json(self) -> str: ...
    def save(self, path: Union[str, PathLike[str]]) -> None: ...
    @property
    def duration_s(self) -> float: ...
    @property
    def muscles(self) -> list[str]: ...
    def channel(self, muscle: str) -> dict[str, npt.NDArray[np.float64]]: ...
    def __eq__(self, other: object) -> bool: ...

class KneeModel:
    """The seated knee model: quadriceps, hamstrings and shank (MODELS.md M1)."""

    @staticmethod
    def default() -> "KneeModel": ...
    @staticmethod
    def from_toml(text: str) -> "KneeModel": ...
    @staticmethod
    def load(path: Union[str, PathLike[str]]) -> "KneeModel": ...
    def to_toml(self) -> str: ...
    @staticmethod
    def param_names() -> list[str]: ...
    def get(self, name: str) -> float: ...
    def with_param(self, name: str, value: float) -> "KneeModel": ...
    def simulate(
        self,
        pattern: Pattern,
        duration_s: float,
        *,
        step_us: int = 1000,
        output_every: int = 1,
        initial_angle_deg: Optional[float] = None,
        precision: Literal["f64", "f32"] = "f64",
    ) -> dict[str, npt.NDArray[np.float64]]:
        """Columns keyed by unit-carrying names: ``t_s``, ``knee_flexion_deg``,
        ``knee_velocity_deg_s``, and per muscle ``<m>_force_N``, ``<m>_recruitment``,
        ``<m>_torque_N_m``, ``<m>_pi_c``, ``<m>_stiffness_N_per_m``, ``<m>_ce_strain``."""
    def __eq__(self, other: object) -> bool: ...

def coactuate(
    data: Union[str, PathLike[str]],
    *,
    cost: Literal["cf1", "cf2", "cf3", "cf4"] = "cf1",
    delta: float = 0.5,
    orthosis_max_nm: Sequence[float] = (80.0, 80.0, 80.0),
    muscles: Optional[Union[str, PathLike[str]]] = None,
    kinematics: Optional[Union[str, PathLike[str]]] = None,
    assist: bool = True,
    force_model: Literal["scaled", "strict"] = "scaled",
    fatigue: Optional[Literal["exponential", "riener"]] = None,
    duration_s: float = 180.0,
    frequency_hz: Optional[float] = None,
    intensity: Optional[float] = None,
    max_frequency_hz: float = 100.0,
    threshold: float = 20.0,
    saturation: float = 60.0,
) -> dict[str, Any]:
    """Hybrid-orthosis co-actuation (paper 3) over the dataset directory ``data``
    (CSV layout of ``data/gait2392_walk``), as ``myostim coactuate``.

    Keys: ``muscles``, ``joints`` (names); ``t_s`` (s), ``status`` (0 solved,
    1 almost solved, 2 infeasible, 3 failed) per frame; arrays of shape
    (frames, muscles): ``activation`` (dimensionless), ``force_N``, ``fes`` (mA at a
    fixed frequency, default 30 Hz, or Hz at a fixed ``intensity``; unit in
    ``fes_unit``), ``fes_reach``, ``excitation``; of shape (frames, joints):
    ``orthosis_Nm``, ``muscle_torque_Nm``. Unsolved frames hold NaN. One cycle adds
    ``pct``, ``max_force_N``, ``moment_Nm``, ``max_effort``, ``infeasible_frames``;
    a fatigue run adds ``psi``, ``frames_per_cycle``, ``cycles``, ``cycle_start_s``,
    ``cycle_mean_activation`` and ``cycle_orthosis_share`` (cycles, joints).
    Raises CoactuationError / TableError naming the problem."""

def coactuation_frame(
    data: Union[str, PathLike[str]],
    frame: int,
    *,
    cost: Literal["cf1", "cf2", "cf3", "cf4"] = "cf1",
    delta: float = 0.5,
    orthosis_max_nm: Sequence[float] = (80.0, 80.0, 80.0),
    muscles: Optional[Union[str, PathLike[str]]] = None,
    kinematics: Optional[Union[str, PathLike[str]]] = None,
    assist: bool = True,
    force_model: Literal["scaled", "strict"] = "scaled",
) -> dict[str, npt.NDArray[np.float64]]:
    """One frame's problem: minimise ``sum(activation_weight * a**2) +
    sum(torque_weight * To**2)`` (cf1-cf3; for cf4 ``max(activation_weight * a,
    torque_weight * |To|)``) subject to ``moment_arm_m.T @ (a * force_per_activation_N
    + passive_N) + To = moment_Nm``, ``0 <= a <= 1``, ``orthosis_lower_Nm <= To <=
    orthosis_upper_Nm``. ``moment_arm_m`` has shape (muscles, joints)."""
