"""armbench's closed loop against MuJoCo, another simulator, on the like-for-like case of
``benchmarks/bench_vs_mujoco.py`` (the same set-up is imported from there, so the benchmark
times what this test checks): the SCORBOT-ER V plus without joint friction, rotor inertia
and damping on both sides, RK4 at 1 ms, a torque PD from the exact state, the same start
off the reference and the same elbow torque step. Two independent implementations of
the rigid-body dynamics (armbench's compiled ABA over Pinocchio's model; MuJoCo's
composite-rigid-body solve from the exported URDF) must give the same trajectory to
1e-9 rad. Correctness only: no timing here."""

from __future__ import annotations

import dataclasses
import importlib.util
from pathlib import Path

import numpy as np
import pytest

import armbench as ab
from armbench.control.base import Controller

mujoco = pytest.importorskip("mujoco", reason="mujoco (a test dependency) is not installed")

_PATH = Path(__file__).resolve().parents[1] / "benchmarks" / "bench_vs_mujoco.py"
_spec = importlib.util.spec_from_file_location("bench_vs_mujoco", _PATH)
assert _spec is not None and _spec.loader is not None
lfl = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(lfl)


@pytest.fixture(scope="module")
def runs():
    sc = lfl.scenario(duration=2.0, step_t=1.0)
    res = ab.simulate(sc)
    q_mj = lfl.run_mujoco(lfl.mujoco_model(sc.robot), sc)
    return sc, res, q_mj


def test_same_trajectory_as_mujoco_to_1e_9_rad(runs):
    sc, res, q_mj = runs
    assert q_mj.shape == res.q.shape == (2001, 3)
    # the comparison means something: the PD is pulling the arm in from 20-30 mrad off
    # the reference and the step moves the elbow
    assert np.abs(res.q[0] - res.q_ref[0]).min() > 0.015
    assert np.abs(res.q[-1] - res.q[0]).max() > 0.05
    np.testing.assert_allclose(res.q, q_mj, rtol=0, atol=1e-9)


@dataclasses.dataclass(frozen=True, eq=False)
class PlainPD(Controller):
    """The same PD in plain Python: no compiled step, so the per-sample Python path runs."""

    Kp: np.ndarray
    Kd: np.ndarray

    def step(self, state, t, y, r):
        return self.Kp * (r.q - y.q) + self.Kd * (r.qd - y.qd)


def test_the_python_controller_path_matches_mujoco_too(runs):
    sc, _, q_mj = runs
    res = ab.simulate(sc.replace(controller=PlainPD(Kp=lfl.KP, Kd=lfl.KD)))
    np.testing.assert_allclose(res.q, q_mj, rtol=0, atol=1e-9)


def test_the_pd_torque_is_what_the_plant_applies(runs):
    sc, res, _ = runs
    # like for like only while the current loop passes the PD torque unsaturated
    assert not res.saturated.any()
    # joint torque = command - rotor damping N^2 Bm qd (no joint friction on this arm)
    damping = np.array([a.reflected_damping for a in sc.robot.actuators])
    np.testing.assert_allclose(res.tau, res.command - damping * res.qd, rtol=1e-12, atol=1e-12)


def test_the_export_keeps_the_rotor_and_gravity_terms(runs):
    sc, _, _ = runs
    m = lfl.mujoco_model(sc.robot)
    d = mujoco.MjData(m)
    q = np.array([0.3, 0.5, 1.2])
    d.qpos[:] = q
    mujoco.mj_forward(m, d)
    M = np.zeros((3, 3))
    if hasattr(d, "qM"):  # MuJoCo 3: mj_fullM(m, dst, qM); MuJoCo 4: mj_fullM(m, d, dst)
        mujoco.mj_fullM(m, M, d.qM)
    else:
        mujoco.mj_fullM(m, d, M)
    # MuJoCo's M includes the armature; Pinocchio's (plain model) does not
    np.testing.assert_allclose(
        M, sc.robot.mass_matrix(q) + np.diag(sc.robot.reflected_inertia), rtol=1e-10, atol=1e-12
    )
    np.testing.assert_allclose(d.qfrc_bias, sc.robot.gravity(q), rtol=1e-10, atol=1e-12)
    assert not np.any(sc.robot.Fv) and not np.any(sc.robot.Fc_pos) and not np.any(sc.robot.Fc_neg)
