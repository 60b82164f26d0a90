"""What scaling out needs: every value class and every exception pickles (and so
crosses processes for multiprocessing, Dask and Ray), long calls release the GIL, and
OpenSim tables read and write as dicts of numpy arrays."""

from __future__ import annotations

import pickle
import stat
import threading
import time
from pathlib import Path

import numpy as np
import pytest

import myostim
from myostim import _native

REPO = Path(__file__).resolve().parents[2]
OPENSIM = REPO / "crates" / "myostim-host" / "testdata" / "opensim"
EXAMPLE = REPO / "examples" / "patterns" / "quadriceps_ramp_20hz.json"


def roundtrip(x):
    return pickle.loads(pickle.dumps(x, protocol=pickle.HIGHEST_PROTOCOL))


# --- value classes -------------------------------------------------------------------


def values():
    model = myostim.KneeModel.default().with_param("quadriceps.max_isometric_force_N", 287.125)
    pattern = myostim.Pattern.load(EXAMPLE)
    return {
        "KneeModel default": myostim.KneeModel.default(),
        "KneeModel changed": model,
        "Pattern": pattern,
        "Pattern decoded (f32)": myostim.Pattern.decode(pattern.encode()),
        "Limits default": myostim.Limits(),
        "Limits implanted": myostim.Limits.preset("implanted"),
        "SynthesisCost": myostim.SynthesisCost(
            model, strategy="quad-tracking", weights=(1.0, 10.0, 10.0), n_samples=6
        ),
    }


@pytest.mark.parametrize("name", list(values()))
def test_every_value_class_pickles_exactly(name):
    x = values()[name]
    y = roundtrip(x)
    assert type(y) is type(x)
    assert y == x
    assert y is not x


def test_every_native_class_is_covered():
    classes = {n for n in dir(_native) if isinstance(getattr(_native, n), type)}
    exceptions = {n for n in classes if issubclass(getattr(_native, n), BaseException)}
    covered = {k.split()[0] for k in values()}
    # A Device is a connection to a stimulator (a resource, like a file), not a value:
    # it is not sent between processes.
    assert classes - exceptions - {"Device"} == covered


def test_a_pickled_model_behaves_as_the_original():
    model = values()["KneeModel changed"]
    pattern = myostim.Pattern.load(EXAMPLE)
    a = model.simulate(pattern, 5.0)
    b = roundtrip(model).simulate(roundtrip(pattern), 5.0)
    for k in a:
        np.testing.assert_array_equal(a[k], b[k])
    cost = values()["SynthesisCost"]
    w = cost.initial_us
    assert roundtrip(cost)(w) == cost(w)


def test_unequal_values_stay_unequal():
    cost = myostim.SynthesisCost(myostim.KneeModel.default(), n_samples=6)
    assert roundtrip(cost) != myostim.SynthesisCost(myostim.KneeModel.default(), n_samples=7)
    assert roundtrip(myostim.Limits()) != myostim.Limits.preset("implanted")


# --- exceptions ----------------------------------------------------------------------

EXCEPTIONS = sorted(
    n
    for n in dir(_native)
    if isinstance(getattr(_native, n), type) and issubclass(getattr(_native, n), BaseException)
)


def test_the_exceptions_are_all_found():
    assert len(EXCEPTIONS) == 15, EXCEPTIONS
    for n in EXCEPTIONS:
        assert getattr(myostim, n) is getattr(_native, n)
        assert getattr(_native, n).__module__ == "myostim._native"


@pytest.mark.parametrize("name", EXCEPTIONS)
def test_every_exception_pickles_with_its_message_and_fields(name):
    cls = getattr(_native, name)
    e = cls("what went wrong, and where (line 3)")
    e.path = "/some/file.csv"
    f = roundtrip(e)
    assert type(f) is cls
    assert str(f) == str(e)
    assert f.args == e.args
    assert f.path == "/some/file.csv"


def test_a_raised_error_pickles():
    with pytest.raises(myostim.ModelError) as info:
        myostim.KneeModel.default().with_param("joint.inertia_kg_m2", -1.0)
    f = roundtrip(info.value)
    assert type(f) is myostim.ModelError
    assert str(f) == str(info.value) and "inertia" in str(f)


# --- the GIL -------------------------------------------------------------------------


