"""The report in a real browser: headless Chromium (Debian's ``chromium``) driven by
Playwright opens a generated report from disk and checks that it renders with no console
error, that plotly drew every plot with the expected traces, that the tables show the
runs' numbers and that an injected label stays inert. With ``ARMBENCH_UPDATE_SCREENSHOT=1``
it refreshes ``docs/img/report.png`` (the README's picture); otherwise the screenshot goes
to the test's temporary folder, so a test run never changes a tracked file.

Skipped, with the reason, when Chromium or the Playwright package is missing (CI needs
``apt-get install chromium`` and ``pip install playwright``; never ``playwright install``,
the system Chromium is used).
"""

from __future__ import annotations

import math
import os
import re
import shutil
import textwrap
import warnings
from pathlib import Path

import numpy as np
import pytest

from armbench import report as rp
from armbench.io import scenarios as sf

CHROMIUM = "/usr/bin/chromium"
ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]
ROOT = Path(__file__).resolve().parents[1]
SHOT = ROOT / "docs" / "img" / "report.png"
EVIL = "<img src=x onerror=alert(2)><script>alert(1)</script>"
# performance notes of headless Chromium's software WebGL (the 3-D arm figures), not
# problems of the page
RENDERER_NOTES = re.compile(r"GL Driver Message|GPU stall due to ReadPixels|willReadFrequently")

try:
    from playwright.sync_api import sync_playwright
except ImportError:  # pragma: no cover - depends on the machine
    sync_playwright = None

_MISSING = (
    "the playwright Python package (pip install -e '.[test]')"
    if sync_playwright is None
    else "Chromium (sudo apt-get install -y chromium, as .ci/run does)"
    if not Path(CHROMIUM).is_file() and shutil.which("chromium") is None
    else None
)
if _MISSING is not None:  # loud: a warning in every pytest summary, with the fix
    warnings.warn(
        f"the report's browser tests are SKIPPED: {_MISSING} is missing; install it and "
        "rerun, or run .ci/run, which installs both",
        pytest.PytestWarning,
        stacklevel=1,
    )

pytestmark = [
    pytest.mark.skipif(
        sync_playwright is None,
        reason="the playwright Python package is not installed (pip install playwright)",
    ),
    pytest.mark.skipif(
        not Path(CHROMIUM).is_file() and shutil.which("chromium") is None,
        reason=f"Chromium is not installed at {CHROMIUM} (apt-get install chromium)",
    ),
]


@pytest.fixture(scope="module")
def browser_page(tmp_path_factory):
    profile = tmp_path_factory.mktemp("chromium-profile")
    exe = CHROMIUM if Path(CHROMIUM).is_file() else shutil.which("chromium")
    with sync_playwright() as p:
        ctx = p.chromium.launch_persistent_context(
            str(profile),
            executable_path=exe,
            args=ARGS,
            headless=True,
            viewport={"width": 1400, "height": 1000},
        )
        try:
            yield ctx
        finally:
            ctx.close()


def open_report(ctx, path: Path):
    page = ctx.new_page()
    problems: list[str] = []
    dialogs: list[str] = []
    page.on(
        "console",
        lambda m: (
            problems.append(f"{m.type}: {m.text}")
            if m.type in ("error", "warning") and not RENDERER_NOTES.search(m.text)
            else None
        ),
    )
    page.on("pageerror", lambda e: problems.append(f"pageerror: {e}"))
    page.on("dialog", lambda d: (dialogs.append(d.message), d.dismiss()))
    page.on(
        "request",
        lambda r: (
            None
            if r.url.startswith(("file:", "data:"))
            else problems.append(f"network request: {r.url}")
        ),
    )
    page.goto(path.as_uri())
    page.wait_for_function("document.body.getAttribute('data-rendered') !== null", timeout=60_000)
    return page, problems, dialogs


