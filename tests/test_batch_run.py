"""Monte Carlo and sweeps: rows independent of the worker count, the sampled plant in the
physics (a PD's steady error e = g(q) / Kp, with g from Pinocchio), divergence recorded,
resuming after SIGKILL row for row, and a folder from another scenario refused."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from armbench import batch
from armbench.batch.uncertainty import apply_robot_values
from armbench.io.scenarios import load_file
from armbench.util.errors import ValidationError

ROOT = Path(__file__).resolve().parents[1]
ONE = ROOT / "examples" / "pd-one-link.toml"
SCORBOT = ROOT / "examples" / "pid-scorbot-torque-step.toml"
UNC = {"robot.links[0].mass": "+-30%", "robot.links[0].Fv": "uniform(0.05, 0.2)"}


def rows(res):
    return res.table.drop_columns(["elapsed_s"])


def test_rows_do_not_depend_on_workers_and_follow_the_physics(tmp_path):
    r0 = batch.monte_carlo(ONE, UNC, 6, seed=3, out=tmp_path / "w0", workers=0)
    r2 = batch.monte_carlo(ONE, UNC, 6, seed=3, out=tmp_path / "w2", workers=2)
    assert rows(r0).equals(rows(r2))
    t = r0.table.to_pydict()
    assert t["run_id"][:4] == ["p0-s0-c0", "p0-s0-c1", "p0-s1-c0", "p0-s1-c1"]
    assert set(t["status"]) == {"ok"}
    # both controllers of a sample saw the same plant and noise seed
    assert t["robot.links[0].mass"][0] == t["robot.links[0].mass"][1]
    assert t["seed"][0] == t["seed"][1] != t["seed"][2]
    # steady state of a PD without gravity compensation: Kp e = g(q_f - e), with g from
    # the sampled robot (Pinocchio), e read from the stored error trace at t = 2 s
    sset = load_file(ONE)
    robot0 = sset.scenarios[0].robot
    qf = sset.scenarios[0].reference.evaluate(2.0)[0][0]
    traces = pq.read_table(r0.path / "traces.parquet").to_pydict()
    for k, rid in enumerate(traces["run_id"]):
        i = t["run_id"].index(rid)
        kp = 100.0 if t["controller"][i].startswith("PD soft") else 400.0
        robot = apply_robot_values(
            robot0,
            {
                "robot.links[0].mass": t["robot.links[0].mass"][i],
                "robot.links[0].Fv": t["robot.links[0].Fv"][i],
            },
        )
        e = 0.0
        for _ in range(50):  # fixed point of e = g(qf - e) / Kp
            e = robot.gravity(np.array([qf - e]))[0] / kp
        e_sim = traces["e"][k][-1]
        assert e_sim == pytest.approx(e, rel=0.02), (rid, e_sim, e)
    # the error grows with the mass: a heavier link sags more (rank correlation 1)
    soft = [i for i in range(len(t["run_id"])) if t["controller"][i].startswith("PD soft")]
    m = [t["robot.links[0].mass"][i] for i in soft]
    e_end = [traces["e"][traces["run_id"].index(t["run_id"][i])][-1] for i in soft]
    assert np.argsort(m).tolist() == np.argsort(e_end).tolist()
    env = r0.envelopes.to_pydict()
    assert set(env["controller"]) == {"PD soft (Kp 100)", "PD stiff (Kp 400)"}
    assert all(a <= b <= c for a, b, c in zip(env["p5"], env["p50"], env["p95"], strict=True))


def test_divergence_is_a_recorded_status_and_the_batch_goes_on(tmp_path):
    res = batch.sweep(
        ONE, {"plant.max_speed": [1000.0, 0.5]}, controllers=[0, 1], out=tmp_path / "s", workers=0
    )
    t = res.table.to_pydict()
    assert t["status"] == ["ok", "ok", "diverged", "diverged"]
    assert "diverged at t =" in t["message"][2] and "bound 0.5" in t["message"][2]
    assert t["rms_0"][2] is None and np.isfinite(t["rms_0"][0])  # null, not NaN
    s = res.summary(["rms"], point=1)
    assert s["PD soft (Kp 100)"]["failure_rate"] == 1.0


def test_sweep_grid_and_whole_vectors(tmp_path):
    res = batch.sweep(
        SCORBOT,
        {
            "controllers[1].gains.Kp": [[400.0, 400.0, 300.0], [800.0, 800.0, 600.0]],
            "controllers[1].gains.Kd[0]": [10.0, 20.0],
        },
        out=tmp_path / "g",
        workers=0,
    )
    t = res.table.to_pydict()
    assert t["point"] == [0, 1, 2, 3]
    assert set(t["controller"]) == {"PID + gravity"}  # the axes' controller only
    assert [json.loads(v) for v in t["controllers[1].gains.Kp"]] == [
        [400.0, 400.0, 300.0],
        [400.0, 400.0, 300.0],
        [800.0, 800.0, 600.0],
        [800.0, 800.0, 600.0],
    ]
    assert t["controllers[1].gains.Kd[0]"] == [10.0, 20.0, 10.0, 20.0]
    # stiffer position gains track joint 1 better
    assert t["rms_1"][2] < t["rms_1"][0]
    with pytest.raises(ValidationError, match=r"controllers\[1\]\.gains\.Kx: no such key path"):
        batch.sweep(SCORBOT, {"controllers[1].gains.Kx": [1.0]}, workers=0, out=tmp_path / "x")


def test_another_scenario_or_plan_is_refused(tmp_path):
    out = tmp_path / "b"
    batch.monte_carlo(ONE, UNC, 2, out=out, workers=0)
    with pytest.raises(ValidationError, match="holds a batch of another scenario"):
        batch.monte_carlo(SCORBOT, {}, 2, out=out, workers=0)
    with pytest.raises(ValidationError, match="another uncertainty"):
        batch.monte_carlo(ONE, {"robot.links[0].mass": "+-10%"}, 2, out=out, workers=0)
    with pytest.raises(ValidationError, match="another seed"):
        batch.monte_carlo(ONE, UNC, 2, seed=9, out=out, workers=0)
    # the same batch again: nothing to run; more samples: only the new ones run
    again = batch.monte_carlo(ONE, UNC, 2, out=out, workers=0)
    assert again.executed == 0 and again.table.num_rows == 4
    more = batch.monte_carlo(ONE, UNC, 3, out=out, workers=0)
    assert more.executed == 2 and more.table.num_rows == 6
    with pytest.raises(ValidationError, match="samples: .* holds 3 samples"):
        batch.monte_carlo(ONE, UNC, 2, out=out, workers=0)


def _command(out: Path) -> list[str]:
    return [
        sys.executable, "-m", "armbench.cli", "mc", str(SCORBOT), "--samples", "40",
        "--vary", "robot.links[1].mass=+-20%", "--vary", "sensors.noise_q=uniform(0, 1e-4)",
        "--seed", "5", "--workers", "2", "--out", str(out), "--no-report", "--json",
    ]  # fmt: skip


def test_sigkill_and_resume_give_the_uninterrupted_table(tmp_path):
    whole = tmp_path / "whole"
    r = subprocess.run(_command(whole), capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["runs"] == 80
    cut = tmp_path / "cut"
    # the batch in its own process group: SIGKILL takes the parent and its pool workers
    p = subprocess.Popen(
        _command(cut), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True
    )
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline:
            parts = list((cut / "parts").glob("runs-*.parquet")) if (cut / "parts").exists() else []
            if parts:
                break
            time.sleep(0.05)
        assert parts, "no part written in time"
    finally:
        os.killpg(p.pid, signal.SIGKILL)
        p.wait(timeout=30)
    stored = sum(pq.read_table(f).num_rows for f in (cut / "parts").glob("runs-*.parquet"))
    assert 0 < stored < 80, stored
    assert not (cut / "runs.parquet").exists()
    r = subprocess.run(_command(cut), capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    info = json.loads(r.stdout)
    assert info["executed"] == 80 - stored
    a = pq.read_table(whole / "runs.parquet").drop_columns(["elapsed_s"])
    b = pq.read_table(cut / "runs.parquet").drop_columns(["elapsed_s"])
    assert b.num_rows == 80 and len(set(b.column("run_id").to_pylist())) == 80
    assert a.equals(b)
    assert not list((cut / "parts").glob("*.parquet"))
    shutil.rmtree(tmp_path, ignore_errors=True)


def test_timeseries_kept_on_request(tmp_path):
    from armbench.sim.result import load_result

    res = batch.monte_carlo(ONE, UNC, 1, out=tmp_path / "ts", workers=0, timeseries=True)
    run = load_result(tmp_path / "ts" / "timeseries" / "p0-s0-c1")
    t = res.table.to_pydict()
    assert run.metrics()["rms"][0] == pytest.approx(t["rms_0"][1], rel=1e-12)


def test_executor_sizes():
    from armbench.batch.run import PoolExecutor, executor

    with executor(0) as ex:
        assert type(ex).__name__ == "Executor"
    for k in (1, 2):
        with executor(k) as ex:
            assert isinstance(ex, PoolExecutor) and ex.workers == k
    with executor(None) as ex:
        assert ex.workers == (os.cpu_count() or 1)
    with pytest.raises(ValidationError, match="workers: must be >= 0"):
        executor(-1)


def test_integer_paths_run_next_to_float_paths_and_are_stored_as_integers(tmp_path):
    """sensors.delay (a choice) and sensors.bits (a uniform, rounded) with a mass: every
    run finishes, and the table keeps the integers as int64 columns."""
    import pyarrow as pa

    unc = {
        "sensors.delay": "choice(0, 2)",
        "robot.links[0].mass": "+-10%",
        "sensors.bits": "uniform(10, 14)",
    }
    res = batch.monte_carlo(ONE, unc, 3, seed=4, out=tmp_path / "i", workers=0)
    t = res.table
    assert set(t.column("status").to_pylist()) == {"ok"}
    assert t.schema.field("sensors.delay").type == pa.int64()
    assert t.schema.field("sensors.bits").type == pa.int64()
    assert t.schema.field("robot.links[0].mass").type == pa.float64()
    assert set(t.column("sensors.delay").to_pylist()) <= {0, 2}
    assert all(10 <= b <= 14 for b in t.column("sensors.bits").to_pylist())
    # the values in the table are those of sample i, for both controllers
    from armbench.batch.run import bind

    bound, _ = bind(ONE, unc)
    d = t.to_pydict()
    for r in range(t.num_rows):
        want = bound.values(4, d["sample"][r])
        assert {k: d[k][r] for k in unc} == want
