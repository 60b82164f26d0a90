"""Stimulation safety from Python: Limits, validate, supervise and the device form.

The supervised pulses and events are compared with the golden corpus
(tests/golden/supervise/) exactly: every integer equal, every mA and nC value equal to
the double nearest to the CSV's decimal (no tolerance).
"""

from __future__ import annotations

import csv
import zlib
from pathlib import Path

import numpy as np
import pytest

import myostim

REPO = Path(__file__).resolve().parents[2]
GOLDEN = REPO / "tests" / "golden" / "supervise"
CASES = sorted(GOLDEN.glob("*.json"))

PULSE_COLUMNS = (
    "t_us",
    "channel",
    "phase_width_us",
    "interphase_gap_us",
    "amplitude_mA",
    "charge_nC",
)
PULSE_INT_COLUMNS = ("t_us", "channel", "phase_width_us", "interphase_gap_us")
EVENT_COLUMNS = ("t_us", "channel", "reason", "requested", "applied", "limit", "unit")


def test_the_corpus_is_there():
    assert len(CASES) >= 4, f"golden patterns in {GOLDEN}: {CASES}"


def golden_limits(case: Path) -> myostim.Limits:
    path = case.with_suffix(".limits.toml")
    return myostim.Limits.load(path) if path.exists() else myostim.Limits.default()


def read_csv(path: Path) -> tuple[list[str], list[list[str]]]:
    with path.open(newline="", encoding="utf-8") as f:
        rows = list(csv.reader(f))
    return rows[0], rows[1:]


def assert_pulses_match(pulses: dict[str, np.ndarray], path: Path) -> None:
    header, rows = read_csv(path)
    assert tuple(header) == PULSE_COLUMNS
    assert set(pulses) == set(PULSE_COLUMNS)
    for i, name in enumerate(PULSE_COLUMNS):
        got = pulses[name]
        assert len(got) == len(rows), f"{path.name}: {len(got)} pulses, golden {len(rows)}"
        if name in PULSE_INT_COLUMNS:
            assert got.dtype == np.int64, name
            want = np.array([int(r[i]) for r in rows], dtype=np.int64)
        else:
            assert got.dtype == np.float64, name
            want = np.array([float(r[i]) for r in rows])
        np.testing.assert_array_equal(got, want, err_msg=f"{path.name}: {name}")


def assert_events_match(events: dict[str, np.ndarray], path: Path) -> None:
    header, rows = read_csv(path)
    assert header == ["t_us", "channel", "event", "requested", "applied", "limit", "unit"]
    assert set(events) == set(EVENT_COLUMNS)
    n = len(rows)
    assert all(len(events[k]) == n for k in EVENT_COLUMNS), f"{path.name}: golden has {n} events"
    np.testing.assert_array_equal(events["t_us"], [int(r[0]) for r in rows])
    # A device-wide event has an empty channel in the CSV and -1 in the array.
    np.testing.assert_array_equal(events["channel"], [int(r[1]) if r[1] else -1 for r in rows])
    assert list(events["reason"]) == [r[2] for r in rows]
    for i, name in ((3, "requested"), (4, "applied"), (5, "limit")):
        np.testing.assert_array_equal(
            events[name], [float(r[i]) for r in rows], err_msg=f"{path.name}: {name}"
        )
    assert list(events["unit"]) == [r[6] for r in rows]


# --------------------------------------------------------------------------------------
# supervise over the golden corpus
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize("case", CASES, ids=lambda p: p.stem)
def test_supervise_reproduces_the_golden_pulses_and_events_exactly(case: Path):
    pattern = myostim.Pattern.load(case)
    run = myostim.supervise(pattern, golden_limits(case))
    assert set(run) == {"pulses", "events", "counts", "counts_by_channel"}
    assert_pulses_match(run["pulses"], case.with_suffix(".pulses.csv"))
    assert_events_match(run["events"], case.with_suffix(".events.csv"))

    # The counts are the events tallied by reason, over all channels and per channel.
    reasons, per_reason = np.unique(run["events"]["reason"], return_counts=True)
    assert run["counts"] == {str(r): int(k) for r, k in zip(reasons, per_reason)}
    for c in run["counts_by_channel"]:
        ch = -1 if c["channel"] is None else c["channel"]
        mask = (run["events"]["channel"] == ch) & (run["events"]["reason"] == c["reason"])
        assert c["count"] == int(mask.sum()) > 0, c
    assert sum(c["count"] for c in run["counts_by_channel"]) == len(run["events"]["t_us"])


