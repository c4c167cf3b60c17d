"""Batches without silent wrong answers: option values read by their declared type, inputs
that used to be accepted (or crashed) refused, errors that name the right thing, and a
study's ``--out`` checked before the study runs.

Each case runs the real command line (typer's CliRunner, or a real process where the old
behaviour was a crash) or the real API, and asserts the exit code or the ValidationError,
the field or key path exactly (the text between ``error:`` and the next ``: ``), and the
allowed values in the message. Cases marked "docs" are what a user would type after
reading docs/cli.md, docs/scorbot-study.md, docs/stanford-study.md and
docs/scenario-files.md.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path
from types import SimpleNamespace

import pytest
from typer.testing import CliRunner

import armbench.studies as st
from armbench.cli import main as cli
from armbench.io.scenarios import load_document, load_file
from armbench.io.toml import read_document
from armbench.model import robots
from armbench.studies.base import parse_options
from armbench.util.errors import ValidationError

runner = CliRunner()

GOOD = """\
name = "options-test"
duration = 0.2
[robot]
name = "one-link"
[reference]
kind = "quintic"
q0 = [0.0]
qf = [0.4]
T = 0.1
[[controllers]]
name = "pd"
label = "PD"
[controllers.gains]
Kp = 100.0
Kd = 20.0
"""


def invoke(*args: object):
    return runner.invoke(cli.app, [str(a) for a in args])


def error_line(r) -> tuple[str, str]:
    """(field, message) of the one ``error: FIELD: MESSAGE`` line of a refused command:
    exit 1, no traceback, nothing else on stderr but a first compile's note."""
    lines = [ln for ln in r.stderr.splitlines() if not ln.startswith("note:")]
    assert r.exit_code == 1, (r.exit_code, r.stderr, r.stdout)
    assert len(lines) == 1 and lines[0].startswith("error: "), r.stderr
    assert "Traceback" not in r.stderr and "unexpected" not in r.stderr, r.stderr
    field, _, message = lines[0][len("error: ") :].partition(": ")
    return field, message


def write(tmp_path: Path, text: str, name: str = "s.toml") -> Path:
    p = tmp_path / name
    p.write_text(textwrap.dedent(text))
    return p


def sub(old: str, new: str, text: str = GOOD) -> str:
    assert old in text, old
    return text.replace(old, new, 1)


def api_error(fn, *args, **kwargs) -> tuple[str, str]:
    with pytest.raises(ValidationError) as e:
        fn(*args, **kwargs)
    return e.value.field, str(e.value)[len(e.value.field) + 2 :]


# --------------------------------------------------------------------------- -O typed

# (study, -O texts, field, words of the message): refused before the study runs
OPTION_CASES = [
    # the audit's: a bare word was read as a sequence of letters ("unknown 'P'")
    ("scorbot", ["controllers=PID"], "--option controllers",
     ("must be an array of strings, got 'PID' (a string)", 'controllers=["name"]')),
    # a number given as text was passed on as text
    ("planar-2link", ['duration="5"'], "--option duration",
     ("must be a number, got '5' (a string)",)),
    ("planar-2link", ["figures=1"], "--option figures",
     ("must be true or false, got 1 (an integer)",)),
    ("planar-2link", ["q0=[0.1]"], "--option q0", ("must be an array of 2 numbers",)),
    ("planar-2link", ["duration=nan"], "--option duration", ("must be finite, got nan",)),
    ("planar-2link", ["dur=1"], "--option dur",
     ("study 'planar-2link' has no option 'dur'", "its options: duration, Ts, disturbance")),
    ("scorbot", ["plants=2.5"], "--option plants", ("must be an integer, got 2.5 (a float)",)),
    ("scorbot", ["plants=0"], "--option plants", ("must be an integer >= 1, got 0",)),
    ("planar-2link", ['controllers=["pd-ct", 3]'], "--option controllers",
     ("must be an array of strings",)),
    # docs: cli.md's example value of gains; the SCORBOT study's allowed ones are listed
    ("scorbot", ['gains="paper"'], "--option gains",
     ("must be 'tuned' or 'published', got 'paper'",)),
    # docs: a list typed as on a shell, a yes for a flag, a unit after a number
    ("planar-2link", ["controllers=pd-ct,pid-ct"], "--option controllers",
     ("must be an array of strings, got 'pd-ct,pid-ct'",)),
    ("textbook", ["figures=yes"], "--option figures", ("must be true or false, got 'yes'",)),
    ("textbook", ["Ts=1ms"], "--option Ts", ("must be a number, got '1ms' (a string)",)),
    ("stanford", ["cases=grasp"], "--option cases", ("must be an array of strings",)),
]  # fmt: skip


