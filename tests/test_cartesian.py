"""The Cartesian laws (armbench.control.cartesian) as compiled kernels: the commands are
the lecture's equations written out here with Pinocchio's kinematics and gravity (the
Robot's ``fk``, ``jacobian``, ``gravity``; the kernels use the chain records instead), the
compiled run is the Python path's, and on the Cartesian PP arm (constant M and g, constant
Jacobian) the closed loop is the law written by hand driving the exact sampled double
integrator. Method I (``ik_reference``) is a joint reference for any joint law: its
run is that law's compiled run. The tracking and target tests of methods I-III are in
tests/test_controllers.py."""

from __future__ import annotations

import numpy as np
import pytest

import armbench as ab
from armbench.control import Measurement, Reference, SimContext
from armbench.control.cartesian import CartesianPD, ResolvedRate, ik_reference
from armbench.control.computed_torque import ComputedTorque
from armbench.control.kernel import KernelController
from armbench.model import robots
from armbench.motion import trajectory as tr
from armbench.util.errors import ControlError, DivergenceError, ValidationError

IDEAL = ab.Sensors.ideal()
TS = 1e-3


def _ctx(arm, q_mid, K=60):
    t = np.arange(K) * TS
    w = np.linspace(3.0, 5.0, arm.n)
    ref_q = q_mid + 0.1 * np.sin(np.outer(t, w))
    ref_qd = 0.1 * w * np.cos(np.outer(t, w))
    return SimContext(
        n=arm.n, Ts=TS, q0=ref_q[0].copy(), qd0=np.zeros(arm.n), t=t, ref_q=ref_q,
        ref_qd=ref_qd, ref_qdd=np.zeros((K, arm.n)),
    )  # fmt: skip


def _mid(arm):
    lo, hi = np.maximum(arm.q_min, -2.0), np.minimum(arm.q_max, 2.0)
    return 0.5 * (lo + hi) + 0.2 * (hi - lo) * np.linspace(0.1, 0.4, arm.n)


def _tool(arm, q):
    return arm.fk(q)[:3, 3], np.asarray(arm.jacobian(q)).reshape(6, -1)[:3]


def _path(arm, ctx, cart):
    """x_ref, x_ref' on the run's grid: the given path, or fk(q_ref) and J_p(q_ref) q_ref'."""
    if cart is not None:
        P, Pd, _ = cart.evaluate(ctx.t)
        return P, Pd
    P = np.array([_tool(arm, q)[0] for q in ctx.ref_q])
    Pd = np.array([_tool(arm, q)[1] @ qd for q, qd in zip(ctx.ref_q, ctx.ref_qd, strict=True)])
    return P, Pd


def _line(arm, ctx):
    p0 = arm.fk(ctx.ref_q[0])[:3, 3]
    return tr.CartesianLine(p0, p0 + np.array([0.03, -0.02, 0.01]), T=ctx.t[-1])


ARMS = ["scorbot-er-v-plus", "planar-2link", "puma560", "cartesian-2"]


@pytest.mark.parametrize("arm_name", ARMS)
@pytest.mark.parametrize("given_path", [False, True])
def test_commands_are_the_lecture_equations(arm_name, given_path):
    """Method II ``J_p^T (Kp e_x + Kd e_x') - Kq q' + g(q)`` and method III (damped
    least squares, qc integrated from q(0)) against numpy with Pinocchio's terms, at each
    sample k of a run reading x_ref(k) (the kernel indexes the path by its sample)."""
    arm = robots.load(arm_name)
    ctx = _ctx(arm, _mid(arm))
    cart = _line(arm, ctx) if given_path else None
    Kp, Kd3, Kq = np.array([300.0, 200.0, 100.0]), np.array([30.0, 20.0, 10.0]), 0.7
    Kx, lam = np.array([8.0, 10.0, 12.0]), 0.05
    Kd_j, Kq_j = np.linspace(20.0, 30.0, arm.n), np.linspace(100.0, 200.0, arm.n)
    pd = CartesianPD(arm, Kp=Kp, Kd=Kd3, Kq=Kq, cartesian_reference=cart)
    rr = ResolvedRate(arm, Kx=Kx, Kd=Kd_j, Kq=Kq_j, damping=lam, cartesian_reference=cart)
    P, Pd = _path(arm, ctx, cart)
    s_pd, s_rr = pd.init_state(ctx), rr.init_state(ctx)
    qc = ctx.q0.copy()
    rng = np.random.default_rng(5)
    for k in range(ctx.t.size):
        q = ctx.ref_q[k] + 0.02 * rng.normal(size=arm.n)
        qd = ctx.ref_qd[k] + 0.2 * rng.normal(size=arm.n)
        y = Measurement(q=q, qd=qd, qdd=rng.normal(size=arm.n))
        r = Reference(ctx.ref_q[k], ctx.ref_qd[k], ctx.ref_qdd[k], k=k)
        x, J = _tool(arm, q)
        g = arm.gravity(q)
        want_pd = J.T @ (Kp * (P[k] - x) + Kd3 * (Pd[k] - J @ qd)) - Kq * qd + g
        np.testing.assert_allclose(pd.step(s_pd, ctx.t[k], y, r), want_pd, rtol=1e-11, atol=1e-10)
        qcd = J.T @ np.linalg.solve(J @ J.T + lam**2 * np.eye(3), Pd[k] + Kx * (P[k] - x))
        qc = qc + TS * qcd
        want_rr = Kd_j * (qcd - qd) + Kq_j * (qc - q) + g
        np.testing.assert_allclose(rr.step(s_rr, ctx.t[k], y, r), want_rr, rtol=1e-10, atol=1e-9)
    np.testing.assert_allclose(s_rr.memory.qc, qc, rtol=0, atol=1e-12)


