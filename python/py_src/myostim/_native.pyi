"""Type stubs of myostim's native module."""

from os import PathLike
from typing import Any, Literal, Mapping, Optional, Sequence, TypedDict, Union, final, type_check_only

import numpy as np
import numpy.typing as npt

__version__: str
__all__ = [
    "CoactuationError",
    "Device",
    "DeviceError",
    "FileError",
    "IdentificationError",
    "InversionError",
    "KneeModel",
    "Limits",
    "LimitsError",
    "MAX_CHANNELS",
    "ModelError",
    "MuscleError",
    "MyostimError",
    "PULSE_WIDTH_CEILING_US",
    "Pattern",
    "PatternError",
    "RecordingError",
    "SimulationError",
    "SynthesisCost",
    "SynthesisError",
    "TableError",
    "ViolationError",
    "__version__",
    "_read_recording",
    "coactuate",
    "coactuation_frame",
    "ding_force",
    "fit_activation_scaling",
    "identify",
    "invert_activation",
    "normalised_energies",
    "parse_synthesis_report",
    "read_sto",
    "read_synthesis_report",
    "simulate_protocol",
    "supervise",
    "synthesize",
    "thelen2003_simulate",
    "validate",
    "write_sto",
]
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

@final
class Pattern:
    """Per muscle, piecewise-constant samples of pulse width (µs), amplitude (mA) and
    frequency (Hz) starting at ``t_s`` (s), until ``duration_s``."""

    def __new__(cls, duration_s: float, channels: Mapping[str, Mapping[str, _Values]]) -> "Pattern": ...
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
    def __eq__(self, other: object, /) -> bool: ...
    def __reduce__(self) -> tuple[Any, tuple[str, Any]]:
        """Pickling (``myostim._restore``), exact."""

@final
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
    def __eq__(self, other: object, /) -> bool: ...
    def __reduce__(self) -> tuple[Any, tuple[str, Any]]:
        """Pickling (``myostim._restore``), exact."""

@type_check_only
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

@type_check_only
class ChannelCount(TypedDict):
    channel: Optional[int]
    """Channel index, or None for device-wide events."""
    reason: str
    count: int

@type_check_only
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

@type_check_only
class Telemetry(TypedDict):
    pulses: dict[str, npt.NDArray[Union[np.int64, np.float64]]]
    """As ``Supervised["pulses"]``: every pulse the device delivered since ``start()``."""
    events: dict[str, npt.NDArray[np.generic]]
    """As ``Supervised["events"]``."""
    ended: Optional[tuple[str, int]]
    """``None`` while the run goes on, else the reason ("Finished", "Stopped",
    "EmergencyStop", "Watchdog") and its time on the run's clock (µs)."""
    lost: int
    """Telemetry records lost on the way."""

@final
class Device:
    """The stimulator over its serial link, as a context manager (leaving the block
    while a pattern plays sends an emergency stop). ``auto_heartbeat`` feeds the
    device's watchdog every 100 ms from a thread while a pattern plays."""

    def __new__(cls, port: str, *, auto_heartbeat: bool = True) -> "Device": ...
    @staticmethod
    def sim(limits: Optional[Limits] = None, *, auto_heartbeat: bool = True) -> "Device":
        """A simulated device (the firmware's link code on a pseudo-terminal)."""
    @property
    def port(self) -> str: ...
    def info(self) -> dict[str, Any]:
        """``protocol``, ``firmware``, ``channels``, ``max_samples``, ``max_chunk``,
        ``max_upload`` (bytes), ``tick_us``."""
    def upload(self, pattern: Union[Pattern, bytes], limits: Optional[Limits] = None) -> dict[str, int]:
        """Uploads and commits; ``DeviceError`` names the device's reason for a refusal."""
    def start(self) -> None: ...
    def stop(self) -> None: ...
    def estop(self) -> float:
        """The emergency stop; returns the time to its acknowledgement (s)."""
    def rearm(self) -> None: ...
    def heartbeat(self) -> None: ...
    def telemetry(self, timeout_s: float = 0.0) -> Telemetry:
        """What was delivered since ``start()``, waiting at most ``timeout_s`` for the end."""
    def close(self) -> None: ...
    def __enter__(self) -> "Device": ...
    def __exit__(self, *args: Any) -> bool: ...

@final
class KneeModel:
    """The seated knee model: quadriceps, hamstrings and shank (docs/models.md M1)."""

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
    def __eq__(self, other: object, /) -> bool: ...
    def __reduce__(self) -> tuple[Any, tuple[str, Any]]:
        """Pickling (``myostim._restore``), exact."""

# --- Muscle models (docs/models.md M2–M4) ---------------------------------------------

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
def identify(
    step: str,
    data: Union[str, PathLike[str]],
    model: Optional[KneeModel] = None,
) -> tuple[KneeModel, str]:
    """Runs an identification step on a protocol folder; returns the identified model
    and the report as JSON text (``myostim.identify`` parses it)."""

def simulate_protocol(
    model: KneeModel,
    out: Union[str, PathLike[str]],
    *,
    noise: Union[None, Literal["none", "realistic"], Mapping[str, float]] = None,
    seed: int = 1,
    later_fcm_factor: float = 0.75,
) -> None:
    """Writes every trial of the identification protocol into the folder ``out``,
    simulated from ``model``; ``noise`` levels (standard deviations) are ``angle_deg``,
    ``torque_N_m``, ``plateau_torque_N_m``, ``length_m``; the repeat trial uses
    ``later_fcm_factor`` × Fcm."""
