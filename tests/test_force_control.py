"""The force and interaction laws against their closed forms (textbook Eqs. 8.72-8.111,
Example 8.5), and the steady contact force against MuJoCo's soft contact."""

from __future__ import annotations

import math

import numpy as np
import pytest

import armbench as ab
from armbench.control import Measurement, Reference, SimContext, get
from armbench.control.force import ForceSetpoint, PureImpedance
from armbench.model import robots
from armbench.motion import trajectory as tr
from armbench.sim.environment import Environment, mass_spring_arm
from armbench.util.errors import ValidationError

FC = get("force-spring")
HYB = get("hybrid-force-position")
IMP = get("impedance")
PIMP = get("impedance-position")
AIMP = get("adaptive-impedance")
CART = robots.load("cartesian-2")
WALL_Y = Environment(point=(0, 0.5, 0), normal=(0, -1, 0), ke=1e4, be=20.0)


def _second_order_step(t, wn, zeta, f_d):
    """Unit-step response of s^2 + 2 zeta wn s + wn^2 (underdamped), times f_d."""
    wd = wn * math.sqrt(1 - zeta * zeta)
    e = np.exp(-zeta * wn * t)
    return f_d * (1 - e * (np.cos(wd * t) + zeta / math.sqrt(1 - zeta * zeta) * np.sin(wd * t)))


def _slider(ctrl, env, duration, q0=0.0, Ts=None, **kw):
    arm = mass_spring_arm(1.0)
    return ab.Scenario(
        robot=arm, controller=ctrl, reference=tr.Constant(np.array([0.0])), duration=duration,
        q0=np.array([q0]), sensors=ab.Sensors.ideal(), environment=env, Ts=Ts, **kw,
    )  # fmt: skip


def test_force_step_of_the_mass_against_a_spring_is_the_analytic_second_order():
    # Eq. 8.82 on the exact model: f'' + Kd_f f' + (Kp_f + ke/m) f = (Kp_f + ke/m) f_d
    ke, Kp, m = 1000.0, 600.0, 1.0
    wn = math.sqrt(Kp + ke / m)
    zeta = 0.4
    env = Environment(point=(0.0, 0, 0), normal=(-1, 0, 0), ke=ke)
    c = FC(model=mass_spring_arm(m), direction=(1, 0, 0), ke=ke, Kp_f=Kp, Kd_f=2 * zeta * wn,
           f_d=10.0, Ts=1e-4)  # fmt: skip
    r = ab.simulate(_slider(c, env, 0.6))
    f = -r.contact["F"][:, 0]
    # sampled at 0.1 ms with the command held: the continuous response to ~0.1 %
    np.testing.assert_allclose(f, _second_order_step(r.t, wn, zeta, 10.0), atol=0.02)
    peak = 10.0 * (1 + math.exp(-zeta * math.pi / math.sqrt(1 - zeta**2)))
    assert f.max() == pytest.approx(peak, rel=2e-3)  # the overshoot of zeta = 0.4
    assert f[-1] == pytest.approx(10.0, abs=1e-3)  # no steady-state error


def test_force_control_8_80_and_a_set_point_step_reach_the_force():
    ke = 1000.0
    env = Environment(point=(0.0, 0, 0), normal=(-1, 0, 0), ke=ke)
    fd = ForceSetpoint(((0.0, 5.0), (0.5, 15.0)))
    c = FC(model=mass_spring_arm(1.0), direction=(1, 0, 0), ke=ke, Kp_f=400.0, Kd_f=40.0, f_d=fd,
           law="8.80", Ts=2e-4)  # fmt: skip
    r = ab.simulate(_slider(c, env, 1.0))
    f = -r.contact["F"][:, 0]
    i = np.searchsorted(r.t, 0.499)
    assert f[i] == pytest.approx(5.0, rel=1e-3) and f[-1] == pytest.approx(15.0, rel=1e-3)


