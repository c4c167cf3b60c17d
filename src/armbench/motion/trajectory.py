"""Reference trajectories: joint-space profiles, Cartesian paths, and IK mapping.

Every trajectory is an immutable, validated object with

* ``n``: the number of joints (or Cartesian coordinates, 3 for a point path);
* ``duration``: the time [s] at which it reaches its final value (``math.inf`` for the
  periodic/analytic ones);
* ``evaluate(t) -> (q, qd, qdd)``: for an array ``t`` of shape (N,) three arrays of shape
  (N, n); for a scalar ``t`` three arrays of shape (n,).

Time convention (all classes): the trajectory is defined on ``[t_start, duration]``
(``t_start`` is 0 except for via-point and sampled trajectories whose first time is later).
Before ``t_start`` it holds its initial value, after ``duration`` its final value, both with
zero velocity and acceleration. At the end points themselves the formula is used, so a
profile ending with a non-zero velocity (e.g. ``Cubic(..., qdf=1)``) reports that velocity
at ``t == duration`` and zero just after: the held reference is then discontinuous in qd.

Evaluation is vectorized over time (no Python loop over samples). The formulas are those of
Craig, *Introduction to Robotics: Mechanics and Control* (3rd ed.), ch. 7, and Siciliano et
al., *Robotics: Modelling, Planning and Control*, ch. 4; each class cites its own.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Callable, Mapping
from typing import Any, ClassVar

import numpy as np
from scipy.interpolate import CubicHermiteSpline, CubicSpline

from armbench.util.errors import UnreachableError, ValidationError
from armbench.util.registry import Registry
from armbench.util.validate import choice

__all__ = [
    "LSPB",
    "Analytic",
    "CartesianCircle",
    "CartesianLine",
    "CartesianViaPoints",
    "Constant",
    "Cubic",
    "Quintic",
    "Sampled",
    "Sinusoid",
    "Step",
    "Trajectory",
    "ViaPoints",
    "kinds",
    "to_joint_trajectory",
]

Triple = tuple[np.ndarray, np.ndarray, np.ndarray]


# --------------------------------------------------------------------------- validation


def _frozen(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=float)  # own copy, so the caller's array cannot alias ours
    a.setflags(write=False)
    return a


def _vector(field: str, value: Any, n: int | None = None) -> np.ndarray:
    """A finite 1-D float vector; a scalar becomes length 1 (or is broadcast to ``n``)."""
    try:
        arr = np.atleast_1d(np.asarray(value, dtype=float))
    except (TypeError, ValueError) as e:
        raise ValidationError(field, f"must be a number or a 1-D list of numbers ({e})") from e
    if arr.ndim != 1:
        raise ValidationError(field, f"must be a scalar or a 1-D list, got shape {arr.shape}")
    if n is not None:
        if arr.size == 1 and n != 1:
            arr = np.full(n, arr[0])
        elif arr.size != n:
            raise ValidationError(field, f"must have {n} entries, got {arr.size}")
    if arr.size == 0:
        raise ValidationError(field, "must not be empty")
    if not np.all(np.isfinite(arr)):
        raise ValidationError(field, f"must be finite (no NaN/inf), got {arr.tolist()}")
    return _frozen(arr)


def _matrix(field: str, value: Any, ncols: int | None = None) -> np.ndarray:
    """A finite 2-D float array (K, n); a 1-D input is one column."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as e:
        raise ValidationError(field, f"must be a (K, n) array of numbers ({e})") from e
    if arr.ndim == 1:
        arr = arr[:, None]
    if arr.ndim != 2 or arr.shape[0] == 0 or arr.shape[1] == 0:
        raise ValidationError(field, f"must be a non-empty (K, n) array, got shape {arr.shape}")
    if ncols is not None and arr.shape[1] != ncols:
        raise ValidationError(field, f"must have {ncols} columns, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValidationError(field, "must be finite (no NaN/inf)")
    return _frozen(arr)


def _positive(field: str, value: Any, *, allow_zero: bool = False) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError) as e:
        raise ValidationError(field, f"must be a number, got {value!r}") from e
    if not math.isfinite(v) or v < 0 or (v == 0 and not allow_zero):
        allowed = ">= 0" if allow_zero else "> 0"
        raise ValidationError(field, f"must be finite and {allowed}, got {v!r}")
    return v


def _times(field: str, value: Any, k: int | None = None) -> np.ndarray:
    """Strictly increasing, non-negative knot times."""
    t = _vector(field, value)
    if k is not None and t.size != k:
        raise ValidationError(field, f"must have {k} entries (one per point), got {t.size}")
    if t.size < 2:
        raise ValidationError(field, f"needs at least 2 times, got {t.size}")
    if t[0] < 0:
        raise ValidationError(field, f"must start at t >= 0, got {t[0]:g}")
    dt = np.diff(t)
    if np.any(dt <= 0):
        i = int(np.argmax(dt <= 0))
        raise ValidationError(
            field,
            f"must be strictly increasing: times[{i}] = {t[i]:g} s, times[{i + 1}] = "
            f"{t[i + 1]:g} s",
        )
    return t


