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
converged parameters (bumpless transfer, without a jump of the estimates).

The decisions are logged per sample and joint (``choice``: 1 = robust, 2 = default;
``rule``: which rule decided; ``q_star``, ``s_star``, ``input_failed``) and returned by
``stats()``, so they reach the Result (``controller_stats``) and the study's figures.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

from armbench.control.base import Controller, Measurement, Reference, SimContext
from armbench.control.rls import check_forgetting, rls_update
from armbench.util.errors import ValidationError

__all__ = ["RuleBasedSupervisor", "SupervisorState", "ROBUST", "DEFAULT"]

ROBUST, DEFAULT = 1, 2  # the thesis' control 1 and control 2


@dataclass
class SupervisorState:
    """Run state: both controllers' states, the monitor (RLS of model 2 per joint), the
    rule memory per joint, and the decision logs (K, n)."""

    robust: Any
    default: Any
    theta: np.ndarray  # (n, 3) monitor estimates [a, b0, h]
    F: np.ndarray  # (n, 3, 3)
    Fphi: np.ndarray
    rms: np.ndarray  # (n,) running RMS of the monitor's prediction error
    choice: np.ndarray  # (n,) current choice (ROBUST / DEFAULT)
    run: np.ndarray  # (n,) samples since the last switch (0: none yet)
    hold2: np.ndarray  # (n,) samples Rule 2 still holds
    hold3: np.ndarray
    hold4: np.ndarray
    s_hist: np.ndarray  # (m4 + 1, n) s_i(k - m4) .. s_i(k)
    qdd_prev: np.ndarray
    qd_prev: np.ndarray
    u_prev: np.ndarray  # the command sent at the last sample
    k: int = 0
    log_choice: np.ndarray = field(default_factory=lambda: np.zeros((0, 0), np.int8))
    log_rule: np.ndarray = field(default_factory=lambda: np.zeros((0, 0), np.int8))
    log_qstar: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    log_sstar: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    log_failed: np.ndarray = field(default_factory=lambda: np.zeros((0, 0), np.bool_))


def _count(v: Any, field_: str) -> int:
    if not (isinstance(v, int | np.integer) and not isinstance(v, bool) and v >= 1):
        raise ValidationError(field_, f"must be an integer >= 1 (samples), got {v!r}")
    return int(v)


def _positive(v: Any, field_: str) -> float:
    try:
        x = float(v)
    except (TypeError, ValueError):
        raise ValidationError(field_, f"must be a positive number, got {v!r}") from None
    if not (math.isfinite(x) and x > 0):
        raise ValidationError(field_, f"must be a positive number, got {v!r}")
    return x


