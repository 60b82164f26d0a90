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

from typing import Any, Mapping, Optional, Sequence

import numpy as np

__all__ = ["trajectory", "pattern", "pulses", "recording"]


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
