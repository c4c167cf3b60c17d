"""The one controller interface every armbench controller implements.

A controller object is an immutable *description* (gains, period, estimated model); it is
validated when built. Everything it remembers between samples lives in a state object that
``init_state`` creates and the simulator owns, so that every run is reproducible and
resettable (the Model/Data split of Pinocchio and MuJoCo). Each controller's state is a
dataclass of its own (``PIDState``...) or None for a stateless law.

Every controller is a frozen dataclass deriving from :class:`Controller`, which declares,
once for all, the keyword fields ``Ts`` (the period) and ``output_kind`` (what ``u`` is)
and the read-only ``output``. Gains follow one convention: ``Kp`` (position), ``Ki``
(integral), ``Kd`` (derivative or velocity), upper case, per joint or scalar.

Equality is by value: two controllers are equal when they are of the same class and every
compared field is equal, arrays element by element (numpy's ``==`` would return an array,
so the dataclass default would raise); ``hash`` agrees with it. Subclasses are declared
``@dataclass(frozen=True, eq=False)`` so that they inherit both.

A failure *during* a run (a singular matrix met at some configuration...) raises
:class:`armbench.util.errors.ControlError`; a malformed description raises ValidationError.

The sampled-data loop calls, every ``Ts`` seconds::

    u = controller.step(state, t, y, r)

with ``y`` the *measurement* (not the true state) and ``r`` the reference at that sample.
``u`` is a length-n array of joint torques [N m] if ``output == "torque"``, of motor
voltages [V] if ``output == "voltage"``; the simulator holds it (zero-order hold) until the
next sample and routes it through the actuator path.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from typing import Any, ClassVar, Literal, NamedTuple, cast

import numpy as np

from armbench.control._registry import REGISTRY
from armbench.control.params import param
from armbench.util.errors import ValidationError
from armbench.util.validate import choice

Output = Literal["torque", "voltage"]


@dataclass
class Measurement:
    """What the controller's sensors report at a sample.

    q: joint positions [rad or m] (quantized, delayed and noisy as the sensors say);
    qd: joint velocities, measured or estimated (backward difference or filter);
    qdd: joint accelerations estimated from the velocity (backward difference);
    F: the wrist force sensor's reading [N], the force of the environment on the tool in
    the base frame (:mod:`armbench.sim.force_sensor`); zeros without an environment.
    """

    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    F: np.ndarray = field(default_factory=lambda: np.zeros(3))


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
    those times, shape (K, n), padded at the end with the last value for preview; ref: the
    same as one record table (:func:`armbench.control.kernel.reference_table`), when the
    simulator has built it (else a compiled law builds its own).
    """

    n: int
    Ts: float
    q0: np.ndarray
    qd0: np.ndarray
    t: np.ndarray
    ref_q: np.ndarray
    ref_qd: np.ndarray
    ref_qdd: np.ndarray
    ref: np.ndarray | None = None


@dataclass(frozen=True)
class CompiledStep:
    """A controller's step as a numba-compiled function, for the whole-run fast path.

    ``fn(params, state, k, t, Ts, y, F, ref, u)`` is a kernel of the one signature of
    :mod:`armbench.control.kernel`: it writes the command for this sample into ``u`` and
    updates the arrays of ``state`` in place. ``params`` is fixed for the run; ``state`` (the
    kernel's memory) is *shared with the Python run state*, so that after a compiled run
    the Python state is the run's final state (``stats``, ``copy_state`` keep working).
    Controllers get this from :class:`armbench.control.kernel.KernelController`.
    """

    fn: Any
    params: tuple
    state: tuple


def _output_kind(default: str) -> Any:
    return param(
        default, kw_only=True, kind="other", form="str: torque | voltage",
        text="what the command is: N m or V",
    )  # fmt: skip