@pytest.mark.parametrize("case", CASES, ids=lambda p: p.stem)
def test_the_device_form_supervises_identically(case: Path):
    pattern = myostim.Pattern.load(case)
    limits = golden_limits(case)
    a = myostim.supervise(pattern, limits)
    b = myostim.supervise(myostim.Pattern.decode(pattern.encode()), limits)
    for part in ("pulses", "events"):
        for k, v in a[part].items():
            np.testing.assert_array_equal(b[part][k], v, err_msg=f"{part}.{k}")
    assert a["counts"] == b["counts"]


def test_supervised_pulses_are_balanced_and_within_the_limits():
    case = GOLDEN / "clamped_triplets.json"
    limits = golden_limits(case)
    p = myostim.supervise(myostim.Pattern.load(case), limits)["pulses"]
    assert len(p["t_us"]) > 0
    # charge of one phase (nC) = amplitude (mA) × width (µs); both phases equal.
    np.testing.assert_array_equal(p["charge_nC"], p["amplitude_mA"] * p["phase_width_us"])
    for ch in np.unique(p["channel"]):
        on = p["channel"] == ch
        assert p["amplitude_mA"][on].max() <= limits.max_amplitude_mA[ch]
        assert p["phase_width_us"][on].max() <= limits.max_phase_width_us[ch]
        # rate of change: a rise of at most 25 mA from one pulse to the next (the case's
        # limits), from 0 at the start. Falls are not limited: after a refused stretch
        # (train too long, duty) a train restarts its ramp from 0, below the last pulse.
        step = limits.channel(int(ch))["max_amplitude_step_mA"]
        assert step == 25.0
        assert np.diff(p["amplitude_mA"][on], prepend=0.0).max() <= step
    assert np.all(np.diff(p["t_us"]) > 0)


def test_supervise_tick_is_a_keyword_and_the_gil_is_released():
    case = GOLDEN / "quadriceps_ramp_20hz.json"
    pattern = myostim.Pattern.load(case)
    a = myostim.supervise(pattern, tick_us=500)
    b = myostim.supervise(pattern, None, tick_us=1000)
    assert len(a["pulses"]["t_us"]) == len(b["pulses"]["t_us"]) > 0
    with pytest.raises(TypeError):
        myostim.supervise(pattern, None, 500)  # type: ignore[misc]
    with pytest.raises(myostim.SimulationError, match="tick 0"):
        myostim.supervise(pattern, tick_us=0)
    for bad in (-1, 2**32, 10**30):
        with pytest.raises(myostim.SimulationError, match=f"tick_us = {bad}: must be"):
            myostim.supervise(pattern, tick_us=bad)
    with pytest.raises(TypeError, match="tick_us must be an int"):
        myostim.supervise(pattern, tick_us=1.5)  # type: ignore[arg-type]


# --------------------------------------------------------------------------------------
# validate: every violation, named
# --------------------------------------------------------------------------------------


def over_the_limits() -> myostim.Pattern:
    """Channel 0 within the defaults; channel 1 ('hamstrings') with sample 1 at 120 mA
    and sample 2 at 150 Hz (surface limits: 100 mA, 100 Hz)."""
    return myostim.Pattern(
        2.0,
        {
            "quadriceps": {
                "t_s": [0.0, 1.0],
                "pulse_width_us": 200.0,
                "amplitude_mA": 40.0,
                "frequency_Hz": 20.0,
            },
            "hamstrings": {
                "t_s": [0.0, 0.5, 1.0],
                "pulse_width_us": [200.0, 300.0, 100.0],
                "amplitude_mA": [40.0, 120.0, 30.0],
                "frequency_Hz": [20.0, 20.0, 150.0],
            },
        },
    )


