"""Tests of armbench.report and armbench.figures: a self-contained page whose tables carry
the runs' numbers (checked against metrics computed here with numpy), the best cells
marked, strings escaped, the embedded plot data equal to the results, the data and
figures beside it, and rebuilding from a stored folder."""

from __future__ import annotations

import json
import math
import re
from html.parser import HTMLParser
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from armbench import report as rp
from armbench.control.pd import PD
from armbench.model.robots import load
from armbench.motion.trajectory import Quintic
from armbench.report.figures import decimate
from armbench.sim.events import TorqueStep
from armbench.sim.result import load_result
from armbench.sim.simulate import Scenario, simulate
from armbench.util.errors import ValidationError

EVIL = "<script>alert(1)</script>"


class Page(HTMLParser):
    """Collects tables (cells with class, data-value, text, bold), script and link
    elements, and every src/href attribute."""

    def __init__(self) -> None:
        super().__init__(convert_charrefs=True)
        self.tables: dict[str, list[list[dict]]] = {}
        self.heads: dict[str, list[str]] = {}
        self.scripts: list[dict] = []
        self.urls: list[str] = []
        self._table = None
        self._cell = None
        self._script = None
        self._strong = False

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        for k in ("src", "href"):
            if k in a:
                self.urls.append(a[k])
        if tag == "table" and "metrics" in (a.get("class") or ""):
            self._table = a["data-title"]
            self.tables[self._table] = []
            self.heads[self._table] = []
        elif tag == "tr" and self._table is not None:
            self.tables[self._table].append([])
        elif tag in ("td", "th") and self._table is not None:
            self._cell = {"tag": tag, "class": a.get("class", ""), "text": "", "bold": False}
            if "data-value" in a:
                self._cell["value"] = float(a["data-value"])
        elif tag == "strong" and self._cell is not None:
            self._cell["bold"] = True
        elif tag == "script":
            self._script = {"attrs": a, "text": ""}

    def handle_endtag(self, tag):
        if tag == "table":
            self._table = None
        elif tag in ("td", "th") and self._cell is not None:
            if self._cell["tag"] == "th" and not self.tables[self._table][-1]:
                self.heads[self._table].append(self._cell["text"])
            else:
                self.tables[self._table][-1].append(self._cell)
            self._cell = None
        elif tag == "script" and self._script is not None:
            self.scripts.append(self._script)
            self._script = None

    def handle_data(self, data):
        if self._cell is not None:
            self._cell["text"] += data
        if self._script is not None:
            self._script["text"] += data


def parse(path: Path) -> Page:
    p = Page()
    p.feed(path.read_text(encoding="utf-8"))
    return p


def body_rows(page: Page, title: str) -> list[list[dict]]:
    return [r for r in page.tables[title] if r]


@pytest.fixture(scope="module")
def runs():
    """Two PD gain sets on the one-link arm, with a torque step at 0.3 s."""
    arm = load("one-link")
    ref = Quintic(q0=[0.0], qf=[0.6], T=0.3)
    out = {}
    for label, kp in (("soft", 100.0), (EVIL, 400.0)):
        sc = Scenario(
            robot=arm,
            controller=PD(Kp=kp, Kd=2 * math.sqrt(kp)),
            reference=ref,
            duration=0.5,
            events=(TorqueStep(t=0.3, joint=0, torque=2.0),),
            name=f"demo {EVIL}",
        )
        out[label] = simulate(sc)
    return out


@pytest.fixture(scope="module")
def built(runs, tmp_path_factory):
    d = tmp_path_factory.mktemp("report")
    path = rp.build_report(
        d,
        runs,
        title=f"Report {EVIL}",
        notes=f"Notes with **bold** and {EVIL}\n\n- one\n- two </script>",
        scenario={"name": EVIL, "description": f"desc {EVIL}"},
        figures=False,
        csv=True,
    )
    return path


def test_report_is_written_and_self_contained(built):
    assert built.name == "report.html" and built.is_file()
    page = parse(built)
    # no URL anywhere in an attribute points off the machine (scripts, styles, images)
    assert not [u for u in page.urls if re.match(r"(?i)\s*(https?:)?//", u)]
    # three scripts, all inline: plotly.js, the data (JSON), the renderer
    assert len(page.scripts) == 3
    assert all("src" not in s["attrs"] for s in page.scripts)
    assert "Plotly" in page.scripts[0]["text"] and len(page.scripts[0]["text"]) > 1_000_000
    assert page.scripts[1]["attrs"].get("type") == "application/json"
    assert "<link" not in built.read_text().replace('<link rel="icon" href="data:,">', "")


