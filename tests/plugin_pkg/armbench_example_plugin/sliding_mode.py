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

from armbench.control.base import SimContext, gain_vector, per_joint
from armbench.control.kernel import KernelController, KernelState
from armbench.util.jit import njit


class SlidingModeParams(NamedTuple):
    """The law's constants per joint, fixed for a run."""

    lam: np.ndarray
    Kd: np.ndarray
    K: np.ndarray
    inv_phi: np.ndarray


class SlidingModeMemory(NamedTuple):
    """What the kernel updates in place: samples in the layer per joint, samples."""

    in_layer: np.ndarray
    samples: np.ndarray  # (1,)


@njit
def sliding_mode_step(p, m, k, t, Ts, y, F, ref, u):  # pragma: no cover - numba
    """u = Kd s + K tanh(s / phi) per joint; counts the samples with |s| < phi."""
    r = ref[0]  # this sample's reference
    for j in range(u.size):
        e = r[j].q - y[j].q
        sj = (r[j].qd - y[j].qd) + p.lam[j] * e
        x = sj * p.inv_phi[j]
        u[j] = p.Kd[j] * sj + p.K[j] * np.tanh(x)
        if abs(x) < 1.0:
            m.in_layer[j] += 1.0
    m.samples[0] += 1.0


@dataclass(frozen=True, eq=False)
class SlidingMode(KernelController):
    """Sliding-mode control with a boundary layer: u = Kd s + K tanh(s / phi),
    s = e' + lam e, per joint (lam [1/s], Kd [u s/rad], K [u], phi [rad/s]: positive,
    scalars or per joint)."""

    lam: Any = 20.0
    Kd: Any = 10.0
    K: Any = 5.0
    phi: Any = 0.05

    name: ClassVar[str] = "sliding-mode"
    kernel: ClassVar[Any] = sliding_mode_step

    def __post_init__(self) -> None:
        super().__post_init__()
        for f in ("lam", "Kd", "K", "phi"):
            object.__setattr__(self, f, gain_vector(getattr(self, f), None, f))

    def kernel_init(self, ctx: SimContext) -> tuple[SlidingModeParams, SlidingModeMemory]:
        n = ctx.n
        params = SlidingModeParams(
            lam=np.array(per_joint(self.lam, n, "lam")),
            Kd=np.array(per_joint(self.Kd, n, "Kd")),
            K=np.array(per_joint(self.K, n, "K")),
            inv_phi=1.0 / per_joint(self.phi, n, "phi"),
        )
        return params, SlidingModeMemory(np.zeros(n), np.zeros(1))

    def stats(self, state: KernelState) -> dict[str, Any]:
        m = state.memory
        return {"in_layer_fraction": (m.in_layer / max(m.samples[0], 1.0)).tolist()}
