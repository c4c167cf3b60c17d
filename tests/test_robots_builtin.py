"""The built-in arms load and match their sources' numbers and closed forms."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from armbench.model import robots
from armbench.model.robots import onelink, planar2, puma560, scorbot, stanford
from armbench.util.errors import UnreachableError, ValidationError

EXPECTED = {
    "scorbot-er-v-plus": "RRR",
    "planar-2link": "RR",
    "stanford": "RRP",
    "puma560": "RRRRRR",
    "one-link": "R",
    "cartesian-2": "PP",
}


def kinds(robot: robots.Robot) -> str:
    return "".join("R" if t == "revolute" else "P" for t in robot.joint_types)


def test_every_builtin_loads_and_is_sane() -> None:
    assert sorted(robots.names()) == sorted(EXPECTED)
    rng = np.random.default_rng(7)
    for name in robots.names():
        robot = robots.load(name)
        assert robot.name == name
        assert kinds(robot) == EXPECTED[name]
        assert robot.n == len(EXPECTED[name])
        assert all(lk.mass > 0 for lk in robot.links)
        assert np.all(robot.q_min < robot.q_max)
        assert robot.doc.strip(), f"{name} has no source documentation"
        q = rng.uniform(np.maximum(robot.q_min, -3), np.minimum(robot.q_max, 3))
        M = robot.mass_matrix(q)
        assert np.linalg.eigvalsh(M)[0] > 0
        assert np.all(np.isfinite(robot.gravity(q)))
        d = robots.describe(robot)
        assert d["n"] == robot.n and len(d["links"]) == robot.n
        # a fresh, independent object each time
        assert robots.load(name) is not robot


def test_unknown_name_lists_builtins() -> None:
    with pytest.raises(ValidationError) as ei:
        robots.load("puma-570")
    assert ei.value.field == "robot"
    msg = str(ei.value)
    assert "puma-570" in msg
    for name in EXPECTED:
        assert name in msg


def test_base_joint_carries_no_gravity() -> None:
    rng = np.random.default_rng(3)
    for name in ("scorbot-er-v-plus", "puma560", "stanford"):
        robot = robots.load(name)
        for _ in range(10):
            q = rng.uniform(robot.q_min, robot.q_max)
            g = robot.gravity(q)
            assert abs(g[0]) < 1e-12, name
            assert np.abs(g[1:]).max() > 1e-3, name


def test_scorbot_table1_numbers() -> None:
    r = robots.load("scorbot-er-v-plus")
    np.testing.assert_allclose([lk.mass for lk in r.links], [7.1402, 2.2483, 1.957])
    np.testing.assert_allclose(r.Fv, 0.025)
    q = np.array([0.2, 0.5, 0.9])
    np.testing.assert_allclose(r.fk(q)[:3, 3], scorbot.fk_position(q), atol=1e-12)


def test_planar_defaults_match_thesis() -> None:
    r = robots.load("planar-2link")
    # thesis Eq. II.27 with m1 = m2 = 1 kg, l1 = l2 = 1 m, point masses, at q = 0:
    # M11 = m1 l1^2 + m2 (l1^2 + l2^2 + 2 l1 l2) = 5, M12 = m2 (l2^2 + l1 l2) = 2, M22 = 1
    np.testing.assert_allclose(r.mass_matrix(np.zeros(2)), [[5.0, 2.0], [2.0, 1.0]], atol=1e-12)
    np.testing.assert_allclose(r.gravity(np.zeros(2)), [3 * 9.81, 9.81], atol=1e-12)
    np.testing.assert_allclose(r.gravity(np.array([math.pi / 2, 0.0])), [0.0, 0.0], atol=1e-12)
    rng = np.random.default_rng(5)
    for _ in range(5):
        q, qd = rng.uniform(-3, 3, 2), rng.uniform(-2, 2, 2)
        M, Cqd, G = planar2.thesis_dynamics(q, qd)
        np.testing.assert_allclose(r.mass_matrix(q), M, atol=1e-10)
        np.testing.assert_allclose(r.coriolis(q, qd) @ qd, Cqd, atol=1e-10)
        np.testing.assert_allclose(r.gravity(q), G, atol=1e-10)
    # tool at the link-2 mass point, Eq. II.2 with l12 = l1
    q = np.array([0.3, -1.1])
    x = math.cos(q[0]) + math.cos(q[0] + q[1])
    y = math.sin(q[0]) + math.sin(q[0] + q[1])
    np.testing.assert_allclose(r.fk(q)[:3, 3], [x, y, 0.0], atol=1e-12)


def test_one_link_matches_example_8_4() -> None:
    r = robots.load("one-link")
    m, mL, ll, B, g = onelink.M_LINK, onelink.M_LOAD, onelink.LENGTH, onelink.B, onelink.G0
    assert (m, mL, ll, B, g) == (1.0, 1.0, 1.0, 0.1, 9.8)
    inertia = (m / 3 + mL) * ll**2  # Eq. 8.144
    for th in (-1.0, 0.0, 0.4, 2.0):
        q = np.array([th])
        assert r.mass_matrix(q)[0, 0] == pytest.approx(inertia, abs=1e-12)
        grav = (m / 2 + mL) * g * ll * math.cos(th)
        assert r.gravity(q)[0] == pytest.approx(grav, abs=1e-12)
        qd, qdd = np.array([0.7]), np.array([-1.3])
        # tau = I qdd + B qd + (m/2 + m_L) g l cos(theta) (Eq. 8.142, no Coulomb term)
        tau = r.inverse_dynamics(q, qd, qdd)[0]
        assert tau == pytest.approx(inertia * -1.3 + B * 0.7 + grav, abs=1e-12)
    assert onelink.textbook_dynamics(0.0) == pytest.approx((4 / 3, 14.7))
    heavier = onelink.build(m=2.0, m_load=0.5, l=0.8)
    assert heavier.mass_matrix(np.zeros(1))[0, 0] == pytest.approx((2 / 3 + 0.5) * 0.64)


def test_cartesian2_is_decoupled() -> None:
    r = robots.load("cartesian-2")
    q, qd = np.array([0.3, 0.7]), np.array([0.5, -0.2])
    np.testing.assert_allclose(r.mass_matrix(q), np.diag([2.0, 1.0]), atol=1e-12)
    np.testing.assert_allclose(r.coriolis(q, qd), 0.0, atol=1e-12)
    np.testing.assert_allclose(r.gravity(q), 0.0, atol=1e-12)
    np.testing.assert_allclose(r.fk(q)[:3, 3], [0.3, 0.7, 0.0], atol=1e-12)
    np.testing.assert_allclose(r.ik(np.array([0.3, 0.7, 0.0])), q)
    with pytest.raises(UnreachableError, match=r"\(1\.5, 0\.2, 0\).*x in \[0, 1\] m"):
        r.ik(np.array([1.5, 0.2, 0.0]))
    vertical = robots.load("cartesian-2", gravity_axis="y")
    np.testing.assert_allclose(vertical.gravity(q), [0.0, 9.81], atol=1e-12)


def test_stanford_appendix_numbers() -> None:
    r = robots.load("stanford")
    np.testing.assert_allclose([lk.mass for lk in r.links], [9.29, 5.01, 4.25])
    acts = r.actuators
    np.testing.assert_allclose([a.gear_ratio for a in acts], [100.0, 100.0, 82.9])
    np.testing.assert_allclose([a.motor.Kt for a in acts], [4.3e-2, 1.02e-1, 2.83e-2])
    np.testing.assert_allclose([a.motor.Jm for a in acts], [5.65e-5, 2.33e-4, 2.05e-5])
    np.testing.assert_allclose(r.reflected_inertia, [0.565, 2.33, 82.9**2 * 2.05e-5])
    # the boom (joint 3) carries the weight of link 3 along its axis: m3 g cos(q2)
    rng = np.random.default_rng(11)
    for _ in range(5):
        q = rng.uniform(r.q_min, r.q_max)
        assert r.gravity(q)[2] == pytest.approx(4.25 * 9.81 * math.cos(q[1]), abs=1e-10)
    # wrist centre at q = 0: d1 + d3 up, d2 sideways (AIM-177 geometry)
    T = r.fk(np.array([0.0, 0.0, 0.5]))
    np.testing.assert_allclose(T[:3, 3], [0.0, stanford.D2, stanford.D1 + 0.5], atol=1e-12)


def test_puma560_matches_published_model() -> None:
    r = robots.load("puma560")
    qz = np.zeros(6)
    # Corke's Robotics Toolbox, p560 at qz: fkine translation and gravload
    np.testing.assert_allclose(r.fk(qz)[:3, 3], [0.4521, -0.15005, 0.4318], atol=1e-12)
    np.testing.assert_allclose(r.gravity(qz), [0.0, 37.4837, 0.2489, 0.0, 0.0, 0.0], atol=5e-5)
    np.testing.assert_allclose([lk.mass for lk in r.links][1:], [17.4, 4.8, 0.82, 0.34, 0.09])
    assert r.links[0].inertia[2, 2] == pytest.approx(0.35)  # joint frame: z is the axis
    G = np.array(puma560.GEAR)
    np.testing.assert_allclose(r.reflected_inertia, G**2 * np.array(puma560.JM))
    np.testing.assert_allclose(r.Fv, G**2 * np.array(puma560.B_MOTOR))
    np.testing.assert_allclose(r.Fc_pos[0], 62.6111 * 0.395)
    np.testing.assert_allclose(r.Fc_neg[0], 62.6111 * 0.435)
    # m1 is a free choice: it must not change any joint torque
    q = np.array([0.3, -0.5, 0.8, 0.1, 0.7, -0.2])
    other = r._rebuild(links=[replace(r.links[0], mass=1.0), *r.links[1:]])
    np.testing.assert_allclose(other.mass_matrix(q), r.mass_matrix(q), atol=1e-12)
    np.testing.assert_allclose(other.gravity(q), r.gravity(q), atol=1e-12)
    raised = robots.load("puma560", base_height=0.672)
    np.testing.assert_allclose(raised.fk(qz)[:3, 3], [0.4521, -0.15005, 0.4318 + 0.672])


def test_builtin_options_are_validated() -> None:
    with pytest.raises(ValidationError) as ei:
        robots.load("cartesian-2", m=(1.0, 2.0, 3.0))
    assert ei.value.field == "m"
    with pytest.raises(ValidationError) as ei:
        robots.load("cartesian-2", m=-1.0)
    assert ei.value.field == "links[0].mass"
    with pytest.raises(ValidationError) as ei:
        robots.load("planar-2link", l2=0.0)
    assert ei.value.field == "l2"
    with pytest.raises(ValidationError) as ei:
        robots.load("planar-2link", I1=-0.1)
    assert ei.value.field == "I1"
    with pytest.raises(ValidationError) as ei:
        robots.load("one-link", l=-1.0)
    assert ei.value.field == "l"
    r = robots.load("planar-2link", fv=(0.3, 0.1))
    np.testing.assert_allclose(r.Fv, [0.3, 0.1])
    with pytest.raises(ValidationError) as ei:
        robots.load("planar-2link").ik(np.array([1.0, 0.5, 0.0]), branch="left")
    assert ei.value.field == "branch"
