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

Implementation (nothing is rebuilt when the estimate moves; n + 1 Pinocchio calls and one
compiled kernel per sample). ``M_a``: for ``"links"`` ``sum_i (m_i / m0_i) M_i(q)`` from
the mass matrices ``M_i`` of the model with only link i massive (n CRBA calls); for
``"full"`` column j is ``Y0(q, 0, e_j) phi_a`` with the regressor of a gravity-free copy
(n regressor calls), which also serves the definiteness check of a candidate estimate.
The regressor ``Y(q, q', q'')`` (one call) drives the update, and the torque comes from it
too: the computed torque is linear in the parameters and ``Y`` is affine in the
acceleration with slope ``M(q) phi``, so ``Y(q, q', v) phi_a = Y(q, q', q'') phi_a +
M_a (v - q'')`` (rotor term aside). The signals, the torque with the known terms,
``M_a^-1 w`` (a Cholesky solve; a failing factorization is the resetting trigger), the
update and the projection / acceptance check are one kernel call (``_act_step``).
The rotor inertia ``N^2 Jm`` (``include_rotor``) is part of ``M_a``. Friction is not
adapted: the model's ``F(q')`` and the rotor friction ``N^2 Bm q'`` are compensated as
known terms.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np
import pinocchio as pin
from scipy.linalg import solve_continuous_lyapunov

from armbench.control.base import (
    Controller,
    Measurement,
    Reference,
    SimContext,
    check_model,
    check_n,
    choice,
    gain_vector,
)
from armbench.control.computed_torque import KnownTerms
from armbench.model import terms
from armbench.util.errors import ValidationError
from armbench.util.jit import njit
from armbench.util.linalg import chol_solve, cholesky

__all__ = [
    "AdaptiveComputedTorque",
    "AdaptiveState",
    "Parametrization",
    "adaptation_gains",
    "lyapunov_P",
]


@njit
def project_update(theta, g, B, use_B, gT, mass_index, floor, project):  # pragma: no cover
    """theta + gT * B^T g (``B`` unused unless ``use_B``; g = Y^T sig, the law's gradient),
    with the link masses clipped to ``floor`` when ``project``: the one projected-gradient
    update of the adaptive laws (adaptive computed torque, Slotine-Li); returns
    (theta_new, clipped)."""
    r = g.size
    p = theta.size
    out = np.empty(p)
    for k in range(p):
        if use_B:
            acc = 0.0
            for c in range(r):
                acc += B[c, k] * g[c]
        else:
            acc = g[k]
        out[k] = theta[k] + gT[k] * acc
    clipped = False
    if project:
        for i in range(mass_index.size):
            k = mass_index[i]
            if out[k] < floor[i]:
                out[k] = floor[i]
                clipped = True
    return out, clipped


@njit
def gradient_step(Y, B, use_B, sig, theta, gT, mass_index, floor, project):
    """theta + gT * (Y B)^T sig (new array; ``B`` unused unless ``use_B``), with the link
    masses clipped to ``floor`` when ``project``; returns (theta_new, clipped)."""
    n, r = Y.shape
    g = np.zeros(r)  # Y^T sig
    for i in range(n):
        for c in range(r):
            g[c] += Y[i, c] * sig[i]
    return project_update(theta, g, B, use_B, gT, mass_index, floor, project)


@njit
def _solve_spd(M, w):
    """z = M^-1 w (:func:`armbench.util.linalg.cholesky`); (z, False) if M is not positive
    definite."""
    n = w.size
    L = np.zeros((n, n))
    z = np.zeros(n)
    if not cholesky(M, L, 0.0):
        return z, False
    chol_solve(L, w, z)
    return z, True


@njit
def _phi(B, use_B, theta):
    if not use_B:
        return theta.copy()
    r, p = B.shape
    phi = np.zeros(r)
    for c in range(r):
        acc = 0.0
        for k in range(p):
            acc += B[c, k] * theta[k]
        phi[c] = acc
    return phi


