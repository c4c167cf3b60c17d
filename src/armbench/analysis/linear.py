"""Linear analysis of a single joint: second-order responses, the independent-joint model of a
geared joint driven by a DC motor, partitioned PD/PID gains, Routh-Hurwitz stability and
step-response figures, built on python-control.

Source: the textbook chapter "Robotics Unit 3: Control of manipulators" (Craig-style chapter
"Control of
manipulators"; equation numbers below are the chapter's). What is used:

- Standard second-order form ``s^2 + 2 zeta wn s + wn^2`` (8.8), step response (8.10)-(8.15).
- Independent-joint model (8.27)-(8.28): ``tau_m = J_eff thm'' + B_eff thm'`` on the motor
  side, ``J_eff = Jm + Jl/N^2``, ``B_eff = Bm + Bl/N^2``.
- DC motor (8.29)-(8.32): ``tau_m = Kt i``, ``e_b = Kb thm'``, ``e_a = e_b + i R``. The text
  leaves out the armature inductance; the third-order model adds ``L di/dt`` as in
  :mod:`armbench.model.actuators`.
- Partitioned PD (section 8.7): model-based portion ``tau = alpha tau' + beta th'`` with
  ``alpha = J_eff``, ``beta = B_eff`` (8.34/8.53); servo portion
  ``tau' = thd'' + Kv e' + Kp e`` (8.38), error dynamics ``e'' + Kv e' + Kp e = 0`` (8.40),
  so ``Kp = wn^2``, ``Kv = 2 zeta wn`` and ``Kv = 2 sqrt(Kp)`` when critically damped (8.43).
  (Eqs. 8.33-8.43 were lost in the extraction; 8.43 survives through Example 8.2 and (8.69).)
- Structural resonance (8.44)-(8.46), (8.52): ``w_res = w0 sqrt(J0/J_max)``,
  ``wn <= w_res/2``, ``Kp <= (w0/2)^2 J0/J_max``.
- Constant disturbance (8.47)-(8.51): ``e_ss = K / Kp``. The text writes the disturbance
  straight into the unit-mass error equation; a load torque entering at the joint is divided
  by ``alpha`` first, so :func:`pd_steady_state_error` returns ``tau_dist / (alpha Kp)``.
- PID (8.53)-(8.59): third-order error dynamics ``s^3 + Kv s^2 + Kp s + Ki`` whose stability
  "must be checked" (Routh: ``Ki < Kp Kv``, also the 2-DOF thesis (III.32)-(III.34)).

The chapter's worked examples 8.1, 8.3 and 8.4, built on these helpers, are the study
``textbook`` (:mod:`armbench.studies.textbook`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from os import PathLike
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from armbench.model.actuators import Actuator
from armbench.util.errors import ValidationError

if TYPE_CHECKING:  # pragma: no cover
    import control
else:

    class _LazyControl:
        """python-control, imported on first use: it takes about a second to import,
        which every controller that only needs the Routh check would otherwise pay."""

        def __getattr__(self, name: str) -> Any:
            import control as _control

            return getattr(_control, name)

    control = _LazyControl()

__all__ = [
    "second_order",
    "natural_frequency_damping",
    "poles",
    "mass_spring_damper",
    "effective_inertia_damping",
    "joint_model",
    "pd_gains",
    "pd_steady_state_error",
    "resonance_kp_bound",
    "closed_loop_pd",
    "closed_loop_pid",
    "routh_array",
    "routh_stable",
    "check_pid_routh",
    "require_pid_routh",
    "step_metrics",
    "step_figure",
]


# --------------------------------------------------------------------------- validation


def check_real(field: str, value: Any) -> float:
    """``value`` as a finite float, else ValidationError naming ``field``."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValidationError(field, f"must be a real number, got {value!r}") from None
    if not math.isfinite(v):
        raise ValidationError(field, f"must be finite, got {v!r}")
    return v


def check_positive(field: str, value: Any, allow_zero: bool = False) -> float:
    """``value`` as a positive (or, with ``allow_zero``, non-negative) finite float."""
    v = check_real(field, value)
    if v < 0 or (v == 0 and not allow_zero):
        raise ValidationError(field, f"must be {'>= 0' if allow_zero else '> 0'}, got {v!r}")
    return v


