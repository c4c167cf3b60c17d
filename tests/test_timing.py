"""armbench.sim.timing: warm calls only (the first, compiling call is excluded), figures in
microseconds, labelled with the machine, and no timing in results or their tables.

The oracle is a controller whose cost is known: it sleeps a fixed time per call (and a
long time on its very first call, standing in for numba's compilation)."""

from __future__ import annotations

import os
import platform
import time
from dataclasses import dataclass

import numpy as np
import pytest

from armbench.control.base import Controller
from armbench.model.robots import load
from armbench.sim.timing import StepTiming, controller_step_time, machine, timing_table
from armbench.util.errors import ValidationError

FIRST_CALL_S = 0.2  # a "compilation" far longer than any warm call
STEP_S = 1e-3


@dataclass(frozen=True)
class Sleeper(Controller):
    """Returns zeros after sleeping STEP_S (FIRST_CALL_S on the first call of the process)."""

    Ts: float = 1e-3

    def step(self, state, t, y, r):
        if not _calls:
            time.sleep(FIRST_CALL_S)
        _calls.append(t)
        time.sleep(STEP_S)
        return np.zeros_like(y.q)


_calls: list[float] = []


def test_warm_calls_only_in_microseconds_with_the_machine():
    _calls.clear()
    st = controller_step_time(Sleeper(), load("one-link"), samples=40, warmup=5)
    assert isinstance(st, StepTiming) and st.controller == "Sleeper" and st.n == 1
    assert len(_calls) == 45  # 5 warm-up calls, then 40 timed ones
    # each timed call sleeps 1 ms: at least 1000 us, and far from the 200 ms first call
    assert STEP_S * 1e6 <= st.min_us <= st.median_us <= st.p99_us <= st.max_us
    assert st.median_us < 5 * STEP_S * 1e6
    assert st.max_us < 0.5 * FIRST_CALL_S * 1e6
    assert st.machine == machine()
    assert st.machine["cpu_count"] == str(os.cpu_count())
    assert st.machine["python"] == platform.python_version()
    assert st.machine["numpy"] == np.__version__


def test_timing_table_is_labelled_and_ranks_nothing():
    _calls.clear()
    st = controller_step_time(Sleeper(), load("one-link"), samples=10, warmup=1, label="A")
    tb = timing_table([st])
    assert tb["best"] == [None] * len(tb["columns"])
    assert tb["rows"] == [["A", st.median_us, st.p99_us, st.max_us, 10]]
    assert machine()["cpu"] in tb["caption"] and "not a result" in tb["title"]
    assert "1 warm-up calls" in tb["caption"]


def test_bad_arguments_are_named():
    with pytest.raises(ValidationError) as e:
        controller_step_time(Sleeper(), load("one-link"), samples=0)
    assert e.value.field == "samples"
    with pytest.raises(ValidationError) as e:
        controller_step_time(Sleeper(), "one-link")
    assert e.value.field == "scenario_or_robot"
    with pytest.raises(ValidationError) as e:
        controller_step_time(None, load("one-link"))
    assert e.value.field == "controller"


@dataclass(frozen=True)
class Recorder(Controller):
    """A PD (Kp = 50, Kd = 10) that records what it is shown."""

    Ts: float = 2e-3

    def step(self, state, t, y, r):
        _seen.append((t, y.q.copy(), r.q.copy()))
        return 50.0 * (r.q - y.q) + 10.0 * (r.qd - y.qd)


_seen: list = []


def test_a_scenario_is_replayed_along_its_own_closed_loop_run():
    from armbench.motion.trajectory import Quintic
    from armbench.sim.simulate import Scenario, simulate

    sc = Scenario(
        robot=load("one-link"),
        controller=Recorder(),
        reference=Quintic(q0=[0.0], qf=[0.5], T=0.2),
        duration=0.2,
        Ts=1e-3,
    )
    res = simulate(sc)
    _seen.clear()
    st = controller_step_time(None, sc, samples=30, warmup=20)
    assert "closed-loop run" in st.inputs and st.samples == 30
    # after the simulation, 20 warm-up calls then 30 timed ones from a fresh state, each
    # shown the logged measurement and reference of its controller sample (every 2nd)
    timed = _seen[-30:]
    idx = np.arange(0, 60, 2)
    np.testing.assert_array_equal([t for t, _, _ in timed], res.t[idx])
    np.testing.assert_array_equal(np.array([q for _, q, _ in timed]), res.q_meas[idx])
    np.testing.assert_array_equal(np.array([r for _, _, r in timed]), res.q_ref[idx])
