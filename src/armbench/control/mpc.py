"""Predictive control with gravity compensation (MPC+G), SCORBOT paper section 3.2.

The paper's controller (Fig. 4) is one model predictive controller per joint whose voltage
is added to a gravity-compensation voltage obtained through the inverse models of the
PITTMAN motor and the belt transmission. It minimizes Eq. (10)::

    J = sum_{j=N1}^{N2} delta [y_hat(t+j|t) - w(t+j)]^2 + sum_{j=1}^{Nu} lam [du(t+j-1)]^2

subject to Eq. (9), y_min <= y <= y_max, u_min <= u <= u_max, du_min <= du <= du_max (the
printed Eq. (9) bounds ``u`` by the du limits, a typo: the third pair bounds du). Table 3
gives Ts = 1 ms and the horizons N2 = 38/14/16, Nu = 8/3/4 (base/shoulder/elbow); delta
and lam are not printed: the defaults delta = 1e6 /rad^2, lam = 1 /V^2 make 1 mrad of
predicted error per sample cost as much as a 1 V step of the voltage (chosen on a
SCORBOT-like joint: errors of ~10 urad on a 0.5 Hz motion, no chattering).

Design choices (each one a place where the paper is silent or where we deviate):

* Prediction model, per joint, a joint with its DC motor and gears (Craig Eqs. 8.27-8.32,
  inductance neglected): state x = (q, qd), input V,
  ``J_eff qdd = -B_eff qd + b V``, with ``J_eff`` = the diagonal of ``robot.mass_matrix``
  at the run's initial configuration ``ctx.q0`` (or the field ``inertia``) plus
  ``actuator.reflected_inertia``; ``B_eff`` = viscous friction + ``reflected_damping`` +
  ``emf_damping``; ``b = torque_per_volt``. Discretized exactly for a zero-order hold at
  Ts (matrix exponential). Joint coupling (off-diagonal inertia, Coriolis) is left to the
  feedback and to the disturbance estimate, as in the paper's decentralized design.
  The viscous coefficient is the slope of ``robot.friction`` between 1 and 2 rad/s (exact
  for viscous + Coulomb friction) unless the field ``viscous`` gives it. N1 = 1.
* Gravity compensation (the "+G"): the paper fitted neural networks to the inverse models
  of motors and belts; our actuator model is known, so its analytic inverse
  (``Actuator.voltage_for_torque``) is exact and is used instead. The feed-forward is::

      V_ff = voltage_for_torque(gravity_scale * (g_hat(q) + f_nl(qd_ref)), qd=0)

  with f_nl the friction *minus* its viscous part. We deliberately evaluate the inverse at
  zero speed and leave the viscous term out: the back-EMF, rotor friction and viscous
  friction are already in the MPC's linear model (B_eff), so inverting them again with the
  measured speed would count them twice (the MPC would plan against a phantom negative
  damping) and would feed the noisy speed estimate straight to the motor. What the linear
  model cannot represent (gravity, Coulomb friction) is what the feed-forward cancels, so
  with an exact model the MPC sees exactly its linear prediction model. ``gravity_scale=0``
  is the paper's first design stage, MPC without compensation.
* Identified inverse model (``inverse_model``, an :class:`InverseActuatorModel`): the
  paper's +G passes gravity through inverse models of motor and belt *fitted to data*.
  :func:`identify_inverse_model` fits ``V = a tau + b qd + c tanh(qd / v_c) + d qdd``
  per joint by least squares to an excitation run of the nominal arm (recorded voltages
  and encoder readings; tau the nominal link model's RNEA torque), so nothing is copied
  from the plant's parameters. With it the feed-forward is
  ``V_ff = gravity_scale * (a g_hat(q) + c tanh(qd_ref / v_c))`` (the speed and inertia
  terms b, d stay with the MPC's linear model, as above).
* Total command ``V = V_ff + u``; the MPC plans u. The voltage bound of Eq. (9) is on the
  total, so the QP bounds on u are shifted by V_ff (held over the horizon at its current
  value; exact for the applied first move). The box keeps its width 2 V_max whatever V_ff,
  so it is always feasible. The du bounds of Eq. (9) apply to u (the MPC's increments);
  where V_ff jumped so far that they conflict with the voltage bound, the first increment
  may exceed them (the voltage bound wins).
* The output bounds of Eq. (9) are *not* implemented. At Ts = 1 ms the first predicted
  positions hardly depend on the plan (Theta's first rows are ~1e-6 rad/V), so hard
  bounds on q over a 14-38 ms horizon are infeasible whenever the joint runs at them
  fast (measured: 155 failed QPs of 500 on a step towards a bound), and soft bounds (an
  exact L1 slack penalty, which needs a weight above 2 delta N2 |w - y_max|) left OSQP
  at its iteration limit on most samples. Joint limits belong in the reference.
* Preview: w(t+j) is read from ``ctx.ref_q``; past its end the reference holds its last
  value (``SimContext`` pads it), so the MPC starts braking N2 samples before the end of
  a run whose reference is still moving.
* Offset-free tracking. The paper's text says MPC "uses the error detected between the
  real output and the output predicted by the model to correct". We use that error to
  estimate an *input* (voltage-referred) disturbance d, constant over the horizon::

      e_k = x_k - (Ad x_{k-1} + Bd (u_{k-1} + d_{k-1})),  d_k = d_{k-1} + dist_gain * Bd^+ e_k

  A constant *output* correction (the DMC form) is not offset-free here: voltage drives
  speed, so the plant integrates, and a constant load torque makes the model drift by a
  ramp that a constant output offset cannot represent. With the input form a constant
  torque (load, gravity mismatch) is rejected without steady-state error; the estimate
  converges geometrically with factor (1 - dist_gain) per sample (the previous state is
  measured, so its error dynamics are independent of the control). ``dist_gain=0``
  disables it.
* Condensed QP: the decision variables are the Nu increments per joint, predictions
  ``Y = F x + S (u_{k-1} + d) + Theta dU``. The matrices are built once per run
  (``init_state``); each step only the linear cost term ``g = G z`` (one product with
  z = (q, qd, u_{k-1} + d, preview)) and the bounds change. Solved with OSQP,
  warm-started from the last solution; the OSQP objects live in the run state.
  ``layout="stacked"`` (default) solves one block-diagonal QP for all joints,
  ``"per_joint"`` one QP per joint (same solution: the joints share no constraint).
  Each sample runs one path, whatever the layout and whether ``dV_max`` is set: two
  compiled helpers do the per-sample algebra (:func:`_mpc_pre`: disturbance estimate,
  feed-forward, ``g`` and every row's bounds; :func:`_mpc_post`: the first increments,
  the clip, the disturbance carry) and each QP goes through ``osqp.OSQP``'s public
  ``update`` and ``solve`` (OSQP warm-starts itself, ``warm_starting``). Measured on the
  SCORBOT study's MPC+G scenario (``scorbot.scenario("MPC+G", short=True)``: Table 3
  horizons, 4000 warm steps replayed by :func:`armbench.sim.timing.controller_step_time`;
  2-core AMD EPYC VM shared with other jobs, load ~3; best of 5 repetitions): stacked
  34 us median / 95 us p99 per step, per joint 65 / 118 us. OSQP's own solve is ~6 us of
  that and its Python wrapper ~15 us per QP (``solve`` copies every info field into a
  namespace), so stacked is the default. The earlier step, which called the compiled
  solver behind the wrapper (the private ``OSQP._solver``), took 23 / 58 and 38 / 87 us
  in the same process. Repetitions that other jobs preempted had p99s of ~4 ms.
  OSQP settings: ``check_termination=5`` (default 25) lets a warm-started solve stop
  after any multiple of 5 iterations (on that scenario: 25 median, 110 at most);
  ``max_iter=500`` covers the hardest samples seen (240 iterations, during saturation)
  and bounds the worst case.
* A QP that does not return status "solved" (iteration limit, infeasible, inaccurate) is
  counted and its joints apply the previous plan shifted by one sample (the MPC's
  standard fallback, feasible when the bounds have not moved); the command is always
  clipped to +-V_max, and the largest pre-clip excess is reported.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, ClassVar, Literal, NamedTuple, Protocol

import numpy as np
import osqp
import scipy.linalg
import scipy.sparse as sp

from armbench.control import params
from armbench.control.base import (
    Controller,
    Measurement,
    Output,
    Reference,
    SimContext,
)
from armbench.control.params import Gain, param
from armbench.util.errors import ValidationError
from armbench.util.jit import (
    njit as _njit,  # the per-sample vector algebra: numpy on 3-vectors is slow
)

__all__ = [
    "InverseActuatorModel",
    "MPCGravity",
    "MPCState",
    "identify_inverse_model",
    "zoh_joint_model",
]

Layout = Literal["stacked", "per_joint"]
_SOLVED = int(osqp.SolverStatus.OSQP_SOLVED)


class StepConsts(NamedTuple):
    """Per-run constants of the step's compiled algebra (:func:`_mpc_pre`, :func:`_mpc_post`).

    The constraint rows of all QPs are concatenated in QP order (each QP: its voltage-box
    rows, then its increment rows when ``dV_max`` is set); ``row_var`` is the variable of
    each row and ``row_inc`` says which rows bound an increment rather than a voltage.
    """

    Lx: np.ndarray  # disturbance estimate d_k = carry + Lx x_k
    LAB: np.ndarray  # carry = d_{k-1} - LAB (x_{k-1}, u_{k-1} + d_{k-1})
    ff_gain: np.ndarray
    ff_visc: np.ndarray
    ref_pad: np.ndarray
    N2max: int
    G: np.ndarray
    Vmax: np.ndarray
    jidx: np.ndarray  # joint of each variable
    first: np.ndarray  # index of each joint's first increment
    is_first: np.ndarray  # (nv,) whether the variable is its joint's first increment
    two_vmax: np.ndarray
    dv_lo: np.ndarray  # (nv,) increment bounds (unused where there are no increment rows)
    dv_hi: np.ndarray
    row_var: np.ndarray
    row_inc: np.ndarray


class StepScratch(NamedTuple):
    """Scratch arrays of one step, rewritten by :func:`_mpc_pre` every sample; each QP
    reads views of ``g``, ``lo`` and ``hi``."""

    z: np.ndarray  # (q, qd, u_{k-1} + d, preview)
    g: np.ndarray  # linear cost term G z
    lo: np.ndarray  # bounds of every constraint row
    hi: np.ndarray
    zero: np.ndarray  # (n,) zeros: the feed-forward torques and carry when unused


@_njit
def _mpc_pre(c, w, q, qd, qd_ref, g_tau, fric, carry, has_carry, d_prev, u_prev, k, d, vff):  # noqa: E501  # pragma: no cover - numba
    """One sample's QP data: fills ``w.z``, the linear cost ``w.g = G z``, the bounds
    ``w.lo``/``w.hi`` of every row, the disturbance estimate ``d`` and the feed-forward
    ``vff``. ``c``: :class:`StepConsts`; ``w``: :class:`StepScratch`. Returns False, having
    written nothing, when the measurement is not finite (OSQP cannot take a NaN)."""
    z = w.z
    n = q.shape[0]
    for i in range(n):
        if not (math.isfinite(q[i]) and math.isfinite(qd[i])):
            return False
    for i in range(n):
        z[i] = q[i]
        z[n + i] = qd[i]
    for i in range(n):
        if has_carry:
            # least-squares input disturbance explaining the one-step prediction error
            acc = carry[i]
            for j in range(2 * n):
                acc += c.Lx[i, j] * z[j]
            d[i] = acc
        else:
            d[i] = d_prev[i]
        vff[i] = c.ff_gain[i] * (g_tau[i] + fric[i]) - c.ff_visc[i] * qd_ref[i]
        z[2 * n + i] = u_prev[i] + d[i]
    m = 3 * n
    for a in range(c.N2max):
        for col in range(n):
            z[m + a * n + col] = c.ref_pad[k + 1 + a, col]
    G = c.G
    for a in range(G.shape[0]):
        acc = 0.0
        for b in range(G.shape[1]):
            acc += G[a, b] * z[b]
        w.g[a] = acc
    for r in range(c.row_var.shape[0]):
        v = c.row_var[r]
        j = c.jidx[v]
        # the voltage bound on the total V_ff + u, shifted to the increments' cumulative sum
        hi = c.Vmax[j] - vff[j] - u_prev[j]
        lo = hi - c.two_vmax[v]
        if c.row_inc[r]:
            if c.is_first[v]:  # the voltage bound wins over the increment bound
                w.lo[r] = min(c.dv_lo[v], hi)
                w.hi[r] = max(c.dv_hi[v], lo)
            else:
                w.lo[r] = c.dv_lo[v]
                w.hi[r] = c.dv_hi[v]
        else:
            w.lo[r] = lo
            w.hi[r] = hi
    return True


@_njit
def _mpc_post(dU, first, u_prev, vff, Vmax, d, z, LAB, dist, carry, V, u_app):  # noqa: E501  # pragma: no cover - numba
    """Apply the first increments, clip to the supply, update the disturbance carry;
    returns the largest pre-clip excess over V_max [V]."""
    n = u_prev.shape[0]
    over = -np.inf
    for i in range(n):
        u_app[i] = u_prev[i] + dU[first[i]]
        V[i] = vff[i] + u_app[i]
        over = max(over, abs(V[i]) - Vmax[i])
    if over > 0.0:  # only by the solver tolerance, or on a fallback
        for i in range(n):
            V[i] = min(max(V[i], -Vmax[i]), Vmax[i])
            u_app[i] = V[i] - vff[i]
    if dist:
        for i in range(n):
            z[2 * n + i] = u_app[i] + d[i]
        for i in range(n):
            acc = d[i]
            for j in range(3 * n):
                acc -= LAB[i, j] * z[j]
            carry[i] = acc
    return over


def zoh_joint_model(J: float, B: float, b: float, Ts: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretization of ``J qdd = -B qd + b V``, x = (q, qd).

    Returns (Ad (2, 2), Bd (2,)) from the matrix exponential of the augmented system.
    """
    M = np.zeros((3, 3))
    M[0, 1] = 1.0
    M[1, 1] = -B / J
    M[1, 2] = b / J
    E = scipy.linalg.expm(M * Ts)
    return E[:2, :2].copy(), E[:2, 2].copy()