def test_a_valid_pattern_has_no_violations():
    for case in CASES:
        assert myostim.validate(myostim.Pattern.load(case), golden_limits(case)) == []
    assert myostim.validate(myostim.Pattern.load(CASES[0])) == []


def test_validate_lists_every_violation_with_channel_sample_value_and_limit():
    found = myostim.validate(over_the_limits())
    got = [(v["channel"], v["muscle"], v["sample"], v["quantity"], v["value"], v["limit"], v["unit"]) for v in found]
    assert got == [
        (1, "hamstrings", 1, "amplitude", 120.0, 100.0, "mA"),
        (1, "hamstrings", 2, "frequency_high", 150.0, 100.0, "Hz"),
    ]
    assert "channel 1 ('hamstrings'), sample 1: amplitude 120 mA" in found[0]["message"]
    assert "100 mA" in found[0]["message"]


def test_validate_uses_the_given_limits():
    limits = myostim.Limits.from_toml("[channels.0]\nmax_amplitude_mA = 35\n")
    found = myostim.validate(over_the_limits(), limits)
    q = [v for v in found if v["channel"] == 0]
    # Both samples of channel 0 ask 40 mA; channel 1 keeps the defaults (100 mA).
    assert [(v["sample"], v["quantity"], v["value"], v["limit"]) for v in q] == [
        (0, "amplitude", 40.0, 35.0),
        (1, "amplitude", 40.0, 35.0),
    ]
    assert len(found) == 4
    # An implanted channel refuses far more: 4 µC per phase = 4000 nC at 40 mA × 200 µs = 8000 nC.
    implanted = myostim.validate(over_the_limits(), myostim.Limits.preset("implanted"))
    charge = [v for v in implanted if v["quantity"] == "charge" and v["channel"] == 0]
    assert [(v["sample"], v["value"], v["limit"], v["unit"]) for v in charge] == [
        (0, 8000.0, 4000.0, "nC"),
        (1, 8000.0, 4000.0, "nC"),
    ]


def test_supervise_refuses_a_pattern_over_the_limits_naming_every_violation():
    with pytest.raises(myostim.ViolationError) as err:
        myostim.supervise(over_the_limits())
    msg = str(err.value)
    assert "2 violation(s)" in msg
    assert "channel 1 ('hamstrings'), sample 1: amplitude 120 mA breaks the limit of 100 mA" in msg
    assert "channel 1 ('hamstrings'), sample 2: frequency 150 Hz breaks the limit of 100 Hz" in msg
    assert isinstance(err.value, myostim.PatternError)
    with pytest.raises(myostim.ViolationError, match="sample 1: amplitude 120 mA"):
        over_the_limits().encode(myostim.Limits.default())


# --------------------------------------------------------------------------------------
# The device form
# --------------------------------------------------------------------------------------


def test_encode_decode_round_trip():
    for case in CASES:
        p = myostim.Pattern.load(case)
        data = p.encode()
        assert isinstance(data, bytes) and data[0] == 2  # the version byte
        # CRC-32/ISO-HDLC of everything before it, little-endian (zlib's CRC-32).
        assert int.from_bytes(data[-4:], "little") == zlib.crc32(data[:-4])
        q = myostim.Pattern.decode(data)
        assert q.encode() == data
        assert q.duration_s == p.duration_s
        assert q.muscles == [f"channel{i}" for i in range(len(p.muscles))]
        for i, m in enumerate(p.muscles):
            a, b = p.channel(m), q.channel(f"channel{i}")
            for k in a:
                np.testing.assert_array_equal(b[k], a[k], err_msg=f"{case.name} {m} {k}")


def test_decode_gives_the_f32_values_the_device_holds():
    p = myostim.Pattern(
        1.0,
        {"q": {"t_s": [0.0, 0.5], "pulse_width_us": [123.456, 0.0], "amplitude_mA": 33.3, "frequency_Hz": 20.0}},
    )
    q = myostim.Pattern.decode(p.encode()).channel("channel0")
    for k, v in p.channel("q").items():
        np.testing.assert_array_equal(q[k], v.astype(np.float32).astype(np.float64), err_msg=k)
    assert q["pulse_width_us"][0] != 123.456  # not exact in f32: it is rounded


