"""MPC with gravity compensation (SCORBOT paper section 3.2) on a fake 2-joint arm.

The plant is independent of the controller's code: each joint is a link with gravity
c cos(q), viscous + Coulomb friction and a geared DC motor (Craig Eqs. 8.27-8.32, inductance
neglected), J_eff qdd = N Kt/R V - (N^2 Bm + N^2 Kt Ke/R) qd - F(qd) - g(q) + tau_d,
integrated with RK4 sub-steps while the voltage is held (ZOH).
"""

from __future__ import annotations

import math
import types

import numpy as np
import pytest
import scipy.linalg
import scipy.optimize
import scipy.signal

from armbench import control as controllers
from armbench.control.base import Measurement, Reference, SimContext
from armbench.control.mpc import MPCGravity, zoh_joint_model
from armbench.model.actuators import Actuator, DCMotor
from armbench.studies import scorbot_paper
from armbench.util.errors import ValidationError

# Pittman GM9413 values (SOURCES.md, outside data), 127.7:1 gearhead, +-19.1 V (Table 4)
PITTMAN = DCMotor(
    Kt=0.0395, Ke=0.0395, R=8.33, L=6.17e-3, Jm=2.8e-6, Bm=7.6e-7, V_max=19.1, I_max=3.0
)
TS = 1e-3


class FakeArm:
    """Two decoupled gravity-loaded joints with motors; the duck-typed robot interface."""

    def __init__(self, c=(5.4, 2.6), Jl=(0.05, 0.03), fv=0.025, fc=0.05, actuators=None):
        self.n = len(c)
        self.c = np.asarray(c, float)
        self.Jl = np.asarray(Jl, float)
        self.fv, self.fc = fv, fc
        self.actuators = actuators or tuple(Actuator(PITTMAN, 127.7) for _ in range(self.n))

    def gravity(self, q):
        return self.c * np.cos(q)

    def friction(self, qd):
        return self.fv * qd + self.fc * np.tanh(qd / 1e-2)

    def mass_matrix(self, q):
        return np.diag(self.Jl)


ARM = FakeArm()


def _ctx(ref_q, ref_qd=None, q0=None):
    K, n = ref_q.shape
    ref_qd = np.zeros_like(ref_q) if ref_qd is None else ref_qd
    q0 = ref_q[0] if q0 is None else np.asarray(q0, float)
    return SimContext(
        n=n,
        Ts=TS,
        q0=q0.copy(),
        qd0=np.zeros(n),
        t=np.arange(K) * TS,
        ref_q=ref_q,
        ref_qd=ref_qd,
        ref_qdd=np.zeros_like(ref_q),
    )


def simulate(ctrl, ref_q, ref_qd=None, q0=None, robot=ARM, dist=None, sub=4, hook=None):
    """Closed loop on the plant above; returns (Q, V, state)."""
    ctx = _ctx(ref_q, ref_qd, q0)
    st = ctrl.init_state(ctx)
    acts = robot.actuators
    J = robot.Jl + np.array([a.reflected_inertia for a in acts])
    B = np.array([a.reflected_damping + a.emf_damping for a in acts])
    b = np.array([a.torque_per_volt for a in acts])
    vmax = np.array([a.motor.V_max for a in acts])
    q, qd = ctx.q0.copy(), np.zeros(robot.n)
    K = ref_q.shape[0]
    Q, V = np.zeros((K, robot.n)), np.zeros((K, robot.n))
    h = TS / sub
    for k in range(K):
        Q[k] = q
        if hook is not None:
            hook(st, k, "before")
        r = Reference(ctx.ref_q[k], ctx.ref_qd[k], ctx.ref_qdd[k], k)
        V[k] = ctrl.step(st, k * TS, Measurement(q.copy(), qd.copy(), np.zeros(robot.n)), r)
        if hook is not None:
            hook(st, k, "after")
        tau = b * np.clip(V[k], -vmax, vmax) + (0.0 if dist is None else dist(k * TS))

        def f(q_, qd_, tau=tau):
            return qd_, (tau - B * qd_ - robot.friction(qd_) - robot.gravity(q_)) / J

        for _ in range(sub):
            k1 = f(q, qd)
            k2 = f(q + h / 2 * k1[0], qd + h / 2 * k1[1])
            k3 = f(q + h / 2 * k2[0], qd + h / 2 * k2[1])
            k4 = f(q + h * k3[0], qd + h * k3[1])
            q = q + h / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
            qd = qd + h / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
    return Q, V, st


