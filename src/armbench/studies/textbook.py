"""Study "textbook": the worked examples 8.1, 8.3 and 8.4 of the textbook chapter, with
the printed numbers beside ours.

Source: the textbook chapter "Robotics Unit 3: Control of manipulators" (Craig-style chapter
"Control of
manipulators", "Solved examples"; equation numbers are the chapter's).

* **Example 8.1**, a torsional disk on a shaft, ``J th'' + B th' + k th = tau`` (8.113),
  J = 1 kg m^2, k = 10 N m/rad, B = 2 N m s/rad and a 2 N m torque step: the text prints
  wn = 3.16 rad/s (8.118), zeta = 0.316 (8.120), critical damping at B = 2 sqrt(J k)
  (8.121) and the response ``th(t) = 0.2 - 0.2108 e^{-t} sin(3 t + 71.57 deg)`` (8.126).
  Ours: python-control's poles of ``1 / (J s^2 + B s + k)`` (:func:`armbench.analysis.linear.
  mass_spring_damper`) and the exact closed form of the step response.
* **Example 8.3**, PID control of a joint driven by a servomotor (8.134)-(8.140):
  J = 1 kg m^2, Kt = 10 N m/A, Ra = 5 ohm, amplifier A = 20, back-EMF Kb = 0.1 V s/rad
  "= 10.5 V/1000 rpm", tachometer 0.2 V s/rad "= 20.94 V/1000 rpm"; the loop without
  PID is ``40 / (s^2 + 8.2 s + 40)`` (8.137), wn = 6.32 rad/s (8.138), zeta = 0.648
  (8.139). Ours: the same loop built from :func:`armbench.analysis.linear.joint_model` of the
  motor, with the amplifier and tachometer loops closed by python-control. The figures
  8.31-8.32 survive only as Kp = 30 and Kd = 0.01, 0.02; Ki is not legible, Ki = 30 is a
  choice (Routh bound ``Ki < Kp (8.2 + 40 Kd)``). The text states, without numbers, that
  under P control the gravity load ``9.8 sin(theta)`` (8.140) leaves a steady-state error
  and that the integral term removes it: a nonlinear simulation (scipy ``solve_ivp``,
  DOP853) of the step to pi/4 checks both, the P-only error against its fixed point.
* **Example 8.4**, the one-link arm with a point load (8.142)-(8.146), is worked
  symbolically: ``tau = I th'' + B th' + (m/2 + m_L) g l cos th``, ``I = (m/3 + m_L) l^2``
  (8.144), and the law (8.146) ``tau = I thd'' + Kv e' + Kp e + B th' + (m/2 + m_L) g l
  cos th`` gives the error dynamics ``I e'' + Kv e' + Kp e = 0`` (8.143). Its formulas are
  evaluated at the documented arm of :mod:`armbench.model.robots.onelink` (m = m_L = 1 kg,
  l = 1 m, B = 0.1 N m s/rad, g = 9.8) and set beside that arm's Pinocchio model, and the
  law is run closed loop on armbench's simulator: (8.146) is computed torque with
  ``Kp = I wn^2``, ``Kv = 2 zeta wn I`` (:class:`~armbench.control.computed_torque.
  ComputedTorque`, gains wn^2 and 2 zeta wn), tracking a quintic from a start 0.05 rad off
  the reference; the simulated error is set beside the solution of (8.143).
"""

from __future__ import annotations

import math
from typing import Any, Literal

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from armbench.analysis.linear import (
    check_positive,
    check_real,
    joint_model,
    mass_spring_damper,
    natural_frequency_damping,
    poles,
    routh_stable,
    step_metrics,
)
from armbench.model.actuators import Actuator, DCMotor
from armbench.studies.base import StudyResult
from armbench.util.errors import ValidationError

RPM_PER_RAD_S = 60.0 / (2.0 * math.pi)