@pytest.mark.parametrize("cls", [CartesianPD, ResolvedRate])
def test_the_path_from_the_joint_reference_is_on_the_run_grid(cls):
    """The joint reference carries preview rows past the sample grid (a Scenario checks a
    law on 2 samples and 256 more): x_ref is fk(q_ref) on the grid's K samples only."""
    arm = robots.load("puma560")
    K, pad = 7, 256
    q = _mid(arm) + 0.1 * np.random.default_rng(2).normal(size=(K + pad, arm.n))
    ctx = SimContext(n=arm.n, Ts=TS, q0=q[0], qd0=np.zeros(arm.n), t=np.arange(K) * TS,
                     ref_q=q, ref_qd=np.ones_like(q), ref_qdd=np.zeros_like(q))  # fmt: skip
    kw = {"Kp": 1.0, "Kd": 1.0} if cls is CartesianPD else {"Kx": 1.0, "Kd": 1.0}
    p, _ = cls(arm, **kw).kernel_init(ctx)
    assert p.P.shape == p.Pd.shape == (K, 3) and not p.P.flags.writeable
    for k in range(K):
        x, J = _tool(arm, q[k])
        np.testing.assert_allclose(p.P[k], x, rtol=0, atol=1e-12)
        np.testing.assert_allclose(p.Pd[k], J @ np.ones(arm.n), rtol=0, atol=1e-12)


@pytest.mark.parametrize("law", ["cartesian-pd", "resolved-rate"])
def test_without_gravity_compensation_the_command_drops_g(law):
    arm = robots.load("scorbot-er-v-plus")
    ctx = _ctx(arm, _mid(arm))
    kw = {"Kp": 200.0, "Kd": 20.0} if law == "cartesian-pd" else {"Kx": 10.0, "Kd": 20.0}
    cls = CartesianPD if law == "cartesian-pd" else ResolvedRate
    on, off = cls(arm, **kw), cls(arm, **kw, gravity_compensation=False)
    s_on, s_off = on.init_state(ctx), off.init_state(ctx)
    for k in range(5):
        q = ctx.ref_q[k] + 0.01
        y = Measurement(q=q, qd=ctx.ref_qd[k] - 0.1, qdd=np.zeros(arm.n))
        r = Reference(ctx.ref_q[k], ctx.ref_qd[k], ctx.ref_qdd[k], k=k)
        d = on.step(s_on, ctx.t[k], y, r) - off.step(s_off, ctx.t[k], y, r)
        np.testing.assert_allclose(d, arm.gravity(q), rtol=1e-12, atol=1e-12)


