"""Identification from Python: a simulated protocol identified back, and the errors."""

from __future__ import annotations

from pathlib import Path

import pytest

import myostim


@pytest.fixture(scope="module")
def subject() -> myostim.KneeModel:
    """The default model with its quadriceps Fcm at 280 N and b at 0.5."""
    base = myostim.KneeModel.default()
    return base.with_param("quadriceps.max_isometric_force_N", 280.0).with_param(
        "quadriceps.force_length_shape_b", 0.5
    )


def test_a_noise_free_protocol_is_identified_within_1_percent(
    tmp_path: Path, subject: myostim.KneeModel
) -> None:
    myostim.simulate_protocol(subject, tmp_path / "proto")
    fitted, report = myostim.identify("all", tmp_path / "proto")
    for name in (
        "quadriceps.max_isometric_force_N",
        "quadriceps.force_length_shape_b",
        "joint.inertia_kg_m2",
        "quadriceps.recruitment_inflexion_c3",
    ):
        truth = subject.get(name)
        assert abs(fitted.get(name) - truth) < 0.01 * truth, name
    assert [s["step"] for s in report["steps"]][:2] == ["geometry", "passive"]
    assert all(s["nrmsd_percent"] < 0.05 for s in report["steps"])
    assert report["model"]["quadriceps.max_isometric_force_N"] == fitted.get(
        "quadriceps.max_isometric_force_N"
    )


def test_the_fcm_update_recovers_the_later_session(
    tmp_path: Path, subject: myostim.KneeModel
) -> None:
    myostim.simulate_protocol(
        subject, tmp_path, noise="realistic", seed=2, later_fcm_factor=0.6
    )
    session1, _ = myostim.identify("all", tmp_path)
    updated, report = myostim.identify("fcm-update", tmp_path, session1)
    step = report["steps"][0]
    assert abs(updated.get("quadriceps.max_isometric_force_N") - 168.0) < 0.06 * 168.0
    assert step["nrmsd_before_percent"] > 5 * step["nrmsd_percent"]


def test_bad_data_raise_named_errors(tmp_path: Path) -> None:
    myostim.simulate_protocol(myostim.KneeModel.default(), tmp_path, noise={"angle_deg": 0.5})
    csv = tmp_path / "recruitment.csv"
    good = csv.read_text()
    lines = good.splitlines()
    lines[3] = lines[3].replace(",20,", ",twenty,", 1)
    csv.write_text("\n".join(lines))
    with pytest.raises(myostim.TableError, match=r"line 4, column 3 \('frequency_Hz'\)"):
        myostim.identify("recruitment", tmp_path)
    csv.write_text(good)
    (tmp_path / "dynamic_repeat.csv").unlink()
    with pytest.raises(myostim.IdentificationError, match="dynamic_repeat.csv"):
        myostim.identify("fcm-update", tmp_path)
    with pytest.raises(myostim.IdentificationError, match="no step 'everything'"):
        myostim.identify("everything", tmp_path)
    with pytest.raises(ValueError, match="unknown level"):
        myostim.simulate_protocol(myostim.KneeModel.default(), tmp_path, noise={"gyro": 1.0})
