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

_Weights = Union[Literal["weighting1", "weighting2"], Sequence[float]]
_Strategy = Literal["tracking", "optimal-trajectory", "point-to-point", "quad-tracking"]

def synthesize(
    model: KneeModel,
    *,
    strategy: _Strategy = "tracking",
    weights: Optional[_Weights] = None,
    n_samples: int = 20,
    duration_s: float = 5.0,
    target_deg: float = 45.0,
    max_iterations: int = 60,
) -> dict[str, Any]:
    """Synthesises a stimulation pattern (paper 1's strategies; MODELS.md M5).

    Returns a dict: ``pattern`` (Pattern), ``trajectory`` (columns as
    ``KneeModel.simulate``), ``reference_deg`` (array or None), ``criteria`` (E_art_W,
    E_mus, mean_R_co, max_R_co, R_co array, NRMSD_percent, rms_error_deg,
    final_angle_deg, final_velocity_deg_s, max_speed_deg_s), ``status`` ("converged",
    "infeasible", "stalled", "max_iterations", "subproblem_failed"), ``iterations``,
    ``cost``, ``violation`` (in tolerances), ``end_conditions_met`` (strategy 3),
    ``pulse_width_us`` (per muscle) and ``supervisor`` (pulses, refused, clamped).
    Weights: (w_err, w_q, w_h), the error term in deg²·s. Raises SynthesisError for
    invalid requests; failure to converge is a status."""

class SynthesisCost:
    """The cost a synthesis minimises (deg²·s + s), evaluated by the same Rust
    simulation without derivatives (for baselines such as scipy's L-BFGS-B)."""

    def __init__(
        self,
        model: KneeModel,
        *,
        strategy: _Strategy = "tracking",
        weights: Optional[_Weights] = None,
        n_samples: int = 20,
        duration_s: float = 5.0,
        target_deg: float = 45.0,
    ) -> None: ...
    @property
    def n_variables(self) -> int: ...
    @property
    def pw_max_us(self) -> npt.NDArray[np.float64]: ...
    @property
    def initial_us(self) -> npt.NDArray[np.float64]: ...
    @property
    def lower_us(self) -> float: ...
    def __call__(self, pw_us: _Values) -> float: ...
