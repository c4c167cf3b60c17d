"""An identification's output folder: ``identification.json`` (:meth:`Identification.to_dict`:
every estimate with its interval, the covariance, how the derivatives were obtained, the
consistency report), ``base-parameters.csv`` (one row per base parameter) and
``uncertainty.toml`` (:mod:`armbench.identify.uncertainty`, for ``armbench mc``)."""

from __future__ import annotations

import csv
import io
import os
from pathlib import Path

from armbench.identify.estimate import Identification
from armbench.identify.uncertainty import write_uncertainty
from armbench.model.robot import Robot
from armbench.util.atomic import atomic_write_text
from armbench.util.json import dumps

__all__ = ["write_identification"]


def write_identification(
    out_dir: str | os.PathLike[str], result: Identification, robot: Robot
) -> dict[str, Path]:
    """Write the three files into ``out_dir`` (created); returns them by kind."""
    d = Path(out_dir)
    d.mkdir(parents=True, exist_ok=True)
    rows = result.rows()
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(rows[0]), lineterminator="\n")
    w.writeheader()
    w.writerows(rows)
    return {
        "json": atomic_write_text(
            d / "identification.json", dumps(result.to_dict(), indent=2) + "\n"
        ),
        "csv": atomic_write_text(d / "base-parameters.csv", buf.getvalue()),
        "uncertainty": write_uncertainty(d / "uncertainty.toml", result, robot),
    }