def smooth_ref(T, amp=(0.4, 0.3), f=0.5, off=(0.2, -0.3)):
    """off + amp (1 - cos(w t)): starts at rest, so there is no start-up transient."""
    t = np.arange(int(round(T / TS))) * TS
    w = 2 * math.pi * f
    q = np.asarray(off) + np.outer(1.0 - np.cos(w * t), amp)
    qd = np.outer(w * np.sin(w * t), amp)
    return q, qd


def ctrl(**kw):
    kw.setdefault("N2", (14, 16))
    kw.setdefault("Nu", (3, 4))
    return MPCGravity(model=ARM, **kw)


# ---------------------------------------------------------------------------- model


def test_zoh_matches_scipy_cont2discrete():
    J, B, b = 0.1, 3.1, 0.6
    Ad, Bd = zoh_joint_model(J, B, b, TS)
    sysd = scipy.signal.cont2discrete(
        (np.array([[0, 1], [0, -B / J]]), np.array([[0], [b / J]]), np.eye(2), np.zeros((2, 1))),
        TS,
        method="zoh",
    )
    np.testing.assert_allclose(Ad, sysd[0], rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(Bd, sysd[1][:, 0], rtol=1e-12, atol=1e-15)


def test_joint_model_parameters_from_robot_and_actuators():
    c = ctrl()
    J, B, b = c.joint_models(np.zeros(2))
    a = ARM.actuators[0]
    N = 127.7
    np.testing.assert_allclose(J, ARM.Jl + N**2 * PITTMAN.Jm)
    emf = N**2 * PITTMAN.Kt * PITTMAN.Ke / PITTMAN.R
    np.testing.assert_allclose(B, 0.025 + N**2 * PITTMAN.Bm + emf, rtol=1e-9)
    np.testing.assert_allclose(b, N * PITTMAN.Kt / PITTMAN.R)
    assert a.emf_damping == pytest.approx(emf)


def test_prediction_matches_step_by_step_rollout():
    ref_q, _ = smooth_ref(0.05)
    c = ctrl(dist_gain=0.2)
    Q, V, st = simulate(c, ref_q, q0=ref_q[0] + [0.01, -0.02])
    rng = np.random.default_rng(1)
    dU = rng.normal(size=st.dU.size)
    pred = c.predict(st, dU)
    x, ub, _ = st.last
    for j in range(2):
        J, B, b = c.joint_models(ref_q[0])
        A_c = np.array([[0, 1], [0, -B[j] / J[j]]])
        sysd = scipy.signal.cont2discrete(
            (A_c, np.array([[0], [b[j] / J[j]]]), np.eye(2), np.zeros((2, 1))), TS
        )
        Ad, Bd = sysd[0], sysd[1][:, 0]
        xs = np.array([x[j], x[2 + j]])
        du = dU[st.vsl[j]]
        u = ub[j]
        out = []
        for i in range(int(c.N2[j])):
            if i < du.size:
                u += du[i]
            xs = Ad @ xs + Bd * u
            out.append(xs[0])
        np.testing.assert_allclose(pred[j], out, rtol=0, atol=1e-12)


# ---------------------------------------------------------------------------- QP


@pytest.mark.parametrize("dV_max", [None, 1e3])
def test_qp_equals_unconstrained_solution_when_constraints_inactive(dV_max):
    """With every bound far away the QP's plan is the closed form -H^-1 g; with dV_max the
    increment rows are in the QP too (inactive), so a wrong row bound would show."""
    ref_q, ref_qd = smooth_ref(0.3, amp=(0.02, 0.02))
    c = ctrl(V_max=1e3, dV_max=dV_max, eps_abs=1e-9, eps_rel=1e-9, max_iter=100000)
    # compare at every sample: unconstrained solution computed from the same measurement
    ctx = _ctx(ref_q, ref_qd, ref_q[0] + [0.01, 0.005])
    st = c.init_state(ctx)
    q, qd = ctx.q0.copy(), np.zeros(2)
    models = [zoh_joint_model(*p, TS) for p in zip(*c.joint_models(ctx.q0), strict=True)]
    worst = 0.0
    for k in range(200):
        y = Measurement(q.copy(), qd.copy(), np.zeros(2))
        r = Reference(ref_q[k], ref_qd[k], np.zeros(2), k)
        du_ls = c.unconstrained_solution(st, y, r)
        V = c.step(st, k * TS, y, r)
        scale = max(1.0, np.abs(du_ls).max())
        worst = max(worst, np.abs(st.dU - du_ls).max() / scale)
        # advance the linear model (the MPC's own), with gravity cancelled by the feed-forward
        u = V - st.V_ff
        for j in range(2):
            Ad, Bd = models[j]
            x = Ad @ np.array([q[j], qd[j]]) + Bd * u[j]
            q[j], qd[j] = x
    assert worst < 1e-6
    assert c.stats(st)["failures"] == 0
    assert st.work.lo.size == st.dU.size * (1 if dV_max is None else 2)  # rows in the QP
    # the closed form itself: least squares on the stacked prediction, built column by column
    base = np.concatenate(c.predict(st, np.zeros(st.dU.size)))
    cols = [np.concatenate(c.predict(st, e)) - base for e in np.eye(st.dU.size)]
    Theta = np.array(cols).T
    k = st.last[2]
    w = np.concatenate([ref_q[k + 1 : k + 1 + int(n2), j] for j, n2 in enumerate(c.N2)])
    sd = np.sqrt(np.repeat(c.delta, c.N2))
    sl = np.sqrt(np.repeat(c.lam, c.Nu))
    A = np.vstack([sd[:, None] * Theta, np.diag(sl)])
    rhs = np.concatenate([sd * (w - base), np.zeros(st.dU.size)])
    du_ref = np.linalg.lstsq(A, rhs, rcond=None)[0]
    np.testing.assert_allclose(st.dU, du_ref, rtol=1e-6, atol=1e-6 * np.abs(du_ref).max())


def test_voltage_never_leaves_bounds_on_large_step():
    ref_q = np.tile([1.2, -1.0], (600, 1))
    Q, V, st = simulate(ctrl(), ref_q, q0=[0.0, 0.0])
    vmax = PITTMAN.V_max
    assert np.abs(V).max() <= vmax
    saturated = np.isclose(np.abs(V), vmax, atol=1e-3).sum(axis=0)
    assert np.all(saturated > 50)  # the bound was really active
    s = ctrl().stats(st)
    assert s["failures"] == 0
    assert s["max_bound_violation_V"] < 1e-3  # before the final clip: solver tolerance only
    assert np.abs(Q[-1] - ref_q[-1]).max() < 1e-3  # and it still gets there


def test_increment_bounds_hold():
    ref_q = np.tile([0.6, -0.5], (300, 1))
    c = ctrl(gravity_scale=0.0, dist_gain=0.0, dV_max=0.5)
    Q, V, st = simulate(c, ref_q, q0=[0.0, 0.0])
    dV = np.abs(np.diff(np.vstack([np.zeros(2), V]), axis=0))
    assert dV.max() <= 0.5 + 1e-3
    assert np.isclose(dV, 0.5, atol=1e-3).sum() > 10


def test_applied_plan_not_costlier_than_shifted_previous_plan():
    ref_q = np.tile([0.8, -0.8], (250, 1))
    c = ctrl(gravity_scale=0.0, eps_abs=1e-8, eps_rel=1e-8, max_iter=20000, polishing=True)
    dist = lambda t: np.array([1.0, -1.0]) if t >= 0.1 else np.zeros(2)  # noqa: E731
    gaps, active, changes = [], [], []
    shifted = {}

    def hook(st, k, when):
        if when == "before":
            shifted["dU"] = c.shifted_plan(st)
        elif k > 0:
            j_opt = c.plan_cost(st, st.dU)
            j_sh = c.plan_cost(st, shifted["dU"])
            gaps.append((j_opt - j_sh) / max(1.0, j_sh))
            changes.append(np.abs(st.dU - shifted["dU"]).max())
            active.append(np.isclose(np.abs(st.u_prev), PITTMAN.V_max, atol=1e-4).any())

    Q, V, st = simulate(c, ref_q, q0=[0.0, 0.0], hook=hook, dist=dist)
    assert max(gaps) < 1e-6
    assert max(changes) > 1.0  # re-planning really changed the plan (V)
    assert sum(active) > 30
    assert c.stats(st)["failures"] == 0


def test_solver_failure_is_counted_and_shifted_plan_applied():
    ref_q = np.tile([0.3, -0.2], (10, 1))
    c = ctrl(gravity_scale=0.0, max_iter=1)
    st = c.init_state(_ctx(ref_q, q0=[0.0, 0.0]))
    plan = np.array([1.0, 0.5, 0.25, -1.0, -0.5, -0.25, -0.125])  # Nu = 3 and 4
    st.dU = plan.copy()
    y = Measurement(np.zeros(2), np.zeros(2), np.zeros(2))
    V1 = c.step(st, 0.0, y, Reference(ref_q[0], np.zeros(2), np.zeros(2), 0))
    np.testing.assert_allclose(V1, [0.5, -0.5])  # the second move of each joint's plan
    np.testing.assert_allclose(st.dU, [0.5, 0.25, 0.0, -0.5, -0.25, -0.125, 0.0])
    V2 = c.step(st, TS, y, Reference(ref_q[1], np.zeros(2), np.zeros(2), 1))
    np.testing.assert_allclose(V2, [0.75, -0.75])
    s = c.stats(st)
    assert s["solves"] == 2 and s["failures"] == 2 and s["fallback_steps"] == 2
    assert s["statuses"] == {"maximum iterations reached": 2}
    assert s["iterations"]["max"] == 1


def test_per_joint_failure_only_affects_that_joint():
    ref_q = np.tile([0.3, -0.2], (10, 1))
    c = ctrl(gravity_scale=0.0, max_iter=1, layout="per_joint")
    st = c.init_state(_ctx(ref_q, q0=[0.0, 0.0]))
    y = Measurement(np.zeros(2), np.zeros(2), np.zeros(2))
    c.step(st, 0.0, y, Reference(ref_q[0], np.zeros(2), np.zeros(2), 0))
    assert c.stats(st)["solves"] == 2 and c.stats(st)["failures"] == 2


# ---------------------------------------------------------------------------- closed loop


def test_tracks_smooth_reference_and_rejects_torque_step():
    ref_q, ref_qd = smooth_ref(1.0)
    k_d = 500
    dist = lambda t: np.array([0.0, 2.0]) if t >= k_d * TS else np.zeros(2)  # noqa: E731
    c = ctrl()
    Q, V, st = simulate(c, ref_q, ref_qd, dist=dist)
    e = np.abs(Q - ref_q)[:-40]  # the last samples see the preview stop at the run's end
    assert e[:k_d].max() < 5e-5  # tracking before the disturbance
    assert 5e-4 < e[k_d:, 1].max() < 3e-3  # the step is felt...
    assert e[k_d + 150 :].max() < 5e-5  # ...and rejected without offset within 0.15 s
    b = ARM.actuators[1].torque_per_volt
    assert c.stats(st)["disturbance_V"][1] == pytest.approx(2.0 / b, rel=0.01)
    # without the disturbance estimate the same step leaves an offset
    Q0, _, _ = simulate(ctrl(dist_gain=0.0), ref_q, ref_qd, dist=dist)
    assert np.abs(Q0 - ref_q)[k_d + 150 : -40, 1].min() > 1e-3


def test_gravity_compensation_reduces_steady_state_error():
    ref_q = np.tile([0.3, -0.2], (400, 1))
    q0 = [0.25, -0.15]
    errs = {}
    for gs in (1.0, 0.0):
        Q, V, st = simulate(ctrl(gravity_scale=gs, dist_gain=0.0), ref_q, q0=q0)
        errs[gs] = np.abs(Q[-50:] - ref_q[-50:]).max(axis=0)
    assert np.all(errs[1.0] < 1e-5)
    assert np.all(errs[0.0] > 1e-3)
    # the estimate alone also removes the offset, more slowly
    Q, V, st = simulate(ctrl(gravity_scale=0.0, dist_gain=0.05), ref_q, q0=q0)
    assert np.abs(Q[-50:] - ref_q[-50:]).max() < 1e-4


def test_gravity_compensation_helps_tracking_with_estimate_on():
    ref_q, ref_qd = smooth_ref(0.8)
    e = {}
    for gs in (1.0, 0.0):
        Q, _, _ = simulate(ctrl(gravity_scale=gs), ref_q, ref_qd)
        e[gs] = np.abs(Q - ref_q)[100:-40].max()
    assert e[1.0] < 0.5 * e[0.0]


def test_layouts_agree():
    ref_q, ref_qd = smooth_ref(0.15)
    tight = dict(eps_abs=1e-9, eps_rel=1e-9, max_iter=100000)
    q0 = ref_q[0] + [0.05, -0.05]
    _, Vs, sts = simulate(ctrl(**tight), ref_q, ref_qd, q0=q0)
    _, Vj, stj = simulate(ctrl(layout="per_joint", **tight), ref_q, ref_qd, q0=q0)
    assert len(sts.qps) == 1 and len(stj.qps) == 2
    np.testing.assert_allclose(Vj, Vs, atol=1e-5)


def _qp_of_eq10(c, st, u_prev):
    """The QP of Eq. (10) and (9) at the last step's sample, written from the predictions
    alone (``predict``, checked against a rollout above): Y = base + Theta dU, the cost
    sum delta (Y - w)^2 + lam dU^2, the voltage bound on V_ff + u_{k-1} + cumsum(dU) per
    joint. Returns (Theta, base - w, per-variable weights, T, lo, hi, first)."""
    nv = st.dU.size
    base = np.concatenate(c.predict(st, np.zeros(nv)))
    Theta = np.array([np.concatenate(c.predict(st, e)) - base for e in np.eye(nv)]).T
    k = st.last[2]
    ref = st.ctx.ref_q
    w = np.concatenate(
        [ref[np.minimum(np.arange(k + 1, k + 1 + int(n2)), len(ref) - 1), j]
         for j, n2 in enumerate(c.N2)]
    )  # fmt: skip
    jidx = np.repeat(np.arange(len(c.Nu)), c.Nu)
    T = scipy.linalg.block_diag(*[np.tril(np.ones((n, n))) for n in c.Nu])
    first = np.concatenate([[0], np.cumsum(c.Nu)[:-1]])
    vmax, u0 = c.V_max[jidx], (st.V_ff + u_prev)[jidx]
    return Theta, base - w, jidx, T, -vmax - u0, vmax - u0, first


@pytest.mark.parametrize("layout", ["stacked", "per_joint"])
def test_constrained_qp_matches_bounded_least_squares(layout):
    """On a saturating step the MPC's plans equal scipy's bounded-variable least squares
    (BVLS) of the same problem in the cumulative voltages s = T dU, whose box is Eq. (9)."""
    ref_q = np.tile([1.2, -1.0], (300, 1))
    c = ctrl(eps_abs=1e-8, eps_rel=1e-8, max_iter=20000, polishing=True, layout=layout)
    errs, active, before = [], 0, {}

    def hook(st, k, when):
        nonlocal active
        if when == "before":
            before["u"] = st.u_prev.copy()
            return
        Theta, e0, jidx, T, lo, hi, _ = _qp_of_eq10(c, st, before["u"])
        D = np.linalg.inv(T)  # dU = D s
        sd = np.sqrt(np.repeat(c.delta, c.N2))
        sl = np.sqrt(c.lam[jidx])
        A = np.vstack([sd[:, None] * Theta @ D, sl[:, None] * D])
        b = np.concatenate([-sd * e0, np.zeros(jidx.size)])
        s = scipy.optimize.lsq_linear(A, b, bounds=(lo, hi), method="bvls", tol=1e-14).x
        errs.append(np.abs(st.dU - D @ s).max())
        active += bool(np.any(np.isclose(s, lo, atol=1e-9) | np.isclose(s, hi, atol=1e-9)))

    _, V, st = simulate(c, ref_q, q0=[0.0, 0.0], hook=hook)
    assert c.stats(st)["failures"] == 0
    assert active > 100  # the voltage bound shaped most of these plans
    # [V], the increments reach ~10 V; polished solves agree to ~1e-14, one not polished
    # (per joint) to the solver's tolerance
    assert max(errs) < 1e-6


@pytest.mark.parametrize("layout", ["stacked", "per_joint"])
def test_increment_bounded_qp_matches_slsqp(layout):
    """With dV_max the plans equal scipy's SLSQP on the same QP (voltage box on T dU,
    increment box on dU, the first move's box widened where the voltage bound needs it)."""
    ref_q = np.tile([0.6, -0.5], (300, 1))
    c = ctrl(dV_max=0.5, eps_abs=1e-8, eps_rel=1e-8, max_iter=20000, polishing=True,
             layout=layout)  # fmt: skip
    errs, active, before = [], 0, {}

    def hook(st, k, when):
        nonlocal active
        if when == "before":
            before["u"] = st.u_prev.copy()
            return
        Theta, e0, jidx, T, lo, hi, first = _qp_of_eq10(c, st, before["u"])
        dlo, dhi = -c.dV_max[jidx], c.dV_max[jidx].copy()
        dlo[first] = np.minimum(dlo[first], hi[first])
        dhi[first] = np.maximum(dhi[first], lo[first])
        TD = Theta.T * np.repeat(c.delta, c.N2)
        H = 2.0 * (TD @ Theta + np.diag(c.lam[jidx]))
        g = 2.0 * TD @ e0
        sc = 1.0 / np.abs(H).max()
        res = scipy.optimize.minimize(
            lambda x: sc * (0.5 * x @ H @ x + g @ x), np.clip(0.0, dlo, dhi),
            jac=lambda x: sc * (H @ x + g), bounds=scipy.optimize.Bounds(dlo, dhi),
            constraints=[scipy.optimize.LinearConstraint(T, lo, hi)], method="SLSQP",
            options=dict(ftol=1e-15, maxiter=1000),
        )  # fmt: skip
        errs.append(np.abs(st.dU - res.x).max())
        active += bool(np.any(np.isclose(np.abs(res.x), 0.5, atol=1e-9)))

    _, V, st = simulate(c, ref_q, q0=[0.0, 0.0], hook=hook)
    assert c.stats(st)["failures"] == 0
    assert active > 100
    assert max(errs) < 1e-6  # [V], SLSQP's own accuracy (it ends at ftol's round-off)


def test_voltage_bound_wins_over_increment_bound_on_first_move():
    """u_{k-1} = +-19 V with the feed-forward on top leaves the box [-V_max, V_max] out of
    reach of a 0.5 V move: the first increment goes as far as the voltage bound needs."""
    ref_q = np.tile([0.0, 0.0], (10, 1))
    c = ctrl(dV_max=0.5, dist_gain=0.0, eps_abs=1e-8, eps_rel=1e-8, polishing=True)
    st = c.init_state(_ctx(ref_q))
    st.u_prev = np.array([19.0, -19.0])
    y = Measurement(np.zeros(2), np.zeros(2), np.zeros(2))
    V = c.step(st, 0.0, y, Reference(ref_q[0], np.zeros(2), np.zeros(2), 0))
    b = np.array([a.torque_per_volt for a in ARM.actuators])
    V_ff = ARM.c / b  # gravity c cos(0) through the motor's gain at rest
    np.testing.assert_allclose(st.V_ff, V_ff, rtol=1e-12)
    assert V_ff[0] > 1.0  # joint 0: 19 V + V_ff is over V_max by more than one move
    assert c.stats(st)["failures"] == 0
    assert V[0] == pytest.approx(PITTMAN.V_max, abs=1e-6)  # pinned at the bound
    assert st.dU[0] == pytest.approx(PITTMAN.V_max - V_ff[0] - 19.0, abs=1e-6)
    assert abs(V[1] - (-19.0 + V_ff[1])) <= 0.5 + 1e-6  # joint 1 stays within one move


def test_copy_state_continues_as_the_original():
    """A branched run (``copy_state``) warm-starts its fresh OSQP problems from the last
    solve, so both continue alike (to the solver's tolerance: OSQP's own iterates and the
    warm start differ in the constraint iterate only)."""
    ref_q, ref_qd = smooth_ref(0.2)
    c = ctrl()
    ctx = _ctx(ref_q, ref_qd, ref_q[0] + [0.02, -0.02])
    st = c.init_state(ctx)
    y = Measurement(ctx.q0.copy(), np.zeros(2), np.zeros(2))

    def run(s, k0, k1):
        out = []
        for k in range(k0, k1):
            y.q[:] = ref_q[k] + 0.01 * math.sin(0.1 * k)
            out.append(c.step(s, k * TS, y, Reference(ref_q[k], ref_qd[k], np.zeros(2), k)))
        return np.array(out)

    run(st, 0, 100)
    cp = c.copy_state(st)
    assert all(a.prob is not b.prob for a, b in zip(st.qps, cp.qps, strict=True))
    Vo, Vc = run(st, 100, 150), run(cp, 100, 150)
    np.testing.assert_allclose(Vc, Vo, rtol=0, atol=1e-4)
    assert c.stats(cp)["solves"] == c.stats(st)["solves"] == 150


def test_stats_report_counts_and_no_wall_clock():
    ref_q, ref_qd = smooth_ref(0.05)
    c = ctrl()
    _, _, st = simulate(c, ref_q, ref_qd)
    s = c.stats(st)
    # one QP per sample of the 50 ms run, every one solved
    assert s["solves"] == 50 and s["failures"] == 0 and s["statuses"] == {"solved": 50}
    # timing is a benchmark's business: a reproducible result holds no wall-clock figure
    assert not [k for k in s if k.endswith("_us") or "time" in k]


# ---------------------------------------------------------------------------- description


def test_registry_and_preset():
    assert controllers.get("mpc-g") is MPCGravity
    assert MPCGravity.outputs == ("voltage",)
    arm3 = FakeArm(c=(0.0, 5.4, 2.6), Jl=(0.1, 0.05, 0.03))
    c = scorbot_paper.mpc_table3(arm3)
    assert c.Ts == 1e-3
    assert c.N2.tolist() == [38, 14, 16] and c.Nu.tolist() == [8, 3, 4]
    np.testing.assert_allclose(c.V_max, PITTMAN.V_max)


@pytest.mark.parametrize(
    "kw, field",
    [
        (dict(N2=(14, 3), Nu=(3, 4)), "Nu"),
        (dict(N2=(0, 16)), "N2"),
        (dict(Nu=(3, -1)), "Nu"),
        (dict(N2=(14.5, 16)), "N2"),
        (dict(N2=(14, 16, 3)), "N2"),
        (dict(lam=-1.0), "lam"),
        (dict(delta=0.0), "delta"),
        (dict(Ts=0.0), "Ts"),
        (dict(V_max=(10.0, -1.0)), "V_max"),
        (dict(dist_gain=1.5), "dist_gain"),
        (dict(gravity_scale=-1.0), "gravity_scale"),
        (dict(layout="dense"), "layout"),
        (dict(max_iter=0), "max_iter"),
        (dict(max_iter="many"), "max_iter"),
        (dict(gravity_scale="x"), "gravity_scale"),
        (dict(osqp_options={"no_such_setting": 1}), "osqp_options"),
    ],
)
def test_validation_names_the_field(kw, field):
    with pytest.raises(ValidationError) as exc:
        ctrl(**kw)
    assert exc.value.field == field


def test_validation_of_model_and_run():
    # the model is a required field, as in every model-based law (a scenario file gives the
    # scenario's robot); an object without a robot's attributes is refused naming the one
    with pytest.raises(TypeError, match="missing 1 required .* 'model'"):
        MPCGravity(N2=14, Nu=3)  # type: ignore[call-arg]
    with pytest.raises(ValidationError, match="model: must provide `actuators`"):
        MPCGravity(model=types.SimpleNamespace(n=2, gravity=0, friction=0, mass_matrix=0))
    arm = FakeArm(actuators=(Actuator(PITTMAN, 127.7), None))
    with pytest.raises(ValidationError) as exc:
        MPCGravity(model=arm, N2=14, Nu=3)
    assert exc.value.field == "model.actuators[1]"
    c = ctrl()
    ref_q = np.zeros((5, 2))
    with pytest.raises(ValidationError) as exc:
        c.init_state(
            SimContext(2, 2e-3, np.zeros(2), np.zeros(2), np.zeros(5), ref_q, ref_q, ref_q)
        )
    assert exc.value.field == "Ts"
    st = c.init_state(_ctx(ref_q))
    y = Measurement(np.zeros(2), np.zeros(2), np.zeros(2))
    with pytest.raises(ValidationError) as exc:
        c.step(st, 0.0, y, Reference(np.zeros(2), np.zeros(2), np.zeros(2), 5))
    assert exc.value.field == "r.k"
    with pytest.raises(ValidationError) as exc:
        c.step(
            st, 0.0, Measurement(np.zeros(3), np.zeros(2), np.zeros(2)), Reference(*ref_q[:3], 0)
        )
    assert exc.value.field == "y"
    bad = Measurement(np.array([0.0, np.nan]), np.zeros(2), np.zeros(2))
    with pytest.raises(ValidationError) as exc:
        c.step(st, 0.0, bad, Reference(*ref_q[:3], 0))
    assert exc.value.field == "y"
