"""The one chain (armbench.model.chain): the record layout every chain kernel reads, and
its compiled kernels - RNEA, CRBA, ABA, the tool point and Jacobian, the joint-torque
regressor and Slotine and Li's - against Pinocchio on every built-in arm (revolute, prismatic, base
transforms, gravity not along -z). The joint transform is written once (joint_pose): a
source scan holds that."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from armbench.model import robots
from armbench.model.chain import (
    ABA_SCRATCH,
    ABA_WORK,
    CHAIN,
    NO_BASIS,
    ArmSketch,
    RegressorWork,
    RNEAWork,
    aba,
    chain,
    crba,
    gravity_a0,
    regressor,
    rnea,
    set_inertias,
    sl_regressor,
    tool_kinematics,
    tool_offset,
)

SRC = Path(__file__).resolve().parents[1] / "src" / "armbench"


@pytest.mark.parametrize("name", robots.names())
def test_rnea_matches_pinocchio(name):
    """The compiled inverse dynamics of PID+G, independent joint, computed torque, the
    fuzzy gravity feed-forward and the force laws, against pinocchio.rnea, its gravity and
    M qdd + C qd, random states."""
    arm = robots.load(name)
    C, a0, work = chain(arm), gravity_a0(arm), RNEAWork.alloc(arm.n)
    rng = np.random.default_rng(5)
    tau = np.empty(arm.n)
    for _ in range(5):
        q, qd, qdd = (rng.uniform(-1.0, 1.0, arm.n) for _ in range(3))
        want = pin.rnea(arm.model, arm.model.createData(), q, qd, qdd)
        rnea(C, a0, work, q, qd, qdd, 1.0, tau)
        np.testing.assert_allclose(tau, want, rtol=1e-12, atol=1e-12 * (1 + np.abs(want).max()))
        rnea(C, a0, work, q, work.zero, work.zero, 1.0, tau)
        np.testing.assert_allclose(tau, arm.gravity(q), rtol=1e-12, atol=1e-12)
        rnea(C, a0, work, q, qd, qdd, 0.0, tau)  # no gravity: M qdd + C qd
        np.testing.assert_allclose(
            tau, arm.mass_matrix(q) @ qdd + arm.coriolis(q, qd) @ qd, rtol=1e-10, atol=1e-10
        )


@pytest.mark.parametrize("name", robots.names())
def test_aba_over_the_chain_records_matches_pinocchio(name):
    """The same kernel the plant runs, here over the bare chain records (armature
    included: the actuated model)."""
    arm = robots.load(name)
    C, a0 = chain(arm), gravity_a0(arm)
    work, scratch = np.zeros(arm.n, ABA_WORK), np.zeros(1, ABA_SCRATCH)
    rng = np.random.default_rng(7)
    out = np.empty(arm.n)
    for _ in range(5):
        q, qd, tau = (rng.uniform(-1.0, 1.0, arm.n) for _ in range(3))
        want = pin.aba(arm.model_actuated, arm.model_actuated.createData(), q, qd, tau)
        aba(C, a0, q, qd, tau, out, work, scratch)
        np.testing.assert_allclose(out, want, rtol=1e-10, atol=1e-10 * (1 + np.abs(want).max()))


@pytest.mark.parametrize("name", robots.names())
def test_tool_point_and_jacobian_match_pinocchio(name):
    arm = robots.load(name)
    C, tool_p = chain(arm), tool_offset(arm)
    rng = np.random.default_rng(11)
    pos, vel, Jac = np.empty(3), np.empty(3), np.zeros((6, arm.n))
    for _ in range(5):
        q, qd = rng.uniform(-1.0, 1.0, arm.n), rng.uniform(-1.0, 1.0, arm.n)
        tool_kinematics(C, tool_p, q, qd, pos, vel, Jac)
        np.testing.assert_allclose(pos, arm.fk(q)[:3, 3], rtol=0, atol=1e-12)
        J = np.asarray(arm.jacobian(q)).reshape(6, arm.n)[:3]
        np.testing.assert_allclose(Jac[:3], J, rtol=0, atol=1e-12)
        np.testing.assert_allclose(vel, J @ qd, rtol=0, atol=1e-12)


def _close(got, want, tol=1e-12):
    np.testing.assert_allclose(got, want, rtol=tol, atol=tol * (1 + np.abs(want).max()))


@pytest.mark.parametrize("name", robots.names())
def test_regressor_matches_pinocchio(name):
    """Y(q, qd, qdd) against pinocchio.computeJointTorqueRegressor (Pinocchio's parameter
    order, inertia about the joint origin) at random states, with and without gravity;
    Y pi is the model's RNEA torque and a body never moves a joint before it."""
    arm = robots.load(name)
    n = arm.n
    C, a0, work = chain(arm), gravity_a0(arm), RegressorWork.alloc(n)
    free = arm.model.copy()
    free.gravity = pin.Motion.Zero()
    data, dfree = arm.model.createData(), free.createData()
    pi = arm.inertial_parameters()
    Y, tau = np.full((n, 10 * n), np.nan), np.empty(n)
    rng = np.random.default_rng(3)
    for _ in range(5):
        q, qd, qdd = (rng.uniform(-2.0, 2.0, n) for _ in range(3))
        regressor(C, a0, work, q, qd, qdd, 1.0, NO_BASIS, Y)
        want = pin.computeJointTorqueRegressor(arm.model, data, q, qd, qdd).reshape(n, -1)
        _close(Y, want)
        _close(Y @ pi, pin.rnea(arm.model, data, q, qd, qdd))
        rnea(C, a0, work, q, qd, qdd, 1.0, tau)  # the same work serves rnea
        _close(Y @ pi, tau)
        for i in range(n):
            assert not Y[i, : 10 * i].any()
        regressor(C, a0, work, q, qd, qdd, 0.0, NO_BASIS, Y)
        _close(Y, pin.computeJointTorqueRegressor(free, dfree, q, qd, qdd).reshape(n, -1))