def _same_n(field: str, arr: np.ndarray, n: int) -> np.ndarray:
    if arr.size != n:
        raise ValidationError(field, f"must have {n} entries (like q0), got {arr.size}")
    return arr


# --------------------------------------------------------------------------- base class


#: reference kind -> trajectory class (armbench.util.registry): every class declared with
#: a ``kind`` registers itself, here, in a user's module or in an outside package's module
#: named by the entry-point group "armbench.trajectories"
REGISTRY: Registry[type[Trajectory]] = Registry("trajectory kind", "armbench.trajectories")


def kinds() -> dict[str, type[Trajectory]]:
    """Reference kind -> trajectory class, for every class declared with a ``kind``, in the
    order of definition (outside packages' entry points loaded first)."""
    return REGISTRY.items()


class Trajectory(ABC):
    """Abstract base of every reference trajectory (see the module docstring).

    Subclasses set their attributes through ``_set`` in ``__init__`` and implement
    ``_evaluate(t)`` for times already clamped to ``[t_start, duration]``; the base class does
    the input checks, the hold-before/after logic and the scalar/array shapes.

    A subclass declared ``class Quintic(Trajectory, kind="quintic")`` is a reference kind of
    scenario files (:func:`kinds`): its ``[reference]`` keys are its constructor's
    parameters, so a new class is a new kind with nothing else to edit. ``file_keys`` renames
    a parameter whose name the file uses otherwise (``kind`` is the table's selector),
    ``file_defaults`` gives a required parameter a default in files only, and ``cartesian``
    marks a point path (n = 3) that a scenario maps to joints through the robot's IK.
    """

    n: int
    duration: float
    reference_kind: ClassVar[str | None] = None
    cartesian: ClassVar[bool] = False
    file_keys: ClassVar[Mapping[str, str]] = {}
    file_defaults: ClassVar[Mapping[str, Any]] = {}

    def __init_subclass__(cls, *, kind: str | None = None, **kw: Any) -> None:
        super().__init_subclass__(**kw)
        cls.reference_kind = kind  # set on every subclass: a kind is not inherited
        if kind is not None:  # a kind taken by another class is refused (a TypeError)
            REGISTRY.register(kind, cls, field="kind")

    def _set(self, **attrs: Any) -> None:
        for k, v in attrs.items():
            object.__setattr__(self, k, v)

    def __setattr__(self, name: str, value: Any) -> None:
        raise AttributeError(f"{type(self).__name__} is immutable; build a new one instead")

    def __delattr__(self, name: str) -> None:
        raise AttributeError(f"{type(self).__name__} is immutable")

    @property
    def t_start(self) -> float:
        """First time of the defined interval [s]; the initial value is held before it."""
        return 0.0

    def evaluate(self, t: Any) -> Triple:
        """Desired (q, qd, qdd) at time(s) ``t`` [s]: (n,) each for a scalar, (N, n) for (N,)."""
        try:
            tt = np.asarray(t, dtype=float)
        except (TypeError, ValueError) as e:
            raise ValidationError("t", f"must be a time or a 1-D array of times ({e})") from e
        if tt.ndim > 1:
            raise ValidationError("t", f"must be a scalar or a 1-D array, got shape {tt.shape}")
        scalar = tt.ndim == 0
        tt = np.atleast_1d(tt)
        if np.any(np.isnan(tt)):
            raise ValidationError("t", "must not contain NaN")
        q, qd, qdd = self._hold(tt)
        if scalar:
            return q[0], qd[0], qdd[0]
        return q, qd, qdd

    def _hold(self, t: np.ndarray) -> Triple:
        lo, hi = self.t_start, self.duration
        q, qd, qdd = self._evaluate(np.clip(t, lo, hi))
        outside = ((t < lo) | (t > hi))[:, None]
        if np.any(outside):
            qd = np.where(outside, 0.0, qd)
            qdd = np.where(outside, 0.0, qdd)
        return q, qd, qdd

    @abstractmethod
    def _evaluate(self, t: np.ndarray) -> Triple:
        """(q, qd, qdd), each (N, n), for times t (N,) inside [t_start, duration]."""

    def __repr__(self) -> str:
        return f"{type(self).__name__}(n={self.n}, duration={self.duration:g})"


# --------------------------------------------------------------------------- polynomials


def _poly_eval(b: np.ndarray, tau: np.ndarray, T: float | np.ndarray) -> Triple:
    """Evaluate q = sum_k b_k tau^k with tau = t/T normalized, and its time derivatives.

    ``b`` is (d+1, n) or (N, d+1, n) (one row of coefficients per sample). Working in the
    normalized time keeps the coefficients O(|q|) whatever T is (better conditioning).
    """
    tau = tau[:, None]
    T = np.asarray(T, dtype=float)
    T = T[:, None] if T.ndim == 1 else T
    coef = b if b.ndim == 3 else np.broadcast_to(b, (tau.shape[0], *b.shape))
    d = coef.shape[1] - 1
    q = coef[:, d]
    dq = d * coef[:, d]
    ddq = d * (d - 1) * coef[:, d]
    for k in range(d - 1, -1, -1):  # Horner over the (<= 6) degrees, not over time
        q = q * tau + coef[:, k]
        if k >= 1:
            dq = dq * tau + k * coef[:, k]
        if k >= 2:
            ddq = ddq * tau + k * (k - 1) * coef[:, k]
    return q, dq / T, ddq / T**2


