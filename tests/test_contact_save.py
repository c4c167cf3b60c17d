"""A contact run's log and its environment survive Result.save / load_result: the force,
the sensor's reading, the tool point, the penetration and the peak over the integration
stages, and the environment and force sensor in the summary (a stored run can be
re-reported and rerun)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import armbench as ab
from armbench.io.scenarios import load_file
from armbench.sim.result import load_result
from armbench.util.errors import ValidationError

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "hybrid-force-cartesian.toml"


@pytest.fixture(scope="module")
def run() -> ab.Result:
    sc = load_file(EXAMPLE).scenarios[0]
    return ab.simulate(sc.replace(duration=1.0, events=()))


def test_the_contact_log_round_trips(run, tmp_path):
    assert set(run.contact) == {"F", "F_meas", "x", "depth", "F_peak"}
    assert np.max(np.abs(run.contact["F"])) > 1.0  # it pushed on the wall
    run.save(tmp_path)
    back = load_result(tmp_path)
    assert set(back.contact) == set(run.contact)
    for k, v in run.contact.items():
        np.testing.assert_array_equal(back.contact[k], v, err_msg=k)
    assert back.summary == run.summary
    env = back.summary.environment
    assert env["class"] == "Environment" and env["normal"] == [0.0, -1.0, 0.0]
    assert back.summary.force_sensor["class"] == "ForceSensor"


def test_a_free_run_writes_no_contact_log(tmp_path):
    sc = load_file(EXAMPLE).scenarios[0]
    r = ab.simulate(sc.replace(duration=0.2, environment=None, events=()))
    r.save(tmp_path)
    assert not (tmp_path / "contact.parquet").exists() and load_result(tmp_path).contact == {}
    assert r.summary.environment == {}


def test_a_damaged_contact_log_is_named(run, tmp_path):
    run.save(tmp_path)
    (tmp_path / "contact.parquet").write_bytes(b"not parquet")
    with pytest.raises(ValidationError, match="contact.parquet"):
        load_result(tmp_path)
