"""Unsigned integer arguments (counts, steps in µs, seeds, indices): a wrong value is an
error that names the argument and the value, never pyo3's bare ``OverflowError`` or
``TypeError``. Non-ints (float, str, bool) are ``TypeError``; negative ints and ints
beyond the Rust type (2⁶⁴ − 1 for u64/usize, 2³² − 1 for u32, 255 for u8) are the
function's own range error class (``SynthesisError``, ``SimulationError``, ...) where its
area has one, else ``ValueError``. Normal values, numpy ints included, still work, and
the defaults shown by ``inspect.signature`` are the ones used."""

from __future__ import annotations

import inspect
import json
import re
from pathlib import Path
from typing import Any, Callable, NamedTuple

import numpy as np
import pytest

import myostim

REPO = Path(__file__).resolve().parents[2]
DATA = REPO / "data" / "gait2392_walk"
GOLDEN_RAMP = REPO / "tests" / "golden" / "supervise" / "quadriceps_ramp_20hz.json"

U64_MAX = 2**64 - 1
U32_MAX = 2**32 - 1

MODEL = myostim.KneeModel.default()
SAMPLE = {"t_s": [0.0], "pulse_width_us": [200.0], "amplitude_mA": 40.0, "frequency_Hz": 20.0}
PATTERN = myostim.Pattern(1.0, {"quadriceps": SAMPLE})


class Case(NamedTuple):
    name: str
    call: Callable[[Path, Any], Any]  # (tmp_path, value of the argument)
    range_error: type[Exception]  # raised for a negative int or one beyond the type
    good: int  # a valid value
    largest: int  # the largest value the Rust type holds


def _synthesize(**kw: Any) -> Any:
    return myostim.synthesize(MODEL, strategy="quad-tracking", **kw)


def _invert(smoothing: Any) -> Any:
    t, a = [0.0, 0.1, 0.2], [0.1, 0.2, 0.3]
    return myostim.invert_activation(t, a, frequency_hz=30.0, smoothing=smoothing)


SYNTHESIS, SIMULATION = myostim.SynthesisError, myostim.SimulationError
CASES = [
    Case("n_samples", lambda _, v: _synthesize(n_samples=v, max_iterations=1), SYNTHESIS, 2, U64_MAX),
    Case("max_iterations", lambda _, v: _synthesize(n_samples=2, max_iterations=v), SYNTHESIS, 1, U64_MAX),
    Case("n_samples", lambda _, v: myostim.SynthesisCost(MODEL, n_samples=v), SYNTHESIS, 4, U64_MAX),
    Case("seed", lambda tmp, v: myostim.simulate_protocol(MODEL, tmp / "p", seed=v), ValueError, 3, U64_MAX),
    Case("smoothing", lambda _, v: _invert(v), ValueError, 1, U64_MAX),
    Case("step_us", lambda _, v: MODEL.simulate(PATTERN, 1.0, step_us=v), SIMULATION, 500, U64_MAX),
    Case("output_every", lambda _, v: MODEL.simulate(PATTERN, 1.0, output_every=v), SIMULATION, 2, U32_MAX),
    Case("frame", lambda _, v: myostim.coactuation_frame(DATA, v), myostim.CoactuationError, 3, U64_MAX),
    Case("tick_us", lambda _, v: myostim.supervise(PATTERN, tick_us=v), SIMULATION, 500, U32_MAX),
    Case("index", lambda _, v: myostim.Limits.default().channel(v), myostim.LimitsError, 0, U64_MAX),
]
IDS = [f"{c.name}-{i}" for i, c in enumerate(CASES)]


def _range_message(case: Case, bad: int, rule: str) -> str:
    if case.name == "index":
        # Limits.channel keeps its own message, which gives the channels in use.
        return f"channel {bad}: the limits have"
    return f"{case.name} = {bad}: {rule}"


