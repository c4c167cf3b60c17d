"""Tests of the scenario files (armbench.io.scenarios, .schema, .toml, .references): schema
validation with key paths, defaults, the resolve -> write -> load round trip, URDF robots,
perturbations, reference kinds derived from the trajectory classes, Cartesian references
through IK, the layering (the loader imports no study), and every example file."""

from __future__ import annotations

import inspect
import json
import math
import subprocess
import sys
import textwrap
import tomllib
from pathlib import Path

import numpy as np
import pytest

from armbench.control.pd import PD
from armbench.io import references
from armbench.io import scenarios as sf
from armbench.io import toml as io_toml
from armbench.model import robots
from armbench.motion import trajectory as tr
from armbench.sim.events import Payload, PowerFailure, TorquePulse, TorqueStep
from armbench.sim.plant import PlantOptions
from armbench.sim.result import scenario_summary
from armbench.sim.sensors import Sensors
from armbench.sim.simulate import simulate
from armbench.studies.planar2link_path import thesis_reference
from armbench.util import json as io_json
from armbench.util import schema
from armbench.util.errors import ValidationError

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"

BASE = """
name = "base"
duration = 0.2
[robot]
name = "one-link"
[reference]
kind = "quintic"
q0 = [0.0]
qf = [0.5]
T = 0.2
[[controllers]]
name = "pd"
[controllers.gains]
Kp = 100.0
Kd = 20.0
"""

RICH = """
name = "rich"
description = "every section"
duration = 0.1
Ts = 0.001
seed = 7

[robot]
name = "scorbot-er-v-plus"
perturbation = { mass = 1.1, friction = [1.0, 2.0, 1.0] }

[plant]
substeps = 2

[sensors]
velocity = "filter"
velocity_tau = 0.01
noise_q = 1e-5
delay = 1

[reference]
kind = "study:scorbot"

[[events]]
kind = "torque_step"
t = 0.05
joint = 2
torque = 2.0

[[events]]
kind = "torque_pulse"
t = 0.02
joint = 1
torque = -1.0
width = 0.01

[[events]]
kind = "payload"
t = 0.06
mass = 0.3
com = [0.0, 0.0, 0.02]

[[events]]
kind = "power_failure"
t = 0.08
samples = 3

[[controllers]]
name = "pid-gravity"
label = "PID+G"
model_perturbation = { inertia = 1.1 }
Kp = [300.0, 300.0, 200.0]
Kd = 8.0

[[controllers]]
name = "voltage-drive"
label = "CT through the drives"
[controllers.inner]
name = "computed-torque"
gains = { Kp = 400.0, Kd = 40.0 }

[[controllers]]
name = "pid"
label = "PID velocity form"
model = false
[controllers.gains]
Kp = [140.0, 110.0, 80.0]
Ki = [823.5, 550.0, 400.0]
Kd = [30.8, 20.02, 16.0]
form = "velocity"
output_kind = "voltage"
u_min = -19.1
u_max = 19.1
KT = [2.018, 1.401, 2.062]
"""


def write(tmp_path: Path, text: str, name: str = "s.toml") -> Path:
    p = tmp_path / name
    p.write_text(textwrap.dedent(text))
    return p


def load_text(tmp_path: Path, text: str):
    return sf.load_file(write(tmp_path, text))


def error_of(tmp_path: Path, text: str) -> str:
    with pytest.raises(ValidationError) as e:
        load_text(tmp_path, text)
    return str(e.value)


# ------------------------------------------------------------------ building


def test_base_builds_the_scenario_it_describes(tmp_path):
    s = load_text(tmp_path, BASE)
    assert s.labels == ("pd",) and len(s) == 1
    sc = s.scenarios[0]
    assert isinstance(sc.controller, PD)
    np.testing.assert_array_equal(sc.controller.Kp, [100.0])
    np.testing.assert_array_equal(sc.controller.Kd, [20.0])
    assert sc.robot.name == "one-link" and sc.duration == 0.2 and sc.name == "base"
    # the quintic reference, checked against Craig Eq. 7.19 at mid-time: s(1/2) = 1/2
    q, qd, _ = sc.reference.evaluate(0.1)
    assert q[0] == pytest.approx(0.25, abs=1e-15)
    assert qd[0] == pytest.approx(0.5 * 15 / 8 / 0.2, rel=1e-12)  # 30 s^2 (1-s)^2 h / T


