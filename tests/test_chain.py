"""The one chain (armbench.model.chain): the record layout every chain kernel reads, and
its compiled kernels - RNEA, ABA, the tool point and Jacobian - against Pinocchio on every
built-in arm (revolute, prismatic, base transforms, gravity not along -z). The joint
transform is written once (joint_pose): a source scan holds that."""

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
    ArmSketch,
    RNEAWork,
    aba,
    chain,
    gravity_a0,
    rnea,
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
