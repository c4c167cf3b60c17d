"""Mamdani fuzzy inference: membership functions, linguistic variables, rules and a
multi-input, single-output Mamdani system, with its tabulated control surface.

Nothing here is specific to a robot: a rule base is data (inputs with their universes and
terms, rules, an output universe); :mod:`armbench.control.fuzzy.presets` holds published
ones (the SCORBOT-ER V plus Table 4 controllers) and
:class:`armbench.control.fuzzy.controller.FuzzyController` runs any of them per joint.

Engine semantics (chosen to match scikit-fuzzy 0.5 ``ControlSystem`` to round-off):

* Inputs are clipped to their universe before fuzzification (skfuzzy's ``clip_to_bounds``).
  Input memberships are evaluated analytically, so no input grid is involved.
* Rule strength: AND/OR of the conditions (min/prod, max/probor); rules sharing a
  consequent term combine into that term's cut level by max or bounded sum (skfuzzy's
  ``accumulation_method``).
* The output universe is sampled on ``resolution`` evenly spaced points. Each output term is
  represented by the piecewise-linear interpolant of its samples; the aggregated set
  ``max_k min(cut_k, mf_k(y))`` (or ``max_k cut_k mf_k(y)``) is sampled on the grid plus the
  points where each clipped term reaches its cut level, and centroid/bisector are the exact
  integrals of the piecewise-linear function through those points. Kinks where two
  different terms cross inside one grid cell are interpolated linearly, like skfuzzy; the
  error is O(h^2) (0.2-0.4 mV for the SCORBOT systems at 401 points) and is zero where
  clipped terms do not overlap.
* ``mom`` is the mean of the set where that piecewise-linear aggregate is maximal.
"""

from __future__ import annotations

import math
from bisect import bisect_left
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from armbench.control.fuzzy.surface import ControlSurface
from armbench.util.errors import ValidationError
from armbench.util.validate import choice

__all__ = [
    "FuzzyVariable",
    "Gaussian",
    "MamdaniSystem",
    "MembershipFunction",
    "Rule",
    "Trapezoidal",
    "Triangular",
    "defuzz_bisector",
    "defuzz_centroid",
    "defuzz_mom",
    "evenly_spaced_terms",
]


# --------------------------------------------------------------------------- membership functions


def _real(field: str, value: Any, *, allow_inf: bool = False) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValidationError(field, f"must be a real number, got {value!r}") from None
    if math.isnan(v) or (math.isinf(v) and not allow_inf):
        raise ValidationError(field, f"must be finite, got {v}")
    return v


@dataclass(frozen=True)
class Triangular:
    """Triangle with feet ``a``, ``c`` and peak ``b`` (a <= b <= c, a < c).

    ``a == b`` or ``b == c`` gives a vertical edge (value 1 at the peak), as skfuzzy ``trimf``.
    """

    a: float
    b: float
    c: float

    def __post_init__(self) -> None:
        a, b, c = (_real(f"Triangular.{n}", getattr(self, n)) for n in "abc")
        if not (a <= b <= c and a < c):
            raise ValidationError(
                "Triangular", f"needs a <= b <= c and a < c, got a={a:g}, b={b:g}, c={c:g}"
            )
        for n, v in zip("abc", (a, b, c), strict=True):
            object.__setattr__(self, n, v)

    def __call__(self, x: ArrayLike) -> NDArray[np.float64]:
        x = np.asarray(x, dtype=float)
        a, b, c = self.a, self.b, self.c
        rise = (x - a) / (b - a) if b > a else np.where(x >= a, 1.0, 0.0)
        fall = (c - x) / (c - b) if c > b else np.where(x <= c, 1.0, 0.0)
        return np.clip(np.minimum(rise, fall), 0.0, 1.0)

    def value(self, x: float) -> float:
        """Scalar fast path (no numpy), same result as ``__call__``."""
        a, b, c = self.a, self.b, self.c
        if x < a or x > c:
            return 0.0
        if x < b:
            return (x - a) / (b - a)
        if x > b:
            return (c - x) / (c - b)
        return 1.0


@dataclass(frozen=True)
class Trapezoidal:
    """Trapezoid with feet ``a``, ``d`` and plateau [b, c] (a <= b <= c <= d, a < d).

    Shoulders: ``a = b = -inf`` is 1 for every x <= c, ``c = d = +inf`` is 1 for x >= b.
    """

    a: float
    b: float
    c: float
    d: float

    def __post_init__(self) -> None:
        a, b, c, d = (_real(f"Trapezoidal.{n}", getattr(self, n), allow_inf=True) for n in "abcd")
        if not (a <= b <= c <= d and a < d):
            raise ValidationError(
                "Trapezoidal",
                f"needs a <= b <= c <= d and a < d, got a={a:g}, b={b:g}, c={c:g}, d={d:g}",
            )
        # An infinite foot with a finite knee would be a slope of zero width: refuse it.
        if (math.isinf(a) != math.isinf(b)) or (math.isinf(c) != math.isinf(d)):
            raise ValidationError(
                "Trapezoidal", "an infinite foot needs an infinite knee (a=b, c=d)"
            )
        if math.isinf(b) and b > 0 or math.isinf(c) and c < 0:
            raise ValidationError("Trapezoidal", "only a = b = -inf and c = d = +inf are allowed")
        for n, v in zip("abcd", (a, b, c, d), strict=True):
            object.__setattr__(self, n, v)

    def __call__(self, x: ArrayLike) -> NDArray[np.float64]:
        x = np.asarray(x, dtype=float)
        a, b, c, d = self.a, self.b, self.c, self.d
        y = np.ones_like(x)
        if not math.isinf(b):
            y = np.minimum(y, (x - a) / (b - a) if b > a else np.where(x >= a, 1.0, 0.0))
        if not math.isinf(c):
            y = np.minimum(y, (d - x) / (d - c) if d > c else np.where(x <= d, 1.0, 0.0))
        return np.clip(y, 0.0, 1.0)

    def value(self, x: float) -> float:
        """Scalar fast path (no numpy), same result as ``__call__``."""
        a, b, c, d = self.a, self.b, self.c, self.d
        if x < a or x > d:
            return 0.0
        if x < b:
            return (x - a) / (b - a)
        if x > c:
            return (d - x) / (d - c)
        return 1.0


