"""Joint-space and Cartesian controllers against independent references: simple-pid, the
printed Eq. (11) of the SCORBOT paper, scipy's discretization, closed-form equilibria and
steady-state errors, and the exact sampled-data solution of the linearized loop."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.linalg import expm
from scipy.optimize import fsolve
from scipy.signal import cont2discrete, lfilter
from simple_pid import PID as SimplePID

import armbench as ab
from armbench.analysis import linear as analysis
from armbench.control import Measurement, Reference, SimContext, get, names
from armbench.control.bangbang import BangBang
from armbench.control.cartesian import CartesianPD, ResolvedRate, ik_reference
from armbench.control.computed_torque import ComputedTorque, critically_damped, sampled_poles
from armbench.control.independent_joint import IndependentJoint
from armbench.control.pid import PID
from armbench.control.pid_gravity import PIDGravity
from armbench.model import robots
from armbench.model.robots import planar2
from armbench.motion import trajectory as tr
from armbench.studies import scorbot_paper, stanford_thesis
from armbench.util.errors import ValidationError

IDEAL = ab.Sensors.ideal()


def ctx_for(n: int, K: int = 10, Ts: float = 1e-3) -> SimContext:
    z = np.zeros((K, n))
    return SimContext(
        n=n, Ts=Ts, q0=np.zeros(n), qd0=np.zeros(n), t=np.arange(K) * Ts, ref_q=z, ref_qd=z,
        ref_qdd=z,
    )  # fmt: skip


def run_sequence(ctrl, ys, rs, qds=None):
    """Feed a controller a sequence of measurements / set points; returns the outputs."""
    n = ys.shape[1]
    st = ctrl.init_state(ctx_for(n, len(ys)))
    out = []
    for k in range(len(ys)):
        y = Measurement(
            q=ys[k].copy(), qd=np.zeros(n) if qds is None else qds[k].copy(), qdd=np.zeros(n)
        )
        r = Reference(q=rs[k].copy(), qd=np.zeros(n), qdd=np.zeros(n), k=k)
        out.append(np.array(ctrl.step(st, k * 1e-3, y, r)))
        y.q[:] = np.nan  # the simulator may overwrite measurement arrays after step()
    return np.array(out)


def random_inputs(K=400, n=3, seed=1):
    rng = np.random.default_rng(seed)
    ys = np.cumsum(rng.normal(size=(K, n)) * 0.01, axis=0)
    rs = np.repeat(rng.normal(size=(K // 50, n)), 50, axis=0)
    return ys, rs


# --------------------------------------------------------------------------- registry, validation


def test_registry_has_every_controller():
    mine = {
        "bang-bang": BangBang,
        "pid": PID,
        "pid-gravity": PIDGravity,
        "independent-joint": IndependentJoint,
        "computed-torque": ComputedTorque,
        "cartesian-pd": CartesianPD,
        "resolved-rate": ResolvedRate,
    }
    for name, cls in mine.items():
        assert name in names()
        assert get(name) is cls
    assert {"adaptive-computed-torque", "slotine-li"} <= set(names())


@pytest.mark.parametrize(
    "make, field",
    [
        (lambda: PID(Kp=-1.0), "Kp"),
        (lambda: PID(Kp=1.0, Ki=-2.0), "Ki"),
        (lambda: PID(Kp=1.0, form="ideal"), "form"),
        (lambda: PID(Kp=1.0, derivative="both"), "derivative"),
        (lambda: PID(Kp=1.0, KT=1.0), "KT"),  # anti-windup needs limits
        (lambda: PID(Kp=1.0, u_min=1.0, u_max=-1.0), "u_max"),
        (lambda: PID(Kp=1.0, Ts=0.0), "Ts"),
        (lambda: PID(Kp=1.0, output_kind="current"), "output_kind"),
        (lambda: PID.from_time_constants(Kp=1.0, Ti=0.0), "Ti"),
        (lambda: BangBang(u_max=1.0, u_min=0.5), "u_min"),
        (lambda: BangBang(u_max=0.0), "u_max"),
        (lambda: ComputedTorque(robots.load("planar-2link"), Kp=[1.0, 2.0, 3.0], Kd=1.0), "Kp"),
        (lambda: ComputedTorque("arm", Kp=1.0, Kd=1.0), "model"),
        (lambda: PIDGravity(robots.load("planar-2link"), Kp=1.0, Kd=-1.0), "Kd"),
        (lambda: IndependentJoint(robots.load("planar-2link"), wn=0.0), "wn"),
    ],
)
def test_bad_parameters_name_the_field(make, field):
    with pytest.raises(ValidationError) as ei:
        make()
    assert ei.value.field == field


def test_gain_count_checked_against_the_run():
    with pytest.raises(ValidationError) as ei:
        PID(Kp=[1.0, 2.0]).init_state(ctx_for(3))
    assert ei.value.field == "Kp"


def test_computed_torque_refuses_unstable_pid_outer_loop():
    arm = robots.load("planar-2link")
    ComputedTorque(arm, Kp=100.0, Kd=20.0, Ki=1999.0)  # Ki < Kp Kd: fine
    with pytest.raises(ValidationError, match="Routh") as ei:
        ComputedTorque(arm, Kp=100.0, Kd=20.0, Ki=[500.0, 2000.0])
    assert ei.value.field == "Ki"
    assert "joint 1" in str(ei.value)


# --------------------------------------------------------------------------- bang-bang


def test_bangbang_relay_with_deadband_and_hysteresis():
    bb = BangBang(u_max=2.0, u_min=-3.0, deadband=0.1, hysteresis=0.04)
    # on at |e| > 0.12, off at |e| <= 0.08 (from +) / >= -0.08 (from -)
    e = np.array([0.0, 0.11, 0.13, 0.09, 0.081, 0.08, 0.05, -0.11, -0.121, -0.085, -0.079, 0.2])
    want = np.array([0, 0, 2, 2, 2, 0, 0, 0, -3, -3, 0, 2], dtype=float)
    u = run_sequence(bb, -e[:, None], np.zeros((e.size, 1)))  # e = r - y
    np.testing.assert_array_equal(u[:, 0], want)


def test_bangbang_two_level_hysteresis_and_switching_line():
    bb = BangBang(u_max=1.0, hysteresis=0.2)  # two-level relay, switches at +-0.1
    e = np.array([0.05, 0.11, 0.0, -0.09, -0.11, 0.0, 0.09, 0.2])
    want = np.array([0, 1, 1, 1, -1, -1, -1, 1], dtype=float)
    np.testing.assert_array_equal(run_sequence(bb, -e[:, None], np.zeros((e.size, 1)))[:, 0], want)
    # sigma = e + lam e': a fast approach switches early
    bb2 = BangBang(u_max=1.0, lam=0.5)
    u = run_sequence(bb2, np.array([[-0.1]]), np.zeros((1, 1)), qds=np.array([[0.3]]))
    assert u[0, 0] == -1.0  # e = 0.1 > 0 but e + 0.5 (0 - 0.3) = -0.05 < 0


# --------------------------------------------------------------------------- PID


@pytest.mark.parametrize(
    "gains",
    [(2.0, 5.0, 0.1), (3.0, 0.0, 0.0), (1.5, 4.0, 0.0), (2.5, 0.0, 0.2)],
    ids=["PID", "P", "PI", "PD"],
)
def test_pid_agrees_with_simple_pid(gains):
    """Positional form, derivative on measurement, no filter, no limits: simple-pid's
    algorithm (backward-rectangle integral, backward-difference derivative, no kick)."""
    Kp, Ki, Kd = gains
    ys, rs = random_inputs()
    n = ys.shape[1]
    scale = np.array([1.0, 2.0, 0.5])
    ctrl = PID(Kp=Kp * scale, Ki=Ki * scale, Kd=Kd * scale, derivative="measurement")
    ours = run_sequence(ctrl, ys, rs)
    ref = []
    pids = [
        SimplePID(Kp=Kp * s, Ki=Ki * s, Kd=Kd * s, sample_time=1e-3, setpoint=0.0) for s in scale
    ]
    for k in range(len(ys)):
        row = []
        for j in range(n):
            pids[j].setpoint = rs[k, j]
            row.append(pids[j](ys[k, j], dt=1e-3))
        ref.append(row)
    np.testing.assert_allclose(ours, np.array(ref), atol=1e-9, rtol=0)
    assert np.abs(ours).max() > 0.1  # the comparison is not between zeros


def test_velocity_form_is_eq11_as_printed():
    """PID(form='velocity') against Eq. (11) coded from Kp, Ti, Td directly."""
    Kp, Ti, Td, T = (
        np.array([140.0, 110.0, 80.0]),
        np.array([0.17, 0.2, 0.2]),
        np.array([0.22, 0.182, 0.2]),
        1e-3,
    )
    ys, rs = random_inputs(K=300)
    ctrl = PID.from_time_constants(Kp=Kp, Ti=Ti, Td=Td, form="velocity", Ts=T)
    ours = run_sequence(ctrl, ys, rs)
    e = rs - ys
    u_prev = Kp * e[0]  # documented start: as if e(-1) = e(-2) = e(0), u(-1) = Kp e(0)
    e1 = e2 = e[0]
    want = []
    for k in range(len(e)):
        u = (
            u_prev
            + Kp * ((1 + T / Ti + Td / T) * e[k])
            + Kp * (-(1 + 2 * Td / T) * e1 + Td / T * e2)
        )
        want.append(u)
        u_prev, e2, e1 = u, e1, e[k]
    np.testing.assert_allclose(ours, np.array(want), rtol=1e-10, atol=1e-9)


@pytest.mark.parametrize(
    "opts",
    [{}, {"derivative": "measurement"}, {"Tf": 0.01}, {"derivative_source": "measured"}],
)
def test_velocity_and_parallel_forms_agree_with_limits_and_back_calculation(opts):
    ys, rs = random_inputs(K=500, seed=3)
    qds = np.random.default_rng(4).normal(size=ys.shape)
    common = dict(Kp=[2, 3, 4], Ki=[5, 6, 7], Kd=[0.1, 0.2, 0.3], u_min=-0.5, u_max=0.5, KT=50.0)
    a = PID(**common, **opts)
    b = PID(**common, form="velocity", **opts)
    ua, ub = run_sequence(a, ys, rs, qds), run_sequence(b, ys, rs, qds)
    np.testing.assert_allclose(ua, ub, atol=1e-9)
    assert np.all(np.abs(ua) <= 0.5 + 1e-15)
    assert np.mean(np.abs(ua) >= 0.5 - 1e-12) > 0.2  # the limits were active


def test_derivative_filter_matches_scipy_backward_difference():
    Kd, Tf, T = 0.3, 0.02, 1e-3
    ctrl = PID(Kp=1e-12, Kd=Kd, Tf=Tf, Ts=T)  # Kp must be > 0: its 1e-12 e is added below
    rng = np.random.default_rng(5)
    x = np.cumsum(rng.normal(size=300))
    ours = run_sequence(ctrl, -x[:, None], np.zeros((x.size, 1)))[:, 0]  # e = x
    num, den, _ = cont2discrete(([Kd, 0.0], [Tf, 1.0]), T, method="backward_diff")
    # the controller starts as if x had been x(0) before: filter x - x(0) from rest
    want = lfilter(np.ravel(num), np.ravel(den), x - x[0])
    np.testing.assert_allclose(ours, want + 1e-12 * x, atol=1e-9)


def test_anti_windup_recovers_faster_from_saturation():
    """A 1 rad step on the SCORBOT base under the paper's Table-5 PID, voltage limited
    to 19.1 V: with the paper's KT the overshoot and the settling time are smaller than
    with the same PID without anti-windup (KT = 0)."""
    arm = robots.load("scorbot-er-v-plus")
    q0 = np.array([0.0, 0.5, 0.5])
    qf = q0 + np.array([1.0, 0.0, 0.0])
    out = {}
    for label, ctrl in (
        ("aw", scorbot_paper.pid_table5(model=arm)),
        ("none", scorbot_paper.pid_table5(model=arm, KT=0.0)),
    ):
        assert ctrl.mode == "PID" and ctrl.output == "voltage"
        sc = ab.Scenario(robot=arm, controller=ctrl, reference=tr.Step(q0, qf, 0.1), duration=3.5)
        res = ab.simulate(sc.replace(q0=q0))
        assert np.all(np.abs(res.command) <= 19.1 + 1e-12)
        e = res.e[:, 0]
        late = np.flatnonzero(np.abs(e) > 0.05)
        out[label] = (res.q[:, 0].max() - qf[0], res.t[late[-1]], res.controller_stats)
    assert out["aw"][2]["saturated_samples"] > 100  # the step does saturate the drive
    assert out["aw"][0] < 0.7 * out["none"][0]  # overshoot
    assert out["aw"][1] < out["none"][1] - 0.3  # 5 % settling time [s]


def test_pid_default_limits_from_the_model():
    arm = robots.load("scorbot-er-v-plus")
    c = PID(Kp=10.0, model=arm, output_kind="voltage")
    np.testing.assert_allclose(c.u_max, [19.1, 19.1, 19.1])
    c2 = PID(Kp=10.0, model=arm)
    np.testing.assert_allclose(c2.u_max, [a.tau_max for a in arm.actuators])


# --------------------------------------------------------------------------- PID + gravity


def test_pid_gravity_equilibrium_with_wrong_gravity_model():
    """PD + g_hat with a 30 % heavy model: at rest Kp e = g(q) - g_hat(q), q = q_ref - e,
    solved here with the thesis's closed-form gravity (Eq. II.27) and scipy; with the
    integral the error vanishes."""
    arm = robots.load("planar-2link")
    heavy = arm.perturbed(mass=1.3)
    Kp, Kv = np.array([300.0, 200.0]), np.array([60.0, 30.0])
    q_ref = np.array([0.3, 0.4])

    def residual(e):
        g = planar2.thesis_dynamics(q_ref - e, np.zeros(2))[2]
        return Kp * e - (g - 1.3 * g)

    e_star = fsolve(residual, np.zeros(2), xtol=1e-14)
    sc = ab.Scenario(
        robot=arm, controller=PIDGravity(heavy, Kp=Kp, Kd=Kv), reference=tr.Constant(q_ref),
        duration=4.0, sensors=IDEAL,
    )  # fmt: skip
    res = ab.simulate(sc)
    assert np.abs(e_star).min() > 1e-3
    np.testing.assert_allclose(res.e[-1], e_star, rtol=1e-6, atol=1e-9)
    res_i = ab.simulate(sc.replace(controller=PIDGravity(heavy, Kp=Kp, Kd=Kv, Ki=[600.0, 400.0])))
    assert np.abs(res_i.e[-1]).max() < 1e-3 * np.abs(e_star).max()


# --------------------------------------------------------------------------- independent joint


def test_independent_joint_disturbance_error_is_d_over_kp():
    """Eq. (8.51): a constant load d on a PD-controlled joint leaves e_ss = d / (alpha kp)
    (torque-level gain alpha kp). SCORBOT base (vertical axis: no gravity on it),
    Coulomb friction regularized wide so that it does not slow the creep to rest."""
    arm = robots.load("scorbot-er-v-plus", coulomb_velocity=1.0)
    q0 = np.array([0.2, 0.6, 0.9])
    d = 0.5
    ctrl = IndependentJoint(arm, wn=20.0, zeta=1.0, q_design=q0, gravity_compensation=True)
    sc = ab.Scenario(
        robot=arm, controller=ctrl, reference=tr.Constant(q0), duration=2.5, sensors=IDEAL,
        events=(ab.TorqueStep(t=0.5, joint=0, torque=d),),
    )  # fmt: skip
    res = ab.simulate(sc)
    alpha = arm.mass_matrix(q0)[0, 0] + arm.reflected_inertia[0]
    e_ss = analysis.pd_steady_state_error(d, 400.0, alpha)  # load opposing: e = -that here
    assert ctrl.alpha[0] == pytest.approx(alpha, rel=1e-12)
    assert res.e[-1, 0] == pytest.approx(-e_ss, rel=1e-6)
    assert ctrl.report()[0]["e_ss_per_Nm"] == pytest.approx(e_ss / d, rel=1e-12)
    # the PPID removes it (8.59)
    pid = IndependentJoint(arm, wn=20.0, zeta=1.0, Ki=2000.0, q_design=q0)
    res2 = ab.simulate(sc.replace(controller=pid))
    assert abs(res2.e[-1, 0]) < 1e-3 * e_ss


def test_independent_joint_report_resonance_bound():
    arm = robots.load("scorbot-er-v-plus")
    ctrl = IndependentJoint(arm, wn=[20.0, 40.0, 10.0], zeta=0.9, w_res0=[60.0, 60.0, 60.0])
    rep = ctrl.report()
    for row in rep:
        J0, Jmax = row["alpha"], row["J_max"]
        assert Jmax >= J0 - 1e-12
        kp_max = (60.0 / 2) ** 2 * J0 / Jmax  # (8.46)
        assert row["resonance"]["kp_max"] == pytest.approx(kp_max, rel=1e-12)
        assert row["resonance"]["ok"] == (row["Kp"] <= kp_max)
        assert row["Kp_torque"] == pytest.approx(row["alpha"] * row["wn"] ** 2, rel=1e-12)
    assert rep[1]["resonance"]["ok"] is False  # wn = 40 > 30 rad/s
    c2 = IndependentJoint.from_gains(arm, Kp=400.0, Kd=40.0)
    np.testing.assert_allclose(c2.zeta, 1.0)
    with pytest.raises(ValidationError, match="Routh"):
        IndependentJoint(arm, wn=10.0, zeta=0.5, Ki=1000.0)  # Ki >= Kp Kd = 1000


# --------------------------------------------------------------------------- computed torque


def sampled_double_integrator(t, ref, q0, qd0, Kp, Kv, Ts):
    """The exact sampled-data solution of the linearized loop: per joint a double
    integrator driven by v_k = qdd_ref + Kv (qd_ref - qd) + Kp (q_ref - q), held over
    each sample."""
    rq, rqd, rqdd = ref.evaluate(t)
    q, qd = np.empty_like(rq), np.empty_like(rq)
    q[0], qd[0] = q0, qd0
    for k in range(len(t) - 1):
        v = rqdd[k] + Kv * (rqd[k] - qd[k]) + Kp * (rq[k] - q[k])
        q[k + 1] = q[k] + Ts * qd[k] + 0.5 * Ts * Ts * v
        qd[k + 1] = qd[k] + Ts * v
    return rq - q


def test_computed_torque_exact_model_linear_arm():
    """Cartesian PP arm in a vertical plane (constant M, constant g): with the exact
    model the closed loop *is* the sampled double integrator, to rounding."""
    arm = robots.load("cartesian-2", gravity_axis="y")
    Kp, Kv = np.array([100.0, 400.0]), np.array([20.0, 25.0])
    ref = tr.Sinusoid(amplitude=[0.1, 0.2], omega=[2.0, 3.0], offset=[0.5, 0.5])
    q0 = ref.evaluate(0.0)[0] + [0.03, -0.02]
    sc = ab.Scenario(
        robot=arm, controller=ComputedTorque(arm, Kp=Kp, Kd=Kv), reference=ref, duration=1.0,
        sensors=IDEAL, q0=q0, qd0=[0.0, 0.0],
    )  # fmt: skip
    res = ab.simulate(sc)
    # within a sample the reference is a sinusoid while q is a quadratic: compare at the
    # samples, where both solutions are exact
    e_sd = sampled_double_integrator(res.t, ref, q0, np.zeros(2), Kp, Kv, 1e-3)
    np.testing.assert_allclose(res.e, e_sd, atol=1e-10)


def test_computed_torque_exact_model_gives_linear_error_dynamics():
    """Planar 2-link arm (coupled, nonlinear): computed torque with the exact model turns
    it into e'' + Kv e' + Kp e = 0. Against the exact sampled-data solution of that
    linear loop the simulated error agrees to 1e-6 at Ts = 1e-4 s (what remains is first
    order in Ts: M(q), C, g change within a held sample); against the continuous-time ODE
    the zero-order hold adds a first-order-in-Ts deviation (the hold acts like a delay
    of Ts/2), bounded here by Ts max|e'|."""
    arm = robots.load("planar-2link")
    Kp, Kv = np.array([100.0, 64.0]), critically_damped([100.0, 64.0])
    Ts = 1e-4
    q_ref = np.array([0.3, -0.5])
    q0 = q_ref + np.array([0.05, -0.08])
    sc = ab.Scenario(
        robot=arm, controller=ComputedTorque(arm, Kp=Kp, Kd=Kv, Ts=Ts),
        reference=tr.Constant(q_ref), duration=1.0, sensors=IDEAL, q0=q0, qd0=[0.0, 0.0],
    )  # fmt: skip
    res = ab.simulate(sc)
    e_sd = sampled_double_integrator(res.t, tr.Constant(q_ref), q0, np.zeros(2), Kp, Kv, Ts)
    assert np.abs(res.e - e_sd).max() < 1e-6
    e_ode = np.empty_like(res.e)
    ed_ode = np.empty_like(res.e)
    for j in range(2):
        A = np.array([[0.0, 1.0], [-Kp[j], -Kv[j]]])
        Phi = expm(A * Ts)
        x = np.array([q_ref[j] - q0[j], 0.0])
        for k in range(len(res.t)):
            e_ode[k, j], ed_ode[k, j] = x
            x = Phi @ x
    assert np.abs(res.e - e_ode).max() < Ts * np.abs(ed_ode).max()
    assert np.abs(e_ode[-1]).max() < 1e-3  # the run covers the whole transient