#: Example 8.3 parameters (8.134): link inertia J [kg m^2] (no viscous damping), motor torque
#: constant Kt [N m/A], armature resistance Ra [ohm], amplifier gain A [V/V], back-EMF
#: constant Kb [V s/rad], tachometer gain Ktach [V s/rad], gravity torque amplitude [N m] of
#: the load 9.8 sin(theta) (8.140), the step theta_d [rad]. The motor drives the link
#: directly (no gear); L is not given and is taken as 0.
EXAMPLE_8_3: dict[str, float] = {
    "J": 1.0,
    "Kt": 10.0,
    "Ra": 5.0,
    "A": 20.0,
    "Kb": 0.1,
    "Ktach": 0.2,
    "gravity": 9.8,
    "theta_d": math.pi / 4,
}

#: What the chapter prints, by example (the numbers our tables and tests set beside ours).
PRINTED: dict[str, dict[str, Any]] = {
    "8.1": {
        "wn": 3.16,
        "zeta": 0.316,
        "steady_state": 0.2,
        "response_amplitude": 0.2108,
        "decay_rate": 1.0,
        "wd": 3.0,
        "phase_deg": 71.57,
    },
    "8.3": {
        "Kb_V_per_krpm": 10.5,
        "Ktach_V_per_krpm": 20.94,
        "characteristic": (1.0, 8.2, 40.0),
        "wn": 6.32,
        "zeta": 0.648,
        "Kp": 30.0,
        "Kd": (0.01, 0.02),
    },
}


def _tf(num: Any, den: Any) -> Any:
    import control

    return control.tf(np.asarray(num, dtype=float), np.trim_zeros(np.asarray(den, float), "f"))


# --------------------------------------------------------------------------- Example 8.1


def example_8_1(
    J: float = 1.0, k: float = 10.0, B: float = 2.0, torque: float = 2.0
) -> dict[str, Any]:
    """Example 8.1: torsional disk on a shaft, ``J th'' + B th' + k th = tau`` (8.113).

    Returns ``sys`` (torque-to-angle), ``wn``, ``zeta``, ``poles``, ``B_critical``
    (8.121), ``steady_state`` (``torque / k``), ``wd``, ``decay_rate`` (``zeta wn``),
    ``phase_deg`` and ``response_amplitude`` of (8.126), ``step`` (step metrics of the
    torque step) and ``response`` (the exact closed form of (8.126), a function of t).
    """
    sys = mass_spring_damper(J, k, B)
    wn, zeta = natural_frequency_damping(sys)
    tau = check_real("torque", torque)
    if not 0.0 < zeta < 1.0:
        raise ValidationError("B", f"the closed form (8.126) needs 0 < zeta < 1, got {zeta:g}")
    wd = wn * math.sqrt(1.0 - zeta * zeta)
    y_ss = tau / k
    amp = y_ss / math.sqrt(1.0 - zeta * zeta)
    phi = math.acos(zeta)

    def response(t: Any) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        return y_ss - amp * np.exp(-zeta * wn * t) * np.sin(wd * t + phi)

    return {
        "sys": sys,
        "wn": wn,
        "zeta": zeta,
        "poles": [complex(p) for p in poles(sys)],
        "B_critical": 2.0 * math.sqrt(J * k),
        "steady_state": y_ss,
        "wd": wd,
        "decay_rate": zeta * wn,
        "phase_deg": math.degrees(phi),
        "response_amplitude": amp,
        "step": step_metrics(tau * sys),
        "response": response,
    }


def book_response_8_1(t: Any) -> np.ndarray:
    """The response (8.126) with the book's rounded coefficients."""
    t = np.asarray(t, dtype=float)
    return 0.2 - 0.2108 * np.exp(-t) * np.sin(3.0 * t + math.radians(71.57))


# --------------------------------------------------------------------------- Example 8.3


def _params_8_3(params: dict[str, float] | None) -> dict[str, float]:
    p = dict(EXAMPLE_8_3)
    if params:
        unknown = set(params) - set(p)
        if unknown:
            raise ValidationError("params", f"unknown keys {sorted(unknown)}; allowed {list(p)}")
        p.update(params)
    for key in ("J", "Kt", "Ra", "A", "Kb"):
        p[key] = check_positive(f"params.{key}", p[key])
    for key in ("Ktach", "gravity"):
        p[key] = check_positive(f"params.{key}", p[key], allow_zero=True)
    p["theta_d"] = check_real("params.theta_d", p["theta_d"])
    return p


