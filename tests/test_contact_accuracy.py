"""Contact checked for accuracy, not only stability: RK4's amplitude error per period of the
contact mode against its closed form (measured on simulated oscillations), the stability
refusal and the term it names, the friction's regularised slope, the impact peak over the
integration stages against v sqrt(k m), and the lift-off after a force set-point's step."""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np
import pytest

import armbench as ab
from armbench.control import Controller, get
from armbench.control.force import ForceSetpoint
from armbench.model import robots
from armbench.motion import trajectory as tr
from armbench.sim import simulate as simulation
from armbench.sim.environment import (
    RK4_LIMIT,
    ContactAccuracyWarning,
    ContactWarning,
    Environment,
    accuracy_limit,
    mass_spring_arm,
    rk4_period_error,
)
from armbench.sim.plant import PlantOptions
from armbench.util.errors import ValidationError

SLIDER = mass_spring_arm(1.0)  # m_eff = 1 kg along x
CART = robots.load("cartesian-2")  # x carries 2 kg, y 1 kg, no friction, no actuators
WALL_X = dict(point=(0.0, 0.0, 0.0), normal=(-1.0, 0.0, 0.0))  # the slider presses along +x
H = 1e-3


@dataclass(frozen=True, eq=False)
class _Push(Controller):
    """A constant force per joint: the textbook's mass driven by f, nothing else."""

    force: tuple = (0.0,)

    def step(self, state, t, y, r):
        return np.array(self.force, float)

    def init_state(self, ctx):
        return None


def _run(sc, **kw):
    """The result and the contact warnings of a run (every one, however often seen)."""
    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        r = ab.simulate(sc, **kw)
    return r, [str(w.message) for w in seen if issubclass(w.category, ContactWarning)]


def _slider(env, q0, qd0=0.0, *, force=0.0, duration=0.2, substeps=1):
    return ab.Scenario(
        robot=SLIDER, controller=_Push((force,)), reference=tr.Constant(np.array([0.0])),
        duration=duration, q0=np.array([q0]), qd0=np.array([qd0]), sensors=ab.Sensors.ideal(),
        environment=env, plant=PlantOptions(substeps=substeps), Ts=H,
    )  # fmt: skip


def _undamped_loss(theta):
    """RK4 on y'' = -w^2 y, theta = h w: |R(i theta)|^2 = 1 - theta^6/72 + theta^8/576, so
    the amplitude per period 2 pi / w is that to the power pi / theta."""
    return (1 - theta**6 / 72 + theta**8 / 576) ** (math.pi / theta) - 1


def test_the_accuracy_limit_is_the_one_percent_crossing_of_the_closed_form():
    undamped = accuracy_limit(math.pi / 2)
    assert undamped == pytest.approx(0.7566, abs=1e-4)
    assert _undamped_loss(undamped) == pytest.approx(-0.01, rel=1e-6)
    # the audit's figures: 18 % of the amplitude left per period at the stability limit
    assert _undamped_loss(2.5) + 1 == pytest.approx(0.1825, abs=1e-4)
    assert rk4_period_error(2.5j) == pytest.approx(_undamped_loss(2.5), rel=1e-12)
    # at every damping the limit is the first h |s| where the extra loss or gain per period
    # 2 pi / |s| reaches 1 %: (|R(z)| / e^Re z)^(2 pi / |z|) - 1, R by numpy's polyval
    for zeta in (0.1, 0.5, 0.9, 1.0):
        d = complex(-zeta, math.sqrt(1 - zeta * zeta))
        lim = accuracy_limit(math.atan2(d.imag, d.real))
        x = np.linspace(0.01, lim, 400)
        z = x * d
        err = (np.abs(np.polyval([1 / 24, 1 / 6, 1 / 2, 1, 1], z)) / np.exp(z.real)) ** (
            2 * np.pi / x
        ) - 1
        assert np.all(np.abs(err[:-1]) < 0.01) and abs(err[-1]) == pytest.approx(0.01, rel=1e-6)
    assert accuracy_limit(math.pi) == pytest.approx(0.584, abs=1e-3)  # real roots (friction)
    # the refusal at 2.5 stays inside RK4's stability boundary at every damping (2.62 at
    # its narrowest): |R| = 1 on the boundary, |R| < 1 at radius 2.5
    for phi in np.linspace(math.pi / 2, math.pi, 181):
        z = RK4_LIMIT * complex(math.cos(phi), math.sin(phi))
        assert abs(1 + z + z**2 / 2 + z**3 / 6 + z**4 / 24) < 1 - 1e-3


