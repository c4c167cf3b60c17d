"""Checking plain data (as read from TOML or JSON) against what it feeds.

Every check takes the value and its key path and raises
:class:`~armbench.util.errors.ValidationError` naming that path
(``controllers[2].gains.Kp: must be a number, got 'a' (a string)``). :func:`coerce` checks
a value against a type hint, :func:`init_fields` lists a dataclass's constructor fields with
their defaults and hints, and :func:`dataclass_table` checks a whole table against a
dataclass: unknown keys are errors that list the allowed ones, missing required fields are
errors, and the resolved table has every default filled in.
"""

from __future__ import annotations

import dataclasses
import math
import re
import types
import typing
from collections.abc import Callable, Mapping
from typing import Any

from armbench.util.errors import ValidationError
from armbench.util.json import plain
from armbench.util.validate import choice

__all__ = [
    "REQUIRED",
    "boolean",
    "check_keys",
    "choice",
    "coerce",
    "dataclass_table",
    "describe",
    "drop_none",
    "finite",
    "finite_array",
    "hint_name",
    "init_fields",
    "integer",
    "join",
    "must_be",
    "number",
    "numeric_array",
    "param_list",
    "positive_time",
    "reprefix",
    "string",
    "table",
    "toml_type",
    "type_hints",
]


class _Required:
    """The default of a field that has none."""

    def __repr__(self) -> str:
        return "REQUIRED"


REQUIRED: Any = _Required()


# --------------------------------------------------------------------------- value checks


def toml_type(v: Any) -> str:
    """The TOML name of a value's type, for error messages."""
    if isinstance(v, bool):
        return "a boolean"
    if isinstance(v, int):
        return "an integer"
    if isinstance(v, float):
        return "a float"
    if isinstance(v, str):
        return "a string"
    if isinstance(v, list):
        return "an array"
    if isinstance(v, dict):
        return "a table"
    return type(v).__name__


def must_be(path: str, what: str, v: Any) -> ValidationError:
    """The error "``path``: must be ``what``, got ``v`` (its type)"."""
    return ValidationError(path, f"must be {what}, got {v!r} ({toml_type(v)})")


def number(v: Any, path: str, what: str = "a number") -> float:
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise must_be(path, what, v)
    return float(v)


def integer(v: Any, path: str, what: str = "an integer") -> int:
    if isinstance(v, bool) or not isinstance(v, int):
        raise must_be(path, what, v)
    return int(v)


def string(v: Any, path: str, what: str = "a string") -> str:
    if not isinstance(v, str):
        raise must_be(path, what, v)
    return v


def boolean(v: Any, path: str) -> bool:
    if not isinstance(v, bool):
        raise must_be(path, "true or false", v)
    return v


def table(v: Any, path: str) -> dict[str, Any]:
    if not isinstance(v, dict):
        raise must_be(path, "a table", v)
    return v


def numeric_array(v: Any, path: str) -> Any:
    """A number or a (nested) array of numbers, returned as given."""

    def ok(x: Any) -> bool:
        if isinstance(x, list):
            return all(ok(y) for y in x)
        return isinstance(x, int | float) and not isinstance(x, bool)

    if not ok(v):
        raise must_be(path, "a number or an array of numbers", v)
    return v


def finite(v: Any, path: str) -> Any:
    """``v`` unchanged; ValidationError naming ``path`` (and the entry, ``path[1]``) if
    it is or holds a NaN or an infinite number. Strings, booleans and tables pass (their
    own checks judge them)."""
    if isinstance(v, list):
        for i, x in enumerate(v):
            finite(x, f"{path}[{i}]")
    elif isinstance(v, float) and not math.isfinite(v):
        raise ValidationError(path, f"must be finite, got {v!r}")
    return v


def finite_array(v: Any, path: str) -> Any:
    """:func:`numeric_array` whose every entry is finite; the error names ``path``."""
    numeric_array(v, path)
    flat: list[Any] = [v]
    while flat:
        x = flat.pop()
        if isinstance(x, list):
            flat.extend(x)
        elif not math.isfinite(x):
            raise ValidationError(path, f"must be finite, got {v!r}")
    return v


def positive_time(v: Any, path: str) -> float:
    x = number(v, path, "a positive time in seconds")
    if not (math.isfinite(x) and x > 0):
        raise ValidationError(path, f"must be a positive time in seconds, got {v!r}")
    return x


def check_keys(tbl: Mapping[str, Any], allowed: tuple[str, ...] | list[str], path: str) -> None:
    """Every key of ``tbl`` is one of ``allowed``; the error lists them."""
    for k in tbl:
        if k not in allowed:
            raise ValidationError(join(path, k), f"unknown key; allowed here: {', '.join(allowed)}")


def join(path: str, key: str) -> str:
    """``path.key``, or ``key`` at the top level."""
    return f"{path}.{key}" if path else key


def drop_none(x: Any) -> Any:
    """Dicts without their None values, recursively: JSON null means absent, as in TOML."""
    if isinstance(x, dict):
        return {k: drop_none(v) for k, v in x.items() if v is not None}
    if isinstance(x, list):
        return [drop_none(v) for v in x]
    return x


