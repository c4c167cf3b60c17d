"""Excitation design: a periodic joint trajectory that makes the base regressor well
conditioned (Swevers, Ganseman, Tukel, De Schutter and Van Brussel, "Optimal robot
excitation and identification", IEEE Trans. Robotics and Automation 1997).

Each joint follows a finite Fourier series of ``harmonics`` terms on one fundamental
``w = 2 pi / period``::

    q_j(t)   = q0_j + sum_l  a_jl / (w l) sin(w l t) - b_jl / (w l) cos(w l t)
    qd_j(t)  = sum_l  a_jl cos(w l t) + b_jl sin(w l t)
    qdd_j(t) = sum_l -a_jl w l sin(w l t) + b_jl w l cos(w l t)

The last harmonic's coefficients are fixed by the others so that every period starts and
ends at rest (``sum_l a_jl = 0``: qd(0) = 0; ``sum_l l b_jl = 0``: qdd(0) = 0), so a run
can start from standstill and repeat it. The free coefficients minimise the condition
number of the stacked base regressor (unweighted, :mod:`armbench.identify.regressor`)
over ``samples`` evenly spaced times of one period, by SLSQP (``scipy.optimize.minimize``)
with finite-difference gradients. q, qd and qdd are linear in the coefficients, so the
limits are linear constraints on that time grid: q within the joint range less ``margin``
of it at each end, ``|qdd| <= qdd_max``, ``|qd| <= qd_max``; the result's oscillation is
then shrunk, if need be, so that they hold on a grid 8 times finer too.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import scipy.optimize

from armbench.identify.regressor import (
    BaseParameters,
    base_parameters,
    stacked_regressor,
    standard_parameters,
)
from armbench.model.robot import Robot
from armbench.util.errors import ValidationError

__all__ = ["Excitation", "FourierTrajectory", "condition_number", "excite", "sinusoid"]


@dataclass(frozen=True)
class FourierTrajectory:
    """q0 (n,), a and b (n, harmonics) of the series in the module docstring; period [s]."""

    period: float
    q0: np.ndarray
    a: np.ndarray
    b: np.ndarray

    @property
    def n(self) -> int:
        return int(self.q0.size)

    def evaluate(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """q, qd, qdd (K, n) at times ``t`` (K,)."""
        t = np.asarray(t, float)
        w = 2 * math.pi / self.period
        lw = w * np.arange(1, self.a.shape[1] + 1)  # (L,)
        s, c = np.sin(np.outer(t, lw)), np.cos(np.outer(t, lw))  # (K, L)
        q = self.q0 + s @ (self.a / lw).T - c @ (self.b / lw).T
        qd = c @ self.a.T + s @ self.b.T
        qdd = -s @ (self.a * lw).T + c @ (self.b * lw).T
        return q, qd, qdd

    def sample(self, dt: float, periods: int = 1) -> tuple[np.ndarray, ...]:
        """(t, q, qd, qdd) every ``dt`` s over ``periods`` periods, both ends included."""
        if not (dt > 0 and math.isfinite(dt)):
            raise ValidationError("dt", f"must be a positive time (s), got {dt!r}")
        K = int(round(periods * self.period / dt))
        t = np.arange(K + 1) * (periods * self.period / K)
        return (t, *self.evaluate(t))

    def to_dict(self) -> dict[str, Any]:
        return {
            "period": self.period,
            "q0": self.q0.tolist(),
            "a": self.a.tolist(),
            "b": self.b.tolist(),
        }


def condition_number(
    robot: Robot, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, base: BaseParameters
) -> float:
    """cond of the stacked base regressor at these samples."""
    W = base.columns(stacked_regressor(robot, q, qd, qdd, coulomb_velocity=base.coulomb_velocity))
    return float(np.linalg.cond(W.reshape(-1, base.rank)))


@dataclass(frozen=True)
class Excitation:
    """The designed trajectory, its condition number (on the design grid), that of the
    random start and of the hand-picked :func:`sinusoid` in the same limits, the limits it
    was designed within and how the optimiser ended; ``peak_torque``: the largest
    ``|tau_j| / tau_max_j`` the robot's own model needs along it (rotor inertia and
    friction included)."""

    trajectory: FourierTrajectory
    condition: float
    initial_condition: float
    sinusoid_condition: float
    q_range: np.ndarray  # (n, 2) the allowed range
    qd_max: np.ndarray
    qdd_max: np.ndarray
    peak_torque: float
    message: str
    robot: str

    def sample(self, dt: float, periods: int = 1) -> tuple[np.ndarray, ...]:
        return self.trajectory.sample(dt, periods)

    def scenario(
        self, *, dt: float = 0.01, periods: int = 2, kp: float = 400.0, name: str | None = None
    ) -> dict[str, Any]:
        """A scenario document that runs the excitation: the trajectory sampled every
        ``dt`` as a ``via_points`` reference (the clamped cubic spline: the series starts
        and ends at rest), ``periods`` periods, under computed torque (Kp ``kp``, Kd
        ``2 sqrt(kp)``: critically damped); ``name`` defaults to ``excitation-ROBOT``."""
        t, q, _, _ = self.sample(dt, periods)
        return {
            "name": name or f"excitation-{self.robot}",
            "description": (
                f"Fourier excitation ({self.trajectory.a.shape[1]} harmonics, period "
                f"{self.trajectory.period:g} s), base regressor condition number "
                f"{self.condition:.4g}"
            ),
            "duration": float(t[-1]),
            "robot": {"name": self.robot},
            "reference": {
                "kind": "via_points",
                "interpolation": "cubic",
                "points": q.tolist(),
                "times": t.tolist(),
            },
            "controllers": [
                {
                    "name": "computed-torque",
                    "label": "CT",
                    "gains": {"Kp": kp, "Kd": 2.0 * math.sqrt(kp)},
                }
            ],
        }

    def write(self, path: str | os.PathLike[str], **kw: Any) -> Path:
        """Write :meth:`scenario` as a TOML scenario file (``armbench run PATH``), named
        after the file unless ``name`` is given."""
        from armbench.io.toml import write_document

        kw.setdefault("name", Path(path).stem)
        return write_document(
            path, self.scenario(**kw), header="written by armbench.identify.excitation"
        )


def _vector(v: Any, n: int, name: str) -> np.ndarray:
    a = (
        np.broadcast_to(np.asarray(v, dtype=float), (n,)).copy()
        if np.ndim(v) == 0
        else np.asarray(v, float)
    )
    if a.shape != (n,) or not np.all(np.isfinite(a)) or np.any(a <= 0):
        raise ValidationError(name, f"must be a positive number or {n} of them, got {v!r}")
    return a


def _limits(
    robot: Robot, qd_max: Any, qdd_max: Any, margin: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(q_low, q_high, qd_max, qdd_max) per joint: the range less ``margin`` of it at each
    end (an infinite range: +-pi)."""
    if not 0 <= margin < 0.5:
        raise ValidationError("margin", f"must be in [0, 0.5), got {margin!r}")
    n = robot.n
    vmax = robot.qd_max.copy() if qd_max is None else _vector(qd_max, n, "qd_max")
    amax = _vector(qdd_max, n, "qdd_max")
    lo = np.maximum(robot.q_min, -math.pi)
    hi = np.minimum(robot.q_max, math.pi)
    span = hi - lo
    return lo + margin * span, hi - margin * span, vmax, amax


