"""Independent-joint (decentralized) partitioned PD / PID control of geared joints driven by
DC motors.

Source: the textbook chapter "Robotics Unit 3: Control of manipulators" (Craig-style chapter),
sections 8.5-8.8:

* Each joint with its motor and gear is a linear SISO second-order system (8.27)-(8.28),
  written on the joint side as ``J_eff q'' + B_eff q' = tau`` with
  ``J_eff = J_link + N^2 Jm`` (the rotor inertia reflected through the gear ratio N) and
  ``B_eff = Fv + N^2 Bm``. The rest of the arm (coupling inertia, Coriolis, gravity) is a
  disturbance to this model.
* Partitioned law, section 8.7: a model-based portion ``tau = alpha tau' + beta q'`` with
  ``alpha = J_eff``, ``beta = B_eff`` (8.34) and a servo portion
  ``tau' = qd'' + Kd e' + Kp e`` (8.38; the text's lower-case ``kv``, ``kp``: unit-inertia
  servo gains), so that ``e'' + Kd e' + Kp e = 0`` (8.40): ``Kp = wn^2``,
  ``Kd = 2 zeta wn`` (8.41)-(8.43).
* Partitioned PID, section 8.8: ``tau' = qd'' + Kd e' + Kp e + Ki int e`` (8.54), third
  order, stable iff ``Ki < Kp Kd`` (Routh; :func:`armbench.analysis.linear.require_pid_routh`).
* Constant load ``d`` at the joint: ``e_ss = d / (alpha Kp)`` for PD (8.47)-(8.51) (the
  text's ``K/Kp`` with the unit-inertia servo gain), zero with the integral (8.59).
* Structural resonance, (8.44)-(8.46), (8.52): with the lowest unmodelled resonance
  ``w_res = w0 sqrt(J0 / J_max)`` the servo must keep ``wn <= w_res / 2``,
  ``Kp <= (w0 / 2)^2 J0 / J_max``; :meth:`IndependentJoint.report` checks it through
  :func:`armbench.analysis.linear.resonance_kp_bound`.

``J_link`` defaults to the diagonal of the model's mass matrix at ``q_design`` (the zero
configuration moved inside the joint limits unless given), i.e. a constant effective
inertia as in the text; ``J_max`` in the report is the largest ``M_ii + N^2 Jm`` over 512
seeded random configurations within the joint limits plus ``q_design``.

Output "torque" is the motor torque at the joint, ``N Kt i`` (through the ideal current
loop for arms with motors), on which the simulator's rotor friction acts, which is why
``B_eff`` includes ``N^2 Bm`` (with ``include_rotor``); output "voltage" is the same torque
through the quasi-static inverse of the armature circuit
(:func:`armbench.model.terms.voltage_for_torque`: back-EMF only, no rotor terms), so the
rotor friction is compensated once, in ``beta``, for both outputs.
``gravity_compensation=True`` adds the model's ``g_hat(q)`` (not in the text, which treats
gravity as one more disturbance; the compiled :func:`armbench.model.chain.rnea`). The whole step
is one compiled function (:func:`independent_joint_step`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar, NamedTuple

import numpy as np
import pinocchio as pin

from armbench.analysis import linear as analysis
from armbench.control import params
from armbench.control.base import (
    JointTerms,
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
    "IndependentJoint",
    "IJParams",
    "IJMemory",
    "independent_joint_step",
]


class IJParams(NamedTuple):
    """Per-run constants of :func:`independent_joint_step`."""

    Kp: np.ndarray  # unit-inertia servo gains
    Kd: np.ndarray
    KiT: np.ndarray  # Ki Ts
    has_i: bool
    alpha: np.ndarray
    beta: np.ndarray
    gravity: bool  # add g_hat(q)
    voltage: bool  # output through the inverse actuator model
    chain: np.ndarray  # the model's chain records (armbench.model.chain.CHAIN)
    a0: np.ndarray  # gravity as a base acceleration
    joints: JointTerms


class IJMemory(NamedTuple):
    """The servo integral (updated in place) and scratch memory."""

    I: np.ndarray  # noqa: E741
    g: np.ndarray
    work: RNEAWork


@njit
def independent_joint_step(p, s, k, t, Ts, y, F, ref, u):  # pragma: no cover
    """tau = alpha (qd'' + Kd e' + Kp e + Ki int e) + beta q' per joint (8.34), (8.38),
    (8.54) (+ g_hat(q)); as a voltage through the inverse actuator model if asked."""
    y_q, y_qd = y.q, y.qd
    r = ref[0]
    r_q, r_qd, r_qdd = r.q, r.qd, r.qdd
    if p.gravity:
        w = s.work
        rnea(p.chain, p.a0, w, y_q, w.zero, w.zero, 1.0, s.g)
    for j in range(u.size):
        e = r_q[j] - y_q[j]
        v = r_qdd[j] + p.Kd[j] * (r_qd[j] - y_qd[j]) + p.Kp[j] * e
        if p.has_i:
            s.I[j] += p.KiT[j] * e
            v += s.I[j]
        tau = p.alpha[j] * v + p.beta[j] * y_qd[j]
        if p.gravity:
            tau = tau + s.g[j]
        if p.voltage:
            jt = p.joints
            tau = terms.voltage_for_torque(tau, y_qd[j], jt.N[j], jt.Kt[j], jt.Ke[j], jt.R[j])
        u[j] = tau


@dataclass(frozen=True, eq=False)
class IndependentJoint(KernelController):
    """Per-joint partitioned PD/PID, ``tau = alpha (qd'' + Kd e' + Kp e + Ki int e) + beta q'``.

    model: the controller's Robot (joint inertias, friction, actuators). wn > 0 [rad/s] and
    zeta >= 0: closed-loop natural frequency and damping ratio per joint (``Kp = wn^2``,
    ``Kd = 2 zeta wn``, unit-inertia servo gains); Ki >= 0 [1/s^3]: servo integral gain
    (PPID). J_link: link-side inertia per joint [kg m^2] (default: diag M(q_design));
    include_rotor: add N^2 Jm to alpha and N^2 Bm to beta; w_res0 [rad/s] and J_res0
    [kg m^2]: lowest structural resonance and the effective inertia it was measured at
    (default alpha), for :meth:`report`; gravity_compensation; output_kind "torque" or
    "voltage". :meth:`from_gains` builds it from ``Kp``, ``Kd`` instead of wn, zeta.
    """

    model: Robot = params.model()
    wn: Gain = param(10.0, unit="rad/s", text="closed-loop natural frequency", lo=0.0, strict=True)
    zeta: Gain = param(1.0, text="closed-loop damping ratio", lo=0.0)
    Ki: Gain = param(0.0, unit="1/s^3", text="servo integral gain", lo=0.0)
    J_link: Gain | None = param(
        None, unit="kg m^2", text="link inertia (none: diag M(q_design))", optional=True,
        lo=0.0, strict=True,
    )  # fmt: skip
    q_design: Gain | None = param(
        None, unit="rad", text="posture of the design inertia (none: zero, within the limits)",
        optional=True, lo=None,
    )  # fmt: skip
    include_rotor: bool = param(
        True, kind="flag", text="add the reflected rotor inertia and friction of the motors"
    )
    w_res0: Gain | None = param(
        None, unit="rad/s", text="lowest structural resonance", optional=True, lo=0.0,
        strict=True,
    )  # fmt: skip
    J_res0: Gain | None = param(
        None, unit="kg m^2", text="inertia the resonance was seen at", optional=True, lo=0.0,
        strict=True,
    )  # fmt: skip
    gravity_compensation: bool = param(False, kind="flag", text="add the model's gravity torque")

    name: ClassVar[str] = "independent-joint"
    summary: ClassVar[str] = (
        "Per-joint PD/PID servo tuned by natural frequency and damping (textbook design)."
    )
    outputs: ClassVar[tuple[str, ...]] = ("torque", "voltage")
    kernel: ClassVar[Any] = independent_joint_step

    def __post_init__(self) -> None:
        super().__post_init__()
        s = object.__setattr__
        m = self.model
        n = m.n
        Kp, Kd = self.wn**2, 2.0 * self.zeta * self.wn
        if np.any(self.Ki > 0):
            try:
                analysis.require_pid_routh(Kp, Kd, self.Ki)
            except ValidationError as exc:  # analysis names the textbook's kv
                msg = str(exc).split(": ", 1)[-1].replace("Kv", "Kd")
                raise ValidationError(exc.field.replace("Kv", "Kd"), msg) from None
        if self.output == "voltage" and not m.has_motors:
            raise ValidationError("output_kind", f"voltage output needs motors on {m.name}")
        if self.q_design is None:
            qd_ = np.clip(np.zeros(n), m.q_min, m.q_max)
        else:
            qd_ = np.array(self.q_design, dtype=float)  # per joint, checked by its Spec
        qd_.setflags(write=False)
        s(self, "q_design", qd_)
        if self.J_link is None:
            data = m.model.createData()
            J = np.diag(pin.crba(m.model, data, qd_)).copy()
        else:
            J = self.J_link
        rot = m.reflected_inertia if self.include_rotor else np.zeros(n)
        rot_b = np.array([0.0 if a is None else a.reflected_damping for a in m.actuators])
        alpha = J + rot
        beta = np.asarray(m.Fv, dtype=float).copy()
        if self.include_rotor:  # the rotor friction, for either output (module doc)
            beta = beta + rot_b
        if np.any(alpha <= 0):
            raise ValidationError("J_link", f"effective inertia must be > 0, got {alpha.tolist()}")
        for name, v in (("_Kp", Kp), ("_Kd", Kd), ("alpha", alpha), ("beta", beta)):
            v = np.array(v, dtype=float)
            v.setflags(write=False)
            s(self, name, v)
        if self.w_res0 is None and self.J_res0 is not None:
            raise ValidationError("J_res0", "only meaningful together with w_res0")

    # ------------------------------------------------------------------ presets / analysis
    @classmethod
    def from_gains(cls, model: Any, Kp: Any, Kd: Any, Ki: Any = 0.0, **kw: Any) -> IndependentJoint:
        """From unit-inertia servo gains (``wn = sqrt(Kp)``, ``zeta = Kd / (2 sqrt(Kp))``)."""
        Kp_ = gain_vector(Kp, None, "Kp")
        Kd_ = gain_vector(Kd, None, "Kd", allow_zero=True)
        wn = np.sqrt(Kp_)
        return cls(model=model, wn=wn, zeta=Kd_ / (2.0 * wn), Ki=Ki, **kw)

    @property
    def Kp(self) -> np.ndarray:
        """Unit-inertia servo position gain ``wn^2`` [1/s^2] per joint."""
        return self._Kp

    @property
    def Kd(self) -> np.ndarray:
        """Unit-inertia servo velocity gain ``2 zeta wn`` [1/s] per joint."""
        return self._Kd

    def J_max(self, samples: int = 512, seed: int = 0) -> np.ndarray:
        """Largest effective inertia ``M_ii + N^2 Jm`` seen by each joint over ``samples``
        random configurations within the joint limits (and ``q_design``)."""
        m = self.model
        data = m.model.createData()
        rng = np.random.default_rng(seed)
        lo = np.where(np.isfinite(m.q_min), m.q_min, -np.pi)
        hi = np.where(np.isfinite(m.q_max), m.q_max, np.pi)
        Q = np.vstack([self.q_design, lo + (hi - lo) * rng.random((samples, m.n))])
        best = np.zeros(m.n)
        for q in Q:
            best = np.maximum(best, np.diag(pin.crba(m.model, data, q)))
        rot = m.reflected_inertia if self.include_rotor else np.zeros(m.n)
        return best + rot

    def report(self) -> list[dict[str, Any]]:
        """Per joint: the model-based portion (alpha, beta), servo gains ``Kp``, ``Kd``,
        ``Ki``, the torque-level gains ``alpha Kp``/``alpha Kd``, the PD disturbance error
        per N m (8.51), ``J_max``
        and, when ``w_res0`` is given, the structural-resonance check (8.44)-(8.46), (8.52)
        from :func:`armbench.analysis.linear.resonance_kp_bound`."""
        Jmax = self.J_max()
        out = []
        for j in range(self.model.n):
            kp, kv, a = float(self._Kp[j]), float(self._Kd[j]), float(self.alpha[j])
            row: dict[str, Any] = {
                "joint": j,
                "alpha": a,
                "beta": float(self.beta[j]),
                "Kp": kp,
                "Kd": kv,
                "Ki": float(self.Ki[j]),
                "wn": float(self.wn[j]),
                "zeta": float(self.zeta[j]),
                "Kp_torque": a * kp,
                "Kd_torque": a * kv,
                "e_ss_per_Nm": analysis.pd_steady_state_error(1.0, kp, a)
                if not np.any(self.Ki > 0)
                else 0.0,
                "J_max": float(Jmax[j]),
            }
            if self.w_res0 is not None:
                J0 = a if self.J_res0 is None else float(self.J_res0[j])
                row["resonance"] = analysis.resonance_kp_bound(
                    float(self.w_res0[j]), J0, float(Jmax[j]), kp=kp, zeta=float(self.zeta[j])
                )
            out.append(row)
        return out

    # ------------------------------------------------------------------ interface
    def kernel_init(self, ctx: SimContext) -> tuple[Any, Any]:
        check_n(ctx, self.model.n, "the controller's model")
        n = self.model.n
        voltage = self.output == "voltage"
        params = IJParams(
            Kp=np.array(self._Kp),
            Kd=np.array(self._Kd),
            KiT=self.Ki * self.Ts,
            has_i=bool(np.any(self.Ki > 0)),
            alpha=np.array(self.alpha),
            beta=np.array(self.beta),
            gravity=bool(self.gravity_compensation),
            voltage=voltage,
            chain=chain(self.model),
            a0=gravity_a0(self.model),
            joints=joint_terms(self.model),
        )
        return params, IJMemory(np.zeros(n), np.zeros(n), RNEAWork.alloc(n))