def _siso(sys: Any, field: str = "sys") -> control.TransferFunction:
    if not isinstance(sys, control.LTI):
        raise ValidationError(field, f"must be a python-control LTI system, got {type(sys)!r}")
    if sys.ninputs != 1 or sys.noutputs != 1:
        raise ValidationError(
            field, f"must be SISO, got {sys.ninputs} inputs and {sys.noutputs} outputs"
        )
    if sys.dt not in (0, None):
        raise ValidationError(field, f"must be continuous-time, got dt = {sys.dt!r}")
    return sys if isinstance(sys, control.TransferFunction) else control.ss2tf(sys)


def _tf(num: Sequence[float] | np.ndarray, den: Sequence[float] | np.ndarray):
    den = np.trim_zeros(np.asarray(den, dtype=float), "f")
    return control.tf(np.asarray(num, dtype=float), den)


# --------------------------------------------------------------------------- second order


def second_order(wn: float, zeta: float) -> control.TransferFunction:
    """Standard second-order system ``wn^2 / (s^2 + 2 zeta wn s + wn^2)`` (8.8), (8.10).

    Unit DC gain; ``wn > 0`` [rad/s], ``zeta >= 0``.
    """
    wn = check_positive("wn", wn)
    zeta = check_positive("zeta", zeta, allow_zero=True)
    return _tf([wn * wn], [1.0, 2.0 * zeta * wn, wn * wn])


def poles(sys: Any) -> np.ndarray:
    """Poles of a SISO continuous-time system, sorted by real part then imaginary part."""
    p = np.asarray(_siso(sys).poles(), dtype=complex)
    return p[np.lexsort((p.imag, p.real))]


def natural_frequency_damping(sys: Any) -> tuple[float, float]:
    """``(wn, zeta)`` of a second-order system from its two poles.

    A complex pair is read with :func:`control.damp`. For two real poles ``p1, p2`` (where
    ``damp`` reports each pole separately) ``wn = sqrt(p1 p2)`` and
    ``zeta = -(p1 + p2) / (2 wn)``, the values of ``s^2 + 2 zeta wn s + wn^2``. Poles at
    the origin or on both sides of it have no ``(wn, zeta)`` and raise.
    """
    sys = _siso(sys)
    p = poles(sys)
    if p.size != 2:
        raise ValidationError("sys", f"must be second order (2 poles), got {p.size} poles")
    if abs(p[0].imag) > 0.0:
        wn, zeta, _ = control.damp(sys, doprint=False)
        return float(wn[0]), float(zeta[0])
    prod = float((p[0] * p[1]).real)
    if prod <= 0.0:
        raise ValidationError(
            "sys", f"poles {p[0].real:g}, {p[1].real:g}: wn and zeta need p1 * p2 > 0"
        )
    wn = math.sqrt(prod)
    return wn, float(-(p[0] + p[1]).real / (2.0 * wn))


def mass_spring_damper(J: float, k: float, B: float) -> control.TransferFunction:
    """Torque-to-angle transfer function ``1 / (J s^2 + B s + k)`` of Example 8.1, (8.115).

    J: inertia [kg m^2] (> 0); k: torsional stiffness [N m/rad]; B: viscous friction
    [N m s/rad] (both >= 0). ``wn = sqrt(k/J)`` (8.118), ``zeta = B / (2 sqrt(J k))`` (8.120).
    """
    J = check_positive("J", J)
    k = check_positive("k", k, allow_zero=True)
    B = check_positive("B", B, allow_zero=True)
    return _tf([1.0], [J, B, k])


# --------------------------------------------------------------------------- joint model


