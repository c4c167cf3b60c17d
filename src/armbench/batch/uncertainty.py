"""Uncertainty as data: distributions over key paths of a scenario document.

A key path names one number of the *resolved* scenario document
(:func:`armbench.io.scenarios.load_document`'s ``doc``), in the spelling of the loader's own
error messages: ``sensors.noise_q``, ``sensors.delay``, ``events[0].t``,
``events[0].torque``, ``controllers[3].gains.Kp[1]``, ``robot.perturbation.mass[2]``,
``q0[1]``. An index into a number that the loader broadcasts (``Kp = 100.0``,
``perturbation.mass = 1.0``) expands it to one entry per joint first; ``q0``/``qd0`` absent
from the file start at the reference at t = 0 (so ``q0[1] = "+-0.01"`` is an initial offset).

Beyond the document, the plant's own description is reachable by key paths on the built
robot (the controllers' models stay the nominal ones, as with ``[robot.perturbation]``):

* ``robot.links[i].mass``, ``.com[k]``, ``.inertia[r][c]`` (about the com), ``.Fv``,
  ``.Fc_pos``, ``.Fc_neg``, ``.friction`` (scales Fv, Fc_pos and Fc_neg together);
* ``robot.links[i].actuator.gear_ratio``, ``.belt_ratio``, ``.encoder_counts``,
  ``robot.links[i].actuator.motor.R`` (and ``Kt``, ``Ke``, ``L``, ``Jm``, ``Bm``,
  ``V_max``, ``I_max``).

Distributions (:func:`parse_distribution` reads the short text form):

====================================  ==================================================
``"+-10%"``                           uniform in nominal * (1 -+ 0.10)
``"+-0.01"``                          uniform in nominal -+ 0.01
``"uniform(a, b)"``                   uniform in [a, b]
``"normal(mu, sd)"``                  normal; ``normal(mu, sd, lo, hi)`` truncated to [lo, hi]
``"lognormal(median, sigma)"``        ln x ~ N(ln median, sigma)
``"choice(a, b, c)"``                 one of the values, equally likely
====================================  ==================================================

:meth:`Uncertainty.bind` checks everything before any run: an unknown key path is refused
with the path and what exists there; a distribution that can put a mass, an inertia, a
motor constant or another field that must be positive (or >= 0) out of its range is
refused with the path (normal on a mass: use lognormal or truncate); bounded supports are
then tried at their ends on the real loader and the real :class:`~armbench.model.robot.Link` (a
link's sampled inertia entries at every corner of their box: positive semi-definiteness
and the triangle inequality are convex in the entries, so the corners decide the box).

Sample ``i`` is a pure function of ``(seed, stream, i)``: its values are drawn from
``numpy.random.default_rng([seed, stream, i, k])`` for the k-th key path, so adding
samples, running them on any number of workers or in any order gives the same rows.
"""

from __future__ import annotations

import copy
import dataclasses
import itertools
import math
import re
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy import special

from armbench.util.errors import ValidationError

__all__ = [
    "Choice",
    "Distribution",
    "LogNormal",
    "Normal",
    "Param",
    "PlusMinus",
    "Relative",
    "Uncertainty",
    "BoundUncertainty",
    "apply_values",
    "get_path",
    "parse_distribution",
    "parse_path",
    "sample_seed",
]

# --------------------------------------------------------------------------- key paths

_TOKEN = re.compile(r"([A-Za-z_][A-Za-z0-9_]*)|\[(\d+)\]|(\.)")


def parse_path(path: str) -> tuple[str | int, ...]:
    """``"controllers[0].gains.Kp[1]"`` -> ``("controllers", 0, "gains", "Kp", 1)``."""
    if not isinstance(path, str) or not path:
        raise ValidationError("uncertainty", f"a key path must be a non-empty string, got {path!r}")
    out: list[str | int] = []
    pos = 0
    expect_name = True
    while pos < len(path):
        m = _TOKEN.match(path, pos)
        if m is None:
            raise ValidationError(path, f"not a key path (at character {pos + 1})")
        name, idx, dot = m.groups()
        if name is not None:
            if not expect_name:
                raise ValidationError(path, "not a key path (a name must follow a '.')")
            out.append(name)
            expect_name = False
        elif idx is not None:
            if not out:
                raise ValidationError(path, "not a key path (starts with an index)")
            out.append(int(idx))
        else:
            if expect_name:
                raise ValidationError(path, "not a key path (empty name)")
            expect_name = True
        pos = m.end()
    if expect_name:
        raise ValidationError(path, "not a key path (ends with '.')")
    return tuple(out)


