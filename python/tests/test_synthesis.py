"""myostim.synthesize and myostim.SynthesisCost (paper 1's strategies; docs/models.md M5)."""

from __future__ import annotations

import numpy as np
import pytest

import myostim


@pytest.fixture(scope="module")
def quad(model: myostim.KneeModel) -> dict:
    return myostim.synthesize(model, strategy="quad-tracking", n_samples=10)


def test_quad_tracking_returns_pattern_trajectory_criteria_status(quad: dict) -> None:
    assert quad["status"] == "converged"
    assert quad["iterations"] >= 1
    assert isinstance(quad["pattern"], myostim.Pattern)
    assert quad["pattern"].muscles == ["quadriceps"]
    widths = quad["pulse_width_us"]["quadriceps"]
    assert widths.shape == (10,)
    assert np.all((widths >= 0.0) & (widths <= 420.0))
    traj = quad["trajectory"]
    assert traj["t_s"].shape == quad["reference_deg"].shape
    # Tracks the repetitive reference: NRMSD below 5 %.
    assert quad["criteria"]["NRMSD_percent"] < 5.0
    assert quad["supervisor"]["refused"] == 0
    assert quad["criteria"]["R_co"].shape == traj["t_s"].shape


def test_the_pattern_reproduces_the_reported_trajectory(
    model: myostim.KneeModel, quad: dict
) -> None:
    again = model.simulate(quad["pattern"], 5.0)
    np.testing.assert_allclose(
        again["knee_flexion_deg"], quad["trajectory"]["knee_flexion_deg"], rtol=0, atol=1e-12
    )


def test_cost_matches_the_solvers_final_cost(model: myostim.KneeModel, quad: dict) -> None:
    cost = myostim.SynthesisCost(model, strategy="quad-tracking", n_samples=10)
    assert cost.n_variables == 10
    assert np.all(cost.pw_max_us == 420.0)
    # The start: the static inverse of the reference (docs/synthesis.md), within bounds.
    assert np.all((cost.initial_us >= cost.lower_us) & (cost.initial_us <= 420.0))
    # The rounded pattern's cost is within 2 % of the solver's (rounding to whole µs
    # and widths fixed off).
    c = cost(quad["pulse_width_us"]["quadriceps"])
    assert abs(c - quad["cost"]) <= 0.02 * quad["cost"], (c, quad["cost"])
    assert cost(cost.initial_us) > c


def test_tracking_co_contracts_at_first(model: myostim.KneeModel) -> None:
    # Paper 1 Fig. 3d: the quadriceps' floor (1 µs) gives more torque than the quintic
    # needs near 90°; the hamstrings balance it (docs/synthesis.md, "Co-contraction").
    r = myostim.synthesize(model, strategy="tracking")
    t, r_co = r["trajectory"]["t_s"], r["criteria"]["R_co"]
    assert r_co[t < 0.5].mean() > 0.6
    assert r_co[t >= 3.0].mean() < 0.1
    assert r["pulse_width_us"]["hamstrings"][0] >= 10.0
    assert r["polish"]["kept"] == "first"
    assert r["polish"]["polished_cost"] > 1.01 * r["polish"]["first_cost"]
    assert abs(r["cost"] - r["polish"]["first_cost"]) < 0.01 * r["cost"]
    # widths not off deliver at least 1 µs
    w = np.concatenate(list(r["pulse_width_us"].values()))
    assert np.all((w == 0.0) | (w >= 1.0))


def test_bad_requests_raise_synthesis_error(model: myostim.KneeModel) -> None:
    with pytest.raises(myostim.SynthesisError, match="duration_s = 0"):
        myostim.synthesize(model, duration_s=0.0)
    with pytest.raises(myostim.SynthesisError, match="unknown strategy 'zigzag'"):
        myostim.synthesize(model, strategy="zigzag")
    with pytest.raises(myostim.SynthesisError, match="weights"):
        myostim.synthesize(model, weights=(1.0, 2.0))
    with pytest.raises(myostim.SynthesisError, match="no movement"):
        myostim.synthesize(model, strategy="point-to-point", target_deg=90.0)
    cost = myostim.SynthesisCost(model, n_samples=4)
    with pytest.raises(myostim.SynthesisError, match="3 pulse widths given"):
        cost([1.0, 2.0, 3.0])


def test_an_unreachable_target_is_a_status(model: myostim.KneeModel) -> None:
    r = myostim.synthesize(
        model, strategy="point-to-point", target_deg=10.0, n_samples=10, max_iterations=15
    )
    assert r["status"] != "converged"
    assert r["end_conditions_met"] is False