@dataclass(frozen=True, eq=False)
class Controller(ABC):
    """Base class: subclasses are frozen dataclasses (``eq=False``, see the module doc)
    with their gains as fields; ``Ts`` and ``output_kind`` are declared here, keyword-only.

    Ts: the controller period [s] (default 1 ms; a wrapper takes its inner controller's).
    output_kind: "torque" [N m] or "voltage" [V], one of the class's ``outputs``; the
    default (and None) is the first of them.

    Class attributes: ``name``, the registry key (``armbench.control.get(name)``);
    ``outputs``, the command kinds the controller can produce.
    """

    name: ClassVar[str] = ""
    outputs: ClassVar[tuple[Output, ...]] = ("torque",)

    # checked here (the period's rule, the class's own outputs), so of kind "other"
    Ts: float = param(1e-3, kw_only=True, kind="other", form="float", unit="s",
                      text="controller period")  # fmt: skip
    output_kind: str | None = _output_kind("torque")

    def __init_subclass__(cls, **kwargs: Any) -> None:
        """Give ``output_kind`` the class's own default, the first of its ``outputs``
        (before ``@dataclass`` reads the fields), so that a voltage-only controller's
        signature, repr and resolved scenario file say "voltage"; and register a class
        that sets its own ``name`` (:func:`armbench.control.get`; a name already taken by
        another class is refused)."""
        super().__init_subclass__(**kwargs)
        own = cls.__dict__.get("__annotations__")
        if own is None:
            own = {}
            cls.__annotations__ = own
        if "output_kind" not in own:
            own["output_kind"] = "str | None"
            cls.output_kind = _output_kind(cls.outputs[0])
        if cls.__dict__.get("name"):  # a class that names itself is a registered controller
            REGISTRY.register(cls.name, cls, field="name")

    def __post_init__(self) -> None:
        from armbench.control.params import validate

        object.__setattr__(self, "Ts", check_period(self.Ts))
        kind = self.outputs[0] if self.output_kind is None else self.output_kind
        object.__setattr__(self, "output_kind", choice("output_kind", kind, self.outputs))
        validate(self)  # every field declared with armbench.control.params.param

    @property
    def output(self) -> Output:
        """What ``step`` returns: "torque" (joint torques [N m]) or "voltage" (motor
        voltages [V])."""
        return cast(Output, self.output_kind)  # checked in __post_init__

    # ------------------------------------------------------------------ value equality
    def __eq__(self, other: object) -> bool:
        if other is self:
            return True
        if other.__class__ is not self.__class__:
            return NotImplemented
        return all(
            _same(getattr(self, f.name), getattr(other, f.name)) for f in fields(self) if f.compare
        )

    def __hash__(self) -> int:
        return hash(
            (type(self).__qualname__,)
            + tuple(_hash_key(getattr(self, f.name)) for f in fields(self) if f.compare)
        )

    # ------------------------------------------------------------------ interface
    def init_state(self, ctx: SimContext) -> Any:
        """A fresh state object for a run (default: None, for stateless laws)."""
        return None

    @abstractmethod
    def step(self, state: Any, t: float, y: Measurement, r: Reference) -> np.ndarray:
        """The command for this sample (length-n array); may update ``state`` in place."""

    def check(self, n: int) -> None:
        """Raise ValidationError naming the field when this controller cannot drive an
        arm of ``n`` joints (a per-joint gain of another length, a model of another arm).

        Called when a Scenario is built, so that such a description is refused before
        the run rather than at its first sample. The default builds a throw-away run
        state for ``n`` joints (:meth:`init_state` on a two-sample context at rest),
        where every controller already checks its per-joint fields (:func:`per_joint`,
        :func:`check_n`); only its ValidationError is passed on (anything else the real
        run will meet and report). A subclass whose ``init_state`` is costly may
        override this with its own checks. A controller passed once for ``n`` is not
        checked again (a batch builds many scenarios around one controller object)."""
        if self.__dict__.get("_checked_for_n") == n:
            return
        ctx = SimContext(
            n=n,
            Ts=self.Ts,
            q0=np.zeros(n),
            qd0=np.zeros(n),
            t=np.arange(2) * self.Ts,
            # with the preview rows a predictive controller may read past the end
            ref_q=np.zeros((2 + 256, n)),
            ref_qd=np.zeros((2 + 256, n)),
            ref_qdd=np.zeros((2 + 256, n)),
        )
        try:
            self.init_state(ctx)
        except ValidationError:
            raise
        except Exception:  # noqa: BLE001 - not a description error: left to the run
            pass
        object.__setattr__(self, "_checked_for_n", n)  # not a field: eq and hash ignore it

    def compiled_step(self, state: Any) -> CompiledStep | None:
        """The step as a compiled function over ``state`` (see :class:`CompiledStep`), so
        the simulator can run the whole loop in one compiled call; None (the default)
        keeps the per-sample Python path."""
        return None

    def copy_state(self, state: Any) -> Any:
        """An independent copy of a run's state, for branching a run
        (:func:`armbench.sim.simulate.simulate_branches`). Default: a deep copy."""
        import copy

        return copy.deepcopy(state)

    def stats(self, state: Any) -> dict[str, Any]:
        """Per-run figures a controller wants reported (solver status counts...)."""
        return {}