def _sampled_loop(arm, law, cart, q0, K):
    """The law written by hand (Pinocchio's fk and Jacobian) on the Cartesian PP arm under
    exact gravity compensation: M q'' = tau - g(q) = the law's tau without g, constant M,
    held over each sample, so the exact solution at the samples is the double integrator
    q+ = q + Ts q' + Ts^2/2 M^-1 v, q'+ = q' + Ts M^-1 v."""
    Minv = np.linalg.inv(arm.mass_matrix(q0))
    t = np.arange(K + 1) * TS
    P, Pd, _ = cart.evaluate(t)
    q, qd, qc = np.array(q0, float), np.zeros(arm.n), np.array(q0, float)
    Q = np.empty((K + 1, arm.n))
    for k in range(K + 1):
        Q[k] = q
        x, J = _tool(arm, q)
        if isinstance(law, CartesianPD):
            v = J.T @ (law.Kp * (P[k] - x) + law.Kd * (Pd[k] - J @ qd)) - law.Kq * qd
        else:
            A = J @ J.T + law.damping**2 * np.eye(3)
            qcd = J.T @ np.linalg.solve(A, Pd[k] + law.Kx * (P[k] - x))
            qc = qc + TS * qcd
            v = law.Kd * (qcd - qd) + law.Kq * (qc - q)
        a = Minv @ v
        q, qd = q + TS * qd + 0.5 * TS * TS * a, qd + TS * a
    return t, Q, P


@pytest.mark.parametrize("law", ["cartesian-pd", "resolved-rate"])
def test_closed_loop_on_the_cartesian_arm_is_the_sampled_law(law):
    """Both paths of a whole run equal the hand-written sampled loop to 1e-10 m, and the
    tool follows the 15 cm line within a few mm and ends on it."""
    arm = robots.load("cartesian-2", gravity_axis="y")
    q0 = np.array([0.3, 0.4])
    p0 = arm.fk(q0)[:3, 3]
    line = tr.CartesianLine(p0, p0 + np.array([0.12, -0.09, 0.0]), T=0.8)
    if law == "cartesian-pd":
        ctrl = CartesianPD(arm, Kp=[900.0, 900.0, 1.0], Kd=[60.0, 60.0, 1.0], Kq=0.5,
                           cartesian_reference=line)  # fmt: skip
    else:
        ctrl = ResolvedRate(arm, Kx=20.0, Kd=80.0, Kq=400.0, damping=1e-3,
                            cartesian_reference=line)  # fmt: skip
    sc = ab.Scenario(robot=arm, controller=ctrl, reference=tr.Constant(q0), duration=2.0,
                     sensors=IDEAL, q0=q0)  # fmt: skip
    compiled = ab.simulate(sc)
    python = ab.simulate(sc, compiled=False)
    for a in ("q", "qd", "command"):
        np.testing.assert_array_equal(getattr(compiled, a), getattr(python, a))
    t, Q, P = _sampled_loop(arm, ctrl, line, q0, compiled.t.size - 1)
    np.testing.assert_allclose(compiled.t, t, rtol=0, atol=1e-12)
    np.testing.assert_allclose(compiled.q, Q, rtol=0, atol=1e-10)
    tool = np.array([arm.fk(q)[:3, 3] for q in compiled.q])
    dev = np.abs(tool - P).max()
    assert dev < (5e-3 if law == "cartesian-pd" else 2e-3)
    # at rest e_x = 0 is the only equilibrium (J_p of full rank): 1.2 s after the line ends
    assert np.abs(tool[-1] - P[-1]).max() < 1e-5


@pytest.mark.parametrize("law", ["cartesian-pd", "resolved-rate"])
@pytest.mark.parametrize("given_path", [False, True])
def test_compiled_run_is_the_python_path_on_scorbot(law, given_path):
    """Realistic sensors (quantized encoders, a velocity estimate), a moving joint
    reference: the compiled whole run and the Python ``step`` at every sample agree."""
    arm = robots.load("scorbot-er-v-plus")
    ref = tr.Sinusoid(amplitude=[0.3, 0.2, 0.2], omega=[2.0, 2.5, 3.0], offset=[0.0, 0.6, 0.8])
    q0 = ref.evaluate(0.0)[0]
    cart = None
    if given_path:
        p0 = arm.fk(q0)[:3, 3]
        cart = tr.CartesianLine(p0, p0 + np.array([0.05, 0.03, -0.04]), T=0.4)
    if law == "cartesian-pd":
        ctrl = CartesianPD(arm, Kp=2000.0, Kd=100.0, Kq=1.0, cartesian_reference=cart)
    else:
        ctrl = ResolvedRate(arm, Kx=20.0, Kd=5.0, Kq=50.0, cartesian_reference=cart)
    assert isinstance(ctrl, KernelController)
    sc = ab.Scenario(robot=arm, controller=ctrl, reference=ref, duration=0.5, q0=q0)
    compiled = ab.simulate(sc)
    python = ab.simulate(sc, compiled=False)
    for a in ("q", "qd", "command"):
        np.testing.assert_allclose(getattr(compiled, a), getattr(python, a), rtol=0, atol=1e-12)
    assert np.all(np.isfinite(compiled.command))


