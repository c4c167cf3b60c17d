"""Study "stanford": the Stanford-arm thesis - decentralized MRAC (controls 1, 2, 3),
computed torque with a 10 % inertia mismatch, and the rule-based supervisor.

Source: the thesis on model reference adaptive control of the Stanford manipulator with a
rule-based supervisor, chapters 3-5 and the Appendix.

* Arm: the first three joints (R, R, P) of the Stanford arm with the Appendix' motors
  and gears (``armbench.model.robots.load("stanford")``, see that module for every number),
  voltage-driven, RK4 with 2.5 ms sampling (one RK4 step per sample, as the thesis'
  "integration step size of 2.5 msec"), ideal sensors.
* Controllers (section 4.1): ``control 1/2/3`` = :class:`~armbench.control.mrac.MRAC`
  with subsystem model 1/2/3 (11/3/7 parameters), c = 0.5, lam = 0.98, F(0) = 10000 I,
  initial a and b0 from the nominal model at the start, every coupling parameter zero;
  ``computed torque`` = Eq. (3.1), Kp = 100, Kv = 20, its model's inertia matrix 10 %
  high (link masses and inertias x 1.1, so H, C and g of the model are all 1.1 times the
  arm's; the thesis' fitted curve for f + g is not reproduced), its torque turned into
  the armature voltage by the exact inverse actuator model
  (:class:`~armbench.control.voltage_drive.VoltageDrive`) so that every controller
  drives the same amplifiers; ``supervisor`` =
  :class:`~armbench.control.supervisor.RuleBasedSupervisor` over control 1 (robust)
  and control 2 (default) with the thesis' constants.

The thesis only draws its trajectories (Figs. 4.4, 4.6, 4.8, 4.11, 5.2, lost in the text);
each is built here from rest-to-rest parabolic moves (constant acceleration, then its
opposite: the "parabolic" profiles of the thesis) with the described properties:

1. ``parabolic`` (Figs. 4.4-4.5): large, fast joint motions, (0, 1.0, 0.5) to
   (1.5, 2.0, 0.9) in 1 s (peak 3 rad/s, 2 rad/s, 0.8 m/s), then 0.5 s at rest;
   ``step`` (Figs. 4.6-4.7): a step of (0.02, 0.02, 0.01) from rest at t = 0, 1 s (the
   drives saturate for the first samples; larger steps drive the deadbeat loop of every
   adaptive control into a saturated limit cycle, see docs/stanford-study.md).
2. ``effective-inertia`` (Figs. 4.8-4.10): a 0.2 s learning signal (each joint out and
   back by 0.01 rad / 0.005 m), rest until 0.25 s, then a 1.2 s motion (0, 0.2, 0.4) to
   (1.2, 1.6, 1.0), the boom from nearly vertical to horizontal and out, that multiplies
   joint 1's effective inertia h11 (with the rotor's N^2 Jm) about threefold; its
   accelerations jump at the midpoint, t = 0.85 s, the instant the thesis names.
3. ``coupling-inertia`` (Figs. 4.11-4.14): the learning signal, then joint 1 swings
   0 -> 1.2 -> 0 rad in two 0.8 s moves (peak 3 rad/s) with the boom horizontal (q2 =
   pi/2) while joint 3 extends slowly (0.7 -> 0.9 m over 1.6 s): joint 1's motion loads
   joint 3 with a large centrifugal force m q3 q1'^2, the "large coupling inertia
   torques on joint 3"; 2 s. Errors after the learning period are also tabulated
   (Fig. 4.14).
4. ``grasp`` (Figs. 4.15-4.16): case 2's trajectory, a 5.4 kg cube (0.1 m side, its
   centre 0.05 m beyond the tool) grasped at t = 0.6 s (a Payload event; the controllers
   are not told); adaptive controls only, as in the thesis.
5. ``supervisor`` (Figs. 5.2-5.6): 3.6 s; the arm starts (0.02, -0.02, 0.01) off the
   reference, which rests for 0.4 s; 0.4-2.0 s a coupling-rich part like case 3 (joint 1
   0 -> 1.2 -> 0 rad, boom horizontal, joint 3 0.7 -> 0.9 m); rest while approaching the
   object; grasp of the cube at 2.4 s; 2.5-3.5 s an effective-inertia move (to
   (0.8, 1.2, 0.5)); a power failure (zero volts) for 4 samples at 3.0 s. Control 1,
   control 2 and the supervisor.

Outputs: the Results, a table of RMS and peak position error per case and controller, a
table of the thesis' findings each marked reproduced or not with the numbers and the
reason, the supervisor's choices, and figures like the thesis' (errors per controller and
joint, true inertias and parameter estimates, the supervisor's choice over time).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from armbench.control.computed_torque import ComputedTorque
from armbench.control.supervisor import ROBUST, RuleBasedSupervisor
from armbench.control.voltage_drive import VoltageDrive
from armbench.model import robots
from armbench.motion.trajectory import Step, Trajectory
from armbench.sim.events import Payload, PowerFailure
from armbench.sim.plant import PlantOptions
from armbench.sim.result import Result
from armbench.sim.sensors import Sensors
from armbench.sim.simulate import Scenario, simulate
from armbench.studies import stanford_thesis
from armbench.studies.base import StudyResult
from armbench.util.errors import ValidationError

TS = 2.5e-3
CASES = ("parabolic", "step", "effective-inertia", "coupling-inertia", "grasp", "supervisor")
CUBE_MASS = 5.4
CUBE_SIDE = 0.1
LEARN = 0.2  # the learning signal's length [s]
STEP = np.array([0.02, 0.02, 0.01])  # the step of case 1 [rad, rad, m]


class Parabolic(Trajectory):
    """Piecewise-constant acceleration per joint: knots ``t`` (m+1,), accelerations
    ``qdd`` (m, n) on [t_i, t_i+1), start ``q0`` at rest; exact q, qd by integration.
    Built by :func:`moves`."""

    def __init__(self, q0: Any, t: Any, qdd: Any):
        q0 = np.array(q0, dtype=float)
        t = np.array(t, dtype=float)
        A = np.array(qdd, dtype=float).reshape(t.size - 1, q0.size)
        dt = np.diff(t)
        v = np.zeros((t.size, q0.size))
        q = np.zeros((t.size, q0.size))
        q[0] = q0
        for i in range(dt.size):
            v[i + 1] = v[i] + A[i] * dt[i]
            q[i + 1] = q[i] + v[i] * dt[i] + A[i] * dt[i] ** 2 / 2
        self._set(n=q0.size, duration=float(t[-1]), knots=t, acc=A, qk=q, vk=v)

    def _evaluate(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        i = np.clip(np.searchsorted(self.knots, t, side="right") - 1, 0, self.acc.shape[0] - 1)
        dt = (t - self.knots[i])[:, None]
        A = self.acc[i]
        return self.qk[i] + self.vk[i] * dt + A * dt**2 / 2, self.vk[i] + A * dt, A.copy()


def moves(q0: Any, plan: list[tuple[int, float, float, float]], duration: float) -> Parabolic:
    """A :class:`Parabolic` from rest-to-rest moves ``(joint, t0, T, D)``: joint moves by
    D over [t0, t0 + T], accelerating at 4 D / T^2 for T/2 and decelerating for T/2."""
    q0 = np.array(q0, dtype=float)
    knots = {0.0, float(duration)}
    for _, t0, T, _ in plan:
        knots |= {t0, t0 + T / 2, t0 + T}
    t = np.array(sorted(k for k in knots if k <= duration))
    mid = (t[:-1] + t[1:]) / 2
    A = np.zeros((mid.size, q0.size))
    for j, t0, T, D in plan:
        a = 4 * D / T**2
        A[(mid >= t0) & (mid < t0 + T / 2), j] += a
        A[(mid >= t0 + T / 2) & (mid < t0 + T), j] -= a
    return Parabolic(q0, t, A)


def learning(amplitude: tuple[float, ...]) -> list[tuple[int, float, float, float]]:
    """The learning signal (section 4.3.1): each joint out by ``amplitude`` and back,
    two 0.1 s parabolic moves, over the first 0.2 s."""
    half = LEARN / 2
    return [m for j, d in enumerate(amplitude) for m in ((j, 0.0, half, d), (j, half, half, -d))]


def reference(case: str) -> tuple[Trajectory, float, np.ndarray | None]:
    """(reference, duration, q0 of the arm or None: on the reference) of a case."""
    if case == "parabolic":
        plan = [(0, 0.0, 1.0, 1.5), (1, 0.0, 1.0, 1.0), (2, 0.0, 1.0, 0.4)]
        return moves((0.0, 1.0, 0.5), plan, 1.5), 1.5, None
    if case == "step":
        q0 = np.array([0.0, 1.0, 0.5])
        return Step(q0, q0 + STEP, 0.0), 1.0, q0
    learn = learning((0.01, 0.01, 0.005))
    if case in ("effective-inertia", "grasp"):
        plan = learn + [(0, 0.25, 1.2, 1.2), (1, 0.25, 1.2, 1.4), (2, 0.25, 1.2, 0.6)]
        return moves((0.0, 0.2, 0.4), plan, 1.6), 1.6, None
    if case == "coupling-inertia":
        plan = learn + [(0, 0.2, 0.8, 1.2), (0, 1.0, 0.8, -1.2), (2, 0.2, 1.6, 0.2)]
        return moves((0.0, math.pi / 2, 0.7), plan, 2.0), 2.0, None
    if case == "supervisor":
        plan = [
            (0, 0.4, 0.8, 1.2),
            (0, 1.2, 0.8, -1.2),
            (2, 0.4, 1.6, 0.2),
            (0, 2.5, 1.0, 0.8),
            (1, 2.5, 1.0, 1.2 - math.pi / 2),
            (2, 2.5, 1.0, -0.4),
        ]
        ref = moves((0.0, math.pi / 2, 0.7), plan, 3.6)
        return ref, 3.6, np.array(ref.evaluate(0.0)[0]) + np.array([0.02, -0.02, 0.01])
    raise ValidationError("cases", f"unknown case {case!r}; known: {', '.join(CASES)}")


def cube() -> Payload:
    """The 5.4 kg cube of section 4.3.3 (side 0.1 m, I = m s^2 / 6 about its centre)."""
    i = CUBE_MASS * CUBE_SIDE**2 / 6
    return Payload(
        t=0.6,
        mass=CUBE_MASS,
        com=(0.0, 0.0, CUBE_SIDE / 2),
        inertia=((i, 0, 0), (0, i, 0), (0, 0, i)),
    )


def controllers_for(case: str, arm: Any) -> dict[str, Any]:
    """The controllers each case compares (module doc)."""
    mrac = {f"control {k}": stanford_thesis.mrac(k, model=arm) for k in (1, 2, 3)}
    if case == "grasp":
        return mrac
    if case == "supervisor":
        return {
            "control 1": mrac["control 1"],
            "control 2": mrac["control 2"],
            "supervisor": RuleBasedSupervisor(robust=mrac["control 1"], default=mrac["control 2"]),
        }
    model = arm.perturbed(mass=1.1, inertia=1.1, name="stanford (model, H x 1.1)")
    ct = ComputedTorque(model=model, Kp=100.0, Kd=20.0, Ts=TS)
    return {**mrac, "computed torque": VoltageDrive(inner=ct, model=arm)}


def events_for(case: str) -> tuple:
    if case == "grasp":
        return (cube(),)
    if case == "supervisor":
        return (Payload(**{**_payload_kw(cube()), "t": 2.4}), PowerFailure(t=3.0, samples=4))
    return ()


def _payload_kw(p: Payload) -> dict[str, Any]:
    return {"t": p.t, "mass": p.mass, "com": p.com, "inertia": p.inertia}


# ------------------------------------------------------------------ metrics and findings


def _window(res: Result, t0: float = 0.0, t1: float = math.inf) -> np.ndarray:
    return (res.t >= t0 - 1e-9) & (res.t <= t1 + 1e-9)


def rms_peak(res: Result, t0: float = 0.0, t1: float = math.inf) -> tuple[np.ndarray, np.ndarray]:
    """Per-joint RMS and peak |position error| over [t0, t1]."""
    e = res.e[_window(res, t0, t1)]
    return np.sqrt(np.mean(e**2, axis=0)), np.max(np.abs(e), axis=0)


def score(rms: np.ndarray) -> float:
    """One number per controller: the geometric mean of the per-joint RMS errors (the
    ranking it gives does not depend on the units of the prismatic joint)."""
    return float(np.exp(np.mean(np.log(np.maximum(rms, 1e-300)))))


def settling_time(res: Result, tol: np.ndarray) -> float:
    """The last time any joint's |e| exceeds ``tol`` (per joint) [s]."""
    out = np.abs(res.e) > tol
    k = np.flatnonzero(out.any(axis=1))
    return float(res.t[k[-1]]) if k.size else 0.0