def test_encode_embeds_limits_and_the_player_tightens_with_them():
    p = myostim.Pattern.load(GOLDEN / "quadriceps_ramp_20hz.json")
    plain = p.encode()
    step = myostim.Limits.from_toml("[channels.default]\nmax_amplitude_step_mA = 5\n")
    with_limits = p.encode(step)
    assert len(with_limits) > len(plain)
    assert myostim.Pattern.decode(with_limits) == myostim.Pattern.decode(plain)
    assert myostim.Limits.from_device(plain) is None
    assert myostim.Limits.from_device(with_limits) == step
    # As `myostim pattern supervise FILE.bin` does: the player's limits tightened by the
    # embedded ones give the embedded ramp (40 mA in 5 mA steps), not the default one.
    q = myostim.Pattern.decode(with_limits)
    limits = myostim.Limits.default().tighten(myostim.Limits.from_device(with_limits))
    assert limits == step
    a = myostim.supervise(q, limits)["pulses"]["amplitude_mA"]
    np.testing.assert_array_equal(a, myostim.supervise(p, step)["pulses"]["amplitude_mA"])
    assert a[0] == 5.0
    with pytest.raises(myostim.DeviceError, match="bad CRC"):
        myostim.Limits.from_device(with_limits[:-1])


def test_tighten_takes_the_stricter_of_each_value():
    surface, implanted = myostim.Limits.default(), myostim.Limits.preset("implanted")
    both = surface.tighten(implanted)
    assert both == implanted.tighten(surface)
    # Lower bounds (the lowest frequency, the shortest interval) rise; every other value
    # (maxima, and the electrode area: a smaller one means a higher density) falls.
    raised = {"min_frequency_Hz", "min_interval_us"}
    s0, i0, b0 = surface.channel(0), implanted.channel(0), both.channel(0)
    for k in s0:
        want = max(s0[k], i0[k]) if k in raised else min(s0[k], i0[k])
        assert b0[k] == want, k
    # Not simply the implanted preset: the surface charge density (2 µC/cm²) is lower.
    assert b0["max_charge_density_uC_per_cm2"] == 2.0 < i0["max_charge_density_uC_per_cm2"]
    a = myostim.Limits.from_toml("[channels.0]\nmax_amplitude_mA = 30\nmin_frequency_Hz = 5\n")
    b = myostim.Limits.from_toml("[channels.0]\nmax_amplitude_mA = 50\nmax_frequency_Hz = 40\n")
    c = a.tighten(b).channel(0)
    assert (c["max_amplitude_mA"], c["min_frequency_Hz"], c["max_frequency_Hz"]) == (30.0, 5.0, 40.0)


def corrupted(data: bytes):
    """Every single-bit flip, every truncation and one extra byte."""
    for i in range(len(data)):
        for bit in range(8):
            b = bytearray(data)
            b[i] ^= 1 << bit
            yield f"bit {bit} of byte {i} flipped", bytes(b)
    for n in range(len(data)):
        yield f"truncated to {n} bytes", data[:n]
    yield "one byte appended", data + b"\x00"


def with_crc(body: bytes) -> bytes:
    return body + zlib.crc32(body).to_bytes(4, "little")


@pytest.mark.parametrize("case", CASES, ids=lambda p: p.stem)
def test_every_corrupted_byte_string_raises_device_error(case: Path):
    data = myostim.Pattern.load(case).encode()
    count = 0
    for what, bad in corrupted(data):
        with pytest.raises(myostim.DeviceError, match="^device pattern: "):
            myostim.Pattern.decode(bad)
            pytest.fail(f"{case.name}: {what} was accepted")
        count += 1
    assert count == 9 * len(data) + 1