def effective_inertia_damping(
    actuator: Actuator, link_inertia: float, link_damping: float = 0.0
) -> tuple[float, float]:
    """Motor-side ``(J_eff, B_eff)`` of the independent-joint model (8.28).

    ``J_eff = Jm + Jl / N^2``, ``B_eff = Bm + Bl / N^2`` with ``N = actuator.ratio`` (motor rad
    per joint rad), ``Jl = link_inertia`` [kg m^2] and ``Bl = link_damping`` [N m s/rad] seen
    at the joint.
    """
    Jl = check_positive("link_inertia", link_inertia, allow_zero=True)
    Bl = check_positive("link_damping", link_damping, allow_zero=True)
    N = actuator.ratio
    J_eff = actuator.motor.Jm + Jl / N**2
    if J_eff <= 0.0:
        raise ValidationError("link_inertia", "link_inertia + N^2 Jm must be > 0, got 0")
    return J_eff, actuator.motor.Bm + Bl / N**2


def joint_model(
    actuator: Actuator,
    link_inertia: float,
    link_damping: float = 0.0,
    *,
    inductance: bool = False,
    input: Literal["voltage", "torque"] = "voltage",
) -> control.TransferFunction:
    """Transfer function to the *joint* angle q [rad] of one geared joint, linear SISO model.

    Equations (8.27)-(8.28) on the motor side, ``tau_m = J_eff thm'' + B_eff thm'``, with
    ``thm = N q``, multiplied by ``N^2`` give the joint-side form used here::

        J q'' + B q' = N tau_m,   J = Jl + N^2 Jm,   B = Bl + N^2 Bm

    ``input="torque"``: from motor torque tau_m [N m] (a current- or torque-controlled drive),
    ``q/tau_m = N / (J s^2 + B s)``. ``inductance`` does not apply and must be False.

    ``input="voltage"``: from armature voltage V [V] through the DC motor (8.29)-(8.32),
    ``tau_m = Kt i``, back-EMF ``Ke thm'``, plus ``L di/dt`` when ``inductance=True``::

        q/V = N Kt / ( s [ (L s + R)(J s + B) + N^2 Kt Ke ] )             (third order)
        q/V = (N Kt/R) / ( s [ J s + B + N^2 Kt Ke/R ] )    (L -> 0, quasi-static, 2nd order)

    The quasi-static gains are ``actuator.torque_per_volt`` and ``actuator.emf_damping``. A
    motor with ``L = 0`` gives the quasi-static model either way.
    """
    if input not in ("voltage", "torque"):
        raise ValidationError("input", f"must be 'voltage' or 'torque', got {input!r}")
    J_eff, B_eff = effective_inertia_damping(actuator, link_inertia, link_damping)
    N = actuator.ratio
    J, B = N**2 * J_eff, N**2 * B_eff
    m = actuator.motor
    if input == "torque":
        if inductance:
            raise ValidationError(
                "inductance", "only applies to input='voltage' (a torque input has no circuit)"
            )
        return _tf([N], [J, B, 0.0])
    if inductance and m.L > 0.0:
        den = np.polymul([m.L, m.R], [J, B]) + np.array([0.0, 0.0, N**2 * m.Kt * m.Ke])
        return _tf([N * m.Kt], np.append(den, 0.0))
    return _tf([actuator.torque_per_volt], [J, B + actuator.emf_damping, 0.0])


# --------------------------------------------------------------------------- partitioned PD


def pd_gains(wn: float, zeta: float, J_eff: float, B_eff: float = 0.0) -> dict[str, float]:
    """Partitioned PD gains for a closed-loop ``wn`` [rad/s] and ``zeta`` (section 8.7).

    Model-based portion ``tau = alpha tau' + beta q'`` with ``alpha = J_eff``, ``beta = B_eff``
    (8.34); servo portion ``tau' = qd'' + kv e' + kp e`` (8.38) with ``kp = wn^2``,
    ``kv = 2 zeta wn`` (8.40)-(8.43). ``Kp = alpha kp`` and ``Kv = alpha kv`` are the same law
    as torque-level gains: ``tau = alpha qd'' + Kp e + Kv e' + beta q'``.
    """
    wn = check_positive("wn", wn)
    zeta = check_positive("zeta", zeta, allow_zero=True)
    alpha = check_positive("J_eff", J_eff)
    beta = check_positive("B_eff", B_eff, allow_zero=True)
    kp, kv = wn * wn, 2.0 * zeta * wn
    return {
        "alpha": alpha,
        "beta": beta,
        "kp": kp,
        "kv": kv,
        "Kp": alpha * kp,
        "Kv": alpha * kv,
        "wn": wn,
        "zeta": zeta,
    }


