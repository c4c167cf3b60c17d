"""The plant: the true arm with, per joint, its actuator path, integrated over one sample.

Per joint j the applied torque is (Craig Eqs. 8.29-8.32; SCORBOT paper Fig. 3)::

    voltage command (mode 1):  V = clip(u, +-V_max)
        quasi-static:  i = clip((V - Ke N qd) / R, +-I_max)
        with L:        L di/dt = V - R i - Ke N qd        (current is plant state)
    torque command (mode 2):   an ideal current loop: i = clip(u / (N Kt), +-I_max); if the
        voltage it needs, R i + Ke N qd, exceeds V_max, the voltage saturates and
        i = (+-V_max - Ke N qd) / R
    no actuator (mode 0):      tau = clip(u, +-tau_max)
    tau_joint = N Kt i - N^2 Bm qd

and the link dynamics, with the rotor inertia N^2 Jm reflected to the joint as armature::

    (M(q) + diag(N^2 Jm)) qdd + C(q, qd) qd + g(q) + F(qd) = tau_joint + tau_ext

The default is the quasi-static armature (``inductance=False``): the SCORBOT's Pittman
motors have L / R = 0.74 ms, below the 1 ms sample, so the current settles within a sample,
and dropping the stiff electrical state lets one RK4 step per sample stay accurate.

Integration: fixed-step classical RK4, ``substeps`` steps per controller sample (zero-order
hold on the command). The forward dynamics inside the loop are an articulated-body
algorithm (Featherstone 2008, Table 7.1) compiled with numba over the model that
Pinocchio holds (joint placements, axes, spatial inertias, armature): the same model, not a
copy of the data, and ``tests/test_plant.py`` checks it against ``pinocchio.aba``. Where
numba is missing the loop calls ``pinocchio.aba`` (engine ``"pinocchio"``), about 5x slower.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .errors import ValidationError
from .jit import HAVE_NUMBA
from .jit import njit as _njit
from .robot import Robot

# column layout of the per-joint actuator table
MODE, NR, KT, KE, RES, IND, BM, VMAX, IMAX, TAUMAX, FV, FCP, FCN = range(13)
NCOL = 13


@dataclass(frozen=True)
class PlantOptions:
    """substeps: RK4 steps per controller sample; inductance: simulate the armature
    current (else quasi-static); max_speed: |qd| beyond which the run is declared
    diverged [rad/s or m/s] (default 50x each joint's qd_max); engine: "numba" (compiled
    ABA, default when numba is installed) or "pinocchio"."""

    substeps: int = 1
    inductance: bool = False
    max_speed: float | None = None
    engine: str | None = None

    def __post_init__(self) -> None:
        if not (isinstance(self.substeps, int) and self.substeps >= 1):
            raise ValidationError(
                "plant.substeps", f"must be an integer >= 1, got {self.substeps!r}"
            )
        if self.max_speed is not None and not self.max_speed > 0:
            raise ValidationError("plant.max_speed", f"must be positive, got {self.max_speed!r}")
        if self.engine not in (None, "numba", "pinocchio"):
            raise ValidationError(
                "plant.engine", f"must be 'numba' or 'pinocchio', got {self.engine!r}"
            )
        if self.engine == "numba" and not HAVE_NUMBA:
            raise ValidationError("plant.engine", "numba is not installed (pip install numba)")


class PlantModel:
    """Flat arrays describing the true arm for the compiled loop, built from Pinocchio."""

    def __init__(self, robot: Robot, mode: int):
        m = robot.model_actuated
        n = robot.n
        self.n = n
        self.robot = robot
        self.R = np.zeros((n, 3, 3))
        self.p = np.zeros((n, 3))
        self.axis = np.zeros((n, 3))
        self.jtype = np.zeros(n, dtype=np.int64)
        self.I6 = np.zeros((n, 6, 6))
        for j in range(n):
            M = m.jointPlacements[j + 1]
            self.R[j] = M.rotation
            self.p[j] = M.translation
            lk = robot.links[j]
            self.axis[j] = lk.axis
            self.jtype[j] = 0 if lk.joint_type == "revolute" else 1
            Y = m.inertias[j + 1]
            c = np.asarray(Y.lever)
            cx = np.array([[0, -c[2], c[1]], [c[2], 0, -c[0]], [-c[1], c[0], 0]])
            # spatial inertia at the joint origin, Featherstone order (angular; linear)
            self.I6[j, :3, :3] = np.asarray(Y.inertia) + Y.mass * cx @ cx.T
            self.I6[j, :3, 3:] = Y.mass * cx
            self.I6[j, 3:, :3] = Y.mass * cx.T
            self.I6[j, 3:, 3:] = Y.mass * np.eye(3)
        self.armature = np.asarray(m.armature, dtype=float).copy()
        self.a0 = np.zeros(6)
        self.a0[3:] = -robot.gravity_acc  # base acceleration that stands for gravity
        act = np.zeros((n, NCOL))
        for j, (lk, a) in enumerate(zip(robot.links, robot.actuators, strict=True)):
            act[j, FV], act[j, FCP], act[j, FCN] = lk.Fv, lk.Fc_pos, lk.Fc_neg
            act[j, TAUMAX] = lk.tau_max
            if a is None or mode == 0:
                act[j, MODE] = 0
                continue
            mo = a.motor
            act[j, MODE] = mode
            act[j, NR], act[j, KT], act[j, KE], act[j, RES] = a.ratio, mo.Kt, mo.Ke, mo.R
            act[j, IND], act[j, BM], act[j, VMAX], act[j, IMAX] = mo.L, mo.Bm, mo.V_max, mo.I_max
        self.act = act
        self.ivs = 1.0 / robot.coulomb_velocity

    def packed(self, max_speed: np.ndarray) -> np.ndarray:
        """The model as one flat array for the compiled step (see ``_model_views``)."""
        parts = [
            np.array([self.n], float),
            self.R.ravel(),
            self.p.ravel(),
            self.axis.ravel(),
            self.jtype.astype(float),
            self.I6.ravel(),
            self.armature,
            self.a0,
            self.act.ravel(),
            np.array([self.ivs]),
            np.asarray(max_speed, float),
        ]
        return np.concatenate(parts)


_WS_SHAPES = lambda n: (  # noqa: E731
    (n, 6, 6),
    (n, 6),
    (n, 6),
    (n, 6, 6),
    (n, 6),
    (n, 6),
    (n,),
    (n,),
    (n, 6),
    (3, 3),
    (3,),
    (3, 3),
    (3,),
    (6,),
    (6,),
    (6, 6),
    (6,),
    (6, 6),
    (6,),
    (6,),
    (3, n),
    (16, n),
)


def make_workspace(n: int) -> np.ndarray:
    """Scratch memory for the compiled loop, one flat array allocated once per run (one
    argument is cheaper to dispatch than twenty)."""
    return np.zeros(sum(int(np.prod(s)) for s in _WS_SHAPES(n)))


@_njit
def _ws_views(ws, n):  # pragma: no cover - numba
    o = 0
    X = ws[o : o + 36 * n].reshape((n, 6, 6))
    o += 36 * n
    v = ws[o : o + 6 * n].reshape((n, 6))
    o += 6 * n
    c = ws[o : o + 6 * n].reshape((n, 6))
    o += 6 * n
    IA = ws[o : o + 36 * n].reshape((n, 6, 6))
    o += 36 * n
    pA = ws[o : o + 6 * n].reshape((n, 6))
    o += 6 * n
    U = ws[o : o + 6 * n].reshape((n, 6))
    o += 6 * n
    D = ws[o : o + n]
    o += n
    u = ws[o : o + n]
    o += n
    S = ws[o : o + 6 * n].reshape((n, 6))
    o += 6 * n
    Rj = ws[o : o + 9].reshape((3, 3))
    o += 9
    pj = ws[o : o + 3]
    o += 3
    Rt = ws[o : o + 9].reshape((3, 3))
    o += 9
    pt = ws[o : o + 3]
    o += 3
    vp = ws[o : o + 6]
    o += 6
    h = ws[o : o + 6]
    o += 6
    Ia = ws[o : o + 36].reshape((6, 6))
    o += 36
    pa = ws[o : o + 6]
    o += 6
    T = ws[o : o + 36].reshape((6, 6))
    o += 36
    ap = ws[o : o + 6]
    o += 6
    aprev = ws[o : o + 6]
    o += 6
    w = ws[o : o + 3 * n].reshape((3, n))
    o += 3 * n
    K = ws[o : o + 16 * n].reshape((16, n))
    return (X, v, c, IA, pA, U, D, u, S, Rj, pj, Rt, pt, vp, h, Ia, pa, T, ap, aprev, w, K)


@_njit
def _model_views(model):  # pragma: no cover - numba
    n = int(model[0])
    o = 1
    R = model[o : o + 9 * n].reshape((n, 3, 3))
    o += 9 * n
    p = model[o : o + 3 * n].reshape((n, 3))
    o += 3 * n
    axis = model[o : o + 3 * n].reshape((n, 3))
    o += 3 * n
    jtype = model[o : o + n]
    o += n
    I6 = model[o : o + 36 * n].reshape((n, 6, 6))
    o += 36 * n
    armature = model[o : o + n]
    o += n
    a0 = model[o : o + 6]
    o += 6
    act = model[o : o + NCOL * n].reshape((n, NCOL))
    o += NCOL * n
    ivs = model[o]
    o += 1
    max_speed = model[o : o + n]
    return R, p, axis, jtype, I6, armature, a0, act, ivs, max_speed


@_njit
def _aba(n, R, p, axis, jtype, I6, armature, a0, q, qd, tau, out, ws):  # pragma: no cover - numba
    """Articulated-body algorithm, Featherstone (2008) Table 7.1, serial chain of 1-DOF
    joints; spatial vectors (angular; linear) in joint coordinates."""
    X, v, c, IA, pA, U, D, u, S, Rj, pj, Rt, pt, vp, h, Ia, pa, T, ap, aprev = ws[:20]  # views
    for i in range(n):
        ax0, ax1, ax2 = axis[i, 0], axis[i, 1], axis[i, 2]
        for a in range(3):
            pj[a] = 0.0
            S[i, a] = 0.0
            S[i, a + 3] = 0.0
        if jtype[i] == 0:
            s, co = math.sin(q[i]), math.cos(q[i])
            t = 1.0 - co
            Rj[0, 0] = co + ax0 * ax0 * t
            Rj[0, 1] = ax0 * ax1 * t - ax2 * s
            Rj[0, 2] = ax0 * ax2 * t + ax1 * s
            Rj[1, 0] = ax1 * ax0 * t + ax2 * s
            Rj[1, 1] = co + ax1 * ax1 * t
            Rj[1, 2] = ax1 * ax2 * t - ax0 * s
            Rj[2, 0] = ax2 * ax0 * t - ax1 * s
            Rj[2, 1] = ax2 * ax1 * t + ax0 * s
            Rj[2, 2] = co + ax2 * ax2 * t
            S[i, 0], S[i, 1], S[i, 2] = ax0, ax1, ax2
        else:
            for a in range(3):
                for b in range(3):
                    Rj[a, b] = 1.0 if a == b else 0.0
            pj[0], pj[1], pj[2] = ax0 * q[i], ax1 * q[i], ax2 * q[i]
            S[i, 3], S[i, 4], S[i, 5] = ax0, ax1, ax2
        # child pose in parent: rotation Rt = R_T R_J, origin pt = p_T + R_T p_J
        for a in range(3):
            pt[a] = p[i, a]
            for b in range(3):
                pt[a] += R[i, a, b] * pj[b]
                acc = 0.0
                for k in range(3):
                    acc += R[i, a, k] * Rj[k, b]
                Rt[a, b] = acc
        # X = [E 0; -E px E], E = Rt^T
        for a in range(3):
            for b in range(3):
                X[i, a, b] = Rt[b, a]
                X[i, a + 3, b + 3] = Rt[b, a]
        # -E px: column b of px is p x e_b
        for a in range(3):
            e0, e1, e2 = Rt[0, a], Rt[1, a], Rt[2, a]  # row a of E
            # (E px)[a, b] = sum_k E[a,k] px[k,b]; px = [[0,-p2,p1],[p2,0,-p0],[-p1,p0,0]]
            X[i, a + 3, 0] = -(e1 * pt[2] - e2 * pt[1])
            X[i, a + 3, 1] = -(-e0 * pt[2] + e2 * pt[0])
            X[i, a + 3, 2] = -(e0 * pt[1] - e1 * pt[0])
        for a in range(6):
            vp[a] = v[i - 1, a] if i > 0 else 0.0
        for a in range(6):
            acc = 0.0
            for b in range(6):
                acc += X[i, a, b] * vp[b]
            v[i, a] = acc + S[i, a] * qd[i]
        # c = v x (S qd)  (motion cross product)
        w0, w1, w2, l0, l1, l2 = v[i, 0], v[i, 1], v[i, 2], v[i, 3], v[i, 4], v[i, 5]
        m0, m1, m2 = S[i, 0] * qd[i], S[i, 1] * qd[i], S[i, 2] * qd[i]
        n0, n1, n2 = S[i, 3] * qd[i], S[i, 4] * qd[i], S[i, 5] * qd[i]
        c[i, 0] = w1 * m2 - w2 * m1
        c[i, 1] = w2 * m0 - w0 * m2
        c[i, 2] = w0 * m1 - w1 * m0
        c[i, 3] = w1 * n2 - w2 * n1 + l1 * m2 - l2 * m1
        c[i, 4] = w2 * n0 - w0 * n2 + l2 * m0 - l0 * m2
        c[i, 5] = w0 * n1 - w1 * n0 + l0 * m1 - l1 * m0
        for a in range(6):
            for b in range(6):
                IA[i, a, b] = I6[i, a, b]
        # pA = v x* (I v)  (force cross product)
        for a in range(6):
            acc = 0.0
            for b in range(6):
                acc += I6[i, a, b] * v[i, b]
            h[a] = acc
        pA[i, 0] = w1 * h[2] - w2 * h[1] + l1 * h[5] - l2 * h[4]
        pA[i, 1] = w2 * h[0] - w0 * h[2] + l2 * h[3] - l0 * h[5]
        pA[i, 2] = w0 * h[1] - w1 * h[0] + l0 * h[4] - l1 * h[3]
        pA[i, 3] = w1 * h[5] - w2 * h[4]
        pA[i, 4] = w2 * h[3] - w0 * h[5]
        pA[i, 5] = w0 * h[4] - w1 * h[3]
    for i in range(n - 1, -1, -1):
        for a in range(6):
            acc = 0.0
            for b in range(6):
                acc += IA[i, a, b] * S[i, b]
            U[i, a] = acc
        d = armature[i]
        sp = 0.0
        for a in range(6):
            d += S[i, a] * U[i, a]
            sp += S[i, a] * pA[i, a]
        D[i] = d
        u[i] = tau[i] - sp
        if i > 0:
            for a in range(6):
                for b in range(6):
                    Ia[a, b] = IA[i, a, b] - U[i, a] * U[i, b] / d
            for a in range(6):
                acc = pA[i, a] + U[i, a] * u[i] / d
                for b in range(6):
                    acc += Ia[a, b] * c[i, b]
                pa[a] = acc
            # parent += X^T Ia X by blocks: with X = [E 0; -E rx E] and Ia = [A B; B^T C],
            # X^T Ia X = [A' - W - W^T - rx C' rx, B' + rx C'; (.)^T, C'], where
            # A' = E^T A E, B' = E^T B E, C' = E^T C E, W = B' rx (about half the
            # multiplications of the dense 6x6 product). T holds rx | A' / B' | C'.
            for a in range(3):
                for b in range(3):
                    acc = 0.0
                    for k in range(3):
                        acc -= X[i, k, a] * X[i, 3 + k, b]
                    T[a, b] = acc  # rx = -E^T (-E rx)
            for blk in range(3):
                ro = 0 if blk < 2 else 3
                co = 0 if blk == 0 else 3
                tr = 0 if blk == 0 else 3
                tc = 3 if blk != 1 else 0
                for a in range(3):
                    for b in range(3):
                        acc = 0.0
                        for k in range(3):
                            acc += Ia[ro + a, co + k] * X[i, k, b]
                        Rj[a, b] = acc
                for a in range(3):
                    for b in range(3):
                        acc = 0.0
                        for k in range(3):
                            acc += X[i, k, a] * Rj[k, b]
                        T[tr + a, tc + b] = acc
            for a in range(3):
                for b in range(3):
                    acc = 0.0  # rx C'
                    acc2 = 0.0  # W = B' rx
                    for k in range(3):
                        acc += T[a, k] * T[3 + k, 3 + b]
                        acc2 += T[3 + a, k] * T[k, b]
                    Rt[a, b] = acc
                    Rj[a, b] = acc2
            P = IA[i - 1]
            for a in range(3):
                for b in range(3):
                    rcr = 0.0  # (rx C') rx
                    for k in range(3):
                        rcr += Rt[a, k] * T[k, b]
                    P[a, b] += T[a, 3 + b] - Rj[a, b] - Rj[b, a] - rcr
                    tr_ab = T[3 + a, b] + Rt[a, b]
                    P[a, 3 + b] += tr_ab
                    P[3 + b, a] += tr_ab
                    P[3 + a, 3 + b] += T[3 + a, 3 + b]
            for a in range(6):
                acc = 0.0
                for k in range(6):
                    acc += X[i, k, a] * pa[k]
                pA[i - 1, a] += acc
    for a in range(6):
        aprev[a] = a0[a]
    for i in range(n):
        for a in range(6):
            acc = c[i, a]
            for b in range(6):
                acc += X[i, a, b] * aprev[b]
            ap[a] = acc
        su = 0.0
        for a in range(6):
            su += U[i, a] * ap[a]
        out[i] = (u[i] - su) / D[i]
        for a in range(6):
            aprev[a] = ap[a] + S[i, a] * out[i]
    return out


@_njit
def _joint_torque(act, ivs, qd, cur, u, inductance, tau_out, volt_out, cur_out):  # pragma: no cover
    """Actuator and friction torque per joint for command u at speed qd; also the voltage
    and current (quasi-static, or the state ``cur`` with inductance)."""
    n = qd.shape[0]
    for j in range(n):
        mode = act[j, MODE]
        v = qd[j]
        fc = act[j, FCP] if v >= 0.0 else act[j, FCN]
        fric = act[j, FV] * v + fc * math.tanh(v * ivs)
        if mode == 0:
            t = u[j]
            lim = act[j, TAUMAX]
            if t > lim:
                t = lim
            elif t < -lim:
                t = -lim
            tau_out[j] = t - fric
            volt_out[j] = 0.0
            cur_out[j] = 0.0
            continue
        N, kt, ke, r = act[j, NR], act[j, KT], act[j, KE], act[j, RES]
        vmax, imax = act[j, VMAX], act[j, IMAX]
        emf = ke * N * v
        if mode == 1:
            V = u[j]
            if V > vmax:
                V = vmax
            elif V < -vmax:
                V = -vmax
            if inductance:
                i = cur[j]
            else:
                i = (V - emf) / r
            if i > imax:
                i = imax
            elif i < -imax:
                i = -imax
        else:
            i = u[j] / (N * kt)
            if i > imax:
                i = imax
            elif i < -imax:
                i = -imax
            V = r * i + emf
            if V > vmax:
                V = vmax
                i = (V - emf) / r
            elif V < -vmax:
                V = -vmax
                i = (V - emf) / r
        volt_out[j] = V
        cur_out[j] = i
        tau_out[j] = N * kt * i - N * N * act[j, BM] * v - fric
    return tau_out


@_njit
def _deriv(M, q, qd, cur, u, text, qdd, dcur, ws):  # pragma: no cover
    n, R, p, axis, jtype, I6, armature, a0, act, ivs, inductance = M
    w = ws[20]
    tau, volt, curo = w[0], w[1], w[2]
    _joint_torque(act, ivs, qd, cur, u, inductance, tau, volt, curo)
    for j in range(n):
        tau[j] += text[j]
    _aba(n, R, p, axis, jtype, I6, armature, a0, q, qd, tau, qdd, ws)
    if inductance:
        for j in range(n):
            if act[j, MODE] == 1:
                V = volt[j]
                dcur[j] = (V - act[j, RES] * cur[j] - act[j, KE] * act[j, NR] * qd[j]) / act[j, IND]
            else:
                dcur[j] = 0.0


@_njit
def plant_step(
    model_flat, inductance, h, substeps, x, u, text, log_row, ws_flat
):  # pragma: no cover
    """Advance x = [q; qd; cur] by substeps RK4 steps of length h with command u held.

    Writes log_row = [qdd, tau, V, i] at the start of the sample (4n). Returns -1 when the
    state stays finite and below max_speed, else the index of the offending joint.
    """
    R, p, axis, jtype, I6, armature, a0, act, ivs, max_speed = _model_views(model_flat)
    n = jtype.shape[0]
    ws = _ws_views(ws_flat, n)
    M = (n, R, p, axis, jtype, I6, armature, a0, act, ivs, inductance)
    w = ws[20]
    K = ws[21]
    q, qd, cur = K[0], K[1], K[2]
    k1q, k1v, k1c, k2v, k2c, k3v, k3c = K[3], K[4], K[5], K[6], K[7], K[8], K[9]
    k4v, k4c, qs, vs, cs = K[10], K[11], K[12], K[13], K[14]
    for j in range(n):
        q[j] = x[j]
        qd[j] = x[n + j]
        cur[j] = x[2 * n + j]
        k1c[j] = 0.0
        k2c[j] = 0.0
        k3c[j] = 0.0
        k4c[j] = 0.0
    # log at the sample instant
    _deriv(M, q, qd, cur, u, text, k1v, k1c, ws)
    for j in range(n):
        log_row[j] = k1v[j]
        log_row[2 * n + j] = w[1, j]
        log_row[3 * n + j] = w[2, j]
    # log the actuator torque alone: _deriv left tau - friction + tau_ext in w[0]
    for j in range(n):
        v = qd[j]
        fc = act[j, FCP] if v >= 0.0 else act[j, FCN]
        log_row[n + j] = w[0, j] - text[j] + act[j, FV] * v + fc * math.tanh(v * ivs)
    for s in range(substeps):
        if s > 0:
            _deriv(M, q, qd, cur, u, text, k1v, k1c, ws)
        for j in range(n):
            k1q[j] = qd[j]
            qs[j] = q[j] + 0.5 * h * qd[j]
            vs[j] = qd[j] + 0.5 * h * k1v[j]
            cs[j] = cur[j] + 0.5 * h * k1c[j]
        _deriv(M, qs, vs, cs, u, text, k2v, k2c, ws)
        for j in range(n):
            k1q[j] += 2.0 * vs[j]
            qs[j] = q[j] + 0.5 * h * vs[j]
            vs[j] = qd[j] + 0.5 * h * k2v[j]
            cs[j] = cur[j] + 0.5 * h * k2c[j]
        _deriv(M, qs, vs, cs, u, text, k3v, k3c, ws)
        for j in range(n):
            k1q[j] += 2.0 * vs[j]
            qs[j] = q[j] + h * vs[j]
            vs[j] = qd[j] + h * k3v[j]
            cs[j] = cur[j] + h * k3c[j]
        _deriv(M, qs, vs, cs, u, text, k4v, k4c, ws)
        for j in range(n):
            k1q[j] += vs[j]
            q[j] += h / 6.0 * k1q[j]
            qd[j] += h / 6.0 * (k1v[j] + 2.0 * k2v[j] + 2.0 * k3v[j] + k4v[j])
            cur[j] += h / 6.0 * (k1c[j] + 2.0 * k2c[j] + 2.0 * k3c[j] + k4c[j])
    bad = -1
    for j in range(n):
        if not (math.isfinite(q[j]) and math.isfinite(qd[j]) and abs(qd[j]) <= max_speed[j]):
            bad = j
            break
    for j in range(n):
        x[j] = q[j]
        x[n + j] = qd[j]
        x[2 * n + j] = cur[j]
    return bad


def pinocchio_step(robot, pm, inductance, h, substeps, x, u, text, log_row, max_speed) -> int:
    """The same sample as :func:`plant_step` with ``pinocchio.aba`` as the forward
    dynamics (engine "pinocchio": the reference the compiled path is tested against)."""
    import pinocchio as pin

    n = robot.n
    model, data = robot.model_actuated, robot.data_actuated
    act, ivs = pm.act, pm.ivs
    tau, volt, cur_o = np.zeros(n), np.zeros(n), np.zeros(n)

    def f(q, qd, cur):
        _joint_torque(act, ivs, qd, cur, u, inductance, tau, volt, cur_o)
        qdd = pin.aba(model, data, q, qd, tau + text)
        dcur = np.zeros(n)
        if inductance:
            m1 = act[:, MODE] == 1
            dcur[m1] = (
                (volt - act[:, RES] * cur - act[:, KE] * act[:, NR] * qd)
                / np.where(act[:, IND] > 0, act[:, IND], 1.0)
            )[m1]
        return qdd, dcur

    q, qd, cur = x[:n].copy(), x[n : 2 * n].copy(), x[2 * n :].copy()
    a1, c1 = f(q, qd, cur)
    log_row[:n] = a1
    fric = act[:, FV] * qd + np.where(qd >= 0, act[:, FCP], act[:, FCN]) * np.tanh(qd * ivs)
    log_row[n : 2 * n] = tau + fric
    log_row[2 * n : 3 * n] = volt
    log_row[3 * n :] = cur_o
    for s in range(substeps):
        if s:
            a1, c1 = f(q, qd, cur)
        v2 = qd + 0.5 * h * a1
        a2, c2 = f(q + 0.5 * h * qd, v2, cur + 0.5 * h * c1)
        v3 = qd + 0.5 * h * a2
        a3, c3 = f(q + 0.5 * h * v2, v3, cur + 0.5 * h * c2)
        v4 = qd + h * a3
        a4, c4 = f(q + h * v3, v4, cur + h * c3)
        q = q + h / 6 * (qd + 2 * v2 + 2 * v3 + v4)
        qd = qd + h / 6 * (a1 + 2 * a2 + 2 * a3 + a4)
        cur = cur + h / 6 * (c1 + 2 * c2 + 2 * c3 + c4)
    x[:n], x[n : 2 * n], x[2 * n :] = q, qd, cur
    bad = np.flatnonzero(~np.isfinite(q) | ~np.isfinite(qd) | (np.abs(qd) > max_speed))
    return int(bad[0]) if bad.size else -1


# ---------------------------------------------------------------- sensing and the loop
# sensor configuration (flat): [velocity mode, alpha, delay, every, dt, quantize] + res(n)
# + command limit(n); sensor state (flat): q_prev(n), v_est(n), v_prev(n), started(1),
# count(1), ring((delay + 1) * 2n)
# log columns per sample: q, qd, qdd, tau, V, i, u, q_meas, saturated (n each)
LOG_BLOCKS = ("q", "qd", "qdd", "tau", "voltage", "current", "command", "q_meas", "saturated")


@_njit
def sense(k, x, scfg, sst, noise, Y, LOG):  # pragma: no cover - numba
    """The measurement at sample k (only at controller samples) into Y = [q; qd; qdd]."""
    n = Y.shape[1]
    every = int(scfg[3])
    if k % every != 0:
        for j in range(n):
            LOG[k, 7 * n + j] = Y[0, j]
        return
    mode = int(scfg[0])
    alpha, delay, dt, quant = scfg[1], int(scfg[2]), scfg[4], scfg[5]
    res = scfg[6 : 6 + n]
    qp, ve, vp = sst[0:n], sst[n : 2 * n], sst[2 * n : 3 * n]
    started = sst[3 * n] > 0.5
    count = int(sst[3 * n + 1])
    ring = sst[3 * n + 2 :].reshape((delay + 1, 2 * n))
    slot = count % (delay + 1)
    for j in range(n):
        qm = x[j]
        if quant > 0.5 and res[j] > 0.0:
            qm = math.floor(qm / res[j] + 0.5) * res[j]
        qm += noise[k, j]
        ring[slot, j] = qm
        ring[slot, n + j] = x[n + j]
    src = (count - delay) % (delay + 1) if count >= delay else 0
    for j in range(n):
        qm = ring[src, j]
        if mode == 0:
            v = ring[src, n + j] + noise[k, n + j]
        else:
            d = (qm - qp[j]) / dt if started else ring[src, n + j]
            v = d if mode == 1 else (ve[j] + alpha * (d - ve[j]) if started else d)
            ve[j] = v
            v += noise[k, n + j]
        Y[2, j] = (v - vp[j]) / dt if started else 0.0
        Y[0, j] = qm
        Y[1, j] = v
        vp[j] = v
        qp[j] = qm
        LOG[k, 7 * n + j] = qm
    sst[3 * n] = 1.0
    sst[3 * n + 1] = count + 1


@_njit
def loop_step(
    k, model_flat, ws_flat, x, u, LOG, text, power, scfg, sst, noise, Y, h, substeps, inductance
):  # pragma: no cover - numba
    """One loop sample: hold u (zeroed during a power failure) over [t_k, t_k+1), log, and
    measure at k+1. Returns -1; the index of a joint that diverged; or -2 - j when the
    command of joint j is not finite."""
    n = Y.shape[1]
    lim = scfg[6 + n : 6 + 2 * n]
    cmd = LOG[k, 6 * n : 7 * n]
    for j in range(n):
        if not math.isfinite(u[j]):
            return -2 - j
        cmd[j] = 0.0 if power[k] > 0.5 else u[j]
        LOG[k, 8 * n + j] = 1.0 if abs(cmd[j]) > lim[j] else 0.0
    bad = plant_step(
        model_flat, inductance, h, substeps, x, cmd, text[k], LOG[k, 2 * n : 6 * n], ws_flat
    )
    if bad >= 0:
        return bad
    for j in range(n):
        LOG[k + 1, j] = x[j]
        LOG[k + 1, n + j] = x[n + j]
    sense(k + 1, x, scfg, sst, noise, Y, LOG)
    return -1
