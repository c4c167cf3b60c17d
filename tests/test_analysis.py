"""Tests of armbench.analysis.linear against closed forms, numpy/scipy and python-control (the
textbook's worked examples are the study "textbook": tests/test_study_textbook.py)."""

from __future__ import annotations

import math
from dataclasses import replace

import control
import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg

from armbench.analysis import linear as an
from armbench.model.actuators import Actuator, DCMotor
from armbench.util.errors import ValidationError

# Pittman GM9413 values from SOURCES.md, 127.7:1 gearhead.
PITTMAN = DCMotor(
    Kt=0.0395, Ke=0.0395, R=8.33, L=6.17e-3, Jm=2.80e-6, Bm=7.6e-7, V_max=19.1, I_max=2.0
)
ACT = Actuator(motor=PITTMAN, gear_ratio=127.7, belt_ratio=1.5)


# --------------------------------------------------------------------------- second order


def test_second_order_roundtrip_and_damp():
    for wn, zeta in [(3.0, 0.2), (10.0, 0.707), (2.0, 1.5), (5.0, 1.0)]:
        sys = an.second_order(wn, zeta)
        w, z = an.natural_frequency_damping(sys)
        assert w == pytest.approx(wn, rel=1e-6)
        assert z == pytest.approx(zeta, rel=1e-5)
        assert control.dcgain(sys) == pytest.approx(1.0, rel=1e-12)
    # complex pair: same as python-control's damp
    wn_c, z_c, _ = control.damp(an.second_order(4.0, 0.3), doprint=False)
    assert an.natural_frequency_damping(an.second_order(4.0, 0.3)) == pytest.approx(
        (wn_c[0], z_c[0]), rel=1e-12
    )


def test_natural_frequency_damping_rejects():
    with pytest.raises(ValidationError, match="second order"):
        an.natural_frequency_damping(control.tf([1], [1, 2, 3, 4]))
    with pytest.raises(ValidationError, match="p1 \\* p2"):
        an.natural_frequency_damping(control.tf([1], [1, 1, 0]))  # pole at the origin
    with pytest.raises(ValidationError, match="wn"):
        an.second_order(0.0, 0.5)
    with pytest.raises(ValidationError, match="zeta"):
        an.second_order(1.0, float("nan"))


def test_poles_sorted_match_numpy():
    sys = control.tf([1], [1, 6, 11, 6])
    np.testing.assert_allclose(an.poles(sys), [-3, -2, -1], atol=1e-9)


# --------------------------------------------------------------------------- mass-spring-damper


def test_mass_spring_damper_zeta_formula():
    J, k, B = 2.5, 40.0, 3.0
    w, z = an.natural_frequency_damping(an.mass_spring_damper(J, k, B))
    assert w == pytest.approx(math.sqrt(k / J))  # (8.118)
    assert z == pytest.approx(B / (2 * math.sqrt(J * k)))  # (8.120)
    with pytest.raises(ValidationError, match="^J:"):
        an.mass_spring_damper(0.0, 1.0, 1.0)


# --------------------------------------------------------------------------- step metrics


@pytest.mark.parametrize("zeta", [0.1, 0.316, 0.5, 0.8])
def test_step_metrics_overshoot_closed_form(zeta):
    wn = 5.0
    m = an.step_metrics(an.second_order(wn, zeta))
    mp = math.exp(-zeta * math.pi / math.sqrt(1 - zeta**2))
    assert abs(m["overshoot"] - mp) < 1e-3
    assert m["overshoot_percent"] == pytest.approx(100 * m["overshoot"])
    assert m["peak"] == pytest.approx(1 + mp, abs=1e-3)
    assert m["peak_time"] == pytest.approx(math.pi / (wn * math.sqrt(1 - zeta**2)), rel=1e-3)
    assert m["steady_state"] == pytest.approx(1.0)


def test_step_metrics_first_order_rise_and_settling():
    tau = 0.5
    m = an.step_metrics(control.tf([1], [tau, 1]))
    assert m["rise_time"] == pytest.approx(tau * math.log(9), rel=1e-3)  # 10-90 %
    assert m["settling_time"] == pytest.approx(tau * math.log(50), rel=1e-3)  # 2 %
    assert m["overshoot"] == pytest.approx(0.0, abs=1e-9)


