"""URDF round trip (issue "One home for each piece of physics"): ``robots.to_urdf`` and
``robots.from_urdf`` are one writer and one reader of the ``armbench:`` elements
(``armbench.model.urdf.ELEMENTS``), so every built-in arm read back from its own URDF is
the same arm: actuators (every motor and rotor constant, the encoder counts), friction,
gravity (the one-link and planar arms' is along -y), masses, inertias, limits, and the
same closed-loop trajectory to round-off. A damaged ``armbench:`` element is a
ValidationError that names the element, the attribute and what is allowed."""

from __future__ import annotations

import ast
import dataclasses
import re
import textwrap
from pathlib import Path

import numpy as np
import pytest

from armbench.control.pid import PID
from armbench.io import scenarios as sf
from armbench.model import robots
from armbench.model.actuators import Actuator, DCMotor
from armbench.model.robot import DH, Robot
from armbench.motion.trajectory import Quintic
from armbench.sim.plant import PlantOptions
from armbench.sim.sensors import SensorModel, Sensors
from armbench.sim.simulate import Scenario, simulate
from armbench.util.errors import ValidationError

NAMES = robots.names()


def round_trip(robot: Robot, tmp_path: Path) -> Robot:
    path = tmp_path / f"{robot.name}.urdf"
    text = robots.to_urdf(robot, path)
    assert path.read_text() == text
    return robots.from_urdf(path)


@pytest.fixture(scope="module", params=NAMES)
def pair(request, tmp_path_factory) -> tuple[Robot, Robot]:
    robot = robots.load(request.param)
    return robot, round_trip(robot, tmp_path_factory.mktemp("urdf"))


def test_every_built_in_arm_is_covered() -> None:
    assert {"one-link", "scorbot-er-v-plus", "stanford", "puma560"} <= set(NAMES)
    # the one-link arm's gravity is not -z: a reader that drops it gets another arm
    assert robots.load("one-link").gravity_acc.tolist() == [0.0, -9.8, 0.0]


def test_actuators_every_constant(pair) -> None:
    robot, back = pair
    assert back.has_motors == robot.has_motors
    for i, (a, b) in enumerate(zip(robot.actuators, back.actuators, strict=True)):
        assert (a is None) == (b is None), f"joint {i}: actuator {a} read back as {b}"
        if a is None:
            continue
        for f in dataclasses.fields(DCMotor):
            assert getattr(b.motor, f.name) == getattr(a.motor, f.name), f"joint {i} {f.name}"
        for f in dataclasses.fields(Actuator):
            if f.name != "motor":
                assert getattr(b, f.name) == getattr(a, f.name), f"joint {i} {f.name}"
        assert type(b.encoder_counts) is int
        assert b == a


def test_friction_gravity_and_coulomb_velocity(pair) -> None:
    robot, back = pair
    for f in ("Fv", "Fc_pos", "Fc_neg", "gravity_acc"):
        np.testing.assert_array_equal(getattr(back, f), getattr(robot, f), err_msg=f)
    assert back.coulomb_velocity == robot.coulomb_velocity
    assert back.name == robot.name


def test_inertial_data_limits_and_kinematics(pair) -> None:
    robot, back = pair
    assert back.n == robot.n and back.joint_types == robot.joint_types
    assert [lk.name for lk in back.links] == [lk.name for lk in robot.links]
    for a, b in zip(robot.links, back.links, strict=True):
        assert b.mass == a.mass
        np.testing.assert_allclose(b.com, a.com, rtol=0, atol=1e-15)
        np.testing.assert_allclose(b.inertia, a.inertia, rtol=0, atol=1e-15)
        np.testing.assert_allclose(b.axis, a.axis, rtol=0, atol=1e-15)
    for f in ("q_min", "q_max", "qd_max", "tau_max", "reflected_inertia"):
        np.testing.assert_array_equal(getattr(back, f), getattr(robot, f), err_msg=f)
    q = 0.5 * (robot.q_min + robot.q_max) + 0.1
    np.testing.assert_allclose(back.fk(q), robot.fk(q), rtol=0, atol=1e-14)
    np.testing.assert_allclose(back.gravity(q), robot.gravity(q), rtol=1e-13, atol=1e-13)