def example_8_3_joint(params: dict[str, float] | None = None) -> Actuator:
    """The Example 8.3 servomotor as an :class:`Actuator` (ratio 1, rotor inertia folded into
    the link's J, L = 0); V_max and I_max are not given in the text and are set large."""
    p = _params_8_3(params)
    motor = DCMotor(
        Kt=p["Kt"], Ke=p["Kb"], R=p["Ra"], L=0.0, Jm=0.0, Bm=0.0,
        V_max=1e6, I_max=1e6, name="Example 8.3 servomotor",
    )  # fmt: skip
    return Actuator(motor=motor, gear_ratio=1.0)


def example_8_3_closed_loop(
    kp: float = 1.0,
    kd: float = 0.0,
    ki: float = 0.0,
    *,
    params: dict[str, float] | None = None,
    derivative: Literal["error", "measurement"] = "measurement",
) -> Any:
    """Linear ``theta/theta_d`` of the Example 8.3 joint (gravity left out).

    The amplifier drives ``e_a = A (u - Ktach theta')`` with ``u = Kp e + Kd e' + Ki int e``,
    and ``J theta'' = Kt (e_a - Kb theta') / Ra``. With ``u = e`` (Kp = 1, Kd = Ki = 0) this
    is (8.136): ``(A Kt/Ra) / (J s^2 + Kt (Kb + A Ktach)/Ra s + A Kt/Ra)``, i.e. (8.137)
    ``40 / (s^2 + 8.2 s + 40)``. With Ki the loop is third order.
    """
    if derivative not in ("error", "measurement"):
        raise ValidationError("derivative", f"must be 'error' or 'measurement', got {derivative!r}")
    p = _params_8_3(params)
    G = p["A"] * p["Kt"] / (p["Ra"] * p["J"])  # rad/s^2 per unit controller output
    a1 = p["Kt"] * (p["Kb"] + p["A"] * p["Ktach"]) / (p["Ra"] * p["J"])
    kp, kd, ki = check_real("kp", kp), check_real("kd", kd), check_real("ki", ki)
    num = [kd, kp, ki] if derivative == "error" else [0.0, kp, ki]
    den = [1.0, a1 + G * kd, G * kp, G * ki]
    if ki == 0.0:  # drop the cancelling integrator
        num, den = num[:-1], den[:-1]
    return _tf(np.trim_zeros(G * np.asarray(num), "f"), den)


def example_8_3_steady_state_error(
    kp: float, *, theta_d: float | None = None, params: dict[str, float] | None = None
) -> float:
    """Analytic steady-state error ``e = theta_d - theta`` of the Example 8.3 joint under
    P-only control with the gravity load 9.8 sin(theta) (8.140): the fixed point of
    ``(A Kt/Ra) Kp e = g sin(theta_d - e)`` (motor torque balances gravity at rest; the
    tachometer and back-EMF terms vanish). Unique when ``(A Kt/Ra) Kp > g``."""
    p = _params_8_3(params)
    kp = check_positive("kp", kp)
    th_d = p["theta_d"] if theta_d is None else check_real("theta_d", theta_d)
    k = p["A"] * p["Kt"] / p["Ra"] * kp
    g = p["gravity"]
    if g == 0.0:
        return 0.0
    if k <= g:
        raise ValidationError("kp", f"(A Kt/Ra) Kp = {k:g} must exceed gravity {g:g}")
    b = g / k  # |e| <= g/k since |sin| <= 1
    return float(brentq(lambda e: k * e - g * math.sin(th_d - e), -b, b, xtol=1e-15, rtol=1e-15))


