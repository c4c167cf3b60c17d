"""Tests of the loop's Model/Data layout (armbench.sim.loop): the compiled whole-run path against
the per-sample Python path (same kernel, so they agree to round-off on every logged
signal), stepping a run by hand with ``step(model, data, u)``, events that state their own
effect (encoder faults against the quantized truth, a new event type defined here), and
the named layouts."""

from __future__ import annotations

import ast
import inspect
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import pytest

from armbench.control import get
from armbench.control.base import Controller, Measurement, Reference
from armbench.model import robots
from armbench.motion.trajectory import Quintic
from armbench.sim import events, loop
from armbench.sim.events import EncoderFault, Payload, PowerFailure, Schedule, TorqueStep
from armbench.sim.result import SIGNALS
from armbench.sim.sensors import Sensors
from armbench.sim.simulate import Scenario, _start, simulate
from armbench.studies import scorbot_paper
from armbench.util.errors import DivergenceError, ValidationError

SCORBOT = robots.load("scorbot-er-v-plus")
PUMA = robots.load("puma560")

# every controller with a compiled step, on the arm it is run on here
COMPILED = {
    "pd": lambda m: get("pd")(Kp=[300.0, 400.0, 300.0], Kd=[5.0, 8.0, 5.0]),
    "pd-voltage": lambda m: get("pd")(
        Kp=[300.0, 400.0, 300.0], Kd=[5.0, 8.0, 5.0], output_kind="voltage"
    ),  # fmt: skip
    "pid-table5": lambda m: scorbot_paper.pid_table5(m),
    "pid-parallel-awu": lambda m: get("pid")(
        Kp=60.0, Ki=30.0, Kd=2.0, Tf=0.002, KT=5.0, u_min=-4.0, u_max=4.0
    ),
    "pid-measured": lambda m: get("pid")(
        Kp=60.0, Ki=30.0, Kd=2.0, derivative="measurement", derivative_source="measured"
    ),
    "bang-bang": lambda m: get("bang-bang")(u_max=2.0, deadband=1e-3),
    "pid-gravity": lambda m: get("pid-gravity")(m, Kp=100.0, Kd=10.0, Ki=10.0),
    "independent-joint": lambda m: get("independent-joint")(m, wn=20.0, Ki=100.0),
    "computed-torque": lambda m: get("computed-torque")(m, Kp=100.0, Kd=20.0, Ki=50.0),
    "fuzzy": lambda m: get("fuzzy")(model=m),
}

REF = Quintic(q0=[0.0, 0.5, 1.2], qf=[1.0, 0.3, 1.0], T=1.0)
EVENTS = (
    TorqueStep(t=0.4, joint=2, torque=1.0),
    PowerFailure(t=0.6, samples=5),
    Payload(t=0.7, mass=0.3, com=(0.0, 0.0, 0.02)),
    EncoderFault(t=0.2, joint=0, duration=0.05, mode="dropped"),
)


def _scenario(ctrl: Controller, **kw: Any) -> Scenario:
    opts: dict[str, Any] = dict(
        robot=SCORBOT,
        controller=ctrl,
        reference=REF,
        duration=1.0,
        events=EVENTS,
        sensors=Sensors(velocity="filter", noise_q=2e-5, noise_qd=1e-4, delay=1),
        seed=7,
    )
    opts.update(kw)
    return Scenario(**opts)


@pytest.mark.parametrize("label", list(COMPILED))
def test_compiled_path_equals_python_path(label: str) -> None:
    """One kernel, two drivers: the whole run compiled (controller inside) and the controller
    called from Python each sample agree to 1e-12 relative on every logged signal, under
    encoders, a filtered velocity, noise, delay and every event type."""
    ctrl = COMPILED[label](SCORBOT)
    model, data, state = _start(_scenario(ctrl))
    assert ctrl.compiled_step(state) is not None, f"{label} should supply a compiled step"
    sc = _scenario(ctrl)
    a = simulate(sc)
    b = simulate(sc, compiled=False)
    moved = False
    for s in SIGNALS:
        x, y = getattr(a, s).astype(float), getattr(b, s).astype(float)
        scale = max(1.0, float(np.max(np.abs(y))))
        np.testing.assert_allclose(x, y, rtol=1e-12, atol=1e-12 * scale, err_msg=s)
        moved |= s == "q" and float(np.ptp(x)) > 0.1
    assert moved  # the run does something
    assert a.controller_stats.keys() == b.controller_stats.keys()


def test_python_path_is_taken_for_controllers_without_a_compiled_step() -> None:
    """A controller that supplies no compiled step runs on the Python path, and gives the
    same run as the compiled PD it copies (same formula, same kernel)."""

    @dataclass(frozen=True, eq=False)
    class PythonPD(Controller):
        Kp: Any = None
        Kd: Any = None

        def step(self, state: Any, t: float, y: Measurement, r: Reference) -> np.ndarray:
            return self.Kp * (r.q - y.q) + self.Kd * (r.qd - y.qd)

    pd = COMPILED["pd"](SCORBOT)
    ppd = PythonPD(Kp=np.asarray(pd.Kp), Kd=np.asarray(pd.Kd))
    assert ppd.compiled_step(None) is None
    a, b = simulate(_scenario(pd)), simulate(_scenario(ppd))
    np.testing.assert_allclose(b.q, a.q, rtol=0, atol=1e-13)
    np.testing.assert_allclose(b.command, a.command, rtol=1e-12, atol=1e-12)