def test_force_control_with_a_misjudged_stiffness_keeps_the_closed_form_steady_state():
    # ke assumed 2x: f'' + Kd_f f' + (ke/m)(1 + m Kp_f / ke_hat) f = (same) f_d, still f -> f_d,
    # and a constant disturbance d on the mass leaves f_d - f = d (ke/m)/(Kp_f + ke/m) (ke exact)
    ke = 1000.0
    env = Environment(point=(0.0, 0, 0), normal=(-1, 0, 0), ke=ke)
    c = FC(model=mass_spring_arm(1.0), direction=(1, 0, 0), ke=ke, Kp_f=600.0, Kd_f=50.0, f_d=10.0,
           Ts=2e-4)  # fmt: skip
    dist = ab.events.TorqueStep(t=0.0, joint=0, torque=-2.0)  # pulls the mass off the wall
    r = ab.simulate(_slider(c, env, 1.0, events=(dist,)))
    f = -r.contact["F"][-1, 0]
    assert 10.0 - f == pytest.approx(2.0 * (ke / 1.0) / (600.0 + ke), rel=1e-3)


def test_impedance_law_is_example_8_5():
    # Example 8.5 (Eqs. 8.151-8.152): the RR arm, no gravity loading
    l1, l2 = 0.8, 0.6
    arm = robots.load("planar-2link", l1=l1, l2=l2, g=0.0)
    Kp, Kd = np.array([300.0, 500.0]), np.array([20.0, 30.0])
    c = IMP(model=arm, Kp=Kp, Kd=Kd, axes=(0, 1), gravity=False)
    z = np.zeros((2, 2))
    ctx = SimContext(n=2, Ts=1e-3, q0=z[0], qd0=z[0], t=z[0], ref_q=z, ref_qd=z, ref_qdd=z)
    st = c.init_state(ctx)
    rng = np.random.default_rng(0)
    for _ in range(10):
        q, qd = rng.uniform(-2, 2, 2), rng.normal(size=2)
        qr, qdr = q + rng.normal(scale=0.1, size=2), rng.normal(size=2)
        u = c.step(st, 0.0, Measurement(q, qd, np.zeros(2)), Reference(qr, qdr, np.zeros(2)))

        def fk(a):
            return np.array([l1 * math.cos(a[0]) + l2 * math.cos(a[0] + a[1]),
                             l1 * math.sin(a[0]) + l2 * math.sin(a[0] + a[1])])  # fmt: skip

        def jac(a):
            s1, c1 = math.sin(a[0]), math.cos(a[0])
            s12, c12 = math.sin(a[0] + a[1]), math.cos(a[0] + a[1])
            return np.array([[-l1 * s1 - l2 * s12, -l2 * s12], [l1 * c1 + l2 * c12, l2 * c12]])

        e, ed = fk(qr) - fk(q), jac(qr) @ qdr - jac(q) @ qd
        s1, c1 = math.sin(q[0]), math.cos(q[0])
        s12, c12 = math.sin(q[0] + q[1]), math.cos(q[0] + q[1])
        w1, w2 = Kp[0] * e[0] + Kd[0] * ed[0], Kp[1] * e[1] + Kd[1] * ed[1]
        tau1 = -(l1 * s1 + l2 * s12) * w1 + (l1 * c1 + l2 * c12) * w2  # Eq. 8.151
        tau2 = -l2 * s12 * w1 + l2 * c12 * w2  # Eq. 8.152
        np.testing.assert_allclose(u, [tau1, tau2], rtol=1e-12, atol=1e-12)


