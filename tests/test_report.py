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
from armbench.controllers.pd import PD
from armbench.errors import ValidationError
from armbench.events import TorqueStep
from armbench.figures import decimate
from armbench.result import load_result
from armbench.robots import load
from armbench.simulation import Scenario, simulate
from armbench.trajectory import Quintic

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
            controller=PD(Kp=kp, Kv=2 * math.sqrt(kp)),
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
        e = res.q_ref[:, 0] - res.q[:, 0]  # computed here, not by armbench.metrics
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
    assert rp.best_cells(rp._check_table(table, 0)) == {(0, 1), (1, 1), (1, 2)}
    path = rp.build_report(tmp_path, runs, title="t", tables=[table], data=False, figures=False)
    page = parse(path)
    rows = body_rows(page, "custom")
    assert [c["text"] for c in rows[0]] == ["x", "1", "∞", "fast"]
    assert [("best" in c["class"]) for c in rows[1]] == [False, True, True, False]
    assert rows[2][2]["value"] == 5.0 and rows[2][3]["text"] == ""
    # 4 significant digits, but an index just below 1 never reads as a perfect 1
    assert [rp._fmt(v) for v in (0.99999997, 0.99951, 1.0, 2.5e-5, 7)] == [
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
        controller=PD(Kp=100.0, Kv=20.0, Ts=1e-4),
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
    fresh = rp.rebuild(built.parent, tmp_path / "copy", figures=False)
    a, b = parse(built), parse(fresh)
    assert set(a.tables) == set(b.tables)
    for title in a.tables:
        va = [[c.get("value") for c in r] for r in body_rows(a, title)]
        vb = [[c.get("value") for c in r] for r in body_rows(b, title)]
        assert va == vb, title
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
