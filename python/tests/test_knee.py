"""KneeModel: parameters, TOML form, errors, and the behaviour of the default model."""

from __future__ import annotations

import doctest
import math
import re
import tomllib

import numpy as np
import pytest

import myostim

MUSCLES = ("quadriceps", "hamstrings")
PER_MUSCLE = ("force_N", "recruitment", "torque_N_m", "pi_c", "stiffness_N_per_m", "ce_strain")
COLUMNS = {"t_s", "knee_flexion_deg", "knee_velocity_deg_s"} | {
    f"{m}_{c}" for m in MUSCLES for c in PER_MUSCLE
}


def single(muscle: str, duration_s: float, pw: float, amp: float = 40.0, hz: float = 20.0):
    return myostim.Pattern(
        duration_s,
        {muscle: {"t_s": [0.0], "pulse_width_us": pw, "amplitude_mA": amp, "frequency_Hz": hz}},
    )


# --------------------------------------------------------------------------------------
# The errors
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "cls",
    [myostim.ModelError, myostim.PatternError, myostim.SimulationError, myostim.FileError],
)
def test_every_error_subclasses_myostim_error(cls):
    assert issubclass(cls, myostim.MyostimError)
    assert issubclass(myostim.MyostimError, Exception)
    assert cls is not myostim.MyostimError


def test_errors_are_distinct_classes():
    classes = [myostim.ModelError, myostim.PatternError, myostim.SimulationError, myostim.FileError]
    for a in classes:
        for b in classes:
            assert issubclass(a, b) == (a is b)


def test_module_exports():
    assert set(myostim.__all__) <= set(dir(myostim))
    assert myostim.PULSE_WIDTH_CEILING_US == 420.0
    assert re.fullmatch(r"\d+\.\d+\.\d+.*", myostim.__version__)


def test_module_docstring_doctest_runs():
    examples = myostim.__doc__.count(">>> ")
    assert examples >= 4, "the module docstring lost its example"
    result = doctest.testmod(myostim, verbose=False, report=False)
    assert result.attempted >= examples
    assert result.failed == 0


# --------------------------------------------------------------------------------------
# Parameters and the TOML form
# --------------------------------------------------------------------------------------


def test_default_equals_default_and_repr(model):
    assert myostim.KneeModel.default() == model
    assert not (myostim.KneeModel.default() != model)
    r = repr(model)
    assert "330" in r and "250" in r and "0.34" in r


def test_toml_round_trip_is_exact(model):
    text = model.to_toml()
    again = myostim.KneeModel.from_toml(text)
    assert again == model
    assert again.to_toml() == text
    for name in myostim.KneeModel.param_names():
        assert again.get(name) == model.get(name), name


def test_toml_round_trip_of_changed_model_is_exact(model):
    # A value with no short decimal form must come back bit for bit.
    changed = model.with_param("joint.damping_N_m_s_per_rad", 0.1 + 0.2).with_param(
        "hamstrings.moment_arm_m", math.pi / 100
    )
    again = myostim.KneeModel.from_toml(changed.to_toml())
    assert again == changed
    assert again.get("joint.damping_N_m_s_per_rad") == 0.1 + 0.2
    assert again.get("hamstrings.moment_arm_m") == math.pi / 100
    assert again != model


def test_toml_text_is_valid_toml_with_every_parameter(model):
    table = tomllib.loads(model.to_toml())
    assert set(table) == {"joint", "quadriceps", "hamstrings"}
    flat = {f"{g}.{k}": v for g, t in table.items() for k, v in t.items()}
    assert set(flat) == set(myostim.KneeModel.param_names())
    for name, value in flat.items():
        assert model.get(name) == value, name
    assert "max_isometric_force_N = 330.0" in model.to_toml()


def test_param_names():
    names = myostim.KneeModel.param_names()
    assert len(names) == 36
    assert len(set(names)) == 36
    groups = [n.split(".", 1)[0] for n in names]
    assert groups.count("joint") == 4
    assert groups.count("quadriceps") == 16
    assert groups.count("hamstrings") == 16
    assert all(re.fullmatch(r"(joint|quadriceps|hamstrings)\.[A-Za-z0-9_]+", n) for n in names)
    # The two muscles have the same keys.
    q = {n.split(".", 1)[1] for n in names if n.startswith("quadriceps.")}
    h = {n.split(".", 1)[1] for n in names if n.startswith("hamstrings.")}
    assert q == h
    assert "quadriceps.max_isometric_force_N" in names


