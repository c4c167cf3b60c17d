"""Tuning: seeded TPE is deterministic, each trial's value is the objective recomputed
independently (load the scenario with the trial's gains, simulate, Result.metrics), an
interrupted tuning replays to the uninterrupted trial sequence, held-out samples are not
the training ones, and the equal-budget comparison pairs every controller on the same
held-out plants."""

from __future__ import annotations

import copy
import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from armbench import batch
from armbench.batch.run import bind
from armbench.batch.uncertainty import apply_robot_values, apply_values, sample_seed
from armbench.io.scenarios import load_document, load_file
from armbench.sim.simulate import simulate
from armbench.util.errors import ValidationError

ROOT = Path(__file__).resolve().parents[1]
ONE = ROOT / "examples" / "pd-one-link.toml"
SCORBOT = ROOT / "examples" / "scorbot-study.toml"
UNC = {"robot.links[0].mass": "+-30%"}
SPACE = {"gains.Kp": "loguniform(50, 2000)", "gains.Kd": "loguniform(5, 80)"}


def run_tune(out, trials=6, **kw):
    return batch.tune(
        ONE, "PD soft (Kp 100)", space=SPACE, trials=trials, train=2, heldout=3,
        uncertainty=UNC, seed=11, out=out, workers=0, **kw,
    )  # fmt: skip


def test_tune_is_deterministic_and_scores_what_it_says(tmp_path):
    a = run_tune(tmp_path / "a")
    b = run_tune(tmp_path / "b")
    assert [t["params"] for t in a.trials] == [t["params"] for t in b.trials]
    assert [t["value"] for t in a.trials] == [t["value"] for t in b.trials]
    assert len({t["params"]["gains.Kp"] for t in a.trials}) == 6
    hist = a.history()
    assert [h[2] for h in hist] == list(np.minimum.accumulate([h[1] for h in hist]))
    assert a.best_value == min(t["value"] for t in a.trials)
    # the best trial's value, recomputed without the batch engine
    best = min(a.trials, key=lambda t: t["value"])
    bound, _ = bind(ONE, UNC)
    scores = []
    for i in range(2):
        vals = bound.values(11, i, stream=0)
        doc = copy.deepcopy(bound.doc)
        doc["controllers"] = [doc["controllers"][0]]
        doc["controllers"][0]["gains"].update(
            Kp=best["params"]["gains.Kp"], Kd=best["params"]["gains.Kd"]
        )
        doc["seed"] = sample_seed(11, 0, i)
        sc = load_document(doc).scenarios[0]
        sc = sc.replace(robot=apply_robot_values(sc.robot, vals))
        scores.append(simulate(sc).metrics()["rms"][0])
    assert best["value"] == pytest.approx(np.mean(scores), rel=1e-12)
    # held out: point 0 the tuned gains, point 1 the file's, on samples of stream 1
    t = a.heldout.table.to_pydict()
    assert t["point"] == [0, 0, 0, 1, 1, 1]
    assert t["controllers[0].gains.Kp"][:3] == [best["params"]["gains.Kp"]] * 3
    train_masses = {bound.values(11, i, 0)["robot.links[0].mass"] for i in range(2)}
    assert not train_masses & set(t["robot.links[0].mass"])
    # the tuned PD beats the file's soft PD (Kp 100) on the held-out plants
    assert np.mean(t["rms_0"][:3]) < np.mean(t["rms_0"][3:])


def test_interrupted_tuning_replays_to_the_same_trials(tmp_path):
    full = run_tune(tmp_path / "full")
    part = tmp_path / "part"
    part.mkdir()
    shutil.copy(tmp_path / "full" / "batch.json", part / "batch.json")
    shutil.copy(tmp_path / "full" / "scenario.resolved.toml", part / "scenario.resolved.toml")
    lines = (tmp_path / "full" / "trials.jsonl").read_text().splitlines()
    # three whole trials and one cut by the kill
    (part / "trials.jsonl").write_text("\n".join(lines[:3]) + "\n" + lines[3][:20])
    resumed = run_tune(part)
    assert [t["params"] for t in resumed.trials] == [t["params"] for t in full.trials]
    assert [t["value"] for t in resumed.trials] == [t["value"] for t in full.trials]
    assert resumed.best_params == full.best_params
    # the same folder with another budget is refused: the held-out rows would not match
    with pytest.raises(ValidationError, match="another trials"):
        run_tune(part, trials=7)


def test_compare_tunes_every_controller_with_the_same_budget(tmp_path):
    spaces = {lb: SPACE for lb in ("PD soft (Kp 100)", "PD stiff (Kp 400)")}
    cmp = batch.compare(
        ONE, trials=4, objective="rms", uncertainty=UNC, train=2, heldout=4, seed=2,
        out=tmp_path / "cmp", workers=0, spaces=spaces,
    )  # fmt: skip
    assert set(cmp.tuned) == {"PD soft (Kp 100)", "PD stiff (Kp 400)"}
    assert all(len(r.trials) == 4 for r in cmp.tuned.values())
    t = cmp.table.to_pydict()
    assert len(t["run_id"]) == 8 and set(t["point"]) == {0}
    by = {}
    for lb, s, seed, m in zip(
        t["controller"], t["sample"], t["seed"], t["robot.links[0].mass"], strict=True
    ):
        by.setdefault(lb, []).append((s, seed, m))
    assert by["PD soft (Kp 100)"] == by["PD stiff (Kp 400)"]  # the same held-out plants
    pairs = cmp.paired("rms")
    assert len(pairs) == 1 and pairs[0]["pairs"] == 4
    assert (tmp_path / "cmp" / "comparison.parquet").exists()


def test_default_space_and_objective_checks():
    doc = load_file(SCORBOT).doc
    labels = [c["label"] for c in doc["controllers"]]
    pid = batch.default_space(doc, labels.index("PID (Table 5)"))
    assert sorted(pid) == sorted(
        f"gains.{k}[{j}]" for k in ("Kp", "Ki", "Kd", "KT") for j in range(3)
    )
    kp0 = doc["controllers"][labels.index("PID (Table 5)")]["gains"]["Kp"][0]
    assert pid["gains.Kp[0]"] == f"loguniform({kp0 / 5!r}, {kp0 * 5!r})"
    ct = batch.default_space(doc, labels.index("CT (Table 2)"))
    assert "inner.gains.Kp[1]" in ct and "inner.gains.Kd[2]" in ct
    assert batch.default_space(doc, labels.index("Fuzzy (Table 4)")) == {
        "gains.output_gain": "loguniform(20.0, 500.0)"
    }
    with pytest.raises(ValidationError, match="objective: unknown metric 'rmse'"):
        batch.tune(ONE, 0, trials=1, objective="rmse", workers=0)
    with pytest.raises(ValidationError, match=r"controllers\[0\]\.gains\.Kx: no such key path"):
        batch.tune(ONE, 0, trials=1, space={"gains.Kx": "uniform(1, 2)"}, workers=0)
    with pytest.raises(ValidationError, match="loguniform needs low > 0"):
        batch.tune(ONE, 0, trials=1, space={"gains.Kp": "loguniform(0, 2)"}, workers=0)
    # sanity of the doc helper the tests use
    assert apply_values({"a": {"b": 1.0}}, {"a.b": 2.0}, 1) == {"a": {"b": 2.0}}
    assert json.loads(json.dumps(pid))