def test_computed_torque_rotor_inertia_must_be_included():
    """SCORBOT, torque through the current loop: the link carries N^2 Jm; with
    include_rotor the loop is the linear one (up to the O(Ts) in-sample variation),
    without it the cancellation is off by the rotor inertia."""
    arm = robots.load("scorbot-er-v-plus")
    q_ref = np.array([0.2, 0.6, 0.9])
    Kp = np.array([100.0, 100.0, 100.0])
    Kv = critically_damped(Kp)
    errs = {}
    for inc in (True, False):
        sc = ab.Scenario(
            robot=arm, controller=ComputedTorque(arm, Kp=Kp, Kd=Kv, include_rotor=inc),
            reference=tr.Constant(q_ref), duration=1.0, sensors=IDEAL, q0=q_ref + 0.05,
        )  # fmt: skip
        res = ab.simulate(sc)
        e_sd = sampled_double_integrator(res.t, tr.Constant(q_ref), q_ref + 0.05, 0, Kp, Kv, 1e-3)
        errs[inc] = np.abs(res.e - e_sd).max()
    assert errs[True] < 1e-4
    assert errs[False] > 30 * errs[True]


def test_computed_torque_with_estimated_model_steady_state():
    """Cartesian arm, model masses 20 % high: M_hat = c M, g_hat = c g, so for a constant
    reference e'' + c Kv e' + c Kp e = -(c - 1) M^-1 g, e_ss = -(c - 1) g / (c Kp) on the
    vertical joint and 0 on the horizontal one."""
    arm = robots.load("cartesian-2", gravity_axis="y")
    c = 1.2
    model = arm.perturbed(mass=c)
    Kp = np.array([100.0, 100.0])
    sc = ab.Scenario(
        robot=arm,
        controller=ComputedTorque.critical(model, Kp),
        reference=tr.Constant([0.4, 0.5]),
        duration=4.0,
        sensors=IDEAL,
        q0=[0.45, 0.55],
    )  # fmt: skip  (slowest pole -6/s: 4 s leave e^-24 of the transient)
    res = ab.simulate(sc)
    np.testing.assert_allclose(res.e[-1], [0.0, -(c - 1) * 9.81 / (c * Kp[1])], atol=1e-9)


