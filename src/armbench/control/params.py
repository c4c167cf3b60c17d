"""Typed controller parameters: each field of a law says once what it holds.

A law's field is declared with :func:`param`, which records a :class:`Spec` in the field's
metadata: its kind (a gain, a number, a whole number, a flag, a choice, the law's model of
the arm, an inner controller), its shape rule (a scalar, or one per joint / task axis /
parameter, a scalar broadcast), its unit, its bounds and a one-line meaning::

    Kp: Gain = param(unit="u/rad", text="position gain", lo=0.0, strict=True)

From the specs, and nowhere else: the constructor validates and converts every declared
field (:func:`validate`, called by the base class: a ValidationError names the field and
what is allowed), the scenario loader knows which keys hold numbers and which field is the
model (``model = true`` in a file), and ``armbench controllers NAME``,
:func:`armbench.control.describe` and the docs' parameter tables are generated
(:func:`describe_fields`). A unit may use ``u`` for the command: N m for torque output, V
for voltage output.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import MISSING, dataclass
from typing import Any, Literal

import numpy as np

from armbench.util.errors import ValidationError
from armbench.util.validate import choice

__all__ = [
    "Gain",
    "Spec",
    "default_text",
    "limit",
    "model",
    "param",
    "spec_of",
    "specs",
    "type_text",
    "validate",
]

# what a gain field holds: a number or one per joint (stored as a read-only float array)
Gain = float | Sequence[float] | np.ndarray

Kind = Literal["gain", "number", "integer", "flag", "choice", "model", "controller", "other"]
Per = Literal["scalar", "joint", "axis", "parameter", "any"]
KEY = "armbench"


@dataclass(frozen=True)
class Spec:
    """What one field of a law holds (module doc).

    kind: "gain" (numbers, stored as a float array), "number" (one float), "integer",
    "flag" (a bool), "choice" (one of ``choices``), "model" (the law's Robot), "controller"
    (an inner law), "other" (checked by the law itself); per: the shape rule of a gain
    ("scalar", or one per "joint", "axis" or "parameter", a scalar broadcast; "any": any
    length); unit; text: the one-line meaning; lo/hi: bounds (``strict``: excluded);
    optional: None allowed (meaning what ``text`` says); finite: False where +-inf means
    "no bound" (a command limit); form: the type as listed, for a field of kind "other"
    (or any whose kind does not say it: a 3-vector); needs: for a model, the attributes the
    law reads, which makes any object that has them (and ``n``) acceptable, not only a Robot."""

    kind: Kind = "gain"
    unit: str = ""
    text: str = ""
    per: Per = "joint"
    lo: float | None = None
    hi: float | None = None
    strict: bool = False
    choices: tuple[Any, ...] = ()
    optional: bool = False
    finite: bool = True  # False: +-inf allowed (a limit), NaN never
    form: str = ""  # the type as the listing shows it, where the kind does not say it
    needs: tuple[str, ...] = ()  # a model read through these attributes only: duck-typed


def param(default: Any = MISSING, *, kw_only: bool = False, **spec: Any) -> Any:
    """A dataclass field of a law with its :class:`Spec` (keywords: Spec's fields;
    ``kw_only``: a keyword-only field, as the base's ``Ts``)."""
    s = Spec(**spec)
    if s.kind == "choice" and not s.choices:
        raise TypeError("a choice parameter needs its choices")
    if isinstance(default, list | np.ndarray):
        d = np.asarray(default, float)
        return dataclasses.field(
            default_factory=lambda: d.copy(), metadata={KEY: s}, kw_only=kw_only
        )
    return dataclasses.field(default=default, metadata={KEY: s}, kw_only=kw_only)


def model(*, optional: bool = False, text: str = "", needs: tuple[str, ...] = ()) -> Any:
    """The field of a law's model of the arm (scenario files: ``model = true``); ``needs``:
    the attributes a duck-typed model must have (Spec)."""
    text = text or "the controller's model of the arm (scenario files: model = true)"
    return (
        param(None, kind="model", text=text, optional=True, needs=needs)
        if optional
        else param(kind="model", text=text, needs=needs)
    )


def limit(side: str, none: str = "none") -> Any:
    """An optional command limit per joint, ``side`` "lower" or "upper" (+-inf: none);
    ``none`` says what None means."""
    return param(
        None, unit="u", text=f"{side} command limit (none: {none})", optional=True, finite=False
    )


def spec_of(f: dataclasses.Field) -> Spec | None:
    """The field's Spec, or None for an undeclared field."""
    s = f.metadata.get(KEY)
    return s if isinstance(s, Spec) else None


def specs(cls_or_obj: Any) -> dict[str, Spec]:
    """Every declared field of a law (class or instance), in field order."""
    out = {}
    for f in dataclasses.fields(cls_or_obj):
        s = spec_of(f)
        if s is not None:
            out[f.name] = s
    return out


def _bounds(name: str, s: Spec, arr: np.ndarray) -> None:
    if s.lo is not None:
        bad = arr <= s.lo if s.strict else arr < s.lo
        if np.any(bad):
            if s.lo == 0.0:
                rel = "positive" if s.strict else "non-negative"
            else:
                rel = f"{'>' if s.strict else '>='} {s.lo:g}"
            raise ValidationError(name, f"must be {rel}, got {arr[bad][0]:g}")
    if s.hi is not None:
        bad = arr >= s.hi if s.strict else arr > s.hi
        if np.any(bad):
            if s.hi == 0.0:
                rel = "negative" if s.strict else "non-positive"
            else:
                rel = f"{'<' if s.strict else '<='} {s.hi:g}"
            raise ValidationError(name, f"must be {rel}, got {arr[bad][0]:g}")


def _numbers(name: str, value: Any, finite: bool = True) -> np.ndarray:
    # a bool or a string is no number here, though numpy would read True and "100" as one
    if isinstance(value, bool | str) or (
        isinstance(value, list | tuple) and any(isinstance(v, bool | str) for v in value)
    ):
        raise ValidationError(name, f"must be a number or a list of numbers, got {value!r}")
    try:
        arr = np.atleast_1d(np.asarray(value, dtype=float))
    except (TypeError, ValueError):
        raise ValidationError(
            name, f"must be a number or a list of numbers, got {value!r}"
        ) from None
    if arr.ndim != 1:
        raise ValidationError(name, f"must be a number or a 1-D list, got shape {arr.shape}")
    if np.any(np.isnan(arr)) or (finite and not np.all(np.isfinite(arr))):
        raise ValidationError(name, f"must be finite, got {arr.tolist()}")
    return arr


def check(name: str, s: Spec, value: Any) -> Any:
    """``value`` of the field ``name`` validated and converted by its Spec."""
    if value is None:
        if s.optional:
            return None
        raise ValidationError(name, f"required: {s.text or type_text(s)}")
    if s.kind == "gain":
        arr = _numbers(name, value, s.finite)
        if s.per == "scalar" and arr.size != 1:
            raise ValidationError(name, f"must be one number, got {arr.size}")
        _bounds(name, s, arr)
        arr.setflags(write=False)
        return arr
    if s.kind == "number":
        arr = _numbers(name, value, s.finite)
        if arr.size != 1:
            raise ValidationError(name, f"must be one number, got {value!r}")
        _bounds(name, s, arr)
        return float(arr[0])
    if s.kind == "integer":
        if isinstance(value, bool) or not (
            isinstance(value, int | np.integer)
            or (isinstance(value, float) and math.isfinite(value) and value == int(value))
        ):
            raise ValidationError(name, f"must be a whole number, got {value!r}")
        v = int(value)
        _bounds(name, s, np.array([float(v)]))
        return v
    if s.kind == "flag":
        if not isinstance(value, bool | np.bool_):
            raise ValidationError(name, f"must be true or false, got {value!r}")
        return bool(value)
    if s.kind == "choice":
        return choice(name, value, s.choices)
    if s.kind == "model":
        from armbench.model.robot import Robot

        if s.needs and not isinstance(value, Robot):
            for attr in ("n", *s.needs):
                if not hasattr(value, attr):
                    raise ValidationError(name, f"must provide `{attr}` (a robot model)")
            return value
        if not isinstance(value, Robot):
            raise ValidationError(
                name, f"must be an armbench Robot (the controller's model), got {type(value)!r}"
            )
        return value
    if s.kind == "controller":
        # armbench.control.base.Controller by its qualified name: base declares its own
        # fields with param(), so importing it from here would close an import cycle
        if not any(
            c.__module__ == "armbench.control.base" and c.__qualname__ == "Controller"
            for c in type(value).__mro__
        ):
            raise ValidationError(name, "must be an armbench controller")
        return value
    return value


def validate(obj: Any) -> None:
    """Validate and convert every declared field of the frozen law ``obj`` in place. A law
    that carries a model knows its joints: its per-joint gains are checked against them
    and a scalar is broadcast (a gain of another length names its field)."""
    sp = specs(obj)
    for name, s in sp.items():
        object.__setattr__(obj, name, check(name, s, getattr(obj, name)))
    model = next((getattr(obj, k) for k, s in sp.items() if s.kind == "model"), None)
    if model is None:
        return
    n = model.n
    for name, s in sp.items():
        v = getattr(obj, name)
        if s.kind != "gain" or s.per != "joint" or v is None:
            continue
        if v.size == 1 and n != 1:
            v = np.full(n, float(v[0]))
            v.setflags(write=False)
            object.__setattr__(obj, name, v)
        elif v.size != n:
            raise ValidationError(name, f"must have {n} entries (one per joint), got {v.size}")


def type_text(s: Spec) -> str:
    """The field's type as the listing shows it."""
    if s.form:
        return f"{s.form} or none" if s.optional else s.form
    base = {
        "gain": {
            "scalar": "float",
            "joint": "float or list (per joint)",
            "axis": "float or list (per task axis)",
            "parameter": "float or list (per parameter)",
            "any": "float or list",
        }[s.per],
        "number": "float",
        "integer": "int",
        "flag": "bool",
        "choice": "str: " + " | ".join(map(str, s.choices)),
        "model": "Robot",
        "controller": "controller",
        "other": "",
    }[s.kind]
    return f"{base} or none" if s.optional and base else base


def default_text(v: Any) -> str:
    """A default as a reader writes it in a scenario file (the listing's and the docs')."""
    if v is None:
        return "none"
    if isinstance(v, bool | np.bool_):
        return "true" if v else "false"
    if isinstance(v, float) and (abs(v) >= 1e4 or 0 < abs(v) < 1e-3):
        return f"{v:.4g}"
    if isinstance(v, int | float | str):
        return repr(v)
    if isinstance(v, tuple | list | np.ndarray):
        return "[" + ", ".join(default_text(x) for x in list(v)) + "]"
    return type(v).__name__
