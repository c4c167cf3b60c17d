"""Two-level (supervisor + joint servo) control, as on the PUMA 560 (lecture notes, "Control
System Architecture of PUMA-Robot"): a supervisor (the DEC LSI-11) sends joint set-points
at 35.7 Hz (28 ms); the distance from the current set-point to the new goal is
interpolated in 8, 16, 32 (usual) or 64 increments for a joint servo running at 1143 Hz
(0.875 ms = 28 ms / 32).

``TwoLevel(servo, increments)`` runs ``servo`` (any controller) every sample at its own
period and feeds it, instead of the reference, the supervisor's interpolated set-point: at
every ``increments``-th sample the supervisor reads the reference one supervisor period
ahead (the goal) and the set-point then moves linearly from the previous goal to it over
``increments`` samples (velocity = the segment's slope, acceleration 0).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, ClassVar, NamedTuple

import numpy as np

from armbench.control.base import Controller, Measurement, Output, Reference, SimContext
from armbench.control.kernel import REFERENCE, KernelState, KernelWrapper
from armbench.control.params import param
from armbench.util.errors import ValidationError
from armbench.util.jit import bind, njit

__all__ = ["TwoLevel", "TwoLevelParams", "TwoLevelMemory"]


class TwoLevelParams(NamedTuple):
    servo: Any  # the servo's parameters (fused), else None
    increments: int
    period: float  # the supervisor period [s]


class TwoLevelMemory(NamedTuple):
    """The segment being interpolated, the servo's reference window (row 0: the set-point)
    and the set-points sent, one row per servo sample."""

    servo: Any  # the servo's memory (fused), else None
    start: np.ndarray
    goal: np.ndarray
    window: np.ndarray  # (servo rows, n) REFERENCE
    setpoints: np.ndarray  # (K, n)
    sent: np.ndarray  # (1,) int64: set-points logged


@njit
def setpoint(p, m, k, ref):  # pragma: no cover - numba
    """The supervisor's set-point for loop sample ``k`` into ``m.window[0]`` (module doc):
    at every ``increments``-th sample the goal moves to the reference one supervisor period
    ahead (``ref[increments]``), and the set-point runs linearly from the last goal to it."""
    inc = p.increments
    i = k % inc
    n = m.start.size
    if i == 0:
        for j in range(n):
            m.start[j] = m.goal[j]
            m.goal[j] = ref[inc, j].q
    frac = i / inc
    w = m.window
    for j in range(n):
        a, b = m.start[j], m.goal[j]
        w[0, j].q = a + (b - a) * frac
        w[0, j].qd = (b - a) / p.period
        w[0, j].qdd = 0.0
    for r in range(1, w.shape[0]):  # a servo's preview sees the set-point held
        for j in range(n):
            w[r, j] = w[0, j]
    c = m.sent[0]
    if c < m.setpoints.shape[0]:
        for j in range(n):
            m.setpoints[c, j] = w[0, j].q
        m.sent[0] = c + 1


def _fused(p, m, k, t, Ts, y, F, ref, u):  # pragma: no cover - numba (via bind)
    """The set-point, then the servo's kernel (bound as ``servo``) on it."""
    setpoint(p, m, k, ref)
    servo(p.servo, m.servo, k, t, Ts, y, F, m.window, u)  # noqa: F821 - bound by kernel_fn


