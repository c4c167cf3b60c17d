"""A new user's first hour (issue 14): what the command line says about itself, tables
that never cut a number, listings that start without importing the engine, bringing
one's own arm (URDF with branches, URDF export that an engine can use alone), and the
first-run compile notice.

The command line is run as a user runs it (the installed ``armbench`` in a subprocess),
and its content is checked: non-empty plain descriptions, no docstring markup, no
number cut by an ellipsis."""

from __future__ import annotations

import importlib.metadata
import json
import re
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
from rich.console import Console
from typer.testing import CliRunner

from armbench import control as C
from armbench.cli import main as cli
from armbench.model import robots
from armbench.util.errors import ValidationError
from armbench.util.text import plain, summary

MARKUP = re.compile(r"``|:[a-z]+:`|\*\*|(?<![\w.])`\w")
ELLIPSIS = ("…", "...")


def armbench(*args: str) -> subprocess.CompletedProcess[str]:
    exe = Path(sys.executable).with_name("armbench")
    cmd = [str(exe)] if exe.is_file() else [sys.executable, "-m", "armbench.cli"]
    return subprocess.run(
        [*cmd, *args],
        capture_output=True,
        text=True,
        timeout=120,
        env={"COLUMNS": "80", "PATH": "/usr/bin:/bin", "HOME": str(Path.home())},
    )


def assert_plain_line(text: str, what: str) -> None:
    assert text.strip(), f"{what}: empty description"
    assert not MARKUP.search(text), f"{what}: docstring markup in {text!r}"
    assert not any(e in text for e in ELLIPSIS), f"{what}: cut in {text!r}"
    assert "\n" not in text, f"{what}: not one line"
    assert text.rstrip()[-1] in ".)!?", f"{what}: does not end on a sentence: {text!r}"


# --------------------------------------------------------------------------- the three commands


def test_help_lists_every_command_and_says_where_to_start() -> None:
    r = armbench("--help")
    assert r.returncode == 0, r.stderr
    for cmd in ("robots", "controllers", "run", "study", "report"):
        assert re.search(rf"^\W*{cmd}\b", r.stdout, re.M), cmd
    assert "examples/pd-one-link.toml" in r.stdout and "--json" in r.stdout
    assert "…" not in r.stdout


def test_study_json_describes_every_study() -> None:
    import armbench.studies as st

    r = armbench("study", "--json")
    assert r.returncode == 0, r.stderr
    rows = json.loads(r.stdout)
    assert [x["name"] for x in rows] == st.names()
    for x in rows:
        assert_plain_line(x["summary"], f"study {x['name']}")
        # the summary is the start of the study's own docstring, markup removed
        doc = " ".join(plain(st.describe(x["name"])).split())
        assert doc.startswith(x["summary"])


def test_controllers_json_describes_every_controller() -> None:
    r = armbench("controllers", "--json")
    assert r.returncode == 0, r.stderr
    rows = json.loads(r.stdout)
    assert [x["name"] for x in rows] == C.names()
    for x in rows:
        assert_plain_line(x["summary"], f"controller {x['name']}")
        cls = C.get(x["name"])
        # the listing reads the catalog without importing; it must say what the class is
        assert x["class"] == cls.__name__ and x["module"] == cls.__module__
        assert x["output"] == " or ".join(cls.outputs)


@pytest.mark.parametrize("name", C.names())
def test_every_parameter_has_a_type_unit_column_default_and_description(name: str) -> None:
    import dataclasses

    d = C.describe(name)
    cls = C.get(name)
    init = [f.name for f in dataclasses.fields(cls) if f.init]
    assert [p["name"] for p in d["parameters"]] == init
    for p in d["parameters"]:
        assert p["type"] and p["type"] != "any", (name, p)
        assert p["description"] and not MARKUP.search(p["description"]), (name, p)
        assert "unit" in p
        if not p["required"]:
            f = next(f for f in dataclasses.fields(cls) if f.name == p["name"])
            assert p["default"] == f.default or f.default is dataclasses.MISSING
    assert not MARKUP.search(d["doc"]) and not MARKUP.search(d["module_doc"])