@pytest.mark.parametrize("case", CASES, ids=IDS)
@pytest.mark.parametrize("bad", [-1, -(2**70)])
def test_a_negative_int_names_the_argument(tmp_path: Path, case: Case, bad: int) -> None:
    with pytest.raises(case.range_error, match=re.escape(_range_message(case, bad, "must be ≥ 0"))) as info:
        case.call(tmp_path, bad)
    assert not isinstance(info.value, OverflowError)


@pytest.mark.parametrize("case", CASES, ids=IDS)
@pytest.mark.parametrize("beyond", [1, 10**30])
def test_an_int_beyond_the_type_names_the_argument(tmp_path: Path, case: Case, beyond: int) -> None:
    bad = case.largest + beyond
    message = _range_message(case, bad, f"must be ≤ {case.largest}")
    with pytest.raises(case.range_error, match=re.escape(message)) as info:
        case.call(tmp_path, bad)
    assert not isinstance(info.value, OverflowError)


NON_INTS = [(2.5, "float"), (2.0, "float"), ("2", "str"), (True, "bool"), (np.float64(2.0), "float64")]


@pytest.mark.parametrize("case", CASES, ids=IDS)
@pytest.mark.parametrize("bad, type_name", NON_INTS)
def test_a_non_int_is_a_type_error_naming_the_argument(
    tmp_path: Path, case: Case, bad: Any, type_name: str
) -> None:
    with pytest.raises(TypeError, match=re.escape(f"{case.name} must be an int, not {type_name}")):
        case.call(tmp_path, bad)


@pytest.mark.parametrize("case", [c for c in CASES if c.name in ("frame", "index")], ids=lambda c: c.name)
def test_none_for_a_required_int_is_a_type_error_naming_it(tmp_path: Path, case: Case) -> None:
    # (An optional one given None takes its default: pyo3 cannot tell None from not given.)
    with pytest.raises(TypeError, match=re.escape(f"{case.name} must be an int, not NoneType")):
        case.call(tmp_path, None)


@pytest.mark.parametrize("case", CASES, ids=IDS)
@pytest.mark.parametrize("kind", [int, np.int64, np.uint32])
def test_a_valid_int_still_works(tmp_path: Path, case: Case, kind: Callable[[int], Any]) -> None:
    # The same result from a Python int and a numpy int (which converts via __index__).
    got = case.call(tmp_path, kind(case.good))
    want = case.call(tmp_path, case.good)
    if case.name == "seed":
        assert got is None and want is None
    elif isinstance(got, myostim.SynthesisCost):
        assert got.n_variables == want.n_variables == 2 * case.good
    elif case.name in ("n_samples", "max_iterations"):
        assert got["iterations"] == want["iterations"] >= 1
        widths = [r["pulse_width_us"]["quadriceps"] for r in (got, want)]
        np.testing.assert_array_equal(*widths)
    elif case.name == "tick_us":
        assert len(got["pulses"]["t_us"]) == len(want["pulses"]["t_us"]) > 0
    else:
        assert got.keys() == want.keys()
        for k in got:
            np.testing.assert_array_equal(got[k], want[k], err_msg=k)


def test_the_largest_seed_is_accepted(tmp_path: Path) -> None:
    myostim.simulate_protocol(MODEL, tmp_path, seed=U64_MAX)
    assert any(tmp_path.iterdir())


def test_the_largest_output_every_keeps_the_first_and_last_rows() -> None:
    run = MODEL.simulate(PATTERN, 1.0, output_every=U32_MAX)
    assert list(run["t_s"]) == [0.0, 1.0]


# The defaults the signatures show, and that they are the ones used.
SIGNATURES = [
    (myostim.synthesize, {"n_samples": 20, "max_iterations": 60}),
    (myostim.SynthesisCost, {"n_samples": 20}),
    (myostim.simulate_protocol, {"seed": 1}),
    (myostim.invert_activation, {"smoothing": 0}),
    (myostim.KneeModel.simulate, {"step_us": 1000, "output_every": 1}),
    (myostim.supervise, {"tick_us": 1000}),
]