def pd_steady_state_error(disturbance: float, kp: float, alpha: float = 1.0) -> float:
    """Steady-state error of a partitioned PD loop under a constant load torque (8.47)-(8.51).

    The load enters at the joint, ``alpha q'' = alpha tau' - tau_dist``, so
    ``e'' + kv e' + kp e = tau_dist/alpha`` and ``e_ss = tau_dist / (alpha kp)`` (a load that
    opposes the motion leaves ``e = qd - q > 0``). With ``alpha = 1`` this is the text's
    ``e_ss = K / Kp`` (8.51), which writes the disturbance directly in the unit-mass error
    equation.
    """
    d = check_real("disturbance", disturbance)
    return d / (check_positive("alpha", alpha) * check_positive("kp", kp))


def resonance_kp_bound(
    w_res0: float,
    J0: float | None = None,
    J_max: float | None = None,
    *,
    kp: float | None = None,
    zeta: float | None = None,
) -> dict[str, Any]:
    """Servo-gain limit from the lowest unmodelled structural resonance, (8.44)-(8.46), (8.52).

    ``w_res0`` [rad/s] is the structural resonance measured with effective inertia ``J0``;
    the lowest one, at the largest inertia ``J_max``, is ``w_res = w_res0 sqrt(J0/J_max)``
    (8.44). The closed-loop natural frequency must stay below half of it, ``wn <= w_res/2``
    (8.45), so ``kp <= kp_max = (w_res0/2)^2 J0/J_max`` (8.46), the gain that minimises the
    disturbance error (8.52). Without ``J0``/``J_max``, ``w_res0`` is taken as ``w_res``.

    Returns ``w_res``, ``wn_max``, ``kp_max`` and, with ``zeta``, ``kv_at_kp_max``
    (``2 zeta wn_max``); with ``kp``, also ``kp``, ``wn`` (``sqrt(kp)``), ``ok``
    (``kp <= kp_max``) and ``margin`` (``kp_max / kp``). ``kp`` is the unit-mass servo gain.
    """
    w0 = check_positive("w_res0", w_res0)
    if (J0 is None) != (J_max is None):
        raise ValidationError("J_max", "give both J0 and J_max, or neither")
    ratio = 1.0 if J0 is None else check_positive("J0", J0) / check_positive("J_max", J_max)
    w_res = w0 * math.sqrt(ratio)
    wn_max = 0.5 * w_res
    report: dict[str, Any] = {"w_res": w_res, "wn_max": wn_max, "kp_max": wn_max**2}
    if zeta is not None:
        report["kv_at_kp_max"] = 2.0 * check_positive("zeta", zeta, allow_zero=True) * wn_max
    if kp is not None:
        kp = check_positive("kp", kp)
        report.update(
            kp=kp, wn=math.sqrt(kp), ok=bool(kp <= wn_max**2 * (1 + 1e-12)), margin=wn_max**2 / kp
        )
    return report


# --------------------------------------------------------------------------- closed loops


def _check_loop_args(derivative: str, output: str) -> None:
    if derivative not in ("error", "measurement"):
        raise ValidationError("derivative", f"must be 'error' or 'measurement', got {derivative!r}")
    if output not in ("reference", "disturbance"):
        raise ValidationError("output", f"must be 'reference' or 'disturbance', got {output!r}")


