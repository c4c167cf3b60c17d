"""Adaptive controllers: the Slotine-Li regressor (Pinocchio form and compiled) against
finite differences of M(q), each law's command and parameter update against its source
equation written out with Pinocchio, the compiled whole run against the Python path, the
Lyapunov function of Slotine-Li along a simulated run, convergence of the errors and of
the estimates, and the parameter projection / resetting of adaptive computed torque."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import armbench as ab
from armbench.control.adaptive import AdaptiveComputedTorque, Parametrization, lyapunov_P
from armbench.control.base import CompiledStep
from armbench.control.computed_torque import ComputedTorque
from armbench.control.kernel import MEASUREMENT, reference_table
from armbench.control.slotine_li import SlotineLi, slotine_li_regressor
from armbench.model import robots
from armbench.model.chain import NO_BASIS, RegressorWork, chain, gravity_a0, sl_regressor
from armbench.motion import trajectory as tr
from armbench.sim.events import EncoderFault, Payload, PowerFailure, TorqueStep
from armbench.sim.result import SIGNALS
from armbench.studies.planar2link_path import thesis_reference
from armbench.util.errors import ValidationError

IDEAL = ab.Sensors.ideal()


def christoffel_C(robot, q, qd, h=1e-6):
    """C(q, qd) from the Christoffel symbols of central differences of M(q) (independent
    of Pinocchio's Coriolis code): c_ijk = 1/2 (dM_ij/dq_k + dM_ik/dq_j - dM_jk/dq_i)."""
    n = robot.n
    dM = np.zeros((n, n, n))
    for k in range(n):
        dq = np.zeros(n)
        dq[k] = h
        dM[:, :, k] = (robot.mass_matrix(q + dq).copy() - robot.mass_matrix(q - dq).copy()) / (
            2 * h
        )
    c = 0.5 * (dM + dM.transpose(0, 2, 1) - dM.transpose(2, 0, 1))
    return np.einsum("ijk,k->ij", c, qd)


@pytest.mark.parametrize("name", ["planar-2link", "scorbot-er-v-plus", "puma560"])
def test_slotine_li_regressor_is_exact(name):
    robot = robots.load(name)
    rng = np.random.default_rng(11)
    phi = robot.inertial_parameters()
    data = robot.model.createData()
    recs, a0, work = chain(robot), gravity_a0(robot), RegressorWork.alloc(robot.n)
    Yc = np.empty((robot.n, 10 * robot.n))
    for _ in range(3):
        q, qr_dd = rng.uniform(0.3, 1.3, robot.n), rng.uniform(-1, 1, robot.n)  # sin q2 not ~0
        qd, qr_d = rng.uniform(-4, 4, robot.n), rng.uniform(-4, 4, robot.n)
        Y = slotine_li_regressor(robot.model, data, q, qd, qr_d, qr_dd)
        sl_regressor(recs, a0, work, q, qd, qr_d, qr_dd, NO_BASIS, Yc)  # the law's, compiled
        M = robot.mass_matrix(q).copy()
        want = M @ qr_dd + christoffel_C(robot, q, qd) @ qr_d + robot.gravity(q).copy()
        scale = np.abs(want).max()
        np.testing.assert_allclose(Y @ phi, want, atol=1e-6 * scale)
        np.testing.assert_allclose(Yc @ phi, want, atol=1e-6 * scale)
        # and Pinocchio's C is that same (Christoffel) factorization
        C = robot.coriolis(q, qd).copy()
        np.testing.assert_allclose(C @ qr_d, christoffel_C(robot, q, qd) @ qr_d, atol=1e-6 * scale)
        # the naive regressor (C(q, qd) qd instead of C(q, qd) qr') is not it
        naive = pin.computeJointTorqueRegressor(robot.model, data, q, qd, qr_dd) @ phi
        assert np.abs(naive - want).max() > 1e-3 * scale  # 1000x the tolerance above


def test_links_parametrization_reproduces_the_model():
    arm = robots.load("scorbot-er-v-plus")
    par = Parametrization(arm, "links", 0.1)
    np.testing.assert_allclose(par.theta0, [lk.mass for lk in arm.links])
    np.testing.assert_allclose(par.phi(par.theta0), arm.inertial_parameters(), rtol=1e-12)
    q, qd, a = np.array([0.1, 0.7, -0.4]), np.array([0.3, -0.2, 0.5]), np.array([1.0, -2, 0.5])
    Y = par.reduce(arm.regressor(q, qd, a).copy())
    np.testing.assert_allclose(
        Y @ par.theta0, pin.rnea(arm.model, arm.model.createData(), q, qd, a), atol=1e-12
    )
    # masses scaled by s: the same as a robot whose links are all scaled
    heavy = arm.perturbed(mass=1.5, inertia=1.5)
    np.testing.assert_allclose(
        Y @ (1.5 * par.theta0),
        pin.rnea(heavy.model, heavy.model.createData(), q, qd, a),
        rtol=1e-10,
    )


def test_lyapunov_P_solves_the_lyapunov_equation():
    Kp, Kv = np.array([100.0, 50.0]), np.array([20.0, 10.0])
    Q = np.diag([1.0, 2.0, 3.0, 4.0])
    P = lyapunov_P(Kp, Kv, Q)
    A = np.block([[np.zeros((2, 2)), np.eye(2)], [-np.diag(Kp), -np.diag(Kv)]])
    np.testing.assert_allclose(A.T @ P + P @ A, -Q, atol=1e-12)
    assert np.linalg.eigvalsh(P)[0] > 0
    # scalar closed form: P12 = q1 / (2 kp), P22 = (q1 / kp + q2) / (2 kv)
    P1 = lyapunov_P(np.array([100.0]), np.array([20.0]), 1.0)
    assert P1[0, 1] == pytest.approx(1 / 200)
    assert P1[1, 1] == pytest.approx((1 / 100 + 1) / 40)
    with pytest.raises(ValidationError) as ei:
        lyapunov_P(Kp, Kv, -1.0)
    assert ei.value.field == "Q"


def run_planar(ctrl, duration, q0=None, events=()):
    arm = robots.load("planar-2link")
    sc = ab.Scenario(
        robot=arm, controller=ctrl, reference=thesis_reference(), duration=duration,
        sensors=IDEAL, q0=q0, events=events,
    )  # fmt: skip
    return arm, ab.simulate(sc)


def test_slotine_li_lyapunov_decreases_and_error_vanishes():
    """Wrong initial masses (0.7x), persistently exciting reference (sin t, cos t), true
    plant in the model class: V = 1/2 s^T M s + 1/2 theta~^T Gamma^-1 theta~ must not
    increase (up to the discretization of the sampled loop) and s, e, theta~ go to 0."""
    arm = robots.load("planar-2link")
    wrong = arm.perturbed(mass=0.7)
    Lam, K, G = 5.0, 20.0, 5.0
    ctrl = SlotineLi(wrong, Lambda=Lam, K=K, Gamma=G)
    _, res = run_planar(ctrl, 8.0, q0=(0.2, 0.8))
    th = res.controller_stats["theta"]  # estimate after each update
    used = np.vstack([res.controller_stats["theta0"], th[:-1]])  # estimate used at sample k
    s = res.ed + Lam * res.e
    V = np.array(
        [
            0.5 * s[k] @ arm.mass_matrix(res.q[k]) @ s[k]
            + 0.5 * (used[k] - 1.0) @ (used[k] - 1.0) / G
            for k in range(len(res.t))
        ]
    )
    dV = np.diff(V)
    assert V[0] > 0.9
    assert dV.max() < 1e-8 * V[0]  # continuous time: V' = -s^T K s <= 0
    assert V[-1] < 1e-5 * V[0]
    assert np.abs(res.e[-1000:]).max() < 2e-4  # from 0.2 rad
    np.testing.assert_allclose(res.controller_stats["theta_final"], [1.0, 1.0], rtol=5e-3)


def test_adaptive_beats_computed_torque_with_the_same_wrong_model():
    """From the reference (the thesis's start), 0.7x masses: both adaptive laws end with
    a small fraction of the error of computed torque with those masses."""
    arm = robots.load("planar-2link")
    wrong = arm.perturbed(mass=0.7)
    late = {}
    for label, ctrl in (
        ("ct", ComputedTorque(wrong, Kp=100.0, Kd=20.0)),
        ("sl", SlotineLi(wrong, Lambda=10.0, K=20.0, Gamma=5.0)),
        ("act", AdaptiveComputedTorque(wrong, Kp=100.0, Kd=20.0, Gamma=2000.0)),
    ):
        _, res = run_planar(ctrl, 6.0)
        late[label] = np.sqrt(np.mean(res.e[-2000:] ** 2, axis=0))
        if label != "ct":
            # the masses move from 0.7 toward the true 1.0
            m = res.controller_stats["theta_final"]
            assert np.all(np.abs(m - 1.0) < 0.1)
    assert np.all(late["ct"] > 5e-3)  # the wrong model leaves a large error ...
    assert np.all(late["sl"] < 0.05 * late["ct"])  # ... that adaptation removes
    assert np.all(late["act"] < 0.05 * late["ct"])


def test_adaptive_ct_parameter_resetting_keeps_the_mass_matrix_invertible():
    """Huge adaptation gain on all 10 n parameters: updates that would make a mass fall
    below its floor or M_a lose definiteness are discarded (resets), and the run stays
    finite; the "links" variant clips the masses at the floor instead."""
    arm = robots.load("planar-2link")
    wrong = arm.perturbed(mass=0.7)
    full = AdaptiveComputedTorque(wrong, Kp=100.0, Kd=20.0, Gamma=1e6, parameters="full")
    _, res = run_planar(full, 1.0, q0=(0.2, 0.8))
    st = res.controller_stats
    assert st["resets"] > 0
    assert np.all(np.isfinite(res.q))
    th = st["theta"]
    assert np.all(th[:, [0, 10]] >= 0.1 * 0.7 - 1e-12)
    links = AdaptiveComputedTorque(wrong, Kp=100.0, Kd=20.0, Gamma=1e7, mass_floor=0.5)
    _, res2 = run_planar(links, 1.0, q0=(0.2, 0.8))
    assert res2.controller_stats["clipped_samples"] > 0
    assert res2.controller_stats["theta"].min() >= 0.35 - 1e-12


def test_adaptive_on_a_geared_arm_with_friction():
    """SCORBOT (rotor inertia through the current loop, friction compensated as known):
    both adaptive laws track a joint sinusoid from 0.8x masses."""
    arm = robots.load("scorbot-er-v-plus")
    wrong = arm.perturbed(mass=0.8, inertia=0.8)
    ref = tr.Sinusoid(amplitude=[0.5, 0.3, 0.4], omega=[1.0, 1.5, 2.0], offset=[0.0, 0.6, 0.8])
    sc = ab.Scenario(
        robot=arm, controller=ComputedTorque(wrong, Kp=200.0, Kd=30.0), reference=ref,
        duration=4.0, sensors=IDEAL,
    )  # fmt: skip
    ct_late = np.abs(ab.simulate(sc).e[-1000:]).max()
    assert ct_late > 0.01
    for ctrl in (
        SlotineLi(wrong, Lambda=10.0, K=20.0, Gamma=20.0),
        AdaptiveComputedTorque(wrong, Kp=200.0, Kd=30.0, Gamma=5000.0),
    ):
        res = ab.simulate(sc.replace(controller=ctrl))
        late = np.abs(res.e[-1000:]).max()
        assert late < 2e-3 and late < 0.1 * ct_late
        assert np.all(np.isfinite(res.controller_stats["theta_final"]))


def test_bad_adaptive_parameters():
    arm = robots.load("planar-2link")
    with pytest.raises(ValidationError) as ei:
        SlotineLi(arm, Lambda=1.0, K=1.0, Gamma=[1.0, 2.0, 3.0])
    assert ei.value.field == "Gamma"
    with pytest.raises(ValidationError) as ei:
        AdaptiveComputedTorque(arm, Kp=1.0, Kd=1.0, parameters="some")
    assert ei.value.field == "parameters"
    with pytest.raises(ValidationError) as ei:
        AdaptiveComputedTorque(arm, Kp=1.0, Kd=1.0, mass_floor=1.5)
    assert ei.value.field == "mass_floor"


def reference_act_run(ctrl, arm_model, ys, rs):
    """Adaptive computed torque written out plainly (numpy + Pinocchio, no kernels): the
    model's inertias set from the estimate, tau = RNEA(q, q', v) + N^2 Jm v + known
    friction, z = M_a^-1 B^T P x, the update (III.51), then the projection ("links") or
    the acceptance check ("full"). Returns the torques, the estimates, resets and clips."""
    n = arm_model.n
    par = Parametrization(arm_model, ctrl.parameters, ctrl.mass_floor)
    R = arm_model.reflected_inertia if np.any(arm_model.reflected_inertia > 0) else np.zeros(n)
    Bm = np.array([0.0 if a is None else a.reflected_damping for a in arm_model.actuators])
    P = lyapunov_P(ctrl.Kp, ctrl.Kd, ctrl.Q)
    est = arm_model.model.copy()
    dest = est.createData()

    def mass(phi, q):
        for i in range(n):
            est.inertias[i + 1] = pin.Inertia.FromDynamicParameters(phi[10 * i : 10 * i + 10])
        return pin.crba(est, dest, q).copy() + np.diag(R)

    theta = par.theta0.copy()
    taus, thetas, resets, clips = [], [], 0, 0
    for y, r in zip(ys, rs, strict=True):
        e, ed = r.q - y.q, r.qd - y.qd
        v = r.qdd + ctrl.Kd * ed + ctrl.Kp * e
        w = (P @ np.concatenate([e, ed]))[n:]
        phi = par.phi(theta)
        Ma = mass(phi, y.q)
        tau = pin.rnea(est, dest, y.q, y.qd, v) + R * v + Bm * y.qd + arm_model.friction(y.qd)
        taus.append(tau.copy())
        z = np.linalg.solve(Ma, w)
        Yq = par.reduce(pin.computeJointTorqueRegressor(arm_model.model, dest, y.q, y.qd, y.qdd))
        new = theta + ctrl.Gamma * ctrl.Ts * (Yq.T @ z)
        k = par.mass_index
        if par.kind == "links":
            if np.any(new[k] < par.floor):
                clips += 1
            new[k] = np.maximum(new[k], par.floor)
            theta = new
        elif np.all(new[k] >= par.floor) and np.linalg.eigvalsh(mass(new, y.q))[0] > 0:
            theta = new
        else:
            resets += 1
        thetas.append(theta.copy())
    return np.array(taus), np.array(thetas), resets, clips


def stream(n, K=300):
    """K samples of a measurement stream near a sinusoidal reference (q'' measured too),
    the references and the run's context."""
    ref = tr.Sinusoid(amplitude=0.3 * np.ones(n), omega=np.linspace(1.0, 2.0, n), offset=0.4)
    t = np.arange(K) * 1e-3
    rq, rqd, rqdd = ref.evaluate(t)
    ph = np.arange(1, n + 1)[None, :] * 7.0 * t[:, None]
    ys = [
        ab.controllers.Measurement(
            q=rq[k] + 0.05 * np.sin(ph[k]),
            qd=rqd[k] - 0.3 * np.cos(ph[k]),
            qdd=rqdd[k] + np.sin(2 * ph[k]),
        )
        for k in range(K)
    ]
    rs = [ab.controllers.Reference(q=rq[k], qd=rqd[k], qdd=rqdd[k], k=k) for k in range(K)]
    ctx = ab.controllers.SimContext(
        n=n, Ts=1e-3, q0=rq[0], qd0=rqd[0], t=t, ref_q=rq, ref_qd=rqd, ref_qdd=rqdd
    )
    return t, ys, rs, ctx


@pytest.mark.parametrize(
    "name, kw",
    [
        ("scorbot-er-v-plus", dict(Gamma=5000.0)),
        ("puma560", dict(Gamma=200.0)),
        ("scorbot-er-v-plus", dict(Gamma=1.0, parameters="full")),
        ("planar-2link", dict(Gamma=2e5, mass_floor=0.5)),  # clips
        ("planar-2link", dict(Gamma=1e3, parameters="full")),  # resets
    ],
)
def test_adaptive_ct_step_matches_a_plain_implementation(name, kw):
    """300 samples of a measurement stream near a sinusoidal reference: the compiled step
    gives the torques, estimates and reset / clip counts of the plain law."""
    arm = robots.load(name)
    wrong = arm.perturbed(mass=0.7)
    t, ys, rs, ctx = stream(arm.n)
    ctrl = AdaptiveComputedTorque(wrong, Kp=100.0, Kd=20.0, **kw)
    st = ctrl.init_state(ctx)
    taus = np.array([ctrl.step(st, t[k], ys[k], rs[k]) for k in range(t.size)])
    stats = ctrl.stats(st)
    want_tau, want_theta, resets, clips = reference_act_run(ctrl, wrong, ys, rs)
    np.testing.assert_allclose(taus, want_tau, rtol=1e-9, atol=1e-9 * np.abs(want_tau).max())
    scale = np.abs(want_theta).max()
    np.testing.assert_allclose(stats["theta"], want_theta, rtol=1e-9, atol=1e-9 * scale)
    assert (stats["resets"], stats["clipped_samples"]) == (resets, clips)
    if "mass_floor" in kw:
        assert clips > 0
    if kw.get("parameters") == "full":
        assert kw["Gamma"] < 10 or resets > 0


def known_terms(arm, a, qd):
    """The rotor inertia at acceleration ``a``, the rotor friction and the joint friction:
    the terms both laws compensate as known."""
    Bm = np.array([0.0 if x is None else x.reflected_damping for x in arm.actuators])
    return arm.reflected_inertia * a + Bm * qd + arm.friction(qd)


def reference_sl_run(ctrl, arm_model, ys, rs):
    """Slotine and Li's law written out plainly (numpy + Pinocchio, no regressor code):
    e = q_d - q, s = e' + Lambda e, qr' = qd' + Lambda e, qr'' = qd'' + Lambda e',
    tau = M^(q) qr'' + C^(q, q') qr' + g^(q) + K s + known terms, the hats Pinocchio's
    crba, computeCoriolisMatrix (Christoffel) and gravity of the model with the estimated
    inertias, and theta' = Gamma Y^T s, Y = d tau^ / d theta (tau^ is linear in the
    parameters: column k is its change when theta_k grows by 1), Euler at Ts, the link
    masses projected to the floor. Returns the torques, the estimates and the clips."""
    n = arm_model.n
    par = Parametrization(arm_model, ctrl.parameters, ctrl.mass_floor)
    est = arm_model.model.copy()
    dest = est.createData()

    def rigid(phi, q, qd, qr_d, qr_dd):
        for i in range(n):
            est.inertias[i + 1] = pin.Inertia.FromDynamicParameters(phi[10 * i : 10 * i + 10])
        M = pin.crba(est, dest, q).copy()
        C = pin.computeCoriolisMatrix(est, dest, q, qd).copy()
        g = pin.computeGeneralizedGravity(est, dest, q).copy()
        return M @ qr_dd + C @ qr_d + g

    basis = par.B if par.B is not None else np.eye(10 * n)
    theta = par.theta0.copy()
    taus, thetas, clips = [], [], 0
    for y, r in zip(ys, rs, strict=True):
        e, ed = r.q - y.q, r.qd - y.qd
        s = ed + ctrl.Lambda * e
        qr_d, qr_dd = r.qd + ctrl.Lambda * e, r.qdd + ctrl.Lambda * ed
        tau = rigid(basis @ theta, y.q, y.qd, qr_d, qr_dd) + ctrl.K * s
        taus.append(tau + known_terms(arm_model, qr_dd, y.qd))
        base = rigid(par.phi0, y.q, y.qd, qr_d, qr_dd)
        Y = np.array(
            [rigid(par.phi0 + basis[:, k], y.q, y.qd, qr_d, qr_dd) - base for k in range(par.p)]
        ).T
        theta = theta + ctrl.Gamma * ctrl.Ts * (Y.T @ s)
        if par.kind == "links" and ctrl.mass_floor > 0:
            k = par.mass_index
            if np.any(theta[k] < par.floor):
                clips += 1
            theta[k] = np.maximum(theta[k], par.floor)
        thetas.append(theta.copy())
    return np.array(taus), np.array(thetas), clips


@pytest.mark.parametrize(
    "name, kw",
    [
        ("scorbot-er-v-plus", dict(Gamma=20.0)),
        ("scorbot-er-v-plus", dict(Gamma=0.5, parameters="full")),
        ("planar-2link", dict(Gamma=300.0, mass_floor=0.6)),  # clips
        ("puma560", dict(Gamma=5.0)),
        ("stanford", dict(Gamma=2.0, parameters="full")),  # a prismatic joint
    ],
)
def test_slotine_li_step_matches_its_source_equation(name, kw):
    """300 samples of a measurement stream near a sinusoidal reference: the compiled step
    gives the torques, estimates and clip count of Slotine and Li's law written out."""
    arm = robots.load(name)
    wrong = arm.perturbed(mass=0.7)
    t, ys, rs, ctx = stream(arm.n)
    ctrl = SlotineLi(wrong, Lambda=[8.0, 10.0, 12.0, 9.0, 11.0, 10.0][: arm.n], K=20.0, **kw)
    st = ctrl.init_state(ctx)
    taus = np.array([ctrl.step(st, t[k], ys[k], rs[k]) for k in range(t.size)])
    stats = ctrl.stats(st)
    want_tau, want_theta, clips = reference_sl_run(ctrl, wrong, ys, rs)
    np.testing.assert_allclose(taus, want_tau, rtol=1e-9, atol=1e-9 * np.abs(want_tau).max())
    scale = np.abs(want_theta).max()
    np.testing.assert_allclose(stats["theta"], want_theta, rtol=1e-9, atol=1e-9 * scale)
    assert stats["clipped_samples"] == clips
    moved = np.abs(want_theta[-1] - want_theta[0]).max()
    assert moved > 1e-4 * scale  # the estimate did move
    if "mass_floor" in kw:
        assert clips > 0


LAWS = {
    "act-links": lambda m: AdaptiveComputedTorque(m, Kp=100.0, Kd=20.0, Gamma=2000.0),
    "act-full": lambda m: AdaptiveComputedTorque(
        m, Kp=100.0, Kd=20.0, Gamma=50.0, parameters="full"
    ),
    "sl-links": lambda m: SlotineLi(m, Lambda=10.0, K=20.0, Gamma=20.0),
    "sl-full": lambda m: SlotineLi(m, Lambda=10.0, K=20.0, Gamma=2.0, parameters="full"),
}


def _same_stats(a, b):
    assert a.keys() == b.keys()
    for key in a:
        np.testing.assert_array_equal(a[key], b[key], err_msg=key)


@pytest.mark.parametrize("label", list(LAWS))
def test_compiled_run_equals_python_run(label):
    """One kernel, two drivers: the whole run compiled and the law called from Python each
    sample agree to 1e-12 relative on every logged signal and on the estimates, on the
    SCORBOT with encoders, a filtered velocity, noise, delay and events; and the compiled
    step is really the one the loop takes."""
    arm = robots.load("scorbot-er-v-plus")
    ctrl = LAWS[label](arm.perturbed(mass=0.8, inertia=0.8))
    sc = ab.Scenario(
        robot=arm, controller=ctrl, duration=1.0, seed=7,
        reference=tr.Quintic(q0=[0.0, 0.5, 1.2], qf=[1.0, 0.3, 1.0], T=1.0),
        sensors=ab.Sensors(velocity="filter", noise_q=2e-5, noise_qd=1e-4, delay=1),
        events=(
            TorqueStep(t=0.4, joint=2, torque=1.0), PowerFailure(t=0.6, samples=5),
            Payload(t=0.7, mass=0.3, com=(0.0, 0.0, 0.02)),
            EncoderFault(t=0.2, joint=0, duration=0.05, mode="dropped"),
        ),
    )  # fmt: skip
    st = ctrl.init_state(
        ab.controllers.SimContext(
            n=3,
            Ts=ctrl.Ts,
            q0=np.zeros(3),
            qd0=np.zeros(3),
            t=np.zeros(2),
            ref_q=np.zeros((2, 3)),
            ref_qd=np.zeros((2, 3)),
            ref_qdd=np.zeros((2, 3)),
        )  # fmt: skip
    )
    assert ctrl.compiled_step(st) is not None
    a, b = ab.simulate(sc), ab.simulate(sc, compiled=False)
    for s in SIGNALS:
        x, y = getattr(a, s).astype(float), getattr(b, s).astype(float)
        scale = max(1.0, float(np.max(np.abs(y))))
        np.testing.assert_allclose(x, y, rtol=1e-12, atol=1e-12 * scale, err_msg=s)
    assert float(np.ptp(a.q)) > 0.1  # the run does something
    sa, sb = a.controller_stats, b.controller_stats
    assert sa.keys() == sb.keys()
    np.testing.assert_allclose(sa["theta"], sb["theta"], rtol=1e-12, atol=1e-12)
    assert np.abs(sa["theta"][-1] - sa["theta0"]).max() > 1e-3  # the estimate moved
    assert sa["theta"].shape == (a.t.size, ctrl.theta0.size)


@pytest.mark.parametrize("label", list(LAWS))
@pytest.mark.parametrize("arm_name", ["planar-2link", "stanford"])
def test_compiled_step_is_the_python_step(label, arm_name):
    """``compiled_step(state).fn`` called directly on its own state gives bit for bit the
    commands of ``step`` on another state, and the same estimates and counters."""
    arm = robots.load(arm_name)
    ctrl = LAWS[label](arm.perturbed(mass=0.8))
    t, ys, rs, ctx = stream(arm.n, K=60)
    a, b = ctrl.init_state(ctx), ctrl.init_state(ctx)
    cs = ctrl.compiled_step(b)
    assert isinstance(cs, CompiledStep) and cs.state is b.memory
    table = reference_table(ctx.ref_q, ctx.ref_qd, ctx.ref_qdd)
    pad = np.concatenate([table, table[-1:]])
    yk = np.zeros(arm.n, MEASUREMENT)
    for k in range(t.size):
        ua = ctrl.step(a, float(t[k]), ys[k], rs[k])
        ub = np.full(arm.n, np.nan)
        yk["q"], yk["qd"], yk["qdd"] = ys[k].q, ys[k].qd, ys[k].qdd
        cs.fn(cs.params, cs.state, k, float(t[k]), ctrl.Ts, yk, ys[k].F, pad[k:], ub)
        np.testing.assert_array_equal(ua, ub)
    _same_stats(ctrl.stats(a), ctrl.stats(b))
    # and copy_state is independent of the state it copies
    c = ctrl.copy_state(a)
    ctrl.step(c, float(t[-1]), ys[-1], rs[-1])
    _same_stats(ctrl.stats(a), ctrl.stats(b))
