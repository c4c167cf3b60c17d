"""A real dask.distributed cluster on 127.0.0.1: a ``dask scheduler`` and two ``dask
worker`` processes (subprocesses). A 20-sample batch through them gives the local pool's
table; one worker killed (SIGKILL) mid-batch loses and duplicates no run. Skipped, with
the reason, only when the scheduler or the workers cannot start."""

from __future__ import annotations

import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from armbench import batch

ROOT = Path(__file__).resolve().parents[1]
SCORBOT = ROOT / "examples" / "pid-scorbot-torque-step.toml"
UNC = {"robot.links[1].mass": "+-20%", "sensors.noise_q": "uniform(0, 1e-4)"}
DASK = shutil.which("dask", path=str(Path(sys.executable).parent)) or shutil.which("dask")

pytestmark = pytest.mark.skipif(DASK is None, reason="the dask command is not installed")


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def cluster(tmp_path):
    port = free_port()
    addr = f"tcp://127.0.0.1:{port}"
    env = {**os.environ, "DASK_DISTRIBUTED__WORKER__DAEMON": "False"}
    procs: dict[str, subprocess.Popen] = {}
    logs = {}

    def start(name: str, args: list[str]) -> None:
        logs[name] = open(tmp_path / f"{name}.log", "w")
        procs[name] = subprocess.Popen(
            [DASK, *args], stdout=logs[name], stderr=subprocess.STDOUT, env=env, cwd=tmp_path
        )

    start("scheduler", ["scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"])
    for w in ("w1", "w2"):
        start(
            w,
            [
                "worker", addr, "--nthreads", "1", "--no-nanny", "--no-dashboard",
                "--host", "127.0.0.1", "--name", w,
            ],
        )  # fmt: skip
    try:
        from distributed import Client

        try:
            with Client(addr, timeout=30) as c:
                c.wait_for_workers(2, timeout=45)
        except Exception as e:  # the one reason to skip: no cluster to test on
            text = (tmp_path / "scheduler.log").read_text()[-2000:]
            pytest.skip(f"dask could not start on 127.0.0.1: {e}\n{text}")
        yield addr, procs
    finally:
        for p in procs.values():
            if p.poll() is None:
                p.send_signal(signal.SIGTERM)
        for p in procs.values():
            try:
                p.wait(timeout=15)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait(timeout=5)
        for f in logs.values():
            f.close()


def differing(res, expect) -> str:
    got = res.table.drop_columns(["elapsed_s"])
    if got.num_rows != expect.num_rows:
        return f"{got.num_rows} rows, expected {expect.num_rows}"
    cols = [c for c in expect.column_names if not got.column(c).equals(expect.column(c))]
    return f"columns that differ: {cols}; status: {got.column('status').to_pylist()}"


def test_dask_cluster_gives_the_local_table_and_survives_a_lost_worker(cluster, tmp_path):
    addr, procs = cluster
    t0 = time.monotonic()
    local = batch.monte_carlo(SCORBOT, UNC, 20, seed=4, out=tmp_path / "local", workers=2)
    remote = batch.monte_carlo(SCORBOT, UNC, 20, seed=4, out=tmp_path / "dask1", dask=addr)
    expect = local.table.drop_columns(["elapsed_s"])
    assert remote.table.drop_columns(["elapsed_s"]).equals(expect), differing(remote, expect)

    killed = {}

    def kill_one(row, done, total):
        if done == 4 and not killed:
            procs["w1"].send_signal(signal.SIGKILL)  # mid-batch, with tasks queued on it
            procs["w1"].wait(timeout=10)
            killed["at"] = done

    res = batch.monte_carlo(
        SCORBOT, UNC, 20, seed=4, out=tmp_path / "dask2", dask=addr, progress=kill_one
    )
    assert killed["at"] == 4 and procs["w1"].returncode == -signal.SIGKILL
    ids = res.table.column("run_id").to_pylist()
    assert len(ids) == 40 and len(set(ids)) == 40
    assert res.table.drop_columns(["elapsed_s"]).equals(expect), differing(res, expect)
    assert time.monotonic() - t0 < 90
