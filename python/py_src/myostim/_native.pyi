"""Type stubs of myostim's native module."""

from os import PathLike
from typing import Literal, Mapping, Optional, Sequence, TypedDict, Union

import numpy as np
import numpy.typing as npt

__version__: str
PULSE_WIDTH_CEILING_US: float
"""The code's absolute ceiling of a phase's pulse width (µs)."""
MAX_CHANNELS: int
"""The most output channels a stimulator (and a limits file) has."""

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
    def encode(self, limits: Optional["Limits"] = None) -> bytes:
        """The device form (version byte, postcard, CRC-32), with ``limits`` embedded
        when given; the pattern must then meet them (else ``ViolationError``)."""
    @staticmethod
    def decode(data: bytes) -> "Pattern":
        """A pattern from its device form; malformed bytes (version, CRC, length,
        content) raise ``DeviceError``. Channels are named ``channel0``, … and the
        values are the ``f32`` the device holds. Embedded limits:
        ``Limits.from_device(data)``."""
    def __eq__(self, other: object) -> bool: ...

class Limits:
    """Stimulation limits: device-wide values and one table per output channel. Units
    are in the names (mA, µs, Hz, µC, ms, s, cm²). Configuration can only lower the
    code's ceilings (420 µs per phase, 130 mA)."""

    def __init__(self) -> None:
        """The built-in defaults (as ``Limits.default()``)."""
    @staticmethod
    def default() -> "Limits":
        """Eight surface channels (100 mA, 420 µs, 1–100 Hz, 42 µC per phase, …), a 1 s
        watchdog, 100 µs between pulses of different channels."""
    @staticmethod
    def preset(kind: Literal["surface", "implanted"]) -> "Limits":
        """The defaults with every channel set to the preset (``LimitsError`` for an
        unknown one)."""
    @staticmethod
    def presets() -> list[str]: ...
    @staticmethod
    def from_toml(text: str) -> "Limits":
        """Limits from TOML text; an unknown key or a value out of range raises
        ``LimitsError`` naming the table, key, value and range."""
    @staticmethod
    def load(path: Union[str, PathLike[str]]) -> "Limits": ...
    @staticmethod
    def from_device(data: bytes) -> Optional["Limits"]:
        """The limits embedded in device-form bytes, or None (``DeviceError`` for
        malformed bytes)."""
    def tighten(self, other: "Limits") -> "Limits":
        """The stricter of each value of ``self`` and ``other``."""
    def to_toml(self) -> str:
        """The limits as TOML (every key); ``from_toml`` reads it back exactly."""
    def save(self, path: Union[str, PathLike[str]]) -> None: ...
    @property
    def channel_count(self) -> int:
        """Output channels in use (0 to ``channel_count - 1``)."""
    @property
    def watchdog_timeout_ms(self) -> float:
        """Outputs stop when the supervisor is not fed for this long (ms)."""
    @property
    def min_channel_gap_us(self) -> float:
        """Smallest gap between pulses of different channels (µs)."""
    @property
    def max_schedule_delay_us(self) -> float:
        """Longest delay the scheduler may add to keep channels apart (µs)."""
    @property
    def max_amplitude_mA(self) -> list[float]:
        """Per channel in use: largest amplitude (mA)."""
    @property
    def max_phase_width_us(self) -> list[float]:
        """Per channel in use: largest phase width (µs)."""
    @property
    def min_frequency_Hz(self) -> list[float]:
        """Per channel in use: lowest frequency of an active sample (Hz)."""
    @property
    def max_frequency_Hz(self) -> list[float]:
        """Per channel in use: highest frequency (Hz)."""
    @property
    def max_charge_per_phase_uC(self) -> list[float]:
        """Per channel in use: largest charge per phase (µC)."""
    def channel(self, index: int) -> dict[str, float]:
        """One channel's limits keyed by the file's keys (``max_amplitude_mA``,
        ``max_phase_width_us``, ``max_train_s``, ``electrode_area_cm2``, …)."""
    def device_values(self) -> dict[str, float]:
        """``channel_count``, ``watchdog_timeout_ms``, ``min_channel_gap_us``,
        ``max_schedule_delay_us``."""
    def __eq__(self, other: object) -> bool: ...

class Violation(TypedDict):
    """One way a pattern breaks the limits."""

    channel: int
    """Channel index (pattern order)."""
    muscle: Optional[str]
    sample: Optional[int]
    """Sample index, or None for a channel-wide finding."""
    quantity: str
    """``amplitude``, ``pulse_width``, ``frequency_high``, ``frequency_low``, ``charge``,
    ``interphase_gap``, ``burst_spacing``, ``burst_too_long``, ``channel_not_in_use``,
    ``structure``."""
    value: float
    """The value found (in ``unit``)."""
    limit: float
    """The limit it breaks (in ``unit``)."""
    unit: str
    """``mA``, ``us``, ``Hz``, ``nC`` or ``""``."""
    message: str

def validate(pattern: Pattern, limits: Optional[Limits] = None) -> list[Violation]:
    """Every violation of ``limits`` (default: ``Limits.default()``) by ``pattern``;
    empty when it may be played."""

class ChannelCount(TypedDict):
    channel: Optional[int]
    """Channel index, or None for device-wide events."""
    reason: str
    count: int

class Supervised(TypedDict):
    pulses: dict[str, npt.NDArray[Union[np.int64, np.float64]]]
    """``t_us``, ``channel``, ``phase_width_us``, ``interphase_gap_us`` (int64) and
    ``amplitude_mA``, ``charge_nC`` (float64, charge of one phase): the CSV columns of
    ``myostim pattern supervise``, one entry per emitted pulse in time order."""
    events: dict[str, npt.NDArray[np.generic]]
    """``t_us``, ``channel`` (int64; -1 for device-wide events), ``reason`` (str, the CSV's
    ``event``), ``requested``, ``applied``, ``limit`` (float64, in ``unit``), ``unit``
    (str): every clamp, refusal and trip in order."""
    counts: dict[str, int]
    """Events by reason (over every channel and the device), non-zero ones only."""
    counts_by_channel: list[ChannelCount]

def supervise(pattern: Pattern, limits: Optional[Limits] = None, *, tick_us: int = 1000) -> Supervised:
    """Runs the core's scheduler and safety supervisor over ``pattern`` within ``limits``
    (default ``Limits.default()``), with a clock ticking every ``tick_us`` µs that feeds
    the watchdog. A pattern that breaks the limits raises ``ViolationError`` listing every
    violation."""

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
