"""The rule-based supervisor: per joint and per sample, a rule base chooses which of two
controllers drives the joint.

Source: the thesis on model reference adaptive control of the Stanford manipulator with a
rule-based supervisor, chapter 5 (section 5.3, Fig. 5.1, the
rules and constants; section 5.2, the facts they encode). The thesis chooses between
control 1 (the 11-parameter MRAC, robust to discontinuities, power failures and grasps,
best on rapidly varying coupling) and control 2 (the 3-parameter MRAC, fastest to
converge, the default). Here the two are any controllers of the library with the same
period and output: ``robust`` (the thesis' control 1) and ``default`` (control 2).

Rules, per joint i, evaluated at every sample k in the priority order 1..5 (rule-ordering
conflict resolution: the first rule whose premise holds decides)::

    Rule 1  the choice was switched less than m1 samples ago     -> keep it
    Rule 2  a discontinuity of the reference acceleration in
            the last m2 samples                                  -> robust (control 1)
    Rule 3  the applied input was zero (u_i = 0) in the last
            m3 samples                                           -> robust (control 1)
    Rule 4  s*(k) > s0 and |q*(k)| < q0 (or Rule 4 fired in the
            last m5 samples)                                     -> robust (control 1)
    Rule 5  otherwise                                            -> default (control 2)

with the thesis' constants q0 = 3.80, s0 = 1.80, m1 = 5, m2 = 18, m3 = 12, m4 = 3,
m5 = 3. Rules 2 and 3 are printed as "control(l) = control 1 for l = k+1 .. k+m": the
premise seen at sample k decides the next m samples, which is what "in the last m
samples" means above (the sample itself is not affected).

What the extraction loses, and the choices made here (documented, each a field):

* Rule 2's premise is garbled (``q_di(k + x) != ...``); the text says "Rule 2 is fired
  when there is a discontinuity in acceleration": premise
  ``|qr''(k) - qr''(k-1)| > accel_jump`` (default 1 rad/s^2 or m/s^2 per sample, far above
  what a smooth reference changes in 2.5 ms).
* Rule 3's ``u_i(k) = 0`` is the input the plant received. A power failure zeroes the
  drive without telling the controller, so the supervisor infers it: it runs its own
  per-joint monitor, model 2 identified by RLS (``q'(k) = a q'(k-1) + b0 u(k-1) + h``,
  forgetting ``lam``), and declares the input of the last sample zero when the measured
  velocity agrees with the zero-input prediction much better than with the prediction
  under the command sent (``|eps_0| < 0.5 |eps_u|``) on every joint whose command's
  predicted effect ``|b0 u|`` stands out of the monitor's noise (``> fail_sigma`` times
  the running RMS of its prediction errors), at least one: a power failure is
  drive-wide, so one joint alone (a coupling jump can mimic a zero input) is not
  enough. A command that was itself zero is not a failure (every MRAC sends zero at
  its first sample, before it has estimated its joint's gravity term). The detection
  needs the monitor converged: it is off for the first m3 samples.
* Rule 4: ``q*(k) = q'(k) - a q'(k-1) - b0 u(k-1)`` (the thesis' expression one sample
  back, so that it is measured): the part of the velocity change that the joint's own
  input and velocity do not explain, i.e. coupling and gravity, in rad/s (m/s).
  ``s_i(k)`` is lost in the extraction; here ``s_i(k) = |q*_i(k)|`` and
  ``s*(k) = s_i(k) / max(s_i(k - m4), s_floor)``: the coupling disturbance grew by more
  than s0 over m4 samples ("tracking of rapidly varying coupling inertia terms"), while
  still smaller than q0 (larger jumps are impacts and failures, Rules 2-3). m5, unused in
  the extracted rules, is Rule 4's hold, as m2 and m3 are Rules 2 and 3's.

Consistent state at a switch (the thesis asks for the new model "identified as quickly as
possible"): both controllers run at every sample on the same measurement and reference,
so the incoming one has its memory current; a controller with an ``applied(state, u)``
method (the MRAC) is told before each step what the plant received at the last sample
(the other controller's command, or zero after a detected failure), so its estimates are
those of the plant under its real input and its first command after a switch starts from
converged parameters (bumpless transfer, without a jump of the estimates). A compiled law
inside the supervisor's kernel is told through its class attribute ``applied_kernel``, a
compiled ``(p, m, u)`` (:func:`armbench.control.mrac.mrac_applied`).

The decisions are logged per sample and joint (``choice``: 1 = robust, 2 = default;
``rule``: which rule decided; ``q_star``, ``s_star``, ``input_failed``) and returned by
``stats()``, so they reach the Result (``controller_stats``) and the study's figures.

Compiled path: the monitor and the rules are compiled functions over the rule memory
(:func:`monitor`, :func:`decide`). When both controllers are compiled laws
(:class:`~armbench.control.kernel.KernelController`, the MRACs) the supervisor's kernel
fuses theirs (:func:`supervisor_step`, a template bound to the two kernels and their
``applied`` hooks), so a whole run is one compiled call; its parameters and memory hold the
two laws' as fields. Any other pair (a Python controller, or a law whose own ``step``
adds to its kernel, such as one that raises a ControlError) runs on the Python path, the
controllers stepped from Python and the same compiled rules in between.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any, ClassVar, NamedTuple

import numpy as np

from armbench.control import params
from armbench.control.base import Controller, Measurement, Reference, SimContext
from armbench.control.kernel import REFERENCE, KernelController, KernelState, copy_tree
from armbench.control.params import param
from armbench.control.rls import rls_update
from armbench.util.errors import ValidationError
from armbench.util.jit import bind, njit

__all__ = [
    "RuleBasedSupervisor",
    "RuleParams",
    "RuleMemory",
    "SupervisorParams",
    "SupervisorMemory",
    "SupervisorState",
    "ROBUST",
    "DEFAULT",
    "decide",
    "monitor",
    "supervisor_step",
]

ROBUST, DEFAULT = 1, 2  # the thesis' control 1 and control 2


class RuleParams(NamedTuple):
    """The rule base's constants (the supervisor's fields, module doc)."""

    q0: float
    s0: float
    m1: int
    m2: int
    m3: int
    m4: int
    m5: int
    accel_jump: float
    s_floor: float
    fail_sigma: float
    lam: float
    F0: float


class RuleMemory(NamedTuple):
    """The monitor (RLS of model 2 per joint), the rule memory per joint, the two
    controllers' commands of the sample, scratch, and the decision logs (K, n)."""

    theta: np.ndarray  # (n, 3) monitor estimates [a, b0, h]
    F: np.ndarray  # (n, 3, 3)
    phi: np.ndarray  # (3,) scratch: the monitor's regressor
    Fphi: np.ndarray  # (3,) scratch
    rms: np.ndarray  # (n,) running mean square of the monitor's prediction error
    eps_u: np.ndarray  # (n,) scratch: prediction errors under the command sent
    choice: np.ndarray  # (n,) int64 current choice (ROBUST / DEFAULT)
    run: np.ndarray  # (n,) int64 samples since the last switch (0: none yet)
    hold2: np.ndarray  # (n,) int64 samples Rule 2 still holds
    hold3: np.ndarray
    hold4: np.ndarray
    s_hist: np.ndarray  # (m4 + 1, n) s_i(k - m4) .. s_i(k)
    qstar: np.ndarray  # (n,) this sample's q*
    sstar: np.ndarray  # (n,) and s*
    failed: np.ndarray  # (n,) bool: the last sample's input found zero
    qdd_prev: np.ndarray
    qd_prev: np.ndarray
    u_prev: np.ndarray  # the command sent at the last sample (zero where it failed)
    u1: np.ndarray  # (n,) this sample's command of the robust controller
    u2: np.ndarray  # and of the default one
    k: np.ndarray  # (1,) int64 samples taken
    log_choice: np.ndarray  # (K, n) int8
    log_rule: np.ndarray  # (K, n) int8
    log_qstar: np.ndarray
    log_sstar: np.ndarray
    log_failed: np.ndarray  # (K, n) bool


