"""Bang-bang (on-off) control with a dead band and hysteresis, per joint.

Source: ``lecture-robot-control.txt``, "Bang Bang (On-off) controller: this is the
simplest form of control". The slide gives no formula; this is the textbook relay
(Astrom and Hagglund, *PID Controllers*, relay feedback): the command takes one of three
levels, ``u_max`` (on, positive), ``u_min`` (on, negative) or ``0`` (off), chosen from the
switching signal

    sigma = e + lam e',   e = q_ref - q,   e' = qd_ref - qd

(``lam = 0``: the plain position relay; ``lam > 0`` moves the switching line, which damps
the limit cycle of an inertia) by a relay with dead band ``deadband`` (half-width
``delta``) and hysteresis width ``hysteresis`` (``h``)::

    switch on  (+) when sigma >  delta + h/2,    (-) when sigma < -(delta + h/2)
    switch off (0) from + when sigma <= delta - h/2, from - when sigma >= -(delta - h/2)

otherwise the previous level is kept. With ``delta = 0`` and ``h > 0`` this is the
two-level relay with hysteresis (it switches straight from + to - at ``-h/2``); with
``delta = h = 0`` it is ``u_max`` / ``u_min`` by the sign of sigma and 0 at exactly zero.
The relay starts off.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from ..errors import ValidationError
from .base import Controller, Measurement, Reference, SimContext, check_period, gain_vector
from .pid import njit, output_kind, per_joint

__all__ = ["BangBang"]


@njit
def _relay(rq, rqd, q, qd, lam, use_v, on, off, u_max, u_min, level):
    """The relay of every joint; updates ``level`` (-1, 0, +1) in place, returns
    (u, switched)."""
    n = q.size
    u = np.empty(n)
    switched = False
    for j in range(n):
        sigma = rq[j] - q[j]
        if use_v:
            sigma += lam[j] * (rqd[j] - qd[j])
        old = level[j]
        new = old
        if old > 0.0 and sigma <= off[j]:
            new = 0.0
        elif old < 0.0 and sigma >= -off[j]:
            new = 0.0
        if sigma > on[j]:
            new = 1.0
        elif sigma < -on[j]:
            new = -1.0
        if new != old:
            switched = True
            level[j] = new
        u[j] = u_max[j] if new > 0.0 else (u_min[j] if new < 0.0 else 0.0)
    return u, switched


class BangBangState:
    __slots__ = ("level", "switches", "tables")

    def __init__(self, n: int, tables: tuple[np.ndarray, ...]):
        self.level = np.zeros(n)  # -1, 0, +1
        self.switches = 0
        self.tables = tables  # lam, on, off, u_max, u_min per joint


@dataclass(frozen=True)
class BangBang(Controller):
    """Three-level relay per joint (module doc).

    u_max > 0: the positive level; u_min < 0: the negative level (default ``-u_max``);
    deadband >= 0 [rad]: half-width of the off band; hysteresis >= 0 [rad]: width of the
    switching hysteresis; lam >= 0 [s]: velocity weight of the switching signal;
    output_kind: "torque" [N m] or "voltage" [V]. Scalars or per joint.
    """

    u_max: Any
    u_min: Any = None
    deadband: Any = 0.0
    hysteresis: Any = 0.0
    lam: Any = 0.0
    Ts: float = 1e-3
    output_kind: str = "torque"

    name: ClassVar[str] = "bang-bang"

    def __post_init__(self) -> None:
        s = object.__setattr__
        s(self, "Ts", check_period(self.Ts))
        s(self, "u_max", gain_vector(self.u_max, None, "u_max"))
        if self.u_min is None:
            lo = -self.u_max
        else:
            lo = np.atleast_1d(np.asarray(self.u_min, dtype=float))
            if lo.ndim != 1 or not np.all(np.isfinite(lo)) or np.any(lo >= 0):
                raise ValidationError("u_min", f"must be negative levels, got {self.u_min!r}")
        lo = np.array(lo)
        lo.setflags(write=False)
        s(self, "u_min", lo)
        s(self, "deadband", gain_vector(self.deadband, None, "deadband", allow_zero=True))
        s(self, "hysteresis", gain_vector(self.hysteresis, None, "hysteresis", allow_zero=True))
        s(self, "lam", gain_vector(self.lam, None, "lam", allow_zero=True))
        output_kind(self.output_kind)
        s(self, "_use_v", bool(np.any(self.lam > 0)))

    @property
    def output(self) -> str:  # type: ignore[override]
        return self.output_kind

    def init_state(self, ctx: SimContext) -> BangBangState:
        n = ctx.n
        g = {
            f: per_joint(getattr(self, f), n, f)
            for f in ("u_max", "u_min", "deadband", "hysteresis", "lam")
        }
        on = g["deadband"] + 0.5 * g["hysteresis"]
        off = g["deadband"] - 0.5 * g["hysteresis"]
        tables = tuple(
            np.array(a, dtype=float) for a in (g["lam"], on, off, g["u_max"], g["u_min"])
        )
        return BangBangState(n, tables)

    def step(self, state: BangBangState, t: float, y: Measurement, r: Reference) -> np.ndarray:
        lam, on, off, u_max, u_min = state.tables
        u, switched = _relay(
            r.q, r.qd, y.q, y.qd, lam, self._use_v, on, off, u_max, u_min, state.level
        )
        if switched:
            state.switches += 1
        return u

    def stats(self, state: BangBangState) -> dict[str, Any]:
        return {"switch_samples": state.switches}
