"""The compiled force laws: each law's command against its textbook equation written out
here with Pinocchio's kinematics and dynamics (``Robot.fk``, ``jacobian``,
``mass_matrix``, ``gravity``) at random states, the compiled whole run against the Python
path in contact, and the 0.2 parameter names refused by name."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

import armbench as ab
from armbench.control import Measurement, Reference, SimContext, get
from armbench.control.base import CompiledStep
from armbench.control.force import ForceSetpoint
from armbench.model import robots
from armbench.motion import trajectory as tr
from armbench.sim.environment import Environment, mass_spring_arm
from armbench.util.errors import ValidationError

FC = get("force-spring")
HYB = get("hybrid-force-position")
IMP = get("impedance")
PIMP = get("impedance-position")
AIMP = get("adaptive-impedance")
SCORBOT = robots.load("scorbot-er-v-plus")
CART = robots.load("cartesian-2")
L1, L2 = 0.8, 0.6
RR = robots.load("planar-2link", l1=L1, l2=L2)
TS = 1e-3
EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "hybrid-force-cartesian.toml"


def _states(arm, K, seed, q_scale=0.3, F_scale=20.0):
    """K random samples around a regular configuration: (q, qd, q_ref, qd_ref, qdd_ref, F)."""
    rng = np.random.default_rng(seed)
    n = arm.n
    base = np.clip(np.full(n, 0.4), arm.q_min, arm.q_max) + np.arange(n) * 0.3
    out = []
    for _ in range(K):
        q = base + q_scale * rng.uniform(-1, 1, n)
        out.append((q, rng.normal(size=n), q + 0.05 * rng.normal(size=n), rng.normal(size=n),
                    rng.normal(size=n), F_scale * rng.normal(size=3)))  # fmt: skip
    return out


def _run(ctrl, arm, states, q0=None):
    """The law's commands over ``states``, sample k at t = k Ts (one run state)."""
    n = arm.n
    K = len(states)
    z = np.zeros((K, n))
    q0 = states[0][0] if q0 is None else q0
    ctx = SimContext(n=n, Ts=TS, q0=q0, qd0=z[0], t=np.arange(K) * TS, ref_q=z, ref_qd=z,
                     ref_qdd=z)  # fmt: skip
    st = ctrl.init_state(ctx)
    assert isinstance(ctrl.compiled_step(st), CompiledStep)
    out = []
    for k, (q, qd, qr, qdr, qddr, F) in enumerate(states):
        y = Measurement(q, qd, np.zeros(n), F)
        out.append(ctrl.step(st, k * TS, y, Reference(qr, qdr, qddr, k=k)))
    return np.array(out), st


def _x(arm, q, axes):
    return arm.fk(q)[:3, 3][list(axes)]


def _J(arm, q, axes):
    return arm.jacobian(q)[:3][list(axes)]


# --------------------------------------------------------------------------- the equations


@pytest.mark.parametrize("law", ["8.82", "8.80"])
@pytest.mark.parametrize("mass", [None, 2.5])
def test_force_spring_command_is_eq_8_82_or_8_80(law, mass):
    d = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])
    ke, Kp_f, Kd_f = 5e3, 300.0, 25.0
    fd_steps = ForceSetpoint(((0.002, 4.0), (0.005, 12.0)))  # zero before 2 ms
    c = FC(model=SCORBOT, direction=d, ke=ke, Kp_f=Kp_f, Kd_f=Kd_f, mass=mass, law=law,
           f_d=fd_steps)  # fmt: skip
    states = _states(SCORBOT, 9, 1)
    u, _ = _run(c, SCORBOT, states)
    f_prev = None
    for k, (q, qd, _, _, _, F) in enumerate(states):
        J = SCORBOT.jacobian(q)[:3]
        M = SCORBOT.mass_matrix(q)
        m = 1.0 / (d @ J @ np.linalg.solve(M, J.T @ d)) if mass is None else mass
        fd = 0.0 if k < 2 else (4.0 if k < 5 else 12.0)
        f = -F @ d  # the force on the environment along d
        ef = fd - f
        if law == "8.82":  # f = m [ke^-1 Kp_f e_f - Kd_f x'] + f_d
            fc = m * (Kp_f / ke * ef - Kd_f * d @ (J @ qd)) + fd
        else:  # f = m ke^-1 [Kd_f e_f' + Kp_f e_f] + f_d, e_f' by backward difference
            rate = 0.0 if f_prev is None else -(f - f_prev) / TS
            fc = m / ke * (Kd_f * rate + Kp_f * ef) + fd
        f_prev = f
        tau = J.T @ d * fc + SCORBOT.gravity(q)
        np.testing.assert_allclose(u[k], tau, rtol=1e-10, atol=1e-10 * np.abs(tau).max())