@pytest.mark.parametrize(
    "name, value",
    [
        ("joint.inertia_kg_m2", 0.34),
        ("joint.damping_N_m_s_per_rad", 1.0),
        ("joint.static_torque_N_m", 11.5),
        ("joint.rest_angle_rad", math.pi / 2),
        ("quadriceps.max_isometric_force_N", 330.0),
        ("quadriceps.moment_arm_m", 0.045),
        ("quadriceps.recruitment_plateau_c1", 0.95),
        ("quadriceps.pulse_width_max_us", 420.0),
        ("quadriceps.length_at_extension_m", 0.40),
        ("hamstrings.max_isometric_force_N", 250.0),
        ("hamstrings.moment_arm_m", 0.03),
        ("hamstrings.recruitment_plateau_c1", 0.9),
        ("hamstrings.ce_rest_length_m", 0.10),
    ],
)
def test_default_values(model, name, value):
    # Exact: these are written as literals in knee.rs.
    assert model.get(name) == value


def test_default_rest_lengths_put_the_optimum_where_documented(model):
    # Quadriceps CE optimum at 60° of flexion, hamstrings at 90° (knee.rs), 1e-12 m.
    q = model.get("quadriceps.length_at_extension_m") + model.get(
        "quadriceps.moment_arm_m"
    ) * math.radians(60.0)
    h = model.get("hamstrings.length_at_extension_m") - model.get(
        "hamstrings.moment_arm_m"
    ) * math.radians(90.0)
    assert model.get("quadriceps.mtu_rest_length_m") == pytest.approx(q, abs=1e-12)
    assert model.get("hamstrings.mtu_rest_length_m") == pytest.approx(h, abs=1e-12)


def test_every_parameter_is_readable_and_settable(model):
    for name in myostim.KneeModel.param_names():
        v = model.get(name)
        assert isinstance(v, float) and math.isfinite(v), name
        # Setting a parameter to its own value gives an equal model.
        assert model.with_param(name, v) == model, name


def test_with_param_returns_a_changed_copy(model):
    changed = model.with_param("quadriceps.max_isometric_force_N", 400.0)
    assert changed.get("quadriceps.max_isometric_force_N") == 400.0
    assert model.get("quadriceps.max_isometric_force_N") == 330.0  # unchanged
    assert changed != model
    # Only that parameter changed.
    for name in myostim.KneeModel.param_names():
        if name != "quadriceps.max_isometric_force_N":
            assert changed.get(name) == model.get(name), name


def test_with_param_changes_the_simulation(model, ramp, ramp_run):
    stronger = model.with_param("quadriceps.max_isometric_force_N", 400.0)
    run = stronger.simulate(ramp, 5.0)
    # A stronger quadriceps extends the knee further (by more than 1°).
    assert run["knee_flexion_deg"].min() < ramp_run["knee_flexion_deg"].min() - 1.0


@pytest.mark.parametrize(
    "name, value, range_text",
    [
        ("quadriceps.max_isometric_force_N", -1.0, "(0, 10000]"),
        ("quadriceps.max_isometric_force_N", math.nan, "(0, 10000]"),
        ("quadriceps.max_isometric_force_N", 0.0, "(0, 10000]"),
        ("quadriceps.max_isometric_force_N", 10000.5, "(0, 10000]"),
        ("quadriceps.max_isometric_force_N", math.inf, "(0, 10000]"),
        ("hamstrings.moment_arm_m", -0.03, "(0, 0.2]"),
        ("joint.inertia_kg_m2", -1.0, "(0, 10]"),
        ("joint.rest_angle_rad", 4.0, f"[0, {math.pi}]"),
        ("joint.damping_N_m_s_per_rad", math.nan, "[0, 100]"),
        ("quadriceps.pulse_width_max_us", 500.0, "(0, 420]"),
        ("hamstrings.pulse_width_max_us", -5.0, "(0, 420]"),
    ],
)
def test_with_param_refuses_out_of_range(model, name, value, range_text):
    with pytest.raises(myostim.ModelError) as err:
        model.with_param(name, value)
    msg = str(err.value)
    assert name in msg
    assert range_text in msg
    shown = "NaN" if math.isnan(value) else ("inf" if math.isinf(value) else f"{value:g}")
    assert f"{name} = {shown}" in msg