def _cubic_coeffs(q0, qf, v0, vf, T) -> np.ndarray:
    """Normalized cubic coefficients (4, ...): Craig Eq. (7.11) with a_k T^k -> b_k."""
    h = qf - q0
    return np.stack([q0, v0 * T, 3 * h - (2 * v0 + vf) * T, -2 * h + (v0 + vf) * T])


def _quintic_coeffs(q0, qf, v0, vf, a0, af, T) -> np.ndarray:
    """Normalized quintic coefficients (6, ...): Craig Eq. (7.19) with a_k T^k -> b_k."""
    h = qf - q0
    T2 = T * T
    return np.stack(
        [
            q0,
            v0 * T,
            a0 * T2 / 2,
            (20 * h - (8 * vf + 12 * v0) * T - (3 * a0 - af) * T2) / 2,
            (-30 * h + (14 * vf + 16 * v0) * T + (3 * a0 - 2 * af) * T2) / 2,
            (12 * h - 6 * (vf + v0) * T + (af - a0) * T2) / 2,
        ]
    )


class Cubic(Trajectory, kind="cubic"):
    """Third-order polynomial from q0 to qf in T seconds with end velocities qd0, qdf.

    Craig, *Introduction to Robotics* (3rd ed.), §7.3, Eqs. (7.3), (7.11)::

        q(t) = a0 + a1 t + a2 t^2 + a3 t^3,
        a0 = q0, a1 = qd0,
        a2 = 3 (qf - q0) / T^2 - 2 qd0 / T - qdf / T,
        a3 = -2 (qf - q0) / T^3 + (qdf + qd0) / T^2

    (Siciliano et al., §4.2.1). The acceleration is linear in t and in general non-zero at
    both ends (a step in qdd when the trajectory starts and stops).
    """

    def __init__(self, q0: Any, qf: Any, T: float, qd0: Any = 0.0, qdf: Any = 0.0):
        q0 = _vector("q0", q0)
        n = q0.size
        qf = _same_n("qf", _vector("qf", qf), n)
        T = _positive("T", T)
        qd0 = _vector("qd0", qd0, n)
        qdf = _vector("qdf", qdf, n)
        self._set(
            n=n,
            duration=T,
            q0=q0,
            qf=qf,
            qd0=qd0,
            qdf=qdf,
            _b=_frozen(_cubic_coeffs(q0, qf, qd0, qdf, T)),
        )

    def _evaluate(self, t: np.ndarray) -> Triple:
        return _poly_eval(self._b, t / self.duration, self.duration)


class Quintic(Trajectory, kind="quintic"):
    """Fifth-order polynomial with end positions, velocities and accelerations.

    Craig, *Introduction to Robotics* (3rd ed.), §7.3, Eqs. (7.18)-(7.19)::

        a0 = q0, a1 = qd0, a2 = qdd0 / 2,
        a3 = (20 h - (8 qdf + 12 qd0) T - (3 qdd0 - qddf) T^2) / (2 T^3),
        a4 = (-30 h + (14 qdf + 16 qd0) T + (3 qdd0 - 2 qddf) T^2) / (2 T^4),
        a5 = (12 h - 6 (qdf + qd0) T + (qddf - qdd0) T^2) / (2 T^5),   h = qf - q0

    (Siciliano et al., §4.2.1). With the defaults (rest to rest, zero end accelerations) the
    acceleration is continuous when the motion starts and stops.
    """

    def __init__(
        self,
        q0: Any,
        qf: Any,
        T: float,
        qd0: Any = 0.0,
        qdf: Any = 0.0,
        qdd0: Any = 0.0,
        qddf: Any = 0.0,
    ):
        q0 = _vector("q0", q0)
        n = q0.size
        qf = _same_n("qf", _vector("qf", qf), n)
        T = _positive("T", T)
        qd0, qdf = _vector("qd0", qd0, n), _vector("qdf", qdf, n)
        qdd0, qddf = _vector("qdd0", qdd0, n), _vector("qddf", qddf, n)
        b = _quintic_coeffs(q0, qf, qd0, qdf, qdd0, qddf, T)
        self._set(
            n=n,
            duration=T,
            q0=q0,
            qf=qf,
            qd0=qd0,
            qdf=qdf,
            qdd0=qdd0,
            qddf=qddf,
            _b=_frozen(b),
        )

    def _evaluate(self, t: np.ndarray) -> Triple:
        return _poly_eval(self._b, t / self.duration, self.duration)


# --------------------------------------------------------------------------- LSPB


