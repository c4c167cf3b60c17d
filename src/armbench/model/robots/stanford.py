"""Stanford (Scheinman) arm, first three joints (R, R, P), with its motors and gears.

Sources:

* the thesis on model reference adaptive control of the Stanford manipulator with a rule-based
supervisor ("the thesis"), Appendix
  "Dynamic parameters of the Stanford manipulator" (links 1-3) and section 4.1 (the
  simulation uses the first three joints; the wrist is neglected). Some digits and all
  exponents of the third column were lost in the text extraction.
* Kinematics: Stanford AIM-177 (Paul, "Modelling, trajectory calculation and servoing of a
  computer controlled arm", 1972, Fig. 2.3), standard DH as in Corke's Robotics Toolbox
  (``mdl_stanford``)::

      joint  theta       d      a   alpha
      1      q1          0.412  0   -pi/2
      2      q2          0.154  0   +pi/2
      3      -pi/2       q3     0   0        (prismatic)

  Later Python versions of the toolbox give link 3 a = 0.0203 m, which is the PUMA 560's
  a3 (a copy slip): a = 0 here, as in the toolbox's original table and in AIM-177.
* Link data (thesis Appendix; the same numbers as Paul, *Robot Manipulators*, 1981,
  Tables 6.5/6.6), in the DH link frames, inertias about the centre of mass [kg m^2]::

      link  m [kg]  com [m]                 Ixx    Iyy    Izz
      1     9.29    (0, 0.0175, -0.1105)    0.276  0.255  0.071
      2     5.01    (0, -0.1054, 0)         0.108  0.018  0.100
      3     4.25    (0, 0, -0.6447)         2.51   2.51   0.006

  The toolbox's (Paul's) centres of mass of links 2 and 3 read -1.054 and -6.447 m, unit
  slips by a factor of ten (a 1 m offset on the 0.15 m shoulder link is impossible); the
  thesis prints -0.1054 and -0.64: its -0.64 is completed to -0.6447 with Paul's digits.
* Actuators (thesis Appendix): motor inertia Jm = 5.65e-5, 2.33e-4, 2.05e-5 kg m^2;
  motor-side viscous friction Bv = 8.09e-5, 3.03e-4, 3.11e-5 N m s/rad; gear ratio
  N = 100, 100, 82.9 (joint 3: motor rad per metre of boom travel); torque constant
  kt = 4.3e-2, 1.02e-1, 2.83e-2 N m/A; back-EMF constant Kb = 4.2e-2, 1.01e-1, 3.03e-2
  V s/rad. The exponents of the joint-3 entries are lost; -5, -5, -2, -2 are reasoned from
  the other two motors: Kb ~ kt as for joints 1-2, Bv/Jm ~ 1.4 (1.43, 1.30; here 1.52),
  Jm/kt^2 ~ 0.03 (0.031, 0.022; here 0.026). Bv is the motor-shaft friction of the
  thesis's Eq. (3.14), so it is the motor's Bm (reflected as N^2 Bm) and the links carry
  no separate joint friction.
* Not in the thesis (chosen, documented): armature resistance R = 1 ohm; inductance 0 (the
  thesis's joint model, Eq. 3.14, is first order); supply limit 48 V; current limits 10,
  10, 45 A: the boom's 45 A (106 N at 2.35 N/A) holds it vertical with the thesis' 5.4 kg
  cube (4.25 + 5.4 kg: 94.7 N needs 40.3 A), which its grasp case needs; 48 V drives the
  45 A through R = 1 ohm at stall (a 30 V supply would cap it at 30 A, 70 N).
  Joint ranges +-170 deg (toolbox) and 12-50 in of boom travel (toolbox: 12 + 38 in);
  speed limits 3 rad/s, 3 rad/s, 1 m/s.

Joint 1 is vertical (z0 up), so it carries no gravity torque; at q = 0 the boom points
up along z0.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from armbench.model.actuators import Actuator, DCMotor
from armbench.model.robot import DH, Robot

D1, D2 = 0.412, 0.154
INCH = 0.0254
MASS = (9.29, 5.01, 4.25)
COM = ((0.0, 0.0175, -0.1105), (0.0, -0.1054, 0.0), (0.0, 0.0, -0.6447))
INERTIA = ((0.276, 0.255, 0.071), (0.108, 0.018, 0.100), (2.51, 2.51, 0.006))
JM = (5.65e-5, 2.33e-4, 2.05e-5)
BV = (8.09e-5, 3.03e-4, 3.11e-5)
GEAR = (100.0, 100.0, 82.9)
KT = (4.3e-2, 1.02e-1, 2.83e-2)
KB = (4.2e-2, 1.01e-1, 3.03e-2)
R_ARM = 1.0
V_MAX = 48.0
I_MAX = (10.0, 10.0, 45.0)
Q_RANGE = (
    (-math.radians(170), math.radians(170)),
    (-math.radians(170), math.radians(170)),
    (12 * INCH, 50 * INCH),
)
QD_MAX = (3.0, 3.0, 1.0)


def motors() -> tuple[DCMotor, ...]:
    return tuple(
        DCMotor(
            Kt=KT[i],
            Ke=KB[i],
            R=R_ARM,
            L=0.0,
            Jm=JM[i],
            Bm=BV[i],
            V_max=V_MAX,
            I_max=I_MAX[i],
            name=f"Stanford arm motor {i + 1}",
        )
        for i in range(3)
    )


def build(*, coulomb_velocity: float = 1e-3) -> Robot:
    dh = [
        DH(a=0.0, alpha=-math.pi / 2, d=D1),
        DH(a=0.0, alpha=math.pi / 2, d=D2),
        DH(a=0.0, alpha=0.0, d=0.0, theta=-math.pi / 2, joint_type="prismatic"),
    ]
    bodies: list[dict[str, Any]] = []
    for i, (name, motor) in enumerate(zip(("base", "shoulder", "boom"), motors(), strict=True)):
        act = Actuator(motor, gear_ratio=GEAR[i])
        bodies.append(
            dict(
                name=name,
                mass=MASS[i],
                com=np.array(COM[i]),
                inertia=np.diag(INERTIA[i]),
                q_min=Q_RANGE[i][0],
                q_max=Q_RANGE[i][1],
                qd_max=QD_MAX[i],
                tau_max=act.tau_max,
                actuator=act,
            )
        )
    return Robot.from_dh(
        "stanford",
        dh,
        bodies,
        convention="standard",
        doc=__doc__ or "",
        coulomb_velocity=coulomb_velocity,
    )