def test_device_errors_say_why():
    data = myostim.Pattern.load(CASES[0]).encode()
    body = data[:-4]
    cases = [
        (b"", "0 bytes: too short"),
        (data[:-1], "bad CRC"),
        (with_crc(bytes([3]) + body[1:]), "version 3: this code reads version 2"),
        (with_crc(body + b"\x00"), "1 bytes after the payload"),
        (with_crc(body[:-3]), "malformed payload"),
        (myostim.Pattern.load(CASES[0]).to_json().encode(), "device pattern: "),
    ]
    for bad, needle in cases:
        with pytest.raises(myostim.DeviceError) as err:
            myostim.Pattern.decode(bad)
        assert needle in str(err.value), (needle, str(err.value))
        assert isinstance(err.value, myostim.PatternError)


# --------------------------------------------------------------------------------------
# Limits
# --------------------------------------------------------------------------------------


def test_default_limits_values_with_units():
    d = myostim.Limits.default()
    assert d == myostim.Limits() == myostim.Limits.from_toml("")
    assert d.channel_count == myostim.MAX_CHANNELS == 8
    assert d.watchdog_timeout_ms == 1000.0
    assert d.min_channel_gap_us == 100.0
    assert d.max_schedule_delay_us == 2000.0
    assert d.max_amplitude_mA == [100.0] * 8
    assert d.max_phase_width_us == [myostim.PULSE_WIDTH_CEILING_US] * 8 == [420.0] * 8
    assert d.min_frequency_Hz == [1.0] * 8
    assert d.max_frequency_Hz == [100.0] * 8
    assert d.max_charge_per_phase_uC == [42.0] * 8
    c = d.channel(0)
    assert c["electrode_area_cm2"] == 25.0
    assert c["max_charge_density_uC_per_cm2"] == 2.0
    assert c["max_train_s"] == 60.0
    assert c["max_amplitude_step_mA"] == 10.0
    assert all(d.channel(i) == c for i in range(8))
    assert d.device_values() == {
        "channel_count": 8.0,
        "watchdog_timeout_ms": 1000.0,
        "min_channel_gap_us": 100.0,
        "max_schedule_delay_us": 2000.0,
    }


def test_presets_by_kind():
    assert myostim.Limits.presets() == ["surface", "implanted"]
    assert myostim.Limits.preset("surface") == myostim.Limits.default()
    imp = myostim.Limits.preset("implanted")
    assert imp != myostim.Limits.default()
    assert imp.max_amplitude_mA == [20.0] * 8
    assert imp.max_frequency_Hz == [50.0] * 8
    assert imp.max_charge_per_phase_uC == [4.0] * 8
    assert imp == myostim.Limits.from_toml('[channels.default]\nkind = "implanted"\n')
    with pytest.raises(myostim.LimitsError, match="preset 'magic'"):
        myostim.Limits.preset("magic")


def test_per_channel_overrides_and_channel_count():
    text = """
[device]
channel_count = 3
watchdog_timeout_ms = 250

[channels.default]
max_amplitude_mA = 60

[channels.2]
kind = "implanted"
max_amplitude_mA = 15.5
"""
    lim = myostim.Limits.from_toml(text)
    assert lim.channel_count == 3
    assert lim.watchdog_timeout_ms == 250.0
    assert lim.max_amplitude_mA == [60.0, 60.0, 15.5]
    assert lim.channel(2)["max_charge_per_phase_uC"] == 4.0
    assert lim.channel(1)["max_charge_per_phase_uC"] == 42.0
    for bad in (3, 8, -1):
        with pytest.raises(myostim.LimitsError, match=f"channel {bad}: the limits have 3 channels"):
            lim.channel(bad)


@pytest.mark.parametrize(
    "limits",
    [
        myostim.Limits.default(),
        myostim.Limits.preset("implanted"),
        myostim.Limits.from_toml(
            "[device]\nmin_channel_gap_us = 250\n[channels.default]\nmax_train_s = 2.5\n"
            '[channels.5]\nkind = "implanted"\nelectrode_area_cm2 = 0.35\n'
        ),
    ],
    ids=["default", "implanted", "overrides"],
)
def test_limits_toml_round_trip(limits: myostim.Limits, tmp_path: Path):
    text = limits.to_toml()
    assert myostim.Limits.from_toml(text) == limits
    assert myostim.Limits.from_toml(text).to_toml() == text
    path = tmp_path / "limits.toml"
    limits.save(path)
    assert path.read_text(encoding="utf-8") == text
    assert myostim.Limits.load(path) == limits
    assert myostim.Limits.load(str(path)) == limits