@pytest.mark.parametrize(
    ("study", "options", "field", "words"),
    OPTION_CASES,
    ids=[f"{c[0]}-{c[1][0].split('=')[0]}-{i}" for i, c in enumerate(OPTION_CASES)],
)
def test_study_options_are_read_by_their_declared_type(tmp_path, study, options, field, words):
    args = [a for o in options for a in ("-O", o)]
    r = invoke("study", study, *args, "--out", tmp_path / "never", "--no-figures")
    got_field, message = error_line(r)
    assert got_field == field, r.stderr
    for w in words:
        assert w in message, message
    assert not (tmp_path / "never").exists()  # refused before the output folder was made


def test_flags_a_study_does_not_declare_are_refused_naming_the_flag(tmp_path):
    r = invoke("study", "textbook", "--plants", "3", "--out", tmp_path / "never")
    assert error_line(r) == ("--plants", "study 'textbook' has no option 'plants'")
    r = invoke("study", "textbook", "--retune", "--out", tmp_path / "never")
    assert error_line(r) == ("--retune", "study 'textbook' has no option 'retune'")
    assert not (tmp_path / "never").exists()


def _options(study: str, *items: str) -> dict:
    return parse_options(list(items), st.REGISTRY.get(study).run, study)


def test_option_values_of_the_documented_commands():
    """docs/cli.md, scorbot-study.md and stanford-study.md as typed: each value has the
    type the study declares (a string stays a string, a list of names is a list)."""
    assert _options("planar-2link", "duration=5.0") == {"duration": 5.0}
    got = _options("planar-2link", "duration=5")  # an integer where a number is due
    assert got == {"duration": 5.0} and type(got["duration"]) is float
    assert _options("scorbot", "plant=ideal", "sensing=ideal") == {
        "plant": "ideal",
        "sensing": "ideal",
    }
    five = '["PID", "Fuzzy", "Fuzzy+G", "MPC+G", "Computed torque"]'
    assert _options("scorbot", f"controllers={five}") == {
        "controllers": ("PID", "Fuzzy", "Fuzzy+G", "MPC+G", "Computed torque")
    }
    assert _options("stanford", 'cases=["grasp"]') == {"cases": ("grasp",)}
    assert _options("stanford", 'figure_dir="out/figures"') == {"figure_dir": "out/figures"}
    # a string option takes the text as it is, even where it reads as another TOML type
    assert _options("stanford", "figure_dir=2024") == {"figure_dir": "2024"}
    assert _options("planar-2link", "q0=[0.1, -0.2]") == {"q0": (0.1, -0.2)}
    assert _options("scorbot", "workers=2", "retune=false") == {"workers": 2, "retune": False}


def test_a_registry_that_declares_nothing_passes_values_as_given():
    """Without a run signature the TOML value is passed on, a non-TOML text as a string
    (the protocol of tests/test_cli.py's fake registry)."""
    assert parse_options(["duration=2.5", "tag=x y", "n=3"]) == {
        "duration": 2.5,
        "tag": "x y",
        "n": 3,
    }
    assert api_error(parse_options, ["=1"]) == (
        "--option",
        "must be KEY=VALUE with KEY a name, got '=1'",
    )


def test_a_typed_option_reaches_the_study(tmp_path):
    """-O values, once typed, run the study as the API would: the same table."""
    out = tmp_path / "real"
    r = invoke(
        "study", "planar-2link", "-O", "duration=0.05", "-O", 'controllers=["pd-ct"]',
        "--out", out, "--no-figures", "--json",
    )  # fmt: skip
    assert r.exit_code == 0, r.output
    d = json.loads(r.stdout)
    direct = st.run("planar-2link", duration=0.05, controllers=["pd-ct"])
    assert d["runs"] == ["pd-ct"] == list(direct.results)
    got, want = d["tables"][0]["rows"][0], direct.tables[0]["rows"][0]
    assert got[0] == want[0] == "pd-ct"
    assert got[1:] == pytest.approx(want[1:], rel=1e-12, abs=0)


# --------------------------------------------------------------------------- scenario values

