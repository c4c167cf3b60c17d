"""Study ``force``: force and interaction control against a compliant wall.

Source: the textbook chapter "Robotics Unit 3: Control of manipulators", Sections 8.12-8.14
(Eqs. 8.72-8.111, Example 8.5), and the lecture's hybrid force/position control. Four
cases, each against an :class:`~armbench.sim.environment.Environment` (a wall of stiffness k_e
and damping b_e, force on the joints through J^T F), the force read by a wrist sensor:

* ``mass-spring``: the textbook's mass against a spring (Fig. 8.17) on a 1-DOF slider,
  force control by Eq. 8.82, a 10 N force step; the response beside the analytic
  second-order one (wn^2 = Kp_f + k_e / m, 2 zeta wn = Kd_f).
* ``example-8.5``: impedance control tau = J^T (Kp E + Kd E') (Eq. 8.91, Example 8.5: the
  RR arm, no gravity loading) pushing a wall at x = 1.2 m towards x_d = 1.23 m; the steady
  force beside k_eq (x_d - x_e), k_eq = Kp k_e / (Kp + k_e).
* ``hybrid``: hybrid position/force control (Eq. 8.83, C = diag(1, 0)) on the 2-DOF
  Cartesian arm: the tool slides 0.4 m along the wall (x, a quintic) while pushing 10 N
  across it (y), a set-point step to 20 N at 2.5 s; noisy, filtered, quantized sensor.
* ``unknown-stiffness``: the wall is twice as stiff as believed and 2 cm nearer than
  believed; the pure impedance scheme with an inner position loop (Eqs. 8.99-8.107) with
  its reference from the estimates keeps the force error of Eq. 8.107, the direct adaptive
  impedance law (Eqs. 8.108-8.111) drives it to zero.

Per run the report lists the final force and its closed form where there is one, the
force RMS error after first contact, the peak (impact) force and the 2 % settling time of
the force after first contact. ``figures=True`` adds the force plots (``figures["force"]``).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from armbench.control.force import (
    AdaptiveImpedance,
    ForceControl,
    ForceSetpoint,
    HybridForcePosition,
    Impedance,
    PureImpedance,
)
from armbench.model import robots
from armbench.motion import trajectory as tr
from armbench.sim.environment import Environment, mass_spring_arm
from armbench.sim.force_sensor import ForceSensor
from armbench.sim.result import Result
from armbench.sim.sensors import Sensors
from armbench.sim.simulate import Scenario, simulate
from armbench.studies.base import StudyResult

CASES = ("mass-spring", "example-8.5", "hybrid", "unknown-stiffness")


def force_metrics(t: np.ndarray, f: np.ndarray, f_d: np.ndarray, band: float = 0.02) -> dict:
    """Force figures of one run along the controlled direction: ``rms`` of f_d - f after
    first contact, ``peak`` force, ``settling`` time from first contact (or the last
    set-point step, if later) until f stays within ``band`` of the final set-point (NaN if
    it never does), ``final`` force."""
    touching = np.flatnonzero(f > 0)
    if touching.size == 0:
        nan = math.nan
        return {"rms": float(np.sqrt(np.mean(f_d**2))), "peak": 0.0, "settling": nan,
                "final": 0.0, "contact": nan}  # fmt: skip
    k0 = int(touching[0])
    e = f_d[k0:] - f[k0:]
    steps = np.flatnonzero(np.diff(f_d) != 0)
    ks = max(k0, int(steps[-1]) + 1) if steps.size else k0
    late = f_d[ks:] - f[ks:]
    out_band = np.flatnonzero(np.abs(late) > band * max(abs(float(f_d[-1])), 1e-12))
    if out_band.size and out_band[-1] == late.size - 1:
        settling = math.nan
    else:
        settling = float(t[ks + out_band[-1] + 1] - t[ks]) if out_band.size else 0.0
    return {
        "rms": float(np.sqrt(np.mean(e**2))),
        "peak": float(np.max(f)),
        "settling": settling,
        "final": float(f[-1]),
        "contact": float(t[k0]),
    }


def _along(res: Result, axis: int, sign: float = -1.0) -> np.ndarray:
    """The force the tool applies on the wall along a base axis (f = -F)."""
    return sign * res.contact["F"][:, axis]


def run(
    *,
    cases: tuple[str, ...] | list[str] | None = None,
    figures: bool = False,
    short: bool = False,
) -> StudyResult:
    """Run the study (module doc); ``cases`` picks a subset of ``CASES``; ``short=True``
    shortens every run (the test variant)."""
    from armbench.util.errors import ValidationError

    chosen = tuple(CASES if cases is None else cases)
    unknown = [c for c in chosen if c not in CASES]
    if unknown:
        raise ValidationError("cases", f"unknown {unknown}; choose from {', '.join(CASES)}")
    scale = 0.5 if short else 1.0
    results: dict[str, Result] = {}
    rows: list[list[Any]] = []
    traces: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray, Any]] = {}
    notes: dict[str, Any] = {}

    def record(label: str, res: Result, f: np.ndarray, f_d: np.ndarray, closed: float) -> None:
        m = force_metrics(res.t, f, f_d)
        results[label] = res
        # the peak between samples too: the plant's largest |F| over every RK4 stage
        peak = max(m["peak"], float(res.contact.get("F_peak", m["peak"])))
        rows.append([label, float(f_d[-1]), m["final"], closed, m["rms"], peak,
                     m["settling"]])  # fmt: skip
        traces[label] = (res.t, f, f_d, closed)

    if "mass-spring" in chosen:
        ke, Kp_f, zeta, m, fd = 1000.0, 600.0, 0.4, 1.0, 10.0
        wn = math.sqrt(Kp_f + ke / m)
        env = Environment(point=(0.0, 0.0, 0.0), normal=(-1.0, 0.0, 0.0), ke=ke)
        arm = mass_spring_arm(m)
        c = ForceControl(model=arm, direction=(1, 0, 0), ke=ke, Kp_f=Kp_f, Kd_f=2 * zeta * wn,
                         f_d=fd, Ts=1e-4)  # fmt: skip
        sc = Scenario(robot=arm, controller=c, reference=tr.Constant(np.zeros(1)),
                      duration=0.6 * scale + 0.2, q0=np.zeros(1), sensors=Sensors.ideal(),
                      environment=env, name="mass-spring")  # fmt: skip
        res = simulate(sc)
        f = _along(res, 0)
        wd = wn * math.sqrt(1 - zeta**2)
        ana = fd * (1 - np.exp(-zeta * wn * res.t) * (np.cos(wd * res.t) + zeta
                    / math.sqrt(1 - zeta**2) * np.sin(wd * res.t)))  # fmt: skip
        notes["mass-spring: max |f - analytic 2nd order| [N]"] = float(np.max(np.abs(f - ana)))
        record("mass-spring / force control 8.82", res, f, np.full(f.size, fd), fd)

    if "example-8.5" in chosen:
        arm = robots.load("planar-2link", g=0.0)
        ke, Kp, xe, xd = 5e3, 2000.0, 1.2, 1.23
        env = Environment(point=(xe, 0, 0), normal=(-1, 0, 0), ke=ke, be=30.0)
        q0, q_d = arm.ik(np.array([1.1, 0.6, 0.0])), arm.ik(np.array([xd, 0.6, 0.0]))
        c = Impedance(model=arm, Kp=Kp, Kd=80.0, axes=(0, 1), gravity=False)
        sc = Scenario(robot=arm, controller=c, reference=tr.Quintic(q0, q_d, 0.5),
                      duration=2.0 * scale, q0=q0, sensors=Sensors.ideal(), environment=env,
                      name="example-8.5")  # fmt: skip
        res = simulate(sc)
        f = _along(res, 0)
        closed = Kp * ke / (Kp + ke) * (xd - xe)
        record("example-8.5 / impedance 8.91", res, f, np.full(f.size, closed), closed)

    if "hybrid" in chosen:
        arm = robots.load("cartesian-2")
        env = Environment(point=(0, 0.5, 0), normal=(0, -1, 0), ke=1e4, be=20.0, mu=0.0)
        T = 4.0 * scale
        fd = ForceSetpoint(((0.0, (0.0, 10.0)), (T * 0.625, (0.0, 20.0))))
        c = HybridForcePosition(model=arm, C=(1, 0), Kp=400.0, Kd=40.0, Kp_f=400.0, Ki_f=0.0,
                                Kd_f=40.0, ke=1e4, f_d=fd)  # fmt: skip
        ref = tr.Quintic(np.array([0.2, 0.5]), np.array([0.6, 0.5]), T / 2)
        sensor = ForceSensor(noise=0.2, tau=0.002, resolution=0.01)
        sc = Scenario(robot=arm, controller=c, reference=ref, duration=T,
                      q0=np.array([0.2, 0.495]), sensors=Sensors.ideal(), environment=env,
                      force_sensor=sensor, name="hybrid")  # fmt: skip
        res = simulate(sc)
        f = _along(res, 1)
        f_d = np.array([fd.at(t, 2)[1] for t in res.t])
        notes["hybrid: position RMS along the wall [m]"] = float(
            np.sqrt(np.mean((res.q[:, 0] - res.q_ref[:, 0]) ** 2))
        )
        record("hybrid / Cartesian arm 8.83", res, f, f_d, 20.0)

    if "unknown-stiffness" in chosen:
        arm = robots.load("cartesian-2")
        ke, xe, fd, k, Kp = 2e4, 0.5, 10.0, 1000.0, 2e4  # Kp: the inner joint PD's
        ke_hat, xe_hat = 1e4, 0.52  # believed half as stiff and 2 cm further away
        env = Environment(point=(0, xe, 0), normal=(0, -1, 0), ke=ke, be=20.0)
        common = dict(model=arm, mass=1.0, damping=80.0, stiffness=k, Kp=Kp,
                      Kd=2 * math.sqrt(Kp), f_d=(0.0, fd))  # fmt: skip
        g0 = xe_hat + fd / ke_hat + fd / k
        kw = dict(robot=arm, duration=4.0 * scale, q0=np.array([0.3, 0.4]),
                  sensors=Sensors.ideal(), environment=env)  # fmt: skip
        fixed = PureImpedance(**common)
        x_r = g0 - fd / k  # the fixed scheme's reference: x_e^ + f_d / k_e^
        rf = simulate(Scenario(controller=fixed, reference=tr.Constant(np.array([0.3, x_r])),
                               name="fixed impedance", **kw))  # fmt: skip
        f_fixed = _along(rf, 1)
        eps = f_fixed[-1] / Kp
        closed = fd - PureImpedance.steady_state_error(fd, k, ke, xe, x_r, eps)
        record("unknown ke / fixed impedance 8.107", rf, f_fixed, np.full(f_fixed.size, fd),
               closed)  # fmt: skip
        ad = AdaptiveImpedance(**common, force_axis=1, xe_hat=xe_hat, ke_hat=ke_hat, wp=1.0,
                               a1=5e-3)  # fmt: skip
        ra = simulate(Scenario(controller=ad, reference=tr.Constant(np.array([0.3, g0])),
                               name="adaptive impedance", **kw))  # fmt: skip
        f_ad = _along(ra, 1)
        record("unknown ke / adaptive impedance 8.108", ra, f_ad, np.full(f_ad.size, fd), fd)
        notes["adaptive: final g [m], Kp_f [m/N], Kd_f [m s/N]"] = {
            k: round(v, 6) for k, v in ra.controller_stats.items()
        }

    table = {
        "title": "Force control against a compliant wall",
        "columns": [
            "Run",
            "f_d [N]",
            "final f [N]",
            "closed form [N]",
            "force RMS error [N]",
            "peak |F| [N] (over the integration stages)",
            "settling (2 %) [s]",
        ],  # fmt: skip
        "rows": rows,
        "best": [None, None, None, None, "min", "min", "min"],
    }
    out = StudyResult(
        name="force",
        title="Force and interaction control (textbook 8.72-8.111, Example 8.5)",
        results=results,
        tables=[table],
        notes="\n".join(f"{k}: {v}" for k, v in notes.items()),
        options={"cases": list(chosen), "short": short},
        extra={"traces": traces},
    )
    if figures:
        out.figures["force"] = _figure(traces)
    return out


def _figure(traces: dict) -> Any:
    from matplotlib.figure import Figure

    fig = Figure(figsize=(10, 2.4 * max(1, len(traces))))
    axes = fig.subplots(max(1, len(traces)), 1, squeeze=False)[:, 0]
    for ax, (label, (t, f, f_d, closed)) in zip(axes, traces.items(), strict=False):
        ax.plot(t, f, lw=1, label="contact force")
        ax.plot(t, f_d, lw=1, ls="--", label="set-point")
        if closed is not None and math.isfinite(closed):
            ax.axhline(closed, color="k", lw=0.6, ls=":", label="closed form")
        ax.set_title(label, fontsize=9)
        ax.set_ylabel("f [N]")
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize=7)
    axes[-1].set_xlabel("t [s]")
    fig.tight_layout()
    return fig
