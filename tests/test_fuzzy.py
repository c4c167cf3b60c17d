"""Mamdani engine and SCORBOT fuzzy controller (armbench.control.fuzzy).

References: scikit-fuzzy (ControlSystem, membership generators, defuzz) as a second
implementation, closed-form centroids of clipped triangles, and the paper's Table 4.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import skfuzzy as fuzz
from skfuzzy import control as ctrl

from armbench.control.fuzzy import (
    ACCELERATION_TERMS,
    ERROR_TERMS,
    RULES_SCORBOT,
    SCORBOT_RULE_TABLES,
    SCORBOT_UNIVERSES,
    SPEED_TERMS,
    VOLTAGE_LIMIT,
    VOLTAGE_TERMS,
    ControlSurface,
    FuzzyVariable,
    Gaussian,
    MamdaniSystem,
    Trapezoidal,
    Triangular,
    cached_surface,
    defuzz_bisector,
    defuzz_centroid,
    defuzz_mom,
    evenly_spaced_terms,
    rule_table,
    scorbot_fuzzy_system,
    scorbot_table4,
)
from armbench.control.fuzzy.controller import exact_output, fuzzy_step
from armbench.control.fuzzy.surface import interpolate
from armbench.studies import scorbot_paper
from armbench.util.errors import ValidationError
from armbench.util.jit import bind

# skfuzzy 0.5 calls np.maximum with three positional arguments (deprecated in numpy 2.x).
pytestmark = pytest.mark.filterwarnings("ignore:Passing more than 2 positional:DeprecationWarning")

V_STEP = VOLTAGE_LIMIT / 2  # spacing of the five voltage terms


def _sk_terms(u: np.ndarray, lo: float, hi: float, names) -> dict[str, np.ndarray]:
    """Evenly spaced triangles with shoulders, built from skfuzzy's own generators."""
    step = (hi - lo) / (len(names) - 1)
    out = {}
    for k, name in enumerate(names):
        p = lo + k * step
        if k == 0:
            out[name] = fuzz.trapmf(u, [lo - 1, lo - 1, lo, lo + step])
        elif k == len(names) - 1:
            out[name] = fuzz.trapmf(u, [hi - step, hi, hi + 1, hi + 1])
        else:
            out[name] = fuzz.trimf(u, [p - step, p, p + step])
    return out


@pytest.fixture(scope="module")
def sk_base() -> ctrl.ControlSystem:
    """The base-joint controller in skfuzzy (building it takes seconds: build it once)."""
    u = SCORBOT_UNIVERSES[0]
    ants = {}
    for name, terms in (
        ("error", ERROR_TERMS),
        ("speed", SPEED_TERMS),
        ("acceleration", ACCELERATION_TERMS),
    ):
        lo, hi = u[name]
        grid = np.linspace(lo, hi, 121)  # 120 cells: every breakpoint is a node
        ants[name] = ctrl.Antecedent(grid, name)
        for t, mf in _sk_terms(grid, lo, hi, terms).items():
            ants[name][t] = mf
    y = np.linspace(-VOLTAGE_LIMIT, VOLTAGE_LIMIT, 401)
    out = ctrl.Consequent(y, "voltage", defuzzify_method="centroid")
    for t, mf in _sk_terms(y, -VOLTAGE_LIMIT, VOLTAGE_LIMIT, VOLTAGE_TERMS).items():
        out[t] = mf
    rules = [
        ctrl.Rule(ants["error"][e] & ants["speed"][s] & ants["acceleration"][a], out[v])
        for e, s, a, v in rule_table(0)
    ]
    return ctrl.ControlSystem(rules)


def _sk_simulation(system: ctrl.ControlSystem, classical: bool) -> ctrl.ControlSystemSimulation:
    for rule in system.rules:
        rule.and_func = np.fmin if classical else np.multiply
    for c in system.consequents:
        c.accumulation_method = (
            np.fmax if classical else (lambda a, b: np.fmin(a + b, 1.0))  # bounded sum
        )
    sim = ctrl.ControlSystemSimulation(system)
    sim.reset()  # skfuzzy keys its state by (system, inputs): drop the other variant's
    return sim


def _sk_eval(sim: ctrl.ControlSystemSimulation, x) -> float:
    sim.input["error"], sim.input["speed"], sim.input["acceleration"] = x
    sim.compute()
    return float(sim.output["voltage"])