@pytest.mark.parametrize("axes, C", [((0, 1, 2), (1, 0, 1)), ((0, 2), (0, 1))])
def test_hybrid_command_is_eq_8_83(axes, C):
    # (0, 1, 2) on the 3-joint arm: J square; (0, 2): Lambda of a 2 x 3 Jacobian
    C = np.array(C, float)
    m = len(axes)
    Kp, Kd = np.array([400.0, 300.0, 200.0])[:m], np.array([40.0, 35.0, 30.0])[:m]
    Kp_f, Ki_f, Kd_f, ke = np.array([200.0, 150.0, 120.0])[:m], 3e3, 30.0, 8e3
    fd_all = np.array([5.0, -3.0, 8.0])[:m]
    c = HYB(model=SCORBOT, axes=axes, C=C, Kp=Kp, Kd=Kd, Kp_f=Kp_f, Ki_f=Ki_f, Kd_f=Kd_f,
            ke=ke, f_d=ForceSetpoint(((0.0, fd_all.tolist()),)))  # fmt: skip
    states = _states(SCORBOT, 8, 2)
    u, st = _run(c, SCORBOT, states)
    integral = np.zeros(m)
    for k, (q, qd, qr, qdr, qddr, F) in enumerate(states):
        x, J = _x(SCORBOT, q, axes), _J(SCORBOT, q, axes)
        xr, Jr = _x(SCORBOT, qr, axes), _J(SCORBOT, qr, axes)
        a_x = Jr @ qddr + Kd * (Jr @ qdr - J @ qd) + Kp * (xr - x)
        ef = fd_all + F[list(axes)]  # f_d - f, f = -F
        integral += (1 - C) * ef * TS
        a_f = (Kp_f * ef + Ki_f * integral) / ke - Kd_f * (J @ qd)
        M = SCORBOT.mass_matrix(q)
        Lam = np.linalg.inv(J @ np.linalg.solve(M, J.T))
        tau = J.T @ (Lam @ (C * a_x + (1 - C) * a_f) + (1 - C) * fd_all) + SCORBOT.gravity(q)
        np.testing.assert_allclose(u[k], tau, rtol=1e-8, atol=1e-8 * np.abs(tau).max())
    np.testing.assert_allclose(c.stats(st)["force_error_integral"], integral, rtol=1e-12)


def test_impedance_command_is_eq_8_91_with_gravity():
    Kp, Kd = np.array([900.0, 700.0, 500.0]), np.array([40.0, 30.0, 20.0])
    c = IMP(model=SCORBOT, Kp=Kp, Kd=Kd)
    states = _states(SCORBOT, 6, 3)
    u, _ = _run(c, SCORBOT, states)
    ax = (0, 1, 2)
    for k, (q, qd, qr, qdr, _, _) in enumerate(states):
        J, Jr = _J(SCORBOT, q, ax), _J(SCORBOT, qr, ax)
        E, Ed = _x(SCORBOT, qr, ax) - _x(SCORBOT, q, ax), Jr @ qdr - J @ qd
        tau = J.T @ (Kp * E + Kd * Ed) + SCORBOT.gravity(q)
        np.testing.assert_allclose(u[k], tau, rtol=1e-10, atol=1e-10 * np.abs(tau).max())


def _ik_rr(x, q_prev):
    """The RR arm's closed-form inverse kinematics on the elbow branch of ``q_prev``."""
    c2 = (x @ x - L1 * L1 - L2 * L2) / (2 * L1 * L2)
    q2 = math.copysign(math.acos(c2), q_prev[1])
    q1 = math.atan2(x[1], x[0]) - math.atan2(L2 * math.sin(q2), L1 + L2 * math.cos(q2))
    q1 += 2 * math.pi * round((q_prev[0] - q1) / (2 * math.pi))
    return np.array([q1, q2])


