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

Stability and accuracy: in contact the tool is a mass m_eff (the arm's inertia seen along
the normal, 1 / (n^T J M^-1 J^T n), rotors included) on the spring k_e and damper b_e, the
modes s the roots of m_eff s^2 + b_e s + k_e. Classical RK4 multiplies a mode by
R(z) = 1 + z + z^2/2 + z^3/6 + z^4/24 per step, z = h s; it is stable for h |s| < 2.83 on
the imaginary axis, 2.79 on the real one and 2.62 at the narrowest damping; :func:`check_stable`
refuses h |s| > 2.5, naming the term that sets |s| (stiffness, or damping over critical).
Stable is not accurate: at h |s| = 2.5 an undamped contact keeps 18 % of its amplitude per
period. :func:`check_accurate` warns (:class:`ContactAccuracyWarning`) when the extra loss
or gain per natural period 2 pi / |s|, (|R(h s)| / e^{Re(h s)})^{2 pi / (h |s|)} - 1, passes
ACCURACY (1 %): h |s| > 0.757 undamped, 0.58-1.49 over the damping ratios
(:func:`accuracy_limit`). The friction's slope is a damper along the surface held to the
same two limits (:func:`check_friction`, after the run, at the sample of the largest slope).

Compiled kernels: :func:`contact_force` here, and the tool point, its velocity and the
position Jacobian from :func:`armbench.model.chain.tool_kinematics` over the chain records
(the plant's :data:`armbench.sim.plant.JOINT` extend them); the environment reaches them
as a row of :data:`ENV_WIDTH` floats (:meth:`Environment.row`).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any

import numpy as np

from armbench.model.chain import MAX_JOINTS, tool_kinematics, tool_offset
from armbench.util.errors import ValidationError
from armbench.util.jit import njit

if TYPE_CHECKING:
    from armbench.model.robot import Robot

__all__ = [
    "ACCURACY",
    "ENV_WIDTH",
    "MAX_ENVIRONMENTS",
    "MAX_JOINTS",
    "RK4_LIMIT",
    "ContactAccuracyWarning",
    "ContactWarning",
    "Environment",
    "accuracy_limit",
    "check_accurate",
    "check_friction",
    "check_stable",
    "contact_force",
    "contact_modes",
    "effective_mass",
    "mass_spring_arm",
    "rk4_period_error",
    "stable_bounds",
    "tangential_mass",
    "tool_kinematics",
    "tool_offset",
]

# a row of the environment table: on, point (3), normal (3), ke, be, mu, 1/v_s, spare
ENV_WIDTH = 12
MAX_ENVIRONMENTS = 32  # distinct environment states per run (initial + changes)
# h |s| inside RK4's stability boundary, whose radius is 2.83 on the imaginary axis, 2.79 on
# the real one and 2.62 at its narrowest (damping ratio 0.54)
RK4_LIMIT = 2.5
# the extra amplitude loss or gain per period RK4 may add to a contact mode unwarned
ACCURACY = 0.01


class ContactWarning(UserWarning):
    """A contact run whose forces are suspect: the run goes on, the line says why."""


class ContactAccuracyWarning(ContactWarning):
    """A contact or friction mode that RK4 integrates stably but with more than ACCURACY of
    extra amplitude loss or gain per period: the forces are off."""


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

    @classmethod
    def from_row(cls, row: Any) -> Environment:
        """The environment a :meth:`row` holds (a run's table of environment states)."""
        r = np.asarray(row, float)
        return cls(
            point=r[1:4], normal=r[4:7], ke=float(r[7]), be=float(r[8]), mu=float(r[9]),
            v_s=1.0 / float(r[10]), present=bool(r[0]),
        )  # fmt: skip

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


def contact_modes(m_eff: float, ke: float, be: float) -> tuple[complex, ...]:
    """The roots s of m_eff s^2 + b_e s + k_e = 0: one of the complex pair when the contact
    is underdamped (both have the same |s| and damping), both real roots otherwise."""
    disc = be * be - 4 * m_eff * ke
    if disc < 0:
        return (complex(-be / (2 * m_eff), math.sqrt(-disc) / (2 * m_eff)),)
    r = math.sqrt(disc)
    return (complex(-(be + r) / (2 * m_eff)), complex(-(be - r) / (2 * m_eff)))


def rk4_period_error(z: complex) -> float:
    """The amplitude RK4 gains (> 0) or loses (< 0) beyond the exact decay over one natural
    period T = 2 pi / |s| of a mode e^{s t}, z = h s: (|R(z)| / e^{Re z})^{T / h} - 1 with
    R(z) = 1 + z + z^2/2 + z^3/6 + z^4/24, the classical RK4 amplification per step."""
    x = abs(z)
    if x == 0.0:
        return 0.0
    r = abs(1 + z * (1 + z * (0.5 + z * (1 / 6 + z / 24))))
    if r == 0.0:
        return -1.0
    return math.expm1(2 * math.pi / x * (math.log(r) - z.real))


def accuracy_limit(angle: float) -> float:
    """The smallest h |s| at which a mode s of argument ``angle`` (pi / 2: undamped, pi:
    real, decaying) carries an RK4 error of ACCURACY per period (:func:`rk4_period_error`);
    0.757 undamped, 0.58-1.49 over the damping ratios (docs/force-control.md)."""
    d = complex(math.cos(angle), math.sin(angle))

    def over(x: float) -> float:
        return abs(rk4_period_error(x * d)) - ACCURACY

    lo, step = 0.0, 0.01
    while lo < RK4_LIMIT and over(lo + step) < 0:
        lo += step
    if lo >= RK4_LIMIT:
        return RK4_LIMIT
    hi = lo + step
    for _ in range(40):  # bisection to 1e-14: the limit is quoted to 3 digits
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if over(mid) < 0 else (lo, mid)
    return 0.5 * (lo + hi)


def stable_bounds(m_eff: float, ke: float, be: float, h: float) -> tuple[float, float]:
    """(the largest k_e, the largest b_e) whose contact mode an RK4 step h resolves
    (h |s| <= RK4_LIMIT), each with the other term as given: |s| is sqrt(k_e / m_eff)
    while the damping is under critical, so k_e <= m_eff (limit / h)^2; above it the fast
    real root (b_e + sqrt(b_e^2 - 4 m_eff k_e)) / (2 m_eff) sets |s|, which stays inside
    for b_e <= m_eff limit / h + k_e h / limit."""
    w = RK4_LIMIT / h
    return m_eff * w * w, m_eff * w + ke / w


def _mobility(robot: Robot, q: Any) -> np.ndarray:
    """J M^-1 J^T (3 x 3): the tool point's acceleration per unit force at q, rotor inertia
    N^2 Jm included."""
    import pinocchio as pin

    q = np.asarray(q, float)
    M = np.atleast_2d(pin.crba(robot.model_actuated, robot.model_actuated.createData(), q))
    M = np.triu(M) + np.triu(M, 1).T  # crba fills the upper triangle (armature included)
    J = np.asarray(robot.jacobian(q)).reshape(6, robot.n)[:3]
    return J @ np.linalg.solve(M, J.T)


def effective_mass(robot: Robot, q: Any, normal: Any) -> float:
    """m_eff = 1 / (n^T J M^-1 J^T n): the arm's inertia along ``normal`` at q, rotor
    inertia N^2 Jm included (what the contact spring sees)."""
    n = np.asarray(normal, float) / np.linalg.norm(normal)
    inv = float(n @ _mobility(robot, q) @ n)
    return math.inf if inv <= 0 else 1.0 / inv


def tangential_mass(robot: Robot, q: Any, normal: Any) -> float:
    """The arm's lightest inertia along the surface of ``normal`` at q: 1 / the largest
    eigenvalue of P J M^-1 J^T P, P = I - n n^T (what the friction's slope acts on);
    inf where the tool cannot move along the surface."""
    n = np.asarray(normal, float) / np.linalg.norm(normal)
    P = np.eye(3) - np.outer(n, n)
    W = P @ _mobility(robot, q) @ P
    lam = float(np.linalg.eigvalsh(0.5 * (W + W.T))[-1])
    return math.inf if lam <= 1e-12 * max(1.0, float(np.trace(np.abs(W)))) else 1.0 / lam


def _fix(substeps: int, hs: float, limit: float) -> int:
    """The fewest plant substeps that bring h |s| from ``hs`` (at ``substeps``) to ``limit``."""
    return max(substeps + 1, math.ceil(substeps * hs / limit * (1 + 1e-12)))


def check_stable(
    env: Environment, robot: Robot, q: Any, h: float, where: str = "environment"
) -> None:
    """ValidationError when the contact of ``env`` at the arm's configuration q is too stiff
    or too damped for the RK4 step h (h |s| > RK4_LIMIT): names the term that sets |s|
    (``ke``, or ``be`` when the damping is over critical and its fast root is the one
    outside), m_eff, the stable step h < 2.5 / |s| and the largest stable k_e or b_e."""
    if not env.present:
        return
    m = effective_mass(robot, q, env.normal)
    if not math.isfinite(m):
        return  # the arm cannot move along the normal: no contact dynamics
    s = max(abs(z) for z in contact_modes(m, env.ke, env.be))
    if h * s <= RK4_LIMIT:
        return
    ke_max, be_max = stable_bounds(m, env.ke, env.be, h)
    wn = math.sqrt(env.ke / m)
    if h * wn > RK4_LIMIT:  # the spring alone is too stiff, whatever the damping
        form = "2.5 sqrt(m_eff / k_e)" if s == wn else "2.5 / |s|"
        raise ValidationError(
            f"{where}.ke",
            f"contact too stiff for the integration step h = {h:g} s: k_e = {env.ke:g} N/m, "
            f"b_e = {env.be:g} N s/m against m_eff = {m:.4g} kg gives |s| = {s:.4g} 1/s; "
            f"RK4 needs h < {form} = {RK4_LIMIT / s:.3g} s (more plant substeps or "
            f"a smaller Ts), or k_e <= {ke_max:.4g} N/m at this h",
        )
    raise ValidationError(
        f"{where}.be",
        f"contact too damped for the integration step h = {h:g} s: b_e = {env.be:g} N s/m "
        f"over critical (2 sqrt(k_e m_eff) = {2 * math.sqrt(env.ke * m):.4g}) against "
        f"m_eff = {m:.4g} kg and k_e = {env.ke:g} N/m gives the fast root |s| = {s:.4g} 1/s "
        f"(about b_e / m_eff); RK4 needs h < 2.5 / |s| = {RK4_LIMIT / s:.3g} s (more plant "
        f"substeps or a smaller Ts), or b_e <= {be_max:.4g} N s/m at this h",
    )


def check_accurate(
    env: Environment,
    robot: Robot,
    q: Any,
    Ts: float,
    substeps: int,
    where: str = "environment",
    *,
    stacklevel: int = 1,
) -> None:
    """ContactAccuracyWarning when a contact mode s of ``env`` at q (stable: see
    :func:`check_stable`) has h |s| above :func:`accuracy_limit` for its damping, h = Ts /
    substeps: RK4 then loses or gains more than ACCURACY of the amplitude per period beyond
    the exact decay. One line with h |s|, the limit, the error per period and the substeps
    that bring it under the limit (``stacklevel`` 1: the warning names the caller's line)."""
    if not env.present:
        return
    m = effective_mass(robot, q, env.normal)
    if not math.isfinite(m):
        return
    h = Ts / substeps
    for s in contact_modes(m, env.ke, env.be):
        hs = h * abs(s)
        limit = accuracy_limit(math.atan2(s.imag, s.real))
        if hs <= limit:
            continue
        err = rk4_period_error(h * s)
        term = "ke" if abs(s) <= math.sqrt(env.ke / m) * (1 + 1e-9) else "be"
        zeta = env.be / (2 * math.sqrt(env.ke * m))
        fix = _fix(substeps, hs, limit)
        warnings.warn(
            f"{where}.{term}: contact integrated stably but not accurately: h |s| = {hs:.3g} "
            f"(h = {h:.3g} s, |s| = {abs(s):.4g} 1/s, m_eff = {m:.4g} kg, damping ratio "
            f"{zeta:.3g}) is above RK4's {100 * ACCURACY:g} % accuracy limit {limit:.3g} for this "
            f"damping: it {'gains' if err > 0 else 'loses'} {100 * abs(err):.3g} % of the "
            f"amplitude per period 2 pi / |s| beyond the exact decay; {fix} plant substeps "
            f"(h = {Ts / fix:.3g} s) keep it within {100 * ACCURACY:g} %",
            ContactAccuracyWarning,
            stacklevel=stacklevel + 1,
        )
        return


def check_friction(
    env: Environment,
    robot: Robot,
    q: Any,
    f_n: float,
    Ts: float,
    substeps: int,
    where: str = "environment",
    *,
    stacklevel: int = 1,
) -> None:
    """The friction's regularised slope c = mu f_n / v_s (the tanh's at v_t = 0) is a damper
    along the surface: against the arm's tangential mass m_t at q its mode is the real
    s = -c / m_t, held to the contact's rules. ValidationError on ``v_s`` when h |s| >
    RK4_LIMIT, ContactAccuracyWarning above :func:`accuracy_limit` (pi), each with the
    smallest v_s and the plant substeps that make it accurate."""
    if not (env.present and env.mu > 0 and f_n > 0):
        return
    m_t = tangential_mass(robot, q, env.normal)
    if not math.isfinite(m_t):
        return  # the tool cannot slide: friction does no work
    h = Ts / substeps
    c = env.mu * f_n / env.v_s
    hs = h * c / m_t
    accurate = accuracy_limit(math.pi)
    if hs <= accurate:
        return
    stable = hs <= RK4_LIMIT
    text = (
        f"friction too steep for the integration step h = {h:.3g} s: its slope mu f_n / v_s "
        f"= {env.mu:g} x {f_n:.4g} N / {env.v_s:g} m/s = {c:.4g} N s/m against the arm's "
        f"mass along the surface m_t = {m_t:.4g} kg gives h c / m_t = {hs:.3g}, above "
        + (
            f"RK4's {100 * ACCURACY:g} % accuracy limit {accurate:.3g} (stable, but sticking and "
            "sliding speeds are off)"
            if stable
            else f"RK4's stability limit {RK4_LIMIT:g} (sticking and sliding are wrong)"
        )
        + f"; v_s >= {env.mu * f_n * h / (m_t * accurate):.3g} m/s or "
        f"{_fix(substeps, hs, accurate)} plant substeps keep it within {100 * ACCURACY:g} %"
    )
    if not stable:
        raise ValidationError(f"{where}.v_s", text)
    warnings.warn(f"{where}.v_s: {text}", ContactAccuracyWarning, stacklevel=stacklevel + 1)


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
