"""A pendulum: a point mass m [kg] on a massless rod of length l [m], one revolute joint
with viscous friction B [N m s/rad], swinging in the vertical x-y plane (angle from the
horizontal), driven in joint torque."""

from __future__ import annotations

import numpy as np

from armbench.model import robots
from armbench.model.robot import DH, Robot


def build(*, m: float = 1.0, l: float = 0.5, B: float = 0.05, g: float = 9.81) -> Robot:  # noqa: E741
    """The pendulum with these constants (``armbench.model.robots.load("pendulum", m=2.0)``)."""
    tip = dict(name="bob", mass=m, com=np.zeros(3), inertia=np.zeros((3, 3)), Fv=B)
    return Robot.from_dh(
        "pendulum",
        [DH(a=l, alpha=0.0, d=0.0)],  # the DH frame {1} sits at the rod's tip: the mass
        [tip],
        convention="standard",
        gravity=(0.0, -g, 0.0),
        doc=__doc__ or "",
    )


robots.register("pendulum", __name__)