def simulate_example_8_3(
    kp: float,
    kd: float = 0.0,
    ki: float = 0.0,
    *,
    t_final: float = 10.0,
    theta_d: float | None = None,
    params: dict[str, float] | None = None,
    n_points: int = 2001,
) -> dict[str, Any]:
    """Nonlinear simulation (scipy ``solve_ivp``, DOP853) of the Example 8.3 joint from rest
    at theta = 0 with a step to ``theta_d`` (pi/4) under P/PD/PID control and the gravity load
    ``9.8 sin(theta)`` (8.140)::

        J theta'' = (Kt/Ra) (e_a - Kb theta') - g sin(theta),   e_a = A (u - Ktach theta')
        u = Kp e + Kd e' + Ki z,   z' = e,   e = theta_d - theta

    The reference is constant after the step, so ``e' = -theta'`` (the derivative kick at
    t = 0 is left out). Returns ``t``, ``theta``, ``theta_dot``, ``voltage`` (``e_a``),
    ``error`` and ``theta_final``, ``error_final``.
    """
    p = _params_8_3(params)
    kp, kd, ki = check_real("kp", kp), check_real("kd", kd), check_real("ki", ki)
    t_final = check_positive("t_final", t_final)
    if int(n_points) != n_points or n_points < 2:
        raise ValidationError("n_points", f"must be an integer >= 2, got {n_points!r}")
    th_d = p["theta_d"] if theta_d is None else check_real("theta_d", theta_d)
    J, Kt, Ra, A, Kb, Kta, g = (p[k] for k in ("J", "Kt", "Ra", "A", "Kb", "Ktach", "gravity"))

    def voltage(x: np.ndarray) -> np.ndarray:
        th, om, z = x
        return A * (kp * (th_d - th) - kd * om + ki * z - Kta * om)

    def f(_t: float, x: np.ndarray) -> np.ndarray:
        th, om, _z = x
        tau = Kt / Ra * (voltage(x) - Kb * om)
        return np.array([om, (tau - g * np.sin(th)) / J, th_d - th])

    t_eval = np.linspace(0.0, t_final, int(n_points))
    sol = solve_ivp(f, (0.0, t_final), [0.0, 0.0, 0.0], method="DOP853", t_eval=t_eval,
                    rtol=1e-10, atol=1e-12)  # fmt: skip
    if not sol.success:
        raise RuntimeError(f"Example 8.3 simulation failed: {sol.message}")
    th, om, _z = sol.y
    return {
        "t": sol.t,
        "theta": th,
        "theta_dot": om,
        "voltage": voltage(sol.y),
        "error": th_d - th,
        "theta_final": float(th[-1]),
        "error_final": float(th_d - th[-1]),
    }


