"""Tests of armbench.model.robot (dynamics, kinematics, IK, URDF, validation) against closed
forms, finite differences, energy conservation, MuJoCo and Pinocchio's own URDF models."""

from __future__ import annotations

import importlib.metadata
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from scipy.integrate import solve_ivp

from armbench.model import robots
from armbench.model.actuators import Actuator, DCMotor
from armbench.model.robot import DH, Link, Robot
from armbench.model.robots import planar2, scorbot
from armbench.util.errors import UnreachableError, ValidationError

RNG_SEED = 20240611


@pytest.fixture(scope="module")
def scorbot_arm() -> Robot:
    return robots.load("scorbot-er-v-plus")


@pytest.fixture(scope="module")
def puma() -> Robot:
    return robots.load("puma560")


@pytest.fixture(scope="module")
def planar() -> Robot:
    return robots.load("planar-2link")


@pytest.fixture(scope="module")
def stanford() -> Robot:
    return robots.load("stanford")


@pytest.fixture(scope="module")
def arms(scorbot_arm: Robot, puma: Robot, planar: Robot, stanford: Robot) -> list[Robot]:
    return [scorbot_arm, puma, planar, stanford]


def rand_state(robot: Robot, rng: np.random.Generator) -> tuple[np.ndarray, ...]:
    lo = np.maximum(robot.q_min, -math.pi)
    hi = np.minimum(robot.q_max, math.pi)
    q = rng.uniform(lo, hi)
    qd = rng.uniform(-2.0, 2.0, robot.n)
    qdd = rng.uniform(-5.0, 5.0, robot.n)
    return q, qd, qdd


def frictionless(robot: Robot) -> Robot:
    links = [replace(lk, Fv=0.0, Fc_pos=0.0, Fc_neg=0.0) for lk in robot.links]
    return robot._rebuild(links=links, name=robot.name + " (frictionless)")


# --------------------------------------------------------------------------- dynamics


PLANAR_VARIANTS = [
    {},  # the thesis's simulation model: point masses at the link ends
    dict(m1=2.3, m2=0.7, l1=0.4, l2=0.6, a1=0.25, I1=0.05, I2=0.02, g=9.80665),
]


@pytest.mark.parametrize("params", PLANAR_VARIANTS)
def test_planar_matches_thesis_closed_form(params: dict) -> None:
    robot = planar2.build(**params)
    rng = np.random.default_rng(RNG_SEED)
    for _ in range(20):
        q, qd, qdd = rand_state(robot, rng)
        M, Cqd, G = planar2.thesis_dynamics(q, qd, **params)
        np.testing.assert_allclose(robot.mass_matrix(q), M, atol=1e-10, rtol=0)
        np.testing.assert_allclose(robot.coriolis(q, qd) @ qd, Cqd, atol=1e-10, rtol=0)
        np.testing.assert_allclose(robot.gravity(q), G, atol=1e-10, rtol=0)
        np.testing.assert_allclose(
            robot.inverse_dynamics(q, qd, qdd), M @ qdd + Cqd + G, atol=1e-10, rtol=0
        )


def test_mass_matrix_symmetric_positive_definite(arms: list[Robot]) -> None:
    rng = np.random.default_rng(RNG_SEED)
    for robot in arms:
        for _ in range(20):
            q, _, _ = rand_state(robot, rng)
            M = robot.mass_matrix(q)
            np.testing.assert_allclose(M, M.T, atol=1e-14, rtol=0)
            assert np.linalg.eigvalsh(M)[0] > 1e-6, robot.name


def test_mdot_minus_2c_is_skew_symmetric(arms: list[Robot]) -> None:
    rng = np.random.default_rng(RNG_SEED)
    h = 1e-6
    for robot in arms:
        for _ in range(10):
            q, qd, _ = rand_state(robot, rng)
            Mdot = (robot.mass_matrix(q + h * qd) - robot.mass_matrix(q - h * qd)) / (2 * h)
            N = Mdot - 2 * robot.coriolis(q, qd)
            scale = max(1.0, float(np.abs(Mdot).max()))
            np.testing.assert_allclose(N + N.T, 0.0, atol=1e-6 * scale)
            # and C qd is the velocity-product term of the RNEA
            tau_v = robot.inverse_dynamics(q, qd, np.zeros(robot.n)) - robot.gravity(q)
            if robot._has_friction:
                tau_v -= robot.friction(qd)
            np.testing.assert_allclose(robot.coriolis(q, qd) @ qd, tau_v, atol=1e-10)


