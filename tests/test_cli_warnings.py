"""What a run warns of reaches the terminal as one line each (``warning: ...``) and the JSON
output's "warnings", not as Python's two-line warning with its source line."""

from __future__ import annotations

import json
from pathlib import Path

from typer.testing import CliRunner

from armbench.cli import app

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "hybrid-force-cartesian.toml"


def _stiff(tmp_path: Path) -> Path:
    # a wall stiff enough to be integrated stably but not accurately at 1 ms
    text = EXAMPLE.read_text()
    text = text.replace("ke = 1e4", "ke = 3e6", 1)
    f = tmp_path / "stiff.toml"
    f.write_text(text)
    return f


def test_a_run_warning_is_one_line(tmp_path):
    f = _stiff(tmp_path)
    r = CliRunner().invoke(app, ["run", str(f), "-o", str(tmp_path / "out"), "--no-figures"])
    assert r.exit_code == 0, r.output
    lines = [ln for ln in r.output.splitlines() if "accurately" in ln]
    assert lines and all(ln.startswith("warning: ") for ln in lines)
    assert "warnings.warn" not in r.output and "UserWarning" not in r.output
    r = CliRunner().invoke(
        app, ["run", str(f), "-o", str(tmp_path / "out2"), "--no-figures", "--json"]
    )
    doc = json.loads(r.stdout)
    assert any("accurately" in w for w in doc["warnings"])