# (change to GOOD, key path, words): refused when the file is loaded, before any run
SCENARIO_CASES = [
    # numpy's generators take no negative seed: the run failed with "unexpected ValueError"
    (("duration = 0.2", "duration = 0.2\nseed = -1"), "seed",
     ("must be an integer >= 0 (the sensor-noise seed), got -1",)),
    # docs: scenario-files.md says "integer"
    (("duration = 0.2", "duration = 0.2\nseed = 1.5"), "seed",
     ("must be an integer >= 0 (the sensor-noise seed), got 1.5 (a float)",)),
    (("duration = 0.2", "duration = 0.2\nseed = true"), "seed",
     ("must be an integer >= 0", "got True (a boolean)")),
    # a boolean (or text) where a contact point's numbers are due was read as 1.0
    (("[[controllers]]", "[environment]\npoint = [true, 0.0, 0.0]\n[[controllers]]"),
     "environment.point", ("must be a number or an array of numbers, got [True, 0.0, 0.0]",)),
    (("[[controllers]]", '[environment]\nnormal = ["0", "0", "1"]\n[[controllers]]'),
     "environment.normal", ("must be a number or an array of numbers",)),
    # a preset of another arm was accepted, then failed in the run ("needs 1 or 1 Fs/Fc
    # ratios, got 3")
    (("[robot]", '[plant]\npreset = "scorbot-er-v-plus/realistic"\n[robot]'), "plant.preset",
     ("'scorbot-er-v-plus/realistic' is a plant of the arm 'scorbot-er-v-plus', not of "
      "'one-link' (1 joint)", "'one-link' has no preset")),
    # a per-joint list longer than the arm: refused at load (was: when each run started)
    (("[robot]", "[plant]\nstribeck = [[1.5, 1.5, 1.5], 0.02]\n[robot]"), "plant.stribeck",
     ("needs 1 or 1 Fs/Fc ratios, got 3",)),
]  # fmt: skip


@pytest.mark.parametrize(
    ("change", "field", "words"),
    SCENARIO_CASES,
    ids=["seed-negative", "seed-float", "seed-bool", "point-bool", "normal-text",
         "preset-other-arm", "stribeck-length"],
)  # fmt: skip
def test_scenario_values_refused_at_load(tmp_path, change, field, words):
    r = invoke("run", write(tmp_path, sub(*change)), "--out", tmp_path / "never")
    got_field, message = error_line(r)
    assert got_field == field, r.stderr
    for w in words:
        assert w in message, message
    assert not (tmp_path / "never").exists()


def test_a_preset_on_its_own_arm_is_still_taken(tmp_path):
    """The check is by the arm the file names, so a perturbed plant of that arm keeps its
    preset: the stiffness per joint of the SCORBOT's realistic settings."""
    from armbench.model.robots.scorbot import STIFFNESS

    text = """\
    duration = 0.1
    [robot]
    name = "scorbot-er-v-plus"
    perturbation = { mass = 1.1 }
    [plant]
    preset = "scorbot-er-v-plus/realistic"
    [reference]
    kind = "constant"
    q = [0.0, 0.5, -0.5]
    [[controllers]]
    name = "pid"
    gains = { Kp = 10.0, Kd = 1.0, Ki = 0.0 }
    """
    sset = load_file(write(tmp_path, text))
    plant = sset.scenarios[0].plant
    assert [d.stiffness for d in plant.drivetrain] == list(STIFFNESS)
    assert sset.scenarios[0].robot.name == "scorbot-er-v-plus (perturbed)"


def test_check_preset_names_the_arms(tmp_path):
    one = robots.load("one-link")
    field, msg = api_error(robots.check_preset, "scorbot-er-v-plus/realistic", one)
    assert field == "plant.preset"
    assert msg == (
        "'scorbot-er-v-plus/realistic' is a plant of the arm 'scorbot-er-v-plus', not of "
        "'one-link' (1 joint): a preset holds the measured joints of the arm it names "
        "('one-link' has no preset)"
    )
    robots.check_preset(None, one)  # no preset: nothing to check
    robots.check_preset("scorbot-er-v-plus/realistic", robots.load("scorbot-er-v-plus"))


def test_percentages_take_numbers_not_booleans():
    """An uncertainty's percentage (armbench.batch.uncertainty) is a number: a boolean
    is refused naming the key path and the form to write, never read as 1 %."""
    from armbench.batch.uncertainty import Uncertainty

    path = "robot.links[0].mass"
    assert api_error(Uncertainty.parse, {path: {"pct": True}}) == (
        path,
        "pct takes plain numbers, got bool True; write {pct = 10}",
    )
    field, msg = api_error(Uncertainty.parse, [f"{path}=+-true%"])
    assert field == path and msg.startswith("not a distribution: '+-true%'; write '+-10%'")
    field, msg = api_error(Uncertainty.parse, {path: True})
    assert field == path and msg.startswith("not a distribution: True")
    # and a boolean of the scenario is no nominal for a percentage
    doc = load_document(_toml(GOOD)).doc
    field, msg = api_error(Uncertainty.parse({"sensors.quantize": "+-10%"}).bind, doc)
    assert (field, msg) == ("sensors.quantize", "must name a number, it holds True")


