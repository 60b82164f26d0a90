"""Type stubs of myostim's native module."""

from os import PathLike
from typing import Literal, Mapping, Optional, Sequence, Union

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

# --- Muscle models (MODELS.md M2–M4) ---------------------------------------------

def thelen2003_simulate(
    t: _Values,
    activation: _Values,
    mtu_length: _Values,
    *,
    max_isometric_force: float,
    optimal_fiber_length: float,
    tendon_slack_length: float,
    pennation_angle: float = 0.0,
    tendon: Literal["compliant", "rigid"] = "compliant",
    drive: Literal["activation", "excitation"] = "activation",
    mtu_velocity: Optional[_Values] = None,
    max_substep: Optional[float] = None,
    **overrides: float,
) -> dict[str, npt.NDArray[np.float64]]:
    """Thelen 2003 as OpenSim 4.6 computes it: t (s), activation (0–1), musculotendon
    length (m), optional velocity (m/s); forces in N, lengths in m, angles in rad.
    Keys: t_s, activation, mtu_length_m, mtu_velocity_m_s, fiber_length_m,
    fiber_velocity_m_s, pennation_angle_rad, tendon_length_m, tendon_force_N,
    active_fiber_force_N, passive_fiber_force_N, and the aliases fiber_length,
    fiber_velocity, tendon_force, active_fiber_force, passive_fiber_force,
    pennation_angle."""

def ding_force(
    pulse_times_s: _Values,
    t_eval_s: _Values,
    model: Literal["ding2003", "ding2007", "hmed2018"] = "ding2003",
    fatigue: bool = False,
    pulse_widths_s: Optional[_Values] = None,
    intensities_mA: Optional[_Values] = None,
) -> npt.NDArray[np.float64]:
    """The force (N) of a Ding-family model at t_eval_s under pulses at pulse_times_s."""

def invert_activation(
    t_s: _Values,
    activation: _Values,
    *,
    frequency_hz: Optional[float] = None,
    intensity: Optional[float] = None,
    max_frequency_hz: float = 100.0,
    threshold: float = 20.0,
    saturation: float = 60.0,
    fusion_frequency_hz: float = 30.0,
    a2: float = 2.5,
    r_hz: float = 15.0,
    te_s: float = 0.025,
    t_rise_s: float = 0.015,
    t_fall_s: float = 0.050,
    smoothing: int = 0,
) -> dict[str, object]:
    """Activation history → excitation → stimulus (intensity at a fixed frequency, or
    frequency at a fixed intensity); keys t_s, excitation, stimulus, reach (0 reached,
    −1 below zero, +1 above saturation), reachable, reached, below_zero,
    above_saturation, first_unreachable."""

def fit_activation_scaling(a_ref: _Values, a_model: _Values) -> dict[str, float]:
    """Paper 2's eq. 10: C1, C2 minimising Σ (a_ref − (a_model − C1)/C2)²; keys c1, c2,
    residual, rms."""
