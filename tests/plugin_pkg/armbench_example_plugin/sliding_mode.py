"""Sliding-mode control with a boundary layer, per joint (Slotine and Li, Applied
Nonlinear Control, 1991, sections 7.1-7.2)::

    e = q_ref - q,   s = e' + lam e,   u = Kd s + K tanh(s / phi)

s = 0 is the sliding surface (on it e decays as exp(-lam t)); Kd s pulls the state towards
it and K tanh(s / phi), the switching term smoothed over a boundary layer of width phi,
holds it there against a bounded disturbance (|d| < K). The run state counts, per joint,
the samples spent inside the layer (|s| < phi): ``stats`` reports the fraction.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar, NamedTuple

import numpy as np

from armbench.control.base import (
    CompiledStep,
    Controller,
    Measurement,
    Reference,
    SimContext,
    gain_vector,
    per_joint,
)
from armbench.util.jit import njit


class SlidingModeParams(NamedTuple):
    """The law's constants per joint, fixed for a run."""

    lam: np.ndarray
    Kd: np.ndarray
    K: np.ndarray
    inv_phi: np.ndarray


@njit
def sliding_mode_step(p, s, t, y_q, y_qd, y_qdd, r_q, r_qd, r_qdd, u):  # pragma: no cover
    """u = Kd s + K tanh(s / phi) per joint; counts the samples with |s| < phi."""
    in_layer, samples = s
    for j in range(u.size):
        e = r_q[j] - y_q[j]
        sj = (r_qd[j] - y_qd[j]) + p.lam[j] * e
        x = sj * p.inv_phi[j]
        u[j] = p.Kd[j] * sj + p.K[j] * np.tanh(x)
        if abs(x) < 1.0:
            in_layer[j] += 1.0
    samples[0] += 1.0


@dataclass
class SlidingModeState:
    """Run state: the constants and the two counters the kernel updates in place."""

    params: SlidingModeParams
    memory: tuple[np.ndarray, np.ndarray]  # (samples in the layer per joint, samples)


@dataclass(frozen=True, eq=False)
class SlidingMode(Controller):
    """Sliding-mode control with a boundary layer: u = Kd s + K tanh(s / phi),
    s = e' + lam e, per joint (lam [1/s], Kd [u s/rad], K [u], phi [rad/s]: positive,
    scalars or per joint)."""

    lam: Any = 20.0
    Kd: Any = 10.0
    K: Any = 5.0
    phi: Any = 0.05

    name: ClassVar[str] = "sliding-mode"

    def __post_init__(self) -> None:
        super().__post_init__()
        for f in ("lam", "Kd", "K", "phi"):
            object.__setattr__(self, f, gain_vector(getattr(self, f), None, f))

    def init_state(self, ctx: SimContext) -> SlidingModeState:
        n = ctx.n
        params = SlidingModeParams(
            lam=np.array(per_joint(self.lam, n, "lam")),
            Kd=np.array(per_joint(self.Kd, n, "Kd")),
            K=np.array(per_joint(self.K, n, "K")),
            inv_phi=1.0 / per_joint(self.phi, n, "phi"),
        )
        return SlidingModeState(params, (np.zeros(n), np.zeros(1)))

    def step(self, state: SlidingModeState, t: float, y: Measurement, r: Reference) -> np.ndarray:
        u = np.empty(state.params.lam.size)
        sliding_mode_step(state.params, state.memory, t, y.q, y.qd, y.qdd, r.q, r.qd, r.qdd, u)
        return u

    def compiled_step(self, state: SlidingModeState) -> CompiledStep:
        return CompiledStep(sliding_mode_step, state.params, state.memory)

    def stats(self, state: SlidingModeState) -> dict[str, Any]:
        in_layer, samples = state.memory
        return {"in_layer_fraction": (in_layer / max(samples[0], 1.0)).tolist()}
