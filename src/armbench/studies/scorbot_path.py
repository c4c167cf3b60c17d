"""The SCORBOT study's 24 s Cartesian path (the paper's Fig. 8 is not given numerically).

Eleven Cartesian via points of the tool in the base frame (metres), visited at the listed
times and joined by a cubic spline with zero end velocities (``CartesianViaPoints``),
turned into joint references by the paper's analytic inverse kinematics, Eqs. (2)-(4),
elbow-up branch. The points were chosen as the forward kinematics, Eq. (1), of the joint
postures in ``POSTURES`` so that the path (a) stays inside the workspace, about 0.25 m
above the table, (b) moves the base fastest between 10.5 and 13.5 s (peak base speed
0.56 rad/s at t = 11.5 s), as the paper's Fig. 9 does around 10-14 s, and (c) has the
paper's size: Table 6's RMS/RSD pairs imply reference RMS values of about 0.87, 0.42 and
1.2 rad for base, shoulder and elbow; this path gives 0.96, 0.46 and 1.29 rad (+10 %, +10 %,
+8 %). It needs at most 12.2 V of the 19.1 V supply (shoulder, against gravity) before any
disturbance.

Scenario files use it as ``[reference] kind = "study:scorbot"`` (key ``dt``): this module
registers that kind when imported.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from ..io.references import register_reference
from ..trajectory import CartesianViaPoints, Sampled, to_joint_trajectory

TIMES = np.array([0.0, 3.0, 6.0, 9.0, 10.5, 12.0, 13.5, 16.0, 19.0, 22.0, 24.0])
POSTURES = np.array(
    [
        [0.35, 0.55, 1.45],
        [0.55, 0.35, 1.05],
        [0.70, 0.60, 1.55],
        [0.45, 0.45, 1.30],
        [0.20, 0.35, 1.10],
        [0.90, 0.30, 1.00],
        [1.55, 0.40, 1.20],
        [1.45, 0.55, 1.50],
        [1.10, 0.40, 1.15],
        [0.95, 0.50, 1.35],
        [0.95, 0.45, 1.25],
    ]
)


def via_points() -> np.ndarray:
    """The Cartesian via points (11 x 3, metres), from Eq. (1) at ``POSTURES``."""
    from ..robots.scorbot import fk_position

    return np.array([fk_position(q) for q in POSTURES])


def cartesian_path() -> CartesianViaPoints:
    return CartesianViaPoints(via_points(), TIMES)


@lru_cache(maxsize=4)
def joint_reference(dt: float = 0.01) -> Sampled:
    """The joint reference: the Cartesian path through the analytic IK (elbow up)."""
    from ..robots import load

    robot = load("scorbot-er-v-plus")
    return to_joint_trajectory(
        cartesian_path(), lambda p, qg: robot.ik(p, q0=qg, branch="up"), dt=dt
    )


register_reference(
    "study:scorbot",
    joint_reference,
    summary="the SCORBOT study's 24 s Cartesian path through the analytic IK (elbow up)",
)