def test_rich_document_builds_every_section(tmp_path):
    s = load_text(tmp_path, RICH)
    assert s.labels == ("PID+G", "CT through the drives", "PID velocity form")
    nominal = robots.load("scorbot-er-v-plus")
    sc = s.scenarios[0]
    # [robot.perturbation] scales the plant, the controllers keep the nominal description
    for lk, nom in zip(sc.robot.links, nominal.links, strict=True):
        assert lk.mass == pytest.approx(1.1 * nom.mass, rel=1e-12)
    assert sc.robot.links[1].Fv == pytest.approx(2.0 * nominal.links[1].Fv, rel=1e-12)
    model = sc.controller.model
    for lk, nom in zip(model.links, nominal.links, strict=True):
        assert lk.mass == pytest.approx(nom.mass, rel=1e-12)
        np.testing.assert_allclose(lk.inertia, 1.1 * nom.inertia, rtol=1e-12)
    assert sc.sensors == Sensors(velocity="filter", velocity_tau=0.01, noise_q=1e-5, delay=1)
    assert sc.plant.substeps == 2 and sc.seed == 7 and sc.Ts == 0.001
    kinds = [type(e) for e in sc.events]
    assert kinds == [TorqueStep, TorquePulse, Payload, PowerFailure]
    assert sc.events[1] == TorquePulse(t=0.02, joint=1, torque=-1.0, width=0.01)
    assert sc.events[2].com == (0.0, 0.0, 0.02)
    vd = s.scenarios[1].controller
    assert vd.name == "voltage-drive" and vd.inner.name == "computed-torque"
    np.testing.assert_array_equal(vd.inner.Kp, [400.0] * 3)
    pid = s.scenarios[2].controller
    assert pid.model is None and pid.form == "velocity"
    np.testing.assert_array_equal(pid.u_max, [19.1])


def test_resolved_document_fills_every_default(tmp_path):
    doc = load_text(tmp_path, BASE).doc
    assert doc["Ts"] == 1e-3 and doc["seed"] == 0 and doc["description"] == ""
    import dataclasses

    assert doc["sensors"] == {
        f.name: f.default for f in dataclasses.fields(Sensors) if f.init
    }  # every option of Sensors, at its default
    assert doc["sensors"]["velocity"] == "true" and doc["sensors"]["quantize"] is True
    assert doc["plant"] == {f.name: f.default for f in dataclasses.fields(PlantOptions) if f.init}
    assert doc["plant"]["substeps"] == 1 and doc["plant"]["preset"] is None
    assert doc["reference"] == {
        "kind": "quintic",
        "q0": [0.0],
        "qf": [0.5],
        "T": 0.2,
        "qd0": 0.0,
        "qdf": 0.0,
        "qdd0": 0.0,
        "qddf": 0.0,
    }
    (c,) = doc["controllers"]
    assert c == {
        "name": "pd",
        "label": "pd",
        "gains": {"Kp": 100.0, "Kd": 20.0, "Ts": 0.001, "output_kind": "torque"},
    }
    assert doc["robot"]["perturbation"] == {
        "mass": 1.0,
        "inertia": 1.0,
        "com": 1.0,
        "friction": 1.0,
    }


def test_top_level_Ts_is_the_default_controller_period(tmp_path):
    s = load_text(tmp_path, BASE.replace('name = "base"', 'name = "base"\nTs = 0.002'))
    assert s.scenarios[0].controller.Ts == 0.002 and s.scenarios[0].Ts == 0.002
    # a slower controller runs every 5 loop samples of the 1 ms loop
    text = BASE.replace("Kd = 20.0", "Kd = 20.0\nTs = 0.005").replace(
        'name = "base"', 'name = "base"\nTs = 0.001'
    )
    sc = load_text(tmp_path, text).scenarios[0]
    assert sc.controller.Ts == 0.005 and sc.Ts == 0.001


def test_duration_defaults_to_a_finite_reference(tmp_path):
    s = load_text(tmp_path, BASE.replace("duration = 0.2\n", ""))
    assert s.scenarios[0].duration == 0.2
    sinus = """
    [robot]
    name = "one-link"
    [reference]
    kind = "sinusoid"
    amplitude = 0.1
    omega = 1.0
    [[controllers]]
    name = "pd"
    gains = { Kp = 1.0, Kd = 1.0 }
    """
    assert "duration: required" in error_of(tmp_path, sinus)


# ------------------------------------------------------------------ round trip


@pytest.mark.parametrize("suffix", [".toml", ".json"])
def test_round_trip_resolve_write_load_gives_the_same_scenarios(tmp_path, suffix):
    first = load_text(tmp_path, RICH)
    out = sf.write_resolved(tmp_path / f"resolved{suffix}", first.doc)
    again = sf.load_file(out)
    assert again.doc == first.doc
    assert again.labels == first.labels
    t = np.linspace(0.0, 0.1, 101)
    for a, b in zip(first.scenarios, again.scenarios, strict=True):
        assert json.dumps(scenario_summary(a), default=str) == json.dumps(
            scenario_summary(b), default=str
        )
        for x, y in zip(a.reference.evaluate(t), b.reference.evaluate(t), strict=True):
            np.testing.assert_array_equal(x, y)
        assert a.events[:2] == b.events[:2]
    # the strongest check: the same closed loop, sample for sample
    ra = simulate(first.scenarios[0])
    rb = simulate(again.scenarios[0])
    np.testing.assert_array_equal(ra.q, rb.q)
    np.testing.assert_array_equal(ra.voltage, rb.voltage)


