"""An outside package of plugins, installed for real, and the two ways to name plugin
modules without installing anything: a scenario file's top-level ``plugins`` and the
command line's ``--plugin MODULE``.

tests/plugin_pkg is the package (``armbench-example-plugin``: a sliding-mode controller,
a disturbance event, an arm and a study, one module each, with entry points in its
``pyproject.toml``). pip builds and installs it into a fresh virtual environment made
here (``python -m venv``, which sees this interpreter's packages through a ``.pth`` file);
its build backend is the package's own few lines, so nothing is fetched. Then, as a user
would: ``armbench run`` through the entry points alone, through ``plugins`` alone (the
package importable, not installed) and through ``--plugin``; ``armbench mc`` on two local
workers and on dask; ``armbench study``; a batch worker started afresh (spawned, or
dask's), which imports the plugins before its first run. The sliding-mode law is checked
against its written-out equation and its compiled path against its Python path.

The pytest process never imports the package (its controller would then be registered
here, beside the built-ins other tests count): everything that uses it runs in a
subprocess.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
import textwrap
import tomllib
from dataclasses import dataclass
from pathlib import Path

import pytest
from typer.testing import CliRunner

import armbench
from armbench.cli.main import app
from armbench.io import scenarios as sf
from armbench.util.errors import ValidationError

SRC = Path(armbench.__file__).resolve().parents[1]
PKG = Path(__file__).resolve().parent / "plugin_pkg"
MODULES = [
    "armbench_example_plugin.pendulum",
    "armbench_example_plugin.disturbance",
    "armbench_example_plugin.sliding_mode",
]


@dataclass(frozen=True)
class Python:
    """An interpreter and the environment it runs armbench in."""

    exe: str
    env: dict[str, str]

    def run(self, *args: str, cwd: Path, check: bool = True) -> subprocess.CompletedProcess:
        out = subprocess.run(
            [self.exe, *args], capture_output=True, text=True, timeout=600, env=self.env, cwd=cwd
        )
        if check:
            assert out.returncode == 0, out.stdout + out.stderr
        return out

    def cli(self, *args: str, cwd: Path, check: bool = True) -> subprocess.CompletedProcess:
        return self.run("-m", "armbench.cli", *args, cwd=cwd, check=check)

    def script(self, code: str, cwd: Path) -> str:
        return self.run("-c", textwrap.dedent(code), cwd=cwd).stdout


def _env(*path: Path) -> dict[str, str]:
    return {**os.environ, "PYTHONPATH": os.pathsep.join(str(p) for p in (SRC, *path))}


@pytest.fixture(scope="session")
def pkg(tmp_path_factory) -> Path:
    """A copy of tests/plugin_pkg (pip builds in the tree it installs from: the copy keeps
    the source tree as it is), with a copy of its scenario without the ``plugins`` key."""
    dst = tmp_path_factory.mktemp("plugin") / "armbench-example-plugin"
    shutil.copytree(PKG, dst, ignore=shutil.ignore_patterns("__pycache__"))
    text = (dst / "sliding-mode.toml").read_text()
    bare = re.sub(r"^plugins = \[.*?\]\n", "", text, count=1, flags=re.M | re.S)
    assert "plugins" not in tomllib.loads(bare) and tomllib.loads(text)["plugins"] == MODULES
    (dst / "no-key.toml").write_text(bare)
    return dst


@pytest.fixture(scope="session")
def installed(pkg, tmp_path_factory) -> Python:
    """A fresh virtual environment with the package installed into it by pip."""
    import site

    venv = tmp_path_factory.mktemp("venv") / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True)
    exe = str(venv / "bin" / "python")
    purelib = subprocess.run(
        [exe, "-c", "import sysconfig; print(sysconfig.get_path('purelib'))"],
        capture_output=True, text=True, check=True,
    ).stdout.strip()  # fmt: skip
    # this interpreter's packages (numpy, pinocchio, pip...), after the venv's own
    dirs = [*site.getsitepackages(), site.getusersitepackages()]
    lines = [f"import site; site.addsitedir({d!r})" for d in dirs if os.path.isdir(d)]
    Path(purelib, "_armbench_test_parent.pth").write_text("\n".join(lines) + "\n")
    py = Python(exe, _env())
    out = py.run(
        "-m", "pip", "install", "--no-deps", "--no-index", "--no-build-isolation",
        "--disable-pip-version-check", "-q", str(pkg), cwd=pkg.parent,
    )  # fmt: skip
    assert Path(purelib, "armbench_example_plugin", "sliding_mode.py").is_file(), out.stderr
    return py


@pytest.fixture(scope="session")
def importable(pkg) -> Python:
    """This interpreter with the package on the path but not installed: no entry points."""
    return Python(sys.executable, _env(pkg))


# --------------------------------------------------------------------------- installed


def test_pip_installs_the_package_and_its_entry_points_are_found(installed, pkg):
    info = json.loads(
        installed.script(
            """
            import json
            from importlib.metadata import distribution

            import armbench.control as C, armbench.model.robots as R, armbench.studies as S
            from armbench.sim import events

            d = distribution("armbench-example-plugin")
            law = C.get("sliding-mode")
            print(json.dumps({
                "groups": sorted({ep.group for ep in d.entry_points}),
                "file": __import__(law.__module__).__file__,
                "names": [C.names(), R.names(), S.names(), list(events.kinds())],
            }))
            """,
            pkg.parent,
        )
    )
    assert info["groups"] == [
        "armbench.controllers", "armbench.events", "armbench.robots", "armbench.studies",
    ]  # fmt: skip
    assert "site-packages" in info["file"]  # the installed copy, not the source
    controllers, arms, studies, events = info["names"]
    assert "sliding-mode" in controllers and "pendulum" in arms
    assert "sliding-vs-pd" in studies and "torque_sine" in events
    rows = json.loads(installed.cli("controllers", "--json", cwd=pkg.parent).stdout)
    row = next(r for r in rows if r["name"] == "sliding-mode")
    assert row["module"] == "armbench_example_plugin.sliding_mode"
    assert row["summary"].startswith("Sliding-mode control with a boundary layer")
    rows = json.loads(installed.cli("robots", "--json", cwd=pkg.parent).stdout)
    assert {"name": "pendulum", "n": 1, "joints": "R"}.items() <= rows[-1].items()


def test_run_finds_the_plugins_through_their_entry_points(installed, pkg, tmp_path):
    out = installed.cli(
        "run", str(pkg / "no-key.toml"), "-o", str(tmp_path / "r"), "--no-figures", "--json",
        cwd=tmp_path,
    )  # fmt: skip
    info = json.loads(out.stdout)
    assert list(info["runs"]) == ["sliding mode", "PD"]
    stats = info["runs"]["sliding mode"]["controller_stats"]
    assert 0.0 <= stats["in_layer_fraction"][0] <= 1.0
    assert "plugins" not in tomllib.loads(Path(info["resolved"]).read_text())


def test_mc_on_two_local_workers(installed, pkg, tmp_path):
    out = installed.cli(
        "mc", str(pkg / "sliding-mode.toml"), "-n", "4", "--workers", "2",
        "--vary", "robot.links[0].mass=+-20%", "-o", str(tmp_path / "mc"), "--no-report",
        "--json", cwd=tmp_path,
    )  # fmt: skip
    info = json.loads(out.stdout)
    assert info["runs"] == 8 and info["executed"] == 8 and info["failures"] == 0
    assert set(info["summary"]) == {"sliding mode", "PD"}


def test_study_of_the_package(installed, pkg, tmp_path):
    rows = json.loads(installed.cli("study", "--json", cwd=tmp_path).stdout)
    row = next(r for r in rows if r["name"] == "sliding-vs-pd")
    assert row["summary"].startswith("Study sliding-vs-pd: the sliding-mode law against PD")
    args = ["study", "sliding-vs-pd", "--short", "-o", str(tmp_path / "s"), "--no-figures"]
    info = json.loads(installed.cli(*args, "--json", cwd=tmp_path).stdout)
    assert info["runs"] == ["sliding mode", "PD"] and Path(info["report"]).is_file()


CHECK = """
import dataclasses, json, sys
from pathlib import Path