def long_calls():
    model = myostim.KneeModel.default()
    long = myostim.Pattern.from_json(EXAMPLE.read_text().replace('"duration_s": 5.0', '"duration_s": 200.0'))
    return {
        "simulate": lambda: model.simulate(long, 200.0),
        "supervise": lambda: [myostim.supervise(long) for _ in range(20)],
        "synthesize": lambda: myostim.synthesize(model, strategy="quad-tracking", n_samples=10),
    }


@pytest.mark.parametrize("name", ["simulate", "supervise", "synthesize"])
def test_long_calls_release_the_gil(name):
    call = long_calls()[name]
    done = threading.Event()
    took = []

    def worker():
        t0 = time.perf_counter()
        call()
        took.append(time.perf_counter() - t0)
        done.set()

    t = threading.Thread(target=worker)
    last = time.perf_counter()
    gap = 0.0
    t.start()
    while not done.is_set():
        now = time.perf_counter()
        gap = max(gap, now - last)
        last = now
    t.join()
    assert took[0] > 0.05, f"{name} too short to tell ({took[0]:.3f} s)"
    # Holding the GIL would stop this loop for the whole call.
    assert gap < 0.5 * took[0], f"{name}: the main thread stalled {gap:.3f} s of {took[0]:.3f} s"


# --- OpenSim tables ------------------------------------------------------------------


def test_read_sto_gives_columns_and_header():
    t = myostim.read_sto(OPENSIM / "knee_swing.mot")
    assert list(t["columns"]) == ["time", "knee_angle"]
    time_s = t["columns"]["time"]
    assert isinstance(time_s, np.ndarray) and time_s.dtype == np.float64
    assert len(time_s) == 101
    assert time_s[0] == 0.0 and time_s[7] == 0.07000000000000001
    assert t["columns"]["knee_angle"][1] == 46.8837155858794
    assert t["in_degrees"] is True
    assert t["metadata"]["name"] == "knee_swing"
    assert t["version"] == 3
    assert t["metadata"]["OpenSimVersion"] == "4.6-2026-06-22-85aaf64"
    assert t["metadata"]["DataType"] == "double"


def test_write_sto_round_trips_byte_for_byte(tmp_path):
    src = OPENSIM / "knee_swing_id.sto"
    t = myostim.read_sto(src)
    out = tmp_path / "copy.sto"
    myostim.write_sto(out, t)
    again = myostim.read_sto(out)
    assert list(again["columns"]) == list(t["columns"])
    for k in t["columns"]:
        np.testing.assert_array_equal(again["columns"][k], t["columns"][k])
    assert {k: v for k, v in again.items() if k != "columns"} == {
        k: v for k, v in t.items() if k != "columns"
    }
    myostim.write_sto(tmp_path / "copy2.sto", again)
    assert (tmp_path / "copy2.sto").read_bytes() == out.read_bytes()


def test_write_sto_from_plain_columns_and_to_a_device(tmp_path):
    t = {"columns": {"time": [0.0, 0.5, 1.0], "a": np.array([1, 2, 3])}}
    myostim.write_sto(tmp_path / "a.sto", t)
    back = myostim.read_sto(tmp_path / "a.sto")
    np.testing.assert_array_equal(back["columns"]["a"], [1.0, 2.0, 3.0])
    assert back["in_degrees"] is False
    myostim.write_sto("/dev/null", t)
    assert stat.S_ISCHR(Path("/dev/null").stat().st_mode)


def test_write_sto_refuses_a_bad_table_and_writes_nothing(tmp_path):
    out = tmp_path / "bad.sto"
    with pytest.raises(myostim.TableError, match="time"):
        myostim.write_sto(out, {"columns": {"time": [0.0, 0.0], "a": [1.0, 2.0]}})
    with pytest.raises(myostim.TableError, match="columns"):
        myostim.write_sto(out, {"name": "x"})
    with pytest.raises(myostim.TableError, match="'a'"):
        myostim.write_sto(out, {"columns": {"time": [0.0, 1.0], "a": "text"}})
    assert list(tmp_path.iterdir()) == []


def test_read_sto_names_the_bad_line(tmp_path):
    p = tmp_path / "bad.sto"
    p.write_text("version=1\nendheader\ntime\ta\n0\t1\n1\tx\n")
    with pytest.raises(myostim.TableError, match="line 5"):
        myostim.read_sto(p)
    with pytest.raises(myostim.FileError):
        myostim.read_sto(tmp_path / "missing.sto")
