"""A population study on one process or on a Dask cluster, with identical numbers.

For each simulated subject (knee-model parameters drawn around the default with a seed)
the study simulates the identification protocol, identifies the subject's model from
it, synthesises a quadriceps-tracking pattern for the identified model, and collects
the identification error and the synthesis criteria as one row of a table.

    python examples/population.py --subjects 8                 # one process
    python examples/population.py --subjects 8 --dask local    # LocalCluster, 2 workers
    python examples/population.py --subjects 8 --dask tcp://scheduler:8786
    python examples/population.py --subjects 8 --ray           # Ray (pip install ray)

Each subject is a pure function of (seed, index): a worker needs only myostim
installed. The table is printed as CSV (one row per subject, units in the names).
"""

from __future__ import annotations

import argparse
import math
import sys
import tempfile
from pathlib import Path
from typing import Any, Callable, Iterable, Optional, Sequence

import numpy as np

import myostim

#: The parameters that vary between subjects, and their relative spread (1 SD).
SPREAD = {
    "quadriceps.max_isometric_force_N": 0.15,
    "quadriceps.recruitment_slope_c2": 0.10,
    "joint.inertia_kg_m2": 0.10,
    "joint.static_torque_N_m": 0.10,
}

#: The columns of the table, in order.
COLUMNS = [
    "subject",
    "true_Fcm_N",
    "identified_Fcm_N",
    "Fcm_error_percent",
    "identification_NRMSD_percent",
    "status",
    "iterations",
    "E_art_W",
    "E_mus",
    "NRMSD_percent",
    "final_angle_deg",
]


def subject_model(seed: int, index: int) -> myostim.KneeModel:
    """Subject ``index`` of the population of ``seed``: every parameter of ``SPREAD``
    drawn from a normal distribution around the default (clipped to ±2 SD)."""
    rng = np.random.default_rng([seed, index])
    model = myostim.KneeModel.default()
    for name, spread in SPREAD.items():
        z = float(np.clip(rng.standard_normal(), -2.0, 2.0))
        model = model.with_param(name, model.get(name) * (1.0 + spread * z))
    return model


def study_subject(seed: int, index: int, n_samples: int = 8) -> dict[str, Any]:
    """One subject's row: protocol → identification → synthesis."""
    truth = subject_model(seed, index)
    with tempfile.TemporaryDirectory(prefix="myostim-population-") as tmp:
        folder = Path(tmp) / "protocol"
        myostim.simulate_protocol(truth, folder, noise="realistic", seed=seed * 1000 + index)
        identified, report = myostim.identify("all", folder)
    synthesis = myostim.synthesize(identified, strategy="quad-tracking", n_samples=n_samples)
    c = synthesis["criteria"]
    key = "quadriceps.max_isometric_force_N"
    true_fcm, fcm = truth.get(key), identified.get(key)
    return {
        "subject": index,
        "true_Fcm_N": true_fcm,
        "identified_Fcm_N": fcm,
        "Fcm_error_percent": 100.0 * (fcm - true_fcm) / true_fcm,
        "identification_NRMSD_percent": report["steps"][-1]["nrmsd_percent"],
        "status": synthesis["status"],
        "iterations": synthesis["iterations"],
        "E_art_W": c["E_art_W"],
        "E_mus": c["E_mus"],
        "NRMSD_percent": c["NRMSD_percent"],
        "final_angle_deg": c["final_angle_deg"],
    }


def run_serial(seed: int, subjects: int, n_samples: int = 8) -> list[dict[str, Any]]:
    """The study on this process."""
    return [study_subject(seed, i, n_samples) for i in range(subjects)]


def run_dask(
    seed: int,
    subjects: int,
    n_samples: int = 8,
    address: Optional[str] = None,
    workers: int = 2,
    timeout_s: Optional[float] = None,
) -> list[dict[str, Any]]:
    """The study on Dask's distributed scheduler: a ``LocalCluster`` of ``workers``
    worker processes (one thread each) unless ``address`` names a running scheduler;
    ``timeout_s`` bounds the wait for the results."""
    from dask.distributed import Client, LocalCluster, wait

    cluster = None
    if address is None:
        cluster = LocalCluster(
            n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None
        )
        address = cluster.scheduler_address
    try:
        with Client(address) as client:
            # The workers import this file as a module (run as a script, its functions
            # travel by value instead).
            client.upload_file(__file__)
            futures = client.map(
                study_subject,
                [seed] * subjects,
                range(subjects),
                [n_samples] * subjects,
                pure=True,
            )
            wait(futures, timeout=timeout_s)
            return list(client.gather(futures))
    finally:
        if cluster is not None:
            cluster.close()


def run_ray(seed: int, subjects: int, n_samples: int = 8) -> list[dict[str, Any]]:
    """The study on Ray (optional: ``pip install ray``; a local Ray unless
    ``RAY_ADDRESS`` names a cluster)."""
    import ray

    ray.init(ignore_reinit_error=True)
    remote = ray.remote(study_subject)
    return list(ray.get([remote.remote(seed, i, n_samples) for i in range(subjects)]))


def to_csv(rows: Iterable[dict[str, Any]]) -> str:
    """The table as CSV, shortest round-trip decimals."""

    def cell(v: Any) -> str:
        if isinstance(v, float):
            return "" if math.isnan(v) else repr(v)
        return str(v)

    lines = [",".join(COLUMNS)]
    for r in rows:
        lines.append(",".join(cell(r[c]) for c in COLUMNS))
    return "\n".join(lines) + "\n"


def main(argv: Optional[Sequence[str]] = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--subjects", type=int, default=8, help="population size")
    p.add_argument("--seed", type=int, default=1, help="the population's seed")
    p.add_argument("--samples", type=int, default=8, help="pulse-width samples per muscle")
    where = p.add_mutually_exclusive_group()
    where.add_argument(
        "--dask",
        metavar="ADDRESS",
        help="run on Dask: 'local' for a LocalCluster of --workers processes, or a scheduler address",
    )
    where.add_argument("--ray", action="store_true", help="run on Ray")
    p.add_argument("--workers", type=int, default=2, help="LocalCluster worker processes")
    a = p.parse_args(argv)
    run: Callable[[], list[dict[str, Any]]]
    if a.dask is not None:
        address = None if a.dask == "local" else a.dask
        run = lambda: run_dask(a.seed, a.subjects, a.samples, address, a.workers)  # noqa: E731
    elif a.ray:
        run = lambda: run_ray(a.seed, a.subjects, a.samples)  # noqa: E731
    else:
        run = lambda: run_serial(a.seed, a.subjects, a.samples)  # noqa: E731
    sys.stdout.write(to_csv(run()))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
