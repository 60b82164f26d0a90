"""Baseline for the synthesis benchmark: scipy's L-BFGS-B with finite-difference
gradients over the same Rust simulation and the same cost (myostim.SynthesisCost),
side by side with myostim.synthesize in the same run.

Problem: strategy 1 (tracking the quintic 90° → 45° in 5 s), weighting1, n = 20
samples per muscle (40 pulse widths), bounds [lower, PWmax] µs, the synthesis's own
start (SynthesisCost.initial_us: the static inverse of the reference for the
quadriceps, 10 % of PWmax for the hamstrings; docs/synthesis.md).

Run (after `make wheel`): python/.venv/bin/python benches/python/synthesis_baseline.py
It installs scipy into the running interpreter's environment if it is missing.
"""

from __future__ import annotations

import importlib
import statistics
import subprocess
import sys
import time


def need(module: str, package: str) -> None:
    try:
        importlib.import_module(module)
    except ImportError:
        subprocess.check_call([sys.executable, "-m", "pip", "install", "-q", package])


need("scipy", "scipy")

import numpy as np  # noqa: E402
from scipy.optimize import minimize  # noqa: E402

import myostim  # noqa: E402


def main() -> None:
    model = myostim.KneeModel.default()
    kw = dict(strategy="tracking", weights="weighting1", n_samples=20, duration_s=5.0, target_deg=45.0)
    cost = myostim.SynthesisCost(model, **kw)

    # myostim: best of 5 (each run is complete: solve, polish, verify, supervise).
    times = []
    for _ in range(5):
        t0 = time.perf_counter()
        r = myostim.synthesize(model, **kw)
        times.append(time.perf_counter() - t0)
    widths = np.concatenate([r["pulse_width_us"]["quadriceps"], r["pulse_width_us"]["hamstrings"]])
    ours_cost = cost(widths)

    # scipy L-BFGS-B, 2-point finite differences (40 extra simulations per gradient).
    evals = 0

    def f(pw: np.ndarray) -> float:
        nonlocal evals
        evals += 1
        return cost(np.clip(pw, cost.lower_us, cost.pw_max_us))

    bounds = [(cost.lower_us, hi) for hi in cost.pw_max_us]
    t0 = time.perf_counter()
    res = minimize(
        f,
        cost.initial_us,
        method="L-BFGS-B",
        bounds=bounds,
        options={"maxiter": 1000, "maxfun": 200000, "ftol": 1e-10, "gtol": 1e-8, "eps": 1e-3},
    )
    t_scipy = time.perf_counter() - t0

    t_ours = min(times)
    print(f"myostim.synthesize: status {r['status']}, {r['iterations']} iterations, "
          f"best {t_ours*1e3:.0f} ms, median {statistics.median(times)*1e3:.0f} ms of {len(times)}; "
          f"cost of its pattern {ours_cost:.6f} (solver's {r['cost']:.6f})")
    print(f"scipy L-BFGS-B (FD): {res.message!s}; {res.nit} iterations, {evals} cost evaluations, "
          f"{t_scipy*1e3:.0f} ms; cost {res.fun:.6f}")
    print(f"speed ratio (scipy / myostim best): {t_scipy / t_ours:.1f}x; "
          f"cost ratio (scipy / myostim): {res.fun / ours_cost:.3f}")


if __name__ == "__main__":
    main()