def test_encoder_resolution_survives(pair) -> None:
    robot, back = pair
    sensors = Sensors.encoders()
    np.testing.assert_array_equal(
        SensorModel.build(sensors, back, 1e-3).joints["resolution"],
        SensorModel.build(sensors, robot, 1e-3).joints["resolution"],
    )


def _scenario(robot: Robot) -> Scenario:
    """A PID move across the middle of the joint ranges, started off the reference: a
    voltage PID (limited to the model's V_max; the inductance simulated, at 0.2 ms RK4
    steps, on arms whose motors have one) on an arm with motors, a torque PID on one
    without."""
    lo, hi = robot.q_min, robot.q_max
    ref = Quintic(lo + 0.4 * (hi - lo), lo + 0.6 * (hi - lo), 0.3)
    q0 = ref.evaluate(np.array([0.0]))[0][0] + 0.02
    if robot.has_motors:
        ctl = PID(Kp=40.0, Ki=5.0, Kd=1.0, output_kind="voltage", model=robot)
        # the armature current simulated where every motor has an inductance (it uses L)
        L = all(a.motor.L > 0 for a in robot.actuators)
        plant = PlantOptions(inductance=L, substeps=5 if L else 1)
    else:
        ctl = PID(Kp=200.0, Ki=10.0, Kd=20.0, output_kind="torque")
        plant = PlantOptions()
    return Scenario(
        robot=robot,
        controller=ctl,
        reference=ref,
        duration=0.5,
        sensors=Sensors.ideal(),
        plant=plant,
        q0=q0,
    )


def test_closed_loop_trajectory_equal_to_round_off(pair) -> None:
    robot, back = pair
    a, b = simulate(_scenario(robot)), simulate(_scenario(back))
    assert np.abs(a.q[-1] - a.q[0]).max() > 1e-3  # the arm moved
    for f in ("q", "qd", "command", "tau", "voltage", "current"):
        np.testing.assert_allclose(getattr(b, f), getattr(a, f), rtol=0, atol=1e-12, err_msg=f)
    if robot.has_motors:
        assert np.abs(a.voltage).max() > 0.1


def test_the_trajectory_check_sees_gravity(tmp_path: Path) -> None:
    """The comparison above would catch a lost gravity: the one-link arm read back with
    the default -z gravity (what the reader gave before) follows another path."""
    robot = robots.load("one-link")
    path = tmp_path / "one.urdf"
    robots.to_urdf(robot, path)
    wrong = robots.from_urdf(path, gravity=(0.0, 0.0, -9.81))
    assert wrong.gravity_acc.tolist() == [0.0, 0.0, -9.81]  # an argument overrides the file
    a, b = simulate(_scenario(robot)), simulate(_scenario(wrong))
    assert np.abs(a.q - b.q).max() > 1e-3


def test_arguments_override_the_file(tmp_path: Path) -> None:
    robot = robots.load("stanford")
    path = tmp_path / "s.urdf"
    robots.to_urdf(robot, path)
    assert not robots.from_urdf(path, actuators=[None] * robot.n).has_motors
    with pytest.raises(ValidationError, match="one entry per joint"):
        robots.from_urdf(path, actuators=[None])


def _user_arm() -> Robot:
    """A user's own DH arm: two motorised joints, a belt, encoders, gravity along -y,
    a slow Coulomb regularization."""
    motor = DCMotor(Kt=0.05, Ke=0.05, R=2.0, L=1e-3, Jm=1e-5, Bm=2e-6, V_max=24.0, I_max=5.0)
    bodies = [
        dict(
            mass=1.0 + i,
            com=np.array([-0.1, 0.0, 0.0]),
            inertia=np.diag([1e-3, 0.01, 0.01]),
            Fv=0.1,
            Fc_pos=0.2,
            Fc_neg=0.15,
            tau_max=20.0,
            actuator=Actuator(motor, gear_ratio=30.0 + i, belt_ratio=1.5, encoder_counts=500),
        )
        for i in range(2)
    ]
    dh = [DH(a=0.3, alpha=0.0, d=0.0), DH(a=0.25, alpha=0.0, d=0.0)]
    return Robot.from_dh("my-arm", dh, bodies, gravity=(0.0, -9.81, 0.0), coulomb_velocity=0.01)


