"""Plugin modules: modules whose import fills armbench's registries.

Two kinds, one mechanism (importing a module registers what it defines):

* **Upper-layer modules.** A lower layer never imports an upper one by name. The studies,
  for one, register their own reference kinds (:func:`armbench.io.references.
  register_reference`) when ``armbench.studies`` is imported; the package's composition
  root (``armbench/__init__``) lists that module here with :func:`add`, and a registry
  whose lookup misses a name calls :func:`load` and looks again. So loading a scenario file
  that uses only built-in names imports no study, and one that names a study's reference
  finds it.
* **Outside modules asked for by name**: a scenario file's top-level ``plugins = [...]``
  (:func:`use`) and the command line's ``--plugin MODULE`` (:func:`require`). Both import
  them; a module that cannot be imported is a one-line
  :class:`~armbench.util.errors.ValidationError` naming the key or option and the module.
  :func:`require` also remembers the module: :func:`required` lists them, and a batch
  sends that list to its worker processes, which import it before their first run (a
  spawned or remote worker starts without the parent's imports; a document's own
  ``plugins`` travel in the document).

Entry points (``importlib.metadata``) are the third way in and need nothing here: each
registry reads its own group (:mod:`armbench.util.registry`).
"""

from __future__ import annotations

import importlib
import re
from collections.abc import Iterable

from armbench.util.errors import ValidationError

__all__ = ["add", "import_module", "load", "pending", "require", "required", "use"]

_pending: list[str] = []
_required: list[str] = []

_MODULE = re.compile(r"[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)*")


def add(module: str) -> None:
    """Import ``module`` (a dotted name) at the next :func:`load`."""
    if module not in _pending:
        _pending.append(module)


def pending() -> tuple[str, ...]:
    """The modules not imported yet."""
    return tuple(_pending)


def load() -> None:
    """Import every pending plugin module (once each)."""
    while _pending:
        importlib.import_module(_pending.pop(0))


def import_module(name: object, field: str) -> str:
    """Import the outside module ``name`` (a dotted module name); return the name. Not a
    module name, or an import that fails (the module is missing, or raises while it is
    imported): a ValidationError at ``field`` in one line, ``field: cannot import plugin
    module 'x': ModuleNotFoundError: ...``."""
    if not (isinstance(name, str) and _MODULE.fullmatch(name)):
        raise ValidationError(
            field, f"must be a module name (dotted, as in `import a.b`), got {name!r}"
        )
    try:
        importlib.import_module(name)
    except Exception as exc:  # a plugin's own error, told in one line
        lines = str(exc).strip().splitlines()
        said = f": {lines[0]}" if lines else ""
        raise ValidationError(
            field, f"cannot import plugin module {name!r}: {type(exc).__name__}{said}"
        ) from exc
    return name


def use(modules: Iterable[object], field: str = "plugins") -> tuple[str, ...]:
    """Import each of ``modules`` in order (:func:`import_module`, the error at
    ``field[i]``); return their names."""
    return tuple(import_module(m, f"{field}[{i}]") for i, m in enumerate(modules))


def require(name: object, field: str = "--plugin") -> str:
    """Import ``name`` (:func:`import_module`) and remember it for this process's batch
    workers (:func:`required`)."""
    import_module(name, field)
    assert isinstance(name, str)
    if name not in _required:
        _required.append(name)
    return name


def required() -> tuple[str, ...]:
    """The modules :func:`require` imported in this process, in order."""
    return tuple(_required)