def test_dumps_toml_is_valid_toml_for_awkward_values():
    doc = {
        "name": 'quote " and \\ and \n newline',
        "x": math.inf,
        "y": -math.inf,
        "n": None,
        "weird key": [1, 2.5, True],
        "tbl": {"a": [[1.0, 2.0], [3.0, 4.0]], "inner": {"b": "c"}},
        "arr": [{"k": 1, "sub": {"z": 0.5}}, {"k": 2}],
        "empty": [],
    }
    back = tomllib.loads(io_toml.dumps(doc))
    expected = {k: v for k, v in doc.items() if v is not None}
    assert back == expected


# ------------------------------------------------------------------ errors


@pytest.mark.parametrize(
    ("change", "expected"),
    [
        (('name = "one-link"', 'name = "no-such-arm"'), "robot.name: unknown robot 'no-such-arm'"),
        (('name = "pd"', 'name = "nope"'), "controllers[0].name: unknown controller 'nope'"),
        (("Kp = 100.0", "Kp = -3"), "controllers[0].gains.Kp: must be positive, got -3"),
        (("Kp = 100.0", "Kp = 'a'"), "controllers[0].gains"),
        (("Kp = 100.0", "Kq = 100.0"), "controllers[0].gains.Kq: unknown key"),
        (("Kp = 100.0\n", ""), "controllers[0].gains.Kp: required by pd"),
        (("duration = 0.2", 'duration = "long"'), "duration: must be a positive time"),
        (("duration = 0.2", "duration = -1.0"), "duration: must be a positive time"),
        (("T = 0.2", "T = 0.2\nspeed = 1"), "reference.speed: unknown key; allowed here: kind, q0"),
        (('kind = "quintic"', 'kind = "spiral"'), "reference.kind: must be one of 'cubic'"),
        (("qf = [0.5]", "qf = [0.5, 0.1]"), "reference.qf"),
        (("q0 = [0.0]", "q0 = [0.0, 0.0]\nqd0 = 0"), "reference"),
        (('name = "base"', 'name = "base"\nspeed = 3'), "speed: unknown key; allowed here: name"),
        (("[robot]", "[robot]\ncolour = 'red'"), "robot.colour: unknown key"),
        (("Kd = 20.0", "Kd = 20.0\n[controllers.model]"), "controllers[0].model: unknown key"),
    ],
)
def test_errors_name_the_key_path(tmp_path, change, expected):
    old, new = change
    assert old in BASE
    msg = error_of(tmp_path, BASE.replace(old, new, 1))
    assert expected in msg, msg


def test_unknown_keys_list_the_allowed_ones(tmp_path):
    msg = error_of(tmp_path, BASE.replace("Kd = 20.0", "Kd = 20.0\nKv = 1.0"))
    assert msg.startswith("controllers[0].gains.Kv: unknown key; allowed here: ")
    assert "Ts, output_kind, Kp, Kd" in msg
    msg = error_of(tmp_path, BASE + '[sensors]\nvelocity = "true"\nbandwidth = 3\n')
    assert msg.startswith("sensors.bandwidth: unknown key; allowed here: quantize, velocity")


def test_sensor_plant_and_event_types_are_checked(tmp_path):
    assert "sensors.delay: must be an integer, got 1.5" in error_of(
        tmp_path, BASE + "[sensors]\ndelay = 1.5\n"
    )
    assert "sensors.velocity: must be one of 'true', 'difference', 'filter'" in error_of(
        tmp_path, BASE + '[sensors]\nvelocity = "psychic"\n'
    )
    assert "plant.substeps: must be an integer >= 1, got 0" in error_of(
        tmp_path, BASE + "[plant]\nsubsteps = 0\n"
    )
    ev = BASE + "[[events]]\nkind = 'torque_step'\nt = 0.1\njoint = 3\ntorque = 1.0\n"
    assert "events[0].joint: unknown joint index 3; allowed 0..0" in error_of(tmp_path, ev)
    ev = BASE + "[[events]]\nkind = 'torque_step'\nt = 0.1\njoint = 'elbow'\n"
    assert "events[0].joint: must be an integer, got 'elbow'" in error_of(tmp_path, ev)
    ev = BASE + "[[events]]\nkind = 'earthquake'\nt = 0.1\n"
    msg = error_of(tmp_path, ev)
    assert msg.startswith("events[0].kind: must be one of ")  # the kinds of events.py
    assert "'torque_step'" in msg and "'encoder_fault'" in msg