def _toml(text: str) -> dict:
    import tomllib

    return tomllib.loads(text)


# --------------------------------------------------------------------------- whose error


def test_an_uncertainty_files_errors_name_that_file(tmp_path):
    """They were called "scenario"; the file's own name is the field now, the scenario's
    errors still say scenario."""
    good = write(tmp_path, GOOD)
    bad = write(tmp_path, '[uncertainty]\n"robot.links[0].mass = "+-10%"\n', "u.toml")
    args = ("-n", "1", "-w", "0", "--no-report")
    r = invoke("mc", good, "--uncertainty", bad, *args, "-o", tmp_path / "mc")
    field, msg = error_line(r)
    assert field == str(bad) and msg.startswith("not valid TOML: "), r.stderr
    assert "scenario" not in r.stderr
    missing = tmp_path / "nothere.toml"
    r = invoke("mc", good, "--uncertainty", missing, *args, "-o", tmp_path / "mc")
    assert error_line(r) == (str(missing), "no such file")
    (tmp_path / "list.json").write_text("[1, 2]")
    assert api_error(read_document, tmp_path / "list.json") == (
        str(tmp_path / "list.json"),
        "must hold a table at the top level",
    )
    # the scenario loader names its own role
    assert api_error(load_file, missing) == ("scenario", f"no such file: {missing}")


URDF_TWO = """\
<?xml version="1.0"?>
<robot name="two">
  <link name="base_link"/>
  <link name="a">
    <inertial><mass value="1"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial>
  </link>
  <link name="b">
    <inertial><mass value="1"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial>
  </link>
  <joint name="j1" type="revolute">
    <parent link="base_link"/><child link="a"/>
    <axis xyz="0 0 1"/><limit lower="{lower}" upper="{upper}" velocity="5" effort="50"/>
  </joint>
  <joint name="j2" type="revolute">
    <parent link="a"/><child link="b"/><origin xyz="1 0 0"/>
    <axis xyz="0 0 1"/><limit lower="-3" upper="3" velocity="5" effort="50"/>
  </joint>
{extra}</robot>
"""

JOINT = """\
  <joint name="{name}" type="revolute">
    <parent link="{parent}"/><child link="{child}"/>
    <axis xyz="0 0 1"/><limit lower="-1" upper="1" velocity="5" effort="50"/>
  </joint>
"""
LINK = '  <link name="{name}"><inertial><mass value="1"/>' + (
    '<inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>\n'
)


def urdf(lower: str = "-3", upper: str = "3", extra: str = "") -> str:
    return URDF_TWO.format(lower=lower, upper=upper, extra=extra)


# (URDF text, the message after "robot.urdf: arm.urdf: ")
URDF_CASES = [
    # inverted limits were read as "no limits"
    (urdf("1.5", "-1.5"), "<limit> of joint 'j1': lower = 1.5, upper = -1.5; need lower < "
     "upper (lower = upper = 0 reads as no limits)"),
    (urdf("0.5", "0.5"), "<limit> of joint 'j1': lower = 0.5, upper = 0.5; need lower < "
     "upper (lower = upper = 0 reads as no limits)"),
    # a pure cycle: Pinocchio said "No root link found"
    (urdf(extra=JOINT.format(name="back", parent="b", child="base_link")),
     "kinematic loop: the joints 'j1', 'j2', 'back' close a loop through the links "
     "base_link -> a -> b -> base_link; a URDF arm is a tree: remove one of these joints"),
    # a cycle apart from the arm: Pinocchio left it out without a word
    (urdf(extra=LINK.format(name="c") + LINK.format(name="d")
          + JOINT.format(name="cd", parent="c", child="d")
          + JOINT.format(name="dc", parent="d", child="c")),
     "kinematic loop: the joints 'cd', 'dc' close a loop through the links c -> d -> c; a "
     "URDF arm is a tree: remove one of these joints"),
    # two arms meeting in one link
    (urdf(extra=LINK.format(name="other") + JOINT.format(name="o", parent="other", child="b")),
     "link 'b' is the child of two joints, 'j2' and 'o': a link hangs on one joint"),
    (urdf(extra=JOINT.format(name="x", parent="b", child="zz")),
     "joint 'x' names the child link 'zz', which the file does not define"),
    (urdf(extra=LINK.format(name="loose")),
     "the links 'base_link', 'loose' are each the child of no joint: a URDF arm is one tree "
     "(one root link)"),
]  # fmt: skip