def example_8_3(
    kp: float = 30.0,
    kd: float = 0.02,
    ki: float = 30.0,
    *,
    simulate: bool = True,
    t_final: float = 10.0,
) -> dict[str, Any]:
    """Example 8.3, PID control of a joint driven by a servomotor (8.134)-(8.140).

    Reproduces (8.136)-(8.139): the loop without PID ``40/(s^2 + 8.2 s + 40)`` built both
    from the closed form and from :func:`joint_model` of the motor with the amplifier and
    tachometer loops closed by python-control; ``wn = 6.32`` rad/s, ``zeta = 0.648``; the
    back-EMF and tachometer constants in V/1000 rpm. With ``simulate`` the nonlinear joint
    with the 9.8 sin(theta) load is run under P-only (``Kp``) and PID (``Kp, Kd, Ki``)
    control to ``t_final``, and the P-only error is set beside its analytic fixed point.
    """
    import control

    p = _params_8_3(None)
    closed_form = _tf(
        [p["A"] * p["Kt"] / p["Ra"]],
        [p["J"], p["Kt"] * (p["Kb"] + p["A"] * p["Ktach"]) / p["Ra"], p["A"] * p["Kt"] / p["Ra"]],
    )
    plant = joint_model(example_8_3_joint(), p["J"], input="voltage")  # theta / e_a
    inner = control.feedback(p["A"] * plant, _tf([p["Ktach"], 1.0], [1.0]))
    via_model = control.minreal(inner, verbose=False)
    den = np.asarray(via_model.den[0][0], dtype=float)
    num = np.asarray(via_model.num[0][0], dtype=float)
    wn, zeta = natural_frequency_damping(via_model)
    pid = example_8_3_closed_loop(kp, kd, ki)
    pid_char = np.asarray(pid.den[0][0], dtype=float)
    out: dict[str, Any] = {
        "params": p,
        "sys": closed_form,
        "sys_from_joint_model": via_model,
        "characteristic": (den / den[0]).tolist(),
        "dc_gain_from_joint_model": float(num[-1] / den[-1]),
        "wn": wn,
        "zeta": zeta,
        "Kb_V_per_krpm": 1000.0 * p["Kb"] / RPM_PER_RAD_S,
        "Ktach_V_per_krpm": 1000.0 * p["Ktach"] / RPM_PER_RAD_S,
        "poles": [complex(x) for x in poles(closed_form)],
        "step": step_metrics(p["theta_d"] * closed_form),
        "gains": {"kp": kp, "kd": kd, "ki": ki},
        "pid_sys": pid,
        "pid_characteristic": pid_char.tolist(),
        "pid_routh_stable": routh_stable(pid_char)[0],
    }
    if simulate:
        p_only = simulate_example_8_3(kp, t_final=t_final)
        pid_run = simulate_example_8_3(kp, kd, ki, t_final=t_final)
        out["p_only"] = {
            "error_final": p_only["error_final"],
            "error_analytic": example_8_3_steady_state_error(kp),
            "theta_final": p_only["theta_final"],
            "overshoot": float(np.max(p_only["theta"]) / p["theta_d"] - 1.0),
        }
        # Fig. 8.31: PD at Kp = 30 with the two printed Kd; "the larger the derivative
        # gain, the smaller the overshoot", the steady-state error unchanged
        out["pd"] = {}
        for kd_fig in PRINTED["8.3"]["Kd"]:
            run_pd = simulate_example_8_3(kp, kd_fig, t_final=t_final)
            out["pd"][kd_fig] = {
                "error_final": run_pd["error_final"],
                "overshoot": float(np.max(run_pd["theta"]) / p["theta_d"] - 1.0),
            }
        out["pid"] = {
            "error_final": pid_run["error_final"],
            "theta_final": pid_run["theta_final"],
            "overshoot": float(np.max(pid_run["theta"]) / p["theta_d"] - 1.0),
        }
    return out


# --------------------------------------------------------------------------- Example 8.4


def example_8_4(
    *,
    wn: float = 10.0,
    zeta: float = 1.0,
    e0: float = 0.05,
    duration: float = 1.0,
    Ts: float = 1e-4,
) -> dict[str, Any]:
    """Example 8.4: the one-link arm with a point load under the law (8.146).

    Evaluates (8.142)/(8.144) at the documented arm (:mod:`armbench.model.robots.onelink`) beside
    the arm's Pinocchio model, then runs (8.146) on armbench's simulator (ideal sensors,
    period ``Ts``) along a quintic from 0 to 1 rad in ``duration``, starting ``e0`` below the
    reference at rest. (8.146) is computed torque with the exact model: ``Kp = I wn^2``,
    ``Kv = 2 zeta wn I`` in the text's units. Returns ``I``/``gravity_amplitude`` (closed
    form and model), ``Kp``/``Kv``, the Result ``result``, the solution ``e_theory`` of
    (8.143) on the result's time grid and ``max_deviation`` between the two errors [rad].
    """
    from armbench.control.computed_torque import ComputedTorque
    from armbench.model import robots
    from armbench.model.robots import onelink
    from armbench.motion.trajectory import Quintic
    from armbench.sim.sensors import Sensors
    from armbench.sim.simulate import Scenario, simulate

    wn = check_positive("wn", wn)
    zeta = check_positive("zeta", zeta)
    e0 = check_real("e0", e0)
    arm = robots.load("one-link")
    m, mL, ll, g = onelink.M_LINK, onelink.M_LOAD, onelink.LENGTH, onelink.G0
    inertia = (m / 3.0 + mL) * ll**2  # (8.144)
    grav_amp = (m / 2.0 + mL) * g * ll  # (8.142)
    q = np.zeros(1)
    model_I = float(arm.mass_matrix(q)[0, 0])
    model_g = float(arm.gravity(q)[0])
    ct = ComputedTorque(model=arm, Kp=wn * wn, Kd=2.0 * zeta * wn, Ts=Ts)
    ref = Quintic([0.0], [1.0], duration)
    sc = Scenario(
        robot=arm,
        controller=ct,
        reference=ref,
        duration=duration,
        sensors=Sensors.ideal(),
        q0=np.array([-e0]),
        qd0=np.zeros(1),
        name="textbook/example-8.4",
    )
    res = simulate(sc)
    t = res.t
    if zeta == 1.0:  # (8.143) from e(0) = e0, e'(0) = 0
        e_th = e0 * (1.0 + wn * t) * np.exp(-wn * t)
    else:
        s1, s2 = np.roots([1.0, 2.0 * zeta * wn, wn * wn])
        c2 = e0 * s1 / (s1 - s2)
        e_th = np.real((e0 - c2) * np.exp(s1 * t) + c2 * np.exp(s2 * t))
    e_sim = res.e[:, 0]
    return {
        "I": inertia,
        "I_model": model_I,
        "gravity_amplitude": grav_amp,
        "gravity_model": model_g,
        "Kp": inertia * wn * wn,
        "Kv": 2.0 * zeta * wn * inertia,
        "result": res,
        "e_theory": e_th,
        "max_deviation": float(np.max(np.abs(e_sim - e_th))),
        "e_at": {
            tt: (float(np.interp(tt, t, e_th)), float(np.interp(tt, t, e_sim)))
            for tt in (0.1, 0.2, 0.5)
        },  # fmt: skip
    }


