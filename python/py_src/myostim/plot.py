"""Pictures of myostim's results with matplotlib (an optional dependency:
``pip install matplotlib``, or ``pip install myostim[plot]``).

Each helper draws on the axes it is given (or on new ones) and returns the figure, so
that it can be shown, saved or combined. The CLI's ``myostim plot`` draws the same
kinds of picture without Python.

>>> import myostim, myostim.plot                                   # doctest: +SKIP
>>> run = myostim.KneeModel.default().simulate(pattern, 5.0)         # doctest: +SKIP
>>> myostim.plot.trajectory(run).savefig("knee.png")                 # doctest: +SKIP
"""

from __future__ import annotations

import json
import os
from typing import Any, Mapping, Optional, Sequence, Union

import numpy as np

__all__ = [
    "trajectory",
    "pattern",
    "pulses",
    "recording",
    "synthesis",
    "synthesis_comparison",
    "coactuation",
]


def _pyplot() -> Any:
    try:
        import matplotlib.pyplot as plt
    except ImportError as e:  # pragma: no branch - message is the point
        raise ImportError(
            "myostim.plot needs matplotlib, which is not installed: "
            "pip install matplotlib (or pip install myostim[plot])"
        ) from e
    return plt


def _axes(n: int, axes: Optional[Sequence[Any]]) -> tuple[Any, list[Any]]:
    plt = _pyplot()
    if axes is None:
        fig, ax = plt.subplots(n, 1, sharex=True, figsize=(9, 2.6 * n + 0.6), squeeze=False)
        return fig, list(ax[:, 0])
    axes = list(axes)
    if len(axes) != n:
        raise ValueError(f"expected {n} axes, got {len(axes)}")
    return axes[0].figure, axes


def trajectory(
    run: Mapping[str, np.ndarray],
    *,
    reference: Optional[np.ndarray] = None,
    axes: Optional[Sequence[Any]] = None,
) -> Any:
    """Knee flexion (degrees; dashed: ``reference``, or a
    ``reference_knee_flexion_deg`` column), muscle forces (N) and recruitment (0–1) over
    time (s), from the columns of ``KneeModel.simulate`` or ``read_recording``-style
    dicts. Three axes."""
    t = np.asarray(run["t_s"])
    fig, ax = _axes(3, axes)
    ax[0].plot(t, run["knee_flexion_deg"], label="knee flexion")
    ref = reference if reference is not None else run.get("reference_knee_flexion_deg")
    if ref is not None:
        ax[0].plot(t, ref, "--", label="reference")
    ax[0].set_ylabel("knee flexion (deg)")
    for suffix, a, label in (("_force_N", ax[1], "muscle force (N)"), ("_recruitment", ax[2], "recruitment (0–1)")):
        for name, values in run.items():
            if name.endswith(suffix) and not name.startswith("reference_"):
                a.plot(t, values, label=name[: -len(suffix)])
        a.set_ylabel(label)
    for a in ax:
        a.grid(alpha=0.3)
        a.legend(loc="upper right")
    ax[-1].set_xlabel("time (s)")
    return fig


def pattern(p: Any, *, axes: Optional[Sequence[Any]] = None) -> Any:
    """Pulse width (µs) and amplitude (mA) per muscle of a ``myostim.Pattern`` over time
    (s), piecewise constant as played. Two axes."""
    fig, ax = _axes(2, axes)
    for m in p.muscles:
        c = p.channel(m)
        t = np.append(c["t_s"], p.duration_s)
        for a, key in ((ax[0], "pulse_width_us"), (ax[1], "amplitude_mA")):
            a.step(t, np.append(c[key], c[key][-1]), where="post", label=m)
    ax[0].set_ylabel("pulse width (µs)")
    ax[1].set_ylabel("amplitude (mA)")
    for a in ax:
        a.grid(alpha=0.3)
        a.legend(loc="upper right")
    ax[-1].set_xlabel("time (s)")
    return fig


def pulses(channel: Mapping[str, np.ndarray], *, axes: Optional[Sequence[Any]] = None) -> Any:
    """Each supervised pulse's phase width (µs) and amplitude (mA) at its instant, per
    output channel, from ``read_recording(path)["/stim/pulses"]``. Two axes."""
    fig, ax = _axes(2, axes)
    t = np.asarray(channel["t_us"]) * 1e-6
    ch = np.asarray(channel["channel"])
    for k in np.unique(ch):
        sel = ch == k
        name = f"channel {int(k)}"
        if "muscle" in channel:
            name += f" ({np.asarray(channel['muscle'])[sel][0]})"
        ax[0].plot(t[sel], np.asarray(channel["phase_width_us"])[sel], ".", label=name)
        ax[1].plot(t[sel], np.asarray(channel["amplitude_mA"])[sel], ".", label=name)
    ax[0].set_ylabel("phase width (µs)")
    ax[1].set_ylabel("amplitude (mA)")
    for a in ax:
        a.grid(alpha=0.3)
        a.legend(loc="upper right")
    ax[-1].set_xlabel("time (s)")
    return fig


