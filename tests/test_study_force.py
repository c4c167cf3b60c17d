"""Study ``force`` (short variant): every case runs, the figures it reports match the
closed forms the cases name, and the adaptive law beats the fixed one under unknown
stiffness."""

from __future__ import annotations

import math

import numpy as np
import pytest

from armbench import studies
from armbench.studies.force import force_metrics


@pytest.fixture(scope="module")
def study():
    return studies.run("force", short=True, figures=True)


def _row(study, prefix):
    tbl = study.table("Force control")
    for r in tbl["rows"]:
        if r[0].startswith(prefix):
            return dict(zip(tbl["columns"], r, strict=True))
    raise KeyError(prefix)


def test_registered_and_every_case_reported(study):
    assert "force" in studies.names()
    assert len(study.results) == 5 and "force" in study.figures
    assert all(res.contact for res in study.results.values())


def test_closed_forms_in_the_table(study):
    for prefix in ("mass-spring", "example-8.5", "hybrid", "unknown ke / fixed"):
        row = _row(study, prefix)
        assert row["final f [N]"] == pytest.approx(row["closed form [N]"], rel=2e-3), prefix
    assert "max |f - analytic 2nd order| [N]: 0.00" in study.notes


def test_adaptive_beats_fixed_under_unknown_stiffness(study):
    fixed, adaptive = _row(study, "unknown ke / fixed"), _row(study, "unknown ke / adaptive")
    assert abs(adaptive["final f [N]"] - 10.0) < 1e-3 * 10.0
    assert abs(fixed["final f [N]"] - 10.0) > 5.0  # the fixed scheme keeps Eq. 8.107's error
    assert adaptive["force RMS error [N]"] < fixed["force RMS error [N]"]
    assert math.isnan(fixed["settling (2 %) [s]"]) and adaptive["settling (2 %) [s]"] < 1.5


def test_force_metrics_on_a_known_signal():
    t = np.linspace(0.0, 1.0, 1001)
    f_d = np.full_like(t, 10.0)
    f = np.where(t < 0.1, 0.0, 10.0 * (1 - np.exp(-(t - 0.1) / 0.05)))
    m = force_metrics(t, f, f_d)
    assert m["contact"] == pytest.approx(0.101, abs=1e-9)  # first sample with f > 0
    # within 2 % once exp(-(t - 0.1) / 0.05) <= 0.02: 0.05 ln 50 after contact
    assert m["settling"] == pytest.approx(0.05 * math.log(50) - 0.001, abs=1.5e-3)
    assert m["peak"] == pytest.approx(f.max()) and m["final"] == f[-1]
    e = (f_d - f)[t >= 0.101 - 1e-12]
    assert m["rms"] == pytest.approx(float(np.sqrt(np.mean(e**2))))
