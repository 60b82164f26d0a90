"""myostim.coactuate (paper 3 co-actuation): the optimum checked independently with
scipy (SLSQP on the same QP, HiGHS on CF4's LP), the constraints from the returned
arrays, and errors."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import linprog, minimize

import myostim

DATA = Path(__file__).resolve().parents[2] / "data" / "gait2392_walk"
FRAMES = (0, 20, 50, 58, 75, 99)


@pytest.fixture(scope="module")
def runs() -> dict[str, dict]:
    return {c: myostim.coactuate(DATA, cost=c) for c in ("cf1", "cf2", "cf3", "cf4")}


def slsqp(p: dict) -> tuple[np.ndarray, np.ndarray, float]:
    """The frame's QP by SLSQP from a cold start (a = 0.5, To = 0)."""
    r, c, pas = p["moment_arm_m"], p["force_per_activation_N"], p["passive_N"]
    wa, wo, t = p["activation_weight"], p["torque_weight"], p["moment_Nm"]
    nm, nj = len(c), len(t)
    # Scale the torques to O(1) so that SLSQP's tolerance means the same for both.
    scale = np.maximum(p["orthosis_upper_Nm"] - p["orthosis_lower_Nm"], 1.0)

    def split(x):
        return x[:nm], x[nm:] * scale

    def f(x):
        a, to = split(x)
        return float(wa @ a**2 + wo @ to**2)

    def eq(x):
        a, to = split(x)
        return r.T @ (a * c + pas) + to - t

    bounds = [(0.0, 1.0)] * nm + [
        (lo / s, hi / s) for lo, hi, s in zip(p["orthosis_lower_Nm"], p["orthosis_upper_Nm"], scale)
    ]
    # Cold starts only (nothing from myostim); SLSQP's line search sometimes stalls
    # from one, so a second is tried.
    for start in (0.5, 0.1):
        x0 = np.concatenate([np.full(nm, start), np.zeros(nj)])
        res = minimize(
            f, x0, method="SLSQP", bounds=bounds, constraints=[{"type": "eq", "fun": eq}],
            options={"ftol": 1e-14, "maxiter": 2000},
        )
        if res.success:
            break
    assert res.success, res.message
    a, to = split(res.x)
    return a, to, f(res.x)


@pytest.mark.parametrize("cost", ["cf1", "cf3"])
@pytest.mark.parametrize("frame", FRAMES)
def test_quadratic_optimum_matches_slsqp(runs, cost, frame):
    p = myostim.coactuation_frame(DATA, frame, cost=cost)
    a_ref, to_ref, f_ref = slsqp(p)
    run = runs[cost]
    a = run["activation"][frame]
    to = run["orthosis_Nm"][frame]
    f = float(p["activation_weight"] @ a**2 + p["torque_weight"] @ to**2)
    # The objective: the two agree to 1e-6 relative (either may be the lower: an
    # interior point stops a little inside the active bounds a = 0, SLSQP a little off
    # the equality); the minimiser (unique: the Hessian is positive definite) to 1e-4
    # in activation and 1e-3 N·m in torque.
    assert f == pytest.approx(f_ref, rel=1e-6)
    np.testing.assert_allclose(a, a_ref, atol=1e-4)
    np.testing.assert_allclose(to, to_ref, atol=1e-3)


def highs_cf4(p: dict):
    """CF4's LP for one frame by HiGHS (scipy linprog), independently of myostim's solvers."""
    r, c, pas = p["moment_arm_m"], p["force_per_activation_N"], p["passive_N"]
    w, wt, t = p["activation_weight"], p["torque_weight"], p["moment_Nm"]
    nm, nj = len(c), len(t)
    # x = [a, To, s]: min s, w·a ≤ s, ±wt·To ≤ s, r.T(a·c) + To = T − r.T·p.
    cvec = np.zeros(nm + nj + 1)
    cvec[-1] = 1.0
    rows = []
    for j in range(nm):
        row = np.zeros(nm + nj + 1)
        row[j], row[-1] = w[j], -1.0
        rows.append(row)
    for k in range(nj):
        for sgn in (1.0, -1.0):
            row = np.zeros(nm + nj + 1)
            row[nm + k], row[-1] = sgn * wt[k], -1.0
            rows.append(row)
    a_eq = np.hstack([r.T * c, np.eye(nj), np.zeros((nj, 1))])
    b_eq = t - r.T @ pas
    bounds = [(0.0, 1.0)] * nm + list(zip(p["orthosis_lower_Nm"], p["orthosis_upper_Nm"])) + [(0, None)]
    return linprog(cvec, A_ub=np.array(rows), b_ub=np.zeros(len(rows)), A_eq=a_eq, b_eq=b_eq,
                   bounds=bounds, method="highs")