def test_forward_inverse_dynamics_round_trip(arms: list[Robot]) -> None:
    rng = np.random.default_rng(RNG_SEED)
    for robot in arms:  # SCORBOT and PUMA with friction, including Coulomb
        for _ in range(20):
            q, qd, qdd = rand_state(robot, rng)
            tau = robot.inverse_dynamics(q, qd, qdd)
            np.testing.assert_allclose(robot.forward_dynamics(q, qd, tau), qdd, atol=1e-9)
            # and against the closed form M qdd + C qd + g + F
            expect = robot.mass_matrix(q) @ qdd + robot.coriolis(q, qd) @ qd + robot.gravity(q)
            if robot._has_friction:
                expect += robot.friction(qd)
            np.testing.assert_allclose(tau, expect, atol=1e-9)


def test_friction_model(scorbot_arm: Robot, puma: Robot) -> None:
    qd = np.array([0.5, -0.5, 0.0])
    F = scorbot_arm.friction(qd)
    th = math.tanh(0.5 / scorbot_arm.coulomb_velocity)
    np.testing.assert_allclose(F, [0.025 * 0.5 + 0.05 * th, -0.025 * 0.5 - 0.05 * th, 0.0])
    # direction-dependent Coulomb levels of the PUMA
    qd6 = np.array([1.0, -1.0, 1.0, -1.0, 1.0, -1.0])
    F6 = puma.friction(qd6)
    lk = puma.links
    expect = [lk[i].Fv * qd6[i] + (lk[i].Fc_pos if qd6[i] > 0 else -lk[i].Fc_neg) for i in range(6)]
    np.testing.assert_allclose(F6, expect, rtol=1e-12)


def test_compiled_friction_path_matches_python(scorbot_arm: Robot, puma: Robot) -> None:
    """inverse/forward dynamics add friction in a compiled kernel with a reused output
    buffer; it must equal the Python friction() and never alias a returned array."""
    onelink = robots.load("one-link")  # n = 1, viscous friction only
    rng = np.random.default_rng(RNG_SEED)
    for robot in (scorbot_arm, puma, onelink):
        for _ in range(10):
            q, qd, qdd = rand_state(robot, rng)
            qd[0] = 0.0  # the sign switch at rest
            rigid = pin.rnea(robot.model, robot.model.createData(), q, qd, qdd)
            np.testing.assert_allclose(
                robot.inverse_dynamics(q, qd, qdd) - rigid, robot.friction(qd), atol=1e-12
            )
            tau = rng.uniform(-5, 5, robot.n)
            tau_copy = tau.copy()
            a = robot.forward_dynamics(q, qd, tau)
            np.testing.assert_array_equal(tau, tau_copy)  # input untouched
            expect = pin.aba(robot.model, robot.model.createData(), q, qd, tau - robot.friction(qd))
            np.testing.assert_allclose(a, expect, atol=1e-10)
            b = robot.forward_dynamics(q, -qd, -tau)
            np.testing.assert_allclose(a, expect, atol=1e-10)  # not overwritten by b
            assert not np.shares_memory(a, b)
            # a list takes the checked Python path, same result
            np.testing.assert_allclose(robot.forward_dynamics(q, qd, list(tau)), a, atol=1e-12)
    with pytest.raises(ValidationError) as ei:
        scorbot_arm.forward_dynamics(np.zeros(3), np.zeros(3), np.zeros(4))
    assert ei.value.field == "tau"


