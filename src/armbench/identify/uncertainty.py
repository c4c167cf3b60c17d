"""An identification as an uncertainty file for the batch engine (``armbench mc SCENARIO
--uncertainty FILE``; the format: :mod:`armbench.batch.uncertainty`).

Each base parameter's variance goes to its own standard parameter (the one it is named
after, :attr:`armbench.identify.regressor.BaseParameters.labels`), as a normal
distribution truncated at +-3 standard deviations (the batch engine refuses unbounded
distributions on masses and inertias), centred on its value in the standard set behind
the estimate (:func:`armbench.identify.estimate.standard_behind`: the description with each
base parameter's own parameter set so that the base parameters are the estimate; the
regrouped parameters, which no torque tells apart, keep the description's values and are
not in the file). The file is diagonal: the covariances between base parameters are
dropped, so parameters that the log could only tell apart in combination (a large
correlation in ``Identification.covariance``) vary independently and the spread of their
combinations is overstated or understated accordingly.

Key paths (the description's own units):

* ``XXj .. ZZj``: ``robot.links[j-1].inertia[r][c]``, about the centre of mass (with the
  mass and the centre of mass fixed, an entry changes by the same amount about either
  point);
* ``MXj, MYj, MZj``: ``robot.links[j-1].com[k]`` with the standard deviation divided by
  the mass (exact for the first moment; the inertia about the joint origin moves with it
  by the parallel-axis terms, which the file does not undo); ``Mj``: ``.mass``;
* ``Iaj``: ``robot.links[j-1].actuator.motor.Jm``, divided by ``N^2``;
* ``Fvj``: ``.Fv``; ``Fcj``: ``.Fc_pos`` and ``.Fc_neg`` with the same distribution, drawn
  independently (the identified model has one level for both directions).

Lower bounds of fields that must be >= 0 (friction, Jm) or > 0 (a mass) are clipped there.
A link's body (mass, centre of mass, inertia about it) is written as a whole: the varied
fields, and as fixed values (``uniform(v, v)``) the others that differ from the
description (with the mass fixed, a new first moment moves the centre of mass, and so the
inertia about it), so that the centre of the distributions is exactly the standard set
behind the estimate. Its inertia entries must make a physical inertia wherever the batch
engine may put them: at every corner of their box, and on the way there, since it sets
the entries of a sample one after the other, each time building the link (measured: a
slender link's entries refused half-way though the corner itself was physical). Where
the +-3 sd box fails that, +-2, 1, 0.5 and 0.25 sd are tried; where none passes (a link
whose estimate is at or beyond the triangle inequality's edge), the link's body is left
at the description's and :func:`uncertainty_table` names the base parameters left out:
the file's centre has the description's value of those, the estimate of every other.
"""

from __future__ import annotations

import itertools
import os
from pathlib import Path
from typing import NamedTuple

import numpy as np

from armbench.identify.estimate import Identification, standard_behind
from armbench.identify.regressor import link_body, standard_parameters
from armbench.model.robot import Robot, check_inertia
from armbench.util.errors import ValidationError

__all__ = ["UncertaintyTable", "uncertainty_table", "write_uncertainty"]

WIDTHS = (3.0, 2.0, 1.0, 0.5, 0.25)
_ENTRY = {"XX": (0, 0), "XY": (0, 1), "YY": (1, 1), "XZ": (0, 2), "YZ": (1, 2), "ZZ": (2, 2)}
_MOMENT = {"MX": 0, "MY": 1, "MZ": 2}


class UncertaintyTable(NamedTuple):
    """``table``: key path -> distribution text; ``notes``: one line per narrowed or
    omitted link; ``omitted``: the base parameters whose variance is not in the file."""

    table: dict[str, str]
    notes: list[str]
    omitted: list[str]


def _normal(mu: float, sd: float, width: float, *, lo_min: float | None = None) -> str:
    """The truncated normal's text; a fixed value where there is no spread (sd 0: a field
    computed from a varied one, or an exact log) or no room above ``lo_min``."""
    lo, hi = mu - width * sd, mu + width * sd
    if lo_min is not None:
        lo = max(lo, lo_min)
    if not lo < hi:
        return f"uniform({mu!r}, {mu!r})"
    return f"normal({mu!r}, {sd!r}, {lo!r}, {hi!r})"


def _physical(J: np.ndarray) -> bool:
    try:
        check_inertia(J, "inertia")
    except ValidationError:
        return False
    return True


def _box_physical(
    start: np.ndarray, entries: list[tuple[tuple[int, int], float, float]], w: float
) -> bool:
    """Whether every corner of the box ``centre +- w sd`` of ``entries`` ((r, c), centre,
    sd), and every partial assignment of it in their order from the description's
    ``start``, is a physical inertia."""
    for signs in itertools.product((-1.0, 1.0), repeat=sum(1 for e in entries if e[2] > 0)):
        J = np.array(start, dtype=float)
        it = iter(signs)
        for (r, c), mu, s in entries:
            J[r, c] = J[c, r] = mu + (next(it) * w * s if s > 0 else 0.0)
            if not _physical(J):
                return False
    return True


