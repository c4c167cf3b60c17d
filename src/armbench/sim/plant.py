"""The plant: the true arm with, per joint, its actuator path, integrated over one sample.

Per joint j the applied torque is (Craig Eqs. 8.29-8.32; SCORBOT paper Fig. 3), every term
from :mod:`armbench.model.terms`::

    voltage drive:  V = clip(u, +-V_max)
        quasi-static:  i = clip((V - Ke N qd) / R, +-I_max)
        with L:        L di/dt = V - R i - Ke N qd        (current is plant state)
    torque through a current loop: an ideal current loop, i = clip(u / (N Kt), +-I_max); if
        the voltage it needs, R i + Ke N qd, exceeds V_max, the voltage saturates and
        i = (+-V_max - Ke N qd) / R
    torque, no actuator:  tau = clip(u, +-tau_max)
    tau_joint = N Kt i - N^2 Bm qd

and the link dynamics, with the rotor inertia N^2 Jm reflected to the joint as armature::

    (M(q) + diag(N^2 Jm)) qdd + C(q, qd) qd + g(q) + F(qd) = tau_joint + tau_ext

The default is the quasi-static armature (``inductance=False``): the SCORBOT's Pittman
motors have L / R = 0.74 ms, below the 1 ms sample, so the current settles within a sample,
and dropping the stiff electrical state lets one RK4 step per sample stay accurate.

Integration: fixed-step classical RK4, ``substeps`` steps per loop sample (zero-order hold on
the command). The forward dynamics are an articulated-body algorithm (Featherstone 2008,
Table 7.1) compiled with numba over the model Pinocchio holds (joint placements, axes,
spatial inertias, armature): the same model, not a copy of the data, and
``tests/test_plant.py`` checks it against ``pinocchio.aba`` (and whole runs against an RK4
loop over ``pinocchio.aba`` written in the test). There is one sample semantics: no second,
Python engine runs beside it (0.2's missed the computation delay).

Realistic joints (:class:`~armbench.model.actuators.Drivetrain`, the arms' presets;
``docs/simulation.md``): a joint may carry a transmission with backlash and compliance
between the motor (where the encoder sits) and the link, a two-inertia joint. Its motor
side (angle over the reduction qm, speed qmd, joint units) and the link are then separate states::

    N^2 Jm qmdd = N Kt i - N^2 Bm qmd - tau_s          (motor side; back-EMF from qmd)
    (M(q) + diag(armature of rigid joints)) qdd + C qd + g + F(qd) = tau_s + tau_ext
    tau_s = terms.backlash_torque(qm - q, qmd - qd, K, D, b)

with the joint friction F on the link side (Table 1's friction is the joint's), with the
Stribeck curve when ``PlantOptions.stribeck`` is set
(:func:`armbench.model.terms.friction_stribeck`).
Every plant runs the same step (:func:`plant_step`: one RK4 over one state with one
derivative, :func:`_deriv`, and one drive, :func:`drive`): a rigid joint is the case where
the motor side equals the link (qm = q, qmd = qd); on a realistic plant
(``PLANT.realistic``) the encoder reads the motor side. With
``PlantOptions.compute_delay = 1`` the command computed at a sample is applied one sample
later (the controller's computation time, :mod:`armbench.sim.loop`).

Layout (Model/Data as in MuJoCo and Pinocchio): :class:`PlantModel` holds the true arm as a
structured array with one record per joint (dtype :data:`JOINT`, named fields, read-only)
and the scalar settings as one record (:data:`PLANT`); the plant state is a record per joint
(:data:`STATE`: q, qd, i); :class:`Workspace` is the kernels' scratch memory.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from armbench.model import terms
from armbench.model.actuators import Drivetrain
from armbench.model.chain import (
    ABA_SCRATCH,
    ABA_WORK,
    CHAIN,
    MAX_JOINTS,
    aba,
    chain,
    tool_kinematics,
    tool_offset,
)
from armbench.model.robot import Robot
from armbench.sim.environment import ENV_WIDTH, contact_force
from armbench.util.errors import ValidationError
from armbench.util.jit import HAVE_NUMBA
from armbench.util.jit import njit as _njit
from armbench.util.records import field_names

__all__ = [
    "Drivetrain",
    "initial_motor_state",
    "DRIVE_CURRENT",
    "DRIVE_TORQUE",
    "DRIVE_VOLTAGE",
    "HAVE_NUMBA",
    "JOINT",
    "PLANT",
    "STATE",
    "PlantModel",
    "PlantOptions",
    "Workspace",
    "aba",
    "drive",
    "joint_friction",
    "plant_step",
]

# how the command reaches a joint
DRIVE_TORQUE = 0  # a torque straight on the joint (no actuator), clipped at tau_max
DRIVE_VOLTAGE = 1  # motor voltage
DRIVE_CURRENT = 2  # joint torque through an ideal current loop of the motor

f8 = np.float64
# the true arm, one record per joint
JOINT = np.dtype(
    CHAIN.descr
    + [
        ("Fv", f8),
        ("Fc_pos", f8),
        ("Fc_neg", f8),
        ("drive", np.int64),
        ("N", f8),
        ("Kt", f8),
        ("Ke", f8),
        ("R_a", f8),  # armature resistance
        ("L", f8),
        ("Bm", f8),
        ("V_max", f8),
        ("I_max", f8),
        ("tau_max", f8),
        ("max_speed", f8),  # |qd| beyond which the run has diverged
        # realistic joints (Drivetrain, PlantOptions.stribeck)
        ("compliant", np.bool_),  # two-inertia joint: motor side and link are states
        ("Jr", f8),  # motor-side inertia at the joint, N^2 Jm (compliant joints)
        ("K_s", f8),  # transmission stiffness [N m/rad]
        ("D_s", f8),  # transmission damping [N m s/rad]
        ("backlash", f8),  # half-width of the dead zone [rad]
        ("Fs_pos", f8),  # static (breakaway) friction [N m]; = Fc without Stribeck
        ("Fs_neg", f8),
        ("inv_vs", f8),  # 1 / Stribeck velocity
    ]
)
# the plant's scalar settings, one record
PLANT = np.dtype(
    [
        ("a0", f8, 6),  # base spatial acceleration that stands for gravity
        # contact (armbench.sim.environment): an environment is active, the tool point in the
        # last joint frame
        ("contact", np.bool_),
        ("tool_p", f8, 3),
        ("inv_vc", f8),  # 1 / coulomb_velocity
        ("h", f8),  # RK4 step
        ("substeps", np.int64),
        ("inductance", np.bool_),
        ("realistic", np.bool_),  # compliant joints or Stribeck: the encoder reads the motor
        ("compute_delay", np.int64),  # samples between computing a command and applying it
    ]
)
# the plant state per joint: position, velocity, armature current (with inductance), and
# the motor side over the reduction (compliant joints; = q, qd on rigid ones)
STATE = np.dtype([("q", f8), ("qd", f8), ("i", f8), ("qm", f8), ("qmd", f8)])
# what the plant reports at a sample instant, per joint
OUTPUT = np.dtype([("qdd", f8), ("tau", f8), ("voltage", f8), ("current", f8)])

# scratch memory of the kernels: per joint (ABA and RK4 stages) and shared
_WORK = np.dtype(
    ABA_WORK.descr
    + [("tc", f8)]  # joint torque of the contact force, J^T F (contact runs)
    # RK4: state, its update, the four slopes, the stage point, actuator outputs
    + [(name, f8) for name in ("q", "qd", "i", "dq", "a1", "c1", "a2", "c2", "a3", "c3", "a4")]
    + [(name, f8) for name in ("c4", "qs", "vs", "cs", "tau", "volt", "cur")]
    # the realistic step: motor-side state, update, slopes, stage point, motor torque
    + [(name, f8) for name in ("qm", "qmd", "dqm", "b1", "b2", "b3", "b4", "qms", "vms", "tm")]
)
_SCRATCH = np.dtype(
    ABA_SCRATCH.descr
    + [
        # contact: this sample's environment row, tool point, velocity, Jacobian, force
        ("env", f8, ENV_WIDTH),
        ("xt", f8, 3),
        ("vt", f8, 3),
        ("Jc", f8, (6, MAX_JOINTS)),
        ("F", f8, 3),
        # the largest |F| over every evaluation (RK4 stage) of the run: an impact shorter
        # than a sample peaks between the logged samples
        ("F_peak", f8),
    ]
)


@dataclass(frozen=True)
class PlantOptions:
    """substeps: RK4 steps per loop sample; inductance: simulate the armature current (else
    quasi-static); max_speed: |qd| beyond which the run is declared diverged [rad/s or m/s]
    (default 50x each joint's qd_max).

    Realistic joints (module doc): drivetrain: one :class:`Drivetrain` (or None: rigid) per
    joint, or None for a rigid arm; stribeck: (Fs / Fc ratio per joint, Stribeck velocity
    v_s [rad/s]) or None (Coulomb + viscous only); compute_delay: samples (0 or 1) between
    the controller's sample and the application of its command. ``preset``: the name of
    an arm's realistic plant (:func:`armbench.model.robots.plant_preset`, e.g.
    ``"scorbot-er-v-plus/realistic"``), whose settings fill the fields left at their defaults."""

    substeps: int = 1
    inductance: bool = False
    max_speed: float | None = None
    drivetrain: tuple[Drivetrain | None, ...] | None = None
    stribeck: tuple[tuple[float, ...], float] | None = None
    compute_delay: int = 0
    preset: str | None = None

    def __post_init__(self) -> None:
        self._resolve_preset()
        self._check_realistic()
        if not (isinstance(self.substeps, int) and self.substeps >= 1):
            raise ValidationError(
                "plant.substeps", f"must be an integer >= 1, got {self.substeps!r}"
            )
        if self.max_speed is not None and not self.max_speed > 0:
            raise ValidationError("plant.max_speed", f"must be positive, got {self.max_speed!r}")

    def _resolve_preset(self) -> None:
        if self.preset is None:
            return
        from armbench.model.robots import plant_preset

        base = PlantOptions(**plant_preset(self.preset))
        default = PlantOptions()
        for f in ("substeps", "inductance", "max_speed", "drivetrain", "stribeck",
                  "compute_delay"):  # fmt: skip
            if getattr(self, f) == getattr(default, f):
                object.__setattr__(self, f, getattr(base, f))

    def _check_realistic(self) -> None:
        if self.drivetrain is not None:
            dt = tuple(self.drivetrain)
            for j, d in enumerate(dt):
                if d is not None and not isinstance(d, Drivetrain):
                    raise ValidationError(
                        f"plant.drivetrain[{j}]", f"must be a Drivetrain or None, got {d!r}"
                    )
            object.__setattr__(self, "drivetrain", dt)
        if self.stribeck is not None:
            try:
                ratios, vs = self.stribeck
                ratios = tuple(float(r) for r in ratios)
                vs = float(vs)
            except (TypeError, ValueError):
                raise ValidationError(
                    "plant.stribeck", f"must be (Fs/Fc ratios, v_s), got {self.stribeck!r}"
                ) from None
            if not all(math.isfinite(r) and r >= 1.0 for r in ratios):
                raise ValidationError("plant.stribeck", f"Fs/Fc ratios must be >= 1, got {ratios}")
            if not (math.isfinite(vs) and vs > 0):
                raise ValidationError("plant.stribeck", f"v_s must be positive, got {vs!r}")
            object.__setattr__(self, "stribeck", (ratios, vs))
        if self.compute_delay not in (0, 1):
            raise ValidationError(
                "plant.compute_delay", f"must be 0 or 1 samples, got {self.compute_delay!r}"
            )

    @property
    def realistic(self) -> bool:
        """Whether the plant runs the realistic step (compliant joints or Stribeck)."""
        compliant = self.drivetrain is not None and any(d is not None for d in self.drivetrain)
        return compliant or self.stribeck is not None


def _readonly(a: np.ndarray) -> np.ndarray:
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class PlantModel:
    """The true arm as the compiled step reads it: ``joints`` (dtype :data:`JOINT`, one
    record per joint) and ``spec`` (dtype :data:`PLANT`, one record), both read-only, built
    from the :class:`~armbench.model.robot.Robot` (Pinocchio's actuated model) by :meth:`build`."""

    robot: Robot
    drive: int
    joints: np.ndarray
    spec: np.ndarray
    options: PlantOptions | None = None

    @classmethod
    def build(cls, robot: Robot, drive: int, options: PlantOptions, Ts: float) -> PlantModel:
        """``drive``: DRIVE_VOLTAGE or DRIVE_CURRENT for a motor command (joints without a
        motor take torque directly), DRIVE_TORQUE for torque on every joint."""
        n = robot.n
        J = np.zeros(n, JOINT)
        C = chain(robot)
        for f in field_names(CHAIN):
            J[f] = C[f]
        for j, (lk, a) in enumerate(zip(robot.links, robot.actuators, strict=True)):
            J["Fv"][j], J["Fc_pos"][j], J["Fc_neg"][j] = lk.Fv, lk.Fc_pos, lk.Fc_neg
            J["tau_max"][j] = lk.tau_max
            if a is None or drive == DRIVE_TORQUE:
                J["drive"][j] = DRIVE_TORQUE
                continue
            mo = a.motor
            J["drive"][j] = drive
            J["N"][j], J["Kt"][j], J["Ke"][j], J["R_a"][j] = a.ratio, mo.Kt, mo.Ke, mo.R
            J["L"][j], J["Bm"][j], J["V_max"][j], J["I_max"][j] = mo.L, mo.Bm, mo.V_max, mo.I_max
        J["max_speed"] = options.max_speed if options.max_speed is not None else 50.0 * robot.qd_max
        _realistic_joints(J, robot, options)
        P = np.zeros(1, PLANT)
        P["a0"][0, 3:] = -robot.gravity_acc
        P["inv_vc"] = 1.0 / robot.coulomb_velocity
        P["h"] = Ts / options.substeps
        P["substeps"] = options.substeps
        P["inductance"] = bool(options.inductance and drive == DRIVE_VOLTAGE)
        if P["inductance"][0]:
            no_l = [j for j in range(n) if J["drive"][j] == DRIVE_VOLTAGE and not J["L"][j] > 0]
            if no_l:
                raise ValidationError(
                    "plant.inductance",
                    f"joint {no_l[0]}'s motor of {robot.name} has no armature inductance "
                    f"(L = {J['L'][no_l[0]]}): simulate it quasi-static (inductance = false) "
                    "or give the motor its L",
                )
        P["tool_p"] = tool_offset(robot)  # contact stays off until the loop sets it
        P["realistic"] = options.realistic
        P["compute_delay"] = options.compute_delay
        return cls(robot, drive, _readonly(J), _readonly(P), options)

    def with_robot(self, robot: Robot) -> PlantModel:
        """The same plant settings over another arm with the same joints (plant changes)."""
        J = self.joints.copy()
        opts = self.options or PlantOptions()
        fresh = PlantModel.build(robot, self.drive, replace(opts, max_speed=None), 1.0).joints
        keep = J["max_speed"].copy()
        J[:] = fresh
        J["max_speed"] = keep
        return PlantModel(robot, self.drive, _readonly(J), self.spec, self.options)


def _realistic_joints(J: np.ndarray, robot: Robot, options: PlantOptions) -> None:
    """Fill the realistic fields of the JOINT records: Stribeck levels (Fs = Fc without
    Stribeck) and, for joints with a Drivetrain, the two-inertia split (the rotor inertia
    leaves the link's armature for the motor side)."""
    n = robot.n
    J["Fs_pos"], J["Fs_neg"] = J["Fc_pos"], J["Fc_neg"]
    J["inv_vs"] = 1.0
    if options.stribeck is not None:
        ratios, vs = options.stribeck
        if len(ratios) not in (1, n):
            raise ValidationError(
                "plant.stribeck", f"needs 1 or {n} Fs/Fc ratios, got {len(ratios)}"
            )
        r = np.broadcast_to(np.asarray(ratios, float), (n,))
        J["Fs_pos"], J["Fs_neg"] = r * J["Fc_pos"], r * J["Fc_neg"]
        J["inv_vs"] = 1.0 / vs
    if options.drivetrain is None:
        return
    if len(options.drivetrain) != n:
        raise ValidationError(
            "plant.drivetrain", f"needs one entry (Drivetrain or None) per joint: {n}, got "
            f"{len(options.drivetrain)}"
        )  # fmt: skip
    for j, d in enumerate(options.drivetrain):
        if d is None:
            continue
        if J["drive"][j] == DRIVE_TORQUE:
            raise ValidationError(
                f"plant.drivetrain[{j}]", "a compliant joint needs a motor (voltage or current)"
            )
        if not J["armature"][j] > 0:
            raise ValidationError(
                f"plant.drivetrain[{j}]", "the motor has no rotor inertia (Jm = 0)"
            )
        J["compliant"][j] = True
        J["Jr"][j] = J["armature"][j]
        J["armature"][j] = 0.0
        J["K_s"][j], J["D_s"][j], J["backlash"][j] = d.stiffness, d.damping, d.backlash


def initial_motor_state(
    plant: PlantModel, q0: np.ndarray, qd0: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The motor side (qm, qmd) at the start of a run: at rest against the link's static
    load, so that the transmission already carries g(q0) (qm = q0 + b + g / K, signed):
    a run starts in contact, as an arm that has been holding its posture. Rigid joints:
    (q0, qd0)."""
    J = plant.joints
    qm, qmd = np.array(q0, float), np.array(qd0, float)
    if not J["compliant"].any():
        return qm, qmd
    g = plant.robot.gravity(np.asarray(q0, float))
    c = J["compliant"]
    sgn = np.sign(g)
    qm[c] = (q0 + sgn * J["backlash"] + g / np.where(c, J["K_s"], 1.0))[c]
    return qm, qmd


class Workspace:
    """Scratch memory of the plant kernels, allocated once per run: ``work`` one record per
    joint (ABA and RK4 stages), ``scratch`` one record."""

    __slots__ = ("work", "scratch")

    def __init__(self, n: int):
        self.work = np.zeros(n, _WORK)
        self.scratch = np.zeros(1, _SCRATCH)


@_njit
def drive(J, inductance, v, cur, u):  # pragma: no cover - numba
    """The one drive of a joint: command ``u`` at the motor-side speed ``v`` (joint units;
    the link's on a rigid joint) with the armature current ``cur`` (used with
    ``inductance``) -> (torque the actuator puts on the joint, voltage, current). Joint
    friction is the caller's (:func:`joint_friction`); the rotor's viscous friction is in
    the motor torque (:func:`armbench.model.terms.motor_torque`).

    DRIVE_TORQUE: u clipped at tau_max, no electrical side. DRIVE_VOLTAGE: u is the
    voltage (clipped at V_max), the current quasi-static or the state, clipped at I_max.
    DRIVE_CURRENT: u is N Kt i (an ideal current loop), clipped at I_max and at the
    supply voltage."""
    if J.drive == DRIVE_TORQUE:
        return terms.clip(u, -J.tau_max, J.tau_max), 0.0, 0.0
    N, R = J.N, J.R_a
    if J.drive == DRIVE_VOLTAGE:
        V = terms.clip(u, -J.V_max, J.V_max)
        i = cur if inductance else terms.motor_current(V, v, N, J.Ke, R)
        i = terms.clip(i, -J.I_max, J.I_max)
    else:
        i = terms.clip(u / (N * J.Kt), -J.I_max, J.I_max)
        V = terms.voltage_for_current(i, v, N, J.Ke, R)
        if V > J.V_max or V < -J.V_max:
            V = terms.clip(V, -J.V_max, J.V_max)
            i = terms.motor_current(V, v, N, J.Ke, R)
    return terms.motor_torque(i, v, N, J.Kt, J.Bm), V, i


@_njit
def joint_friction(J, qd, inv_vc):  # pragma: no cover - numba
    """The joint's friction at link speed qd: Coulomb + viscous, with the Stribeck curve
    where the joint has one (a static level above the Coulomb one)."""
    if J.Fs_pos == J.Fc_pos and J.Fs_neg == J.Fc_neg:
        return terms.friction(qd, J.Fv, J.Fc_pos, J.Fc_neg, inv_vc)
    return terms.friction_stribeck(
        qd, J.Fv, J.Fc_pos, J.Fc_neg, J.Fs_pos, J.Fs_neg, J.inv_vs, inv_vc
    )


@_njit
def add_contact(joints, P, q, qd, tau, st, scratch):  # pragma: no cover - numba
    """Add the environment's force on the tool point to the joint torques, tau += J^T F
    (textbook Eq. 8.86), at the RK4 stage point (q, qd): tool kinematics and the contact
    law of :mod:`armbench.sim.environment`, over this sample's environment row ``scratch.env``
    (loaded by the loop). Leaves J^T F per joint in ``st.tc`` and F in ``scratch.F``, and
    raises ``scratch.F_peak`` to |F|."""
    sc = scratch[0]
    tool_kinematics(joints, P.tool_p, q, qd, sc.xt, sc.vt, sc.Jc)
    contact_force(sc.env, sc.xt, sc.vt, sc.F)
    F0, F1, F2 = sc.F[0], sc.F[1], sc.F[2]
    size = math.sqrt(F0 * F0 + F1 * F1 + F2 * F2)
    if size > sc.F_peak:
        sc.F_peak = size
    for j in range(q.size):
        t = sc.Jc[0, j] * F0 + sc.Jc[1, j] * F1 + sc.Jc[2, j] * F2
        st[j].tc = t
        tau[j] += t


@_njit
def _deriv(joints, P, q, qd, qm, qmd, cur, u, tau_ext, qdd, qmdd, dcur, st, scratch):  # noqa: E501  # pragma: no cover
    """The plant's one derivative (module doc): link accelerations ``qdd`` by ABA,
    motor-side accelerations ``qmdd`` (a rigid joint is the case motor = link: qmdd = qdd),
    current rates ``dcur``. Leaves in ``st.tau`` the link torque (actuator or transmission
    torque - friction + tau_ext + contact), in ``st.tm`` the actuator's torque at the
    joint, the voltage and current."""
    tau, volt, cur_o, tm = st.tau, st.volt, st.cur, st.tm
    for j in range(q.size):
        J = joints[j]
        fric = joint_friction(J, qd[j], P.inv_vc)
        if J.compliant:
            tm[j], volt[j], cur_o[j] = drive(J, P.inductance, qmd[j], cur[j], u[j])
            ts = terms.backlash_torque(qm[j] - q[j], qmd[j] - qd[j], J.K_s, J.D_s, J.backlash)
            qmdd[j] = (tm[j] - ts) / J.Jr
            tau[j] = ts - fric + tau_ext[j]
        else:
            tm[j], volt[j], cur_o[j] = drive(J, P.inductance, qd[j], cur[j], u[j])
            tau[j] = tm[j] - fric + tau_ext[j]
    if P.contact:  # the environment acts on the links
        add_contact(joints, P, q, qd, tau, st, scratch)
    aba(joints, P.a0, q, qd, tau, qdd, st, scratch)
    for j in range(q.size):
        J = joints[j]
        if J.compliant:
            v = qmd[j]
        else:
            qmdd[j] = qdd[j]
            v = qd[j]
        if P.inductance and J.drive == DRIVE_VOLTAGE:
            dcur[j] = terms.current_rate(volt[j], cur[j], v, J.N, J.Ke, J.R_a, J.L)
        else:
            dcur[j] = 0.0


@_njit
def plant_step(joints, spec, x, u, tau_ext, out, substeps, work, scratch):  # pragma: no cover
    """Advance the plant state ``x`` (records with the fields of STATE) by ``substeps``
    classical RK4 steps of ``spec.h`` with the command ``u`` held, over the one state
    (q, qd, i, qm, qmd) and the one derivative :func:`_deriv`; a rigid joint keeps
    qm = q, qmd = qd exactly. Writes the outputs at the start of the sample into ``out``
    (records with the fields of OUTPUT: qdd, tau = the actuator's torque at the joint,
    voltage, current). ``joints`` and ``spec`` are records with (at least) the fields of
    JOINT and PLANT; ``work`` and ``scratch`` a Workspace's.

    Returns -1 when the state stays finite and below max_speed, else the offending joint.
    """
    P = spec[0]
    h = P.h
    n = x.shape[0]
    st = work
    two = P.realistic  # motor sides to integrate (else every qm, qmd is the link's)
    q, qd, cur, qm, qmd = st.q, st.qd, st.i, st.qm, st.qmd
    a1, c1, a2, c2, a3, c3, a4, c4 = st.a1, st.c1, st.a2, st.c2, st.a3, st.c3, st.a4, st.c4
    b1, b2, b3, b4 = st.b1, st.b2, st.b3, st.b4
    dq, qs, vs, cs, dqm = st.dq, st.qs, st.vs, st.cs, st.dqm
    # the motor-side stage point: its own on a two-inertia plant, the link's on a rigid one
    qms, vms = (st.qms, st.vms) if two else (qs, vs)
    for j in range(n):
        q[j] = x[j].q
        qd[j] = x[j].qd
        cur[j] = x[j].i
        if joints[j].compliant:
            qm[j] = x[j].qm
            qmd[j] = x[j].qmd
        else:
            qm[j] = q[j]
            qmd[j] = qd[j]
    _deriv(joints, P, q, qd, qm, qmd, cur, u, tau_ext, a1, b1, c1, st, scratch)
    for j in range(n):
        o = out[j]
        o.qdd = a1[j]
        o.voltage = st.volt[j]
        o.current = st.cur[j]
        o.tau = st.tm[j]
    for s in range(substeps):
        if s > 0:
            _deriv(joints, P, q, qd, qm, qmd, cur, u, tau_ext, a1, b1, c1, st, scratch)
        for j in range(n):
            dq[j] = qd[j]
            qs[j] = q[j] + 0.5 * h * qd[j]
            vs[j] = qd[j] + 0.5 * h * a1[j]
            cs[j] = cur[j] + 0.5 * h * c1[j]
            if two:
                dqm[j] = qmd[j]
                qms[j] = qm[j] + 0.5 * h * qmd[j]
                vms[j] = qmd[j] + 0.5 * h * b1[j]

        _deriv(joints, P, qs, vs, qms, vms, cs, u, tau_ext, a2, b2, c2, st, scratch)
        for j in range(n):
            dq[j] += 2.0 * vs[j]
            qs[j] = q[j] + 0.5 * h * vs[j]
            vs[j] = qd[j] + 0.5 * h * a2[j]
            cs[j] = cur[j] + 0.5 * h * c2[j]
            if two:
                dqm[j] += 2.0 * vms[j]
                qms[j] = qm[j] + 0.5 * h * vms[j]
                vms[j] = qmd[j] + 0.5 * h * b2[j]

        _deriv(joints, P, qs, vs, qms, vms, cs, u, tau_ext, a3, b3, c3, st, scratch)
        for j in range(n):
            dq[j] += 2.0 * vs[j]
            qs[j] = q[j] + h * vs[j]
            vs[j] = qd[j] + h * a3[j]
            cs[j] = cur[j] + h * c3[j]
            if two:
                dqm[j] += 2.0 * vms[j]
                qms[j] = qm[j] + h * vms[j]
                vms[j] = qmd[j] + h * b3[j]

        _deriv(joints, P, qs, vs, qms, vms, cs, u, tau_ext, a4, b4, c4, st, scratch)
        for j in range(n):
            dq[j] += vs[j]
            q[j] += h / 6.0 * dq[j]
            qd[j] += h / 6.0 * (a1[j] + 2.0 * a2[j] + 2.0 * a3[j] + a4[j])
            cur[j] += h / 6.0 * (c1[j] + 2.0 * c2[j] + 2.0 * c3[j] + c4[j])
            if two:
                dqm[j] += vms[j]
                qm[j] += h / 6.0 * dqm[j]
                qmd[j] += h / 6.0 * (b1[j] + 2.0 * b2[j] + 2.0 * b3[j] + b4[j])
    bad = -1
    for j in range(n):
        J = joints[j]
        if not J.compliant:  # exactly the link's, not a rounding apart
            qm[j] = q[j]
            qmd[j] = qd[j]
        ok = math.isfinite(q[j]) and math.isfinite(qd[j]) and math.isfinite(qm[j])
        if not (ok and math.isfinite(qmd[j]) and abs(qd[j]) <= J.max_speed):
            bad = j
            break
    for j in range(n):
        x[j].q = q[j]
        x[j].qd = qd[j]
        x[j].i = cur[j]
        x[j].qm = qm[j]
        x[j].qmd = qmd[j]
    return bad