def test_passive_frictionless_arm_conserves_energy(scorbot_arm: Robot) -> None:
    robot = frictionless(scorbot_arm)
    assert not robot._has_friction
    n = robot.n
    zero = np.zeros(n)

    def f(_t: float, x: np.ndarray) -> np.ndarray:
        return np.concatenate([x[n:], robot.forward_dynamics(x[:n], x[n:], zero)])

    x0 = np.array([0.3, 0.4, -0.6, 1.0, -0.5, 0.8])
    sol = solve_ivp(f, (0.0, 10.0), x0, method="DOP853", rtol=1e-11, atol=1e-12, dense_output=False)
    assert sol.success
    ke = np.array([robot.kinetic_energy(x[:n], x[n:]) for x in sol.y.T])
    pe = np.array([robot.potential_energy(x[:n]) for x in sol.y.T])
    e = ke + pe
    # the motion really exchanges energy between the two forms
    assert np.ptp(pe) > 0.5
    scale = ke.max()
    assert np.abs(e - e[0]).max() / scale < 1e-6
    # and Pinocchio's energies are the textbook ones: KE = qd^T M qd / 2, PE gives g(q)
    q, qd = sol.y[:n, -1], sol.y[n:, -1]
    assert ke[-1] == pytest.approx(0.5 * qd @ robot.mass_matrix(q) @ qd, rel=1e-12)
    h = 1e-6
    dpe = [
        (robot.potential_energy(q + h * e_i) - robot.potential_energy(q - h * e_i)) / (2 * h)
        for e_i in np.eye(n)
    ]
    np.testing.assert_allclose(dpe, robot.gravity(q), atol=1e-7)


# --------------------------------------------------------------------------- kinematics


def test_jacobian_against_finite_differences(
    scorbot_arm: Robot, puma: Robot, stanford: Robot, planar: Robot
) -> None:
    rng = np.random.default_rng(RNG_SEED)
    h = 1e-6
    for robot in (scorbot_arm, puma, stanford, planar):
        for _ in range(5):
            q, _, _ = rand_state(robot, rng)
            J = robot.jacobian(q)
            assert J.shape == (6, robot.n)
            Jfd = np.zeros((6, robot.n))
            for i in range(robot.n):
                dq = np.zeros(robot.n)
                dq[i] = h
                Tp, Tm = robot.fk(q + dq), robot.fk(q - dq)
                Jfd[:3, i] = (Tp[:3, 3] - Tm[:3, 3]) / (2 * h)
                Jfd[3:, i] = pin.log3(Tp[:3, :3] @ Tm[:3, :3].T) / (2 * h)
            np.testing.assert_allclose(J, Jfd, atol=1e-8)


def test_scorbot_fk_matches_paper_closed_form(scorbot_arm: Robot) -> None:
    rng = np.random.default_rng(RNG_SEED)
    for _ in range(20):
        q, _, _ = rand_state(scorbot_arm, rng)
        np.testing.assert_allclose(scorbot_arm.fk(q)[:3, 3], scorbot.fk_position(q), atol=1e-12)


def test_scorbot_analytic_ik_both_branches(scorbot_arm: Robot) -> None:
    rng = np.random.default_rng(RNG_SEED)
    n_checked = 0
    while n_checked < 30:
        q, _, _ = rand_state(scorbot_arm, rng)
        if abs(math.sin(q[2])) < 0.05:  # too close to the straight elbow
            continue
        p = scorbot_arm.fk(q)[:3, 3]
        sols = {b: scorbot_arm.ik(p, branch=b) for b in ("up", "down")}
        for qs in sols.values():
            np.testing.assert_allclose(scorbot_arm.fk(qs)[:3, 3], p, atol=1e-9)
        assert sols["up"][2] > 0 > sols["down"][2]
        # a sampled configuration reaching forward (not over the base) is one of them
        if scorbot.L2 * math.cos(q[1]) + scorbot.L3 * math.cos(q[1] - q[2]) > 0.01:
            assert min(np.abs(qs - q).max() for qs in sols.values()) < 1e-8
        n_checked += 1


def test_scorbot_ik_unreachable_names_target_and_reach(scorbot_arm: Robot) -> None:
    with pytest.raises(UnreachableError, match=r"\(0\.7, 0, 0\.32\).*0\.44\] m"):
        scorbot_arm.ik(np.array([0.7, 0.0, 0.32]))