class SupervisorParams(NamedTuple):
    """The kernel's parameters: the two laws' (None on the Python path) and the rules'."""

    robust: Any
    default: Any
    rules: RuleParams


class SupervisorMemory(NamedTuple):
    """The kernel's memory: the two laws' (None on the Python path) and the rules'."""

    robust: Any
    default: Any
    rules: RuleMemory


@dataclass
class SupervisorState(KernelState):
    """Run state: the kernel's (``params``, ``memory``) and the two controllers' run
    states (on the compiled path views of the same parameters and memory, for their
    ``stats``)."""

    robust: Any = None
    default: Any = None


@njit
def monitor(p, m, y):  # pragma: no cover - numba
    """Update the per-joint monitor with q'(k) (``y``, the measurement record): q* and
    the input-failure flags into ``m.qstar``, ``m.failed``, and ``m.u_prev`` corrected to
    zero where the input is found to have failed.

    A power failure is drive-wide (the event zeroes every command), so it is declared
    when every joint whose command should have shown (``|b0 u| > fail_sigma sigma``)
    moved as if it had received zero, and at least one such joint exists; a coupling
    jump that mimics a zero input on one joint is contradicted by the others."""
    n = y.size
    for i in range(n):
        m.qstar[i] = 0.0
        m.failed[i] = False
    k = m.k[0]
    if k == 0:
        return
    a_sm = 1.0 - p.lam  # the running RMS forgets as fast as the RLS
    telling_any = False  # a joint whose input shows in the measurement
    zero_like_all = True  # every such joint moved as under zero input
    for i in range(n):
        a, b0, h = m.theta[i, 0], m.theta[i, 1], m.theta[i, 2]
        u = m.u_prev[i]
        e_u = y[i].qd - (a * m.qd_prev[i] + b0 * u + h)
        m.eps_u[i] = e_u
        e_0 = e_u + b0 * u
        sigma = math.sqrt(m.rms[i]) if m.rms[i] > 0 else math.inf
        if u != 0.0 and abs(b0 * u) > p.fail_sigma * sigma:
            telling_any = True
            if not abs(e_0) < 0.5 * abs(e_u):
                zero_like_all = False
    failed = k > p.m3 and telling_any and zero_like_all
    phi = m.phi
    for i in range(n):
        if failed:
            m.failed[i] = True
            m.u_prev[i] = 0.0
        else:
            m.rms[i] += a_sm * (m.eps_u[i] * m.eps_u[i] - m.rms[i])
        qd = y[i].qd
        phi[0], phi[1], phi[2] = m.qd_prev[i], m.u_prev[i], 1.0
        rls_update(m.theta[i], m.F[i], phi, qd, p.lam, 3.0 * p.F0, p.F0, m.Fphi)
        m.qstar[i] = qd - m.theta[i, 0] * m.qd_prev[i] - m.theta[i, 1] * m.u_prev[i]