def test_step_by_hand_reproduces_simulate() -> None:
    """``loop.step(model, data, u)`` one sample at a time with a controller called by the
    test gives the arrays of simulate; past the end it refuses."""
    ctrl = COMPILED["pid-table5"](SCORBOT)
    sc = _scenario(ctrl, duration=0.3, events=(TorqueStep(t=0.1, joint=1, torque=0.5),))
    ref = simulate(sc)
    model, data, state = _start(sc)
    r = Reference(q=model.ref_q[0], qd=model.ref_qd[0], qdd=model.ref_qdd[0])
    for k in range(model.K + 1):
        r = Reference(q=model.ref_q[k], qd=model.ref_qd[k], qdd=model.ref_qdd[k], k=k)
        loop.step(model, data, ctrl.step(state, float(model.t[k]), data.y, r))
    assert data.k == model.K + 1
    for name in ("q", "qd", "command", "q_meas", "voltage"):
        np.testing.assert_array_equal(data.log[name], getattr(ref, name), err_msg=name)
    with pytest.raises(ValidationError, match="run has ended"):
        loop.step(model, data, np.zeros(3))


def test_step_names_a_nonfinite_command() -> None:
    sc = _scenario(COMPILED["pd"](SCORBOT), duration=0.1, events=())
    model, data, _ = _start(sc)
    loop.step(model, data, np.zeros(3))
    with pytest.raises(DivergenceError) as ei:
        loop.step(model, data, np.array([0.0, math.inf, 0.0]))
    assert ei.value.joint == 1 and ei.value.t == pytest.approx(1e-3)


# ------------------------------------------------------------------ encoder faults


def _fault_run(mode: str):
    """A voltage PD moving the base through the fault window, exact velocity (so the fault
    acts on the position reading only)."""
    ctrl = COMPILED["pd-voltage"](SCORBOT)
    sc = _scenario(
        ctrl,
        sensors=Sensors(velocity="true"),
        events=(EncoderFault(t=0.3, joint=0, duration=0.1, mode=mode),),
    )
    return simulate(sc)


@pytest.mark.parametrize("mode", ["stuck", "dropped"])
def test_encoder_fault_against_the_quantized_truth(mode: str) -> None:
    """Outside the window the reading is the true angle rounded to one count (96 counts
    per motor turn through the gears); inside it stays at the last reading; after a
    "stuck" window it is right again, after "dropped" it is off by the counts the encoder
    missed during the window (the motion it did not see), for good."""
    r = _fault_run(mode)
    res = 1.0 / SCORBOT.actuators[0].counts_per_joint_rad
    truth = np.floor(r.q[:, 0] / res + 0.5) * res
    k0, k1 = 300, 400
    np.testing.assert_allclose(r.q_meas[:k0, 0], truth[:k0], rtol=0, atol=1e-12)
    np.testing.assert_array_equal(r.q_meas[k0:k1, 0], r.q_meas[k0 - 1, 0])
    moved = truth[k1 - 1] - truth[k0 - 1]
    assert abs(moved) > 20 * res  # the base turned under the frozen reading
    expected_offset = 0.0 if mode == "stuck" else moved
    np.testing.assert_allclose(truth[k1:] - r.q_meas[k1:, 0], expected_offset, rtol=0, atol=1e-12)
    # the other joints and the plant before the fault are untouched
    ok = _fault_run("stuck") if mode == "dropped" else None
    if ok is not None:
        np.testing.assert_array_equal(r.q[: k0 + 1], ok.q[: k0 + 1])


def test_encoder_fault_validation() -> None:
    with pytest.raises(ValidationError) as ei:
        _scenario(COMPILED["pd"](SCORBOT), events=(EncoderFault(t=0.1, joint=0, mode="x"),))
    assert ei.value.field == "events[0].mode"
    with pytest.raises(ValidationError) as ei:
        _scenario(COMPILED["pd"](SCORBOT), events=(EncoderFault(t=0.1, joint=3),))
    assert ei.value.field == "events[0].joint"
    with pytest.raises(ValidationError) as ei:
        _scenario(COMPILED["pd"](SCORBOT), events=(EncoderFault(t=0.1, joint=0, duration=0),))
    assert ei.value.field == "events[0].duration"


# ------------------------------------------------------------------ events own their effect


@dataclass(frozen=True)
class TorqueRamp(events.Event):
    """A test-only event type: an external torque rising at ``slope`` N m/s from ``t``."""

    joint: int = 0
    slope: float = 1.0
    kind = "test_torque_ramp"

    def schedule(self, s: Schedule) -> None:
        s.tau_ext[:, self.joint] += self.slope * np.clip(s.t - self.t, 0.0, None)


