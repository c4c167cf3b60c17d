"""Mamdani fuzzy control per joint, as in the SCORBOT paper (section 3.3, Table 4).

Each joint has its own Mamdani system (:func:`armbench.fuzzy.scorbot_fuzzy_system`) with
inputs error e = q_ref - q, speed e' = qd_ref - qd and acceleration e'' = qdd_ref - qdd
(the measured acceleration is the simulator's backward difference of the velocity), and
output the motor voltage in +-19.1 V. Inputs beyond a universe are clipped to it.

Evaluation at 1 kHz: the exact engine costs tens of microseconds per joint, so by default
the controller evaluates a precomputed control surface (``grid`` points per input) by
trilinear interpolation, what embedded fuzzy controllers do; ``exact=True`` runs the exact
inference every sample. The surface's worst error against exact inference is measured
and reported by :meth:`FuzzyController.surface_error` (see docs/fuzzy-scorbot.md).

Optional ``gravity_compensation``: add the voltage that holds the model's gravity (and
friction) torque through the exact inverse actuator model, as the predictive controller
does (MPC+G); the paper's fuzzy controller has none, so the default is off.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Any, ClassVar

import numpy as np

from ..errors import ValidationError
from ..jit import njit as _njit
from .base import Controller, Measurement, Reference, SimContext, check_period


@_njit
def _trilinear(values, lo, step, G, x, out):  # pragma: no cover - numba
    """out[j] = trilinear interpolation of values[j] (G x G x G on a uniform grid from lo[j]
    with spacing step[j]) at x[j] (3 inputs), inputs clipped to the grid."""
    nj = values.shape[0]
    f = np.empty(3)
    ii = np.empty(3, dtype=np.int64)
    for j in range(nj):
        for d in range(3):
            s = (x[j, d] - lo[j, d]) / step[j, d]
            if s < 0.0:
                s = 0.0
            elif s > G - 1:
                s = G - 1.0
            i = int(s)
            if i >= G - 1:
                i = G - 2
            ii[d] = i
            f[d] = s - i
        acc = 0.0
        for a in range(2):
            wa = f[0] if a else 1.0 - f[0]
            for b in range(2):
                wb = f[1] if b else 1.0 - f[1]
                for c in range(2):
                    wc = f[2] if c else 1.0 - f[2]
                    acc += wa * wb * wc * values[j, ii[0] + a, ii[1] + b, ii[2] + c]
        out[j] = acc
    return out


@_njit
def _fuzzy_step(values, lo, step, G, gain, rq, rqd, rqdd, yq, yqd, yqdd, P, ff, acc, g_tau, x, out):
    """One sample of the surface controller for all joints (see FuzzyController.step).
    P = (incremental, Ts * output_gain, gravity_compensation, 1 / coulomb_velocity, V_max);
    ff rows: (R / (N Kt), N^2 Bm, Ke N, Fv, Fc+, Fc-) per joint."""  # pragma: no cover
    n = rq.shape[0]
    for j in range(n):
        x[j, 0] = (rq[j] - yq[j]) * gain[j, 0]
        x[j, 1] = (rqd[j] - yqd[j]) * gain[j, 1]
        x[j, 2] = (rqdd[j] - yqdd[j]) * gain[j, 2]
    _trilinear(values, lo, step, G, x, out)
    vmax = P[4]
    for j in range(n):
        u = out[j]
        if P[0] > 0.5:
            a = acc[j] + P[1] * u
            a = min(vmax, max(-vmax, a))
            acc[j] = a
            u = a
        if P[2] > 0.5:
            v = rqd[j]
            fc = ff[j, 4] if v >= 0.0 else ff[j, 5]
            tau = g_tau[j] + ff[j, 3] * v + fc * math.tanh(v * P[3])
            u += (tau + ff[j, 1] * yqd[j]) * ff[j, 0] + ff[j, 2] * yqd[j]
        out[j] = min(vmax, max(-vmax, u))
    return out


@lru_cache(maxsize=16)
def _surface(joint: int, grid: int):
    """The joint's control surface, cached in memory and on disk (tabulating 41^3 exact
    inferences takes about a second per joint). The disk key fingerprints the system by
    its rules and its exact output at fixed probe points, so a changed rule base or
    membership function never reuses a stale table."""
    import hashlib
    import os
    from pathlib import Path

    from ..fuzzy import ControlSurface, scorbot_fuzzy_system
    from ..io import atomic_write

    sys_ = scorbot_fuzzy_system(joint)
    lo = np.array([v.universe[0] for v in sys_.inputs])
    hi = np.array([v.universe[1] for v in sys_.inputs])
    probe = lo + (hi - lo) * np.random.default_rng(12345).random((32, lo.size))
    h = hashlib.sha256()
    h.update(repr((joint, grid, sys_.rule_texts)).encode())
    h.update(np.round(sys_.evaluate_batch(probe), 12).tobytes())
    root = Path(os.environ.get("ARMBENCH_CACHE", Path.home() / ".cache" / "armbench"))
    f = root / f"fuzzy-surface-{h.hexdigest()[:24]}.npy"
    grids = [np.linspace(a, b, grid) for a, b in zip(lo, hi, strict=True)]
    try:
        values = np.load(f)
        if values.shape == (grid,) * lo.size:
            return ControlSurface(sys_, grids, values)
    except (OSError, ValueError):
        pass
    surf = sys_.surface(grid)
    try:
        atomic_write(f, lambda tmp: np.save(open(tmp, "wb"), surf.values))
    except OSError:  # a read-only home is no reason to fail
        pass
    return surf


@dataclass(frozen=True)
class FuzzyController(Controller):
    """Per-joint Mamdani voltage controller (SCORBOT paper Table 4).

    Ts: period [s]; grid: surface points per input (odd keeps the zero on a node);
    exact: run exact inference instead of the surface; form: "positional" (the rule
    output is the voltage) or "incremental" (the rule output, times ``output_gain`` [1/s],
    is the voltage's rate of change: u(k) = sat(u(k-1) + Ts output_gain F(e, e', e''))),
    with inputs e, e', e'' the incremental form is a fuzzy PID: e acts as the integral
    term, e' as the proportional and e'' as the derivative one, as in the velocity form
    of Eq. (11); input_gain: per joint, factors
    (error, speed, acceleration) applied before the Table 4 universes (1 = as published;
    2 halves a universe, i.e. doubles that input's gain); gravity_compensation: add the
    inverse-actuator gravity+friction voltage from ``model`` (needs model); model: the
    controller's Robot (for gravity compensation)."""

    Ts: float = 1e-3
    grid: int = 41
    exact: bool = False
    gravity_compensation: bool = False
    model: Any = field(default=None, repr=False, compare=False)
    joints: tuple[int, ...] = (0, 1, 2)
    input_gain: Any = None
    form: str = "positional"
    output_gain: float = 1.0

    name: ClassVar[str] = "fuzzy"
    output: ClassVar[str] = "voltage"

    def __post_init__(self) -> None:
        object.__setattr__(self, "Ts", check_period(self.Ts))
        if not (isinstance(self.grid, int) and self.grid >= 3):
            raise ValidationError("grid", f"must be an integer >= 3, got {self.grid!r}")
        if self.gravity_compensation and self.model is None:
            raise ValidationError("model", "gravity_compensation needs the controller's model")
        if self.form not in ("positional", "incremental"):
            raise ValidationError(
                "form", f"must be 'positional' or 'incremental', got {self.form!r}"
            )
        if not (np.isfinite(self.output_gain) and self.output_gain > 0):
            raise ValidationError("output_gain", f"must be positive, got {self.output_gain!r}")
        n = len(self.joints)
        g = np.ones((n, 3)) if self.input_gain is None else np.array(self.input_gain, float)
        if g.shape != (n, 3) or not np.all(np.isfinite(g)) or np.any(g <= 0):
            raise ValidationError(
                "input_gain", f"must be {n} rows of 3 positive factors, got {self.input_gain!r}"
            )
        g.setflags(write=False)
        object.__setattr__(self, "input_gain", g)
        if any(j not in (0, 1, 2) for j in self.joints):
            raise ValidationError(
                "joints", f"SCORBOT joint rule bases exist for 0, 1, 2; got {self.joints}"
            )

    def systems(self) -> list[Any]:
        from ..fuzzy import scorbot_fuzzy_system

        return [scorbot_fuzzy_system(j) for j in self.joints]

    def init_state(self, ctx: SimContext) -> dict[str, Any]:
        if ctx.n != len(self.joints):
            raise ValidationError(
                "joints", f"controller has {len(self.joints)} joints, robot {ctx.n}"
            )
        st: dict[str, Any] = {
            "x": np.zeros((ctx.n, 3)),
            "u": np.zeros(ctx.n),
            "acc": np.zeros(ctx.n),
        }
        if self.exact:
            st["systems"] = self.systems()
        else:
            surfs = [_surface(j, self.grid) for j in self.joints]
            st["values"] = np.ascontiguousarray(np.stack([s.values for s in surfs]))
            st["lo"] = np.array([[g[0] for g in s.grids] for s in surfs])
            st["step"] = np.array([[g[1] - g[0] for g in s.grids] for s in surfs])
        ff = np.zeros((ctx.n, 6))
        ivs = 1.0
        if self.gravity_compensation:
            m = self.model
            for j, a in enumerate(m.actuators):
                ff[j, :3] = (
                    a.motor.R / (a.ratio * a.motor.Kt),
                    a.ratio**2 * a.motor.Bm,
                    a.motor.Ke * a.ratio,
                )
            ff[:, 3], ff[:, 4], ff[:, 5] = m.Fv, m.Fc_pos, m.Fc_neg
            ivs = 1.0 / m.coulomb_velocity
        st["ff"] = ff
        st["P"] = np.array(
            [
                self.form == "incremental",
                self.Ts * self.output_gain,
                self.gravity_compensation,
                ivs,
                19.1,
            ],
            dtype=float,
        )
        st["g"] = np.zeros(ctx.n)
        return st

    def step(self, state: dict[str, Any], t: float, y: Measurement, r: Reference) -> np.ndarray:
        if not self.exact:
            g = self.model.gravity(y.q) if self.gravity_compensation else state["g"]
            return _fuzzy_step(
                state["values"],
                state["lo"],
                state["step"],
                self.grid,
                self.input_gain,
                r.q,
                r.qd,
                r.qdd,
                y.q,
                y.qd,
                y.qdd,
                state["P"],
                state["ff"],
                state["acc"],
                g,
                state["x"],
                np.empty(len(self.joints)),
            )
        x = state["x"]
        x[:, 0] = r.q - y.q
        x[:, 1] = r.qd - y.qd
        x[:, 2] = r.qdd - y.qdd
        x *= self.input_gain
        u = state["u"]
        if self.exact:
            for j, sys in enumerate(state["systems"]):
                u[j] = sys.evaluate(x[j])
        else:
            _trilinear(state["values"], state["lo"], state["step"], self.grid, x, u)
        if self.form == "incremental":
            acc = state["acc"]
            acc += (self.Ts * self.output_gain) * u
            np.clip(acc, -19.1, 19.1, out=acc)  # clamping anti-windup
            u = acc
        if self.gravity_compensation:
            c1, c2, c3 = state["ff"]
            tau = self.model.gravity(y.q) + self.model.friction(r.qd)
            return np.clip(u + (tau + c2 * y.qd) * c1 + c3 * y.qd, -19.1, 19.1)
        return u.copy()

    def surface_error(self, samples: int = 5000) -> list[float]:
        """Worst |surface - exact| per joint over random inputs [V]."""
        return [_surface(j, self.grid).max_error(samples=samples) for j in self.joints]
