#!/usr/bin/env python3
"""Regenerates the OpenSim 4.6 references of the Thelen 2003 muscle (tests/golden/opensim/).

This is a development script, not a test dependency: the Rust tests
(tests/tests/muscle_models.rs) read the CSV files it writes, which are committed.
It needs the `opensim` Python package (4.6), best in its own virtual environment:

    python3 -m venv /tmp/osim-venv && /tmp/osim-venv/bin/pip install opensim numpy
    /tmp/osim-venv/bin/python tools/opensim_reference.py          # writes the CSVs
    /tmp/osim-venv/bin/python tools/opensim_reference.py --check  # compares, writes nothing

One muscle spans a slider joint: its musculotendon length is the slider's coordinate.
OpenSim 4.6's Thelen2003Muscle implements neither `ignore_tendon_compliance` nor
`ignore_activation_dynamics` (initSystem refuses both), so the cases are made three ways:

* kind `compliant_excitation`: the whole model as OpenSim integrates it (Manager,
  RungeKuttaMerson, accuracy 1e-10, steps ≤ 1 ms): prescribed excitation (a
  PiecewiseLinearFunction whose knots lie on the output grid), OpenSim's first-order
  activation dynamics and compliant tendon, the coordinate prescribed by a Sine. The
  initial fibre length is OpenSim's equilibrium (equilibrateMuscles) with the activation
  set to the initial excitation.
* kind `compliant_activation`: activation imposed (piecewise linear, knots on the output
  grid). OpenSim evaluates the fibre velocity at every stage (state set, realized to
  Velocity); this script integrates the fibre length by classical RK4 with 40 steps per
  output interval, and checks it against 80 steps (the difference is printed; it is
  below 1e-6 relative in tendon force).
* kind `rigid`: the rigid-tendon force as OpenSim computes it where it needs one (static
  optimization): `calcInextensibleTendonActiveFiberForce(state, activation)` for the
  active fibre force along the tendon, plus the passive force of the rigid fibre length
  (OpenSim's `getPassiveFiberForce` with the fibre length state set to
  `MuscleFixedWidthPennationModel.calcFiberLength(l_MT, l_Ts)`) times cos(pennation).

Columns (units in the names): t_s, the input (excitation or activation), mtu_length_m,
mtu_velocity_m_s, then OpenSim's activation (opensim_activation), fiber_length_m, fiber_velocity_m_s,
pennation_angle_rad, tendon_force_N, active_fiber_force_N, passive_fiber_force_N.
Each file starts with `#` comment lines giving the case's muscle parameters.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import opensim as osim

# OpenSim logs to ./opensim.log by default: keep the work tree clean.
osim.Logger.removeFileSink()
# The Manager logs every integration at info level: keep the output to this script's.
osim.Logger.setLevelString("warn")

OUT = Path(__file__).resolve().parents[1] / "tests" / "golden" / "opensim"
DT = 0.002  # output grid (s); every piecewise-linear knot lies on it

COLUMNS = [
    "t_s",
    "INPUT",
    "mtu_length_m",
    "mtu_velocity_m_s",
    "opensim_activation",
    "fiber_length_m",
    "fiber_velocity_m_s",
    "pennation_angle_rad",
    "tendon_force_N",
    "active_fiber_force_N",
    "passive_fiber_force_N",
]

# name, kind, (F0 N, l_opt m, l_Ts m, pennation rad), duration s,
# length Sine (amplitude m, frequency Hz, phase rad, offset m), input knots (t s, value)
CASES = [
    (
        "compliant_isometric_excitation_steps",
        "compliant_excitation",
        (1000.0, 0.10, 0.20, 0.0),
        1.2,
        (0.0, 1.0, 0.0, 0.305),
        [(0.0, 0.05), (0.1, 0.05), (0.104, 1.0), (0.5, 1.0), (0.504, 0.3), (0.8, 0.3),
         (0.804, 0.05), (1.2, 0.05)],
    ),
    (
        "compliant_sine_length_pennated",
        "compliant_excitation",
        (800.0, 0.09, 0.25, 0.35),
        1.5,
        (0.012, 1.5, 0.0, 0.25 * 1.02 + 0.09 * math.cos(0.35)),
        [(0.0, 0.05), (0.2, 0.05), (0.5, 0.8), (0.9, 0.8), (1.0, 0.2), (1.5, 0.2)],
    ),
    (
        "compliant_fast_stretch",
        "compliant_excitation",
        (1500.0, 0.12, 0.15, 0.15),
        1.0,
        (0.02, 4.0, 0.0, 0.15 * 1.03 + 0.12 * math.cos(0.15)),
        [(0.0, 0.02), (0.05, 0.02), (0.15, 0.6), (0.7, 0.6), (0.75, 1.0), (1.0, 1.0)],
    ),
    (
        "compliant_imposed_activation",
        "compliant_activation",
        (1200.0, 0.08, 0.30, 0.2),
        1.0,
        (0.01, 2.0, 0.5, 0.30 * 1.025 + 0.08 * math.cos(0.2)),
        [(0.0, 0.05), (0.1, 0.05), (0.14, 1.0), (0.4, 1.0), (0.6, 0.3), (0.8, 0.3),
         (0.82, 0.01), (1.0, 0.01)],
    ),
    (
        "rigid_sine",
        "rigid",
        (1000.0, 0.10, 0.20, 0.25),
        1.0,
        (0.02, 1.0, 0.0, 0.20 + 0.10 * math.cos(0.25)),
        [(0.0, 0.1), (0.2, 1.0), (0.6, 1.0), (1.0, 0.3)],
    ),
    (
        "rigid_fast",
        "rigid",
        (600.0, 0.06, 0.10, 0.0),
        0.6,
        (0.03, 5.0, 0.3, 0.10 + 0.066),
        [(0.0, 0.02), (0.1, 1.0), (0.3, 1.0), (0.4, 0.5), (0.6, 0.5)],
    ),
]


def piecewise_linear(knots, t):
    for (t0, v0), (t1, v1) in zip(knots, knots[1:]):
        if t <= t1:
            return v0 + (v1 - v0) * (t - t0) / (t1 - t0)
    return knots[-1][1]


def build(params, sine=None, knots=None):
    """The slider model; prescribed length and excitation when given."""
    f0, lopt, lts, penn = params
    model = osim.Model()
    model.setGravity(osim.Vec3(0))
    body = osim.Body("b", 1.0, osim.Vec3(0), osim.Inertia(0.01))
    model.addBody(body)
    joint = osim.SliderJoint("slider", model.getGround(), body)
    model.addJoint(joint)
    coord = joint.updCoordinate()
    coord.setName("x")
    coord.setRangeMin(0.0)
    coord.setRangeMax(2.0)
    if sine is not None:
        amp, hz, phase, offset = sine
        coord.setPrescribedFunction(osim.Sine(amp, 2 * math.pi * hz, phase, offset))
        coord.setDefaultIsPrescribed(True)
        coord.setDefaultValue(offset + amp * math.sin(phase))
    muscle = osim.Thelen2003Muscle("m", f0, lopt, lts, penn)
    muscle.addNewPathPoint("origin", model.getGround(), osim.Vec3(0))
    muscle.addNewPathPoint("insertion", body, osim.Vec3(0))
    model.addForce(muscle)
    if knots is not None:
        ctrl = osim.PrescribedController()
        ctrl.addActuator(muscle)
        fn = osim.PiecewiseLinearFunction()
        for t, v in knots:
            fn.addPoint(t, v)
        ctrl.prescribeControlForActuator("m", fn)
        model.addController(ctrl)
    state = model.initSystem()
    return model, muscle, state


def row(t, inp, muscle, state, activation=None):
    return [
        t,
        inp,
        muscle.getLength(state),
        muscle.getLengtheningSpeed(state),
        muscle.getActivation(state) if activation is None else activation,
        muscle.getFiberLength(state),
        muscle.getFiberVelocity(state),
        muscle.getPennationAngle(state),
        muscle.getTendonForce(state),
        muscle.getActiveFiberForce(state),
        muscle.getPassiveFiberForce(state),
    ]


def grid(duration):
    n = int(round(duration / DT))
    return [k * DT for k in range(n + 1)]


def run_compliant_excitation(params, duration, sine, knots):
    model, muscle, state = build(params, sine, knots)
    muscle.setActivation(state, knots[0][1])
    model.equilibrateMuscles(state)
    model.realizeDynamics(state)
    rows = [row(0.0, knots[0][1], muscle, state)]
    manager = osim.Manager(model)
    manager.setIntegratorAccuracy(1e-10)
    manager.setIntegratorMaximumStepSize(1e-3)
    state.setTime(0.0)
    manager.initialize(state)
    for t in grid(duration)[1:]:
        state = manager.integrate(t)
        model.realizeDynamics(state)
        rows.append(row(t, muscle.getExcitation(state), muscle, state))
    return rows


def sine_at(sine, t):
    amp, hz, phase, offset = sine
    w = 2 * math.pi * hz
    return offset + amp * math.sin(w * t + phase), amp * w * math.cos(w * t + phase)


class Evaluator:
    """OpenSim's muscle at a given (t, activation, fibre length): a free slider whose
    coordinate is set to the musculotendon length."""

    def __init__(self, params):
        self.model, self.muscle, self.state = build(params)
        self.coord = self.model.getCoordinateSet().get("x")

    def set(self, t, a, lce, sine):
        lmt, vmt = sine_at(sine, t)
        s = self.state
        s.setTime(t)
        self.coord.setValue(s, lmt, False)
        self.coord.setSpeedValue(s, vmt)
        self.muscle.setActivation(s, a)
        self.muscle.setFiberLength(s, lce)

    def fiber_velocity(self, t, a, lce, sine):
        self.set(t, a, lce, sine)
        self.model.realizeVelocity(self.state)
        return self.muscle.getFiberVelocity(self.state)


def initial_fiber_length(params, sine, a0):
    model, muscle, state = build(params, sine)
    muscle.setActivation(state, a0)
    model.equilibrateMuscles(state)
    return muscle.getFiberLength(state)


def integrate_imposed(ev, sine, knots, duration, substeps, lce0):
    ts = grid(duration)
    lces = [lce0]
    lce = lce0
    for t0, t1 in zip(ts, ts[1:]):
        h = (t1 - t0) / substeps
        for k in range(substeps):
            t = t0 + k * h
            act = lambda tt: piecewise_linear(knots, tt)
            k1 = ev.fiber_velocity(t, act(t), lce, sine)
            k2 = ev.fiber_velocity(t + h / 2, act(t + h / 2), lce + h / 2 * k1, sine)
            k3 = ev.fiber_velocity(t + h / 2, act(t + h / 2), lce + h / 2 * k2, sine)
            k4 = ev.fiber_velocity(t + h, act(t + h), lce + h * k3, sine)
            lce += h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        lces.append(lce)
    return ts, lces


def run_compliant_activation(params, duration, sine, knots):
    ev = Evaluator(params)
    lce0 = initial_fiber_length(params, sine, knots[0][1])
    ts, lces = integrate_imposed(ev, sine, knots, duration, 40, lce0)
    _, check = integrate_imposed(ev, sine, knots, duration, 80, lce0)
    rows = []
    worst = 0.0
    for t, lce, lce2 in zip(ts, lces, check):
        a = piecewise_linear(knots, t)
        ev.set(t, a, lce2, sine)
        ev.model.realizeDynamics(ev.state)
        f2 = ev.muscle.getTendonForce(ev.state)
        ev.set(t, a, lce, sine)
        ev.model.realizeDynamics(ev.state)
        r = row(t, a, ev.muscle, ev.state, activation=a)
        worst = max(worst, abs(r[8] - f2) / max(abs(f2), 1e-9 * params[0]))
        rows.append(r)
    print(f"  RK4 40 vs 80 steps per interval: max rel. tendon force diff {worst:.2e}")
    return rows


def run_rigid(params, duration, sine, knots):
    f0, lopt, lts, penn = params
    ev = Evaluator(params)
    pen = ev.muscle.getPennationModel()
    rows = []
    for t in grid(duration):
        a = piecewise_linear(knots, t)
        lmt, vmt = sine_at(sine, t)
        lce = pen.calcFiberLength(lmt, lts)
        ev.set(t, a, lce, sine)
        ev.model.realizeDynamics(ev.state)
        m, s = ev.muscle, ev.state
        active_along = m.calcInextensibleTendonActiveFiberForce(s, a)
        cos_phi = m.getCosPennationAngle(s)
        passive = m.getPassiveFiberForce(s)
        rows.append([
            t, a, lmt, vmt, a, lce, vmt * cos_phi, m.getPennationAngle(s),
            active_along + passive * cos_phi, active_along / cos_phi, passive,
        ])
    return rows


def fmt(x):
    return repr(float(x))


def write(path, name, kind, params, duration, sine, rows):
    f0, lopt, lts, penn = params
    inp = "excitation" if kind == "compliant_excitation" else "activation"
    header = ",".join(inp if c == "INPUT" else c for c in COLUMNS)
    lines = [
        f"# OpenSim {osim.GetVersion()} Thelen2003Muscle reference: {name}",
        f"# kind={kind}",
        f"# max_isometric_force_N={f0!r}",
        f"# optimal_fiber_length_m={lopt!r}",
        f"# tendon_slack_length_m={lts!r}",
        f"# pennation_angle_rad={penn!r}",
        "# every other property: OpenSim 4.6's default (vmax 10 l_opt/s, e0 0.04, ...)",
        header,
    ]
    lines += [",".join(fmt(x) for x in r) for r in rows]
    text = "\n".join(lines) + "\n"
    return text


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="compare with the shipped files")
    args = ap.parse_args()
    OUT.mkdir(parents=True, exist_ok=True)
    bad = 0
    for name, kind, params, duration, sine, knots in CASES:
        print(f"{name} ({kind})")
        run = {
            "compliant_excitation": run_compliant_excitation,
            "compliant_activation": run_compliant_activation,
            "rigid": run_rigid,
        }[kind]
        rows = run(params, duration, sine, knots)
        text = write(OUT, name, kind, params, duration, sine, rows)
        path = OUT / f"{name}.csv"
        if args.check:
            if not path.is_file() or path.read_text() != text:
                print(f"  differs from {path}")
                bad += 1
        else:
            path.write_text(text)
            print(f"  wrote {path} ({len(rows)} rows)")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
