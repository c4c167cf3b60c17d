"""Computed-torque control (inverse dynamics + PD or PID outer loop).

Sources:

* Thesis (the thesis "Control of a robot manipulator"), (III.9)-(III.22) and (III.14):
  ``tau = M(q) (qd'' + Kv e' + Kp e) + N(q, q')``, error dynamics
  ``e'' + Kv e' + Kp e = 0`` (III.15); critically damped ``Kv = 2 sqrt(Kp)`` (III.22).
  PID outer loop (III.32)-(III.34): ``v = qd'' + Kv e' + Kp e + Ki eps``, ``eps' = e``,
  characteristic polynomial ``s^3 + Kv s^2 + Kp s + Ki`` per joint, stable iff
  ``Ki < Kp Kv`` (Routh; the extracted (III.33) lost the minus sign of ``-Kv``).
  The sources' velocity gain ``Kv`` is the field ``Kd`` here (one name for the derivative
  or velocity gain across armbench).
* SCORBOT paper (the paper "Trajectory Tracking and Disturbance Rejection Performance Analysis of
Classical and Advanced Controllers for a SCORBOT Robot"), Eq. (6)-(8) and Table 2
  (Kp 4000/12000/16000, Kv 0.8/0.2/0.2): ``tau = M_hat (qd'' + Kd e' + Kp e) + C_hat +
  G_hat + F_hat(q')``.
* Textbook (8.60)-(8.69); Stanford thesis 3.1 (10 % inertia mismatch, Kp = 100, Kv = 20).

Implementation: ``tau = model.inverse_dynamics(q, q', v)``, i.e. the recursive
Newton-Euler algorithm (``M_hat v + C_hat q' + g_hat``, the compiled
:func:`armbench.model.chain.rnea`) plus the model's friction ``F_hat(q')``
(:func:`armbench.model.terms.friction`) unless ``friction_compensation=False``, ``v`` the
outer-loop acceleration; the whole step is one compiled function (:func:`ct_step`). For
arms with motors the torque command is the motor's torque at the joint ``N Kt i``, through
the simulator's current loop or through
:class:`~armbench.control.voltage_drive.VoltageDrive` alike (its inverse is the armature
circuit's only), and the link then also carries the reflected rotor inertia ``N^2 Jm`` and
rotor friction ``N^2 Bm q'``;
``include_rotor=True`` (default) adds ``diag(N^2 Jm) v + N^2 Bm q'`` so that the
cancellation is exact: this law is the one place the rotor terms are compensated.
Measured ``q, q'`` are used throughout.

Table 2's velocity gains are far below critical damping (zeta = Kd / (2 sqrt(Kp)) =
0.0063 / 0.00091 / 0.00079): :meth:`ComputedTorque.report` gives the implied damping ratios
and the sampled-data closed-loop poles of the ideal double integrator with zero-order hold,
whose spectral radius exceeds 1 for all three joints at Ts = 1 ms: with those gains the
exactly linearized loop is unstable unless the plant supplies the damping.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar, NamedTuple

import numpy as np

from armbench.analysis import linear as analysis
from armbench.control import params
from armbench.control.base import (
    SimContext,
    check_n,
    gain_vector,
    joint_terms,
)
from armbench.control.kernel import KernelController
from armbench.control.params import Gain, param
from armbench.model import terms
from armbench.model.chain import RNEAWork, chain, gravity_a0, rnea
from armbench.model.robot import Robot
from armbench.util.errors import ValidationError
from armbench.util.jit import njit

__all__ = [
    "ComputedTorque",
    "CTParams",
    "CTMemory",
    "KnownTerms",
    "critically_damped",
    "ct_step",
    "sampled_poles",
]


class KnownTerms(NamedTuple):
    """The terms a model-based controller adds to its rigid-body torque as known, per
    joint: the reflected rotor inertia ``N^2 Jm`` times an acceleration and the rotor
    friction ``N^2 Bm qd`` (``use_rot``: ``include_rotor`` on an arm with motors), and the
    model's joint friction ``F(qd)`` (``use_fric``), all from :mod:`armbench.model.terms`.
    ``rot`` is zero where the controller's model already carries the rotor inertia."""

    rot: np.ndarray  # N^2 Jm
    N: np.ndarray
    Bm: np.ndarray
    Fv: np.ndarray
    Fc_pos: np.ndarray
    Fc_neg: np.ndarray
    inv_vc: np.ndarray
    use_rot: bool
    use_fric: bool

    @classmethod
    def of(
        cls, model: Any, include_rotor: bool, friction: bool, *, rotor_inertia: bool = True
    ) -> KnownTerms:
        """The known terms of ``model`` (a Robot); ``rotor_inertia=False`` leaves the
        inertia term out (for a controller whose own model carries it as armature)."""
        jt = joint_terms(model)
        rot = np.array(model.reflected_inertia, dtype=float)
        has_f = bool(np.any(model.Fv) or np.any(model.Fc_pos) or np.any(model.Fc_neg))
        return cls(
            rot=rot if rotor_inertia else np.zeros_like(rot),
            N=jt.N,
            Bm=jt.Bm,
            Fv=jt.Fv,
            Fc_pos=jt.Fc_pos,
            Fc_neg=jt.Fc_neg,
            inv_vc=jt.inv_vc,
            use_rot=bool(include_rotor and np.any(rot > 0)),
            use_fric=bool(friction and has_f),
        )

    def add(self, tau: np.ndarray, a: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """A new array: ``tau`` plus the known terms at acceleration ``a``, speed ``qd``
        (the same sums, in the same order, as :func:`add_known`)."""
        out = np.array(tau, dtype=float)
        if self.use_rot:
            out += self.rot * a + terms.rotor_damping(qd, self.N, self.Bm)
        if self.use_fric:
            out += terms.friction(qd, self.Fv, self.Fc_pos, self.Fc_neg, self.inv_vc)
        return out


@njit
def add_known(k, j, tau, a, qd):  # pragma: no cover - numba
    """Joint j's torque ``tau`` plus the known terms ``k`` (:class:`KnownTerms`) at
    acceleration ``a`` and speed ``qd`` (scalars)."""
    if k.use_rot:
        tau += k.rot[j] * a + terms.rotor_damping(qd, k.N[j], k.Bm[j])
    if k.use_fric:
        tau += terms.friction(qd, k.Fv[j], k.Fc_pos[j], k.Fc_neg[j], k.inv_vc[j])
    return tau


class CTParams(NamedTuple):
    """Per-run constants of :func:`ct_step`."""

    Kp: np.ndarray
    Kd: np.ndarray
    KiT: np.ndarray  # Ki Ts
    has_i: bool
    chain: np.ndarray  # the model's chain records (armbench.model.chain.CHAIN)
    a0: np.ndarray  # gravity as a base acceleration
    known: KnownTerms
    aw: np.ndarray  # (n,) bool: anti-windup on the joint (it has a motor)
    tau_max: np.ndarray  # N Kt I_max [N m]
    k_v: np.ndarray  # N Kt / R: joint torque per volt at stall [N m / V]
    k_e: np.ndarray  # Ke N: back EMF per joint speed [V s / rad]
    V_max: np.ndarray


class CTMemory(NamedTuple):
    """The outer loop's integral (updated in place) and scratch memory."""

    I: np.ndarray  # noqa: E741
    v: np.ndarray  # the outer-loop acceleration of the sample
    work: RNEAWork


@njit
def ct_step(p, s, k, t, Ts, y, F, ref, u):  # pragma: no cover - numba
    """One computed-torque sample: ``v = qd'' + Kd e' + Kp e (+ Ki int e)``,
    ``u = RNEA(q, q', v) + known terms``."""
    y_q, y_qd = y.q, y.qd
    r = ref[0]
    r_q, r_qd, r_qdd = r.q, r.qd, r.qdd
    v = s.v
    for j in range(u.size):
        e = r_q[j] - y_q[j]
        v[j] = r_qdd[j] + p.Kd[j] * (r_qd[j] - y_qd[j]) + p.Kp[j] * e
        if p.has_i:
            s.I[j] += p.KiT[j] * e
            v[j] += s.I[j]
    rnea(p.chain, p.a0, s.work, y_q, y_qd, v, 1.0, u)
    for j in range(u.size):
        u[j] = add_known(p.known, j, u[j], v[j], y_qd[j])
        if p.has_i and p.aw[j]:
            # clamping: a sample whose torque exceeds what the motor can give at this speed
            # (current limit, or the supply less the back EMF) does not integrate further
            # into the limit (the plant would saturate and the integral wind up)
            e = r_q[j] - y_q[j]
            hi = min(p.tau_max[j], p.k_v[j] * (p.V_max[j] - p.k_e[j] * y_qd[j]))
            lo = max(-p.tau_max[j], p.k_v[j] * (-p.V_max[j] - p.k_e[j] * y_qd[j]))
            if (u[j] > hi and e > 0.0) or (u[j] < lo and e < 0.0):
                s.I[j] -= p.KiT[j] * e


def critically_damped(Kp: Any) -> np.ndarray:
    """``Kd = 2 sqrt(Kp)``, the critically damped velocity gain (thesis (III.22),
    textbook (8.69))."""
    return 2.0 * np.sqrt(gain_vector(Kp, None, "Kp"))


def sampled_poles(Kp: float, Kd: float, Ts: float, Ki: float = 0.0) -> np.ndarray:
    """Closed-loop poles (z-plane) of one exactly linearized joint: the double integrator
    ``e'' = -v`` with ``v`` held over each sample (zero-order hold) and
    ``v_k = Kd e'_k + Kp e_k (+ Ki eps_k)``, ``eps_{k+1} = eps_k + Ts e_{k+1}``."""
    T = float(Ts)
    if Ki == 0.0:
        A = np.array(
            [[1.0 - Kp * T * T / 2, T - Kd * T * T / 2], [-Kp * T, 1.0 - Kd * T]], dtype=float
        )
    else:
        # state (e, e', eps), eps updated with the new error (backward rectangle)
        Ad = np.array(
            [
                [1.0 - Kp * T * T / 2, T - Kd * T * T / 2, -Ki * T * T / 2],
                [-Kp * T, 1.0 - Kd * T, -Ki * T],
                [0.0, 0.0, 1.0],
            ]
        )
        A = Ad.copy()
        A[2] = Ad[2] + T * Ad[0]
    return np.linalg.eigvals(A)


# the model-based laws' feed-forward switches (computed torque and the adaptive laws)
def friction_param() -> Any:
    return param(True, kind="flag", text="add the model's friction to the feed-forward")


def rotor_param() -> Any:
    return param(
        True, kind="flag", text="add the reflected rotor inertia and friction of the motors"
    )


@dataclass(frozen=True, eq=False)
class ComputedTorque(KernelController):
    """``tau = M_hat(q) v + C_hat(q, q') q' + g_hat(q) + F_hat(q')``,
    ``v = qd'' + Kd e' + Kp e (+ Ki int e)``.

    model: the controller's Robot (exact: the plant itself; estimated:
    ``robot.perturbed(inertia=1.1)`` etc.). Kp > 0 [1/s^2], Kd >= 0 [1/s], Ki >= 0 [1/s^3]
    (unit-inertia outer-loop gains, scalars or per joint; Ki > 0 needs Ki < Kp Kd).
    friction_compensation: include the model's friction; include_rotor: add the
    reflected rotor inertia and friction of the model's actuators.
    Presets: :meth:`critical` (the papers' settings live in their studies:
    :mod:`armbench.studies.scorbot_paper`, :mod:`armbench.studies.stanford_thesis`).
    """

    model: Robot = params.model()
    Kp: Gain = param(unit="1/s^2", text="servo position gain", lo=0.0, strict=True)
    Kd: Gain = param(unit="1/s", text="servo velocity gain", lo=0.0)
    Ki: Gain = param(0.0, unit="1/s^3", text="servo integral gain (needs Ki < Kp Kd)", lo=0.0)
    friction_compensation: bool = friction_param()
    include_rotor: bool = rotor_param()
    anti_windup: bool = param(
        True, kind="flag",
        text="with Ki: no integration into a torque the model's motor cannot give",
    )  # fmt: skip

    name: ClassVar[str] = "computed-torque"
    summary: ClassVar[str] = (
        "Inverse-dynamics control: the model cancels the arm, a PD (or PID) servo remains."
    )
    kernel: ClassVar[Any] = ct_step

    def __post_init__(self) -> None:
        super().__post_init__()
        if np.any(self.Ki > 0):
            try:
                analysis.require_pid_routh(self.Kp, self.Kd, self.Ki)
            except ValidationError as exc:  # analysis names the textbook's Kv
                msg = str(exc).split(": ", 1)[-1].replace("Kv", "Kd")
                raise ValidationError(exc.field.replace("Kv", "Kd"), msg) from None

    @classmethod
    def critical(cls, model: Any, Kp: Any, **kw: Any) -> ComputedTorque:
        """Critically damped PD outer loop, ``Kd = 2 sqrt(Kp)``."""
        return cls(model=model, Kp=Kp, Kd=critically_damped(Kp), **kw)

    @property
    def damping_ratio(self) -> np.ndarray:
        """``zeta = Kd / (2 sqrt(Kp))`` per joint, of ``e'' + Kd e' + Kp e = 0``."""
        return self.Kd / (2.0 * np.sqrt(self.Kp))

    def report(self) -> list[dict[str, Any]]:
        """Per joint: ``wn = sqrt(Kp)``, ``zeta``, the continuous-time poles, and the
        sampled-data poles at ``Ts`` (:func:`sampled_poles`) with their spectral radius."""
        out = []
        for j in range(self.model.n):
            kp, kv, ki = float(self.Kp[j]), float(self.Kd[j]), float(self.Ki[j])
            zc = sampled_poles(kp, kv, self.Ts, ki)
            cont = np.roots([1.0, kv, kp, ki] if ki > 0 else [1.0, kv, kp])
            out.append(
                {
                    "joint": j,
                    "wn": float(np.sqrt(kp)),
                    "zeta": float(kv / (2.0 * np.sqrt(kp))),
                    "poles": cont.tolist(),
                    "sampled_poles": zc.tolist(),
                    "spectral_radius": float(np.max(np.abs(zc))),
                    "sampled_stable": bool(np.max(np.abs(zc)) < 1.0),
                }
            )
        return out

    def kernel_init(self, ctx: SimContext) -> tuple[Any, Any]:
        check_n(ctx, self.model.n, "the controller's model")
        n = self.model.n
        params = CTParams(
            Kp=np.array(self.Kp),
            Kd=np.array(self.Kd),
            KiT=self.Ki * self.Ts,
            has_i=bool(np.any(self.Ki > 0)),
            chain=chain(self.model),
            a0=gravity_a0(self.model),
            known=KnownTerms.of(self.model, self.include_rotor, self.friction_compensation),
            **self._limits(),
        )
        return params, CTMemory(np.zeros(n), np.zeros(n), RNEAWork.alloc(n))

    def _limits(self) -> dict[str, np.ndarray]:
        """The motors' torque limits as the model states them (anti-windup), per joint."""
        n = self.model.n
        out = {k: np.zeros(n) for k in ("tau_max", "k_v", "k_e", "V_max")}
        aw = np.zeros(n, np.bool_)
        for j, a in enumerate(self.model.actuators):
            if a is None or not self.anti_windup:
                continue
            m = a.motor
            aw[j] = True
            out["tau_max"][j] = a.tau_max
            out["k_v"][j] = a.ratio * m.Kt / m.R
            out["k_e"][j] = m.Ke * a.ratio
            out["V_max"][j] = m.V_max
        return {"aw": aw, **out}