def reprefix(
    e: ValidationError, prefix: str, known: Callable[[str], str | None]
) -> typing.NoReturn:
    """Re-raise ``e`` (raised by a library constructor with a local field name) with the
    file's key path in front: ``known(head)`` maps the field's first segment to its path."""
    msg = str(e)
    field = getattr(e, "field", "")
    text = msg[len(field) + 2 :] if field and msg.startswith(field + ": ") else msg
    head = re.split(r"[.\[]", field, maxsplit=1)[0] if field else ""
    base = known(head) if head else None
    if base is not None:
        path = base + field[len(head) :]
    elif field:
        path = join(prefix, field)
    else:
        path = prefix
    raise ValidationError(path, text) from e


# --------------------------------------------------------------------------- type hints


def type_hints(obj: Any) -> dict[str, Any]:
    """``typing.get_type_hints(obj)``, or {} (no checking) if a forward reference fails."""
    try:
        return typing.get_type_hints(obj)
    except Exception:
        return {}


def hint_name(h: Any) -> str:
    """A type hint as a reader writes it: ``float | None``, ``'torque' | 'voltage'``."""
    if h is Any or h is None:
        return "any"
    origin = typing.get_origin(h)
    if origin is typing.Literal:
        return " | ".join(repr(a) for a in typing.get_args(h))
    if origin in (typing.Union, types.UnionType):
        return " | ".join(hint_name(a) for a in typing.get_args(h))
    if h is type(None):
        return "None"
    if isinstance(h, type) and not typing.get_args(h):
        return h.__name__
    return re.sub(r"\b(typing|collections\.abc)\.", "", str(h)).replace("NoneType", "None")


def describe(h: Any) -> str:
    """What a value of hint ``h`` must be, for "must be ..." messages."""
    return {
        bool: "true or false",
        int: "an integer",
        float: "a number",
        str: "a string",
    }.get(h, hint_name(h))


def coerce(v: Any, h: Any, path: str) -> Any:
    """Check a plain value against a field's type hint; return the value to pass on.

    Checked: bool, int, float (an int is accepted), str, Literal, unions, tuples (fixed or
    ``tuple[X, ...]``), dicts. Any other hint (arrays, classes) passes the value through
    for the constructor's own checks.
    """
    if h is Any or h is None:
        return v
    origin = typing.get_origin(h)
    if origin is typing.Literal:
        return choice(path, v, typing.get_args(h))
    if origin in (typing.Union, types.UnionType):
        members = [a for a in typing.get_args(h) if a is not type(None)]
        for a in members:
            try:
                return coerce(v, a, path)
            except ValidationError:
                pass
        raise must_be(path, " or ".join(describe(a) for a in members), v)
    if h is bool:
        return boolean(v, path)
    if h is int:
        return integer(v, path)
    if h is float:
        return number(v, path)
    if h is str:
        return string(v, path)
    if origin is tuple or h is tuple:
        if not isinstance(v, list):
            raise must_be(path, "an array", v)
        args = typing.get_args(h)
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(coerce(x, args[0], f"{path}[{i}]") for i, x in enumerate(v))
        if args and len(args) != len(v):
            raise ValidationError(path, f"must have {len(args)} entries, got {len(v)}")
        if args:
            return tuple(
                coerce(x, a, f"{path}[{i}]") for i, (x, a) in enumerate(zip(v, args, strict=True))
            )
        return tuple(v)
    if origin in (dict, Mapping) or h in (dict, Mapping):
        return table(v, path)
    return v


# --------------------------------------------------------------------------- dataclasses


def init_fields(cls: type) -> dict[str, tuple[Any, Any]]:
    """name -> (default or :data:`REQUIRED`, type hint) of a dataclass's init fields."""
    hints = type_hints(cls)
    out: dict[str, tuple[Any, Any]] = {}
    for f in dataclasses.fields(cls):
        if not f.init:
            continue
        if f.default is not dataclasses.MISSING:
            d = f.default
        elif f.default_factory is not dataclasses.MISSING:
            d = f.default_factory()
        else:
            d = REQUIRED
        out[f.name] = (d, hints.get(f.name, Any))
    return out


def param_list(fields: Mapping[str, tuple[Any, Any]]) -> str:
    """``a (required), b, c``: the names of :func:`init_fields`, required ones marked."""
    return ", ".join(f"{k} (required)" if d is REQUIRED else k for k, (d, _) in fields.items())


def dataclass_table(
    cls: type, tbl: Mapping[str, Any], path: str, *, skip: tuple[str, ...] = ()
) -> tuple[dict[str, Any], dict[str, Any]]:
    """Check ``tbl`` against ``cls``'s fields: (constructor kwargs, resolved table).

    The resolved table holds the given values as given and every default as plain data
    (non-finite numbers kept: TOML has inf and nan).
    """
    fields = {k: v for k, v in init_fields(cls).items() if k not in skip}
    check_keys(tbl, list(fields), path)
    kwargs: dict[str, Any] = {}
    resolved: dict[str, Any] = {}
    for name, (default, hint) in fields.items():
        if name in tbl:
            kwargs[name] = coerce(tbl[name], hint, join(path, name))
            resolved[name] = tbl[name]
        elif default is REQUIRED:
            raise ValidationError(join(path, name), "required")
        else:
            kwargs[name] = default
            resolved[name] = plain(default, keep_nonfinite=True)
    return kwargs, resolved
