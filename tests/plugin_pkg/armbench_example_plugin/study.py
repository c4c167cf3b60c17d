"""Study sliding-vs-pd: the sliding-mode law against PD of the same stiffness on the
pendulum, holding a posture under a sinusoidal torque disturbance."""

from __future__ import annotations

import sys
from typing import Any

import numpy as np

import armbench as ab
import armbench.studies
from armbench.motion.trajectory import Constant
from armbench.studies import StudyResult, error_metrics, metrics_table
from armbench_example_plugin import pendulum  # noqa: F401  (registers the arm)
from armbench_example_plugin.disturbance import TorqueSine
from armbench_example_plugin.sliding_mode import SlidingMode


def run(*, duration: float = 1.0, amplitude: float = 1.0, short: bool = False, **_: Any):
    """Both laws, ``duration`` seconds (0.2 s when ``short``), the disturbance from 0.1 s."""
    duration = 0.2 if short else duration
    arm = ab.robots.load("pendulum")
    q = np.array([0.3])
    laws = {
        "sliding mode": SlidingMode(lam=20.0, Kd=5.0, K=2.0, phi=0.05),
        "PD": ab.PD(Kp=100.0, Kd=5.0),  # Kp = lam Kd: the same linear part
    }
    push = TorqueSine(t=0.1, amplitude=amplitude, frequency=2.0)
    results = {}
    for label, law in laws.items():
        sc = ab.Scenario(
            robot=arm, controller=law, reference=Constant(q), duration=duration, q0=q,
            sensors=ab.Sensors.ideal(), events=(push,),
        )  # fmt: skip
        results[label] = ab.simulate(sc)
    metrics = {label: error_metrics(res) for label, res in results.items()}
    return StudyResult(
        name="sliding-vs-pd",
        results=results,
        title="Sliding mode against PD on the pendulum",
        tables=[metrics_table("Posture error under the disturbance", metrics)],
        metrics=metrics,
        options={"duration": duration, "amplitude": amplitude},
    )


armbench.studies.register("sliding-vs-pd", sys.modules[__name__])