def _vec(value: Any, n: int) -> np.ndarray | None:
    """``value`` as a float vector of n entries (itself when it already is one), or None."""
    if type(value) is np.ndarray and value.shape == (n,) and value.dtype == np.float64:
        return value
    try:
        arr = np.asarray(value, float)
    except (TypeError, ValueError):
        return None
    return arr if arr.shape == (n,) else None


@dataclass
class _QP:
    """One OSQP problem, updated and solved through ``osqp.OSQP``'s public API: the joints
    it covers, its variables ``vsl`` and constraint rows ``rsl`` in the stacked arrays,
    views of this sample's cost term and bounds in the step's scratch, and the last
    solve's result (to warm-start a copy of the run)."""

    prob: Any
    joints: np.ndarray
    vsl: slice
    rsl: slice
    g: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    last: Any = None


@dataclass
class MPCState:
    """Run state of :class:`MPCGravity`: the per-run matrices, the OSQP objects, the
    memory of the previous sample and the counters.

    Plans are stacked: ``dU[vsl[j]]`` are joint j's Nu_j increments [V].
    """

    n: int
    Ts: float
    vsl: tuple[slice, ...]
    ysl: tuple[slice, ...]
    J: np.ndarray
    B: np.ndarray
    b: np.ndarray
    Ad: np.ndarray  # (n, 2, 2)
    Bd: np.ndarray  # (n, 2)
    V_max: np.ndarray
    fv: np.ndarray
    ff_gain: np.ndarray  # gravity_scale * dV/dtau of the inverse actuator model at qd = 0
    ff_visc: np.ndarray  # ff_gain * fv: the viscous part the model already holds
    Lx: np.ndarray  # disturbance estimate d_k = carry + Lx x_k, with
    LAB: np.ndarray  # carry = d_{k-1} - LAB (x_{k-1}, u_{k-1} + d_{k-1})
    Theta: np.ndarray  # (sum N2, nv) block diagonal
    Fy: np.ndarray  # (sum N2, 2n): free response to x = (q, qd)
    Sy: np.ndarray  # (sum N2, n): response to the held input u_{k-1} + d
    widx: np.ndarray  # (sum N2,): index into the flattened preview block
    delta_rows: np.ndarray
    lam_vars: np.ndarray
    G: np.ndarray  # linear cost term g = G z, z = (q, qd, u_{k-1} + d, w flattened)
    Hinv: np.ndarray
    jidx: np.ndarray  # joint of each variable
    first: np.ndarray  # index of each joint's first increment
    shift_idx: np.ndarray
    shift_mask: np.ndarray
    T: np.ndarray  # (nv, nv) cumulative-sum blocks: u_{k+i} - u_{k-1} = T dU
    qps: list[_QP]
    ref_pad: np.ndarray
    N2max: int
    consts: StepConsts  # of the step's compiled algebra
    work: StepScratch  # the step's scratch (the QPs hold views of it)
    # memory
    u_prev: np.ndarray
    d: np.ndarray
    dU: np.ndarray
    carry: np.ndarray | None = None
    ctx: Any = None  # the run context the state was made for (to copy it)
    V_ff: np.ndarray | None = None
    last: tuple[np.ndarray, np.ndarray, int] | None = None
    # counters
    solves: int = 0
    failures: int = 0
    fallback_steps: int = 0
    statuses: dict[str, int] = field(default_factory=dict)
    iters: list[int] = field(default_factory=list)
    max_violation: float = 0.0


