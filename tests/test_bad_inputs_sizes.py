"""Batches too large to start (issue "Batches without silent wrong answers"): an absurd
sample count, a sweep whose axes multiply past the limit, a tuning budget, a worker count
far above the cores, control steps and result bytes over their limits.

Each is refused through the real command line in one ``error:`` line naming the option,
with the figure computed and the variable that raises the limit, and before any work: no
job built, no kernel warmed, no worker forked, no batch folder written (the ``no_work``
fixture makes each of those fail the test). A batch at the limits runs.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import pyarrow.parquet as pq
import pytest
from test_bad_inputs import invoke, one_clear_line

from armbench import batch
from armbench.util.limits import LimitError, check_workers, cores

ONE = str(Path(__file__).resolve().parents[1] / "examples" / "pd-one-link.toml")
SOFT = "PD soft (Kp 100)"  # the file's first controller; the second is "PD stiff (Kp 400)"
DURATION, TS = 2.0, 0.001  # the file's duration and its (default) control period
STEPS = round(DURATION / TS)


def values(k: int, start: float = 1.0) -> str:
    return "[" + ", ".join(str(start + i) for i in range(k)) + "]"


class WorkStarted(AssertionError):
    pass


@pytest.fixture
def no_work(monkeypatch):
    """Every way a batch starts working, recorded and stopped."""
    import importlib

    # by name: the package's own ``tune`` and ``sweep`` (functions) hide the modules
    run, store, tune = (
        importlib.import_module(f"armbench.batch.{m}") for m in ("run", "store", "tune")
    )

    started: list[str] = []

    def stop(name):
        def f(*a, **k):
            started.append(name)
            raise WorkStarted(name)

        return f

    for mod, name in [
        (run, "warm"),
        (tune, "warm"),
        (run, "sample_jobs"),
        (tune, "sample_jobs"),
        (run, "apply_robot_values"),  # a sweep's per-point check, after its grid is built
    ]:
        monkeypatch.setattr(mod, name, stop(f"{mod.__name__}.{name}"))
    monkeypatch.setattr(run.PoolExecutor, "__init__", stop("PoolExecutor"))
    monkeypatch.setattr(run.DaskExecutor, "__init__", stop("DaskExecutor"))
    monkeypatch.setattr(store.BatchStore, "open", stop("BatchStore.open"))
    return started


# (id, arguments after the scenario, environment, what the one line must hold)
CASES = [
    (
        "mc-samples",
        ["mc", ONE, "-n", "1000000000000"],
        {},
        ("--samples", "1000000000000 samples x 2 controllers", "= 2000000000000 runs",
         "over the limit of 1000000", "ARMBENCH_MAX_RUNS"),
    ),
    (
        "sweep-product-of-axes",
        ["sweep", ONE, "--set", f"controllers[0].gains.Kp={values(1000, 50)}",
         "--set", f"controllers[0].gains.Kd={values(1000, 5)}",
         "--set", "sensors.noise_q=[0.0, 1e-5]"],
        {},
        ("--set", "1000 x 1000 x 2 values", "controllers[0].gains.Kp", "sensors.noise_q",
         "2000000 points x 1 sample x 2 controllers", "= 4000000 runs", "ARMBENCH_MAX_RUNS"),
    ),
    (
        "sweep-samples",
        ["sweep", ONE, "--set", "controllers[0].gains.Kp=[100, 200]", "-n", "600000"],
        {},
        ("--samples", "2 points x 600000 samples x 1 controller", "= 1200000 runs"),
    ),
    (
        "tune-trials",
        ["tune", ONE, "-c", SOFT, "--trials", "100000", "--train", "100"],
        {},
        ("--trials", "100000 trials x 100 training samples + 2 x 30 held-out samples",
         "= 10000060 runs", "ARMBENCH_MAX_RUNS"),
    ),
    (
        "tune-all-heldout",
        ["tune", ONE, "--all", "--trials", "10", "--train", "10", "--heldout", "600000"],
        {},
        ("--heldout", "x 2 controllers", f"= {2 * (10 * 10 + 2 * 600000)} runs"),
    ),
    (
        "mc-steps",
        ["mc", ONE, "-n", "300"],
        {"ARMBENCH_MAX_STEPS": "1e6"},
        ("--samples", f"600 runs x 2 s / Ts {TS:g} s = {600 * STEPS} control steps",
         "over the limit of 1000000", "ARMBENCH_MAX_STEPS"),
    ),
    (
        "mc-result-bytes",
        ["mc", ONE, "-n", "300"],
        {"ARMBENCH_MAX_RESULT_BYTES": "100k"},
        ("--samples", "600 rows x", "bytes of results", "over the limit of 100.0 KiB",
         "ARMBENCH_MAX_RESULT_BYTES"),
    ),
    (
        "limit-not-a-number",
        ["mc", ONE, "-n", "2"],
        {"ARMBENCH_MAX_RUNS": "lots"},
        ("ARMBENCH_MAX_RUNS: must be a positive integer", "'lots'"),
    ),
]  # fmt: skip


@pytest.mark.parametrize(
    ("args", "env", "expected"), [c[1:] for c in CASES], ids=[c[0] for c in CASES]
)
def test_an_oversized_batch_is_refused_before_any_work(tmp_path, no_work, args, env, expected):
    out = tmp_path / "out"
    r = invoke(*args, "-o", out, "-w", "0", env=env)
    one_clear_line(r, expected)
    assert no_work == []
    assert not out.exists()


def test_the_result_bytes_figure_is_rows_times_a_row_of_metrics_and_trace(tmp_path, no_work):
    r = invoke(
        "mc", ONE, "-n", "300", "-o", tmp_path / "o", env={"ARMBENCH_MAX_RESULT_BYTES": "1k"}
    )
    one_clear_line(r, "--samples")
    m = re.search(r"600 rows x (\d+) bytes .* = (\d+) bytes of results", r.stderr)
    assert m, r.stderr
    per_row, total = int(m.group(1)), int(m.group(2))
    assert total == 600 * per_row
    # one joint: 11 float64 metrics and a 241-point float32 error trace, plus the ids and
    # the label; not the whole time series (2001 samples), not nothing
    assert 11 * 8 + 241 * 4 < per_row < 11 * 8 + 241 * 4 + 200


@pytest.mark.parametrize(
    "args",
    [
        ["mc", ONE, "-n", "2"],
        ["sweep", ONE, "--set", "controllers[0].gains.Kp=[100, 200]"],
        ["tune", ONE, "-c", SOFT, "--trials", "2", "--train", "1", "--heldout", "1"],
        ["tune", ONE, "--all", "--trials", "2", "--train", "1", "--heldout", "1"],
        ["mc", ONE, "-n", "2", "--dask", "local"],
    ],
    ids=["mc", "sweep", "tune", "tune-all", "dask-local"],
)
def test_workers_far_above_the_cores_are_refused_naming_the_cores(tmp_path, no_work, args):
    out = tmp_path / "out"
    k = 4 * cores() + 1
    r = invoke(*args, "-o", out, "-w", k)
    one_clear_line(
        r,
        ("--workers", f"{k} worker processes", f"over the limit of {4 * cores()}",
         f"4 per core on {cores()} cores", "ARMBENCH_MAX_WORKERS"),
    )  # fmt: skip
    assert no_work == []
    assert not out.exists()


def test_json_mode_gives_the_same_line(tmp_path, no_work):
    r = invoke("mc", ONE, "-n", "1000000000000", "-o", tmp_path / "o", "--json")
    assert r.exit_code == 1
    err = json.loads(r.stdout)
    assert err["type"] == "LimitError"
    assert err["error"].startswith("--samples: ") and "2000000000000 runs" in err["error"]
    assert no_work == []


def test_the_library_names_its_own_argument():
    with pytest.raises(LimitError) as e:
        batch.monte_carlo(ONE, None, 10**12, workers=0)
    assert e.value.field == "samples" and "2000000000000 runs" in str(e.value)
    with pytest.raises(LimitError) as e:
        batch.sweep(ONE, {"controllers[0].gains.Kp": list(range(1, 2001))}, samples=1000)
    assert e.value.field == "axes" and "= 2000000 runs" in str(e.value)


def test_workers_up_to_four_per_core_pass(monkeypatch):
    assert check_workers(4 * cores()) == 4 * cores()
    assert check_workers(None) == cores()
    with pytest.raises(LimitError, match="workers: 9 worker processes, over the limit of 8"):
        monkeypatch.setenv("ARMBENCH_MAX_WORKERS", "8")
        check_workers(9)
    assert check_workers(8) == 8


def test_a_batch_at_the_limits_runs_and_one_more_sample_is_refused(tmp_path):
    # 2 samples x 2 controllers = 4 runs of 2000 steps: exactly at both limits
    env = {"ARMBENCH_MAX_RUNS": "4", "ARMBENCH_MAX_STEPS": str(4 * STEPS),
           "ARMBENCH_MAX_RESULT_BYTES": "8k"}  # fmt: skip
    out = tmp_path / "at"
    r = invoke("mc", ONE, "-n", "2", "-w", "0", "-o", out, "--no-report", "-q", env=env)
    assert r.exit_code == 0, r.stderr
    table = pq.read_table(out / "runs.parquet")
    assert table.num_rows == 4
    assert set(table.column("status").to_pylist()) == {"ok"}
    r = invoke("mc", ONE, "-n", "3", "-w", "0", "-o", tmp_path / "over", env=env)
    one_clear_line(r, ("--samples", "3 samples x 2 controllers = 6 runs", "limit of 4"))
    assert not (tmp_path / "over").exists()
