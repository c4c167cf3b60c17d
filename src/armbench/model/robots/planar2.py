"""Two-link planar elbow arm in a vertical plane: the thesis arm.

Source: the thesis "Control of a robot manipulator" ("the thesis"),
section 2.8-2.10, Eqs. (II.1)-(II.27), Lagrange formulation.

* Model structure (Eqs. II.1-II.14): link 1 carries a mass m1 at distance l1 from joint 1
  with moment of inertia I1 about its centre of mass; joint 2 sits at l12 = l1 + a1 along
  link 1; link 2 carries m2 at distance l2 from joint 2 with moment I2. Angles: theta1
  from the horizontal, theta2 relative to link 1 (Fig. 2.5, Eq. II.2). The potential
  energy m g y (Eq. II.13) makes y the upward vertical, so the arm moves in the vertical
  x-y plane with gravity (0, -g, 0); both joint axes are z.
* Dynamics (Eq. II.27 and the coefficients after it)::

      M11 = I1 + I2 + m1 l1^2 + m2 (l12^2 + l2^2 + 2 l12 l2 c2)
      M12 = M21 = I2 + m2 (l2^2 + l12 l2 c2),   M22 = I2 + m2 l2^2
      C qd = [-m2 l12 l2 s2 (2 qd1 qd2 + qd2^2),  m2 l12 l2 s2 qd1^2]
      G = [m1 g l1 c1 + m2 g (l12 c1 + l2 c12),  m2 g l2 c12]

  (:func:`thesis_dynamics`). The thesis's simulation model (Eq. III.23) is the special
  case of point masses at the link ends, I1 = I2 = 0 and a1 = 0 (l12 = l1), which is the
  default here. III.23 as extracted prints (m1 + m2) l2^2 in M11 and m2 l2 l2 c12 in g2
  (a lost g); Eq. II.27's coefficients are the consistent ones and are used.
* Values: the thesis gives no link values ("link values not given", SOURCES.md). Chosen:
  m1 = m2 = 1 kg, l1 = l2 = 1 m, a1 = 0, I1 = I2 = 0 (point masses: a point mass has zero
  inertia about its centre, which :class:`~armbench.model.robot.Link` accepts), g = 9.81 m/s^2.
  A non-zero I_i is given the tensor of a slender rod along the link, diag(0, I_i, I_i).
* Friction: Eq. (III.1) adds a viscous term F(qd) = diag(fv) qd whose values the thesis
  does not give; the default is frictionless (``fv = 0``), matching Eq. (II.27).
* The tool point is the link-2 mass point (x2, y2) of Eq. (II.2). Joint ranges +-pi;
  no actuators (the thesis commands joint torques directly).
"""

from __future__ import annotations

import math
import warnings
from typing import Any

import numpy as np

from armbench.model.robot import DH, Robot
from armbench.util.errors import SingularityWarning, UnreachableError, ValidationError

M1, M2 = 1.0, 1.0
L1, L2 = 1.0, 1.0
A1 = 0.0
G0 = 9.81


def _params(robot: Robot) -> tuple[float, float]:
    """(l12, l2) of a built planar arm, from its DH table."""
    dh = robot.dh
    return float(dh[0].a), float(dh[1].a)


def build(
    *,
    m1: float = M1,
    m2: float = M2,
    l1: float = L1,
    l2: float = L2,
    a1: float = A1,
    I1: float = 0.0,
    I2: float = 0.0,
    g: float = G0,
    fv: float | tuple[float, float] = 0.0,
) -> Robot:
    """The thesis arm; keyword arguments are the thesis's symbols (see the module doc)."""
    for name, v in (("l1", l1), ("l2", l2)):
        if not (math.isfinite(v) and v > 0):
            raise ValidationError(name, f"must be a positive length (m), got {v!r}")
    l12 = l1 + a1
    if not l12 > 0:
        raise ValidationError("a1", f"l12 = l1 + a1 must be positive, got {l12!r}")
    for name, v in (("I1", I1), ("I2", I2)):
        if not (math.isfinite(v) and v >= 0):
            raise ValidationError(name, f"must be >= 0 (kg m^2), got {v!r}")
    if np.ndim(fv) > 1 or np.size(fv) not in (1, 2):
        raise ValidationError("fv", f"one viscous coefficient or one per joint (2), got {fv!r}")
    fvs = np.broadcast_to(np.asarray(fv, dtype=float), (2,)).tolist()
    dh = [DH(a=l12, alpha=0.0, d=0.0), DH(a=l2, alpha=0.0, d=0.0)]
    # DH frame {i} sits at the far end of link i, x along the link
    bodies: list[dict[str, Any]] = [
        dict(
            name="link1",
            mass=m1,
            com=np.array([l1 - l12, 0.0, 0.0]),
            inertia=np.diag([0.0, I1, I1]),
            Fv=fvs[0],
        ),
        dict(
            name="link2",
            mass=m2,
            com=np.zeros(3),
            inertia=np.diag([0.0, I2, I2]),
            Fv=fvs[1],
        ),
    ]
    return Robot.from_dh(
        "planar-2link",
        dh,
        bodies,
        convention="standard",
        gravity=(0.0, -float(g), 0.0),
        doc=__doc__ or "",
        analytic_ik=ik,
    )