def test_event_after_the_end_is_an_error_unless_the_duration_is_overridden(tmp_path):
    text = BASE + "[[events]]\nkind = 'torque_step'\nt = 0.5\ntorque = 1.0\n"
    msg = error_of(tmp_path, text)
    assert "events[0].t: event at t = 0.5 s is after the end of the run (0.2 s)" in msg
    text = text.replace("duration = 0.2", "duration = 1.0")
    s = sf.load_file(write(tmp_path, text), duration=0.3)
    assert s.scenarios[0].events == () and s.scenarios[0].duration == 0.3
    assert len(s.warnings) == 1 and "dropped" in s.warnings[0]


def test_constructor_errors_get_the_key_path(tmp_path):
    # PID's own check (anti-windup needs limits) comes back with the key path
    text = BASE.replace('name = "pd"', 'name = "pid"').replace("Kd = 20.0", "KT = 1.0")
    text = text.replace('name = "pid"', 'name = "pid"\nmodel = false')
    msg = error_of(tmp_path, text)
    assert msg.startswith("controllers[0].gains.KT: back-calculation anti-windup needs")


def test_plain_keys_and_gains_table_are_equivalent_but_not_both(tmp_path):
    plain = BASE.replace("[controllers.gains]\n", "")
    a = load_text(tmp_path, plain)
    b = load_text(tmp_path, BASE)
    assert a.doc == b.doc
    both = BASE.replace('name = "pd"', 'name = "pd"\nKp = 5.0')
    assert "controllers[0].Kp: given twice: also as controllers[0].gains.Kp" in error_of(
        tmp_path, both
    )
    msg = error_of(tmp_path, plain.replace("Kp = 100.0", "Kp = -3"))
    assert msg.startswith("controllers[0].Kp: must be positive, got -3")


def test_labels_must_be_distinct(tmp_path):
    text = BASE + "[[controllers]]\nname = 'pd'\ngains = { Kp = 1.0, Kd = 1.0 }\n"
    assert "controllers[1].label: duplicate label 'pd'" in error_of(tmp_path, text)
    ok = load_text(tmp_path, text.replace("name = 'pd'\n", "name = 'pd'\nlabel = 'pd 2'\n"))
    assert ok.labels == ("pd", "pd 2")


def test_model_keys_only_for_controllers_with_a_model(tmp_path):
    msg = error_of(tmp_path, BASE.replace('name = "pd"', 'name = "pd"\nmodel = true'))
    assert "controllers[0].model: unknown key" in msg
    text = """
    duration = 0.1
    [robot]
    name = "planar-2link"
    [reference]
    kind = "study:planar-2link"
    [[controllers]]
    name = "computed-torque"
    model = false
    gains = { Kp = 100.0, Kd = 20.0 }
    """
    assert "controllers[0].model: computed-torque needs a model" in error_of(tmp_path, text)
    bad = text.replace("model = false", "model_perturbation = { inertia = -1.0 }")
    assert "controllers[0].model_perturbation.inertia: scale factors must be positive" in (
        error_of(tmp_path, bad)
    )


def test_missing_file_malformed_toml_and_code_are_clear_errors(tmp_path):
    with pytest.raises(ValidationError, match="scenario: no such file: .*nothere.toml"):
        sf.load_file(tmp_path / "nothere.toml")
    p = write(tmp_path, 'name = "x"\nduration = = 1\n')
    with pytest.raises(ValidationError, match=r"not valid TOML: .*line 2"):
        sf.load_file(p)
    # a string is data: nothing is evaluated
    flag = tmp_path / "pwned"
    code = f"__import__('os').system('touch {flag}')"
    p = write(tmp_path, BASE.replace("Kp = 100.0", f'Kp = "{code}"'))
    with pytest.raises(ValidationError, match=r"controllers\[0\]\.gains"):
        sf.load_file(p)
    assert not flag.exists()


# ------------------------------------------------------------------ robots and references


