"""Pattern: construction, accessors, the JSON form, files and validation errors."""

from __future__ import annotations

import json
import math
import re

import numpy as np
import pytest

import myostim

# The example ramp (examples/patterns/quadriceps_ramp_20hz.json) as arrays.
RAMP_T_S = [0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 3.0]
RAMP_PW_US = [42.0, 84.0, 126.0, 168.0, 210.0, 252.0, 294.0, 336.0, 378.0, 420.0, 0.0]

KEYS = ("t_s", "pulse_width_us", "amplitude_mA", "frequency_Hz")

# Times that stay exactly the same through the µs grid and back.
EXACT_T_S = np.array([0.0, 0.25, 0.5, 0.75, 1.5, 2.0, 2.875])


def ramp_json(**replace: str) -> str:
    """A one-channel pattern's JSON text; `replace` substitutes raw text fragments."""
    text = (
        '{"format": "myostim-pattern", "version": 1, "duration_s": 1.0, "channels": '
        '[{"muscle": "quadriceps", "t_s": [0, 0.25, 0.5], '
        '"pulse_width_us": [100, 200, 0], "amplitude_mA": 40, "frequency_Hz": 20}]}'
    )
    for old, new in replace.items():
        old = old.replace("__", " ")
        assert old in text, old
        text = text.replace(old, new)
    return text


# --------------------------------------------------------------------------------------
# Construction and accessors
# --------------------------------------------------------------------------------------


def test_from_numpy_arrays_channel_returns_them_exactly():
    arrays = {
        "t_s": EXACT_T_S.copy(),
        "pulse_width_us": np.array([42.0, 123.456, 420.0, 0.0, 17.25, 1e-3, 300.0]),
        "amplitude_mA": np.array([40.0, 35.5, 0.0, 12.125, 130.0, 1.0, 2.0]),
        "frequency_Hz": np.array([20.0, 33.0, 200.0, 0.0, 1.5, 40.0, 25.0]),
    }
    p = myostim.Pattern(3.0, {"quadriceps": arrays})
    got = p.channel("quadriceps")
    assert set(got) == set(KEYS)
    for k in KEYS:
        assert isinstance(got[k], np.ndarray) and got[k].dtype == np.float64, k
        np.testing.assert_array_equal(got[k], arrays[k], err_msg=k)
    assert p.muscles == ["quadriceps"]
    assert p.duration_s == 3.0


def test_scalars_are_broadcast_to_every_sample():
    p = myostim.Pattern(
        2.0,
        {"hamstrings": {"t_s": [0.0, 0.5, 1.0], "pulse_width_us": 250.0,
                        "amplitude_mA": 40.0, "frequency_Hz": 25.0}},
    )
    got = p.channel("hamstrings")
    np.testing.assert_array_equal(got["t_s"], [0.0, 0.5, 1.0])
    np.testing.assert_array_equal(got["pulse_width_us"], [250.0] * 3)
    np.testing.assert_array_equal(got["amplitude_mA"], [40.0] * 3)
    np.testing.assert_array_equal(got["frequency_Hz"], [25.0] * 3)


def test_scalar_t_s_is_one_sample():
    p = myostim.Pattern(1.0, {"quadriceps": {"t_s": 0.0, "pulse_width_us": 1.0,
                                              "amplitude_mA": 1.0, "frequency_Hz": 1.0}})
    np.testing.assert_array_equal(p.channel("quadriceps")["t_s"], [0.0])


def test_lists_tuples_integer_and_float32_arrays_are_accepted(channel):
    a = myostim.Pattern(2.0, {"quadriceps": channel(pulse_width_us=[100.0, 200.0])})
    for pw in ([100, 200], (100.0, 200.0), np.array([100, 200], dtype=np.int64),
               np.array([100, 200], dtype=np.float32)):
        b = myostim.Pattern(2.0, {"quadriceps": channel(pulse_width_us=pw)})
        assert b == a, repr(pw)