def format_path(tokens: Sequence[str | int]) -> str:
    s = ""
    for t in tokens:
        s += f"[{t}]" if isinstance(t, int) else (f".{t}" if s else t)
    return s


def get_path(doc: Any, path: str) -> Any:
    """The value at ``path`` in a plain document (ValidationError naming the path if absent)."""
    cur = doc
    for tok in parse_path(path):
        if isinstance(tok, int):
            if not isinstance(cur, list) or tok >= len(cur):
                raise ValidationError(path, "no such key path in the scenario")
        elif not isinstance(cur, dict) or tok not in cur:
            raise ValidationError(path, "no such key path in the scenario")
        cur = cur[tok]
    return cur


def _is_number(x: Any) -> bool:
    return isinstance(x, int | float | np.integer | np.floating) and not isinstance(x, bool)


def _set_doc(
    doc: dict[str, Any], tokens: Sequence[str | int], value: Any, n: int, path: str
) -> None:
    """Set ``doc`` at ``tokens``, expanding a broadcast number to ``n`` entries on indexing."""
    cur: Any = doc
    for depth, tok in enumerate(tokens[:-1]):
        nxt = tokens[depth + 1]
        child = cur[tok] if isinstance(tok, int) else cur.get(tok)
        if isinstance(nxt, int) and _is_number(child):
            child = [child] * n  # the loader broadcasts a number to every joint
            cur[tok] = child
        cur = child
    last = tokens[-1]
    if isinstance(last, int):
        if not isinstance(cur, list) or last >= len(cur):
            raise ValidationError(path, "index out of range")
    cur[last] = value


# --------------------------------------------------------------------------- distributions


@dataclass(frozen=True)
class Distribution:
    """A one-dimensional distribution; ``support`` is its closed range (may be infinite)."""

    def draw(self, rng: np.random.Generator, nominal: float) -> Any:
        raise NotImplementedError

    def support(self, nominal: float) -> tuple[float, float]:
        raise NotImplementedError

    def text(self) -> str:
        raise NotImplementedError


@dataclass(frozen=True)
class Uniform(Distribution):
    low: float
    high: float

    def __post_init__(self) -> None:
        if not (math.isfinite(self.low) and math.isfinite(self.high) and self.low <= self.high):
            raise ValueError(
                f"uniform(low, high) needs finite low <= high, got {self.low}, {self.high}"
            )

    def draw(self, rng: np.random.Generator, nominal: float) -> float:
        return float(self.low + (self.high - self.low) * rng.random())

    def support(self, nominal: float) -> tuple[float, float]:
        return self.low, self.high

    def text(self) -> str:
        return f"uniform({self.low!r}, {self.high!r})"


@dataclass(frozen=True)
class Relative(Distribution):
    """Uniform in nominal * (1 -+ percent / 100)."""

    percent: float

    def __post_init__(self) -> None:
        if not (math.isfinite(self.percent) and self.percent >= 0):
            raise ValueError(f"+-P% needs P >= 0, got {self.percent}")

    def _range(self, nominal: float) -> tuple[float, float]:
        a, b = nominal * (1 - self.percent / 100), nominal * (1 + self.percent / 100)
        return (min(a, b), max(a, b))

    def draw(self, rng: np.random.Generator, nominal: float) -> float:
        lo, hi = self._range(nominal)
        return float(lo + (hi - lo) * rng.random())

    def support(self, nominal: float) -> tuple[float, float]:
        return self._range(nominal)

    def text(self) -> str:
        return f"+-{self.percent!r}%"


@dataclass(frozen=True)
class PlusMinus(Distribution):
    """Uniform in nominal -+ delta."""

    delta: float

    def __post_init__(self) -> None:
        if not (math.isfinite(self.delta) and self.delta >= 0):
            raise ValueError(f"+-d needs d >= 0, got {self.delta}")

    def draw(self, rng: np.random.Generator, nominal: float) -> float:
        return float(nominal - self.delta + 2 * self.delta * rng.random())

    def support(self, nominal: float) -> tuple[float, float]:
        return nominal - self.delta, nominal + self.delta

    def text(self) -> str:
        return f"+-{self.delta!r}"