def _rr_states(K, seed):
    # the filter is light (mass 0.02 kg) and the forces large, so x_c travels centimetres
    return _states(RR, K, seed, q_scale=0.1, F_scale=40.0)


def _inner_loop(q, qd, xc, xcd, qc, Kp, Kd):
    """q_c = ik(x_c), q_c' = J(q_c)^-1 x_c', tau = Kp (q_c - q) + Kd (q_c' - q') + G(q)."""
    qc = _ik_rr(xc, qc)
    qdc = np.linalg.solve(_J(RR, qc, (0, 1)), xcd)
    return qc, Kp * (qc - q) + Kd * (qdc - qd) + RR.gravity(q)


IMPEDANCE = dict(
    mass=0.02, damping=np.array([3.0, 2.0]), stiffness=np.array([400.0, 250.0]),
    Kp=np.array([300.0, 200.0]), Kd=np.array([20.0, 10.0]), ik_iterations=25,
)  # fmt: skip


def test_pure_impedance_command_is_eq_8_99_with_the_inner_position_loop():
    p = IMPEDANCE
    fd = np.array([6.0, -4.0])
    c = PIMP(model=RR, axes=(0, 1), f_d=fd.tolist(), **p)
    states = _rr_states(10, 4)
    u, _ = _run(c, RR, states)
    q0 = states[0][0]
    xc, xcd, qc = _x(RR, q0, (0, 1)), np.zeros(2), q0.copy()  # at rest where the tool is
    moved = 0.0
    for k, (q, qd, qr, _, _, F) in enumerate(states):
        qc, tau = _inner_loop(q, qd, xc, xcd, qc, p["Kp"], p["Kd"])
        np.testing.assert_allclose(u[k], tau, rtol=1e-7, atol=1e-7 * np.abs(tau).max())
        # m x_c'' + b x_c' + k (x_c - x_r) = f_d - f, one semi-implicit Euler period
        ef = fd + F[:2]
        acc = (ef - p["damping"] * xcd - p["stiffness"] * (xc - _x(RR, qr, (0, 1)))) / p["mass"]
        xcd = xcd + TS * acc
        xc = xc + TS * xcd
        moved = max(moved, np.linalg.norm(xc - _x(RR, q0, (0, 1))))
    assert moved > 0.01  # the inverse kinematics was exercised, not only its start


def test_adaptive_impedance_command_is_eqs_8_108_to_8_111():
    p = IMPEDANCE
    # gains sized so that every term moves x_r by about a millimetre
    ad = dict(force_axis=0, xe_hat=0.9, ke_hat=4e3, wp=1.5, wv=2e-3, a1=4e-3, a2=2e-5,
              b1=1e-6, b2=1e-8, c1=1e-10, c2=1e-12, Kp_f0=1e-4, Kd_f0=2e-7)  # fmt: skip
    steps = ((0.0, [6.0, 0.0]), (0.004, [10.0, 0.0]))  # a set-point step at 4 ms
    c = AIMP(model=RR, axes=(0, 1), f_d=ForceSetpoint(steps), **p, **ad)
    states = _rr_states(10, 5)
    u, st = _run(c, RR, states)
    q0 = states[0][0]
    xc, xcd, qc = _x(RR, q0, (0, 1)), np.zeros(2), q0.copy()
    k_a, ke_hat = p["stiffness"][0], ad["ke_hat"]
    fd0 = 6.0
    g0 = ad["xe_hat"] + fd0 / ke_hat + fd0 / k_a  # where the estimates put f_d
    I_q = I_qe = I_qr = 0.0
    for k, (q, qd, qr, _, _, F) in enumerate(states):
        qc, tau = _inner_loop(q, qd, xc, xcd, qc, p["Kp"], p["Kd"])
        np.testing.assert_allclose(u[k], tau, rtol=1e-7, atol=1e-7 * np.abs(tau).max())
        fd = 6.0 if k < 4 else 10.0
        ef = fd + F[0]
        rate = -ke_hat * (_J(RR, q, (0, 1)) @ qd)[0]  # e_f' ~ -k_e x'
        qw = ad["wp"] * ef + ad["wv"] * rate
        I_q, I_qe, I_qr = I_q + TS * qw, I_qe + TS * qw * ef, I_qr + TS * qw * rate
        g = g0 + ad["a1"] * I_q + ad["a2"] * qw + (fd - fd0) / ke_hat + (fd - fd0) / k_a
        Kp_f = ad["Kp_f0"] + ad["b1"] * I_qe + ad["b2"] * qw * ef
        Kd_f = ad["Kd_f0"] + ad["c1"] * I_qr + ad["c2"] * qw * rate
        x_r = _x(RR, qr, (0, 1))
        x_r[0] = g + Kp_f * ef + Kd_f * rate  # Eq. 8.108 on the force axis
        # m x_c'' + b x_c' + k (x_c - x_r) = -f
        acc = (F[:2] - p["damping"] * xcd - p["stiffness"] * (xc - x_r)) / p["mass"]
        xcd = xcd + TS * acc
        xc = xc + TS * xcd
    s = c.stats(st)
    assert s["g"] == pytest.approx(g0 + ad["a1"] * I_q, rel=1e-12)
    assert s["Kp_f"] == pytest.approx(ad["Kp_f0"] + ad["b1"] * I_qe, rel=1e-12)
    assert s["Kd_f"] == pytest.approx(ad["Kd_f0"] + ad["c1"] * I_qr, rel=1e-12)