def _within(
    tr: FourierTrajectory,
    t: np.ndarray,
    qlo: np.ndarray,
    qhi: np.ndarray,
    vmax: np.ndarray,
    amax: np.ndarray,
) -> FourierTrajectory:
    """``tr`` with its oscillation about q0 shrunk by the one factor (<= 1) that keeps
    q, qd, qdd within the limits at the times ``t`` (a scale keeps the start at rest)."""
    q, qd, qdd = tr.evaluate(t)
    dev = q - tr.q0
    with np.errstate(divide="ignore", invalid="ignore"):
        room = np.where(
            dev > 0, (qhi - tr.q0) / dev, np.where(dev < 0, (qlo - tr.q0) / dev, np.inf)
        )
        s = min(
            1.0,
            float(np.min(room)),
            float(np.min(vmax / np.abs(qd).max(axis=0))),
            float(np.min(amax / np.abs(qdd).max(axis=0))),
        )
    if s >= 1.0:
        return tr
    return FourierTrajectory(tr.period, tr.q0, tr.a * s, tr.b * s)


def sinusoid(
    robot: Robot,
    *,
    period: float = 10.0,
    qd_max: Any = None,
    qdd_max: Any = 10.0,
    margin: float = 0.05,
) -> FourierTrajectory:
    """The hand-picked excitation :func:`excite` is measured against: joint j (0-based)
    one sine of frequency (j + 1) / period about the middle of its range, as large as the
    limits allow (the smallest of the half range, ``qd_max / w`` and ``qdd_max / w^2``)."""
    qlo, qhi, vmax, amax = _limits(robot, qd_max, qdd_max, margin)
    n = robot.n
    w = 2 * math.pi / period * np.arange(1, n + 1)
    A = np.minimum.reduce([0.5 * (qhi - qlo), vmax / w, amax / w**2])
    a = np.zeros((n, n))
    a[np.arange(n), np.arange(n)] = A * w  # q = q0 + a / (w l) sin(w l t) at l = j + 1
    return FourierTrajectory(float(period), 0.5 * (qlo + qhi), a, np.zeros((n, n)))