@dataclass(frozen=True)
class Normal(Distribution):
    """Normal(mean, sd), optionally truncated to [low, high] (inverse-CDF sampling, in log
    space for a truncated one: :func:`truncated_normal_ppf`)."""

    mean: float
    sd: float
    low: float = -math.inf
    high: float = math.inf

    def __post_init__(self) -> None:
        if not (math.isfinite(self.mean) and math.isfinite(self.sd) and self.sd >= 0):
            raise ValueError(f"normal(mean, sd) needs finite mean and sd >= 0, got {self.sd}")
        if not self.low < self.high:
            raise ValueError(
                f"normal(..., low, high) needs low < high, got {self.low}, {self.high}"
            )

    def draw(self, rng: np.random.Generator, nominal: float) -> float:
        u = rng.random()
        if self.sd == 0:
            return float(min(max(self.mean, self.low), self.high))
        if (self.low, self.high) == (-math.inf, math.inf):
            return float(self.mean + self.sd * special.ndtri(u))
        z = truncated_normal_ppf(
            (self.low - self.mean) / self.sd, (self.high - self.mean) / self.sd, u
        )
        return float(min(max(self.mean + self.sd * z, self.low), self.high))

    def support(self, nominal: float) -> tuple[float, float]:
        return self.low, self.high

    def text(self) -> str:
        tail = (
            "" if (self.low, self.high) == (-math.inf, math.inf) else f", {self.low}, {self.high}"
        )
        return f"normal({self.mean!r}, {self.sd!r}{tail})"


def truncated_normal_ppf(a: float, b: float, u: float) -> float:
    """The ``u``-quantile of the standard normal truncated to [a, b] (a < b), exact in
    both tails.

    Inverse-CDF sampling as ``ndtri(Phi(a) + u (Phi(b) - Phi(a)))`` fails far in a tail:
    beyond z = 8.3, Phi(a) and Phi(b) both round to 1.0 and every sample lands on a bound
    (``normal(13, 0.3, 15.5, 16)`` gave 16.0 every time). Here an interval in the upper
    tail (a > 0) is mirrored into the lower one, where Phi is small and its logarithm
    (``log_ndtr``) keeps every digit down to z = -1e154; the quantile is taken in log
    space, log p = log((1 - u) Phi(a) + u Phi(b)) by ``logaddexp``, and inverted by
    ``ndtri_exp``, so nothing rounds to 0 or 1 on the way.
    """
    if a > 0:  # the upper tail: the mirror image of [-b, -a], at 1 - u
        return -truncated_normal_ppf(-b, -a, 1.0 - u)
    la, lb = special.log_ndtr(a), special.log_ndtr(b)
    with np.errstate(divide="ignore"):  # log(0) = -inf at u = 0 (or 1): the bound itself
        lp = np.logaddexp(np.log1p(-u) + la, np.log(u) + lb)
    z = float(special.ndtri_exp(min(float(lp), 0.0)))
    return min(max(z, a), b)


@dataclass(frozen=True)
class LogNormal(Distribution):
    """ln x ~ Normal(ln median, sigma): positive, for masses, inertias, friction."""

    median: float
    sigma: float

    def __post_init__(self) -> None:
        if not (self.median > 0 and math.isfinite(self.median) and self.sigma >= 0):
            raise ValueError(
                "lognormal(median, sigma) needs median > 0, sigma >= 0, "
                f"got {self.median}, {self.sigma}"
            )

    def draw(self, rng: np.random.Generator, nominal: float) -> float:
        return float(self.median * math.exp(self.sigma * rng.standard_normal()))

    def support(self, nominal: float) -> tuple[float, float]:
        return (0.0 if self.sigma > 0 else self.median), (
            math.inf if self.sigma > 0 else self.median
        )

    def text(self) -> str:
        return f"lognormal({self.median!r}, {self.sigma!r})"


@dataclass(frozen=True)
class Choice(Distribution):
    values: tuple[float, ...]

    def __post_init__(self) -> None:
        if not self.values:
            raise ValueError("choice(...) needs at least one value")

    def draw(self, rng: np.random.Generator, nominal: float) -> Any:
        return self.values[int(rng.integers(len(self.values)))]

    def support(self, nominal: float) -> tuple[float, float]:
        return float(min(self.values)), float(max(self.values))

    def text(self) -> str:
        return "choice(" + ", ".join(repr(v) for v in self.values) + ")"


_CALL = re.compile(r"^\s*([a-z]+)\s*\((.*)\)\s*$")
_PM = re.compile(r"^\s*(?:\+-|±|\+/-)\s*([0-9.eE+-]+)\s*(%?)\s*$")