@dataclass(frozen=True)
class Gaussian:
    """exp(-(x - mean)^2 / (2 sigma^2)), sigma > 0 (skfuzzy ``gaussmf``)."""

    mean: float
    sigma: float

    def __post_init__(self) -> None:
        m = _real("Gaussian.mean", self.mean)
        s = _real("Gaussian.sigma", self.sigma)
        if s <= 0.0:
            raise ValidationError("Gaussian.sigma", f"must be > 0, got {s:g}")
        object.__setattr__(self, "mean", m)
        object.__setattr__(self, "sigma", s)

    def __call__(self, x: ArrayLike) -> NDArray[np.float64]:
        z = (np.asarray(x, dtype=float) - self.mean) / self.sigma
        return np.exp(-0.5 * z * z)

    def value(self, x: float) -> float:
        z = (x - self.mean) / self.sigma
        return math.exp(-0.5 * z * z)


MembershipFunction = Triangular | Trapezoidal | Gaussian
_MF_TYPES = (Triangular, Trapezoidal, Gaussian)


# --------------------------------------------------------------------------- variables and rules


def _check_name(field: str, name: Any) -> str:
    if not isinstance(name, str) or not name or any(ch.isspace() for ch in name):
        raise ValidationError(field, f"must be a non-empty name without spaces, got {name!r}")
    if name.upper() in _KEYWORDS:
        raise ValidationError(field, f"{name!r} is a rule keyword ({', '.join(_KEYWORDS)})")
    return name


_KEYWORDS = ("IF", "IS", "AND", "OR", "THEN")


@dataclass(frozen=True, init=False, eq=False)
class FuzzyVariable:
    """A linguistic variable: ``name``, ``universe = (lo, hi)`` and named membership functions."""

    name: str
    universe: tuple[float, float]
    terms: Mapping[str, MembershipFunction]

    def __init__(
        self,
        name: str,
        universe: tuple[float, float],
        terms: Mapping[str, MembershipFunction],
    ) -> None:
        name = _check_name("FuzzyVariable.name", name)
        try:
            lo, hi = universe
        except (TypeError, ValueError):
            raise ValidationError(f"{name}.universe", "must be a pair (lo, hi)") from None
        lo = _real(f"{name}.universe", lo)
        hi = _real(f"{name}.universe", hi)
        if not lo < hi:
            raise ValidationError(f"{name}.universe", f"needs lo < hi, got ({lo:g}, {hi:g})")
        if not isinstance(terms, Mapping) or not terms:
            raise ValidationError(f"{name}.terms", "must be a non-empty mapping term -> mf")
        for t, mf in terms.items():
            _check_name(f"{name}.terms", t)
            if not isinstance(mf, _MF_TYPES):
                raise ValidationError(
                    f"{name}.terms[{t}]",
                    f"must be Triangular, Trapezoidal or Gaussian, got {type(mf).__name__}",
                )
        object.__setattr__(self, "name", name)
        object.__setattr__(self, "universe", (lo, hi))
        object.__setattr__(self, "terms", MappingProxyType(dict(terms)))

    @property
    def term_names(self) -> tuple[str, ...]:
        return tuple(self.terms)

    @property
    def key(self) -> tuple[Any, ...]:
        """The definition as a hashable tuple: equal keys, equal variables."""
        return (self.name, self.universe, tuple(self.terms.items()))

    def __eq__(self, other: object) -> bool:
        return isinstance(other, FuzzyVariable) and self.key == other.key

    def __hash__(self) -> int:
        return hash(self.key)

    def fuzzify(self, x: ArrayLike) -> NDArray[np.float64]:
        """Memberships of every term, shape ``x.shape + (n_terms,)``; x clipped to the universe."""
        x = np.clip(np.asarray(x, dtype=float), *self.universe)
        return np.stack([mf(x) for mf in self.terms.values()], axis=-1)


@dataclass(frozen=True)
class Rule:
    """``IF v1 IS t1 AND/OR v2 IS t2 ... THEN out IS t``; inputs not named are don't-care."""

    antecedent: tuple[tuple[str, str], ...]
    connective: str  # "and" or "or"
    consequent: str

    def text(self, output: str) -> str:
        conn = f" {self.connective.upper()} "
        ante = conn.join(f"{v} IS {t}" for v, t in self.antecedent)
        return f"IF {ante} THEN {output} IS {self.consequent}"


def _parse_rule(
    text: str, field: str, inputs: Sequence[FuzzyVariable], output: FuzzyVariable
) -> Rule:
    def fail(msg: str) -> ValidationError:
        return ValidationError(field, f"rule {text!r}: {msg}")

    tok = text.split()
    up = [t.upper() for t in tok]
    if not tok or up[0] != "IF":
        raise fail("must start with IF")
    if up.count("THEN") != 1:
        raise fail("needs exactly one THEN")
    k = up.index("THEN")
    ante, ante_up, cons = tok[1:k], up[1:k], tok[k + 1 :]
    by_name = {v.name: v for v in inputs}
    clauses: list[tuple[str, str]] = []
    conns: set[str] = set()
    pos = 0
    while True:
        if pos + 3 > len(ante) or ante_up[pos + 1] != "IS":
            raise fail("each condition must read '<variable> IS <term>'")
        var, term = ante[pos], ante[pos + 2]
        if var not in by_name:
            raise fail(f"unknown input variable {var!r} (inputs: {', '.join(by_name)})")
        if term not in by_name[var].terms:
            allowed = ", ".join(by_name[var].terms)
            raise fail(f"unknown term {term!r} of {var!r} (allowed: {allowed})")
        if any(v == var for v, _ in clauses):
            raise fail(f"variable {var!r} appears twice")
        clauses.append((var, term))
        pos += 3
        if pos == len(ante):
            break
        if ante_up[pos] not in ("AND", "OR"):
            raise fail(f"expected AND or OR, got {ante[pos]!r}")
        conns.add(ante_up[pos].lower())
        if len(conns) > 1:
            raise fail("mixing AND and OR in one rule is not supported; split it into rules")
        pos += 1
    if len(cons) != 3 or cons[1].upper() != "IS":
        raise fail("the consequent must read '<output> IS <term>'")
    if cons[0] != output.name:
        raise fail(f"unknown output variable {cons[0]!r} (output: {output.name!r})")
    if cons[2] not in output.terms:
        raise fail(
            f"unknown term {cons[2]!r} of {output.name!r} (allowed: {', '.join(output.terms)})"
        )
    return Rule(tuple(clauses), conns.pop() if conns else "and", cons[2])