@pytest.mark.parametrize("theta", [0.75, 0.765])
def test_contact_oscillation_decays_per_period_as_the_closed_form_and_warns_above_the_limit(
    theta,
):
    # the slider pushed by 100 N into an undamped wall, started 50 % past its equilibrium:
    # it oscillates in contact at w = theta / h. In (y, v / w) the RK4 step is |R| times a
    # rotation, so the amplitude sqrt(y^2 + (v / w)^2) shrinks by |R| exactly per step
    w = theta / H
    ke, F0 = w * w, 100.0
    x_eq = F0 / ke
    r, seen = _run(_slider(Environment(**WALL_X, ke=ke), 1.5 * x_eq, force=F0))
    assert np.all(r.contact["depth"] > 0)  # never leaves the wall
    amp = np.hypot(r.q[:, 0] - x_eq, r.qd[:, 0] / w)
    per_period = (amp[-1] / amp[0]) ** (2 * math.pi / (theta * (amp.size - 1))) - 1
    assert per_period == pytest.approx(_undamped_loss(theta), rel=1e-9)
    if theta < accuracy_limit(math.pi / 2):
        assert per_period > -0.01 and seen == []
        return
    assert per_period < -0.01
    assert len(seen) == 1
    msg = seen[0]
    assert msg.startswith("environment.ke: ")
    for text in ("h |s| = 0.765", "limit 0.757", "loses 1.06 %", "2 plant substeps"):
        assert text in msg, (text, msg)
    with pytest.warns(ContactAccuracyWarning, match=r"h \|s\| = 0\.765"):
        ab.simulate(_slider(Environment(**WALL_X, ke=ke), 1.5 * x_eq, force=F0))
    # the substeps it names bring the loss under 1 % and the warning goes
    r2, seen2 = _run(_slider(Environment(**WALL_X, ke=ke), 1.5 * x_eq, force=F0, substeps=2))
    amp2 = np.hypot(r2.q[:, 0] - x_eq, r2.qd[:, 0] / w)
    assert (amp2[-1] / amp2[0]) ** (2 * math.pi / (theta * (amp2.size - 1))) - 1 > -0.01
    assert seen2 == []


def test_stability_refusal_is_unchanged_and_just_inside_it_warns():
    sc = _slider(Environment(**WALL_X, ke=1e7), 0.0, duration=0.01)
    with pytest.raises(ValidationError) as e:
        ab.simulate(sc)
    assert e.value.field == "environment.ke"
    msg = str(e.value)
    assert "0.000791 s" in msg and "k_e <= 6.25e+06 N/m" in msg
    # h |s| = 2.51 is refused, 2.49 runs, with the accuracy warning (it gains energy there)
    with pytest.raises(ValidationError):
        ab.simulate(sc.replace(environment=Environment(**WALL_X, ke=(2.51 / H) ** 2)))
    _, seen = _run(sc.replace(environment=Environment(**WALL_X, ke=(2.49 / H) ** 2)))
    assert len(seen) == 1 and "h |s| = 2.49" in seen[0] and "4 plant substeps" in seen[0]


def test_damping_dominated_refusal_names_the_damping_and_its_bound():
    # k_e alone is soft (h w_n = 0.1) but b_e = 3000 N s/m over critical puts the fast root
    # at (b + sqrt(b^2 - 4 m k)) / 2m = 2996.7 1/s: the bound is b_e <= m L / h + k h / L
    ke = 1e4
    bound = 1.0 * RK4_LIMIT / H + ke * H / RK4_LIMIT
    sc = _slider(Environment(**WALL_X, ke=ke, be=3000.0), 0.0, duration=0.01)
    with pytest.raises(ValidationError) as e:
        ab.simulate(sc)
    msg = str(e.value)
    assert e.value.field == "environment.be"
    assert f"b_e <= {bound:.4g} N s/m" in msg and "|s| = 2997 1/s" in msg
    assert "k_e <=" not in msg  # 0.3 said 'k_e <= 0 N/m'
    with pytest.raises(ValidationError):
        ab.simulate(sc.replace(environment=Environment(**WALL_X, ke=ke, be=bound + 1)))
    _, seen = _run(sc.replace(environment=Environment(**WALL_X, ke=ke, be=bound - 1)))
    assert len(seen) == 1 and seen[0].startswith("environment.be: ")