def _num(s: str, where: str) -> float:
    s = s.strip()
    try:
        return float(s)
    except ValueError:
        raise ValidationError(where, f"{s!r} is not a number") from None


def _arg(x: Any, where: str, kind: Any) -> float:
    """One number of a distribution's table (``{uniform = [a, b]}``): a nested array or
    table there is refused naming the key path."""
    if _is_number(x):
        return float(x)
    if isinstance(x, str):
        return _num(x, where)
    what = {list: "an array", tuple: "an array", dict: "a table"}.get(type(x), type(x).__name__)
    eg = (
        f"{{{kind} = 10}}"
        if kind in ("pct", "percent", "plusminus", "pm")
        else (f"{{{kind} = [a, b]}}")
    )
    raise ValidationError(where, f"{kind} takes plain numbers, got {what} {x!r}; write {eg}")


def parse_distribution(spec: Any, where: str = "uncertainty") -> Distribution:
    """A distribution from its text (``"+-10%"``, ``"normal(1, 0.1)"``...), a table
    (``{uniform = [a, b]}``, ``{normal = [mu, sd]}``, ``{pct = 10}``, ``{choice = [...]}``)
    or a :class:`Distribution`. Errors name ``where`` (the key path)."""
    if isinstance(spec, Distribution):
        return spec
    try:
        if isinstance(spec, Mapping):
            if len(spec) != 1:
                raise ValidationError(where, f"one distribution per key path, got {dict(spec)!r}")
            ((kind, args),) = spec.items()
            if kind in ("pct", "percent"):
                return Relative(_arg(args, where, kind))
            if kind in ("plusminus", "pm"):
                return PlusMinus(_arg(args, where, kind))
            args = list(args) if isinstance(args, list | tuple) else [args]
            return _make(str(kind), [_arg(a, where, kind) for a in args], where)
        if isinstance(spec, str):
            m = _PM.match(spec)
            if m:
                x = _num(m.group(1), where)
                return Relative(x) if m.group(2) else PlusMinus(x)
            m = _CALL.match(spec)
            if m:
                kind, body = m.groups()
                args = [_num(a, where) for a in body.split(",") if a.strip()]
                return _make(kind, args, where)
    except ValueError as e:
        if isinstance(e, ValidationError):
            raise
        raise ValidationError(where, str(e)) from None
    raise ValidationError(
        where,
        f"not a distribution: {spec!r}; write '+-10%', '+-0.01', 'uniform(a, b)', "
        "'normal(mu, sd[, lo, hi])', 'lognormal(median, sigma)' or 'choice(a, b, ...)'",
    )


def _make(kind: str, a: list[float], where: str) -> Distribution:
    arity = {"uniform": (2,), "normal": (2, 4), "lognormal": (2,)}
    if kind == "choice":
        return Choice(tuple(int(x) if float(x).is_integer() else x for x in a))
    if kind not in arity:
        raise ValidationError(
            where, f"unknown distribution {kind!r}; known: uniform, normal, lognormal, choice"
        )
    if len(a) not in arity[kind]:
        raise ValidationError(
            where, f"{kind} takes {' or '.join(map(str, arity[kind]))} numbers, got {len(a)}"
        )
    return {"uniform": Uniform, "normal": Normal, "lognormal": LogNormal}[kind](*a)


# --------------------------------------------------------------------------- robot paths

_LINK_FIELDS = {"mass", "com", "inertia", "Fv", "Fc_pos", "Fc_neg", "friction"}
_ACT_FIELDS = {"gear_ratio", "belt_ratio", "encoder_counts"}
_MOTOR_FIELDS = {"Kt", "Ke", "R", "L", "Jm", "Bm", "V_max", "I_max"}

# Where a value must be > 0 or >= 0, by the last name of its path (the physical range
# of the fields; the loader and the dataclasses enforce the same, a sample must not).
_POSITIVE = {"mass", "gear_ratio", "belt_ratio", "Kt", "Ke", "R", "V_max", "I_max", "Ts"}
_NONNEGATIVE = {
    "Fv", "Fc_pos", "Fc_neg", "friction", "L", "Jm", "Bm", "encoder_counts", "noise_q",
    "noise_qd", "delay", "velocity_tau", "t", "width", "duration", "samples",
}  # fmt: skip
_POSITIVE_IN = {"perturbation": ("mass", "inertia", "friction")}


def _is_robot_path(tokens: Sequence[str | int]) -> bool:
    return len(tokens) >= 4 and tokens[0] == "robot" and tokens[1] == "links"