def recording(
    channel: Mapping[str, np.ndarray],
    fields: Sequence[str],
    *,
    ax: Optional[Any] = None,
) -> Any:
    """The named numeric ``fields`` of one recorded channel (a dict from
    ``read_recording``) over its log time (s). One axes."""
    fig, (a,) = _axes(1, None if ax is None else [ax])
    t = np.asarray(channel["log_time_ns"], dtype=np.float64) * 1e-9
    for f in fields:
        if f not in channel:
            raise KeyError(f"the channel has no field '{f}' (it has {', '.join(channel)})")
        a.plot(t, channel[f], label=f)
    a.set_xlabel("time (s)")
    a.grid(alpha=0.3)
    a.legend(loc="upper right")
    return fig


_Report = Union[Mapping[str, Any], str, "os.PathLike[str]"]


def _report(result: _Report) -> dict[str, Any]:
    """A synthesis as plain series: from ``myostim.synthesize``'s dict, or from a report
    (``myostim synthesize --report``: its path or its parsed JSON, with ``series``),
    which myostim-host reads."""
    from myostim import _native

    if isinstance(result, (str, os.PathLike)):
        result = _native.read_synthesis_report(os.fspath(result))
    elif "series" in result:
        result = _native.parse_synthesis_report(json.dumps(result))
    c = result["criteria"]
    out: dict[str, Any] = {
        "strategy": result.get("strategy", "synthesis"),
        "status": result.get("status", ""),
        "criteria": c,
    }
    if "series" in result:
        s = result["series"]
        out["t_s"] = np.asarray(s["t_s"], dtype=np.float64)
        out["angle"] = np.asarray(s["knee_flexion_deg"], dtype=np.float64)
        ref = s.get("reference_knee_flexion_deg")
        out["reference"] = None if ref is None else np.asarray(ref, dtype=np.float64)
        out["R_co"] = np.asarray(s["R_co"], dtype=np.float64)
        out["torques"] = {
            m: np.asarray(s[f"{m}_torque_N_m"], dtype=np.float64)
            for m in ("quadriceps", "hamstrings")
            if f"{m}_torque_N_m" in s
        }
        out["widths"] = {
            k[: -len("_pulse_width_us")]: (out["t_s"], np.asarray(v, dtype=np.float64))
            for k, v in s.items()
            if k.endswith("_pulse_width_us")
        }
        return out
    if "trajectory" not in result:
        raise ValueError(
            "not a synthesis: expected myostim.synthesize's result or a report with "
            "'series' (myostim synthesize --report)"
        )
    tr = result["trajectory"]
    out["t_s"] = np.asarray(tr["t_s"])
    out["angle"] = np.asarray(tr["knee_flexion_deg"])
    out["reference"] = result.get("reference_deg")
    out["R_co"] = np.asarray(c["R_co"])
    out["torques"] = {
        m: np.asarray(tr[f"{m}_torque_N_m"])
        for m in ("quadriceps", "hamstrings")
        if f"{m}_torque_N_m" in tr
    }
    p = result["pattern"]
    widths = {}
    for m in result["pulse_width_us"]:
        ch = p.channel(m)
        t = np.append(ch["t_s"], p.duration_s)
        w = np.asarray(ch["pulse_width_us"])
        widths[m] = (t, np.append(w, w[-1]))
    out["widths"] = widths
    return out


def _criteria_text(r: Mapping[str, Any]) -> str:
    c = r["criteria"]
    parts = [
        f"E_art {c['E_art_W']:.4g} W",
        f"E_mus {c['E_mus']:.4g}",
        f"mean R_co {c['mean_R_co']:.4g}",
    ]
    if c.get("NRMSD_percent") is not None:
        parts.append(f"NRMSD {c['NRMSD_percent']:.4g} %")
    return f"{r['strategy']} ({r['status']}): " + ", ".join(parts)