import numpy as np

import armbench as ab
from armbench.cli.main import app
from armbench.io.scenarios import load_file
from armbench.sim import loop

file, out = sys.argv[1], Path(sys.argv[2])

# `armbench run` itself (the typer app, in this process), the kernels it builds recorded
built = []
kernel = loop.compiled_kernel
loop.compiled_kernel = lambda fn: (built.append(fn.py_func.__qualname__), kernel(fn))[1]
app(["run", file, "-o", str(out), "--no-figures", "-q"], standalone_mode=False)
stored = ab.load_result(out / "sliding-mode")

# the stored run again, from the resolved file it wrote (which carries `plugins`)
sc = load_file(out / "scenario.resolved.toml").scenarios[0]
law = sc.controller
assert type(law).__name__ == "SlidingMode", type(law)


@dataclasses.dataclass(frozen=True, eq=False)
class PythonSlidingMode(type(law)):
    # the same law without its compiled step: the simulator calls `step` every sample
    def compiled_step(self, state):
        return None


kw = {f.name: getattr(law, f.name) for f in dataclasses.fields(law) if f.init}
python = {
    "compiled=False": ab.simulate(sc, compiled=False),
    "subclass": ab.simulate(sc.replace(controller=PythonSlidingMode(**kw))),
}
diff = {
    name: max(float(np.max(np.abs(getattr(stored, a) - getattr(res, a))))
              for a in ("q", "qd", "command"))
    for name, res in python.items()
}
stats = [stored.controller_stats] + [r.controller_stats for r in python.values()]

