"""The rule-based supervisor (armbench.control.supervisor): each rule fires on its
premise at the samples the thesis' "l = k+1 .. k+m" says, the priority order decides
conflicts, the decisions are logged to the Result, the power failure is detected from
the measurements, the incoming controller's estimates stay consistent (bumpless), and
grasp plus power failure do not make it diverge. Rule tests drive the supervisor sample by
sample with two constant stand-in controllers (outside the registry: no name), once as
Python controllers (the supervisor's Python path) and once as compiled laws (its kernel
with theirs fused in). The compiled whole run is the Python path's, and the fused kernel
is the supervisor stepping the same two MRACs from Python."""

from __future__ import annotations

import textwrap
from dataclasses import dataclass
from typing import Any, ClassVar, NamedTuple

import numpy as np
import pytest

import armbench as ab
from armbench.control import Measurement, Reference, SimContext, names
from armbench.control.base import Controller
from armbench.control.kernel import MEASUREMENT, KernelController, reference_table
from armbench.control.mrac import MRAC
from armbench.control.supervisor import DEFAULT, ROBUST, RuleBasedSupervisor
from armbench.io import scenarios as sf
from armbench.model import robots
from armbench.motion import trajectory as tr
from armbench.sim.events import Payload, PowerFailure
from armbench.studies import stanford_thesis
from armbench.studies.stanford import moves
from armbench.util.errors import ValidationError
from armbench.util.jit import njit

TS = 2.5e-3


@dataclass(frozen=True, eq=False)
class Const(Controller):
    """Commands ``value`` on every joint (a stand-in candidate)."""

    value: float = 1.0
    outputs: ClassVar[tuple[str, ...]] = ("voltage", "torque")

    def step(self, state: Any, t: float, y: Measurement, r: Reference) -> np.ndarray:
        return np.full(y.q.size, self.value)


class ConstParams(NamedTuple):
    value: float


@njit
def const_step(p, m, k, t, Ts, y, F, ref, u):  # pragma: no cover - numba
    for j in range(u.size):
        u[j] = p.value


@dataclass(frozen=True, eq=False)
class KConst(KernelController):
    """Const as a compiled law: the supervisor fuses its kernel."""

    value: float = 1.0
    outputs: ClassVar[tuple[str, ...]] = ("voltage", "torque")
    kernel: ClassVar[Any] = const_step

    def kernel_init(self, ctx: SimContext) -> tuple[ConstParams, tuple[np.ndarray]]:
        return ConstParams(float(self.value)), (np.zeros(1),)


CANDIDATES = pytest.mark.parametrize("cand", [Const, KConst], ids=["python", "compiled"])


def pair(cand: type, robust: float, default: float) -> RuleBasedSupervisor:
    sup = RuleBasedSupervisor(robust=cand(value=robust, Ts=TS), default=cand(value=default, Ts=TS))
    assert sup.fused == (cand is KConst)
    return sup


def drive(sup: RuleBasedSupervisor, qdd: np.ndarray, n: int = 1):
    """Step ``sup`` through len(qdd) samples at rest with reference accelerations
    ``qdd`` (K, n); returns (commands, state)."""
    K = qdd.shape[0]
    ctx = SimContext(
        n=n, Ts=TS, q0=np.zeros(n), qd0=np.zeros(n), t=np.arange(K) * TS,
        ref_q=np.zeros((K, n)), ref_qd=np.zeros((K, n)), ref_qdd=qdd,
    )  # fmt: skip
    st = sup.init_state(ctx)
    y = Measurement(np.zeros(n), np.zeros(n), np.zeros(n))
    u = [
        sup.step(st, k * TS, y, Reference(np.zeros(n), np.zeros(n), qdd[k], k=k)) for k in range(K)
    ]
    return np.array(u), st


@CANDIDATES
def test_default_rule_5_and_rule_2_holds_for_m2_samples(cand):
    sup = pair(cand, 1.0, 2.0)
    qdd = np.zeros((60, 1))
    qdd[10:] = 5.0  # an acceleration jump at sample 10
    u, st = drive(sup, qdd)
    ch = sup.stats(st)["choice"][:, 0]
    rule = sup.stats(st)["rule"][:, 0]
    assert np.all(ch[:11] == DEFAULT) and np.all(rule[:11] == 5)
    # Rule 2: control 1 for samples 11 .. 10 + m2 (the premise at k decides k+1 .. k+m2)
    assert np.all(ch[11 : 11 + sup.m2] == ROBUST)
    assert rule[11] == 2 and np.all(rule[11 + 1 : 11 + sup.m1] == 1)  # Rule 1 first
    assert np.all(ch[11 + sup.m2 :] == DEFAULT)
    np.testing.assert_array_equal(u[:, 0], np.where(ch == ROBUST, 1.0, 2.0))