def _check_robot_path(tokens: Sequence[str | int], path: str, robot: Any) -> float:
    """The nominal value of a robot key path, or a ValidationError naming it."""
    i = tokens[2]
    if not isinstance(i, int) or i >= robot.n:
        raise ValidationError(path, f"robot.links has {robot.n} links (indices 0..{robot.n - 1})")
    link = robot.links[i]
    rest = list(tokens[3:])
    head = rest.pop(0)
    if head == "actuator":
        act = link.actuator
        if act is None:
            raise ValidationError(path, f"link {i} ({link.name}) has no actuator")
        if not rest:
            raise ValidationError(
                path, "name a field of the actuator: " + ", ".join(sorted(_ACT_FIELDS | {"motor"}))
            )
        f = rest.pop(0)
        if f == "motor":
            if len(rest) != 1 or rest[0] not in _MOTOR_FIELDS:
                raise ValidationError(
                    path, "unknown motor field; known: " + ", ".join(sorted(_MOTOR_FIELDS))
                )
            return float(getattr(act.motor, rest[0]))
        if f not in _ACT_FIELDS or rest:
            raise ValidationError(
                path, "unknown actuator field; known: " + ", ".join(sorted(_ACT_FIELDS | {"motor"}))
            )
        return float(getattr(act, f))
    if head not in _LINK_FIELDS:
        raise ValidationError(
            path, "unknown link field; known: " + ", ".join(sorted(_LINK_FIELDS | {"actuator"}))
        )
    if head == "friction":
        if rest:
            raise ValidationError(path, "friction is a scale factor (no index)")
        return 1.0
    if head == "com":
        if len(rest) != 1 or not isinstance(rest[0], int) or rest[0] > 2:
            raise ValidationError(path, "com needs one index 0..2")
        return float(link.com[rest[0]])
    if head == "inertia":
        if len(rest) != 2 or not all(isinstance(r, int) and r <= 2 for r in rest):
            raise ValidationError(path, "inertia needs two indices [r][c], 0..2 each")
        return float(link.inertia[rest[0], rest[1]])
    if rest:
        raise ValidationError(path, f"{head} is a number (no index)")
    return float(getattr(link, head))


def apply_robot_values(robot: Any, values: Mapping[str, Any]) -> Any:
    """A new :class:`~armbench.model.robot.Robot` with the ``robot.links[...]`` values set.

    Inertia entries are set symmetrically (``inertia[0][1]`` sets [1][0] too). Raises the
    Link's own ValidationError, re-labelled with the key path, on a non-physical value.
    """
    from armbench.model.robot import Robot

    if not values:
        return robot
    links = list(robot.links)
    acts: dict[int, Any] = {}
    for path, v in values.items():
        tok = parse_path(path)
        i, head, rest = int(tok[2]), tok[3], tok[4:]
        lk = links[i]
        if head == "actuator":
            act = acts.get(i, lk.actuator)
            if rest[0] == "motor":
                act = dataclasses.replace(
                    act, motor=dataclasses.replace(act.motor, **{rest[1]: float(v)})
                )
            else:
                val = int(round(v)) if rest[0] == "encoder_counts" else float(v)
                act = dataclasses.replace(act, **{rest[0]: val})
            acts[i] = act
            continue
        try:
            if head == "com":
                c = np.array(lk.com, float)
                c[rest[0]] = v
                lk = dataclasses.replace(lk, com=c)
            elif head == "inertia":
                m = np.array(lk.inertia, float)
                m[rest[0], rest[1]] = m[rest[1], rest[0]] = v
                lk = dataclasses.replace(lk, inertia=m)
            elif head == "friction":
                f = float(v)
                lk = dataclasses.replace(
                    lk, Fv=lk.Fv * f, Fc_pos=lk.Fc_pos * f, Fc_neg=lk.Fc_neg * f
                )
            else:
                lk = dataclasses.replace(lk, **{head: float(v)})
        except ValidationError as e:
            raise ValidationError(path, str(e)) from e
        links[i] = lk
    for i, act in acts.items():
        links[i] = dataclasses.replace(links[i], actuator=act)
    r = Robot(
        robot.name,
        links,
        gravity=robot.gravity_acc,
        tool=robot.tool,
        base=robot.base,
        coulomb_velocity=robot.coulomb_velocity,
        doc=robot.doc,
        analytic_ik=robot.analytic_ik,
        payload=robot.payload,
    )
    for attr in ("dh", "dh_convention", "source"):  # descriptive extras, as Robot keeps them
        if hasattr(robot, attr):
            setattr(r, attr, getattr(robot, attr))
    return r