@pytest.mark.parametrize(
    ("text", "expected"),
    URDF_CASES,
    ids=["inverted-limits", "zero-range", "cycle-no-root", "cycle-apart", "two-parents",
         "missing-link", "two-roots"],
)  # fmt: skip
def test_urdf_trees_and_limits(tmp_path, text, expected):
    (tmp_path / "arm.urdf").write_text(text)
    scenario = write(tmp_path, sub('name = "one-link"', 'urdf = "arm.urdf"').replace(
        "q0 = [0.0]\nqf = [0.4]", "q0 = [0.0, 0.0]\nqf = [0.4, 0.4]"))  # fmt: skip
    r = invoke("run", scenario, "--out", tmp_path / "never")
    assert error_line(r) == ("robot.urdf", f"{tmp_path / 'arm.urdf'}: {expected}")
    assert not (tmp_path / "never").exists()


def test_a_urdf_loop_that_crashed_the_parser_is_named(tmp_path):
    """A link closing a loop back onto the chain (b -> a) made Pinocchio's parser crash
    the process (SIGSEGV): a real process shows the one line instead."""
    path = tmp_path / "loop.urdf"
    path.write_text(urdf(extra=JOINT.format(name="close", parent="b", child="a")))
    code = (
        "import sys\nfrom armbench.model import robots\n"
        "try:\n    robots.from_urdf(sys.argv[1])\n"
        "except Exception as e:\n    print(type(e).__name__, e.field, str(e), sep='|')\n"
    )
    p = subprocess.run(
        [sys.executable, "-c", code, str(path)], capture_output=True, text=True, timeout=120
    )
    assert p.returncode == 0, (p.returncode, p.stderr)
    assert p.stdout.strip() == (
        f"ValidationError|urdf|urdf: {path}: kinematic loop: the joints 'j2', 'close' close "
        "a loop through the links a -> b -> a; a URDF arm is a tree: remove one of these joints"
    )


def test_urdf_without_limit_values_and_actuator_counts(tmp_path):
    """lower = upper = 0 is URDF's "no limits" (both attributes absent): still unlimited;
    an actuator list of another length than the joints names the count."""
    import math

    path = tmp_path / "arm.urdf"
    path.write_text(urdf("0", "0"))
    arm = robots.from_urdf(path)
    assert (arm.links[0].q_min, arm.links[0].q_max) == (-math.inf, math.inf)
    assert (arm.links[1].q_min, arm.links[1].q_max) == (-3.0, 3.0)
    for acts in ([], [None], [None] * 3):
        assert api_error(robots.from_urdf, path, actuators=acts) == (
            "actuators",
            f"need one entry per joint (2), got {len(acts)}",
        )
    actuator = (
        "{ gear_ratio = 10.0, motor = { Kt = 0.1, Ke = 0.1, R = 1.0, L = 1e-3, Jm = 1e-5, "
        "Bm = 0.0, V_max = 24.0, I_max = 3.0 } }"
    )
    text = sub('name = "one-link"', f'urdf = "arm.urdf"\nactuators = [{actuator}]').replace(
        "q0 = [0.0]\nqf = [0.4]", "q0 = [0.0, 0.0]\nqf = [0.4, 0.4]"
    )
    r = invoke("run", write(tmp_path, text), "--out", tmp_path / "never")
    assert error_line(r) == ("robot.actuators", "need one entry per joint (2), got 1")


# --------------------------------------------------------------------------- --out first


class CountingStudies:
    """A studies registry that counts its runs: a refused --out must leave it at 0."""

    def __init__(self, results):
        self.results, self.calls = results, 0

    def names(self):
        return ["fake"]

    def run(self, name, **options):
        self.calls += 1
        return SimpleNamespace(name=name, title="fake", results=self.results, tables=[])


@pytest.fixture(scope="module")
def one_result(tmp_path_factory):
    from armbench.io.scenarios import simulate_all

    d = tmp_path_factory.mktemp("one")
    return simulate_all(load_file(write(d, GOOD)))