def test_planar_analytic_ik(planar: Robot) -> None:
    rng = np.random.default_rng(RNG_SEED)
    for _ in range(20):
        q, _, _ = rand_state(planar, rng)
        if abs(math.sin(q[1])) < 0.05:
            continue
        p = planar.fk(q)[:3, 3]
        up, down = planar.ik(p, branch="up"), planar.ik(p, branch="down")
        for qs in (up, down):
            np.testing.assert_allclose(planar.fk(qs)[:3, 3], p, atol=1e-9)
        assert up[1] < 0 < down[1]
        assert min(np.abs(up - q).max(), np.abs(down - q).max()) < 1e-8
    with pytest.raises(UnreachableError, match=r"\(2\.5, 0, 0\).*reach 2 m"):
        planar.ik(np.array([2.5, 0.0, 0.0]))
    with pytest.raises(UnreachableError, match="plane z = 0"):
        planar.ik(np.array([1.0, 0.0, 0.1]))


def test_puma_numeric_ik_pose_and_position(puma: Robot) -> None:
    rng = np.random.default_rng(RNG_SEED)
    for _ in range(10):
        q = rng.uniform(puma.q_min * 0.8, puma.q_max * 0.8)
        q[4] = rng.choice([-1, 1]) * rng.uniform(0.3, 1.5)  # keep the wrist off q5 = 0
        T = puma.fk(q)
        q0 = q + rng.uniform(-0.1, 0.1, 6)
        qs = puma.ik(T, q0)
        Ts = puma.fk(qs)
        np.testing.assert_allclose(Ts[:3, 3], T[:3, 3], atol=1e-9)
        np.testing.assert_allclose(Ts[:3, :3], T[:3, :3], atol=1e-9)
        qp = puma.ik(T[:3, 3], q0)
        np.testing.assert_allclose(puma.fk(qp)[:3, 3], T[:3, 3], atol=1e-9)
    with pytest.raises(UnreachableError, match="reach"):
        puma.ik(np.array([2.0, 0.0, 0.0]))


# --------------------------------------------------------------------------- URDF


@pytest.mark.parametrize("name", ["scorbot-er-v-plus", "puma560", "stanford"])
def test_urdf_round_trip_and_mujoco(name: str, tmp_path: Path) -> None:
    robot = robots.load(name)
    path = tmp_path / f"{name}.urdf"
    text = robots.to_urdf(robot, path)
    assert path.read_text() == text
    back = robots.from_urdf(path)
    assert back.n == robot.n and back.joint_types == robot.joint_types
    np.testing.assert_allclose(back.q_min, robot.q_min)
    np.testing.assert_allclose(back.Fv, robot.Fv)
    rng = np.random.default_rng(RNG_SEED)
    for _ in range(10):
        q, qd, qdd = rand_state(robot, rng)
        np.testing.assert_allclose(back.mass_matrix(q), robot.mass_matrix(q), atol=1e-10)
        np.testing.assert_allclose(back.coriolis(q, qd), robot.coriolis(q, qd), atol=1e-10)
        np.testing.assert_allclose(back.gravity(q), robot.gravity(q), atol=1e-10)
        np.testing.assert_allclose(
            pin.rnea(back.model, back.model.createData(), q, qd, qdd),
            pin.rnea(robot.model, robot.model.createData(), q, qd, qdd),
            atol=1e-10,
        )
        np.testing.assert_allclose(back.fk(q), robot.fk(q), atol=1e-10)

    mujoco = pytest.importorskip("mujoco")
    m = mujoco.MjModel.from_xml_path(str(path))
    assert m.nv == robot.n
    total = sum(lk.mass for lk in robot.links)
    assert float(m.body_mass.sum()) == pytest.approx(total, rel=1e-9)


def test_urdf_keeps_payload(scorbot_arm: Robot, tmp_path: Path) -> None:
    loaded = scorbot_arm.with_payload(0.5, (0.0, 0.0, 0.02), np.eye(3) * 1e-4)
    path = tmp_path / "p.urdf"
    robots.to_urdf(loaded, path)
    back = robots.from_urdf(path)
    q, qd, qdd = rand_state(loaded, np.random.default_rng(1))
    np.testing.assert_allclose(
        pin.rnea(back.model, back.model.createData(), q, qd, qdd),
        pin.rnea(loaded.model, loaded.model.createData(), q, qd, qdd),
        atol=1e-10,
    )