def choice_windows(choice: np.ndarray, t: np.ndarray) -> list[dict[str, Any]]:
    """For each window of the thesis' supervisor policy, the fraction of samples on the
    thesis' choice, per joint."""
    thesis = [(0.0, 0.4, 2), (0.4, 2.58, 1), (2.58, 3.0, 2), (3.0, 3.6, 1)]
    rows = []
    for t0, t1, c in thesis:
        w = (t[: choice.shape[0]] >= t0) & (t[: choice.shape[0]] < t1)
        frac = (choice[w] == c).mean(axis=0) if w.any() else np.full(choice.shape[1], np.nan)
        rows.append({"t0": t0, "t1": t1, "thesis": c, "agreement": frac})
    return rows


ADAPTIVE = ("control 1", "control 2", "control 3")


def _spread_note(s: dict[str, float]) -> str:
    """Why a ranking among the adaptive controls says little, when it does not."""
    ad = [s[c] for c in ADAPTIVE if c in s]
    if len(ad) < 2:
        return ""
    ratio = max(ad) / min(ad)
    others = [v for c, v in s.items() if c == "computed torque"]
    note = f"the adaptive controls lie within a factor {ratio:.2f} of each other"
    if others:
        note += f", {min(others) / max(ad):.0f}x below the next controller"
    return note