def test_table2_preset_damping_and_sampled_stability():
    ct = scorbot_paper.computed_torque_table2()
    np.testing.assert_allclose(ct.Kp, [4000.0, 12000.0, 16000.0])
    zeta = np.array([0.8, 0.2, 0.2]) / (2 * np.sqrt([4000.0, 12000.0, 16000.0]))
    np.testing.assert_allclose(ct.damping_ratio, zeta, rtol=1e-12)
    assert np.all(ct.damping_ratio < 0.01)  # far below critical damping (1)
    rep = ct.report()
    for j, row in enumerate(rep):
        # independent: python-control-free ZOH discretization of the double integrator
        A = np.array([[0.0, 1.0], [0.0, 0.0]])
        B = np.array([[0.0], [1.0]])
        Ad, Bd, *_ = cont2discrete((A, B, np.eye(2), np.zeros((2, 1))), 1e-3, method="zoh")
        Kfb = np.array([[ct.Kp[j], ct.Kd[j]]])
        zc = np.linalg.eigvals(Ad - Bd @ Kfb)
        np.testing.assert_allclose(np.sort_complex(np.array(row["sampled_poles"])),
                                   np.sort_complex(zc), atol=1e-12)  # fmt: skip
        assert row["spectral_radius"] > 1.0 and not row["sampled_stable"]
    good = ComputedTorque.critical(robots.load("scorbot-er-v-plus"), 4000.0).report()
    assert all(r["sampled_stable"] for r in good)
    assert np.abs(sampled_poles(100.0, 20.0, 1e-3, Ki=500.0)).max() < 1.0


