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

from armbench.control.base import Output, SimContext, per_joint
from armbench.control.kernel import KernelController
from armbench.control.params import Gain, param
from armbench.util.jit import njit

__all__ = ["PD", "PDParams", "pd_step"]


class PDParams(NamedTuple):
    """Per-joint gains of :func:`pd_step`."""

    Kp: np.ndarray
    Kd: np.ndarray


@njit
def pd_step(p, m, k, t, Ts, y, F, ref, u):  # pragma: no cover - numba
    """u = Kp e + Kd e' per joint (``m`` unused: the law has no memory)."""
    r = ref[0]
    for j in range(u.size):
        u[j] = p.Kp[j] * (r[j].q - y[j].q) + p.Kd[j] * (r[j].qd - y[j].qd)


@dataclass(frozen=True, eq=False)
class PD(KernelController):
    """u = Kp (q_ref - q) + Kd (qd_ref - qd), per joint; Kp > 0, Kd >= 0, scalars or per
    joint; torque [N m] or voltage [V] depending on ``output_kind``."""

    Kp: Gain = param(unit="u/rad", text="position gain", lo=0.0, strict=True)
    Kd: Gain = param(unit="u s/rad", text="velocity gain", lo=0.0)

    name: ClassVar[str] = "pd"
    summary: ClassVar[str] = "Joint-space PD: u = Kp (q_ref - q) + Kd (qd_ref - qd), per joint."
    outputs: ClassVar[tuple[Output, ...]] = ("torque", "voltage")
    kernel: ClassVar[Any] = pd_step

    def kernel_init(self, ctx: SimContext) -> tuple[PDParams, tuple[np.ndarray]]:
        n = ctx.n
        Kp, Kd = np.asarray(self.Kp, float), np.asarray(self.Kd, float)
        p = PDParams(np.array(per_joint(Kp, n, "Kp")), np.array(per_joint(Kd, n, "Kd")))
        return p, (np.zeros(1),)
