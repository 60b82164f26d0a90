"""``myostim.Device`` against the simulated device (the firmware's link code on a
pseudo-terminal): each golden pattern's delivered pulses and events are exactly
``supervise``'s; the emergency stop latches and is acknowledged; without heartbeats the
watchdog ends the run; refusals raise ``DeviceError`` with the device's reason."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import myostim

REPO = Path(__file__).resolve().parents[2]
GOLDEN = REPO / "tests" / "golden" / "supervise"
CASES = sorted(GOLDEN.glob("*.json"))


def device_limits(case: Path) -> myostim.Limits | None:
    path = case.with_suffix(".limits.toml")
    return myostim.Limits.load(path) if path.exists() else None


@pytest.mark.parametrize("case", CASES, ids=lambda p: p.stem)
def test_a_golden_pattern_over_the_link_is_what_supervise_gives(case: Path):
    pattern = myostim.Pattern.load(case)
    embedded = device_limits(case)
    # The device plays within its own (default) limits tightened by those embedded.
    limits = myostim.Limits.default()
    if embedded is not None:
        limits = limits.tighten(embedded)
    want = myostim.supervise(pattern, limits)
    with myostim.Device.sim() as d:
        assert d.info()["protocol"] == 1
        committed = d.upload(pattern, embedded)
        assert committed["channels"] == len(pattern.muscles)
        d.start()
        got = d.telemetry(timeout_s=15.0)
    assert got["ended"] is not None and got["ended"][0] == "Finished", got["ended"]
    assert got["lost"] == 0
    assert len(got["pulses"]["t_us"]) > 10
    for part in ("pulses", "events"):
        assert set(got[part]) == set(want[part])
        for k, v in want[part].items():
            np.testing.assert_array_equal(got[part][k], v, err_msg=f"{case.stem} {part}.{k}")


def test_the_emergency_stop_latches_until_rearmed():
    pattern = myostim.Pattern.load(GOLDEN / "quadriceps_ramp_20hz.json")
    with myostim.Device.sim() as d:
        d.upload(pattern)
        d.start()
        d.telemetry(timeout_s=0.3)
        latency = d.estop()
        assert 0.0 < latency < 0.05
        t = d.telemetry(timeout_s=1.0)
        assert t["ended"][0] == "EmergencyStop"
        stop_at = t["ended"][1]
        assert np.all(t["pulses"]["t_us"] < stop_at)
        assert "emergency_stop" in list(t["events"]["reason"])
        with pytest.raises(myostim.DeviceError, match="emergency stop is latched"):
            d.start()
        d.rearm()
        d.start()
        d.stop()


def test_without_heartbeats_the_watchdog_ends_the_run():
    pattern = myostim.Pattern.load(GOLDEN / "quadriceps_ramp_20hz.json")
    with myostim.Device.sim(auto_heartbeat=False) as d:
        d.upload(pattern)
        d.start()
        t = d.telemetry(timeout_s=3.0)
        assert t["ended"] is not None and t["ended"][0] == "Watchdog"
        assert 1_000_000 < t["ended"][1] <= 1_002_000
        with pytest.raises(myostim.DeviceError, match="watchdog has tripped"):
            d.start()


def test_a_corrupted_upload_is_refused_with_its_reason():
    pattern = myostim.Pattern.load(GOLDEN / "quadriceps_ramp_20hz.json")
    data = bytearray(pattern.encode())
    data[len(data) // 2] ^= 0x10
    with myostim.Device.sim() as d:
        with pytest.raises(myostim.DeviceError, match="bad CRC"):
            d.upload(bytes(data))
        with pytest.raises(myostim.DeviceError, match="no pattern committed"):
            d.start()
        with pytest.raises(myostim.DeviceError, match="timeout_s"):
            d.telemetry(timeout_s=-1.0)