# --------------------------------------------------------------------------- Cartesian


def test_method_I_ik_reference_follows_the_path():
    arm = robots.load("planar-2link")
    circle = tr.CartesianCircle(center=[1.0, 0.6, 0.0], radius=0.3, normal=[0, 0, 1], T=2.0)
    jref = ik_reference(arm, circle, dt=0.01)
    ts = np.linspace(0.0, 2.0, 201)
    P = circle.evaluate(ts)[0]
    Q = jref.evaluate(ts)[0]
    for k in range(ts.size):
        np.testing.assert_allclose(arm.fk(Q[k])[:3, 3], P[k], atol=1e-9)
    # any joint controller then tracks it
    sc = ab.Scenario(
        robot=arm, controller=ComputedTorque.critical(arm, 400.0), reference=jref,
        duration=2.0, sensors=IDEAL,
    )  # fmt: skip
    res = ab.simulate(sc)
    tool = np.array([arm.fk(q)[:3, 3] for q in res.q[::50]])
    assert np.abs(tool - circle.evaluate(res.t[::50])[0]).max() < 1e-3


def test_method_II_cartesian_pd_reaches_the_target():
    arm = robots.load("planar-2link")
    q0 = np.array([0.3, 1.2])
    p0 = arm.fk(q0)[:3, 3]
    p1 = p0 + np.array([0.2, -0.15, 0.0])
    line = tr.CartesianLine(p0, p1, T=1.0)
    ctrl = CartesianPD(arm, Kp=[400.0, 400.0, 1.0], Kd=[60.0, 60.0, 1.0],
                       cartesian_reference=line, Kq=1.0)  # fmt: skip
    sc = ab.Scenario(robot=arm, controller=ctrl, reference=tr.Constant(q0), duration=3.0,
                     sensors=IDEAL)  # fmt: skip
    res = ab.simulate(sc)
    # at rest tau = J^T Kp e_x + g = g (exact gravity): e_x = 0 with J of full rank
    np.testing.assert_allclose(arm.fk(res.q[-1])[:3, 3], p1, atol=1e-6)
    # without a Cartesian reference it regulates to fk(q_ref)
    ctrl2 = CartesianPD(arm, Kp=400.0, Kd=60.0, Kq=1.0)
    res2 = ab.simulate(sc.replace(controller=ctrl2, q0=q0 + 0.1))
    np.testing.assert_allclose(arm.fk(res2.q[-1])[:3, 3], p0, atol=1e-6)


