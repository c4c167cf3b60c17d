"""Unimation PUMA 560, six joints: the classic consensus data set.

Sources: B. Armstrong, O. Khatib and J. Burdick, "The explicit dynamic model and inertial
parameters of the PUMA 560 arm", ICRA 1986 (AKB86); P. Corke and B. Armstrong-Helouvry,
"A search for consensus among model parameters reported for the PUMA 560 robot", ICRA 1994
(pp. 1608-1613), as tabulated in Corke's Robotics Toolbox (``mdl_puma560``, standard DH,
and ``mdl_puma560akb``, AKB86's modified DH); SOURCES.md, "Outside data".

* Kinematics, standard DH (Corke; Paul's sign of alpha, so q = 0 is the "L" pose)::

      joint  a [m]   alpha   d [m]
      1      0       +pi/2   0
      2      0.4318  0       0
      3      0.0203  -pi/2   0.15005
      4      0       +pi/2   0.4318
      5      0       -pi/2   0
      6      0       0       0

  The tool is the wrist flange frame {6}. ``build(base_height=0.672)`` raises the
  shoulder above the mounting surface, as in later toolbox versions.
* Rigid bodies (Corke's standard-DH table: masses from AKB86, centres of mass [m] in the
  DH link frames, principal moments [kg m^2] about the centre of mass, link-frame axes)::

      link  m      com                         Ixx      Iyy      Izz
      1     (13)   (0, 0, 0)                   (0.408)  0.35     (0.408)
      2     17.4   (-0.3638, 0.006, 0.2275)    0.13     0.524    0.539
      3     4.8    (-0.0203, -0.0141, 0.070)   0.066    0.066    0.0125
      4     0.82   (0, 0.019, 0)               1.8e-3   1.3e-3   1.8e-3
      5     0.34   (0, 0, 0)                   0.3e-3   0.4e-3   0.3e-3
      6     0.09   (0, 0, 0.032)               0.15e-3  0.15e-3  0.04e-3

  - Link 1: AKB86 measured only the moment about the joint axis (0.35 kg m^2; the axis is
    y of DH frame {1}) and no mass (the toolbox writes m1 = 0 and zero transverse moments,
    which is not a physical body). Chosen here: m1 = 13 kg, centre of mass on the axis
    (as the data has it), transverse moments those of a solid cylinder whose axial moment
    is 0.35 and whose height is its diameter: 7/6 * 0.35 = 0.408 kg m^2 (the triangle
    inequality holds). With the base fixed and the centre of mass on the axis, neither
    m1 nor the transverse moments enter the joint torques; they only change the total
    mass.
  - Link 3: the standard-DH table prints Iyy = 0.086, which breaks the triangle
    inequality (0.066 + 0.0125 < 0.086: no rigid body has these moments). The toolbox's
    modified-DH table of the same AKB86 data (``mdl_puma560akb``: Ixx = 0.066,
    Iyy = 0.0125, Izz = 0.066, its y and z swapped relative to the standard frames) gives
    0.066, which is used.
* Actuators (consensus data): rotor inertia Jm = 200e-6 kg m^2 (joints 1-3) and 33e-6
  (4-6); gear ratios 62.6111, 107.815, 53.7063, 76.0364, 71.923, 76.686. The toolbox signs
  joints 1 and 3 negative (-62.6111, -53.7063): that is the motor's sense of rotation
  relative to the joint and does not change any joint-side quantity, so magnitudes are
  used (``Actuator.gear_ratio`` must be > 0).
* Friction (consensus data, measured at the motor): viscous B = 1.48e-3, 0.817e-3,
  1.38e-3, 71.2e-6, 82.6e-6, 36.7e-6 N m s/rad; Coulomb Tc+ / Tc- = 0.395/0.435,
  0.126/0.071, 0.132/0.105, 11.2e-3/16.9e-3, 9.26e-3/14.5e-3, 3.96e-3/10.5e-3 N m for
  positive / negative motion. Reflected to the joint: Fv = G^2 B, Fc = |G| Tc, the
  positive level for positive joint motion (as the toolbox applies it, ignoring the gear
  sign). These are the joint friction (Link.Fv, Fc_pos, Fc_neg); the motors' own Bm is 0
  so that it is not counted twice.
* Motor electrical data (not in the consensus tables; documented choices): torque constant
  Kt = 0.228 N m/A for joints 1-3 (Corke, *Robotics, Vision and Control*, ch. 9, PUMA
  joint-2 motor; used for all three large motors), 0.0676 N m/A for the wrist motors
  (chosen, no source at hand: about 0.3 of the large motors' constant, as (33/200)^(2/3) = 0.30,
  the rotor-inertia ratio to the 2/3 power); Ke = Kt
  (SI); armature resistance 2.1 ohm (1-3) and 6.0 ohm (4-6), inductance 1 mH, supply
  40 V (chosen); current limit 3.95 A, the 0.9 N m motor torque limit of the same chapter
  divided by Kt (joints 1-3), and 3.95 A for the wrist motors too. Joint speed limits:
  the chapter's 165 rad/s motor speed divided by each gear ratio.
* Joint ranges (toolbox, after Wang & Chen 1991): +-160, -45..225, -225..45, -110..170,
  -100..100, +-266 deg.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from armbench.model.actuators import Actuator, DCMotor
from armbench.model.robot import DH, Robot, trans

A2, A3, D3, D4 = 0.4318, 0.0203, 0.15005, 0.4318
ALPHA = (math.pi / 2, 0.0, -math.pi / 2, math.pi / 2, -math.pi / 2, 0.0)
M1_CHOSEN = 13.0
IZZ1 = 0.35  # about the joint-1 axis (y of DH frame {1})
I1_TRANSVERSE = 7 / 6 * IZZ1
MASS = (M1_CHOSEN, 17.4, 4.8, 0.82, 0.34, 0.09)
COM = (
    (0.0, 0.0, 0.0),
    (-0.3638, 0.006, 0.2275),
    (-0.0203, -0.0141, 0.070),
    (0.0, 0.019, 0.0),
    (0.0, 0.0, 0.0),
    (0.0, 0.0, 0.032),
)
INERTIA = (
    (I1_TRANSVERSE, IZZ1, I1_TRANSVERSE),
    (0.13, 0.524, 0.539),
    (0.066, 0.066, 0.0125),
    (1.8e-3, 1.3e-3, 1.8e-3),
    (0.3e-3, 0.4e-3, 0.3e-3),
    (0.15e-3, 0.15e-3, 0.04e-3),
)
JM = (200e-6, 200e-6, 200e-6, 33e-6, 33e-6, 33e-6)
GEAR = (62.6111, 107.815, 53.7063, 76.0364, 71.923, 76.686)
GEAR_SIGN = (-1, 1, -1, 1, 1, 1)  # the toolbox's signs, documentation only
B_MOTOR = (1.48e-3, 0.817e-3, 1.38e-3, 71.2e-6, 82.6e-6, 36.7e-6)
TC_POS = (0.395, 0.126, 0.132, 11.2e-3, 9.26e-3, 3.96e-3)
TC_NEG = (0.435, 0.071, 0.105, 16.9e-3, 14.5e-3, 10.5e-3)
KT = (0.228, 0.228, 0.228, 0.0676, 0.0676, 0.0676)
R_ARM = (2.1, 2.1, 2.1, 6.0, 6.0, 6.0)
L_ARM = 1e-3
V_MAX = 40.0
I_MAX = 0.9 / 0.228
MOTOR_SPEED_MAX = 165.0
Q_RANGE_DEG = ((-160, 160), (-45, 225), (-225, 45), (-110, 170), (-100, 100), (-266, 266))


def build(*, base_height: float = 0.0, coulomb_velocity: float = 1e-3) -> Robot:
    dh = [
        DH(a=0.0, alpha=ALPHA[0], d=0.0),
        DH(a=A2, alpha=ALPHA[1], d=0.0),
        DH(a=A3, alpha=ALPHA[2], d=D3),
        DH(a=0.0, alpha=ALPHA[3], d=D4),
        DH(a=0.0, alpha=ALPHA[4], d=0.0),
        DH(a=0.0, alpha=ALPHA[5], d=0.0),
    ]
    bodies: list[dict[str, Any]] = []
    for i in range(6):
        motor = DCMotor(
            Kt=KT[i],
            Ke=KT[i],
            R=R_ARM[i],
            L=L_ARM,
            Jm=JM[i],
            Bm=0.0,
            V_max=V_MAX,
            I_max=I_MAX,
            name="PUMA 560 motor " + ("(large)" if i < 3 else "(wrist)"),
        )
        act = Actuator(motor, gear_ratio=GEAR[i], tachometer=False)  # encoders only (lecture)
        G = GEAR[i]
        bodies.append(
            dict(
                name=f"link{i + 1}",
                mass=MASS[i],
                com=np.array(COM[i]),
                inertia=np.diag(INERTIA[i]),
                q_min=math.radians(Q_RANGE_DEG[i][0]),
                q_max=math.radians(Q_RANGE_DEG[i][1]),
                qd_max=MOTOR_SPEED_MAX / G,
                tau_max=act.tau_max,
                Fv=G * G * B_MOTOR[i],
                Fc_pos=G * TC_POS[i],
                Fc_neg=G * TC_NEG[i],
                actuator=act,
            )
        )
    return Robot.from_dh(
        "puma560",
        dh,
        bodies,
        convention="standard",
        base=trans(z=base_height),
        doc=__doc__ or "",
        coulomb_velocity=coulomb_velocity,
    )