class LSPB(Trajectory, kind="lspb"):
    """Linear segment with parabolic blends (trapezoidal velocity), rest to rest, per joint.

    Each joint accelerates at ``qdd_max`` for a blend time tb, cruises at ``qdd_max * tb``
    and decelerates symmetrically (Craig, *Introduction to Robotics*, 3rd ed., §7.3,
    "linear function with parabolic blends", Eqs. (7.20)-(7.24); Siciliano et al., §4.2.1,
    trapezoidal velocity profile).
    For a joint moving ``D = |qf - q0|`` with limits V = qd_max, A = qdd_max the fastest
    motion takes::

        t_min = D / V + V / A            if D > V^2 / A  (trapezoid: cruise at V)
        t_min = 2 sqrt(D / A)            otherwise       (triangle: V never reached)

    All joints are synchronized to finish together at ``T`` (given) or at the slowest
    joint's t_min. Every joint keeps its acceleration limit and lowers its cruise speed to
    fit T, with Craig's blend time (root of A tb^2 - A T tb + D = 0)::

        tb = T / 2 - sqrt(A^2 T^2 - 4 A D) / (2 A)

    so |qd| <= qd_max and |qdd| <= qdd_max hold for every joint. A joint whose tb equals
    T / 2 has a triangular profile. ``qd_max`` and ``qdd_max`` are scalars or per joint.

    Attributes: ``min_time`` (the slowest joint's t_min), ``blend_time`` (n,),
    ``cruise_velocity`` (n,, signed).
    """

    def __init__(
        self,
        q0: Any,
        qf: Any,
        *,
        qd_max: Any,
        qdd_max: Any,
        T: float | None = None,
    ):
        q0 = _vector("q0", q0)
        n = q0.size
        qf = _same_n("qf", _vector("qf", qf), n)
        V = _limit("qd_max", qd_max, n)
        A = _limit("qdd_max", qdd_max, n)
        D = np.abs(qf - q0)
        t_min_j = np.where(D > V**2 / A, D / V + V / A, 2 * np.sqrt(D / A))
        t_min = float(np.max(t_min_j))
        if T is None:
            T = t_min
        else:
            T = _positive("T", T)
            # a relative slack so that T = min_time computed elsewhere is accepted
            if T < t_min * (1 - 1e-12):
                j = int(np.argmax(t_min_j))
                raise ValidationError(
                    "T",
                    f"T = {T:.6g} s is too short for qd_max/qdd_max: the minimum feasible time "
                    f"is {t_min:.6g} s (joint {j})",
                )
        # Craig's root rationalized, tb = 2 D / (A T + sqrt(disc)), has no cancellation for
        # small D; a discriminant within rounding of 0 (the triangular joint that sets T)
        # is snapped to 0 so that its tb is T/2 exactly rather than off by sqrt(eps).
        AT = A * T
        disc = A * (A * T**2 - 4 * D)
        disc = np.where(disc <= 64 * np.finfo(float).eps * AT**2, 0.0, disc)
        tb = np.where(D > 0, 2 * D / (AT + np.sqrt(disc)), 0.0)
        sgn = np.sign(qf - q0)
        self._set(
            n=n,
            duration=float(T),
            q0=q0,
            qf=qf,
            qd_max=V,
            qdd_max=A,
            min_time=t_min,
            blend_time=_frozen(tb),
            cruise_velocity=_frozen(sgn * A * tb),
            _sa=_frozen(sgn * A),
        )

    def _evaluate(self, t: np.ndarray) -> Triple:
        T, tb, sa = self.duration, self.blend_time, self._sa
        t = t[:, None]
        acc = t < tb
        dec = t > T - tb
        tr = T - t
        q = np.where(
            acc,
            self.q0 + sa * t**2 / 2,
            np.where(dec, self.qf - sa * tr**2 / 2, self.q0 + sa * tb * (t - tb / 2)),
        )
        qd = np.where(acc, sa * t, np.where(dec, sa * tr, sa * tb))
        qdd = np.where(acc, sa, np.where(dec, -sa, 0.0))
        return q, qd, qdd


def _limit(field: str, value: Any, n: int) -> np.ndarray:
    arr = _vector(field, value, n)
    if np.any(arr <= 0):
        raise ValidationError(field, f"must be > 0 for every joint, got {arr.tolist()}")
    return arr


# --------------------------------------------------------------------------- via points