class ArmModel(Protocol):
    """What the MPC reads of its model: a :class:`~armbench.model.robot.Robot`, or any
    object with these (the tests' decoupled arm)."""

    n: int
    actuators: Any

    def gravity(self, q: np.ndarray) -> np.ndarray: ...
    def friction(self, qd: np.ndarray) -> np.ndarray: ...
    def mass_matrix(self, q: np.ndarray) -> np.ndarray: ...


@dataclass(frozen=True, eq=False)
class MPCGravity(Controller):
    """Per-joint MPC on a DC-motor joint model plus gravity/friction feed-forward (MPC+G).

    Fields (per-joint values accept a scalar, broadcast to all joints):
      Ts: period [s] (Table 3: 1 ms); model: the robot (``n``, ``gravity``, ``friction``,
      ``mass_matrix``, ``actuators`` with a motor on every joint);
      N2, Nu: prediction and control horizons [samples] (Table 3: 38/14/16, 8/3/4);
      delta: output weight [1/rad^2]; lam: increment weight [1/V^2] (Eq. 10; the default
      pair makes 1 mrad of predicted error per sample cost as much as a 1 V step);
      V_max: voltage bound [V] (None: each motor's ``V_max``); dV_max: bound on the
      increments of the MPC voltage [V/sample] (None: none); gravity_scale: factor on
      the feed-forward (0: plain MPC); inertia: link inertia per joint for the model
      [kg m^2] (None: diag M(q0)); viscous: viscous friction per joint for the model
      [N m s/rad] (None: from ``model.friction``); dist_gain: gain of the
      input-disturbance estimate in [0, 1] (0: off); layout: "stacked" or "per_joint";
      eps_abs, eps_rel, max_iter, polishing: OSQP settings; osqp_options: further OSQP
      settings (a mapping; stored as sorted pairs).
    """

    model: ArmModel = params.model(
        needs=("gravity", "friction", "mass_matrix", "actuators"),
        text="the robot whose joints the MPC models (a Robot, or any object with n, gravity, "
        "friction, mass_matrix, actuators)",
    )
    N2: Gain = param(
        (38, 14, 16), unit="samples", lo=1.0, form="int or list (per joint)",
        text="prediction horizon (Table 3: 38/14/16)",
    )  # fmt: skip
    Nu: Gain = param(
        (8, 3, 4), unit="samples", lo=1.0, form="int or list (per joint)",
        text="control horizon, at most N2 (Table 3: 8/3/4)",
    )  # fmt: skip
    delta: Gain = param(
        1e6, unit="1/rad^2", text="weight of the predicted error", lo=0.0, strict=True
    )
    lam: Gain = param(
        1.0, unit="1/V^2", text="weight of the voltage increments", lo=0.0, strict=True
    )
    V_max: Gain | None = param(
        None, unit="V", text="voltage bound (none: each motor's V_max)", optional=True, lo=0.0,
        strict=True,
    )  # fmt: skip
    dV_max: Gain | None = param(
        None, unit="V/sample", text="bound on the increments of the MPC voltage (none: none)",
        optional=True, lo=0.0, strict=True,
    )  # fmt: skip
    gravity_scale: float = param(
        1.0, kind="number", text="factor on the feed-forward (0: plain MPC)", lo=0.0
    )
    inertia: Gain | None = param(
        None, unit="kg m^2", text="link inertia of the joint model (none: diag M(q0))",
        optional=True, lo=0.0,
    )  # fmt: skip
    viscous: Gain | None = param(
        None, unit="N m s/rad", text="viscous friction of the joint model (none: the model's)",
        optional=True, lo=0.0,
    )  # fmt: skip
    dist_gain: float = param(
        0.05, kind="number", text="gain of the input-disturbance estimate, 0 to 1 (0: off)",
        lo=0.0, hi=1.0,
    )  # fmt: skip
    layout: Layout = param(
        "stacked", kind="choice", choices=("stacked", "per_joint"),
        text="one QP for all joints or one per joint",
    )  # fmt: skip
    eps_abs: float = param(1e-5, kind="number", text="OSQP absolute tolerance", lo=0.0)
    eps_rel: float = param(1e-5, kind="number", text="OSQP relative tolerance", lo=0.0)
    max_iter: int = param(500, kind="integer", text="OSQP iteration limit", lo=1.0)
    polishing: bool = param(False, kind="flag", text="OSQP solution polishing")
    osqp_options: Mapping[str, Any] | tuple[tuple[str, Any], ...] | None = param(
        None, kind="other", optional=True, form="table",
        text="further OSQP settings (stored as sorted pairs)",
    )  # fmt: skip
    inverse_model: InverseActuatorModel | None = param(
        None, kind="other", optional=True, form="InverseActuatorModel",
        text="identified V(tau, qd, qdd) of motor and belt for the feed-forward (none: the "
        "model's actuators)",
    )  # fmt: skip

    name: ClassVar[str] = "mpc-g"
    summary: ClassVar[str] = (
        "Per-joint model predictive control of the motor voltage, plus gravity feed-forward."
    )
    outputs: ClassVar[tuple[Output, ...]] = ("voltage",)

    # ------------------------------------------------------------------ description
    def __post_init__(self) -> None:
        super().__post_init__()
        s = object.__setattr__
        m = self.model
        n = int(m.n)
        acts = tuple(m.actuators)
        if len(acts) != n:
            raise ValidationError("model.actuators", f"must have {n} entries, got {len(acts)}")
        for j, a in enumerate(acts):
            if a is None:
                raise ValidationError(
                    f"model.actuators[{j}]", "the MPC commands voltage: every joint needs a motor"
                )
        if self.V_max is None:  # the motors' bounds, checked as the field's
            vm = [a.motor.V_max for a in acts]
            s(self, "V_max", params.check("V_max", params.specs(self)["V_max"], vm))
        for f in ("N2", "Nu"):
            h = getattr(self, f)
            if np.any(h != np.round(h)):
                raise ValidationError(f, f"must be whole numbers of samples, got {h.tolist()}")
            h = h.astype(int)
            h.setflags(write=False)
            s(self, f, h)
        N2, Nu = self.N2, self.Nu
        if np.any(Nu > N2):
            j = int(np.argmax(Nu > N2))
            raise ValidationError(
                "Nu", f"control horizon must not exceed N2 (joint {j}: Nu={Nu[j]} > N2={N2[j]})"
            )
        if self.eps_abs == 0 and self.eps_rel == 0:
            raise ValidationError("eps_abs", "eps_abs and eps_rel cannot both be 0")
        try:
            opts = dict(self.osqp_options or {})
        except (TypeError, ValueError):
            raise ValidationError("osqp_options", "must be a mapping of OSQP settings") from None
        try:  # let OSQP judge the settings once, here, rather than at the first run
            osqp.OSQP().setup(
                sp.csc_matrix(np.eye(1)),
                np.zeros(1),
                sp.csc_matrix(np.eye(1)),
                -np.ones(1),
                np.ones(1),
                **self._settings(opts),
            )
        except (ValueError, TypeError, AssertionError, osqp.OSQPException) as exc:
            raise ValidationError("osqp_options", f"rejected by OSQP: {exc}") from None
        s(self, "osqp_options", tuple(sorted(opts.items())))  # immutable and picklable
        im = self.inverse_model
        if im is not None and not (isinstance(im, InverseActuatorModel) and im.a.size == n):
            raise ValidationError(
                "inverse_model", f"must be an InverseActuatorModel of {n} joints, got {im!r}"
            )

    def _ff_friction(self, qd_ref: np.ndarray) -> np.ndarray:
        """The friction torque the feed-forward cancels: the identified Coulomb voltage
        over the identified gain (inverse model), else the model's friction."""
        im = self.inverse_model
        if im is None:
            return self.model.friction(qd_ref)
        return im.c / im.a * np.tanh(qd_ref / im.vc)

    def _settings(self, extra: Mapping[str, Any] | None = None) -> dict[str, Any]:
        """OSQP settings: ours, then ``osqp_options`` (or ``extra``) on top."""
        out: dict[str, Any] = dict(
            verbose=False,
            warm_starting=True,
            eps_abs=self.eps_abs,
            eps_rel=self.eps_rel,
            max_iter=self.max_iter,
            polishing=bool(self.polishing),
            check_termination=5,
        )
        out.update(dict(self.osqp_options or ()) if extra is None else extra)
        return out

    # ------------------------------------------------------------------ run state
    def joint_models(self, q0: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(J_eff, B_eff, b) per joint for the prediction model at the nominal ``q0``."""
        m = self.model
        n = int(m.n)
        acts = tuple(m.actuators)
        if self.inertia is None:
            Jl = np.diag(np.asarray(m.mass_matrix(np.asarray(q0, float)), float)).copy()
        else:
            Jl = np.asarray(self.inertia, float)
        if self.viscous is None:
            fv = np.asarray(m.friction(np.full(n, 2.0)), float) - np.asarray(
                m.friction(np.full(n, 1.0)), float
            )
        else:
            fv = np.asarray(self.viscous, float)
        J = Jl + np.array([a.reflected_inertia for a in acts])
        B = fv + np.array([a.reflected_damping + a.emf_damping for a in acts])
        b = np.array([a.torque_per_volt for a in acts])
        if not np.all(np.isfinite(J)) or np.any(J <= 0):
            raise ValidationError("inertia", f"effective joint inertia must be > 0, got {J}")
        if not np.all(np.isfinite(B)) or np.any(B < 0):
            raise ValidationError("viscous", f"effective joint damping must be >= 0, got {B}")
        return J, B, b

    def init_state(self, ctx: SimContext) -> MPCState:
        n = int(self.model.n)
        if int(ctx.n) != n:
            raise ValidationError("ctx.n", f"the model has {n} joints, the run {ctx.n}")
        if not math.isclose(float(ctx.Ts), self.Ts, rel_tol=1e-9):
            raise ValidationError("Ts", f"is {self.Ts:g} s but the run samples at {ctx.Ts:g} s")
        ref = np.asarray(ctx.ref_q, float)
        if ref.ndim != 2 or ref.shape[1] != n or ref.shape[0] < 1:
            raise ValidationError("ctx.ref_q", f"must have shape (K, {n}), got {ref.shape}")
        N2 = np.asarray(self.N2)
        Nu = np.asarray(self.Nu)
        N2max = int(N2.max())
        J, B, b = self.joint_models(ctx.q0)
        fv = B - np.array([a.reflected_damping + a.emf_damping for a in self.model.actuators])

        nv, ny = int(Nu.sum()), int(N2.sum())
        voff = np.concatenate([[0], np.cumsum(Nu)])
        yoff = np.concatenate([[0], np.cumsum(N2)])
        vsl = tuple(slice(int(voff[j]), int(voff[j + 1])) for j in range(n))
        ysl = tuple(slice(int(yoff[j]), int(yoff[j + 1])) for j in range(n))
        Ad = np.zeros((n, 2, 2))
        Bd = np.zeros((n, 2))
        Theta = np.zeros((ny, nv))
        Fy = np.zeros((ny, 2 * n))
        Sy = np.zeros((ny, n))
        T = np.zeros((nv, nv))
        widx = np.zeros(ny, dtype=int)
        for j in range(n):
            Ad[j], Bd[j] = zoh_joint_model(J[j], B[j], b[j], self.Ts)
            N2j, Nuj = int(N2[j]), int(Nu[j])
            # Markov parameters h_i = C Ad^i Bd and free response rows C Ad^(i+1)
            h = np.zeros(N2j)
            F = np.zeros((N2j, 2))
            P = np.eye(2)
            for i in range(N2j):
                h[i] = (P @ Bd[j])[0]
                P = Ad[j] @ P
                F[i] = P[0]
            step = np.cumsum(h)  # step[i]: output at i+1 to a unit input held from 0
            th = np.zeros((N2j, Nuj))
            for lcol in range(Nuj):
                th[lcol:, lcol] = step[: N2j - lcol]
            Theta[ysl[j], vsl[j]] = th
            Fy[ysl[j], j] = F[:, 0]
            Fy[ysl[j], n + j] = F[:, 1]
            Sy[ysl[j], j] = step
            T[vsl[j], vsl[j]] = np.tril(np.ones((Nuj, Nuj)))
            widx[ysl[j]] = np.arange(N2j) * n + j
        delta_rows = np.repeat(np.asarray(self.delta), N2)
        lam_vars = np.repeat(np.asarray(self.lam), Nu)
        TD = Theta.T * delta_rows
        H = 2.0 * (TD @ Theta + np.diag(lam_vars))
        H = 0.5 * (H + H.T)
        Wsel = np.zeros((ny, N2max * n))
        Wsel[np.arange(ny), widx] = 1.0
        jidx = np.repeat(np.arange(n), Nu)
        first = voff[:-1].astype(int)
        shift_idx = np.arange(nv) + 1
        shift_mask = np.ones(nv)
        last = voff[1:] - 1
        shift_idx[last] = last  # any valid index; masked to zero
        shift_mask[last] = 0.0

        groups = [np.arange(n)] if self.layout == "stacked" else [np.array([j]) for j in range(n)]
        # constraint rows of all QPs, in QP order: each QP's voltage box, then its increments
        inc = self.dV_max is not None
        row_var: list[np.ndarray] = []
        row_inc: list[np.ndarray] = []
        spans = []
        for g in groups:
            v = slice(int(vsl[g[0]].start), int(vsl[g[-1]].stop))
            ids = np.arange(v.start, v.stop)
            start = sum(r.size for r in row_var)
            row_var.append(ids)
            row_inc.append(np.zeros(ids.size, bool))
            if inc:
                row_var.append(ids)
                row_inc.append(np.ones(ids.size, bool))
            spans.append((g, v, slice(start, sum(r.size for r in row_var))))
        n_rows = sum(r.size for r in row_var)
        work = StepScratch(
            z=np.zeros(3 * n + N2max * n),
            g=np.zeros(nv),
            lo=np.zeros(n_rows),
            hi=np.zeros(n_rows),
            zero=np.zeros(n),
        )
        qps = []
        settings = self._settings()
        for g, v, rs in spans:
            rows = [T[v, v]]
            if inc:
                rows.append(np.eye(v.stop - v.start))
            A = sp.csc_matrix(np.vstack(rows))
            Pm = sp.csc_matrix(np.triu(H[v, v]))
            prob = osqp.OSQP()
            m_rows = A.shape[0]
            prob.setup(Pm, np.zeros(Pm.shape[0]), A, -np.ones(m_rows), np.ones(m_rows), **settings)
            qps.append(
                _QP(prob=prob, joints=g, vsl=v, rsl=rs, g=work.g[v], lo=work.lo[rs], hi=work.hi[rs])
            )

        ref_pad = np.vstack([ref, np.repeat(ref[-1:], N2max + 1, axis=0)])
        # At qd = 0 the inverse actuator model is linear in the torque (R / (N Kt)), so it
        # is evaluated once per joint and applied as a gain.
        acts = tuple(self.model.actuators)
        if self.inverse_model is not None:  # identified from data, not the model's constants
            ff_gain = self.gravity_scale * np.asarray(self.inverse_model.a, float)
        else:
            ff_gain = self.gravity_scale * np.array([a.voltage_for_torque(1.0, 0.0) for a in acts])
        # the viscous part the feed-forward must not count twice; the identified path
        # feeds only gravity and Coulomb terms, so it has none to subtract
        ff_visc = ff_gain * fv if self.inverse_model is None else np.zeros(n)
        # input-disturbance estimate as matrices on x = (q, qd): d += L (x - Ad x_prev - Bd ub)
        Abig = np.zeros((2 * n, 2 * n))
        Bbig = np.zeros((2 * n, n))
        L = np.zeros((n, 2 * n))
        for j in range(n):
            ix = [j, n + j]
            Abig[np.ix_(ix, ix)] = Ad[j]
            Bbig[ix, j] = Bd[j]
            L[j, ix] = self.dist_gain * Bd[j] / (Bd[j] @ Bd[j])
        LAB = np.hstack([L @ Abig, L @ Bbig])
        G = 2.0 * np.hstack([TD @ Fy, TD @ Sy, -TD @ Wsel])
        Vmax = np.asarray(self.V_max, float)
        dv = np.zeros(nv) if self.dV_max is None else np.asarray(self.dV_max, float)[jidx]
        is_first = np.zeros(nv, bool)
        is_first[first] = True
        consts = StepConsts(
            Lx=L,
            LAB=LAB,
            ff_gain=ff_gain,
            ff_visc=ff_visc,
            ref_pad=ref_pad,
            N2max=N2max,
            G=G,
            Vmax=Vmax,
            jidx=jidx.astype(np.int64),
            first=first.astype(np.int64),
            is_first=is_first,
            two_vmax=2.0 * Vmax[jidx],
            dv_lo=-dv,
            dv_hi=dv.copy(),
            row_var=np.concatenate(row_var).astype(np.int64),
            row_inc=np.concatenate(row_inc),
        )
        return MPCState(
            ctx=ctx,
            n=n,
            Ts=self.Ts,
            vsl=vsl,
            ysl=ysl,
            J=J,
            B=B,
            b=b,
            Ad=Ad,
            Bd=Bd,
            V_max=Vmax,
            fv=fv,
            ff_gain=ff_gain,
            ff_visc=ff_visc,
            Lx=L,
            LAB=LAB,
            Theta=Theta,
            Fy=Fy,
            Sy=Sy,
            widx=widx,
            delta_rows=delta_rows,
            lam_vars=lam_vars,
            G=G,
            Hinv=np.linalg.inv(H),
            jidx=jidx,
            first=first,
            shift_idx=shift_idx,
            shift_mask=shift_mask,
            T=T,
            qps=qps,
            ref_pad=ref_pad,
            N2max=N2max,
            consts=consts,
            work=work,
            u_prev=np.zeros(n),
            d=np.zeros(n),
            dU=np.zeros(nv),
        )

    # ------------------------------------------------------------------ one sample
    def _prepare(
        self, st: MPCState, y: Measurement, r: Reference
    ) -> tuple[np.ndarray, np.ndarray, int]:
        """(d, V_ff, k) for this sample, with the QPs' data (``st.work``: z, the cost term
        g = G z, the bounds) filled by :func:`_mpc_pre`; changes nothing else."""
        n = st.n
        k = int(r.k)
        if not 0 <= k < st.ref_pad.shape[0] - st.N2max - 1:
            raise ValidationError("r.k", f"sample index {k} is outside the run's reference")
        q, qd = _vec(y.q, n), _vec(y.qd, n)
        if q is None or qd is None:
            raise ValidationError("y", f"q and qd must be {n} numbers each")
        qd_ref = _vec(r.qd, n)
        if qd_ref is None:
            raise ValidationError("r", f"qd must be {n} numbers")
        w = st.work
        if self.gravity_scale != 0.0:
            g_tau, fric = self.model.gravity(q), self._ff_friction(qd_ref)
        else:
            g_tau = fric = w.zero
        carry = st.carry
        d, vff = np.empty(n), np.empty(n)
        finite = _mpc_pre(
            st.consts, w, q, qd, qd_ref, g_tau, fric, w.zero if carry is None else carry,
            carry is not None, st.d, st.u_prev, k, d, vff,
        )  # fmt: skip
        if not finite:
            raise ValidationError("y", f"measurement is not finite: q={y.q!r}, qd={y.qd!r}")
        return d, vff, k

    def copy_state(self, state: MPCState) -> MPCState:
        """A copy for a branched run: fresh OSQP problems (solver objects cannot be
        copied) with every array of the run's memory copied, warm-started from the last
        solve, so the branch continues as the original would."""
        import copy
        from dataclasses import fields

        new = self.init_state(state.ctx)
        for f in fields(MPCState):
            if f.name not in ("qps", "consts", "work", "ctx"):
                setattr(new, f.name, copy.deepcopy(getattr(state, f.name)))
        for old_qp, new_qp in zip(state.qps, new.qps, strict=True):
            if old_qp.last is not None:
                new_qp.prob.warm_start(x=np.array(old_qp.last.x), y=np.array(old_qp.last.y))
        return new

    def step(self, state: MPCState, t: float, y: Measurement, r: Reference) -> np.ndarray:
        """One sample, the same for every layout: the QPs' data from :func:`_mpc_pre`, one
        OSQP update and solve per QP (the shifted plan where one fails), the command from
        :func:`_mpc_post`."""
        st = state
        d, vff, k = self._prepare(st, y, r)
        n = st.n
        w = st.work
        z = w.z
        dU = np.empty(st.dU.size)
        fallback = False
        for qp in st.qps:
            qp.prob.update(q=qp.g, l=qp.lo, u=qp.hi)
            res = qp.prob.solve(raise_error=False)
            qp.last = res
            info = res.info
            st.solves += 1
            st.iters.append(info.iter)
            st.statuses[info.status] = st.statuses.get(info.status, 0) + 1
            v = qp.vsl
            if info.status_val == _SOLVED:
                dU[v] = res.x
            else:  # the fallback: the last plan, shifted by one sample
                st.failures += 1
                fallback = True
                dU[v] = st.dU[st.shift_idx[v]] * st.shift_mask[v]
        st.fallback_steps += fallback
        st.last = (z[: 2 * n].copy(), z[2 * n : 3 * n].copy(), k)
        dist = self.dist_gain > 0.0
        if dist and st.carry is None:
            st.carry = np.zeros(n)
        c = st.consts
        V, u_app = np.empty(n), np.empty(n)
        over = _mpc_post(
            dU, c.first, st.u_prev, vff, c.Vmax, d, z, c.LAB, dist,
            st.carry if st.carry is not None else w.zero, V, u_app,
        )  # fmt: skip
        if over > 0.0:
            st.max_violation = max(st.max_violation, float(over))
        st.u_prev = u_app
        st.d = d
        st.dU = dU
        st.V_ff = vff
        return V

    # ------------------------------------------------------------------ analysis
    def unconstrained_solution(self, state: MPCState, y: Measurement, r: Reference) -> np.ndarray:
        """The stacked increments that minimize Eq. (10) without constraints at this sample,
        ``-H^-1 g`` (closed form); does not change ``state``."""
        self._prepare(state, y, r)
        return -state.Hinv @ state.work.g

    def predict(self, state: MPCState, dU: np.ndarray) -> list[np.ndarray]:
        """Predicted q over each joint's horizon for the increments ``dU`` (stacked), from
        the last step's state, held input and disturbance estimate (Y = F x + S u + Theta dU).
        """
        if state.last is None:
            raise ValidationError("state", "no step has been taken yet")
        x, ub, _ = state.last
        Y = state.Fy @ x + state.Sy @ ub + state.Theta @ np.asarray(dU, float)
        return [Y[s] for s in state.ysl]

    def plan_cost(self, state: MPCState, dU: np.ndarray) -> float:
        """Eq. (10) for the increments ``dU`` (stacked) at the last step's sample."""
        dU = np.asarray(dU, float)
        if state.last is None:
            raise ValidationError("state", "no step has been taken yet")
        k = state.last[2]
        Y = np.concatenate(self.predict(state, dU))
        w = state.ref_pad[k + 1 : k + 1 + state.N2max].ravel()[state.widx]
        return float(state.delta_rows @ (Y - w) ** 2 + state.lam_vars @ dU**2)

    def shifted_plan(self, state: MPCState) -> np.ndarray:
        """The last plan shifted by one sample (each joint's increments moved up, 0 last)."""
        return state.dU[state.shift_idx] * state.shift_mask

    def stats(self, state: MPCState) -> dict[str, Any]:
        """Solver counts (``solves`` = QPs solved, ``failures`` = QPs not "solved",
        ``fallback_steps`` = samples that used a shifted plan, ``statuses`` by OSQP status
        text), ADMM iterations, the largest pre-clip excess over V_max [V] and the final
        input-disturbance estimate [V]: reproducible figures only. Wall-clock time (OSQP's
        ``run_time``, the whole step) is measured apart, by
        :func:`armbench.sim.timing.controller_step_time`."""
        return {
            "layout": self.layout,
            "qps_per_step": len(state.qps),
            "solves": state.solves,
            "failures": state.failures,
            "fallback_steps": state.fallback_steps,
            "statuses": dict(state.statuses),
            "iterations": {
                "median": float(np.median(state.iters)) if state.iters else math.nan,
                "max": int(max(state.iters)) if state.iters else 0,
            },
            "max_bound_violation_V": state.max_violation,
            "disturbance_V": state.d.tolist(),
        }


