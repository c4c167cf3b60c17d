"""Tests of the ``armbench`` command line (typer's CliRunner): help and version, every
command with its exit code and outputs, JSON mode, and a table of bad inputs that each
give one clear message and exit code 1, with a traceback only under --debug."""

from __future__ import annotations

import json
import math
import textwrap
import tomllib
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from typer.testing import CliRunner

import armbench
from armbench.cli import main as cli
from armbench.io import scenarios as sf
from armbench.model import robots
from armbench.sim.result import load_result
from armbench.util.errors import ValidationError

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
PD_ONE_LINK = EXAMPLES / "pd-one-link.toml"

runner = CliRunner()


def invoke(*args: str):
    return runner.invoke(cli.app, [str(a) for a in args])


GOOD = """
name = "cli-test"
duration = 0.3
[robot]
name = "one-link"
[reference]
kind = "quintic"
q0 = [0.0]
qf = [0.4]
T = 0.2
[[events]]
kind = "torque_step"
t = 0.25
torque = 1.0
[[controllers]]
name = "pd"
label = "PD"
[controllers.gains]
Kp = 100.0
Kd = 20.0
"""


def scenario(tmp_path: Path, text: str = GOOD, name: str = "s.toml") -> Path:
    p = tmp_path / name
    p.write_text(textwrap.dedent(text))
    return p


# ------------------------------------------------------------------ help and version


def test_help_and_version():
    r = invoke("--help")
    assert r.exit_code == 0
    for cmd in ("robots", "controllers", "run", "study", "report"):
        assert cmd in r.stdout
    r = invoke("--version")
    assert r.exit_code == 0 and r.stdout.strip() == f"armbench {armbench.__version__}"
    assert invoke().exit_code in (0, 2)  # no command: the help


@pytest.mark.parametrize(
    ("cmd", "words"),
    [
        ("robots", ["NAME", "--json"]),
        ("controllers", ["NAME", "--json"]),
        ("run", ["SCENARIO", "--out", "--duration", "--json", "--quiet", "--debug"]),
        ("study", ["NAME", "--short", "--option", "--out"]),
        ("report", ["RESULT_DIR", "--out"]),
    ],
)
def test_every_command_has_help(cmd, words):
    r = invoke(cmd, "--help")
    assert r.exit_code == 0
    text = r.stdout.upper()
    for w in words:
        assert w.upper() in text, (cmd, w)


# ------------------------------------------------------------------ robots, controllers


def test_robots_list_and_show():
    r = invoke("robots")
    assert r.exit_code == 0
    for name in robots.names():
        assert name in r.stdout
    r = invoke("robots", "--json")
    rows = json.loads(r.stdout)
    assert [x["name"] for x in rows] == robots.names()
    scorbot = next(x for x in rows if x["name"] == "scorbot-er-v-plus")
    assert scorbot["n"] == 3 and scorbot["joints"] == "RRR" and scorbot["motors"] is True
    r = invoke("robots", "scorbot-er-v-plus")
    assert r.exit_code == 0
    for word in ("base", "shoulder", "elbow", "Motors and transmissions", "Sources"):
        assert word in r.stdout
    d = json.loads(invoke("robots", "scorbot-er-v-plus", "--json").stdout)
    ref = robots.describe(robots.load("scorbot-er-v-plus"))
    assert d["n"] == 3 and d["source"] == ref["source"]
    assert [lk["mass_kg"] for lk in d["links"]] == [lk["mass_kg"] for lk in ref["links"]]


def test_controllers_list_and_show():
    r = invoke("controllers", "--json")
    rows = json.loads(r.stdout)
    assert [x["name"] for x in rows] == armbench.control.names()
    r = invoke("controllers")
    assert r.exit_code == 0 and "pid-gravity" in r.stdout
    r = invoke("controllers", "pd")
    assert r.exit_code == 0 and "Kp" in r.stdout and "required" in r.stdout
    d = json.loads(invoke("controllers", "pd", "--json").stdout)
    params = {p["name"]: p for p in d["parameters"]}
    assert params["Kp"]["required"] and params["Kd"]["required"]
    assert params["Ts"] == {
        "name": "Ts",
        "type": "float",
        "unit": "s",
        "required": False,
        "default": 0.001,
        "default_text": "0.001",
        "description": "controller period",
    }
    assert params["Kp"]["unit"] == "u/rad"  # u: the command, N m or V
    assert d["output"] == "torque or voltage"


# ------------------------------------------------------------------ run and report


