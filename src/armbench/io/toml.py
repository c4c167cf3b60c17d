"""Documents as TOML: read a ``.toml`` (or ``.json``) file to a dict, write a dict as TOML.

:func:`dumps` writes the plain data a document holds (tables, arrays of tables, inline
tables inside arrays, strings, booleans, integers, floats including inf and nan); None
values are left out, since TOML has no null and an absent key means "none".
"""

from __future__ import annotations

import json
import math
import os
import re
import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from armbench.util.atomic import atomic_write_text
from armbench.util.errors import ValidationError
from armbench.util.json import plain

__all__ = ["dumps", "read_document", "write_document"]


def read_document(path: str | os.PathLike[str], field: str | None = None) -> dict[str, Any]:
    """The top-level table of a ``.toml`` file (or of a ``.json`` file, by its suffix).

    Errors are :class:`~armbench.util.errors.ValidationError` on ``field``, what the file
    is to its reader (``scenario``; default: the file itself, so that an uncertainty
    file's error is not called a scenario's): a missing file, a folder, text that is not
    UTF-8, TOML or JSON syntax (with its line), or a top level that is not a table.
    """
    p = Path(path)
    where = str(p) if field is None else field

    def bad(what: str) -> ValidationError:  # the file named once, as field or in the text
        return ValidationError(where, what if field is None else f"{p.name} is {what}")

    if not p.exists():
        raise ValidationError(where, "no such file" if field is None else f"no such file: {p}")
    if not p.is_file():
        raise ValidationError(where, "not a file" if field is None else f"not a file: {p}")
    text = p.read_bytes()
    if p.suffix.lower() == ".json":
        try:
            doc = json.loads(text)
        except json.JSONDecodeError as e:
            raise bad(f"not valid JSON: {e}") from e
        except UnicodeDecodeError as e:
            raise bad(f"not UTF-8 text: {e}") from e
        except RecursionError:
            raise ValidationError(where, _too_deep(p.name)) from None
    else:
        try:
            doc = tomllib.loads(text.decode("utf-8"))
        except UnicodeDecodeError as e:
            raise bad(f"not UTF-8 text: {e}") from e
        except tomllib.TOMLDecodeError as e:
            raise bad(f"not valid TOML: {e}") from e
        except RecursionError:  # the parser recurses once per nested array or table
            raise ValidationError(where, _too_deep(p.name)) from None
    if not isinstance(doc, dict):
        lead = "" if field is None else f"{p.name} "
        raise ValidationError(where, f"{lead}must hold a table at the top level")
    check_depth(doc, p.name, where)
    return doc


# A scenario nests a few levels (controllers[0].gains.Kp[1]); far deeper nesting is a
# damaged or hostile file, which would otherwise exhaust the recursion of what copies,
# hashes and writes documents.
MAX_DEPTH = 32


def _too_deep(name: str, where: str = "") -> str:
    at = f" ({where})" if where else ""
    return f"{name} nests arrays and tables too deep{at}; at most {MAX_DEPTH} levels"


def check_depth(doc: Any, name: str = "the document", field: str = "scenario") -> None:
    """Refuse a document that nests arrays and tables more than :data:`MAX_DEPTH` levels
    deep, naming ``field`` and the key path where it does (walked without recursion)."""
    stack: list[tuple[Any, int, str]] = [(doc, 0, "")]
    while stack:
        obj, depth, where = stack.pop()
        if isinstance(obj, dict):
            items: Any = ((f"{where}.{k}" if where else str(k), v) for k, v in obj.items())
        elif isinstance(obj, list):
            items = ((f"{where}[{i}]", v) for i, v in enumerate(obj))
        else:
            continue
        if depth >= MAX_DEPTH:
            top = re.match(r"[^.\[]*", where)
            raise ValidationError(field, _too_deep(name, f"under {top and top.group(0)}"))
        stack.extend((v, depth + 1, w) for w, v in items)


# --------------------------------------------------------------------------- writing

_BARE = re.compile(r"^[A-Za-z0-9_-]+$")


def _key(k: str) -> str:
    return k if _BARE.match(k) else json.dumps(k)  # a JSON string is a TOML basic string


def _value(v: Any) -> str:
    if isinstance(v, np.ndarray | np.generic):
        v = v.tolist()
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_value(x) for x in v if x is not None) + "]"
    if isinstance(v, dict):
        items = [f"{_key(k)} = {_value(x)}" for k, x in v.items() if x is not None]
        return "{" + ", ".join(items) + "}"
    raise TypeError(f"cannot write {type(v).__name__} as TOML")


def _is_table_array(v: Any) -> bool:
    return isinstance(v, list) and bool(v) and all(isinstance(x, dict) for x in v)


def dumps(doc: Mapping[str, Any]) -> str:
    """The document as TOML text (None values are left out: absent means none). Numpy
    values are written as the numbers and lists they hold; any other object is a
    ``TypeError`` (nothing is silently turned into a string)."""
    lines: list[str] = []

    def emit(prefix: str, tbl: Mapping[str, Any]) -> None:
        for k, v in tbl.items():
            if v is None or isinstance(v, dict) or _is_table_array(v):
                continue
            lines.append(f"{_key(k)} = {_value(v)}")
        for k, v in tbl.items():
            full = f"{prefix}.{_key(k)}" if prefix else _key(k)
            if isinstance(v, dict):
                lines.extend(["", f"[{full}]"])
                emit(full, v)
            elif _is_table_array(v):
                for item in v:
                    lines.extend(["", f"[[{full}]]"])
                    emit(full, item)

    emit("", doc)
    return "\n".join(lines).lstrip("\n") + "\n"


def write_document(
    path: str | os.PathLike[str], doc: Mapping[str, Any], *, header: str = ""
) -> Path:
    """Write ``doc`` atomically as TOML, or as JSON for a ``.json`` path (there inf and nan
    are written as Python's ``Infinity``/``NaN``, which :func:`read_document` reads back).
    ``header`` (TOML only) is a comment line put first."""
    p = Path(path)
    if p.suffix.lower() == ".json":
        text = json.dumps(plain(doc, keep_nonfinite=True), indent=2, allow_nan=True) + "\n"
    else:
        text = f"# {header}\n" if header else ""
        text += dumps(doc)
    return atomic_write_text(p, text)
