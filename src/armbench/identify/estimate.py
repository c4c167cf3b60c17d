"""Base parameters from a log: derivatives, weighted least squares, covariance, and whether
the estimate can be a physical arm.

* Velocity and acceleration (``velocity="filter"``): q through a zero-phase Butterworth
  low pass (``scipy.signal.filtfilt``, order 4 run forward and back: gain
  ``1 / (1 + (f / fc)^8)``), then central differences (``numpy.gradient``) once for qd and
  again for qdd. The cut-off, unless given, is chosen from the data (:func:`choose_cutoff`):
  the noise floor of each joint's q periodogram (Blackman-Harris window, linear trend
  removed) is its median over fs/4 .. fs/2, where a log sampled for control holds only
  noise; the excitation band ends at the highest local maximum of the periodogram that
  stands 100 times (20 dB) above that floor (a peak, not the last bin above the
  threshold: the window's main lobe would widen the band by a few bins); the cut-off is
  3 times that band edge (the filter lowers the top harmonic by 1.5e-4), at most 0.4 times
  the Nyquist frequency. Encoder quantization makes the rule matter: where a joint turns
  round, its quantization error is a slow staircase, and its acceleration error grows as
  the cut-off squared (a 4 s SCORBOT log with a 1 Hz top harmonic, 4096 counts per turn,
  0.05 N m torque noise: the 95 % intervals covered the truth in 80 % of 100 draws at an
  8.7 Hz cut-off, 92-94 % at 2-4 Hz; ``tests/test_identify.py``, 0.1 N m: 94 % at the
  rule's 3 Hz). The first and last ``2.5 / cutoff`` seconds are dropped: there the
  filter's start-up leaves qdd errors above 1e-4 of its range (measured on a
  three-harmonic q at 5 and 12.5 Hz). ``velocity="log"`` uses the log's own qd and qdd.
* The torque is not filtered, so white sensor noise stays white and the covariance below
  holds. On a computed-torque run of the SCORBOT (``docs/identification.md``) its
  residual is the law's chatter, 1.3-2.4 N m, and the intervals are wide but cover the
  truth; filtered like q and decimated to every 20th sample, the residual fell to
  0.02-0.06 N m and the intervals missed 7 of the 22 base parameters.
* Weighted least squares: ordinary least squares on the stacked base regressor first;
  its residual variance per joint ``sigma_j^2 = |r_j|^2 / (K - b / n)`` (b base
  parameters, K samples) weights each joint's rows by ``1 / sigma_j``; the weighted fit's
  covariance is ``s^2 (A_w^T A_w)^-1`` with ``s^2`` its residual variance per row (about 1
  when the weights are right), and the 95 % intervals use Student's t with ``K n - b``
  degrees of freedom. Both fits solve through the R factor of the stacked regressor
  (:func:`r_factor`).
* Physical consistency (:func:`check_consistency`): M(q) + diag(Ia) positive definite at
  up to 200 samples of the data (from the base parameters alone: M's columns are the
  base regressor at qd = 0 and a unit qdd, less gravity), and a physical standard set
  with the estimated base parameters: positive masses, inertias about the centre of mass
  positive semi-definite and obeying the triangle inequality
  (:func:`armbench.model.robot.check_inertia`), Ia, Fv, Fc >= 0. The first candidate is
  the description's own parameters with each base parameter's own parameter set so that
  the base parameters are the estimate (:func:`standard_behind`); when it fails (a
  slender link's inertia is at the triangle inequality's edge, so noise alone can push
  it over), the parameters that no torque tells apart are moved by alternating
  projections (Dykstra's) between the standard sets with these base parameters and the
  physical ones (each link's pseudo-inertia ``[[tr(I)/2 1 - I, h], [h^T, m]]`` positive
  semi-definite, which is the triangle inequality and a non-negative mass: Wensing, Kim
  and Slotine, "Linear matrix inequalities for physically consistent inertial parameter
  identification: a statistical perspective on the mass distribution", IEEE Robotics
  and Automation Letters 2018). Both sets are convex, so the projections meet when they
  can; when they do not within 2000 rounds, the first candidate's failures are reported.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
import scipy.linalg
import scipy.optimize
import scipy.signal
import scipy.stats

from armbench.identify.log import Log
from armbench.identify.regressor import (
    BaseParameters,
    base_parameters,
    link_body,
    parameter_names,
    stacked_regressor,
    standard_parameters,
)
from armbench.model.robot import Robot, check_inertia
from armbench.util.errors import ValidationError

__all__ = [
    "Consistency",
    "Derivatives",
    "Identification",
    "check_consistency",
    "choose_cutoff",
    "derivatives",
    "fit",
]

FILTER_ORDER = 4
BAND_SNR = 100.0  # the excitation band: spectrum this far above the noise floor
CUTOFF_FACTOR = 3.0
TRIM_PERIODS = 2.5  # seconds dropped at each end, in periods of the cut-off
CONSISTENCY_SAMPLES = 200
QR_BLOCK = 256


def r_factor(A: np.ndarray) -> np.ndarray:
    """The R factor of a tall ``A`` (rows >= columns), block by block: the QR of each
    block stacked under the R so far (a tall-skinny QR; Q is never formed). One LAPACK
    QR of a 10000 x 23 matrix took 0.35-0.7 s on a loaded 2-core machine (OpenBLAS's
    threads contending), blocks of 256 rows 6 ms."""
    m = A.shape[1]
    R = np.linalg.qr(A[: max(QR_BLOCK, m)], mode="r")
    for i in range(max(QR_BLOCK, m), A.shape[0], QR_BLOCK):
        R = np.linalg.qr(np.vstack([R, A[i : i + QR_BLOCK]]), mode="r")
    return R[:m] if R.shape[0] >= m else np.vstack([R, np.zeros((m - R.shape[0], m))])


def choose_cutoff(q: np.ndarray, h: float) -> tuple[float, float, float]:
    """(cut-off, band edge, noise floor) [Hz, Hz, rad^2/Hz] of positions ``q`` (K, n)
    sampled every ``h`` s, by the rule of the module docstring (the widest joint decides)."""
    fs = 1.0 / h
    f, P = scipy.signal.periodogram(q, fs, window="blackmanharris", detrend="linear", axis=0)
    upper = f >= fs / 4
    band = float(f[1])  # a log without any line: its lowest resolved frequency
    floors = []
    for j in range(q.shape[1]):
        p = P[:, j]
        floor = float(np.median(p[upper]))
        floors.append(floor)
        peak = np.flatnonzero(
            (p[1:-1] > p[:-2]) & (p[1:-1] >= p[2:]) & (p[1:-1] > BAND_SNR * floor)
        )
        if peak.size:
            band = max(band, float(f[peak[-1] + 1]))
    cutoff = min(CUTOFF_FACTOR * band, 0.4 * fs / 2)
    return cutoff, band, max(floors)


@dataclass(frozen=True)
class Derivatives:
    """q, qd, qdd at the kept samples ``keep`` (indices into the log) and how they were
    obtained: ``method`` "filter" (with ``cutoff``, ``band`` [Hz] and the ``noise_floor``
    of the q spectrum) or "log"."""

    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    keep: np.ndarray
    method: str
    cutoff: float | None = None
    band: float | None = None
    noise_floor: float | None = None
    trim: float = 0.0


def derivatives(
    log: Log, *, velocity: Literal["filter", "log"] = "filter", cutoff: float | None = None
) -> Derivatives:
    """Positions, velocities and accelerations for the fit (module docstring)."""
    if velocity == "log":
        if log.qd is None or log.qdd is None:
            raise ValidationError(
                "velocity", "'log' needs qd_i and qdd_i columns in the log; use 'filter'"
            )
        return Derivatives(log.q, log.qd, log.qdd, np.arange(len(log)), "log")
    if velocity != "filter":
        raise ValidationError("velocity", f"must be 'filter' or 'log', got {velocity!r}")
    h = log.check_uniform()
    nyq = 0.5 / h
    fc_auto, band, floor = choose_cutoff(np.asarray(log.q), h)
    if cutoff is None:
        fc = fc_auto
    else:
        fc = float(cutoff)
        if not (math.isfinite(fc) and 0 < fc < nyq):
            raise ValidationError(
                "cutoff", f"must be in (0, {nyq:g}) Hz (the Nyquist frequency), got {cutoff!r}"
            )
    b, a = scipy.signal.butter(FILTER_ORDER, fc / nyq)
    trim = TRIM_PERIODS / fc
    keep = np.flatnonzero((log.t >= log.t[0] + trim) & (log.t <= log.t[-1] - trim))
    if keep.size < 10:
        raise ValidationError(
            "log",
            f"too short: {log.t[-1] - log.t[0]:.3g} s leaves {keep.size} samples after "
            f"dropping {trim:.3g} s at each end (3 periods of the {fc:.3g} Hz cut-off)",
        )
    qf = scipy.signal.filtfilt(b, a, log.q, axis=0)
    qd = np.gradient(qf, h, axis=0)
    qdd = np.gradient(qd, h, axis=0)
    return Derivatives(qf[keep], qd[keep], qdd[keep], keep, "filter", fc, band, floor, trim=trim)


@dataclass(frozen=True)
class Consistency:
    """``problems``: one line each (empty: consistent); ``min_eig_M``: the smallest
    eigenvalue of M(q) + diag(Ia) over the checked samples; ``standard``: the physical
    standard set with the estimated base parameters (or, when there is none, the one
    behind the estimate that failed); ``searched``: the set behind the estimate was not
    physical, so a physical one was searched for (:func:`check_consistency`)."""

    problems: tuple[str, ...]
    min_eig_M: float
    samples: int
    standard: np.ndarray
    searched: bool = False

    @property
    def ok(self) -> bool:
        return not self.problems


def standard_behind(base: BaseParameters, theta: np.ndarray, prior: np.ndarray) -> np.ndarray:
    """``prior`` with each base parameter's own parameter set so that ``base.of`` of the
    result is ``theta`` (the dependent parameters keep their prior values)."""
    phi = np.array(prior, dtype=float)
    phi[base.base] = theta - base.beta @ phi[base.dependent]
    return phi


def check_consistency(
    robot: Robot, base: BaseParameters, theta: np.ndarray, q: np.ndarray
) -> Consistency:
    """Whether base parameters ``theta`` can be ``robot``'s arm (module docstring), with
    M(q) checked at up to 200 evenly spaced rows of ``q`` (K, n)."""
    theta = np.asarray(theta, float)
    if theta.shape != (base.rank,):
        raise ValidationError("theta", f"must be {base.rank} base parameters, got {theta.shape}")
    n = robot.n
    q = np.asarray(q, float)
    rows = np.unique(
        np.linspace(0, q.shape[0] - 1, min(CONSISTENCY_SAMPLES, q.shape[0])).astype(int)
    )
    qs = q[rows]
    S = qs.shape[0]
    # M's columns: Y(q, 0, e_k) - Y(q, 0, 0), all samples and columns in one stacked call
    Q = np.repeat(qs, n + 1, axis=0)
    A = np.zeros((S * (n + 1), n))
    for k in range(n):
        A[k + 1 :: n + 1, k] = 1.0
    W = base.columns(
        stacked_regressor(robot, Q, np.zeros_like(Q), A, coulomb_velocity=base.coulomb_velocity)
    )
    tau = (W @ theta).reshape(S, n + 1, n)
    M = tau[:, 1:, :] - tau[:, :1, :]  # (S, k, i): column k of M at row i
    M = 0.5 * (M + np.swapaxes(M, 1, 2))
    eig = np.linalg.eigvalsh(M)[:, 0]
    problems: list[str] = []
    worst = int(np.argmin(eig))
    if eig[worst] <= 0:
        bad = int(np.sum(eig <= 0))
        problems.append(
            f"M(q) is not positive definite at {bad} of {S} checked samples (smallest "
            f"eigenvalue {eig[worst]:.4g} at q = {np.round(qs[worst], 4).tolist()})"
        )
    prior = standard_parameters(robot)
    phi = standard_behind(base, theta, prior)
    found = _standard_problems(robot, phi)
    searched = False
    if found:
        searched = True
        phi2 = _physical_standard(robot, base, phi, prior)
        if phi2 is not None and not _standard_problems(robot, phi2):
            phi, found = phi2, []
        else:
            found.append(
                "and alternating projections found no physical standard set with these "
                f"base parameters in {POCS_ITERATIONS} rounds"
            )
    return Consistency((*problems, *found), float(eig[worst]), S, phi, searched)


def _standard_problems(robot: Robot, phi: np.ndarray) -> list[str]:
    """What keeps standard parameters ``phi`` from being a physical arm: a mass <= 0, an
    inertia about the centre of mass that is not positive semi-definite or breaks the
    triangle inequality, a negative Ia, Fv or Fc."""
    out: list[str] = []
    n = robot.n
    names = parameter_names(robot)
    for j in range(n):
        m = phi[10 * j]
        link = f"link {j + 1} ({robot.links[j].name})"
        if not m > 0:
            out.append(f"{link}: mass M{j + 1} = {m:.4g} kg is not positive")
            continue
        try:
            check_inertia(link_body(phi, j)[2], f"{link}: inertia about the centre of mass")
        except ValidationError as e:
            out.append(str(e))
    out += [
        f"{names[i]} = {phi[i]:.4g} is negative" for i in range(10 * n, len(names)) if phi[i] < 0
    ]
    return out


def _pseudo_inertia(phi: np.ndarray, j: int) -> np.ndarray:
    """Link j's 4 x 4 pseudo-inertia [[tr(I)/2 1 - I, h], [h^T, m]] (I, h = m c about the
    joint origin): positive semi-definite exactly when the link is a physical body (a
    non-negative mass, the triangle inequality)."""
    m, h = phi[10 * j], phi[10 * j + 1 : 10 * j + 4]
    Ixx, Ixy, Iyy, Ixz, Iyz, Izz = phi[10 * j + 4 : 10 * j + 10]
    inertia = np.array([[Ixx, Ixy, Ixz], [Ixy, Iyy, Iyz], [Ixz, Iyz, Izz]])
    J = np.empty((4, 4))
    J[:3, :3] = 0.5 * np.trace(inertia) * np.eye(3) - inertia
    J[:3, 3] = J[3, :3] = h
    J[3, 3] = m
    return J


def _parameters_of(J: np.ndarray) -> np.ndarray:
    """The ten standard parameters of a (symmetric) pseudo-inertia, inverse of
    :func:`_pseudo_inertia`: I = tr(S) 1 - S for its 3 x 3 block S."""
    S = 0.5 * (J[:3, :3] + J[:3, :3].T)
    inertia = np.trace(S) * np.eye(3) - S
    h = 0.5 * (J[:3, 3] + J[3, :3])
    i = inertia
    return np.array([J[3, 3], *h, i[0, 0], i[0, 1], i[1, 1], i[0, 2], i[1, 2], i[2, 2]])


POCS_ITERATIONS = 2000


def _physical_standard(
    robot: Robot, base: BaseParameters, phi: np.ndarray, prior: np.ndarray
) -> np.ndarray | None:
    """A standard set with the base parameters of ``phi`` and every link physical, by
    Dykstra's alternating projections (the two sets are convex, so it tends to the one
    nearest to ``phi``, in the pseudo-inertias' entries): onto the pseudo-inertias at
    least ``1e-6`` of their prior trace above zero (and Ia, Fv, Fc >= 0), then back onto
    the affine set of standard sets with these base parameters, at most 2000 times,
    stopping at the first that is physical. Where the sets do not meet (no physical arm
    has these base parameters): None."""
    n, P = robot.n, len(base.names)
    nr = P - 10 * n
    # x = (J_1 .. J_n flattened, the rotor and friction parameters); phi = A x
    A = np.zeros((P, 16 * n + nr))
    for j in range(n):
        for e in range(16):
            E = np.zeros(16)
            E[e] = 1.0
            A[10 * j : 10 * j + 10, 16 * j + e] = _parameters_of(E.reshape(4, 4))
    A[10 * n :, 16 * n :] = np.eye(nr)
    C = base.matrix @ A
    theta = base.of(phi)
    Cp = np.linalg.pinv(C)
    eps = 1e-6 * np.array([np.trace(_pseudo_inertia(prior, j)) for j in range(n)])
    x = np.concatenate([*(_pseudo_inertia(phi, j).ravel() for j in range(n)), phi[10 * n :]])
    carry = np.zeros_like(x)  # Dykstra's correction of the cone step
    for _ in range(POCS_ITERATIONS):
        Js = x[: 16 * n].reshape(n, 4, 4)
        lam = np.linalg.eigvalsh(0.5 * (Js + np.swapaxes(Js, 1, 2)))[:, 0]
        if np.all(lam >= 0) and np.all(x[16 * n :] >= 0):
            return A @ x
        z = x + carry
        Jz = z[: 16 * n].reshape(n, 4, 4)
        w, V = np.linalg.eigh(0.5 * (Jz + np.swapaxes(Jz, 1, 2)))
        y = np.concatenate(
            [
                np.einsum("jab,jb,jcb->jac", V, np.maximum(w, eps[:, None]), V).ravel(),
                np.maximum(z[16 * n :], 0.0),
            ]
        )
        carry = z - y
        x = y - Cp @ (C @ y - theta)
    return None


@dataclass(frozen=True)
class Identification:
    """The estimate of ``robot``'s base parameters from one log (:func:`fit`).

    ``theta`` and ``covariance`` over ``base``'s parameters (``base.labels``); ``std`` the
    standard deviations, ``interval`` (b, 2) the 95 % intervals; ``nominal`` the
    description's own base parameters; ``sigma`` the per-joint torque noise the weights
    came from [N m]; ``rms`` the weighted fit's residual per joint; ``condition`` the
    condition number of the (unweighted) stacked base regressor.
    """

    robot: str
    base: BaseParameters
    theta: np.ndarray
    covariance: np.ndarray
    nominal: np.ndarray
    sigma: np.ndarray
    rms: np.ndarray
    condition: float
    samples: int
    dof: int
    deriv: Derivatives
    consistency: Consistency
    source: str = ""
    meta: dict[str, Any] = field(default_factory=dict)

    @property
    def std(self) -> np.ndarray:
        return np.sqrt(np.diag(self.covariance))

    @property
    def interval(self) -> np.ndarray:
        half = scipy.stats.t.ppf(0.975, self.dof) * self.std
        return np.column_stack([self.theta - half, self.theta + half])

    @property
    def relative_std(self) -> np.ndarray:
        """100 std / |theta| [%] (Gautier's criterion: above ~30 % a parameter is poorly
        identified by this log)."""
        with np.errstate(divide="ignore"):
            return 100.0 * self.std / np.abs(self.theta)

    def rows(self) -> list[dict[str, Any]]:
        """One row per base parameter: label, combination, estimate, std, interval,
        relative std, the description's value."""
        iv = self.interval
        return [
            {
                "parameter": lab,
                "combination": self.base.combination(k),
                "estimate": float(self.theta[k]),
                "std": float(self.std[k]),
                "ci95_low": float(iv[k, 0]),
                "ci95_high": float(iv[k, 1]),
                "relative_std_percent": float(self.relative_std[k]),
                "description": float(self.nominal[k]),
            }
            for k, lab in enumerate(self.base.labels)
        ]

    def to_dict(self) -> dict[str, Any]:
        d = self.deriv
        return {
            "robot": self.robot,
            "source": self.source,
            "samples": self.samples,
            "derivatives": {
                "method": d.method,
                "cutoff_hz": d.cutoff,
                "band_hz": d.band,
                "noise_floor_rad2_per_hz": d.noise_floor,
                "trim_s": d.trim,
                "filter": f"Butterworth order {FILTER_ORDER}, filtfilt"
                if d.method == "filter"
                else None,
                "rule": (
                    f"cutoff = {CUTOFF_FACTOR:g} x the band edge: the highest local maximum "
                    f"of the q periodogram above {BAND_SNR:g} x its median over fs/4..fs/2"
                )
                if d.method == "filter" and self.meta.get("cutoff_given") is not True
                else None,
            },
            "coulomb_velocity": self.base.coulomb_velocity,
            "rank_tol": self.base.tol,
            "condition_number": self.condition,
            "noise_sigma": self.sigma.tolist(),
            "residual_rms": self.rms.tolist(),
            "parameters": self.rows(),
            "unidentifiable": [self.base.names[i] for i in self.base.unidentifiable],
            "covariance": self.covariance.tolist(),
            "consistency": {
                "ok": self.consistency.ok,
                "problems": list(self.consistency.problems),
                "min_eig_M": self.consistency.min_eig_M,
                "searched": self.consistency.searched,
                "samples": self.consistency.samples,
            },
        }