def thesis_dynamics(
    q: np.ndarray,
    qd: np.ndarray,
    *,
    m1: float = M1,
    m2: float = M2,
    l1: float = L1,
    l2: float = L2,
    a1: float = A1,
    I1: float = 0.0,
    I2: float = 0.0,
    g: float = G0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(M, C qd, G) of Eq. (II.27) in closed form, an independent check of the model."""
    q1, q2 = (float(v) for v in q)
    qd1, qd2 = (float(v) for v in qd)
    l12 = l1 + a1
    c1, c2, s2, c12 = math.cos(q1), math.cos(q2), math.sin(q2), math.cos(q1 + q2)
    M11 = I1 + I2 + m1 * l1**2 + m2 * (l12**2 + l2**2 + 2 * l12 * l2 * c2)
    M12 = I2 + m2 * (l2**2 + l12 * l2 * c2)
    M22 = I2 + m2 * l2**2
    h = -m2 * l12 * l2 * s2  # h122 = h112 = -h211
    Cqd = np.array([2 * h * qd1 * qd2 + h * qd2**2, -h * qd1**2])
    G = np.array(
        [m1 * g * l1 * c1 + m2 * g * (l12 * c1 + l2 * c12), m2 * g * l2 * c12],
    )
    return np.array([[M11, M12], [M12, M22]]), Cqd, G


def ik(
    robot: Robot, p: np.ndarray, *, q0: np.ndarray | None = None, branch: str | None = None
) -> np.ndarray:
    """Analytic inverse kinematics of the tool point (x, y, 0) (law of cosines).

    c2 = (x^2 + y^2 - l12^2 - l2^2) / (2 l12 l2); theta2 = -acos(c2) for ``branch="up"``
    (the default: the elbow on the counter-clockwise side of the shoulder-target line,
    i.e. above it for a target in front, x > 0), +acos(c2) for "down";
    theta1 = atan2(y, x) - atan2(l2 s2, l12 + l2 c2).
    """
    x, y, z = (float(v) for v in p)
    branch = branch or "up"
    if branch not in ("up", "down"):
        raise ValidationError("branch", f"must be 'up' or 'down', got {branch!r}")
    l12, l2 = _params(robot)
    lo, hi = abs(l12 - l2), l12 + l2
    r = math.hypot(x, y)
    if abs(z) > 1e-9 * max(1.0, hi):
        raise UnreachableError(
            f"IK target ({x:.4g}, {y:.4g}, {z:.4g}) m is out of reach of {robot.name}: "
            f"the arm moves in the plane z = 0 (reach {hi:.4g} m)"
        )
    c2 = (r * r - l12 * l12 - l2 * l2) / (2 * l12 * l2)
    if c2 > 1 + 1e-12 or c2 < -1 - 1e-12:
        raise UnreachableError(
            f"IK target ({x:.4g}, {y:.4g}, {z:.4g}) m is out of reach of {robot.name}: "
            f"its distance from the shoulder {r:.4g} m must lie in [{lo:.4g}, {hi:.4g}] m "
            f"(reach {hi:.4g} m)"
        )
    c2 = min(1.0, max(-1.0, c2))
    s2 = math.sqrt(1.0 - c2 * c2) * (-1.0 if branch == "up" else 1.0)
    if abs(s2) < 1e-6:
        warnings.warn(
            "IK target at the workspace boundary (elbow straight or folded): singular",
            SingularityWarning,
            stacklevel=3,
        )
    if r < 1e-9:
        warnings.warn(
            "IK target at the shoulder: theta1 is free (singular); keeping q0[0]",
            SingularityWarning,
            stacklevel=3,
        )
        th1 = 0.0 if q0 is None else float(q0[0])
    else:
        th1 = math.atan2(y, x) - math.atan2(l2 * s2, l12 + l2 * c2)
    th1 = math.atan2(math.sin(th1), math.cos(th1))  # into (-pi, pi], the joint range
    return np.array([th1, math.atan2(s2, c2)])