@pytest.mark.parametrize("name", robots.names())
def test_slotine_li_regressor_is_the_two_call_construction(name):
    """The compiled Y(q, qd, qr_d, qr_dd) equals the Pinocchio form of the polarization
    (two joint-torque-regressor calls, armbench.control.slotine_li) and, for qr_d = qd, the
    plain regressor (tests/test_adaptive.py checks both against Christoffel symbols of
    finite differences of M(q))."""
    from armbench.control.slotine_li import slotine_li_regressor

    arm = robots.load(name)
    n = arm.n
    C, a0, work = chain(arm), gravity_a0(arm), RegressorWork.alloc(n)
    data = arm.model.createData()
    Y, Y1 = np.full((n, 10 * n), np.nan), np.full((n, 10 * n), np.nan)
    rng = np.random.default_rng(4)
    for _ in range(5):
        q, qd, qr_d, qr_dd = (rng.uniform(-2.0, 2.0, n) for _ in range(4))
        sl_regressor(C, a0, work, q, qd, qr_d, qr_dd, NO_BASIS, Y)
        _close(Y, slotine_li_regressor(arm.model, data, q, qd, qr_d, qr_dd))
        sl_regressor(C, a0, work, q, qd, qd, qr_dd, NO_BASIS, Y)
        regressor(C, a0, work, q, qd, qr_dd, 1.0, NO_BASIS, Y1)
        _close(Y, Y1)


@pytest.mark.parametrize("name", robots.names())
def test_reduced_regressors_are_the_full_ones_times_the_basis(name):
    """With one parameter direction per body (the adaptive laws' "links": mass at the
    model's shape), both regressors are n x n and equal the full ones times that
    block-diagonal basis."""
    arm = robots.load(name)
    n = arm.n
    C, a0, work = chain(arm), gravity_a0(arm), RegressorWork.alloc(n)
    rng = np.random.default_rng(9)
    basis = rng.uniform(-1.0, 1.0, (n, 10))
    Bd = np.zeros((10 * n, n))
    for j in range(n):
        Bd[10 * j : 10 * j + 10, j] = basis[j]
    Y, Yr = np.empty((n, 10 * n)), np.full((n, n), np.nan)
    for _ in range(3):
        q, qd, qr_d, qdd = (rng.uniform(-2.0, 2.0, n) for _ in range(4))
        regressor(C, a0, work, q, qd, qdd, 1.0, NO_BASIS, Y)
        regressor(C, a0, work, q, qd, qdd, 1.0, basis, Yr)
        _close(Yr, Y @ Bd)
        sl_regressor(C, a0, work, q, qd, qr_d, qdd, NO_BASIS, Y)
        sl_regressor(C, a0, work, q, qd, qr_d, qdd, basis, Yr)
        _close(Yr, Y @ Bd)


@pytest.mark.parametrize("name", robots.names())
def test_crba_matches_pinocchio(name):
    """The joint-space inertia of the compiled CRBA against pinocchio.crba (link side: no
    armature), exactly symmetric."""
    arm = robots.load(name)
    C, work = chain(arm), RegressorWork.alloc(arm.n)
    data = arm.model.createData()
    M = np.full((arm.n, arm.n), np.nan)
    rng = np.random.default_rng(8)
    for _ in range(5):
        q = rng.uniform(-2.0, 2.0, arm.n)
        crba(C, work, q, M)
        _close(M, pin.crba(arm.model, data, q))
        np.testing.assert_array_equal(M, M.T)