def excite(
    robot: Robot,
    *,
    period: float = 10.0,
    harmonics: int = 5,
    qd_max: Any = None,
    qdd_max: Any = 10.0,
    margin: float = 0.05,
    samples: int = 100,
    seed: int = 0,
    maxiter: int = 100,
    base: BaseParameters | None = None,
) -> Excitation:
    """Design the excitation of ``robot`` (module docstring). ``qd_max`` defaults to the
    joints' own; ``qdd_max`` [rad/s^2 or m/s^2]; ``margin``: the fraction of each joint's
    range kept free at both ends (infinite ranges: +-pi); ``samples``: design grid points
    per period; ``seed``: the random start (coefficients drawn, then scaled into the
    limits)."""
    if not (math.isfinite(period) and period > 0):
        raise ValidationError("period", f"must be a positive time (s), got {period!r}")
    if not (isinstance(harmonics, int) and harmonics >= 2):
        raise ValidationError("harmonics", f"must be an integer >= 2, got {harmonics!r}")
    if not (isinstance(samples, int) and samples >= 10):
        raise ValidationError("samples", f"must be an integer >= 10, got {samples!r}")
    n, L = robot.n, harmonics
    qlo, qhi, vmax, amax = _limits(robot, qd_max, qdd_max, margin)
    if base is None:
        base = base_parameters(robot)

    # x = (q0 (n), a (n, L-1), b (n, L-1)); the last harmonic closes the start-at-rest sums
    nx = n + 2 * n * (L - 1)

    def coeffs(x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        q0 = x[:n]
        af = x[n : n + n * (L - 1)].reshape(n, L - 1)
        bf = x[n + n * (L - 1) :].reshape(n, L - 1)
        a = np.column_stack([af, -af.sum(axis=1)])
        b = np.column_stack([bf, -(bf * np.arange(1, L)).sum(axis=1) / L])
        return q0, a, b

    def traj(x: np.ndarray) -> FourierTrajectory:
        q0, a, b = coeffs(x)
        return FourierTrajectory(period, q0, a, b)

    def linear_maps(t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(K n, nx) matrices taking x to q, qd, qdd (rows: time-major, joint-minor)."""
        E = np.eye(nx)
        cols = [traj(E[i]).evaluate(t) for i in range(nx)]
        return tuple(np.stack([c[k].reshape(-1) for c in cols], axis=1) for k in range(3))  # type: ignore[return-value]

    t_design = np.arange(samples) * (period / samples)
    t_check = np.arange(8 * samples) * (period / (8 * samples))
    Pq, Pv, Pa = linear_maps(t_design)
    qlo_k, qhi_k = np.tile(qlo, samples), np.tile(qhi, samples)
    v_k, a_k = np.tile(vmax, samples), np.tile(amax, samples)
    G = np.vstack([Pq, -Pq, Pv, -Pv, Pa, -Pa])
    h = np.concatenate([qhi_k, -qlo_k, v_k, v_k, a_k, a_k])  # G x <= h
    cons = [{"type": "ineq", "fun": lambda x: h - G @ x, "jac": lambda x: -G}]

    def objective(x: np.ndarray) -> float:
        q, qd, qdd = traj(x).evaluate(t_design)
        c = condition_number(robot, q, qd, qdd, base)
        return math.log(c) if math.isfinite(c) else 1e3

    # a random start scaled to half the allowed box: feasible, and every column excited
    rng = np.random.default_rng(seed)
    x0 = np.zeros(nx)
    x0[:n] = 0.5 * (qlo + qhi)
    x0[n:] = rng.normal(size=nx - n)
    shape = np.concatenate([np.zeros(n), x0[n:]])
    worst = max(
        np.max(np.abs(Pq @ shape) / np.tile(0.5 * (qhi - qlo), samples)),
        np.max(np.abs(Pv @ shape) / v_k),
        np.max(np.abs(Pa @ shape) / a_k),
    )
    x0[n:] *= 0.5 / worst
    c0 = math.exp(objective(x0))
    res = scipy.optimize.minimize(
        objective, x0, method="SLSQP", constraints=cons, options={"maxiter": maxiter}
    )
    x = res.x if res.fun < objective(x0) else x0
    tr = _within(traj(x), t_check, qlo, qhi, vmax, amax)
    q, qd, qdd = tr.evaluate(t_check)
    tau = stacked_regressor(robot, q, qd, qdd) @ standard_parameters(robot)
    hand = sinusoid(robot, period=period, qd_max=vmax, qdd_max=amax, margin=margin)
    qs, qds, qdds = tr.evaluate(t_design)
    qh, qdh, qddh = hand.evaluate(t_design)
    return Excitation(
        trajectory=tr,
        condition=condition_number(robot, qs, qds, qdds, base),
        initial_condition=c0,
        sinusoid_condition=condition_number(robot, qh, qdh, qddh, base),
        q_range=np.column_stack([qlo, qhi]),
        qd_max=vmax,
        qdd_max=amax,
        peak_torque=float(np.max(np.abs(tau) / robot.tau_max)),
        message=str(res.message),
        robot=robot.name,
    )
