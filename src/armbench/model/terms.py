"""The one home of each physical term of a joint: friction, rotor terms, the DC-motor
actuator and its inverse.

Every formula is written once, here, as a numba ``vectorize`` ufunc: the same definition
serves the compiled plant (scalar calls inside its kernels), every model-based controller's
feed-forward (scalars in compiled steps, arrays from Python) and
:class:`armbench.model.robot.Robot`.
Per joint, with N the total reduction (motor rad per joint rad), the actuator path is
(Craig Eqs. 8.29-8.32; SCORBOT paper Fig. 3; thesis Eqs. 3.14-3.16)::

    back-EMF           e   = Ke N qd
    armature           L di/dt = V - R i - e        (quasi-static: i = (V - e) / R)
    joint torque       tau = N Kt i - N^2 Bm qd     (rotor inertia N^2 Jm: armature of M)
    torque command     u = N Kt i, both drives      (the rotor terms act on it in the plant)
    joint friction     F   = Fv qd + Fc(sign qd) tanh(qd / v_c)
    with Stribeck      F   = Fv qd + [Fc + (Fs - Fc) exp(-(qd / v_s)^2)] tanh(qd / v_c)
    transmission       tau_s = K dz(qm - q) + D (qmd - qd)   in contact, 0 in the gap
                       (backlash of half-width b: dz(x) = x - b sign(x) beyond b, else 0)

``inv_vc`` is ``1 / coulomb_velocity``: the sign of the Coulomb term is regularised by a tanh
of width ``coulomb_velocity`` so a fixed-step integrator neither chatters nor crawls at zero
speed.
"""

from __future__ import annotations

import math

from armbench.util.jit import njit, vectorize


@vectorize
def friction(qd: float, Fv: float, Fc_pos: float, Fc_neg: float, inv_vc: float) -> float:
    """Joint friction F(qd) = Fv qd + Fc(sign qd) tanh(qd / v_c) [N m] (Fc_pos for qd >= 0,
    Fc_neg below: direction-dependent Coulomb friction, SCORBOT Table 1)."""
    fc = Fc_pos if qd >= 0.0 else Fc_neg
    return Fv * qd + fc * math.tanh(qd * inv_vc)


@vectorize
def friction_stribeck(
    qd: float,
    Fv: float,
    Fc_pos: float,
    Fc_neg: float,
    Fs_pos: float,
    Fs_neg: float,
    inv_vs: float,
    inv_vc: float,
) -> float:
    """Joint friction with static friction and the Stribeck curve (Armstrong-Helouvry,
    Dupont and Canudas de Wit, Automatica 1994, Eq. 2: the exponential Stribeck model)::

        F(qd) = Fv qd + [Fc + (Fs - Fc) exp(-(qd / v_s)^2)] tanh(qd / v_c)

    Fs is the breakaway (static) level, Fc the Coulomb level it decays to above the
    Stribeck velocity v_s (``inv_vs = 1 / v_s``); per direction as :func:`friction`. With
    Fs = Fc it is :func:`friction`. The tanh of width v_c regularises the sign, as there."""
    if qd >= 0.0:
        fc, fs = Fc_pos, Fs_pos
    else:
        fc, fs = Fc_neg, Fs_neg
    x = qd * inv_vs
    return Fv * qd + (fc + (fs - fc) * math.exp(-x * x)) * math.tanh(qd * inv_vc)


@vectorize
def backlash_torque(delta: float, ddelta: float, K: float, D: float, b: float) -> float:
    """Torque through a transmission with backlash and compliance, motor side to link
    [N m]: a dead zone of half-width ``b`` [rad] in series with a spring-damper K, D at
    the joint (Nordin and Gutman, Automatica 2002, "Controlling mechanical systems with
    backlash", the dead-zone model). ``delta = qm - q`` (motor angle over the reduction
    minus link angle), ``ddelta`` its rate. In the gap (|delta| <= b) nothing is
    transmitted; in contact ``K (delta -+ b) + D ddelta``, limited so the damper never
    pulls the teeth together (the contact force keeps the sign of the deflection)."""
    if delta > b:
        t = K * (delta - b) + D * ddelta
        return t if t > 0.0 else 0.0
    if delta < -b:
        t = K * (delta + b) + D * ddelta
        return t if t < 0.0 else 0.0
    return 0.0


@vectorize
def rotor_damping(qd: float, N: float, Bm: float) -> float:
    """Rotor viscous friction reflected to the joint, N^2 Bm qd [N m]."""
    return N * N * Bm * qd


@vectorize
def back_emf(qd: float, N: float, Ke: float) -> float:
    """Motor back-EMF at joint speed qd, Ke N qd [V]."""
    return Ke * N * qd


@vectorize
def motor_current(V: float, qd: float, N: float, Ke: float, R: float) -> float:
    """Quasi-static armature current (L di/dt neglected), i = (V - Ke N qd) / R [A]."""
    return (V - Ke * N * qd) / R


@vectorize
def current_rate(V: float, i: float, qd: float, N: float, Ke: float, R: float, L: float) -> float:
    """Armature circuit, di/dt = (V - R i - Ke N qd) / L [A/s]."""
    return (V - R * i - Ke * N * qd) / L


@vectorize
def voltage_for_current(i: float, qd: float, N: float, Ke: float, R: float) -> float:
    """The voltage that drives current i at speed qd (quasi-static), R i + Ke N qd [V]."""
    return R * i + Ke * N * qd


@vectorize
def motor_torque(i: float, qd: float, N: float, Kt: float, Bm: float) -> float:
    """Torque the motor delivers at the joint, N Kt i - N^2 Bm qd [N m]."""
    return N * Kt * i - N * N * Bm * qd


@vectorize
def voltage_for_torque(tau: float, qd: float, N: float, Kt: float, Ke: float, R: float) -> float:
    """Inverse actuator model (quasi-static, before saturation): the voltage whose current
    gives the motor torque at the joint ``N Kt i = tau`` at joint speed ``qd``,
    ``tau R / (N Kt) + Ke N qd`` [V]. The electrical inverse only: a torque command means
    the same through the voltage drive as through the current loop, ``N Kt i``, and the
    rotor's inertia ``N^2 Jm`` and friction :func:`rotor_damping` act on it in the plant.
    A law that compensates them adds them to ``tau`` itself (computed torque's
    ``include_rotor``); this inverse never does, so they are counted once."""
    return tau * R / (N * Kt) + Ke * N * qd


@vectorize
def clip(x: float, lo: float, hi: float) -> float:
    """x limited to [lo, hi]."""
    if x > hi:
        return hi
    if x < lo:
        return lo
    return x


@njit
def add_friction(tau, sign, qd, Fv, Fc_pos, Fc_neg, inv_vc):  # pragma: no cover - numba
    """tau += sign * :func:`friction` joint by joint (float arrays, one per joint), in
    place: the fast call from Python, where a ufunc call on small arrays costs microseconds."""
    for j in range(qd.size):
        tau[j] += sign * friction(qd[j], Fv[j], Fc_pos[j], Fc_neg[j], inv_vc)