def test_method_III_resolved_rate_tracks_a_line():
    arm = robots.load("planar-2link")
    q0 = np.array([0.3, 1.2])
    p0 = arm.fk(q0)[:3, 3]
    p1 = p0 + np.array([-0.2, 0.1, 0.0])
    line = tr.CartesianLine(p0, p1, T=1.5)
    ctrl = ResolvedRate(arm, Kx=20.0, Kd=80.0, Kq=400.0, damping=1e-3, cartesian_reference=line)
    sc = ab.Scenario(robot=arm, controller=ctrl, reference=tr.Constant(q0), duration=2.5,
                     sensors=IDEAL)  # fmt: skip
    res = ab.simulate(sc)
    tool = np.array([arm.fk(q)[:3, 3] for q in res.q[::25]])
    dev = np.abs(tool - line.evaluate(res.t[::25])[0]).max()
    assert dev < 0.01  # follows the line (20 cm) within 1 cm
    np.testing.assert_allclose(arm.fk(res.q[-1])[:3, 3], p1, atol=1e-5)
    with pytest.raises(ValidationError) as ei:
        ResolvedRate(arm, Kx=1.0, Kd=1.0, damping=-1.0)
    assert ei.value.field == "damping"
    assert math.isfinite(dev)


def test_known_terms_match_the_robot_friction_and_rotor():
    """The compiled friction/rotor terms every model-based controller adds equal
    Robot.friction and the actuators' N^2 Jm, N^2 Bm (guards against the two drifting)."""
    from armbench.control.computed_torque import KnownTerms

    arm = robots.load("scorbot-er-v-plus")
    kt = KnownTerms.of(arm, include_rotor=True, friction=True)
    rng = np.random.default_rng(2)
    for qd in (rng.normal(size=3), np.array([1e-4, -2e-4, 0.0]), np.array([-3.0, 0.0, 2.0])):
        tau, a = rng.normal(size=3), rng.normal(size=3)
        N2Bm = np.array([act.reflected_damping for act in arm.actuators])
        want = tau + arm.reflected_inertia * a + N2Bm * qd + arm.friction(qd)
        np.testing.assert_allclose(kt.add(tau, a, qd), want, rtol=1e-13, atol=1e-15)