def _rules_from_table(
    table: Mapping[Any, Any] | np.ndarray,
    inputs: Sequence[FuzzyVariable],
    output: FuzzyVariable,
) -> list[Rule]:
    names = [v.name for v in inputs]
    out_terms = output.term_names
    rules: list[Rule] = []
    if isinstance(table, np.ndarray):
        shape = tuple(len(v.terms) for v in inputs)
        if table.shape != shape or not np.issubdtype(table.dtype, np.integer):
            raise ValidationError(
                "rules",
                f"an index table must be an integer array of shape {shape}, "
                f"got {table.dtype} {table.shape}",
            )
        for idx in np.ndindex(shape):
            o = int(table[idx])
            if o == -1:
                continue  # -1: no rule for this combination
            if not 0 <= o < len(out_terms):
                raise ValidationError(
                    f"rules[{idx}]", f"output index {o} outside -1..{len(out_terms) - 1}"
                )
            ante = tuple((n, v.term_names[i]) for n, v, i in zip(names, inputs, idx, strict=True))
            rules.append(Rule(ante, "and", out_terms[o]))
        return rules
    for key, val in table.items():
        field = f"rules[{key!r}]"
        if not isinstance(key, tuple) or len(key) != len(inputs):
            raise ValidationError(field, f"key must be a tuple of {len(inputs)} input terms")
        ante_list = []
        for n, v, t in zip(names, inputs, key, strict=True):
            if t is None:
                continue  # don't-care
            if t not in v.terms:
                raise ValidationError(
                    field, f"unknown term {t!r} of {n!r} (allowed: {', '.join(v.terms)})"
                )
            ante_list.append((n, t))
        if not ante_list:
            raise ValidationError(field, "a rule needs at least one condition")
        if val not in output.terms:
            raise ValidationError(
                field, f"unknown term {val!r} of {output.name!r} (allowed: {', '.join(out_terms)})"
            )
        rules.append(Rule(tuple(ante_list), "and", val))
    return rules


def evenly_spaced_terms(
    names: Sequence[str], universe: tuple[float, float]
) -> dict[str, MembershipFunction]:
    """Peaks evenly spaced from lo to hi; triangles inside, shoulder trapezoids at the ends.

    Neighbouring terms cross at 0.5 and memberships sum to 1 over the universe (a strong
    partition).
    """
    lo, hi = universe
    if len(names) < 2:
        raise ValidationError("names", "need at least two terms")
    step = (hi - lo) / (len(names) - 1)
    peaks = [lo + k * step for k in range(len(names))]
    peaks[-1] = hi
    terms: dict[str, MembershipFunction] = {}
    for k, (name, p) in enumerate(zip(names, peaks, strict=True)):
        if k == 0:
            terms[name] = Trapezoidal(-math.inf, -math.inf, p, peaks[1])
        elif k == len(names) - 1:
            terms[name] = Trapezoidal(peaks[-2], p, math.inf, math.inf)
        else:
            terms[name] = Triangular(peaks[k - 1], p, peaks[k + 1])
    return terms


def _mf_from_spec(value: Any, field: str) -> MembershipFunction:
    if isinstance(value, Mapping):
        if set(value) != {"mean", "sigma"}:
            raise ValidationError(field, "a Gaussian term needs exactly the keys mean, sigma")
        return Gaussian(value["mean"], value["sigma"])
    if isinstance(value, Sequence) and not isinstance(value, str):
        if len(value) == 3:
            return Triangular(*value)
        if len(value) == 4:
            return Trapezoidal(*value)
    raise ValidationError(
        field, f"must be [a, b, c], [a, b, c, d] or {{mean, sigma}}, got {value!r}"
    )


def _variable_from_spec(spec: Any, field: str) -> FuzzyVariable:
    if not isinstance(spec, Mapping):
        raise ValidationError(field, f"must be a table, got {type(spec).__name__}")
    unknown = [k for k in spec if k not in ("name", "universe", "terms")]
    if unknown:
        raise ValidationError(
            f"{field}.{unknown[0]}", "unknown key; allowed: name, universe, terms"
        )
    for k in ("name", "universe", "terms"):
        if k not in spec:
            raise ValidationError(f"{field}.{k}", "required")
    name, universe, terms = spec["name"], spec["universe"], spec["terms"]
    try:
        lo, hi = universe
    except (TypeError, ValueError):
        raise ValidationError(f"{field}.universe", "must be a pair [lo, hi]") from None
    lo, hi = _real(f"{field}.universe", lo), _real(f"{field}.universe", hi)
    if not lo < hi:
        raise ValidationError(f"{field}.universe", f"needs lo < hi, got [{lo:g}, {hi:g}]")
    if isinstance(terms, Mapping):
        mfs = {t: _mf_from_spec(v, f"{field}.terms.{t}") for t, v in terms.items()}
    elif isinstance(terms, Sequence) and not isinstance(terms, str):
        for i, t in enumerate(terms):
            _check_name(f"{field}.terms[{i}]", t)
        if len(set(terms)) != len(terms):
            raise ValidationError(f"{field}.terms", f"term names must be unique, got {terms}")
        if len(terms) < 2:
            raise ValidationError(f"{field}.terms", "evenly spaced terms need at least two names")
        mfs = evenly_spaced_terms(list(terms), (lo, hi))
    else:
        raise ValidationError(f"{field}.terms", "must be a list of names or a table name -> mf")
    try:
        return FuzzyVariable(name, (lo, hi), mfs)
    except ValidationError as err:
        raise ValidationError(field, str(err)) from None


# --------------------------------------------------------------------------- defuzzification