def _erd_urdf(relpath: str) -> Path:
    try:
        dist = importlib.metadata.distribution("example-robot-data")
    except importlib.metadata.PackageNotFoundError:
        pytest.skip("example-robot-data is not installed")
    p = Path(str(dist.locate_file(f"cmeel.prefix/share/example-robot-data/robots/{relpath}")))
    if not p.is_file():
        pytest.skip(f"{relpath} not in example-robot-data")
    return p


def _matches_pinocchio(robot: Robot, path: Path, n: int) -> None:
    """The armbench robot rebuilt from its links has Pinocchio's own model's dynamics."""
    ref = pin.buildModelFromUrdf(str(path))
    rd = ref.createData()
    assert robot.n == ref.nq == n
    rng = np.random.default_rng(RNG_SEED)
    for _ in range(10):
        q = rng.uniform(-2.0, 2.0, n)
        qd, qdd = rng.uniform(-1, 1, n), rng.uniform(-1, 1, n)
        np.testing.assert_allclose(robot.mass_matrix(q), pin.crba(ref, rd, q), atol=1e-10)
        np.testing.assert_allclose(
            pin.rnea(robot.model, robot.model.createData(), q, qd, qdd),
            pin.rnea(ref, rd, q, qd, qdd),
            atol=1e-10,
        )
        np.testing.assert_allclose(
            robot.gravity(q), pin.computeGeneralizedGravity(ref, rd, q), atol=1e-10
        )


def test_from_urdf_ur5(tmp_path: Path) -> None:
    path = _erd_urdf("ur_description/urdf/ur5_robot.urdf")
    robot = robots.from_urdf(path, tool_frame="tool0")
    assert robot.joint_types == ("revolute",) * 6
    _matches_pinocchio(robot, path, 6)
    ref = pin.buildModelFromUrdf(str(path))
    rd = ref.createData()
    q = np.array([0.1, -0.7, 1.2, 0.3, -0.4, 0.5])
    pin.framesForwardKinematics(ref, rd, q)
    np.testing.assert_allclose(robot.fk(q), rd.oMf[ref.getFrameId("tool0")].homogeneous, atol=1e-12)


def test_from_urdf_panda_branched_and_fingers_fixed(tmp_path: Path) -> None:
    """The Panda's two finger joints make a tree: a clear error. With the fingers welded
    (joints made fixed) the arm is a 7-joint serial chain and loads."""
    path = _erd_urdf("panda_description/urdf/panda.urdf")
    with pytest.raises(ValidationError, match="not a serial chain.*panda_finger_joint2"):
        robots.from_urdf(path)
    text = path.read_text()
    for j in ("panda_finger_joint1", "panda_finger_joint2"):
        start = text.index(f'<joint name="{j}"')
        end = text.index("</joint>", start)
        block = text[start:end]
        new = block.replace('type="prismatic"', 'type="fixed"')
        assert new != block
        text = text[:start] + new + text[end:]
    welded = tmp_path / "panda_arm.urdf"
    welded.write_text(text)
    robot = robots.from_urdf(welded)
    _matches_pinocchio(robot, welded, 7)


# --------------------------------------------------------------------------- parameters


def test_regressor_identity(arms: list[Robot]) -> None:
    rng = np.random.default_rng(RNG_SEED)
    for robot in arms:
        phi = robot.inertial_parameters()
        assert phi.shape == (10 * robot.n,)
        for _ in range(10):
            q, qd, qdd = rand_state(robot, rng)
            Y = robot.regressor(q, qd, qdd)
            tau = pin.rnea(robot.model, robot.model.createData(), q, qd, qdd)
            np.testing.assert_allclose(Y @ phi, tau, atol=1e-10)


def _absorb(link: Link, tool_in_joint: np.ndarray, m: float, c: np.ndarray, I: np.ndarray) -> Link:
    """The last link with a rigid payload lumped in (parallel-axis theorem)."""
    R, p = tool_in_joint[:3, :3], tool_in_joint[:3, 3]
    cp, Ip = R @ c + p, R @ I @ R.T  # payload com and inertia in joint-frame axes
    mt = link.mass + m
    com = (link.mass * link.com + m * cp) / mt

    def shift(mass: float, d: np.ndarray) -> np.ndarray:
        return mass * (d @ d * np.eye(3) - np.outer(d, d))

    inertia = link.inertia + shift(link.mass, link.com - com) + Ip + shift(m, cp - com)
    return replace(link, mass=mt, com=com, inertia=inertia)