@pytest.mark.parametrize("muscles", ["15", "43"])
@pytest.mark.parametrize("assist", [True, False])
@pytest.mark.parametrize("force_model", ["scaled", "strict"])
def test_cf4_optimum_matches_highs_at_every_frame(muscles, assist, force_model):
    # myostim's CF4 (its pair search, Clarabel as fallback) against HiGHS on every frame
    # of the cycle: the same frames infeasible (HiGHS status 2), the largest effort
    # within 1e-7 (absolute; the effort is in [0, 1]) at the others.
    mfile = DATA / "extra_all_right_leg_muscles.csv" if muscles == "43" else None
    kw = dict(cost="cf4", muscles=mfile, assist=assist, force_model=force_model)
    run = myostim.coactuate(DATA, **kw)
    for frame in range(101):
        res = highs_cf4(myostim.coactuation_frame(DATA, frame, **kw))
        if run["status"][frame] == 2:
            assert res.status == 2, (frame, res.message)
            continue
        assert run["status"][frame] == 0, frame
        assert res.status == 0, (frame, res.message)
        assert run["max_effort"][frame] == pytest.approx(res.fun, abs=1e-7), frame


def test_every_frame_meets_the_equality_and_bounds(runs):
    for cost, run in runs.items():
        assert (run["status"] == 0).all(), cost
        assert run["activation"].shape == (101, 15)
        assert run["orthosis_Nm"].shape == (101, 3)
        total = run["muscle_torque_Nm"] + run["orthosis_Nm"]
        np.testing.assert_allclose(total, run["moment_Nm"], atol=1e-6)
        assert ((run["activation"] >= 0) & (run["activation"] <= 1)).all()
        assert (np.abs(run["orthosis_Nm"]) <= 80.0).all()
        assert (run["orthosis_Nm"] * run["moment_Nm"] >= 0).all()
        assert run["fes_unit"] == "mA"
        assert ((run["fes"] >= 20.0) & (run["fes"] <= 60.0)).all()


def test_strict_model_leaves_infeasible_frames_as_nan():
    run = myostim.coactuate(DATA, force_model="strict")
    inf = run["infeasible_frames"]
    assert len(inf) > 0
    assert (run["status"][inf] == 2).all()
    assert np.isnan(run["activation"][inf]).all()
    ok = run["status"] == 0
    assert not np.isnan(run["activation"][ok]).any()


def test_fatigue_run_shapes_and_trend():
    run = myostim.coactuate(DATA, fatigue="exponential", duration_s=20.0)
    n = run["cycles"] * run["frames_per_cycle"]
    assert run["activation"].shape == (n, 15)
    assert run["psi"].shape == (n, 15)
    share = run["cycle_orthosis_share"]
    assert share.shape == (run["cycles"], 3)
    assert (share[-1] > share[0]).all()
    assert run["cycle_mean_activation"][-1] > run["cycle_mean_activation"][0]


def test_errors_name_the_problem(tmp_path):
    with pytest.raises(myostim.CoactuationError, match=r"delta = 1.5 is outside \[0, 1\]"):
        myostim.coactuate(DATA, delta=1.5)
    with pytest.raises(myostim.CoactuationError, match="unknown cost 'cf7'"):
        myostim.coactuate(DATA, cost="cf7")
    with pytest.raises(ValueError, match="fatigue = 'linear'"):
        myostim.coactuate(DATA, fatigue="linear")
    with pytest.raises(myostim.MyostimError, match="gait_cycle.csv"):
        myostim.coactuate(tmp_path)
    with pytest.raises(myostim.CoactuationError, match="beyond the cycle's 101 frames"):
        myostim.coactuation_frame(DATA, 101)
    assert not math.isnan(myostim.coactuate(DATA, cost="cf2")["max_equality_residual_Nm"])
