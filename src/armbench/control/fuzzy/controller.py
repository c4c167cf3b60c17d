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

Evaluation at 1 kHz: by default the controller looks up a precomputed control surface
(``grid`` points per input, :func:`armbench.control.fuzzy.cached_surface`) by multilinear
interpolation, what embedded fuzzy controllers do; ``exact=True`` runs the exact inference
every sample, compiled (a few microseconds per joint for Table 4; the Python engine takes
tens to a hundred). The surface's worst error against exact inference is
:meth:`FuzzyController.surface_error` (docs/fuzzy-scorbot.md).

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

Compiled step: the controller is a :class:`~armbench.control.kernel.KernelController`;
its kernel :func:`fuzzy_step` is both paths of every configuration (the Python ``step`` calls
it too). Its rule output is the surface lookup (:func:`surface_output`,
:func:`armbench.control.fuzzy.surface.interpolate`) or, with ``exact=True``, the Mamdani
inference compiled (:func:`exact_output`, bound in by :func:`armbench.util.jit.bind`;
:mod:`armbench.control.fuzzy.compiled`: the rule bases packed into arrays once per run),
equal to the Python engine (:meth:`MamdaniSystem.evaluate`, the reference) to round-off.
Gravity compensation takes g(q) from the compiled recursive Newton-Euler
:func:`armbench.model.chain.rnea` (qd = qdd = 0). An input no rule covers gives a NaN
command, which the loop reports.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, ClassVar, NamedTuple

import numpy as np

from armbench.control import params
from armbench.control.base import (
    JointTerms,
    Output,
    SimContext,
    joint_terms,
)
from armbench.control.fuzzy import MamdaniSystem, cached_surface, preset
from armbench.control.fuzzy.compiled import MamdaniScratch, MamdaniTables, infer, pack, scratch
from armbench.control.fuzzy.surface import interpolate
from armbench.control.kernel import KernelController
from armbench.control.params import param
from armbench.model import terms
from armbench.model.chain import CHAIN, RNEAWork, chain, gravity_a0, rnea
from armbench.model.robot import Robot
from armbench.util.errors import ValidationError
from armbench.util.jit import bind, njit

__all__ = [
    "FuzzyController",
    "FuzzyMemory",
    "FuzzyParams",
    "SurfaceTable",
    "exact_output",
    "fuzzy_step",
    "surface_output",
]

# the inputs a rule base may take, in this order (the first k of them)
INPUTS = ("error", "error rate", "error acceleration")


class SurfaceTable(NamedTuple):
    """The joints' control surfaces for :func:`~armbench.control.fuzzy.surface.interpolate`
    (a placeholder with ``exact=True``)."""

    values: np.ndarray  # (n, G^k) node values, C order
    lo: np.ndarray  # (n, k) first node per input
    step: np.ndarray  # (n, k) node spacing
    G: int  # nodes per input


class FuzzyParams(NamedTuple):
    """Per-run constants of :func:`fuzzy_step`."""

    n_inputs: int  # k: the rule inputs are the first k of (e, e', e'')
    input_gain: np.ndarray  # (n, k)
    incremental: bool  # the rule output is the voltage's rate
    rate: float  # Ts * output_gain
    gravity: bool  # add the gravity + friction voltage
    u_lo: np.ndarray  # (n,) command limits [V]
    u_hi: np.ndarray
    surface: SurfaceTable
    rules: MamdaniTables
    joints: JointTerms  # the model's (zeros without gravity compensation)
    chain: np.ndarray  # the model's chain records (armbench.model.chain.CHAIN)
    a0: np.ndarray  # gravity as a base acceleration


class FuzzyMemory(NamedTuple):
    """What :func:`fuzzy_step` updates: the incremental form's voltage, the last sample's
    scaled rule inputs and gravity torque, and scratch memory."""

    acc: np.ndarray  # (n,) [V]
    x: np.ndarray  # (n, k)
    g: np.ndarray  # (n,) [N m]
    work: RNEAWork
    frac: np.ndarray  # (k,) interpolation scratch
    infer: MamdaniScratch


@njit
def surface_output(p, m, x, u):  # pragma: no cover - numba
    """The rule outputs u[j] at the scaled inputs x[j]: the surfaces, interpolated."""
    sf = p.surface
    interpolate(sf.values, sf.lo, sf.step, sf.G, p.n_inputs, x, u, m.frac)


@njit
def exact_output(p, m, x, u):  # pragma: no cover - numba
    """The rule outputs u[j] at the scaled inputs x[j]: the Mamdani inference, compiled."""
    infer(p.rules, m.infer, x, u)


# fuzzy_step's rule output; exact=True binds exact_output instead (util.jit.bind), so a run
# compiles only the evaluation it uses (the inference adds ~25 s to a first compile)
rule_output = surface_output