# --------------------------------------------------------------------------- the study


def _row(example: str, what: str, printed: Any, ours: float, unit: str = "") -> list[Any]:
    diff = float(ours - printed) if isinstance(printed, int | float) else ""
    return [example, what + (f" [{unit}]" if unit else ""), printed, float(ours), diff]


def run(
    *,
    kp: float = 30.0,
    kd: float = 0.02,
    ki: float = 30.0,
    wn: float = 10.0,
    Ts: float = 1e-4,
    short: bool = False,
    figures: bool = False,
) -> StudyResult:
    """Run the three examples (module doc) and set the printed numbers beside ours.

    kp, kd, ki: the Example 8.3 PID gains (Kp = 30 and Kd = 0.02 survive in the text, Ki is
    chosen); wn: the Example 8.4 closed-loop natural frequency (critically damped); Ts: its
    controller and integration period; ``short``: 3 s instead of 10 s for the Example 8.3
    simulations (the errors have settled by then); figures: draw the Example 8.4 errors.
    """
    t_final = 3.0 if short else 10.0
    r1 = example_8_1()
    r3 = example_8_3(kp, kd, ki, t_final=t_final)
    r4 = example_8_4(wn=wn, Ts=Ts)
    b1, b3 = PRINTED["8.1"], PRINTED["8.3"]
    rows = [
        _row("8.1", "natural frequency wn (8.118)", b1["wn"], r1["wn"], "rad/s"),
        _row("8.1", "damping ratio zeta (8.120)", b1["zeta"], r1["zeta"]),
        _row(
            "8.1", "steady state 2 N m / k (8.126)", b1["steady_state"], r1["steady_state"], "rad"
        ),
        _row(
            "8.1",
            "amplitude 0.2 / sqrt(1 - zeta^2) (8.126)",
            b1["response_amplitude"],
            r1["response_amplitude"],
            "rad",
        ),  # fmt: skip
        _row("8.1", "decay rate zeta wn (8.126)", b1["decay_rate"], r1["decay_rate"], "1/s"),
        _row("8.1", "damped frequency (8.126)", b1["wd"], r1["wd"], "rad/s"),
        _row("8.1", "phase acos(zeta) (8.126)", b1["phase_deg"], r1["phase_deg"], "deg"),
        _row(
            "8.3", "back-EMF Kb (8.134)", b3["Kb_V_per_krpm"], r3["Kb_V_per_krpm"], "V/1000 rpm"
        ),  # fmt: skip
        _row(
            "8.3",
            "tachometer Ktach (8.134)",
            b3["Ktach_V_per_krpm"],
            r3["Ktach_V_per_krpm"],
            "V/1000 rpm",
        ),  # fmt: skip
        _row(
            "8.3",
            "s^1 coefficient, joint model (8.137)",
            b3["characteristic"][1],
            r3["characteristic"][1],
            "1/s",
        ),  # fmt: skip
        _row(
            "8.3",
            "s^0 coefficient, joint model (8.137)",
            b3["characteristic"][2],
            r3["characteristic"][2],
            "1/s^2",
        ),  # fmt: skip
        _row("8.3", "natural frequency wn (8.138)", b3["wn"], r3["wn"], "rad/s"),
        _row("8.3", "damping ratio zeta (8.139)", b3["zeta"], r3["zeta"]),
        _row("8.4", "I = (m/3 + m_L) l^2 (8.144), model", r4["I"], r4["I_model"], "kg m^2"),
        _row(
            "8.4",
            "(m/2 + m_L) g l (8.142), model",
            r4["gravity_amplitude"],
            r4["gravity_model"],
            "N m",
        ),  # fmt: skip
    ]
    for tt, (th, sim) in r4["e_at"].items():
        rows.append(_row("8.4", f"error at t = {tt:g} s, (8.143) vs simulated", th, sim, "rad"))
    printed = {
        "title": "Printed values beside ours (Example 8.4: the text's formulas at the "
        "documented one-link arm)",
        "columns": ["Example", "Quantity", "Textbook", "armbench", "armbench - textbook"],
        "rows": rows,
        "best": [None] * 5,
    }
    p_only, pid = r3["p_only"], r3["pid"]
    stated = {
        "title": f"Example 8.3, step to pi/4 under the 9.8 sin(theta) load (Kp = {kp:g}; PID "
        f"Kd = {kd:g}, Ki = {ki:g}), what the text states without numbers (Figs. 8.31-8.32)",
        "columns": [
            "Controller",
            "Textbook",
            "final error [rad]",
            "fixed point [rad]",
            "overshoot",
        ],  # fmt: skip
        "rows": [
            [
                "P",
                "steady-state error present",
                p_only["error_final"],
                p_only["error_analytic"],
                p_only["overshoot"],
            ],  # fmt: skip
            *(
                [
                    f"PD, Kd = {k:g}",
                    "smaller overshoot, the same error",
                    v["error_final"],
                    p_only["error_analytic"],
                    v["overshoot"],
                ]  # fmt: skip
                for k, v in r3["pd"].items()
            ),
            ["PID", "integral term eliminates it", pid["error_final"], 0.0, pid["overshoot"]],
        ],
        "best": [None] * 5,
    }
    pid_char = ", ".join(f"{c:g}" for c in r3["pid_characteristic"])
    notes = "\n".join(
        [
            f"- 8.1: critical damping at B = 2 sqrt(J k) = {r1['B_critical']:.4f} N m s/rad "
            "(8.121).",
            f"- 8.3: PID characteristic polynomial [{pid_char}], Routh stable: "
            f"{r3['pid_routh_stable']}.",
            f"- 8.4: gains in the text's units Kp = {r4['Kp']:.4g} N m/rad, "
            f"Kv = {r4['Kv']:.4g} N m s/rad; largest |simulated - (8.143)| error "
            f"{r4['max_deviation']:.2e} rad over the run (Ts = {Ts:g} s).",
        ]
    )
    res = r4["result"]
    out = StudyResult(
        name="textbook",
        title="Textbook worked examples 8.1, 8.3 and 8.4: printed numbers beside armbench's",
        results={"Example 8.4 (computed torque, 8.146)": res},
        tables=[printed, stated],
        notes=notes,
        options=dict(kp=kp, kd=kd, ki=ki, wn=wn, Ts=Ts, short=short),
        extra={"8.1": r1, "8.3": r3, "8.4": {k: v for k, v in r4.items() if k != "result"}},
    )
    if figures:
        out.figure()
    return out
