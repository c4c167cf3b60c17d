"""Adaptive computed-torque control (Craig's scheme, as in the 2-link thesis).

Source: the thesis "Control of a robot manipulator", (III.35)-(III.51) and the summary
table after (III.52) (after F. Lewis; Craig, Hsu and Sastry 1987):

* The thesis's velocity gain ``Kv`` is the field ``Kd`` (one name across armbench).
* Linearity in the parameters (III.35): ``M q'' + C q' + G + F = Y(q, q', q'') phi``.
* Control (III.37): ``tau = M_a(q) (qd'' + Kd e' + Kp e) + C_a q' + G_a + F_a``, the
  computed torque with the current estimate ``phi_a``.
* Error system (III.40)-(III.42): ``e'' + Kd e' + Kp e = M_a^-1 Y(q, q', q'') phi_e``,
  ``phi_e = phi - phi_a``; in state form ``x' = A x + B M_a^-1 Y phi_e`` with
  ``x = (e, e')``, ``A = [[0, I], [-Kp, -Kd]]``, ``B = [0; I]`` (the summary table prints
  ``B = [I; 0]``, which does not match (III.42): the parameter error drives e'', so
  ``B = [0; I]`` is used).
* Lyapunov equation (III.48) ``A^T P + P A = -Q`` (scipy ``solve_continuous_lyapunov``),
  update law (III.51) ``phi_a' = Gamma Y^T(q, q', q'') M_a^-1(q) B^T P x``, integrated by
  forward Euler at the controller period.
* Restrictions stated by the thesis: ``q''`` must be measured (here ``y.qdd``, the
  sensors' backward difference of the velocity), and "parameter resetting" must keep
  ``M_a`` invertible.

Parameters (``parameters``):

* ``"links"`` (default): one parameter per link, its mass ``m_i``, with the link's shape
  (centre of mass, radii of gyration) taken from the model: ``phi_i = (m_i / m0_i) phi0_i``,
  ``phi0`` being the model's 10 standard parameters per link (``robot.inertial_parameters``).
  This is the thesis's setting (Craig adapts the two masses of the point-mass arm) and is
  exact whenever the true arm differs from the model by link mass scalings
  (``robot.perturbed(mass=...)`` on point-mass links). Projection: every ``m_i`` is kept
  ``>= mass_floor * m0_i``; then ``M_a = sum_i (m_i/m0_i) M_i(q)`` (+ rotor inertia) is a
  positive combination of the per-link positive semi-definite contributions whose sum is
  positive definite, hence always invertible.
* ``"full"``: all ``10 n`` standard parameters. After each update the estimate is checked
  (every link mass ``>= mass_floor * m0_i`` and ``M_a(q)`` positive definite, Cholesky);
  a failing estimate is discarded and the last good one kept ("parameter resetting"),
  counted in ``stats()["resets"]``. Parameter combinations the arm's motion never excites
  are not moved by the gradient law (the update lies in the range of ``Y^T``).

Implementation: one compiled kernel per sample (:func:`act_step`, a
:class:`~armbench.control.kernel.KernelController`), nothing allocated. The torque is
(III.37) itself: the compiled RNEA (:func:`armbench.model.chain.rnea`) over a copy of the
model's chain records whose spatial inertias are set from ``phi_a``
(:func:`~armbench.model.chain.set_inertias`), ``M_a v + C_a q' + G_a``, plus the known
terms. ``M_a`` (the compiled CRBA over the same records,
:func:`~armbench.model.chain.crba`, plus the rotor inertia) is factorized by
:func:`armbench.util.linalg.cholesky` (a failing factorization is the resetting
trigger), ``z = M_a^-1 B^T P x``, and the update uses the compiled joint-torque regressor
``Y(q, q', q'')`` (:func:`armbench.model.chain.regressor`, Pinocchio's order; for
"links" its reduced form, one column per link): ``theta_a += Gamma Ts Y^T z`` through
:func:`project_update`, the one projected-gradient step of the
adaptive laws (Slotine-Li calls it too). The "full" acceptance check factorizes
``M(q)`` of the candidate the same way. The rotor inertia ``N^2 Jm`` (``include_rotor``)
is part of ``M_a``. Friction is not adapted: the model's ``F(q')`` and the rotor friction
``N^2 Bm q'`` are compensated as known terms.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, ClassVar, NamedTuple

import numpy as np
from scipy.linalg import solve_continuous_lyapunov

from armbench.control import params
from armbench.control.base import SimContext, check_n, choice
from armbench.control.computed_torque import KnownTerms, add_known, friction_param, rotor_param
from armbench.control.kernel import KernelController, KernelState
from armbench.control.params import Gain, param
from armbench.model.chain import (
    N_PARAMS,
    NO_BASIS,
    RegressorWork,
    chain,
    crba,
    gravity_a0,
    regressor,
    rnea,
    set_inertias,
)
from armbench.model.robot import Robot
from armbench.util.errors import ValidationError
from armbench.util.jit import njit
from armbench.util.linalg import chol_solve, cholesky

__all__ = [
    "ACTMemory",
    "ACTParams",
    "AdaptiveComputedTorque",
    "Parametrization",
    "act_step",
    "adaptation_gains",
    "lyapunov_P",
    "project_update",
]


# --------------------------------------------------------------------------- shared kernels


@njit
def project_update(theta, g, gT, mass_index, floor, project, out):  # pragma: no cover - numba
    """out = theta + gT * g (g = Y^T sig, the law's gradient for the adapted set; ``out``
    may be ``theta``), with the link masses clipped to ``floor`` when ``project``: the one
    projected-gradient update of the adaptive laws (adaptive computed torque, Slotine-Li);
    returns whether a mass was clipped."""
    for k in range(theta.size):
        acc = g[k]
        out[k] = theta[k] + gT[k] * acc
    clipped = False
    if project:
        for i in range(mass_index.size):
            k = mass_index[i]
            if out[k] < floor[i]:
                out[k] = floor[i]
                clipped = True
    return clipped


@njit
def standard_parameters(basis, theta, phi):  # pragma: no cover - numba
    """phi, the 10 n standard parameters of the estimate: ``theta_j basis[j]`` per body
    ("links"), or theta itself (no basis rows: "full")."""
    if basis.shape[0] == 0:
        for c in range(phi.size):
            phi[c] = theta[c]
        return
    for j in range(basis.shape[0]):
        for c in range(N_PARAMS):
            phi[N_PARAMS * j + c] = theta[j] * basis[j, c]


@njit
def regressor_transpose(Y, sig, g):  # pragma: no cover - numba
    """g = Y^T sig."""
    n, r = Y.shape
    for c in range(r):
        g[c] = 0.0
    for i in range(n):
        for c in range(r):
            g[c] += Y[i, c] * sig[i]


@njit
def log_estimate(theta, log, logged):  # pragma: no cover - numba
    """Append ``theta`` to ``log`` (no rows: not recorded); ``logged[0]`` rows so far."""
    k = logged[0]
    if k < log.shape[0]:
        log[k] = theta
        logged[0] = k + 1


@njit
def _mass_matrix(est, work, q, R, M):  # pragma: no cover - numba
    """M = M(q) of the chain records ``est`` (the compiled CRBA) + diag(R)."""
    crba(est, work, q, M)
    for i in range(q.shape[0]):
        M[i, i] += R[i]


class ACTParams(NamedTuple):
    """Per-run constants of :func:`act_step`."""

    Kp: np.ndarray
    Kd: np.ndarray
    P21: np.ndarray  # B^T P x = P21 e + P22 e' (III.48), (III.51)
    P22: np.ndarray
    chain: np.ndarray  # the model's chain records (the regressor reads their kinematics)
    a0: np.ndarray  # gravity as a base acceleration
    known: KnownTerms  # rotor inertia, rotor friction, joint friction
    R: np.ndarray  # rotor inertia in M_a (0 where not compensated)
    basis: np.ndarray  # per-body parameter directions ("links") or none (chain.NO_BASIS)
    links: bool
    gT: np.ndarray  # Gamma Ts per parameter
    mass_index: np.ndarray  # each link mass's place in theta
    floor: np.ndarray  # the link masses' lower bounds


class ACTMemory(NamedTuple):
    """The estimate and counters (updated in place), the log, and the scratch memory."""

    theta: np.ndarray
    resets: np.ndarray  # (1,) int64: estimates discarded ("full") or M_a not definite
    clips: np.ndarray  # (1,) int64: samples with a mass projected to its floor ("links")
    logged: np.ndarray  # (1,) int64: rows of log written
    log: np.ndarray  # (K, p) the estimate after every sample, or (0, p)
    est: np.ndarray  # chain records with the estimate's inertias
    work: RegressorWork
    Y: np.ndarray  # (n, p) Y(q, q', q'') for theta
    phi: np.ndarray  # (10 n,) the estimate's standard parameters
    g: np.ndarray  # (p,) Y^T z
    new: np.ndarray  # (p,) the "full" candidate
    v: np.ndarray  # outer-loop acceleration
    w: np.ndarray  # B^T P x
    z: np.ndarray  # M_a^-1 w
    M: np.ndarray  # M_a
    L: np.ndarray  # its Cholesky factor


@njit
def act_step(p, m, k, t, Ts, y, F, ref, u):  # pragma: no cover - numba
    """One adaptive computed-torque sample (module doc): ``v = qd'' + Kd e' + Kp e``,
    ``u = M_a v + C_a q' + G_a`` + known terms with the current estimate, then
    ``z = M_a^-1 (P21 e + P22 e')`` and the update (III.51) with the projection ("links")
    or the acceptance check ("full")."""
    n = u.size
    y_q, y_qd, y_qdd = y.q, y.qd, y.qdd
    r = ref[0]
    r_q, r_qd, r_qdd = r.q, r.qd, r.qdd
    v, w = m.v, m.w
    for j in range(n):
        v[j] = r_qdd[j] + p.Kd[j] * (r_qd[j] - y_qd[j]) + p.Kp[j] * (r_q[j] - y_q[j])
    for i in range(n):
        acc = 0.0
        for j in range(n):
            acc += p.P21[i, j] * (r_q[j] - y_q[j]) + p.P22[i, j] * (r_qd[j] - y_qd[j])
        w[i] = acc
    standard_parameters(p.basis, m.theta, m.phi)
    set_inertias(m.est, m.phi)
    rnea(m.est, p.a0, m.work, y_q, y_qd, v, 1.0, u)  # (III.37) with the estimate
    for j in range(n):
        u[j] = add_known(p.known, j, u[j], v[j], y_qd[j])
    _mass_matrix(m.est, m.work, y_q, p.R, m.M)
    if not cholesky(m.M, m.L, 0.0):
        m.resets[0] += 1  # M_a singular: estimate held
    else:
        chol_solve(m.L, w, m.z)
        regressor(p.chain, p.a0, m.work, y_q, y_qd, y_qdd, 1.0, p.basis, m.Y)
        regressor_transpose(m.Y, m.z, m.g)
        th = m.theta
        if p.links:
            if project_update(th, m.g, p.gT, p.mass_index, p.floor, True, th):
                m.clips[0] += 1
        else:
            new = m.new
            project_update(th, m.g, p.gT, p.mass_index, p.floor, False, new)
            good = True
            for i in range(n):
                if new[p.mass_index[i]] < p.floor[i]:
                    good = False
            if good:  # M(q) of the candidate must stay positive definite
                set_inertias(m.est, new)
                _mass_matrix(m.est, m.work, y_q, p.R, m.M)
                good = cholesky(m.M, m.L, 0.0)
            if good:
                for c in range(th.size):
                    th[c] = new[c]
            else:
                m.resets[0] += 1  # candidate rejected: the last good estimate is kept
    log_estimate(m.theta, m.log, m.logged)


# --------------------------------------------------------------------------- parameters


class Parametrization:
    """How the adapted vector ``theta`` maps to Pinocchio's 10 standard parameters per link:
    ``phi = B theta`` (``"links"``: theta = link masses; ``"full"``: theta = phi).

    B: (10 n, p) basis (None for "full"), ``basis``: its blocks, one row of 10 per link
    ("links"; no rows for "full"), as the compiled regressors take it; theta0: the
    model's values (the initial estimate); floor: lower bounds on the link masses;
    mass_index: position of each link mass in theta.
    """

    def __init__(self, model: Any, kind: str, mass_floor: float):
        self.kind = choice("parameters", kind, ("links", "full"))
        n = model.n
        phi0 = np.asarray(model.inertial_parameters(), dtype=float)
        m0 = phi0[0::10].copy()
        if not (0.0 <= mass_floor < 1.0):
            raise ValidationError("mass_floor", f"must be in [0, 1), got {mass_floor!r}")
        self.phi0 = phi0
        self.m0 = m0
        if self.kind == "links":
            B = np.zeros((10 * n, n))
            for i in range(n):
                B[10 * i : 10 * i + 10, i] = phi0[10 * i : 10 * i + 10] / m0[i]
            self.B: np.ndarray | None = B
            self.theta0 = m0.copy()
            self.mass_index = np.arange(n)
        else:
            self.B = None
            self.theta0 = phi0.copy()
            self.mass_index = np.arange(n) * 10
        self.floor = mass_floor * m0
        self.p = self.theta0.size
        self.basis = (phi0.reshape(n, N_PARAMS) / m0[:, None]) if self.kind == "links" else NO_BASIS

    def phi(self, theta: np.ndarray) -> np.ndarray:
        return theta if self.B is None else self.B @ theta

    def reduce(self, Y: np.ndarray) -> np.ndarray:
        """The regressor for theta: ``Y B``."""
        return Y if self.B is None else Y @ self.B


def lyapunov_P(Kp: np.ndarray, Kd: np.ndarray, Q: Any = 1.0) -> np.ndarray:
    """P of ``A^T P + P A = -Q`` (III.48) for ``A = [[0, I], [-Kp, -Kd]]`` (diagonal gains);
    Q: a scalar (times I), 2n diagonal entries or a 2n x 2n symmetric positive-definite
    matrix."""
    n = Kp.size
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-np.diag(Kp), -np.diag(Kd)]])
    Qa = np.asarray(Q, dtype=float)
    if Qa.ndim == 0:
        Qm = float(Qa) * np.eye(2 * n)
    elif Qa.ndim == 1 and Qa.size == 2 * n:
        Qm = np.diag(Qa)
    elif Qa.shape == (2 * n, 2 * n):
        Qm = 0.5 * (Qa + Qa.T)
    else:
        raise ValidationError("Q", f"must be a scalar, {2 * n} entries or {2 * n}x{2 * n}")
    if not np.all(np.isfinite(Qm)) or np.linalg.eigvalsh(Qm)[0] <= 0:
        raise ValidationError("Q", "must be symmetric positive definite")
    if np.any(Kd <= 0):
        raise ValidationError("Kd", "must be > 0 (A must be Hurwitz for the Lyapunov equation)")
    P = solve_continuous_lyapunov(A.T, -Qm)
    return 0.5 * (P + P.T)


def adaptation_gains(g: np.ndarray, p: int) -> np.ndarray:
    """Gamma (checked by its spec) broadcast to the p estimated parameters."""
    if g.size == 1:
        g = np.full(p, float(g[0]))
    elif g.size != p:
        raise ValidationError("Gamma", f"must be a scalar or {p} entries (one per parameter)")
    g.setflags(write=False)
    return g


# the fields both adaptive laws share, each declared here once (a call per law: a
# dataclass field object belongs to one class)
def gamma_param() -> Any:
    return param(
        1.0, per="parameter", text="adaptation gain (one per estimated parameter)",
        lo=0.0, strict=True,
    )  # fmt: skip


def parameters_param() -> Any:
    return param(
        "links", kind="choice", choices=("links", "full"),
        text="what adapts: the link masses (links) or all 10 parameters per link (full)",
    )  # fmt: skip


def mass_floor_param() -> Any:
    return param(
        0.1, kind="number", text="lowest allowed link mass, a fraction of the initial (< 1)",
        lo=0.0,
    )  # fmt: skip


def record_param() -> Any:
    return param(True, kind="flag", text="keep the estimate of every sample (stats()['theta'])")


@dataclass(frozen=True, eq=False)
class AdaptiveComputedTorque(KernelController):
    """Craig's adaptive computed torque (thesis (III.37), (III.51)).

    model: the controller's Robot; its kinematics are trusted and its inertial parameters
    are the initial estimate (e.g. ``robot.perturbed(mass=0.7)``). Kp > 0, Kd > 0: outer
    loop gains [1/s^2], [1/s]. Gamma > 0: adaptation gains, scalar or one per parameter.
    Q: the Lyapunov weight (III.48), default I. parameters: "links" or "full" (module
    doc); mass_floor: fraction of each initial link mass below which the estimate may not
    go. friction_compensation, include_rotor: as in ComputedTorque. record: keep the
    estimate of every sample (``stats()["theta"]``).
    """

    model: Robot = params.model(
        text="the controller's model: kinematics trusted, inertias the initial estimate"
    )
    Kp: Gain = param(unit="1/s^2", text="outer-loop position gain", lo=0.0, strict=True)
    Kd: Gain = param(unit="1/s", text="outer-loop velocity gain", lo=0.0, strict=True)
    Gamma: Gain = gamma_param()
    Q: float | Sequence[float] | np.ndarray = param(
        1.0, kind="other", form="float, 2n list or 2n x 2n matrix",
        text="Lyapunov weight of the adaptation law (III.48; symmetric positive definite)",
    )  # fmt: skip
    parameters: str = parameters_param()
    mass_floor: float = mass_floor_param()
    friction_compensation: bool = friction_param()
    include_rotor: bool = rotor_param()
    record: bool = record_param()

    name: ClassVar[str] = "adaptive-computed-torque"
    summary: ClassVar[str] = (
        "Computed torque whose inertial parameters adapt online (Craig's scheme)."
    )
    kernel: ClassVar[Any] = act_step

    def __post_init__(self) -> None:
        super().__post_init__()
        s = object.__setattr__
        par = Parametrization(self.model, self.parameters, self.mass_floor)
        s(self, "_par", par)
        s(self, "Gamma", adaptation_gains(self.Gamma, par.p))
        s(self, "P", lyapunov_P(self.Kp, self.Kd, self.Q))

    @property
    def theta0(self) -> np.ndarray:
        """The initial estimate (link masses for "links", the 10 n parameters for "full")."""
        return self._par.theta0.copy()

    def kernel_init(self, ctx: SimContext) -> tuple[ACTParams, ACTMemory]:
        check_n(ctx, self.model.n, "the controller's model")
        m, par, n, P = self.model, self._par, self.model.n, self.P
        known = KnownTerms.of(m, self.include_rotor, self.friction_compensation)
        params = ACTParams(
            Kp=np.array(self.Kp),
            Kd=np.array(self.Kd),
            P21=np.ascontiguousarray(P[n:, :n]),
            P22=np.ascontiguousarray(P[n:, n:]),
            chain=chain(m),
            a0=gravity_a0(m),
            known=known,
            R=known.rot.copy() if known.use_rot else np.zeros(n),
            basis=par.basis,
            links=par.kind == "links",
            gT=self.Gamma * self.Ts,
            mass_index=par.mass_index,
            floor=par.floor,
        )
        memory = ACTMemory(
            theta=par.theta0.copy(),
            resets=np.zeros(1, np.int64),
            clips=np.zeros(1, np.int64),
            logged=np.zeros(1, np.int64),
            log=np.empty((ctx.t.size if self.record else 0, par.p)),
            est=chain(m).copy(),
            work=RegressorWork.alloc(n),
            Y=np.zeros((n, par.p)),
            phi=np.zeros(N_PARAMS * n),
            g=np.zeros(par.p),
            new=np.zeros(par.p),
            v=np.zeros(n),
            w=np.zeros(n),
            z=np.zeros(n),
            M=np.zeros((n, n)),
            L=np.zeros((n, n)),
        )
        return params, memory

    def stats(self, state: KernelState) -> dict[str, Any]:
        m = state.memory
        out: dict[str, Any] = {
            "theta_final": m.theta.copy(),
            "theta0": self._par.theta0.copy(),
            "resets": int(m.resets[0]),
            "clipped_samples": int(m.clips[0]),
        }
        if self.record:
            out["theta"] = m.log[: int(m.logged[0])].copy()
        return out