def fit(
    log: Log,
    robot: Robot,
    *,
    velocity: Literal["filter", "log"] = "filter",
    cutoff: float | None = None,
    coulomb_velocity: float | None = None,
    base: BaseParameters | None = None,
) -> Identification:
    """Identify ``robot``'s base parameters from ``log`` (module docstring). ``base``:
    the base parameters to fit (default :func:`base_parameters` of the robot with this
    ``coulomb_velocity``, the robot's own unless given)."""
    if not isinstance(log, Log):
        raise ValidationError("log", f"must be an armbench.identify.Log, got {type(log).__name__}")
    if log.n != robot.n:
        raise ValidationError(
            "log", f"has {log.n} joints, {robot.name} has {robot.n} (columns q_0..q_{robot.n - 1})"
        )
    if base is None:
        base = base_parameters(robot, coulomb_velocity=coulomb_velocity)
    d = derivatives(log, velocity=velocity, cutoff=cutoff)
    K, n, b = d.keep.size, robot.n, base.rank
    if K * n <= b:
        raise ValidationError("log", f"{K} samples cannot determine {b} base parameters")
    W = base.columns(
        stacked_regressor(robot, d.q, d.qd, d.qdd, coulomb_velocity=base.coulomb_velocity)
    )
    tau = np.asarray(log.tau)[d.keep]
    A = W.reshape(K * n, b)
    y = tau.reshape(K * n)
    R = r_factor(np.column_stack([A, y]))
    theta0 = scipy.linalg.solve_triangular(R[:b, :b], R[:b, b])
    r0 = tau - W @ theta0
    sigma = np.sqrt(np.sum(r0**2, axis=0) / (K - b / n))
    # an exact log has no residual: floor the weights at rounding, not at zero
    sigma = np.maximum(sigma, 1e-15 * np.sqrt(np.mean(tau**2, axis=0)) + 1e-300)
    w = np.tile(1.0 / sigma, K)
    Rw = r_factor(np.column_stack([A * w[:, None], y * w]))
    theta = scipy.linalg.solve_triangular(Rw[:b, :b], Rw[:b, b])
    dof = K * n - b
    s2 = float(Rw[b, b] ** 2) / dof  # the weighted residual's sum of squares
    Rinv = scipy.linalg.solve_triangular(Rw[:b, :b], np.eye(b))
    cov = s2 * Rinv @ Rinv.T
    rms = np.sqrt(np.mean((tau - W @ theta) ** 2, axis=0))
    cond = float(np.linalg.cond(r_factor(A)))  # cond(A) = cond(R)
    cons = check_consistency(robot, base, theta, d.q)
    return Identification(
        robot=robot.name,
        base=base,
        theta=theta,
        covariance=cov,
        nominal=base.of(standard_parameters(robot)),
        sigma=sigma,
        rms=rms,
        condition=cond,
        samples=K,
        dof=dof,
        deriv=d,
        consistency=cons,
        source=log.source,
        meta={"cutoff_given": cutoff is not None},
    )