def test_tables_show_the_results_numbers(runs, built):
    page = parse(built)
    rms = body_rows(page, "RMS tracking error [rad]")
    peak = body_rows(page, "Peak error max |e| [rad]")
    comp = body_rows(page, "Disturbance compensation time [s]")
    assert page.heads["RMS tracking error [rad]"] == ["controller", "link"]
    assert [r[0]["text"] for r in rms] == list(runs)
    for row_rms, row_peak, (label, res) in zip(rms, peak, runs.items(), strict=True):
        e = res.q_ref[:, 0] - res.q[:, 0]  # computed here, not by armbench.analysis.metrics
        assert row_rms[1]["value"] == pytest.approx(np.sqrt(np.mean(e**2)), rel=1e-12)
        assert row_peak[1]["value"] == pytest.approx(np.max(np.abs(e)), rel=1e-12)
        assert row_rms[1]["text"] == f"{np.sqrt(np.mean(e**2)):.4g}", label
    # a PD cannot reject a constant torque (its error moves to a new offset, textbook
    # e_ss = disturbance / Kp) and the run ends 0.2 s after the step: "not recovered"
    # (inf), shown as such and never marked best
    for row in comp:
        assert row[1]["value"] == math.inf and row[1]["text"] == "∞"
        assert "best" not in row[1]["class"]


def test_the_best_cell_of_each_column_is_marked(runs, built):
    page = parse(built)
    e = {lb: r.q_ref[:, 0] - r.q[:, 0] for lb, r in runs.items()}
    best = min(e, key=lambda lb: np.sqrt(np.mean(e[lb] ** 2)))
    assert best == EVIL  # Kp = 400 tracks better
    rows = body_rows(page, "RMS tracking error [rad]")
    marked = [r[0]["text"] for r in rows if "best" in r[1]["class"]]
    assert marked == [best]
    cell = next(r[1] for r in rows if r[0]["text"] == best)
    assert cell["bold"]
    assert not any(r[1]["bold"] for r in rows if r[0]["text"] != best)
    # IA is a "max" column: best is the largest
    ia = body_rows(page, "IA (Willmott's index of agreement)")
    vals = [r[1]["value"] for r in ia]
    assert ["best" in r[1]["class"] for r in ia] == [v == max(vals) for v in vals]


def test_generic_tables_best_ties_strings_and_nonfinite(runs, tmp_path):
    table = {
        "title": "custom",
        "columns": ["who", "a", "b", "note"],
        "rows": [["x", 1.0, math.inf, "fast"], ["y", 1.0, 3.0, "slow"], ["z", 2.0, 5, None]],
        "best": {"a": "min", "b": "min"},
    }
    assert rp.best_cells(rp.check_table(table, 0)) == {(0, 1), (1, 1), (1, 2)}
    path = rp.build_report(tmp_path, runs, title="t", tables=[table], data=False, figures=False)
    page = parse(path)
    rows = body_rows(page, "custom")
    assert [c["text"] for c in rows[0]] == ["x", "1", "∞", "fast"]
    assert [("best" in c["class"]) for c in rows[1]] == [False, True, True, False]
    assert rows[2][2]["value"] == 5.0 and rows[2][3]["text"] == ""
    # 4 significant digits, but an index just below 1 never reads as a perfect 1
    assert [rp.format_cell(v) for v in (0.99999997, 0.99951, 1.0, 2.5e-5, 7)] == [
        "0.99999997",
        "0.9995",
        "1",
        "2.5e-05",
        "7",
    ]
    with pytest.raises(ValidationError, match=r"tables\[0\]\.rows\[1\]: must be a list of 4"):
        rp.build_report(
            tmp_path,
            runs,
            title="t",
            tables=[{**table, "rows": [table["rows"][0], ["short"]]}],
            data=False,
            figures=False,
        )
    with pytest.raises(ValidationError, match=r"tables\[0\]\.best"):
        rp.build_report(
            tmp_path,
            runs,
            title="t",
            tables=[{**table, "best": [None, "lowest", None, None]}],
            data=False,
            figures=False,
        )