def test_urdf_robot_with_actuators_relative_path(tmp_path):
    arm = robots.load("planar-2link")
    robots.to_urdf(arm, tmp_path / "arm.urdf")
    motor = (
        "{ Kt = 0.05, Ke = 0.05, R = 2.0, L = 0.001, Jm = 1e-5, Bm = 0.0, V_max = 24.0, "
        "I_max = 5.0 }"
    )
    text = f"""
    duration = 0.05
    [robot]
    urdf = "arm.urdf"
    [[robot.actuators]]
    motor = {motor}
    gear_ratio = 50.0
    encoder_counts = 500
    [[robot.actuators]]
    motor = {motor}
    gear_ratio = 30.0
    [reference]
    kind = "constant"
    q = [0.3, 0.4]
    [[controllers]]
    name = "pd"
    gains = {{ Kp = 50.0, Kd = 2.0, output_kind = "voltage" }}
    """
    s = load_text(tmp_path, text)
    rb = s.scenarios[0].robot
    assert rb.n == 2 and rb.has_motors
    assert rb.actuators[0].gear_ratio == 50.0 and rb.actuators[1].encoder_counts == 0
    assert rb.actuators[0].motor.Kt == 0.05
    for a, b in zip(rb.links, arm.links, strict=True):
        assert a.mass == pytest.approx(b.mass, rel=1e-12)
    assert Path(s.doc["robot"]["urdf"]).is_absolute()
    assert s.doc["robot"]["actuators"][1]["belt_ratio"] == 1.0
    # the resolved document loads from anywhere (absolute path)
    other = tmp_path / "elsewhere"
    other.mkdir()
    again = sf.load_file(sf.write_resolved(other / "r.toml", s.doc))
    assert again.doc == s.doc
    bad = text.replace("gear_ratio = 30.0", "gear_ratio = -30.0")
    assert "robot.actuators[1].gear_ratio: must be > 0" in error_of(tmp_path, bad)
    bad = text.replace("R = 2.0", "R = 0.0", 1)
    assert "robot.actuators[0].motor.R: must be > 0" in error_of(tmp_path, bad)
    missing = text.replace('urdf = "arm.urdf"', 'urdf = "gone.urdf"')
    assert "robot.urdf: no such file" in error_of(tmp_path, missing)


def test_cartesian_line_through_ik_follows_the_line(tmp_path):
    text = """
    duration = 1.0
    [robot]
    name = "planar-2link"
    [reference]
    kind = "cartesian_line"
    p0 = [1.2, 0.5, 0.0]
    p1 = [0.8, 1.1, 0.0]
    T = 1.0
    ik_dt = 0.005
    [[controllers]]
    name = "pd"
    gains = { Kp = 100.0, Kd = 20.0 }
    """
    sc = load_text(tmp_path, text).scenarios[0]
    arm = robots.load("planar-2link")
    p0, p1 = np.array([1.2, 0.5, 0.0]), np.array([0.8, 1.1, 0.0])
    for t in (0.0, 0.3, 0.5, 1.0):
        q, _, _ = sc.reference.evaluate(t)
        s = 10 * t**3 - 15 * t**4 + 6 * t**5  # quintic time law, T = 1
        np.testing.assert_allclose(arm.fk(q)[:3, 3], p0 + s * (p1 - p0), atol=2e-6)


def test_unreachable_cartesian_path(tmp_path):
    text = """
    duration = 1.0
    [robot]
    name = "planar-2link"
    [reference]
    kind = "cartesian_circle"
    center = [1.5, 0.0, 0.0]
    radius = 0.8
    T = 1.0
    [[controllers]]
    name = "pd"
    gains = { Kp = 100.0, Kd = 20.0 }
    """
    msg = error_of(tmp_path, text)
    assert msg.startswith("reference: unreachable Cartesian path: ")
    assert "leaves the workspace at t = " in msg


def test_reference_joint_count_must_match(tmp_path):
    msg = error_of(tmp_path, BASE.replace("[0.0]", "[0.0, 0.1]").replace("[0.5]", "[0.5, 0.2]"))
    assert "reference: has 2 joints, the robot one-link has 1" in msg


# ------------------------------------------------------------------ the examples


def example_files() -> list[Path]:
    return sorted(EXAMPLES.glob("*.toml"))


def test_there_are_examples_for_both_studies():
    names = {p.stem for p in example_files()}
    assert {"scorbot-study", "planar-2link-study", "pd-one-link"} <= names
    assert len(names) >= 5


@pytest.mark.parametrize("path", example_files(), ids=lambda p: p.stem)
def test_every_example_loads_and_runs_briefly(path):
    full = sf.load_file(path)
    assert len(full) >= 1 and full.name == path.stem and full.description
    # run a short piece: 50 ms; the fuzzy surfaces on a coarse grid to stay fast
    doc = sf.read_document(path)
    for c in doc["controllers"]:
        if c["name"] == "fuzzy":
            c.setdefault("gains", {})["grid"] = 7
    short = sf.load_document(doc, base_dir=path.parent, duration=0.05)
    results = sf.simulate_all(short)
    assert list(results) == list(full.labels)
    for label, res in results.items():
        assert res.t[-1] == pytest.approx(0.05)
        assert np.all(np.isfinite(res.q)), label
        # every controller starts on its reference and stays near it over 50 ms
        assert np.max(np.abs(res.e)) < 0.05, label