@njit
def _mass_links(theta, inv_m0, Ms, R):
    """M_a = sum_i (theta_i / m0_i) M_i + diag(R), M_i the mass matrix of link i alone
    (``Ms``: a tuple of the n matrices)."""
    n = R.size
    M = np.zeros((n, n))
    for k in range(len(Ms)):
        sk = theta[k] * inv_m0[k]
        Mk = Ms[k]
        for i in range(n):
            for j in range(n):
                M[i, j] += sk * Mk[i, j]
    for i in range(n):
        M[i, i] += R[i]
    return M


@njit
def _mass_full(Y0s, phi, R):
    """M_a with column j = Y(q, 0, e_j) phi (gravity-free regressors Y0s[j], a tuple of
    n matrices) + diag(R)."""
    n = R.size
    r = phi.size
    M = np.zeros((n, n))
    for j in range(n):
        Yj = Y0s[j]
        for i in range(n):
            acc = 0.0
            for c in range(r):
                acc += Yj[i, c] * phi[c]
            M[i, j] = acc
        M[j, j] += R[j]
    for i in range(n):  # the regressor's rounding may leave M a hair off symmetric
        for j in range(i):
            a = 0.5 * (M[i, j] + M[j, i])
            M[i, j] = a
            M[j, i] = a
    return M


@njit
def _act_step(links, q, qd, qdd, rq, rqd, rqdd, Yq, Ms, B, theta, gT, K, P, ivs, log, cnt):
    """One adaptive computed-torque sample after the Pinocchio calls (``Yq = Y(q, q', q'')``,
    ``Ms`` the tuple of mass-matrix pieces): the signals ``v = qd'' + Kd e' + Kp e`` and
    ``w = B^T P x = P21 e + P22 e'``, the torque with the current estimate plus the known
    terms, z = M_a^-1 w, the update (III.51) and the projection ("links") or the
    acceptance check ("full"). ``theta`` is updated in place and appended to ``log`` (if
    it has rows); ``cnt`` = (resets, clipped samples, logged samples). ``K`` rows: Kp, Kd,
    rotor inertia, reduction N (0 if the rotor friction is not compensated), Fv, Fc+, Fc-
    (0 if not compensated), 1/m0, mass floor, rotor Bm; ``P``: (P21, P22)."""
    n = q.size
    v = np.empty(n)
    dv = np.empty(n)
    w = np.empty(n)
    for j in range(n):
        v[j] = rqdd[j] + K[1, j] * (rqd[j] - qd[j]) + K[0, j] * (rq[j] - q[j])
        dv[j] = v[j] - qdd[j]
    for i in range(n):
        acc = 0.0
        for j in range(n):
            acc += P[0, i, j] * (rq[j] - q[j]) + P[1, i, j] * (rqd[j] - qd[j])
        w[i] = acc
    R = K[2]
    phi = _phi(B, links, theta)
    M = _mass_links(theta, K[7], Ms, R) if links else _mass_full(Ms, phi, R)
    # tau = Y(q, q', v) phi + R v = Y(q, q', q'') phi + M_a (v - q'') + R q'' (Y is affine
    # in the acceleration with slope M(q) phi), then the known friction terms
    tau = np.empty(n)
    r = Yq.shape[1]
    for i in range(n):
        acc = R[i] * qdd[i]
        for c in range(r):
            acc += Yq[i, c] * phi[c]
        for j in range(n):
            acc += M[i, j] * dv[j]
        u = qd[i]
        acc += terms.rotor_damping(u, K[3, i], K[9, i])
        acc += terms.friction(u, K[4, i], K[5, i], K[6, i], ivs)
        tau[i] = acc
    z, ok = _solve_spd(M, w)
    floor = K[8]
    if not ok:
        cnt[0] += 1  # M_a singular: estimate held
    elif links:
        mass_index = np.arange(n)
        new, clipped = gradient_step(Yq, B, True, z, theta, gT, mass_index, floor, True)
        theta[:] = new
        if clipped:
            cnt[1] += 1
    else:
        mass_index = np.arange(n) * 10
        new, _ = gradient_step(Yq, B, False, z, theta, gT, mass_index, floor, False)
        good = True
        for i in range(n):
            if new[mass_index[i]] < floor[i]:
                good = False
        if good:
            _, good = _solve_spd(_mass_full(Ms, new, R), w)
        if good:
            theta[:] = new
        else:
            cnt[0] += 1  # candidate rejected: the last good estimate is kept
    if log.shape[0] > 0:
        k = cnt[2]
        if k >= log.shape[0]:
            raise IndexError("more samples than the simulation context has")
        log[k] = theta
        cnt[2] = k + 1
    return tau