def _verdict(s: dict[str, float], expected: str, among: list[str]) -> tuple[bool, str]:
    best = min(among, key=lambda c: s[c])
    if best == expected:
        return True, ""
    why = f"{best} is best; {expected}'s figure is {s[expected] / s[best]:.2f}x its"
    note = _spread_note(s)
    return False, why + ("; " + note if note else "")


def findings(out: dict[str, dict[str, Result]]) -> list[list[Any]]:
    """The thesis' findings against ours: [finding, ours, reproduced, reason]. Errors are
    compared by :func:`score` (geometric mean of the per-joint RMS errors)."""
    rows: list[list[Any]] = []

    def scores(case: str, t0: float = 0.0) -> dict[str, float]:
        return {c: score(rms_peak(r, t0)[0]) for c, r in out[case].items()}

    def fmt(s: dict[str, float], unit: str = "") -> str:
        return ", ".join(f"{c} {v:.3g}{unit}" for c, v in sorted(s.items(), key=lambda kv: kv[1]))

    def add(finding: str, ours: str, verdict: tuple[bool, str]) -> None:
        rows.append([finding, ours, verdict[0], verdict[1]])

    if "parabolic" in out:
        s = scores("parabolic")
        add(
            "model 2 gives the best performance in the fast parabolic motion (Fig. 4.5)",
            f"geomean RMS error: {fmt(s)}",
            _verdict(s, "control 2", list(s)),
        )
    if "step" in out:
        st = {c: settling_time(r, STEP * 0.02) for c, r in out["step"].items()}
        add(
            "model 2 converges fastest after a step (Fig. 4.7)",
            f"2 % settling time: {fmt(st, ' s')}",
            _verdict(st, "control 2", list(st)),
        )
    if "effective-inertia" in out:
        s = scores("effective-inertia", LEARN)
        ok = s["control 2"] < s["control 1"] and s["control 3"] < s["control 1"]
        why = (
            ""
            if ok
            else (
                f"control 2 / control 1 = {s['control 2'] / s['control 1']:.2f}, "
                f"control 3 / control 1 = {s['control 3'] / s['control 1']:.2f}; " + _spread_note(s)
            )
        )
        add(
            "controls 2 and 3 beat control 1 in effective-inertia tracking (Fig. 4.10)",
            f"geomean RMS after the learning signal: {fmt(s)}",
            (ok, why),
        )
        worst = max(s, key=s.get)  # type: ignore[arg-type]
        add(
            "computed torque (10 % inertia error) is the worst in effective-inertia tracking",
            f"worst: {worst}",
            (
                worst == "computed torque",
                "" if worst == "computed torque" else f"{worst} is worse than computed torque",
            ),
        )
    if "coupling-inertia" in out:
        s = scores("coupling-inertia", LEARN)
        add(
            "control 1 is best for coupling inertia (Figs. 4.13-4.14)",
            f"geomean RMS after the learning signal: {fmt(s)}",
            _verdict(s, "control 1", list(s)),
        )
    if "grasp" in out:
        s = scores("grasp", 0.6)
        add(
            "control 1 is best for the grasp of the 5.4 kg cube (Fig. 4.16)",
            f"geomean RMS after the grasp: {fmt(s)}",
            _verdict(s, "control 1", list(s)),
        )
    if "supervisor" in out and "supervisor" in out["supervisor"]:
        sup = out["supervisor"]["supervisor"]
        wins = choice_windows(np.asarray(sup.controller_stats["choice"]), sup.t)
        agree = np.array([w["agreement"] for w in wins])  # (windows, n)
        ok = bool(np.all(agree >= 0.5))
        text = "; ".join(
            f"{w['t0']:g}-{w['t1']:g} s control {w['thesis']}: "
            + "/".join(f"{a:.0%}" for a in w["agreement"])
            for w in wins
        )
        bad = [
            f"{w['t0']:g}-{w['t1']:g} s"
            for w, a in zip(wins, agree, strict=True)
            if np.any(a < 0.5)
        ]
        why = (
            ""
            if ok
            else (
                f"no majority for the thesis' choice in {', '.join(bad)}: Rule 4's s_i and "
                "Rule 2's premise are lost in the text and rebuilt (controllers/supervisor.py); "
                "Rule 4 fires only where the coupling disturbance grows 1.8-fold in 3 "
                "samples, which on this trajectory is rare, so the default (control 2) "
                "holds most samples"
            )
        )
        add(
            "supervisor: control 2 for 0-0.4 s, control 1 for 0.4-2.58 s, control 2 for "
            "2.58-3.0 s, control 1 for 3.0-3.6 s (section 5.3)",
            f"share of samples on the thesis' choice (joints 1/2/3): {text}",
            (ok, why),
        )
        s = scores("supervisor", 0.4)
        add(
            "the supervisor yields the least deviation over the task (Figs. 5.5-5.6)",
            f"geomean RMS after 0.4 s: {fmt(s)}",
            _verdict(s, "supervisor", list(s)),
        )
    return rows