@njit
def decide(p, m, y, r, u):  # pragma: no cover - numba
    """Rules 1-5 per joint (module doc) on this sample's q* (:func:`monitor`) and the
    reference row ``r``; ``u`` gets the chosen controller's command (``m.u1``, ``m.u2``),
    the logs this sample's decisions, and the memory moves on to the next sample."""
    n = u.size
    k = m.k[0]
    # Rule 4's ratio over m4 samples
    sh = m.s_hist
    last = sh.shape[0] - 1
    for row in range(last):
        for i in range(n):
            sh[row, i] = sh[row + 1, i]
    for i in range(n):
        sh[last, i] = abs(m.qstar[i])
        old = sh[0, i]
        m.sstar[i] = sh[last, i] / (old if (old >= p.s_floor or old != old) else p.s_floor)
    for i in range(n):
        prev = m.choice[i]
        if 0 < m.run[i] < p.m1 and k > 0:  # Rule 1
            choice, rule = prev, 1
        elif m.hold2[i] > 0:  # Rule 2
            choice, rule = ROBUST, 2
        elif m.hold3[i] > 0:  # Rule 3
            choice, rule = ROBUST, 3
        elif m.hold4[i] > 0 or (k > p.m4 and m.sstar[i] > p.s0 and abs(m.qstar[i]) < p.q0):
            choice, rule = ROBUST, 4
            if m.hold4[i] == 0:
                m.hold4[i] = p.m5 + 1  # this sample and the next m5
        else:  # Rule 5
            choice, rule = DEFAULT, 5
        if choice != prev or k == 0:
            m.run[i] = 1 if k > 0 else 0
        elif m.run[i] > 0:
            m.run[i] += 1
        m.choice[i] = choice
        # this sample's premises decide the next samples (Rules 2, 3)
        m.hold2[i] = max(m.hold2[i] - 1, 0)
        m.hold3[i] = max(m.hold3[i] - 1, 0)
        m.hold4[i] = max(m.hold4[i] - 1, 0)
        if abs(r[i].qdd - m.qdd_prev[i]) > p.accel_jump:
            m.hold2[i] = p.m2
        if m.failed[i]:
            m.hold3[i] = p.m3
        u[i] = m.u1[i] if choice == ROBUST else m.u2[i]
        if k < m.log_choice.shape[0]:
            m.log_choice[k, i] = choice
            m.log_rule[k, i] = rule
            m.log_qstar[k, i] = m.qstar[i]
            m.log_sstar[k, i] = m.sstar[i]
            m.log_failed[k, i] = m.failed[i]
    for i in range(n):
        m.u_prev[i] = u[i]
        m.qd_prev[i] = y[i].qd
        m.qdd_prev[i] = r[i].qdd
    m.k[0] = k + 1