# --------------------------------------------------------------------------- uncertainty


@dataclass(frozen=True)
class Param:
    """One uncertain number: its key path, distribution and (once bound) nominal value."""

    path: str
    dist: Distribution
    nominal: float = math.nan
    integer: bool = False

    def value(self, x: Any) -> Any:
        """``x`` as this path holds it: rounded to an int on an integer path (a choice's
        values are taken as given, so the loader judges a non-integer one)."""
        return int(round(x)) if self.integer and not isinstance(self.dist, Choice) else x

    def draw(self, rng: np.random.Generator) -> Any:
        return self.value(self.dist.draw(rng, self.nominal))

    def ends(self) -> list[Any]:
        """The values tried before any run: both ends of the support (finite quantiles of
        an unbounded one), every value of a choice; as drawn (:meth:`value`)."""
        if isinstance(self.dist, Choice):
            return list(dict.fromkeys(self.dist.values))
        return list(dict.fromkeys(self.value(x) for x in _ends(self)))


def sample_seed(seed: int, stream: int, i: int) -> int:
    """The sensor-noise seed of sample ``i``: a pure function of (seed, stream, i)."""
    return int(np.random.default_rng([seed, stream, i, 2**31 - 1]).integers(2**31 - 1))


@dataclass(frozen=True)
class Uncertainty:
    """Distributions over key paths, in the order given (the order fixes the draws).

    ``Uncertainty({"robot.links[1].mass": "+-10%", "sensors.noise_q": "uniform(0, 1e-4)"})``
    or :meth:`parse` of a TOML file's ``[uncertainty]`` table. Bind it to a scenario
    document with :meth:`bind` before sampling.
    """

    spec: Mapping[str, Any] = field(default_factory=dict)

    @property
    def params(self) -> tuple[Param, ...]:
        return tuple(
            Param(str(p), parse_distribution(d, str(p))) for p, d in dict(self.spec).items()
        )

    @classmethod
    def parse(cls, spec: Mapping[str, Any] | Iterable[str] | None) -> Uncertainty:
        """From a mapping path -> distribution, or ``"path=dist"`` strings (the CLI's
        ``--vary``)."""
        if spec is None:
            return cls({})
        if isinstance(spec, Mapping):
            items = dict(spec)
        else:
            items = {}
            for s in spec:
                if "=" not in s:
                    raise ValidationError("uncertainty", f"write PATH=DISTRIBUTION, got {s!r}")
                k, v = s.split("=", 1)
                items[k.strip()] = v.strip()
        u = cls(items)
        _ = u.params  # parse now: a bad distribution is refused here, naming its path
        return u

    @classmethod
    def from_file(cls, path: str) -> Uncertainty:
        """A TOML file with an ``[uncertainty]`` table (quoted key paths as keys)."""
        from armbench.io.toml import read_document

        doc = read_document(path)
        tbl = doc.get("uncertainty", doc)
        if not isinstance(tbl, dict):
            raise ValidationError("uncertainty", "must be a table of key path = distribution")
        return cls.parse(tbl)

    def to_dict(self) -> dict[str, str]:
        """The canonical text of every distribution (stored in a batch's manifest)."""
        return {p.path: p.dist.text() for p in self.params}

    def bind(self, doc: Mapping[str, Any], *, base_dir: str = ".") -> BoundUncertainty:
        """Check every key path and range against the resolved document ``doc``."""
        return BoundUncertainty.make(doc, self.params, base_dir=base_dir)

    def __len__(self) -> int:
        return len(self.spec)