# ------------------------------------------------------------------ figures


def _figures(out: dict[str, dict[str, Result]], arm: Any, refs: dict[str, Any]) -> dict[str, Any]:
    from matplotlib.figure import Figure

    figs: dict[str, Any] = {}
    units = ("rad", "rad", "m")
    # the references (Figs. 4.4, 4.6, 4.8, 4.11, 5.2)
    fig = Figure(figsize=(11, 7))
    axes = fig.subplots(len(refs), 1, squeeze=False)[:, 0]
    for ax, (case, (ref, dur)) in zip(axes, refs.items(), strict=True):
        t = np.arange(0.0, dur + TS / 2, TS)
        q = ref.evaluate(t)[0]
        for j in range(3):
            ax.plot(t, q[:, j], label=f"q{j + 1} [{units[j]}]")
        ax.set_ylabel(case, fontsize=8)
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize=7, ncol=3)
    axes[-1].set_xlabel("t [s]")
    fig.suptitle("Reference trajectories (Figs. 4.4, 4.6, 4.8, 4.11, 5.2 rebuilt)")
    fig.tight_layout()
    figs["references"] = fig
    # position errors per case, controller and joint (Figs. 4.5, 4.7, 4.10, 4.13, 4.16, 5.3)
    for case, res in out.items():
        fig = Figure(figsize=(9, 7))
        axes = fig.subplots(3, 1, sharex=True)
        for label, r in res.items():
            for j in range(3):
                axes[j].plot(r.t, r.e[:, j], lw=1, label=label)
        for j in range(3):
            axes[j].set_ylabel(f"e{j + 1} [{units[j]}]")
            axes[j].grid(True, alpha=0.3)
        axes[0].legend(fontsize=7)
        axes[-1].set_xlabel("t [s]")
        fig.suptitle(f"Position errors: {case}")
        fig.tight_layout()
        figs[f"errors-{case}"] = fig
    # inertias and estimates (Figs. 4.9, 4.12, 4.15)
    for case, pair in (
        ("effective-inertia", (0, 0)),
        ("coupling-inertia", (2, 0)),
        ("grasp", (2, 2)),
    ):
        if case not in out:
            continue
        res = out[case]
        r0 = next(iter(res.values()))
        fig = Figure(figsize=(9, 6))
        ax1, ax2 = fig.subplots(2, 1, sharex=True)
        plant = (
            arm.with_payload(**{k: v for k, v in _payload_kw(cube()).items() if k != "t"})
            if case == "grasp"
            else arm
        )
        H = np.array(
            [
                (plant if (case != "grasp" or t >= 0.6) else arm).mass_matrix(q)
                for t, q in zip(r0.t, r0.q_ref, strict=True)
            ]
        )
        ax1.plot(r0.t, H[:, 0, 0], label="h11")
        ax1.plot(r0.t, H[:, 1, 1], label="h22")
        ax1.plot(r0.t, H[:, 2, 2], label="h33")
        ax1.plot(r0.t, H[:, 0, 2], label="h13")
        ax1.plot(r0.t, H[:, 1, 2], label="h23")
        ax1.set_ylabel("inertia [kg m^2, kg m, kg]")
        ax1.legend(fontsize=7, ncol=5)
        ax1.grid(True, alpha=0.3)
        j = pair[0]
        for label, r in res.items():
            st = r.controller_stats
            if "theta_log" not in st:
                continue
            k = np.asarray(st["theta_log_k"])
            ax2.plot(
                r.t[k], np.asarray(st["theta_log"])[:, j, 0], label=f"{label}: b0 of joint {j + 1}"
            )
        ax2.set_ylabel("estimated b0")
        ax2.set_xlabel("t [s]")
        ax2.legend(fontsize=7)
        ax2.grid(True, alpha=0.3)
        fig.suptitle(f"Inertia along the reference and the estimate of b0: {case}")
        fig.tight_layout()
        figs[f"inertia-{case}"] = fig
    # the supervisor's choices (Figs. 5.5-5.6 and the policy of section 5.3)
    if "supervisor" in out and "supervisor" in out["supervisor"]:
        r = out["supervisor"]["supervisor"]
        st = r.controller_stats
        ch, rule = np.asarray(st["choice"]), np.asarray(st["rule"])
        t = r.t[: ch.shape[0]]
        fig = Figure(figsize=(9, 7))
        axes = fig.subplots(4, 1, sharex=True)
        for j in range(3):
            axes[0].step(t, ch[:, j] + 0.05 * j, where="post", label=f"joint {j + 1}")
            axes[1].plot(t, rule[:, j] + 0.1 * j, ".", ms=2, label=f"joint {j + 1}")
            axes[2 if j < 2 else 3].plot(r.t, r.e[:, j], lw=1, label=f"e{j + 1}")
        axes[0].set_yticks([1, 2], ["control 1", "control 2"])
        axes[0].legend(fontsize=7, ncol=3)
        axes[1].set_ylabel("rule fired")
        axes[2].set_ylabel("e1, e2 [rad]")
        axes[3].set_ylabel("e3 [m]")
        for ax in axes:
            ax.grid(True, alpha=0.3)
        for ax in axes[2:]:
            ax.legend(fontsize=7)
        axes[-1].set_xlabel("t [s]")
        fig.suptitle("Supervisor: choice per joint, rule that decided, errors")
        fig.tight_layout()
        figs["supervisor-choice"] = fig
    return figs