def test_impedance_against_a_wall_settles_at_the_equivalent_stiffness():
    # RR arm (gravity compensated) pushing a wall x = 1.2 (normal -x) towards x_d = 1.23
    arm = robots.load("planar-2link")
    Kp = 2000.0
    env = Environment(point=(1.2, 0, 0), normal=(-1, 0, 0), ke=5e3, be=30.0)
    q_d = arm.ik(np.array([1.23, 0.6, 0.0]))
    q0 = arm.ik(np.array([1.15, 0.6, 0.0]))
    c = IMP(model=arm, Kp=Kp, Kd=80.0, axes=(0, 1))
    sc = ab.Scenario(robot=arm, controller=c, reference=tr.Constant(q_d), duration=2.0, q0=q0,
                     sensors=ab.Sensors.ideal(), environment=env)  # fmt: skip
    r = ab.simulate(sc)
    k_eq = Kp * 5e3 / (Kp + 5e3)  # the form of Eq. 8.105
    assert -r.contact["F"][-1, 0] == pytest.approx(k_eq * (1.23 - 1.2), rel=1e-3)


def test_pure_impedance_steady_state_force_error_is_eq_8_107():
    # Cartesian arm, force along y into a wall at y = 0.5; the inner joint PD's Kp gives the
    # residual eps = f / Kp, so e_ss = k_eq (f_d / ke + x_e - x_r + eps) (Eqs. 8.104-8.107)
    for k, x_r, Kp in ((1000.0, 0.5, 2e4), (400.0, 0.505, 5e3), (2500.0, 0.498, 1e5)):
        c = PIMP(model=CART, mass=1.0, damping=80.0, stiffness=k, Kp=Kp, Kd=2 * math.sqrt(Kp),
                 f_d=(0.0, 10.0))  # fmt: skip
        sc = ab.Scenario(robot=CART, controller=c, reference=tr.Constant(np.array([0.3, x_r])),
                         duration=2.0, q0=np.array([0.3, 0.49]), sensors=ab.Sensors.ideal(),
                         environment=WALL_Y)  # fmt: skip
        r = ab.simulate(sc)
        f = -r.contact["F"][-1, 1]
        e_ss = PureImpedance.steady_state_error(10.0, k, 1e4, 0.5, x_r, eps=f / Kp)
        assert 10.0 - f == pytest.approx(e_ss, rel=1e-6, abs=1e-9), (k, x_r)
        # and solved for f: f = (f_d + k (x_r - x_e)) / (1 + k / ke + k / Kp)
        assert f == pytest.approx((10.0 + k * (x_r - 0.5)) / (1 + k / 1e4 + k / Kp), rel=1e-6)


def _hybrid_cartesian():
    c = HYB(model=CART, C=(1, 0), Kp=400.0, Kd=40.0, Kp_f=400.0, Kd_f=40.0, ke=1e4,
            f_d=(0.0, 10.0))  # fmt: skip
    ref = tr.Quintic(np.array([0.2, 0.5]), np.array([0.6, 0.5]), 2.0)
    return ab.Scenario(robot=CART, controller=c, reference=ref, duration=3.0,
                       q0=np.array([0.2, 0.499]), sensors=ab.Sensors.ideal(),
                       environment=WALL_Y)  # fmt: skip


def test_hybrid_tracks_position_along_the_surface_and_force_across_it():
    r = ab.simulate(_hybrid_cartesian())
    f = -r.contact["F"][:, 1]
    after = r.t >= 0.5
    assert np.all(r.contact["depth"][after] > 0)  # stays on the surface while sliding
    assert np.max(np.abs(r.q[:, 0] - r.q_ref[:, 0])) < 1e-4  # x follows the quintic
    assert np.max(np.abs(f[after] - 10.0)) < 0.05  # y pushes 10 N throughout the motion
    # Lambda = diag(2m, m): in the force direction the closed loop is
    # f'' + Kd_f f' + (ke/m)(1 + m Kp_f / ke) f = (...) f_d, so f -> f_d exactly
    assert f[-1] == pytest.approx(10.0, abs=1e-6)