@dataclass(frozen=True)
class BoundUncertainty:
    """An :class:`Uncertainty` checked against one resolved scenario document."""

    doc: dict[str, Any]
    params: tuple[Param, ...]
    n: int

    @classmethod
    def make(
        cls, doc: Mapping[str, Any], params: Sequence[Param], *, base_dir: str = "."
    ) -> BoundUncertainty:
        from armbench.io.scenarios import load_document

        doc = copy.deepcopy(dict(doc))
        sset = load_document(doc, base_dir=base_dir)
        doc = sset.doc
        sc = sset.scenarios[0]
        robot = sc.robot
        n = robot.n
        seen: set[str] = set()
        bound: list[Param] = []
        for p in params:
            if p.path in seen:
                raise ValidationError(p.path, "given twice")
            seen.add(p.path)
            tokens = parse_path(p.path)
            nominal, integer = _nominal(doc, tokens, p.path, n, robot, sc.reference, False)
            bp = Param(p.path, p.dist, nominal, integer)
            _check_range(bp, tokens)
            bound.append(bp)
        b = cls(doc, tuple(bound), n)
        b._check_ends(base_dir)
        return b

    # the draws ------------------------------------------------------------------
    def values(self, seed: int, i: int, stream: int = 0) -> dict[str, Any]:
        """The sampled values of sample ``i``: a pure function of (seed, stream, i)."""
        return {
            p.path: p.draw(np.random.default_rng([seed, stream, i, k]))
            for k, p in enumerate(self.params)
        }

    def _check_ends(self, base_dir: str) -> None:
        """Build the scenario at each end of every bounded support (finite quantiles of
        unbounded ones), and every corner of a link's sampled inertia box."""
        from armbench.io.scenarios import load_document

        # every other path at its nominal, as the document holds it (an integer path's
        # nominal is an int: a float there is refused by the loader, blaming the path
        # whose ends are being tried)
        base = {p.path: p.nominal for p in self.params}
        groups: dict[int, list[Param]] = {}
        for p in self.params:
            tok = parse_path(p.path)
            if _is_robot_path(tok) and tok[3] == "inertia":
                groups.setdefault(int(tok[2]), []).append(p)
                continue
            for end in p.ends():
                vals = dict(base)
                vals[p.path] = end
                try:
                    doc_vals, robot_vals = split_values(vals)
                    sset = load_document(
                        apply_values(self.doc, doc_vals, self.n), base_dir=base_dir
                    )
                    apply_robot_values(sset.scenarios[0].robot, robot_vals)
                except ValidationError as e:
                    raise ValidationError(
                        p.path, f"{p.dist.text()} reaches {end:g}, which the scenario refuses: {e}"
                    ) from e
        if not groups:
            return
        sset = load_document(copy.deepcopy(self.doc), base_dir=base_dir)
        robot = sset.scenarios[0].robot
        for ps in groups.values():
            for corner in itertools.product(*(_ends(p) for p in ps)):
                vals = {p.path: v for p, v in zip(ps, corner, strict=True)}
                try:
                    apply_robot_values(robot, vals)
                except ValidationError as e:
                    names = ", ".join(f"{k} = {v:g}" for k, v in vals.items())
                    raise ValidationError(
                        ps[0].path if len(ps) == 1 else ", ".join(p.path for p in ps),
                        f"the bounds allow a non-physical inertia ({names}): {e}",
                    ) from e


def _ends(p: Param) -> tuple[float, float]:
    lo, hi = p.dist.support(p.nominal)
    if not math.isfinite(lo) or not math.isfinite(hi):
        # unbounded: try the 1e-6 and 1 - 1e-6 quantiles (the range check refused this
        # already where the field has a sign constraint)
        if isinstance(p.dist, Normal):
            lo = max(lo, p.dist.mean - 4.75 * p.dist.sd)
            hi = min(hi, p.dist.mean + 4.75 * p.dist.sd)
        elif isinstance(p.dist, LogNormal):
            lo = p.dist.median * math.exp(-4.75 * p.dist.sigma)
            hi = p.dist.median * math.exp(4.75 * p.dist.sigma)
    return lo, hi


def _check_range(p: Param, tokens: Sequence[str | int]) -> None:
    names = [t for t in tokens if isinstance(t, str)]
    last = names[-1]
    lo, hi = p.dist.support(p.nominal)
    positive = last in _POSITIVE or (
        len(names) >= 2 and names[-2] in _POSITIVE_IN and last in _POSITIVE_IN[names[-2]]
    )
    positive = positive or (
        _is_robot_path(tokens) and last == "inertia" and tokens[-1] == tokens[-2]
    )
    nonneg = last in _NONNEGATIVE
    if positive and not lo > 0:
        hint = " (use lognormal, or truncate: normal(mu, sd, lo, hi))" if math.isinf(lo) else ""
        raise ValidationError(p.path, f"must stay > 0, but {p.dist.text()} reaches {lo:g}{hint}")
    if nonneg and not lo >= 0:
        hint = " (truncate: normal(mu, sd, 0, hi))" if math.isinf(lo) else ""
        raise ValidationError(p.path, f"must stay >= 0, but {p.dist.text()} reaches {lo:g}{hint}")
    if not (math.isfinite(lo) or math.isfinite(hi)) and not isinstance(p.dist, Normal):
        raise ValidationError(p.path, f"{p.dist.text()} has no finite bound")
    del hi


