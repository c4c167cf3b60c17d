"""The SCORBOT study's 24 s Cartesian path (the paper's Fig. 8 is not given numerically).

Cartesian via points of the tool in the base frame (metres), visited at ``TIMES`` and
joined by a cubic spline with zero end velocities (``CartesianViaPoints``), turned into
joint references by the paper's analytic inverse kinematics, Eqs. (2)-(4), elbow-up
branch. The points are the forward kinematics, Eq. (1), of the joint postures
``POSTURES``, chosen so that the path

(a) stays inside the workspace, about 0.2-0.3 m above the table;
(b) moves the base fastest between 10.5 and 13.5 s, as the paper's Fig. 9 does around
    10-14 s: a 2 rad swing along ``base(t) = 0.6 + tanh((t - 11.9) / 0.4)``, sampled every
    0.25 s (peak 2.5 rad/s at t = 11.9 s), which under the nominal inverse model (rigid
    arm, Table 1, the motors' constants) needs 16.2 V on the base at its peak speed (85 %
    of the 19.1 V supply; 16.8 V at most, just before): the paper attributes its base
    errors to the torque limits at the speeds it demands, and this path leaves the base
    controllers 2-3 V of headroom on the nominal arm, less on a plant with more friction or
    resistance;
(c) has the paper's size: Table 6's RMS/RSD pairs imply reference RMS values of about
    0.87, 0.42 and 1.2 rad for base, shoulder and elbow; this path gives 0.87, 0.46 and
    1.28 rad (+0 %, +9 %, +7 %).

``check()`` recomputes (b) and (c); tests/test_study_scorbot.py asserts them.

Scenario files use it as ``[reference] kind = "study:scorbot"`` (key ``dt``): this module
registers that kind when imported.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from armbench.io.references import register_reference
from armbench.motion.trajectory import CartesianViaPoints, Sampled, to_joint_trajectory

_FAST = np.arange(10.5, 13.51, 0.25)  # the base's swing, sampled every 0.25 s
TIMES = np.concatenate([[0.0, 3.0, 6.0, 9.0], _FAST, [16.0, 19.0, 22.0, 24.0]])
_KNOTS = [0.0, 3.0, 6.0, 9.0, 10.5, 12.0, 13.5, 16.0, 19.0, 22.0, 24.0]
POSTURES = np.stack(
    [
        np.concatenate(
            [
                [0.20, 0.40, 0.55, 0.30],
                0.6 + np.tanh((_FAST - 11.9) / 0.4),
                [1.30, 0.95, 0.80, 0.80],
            ]
        ),
        np.interp(
            TIMES, _KNOTS, [0.55, 0.35, 0.60, 0.45, 0.35, 0.30, 0.40, 0.55, 0.40, 0.50, 0.45]
        ),
        np.interp(
            TIMES, _KNOTS, [1.45, 1.05, 1.55, 1.30, 1.10, 1.00, 1.20, 1.50, 1.15, 1.35, 1.25]
        ),
    ],
    axis=1,
)
TABLE6_REFERENCE_RMS = (0.87, 0.42, 1.2)  # implied by Table 6's RMS / RSD [rad]


def via_points() -> np.ndarray:
    """The Cartesian via points (11 x 3, metres), from Eq. (1) at ``POSTURES``."""
    from armbench.model.robots.scorbot import fk_position

    return np.array([fk_position(q) for q in POSTURES])


def cartesian_path() -> CartesianViaPoints:
    return CartesianViaPoints(via_points(), TIMES)


@lru_cache(maxsize=4)
def joint_reference(dt: float = 0.01) -> Sampled:
    """The joint reference: the Cartesian path through the analytic IK (elbow up)."""
    from armbench.model.robots import load

    robot = load("scorbot-er-v-plus")
    return to_joint_trajectory(
        cartesian_path(), lambda p, qg: robot.ik(p, q0=qg, branch="up"), dt=dt
    )


def check(dt: float = 1e-3) -> dict[str, np.ndarray | float]:
    """The path's figures: reference RMS per joint, the time of the base's peak speed,
    that speed, and the base voltage there under the nominal inverse model (rigid arm:
    ``robot.inverse_dynamics`` plus the rotor inertia and the rotor friction
    :func:`armbench.model.terms.rotor_damping`, through the electrical inverse
    :func:`armbench.model.terms.voltage_for_torque`)."""
    from armbench.model import terms
    from armbench.model.robots import load

    robot = load("scorbot-er-v-plus")
    t = np.arange(0.0, 24.0 + dt / 2, dt)
    q, qd, qdd = joint_reference().evaluate(t)
    k = int(np.argmax(np.abs(qd[:, 0])))
    a = robot.actuators[0]
    tau = robot.inverse_dynamics(q[k], qd[k], qdd[k])[0] + robot.reflected_inertia[0] * qdd[k, 0]
    tau += terms.rotor_damping(qd[k, 0], a.ratio, a.motor.Bm)
    V = terms.voltage_for_torque(tau, qd[k, 0], a.ratio, a.motor.Kt, a.motor.Ke, a.motor.R)
    return {
        "rms": np.sqrt(np.mean(q**2, axis=0)),
        "t_base_peak": float(t[k]),
        "base_peak_speed": float(abs(qd[k, 0])),
        "base_voltage_at_peak": float(abs(V)),
    }


register_reference(
    "study:scorbot",
    joint_reference,
    summary="the SCORBOT study's 24 s Cartesian path through the analytic IK (elbow up)",
)
