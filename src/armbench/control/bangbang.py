"""Bang-bang (on-off) control with a dead band and hysteresis, per joint.

Source: the lecture "Introduction to Robotics, Lecture 10 (Technical Aspects of Multimodal
Systems)", "Bang Bang (On-off) controller: this is the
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
from typing import Any, ClassVar, NamedTuple

import numpy as np

from armbench.control.base import (
    SimContext,
    per_joint,
)
from armbench.control.kernel import KernelController, KernelState
from armbench.control.params import Gain, param
from armbench.util.jit import njit

__all__ = ["BangBang", "RelayParams", "RelayMemory", "relay_step"]


class RelayParams(NamedTuple):
    """Per-joint constants of :func:`relay_step`."""

    lam: np.ndarray  # velocity weight of the switching signal [s]
    on: np.ndarray  # deadband + hysteresis / 2: switch on beyond it
    off: np.ndarray  # deadband - hysteresis / 2: switch off within it
    u_max: np.ndarray
    u_min: np.ndarray
    use_v: bool  # some lam > 0


class RelayMemory(NamedTuple):
    """The relay's level per joint (-1, 0, +1) and the count of samples on which some
    joint switched (updated in place)."""

    level: np.ndarray
    switches: np.ndarray  # (1,) int64


@njit
def relay_step(p, s, k, t, Ts, y, F, ref, u):  # pragma: no cover - numba
    """The relay of every joint (module doc): writes ``u``, updates ``s.level``."""
    y_q, y_qd = y.q, y.qd
    r = ref[0]
    r_q, r_qd = r.q, r.qd
    switched = False
    for j in range(u.size):
        sigma = r_q[j] - y_q[j]
        if p.use_v:
            sigma += p.lam[j] * (r_qd[j] - y_qd[j])
        old = s.level[j]
        new = old
        if old > 0.0 and sigma <= p.off[j]:
            new = 0.0
        elif old < 0.0 and sigma >= -p.off[j]:
            new = 0.0
        if sigma > p.on[j]:
            new = 1.0
        elif sigma < -p.on[j]:
            new = -1.0
        if new != old:
            switched = True
            s.level[j] = new
        u[j] = p.u_max[j] if new > 0.0 else (p.u_min[j] if new < 0.0 else 0.0)
    if switched:
        s.switches[0] += 1


@dataclass(frozen=True, eq=False)
class BangBang(KernelController):
    """Three-level relay per joint (module doc).

    u_max > 0: the positive level; u_min < 0: the negative level (default ``-u_max``);
    deadband >= 0 [rad]: half-width of the off band; hysteresis >= 0 [rad]: width of the
    switching hysteresis; lam >= 0 [s]: velocity weight of the switching signal;
    output_kind: "torque" [N m] or "voltage" [V]. Scalars or per joint.
    """

    u_max: Gain = param(unit="u", text="positive command level", lo=0.0, strict=True)
    u_min: Gain | None = param(
        None,
        unit="u",
        text="negative command level (none: -u_max)",
        optional=True,
        hi=0.0,
        strict=True,
    )
    deadband: Gain = param(0.0, unit="rad", text="half-width of the off band", lo=0.0)
    hysteresis: Gain = param(0.0, unit="rad", text="width of the switching hysteresis", lo=0.0)
    lam: Gain = param(0.0, unit="s", text="velocity weight of the switching signal", lo=0.0)

    name: ClassVar[str] = "bang-bang"
    summary: ClassVar[str] = (
        "Three-level relay per joint: full command one way, the other way, or off."
    )
    outputs: ClassVar[tuple[str, ...]] = ("torque", "voltage")
    kernel: ClassVar[Any] = relay_step

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.u_min is None:
            lo = -self.u_max
            lo.setflags(write=False)
            object.__setattr__(self, "u_min", lo)

    def kernel_init(self, ctx: SimContext) -> tuple[Any, Any]:
        n = ctx.n
        g = {
            f: np.array(per_joint(getattr(self, f), n, f), dtype=float)
            for f in ("u_max", "u_min", "deadband", "hysteresis", "lam")
        }
        params = RelayParams(
            lam=g["lam"],
            on=g["deadband"] + 0.5 * g["hysteresis"],
            off=g["deadband"] - 0.5 * g["hysteresis"],
            u_max=g["u_max"],
            u_min=g["u_min"],
            use_v=bool(np.any(self.lam > 0)),
        )
        memory = RelayMemory(level=np.zeros(n), switches=np.zeros(1, dtype=np.int64))  # off
        return params, memory

    def stats(self, state: KernelState) -> dict[str, Any]:
        return {"switch_samples": int(state.memory.switches[0])}