@dataclass(frozen=True, eq=False)
class InverseActuatorModel:
    """An inverse model of motor and belt per joint, identified from data (module doc):
    ``V = a tau + b qd + c tanh(qd / vc) + d qdd`` [V] for the joint torque ``tau`` the link
    needs. ``rmse`` [V]: the fit's residual per joint; ``samples``: how many it used."""

    a: np.ndarray
    b: np.ndarray
    c: np.ndarray
    d: np.ndarray
    vc: float
    rmse: np.ndarray
    samples: int

    def voltage(self, tau: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
        return self.a * tau + self.b * qd + self.c * np.tanh(qd / self.vc) + self.d * qdd

    def to_dict(self) -> dict[str, Any]:
        return {
            k: (np.asarray(getattr(self, k)).tolist())
            for k in ("a", "b", "c", "d", "vc", "rmse", "samples")
        }

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> InverseActuatorModel:
        arr = {k: np.asarray(d[k], float) for k in ("a", "b", "c", "d", "rmse")}
        return cls(vc=float(d["vc"]), samples=int(d["samples"]), **arr)


def identify_inverse_model(
    t: np.ndarray,
    voltage: np.ndarray,
    q_meas: np.ndarray,
    model: Any,
    *,
    vc: float = 0.02,
    smooth: float = 0.02,
    skip: float = 0.5,
) -> InverseActuatorModel:
    """Least-squares fit of :class:`InverseActuatorModel` to recorded data: ``voltage``
    (K, n) applied and ``q_meas`` (K, n) the encoder readings at times ``t``. Speeds and
    accelerations come from the readings by a centred moving average over ``smooth``
    seconds and central differences (offline, non-causal: allowed in identification);
    ``tau`` is ``model``'s rigid-body RNEA torque at (q, qd, qdd), friction excluded, so the
    fit sees only what a motor-and-belt model must explain. The first and last ``skip``
    seconds are dropped (filter edges); ``vc`` is the width of the fitted Coulomb term."""
    t = np.asarray(t, float)
    V = np.asarray(voltage, float)
    Q = np.asarray(q_meas, float)
    if V.shape != Q.shape or V.ndim != 2 or V.shape[0] != t.size:
        raise ValidationError("voltage", f"voltage {V.shape} and q_meas {Q.shape} must be (K, n)")
    h = float(np.median(np.diff(t)))
    w = max(1, int(round(smooth / h)))
    kern = np.ones(w) / w
    Qs = np.stack([np.convolve(Q[:, j], kern, mode="same") for j in range(Q.shape[1])], 1)
    Qd = np.gradient(Qs, h, axis=0)
    Qd = np.stack([np.convolve(Qd[:, j], kern, mode="same") for j in range(Q.shape[1])], 1)
    Qdd = np.gradient(Qd, h, axis=0)
    keep = (t >= t[0] + skip) & (t <= t[-1] - skip)
    idx = np.flatnonzero(keep)[:: max(1, int(round(0.002 / h)))]
    if idx.size < 50:
        raise ValidationError("t", "too short a record to identify from")
    n = Q.shape[1]
    tau = np.array([model.inverse_dynamics(Qs[k], Qd[k], Qdd[k]) - model.friction(Qd[k])
                    for k in idx])  # fmt: skip
    coef = np.zeros((4, n))
    rmse = np.zeros(n)
    for j in range(n):
        A = np.stack([tau[:, j], Qd[idx, j], np.tanh(Qd[idx, j] / vc), Qdd[idx, j]], axis=1)
        x, *_ = np.linalg.lstsq(A, V[idx, j], rcond=None)
        coef[:, j] = x
        rmse[j] = float(np.sqrt(np.mean((A @ x - V[idx, j]) ** 2)))
    return InverseActuatorModel(
        a=coef[0], b=coef[1], c=coef[2], d=coef[3], vc=vc, rmse=rmse, samples=int(idx.size)
    )