class ViaPoints(Trajectory, kind="via_points"):
    """Multi-segment spline through via points ``points`` (K, n) at ``times`` (K,).

    ``kind="cubic"``: the interpolating cubic spline with clamped (zero) end velocities,
    ``scipy.interpolate.CubicSpline(bc_type="clamped")`` (Siciliano et al., §4.2.2, the
    cubic spline with continuous accelerations at the path points): q, qd and qdd are
    continuous; the acceleration at the two ends is whatever the spline needs.

    ``kind="quintic"``: one Craig Eq. (7.19) quintic per segment, with the knot velocities
    chosen by the heuristic of Craig §7.3 / Siciliano §4.2.2: the mean of the two adjacent
    segment slopes when they have the same sign, zero when the path reverses (or a segment
    is flat), zero at the ends; knot accelerations are zero. Velocity and acceleration are
    continuous, and the path does not overshoot a via point where the motion reverses.

    Times must be strictly increasing and >= 0; before ``times[0]`` the first point is held.
    In scenario files ``kind`` is spelled ``interpolation``.
    """

    file_keys = {"kind": "interpolation"}

    def __init__(self, points: Any, times: Any, kind: str = "cubic"):
        P = _matrix("points", points)
        K, n = P.shape
        if K < 2:
            raise ValidationError("points", f"needs at least 2 via points, got {K}")
        tk = _times("times", times, K)
        kind = choice("kind", kind, ("cubic", "quintic"))
        attrs: dict[str, Any] = {}
        if kind == "cubic":
            attrs["_spline"] = CubicSpline(tk, P, axis=0, bc_type="clamped")
        else:
            h = np.diff(tk)[:, None]
            m = np.diff(P, axis=0) / h  # segment slopes (K-1, n)
            same = np.sign(m[:-1]) * np.sign(m[1:]) > 0
            v = np.zeros_like(P)
            v[1:-1] = np.where(same, (m[:-1] + m[1:]) / 2, 0.0)
            zero = np.zeros_like(P[:-1])
            b = _quintic_coeffs(P[:-1], P[1:], v[:-1], v[1:], zero, zero, h)  # (6, K-1, n)
            attrs["_b"] = _frozen(np.moveaxis(b, 0, 1))  # (K-1, 6, n)
            attrs["knot_velocities"] = _frozen(v)
        self._set(n=n, duration=float(tk[-1]), points=P, times=tk, kind=kind, **attrs)

    @property
    def t_start(self) -> float:
        return float(self.times[0])

    def _evaluate(self, t: np.ndarray) -> Triple:
        if self.kind == "cubic":
            s = self._spline
            return s(t), s(t, 1), s(t, 2)
        tk = self.times
        i = np.clip(np.searchsorted(tk, t, side="right") - 1, 0, tk.size - 2)
        h = tk[i + 1] - tk[i]
        return _poly_eval(self._b[i], (t - tk[i]) / h, h)


class Sampled(Trajectory):
    """A trajectory through precomputed samples ``q`` (N, n) at times ``t`` (N,).

    Interpolated by ``scipy.interpolate.CubicSpline`` (``bc_type``: "not-a-knot" by default,
    "clamped" for zero end velocities, "natural", or a 2-tuple as scipy accepts), so q, qd,
    qdd are continuous and qd, qdd are the spline's derivatives. If ``qd`` (N, n) is given
    the interpolant is the C1 cubic Hermite spline through (q, qd) instead (qd is matched
    exactly at the samples; qdd is then piecewise linear and jumps at the samples).
    Times must be strictly increasing and >= 0; the first sample is held before t[0].
    """

    def __init__(self, t: Any, q: Any, qd: Any = None, bc_type: Any = "not-a-knot"):
        Q = _matrix("q", q)
        N, n = Q.shape
        tk = _times("t", t, N)
        if qd is not None:
            Qd = _matrix("qd", qd, n)
            if Qd.shape[0] != N:
                raise ValidationError("qd", f"must have shape {Q.shape} like q, got {Qd.shape}")
            spline = CubicHermiteSpline(tk, Q, Qd, axis=0)
        else:
            if isinstance(bc_type, str):
                choice("bc_type", bc_type, ("not-a-knot", "clamped", "natural"))
            try:
                spline = CubicSpline(tk, Q, axis=0, bc_type=bc_type)
            except ValueError as e:
                raise ValidationError("bc_type", str(e)) from e
        self._set(n=n, duration=float(tk[-1]), t=tk, q=Q, _spline=spline)

    @property
    def t_start(self) -> float:
        return float(self.t[0])

    def _evaluate(self, t: np.ndarray) -> Triple:
        s = self._spline
        return s(t), s(t, 1), s(t, 2)


# --------------------------------------------------------------------------- analytic


class Sinusoid(Trajectory, kind="sinusoid"):
    """q_i(t) = offset_i + amplitude_i sin(omega_i t + phase_i), per joint; duration = inf.

    Evaluated as A (sin(w t) cos(phase) + cos(w t) sin(phase)), with cos/sin of a phase
    within 1e-15 of a multiple of pi/2 taken as exactly 0 or +-1, so that ``phase = pi/2``
    gives exactly cos(w t) (no rounding of ``t + pi/2``). Arguments are scalars or per
    joint and are broadcast together. Before t = 0 the value at t = 0 is held.
    """

    def __init__(self, amplitude: Any, omega: Any, phase: Any = 0.0, offset: Any = 0.0):
        arrs = {
            k: _vector(k, v)
            for k, v in dict(amplitude=amplitude, omega=omega, phase=phase, offset=offset).items()
        }
        try:
            n = int(np.broadcast_shapes(*(a.shape for a in arrs.values()))[0])
        except ValueError as e:
            sizes = {k: a.size for k, a in arrs.items()}
            raise ValidationError("amplitude", f"argument lengths do not match: {sizes}") from e
        A, w, ph, off = (_vector(k, a, n) for k, a in arrs.items())
        c, s = np.cos(ph), np.sin(ph)
        c[np.abs(c) < 1e-15] = 0.0
        s[np.abs(s) < 1e-15] = 0.0
        self._set(
            n=n,
            duration=math.inf,
            amplitude=A,
            omega=w,
            phase=ph,
            offset=off,
            _c=_frozen(c),
            _s=_frozen(s),
        )

    def _evaluate(self, t: np.ndarray) -> Triple:
        wt = t[:, None] * self.omega
        sw, cw = np.sin(wt), np.cos(wt)
        A, w = self.amplitude, self.omega
        osc = sw * self._c + cw * self._s  # sin(w t + phase)
        q = A * osc + self.offset
        qd = A * w * (cw * self._c - sw * self._s)
        qdd = -(A * w * w) * osc
        return q, qd, qdd