def test_a_users_dh_arm_into_a_scenario_file(tmp_path: Path) -> None:
    """The route the issue names: a DH arm written with to_urdf, named by a scenario file
    with no [[robot.actuators]] and no gravity, runs a voltage PID with its own motors and
    gravity, sample for sample as the arm itself."""
    arm = _user_arm()
    robots.to_urdf(arm, tmp_path / "arm.urdf")
    (tmp_path / "s.toml").write_text(
        textwrap.dedent(
            """\
            duration = 0.3
            [robot]
            urdf = "arm.urdf"
            [reference]
            kind = "quintic"
            q0 = [0.1, 0.2]
            qf = [0.5, -0.3]
            T = 0.2
            [sensors]
            quantize = false
            velocity = "true"
            [[controllers]]
            name = "pid"
            [controllers.gains]
            Kp = 40.0
            Ki = 5.0
            Kd = 1.0
            output_kind = "voltage"
            """
        )
    )
    s = sf.load_file(tmp_path / "s.toml")
    sc = s.scenarios[0]
    assert sc.robot.actuators == arm.actuators
    assert sc.robot.coulomb_velocity == 0.01
    assert s.doc["robot"]["gravity"] == [0.0, -9.81, 0.0]
    mine = simulate(dataclasses.replace(sc, robot=arm))
    res = simulate(sc)
    assert np.abs(res.voltage).max() > 0.1
    np.testing.assert_allclose(res.q, mine.q, rtol=0, atol=1e-12)
    # the resolved document loads again to the same arm
    again = sf.load_file(sf.write_resolved(tmp_path / "r.toml", s.doc))
    assert again.doc == s.doc and again.scenarios[0].robot.actuators == arm.actuators


def test_a_file_from_the_old_writer_reads(tmp_path: Path) -> None:
    """Files written before belt_ratio and encoder_counts were written: the rotor's
    gear_ratio was the total reduction N; read back with belt 1, no encoder."""
    robot = robots.load("scorbot-er-v-plus")
    text = robots.to_urdf(robot)
    for lk in robot.links:
        a = lk.actuator
        text = text.replace(f'gear_ratio="{a.gear_ratio!r}"', f'gear_ratio="{a.ratio!r}"', 1)
    text = re.sub(r' belt_ratio="[^"]*" encoder_counts="[^"]*"', "", text)
    text = re.sub(r"  <armbench:coulomb [^>]*/>\n", "", text)
    path = tmp_path / "old.urdf"
    path.write_text(text)
    back = robots.from_urdf(path)
    np.testing.assert_allclose(
        [a.ratio for a in back.actuators], [a.ratio for a in robot.actuators]
    )
    assert all(a.belt_ratio == 1.0 and a.encoder_counts == 0 for a in back.actuators)
    np.testing.assert_allclose(back.reflected_inertia, robot.reflected_inertia, rtol=1e-14)


def test_urdf_module_owns_both_directions() -> None:
    """robot.py does not import urdf.py (urdf.py imports robot.py): no cycle, no Robot
    method that would need one, and the writer reads no private of Robot."""
    src = Path(__file__).resolve().parents[1] / "src" / "armbench" / "model"
    for node in ast.walk(ast.parse((src / "robot.py").read_text())):
        if isinstance(node, ast.ImportFrom | ast.Import):
            names = [node.module or ""] if isinstance(node, ast.ImportFrom) else []
            names += [a.name for a in node.names]
            assert not any("urdf" in n for n in names), names
    assert not hasattr(Robot, "to_urdf")
    assert not re.search(r"\b(robot|lk)\._", (src / "urdf.py").read_text())


# --------------------------------------------------------------------------- bad input


def _damaged(tmp_path: Path, edit) -> Path:
    text = robots.to_urdf(robots.load("stanford"))
    path = tmp_path / "bad.urdf"
    path.write_text(edit(text))
    return path


def _sub(pattern: str, repl: str):
    """Edit the first match (the first joint's element, or the robot's)."""
    return lambda text: re.sub(pattern, repl, text, count=1)


def _set(attr: str, value: str | None):
    """Set (None: remove) the first attribute ``attr``."""
    return _sub(f' {attr}="[^"]*"', "" if value is None else f' {attr}="{value}"')


