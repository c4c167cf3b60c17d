"""Every bad input answered (issue 15): a table of malformed scenario files, arms,
controllers, events, references, output folders, result folders and interrupts.

Each case asserts what a user sees: a non-zero exit, no traceback, exactly one line on
stderr (``error: ...``), and the key path or the file that is wrong named in it. Inputs
that must be refused before anything runs also leave no output folder behind. The last
part lists inputs that look odd but are fine (HTML in names, path-like labels).

Most cases run the CLI in-process (typer's CliRunner); the interrupt cases run it as a
real process and send it SIGINT, as a terminal's Ctrl-C does.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from armbench.cli import main as cli
from armbench.model.robot import DH, Robot

runner = CliRunner()

GOOD = """\
name = "bad-input-test"
duration = 0.2
[robot]
name = "one-link"
[reference]
kind = "quintic"
q0 = [0.0]
qf = [0.4]
T = 0.1
[[events]]
kind = "torque_step"
t = 0.15
torque = 1.0
[[controllers]]
name = "pd"
label = "PD"
[controllers.gains]
Kp = 100.0
Kd = 20.0
"""

TWO_LINK = """\
duration = 0.2
[robot]
name = "planar-2link"
[reference]
kind = "constant"
q = [0.1, 0.2]
[[controllers]]
name = "pd"
[controllers.gains]
Kp = 100.0
Kd = 20.0
"""

URDF_ONE = """\
<?xml version="1.0"?>
<robot name="one">
  <link name="base_link"/>
  <link name="arm">
    <inertial>
      <origin xyz="0.5 0 0" rpy="0 0 0"/>
      <mass value="{mass}"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/>
    </inertial>
  </link>
  <joint name="arm_joint" type="{jtype}">
    <parent link="base_link"/>
    <child link="arm"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" velocity="5" effort="50"/>
  </joint>
