"""SCORBOT-ER V plus, first three joints (base, shoulder, elbow).

Sources (the paper "Trajectory Tracking and Disturbance Rejection Performance Analysis of Classical
and Advanced Controllers for a SCORBOT Robot", "the paper"):

* Kinematics: standard DH reproducing the paper's forward kinematics, Eq. (1)::

      joint  a      alpha  d      theta
      1      0      +pi/2  l1     q1
      2      l2     0      0      q2
      3      l3     0      0      -q3    (the elbow enters as theta2 - theta3)

  so that the tool point is ((l2 c2 + l3 c23) c1, (l2 c2 + l3 c23) s1, l1 + l2 s2 + l3 s23)
  with c23 = cos(q2 - q3). The elbow joint's axis is therefore -z in DH terms.
* Link data, Table 1: l = 0.32, 0.22, 0.22 m; lc = 0, 0.052, 0.1376 m (from the joint to
  the centroid, along the link); m = 7.1402, 2.2483, 1.957 kg; Izz = 0.04624, 0.02595,
  0.03616 kg m^2 about the centroid, parallel to each joint's axis; viscous friction
  Fv = 0.025 N m s/rad; Coulomb friction 0.05 N m in both directions (F_eca, F_ecb).
* Inertia components the paper does not give (reasoned, not sourced): links 2 and 3 are
  taken as bodies of revolution about their long axis (x of the DH frame): the second
  transverse moment equals the tabulated Izz, the axial moment is that of a 4 cm radius
  solid cylinder of the link's mass, m r^2 / 2. Link 1 (the base column, which only turns
  about the vertical) has its tabulated moment about the vertical; its horizontal moments
  (dynamically irrelevant) are those of a 0.1 m radius, 0.32 m tall cylinder. The paper's
  Appendix A (not self-consistent, see SOURCES.md) is not used; the dynamics follow from
  these rigid bodies through Pinocchio.
* Actuators: PITTMAN GM9413 DC gear motors on all three joints (paper, section 2). Motor
  constants as seen in public simulation code (SOURCES.md, "Outside data"): Kt = Ke =
  0.0395 N m/A, R = 8.33 ohm, L = 6.17 mH, Jm = 2.80e-6 kg m^2, Bm = 7.6e-7 N m s/rad, 96
  encoder counts per motor revolution. Gearhead 127.7:1 (GM9413G608, as on the SCORBOT
  ER-III's axes 1-3). Belt ratios (not published for the ER V plus) are reasoned from the
  SCORBOT-ER V controller's encoder scales: 90 deg per 3831 counts on axis 1 and per 3065
  counts on axes 2-3 give 15324 and 12260 counts per joint turn, i.e. total reductions of
  159.6 and 127.7 at 96 counts per motor turn: a 1.25:1 belt on the base and 1:1 belts on
  shoulder and elbow. Supply limit 19.1 V (the paper's fuzzy output universe, Table 4);
  current limit 2.5 A, just above the 19.1 V stall current (2.29 A), so the voltage limit
  binds as in the paper.
* Joint ranges of the ER V plus: base +-155 deg, shoulder -35..+130 deg, elbow +-130 deg.

Realistic plant (``PlantOptions(preset="scorbot-er-v-plus/realistic")``, or
:func:`realistic_settings`; the plants of the study are drawn from :func:`draw_plant`). The
values are chosen and reasoned, not published for the ER V plus:

* Two-inertia joints (:class:`armbench.model.actuators.Drivetrain`): the encoder sits on the motor
  shaft, before the gearhead's backlash and the belt's compliance. Stiffness at the joint
  ``STIFFNESS`` = 2000 / 2500 / 1500 N m/rad: two spans of a 10 mm timing belt (specific
  stiffness ~1.5e5 N per unit strain) of 0.15 m over a 30-40 mm radius joint pulley give
  K = 2 c r^2 / L = 1800-3200 N m/rad, softened by the gearhead's own compliance. With the
  rotor's N^2 Jm = 0.071 / 0.046 / 0.046 kg m^2 the locked-link resonance sqrt(K / N^2 Jm)
  lies at 27 / 37 / 29 Hz, and the gravity torques (up to ~8 N m on the shoulder) deflect
  the links by 2-4 mrad that the motor encoders cannot see. Damping ``DAMPING`` 2.4 / 2.1
  / 1.7 N m s/rad (10 % of critical on the motor side). Backlash half-width
  ``BACKLASH`` = 0.5 mrad (total play 1 mrad = 0.057 deg, two encoder counts): the arm's
  stated repeatability of +-0.2 mm at 0.4-0.6 m reach is 0.3-0.5 mrad, which bounds the
  play that survives a gravity preload on shoulder and elbow. Range drawn: 0.25-1 mrad.
* Friction with static friction and the Stribeck curve
  (:func:`armbench.model.terms.friction_stribeck`): Fs = 1.5 Fc (a typical breakaway ratio for
  geared joints, Armstrong-Helouvry et al. 1994), Stribeck velocity 0.02 rad/s at the
  joint. The sign's tanh width is 2 mrad/s (``REALISTIC_COULOMB_VELOCITY``): with the
  rotor inertia off the link, 1 mrad/s at twice Table 1's friction would put one RK4 step
  per 1 ms sample at h Fs / (v_c J) = 2.4 on the elbow (link inertia 0.062 kg m^2 at
  -15 %), too near RK4's stability limit of 2.8; 2 mrad/s halves it.
* One sample (1 ms) of computation delay, the 19.1 V amplifier limit (the motor's).
* Uncertainty family (:data:`UNCERTAINTY`, :func:`draw_plant`): masses, centres of mass
  and inertias +-15 %, friction (viscous, Coulomb and static together) 0.5-2x, motor
  resistance +-10 %, Kt and Ke +-5 % (independently), stiffness 0.6-1.4x, backlash
  0.25-1 mrad, each uniform and per joint. Plant i of a family is a pure function of
  (seed, i).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import replace
from typing import Any

import numpy as np

from armbench.model.actuators import Actuator, DCMotor, Drivetrain
from armbench.model.robot import DH, Robot
from armbench.util.errors import SingularityWarning, UnreachableError, ValidationError

L1, L2, L3 = 0.32, 0.22, 0.22
LC = (0.0, 0.052, 0.1376)
MASS = (7.1402, 2.2483, 1.957)
IZZ = (0.04624, 0.02595, 0.03616)
FV, FC = 0.025, 0.05

PITTMAN_GM9413 = DCMotor(
    Kt=0.0395,
    Ke=0.0395,
    R=8.33,
    L=6.17e-3,
    Jm=2.80e-6,
    Bm=7.6e-7,
    V_max=19.1,
    I_max=2.5,
    name="PITTMAN GM9413",
)
GEAR = 127.7
BELT = (1.25, 1.0, 1.0)
ENCODER_COUNTS = 96


def _link_inertia(i: int) -> np.ndarray:
    m = MASS[i]
    if i == 0:  # column: moment about the vertical (y1) from Table 1
        ih = m * (3 * 0.1**2 + 0.32**2) / 12
        return np.diag([ih, IZZ[0], ih])
    return np.diag([m * 0.04**2 / 2, IZZ[i], IZZ[i]])


# realistic plant (module doc)
STIFFNESS = (2000.0, 2500.0, 1500.0)  # [N m/rad] at the joint
DAMPING = (2.4, 2.1, 1.7)  # [N m s/rad]
BACKLASH = (0.5e-3, 0.5e-3, 0.5e-3)  # half-width of the dead zone [rad]
STRIBECK_RATIO, STRIBECK_VELOCITY = 1.5, 0.02
REALISTIC_COULOMB_VELOCITY = 2e-3
UNCERTAINTY = {
    "mass": (0.85, 1.15),
    "com": (0.85, 1.15),
    "inertia": (0.85, 1.15),
    "friction": (0.5, 2.0),
    "R": (0.9, 1.1),
    "Kt": (0.95, 1.05),
    "Ke": (0.95, 1.05),
    "stiffness": (0.6, 1.4),
    "backlash": (0.25e-3, 1.0e-3),  # absolute half-width [rad]
}


def build(
    *,
    coulomb_velocity: float = 1e-3,
    mass: Any = 1.0,
    com: Any = 1.0,
    inertia: Any = 1.0,
    friction: Any = 1.0,
    R: Any = 1.0,
    Kt: Any = 1.0,
    Ke: Any = 1.0,
    name: str = "scorbot-er-v-plus",
) -> Robot:
    """The arm; the keyword factors (scalars or one per joint) scale Table 1's masses,
    centres of mass, inertias and friction and the motors' R, Kt, Ke (a plant of the
    uncertainty family, :func:`draw_plant`)."""

    def per(v: Any) -> np.ndarray:
        return np.broadcast_to(np.asarray(v, float), (3,))

    sm, sc, si, sf, sR, sKt, sKe = (per(v) for v in (mass, com, inertia, friction, R, Kt, Ke))
    dh = [
        DH(a=0.0, alpha=math.pi / 2, d=L1),
        DH(a=L2, alpha=0.0, d=0.0),
        DH(a=L3, alpha=0.0, d=0.0, sign=-1.0),
    ]
    q_ranges = [
        (-math.radians(155), math.radians(155)),
        (-math.radians(35), math.radians(130)),
        (-math.radians(130), math.radians(130)),
    ]
    bodies: list[dict[str, Any]] = []
    names = ("base", "shoulder", "elbow")
    coms = [np.zeros(3), np.array([LC[1] - L2, 0.0, 0.0]), np.array([LC[2] - L3, 0.0, 0.0])]
    for i in range(3):
        motor = PITTMAN_GM9413
        if sR[i] != 1.0 or sKt[i] != 1.0 or sKe[i] != 1.0:
            motor = replace(motor, R=motor.R * sR[i], Kt=motor.Kt * sKt[i], Ke=motor.Ke * sKe[i])
        act = Actuator(
            motor, gear_ratio=GEAR, belt_ratio=BELT[i], encoder_counts=ENCODER_COUNTS,
            tachometer=False,  # encoders only (the paper differentiates their readings)
        )  # fmt: skip
        bodies.append(
            dict(
                name=names[i],
                mass=MASS[i] * sm[i],
                com=coms[i] * sc[i],
                inertia=_link_inertia(i) * si[i],
                q_min=q_ranges[i][0],
                q_max=q_ranges[i][1],
                qd_max=3.0,
                tau_max=act.tau_max,
                Fv=FV * sf[i],
                Fc_pos=FC * sf[i],
                Fc_neg=FC * sf[i],
                actuator=act,
            )
        )
    robot = Robot.from_dh(
        name,
        dh,
        bodies,
        convention="standard",
        doc=__doc__ or "",
        analytic_ik=ik,
        coulomb_velocity=coulomb_velocity,
    )
    return robot


def realistic_settings(
    stiffness: Any = STIFFNESS, backlash: Any = BACKLASH, *, ideal_delay: bool = False
) -> dict[str, Any]:
    """The realistic plant's settings (module doc), as keyword arguments of
    :class:`armbench.sim.plant.PlantOptions`: two-inertia joints, Stribeck friction, one
    sample of computation delay (none with ``ideal_delay``)."""
    K = np.broadcast_to(np.asarray(stiffness, float), (3,))
    b = np.broadcast_to(np.asarray(backlash, float), (3,))
    return {
        "drivetrain": tuple(
            Drivetrain(stiffness=float(K[j]), damping=DAMPING[j], backlash=float(b[j]))
            for j in range(3)
        ),
        "stribeck": ((STRIBECK_RATIO,) * 3, STRIBECK_VELOCITY),
        "compute_delay": 0 if ideal_delay else 1,
    }


# this arm's named plants: PlantOptions(preset="scorbot-er-v-plus/realistic")
PLANT_PRESETS = {"realistic": realistic_settings}


def realistic_nominal() -> tuple[Robot, dict[str, Any]]:
    """The nominal realistic plant: Table 1 arm (with the realistic sign width) and
    :func:`realistic_settings`."""
    return build(coulomb_velocity=REALISTIC_COULOMB_VELOCITY), realistic_settings()


def draw_factors(seed: int, i: int) -> dict[str, np.ndarray]:
    """The factors of plant ``i`` of the family with master ``seed`` (uniform per joint in
    the ranges of :data:`UNCERTAINTY`; backlash absolute): a pure function of (seed, i)."""
    if i < 0:
        raise ValidationError("plant index", f"must be >= 0, got {i}")
    rng = np.random.default_rng([int(seed), int(i)])
    return {k: rng.uniform(lo, hi, 3) for k, (lo, hi) in UNCERTAINTY.items()}


def draw_plant(seed: int, i: int) -> tuple[Robot, dict[str, Any], dict[str, np.ndarray]]:
    """Plant ``i`` of the uncertainty family (robot, plant settings as in
    :func:`realistic_settings`, the factors drawn)."""
    f = draw_factors(seed, i)
    robot = build(
        coulomb_velocity=REALISTIC_COULOMB_VELOCITY,
        mass=f["mass"],
        com=f["com"],
        inertia=f["inertia"],
        friction=f["friction"],
        R=f["R"],
        Kt=f["Kt"],
        Ke=f["Ke"],
        name=f"scorbot-er-v-plus (plant {seed}/{i})",
    )
    return robot, realistic_settings(np.asarray(STIFFNESS) * f["stiffness"], f["backlash"]), f


def fk_position(q: np.ndarray) -> np.ndarray:
    """Tool point of Eq. (1), closed form (an independent check of the DH model)."""
    q1, q2, q3 = q
    r = L2 * math.cos(q2) + L3 * math.cos(q2 - q3)
    return np.array(
        [r * math.cos(q1), r * math.sin(q1), L1 + L2 * math.sin(q2) + L3 * math.sin(q2 - q3)]
    )


def ik(
    robot: Robot, p: np.ndarray, *, q0: np.ndarray | None = None, branch: str | None = None
) -> np.ndarray:
    """Analytic inverse kinematics, Eqs. (2)-(4) of the paper.

    theta1 = atan2(y, x); c3 = (x^2 + y^2 + (z - l1)^2 - l2^2 - l3^2) / (2 l2 l3);
    theta3 = atan2(+-sqrt(1 - c3^2), c3) (branch "up": +, elbow above the shoulder-wrist
    line; "down": -); theta2 = atan2(z - l1, r) + atan2(l3 s3, l2 + l3 c3). The paper prints
    a minus before the second arctangent of Eq. (3); with its own Eq. (1) convention
    (theta2 - theta3) the sign is plus, which fk(ik(p)) = p confirms.
    """
    x, y, z = (float(v) for v in p)
    branch = branch or "up"
    if branch not in ("up", "down"):
        raise ValueError(f"branch must be 'up' or 'down', got {branch!r}")
    r = math.hypot(x, y)
    h = z - L1
    c3 = (r * r + h * h - L2 * L2 - L3 * L3) / (2 * L2 * L3)
    if c3 > 1 + 1e-12 or c3 < -1 - 1e-12:
        raise UnreachableError(
            f"IK target ({x:.4g}, {y:.4g}, {z:.4g}) m is out of reach of {robot.name}: "
            f"its distance from the shoulder {math.hypot(r, h):.4g} m must lie in "
            f"[{abs(L2 - L3):.4g}, {L2 + L3:.4g}] m"
        )
    c3 = min(1.0, max(-1.0, c3))
    s3 = math.sqrt(1 - c3 * c3) * (1 if branch == "up" else -1)
    if r < 1e-9:
        warnings.warn(
            "IK target on the base axis: theta1 is free (singular); keeping q0[0]",
            SingularityWarning,
            stacklevel=3,
        )
        th1 = 0.0 if q0 is None else float(q0[0])
    else:
        th1 = math.atan2(y, x)
    th3 = math.atan2(s3, c3)
    th2 = math.atan2(h, r) + math.atan2(L3 * s3, L2 + L3 * c3)
    if abs(s3) < 1e-6:
        warnings.warn(
            "IK target at the workspace boundary (elbow straight): singular",
            SingularityWarning,
            stacklevel=3,
        )
    return np.array([th1, th2, th3])