def synthesis(result: _Report, *, axes: Optional[Sequence[Any]] = None) -> Any:
    """A synthesis (paper 1 Figs. 3 and 5): knee flexion (degrees; dashed: the
    reference), co-contraction R_co (0–1), the muscles' torques (N·m) and pulse widths
    (µs, piecewise constant) over time (s); the criteria (E_art, E_mus, mean R_co,
    NRMSD) in the first axes' title. ``result``: ``myostim.synthesize``'s dict, or a
    report of ``myostim synthesize --report`` (its path, or the parsed JSON). Four
    axes."""
    r = _report(result)
    fig, ax = _axes(4, axes)
    t = r["t_s"]
    ax[0].plot(t, r["angle"], label="knee flexion")
    if r["reference"] is not None:
        ax[0].plot(t, r["reference"], "--", label="reference")
    ax[0].set_ylabel("knee flexion (deg)")
    ax[0].set_title(_criteria_text(r), fontsize="medium")
    ax[1].plot(t, r["R_co"], label="R_co")
    ax[1].set_ylim(-0.05, 1.05)
    ax[1].set_ylabel("co-contraction R_co (0–1)")
    for m, v in r["torques"].items():
        ax[2].plot(t, v, label=m)
    ax[2].set_ylabel("muscle torque (N·m)")
    for m, (tw, w) in r["widths"].items():
        ax[3].step(tw, w, where="post", label=m)
    ax[3].set_ylabel("pulse width (µs)")
    for a in ax:
        a.grid(alpha=0.3)
        if a.get_legend_handles_labels()[0]:
            a.legend(loc="best")
    ax[-1].set_xlabel("time (s)")
    return fig


def synthesis_comparison(
    results: Sequence[_Report],
    *,
    labels: Optional[Sequence[str]] = None,
    axes: Optional[Sequence[Any]] = None,
) -> Any:
    """Several syntheses side by side (paper 1 Fig. 5): R_co over time (s), and E_art
    and E_mus normalised by their largest value with the mean R_co as grouped bars.
    ``labels`` name them (default: their strategies); the energies are normalised by
    myostim-host (``myostim.normalised_energies``), as ``myostim plot`` does. Two
    axes."""
    rs = [_report(r) for r in results]
    if not rs:
        raise ValueError("no synthesis to compare")
    names = list(labels) if labels is not None else [r["strategy"] for r in rs]
    if len(names) != len(rs):
        raise ValueError(f"{len(names)} labels for {len(rs)} syntheses")
    plt = _pyplot()
    if axes is None:
        fig, ax = plt.subplots(1, 2, figsize=(12, 4.2), squeeze=False)
        ax = list(ax[0])
    else:
        fig, ax = _axes(2, axes)
    for r, n in zip(rs, names):
        ax[0].plot(r["t_s"], r["R_co"], label=n)
    ax[0].set_ylim(-0.05, 1.05)
    ax[0].set_xlabel("time (s)")
    ax[0].set_ylabel("co-contraction R_co (0–1)")
    ax[0].set_title("co-contraction rate (Fig. 5a)")
    from myostim import _native

    energies = _native.normalised_energies(
        [(r["criteria"]["E_art_W"], r["criteria"]["E_mus"]) for r in rs]
    )
    cats = ["E_art / max", "E_mus / max", "mean R_co"]
    width = 0.8 / len(rs)
    for k, (r, n, (art, mus)) in enumerate(zip(rs, names, energies)):
        v = [art, mus, r["criteria"]["mean_R_co"]]
        bars = ax[1].bar(np.arange(3) + (k - (len(rs) - 1) / 2) * width, v, width, label=n)
        ax[1].bar_label(bars, fmt="%.2f", fontsize="small")
    ax[1].set_xticks(np.arange(3), cats)
    ax[1].set_ylabel("criterion (0–1)")
    ax[1].set_title("energetic criteria, normalised (Fig. 5b)")
    for a in ax:
        a.grid(alpha=0.3)
        a.legend(loc="best")
    return fig


def _joint_title(j: str) -> str:
    """An OpenSim coordinate's name as a joint's, as ``myostim plot`` writes it: the
    side and a trailing ``_angle`` dropped (``knee_angle_r`` → ``knee``)."""
    for suffix in ("_r", "_l"):
        if j.endswith(suffix):
            j = j[: -len(suffix)]
            break
    if j.endswith("_angle"):
        j = j[: -len("_angle")]
    return j.replace("_", " ")