def uncertainty_table(result: Identification, robot: Robot) -> UncertaintyTable:
    """The uncertainty file's table for ``result`` on ``robot`` (module docstring)."""
    if result.robot != robot.name or len(result.base.names) != len(standard_parameters(robot)):
        raise ValidationError("robot", f"the identification is of {result.robot}, not {robot.name}")
    base = result.base
    phi = standard_behind(base, result.theta, standard_parameters(robot))
    spread = {base.names[col]: float(result.std[k]) for k, col in enumerate(base.base)}
    label = dict(zip((base.names[c] for c in base.base), base.labels, strict=True))
    table: dict[str, str] = {}
    notes: list[str] = []
    omitted: list[str] = []

    def differs(a: float, b: float) -> bool:
        return abs(a - b) > 1e-12 * max(abs(a), abs(b), 1e-300)

    for j, lk in enumerate(robot.links):
        i, link = j + 1, f"robot.links[{j}]"
        m, c, I_c = link_body(phi, j)
        # the link's body as the batch engine sets it: (path, centre, sd; 0: a fixed value)
        body: list[tuple[str, float, float]] = []
        if f"M{i}" in spread or differs(m, lk.mass):
            body.append((f"{link}.mass", m, spread.get(f"M{i}", 0.0)))
        for mk, k in _MOMENT.items():
            if f"{mk}{i}" in spread or differs(float(c[k]), float(lk.com[k])):
                body.append((f"{link}.com[{k}]", float(c[k]), spread.get(f"{mk}{i}", 0.0) / m))
        entries = [
            (rc, float(I_c[rc]), spread.get(f"{e}{i}", 0.0))
            for e, rc in _ENTRY.items()
            if f"{e}{i}" in spread or differs(float(I_c[rc]), float(lk.inertia[rc]))
        ]
        if not body and not entries:
            continue
        width = next((w for w in WIDTHS if _box_physical(lk.inertia, entries, w)), None)
        if width is None:
            lost = [label[n] for n in label if _link_of(n) == j]
            omitted += lost
            notes.append(
                f"link {i}: body left at the description's (even +-{WIDTHS[-1]:g} sd of its "
                f"inertia entries reaches a non-physical inertia): {', '.join(lost)} not varied"
            )
            continue
        if width != WIDTHS[0] and entries:
            notes.append(f"link {i}: inertia entries truncated at +-{width:g} sd")
        for path, mu, sd in body:
            lo = 1e-3 * mu if path.endswith(".mass") else None
            table[path] = _normal(mu, sd, WIDTHS[0], lo_min=lo)
        for (r, cc), mu, sd in entries:
            table[f"{link}.inertia[{r}][{cc}]"] = _normal(mu, sd, width)
    names = base.names
    for j, lk in enumerate(robot.links):
        i, link = j + 1, f"robot.links[{j}]"
        if f"Ia{i}" in spread and lk.actuator is not None:
            N2 = lk.actuator.ratio**2
            Jm = float(phi[names.index(f"Ia{i}")]) / N2
            table[f"{link}.actuator.motor.Jm"] = _normal(
                Jm, spread[f"Ia{i}"] / N2, WIDTHS[0], lo_min=0.0
            )
        for f, keys in (("Fv", ("Fv",)), ("Fc", ("Fc_pos", "Fc_neg"))):
            if f"{f}{i}" in spread:
                mu = float(phi[names.index(f"{f}{i}")])
                d = _normal(mu, spread[f"{f}{i}"], WIDTHS[0], lo_min=0.0)
                table.update({f"{link}.{key}": d for key in keys})
    return UncertaintyTable(table, notes, omitted)


def _link_of(name: str) -> int | None:
    """The 0-based link of a body parameter's name (M3, XX2, ...), None for the rest."""
    kind = name.rstrip("0123456789")
    if kind not in ("M", *_MOMENT, *_ENTRY):
        return None
    return int(name[len(kind) :]) - 1


def write_uncertainty(path: str | os.PathLike[str], result: Identification, robot: Robot) -> Path:
    """Write :func:`uncertainty_table` as a TOML file with an ``[uncertainty]`` table."""
    from armbench.io.toml import dumps
    from armbench.util.atomic import atomic_write_text

    table, notes, _ = uncertainty_table(result, robot)
    head = [
        f"# {robot.name} as identified from {result.source or 'a log'}: each base parameter's",
        "# standard deviation on its own standard parameter, normal truncated at +-3 sd;",
        "# diagonal (the correlations between base parameters are dropped).",
        *(f"# {line}" for line in notes),
    ]
    return atomic_write_text(path, "\n".join(head) + "\n" + dumps({"uncertainty": table}))