# the law written out, at every sample of the stored run (ideal sensors: the controller
# saw q_meas and the true velocity)
e = stored.q_ref - stored.q_meas
s = (stored.qd_ref - stored.qd) + law.lam * e
u = law.Kd * s + law.K * np.tanh(s / law.phi)
logged = float(np.max(np.abs(stored.command - u)))

# one step at random inputs, against the same equation
rng = np.random.default_rng(0)
ctx = ab.control.SimContext(
    n=3, Ts=law.Ts, q0=np.zeros(3), qd0=np.zeros(3), t=np.zeros(2),
    ref_q=np.zeros((2, 3)), ref_qd=np.zeros((2, 3)), ref_qdd=np.zeros((2, 3)),
)
law3 = type(law)(lam=[10.0, 20.0, 30.0], Kd=[1.0, 2.0, 3.0], K=[0.5, 1.0, 1.5], phi=0.1)
st = law3.init_state(ctx)
worst = 0.0
for k in range(20):
    q, qd, rq, rqd = rng.normal(size=(4, 3)) * 0.1
    y = ab.control.Measurement(q, qd, np.zeros(3))
    r = ab.control.Reference(rq, rqd, np.zeros(3), k)
    s3 = (rqd - qd) + law3.lam * (rq - q)
    want = law3.Kd * s3 + law3.K * np.tanh(s3 / law3.phi)
    worst = max(worst, float(np.max(np.abs(law3.step(st, 0.0, y, r) - want))))
counted = law3.stats(st)["in_layer_fraction"]

print(json.dumps({"built": built, "diff": diff, "stats": stats, "logged": logged,
                  "step": worst, "counted": counted}))
