"""Shared fixtures of myostim's Python tests.

The simulations are cheap (a 5 s run at 1 ms takes a few ms), but the reference runs
are still computed once per session and shared; tests must not modify the arrays.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
from pathlib import Path
from typing import Callable

import numpy as np
import pytest

import myostim

REPO = Path(__file__).resolve().parents[2]
EXAMPLE_RAMP = REPO / "examples" / "patterns" / "quadriceps_ramp_20hz.json"

ChannelFactory = Callable[..., dict]


def myostim_cli() -> Path:
    """The `myostim` binary: $MYOSTIM_BIN, else built with cargo (a no-op when fresh) and
    taken from cargo's target directory (CARGO_TARGET_DIR honoured), as `cargo metadata`
    reports it."""
    env = os.environ.get("MYOSTIM_BIN")
    if env:
        return Path(env)
    cargo = shutil.which("cargo") or str(Path.home() / ".cargo" / "bin" / "cargo")
    subprocess.run([cargo, "build", "--release", "-q", "-p", "myostim-cli"], cwd=REPO, check=True)
    meta = subprocess.run(
        [cargo, "metadata", "--format-version", "1", "--no-deps"],
        cwd=REPO, check=True, capture_output=True, text=True,
    )
    return Path(json.loads(meta.stdout)["target_directory"]) / "release" / "myostim"


@pytest.fixture(scope="session")
def model() -> myostim.KneeModel:
    return myostim.KneeModel.default()


@pytest.fixture(scope="session")
def ramp_path() -> Path:
    assert EXAMPLE_RAMP.is_file(), f"example pattern missing: {EXAMPLE_RAMP}"
    return EXAMPLE_RAMP


@pytest.fixture(scope="session")
def ramp(ramp_path: Path) -> myostim.Pattern:
    """The example: 20 Hz, 40 mA, pulse width 42 → 420 µs in ten 0.1 s steps, held to
    3 s, then off until 5 s."""
    return myostim.Pattern.load(ramp_path)


@pytest.fixture(scope="session")
def ramp_run(model: myostim.KneeModel, ramp: myostim.Pattern) -> dict[str, np.ndarray]:
    """The default model under the example ramp for its whole 5 s, 1 ms step, f64."""
    return model.simulate(ramp, 5.0)


@pytest.fixture(scope="session")
def hamstrings_run(model: myostim.KneeModel) -> dict[str, np.ndarray]:
    """The default model with the hamstrings stimulated at 20 Hz, 420 µs, 40 mA for 3 s."""
    pattern = myostim.Pattern(
        3.0,
        {
            "hamstrings": {
                "t_s": [0.0],
                "pulse_width_us": 420.0,
                "amplitude_mA": 40.0,
                "frequency_Hz": 20.0,
            }
        },
    )
    return model.simulate(pattern, 3.0)


@pytest.fixture
def channel() -> ChannelFactory:
    """Builds one channel's dict: `channel(t_s=..., pulse_width_us=..., ...)`; the
    defaults are a valid two-sample channel (0 and 1 s, 100 µs, 30 mA, 20 Hz)."""

    def make(**overrides: object) -> dict:
        spec: dict = {
            "t_s": [0.0, 1.0],
            "pulse_width_us": 100.0,
            "amplitude_mA": 30.0,
            "frequency_Hz": 20.0,
        }
        spec.update(overrides)
        return spec

    return make


def value_at(run: dict[str, np.ndarray], column: str, t_s: float) -> float:
    """The value of `column` at the output row whose time is `t_s` (to 1 µs)."""
    t = run["t_s"]
    i = int(np.argmin(np.abs(t - t_s)))
    assert abs(t[i] - t_s) < 1e-6, f"no output row at t = {t_s} s (nearest {t[i]} s)"
    return float(run[column][i])


@pytest.fixture(scope="session")
def at() -> Callable[[dict[str, np.ndarray], str, float], float]:
    return value_at


@pytest.fixture
def plt() -> object:
    """matplotlib.pyplot on the Agg backend (the test skipped without matplotlib);
    figures closed afterwards."""
    mpl = pytest.importorskip("matplotlib")
    mpl.use("Agg")
    import matplotlib.pyplot as plt

    yield plt
    plt.close("all")