@dataclass(frozen=True, eq=False)
class RuleBasedSupervisor(Controller):
    """Chooses per joint and sample between ``robust`` (control 1) and ``default``
    (control 2) by Rules 1-5 (module doc). q0 [rad/s or m/s], s0, m1..m5 [samples]: the
    thesis' constants; accel_jump: Rule 2's threshold on the change of the reference
    acceleration per sample; s_floor: the floor of Rule 4's ratio denominator [rad/s];
    fail_sigma: Rule 3's detection margin; lam, F0: the monitor's RLS. ``Ts`` and
    ``output_kind`` are the controllers' (they must agree). Python path (it calls two
    controllers and a rule base each sample)."""

    robust: Controller
    default: Controller
    q0: float = 3.80
    s0: float = 1.80
    m1: int = 5
    m2: int = 18
    m3: int = 12
    m4: int = 3
    m5: int = 3
    accel_jump: float = 1.0
    s_floor: float = 1e-3
    fail_sigma: float = 4.0
    lam: float = 0.98
    F0: float = 1e4
    Ts: float = field(default=0.0, init=False)
    output_kind: str | None = field(default=None, init=False)

    name: ClassVar[str] = "rule-based-supervisor"
    outputs: ClassVar[tuple[str, ...]] = ("voltage", "torque")

    def __post_init__(self) -> None:
        for f in ("robust", "default"):
            if not isinstance(getattr(self, f), Controller):
                raise ValidationError(f, "must be an armbench controller")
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
        for f in ("q0", "s0", "accel_jump", "s_floor", "fail_sigma", "F0"):
            s(self, f, _positive(getattr(self, f), f))
        for f in ("m1", "m2", "m3", "m4", "m5"):
            s(self, f, _count(getattr(self, f), f))
        s(self, "lam", check_forgetting(self.lam))

    def init_state(self, ctx: SimContext) -> SupervisorState:
        n = ctx.n
        K = max(1, ctx.t.size)
        th = np.zeros((n, 3))
        th[:, 0] = 1.0
        return SupervisorState(
            robust=self.robust.init_state(ctx),
            default=self.default.init_state(ctx),
            theta=th,
            F=np.repeat(np.eye(3)[None] * self.F0, n, axis=0),
            Fphi=np.zeros(3),
            rms=np.zeros(n),
            choice=np.full(n, DEFAULT, dtype=np.int64),
            run=np.zeros(n, dtype=np.int64),
            hold2=np.zeros(n, dtype=np.int64),
            hold3=np.zeros(n, dtype=np.int64),
            hold4=np.zeros(n, dtype=np.int64),
            s_hist=np.zeros((self.m4 + 1, n)),
            qdd_prev=np.array(ctx.ref_qdd[0], dtype=float),
            qd_prev=np.array(ctx.qd0, dtype=float),
            u_prev=np.zeros(n),
            log_choice=np.zeros((K, n), np.int8),
            log_rule=np.zeros((K, n), np.int8),
            log_qstar=np.zeros((K, n)),
            log_sstar=np.zeros((K, n)),
            log_failed=np.zeros((K, n), np.bool_),
        )

    # ------------------------------------------------------------------ the monitor
    def _monitor(self, st: SupervisorState, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Update the per-joint monitor with q'(k); returns (q*, input_failed) per joint
        and corrects ``st.u_prev`` to zero where the input is found to have failed.

        A power failure is drive-wide (the event zeroes every command), so it is declared
        when every joint whose command should have shown (``|b0 u| > fail_sigma sigma``)
        moved as if it had received zero, and at least one such joint exists; a coupling
        jump that mimics a zero input on one joint is contradicted by the others."""
        n = qd.size
        qstar = np.zeros(n)
        failed = np.zeros(n, dtype=bool)
        if st.k == 0:
            return qstar, failed
        a_sm = 1.0 - self.lam  # the running RMS forgets as fast as the RLS
        eps_u = np.zeros(n)
        telling = np.zeros(n, dtype=bool)  # joints whose input shows in the measurement
        zero_like = np.zeros(n, dtype=bool)
        for i in range(n):
            a, b0, h = st.theta[i]
            u = st.u_prev[i]
            eps_u[i] = qd[i] - (a * st.qd_prev[i] + b0 * u + h)
            eps_0 = eps_u[i] + b0 * u
            sigma = math.sqrt(st.rms[i]) if st.rms[i] > 0 else math.inf
            telling[i] = u != 0.0 and abs(b0 * u) > self.fail_sigma * sigma
            zero_like[i] = abs(eps_0) < 0.5 * abs(eps_u[i])
        if st.k > self.m3 and telling.any() and np.all(zero_like[telling]):
            failed[:] = True
        for i in range(n):
            if failed[i]:
                st.u_prev[i] = 0.0
            else:
                st.rms[i] += a_sm * (eps_u[i] * eps_u[i] - st.rms[i])
            phi = np.array([st.qd_prev[i], st.u_prev[i], 1.0])
            rls_update(
                st.theta[i], st.F[i], phi, float(qd[i]), self.lam, 3.0 * self.F0, self.F0,
                st.Fphi,
            )  # fmt: skip
            a, b0, _ = st.theta[i]
            qstar[i] = qd[i] - a * st.qd_prev[i] - b0 * st.u_prev[i]
        return qstar, failed

    def step(self, state: SupervisorState, t: float, y: Measurement, r: Reference) -> np.ndarray:
        st = state
        n = y.q.size
        qd = np.asarray(y.qd, dtype=float)
        qstar, failed = self._monitor(st, qd)
        # the controllers learn what the plant received at the last sample
        if st.k > 0:
            for c, cs in ((self.robust, st.robust), (self.default, st.default)):
                hook = getattr(c, "applied", None)
                if hook is not None:
                    hook(cs, st.u_prev)
        u1 = np.asarray(self.robust.step(st.robust, t, y, r), dtype=float)
        u2 = np.asarray(self.default.step(st.default, t, y, r), dtype=float)
        # Rule 4's ratio over m4 samples
        st.s_hist[:-1] = st.s_hist[1:]
        st.s_hist[-1] = np.abs(qstar)
        sstar = st.s_hist[-1] / np.maximum(st.s_hist[0], self.s_floor)
        jump = np.abs(np.asarray(r.qdd, dtype=float) - st.qdd_prev) > self.accel_jump
        rules = np.zeros(n, dtype=np.int8)
        k = st.k
        for i in range(n):
            prev = int(st.choice[i])
            if 0 < st.run[i] < self.m1 and k > 0:  # Rule 1
                choice, rule = prev, 1
            elif st.hold2[i] > 0:  # Rule 2
                choice, rule = ROBUST, 2
            elif st.hold3[i] > 0:  # Rule 3
                choice, rule = ROBUST, 3
            elif st.hold4[i] > 0 or (
                k > self.m4 and sstar[i] > self.s0 and abs(qstar[i]) < self.q0
            ):
                choice, rule = ROBUST, 4
                if st.hold4[i] == 0:
                    st.hold4[i] = self.m5 + 1  # this sample and the next m5
            else:  # Rule 5
                choice, rule = DEFAULT, 5
            rules[i] = rule
            if choice != prev or k == 0:
                st.run[i] = 1 if k > 0 else 0
            elif st.run[i] > 0:
                st.run[i] += 1
            st.choice[i] = choice
            # this sample's premises decide the next samples (Rules 2, 3)
            st.hold2[i] = max(st.hold2[i] - 1, 0)
            st.hold3[i] = max(st.hold3[i] - 1, 0)
            st.hold4[i] = max(st.hold4[i] - 1, 0)
            if jump[i]:
                st.hold2[i] = self.m2
            if failed[i]:
                st.hold3[i] = self.m3
        u = np.where(st.choice == ROBUST, u1, u2)
        if k < st.log_choice.shape[0]:
            st.log_choice[k] = st.choice
            st.log_rule[k] = rules
            st.log_qstar[k] = qstar
            st.log_sstar[k] = sstar
            st.log_failed[k] = failed
        st.u_prev = u.copy()
        st.qd_prev = qd.copy()
        st.qdd_prev = np.array(r.qdd, dtype=float)
        st.k = k + 1
        return u

    def copy_state(self, state: SupervisorState) -> SupervisorState:
        import copy

        new = copy.copy(state)
        new.robust = self.robust.copy_state(state.robust)
        new.default = self.default.copy_state(state.default)
        for f in (
            "theta", "F", "Fphi", "rms", "choice", "run", "hold2", "hold3", "hold4", "s_hist",
            "qdd_prev", "qd_prev", "u_prev", "log_choice", "log_rule", "log_qstar",
            "log_sstar", "log_failed",
        ):  # fmt: skip
            setattr(new, f, getattr(state, f).copy())
        return new

    def stats(self, state: SupervisorState) -> dict[str, Any]:
        k = min(state.k, state.log_choice.shape[0])
        ch = state.log_choice[:k]
        return {
            "choice": ch.copy(),
            "rule": state.log_rule[:k].copy(),
            "q_star": state.log_qstar[:k].copy(),
            "s_star": state.log_sstar[:k].copy(),
            "input_failed": state.log_failed[:k].copy(),
            "switches": (np.diff(ch.astype(int), axis=0) != 0).sum(axis=0)
            if k > 1
            else np.zeros(ch.shape[1], int),
            "fraction_robust": (ch == ROBUST).mean(axis=0) if k else np.zeros(ch.shape[1]),
            "robust": self.robust.stats(state.robust),
            "default": self.default.stats(state.default),
        }