"""


def test_the_compiled_path_is_the_python_path_and_the_law_as_written(installed, pkg, tmp_path):
    """``armbench run`` with ``plugins`` runs the sliding-mode law compiled (its kernel is
    the one the loop is built around); the stored run equals the Python path's, both by
    ``compiled=False`` and by a subclass without a compiled step, to 1e-12; the commands
    are the law's equation at every sample; the counters the kernel keeps are the stats
    of both paths."""
    out = installed.run(
        "-c", CHECK, str(pkg / "sliding-mode.toml"), str(tmp_path / "r"), cwd=tmp_path
    )
    info = json.loads(out.stdout.strip().splitlines()[-1])
    # the whole-run kernels the loop ran: the plugin's step compiled in, and PD's
    assert sorted(set(info["built"])) == ["pd_step", "sliding_mode_step"], info["built"]
    for name, d in info["diff"].items():
        assert d <= 1e-12, (name, d)
    print("compiled vs Python path, max |difference| of q, qd, u:", info["diff"])
    assert info["stats"][0] == info["stats"][1] == info["stats"][2]
    assert 0.0 < info["stats"][0]["in_layer_fraction"][0] < 1.0
    assert info["logged"] <= 1e-12 and info["step"] <= 1e-12
    assert all(0.0 <= c <= 1.0 for c in info["counted"])


def test_the_controller_contract_holds_for_the_plugin_law(installed, tmp_path):
    """tests/test_controller_contract.py, run where the package is installed, finds the
    plugin's law through its entry point and checks it like a built-in: on every arm, its
    compiled kernel called directly against its Python step, copy, equality, closed loop."""
    contract = Path(__file__).resolve().parent / "test_controller_contract.py"
    out = installed.run(
        "-m", "pytest", str(contract), "-q", "-p", "no:cacheprovider", "-o", "addopts=",
        "-k", "sliding-mode", "-rs", cwd=tmp_path, check=False,
    )  # fmt: skip
    assert out.returncode == 0, out.stdout + out.stderr
    passed = int(re.search(r"(\d+) passed", out.stdout).group(1))  # type: ignore[union-attr]
    # test_contract on every built-in arm and the compiled-step check on three
    from armbench.model import robots

    assert passed >= len(robots.names()) + 3, out.stdout
    print(out.stdout.strip().splitlines()[-1])


# --------------------------------------------------------------------------- not installed


def test_the_plugins_key_names_modules_to_import_first(importable, pkg, tmp_path):
    """Without an installed package only the file's ``plugins`` (or ``--plugin``) make
    its names known; the resolved file a run writes carries them, and runs again."""
    out = importable.cli("run", str(pkg / "no-key.toml"), "-o", str(tmp_path / "x"),
                         cwd=tmp_path, check=False)  # fmt: skip
    assert out.returncode == 1
    assert out.stderr.strip().startswith("error: robot.name: unknown robot 'pendulum'")

    runs = {}
    for key, args in {
        "plugins": [str(pkg / "sliding-mode.toml")],
        "--plugin after": [str(pkg / "no-key.toml"), *(f"--plugin={m}" for m in MODULES)],
        "--plugin before": [str(pkg / "no-key.toml")],
    }.items():
        before = [f"--plugin={m}" for m in MODULES] if key == "--plugin before" else []
        target = tmp_path / key.replace(" ", "-")
        done = importable.cli(*before, "run", *args, "-o", str(target), "--no-figures",
                              "--json", cwd=tmp_path)  # fmt: skip
        info = json.loads(done.stdout)
        resolved = tomllib.loads(Path(info["resolved"]).read_text())
        assert resolved["plugins"] == MODULES, key
        runs[key] = info["runs"]["sliding mode"]["metrics"]["rms"]
    stored = tmp_path / "plugins" / "scenario.resolved.toml"
    done = importable.cli("run", str(stored), "-o", str(tmp_path / "again"), "--no-figures",
                          "--json", cwd=tmp_path)  # fmt: skip
    again = json.loads(done.stdout)
    runs["again"] = again["runs"]["sliding mode"]["metrics"]["rms"]
    assert len({json.dumps(v) for v in runs.values()}) == 1, runs


PARENT = """
import pickle, sys
from armbench.batch.run import Job, Plan, load_scenario_doc
from armbench.util import plugins

for m in sys.argv[2:]:
    plugins.require(m)
doc, base = load_scenario_doc(sys.argv[1])
plan = Plan(doc, 1, base)
print(list(plan.plugins))
sys.stdout.flush()
pickle.dump((plan, Job(0, 0, 0, seed=1)), sys.stdout.buffer)
"""

WORKER = """
import pickle, sys
plan, job = pickle.load(sys.stdin.buffer)  # a worker's task: plain data
assert not [m for m in sys.modules if m.startswith("armbench_example_plugin")]
from armbench.batch.run import execute
try:
    row, _ = execute(plan, job)
except Exception as e:
    print("raised", type(e).__name__, e)
else:
    print(row["status"], row["controller"], row["message"])
