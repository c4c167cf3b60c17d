"""The stacked joint-torque regressor of a log and the arm's base parameters.

Per sample the joint torques are linear in the standard parameters (Atkeson, An and
Hollerbach; Khalil's notation, joint ``j`` 1-based)::

    tau = Y(q, qd, qdd) phi + diag(qdd) Ia + diag(qd) Fv + diag(s(qd)) Fc

``Y`` is Pinocchio's joint-torque regressor (:meth:`armbench.model.robot.Robot.regressor`)
and ``phi`` its ten parameters per link, inertia about the joint-frame origin:
``Mj, MXj, MYj, MZj, XXj, XYj, YYj, XZj, YZj, ZZj``. ``Iaj`` is the rotor inertia
reflected to joint j (``N^2 Jm``: a column only where the arm has motors on every joint),
``Fvj`` the viscous and ``Fcj`` the Coulomb friction, symmetric (one level for both
directions: a direction-dependent arm's ``(Fc_pos + Fc_neg) / 2``). The sign is smoothed as
the arm's own friction term is (:func:`armbench.model.terms.friction`): ``s(qd) =
tanh(qd / v_c)``, ``v_c`` the robot's ``coulomb_velocity`` (1 mrad/s by default) unless
given.

Base parameters (Gautier and Khalil, "Direct calculation of minimum set of inertial
parameters of serial robots", IEEE Trans. Robotics and Automation 1990, give the
regrouping in closed form; Gautier, "Numerical calculation of the base inertial
parameters of robots", J. Robotic Systems 1991, computes it from the regressor by QR): the
regressor is stacked over random samples (q uniform within the joint limits, qd and qdd
uniform in +-qd_max, in rad/s and rad/s^2), its columns scaled to unit norm. Its rank is
the count of pivots of the QR decomposition with column pivoting above ``tol`` times the
first (the sine of the angle between a column and the span of those chosen before it;
default 1e-8: on the SCORBOT, with 100 samples, the smallest kept pivot is 0.50 and the
largest dropped one 1.2e-15). Which columns make the base is chosen in Khalil's
preference order: per link ``XX, XY, XZ, YZ, ZZ, MX, MY``, then ``YY, MZ, M``, links base to
tool, then ``Ia``, ``Fv``, ``Fc``; a column is kept when its pivot in the QR decomposition
*without* pivoting in that order exceeds ``tol``, so the distal link's ``Mj, MZj, YYj``
regroup into the links before it, as in Khalil's rules. The two counts must agree (else
the decision is ambiguous at ``tol`` and it says so). Each base parameter is then its
chosen column's parameter plus the dependent ones, with the coefficients ``beta`` of
``W_dependent = W_base beta`` (least squares, exact up to rounding; coefficients below
``tol`` of the columns' scale ratio are exact zeros).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from armbench.model.robot import Robot
from armbench.util.errors import ValidationError

__all__ = [
    "BaseParameters",
    "base_parameters",
    "link_body",
    "parameter_names",
    "standard_parameters",
    "stacked_regressor",
]

_INERTIAL = ("M", "MX", "MY", "MZ", "XX", "XY", "YY", "XZ", "YZ", "ZZ")  # Pinocchio's order
# Khalil's preference: the parameters his rules keep first, the ones they regroup last
_PREFERENCE = ("XX", "XY", "XZ", "YZ", "ZZ", "MX", "MY", "YY", "MZ", "M")
DEFAULT_TOL = 1e-8


def _has_rotors(robot: Robot) -> bool:
    return robot.has_motors


def parameter_names(robot: Robot) -> tuple[str, ...]:
    """The standard parameters' names in the regressor's column order."""
    names = [f"{p}{j + 1}" for j in range(robot.n) for p in _INERTIAL]
    if _has_rotors(robot):
        names += [f"Ia{j + 1}" for j in range(robot.n)]
    names += [f"Fv{j + 1}" for j in range(robot.n)]
    names += [f"Fc{j + 1}" for j in range(robot.n)]
    return tuple(names)


def standard_parameters(robot: Robot) -> np.ndarray:
    """The robot's own standard parameters in :func:`parameter_names`' order."""
    parts = [robot.inertial_parameters()]
    if _has_rotors(robot):
        parts.append(robot.reflected_inertia)
    parts += [robot.Fv, 0.5 * (robot.Fc_pos + robot.Fc_neg)]
    return np.concatenate(parts)


def link_body(phi: np.ndarray, j: int) -> tuple[float, np.ndarray, np.ndarray]:
    """(mass, centre of mass, inertia about the centre of mass) of link ``j`` (0-based)
    from its ten standard parameters in ``phi`` (the mass must not be 0)."""
    m = float(phi[10 * j])
    c = np.asarray(phi[10 * j + 1 : 10 * j + 4]) / m
    Ixx, Ixy, Iyy, Ixz, Iyz, Izz = phi[10 * j + 4 : 10 * j + 10]
    I_o = np.array([[Ixx, Ixy, Ixz], [Ixy, Iyy, Iyz], [Ixz, Iyz, Izz]])
    return m, c, I_o - m * (float(c @ c) * np.eye(3) - np.outer(c, c))


def _samples(a: np.ndarray, n: int, name: str) -> np.ndarray:
    a = np.asarray(a, dtype=float)
    if a.ndim != 2 or a.shape[1] != n:
        raise ValidationError(name, f"must be (K, {n}) samples, got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValidationError(name, "must be finite")
    return a


def stacked_regressor(
    robot: Robot,
    q: np.ndarray,
    qd: np.ndarray,
    qdd: np.ndarray,
    *,
    coulomb_velocity: float | None = None,
) -> np.ndarray:
    """The regressor of every sample, (K, n, P): ``W[k] @ phi`` is the torque at sample k
    for the standard parameters ``phi`` (:func:`standard_parameters`' order)."""
    n = robot.n
    q, qd, qdd = (_samples(a, n, s) for a, s in ((q, "q"), (qd, "qd"), (qdd, "qdd")))
    if not (q.shape == qd.shape == qdd.shape):
        raise ValidationError("qd", f"q {q.shape}, qd {qd.shape}, qdd {qdd.shape} must match")
    vc = robot.coulomb_velocity if coulomb_velocity is None else float(coulomb_velocity)
    if not vc > 0:
        raise ValidationError("coulomb_velocity", f"must be positive (rad/s), got {vc!r}")
    K = q.shape[0]
    extra = 3 if _has_rotors(robot) else 2
    W = np.zeros((K, n, 10 * n + extra * n))
    model, data = robot.model, robot.model.createData()
    import pinocchio as pin

    reg = pin.computeJointTorqueRegressor
    for k in range(K):
        W[k, :, : 10 * n] = reg(model, data, q[k], qd[k], qdd[k])
    j = np.arange(n)
    c = 10 * n
    if _has_rotors(robot):
        W[:, j, c + j] = qdd
        c += n
    W[:, j, c + j] = qd
    W[:, j, c + n + j] = np.tanh(qd / vc)
    return W


@dataclass(frozen=True)
class BaseParameters:
    """The identifiable combinations of an arm's standard parameters.

    ``names``: every standard parameter (:func:`parameter_names`); ``base``: the index of
    each base parameter's own column; ``dependent``: the columns regrouped into the base
    ones, ``beta`` (len(base), len(dependent)) their coefficients, so base parameter k is
    ``phi[base[k]] + beta[k] @ phi[dependent]``; ``unidentifiable``: the columns that are
    zero on every sample (no torque ever depends on them). ``pivots``: the pivoted QR's
    diagonal (unit-norm columns), ``tol`` the rank tolerance on it.
    """

    names: tuple[str, ...]
    base: np.ndarray
    dependent: np.ndarray
    beta: np.ndarray
    unidentifiable: np.ndarray
    pivots: np.ndarray
    tol: float
    coulomb_velocity: float

    @property
    def rank(self) -> int:
        return int(self.base.size)

    @property
    def matrix(self) -> np.ndarray:
        """K (rank, P) with base = K @ phi."""
        Km = np.zeros((self.rank, len(self.names)))
        Km[np.arange(self.rank), self.base] = 1.0
        Km[:, self.dependent] = self.beta
        return Km

    def of(self, phi: np.ndarray) -> np.ndarray:
        """The base parameters of standard parameters ``phi``."""
        return self.matrix @ np.asarray(phi, float)

    def columns(self, W: np.ndarray) -> np.ndarray:
        """The base regressor: the base columns of a (..., P) regressor."""
        return W[..., self.base]

    @property
    def labels(self) -> tuple[str, ...]:
        """Each base parameter's short name: its own column's parameter with an R
        (Khalil's regrouped ``ZZ1R``) when others are regrouped into it."""
        out = []
        for k, b in enumerate(self.base):
            grouped = np.any(np.abs(self.beta[k]) > 0)
            out.append(self.names[b] + ("R" if grouped else ""))
        return tuple(out)

    def combination(self, k: int, digits: int = 4) -> str:
        """Base parameter k in words, e.g. ``ZZ1 + Ia1 + YY2 + 0.0484 M3``."""
        terms = [self.names[self.base[k]]]
        for d, c in zip(self.dependent, self.beta[k], strict=True):
            if c == 0.0:
                continue
            mag = abs(c)
            coef = "" if abs(mag - 1.0) < 1e-9 else f"{mag:.{digits}g} "
            terms.append(("- " if c < 0 else "+ ") + coef + self.names[d])
        return " ".join(terms)

    def describe(self) -> list[str]:
        """One line per base parameter (label = combination), then the unidentifiable."""
        lines = [f"{lab} = {self.combination(k)}" for k, lab in enumerate(self.labels)]
        if self.unidentifiable.size:
            lines.append(
                "no effect on any torque: " + ", ".join(self.names[i] for i in self.unidentifiable)
            )
        return lines


def _preference(robot: Robot, names: Sequence[str]) -> np.ndarray:
    n = robot.n
    order = [j * 10 + _INERTIAL.index(p) for j in range(n) for p in _PREFERENCE]
    order += list(range(10 * n, len(names)))
    return np.array(order)


def base_parameters(
    robot: Robot,
    *,
    samples: int = 100,
    seed: int = 0,
    tol: float = DEFAULT_TOL,
    coulomb_velocity: float | None = None,
) -> BaseParameters:
    """The base parameters of ``robot`` from ``samples`` random configurations (see the
    module docstring for the rule)."""
    if not (isinstance(samples, int) and samples >= 1):
        raise ValidationError("samples", f"must be a positive integer, got {samples!r}")
    if not 0 < tol < 1:
        raise ValidationError("tol", f"must be in (0, 1), got {tol!r}")
    n = robot.n
    rng = np.random.default_rng(seed)
    lo = np.maximum(robot.q_min, -np.pi)
    hi = np.minimum(robot.q_max, np.pi)
    q = rng.uniform(lo, hi, (samples, n))
    qd = rng.uniform(-robot.qd_max, robot.qd_max, (samples, n))
    qdd = rng.uniform(-robot.qd_max, robot.qd_max, (samples, n))
    vc = robot.coulomb_velocity if coulomb_velocity is None else float(coulomb_velocity)
    W = stacked_regressor(robot, q, qd, qdd, coulomb_velocity=vc).reshape(samples * n, -1)
    names = parameter_names(robot)
    norms = np.linalg.norm(W, axis=0)
    scale = norms.max()
    zero = norms <= 1e-12 * scale
    Ws = W[:, ~zero] / norms[~zero]
    R = scipy.linalg.qr(Ws, mode="r", pivoting=True)[0]
    pivots = np.abs(np.diag(R))
    rank = int(np.sum(pivots > tol * pivots[0]))
    order = [i for i in _preference(robot, names) if not zero[i]]
    Wo = W[:, order] / norms[order]
    Ro = scipy.linalg.qr(Wo, mode="r")[0]
    keep = np.abs(np.diag(Ro)) > tol
    base = np.sort(np.array(order)[keep])
    if base.size != rank:
        raise ValidationError(
            "tol",
            f"the rank is ambiguous at tol = {tol:g}: pivoted QR finds {rank}, the "
            f"preference order {base.size} independent columns (pivots {pivots.tolist()})",
        )
    dependent = np.array(sorted(set(order) - set(base.tolist())), dtype=int)
    if dependent.size:
        beta = np.linalg.lstsq(W[:, base], W[:, dependent], rcond=None)[0]
        # rounding noise in the coefficients: anything below tol relative to the
        # dependent column's scale against the base column's is an exact zero
        rel = np.abs(beta) * norms[base][:, None] / norms[dependent][None, :]
        beta = np.where(rel > tol, beta, 0.0)
    else:
        beta = np.zeros((base.size, 0))
    return BaseParameters(
        names=names,
        base=base,
        dependent=dependent,
        beta=beta,
        unidentifiable=np.flatnonzero(zero),
        pivots=pivots,
        tol=float(tol),
        coulomb_velocity=vc,
    )
