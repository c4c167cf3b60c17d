"""Recursive least squares (armbench.control.rls): exact identification of a simulated linear
joint (oracle: the closed-form zero-order-hold discretization, the data from scipy's
integrator), equality with the batch weighted least-squares solution, the forgetting
factor's effect on a parameter step, and the numerical guards (wind-up bound, positive
definite covariance, symmetric)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from armbench.control.rls import RLS, rls_update
from armbench.util.errors import ValidationError

# a joint with a DC motor, first order in its velocity (thesis Eq. 3.14):
# J qdd = -B qd + K u + d,  per sample (ZOH): qd(k+1) = a qd(k) + b0 u(k) + h
J, B, K, D = 0.8, 2.4, 1.7, -0.9
T = 2.5e-3


def zoh_parameters() -> np.ndarray:
    """[a, b0, h] of the exact discretization (closed form)."""
    beta = B / J
    a = math.exp(-beta * T)
    b0 = K / J * (1 - a) / beta
    h = D / J * (1 - a) / beta
    return np.array([a, b0, h])


def simulate_joint(u: np.ndarray) -> np.ndarray:
    """qd at the samples, integrated sample by sample with u held (DOP853, tight)."""
    qd = np.zeros(u.size + 1)
    for k, uk in enumerate(u):
        sol = solve_ivp(
            lambda t, x, uk=uk: [(-B * x[0] + K * uk + D) / J],
            (0.0, T),
            [qd[k]],
            method="DOP853",
            rtol=1e-13,
            atol=1e-15,
        )
        qd[k + 1] = sol.y[0, -1]
    return qd


def test_identifies_a_simulated_linear_joint_exactly():
    rng = np.random.default_rng(0)
    u = rng.choice([-5.0, 5.0], size=1000) * rng.uniform(0.5, 1.0, size=1000)  # persistent
    qd = simulate_joint(u)
    est = RLS(3, lam=0.98, F0=1e4)  # the thesis' settings
    for k in range(u.size):
        est.update([qd[k], u[k], 1.0], qd[k + 1])
    true = zoh_parameters()
    np.testing.assert_allclose(est.theta, true, rtol=1e-6)
    # and the identified model predicts the next velocity to round-off
    assert abs(est.predict([qd[-2], u[-1], 1.0]) - qd[-1]) < 1e-9


def batch(Phi: np.ndarray, y: np.ndarray, lam: float, F0: np.ndarray, theta0: np.ndarray):
    """The minimizer of sum lam^(N-i) (y_i - theta^T phi_i)^2 + lam^N (theta - theta0)^T
    F0^-1 (theta - theta0) and the inverse of its Hessian (the covariance)."""
    N = y.size
    w = lam ** np.arange(N - 1, -1, -1)
    P0 = np.linalg.inv(F0)
    A = (Phi * w[:, None]).T @ Phi + lam**N * P0
    b = (Phi * w[:, None]).T @ y + lam**N * P0 @ theta0
    return np.linalg.solve(A, b), np.linalg.inv(A)


@pytest.mark.parametrize("lam", [1.0, 0.98, 0.9])
def test_matches_batch_weighted_least_squares(lam):
    rng = np.random.default_rng(1)
    p, N = 5, 60
    Phi = rng.normal(size=(N, p))
    y = Phi @ rng.normal(size=p) + 0.3 * rng.normal(size=N)  # noisy: no exact fit
    F0 = np.diag(rng.uniform(1.0, 50.0, p))
    theta0 = rng.normal(size=p)
    est = RLS(p, lam=lam, F0=F0, theta0=theta0, trace_max=math.inf)
    for k in range(N):
        est.update(Phi[k], y[k])
    th, F = batch(Phi, y, lam, F0, theta0)
    np.testing.assert_allclose(est.theta, th, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(est.F, F, rtol=1e-7, atol=1e-12)


def test_a_priori_error_is_returned():
    est = RLS(2, F0=10.0, theta0=[1.0, 2.0])
    assert est.update([3.0, -1.0], 4.0) == pytest.approx(4.0 - (3.0 - 2.0))


def test_forgetting_tracks_a_parameter_step():
    """b steps from 1 to 2 at k = 300. With forgetting lam the old regime's share of the
    weight after m new samples is lam^m (0.98: 4.8 % after 150, 0.23 % after 300); without
    forgetting it is the share of the old samples, 1/2 after 300."""
    rng = np.random.default_rng(2)
    ks, m = 300, 300
    x = rng.normal(size=ks + m)
    b = np.where(np.arange(ks + m) < ks, 1.0, 2.0)
    y = b * x + 1e-3 * rng.normal(size=ks + m)

    def after(lam: float, k_end: int) -> float:
        est = RLS(1, lam=lam, F0=1e4)
        for k in range(k_end):
            est.update([x[k]], y[k])
        return 2.0 - float(est.theta[0])

    assert after(0.98, ks) == pytest.approx(1.0, abs=2e-3)
    assert after(0.98, ks + 150) == pytest.approx(0.98**150, rel=0.5)
    assert abs(after(0.98, ks + m)) < 0.01
    assert after(1.0, ks + m) == pytest.approx(0.5, abs=0.1)


def test_wind_up_guard_bounds_the_covariance_under_poor_excitation():
    """phi stops exciting two of three directions: with lam = 0.98 their covariance grows
    as lam^-k (x 1e17 over 2000 samples) unless trace(F) is bounded."""
    rng = np.random.default_rng(3)
    guarded = RLS(3, lam=0.98, F0=100.0)
    free = RLS(3, lam=0.98, F0=100.0, trace_max=math.inf)
    for est in (guarded, free):
        for _ in range(200):  # persistent excitation first
            phi = rng.normal(size=3)
            est.update(phi, phi @ [1.0, -2.0, 0.5])
        for _ in range(2000):  # then only the first direction moves
            est.update([1.0, 0.0, 0.0], 1.0)
    assert np.trace(free.F) > 1e15
    assert np.trace(guarded.F) <= 300.0 * (1 + 1e-12)
    for est in (guarded, free):
        np.testing.assert_array_equal(est.F, est.F.T)
    assert np.all(np.linalg.eigvalsh(guarded.F) > 0)
    # the guarded estimator still identifies once the excitation returns
    for _ in range(200):
        phi = rng.normal(size=3)
        guarded.update(phi, phi @ [1.0, -2.0, 0.5])
    np.testing.assert_allclose(guarded.theta, [1.0, -2.0, 0.5], atol=1e-8)


def test_a_covariance_that_lost_positive_definiteness_is_reset():
    theta = np.array([1.0, 1.0])
    F = np.array([[1.0, 0.0], [0.0, -5.0]])  # as if round-off had broken it
    e = rls_update(theta, F, np.array([0.0, 1.0]), 3.0, 0.98, math.inf, 7.0, np.zeros(2))
    assert e == pytest.approx(2.0)
    np.testing.assert_array_equal(F, 7.0 * np.eye(2))
    np.testing.assert_array_equal(theta, [1.0, 1.0])  # kept
    assert np.all(np.isfinite(theta))


@pytest.mark.parametrize(
    "kw, field",
    [
        (dict(lam=0.0), "lam"),
        (dict(lam=1.5), "lam"),
        (dict(F0=-1.0), "F0"),
        (dict(F0=np.array([[1.0, 2.0], [2.0, 1.0]])), "F0"),
        (dict(theta0=[1.0]), "theta0"),
        (dict(trace_max=0.0), "trace_max"),
    ],
)
def test_bad_settings_name_the_field(kw, field):
    with pytest.raises(ValidationError) as e:
        RLS(2, **kw)
    assert e.value.field == field


def test_bad_regressor_names_phi():
    with pytest.raises(ValidationError) as e:
        RLS(2).update([1.0, 2.0, 3.0], 0.0)
    assert e.value.field == "phi"
