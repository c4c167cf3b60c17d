"""Decentralized model-reference adaptive velocity control (Lozano-Landau form), one
adaptive loop per joint, with its subsystem model identified on line by recursive least
squares.

Source: the thesis on model reference adaptive control of the Stanford manipulator with a
rule-based supervisor, section 3.2.2, Eqs. (3.14)-(3.32), and
section 4.1 (forgetting factor 0.98, F(0) = 10000 I, c in 0.3..0.6).

Joint i with its DC motor, Eqs. (3.14)-(3.16), is first order in the joint velocity with
the other joints' motion and gravity as a disturbance P_i. Linearized and sampled (period
T) it reads (3.18)::

    q'_i(k+1) = a q'_i(k) + b0 u_i(k) + sum_j C_ij(d^-1) v_ij(k) + h_i
    a = exp(-beta T),  b0 = alpha / beta (1 - exp(-beta T)),
    alpha = Kt / (J R N) (the thesis' joint-side units: N Kt / (R J) here),
    beta = [Bv + Kt Kb / R] / J  (reflected: N^2 (Bm + Kt Ke / R) + Fv, over J)

and the three subsystem models differ in how the coupling terms ``v_ij`` enter
(n = 3 gives the thesis' counts):

* **control 1** (``subsystem=1``), model 1, 11 parameters: all coupling and gravity terms
  as moving averages of the joint positions, ``v_ij = q_j``, lags 0..2, every joint j
  (own one included): ``2 + 3 n`` parameters ``[b0, r1, c0_j, c1_j, c2_j ...]``;
* **control 2** (``subsystem=2``), model 2, 3 parameters: all coupling lumped into one
  constant, ``[b0, r1, h]``;
* **control 3** (``subsystem=3``), model 3, 7 parameters: coupling inertia and velocity
  terms as moving averages of the *other* joints' velocities, lags 0..1, gravity in h:
  ``3 + 2 (n - 1)`` parameters ``[b0, r1, c0_j, c1_j ..., h]``.

The thesis' printed counts (11 / 3 / 7) fix the lags: 2 + 3*3 = 11 (no constant h:
gravity through the positions), 3, and 3 + 2*2 = 7.

Control law (Lozano-Landau, (3.19)-(3.29)). With the designer's error polynomial
``D(d^-1) = 1 + d1 d^-1`` and ``R = D - A`` (``r1 = d1 - a1 = d1 + a``), the model is
``D q'(k+1) = theta^T phi(k)`` (3.25) with

    theta = [b0, r1, c..., (h)],   phi(k) = [u(k), q'(k), v(k)..., (1)]   (3.23)-(3.24)

and the command that makes ``D (q' - qd') = 0`` (3.20) with the estimates (3.28)-(3.29)::

    u(k) = [qd'(k+1) + d1 qd'(k) - r1 q'(k) - sum c v(k) - h] / b0

The velocity reference closes the position loop, (3.17)::

    qd'(k+1) = qr'(k+1) + (c / T) [qr(k) - q(k)]

The thesis writes ``c [qr(k) - q(k)]`` with c = 0.3..0.6 "to obtain a critically damped
response": that is dimensionless only with velocities per sample (position increments),
so here, in rad/s, the gain is ``c / T``; with a deadbeat velocity loop the position error
then decays as ``e(k+1) = (1 - c) e(k)``. ``qr'(k+1)`` is ``qr'(k) + T qr''(k)``, exact on
the piecewise-parabolic references of the thesis (the controller is not given the next
sample's reference). D is not given in the thesis; the default ``d1 = 0`` is the deadbeat
velocity loop.

Adaptation, (3.30)-(3.32): per joint, the a priori error
``eps0(k) = D q'(k) - theta(k-1)^T phi(k-1)`` and the RLS update of
:func:`armbench.control.rls.rls_update` (forgetting factor ``lam``, F(0) = ``F0`` I, the
covariance kept symmetric positive definite, its trace bounded against wind-up). One
sample follows the thesis' Fig. 4.2: measure q(k), q'(k) -> eps0(k) -> theta(k) -> u(k)
(-> F(k), inside the same update).

Guards (not in the thesis, documented): ``b0`` is projected onto ``b0 >= b0_min`` (a
division by an estimate through zero would command an unbounded voltage; a motor's b0 is
positive); the command is clipped to the drive's limits (with a model and voltage output
also to the band ``Ke N q' +- R I_max`` inside which the armature current is not limited,
:func:`armbench.model.terms.voltage_for_current`) and the regressor holds the clipped value
(the input the plant received), so a saturation does not bias the
estimates. Initial estimates: with ``model`` given, a and b0 of (3.18) at the initial
configuration (``J = M_ii(q0) + N^2 Jm``), every coupling parameter zero; without one,
``b0 = 0.01`` and a = 1.

The step is one compiled function (:func:`mrac_step`, the whole-run fast path); three
joints of control 1 take a few microseconds (``benchmarks/bench_mrac.py``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar, NamedTuple

import numpy as np

from armbench.control import params
from armbench.control.base import (
    SimContext,
    check_n,
    joint_terms,
    output_limits,
    per_joint,
)
from armbench.control.kernel import KernelController, KernelState
from armbench.control.params import Gain, limit, param
from armbench.control.rls import rls_update
from armbench.model import terms
from armbench.model.robot import Robot
from armbench.util.errors import ValidationError
from armbench.util.jit import njit

__all__ = ["MRAC", "MRACParams", "MRACMemory", "mrac_applied", "mrac_step", "n_parameters"]

LOG_ROWS = 400  # the parameter log in stats() keeps at most this many samples


def n_parameters(subsystem: int, n: int) -> int:
    """Parameters per joint of subsystem model 1, 2 or 3 on an n-joint arm (module doc):
    ``2 + 3 n``, 3, ``3 + 2 (n - 1)`` (11, 3, 7 for n = 3)."""
    if subsystem == 1:
        return 2 + 3 * n
    if subsystem == 2:
        return 3
    if subsystem == 3:
        return 3 + 2 * (n - 1)
    raise ValidationError("subsystem", f"must be 1, 2 or 3 (control 1/2/3), got {subsystem!r}")


class MRACParams(NamedTuple):
    """Per-run constants of :func:`mrac_step`."""

    kind: int  # subsystem model 1, 2, 3
    p: int  # parameters per joint
    d1: float
    cT: np.ndarray  # c / T per joint
    Ts: float
    lam: float
    trace_max: float
    f_reset: float
    lo: np.ndarray
    hi: np.ndarray
    b0_min: np.ndarray
    use_ilim: bool  # also clip to the voltage band that keeps |i| <= I_max
    N: np.ndarray
    Ke: np.ndarray
    R: np.ndarray
    I_max: np.ndarray
    theta0: np.ndarray  # theta(0), (n, p): reported by stats


class MRACMemory(NamedTuple):
    """What :func:`mrac_step` keeps between samples (updated in place)."""

    theta: np.ndarray  # (n, p) estimates
    F: np.ndarray  # (n, p, p) covariances
    phi: np.ndarray  # (n, p) regressor of the last sample, applied command in phi[:, 0]
    Fphi: np.ndarray  # (p,) scratch
    qh: np.ndarray  # (3, n) q(k), q(k-1), q(k-2)
    vh: np.ndarray  # (2, n) q'(k), q'(k-1)
    qd_des: np.ndarray  # (n,) the velocity reference qd'(k) of this sample
    u: np.ndarray  # (n,) the last command
    eps: np.ndarray  # (n,) the last a priori errors
    first: np.ndarray  # (1,) bool
    k: np.ndarray  # (1,) int64 samples taken
    theta_log: np.ndarray  # (K, n, p)
    u_log: np.ndarray  # (K, n)


@njit
def _fill_phi(kind, i, row, qh, vh):  # pragma: no cover - numba
    """phi(k) of joint i without its command (row[0]) (module doc, (3.24))."""
    n = qh.shape[1]
    row[1] = vh[0, i]
    if kind == 1:
        for j in range(n):
            for lag in range(3):
                row[2 + 3 * j + lag] = qh[lag, j]
    elif kind == 2:
        row[2] = 1.0
    else:
        m = 2
        for j in range(n):
            if j != i:
                row[m] = vh[0, j]
                row[m + 1] = vh[1, j]
                m += 2
        row[m] = 1.0


@njit
def mrac_step(p, s, k, t, Ts, y, F, ref, u):  # pragma: no cover - numba
    """One MRAC sample for every joint (module doc): RLS update with the new measurement,
    then the command (3.29); writes ``u`` and updates ``s`` (:class:`MRACMemory`)."""
    y_q, y_qd = y.q, y.qd
    r = ref[0]
    r_q, r_qd, r_qdd = r.q, r.qd, r.qdd
    n = u.size
    first = s.first[0]
    qh, vh = s.qh, s.vh
    for j in range(n):
        if first:
            qh[0, j] = qh[1, j] = qh[2, j] = y_q[j]
            vh[0, j] = vh[1, j] = y_qd[j]
            s.qd_des[j] = y_qd[j]
        else:
            qh[2, j] = qh[1, j]
            qh[1, j] = qh[0, j]
            qh[0, j] = y_q[j]
            vh[1, j] = vh[0, j]
            vh[0, j] = y_qd[j]
    for i in range(n):
        th = s.theta[i]
        if not first:  # (3.30)-(3.32): D q'(k) against theta(k-1)^T phi(k-1)
            z = vh[0, i] + p.d1 * vh[1, i]
            s.eps[i] = rls_update(th, s.F[i], s.phi[i], z, p.lam, p.trace_max, p.f_reset, s.Fphi)
            if th[0] < p.b0_min[i]:
                th[0] = p.b0_min[i]
        row = s.phi[i]
        _fill_phi(p.kind, i, row, qh, vh)
        qdn = r_qd[i] + p.Ts * r_qdd[i] + p.cT[i] * (r_q[i] - y_q[i])  # (3.17)
        acc = qdn + p.d1 * s.qd_des[i]
        for m in range(1, p.p):
            acc -= th[m] * row[m]
        ui = acc / th[0]  # (3.29)
        lo, hi = p.lo[i], p.hi[i]
        if p.use_ilim:  # the amplifier's current limit, as a voltage band at this speed
            lo = max(lo, terms.voltage_for_current(-p.I_max[i], y_qd[i], p.N[i], p.Ke[i], p.R[i]))
            hi = min(hi, terms.voltage_for_current(p.I_max[i], y_qd[i], p.N[i], p.Ke[i], p.R[i]))
        ui = terms.clip(ui, lo, hi)
        row[0] = ui
        u[i] = ui
        s.u[i] = ui
        s.qd_des[i] = qdn
    row_k = s.k[0]
    if row_k < s.theta_log.shape[0]:
        for i in range(n):
            s.u_log[row_k, i] = u[i]
            for m in range(p.p):
                s.theta_log[row_k, i, m] = s.theta[i, m]
    s.k[0] = row_k + 1
    s.first[0] = False


@njit
def mrac_applied(p, s, u):  # pragma: no cover - numba
    """Tell the adaptation the command ``u`` the plant received at the last sample: the
    regressor's command entry, the last command and its log row become ``u`` (the hook a
    supervisor calls before each step, :meth:`MRAC.applied`)."""
    n = u.size
    for i in range(n):
        s.phi[i, 0] = u[i]
        s.u[i] = u[i]
    row = s.k[0] - 1
    if 0 <= row < s.u_log.shape[0]:
        for i in range(n):
            s.u_log[row, i] = u[i]


def model_prior(model: Any, q0: np.ndarray, Ts: float, output: str) -> tuple[np.ndarray, ...]:
    """``(a, b0)`` of (3.18) per joint for ``model`` (a Robot) at configuration ``q0``:
    ``J = M_ii(q0) + N^2 Jm``; voltage input: ``alpha = N Kt / (R J)``,
    ``beta = (N^2 (Bm + Kt Ke / R) + Fv) / J``; torque input (a current loop):
    ``alpha = 1 / J``, ``beta = (N^2 Bm + Fv) / J``."""
    jt = joint_terms(model)
    M = model.mass_matrix(np.asarray(q0, dtype=float))
    J = np.diag(M) + np.asarray(model.reflected_inertia, dtype=float)
    N = np.nan_to_num(jt.N)
    if output == "voltage":
        alpha = N * jt.Kt / (jt.R * J)
        beta = (N**2 * (jt.Bm + jt.Kt * jt.Ke / jt.R) + jt.Fv) / J
    else:
        alpha = 1.0 / J
        beta = (N**2 * jt.Bm + jt.Fv) / J
    a = np.exp(-beta * Ts)
    bT = beta * Ts
    # alpha / beta (1 - exp(-beta T)), written to stay exact as beta -> 0
    b0 = alpha * Ts * np.where(bT > 1e-12, -np.expm1(-bT) / np.where(bT > 0, bT, 1.0), 1.0)
    return a, b0


@dataclass(frozen=True, eq=False)
class MRAC(KernelController):
    """Decentralized MRAC velocity controller per joint (module doc).

    subsystem: 1, 2 or 3 (control 1/2/3: 11, 3, 7 parameters on three joints); c: the
    position gain of (3.17), per sample, in (0, 2) (thesis: 0.3..0.6; scalar or per
    joint); d1: the velocity-error polynomial ``D = 1 + d1 d^-1``, |d1| < 1 (0: deadbeat);
    lam: RLS forgetting factor (0.98); F0: initial covariance scale (10000);
    trace_max: the covariance anti-wind-up bound (None: trace F(0) = p F0);
    b0: initial b0 per joint (None: from ``model``, else 0.01); b0_min: the projection
    bound of b0 (None: 0.1 b0(0) when b0(0) comes from the model, else 0.001 b0(0));
    u_min/u_max: command limits (None: the model's drive
    limits, or none); current_limit: with a model and voltage output, also keep the
    command inside the band where the drive's current stays within I_max (beyond it the
    plant's current saturates and the input is no longer the one the RLS sees); model: an
    optional Robot for the initial estimates and limits.
    output_kind: "voltage" (the thesis: armature voltage) or "torque".
    """

    subsystem: int = param(
        2, kind="integer", lo=1.0, hi=3.0, form="int: 1 | 2 | 3",
        text="which joint model is identified (control 1/2/3: 11, 3, 7 parameters on 3 joints)",
    )  # fmt: skip
    c: Gain = param(
        0.5, text="position gain per sample, in (0, 2) (thesis: 0.3..0.6)", lo=0.0, hi=2.0,
        strict=True,
    )  # fmt: skip
    d1: float = param(
        0.0, kind="number", text="velocity-error polynomial 1 + d1/z, |d1| < 1 (0: deadbeat)",
        lo=-1.0, hi=1.0, strict=True,
    )  # fmt: skip
    lam: float = param(
        0.98, kind="number", text="RLS forgetting factor, in (0, 1] (thesis: 0.98)", lo=0.0,
        hi=1.0,
    )  # fmt: skip
    F0: float = param(
        1e4, kind="number", text="initial covariance scale, F(0) = F0 I", lo=0.0, strict=True
    )
    trace_max: float | None = param(
        None, kind="number", text="covariance anti-wind-up bound (none: trace F(0); inf: none)",
        optional=True, lo=0.0, strict=True, finite=False,
    )  # fmt: skip
    b0: Gain | None = param(
        None, unit="rad/(s u)", text="initial input gain (none: from the model, else 0.01)",
        optional=True, lo=0.0, strict=True,
    )  # fmt: skip
    b0_min: Gain | None = param(
        None, unit="rad/(s u)",
        text="lowest input gain estimate (none: 0.1 b0(0) from the model, else 0.001 b0(0))",
        optional=True, lo=0.0, strict=True,
    )  # fmt: skip
    u_min: Gain | None = limit("lower", "the model's drive limits or none")
    u_max: Gain | None = limit("upper", "the model's drive limits or none")
    current_limit: bool = param(
        True, kind="flag", text="also keep the motor current within I_max (model, voltage)"
    )
    model: Robot | None = params.model(
        optional=True, text="an optional model of the arm (initial estimates and limits)"
    )

    name: ClassVar[str] = "mrac"
    summary: ClassVar[str] = (
        "Model-reference adaptive velocity control per joint, its model identified by RLS."
    )
    kernel: ClassVar[Any] = mrac_step
    applied_kernel: ClassVar[Any] = mrac_applied  # the compiled applied() (supervisor.py)
    outputs: ClassVar[tuple[str, ...]] = ("voltage", "torque")

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.model is not None and self.output == "voltage" and not self.model.has_motors:
            raise ValidationError(
                "output_kind", f"voltage output needs motors; {self.model.name} has none"
            )
        lo, hi = output_limits(self.u_min, self.u_max, self.model, self.output)
        object.__setattr__(self, "u_min", lo)
        object.__setattr__(self, "u_max", hi)

    def n_params(self, n: int) -> int:
        """Parameters per joint on an n-joint arm."""
        return n_parameters(self.subsystem, n)

    def kernel_init(self, ctx: SimContext) -> tuple[MRACParams, MRACMemory]:
        n = ctx.n
        if self.model is not None:
            check_n(ctx, self.model.n, "the MRAC's model")
        p = n_parameters(self.subsystem, n)
        if self.b0 is not None:
            b0 = np.array(per_joint(self.b0, n, "b0"), dtype=float)
            a = np.ones(n)
        elif self.model is not None:
            a, b0 = model_prior(self.model, ctx.q0, self.Ts, self.output)
        else:
            a, b0 = np.ones(n), np.full(n, 1e-2)
        if self.b0_min is not None:
            b0_min = per_joint(self.b0_min, n, "b0_min")
        else:  # a model's b0(0) is close; a guess without one may be orders of magnitude off
            b0_min = (0.1 if self.model is not None and self.b0 is None else 1e-3) * b0
        theta = np.zeros((n, p))
        theta[:, 0] = b0
        theta[:, 1] = self.d1 + a  # r1 = d1 - a1, A = 1 - a d^-1
        lo = np.full(n, -np.inf) if self.u_min is None else per_joint(self.u_min, n, "u_min")
        hi = np.full(n, np.inf) if self.u_max is None else per_joint(self.u_max, n, "u_max")
        tm = p * self.F0 if self.trace_max is None else float(self.trace_max)
        use_ilim = self.model is not None and self.output == "voltage" and self.current_limit
        jt = joint_terms(self.model) if use_ilim else None
        ones = np.ones(n)
        params = MRACParams(
            kind=int(self.subsystem),
            p=p,
            d1=self.d1,
            cT=np.array(per_joint(self.c, n, "c"), dtype=float) / self.Ts,
            Ts=self.Ts,
            lam=self.lam,
            trace_max=tm,
            f_reset=self.F0,
            lo=np.array(lo, dtype=float),
            hi=np.array(hi, dtype=float),
            b0_min=np.array(b0_min, dtype=float),
            use_ilim=bool(use_ilim),
            N=ones if jt is None else jt.N,
            Ke=ones if jt is None else jt.Ke,
            R=ones if jt is None else jt.R,
            I_max=ones if jt is None else np.array([a.motor.I_max for a in self.model.actuators]),
            theta0=theta,
        )
        K = max(1, ctx.t.size)
        memory = MRACMemory(
            theta=theta.copy(),
            F=np.repeat(np.eye(p)[None] * self.F0, n, axis=0),
            phi=np.zeros((n, p)),
            Fphi=np.zeros(p),
            qh=np.zeros((3, n)),
            vh=np.zeros((2, n)),
            qd_des=np.zeros(n),
            u=np.zeros(n),
            eps=np.zeros(n),
            first=np.ones(1, dtype=np.bool_),
            k=np.zeros(1, dtype=np.int64),
            theta_log=np.zeros((K, n, p)),
            u_log=np.zeros((K, n)),
        )
        return params, memory

    def applied(self, state: KernelState, u: np.ndarray) -> None:
        """Tell the adaptation what the plant really received at the last sample (a
        supervisor that sent another controller's command, or a detected power failure):
        the regressor's command entry becomes ``u``, so the next RLS update is consistent
        with the plant's input (bumpless transfer, :mod:`armbench.control.supervisor`)."""
        mrac_applied(state.params, state.memory, np.ascontiguousarray(u, dtype=float))

    def stats(self, state: KernelState) -> dict[str, Any]:
        """Plain lists (comparable with ``==``, JSON-ready): n_params, theta0,
        theta_final (n, p), theta_log (at most LOG_ROWS samples, (rows, n, p)) at the
        sample indices theta_log_k, covariance_trace (n,), command (K, n): the inputs the
        adaptation used."""
        m = state.memory
        k = int(min(m.k[0], m.theta_log.shape[0]))
        step = max(1, -(-k // LOG_ROWS))
        idx = np.arange(0, k, step)
        return {
            "subsystem": int(self.subsystem),
            "n_params": int(state.params.p),
            "theta0": state.params.theta0.tolist(),
            "theta_final": m.theta.tolist(),
            "theta_log_k": idx.tolist(),
            "theta_log": m.theta_log[idx].tolist(),
            "covariance_trace": [float(np.trace(F)) for F in m.F],
            "command": m.u_log[:k].tolist(),
        }