def test_computed_torque_with_ten_percent_inertia_error():
    """Stanford thesis 3.1 setting (10 % inertia mismatch, Kp = 100, Kv = 20) on the
    SCORBOT: the error stays small but is clearly above the exact model's."""
    arm = robots.load("scorbot-er-v-plus")
    ref = tr.Sinusoid(amplitude=[0.5, 0.3, 0.4], omega=[1.0, 1.5, 2.0], offset=[0.0, 0.6, 0.8])
    late = {}
    for label, model in (("exact", arm), ("1.1", arm.perturbed(inertia=1.1))):
        sc = ab.Scenario(
            robot=arm, controller=ComputedTorque(model, Kp=100.0, Kd=20.0), reference=ref,
            duration=3.0, sensors=IDEAL,
        )  # fmt: skip
        late[label] = np.abs(ab.simulate(sc).e[-1000:]).max()
    assert late["1.1"] < 5e-3
    assert late["1.1"] > 3 * late["exact"]  # (exact: only the sampling error, 6e-5 rad)


def test_stanford_preset_tracks_with_a_ten_percent_inertia_error():
    """Thesis section 4: Kp = 100, Kv = 20 with the inertia model off by 10 %: the arm
    still tracks a smooth motion closely (a mis-modelled CT is not exact but stable)."""
    from armbench.model.robots import load
    from armbench.motion.trajectory import Quintic
    from armbench.sim.sensors import Sensors
    from armbench.sim.simulate import Scenario, simulate

    arm = load("stanford")
    ctrl = stanford_thesis.computed_torque(arm)
    np.testing.assert_allclose(ctrl.Kp, 100.0)
    np.testing.assert_allclose(ctrl.Kd, 20.0)
    # the controller's model carries 10 % more inertia than the plant
    assert ctrl.model.links[1].inertia[2, 2] == pytest.approx(1.1 * arm.links[1].inertia[2, 2])
    ref = Quintic(q0=[0.0, 0.0, 0.5], qf=[0.5, 0.3, 0.7], T=1.2)
    res = simulate(
        Scenario(robot=arm, controller=ctrl, reference=ref, duration=1.5, sensors=Sensors.ideal())
    )
    exact = simulate(
        Scenario(
            robot=arm,
            controller=stanford_thesis.computed_torque(arm, inertia_error=1.0),
            reference=ref,
            duration=1.5,
            sensors=Sensors.ideal(),
        )
    )
    e, e0 = np.abs(res.e).max(), np.abs(exact.e).max()
    assert e < 0.02  # rad or m
    assert e > 10 * e0  # and the model error, not round-off, is what it costs