# ------------------------------------------------------------------ run


def run(
    *,
    cases: tuple[str, ...] | list[str] | None = None,
    short: bool = False,
    figures: bool = True,
    figure_dir: str | None = None,
) -> StudyResult:
    """Run the study (module doc). ``cases``: a subset of ``CASES``; ``short``: each case
    cut to its first 0.4 s (a quick check of the machinery, not of the findings);
    ``figures``: draw the figures (``StudyResult.figures``); ``figure_dir``: also write
    them there as PNG."""
    chosen = tuple(CASES if cases is None else cases)
    unknown = [c for c in chosen if c not in CASES]
    if unknown:
        raise ValidationError("cases", f"unknown {unknown}; known: {', '.join(CASES)}")
    arm = robots.load("stanford")
    out: dict[str, dict[str, Result]] = {}
    refs: dict[str, Any] = {}
    results: dict[str, Result] = {}
    rows: list[list[Any]] = []
    for case in chosen:
        ref, duration, q0 = reference(case)
        if short:
            duration = min(duration, 0.4)
        refs[case] = (ref, duration)
        evs = tuple(e for e in events_for(case) if e.t <= duration)
        out[case] = {}
        for label, ctrl in controllers_for(case, arm).items():
            sc = Scenario(
                robot=arm,
                controller=ctrl,
                reference=ref,
                duration=duration,
                Ts=TS,
                plant=PlantOptions(substeps=1),
                sensors=Sensors.ideal(),
                events=evs,
                q0=q0,
                qd0=None if q0 is None else np.zeros(3),
                name=f"stanford/{case}/{label}",
            )
            res = simulate(sc)
            out[case][label] = res
            results[f"{case}: {label}"] = res
            rms, peak = rms_peak(res)
            rows.append([case, label, *(1e3 * rms).tolist(), *(1e3 * peak).tolist()])
    table = {
        "title": "RMS and peak position error per case and controller [mrad, mrad, mm]",
        "columns": ["Case", "Controller"]
        + [f"RMS q{j + 1}" for j in range(3)]
        + [f"peak q{j + 1}" for j in range(3)],
        "rows": rows,
        "best": [None, None] + ["min"] * 6,
    }
    found = findings(out) if not short else []
    ftable = {
        "title": "The thesis' findings against ours",
        "columns": ["Finding (thesis)", "Ours", "Reproduced", "Reason when not"],
        "rows": [[f, o, "yes" if ok else "no", why] for f, o, ok, why in found],
        "best": [None] * 4,
    }
    notes: dict[str, Any] = {}
    if "supervisor" in out and "supervisor" in out["supervisor"]:
        st = out["supervisor"]["supervisor"].controller_stats
        notes["supervisor.switches"] = np.asarray(st["switches"]).tolist()
        notes["supervisor.fraction_control_1"] = np.asarray(st["fraction_robust"]).tolist()
        failed = np.flatnonzero(np.asarray(st["input_failed"]).any(axis=1))
        notes["supervisor.input_failure_detected_at_s"] = (failed * TS).round(4).tolist()
        notes["supervisor.samples_on_control_1_per_rule"] = {
            f"rule {k}": int(
                ((np.asarray(st["rule"]) == k) & (np.asarray(st["choice"]) == ROBUST)).sum()
            )
            for k in (1, 2, 3, 4)
        }
    for case, res in out.items():
        for label, r in res.items():
            if "n_params" in r.controller_stats:
                notes[f"{case}: {label}.n_params"] = r.controller_stats["n_params"]
    study = StudyResult(
        name="stanford",
        title="Stanford arm: decentralized MRAC (controls 1-3), computed torque, "
        "rule-based supervisor",
        results=results,
        tables=[table, ftable] if found else [table],
        notes=notes,
        options=dict(cases=chosen, short=short),
        extra={"by_case": out, "findings": found},
    )
    if figures:
        study.figures.update(_figures(out, arm, refs))
        if figure_dir is not None:
            d = Path(figure_dir)
            d.mkdir(parents=True, exist_ok=True)
            for name, fig in study.figures.items():
                fig.savefig(d / f"{name}.png", dpi=110)
    return study