@dataclass(frozen=True, eq=False)
class TwoLevel(KernelWrapper):
    """servo: the joint controller; increments: servo samples per supervisor sample.
    ``Ts`` and ``output_kind`` are the servo's (not parameters). Compiled when the servo
    is (the set-point rule fused into the servo's kernel)."""

    servo: Controller = param(kind="controller", text="the joint controller (its Ts is used)")
    increments: int = param(32, kind="integer", lo=1, text="servo samples per supervisor sample")
    Ts: float = field(default=0.0, init=False)
    output_kind: str | None = field(default=None, init=False)

    name: ClassVar[str] = "two-level"
    summary: ClassVar[str] = (
        "A supervisor that feeds a joint servo set-points in increments (Ts is the servo's)."
    )
    outputs: ClassVar[tuple[Output, ...]] = ("torque", "voltage")

    def __post_init__(self) -> None:
        if not isinstance(self.servo, Controller):
            raise ValidationError("servo", "must be an armbench controller")
        if not (isinstance(self.increments, int) and self.increments >= 1):
            raise ValidationError(
                "increments",
                f"must be a whole number >= 1 (PUMA: 8, 16, 32, 64), got {self.increments!r}",
            )
        object.__setattr__(self, "Ts", self.servo.Ts)
        object.__setattr__(self, "output_kind", self.servo.output)
        super().__post_init__()

    @property
    def preview(self) -> int:  # type: ignore[override]
        return self.increments  # the goal is one supervisor period ahead

    @property
    def supervisor_period(self) -> float:
        return self.increments * self.servo.Ts

    @classmethod
    def puma560(cls, servo: Controller) -> TwoLevel:
        """The PUMA 560's 1143 Hz servo under a 35.7 Hz supervisor, 32 increments."""
        if abs(servo.Ts - 0.028 / 32) > 1e-12:
            raise ValidationError(
                "servo.Ts", f"must be 0.875 ms for the PUMA preset, got {servo.Ts:g} s"
            )
        return cls(servo=servo, increments=32)

    def inners(self) -> tuple[Controller, ...]:
        return (self.servo,)

    def kernel_fn(self) -> Any:
        return bind(_fused, servo=self.servo.kernel_fn())  # type: ignore[attr-defined]

    def _parts(self, ctx: SimContext, servo_p: Any, servo_m: Any, rows: int) -> tuple:
        n = ctx.n
        q0 = np.array(ctx.ref_q[0], dtype=float)
        p = TwoLevelParams(servo_p, int(self.increments), float(self.supervisor_period))
        m = TwoLevelMemory(
            servo=servo_m,
            start=q0.copy(),
            goal=q0.copy(),
            window=np.zeros((rows, n), REFERENCE),
            setpoints=np.zeros((max(1, ctx.t.size), n)),
            sent=np.zeros(1, np.int64),
        )
        return p, m

    def kernel_init(self, ctx: SimContext) -> tuple[TwoLevelParams, TwoLevelMemory]:
        st = self.servo.init_state(ctx)
        return self._parts(ctx, st.params, st.memory, self.servo.window_rows())  # type: ignore[attr-defined]

    # the Python path (a servo without a kernel): (servo state, params, memory, table)
    def python_init(self, ctx: SimContext) -> Any:
        from armbench.control.kernel import reference_table

        p, m = self._parts(ctx, None, None, 1)
        ref = (
            ctx.ref if ctx.ref is not None else reference_table(ctx.ref_q, ctx.ref_qd, ctx.ref_qdd)
        )
        return (self.servo.init_state(ctx), p, m, ref)

    def python_step(self, state: Any, t: float, y: Measurement, r: Reference) -> np.ndarray:
        servo_state, p, m, ref = state
        rows = np.minimum(np.arange(r.k, r.k + self.increments + 1), ref.shape[0] - 1)
        setpoint(p, m, r.k, ref[rows])
        w = m.window[0]
        sp = Reference(q=w["q"].copy(), qd=w["qd"].copy(), qdd=w["qdd"].copy(), k=r.k)
        return self.servo.step(servo_state, t, y, sp)

    def python_copy(self, state: Any) -> Any:
        from armbench.control.kernel import copy_tree

        return (self.servo.copy_state(state[0]), state[1], copy_tree(state[2]), state[3])

    def setpoints(self, state: Any) -> np.ndarray:
        """The set-points sent so far, one row per servo sample (n columns)."""
        m = state.memory if isinstance(state, KernelState) else state[2]
        return m.setpoints[: int(m.sent[0])].copy()

    def stats(self, state: Any) -> dict[str, Any]:
        inner = self.part(state, "servo") if self.fused else state[0]
        return {"servo": self.servo.stats(inner), "supervisor_period": self.supervisor_period}