"""


@pytest.mark.parametrize("how", ["plugins key", "--plugin"])
def test_a_worker_started_afresh_imports_the_plugins_before_its_run(importable, pkg, how):
    """What a spawned pool worker or a dask worker receives: the Plan (the resolved
    document and the plugin modules) and the Job, pickled, nothing imported. ``execute``
    imports the plugins first."""
    args = [str(pkg / "sliding-mode.toml")] if how == "plugins key" else [
        str(pkg / "no-key.toml"), *MODULES
    ]  # fmt: skip
    parent = subprocess.run(
        [sys.executable, "-c", PARENT, *args], capture_output=True, env=importable.env,
        timeout=600, check=True,
    )  # fmt: skip
    listed, _, task = parent.stdout.partition(b"\n")
    # the file's own plugins travel in its document, --plugin ones in the Plan
    want = [] if how == "plugins key" else MODULES
    assert json.loads(listed.decode().replace("'", '"')) == want
    worker = subprocess.run(
        [sys.executable, "-c", WORKER], input=task, capture_output=True, env=importable.env,
        timeout=600,
    )  # fmt: skip
    assert worker.stdout.decode().split() == ["ok", "sliding", "mode"], worker.stderr
    # a worker that cannot import them says so, naming the module, before any run
    bare = subprocess.run(
        [sys.executable, "-c", WORKER], input=task, capture_output=True, env=_env(),
        timeout=600,
    )  # fmt: skip
    said = bare.stdout.decode().strip()
    assert said.startswith(
        "raised ValidationError plugins[0]: cannot import plugin module "
        "'armbench_example_plugin.pendulum': ModuleNotFoundError"
    ), said


def test_mc_on_dask_workers_with_plugin_options(importable, pkg, tmp_path):
    """dask's workers are spawned: they know the plugins only from the batch's Plan."""
    pytest.importorskip("distributed")
    out = importable.cli(
        "mc", str(pkg / "no-key.toml"), "-n", "2", "--dask", "local", "--workers", "1",
        *(f"--plugin={m}" for m in MODULES), "-o", str(tmp_path / "mc"), "--no-report",
        "--json", cwd=tmp_path,
    )  # fmt: skip
    info = json.loads(out.stdout)
    assert info["runs"] == 4 and info["failures"] == 0, info


# --------------------------------------------------------------------------- refusals


def _doc(plugins: object) -> dict:
    return {
        "plugins": plugins,
        "duration": 0.1,
        "robot": {"name": "one-link"},
        "reference": {"kind": "constant", "q": [0.0]},
        "controllers": [{"name": "pd", "gains": {"Kp": 10.0, "Kd": 1.0}}],
    }


@pytest.mark.parametrize(
    "plugins, message",
    [
        ("mod", "plugins: must be an array of module names"),
        ([1], "plugins[0]: must be a module name (dotted, as in `import a.b`), got 1"),
        (["ok_mod", "a b"], "plugins[1]: must be a module name"),
        (["json", "no_such_plugin.laws"], "plugins[1]: cannot import plugin module "
         "'no_such_plugin.laws': ModuleNotFoundError: No module named 'no_such_plugin'"),
    ],
)  # fmt: skip
def test_a_bad_plugins_key_is_one_line_naming_the_entry(plugins, message, tmp_path, monkeypatch):
    (tmp_path / "ok_mod.py").write_text("")
    monkeypatch.syspath_prepend(str(tmp_path))
    with pytest.raises(ValidationError) as e:
        sf.load_document(_doc(plugins))
    assert str(e.value).startswith(message) and "\n" not in str(e.value), str(e.value)


def test_a_plugin_that_fails_while_imported_is_one_line(tmp_path, monkeypatch):
    (tmp_path / "broken_plugin.py").write_text("x = 1\nraise RuntimeError('no licence\\nat all')\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    p = tmp_path / "s.toml"
    p.write_text('plugins = ["broken_plugin"]\n' + "\n".join(
        ['duration = 0.1', '[robot]', 'name = "one-link"', '[reference]', 'kind = "constant"',
         'q = [0.0]', '[[controllers]]', 'name = "pd"', 'Kp = 10.0', 'Kd = 1.0']))  # fmt: skip
    r = CliRunner().invoke(app, ["run", str(p), "-o", str(tmp_path / "o")])
    assert r.exit_code == 1
    assert r.stderr.strip() == (
        "error: plugins[0]: cannot import plugin module 'broken_plugin': RuntimeError: no licence"
    )
    for args in (
        ["--plugin", "nope_mod", "robots"], ["controllers", "--plugin", "nope_mod"],
        ["run", str(p), "--plugin", "nope_mod"], ["study", "--plugin", "nope_mod"],
        ["report", str(tmp_path), "--plugin", "nope_mod"], ["mc", str(p), "--plugin", "nope_mod"],
        ["sweep", str(p), "--set", "Ts=[0.001]", "--plugin", "nope_mod"],
        ["tune", str(p), "--plugin", "nope_mod"], ["robots", "--plugin", "nope_mod", "--json"],
    ):  # fmt: skip
        r = CliRunner().invoke(app, args)
        said = "--plugin: cannot import plugin module 'nope_mod': ModuleNotFoundError: "
        said += "No module named 'nope_mod'"
        if "--json" in args:
            assert r.exit_code == 1 and json.loads(r.stdout)["error"] == said
        else:
            assert r.exit_code == 1 and r.stderr.strip() == f"error: {said}", (args, r.stderr)


def test_an_empty_plugins_key_is_left_out_of_the_resolved_document():
    assert "plugins" not in sf.load_document(_doc([])).doc
    assert sf.load_document(_doc(["json"])).doc["plugins"] == ["json"]
    assert list(sf.load_document(_doc(["json"])).doc)[0] == "plugins"