def test_run_writes_results_resolved_scenario_and_report(tmp_path):
    out = tmp_path / "out"
    r = invoke("run", PD_ONE_LINK, "--duration", "0.3", "--out", out, "--no-figures", "--csv")
    assert r.exit_code == 0, r.output
    assert "report.html" in r.stdout and "PD stiff" in r.stdout
    assert (out / "report.html").is_file()
    resolved = out / "scenario.resolved.toml"
    doc = tomllib.loads(resolved.read_text())
    assert doc["duration"] == 0.3
    assert doc["controllers"][0]["gains"] == {
        "Kp": 100.0,
        "Kd": 20.0,
        "Ts": 0.001,
        "output_kind": "torque",
    }
    # the resolved file reproduces the run exactly
    again = sf.load_file(resolved)
    res = sf.simulate_all(again)
    manifest = json.loads((out / "report.json").read_text())
    for run in manifest["runs"]:
        stored = load_result(out / run["folder"])
        np.testing.assert_array_equal(stored.q, res[run["label"]].q)
        assert (out / run["folder"] / "timeseries.csv").is_file()
    assert [r_["label"] for r_ in manifest["runs"]] == ["PD soft (Kp 100)", "PD stiff (Kp 400)"]


def test_run_json_and_quiet(tmp_path):
    p = scenario(tmp_path)
    r = invoke("run", p, "--out", tmp_path / "j", "--json", "--no-figures")
    assert r.exit_code == 0, r.output
    d = json.loads(r.stdout)
    assert d["name"] == "cli-test" and Path(d["report"]).is_file()
    res = load_result(tmp_path / "j" / "PD")
    e = res.q_ref[:, 0] - res.q[:, 0]
    assert d["runs"]["PD"]["metrics"]["rms"] == [pytest.approx(float(np.sqrt(np.mean(e**2))))]
    assert d["runs"]["PD"]["samples"] == 301
    # a PD does not recover from a constant torque within the run: inf, written as null
    assert d["runs"]["PD"]["metrics"]["compensation_time"] == [None]
    r = invoke("run", p, "--out", tmp_path / "q", "--quiet", "--no-figures", "--no-csv")
    assert r.exit_code == 0 and r.stdout == "" and r.stderr == ""
    assert (tmp_path / "q" / "PD" / "timeseries.parquet").is_file()
    assert not (tmp_path / "q" / "PD" / "timeseries.csv").exists()


def test_run_with_figures_and_report_rebuild(tmp_path):
    out = tmp_path / "fig"
    r = invoke("run", scenario(tmp_path), "--out", out)
    assert r.exit_code == 0, r.output
    assert (out / "figures" / "tracking.png").is_file()
    before = (out / "report.html").read_text()
    (out / "report.html").unlink()
    r = invoke("report", out, "--no-figures")
    assert r.exit_code == 0 and (out / "report.html").is_file()
    after = (out / "report.html").read_text()
    # same tables (the timestamp differs)
    start = before.index('<section id="tables">')
    end = before.index('<section id="plots">')
    assert (
        after[after.index('<section id="tables">') : after.index('<section id="plots">')]
        == (before[start:end])
    )
    # into another folder: the report links to the data where they are, copying nothing
    r = invoke("report", out, "--out", tmp_path / "other", "--json", "--no-figures")
    assert r.exit_code == 0
    assert Path(json.loads(r.stdout)["report"]) == tmp_path / "other" / "report.html"
    assert not list((tmp_path / "other").rglob("timeseries.*"))  # nothing copied
    page = (tmp_path / "other" / "report.html").read_text()
    assert 'href="../fig/PD/timeseries.parquet"' in page
    # the new folder is a report folder in its own right
    again = invoke("report", tmp_path / "other", "--json", "--no-figures")
    assert again.exit_code == 0, again.output
    r = invoke("report", out, "--out", tmp_path / "copy", "--copy-data", "--no-figures")
    assert r.exit_code == 0
    assert (tmp_path / "copy" / "PD" / "timeseries.parquet").is_file()


