"""The controller interface, checked the same way for every registered controller on every
built-in arm it accepts: build, init_state, step, copy_state (independent), == / hash, a
compiled step that is the Python step, and 0.2 s of closed loop with finite output.

A combination the controller refuses (e.g. voltage output on an arm without motors, the
SCORBOT fuzzy rule base on a 6-joint arm) must say so with a ValidationError naming a
field; it is then skipped with that message."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest

import armbench as ab
from armbench.control import Measurement, Reference, SimContext, get, names
from armbench.control.base import CompiledStep, Controller
from armbench.control.kernel import MEASUREMENT, KernelController, reference_table
from armbench.model import robots
from armbench.motion import trajectory as tr
from armbench.util.errors import ValidationError

PD = get("pd")
CT = get("computed-torque")

# sensible gains per registered controller (unit-inertia or torque-level, small arms)
BUILD: dict[str, Callable[[Any], Controller]] = {
    "adaptive-computed-torque": lambda m: get("adaptive-computed-torque")(
        m, Kp=100.0, Kd=20.0, Gamma=1.0
    ),
    "adaptive-impedance": lambda m: get("adaptive-impedance")(
        model=m, Kp=200.0, Kd=10.0, f_d=1.0, ke_hat=1e4
    ),
    "force-spring": lambda m: get("force-spring")(model=m, ke=1e4, Kp_f=100.0, Kd_f=20.0, f_d=1.0),
    "hybrid-force-position": lambda m: get("hybrid-force-position")(model=m, C=1.0, Kp=100.0),
    "impedance": lambda m: get("impedance")(model=m, Kp=100.0, Kd=10.0),
    "impedance-position": lambda m: get("impedance-position")(model=m, Kp=200.0, Kd=10.0),
    "bang-bang": lambda m: get("bang-bang")(u_max=1.0, deadband=1e-3),
    "cartesian-pd": lambda m: get("cartesian-pd")(m, Kp=100.0, Kd=10.0, Kq=0.1),
    "computed-torque": lambda m: CT(m, Kp=100.0, Kd=20.0, Ki=50.0),
    "fuzzy": lambda m: get("fuzzy")(model=m),
    "independent-joint": lambda m: get("independent-joint")(m, wn=20.0, Ki=100.0),
    "mpc-g": lambda m: get("mpc-g")(model=m, N2=10, Nu=3),
    "mrac": lambda m: get("mrac")(subsystem=1, model=m),
    "pd": lambda m: PD(Kp=100.0, Kd=10.0),
    "pid": lambda m: get("pid")(Kp=100.0, Ki=10.0, Kd=5.0, u_min=-50.0, u_max=50.0, KT=1.0),
    "pid-gravity": lambda m: get("pid-gravity")(m, Kp=100.0, Kd=10.0, Ki=10.0),
    "resolved-rate": lambda m: get("resolved-rate")(m, Kx=10.0, Kd=20.0),
    "rule-based-supervisor": lambda m: get("rule-based-supervisor")(
        robust=get("mrac")(subsystem=1, model=m, output_kind="torque"),
        default=get("mrac")(subsystem=2, model=m, output_kind="torque"),
    ),
    "slotine-li": lambda m: get("slotine-li")(m, Lambda=5.0, K=10.0),
    "two-level": lambda m: get("two-level")(servo=PD(Kp=100.0, Kd=10.0), increments=4),
    "voltage-drive": lambda m: get("voltage-drive")(inner=CT(m, Kp=100.0, Kd=20.0), model=m),
}

BUILTIN = sorted(BUILD)
# a law from an installed package (its entry point; tests/test_plugins.py runs this file in
# a venv where the example plugin is installed) is built with its defaults
for _name in names():
    BUILD.setdefault(_name, lambda m, _c=_name: get(_c)())
ARMS = {name: robots.load(name) for name in robots.names()}
CASES = [(c, a) for c in names() for a in robots.names()]


def test_every_registered_controller_has_a_builder():
    assert sorted(c for c in names() if get(c).__module__.startswith("armbench.")) == BUILTIN


def _build(cname: str, arm_name: str) -> tuple[Controller, Any]:
    arm = ARMS[arm_name]
    try:
        ctrl = BUILD[cname](arm)
        if ctrl.output == "voltage" and not arm.has_motors:
            raise ValidationError("output_kind", f"{arm.name} has no motors for a voltage")
    except ValidationError as exc:
        assert exc.field, "a refusal must name the field"
        pytest.skip(f"{cname} refuses {arm_name}: {exc}")
    return ctrl, arm


def _ctx(arm: Any, ctrl: Controller, K: int = 40) -> SimContext:
    n = arm.n
    t = np.arange(K) * ctrl.Ts
    q0 = np.clip(np.full(n, 0.1), arm.q_min, arm.q_max)
    ref_q = q0 + 0.05 * np.sin(np.outer(t, np.ones(n)) * 20.0)
    ref_qd = 1.0 * np.cos(np.outer(t, np.ones(n)) * 20.0)
    return SimContext(
        n=n, Ts=ctrl.Ts, q0=q0, qd0=np.zeros(n), t=t, ref_q=ref_q, ref_qd=ref_qd,
        ref_qdd=np.zeros((K, n)),
    )  # fmt: skip


def _inputs(ctx: SimContext, k: int, seed: int) -> tuple[Measurement, Reference]:
    rng = np.random.default_rng(seed + 1000 * k)
    n = ctx.n
    y = Measurement(
        q=ctx.ref_q[k] + 0.01 * rng.normal(size=n),
        qd=ctx.ref_qd[k] + 0.1 * rng.normal(size=n),
        qdd=rng.normal(size=n),
    )
    r = Reference(ctx.ref_q[k].copy(), ctx.ref_qd[k].copy(), ctx.ref_qdd[k].copy(), k=k)
    return y, r


def _step(ctrl: Controller, st: Any, ctx: SimContext, k: int, seed: int = 0) -> np.ndarray:
    y, r = _inputs(ctx, k, seed)
    return np.array(ctrl.step(st, float(ctx.t[k]), y, r), dtype=float)


@pytest.mark.parametrize("cname, arm_name", CASES)
def test_contract(cname: str, arm_name: str):
    ctrl, arm = _build(cname, arm_name)
    n = arm.n
    # the one interface: Ts, output and output_kind declared once, in the base
    assert dataclasses.is_dataclass(ctrl) and isinstance(ctrl.Ts, float) and ctrl.Ts > 0
    assert ctrl.output in ("torque", "voltage") and ctrl.output == ctrl.output_kind
    assert ctrl.output in type(ctrl).outputs
    # value equality and hash work on frozen dataclasses holding arrays
    twin = BUILD[cname](arm)
    assert ctrl == twin and hash(ctrl) == hash(twin) and ctrl != object()
    assert ctrl == ctrl and len({ctrl, twin}) == 1

    ctx = _ctx(arm, ctrl)
    st = ctrl.init_state(ctx)
    u0 = _step(ctrl, st, ctx, 0)
    assert u0.shape == (n,) and np.all(np.isfinite(u0))

    # copy_state is independent: stepping the copy leaves the original as it was, so
    # the original's next command equals that of a fresh run fed the same samples
    cp = ctrl.copy_state(st)
    for k in (1, 2, 3):
        _step(ctrl, cp, ctx, k, seed=7)
    u1 = _step(ctrl, st, ctx, 1)
    fresh = ctrl.init_state(ctx)
    _step(ctrl, fresh, ctx, 0)
    np.testing.assert_array_equal(u1, _step(ctrl, fresh, ctx, 1))
    assert isinstance(ctrl.stats(st), dict)

    # closed loop, 0.2 s from a small offset, ideal sensors
    q_ref = ctx.q0
    sc = ab.Scenario(
        robot=arm, controller=ctrl, reference=tr.Constant(q_ref), duration=0.2,
        q0=q_ref + 0.02, sensors=ab.Sensors.ideal(),
    )  # fmt: skip
    res = ab.simulate(sc)
    assert res.q.shape[1] == n and np.all(np.isfinite(res.q)) and np.all(np.isfinite(res.command))


# the laws with no compiled step, and why: MPC's step is OSQP's solve (a library call is
# the point); every other law is a KernelController, so both paths are one kernel
PYTHON_ONLY = {
    "mpc-g": "its step is an OSQP solve",
}
COMPILED = sorted(set(names()) - set(PYTHON_ONLY))


def test_every_law_but_those_named_is_compiled():
    arm = ARMS["scorbot-er-v-plus"]
    have = set()
    for cname in names():
        ctrl = BUILD[cname](arm)
        if ctrl.compiled_step(ctrl.init_state(_ctx(arm, ctrl))) is not None:
            have.add(cname)
    assert set(names()) - have == set(PYTHON_ONLY)


@pytest.mark.parametrize("cname", COMPILED)
@pytest.mark.parametrize("arm_name", ["scorbot-er-v-plus", "planar-2link", "cartesian-2"])
def test_compiled_step_is_the_python_step(cname: str, arm_name: str):
    """``compiled_step(state).fn`` called directly, on its own state, gives bit for bit
    the commands of ``step`` on another state, sample after sample, and leaves the
    same memory."""
    ctrl, arm = _build(cname, arm_name)
    ctx = _ctx(arm, ctrl)
    a, b = ctrl.init_state(ctx), ctrl.init_state(ctx)
    cs = ctrl.compiled_step(b)
    assert isinstance(cs, CompiledStep)
    assert isinstance(cs.params, tuple) and len(cs.params) > 0 and len(cs.state) > 0
    table = reference_table(ctx.ref_q, ctx.ref_qd, ctx.ref_qdd)
    rows = ctrl.window_rows() if isinstance(ctrl, KernelController) else 1
    pad = np.concatenate([table, np.repeat(table[-1:], rows, axis=0)])  # the loop's padding
    yk = np.zeros(arm.n, MEASUREMENT)
    for k in range(ctx.t.size):
        y, r = _inputs(ctx, k, 3)
        ua = ctrl.step(a, float(ctx.t[k]), y, r)
        ub = np.full(arm.n, np.nan)
        yk["q"], yk["qd"], yk["qdd"] = y.q, y.qd, y.qdd
        out = cs.fn(cs.params, cs.state, k, float(ctx.t[k]), ctrl.Ts, yk, y.F, pad[k:], ub)
        assert out is None
        np.testing.assert_array_equal(ua, ub)
    # the compiled state is the Python state: stats read what fn wrote (logs as arrays)
    np.testing.assert_equal(ctrl.stats(a), ctrl.stats(b))