@njit
def fuzzy_step(p, m, k, t, Ts, y, F, ref, u):  # pragma: no cover - numba
    """One sample for every joint: the scaled inputs x[j] = (e, e', e'')[:k] * input_gain[j],
    the rule output (:func:`surface_output`, or :func:`exact_output` bound in its place),
    the incremental form's clamped integration, the gravity feed-forward through the
    inverse actuator model, the limits."""
    r = ref[0]
    if p.gravity:
        w = m.work
        rnea(p.chain, p.a0, w, y.q, w.zero, w.zero, 1.0, m.g)
    x, gain, nk = m.x, p.input_gain, p.n_inputs
    for j in range(u.size):
        x[j, 0] = (r[j].q - y[j].q) * gain[j, 0]
        if nk > 1:
            x[j, 1] = (r[j].qd - y[j].qd) * gain[j, 1]
        if nk > 2:
            x[j, 2] = (r[j].qdd - y[j].qdd) * gain[j, 2]
    rule_output(p, m, x, u)
    jt, acc, g = p.joints, m.acc, m.g
    for j in range(u.size):
        v = u[j]
        if p.incremental:
            v = terms.clip(acc[j] + p.rate * v, p.u_lo[j], p.u_hi[j])  # clamping anti-windup
            acc[j] = v
        if p.gravity:
            qd = y[j].qd
            tau = g[j] + terms.friction(r[j].qd, jt.Fv[j], jt.Fc_pos[j], jt.Fc_neg[j], jt.inv_vc[j])
            tau += terms.rotor_damping(qd, jt.N[j], jt.Bm[j])  # the rotor friction, once
            v += terms.voltage_for_torque(tau, qd, jt.N[j], jt.Kt[j], jt.Ke[j], jt.R[j])
        u[j] = terms.clip(v, p.u_lo[j], p.u_hi[j])


def _system(value: Any, field_: str) -> MamdaniSystem:
    if isinstance(value, MamdaniSystem):
        return value
    if isinstance(value, Mapping):
        return MamdaniSystem.from_spec(value, field_)
    raise ValidationError(
        field_, f"must be a MamdaniSystem or its description (a table), got {type(value)!r}"
    )


@dataclass(frozen=True, eq=False)
class FuzzyController(KernelController):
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

    rule_base: str | MamdaniSystem | Mapping[str, Any] | Sequence[Any] = param(
        "scorbot-table4", kind="other", form="str, system or list",
        text="a preset name, one rule base for every joint, or one per joint",
    )  # fmt: skip
    grid: int = param(
        41, kind="integer", text="control-surface points per input (odd keeps 0 on a node)",
        lo=3.0,
    )  # fmt: skip
    exact: bool = param(False, kind="flag", text="run the exact inference instead of the surface")
    form: str = param(
        "positional", kind="choice", choices=("positional", "incremental"),
        text="the rule output is the voltage, or its rate of change",
    )  # fmt: skip
    output_gain: float = param(
        1.0, kind="number", unit="1/s", text="rate gain of the incremental form", lo=0.0,
        strict=True,
    )  # fmt: skip
    input_gain: Sequence[float] | Sequence[Sequence[float]] | None = param(
        None, kind="other", optional=True, form="list, or rows per joint",
        text="factors on (e, e', e'') before the universes (none: 1)",
    )  # fmt: skip
    gravity_compensation: bool = param(
        False, kind="flag", text="add the gravity and friction voltage of the model"
    )
    model: Robot | None = params.model(
        optional=True, text="the controller's model (gravity compensation; its V_max limits u)"
    )

    name: ClassVar[str] = "fuzzy"
    summary: ClassVar[str] = (
        "Mamdani fuzzy controller per joint, from a rule base (the SCORBOT paper's Table 4)."
    )
    outputs: ClassVar[tuple[Output, ...]] = ("voltage",)
    kernel: ClassVar[Any] = fuzzy_step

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
        object.__setattr__(self, "input_gain", self._check_input_gain(k))
        if self.model is not None:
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
    def kernel_fn(self) -> Any:
        """:func:`fuzzy_step`, with the compiled inference as its rule output if ``exact``."""
        return bind(fuzzy_step, rule_output=exact_output) if self.exact else fuzzy_step

    def kernel_init(self, ctx: SimContext) -> tuple[FuzzyParams, FuzzyMemory]:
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
        if self.exact:  # the surface is not used: a placeholder
            z = np.zeros((n, k))
            surface = SurfaceTable(np.zeros((n, 1)), z, np.ones((n, k)), int(self.grid))
        else:
            surfs = self.surfaces(n)
            surface = SurfaceTable(
                values=np.ascontiguousarray(np.stack([s.values.ravel() for s in surfs])),
                lo=np.array([[g[0] for g in s.grids] for s in surfs]),
                step=np.array([[g[1] - g[0] for g in s.grids] for s in surfs]),
                G=int(self.grid),
            )
        rules = pack(systems)  # small: built in either mode
        if self.gravity_compensation:
            model_terms = joint_terms(self.model)
            jt = JointTerms(*(np.ascontiguousarray(a, dtype=float) for a in model_terms))
            links, a0 = chain(self.model), gravity_a0(self.model)
        else:
            jt = JointTerms(*(np.zeros(n) for _ in JointTerms._fields))
            links, a0 = np.zeros(n, CHAIN), np.zeros(6)
            links.setflags(write=False)  # as chain()'s: one compiled type
        params = FuzzyParams(
            n_inputs=k,
            input_gain=np.ascontiguousarray(gain),
            incremental=self.form == "incremental",
            rate=self.Ts * self.output_gain,
            gravity=bool(self.gravity_compensation),
            u_lo=ulo,
            u_hi=uhi,
            surface=surface,
            rules=rules,
            joints=jt,
            chain=links,
            a0=a0,
        )
        memory = FuzzyMemory(
            acc=np.zeros(n), x=np.zeros((n, k)), g=np.zeros(n), work=RNEAWork.alloc(n),
            frac=np.zeros(k), infer=scratch(rules),
        )  # fmt: skip
        return params, memory
