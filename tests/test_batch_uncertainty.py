"""Uncertainty over scenario key paths: parsing, the distributions against their closed
forms (scipy), purity of sample i, and every refusal naming its key path."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from scipy import stats as sps

from armbench.batch import Uncertainty, parse_distribution, parse_path
from armbench.batch.uncertainty import (
    Choice,
    LogNormal,
    Normal,
    PlusMinus,
    Relative,
    Uniform,
    apply_robot_values,
    apply_values,
    truncated_normal_ppf,
)
from armbench.io.scenarios import load_file
from armbench.util.errors import ValidationError

ROOT = Path(__file__).resolve().parents[1]
ONE = ROOT / "examples" / "pd-one-link.toml"
SCORBOT = ROOT / "examples" / "pid-scorbot-torque-step.toml"


def bind(spec, path=SCORBOT):
    sset = load_file(path)
    return Uncertainty.parse(spec).bind(sset.doc)


def test_parse_path():
    assert parse_path("controllers[0].gains.Kp[1]") == ("controllers", 0, "gains", "Kp", 1)
    assert parse_path("robot.links[2].inertia[0][1]") == ("robot", "links", 2, "inertia", 0, 1)
    for bad in ("", "a..b", "[0].a", "a.", "a b", "a[x]"):
        with pytest.raises(ValidationError):
            parse_path(bad)


def test_text_forms():
    assert parse_distribution("+-10%") == Relative(10.0)
    assert parse_distribution("+-0.01") == PlusMinus(0.01)
    assert parse_distribution("uniform(1, 2)") == Uniform(1.0, 2.0)
    assert parse_distribution("normal(1, 0.1, 0.5, 1.5)") == Normal(1.0, 0.1, 0.5, 1.5)
    assert parse_distribution("lognormal(2, 0.3)") == LogNormal(2.0, 0.3)
    assert parse_distribution("choice(0, 1, 2)") == Choice((0, 1, 2))
    assert parse_distribution({"uniform": [1, 2]}) == Uniform(1.0, 2.0)
    assert parse_distribution({"pct": 5}) == Relative(5.0)
    with pytest.raises(ValidationError, match="x.y: unknown distribution 'gauss'"):
        parse_distribution("gauss(1, 2)", "x.y")
    with pytest.raises(ValidationError, match="x.y: uniform"):
        parse_distribution("uniform(2, 1)", "x.y")
    with pytest.raises(ValidationError, match="x.y: not a distribution"):
        parse_distribution("ten percent", "x.y")


def moments(dist, nominal=1.0, n=40000):
    rng = np.random.default_rng(3)
    return np.array([dist.draw(rng, nominal) for _ in range(n)])


def test_distributions_match_their_closed_forms():
    n = 40000
    x = moments(Relative(10.0), nominal=2.0, n=n)
    assert x.min() >= 1.8 and x.max() <= 2.2
    assert abs(x.mean() - 2.0) < 4 * (0.4 / math.sqrt(12)) / math.sqrt(n)
    assert abs(x.var() - 0.4**2 / 12) < 0.02 * 0.4**2 / 12
    # truncated normal: mean and sd of scipy's truncnorm
    d = Normal(1.0, 0.5, 0.2, 1.5)
    x = moments(d)
    ref = sps.truncnorm((0.2 - 1.0) / 0.5, (1.5 - 1.0) / 0.5, loc=1.0, scale=0.5)
    assert x.min() >= 0.2 and x.max() <= 1.5
    assert abs(x.mean() - ref.mean()) < 4 * ref.std() / math.sqrt(n)
    assert abs(x.std() - ref.std()) < 0.02 * ref.std()
    # log-normal: median and the log's sd
    x = moments(LogNormal(2.0, 0.3))
    assert abs(np.median(x) - 2.0) < 0.02
    assert abs(np.log(x).std() - 0.3) < 0.005
    x = moments(Choice((0, 1, 2)), n=30000)
    freq = np.bincount(x.astype(int)) / x.size
    assert np.all(np.abs(freq - 1 / 3) < 0.015)


def test_sample_i_is_a_pure_function_of_seed_and_i():
    b = bind({"robot.links[1].mass": "+-20%", "sensors.noise_q": "uniform(0, 1e-4)"})
    forward = [b.values(7, i) for i in range(20)]
    backward = [b.values(7, i) for i in reversed(range(20))][::-1]
    assert forward == backward
    assert len({v["robot.links[1].mass"] for v in forward}) == 20
    assert b.values(7, 3) != b.values(8, 3)
    assert b.values(7, 3, stream=0) != b.values(7, 3, stream=1)
    # adding a key path after another leaves the earlier one's draws unchanged
    b2 = bind(
        {"robot.links[1].mass": "+-20%", "sensors.noise_q": "uniform(0, 1e-4)", "q0[0]": "+-0.01"}
    )
    assert [v["robot.links[1].mass"] for v in forward] == [
        b2.values(7, i)["robot.links[1].mass"] for i in range(20)
    ]
    # the nominal of +-20% is the link's mass in the built plant
    m1 = load_file(SCORBOT).scenarios[0].robot.links[1].mass
    xs = np.array([v["robot.links[1].mass"] for v in forward])
    assert np.all((xs >= 0.8 * m1) & (xs <= 1.2 * m1))


@pytest.mark.parametrize(
    "spec, message",
    [
        ({"robot.links[1].mas": "+-1%"}, r"robot\.links\[1\]\.mas: unknown link field"),
        ({"robot.links[5].mass": "+-1%"}, r"robot\.links\[5\]\.mass: robot.links has 3 links"),
        (
            {"robot.links[1].mass": "normal(2, 0.5)"},
            r"robot\.links\[1\]\.mass: must stay > 0.*lognormal",
        ),
        ({"robot.links[1].mass": "+-120%"}, r"robot\.links\[1\]\.mass: must stay > 0"),
        ({"robot.links[2].actuator.motor.R": "uniform(-1, 3)"}, r"motor\.R: must stay > 0"),
        ({"robot.links[0].actuator.motor.Rx": "+-1%"}, r"motor\.Rx: unknown motor field"),
        ({"robot.links[0].Fv": "normal(0.1, 0.1)"}, r"links\[0\]\.Fv: must stay >= 0"),
        ({"sensors.noise": "+-1%"}, r"sensors\.noise: no such key path; keys of sensors"),
        ({"controllers[0].gains.Kp": "+-1%"}, r"gains\.Kp: is an array of 3 numbers"),
        (
            {"controllers[4].gains.Kp[0]": "+-1%"},
            r"controllers\[4\]\.gains\.Kp\[0\]: controllers has 2",
        ),
        (
            {"events[0].t": "uniform(2, 9)"},
            r"events\[0\]\.t: uniform\(2.0, 9.0\) reaches 9.*after the end",
        ),
        (
            {"robot.perturbation.mass[1]": "uniform(0, 2)"},
            r"perturbation\.mass\[1\]: must stay > 0",
        ),
        ({"robot.name": "+-1%"}, r"robot\.name: must name a number"),
    ],
)
def test_refusals_name_the_key_path(spec, message):
    with pytest.raises(ValidationError, match=message):
        bind(spec)


def test_inertia_box_checked_at_every_corner():
    # the one-link arm is a thin rod: Ixx = 0, so Iyy and Izz varied independently break
    # the triangle inequality (Ixx + Iyy >= Izz) at a corner of their box
    spec = {"robot.links[0].inertia[1][1]": "+-5%", "robot.links[0].inertia[2][2]": "+-5%"}
    with pytest.raises(ValidationError, match=r"inertia\[1\]\[1\].*non-physical inertia"):
        bind(spec, ONE)
    # an off-diagonal product of inertia big enough to break positive semi-definiteness
    link1 = load_file(SCORBOT).scenarios[0].robot.links[1]
    big = 2 * link1.inertia[1, 1]
    with pytest.raises(ValidationError, match=r"inertia\[1\]\[2\].*non-physical"):
        bind({"robot.links[1].inertia[1][2]": f"uniform({-big}, {big})"})
    # a small one is physical at every corner, and is applied symmetrically
    small = 0.01 * link1.inertia[1, 1]
    b = bind({"robot.links[1].inertia[1][2]": f"uniform({-small}, {small})"})
    v = b.values(0, 0)["robot.links[1].inertia[1][2]"]
    robot = apply_robot_values(
        load_file(SCORBOT).scenarios[0].robot, {"robot.links[1].inertia[1][2]": v}
    )
    assert robot.links[1].inertia[1, 2] == robot.links[1].inertia[2, 1] == v


def test_robot_values_reach_the_plant():
    robot = load_file(SCORBOT).scenarios[0].robot
    vals = {
        "robot.links[1].mass": 3.0,
        "robot.links[2].com[0]": 0.05,
        "robot.links[0].friction": 2.0,
        "robot.links[2].actuator.motor.R": 3.3,
        "robot.links[1].actuator.gear_ratio": 100.0,
        "robot.links[0].actuator.encoder_counts": 1000.4,
    }
    r = apply_robot_values(robot, vals)
    assert r.links[1].mass == 3.0 and robot.links[1].mass != 3.0
    assert r.links[2].com[0] == 0.05
    assert r.links[0].Fv == pytest.approx(2 * robot.links[0].Fv)
    assert r.links[0].Fc_pos == pytest.approx(2 * robot.links[0].Fc_pos)
    assert r.links[2].actuator.motor.R == 3.3
    assert r.links[1].actuator.gear_ratio == 100.0
    assert r.links[0].actuator.encoder_counts == 1000
    # the mass matrix changes as the mass does (Pinocchio's CRBA on the new model)
    q = np.array([0.1, 0.5, 1.0])
    assert not np.allclose(r.mass_matrix(q), robot.mass_matrix(q))


def test_broadcast_numbers_expand_when_indexed():
    b = bind({"robot.perturbation.mass[1]": "uniform(0.9, 1.1)", "q0[2]": "+-0.01"})
    v = b.values(1, 0)
    doc = apply_values(b.doc, v, b.n)
    assert doc["robot"]["perturbation"]["mass"] == [1.0, v["robot.perturbation.mass[1]"], 1.0]
    assert doc["q0"][2] == v["q0[2]"]
    # q0 absent from the file starts at the reference at t = 0
    sset = load_file(SCORBOT)
    q_start = sset.scenarios[0].reference.evaluate(0.0)[0]
    assert b.doc["q0"] == pytest.approx(list(q_start))
    assert abs(v["q0[2]"] - q_start[2]) <= 0.01


# ----------------------------------------------------------------- the truncated normal


@pytest.mark.parametrize(
    "mu, sd, lo, hi",
    [
        (13.0, 0.3, 15.5, 16.0),  # 8.3 sd above the mean: Phi(a) rounds to 1.0
        (13.0, 0.3, 10.0, 10.5),  # its mirror image, in the lower tail
        (0.0, 1.0, 40.0, 41.0),  # Phi(-40) = 4e-350 underflows a double: log space only
        (0.0, 1.0, -41.0, -40.0),
        (1.0, 0.5, 0.2, 1.5),  # the body, as before
    ],
)
def test_truncated_normal_matches_scipy_in_both_tails(mu, sd, lo, hi):
    """Inverse-CDF sampling in log space: the samples follow scipy's truncnorm (KS test)
    with its mean and sd, far in either tail; before, normal(13, 0.3, 15.5, 16) returned
    16.0 every time (mean 16.0 against truncnorm's 15.535)."""
    ref = sps.truncnorm((lo - mu) / sd, (hi - mu) / sd, loc=mu, scale=sd)
    d = Normal(mu, sd, lo, hi)
    n = 3000
    x = moments(d, n=n)
    assert x.min() >= lo and x.max() <= hi
    assert len(np.unique(x)) == n  # no collapse onto a bound
    assert sps.kstest(x, ref.cdf).pvalue > 0.01
    assert abs(x.mean() - ref.mean()) < 4 * ref.std() / math.sqrt(n)
    assert x.std() == pytest.approx(ref.std(), rel=0.06)
    # the quantile function itself, against scipy's, at both ends and the middle
    for u in (1e-9, 0.01, 0.5, 0.99, 1 - 1e-9):
        assert truncated_normal_ppf((lo - mu) / sd, (hi - mu) / sd, u) == pytest.approx(
            ref.ppf(u) / sd - mu / sd, rel=1e-9, abs=1e-12
        )


def test_untruncated_normal_draws_are_unchanged():
    """The plain normal keeps its exact inverse CDF (the same rows as before)."""
    from scipy import special

    rng_a, rng_b = np.random.default_rng(4), np.random.default_rng(4)
    got = [Normal(2.0, 0.5).draw(rng_a, 0.0) for _ in range(50)]
    want = [2.0 + 0.5 * float(special.ndtri(rng_b.random())) for _ in range(50)]
    assert got == want


def test_upper_tail_event_time_through_the_engine():
    """The issue's case on a real key path: sample i stays a pure function of (seed, i)."""
    b = bind({"events[0].t": "normal(3, 0.1, 3.5, 3.6)"})  # 5 sd above, the run is 4 s
    xs = np.array([b.values(11, i)["events[0].t"] for i in range(400)])
    ref = sps.truncnorm(5.0, 6.0, loc=3.0, scale=0.1)
    assert xs.min() >= 3.5 and xs.max() <= 3.6 and len(set(xs)) == 400
    assert abs(xs.mean() - ref.mean()) < 4 * ref.std() / math.sqrt(400)
    assert [b.values(11, i)["events[0].t"] for i in (7, 3)] == [xs[7], xs[3]]


# ----------------------------------------------------------------- integer key paths

INTEGER_PATHS = {
    "sensors.delay": ("choice(0, 1, 2)", {0, 1, 2}),
    "sensors.bits": ("choice(10, 12, 16)", {10, 12, 16}),
    "plant.substeps": ("choice(1, 2)", {1, 2}),
    "events[0].joint": ("choice(1, 2)", {1, 2}),
    "robot.links[0].actuator.encoder_counts": ("+-10%", None),
}


@pytest.mark.parametrize("path", sorted(INTEGER_PATHS))
def test_integer_paths_combine_with_float_paths(path):
    """An integer path next to float paths, in either order: before, the ends of the
    float path were tried with the integer path's nominal as a float (``sensors.delay:
    must be an integer, got 0.0``), and the refusal blamed the float path."""
    dist, allowed = INTEGER_PATHS[path]
    floats = {"sensors.noise_q": "uniform(0, 1e-4)", "robot.links[1].mass": "+-10%"}
    for spec in ({path: dist, **floats}, {**floats, path: dist}):
        b = bind(spec)
        vals = [b.values(2, i) for i in range(30)]
        got = [v[path] for v in vals]
        assert all(type(x) is int for x in got), got
        if allowed is not None:
            assert set(got) == allowed
        else:
            n0 = load_file(SCORBOT).scenarios[0].robot.links[0].actuator.encoder_counts
            assert all(0.9 * n0 - 1 <= x <= 1.1 * n0 + 1 for x in got) and len(set(got)) > 5
        assert all(0 <= v["sensors.noise_q"] <= 1e-4 for v in vals)
    # every integer path at once, with the float ones
    b = bind({**{p: d for p, (d, _) in INTEGER_PATHS.items()}, **floats})
    assert all(type(b.values(0, i)[p]) is int for i in range(5) for p in INTEGER_PATHS)


def test_an_integer_path_refuses_a_non_integer_choice_naming_itself():
    with pytest.raises(
        ValidationError, match=r"^sensors\.delay: choice\(0\.5, 1\) reaches 0\.5.*integer"
    ):
        bind({"sensors.noise_q": "uniform(0, 1e-4)", "sensors.delay": "choice(0.5, 1)"})
    # a uniform on an integer path draws rounded integers, its ends checked as drawn
    b = bind({"sensors.delay": "uniform(0, 3)", "sensors.noise_q": "uniform(0, 1e-4)"})
    assert {b.values(0, i)["sensors.delay"] for i in range(60)} == {0, 1, 2, 3}


def test_the_uncertainty_file_of_docs_batch_md_binds_as_written(tmp_path):
    """docs/batch.md's U.toml against the study it names (examples/scorbot-study.toml)."""
    import re

    text = (ROOT / "docs" / "batch.md").read_text()
    block = re.search(r"```toml\n(# U\.toml.*?)```", text, re.S)
    assert block is not None
    (tmp_path / "U.toml").write_text(block.group(1))
    unc = Uncertainty.from_file(str(tmp_path / "U.toml"))
    assert len(unc) == 14 and "sensors.delay" in unc.spec
    b = unc.bind(load_file(ROOT / "examples" / "scorbot-study.toml").doc)
    vals = [b.values(1, i) for i in range(40)]
    assert {v["sensors.delay"] for v in vals} == {0, 1, 2}
    assert all(12 <= v["events[0].t"] <= 14 for v in vals)
    assert all(1.5 <= v["events[0].torque"] <= 2.5 for v in vals)