def test_hybrid_on_the_rr_arm_against_a_wall():
    arm = robots.load("planar-2link")
    env = Environment(point=(1.2, 0, 0), normal=(-1, 0, 0), ke=1e4, be=30.0)
    # position along y (the wall), force along x into it; reference: a line on the wall
    y0, y1 = 0.3, 0.8
    q_a, q_b = arm.ik(np.array([1.2, y0, 0.0])), arm.ik(np.array([1.2, y1, 0.0]))
    ref = tr.Quintic(q_a, q_b, 2.0)  # only its y is position-controlled
    c = HYB(model=arm, C=(0, 1), Kp=400.0, Kd=40.0, Kp_f=300.0, Ki_f=3e4, Kd_f=40.0, ke=1e4,
            f_d=(15.0, 0.0))  # fmt: skip
    q0 = arm.ik(np.array([1.195, y0, 0.0]))
    sc = ab.Scenario(robot=arm, controller=c, reference=ref, duration=3.0, q0=q0,
                     sensors=ab.Sensors.ideal(), environment=env)  # fmt: skip
    r = ab.simulate(sc)
    f = -r.contact["F"][:, 0]
    assert f[-1] == pytest.approx(15.0, rel=1e-3)
    assert r.contact["x"][-1, 1] == pytest.approx(y1, abs=1e-3)
    assert np.all(np.abs(f[r.t > 0.8] - 15.0) < 0.2)
    y_ref = np.array([arm.fk(q)[1, 3] for q in r.q_ref])
    assert np.max(np.abs(r.contact["x"][:, 1] - y_ref)) < 5e-3  # y along the wall


@pytest.mark.parametrize("xe_err, ke_err", [(-0.5, -0.5), (-0.5, 0.5), (0.5, -0.5), (0.5, 0.5)])
def test_adaptive_impedance_drives_the_force_error_to_zero(xe_err, ke_err):
    # the wall at y = 0.5, the tool starts 10 cm away; x_e misjudged by +-50 % of that
    # distance, ke by +-50 %: the fixed scheme keeps e_ss of Eq. 8.107, the adaptive one
    # drives e_f to zero
    y0, xe, ke, fd, k, Kp = 0.4, 0.5, 1e4, 10.0, 1000.0, 2e4
    xe_hat, ke_hat = xe + xe_err * (xe - y0), ke * (1 + ke_err)
    common = dict(model=CART, mass=1.0, damping=80.0, stiffness=k, Kp=Kp, Kd=2 * math.sqrt(Kp),
                  f_d=(0.0, fd))  # fmt: skip
    env = Environment(point=(0, xe, 0), normal=(0, -1, 0), ke=ke, be=20.0)
    ad = AIMP(**common, force_axis=1, xe_hat=xe_hat, ke_hat=ke_hat, wp=1.0, a1=5e-3)
    g0 = xe_hat + fd / ke_hat + fd / k  # where the estimates put the reference
    kw = dict(robot=CART, duration=4.0, q0=np.array([0.3, y0]), sensors=ab.Sensors.ideal(),
              environment=env)  # fmt: skip
    r = ab.simulate(ab.Scenario(controller=ad, reference=tr.Constant(np.array([0.3, g0])), **kw))
    f = -r.contact["F"][:, 1]
    assert abs(fd - f[-1]) < 1e-3 * fd
    # the same reference without adaptation: the pure impedance scheme's impedance filter
    # on -f with x_r = g0 is the e_f-driven one with x_r = g0 - f_d / k (Eq. 8.107)
    fixed = PIMP(**common)
    x_r = g0 - fd / k
    rf = ab.simulate(
        ab.Scenario(controller=fixed, reference=tr.Constant(np.array([0.3, x_r])), **kw)
    )
    f_fixed = -rf.contact["F"][-1, 1]
    e_ss = PureImpedance.steady_state_error(fd, k, ke, xe, x_r, eps=f_fixed / Kp)
    # in contact Eq. 8.107; a force it predicts below zero means the tool never gets there
    expect = max(fd - e_ss, 0.0)
    assert f_fixed == pytest.approx(expect, rel=1e-4, abs=1e-9)
    assert abs(fd - f_fixed) > 0.5  # the misjudged environment costs the fixed scheme > 5 %


