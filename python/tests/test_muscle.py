"""The muscle-model faces: Thelen 2003 against the shipped OpenSim 4.6 references, the
Ding family's behaviour, activation inversion round trips and errors."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

import myostim

GOLDEN = Path(__file__).resolve().parents[2] / "tests" / "golden" / "opensim"


def load_reference(name: str):
    params = {}
    lines = (GOLDEN / f"{name}.csv").read_text().splitlines()
    for line in lines:
        if line.startswith("# ") and "=" in line:
            k, v = line[2:].split("=", 1)
            params[k] = v
    body = [ln for ln in lines if not ln.startswith("#")]
    data = np.array([[float(x) for x in ln.split(",")] for ln in body[1:]])
    return params, data


@pytest.mark.parametrize(
    ("name", "tendon"),
    [("compliant_imposed_activation", "compliant"), ("rigid_sine", "rigid"), ("rigid_fast", "rigid")],
)
def test_thelen_matches_opensim(name: str, tendon: str) -> None:
    p, d = load_reference(name)
    out = myostim.thelen2003_simulate(
        d[:, 0],
        d[:, 1],
        d[:, 2],
        mtu_velocity=d[:, 3],
        max_isometric_force=float(p["max_isometric_force_N"]),
        optimal_fiber_length=float(p["optimal_fiber_length_m"]),
        tendon_slack_length=float(p["tendon_slack_length_m"]),
        pennation_angle=float(p["pennation_angle_rad"]),
        tendon=tendon,
    )
    for key in ["fiber_length", "fiber_velocity", "tendon_force", "active_fiber_force", "passive_fiber_force"]:
        assert key in out and out[key].shape == (len(d),)
    f0 = float(p["max_isometric_force_N"])
    rel = np.abs(out["tendon_force"] - d[:, 8]) / np.maximum(np.abs(d[:, 8]), 1e-3 * f0)
    # Tolerance 1e-3 relative (the compliant case starts from myostim's own equilibrium).
    assert rel.max() < 1e-3, rel.max()


def test_thelen_excitation_drive_and_overrides() -> None:
    p, d = load_reference("compliant_isometric_excitation_steps")
    kw = dict(
        max_isometric_force=1000.0, optimal_fiber_length=0.1, tendon_slack_length=0.2,
        drive="excitation", mtu_velocity=d[:, 3],
    )
    out = myostim.thelen2003_simulate(d[:, 0], d[:, 1], d[:, 2], **kw)
    rel = np.abs(out["tendon_force_N"] - d[:, 8]) / np.maximum(np.abs(d[:, 8]), 1.0)
    assert rel.max() < 1e-3
    # A stiffer eccentric limit changes nothing in an isometric run's concentric phase,
    # but an unknown name is refused by name.
    with pytest.raises(myostim.MuscleError, match="unknown Thelen 2003 parameter 'flenn'"):
        myostim.thelen2003_simulate(d[:, 0], d[:, 1], d[:, 2], flenn=1.5, **kw)
    with pytest.raises(myostim.MuscleError, match="flen = 0.5 is outside"):
        myostim.thelen2003_simulate(d[:, 0], d[:, 1], d[:, 2], flen=0.5, **kw)
    with pytest.raises(myostim.MuscleError, match="tendon = 'stiff'"):
        myostim.thelen2003_simulate(d[:, 0], d[:, 1], d[:, 2], **{**kw, "tendon": "stiff"})
    with pytest.raises(myostim.MuscleError, match="outside \\[0, 1\\]"):
        myostim.thelen2003_simulate(d[:, 0], d[:, 1] * 3, d[:, 2], **kw)


def test_ding_summation_pulse_width_and_intensity() -> None:
    t = np.arange(0.0, 1.0, 1e-3)
    p33 = np.arange(33) / 33.0
    twitch = myostim.ding_force([0.0], t)
    tetanus = myostim.ding_force(p33, t)
    assert tetanus.max() > 2 * twitch.max() > 0
    assert twitch[-1] < 0.05 * twitch.max()
    widths = [myostim.ding_force(p33, t, model="ding2007", pulse_widths_s=np.full(33, w)).max()
              for w in (150e-6, 250e-6, 400e-6)]
    assert widths[0] < widths[1] < widths[2]
    mA = [myostim.ding_force(p33, t, model="hmed2018", intensities_mA=np.full(33, i)).max()
          for i in (30.0, 60.0, 100.0)]
    assert mA[0] < mA[1] < mA[2]
    with pytest.raises(myostim.MuscleError, match="ding2007 needs pulse widths"):
        myostim.ding_force(p33, t, model="ding2007")
    with pytest.raises(myostim.MuscleError, match="unknown Ding model 'ding2010'"):
        myostim.ding_force(p33, t, model="ding2010")


def test_ding_fatigue_lowers_force() -> None:
    pulses = np.concatenate([k * 2.0 + np.arange(33) / 33.0 for k in range(60)])
    t = np.arange(0.0, 120.0, 5e-3)
    f = myostim.ding_force(pulses, t, fatigue=True)
    first, last = f[t < 1.5].max(), f[(t >= 118) & (t < 119.5)].max()
    assert last < 0.8 * first


def test_invert_round_trip_and_unreachable() -> None:
    # An activation from the model itself would need the core's simulator; a smooth
    # history well inside the reachable range checks the inverse relation instead:
    # a(t) = 0.4 + 0.1 sin(2π·0.5 t) at 30 Hz (Sf = 1) needs e = a + k2·ȧ + k1·ä.
    h = 1e-3
    t = np.arange(0, 2.0, h)
    w = 2 * math.pi * 0.5
    a = 0.4 + 0.1 * np.sin(w * t)
    r = myostim.invert_activation(t, a, frequency_hz=30.0)
    te, tr_up, tr_dn = 0.025, 0.015, 0.050
    a_dot = 0.1 * w * np.cos(w * t)
    a_dd = -0.1 * w * w * np.sin(w * t)
    tr = np.where(a_dot > 0, tr_up, tr_dn)
    e = te * tr * a_dd + (te + tr) * a_dot + a
    # Away from the ends, and from the instants where ȧ = 0: there the regime (Trise or
    # Tfall) switches and e jumps by Te·(Tfall − Trise)·ä, so a regime taken one
    # sample early or late is not an error of the inversion.
    inner = np.zeros(len(t), bool)
    inner[2:-2] = True
    inner &= np.abs(a_dot) > 1e-3
    assert np.abs(r["excitation"][inner] - e[inner]).max() < 1e-6
    # U = 20 + e·40 mA at Sf = 1.
    assert np.abs(r["stimulus"][inner] - (20 + 40 * e[inner])).max() < 1e-4
    assert r["reached"] == len(t) and r["reachable"].all()

    a2 = np.where(t < 1.0, 0.3, 1.2)
    r = myostim.invert_activation(t, a2, frequency_hz=30.0)
    assert np.isfinite(r["stimulus"]).all()
    assert r["above_saturation"] >= 999 and r["first_unreachable"] in (999, 1000)
    assert r["stimulus"][1500] == 60.0 and r["reach"][1500] == 1.0

    with pytest.raises(myostim.InversionError, match="exactly one of"):
        myostim.invert_activation(t, a)
    with pytest.raises(myostim.InversionError, match="not uniformly sampled"):
        myostim.invert_activation([0.0, 0.001, 0.003], [0.1, 0.1, 0.1], frequency_hz=30.0)


def test_fit_activation_scaling() -> None:
    a_ref = np.abs(np.sin(np.linspace(0, 3, 40)))
    f = myostim.fit_activation_scaling(a_ref, 1.3 * a_ref + 0.05)
    assert abs(f["c1"] - 0.05) < 1e-12 and abs(f["c2"] - 1.3) < 1e-12
    with pytest.raises(myostim.IdentificationError, match="constant"):
        myostim.fit_activation_scaling(a_ref, np.full(40, 0.5))


def test_thelen_without_velocity_differentiates_the_lengths() -> None:
    # No mtu_velocity: the velocity comes from second-order differences of the lengths
    # (2 ms samples of a 1 Hz sine), still within 1e-3 of OpenSim's rigid-tendon force.
    p, d = load_reference("rigid_sine")
    out = myostim.thelen2003_simulate(
        d[:, 0], d[:, 1], d[:, 2],
        max_isometric_force=1000.0, optimal_fiber_length=0.1, tendon_slack_length=0.2,
        pennation_angle=0.25, tendon="rigid",
    )
    assert np.abs(out["mtu_velocity_m_s"] - d[:, 3]).max() < 1e-4
    rel = np.abs(out["tendon_force"] - d[:, 8]) / np.maximum(np.abs(d[:, 8]), 1.0)
    assert rel.max() < 1e-3, rel.max()


def test_bytes_and_complex_arrays_are_type_errors_naming_the_argument() -> None:
    # numpy's forced cast would read b"\x00\xff" as numbers and keep only the real
    # part of a complex array; both are refused, the argument named (pyo3 adds
    # "while processing '<argument>'").
    t = np.linspace(0.0, 0.2, 21)
    with pytest.raises(TypeError, match="(?s)not bytes.*'pulse_times_s'"):
        myostim.ding_force(b"\x00\xff", t)  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="(?s)not bytearray.*'pulse_times_s'"):
        myostim.ding_force(bytearray(b"\x00\xff"), t)  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="(?s)complex128.*'t_eval_s'"):
        myostim.ding_force([0.0, 0.1], t.astype(complex))
    with pytest.raises(TypeError, match="(?s)complex.*'activation'"):
        myostim.invert_activation(t, np.full(21, 0.5 + 0.1j), frequency_hz=30.0)
    with pytest.raises(TypeError, match="(?s)not str.*'t_eval_s'"):
        myostim.ding_force([0.0], "0.1")  # type: ignore[arg-type]
    # Real arrays of any real dtype still work.
    f = myostim.ding_force(np.array([0, 1], dtype=np.int32), t)
    assert f.shape == (21,) and np.all(np.isfinite(f))