def test_report_renders_in_chromium(browser_page, tmp_path):
    example = ROOT / "examples" / "payload-grasp.toml"
    sset = sf.load_file(example)
    results = sf.simulate_all(sset)
    path = rp.build_report(
        tmp_path,
        results,
        title=sset.name,
        scenario=sset,
        notes=sset.description,
        figures=False,
        csv=False,
    )
    page, problems, dialogs = open_report(browser_page, path)
    assert problems == [] and dialogs == []
    n_plots = page.evaluate("document.querySelectorAll('div.plot').length")
    assert n_plots == 3 * 5  # 3 joints x (position, error, voltage, torque, current)
    assert page.evaluate("document.body.getAttribute('data-rendered')") == str(n_plots)
    # plotly drew each plot: its svg is there and holds one path per trace
    drawn = page.evaluate(
        """Array.from(document.querySelectorAll('div.plot')).map(d => ({
             id: d.id, svg: d.querySelectorAll('svg.main-svg').length,
             traces: d.data ? d.data.length : 0,
             lines: d.querySelectorAll('g.scatterlayer g.trace path.js-line').length}))"""
    )
    for d in drawn:
        expected = 3 if d["id"].endswith("-q") else 2  # the reference + two runs
        assert d["svg"] >= 1 and d["traces"] == expected and d["lines"] == expected, d
    # the event (the grasp at 0.6 s) is a vertical line on every plot
    shapes = page.evaluate("document.getElementById('plot-j2-e').layout.shapes")
    assert [s["x0"] for s in shapes] == [0.6]
    # the tables show the runs' numbers, the best one marked
    cells = page.evaluate(
        """Array.from(document.querySelectorAll('table.metrics[data-title^="RMS"] tbody tr'))
             .map(tr => Array.from(tr.children).map(td => [td.innerText, td.className]))"""
    )
    for row, (label, res) in zip(cells, results.items(), strict=True):
        assert row[0][0] == label
        rms = np.sqrt(np.mean((res.q_ref - res.q) ** 2, axis=0))
        assert [c[0] for c in row[1:]] == [f"{v:.4g}" for v in rms]
    best = [r[0][0] for r in cells if "best" in r[3][1]]  # the last joint's column
    last = {lb: float(np.sqrt(np.mean(r.e[:, 2] ** 2))) for lb, r in results.items()}
    assert best == [min(last, key=last.get)]
    # a picture for the README: the first joint's plots with the header and tables above
    page.set_viewport_size({"width": 1400, "height": 1000})
    page.evaluate("document.getElementById('plots').scrollIntoView()")
    page.wait_for_timeout(300)
    shot = SHOT if os.environ.get("ARMBENCH_UPDATE_SCREENSHOT") == "1" else tmp_path / "report.png"
    page.screenshot(path=str(shot))
    assert shot.stat().st_size > 50_000
    page.close()


def test_arm_motion_plays_and_follows_the_slider(browser_page, tmp_path):
    """One animated stick figure per run: its frames are the arm's forward kinematics
    (checked against Robot.fk), the slider shows a chosen instant, play moves on, pause
    stops."""
    from armbench.model import robots

    sset = sf.load_file(ROOT / "examples" / "pd-one-link.toml")
    results = sf.simulate_all(sset)
    path = rp.build_report(tmp_path, results, title="arms", scenario=sset, figures=False)
    page, problems, dialogs = open_report(browser_page, path)
    assert problems == [] and dialogs == []
    assert page.evaluate("document.body.getAttribute('data-arms')") == str(len(results))
    page.wait_for_function(
        "Array.from(document.querySelectorAll('div.arm3d'))"
        ".every(d => d._transitionData && d._transitionData._frames.length > 0)",
        timeout=60_000,
    )
    robot = robots.load("one-link")
    res = results[next(iter(results))]
    frames = page.evaluate("document.getElementById('arm-0')._transitionData._frames.length")
    assert frames == 120
    # frame k of the figure is the arm at the k-th of 120 evenly spaced samples
    k = 60
    page.evaluate(
        "Plotly.animate('arm-0', ['60'], {mode: 'immediate', frame: {duration: 0, redraw: true},"
        " transition: {duration: 0}})"
    )
    page.wait_for_timeout(300)
    xyz = page.evaluate(
        "(() => { const t = document.getElementById('arm-0').data[2];"
        " return [Array.from(t.x), Array.from(t.y), Array.from(t.z)]; })()"
    )
    i = int(round(k * (res.t.size - 1) / (frames - 1)))
    tip = robot.fk(res.q[i])[:3, 3]
    np.testing.assert_allclose([c[-1] for c in xyz], tip, atol=1e-4)
    # reference path: fk of q_ref, last point at the end of the run
    ref = page.evaluate(
        "(() => { const t = document.getElementById('arm-0').data[0];"
        " return [t.x[t.x.length - 1], t.y[t.y.length - 1], t.z[t.z.length - 1]]; })()"
    )
    np.testing.assert_allclose(ref, robot.fk(res.q_ref[-1])[:3, 3], atol=1e-4)
    # play, then pause: the slider moves on and then stays
    page.evaluate("Plotly.animate('arm-0', ['0'], {mode: 'immediate', frame: {duration: 0}})")
    page.locator("#arm-0 .updatemenu-button").nth(0).click()
    page.wait_for_timeout(1500)
    page.locator("#arm-0 .updatemenu-button").nth(1).click()
    page.wait_for_timeout(300)
    at = page.evaluate("document.getElementById('arm-0').layout.sliders[0].active")
    page.wait_for_timeout(800)
    assert 0 < at == page.evaluate("document.getElementById('arm-0').layout.sliders[0].active")
    page.close()