# --------------------------------------------------------------------------- parameters


class Parametrization:
    """How the adapted vector ``theta`` maps to Pinocchio's 10 standard parameters per link:
    ``phi = B theta`` (``"links"``: theta = link masses; ``"full"``: theta = phi).

    B: (10 n, p) basis; theta0: the model's values (the initial estimate); floor: lower
    bounds on the link masses; mass_index: position of each link mass in theta.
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
        self.use_B = self.B is not None
        self.B_arr = self.B if self.B is not None else np.zeros((1, 1))  # kernel argument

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


def adaptation_gains(value: Any, p: int) -> np.ndarray:
    """Gamma as p positive gains (a scalar is broadcast), ValidationError naming Gamma."""
    g = gain_vector(value, None, "Gamma")
    if g.size == 1:
        g = np.full(p, float(g[0]))
    elif g.size != p:
        raise ValidationError("Gamma", f"must be a scalar or {p} entries (one per parameter)")
    return g


@dataclass
class AdaptiveState:
    """Run state of :class:`AdaptiveComputedTorque`: the estimate ``theta`` (updated in
    place by the kernel), the Pinocchio model and data of the regressor, the counters
    ``cnt`` = (resets, clipped samples, logged samples), the estimate of every sample
    (``log``, or None) and ``links``: (model, data) of each link alone ("links") or
    (gravity-free model, data, e_j) ("full")."""

    theta: np.ndarray
    model: Any
    data: Any
    cnt: np.ndarray
    log: np.ndarray | None
    links: list[tuple[Any, ...]] = field(default_factory=list)

    @classmethod
    def new(cls, theta: np.ndarray, model: Any, log: np.ndarray | None) -> AdaptiveState:
        return cls(
            np.array(theta, dtype=float), model, model.createData(), np.zeros(3, np.int64), log
        )

    @property
    def resets(self) -> int:
        return int(self.cnt[0])

    @resets.setter
    def resets(self, value: int) -> None:
        self.cnt[0] = value

    @property
    def clips(self) -> int:
        return int(self.cnt[1])

    @clips.setter
    def clips(self, value: int) -> None:
        self.cnt[1] = value

    @property
    def i(self) -> int:
        """Samples logged so far."""
        return int(self.cnt[2])

    @i.setter
    def i(self, value: int) -> None:
        self.cnt[2] = value


@dataclass(frozen=True, eq=False)
class AdaptiveComputedTorque(Controller):
    """Craig's adaptive computed torque (thesis (III.37), (III.51)).

    model: the controller's Robot; its kinematics are trusted and its inertial parameters
    are the initial estimate (e.g. ``robot.perturbed(mass=0.7)``). Kp > 0, Kd > 0: outer
    loop gains [1/s^2], [1/s]. Gamma > 0: adaptation gains, scalar or one per parameter.
    Q: the Lyapunov weight (III.48), default I. parameters: "links" or "full" (module
    doc); mass_floor: fraction of each initial link mass below which the estimate may not
    go. friction_compensation, include_rotor: as in ComputedTorque. record: keep the
    estimate of every sample (``stats()["theta"]``).
    """

    model: Any
    Kp: Any
    Kd: Any
    Gamma: Any = 1.0
    Q: Any = 1.0
    parameters: str = "links"
    mass_floor: float = 0.1
    friction_compensation: bool = True
    include_rotor: bool = True
    record: bool = True

    name: ClassVar[str] = "adaptive-computed-torque"

    def __post_init__(self) -> None:
        super().__post_init__()
        s = object.__setattr__
        m = check_model(self.model)
        n = m.n
        s(self, "Kp", gain_vector(self.Kp, n, "Kp"))
        s(self, "Kd", gain_vector(self.Kd, n, "Kd"))
        par = Parametrization(m, self.parameters, float(self.mass_floor))
        s(self, "_par", par)
        s(self, "Gamma", adaptation_gains(self.Gamma, par.p))
        P = lyapunov_P(self.Kp, self.Kd, self.Q)
        s(self, "P", P)
        s(self, "_PP", np.ascontiguousarray(np.stack([P[n:, :n], P[n:, n:]])))  # P21, P22
        s(self, "_gT", self.Gamma * self.Ts)
        # the rotor inertia is in the estimated model (armature); its friction is added
        known = KnownTerms.of(
            m, self.include_rotor, self.friction_compensation, rotor_inertia=False
        )
        s(self, "_known", known)
        s(self, "_rotor", known.use_rot)
        s(self, "_R", np.array(m.reflected_inertia) if known.use_rot else np.zeros(n))
        s(self, "_inv_m0", 1.0 / par.m0)
        s(self, "_zero", np.zeros(n))
        s(self, "_unit", np.eye(n))
        s(self, "_links", par.kind == "links")
        # per-joint constants of the kernel (_act_step's K); the known terms not
        # compensated are zero rows
        K = np.zeros((10, n))
        K[0], K[1], K[2] = self.Kp, self.Kd, self._R
        if known.use_rot:
            K[3], K[9] = known.N, known.Bm
        if known.use_fric:
            K[4], K[5], K[6] = known.Fv, known.Fc_pos, known.Fc_neg
        K[7], K[8] = self._inv_m0, par.floor
        s(self, "_K", K)
        s(self, "_ivs", float(known.inv_vc[0]) if known.use_fric else 0.0)
        s(self, "_nolog", np.empty((0, par.p)))

    @property
    def theta0(self) -> np.ndarray:
        """The initial estimate (link masses for "links", the 10 n parameters for "full")."""
        return self._par.theta0.copy()

    def init_state(self, ctx: SimContext) -> AdaptiveState:
        check_n(ctx, self.model.n, "the controller's model")
        par = self._par
        n = self.model.n
        log = np.empty((ctx.t.size, par.p)) if self.record else None
        st = AdaptiveState.new(par.theta0, self.model.model.copy(), log)  # structure only
        if par.kind == "links":
            for i in range(n):
                mi = self.model.model.copy()
                for j in range(1, n + 1):
                    if j != i + 1:
                        mi.inertias[j] = pin.Inertia.Zero()
                st.links.append((mi, mi.createData()))
        else:
            m0 = self.model.model.copy()
            m0.gravity = pin.Motion.Zero()
            # one data per call: the n regressors stay distinct even if Pinocchio returned
            # views of its data instead of copies
            st.links = [(m0, m0.createData(), self._unit[j]) for j in range(n)]
        return st

    def step(self, state: AdaptiveState, t: float, y: Measurement, r: Reference) -> np.ndarray:
        st = state
        q = y.q
        if self._links:  # the mass matrix of each link alone
            Ms = tuple([pin.crba(mi, di, q) for mi, di in st.links])
        else:  # Y(q, 0, e_j), gravity-free
            zero = self._zero
            Ms = tuple(
                [
                    pin.computeJointTorqueRegressor(mj, dj, q, zero, e).reshape(q.size, -1)
                    for mj, dj, e in st.links
                ]
            )
        # (Pinocchio returns a 1-joint arm's n x 10 regressor as a vector)
        Yq = pin.computeJointTorqueRegressor(st.model, st.data, q, y.qd, y.qdd).reshape(q.size, -1)
        log = st.log
        return _act_step(
            self._links, q, y.qd, y.qdd, r.q, r.qd, r.qdd, Yq, Ms, self._par.B_arr, st.theta,
            self._gT, self._K, self._PP, self._ivs, self._nolog if log is None else log, st.cnt,
        )  # fmt: skip

    def stats(self, state: AdaptiveState) -> dict[str, Any]:
        out: dict[str, Any] = {
            "theta_final": state.theta.copy(),
            "theta0": self._par.theta0.copy(),
            "resets": int(state.cnt[0]),
            "clipped_samples": int(state.cnt[1]),
        }
        if state.log is not None:
            out["theta"] = state.log[: int(state.cnt[2])].copy()
        return out
