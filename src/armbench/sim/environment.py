"""Environments the tool touches: a compliant plane (a wall, a table) and its contact force.

Source: the textbook chapter "Robotics Unit 3: Control of manipulators" ("the textbook"), Sections
8.13-8.14: the environment is a spring of stiffness k_e at a location x_e, the contact force
f_e = k_e (x - x_e) (Eqs. 8.73 and 8.85, the elastic model of Fig. 8.23), and the joints feel
it through tau = J^T F (Eq. 8.86).

:class:`Environment` is a plane through ``point`` with the outward unit ``normal`` (from the
surface into free space, towards the arm). With the tool point x, its velocity v::

    penetration    d = n . (x_e - x)            (> 0 in contact)
    normal force   f_n = max(0, k_e d - b_e n . v)    only while d > 0: the surface pushes,
                                                      it never pulls
    friction       F_t = -mu f_n tanh(|v_t| / v_s) v_t / |v_t|,   v_t = v - (n . v) n
    on the tool    F = f_n n + F_t,   on the joints  tau_c = J_p(q)^T F

with J_p the tool point's position Jacobian (base frame). The friction is Coulomb's with
the same smooth sign as the joints' (``tanh``, :mod:`armbench.model.terms`), so one fixed RK4
step stays accurate; its slope mu f_n / v_s adds damping that the step must resolve, hence
a default ``v_s`` of 1 cm/s. The textbook's mass-against-spring (Fig. 8.17) is the case of
a 1-DOF prismatic arm (:func:`mass_spring_arm`) pushing against a plane normal to its axis.

Stability: in contact the tool is a mass m_eff (the arm's inertia seen along the normal,
1 / (n^T J M^-1 J^T n), rotors included) on the spring k_e and damper b_e. Classical RK4
is stable for h |s| < 2.78 on the real axis and 2.83 on the imaginary axis, s the roots of
m_eff s^2 + b_e s + k_e; :func:`check_stable` refuses an environment with h |s| above 2.5
and names the stable limit (dt against sqrt(m_eff / k_e)), so contact never makes the loop
diverge silently.

Compiled kernels: :func:`contact_force` here, and the tool point, its velocity and the
position Jacobian from :func:`armbench.model.chain.tool_kinematics` over the chain records
(the plant's :data:`armbench.sim.plant.JOINT` extend them); the environment reaches them
as a row of :data:`ENV_WIDTH` floats (:meth:`Environment.row`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any

import numpy as np

from armbench.model.chain import MAX_JOINTS, tool_kinematics, tool_offset
from armbench.util.errors import ValidationError
from armbench.util.jit import njit

if TYPE_CHECKING:
    from armbench.model.robot import Robot

__all__ = [
    "ENV_WIDTH",
    "MAX_ENVIRONMENTS",
    "MAX_JOINTS",
    "Environment",
    "check_stable",
    "contact_force",
    "effective_mass",
    "mass_spring_arm",
    "stable_stiffness",
    "tool_kinematics",
    "tool_offset",
]

# a row of the environment table: on, point (3), normal (3), ke, be, mu, 1/v_s, spare
ENV_WIDTH = 12
MAX_ENVIRONMENTS = 32  # distinct environment states per run (initial + changes)
RK4_LIMIT = 2.5  # h |s| below RK4's stability boundary (2.78 real axis, 2.83 imaginary)


def _vec3(v: Any, field_: str) -> np.ndarray:
    try:
        a = np.array(v, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise ValidationError(field_, f"must be 3 numbers, got {v!r}") from None
    if a.shape != (3,) or not np.all(np.isfinite(a)):
        raise ValidationError(field_, f"must be 3 finite numbers, got {v!r}")
    return a


@dataclass(frozen=True, eq=False)
class Environment:
    """A compliant plane the tool point touches (module doc).

    point: a point of the surface x_e [m] (base frame); normal: outward normal (towards
    free space, normalised here); ke: stiffness [N/m]; be: damping [N s/m]; mu: Coulomb
    friction coefficient along the surface; v_s: the friction's smoothing speed [m/s];
    present: False for no surface (it may appear later through an event).
    """

    point: Any = (0.0, 0.0, 0.0)
    normal: Any = (0.0, 0.0, 1.0)
    ke: float = 1e4
    be: float = 0.0
    mu: float = 0.0
    v_s: float = 0.01
    present: bool = True
    name: str = field(default="", compare=False)

    def __post_init__(self) -> None:
        p = _vec3(self.point, "environment.point")
        nrm = _vec3(self.normal, "environment.normal")
        size = float(np.linalg.norm(nrm))
        if size < 1e-9:
            raise ValidationError("environment.normal", "must be a non-zero vector")
        nrm = nrm / size
        for a in (p, nrm):
            a.setflags(write=False)
        object.__setattr__(self, "point", p)
        object.__setattr__(self, "normal", nrm)
        for f, lo_ok in (("ke", False), ("be", True), ("mu", True)):
            v = getattr(self, f)
            if not isinstance(v, int | float | np.floating | np.integer) or not math.isfinite(v):
                raise ValidationError(f"environment.{f}", f"must be a finite number, got {v!r}")
            if v < 0 or (v == 0 and not lo_ok):
                what = ">= 0" if lo_ok else "positive"
                raise ValidationError(f"environment.{f}", f"must be {what}, got {v!r}")
            object.__setattr__(self, f, float(v))
        if not (math.isfinite(self.v_s) and self.v_s > 0):
            raise ValidationError("environment.v_s", f"must be a positive speed, got {self.v_s!r}")
        if not isinstance(self.present, bool | np.bool_):
            raise ValidationError(
                "environment.present", f"must be true or false, got {self.present!r}"
            )
        object.__setattr__(self, "present", bool(self.present))

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Environment):
            return NotImplemented
        return bool(np.array_equal(self.row(), other.row()))

    def __hash__(self) -> int:
        return hash(self.row().tobytes())

    def replace(self, **changes: Any) -> Environment:
        return replace(self, **changes)

    def row(self) -> np.ndarray:
        """The environment as the compiled kernels read it (ENV_WIDTH floats)."""
        r = np.zeros(ENV_WIDTH)
        r[0] = 1.0 if self.present else 0.0
        r[1:4], r[4:7] = self.point, self.normal
        r[7], r[8], r[9], r[10] = self.ke, self.be, self.mu, 1.0 / self.v_s
        return r

    def force(self, x: Any, v: Any = (0.0, 0.0, 0.0)) -> np.ndarray:
        """The force on the tool point at x moving with v (the module doc's law, in
        Python: the reference the compiled :func:`contact_force` is tested against)."""
        x, v = np.asarray(x, float), np.asarray(v, float)
        n = self.normal
        d = float(n @ (self.point - x))
        if not self.present or d <= 0:
            return np.zeros(3)
        fn = max(0.0, self.ke * d - self.be * float(n @ v))
        vt = v - (n @ v) * n
        s = float(np.linalg.norm(vt))
        ft = np.zeros(3) if s == 0 else -self.mu * fn * math.tanh(s / self.v_s) * vt / s
        return fn * n + ft


def mass_spring_arm(m: float = 1.0, *, travel: tuple[float, float] = (-1.0, 1.0)) -> Robot:
    """The textbook's one-degree-of-freedom mass (Fig. 8.17) as an arm: one prismatic
    joint along the base x axis moving a point-like block of mass ``m`` [kg] on
    frictionless bearings, no gravity along its axis, no actuator (the command is the
    force f of Eq. 8.72)."""
    from armbench.model.robot import Link, Robot

    if not (math.isfinite(m) and m > 0):
        raise ValidationError("m", f"must be a positive mass (kg), got {m!r}")
    link = Link(
        name="block",
        joint_type="prismatic",
        placement=np.eye(4),
        axis=np.array([1.0, 0.0, 0.0]),
        mass=float(m),
        com=np.zeros(3),
        inertia=np.eye(3) * m * 0.1**2 / 6,
        q_min=float(travel[0]),
        q_max=float(travel[1]),
        qd_max=10.0,
        tau_max=1e4,
    )
    return Robot(
        "mass-spring", [link], gravity=(0.0, 0.0, -9.81), doc=mass_spring_arm.__doc__ or ""
    )


def effective_mass(robot: Robot, q: Any, normal: Any) -> float:
    """m_eff = 1 / (n^T J M^-1 J^T n): the arm's inertia along ``normal`` at q, rotor
    inertia N^2 Jm included (what the contact spring sees)."""
    import pinocchio as pin

    q = np.asarray(q, float)
    n = np.asarray(normal, float) / np.linalg.norm(normal)
    M = np.atleast_2d(pin.crba(robot.model_actuated, robot.model_actuated.createData(), q))
    M = np.triu(M) + np.triu(M, 1).T  # crba fills the upper triangle (armature included)
    J = np.asarray(robot.jacobian(q)).reshape(6, robot.n)[:3]
    w = J.T @ n
    inv = float(w @ np.linalg.solve(M, w))
    return math.inf if inv <= 0 else 1.0 / inv


def _roots(m: float, ke: float, be: float) -> float:
    """The largest |s| of m s^2 + be s + ke = 0."""
    disc = be * be - 4 * m * ke
    if disc >= 0:
        return (be + math.sqrt(disc)) / (2 * m)
    return math.sqrt(ke / m)


def stable_stiffness(m_eff: float, be: float, h: float) -> float:
    """The largest k_e whose contact mode an RK4 step h resolves (h |s| <= RK4_LIMIT)."""
    if be * h >= RK4_LIMIT * m_eff:
        return 0.0
    # h |s| = limit on the imaginary branch: ke = m (limit / h)^2; the real branch only
    # matters for overdamped contact (be^2 > 4 m ke), where |s| ~ be / m
    return m_eff * (RK4_LIMIT / h) ** 2


def check_stable(
    env: Environment, robot: Robot, q: Any, h: float, where: str = "environment"
) -> None:
    """ValidationError when the contact of ``env`` at the arm's configuration q is too stiff
    for the RK4 step h: names m_eff, the stable limit h < 2.5 sqrt(m_eff / k_e) and the
    largest stable k_e."""
    if not env.present:
        return
    m = effective_mass(robot, q, env.normal)
    if not math.isfinite(m):
        return  # the arm cannot move along the normal: no contact dynamics
    s = _roots(m, env.ke, env.be)
    if h * s > RK4_LIMIT:
        h_max = RK4_LIMIT / s
        raise ValidationError(
            f"{where}.ke",
            f"contact too stiff for the integration step h = {h:g} s: k_e = {env.ke:g} N/m, "
            f"b_e = {env.be:g} N s/m against m_eff = {m:.4g} kg gives |s| = {s:.4g} 1/s; "
            f"RK4 needs h < 2.5 sqrt(m_eff / k_e) = {h_max:.3g} s (more plant substeps or "
            f"a smaller Ts), or k_e <= {stable_stiffness(m, env.be, h):.4g} N/m at this h",
        )


# ------------------------------------------------------------------ compiled kernels


@njit
def contact_force(env, pos, vel, F):  # pragma: no cover - numba
    """The force ``F`` (3,) of the environment row ``env`` (Environment.row) on a tool
    point at ``pos`` moving with ``vel`` (module doc). Returns the penetration d (<= 0 out
    of contact)."""
    n0, n1, n2 = env[4], env[5], env[6]
    d = n0 * (env[1] - pos[0]) + n1 * (env[2] - pos[1]) + n2 * (env[3] - pos[2])
    F[0] = 0.0
    F[1] = 0.0
    F[2] = 0.0
    if env[0] == 0.0 or d <= 0.0:
        return d if env[0] != 0.0 else -math.inf
    vn = n0 * vel[0] + n1 * vel[1] + n2 * vel[2]
    fn = env[7] * d - env[8] * vn
    if fn <= 0.0:
        return d
    F[0], F[1], F[2] = fn * n0, fn * n1, fn * n2
    mu = env[9]
    if mu > 0.0:
        t0, t1, t2 = vel[0] - vn * n0, vel[1] - vn * n1, vel[2] - vn * n2
        s = math.sqrt(t0 * t0 + t1 * t1 + t2 * t2)
        if s > 0.0:
            g = -mu * fn * math.tanh(s * env[10]) / s
            F[0] += g * t0
            F[1] += g * t1
            F[2] += g * t2
    return d