def test_a_new_event_type_is_one_class() -> None:
    """An event class defined outside armbench registers its kind and acts through its
    own ``schedule``: the disturbance the plant gets is the ramp, sample by sample."""
    assert events.EVENT_KINDS["test_torque_ramp"] is TorqueRamp
    ramp = TorqueRamp(t=0.25, joint=1, slope=4.0)
    r = simulate(_scenario(COMPILED["pd"](SCORBOT), duration=0.5, events=(ramp,)))
    expect = 4.0 * np.clip(r.t - 0.25, 0.0, None)
    np.testing.assert_allclose(r.disturbance[:, 1], expect, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(r.disturbance[:, [0, 2]], 0.0)
    # it changes the motion only after it starts
    base = simulate(_scenario(COMPILED["pd"](SCORBOT), duration=0.5, events=()))
    np.testing.assert_array_equal(r.q[:251], base.q[:251])
    assert abs(r.q[-1, 1] - base.q[-1, 1]) > 1e-5


def test_simulation_has_no_event_type_chain() -> None:
    """The loop reads the schedule only: no module of the loop tests an event's type."""
    for mod in (loop, __import__("armbench.sim.simulate", fromlist=["x"])):
        tree = ast.parse(inspect.getsource(mod))
        names = {
            n.id
            for call in ast.walk(tree)
            if isinstance(call, ast.Call) and getattr(call.func, "id", "") == "isinstance"
            for n in ast.walk(call.args[1])
            if isinstance(n, ast.Name)
        }
        assert not names & set(c.__name__ for c in events.EVENT_KINDS.values()), mod.__name__


def test_layouts_are_named_records() -> None:
    """The model and data a kernel reads are records with named fields, one per joint (or
    per sample and joint), not positional slices."""
    model, data, _ = _start(_scenario(COMPILED["pd"](SCORBOT), duration=0.1, events=()))
    assert model.joints.dtype.names is not None and model.joints.shape == (3,)
    assert {"R", "I6", "Fv", "N", "Kt", "resolution", "command_limit"} <= set(
        model.joints.dtype.names
    )
    assert data.log.dtype == loop.LOG and data.log.shape == (101, 3)
    assert set(loop.LOG.names) >= {"q", "qd", "qdd", "tau", "command", "q_meas", "saturated"}
    assert {"q", "qd", "i", "q_prev", "offset"} <= set(data.state.dtype.names)
    assert not model.joints.flags.writeable and not model.spec.flags.writeable


def test_puma_runs_compiled() -> None:
    """A 6-joint arm through the same compiled kernel, both paths equal."""
    ctrl = get("computed-torque")(PUMA, Kp=100.0, Kd=20.0)
    sc = Scenario(
        robot=PUMA,
        controller=ctrl,
        reference=Quintic(np.zeros(6), np.full(6, 0.3), 0.5),
        duration=0.5,
        sensors=Sensors.ideal(),
    )
    a, b = simulate(sc), simulate(sc, compiled=False)
    np.testing.assert_allclose(a.q, b.q, rtol=1e-12, atol=1e-12)
    assert float(np.max(np.abs(a.e))) < 1e-2


def test_whole_run_kernel_is_cached_across_processes(tmp_path) -> None:
    """The whole-run kernel of a compiled controller is taken from the disk cache by the
    next process (no recompile per run), and a step function with other code gets a kernel
    of its own."""
    import subprocess
    import sys

    script = (
        "import armbench as ab\n"
        "from armbench.sim import loop\n"
        "from armbench.control import get\n"
        "from armbench.motion.trajectory import Quintic\n"
        "robot = ab.robots.load('scorbot-er-v-plus')\n"
        "c = get('pd')(Kp=[300.0] * 3, Kd=[5.0] * 3)\n"
        "sc = ab.Scenario(robot=robot, controller=c, duration=0.05,\n"
        "                 reference=Quintic([0, 0.5, 1.2], [1, 0.3, 1], 1.0))\n"
        "ab.simulate(sc)\n"
        "from armbench.control.pd import pd_step\n"
        "st = loop.compiled_kernel(pd_step).stats\n"
        "print(sum(st.cache_hits.values()), sum(st.cache_misses.values()))\n"
    )
    env = {**__import__("os").environ, "NUMBA_CACHE_DIR": str(tmp_path)}
    runs = [
        subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, env=env)
        for _ in range(2)
    ]
    for r in runs:
        assert r.returncode == 0, r.stderr
    first, second = (tuple(map(int, r.stdout.split()[-2:])) for r in runs)
    assert first == (0, 1)  # compiled once...
    assert second == (1, 0)  # ...and loaded by the next process
    from armbench.control.bangbang import relay_step
    from armbench.control.pd import pd_step

    assert loop.compiled_kernel(pd_step) is loop.compiled_kernel(pd_step)
    names = {loop.compiled_kernel(f).py_func.__qualname__ for f in (pd_step, relay_step)}
    assert len(names) == 2 and all("_advance_with_armbench_control_" in n for n in names)