def test_step_metrics_rejects_unstable_and_bad_T():
    with pytest.raises(ValidationError, match="stable"):
        an.step_metrics(control.tf([1], [1, 0, 1]))
    with pytest.raises(ValidationError, match="^T:"):
        an.step_metrics(an.second_order(1, 0.5), T=[0.0, 2.0, 1.0])


def test_step_figure_saves_png(tmp_path):
    path = tmp_path / "step.png"
    fig = an.step_figure(
        [an.second_order(3, 0.3), an.second_order(3, 1.0)], path, labels=["0.3", "1.0"]
    )
    assert path.stat().st_size > 1000
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    line = fig.axes[0].lines[1]
    y_ref = control.step_response(an.second_order(3, 1.0)).outputs.ravel()
    np.testing.assert_allclose(line.get_ydata(), y_ref)
    assert isinstance(fig.canvas, FigureCanvasAgg) and len(fig.axes[0].lines) == 2


# --------------------------------------------------------------------------- joint model


def _state_space_joint(act: Actuator, Jl: float, Bl: float) -> control.StateSpace:
    """Independent reference: x = [q, q', i] with the motor equations written out."""
    m, N = act.motor, act.ratio
    J, B = Jl + N**2 * m.Jm, Bl + N**2 * m.Bm
    A = [[0, 1, 0], [0, -B / J, N * m.Kt / J], [0, -m.Ke * N / m.L, -m.R / m.L]]
    return control.ss(A, [[0], [0], [1 / m.L]], [[1, 0, 0]], [[0]])


def test_joint_model_third_order_matches_state_space():
    Jl, Bl = 0.05, 0.02
    G = an.joint_model(ACT, Jl, Bl, inductance=True)
    ref = _state_space_joint(ACT, Jl, Bl)
    np.testing.assert_allclose(an.poles(G), an.poles(ref), rtol=1e-8, atol=1e-10)
    for s in (0.3j, 2.0 + 5j, 40j):
        assert complex(G(s)) == pytest.approx(complex(ref(s)), rel=1e-9)


def test_joint_model_torque_input_is_8_27():
    Jl, Bl = 0.05, 0.02
    G = an.joint_model(ACT, Jl, Bl, input="torque")
    J_eff, B_eff = an.effective_inertia_damping(ACT, Jl, Bl)
    N = ACT.ratio
    assert J_eff == pytest.approx(PITTMAN.Jm + Jl / N**2)  # (8.28)
    for s in (0.5j, 3 + 1j):
        # motor side theta_m / tau_m = 1/(J_eff s^2 + B_eff s), q = theta_m / N
        assert complex(G(s)) == pytest.approx(1 / (N * (J_eff * s**2 + B_eff * s)), rel=1e-12)
    with pytest.raises(ValidationError, match="inductance"):
        an.joint_model(ACT, Jl, input="torque", inductance=True)


def test_joint_model_inductance_tends_to_quasi_static():
    Jl, Bl = 0.05, 0.02
    G0 = an.joint_model(ACT, Jl, Bl)
    N, m = ACT.ratio, PITTMAN
    J, B = Jl + N**2 * m.Jm, Bl + N**2 * m.Bm
    p_mech = -(B + ACT.emf_damping) / J
    assert an.poles(G0)[0].real == pytest.approx(p_mech, rel=1e-12)
    vel_gain = ACT.torque_per_volt / (B + ACT.emf_damping)  # q'/V at DC
    errs = []
    for L in (6.17e-3, 6.17e-5, 6.17e-7):
        G = an.joint_model(replace(ACT, motor=replace(m, L=L)), Jl, Bl, inductance=True)
        GL_vel = control.minreal(G * control.tf([1, 0], [1]), verbose=False)
        assert control.dcgain(GL_vel) == pytest.approx(vel_gain, rel=1e-9)  # independent of L
        p = an.poles(G)
        assert p[0].real == pytest.approx(-m.R / L, rel=0.05)  # electrical pole
        dominant = p[np.argmin(np.abs(p - p_mech))]
        errs.append(abs(dominant - p_mech) / abs(p_mech))
    assert errs[-1] < 1e-5 and errs[0] > errs[1] > errs[2]
    # L = 0 with inductance=True is the quasi-static model itself
    G_zero = an.joint_model(replace(ACT, motor=replace(m, L=0.0)), Jl, Bl, inductance=True)
    np.testing.assert_allclose(an.poles(G_zero), an.poles(G0))


