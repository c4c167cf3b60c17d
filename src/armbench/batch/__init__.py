"""Honest comparisons at scale: uncertainty, Monte Carlo, sweeps and fair tuning.

Everything takes a scenario (a TOML path, a document dict or a ScenarioSet) and runs on a
local process pool (``workers=K``, default one per core; ``workers=0`` in this process)
or on dask.distributed (``dask="tcp://scheduler:8786"`` or ``dask="local"``). Results
go to a batch folder (``out``; a temporary one if None) holding ``runs.parquet``, one
row per run; a batch started again on the same folder resumes (see
:mod:`armbench.batch.store`).

Monte Carlo over the plant, every controller on the same samples::

    from armbench import batch

    unc = {
        "robot.links[1].mass": "+-20%",                   # uniform, relative
        "robot.links[2].actuator.motor.R": "+-10%",
        "robot.links[0].Fv": "lognormal(0.05, 0.3)",
        "sensors.noise_q": "uniform(0, 1e-4)",
        "events[0].t": "uniform(12, 14)",
        "q0[1]": "+-0.01",                               # initial offset [rad]
    }
    res = batch.monte_carlo("examples/scorbot-study.toml", unc, samples=200, seed=1,
                            out="mc-scorbot", workers=2)
    res.table                  # pyarrow Table: run_id, point, sample, controller, seed,
                               # the sampled values, rms_0.. per joint, status, message
    res.summary(["rms"])       # median, mean, p5, p95, bootstrap CIs, failure rate
    res.compare("rms")         # paired: who beats whom, on which joint, how surely

A grid: ``batch.sweep(path, {"controllers[3].gains.Kp[0]": [100, 140, 200]}, ...)``.

Fair tuning (``#11``'s study: equal budgets, evaluation on held-out plants)::

    cmp = batch.compare("examples/scorbot-study.toml", trials=40, objective="rms",
                        uncertainty=unc, train=6, heldout=30, seed=0, out="fair",
                        spaces={"PID (Table 5)": {"gains.Kp[0]": "loguniform(30, 600)"}})
    cmp.table                  # held-out rows of every tuned controller (same samples)
    cmp.paired("rms")          # paired comparisons on the held-out plants
    cmp.tuned["PID (Table 5)"].best_params, .history()

    one = batch.tune("examples/scorbot-study.toml", "PID (Table 5)", trials=40, train=6,
                     heldout=30, uncertainty=unc, out="tune-pid")

Statistics on any table (also one read back with pyarrow or pandas):
:func:`summarize`, :func:`paired`, :func:`bootstrap_ci`. Distributions and key paths:
:mod:`armbench.batch.uncertainty`; an uncertainty is checked against the scenario before
anything runs (unknown key path, a mass or inertia the bounds could make non-physical:
refused, with the key path), and so is a batch too large to start (runs, control steps,
result bytes, workers: :mod:`armbench.util.limits`, sized from the spec).
"""

from __future__ import annotations

from armbench.analysis.stats import bootstrap_ci, paired, summarize
from armbench.batch.run import (
    METRICS,
    BatchResult,
    Job,
    Plan,
    execute,
    executor,
    monte_carlo,
    run_batch,
    sweep,
)
from armbench.batch.store import BatchStore, scenario_hash
from armbench.batch.tune import CompareResult, TuneResult, compare, default_space, tune
from armbench.batch.uncertainty import Uncertainty, parse_distribution, parse_path

__all__ = [
    "METRICS",
    "BatchResult",
    "BatchStore",
    "CompareResult",
    "Job",
    "Plan",
    "TuneResult",
    "Uncertainty",
    "bootstrap_ci",
    "compare",
    "default_space",
    "execute",
    "executor",
    "monte_carlo",
    "paired",
    "parse_distribution",
    "parse_path",
    "run_batch",
    "scenario_hash",
    "summarize",
    "sweep",
    "tune",
]