def test_every_string_is_escaped_and_the_json_cannot_break_out(built):
    text = built.read_text(encoding="utf-8")
    assert EVIL not in text
    assert "</script><" not in text.replace("</script>\n", "")
    assert text.count("<script") == 3 and text.count("</script>") == 3
    assert "&lt;script&gt;alert(1)&lt;/script&gt;" in text  # shown, as text
    page = parse(built)
    data = json.loads(page.scripts[1]["text"])
    names = {tr["name"] for p in data["plots"] for tr in p["traces"]}
    # plotly renders trace names as pseudo-HTML: it gets them escaped
    assert "&lt;script&gt;alert(1)&lt;/script&gt;" in names
    assert not any("<" in n for n in names)


def test_embedded_plot_data_is_the_results_decimated(runs, built):
    page = parse(built)
    data = json.loads(page.scripts[1]["text"])
    ids = [p["id"] for p in data["plots"]]
    # one-link arm without motors: position, error, torque (no voltage or current)
    assert ids == ["plot-j0-q", "plot-j0-e", "plot-j0-tau"]
    q = data["plots"][0]
    assert q["traces"][0]["name"] == "reference" and q["traces"][0]["dash"] == "dash"
    res = runs["soft"]
    tr = q["traces"][1]
    k = np.rint(np.array(tr["x"]) / 1e-3).astype(int)
    np.testing.assert_allclose(tr["x"], res.t[k], atol=1e-9)
    np.testing.assert_allclose(tr["y"], res.q[k, 0], atol=1e-6 * np.max(np.abs(res.q)))
    err = data["plots"][1]["traces"][0]
    assert max(err["y"]) == pytest.approx(np.max(res.e), abs=1e-6)
    assert data["events"] == [{"t": 0.3, "label": "torque step j0 2 N m"}]


def test_decimation_keeps_peaks_and_bounds_the_size():
    t = np.linspace(0, 10, 100_001)
    y = np.sin(t)
    y[54_321] = 5.0  # a one-sample spike that striding would miss
    y[77_777] = -4.0
    idx = decimate(y, 2000)
    assert idx.size <= 2002
    assert np.all(np.diff(idx) > 0) and idx[0] == 0 and idx[-1] == y.size - 1
    assert y[idx].max() == 5.0 and y[idx].min() == -4.0
    np.testing.assert_array_equal(decimate(y[:1500], 2000), np.arange(1500))


def test_long_runs_are_decimated_in_the_page(tmp_path):
    arm = load("one-link")
    sc = Scenario(
        robot=arm,
        controller=PD(Kp=100.0, Kd=20.0, Ts=1e-4),
        reference=Quintic(q0=[0.0], qf=[0.5], T=1.0),
        duration=1.0,
    )
    res = simulate(sc)  # 10001 samples
    path = rp.build_report(tmp_path, {"pd": res}, title="long", data=False, figures=False)
    data = json.loads(parse(path).scripts[1]["text"])
    for p in data["plots"]:
        for tr in p["traces"]:
            assert len(tr["x"]) <= rp.MAX_POINTS + 2
    assert path.stat().st_size < 6_500_000  # plotly.js is ~4.7 MB of it


def test_data_files_and_scenario_and_versions(runs, built):
    d = built.parent
    manifest = json.loads((d / "report.json").read_text())
    folders = {r["label"]: r["folder"] for r in manifest["runs"]}
    assert folders["soft"] == "soft"
    assert re.fullmatch(r"[A-Za-z0-9._-]+", folders[EVIL])
    for label, res in runs.items():
        back = load_result(d / folders[label])
        np.testing.assert_array_equal(back.q, res.q)
        np.testing.assert_array_equal(back.tau, res.tau)
        csv = (d / folders[label] / "timeseries.csv").read_text().splitlines()
        assert len(csv) == res.t.size + 1 and csv[0].startswith('"t","q_0"')
    text = built.read_text()
    v = rp.versions()
    assert f"<td>{np.__version__}</td>" in text
    assert f"<td>{v['cpu_count']}</td>" in text and "pinocchio" in text
    assert "desc &lt;script&gt;" in text


def test_figures_are_pngs(runs, tmp_path):
    rp.build_report(tmp_path, runs, title="figs", data=False)
    for name in ("tracking", "error", "torque"):
        p = tmp_path / "figures" / f"{name}.png"
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and p.stat().st_size > 10_000
    assert not (tmp_path / "figures" / "voltage.png").exists()  # no motors on this arm