@pytest.mark.parametrize("f, defaults", SIGNATURES, ids=[f[0].__name__ for f in SIGNATURES])
def test_signatures_show_the_defaults_keyword_only(f: Any, defaults: dict[str, int]) -> None:
    params = inspect.signature(f).parameters
    for name, default in defaults.items():
        assert params[name].default == default, name
        assert params[name].kind is inspect.Parameter.KEYWORD_ONLY, name


def test_the_shown_defaults_are_the_ones_used(tmp_path: Path) -> None:
    n = [myostim.SynthesisCost(MODEL, **kw).n_variables for kw in ({}, {"n_samples": 20}, {"n_samples": 19})]
    assert n[0] == n[1] != n[2]

    plain = MODEL.simulate(PATTERN, 1.0)
    explicit = MODEL.simulate(PATTERN, 1.0, step_us=1000, output_every=1)
    assert len(plain["t_s"]) == 1001
    for k in plain:
        np.testing.assert_array_equal(plain[k], explicit[k], err_msg=k)

    # A tick longer than the watchdog's 1 s timeout trips it; the default (1 ms) does not.
    pattern = myostim.Pattern.load(GOLDEN_RAMP)
    runs = [myostim.supervise(pattern, **kw) for kw in ({}, {"tick_us": 1000}, {"tick_us": 1_500_000})]
    np.testing.assert_array_equal(runs[0]["pulses"]["t_us"], runs[1]["pulses"]["t_us"])
    assert runs[0]["counts"] == runs[1]["counts"] == {"amplitude_rate_limited": 3}
    assert "watchdog_trip" in runs[2]["counts"]

    t, a = np.linspace(0.0, 1.0, 11), np.linspace(0.1, 0.5, 11) ** 2
    inv = [
        myostim.invert_activation(t, a, frequency_hz=30.0, **kw)["excitation"]
        for kw in ({}, {"smoothing": 0}, {"smoothing": 2})
    ]
    np.testing.assert_array_equal(inv[0], inv[1])
    assert not np.array_equal(inv[0], inv[2])

    files = {}
    for label, kw in (("default", {}), ("one", {"seed": 1}), ("two", {"seed": 2})):
        myostim.simulate_protocol(MODEL, tmp_path / label, noise="realistic", **kw)
        files[label] = {p.name: p.read_bytes() for p in sorted((tmp_path / label).iterdir())}
    assert files["default"] == files["one"] != files["two"]


# A pattern channel's train integers (Pattern(duration_s, {muscle: {...}})): named with
# their channel; a value out of the type's range is a PatternError.
TRAIN = [
    ("burst", 255, 2),
    ("ramp_up_pulses", 255, 3),
    ("ramp_down_pulses", 255, 3),
    ("burst_spacing_us", U32_MAX, 2000),
    ("interphase_gap_us", U32_MAX, 150),
]


def _train_pattern(key: str, v: Any) -> myostim.Pattern:
    return myostim.Pattern(1.0, {"quadriceps": {**SAMPLE, key: v}})


@pytest.mark.parametrize("key, largest, good", TRAIN)
def test_pattern_train_integers_name_the_channel_and_key(key: str, largest: int, good: int) -> None:
    where = f"pattern: channel 'quadriceps': {key}"
    for bad in (-1, -(2**70)):
        with pytest.raises(myostim.PatternError, match=re.escape(f"{where} = {bad}: must be ≥ 0")):
            _train_pattern(key, bad)
    for bad in (largest + 1, 10**30):
        with pytest.raises(myostim.PatternError, match=re.escape(f"{where} = {bad}: must be ≤ {largest}")):
            _train_pattern(key, bad)
    for bad, type_name in ((2.5, "float"), ("2", "str"), (True, "bool")):
        with pytest.raises(TypeError, match=re.escape(f"{where} must be an int, not {type_name}")):
            _train_pattern(key, bad)
    for kind in (int, np.int64):
        p = _train_pattern(key, kind(good))
        assert p == _train_pattern(key, good)
        assert json.loads(p.to_json())["channels"][0][key] == good