class Analytic(Trajectory):
    """A user-given analytic reference: ``f(t)``, ``df(t)``, ``ddf(t)`` for t of shape (N,)
    return arrays of shape (N, n) (position, velocity, acceleration). The functions are
    trusted to be consistent derivatives; their outputs are checked for shape and NaN.
    ``duration`` defaults to inf.
    """

    def __init__(
        self,
        f: Callable[[np.ndarray], Any],
        df: Callable[[np.ndarray], Any],
        ddf: Callable[[np.ndarray], Any],
        n: int,
        duration: float = math.inf,
    ):
        for name, fn in (("f", f), ("df", df), ("ddf", ddf)):
            if not callable(fn):
                raise ValidationError(name, f"must be callable, got {type(fn).__name__}")
        if int(n) != n or n < 1:
            raise ValidationError("n", f"must be a positive integer, got {n!r}")
        duration = float(duration)
        if duration != math.inf:
            duration = _positive("duration", duration)
        self._set(n=int(n), duration=duration, f=f, df=df, ddf=ddf)
        self.evaluate(np.array([0.0]))  # fail now, not mid-simulation, on a bad f

    def _evaluate(self, t: np.ndarray) -> Triple:
        out = []
        for name, fn in (("f", self.f), ("df", self.df), ("ddf", self.ddf)):
            v = np.asarray(fn(t), dtype=float)
            if v.shape == (t.size,) and self.n == 1:
                v = v[:, None]
            if v.shape != (t.size, self.n):
                raise ValidationError(
                    name, f"must return shape (N, n) = {(t.size, self.n)}, got {v.shape}"
                )
            if not np.all(np.isfinite(v)):
                raise ValidationError(name, "returned NaN or inf")
            out.append(v)
        return out[0], out[1], out[2]


class Step(Trajectory, kind="step"):
    """A step reference: q0 for t < t_step, qf from t_step on; qd = qdd = 0 everywhere.

    This is a *discontinuous* reference (a set-point change, as in the textbook's step
    responses and the Stanford-arm thesis' step case): its reported qd and qdd are zero, not
    the Dirac impulses of the true derivative, so feed-forward terms see nothing of the
    jump. duration = t_step.
    """

    def __init__(self, q0: Any, qf: Any, t_step: float = 0.0):
        q0 = _vector("q0", q0)
        qf = _same_n("qf", _vector("qf", qf), q0.size)
        t_step = _positive("t_step", t_step, allow_zero=True)
        self._set(n=q0.size, duration=t_step, q0=q0, qf=qf, t_step=t_step)

    def _hold(self, t: np.ndarray) -> Triple:
        # the base class would clamp t < 0 to 0, i.e. to qf when t_step = 0
        return self._evaluate(t)

    def _evaluate(self, t: np.ndarray) -> Triple:
        q = np.where(t[:, None] >= self.t_step, self.qf, self.q0)
        z = np.zeros_like(q)
        return q, z, z.copy()


class Constant(Trajectory, kind="constant"):
    """A constant reference q (set-point regulation); duration = 0."""

    def __init__(self, q: Any):
        q = _vector("q", q)
        self._set(n=q.size, duration=0.0, q=q)

    def _evaluate(self, t: np.ndarray) -> Triple:
        q = np.broadcast_to(self.q, (t.size, self.n)).copy()
        return q, np.zeros_like(q), np.zeros_like(q)


# --------------------------------------------------------------------------- Cartesian


def _time_scaling(profile: str, T: float, t: np.ndarray) -> Triple:
    """s(t) in [0, 1] on [0, T] and its derivatives, each (N,).

    "quintic": s = 10 tau^3 - 15 tau^4 + 6 tau^5 (Craig Eq. 7.19, rest to rest);
    "cubic": s = 3 tau^2 - 2 tau^3 (Craig Eq. 7.6);
    "lspb": trapezoidal speed with blend time T/3 (cruise 1.5/T, acceleration 4.5/T^2).
    """
    if profile == "lspb":
        tb, vc = T / 3, 1.5 / T
        a = vc / tb
        acc, dec = t < tb, t > T - tb
        tr = T - t
        s = np.where(acc, a * t**2 / 2, np.where(dec, 1 - a * tr**2 / 2, vc * (t - tb / 2)))
        sd = np.where(acc, a * t, np.where(dec, a * tr, vc))
        sdd = np.where(acc, a, np.where(dec, -a, 0.0))
        return s, sd, sdd
    b = _SCALING[profile]
    s, sd, sdd = _poly_eval(b, t / T, T)
    return s[:, 0], sd[:, 0], sdd[:, 0]