def supervisor_step(p, m, k, t, Ts, y, F, ref, u):  # pragma: no cover - numba
    """One supervisor sample with both controllers compiled in (a template: ``inner_*``
    are the two laws' kernels and ``applied_*`` their hooks, bound by
    :meth:`RuleBasedSupervisor.kernel_fn`): the monitor, the hooks told what the plant
    received, both laws on this sample, the rules."""
    rm = m.rules
    monitor(p.rules, rm, y)
    if rm.k[0] > 0:  # the controllers learn what the plant received at the last sample
        applied_robust(p.robust, m.robust, rm.u_prev)  # noqa: F821
        applied_default(p.default, m.default, rm.u_prev)  # noqa: F821
    inner_robust(p.robust, m.robust, k, t, Ts, y, F, ref, rm.u1)  # noqa: F821
    inner_default(p.default, m.default, k, t, Ts, y, F, ref, rm.u2)  # noqa: F821
    decide(p.rules, rm, y, ref[0], u)


@njit
def not_told(p, m, u):  # pragma: no cover - numba
    """The ``applied`` hook of a compiled law that has none."""


def _fusable(c: Controller) -> bool:
    """A law whose whole step is its kernel (its own ``step`` adds nothing)."""
    return isinstance(c, KernelController) and type(c).step is KernelController.step


