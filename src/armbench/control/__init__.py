"""The controller library. Every controller is one module in this package.

``names()`` lists the registered controllers, ``get(name)`` returns the class,
``catalog()`` lists them with a one-line description without importing any, and
``describe(name)`` gives one's description and parameter table (type, unit, default).
A module registers its controller by subclassing ``Controller`` with a ``name``; the
registry imports every module of the package, so adding a controller is adding one file
(and, for a better listing, one entry in ``_catalog.py``: without it the description
comes from the class docstring).
"""

from __future__ import annotations

import dataclasses
import importlib
import inspect
import pkgutil
from typing import TYPE_CHECKING, Any

from armbench.control._catalog import CATALOG, COMMON
from armbench.util.errors import ValidationError
from armbench.util.text import plain, summary

if TYPE_CHECKING:
    from armbench.control.base import Controller, Measurement, Reference, SimContext

__all__ = [
    "Controller",
    "Measurement",
    "Reference",
    "SimContext",
    "catalog",
    "describe",
    "get",
    "names",
]

_loaded = False


def __getattr__(name: str) -> Any:
    # the interface types load with numpy on first use, so the catalog starts fast
    if name in ("Controller", "Measurement", "Reference", "SimContext"):
        from armbench.control import base

        return getattr(base, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


_NOT_LAWS = ("base", "rls")  # the interface and the estimator the adaptive laws share


def _modules() -> list[str]:
    """The modules that define controllers: every module of the package, and a
    subpackage's ``controller`` module (``fuzzy.controller``; its engine is no law)."""
    out = []
    for m in pkgutil.iter_modules(__path__):
        if m.name in _NOT_LAWS or m.name.startswith("_"):
            continue
        out.append(f"{m.name}.controller" if m.ispkg else m.name)
    return out


def _load_all() -> None:
    global _loaded
    if _loaded:
        return
    for mod in _modules():
        importlib.import_module(f"{__name__}.{mod}")
    _loaded = True


def _registry() -> dict[str, type[Controller]]:
    from armbench.control.base import Controller

    _load_all()
    out: dict[str, type[Controller]] = {}
    stack = list(Controller.__subclasses__())
    while stack:
        cls = stack.pop()
        stack.extend(cls.__subclasses__())
        if cls.name:
            out[cls.name] = cls
    return out


def names() -> list[str]:
    """Registered controller names, sorted."""
    return sorted(_registry())


def get(name: str) -> type[Controller]:
    """The controller class registered as ``name``."""
    reg = _registry()
    if name not in reg:
        raise ValidationError(
            "controller", f"unknown controller {name!r}; known: {', '.join(sorted(reg))}"
        )
    return reg[name]


def _outputs_text(outputs: tuple[str, ...]) -> str:
    return " or ".join(outputs)


def catalog() -> list[dict[str, Any]]:
    """Every controller as ``{name, class, module, output, summary}``, sorted by name.

    Read from the catalog (``_catalog.py``) without importing the controllers while every
    module of the package is catalogued; a module that is not gets imported and its
    controllers described from their docstrings."""
    known = {e.module for e in CATALOG.values()}
    if any(m not in known for m in _modules()):
        reg = _registry()
        return [_entry(n, reg[n]) for n in sorted(reg)]
    return [
        {
            "name": n,
            "class": e.cls,
            "module": f"{__name__}.{e.module}",
            "output": _outputs_text(e.outputs),
            "summary": e.summary,
        }
        for n, e in sorted(CATALOG.items())
    ]


def _entry(name: str, cls: type[Controller]) -> dict[str, Any]:
    e = CATALOG.get(name)
    return {
        "name": name,
        "class": cls.__name__,
        "module": cls.__module__,
        "output": _outputs_text(tuple(cls.outputs)),
        "summary": e.summary if e is not None else summary(cls.__doc__),
    }


def describe(name: str) -> dict[str, Any]:
    """Controller ``name`` as plain data: ``name``, ``class``, ``module``, ``output`` (what
    it can command), ``summary`` (one plain line), ``doc`` (the class docstring as plain
    text), ``module_doc`` (its module's: equations and sources) and ``parameters``, one
    ``{name, type, unit, default, required, description}`` per constructor field."""
    from armbench.util.schema import REQUIRED, hint_name, init_fields

    cls = get(name)
    e = CATALOG.get(name)
    params = []
    fields = init_fields(cls) if dataclasses.is_dataclass(cls) else {}
    for k, (default, hint) in fields.items():
        p = (e.params.get(k) if e is not None else None) or COMMON.get(k)
        params.append(
            {
                "name": k,
                "type": p.type if p is not None else hint_name(hint),
                "unit": p.unit if p is not None else "",
                "required": default is REQUIRED,
                "default": None if default is REQUIRED else default,
                "description": p.text if p is not None else "",
            }
        )
    mod = inspect.getmodule(cls)
    return {
        **_entry(name, cls),
        "doc": plain(inspect.cleandoc(cls.__doc__ or "")),
        "module_doc": plain(inspect.cleandoc(getattr(mod, "__doc__", "") or "")),
        "parameters": params,
    }
