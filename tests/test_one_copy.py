"""Each helper written once (a source scan): 0.2 had choice() four times with two argument
orders, the hand Cholesky twice and the adaptive laws' projected-gradient update twice."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "armbench"


def _where(pattern: str) -> list[str]:
    rx = re.compile(pattern, re.M)
    return sorted(
        f"{p.relative_to(SRC)}" for p in SRC.rglob("*.py") for _ in rx.finditer(p.read_text())
    )


@pytest.mark.parametrize(
    "pattern, home",
    [
        (r"^def _?choice\(", "util/validate.py"),
        (r"L\[i, i\] = (math|np)\.sqrt\(", "util/linalg.py"),  # the Cholesky factor's diagonal
        (r"out\[k\] = theta\[k\] \+ gT\[k\] \* acc", "control/adaptive.py"),  # projected update
        (r"co \+ ax0 \* ax0 \* t", "model/chain.py"),  # the joint rotation
    ],
)
def test_written_once(pattern: str, home: str) -> None:
    assert _where(pattern) == [home]