def test_rebuild_from_the_stored_folder(runs, built, tmp_path):
    fresh = rp.rebuild(built.parent, tmp_path / "copy", figures=False, copy_data=True)
    a, b = parse(built), parse(fresh)
    assert set(a.tables) == set(b.tables)
    for title in a.tables:
        va = [[c.get("value") for c in r] for r in body_rows(a, title)]
        vb = [[c.get("value") for c in r] for r in body_rows(b, title)]
        np.testing.assert_equal(va, vb, err_msg=title)  # NaN (no motor) equals NaN
    assert (tmp_path / "copy" / "soft" / "timeseries.parquet").is_file()
    # a folder of bare saved results (no report.json) is read too, labelled by folder
    bare = tmp_path / "bare"
    runs["soft"].save(bare / "only")
    run = rp.load_run(bare)
    assert list(run.results) == ["only"]
    (tmp_path / "empty" / "sub").mkdir(parents=True)
    with pytest.raises(ValidationError, match="holds no saved results"):
        rp.load_run(tmp_path / "empty")
    with pytest.raises(ValidationError, match="no such folder"):
        rp.load_run(tmp_path / "absent")


def test_write_study_with_the_study_protocol(runs, tmp_path):
    study = SimpleNamespace(
        name="fake",
        title="A fake study",
        results=runs,
        tables=[
            {
                "title": "Table 6 (fake)",
                "columns": ["controller", "RMS"],
                "rows": [[k, float(np.sqrt(np.mean(r.e**2)))] for k, r in runs.items()],
                "best": [None, "min"],
            }
        ],
        notes="These notes are *plain*.",
    )
    path = rp.write_study(tmp_path, study, figures=False, csv=False)
    page = parse(path)
    assert list(page.tables)[0] == "Table 6 (fake)"
    assert "RMS tracking error [rad]" in page.tables  # the standard tables follow
    assert "These notes are *plain*." in path.read_text()
    # notes as a dict and no tables also work (an older study result layout)
    older = SimpleNamespace(name="older", results=runs, notes={"mass": [1.0, 2.0]})
    page = parse(rp.write_study(tmp_path / "o", older, figures=False, csv=False))
    assert "<title>older</title>" in (tmp_path / "o" / "report.html").read_text()
    with pytest.raises(ValidationError, match="needs the attribute 'results'"):
        rp.write_study(tmp_path, SimpleNamespace(name="x"))


# ------------------------------------------------------------------ live and stored results

TIMING_WORDS = re.compile(
    r"(?i)step time|compute time|wall|\[us\]|\[ms\]|µs|perf_counter|elapsed|p99"
)


@pytest.fixture(scope="module")
def power_run():
    """PID at 2 ms inside a 1 ms loop (two loop samples per controller sample), a torque
    step and a power failure of 5 controller samples: 10 ms, not 5."""
    from armbench.control.pid import PID
    from armbench.sim.events import PowerFailure

    arm = load("one-link")
    sc = Scenario(
        robot=arm,
        controller=PID(Kp=200.0, Ki=50.0, Kd=20.0, Ts=2e-3),
        reference=Quintic(q0=[0.0], qf=[0.6], T=0.3),
        duration=0.5,
        Ts=1e-3,
        events=(TorqueStep(t=0.35, joint=0, torque=2.0), PowerFailure(t=0.2, samples=5)),
        name="power",
    )
    return simulate(sc)


def test_a_stored_result_carries_the_live_runs_summary(power_run, tmp_path):
    from armbench.sim.result import RunSummary

    live = power_run
    live.save(tmp_path / "run")
    back = load_result(tmp_path / "run")
    assert isinstance(back.summary, RunSummary) and back.summary == live.summary
    assert hash(back.summary) == hash(live.summary)
    assert RunSummary.from_json(live.summary.to_json()) == live.summary
    s = back.summary
    assert (s.name, s.robot, s.n, s.controller["class"]) == ("power", "one-link", 1, "PID")
    assert s.controller_Ts == 2e-3 and s.Ts == 1e-3 and s.controller["params"]["Kp"] == [200.0]
    # the power failure ends where the simulator gave the power back: the command is held
    # at zero over exactly that window (read from the logged signal, not from the event)
    pf = next(ev for ev in s.events if ev["kind"] == "power_failure")
    window = (live.t >= 0.15) & (live.t < 0.3)
    off = live.t[window][np.all(live.command[window] == 0.0, axis=1)]
    assert off[0] == pytest.approx(0.2, abs=1e-12)
    assert pf["t_end"] == pytest.approx(off[-1] + 1e-3, abs=1e-12)  # 0.21 s, not 0.205
    assert back.events == live.events and live.summary.disturbance_time() == 0.35