def test_force_laws_refuse_bad_descriptions_by_field():
    with pytest.raises(ValidationError) as e:
        HYB(model=CART, C=(1, 0.5))
    assert e.value.field == "C"
    with pytest.raises(ValidationError) as e:
        PIMP(model=CART, mass=0.0)
    assert e.value.field == "mass"
    with pytest.raises(ValidationError) as e:
        AIMP(model=CART, force_axis=5)
    assert e.value.field == "force_axis"
    with pytest.raises(ValidationError) as e:
        IMP(model=CART, axes=(0, 0))
    assert e.value.field == "axes"
    with pytest.raises(ValidationError) as e:
        FC(model=CART, direction=(0, 0, 0))
    assert e.value.field == "direction"
    with pytest.raises(ValidationError) as e:
        ForceSetpoint(((1.0, 2.0), (0.5, 1.0)))
    assert e.value.field == "f_d"


# --------------------------------------------------------------------------- MuJoCo


def _mujoco_push(m, ke, xe, Kp, Kd, x_d, x0, T, r=0.01, d=0.9):
    """The same PD push of a slider into a wall in MuJoCo: a plane geom and a sphere at
    the block, frictionless (condim 1), direct solref (-S, -B). MuJoCo's soft contact at
    rest carries f = m_eff d k_ref r / (1 - d) with k_ref = S / d for a direct solref and
    a constant impedance d (solimp d, d): S = ke (1 - d) / m_eff gives the stiffness ke."""
    mujoco = pytest.importorskip("mujoco", reason="mujoco (a test dependency) is not installed")
    S = ke * (1 - d) / m
    xml = f"""<mujoco><option timestep="0.001" integrator="RK4" gravity="0 0 0"/>
    <default><geom condim="1" solref="{-S} {-2 * math.sqrt(S)}" solimp="{d} {d} 0.001 0.5 2"/>
    </default><worldbody>
    <geom name="wall" type="plane" pos="{xe + r} 0 0" zaxis="-1 0 0" size="1 1 0.1"/>
    <body name="block"><joint name="x" type="slide" axis="1 0 0"/>
    <geom type="sphere" size="{r}" mass="{m}"/></body></worldbody></mujoco>"""
    M = mujoco.MjModel.from_xml_string(xml)
    D = mujoco.MjData(M)
    D.qpos[0] = x0
    for _ in range(int(round(T / M.opt.timestep))):
        D.qfrc_applied[0] = Kp * (x_d - D.qpos[0]) - Kd * D.qvel[0]
        mujoco.mj_step(M, D)
    f6 = np.zeros(6)
    assert D.ncon == 1
    mujoco.mj_contactForce(M, D, 0, f6)
    return float(f6[0])


@pytest.mark.parametrize("ke", [3e3, 1e4, 3e4])
def test_steady_contact_force_agrees_with_mujoco(ke):
    # a stiff position loop (Kp = 20 ke) makes the force carry the wall's stiffness:
    # f = Kp ke / (Kp + ke) (x_d - x_e), 95 % of its sensitivity to ke
    m, xe, x_d, x0, T = 1.0, 0.0, 1e-3, -0.01, 3.0
    Kp = 20 * ke
    Kd = 2 * math.sqrt(Kp * m)
    c = get("pd")(Kp=Kp, Kd=Kd)
    env = Environment(point=(xe, 0, 0), normal=(-1, 0, 0), ke=ke, be=2 * math.sqrt(ke * m))
    sc = ab.Scenario(robot=mass_spring_arm(m), controller=c,
                     reference=tr.Constant(np.array([x_d])), duration=T, q0=np.array([x0]),
                     sensors=ab.Sensors.ideal(), environment=env)  # fmt: skip
    ours = -ab.simulate(sc).contact["F"][-1, 0]
    theirs = _mujoco_push(m, ke, xe, Kp, Kd, x_d, x0, T)
    assert ours == pytest.approx(theirs, rel=0.05)
    assert ours == pytest.approx(Kp * ke / (Kp + ke) * (x_d - xe), rel=1e-6)