def _same(a: Any, b: Any) -> bool:
    """Field equality for :meth:`Controller.__eq__`: arrays by shape and values,
    containers element-wise, everything else by ``==`` (identity where that fails)."""
    if a is b:
        return True
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        a, b = np.asarray(a), np.asarray(b)
        return a.shape == b.shape and bool(np.array_equal(a, b))
    if isinstance(a, tuple | list) and isinstance(b, tuple | list):
        return type(a) is type(b) and len(a) == len(b) and all(map(_same, a, b))
    if isinstance(a, Mapping) and isinstance(b, Mapping):
        return a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    try:
        return bool(a == b)
    except Exception:  # noqa: BLE001 - an object whose == is not a truth value
        return False


def _hash_key(v: Any) -> Any:
    """A hashable stand-in for a field value, equal for values :func:`_same` calls
    equal (arrays by shape and bytes, -0.0 folded onto 0.0; unhashable values are left
    out, which keeps the hash consistent with equality)."""
    if isinstance(v, np.ndarray):
        a = np.ascontiguousarray(v)
        if a.dtype.kind == "f":
            a = a + 0.0  # -0.0 == 0.0 but their bytes differ
        return (a.shape, a.dtype.str, a.tobytes())
    if isinstance(v, tuple | list):
        return tuple(_hash_key(x) for x in v)
    if isinstance(v, Mapping):
        return tuple(sorted((str(k), _hash_key(x)) for k, x in v.items()))
    try:
        hash(v)
    except TypeError:
        return type(v).__qualname__
    return v


# --------------------------------------------------------------------------- validation helpers
# (shared by every controller module)


def check_period(Ts: float, field: str = "Ts") -> float:
    """``Ts`` as a positive finite float, else ValidationError naming ``field``."""
    try:
        Ts = float(Ts)
    except (TypeError, ValueError):
        raise ValidationError(field, f"must be a period in seconds, got {Ts!r}") from None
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


def output_kind(value: Any) -> str:
    """``value`` if it is "torque" or "voltage", else ValidationError naming output_kind."""
    return choice("output_kind", value, ("torque", "voltage"))


def per_joint(arr: np.ndarray, n: int, field: str) -> np.ndarray:
    """A validated gain vector (from :func:`gain_vector`) broadcast to ``n`` joints."""
    if arr.size == n:
        return arr
    if arr.size == 1:
        out = np.full(n, float(arr[0]))
        out.setflags(write=False)
        return out
    raise ValidationError(field, f"must have {n} entries (one per joint), got {arr.size}")


def check_model(model: Any, field: str = "model") -> Any:
    """``model`` if it is an armbench Robot, else ValidationError naming ``field``."""
    from armbench.model.robot import Robot

    if not isinstance(model, Robot):
        raise ValidationError(
            field, f"must be an armbench Robot (the controller's model), got {type(model)!r}"
        )
    return model


def check_n(ctx: SimContext, n: int, who: str) -> None:
    """ValidationError unless the run has ``n`` joints."""
    if ctx.n != n:
        raise ValidationError("model", f"{who} has {n} joints, the simulated robot has {ctx.n}")