def test_live_and_reloaded_results_give_identical_reports(runs, power_run, tmp_path):
    live = {**runs, "pid": power_run}
    rp.build_report(tmp_path / "a", live, title="same", figures=False, csv=False)
    stored = rp.load_run(tmp_path / "a").results
    assert rp.metrics_tables(stored) == rp.metrics_tables(live)
    # the tables hold the compensation time of the disturbed runs, found from the summary
    titles = [tb["title"] for tb in rp.metrics_tables(stored)]
    assert "Disturbance compensation time [s]" in titles
    a = rp.render_html(live, title="same")
    b = rp.render_html(stored, title="same")
    strip = re.compile(r"generated \S+")  # the page's own time stamp
    data_a = json.loads(re.search(r'id="armbench-data">(.*?)</script>', a).group(1))
    data_b = json.loads(re.search(r'id="armbench-data">(.*?)</script>', b).group(1))
    assert data_a == data_b
    pf = next(ev for ev in data_a["events"] if ev["label"] == "power failure")
    assert pf["t"] == 0.2 and pf["t_end"] == pytest.approx(0.21, abs=1e-12)
    assert strip.sub("", a) == strip.sub("", b)


def test_result_files_are_reproducible_and_hold_no_wall_clock(power_run, tmp_path):
    import pyarrow.parquet as pq

    from armbench.sim.result import SIGNALS

    again = simulate(Scenario(**_scenario_fields(power_run)))
    power_run.save(tmp_path / "a")
    again.save(tmp_path / "b")
    # the same scenario run twice: byte-identical files (nothing machine- or time-dependent)
    for f in ("timeseries.parquet", "result.json"):
        assert (tmp_path / "a" / f).read_bytes() == (tmp_path / "b" / f).read_bytes(), f
    cols = pq.read_table(tmp_path / "a" / "timeseries.parquet").column_names
    assert cols == ["t", *(f"{s}_0" for s in SIGNALS), "controller_sample"]
    assert not TIMING_WORDS.search((tmp_path / "a" / "result.json").read_text())


def _scenario_fields(res):
    """The power_run scenario again, built from its summary's recorded inputs."""
    from armbench.control.pid import PID
    from armbench.sim.events import PowerFailure

    s = res.summary
    return dict(
        robot=load(s.robot),
        controller=PID(Kp=200.0, Ki=50.0, Kd=20.0, Ts=s.controller_Ts),
        reference=Quintic(q0=s.reference["q0"], qf=s.reference["qf"], T=s.reference["duration"]),
        duration=s.duration,
        Ts=s.Ts,
        events=(TorqueStep(t=0.35, joint=0, torque=2.0), PowerFailure(t=0.2, samples=5)),
        name=s.name,
    )


def test_report_tables_hold_no_timing_columns(runs, power_run):
    from armbench import studies

    study = studies.run("scorbot", short=True, controllers=("PID",))
    for tb in [*study.tables, *rp.metrics_tables({**runs, "pid": power_run})]:
        assert not TIMING_WORDS.search(tb["title"]), tb["title"]
        assert not [c for c in tb["columns"] if TIMING_WORDS.search(str(c))], tb["title"]
    assert "wall_s" not in study.results["PID"].meta


def test_style_and_script_are_package_data_files(built):
    from importlib import resources

    assets = resources.files("armbench.report").joinpath("assets")
    css = assets.joinpath("report.css").read_text(encoding="utf-8")
    js = assets.joinpath("report.js").read_text(encoding="utf-8")
    assert "table.metrics td.best" in css and "Plotly.newPlot" in js
    text = built.read_text(encoding="utf-8")
    assert f"<style>{css}</style>" in text and f"<script>{js}</script>" in text


# --------------------------------------------------------------------------- issue 14


def test_csv_is_opt_in_and_a_report_elsewhere_links_to_the_data(runs, tmp_path):
    d = tmp_path / "r"
    rp.build_report(d, runs, title="t", figures=False)
    assert not list(d.glob("*/timeseries.csv"))
    other = tmp_path / "elsewhere" / "view"
    page = rp.rebuild(d, other, figures=False).read_text()
    assert (other / "report.html").is_file() and not list(other.rglob("timeseries.*"))
    assert 'href="../../r/soft/timeseries.parquet"' in page
    back = rp.load_run(other)  # the linked folders load back
    np.testing.assert_array_equal(back.results["soft"].q, runs["soft"].q)