@CANDIDATES
def test_rule_1_has_priority_over_rule_2(cand):
    """A jump right after a switch back to control 2 must wait for Rule 1's m1 samples."""
    sup = pair(cand, 1.0, 2.0)
    m2, m1 = sup.m2, sup.m1
    qdd = np.zeros((80, 1))
    qdd[10:] = 5.0  # jump at 10: control 1 for 11 .. 10 + m2, back to 2 at 11 + m2
    back = 11 + m2
    qdd[back:] = 0.0  # a second jump at the very sample control 2 returns
    _, st = drive(sup, qdd)
    ch = sup.stats(st)["choice"][:, 0]
    rule = sup.stats(st)["rule"][:, 0]
    assert ch[back] == DEFAULT
    # samples back+1 .. back+m1-1: Rule 1 keeps control 2 although Rule 2's premise holds
    assert np.all(ch[back + 1 : back + m1] == DEFAULT) and np.all(rule[back + 1 : back + m1] == 1)
    # then Rule 2 takes over for what is left of its m2 samples
    assert np.all(ch[back + m1 : back + m2 + 1] == ROBUST)
    assert rule[back + m1] == 2


@CANDIDATES
def test_a_command_that_was_zero_is_not_an_input_failure(cand):
    """Rule 3's premise is the *applied* input being zero while the command was not (a
    power failure); a controller that itself sends zero does not fire it."""
    sup = pair(cand, 1.0, 0.0)
    _, st = drive(sup, np.zeros((40, 1)))
    assert not sup.stats(st)["input_failed"].any()
    assert np.all(sup.stats(st)["choice"] == DEFAULT)


def test_the_thesis_constants_are_the_defaults():
    sup = stanford_thesis.supervisor(robots.load("stanford"))
    assert (sup.q0, sup.s0, sup.m1, sup.m2, sup.m3, sup.m4, sup.m5) == (
        3.80, 1.80, 5, 18, 12, 3, 3,
    )  # fmt: skip
    assert sup.robust.subsystem == 1 and sup.default.subsystem == 2
    assert sup.output == "voltage" and sup.Ts == TS


def stanford_scenario(events: tuple, duration: float = 1.3, controller: Any = None) -> ab.Scenario:
    arm = robots.load("stanford")
    ref = tr.Quintic([0.0, 1.2, 0.5], [1.0, 1.8, 0.8], T=1.0)
    return ab.Scenario(
        robot=arm, controller=controller or stanford_thesis.supervisor(arm), reference=ref,
        duration=duration, Ts=TS, sensors=ab.Sensors.ideal(), events=events,
    )  # fmt: skip


def stanford_run(events: tuple, duration: float = 1.3) -> ab.Result:
    return ab.simulate(stanford_scenario(events, duration))


def grasp_and_failure() -> tuple:
    i = 5.4 * 0.01 / 6
    return (
        Payload(t=0.4, mass=5.4, com=(0.0, 0.0, 0.05), inertia=((i, 0, 0), (0, i, 0), (0, 0, i))),
        PowerFailure(t=0.7, samples=4),
    )


def assert_same_stats(a: dict, b: dict) -> None:
    assert a.keys() == b.keys()
    for key in a:
        if isinstance(a[key], dict):
            assert a[key] == b[key], key  # the MRACs' stats: plain lists
        else:
            assert a[key].dtype == b[key].dtype, key
            np.testing.assert_array_equal(a[key], b[key], err_msg=key)