def closed_loop_pd(
    J: float,
    B: float,
    kp: float,
    kv: float,
    *,
    derivative: Literal["error", "measurement"] = "error",
    output: Literal["reference", "disturbance"] = "reference",
) -> control.TransferFunction:
    """PD loop around the plant ``J q'' + B q' = tau - tau_dist`` (torque-level gains).

    ``output="reference"``: ``q/qd``; with ``tau = kp e + kv e'`` it is
    ``(kv s + kp)/(J s^2 + (B + kv) s + kp)``, with the derivative on the measurement
    (``tau = kp e - kv q'``, no zero) ``kp/(...)``. ``output="disturbance"``: from load torque
    to error ``e = qd - q``, ``1/(J s^2 + (B + kv) s + kp)``, DC gain ``1/kp`` (8.51).
    For the partitioned law (8.34)-(8.40) use ``J = 1, B = 0`` and the servo gains.
    """
    _check_loop_args(derivative, output)
    J = check_positive("J", J)
    B = check_positive("B", B, allow_zero=True)
    kp = check_positive("kp", kp)
    kv = check_real("kv", kv)
    den = [J, B + kv, kp]
    if output == "disturbance":
        return _tf([1.0], den)
    return _tf([kv, kp] if derivative == "error" else [kp], den)


def closed_loop_pid(
    J: float,
    B: float,
    kp: float,
    kv: float,
    ki: float,
    *,
    derivative: Literal["error", "measurement"] = "error",
    output: Literal["reference", "disturbance"] = "reference",
) -> control.TransferFunction:
    """PID loop around ``J q'' + B q' = tau - tau_dist``, third order (8.53)-(8.59).

    Characteristic polynomial ``J s^3 + (B + kv) s^2 + kp s + ki``. ``q/qd`` has numerator
    ``kv s^2 + kp s + ki`` (derivative on the error) or ``kp s + ki`` (on the measurement);
    load torque to error is ``s/(...)``, DC gain 0: the integral removes the constant
    disturbance error (8.59).
    """
    _check_loop_args(derivative, output)
    J = check_positive("J", J)
    B = check_positive("B", B, allow_zero=True)
    kp = check_real("kp", kp)
    kv = check_real("kv", kv)
    ki = check_real("ki", ki)
    den = [J, B + kv, kp, ki]
    if output == "disturbance":
        return _tf([1.0, 0.0], den)
    return _tf([kv, kp, ki] if derivative == "error" else [kp, ki], den)


# --------------------------------------------------------------------------- Routh-Hurwitz


def _routh(coeffs: Any) -> tuple[np.ndarray, bool]:
    a = np.asarray(coeffs, dtype=float)
    if a.ndim != 1 or a.size < 2:
        raise ValidationError("coeffs", f"must be a 1-D sequence of >= 2 numbers, got {coeffs!r}")
    if not np.all(np.isfinite(a)):
        raise ValidationError("coeffs", f"must be finite, got {a.tolist()}")
    if a[0] == 0.0:
        raise ValidationError("coeffs", "the leading (highest-power) coefficient must be nonzero")
    a = a / a[0]
    n = a.size - 1
    ncol = n // 2 + 1
    tab = np.zeros((n + 1, ncol))
    tab[0, : a[0::2].size] = a[0::2]
    tab[1, : a[1::2].size] = a[1::2]
    tol = 1e-12 * float(np.max(np.abs(a)))
    degenerate = False
    for i in range(2, n + 1):
        prev, prev2 = tab[i - 1], tab[i - 2]
        if np.all(np.abs(prev) <= tol):
            # Row of zeros: roots symmetric about the origin; continue with the derivative
            # of the auxiliary polynomial built from the row above.
            order = n - (i - 2)
            powers = order - 2 * np.arange(ncol)
            prev[:] = prev2 * np.clip(powers, 0, None)
            degenerate = True
        if abs(prev[0]) <= tol:
            prev[0] = tol if tol > 0 else 1e-12  # epsilon method: keeps the sign count going
            degenerate = True
        tab[i, :-1] = (prev[0] * prev2[1:] - prev2[0] * prev[1:]) / prev[0]
    return tab, degenerate


def routh_array(coeffs: Sequence[float] | np.ndarray) -> np.ndarray:
    """Routh array of ``a0 s^n + a1 s^(n-1) + ... + an`` (rows s^n .. s^0), normalised so that
    ``a0 = 1``. A zero first-column entry is replaced by a small epsilon, a row of zeros by
    the derivative of the auxiliary polynomial (textbook rules)."""
    return _routh(coeffs)[0]