def _read_recording(
    path: Union[str, PathLike[str]],
) -> tuple[dict[str, dict[str, Union[npt.NDArray[np.float64], npt.NDArray[np.uint64], list[str]]]], str]:
    """Per topic its fields (see ``myostim.read_recording``), and the summary as JSON."""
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
    """Synthesises a stimulation pattern (paper 1's strategies; docs/models.md M5).

    Returns a dict: ``pattern`` (Pattern), ``trajectory`` (columns as
    ``KneeModel.simulate``), ``reference_deg`` (array or None), ``criteria`` (E_art_W,
    E_mus, mean_R_co, max_R_co, R_co array, NRMSD_percent, rms_error_deg,
    final_angle_deg, final_velocity_deg_s, min_angle_deg, max_angle_deg,
    max_speed_deg_s), ``status`` ("converged",
    "infeasible", "stalled", "max_iterations", "subproblem_failed"), ``iterations``,
    ``cost``, ``violation`` (in tolerances), ``end_conditions_met`` (strategy 3),
    ``pulse_width_us`` (per muscle), ``supervisor`` (pulses, refused, clamped) and
    ``polish`` (None, or the zero-width polish: first_cost, first_violation,
    polished_cost, polished_violation, polished_samples_off, kept "first" or
    "polished"; widths not off are at least 1 µs). Weights: (w_err, w_q, w_h), the
    error term in deg²·s. Raises SynthesisError for
    invalid requests; failure to converge is a status."""

def read_synthesis_report(path: Union[str, PathLike[str]]) -> dict[str, Any]:
    """A synthesis report (``myostim synthesize --report``) as myostim-host reads it:
    ``strategy``, ``status``, ``criteria`` (E_art_W in W, E_mus, mean_R_co, max_R_co,
    NRMSD_percent in % or None, rms_error_deg or None, final_angle_deg,
    final_velocity_deg_s, min_angle_deg, max_angle_deg, max_speed_deg_s) and
    ``series`` (name → array: t_s in s, knee_flexion_deg, reference_knee_flexion_deg
    or None, R_co, quadriceps_torque_N_m, hamstrings_torque_N_m,
    <muscle>_pulse_width_us). Raises TableError naming the file and the problem."""

def parse_synthesis_report(text: str) -> dict[str, Any]:
    """As ``read_synthesis_report``, from the report's JSON text."""

def normalised_energies(energies: Sequence[tuple[float, float]]) -> list[tuple[float, float]]:
    """Each (E_art, E_mus) divided by the largest of its kind over ``energies`` (0 where
    that largest is 0), as ``myostim plot`` and ``synthesis-table`` normalise them
    (paper 1 Fig. 5b)."""

@final
class SynthesisCost:
    """The cost a synthesis minimises (deg²·s + s), evaluated by the same Rust
    simulation without derivatives (for baselines such as scipy's L-BFGS-B)."""

    def __new__(
        cls,
        model: KneeModel,
        *,
        strategy: _Strategy = "tracking",
        weights: Optional[_Weights] = None,
        n_samples: int = 20,
        duration_s: float = 5.0,
        target_deg: float = 45.0,
    ) -> "SynthesisCost": ...
    @property
    def n_variables(self) -> int: ...
    @property
    def pw_max_us(self) -> npt.NDArray[np.float64]: ...
    @property
    def initial_us(self) -> npt.NDArray[np.float64]: ...
    @property
    def lower_us(self) -> float: ...
    def __call__(self, pw_us: _Values) -> float: ...
    def __eq__(self, other: object, /) -> bool: ...
    def __reduce__(self) -> tuple[Any, tuple[str, Any]]:
        """Pickling (``myostim._restore``): the model and the options."""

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
    ``orthosis_Nm``, ``muscle_torque_Nm``, ``moment_Nm`` (N·m; a fatigue run: each
    frame's cycle frame). Unsolved frames hold NaN. One cycle adds ``pct``,
    ``max_force_N``, ``max_effort``, ``infeasible_frames``; a fatigue run adds
    ``psi``, ``frames_per_cycle``, ``cycles``, ``cycle_start_s``,
    ``cycle_mean_activation`` and ``cycle_orthosis_share`` (cycles, joints).
    Raises CoactuationError / TableError naming the problem, InversionError for FES
    settings the inversion refuses (both ``frequency_hz`` and ``intensity``, a
    recruitment with ``threshold >= saturation``)."""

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

# --- OpenSim tables ----------------------------------------------------------------

@type_check_only
class StoDict(TypedDict, total=False):
    columns: dict[str, npt.NDArray[np.float64]]
    """Label → column, in file order, ``time`` (s) first."""
    name: Optional[str]
    version: int
    in_degrees: bool
    metadata: dict[str, str]
    """Other ``key=value`` header pairs, in file order."""
    description: list[str]

def read_sto(path: Union[str, PathLike[str]]) -> StoDict:
    """Reads an OpenSim ``.sto``/``.mot`` file: columns as numpy arrays and the header
    (name, version, inDegrees, other pairs, description lines). A malformed file raises
    ``TableError`` naming the line."""

def write_sto(path: Union[str, PathLike[str]], table: Mapping[str, Any]) -> None:
    """Writes a dict of ``read_sto``'s form (only ``columns`` required) as an OpenSim
    file, atomically; an invalid table (time not first or not increasing, columns of
    different lengths) raises ``TableError``."""