@pytest.mark.parametrize(
    "name, value",
    [
        ("quadriceps.max_isometric_force_N", 10000.0),  # upper bound is inclusive
        ("quadriceps.pulse_width_max_us", 420.0),
        ("joint.damping_N_m_s_per_rad", 0.0),  # lower bound is inclusive
        ("joint.rest_angle_rad", 0.0),
    ],
)
def test_with_param_accepts_the_bounds(model, name, value):
    assert model.with_param(name, value).get(name) == value


@pytest.mark.parametrize("name", ["joint.mass_kg", "femur.length_m", "nodot"])
def test_unknown_parameter_is_a_model_error_naming_it(model, name):
    with pytest.raises(myostim.ModelError, match=re.escape(f"'{name}'")):
        model.get(name)
    with pytest.raises(myostim.ModelError, match=re.escape(f"'{name}'")):
        model.with_param(name, 1.0)


def test_from_toml_unknown_key_names_it(model):
    text = model.to_toml().replace("[joint]\n", "[joint]\nmass_kg = 4.5\n")
    with pytest.raises(myostim.ModelError, match="mass_kg"):
        myostim.KneeModel.from_toml(text)


def test_from_toml_unknown_table_names_it(model):
    text = model.to_toml() + "\n[femur]\nlength_m = 0.45\n"
    with pytest.raises(myostim.ModelError, match="femur"):
        myostim.KneeModel.from_toml(text)


def test_from_toml_missing_key_names_it(model):
    text = model.to_toml().replace("inertia_kg_m2 = 0.34\n", "")
    assert text != model.to_toml()
    with pytest.raises(myostim.ModelError, match="inertia_kg_m2"):
        myostim.KneeModel.from_toml(text)


def test_from_toml_missing_table_names_it(model):
    text = model.to_toml()
    start = text.index("[hamstrings]")
    end = text.index("[", start + 1) if "[" in text[start + 1 :] else len(text)
    with pytest.raises(myostim.ModelError, match="hamstrings"):
        myostim.KneeModel.from_toml(text[:start] + text[end:])


def test_from_toml_out_of_range_value_names_field_and_range(model):
    text = model.to_toml().replace(
        "max_isometric_force_N = 330.0", "max_isometric_force_N = nan", 1
    )
    with pytest.raises(myostim.ModelError) as err:
        myostim.KneeModel.from_toml(text)
    assert "quadriceps.max_isometric_force_N = NaN" in str(err.value)
    assert "(0, 10000]" in str(err.value)


@pytest.mark.parametrize("text", ["", "not toml [[", "[joint]\ninertia_kg_m2 = 'heavy'\n"])
def test_from_toml_malformed_is_a_model_error(text):
    with pytest.raises(myostim.ModelError):
        myostim.KneeModel.from_toml(text)


def test_load_and_save_through_a_file(model, tmp_path):
    changed = model.with_param("joint.static_torque_N_m", 12.25)
    path = tmp_path / "subject.toml"
    path.write_text(changed.to_toml(), encoding="utf-8")
    assert myostim.KneeModel.load(path) == changed
    assert myostim.KneeModel.load(str(path)) == changed


def test_load_nonexistent_path_is_a_file_error(tmp_path):
    missing = tmp_path / "nope" / "model.toml"
    with pytest.raises(myostim.FileError, match=re.escape(str(missing))):
        myostim.KneeModel.load(missing)
    # FileError is a MyostimError, and not a ModelError.
    with pytest.raises(myostim.MyostimError) as err:
        myostim.KneeModel.load(str(missing))
    assert not isinstance(err.value, myostim.ModelError)


