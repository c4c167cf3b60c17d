"""One-link arm with a point load at its end: textbook Example 8.4.

Source: the textbook chapter "Robotics Unit 3: Control of manipulators", Example 8.4 "The one link
manipulator" (Fig. 8.33, Eqs. 8.142-8.146).

* Model (Example 8.4): a homogeneous thin rod of mass m and length l turning about one
  horizontal joint in a vertical plane, carrying a load modelled as a point mass m_L at
  its distal end, with viscous friction B at the joint. There are no Coriolis or
  centrifugal terms (one axis), so::

      tau = I theta'' + B theta' + (m/2 + m_L) g l cos(theta),   I = (m/3 + m_L) l^2

  with theta measured from the horizontal (the gravity term goes with cos theta).
* Numbers: the example is worked symbolically; the extracted text gives no values for m,
  m_L, l or B. Chosen, documented values: l = 1 m, m = 1 kg, m_L = 1 kg, B = 0.1 N m s/rad,
  and g = 9.8 m/s^2, the textbook's value (Example 8.3, Eq. 8.140). With these
  I = 4/3 kg m^2 and the gravity torque amplitude (m/2 + m_L) g l = 14.7 N m.
* Realization: rod and load are one rigid body (they move together): mass m + m_L,
  centre of mass (m l/2 + m_L l) / (m + m_L) along the link, and the rod's inertia m l^2/12
  about its centre moved to that point by the parallel-axis theorem (the load adds none
  about itself). The arm moves in the vertical x-y plane, joint axis z, gravity
  (0, -g, 0); the tool is the link tip. The joint range is +-pi; no actuator (the example
  commands joint torque).
"""

from __future__ import annotations

import math

import numpy as np

from armbench.model.robot import DH, Robot
from armbench.util.errors import ValidationError

M_LINK = 1.0
M_LOAD = 1.0
LENGTH = 1.0
B = 0.1
G0 = 9.8


def build(
    *,
    m: float = M_LINK,
    m_load: float = M_LOAD,
    l: float = LENGTH,  # noqa: E741 - the textbook's symbol
    B: float = B,
    g: float = G0,
) -> Robot:
    """Example 8.4's arm; keyword arguments are the example's symbols."""
    if not (math.isfinite(l) and l > 0):
        raise ValidationError("l", f"must be a positive length (m), got {l!r}")
    if not (math.isfinite(m_load) and m_load >= 0):
        raise ValidationError("m_load", f"must be >= 0 (kg), got {m_load!r}")
    if not (math.isfinite(m) and m > 0):
        raise ValidationError("m", f"must be positive (kg), got {m!r}")
    mt = m + m_load
    xc = (m * l / 2 + m_load * l) / mt  # from the joint, along the link
    # rod about its own centre, moved to the combined centre; the point load adds m_L d^2
    i_t = m * l * l / 12 + m * (xc - l / 2) ** 2 + m_load * (l - xc) ** 2
    # DH frame {1} is at the link tip: com at xc - l along x
    body = dict(
        name="link",
        mass=mt,
        com=np.array([xc - l, 0.0, 0.0]),
        inertia=np.diag([0.0, i_t, i_t]),
        Fv=B,
    )
    return Robot.from_dh(
        "one-link",
        [DH(a=l, alpha=0.0, d=0.0)],
        [body],
        convention="standard",
        gravity=(0.0, -float(g), 0.0),
        doc=__doc__ or "",
    )


def textbook_dynamics(
    theta: float,
    *,
    m: float = M_LINK,
    m_load: float = M_LOAD,
    l: float = LENGTH,  # noqa: E741
    g: float = G0,
) -> tuple[float, float]:
    """(I, gravity torque) of Example 8.4 in closed form."""
    return (m / 3 + m_load) * l * l, (m / 2 + m_load) * g * l * math.cos(theta)