def test_joint_model_validation():
    with pytest.raises(ValidationError, match="^input:"):
        an.joint_model(ACT, 0.1, input="current")
    with pytest.raises(ValidationError, match="^link_inertia:"):
        an.joint_model(ACT, -0.1)
    no_rotor = replace(ACT, motor=replace(PITTMAN, Jm=0.0))
    with pytest.raises(ValidationError, match="^link_inertia:"):
        an.joint_model(no_rotor, 0.0)


# --------------------------------------------------------------------------- partitioned PD


def test_pd_gains_partitioned_loop_is_inertia_independent():
    wn, zeta = 12.0, 0.8
    for J, B in [(0.3, 0.1), (4.0, 2.0)]:
        g = an.pd_gains(wn, zeta, J, B)
        assert (g["kp"], g["kv"]) == pytest.approx((144.0, 19.2))
        assert g["alpha"] == J and g["Kp"] == pytest.approx(J * 144.0)
        # tau = alpha(kp e + kv e') + beta q' on the J, B plant: the B terms cancel
        loop = an.closed_loop_pd(J, B, g["Kp"], g["Kv"] - B, derivative="measurement")
        assert an.natural_frequency_damping(loop) == pytest.approx((wn, zeta), rel=1e-9)
    g = an.pd_gains(5.0, 1.0, 1.0)
    assert g["kv"] == pytest.approx(2 * math.sqrt(g["kp"]))  # critical damping (8.43)


def test_pd_steady_state_error_and_disturbance_loop():
    kp, kv, d = 100.0, 20.0, 3.0
    loop = an.closed_loop_pd(1.0, 0.0, kp, kv, output="disturbance")
    assert control.dcgain(loop) * d == pytest.approx(an.pd_steady_state_error(d, kp))  # (8.51)
    assert an.pd_steady_state_error(d, kp) == pytest.approx(0.03)
    assert an.pd_steady_state_error(d, kp, alpha=2.0) == pytest.approx(0.015)
    pid = an.closed_loop_pid(1.0, 0.0, kp, kv, 50.0, output="disturbance")
    assert control.dcgain(pid) == pytest.approx(0.0, abs=1e-15)  # (8.59)


def test_closed_loop_pid_reference_tracks():
    loop = an.closed_loop_pid(2.0, 0.5, 80.0, 12.0, 40.0)
    assert control.dcgain(loop) == pytest.approx(1.0)
    np.testing.assert_allclose(loop.den[0][0], [2.0, 12.5, 80.0, 40.0])
    np.testing.assert_allclose(loop.num[0][0], [12.0, 80.0, 40.0])
    loop_m = an.closed_loop_pid(2.0, 0.5, 80.0, 12.0, 40.0, derivative="measurement")
    np.testing.assert_allclose(loop_m.num[0][0], [80.0, 40.0])


def test_resonance_kp_bound():
    r = an.resonance_kp_bound(20.0, J0=2.0, J_max=8.0, kp=30.0, zeta=1.0)
    assert r["w_res"] == pytest.approx(10.0)  # (8.44) 20 sqrt(2/8)
    assert r["wn_max"] == pytest.approx(5.0)  # (8.45)
    assert r["kp_max"] == pytest.approx((0.5 * 20.0) ** 2 * 2.0 / 8.0)  # (8.46)/(8.52)
    assert r["kv_at_kp_max"] == pytest.approx(10.0)
    assert r["ok"] is False and r["margin"] == pytest.approx(25.0 / 30.0)
    assert an.resonance_kp_bound(20.0, 2.0, 8.0, kp=25.0)["ok"] is True
    # the servo loop at kp_max has its natural frequency at w_res / 2
    loop = an.closed_loop_pd(1.0, 0.0, r["kp_max"], r["kv_at_kp_max"])
    assert an.poles(loop)[0].real == pytest.approx(-r["w_res"] / 2, rel=1e-6)
    assert an.resonance_kp_bound(30.0)["kp_max"] == pytest.approx(225.0)
    with pytest.raises(ValidationError, match="J_max"):
        an.resonance_kp_bound(20.0, J0=2.0)