@pytest.fixture
def fake(monkeypatch, one_result):
    f = CountingStudies(one_result)
    monkeypatch.setattr(cli, "_studies", lambda: f)
    return f


def test_a_complete_result_is_not_overwritten_unless_asked(tmp_path, fake):
    out = tmp_path / "done"
    assert invoke("study", "fake", "--out", out, "--no-figures").exit_code == 0
    assert fake.calls == 1
    status = json.loads((out / "status.json").read_text())
    r = invoke("study", "fake", "--out", out, "--no-figures")
    assert error_line(r) == (
        "--out",
        f"{out} holds a complete result (written {status['updated']}): add --overwrite to "
        "replace it, or choose another folder",
    )
    assert fake.calls == 1  # refused before the study ran
    r = invoke("study", "fake", "--out", out, "--no-figures", "--overwrite")
    assert r.exit_code == 0 and fake.calls == 2, r.stderr
    # run's rerun into its own folder replaces it, as it always has
    r = invoke("run", write(tmp_path, GOOD), "--out", out, "--no-figures")
    assert r.exit_code == 0 and (out / "PD" / "timeseries.parquet").is_file(), r.stderr


def test_out_refused_before_the_study_runs(tmp_path, fake):
    planted = tmp_path / "planted"
    planted.mkdir()
    (planted / "report.html").symlink_to(tmp_path / "elsewhere.html")
    r = invoke("study", "fake", "--out", planted, "--no-figures")
    assert error_line(r) == (
        "--out",
        f"{planted / 'report.html'} is a symbolic link (to {tmp_path / 'elsewhere.html'}): "
        "refusing to write through it; remove it or choose another folder",
    )
    batch = tmp_path / "batch"
    batch.mkdir()
    (batch / "batch.json").write_text("{}")
    r = invoke("study", "fake", "--out", batch, "--no-figures", "--overwrite")
    assert error_line(r) == (
        "--out",
        f"{batch} is a batch folder (mc, sweep, tune): choose another folder",
    )
    (tmp_path / "afile").write_text("x")
    r = invoke("study", "fake", "--out", tmp_path / "afile" / "sub")
    assert error_line(r) == ("--out", f"{tmp_path / 'afile' / 'sub'} lies under "
                                      f"{tmp_path / 'afile'}, a file, not a folder")  # fmt: skip
    assert fake.calls == 0
    # an interrupted result is no complete one: written again without --overwrite
    half = tmp_path / "half"
    half.mkdir()
    (half / "status.json").write_text(json.dumps({"complete": False, "state": "interrupted"}))
    assert invoke("study", "fake", "--out", half, "--no-figures").exit_code == 0
    assert fake.calls == 1 and json.loads((half / "status.json").read_text())["complete"]


def _unwritable(tmp_path: Path) -> Path:
    """A folder this process cannot create (a read-only parent; as root, which may write
    anywhere on a disk, a folder of /sys)."""
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    for parent in (ro, Path("/sys")):
        try:
            (parent / "armbench-probe").mkdir()
        except OSError:
            return parent / "out"
        (parent / "armbench-probe").rmdir()
    pytest.skip("no folder here refuses this process")


def test_an_unwritable_out_is_refused_naming_it(tmp_path, fake):
    target = _unwritable(tmp_path)
    try:
        r = invoke("study", "fake", "--out", target, "--no-figures")
        field, message = error_line(r)
        assert field == "--out" and message.startswith(f"cannot write into {target}: "), message
        assert fake.calls == 0
    finally:
        os.chmod(tmp_path / "ro", 0o700)


@pytest.mark.parametrize("command", ["mc", "sweep"])
def test_a_negative_batch_seed_is_refused_naming_it(tmp_path, command):
    # numpy's seed sequences take no negative entropy: it was "unexpected ValueError"
    extra = ["--set", "controllers[0].gains.Kp=[100, 200]"] if command == "sweep" else []
    r = invoke(command, write(tmp_path, GOOD), "-n", 2, "--seed", -1, *extra,
               "-o", tmp_path / "b", "--no-report")  # fmt: skip
    assert error_line(r) == ("seed", "must be an integer >= 0, got -1")
    assert not (tmp_path / "b").exists()


def test_a_huge_plant_count_is_refused_before_the_study_runs(tmp_path):
    r = invoke("study", "scorbot", "--plants", 100_000_000, "-o", tmp_path / "s")
    field, message = error_line(r)
    assert field == "--plants" and message.startswith("100000000 runs, over the limit")
    assert "ARMBENCH_MAX_RUNS" in message and not (tmp_path / "s").exists()
