"""Contact with the environment: the compiled tool kinematics against Pinocchio, the contact
law against its Python statement, static pushes against the closed-form equilibrium, the
stiffness limit, environment events, the force sensor's filter and quantizer, and the two
loop paths agreeing to 1e-12 under contact."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

import armbench as ab
from armbench.control import Controller, Measurement, get
from armbench.model import robots
from armbench.motion import trajectory as tr
from armbench.sim.environment import (
    Environment,
    contact_force,
    effective_mass,
    mass_spring_arm,
    tool_kinematics,
    tool_offset,
)
from armbench.sim.events import EnvironmentChange, TorqueStep
from armbench.sim.force_sensor import CONTACT_LOG, ForceSensor, sense_force
from armbench.sim.plant import DRIVE_TORQUE, PlantModel, PlantOptions
from armbench.sim.simulate import simulate_branches
from armbench.util.errors import ValidationError

PD = get("pd")
ARMS = [a for a in robots.names()]


@pytest.mark.parametrize("name", ARMS)
def test_tool_kinematics_match_pinocchio(name):
    arm = robots.load(name)
    J = PlantModel.build(arm, DRIVE_TORQUE, PlantOptions(), 1e-3).joints
    rng = np.random.default_rng(3)
    pos, vel, Jac = np.zeros(3), np.zeros(3), np.zeros((6, arm.n))
    for _ in range(5):
        q = rng.uniform(np.maximum(arm.q_min, -2), np.minimum(arm.q_max, 2))
        qd = rng.normal(size=arm.n)
        tool_kinematics(J, tool_offset(arm), q, qd, pos, vel, Jac)
        np.testing.assert_allclose(pos, arm.fk(q)[:3, 3], atol=1e-12)
        Jp = np.asarray(arm.jacobian(q)).reshape(6, arm.n)[:3]
        np.testing.assert_allclose(Jac[:3], Jp, atol=1e-12)
        np.testing.assert_allclose(vel, Jp @ qd, atol=1e-12)


def test_contact_law_compiled_equals_its_statement():
    env = Environment(point=(0.1, 0.2, 0.3), normal=(1.0, 2.0, -0.5), ke=3e3, be=40.0, mu=0.4)
    rng = np.random.default_rng(1)
    F = np.zeros(3)
    seen = {"free": 0, "pull": 0, "push": 0}
    for _ in range(300):
        x = env.point + rng.normal(scale=0.01, size=3)
        v = rng.normal(scale=0.5, size=3)
        d = contact_force(env.row(), x, v, F)
        ref = env.force(x, v)
        np.testing.assert_allclose(F, ref, atol=1e-12)
        fn = float(ref @ env.normal)
        assert fn >= 0.0  # never pulls
        if d <= 0:
            seen["free"] += 1
            assert np.all(ref == 0)
        elif fn == 0:
            seen["pull"] += 1  # in contact, leaving fast: the damper would pull, so zero
        else:
            seen["push"] += 1
            # normal part k d - b v_n, friction opposite the sliding speed, below mu f_n
            assert fn == pytest.approx(env.ke * d - env.be * float(env.normal @ v), rel=1e-12)
            ft = ref - fn * env.normal
            vt = v - (v @ env.normal) * env.normal
            assert ft @ vt < 0 and np.linalg.norm(ft) <= env.mu * fn * (1 + 1e-12)
    assert min(seen.values()) > 10


def test_environment_validation_names_the_field():
    with pytest.raises(ValidationError) as e:
        Environment(normal=(0, 0, 0))
    assert e.value.field == "environment.normal"
    with pytest.raises(ValidationError) as e:
        Environment(ke=-1.0)
    assert e.value.field == "environment.ke"
    with pytest.raises(ValidationError) as e:
        Environment(mu=float("nan"))
    assert e.value.field == "environment.mu"
    with pytest.raises(ValidationError) as e:
        EnvironmentChange(t=0.1).check(2, 1.0, "events[0]")
    assert e.value.field == "events[0]"
    with pytest.raises(ValidationError) as e:
        EnvironmentChange(t=0.1, ke=0.0).check(2, 1.0, "events[0]")
    assert e.value.field == "events[0].ke"


def _push(env, *, Kp=1000.0, Kd=100.0, yd=0.52, duration=1.5, events=(), **kw):
    arm = robots.load("cartesian-2")
    sc = ab.Scenario(
        robot=arm, controller=PD(Kp=Kp, Kd=Kd), reference=tr.Constant(np.array([0.3, yd])),
        duration=duration, q0=np.array([0.3, 0.45]), sensors=ab.Sensors.ideal(),
        environment=env, events=events, **kw,
    )  # fmt: skip
    return sc


def test_static_push_settles_at_the_spring_equilibrium():
    # PD on the y joint against a wall at y = 0.5 (normal -y): Kp (yd - y) = ke (y - 0.5)
    env = Environment(point=(0, 0.5, 0), normal=(0, -1, 0), ke=1e4, be=50.0)
    r = ab.simulate(_push(env))
    Kp, ke, yd = 1000.0, 1e4, 0.52
    f = Kp * ke / (Kp + ke) * (yd - 0.5)
    np.testing.assert_allclose(r.contact["F"][-1], [0.0, -f, 0.0], rtol=1e-6, atol=1e-9)
    assert r.contact["depth"][-1] == pytest.approx(f / ke, rel=1e-6)
    # the joints feel J^T F: the PD's torque balances the wall, the log's tau is the PD's
    assert r.tau[-1, 1] == pytest.approx(f, rel=1e-6)
    assert np.all(r.contact["F"][:, 1] <= 0.0)  # the wall only pushes


def test_static_push_on_the_realistic_plant_settles_at_the_same_equilibrium():
    # the one plant step carries contact on realistic plants too (0.2 refused them): the
    # Stribeck friction vanishes at rest, so the equilibrium is the rigid plant's closed form
    env = Environment(point=(0, 0.5, 0), normal=(0, -1, 0), ke=1e4, be=50.0)
    plant = PlantOptions(stribeck=((1.5, 1.5), 0.02))
    assert plant.realistic
    r = ab.simulate(_push(env, plant=plant))
    Kp, ke, yd = 1000.0, 1e4, 0.52
    f = Kp * ke / (Kp + ke) * (yd - 0.5)
    np.testing.assert_allclose(r.contact["F"][-1], [0.0, -f, 0.0], rtol=1e-6, atol=1e-9)


def test_environment_events_move_stiffen_and_make_the_surface_appear():
    env = Environment(point=(0, 0.5, 0), normal=(0, -1, 0), ke=1e4, be=50.0, present=False)
    evs = (
        EnvironmentChange(t=0.5, present=True),
        EnvironmentChange(t=1.5, ke=2e4),
        EnvironmentChange(t=2.5, point=(0.0, 0.49, 0.0)),
    )
    r = ab.simulate(_push(env, duration=3.5, events=evs))
    Kp, yd = 1000.0, 0.52
    k = np.searchsorted(r.t, 0.5 - 1e-9)
    assert np.all(r.contact["F"][:k] == 0.0)  # no surface yet: free motion to yd
    assert r.q[k - 1, 1] == pytest.approx(yd, abs=1e-3)

    def f(ke, ye):
        return Kp * ke / (Kp + ke) * (yd - ye)

    for t, ke, ye in ((1.49, 1e4, 0.5), (2.49, 2e4, 0.5), (3.5, 2e4, 0.49)):
        i = np.searchsorted(r.t, t - 1e-9)
        assert -r.contact["F"][i, 1] == pytest.approx(f(ke, ye), rel=2e-3), t


def test_too_stiff_contact_is_refused_with_the_stable_limit():
    arm = mass_spring_arm(1.0)
    stiff = Environment(point=(0.0, 0, 0), normal=(-1, 0, 0), ke=1e7)
    sc = ab.Scenario(
        robot=arm, controller=PD(Kp=10.0, Kd=1.0), reference=tr.Constant(np.array([0.0])),
        duration=0.1, q0=np.array([0.0]), sensors=ab.Sensors.ideal(), environment=stiff,
    )  # fmt: skip
    with pytest.raises(ValidationError) as e:
        ab.simulate(sc)
    msg = str(e.value)
    assert e.value.field == "environment.ke"
    # m_eff = 1 kg: h < 2.5 sqrt(1 / 1e7) = 7.9e-4 s; the largest stable ke at 1 ms is 6.25e6
    assert "0.000791 s" in msg and "6.25e+06 N/m" in msg
    assert effective_mass(arm, [0.0], (1, 0, 0)) == pytest.approx(1.0)
    # two substeps put h = 0.5 ms inside the limit: the run goes through
    ab.simulate(sc.replace(plant=PlantOptions(substeps=2)))
    # a stiffening event is checked the same way
    soft = Environment(point=(0.0, 0, 0), normal=(-1, 0, 0), ke=1e4)
    bad = sc.replace(environment=soft, events=(EnvironmentChange(t=0.05, ke=1e7),))
    with pytest.raises(ValidationError) as e:
        ab.simulate(bad)
    assert e.value.field == "events[0].ke"  # the event that made it so, by its index
    two = (EnvironmentChange(t=0.02, ke=2e4), EnvironmentChange(t=0.05, ke=1e7))
    with pytest.raises(ValidationError) as e:
        ab.simulate(sc.replace(environment=soft, events=two))
    assert e.value.field == "events[1].ke"


def test_force_sensor_filter_and_quantizer_closed_form():
    alpha, res, F0 = 0.2, 0.05, 3.333
    rows = np.zeros(30, CONTACT_LOG)
    rows["F"][5:, 0] = F0  # a step at sample 5
    yF = np.zeros(3)
    for k in range(30):
        sense_force(alpha, res, rows[k], rows[max(k - 1, 0)], k > 0, yF)
    s = np.where(np.arange(30) < 5, 0.0, F0 * (1 - (1 - alpha) ** (np.arange(30) - 4)))
    np.testing.assert_allclose(rows["filt"][:, 0], s, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(rows["F_meas"][:, 0], np.round(s / res) * res, atol=1e-12)
    assert yF[0] == rows["F_meas"][-1, 0]
    assert ForceSensor(tau=0.004).spec(1e-3)["fs_alpha"][0] == pytest.approx(0.2)
    with pytest.raises(ValidationError) as e:
        ForceSensor(noise=-1.0)
    assert e.value.field == "force_sensor.noise"


def test_force_sensor_noise_has_its_std_and_leaves_joint_noise_alone():
    env = Environment(point=(0, 0.5, 0), normal=(0, -1, 0), ke=1e4, be=50.0)
    arm = robots.load("cartesian-2")
    kw = dict(
        robot=arm, controller=PD(Kp=1000.0, Kd=100.0), reference=tr.Constant(np.array([0.3, 0.52])),
        duration=1.0, q0=np.array([0.3, 0.45]), environment=env, seed=4,
        sensors=ab.Sensors(quantize=False, noise_q=1e-6),
    )  # fmt: skip
    quiet = ab.simulate(ab.Scenario(**kw))
    noisy = ab.simulate(ab.Scenario(**kw, force_sensor=ForceSensor(noise=0.5)))
    np.testing.assert_array_equal(quiet.q_meas, noisy.q_meas)  # the same joint noise stream
    w = noisy.contact["F_meas"] - noisy.contact["F"]
    assert np.std(w) == pytest.approx(0.5, rel=0.05)
    assert np.all(quiet.contact["F_meas"] == quiet.contact["F"])


@dataclass(frozen=True, eq=False)
class _Spy(Controller):  # a Python-only controller that records what it sees
    def step(self, state, t, y: Measurement, r):
        state.append(np.array(y.F))
        return np.zeros(y.q.size)

    def init_state(self, ctx):
        return []


def test_measurement_carries_the_force_reading():
    env = Environment(point=(0, 0.5, 0), normal=(0, -1, 0), ke=1e4, be=0.0)
    arm = robots.load("cartesian-2")
    spy = _Spy()
    sc = ab.Scenario(
        robot=arm, controller=spy, reference=tr.Constant(np.array([0.3, 0.49])), duration=0.01,
        q0=np.array([0.3, 0.501]), sensors=ab.Sensors.ideal(), environment=env,
    )  # fmt: skip
    from armbench.sim import simulate as simulation

    model, data, state = simulation._start(sc)
    assert np.allclose(data.y.F, [0.0, -10.0, 0.0])  # 1 mm into a 1e4 N/m wall, at rest
    assert Measurement(q=np.zeros(2), qd=np.zeros(2), qdd=np.zeros(2)).F.tolist() == [0, 0, 0]


def test_no_environment_keeps_the_fast_path_off():
    arm = robots.load("cartesian-2")
    sc = ab.Scenario(
        robot=arm, controller=PD(Kp=100.0, Kd=10.0), reference=tr.Constant(np.array([0.3, 0.5])),
        duration=0.05, sensors=ab.Sensors.ideal(),
    )  # fmt: skip
    from armbench.sim import simulate as simulation

    model, data, _ = simulation._start(sc)
    assert not model.contact and not model.spec["contact"][0] and data.clog.size == 1
    assert ab.simulate(sc).contact == {}


@pytest.mark.parametrize("ctrl", ["pd", "pid-gravity"])
def test_compiled_and_python_paths_agree_under_contact(ctrl):
    env = Environment(point=(0, 0.5, 0), normal=(0, -1, 0), ke=2e4, be=30.0, mu=0.3)
    arm = robots.load("cartesian-2")
    c = (
        PD(Kp=800.0, Kd=60.0)
        if ctrl == "pd"
        else get("pid-gravity")(arm, Kp=800.0, Kd=60.0, Ki=50.0)
    )
    ref = tr.Quintic(np.array([0.2, 0.53]), np.array([0.5, 0.53]), 1.0)
    sc = ab.Scenario(
        robot=arm, controller=c, reference=ref, duration=1.2, q0=np.array([0.2, 0.45]),
        sensors=ab.Sensors(noise_q=1e-6, velocity="filter"), environment=env, seed=2,
        force_sensor=ForceSensor(noise=0.2, tau=0.003, resolution=0.01),
        events=(
            EnvironmentChange(t=0.6, ke=3e4), EnvironmentChange(t=0.9, point=(0, 0.51, 0)),
            TorqueStep(t=0.3, joint=0, torque=1.0),
        ),
    )  # fmt: skip
    a, b = ab.simulate(sc), ab.simulate(sc, compiled=False)
    for s in ("q", "qd", "tau", "command", "q_meas"):
        np.testing.assert_allclose(getattr(a, s), getattr(b, s), rtol=0, atol=1e-12)
    for s in ("F", "F_meas", "x", "depth"):
        np.testing.assert_allclose(a.contact[s], b.contact[s], rtol=0, atol=1e-12)
    # friction acts along the surface while the arm slides in x, against the motion
    sliding = (np.abs(a.qd[:, 0]) > 0.05) & (a.contact["depth"] > 0)
    assert sliding.sum() > 50
    assert np.all(np.sign(a.contact["F"][sliding, 0]) == -np.sign(a.qd[sliding, 0]))


def test_branches_share_the_contact_history():
    env = Environment(point=(0, 0.5, 0), normal=(0, -1, 0), ke=1e4, be=50.0)
    sc = _push(env, duration=1.0)
    moved = sc.replace(events=(EnvironmentChange(t=0.6, point=(0, 0.49, 0)),))
    base, out = simulate_branches(sc, {"moved": moved}, at=0.5)
    full = ab.simulate(moved)
    np.testing.assert_allclose(out["moved"].contact["F"], full.contact["F"], atol=1e-12)
    assert not np.allclose(base.contact["F"][-1], full.contact["F"][-1])


def test_scenario_file_environment_table_loads_and_round_trips(tmp_path):
    from pathlib import Path

    from armbench.io.scenarios import load_file, resolve, write_resolved

    src = Path(__file__).resolve().parents[1] / "examples" / "hybrid-force-cartesian.toml"
    ss = load_file(src)
    sc = ss.scenarios[0]
    assert sc.environment == Environment(point=(0, 0.5, 0), normal=(0, -1, 0), ke=1e4, be=20.0)
    assert sc.force_sensor == ForceSensor(noise=0.2, tau=0.002, resolution=0.01)
    assert isinstance(sc.events[0], EnvironmentChange) and sc.events[0].ke == 2e4
    again = load_file(write_resolved(tmp_path / "resolved.toml", resolve(src))).scenarios[0]
    assert again.environment == sc.environment and again.force_sensor == sc.force_sensor
    assert again.controller.f_d == sc.controller.f_d  # the set-point steps survive
    assert again.controller.f_d.at(3.0, 2).tolist() == [0.0, 20.0]
    bad = tmp_path / "bad.toml"
    bad.write_text(src.read_text().replace("ke = 1e4\nbe", "ke = -1.0\nbe"))
    with pytest.raises(ValidationError) as e:
        load_file(bad)
    assert e.value.field == "environment.ke"
