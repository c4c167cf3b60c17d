"""Independent-joint (decentralized) partitioned PD / PID control of geared joints driven by
DC motors.

Source: ``textbook-control-of-manipulators.txt`` (Craig-style chapter), sections 8.5-8.8:

* Each joint with its motor and gear is a linear SISO second-order system (8.27)-(8.28),
  written on the joint side as ``J_eff q'' + B_eff q' = tau`` with
  ``J_eff = J_link + N^2 Jm`` (the rotor inertia reflected through the gear ratio N) and
  ``B_eff = Fv + N^2 Bm``. The rest of the arm (coupling inertia, Coriolis, gravity) is a
  disturbance to this model.
* Partitioned law, section 8.7: a model-based portion ``tau = alpha tau' + beta q'`` with
  ``alpha = J_eff``, ``beta = B_eff`` (8.34) and a servo portion
  ``tau' = qd'' + kv e' + kp e`` (8.38), so that ``e'' + kv e' + kp e = 0`` (8.40):
  ``kp = wn^2``, ``kv = 2 zeta wn`` (8.41)-(8.43).
* Partitioned PID, section 8.8: ``tau' = qd'' + kv e' + kp e + ki int e`` (8.54), third
  order, stable iff ``ki < kp kv`` (Routh; :func:`armbench.analysis.require_pid_routh`).
* Constant load ``d`` at the joint: ``e_ss = d / (alpha kp)`` for PD (8.47)-(8.51) (the
  text's ``K/Kp`` with the unit-inertia servo gain), zero with the integral (8.59).
* Structural resonance, (8.44)-(8.46), (8.52): with the lowest unmodelled resonance
  ``w_res = w0 sqrt(J0 / J_max)`` the servo must keep ``wn <= w_res / 2``,
  ``kp <= (w0 / 2)^2 J0 / J_max``; :meth:`IndependentJoint.report` checks it through
  :func:`armbench.analysis.resonance_kp_bound`.

``J_link`` defaults to the diagonal of the model's mass matrix at ``q_design`` (the zero
configuration moved inside the joint limits unless given), i.e. a constant effective
inertia as in the text; ``J_max`` in the report is the largest ``M_ii + N^2 Jm`` over 512
seeded random configurations within the joint limits plus ``q_design``.

Output "torque" is the joint torque (through the ideal current loop for arms with motors,
which is why ``B_eff`` includes the rotor friction the simulator's actuator subtracts);
output "voltage" inverts the quasi-static motor model
(:meth:`armbench.actuators.Actuator.voltage_for_torque`, which itself compensates rotor
friction and back-EMF, so ``beta`` is then only the link's viscous friction).
``gravity_compensation=True`` adds the model's ``g_hat(q)`` (not in the text, which treats
gravity as one more disturbance).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
import pinocchio as pin

from .. import analysis
from ..errors import ValidationError
from .base import Controller, Measurement, Reference, SimContext, check_period, gain_vector
from .pid import check_model, check_n, njit, output_kind

__all__ = ["IndependentJoint"]


@njit
def _ppd(rq, rqd, rqdd, q, qd, kp, kv, kiT, I, has_i, alpha, beta):  # noqa: E741
    """tau = alpha (qd'' + kv e' + kp e + ki int e) + beta q' per joint (8.34), (8.38),
    (8.54); the integral I is updated in place."""
    n = q.size
    tau = np.empty(n)
    for j in range(n):
        e = rq[j] - q[j]
        v = rqdd[j] + kv[j] * (rqd[j] - qd[j]) + kp[j] * e
        if has_i:
            I[j] += kiT[j] * e
            v += I[j]
        tau[j] = alpha[j] * v + beta[j] * qd[j]
    return tau


class IndependentJointState:
    __slots__ = ("I", "data")

    def __init__(self, n: int, data: Any):
        self.I = np.zeros(n)
        self.data = data


@dataclass(frozen=True)
class IndependentJoint(Controller):
    """Per-joint partitioned PD/PID, ``tau = alpha (qd'' + kv e' + kp e + ki int e) + beta q'``.

    model: the controller's Robot (joint inertias, friction, actuators). wn > 0 [rad/s] and
    zeta >= 0: closed-loop natural frequency and damping ratio per joint (``kp = wn^2``,
    ``kv = 2 zeta wn``); ki >= 0 [1/s^3]: servo integral gain (PPID). J_link: link-side
    inertia per joint [kg m^2] (default: diag M(q_design)); include_rotor: add N^2 Jm to
    alpha and N^2 Bm to beta; w_res0 [rad/s] and J_res0 [kg m^2]: lowest structural
    resonance and the effective inertia it was measured at (default alpha), for
    :meth:`report`; gravity_compensation; output_kind "torque" or "voltage".
    """

    model: Any
    wn: Any = 10.0
    zeta: Any = 1.0
    ki: Any = 0.0
    Ts: float = 1e-3
    J_link: Any = None
    q_design: Any = None
    include_rotor: bool = True
    w_res0: Any = None
    J_res0: Any = None
    gravity_compensation: bool = False
    output_kind: str = "torque"

    name: ClassVar[str] = "independent-joint"

    def __post_init__(self) -> None:
        s = object.__setattr__
        m = check_model(self.model)
        n = m.n
        s(self, "Ts", check_period(self.Ts))
        s(self, "wn", gain_vector(self.wn, n, "wn"))
        s(self, "zeta", gain_vector(self.zeta, n, "zeta", allow_zero=True))
        s(self, "ki", gain_vector(self.ki, n, "ki", allow_zero=True))
        output_kind(self.output_kind)
        kp, kv = self.wn**2, 2.0 * self.zeta * self.wn
        if np.any(self.ki > 0):
            analysis.require_pid_routh(kp, kv, self.ki)
        if self.output_kind == "voltage" and not m.has_motors:
            raise ValidationError("output_kind", f"voltage output needs motors on {m.name}")
        if self.q_design is None:
            qd_ = np.clip(np.zeros(n), m.q_min, m.q_max)
        else:
            qd_ = np.asarray(self.q_design, dtype=float)
            if qd_.shape != (n,) or not np.all(np.isfinite(qd_)):
                raise ValidationError("q_design", f"must be {n} finite joint values")
        qd_.setflags(write=False)
        s(self, "q_design", qd_)
        if self.J_link is None:
            data = m.model.createData()
            J = np.diag(pin.crba(m.model, data, qd_)).copy()
        else:
            J = gain_vector(self.J_link, n, "J_link")
        rot = m.reflected_inertia if self.include_rotor else np.zeros(n)
        rot_b = np.array([0.0 if a is None else a.reflected_damping for a in m.actuators])
        alpha = J + rot
        beta = np.asarray(m.Fv, dtype=float).copy()
        if self.include_rotor and self.output_kind == "torque":
            beta = beta + rot_b
        if np.any(alpha <= 0):
            raise ValidationError("J_link", f"effective inertia must be > 0, got {alpha.tolist()}")
        for name, v in (("_kp", kp), ("_kv", kv), ("alpha", alpha), ("beta", beta)):
            v = np.array(v, dtype=float)
            v.setflags(write=False)
            s(self, name, v)
        s(self, "_kiT", self.ki * self.Ts)
        s(self, "_has_i", bool(np.any(self.ki > 0)))
        if self.w_res0 is not None:
            s(self, "w_res0", gain_vector(self.w_res0, n, "w_res0"))
            if self.J_res0 is not None:
                s(self, "J_res0", gain_vector(self.J_res0, n, "J_res0"))
        elif self.J_res0 is not None:
            raise ValidationError("J_res0", "only meaningful together with w_res0")
        if self.output_kind == "voltage":
            acts = m.actuators
            N = np.array([a.ratio for a in acts])
            Kt = np.array([a.motor.Kt for a in acts])
            R = np.array([a.motor.R for a in acts])
            Ke = np.array([a.motor.Ke for a in acts])
            Bm = np.array([a.motor.Bm for a in acts])
            # V = (tau + N^2 Bm qd) R / (N Kt) + Ke N qd  (Actuator.voltage_for_torque)
            s(self, "_v_gain", R / (N * Kt))
            s(self, "_v_qd", N * N * Bm * R / (N * Kt) + Ke * N)

    # ------------------------------------------------------------------ presets / analysis
    @classmethod
    def from_gains(cls, model: Any, kp: Any, kv: Any, ki: Any = 0.0, **kw: Any) -> IndependentJoint:
        """From unit-inertia servo gains (``wn = sqrt(kp)``, ``zeta = kv / (2 sqrt(kp))``)."""
        kp_ = gain_vector(kp, None, "kp")
        kv_ = gain_vector(kv, None, "kv", allow_zero=True)
        wn = np.sqrt(kp_)
        return cls(model=model, wn=wn, zeta=kv_ / (2.0 * wn), ki=ki, **kw)

    @property
    def kp(self) -> np.ndarray:
        return self._kp

    @property
    def kv(self) -> np.ndarray:
        return self._kv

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
        """Per joint: the model-based portion (alpha, beta), servo gains, the torque-level
        gains ``alpha kp``/``alpha kv``, the PD disturbance error per N m (8.51), ``J_max``
        and, when ``w_res0`` is given, the structural-resonance check (8.44)-(8.46), (8.52)
        from :func:`armbench.analysis.resonance_kp_bound`."""
        Jmax = self.J_max()
        out = []
        for j in range(self.model.n):
            kp, kv, a = float(self._kp[j]), float(self._kv[j]), float(self.alpha[j])
            row: dict[str, Any] = {
                "joint": j,
                "alpha": a,
                "beta": float(self.beta[j]),
                "kp": kp,
                "kv": kv,
                "ki": float(self.ki[j]),
                "wn": float(self.wn[j]),
                "zeta": float(self.zeta[j]),
                "Kp_torque": a * kp,
                "Kv_torque": a * kv,
                "e_ss_per_Nm": analysis.pd_steady_state_error(1.0, kp, a)
                if not self._has_i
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
    @property
    def output(self) -> str:  # type: ignore[override]
        return self.output_kind

    def init_state(self, ctx: SimContext) -> IndependentJointState:
        check_n(ctx, self.model.n, "the controller's model")
        return IndependentJointState(ctx.n, self.model.model.createData())

    def step(
        self, state: IndependentJointState, t: float, y: Measurement, r: Reference
    ) -> np.ndarray:
        tau = _ppd(
            r.q, r.qd, r.qdd, y.q, y.qd, self._kp, self._kv, self._kiT, state.I, self._has_i,
            self.alpha, self.beta,
        )  # fmt: skip
        if self.gravity_compensation:
            tau = tau + pin.computeGeneralizedGravity(self.model.model, state.data, y.q)
        if self.output_kind == "voltage":
            return tau * self._v_gain + self._v_qd * y.qd
        return tau
