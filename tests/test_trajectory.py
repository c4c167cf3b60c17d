"""Tests of armbench.motion.trajectory against closed forms, linear solves and finite
differences."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.interpolate import CubicSpline

from armbench.motion.trajectory import (
    LSPB,
    Analytic,
    CartesianCircle,
    CartesianLine,
    CartesianViaPoints,
    Constant,
    Cubic,
    Quintic,
    Sampled,
    Sinusoid,
    Step,
    Trajectory,
    ViaPoints,
    to_joint_trajectory,
)
from armbench.studies.planar2link_path import thesis_reference
from armbench.util.errors import UnreachableError, ValidationError

# ---------------------------------------------------------------- test arm: planar 2-link

L1 = L2 = 1.0


def fk(q: np.ndarray) -> np.ndarray:
    """Forward kinematics of the planar 2-link arm (l1 = l2 = 1), point in the z = 0 plane."""
    q = np.atleast_2d(q)
    x = L1 * np.cos(q[:, 0]) + L2 * np.cos(q[:, 0] + q[:, 1])
    y = L1 * np.sin(q[:, 0]) + L2 * np.sin(q[:, 0] + q[:, 1])
    return np.stack([x, y, np.zeros_like(x)], axis=1)


def jac(q: np.ndarray) -> np.ndarray:
    s1, c1 = math.sin(q[0]), math.cos(q[0])
    s12, c12 = math.sin(q[0] + q[1]), math.cos(q[0] + q[1])
    return np.array([[-s1 - s12, -s12], [c1 + c12, c12], [0.0, 0.0]])


def ik(p: np.ndarray, q_guess: np.ndarray | None) -> np.ndarray:
    """Closed-form IK; elbow sign follows q_guess (elbow-down, q2 >= 0, by default)."""
    x, y = p[0], p[1]
    c2 = (x * x + y * y - L1**2 - L2**2) / (2 * L1 * L2)
    if abs(c2) > 1 + 1e-12 or abs(p[2]) > 1e-9:
        raise UnreachableError(f"|p| = {math.hypot(x, y):.4g} m outside the annulus [0, 2] m")
    sign = 1.0 if q_guess is None or q_guess[1] >= 0 else -1.0
    q2 = sign * math.acos(min(1.0, max(-1.0, c2)))
    q1 = math.atan2(y, x) - math.atan2(L2 * math.sin(q2), L1 + L2 * math.cos(q2))
    return np.array([q1, q2])


# ---------------------------------------------------------------- helpers


def fd_check(
    traj: Trajectory, t: np.ndarray, h: float = 1e-6, tol: float = 1e-6, accel: bool = True
) -> None:
    """qd and qdd agree with central differences of q and qd."""
    q, qd, qdd = traj.evaluate(t)
    qp, qdp, _ = traj.evaluate(t + h)
    qm, qdm, _ = traj.evaluate(t - h)
    np.testing.assert_allclose(qd, (qp - qm) / (2 * h), atol=tol, rtol=0)
    if accel:
        np.testing.assert_allclose(qdd, (qdp - qdm) / (2 * h), atol=tol, rtol=0)


def poly_solve(T: float, rows: list[tuple[int, float, float]], deg: int) -> np.ndarray:
    """Polynomial coefficients from constraints (derivative order, time, value): an
    independent linear solve to compare the closed-form coefficients with."""
    A = np.zeros((deg + 1, deg + 1))
    b = np.zeros(deg + 1)
    for i, (order, t, val) in enumerate(rows):
        for k in range(order, deg + 1):
            A[i, k] = math.perm(k, order) * t ** (k - order)
        b[i] = val
    return np.linalg.solve(A, b)


# ---------------------------------------------------------------- cubic / quintic


def test_cubic_boundary_conditions_and_coefficients():
    q0, qf, v0, vf, T = np.array([0.3, -1.0]), np.array([1.2, 2.0]), [0.5, -0.2], [-1.0, 0.7], 2.5
    tr = Cubic(q0, qf, T, qd0=v0, qdf=vf)
    assert tr.n == 2 and tr.duration == T
    q, qd, _ = tr.evaluate(np.array([0.0, T]))
    np.testing.assert_allclose(q, [q0, qf], atol=1e-12, rtol=0)
    np.testing.assert_allclose(qd, [v0, vf], atol=1e-12, rtol=0)
    t = np.linspace(0, T, 7)
    for j in range(2):
        a = poly_solve(T, [(0, 0, q0[j]), (0, T, qf[j]), (1, 0, v0[j]), (1, T, vf[j])], 3)
        np.testing.assert_allclose(tr.evaluate(t)[0][:, j], np.polyval(a[::-1], t), atol=1e-12)


def test_quintic_boundary_conditions_and_coefficients():
    args = dict(qd0=[0.4, 0.0], qdf=[-0.3, 1.0], qdd0=[2.0, -1.0], qddf=[0.5, 0.0])
    q0, qf, T = np.array([1.0, 0.0]), np.array([-0.5, 3.0]), 1.7
    tr = Quintic(q0, qf, T, **args)
    q, qd, qdd = tr.evaluate(np.array([0.0, T]))
    np.testing.assert_allclose(q, [q0, qf], atol=1e-12, rtol=0)
    np.testing.assert_allclose(qd, [args["qd0"], args["qdf"]], atol=1e-12, rtol=0)
    np.testing.assert_allclose(qdd, [args["qdd0"], args["qddf"]], atol=1e-12, rtol=0)
    t = np.linspace(0, T, 9)
    for j in range(2):
        rows = [(0, 0, q0[j]), (0, T, qf[j]), (1, 0, args["qd0"][j]), (1, T, args["qdf"][j])]
        rows += [(2, 0, args["qdd0"][j]), (2, T, args["qddf"][j])]
        a = poly_solve(T, rows, 5)
        np.testing.assert_allclose(tr.evaluate(t)[0][:, j], np.polyval(a[::-1], t), atol=1e-12)


def test_rest_to_rest_quintic_midpoint_and_peak_speed():
    # s = 10 tau^3 - 15 tau^4 + 6 tau^5: s(1/2) = 1/2, s'(1/2) = 15/8 per unit time
    q, qd, qdd = Quintic(0.0, 2.0, 4.0).evaluate(2.0)
    assert q[0] == pytest.approx(1.0, abs=1e-14)
    assert qd[0] == pytest.approx(2.0 * 15 / 8 / 4.0, abs=1e-14)
    assert qdd[0] == pytest.approx(0.0, abs=1e-14)


# ---------------------------------------------------------------- LSPB


def test_lspb_trapezoid_limits_and_time():
    tr = LSPB([0.0], [2.0], qd_max=1.0, qdd_max=2.0)
    # D = 2 > V^2/A = 0.5: T = D/V + V/A = 2.5, tb = V/A = 0.5
    assert tr.duration == pytest.approx(2.5, abs=1e-12)
    assert tr.blend_time[0] == pytest.approx(0.5, abs=1e-12)
    t = np.linspace(0, 2.5, 2001)
    q, qd, qdd = tr.evaluate(t)
    assert np.max(np.abs(qd)) == pytest.approx(1.0, abs=1e-12)  # reaches cruise speed
    assert np.max(np.abs(qdd)) <= 2.0 + 1e-12
    np.testing.assert_allclose(tr.evaluate(0.5)[0], [0.25], atol=1e-12)  # A tb^2 / 2
    np.testing.assert_allclose(tr.evaluate(2.5)[0], [2.0], atol=1e-12)
    assert np.all(np.diff(q[:, 0]) >= 0)
    after = tr.evaluate(3.0)
    np.testing.assert_allclose(after[0], [2.0], atol=1e-12)
    assert after[1][0] == 0 and after[2][0] == 0


def test_lspb_triangular_profile():
    # D = 0.5 < V^2/A = 4: never reaches V, T = 2 sqrt(D/A), peak speed sqrt(D A)
    tr = LSPB(1.0, 1.5, qd_max=2.0, qdd_max=1.0)
    T = 2 * math.sqrt(0.5)
    assert tr.duration == pytest.approx(T, abs=1e-12)
    assert tr.blend_time[0] == pytest.approx(T / 2, abs=1e-12)
    t = np.linspace(0, T, 4001)
    q, qd, qdd = tr.evaluate(t)
    assert np.max(qd) == pytest.approx(math.sqrt(0.5), abs=1e-3)
    assert np.max(qd) < 2.0 - 0.5
    # +A then -A, with no cruise phase (0 only at the apex sample t = T/2 itself)
    np.testing.assert_array_equal(qdd[t < T / 2 - 1e-12, 0], 1.0)
    np.testing.assert_array_equal(qdd[t > T / 2 + 1e-12, 0], -1.0)
    np.testing.assert_allclose(q[-1], [1.5], atol=1e-12)


def test_lspb_synchronizes_joints_and_respects_limits():
    q0, qf = np.array([0.0, 1.0, -0.5, 0.3]), np.array([2.0, 0.8, 1.5, 0.3])
    V, A = np.array([1.0, 0.5, 1.5, 1.0]), np.array([2.0, 1.0, 1.0, 1.0])
    tr = LSPB(q0, qf, qd_max=V, qdd_max=A)
    D = np.abs(qf - q0)
    t_min = np.where(D > V**2 / A, D / V + V / A, 2 * np.sqrt(D / A))
    assert tr.duration == pytest.approx(t_min.max(), abs=1e-12)
    t = np.linspace(0, tr.duration, 3001)
    q, qd, qdd = tr.evaluate(t)
    assert np.all(np.abs(qd) <= V * (1 + 1e-12))
    assert np.all(np.abs(qdd) <= A * (1 + 1e-12))
    np.testing.assert_allclose(q[-1], qf, atol=1e-12)
    np.testing.assert_allclose(q[0], q0, atol=1e-12)
    # every moving joint is still moving just before the end: they finish together
    moving = D > 0
    assert np.all(np.abs(q[-10, moving] - qf[moving]) > 1e-9)
    np.testing.assert_array_equal(q[:, 3], 0.3)  # joint 3 does not move
    fd_check(tr, np.array([0.2, 0.7, 1.3, 2.1]), tol=1e-5)


def test_lspb_tiny_move_next_to_a_long_one():
    # a joint moving 1e-12 rad synchronized to a 2.5 s motion: no cancellation in tb
    D, A, T = 1e-12, 2.0, 2.5
    tr = LSPB([0.0, 0.0], [2.0, D], qd_max=1.0, qdd_max=A)
    tb = (D / A) / (T / 2 + math.sqrt(T**2 / 4 - D / A))
    assert tr.blend_time[1] == pytest.approx(tb, rel=1e-12)
    # the areas under the velocity trapezoid add up to D
    assert tr.cruise_velocity[1] * (T - tr.blend_time[1]) == pytest.approx(D, rel=1e-12)
    q = tr.evaluate(np.linspace(0, T, 501))[0]
    assert np.all(np.diff(q[:, 1]) >= 0) and q[:, 1].max() <= D
    np.testing.assert_allclose(tr.evaluate(T / 2)[0][1], D / 2, rtol=1e-12)


def test_lspb_given_T():
    tr = LSPB([0.0, 0.0], [1.0, -2.0], qd_max=2.0, qdd_max=4.0, T=3.0)
    assert tr.duration == 3.0
    q, qd, qdd = tr.evaluate(np.linspace(0, 3, 601))
    np.testing.assert_allclose(q[-1], [1.0, -2.0], atol=1e-12)
    assert np.all(np.abs(qd) <= 2.0) and np.all(np.abs(qdd) <= 4.0)
    # trapezoid area = cruise * (T - tb) = distance
    np.testing.assert_allclose(tr.cruise_velocity * (3.0 - tr.blend_time), [1.0, -2.0])


def test_lspb_T_too_short_names_T_and_minimum():
    with pytest.raises(ValidationError) as e:
        LSPB([0.0], [2.0], qd_max=1.0, qdd_max=2.0, T=2.0)
    assert e.value.field == "T"
    assert "2.5" in str(e.value) and "minimum" in str(e.value)


# ---------------------------------------------------------------- via points


@pytest.mark.parametrize("kind", ["cubic", "quintic"])
def test_via_points_pass_through_and_continuous_velocity(kind):
    P = np.array([[0.0, 1.0], [1.0, 1.5], [0.5, 2.5], [2.0, 2.0]])
    tk = np.array([0.0, 1.0, 2.5, 3.0])
    tr = ViaPoints(P, tk, kind=kind)
    q, qd, _ = tr.evaluate(tk)
    np.testing.assert_allclose(q, P, atol=1e-12, rtol=0)
    np.testing.assert_allclose(qd[[0, -1]], 0.0, atol=1e-12)
    eps = 1e-9
    for tkn in tk[1:-1]:
        _, qd_l, qdd_l = tr.evaluate(tkn - eps)
        _, qd_r, qdd_r = tr.evaluate(tkn + eps)
        np.testing.assert_allclose(qd_l, qd_r, atol=1e-6)
        np.testing.assert_allclose(qdd_l, qdd_r, atol=1e-6)
    fd_check(tr, np.array([0.3, 0.9, 1.7, 2.8]), tol=1e-5)


def test_via_points_cubic_matches_scipy_clamped_spline():
    P = np.array([[0.0], [1.0], [0.5], [2.0]])
    tk = np.array([0.0, 1.0, 2.5, 3.0])
    ref = CubicSpline(tk, P[:, 0], bc_type="clamped")
    t = np.linspace(0, 3, 13)
    np.testing.assert_allclose(ViaPoints(P, tk).evaluate(t)[0][:, 0], ref(t), atol=1e-14)


def test_via_points_quintic_knot_velocity_heuristic():
    # joint 0 reverses at knot 1 (zero velocity); joint 1 keeps going (mean of slopes)
    P = np.array([[0.0, 0.0], [1.0, 1.0], [0.5, 3.0]])
    tk = np.array([0.0, 1.0, 2.0])
    tr = ViaPoints(P, tk, kind="quintic")
    _, qd, qdd = tr.evaluate(1.0)
    np.testing.assert_allclose(qd, [0.0, (1.0 + 2.0) / 2], atol=1e-12)
    np.testing.assert_allclose(qdd, [0.0, 0.0], atol=1e-12)
    q = tr.evaluate(np.linspace(0, 2, 401))[0]
    assert q[:, 0].max() <= 1.0 + 1e-12  # no overshoot past the reversal point


def test_via_points_hold_before_first_time():
    tr = ViaPoints([[1.0], [2.0]], [0.5, 1.5])
    q, qd, qdd = tr.evaluate(np.array([0.0, 0.25]))
    np.testing.assert_array_equal(q, [[1.0], [1.0]])
    np.testing.assert_array_equal(qd, 0.0)
    np.testing.assert_array_equal(qdd, 0.0)


# ---------------------------------------------------------------- analytic, step, constant


def test_thesis_reference_is_sin_and_cos():
    tr = thesis_reference()
    assert tr.n == 2 and tr.duration == math.inf
    t = np.linspace(0, 100, 2001)
    q, qd, qdd = tr.evaluate(t)
    np.testing.assert_array_equal(q[:, 0], np.sin(t))
    np.testing.assert_array_equal(q[:, 1], np.cos(t))
    np.testing.assert_array_equal(qd[:, 0], np.cos(t))
    np.testing.assert_array_equal(qd[:, 1], -np.sin(t))
    np.testing.assert_array_equal(qdd, -q)


def test_sinusoid_general_and_broadcast():
    tr = Sinusoid(amplitude=[0.5, 2.0], omega=3.0, phase=[0.2, -1.0], offset=[1.0, 0.0])
    t = np.linspace(0, 5, 101)
    q = tr.evaluate(t)[0]
    np.testing.assert_allclose(q[:, 0], 1.0 + 0.5 * np.sin(3 * t + 0.2), atol=1e-14)
    np.testing.assert_allclose(q[:, 1], 2.0 * np.sin(3 * t - 1.0), atol=1e-14)
    fd_check(tr, np.array([0.1, 1.0, 4.0]), tol=1e-5)


def test_analytic_and_constant_and_step():
    tr = Analytic(
        lambda t: np.stack([t**2, np.exp(t)], 1),
        lambda t: np.stack([2 * t, np.exp(t)], 1),
        lambda t: np.stack([2 + 0 * t, np.exp(t)], 1),
        n=2,
        duration=2.0,
    )
    fd_check(tr, np.array([0.5, 1.5]), tol=1e-5)
    np.testing.assert_allclose(tr.evaluate(3.0)[0], [4.0, math.exp(2.0)])

    c = Constant([0.1, 0.2, 0.3])
    q, qd, qdd = c.evaluate(np.array([-1.0, 0.0, 7.0]))
    np.testing.assert_array_equal(q, np.tile([0.1, 0.2, 0.3], (3, 1)))
    assert not qd.any() and not qdd.any()

    s = Step([0.0, 1.0], [1.0, -1.0], t_step=0.5)
    q, qd, qdd = s.evaluate(np.array([-1.0, 0.0, 0.49, 0.5, 2.0]))
    np.testing.assert_array_equal(q[:, 0], [0, 0, 0, 1, 1])
    np.testing.assert_array_equal(q[:, 1], [1, 1, 1, -1, -1])
    assert not qd.any() and not qdd.any()
    np.testing.assert_array_equal(Step(0.0, 1.0).evaluate(np.array([-0.1, 0.0]))[0], [[0], [1]])


# ---------------------------------------------------------------- common behaviour


def _all_trajectories() -> list[Trajectory]:
    return [
        Cubic([0, 1], [1, 0], 2.0, qd0=[0.3, 0.0]),
        Quintic([0, 1], [1, 0], 2.0),
        LSPB([0, 1], [1, 0], qd_max=1.0, qdd_max=1.0),
        ViaPoints([[0, 0], [1, 2], [0, 3]], [0, 1, 2]),
        ViaPoints([[0, 0], [1, 2], [0, 3]], [0, 1, 2], kind="quintic"),
        thesis_reference(),
        Step([0, 0], [1, 1], 0.5),
        Constant([1.0, 2.0]),
        Sampled(np.linspace(0, 1, 11), np.c_[np.linspace(0, 1, 11) ** 2, np.ones(11)]),
        CartesianLine([0, 0, 0], [1, 2, 3], 2.0),
        CartesianCircle([0, 0, 1], 0.3, [1, 1, 1], 2.0),
        CartesianViaPoints([[0, 0, 0], [1, 0, 0], [1, 1, 0]], [0, 1, 2]),
    ]


@pytest.mark.parametrize("tr", _all_trajectories(), ids=lambda tr: type(tr).__name__)
def test_scalar_and_array_evaluation_agree(tr):
    t = np.array([-0.5, 0.0, 0.3, 0.77, 1.0, 1.9, 2.0, 5.0])
    Q = tr.evaluate(t)
    for k, tk in enumerate(t):
        for arr, A in zip(tr.evaluate(float(tk)), Q, strict=True):
            assert arr.shape == (tr.n,) and A.shape == (t.size, tr.n)
            np.testing.assert_array_equal(arr, A[k])


@pytest.mark.parametrize("tr", _all_trajectories(), ids=lambda tr: type(tr).__name__)
def test_holds_initial_and_final_values(tr):
    q0 = tr.evaluate(tr.t_start)[0]
    q, qd, qdd = tr.evaluate(np.array([-3.0, -1e-3]))
    np.testing.assert_array_equal(q, [q0, q0])
    assert not qd.any() and not qdd.any()
    if math.isfinite(tr.duration):
        qf = tr.evaluate(tr.duration)[0]
        q, qd, qdd = tr.evaluate(np.array([tr.duration + 1e-3, tr.duration + 100]))
        np.testing.assert_array_equal(q, [qf, qf])
        assert not qd.any() and not qdd.any()


def test_immutable():
    tr = Quintic([0.0], [1.0], 1.0)
    with pytest.raises(AttributeError):
        tr.duration = 2.0
    with pytest.raises(ValueError):
        tr.q0[0] = 5.0
    q0 = np.array([0.0, 1.0])
    tr = Cubic(q0, [1.0, 1.0], 1.0)
    q0[0] = 9.0  # the caller's array is copied
    assert tr.evaluate(0.0)[0][0] == 0.0


# ---------------------------------------------------------------- Cartesian


@pytest.mark.parametrize("profile", ["quintic", "cubic", "lspb"])
def test_cartesian_line_straight_and_length(profile):
    p0, p1 = np.array([0.2, -0.1, 0.4]), np.array([0.9, 0.5, -0.3])
    tr = CartesianLine(p0, p1, 1.5, profile=profile)
    t = np.linspace(0, 1.5, 3001)
    p, pd, pdd = tr.evaluate(t)
    d = p1 - p0
    np.testing.assert_allclose(np.cross(p - p0, d), 0.0, atol=1e-12)
    np.testing.assert_allclose(np.cross(pd, d), 0.0, atol=1e-12)
    np.testing.assert_allclose(p[[0, -1]], [p0, p1], atol=1e-12)
    arc = np.sum(np.linalg.norm(np.diff(p, axis=0), axis=1))
    assert arc == pytest.approx(np.linalg.norm(d), abs=1e-12)
    assert tr.length == pytest.approx(np.linalg.norm(d), abs=1e-15)
    np.testing.assert_allclose(pd[[0, -1]], 0.0, atol=1e-12)
    # the LSPB scaling jumps in acceleration at its blends (t = 0.5, 1.0 s): check qd only
    t_fd = np.array([0.1, 0.5, 0.6, 1.0, 1.4])
    fd_check(tr, t_fd, tol=1e-5, accel=profile != "lspb")
    if profile == "lspb":  # cruise speed 1.5 |d| / T
        speed = np.linalg.norm(tr.evaluate(0.75)[1])
        assert speed == pytest.approx(1.5 * np.linalg.norm(d) / 1.5, rel=1e-12)


def test_cartesian_circle_radius_plane_and_speed():
    c, r, nrm = np.array([0.3, -0.2, 0.5]), 0.25, np.array([1.0, -2.0, 0.5])
    tr = CartesianCircle(c, r, nrm, 3.0, start_angle=0.4, turns=1.5)
    t = np.linspace(0, 3.0, 1501)
    p, pd, pdd = tr.evaluate(t)
    np.testing.assert_allclose(np.linalg.norm(p - c, axis=1), r, atol=1e-12, rtol=0)
    nh = nrm / np.linalg.norm(nrm)
    np.testing.assert_allclose((p - c) @ nh, 0.0, atol=1e-12)
    np.testing.assert_allclose(np.einsum("ij,ij->i", pd, p - c), 0.0, atol=1e-12)  # tangent
    # 1.5 turns: end point is diametrically opposite the start
    np.testing.assert_allclose(p[-1] - c, -(p[0] - c), atol=1e-12)
    arc = np.sum(np.linalg.norm(np.diff(p, axis=0), axis=1))
    assert arc == pytest.approx(2 * math.pi * r * 1.5, rel=1e-5)
    fd_check(tr, np.array([0.2, 1.5, 2.9]), tol=1e-5)


def test_cartesian_circle_xy_convention():
    tr = CartesianCircle([0, 0, 0], 1.0, [0, 0, 1], 1.0, turns=0.25)
    p0, p1 = tr.evaluate(0.0)[0], tr.evaluate(1.0)[0]
    np.testing.assert_allclose(p0, [1, 0, 0], atol=1e-15)
    np.testing.assert_allclose(p1, [0, 1, 0], atol=1e-15)  # counter-clockwise about +z


# ---------------------------------------------------------------- IK mapping


def test_to_joint_trajectory_line_reproduces_path():
    line = CartesianLine([1.5, 0.2, 0.0], [0.3, 1.2, 0.0], 2.0)
    jt = to_joint_trajectory(line, ik, dt=0.01)
    assert isinstance(jt, Sampled) and jt.n == 2 and jt.duration == 2.0
    ts = jt.t
    assert ts.size == 201
    np.testing.assert_allclose(fk(jt.evaluate(ts)[0]), line.evaluate(ts)[0], atol=1e-6)
    # between samples the spline is still close, and J qd matches the Cartesian velocity
    tm = (ts[:-1] + ts[1:]) / 2
    q, qd, _ = jt.evaluate(tm)
    np.testing.assert_allclose(fk(q), line.evaluate(tm)[0], atol=1e-7)  # measured 1.2e-9
    pd = np.einsum("kij,kj->ki", np.array([jac(qk) for qk in q]), qd)
    np.testing.assert_allclose(pd, line.evaluate(tm)[1], atol=1e-6)  # measured 7e-9
    np.testing.assert_allclose(jt.evaluate(np.array([0.0, 2.0]))[1], 0.0, atol=1e-12)


def test_to_joint_trajectory_circle_with_jacobian():
    circ = CartesianCircle([1.0, 0.3, 0.0], 0.4, [0, 0, 1], 2.0)
    jt = to_joint_trajectory(circ, ik, dt=0.02, q0=[0.0, 1.0], jacobian=jac)
    ts = jt.t
    q, qd, _ = jt.evaluate(ts)
    p, pd, _ = circ.evaluate(ts)
    np.testing.assert_allclose(fk(q), p, atol=1e-6)
    np.testing.assert_allclose(
        np.einsum("kij,kj->ki", np.array([jac(x) for x in q]), qd), pd, atol=1e-9
    )


def test_to_joint_trajectory_unreachable_names_first_time():
    line = CartesianLine([1.5, 0.0, 0.0], [2.5, 0.0, 0.0], 1.0)  # |p| = 2 at t = 0.5 s
    with pytest.raises(UnreachableError) as e:
        to_joint_trajectory(line, ik, dt=0.01)
    msg = str(e.value)
    assert "t = 0.51 s" in msg and "workspace" in msg
    assert e.value.t == pytest.approx(0.51)
    assert np.linalg.norm(e.value.point) > 2.0
    assert np.linalg.norm(line.evaluate(0.50)[0]) <= 2.0  # 0.50 s was still reachable


def test_to_joint_trajectory_detects_branch_flip():
    def flipping_ik(p, q_guess):
        q = ik(p, None)
        return q if p[0] > 1.0 else np.array([q[0] + 2 * q[1], -q[1]])  # elbow-up branch

    line = CartesianLine([1.5, 0.3, 0.0], [0.5, 0.3, 0.0], 1.0)
    with pytest.raises(ValidationError) as e:
        to_joint_trajectory(line, flipping_ik, dt=0.01)
    assert e.value.field == "ik" and "branch" in str(e.value)


# ---------------------------------------------------------------- validation


@pytest.mark.parametrize(
    ("make", "field"),
    [
        (lambda: Cubic([0, 0], [1, 1, 1], 1.0), "qf"),
        (lambda: Cubic([0, 0], [1, 1], 0.0), "T"),
        (lambda: Cubic([0, 0], [1, 1], -1.0), "T"),
        (lambda: Quintic([0, 0], [1, 1], math.nan), "T"),
        (lambda: Quintic([0, math.nan], [1, 1], 1.0), "q0"),
        (lambda: Quintic([0, 0], [1, 1], 1.0, qdd0=[1, 2, 3]), "qdd0"),
        (lambda: LSPB([0], [1], qd_max=-1.0, qdd_max=1.0), "qd_max"),
        (lambda: LSPB([0], [1], qd_max=1.0, qdd_max=0.0), "qdd_max"),
        (lambda: LSPB([0, 0], [1, 1], qd_max=[1, 2, 3], qdd_max=1.0), "qd_max"),
        (lambda: ViaPoints([[0], [1], [2]], [0, 1, 1]), "times"),
        (lambda: ViaPoints([[0], [1], [2]], [0, 2, 1]), "times"),
        (lambda: ViaPoints([[0], [1], [2]], [0, 1]), "times"),
        (lambda: ViaPoints([[0], [math.nan]], [0, 1]), "points"),
        (lambda: ViaPoints([[0], [1]], [0, 1], kind="linear"), "kind"),
        (lambda: Sinusoid(amplitude=[1, 1], omega=[1, 1, 1]), "amplitude"),
        (lambda: Sinusoid(amplitude=math.nan, omega=1), "amplitude"),
        (lambda: Step(0, 1, t_step=-1), "t_step"),
        (lambda: Sampled([0, 1, 2], [[0], [1]]), "t"),
        (lambda: CartesianLine([0, 0], [1, 1, 1], 1.0), "p0"),
        (lambda: CartesianLine([0, 0, 0], [1, 1, 1], 1.0, profile="bang"), "profile"),
        (lambda: CartesianCircle([0, 0, 0], 0.0, [0, 0, 1], 1.0), "radius"),
        (lambda: CartesianCircle([0, 0, 0], 1.0, [0, 0, 0], 1.0), "normal"),
        (lambda: CartesianViaPoints([[0, 0], [1, 1]], [0, 1]), "points"),
        (lambda: Quintic(0, 1, 1.0).evaluate([0.0, math.nan]), "t"),
        (lambda: Quintic(0, 1, 1.0).evaluate(np.zeros((2, 2))), "t"),
        (lambda: to_joint_trajectory(CartesianLine([1, 0, 0], [1, 1, 0], 1), ik, dt=0), "dt"),
        (lambda: to_joint_trajectory(thesis_reference(), ik), "cart"),
    ],
)
def test_validation_errors_name_the_field(make, field):
    with pytest.raises(ValidationError) as e:
        make()
    assert e.value.field == field
