"""The reference of the 2-link study: the one the thesis "Control of a robot manipulator"
tests its computed-torque and adaptive controllers with (section 4: "signal references
theta1 and theta2 as sin(t) and cos(t) for link 1 and link 2"). A study's reference lives
with its study; this module is light (no controller is imported), so the reference kind
``study:planar-2link`` registers without importing the study.
"""

from __future__ import annotations

import math

from armbench.motion.trajectory import Sinusoid

__all__ = ["thesis_reference"]


def thesis_reference() -> Sinusoid:
    """theta1 = sin t, theta2 = cos t [rad]; cos t is written as sin(t + pi/2), evaluated
    exactly (see :class:`~armbench.motion.trajectory.Sinusoid`)."""
    return Sinusoid(amplitude=[1.0, 1.0], omega=[1.0, 1.0], phase=[0.0, math.pi / 2])