# --------------------------------------------------------------------------- contact runs


def _slider(ctrl, duration):
    env = Environment(point=(0.0, 0, 0), normal=(-1, 0, 0), ke=1000.0)
    return ab.Scenario(
        robot=mass_spring_arm(1.0), controller=ctrl, reference=tr.Constant(np.array([0.0])),
        duration=duration, q0=np.array([-0.002]), sensors=ab.Sensors.ideal(), environment=env,
    )  # fmt: skip


def _cart(ctrl, duration, ref=None):
    wall = Environment(point=(0, 0.5, 0), normal=(0, -1, 0), ke=1e4, be=20.0)
    ref = tr.Constant(np.array([0.3, 0.5])) if ref is None else ref
    return ab.Scenario(
        robot=CART, controller=ctrl, reference=ref, duration=duration,
        q0=np.array([0.3, 0.495]), sensors=ab.Sensors.ideal(), environment=wall,
    )  # fmt: skip


def _rr_wall(ctrl, duration):
    env = Environment(point=(1.2, 0, 0), normal=(-1, 0, 0), ke=5e3, be=30.0)
    q_d = RR.ik(np.array([1.23, 0.6, 0.0]))
    q0 = RR.ik(np.array([1.19, 0.6, 0.0]))
    return ab.Scenario(robot=RR, controller=ctrl, reference=tr.Constant(q_d), duration=duration,
                       q0=q0, sensors=ab.Sensors.ideal(), environment=env)  # fmt: skip


def _example():
    from armbench.io.scenarios import load_file

    return load_file(EXAMPLE).scenarios[0]


STEPS = ForceSetpoint(((0.0, [0.0, 8.0]), (0.25, [0.0, 14.0])))
CONTACT = {
    "force-spring 8.82": lambda: _slider(
        FC(
            model=mass_spring_arm(1.0),
            ke=1000.0,
            Kp_f=600.0,
            Kd_f=30.0,
            f_d=ForceSetpoint(((0.0, 5.0), (0.2, 10.0))),
            Ts=2e-4,
        ),
        0.4,
    ),  # fmt: skip
    "force-spring 8.80": lambda: _slider(
        FC(
            model=mass_spring_arm(1.0),
            ke=1000.0,
            Kp_f=400.0,
            Kd_f=40.0,
            f_d=5.0,
            law="8.80",
            Ts=2e-4,
        ),
        0.4,
    ),  # fmt: skip
    "hybrid (example file)": _example,
    "impedance": lambda: _rr_wall(IMP(model=RR, Kp=2000.0, Kd=80.0, axes=(0, 1)), 0.5),
    "impedance-position": lambda: _cart(
        PIMP(model=CART, mass=1.0, damping=80.0, stiffness=1000.0, Kp=2e4, Kd=280.0, f_d=STEPS), 0.5
    ),  # fmt: skip
    "adaptive-impedance": lambda: _cart(
        AIMP(
            model=CART,
            mass=1.0,
            damping=80.0,
            stiffness=1000.0,
            Kp=2e4,
            Kd=280.0,
            f_d=STEPS,
            force_axis=1,
            xe_hat=0.49,
            ke_hat=5e3,
            a1=5e-3,
        ),
        0.5,
    ),  # fmt: skip
}


