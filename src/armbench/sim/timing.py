"""Controller compute time: an explicit, opt-in measurement, never part of a result.

A simulation result is reproducible data (the same scenario gives the same arrays on any
machine); wall-clock time is not, so :class:`armbench.sim.result.Result` holds none.
:func:`controller_step_time` measures it on purpose:

* warm calls only: ``warmup`` steps on a throw-away state run first (they pay the numba
  compilation and the caches' first fill), then a fresh state is timed;
* each ``step(state, t, y, r)`` is timed on its own (``time.perf_counter_ns``), so the
  median and the 99th percentile describe single control periods, not an average;
* the inputs are realistic: with a :class:`~armbench.sim.simulate.Scenario` the run is
  simulated once and the controller is replayed along the logged measurement and
  reference (what it saw in closed loop); with a bare :class:`~armbench.model.robot.Robot`, a
  sinusoid inside the joint limits and a fixed tracking error;
* the figures are labelled with the machine (:func:`machine`), since they mean nothing
  without it.

    >>> from armbench import timing                                  # doctest: +SKIP
    >>> st = timing.controller_step_time(ctrl, robot, samples=2000)  # doctest: +SKIP
    >>> st.median_us, st.p99_us, st.machine["cpu"]                   # doctest: +SKIP

``benchmarks/bench_controllers.py`` and ``benchmarks/bench_study.py`` use it;
:func:`timing_table` gives a report table (``armbench.report.write_report(tables=...)``)
that says on which machine it was measured. Nothing bolds a time as "best": it is a cost
of the implementation on one machine, not a property of the control law.
"""

from __future__ import annotations

import os
import platform
import time
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from armbench.control.base import Controller, Measurement, Reference, SimContext
from armbench.model.robot import Robot
from armbench.util.errors import ValidationError

__all__ = ["StepTiming", "controller_step_time", "machine", "timing_table"]


def _cpu_model() -> str:
    """The CPU's marketing name where the OS tells it (Linux /proc/cpuinfo, macOS sysctl)."""
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.lower().startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def machine() -> dict[str, str]:
    """What a timing figure depends on: CPU, architecture, core count, OS, Python, numpy,
    numba (or "absent": then the controllers run their pure-Python code)."""
    try:
        import numba

        nb = numba.__version__
    except ImportError:
        nb = "absent"
    from armbench.util.version import __version__

    return {
        "cpu": _cpu_model(),
        "arch": platform.machine(),
        "cpu_count": str(os.cpu_count()),
        "os": f"{platform.system()} {platform.release()}",
        "python": platform.python_version(),
        "numpy": np.__version__,
        "numba": nb,
        "armbench": __version__,
    }


@dataclass(frozen=True)
class StepTiming:
    """Wall-clock time of one controller's warm ``step`` calls [us]: median, 99th
    percentile, mean, min, max over ``samples`` calls, on ``machine``."""

    controller: str
    n: int
    samples: int
    warmup: int
    median_us: float
    p99_us: float
    mean_us: float
    min_us: float
    max_us: float
    inputs: str
    machine: dict[str, str] = field(default_factory=machine)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def _inputs_from_robot(robot: Robot, Ts: float, K: int):
    """A sinusoid inside the joint limits and a measurement 0.01 rad, -0.05 rad/s and
    0.1 rad/s^2 off it: every term of a model-based law is non-zero."""
    from armbench.motion.trajectory import Sinusoid

    n = robot.n
    lo = np.maximum(robot.q_min, -2.0)
    hi = np.minimum(robot.q_max, 2.0)
    ref = Sinusoid(
        amplitude=0.2 * (hi - lo) / 2, omega=np.linspace(1.0, 2.0, n), offset=0.5 * (lo + hi)
    )
    t = np.arange(K + 256) * Ts
    rq, rqd, rqdd = ref.evaluate(t)
    ym = (rq[:K] + 0.01, rqd[:K] - 0.05, rqdd[:K] + 0.1)
    return t, (rq, rqd, rqdd), ym, rq[0].copy(), rqd[0].copy()


def _inputs_from_scenario(sc: Any):
    """The scenario's own closed-loop run: its reference and its logged measurement at the
    controller samples (q as the sensors reported it, qd and qdd of the plant)."""
    from armbench.sim.simulate import simulate

    res = simulate(sc)
    every = int(round(sc.controller.Ts / sc.Ts))
    pad = 256
    t = np.arange(res.t.size + pad) * sc.Ts
    rq, rqd, rqdd = sc.reference.evaluate(t)
    idx = np.arange(0, res.t.size, every)
    ym = (res.q_meas[idx], res.qd[idx], res.qdd[idx])
    return t, (rq, rqd, rqdd), ym, idx, res.q[0].copy(), res.qd[0].copy()


