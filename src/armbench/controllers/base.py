"""The one controller interface every armbench controller implements.

A controller object is an immutable *description* (gains, period, estimated model); it is
validated when built. Everything it remembers between samples lives in a state object that
``init_state`` creates and the simulator owns, so that every run is reproducible and
resettable (the Model/Data split of Pinocchio and MuJoCo).

The sampled-data loop calls, every ``Ts`` seconds::

    u = controller.step(state, t, y, r)

with ``y`` the *measurement* (not the true state) and ``r`` the reference at that sample.
``u`` is a length-n array of joint torques [N m] if ``output == "torque"``, of motor
voltages [V] if ``output == "voltage"``; the simulator holds it (zero-order hold) until the
next sample and routes it through the actuator path.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any, ClassVar, Literal

import numpy as np

from ..errors import ValidationError

Output = Literal["torque", "voltage"]


@dataclass
class Measurement:
    """What the controller's sensors report at a sample.

    q: joint positions [rad or m] (quantized, delayed and noisy as the sensors say);
    qd: joint velocities, measured or estimated (backward difference or filter);
    qdd: joint accelerations estimated from the velocity (backward difference).
    """

    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray


@dataclass
class Reference:
    """The reference at one controller sample: desired q, qd, qdd (length n each).

    ``k`` is the sample index into ``SimContext.ref_q`` etc., so that a predictive
    controller can read the reference ahead (``ctx.ref_q[k + 1 : k + N + 1]``).
    """

    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    k: int = 0


@dataclass
class SimContext:
    """What a controller may know about the run when its state is created.

    n: degrees of freedom; Ts: the controller period; q0, qd0: the initial (true) state;
    t: the controller sample times (K,); ref_q, ref_qd, ref_qdd: the reference sampled at
    those times, shape (K, n), padded at the end with the last value for preview.
    """

    n: int
    Ts: float
    q0: np.ndarray
    qd0: np.ndarray
    t: np.ndarray
    ref_q: np.ndarray
    ref_qd: np.ndarray
    ref_qdd: np.ndarray


@dataclass(frozen=True)
class CompiledStep:
    """A controller's step as a numba-compiled function, for the whole-run fast path.

    ``fn(params, state, t, y_q, y_qd, y_qdd, r_q, r_qd, r_qdd, u)`` writes the command for
    this sample into ``u`` (length n, preallocated) and updates the arrays of ``state`` in
    place; it returns nothing. ``params`` is a tuple of arrays and scalars fixed for the run;
    ``state`` a tuple of arrays *shared with the Python run state*, so that after a compiled
    run the Python state is the run's final state (``stats``, ``copy_state`` keep working).
    Flags that change during a run (e.g. "first sample") live in state arrays. The Python
    ``step`` of such a controller calls the same ``fn``: both paths are one code.
    """

    fn: Any
    params: tuple
    state: tuple


class Controller(ABC):
    """Base class: subclasses are frozen dataclasses with fields ``Ts`` and their gains.

    Class attributes:
      name: registry key (``armbench.controllers.get(name)``);
      output: "torque" or "voltage".
    """

    name: ClassVar[str] = ""
    output: ClassVar[Output] = "torque"
    Ts: float

    def init_state(self, ctx: SimContext) -> Any:
        """A fresh state object for a run (default: None, for stateless laws)."""
        return None

    @abstractmethod
    def step(self, state: Any, t: float, y: Measurement, r: Reference) -> np.ndarray:
        """The command for this sample (length-n array); may update ``state`` in place."""

    def compiled_step(self, state: Any) -> CompiledStep | None:
        """The step as a compiled function over ``state`` (see :class:`CompiledStep`), so
        the simulator can run the whole loop in one compiled call; None (the default)
        keeps the per-sample Python path."""
        return None

    def copy_state(self, state: Any) -> Any:
        """An independent copy of a run's state, for branching a run
        (:func:`armbench.simulation.simulate_branches`). Default: a deep copy."""
        import copy

        return copy.deepcopy(state)

    def stats(self, state: Any) -> dict[str, Any]:
        """Per-run figures a controller wants reported (solver status counts...)."""
        return {}


def check_period(Ts: float, field: str = "Ts") -> float:
    Ts = float(Ts)
    if not np.isfinite(Ts) or Ts <= 0:
        raise ValidationError(field, f"must be a positive period in seconds, got {Ts!r}")
    return Ts


def gain_vector(value: Any, n: int | None, field: str, *, allow_zero: bool = False) -> np.ndarray:
    """A per-joint gain as a float array; a scalar is broadcast when ``n`` is given.

    Raises ValidationError naming ``field`` for negative (or zero unless allowed), NaN or
    mis-sized gains.
    """
    arr = np.atleast_1d(np.asarray(value, dtype=float))
    if arr.ndim != 1:
        raise ValidationError(field, f"must be a scalar or a 1-D list, got shape {arr.shape}")
    if n is not None:
        if arr.size == 1:
            arr = np.full(n, arr[0])
        elif arr.size != n:
            raise ValidationError(field, f"must have {n} entries (one per joint), got {arr.size}")
    if not np.all(np.isfinite(arr)):
        raise ValidationError(field, f"must be finite, got {arr.tolist()}")
    bad = arr < 0 if allow_zero else arr <= 0
    if np.any(bad):
        what = "non-negative" if allow_zero else "positive"
        raise ValidationError(field, f"must be {what}, got {arr[bad][0]:g}")
    arr.setflags(write=False)
    return arr
