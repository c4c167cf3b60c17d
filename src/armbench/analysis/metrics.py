"""Performance metrics for comparing controllers: tracking indexes, error integrals, effort,
energy, step-response characteristics and disturbance compensation time.

Pure numpy, array based. Conventions shared by every function:

- ``t`` is a time vector of shape ``(N,)`` [s], finite and strictly increasing, ``N >= 2``.
- A signal has shape ``(N,)`` (one joint) or ``(N, n)`` (column ``j`` is joint ``j``).
- A per-joint metric returns a ``float`` for a 1-D signal and an ``np.ndarray`` of shape
  ``(n,)`` for a 2-D signal.
- Integrals use the trapezoidal rule on the samples, so they are exact
  for piecewise-linear integrands and have the usual ``O(h^2)`` error otherwise.
- Bad input (wrong shape, mismatched lengths, NaN/inf, values out of range) raises
  :class:`armbench.util.errors.ValidationError` naming the argument.

The tracking indexes RMS, RSD and IA are Eqs. (12)-(14) of the SCORBOT-ER V plus paper
(the paper "Trajectory Tracking and Disturbance Rejection Performance Analysis of Classical and
Advanced Controllers for a SCORBOT Robot", section 4.3), with o = observed = the reference
(desired trajectory) and p = predicted = the simulated trajectory.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from armbench.util.errors import ValidationError

__all__ = [
    "rms",
    "rsd",
    "ia",
    "max_abs",
    "iae",
    "ise",
    "itae",
    "control_effort",
    "electrical_energy",
    "saturated_fraction",
    "step_info",
    "compensation_time",
    "disturbance_response",
    "DisturbanceEffect",
    "disturbance_effect",
    "Oscillation",
    "oscillation",
    "path_band",
    "total_variation_rate",
    "at_limit_fraction",
    "tracking_table",
]


# --------------------------------------------------------------------------- validation


def _signal(name: str, x: Any) -> np.ndarray:
    """A finite float signal of shape (N,) or (N, n) with N >= 1 and n >= 1."""
    try:
        a = np.asarray(x, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValidationError(name, f"must be a numeric array, got {type(x).__name__}") from exc
    if a.ndim not in (1, 2):
        raise ValidationError(name, f"must have shape (N,) or (N, n), got shape {a.shape}")
    if a.shape[0] == 0 or (a.ndim == 2 and a.shape[1] == 0):
        raise ValidationError(name, f"must not be empty, got shape {a.shape}")
    _finite(name, a)
    return a


def _finite(name: str, a: np.ndarray) -> None:
    bad = ~np.isfinite(a)
    if bad.any():
        idx = tuple(int(i) for i in np.argwhere(bad)[0])
        idx_s = str(idx[0]) if len(idx) == 1 else str(idx)
        raise ValidationError(name, f"must be finite, found {float(a[bad][0])!r} at index {idx_s}")


def _time(t: Any, n_samples: int | None = None, signal: str = "signal") -> np.ndarray:
    """A finite, strictly increasing time vector of shape (N,), N >= 2."""
    try:
        a = np.asarray(t, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValidationError("t", f"must be a numeric array, got {type(t).__name__}") from exc
    if a.ndim != 1:
        raise ValidationError("t", f"must have shape (N,), got shape {a.shape}")
    if a.size < 2:
        raise ValidationError("t", f"needs at least 2 samples, got {a.size}")
    _finite("t", a)
    if not np.all(np.diff(a) > 0):
        k = int(np.argmax(np.diff(a) <= 0))
        raise ValidationError(
            "t", f"must be strictly increasing, t[{k + 1}] = {a[k + 1]!r} <= t[{k}] = {a[k]!r}"
        )
    if n_samples is not None and n_samples != a.size:
        raise ValidationError(
            signal, f"must have len(t) = {a.size} samples along axis 0, got {n_samples}"
        )
    return a


def _same_shape(name_a: str, a: np.ndarray, name_b: str, b: np.ndarray) -> None:
    if a.shape != b.shape:
        raise ValidationError(name_b, f"must have the shape of {name_a} {a.shape}, got {b.shape}")


def _out(x: np.ndarray, ndim: int) -> float | np.ndarray:
    """Float for a 1-D signal, array of shape (n,) for a 2-D one."""
    x = np.asarray(x, dtype=float)
    return float(x) if ndim == 1 else x


def _onset(t: np.ndarray, t_onset: Any) -> float:
    """``t_onset`` as a float strictly inside (t[0], t[-1]), else ValidationError."""
    try:
        t_on = float(t_onset)
    except (TypeError, ValueError) as exc:
        raise ValidationError("t_onset", f"must be a real number, got {t_onset!r}") from exc
    if not (math.isfinite(t_on) and t[0] < t_on < t[-1]):
        raise ValidationError(
            "t_onset",
            f"must lie strictly inside (t[0], t[-1]) = ({t[0]:g}, {t[-1]:g}), got {t_onset!r}",
        )
    return t_on


def _nonneg(name: str, value: Any, upper: float | None = None) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError) as exc:
        raise ValidationError(name, f"must be a real number, got {value!r}") from exc
    if not math.isfinite(v) or v < 0 or (upper is not None and v >= upper):
        allowed = ">= 0" if upper is None else f"in [0, {upper:g})"
        raise ValidationError(name, f"must be {allowed}, got {value!r}")
    return v


# --------------------------------------------------------------------------- tracking indexes


def rms(o: Any, p: Any) -> float | np.ndarray:
    """Root-mean-square deviation, Eq. (12) of the SCORBOT paper (section 4.3)::

        RMS = sqrt( (1/n) * sum_i (o_i - p_i)^2 )

    o: observed = reference (desired trajectory), p: predicted = simulated trajectory, same
    shape (N,) or (N, n); the sum runs over the N samples, per joint. Units of o.
    """
    o = _signal("o", o)
    p = _signal("p", p)
    _same_shape("o", o, "p", p)
    return _out(np.sqrt(np.mean((o - p) ** 2, axis=0)), o.ndim)


def rsd(o: Any, p: Any) -> float | np.ndarray:
    """Relative standard deviation, Eq. (13) of the SCORBOT paper (section 4.3)::

        RSD = sqrt( sum_i (o_i - p_i)^2 / sum_i o_i^2 )

    Dimensionless; per joint, summed over the N samples. Note the normaliser is the raw
    energy of the reference (not its variance), so RSD depends on where the joint's zero is.

    An all-zero reference (``sum o^2 = 0``) has no scale: RSD is then defined as 0.0 if
    ``p == o`` exactly and ``math.inf`` otherwise.
    """
    o = _signal("o", o)
    p = _signal("p", p)
    _same_shape("o", o, "p", p)
    num = np.sum((o - p) ** 2, axis=0)
    den = np.sum(o**2, axis=0)
    with np.errstate(divide="ignore", invalid="ignore"):
        r = np.sqrt(num / den)
    r = np.where(den > 0, r, np.where(num == 0, 0.0, np.inf))
    return _out(r, o.ndim)


def ia(o: Any, p: Any) -> float | np.ndarray:
    """Willmott's index of agreement d, Eq. (14) of the SCORBOT paper (section 4.3)::

        IA = 1 - sum_i (o_i - p_i)^2 / sum_i (|p_i - o_m| + |o_i - o_m|)^2

    with o_m the mean of the observations o (the reference), per joint. The paper prints a
    *minus* sign between the absolute values in the denominator; that is a typo: with it the
    index is not bounded (e.g. o = [1, 2, 3], p = [1, 2, 4] gives 0). This function
    implements Willmott's original (Willmott 1981) with the *plus*, which is bounded in
    [0, 1] because |o_i - p_i| <= |p_i - o_m| + |o_i - o_m|.

    IA = 1 for a perfect match and decreases as p departs from o. It is not symmetric in
    (o, p), since o_m is the mean of o only; it is invariant to a common affine change
    (a*o + b, a*p + b) with a != 0.

    A constant reference has o_i - o_m = 0, so the denominator equals the numerator: IA is 0
    whenever p != o, and 0/0 when p == o, defined as 1.0. (For a constant reference the
    mean is taken as the constant itself so that rounding does not make it inexact.)
    """
    o = _signal("o", o)
    p = _signal("p", p)
    _same_shape("o", o, "p", p)
    const = np.all(o == o[0], axis=0)
    o_m = np.where(const, o[0], np.mean(o, axis=0))
    num = np.sum((o - p) ** 2, axis=0)
    den = np.sum((np.abs(p - o_m) + np.abs(o - o_m)) ** 2, axis=0)
    with np.errstate(divide="ignore", invalid="ignore"):
        d = 1.0 - num / den
    # den == 0 only if p == o == constant; max() only guards the last-bit rounding of num/den.
    d = np.where(den > 0, np.maximum(d, 0.0), 1.0)
    return _out(d, o.ndim)


def max_abs(e: Any) -> float | np.ndarray:
    """Peak absolute error, max_i |e_i|, per joint (units of e)."""
    e = _signal("e", e)
    return _out(np.max(np.abs(e), axis=0), e.ndim)


# --------------------------------------------------------------------------- error integrals


def _integrate(t: np.ndarray, y: np.ndarray) -> np.ndarray:
    # Written out rather than np.trapezoid, which numpy < 2 (allowed by pyproject) lacks.
    dt = np.diff(t) if y.ndim == 1 else np.diff(t)[:, None]
    return np.sum(0.5 * (y[1:] + y[:-1]) * dt, axis=0)


def iae(t: Any, e: Any) -> float | np.ndarray:
    """Integral of the absolute error, IAE = int |e(t)| dt, trapezoidal on the samples of
    |e| (units of e times s). Per joint."""
    e = _signal("e", e)
    t = _time(t, e.shape[0], "e")
    return _out(_integrate(t, np.abs(e)), e.ndim)


def ise(t: Any, e: Any) -> float | np.ndarray:
    """Integral of the squared error, ISE = int e(t)^2 dt, trapezoidal (units of e^2 s).
    Per joint."""
    e = _signal("e", e)
    t = _time(t, e.shape[0], "e")
    return _out(_integrate(t, e**2), e.ndim)


def itae(t: Any, e: Any) -> float | np.ndarray:
    """Integral of the time-weighted absolute error, ITAE = int (t - t[0]) |e(t)| dt,
    trapezoidal (units of e times s^2). Time is measured from the first sample, so the
    value does not depend on where the record starts. Per joint."""
    e = _signal("e", e)
    t = _time(t, e.shape[0], "e")
    w = t - t[0]
    if e.ndim == 2:
        w = w[:, None]
    return _out(_integrate(t, w * np.abs(e)), e.ndim)


# --------------------------------------------------------------------------- effort and energy


def control_effort(t: Any, u: Any) -> float | np.ndarray:
    """Control effort, int u(t)^2 dt, trapezoidal, per joint (units of u^2 s, e.g. N^2 m^2 s
    for torques or V^2 s for voltages). For a voltage u applied to a resistance R this is
    R times the energy dissipated in it; it is the quadratic effort term of LQ/MPC costs."""
    u = _signal("u", u)
    t = _time(t, u.shape[0], "u")
    return _out(_integrate(t, u**2), u.ndim)


def electrical_energy(t: Any, V: Any, i: Any, *, regenerative: bool = True) -> float | np.ndarray:
    """Electrical energy drawn from the supply by each motor, E = int V(t) i(t) dt [J].

    V: terminal voltage [V], i: armature current [A], same shape (N,) or (N, n).

    regenerative=True (default): the net energy, int V i dt; intervals of negative power
    (the motor acting as a generator) return energy to the supply and reduce the total.
    regenerative=False: only positive power counts, int max(V i, 0) dt, for a drive that
    cannot return energy (it is burnt in a brake resistor or the amplifier). The clipping
    is applied to the sampled power before the trapezoidal rule, so a sign change between
    two samples is not located exactly.
    """
    V = _signal("V", V)
    i = _signal("i", i)
    _same_shape("V", V, "i", i)
    t = _time(t, V.shape[0], "V")
    power = V * i
    if not regenerative:
        power = np.maximum(power, 0.0)
    return _out(_integrate(t, power), V.ndim)


def saturated_fraction(flags: Any) -> float | np.ndarray:
    """Fraction of samples at which a boolean flag (e.g. "actuator saturated") is True, per
    joint, in [0, 1]. For uniformly sampled records this is the fraction of time."""
    a = np.asarray(flags)
    if a.dtype != np.bool_:
        raise ValidationError("flags", f"must be a boolean array, got dtype {a.dtype}")
    if a.ndim not in (1, 2):
        raise ValidationError("flags", f"must have shape (N,) or (N, n), got shape {a.shape}")
    if a.shape[0] == 0 or (a.ndim == 2 and a.shape[1] == 0):
        raise ValidationError("flags", f"must not be empty, got shape {a.shape}")
    return _out(np.mean(a, axis=0), a.ndim)


def total_variation_rate(t: Any, u: Any) -> float | np.ndarray:
    """Total variation of a command per second, sum |u[k+1] - u[k]| / (t[-1] - t[0]), per
    joint (V/s for voltages): a measure of chatter. A smooth command moving A volts up and
    down at f Hz scores about 2 A f; one that jumps by D volts every sample of period h
    scores D / h (Result.voltage of the tuned PID of the ideal-plant study jumped 21 V per
    1 ms sample on the elbow: 21,000 V/s)."""
    u = _signal("u", u)
    t = _time(t, u.shape[0], "u")
    if t.size < 2 or t[-1] <= t[0]:
        raise ValidationError("t", "needs at least two distinct sample times")
    return _out(np.abs(np.diff(u, axis=0)).sum(axis=0) / (t[-1] - t[0]), u.ndim)


def at_limit_fraction(u: Any, limit: Any, *, rtol: float = 1e-9) -> float | np.ndarray:
    """Share of samples at which a command sits *at* its limit, |u| >= limit (1 - rtol),
    per joint, in [0, 1]: counted at the clamp, so a controller that clamps its output to
    exactly the limit is counted (a flag for commands *beyond* the limit is not).
    ``limit``: a scalar or one positive value per joint."""
    u = _signal("u", u)
    lim = np.broadcast_to(np.asarray(limit, float), u.shape[1:] if u.ndim == 2 else ())
    if np.any(~np.isfinite(lim)) or np.any(lim <= 0):
        raise ValidationError("limit", f"must be positive and finite, got {limit!r}")
    rtol = _nonneg("rtol", rtol, upper=1.0)
    return _out(np.mean(np.abs(u) >= lim * (1.0 - rtol), axis=0), u.ndim)


# --------------------------------------------------------------------------- step response


def _first_crossing(t: np.ndarray, x: np.ndarray, level: float) -> float:
    """Time at which x first reaches level (x rising), linearly interpolated between samples;
    inf if it never does."""
    hit = np.nonzero(x >= level)[0]
    if hit.size == 0:
        return math.inf
    k = int(hit[0])
    if k == 0:
        return float(t[0])
    frac = (level - x[k - 1]) / (x[k] - x[k - 1])
    return float(t[k - 1] + frac * (t[k] - t[k - 1]))


def _step_info_1d(
    t: np.ndarray, y: np.ndarray, yf: float, y0: float, rise: tuple[float, float], settle: float
) -> dict[str, float]:
    amp = yf - y0
    x = (y - y0) / amp  # normalised: 0 at start, 1 at the final value, whatever the sign
    t_lo = _first_crossing(t, x, rise[0])
    t_hi = _first_crossing(t, x, rise[1])
    rise_time = t_hi - t_lo if math.isfinite(t_hi) else math.inf

    # Settling: last sample outside the band, then interpolate the entry into the band.
    dev = np.abs(x - 1.0)
    outside = np.nonzero(dev > settle)[0]
    if outside.size == 0:
        settling_time = 0.0
    elif outside[-1] == x.size - 1:
        settling_time = math.inf
    else:
        k = int(outside[-1])
        frac = (dev[k] - settle) / (dev[k] - dev[k + 1])
        settling_time = float(t[k] + frac * (t[k + 1] - t[k]) - t[0])

    kp = int(np.argmax(x))  # first sample of the largest excursion in the step's direction
    overshoot = max(0.0, 100.0 * (float(x[kp]) - 1.0))
    return {
        "overshoot": overshoot,
        "rise_time": float(rise_time),
        "settling_time": settling_time,
        "peak": float(y[kp]),
        "peak_time": float(t[kp] - t[0]),
        "steady_state": float(yf),
    }


def step_info(
    t: Any,
    y: Any,
    y_final: Any = None,
    y0: Any = None,
    rise: tuple[float, float] = (0.1, 0.9),
    settle: float = 0.02,
) -> dict[str, float] | dict[str, np.ndarray]:
    """Step-response characteristics of a sampled response y(t) to a step applied at t[0].

    y_final: the steady-state value (default y[-1]); y0: the initial value (default y[0]);
    scalars, or arrays of shape (n,) for a 2-D y. With A = y_final - y0 (must be != 0) and
    the normalised response x = (y - y0) / A, which goes from 0 to 1 for either sign of A:

    - ``overshoot``: 100 * max(0, max(x) - 1) [%], relative to the step amplitude |A|.
    - ``rise_time``: time from x first reaching rise[0] to x first reaching rise[1]
      (defaults 10 % -> 90 %), each crossing linearly interpolated between samples;
      inf if rise[1] is never reached.
    - ``settling_time``: time, from t[0], after which |x - 1| <= settle (default 2 % of |A|)
      for good; the entry into the band is interpolated between the last sample outside
      it and the next. 0.0 if never outside; inf if still outside at the last sample.
    - ``peak``: the value of y at its largest excursion in the step's direction (the first
      such sample); ``peak_time``: its time from t[0].
    - ``steady_state``: y_final.

    Samples are not interpolated for the peak. With y0 = 0 these are the definitions of
    python-control's ``control.step_info`` (RiseTime, SettlingTime, Overshoot, Peak,
    PeakTime, SteadyStateValue), which takes rise and settling times at samples; the two
    agree to within a sample period. For a 2-D y each value is an array of shape (n,).
    """
    y = _signal("y", y)
    t = _time(t, y.shape[0], "y")
    n = 1 if y.ndim == 1 else y.shape[1]
    try:
        lo, hi = (float(v) for v in rise)
    except (TypeError, ValueError) as exc:
        raise ValidationError("rise", f"must be a pair (low, high), got {rise!r}") from exc
    if not (0.0 <= lo < hi <= 1.0):
        raise ValidationError("rise", f"must satisfy 0 <= low < high <= 1, got {rise!r}")
    settle = _nonneg("settle", settle, upper=1.0)
    if settle == 0.0:
        raise ValidationError("settle", "must be in (0, 1), got 0")

    def per_joint(name: str, v: Any, default: np.ndarray) -> np.ndarray:
        if v is None:
            return default
        a = np.asarray(v, dtype=float)
        if a.ndim == 0:
            a = np.full(n, float(a))
        if a.shape != (n,):
            raise ValidationError(name, f"must be a scalar or have shape ({n},), got {a.shape}")
        _finite(name, a)
        return a

    Y = y.reshape(y.shape[0], n)
    yf = per_joint("y_final", y_final, Y[-1])
    ys = per_joint("y0", y0, Y[0])
    if np.any(yf == ys):
        j = int(np.argmax(yf == ys))
        raise ValidationError(
            "y_final", f"must differ from y0 (zero step amplitude at column {j}: {yf[j]!r})"
        )
    rows = [_step_info_1d(t, Y[:, j], yf[j], ys[j], (lo, hi), settle) for j in range(n)]
    if y.ndim == 1:
        return rows[0]
    return {k: np.array([r[k] for r in rows]) for k in rows[0]}


# --------------------------------------------------------------------------- disturbance


def compensation_time(
    t: Any,
    e: Any,
    t_onset: float,
    *,
    rel_band: float = 0.05,
    abs_band: float = 1e-4,
    pre_window: float = 0.1,
) -> float | np.ndarray:
    """Disturbance compensation time [s] (the quantity of Table 7 of the SCORBOT paper, which
    does not define it; this is the definition armbench uses).

    With e the tracking error and a disturbance applied at t_onset:

    - e_pre = mean of e over the samples with t in [t_onset - pre_window, t_onset)
      (the pre-disturbance level, so a steady tracking error is not counted);
    - d(t) = e(t) - e_pre;
    - peak = max |d(t)| over t >= t_onset;
    - band = max(abs_band, rel_band * peak);
    - compensation time = (the last sample time t >= t_onset at which |d(t)| > band)
      - t_onset, i.e. from the onset until the error re-enters, and stays in, the band
      around its pre-disturbance level. It is resolved to the sample times (no
      interpolation), so it is at most one sample period short of the true re-entry.

    Returns 0.0 if |d| never leaves the band after the onset, and math.inf if |d| is still
    outside the band at the last sample (not recovered within the record). Per joint for a
    2-D e (each joint has its own peak and band).

    t_onset must lie strictly inside (t[0], t[-1]); the pre-window must contain at least one
    sample; rel_band in [0, 1), abs_band >= 0, pre_window > 0.
    """
    e = _signal("e", e)
    t = _time(t, e.shape[0], "e")
    t_on = _onset(t, t_onset)
    rel_band = _nonneg("rel_band", rel_band, upper=1.0)
    abs_band = _nonneg("abs_band", abs_band)
    pre_window = _nonneg("pre_window", pre_window)
    if pre_window == 0.0:
        raise ValidationError("pre_window", "must be > 0, got 0")
    pre = (t >= t_on - pre_window) & (t < t_on)
    if not pre.any():
        raise ValidationError(
            "pre_window",
            f"[t_onset - {pre_window:g}, t_onset) contains no sample; make it longer than "
            "one sample period",
        )
    E = e.reshape(e.shape[0], -1)
    post = t >= t_on
    t_post = t[post]
    dev = np.abs(E[post] - E[pre].mean(axis=0))
    band = np.maximum(abs_band, rel_band * dev.max(axis=0))
    outside = dev > band
    m = t_post.size
    last = m - 1 - np.argmax(outside[::-1], axis=0)  # last outside index (if any)
    res = np.where(~outside.any(axis=0), 0.0, np.where(outside[-1], np.inf, t_post[last] - t_on))
    return _out(res if e.ndim == 2 else res[0], e.ndim)


def disturbance_response(
    t: Any, d: Any, t_onset: float, *, rel_band: float = 0.1
) -> tuple[np.ndarray, np.ndarray]:
    """(compensation time [s], peak) of a disturbance's own effect ``d``, per joint: ``d``
    the error of the disturbed run minus that of the same run without the disturbance
    (branched at the onset, so d = 0 before it). The peak is max |d| after the onset; the
    compensation time is from the onset until |d| re-enters, and stays within,
    ``rel_band`` times that peak: :func:`compensation_time` with no absolute band, so the
    band scales with the disturbance's own size and never hides a response that is small
    in absolute terms. 0 only if |d| never leaves its band (impossible for rel_band < 1
    once d moves), inf if it is outside at the end of the record (docs/metrics.md)."""
    d = _signal("d", d)
    t = _time(t, d.shape[0], "d")
    D = d.reshape(d.shape[0], -1)
    peak = np.abs(D[t >= float(t_onset)]).max(axis=0)
    ct = compensation_time(t, D, t_onset, rel_band=rel_band, abs_band=0.0,
                           pre_window=max(t[1] - t[0], 1e-12) * 1.5)  # fmt: skip
    return np.atleast_1d(np.asarray(ct, float)), peak


@dataclass(frozen=True)
class DisturbanceEffect:
    """A disturbance's effect per joint, measured against its own noise floor
    (:func:`disturbance_effect`). Arrays of shape (n,).

    peak: max |d| after the onset; floor: max |d_floor| after the onset (the same branch
    with a negligible disturbance: what the loop does by itself, limit cycles and encoder
    counts); measurable: peak > factor x floor and peak >= counts x resolution; offset: the
    response's final level (mean of d over the final window: a permanent offset such as a
    belt's deflection under a step load); time: from the onset until |d - offset| re-enters,
    and stays within, the band max(rel_band x max |d - offset|, floor, resolution) [s]; NaN
    where not
    measurable, inf where the response has not settled by the end of the record ("never
    recovered": it leaves the band inside the final window, or the final window's mean
    differs from the window before it by more than half the band, a slow drift)."""

    peak: np.ndarray
    floor: np.ndarray
    measurable: np.ndarray
    offset: np.ndarray
    time: np.ndarray


def disturbance_effect(
    t: Any,
    d: Any,
    t_onset: float,
    *,
    floor: Any,
    resolution: Any = 0.0,
    factor: float = 3.0,
    counts: float = 3.0,
    rel_band: float = 0.1,
    final_window: float = 1.0,
) -> DisturbanceEffect:
    """The effect ``d`` of a disturbance at ``t_onset`` (the disturbed run's error minus the
    undisturbed branch's, so d = 0 before the onset) against ``floor``, the same difference
    for a negligible disturbance (same shape as d), per joint (:class:`DisturbanceEffect`).

    A cell is reported only where the effect stands out of what the loop does by itself:
    its peak above ``factor`` times the floor's and at least ``counts`` times ``resolution``
    (per joint, e.g. the encoder count in rad: a response of a fraction of a count is not
    something the arm could show). Recovery is to the response's own final level, so a
    permanent offset does not read as "never recovered"; the offset is reported beside it.
    The band never drops below the floor, so the loop's own oscillation cannot set the time,
    nor below one ``resolution``, so a reading's count toggling cannot.
    """
    d = _signal("d", d)
    t = _time(t, d.shape[0], "d")
    fl = _signal("floor", floor)
    _same_shape("d", d, "floor", fl)
    D, F = d.reshape(d.shape[0], -1), fl.reshape(fl.shape[0], -1)
    n = D.shape[1]
    t_on = _onset(t, t_onset)
    factor = _nonneg("factor", factor)
    counts = _nonneg("counts", counts)
    rel_band = _nonneg("rel_band", rel_band, upper=1.0)
    final_window = _nonneg("final_window", final_window)
    res = np.broadcast_to(np.asarray(resolution, dtype=float), (n,))
    if not np.all(np.isfinite(res)) or np.any(res < 0):
        raise ValidationError("resolution", f"must be finite and >= 0, got {res.tolist()}")
    post = t >= t_on
    final = t >= t[-1] - final_window
    if final_window <= 0.0 or final.sum() < 2 or np.any(final & ~post):
        raise ValidationError(
            "final_window",
            f"must hold at least 2 samples after the onset, got {final_window:g} s",
        )
    tp, Dp = t[post], D[post]
    peak = np.abs(Dp).max(axis=0)
    fpeak = np.abs(F[post]).max(axis=0)
    measurable = (peak > factor * fpeak) & (peak >= counts * res)
    offset = D[final].mean(axis=0)
    dev = np.abs(Dp - offset)
    # never tighter than the floor, nor than one count: a quantized reading toggling by a
    # count would otherwise never "stay within" it
    band = np.maximum(np.maximum(rel_band * dev.max(axis=0), fpeak), res)
    outside = dev > band
    last = outside.shape[0] - 1 - np.argmax(outside[::-1], axis=0)
    before = (t >= t[-1] - 2 * final_window) & ~final & post
    drift = (
        np.abs(offset - D[before].mean(axis=0)) if before.any() else np.zeros(n)
    )  # a response still drifting looks flat over one window: compare with the one before
    settled = ~(outside & final[post][:, None]).any(axis=0) & (drift <= 0.5 * band)
    time = np.where(~outside.any(axis=0), 0.0, tp[last] - t_on)
    time = np.where(settled, time, np.inf)
    time = np.where(measurable, time, np.nan)
    return DisturbanceEffect(peak, fpeak, measurable, offset, time)


@dataclass(frozen=True)
class Oscillation:
    """A signal's content above a band edge, per joint (:func:`oscillation`), arrays (n,):
    ``frequency`` [Hz] of the largest spectral peak above ``f_min``; ``rms`` [signal units]
    of the content above ``f_min``; ``share`` = that RMS over the signal's whole RMS (mean
    included, as the error RMS of a table is), in [0, 1]."""

    frequency: np.ndarray
    share: np.ndarray
    rms: np.ndarray


def path_band(t: Any, q_ref: Any, fraction: float = 0.999) -> np.ndarray:
    """Per joint, the frequency [Hz] below which ``fraction`` of the reference's power lies
    (mean and linear trend removed): the band the path itself occupies."""
    x = _signal("q_ref", q_ref)
    t = _time(t, x.shape[0], "q_ref")
    Y, f = _detrended_spectrum(t, x.reshape(x.shape[0], -1))
    c = np.cumsum(Y, axis=0) / np.maximum(Y.sum(axis=0), 1e-300)
    return np.array(
        [f[min(np.searchsorted(c[:, j], fraction), f.size - 1)] for j in range(c.shape[1])]
    )


def _detrended_spectrum(t: np.ndarray, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """One-sided periodogram |FFT|^2 of X less its mean and linear trend (Parseval: its sum
    is N times the sum of squares), with the frequencies; t uniformly sampled."""
    dt = np.diff(t)
    h = float(dt.mean())
    if not np.allclose(dt, h, rtol=1e-6, atol=0.0):
        raise ValidationError("t", "must be uniformly sampled for a spectrum")
    N = X.shape[0]
    s = t - t.mean()
    Xc = X - X.mean(axis=0)
    Y = Xc - np.outer(s, (s @ Xc) / (s @ s))
    P = np.abs(np.fft.rfft(Y, axis=0)) ** 2
    P[1 : (N + 1) // 2] *= 2.0  # the negative frequencies folded in
    return P, np.fft.rfftfreq(N, h)


def oscillation(t: Any, x: Any, f_min: Any) -> Oscillation:
    """What of ``x`` (an error, a voltage) is oscillation above ``f_min`` [Hz, a number or
    one per joint], the edge of the band the path itself occupies (:func:`path_band`): a
    limit cycle shows as a peak there holding much of the RMS. Uniformly sampled ``t``;
    the mean and a linear trend are removed before the spectrum (Parseval: the RMS above
    ``f_min`` is exact for the sampled signal); the peak's frequency from a Hann-windowed
    spectrum, resolved to 1 / duration."""
    x = _signal("x", x)
    t = _time(t, x.shape[0], "x")
    X = x.reshape(x.shape[0], -1)
    n = X.shape[1]
    try:
        fm = np.broadcast_to(np.asarray(f_min, dtype=float), (n,))
    except (TypeError, ValueError) as exc:
        raise ValidationError(
            "f_min", f"must be a frequency in Hz or one per joint, got {f_min!r}"
        ) from exc
    P, f = _detrended_spectrum(t, X)
    nyq = f[-1]
    if not np.all(np.isfinite(fm) & (fm > 0.0) & (fm < nyq)):
        raise ValidationError("f_min", f"must lie in (0, {nyq:g}) Hz (Nyquist), got {f_min!r}")
    N = X.shape[0]
    above = f[:, None] > fm[None, :]
    pa = np.where(above, P, 0.0).sum(axis=0)
    rms_above = np.sqrt(pa) / N
    rms_all = np.sqrt(np.mean(X**2, axis=0))
    share = np.divide(rms_above, rms_all, out=np.zeros(n), where=rms_all > 0)
    Xc = X - X.mean(axis=0)
    Pw = np.abs(np.fft.rfft(Xc * np.hanning(N)[:, None], axis=0)) ** 2
    freq = f[np.argmax(np.where(above, Pw, -1.0), axis=0)]
    freq = np.where(pa > 0, freq, np.nan)
    return Oscillation(freq, share, rms_above)


# --------------------------------------------------------------------------- summary


def tracking_table(q_ref: Any, q: Any) -> dict[str, np.ndarray]:
    """Tracking indexes per joint, the columns of Table 6 of the SCORBOT paper plus the peak
    error: ``{"rms": rms(q_ref, q), "rsd": rsd(q_ref, q), "ia": ia(q_ref, q),
    "max_abs": max_abs(q_ref - q)}``.

    q_ref (reference, the paper's o) and q (simulated, the paper's p) have shape (N,) or
    (N, n); every value is an array of shape (n,), with n = 1 for 1-D input.
    """
    o = _signal("q_ref", q_ref)
    p = _signal("q", q)
    _same_shape("q_ref", o, "q", p)
    o2 = o.reshape(o.shape[0], -1)
    p2 = p.reshape(p.shape[0], -1)
    return {
        "rms": np.atleast_1d(rms(o2, p2)),
        "rsd": np.atleast_1d(rsd(o2, p2)),
        "ia": np.atleast_1d(ia(o2, p2)),
        "max_abs": np.atleast_1d(max_abs(o2 - p2)),
    }