</robot>
"""


def invoke(*args: object, env: dict[str, str] | None = None):
    return runner.invoke(cli.app, [str(a) for a in args], env=env)


def _stderr(text: str) -> str:
    """stderr without the one-time note of a first numba compile (stale caches): it is
    not part of the answer to a bad input."""
    return "".join(
        line
        for line in text.splitlines(keepends=True)
        if not (line.startswith("note:") and "compil" in line)
    )


def one_clear_line(r, expected: str | tuple[str, ...], code: int = 1) -> None:
    """A non-zero exit, no traceback, one ``error:`` line on stderr naming ``expected``."""
    err = _stderr(r.stderr)
    assert r.exit_code == code, (r.exit_code, err, r.stdout)
    assert "Traceback" not in err and "Traceback" not in r.stdout, err
    assert err.startswith("error: ") and err.count("\n") == 1, err
    assert "unexpected" not in err, err
    for word in (expected,) if isinstance(expected, str) else expected:
        assert word in err, err


def sub(old: str, new: str, text: str = GOOD) -> str:
    assert old in text, old
    return text.replace(old, new, 1)


# --------------------------------------------------------------------------- scenario files
# (id, file text, what the one line must name); each is refused before anything runs

SCENARIO_CASES: list[tuple[str, str, str | tuple[str, ...]]] = [
    # the document and its top-level keys
    ("unknown-top-key", GOOD + "colour = 1\n", "colour: unknown key"),
    ("duration-string", sub("duration = 0.2", 'duration = "0.2"'), "duration: must be"),
    ("duration-negative", sub("duration = 0.2", "duration = -1.0"), "duration: must be"),
    ("duration-nan", sub("duration = 0.2", "duration = nan"), "duration: must be"),
    ("duration-inf", sub("duration = 0.2", "duration = inf"), "duration: must be"),
    ("Ts-zero", sub("duration = 0.2", "duration = 0.2\nTs = 0.0"), "Ts: must be"),
    ("seed-float", sub("duration = 0.2", "duration = 0.2\nseed = 1.5"), "seed: must be"),
    ("name-number", sub('name = "bad-input-test"', "name = 3"), "name: must be a string"),
    ("q0-length", sub("duration = 0.2", "duration = 0.2\nq0 = [0.0, 1.0]"), "q0: must be 1"),
    ("q0-nan", sub("duration = 0.2", "duration = 0.2\nq0 = [nan]"), ("q0", "finite")),
    ("qd0-string", sub("duration = 0.2", 'duration = 0.2\nqd0 = ["a"]'), "qd0: must be"),
    ("plant-substeps", GOOD + "[plant]\nsubsteps = 0\n", "plant.substeps"),
    ("plant-unknown", GOOD + "[plant]\nrk = 4\n", "plant.rk: unknown key"),
    ("plant-engine", GOOD + '[plant]\nengine = "warp"\n', "plant.engine"),
    ("sensors-velocity", GOOD + '[sensors]\nvelocity = "psychic"\n', "sensors.velocity"),
    ("sensors-noise-nan", GOOD + "[sensors]\nnoise_q = nan\n", "sensors.noise_q"),
    ("sensors-delay-float", GOOD + "[sensors]\ndelay = 1.5\n", "sensors.delay"),
    ("controllers-missing", GOOD.split("[[controllers]]")[0], "controllers: required"),
    ("robot-missing", sub('[robot]\nname = "one-link"\n', ""), "robot: required"),
    ("reference-missing", sub("[reference]", "[unused]"), "unused: unknown key"),
    # arms
    ("robot-unknown", sub('"one-link"', '"robby"'), "robot.name: unknown robot 'robby'"),
    (
        "robot-name-and-urdf",
        sub('name = "one-link"', 'name = "one-link"\nurdf = "a.urdf"'),
        "robot: give either name",
    ),
    (
        "robot-urdf-missing",
        sub('name = "one-link"', 'urdf = "nowhere.urdf"'),
        ("robot.urdf", "nowhere.urdf"),
    ),
    (
        "perturbation-negative",
        sub('name = "one-link"', 'name = "one-link"\nperturbation = { mass = -1.0 }'),
        "robot.perturbation.mass",
    ),
    (
        "perturbation-length",
        sub('name = "one-link"', 'name = "one-link"\nperturbation = { mass = [1.0, 2.0] }'),
        "robot.perturbation.mass",
    ),
    (
        "perturbation-nan",
        sub('name = "one-link"', 'name = "one-link"\nperturbation = { friction = nan }'),
        "robot.perturbation.friction",
    ),
    # controllers
    ("controller-unknown", sub('name = "pd"', 'name = "magic"'), "controllers[0].name"),
    ("controller-no-name", sub('name = "pd"\n', ""), "controllers[0].name: required"),
    ("gain-negative", sub("Kp = 100.0", "Kp = -3"), "controllers[0].gains.Kp: must be positive"),
    ("gain-string", sub("Kp = 100.0", 'Kp = "100"'), "controllers[0].gains.Kp"),
    ("gain-nan", sub("Kp = 100.0", "Kp = nan"), ("controllers[0].gains.Kp", "finite")),
    ("gain-inf", sub("Kp = 100.0", "Kp = inf"), ("controllers[0].gains.Kp", "finite")),
    (
        "gain-length",
        sub("Kp = 100.0", "Kp = [100.0, 200.0]"),
        ("controllers[0].gains.Kp", "1 entries"),
    ),
    (
        "gain-length-2link",
        sub("Kp = 100.0", "Kp = [1.0, 2.0, 3.0]", TWO_LINK),
        ("controllers[0].gains.Kp", "2 entries"),
    ),
    ("gain-matrix", sub("Kp = 100.0", "Kp = [[1.0]]"), "controllers[0].gains.Kp"),
    ("gain-array-of-strings", sub("Kp = 100.0", 'Kp = ["a"]'), "controllers[0].gains.Kp"),
    ("gain-required", sub("Kp = 100.0\n", ""), "controllers[0].gains.Kp: required"),
    ("gain-unknown", sub("Kd = 20.0", "Kd = 20.0\nKx = 1"), "controllers[0].gains.Kx"),
    ("gain-twice", sub('label = "PD"', 'label = "PD"\nKp = 5.0'), "controllers[0].Kp: given"),
    (
        "controller-Ts-negative",
        sub("Kd = 20.0", "Kd = 20.0\nTs = -0.001"),
        "controllers[0].gains.Ts",
    ),
    (
        "controller-Ts-not-multiple",
        sub(
            "duration = 0.2",
            "duration = 0.2\nTs = 0.001",
            sub("Kd = 20.0", "Kd = 20.0\nTs = 0.0015"),
        ),
        "controllers[0].Ts",
    ),
    (
        "output-kind",
        sub("Kd = 20.0", 'Kd = 20.0\noutput_kind = "force"'),
        "controllers[0].gains.output_kind",
    ),
    (
        "voltage-without-motors",
        sub("Kd = 20.0", 'Kd = 20.0\noutput_kind = "voltage"'),
        ("controllers[0]", "voltage"),
    ),
    (
        "duplicate-label",
        GOOD + '[[controllers]]\nname = "pd"\nlabel = "PD"\ngains = { Kp = 1.0, Kd = 1.0 }\n',
        "controllers[1].label: duplicate",
    ),
    ("label-number", sub('label = "PD"', "label = 7"), "controllers[0].label"),
    (
        "model-on-pd",
        sub('label = "PD"', 'label = "PD"\nmodel = true'),
        "controllers[0].model: unknown key",
    ),
    (
        "gains-not-table",
        sub("[controllers.gains]\nKp = 100.0\nKd = 20.0\n", "gains = 3\n"),
        "controllers[0].gains: must be a table",
    ),
    (
        "controllers-not-array",
        "controllers = 3\n" + GOOD.split("[[controllers]]")[0],
        "controllers: required",
    ),
    (
        "ct-gain-length",
        sub(
            'name = "pd"\nlabel = "PD"',
            'name = "computed-torque"\nlabel = "CT"\nmodel = true',
            sub("Kp = 100.0", "Kp = [1.0, 2.0]"),
        ),
        "controllers[0].gains.Kp",
    ),
    (
        "pid-gain-length",
        sub('name = "pd"', 'name = "pid"', sub("Kp = 100.0", "Kp = [1.0, 2.0]")),
        ("controllers[0].gains.Kp", "1 entries"),
    ),
    # events
    ("event-nan-torque", sub("torque = 1.0", "torque = nan"), "events[0].torque"),
    ("event-inf-torque", sub("torque = 1.0", "torque = inf"), "events[0].torque"),
    ("event-string-torque", sub("torque = 1.0", 'torque = "1"'), "events[0].torque"),
    ("event-after-end", sub("t = 0.15", "t = 9.0"), "events[0].t: event at t = 9 s"),
    ("event-negative-time", sub("t = 0.15", "t = -1.0"), "events[0].t"),
    ("event-nan-time", sub("t = 0.15", "t = nan"), "events[0].t"),
    ("event-joint", sub("torque = 1.0", "torque = 1.0\njoint = 3"), "events[0].joint"),
    ("event-joint-float", sub("torque = 1.0", "torque = 1.0\njoint = 0.5"), "events[0].joint"),
    ("event-kind", sub('kind = "torque_step"', 'kind = "earthquake"'), "events[0].kind"),
    ("event-no-kind", sub('kind = "torque_step"\n', ""), "events[0].kind: required"),
    ("event-unknown-key", sub("torque = 1.0", "torque = 1.0\nwidth = 0.1"), "events[0].width"),
    (
        "event-pulse-width",
        sub(
            'kind = "torque_step"',
            'kind = "torque_pulse"',
            sub("torque = 1.0", "torque = 1.0\nwidth = -0.1"),
        ),
        "events[0].width",
    ),
    (
        "event-payload-nan-mass",
        sub('kind = "torque_step"', 'kind = "payload"', sub("torque = 1.0", "mass = nan")),
        "events[0].mass",
    ),
    (
        "event-payload-com-length",
        sub(
            'kind = "torque_step"',
            'kind = "payload"',
            sub("torque = 1.0", "mass = 1.0\ncom = [0.0, 0.0]"),
        ),
        "events[0].com",
    ),
    (
        "event-payload-com-nan",
        sub(
            'kind = "torque_step"',
            'kind = "payload"',
            sub("torque = 1.0", "mass = 1.0\ncom = [0.0, nan, 0.0]"),
        ),
        "events[0].com",
    ),
    (
        "event-power-samples",
        sub('kind = "torque_step"', 'kind = "power_failure"', sub("torque = 1.0", "samples = 0")),
        "events[0].samples",
    ),
    (
        "event-encoder-mode",
        sub(
            'kind = "torque_step"', 'kind = "encoder_fault"', sub("torque = 1.0", 'mode = "melted"')
        ),
        "events[0].mode",
    ),
    (
        "event-parameter-change",
        sub(
            'kind = "torque_step"',
            'kind = "parameter_change"',
            sub("torque = 1.0", "perturbation = { mass = 0.0 }"),
        ),
        "events[0].perturbation.mass",
    ),
    ("events-not-array", GOOD.replace("[[events]]", "[events]"), "events: must be an array"),
    # references
    ("reference-kind", sub('kind = "quintic"', 'kind = "wobble"'), "reference.kind"),
    ("reference-no-kind", sub('kind = "quintic"\n', ""), "reference.kind: required"),
    ("reference-required", sub("T = 0.1\n", ""), "reference.T: required"),
    ("reference-unknown-key", sub("T = 0.1", "T = 0.1\nspeed = 3"), "reference.speed"),
    (
        "reference-joints",
        sub("qf = [0.4]", "qf = [0.4, 0.5]", sub("q0 = [0.0]", "q0 = [0.0, 0.1]")),
        "reference",
    ),
    ("reference-length-mismatch", sub("qf = [0.4]", "qf = [0.4, 0.5]"), "reference"),
    ("reference-nan", sub("qf = [0.4]", "qf = [nan]"), ("reference.qf", "finite")),
    ("reference-T-negative", sub("T = 0.1", "T = -1.0"), "reference.T"),
    ("reference-T-string", sub("T = 0.1", 'T = "1"'), "reference.T"),
    ("reference-q-string", sub("qf = [0.4]", 'qf = ["x"]'), "reference.qf"),
    (
        "reference-constant-nan",
        sub("q = [0.1, 0.2]", "q = [0.1, nan]", TWO_LINK),
        ("reference.q", "finite"),
    ),
    (
        "reference-sinusoid-omega",
        TWO_LINK.replace(
            'kind = "constant"\nq = [0.1, 0.2]',
            'kind = "sinusoid"\namplitude = [0.1, 0.1]\nomega = [1.0, inf]',
        ),
        "reference.omega",
    ),
    (
        "reference-via-times",
        TWO_LINK.replace(
            'kind = "constant"\nq = [0.1, 0.2]',
            'kind = "via_points"\npoints = [[0.0, 0.0], [0.1, 0.1]]\ntimes = [0.0, 0.0]',
        ),
        "reference.times",
    ),
    (
        "reference-unreachable",
        TWO_LINK.replace(
            'kind = "constant"\nq = [0.1, 0.2]',
            'kind = "cartesian_line"\np0 = [1.0, 0.5, 0.0]\np1 = [9.0, 0.5, 0.0]\nT = 1.0',
        ),
        "reference: unreachable",
    ),
    # size of a run: refused with the figure and the limit before any memory is taken
    (
        "run-too-long",
        sub(
            "duration = 0.2",
            "duration = 1e5",
            GOOD.split("[[events]]")[0] + GOOD[GOOD.index("[[controllers]]") :],
        ),
        ("duration", "GiB", "limit"),
    ),
    (
        "run-far-too-long",
        sub(
            "duration = 0.2",
            "duration = 1e9",
            GOOD.split("[[events]]")[0] + GOOD[GOOD.index("[[controllers]]") :],
        ),
        ("duration", "GiB", "limit"),
    ),
    # the file itself
    ("toml-syntax", sub("duration = 0.2", "duration = = 0.2"), ("not valid TOML", "line 2")),
    ("toml-deep-arrays", GOOD + "x = " + "[" * 5000 + "]" * 5000 + "\n", ("s.toml", "too deep")),
    ("toml-deep-tables", GOOD + "x = " + "{a = " * 3000 + "1" + "}" * 3000 + "\n", "too deep"),
    (
        "toml-deep-parsed",
        sub("duration = 0.2", "x = " + "[" * 40 + "]" * 40 + "\nduration = 0.2"),
        ("too deep (under x)", "at most 32"),
    ),
]


@pytest.mark.parametrize(
    ("text", "expected"), [c[1:] for c in SCENARIO_CASES], ids=[c[0] for c in SCENARIO_CASES]
)
def test_bad_scenario_files(tmp_path, text, expected):
    path = tmp_path / "s.toml"
    path.write_text(text)
    r = invoke("run", path, "--out", tmp_path / "never", "--no-figures")
    one_clear_line(r, expected)
    assert not (tmp_path / "never").exists()  # refused before anything ran


def test_bad_files_on_the_command_line(tmp_path):
    one_clear_line(invoke("run", tmp_path / "missing.toml"), ("no such file", "missing.toml"))
    (tmp_path / "bin.toml").write_bytes(b"\xff\xfe\x00name")
    one_clear_line(invoke("run", tmp_path / "bin.toml"), "bin.toml")
    (tmp_path / "folder.toml").mkdir()
    one_clear_line(invoke("run", tmp_path / "folder.toml"), "folder.toml")
    (tmp_path / "s.yaml").write_text("name: x\n")
    one_clear_line(invoke("run", tmp_path / "s.yaml"), "s.yaml")
    (tmp_path / "deep.json").write_text('{"x": ' + "[" * 100000 + "]" * 100000 + "}")
    one_clear_line(invoke("run", tmp_path / "deep.json"), ("deep.json", "too deep"))
    (tmp_path / "bad.json").write_text("{not json")
    one_clear_line(invoke("run", tmp_path / "bad.json"), "bad.json")
    (tmp_path / "list.json").write_text("[1, 2]")
    one_clear_line(invoke("run", tmp_path / "list.json"), "scenario")
    # a --duration override is checked as the file's duration is
    one_clear_line(invoke("run", _write(tmp_path, GOOD), "--duration", "-1"), "duration")
    one_clear_line(invoke("run", _write(tmp_path, GOOD), "--duration", "nan"), "duration")


def _write(tmp_path: Path, text: str, name: str = "s.toml") -> Path:
    p = tmp_path / name
    p.write_text(textwrap.dedent(text))
    return p


# --------------------------------------------------------------------------- URDF arms


def _urdf_scenario(tmp_path: Path, urdf_text: str, extra: str = "") -> Path:
    (tmp_path / "arm.urdf").write_text(urdf_text)
    return _write(tmp_path, sub('name = "one-link"', f'urdf = "arm.urdf"{extra}'))


# the one-link URDF with a motor armbench wrote, its resistance damaged
URDF_MOTOR = (
    URDF_ONE.format(mass="1", jtype="revolute")
    .replace('<robot name="one">', '<robot name="one" xmlns:armbench="{ns}">')
    .replace(
        "  </joint>",
        '    <armbench:rotor gear_ratio="10.0"/>\n'
        '    <armbench:motor Kt="0.1" Ke="0.1" R="{R}" L="0.001" Jm="1e-05" Bm="0.0" '
        'V_max="24.0" I_max="3.0"/>\n  </joint>',
    )
    .replace("{ns}", "https://github.com/armbench/armbench/urdf")
)

ACTUATOR = (
    "{{ gear_ratio = 10.0, motor = {{ Kt = {Kt}, Ke = 0.1, R = 1.0, L = 1e-3, Jm = 1e-5, "
    "Bm = 0.0, V_max = 24.0, I_max = 3.0 }} }}"
)

URDF_CASES: list[tuple[str, str, str, str | tuple[str, ...]]] = [
    ("urdf-nan-mass", URDF_ONE.format(mass="nan", jtype="revolute"), "", ("mass", "nan")),
    ("urdf-zero-mass", URDF_ONE.format(mass="0", jtype="revolute"), "", ("mass", "got 0")),
    ("urdf-bad-xml", URDF_ONE.format(mass="1", jtype="revolute")[:-20], "", "robot.urdf"),
    ("urdf-not-xml", "this is no urdf", "", "robot.urdf"),
    (
        "urdf-no-joint",
        '<?xml version="1.0"?><robot name="r"><link name="a"/></robot>',
        "",
        ("robot.urdf", "no movable joint"),
    ),
    ("urdf-floating", URDF_ONE.format(mass="1", jtype="floating"), "", "robot.urdf"),
    (
        "urdf-tool-frame",
        URDF_ONE.format(mass="1", jtype="revolute"),
        '\ntool_frame = "hand"',
        ("robot.tool_frame", "hand"),
    ),
    (
        "urdf-gravity",
        URDF_ONE.format(mass="1", jtype="revolute"),
        "\ngravity = [0.0, -9.81]",
        "robot.gravity",
    ),
    (
        "urdf-gravity-nan",
        URDF_ONE.format(mass="1", jtype="revolute"),
        "\ngravity = [0.0, 0.0, nan]",
        "robot.gravity",
    ),
    (
        "urdf-armbench-motor-bad-R",
        URDF_MOTOR.replace("{R}", "-1.0"),
        "",
        ("robot.urdf", "<armbench:motor R> of joint 'arm_joint' must be > 0, got -1.0"),
    ),
    (
        "urdf-armbench-motor-R-text",
        URDF_MOTOR.replace("{R}", "low"),
        "",
        ("robot.urdf", "<armbench:motor R>", "must be a finite number, got 'low'"),
    ),
    (
        "urdf-actuators-count",
        URDF_ONE.format(mass="1", jtype="revolute"),
        f"\nactuators = [{ACTUATOR.format(Kt=0.1)}, {ACTUATOR.format(Kt=0.1)}]",
        "robot.actuators",
    ),
    (
        "urdf-actuator-nan",
        URDF_ONE.format(mass="1", jtype="revolute"),
        f"\nactuators = [{ACTUATOR.format(Kt='nan')}]",
        "robot.actuators[0].motor.Kt",
    ),
    (
        "urdf-actuator-missing",
        URDF_ONE.format(mass="1", jtype="revolute"),
        "\nactuators = [{ gear_ratio = 10.0, motor = { Kt = 0.1 } }]",
        "robot.actuators[0].motor.Ke: required",
    ),
]


@pytest.mark.parametrize(
    ("urdf", "extra", "expected"), [c[1:] for c in URDF_CASES], ids=[c[0] for c in URDF_CASES]
)
def test_bad_urdf_arms(tmp_path, urdf, extra, expected):
    path = _urdf_scenario(tmp_path, urdf, extra)
    r = invoke("run", path, "--out", tmp_path / "never", "--no-figures")
    one_clear_line(r, expected)
    assert "XML_ERROR" not in r.stderr and "XML_ERROR" not in r.stdout
    assert not (tmp_path / "never").exists()


def test_urdf_parser_diagnostics_are_captured(tmp_path):
    """Pinocchio's C++ parser prints ``Error: Error=XML_ERROR_...`` on the process's own
    stderr (fd 2), past Python's sys.stderr: a real process shows whether it leaks."""
    path = _urdf_scenario(tmp_path, "<robot><link", "")
    p = subprocess.run(
        [sys.executable, "-m", "armbench.cli", "run", str(path)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert p.returncode == 1
    assert _stderr(p.stderr).startswith("error: robot.urdf") and p.stderr.count("\n") == 1, p.stderr
    assert "XML_ERROR" not in p.stderr + p.stdout
    # valid XML that the URDF parser refuses: its own words end up in the one line
    no_limits = URDF_ONE.format(mass="1", jtype="revolute").replace(
        '<limit lower="-3" upper="3" velocity="5" effort="50"/>', ""
    )
    path = _urdf_scenario(tmp_path, no_limits, "")
    p = subprocess.run(
        [sys.executable, "-m", "armbench.cli", "run", str(path)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    err = _stderr(p.stderr)
    assert p.returncode == 1 and err.count("\n") == 1, err
    assert err.startswith("error: robot.urdf: cannot parse") and "does not specify limits" in err


# --------------------------------------------------------------------------- Python API arms


def _dh_error(rows: list[DH], bodies: list[dict]) -> str:
    with pytest.raises(ValueError) as e:
        Robot.from_dh("arm", rows, bodies)
    return str(e.value)


BODY = {"mass": 1.0, "com": [0.1, 0.0, 0.0], "inertia": np.diag([0.01, 0.01, 0.01])}


@pytest.mark.parametrize(
    ("rows", "bodies", "expected"),
    [
        ([DH(a=float("nan"), alpha=0.0, d=0.0)], [BODY], "dh[0].a: must be finite, got nan"),
        (
            [DH(a=1.0, alpha=0.0, d=0.0), DH(a=1.0, alpha=float("inf"), d=0.0)],
            [BODY, BODY],
            "dh[1].alpha: must be finite, got inf",
        ),
        ([DH(a=1.0, alpha=0.0, d=0.0, theta=float("nan"))], [BODY], "dh[0].theta"),
        (
            [DH(a=1.0, alpha=0.0, d=0.0)],
            [{**BODY, "mass": float("nan")}],
            "bodies[0].mass: must be positive (kg), got nan",
        ),
        (
            [DH(a=1.0, alpha=0.0, d=0.0)],
            [{**BODY, "com": [0.0, float("nan"), 0.0]}],
            "bodies[0].com: must be finite",
        ),
        ([DH(a=1.0, alpha=0.0, d=0.0)], [{**BODY, "com": [0.0, 0.0]}], "bodies[0].com"),
        ([DH(a=1.0, alpha=0.0, d=0.0)], [{**BODY, "Fv": -1.0}], "bodies[0].Fv"),
        ([DH(a="x", alpha=0.0, d=0.0)], [BODY], "dh[0].a: must be a number"),
    ],
    ids=[
        "dh-nan-a",
        "dh-inf-alpha",
        "dh-nan-theta",
        "body-nan-mass",
        "body-nan-com",
        "body-com-shape",
        "body-friction",
        "dh-string",
    ],
)
def test_dh_rows_name_the_row_and_column(rows, bodies, expected):
    msg = _dh_error(rows, bodies)
    assert expected in msg, msg
    assert "links[" not in msg and ".frame" not in msg


# --------------------------------------------------------------------------- output folders


def test_bad_output_folders(tmp_path):
    good = _write(tmp_path, GOOD)
    (tmp_path / "afile").write_text("x")
    one_clear_line(invoke("run", good, "--out", tmp_path / "afile", "--no-figures"), "afile")
    one_clear_line(
        invoke("run", good, "--out", tmp_path / "afile" / "sub", "--no-figures"), "afile"
    )
    one_clear_line(invoke("report", tmp_path / "nothing"), ("no such folder", "nothing"))


def _lock(folder: Path, pid: int) -> Path:
    import socket

    folder.mkdir(parents=True, exist_ok=True)
    p = folder / ".armbench.lock"
    p.write_text(json.dumps({"pid": pid, "host": socket.gethostname()}))
    return p


def _ended_pid() -> int:
    p = subprocess.Popen([sys.executable, "-c", "pass"])
    p.wait()
    return p.pid


def test_a_second_writer_into_one_folder_is_refused(tmp_path):
    good = _write(tmp_path, GOOD)
    out = tmp_path / "out"
    lock = _lock(out, os.getpid())  # a live holder: this very process
    r = invoke("run", good, "--out", out, "--no-figures")
    one_clear_line(r, ("--out", "being written", f"pid {os.getpid()}", str(lock)))
    assert sorted(p.name for p in out.iterdir()) == [".armbench.lock"]  # nothing written
    r = invoke("study", "textbook", "--short", "--out", out, "--no-figures")
    one_clear_line(r, ("--out", "being written"))
    b = tmp_path / "batch"
    _lock(b, os.getpid())
    r = invoke("mc", good, "-n", "1", "-w", "0", "-o", b, "--no-report")
    one_clear_line(r, ("out", "being written", f"pid {os.getpid()}"))
    assert not (b / "batch.json").exists()


def test_a_stale_lock_is_taken_over_with_a_note(tmp_path):
    good = _write(tmp_path, GOOD)
    out = tmp_path / "out"
    dead = _ended_pid()
    lock = _lock(out, dead)
    r = invoke("run", good, "--out", out, "--no-figures")
    assert r.exit_code == 0, r.stderr
    assert f"took over the lock of {out}" in r.stderr and f"pid {dead}" in r.stderr
    assert not lock.exists() and (out / "report.html").is_file()
    b = tmp_path / "batch"
    _lock(b, dead)
    r = invoke("mc", good, "-n", "1", "-w", "0", "-o", b, "--no-report")
    assert r.exit_code == 0, r.stderr
    assert "took over the lock" in r.stderr and not (b / ".armbench.lock").exists()


def test_a_complete_folder_that_lost_a_run_is_refused_as_damaged(tmp_path):
    good = _write(tmp_path, GOOD)
    out = tmp_path / "out"
    assert invoke("run", good, "--out", out, "--no-figures").exit_code == 0
    (out / "PD" / "timeseries.parquet").unlink()
    one_clear_line(
        invoke("report", out, "--no-figures"), ("damaged", str(out / "PD" / "timeseries.parquet"))
    )
    b = tmp_path / "batch"
    args = ("mc", good, "-n", "2", "-w", "0", "-o", b, "--no-report")
    assert invoke(*args).exit_code == 0
    assert json.loads((b / "status.json").read_text())["complete"] is True
    (b / "runs.parquet").unlink()
    one_clear_line(invoke(*args), ("damaged", str(b / "runs.parquet"), "marked complete"))


# --------------------------------------------------------------------------- result folders


@pytest.fixture(scope="module")
def stored(tmp_path_factory) -> Path:
    """A result folder written by ``armbench run`` (two runs, no figures)."""
    d = tmp_path_factory.mktemp("stored")
    text = GOOD + '[[controllers]]\nname = "pd"\nlabel = "PD stiff"\n'
    text += "gains = { Kp = 400.0, Kd = 40.0 }\n"
    r = invoke("run", _write(d, text), "--out", d / "out", "--no-figures")
    assert r.exit_code == 0, r.stderr
    return d / "out"


def _copy(src: Path, dst: Path) -> Path:
    import shutil

    shutil.copytree(src, dst)
    return dst


def _damage_parquet_garbage(d: Path) -> str:
    (d / "PD" / "timeseries.parquet").write_bytes(b"not a parquet file at all" * 10)
    return "PD/timeseries.parquet"


def _damage_parquet_truncated(d: Path) -> str:
    f = d / "PD" / "timeseries.parquet"
    f.write_bytes(f.read_bytes()[: f.stat().st_size // 2])
    return "PD/timeseries.parquet"


def _damage_parquet_empty(d: Path) -> str:
    (d / "PD" / "timeseries.parquet").write_bytes(b"")
    return "PD/timeseries.parquet"


def _damage_parquet_foreign(d: Path) -> str:
    import pyarrow as pa
    import pyarrow.parquet as pq

    pq.write_table(pa.table({"x": [1.0, 2.0]}), d / "PD" / "timeseries.parquet")
    return "PD/timeseries.parquet"


def _damage_parquet_missing_joint(d: Path) -> str:
    import pyarrow.parquet as pq

    f = d / "PD" / "timeseries.parquet"
    t = pq.read_table(f)
    pq.write_table(t.drop_columns(["tau_0"]), f)
    return "tau_0"


def _damage_parquet_text_column(d: Path) -> str:
    import pyarrow as pa
    import pyarrow.parquet as pq

    f = d / "PD" / "timeseries.parquet"
    t = pq.read_table(f)
    i = t.column_names.index("q_0")
    t = t.set_column(i, "q_0", pa.array(["a"] * t.num_rows))
    pq.write_table(t, f)
    return "q_0"


def _damage_result_json_binary(d: Path) -> str:
    (d / "PD" / "result.json").write_bytes(b"\xff\xfe\xfa\x00garbage")
    return "PD/result.json"


def _damage_result_json_syntax(d: Path) -> str:
    (d / "PD" / "result.json").write_text("{not json")
    return "PD/result.json"


def _damage_result_json_list(d: Path) -> str:
    (d / "PD" / "result.json").write_text("[1, 2, 3]")
    return "PD/result.json"


def _damage_result_json_n(d: Path) -> str:
    f = d / "PD" / "result.json"
    doc = json.loads(f.read_text())
    doc["n"] = 3
    f.write_text(json.dumps(doc))
    return "PD/result.json"


def _damage_result_json_summary(d: Path) -> str:
    f = d / "PD" / "result.json"
    doc = json.loads(f.read_text())
    doc["summary"] = {"duration": "long", "events": 5}
    f.write_text(json.dumps(doc))
    return "PD/result.json"


def _damage_result_json_missing(d: Path) -> str:
    (d / "PD" / "result.json").unlink()
    return "PD"


def _damage_run_missing(d: Path) -> str:
    import shutil

    shutil.rmtree(d / "PD stiff" if (d / "PD stiff").exists() else d / "PD-stiff")
    return "PD-stiff"


def _damage_run_half_written(d: Path) -> str:
    # an interrupted atomic write leaves its temporary file and no result.json
    run = d / "PD-stiff"
    (run / "result.json").unlink()
    (run / ".timeseries.parquet.x1.tmp").write_bytes(b"partial")
    return "PD-stiff"


def _damage_manifest_syntax(d: Path) -> str:
    (d / "report.json").write_text("{")
    return "report.json"


def _damage_manifest_binary(d: Path) -> str:
    (d / "report.json").write_bytes(b"\xff\xff\xff")
    return "report.json"


def _damage_manifest_runs(d: Path) -> str:
    f = d / "report.json"
    doc = json.loads(f.read_text())
    doc["runs"] = [{"name": "PD"}]
    f.write_text(json.dumps(doc))
    return "report.json"


def _damage_manifest_escape(d: Path) -> str:
    f = d / "report.json"
    doc = json.loads(f.read_text())
    doc["runs"][0]["folder"] = "../../etc"
    f.write_text(json.dumps(doc))
    return "report.json"


def _mark(d: Path, state: str, reason: str = "") -> None:
    f = d / "status.json"
    doc = json.loads(f.read_text())
    doc.update(complete=False, state=state, reason=reason)
    f.write_text(json.dumps(doc))


def _damage_killed_while_writing(d: Path) -> tuple[str, ...]:
    # what a process killed mid-write (kill -9, power cut) leaves: the first status only
    _mark(d, "writing")
    return ("incomplete", "never finished", "--allow-incomplete")


def _damage_interrupted(d: Path) -> tuple[str, ...]:
    _mark(d, "interrupted", "interrupted (Ctrl-C) while writing")
    return ("incomplete", "interrupted", "--allow-incomplete")


def _damage_status_binary(d: Path) -> str:
    (d / "status.json").write_bytes(b"\x00\xff")
    return "status.json"


def _damage_status_foreign(d: Path) -> str:
    (d / "status.json").write_text('{"complete": "yes"}')
    return "status.json"


DAMAGES: list[Callable[[Path], str]] = [
    _damage_parquet_garbage,
    _damage_parquet_truncated,
    _damage_parquet_empty,
    _damage_parquet_foreign,
    _damage_parquet_missing_joint,
    _damage_parquet_text_column,
    _damage_result_json_binary,
    _damage_result_json_syntax,
    _damage_result_json_list,
    _damage_result_json_n,
    _damage_result_json_summary,
    _damage_result_json_missing,
    _damage_run_missing,
    _damage_run_half_written,
    _damage_manifest_syntax,
    _damage_manifest_binary,
    _damage_manifest_runs,
    _damage_manifest_escape,
    _damage_killed_while_writing,
    _damage_interrupted,
    _damage_status_binary,
    _damage_status_foreign,
]


@pytest.mark.parametrize("damage", DAMAGES, ids=[f.__name__[8:] for f in DAMAGES])
def test_damaged_result_folders(stored, tmp_path, damage):
    d = _copy(stored, tmp_path / "res")
    expected = damage(d)
    r = invoke("report", d, "--no-figures")
    one_clear_line(r, expected)


def test_an_incomplete_folder_reports_when_asked(stored, tmp_path):
    d = _copy(stored, tmp_path / "res")
    _damage_killed_while_writing(d)
    (d / "PD-stiff" / "result.json").unlink()  # the second run was never finished
    r = invoke("report", d, "--no-figures", "--allow-incomplete")
    assert r.exit_code == 0, r.stderr
    assert _stderr(r.stderr).startswith("warning: ") and "incomplete" in r.stderr
    page = (d / "report.html").read_text()
    assert "Incomplete results" in page and "PD-stiff" in page
    manifest = json.loads((d / "report.json").read_text())
    assert [r["label"] for r in manifest["runs"]] == ["PD"]  # the finished run only
    # the report of an incomplete folder does not make it complete
    assert json.loads((d / "status.json").read_text())["complete"] is False
    one_clear_line(invoke("report", d, "--no-figures"), "incomplete")


def test_a_complete_folder_records_it(stored):
    doc = json.loads((stored / "status.json").read_text())
    assert doc["complete"] is True and doc["state"] == "complete"
    assert sorted(doc["runs"]) == sorted(p.name for p in stored.iterdir() if p.is_dir())
    # written last: no file of the folder is newer
    newest = max(p.stat().st_mtime_ns for p in stored.rglob("*") if p.is_file())
    assert (stored / "status.json").stat().st_mtime_ns == newest


# --------------------------------------------------------------------------- interrupts


def test_ctrl_c_in_the_python_code_is_one_line(tmp_path, monkeypatch):
    from armbench.io import scenarios

    def boom(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(scenarios, "simulate", boom)
    r = invoke("run", _write(tmp_path, GOOD), "--out", tmp_path / "out")
    err = _stderr(r.stderr)
    assert r.exit_code == 130
    assert err.count("\n") == 1 and err.startswith("interrupted"), err
    assert "Traceback" not in err
    assert not (tmp_path / "out").exists()  # interrupted before anything was written


_DRIVER = textwrap.dedent(
    """
    import os, sys, time
    from armbench.report import figures
    from armbench import cli

    flag = sys.argv[1]
    real = figures._draw

    def slow(job):
        # a figure that takes long: the parent is interrupted while workers draw
        with open(os.path.join(flag, f"worker-{os.getpid()}"), "w") as f:
            f.write(str(os.getpid()))
        time.sleep(60)
        real(job)

    figures._draw = slow
    sys.argv = ["armbench", *sys.argv[2:]]
    cli.app()
    """
)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    # a zombie (ended, not yet reaped) is not running
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().split(")")[-1].split()[0] != "Z"
    except FileNotFoundError:
        return False


def test_ctrl_c_while_figures_are_drawn(tmp_path):
    """SIGINT to the whole process group (a terminal's Ctrl-C) while forked workers draw the
    figures: one line, exit 130, the workers ended, the folder marked incomplete."""
    flag = tmp_path / "flags"
    flag.mkdir()
    out = tmp_path / "out"
    script = tmp_path / "driver.py"
    script.write_text(_DRIVER)
    p = subprocess.Popen(
        [
            sys.executable,
            str(script),
            str(flag),
            "run",
            str(_write(tmp_path, GOOD)),
            "--out",
            str(out),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    try:
        deadline = time.monotonic() + 120
        while len(list(flag.iterdir())) < 2 and time.monotonic() < deadline:
            assert p.poll() is None, p.communicate()
            time.sleep(0.1)
        workers = [int(f.read_text()) for f in flag.iterdir()]
        assert len(workers) == 2
        os.killpg(p.pid, signal.SIGINT)
        stdout, stderr = p.communicate(timeout=60)
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
    stderr = _stderr(stderr)
    assert p.returncode == 130, stderr
    assert "Traceback" not in stderr and "OSError" not in stderr, stderr
    assert stderr.count("\n") == 1 and stderr.startswith("interrupted: "), stderr
    assert f"{out} is marked incomplete" in stderr
    time.sleep(0.5)
    assert not any(_alive(w) for w in workers)
    status = json.loads((out / "status.json").read_text())
    assert status["complete"] is False and "interrupted" in status["reason"]
    r = invoke("report", out, "--no-figures")
    one_clear_line(r, ("interrupted", "--allow-incomplete"))


_POOL_DRIVER = textwrap.dedent(
    """
    import os, sys, time
    from armbench.studies.base import worker_pool

    flag = sys.argv[1]

    def job(k):
        with open(os.path.join(flag, f"worker-{os.getpid()}"), "w") as f:
            f.write(str(os.getpid()))
        time.sleep(60)
        return k

    try:
        with worker_pool(2) as pool:
            pool.map(job, range(4), chunksize=1)
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        sys.exit(130)
    """
)


def test_ctrl_c_while_a_study_runs_in_workers(tmp_path):
    """The study pool (:func:`armbench.studies.base.worker_pool`): SIGINT to the process
    group while both workers run; the workers print nothing and are ended."""
    flag = tmp_path / "flags"
    flag.mkdir()
    script = tmp_path / "pool.py"
    script.write_text(_POOL_DRIVER)
    p = subprocess.Popen(
        [sys.executable, str(script), str(flag)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    try:
        deadline = time.monotonic() + 60
        while len(list(flag.iterdir())) < 2 and time.monotonic() < deadline:
            assert p.poll() is None, p.communicate()
            time.sleep(0.05)
        workers = [int(f.read_text()) for f in flag.iterdir()]
        os.killpg(p.pid, signal.SIGINT)
        _, stderr = p.communicate(timeout=30)
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
    assert p.returncode == 130 and stderr == "interrupted\n", stderr
    time.sleep(0.5)
    assert len(workers) == 2 and not any(_alive(w) for w in workers)


ONE_LINK = Path(__file__).resolve().parents[1] / "examples" / "pd-one-link.toml"


def _procs_under(folder: Path) -> list[int]:
    """Live processes whose command line names ``folder`` (the CLI and its forked pool
    workers, which share its command line)."""
    found = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit() or int(d.name) == os.getpid():
            continue
        try:
            cmd = (d / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
        except OSError:
            continue
        if str(folder) in cmd and _alive(int(d.name)):
            found.append(int(d.name))
    return found


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGKILL])
def test_a_batch_cli_ended_alone_takes_its_workers_with_it(tmp_path, sig):
    """SIGTERM or SIGKILL to the ``mc`` process alone (not its group) mid-batch: its pool
    workers end within seconds, stdout is released (a pipe reader sees EOF), SIGTERM
    prints one line and exits 143, and the same command resumes keeping the stored runs."""
    scen = tmp_path / "s.toml"
    scen.write_text(ONE_LINK.read_text().replace("duration = 2.0", "duration = 0.6"))
    out = tmp_path / "batch"
    cmd = [sys.executable, "-m", "armbench.cli", "mc", str(scen), "-n", "200", "-w", "2"]
    cmd += ["-o", str(out), "--no-report", "--json"]
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 120
        while not list((out / "parts").glob("runs-*.parquet")) and time.monotonic() < deadline:
            assert p.poll() is None, p.communicate()
            time.sleep(0.05)
        assert len(_procs_under(out)) >= 3  # the CLI and its two workers
        p.send_signal(sig)
        stdout, stderr = p.communicate(timeout=30)  # EOF on both pipes: nobody holds them
    finally:
        if p.poll() is None:
            p.kill()
    deadline = time.monotonic() + 5
    while _procs_under(out) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert _procs_under(out) == []
    if sig == signal.SIGTERM:
        err = _stderr(stderr)
        assert p.returncode == 128 + signal.SIGTERM, err
        assert err.count("\n") == 1 and err.startswith("interrupted (SIGTERM): "), err
        assert "kept" in err and "the same command resumes" in err and "Traceback" not in err
    else:
        assert p.returncode == -signal.SIGKILL
    import pyarrow.parquet as pq

    stored = sum(pq.read_metadata(f).num_rows for f in (out / "parts").glob("runs-*.parquet"))
    assert 0 < stored < 400
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    info = json.loads(r.stdout)
    assert info["runs"] == 400 and info["executed"] == 400 - stored


# --------------------------------------------------------------------------- batch inputs
# options of mc / sweep / tune and [uncertainty] tables; each is refused before any run

MASS = "--vary=robot.links[0].mass=+-10%"
BATCH_OPTION_CASES: list[tuple[str, list[str], str | tuple[str, ...]]] = [
    ("dask-port-text", ["mc", MASS, "--dask", "tcp://host:notaport"], ("--dask", "HOST:PORT")),
    ("dask-no-port", ["mc", MASS, "--dask", "garbage address"], ("--dask", "'garbage address'")),
    ("dask-port-range", ["mc", MASS, "--dask", "tcp://h:99999"], ("--dask", "65535")),
    ("space-no-equals", ["tune", "-c", "PD", "--space", "Kp"], ("--space", "PATH=RANGE", "'Kp'")),
    ("vary-seed", ["mc", "--vary", "seed=choice(1, 2)"], ("seed: set by the batch", "--seed")),
    ("sweep-seed", ["sweep", "--set", "seed=[1, 2]"], "seed: set by the batch"),
]


@pytest.mark.parametrize(
    ("args", "expected"),
    [c[1:] for c in BATCH_OPTION_CASES],
    ids=[c[0] for c in BATCH_OPTION_CASES],
)
def test_bad_batch_options(tmp_path, args, expected):
    path = _write(tmp_path, GOOD)
    r = invoke(args[0], path, *args[1:], "-w", "0", "-o", tmp_path / "never", "--no-report")
    one_clear_line(r, expected)
    assert not (tmp_path / "never").exists()


UNCERTAINTY_CASES: list[tuple[str, str, str | tuple[str, ...]]] = [
    ("uniform-nested", "{ uniform = [[1.0, 2.0]] }", ("mass", "uniform takes plain numbers")),
    ("choice-nested", "{ choice = [[1.0], [2.0]] }", ("mass", "choice takes plain numbers")),
    ("pct-array", "{ pct = [10] }", ("mass", "pct takes plain numbers", "{pct = 10}")),
    ("normal-table", "{ normal = [1.0, { a = 1 }] }", ("mass", "got a table")),
]


@pytest.mark.parametrize(
    ("dist", "expected"),
    [c[1:] for c in UNCERTAINTY_CASES],
    ids=[c[0] for c in UNCERTAINTY_CASES],
)
def test_bad_uncertainty_tables(tmp_path, dist, expected):
    path = _write(tmp_path, GOOD)
    unc = _write(tmp_path, f'[uncertainty]\n"robot.links[0].mass" = {dist}\n', "u.toml")
    r = invoke("mc", path, "--uncertainty", unc, "-w", "0", "-o", tmp_path / "never")
    one_clear_line(r, expected)
    assert not (tmp_path / "never").exists()


@pytest.fixture(scope="module")
def stored_batch(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("batch")
    path = _write(d, GOOD)
    r = invoke("mc", path, "-n", "2", "-w", "0", MASS, "-o", d / "b", "--no-report")
    assert r.exit_code == 0, r.stderr
    return d


def _parquet(path: Path, cols: dict) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    pq.write_table(pa.table(cols), path)


def _put(name: str, data: bytes | dict) -> Callable[[Path], None]:
    def damage(b: Path) -> None:
        if name == "parts":
            (b / "parts" / "runs-0001.parquet").write_bytes(data)  # type: ignore[arg-type]
        elif isinstance(data, dict):
            _parquet(b / name, data)
        else:
            (b / name).write_bytes(data)

    return damage


def _part(cols: dict) -> Callable[[Path], None]:
    return lambda b: _parquet(b / "parts" / "runs-0001.parquet", cols)


BATCH_DAMAGES: list[tuple[str, Callable[[Path], None], str | tuple[str, ...]]] = [
    ("runs-garbage", _put("runs.parquet", b"garbage\n"), ("runs.parquet", "damaged")),
    ("runs-empty", _put("runs.parquet", b""), ("runs.parquet", "0 bytes")),
    ("runs-foreign", _put("runs.parquet", {"a": [1]}), ("runs.parquet", "no column run_id")),
    ("part-garbage", _put("parts", b"junk\n"), ("runs-0001.parquet", "remove it")),
    ("part-foreign", _part({"a": [1]}), ("runs-0001.parquet", "no column run_id")),
    ("part-misfit", _part({"run_id": [1.5]}), ("damaged", "do not fit together")),
    ("manifest-syntax", _put("batch.json", b"{bad"), ("batch.json", "not valid JSON")),
    ("manifest-list", _put("batch.json", b"[1]"), ("batch.json", "holds list")),
    ("manifest-binary", _put("batch.json", b"\xff\xfe"), ("batch.json", "not valid JSON")),
]


@pytest.mark.parametrize(
    ("damage", "expected"), [c[1:] for c in BATCH_DAMAGES], ids=[c[0] for c in BATCH_DAMAGES]
)
def test_damaged_batch_folders(stored_batch, tmp_path, damage, expected):
    import shutil

    b = tmp_path / "b"
    shutil.copytree(stored_batch / "b", b)
    damage(b)
    path = stored_batch / "s.toml"
    one_clear_line(invoke("mc", path, "-n", "3", "-w", "0", MASS, "-o", b, "--no-report"), expected)


def test_damaged_batch_folders_refused_by_report(stored_batch, tmp_path):
    import shutil

    for name, damage, expected in BATCH_DAMAGES:
        if name.startswith(("runs", "manifest")):
            b = tmp_path / name
            shutil.copytree(stored_batch / "b", b)
            damage(b)
            one_clear_line(invoke("report", b, "--no-figures"), expected)


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        (b"[1, 2]\n", "trials.jsonl:1"),
        (b'{"trial": 0}\n', "trials.jsonl:1"),
        (b'{"trial": 0, "params": 3, "value": 1}\n', "trials.jsonl:1"),
        (b'{"trial": 0, "params": {"gains.Kp": 1.0}, "value": "x"}\n{}\n', "trials.jsonl:1"),
        (b"\xff\xfe\n", ("trials.jsonl", "not UTF-8")),
    ],
    ids=["list", "no-params", "params-number", "value-string", "binary"],
)
def test_damaged_trials_logs(tmp_path, text, expected):
    from armbench.batch.store import read_trials
    from armbench.util.errors import ValidationError

    (tmp_path / "trials.jsonl").write_bytes(text)
    with pytest.raises(ValidationError) as e:
        read_trials(tmp_path / "trials.jsonl")
    for w in (expected,) if isinstance(expected, str) else expected:
        assert w in str(e.value)
    assert "damaged" in str(e.value) and "\n" not in str(e.value)
    # a last line cut by a kill ends the log: that trial runs again
    (tmp_path / "trials.jsonl").write_text('{"trial": 0, "params": {}, "value": 1.0}\n{"tri')
    assert [r["trial"] for r in read_trials(tmp_path / "trials.jsonl")] == [0]


# --------------------------------------------------------------------------- long values
# a value quoted in an error is elided in the middle: the line keeps the field, the
# value's start and end, and stays short (a 1e6-entry vector made a 5 MB line)

HUGE = "[" + ", ".join(["1.5"] * 1_000_000) + "]"
LONG_CASES: list[tuple[str, str, tuple[str, ...]]] = [
    ("q0-1e6", sub("duration = 0.2", f"duration = 0.2\nq0 = {HUGE}"), ("q0: must be", "[1.5, ")),
    ("qd0-1e6", sub("duration = 0.2", f"duration = 0.2\nqd0 = {HUGE}"), ("qd0: must be",)),
]


@pytest.mark.parametrize(
    ("text", "expected"), [c[1:] for c in LONG_CASES], ids=[c[0] for c in LONG_CASES]
)
def test_long_values_are_elided_in_the_error_line(tmp_path, text, expected):
    path = _write(tmp_path, text)
    r = invoke("run", path, "--out", tmp_path / "never", "--no-figures")
    one_clear_line(r, (*expected, "characters left out", "1.5]"))
    assert len(_stderr(r.stderr)) < 1000
    r = invoke("run", path, "--json")
    assert r.exit_code == 1 and len(json.loads(r.stdout)["error"]) < 1000


def test_elide_keeps_the_start_and_the_end():
    from armbench.util.errors import ValidationError
    from armbench.util.text import elide

    assert elide("short") == "short"
    s = elide("a" * 1000 + "b" * 1000, 300)
    assert s.startswith("a" * 200) and s.endswith("b" * 100) and "1700 characters" in s
    e = ValidationError("q0", "got " + "x" * 10**6 + " end")
    assert str(e).startswith("q0: got x") and str(e).endswith("x end") and len(str(e)) < 800


# --------------------------------------------------------------------------- odd but fine


def test_html_in_names_is_escaped(tmp_path):
    text = sub('name = "bad-input-test"', 'name = "<script>alert(1)</script>"')
    text = sub('label = "PD"', 'label = "<b>PD</b> & co"', text)
    r = invoke("run", _write(tmp_path, text), "--out", tmp_path / "out", "--no-figures")
    assert r.exit_code == 0, r.stderr
    page = (tmp_path / "out" / "report.html").read_text()
    assert "<script>alert(1)</script>" not in page
    assert "&lt;script&gt;alert(1)&lt;/script&gt;" in page
    assert "<b>PD</b>" not in page and "&lt;b&gt;PD&lt;/b&gt; &amp; co" in page


@pytest.mark.parametrize("label", ["../../escape", "/etc/passwd", "a/b\\c", "..", "~root", "."])
def test_path_like_labels_stay_inside_the_output_folder(tmp_path, label):
    text = sub('label = "PD"', f"label = {json.dumps(label)}")
    out = tmp_path / "deep" / "out"
    r = invoke("run", _write(tmp_path, text), "--out", out, "--no-figures")
    assert r.exit_code == 0, r.stderr
    written = {p.resolve() for p in tmp_path.rglob("*")} - {
        (tmp_path / "s.toml").resolve(),
        (tmp_path / "deep").resolve(),
    }
    assert all(out.resolve() in (p, *p.parents) for p in written), written
    manifest = json.loads((out / "report.json").read_text())
    assert manifest["runs"][0]["label"] == label  # the label itself is kept as written
    r = invoke("report", out, "--no-figures")
    assert r.exit_code == 0, r.stderr


def test_a_path_like_name_stays_inside_the_default_folder(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    text = sub('name = "bad-input-test"', 'name = "../../../tmp/evil"')
    r = invoke("run", _write(tmp_path, text), "--no-figures")
    assert r.exit_code == 0, r.stderr
    made = [p for p in (tmp_path / "armbench-results").iterdir()]
    assert len(made) == 1 and "evil" in made[0].name and ".." not in made[0].name


def test_unicode_names_and_labels_are_fine(tmp_path):
    text = sub('label = "PD"', 'label = "PD – Kp 100 µ"')
    r = invoke("run", _write(tmp_path, text), "--out", tmp_path / "out", "--no-figures")
    assert r.exit_code == 0, r.stderr
    assert "PD – Kp 100 µ" in (tmp_path / "out" / "report.html").read_text()


# --------------------------------------------------------------------------- safety


def test_control_characters_in_labels_are_printed_escaped(tmp_path):
    text = sub('label = "PD"', 'label = "PD\\u001b[31m red\\u0007"')
    r = invoke("run", _write(tmp_path, text), "--out", tmp_path / "out", "--no-figures")
    assert r.exit_code == 0, r.stderr
    assert "\x1b" not in r.stdout and "\x07" not in r.stdout
    assert "PD\\x1b[31m red\\x07" in r.stdout
    r = invoke(
        "mc", _write(tmp_path, text), "-n", "1", "-w", "0", "-o", tmp_path / "b", "--no-report"
    )
    assert r.exit_code == 0, r.stderr
    assert "\x1b" not in r.stdout and "\\x1b" in r.stdout


def test_copy_data_reads_only_inside_the_folder(tmp_path):
    good = _write(tmp_path, GOOD)
    out, other = tmp_path / "out", tmp_path / "other"
    assert invoke("run", good, "--out", out, "--no-figures").exit_code == 0
    assert invoke("run", good, "--out", other, "--no-figures").exit_code == 0
    mf = json.loads((out / "report.json").read_text())
    mf["runs"][0]["folder"] = "../other/PD"  # a crafted report.json
    (out / "report.json").write_text(json.dumps(mf))
    (out / "status.json").unlink()
    r = invoke("report", out, "--copy-data", "--out", tmp_path / "copy", "--no-figures")
    one_clear_line(r, ("report.json", "../other/PD", "outside"))
    assert not (tmp_path / "copy" / "PD").exists()


def test_a_symlink_planted_in_the_output_folder_is_refused(tmp_path):
    good = _write(tmp_path, GOOD)
    out, elsewhere = tmp_path / "out", tmp_path / "elsewhere"
    assert invoke("run", good, "--out", out, "--no-figures").exit_code == 0
    elsewhere.mkdir()
    import shutil

    shutil.rmtree(out / "PD")
    (out / "PD").symlink_to(elsewhere)
    r = invoke("run", good, "--out", out, "--no-figures")
    one_clear_line(r, (str(out / "PD"), "symbolic link"))
    assert list(elsewhere.iterdir()) == []
    b = tmp_path / "b"
    assert invoke("mc", good, "-n", "1", "-w", "0", "-o", b, "--no-report").exit_code == 0
    shutil.rmtree(b / "parts")
    (b / "parts").symlink_to(elsewhere)
    r = invoke("mc", good, "-n", "2", "-w", "0", "-o", b, "--no-report")
    one_clear_line(r, (str(b / "parts"), "symbolic link"))
    assert list(elsewhere.iterdir()) == []


def test_the_pyarrow_floor_excludes_the_vulnerable_release():
    import tomllib

    from packaging.specifiers import SpecifierSet

    doc = tomllib.loads((Path(__file__).resolve().parents[1] / "pyproject.toml").read_text())
    spec = next(d for d in doc["project"]["dependencies"] if d.startswith("pyarrow"))
    allowed = SpecifierSet(spec.removeprefix("pyarrow"))
    assert "14.0.0" not in allowed and "14.0.1" in allowed


def test_the_docs_say_what_a_dask_scheduler_is_trusted_with():
    text = (Path(__file__).resolve().parents[1] / "docs" / "batch.md").read_text()
    assert "pickles" in text and "only to a scheduler you control" in text
    assert "loopback" in text


# --------------------------------------------------------------------------- Python API


def _scenario(**changes):
    from armbench.control.pd import PD
    from armbench.model import robots
    from armbench.motion.trajectory import Constant
    from armbench.sim.simulate import Scenario

    kw = dict(
        robot=robots.load("planar-2link"),
        controller=PD(Kp=100.0, Kd=20.0),
        reference=Constant([0.1, 0.2]),
        duration=0.2,
    )
    kw.update(changes)
    return Scenario(**kw)


def test_a_gain_of_the_wrong_length_is_refused_when_the_scenario_is_built():
    from armbench.control.pd import PD
    from armbench.util.errors import ValidationError

    with pytest.raises(ValidationError) as e:
        _scenario(controller=PD(Kp=[1.0, 2.0, 3.0], Kd=1.0))
    assert e.value.field == "controller.Kp" and "2 entries" in str(e.value)


def test_the_memory_estimate_bounds_what_a_run_holds():
    """Oracle: tracemalloc's peak of real runs (numpy reports its allocations to it). The
    estimate covers the simulation and the saving of its result (an Arrow copy that
    tracemalloc does not see): at least the simulation's peak, and not so far above it
    that sane runs are refused."""
    import tracemalloc

    from armbench.sim.simulate import simulate

    for sc in (
        _scenario(duration=5.0),
        _scenario(robot=_one_link(), reference=_const(1), duration=5.0),
    ):
        simulate(sc.replace(duration=0.01))  # compiled and warmed outside the measurement
        tracemalloc.start()
        try:
            res = simulate(sc)
            _, peak = tracemalloc.get_traced_memory()
        finally:
            tracemalloc.stop()
        assert res.t.size == sc.n_samples + 1
        est = sc.memory_estimate()
        assert 1.5 * peak <= est <= 3.0 * peak, (peak, est)


def _one_link():
    from armbench.model import robots

    return robots.load("one-link")


def _const(n: int):
    from armbench.motion.trajectory import Constant

    return Constant([0.1] * n)


def test_a_run_over_the_memory_limit_is_refused_with_the_figure_and_the_limit(monkeypatch):
    from armbench.sim.simulate import MEMORY_ENV, check_memory, simulate
    from armbench.util.errors import ValidationError

    sc = _scenario(duration=10.0)  # about 10 MiB
    need = sc.memory_estimate()
    with pytest.raises(ValidationError) as e:
        simulate(sc, max_memory=need // 2)
    assert e.value.field == "duration"
    assert "MiB" in str(e.value) and "limit" in str(e.value) and MEMORY_ENV in str(e.value)
    assert check_memory(sc, max_memory=need) == need  # at the limit: accepted
    monkeypatch.setenv(MEMORY_ENV, "1M")
    with pytest.raises(ValidationError, match="over the limit of 1.0 MiB"):
        check_memory(sc)
    monkeypatch.setenv(MEMORY_ENV, "lots")
    with pytest.raises(ValidationError, match=f"{MEMORY_ENV}: must be a size"):
        check_memory(sc)


@pytest.mark.parametrize(
    ("text", "value"),
    [
        ("8G", 8 * 2**30),
        ("512M", 512 * 2**20),
        ("1.5GiB", int(1.5 * 2**30)),
        ("2e9", 2e9),
        ("64k", 64 * 1024),
    ],
)
def test_memory_sizes_read_as_written(text, value):
    from armbench.sim.simulate import parse_bytes

    assert parse_bytes(text) == int(value)


def test_the_limit_can_be_raised_from_the_cli_environment(tmp_path):
    path = _write(tmp_path, GOOD)
    r = invoke(
        "run", path, "--out", tmp_path / "a", "--no-figures", env={"ARMBENCH_MAX_MEMORY": "100k"}
    )
    one_clear_line(r, ("duration", "over the limit of 100.0 KiB"))
    r = invoke(
        "run", path, "--out", tmp_path / "b", "--no-figures", env={"ARMBENCH_MAX_MEMORY": "1G"}
    )
    assert r.exit_code == 0, r.stderr


def test_json_mode_gives_the_same_message(tmp_path):
    r = invoke("run", _write(tmp_path, sub("Kp = 100.0", 'Kp = "100"')), "--json")
    assert r.exit_code == 1
    err = json.loads(r.stdout)["error"]
    assert err.startswith("controllers[0].gains.Kp: must be a number or a list of numbers")