def test_controller_detail_on_the_terminal_shows_the_parameter_table() -> None:
    r = armbench("controllers", "pid")
    assert r.returncode == 0, r.stderr
    for word in ("Kp", "u/rad", "derivative filter time constant", "required", "0.001"):
        assert word in r.stdout, word
    assert not MARKUP.search(r.stdout) and "…" not in r.stdout


def test_json_and_quiet_before_or_after_the_command() -> None:
    before, after = armbench("--json", "robots"), armbench("robots", "--json")
    assert before.returncode == after.returncode == 0
    assert json.loads(before.stdout) == json.loads(after.stdout)
    assert armbench("--quiet", "controllers").stdout == ""


def test_listings_import_no_engine() -> None:
    """--help, robots and controllers load neither numba nor Pinocchio: that import is
    what made them take 2 s of CPU (the figures are in docs/cli.md)."""
    code = (
        "import sys\n"
        "from typer.testing import CliRunner\n"
        "from armbench import cli\n"
        "for args in (['--help'], ['robots'], ['controllers'], ['robots', '--json']):\n"
        "    assert CliRunner().invoke(cli.app, args).exit_code == 0, args\n"
        "print(sorted(m for m in ('numba', 'pinocchio', 'scipy', 'pyarrow') if m in sys.modules))"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "[]"


def test_robot_catalog_matches_the_built_arms() -> None:
    for row in robots.catalog():
        rb = robots.load(row["name"])
        assert row["n"] == rb.n
        assert row["joints"] == "".join("R" if t == "revolute" else "P" for t in rb.joint_types)
        assert row["motors"] == rb.has_motors
        assert row["summary"] == " ".join(rb.doc.strip().split("\n\n")[0].split())


# --------------------------------------------------------------------------- tables


def _render(width: int, fn, *args, **kw) -> str:
    con = Console(width=width, record=True, file=open("/dev/null", "w"), color_system=None)  # noqa: SIM115
    fn(con, *args, **kw)
    return con.export_text()


def test_a_wide_table_never_cuts_a_number() -> None:
    """The SCORBOT study's layout (a label and several numeric columns, tiny values
    beside the paper's): at 80 columns every number is printed whole."""
    values = [9.129e-05, 0.03151, 1.234567e-7, 123456.0, -0.0004567, float("inf")]
    tb = {
        "title": "Table 6: RMS, RSD and IA per joint, ours beside the paper's",
        "columns": ["controller", *[f"RMS joint {j} [rad] (paper)" for j in range(6)]],
        "rows": [[f"controller-{k}", *np.roll(values, k).tolist()] for k in range(4)],
        "best": [None, *["min"] * 6],
    }
    for width in (40, 80, 200):
        text = _render(width, cli._print_table, tb)
        assert "…" not in text
        for row in tb["rows"]:
            for v in row[1:]:
                assert cli._fmt(v) in text, (width, v)
        assert all(len(line) <= width for line in text.splitlines())


def test_robot_detail_at_80_columns_keeps_every_number() -> None:
    r = armbench("robots", "puma560")
    assert r.returncode == 0, r.stderr
    assert "…" not in r.stdout
    d = robots.describe(robots.load("puma560"))
    for lk in d["links"]:
        for v in (lk["mass_kg"], lk["qd_max"], lk["tau_max"], lk["Fv"], *lk["q_range"]):
            assert cli._fmt(v) in r.stdout, v
        assert cli._fmt(lk["actuator"]["gear_ratio"]) in r.stdout


def test_summary_ends_on_a_sentence_not_mid_formula() -> None:
    assert summary("Per-joint PID, ``u = Kp e`` (see :meth:`~a.b.P`).\n\nMore.") == (
        "Per-joint PID, u = Kp e (see P)."
    )
    assert summary("As in Eq. 8.4, a law. Then more.") == "As in Eq. 8.4, a law."
    assert (
        plain(":func:`armbench.model.robots.load` and **x**::")
        == "armbench.model.robots.load and x:"
    )


# --------------------------------------------------------------------------- their own arm


def _erd(relpath: str) -> Path:
    try:
        dist = importlib.metadata.distribution("example-robot-data")
    except importlib.metadata.PackageNotFoundError:
        pytest.skip("example-robot-data is not installed")
    p = Path(str(dist.locate_file(f"cmeel.prefix/share/example-robot-data/robots/{relpath}")))
    if not p.is_file():
        pytest.skip(f"{relpath} not in example-robot-data")
    return p


def test_panda_with_its_fingers_locked(tmp_path: Path) -> None:
    """The error names the way out; fixed_joints gives the same arm as a URDF whose
    finger joints were made fixed by hand (the URDF parser's own welding)."""
    path = _erd("panda_description/urdf/panda.urdf")
    fingers = ["panda_finger_joint1", "panda_finger_joint2"]
    with pytest.raises(ValidationError, match=re.escape(f"fixed_joints={fingers!r}")):
        robots.from_urdf(path)
    arm = robots.from_urdf(path, fixed_joints=fingers)
    text = path.read_text()
    for j in fingers:
        start = text.index(f'<joint name="{j}"')
        end = text.index("</joint>", start)
        text = (
            text[:start] + text[start:end].replace('type="prismatic"', 'type="fixed"') + text[end:]
        )
    welded = tmp_path / "welded.urdf"
    welded.write_text(text)
    ref = robots.from_urdf(welded)
    assert arm.n == ref.n == 7
    rng = np.random.default_rng(3)
    for _ in range(5):
        q, qd = rng.uniform(-1, 1, 7), rng.uniform(-1, 1, 7)
        np.testing.assert_allclose(arm.mass_matrix(q), ref.mass_matrix(q), atol=1e-12)
        np.testing.assert_allclose(arm.gravity(q), ref.gravity(q), atol=1e-12)
        np.testing.assert_allclose(arm.coriolis(q, qd), ref.coriolis(q, qd), atol=1e-12)
        np.testing.assert_allclose(arm.fk(q), ref.fk(q), atol=1e-12)
    with pytest.raises(ValidationError, match="fixed_joints: no movable joint 'nope'"):
        robots.from_urdf(path, fixed_joints=["nope"])


def test_panda_from_a_scenario_file(tmp_path: Path) -> None:
    from armbench.io.scenarios import load_file

    path = _erd("panda_description/urdf/panda.urdf")
    f = tmp_path / "panda.toml"
    f.write_text(
        f'name = "panda"\nduration = 0.01\n[robot]\nurdf = "{path}"\n'
        'fixed_joints = ["panda_finger_joint1", "panda_finger_joint2"]\n'
        '[reference]\nkind = "step"\nq0 = [0, 0, 0, -1.5, 0, 1.5, 0]\n'
        "qf = [0.1, 0, 0, -1.5, 0, 1.5, 0]\n"
        '[[controllers]]\nname = "pd"\n[controllers.gains]\nKp = 100.0\nKd = 10.0\n'
    )
    sset = load_file(f)
    assert sset.scenarios[0].robot.n == 7
    assert sset.doc["robot"]["fixed_joints"] == ["panda_finger_joint1", "panda_finger_joint2"]


def test_urdf_export_carries_world_damping_rotor_and_gravity(tmp_path: Path) -> None:
    """What an engine reading the file alone gets: a fixed base, the whole joint damping
    (Fv + N^2 Bm, read back by Pinocchio's parser), and in the armbench: elements the
    rotor inertia and gravity; MuJoCo given the file plus those armatures has armbench's
    mass matrix with the rotors, M(q) + diag(N^2 Jm)."""
    import pinocchio as pin

    robot = robots.load("scorbot-er-v-plus")
    path = tmp_path / "scorbot.urdf"
    robots.to_urdf(robot, path)
    root = ET.parse(path).getroot()
    ns = {"armbench": "https://github.com/armbench/armbench/urdf"}
    assert root.find("link[@name='world']") is not None
    wj = root.find("joint[@name='world_joint']")
    assert wj is not None and wj.get("type") == "fixed"
    assert wj.find("parent").get("link") == "world"
    g = root.find("armbench:gravity", ns)
    np.testing.assert_allclose([float(x) for x in g.get("xyz").split()], robot.gravity_acc)
    armature = np.array(
        [
            float(j.find("armbench:rotor", ns).get("armature"))
            for j in root.iter("joint")
            if j.find("armbench:rotor", ns) is not None
        ]
    )
    np.testing.assert_allclose(armature, robot.reflected_inertia, rtol=1e-15)

    m = pin.buildModelFromUrdf(str(path))
    rotor_damping = np.array([a.reflected_damping for a in robot.actuators])
    assert np.all(rotor_damping > 0)
    np.testing.assert_allclose(m.damping, np.asarray(robot.Fv) + rotor_damping, rtol=1e-12)
    back = robots.from_urdf(path)  # armbench reads its own friction back, not the sum
    np.testing.assert_allclose(back.Fv, robot.Fv, rtol=1e-15)

    mujoco = pytest.importorskip("mujoco")
    mm = mujoco.MjModel.from_xml_path(str(path))
    mm.dof_armature[:] = armature
    md = mujoco.MjData(mm)
    q = np.array([0.3, -0.4, 0.9])
    md.qpos[:] = q
    mujoco.mj_forward(mm, md)
    M = np.zeros((mm.nv, mm.nv))
    if hasattr(md, "qM"):  # MuJoCo 3: mj_fullM(m, dst, qM); MuJoCo 4: mj_fullM(m, d, dst)
        mujoco.mj_fullM(mm, M, md.qM)
    else:
        mujoco.mj_fullM(mm, md, M)
    np.testing.assert_allclose(
        M, robot.mass_matrix(q) + np.diag(robot.reflected_inertia), atol=1e-10
    )


# --------------------------------------------------------------------------- first run


def test_compile_notice_says_what_compiles_once() -> None:
    numba = pytest.importorskip("numba")
    from armbench.util.jit import compile_notices

    @numba.njit(cache=False)
    def twice(x):
        return 2.0 * x

    lines: list[str] = []
    with compile_notices(lines.append) as info:
        assert twice(1.5) == 3.0
    assert len(lines) == 2 and "twice" in lines[0] and "first run" in lines[0]
    assert lines[1].startswith("compiled 1 kernel(s) in ")
    assert info["kernels"] == [
        f"{__name__}.test_compile_notice_says_what_compiles_once.<locals>.twice"
    ]
    lines.clear()
    with compile_notices(lines.append) as info:  # compiled already: silent
        assert twice(2.0) == 4.0
    assert lines == [] and info["kernels"] == []


def test_compile_notice_times_the_compilation_not_the_run() -> None:
    numba = pytest.importorskip("numba")
    import time

    from armbench.util.jit import compile_notices

    @numba.njit(cache=False)
    def poly(x):
        s = 0.0
        for i in range(10):
            s += (x + i) ** 3 - 2.0 * x * i
        return s

    lines: list[str] = []
    with compile_notices(lines.append) as info:
        t0 = time.perf_counter()
        poly(1.0)  # the first call compiles
        first = time.perf_counter() - t0
        time.sleep(1.0)  # the rest of a run: not compile time
    assert 0.9 * first - 0.005 <= info["seconds"] <= first
    assert lines[-1] == f"compiled 1 kernel(s) in {info['seconds']:.1f} s"


def test_cli_runner_sees_the_same_json_as_the_process() -> None:
    r = CliRunner().invoke(cli.app, ["controllers", "--json"])
    assert r.exit_code == 0
    assert json.loads(r.stdout) == json.loads(armbench("controllers", "--json").stdout)


def test_the_readme_test_steps_are_the_ci_steps() -> None:
    """The README's step 2 installs what .ci/run installs (Debian's chromium for the
    browser tests) and runs the same test line; without Chromium the browser tests warn
    with the command that fixes it."""
    root = Path(__file__).resolve().parents[1]
    readme = (root / "README.md").read_text()
    ci = (root / ".ci" / "run").read_text()
    step2 = readme[readme.index("# 2. ") : readme.index("```", readme.index("# 2. "))]
    assert re.search(r"apt-get install -y chromium", step2)
    assert re.search(r"apt-get install .*chromium", ci)
    test_line = next(ln.strip() for ln in step2.splitlines() if "pytest" in ln)
    assert test_line in ci
    browser = (root / "tests" / "test_report_browser.py").read_text()
    assert "SKIPPED" in browser and "apt-get install -y chromium" in browser