def nominal_value(
    doc: dict[str, Any],
    path: str,
    n: int,
    *,
    robot: Any = None,
    reference: Any = None,
    allow_array: bool = False,
) -> Any:
    """The value at a key path of a resolved document (or of the plant ``robot`` for
    ``robot.links[...]``); a ValidationError names the path and what exists there.
    ``allow_array``: a whole array may be named (a sweep sets whole gain vectors)."""
    return _nominal(doc, parse_path(path), path, n, robot, reference, allow_array)[0]


# Keys the batch sets itself on every run (and columns of its runs table): not varied.
_BATCH_SET: dict[tuple[str | int, ...], str] = {
    ("seed",): "set by the batch on every run (from --seed, one per sample), so it cannot "
    "be varied; vary a plant or scenario number, e.g. robot.links[0].mass or sensors.noise_q",
}


def _nominal(
    doc: dict[str, Any],
    tokens: Sequence[str | int],
    path: str,
    n: int,
    robot: Any,
    reference: Any,
    allow_array: bool,
) -> tuple[Any, bool]:
    if _is_robot_path(tokens):
        if robot is None:
            raise ValidationError(path, "a robot key path needs the built plant")
        if tokens[-1] == "encoder_counts":
            return int(round(_check_robot_path(tokens, path, robot))), True
        return _check_robot_path(tokens, path, robot), False
    if tokens[0] in ("q0", "qd0") and tokens[0] not in doc:
        if reference is None:
            raise ValidationError(
                path, f"{tokens[0]} is not in the scenario (it starts on the reference)"
            )
        q, qd, _ = reference.evaluate(0.0)
        doc[tokens[0]] = [float(x) for x in (q if tokens[0] == "q0" else qd)]
    if tuple(tokens) in _BATCH_SET:
        raise ValidationError(path, _BATCH_SET[tuple(tokens)])
    cur: Any = doc
    for depth, tok in enumerate(tokens):
        where = format_path(tokens[:depth]) or "the scenario"
        if isinstance(tok, int):
            if _is_number(cur):
                cur = [cur] * n  # a broadcast number: one entry per joint
            if not isinstance(cur, list):
                raise ValidationError(path, f"{where} is not an array")
            if tok >= len(cur):
                raise ValidationError(path, f"{where} has {len(cur)} entries")
            cur = cur[tok]
        else:
            if not isinstance(cur, dict) or tok not in cur:
                known = ", ".join(sorted(cur)) if isinstance(cur, dict) else "none (not a table)"
                extra = ""
                if depth == 1 and tokens[0] == "robot":
                    extra = "; the plant's parameters are robot.links[i].<field>"
                raise ValidationError(path, f"no such key path; keys of {where}: {known}{extra}")
            cur = cur[tok]
    if allow_array and (cur is None or isinstance(cur, list) and all(map(_is_number, cur))):
        return cur, False  # a sweep may set a whole array, or a key whose default is none
    if isinstance(cur, list) and all(_is_number(x) for x in cur):
        raise ValidationError(path, f"is an array of {len(cur)} numbers: index one, e.g. {path}[0]")
    if not _is_number(cur):
        raise ValidationError(path, f"must name a number, it holds {cur!r}")
    if isinstance(cur, int | np.integer):
        return int(cur), True  # an integer field (delay, bits, substeps, a joint index)
    return float(cur), False


def split_values(values: Mapping[str, Any]) -> tuple[dict[str, Any], dict[str, Any]]:
    """(document values, robot values) of a sample."""
    doc_v: dict[str, Any] = {}
    rob_v: dict[str, Any] = {}
    for k, v in values.items():
        (rob_v if _is_robot_path(parse_path(k)) else doc_v)[k] = v
    return doc_v, rob_v


def apply_values(doc: Mapping[str, Any], values: Mapping[str, Any], n: int) -> dict[str, Any]:
    """A deep copy of ``doc`` with each document key path set to its value (broadcast
    numbers expanded to ``n`` entries where indexed)."""
    out = copy.deepcopy(dict(doc))
    for path, v in values.items():
        tokens = parse_path(path)
        if tokens[0] in ("q0", "qd0") and tokens[0] not in out:
            raise ValidationError(path, "bind the uncertainty first (q0/qd0 filled in)")
        _set_doc(out, tokens, v, n, path)
    return out