def test_grasp_and_power_failure_do_not_diverge_and_the_failure_is_detected():
    res = stanford_run(grasp_and_failure())
    assert np.all(np.isfinite(res.q))
    assert np.abs(res.e[res.t >= 0.7]).max() < 0.02
    assert np.abs(res.e[-1]).max() < 1e-4
    st = res.controller_stats
    K = res.t.size
    for key in ("choice", "rule", "q_star", "s_star", "input_failed"):
        assert st[key].shape == (K, 3), key
    # the failure zeroes the inputs of samples 280..283 (t = 0.7 .. 0.7075); each is seen
    # one sample later, from the measured velocity alone
    k0 = int(round(0.7 / TS))
    failed = st["input_failed"]
    hits = failed[k0 + 1 : k0 + 5].all(axis=1)
    assert hits.sum() >= 3
    # and Rule 3 then holds control 1 on every joint
    k_hit = k0 + 1 + int(np.argmax(hits))
    assert np.all(st["choice"][k_hit + 1 : k_hit + 1 + 12] == ROBUST)
    assert set(np.unique(st["rule"][k_hit + 1 : k_hit + 6])) <= {1, 3}


def test_no_failure_is_reported_without_one_on_a_smooth_run():
    st = stanford_run(()).controller_stats
    assert not st["input_failed"].any()
    assert not (st["rule"] == 3).any()


def test_the_incoming_controller_saw_the_applied_command():
    """Both controllers run every sample and each MRAC's regressor holds the command the
    plant received (the other one's when it was not chosen): its estimates stay those of
    the plant, so a switch needs no re-identification."""
    arm = robots.load("stanford")
    sup = stanford_thesis.supervisor(arm)
    # parabolic moves: their acceleration jumps fire Rule 2, so both controllers drive
    ref = moves([0.0, 1.2, 0.5], [(0, 0.0, 0.2, 0.1), (1, 0.1, 0.2, 0.1)], 0.5)
    sc = ab.Scenario(robot=arm, controller=sup, reference=ref, duration=0.5, Ts=TS,
                     sensors=ab.Sensors.ideal())  # fmt: skip
    res = ab.simulate(sc)
    st = res.controller_stats
    n_robust = (st["choice"] == ROBUST).sum()
    assert 0 < n_robust < st["choice"].size  # both were used
    # each MRAC's command log holds the applied command of every sample but the last
    # (it is told at the next sample); the plant's log has what it received
    K = res.t.size - 1
    for role in ("robust", "default"):
        np.testing.assert_array_equal(np.asarray(st[role]["command"])[:K], res.command[:K])


def test_loads_from_a_scenario_file_with_nested_controllers(tmp_path):
    assert "rule-based-supervisor" in names()
    p = tmp_path / "s.toml"
    p.write_text(
        textwrap.dedent(
            """
            duration = 0.05
            Ts = 0.0025
            [robot]
            name = "stanford"
            [reference]
            kind = "constant"
            q = [0.0, 1.5, 0.6]
            [[controllers]]
            name = "rule-based-supervisor"
            m3 = 20
            [controllers.robust]
            name = "mrac"
            subsystem = 1
            [controllers.default]
            name = "mrac"
            subsystem = 2
            """
        )
    )
    ((_, sc),) = sf.load_file(p).items()
    sup = sc.controller
    assert isinstance(sup, RuleBasedSupervisor) and sup.m3 == 20 and sup.m2 == 18
    assert sup.robust.subsystem == 1 and sup.default.subsystem == 2
    assert np.all(np.isfinite(ab.simulate(sc).q))


def test_mismatched_candidates_and_bad_constants_name_the_field():
    with pytest.raises(ValidationError) as e:
        RuleBasedSupervisor(robust=MRAC(Ts=1e-3), default=MRAC(Ts=2e-3))
    assert e.value.field == "default.Ts"
    with pytest.raises(ValidationError) as e:
        RuleBasedSupervisor(robust=MRAC(), default=MRAC(output_kind="torque"))
    assert e.value.field == "default.output_kind"
    with pytest.raises(ValidationError) as e:
        RuleBasedSupervisor(robust=MRAC(), default=MRAC(), m2=0)
    assert e.value.field == "m2"
    with pytest.raises(ValidationError) as e:
        RuleBasedSupervisor(robust=MRAC(), default=MRAC(), s0=-1.0)
    assert e.value.field == "s0"


@dataclass(frozen=True, eq=False)
class SteppedMRAC(MRAC):
    """An MRAC whose ``step`` is its own (here: the kernel's), so the supervisor steps it
    from Python instead of fusing its kernel."""

    def step(self, state: Any, t: float, y: Measurement, r: Reference) -> np.ndarray:
        return super().step(state, t, y, r)