# ------------------------------------------------------------------ reference kinds

# one value for every parameter of every kind, optional ones away from their defaults, so a
# key that did not reach its argument changes the trajectory (planar-2link: n = 2, and
# reachable tool points in its xy plane for the Cartesian kinds)
KIND_VALUES: dict[str, dict] = {
    "cubic": {"q0": [0.0, 0.1], "qf": [0.5, -0.2], "T": 0.4, "qd0": [0.1, 0.0], "qdf": 0.2},
    "quintic": {
        "q0": [0.0, 0.1],
        "qf": [0.5, -0.2],
        "T": 0.4,
        "qd0": [0.1, 0.0],
        "qdf": 0.2,
        "qdd0": [0.5, 0.0],
        "qddf": -0.5,
    },
    "lspb": {"q0": [0.0, 0.1], "qf": [0.5, -0.2], "qd_max": 2.0, "qdd_max": [10.0, 8.0], "T": 0.6},
    "via_points": {
        "points": [[0.0, 0.0], [0.3, 0.1], [0.2, 0.4]],
        "times": [0.0, 0.3, 0.7],
        "interpolation": "quintic",
    },
    "sinusoid": {"amplitude": [0.1, 0.2], "omega": [1.0, 2.0], "phase": [0.1, 0.0], "offset": 0.3},
    "step": {"q0": [0.0, 0.0], "qf": [0.1, 0.2], "t_step": 0.1},
    "constant": {"q": [0.3, 0.4]},
    "cartesian_line": {"p0": [1.2, 0.5, 0.0], "p1": [0.8, 1.1, 0.0], "T": 1.0, "profile": "cubic"},
    "cartesian_circle": {
        "center": [1.2, 0.5, 0.0],
        "radius": 0.2,
        "normal": [0.0, 0.0, -1.0],
        "T": 1.0,
        "start_angle": 0.3,
        "turns": 0.5,
        "profile": "lspb",
    },
    "cartesian_via_points": {
        "points": [[1.2, 0.5, 0.0], [1.0, 0.8, 0.0], [0.9, 1.0, 0.0]],
        "times": [0.0, 0.5, 1.0],
        "interpolation": "quintic",
    },
}


def kind_doc(kind: str, values: dict) -> dict:
    return {
        "duration": 1.0,
        "robot": {"name": "planar-2link"},
        "reference": {"kind": kind, **values},
        "controllers": [{"name": "pd", "gains": {"Kp": 100.0, "Kd": 20.0}}],
    }


def file_keys(cls: type) -> list[str]:
    """The constructor's parameters as a file spells them (read here with inspect)."""
    names = list(inspect.signature(cls).parameters)
    return [cls.file_keys.get(k, k) for k in names]


def test_every_trajectory_class_with_a_kind_has_values_here():
    # a new class with a kind is a new kind: give it values above
    assert set(KIND_VALUES) == set(tr.kinds())
    assert tr.Sampled.reference_kind is None and tr.Analytic.reference_kind is None


@pytest.mark.parametrize("kind", list(tr.kinds()))
def test_reference_kind_takes_exactly_its_constructors_parameters(kind, tmp_path):
    cls = tr.kinds()[kind]
    keys = file_keys(cls) + (list(sf.IK_PARAMS) if cls.cartesian else [])
    # the allowed keys the loader lists are the signature's, in its order
    doc = kind_doc(kind, {**KIND_VALUES[kind], "zzz": 1})
    with pytest.raises(ValidationError) as e:
        sf.load_document(doc)
    assert str(e.value) == f"reference.zzz: unknown key; allowed here: {', '.join(['kind', *keys])}"
    # every parameter given: the resolved table holds them all as given, and the IK
    # defaults (ik_guess: none, absent) for a Cartesian kind
    s = sf.load_document(kind_doc(kind, KIND_VALUES[kind]))
    res = s.doc["reference"]
    assert list(res) == ["kind", *(k for k in keys if k != "ik_guess")]
    assert {k: res[k] for k in KIND_VALUES[kind]} == KIND_VALUES[kind]
    t = np.linspace(0.0, 1.0, 101)
    ref = s.scenarios[0].reference
    if not cls.cartesian:
        direct = cls(**_arguments(cls, KIND_VALUES[kind]))
        for a, b in zip(ref.evaluate(t), direct.evaluate(t), strict=True):
            np.testing.assert_array_equal(a, b)
    else:
        # through the IK: the tool follows the path (planar-2link's analytic IK; at the IK
        # samples, every 0.01 s, the joint spline passes through the IK solutions)
        arm = robots.load("planar-2link")
        path = cls(**_arguments(cls, KIND_VALUES[kind]))
        tk = np.arange(0.0, 1.0 + 1e-9, 0.05)
        p_ref, _, _ = path.evaluate(tk)
        q, _, _ = ref.evaluate(tk)
        tool = np.array([arm.fk(qi)[:3, 3] for qi in q])
        np.testing.assert_allclose(tool, p_ref, atol=1e-9)
    # and a TOML file written from the resolved document loads to the same trajectory
    again = sf.load_file(sf.write_resolved(tmp_path / f"{kind}.toml", s.doc))
    assert again.doc == s.doc
    for a, b in zip(ref.evaluate(t), again.scenarios[0].reference.evaluate(t), strict=True):
        np.testing.assert_array_equal(a, b)