def routh_stable(coeffs: Sequence[float] | np.ndarray) -> tuple[bool, np.ndarray]:
    """Routh-Hurwitz test: ``(stable, first_column)`` for polynomial coefficients, highest
    power first. ``stable`` is True iff every root has a negative real part, i.e. the first
    column has no sign change and no zero (a zero entry or a zero row means roots on or to
    the right of the imaginary axis; the column is then continued by the epsilon / auxiliary
    polynomial rules for information)."""
    tab, degenerate = _routh(coeffs)
    first = tab[:, 0].copy()
    return bool(not degenerate and np.all(first > 0.0)), first


def _pid_arrays(kp: Any, kv: Any, ki: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    out = []
    for name, v in (("Kp", kp), ("Kv", kv), ("Ki", ki)):
        try:
            arr = np.asarray(v, dtype=float)
        except (TypeError, ValueError):
            raise ValidationError(
                name, f"must be a number or array of numbers, got {v!r}"
            ) from None
        if not np.all(np.isfinite(arr)):
            raise ValidationError(name, f"must be finite, got {arr.tolist()}")
        out.append(arr)
    try:
        return tuple(np.broadcast_arrays(*out))  # type: ignore[return-value]
    except ValueError:
        raise ValidationError(
            "Ki", f"Kp, Kv, Ki shapes {[o.shape for o in out]} do not broadcast"
        ) from None


def check_pid_routh(kp: Any, kv: Any, ki: Any) -> bool | np.ndarray:
    """Routh-Hurwitz test of the unit-inertia PID error dynamics ``s^3 + Kv s^2 + Kp s + Ki``
    (computed-torque PID; textbook (8.55), thesis (III.32)-(III.34)), per joint.

    Stable iff ``Kp, Kv, Ki > 0`` and ``Ki < Kp Kv`` (the s^1 entry of the Routh column is
    ``(Kp Kv - Ki)/Kv``). Scalars give a ``bool``, arrays (broadcast) a boolean array.
    """
    Kp, Kv, Ki = _pid_arrays(kp, kv, ki)
    ok = (Kp > 0) & (Kv > 0) & (Ki > 0) & (Ki < Kp * Kv)
    return bool(ok) if ok.ndim == 0 else ok


def require_pid_routh(kp: Any, kv: Any, ki: Any, *, allow_zero_ki: bool = True) -> None:
    """Raise :class:`ValidationError` unless every joint's PID error dynamics
    ``s^3 + Kv s^2 + Kp s + Ki`` are stable (see :func:`check_pid_routh`).

    ``Ki = 0`` (the loop degenerates to PD, whose error still converges) is accepted unless
    ``allow_zero_ki=False``. The error names the field (``Kp``, ``Kv`` or ``Ki``) and the joint.
    """
    Kp, Kv, Ki = _pid_arrays(kp, kv, ki)
    Kp, Kv, Ki = np.atleast_1d(Kp), np.atleast_1d(Kv), np.atleast_1d(Ki)
    for name, arr in (("Kp", Kp), ("Kv", Kv)):
        bad = np.flatnonzero(arr.ravel() <= 0)
        if bad.size:
            j = int(bad[0])
            raise ValidationError(name, f"joint {j}: must be > 0, got {arr.ravel()[j]:g}")
    ki_bad = Ki.ravel() < 0 if allow_zero_ki else Ki.ravel() <= 0
    if np.any(ki_bad):
        j = int(np.flatnonzero(ki_bad)[0])
        lim = ">= 0" if allow_zero_ki else "> 0"
        raise ValidationError("Ki", f"joint {j}: must be {lim}, got {Ki.ravel()[j]:g}")
    bound = (Kp * Kv).ravel()
    bad = np.flatnonzero(Ki.ravel() >= bound)
    if bad.size:
        j = int(bad[0])
        raise ValidationError(
            "Ki",
            f"joint {j}: Ki = {Ki.ravel()[j]:g} must satisfy Ki < Kp*Kv = {bound[j]:g} "
            "(Routh-Hurwitz for s^3 + Kv s^2 + Kp s + Ki); lower Ki or raise Kp or Kv",
        )


# --------------------------------------------------------------------------- step response


def _time_grid(sys: control.TransferFunction, T: Any, n: int = 20001) -> np.ndarray:
    if T is None:
        t_end = float(control.step_response(sys).time[-1])
        return np.linspace(0.0, t_end, n)
    t = np.asarray(T, dtype=float)
    if t.ndim != 1 or t.size < 2 or not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
        raise ValidationError("T", "must be a finite, strictly increasing 1-D array (>= 2 points)")
    if t[0] != 0.0:
        raise ValidationError("T", f"must start at 0, got {t[0]!r}")
    return t


def step_metrics(
    sys: Any,
    T: Sequence[float] | np.ndarray | None = None,
    *,
    settling_threshold: float = 0.02,
    rise_limits: tuple[float, float] = (0.1, 0.9),
) -> dict[str, float]:
    """Unit-step characteristics of a stable SISO system via :func:`control.step_info`.

    Returns ``rise_time`` (``rise_limits`` of the final value, 10-90 % by default),
    ``settling_time`` (within ``settling_threshold``, 2 %), ``overshoot`` (fraction of the
    final value; ``overshoot_percent`` too), ``undershoot`` (fraction), ``peak``,
    ``peak_time``, ``steady_state`` (the DC gain), ``settling_min``, ``settling_max``.
    Without ``T`` the horizon is python-control's and the grid 20001 points, so that the
    sampled peak is accurate to ~1e-6 of the final value.
    """
    sys = _siso(sys)
    p = poles(sys)
    if p.size and np.max(p.real) >= 0.0:
        raise ValidationError(
            "sys", f"must be asymptotically stable for step metrics; poles {np.round(p, 6)}"
        )
    thr = check_positive("settling_threshold", settling_threshold)
    lo, hi = (check_real("rise_limits", v) for v in rise_limits)
    if not 0.0 <= lo < hi <= 1.0:
        raise ValidationError("rise_limits", f"must satisfy 0 <= lo < hi <= 1, got {rise_limits}")
    t = _time_grid(sys, T)
    info = control.step_info(sys, t, SettlingTimeThreshold=thr, RiseTimeLimits=(lo, hi))
    return {
        "rise_time": float(info["RiseTime"]),
        "settling_time": float(info["SettlingTime"]),
        "overshoot": float(info["Overshoot"]) / 100.0,
        "overshoot_percent": float(info["Overshoot"]),
        "undershoot": float(info["Undershoot"]) / 100.0,
        "peak": float(info["Peak"]),
        "peak_time": float(info["PeakTime"]),
        "steady_state": float(info["SteadyStateValue"]),
        "settling_min": float(info["SettlingMin"]),
        "settling_max": float(info["SettlingMax"]),
    }


def step_figure(
    sys: Any,
    path: str | PathLike[str] | None = None,
    *,
    T: Sequence[float] | np.ndarray | None = None,
    labels: Sequence[str] | None = None,
    title: str | None = None,
    ylabel: str = "output",
    amplitude: float = 1.0,
) -> Figure:
    """Matplotlib figure (Agg canvas, no pyplot state) of the step response of one system or
    a sequence of systems, scaled by ``amplitude``; saved to ``path`` if given."""
    systems = list(sys) if isinstance(sys, (list, tuple)) else [sys]
    systems = [_siso(s, f"sys[{i}]") for i, s in enumerate(systems)]
    if labels is not None and len(labels) != len(systems):
        raise ValidationError("labels", f"need {len(systems)} labels, got {len(labels)}")
    amp = check_real("amplitude", amplitude)
    fig = Figure(figsize=(6.4, 4.0), layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    for i, s in enumerate(systems):
        resp = control.step_response(s) if T is None else control.step_response(s, _time_grid(s, T))
        y = amp * np.asarray(resp.outputs, dtype=float).ravel()
        ax.plot(resp.time, y, label=None if labels is None else labels[i])
    ax.set_xlabel("time [s]")
    ax.set_ylabel(ylabel)
    ax.grid(True, alpha=0.3)
    if title:
        ax.set_title(title)
    if labels is not None:
        ax.legend()
    if path is not None:
        fig.savefig(path)
    return fig