def test_load_invalid_file_is_a_model_error_naming_the_file(model, tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text(model.to_toml().replace("[joint]\n", "[joint]\nmass_kg = 4.5\n"))
    with pytest.raises(myostim.ModelError) as err:
        myostim.KneeModel.load(path)
    assert str(path) in str(err.value) and "mass_kg" in str(err.value)


# --------------------------------------------------------------------------------------
# simulate: output form and options
# --------------------------------------------------------------------------------------


def test_simulate_columns(ramp_run):
    assert set(ramp_run) == COLUMNS
    n = len(ramp_run["t_s"])
    for name, col in ramp_run.items():
        assert isinstance(col, np.ndarray), name
        assert col.dtype == np.float64, name
        assert col.ndim == 1 and col.shape == (n,), name
    # 5 s at 1 ms: the initial row plus one per step.
    assert n == 5001
    t = ramp_run["t_s"]
    assert t[0] == 0.0
    assert t[-1] == pytest.approx(5.0, abs=1e-12)
    np.testing.assert_allclose(np.diff(t), 1e-3, rtol=0, atol=1e-12)


def test_simulate_starts_at_rest(ramp_run):
    first = {k: v[0] for k, v in ramp_run.items()}
    assert first["knee_flexion_deg"] == pytest.approx(90.0, abs=1e-12)
    assert first["knee_velocity_deg_s"] == 0.0
    for m in MUSCLES:
        assert first[f"{m}_force_N"] == 0.0
        assert first[f"{m}_torque_N_m"] == 0.0


def test_torque_is_force_times_moment_arm(model, ramp_run, hamstrings_run):
    for run in (ramp_run, hamstrings_run):
        for m in MUSCLES:
            arm = model.get(f"{m}.moment_arm_m")
            np.testing.assert_allclose(
                run[f"{m}_torque_N_m"], run[f"{m}_force_N"] * arm, rtol=1e-12, atol=1e-12
            )


def test_commanded_recruitment_follows_eq3(model, ramp_run, at):
    # α(PW) = c1 / (1 + exp(c2·(c3 − PW/PWmax))), relative tolerance 1e-12.
    c1 = model.get("quadriceps.recruitment_plateau_c1")
    c2 = model.get("quadriceps.recruitment_slope_c2")
    c3 = model.get("quadriceps.recruitment_inflexion_c3")
    pw_max = model.get("quadriceps.pulse_width_max_us")
    for t_s, pw in [(0.05, 42.0), (0.55, 252.0), (0.95, 420.0), (2.0, 420.0)]:
        expected = c1 / (1.0 + math.exp(c2 * (c3 - pw / pw_max)))
        assert at(ramp_run, "quadriceps_recruitment", t_s) == pytest.approx(expected, rel=1e-12)
    # No pulses (PW 0 after 3 s): no recruitment commanded.
    assert at(ramp_run, "quadriceps_recruitment", 3.5) == 0.0
    # The unstimulated muscle is never recruited.
    assert np.all(ramp_run["hamstrings_recruitment"] == 0.0)


def test_pi_c_over_a_pulse_period(ramp_run, at):
    # τc = τr = 20 ms at 20 Hz: Πc is 1 for 20 ms after a pulse, falls linearly to 0 at
    # 40 ms, and stays 0 until the next pulse at 50 ms (tolerance 1e-9).
    assert at(ramp_run, "quadriceps_pi_c", 1.010) == pytest.approx(1.0, abs=1e-9)
    assert at(ramp_run, "quadriceps_pi_c", 1.030) == pytest.approx(0.5, abs=1e-9)
    assert at(ramp_run, "quadriceps_pi_c", 1.045) == pytest.approx(0.0, abs=1e-9)
    assert at(ramp_run, "quadriceps_pi_c", 1.051) == pytest.approx(1.0, abs=1e-9)


def test_output_every(model, ramp, ramp_run):
    every10 = model.simulate(ramp, 5.0, output_every=10)
    n_full = len(ramp_run["t_s"])
    assert len(every10["t_s"]) == 501
    assert len(every10["t_s"]) == pytest.approx(n_full / 10, abs=1)
    # The kept rows are the full run's rows, exactly (same computation).
    for name in COLUMNS:
        np.testing.assert_array_equal(every10[name], ramp_run[name][::10], err_msg=name)


def test_output_every_keeps_first_and_last_rows(model, ramp, ramp_run):
    every7 = model.simulate(ramp, 5.0, output_every=7)
    assert len(every7["t_s"]) == 5000 // 7 + 2
    assert every7["t_s"][0] == 0.0
    assert every7["t_s"][-1] == ramp_run["t_s"][-1]
    assert every7["knee_flexion_deg"][-1] == ramp_run["knee_flexion_deg"][-1]
    coarse = model.simulate(ramp, 5.0, output_every=100_000)
    np.testing.assert_array_equal(coarse["t_s"], [0.0, ramp_run["t_s"][-1]])


def test_simulate_is_deterministic(model, ramp, ramp_run):
    again = model.simulate(ramp, 5.0)
    for name in COLUMNS:
        np.testing.assert_array_equal(again[name], ramp_run[name], err_msg=name)


@pytest.mark.parametrize("step_us, tolerance_deg", [(500, 0.05), (2000, 0.05), (20000, 0.5)])
def test_step_changes_the_result_only_slightly(model, ramp, ramp_run, step_us, tolerance_deg):
    run = model.simulate(ramp, 5.0, step_us=step_us)
    t, a = run["t_s"], run["knee_flexion_deg"]
    assert len(t) == 5_000_000 // step_us + 1
    ref = ramp_run["knee_flexion_deg"]
    if step_us <= 1000:
        # On the instants common to both runs.
        diff = np.abs(a[:: 1000 // step_us] - ref)
    else:
        # The coarser run, linearly interpolated onto the 1 ms grid.
        diff = np.abs(np.interp(ramp_run["t_s"], t, a) - ref)
    assert diff.max() < tolerance_deg


def test_step_not_dividing_the_duration(model, ramp):
    run = model.simulate(ramp, 5.0, step_us=700)
    t = run["t_s"]
    assert len(t) == 5_000_000 // 700 + 2  # the last step is shortened to end at 5 s
    assert t[-1] == pytest.approx(5.0, abs=1e-12)
    assert t[-2] == pytest.approx(7142 * 700e-6, abs=1e-12)


def test_f32_agrees_with_f64(model, ramp, ramp_run):
    run32 = model.simulate(ramp, 5.0, precision="f32")
    assert set(run32) == COLUMNS
    assert all(v.dtype == np.float64 for v in run32.values())
    np.testing.assert_array_equal(run32["t_s"], ramp_run["t_s"])
    diff = np.abs(run32["knee_flexion_deg"] - ramp_run["knee_flexion_deg"])
    assert diff.max() < 0.05
    # And it is really computed in f32 (not the f64 run again).
    assert diff.max() > 0.0
    # Forces within 0.5 N of the f64 run's (peak ≈ 216 N).
    np.testing.assert_allclose(
        run32["quadriceps_force_N"], ramp_run["quadriceps_force_N"], rtol=0, atol=0.5
    )


def test_explicit_f64_is_the_default(model, ramp, ramp_run):
    run = model.simulate(ramp, 5.0, precision="f64")
    np.testing.assert_array_equal(run["knee_flexion_deg"], ramp_run["knee_flexion_deg"])


@pytest.mark.parametrize("precision", ["f64x", "F64", "f16", ""])
def test_unknown_precision_is_a_value_error(model, ramp, precision):
    with pytest.raises(ValueError, match="expected 'f64' or 'f32'"):
        model.simulate(ramp, 5.0, precision=precision)


def test_shorter_duration_than_the_pattern(model, ramp, ramp_run):
    run = model.simulate(ramp, 2.0)
    assert len(run["t_s"]) == 2001
    assert run["t_s"][-1] == pytest.approx(2.0, abs=1e-12)
    np.testing.assert_array_equal(run["knee_flexion_deg"], ramp_run["knee_flexion_deg"][:2001])


def test_initial_angle(model):
    rest = single("quadriceps", 5.0, pw=0.0, amp=0.0, hz=0.0)
    run = model.simulate(rest, 5.0, initial_angle_deg=45.0)
    a = run["knee_flexion_deg"]
    assert a[0] == pytest.approx(45.0, abs=1e-12)
    # Released at 45°, the shank swings past the vertical (ζ ≈ 0.25) ...
    assert a.max() > 95.0
    # ... and settles back at the rest angle within 0.5° after 5 s.
    assert a[-1] == pytest.approx(90.0, abs=0.5)


# --------------------------------------------------------------------------------------
# simulate: bad input
# --------------------------------------------------------------------------------------


def test_pattern_shorter_than_duration(model, ramp):
    with pytest.raises(myostim.SimulationError) as err:
        model.simulate(ramp, 6.0)
    msg = str(err.value)
    assert "5 s" in msg and "6 s" in msg


@pytest.mark.parametrize("step_us", [0, 20_001])
def test_bad_step_is_a_simulation_error(model, ramp, step_us):
    with pytest.raises(myostim.SimulationError, match=f"{step_us} µs"):
        model.simulate(ramp, 5.0, step_us=step_us)


def test_largest_step_is_accepted(model, ramp):
    run = model.simulate(ramp, 5.0, step_us=20_000)
    assert len(run["t_s"]) == 251


def test_output_every_zero_is_a_simulation_error(model, ramp):
    with pytest.raises(myostim.SimulationError, match="output_every"):
        model.simulate(ramp, 5.0, output_every=0)


@pytest.mark.parametrize("duration", [0.0, -1.0, math.nan, math.inf])
def test_bad_duration_is_a_simulation_error(model, ramp, duration):
    with pytest.raises(myostim.SimulationError, match="duration"):
        model.simulate(ramp, duration)


@pytest.mark.parametrize("angle", [math.nan, math.inf])
def test_non_finite_initial_angle_is_a_simulation_error(model, ramp, angle):
    with pytest.raises(myostim.SimulationError, match="initial angle"):
        model.simulate(ramp, 5.0, initial_angle_deg=angle)


def test_channel_for_a_muscle_the_knee_has_not(model):
    biceps = single("biceps", 3.0, pw=420.0)
    with pytest.raises(myostim.PatternError, match="'biceps'"):
        model.simulate(biceps, 3.0)
    both = myostim.Pattern(
        3.0,
        {
            "quadriceps": {"t_s": [0.0], "pulse_width_us": 420.0, "amplitude_mA": 40.0, "frequency_Hz": 20.0},
            "biceps": {"t_s": [0.0], "pulse_width_us": 420.0, "amplitude_mA": 40.0, "frequency_Hz": 20.0},
        },
    )
    with pytest.raises(myostim.PatternError, match="'biceps'"):
        model.simulate(both, 3.0)


# --------------------------------------------------------------------------------------
# Behaviour of the default model (the acceptance criteria)
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "muscle, pw, amp, hz",
    [
        ("quadriceps", 0.0, 0.0, 0.0),
        ("hamstrings", 0.0, 0.0, 0.0),
        ("quadriceps", 0.0, 40.0, 20.0),  # no width: no pulse
        ("quadriceps", 420.0, 0.0, 20.0),  # no current: no pulse
        ("hamstrings", 420.0, 40.0, 0.0),  # no frequency: no pulse
    ],
)
def test_at_rest_without_stimulation_it_stays_at_90(model, muscle, pw, amp, hz):
    run = model.simulate(single(muscle, 3.0, pw, amp, hz), 3.0)
    assert np.max(np.abs(run["knee_flexion_deg"] - 90.0)) < 1e-9
    assert np.max(np.abs(run["knee_velocity_deg_s"])) < 1e-9
    for m in MUSCLES:
        assert np.all(run[f"{m}_force_N"] == 0.0)
        assert np.all(run[f"{m}_recruitment"] == 0.0)


def test_ramp_extends_the_knee(ramp_run, at):
    a = ramp_run["knee_flexion_deg"]
    t = ramp_run["t_s"]
    assert 28.0 < a.min() < 42.0
    # The most extended instant is during the stimulation, after the ramp.
    assert 0.9 < t[np.argmin(a)] < 3.0
    # At the end of stimulation (t = 3 s) still extended.
    assert 30.0 < at(ramp_run, "knee_flexion_deg", 3.0) < 45.0
    # Extended by more than 30° already at the end of the ramp.
    assert at(ramp_run, "knee_flexion_deg", 1.0) < 60.0


def test_ramp_falls_back_after_stimulation(ramp_run, at):
    assert at(ramp_run, "knee_flexion_deg", 5.0) > 80.0
    # It falls: 1 s after the train, well below the extension it had at 3 s.
    assert at(ramp_run, "knee_flexion_deg", 4.0) > at(ramp_run, "knee_flexion_deg", 3.0) + 30.0
    # The quadriceps relaxes (Ur = 4 s⁻¹): one second after the train its force is below
    # 5 % of its force at the end of the train (e⁻⁴ ≈ 1.8 %).
    f_end = at(ramp_run, "quadriceps_force_N", 3.0)
    assert f_end > 50.0
    assert at(ramp_run, "quadriceps_force_N", 4.0) < 0.05 * f_end


def test_ramp_reference_values(ramp_run, at):
    """Regression pins of this model's run (values of myostim 0.1.0; tolerance 0.05° and
    1 N). Update them deliberately if the default model is re-tuned."""
    a = ramp_run["knee_flexion_deg"]
    assert a.min() == pytest.approx(32.51, abs=0.05)
    assert at(ramp_run, "knee_flexion_deg", 3.0) == pytest.approx(38.70, abs=0.05)
    assert at(ramp_run, "knee_flexion_deg", 5.0) == pytest.approx(91.85, abs=0.05)
    assert a.max() == pytest.approx(100.53, abs=0.05)
    assert ramp_run["quadriceps_force_N"].max() == pytest.approx(216.1, abs=1.0)


def test_hamstrings_flex_the_knee(hamstrings_run):
    a = hamstrings_run["knee_flexion_deg"]
    assert a.max() > 100.0
    assert a.min() >= 90.0 - 1e-9  # never extends
    # Regression pin of this model's run (myostim 0.1.0; 0.05°).
    assert a.max() == pytest.approx(122.31, abs=0.05)
    assert hamstrings_run["hamstrings_force_N"].max() > 10.0
    assert np.all(hamstrings_run["quadriceps_force_N"] == 0.0)


@pytest.mark.parametrize("run_name", ["ramp_run", "hamstrings_run"])
def test_physical_invariants(request, model, run_name):
    run = request.getfixturevalue(run_name)
    for name, col in run.items():
        assert np.all(np.isfinite(col)), name
    for m in MUSCLES:
        assert np.all(run[f"{m}_force_N"] >= 0.0), m
        assert np.all(run[f"{m}_torque_N_m"] >= 0.0), m
        assert np.all(run[f"{m}_stiffness_N_per_m"] >= 0.0), m
        assert np.all((run[f"{m}_pi_c"] >= 0.0) & (run[f"{m}_pi_c"] <= 1.0)), m
        c1 = model.get(f"{m}.recruitment_plateau_c1")
        rec = run[f"{m}_recruitment"]
        assert np.all((rec >= 0.0) & (rec <= c1)), m
    q = run["quadriceps_recruitment"]
    assert np.all((q >= 0.0) & (q <= 0.95))
    # Knee flexion stays within the anatomical range.
    assert np.all((run["knee_flexion_deg"] > 0.0) & (run["knee_flexion_deg"] < 180.0))
    # Velocity is the derivative of the angle: check against finite differences
    # (central, 1 ms; within 1 °/s, the peak being ≈ 140 °/s).
    t, a, v = run["t_s"], run["knee_flexion_deg"], run["knee_velocity_deg_s"]
    fd = (a[2:] - a[:-2]) / (t[2:] - t[:-2])
    assert np.max(np.abs(fd - v[1:-1])) < 1.0


def test_co_contraction_is_between_the_two(model, ramp_run, hamstrings_run):
    spec = {"t_s": [0.0], "pulse_width_us": 420.0, "amplitude_mA": 40.0, "frequency_Hz": 20.0}
    run = model.simulate(myostim.Pattern(3.0, {"quadriceps": spec, "hamstrings": spec}), 3.0)
    a = run["knee_flexion_deg"]
    assert a.min() > ramp_run["knee_flexion_deg"].min() + 5.0
    assert a.max() < hamstrings_run["knee_flexion_deg"].max() - 5.0
    assert np.all(run["quadriceps_force_N"] >= 0.0) and np.all(run["hamstrings_force_N"] >= 0.0)
