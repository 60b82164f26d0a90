"""`myostim.plot` for results: syntheses (from ``myostim.synthesize`` and from the CLI's
``--report`` with its ``series``) and co-actuation runs (one cycle, and under fatigue).
Each figure is checked for its axes, its lines' data and labels, and saved as a PNG."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import numpy as np
import pytest

import myostim

from conftest import REPO, myostim_cli

DATA = REPO / "data" / "gait2392_walk"


@pytest.fixture(scope="module")
def cli() -> Path:
    """The `myostim` binary (conftest.myostim_cli)."""
    return myostim_cli()


@pytest.fixture(scope="module")
def synth(model: myostim.KneeModel) -> dict:
    return myostim.synthesize(model, strategy="tracking")


@pytest.fixture(scope="module")
def reports(cli: Path, tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    d = tmp_path_factory.mktemp("reports")
    out = {}
    for s in ("tracking", "point-to-point"):
        out[s] = d / f"{s}.json"
        r = subprocess.run(
            [str(cli), "synthesize", "--strategy", s, "--out", str(d / f"{s}.pattern.json"),
             "--report", str(out[s]), "-q"],
            capture_output=True, text=True,
        )
        assert r.returncode == 0, r.stderr
    return out


def _png(fig: object, path: Path) -> None:
    fig.savefig(path)
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and data[-8:-4] == b"IEND" and len(data) > 10_000


def test_synthesis_from_the_python_result(plt: object, synth: dict, tmp_path: Path) -> None:
    import myostim.plot as mplot

    fig = mplot.synthesis(synth)
    ax = fig.axes
    assert [a.get_ylabel() for a in ax] == [
        "knee flexion (deg)", "co-contraction R_co (0–1)", "muscle torque (N·m)", "pulse width (µs)",
    ]
    tr = synth["trajectory"]
    angle, ref = ax[0].lines
    np.testing.assert_array_equal(angle.get_ydata(), tr["knee_flexion_deg"])
    np.testing.assert_array_equal(ref.get_ydata(), synth["reference_deg"])
    assert ref.get_linestyle() == "--"
    np.testing.assert_array_equal(ax[1].lines[0].get_ydata(), synth["criteria"]["R_co"])
    assert sorted(l.get_label() for l in ax[2].lines) == ["hamstrings", "quadriceps"]
    # The widths as played: each sample's width, the last held to the end.
    q = next(l for l in ax[3].lines if l.get_label() == "quadriceps")
    np.testing.assert_array_equal(q.get_ydata()[:-1], synth["pulse_width_us"]["quadriceps"])
    assert q.get_xdata()[-1] == synth["pattern"].duration_s
    c = synth["criteria"]
    title = ax[0].get_title()
    assert f"E_art {c['E_art_W']:.4g} W" in title and f"NRMSD {c['NRMSD_percent']:.4g} %" in title
    _png(fig, tmp_path / "s.png")


def test_synthesis_from_a_cli_report(plt: object, reports: dict[str, Path], tmp_path: Path) -> None:
    import myostim.plot as mplot

    rep = json.loads(reports["tracking"].read_text(encoding="utf-8"))
    s = rep["series"]
    for source in (reports["tracking"], rep):
        fig = mplot.synthesis(source)
        ax = fig.axes
        assert len(ax) == 4
        np.testing.assert_array_equal(ax[0].lines[0].get_xdata(), s["t_s"])
        np.testing.assert_array_equal(ax[0].lines[1].get_ydata(), s["reference_knee_flexion_deg"])
        np.testing.assert_array_equal(ax[1].lines[0].get_ydata(), s["R_co"])
        q = next(l for l in ax[3].lines if l.get_label() == "quadriceps")
        np.testing.assert_array_equal(q.get_ydata(), s["quadriceps_pulse_width_us"])
    assert "tracking (converged)" in ax[0].get_title()
    _png(fig, tmp_path / "r.png")
    # What is drawn is the series as written (the default knee's syntheses do not
    # co-contract, so R_co is 0 throughout: give it a shape).
    ramp = np.linspace(0.0, 1.0, len(s["t_s"]))
    fig = mplot.synthesis({**rep, "series": {**s, "R_co": list(ramp)}})
    np.testing.assert_array_equal(fig.axes[1].lines[0].get_ydata(), ramp)
    # Strategy 3 has no reference: one line in the angle's axes.
    fig = mplot.synthesis(reports["point-to-point"])
    assert [l.get_label() for l in fig.axes[0].lines] == ["knee flexion"]


def test_synthesis_comparison(plt: object, reports: dict[str, Path], synth: dict, tmp_path: Path) -> None:
    import myostim.plot as mplot

    runs = [reports["tracking"], reports["point-to-point"], synth]
    fig = mplot.synthesis_comparison(runs, labels=["CLI tracking", "CLI p2p", "Python tracking"])
    rco, bars = fig.axes
    assert [l.get_label() for l in rco.lines] == ["CLI tracking", "CLI p2p", "Python tracking"]
    assert [t.get_text() for t in bars.get_xticklabels()] == ["E_art / max", "E_mus / max", "mean R_co"]
    # Three groups of three bars; the largest of each normalised criterion is 1.
    heights = np.array([p.get_height() for p in bars.patches]).reshape(3, 3)
    assert np.allclose(heights[:, :2].max(axis=0), 1.0, atol=1e-12)
    crit = [json.loads(reports[k].read_text())["criteria"] for k in ("tracking", "point-to-point")]
    crit.append(synth["criteria"])
    assert np.allclose(heights[:, 2], [c["mean_R_co"] for c in crit], atol=1e-12)
    _png(fig, tmp_path / "c.png")
    with pytest.raises(ValueError, match="2 labels for 3"):
        mplot.synthesis_comparison(runs, labels=["a", "b"])
    with pytest.raises(ValueError, match="not a synthesis"):
        mplot.synthesis({"criteria": {}})


def test_coactuation_cycle(plt: object, tmp_path: Path) -> None:
    import myostim.plot as mplot

    r = myostim.coactuate(DATA)
    fig = mplot.coactuation(r)
    used = [a for a in fig.axes if a.axison]
    nm, nj = len(r["muscles"]), len(r["joints"])
    assert len(used) == nj + 2 * nm
    hip = used[0]
    assert hip.get_title() == "hip flexion torque (Fig. 3)"
    assert [a.get_title() for a in used[1:nj]] == ["knee torque (Fig. 3)", "ankle torque (Fig. 3)"]
    assert [l.get_label() for l in hip.lines] == ["joint moment", "muscles", "orthosis"]
    # What is drawn is the result: the moment is the muscles' plus the orthosis' torque.
    moment, muscles, orthosis = (l.get_ydata() for l in hip.lines)
    np.testing.assert_array_equal(moment, r["moment_Nm"][:, 0])
    np.testing.assert_allclose(muscles + orthosis, moment, atol=1e-6)
    act = used[nj]
    assert act.get_title() == f"{r['muscles'][0]} activation"
    np.testing.assert_array_equal(act.lines[0].get_ydata(), r["activation"][:, 0])
    fes = used[nj + nm + nm - 1]
    assert fes.get_title() == f"{r['muscles'][-1]} FES profile (Fig. 5)"
    assert fes.get_ylabel() == f"FES ({r['fes_unit']})"
    np.testing.assert_array_equal(fes.lines[0].get_ydata(), r["fes"][:, -1])
    _png(fig, tmp_path / "c.png")


def test_coactuation_fatigue(plt: object, tmp_path: Path) -> None:
    import myostim.plot as mplot

    r = myostim.coactuate(DATA, fatigue="exponential", duration_s=20.0)
    fig = mplot.coactuation(r)
    used = [a for a in fig.axes if a.axison]
    assert len(used) == 2 + len(r["muscles"])
    share, means = used[:2]
    np.testing.assert_allclose(share.lines[1].get_ydata(), 100 * r["cycle_orthosis_share"][:, 1])
    psi = next(l for l in means.lines if l.get_label() == "ψ (fatigue)")
    assert psi.get_ydata()[0] > psi.get_ydata()[-1], "fatigue lowers ψ"
    per, cycles = r["frames_per_cycle"], r["cycles"]
    prof = used[2]
    labels = [l.get_label() for l in prof.lines]
    assert labels[0] == "t = 0 s" and labels[-1] == f"t = {r['cycle_start_s'][-1]:.0f} s"
    np.testing.assert_array_equal(prof.lines[-1].get_ydata(), r["fes"][(cycles - 1) * per:, 0])
    _png(fig, tmp_path / "f.png")
