"""The SCORBOT four-controller study, short variant (3 s, the 2 N m elbow step at 1.5 s),
checked against what must hold independently of the run itself: the paper's Table 6
(the reference's size), the open-loop response of the arm to the step in the sample
before any controller can react (Pinocchio's mass matrix), the static balance once a
controller with integral action has rejected the step (the motor must then supply 2 N m,
whose voltage follows from the motor constants), the decoupling of the base from an
elbow torque, and the supply limits. No figure measured by a previous run is stored here.
"""

from __future__ import annotations

import numpy as np
import pytest

from armbench.simulation import simulate_branches
from armbench.studies import scorbot

T_STEP, H = 1.5, 1e-3  # the short variant's step time, the loop period [s]
K_STEP = int(round(T_STEP / H))


@pytest.fixture(scope="module")
def study():
    return scorbot.run(short=True)


@pytest.fixture(scope="module")
def pairs():
    """label -> (disturbed, undisturbed) runs, the undisturbed one branched at the step so
    both share their history exactly (what the study does, through the public API)."""
    out = {}
    for label in scorbot.CONTROLLERS:
        base = scorbot.scenario(label, short=True, disturbance=False)
        dist = scorbot.scenario(label, short=True).replace(
            robot=base.robot, controller=base.controller, reference=base.reference
        )
        undisturbed, br = simulate_branches(base, {"d": dist}, at=T_STEP)
        out[label] = (br["d"], undisturbed)
    return out


def motor_constants(robot):
    acts = robot.actuators
    return (
        np.array([a.ratio for a in acts]),
        np.array([a.motor.Kt for a in acts]),
        np.array([a.motor.R for a in acts]),
        np.array([a.motor.I_max for a in acts]),
    )


def test_every_controller_ran_with_the_disturbance_within_the_supply(study):
    assert list(study.results) == list(scorbot.CONTROLLERS)
    _, _, _, i_max = motor_constants(scorbot.plant())
    for res in study.results.values():
        # the 2 N m elbow step is on from 1.5 s
        assert np.all(res.disturbance[res.t >= T_STEP, 2] == 2.0)
        assert np.all(res.disturbance[res.t < T_STEP - 1e-9] == 0.0)
        # every voltage within the +-19.1 V supply, every current within I_max
        assert np.abs(res.voltage).max() <= 19.1 + 1e-9
        assert np.all(np.abs(res.current).max(axis=0) <= i_max + 1e-9)


@pytest.mark.parametrize("label", scorbot.CONTROLLERS)
def test_the_first_sample_after_the_step_is_the_open_loop_response(pairs, label):
    """Over the sample [t_d, t_d + h) every controller still holds the command it computed
    from the measurement at t_d, which the step has not yet moved: the deviation at
    t_d + h is the arm's own response to 2 N m at the elbow, dq = h^2/2 M^-1 dtau minus
    the damping's h^3/6 M^-1 B M^-1 dtau (Taylor expansion from rest; M with the rotor
    inertia, B the back-EMF, rotor and friction damping at the current speed)."""
    d, u = pairs[label]
    robot = scorbot.plant()
    np.testing.assert_array_equal(d.q[: K_STEP + 1], u.q[: K_STEP + 1])  # shared history
    q, qd = d.q[K_STEP], d.qd[K_STEP]
    Minv = np.linalg.inv(robot.mass_matrix(q) + np.diag(robot.reflected_inertia))
    a = Minv @ np.array([0.0, 0.0, 2.0])
    inv_vc = 1.0 / robot.coulomb_velocity
    fc = np.where(qd >= 0, robot.Fc_pos, robot.Fc_neg)
    rotor = np.array([a_.emf_damping + a_.reflected_damping for a_ in robot.actuators])
    B = np.diag(rotor + robot.Fv + fc * inv_vc / np.cosh(qd * inv_vc) ** 2)
    expected = 0.5 * H**2 * a - H**3 / 6 * Minv @ B @ a
    dq = d.q[K_STEP + 1] - u.q[K_STEP + 1]
    assert dq[2] > 5e-6  # about 11 urad: well above round-off
    np.testing.assert_allclose(dq, expected, rtol=0, atol=1e-3 * expected[2])