def test_default_out_folder(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    r = invoke("run", scenario(tmp_path), "--no-figures", "--quiet")
    assert r.exit_code == 0
    (folder,) = (tmp_path / "armbench-results").iterdir()
    assert folder.name.endswith("-cli-test") and (folder / "report.html").is_file()


def test_duration_override_warns_about_dropped_events(tmp_path):
    r = invoke("run", scenario(tmp_path), "--duration", "0.2", "--out", tmp_path / "d")
    assert r.exit_code == 0
    assert "warning" in r.stderr and "dropped" in r.stderr


# ------------------------------------------------------------------ bad inputs

UNREACHABLE = """
duration = 1.0
[robot]
name = "planar-2link"
[reference]
kind = "cartesian_line"
p0 = [1.0, 0.5, 0.0]
p1 = [3.0, 0.5, 0.0]
T = 1.0
[[controllers]]
name = "pd"
gains = { Kp = 100.0, Kd = 20.0 }
"""


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        (GOOD.replace('"one-link"', '"robby"'), "robot.name: unknown robot 'robby'; built-in:"),
        (GOOD.replace('name = "pd"', 'name = "magic"'), "unknown controller 'magic'; known:"),
        (None, "no such file"),
        (GOOD.replace("duration = 0.3", "duration = = 0.3"), "not valid TOML"),
        (GOOD.replace("duration = 0.3", 'duration = "0.3"'), "duration: must be a positive"),
        (
            GOOD.replace("Kp = 100.0", "Kp = -3"),
            "controllers[0].gains.Kp: must be positive, got -3",
        ),
        (GOOD.replace("t = 0.25", "t = 9.0"), "events[0].t: event at t = 9 s is after the end"),
        (UNREACHABLE, "reference: unreachable Cartesian path"),
        (GOOD.replace("Kd = 20.0", "Kd = 20.0\nKx = 1"), "controllers[0].gains.Kx: unknown key"),
    ],
    ids=[
        "unknown-robot",
        "unknown-controller",
        "missing-file",
        "malformed-toml",
        "wrong-type",
        "negative-gain",
        "event-after-end",
        "unreachable-path",
        "unknown-key",
    ],
)
def test_bad_inputs_give_one_clear_message(tmp_path, text, expected):
    path = tmp_path / "missing.toml" if text is None else scenario(tmp_path, text)
    r = invoke("run", path, "--out", tmp_path / "never")
    assert r.exit_code == 1
    assert expected in r.stderr, r.stderr
    assert r.stderr.startswith("error: ") and r.stderr.count("\n") == 1
    assert "Traceback" not in r.output
    assert not (tmp_path / "never").exists()  # validated before anything ran
    if text is not None and "TOML" in expected:
        assert "line 3" in r.stderr
    # --json: the same message, as JSON on stdout
    r = invoke("run", path, "--json")
    assert r.exit_code == 1 and expected in json.loads(r.stdout)["error"]


def test_debug_shows_the_exception(tmp_path):
    path = scenario(tmp_path, GOOD.replace("Kp = 100.0", "Kp = -3"))
    r = invoke("run", path, "--debug")
    assert r.exit_code == 1 and isinstance(r.exception, ValidationError)
    r = invoke("robots", "nope")
    assert r.exit_code == 1 and "unknown robot 'nope'" in r.stderr and r.exception is not None
    assert isinstance(r.exception, SystemExit)


def test_other_commands_report_errors_cleanly(tmp_path):
    r = invoke("controllers", "nope")
    assert r.exit_code == 1 and "unknown controller 'nope'" in r.stderr
    r = invoke("report", tmp_path / "nothing")
    assert r.exit_code == 1 and "no such folder" in r.stderr


def test_divergence_is_one_message(tmp_path):
    # the move peaks at 3.75 rad/s; a divergence bound of 0.5 rad/s is crossed mid-move
    text = GOOD + "[plant]\nmax_speed = 0.5\n"
    r = invoke("run", scenario(tmp_path, text), "--out", tmp_path / "x")
    assert r.exit_code == 1
    assert "controllers[0] (PD): simulation diverged at t = " in r.stderr
    assert "Traceback" not in r.output


# ------------------------------------------------------------------ study


class FakeStudies:
    """A studies registry with the documented protocol (names, run)."""

    def __init__(self, results):
        self.results = results
        self.calls = []

    def names(self):
        return ["fake", "plain"]

    def describe(self, name):
        return f"""
        The {name} study: what it reproduces.

        More detail that the listing leaves out.
        """

    def run(self, name, **options):
        self.calls.append((name, options))
        if name == "plain" and "short" in options:
            raise TypeError("run() got an unexpected keyword argument 'short'")
        prog = options.get("progress")
        if prog is not None:
            prog(0.5)
        res = self.results
        return SimpleNamespace(
            name=name,
            title=f"The {name} study",
            results=res,
            tables=[
                {
                    "title": "Table X",
                    "columns": ["controller", "RMS [rad]"],
                    "rows": [[k, float(np.sqrt(np.mean(r.e**2)))] for k, r in res.items()],
                    "best": [None, "min"],
                }
            ],
            notes="fake notes",
        )


