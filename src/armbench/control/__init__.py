"""The controller library. Every controller is one module in this package.

``names()`` lists the registered controllers, ``get(name)`` returns the class,
``catalog()`` lists them with a one-line description without importing any, and
``describe(name)`` gives one's description and parameter table (type, unit, default).
A module registers its controller by subclassing ``Controller`` with a ``name``
(:class:`armbench.util.registry.Registry`, ``REGISTRY``); the catalogued built-ins are
registered lazily by module and class, and a module of the package missing from the
catalog is imported before the first full listing, so adding a controller is adding one
file (and, for a better listing, one entry in ``_catalog.py``: without it the
description comes from the class docstring). A package outside armbench adds its
controllers through the entry-point group ``armbench.controllers``.
"""

from __future__ import annotations

import dataclasses
import inspect
import pkgutil
from typing import TYPE_CHECKING, Any, cast

from armbench.control._catalog import CATALOG, COMMON
from armbench.control._registry import REGISTRY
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


def __getattr__(name: str) -> Any:
    # the interface types load with numpy on first use, so the catalog starts fast
    if name in ("Controller", "Measurement", "Reference", "SimContext"):
        from armbench.control import base

        return getattr(base, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


_NOT_LAWS = (
    "base",
    "kernel",
    "params",
    "rls",
)  # the interfaces, the estimator of the adaptive laws


def _modules() -> list[str]:
    """The modules that define controllers: every module of the package, and a
    subpackage's ``controller`` module (``fuzzy.controller``; its engine is no law)."""
    out = []
    for m in pkgutil.iter_modules(__path__):
        if m.name in _NOT_LAWS or m.name.startswith("_"):
            continue
        out.append(f"{m.name}.controller" if m.ispkg else m.name)
    return out


# The built-ins register lazily: a catalogued controller by its module and class (nothing
# imported until get), a module missing from the catalog by its import (before the first
# full listing). Outside packages register through the entry-point group
# "armbench.controllers" (armbench.util.registry).
for _name, _e in CATALOG.items():
    REGISTRY.register_lazy(_name, f"{__name__}.{_e.module}:{_e.cls}")
for _mod in sorted(set(_modules()) - {e.module for e in CATALOG.values()}):
    REGISTRY.register_module(f"{__name__}.{_mod}")


def names() -> list[str]:
    """Registered controller names, sorted."""
    return REGISTRY.names()


def get(name: str) -> type[Controller]:
    """The controller class registered as ``name``."""
    return cast("type[Controller]", REGISTRY.get(name))


def _outputs_text(outputs: tuple[str, ...]) -> str:
    return " or ".join(outputs)


def catalog() -> list[dict[str, Any]]:
    """Every controller as ``{name, class, module, output, summary}``, sorted by name.

    A catalogued controller is read from the catalog (``_catalog.py``) without importing
    it; any other (a module missing from the catalog, a class defined
    outside the package, an entry-point plugin) is imported and described from its class
    and docstring."""
    out = []
    for n in names():
        e = CATALOG.get(n)
        if e is None:
            out.append(_entry(n, get(n)))  # not catalogued: imported
        else:
            out.append(
                {
                    "name": n,
                    "class": e.cls,
                    "module": f"{__name__}.{e.module}",
                    "output": _outputs_text(e.outputs),
                    "summary": e.summary,
                }
            )
    return out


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
    from armbench.control.params import specs, type_text
    from armbench.util.schema import REQUIRED, hint_name, init_fields

    cls = get(name)
    e = CATALOG.get(name)
    params = []
    fields = init_fields(cls) if dataclasses.is_dataclass(cls) else {}
    declared = specs(cls) if dataclasses.is_dataclass(cls) else {}
    for k, (default, hint) in fields.items():
        sp = declared.get(k)
        if sp is not None:  # a typed parameter: its Spec is the one description
            params.append(
                {
                    "name": k,
                    "type": type_text(sp),
                    "unit": sp.unit,
                    "required": default is REQUIRED,
                    "default": None if default is REQUIRED else default,
                    "description": sp.text,
                }
            )
            continue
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