@pytest.mark.parametrize("name", ["scorbot-er-v-plus", "puma560"])
def test_with_payload_is_exactly_the_payload(name: str) -> None:
    robot = robots.load(name)
    m, c = 1.3, np.array([0.01, -0.02, 0.05])
    I = np.array([[2e-3, 1e-4, 0.0], [1e-4, 3e-3, 2e-4], [0.0, 2e-4, 4e-3]])
    loaded = robot.with_payload(m, c, I)
    links = list(robot.links)
    links[-1] = _absorb(links[-1], robot._tool_in_joint, m, c, I)
    lumped = robot._rebuild(links=links)
    rng = np.random.default_rng(RNG_SEED)
    for _ in range(10):
        q, qd, qdd = rand_state(robot, rng)
        np.testing.assert_allclose(loaded.mass_matrix(q), lumped.mass_matrix(q), atol=1e-10)
        np.testing.assert_allclose(loaded.gravity(q), lumped.gravity(q), atol=1e-10)
        np.testing.assert_allclose(
            loaded.inverse_dynamics(q, qd, qdd), lumped.inverse_dynamics(q, qd, qdd), atol=1e-10
        )
        np.testing.assert_allclose(
            loaded.regressor(q, qd, qdd) @ loaded.inertial_parameters(),
            pin.rnea(lumped.model, lumped.model.createData(), q, qd, qdd),
            atol=1e-10,
        )
        # the payload really changes the dynamics
        assert np.abs(loaded.gravity(q) - robot.gravity(q)).max() > 1e-3
    unloaded = loaded.with_payload(0)
    np.testing.assert_allclose(unloaded.mass_matrix(q), robot.mass_matrix(q), atol=1e-14)


def test_perturbed_scales_inertias_only(puma: Robot) -> None:
    p = puma.perturbed(inertia=1.1)
    for a, b in zip(puma.links, p.links, strict=True):
        np.testing.assert_allclose(b.inertia, 1.1 * a.inertia, rtol=1e-15)
        assert b.mass == a.mass
        np.testing.assert_array_equal(b.com, a.com)
    rng = np.random.default_rng(RNG_SEED)
    q, _, _ = rand_state(puma, rng)
    # gravity depends on masses and centres only; M gains 0.1 x the rotational part
    np.testing.assert_allclose(p.gravity(q), puma.gravity(q), atol=1e-12)
    rot = puma._rebuild(
        links=[
            replace(lk, inertia=0.1 * lk.inertia, mass=1e-300, com=0 * lk.com) for lk in puma.links
        ]
    )
    dM = p.mass_matrix(q) - puma.mass_matrix(q)
    np.testing.assert_allclose(dM, rot.mass_matrix(q), atol=1e-12)
    assert np.abs(dM).max() > 1e-3
    with pytest.raises(ValidationError, match="perturbed.inertia"):
        puma.perturbed(inertia=0.0)


# --------------------------------------------------------------------------- validation


def _link(**kw: object) -> Link:
    base: dict = dict(
        name="l",
        joint_type="revolute",
        placement=np.eye(4),
        mass=1.0,
        com=np.zeros(3),
        inertia=np.eye(3) * 0.01,
    )
    base.update(kw)
    return Link(**base)


@pytest.mark.parametrize(
    ("kw", "field", "msg"),
    [
        (dict(mass=-1.0), "links[0].mass", "positive"),
        (dict(mass=0.0), "links[0].mass", "positive"),
        (dict(inertia=np.diag([0.01, 0.01, -0.001])), "links[0].inertia", "semi-definite"),
        (dict(inertia=np.diag([0.01, 0.01, 0.03])), "links[0].inertia", "triangle"),
        (
            dict(inertia=np.array([[1, 0.5, 0], [0, 1, 0], [0, 0, 1.0]])),
            "links[0].inertia",
            "symmetric",
        ),
        (dict(q_min=1.0, q_max=-1.0), "links[0].q_min", "q_min"),
        (dict(joint_type="spherical"), "links[0].joint_type", "revolute, prismatic"),
        (dict(com=np.zeros(2)), "links[0].com", "shape"),
        (dict(Fv=-0.1), "links[0].Fv", ">= 0"),
    ],
)
def test_bad_link_raises_validation_error(kw: dict, field: str, msg: str) -> None:
    with pytest.raises(ValidationError, match=msg) as ei:
        _link(**kw)
    assert ei.value.field == field


