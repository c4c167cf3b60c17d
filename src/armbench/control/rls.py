"""Recursive least squares with a forgetting factor, numerically guarded.

Source: the thesis on model reference adaptive control of the Stanford manipulator with a
rule-based supervisor, Eqs. (3.30)-(3.32) (the parameter update of
the decentralized MRAC; forgetting factor 0.98, F(0) = 10000 I in section 4.1). For the
linear-in-the-parameters model ``y(k) = theta^T phi(k-1)``, one update is::

    eps0   = y(k) - theta(k-1)^T phi(k-1)                 a priori error (3.30)
    g      = F(k-1) phi(k-1) / (lam + phi^T F(k-1) phi)   gain
    theta(k) = theta(k-1) + g eps0                        (3.31)
    F(k)   = [F(k-1) - g phi^T F(k-1)] / lam              (3.32)

``theta(k)`` is then exactly the minimizer of the exponentially weighted cost
``sum_i lam^(k-i) (y(i) - theta^T phi(i-1))^2 + lam^k (theta - theta0)^T F0^-1 (theta - theta0)``
(the batch solution, checked in ``tests/test_rls.py``). The extracted (3.31) prints the
gain's denominator as ``1 + phi^T F phi`` while (3.32) has ``lam + phi^T F phi``; only the
second pair is the weighted least-squares solution (the first mixes two forgetting
factors), so it is the one implemented.

Numerical guards (each documented, each cheap):

* **Symmetry**: F is symmetrized after every update (round-off in ``g phi^T F`` otherwise
  drifts it off symmetric and, over thousands of samples, off positive definite).
* **Positive definiteness**: if the update leaves a non-positive or non-finite diagonal
  entry, or the gain's denominator is not positive, F is reset to ``f_reset I`` (the
  initial covariance) and theta is kept: a restart of the adaptation, never a NaN.
* **Covariance wind-up under poor excitation**: with ``lam < 1`` the directions of theta
  that phi does not excite are divided by ``lam`` every sample, so F grows as
  ``lam^-k`` (0.98: x 1e8 in 1000 samples) and the next informative sample then makes a
  huge, noise-driven jump. The guard bounds ``trace(F) <= trace_max`` (default: the trace
  of F(0)) by scaling F down whenever the update exceeds it. While the trace is below the
  bound (persistent excitation) the update is exactly the one above.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from armbench.util.errors import ValidationError
from armbench.util.jit import njit

__all__ = ["RLS", "rls_update"]


@njit
def rls_update(theta, F, phi, y, lam, trace_max, f_reset, Fphi):  # pragma: no cover - numba
    """One RLS update in place (module doc): ``theta`` (p,), ``F`` (p, p) symmetric
    positive definite, regressor ``phi`` (p,), measurement ``y``, forgetting factor
    ``lam`` in (0, 1], ``trace_max`` the wind-up bound (inf: none), ``f_reset`` the
    scale of the reset covariance, ``Fphi`` (p,) scratch. Returns the a priori error."""
    p = theta.size
    e = y
    for i in range(p):
        e -= theta[i] * phi[i]
    den = lam
    for i in range(p):
        s = 0.0
        for j in range(p):
            s += F[i, j] * phi[j]
        Fphi[i] = s
        den += phi[i] * s
    if not (den > 0.0) or not math.isfinite(den):
        _reset(F, f_reset)
        return e
    inv_den = 1.0 / den
    for i in range(p):
        theta[i] += Fphi[i] * inv_den * e
    inv_lam = 1.0 / lam
    tr = 0.0
    ok = True
    for i in range(p):
        gi = Fphi[i] * inv_den
        for j in range(i, p):
            v = (0.5 * (F[i, j] + F[j, i]) - gi * Fphi[j]) * inv_lam
            F[i, j] = v
            F[j, i] = v
        d = F[i, i]
        if not (d > 0.0) or not math.isfinite(d):
            ok = False
        tr += d
    if not ok:
        _reset(F, f_reset)
    elif tr > trace_max:
        scale = trace_max / tr
        for i in range(p):
            for j in range(p):
                F[i, j] *= scale
    return e


@njit
def _reset(F, f):  # pragma: no cover - numba
    p = F.shape[0]
    for i in range(p):
        for j in range(p):
            F[i, j] = f if i == j else 0.0


class RLS:
    """A recursive least-squares estimator (module doc) for ``y = theta^T phi``.

    n_params: p; lam: forgetting factor in (0, 1] (thesis: 0.98); F0: initial covariance,
    a scalar (``F0 I``, thesis: 10000) or a (p, p) symmetric positive definite matrix;
    theta0: initial estimate (default zeros); trace_max: the anti-wind-up bound on
    trace(F) (default trace(F0); ``inf`` disables it).

    This is a small stateful estimator (like a scikit-learn estimator after ``fit``):
    ``update(phi, y)`` returns the a priori error and updates ``theta`` and ``F``.
    """

    def __init__(
        self,
        n_params: int,
        *,
        lam: float = 0.98,
        F0: Any = 1e4,
        theta0: Any = None,
        trace_max: float | None = None,
    ):
        if not (isinstance(n_params, int | np.integer) and n_params >= 1):
            raise ValidationError("n_params", f"must be an integer >= 1, got {n_params!r}")
        p = int(n_params)
        self.lam = check_forgetting(lam)
        F0a = np.asarray(F0, dtype=float)
        if F0a.ndim == 0:
            if not (math.isfinite(float(F0a)) and F0a > 0):
                raise ValidationError("F0", f"must be a positive number or matrix, got {F0!r}")
            F0a = float(F0a) * np.eye(p)
        if F0a.shape != (p, p) or not np.allclose(F0a, F0a.T):
            raise ValidationError("F0", f"must be a symmetric ({p}, {p}) matrix")
        try:
            np.linalg.cholesky(F0a)
        except np.linalg.LinAlgError:
            raise ValidationError("F0", "must be positive definite") from None
        self.F = F0a.copy()
        self.theta = np.zeros(p) if theta0 is None else np.array(theta0, dtype=float)
        if self.theta.shape != (p,):
            raise ValidationError("theta0", f"must have {p} entries, got {self.theta.shape}")
        tm = float(np.trace(F0a)) if trace_max is None else float(trace_max)
        if not tm > 0:
            raise ValidationError("trace_max", f"must be positive (inf: no bound), got {tm!r}")
        self.trace_max = tm
        self.f_reset = float(np.trace(F0a)) / p
        self._Fphi = np.zeros(p)

    @property
    def n_params(self) -> int:
        return self.theta.size

    def update(self, phi: Any, y: float) -> float:
        """Fold in one sample ``y = theta^T phi``; returns the a priori error."""
        phi = np.ascontiguousarray(phi, dtype=float)
        if phi.shape != self.theta.shape:
            raise ValidationError("phi", f"must have {self.theta.size} entries, got {phi.shape}")
        return float(
            rls_update(
                self.theta, self.F, phi, float(y), self.lam, self.trace_max, self.f_reset,
                self._Fphi,
            )
        )  # fmt: skip

    def predict(self, phi: Any) -> float:
        """``theta^T phi`` with the current estimate."""
        return float(np.dot(self.theta, np.asarray(phi, dtype=float)))


def check_forgetting(lam: Any, field: str = "lam") -> float:
    """``lam`` as a float in (0, 1], else ValidationError naming ``field``."""
    try:
        v = float(lam)
    except (TypeError, ValueError):
        raise ValidationError(field, f"must be a number in (0, 1], got {lam!r}") from None
    if not (0.0 < v <= 1.0):
        raise ValidationError(field, f"must be in (0, 1] (thesis: 0.98), got {lam!r}")
    return v