def _box(joint: int, scale: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    u = SCORBOT_UNIVERSES[joint]
    hi = np.array([u["error"][1], u["speed"][1], u["acceleration"][1]])
    return -scale * hi, scale * hi


# --------------------------------------------------------------------------- membership functions


def test_membership_functions_match_skfuzzy():
    x = np.linspace(-3.0, 3.0, 241)
    cases = [
        (Triangular(-1.0, 0.5, 2.0), fuzz.trimf(x, [-1.0, 0.5, 2.0])),
        (Triangular(-1.0, -1.0, 2.0), fuzz.trimf(x, [-1.0, -1.0, 2.0])),
        (Triangular(-1.0, 2.0, 2.0), fuzz.trimf(x, [-1.0, 2.0, 2.0])),
        (Trapezoidal(-2.0, -1.0, 0.5, 2.5), fuzz.trapmf(x, [-2.0, -1.0, 0.5, 2.5])),
        (Trapezoidal(-math.inf, -math.inf, -1.0, 1.0), fuzz.trapmf(x, [-9, -9, -1.0, 1.0])),
        (Trapezoidal(0.0, 1.5, math.inf, math.inf), fuzz.trapmf(x, [0.0, 1.5, 9, 9])),
        (Gaussian(0.3, 0.7), fuzz.gaussmf(x, 0.3, 0.7)),
    ]
    for mf, ref in cases:
        np.testing.assert_allclose(mf(x), ref, atol=1e-14, err_msg=repr(mf))
        np.testing.assert_allclose([mf.value(v) for v in x.tolist()], ref, atol=1e-14)
    with pytest.raises(AttributeError):
        cases[0][0].a = 5.0  # immutable


@pytest.mark.parametrize(
    "make, field",
    [
        (lambda: Triangular(0.2, 0.1, 0.3), "Triangular"),
        (lambda: Triangular(0.0, 0.0, 0.0), "Triangular"),
        (lambda: Triangular(0.0, float("nan"), 1.0), "Triangular.b"),
        (lambda: Triangular(0.0, "x", 1.0), "Triangular.b"),
        (lambda: Trapezoidal(0.0, 2.0, 1.0, 3.0), "Trapezoidal"),
        (lambda: Trapezoidal(-math.inf, 0.0, 1.0, 2.0), "Trapezoidal"),
        (lambda: Trapezoidal(math.inf, math.inf, math.inf, math.inf), "Trapezoidal"),
        (lambda: Gaussian(0.0, 0.0), "Gaussian.sigma"),
        (lambda: Gaussian(0.0, -1.0), "Gaussian.sigma"),
        (lambda: FuzzyVariable("e", (1.0, 0.0), {"Z": Triangular(0, 0.5, 1)}), "e.universe"),
        (lambda: FuzzyVariable("e", (0.0, 1.0), {}), "e.terms"),
        (lambda: FuzzyVariable("e", (0.0, 1.0), {"Z": lambda x: x}), "e.terms[Z]"),
        (
            lambda: FuzzyVariable("IF", (0.0, 1.0), {"Z": Triangular(0, 0.5, 1)}),
            "FuzzyVariable.name",
        ),
    ],
)
def test_bad_parameters_raise_validation_error(make, field):
    with pytest.raises(ValidationError) as err:
        make()
    assert err.value.field == field


# --------------------------------------------------------------------------- rules


def _toy_system(rules, **kw) -> MamdaniSystem:
    lohi = {"lo": Trapezoidal(-math.inf, -math.inf, 0.0, 1.0), "hi": Trapezoidal(0, 1, 2, 2)}
    a = FuzzyVariable("a", (0.0, 1.0), lohi)
    b = FuzzyVariable("b", (0.0, 1.0), lohi)
    y = FuzzyVariable(
        "y",
        (-10.0, 10.0),
        {
            "neg": Triangular(-10.0, -6.0, -2.0),
            "zero": Triangular(-4.0, 0.0, 4.0),
            "pos": Triangular(2.0, 6.0, 10.0),
        },
    )
    return MamdaniSystem([a, b], y, rules, **kw)


TOY_TEXT = """
# a toy two-input base
IF a IS lo AND b IS lo THEN y IS neg
IF a IS lo AND b IS hi THEN y IS zero
IF a IS hi AND b IS lo THEN y IS zero
if a is hi and b is hi then y is pos
"""


def test_rule_forms_agree():
    text = _toy_system(TOY_TEXT)
    as_list = _toy_system([ln for ln in TOY_TEXT.splitlines() if ln.startswith(("I", "i"))])
    table = _toy_system(
        {("lo", "lo"): "neg", ("lo", "hi"): "zero", ("hi", "lo"): "zero", ("hi", "hi"): "pos"}
    )
    index = _toy_system(np.array([[0, 1], [1, 2]]))
    X = np.random.default_rng(3).uniform(-0.2, 1.2, size=(25, 2))
    ref = text.evaluate_batch(X)
    for other in (as_list, table, index):
        np.testing.assert_allclose(other.evaluate_batch(X), ref, atol=1e-12)
    assert text.rule_texts[3] == "IF a IS hi AND b IS hi THEN y IS pos"
    # don't-care and OR rules
    dc = _toy_system({("lo", None): "neg", ("hi", None): "pos"})
    orr = _toy_system("IF a IS lo OR b IS lo THEN y IS neg\nIF a IS hi THEN y IS pos")
    assert dc.firing([0.25, 0.9]) == pytest.approx({"neg": 0.75, "zero": 0.0, "pos": 0.25})
    assert orr.firing([0.25, 0.1]) == pytest.approx({"neg": 0.9, "zero": 0.0, "pos": 0.25})


@pytest.mark.parametrize(
    "rules, field, words",
    [
        ("IF a IS lo THEN y IS neg\nIF a IS XX THEN y IS pos", "rules[1]", ["'XX'", "lo, hi"]),
        ("IF c IS lo THEN y IS neg", "rules[0]", ["'c'"]),
        ("IF a IS lo THEN z IS neg", "rules[0]", ["'z'"]),
        ("IF a IS lo THEN y IS big", "rules[0]", ["'big'"]),
        ("IF a IS lo y IS neg", "rules[0]", ["THEN"]),
        ("a IS lo THEN y IS neg", "rules[0]", ["IF"]),
        ("IF a IS lo AND b IS hi OR a IS hi THEN y IS neg", "rules[0]", ["mixing"]),
        ("IF a IS lo AND a IS hi THEN y IS neg", "rules[0]", ["twice"]),
        ({("lo", "XX"): "neg"}, "rules[('lo', 'XX')]", ["'XX'"]),
        ({("lo",): "neg"}, "rules[('lo',)]", ["tuple"]),
        (np.zeros((2, 3), dtype=int), "rules", ["shape"]),
        (np.array([[0, 1], [1, 7]]), "rules[(1, 1)]", ["7"]),
        ("", "rules", ["empty"]),
    ],
)
def test_bad_rules_name_the_rule(rules, field, words):
    with pytest.raises(ValidationError) as err:
        _toy_system(rules)
    assert err.value.field == field
    for w in words:
        assert w in str(err.value)
    if isinstance(rules, str) and rules:  # the message quotes the offending rule
        bad = rules.splitlines()[int(field[6:-1])]
        assert repr(bad) in str(err.value)


@pytest.mark.parametrize(
    "kw, field",
    [
        ({"and_op": "max"}, "and_op"),
        ({"or_op": "min"}, "or_op"),
        ({"implication": "max"}, "implication"),
        ({"aggregation": "sum"}, "aggregation"),
        ({"accumulation": "prod"}, "accumulation"),
        ({"defuzz": "lom"}, "defuzz"),
        ({"resolution": 2}, "resolution"),
        ({"resolution": 10.0}, "resolution"),
    ],
)
def test_bad_options(kw, field):
    with pytest.raises(ValidationError) as err:
        _toy_system(TOY_TEXT, **kw)
    assert err.value.field == field


def test_bad_inputs():
    s = _toy_system(TOY_TEXT)
    for x, field in (([0.1], "x"), ([0.1, float("nan")], "x[1]"), ([0.1, "a"], "x[1]")):
        with pytest.raises(ValidationError) as err:
            s.evaluate(x)
        assert err.value.field == field
    for bad in ({"a": 0.1}, {"a": 0.1, "b": 0.2, "c": 0.3}):
        with pytest.raises(ValidationError) as err:
            s.evaluate(bad)
        assert err.value.field == "x"
    with pytest.raises(ValidationError, match="shape"):
        s.evaluate_batch(np.zeros((4, 3)))
    with pytest.raises(ValidationError) as err:
        s.evaluate_batch([[0.1, 0.2], [0.3, np.nan]])
    assert err.value.field == "X[1]"
    # a rule base with a gap: nothing fires for a = lo, b = hi
    gap = _toy_system("IF a IS hi THEN y IS pos")
    with pytest.raises(ValidationError, match="no rule fires"):
        gap.evaluate([0.0, 1.0])
    with pytest.raises(ValidationError) as err:
        gap.evaluate_batch([[1.0, 1.0], [0.0, 1.0]])
    assert err.value.field == "X[1]"
    for j in (3, -1, 1.0, True):
        with pytest.raises(ValidationError) as err:
            scorbot_fuzzy_system(j)
        assert err.value.field == "joint"


# --------------------------------------------------------------------------- exact engine


def _clipped_triangle_area(c: float, half_width: float) -> float:
    return half_width * c * (2.0 - c)


@pytest.mark.parametrize("x", [0.0, 0.1, 0.3, 0.5, 0.77, 1.0])
def test_centroid_of_clipped_triangles_is_exact_on_a_coarse_grid(x):
    # Output terms neg/pos do not overlap, so with the cut-level points inserted the engine
    # integrates the clipped set exactly even on 11 output points (2 V apart).
    s = _toy_system({("lo", None): "neg", ("hi", None): "pos"}, resolution=11)
    c_neg, c_pos = 1.0 - x, x
    a_neg, a_pos = _clipped_triangle_area(c_neg, 4.0), _clipped_triangle_area(c_pos, 4.0)
    expected = (6.0 * a_pos - 6.0 * a_neg) / (a_pos + a_neg)
    assert s.evaluate([x, 0.5]) == pytest.approx(expected, abs=1e-12)
    assert s.evaluate_batch([[x, 0.5]])[0] == pytest.approx(expected, abs=1e-12)


def test_closed_form_points_of_the_scorbot_controller():
    s = scorbot_fuzzy_system(0)
    lo, hi = _box(0)
    # Only RB (a shoulder: half triangle from 9.55 to 19.1 V) fires at the far corner.
    corner = VOLTAGE_LIMIT - V_STEP / 3.0
    assert s.evaluate(hi) == pytest.approx(corner, abs=1e-12)
    assert s.evaluate(lo) == pytest.approx(-corner, abs=1e-12)
    # Inputs are clipped to the universe.
    assert s.evaluate(10 * hi) == s.evaluate(hi)
    assert s.evaluate({"error": -1.0, "speed": -50.0, "acceleration": -1e3}) == s.evaluate(lo)
    # e = PB while closing at LVF with Z acceleration: damping cancels to Z, only Z fires.
    assert s.evaluate([0.15, -2.0, 0.0]) == pytest.approx(0.0, abs=1e-12)
    assert s.firing([0.15, -2.0, 0.0])["Z"] == 1.0
    # Halfway between PS and PB with S, Z: RS and RB both fire at 0.5 (bounded sum).
    assert s.firing([0.1125, 0.0, 0.0]) == pytest.approx(
        {"LB": 0, "LS": 0, "Z": 0, "RS": 0.5, "RB": 0.5}
    )


def _random_inputs(joint: int, n: int, seed: int) -> np.ndarray:
    lo, hi = _box(joint, 1.15)  # some points outside the universe: both clip them
    return np.random.default_rng(seed).uniform(lo, hi, size=(n, 3))


@pytest.mark.parametrize("classical, n", [(True, 20), (False, 10)])
def test_scorbot_base_matches_skfuzzy_control_system(sk_base, classical, n):
    # skfuzzy needs ~0.1 s per evaluation, hence 20 + 10 random inputs (+ 2 fixed each).
    kw = {"and_op": "min", "accumulation": "max"} if classical else {}
    s = scorbot_fuzzy_system(0, **kw)
    assert np.array_equal(s.y, np.linspace(-VOLTAGE_LIMIT, VOLTAGE_LIMIT, 401))
    sim = _sk_simulation(sk_base, classical)
    X = np.vstack([_random_inputs(0, n, seed=11 + classical), [[0.03, 0.3, 1.0], [0.15, -2, 0]]])
    ref = np.array([_sk_eval(sim, x) for x in X])
    mine = np.array([s.evaluate(x) for x in X])
    np.testing.assert_allclose(mine, ref, atol=1e-6, rtol=0)
    np.testing.assert_allclose(s.evaluate_batch(X), ref, atol=1e-6, rtol=0)
    assert np.ptp(ref) > 10.0  # the sample spans the output range, not one flat spot


def test_defuzzification_matches_skfuzzy_on_a_fixed_set():
    y = np.linspace(-VOLTAGE_LIMIT, VOLTAGE_LIMIT, 401)
    t = _sk_terms(y, -VOLTAGE_LIMIT, VOLTAGE_LIMIT, VOLTAGE_TERMS)
    # Cut levels off the 0.01 lattice of node values, so skfuzzy's exact == max is not
    # decided by rounding (at 0.7 it drops one edge sample and reports 0.048 for 0).
    cuts = {"LS": 0.335, "Z": 0.715, "RS": 0.205}
    mu = np.fmax.reduce([np.fmin(c, t[k]) for k, c in cuts.items()])
    assert defuzz_centroid(y, mu) == pytest.approx(fuzz.defuzz(y, mu, "centroid"), abs=1e-12)
    assert defuzz_bisector(y, mu) == pytest.approx(fuzz.defuzz(y, mu, "bisector"), abs=1e-9)
    assert defuzz_mom(y, mu) == pytest.approx(fuzz.defuzz(y, mu, "mom"), abs=1e-12)
    # An asymmetric set so the three methods differ.
    mu2 = np.fmax(np.fmin(0.905, t["RB"]), np.fmin(0.405, t["LS"]))
    for method, f in (("centroid", defuzz_centroid), ("bisector", defuzz_bisector)):
        assert f(y, mu2) == pytest.approx(fuzz.defuzz(y, mu2, method), abs=1e-9)
    assert defuzz_mom(y, mu2) == pytest.approx(fuzz.defuzz(y, mu2, "mom"), abs=1e-12)
    # Two plateaus of lengths 2 and 1: weighted by length, not by sample count (skfuzzy: 4.2).
    x = np.arange(11.0)
    mu3 = np.array([0, 1, 1, 1, 0, 0, 0, 1, 1, 0, 0.0])
    assert defuzz_mom(x, mu3) == pytest.approx((2 * 2.0 + 1 * 7.5) / 3)
    with pytest.raises(ValidationError):
        defuzz_centroid(x, np.zeros(11))
    with pytest.raises(ValidationError):
        defuzz_bisector(x, mu3[:5])


def _dense_reference(joint: int, x, method: str) -> float:
    """Product AND + bounded-sum accumulation, min clip, max union on a 20001-point grid."""
    u = SCORBOT_UNIVERSES[joint]
    mu = {}
    for name, terms, v in zip(
        ("error", "speed", "acceleration"),
        (ERROR_TERMS, SPEED_TERMS, ACCELERATION_TERMS),
        x,
        strict=True,
    ):
        lo, hi = u[name]
        grid = np.linspace(lo, hi, 121)
        for t, mf in _sk_terms(grid, lo, hi, terms).items():
            mu[name, t] = fuzz.interp_membership(grid, mf, np.clip(v, lo, hi))
    cut = dict.fromkeys(VOLTAGE_TERMS, 0.0)
    for e, s, a, out in rule_table(joint):
        cut[out] += mu["error", e] * mu["speed", s] * mu["acceleration", a]
    y = np.linspace(-VOLTAGE_LIMIT, VOLTAGE_LIMIT, 20001)
    t = _sk_terms(y, -VOLTAGE_LIMIT, VOLTAGE_LIMIT, VOLTAGE_TERMS)
    agg = np.fmax.reduce([np.fmin(min(cut[k], 1.0), t[k]) for k in VOLTAGE_TERMS])
    return float(fuzz.defuzz(y, agg, method))


@pytest.mark.parametrize("method, tol", [("centroid", 1e-6), ("bisector", 1e-6), ("mom", 2e-3)])
def test_engine_defuzzifiers_against_a_dense_skfuzzy_reference(method, tol):
    # A 20001-point engine against skfuzzy primitives on the same dense grid; mom's
    # tolerance is one grid step (skfuzzy averages samples, the engine the exact plateau).
    s = scorbot_fuzzy_system(1, defuzz=method, resolution=20001)
    X = _random_inputs(1, 6, seed=5)
    mine = [s.evaluate(x) for x in X]
    ref = [_dense_reference(1, x, method) for x in X]
    np.testing.assert_allclose(mine, ref, atol=tol, rtol=0)
    np.testing.assert_allclose(s.evaluate_batch(X), mine, atol=1e-12, rtol=0)
    # The default 401-point grid stays within 1 mV of the dense answer (measured 0.2 mV).
    coarse = scorbot_fuzzy_system(1, defuzz=method)
    bound = {"centroid": 1e-3, "bisector": 1e-3, "mom": 2e-3}[method]
    np.testing.assert_allclose([coarse.evaluate(x) for x in X], ref, atol=bound, rtol=0)


@pytest.mark.parametrize(
    "kw",
    [
        {},
        {"and_op": "min", "accumulation": "max"},
        {"defuzz": "bisector"},
        {"defuzz": "mom"},
    ],
)
def test_batch_equals_single(kw):
    s = scorbot_fuzzy_system(2, **kw)
    X = _random_inputs(2, 60, seed=8)
    np.testing.assert_allclose(
        s.evaluate_batch(X, chunk=17), [s.evaluate(x) for x in X], atol=1e-11
    )


def test_batch_equals_single_for_larsen_and_or_rules():
    s = _toy_system(TOY_TEXT + "\nIF a IS hi OR b IS hi THEN y IS zero", implication="prod")
    extra = "\nIF a IS lo OR b IS hi THEN y IS pos"
    t = _toy_system(TOY_TEXT + extra, or_op="probor", and_op="prod", accumulation="sum")
    X = np.random.default_rng(4).uniform(0, 1, size=(40, 2))
    for sys_ in (s, t):
        np.testing.assert_allclose(
            sys_.evaluate_batch(X), [sys_.evaluate(x) for x in X], atol=1e-12
        )
    x = [0.3, 0.2]
    assert s.firing(x) == pytest.approx({"neg": 0.7, "zero": 0.3, "pos": 0.2})
    # probor: 1 - (1 - 0.7)(1 - 0.2) = 0.76, plus (hi AND hi) = 0.06, bounded at 1.
    assert t.firing(x)["pos"] == pytest.approx(0.76 + 0.3 * 0.2)
    # Larsen: terms scaled by their cut, max union; skfuzzy's centroid on the same grid.
    y = s.y
    agg = np.fmax.reduce(
        [
            0.7 * fuzz.trimf(y, [-10, -6, -2]),
            0.3 * fuzz.trimf(y, [-4, 0, 4]),
            0.2 * fuzz.trimf(y, [2, 6, 10]),
        ]
    )
    assert s.evaluate(x) == pytest.approx(fuzz.defuzz(y, agg, "centroid"), abs=1e-12)


# --------------------------------------------------------------------------- surface


def test_surface_is_exact_at_nodes_and_close_elsewhere():
    s = scorbot_fuzzy_system(0)
    surf = s.surface(41)
    ge, gs, ga = surf.grids
    rng = np.random.default_rng(2)
    for _ in range(20):
        i, j, k = rng.integers(0, 41, size=3)
        node = [ge[i], gs[j], ga[k]]
        assert surf(node) == pytest.approx(s.evaluate(node), abs=1e-12)
    X = _random_inputs(0, 300, seed=9)
    np.testing.assert_allclose(surf.batch(X), [surf(x) for x in X], atol=1e-12)
    # Measured 0.1397 V over 50000 samples, 0.1149 V over these 4000; bound a bit above.
    err = surf.max_error(samples=4000, seed=0)
    assert 0.01 < err < 0.125
    with pytest.raises(ValidationError):
        s.surface(1)
    with pytest.raises(ValidationError):
        surf.max_error(samples=0)


def test_surface_of_a_two_input_system():
    s = _toy_system(TOY_TEXT)
    surf = s.surface((5, 9))
    assert surf.values.shape == (5, 9)
    A, B = np.meshgrid(*surf.grids, indexing="ij")
    nodes = np.column_stack([A.ravel(), B.ravel()])
    np.testing.assert_allclose([surf(p) for p in nodes], s.evaluate_batch(nodes), atol=1e-12)
    P = np.random.default_rng(6).uniform(-0.1, 1.1, size=(40, 2))
    np.testing.assert_allclose([surf(p) for p in P], surf.batch(P), atol=1e-12)
    assert 0.0 < surf.max_error(samples=500) < 1.0


def test_surface_interpolation_is_exact_for_a_trilinear_table():
    # Any function a + b x + c y z + d x y z is reproduced exactly by trilinear interpolation.
    grids = (np.linspace(-1, 1, 5), np.linspace(0, 3, 4), np.linspace(-2, 2, 3))
    G = np.meshgrid(*grids, indexing="ij")
    f = lambda x, y, z: 0.5 - 2.0 * x + 1.5 * y * z + 0.25 * x * y * z  # noqa: E731
    surf = ControlSurface(scorbot_fuzzy_system(0), grids, f(*G))
    P = np.random.default_rng(1).uniform([-1, 0, -2], [1, 3, 2], size=(50, 3))
    np.testing.assert_allclose(surf.batch(P), f(*P.T), atol=1e-12)
    np.testing.assert_allclose([surf(p) for p in P], f(*P.T), atol=1e-12)
    assert surf([5.0, -1.0, 9.0]) == pytest.approx(f(1.0, 0.0, 2.0))  # clipped to the grid
    with pytest.raises(ValidationError) as err:
        ControlSurface(surf.system, (np.array([0.0, 1.0, 3.0]), *grids[1:]), f(*G)[:3])
    assert err.value.field == "grids[0]"
    with pytest.raises(ValidationError) as err:
        ControlSurface(surf.system, grids, f(*G)[:, :2])
    assert err.value.field == "values"


# --------------------------------------------------------------------------- SCORBOT design


def _sweep(s: MamdaniSystem, joint: int, axis: int = 0) -> np.ndarray:
    """Outputs on a 201-point sweep of input ``axis`` (last array axis) at 13 x 7 values of
    the other two, at thirds of a term step (memberships 1/3, 2/3 included)."""
    u = SCORBOT_UNIVERSES[joint]
    lims = [u["error"], u["speed"], u["acceleration"]]
    others = [d for d in range(3) if d != axis]
    vals = [
        np.linspace(*lims[others[0]], 13),
        np.linspace(*lims[others[1]], 7),
        np.linspace(*(1.1 * np.array(lims[axis])), 201),
    ]
    mesh = np.meshgrid(*vals, indexing="ij")
    X = np.empty((mesh[0].size, 3))
    for d, m in zip([*others, axis], mesh, strict=True):
        X[:, d] = m.ravel()
    return s.evaluate_batch(X).reshape(mesh[0].shape)


@pytest.mark.parametrize("joint", [0, 1, 2])
def test_scorbot_output_is_monotone_odd_and_bounded(joint):
    s = scorbot_fuzzy_system(joint)
    u = _sweep(s, joint)
    assert np.diff(u, axis=-1).min() >= -1e-9  # non-decreasing in the error
    assert np.ptp(u) > 30.0
    X = _random_inputs(joint, 200, seed=joint)
    np.testing.assert_allclose(s.evaluate_batch(-X), -s.evaluate_batch(X), atol=1e-9)
    corner = VOLTAGE_LIMIT - V_STEP / 3.0
    assert np.abs(u).max() == pytest.approx(corner, abs=1e-9)  # saturates inside +-19.1 V
    assert np.abs(s.evaluate_batch(X)).max() <= corner + 1e-9


def test_scorbot_output_is_also_monotone_in_speed_and_acceleration():
    s = scorbot_fuzzy_system(1)
    for axis in (1, 2):
        assert np.diff(_sweep(s, 1, axis), axis=-1).min() >= -1e-9


def test_classical_min_max_variant_is_not_monotone():
    # The documented reason for the product / bounded-sum default: with min AND and max
    # accumulation, a term fired by two neighbouring error rows dips to 0.5 in between.
    s = scorbot_fuzzy_system(0, and_op="min", accumulation="max")
    assert np.diff(_sweep(s, 0), axis=-1).min() < -0.02


def test_rule_table_is_the_documented_pd_d2_law():
    rows = rule_table(1)
    assert len(rows) == 75 == len(RULES_SCORBOT.splitlines())
    assert rows == rule_table(0) == rule_table(2)
    assert {(e, s, a) for e, s, a, _ in rows} == {
        (e, s, a) for e in ERROR_TERMS for s in SPEED_TERMS for a in ACCELERATION_TERMS
    }
    for e, s, a, v in rows:
        level = (
            ERROR_TERMS.index(e) - 2 + SPEED_TERMS.index(s) - 2 + ACCELERATION_TERMS.index(a) - 1
        )
        assert VOLTAGE_TERMS.index(v) - 2 == max(-2, min(2, level))
        assert SCORBOT_RULE_TABLES[a][ERROR_TERMS.index(e)][SPEED_TERMS.index(s)] == v
    assert "IF error IS PB AND speed IS S AND acceleration IS Z THEN voltage IS RB" in RULES_SCORBOT
    s = scorbot_fuzzy_system(1)
    assert len(s.rules) == 75
    assert s.inputs[0].universe == (-2.0, 2.0) and s.inputs[1].universe == (-5.0, 5.0)
    # Sign convention: a lagging joint (e > 0) at rest gets a positive voltage.
    assert s.evaluate([0.5, 0.0, 0.0]) > 0.0


# --------------------------------------------------------------------------- rule bases as data


def _spec_scorbot(joint: int) -> dict:
    u = SCORBOT_UNIVERSES[joint]
    return {
        "inputs": [
            {"name": "error", "universe": list(u["error"]), "terms": list(ERROR_TERMS)},
            {"name": "speed", "universe": list(u["speed"]), "terms": list(SPEED_TERMS)},
            {
                "name": "acceleration",
                "universe": list(u["acceleration"]),
                "terms": list(ACCELERATION_TERMS),
            },
        ],
        "output": {
            "name": "voltage",
            "universe": [-VOLTAGE_LIMIT, VOLTAGE_LIMIT],
            "terms": list(VOLTAGE_TERMS),
        },
        "rules": RULES_SCORBOT,
        "and_op": "prod",
        "accumulation": "sum",
    }


def test_a_rule_base_from_plain_data_is_the_same_system():
    s = MamdaniSystem.from_spec(_spec_scorbot(2))
    ref = scorbot_fuzzy_system(2)
    assert s == ref and hash(s) == hash(ref) and s is not ref
    X = _random_inputs(2, 30, seed=21)
    np.testing.assert_array_equal(s.evaluate_batch(X), ref.evaluate_batch(X))
    assert s != scorbot_fuzzy_system(2, and_op="min", accumulation="max")
    # explicit shapes: [a, b, c] triangle, [a, b, c, d] trapezoid, {mean, sigma} Gaussian
    spec = {
        "inputs": [
            {
                "name": "e",
                "universe": [-1, 1],
                "terms": {"N": [-math.inf, -math.inf, -1, 0], "Z": [-1, 0, 1], "P": [0, 1, 2]},
            }
        ],
        "output": {"name": "u", "universe": [-3, 3], "terms": {"N": {"mean": -2, "sigma": 1}}},
        "rules": ["IF e IS N THEN u IS N"],
    }
    g = MamdaniSystem.from_spec(spec)
    assert g.inputs[0].terms["P"] == Triangular(0, 1, 2)
    assert g.output.terms["N"] == Gaussian(-2.0, 1.0)


@pytest.mark.parametrize(
    "patch, field",
    [
        ({"inputs": []}, "rule_base.inputs"),
        ({"extra": 1}, "rule_base.extra"),
        (
            {"output": {"name": "u", "universe": [1, -1], "terms": ["a", "b"]}},
            "rule_base.output.universe",
        ),
        (
            {"output": {"name": "u", "universe": [-1, 1], "terms": {"a": [1, 2]}}},
            "rule_base.output.terms.a",
        ),
        ({"output": {"name": "u", "universe": [-1, 1]}}, "rule_base.output.terms"),
        ({"rules": "IF e IS X THEN u IS a"}, "rule_base.rules[0]"),
        ({"and_op": "max"}, "rule_base.and_op"),
    ],
)
def test_rule_base_data_errors_name_the_key(patch, field):
    spec = {
        "inputs": [{"name": "e", "universe": [-1, 1], "terms": ["N", "P"]}],
        "output": {"name": "u", "universe": [-1, 1], "terms": ["a", "b"]},
        "rules": "IF e IS N THEN u IS a\nIF e IS P THEN u IS b",
        **patch,
    }
    with pytest.raises(ValidationError) as err:
        MamdaniSystem.from_spec(spec)
    assert err.value.field == field


def test_cached_surface_is_written_once_and_read_back(tmp_path, monkeypatch):
    monkeypatch.setenv("ARMBENCH_CACHE", str(tmp_path))
    s = _toy_system(TOY_TEXT + "\nIF a IS lo AND b IS hi THEN y IS neg")  # a key no one else has
    surf = cached_surface(s, 9)
    files = list(tmp_path.glob("fuzzy-surface-*.npy"))
    assert len(files) == 1
    np.testing.assert_array_equal(np.load(files[0]), s.surface(9).values)
    assert cached_surface(s, 9) is surf  # the process keeps it
    # an equal system built again finds the table; a different grid is another table
    again = _toy_system(TOY_TEXT + "\nIF a IS lo AND b IS hi THEN y IS neg")
    assert cached_surface(again, 9) is surf
    cached_surface(s, 5)
    assert len(list(tmp_path.glob("fuzzy-surface-*.npy"))) == 2


@pytest.mark.parametrize("k", [1, 2, 3])
def test_compiled_interpolation_matches_the_surface_and_is_exact_for_multilinear(k):
    rng = np.random.default_rng(k)
    G = 6
    lo = rng.uniform(-2, 0, size=(2, k))
    step = rng.uniform(0.1, 0.5, size=(2, k))
    grids = [[lo[j, d] + step[j, d] * np.arange(G) for d in range(k)] for j in range(2)]
    coef = rng.normal(size=(2, 2**k))

    def f(j, pts):  # sum over corners of c * prod(x_d or 1): multilinear in every input
        out = np.zeros(len(pts))
        for c in range(2**k):
            term = np.full(len(pts), coef[j, c])
            for d in range(k):
                if (c >> d) & 1:
                    term = term * pts[:, d]
            out += term
        return out

    values = np.stack(
        [f(j, np.stack(np.meshgrid(*grids[j], indexing="ij"), -1).reshape(-1, k)) for j in range(2)]
    )
    P = np.stack([rng.uniform(g[:, 0], g[:, -1]) for g in map(np.array, grids)])  # (2, k)
    P[1, 0] = grids[1][0][-1] + 3.0  # beyond the grid: clipped to the last node
    out = np.empty(2)
    interpolate(values, lo, step, G, k, P, out, np.empty(k))
    clipped = P.copy()
    clipped[1, 0] = grids[1][0][-1]
    for j in range(2):
        assert out[j] == pytest.approx(f(j, clipped[j : j + 1])[0], abs=1e-12)
        surf = ControlSurface(None, grids[j], values[j].reshape((G,) * k))
        assert out[j] == pytest.approx(surf.batch(P[j : j + 1])[0], abs=1e-12)


# --------------------------------------------------------------------------- FuzzyController


@pytest.fixture(scope="module")
def scorbot_arm():
    from armbench.model import robots

    return robots.load("scorbot-er-v-plus")


def _ctx(n: int):
    from armbench.control.base import SimContext

    z = np.zeros((4, n))
    return SimContext(n, 1e-3, np.zeros(n), np.zeros(n), np.arange(4) * 1e-3, z, z, z)


def _samples(n: int, count: int = 6, seed: int = 0):
    from armbench.control.base import Measurement, Reference

    rng = np.random.default_rng(seed)
    scale = np.array([0.04, 0.5, 1.0])
    out = []
    for k in range(count):
        y = Measurement(*(rng.normal(0.0, s, n) for s in scale))
        r = Reference(*(rng.normal(0.0, s, n) for s in scale), k=k)
        out.append((y, r))
    return out


def _actuator_torque(arm, V, qd):
    """Forward actuator model written out (quasi-static): tau = N Kt (V - Ke N qd)/R - N^2 Bm qd."""
    N = np.array([a.ratio for a in arm.actuators])
    m = [a.motor for a in arm.actuators]
    Kt, Ke, R, Bm = (np.array([getattr(x, f) for x in m]) for f in ("Kt", "Ke", "R", "Bm"))
    return N * Kt * (V - Ke * N * qd) / R - N**2 * Bm * qd


@pytest.mark.parametrize("exact", [False, True])
@pytest.mark.parametrize("form", ["positional", "incremental"])
@pytest.mark.parametrize("gravity", [False, True])
def test_fuzzy_controller_steps_in_every_configuration(scorbot_arm, exact, form, gravity):
    from armbench.control.fuzzy.controller import FuzzyController

    arm = scorbot_arm
    kw = {"exact": exact, "form": form, "output_gain": 100.0}
    c = FuzzyController(**kw, gravity_compensation=gravity, model=arm if gravity else None)
    rules_only = FuzzyController(**kw)
    st, st0 = c.init_state(_ctx(3)), rules_only.init_state(_ctx(3))
    systems = scorbot_table4()
    acc = np.zeros(3)
    free_joints = 0
    for y, r in _samples(3):
        u = c.step(st, 0.0, y, r)
        u0 = rules_only.step(st0, 0.0, y, r)
        assert u.shape == (3,) and np.all(np.abs(u) <= VOLTAGE_LIMIT)
        # the rule part, straight from the engine on (e, e', e'')
        x = np.column_stack([r.q - y.q, r.qd - y.qd, r.qdd - y.qdd])
        F = np.array([s.evaluate(x[j]) for j, s in enumerate(systems)])
        if form == "incremental":
            acc = np.clip(acc + 1e-3 * 100.0 * F, -VOLTAGE_LIMIT, VOLTAGE_LIMIT)
            F = acc
        # the 41^3 surface is within 0.14 V of exact inference (docs/fuzzy-scorbot.md)
        np.testing.assert_allclose(u0, F, atol=1e-12 if exact else 0.15)
        if gravity:
            # forward actuator model: the added voltage delivers g(q) + friction(qd_ref)
            free = (np.abs(u) < VOLTAGE_LIMIT) & (np.abs(u0) < VOLTAGE_LIMIT)
            tau = arm.gravity(y.q) + arm.friction(r.qd)
            got = _actuator_torque(arm, u - u0, y.qd)
            np.testing.assert_allclose(got[free], tau[free], rtol=1e-9, atol=1e-12)
            free_joints += int(free.sum())
        else:
            np.testing.assert_array_equal(u, u0)
    assert free_joints >= 6 or not gravity
    assert c.compiled_step(st) is not None  # the kernel in both modes


@pytest.mark.parametrize("exact", [False, True])
@pytest.mark.parametrize("gravity", [False, True])
def test_compiled_step_is_the_python_step_and_shares_the_state(scorbot_arm, exact, gravity):
    from armbench.control.fuzzy.controller import FuzzyController
    from armbench.control.kernel import MEASUREMENT, REFERENCE

    c = FuzzyController(
        form="incremental",
        output_gain=100.0,
        exact=exact,
        gravity_compensation=gravity,
        model=scorbot_arm if gravity else None,
    )
    st = c.init_state(_ctx(3))
    twin = c.copy_state(st)
    cs = c.compiled_step(twin)
    # the surface kernel, or the same template with the compiled inference bound in
    assert cs.fn is (bind(fuzzy_step, rule_output=exact_output) if exact else fuzzy_step)
    assert cs.state is twin.memory and cs.params is twin.params
    assert twin.params.gravity == gravity
    yk, rk = np.zeros(3, MEASUREMENT), np.zeros((1, 3), REFERENCE)
    for y, r in _samples(3, count=8, seed=3):
        u = c.step(st, 0.0, y, r)
        v = np.empty(3)
        yk["q"], yk["qd"], yk["qdd"] = y.q, y.qd, y.qdd
        rk[0]["q"], rk[0]["qd"], rk[0]["qdd"] = r.q, r.qd, r.qdd
        cs.fn(cs.params, cs.state, r.k, 0.0, c.Ts, yk, y.F, rk, v)
        np.testing.assert_array_equal(v, u)  # one code: bit for bit
        if gravity:  # the compiled RNEA's g(q) is Pinocchio's
            g = twin.memory.g
            np.testing.assert_allclose(g, scorbot_arm.gravity(y.q), rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(twin.memory.acc, st.memory.acc)
    assert np.abs(st.memory.acc).max() > 0.1
    # a copy is independent of the run it came from
    branch = c.copy_state(st)
    y, r = _samples(3, count=1, seed=9)[0]
    c.step(branch, 0.0, y, r)
    assert not np.array_equal(branch.memory.acc, st.memory.acc)


def test_incremental_form_clamps_at_the_output_universe():
    from armbench.control.base import Measurement, Reference
    from armbench.control.fuzzy.controller import FuzzyController

    c = FuzzyController(form="incremental", output_gain=200.0, exact=True)
    st = c.init_state(_ctx(3))
    z = np.zeros(3)
    lag = Reference(np.full(3, 5.0), z, z)  # far beyond every error universe
    for _ in range(20):  # 15.92 V * 0.2 per sample: at the limit after 6 samples
        u = c.step(st, 0.0, Measurement(z, z, z), lag)
    np.testing.assert_array_equal(u, VOLTAGE_LIMIT)
    # clamping anti-windup: the first sample of the opposite error leaves the limit
    lead = Reference(np.full(3, -5.0), z, z)
    u = c.step(st, 0.0, Measurement(z, z, z), lead)
    corner = VOLTAGE_LIMIT - V_STEP / 3.0  # the rule output at the far corner
    np.testing.assert_allclose(u, VOLTAGE_LIMIT - 0.2 * corner, atol=1e-12)


def test_fuzzy_controller_equality_and_validation(scorbot_arm):
    from armbench.control.fuzzy.controller import FuzzyController

    a = FuzzyController(form="incremental", output_gain=100.0, input_gain=[1, 2, 1])
    b = scorbot_paper.fuzzy_table4(form="incremental", output_gain=100, input_gain=(1.0, 2.0, 1.0))
    assert a == b and hash(a) == hash(b)
    assert a != FuzzyController(form="incremental", output_gain=100.0)
    spec = _spec_scorbot(0)
    assert FuzzyController(rule_base=spec) == FuzzyController(rule_base=spec)
    assert FuzzyController(rule_base=spec).systems(3) == (scorbot_fuzzy_system(0),) * 3
    per_joint = FuzzyController(rule_base=list(scorbot_table4()))
    assert per_joint.systems(3) == scorbot_table4()
    cases = [
        ({"rule_base": "nope"}, "rule_base"),
        ({"rule_base": 3}, "rule_base"),
        ({"rule_base": [spec, 4]}, "rule_base[1]"),
        ({"rule_base": {**spec, "inputs": spec["inputs"][:0]}}, "rule_base.inputs"),
        ({"grid": 2}, "grid"),
        ({"grid": True}, "grid"),
        ({"form": "velocity"}, "form"),
        ({"output_gain": 0.0}, "output_gain"),
        ({"input_gain": [1, 1]}, "input_gain"),
        ({"input_gain": [[1, 1, 1]] * 2}, "input_gain"),
        ({"input_gain": [1, -1, 1]}, "input_gain"),
        ({"gravity_compensation": True}, "model"),
        ({"Ts": 0.0}, "Ts"),
        ({"model": "scorbot"}, "model"),
    ]
    for kw, field in cases:
        with pytest.raises(ValidationError) as err:
            FuzzyController(**kw)
        assert err.value.field == field, kw
    with pytest.raises(ValidationError) as err:
        FuzzyController(rule_base=list(scorbot_table4())[:2], model=scorbot_arm)
    assert err.value.field == "rule_base"
    with pytest.raises(ValidationError) as err:
        FuzzyController().init_state(_ctx(2))  # three systems, two joints
    assert err.value.field == "rule_base"


FUZZY_PD = {  # a two-input fuzzy PD on (e, e'), the same for every joint
    "inputs": [
        {"name": "e", "universe": [-0.05, 0.05], "terms": ["N", "Z", "P"]},
        {"name": "de", "universe": [-1.0, 1.0], "terms": ["N", "Z", "P"]},
    ],
    "output": {"name": "v", "universe": [-12.0, 12.0], "terms": ["NB", "N", "Z", "P", "PB"]},
    "rules": """
        IF e IS N AND de IS N THEN v IS NB
        IF e IS N AND de IS Z THEN v IS N
        IF e IS N AND de IS P THEN v IS Z
        IF e IS Z AND de IS N THEN v IS N
        IF e IS Z AND de IS Z THEN v IS Z
        IF e IS Z AND de IS P THEN v IS P
        IF e IS P AND de IS N THEN v IS Z
        IF e IS P AND de IS Z THEN v IS P
        IF e IS P AND de IS P THEN v IS PB
    """,
    "and_op": "prod",
    "accumulation": "sum",
}


def test_any_rule_base_runs_closed_loop(scorbot_arm):
    from armbench.control.base import Measurement, Reference
    from armbench.control.fuzzy.controller import FuzzyController
    from armbench.motion.trajectory import Constant
    from armbench.sim.sensors import Sensors
    from armbench.sim.simulate import Scenario, simulate

    # the output universe (+-12 V) limits the command, not the motors' 19.1 V
    inc = FuzzyController(rule_base=FUZZY_PD, form="incremental", output_gain=500.0)
    st, z = inc.init_state(_ctx(3)), np.zeros(3)
    for _ in range(10):
        u = inc.step(st, 0.0, Measurement(z, z, z), Reference(np.ones(3), z, z))
    np.testing.assert_array_equal(u, 12.0)
    q_ref = np.array([0.3, 0.8, -0.6])
    final = {}
    for gravity in (True, False):
        c = FuzzyController(
            rule_base=FUZZY_PD, grid=21, gravity_compensation=gravity, model=scorbot_arm
        )
        assert c.compiled_step(c.init_state(_ctx(3))) is not None  # g(q) compiled too
        sc = Scenario(
            robot=scorbot_arm,
            controller=c,
            reference=Constant(q_ref),
            duration=0.3,
            sensors=Sensors.ideal(),
            q0=q_ref - 0.03,
            qd0=np.zeros(3),
        )
        res = simulate(sc)
        assert np.abs(res.voltage).max() <= 12.0 + 1e-12
        final[gravity] = np.abs(res.q_ref - res.q)[-1]
    # with the feed-forward the 0.03 rad lag is gone (measured 0.3, 2.0, 1.0 mrad); a fuzzy
    # PD alone lets the shoulder sag under its load (measured 0.106 rad)
    assert np.all(final[True] < 0.1 * 0.03)
    assert final[False][1] > 0.05


# --------------------------------------------------------------------------- compiled inference


def _variants() -> list[MamdaniSystem]:
    """Systems covering every engine option: Gaussian, triangle and shoulder terms, AND and
    OR rules with don't-cares, min/prod AND, max/probor OR, max/sum accumulation, clip and
    scale implication, the three defuzzifiers, resolutions on and off the breakpoints."""
    lohi = {"lo": Trapezoidal(-math.inf, -math.inf, 0.0, 1.0), "hi": Trapezoidal(0, 1, 2, 2)}
    a = FuzzyVariable("a", (0.0, 1.0), lohi)
    b = FuzzyVariable(
        "b",
        (0.0, 1.0),
        {"n": Gaussian(0.0, 0.3), "m": Triangular(0.2, 0.5, 0.8), "p": Gaussian(1.0, 0.3)},
    )
    y = FuzzyVariable(
        "y",
        (-10.0, 10.0),
        {
            "neg": Triangular(-10.0, -6.0, -2.0),
            "zero": Triangular(-4.0, 0.0, 4.0),
            "pos": Trapezoidal(2.0, 6.0, 7.0, 10.0),
            "g": Gaussian(3.0, 2.0),
        },
    )
    rules = """
        IF a IS lo AND b IS n THEN y IS neg
        IF a IS lo AND b IS p THEN y IS zero
        IF b IS m THEN y IS g
        IF a IS hi OR b IS p THEN y IS pos
        IF a IS lo OR b IS m THEN y IS zero
    """
    out = []
    for imp in ("min", "prod"):
        for defuzz in ("centroid", "bisector", "mom"):
            for ops in (("min", "max", "max"), ("prod", "probor", "sum")):
                kw = dict(zip(("and_op", "or_op", "accumulation"), ops, strict=True))
                res = (101, 37, 400)[len(out) % 3]
                out.append(
                    MamdaniSystem(
                        [a, b], y, rules, implication=imp, defuzz=defuzz, resolution=res, **kw
                    )
                )
    return out


def _infer_all(systems, X) -> np.ndarray:
    from armbench.control.fuzzy.compiled import infer, pack, scratch

    tab = pack(systems)  # every system in one padded table, as the controller packs joints
    s, n = scratch(tab), len(systems)
    out = np.empty((len(X), n))
    for row, x in zip(out, np.asarray(X, dtype=float), strict=True):
        infer(tab, s, np.tile(x, (n, 1)), row)  # system j at x, for every j
    return out.T


def test_compiled_inference_is_the_engine_for_every_option():
    systems = _variants()
    X = np.random.default_rng(21).uniform(-0.2, 1.2, size=(400, 2))  # some beyond the universe
    got = _infer_all(systems, X)
    for j, s in enumerate(systems):
        ref = np.array([s.evaluate(x) for x in X])
        np.testing.assert_allclose(got[j], ref, atol=1e-12, rtol=0, err_msg=repr(s))
        assert np.ptp(ref) > 5.0  # the sample spans the output, not one flat spot


@pytest.mark.parametrize(
    "kw",
    [{}, {"and_op": "min", "accumulation": "max"}, {"defuzz": "bisector"}, {"defuzz": "mom"}],
)
def test_compiled_inference_is_the_engine_on_the_scorbot_systems(kw):
    systems = scorbot_table4(**kw)
    for j, s in enumerate(systems):
        X = _random_inputs(j, 300, seed=30 + j)
        got = _infer_all([s], X)[0]
        np.testing.assert_allclose(got, [s.evaluate(x) for x in X], atol=1e-12, rtol=0)
    # the closed-form corner: only RB fires, a rising half triangle from 9.55 to 19.1 V:
    # centroid 2/3 along it, bisector 1/sqrt(2) along it, maximum at its end
    along = {"centroid": 2 / 3, "bisector": 1 / math.sqrt(2), "mom": 1.0}[
        kw.get("defuzz", "centroid")
    ]
    corner = V_STEP * (1.0 + along)
    lo, hi = _box(0)
    np.testing.assert_allclose(_infer_all(systems[:1], [hi, lo])[0], [corner, -corner], atol=1e-12)


def test_compiled_inference_matches_skfuzzy(sk_base):
    # scikit-fuzzy's ControlSystem, an independent implementation, within its
    # discretization (the engine's own bound against it)
    s = scorbot_fuzzy_system(0)
    sim = _sk_simulation(sk_base, classical=False)
    X = np.vstack([_random_inputs(0, 8, seed=41), [[0.03, 0.3, 1.0], [0.15, -2, 0]]])
    ref = np.array([_sk_eval(sim, x) for x in X])
    np.testing.assert_allclose(_infer_all([s], X)[0], ref, atol=1e-6, rtol=0)
    assert np.ptp(ref) > 10.0


def test_compiled_inference_of_one_input_and_where_the_engine_raises():
    e = FuzzyVariable("e", (-1.0, 1.0), evenly_spaced_terms(["N", "Z", "P"], (-1.0, 1.0)))
    v = FuzzyVariable("v", (-1.0, 1.0), evenly_spaced_terms(["N", "Z", "P"], (-1.0, 1.0)))
    full = MamdaniSystem(
        [e], v, "IF e IS N THEN v IS N\nIF e IS Z THEN v IS Z\nIF e IS P THEN v IS P"
    )
    gap = MamdaniSystem([e], v, "IF e IS Z THEN v IS Z")  # nothing fires at |e| = 1
    X = np.array([[-1.5], [-0.7], [-0.2], [0.0], [0.35], [0.9], [1.0], [np.nan]])
    got = _infer_all([full, gap], X)
    np.testing.assert_allclose(got[0, :-1], [full.evaluate(x) for x in X[:-1]], atol=1e-12)
    np.testing.assert_allclose(got[1, 1:6], [gap.evaluate(x) for x in X[1:6]], atol=1e-12)
    # the engine raises (a NaN input, no rule firing); the kernel answers NaN
    for s, x in ((full, X[-1]), (gap, X[0]), (gap, X[6])):
        with pytest.raises(ValidationError):
            s.evaluate(x)
    assert np.isnan(got[0, -1]) and np.isnan(got[1, [0, 6, 7]]).all()


def _fuzzy_run(arm, controller, duration=0.3, q0_offset=0.03):
    from armbench.motion.trajectory import Quintic
    from armbench.sim.sensors import Sensors
    from armbench.sim.simulate import Scenario

    q1 = np.array([0.3, 0.8, -0.6])
    return Scenario(
        robot=arm,
        controller=controller,
        reference=Quintic(q1 - 0.2, q1, duration),
        duration=duration,
        sensors=Sensors.ideal(),
        q0=q1 - 0.2 - q0_offset,
        qd0=np.zeros(3),
    )


@pytest.mark.parametrize(
    "kw",
    [
        {},
        {"exact": True},
        {"exact": True, "gravity_compensation": True, "form": "incremental", "output_gain": 50.0},
        {"exact": True, "rule_base": "pd"},
    ],
    ids=["surface", "exact", "exact-incremental-G", "exact-pd"],
)
def test_whole_run_compiled_equals_python_path(scorbot_arm, kw):
    from armbench.control.fuzzy.controller import FuzzyController
    from armbench.sim.simulate import simulate

    if kw.get("rule_base") == "pd":
        kw = {**kw, "rule_base": FUZZY_PD}
    c = FuzzyController(model=scorbot_arm, **kw)
    assert c.compiled_step(c.init_state(_ctx(3))) is not None  # the whole run is compiled
    sc = _fuzzy_run(scorbot_arm, c)
    a, b = simulate(sc), simulate(sc, compiled=False)
    for name in ("q", "qd", "command"):
        np.testing.assert_allclose(getattr(a, name), getattr(b, name), rtol=1e-12, atol=1e-12)
    assert np.ptp(a.command, axis=0).min() > 0.5  # the commands move: a real comparison


def test_exact_whole_run_commands_are_the_engine_on_the_logged_errors(scorbot_arm):
    # the compiled loop's commands, recomputed by the Python engine from the logged run:
    # a fuzzy PD on (e, e') has no backward-differenced input, so the log holds it all
    from armbench.control.fuzzy.controller import FuzzyController
    from armbench.sim.simulate import simulate

    c = FuzzyController(rule_base=FUZZY_PD, exact=True, model=scorbot_arm)
    res = simulate(_fuzzy_run(scorbot_arm, c))
    s = MamdaniSystem.from_spec(FUZZY_PD)
    rows = np.flatnonzero(res.controller_samples)[::7]
    e = (res.q_ref - res.q_meas)[rows]
    de = (res.qd_ref - res.qd)[rows]
    want = np.array([[s.evaluate([e[i, j], de[i, j]]) for j in range(3)] for i in range(rows.size)])
    np.testing.assert_allclose(res.command[rows], want, atol=1e-9, rtol=0)
    assert np.ptp(want) > 5.0


@pytest.mark.parametrize("compiled", [True, False])
def test_a_rule_base_gap_stops_the_run_at_its_time_and_joint(scorbot_arm, compiled):
    from armbench.control.fuzzy.controller import FuzzyController
    from armbench.sim.simulate import simulate
    from armbench.util.errors import DivergenceError

    spec = {**FUZZY_PD, "rules": "IF e IS Z AND de IS Z THEN v IS Z"}  # |e| near 0.05: none
    c = FuzzyController(rule_base=spec, exact=True, model=scorbot_arm)
    with pytest.raises(DivergenceError) as err:
        simulate(_fuzzy_run(scorbot_arm, c, q0_offset=0.1), compiled=compiled)
    ev = err.value
    assert (ev.t, ev.joint, ev.quantity) == (0.0, 0, "voltage command") and math.isnan(ev.value)