def test_pattern_copies_its_input_and_channel_returns_copies(channel):
    pw = np.array([100.0, 200.0])
    p = myostim.Pattern(2.0, {"quadriceps": channel(pulse_width_us=pw)})
    pw[:] = 999.0
    got = p.channel("quadriceps")
    np.testing.assert_array_equal(got["pulse_width_us"], [100.0, 200.0])
    got["pulse_width_us"][:] = 7.0
    np.testing.assert_array_equal(p.channel("quadriceps")["pulse_width_us"], [100.0, 200.0])


def test_muscles_keep_the_channel_order(channel):
    p = myostim.Pattern(2.0, {"hamstrings": channel(), "quadriceps": channel(pulse_width_us=50.0)})
    assert p.muscles == ["hamstrings", "quadriceps"]
    assert p.channel("quadriceps")["pulse_width_us"][0] == 50.0
    assert p.channel("hamstrings")["pulse_width_us"][0] == 100.0
    q = myostim.Pattern(2.0, {"quadriceps": channel(pulse_width_us=50.0), "hamstrings": channel()})
    assert q.muscles == ["quadriceps", "hamstrings"]
    assert q != p  # order is part of the pattern (it is the output order)


def test_channel_of_an_absent_muscle_is_a_pattern_error(channel):
    p = myostim.Pattern(2.0, {"quadriceps": channel()})
    with pytest.raises(myostim.PatternError, match="'hamstrings'"):
        p.channel("hamstrings")


def test_times_are_rounded_to_whole_microseconds(channel):
    p = myostim.Pattern(2.0, {"quadriceps": channel(t_s=[0.0, 0.5000004, 1.2345676])})
    t = p.channel("quadriceps")["t_s"]
    np.testing.assert_allclose(t, [0.0, 0.5, 1.234568], rtol=0, atol=1e-12)
    # Samples closer than half a µs collapse onto the same instant: refused.
    with pytest.raises(myostim.PatternError, match="sample 1"):
        myostim.Pattern(2.0, {"quadriceps": channel(t_s=[0.0, 1e-7])})