# --------------------------------------------------------------------------- Routh-Hurwitz


def test_routh_known_cubics():
    stable, col = an.routh_stable([1, 2, 3, 1])  # 2*3 > 1
    assert stable
    np.testing.assert_allclose(col, [1, 2, 2.5, 1])
    stable, col = an.routh_stable([1, 1, 2, 8])  # 1*2 < 8: two RHP roots
    assert not stable
    assert np.sum(np.diff(np.sign(col)) != 0) == 2
    assert np.sum(np.roots([1, 1, 2, 8]).real > 0) == 2
    assert an.routh_stable([-1, -2, -3, -1])[0]  # sign of the polynomial does not matter


def test_routh_degenerate_cases():
    assert not an.routh_stable([1, 1, 1, 1])[0]  # (s+1)(s^2+1): zero row, marginal
    assert not an.routh_stable([1, 0, 1, 1])[0]  # missing s^2 term
    stable, col = an.routh_stable([1, 1, 2, 2, 3])  # epsilon case, 2 RHP roots
    assert not stable and np.sum(np.roots([1, 1, 2, 2, 3]).real > 0) == 2
    assert np.sum(np.diff(np.sign(col)) != 0) == 2
    with pytest.raises(ValidationError, match="^coeffs:"):
        an.routh_stable([0, 1, 2])
    with pytest.raises(ValidationError, match="^coeffs:"):
        an.routh_stable([1, float("inf"), 2])


def test_routh_random_polynomials_vs_numpy_roots():
    rng = np.random.default_rng(7)
    checked = 0
    for _ in range(400):
        n = int(rng.integers(2, 8))
        roots = rng.normal(-0.3, 1.0, n // 2) + 1j * rng.normal(0, 2.0, n // 2)
        roots = np.concatenate([roots, roots.conj(), rng.normal(-0.3, 1.0, n % 2)])
        if np.min(np.abs(roots.real)) < 1e-3:
            continue
        coeffs = np.real(np.poly(roots)) * rng.uniform(0.5, 3.0)
        expected = bool(np.all(np.roots(coeffs).real < 0))
        assert an.routh_stable(coeffs)[0] == expected, coeffs
        checked += 1
    assert checked > 300


def test_check_pid_routh_vectorized_matches_routh():
    kp = np.array([100.0, 100.0, 100.0, 4000.0])
    kv = np.array([20.0, 20.0, 20.0, 0.8])
    ki = np.array([1999.0, 2000.0, 2001.0, 3000.0])
    ok = an.check_pid_routh(kp, kv, ki)
    np.testing.assert_array_equal(ok, [True, False, False, True])
    for j in range(4):
        roots_ok = bool(np.all(np.roots([1, kv[j], kp[j], ki[j]]).real < -1e-9))
        assert ok[j] == roots_ok == an.routh_stable([1, kv[j], kp[j], ki[j]])[0]
    assert an.check_pid_routh(1.0, 1.0, 0.5) is True
    assert an.check_pid_routh(1.0, -1.0, 0.5) is False


def test_require_pid_routh():
    an.require_pid_routh([100.0, 50.0], [20.0, 14.0], [1000.0, 0.0])  # Ki = 0 allowed (PD)
    with pytest.raises(ValidationError, match="Ki < Kp\\*Kv") as exc:
        an.require_pid_routh([100.0, 50.0], [20.0, 14.0], [1000.0, 700.0])
    assert exc.value.field == "Ki" and "joint 1" in str(exc.value)
    with pytest.raises(ValidationError) as exc:
        an.require_pid_routh(10.0, 2.0, 25.0)
    assert exc.value.field == "Ki" and "Ki" in str(exc.value)
    with pytest.raises(ValidationError) as exc:
        an.require_pid_routh(10.0, 2.0, 0.0, allow_zero_ki=False)
    assert exc.value.field == "Ki"
    with pytest.raises(ValidationError) as exc:
        an.require_pid_routh([10.0, -1.0], 2.0, 1.0)
    assert exc.value.field == "Kp"
    with pytest.raises(ValidationError) as exc:
        an.require_pid_routh(10.0, [2.0, 2.0, 2.0], [1.0, 2.0])
    assert exc.value.field == "Ki"