def test_limits_changes_are_seen_by_supervise():
    case = GOLDEN / "quadriceps_ramp_20hz.json"
    pattern = myostim.Pattern.load(case)
    limits = myostim.Limits.from_toml("[channels.0]\nmax_amplitude_step_mA = 5\n")
    run = myostim.supervise(pattern, limits)
    amps = run["pulses"]["amplitude_mA"]
    np.testing.assert_array_equal(amps[:9], [5.0, 10.0, 15.0, 20.0, 25.0, 30.0, 35.0, 40.0, 40.0])
    assert run["counts"]["amplitude_rate_limited"] == 7


@pytest.mark.parametrize(
    ("text", "needles"),
    [
        ("[device]\nwatchdog = 3\n", ["unknown key", "watchdog"]),
        ("[channels.default]\nmax_current_mA = 50\n", ["unknown key", "max_current_mA"]),
        ("[channels.3]\nmax_phase_width_us = 421\n", ["channels.3.max_phase_width_us = 421", "[0, 420]"]),
        ("[channels.default]\nmax_amplitude_mA = 131\n", ["channels.default.max_amplitude_mA = 131", "130]"]),
        ("[channels.0]\nmax_amplitude_mA = nan\n", ["channels.0.max_amplitude_mA = NaN"]),
        ("[channels.1]\nmax_frequency_Hz = -5\n", ["channels.1.max_frequency_Hz = -5"]),
        ("[channels.9]\n", ["channels.9", "0–7"]),
        ('[channels.1]\nkind = "magic"\n', ["channels.1.kind = 'magic'"]),
        ("[device\n", ["line 1, column 8", "unclosed table"]),
    ],
)
def test_bad_limits_raise_limits_error_naming_the_key(text: str, needles: list[str], tmp_path: Path):
    with pytest.raises(myostim.LimitsError) as err:
        myostim.Limits.from_toml(text)
    for n in needles:
        assert n in str(err.value), (n, str(err.value))
    path = tmp_path / "bad.toml"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(myostim.LimitsError) as err:
        myostim.Limits.load(path)
    assert str(path) in str(err.value)
    for n in needles:
        assert n in str(err.value), (n, str(err.value))


def test_missing_limits_file_is_a_file_error(tmp_path: Path):
    with pytest.raises(myostim.FileError, match="missing.toml"):
        myostim.Limits.load(tmp_path / "missing.toml")


# --------------------------------------------------------------------------------------
# The type stubs describe what the module has
# --------------------------------------------------------------------------------------


def stub_names() -> tuple[set[str], dict[str, set[str]]]:
    """The module-level names and each class's members declared in _native.pyi."""
    import ast

    import myostim._native as native

    tree = ast.parse(Path(native.__file__).with_name("_native.pyi").read_text(encoding="utf-8"))
    top: set[str] = set()
    members: dict[str, set[str]] = {}
    for node in tree.body:
        if isinstance(node, (ast.FunctionDef, ast.ClassDef)):
            top.add(node.name)
        elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            top.add(node.target.id)
        if isinstance(node, ast.ClassDef):
            members[node.name] = {n.name for n in node.body if isinstance(n, ast.FunctionDef)}
    return top, members


def test_the_stubs_declare_the_safety_api():
    top, members = stub_names()
    for name in ("Limits", "validate", "supervise", "MAX_CHANNELS", "DeviceError", "ViolationError"):
        assert name in top and name in myostim.__all__, name
    public = {n for n in dir(myostim.Limits) if not n.startswith("_")}
    assert members["Limits"] - {"__init__", "__eq__", "__reduce__"} == public
    assert {"encode", "decode"} <= members["Pattern"]
    assert {"encode", "decode"} <= set(dir(myostim.Pattern))