_SCALING = {
    "cubic": _frozen(_cubic_coeffs(*np.array([[0.0], [1.0], [0.0], [0.0]]), 1.0)),
    "quintic": _frozen(_quintic_coeffs(*np.array([[0.0], [1.0], [0.0], [0.0], [0.0], [0.0]]), 1.0)),
}
_PROFILES = ("quintic", "cubic", "lspb")


class CartesianLine(Trajectory, kind="cartesian_line"):
    """Straight line of a point from p0 to p1 [m] in T [s]: p = p0 + (p1 - p0) s(t).

    The time scaling s(t) (``profile``: "quintic", "cubic" or "lspb", see
    ``_time_scaling``) starts and ends at rest (Craig §7.4, Cartesian straight-line motion;
    Siciliano §4.3.1-4.3.2, segment path primitive with a time law s(t)). n = 3; evaluate
    gives the point's position, velocity and acceleration.
    """

    cartesian = True

    def __init__(self, p0: Any, p1: Any, T: float, profile: str = "quintic"):
        p0, p1 = _vector("p0", p0), _vector("p1", p1)
        if p0.size != 3:
            raise ValidationError("p0", f"must be a 3-D point, got {p0.size} entries")
        if p1.size != 3:
            raise ValidationError("p1", f"must be a 3-D point, got {p1.size} entries")
        T = _positive("T", T)
        profile = choice("profile", profile, _PROFILES)
        length = float(np.linalg.norm(p1 - p0))
        self._set(n=3, duration=T, p0=p0, p1=p1, profile=profile, length=length)

    def _evaluate(self, t: np.ndarray) -> Triple:
        s, sd, sdd = _time_scaling(self.profile, self.duration, t)
        d = self.p1 - self.p0
        return self.p0 + s[:, None] * d, sd[:, None] * d, sdd[:, None] * d