@pytest.mark.parametrize("case", sorted(CONTACT))
def test_compiled_contact_run_is_the_python_run(case):
    sc = CONTACT[case]()
    ctrl = sc.controller
    n = sc.robot.n
    z = np.zeros((2, n))
    ctx = SimContext(n=n, Ts=ctrl.Ts, q0=sc.q0, qd0=z[0], t=z[:, 0], ref_q=z, ref_qd=z, ref_qdd=z)
    assert ctrl.compiled_step(ctrl.init_state(ctx)) is not None  # the loop's compiled path
    a = ab.simulate(sc)
    b = ab.simulate(sc, compiled=False)
    F = -a.contact["F"]
    assert np.max(np.abs(F)) > 1.0  # it pushed on the wall
    for name in ("q", "qd", "command"):
        x, y = getattr(a, name), getattr(b, name)
        np.testing.assert_allclose(x, y, rtol=1e-12, atol=1e-12 * np.abs(y).max(), err_msg=name)
    np.testing.assert_allclose(a.contact["F"], b.contact["F"], rtol=1e-12, atol=1e-12 * F.max())
    assert a.controller_stats == b.controller_stats


def test_the_example_file_pushes_its_set_points():
    r = ab.simulate(_example())
    f = -r.contact["F"][:, 1]
    # 10 N until the set-point step at 2.5 s, 20 N after (the sensor is noisy and filtered)
    assert np.mean(f[(r.t > 1.5) & (r.t < 2.5)]) == pytest.approx(10.0, abs=0.1)
    assert np.mean(f[(r.t > 3.0) & (r.t < 3.5)]) == pytest.approx(20.0, abs=0.1)


# --------------------------------------------------------------------------- names of 0.2

RENAMED = [
    (FC, "Kp", "Kp_f"), (FC, "Kd", "Kd_f"),
    (HYB, "Kpf", "Kp_f"), (HYB, "Kif", "Ki_f"), (HYB, "Kvf", "Kd_f"),
    (PIMP, "M", "mass"), (PIMP, "B", "damping"), (PIMP, "K", "stiffness"),
    (PIMP, "Kq", "Kp"), (PIMP, "Dq", "Kd"),
    (AIMP, "Kq", "Kp"), (AIMP, "K", "stiffness"), (AIMP, "Kp0", "Kp_f0"), (AIMP, "Kd0", "Kd_f0"),
]  # fmt: skip


@pytest.mark.parametrize("cls, old, new", RENAMED)
def test_an_old_parameter_name_says_its_new_one(cls, old, new):
    with pytest.raises(ValidationError) as e:
        cls(model=CART, **{old: 1.0})
    assert e.value.field == old
    assert str(e.value) == f"{old}: renamed {new} in armbench 0.3"
    cls(model=CART, **{new: 1.0})  # the new name is taken


def test_an_old_name_in_a_scenario_file_says_its_new_one(tmp_path):
    from armbench.io.scenarios import load_file

    text = EXAMPLE.read_text()
    in_gains = text.replace("Kp_f = 400.0", "Kpf = 400.0")
    beside_name = text.replace('label = "hybrid', 'Kvf = 40.0\nlabel = "hybrid')  # not in gains
    for body, field, new in ((in_gains, "controllers[0].gains.Kpf", "Kp_f"),
                             (beside_name, "controllers[0].Kvf", "Kd_f")):  # fmt: skip
        assert body != text
        bad = tmp_path / "old.toml"
        bad.write_text(body)
        with pytest.raises(ValidationError) as e:
            load_file(bad)
        assert e.value.field == field
        assert str(e.value) == f"{field}: renamed {new} in armbench 0.3"