def test_pd_compiled_step_is_the_closed_form():
    from armbench.control.pd import PD

    ctrl = PD(Kp=[50.0, 20.0, 5.0], Kd=[3.0, 2.0, 1.0])
    st = ctrl.init_state(ctx_for(3))
    cs = ctrl.compiled_step(st)
    from armbench.control.kernel import MEASUREMENT, REFERENCE

    rng = np.random.default_rng(4)
    y, ref = np.zeros(3, MEASUREMENT), np.zeros((1, 3), REFERENCE)
    for k in range(5):
        yq, yqd, rq, rqd = rng.normal(size=(4, 3))
        y["q"], y["qd"], ref[0]["q"], ref[0]["qd"] = yq, yqd, rq, rqd
        u = np.empty(3)
        cs.fn(cs.params, cs.state, k, 0.0, ctrl.Ts, y, np.zeros(3), ref, u)
        np.testing.assert_allclose(u, ctrl.Kp * (rq - yq) + ctrl.Kd * (rqd - yqd), rtol=1e-15)


def test_controllers_compare_by_value_and_runtime_failures_are_control_errors():
    from armbench.util.errors import ControlError

    a, b = PID(Kp=[1.0, 2.0], Kd=0.5), PID(Kp=np.array([1.0, 2.0]), Kd=0.5)
    assert a == b and hash(a) == hash(b) and a != PID(Kp=[1.0, 2.5], Kd=0.5)
    assert {a: 1}[b] == 1
    arm = robots.load("planar-2link")
    rr = ResolvedRate(arm, Kx=1.0, Kd=1.0, damping=0.0)
    st = rr.init_state(ctx_for(2))
    q = np.zeros(2)  # the stretched-out 2-link arm: J J^T singular
    y = Measurement(q=q, qd=np.zeros(2), qdd=np.zeros(2))
    with pytest.raises(ControlError) as ei:
        rr.step(st, 0.0, y, Reference(q=q, qd=np.zeros(2), qdd=np.zeros(2), k=0))
    assert ei.value.field == "damping" and isinstance(ei.value, RuntimeError)