@pytest.mark.parametrize("name", ["stanford", "puma560", "cartesian-2"])
def test_inertias_set_from_standard_parameters(name):
    """set_inertias writes the records' spatial inertias from 10 standard parameters per
    body: the model's own give back chain()'s, and RNEA over records set from any
    parameters is the regressor times them (and Pinocchio's RNEA of that model)."""
    arm = robots.load(name)
    n = arm.n
    C = chain(arm)
    est = C.copy()
    set_inertias(est, arm.inertial_parameters())
    _close(est["I6"], C["I6"])
    rng = np.random.default_rng(6)
    phi = arm.inertial_parameters() * rng.uniform(0.5, 1.5, 10 * n)
    set_inertias(est, phi)
    other = arm.model.copy()
    for i in range(n):
        other.inertias[i + 1] = pin.Inertia.FromDynamicParameters(phi[10 * i : 10 * i + 10])
    a0, work = gravity_a0(arm), RegressorWork.alloc(n)
    Y, tau = np.empty((n, 10 * n)), np.empty(n)
    q, qd, qdd = (rng.uniform(-1.0, 1.0, n) for _ in range(3))
    rnea(est, a0, work, q, qd, qdd, 1.0, tau)
    regressor(C, a0, work, q, qd, qdd, 1.0, NO_BASIS, Y)
    _close(tau, Y @ phi)
    _close(tau, pin.rnea(other, other.createData(), q, qd, qdd))
    M = np.empty((n, n))
    crba(est, work, q, M)
    _close(M, pin.crba(other, other.createData(), q))


def test_chain_records_are_built_once_and_read_only():
    arm = robots.load("stanford")
    C = chain(arm)
    assert C.dtype == CHAIN and C.shape == (arm.n,)
    assert not C.flags.writeable
    assert list(C["prismatic"]) == [t == "prismatic" for t in arm.joint_types]
    np.testing.assert_allclose(C["armature"], arm.model_actuated.armature)


def test_the_joint_transform_is_written_once():
    """Rodrigues' rotation about a joint axis appears in one kernel only (joint_pose): 0.2
    had it in the plant's ABA, the controllers' RNEA and the contact tool kinematics."""
    hits = [
        str(p.relative_to(SRC))
        for p in SRC.rglob("*.py")
        for _ in re.finditer(r"co \+ ax0 \* ax0 \* t", p.read_text())
    ]
    assert hits == ["model/chain.py"], hits
    assert "RigidBody" not in "".join(p.read_text() for p in SRC.rglob("*.py"))


@pytest.mark.parametrize("name", robots.names())
def test_arm_sketch_draws_what_pinocchio_computes(name):
    """The stick figure a result carries (base, every link frame, tool) equals Robot.fk's
    frames, also after a JSON round trip: a report draws any arm without the arm."""
    import json

    arm = robots.load(name)
    sk = ArmSketch.from_dict(json.loads(json.dumps(ArmSketch.of(arm).to_dict())))
    rng = np.random.default_rng(2)
    for _ in range(3):
        q = rng.uniform(np.maximum(arm.q_min, -1.5), np.minimum(arm.q_max, 1.5))
        want = [arm.base[:3, 3]] + [T[:3, 3] for T in arm.fk(q, all_frames=True)]
        np.testing.assert_allclose(sk.points(q), np.array(want).T, rtol=0, atol=1e-12)
        np.testing.assert_allclose(sk.tool_point(q), arm.fk(q)[:3, 3], rtol=0, atol=1e-12)


def test_a_dh_built_arm_is_drawn_from_its_stored_result(tmp_path):
    """0.2 drew only built-in or URDF arms (it re-read the scenario's [robot] table): a
    perturbed or DH-built arm got no 3-D figure."""
    import armbench as ab
    from armbench.model.robot import DH, Robot
    from armbench.report.figures import arm_motion, kinematic_arm
    from armbench.sim.result import load_result

    arm = Robot.from_dh(
        "my-dh-arm",
        [DH(a=0.3, alpha=0.0, d=0.0, theta=0.0), DH(a=0.25, alpha=0.0, d=0.0, theta=0.0)],
        [dict(mass=1.0, com=[-0.15, 0, 0]), dict(mass=0.8, com=[-0.12, 0, 0])],
    )
    sc = ab.Scenario(
        robot=arm, controller=ab.PD(Kp=[50.0, 30.0], Kd=[5.0, 3.0]),
        reference=ab.Quintic([0.0, 0.0], [0.5, -0.4], 0.2), duration=0.2,
    )  # fmt: skip
    res = ab.simulate(sc)
    res.save(tmp_path / "run")
    back = load_result(tmp_path / "run")
    sk = kinematic_arm(back)
    assert sk is not None
    m = arm_motion(back, sk, frames=5, path_points=5)
    want = arm.fk(back.q[-1])[:3, 3]
    np.testing.assert_allclose(np.array(m["arm"][-1])[:, -1], want, atol=1e-12)
