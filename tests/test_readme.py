"""The README's Python example runs as written, and its commands match .ci/run."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def test_readme_python_example_runs(tmp_path, monkeypatch):
    text = (ROOT / "README.md").read_text()
    code = re.search(r"```python\n(.*?)```", text, re.S).group(1)
    monkeypatch.chdir(tmp_path)
    env: dict = {}
    exec(compile(code, "README.md", "exec"), env)  # noqa: S102 - our own README
    rms = env["res"].metrics()["rms"]
    assert rms.shape == (3,) and np.all(np.isfinite(rms)) and np.all(rms < 0.1)
    assert (tmp_path / "my-run" / "timeseries.parquet").is_file()


def test_ci_runs_the_readme_test_command():
    readme = (ROOT / "README.md").read_text()
    ci = (ROOT / ".ci" / "run").read_text()
    cmd = next(ln.strip() for ln in readme.splitlines() if "pytest" in ln and "pip install" in ln)
    assert cmd in ci
