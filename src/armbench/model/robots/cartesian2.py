"""Two-DOF Cartesian (PP) arm: the hybrid position/force control example of the textbook.

Source: the textbook chapter "Robotics Unit 3: Control of manipulators", section 8.13.1 and
Fig. 8.20 ("A 2-DOF Cartesian manipulator contacting a surface"), Fig. 8.21 and the
selection matrices of Eq. (8.83).

* Structure (Fig. 8.20): two prismatic joints along orthogonal axes, lined up with the
  constraint frame {c}: joint 1 moves link 1 along the base x axis, joint 2 moves link 2
  along y relative to link 1. The tool is the end of link 2, at (q1, q2, 0): x is the
  position-controlled direction, y the force-controlled (surface-normal) one in the
  example (C = diag(1, 0), C' = diag(0, 1)).
* "each link has mass m and slides on frictionless linear bearings": no friction, and m is
  not given. Chosen: m = 1 kg per link. Joint 1 carries both links, so the mass matrix is
  diag(2 m, m), constant, with no Coriolis terms.
* Gravity: the example does not mention it; the arm is taken to work in a horizontal
  plane, gravity (0, 0, -g) normal to both joint axes, so g(q) = 0 (option ``g`` sets its
  size; a vertical-plane variant would need gravity along -y: ``gravity_axis="y"``).
* Rotational inertias do not enter the dynamics (the links only translate); each link is
  given that of a uniform 0.1 m cube, m s^2 / 6, so that exported models are physical.
* Travel: 0..1 m on both joints (chosen). No actuators (the example commands forces).
"""

from __future__ import annotations

import math

import numpy as np

from armbench.model.robot import Link, Robot
from armbench.util.errors import UnreachableError, ValidationError

MASS = 1.0
TRAVEL = (0.0, 1.0)
CUBE = 0.1
G0 = 9.81


def build(
    *,
    m: float | tuple[float, float] = MASS,
    g: float = G0,
    gravity_axis: str = "z",
    travel: tuple[float, float] = TRAVEL,
) -> Robot:
    if np.ndim(m) > 1 or np.size(m) not in (1, 2):
        raise ValidationError("m", f"one mass or one per link (2), got {m!r}")
    masses = np.broadcast_to(np.asarray(m, dtype=float), (2,)).tolist()
    if gravity_axis not in ("y", "z"):
        raise ValidationError("gravity_axis", f"must be 'y' or 'z', got {gravity_axis!r}")
    gravity = (0.0, -float(g), 0.0) if gravity_axis == "y" else (0.0, 0.0, -float(g))
    links = [
        Link(
            name=f"link{i + 1}",
            joint_type="prismatic",
            placement=np.eye(4),
            axis=axis,
            mass=mi,
            com=np.zeros(3),
            inertia=np.eye(3) * abs(mi) * CUBE**2 / 6,  # Link rejects mi <= 0 by name
            q_min=float(travel[0]),
            q_max=float(travel[1]),
            qd_max=1.0,
            tau_max=100.0,
            index=i,
        )
        for i, (mi, axis) in enumerate(
            zip(masses, (np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])), strict=True)
        )
    ]
    return Robot("cartesian-2", links, gravity=gravity, doc=__doc__ or "", analytic_ik=ik)


def ik(
    robot: Robot, p: np.ndarray, *, q0: np.ndarray | None = None, branch: str | None = None
) -> np.ndarray:
    """q = (x, y): the joints are the Cartesian coordinates of the tool (z must be 0)."""
    x, y, z = (float(v) for v in p)
    q = np.array([x, y])
    ok = abs(z) < 1e-12 and np.all(q >= robot.q_min - 1e-12) and np.all(q <= robot.q_max + 1e-12)
    if not ok or not all(math.isfinite(v) for v in (x, y, z)):
        raise UnreachableError(
            f"IK target ({x:.4g}, {y:.4g}, {z:.4g}) m is out of reach of {robot.name}: "
            f"x in [{robot.q_min[0]:.4g}, {robot.q_max[0]:.4g}] m, "
            f"y in [{robot.q_min[1]:.4g}, {robot.q_max[1]:.4g}] m, z = 0 "
            f"(reach {robot.reach():.4g} m)"
        )
    return np.clip(q, robot.q_min, robot.q_max)