def controller_step_time(
    controller: Controller | None,
    scenario_or_robot: Any,
    *,
    samples: int = 2000,
    warmup: int = 200,
    label: str | None = None,
) -> StepTiming:
    """Time ``samples`` warm calls of ``controller.step`` (see the module docstring).

    ``scenario_or_robot``: a Scenario (its controller is used when ``controller`` is None;
    the run is simulated once for the inputs) or a Robot (synthetic inputs at the
    controller's period). Runs shorter than ``warmup + samples`` controller samples are
    replayed from the start with a fresh state as often as needed.
    """
    from armbench.sim.simulate import Scenario

    samples, warmup = int(samples), int(warmup)
    if samples < 1:
        raise ValidationError("samples", f"must be at least 1, got {samples}")
    if warmup < 1:
        raise ValidationError("warmup", f"must be at least 1 (it pays the compile), got {warmup}")
    if isinstance(scenario_or_robot, Scenario):
        sc = scenario_or_robot
        if controller is not None:
            sc = sc.replace(controller=controller)
        ctrl = sc.controller
        t, ref, ym, idx, q0, qd0 = _inputs_from_scenario(sc)
        inputs = f"replayed along the closed-loop run of scenario {sc.name or '(unnamed)'!r}"
        n = sc.robot.n
    elif isinstance(scenario_or_robot, Robot):
        if controller is None:
            raise ValidationError("controller", "is needed when timing on a bare robot")
        ctrl = controller
        K = min(warmup + samples, 20000)
        t, ref, ym, q0, qd0 = _inputs_from_robot(scenario_or_robot, ctrl.Ts, K)
        idx = np.arange(K)
        inputs = f"sinusoid on {scenario_or_robot.name}, measurement offset from it"
        n = scenario_or_robot.n
    else:
        raise ValidationError(
            "scenario_or_robot", f"must be a Scenario or a Robot, got {type(scenario_or_robot)!r}"
        )
    rq, rqd, rqdd = ref
    ctx = SimContext(n=n, Ts=ctrl.Ts, q0=q0, qd0=qd0, t=t, ref_q=rq, ref_qd=rqd, ref_qdd=rqdd)
    yq, yqd, yqdd = ym
    m = idx.size
    # the same objects every call, as the loop does: a view-like Measurement and Reference
    y = Measurement(q=yq[0].copy(), qd=yqd[0].copy(), qdd=yqdd[0].copy())
    r = Reference(q=rq[0], qd=rqd[0], qdd=rqdd[0], k=0)
    tk = t.tolist()
    clock = time.perf_counter_ns
    times = np.empty(samples)
    state = ctrl.init_state(ctx)
    i = 0  # position along the replayed run
    for c in range(warmup + samples):
        if c == warmup or i == m:  # timed part starts on a fresh state; wrap-around too
            state = ctrl.init_state(ctx)
            i = 0
        k = int(idx[i])
        y.q[:], y.qd[:], y.qdd[:] = yq[i], yqd[i], yqdd[i]
        r.q, r.qd, r.qdd, r.k = rq[k], rqd[k], rqdd[k], k
        t0 = clock()
        ctrl.step(state, tk[k], y, r)
        dt = clock() - t0
        if c >= warmup:
            times[c - warmup] = dt
        i += 1
    us = times * 1e-3
    return StepTiming(
        controller=label or getattr(ctrl, "name", "") or type(ctrl).__name__,
        n=n,
        samples=samples,
        warmup=warmup,
        median_us=float(np.median(us)),
        p99_us=float(np.percentile(us, 99)),
        mean_us=float(us.mean()),
        min_us=float(us.min()),
        max_us=float(us.max()),
        inputs=inputs,
    )


def timing_table(timings: list[StepTiming], title: str | None = None) -> dict[str, Any]:
    """A report table (``armbench.report`` format) of step timings, captioned with the
    machine; no column is ranked ("best" is None everywhere)."""
    if not timings:
        raise ValidationError("timings", "must hold at least one StepTiming")
    mc = timings[0].machine
    where = (
        f"{mc['cpu']} ({mc['arch']}, {mc['cpu_count']} CPUs), {mc['os']}, Python "
        f"{mc['python']}, numpy {mc['numpy']}, numba {mc['numba']}, armbench {mc['armbench']}"
    )
    cols = ["controller", "step median [us]", "step p99 [us]", "step max [us]", "calls"]
    return {
        "title": title or "Controller step time (wall clock, this machine; not a result)",
        "columns": cols,
        "rows": [[s.controller, s.median_us, s.p99_us, s.max_us, s.samples] for s in timings],
        "best": [None] * len(cols),
        "caption": f"Warm calls of controller.step, {timings[0].warmup} warm-up calls "
        f"(numba compilation) excluded; inputs {timings[0].inputs}. Measured on {where}. "
        "Machine-dependent: kept out of the result files.",
    }