def _check_set(x: ArrayLike, mu: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    x = np.asarray(x, dtype=float).ravel()
    mu = np.asarray(mu, dtype=float).ravel()
    if x.size != mu.size or x.size < 2:
        raise ValidationError("mu", f"x and mu need the same length >= 2, got {x.size}, {mu.size}")
    if np.any(np.diff(x) < 0) or not np.all(np.isfinite(x)):
        raise ValidationError("x", "must be finite and non-decreasing")
    if not np.all(np.isfinite(mu)) or np.any(mu < 0):
        raise ValidationError("mu", "must be finite and >= 0")
    return x, mu


def _segments(x: np.ndarray, mu: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Area and first moment of each linear piece of the set (exact for piecewise-linear mu)."""
    h = np.diff(x)
    y1, y2 = mu[:-1], mu[1:]
    area = 0.5 * h * (y1 + y2)
    moment = h * (x[:-1] * (2.0 * y1 + y2) + x[1:] * (y1 + 2.0 * y2)) / 6.0
    return area, moment


def defuzz_centroid(x: ArrayLike, mu: ArrayLike) -> float:
    """Centre of area of the piecewise-linear set through (x, mu) (= skfuzzy ``centroid``)."""
    x, mu = _check_set(x, mu)
    area, moment = _segments(x, mu)
    total = float(area.sum())
    if total <= 0.0:
        raise ValidationError("mu", "the fuzzy set is empty (zero area)")
    return float(moment.sum()) / total


def defuzz_bisector(x: ArrayLike, mu: ArrayLike) -> float:
    """Abscissa splitting the area of the piecewise-linear set in halves (skfuzzy ``bisector``).

    skfuzzy 0.5 loses the running area after a zero-area piece; this keeps it, so the two
    agree whenever the area before the bisector has no gap of zero membership.
    """
    x, mu = _check_set(x, mu)
    area, _ = _segments(x, mu)
    cum = np.cumsum(area)
    total = float(cum[-1])
    if total <= 0.0:
        raise ValidationError("mu", "the fuzzy set is empty (zero area)")
    half = 0.5 * total
    i = int(np.searchsorted(cum, half, side="left"))
    i = min(i, area.size - 1)
    sub = half - (float(cum[i - 1]) if i > 0 else 0.0)
    x1, w = float(x[i]), float(x[i + 1] - x[i])
    y1, y2 = float(mu[i]), float(mu[i + 1])
    m = (y2 - y1) / w
    # Solve y1 s + m s^2 / 2 = sub for s in [0, w]; this form has no cancellation at m ~ 0.
    root = math.sqrt(max(y1 * y1 + 2.0 * m * sub, 0.0))
    return x1 + 2.0 * sub / (y1 + root)


def defuzz_mom(x: ArrayLike, mu: ArrayLike) -> float:
    """Mean of maximum of the piecewise-linear set through (x, mu).

    The mean over the set where mu is maximal: length-weighted over its plateaus, or the
    mean of the maximal points when it has no plateau. On an evenly spaced x with plateaus
    of equal length this equals skfuzzy/MATLAB ``mom`` (the mean of the maximal samples);
    unlike that, it does not depend on how many samples a plateau happens to hold.
    """
    x, mu = _check_set(x, mu)
    top = float(mu.max())
    if top <= 0.0:
        raise ValidationError("mu", "the fuzzy set is empty (all zero)")
    # Samples interpolated onto a plateau edge may sit an ulp below the cut level.
    at_top = mu >= top * (1.0 - 1e-9)
    flat = at_top[:-1] & at_top[1:]
    length = np.diff(x)[flat]
    if length.sum() > 0.0:
        mid = 0.5 * (x[:-1] + x[1:])[flat]
        return float(np.dot(length, mid) / length.sum())
    return float(np.mean(np.unique(x[at_top])))


_DEFUZZ = {"centroid": defuzz_centroid, "bisector": defuzz_bisector, "mom": defuzz_mom}


# --------------------------------------------------------------------------- Mamdani system


class MamdaniSystem:
    """Mamdani fuzzy inference system with one output (multi-input, single-output).

    Parameters
    ----------
    inputs, output
        ``FuzzyVariable`` s; input names must be unique.
    rules
        Rule text (one rule per line, ``#`` comments allowed, e.g.
        ``IF error IS PB AND speed IS S AND acceleration IS Z THEN voltage IS RB``), a sequence
        of such lines, a mapping ``(term_input_1, ..., term_input_n) -> output term`` (``None``
        = don't care) or an integer array of shape ``(n_terms_1, ..., n_terms_n)`` of output
        term indices (-1 = no rule).
    and_op ``"min" | "prod"``, or_op ``"max" | "probor"``
        Conjunction / disjunction of the conditions of one rule.
    accumulation ``"max" | "sum"``
        How the strengths of rules with the same consequent term combine into that term's
        cut level: max (classical) or bounded sum min(1, sum) (skfuzzy's
        ``accumulation_method``).
    implication ``"min" | "prod"``
        Clip (Mamdani) or scale (Larsen) the consequent term by its cut level.
    aggregation ``"max"``
        Union of the implied output sets.
    defuzz ``"centroid" | "bisector" | "mom"``
    resolution
        Number of evenly spaced points of the output universe (>= 3). Output terms whose
        breakpoints fall on these points are represented exactly.

    Inputs outside their universe are clipped to it (as skfuzzy with ``clip_to_bounds``).
    """

    def __init__(
        self,
        inputs: Sequence[FuzzyVariable],
        output: FuzzyVariable,
        rules: str | Sequence[str] | Mapping[Any, Any] | np.ndarray,
        *,
        and_op: str = "min",
        or_op: str = "max",
        accumulation: str = "max",
        implication: str = "min",
        aggregation: str = "max",
        defuzz: str = "centroid",
        resolution: int = 401,
    ) -> None:
        inputs = tuple(inputs)
        if not inputs or not all(isinstance(v, FuzzyVariable) for v in inputs):
            raise ValidationError("inputs", "must be a non-empty sequence of FuzzyVariable")
        if not isinstance(output, FuzzyVariable):
            raise ValidationError("output", "must be a FuzzyVariable")
        names = [v.name for v in inputs]
        if len(set(names)) != len(names) or output.name in names:
            raise ValidationError("inputs", f"variable names must be unique, got {names}")
        self.and_op = choice("and_op", and_op, ("min", "prod"))
        self.or_op = choice("or_op", or_op, ("max", "probor"))
        self.implication = choice("implication", implication, ("min", "prod"))
        self.accumulation = choice("accumulation", accumulation, ("max", "sum"))
        self.aggregation = choice("aggregation", aggregation, ("max",))
        self.defuzz = choice("defuzz", defuzz, tuple(_DEFUZZ))
        if isinstance(resolution, bool) or not isinstance(resolution, int | np.integer):
            raise ValidationError("resolution", f"must be an int >= 3, got {resolution!r}")
        if resolution < 3:
            raise ValidationError("resolution", f"must be >= 3, got {resolution}")
        self.inputs = inputs
        self.output = output

        if isinstance(rules, str):
            lines = [ln.split("#", 1)[0].strip() for ln in rules.splitlines()]
            rules = [ln for ln in lines if ln]
        if isinstance(rules, Mapping | np.ndarray):
            parsed = _rules_from_table(rules, inputs, output)
        elif isinstance(rules, Sequence) and all(isinstance(r, str) for r in rules):
            parsed = [_parse_rule(r, f"rules[{i}]", inputs, output) for i, r in enumerate(rules)]
        else:
            raise ValidationError("rules", "must be rule text, a list of rules, a dict or an array")
        if not parsed:
            raise ValidationError("rules", "the rule base is empty")
        self.rules: tuple[Rule, ...] = tuple(parsed)
        self._build(resolution)

    # ----------------------------------------------------------------------------- precompute
    def _build(self, n: int) -> None:
        inputs, out = self.inputs, self.output
        self._n_in = len(inputs)
        self._lo = [v.universe[0] for v in inputs]
        self._hi = [v.universe[1] for v in inputs]
        self._mf_values = [[mf.value for mf in v.terms.values()] for v in inputs]
        offset, offs = 0, {}
        for v in inputs:
            offs[v.name] = offset
            offset += len(v.terms)
        one, zero = offset, offset + 1  # neutral slots for don't-care conditions
        self._n_mu = offset + 2
        out_terms = out.term_names
        order = sorted(
            range(len(self.rules)), key=lambda r: out_terms.index(self.rules[r].consequent)
        )
        gidx = np.empty((len(order), self._n_in), dtype=np.intp)
        is_or = np.zeros(len(order), dtype=bool)
        cons = np.empty(len(order), dtype=np.intp)
        for row, r in enumerate(order):
            rule = self.rules[r]
            is_or[row] = rule.connective == "or"
            gidx[row] = zero if is_or[row] else one
            given = dict(rule.antecedent)
            for j, v in enumerate(inputs):
                if v.name in given:
                    gidx[row, j] = offs[v.name] + v.term_names.index(given[v.name])
            cons[row] = out_terms.index(rule.consequent)
        # Pure-Python view of the rules for single evaluations: only rules whose conditions
        # all have non-zero membership can fire, usually a handful out of the whole base.
        self._and_table: dict[tuple[int | None, ...], list[int]] = {}
        self._or_rules: list[tuple[list[tuple[int, int]], int]] = []
        for rule in self.rules:
            given = dict(rule.antecedent)
            key = tuple(
                v.term_names.index(given[v.name]) if v.name in given else None for v in inputs
            )
            k_out = out_terms.index(rule.consequent)
            if rule.connective == "and":
                self._and_table.setdefault(key, []).append(k_out)
            else:
                conds = [(j, t) for j, t in enumerate(key) if t is not None]
                self._or_rules.append((conds, k_out))
        self._and_items = list(self._and_table.items())
        self._dontcare = [
            any(key[j] is None for key in self._and_table) for j in range(len(inputs))
        ]
        self._nested3: list[list[list[list[int]]]] | None = None
        if len(inputs) == 3 and not any(self._dontcare) and not is_or.any():
            n0, n1, n2 = (len(v.terms) for v in inputs)
            self._nested3 = [[[[] for _ in range(n2)] for _ in range(n1)] for _ in range(n0)]
            for (t0, t1, t2), ks in self._and_table.items():
                self._nested3[t0][t1][t2] = list(ks)
        self._any_or = bool(is_or.any())
        self._gidx_and, self._pos_and = gidx[~is_or], np.flatnonzero(~is_or)
        self._gidx_or, self._pos_or = gidx[is_or], np.flatnonzero(is_or)
        self._n_rules = len(order)
        self._used = np.unique(cons)
        self._starts = np.searchsorted(cons, self._used)

        lo, hi = out.universe
        y = np.linspace(lo, hi, n)
        self.y = y
        self._yl = y.tolist()
        h = np.diff(y)
        self._hl = h.tolist()
        M = np.stack([mf(y) for mf in out.terms.values()])  # (K, N)
        self._M = M
        self._Ml = M.tolist()
        self._K, self._N = M.shape
        self._mmax = M.max(axis=1).tolist()
        self._peak = [int(i) for i in M.argmax(axis=1)]
        # Terms are unimodal: non-decreasing up to the peak, non-increasing after it, so the
        # cut-level crossings are found by bisection on each side.
        self._rise = [M[k, : p + 1].tolist() for k, p in enumerate(self._peak)]
        self._fallrev = [M[k, p:][::-1].tolist() for k, p in enumerate(self._peak)]
        nz = M > 0.0
        cell_nz = nz[:, :-1] | nz[:, 1:]  # (K, N-1): term k is non-zero somewhere in cell i
        self._cell_terms = [tuple(np.flatnonzero(cell_nz[:, i]).tolist()) for i in range(n - 1)]
        self._rise_np = [np.asarray(r) for r in self._rise]
        self._fallrev_np = [np.asarray(r) for r in self._fallrev]
        # The grid part of area and moment is linear in the sampled aggregate g.
        w_a = np.zeros(n)
        w_a[:-1] += 0.5 * h
        w_a[1:] += 0.5 * h
        w_m = np.zeros(n)
        w_m[:-1] += h * (2.0 * y[:-1] + y[1:]) / 6.0
        w_m[1:] += h * (y[:-1] + 2.0 * y[1:]) / 6.0
        self._w = np.stack([w_a, w_m], axis=1)  # (N, 2)

    @property
    def resolution(self) -> int:
        return self._N

    @property
    def key(self) -> tuple[Any, ...]:
        """The whole definition (variables, rules, operators, resolution) as a hashable
        tuple: two systems with equal keys compute the same function. Its ``repr`` is
        deterministic (floats print exactly), so it also fingerprints cached surfaces."""
        ops = (self.and_op, self.or_op, self.accumulation, self.implication, self.aggregation)
        return (
            tuple(v.key for v in self.inputs),
            self.output.key,
            self.rules,
            ops,
            self.defuzz,
            self._N,
        )

    def __eq__(self, other: object) -> bool:
        return isinstance(other, MamdaniSystem) and self.key == other.key

    def __hash__(self) -> int:
        return hash(self.key)

    def __repr__(self) -> str:
        ins = ", ".join(f"{v.name}{list(v.universe)}" for v in self.inputs)
        out = self.output
        return (
            f"MamdaniSystem({ins} -> {out.name}{list(out.universe)}, {len(self.rules)} rules, "
            f"{self.and_op}/{self.accumulation}/{self.defuzz})"
        )

    @classmethod
    def from_spec(cls, spec: Mapping[str, Any], field: str = "rule_base") -> MamdaniSystem:
        """A system from plain data (a TOML table or a dict)::

            {"inputs": [{"name": "error", "universe": [-1, 1], "terms": ["N", "Z", "P"]}, ...],
             "output": {"name": "voltage", "universe": [-12, 12], "terms": ["N", "Z", "P"]},
             "rules": "IF error IS N THEN voltage IS N\n...",   # or a list of such lines
             "and_op": "min", ...}                               # any MamdaniSystem option

        ``terms`` is a list of names (evenly spaced, :func:`evenly_spaced_terms`) or a table
        name -> ``[a, b, c]`` (Triangular), ``[a, b, c, d]`` (Trapezoidal; TOML writes the
        shoulders as ``-inf``/``inf``) or ``{mean, sigma}`` (Gaussian). Errors name the key
        path under ``field``.
        """
        if not isinstance(spec, Mapping):
            raise ValidationError(field, f"must be a table, got {type(spec).__name__}")
        options = ("and_op", "or_op", "accumulation", "implication", "aggregation", "defuzz")
        allowed = ("inputs", "output", "rules", "resolution", *options)
        unknown = [k for k in spec if k not in allowed]
        if unknown:
            raise ValidationError(
                f"{field}.{unknown[0]}", f"unknown key; allowed: {', '.join(allowed)}"
            )
        for k in ("inputs", "output", "rules"):
            if k not in spec:
                raise ValidationError(f"{field}.{k}", "required")
        ins = spec["inputs"]
        if isinstance(ins, str | Mapping) or not isinstance(ins, Sequence) or not ins:
            raise ValidationError(f"{field}.inputs", "must be a non-empty list of variables")
        inputs = [_variable_from_spec(v, f"{field}.inputs[{i}]") for i, v in enumerate(ins)]
        output = _variable_from_spec(spec["output"], f"{field}.output")
        kw = {k: spec[k] for k in (*options, "resolution") if k in spec}
        try:
            return cls(inputs, output, spec["rules"], **kw)
        except ValidationError as err:
            msg = str(err)[len(err.field) + 2 :]
            raise ValidationError(f"{field}.{err.field}", msg) from None

    @property
    def rule_texts(self) -> tuple[str, ...]:
        return tuple(r.text(self.output.name) for r in self.rules)

    # ----------------------------------------------------------------------------- inputs
    def _point(self, x: ArrayLike | Mapping[str, float]) -> list[float]:
        if isinstance(x, Mapping):
            names = [v.name for v in self.inputs]
            if set(x) != set(names):
                raise ValidationError("x", f"needs exactly the inputs {names}, got {list(x)}")
            vals = [x[v.name] for v in self.inputs]
        else:
            vals = x if isinstance(x, list | tuple) else np.ravel(x).tolist()
            if len(vals) != self._n_in:
                raise ValidationError("x", f"needs {self._n_in} values, got {len(vals)}")
        out = []
        for j, v in enumerate(vals):
            try:
                v = float(v)
            except (TypeError, ValueError):
                raise ValidationError(f"x[{j}]", f"must be a real number, got {v!r}") from None
            if v != v:
                raise ValidationError(f"x[{j}]", f"{self.inputs[j].name} is NaN")
            lo, hi = self._lo[j], self._hi[j]
            out.append(lo if v < lo else hi if v > hi else v)
        return out

    def _fuzzify_point(self, xs: list[float]) -> list[list[float]]:
        return [[f(v) for f in fs] for v, fs in zip(xs, self._mf_values, strict=True)]

    def _cuts_point(self, mus: list[list[float]]) -> list[float]:
        """Cut level of each output term for one input (pure Python, sparse in the rules)."""
        cuts = [0.0] * self._K
        use_min = self.and_op == "min"
        acc_sum = self.accumulation == "sum"
        opts = [[(t, m) for t, m in enumerate(mu) if m > 0.0] for mu in mus]
        nested = self._nested3
        if nested is not None:
            # Three inputs, complete AND table: walk only the non-zero term triples.
            o0, o1, o2 = opts
            for t0, m0 in o0:
                r0 = nested[t0]
                for t1, m1 in o1:
                    r1 = r0[t1]
                    f01 = (m0 if m0 < m1 else m1) if use_min else m0 * m1
                    for t2, m2 in o2:
                        ks = r1[t2]
                        if ks:
                            f = (f01 if f01 < m2 else m2) if use_min else f01 * m2
                            for k in ks:
                                if acc_sum:
                                    cuts[k] += f
                                elif f > cuts[k]:
                                    cuts[k] = f
            return [c if c < 1.0 else 1.0 for c in cuts] if acc_sum else cuts
        n_combos = 1
        for o, dc in zip(opts, self._dontcare, strict=True):
            n_combos *= len(o) + dc
        if n_combos <= len(self._and_items):
            # Build keys input by input; f carries the running AND of the memberships.
            combos: list[tuple[tuple[int | None, ...], float]] = [((), 1.0)]
            for o, dc in zip(opts, self._dontcare, strict=True):
                nxt = [(key + (None,), f) for key, f in combos] if dc else []
                for t, m in o:
                    if use_min:
                        nxt += [(key + (t,), m if m < f else f) for key, f in combos]
                    else:
                        nxt += [(key + (t,), f * m) for key, f in combos]
                combos = nxt
            table = self._and_table
            for key, f in combos:
                ks = table.get(key)
                if ks is not None:
                    for k in ks:
                        if acc_sum:
                            cuts[k] += f
                        elif f > cuts[k]:
                            cuts[k] = f
        else:
            for key, ks in self._and_items:
                f = 1.0
                for j, t in enumerate(key):
                    if t is not None:
                        m = mus[j][t]
                        f = (m if m < f else f) if use_min else f * m
                for k in ks:
                    if acc_sum:
                        cuts[k] += f
                    elif f > cuts[k]:
                        cuts[k] = f
        for conds, k in self._or_rules:
            if self.or_op == "max":
                f = max(mus[j][t] for j, t in conds)
            else:
                q = 1.0
                for j, t in conds:
                    q *= 1.0 - mus[j][t]
                f = 1.0 - q
            if acc_sum:
                cuts[k] += f
            elif f > cuts[k]:
                cuts[k] = f
        return [c if c < 1.0 else 1.0 for c in cuts] if acc_sum else cuts

    def _fuzzify_batch(self, X: np.ndarray) -> np.ndarray:
        cols = []
        for j, v in enumerate(self.inputs):
            xj = np.clip(X[:, j], self._lo[j], self._hi[j])
            cols.extend(mf(xj) for mf in v.terms.values())
        B = X.shape[0]
        cols += [np.ones(B), np.zeros(B)]
        return np.stack(cols, axis=1)

    def _cuts(self, mu: np.ndarray) -> np.ndarray:
        """Cut level of each output term for memberships ``mu`` of shape (B, n_mu) -> (B, K)."""
        B = mu.shape[0]
        fire = np.empty((B, self._n_rules))
        if self._gidx_and.size:
            v = mu[:, self._gidx_and]
            f = v.min(axis=2) if self.and_op == "min" else v.prod(axis=2)
            if not self._any_or:
                fire = f
            else:
                fire[:, self._pos_and] = f
        if self._any_or:
            v = mu[:, self._gidx_or]
            f = v.max(axis=2) if self.or_op == "max" else 1.0 - (1.0 - v).prod(axis=2)
            fire[:, self._pos_or] = f
        cuts = np.zeros((B, self._K))
        if self.accumulation == "max":
            cuts[:, self._used] = np.maximum.reduceat(fire, self._starts, axis=1)
        else:
            cuts[:, self._used] = np.minimum(np.add.reduceat(fire, self._starts, axis=1), 1.0)
        return cuts

    def firing(self, x: ArrayLike | Mapping[str, float]) -> dict[str, float]:
        """Cut level of every output term for one input (after AND/OR and rule aggregation)."""
        cuts = self._cuts_point(self._fuzzify_point(self._point(x)))
        return dict(zip(self.output.term_names, cuts, strict=True))

    # ----------------------------------------------------------------------------- one point
    def _aggregate_point(
        self, cl: list[float]
    ) -> tuple[np.ndarray, list[tuple[int, float, float]]]:
        """Aggregate on the grid and the extra (cell, y, value) points where cuts are reached."""
        act = [k for k in range(self._K) if cl[k] > 0.0]
        if not act:
            raise ValidationError("rules", "no rule fires for this input (rule base has a gap)")
        col = np.array(cl).reshape(self._K, 1)
        A = np.minimum(self._M, col) if self.implication == "min" else self._M * col
        g = A.max(axis=0)
        pts: list[tuple[int, float, float]] = []
        if self.implication != "min":
            return g, pts
        N, yl, hl, Ml, cell_terms = self._N, self._yl, self._hl, self._Ml, self._cell_terms
        for k in act:
            c = cl[k]
            if c >= self._mmax[k]:
                continue  # not clipped: no new kink
            Mk = Ml[k]
            first = bisect_left(self._rise[k], c)
            fr = self._fallrev[k]
            last = self._peak[k] + len(fr) - bisect_left(fr, c) - 1
            for i in (first - 1, last):
                if i < 0 or i >= N - 1:
                    continue
                m0 = Mk[i]
                xc = yl[i] + (c - m0) * hl[i] / (Mk[i + 1] - m0)  # skfuzzy's expression
                t = (xc - yl[i]) / hl[i]
                gc = c  # term k sits exactly at its cut here
                for q in cell_terms[i]:
                    if q != k:
                        Mq = Ml[q]
                        v = Mq[i] + t * (Mq[i + 1] - Mq[i])
                        if v > cl[q]:
                            v = cl[q]
                        if v > gc:
                            gc = v
                pts.append((i, xc, gc))
        pts.sort()
        return g, pts

    def _defuzz_point(self, cuts: list[float]) -> float:
        g, pts = self._aggregate_point(cuts)
        if self.defuzz != "centroid":
            return _DEFUZZ[self.defuzz](*self._augment(g, pts))
        area, moment = (g @ self._w).tolist()
        yl = self._yl
        cell = -1
        for i, xc, gc in pts:
            # Inserting vertex (xc, gc) into the piece (xl, gl)-(xr, gr) adds the signed
            # triangle between them: area h (gc - chord) / 2, centroid (xl + xc + xr) / 3.
            if i != cell:
                cell, xl, gl = i, yl[i], float(g[i])
                xr, gr = yl[i + 1], float(g[i + 1])
            w = xr - xl
            da = 0.5 * w * (gc - gl - (gr - gl) * (xc - xl) / w)
            area += da
            moment += da * (xl + xc + xr) / 3.0
            xl, gl = xc, gc
        if not area > 0.0:
            raise ValidationError("rules", "no rule fires for this input (rule base has a gap)")
        return moment / area

    def _augment(
        self, g: np.ndarray, pts: list[tuple[int, float, float]]
    ) -> tuple[np.ndarray, np.ndarray]:
        if not pts:
            return self.y, g
        pos = [i + 1 for i, _, _ in pts]
        return (
            np.insert(self.y, pos, [p[1] for p in pts]),
            np.insert(g, pos, [p[2] for p in pts]),
        )

    def aggregate(self, x: ArrayLike | Mapping[str, float]) -> tuple[np.ndarray, np.ndarray]:
        """The aggregated output set for one input: (output points, membership), sorted."""
        cuts = self._cuts_point(self._fuzzify_point(self._point(x)))
        return self._augment(*self._aggregate_point(cuts))

    def evaluate(self, x: ArrayLike | Mapping[str, float]) -> float:
        """Crisp output for one input vector (sequence in input order, or name -> value)."""
        return self._defuzz_point(self._cuts_point(self._fuzzify_point(self._point(x))))

    # ----------------------------------------------------------------------------- batches
    def evaluate_batch(self, X: ArrayLike, *, chunk: int = 1024) -> NDArray[np.float64]:
        """Crisp outputs for the rows of ``X`` (shape (B, n_inputs)); same values as evaluate."""
        X = np.asarray(X, dtype=float)
        if X.ndim == 1 and self._n_in == 1:
            X = X[:, None]
        if X.ndim != 2 or X.shape[1] != self._n_in:
            raise ValidationError("X", f"must have shape (B, {self._n_in}), got {X.shape}")
        if np.isnan(X).any():
            row = int(np.flatnonzero(np.isnan(X).any(axis=1))[0])
            raise ValidationError(f"X[{row}]", "contains NaN")
        out = np.empty(X.shape[0])
        for s in range(0, X.shape[0], chunk):
            cuts = self._cuts(self._fuzzify_batch(X[s : s + chunk]))
            if self.defuzz == "centroid":
                out[s : s + chunk] = self._centroid_batch(cuts, s)
            else:
                out[s : s + chunk] = [self._defuzz_point(c) for c in cuts.tolist()]
        return out

    def _centroid_batch(self, C: np.ndarray, row0: int) -> np.ndarray:
        M, y, N = self._M, self.y, self._N
        A = np.minimum(M[None], C[:, :, None]) if self.implication == "min" else M * C[:, :, None]
        G = A.max(axis=1)  # (B, N)
        area, moment = (G @ self._w).T.copy()
        if self.implication == "min":
            bs, cs, xs = [], [], []
            h = np.diff(y)
            for k in range(self._K):
                c = C[:, k]
                rows = np.flatnonzero((c > 0.0) & (c < self._mmax[k]))
                if not rows.size:
                    continue
                ck = c[rows]
                first = np.searchsorted(self._rise_np[k], ck, side="left")
                fr = self._fallrev_np[k]
                last = self._peak[k] + fr.size - np.searchsorted(fr, ck, side="left") - 1
                for sel, cell in ((first > 0, first - 1), (last < N - 1, last)):
                    b, i, cc = rows[sel], cell[sel], ck[sel]
                    m0, m1 = M[k, i], M[k, i + 1]
                    bs.append(b)
                    cs.append(i)
                    xs.append(y[i] + (cc - m0) * h[i] / (m1 - m0))
            if bs:
                b, i, xc = np.concatenate(bs), np.concatenate(cs), np.concatenate(xs)
                t = (xc - y[i]) / h[i]
                m = M[:, i].T + t[:, None] * (M[:, i + 1] - M[:, i]).T  # (P, K)
                gc = np.minimum(C[b], m).max(axis=1)
                key = b * N + i
                o = np.lexsort((xc, key))
                b, i, xc, gc, key = b[o], i[o], xc[o], gc[o], key[o]
                start = np.ones(key.size, dtype=bool)
                start[1:] = key[1:] != key[:-1]
                end = np.ones(key.size, dtype=bool)
                end[:-1] = key[1:] != key[:-1]
                x0, x1 = y[i], y[i + 1]
                g0, g1 = G[b, i], G[b, i + 1]
                px = np.where(start, x0, np.roll(xc, 1))
                pg = np.where(start, g0, np.roll(gc, 1))

                def seg(xa, ga, xb, gb):
                    d = xb - xa
                    return 0.5 * d * (ga + gb), d * (xa * (2 * ga + gb) + xb * (ga + 2 * gb)) / 6.0

                a_in, m_in = seg(px, pg, xc, gc)
                a_out, m_out = seg(xc, gc, x1, g1)
                a_base, m_base = seg(x0, g0, x1, g1)
                da = a_in + np.where(end, a_out, 0.0) - np.where(start, a_base, 0.0)
                dm = m_in + np.where(end, m_out, 0.0) - np.where(start, m_base, 0.0)
                area += np.bincount(b, weights=da, minlength=C.shape[0])
                moment += np.bincount(b, weights=dm, minlength=C.shape[0])
        bad = ~(area > 0.0)
        if bad.any():
            raise ValidationError(
                f"X[{row0 + int(np.flatnonzero(bad)[0])}]",
                "no rule fires for this input (rule base has a gap)",
            )
        return moment / area

    # ----------------------------------------------------------------------------- surface
    def surface(self, grid_points_per_input: int | Sequence[int] = 41) -> ControlSurface:
        """Tabulate the system on an evenly spaced grid over the input universes.

        Picking ``points - 1`` as a multiple of each variable's term spacing puts the
        membership breakpoints on grid nodes, where the surface has its kinks.
        """
        g = grid_points_per_input
        counts = [g] * self._n_in if isinstance(g, int | np.integer) else list(g)
        if len(counts) != self._n_in or any(
            isinstance(c, bool) or not isinstance(c, int | np.integer) or c < 2 for c in counts
        ):
            raise ValidationError(
                "grid_points_per_input", f"must be an int >= 2 or {self._n_in} such ints, got {g!r}"
            )
        grids = tuple(
            np.linspace(lo, hi, int(c))
            for lo, hi, c in zip(self._lo, self._hi, counts, strict=True)
        )
        mesh = np.meshgrid(*grids, indexing="ij")
        nodes = np.stack([m.ravel() for m in mesh], axis=1)
        values = self.evaluate_batch(nodes).reshape(mesh[0].shape)
        return ControlSurface(self, grids, values)
