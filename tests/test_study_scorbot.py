"""The SCORBOT study, small variant (3 s of the path with the step at 1.5 s, two held-out
plants), checked against what must hold independently of the run: the path's specification
(Table 6's implied reference size, the base's fastest stretch and its voltage under the
nominal inverse model, computed here from the motor constants), the arm's sensing (encoder
counts on the motor side, no tachometer), the plants (held-out plants drawn apart from
the training plants, reproducible from (seed, i)), the controllers as the paper describes
them (the fuzzy column without a model term, the MPC's feed-forward gain from the
identified model, not from the motor constants), the supply limits, the fair-tuning
record, and the metrics recomputed from the returned run. No figure measured by a
previous run is stored here.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from armbench.model import terms
from armbench.model.robots import scorbot as sb
from armbench.studies import scorbot, scorbot_path


@pytest.fixture(scope="module")
def study():
    return scorbot.run(short=True, plants=2, controllers=scorbot.ROWS)


def test_the_path_is_like_the_papers():
    c = scorbot_path.check()
    np.testing.assert_allclose(c["rms"], scorbot_path.TABLE6_REFERENCE_RMS, rtol=0.15)
    assert 10.0 <= c["t_base_peak"] <= 14.0
    assert c["base_voltage_at_peak"] >= 0.8 * 19.1
    # the same voltage from the motor constants by hand: R/(N Kt) tau + Ke N qd
    robot = scorbot.nominal_model()
    t = np.array([c["t_base_peak"]])
    q, qd, qdd = scorbot_path.joint_reference().evaluate(t)
    a = robot.actuators[0]
    N, m = a.ratio, a.motor
    tau = robot.inverse_dynamics(q[0], qd[0], qdd[0])[0] + N**2 * m.Jm * qdd[0, 0]
    V = (tau + N**2 * m.Bm * qd[0, 0]) * m.R / (N * m.Kt) + m.Ke * N * qd[0, 0]
    assert abs(V) == pytest.approx(c["base_voltage_at_peak"], rel=1e-9)
    assert terms.voltage_for_torque(1.0, 0.0, N, m.Kt, m.Ke, m.R) == pytest.approx(m.R / (N * m.Kt))


def test_every_row_ran_on_the_same_held_out_plants_within_the_supply(study):
    rows = study.extra["rows"]
    assert list(rows) == list(scorbot.ROWS)
    for label, rs in rows.items():
        assert [r["index"] for r in rs] == [0, 1]
        assert all(r["status"] == "ok" for r in rs), label
    for label, res in study.results.items():
        assert np.abs(res.voltage).max() <= 19.1 + 1e-9, label
        i_max = np.array([a.motor.I_max for a in res_robot().actuators])
        assert np.all(np.abs(res.current).max(axis=0) <= i_max + 1e-9)
        # the 2 N m elbow step from the path's 1.5 s (study clock: + HOLD)
        t_step = scorbot.HOLD + scorbot.SHORT[1]
        assert np.all(res.disturbance[res.t >= t_step + 1e-9, 2] == 2.0)
        assert np.all(res.disturbance[res.t < t_step - 1e-9] == 0.0)


def res_robot():
    return scorbot.plant_sample("heldout", 0)[0]


def test_sensing_is_the_arms_motor_encoders(study):
    """What the controller saw is a whole number of encoder counts of the *motor* side
    (it differs from the link angle by the transmission's deflection), and there is no
    tachometer: the study's sensors estimate velocity from the encoder."""
    res = study.results["PID"]
    count = 1.0 / np.array([a.counts_per_joint_rad for a in res_robot().actuators])
    n = res.q_meas / count
    np.testing.assert_allclose(n, np.round(n), atol=1e-6)
    assert np.abs(res.q_meas - res.q).max() > 2 * count.max()  # backlash + compliance
    s = scorbot.sensors_for(scorbot.tuned_params("PID"))
    assert s.quantize and s.velocity in ("difference", "filter") and s.position == "incremental"
    assert scorbot.sensors_for({}, "ideal").velocity == "true"


def test_held_out_plants_are_not_the_training_plants():
    a = sb.draw_factors(scorbot.TRAIN_SEED, 0)
    b = sb.draw_factors(scorbot.HELDOUT_SEED, 0)
    again = sb.draw_factors(scorbot.HELDOUT_SEED, 0)
    for k in sb.UNCERTAINTY:
        assert not np.array_equal(a[k], b[k])
        np.testing.assert_array_equal(b[k], again[k])  # a pure function of (seed, i)
        lo, hi = sb.UNCERTAINTY[k]
        assert np.all((b[k] >= lo) & (b[k] <= hi))
    robot, opts = scorbot.plant_sample("heldout", 0)
    nominal = scorbot.nominal_model()
    assert robot.links[1].mass == pytest.approx(nominal.links[1].mass * b["mass"][1])
    assert opts.drivetrain[2].backlash == pytest.approx(b["backlash"][2])
    assert opts.compute_delay == 1 and opts.stribeck is not None


def test_controllers_are_the_papers():
    model = scorbot.nominal_model()
    fz = scorbot.controller("Fuzzy", scorbot.tuned_params("Fuzzy"), model)
    assert fz.form == "incremental" and fz.gravity_compensation is False  # model-free
    assert scorbot.controller("Fuzzy+G", scorbot.tuned_params("Fuzzy"), model).gravity_compensation
    g = scorbot.load_gains()
    inv = scorbot.inverse_model_from(g["inverse_model"])
    sc = scorbot.scenario("MPC+G", short=True)
    mpc = sc.controller
    assert mpc.inverse_model is not None
    np.testing.assert_array_equal(mpc.inverse_model.a, inv.a)
    # identified, not copied: it differs from the motor constants' R / (N Kt)
    analytic = np.array([a.voltage_for_torque(1.0, 0.0) for a in model.actuators])
    assert not np.allclose(inv.a, analytic, rtol=1e-3)
    np.testing.assert_allclose(inv.a[1:], analytic[1:], rtol=0.2)  # but close to them


def test_fair_tuning_record():
    g = scorbot.load_gains()
    ctrls = g["controllers"]
    assert set(ctrls) == set(scorbot.TUNED)
    budgets = {len(v["history"]) for v in ctrls.values()}
    assert len(budgets) == 1 and budgets.pop() >= 20  # the same number of trials for all
    for label, v in ctrls.items():
        space = scorbot.SPACES["Fuzzy" if label == "Fuzzy+G" else label]
        assert set(v["params"]) == set(space)
        for k, (lo, hi) in space.items():
            assert lo <= v["params"][k] <= hi
        assert v["objective"] == pytest.approx(min(h["objective"] for h in v["history"]))


def test_metrics_recomputed_from_the_run(study):
    """The table's per-plant figures for plant 0 are the metrics of the returned run."""
    res = study.results["MPC+G"]
    row = study.extra["rows"]["MPC+G"][0]["metrics"]
    w = res.t >= scorbot.HOLD - 1e-9
    e = (res.q_ref - res.q)[w]
    np.testing.assert_allclose(row["rms"], np.sqrt(np.mean(e**2, axis=0)), rtol=1e-12)
    em = (res.q_ref - res.q_meas)[w]
    np.testing.assert_allclose(row["rms_meas"], np.sqrt(np.mean(em**2, axis=0)), rtol=1e-12)
    V = res.voltage[w]
    tv = np.abs(np.diff(V, axis=0)).sum(axis=0) / (res.t[w][-1] - res.t[w][0])
    np.testing.assert_allclose(row["tv"], tv, rtol=1e-12)
    np.testing.assert_allclose(row["at_limit"], np.mean(np.abs(V) >= 19.1 * (1 - 1e-9), axis=0))
    assert all(np.isfinite(row["peak"])) and min(row["peak"]) >= 0


def test_tables_carry_the_papers_values_and_the_misprint_note(study):
    p6 = study.table("Table 6 of the paper")
    assert any("0.0100?" in str(c) for r in p6["rows"] for c in r)
    t6 = study.table("Table 6 layout")
    assert [r[0] for r in t6["rows"]] == list(scorbot.ROWS)
    assert study.table("Paired ranking")["rows"]  # a verdict per joint and pair


def _job(label: str) -> tuple:
    return (label, dict(scorbot.tuned_params(label)), None, "heldout", 0, "realistic", "arm",
            True, True, False)  # fmt: skip


def test_a_negligible_step_is_not_measurable_and_the_2_nm_step_is(monkeypatch):
    """The 2 N m elbow step stands out of the loop's own floor (the 2e-6 N m branch) on the
    elbow; a step of twice the floor's size, like the floor a fraction of an encoder count,
    is marked not measurable on every joint (the time NaN, not a number or inf)."""
    m = scorbot._one(_job("PID"))["metrics"]
    assert m["measurable"][scorbot.JOINT_DIST] == 1.0
    assert not np.isnan(m["comp"][scorbot.JOINT_DIST])  # a time, or never in 1.5 s
    assert m["peak"][scorbot.JOINT_DIST] > 100 * m["floor"][scorbot.JOINT_DIST]
    monkeypatch.setattr(scorbot, "TAU_DIST", 2 * scorbot.TAU_FLOOR)
    m = scorbot._one(_job("PID"))["metrics"]
    assert m["measurable"] == [0.0, 0.0, 0.0] and all(np.isnan(m["comp"]))


def test_the_report_carries_one_compensation_table_per_error_kind(study, tmp_path):
    from armbench.report.store import write_study

    write_study(tmp_path / "r", study, figures=False)
    doc = json.loads((tmp_path / "r" / "report.json").read_text())
    titles = [t["title"] for t in doc["tables"]]
    comp = [t for t in titles if "ompensation time" in t]
    assert len(comp) == 2 and not any(t.startswith("Disturbance compensation time") for t in comp)


def test_the_limit_cycles_no_table_named_are_measured():
    """The audit's finding, measured by the study's own indicator on a full-length run of
    held-out plant 0: MPC+G's elbow error is mostly a 10-12 Hz cycle, PID's has none."""
    inv = scorbot.load_gains().get("inverse_model")
    job = ("MPC+G", dict(scorbot.tuned_params("MPC+G")), inv, "heldout", 0, "realistic", "arm",
           False, True, False)  # fmt: skip
    m = scorbot._one(job)["metrics"]
    assert 9.0 < m["osc_f"][2] < 13.0 and m["osc_share"][2] > 0.5
    assert 9.0 < m["osc_v_f"][2] < 13.0  # the voltage swings with it
    job = ("PID", dict(scorbot.tuned_params("PID")), None, "heldout", 0, "realistic", "arm",
           False, True, False)  # fmt: skip
    assert max(scorbot._one(job)["metrics"]["osc_share"][1:]) < 0.1


def test_retune_uses_the_budget_the_shipped_gains_record():
    import inspect

    how = scorbot.load_gains()["how"]
    for fn in (scorbot.run, scorbot.retune_gains, scorbot.tune):
        n = inspect.signature(fn).parameters["trials"].default
        assert f"trials={n}," in how, (fn.__name__, n)