def test_method_I_runs_the_joint_law_compiled():
    """Method I is a joint reference: the run is the joint law's (compiled) run."""
    arm = robots.load("planar-2link")
    circle = tr.CartesianCircle(center=[1.0, 0.6, 0.0], radius=0.2, normal=[0, 0, 1], T=1.0)
    ctrl = ComputedTorque.critical(arm, 400.0)
    sc = ab.Scenario(robot=arm, controller=ctrl, reference=ik_reference(arm, circle, dt=0.01),
                     duration=1.0, sensors=IDEAL)  # fmt: skip
    assert ctrl.compiled_step(ctrl.init_state(_ctx(arm, np.zeros(2)))) is not None
    compiled, python = ab.simulate(sc), ab.simulate(sc, compiled=False)
    np.testing.assert_allclose(compiled.q, python.q, rtol=0, atol=1e-12)


def test_singular_resolved_rate_fails_on_both_paths():
    """damping = 0 at the stretched-out 2-link arm: J_p J_p^T is singular. The Python
    step raises a ControlError naming ``damping``; the compiled run commands NaN, which
    the loop reports with the time and joint."""
    arm = robots.load("planar-2link")
    rr = ResolvedRate(arm, Kx=1.0, Kd=1.0, damping=0.0)
    sc = ab.Scenario(robot=arm, controller=rr, reference=tr.Constant([0.0, 0.0]), duration=0.1,
                     sensors=IDEAL, q0=[0.0, 0.0])  # fmt: skip
    with pytest.raises(DivergenceError) as ei:
        ab.simulate(sc)
    err = ei.value
    assert err.t == 0.0 and err.quantity == "torque command" and np.isnan(err.value)
    with pytest.raises(ControlError) as ec:
        ab.simulate(sc, compiled=False)
    assert ec.value.field == "damping"


@pytest.mark.parametrize("cls", [CartesianPD, ResolvedRate])
@pytest.mark.parametrize(
    "cart",
    [
        [0.1, 0.2, 0.3],  # a point, not a Trajectory
        tr.Constant([0.1, 0.2]),  # a joint-space Trajectory of 2
        "line",
    ],
)
def test_bad_cartesian_reference_names_the_field(cls, cart):
    arm = robots.load("scorbot-er-v-plus")
    kw = {"Kp": 1.0, "Kd": 1.0} if cls is CartesianPD else {"Kx": 1.0, "Kd": 1.0}
    with pytest.raises(ValidationError) as ei:
        cls(arm, **kw, cartesian_reference=cart)
    assert ei.value.field == "cartesian_reference"
    assert "n = 3" in str(ei.value)


@pytest.mark.parametrize(
    "make, field",
    [
        (lambda a: CartesianPD(a, Kp=[1.0, 2.0], Kd=1.0), "Kp"),
        (lambda a: CartesianPD(a, Kp=1.0, Kd=-1.0), "Kd"),
        (lambda a: CartesianPD(a, Kp=1.0, Kd=1.0, Kq=[1.0, 1.0]), "Kq"),
        (lambda a: ResolvedRate(a, Kx=0.0, Kd=1.0), "Kx"),
        (lambda a: ResolvedRate(a, Kx=1.0, Kd=1.0, damping=float("nan")), "damping"),
        (lambda a: ResolvedRate(a, Kx=1.0, Kd=1.0, damping="small"), "damping"),
        (lambda a: CartesianPD("arm", Kp=1.0, Kd=1.0), "model"),
        (lambda a: ik_reference(a, tr.Constant([0.1, 0.2])), "cartesian"),
    ],
)
def test_bad_parameters_name_the_field(make, field):
    with pytest.raises(ValidationError) as ei:
        make(robots.load("scorbot-er-v-plus"))
    assert ei.value.field == field


def test_gain_count_is_checked_against_the_run():
    arm = robots.load("scorbot-er-v-plus")
    law = CartesianPD(arm, Kp=1.0, Kd=1.0)
    with pytest.raises(ValidationError):
        law.init_state(_ctx(robots.load("planar-2link"), np.zeros(2)))