@dataclass(frozen=True, eq=False)
class RuleBasedSupervisor(KernelController):
    """Chooses per joint and sample between ``robust`` (control 1) and ``default``
    (control 2) by Rules 1-5 (module doc). q0 [rad/s or m/s], s0, m1..m5 [samples]: the
    thesis' constants; accel_jump: Rule 2's threshold on the change of the reference
    acceleration per sample; s_floor: the floor of Rule 4's ratio denominator [rad/s];
    fail_sigma: Rule 3's detection margin; lam, F0: the monitor's RLS. ``Ts`` and
    ``output_kind`` are the controllers' (they must agree). Compiled (one kernel with both
    controllers fused in) when both are compiled laws, else the Python path (module doc)."""

    robust: Controller = param(
        kind="controller", text="the robust controller (the thesis' control 1; its Ts is used)"
    )
    default: Controller = param(
        kind="controller", text="the default controller (the thesis' control 2; same Ts, output)"
    )
    q0: float = param(
        3.80, kind="number", unit="rad/s or m/s", lo=0.0, strict=True,
        text="Rule 4's bound on |q*|: larger coupling jumps are left to Rules 2-3",
    )  # fmt: skip
    s0: float = param(
        1.80, kind="number", lo=0.0, strict=True, text="Rule 4's threshold on the ratio s*"
    )
    m1: int = param(
        5, kind="integer", unit="samples", lo=1.0, text="Rule 1: samples a new choice is kept"
    )
    m2: int = param(
        18, kind="integer", unit="samples", lo=1.0,
        text="Rule 2: samples the robust controller holds after a reference acceleration jump",
    )  # fmt: skip
    m3: int = param(
        12, kind="integer", unit="samples", lo=1.0,
        text="Rule 3: samples the robust controller holds after a zero input (and the "
        "monitor's warm-up)",
    )  # fmt: skip
    m4: int = param(
        3, kind="integer", unit="samples", lo=1.0, text="Rule 4: samples the ratio s* spans"
    )
    m5: int = param(3, kind="integer", unit="samples", lo=1.0, text="Rule 4's hold after it fired")
    accel_jump: float = param(
        1.0, kind="number", unit="rad/s^2 or m/s^2", lo=0.0, strict=True,
        text="Rule 2's threshold on the change of the reference acceleration per sample",
    )  # fmt: skip
    s_floor: float = param(
        1e-3, kind="number", unit="rad/s", lo=0.0, strict=True,
        text="floor of Rule 4's ratio denominator",
    )  # fmt: skip
    fail_sigma: float = param(
        4.0, kind="number", lo=0.0, strict=True,
        text="Rule 3's detection margin, in RMS prediction errors of the monitor",
    )  # fmt: skip
    lam: float = param(
        0.98, kind="number", lo=0.0, hi=1.0, text="the monitor's RLS forgetting factor, in (0, 1]"
    )
    F0: float = param(
        1e4, kind="number", lo=0.0, strict=True, text="the monitor's initial covariance scale"
    )
    Ts: float = field(default=0.0, init=False)
    output_kind: str | None = field(default=None, init=False)

    name: ClassVar[str] = "rule-based-supervisor"
    summary: ClassVar[str] = (
        "Switches each joint between a robust and a default controller by five rules."
    )
    outputs: ClassVar[tuple[str, ...]] = ("voltage", "torque")
    kernel: ClassVar[Any] = supervisor_step  # the template; kernel_fn() binds it

    def __post_init__(self) -> None:
        sp = params.specs(self)
        for f in ("robust", "default"):  # by their specs, before their Ts is read
            params.check(f, sp[f], getattr(self, f))
        a, b = self.robust, self.default
        if abs(a.Ts - b.Ts) > 1e-12 * a.Ts:
            raise ValidationError(
                "default.Ts", f"must equal robust.Ts = {a.Ts:g} s, got {b.Ts:g} s"
            )
        if a.output != b.output:
            raise ValidationError(
                "default.output_kind", f"must equal robust's {a.output!r}, got {b.output!r}"
            )
        s = object.__setattr__
        s(self, "Ts", a.Ts)
        s(self, "output_kind", a.output)
        super().__post_init__()
        s(self, "_fused", _fusable(a) and _fusable(b))

    @property
    def fused(self) -> bool:
        """Whether the two controllers run compiled inside the supervisor's kernel."""
        return bool(self._fused)  # type: ignore[attr-defined]

    def kernel_fn(self) -> Any:
        if not self.fused:
            return None
        r, d = self.robust, self.default
        assert isinstance(r, KernelController) and isinstance(d, KernelController)
        return bind(
            supervisor_step,
            inner_robust=r.kernel_fn(),
            inner_default=d.kernel_fn(),
            applied_robust=getattr(type(r), "applied_kernel", None) or not_told,
            applied_default=getattr(type(d), "applied_kernel", None) or not_told,
        )

    def window_rows(self) -> int:
        rows = [
            c.window_rows() for c in (self.robust, self.default) if isinstance(c, KernelController)
        ]
        return max([1, *rows])

    def kernel_init(self, ctx: SimContext) -> tuple[SupervisorParams, SupervisorMemory]:
        n = ctx.n
        K = max(1, ctx.t.size)
        th = np.zeros((n, 3))
        th[:, 0] = 1.0
        rp = RuleParams(
            q0=self.q0, s0=self.s0, m1=self.m1, m2=self.m2, m3=self.m3, m4=self.m4, m5=self.m5,
            accel_jump=self.accel_jump, s_floor=self.s_floor, fail_sigma=self.fail_sigma,
            lam=self.lam, F0=self.F0,
        )  # fmt: skip
        i8 = np.int64
        rm = RuleMemory(
            theta=th,
            F=np.repeat(np.eye(3)[None] * self.F0, n, axis=0),
            phi=np.zeros(3),
            Fphi=np.zeros(3),
            rms=np.zeros(n),
            eps_u=np.zeros(n),
            choice=np.full(n, DEFAULT, dtype=i8),
            run=np.zeros(n, dtype=i8),
            hold2=np.zeros(n, dtype=i8),
            hold3=np.zeros(n, dtype=i8),
            hold4=np.zeros(n, dtype=i8),
            s_hist=np.zeros((self.m4 + 1, n)),
            qstar=np.zeros(n),
            sstar=np.zeros(n),
            failed=np.zeros(n, dtype=np.bool_),
            qdd_prev=np.array(ctx.ref_qdd[0], dtype=float),
            qd_prev=np.array(ctx.qd0, dtype=float),
            u_prev=np.zeros(n),
            u1=np.zeros(n),
            u2=np.zeros(n),
            k=np.zeros(1, dtype=i8),
            log_choice=np.zeros((K, n), np.int8),
            log_rule=np.zeros((K, n), np.int8),
            log_qstar=np.zeros((K, n)),
            log_sstar=np.zeros((K, n)),
            log_failed=np.zeros((K, n), np.bool_),
        )
        if not self.fused:
            return SupervisorParams(None, None, rp), SupervisorMemory(None, None, rm)
        r, d = self.robust, self.default
        assert isinstance(r, KernelController) and isinstance(d, KernelController)
        pr, mr = r.kernel_init(ctx)
        pd, md = d.kernel_init(ctx)
        return SupervisorParams(pr, pd, rp), SupervisorMemory(mr, md, rm)

    def init_state(self, ctx: SimContext) -> SupervisorState:
        ks = super().init_state(ctx)
        st = SupervisorState(**{f.name: getattr(ks, f.name) for f in dataclasses.fields(ks)})
        if self.fused:
            self._inner_views(st)
        else:
            st.robust, st.default = self.robust.init_state(ctx), self.default.init_state(ctx)
        return st

    def _inner_views(self, st: SupervisorState) -> None:
        """The two laws' run states over the supervisor's parameters and memory."""
        n = st.y.size
        for role in ("robust", "default"):
            c = getattr(self, role)
            view = KernelState(
                params=getattr(st.params, role),
                memory=getattr(st.memory, role),
                fn=c.kernel_fn(),
                ref=st.ref,
                y=st.y.copy(),
                window=np.zeros((c.window_rows(), n), REFERENCE),
            )
            setattr(st, role, view)

    def step(self, state: KernelState, t: float, y: Measurement, r: Reference) -> np.ndarray:
        if self.fused:
            return super().step(state, t, y, r)
        assert isinstance(state, SupervisorState)
        p, m = state.params.rules, state.memory.rules
        yr = state.y
        yr["q"], yr["qd"], yr["qdd"] = y.q, y.qd, y.qdd
        monitor(p, m, yr)
        if m.k[0] > 0:  # the controllers learn what the plant received at the last sample
            for c, cs in ((self.robust, state.robust), (self.default, state.default)):
                hook = getattr(c, "applied", None)
                if hook is not None:
                    hook(cs, m.u_prev.copy())
        m.u1[:] = self.robust.step(state.robust, t, y, r)
        m.u2[:] = self.default.step(state.default, t, y, r)
        w0 = state.window[0]
        w0["q"], w0["qd"], w0["qdd"] = r.q, r.qd, r.qdd
        u = np.empty(yr.size)
        decide(p, m, yr, w0, u)
        return u

    def compiled_step(self, state: KernelState) -> Any:
        return super().compiled_step(state) if self.fused else None

    def copy_state(self, state: KernelState) -> SupervisorState:
        assert isinstance(state, SupervisorState)
        new = SupervisorState(
            **{f.name: getattr(state, f.name) for f in dataclasses.fields(KernelState)}
        )
        new.memory, new.y, new.window = copy_tree(state.memory), state.y.copy(), state.window.copy()
        if self.fused:
            self._inner_views(new)
        else:
            new.robust = self.robust.copy_state(state.robust)
            new.default = self.default.copy_state(state.default)
        return new

    def stats(self, state: KernelState) -> dict[str, Any]:
        assert isinstance(state, SupervisorState)
        m = state.memory.rules
        k = min(int(m.k[0]), m.log_choice.shape[0])
        ch = m.log_choice[:k]
        return {
            "choice": ch.copy(),
            "rule": m.log_rule[:k].copy(),
            "q_star": m.log_qstar[:k].copy(),
            "s_star": m.log_sstar[:k].copy(),
            "input_failed": m.log_failed[:k].copy(),
            "switches": (np.diff(ch.astype(int), axis=0) != 0).sum(axis=0)
            if k > 1
            else np.zeros(ch.shape[1], int),
            "fraction_robust": (ch == ROBUST).mean(axis=0) if k else np.zeros(ch.shape[1]),
            "robust": self.robust.stats(state.robust),
            "default": self.default.stats(state.default),
        }
