"""``armbench mc``, ``sweep`` and ``tune`` through the real command line (typer's runner):
JSON output that matches the stored table, --quiet, refusals that name the key path, and
the batch report in headless Chromium (skipped, with the reason, without Chromium or
Playwright)."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pyarrow.parquet as pq
import pytest
from typer.testing import CliRunner

from armbench.cli.main import app

ROOT = Path(__file__).resolve().parents[1]
ONE = str(ROOT / "examples" / "pd-one-link.toml")
runner = CliRunner()
CHROMIUM = "/usr/bin/chromium"


def invoke(*args):
    r = runner.invoke(app, list(args))
    return r.exit_code, r.stdout, r.stderr


@pytest.fixture(scope="module")
def mc_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("mc") / "b"
    code, stdout, stderr = invoke(
        "mc", ONE, "-n", "8", "--vary", "robot.links[0].mass=+-30%",
        "--vary", "robot.links[0].Fv=uniform(0.05, 0.2)", "--seed", "1", "-w", "0",
        "-o", str(out), "--json",
    )  # fmt: skip
    assert code == 0, stderr
    return out, json.loads(stdout)


def test_mc_json_matches_the_table(mc_dir):
    out, info = mc_dir
    t = pq.read_table(out / "runs.parquet").to_pydict()
    assert info["runs"] == len(t["run_id"]) == 16 and info["failures"] == 0
    soft = [t["rms_0"][i] for i in range(16) if t["controller"][i] == "PD soft (Kp 100)"]
    med = sorted(soft)[3:5]
    assert info["summary"]["PD soft (Kp 100)"]["rms"][0]["median"] == pytest.approx(sum(med) / 2)
    assert info["paired"][0]["better"] == "PD stiff (Kp 400)"
    assert Path(info["report"]).is_file()


def test_quiet_and_refusals(tmp_path):
    code, stdout, _ = invoke("mc", ONE, "-n", "1", "-w", "0", "-o", str(tmp_path / "q"), "-q")
    assert code == 0 and stdout == ""
    code, _, stderr = invoke(
        "mc", ONE, "--vary", "robot.links[0].mas=+-1%", "-o", str(tmp_path / "x")
    )
    assert code == 1 and "robot.links[0].mas: unknown link field" in stderr
    code, stdout, _ = invoke(
        "mc", ONE, "--vary", "robot.links[0].mass=normal(2, 1)", "-o", str(tmp_path / "y"), "--json"
    )
    assert code == 1 and "robot.links[0].mass: must stay > 0" in json.loads(stdout)["error"]
    code, _, stderr = invoke(
        "sweep", ONE, "--set", "controllers[0].gains.Kp=[1, oops]", "-o", str(tmp_path / "z")
    )
    assert code == 1 and "controllers[0].gains.Kp: values must be a TOML array" in stderr


def test_sweep_and_tune_commands(tmp_path):
    code, stdout, stderr = invoke(
        "sweep", ONE, "--set", "controllers[1].gains.Kp=[200.0, 800.0]", "-w", "0",
        "-o", str(tmp_path / "s"), "--json", "--no-report",
    )  # fmt: skip
    assert code == 0, stderr
    pts = json.loads(stdout)["points"]
    assert [p["controller"] for p in pts] == ["PD stiff (Kp 400)"] * 2
    assert pts[1]["median"][0] < pts[0]["median"][0]  # stiffer: smaller steady error
    code, stdout, stderr = invoke(
        "tune", ONE, "-c", "PD soft (Kp 100)", "--trials", "3", "--train", "1", "--heldout", "2",
        "--space", "gains.Kp=loguniform(50, 2000)", "-w", "0", "-o", str(tmp_path / "t"), "--json",
    )  # fmt: skip
    assert code == 0, stderr
    info = json.loads(stdout)
    assert len(info["trials"]) == 3
    assert info["best_value"] == min(t["value"] for t in info["trials"])
    assert list(info["best_params"]) == ["controllers[0].gains.Kp"]
    assert Path(info["report"]).is_file()
    code, _, stderr = invoke("tune", ONE, "--trials", "1", "-o", str(tmp_path / "u"))
    assert code == 1 and "--controller" in stderr


@pytest.mark.skipif(not Path(CHROMIUM).is_file() and shutil.which("chromium") is None,
                    reason="Chromium is not installed (apt-get install chromium)")  # fmt: skip
def test_batch_report_renders_in_chromium(mc_dir, tmp_path):
    sync = pytest.importorskip("playwright.sync_api", reason="playwright is not installed")
    out, info = mc_dir
    exe = CHROMIUM if Path(CHROMIUM).is_file() else shutil.which("chromium")
    problems: list[str] = []
    with sync.sync_playwright() as p:
        b = p.chromium.launch(
            executable_path=exe, args=["--headless", "--no-sandbox", "--disable-gpu"]
        )
        try:
            page = b.new_page(viewport={"width": 1300, "height": 900})
            page.on(
                "console",
                lambda m: problems.append(m.text) if m.type in ("error", "warning") else None,
            )
            page.on("pageerror", lambda e: problems.append(str(e)))
            page.on(
                "request",
                lambda r: None if r.url.startswith(("file:", "data:")) else problems.append(r.url),
            )
            page.goto(Path(info["report"]).as_uri())
            page.wait_for_function(
                "document.body.getAttribute('data-rendered') !== null", timeout=60_000
            )
            n_plots = page.evaluate("document.querySelectorAll('div.plot').length")
            # 1 joint: a band plot, a box plot, 2 sensitivity plots (mass, Fv)
            assert n_plots == 4
            assert page.evaluate("document.body.getAttribute('data-rendered')") == "4"
            band = page.evaluate("document.getElementById('band-j0').data.map(t => t.name)")
            assert "PD soft (Kp 100) median" in band and "PD stiff (Kp 400) 5-95 %" in band
            box = page.evaluate("document.getElementById('box-j0').data.map(t => t.y.length)")
            assert box == [8, 8]
            # the Spearman table: rms rises with the mass for both controllers
            rho = page.evaluate(
                """[...document.querySelectorAll('table.metrics tr')]
                .map(r => [...r.cells].map(c => c.innerText))
                .filter(c => c[0] === 'robot.links[0].mass').map(c => parseFloat(c[3]))"""
            )
            assert len(rho) == 2 and all(r > 0.7 for r in rho)
            page.screenshot(path=str(tmp_path / "batch-report.png"), full_page=False)
            # a tuning's report: the history plot, one marker per trial, best so far falling
            code, stdout, stderr = invoke(
                "tune", ONE, "-c", "PD soft (Kp 100)", "--trials", "4", "--train", "1",
                "--heldout", "2", "--space", "gains.Kp=loguniform(50, 2000)", "-w", "0",
                "-o", str(tmp_path / "t"), "--json",
            )  # fmt: skip
            assert code == 0, stderr
            page.goto(Path(json.loads(stdout)["report"]).as_uri())
            page.wait_for_function(
                "document.body.getAttribute('data-rendered') !== null", timeout=60_000
            )
            hist = page.evaluate("document.getElementById('history').data.map(t => t.y)")
            values = [t["value"] for t in json.loads(stdout)["trials"]]
            assert hist[0] == pytest.approx(values, rel=1e-5)
            assert hist[1] == pytest.approx([min(values[: k + 1]) for k in range(4)], rel=1e-5)
        finally:
            b.close()
    assert problems == []


def test_the_table_opens_in_pandas_polars_and_duckdb(mc_dir):
    """The three queries of docs/batch.md, against numpy on the same column."""
    import numpy as np

    out, _ = mc_dir
    path = str(out / "runs.parquet")
    t = pq.read_table(path).to_pydict()
    want = {
        lb: float(
            np.median([x for x, c in zip(t["rms_0"], t["controller"], strict=True) if c == lb])
        )
        for lb in set(t["controller"])
    }
    pd = pytest.importorskip("pandas")
    df = pd.read_parquet(path)
    got = df[df.status == "ok"].groupby("controller")["rms_0"].median().to_dict()
    assert got == pytest.approx(want, rel=1e-12)
    pl = pytest.importorskip("polars")
    g = pl.read_parquet(path).group_by("controller").agg(pl.col("rms_0").median())
    assert dict(zip(g["controller"], g["rms_0"], strict=True)) == pytest.approx(want, rel=1e-12)
    duckdb = pytest.importorskip("duckdb")
    rows = duckdb.sql(
        "SELECT controller, median(rms_0), avg((status <> 'ok')::int) "
        f"FROM '{path}' GROUP BY controller"
    ).fetchall()
    assert {r[0]: r[1] for r in rows} == pytest.approx(want, rel=1e-12)
    assert all(r[2] == 0.0 for r in rows)


def test_tune_all_compares_with_equal_budgets(tmp_path):
    code, stdout, stderr = invoke(
        "tune", ONE, "--all", "--trials", "2", "--train", "1", "--heldout", "3",
        "--vary", "robot.links[0].mass=+-30%", "-w", "0", "-o", str(tmp_path / "all"), "--json",
    )  # fmt: skip
    assert code == 0, stderr
    info = json.loads(stdout)
    assert set(info["tuned"]) == {"PD soft (Kp 100)", "PD stiff (Kp 400)"}
    # the default space: every K* gain of each PD, one dimension each (scalar gains)
    for lb, t in info["tuned"].items():
        k = 0 if lb.startswith("PD soft") else 1
        assert sorted(t["best_params"]) == [
            f"controllers[{k}].gains.Kd",
            f"controllers[{k}].gains.Kp",
        ]
    assert info["paired"][0]["pairs"] == 3
    t = pq.read_table(tmp_path / "all" / "comparison.parquet").to_pydict()
    assert len(t["run_id"]) == 6
    html = Path(info["report"]).read_text()
    assert 'id="history"' in html and 'id="band-j0"' in html


# ------------------------------------------ 'never', 'not measurable', failed: kept apart


def _tables(html: str) -> list[str]:
    """The statistics tables of a report page (the page's time stamp lies outside)."""
    import re

    return re.findall(r'<table class="metrics".*?</table>', html, re.S)


@pytest.fixture(scope="module")
def never_dir(tmp_path_factory):
    """A PD leaves a steady error under a constant torque: its compensation time is inf
    (never recovered) on every plant; a PID recovers in about 0.86 s."""
    from armbench.io.scenarios import load_file
    from armbench.io.toml import write_document

    base = tmp_path_factory.mktemp("never")
    doc = load_file(ONE).doc
    doc["duration"] = 5.0
    doc["events"] = [{"kind": "torque_step", "t": 3.0, "joint": 0, "torque": 5.0}]
    doc["controllers"].append(
        {"name": "pid", "label": "PID", "gains": {"Kp": 400.0, "Ki": 4000.0, "Kd": 40.0}}
    )
    write_document(base / "step.toml", doc)
    out = base / "b"
    code, stdout, stderr = invoke(
        "mc", str(base / "step.toml"), "-n", "3", "--vary", "robot.links[0].mass=+-10%",
        "--metric", "compensation_time", "-w", "0", "-o", str(out), "--json",
    )  # fmt: skip
    assert code == 0, stderr
    return base, out, json.loads(stdout)


def test_never_is_counted_in_the_table_json_and_verdicts(never_dir):
    base, out, info = never_dir
    t = pq.read_table(out / "runs.parquet").to_pydict()
    ct = dict(zip(t["run_id"], t["compensation_time_0"], strict=True))
    assert [ct[f"p0-s{i}-c0"] for i in range(3)] == [float("inf")] * 3  # inf in Parquet
    assert all(0.5 < ct[f"p0-s{i}-c2"] < 1.2 for i in range(3))
    pd_soft = info["summary"]["PD soft (Kp 100)"]["compensation_time"][0]
    assert pd_soft["median"] == "inf" and pd_soft["p5"] == "inf"  # JSON: the string "inf"
    assert (pd_soft["never"], pd_soft["runs"], pd_soft["value"]) == (3, 3, 0)
    pid = info["summary"]["PID"]["compensation_time"][0]
    assert pid["never"] == 0 and pid["median"] == pytest.approx(
        sorted(ct[f"p0-s{i}-c2"] for i in range(3))[1]
    )
    by = {(p["a"], p["b"]): p for p in info["paired"]}
    vs = by[("PD soft (Kp 100)", "PID")]
    assert vs["better"] == "PID" and vs["basis"] == "median" and vs["never_a"] == 3
    assert vs["median_diff"] == "inf" and vs["finite_pairs"] == 0 and vs["rests_on_never"]
    both = by[("PD soft (Kp 100)", "PD stiff (Kp 400)")]
    assert both["both_never"] == 3 and both["better"] == "tie"
    # the terminal output: the same folder again (nothing to run), printed for people
    r = runner.invoke(app, [
        "mc", str(base / "step.toml"), "-n", "3", "--vary", "robot.links[0].mass=+-10%",
        "--metric", "compensation_time", "-w", "0", "-o", str(out), "--no-report",
    ], env={"COLUMNS": "250"})  # fmt: skip
    assert r.exit_code == 0, r.stderr
    lines = r.stdout.splitlines()
    soft = next(ln for ln in lines if ln.lstrip("│ ").startswith("PD soft"))
    assert "never" in soft and "3/3 (100 %)" in soft
    verdict = " ".join(ln for ln in lines if "PD soft (Kp 100) - PID" in ln)
    assert "PID better" in verdict and "3 where only PD soft (Kp 100) never" in verdict
    assert "the verdict rests on them: no sample where both are finite" in verdict
    assert "= +inf [+inf, +inf] (median)" in verdict
    html = (out / "report.html").read_text()
    assert "never" in _tables(html)[0]


def test_print_summary_shows_each_kind_beside_the_median():
    """A synthetic table with a known answer: 16 nevers, one not measurable, one failed,
    one without the metric, one finite recovery faster than B's on that sample."""
    import io

    from rich.console import Console

    from armbench.analysis.stats import paired, summarize
    from armbench.cli.batch import _print_summary, _Ui

    inf, nan = float("inf"), float("nan")
    a = [inf] * 16 + [10.33, nan, None, None]
    cols: dict[str, list] = {k: [] for k in ("run_id", "point", "sample", "controller",
                                             "status", "compensation_time_0")}  # fmt: skip
    for i in range(20):
        for lb, v, st in (("A", a[i], "diverged" if i == 18 else "ok"), ("B", 1.0 + i, "ok")):
            for k, x in zip(cols, (f"{lb}{i}", 0, i, lb, st, v), strict=True):
                cols[k].append(x)
    ui = _Ui(False, False, False)
    buf = io.StringIO()
    ui.out = Console(file=buf, width=250, highlight=False)
    m = "compensation_time"
    _print_summary(ui, summarize(cols, metrics=[m]), paired(cols, metric=m), m)
    text = buf.getvalue()
    row_a = next(ln for ln in text.splitlines() if ln.lstrip("│ ").startswith("A "))
    assert "never" in row_a and "16/20 (80 %)" in row_a  # the median is never, 16 of 20
    assert "1/20 (5 %)" in row_a and "19/20" in row_a  # not measurable, n/a; ok runs
    assert "10.33" not in row_a  # the old answer: the median of the one finite run
    assert "B better" in text and "the 1 sample where both are finite say A better" in text
    assert "[never, never]" in row_a  # the median's interval
    assert "left out: 1 not measurable, 1 failed" in text


def test_report_rebuilds_a_batch_folder(mc_dir, never_dir, tmp_path):
    """armbench report DIR on a batch folder: report.html again, with the same tables."""
    for src, extra in ((mc_dir[0], []), (never_dir[1], ["--metric", "compensation_time"])):
        d = tmp_path / src.parent.name
        shutil.copytree(src, d)
        before = _tables((d / "report.html").read_text())
        assert len(before) >= 3
        (d / "report.html").unlink()
        code, stdout, stderr = invoke("report", str(d), *extra, "--json")
        assert code == 0, stderr
        assert json.loads(stdout) == {"report": str(d / "report.html"), "kind": "batch"}
        assert _tables((d / "report.html").read_text()) == before
    # elsewhere with --out; --metric is refused for a run folder, a bad metric named
    code, stdout, stderr = invoke("report", str(d), "--metric", "compensation_time",
                                  "-o", str(tmp_path / "elsewhere"))  # fmt: skip
    assert code == 0, stderr
    assert _tables((tmp_path / "elsewhere" / "report.html").read_text()) == before
    code, _, stderr = invoke("report", str(d), "--metric", "speed")
    assert code == 1 and "no column speed_0" in stderr