class CartesianCircle(Trajectory, kind="cartesian_circle"):
    """Circular arc of a point: centre, radius [m], plane normal, ``turns`` turns in T [s].

    p = c + r (cos(theta) u + sin(theta) v), theta = start_angle + 2 pi turns s(t)
    (Siciliano §4.3.1, circle path primitive; time law s(t) as in CartesianLine).
    (u, v, normal/|normal|) is right-handed: u is the world x axis projected onto the
    plane (the y axis if the normal is within ~25 deg of x), v = n x u; so for normal = z
    the motion is counter-clockwise in the xy plane from angle ``start_angle`` measured
    from x. A negative ``turns`` runs the other way. Scenario files may leave out
    ``normal``: the xy plane, [0, 0, 1].
    """

    cartesian = True
    file_defaults = {"normal": [0.0, 0.0, 1.0]}

    def __init__(
        self,
        center: Any,
        radius: float,
        normal: Any,
        T: float,
        start_angle: float = 0.0,
        turns: float = 1.0,
        profile: str = "quintic",
    ):
        c = _vector("center", center)
        if c.size != 3:
            raise ValidationError("center", f"must be a 3-D point, got {c.size} entries")
        r = _positive("radius", radius)
        nv = _vector("normal", normal)
        if nv.size != 3:
            raise ValidationError("normal", f"must be a 3-D vector, got {nv.size} entries")
        norm = float(np.linalg.norm(nv))
        if norm < 1e-12:
            raise ValidationError("normal", f"must be a non-zero vector, got {nv.tolist()}")
        nv = nv / norm
        T = _positive("T", T)
        a0 = float(_vector("start_angle", start_angle)[0])
        turns = float(_vector("turns", turns)[0])
        if turns == 0:
            raise ValidationError("turns", "must be non-zero")
        profile = choice("profile", profile, _PROFILES)
        e = np.array([1.0, 0.0, 0.0]) if abs(nv[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
        u = e - (e @ nv) * nv
        u /= np.linalg.norm(u)
        v = np.cross(nv, u)
        self._set(
            n=3,
            duration=T,
            center=c,
            radius=r,
            normal=_frozen(nv),
            start_angle=a0,
            turns=turns,
            profile=profile,
            u=_frozen(u),
            v=_frozen(v),
        )

    def _evaluate(self, t: np.ndarray) -> Triple:
        s, sd, sdd = _time_scaling(self.profile, self.duration, t)
        k = 2 * math.pi * self.turns
        th = (self.start_angle + k * s)[:, None]
        thd, thdd = (k * sd)[:, None], (k * sdd)[:, None]
        radial = np.cos(th) * self.u + np.sin(th) * self.v
        tangent = -np.sin(th) * self.u + np.cos(th) * self.v
        r = self.radius
        p = self.center + r * radial
        pd = r * thd * tangent
        pdd = r * thdd * tangent - r * thd**2 * radial
        return p, pd, pdd


class CartesianViaPoints(ViaPoints, kind="cartesian_via_points"):
    """A 3-D point path through via points (K, 3) at times (K,): a ViaPoints with n = 3."""

    cartesian = True

    def __init__(self, points: Any, times: Any, kind: str = "cubic"):
        _matrix("points", points, 3)
        super().__init__(points, times, kind)


# --------------------------------------------------------------------------- IK mapping


def to_joint_trajectory(
    cart: Trajectory,
    ik: Callable[[np.ndarray, np.ndarray | None], Any],
    *,
    dt: float = 0.01,
    q0: Any = None,
    jacobian: Callable[[np.ndarray], Any] | None = None,
    max_step: float = 0.5,
) -> Sampled:
    """Map a Cartesian point path to a joint trajectory through inverse kinematics.

    The lecture's Cartesian control method I: Cartesian trajectory -> IK -> joint
    reference. ``cart`` is sampled on [t_start, duration] every ``dt`` seconds (shrunk
    slightly so that the last sample falls on the end), and ``ik(p, q_guess)`` is called at
    each sample with the previous solution as guess (``q0``, possibly None, for the first);
    it must return a joint vector or raise ``UnreachableError``. The result is a ``Sampled``
    cubic spline through the IK samples, so qd and qdd come from the spline; its end
    velocity is clamped to zero where the Cartesian velocity is zero (rest-to-rest profiles),
    not-a-knot otherwise. If ``jacobian(q)`` (the (m, n) positional Jacobian) is given, qd
    at the samples is J^+ pd instead and the spline is a C1 Hermite one.

    Raises ``UnreachableError`` naming the first unreachable sample time and point (with
    attributes ``t`` and ``point``), and ``ValidationError("ik", ...)`` if two consecutive
    joint samples differ by more than ``max_step`` [rad or m]: the IK jumped to another
    branch (elbow up/down, a wrapped angle), which a controller would see as a step.
    """
    if not isinstance(cart, Trajectory):
        raise ValidationError("cart", f"must be a Trajectory, got {type(cart).__name__}")
    if not callable(ik):
        raise ValidationError("ik", "must be a callable ik(p, q_guess) -> q")
    t0, tf = cart.t_start, cart.duration
    if not math.isfinite(tf) or tf <= t0:
        raise ValidationError("cart", f"must have a finite duration > t_start, got {tf:g} s")
    dt = _positive("dt", dt)
    max_step = _positive("max_step", max_step)
    guess = None if q0 is None else _vector("q0", q0)
    N = int(math.ceil((tf - t0) / dt - 1e-9)) + 1
    ts = np.linspace(t0, tf, max(N, 2))
    P, Pd, _ = cart.evaluate(ts)

    Q = []
    for k in range(ts.size):  # IK is a per-point callable; no way around the loop
        p = P[k].copy()
        try:
            q = ik(p, None if guess is None else guess.copy())
        except UnreachableError as e:
            pt = ", ".join(f"{x:.6g}" for x in p)
            err = UnreachableError(
                f"Cartesian path leaves the workspace at t = {ts[k]:.6g} s, point ({pt}) m: {e}"
            )
            err.t, err.point = float(ts[k]), p
            raise err from e
        q = np.atleast_1d(np.asarray(q, dtype=float))
        if q.ndim != 1 or (Q and q.shape != Q[0].shape) or not np.all(np.isfinite(q)):
            raise ValidationError(
                "ik",
                f"must return a finite joint vector of fixed length; got {q.tolist()} at "
                f"t = {ts[k]:.6g} s",
            )
        Q.append(q)
        guess = q
    Qa = np.array(Q)

    jump = np.abs(np.diff(Qa, axis=0))
    if jump.size and jump.max() > max_step:
        k, j = np.unravel_index(int(np.argmax(jump)), jump.shape)
        raise ValidationError(
            "ik",
            f"joint {j} jumps by {jump[k, j]:.4g} between t = {ts[k]:.6g} s and "
            f"{ts[k + 1]:.6g} s (more than max_step = {max_step:g}): the IK switched branch "
            "(elbow up/down, or an angle wrapped by 2 pi) or the path passes a singularity; "
            "make ik follow q_guess, or reduce dt if the motion is genuinely that fast",
        )

    if jacobian is not None:
        Qd = np.empty_like(Qa)
        for k in range(ts.size):
            J = np.asarray(jacobian(Qa[k]), dtype=float)
            if J.shape != (cart.n, Qa.shape[1]):
                raise ValidationError(
                    "jacobian", f"must return shape {(cart.n, Qa.shape[1])}, got {J.shape}"
                )
            Qd[k] = np.linalg.pinv(J) @ Pd[k]
        return Sampled(ts, Qa, qd=Qd)

    zero = np.zeros(Qa.shape[1])
    ends = [(1, zero) if np.all(np.abs(Pd[i]) <= 1e-9) else "not-a-knot" for i in (0, -1)]
    bc: Any = "clamped" if all(e != "not-a-knot" for e in ends) else tuple(ends)
    return Sampled(ts, Qa, bc_type=bc)