def test_energy_is_null_without_motors_and_measured_with_them(runs):
    m = runs["soft"].metrics()  # the one-link arm has no motor model
    assert np.isnan(m["energy_J"]).all()
    tb = next(t for t in rp.metrics_tables(runs) if t["title"] == "Effort and energy")
    assert all(math.isnan(r[3]) for r in tb["rows"])
    from armbench.util.json import dumps

    assert json.loads(dumps({"e": m["energy_J"]})) == {"e": [None]}
    arm = load("scorbot-er-v-plus")
    sc = Scenario(
        robot=arm,
        controller=PD(Kp=[30.0] * 3, Kd=[1.0] * 3, output_kind="voltage"),
        reference=Quintic(q0=[0.0, 0.3, 0.8], qf=[0.2, 0.4, 0.7], T=0.2),
        duration=0.3,
    )
    res = simulate(sc)
    e = res.metrics()["energy_J"]
    # independent: the trapezoid of V i per joint
    want = [np.trapezoid(res.voltage[:, j] * res.current[:, j], res.t) for j in range(3)]
    np.testing.assert_allclose(e, want, rtol=1e-9)


def test_a_report_over_a_3_joint_and_a_6_joint_arm(runs, tmp_path):
    """Runs on different arms: per-joint tables and plots per arm, no internal error."""
    six = simulate(
        Scenario(
            robot=load("puma560"),
            controller=PD(Kp=200.0, Kd=20.0),
            reference=Quintic(q0=[0.0] * 6, qf=[0.1] * 6, T=0.1),
            duration=0.15,
        )
    )
    mixed = {"soft": runs["soft"], "puma": six}
    tables = rp.metrics_tables(mixed)
    rms = [t for t in tables if t["title"].startswith("RMS")]
    assert [t["title"] for t in rms] == [
        "RMS tracking error [rad] — one-link",
        "RMS tracking error [rad] — puma560",
    ]
    assert [len(t["columns"]) for t in rms] == [2, 7]
    np.testing.assert_allclose(rms[1]["rows"][0][1:], np.sqrt(np.mean(six.e**2, axis=0)))
    path = rp.build_report(tmp_path, mixed, title="mixed", figures=False)
    page = parse(path)
    assert "RMS tracking error [rad] — puma560" in page.tables
    text = path.read_text()
    assert 'id="plot-j0-q"' in text and 'id="plot-a1-j5-q"' in text
    assert 'id="arm-0"' in text and 'id="arm-1"' in text


def test_arm_motion_is_the_forward_kinematics_of_the_run(runs):
    from armbench.report.figures import arm_motion, kinematic_arm

    res = runs["soft"]
    sketch = kinematic_arm(res)  # the run's own stick figure
    assert sketch is not None and sketch.n == res.n
    robot = load("one-link")  # the arm it was simulated on: Pinocchio's frames the truth
    mo = arm_motion(res, sketch, frames=11, path_points=50)
    assert len(mo["t"]) == len(mo["arm"]) == 11
    for t, fr in zip(mo["t"], mo["arm"], strict=True):
        k = int(np.argmin(np.abs(res.t - t)))
        frames = robot.fk(res.q[k], all_frames=True)
        np.testing.assert_allclose(np.array(fr)[:, -1], frames[-1][:3, 3], atol=1e-12)
        # the one-link arm: a rigid link of constant length from the base
        assert np.linalg.norm(np.array(fr)[:, -1] - np.array(fr)[:, 0]) == pytest.approx(
            np.linalg.norm(frames[-1][:3, 3] - robot.base[:3, 3]), abs=1e-12
        )
    np.testing.assert_allclose(
        np.array(mo["ref"])[:, -1], robot.fk(res.q_ref[-1])[:3, 3], atol=1e-12
    )
    lo, hi = np.array(mo["bounds"]).T
    assert np.all(hi - lo == pytest.approx(hi[0] - lo[0]))  # equal axes


def test_a_studys_own_figures_reach_its_report(runs, tmp_path) -> None:
    """write_study writes a study's own figures (StudyResult.figures) beside the run
    figures and lists them in the report."""
    from matplotlib.figure import Figure

    from armbench.report.store import write_study
    from armbench.studies.base import StudyResult

    fig = Figure(figsize=(3, 2))
    fig.subplots().plot([0, 1], [1, 0])
    study = StudyResult(name="demo", results={"PD": runs["soft"]}, figures={"force traces": fig})
    path = write_study(tmp_path / "out", study, figures=True)
    png = tmp_path / "out" / "figures" / "study-force-traces.png"
    assert png.is_file() and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "figures/study-force-traces.png" in path.read_text(encoding="utf-8")