@pytest.fixture(scope="module")
def fake_results(tmp_path_factory):
    d = tmp_path_factory.mktemp("fake")
    p = d / "s.toml"
    p.write_text(textwrap.dedent(GOOD))
    return sf.simulate_all(sf.load_file(p))


def test_study_list_and_run_with_a_fake_registry(tmp_path, monkeypatch, fake_results):
    fake = FakeStudies(fake_results)
    monkeypatch.setattr(cli, "_studies", lambda: fake)
    r = invoke("study")
    assert r.exit_code == 0 and "fake" in r.stdout and "plain" in r.stdout
    # the listing shows the first line of each study's description
    assert json.loads(invoke("study", "--json").stdout) == [
        {"name": "fake", "summary": "The fake study: what it reproduces."},
        {"name": "plain", "summary": "The plain study: what it reproduces."},
    ]
    out = tmp_path / "fake"
    r = invoke("study", "fake", "--short", "-O", "duration=2.5", "-O", "tag=x y", "--out", out)
    assert r.exit_code == 0, r.output
    name, opts = fake.calls[-1]
    assert name == "fake" and opts["short"] is True
    assert opts["duration"] == 2.5 and opts["tag"] == "x y" and callable(opts["progress"])
    assert "Table X" in r.stdout and "The fake study" in r.stdout
    html = (out / "report.html").read_text()
    assert "Table X" in html and "fake notes" in html
    rms = float(np.sqrt(np.mean(fake_results["PD"].e ** 2)))
    assert f'data-value="{rms!r}"' in html
    r = invoke("study", "plain", "--short", "--out", tmp_path / "p")
    assert r.exit_code == 1 and "study 'plain' has no short variant" in r.stderr
    r = invoke("study", "nope")
    assert r.exit_code == 1 and "unknown study 'nope'" in r.stderr
    r = invoke("study", "fake", "-O", "=1")
    assert r.exit_code == 1 and "--option: must be KEY=VALUE" in r.stderr


def test_study_with_the_real_registry(tmp_path):
    """The real registry through the CLI: the listing names and describes every study, and
    a run prints and stores what the library's own ``studies.run`` computes."""
    import armbench.studies as st
    from armbench.studies.planar2link import CONTROLLERS
    from armbench.util.text import plain

    rows = json.loads(invoke("study", "--json").stdout)
    assert [r["name"] for r in rows] == st.names()
    assert {"scorbot", "planar-2link"} <= set(st.names())
    for r in rows:  # each summary is the first sentence of the study module's docstring
        assert r["summary"] and r["summary"] == st.summary(r["name"])
        assert " ".join(plain(st.describe(r["name"])).split()).startswith(r["summary"])
    assert "SCORBOT" in next(r["summary"] for r in rows if r["name"] == "scorbot")
    out = tmp_path / "real"
    r = invoke(
        "study", "planar-2link", "-O", "duration=0.2", "--out", out, "--no-figures", "--json"
    )
    assert r.exit_code == 0, r.output
    d = json.loads(r.stdout)
    assert Path(d["report"]).is_file()
    direct = st.run("planar-2link", duration=0.2)
    assert d["runs"] == list(direct.results) == list(CONTROLLERS)
    # the printed tables are the library's tables, number for number
    assert [t["title"] for t in d["tables"]] == [t["title"] for t in direct.tables]
    for got, want in zip(d["tables"], direct.tables, strict=True):
        assert got["columns"] == want["columns"]
        assert len(got["rows"]) == len(want["rows"]) == len(direct.results)
        for gr, wr in zip(got["rows"], want["rows"], strict=True):
            assert gr[0] == wr[0]
            np.testing.assert_allclose(gr[1:], wr[1:], rtol=1e-12, atol=0)
    # and the stored runs are the library's runs, sample for sample
    manifest = json.loads((out / "report.json").read_text())
    assert [m["label"] for m in manifest["runs"]] == list(direct.results)
    for m in manifest["runs"]:
        res = load_result(out / m["folder"])
        assert math.isclose(res.t[-1], 0.2) and res.q.shape == (201, 2)
        np.testing.assert_allclose(res.q, direct.results[m["label"]].q, rtol=0, atol=1e-12)
