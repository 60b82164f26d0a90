"""Recordings: MCAP files written by the CLI, read with the independent `mcap` package
and with `myostim.read_recording`; and the matplotlib helpers of `myostim.plot`."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import NonSeekingReader, make_reader

import myostim

from conftest import EXAMPLE_RAMP, REPO, myostim_cli

GOLDEN = REPO / "tests" / "golden" / "supervise"


def golden_rows(name: str) -> int:
    """The number of rows (pulses or events) of a golden list, header excluded."""
    return len((GOLDEN / name).read_text(encoding="utf-8").splitlines()) - 1


N_PULSES = golden_rows("clamped_triplets.pulses.csv")
N_EVENTS = golden_rows("clamped_triplets.events.csv")


@pytest.fixture(scope="session")
def cli() -> Path:
    """The `myostim` binary (conftest.myostim_cli)."""
    return myostim_cli()


def run(cli: Path, *args: object) -> subprocess.CompletedProcess:
    r = subprocess.run([str(cli), *map(str, args)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    return r


def read_mcap(path: Path) -> tuple[dict, dict[str, list]]:
    """With the `mcap` package: the summary and, per topic, (schema, channel, message,
    decoded JSON) in file order."""
    with open(path, "rb") as f:
        reader = make_reader(f, validate_crcs=True)
        summary = reader.get_summary()
        by_topic: dict[str, list] = {}
        for schema, channel, message in reader.iter_messages():
            by_topic.setdefault(channel.topic, []).append(
                (schema, channel, message, json.loads(message.data))
            )
    # Read again front to back without the index (as a stream reader does): the same.
    with open(path, "rb") as f:
        linear = [
            (c.topic, m.log_time, m.data)
            for _, c, m in NonSeekingReader(f, validate_crcs=True).iter_messages()
        ]
    indexed = [(c.topic, m.log_time, m.data) for msgs in by_topic.values() for _, c, m, _ in msgs]
    assert sorted(linear) == sorted(indexed)
    return summary, by_topic


@pytest.fixture(scope="session")
def simulated(cli: Path, tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    d = tmp_path_factory.mktemp("sim")
    rec, out = d / "run.mcap", d / "run.csv"
    run(cli, "simulate", "--pattern", EXAMPLE_RAMP, "--duration", 5, "--out", out, "--record", rec)
    return rec, out


@pytest.fixture(scope="session")
def supervised(cli: Path, tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path, Path]:
    d = tmp_path_factory.mktemp("sup")
    rec, pulses, events = d / "sup.mcap", d / "pulses.csv", d / "events.csv"
    run(
        cli, "pattern", "supervise", GOLDEN / "clamped_triplets.json",
        "--limits", GOLDEN / "clamped_triplets.limits.toml",
        "--out", pulses, "--events", events, "--record", rec,
    )
    return rec, pulses, events


def csv_columns(path: Path) -> dict[str, list[str]]:
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    return {name: [r[i] for r in rows[1:]] for i, name in enumerate(rows[0])}


KNEE_TOPICS = ["/knee/state", "/muscle/quadriceps/state", "/muscle/hamstrings/state"]


def test_simulate_recording_read_by_the_mcap_package(simulated: tuple[Path, Path]) -> None:
    rec, _ = simulated
    summary, by_topic = read_mcap(rec)
    assert sorted(by_topic) == sorted(KNEE_TOPICS)
    # 5 s at 1 ms: 5001 rows, one message per row and channel.
    assert summary.statistics.message_count == 3 * 5001
    counts = {summary.channels[c].topic: n for c, n in summary.statistics.channel_message_counts.items()}
    assert counts == {t: 5001 for t in KNEE_TOPICS}
    for topic, msgs in by_topic.items():
        schema, channel, _, _ = msgs[0]
        assert channel.message_encoding == "json"
        assert schema.encoding == "jsonschema"
        js = json.loads(schema.data)
        assert js["type"] == "object" and js["additionalProperties"] is False
        expected = "myostim.KneeState" if topic == "/knee/state" else "myostim.MuscleState"
        assert schema.name == expected
        for _, _, m, body in msgs:
            assert set(body) == set(js["properties"]) == set(js["required"])
            # Log times are ns since the start: t_s × 1e9 exactly (whole µs).
            assert m.log_time == round(body["t_s"] * 1e6) * 1000
            assert m.publish_time == m.log_time
        assert [m.sequence for _, _, m, _ in msgs] == list(range(5001))
    meta = {m.name: m.metadata for m in _metadata(rec)}
    assert meta["myostim"]["command"] == "simulate"
    assert meta["myostim"]["time_base"] == "nanoseconds since the start of the run"


def _metadata(path: Path) -> list:
    with open(path, "rb") as f:
        return list(make_reader(f).iter_metadata())


def test_read_recording_matches_the_csv_of_the_same_run(simulated: tuple[Path, Path]) -> None:
    rec, out = simulated
    channels = myostim.read_recording(rec)
    assert sorted(channels) == sorted(KNEE_TOPICS)
    cols = csv_columns(out)
    knee = channels["/knee/state"]
    # Both are shortest round-trip decimal forms of the same f64: equal exactly.
    for field in ("t_s", "knee_flexion_deg", "knee_velocity_deg_s"):
        np.testing.assert_array_equal(knee[field], np.array(cols[field], dtype=float))
    for m in ("quadriceps", "hamstrings"):
        ch = channels[f"/muscle/{m}/state"]
        for field in ("force_N", "recruitment", "torque_N_m", "pi_c", "stiffness_N_per_m", "ce_strain"):
            np.testing.assert_array_equal(ch[field], np.array(cols[f"{m}_{field}"], dtype=float))
    assert knee["log_time_ns"].dtype == np.uint64
    np.testing.assert_array_equal(knee["log_time_ns"], np.arange(5001, dtype=np.uint64) * 1_000_000)


def test_read_recording_matches_the_mcap_package_and_python(
    simulated: tuple[Path, Path], ramp_run: dict[str, np.ndarray]
) -> None:
    rec, _ = simulated
    channels = myostim.read_recording(rec)
    _, by_topic = read_mcap(rec)
    for topic, msgs in by_topic.items():
        for field in msgs[0][3]:
            np.testing.assert_array_equal(channels[topic][field], [b[field] for *_, b in msgs])
    # The same run in Python (same code, f64): identical.
    np.testing.assert_array_equal(channels["/knee/state"]["knee_flexion_deg"], ramp_run["knee_flexion_deg"])
    np.testing.assert_array_equal(
        channels["/muscle/quadriceps/state"]["force_N"], ramp_run["quadriceps_force_N"]
    )


def test_supervise_recording_has_every_pulse_and_event(supervised: tuple[Path, Path, Path]) -> None:
    rec, pulses_csv, events_csv = supervised
    summary, by_topic = read_mcap(rec)
    pulses, events = csv_columns(pulses_csv), csv_columns(events_csv)
    assert sorted(by_topic) == ["/safety/events", "/stim/pulses"]
    assert len(by_topic["/stim/pulses"]) == len(pulses["t_us"]) == N_PULSES
    assert len(by_topic["/safety/events"]) == len(events["t_us"]) == N_EVENTS
    assert summary.statistics.message_count == N_PULSES + N_EVENTS
    assert by_topic["/stim/pulses"][0][0].name == "myostim.StimPulse"
    assert by_topic["/safety/events"][0][0].name == "myostim.SafetyEvent"
    ch = myostim.read_recording(rec)
    p = ch["/stim/pulses"]
    np.testing.assert_array_equal(p["t_us"], np.array(pulses["t_us"], dtype=float))
    np.testing.assert_array_equal(p["log_time_ns"], np.array(pulses["t_us"], dtype=np.uint64) * 1000)
    np.testing.assert_array_equal(p["phase_width_us"], np.array(pulses["phase_width_us"], dtype=float))
    np.testing.assert_allclose(p["amplitude_mA"], np.array(pulses["amplitude_mA"], dtype=float), rtol=0, atol=1e-12)
    np.testing.assert_allclose(p["charge_nC"], np.array(pulses["charge_nC"], dtype=float), rtol=0, atol=1e-9)
    assert p["muscle"].dtype.kind == "U"
    assert set(p["muscle"]) <= {"quadriceps", "hamstrings"}
    e = ch["/safety/events"]
    assert list(e["event"]) == events["event"]
    chan = np.array([float(c) if c else np.nan for c in events["channel"]])
    np.testing.assert_array_equal(e["channel"], chan)


def test_synthesize_recording_read_by_the_mcap_package(cli: Path, tmp_path: Path) -> None:
    rec, report = tmp_path / "synth.mcap", tmp_path / "synth.report.json"
    run(
        cli, "synthesize", "--quiet", "--strategy", "tracking", "--samples", 10,
        "--out", tmp_path / "p.json", "--report", report, "--record", rec,
    )
    r = json.loads(report.read_text())
    summary, by_topic = read_mcap(rec)
    assert sorted(by_topic) == sorted(["/synthesis/iterations", "/stim/pulses", *KNEE_TOPICS])
    it = by_topic["/synthesis/iterations"]
    assert it[0][0].name == "myostim.SynthesisIteration"
    assert it[0][0].encoding == "jsonschema" and it[0][1].message_encoding == "json"
    assert len(it) == len(r["history"])
    for (_, _, _, body), h in zip(it, r["history"]):
        assert body["iteration"] == h["iteration"]
        assert body["cost"] == pytest.approx(h["cost"], rel=1e-12)
        assert body["trust_radius"] == pytest.approx(h["radius"], rel=1e-12)
        assert body["accepted"] == int(h["accepted"])
    assert len(by_topic["/stim/pulses"]) == r["supervisor"]["pulses"]
    assert all(len(by_topic[t]) == 5001 for t in KNEE_TOPICS)
    assert summary.statistics.message_count == len(it) + r["supervisor"]["pulses"] + 3 * 5001
    ch = myostim.read_recording(rec)
    np.testing.assert_allclose(
        ch["/synthesis/iterations"]["cost"], [h["cost"] for h in r["history"]], rtol=1e-12
    )


def test_coactuate_recording_read_by_the_mcap_package(cli: Path, tmp_path: Path) -> None:
    rec, out = tmp_path / "coact.mcap", tmp_path / "co"
    run(cli, "coactuate", "--quiet", "--data", REPO / "data" / "gait2392_walk", "--out", out, "--record", rec)
    act = csv_columns(out / "activations.csv")
    muscles = list(act)[3:]
    summary, by_topic = read_mcap(rec)
    assert sorted(by_topic) == sorted(["/coactuation/frame", *[f"/muscle/{m}/state" for m in muscles]])
    frames = by_topic["/coactuation/frame"]
    assert frames[0][0].name == "myostim.CoactuationFrame"
    assert len(frames) == len(act["t_s"]) == 101
    assert summary.statistics.message_count == 101 * (1 + len(muscles))
    for k, (_, _, m, body) in enumerate(frames):
        assert body["status_code"] == int(float(act["status"][k]))
        for name in muscles:
            want = act[name][k]
            if want == "":
                assert body[f"{name}_activation"] is None
            else:
                assert body[f"{name}_activation"] == pytest.approx(float(want), rel=1e-12, abs=1e-300)
    states = by_topic[f"/muscle/{muscles[0]}/state"]
    assert states[0][0].name == "myostim.MuscleState"
    assert set(states[0][3]) == {"t_s", "activation", "force_N", "stimulus_mA", "excitation"}
    ch = myostim.read_recording(rec)
    assert ch["/coactuation/frame"]["log_time_ns"][0] == 0


def test_recording_info(supervised: tuple[Path, Path, Path], cli: Path) -> None:
    rec = supervised[0]
    info = myostim.recording_info(rec)
    assert info["messages"] == N_PULSES + N_EVENTS
    assert [c["topic"] for c in info["channels"]] == ["/stim/pulses", "/safety/events"]
    assert info["metadata"]["command"] == "pattern supervise"
    assert json.loads(run(cli, "record", "info", rec, "--json").stdout) == info


def test_read_recording_errors(tmp_path: Path, simulated: tuple[Path, Path]) -> None:
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(b"not an mcap file at all")
    with pytest.raises(myostim.RecordingError, match=r"recording .*bad\.mcap: not an MCAP file"):
        myostim.read_recording(bad)
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(simulated[0].read_bytes()[:-100])
    with pytest.raises(myostim.RecordingError, match=r"cut\.mcap"):
        myostim.read_recording(cut)
    with pytest.raises(myostim.FileError, match=r"missing\.mcap"):
        myostim.read_recording(tmp_path / "missing.mcap")


# --------------------------------------------------------------------------------------
# myostim.plot (matplotlib)
# --------------------------------------------------------------------------------------


def _png_ok(path: Path) -> None:
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000


def test_plot_helpers_draw(plt: object, tmp_path: Path, ramp: myostim.Pattern,
                           ramp_run: dict[str, np.ndarray], supervised: tuple[Path, Path, Path]) -> None:
    import myostim.plot as mplot

    ref = np.full_like(ramp_run["t_s"], 40.0)
    fig = mplot.trajectory(ramp_run, reference=ref)
    ax = fig.axes
    assert len(ax) == 3
    np.testing.assert_array_equal(ax[0].lines[0].get_ydata(), ramp_run["knee_flexion_deg"])
    assert [l.get_label() for l in ax[0].lines] == ["knee flexion", "reference"]
    assert sorted(l.get_label() for l in ax[1].lines) == ["hamstrings", "quadriceps"]
    fig.savefig(tmp_path / "t.png")
    _png_ok(tmp_path / "t.png")

    fig = mplot.pattern(ramp)
    (line,) = fig.axes[0].lines
    assert line.get_ydata().max() == 420.0
    fig.savefig(tmp_path / "p.png")
    _png_ok(tmp_path / "p.png")

    pulses = myostim.read_recording(supervised[0])["/stim/pulses"]
    fig = mplot.pulses(pulses)
    assert sum(len(l.get_xdata()) for l in fig.axes[0].lines) == N_PULSES
    fig.savefig(tmp_path / "s.png")
    _png_ok(tmp_path / "s.png")

    knee = myostim.read_recording(supervised[0])["/safety/events"]
    with pytest.raises(KeyError, match="no field 'nope'"):
        mplot.recording(knee, ["nope"])


def test_plot_without_matplotlib_says_so(monkeypatch: pytest.MonkeyPatch, ramp: myostim.Pattern) -> None:
    import myostim.plot as mplot

    monkeypatch.setitem(sys.modules, "matplotlib", None)
    monkeypatch.setitem(sys.modules, "matplotlib.pyplot", None)
    with pytest.raises(ImportError, match=r"myostim\.plot needs matplotlib.*pip install matplotlib"):
        mplot.pattern(ramp)


FIRMWARE_LOGS = REPO / "host-cli" / "tests" / "data" / "firmware"


def test_a_converted_firmware_log_has_the_host_recordings_bytes(cli: Path, tmp_path: Path) -> None:
    """`record convert-firmware` on a QEMU log and `pattern supervise --record` on the
    same device bytes: read with the `mcap` package, the same schemas and the same
    message bytes at the same log times."""
    name = "clamped_triplets"
    bins = tmp_path / f"{name}.bin"
    run(cli, "pattern", "encode", GOLDEN / f"{name}.json",
        "--limits", GOLDEN / f"{name}.limits.toml", "--out", bins)
    host, fw = tmp_path / "host.mcap", tmp_path / "fw.mcap"
    run(cli, "pattern", "supervise", bins, "--out", tmp_path / "p.csv", "--record", host)
    run(cli, "record", "convert-firmware", FIRMWARE_LOGS / f"{name}.log",
        "--pattern", bins, "--out", fw)
    _, h = read_mcap(host)
    _, f = read_mcap(fw)
    assert sorted(h) == sorted(f) == ["/safety/events", "/stim/pulses"]
    for topic in h:
        assert len(f[topic]) == len(h[topic]) > 0
        for (hs, hc, hm, _), (fs, fc, fm, _) in zip(h[topic], f[topic]):
            assert (fs.name, fs.encoding, fs.data) == (hs.name, hs.encoding, hs.data)
            assert fc.message_encoding == hc.message_encoding == "json"
            assert (fm.log_time, fm.publish_time, fm.data) == (hm.log_time, hm.publish_time, hm.data)
    info = myostim.recording_info(fw)
    assert info["metadata"]["command"] == "record convert-firmware"
    assert info["metadata"]["firmware_exit_status"] == "0"
    # The pulses as numpy arrays: each phase's charge is width × amplitude.
    p = myostim.read_recording(fw)["/stim/pulses"]
    np.testing.assert_allclose(p["charge_nC"], p["phase_width_us"] * p["amplitude_mA"], rtol=1e-12)
