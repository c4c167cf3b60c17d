"""Voltage drive: run a torque-commanding controller through the inverse actuator model.

The SCORBOT's amplifiers drive the Pittman motors with a voltage (paper, Fig. 3: the
computed-torque law "includes the dynamic model of the robot actuators together with the
movement transmission ratio (belt)"). This wrapper turns the inner controller's torque tau
into the motor voltage that produces it, with the exact quasi-static inverse of the
armature circuit (:func:`armbench.model.terms.voltage_for_torque`)::

    V = tau R / (N Kt) + Ke N qd        (so that N Kt i = tau at the measured speed qd)

clipped at +-V_max (the simulator saturates and counts it too). A torque command means
the same here as through the current loop: the motor's torque at the joint, ``N Kt i``,
on which the plant's rotor inertia ``N^2 Jm`` and rotor friction ``N^2 Bm qd`` act. This
drive compensates neither; an inner controller that wants them cancelled includes them in
its own model (computed torque's ``include_rotor``, which adds ``N^2 Jm v + N^2 Bm qd``),
so the rotor friction is counted once, by the law. (Armbench 0.2's inverse added
``N^2 Bm qd`` as well, and computed torque with ``include_rotor`` compensated it twice.)
What remains between this drive and a current loop is the back-EMF's change within a held
sample: the voltage inverts it at the sample's speed. The wrapper runs on the inner
controller's period and state; around a compiled law it is compiled too, the inverse fused
into the inner kernel (one call per sample for the loop).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, ClassVar, NamedTuple

import numpy as np

from armbench.control.base import (
    Controller,
    Measurement,
    Output,
    Reference,
    SimContext,
    joint_terms,
)
from armbench.control.kernel import MEASUREMENT, KernelWrapper
from armbench.control.params import param
from armbench.model import terms
from armbench.model.robot import Robot
from armbench.util.errors import ValidationError
from armbench.util.jit import bind, njit

__all__ = ["VoltageDrive", "DriveParams"]


class DriveParams(NamedTuple):
    """The inverse actuator model per joint, and (fused) the inner law's parameters."""

    inner: Any
    N: np.ndarray
    Kt: np.ndarray
    Ke: np.ndarray
    R: np.ndarray
    V_max: np.ndarray


class DriveMemory(NamedTuple):
    inner: Any  # the inner law's memory


@njit
def drive_voltage(p, y, u):  # pragma: no cover - numba
    """The inner law's torques in ``u`` -> motor voltages, clipped at +-V_max (module doc)."""
    for j in range(u.size):
        V = terms.voltage_for_torque(u[j], y[j].qd, p.N[j], p.Kt[j], p.Ke[j], p.R[j])
        u[j] = terms.clip(V, -p.V_max[j], p.V_max[j])


def _fused(p, m, k, t, Ts, y, F, ref, u):  # pragma: no cover - numba (via bind)
    """The inner kernel (bound as ``inner``), then the inverse actuator model."""
    inner(p.inner, m.inner, k, t, Ts, y, F, ref, u)  # noqa: F821 - bound by kernel_fn
    drive_voltage(p, y, u)


@dataclass(frozen=True, eq=False)
class VoltageDrive(KernelWrapper):
    """``VoltageDrive(inner, model)``: inner's torque (the motor torque at the joint,
    ``N Kt i``) -> motor voltage via model's actuators, no rotor terms added (module doc).
    ``Ts`` is the inner controller's (not a parameter)."""

    inner: Controller = param(kind="controller", text="the torque controller (its Ts is used)")
    model: Robot = param(kind="model", text="the arm whose actuators describe the drives")
    Ts: float = field(default=0.0, init=False)

    name: ClassVar[str] = "voltage-drive"
    summary: ClassVar[str] = (
        "Turns a torque controller's command into motor voltages (inverse motor model)."
    )
    outputs: ClassVar[tuple[Output, ...]] = ("voltage",)

    def __post_init__(self) -> None:
        if not isinstance(self.inner, Controller):
            raise ValidationError("inner", "must be an armbench controller")
        if not isinstance(self.model, Robot):
            raise ValidationError("model", "must be an armbench Robot (the arm's drives)")
        if self.inner.output != "torque":
            raise ValidationError("inner", "must be a torque-commanding controller")
        if not self.model.has_motors:
            raise ValidationError("model", f"{self.model.name} has no motors to drive")
        object.__setattr__(self, "Ts", self.inner.Ts)
        super().__post_init__()

    def inners(self) -> tuple[Controller, ...]:
        return (self.inner,)

    def _drive(self, inner: Any) -> DriveParams:
        jt = joint_terms(self.model)
        vmax = np.array([a.motor.V_max for a in self.model.actuators if a is not None])
        return DriveParams(inner, jt.N, jt.Kt, jt.Ke, jt.R, vmax)

    def kernel_fn(self) -> Any:
        return bind(_fused, inner=self.inner.kernel_fn())  # type: ignore[attr-defined]

    def kernel_init(self, ctx: SimContext) -> tuple[DriveParams, DriveMemory]:
        st = self.inner.init_state(ctx)
        return self._drive(st.params), DriveMemory(st.memory)

    # the Python path (an inner law without a kernel): state (inner state, DriveParams, y)
    def python_init(self, ctx: SimContext) -> Any:
        return (self.inner.init_state(ctx), self._drive(None), np.zeros(ctx.n, MEASUREMENT))

    def python_step(self, state: Any, t: float, y: Measurement, r: Reference) -> np.ndarray:
        inner_state, p, yk = state
        u = np.array(self.inner.step(inner_state, t, y, r), dtype=float)
        yk["qd"] = y.qd
        drive_voltage(p, yk, u)
        return u

    def python_copy(self, state: Any) -> Any:
        return (self.inner.copy_state(state[0]), state[1], state[2].copy())

    def stats(self, state: Any) -> dict[str, Any]:
        if self.fused:
            return self.inner.stats(self.part(state, "inner"))
        return self.inner.stats(state[0])
