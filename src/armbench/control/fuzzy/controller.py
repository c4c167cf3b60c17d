"""Mamdani fuzzy control per joint, with any rule base (SCORBOT paper Sec. 3.3 by default).

Each joint has its own Mamdani system (:class:`armbench.control.fuzzy.MamdaniSystem`) whose inputs
are, in order, the first k (1 to 3) of: the error e = q_ref - q, its rate e' = qd_ref - qd
and its second derivative e'' = qdd_ref - qdd (the measured acceleration is the
simulator's backward difference of the velocity), each times ``input_gain``; the output
is the motor voltage. ``rule_base`` is a preset name of :mod:`armbench.control.fuzzy.presets`
(default ``"scorbot-table4"``: the three SCORBOT-ER V plus controllers of Table 4), one
system (or its plain-data description, :meth:`MamdaniSystem.from_spec`) shared by every
joint, or a sequence of them, one per joint. Inputs beyond a universe are clipped to it.

The command is limited to each system's output universe, and to the model's ``+-V_max``
where a model with motors is given (for Table 4 both are +-19.1 V).

Evaluation at 1 kHz: the exact engine costs tens of microseconds per joint, so by default
the controller looks up a precomputed control surface (``grid`` points per input,
:func:`armbench.control.fuzzy.cached_surface`) by multilinear interpolation, what embedded fuzzy
controllers do; ``exact=True`` runs the exact inference every sample. The surface's worst
error against exact inference is :meth:`FuzzyController.surface_error`
(docs/fuzzy-scorbot.md).

Forms: ``"positional"`` (the rule output is the voltage) or ``"incremental"`` (the rule
output times ``output_gain`` [1/s] is the voltage's rate of change,
``u(k) = sat(u(k-1) + Ts output_gain F(e, e', e''))``, clamped at the limits: anti-windup).
With inputs e, e', e'' the incremental form is a fuzzy PID (e acts as the integral term, e'
as the proportional and e'' as the derivative one, as in the velocity form of the paper's
Eq. 11).

Optional ``gravity_compensation``: add the voltage that holds the model's gravity torque
g(q), its joint friction at the reference speed and its rotor friction at the measured
speed through the inverse actuator model
(:func:`armbench.model.terms.voltage_for_torque` of ``g(q) + friction(qd_ref) +
rotor_damping(qd)`` at the measured speed; the inverse is electrical only, so the rotor
friction is added here, once), as the predictive controller does (MPC+G); the paper's
fuzzy controller has none, so the default is off.

Compiled step: the surface lookup is one numba kernel (:meth:`FuzzyController.compiled_step`)
that the Python ``step`` calls too; gravity compensation takes g(q) from the compiled
recursive Newton-Euler :func:`armbench.model.chain.rnea` (qd = qdd = 0) inside it. With
``exact=True`` (the engine is Python) ``compiled_step`` is None and the run takes the
per-sample Python path.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

from armbench.control.base import (
    CompiledStep,
    Controller,
    Measurement,
    Output,
    Reference,
    SimContext,
    check_model,
    choice,
    joint_terms,
)
from armbench.control.fuzzy import MamdaniSystem, cached_surface, preset
from armbench.control.fuzzy.surface import interpolate
from armbench.control.kernel import MEASUREMENT, REFERENCE
from armbench.model import terms
from armbench.model.chain import RNEAWork, chain, gravity_a0, rnea
from armbench.util.errors import ValidationError
from armbench.util.jit import njit

# the inputs a rule base may take, in this order (the first k of them)
INPUTS = ("error", "error rate", "error acceleration")


@njit
def _inputs(p, st, y_q, y_qd, y_qdd, r_q, r_qd, r_qdd):  # pragma: no cover - numba
    """The scaled rule inputs x[j] = (e, e', e'')[:k] * input_gain[j] into ``st[1]``."""
    gain, k = p[5], p[4]
    x = st[1]
    for j in range(x.shape[0]):
        x[j, 0] = (r_q[j] - y_q[j]) * gain[j, 0]
        if k > 1:
            x[j, 1] = (r_qd[j] - y_qd[j]) * gain[j, 1]
        if k > 2:
            x[j, 2] = (r_qdd[j] - y_qdd[j]) * gain[j, 2]


@njit
def _finish(p, st, y_qd, r_qd, u):  # pragma: no cover - numba
    """From the rule outputs in ``u`` to the command: the incremental form's clamped
    integration, the gravity feed-forward through the inverse actuator model, the limits."""
    incremental, kTs, gravity, ulo, uhi = p[6], p[7], p[8], p[9], p[10]
    N, Kt, Ke, R, Bm, Fv, Fcp, Fcn, ivc = p[11:20]
    acc, g = st[0], st[2]
    for j in range(u.shape[0]):
        v = u[j]
        if incremental:
            v = terms.clip(acc[j] + kTs * v, ulo[j], uhi[j])  # clamping anti-windup
            acc[j] = v
        if gravity:
            tau = g[j] + terms.friction(r_qd[j], Fv[j], Fcp[j], Fcn[j], ivc[j])
            tau += terms.rotor_damping(y_qd[j], N[j], Bm[j])  # the rotor friction, once
            v += terms.voltage_for_torque(tau, y_qd[j], N[j], Kt[j], Ke[j], R[j])
        u[j] = terms.clip(v, ulo[j], uhi[j])


@njit
def _surface_step(p, st, k, t, Ts, y, F, ref, u):  # pragma: no cover
    """One sample of the surface controller for every joint (the CompiledStep fn).

    p = (values (n, G^k), lo (n, k), step (n, k), G, k, input_gain (n, k), incremental,
    Ts * output_gain, gravity, u_lo (n,), u_hi (n,), N, Kt, Ke, R, Bm, Fv, Fc_pos, Fc_neg,
    inv_vc (n,) each); st = (acc (n,), x (n, k), g (n,))."""
    r = ref[0]
    _inputs(p, st, y.q, y.qd, y.qdd, r.q, r.qd, r.qdd)
    interpolate(p[0], p[1], p[2], p[3], p[4], st[1], u)
    _finish(p, st, y.qd, r.qd, u)


@njit
def _surface_step_g(p, st, k, t, Ts, y, F, ref, u):  # pragma: no cover
    """:func:`_surface_step` with gravity compensation: p has the model's
    :func:`~armbench.model.chain.chain` records and gravity :func:`~armbench.model.chain.gravity_a0`
    last, st an :class:`~armbench.model.chain.RNEAWork` last;
    g(q) = rnea(q, 0, 0) into st[2] first."""
    work = st[3]
    rnea(p[20], p[21], work, y.q, work.zero, work.zero, 1.0, st[2])
    _surface_step(p, st, k, t, Ts, y, F, ref, u)


@dataclass
class FuzzyState:
    """The run state: ``acc`` the incremental form's voltage [V] (n,), ``x`` the scaled rule
    inputs of the last sample (n, k), ``g`` the gravity torque of the last sample [N m] (n,)
    (gravity compensation), ``params`` the run's constant kernel parameters, ``systems``
    the joints' systems and ``work`` the RNEA scratch (gravity compensation, else None)."""

    acc: np.ndarray
    x: np.ndarray
    g: np.ndarray
    params: tuple = field(repr=False)
    systems: tuple[MamdaniSystem, ...] = field(repr=False)
    work: RNEAWork | None = field(default=None, repr=False)

    @property
    def records(self) -> tuple[np.ndarray, np.ndarray]:
        """The Python step's measurement and reference records (the kernel's layout)."""
        n = self.acc.shape[0]
        return np.zeros(n, MEASUREMENT), np.zeros((1, n), REFERENCE)

    @property
    def arrays(self) -> tuple[Any, ...]:
        """What the compiled step updates: (acc, x, g) and, with gravity, the RNEA work."""
        base = (self.acc, self.x, self.g)
        return base if self.work is None else (*base, self.work)


def _system(value: Any, field_: str) -> MamdaniSystem:
    if isinstance(value, MamdaniSystem):
        return value
    if isinstance(value, Mapping):
        return MamdaniSystem.from_spec(value, field_)
    raise ValidationError(
        field_, f"must be a MamdaniSystem or its description (a table), got {type(value)!r}"
    )


@dataclass(frozen=True, eq=False)
class FuzzyController(Controller):
    """Per-joint Mamdani voltage controller (module doc).

    rule_base: a preset name (``armbench.control.fuzzy.PRESETS``), one system or description shared
    by every joint, or one per joint; grid: surface points per input (odd keeps the zero on
    a node); exact: run exact inference instead of the surface; form: "positional" or
    "incremental"; output_gain [1/s]: the incremental form's rate gain; input_gain: factors
    on (e, e', e'') applied before the universes, k values for every joint or n rows of k
    (1 = as the rule base says; 2 halves a universe, i.e. doubles that input's gain);
    gravity_compensation: add the inverse-actuator gravity + friction voltage of ``model``;
    model: the controller's Robot (needed for gravity compensation; its ``V_max`` also
    limits the command)."""

    rule_base: Any = "scorbot-table4"
    grid: int = 41
    exact: bool = False
    form: str = "positional"
    output_gain: float = 1.0
    input_gain: Any = None
    gravity_compensation: bool = False
    model: Any = field(default=None, repr=False, compare=False)

    name: ClassVar[str] = "fuzzy"
    outputs: ClassVar[tuple[Output, ...]] = ("voltage",)

    def __post_init__(self) -> None:
        super().__post_init__()
        rb = self.rule_base
        if isinstance(rb, str):
            systems, shared = preset(rb, "rule_base"), False
        elif isinstance(rb, MamdaniSystem | Mapping):
            systems, shared = (_system(rb, "rule_base"),), True
        elif isinstance(rb, Sequence) and rb:
            systems = tuple(_system(s, f"rule_base[{i}]") for i, s in enumerate(rb))
            shared = False
            object.__setattr__(self, "rule_base", systems)
        else:
            raise ValidationError(
                "rule_base",
                "must be a preset name, a MamdaniSystem (or its description) or a non-empty "
                f"sequence of them, got {rb!r}",
            )
        if shared:
            object.__setattr__(self, "rule_base", systems[0])
        k = len(systems[0].inputs)
        if not 1 <= k <= len(INPUTS) or any(len(s.inputs) != k for s in systems):
            raise ValidationError(
                "rule_base",
                f"every joint's system must take the same 1 to 3 inputs ({', '.join(INPUTS)}), "
                f"got {[len(s.inputs) for s in systems]}",
            )
        object.__setattr__(self, "_systems", systems)
        object.__setattr__(self, "_shared", shared)
        if isinstance(self.grid, bool) or not isinstance(self.grid, int) or self.grid < 3:
            raise ValidationError("grid", f"must be an integer >= 3, got {self.grid!r}")
        choice("form", self.form, ("positional", "incremental"))
        try:
            kg = float(self.output_gain)
        except (TypeError, ValueError):
            kg = math.nan
        if not (math.isfinite(kg) and kg > 0):
            raise ValidationError("output_gain", f"must be positive, got {self.output_gain!r}")
        object.__setattr__(self, "output_gain", kg)
        object.__setattr__(self, "input_gain", self._check_input_gain(k))
        if self.model is not None:
            check_model(self.model)
            if not self.model.has_motors:
                raise ValidationError(
                    "model",
                    f"a voltage controller needs motors on every joint of {self.model.name}",
                )
            if not shared and len(systems) != self.model.n:
                raise ValidationError(
                    "rule_base", f"has {len(systems)} systems, the model {self.model.n} joints"
                )
        if self.gravity_compensation and self.model is None:
            raise ValidationError("model", "gravity_compensation needs the controller's model")

    def _check_input_gain(self, k: int) -> tuple[Any, ...]:
        """``input_gain`` as a tuple: k factors (every joint) or n rows of k."""
        g = self.input_gain
        if g is None:
            return (1.0,) * k
        try:
            a = np.array(g, dtype=float)
        except (TypeError, ValueError):
            a = np.array([math.nan])
        n = None if self._shared else len(self._systems)
        ok_shape = a.shape == (k,) or (a.ndim == 2 and a.shape[1] == k and n in (None, a.shape[0]))
        if not ok_shape or not np.all(np.isfinite(a)) or np.any(a <= 0):
            rows = "" if n is None else f" or {n} rows of {k}"
            raise ValidationError(
                "input_gain", f"must be {k} positive factors{rows}, got {self.input_gain!r}"
            )
        return tuple(a.tolist()) if a.ndim == 1 else tuple(tuple(r) for r in a.tolist())

    # ------------------------------------------------------------------ systems
    def systems(self, n: int | None = None) -> tuple[MamdaniSystem, ...]:
        """One system per joint (a shared system repeated ``n`` times; without ``n`` once)."""
        s: tuple[MamdaniSystem, ...] = self._systems  # type: ignore[attr-defined]
        if self._shared and n is not None:  # type: ignore[attr-defined]
            return s * n
        if n is not None and len(s) != n:
            raise ValidationError(
                "rule_base", f"has {len(s)} systems (one per joint), the robot {n} joints"
            )
        return s

    def surfaces(self, n: int | None = None) -> tuple[Any, ...]:
        """The joints' control surfaces (:func:`armbench.control.fuzzy.cached_surface`), tabulated
        now if this machine has not yet (a study calls it once before forking workers)."""
        return tuple(cached_surface(s, self.grid) for s in self.systems(n))

    def surface_error(self, samples: int = 5000) -> list[float]:
        """Worst |surface - exact| per system over random inputs [V]."""
        return [s.max_error(samples=samples) for s in self.surfaces()]

    # ------------------------------------------------------------------ run
    def init_state(self, ctx: SimContext) -> FuzzyState:
        n = ctx.n
        systems = self.systems(n)
        k = len(systems[0].inputs)
        if self.model is not None and self.model.n != n:
            raise ValidationError("model", f"has {self.model.n} joints, the robot {n}")
        gain = np.array(self.input_gain, dtype=float)
        if gain.ndim == 1:
            gain = np.tile(gain, (n, 1))
        elif gain.shape[0] != n:
            raise ValidationError("input_gain", f"has {gain.shape[0]} rows, the robot {n} joints")
        ulo = np.array([s.output.universe[0] for s in systems])
        uhi = np.array([s.output.universe[1] for s in systems])
        if self.model is not None:
            vmax = np.array([a.motor.V_max for a in self.model.actuators])
            ulo, uhi = np.maximum(ulo, -vmax), np.minimum(uhi, vmax)
        if self.exact:
            values, lo, step = np.zeros((n, 1)), np.zeros((n, k)), np.ones((n, k))
        else:
            surfs = self.surfaces(n)
            values = np.ascontiguousarray(np.stack([s.values.ravel() for s in surfs]))
            lo = np.array([[g[0] for g in s.grids] for s in surfs])
            step = np.array([[g[1] - g[0] for g in s.grids] for s in surfs])
        work = None
        if self.gravity_compensation:
            jt = joint_terms(self.model)
            ff: tuple[Any, ...] = tuple(np.ascontiguousarray(a, dtype=float) for a in jt)
            ff += (chain(self.model), gravity_a0(self.model))
            work = RNEAWork.alloc(n)
        else:
            ff = tuple(np.zeros(n) for _ in range(9))
        params = (
            values,
            lo,
            step,
            int(self.grid),
            int(k),
            gain,
            self.form == "incremental",
            self.Ts * self.output_gain,
            bool(self.gravity_compensation),
            ulo,
            uhi,
            *ff,
        )
        zeros = np.zeros(n), np.zeros((n, k)), np.zeros(n)
        return FuzzyState(*zeros, params, systems, work)

    def step(self, state: FuzzyState, t: float, y: Measurement, r: Reference) -> np.ndarray:
        u = np.empty(state.acc.shape[0])
        p, st = state.params, state.arrays
        if self.exact:
            if state.work is not None:  # g(q), the same compiled RNEA as the surface path
                w = state.work
                rnea(
                    p[20], p[21], w, np.ascontiguousarray(y.q, float), w.zero, w.zero, 1.0, state.g
                )
            _inputs(p, st, y.q, y.qd, y.qdd, r.q, r.qd, r.qdd)
            for j, s in enumerate(state.systems):
                u[j] = s.evaluate(state.x[j])
            _finish(p, st, y.qd, r.qd, u)
        else:
            fn = _surface_step if state.work is None else _surface_step_g
            yk, rk = state.records
            yk["q"], yk["qd"], yk["qdd"] = y.q, y.qd, y.qdd
            rk[0]["q"], rk[0]["qd"], rk[0]["qdd"] = r.q, r.qd, r.qdd
            fn(p, st, r.k, t, self.Ts, yk, y.F, rk, u)
        return u

    def compiled_step(self, state: FuzzyState) -> CompiledStep | None:
        """The surface lookup (with the compiled gravity term when compensating) as one
        compiled step; None with ``exact`` (the engine is Python)."""
        if self.exact:
            return None
        fn = _surface_step if state.work is None else _surface_step_g
        return CompiledStep(fn, state.params, state.arrays)

    def copy_state(self, state: FuzzyState) -> FuzzyState:
        work = None if state.work is None else RNEAWork(*(a.copy() for a in state.work))
        acc, x, g = state.acc.copy(), state.x.copy(), state.g.copy()
        return FuzzyState(acc, x, g, state.params, state.systems, work)
