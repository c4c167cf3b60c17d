"""The controller library. Every controller is one module in this package.

``names()`` lists the registered controllers, ``get(name)`` returns the class,
``catalog()`` lists them with a one-line description without importing any, and
``describe(name)`` gives one's description and parameter table (type, unit, default,
meaning), generated from its typed parameters (:mod:`armbench.control.params`). A module
registers its controller by subclassing ``Controller`` with a ``name``
(:class:`armbench.util.registry.Registry`, ``REGISTRY``), so adding a controller is adding
one file. The listing (name, module, class, outputs, summary) is cached, keyed on the
package's sources: the first listing after an install or an edit imports every law module
and writes it; later ones import none. A package outside armbench adds its controllers
through the entry-point group ``armbench.controllers``.
"""

from __future__ import annotations

import dataclasses
import inspect
import json
import os
import pkgutil
from typing import TYPE_CHECKING, Any, cast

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
    "parameters_markdown",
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


# The built-ins register lazily, from the listing cache (name -> module, class, outputs,
# summary), which the first listing builds by importing every law module of the package and
# keys on the package's sources (armbench.util.stamp): listing imports no controller
# afterwards. Without a cache the modules are imported before the first full listing or
# miss. Outside packages register through the entry-point group "armbench.controllers"
# (armbench.util.registry).
_LISTING: dict[str, dict[str, Any]] | None = None


def _listing_path() -> str:
    from armbench.util.stamp import cache_base, source_stamp

    return os.path.join(cache_base(), "listing", f"controllers-{source_stamp()}.json")


def _read_listing() -> dict[str, dict[str, Any]] | None:
    try:
        with open(_listing_path(), encoding="utf-8") as f:
            data = json.load(f)
    except (OSError, ValueError):
        return None
    ok = isinstance(data, dict) and all(
        isinstance(v, dict) and {"module", "class", "outputs", "summary"} <= set(v)
        for v in data.values()
    )
    return data if ok else None


def _builtin_listing() -> dict[str, dict[str, Any]]:
    """Every law of this package as ``name -> {module, class, outputs, summary}``: the
    cache, else built by importing the law modules (and written for the next process)."""
    global _LISTING
    if _LISTING is not None:
        return _LISTING
    data = _read_listing()
    if data is None:
        import importlib

        for mod in _modules():
            importlib.import_module(f"{__name__}.{mod}")
        data = {}
        for n in REGISTRY.known():
            cls = REGISTRY.get(n)
            if not cls.__module__.startswith(f"{__name__}."):
                continue  # a plugin's: listed from its class, never cached
            data[n] = {
                "module": cls.__module__,
                "class": cls.__name__,
                "outputs": list(cls.outputs),
                "summary": _summary_of(cls),
            }
        try:
            from armbench.util.atomic import atomic_write_text

            path = _listing_path()
            os.makedirs(os.path.dirname(path), exist_ok=True)
            atomic_write_text(path, json.dumps(data, indent=1, sort_keys=True))
        except OSError:  # a read-only home: the next process imports again
            pass
    _LISTING = data
    return data


def _summary_of(cls: Any) -> str:
    return str(cls.__dict__.get("summary") or "") or summary(cls.__doc__)


_cached = _read_listing()
if _cached is not None:
    _LISTING = _cached
    for _name, _e in _cached.items():
        REGISTRY.register_lazy(_name, f"{_e['module']}:{_e['class']}")
else:
    for _mod in _modules():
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
    """Every controller as ``{name, class, module, output, summary}``, sorted by name: the
    built-ins from the listing cache (no law imported once it is written), a plugin's law
    from its class (imported)."""
    listing = _builtin_listing()
    out = []
    for n in names():
        e = listing.get(n)
        if e is None:
            out.append(_entry(n, get(n)))  # a plugin's law: imported
        else:
            out.append(
                {
                    "name": n,
                    "class": e["class"],
                    "module": e["module"],
                    "output": _outputs_text(tuple(e["outputs"])),
                    "summary": e["summary"],
                }
            )
    return out


def _entry(name: str, cls: type[Controller]) -> dict[str, Any]:
    return {
        "name": name,
        "class": cls.__name__,
        "module": cls.__module__,
        "output": _outputs_text(tuple(cls.outputs)),
        "summary": _summary_of(cls),
    }


def describe(name: str) -> dict[str, Any]:
    """Controller ``name`` as plain data: ``name``, ``class``, ``module``, ``output`` (what
    it can command), ``summary`` (one plain line), ``doc`` (the class docstring as plain
    text), ``module_doc`` (its module's: equations and sources) and ``parameters``, one
    ``{name, type, unit, default, default_text, required, description}`` per constructor
    field (``default_text``: as a scenario file writes it)."""
    from armbench.control.params import default_text, specs, type_text
    from armbench.util.schema import REQUIRED, hint_name, init_fields

    cls = get(name)
    params = []
    fields = init_fields(cls) if dataclasses.is_dataclass(cls) else {}
    declared = specs(cls) if dataclasses.is_dataclass(cls) else {}
    for k, (default, hint) in fields.items():
        sp = declared.get(k)
        required = default is REQUIRED
        if required:
            shown = "the scenario's robot" if sp is not None and sp.kind == "model" else "required"
        else:
            shown = default_text(default)
        params.append(
            {
                "name": k,
                # a typed parameter's Spec is its one description; an undeclared field (a
                # law written without params.param) shows its annotation
                "type": type_text(sp) if sp is not None else hint_name(hint),
                "unit": sp.unit if sp is not None else "",
                "required": required,
                "default": None if required else default,
                "default_text": shown,
                "description": sp.text if sp is not None else "",
            }
        )
    mod = inspect.getmodule(cls)
    return {
        **_entry(name, cls),
        "doc": plain(inspect.cleandoc(cls.__doc__ or "")),
        "module_doc": plain(inspect.cleandoc(getattr(mod, "__doc__", "") or "")),
        "parameters": params,
    }


def parameters_markdown() -> str:
    """The parameter reference of every built-in law (docs/parameters.md), generated from
    the laws' typed fields."""
    out = [
        "# Controller parameters",
        "",
        "Generated from each law's typed fields (`armbench.control.params`) by",
        "`armbench controllers --markdown`; `armbench controllers NAME` prints the same for one",
        "law, with its equations and sources. A unit `u` is the command's: N m for torque",
        "output, V for voltage output.",
    ]
    for row in catalog():
        if not row["module"].startswith(f"{__name__}."):
            continue  # a plugin's law: documented by its package
        d = describe(row["name"])
        out += ["", f"## {d['name']}", "", f"`{d['module']}.{d['class']}`, output: {d['output']}. "
                f"{d['summary']}", "", "| parameter | type | unit | default | meaning |",
                "|---|---|---|---|---|"]  # fmt: skip
        for p in d["parameters"]:
            cells = [p["name"], p["type"], p["unit"], p["default_text"], p["description"]]
            out.append("| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |")
    return "\n".join(out) + "\n"