def test_bad_dh_and_actuator_raise_validation_error() -> None:
    motor = DCMotor(Kt=0.1, Ke=0.1, R=1.0, L=0.0, Jm=1e-5, Bm=0.0, V_max=24, I_max=5)
    with pytest.raises(ValidationError) as ei:
        Actuator(motor, gear_ratio=0.0)
    assert ei.value.field == "actuator.gear_ratio"
    with pytest.raises(ValidationError) as ei:
        DCMotor(Kt=0.1, Ke=0.1, R=-1.0, L=0.0, Jm=1e-5, Bm=0.0, V_max=24, I_max=5)
    assert ei.value.field == "motor.R"
    body = dict(mass=1.0, com=np.zeros(3), inertia=np.eye(3) * 0.01)
    with pytest.raises(ValidationError, match="allowed: revolute, prismatic") as ei:
        Robot.from_dh("x", [DH(a=1.0, alpha=0.0, d=0.0, joint_type="helical")], [body])
    assert ei.value.field == "dh[0].joint_type"
    with pytest.raises(ValidationError) as ei:
        Robot.from_dh("x", [DH(a=1.0, alpha=0.0, d=0.0)], [body, body])
    assert ei.value.field == "bodies"
    with pytest.raises(ValidationError) as ei:
        Robot("x", [])
    assert ei.value.field == "links"


_INERTIAL = (
    '<inertial><mass value="1"/>'
    '<inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial>'
)
_LIMIT = '<limit lower="-1" upper="1" effort="10" velocity="1"/>'
BRANCHED_URDF = f"""<?xml version="1.0"?>
<robot name="tree">
  <link name="base"/>
  <link name="a">{_INERTIAL}</link>
  <link name="b">{_INERTIAL}</link>
  <link name="c">{_INERTIAL}</link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="a"/>
    <axis xyz="0 0 1"/>{_LIMIT}</joint>
  <joint name="j2" type="revolute"><parent link="a"/><child link="b"/>
    <axis xyz="0 1 0"/>{_LIMIT}</joint>
  <joint name="j3" type="revolute"><parent link="a"/><child link="c"/>
    <axis xyz="0 1 0"/>{_LIMIT}</joint>
</robot>
"""


def test_bad_urdf_raises_validation_error(tmp_path: Path) -> None:
    tree = tmp_path / "tree.urdf"
    tree.write_text(BRANCHED_URDF)
    with pytest.raises(ValidationError, match="not a serial chain.*'j3'") as ei:
        robots.from_urdf(tree)
    assert ei.value.field == "urdf"
    with pytest.raises(ValidationError, match="no such file") as ei:
        robots.from_urdf(tmp_path / "missing.urdf")
    assert ei.value.field == "urdf"
    garbage = tmp_path / "garbage.urdf"
    garbage.write_text("<robot><link")
    with pytest.raises(ValidationError, match="cannot parse") as ei:
        robots.from_urdf(garbage)
    assert ei.value.field == "urdf"


@pytest.mark.parametrize(
    "method, args, field",
    [
        ("mass_matrix", ([0.0, 0.0],), "q"),
        ("gravity", (np.zeros(4),), "q"),
        ("coriolis", (np.zeros(3), np.zeros(2)), "qd"),
        ("inverse_dynamics", (np.zeros(3), np.zeros(3), np.zeros(5)), "qdd"),
        ("regressor", (np.zeros(2), np.zeros(3), np.zeros(3)), "q"),
    ],
)
def test_dynamics_calls_name_the_wrong_sized_argument(method, args, field):
    from armbench.model.robots import load

    robot = load("scorbot-er-v-plus")
    with pytest.raises(ValidationError) as info:
        getattr(robot, method)(*args)
    assert info.value.field == field
    assert "must be 3 numbers" in str(info.value)
