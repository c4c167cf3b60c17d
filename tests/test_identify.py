"""Identification (armbench.identify) on the SCORBOT with known parameters: the base
parameters and their combinations, exact recovery from ideal data, the 95 % intervals'
coverage under encoder quantization and torque noise, the consistency check on wrong
sets, the excitation design, the log files, the uncertainty file and the command."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import typer
from typer.testing import CliRunner

from armbench.identify import (
    FourierTrajectory,
    Log,
    base_parameters,
    check_consistency,
    excite,
    fit,
    stacked_regressor,
    standard_parameters,
    uncertainty_table,
    write_identification,
)
from armbench.model import robots
from armbench.util.errors import ValidationError

ROOT = Path(__file__).resolve().parents[1]
SCORBOT_SCENARIO = ROOT / "examples" / "pid-scorbot-torque-step.toml"
STEP = 2 * math.pi / 4096  # 4096 encoder counts per joint revolution


@pytest.fixture(scope="module")
def arm():
    return robots.load("scorbot-er-v-plus")


@pytest.fixture(scope="module")
def base(arm):
    return base_parameters(arm)


def _trajectory(period: float = 4.0, harmonics: int = 4, seed: int = 1) -> FourierTrajectory:
    """A random four-harmonic series closed to start at rest (1 Hz top harmonic)."""
    rng = np.random.default_rng(seed)
    L = harmonics
    a = rng.normal(size=(3, L)) * 0.4
    a[:, -1] = -a[:, :-1].sum(axis=1)
    b = rng.normal(size=(3, L)) * 0.4
    b[:, -1] = -(b[:, :-1] * np.arange(1, L)).sum(axis=1) / L
    return FourierTrajectory(period, np.array([0.0, 0.6, 0.0]), a, b)


def _torques(arm, q, qd, qdd):
    """The arm's own inverse dynamics (Pinocchio RNEA plus friction) plus the rotor
    inertia N^2 Jm qdd: the torque its motors deliver on a rigid arm."""
    rnea = np.array([arm.inverse_dynamics(q[k], qd[k], qdd[k]) for k in range(q.shape[0])])
    return rnea + qdd * arm.reflected_inertia


@pytest.fixture(scope="module")
def motion(arm):
    t, q, qd, qdd = _trajectory().sample(1e-3, 1)
    return t, q, qd, qdd, _torques(arm, q, qd, qdd)


# --------------------------------------------------------------------------- base parameters


def test_scorbot_base_parameters_are_khalils_regrouping(base):
    # 3R anthropomorphic arm, axes 1 and 2 intersecting, l2 = 0.22 m: Khalil's 15 rigid
    # base parameters, Ia3 alone (Ia1, Ia2 regroup into ZZ1R, ZZ2R), 3 Fv and 3 Fc
    assert base.rank == 22
    lines = dict(line.split(" = ", 1) for line in base.describe() if " = " in line)
    assert lines["ZZ1R"] == "ZZ1 + YY2 + 0.0484 M3 + YY3 + Ia1"
    assert lines["MX2R"] == "MX2 + 0.22 M3"
    assert lines["XX2R"] == "XX2 - YY2 - 0.0484 M3"
    assert lines["XZ2R"] == "XZ2 - 0.22 MZ3"
    assert lines["ZZ2R"] == "ZZ2 + 0.0484 M3 + Ia2"
    assert lines["XX3R"] == "XX3 - YY3"
    assert "ZZ3" in base.labels and "Ia3" in base.labels and "Fc3" in base.labels
    assert [base.names[i] for i in base.unidentifiable] == [
        "M1", "MX1", "MY1", "MZ1", "XX1", "XY1", "YY1", "XZ1", "YZ1", "M2", "MZ2",
    ]  # fmt: skip
    # the rank decision has a wide gap at the stated tolerance
    assert base.pivots[base.rank - 1] > 0.1 and base.pivots[base.rank] < 1e-12
    assert base.tol == 1e-8


def test_regrouping_is_exact_for_any_parameters(arm, base):
    rng = np.random.default_rng(3)
    q = rng.uniform(arm.q_min, arm.q_max, (50, 3))
    qd, qdd = rng.normal(size=(2, 50, 3))
    W = stacked_regressor(arm, q, qd, qdd)
    phi = rng.normal(size=W.shape[-1])
    full, reduced = W @ phi, base.columns(W) @ base.of(phi)
    assert np.max(np.abs(full - reduced)) < 1e-12 * np.max(np.abs(full))


def test_stacked_regressor_reproduces_the_arm(arm, motion):
    t, q, qd, qdd, tau = motion
    W = stacked_regressor(arm, q[::50], qd[::50], qdd[::50])
    assert np.max(np.abs(W @ standard_parameters(arm) - tau[::50])) < 1e-12 * np.abs(tau).max()


def test_planar_arm_has_six_rigid_base_parameters():
    b = base_parameters(robots.load("planar-2link"))
    rigid = [lab for lab in b.labels if not lab.startswith(("Fv", "Fc"))]
    assert sorted(rigid) == ["MX1R", "MX2", "MY1", "MY2", "ZZ1R", "ZZ2"]


# --------------------------------------------------------------------------- fit


def test_ideal_log_recovers_the_base_parameters(arm, base, motion):
    t, q, qd, qdd, tau = motion
    res = fit(Log(t, q, tau, qd, qdd), arm, velocity="log", base=base)
    truth = base.of(standard_parameters(arm))
    nz = np.abs(truth) > 1e-12
    assert np.max(np.abs(res.theta[nz] - truth[nz]) / np.abs(truth[nz])) < 1e-8
    assert np.max(np.abs(res.theta[~nz])) < 1e-10
    assert res.consistency.ok and not res.consistency.searched
    assert res.deriv.method == "log" and res.deriv.cutoff is None


def test_intervals_cover_the_truth_under_quantization_and_noise(arm, base, motion):
    t, q, _, _, tau = motion
    truth = base.of(standard_parameters(arm))
    noise = 0.1  # N m
    covered = []
    for i in range(100):
        rng = np.random.default_rng([7, i])
        offset = rng.uniform(0, STEP, 3)  # where the encoder's counts fall
        q_enc = np.floor((q + offset) / STEP) * STEP - offset + STEP / 2
        res = fit(Log(t, q_enc, tau + rng.normal(0, noise, tau.shape)), arm, base=base)
        lo, hi = res.interval.T
        covered.append((lo <= truth) & (truth <= hi))
        if i == 0:
            # the cut-off from the spectrum: 3 x the 1 Hz top harmonic
            assert res.deriv.band == pytest.approx(1.0, abs=0.01)
            assert res.deriv.cutoff == pytest.approx(3.0, abs=0.03)
            assert res.deriv.trim == pytest.approx(2.5 / res.deriv.cutoff)
            np.testing.assert_allclose(res.sigma, noise, rtol=0.05)
    covered = np.array(covered)
    assert 0.90 <= covered.mean() <= 0.99, covered.mean()
    assert covered.mean(axis=0).min() >= 0.80, covered.mean(axis=0)


def test_consistency_flags_wrong_sets(arm, base, motion):
    q = motion[1][::20]
    truth = base.of(standard_parameters(arm))
    k = base.labels.index
    assert check_consistency(arm, base, truth, q).ok

    neg = truth.copy()
    neg[k("ZZ3")] *= -1  # M33 = ZZ3 + Ia3 < 0
    c = check_consistency(arm, base, neg, q)
    assert not c.ok and c.min_eig_M < 0
    assert any("M(q) is not positive definite" in p for p in c.problems)
    assert any("link 3 (elbow)" in p and "positive semi-definite" in p for p in c.problems)

    wide = truth.copy()
    wide[k("XX3R")] = 0.1  # XX3R > ZZ3: no elbow body, though M stays positive definite
    c = check_consistency(arm, base, wide, q)
    assert not c.ok and c.min_eig_M > 0
    assert any("triangle inequality" in p for p in c.problems)

    fric = truth.copy()
    fric[k("Fv2")] = -0.01
    c = check_consistency(arm, base, fric, q)
    assert c.problems[0] == "Fv2 = -0.01 is negative"

    # a slender link at the triangle inequality's edge: the description's completion
    # fails, the alternating projections find a physical set with the same base parameters
    rod = truth.copy()
    rod[k("XX2R")] -= 0.01
    c = check_consistency(arm, base, rod, q)
    assert c.ok and c.searched
    np.testing.assert_allclose(base.of(c.standard), rod, atol=1e-12)


def test_fit_refuses_bad_logs(arm, motion):
    t, q, _, _, tau = motion
    irregular = t.copy()
    irregular[100:] += 0.0004
    with pytest.raises(ValidationError, match="^t: must be uniformly sampled"):
        fit(Log(irregular, q, tau), arm)
    with pytest.raises(ValidationError, match="^velocity: 'log' needs qd_i and qdd_i"):
        fit(Log(t, q, tau), arm, velocity="log")
    with pytest.raises(ValidationError, match="^log: has 2 joints, scorbot-er-v-plus has 3"):
        fit(Log(t, q[:, :2], tau[:, :2]), arm)
    with pytest.raises(ValidationError, match=r"^cutoff: must be in \(0, 500\) Hz"):
        fit(Log(t, q, tau), arm, cutoff=600.0)
    with pytest.raises(ValidationError, match="^tau: must have shape"):
        Log(t, q, tau[:-1])


def test_log_files_round_trip(tmp_path, motion):
    t, q, qd, qdd, tau = motion
    log = Log(t[:200], q[:200], tau[:200], qd[:200])
    for name in ("log.parquet", "log.csv"):
        back = Log.read(log.write(tmp_path / name))
        np.testing.assert_array_equal(back.t, log.t)
        np.testing.assert_array_equal(back.q, log.q)
        np.testing.assert_array_equal(back.tau, log.tau)
        np.testing.assert_array_equal(back.qd, log.qd)
        assert back.qdd is None
    (tmp_path / "bad.csv").write_text("t,q_0,tau_1\n0,0,0\n")
    with pytest.raises(ValidationError, match=r"bad\.csv: missing columns tau_0"):
        Log.read(tmp_path / "bad.csv")
    with pytest.raises(ValidationError, match=r"nothing\.parquet: no such file"):
        Log.read(tmp_path / "nothing.parquet")


# --------------------------------------------------------------------------- excitation


def test_excitation_beats_a_hand_picked_sinusoid(arm, base, tmp_path):
    ex = excite(arm, period=4.0, harmonics=4, samples=60, maxiter=30, base=base)
    # measured 27.9 against the sinusoid's 111.1 (factor 4.0); asserted conservatively
    assert ex.sinusoid_condition / ex.condition > 2.5
    assert ex.condition < ex.initial_condition
    t, q, qd, qdd = ex.sample(4.0 / 2000)
    tol = 1e-9
    assert np.all(q >= ex.q_range[:, 0] - tol) and np.all(q <= ex.q_range[:, 1] + tol)
    assert np.all(np.abs(qd) <= arm.qd_max * (1 + 1e-9))
    assert np.all(np.abs(qdd) <= ex.qdd_max * (1 + 1e-9))
    assert np.max(np.abs(qd[[0, -1]])) < 1e-12 and np.max(np.abs(qdd[[0, -1]])) < 1e-12
    assert ex.peak_torque < 1.0

    from armbench.io.scenarios import load_file

    path = ex.write(tmp_path / "excite.toml", dt=0.01, periods=2)
    sc = load_file(path).scenarios[0]
    tt = np.linspace(0.0, 8.0, 801)
    q_ref, _, qdd_ref = sc.reference.evaluate(tt)
    q_true, _, qdd_true = ex.trajectory.evaluate(tt)
    assert np.max(np.abs(q_ref - q_true)) < 1e-6
    assert np.max(np.abs(qdd_ref - qdd_true)) < 1e-2 * np.abs(qdd_true).max()


# --------------------------------------------------------------------------- outputs


@pytest.fixture(scope="module")
def noisy(arm, base, motion):
    t, q, _, _, tau = motion
    rng = np.random.default_rng(11)
    q_enc = np.round(q / STEP) * STEP
    return Log(t, q_enc, tau + rng.normal(0, 0.1, tau.shape))


def test_uncertainty_file_binds_and_centres_on_the_estimate(arm, base, noisy, tmp_path):
    from armbench.batch import Uncertainty
    from armbench.batch.uncertainty import apply_robot_values
    from armbench.io.scenarios import load_file

    res = fit(noisy, arm, base=base)
    table, notes, omitted = uncertainty_table(res, arm)
    assert table["robot.links[2].Fv"].startswith("normal(")
    assert table["robot.links[2].Fc_pos"] == table["robot.links[2].Fc_neg"]
    files = write_identification(tmp_path, res, arm)
    unc = Uncertainty.from_file(files["uncertainty"])
    bound = unc.bind(load_file(SCORBOT_SCENARIO).doc)  # every end and corner is physical
    assert len(bound.params) == len(table)
    # the centre: the estimate for every base parameter in the file, the description's
    # value for those left out
    centre = apply_robot_values(
        arm, {p.path: getattr(p.dist, "mean", p.dist.support(0)[0]) for p in unc.params}
    )
    got = base.of(standard_parameters(centre))
    want = np.where(np.isin(base.labels, omitted), res.nominal, res.theta)
    np.testing.assert_allclose(got, want, atol=1e-12)
    assert 0 < len(table) and len(omitted) < base.rank // 2
    sd = {p.path: getattr(p.dist, "sd", 0.0) for p in unc.params}
    assert sd["robot.links[0].inertia[2][2]"] == pytest.approx(res.std[base.labels.index("ZZ1R")])
    N2 = arm.links[2].actuator.ratio ** 2
    assert sd["robot.links[2].actuator.motor.Jm"] * N2 == pytest.approx(
        res.std[base.labels.index("Ia3")]
    )
    assert files["json"].is_file() and files["csv"].read_text().startswith("parameter,")


def test_identify_command(noisy, tmp_path):
    from armbench.cli.identify import app

    root = typer.Typer()
    root.command("version")(lambda: None)  # a second command, as in the real app
    root.add_typer(app, name="identify")
    log = noisy.write(tmp_path / "log.parquet")
    out = tmp_path / "out"
    r = CliRunner().invoke(
        root, ["identify", str(log), "--robot", "scorbot-er-v-plus", "-o", str(out)]
    )
    assert r.exit_code == 0, r.output
    assert "ZZ1R" in r.output and "physically consistent" in r.output
    assert sorted(p.name for p in out.iterdir()) == [
        "base-parameters.csv", "identification.json", "uncertainty.toml",
    ]  # fmt: skip
    r = CliRunner().invoke(root, ["identify", str(log), "--robot", "nope"])
    assert r.exit_code == 1 and r.output.startswith("error: robot: unknown robot 'nope'")
    r = CliRunner().invoke(
        root, ["identify", str(log), "--robot", "scorbot-er-v-plus", "--velocity", "fast"]
    )
    assert r.exit_code == 1 and "error: --velocity: must be one of" in r.output
