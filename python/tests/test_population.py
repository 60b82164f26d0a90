"""examples/population.py on Dask's distributed scheduler: a LocalCluster of two
worker processes returns the same table, number for number, as the serial run."""

from __future__ import annotations

import importlib.util
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]


def load_example():
    spec = importlib.util.spec_from_file_location("population", REPO / "examples" / "population.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules["population"] = module
    spec.loader.exec_module(module)
    return module


def test_the_cluster_gives_the_serial_table():
    population = load_example()
    t0 = time.perf_counter()
    serial = population.run_serial(seed=7, subjects=4, n_samples=6)
    t1 = time.perf_counter()
    cluster = population.run_dask(seed=7, subjects=4, n_samples=6, workers=2, timeout_s=120)
    t2 = time.perf_counter()
    assert cluster == serial
    assert population.to_csv(cluster) == population.to_csv(serial)
    # A real study: the subjects differ, and each one's model was identified closely.
    assert len({r["true_Fcm_N"] for r in serial}) == 4
    for r in serial:
        assert r["status"] == "converged", r
        assert abs(r["Fcm_error_percent"]) < 5.0, r
    print(f"serial {t1 - t0:.1f} s, LocalCluster of 2 {t2 - t1:.1f} s")