def test_decimal_times_come_back_on_the_same_microsecond(ramp):
    t = ramp.channel("quadriceps")["t_s"]
    np.testing.assert_allclose(t, RAMP_T_S, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(np.round(t * 1e6), np.round(np.array(RAMP_T_S) * 1e6))


def test_decimal_times_come_back_exactly(ramp):
    # µs → s must divide by 1e6 (not multiply by 1e-6, which gives 0.09999999999999999).
    np.testing.assert_array_equal(ramp.channel("quadriceps")["t_s"], RAMP_T_S)
    ts = np.round(np.arange(0.0, 3.0, 0.001), 3)
    p = myostim.Pattern(3.0, {"quadriceps": {"t_s": ts, "pulse_width_us": 0.0,
                                              "amplitude_mA": 0.0, "frequency_Hz": 0.0}})
    np.testing.assert_array_equal(p.channel("quadriceps")["t_s"], ts)


def test_decimal_duration_comes_back_exactly(channel):
    for d in (1.1, 1.3, 2.7, 1.000001):
        assert myostim.Pattern(d, {"quadriceps": channel()}).duration_s == d


def test_duration_s(channel):
    for d in (1.5, 2.0, 5.0, 3.25):
        assert myostim.Pattern(d, {"quadriceps": channel()}).duration_s == d
    # Rounded to whole µs.
    assert myostim.Pattern(1.0000004, {"quadriceps": channel(t_s=[0.0])}).duration_s == 1.0


def test_equality(channel):
    a = myostim.Pattern(2.0, {"quadriceps": channel()})
    assert a == myostim.Pattern(2.0, {"quadriceps": channel()})
    assert a != myostim.Pattern(2.5, {"quadriceps": channel()})
    assert a != myostim.Pattern(2.0, {"quadriceps": channel(pulse_width_us=101.0)})
    assert a != myostim.Pattern(2.0, {"hamstrings": channel()})
    assert (a == "a pattern") is False


def test_repr(ramp):
    r = repr(ramp)
    assert "Pattern" in r and "quadriceps" in r and "5" in r


def test_example_file_equals_the_pattern_built_from_arrays(ramp):
    built = myostim.Pattern(
        5.0,
        {"quadriceps": {"t_s": np.array(RAMP_T_S), "pulse_width_us": np.array(RAMP_PW_US),
                        "amplitude_mA": 40.0, "frequency_Hz": 20.0}},
    )
    assert built == ramp
    assert ramp.muscles == ["quadriceps"]
    assert ramp.duration_s == 5.0
    got = ramp.channel("quadriceps")
    np.testing.assert_array_equal(got["pulse_width_us"], RAMP_PW_US)
    np.testing.assert_array_equal(got["amplitude_mA"], [40.0] * len(RAMP_T_S))
    np.testing.assert_array_equal(got["frequency_Hz"], [20.0] * len(RAMP_T_S))


# --------------------------------------------------------------------------------------
# The JSON form and files
# --------------------------------------------------------------------------------------


def test_json_round_trip(ramp, channel):
    two = myostim.Pattern(
        2.0,
        {"quadriceps": channel(t_s=EXACT_T_S[:4] / 2, pulse_width_us=[10.5, 20.25, 0.0, 420.0]),
         "hamstrings": channel()},
    )
    for p in (ramp, two):
        text = p.to_json()
        again = myostim.Pattern.from_json(text)
        assert again == p
        assert again.to_json() == text
        for m in p.muscles:
            for k, v in p.channel(m).items():
                np.testing.assert_array_equal(again.channel(m)[k], v, err_msg=f"{m}.{k}")


def test_json_form(channel):
    p = myostim.Pattern(2.0, {"hamstrings": channel(), "quadriceps": channel(pulse_width_us=[1.0, 2.0])})
    doc = json.loads(p.to_json())
    assert doc["format"] == "myostim-pattern"
    assert doc["version"] == 1
    assert doc["duration_s"] == 2.0
    assert [c["muscle"] for c in doc["channels"]] == ["hamstrings", "quadriceps"]
    q = doc["channels"][1]
    # The train shape is written out too, at its defaults (single pulses, no ramps).
    train = {"burst", "burst_spacing_us", "ramp_up_pulses", "ramp_down_pulses", "interphase_gap_us"}
    assert set(q) == {"muscle", *KEYS, *train}
    assert (q["burst"], q["ramp_up_pulses"], q["ramp_down_pulses"]) == (1, 0, 0)
    # Every array written in full.
    assert q["t_s"] == [0.0, 1.0]
    assert q["pulse_width_us"] == [1.0, 2.0]
    assert q["amplitude_mA"] == [30.0, 30.0]
    assert q["frequency_Hz"] == [20.0, 20.0]


def test_json_writes_decimal_times_as_written(ramp):
    doc = json.loads(ramp.to_json())
    assert doc["channels"][0]["t_s"] == RAMP_T_S
    assert "0.09999" not in ramp.to_json()


def test_from_json_with_scalars_equals_the_arrays_form(ramp, ramp_path):
    text = ramp_path.read_text(encoding="utf-8")
    assert '"amplitude_mA": 40,' in text  # the example uses the scalar form
    assert myostim.Pattern.from_json(text) == ramp


def test_save_and_load(ramp, tmp_path):
    path = tmp_path / "ramp.json"
    ramp.save(path)
    assert myostim.Pattern.load(path) == ramp
    assert path.read_text(encoding="utf-8") == ramp.to_json()
    # str paths too, and nothing else is left in the directory.
    ramp.save(str(tmp_path / "again.json"))
    assert myostim.Pattern.load(str(tmp_path / "again.json")) == ramp
    assert sorted(f.name for f in tmp_path.iterdir()) == ["again.json", "ramp.json"]


def test_save_replaces_an_existing_file(ramp, channel, tmp_path):
    path = tmp_path / "p.json"
    path.write_text("old content that is longer than nothing " * 100)
    small = myostim.Pattern(1.0, {"quadriceps": channel(t_s=[0.0])})
    small.save(path)
    assert myostim.Pattern.load(path) == small
    assert path.read_text() == small.to_json()


def test_save_into_a_nonexistent_directory(ramp, tmp_path):
    target = tmp_path / "no" / "such" / "dir" / "ramp.json"
    with pytest.raises(myostim.FileError, match=re.escape(str(target))):
        ramp.save(target)
    assert not target.exists()
    assert not (tmp_path / "no").exists()
    assert list(tmp_path.iterdir()) == []


def test_failed_save_leaves_no_temporary_file(ramp, tmp_path):
    # Saving onto an existing directory fails at the final rename.
    (tmp_path / "taken").mkdir()
    with pytest.raises(myostim.FileError):
        ramp.save(tmp_path / "taken")
    assert [f.name for f in tmp_path.iterdir()] == ["taken"]
    assert list((tmp_path / "taken").iterdir()) == []


def test_load_nonexistent_file(tmp_path):
    missing = tmp_path / "missing.json"
    with pytest.raises(myostim.FileError, match=re.escape(str(missing))):
        myostim.Pattern.load(missing)


def test_load_invalid_file_names_the_file(tmp_path):
    path = tmp_path / "bad.json"
    path.write_text(ramp_json(**{"[100, 200, 0]": "[100, 421, 0]"}))
    with pytest.raises(myostim.PatternError) as err:
        myostim.Pattern.load(path)
    assert str(path) in str(err.value) and "421" in str(err.value)


# --------------------------------------------------------------------------------------
# Validation errors
# --------------------------------------------------------------------------------------


def test_pulse_width_above_the_ceiling(channel):
    with pytest.raises(myostim.PatternError) as err:
        myostim.Pattern(2.0, {"quadriceps": channel(pulse_width_us=[100.0, 421.0])})
    msg = str(err.value)
    assert "'quadriceps'" in msg
    assert "sample 1" in msg
    assert "421" in msg
    assert "420" in msg
    # The ceiling itself is allowed; just above is not.
    ceiling = myostim.PULSE_WIDTH_CEILING_US
    assert myostim.Pattern(2.0, {"quadriceps": channel(pulse_width_us=ceiling)}).channel(
        "quadriceps")["pulse_width_us"][0] == ceiling
    with pytest.raises(myostim.PatternError):
        myostim.Pattern(2.0, {"quadriceps": channel(pulse_width_us=ceiling + 1e-6)})


def test_pulse_width_above_the_ceiling_in_json():
    with pytest.raises(myostim.PatternError) as err:
        myostim.Pattern.from_json(ramp_json(**{"[100, 200, 0]": "[100, 421, 0]"}))
    msg = str(err.value)
    assert "'quadriceps'" in msg and "sample 1" in msg and "421" in msg and "420" in msg


@pytest.mark.parametrize(
    "field, values, words",
    [
        ("amplitude_mA", [30.0, -1.0], ["amplitude_mA = -1", "negative"]),
        ("pulse_width_us", [-2.0, 100.0], ["pulse_width_us = -2", "negative"]),
        ("frequency_Hz", [20.0, -20.0], ["frequency_Hz = -20", "negative"]),
        ("frequency_Hz", [20.0, math.nan], ["frequency_Hz = NaN", "not finite"]),
        ("amplitude_mA", [math.inf, 30.0], ["amplitude_mA = inf", "not finite"]),
        ("pulse_width_us", [100.0, math.nan], ["pulse_width_us = NaN", "not finite"]),
    ],
)
def test_negative_and_non_finite_values(channel, field, values, words):
    with pytest.raises(myostim.PatternError) as err:
        myostim.Pattern(2.0, {"hamstrings": channel(**{field: values})})
    msg = str(err.value)
    bad = next(i for i, v in enumerate(values) if not (math.isfinite(v) and v >= 0))
    assert "'hamstrings'" in msg and f"sample {bad}" in msg
    for w in words:
        assert w in msg


@pytest.mark.parametrize("value", [-1.0, math.nan])
def test_scalar_bad_values_are_refused(channel, value):
    with pytest.raises(myostim.PatternError, match="amplitude_mA"):
        myostim.Pattern(2.0, {"quadriceps": channel(amplitude_mA=value)})
    with pytest.raises(myostim.PatternError, match="frequency_Hz"):
        myostim.Pattern(2.0, {"quadriceps": channel(frequency_Hz=value)})


def test_device_ceilings_of_amplitude_and_frequency(channel):
    with pytest.raises(myostim.PatternError, match="above the device maximum of 130 mA"):
        myostim.Pattern(2.0, {"quadriceps": channel(amplitude_mA=131.0)})
    with pytest.raises(myostim.PatternError, match="above the ceiling of 200 Hz"):
        myostim.Pattern(2.0, {"quadriceps": channel(frequency_Hz=201.0)})
    # The ceilings themselves are allowed.
    myostim.Pattern(2.0, {"quadriceps": channel(amplitude_mA=130.0, frequency_Hz=200.0)})


def test_mismatched_lengths(channel):
    with pytest.raises(myostim.PatternError, match="pulse_width_us has 3 values, t_s has 2"):
        myostim.Pattern(2.0, {"quadriceps": channel(pulse_width_us=[1.0, 2.0, 3.0])})
    with pytest.raises(myostim.PatternError, match="amplitude_mA has 0 values, t_s has 2"):
        myostim.Pattern(2.0, {"quadriceps": channel(amplitude_mA=np.array([]))})
    with pytest.raises(myostim.PatternError, match="pulse_width_us has 2 values"):
        myostim.Pattern.from_json(ramp_json(**{"[100, 200, 0]": "[100, 200]"}))


def test_unknown_key_in_a_channel(channel):
    with pytest.raises(myostim.PatternError) as err:
        myostim.Pattern(2.0, {"quadriceps": channel(colour="red")})
    assert "'colour'" in str(err.value) and "'quadriceps'" in str(err.value)
    with pytest.raises(myostim.PatternError, match="colour"):
        myostim.Pattern.from_json(ramp_json(**{'"frequency_Hz": 20': '"frequency_Hz": 20, "colour": 1'}))


def test_unknown_key_at_the_top_of_a_file():
    with pytest.raises(myostim.PatternError, match="colour"):
        myostim.Pattern.from_json(ramp_json(**{'"version": 1,': '"version": 1, "colour": 3,'}))


@pytest.mark.parametrize("key", KEYS)
def test_missing_key_in_a_channel(channel, key):
    spec = channel()
    del spec[key]
    with pytest.raises(myostim.PatternError, match=f"missing '{key}'"):
        myostim.Pattern(2.0, {"quadriceps": spec})


def test_t_s_must_start_at_zero(channel):
    with pytest.raises(myostim.PatternError, match="must start at 0"):
        myostim.Pattern(2.0, {"quadriceps": channel(t_s=[0.1, 1.0])})


@pytest.mark.parametrize("t_s", [[0.0, 1.0, 0.5], [0.0, 1.0, 1.0]])
def test_t_s_must_increase(channel, t_s):
    with pytest.raises(myostim.PatternError) as err:
        myostim.Pattern(2.0, {"quadriceps": channel(t_s=t_s)})
    assert "sample 2" in str(err.value) and "not after" in str(err.value)
    assert "'quadriceps'" in str(err.value)


def test_t_s_must_increase_in_json():
    with pytest.raises(myostim.PatternError, match="sample 2"):
        myostim.Pattern.from_json(ramp_json(**{"[0, 0.25, 0.5]": "[0, 0.5, 0.25]"}))


@pytest.mark.parametrize("bad", [-0.5, math.nan, math.inf])
def test_t_s_must_be_finite_and_not_negative(channel, bad):
    with pytest.raises(myostim.PatternError, match="sample 1"):
        myostim.Pattern(2.0, {"quadriceps": channel(t_s=[0.0, bad])})


def test_samples_must_start_before_the_end(channel):
    with pytest.raises(myostim.PatternError, match="at or after the pattern's end"):
        myostim.Pattern(2.0, {"quadriceps": channel(t_s=[0.0, 2.0])})


@pytest.mark.parametrize("duration", [0.0, -1.0, math.nan, math.inf])
def test_bad_duration(channel, duration):
    with pytest.raises(myostim.PatternError, match="duration_s"):
        myostim.Pattern(duration, {"quadriceps": channel()})


def test_no_channel_and_empty_channel(channel):
    with pytest.raises(myostim.PatternError, match="no channel"):
        myostim.Pattern(2.0, {})
    with pytest.raises(myostim.PatternError, match="t_s is empty"):
        myostim.Pattern(2.0, {"quadriceps": channel(t_s=[])})


@pytest.mark.parametrize(
    "value",
    ["abc", np.array([[1.0, 2.0]]), [1.0, "x"], {"a": 1}],
)
def test_values_that_are_not_numbers(channel, value):
    with pytest.raises(myostim.PatternError, match="'quadriceps'"):
        myostim.Pattern(2.0, {"quadriceps": channel(pulse_width_us=value)})


def test_bad_channel_names_and_specs(channel):
    with pytest.raises(myostim.PatternError, match="channel names must be strings"):
        myostim.Pattern(2.0, {1: channel()})
    with pytest.raises(myostim.PatternError, match="'quadriceps': expected a mapping"):
        myostim.Pattern(2.0, {"quadriceps": [0.0, 1.0]})


@pytest.mark.parametrize(
    "replace, words",
    [
        ({'"myostim-pattern"': '"other"'}, ["format = 'other'"]),
        ({'"version": 1': '"version": 7'}, ["version = 7"]),
        ({'"duration_s": 1.0': '"duration_s": 0'}, ["duration_s = 0"]),
        ({'"muscle": "quadriceps", ': ""}, ["muscle"]),
        ({"20}]}": "20}]"}, ["line 1"]),
        ({'"channels": [': '"channels": [], "x": ['}, ["x"]),
    ],
)
def test_malformed_json(replace, words):
    with pytest.raises(myostim.PatternError) as err:
        myostim.Pattern.from_json(ramp_json(**replace))
    for w in words:
        assert w in str(err.value)


def test_json_channel_appearing_twice():
    one = ('{"muscle": "quadriceps", "t_s": [0], "pulse_width_us": 1, '
           '"amplitude_mA": 1, "frequency_Hz": 1}')
    text = ('{"format": "myostim-pattern", "version": 1, "duration_s": 1.0, '
            f'"channels": [{one}, {one}]}}')
    with pytest.raises(myostim.PatternError, match="'quadriceps' appears twice"):
        myostim.Pattern.from_json(text)


def test_any_mapping_is_accepted(channel):
    import types

    spec = types.MappingProxyType(channel())
    p = myostim.Pattern(2.0, types.MappingProxyType({"quadriceps": spec}))
    assert p.muscles == ["quadriceps"]
    with pytest.raises(myostim.PatternError, match="channels must be a mapping"):
        myostim.Pattern(2.0, [("quadriceps", channel())])


def test_load_takes_a_path_never_the_word_default(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(myostim.FileError, match="default"):
        myostim.KneeModel.load("default")