def _bound(value: Any, field: str) -> np.ndarray | None:
    if value is None:
        return None
    arr = np.atleast_1d(np.asarray(value, dtype=float))
    if arr.ndim != 1 or np.any(np.isnan(arr)):
        raise ValidationError(field, f"must be a number or a 1-D list of numbers, got {value!r}")
    arr.setflags(write=False)
    return arr


def output_limits(
    u_min: Any, u_max: Any, model: Any, output: str
) -> tuple[np.ndarray | None, np.ndarray | None]:
    """Validated command limits. Missing ones come from the model when one is given:
    ``+-V_max`` of each motor for voltage output; for torque output the actuator's
    ``N Kt I_max`` where the joint has a motor, else the link's ``tau_max``."""
    lo, hi = _bound(u_min, "u_min"), _bound(u_max, "u_max")
    if model is not None and (lo is None or hi is None):
        if output == "voltage":
            if not model.has_motors:
                raise ValidationError(
                    "model", f"voltage output needs a motor on every joint of {model.name}"
                )
            lim = np.array([a.motor.V_max for a in model.actuators])
        else:
            lim = np.array(
                [lk.tau_max if lk.actuator is None else lk.actuator.tau_max for lk in model.links]
            )
        lim.setflags(write=False)
        lo = -lim if lo is None else lo
        hi = lim if hi is None else hi
    if lo is not None and hi is not None:
        if not (lo.size == hi.size or lo.size == 1 or hi.size == 1):
            raise ValidationError("u_max", f"u_min has {lo.size} entries, u_max {hi.size}")
        if np.any(np.broadcast_to(lo, np.broadcast_shapes(lo.shape, hi.shape)) >= hi):
            raise ValidationError(
                "u_max", f"must be > u_min everywhere, got u_min {lo.tolist()}, u_max {hi.tolist()}"
            )
    if lo is None and hi is not None:
        lo = np.full(hi.shape, -np.inf)
    if hi is None and lo is not None:
        hi = np.full(lo.shape, np.inf)
    return lo, hi


# --------------------------------------------------------------------------- the model's joints


class JointTerms(NamedTuple):
    """The per-joint constants of a Robot's joint terms (:mod:`armbench.model.terms`), as arrays
    of length n, for a model-based controller's feed-forward: reduction ``N``, motor
    ``Kt`` [N m/A], ``Ke`` [V s/rad], ``R`` [ohm], rotor friction ``Bm`` [N m s/rad],
    joint friction ``Fv``, ``Fc_pos``, ``Fc_neg`` and ``inv_vc = 1 / coulomb_velocity``.
    A joint without a motor has N = Bm = 0 (no rotor terms) and NaN motor constants (an
    inverse actuator model on it is an error that shows)."""

    N: np.ndarray
    Kt: np.ndarray
    Ke: np.ndarray
    R: np.ndarray
    Bm: np.ndarray
    Fv: np.ndarray
    Fc_pos: np.ndarray
    Fc_neg: np.ndarray
    inv_vc: np.ndarray


def joint_terms(robot: Any) -> JointTerms:
    """The :class:`JointTerms` of ``robot`` (an armbench Robot)."""
    acts = robot.actuators
    nan = float("nan")

    def col(f: Any, absent: float) -> np.ndarray:
        return np.array([absent if a is None else f(a) for a in acts], dtype=float)

    return JointTerms(
        N=col(lambda a: a.ratio, 0.0),
        Kt=col(lambda a: a.motor.Kt, nan),
        Ke=col(lambda a: a.motor.Ke, nan),
        R=col(lambda a: a.motor.R, nan),
        Bm=col(lambda a: a.motor.Bm, 0.0),
        Fv=np.array(robot.Fv, dtype=float),
        Fc_pos=np.array(robot.Fc_pos, dtype=float),
        Fc_neg=np.array(robot.Fc_neg, dtype=float),
        inv_vc=np.full(robot.n, 1.0 / robot.coulomb_velocity),
    )