def coactuation(result: Mapping[str, Any], *, columns: int = 5) -> Any:
    """A co-actuation result of ``myostim.coactuate`` (paper 3 Figs. 3–7), in a grid of
    ``columns`` axes per row.

    One cycle: each joint's moment (dashed) shared between muscles and orthosis (N·m),
    then each muscle's activation (0–1) and FES profile (mA or Hz) over the gait cycle
    (%). A fatigue run: the orthosis share of each joint's torque (%) and the mean
    activation and ψ per cycle over time (s), then each muscle's FES profile over the
    gait cycle at the first and last cycles and two between (Figs. 6–7)."""
    plt = _pyplot()
    muscles = list(result["muscles"])
    joints = list(result["joints"])
    fatigue = "psi" in result
    fes = result.get("fes")
    unit = result.get("fes_unit", "")
    n_first = 2 if fatigue else len(joints)
    rows_first = -(-n_first // columns)
    per_muscle = (1 if fatigue else 2) if fes is not None else (0 if fatigue else 1)
    rows = rows_first + per_muscle * -(-len(muscles) // columns)
    fig, grid = plt.subplots(
        rows, columns, figsize=(3.4 * columns, 2.7 * rows), squeeze=False, constrained_layout=True
    )
    cells = list(grid.flat)
    used = []

    def cell(row: int, col: int) -> Any:
        a = grid[row, col]
        used.append(a)
        return a

    if not fatigue:
        pct = np.asarray(result["pct"])
        moment, orth, mus = (np.asarray(result[k]) for k in ("moment_Nm", "orthosis_Nm", "muscle_torque_Nm"))
        for k, j in enumerate(joints):
            a = cell(k // columns, k % columns)
            a.plot(pct, moment[:, k], "--", color="k", label="joint moment")
            a.plot(pct, mus[:, k], label="muscles")
            a.plot(pct, orth[:, k], label="orthosis")
            a.set_title(f"{_joint_title(j)} torque (Fig. 3)", fontsize="medium")
            a.set_ylabel("torque (N·m)")
            a.set_xlabel("gait cycle (%)")
            if k == 0:
                a.legend(loc="best", fontsize="small")
        x = pct
        sections = [("activation", np.asarray(result["activation"]), "activation (0–1)")]
        if fes is not None:
            sections.append(("FES profile (Fig. 5)", np.asarray(fes), f"FES ({unit})"))
        row0 = rows_first
        for name, values, ylabel in sections:
            for i, m in enumerate(muscles):
                a = cell(row0 + i // columns, i % columns)
                a.plot(x, values[:, i])
                a.set_title(f"{m} {name}", fontsize="medium")
                a.set_ylabel(ylabel)
                a.set_xlabel("gait cycle (%)")
            row0 += -(-len(muscles) // columns)
    else:
        start = np.asarray(result["cycle_start_s"])
        share = np.asarray(result["cycle_orthosis_share"])
        a = cell(0, 0)
        for k, j in enumerate(joints):
            a.plot(start, 100 * share[:, k], label=_joint_title(j))
        a.set_title("orthosis share of the torque, per cycle", fontsize="medium")
        a.set_ylabel("orthosis share (%)")
        a.set_xlabel("time (s)")
        a.legend(loc="best", fontsize="small")
        a = cell(0, 1)
        per = int(result["frames_per_cycle"])
        cycles = int(result["cycles"])
        act = np.asarray(result["activation"]).reshape(cycles, per, -1)
        psi = np.asarray(result["psi"]).reshape(cycles, per, -1)
        a.plot(start, np.nanmean(act, axis=(1, 2)), label="activation")
        a.plot(start, np.nanmean(psi, axis=(1, 2)), label="ψ (fatigue)")
        a.set_title("activation and fatigue, per cycle", fontsize="medium")
        a.set_ylabel("mean over muscles (0–1)")
        a.set_xlabel("time (s)")
        a.legend(loc="best", fontsize="small")
        if fes is not None:
            f = np.asarray(fes).reshape(cycles, per, -1)
            pct = 100 * np.arange(per) / per
            last = cycles - 1
            snaps = sorted({round(q * last) for q in (0, 1 / 3, 2 / 3, 1)})
            for i, m in enumerate(muscles):
                a = cell(rows_first + i // columns, i % columns)
                for c in snaps:
                    a.plot(pct, f[c, :, i], label=f"t = {start[c]:.0f} s")
                a.set_title(f"{m} FES profile", fontsize="medium")
                a.set_ylabel(f"FES ({unit})")
                a.set_xlabel("gait cycle (%)")
                if i == 0:
                    a.legend(loc="best", fontsize="small")
    for a in cells:
        if a in used:
            a.grid(alpha=0.3)
        else:
            a.set_axis_off()
    return fig