@pytest.mark.parametrize("label", scorbot.CONTROLLERS)
def test_after_rejecting_the_step_the_elbow_motor_supplies_2_N_m(study, pairs, label):
    """Each controller has integral action (Eq. 11's velocity-form PID, the incremental
    fuzzy PID, the incremental MPC, computed torque with Ki), so it returns the elbow to
    the undisturbed path within the run. There the two runs differ only by the
    disturbance, so the elbow motor must supply -2 N m more: a current N Kt di = -2 N m,
    i.e. a voltage R di (no speed difference left), and nothing changes on the other
    joints. Averaged over the last 0.5 s (encoder limit cycles make single samples jitter)."""
    comp = np.asarray(study.extra["compensation_time"][label])
    assert np.all(np.isfinite(comp)) and np.all(comp < 3.0 - T_STEP - 0.5)
    d, u = pairs[label]
    N, Kt, R, _ = motor_constants(scorbot.plant())
    late = d.t >= 2.5
    dV = (d.voltage - u.voltage)[late].mean(axis=0)
    dV_static = -2.0 * R[2] / (N[2] * Kt[2])  # about -3.3 V
    assert dV[2] == pytest.approx(dV_static, rel=0.01)
    assert np.all(np.abs(dV[:2]) < 0.02 * abs(dV_static))
    dtau = (d.tau - u.tau)[late].mean(axis=0)
    np.testing.assert_allclose(dtau, [0.0, 0.0, -2.0], rtol=0, atol=0.02)


def test_the_base_does_not_feel_an_elbow_torque(study):
    """Base and elbow are inertially decoupled (vertical base axis, every centre of mass in
    the arm's plane: M[0, 1:] = 0), so the step's effect on the base is the velocity
    coupling alone: orders of magnitude below the elbow's."""
    robot = scorbot.plant()
    for q in ([0.3, 0.5, 1.2], [1.4, 0.2, 0.9]):
        Mq = robot.mass_matrix(np.array(q))
        assert np.abs(Mq[0, 1:]).max() < 1e-12 * Mq[0, 0]
    for label in scorbot.CONTROLLERS:
        peak = np.asarray(study.extra["disturbance_peak"][label])
        assert peak[2] > 1e-4  # rad: the step moves the elbow by a tenth of a mrad or more
        assert peak[0] < 1e-3 * peak[2]


def test_tables_have_the_paper_layout(study):
    t6 = study.table("Table 6 layout")
    assert t6["columns"][1:4] == ["Base RMS", "Base RSD", "Base IA"]
    assert [r[0] for r in t6["rows"]] == list(scorbot.CONTROLLERS)
    # RSD = RMS / reference RMS (Eqs. 12-13), an identity the table must respect
    for row, res in zip(t6["rows"], study.results.values(), strict=True):
        ref_rms = np.sqrt(np.mean(res.q_ref**2, axis=0))
        np.testing.assert_allclose(np.array(row[2::3]), np.array(row[1::3]) / ref_rms, rtol=1e-9)
        # an error far smaller than the motion it tracks: IA near 1 (Eq. 14 is at most 1)
        assert all(0.99 < ia <= 1.0 for ia in row[3::3])
    t7 = study.table("Table 7 layout")
    assert t7["columns"] == ["Controller", "Base", "Shoulder", "Elbow"]


def test_reference_has_the_papers_size():
    """Table 6 gives RMS and RSD = RMS / RMS(reference) per controller and joint, so each
    pair implies the paper's reference RMS; the median over the four controllers (one
    MPC+G entry is inconsistent: 0.0010 / 0.0115) is about 0.86, 0.42 and 1.21 rad. The
    study's path (the paper's Fig. 8 is not given numerically) must have that size."""
    from armbench.studies.scorbot_path import joint_reference

    implied = np.median(
        [[rms / rsd for rms, rsd, _ in scorbot.PAPER_TABLE6[c]] for c in scorbot.CONTROLLERS],
        axis=0,
    )
    np.testing.assert_allclose(implied, [0.86, 0.42, 1.21], atol=0.01)
    t = np.arange(0, 24.0, 1e-3)
    q, qd, _ = joint_reference().evaluate(t)
    np.testing.assert_allclose(np.sqrt(np.mean(q**2, axis=0)), implied, rtol=0.15)
    # the base moves fastest between 10 and 14 s (the paper's Fig. 9)
    assert 10.0 <= t[np.argmax(np.abs(qd[:, 0]))] <= 14.0


def test_unknown_controller_is_refused():
    from armbench.errors import ValidationError

    with pytest.raises(ValidationError, match="unknown 'LQR'"):
        scorbot.run(short=True, controllers=("LQR",))