def test_the_compiled_whole_run_is_the_python_path_and_the_python_composition():
    """The thesis' supervisor over grasp and power failure: the compiled whole run (one
    kernel with both MRACs fused in), the Python path (that kernel called from Python
    each sample) and the supervisor stepping the two MRACs from Python with the same
    rules in between give the same run and the same decisions."""
    sc = stanford_scenario(grasp_and_failure())
    sup = sc.controller
    assert sup.fused
    ctx = SimContext(
        n=3, Ts=TS, q0=np.zeros(3), qd0=np.zeros(3), t=np.arange(2) * TS,
        ref_q=np.zeros((2, 3)), ref_qd=np.zeros((2, 3)), ref_qdd=np.zeros((2, 3)),
    )  # fmt: skip
    assert sup.compiled_step(sup.init_state(ctx)) is not None
    arm = sc.robot
    stepped = RuleBasedSupervisor(
        robust=SteppedMRAC(subsystem=1, c=0.5, Ts=TS, model=arm, output_kind="voltage"),
        default=SteppedMRAC(subsystem=2, c=0.5, Ts=TS, model=arm, output_kind="voltage"),
    )
    assert not stepped.fused and stepped.compiled_step(stepped.init_state(ctx)) is None
    compiled = ab.simulate(sc)
    for other in (ab.simulate(sc, compiled=False), ab.simulate(sc.replace(controller=stepped))):
        for a in ("q", "qd", "command"):
            np.testing.assert_allclose(getattr(other, a), getattr(compiled, a), rtol=1e-12, atol=0)
        assert_same_stats(other.controller_stats, compiled.controller_stats)
    assert compiled.controller_stats["input_failed"].any()  # the run exercised Rule 3


def test_the_fused_kernel_is_the_python_step_sample_by_sample_and_copies_are_independent():
    """``compiled_step(state).fn`` called directly on its own state gives bit for bit the
    commands of ``step`` on another, leaves the same stats, and a copied state runs on
    without touching the original (the contract test's check, with array stats)."""
    arm = robots.load("stanford")
    sup = stanford_thesis.supervisor(arm)
    K, n = 60, 3
    t = np.arange(K) * TS
    q0 = np.array([0.0, 1.2, 0.5])
    ref_q = q0 + 0.05 * np.sin(20.0 * np.outer(t, np.ones(n)))
    ref_qdd = np.zeros((K, n))
    ref_qdd[30:] = 3.0  # an acceleration jump: Rule 2
    ctx = SimContext(
        n=n, Ts=TS, q0=q0, qd0=np.zeros(n), t=t, ref_q=ref_q,
        ref_qd=np.cos(20.0 * np.outer(t, np.ones(n))), ref_qdd=ref_qdd,
    )  # fmt: skip
    a, b = sup.init_state(ctx), sup.init_state(ctx)
    cs = sup.compiled_step(b)
    table = reference_table(ctx.ref_q, ctx.ref_qd, ctx.ref_qdd)
    yk = np.zeros(n, MEASUREMENT)
    rng = np.random.default_rng(3)
    copy = None
    for k in range(K):
        e = rng.normal(size=(3, n))
        y = Measurement(ref_q[k] + 0.01 * e[0], ctx.ref_qd[k] + 0.1 * e[1], e[2])
        r = Reference(ref_q[k].copy(), ctx.ref_qd[k].copy(), ref_qdd[k].copy(), k=k)
        ua = sup.step(a, float(t[k]), y, r)
        ub = np.full(n, np.nan)
        yk["q"], yk["qd"], yk["qdd"] = y.q, y.qd, y.qdd
        cs.fn(cs.params, cs.state, k, float(t[k]), TS, yk, y.F, table[k:], ub)
        np.testing.assert_array_equal(ua, ub)
        if k == 20:  # a copy stepped on other samples leaves the original as it was
            copy = sup.copy_state(a)
            for _ in range(3):
                sup.step(copy, float(t[k]), Measurement(y.q + 1.0, -y.qd, y.qdd), r)
    assert_same_stats(sup.stats(a), sup.stats(b))
    assert (sup.stats(a)["rule"] == 2).any()
    assert sup.stats(copy)["choice"].shape == (24, n)
    assert len(sup.stats(copy)["robust"]["command"]) == 24  # the MRACs' views moved too
