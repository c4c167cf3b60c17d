"""Joint-space PD control (Craig Eq. 8.46; textbook partitioned servo). The minimal
controller the simulation loop is tested with; the rest of the PID family lives in
``pid.py``::

    u = Kp (q_ref - q) + Kd (qd_ref - qd)

with the sensors' velocity ``qd`` (no differencing, so no memory: the state only holds the
gains broadcast to the run's joints).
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

__all__ = ["PD", "PDState", "PDParams", "pd_step"]


class PDParams(NamedTuple):
    """Per-joint gains of :func:`pd_step`."""

    Kp: np.ndarray
    Kd: np.ndarray


@njit
def pd_step(p, s, t, y_q, y_qd, y_qdd, r_q, r_qd, r_qdd, u):  # pragma: no cover - numba
    """u = Kp e + Kd e' per joint (``s`` unused: the law has no memory)."""
    for j in range(u.size):
        u[j] = p.Kp[j] * (r_q[j] - y_q[j]) + p.Kd[j] * (r_qd[j] - y_qd[j])


@dataclass
class PDState:
    """Run state of :class:`PD`: its gains per joint (``memory`` is a placeholder array:
    the law remembers nothing)."""

    params: PDParams
    memory: tuple[np.ndarray]


@dataclass(frozen=True, eq=False)
class PD(Controller):
    """u = Kp (q_ref - q) + Kd (qd_ref - qd), per joint; Kp > 0, Kd >= 0, scalars or per
    joint; torque [N m] or voltage [V] depending on ``output_kind``."""

    Kp: Any
    Kd: Any

    name: ClassVar[str] = "pd"
    outputs: ClassVar[tuple[str, ...]] = ("torque", "voltage")

    def __post_init__(self) -> None:
        super().__post_init__()
        object.__setattr__(self, "Kp", gain_vector(self.Kp, None, "Kp"))
        object.__setattr__(self, "Kd", gain_vector(self.Kd, None, "Kd", allow_zero=True))

    def init_state(self, ctx: SimContext) -> PDState:
        n = ctx.n
        params = PDParams(
            np.array(per_joint(self.Kp, n, "Kp")), np.array(per_joint(self.Kd, n, "Kd"))
        )
        return PDState(params, (np.zeros(1),))

    def step(self, state: PDState, t: float, y: Measurement, r: Reference) -> np.ndarray:
        u = np.empty(state.params.Kp.size)
        pd_step(state.params, state.memory, t, y.q, y.qd, y.qdd, r.q, r.qd, r.qdd, u)
        return u

    def compiled_step(self, state: PDState) -> CompiledStep:
        return CompiledStep(pd_step, state.params, state.memory)