BAD = [
    ("motor-negative-R", _set("R", "-2.0"), ("<armbench:motor R>", "must be > 0, got -2.0")),
    ("motor-R-not-a-number", _set("R", "ohm"), ("<armbench:motor R>", "a finite number", "'ohm'")),
    ("motor-Kt-nan", _set("Kt", "nan"), ("<armbench:motor Kt>", "a finite number")),
    ("motor-Kt-missing", _set("Kt", None), ("<armbench:motor Kt>", "missing", "required: Kt, Ke")),
    ("motor-unknown-attribute", _sub(" Kt=", ' kt="1" Kt='), ("'kt'", "allowed: Kt, Ke")),
    ("motor-L-negative", _set("L", "-1e-3"), ("<armbench:motor L>", "must be >= 0")),
    ("motor-missing", _sub(r"\n *<armbench:motor [^>]*/>", ""), ("no <armbench:motor>",)),
    ("rotor-missing", _sub(r"\n *<armbench:rotor [^>]*/>", ""), ("no <armbench:rotor>",)),
    ("rotor-gear-zero", _set("gear_ratio", "0"), ("<armbench:rotor gear_ratio>", "must be > 0")),
    ("rotor-counts-fraction", _set("encoder_counts", "2.5"), ("encoder_counts>", "integer")),
    ("rotor-armature-off", _set("armature", "9.0"), ("<armbench:rotor armature>", "N^2 Jm")),
    ("friction-negative", _set("Fv", "-0.1"), ("<armbench:friction Fv>", "must be >= 0")),
    ("gravity-two-numbers", _set("xyz", "0 -9.81"), ("gravity xyz>", "three finite numbers")),
    ("coulomb-zero", _set("velocity", "0"), ("<armbench:coulomb velocity>", "must be > 0")),
    ("unknown-element", _sub("<armbench:motor ", "<armbench:motr "), ("<armbench:motr>",)),
    (
        "duplicate",
        _sub(r"(\n *)(<armbench:friction [^>]*/>)", r"\1\2\1\2"),
        ("more than one <armbench:friction>",),
    ),
]


@pytest.mark.parametrize(("edit", "expected"), [c[1:] for c in BAD], ids=[c[0] for c in BAD])
def test_damaged_armbench_element(tmp_path: Path, edit, expected) -> None:
    path = _damaged(tmp_path, edit)
    with pytest.raises(ValidationError) as info:
        robots.from_urdf(path)
    msg = str(info.value)
    assert msg.startswith(f"urdf: {path}: ")
    assert "joint 'base_joint'" in msg or "<robot 'stanford'>" in msg, msg
    for part in expected:
        assert part in msg, msg


def test_element_in_the_wrong_place(tmp_path: Path) -> None:
    path = _damaged(tmp_path, _sub('(<link name="base">)', r'\1<armbench:motor Kt="1"/>'))
    with pytest.raises(ValidationError, match=r"<armbench:motor> in <link> belongs in a <joint>"):
        robots.from_urdf(path)
    path = _damaged(
        tmp_path, _sub('(<joint name="base_joint"[^>]*>)', r'\1<armbench:gravity xyz="0 0 1"/>')
    )
    with pytest.raises(ValidationError, match=r"<armbench:gravity> in joint 'base_joint'"):
        robots.from_urdf(path)


def test_a_file_without_gravity_falls_back_to_minus_z(tmp_path: Path) -> None:
    path = _damaged(tmp_path, _sub(r"\n *<armbench:gravity [^>]*/>", ""))
    assert robots.from_urdf(path).gravity_acc.tolist() == [0.0, 0.0, -9.81]


def test_a_damaged_motor_in_a_scenario_file(tmp_path: Path) -> None:
    """The scenario route: a ValidationError under robot.urdf naming the element
    (tests/test_bad_inputs.py checks the command line's one line for such a file)."""
    path = _damaged(tmp_path, _set("R", "-2.0"))
    (tmp_path / "s.toml").write_text(
        f'duration = 0.01\n[robot]\nurdf = "{path.name}"\n[reference]\nkind = "constant"\n'
        'q = [0.0, 0.0, 0.5]\n[[controllers]]\nname = "pd"\n[controllers.gains]\nKp = 1.0\n'
        "Kd = 0.1\n"
    )
    with pytest.raises(ValidationError) as info:
        sf.load_file(tmp_path / "s.toml")
    assert info.value.field == "robot.urdf"
    assert "<armbench:motor R> of joint 'base_joint' must be > 0, got -2.0" in str(info.value)