def _creep(v_s):
    # the cartesian arm pressed by 100 N into the wall y = 0.5 and pushed along it by 25 N,
    # half the friction mu f_n: the regularised law creeps at v = v_s atanh(F_t / (mu f_n))
    fn, Ft, ke = 100.0, 25.0, 1e4
    env = Environment(point=(0, 0.5, 0), normal=(0, -1, 0), ke=ke, mu=0.5, v_s=v_s)
    sc = ab.Scenario(
        robot=CART, controller=_Push((Ft, fn)), reference=tr.Constant(np.array([0.3, 0.5])),
        duration=0.3, q0=np.array([0.3, 0.5 + fn / ke]), qd0=np.zeros(2),
        sensors=ab.Sensors.ideal(), environment=env, Ts=H,
    )  # fmt: skip
    return sc, v_s * math.atanh(Ft / (0.5 * fn))


def test_friction_slope_is_held_to_the_same_limits(monkeypatch):
    # slope c = mu f_n / v_s against m_t = 2 kg: h c / m_t = 0.25, 1.25, 5
    sc, v = _creep(0.1)
    r, seen = _run(sc)
    assert seen == []
    assert r.qd[-1, 0] == pytest.approx(v, rel=1e-9)
    sc, v = _creep(0.02)
    _, seen = _run(sc)
    assert len(seen) == 1 and seen[0].startswith("environment.v_s: ")
    for text in ("= 2500 N s/m", "m_t = 2 kg", "h c / m_t = 1.25", "accuracy limit 0.584",
                 "v_s >= 0.0428 m/s", "3 plant substeps"):  # fmt: skip
        assert text in seen[0], (text, seen[0])
    sc, v = _creep(0.005)
    with pytest.raises(ValidationError) as e:
        ab.simulate(sc)
    assert e.value.field == "environment.v_s"
    for text in ("= 1e+04 N s/m", "h c / m_t = 5", "stability limit 2.5", "v_s >= 0.0428 m/s",
                 "9 plant substeps"):  # fmt: skip
        assert text in str(e.value), (text, str(e.value))
    # what the refusal spares: the same run let through creeps at 2.6x the closed form and
    # logs 45 N of friction against the 25 N that push it
    monkeypatch.setattr(simulation, "check_friction", lambda *a, **k: None)
    r = ab.simulate(sc)
    assert r.qd[-1, 0] > 2 * v
    assert abs(r.contact["F"][-1, 0]) > 40.0


def test_impact_peak_over_the_stages_meets_v_sqrt_km():
    # a 1 kg mass hits an undamped 1e6 N/m wall at 0.1 m/s: F_peak = v sqrt(k m) = 100 N,
    # a quarter period (1.57 ms) after first contact; the start is placed so that the peak
    # falls between two 1 ms samples, where the samples see 100 cos(w Ts / 2) = 87.8 N
    k, v = 1e6, 0.1
    w = math.sqrt(k)
    gap = v * (2.5e-3 - math.pi / (2 * w))
    sc = _slider(Environment(**WALL_X, ke=k), -gap, v, duration=0.01, substeps=8)
    r, seen = _run(sc)
    assert seen == []  # h w = 0.125
    exact = v * math.sqrt(k * 1.0)
    sampled = float(np.max(np.abs(r.contact["F"][:, 0])))
    peak = float(r.contact["F_peak"])
    assert peak == pytest.approx(exact, rel=2e-3)
    assert sampled < 0.9 * exact  # what the log's samples alone reported
    assert peak >= sampled
    assert r.qd[-1, 0] == pytest.approx(-v, rel=1e-3)  # undamped: it leaves at v
    # a branch after the impact keeps the peak of the history it shares
    base, out = simulation.simulate_branches(sc, {"same": sc}, at=0.005)
    assert float(out["same"].contact["F_peak"]) == float(base.contact["F_peak"]) == peak


