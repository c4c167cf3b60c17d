"""Study "planar-2link": the 2-link thesis comparison of computed-torque controllers.

Source: the thesis "Control of a robot manipulator", chapter 3.8 and chapter 4:

* Arm: the thesis's two-link planar elbow arm in a vertical plane
  (``armbench.model.robots.load("planar-2link")``: point masses m1 = m2 = 1 kg at the link ends,
  l1 = l2 = 1 m, frictionless; the thesis gives no values, see that module).
* Reference: theta1 = sin t, theta2 = cos t (section 4.2;
  :func:`armbench.studies.planar2link_path.thesis_reference`); the arm starts on the reference.
* Disturbance: "tau_d ... was given a value of 1 Nm ... modelling it like friction"
  (section 3.8.2). In (III.1) ``tau = M q'' + C q' + F + G + tau_d`` the disturbance is a
  load the actuators must overcome, so the applied external torque is ``-tau_d`` on both
  joints, from t = 0 (``TorqueStep(t=0, torque=-disturbance)``).
* Controllers (the thesis gives no gain values; critically damped, (III.22), with
  wn = 10 rad/s):

  - ``pd-ct``: PD computed torque (III.14) with the exact model, Kp = 100, Kv = 20;
  - ``pid-ct``: PID computed torque (III.32)-(III.34), Kp = 100, Kv = 20, Ki = 500
    (Routh: Ki < Kp Kv = 2000);
  - ``adaptive-ct``: adaptive computed torque (III.37), (III.51), Kp = 100, Kv = 20,
    adapting the two link masses from ``mass_factor`` (0.7) times the true ones,
    Gamma = ``gamma_act``, Q = I;
  - ``slotine-li``: Slotine-Li with Lambda = 10, K = 20, the same initial estimate,
    Gamma = ``gamma_sl``.

  The two computed-torque controllers use the exact model, as the thesis does (its
  (III.25) uses M and N); the adaptive ones start from the wrong masses.
* Outputs: per controller the Result (position/velocity errors over time), the metrics
  of :func:`armbench.studies.error_metrics` (RMS, max |e|, final error, early and late
  maxima) and, in ``notes``, the adapted masses at the end.

The thesis's findings (section 4.5) are checked in ``tests/test_study_planar2link.py``
and discussed, with the numbers, in ``docs/controllers.md``.
"""

from __future__ import annotations

from typing import Any

from armbench.control.adaptive import AdaptiveComputedTorque
from armbench.control.computed_torque import ComputedTorque
from armbench.control.slotine_li import SlotineLi
from armbench.model import robots
from armbench.sim.events import TorqueStep
from armbench.sim.sensors import Sensors
from armbench.sim.simulate import Scenario, simulate
from armbench.studies.base import StudyResult, error_metrics, metrics_table
from armbench.studies.planar2link_path import thesis_reference
from armbench.util.errors import ValidationError

CONTROLLERS = ("pd-ct", "pid-ct", "adaptive-ct", "slotine-li")


def run(
    *,
    duration: float = 10.0,
    Ts: float = 1e-3,
    disturbance: float = 1.0,
    mass_factor: float = 0.7,
    Kp: float = 100.0,
    Kv: float = 20.0,
    Ki: float = 500.0,
    Lambda: float = 10.0,
    K: float = 20.0,
    gamma_act: float = 2000.0,
    gamma_sl: float = 5.0,
    q0: tuple[float, float] | None = None,
    controllers: tuple[str, ...] | list[str] | None = None,
    figures: bool = False,
    short: bool = False,
) -> StudyResult:
    """Run the study; every keyword is one of the module doc's settings. ``controllers``
    picks a subset of ``CONTROLLERS``; ``figures=True`` also draws the error figure;
    ``short=True`` is the 5 s variant (``duration`` is then ignored)."""
    if short:
        duration = 5.0
    chosen = tuple(CONTROLLERS if controllers is None else controllers)
    unknown = [c for c in chosen if c not in CONTROLLERS]
    if unknown:
        raise ValidationError(
            "controllers", f"unknown {unknown}; choose from {', '.join(CONTROLLERS)}"
        )
    if not mass_factor > 0:
        raise ValidationError("mass_factor", f"must be positive, got {mass_factor!r}")
    arm = robots.load("planar-2link")
    wrong = arm.perturbed(mass=mass_factor, name="planar-2link (estimate)")
    make = {
        "pd-ct": lambda: ComputedTorque(arm, Kp=Kp, Kd=Kv, Ts=Ts),
        "pid-ct": lambda: ComputedTorque(arm, Kp=Kp, Kd=Kv, Ki=Ki, Ts=Ts),
        "adaptive-ct": lambda: AdaptiveComputedTorque(wrong, Kp=Kp, Kd=Kv, Gamma=gamma_act, Ts=Ts),
        "slotine-li": lambda: SlotineLi(wrong, Lambda=Lambda, K=K, Gamma=gamma_sl, Ts=Ts),
    }
    events = tuple(TorqueStep(t=0.0, joint=j, torque=-float(disturbance)) for j in range(arm.n))
    ref = thesis_reference()
    results = {}
    metrics = {}
    notes: dict[str, Any] = {"true_masses": [lk.mass for lk in arm.links]}
    for label in chosen:
        sc = Scenario(
            robot=arm,
            controller=make[label](),
            reference=ref,
            duration=duration,
            sensors=Sensors.ideal(),
            events=events,
            q0=q0,
            qd0=None if q0 is None else (0.0, 0.0),
            name=f"planar-2link/{label}",
        )
        res = simulate(sc)
        results[label] = res
        metrics[label] = error_metrics(res)
        if "theta_final" in res.controller_stats:
            notes[f"{label}.masses_final"] = res.controller_stats["theta_final"].tolist()
            notes[f"{label}.masses_initial"] = res.controller_stats["theta0"].tolist()
    out = StudyResult(
        name="planar-2link",
        title="Planar 2-link arm: PD, PID, adaptive computed torque and Slotine-Li",
        results=results,
        metrics=metrics,
        tables=[metrics_table("Position error per controller and joint [rad]", metrics)],
        options=dict(
            duration=duration,
            Ts=Ts,
            disturbance=disturbance,
            mass_factor=mass_factor,
            Kp=Kp,
            Kv=Kv,
            Ki=Ki,
            Lambda=Lambda,
            K=K,
            gamma_act=gamma_act,
            gamma_sl=gamma_sl,
            q0=q0,
            controllers=chosen,
        ),
        notes=notes,
    )
    if figures:
        out.figure()
    return out