def _arguments(cls: type, values: dict) -> dict:
    back = {v: k for k, v in cls.file_keys.items()}
    return {back.get(k, k): v for k, v in values.items()}


def test_reference_parameter_types_come_from_the_annotations(tmp_path):
    doc = kind_doc("cartesian_line", {**KIND_VALUES["cartesian_line"], "T": "long"})
    with pytest.raises(ValidationError, match=r"^reference\.T: must be a number, got 'long'"):
        sf.load_document(doc)
    doc = kind_doc("cartesian_line", {**KIND_VALUES["cartesian_line"], "profile": 3})
    with pytest.raises(ValidationError, match=r"^reference\.profile: must be a string, got 3"):
        sf.load_document(doc)
    doc = kind_doc("constant", {"q": ["a", 1.0]})
    with pytest.raises(ValidationError, match=r"^reference\.q: must be a number or an array"):
        sf.load_document(doc)
    # a constructor's own check comes back under the file's key (kind -> interpolation)
    doc = kind_doc("via_points", {**KIND_VALUES["via_points"], "interpolation": "linear"})
    with pytest.raises(ValidationError, match=r"^reference\.interpolation: must be one of"):
        sf.load_document(doc)
    doc = kind_doc("quintic", {"q0": [0.0, 0.0], "qf": [1.0, 1.0]})
    with pytest.raises(ValidationError, match=r"^reference\.T: required for kind = 'quintic'"):
        sf.load_document(doc)


NEW_CLASS = """
import numpy as np
from armbench import trajectory as tr
from armbench.io import scenarios

class Ramp(tr.Trajectory, kind="ramp"):
    '''q = q0 + rate t until T.'''

    def __init__(self, q0, rate: float, T: float = 1.0):
        self._set(n=np.size(q0), duration=T, q0=np.atleast_1d(np.asarray(q0, float)), rate=rate)

    def _evaluate(self, t):
        q = self.q0 + self.rate * t[:, None]
        return q, np.full_like(q, self.rate), np.zeros_like(q)

doc = {
    "robot": {"name": "one-link"},
    "reference": {"kind": "ramp", "q0": [0.1], "rate": 0.5, "T": 0.4},
    "controllers": [{"name": "pd", "gains": {"Kp": 1.0, "Kd": 1.0}}],
}
s = scenarios.load_document(doc)
q, qd, _ = s.scenarios[0].reference.evaluate(0.2)
assert s.scenarios[0].duration == 0.4 and abs(q[0] - 0.2) < 1e-15 and qd[0] == 0.5, (q, qd)
assert s.doc["reference"] == {"kind": "ramp", "q0": [0.1], "rate": 0.5, "T": 0.4}
doc["reference"]["slope"] = 1.0
try:
    scenarios.load_document(doc)
except Exception as e:
    assert str(e) == "reference.slope: unknown key; allowed here: kind, q0, rate, T", e
else:
    raise AssertionError("no error")
print("ok")
"""


def run_python(code: str) -> str:
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=600, check=False
    )
    assert out.returncode == 0, out.stderr
    return out.stdout


def test_a_new_trajectory_class_is_a_new_kind_with_nothing_else_to_edit():
    assert run_python(NEW_CLASS).strip() == "ok"


LAYERS = """
import sys
import armbench.io.scenarios, armbench.io.references, armbench.util.schema, armbench.io.toml
from armbench.io import scenarios

def studies():
    return sorted(m for m in sys.modules if m.startswith("armbench.studies"))

assert studies() == [], studies()
doc = {
    "robot": {"name": "one-link"},
    "reference": {"kind": "quintic", "q0": [0.0], "qf": [0.5], "T": 0.2},
    "controllers": [{"name": "pd", "gains": {"Kp": 1.0, "Kd": 1.0}}],
}
scenarios.load_document(doc)
assert studies() == [], studies()  # a built-in kind needs no plugin
doc = {
    "robot": {"name": "scorbot-er-v-plus"},
    "duration": 1.0,
    "reference": {"kind": "study:scorbot"},
    "controllers": [{"name": "pd", "gains": {"Kp": 1.0, "Kd": 1.0}}],
}
scenarios.load_document(doc)
assert "armbench.studies.scorbot_path" in studies(), studies()
print("ok")
"""