def test_injected_strings_stay_inert(browser_page, tmp_path):
    doc = textwrap.dedent(
        f"""
        name = "{EVIL}"
        description = "{EVIL}"
        duration = 0.2
        [robot]
        name = "one-link"
        [reference]
        kind = "step"
        q0 = [0.0]
        qf = [0.1]
        t_step = 0.05
        [[events]]
        kind = "torque_pulse"
        t = 0.1
        torque = 1.0
        width = 0.02
        [[controllers]]
        name = "pd"
        label = "{EVIL}"
        gains = {{ Kp = 100.0, Kd = 20.0 }}
        """
    )
    (tmp_path / "evil.toml").write_text(doc)
    sset = sf.load_file(tmp_path / "evil.toml")
    results = sf.simulate_all(sset)
    path = rp.build_report(
        tmp_path / "r",
        results,
        title=EVIL,
        scenario=sset,
        notes=EVIL,
        figures=False,
        csv=False,
    )
    page, problems, dialogs = open_report(browser_page, path)
    assert dialogs == [] and problems == []
    # the text is shown literally, not turned into elements
    assert page.evaluate("document.querySelectorAll('img').length") == 0
    assert page.evaluate("document.querySelectorAll('script').length") == 3
    assert page.evaluate("document.title") == EVIL
    assert EVIL in page.evaluate("document.querySelector('header h1').innerText")
    legend = page.evaluate(
        "Array.from(document.querySelectorAll('#plot-j0-q .legendtext')).map(t => t.textContent)"
    )
    assert legend == ["reference", EVIL]
    # the pulse is drawn as a shaded interval [t, t + width]
    shapes = page.evaluate("document.getElementById('plot-j0-q').layout.shapes")
    rect = next(s for s in shapes if s["type"] == "rect")
    assert math.isclose(rect["x0"], 0.1) and math.isclose(rect["x1"], 0.12)
    page.close()


def test_a_contact_run_shows_its_force_and_penetration(browser_page, tmp_path):
    sset = sf.load_file(ROOT / "examples" / "hybrid-force-cartesian.toml")
    results = sf.simulate_all(sset)
    path = rp.build_report(tmp_path, results, title=sset.name, scenario=sset, figures=True)
    assert (tmp_path / "figures" / "contact.png").stat().st_size > 20_000
    page, problems, dialogs = open_report(browser_page, path)
    assert problems == [] and dialogs == []
    drawn = page.evaluate(
        """['plot-contact-force', 'plot-contact-depth'].map(id => {
             const d = document.getElementById(id);
             return {traces: d.data.length, y: d.data[0].y,
                     lines: d.querySelectorAll('g.scatterlayer g.trace path.js-line').length};
           })"""
    )
    n = len(results)
    assert [d["traces"] for d in drawn] == [2 * n, n]  # force and sensor per run; depth
    assert all(d["lines"] == d["traces"] for d in drawn)
    res = next(iter(results.values()))
    # the plotted force is the environment's push along the wall normal (here -y): the
    # 20 N set-point at the end of the run
    assert drawn[0]["y"][-1] == pytest.approx(float(res.contact["F"][-1] @ [0, -1, 0]), rel=1e-3)
    assert 15.0 < drawn[0]["y"][-1] < 25.0
    page.close()
