"""Per-frame baselines for one gait cycle of the co-actuation problem (paper 3).

For each frame the problem data come from ``myostim.coactuation_frame`` (not timed);
then every frame's QP (CF1–CF3) is solved by scipy SLSQP and by quadprog, and every
frame's LP (CF4, epigraph form) by scipy's ``linprog`` with HiGHS (dual simplex), and
the wall time for the whole cycle (101 frames) is the median of ``--repeats`` runs.
The answers are checked against myostim's (the script prints the largest relative
objective difference; for CF4 the largest absolute difference of the largest effort),
so a baseline that fails is seen. ``myostim`` is timed in the same run with the same
wall clock (``myostim.coactuate`` per cycle, including its input loading and step 1,
so it is an upper bound on the criterion figure).

Usage: coactuation_baseline.py [--repeats 5] [--muscles 15|43]
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import numpy as np
import quadprog
from scipy.optimize import linprog, minimize

import myostim

DATA = Path(__file__).resolve().parents[2] / "data" / "gait2392_walk"


def frames(cost: str, muscles: Path | None) -> list[dict]:
    n = 101
    return [myostim.coactuation_frame(DATA, i, cost=cost, muscles=muscles) for i in range(n)]


def slsqp(p: dict) -> float:
    # Orthosis torques scaled by their range so that both kinds of unknown are O(1);
    # analytic gradients; ftol 1e-9 (the objective is O(1e-3 .. 1)).
    r, c, pas = p["moment_arm_m"], p["force_per_activation_N"], p["passive_N"]
    wa, wo, t = p["activation_weight"], p["torque_weight"], p["moment_Nm"]
    nm, nj = len(c), len(t)
    lo, hi = p["orthosis_lower_Nm"], p["orthosis_upper_Nm"]
    s = np.concatenate([np.ones(nm), np.maximum(hi - lo, 1.0)])
    a_eq = np.hstack([r.T * c, np.eye(nj)]) * s
    b_eq = t - r.T @ pas
    w = np.concatenate([wa, wo]) * s**2
    bounds = [(0.0, 1.0)] * nm + [(l / sc, h / sc) for l, h, sc in zip(lo, hi, s[nm:])]
    res = minimize(
        lambda x: float(w @ x**2), np.concatenate([np.full(nm, 0.1), np.zeros(nj)]),
        jac=lambda x: 2 * w * x, method="SLSQP", bounds=bounds,
        constraints=[{"type": "eq", "fun": lambda x: a_eq @ x - b_eq, "jac": lambda x: a_eq}],
        options={"ftol": 1e-9, "maxiter": 500},
    )
    return float(res.fun)


def qp(p: dict) -> float:
    # quadprog: min ½xᵀGx − aᵀx s.t. Cᵀx ≥ b, the first meq equalities. G must be
    # positive definite: weights of 0 (CF2 at zero velocity) get 1e-12.
    r, c, pas = p["moment_arm_m"], p["force_per_activation_N"], p["passive_N"]
    wa, wo, t = p["activation_weight"], p["torque_weight"], p["moment_Nm"]
    nm, nj = len(c), len(t)
    n = nm + nj
    g = np.diag(np.maximum(2 * np.concatenate([wa, wo]), 1e-12))
    a_eq = np.hstack([r.T * c, np.eye(nj)])
    b_eq = t - r.T @ pas
    lo = np.concatenate([np.zeros(nm), p["orthosis_lower_Nm"]])
    hi = np.concatenate([np.ones(nm), p["orthosis_upper_Nm"]])
    cm = np.vstack([a_eq, np.eye(n), -np.eye(n)]).T
    b = np.concatenate([b_eq, lo, -hi])
    x = quadprog.solve_qp(g, np.zeros(n), cm, b, nj)[0]
    return float(0.5 * x @ g @ x)


def highs(p: dict) -> float:
    # CF4 in epigraph form, x = [a, To, s]: min s s.t. w_j·a_j ≤ s, ±To_k/To,max,k ≤ s,
    # Σ_j r_jk·c_j·a_j + To_k = T_k − Σ_j r_jk·p_j; a ∈ [0, 1], To within its bounds.
    r, c, pas = p["moment_arm_m"], p["force_per_activation_N"], p["passive_N"]
    w, wt, t = p["activation_weight"], p["torque_weight"], p["moment_Nm"]
    nm, nj = len(c), len(t)
    n = nm + nj + 1
    a_ub = np.zeros((nm + 2 * nj, n))
    a_ub[np.arange(nm), np.arange(nm)] = w
    a_ub[nm + np.arange(nj), nm + np.arange(nj)] = wt
    a_ub[nm + nj + np.arange(nj), nm + np.arange(nj)] = -wt
    a_ub[:, -1] = -1.0
    a_eq = np.hstack([r.T * c, np.eye(nj), np.zeros((nj, 1))])
    cvec = np.zeros(n)
    cvec[-1] = 1.0
    bounds = [(0.0, 1.0)] * nm + list(zip(p["orthosis_lower_Nm"], p["orthosis_upper_Nm"])) + [
        (0.0, None)
    ]
    res = linprog(cvec, A_ub=a_ub, b_ub=np.zeros(nm + 2 * nj), A_eq=a_eq, b_eq=t - r.T @ pas,
                  bounds=bounds, method="highs-ds")
    return float(res.fun) if res.status == 0 else float("nan")


def timed(fn, data: list[dict], repeats: int) -> tuple[float, list[float]]:
    times = []
    out: list[float] = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = [fn(p) for p in data]
        times.append(time.perf_counter() - t0)
    return statistics.median(times), out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--muscles", choices=["15", "43"], default="15")
    args = ap.parse_args()
    mfile = DATA / "extra_all_right_leg_muscles.csv" if args.muscles == "43" else None
    print(f"# one gait cycle (101 frames), {args.muscles} muscles + 3 torques; median of {args.repeats}")
    print("cost,solver,ms_per_cycle,max_rel_objective_diff_vs_myostim")
    for cost in ("cf1", "cf2", "cf3"):
        data = frames(cost, mfile)
        ref = myostim.coactuate(DATA, cost=cost, muscles=mfile)
        a, to = ref["activation"], ref["orthosis_Nm"]
        obj = [
            float(p["activation_weight"] @ a[i] ** 2 + p["torque_weight"] @ to[i] ** 2)
            for i, p in enumerate(data)
        ]
        for name, fn in (("slsqp", slsqp), ("quadprog", qp)):
            t, vals = timed(fn, data, args.repeats)
            diff = max(abs(v - o) / max(abs(o), 1e-12) for v, o in zip(vals, obj))
            print(f"{cost},{name},{t * 1e3:.3f},{diff:.2e}")
        t, _ = timed(lambda m: myostim.coactuate(DATA, cost=cost, muscles=m), [mfile], args.repeats)
        print(f"{cost},myostim.coactuate,{t * 1e3:.3f},0")
    data = frames("cf4", mfile)
    ref = myostim.coactuate(DATA, cost="cf4", muscles=mfile)["max_effort"]
    t, vals = timed(highs, data, args.repeats)
    diff = max(abs(v - o) for v, o in zip(vals, ref))
    print(f"cf4,linprog_highs_ds,{t * 1e3:.3f},{diff:.2e} (absolute, largest effort)")
    t, _ = timed(lambda m: myostim.coactuate(DATA, cost="cf4", muscles=m), [mfile], args.repeats)
    print(f"cf4,myostim.coactuate,{t * 1e3:.3f},0")


if __name__ == "__main__":
    main()