def test_the_loader_imports_no_study_until_a_file_names_a_study_kind():
    assert run_python(LAYERS).strip() == "ok"


def test_the_parser_modules_name_no_study():
    import ast

    src = Path(sf.__file__).parent
    for p in [
        *src.glob("*.py"),
        src.parent / "motion" / "trajectory.py",
        src.parent / "util" / "plugins.py",
    ]:
        for node in ast.walk(ast.parse(p.read_text())):
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                names = [node.module or "", *(a.name for a in node.names)]
            else:
                continue
            assert not any("studies" in n for n in names), (p.name, node.lineno)
    # the composition root names the studies, as a plugin module imported on demand
    assert '_plugins.add("armbench.studies")' in (src.parent / "__init__.py").read_text()


def test_study_reference_kind_loads_the_studys_path(tmp_path):
    from armbench.studies import scorbot_path

    text = RICH.replace('kind = "study:scorbot"', 'kind = "study:scorbot"\ndt = 0.05')
    s = load_text(tmp_path, text)
    assert s.doc["reference"] == {"kind": "study:scorbot", "dt": 0.05}
    ref = s.scenarios[0].reference
    direct = scorbot_path.joint_reference(0.05)
    t = np.linspace(0.0, 24.0, 241)
    for a, b in zip(ref.evaluate(t), direct.evaluate(t), strict=True):
        np.testing.assert_array_equal(a, b)
    # independent of the loader: at the via times the path is at the postures whose
    # forward kinematics, Eq. (1), gave the via points (the elbow-up IK inverts it; the via
    # times lie on the 0.05 s sampling grid)
    q, _, _ = ref.evaluate(scorbot_path.TIMES)
    np.testing.assert_allclose(q, scorbot_path.POSTURES, atol=1e-9)
    assert "dt" in error_of(tmp_path, text.replace("dt = 0.05", "dt = 'fine'"))


def test_registering_a_taken_kind_or_an_unfileable_factory_is_an_error():
    with pytest.raises(TypeError, match="already registered"):
        references.register_reference("quintic", thesis_reference)

    def anything(**kw):
        return tr.Constant([0.0])

    with pytest.raises(TypeError, match="cannot be given by a file key"):
        references.register_reference("test:anything", anything)
    assert "test:anything" not in references.kinds()


# ------------------------------------------------------------------ TOML and JSON


@pytest.mark.parametrize("path", example_files(), ids=lambda p: p.stem)
def test_toml_writer_round_trips_every_resolved_example(path):
    doc = sf.resolve(path)
    text = io_toml.dumps(doc)
    assert tomllib.loads(text) == schema.drop_none(doc)  # absent means none


def test_json_sanitiser_makes_strict_json():
    x = {
        "a": np.array([[1.0, np.nan], [np.inf, -2.5]]),
        "b": (np.int64(3), np.float32(0.5), np.bool_(True)),
        1: [math.inf, -math.inf, None, "s", Path("/tmp/x")],
    }
    expected = {
        "a": [[1.0, None], [None, -2.5]],
        "b": [3, 0.5, True],
        "1": [None, None, None, "s", "/tmp/x"],
    }
    assert io_json.plain(x) == expected
    assert json.loads(io_json.dumps(x)) == expected
    out = io_json.plain(x, keep_nonfinite=True)
    assert out["a"][1][0] == math.inf and math.isnan(out["a"][0][1])
    assert type(out["b"][0]) is int and type(out["b"][2]) is bool
    with pytest.raises(TypeError, match="cannot write object as TOML"):
        io_toml.dumps({"x": object()})


def test_an_event_type_is_loaded_from_its_class_alone(tmp_path):
    # EncoderFault came with no change to the loader: its kind and fields are its class's
    from armbench.sim.events import EVENT_KINDS, EncoderFault

    assert sf.event_kinds() == EVENT_KINDS
    ev = "[[events]]\nkind = 'encoder_fault'\nt = 0.05\nduration = 0.02\nmode = 'dropped'\n"
    s = load_text(tmp_path, BASE + ev)
    assert s.scenarios[0].events == (EncoderFault(t=0.05, joint=0, duration=0.02, mode="dropped"),)
    assert s.doc["events"] == [
        {"kind": "encoder_fault", "t": 0.05, "joint": 0, "duration": 0.02, "mode": "dropped"}
    ]
    assert "events[0].mode: must be 'stuck' or 'dropped', got 'lost'" in error_of(
        tmp_path, BASE + ev.replace("'dropped'", "'lost'")
    )
    assert "events[0].duration: must be a number, got 'long'" in error_of(
        tmp_path, BASE + ev.replace("0.02", "'long'")
    )