FC = get("force-spring")
HYB = get("hybrid-force-position")


def _force_run(ctrl, robot, env, q0, duration=1.0):
    sc = ab.Scenario(
        robot=robot, controller=ctrl, reference=tr.Constant(np.array(q0)), duration=duration,
        q0=np.array(q0), sensors=ab.Sensors.ideal(), environment=env,
    )  # fmt: skip
    return _run(sc)


def test_lift_off_after_a_set_point_step_warns_with_the_sign_convention():
    # force-spring along d = +x against the wall of normal -x, from the surface: f = -F.x,
    # so +5 N presses and -5 N pulls the tool away
    env = Environment(**WALL_X, ke=1e4)

    def law(f_d):
        return FC(model=SLIDER, direction=(1, 0, 0), ke=1e4, Kp_f=100.0, Kd_f=20.0, f_d=f_d)

    r, seen = _force_run(law(5.0), SLIDER, env, [0.0])
    assert seen == [] and -r.contact["F"][-1, 0] == pytest.approx(5.0, rel=1e-3)
    r, seen = _force_run(law(-5.0), SLIDER, env, [0.0])
    assert np.all(r.contact["depth"][1:] < 0)
    assert len(seen) == 1
    for text in ("controller.f_d: ", "1 ms after", "f_d = -5 N at t = 0 s", "f = -F",
                 "f_d > 0 along its push direction d = (1, 0, 0)"):  # fmt: skip
        assert text in seen[0], (text, seen[0])
    # a step from pressing to pulling: the spring unloads in 11 ms, within its period 63 ms
    r, seen = _force_run(law(ForceSetpoint(((0.0, 5.0), (0.5, -5.0)))), SLIDER, env, [0.0])
    assert len(seen) == 1 and "11 ms after" in seen[0] and "at t = 0.5 s" in seen[0]
    _, seen = _force_run(law(ForceSetpoint(((0.0, 5.0), (0.5, 10.0)))), SLIDER, env, [0.0])
    assert seen == []
    # hybrid control on a floor (normal +y): pressing takes f_d < 0 along y
    floor = Environment(point=(0, 0.5, 0), normal=(0, 1, 0), ke=1e4, be=20.0)
    r, seen = _force_run(HYB(model=CART, C=(1.0, 0.0), ke=1e4, f_d=[0.0, -5.0]), CART, floor,
                         [0.3, 0.5], duration=0.5)  # fmt: skip
    assert seen == [] and r.contact["F"][-1, 1] == pytest.approx(5.0, rel=1e-3)
    _, seen = _force_run(HYB(model=CART, C=(1.0, 0.0), ke=1e4, f_d=[0.0, 5.0]), CART, floor,
                         [0.3, 0.5], duration=0.5)  # fmt: skip
    assert len(seen) == 1 and "f_d < 0 along y" in seen[0] and "f_d = (0, 5) N" in seen[0]


def test_the_stage_peak_is_the_same_on_the_compiled_path():
    # PD (a compiled law) drives the cartesian arm into the wall y = 0.5 at 0.2 m/s
    env = Environment(point=(0, 0.5, 0), normal=(0, -1, 0), ke=1e5, be=10.0)
    sc = ab.Scenario(
        robot=CART, controller=get("pd")(Kp=800.0, Kd=60.0),
        reference=tr.Constant(np.array([0.3, 0.52])), duration=0.1, q0=np.array([0.3, 0.499]),
        qd0=np.array([0.0, 0.2]), sensors=ab.Sensors.ideal(), environment=env,
    )  # fmt: skip
    a, b = ab.simulate(sc), ab.simulate(sc, compiled=False)
    assert float(a.contact["F_peak"]) == pytest.approx(float(b.contact["F_peak"]), abs=1e-12)
    assert float(a.contact["F_peak"]) >= np.linalg.norm(a.contact["F"], axis=1).max()
