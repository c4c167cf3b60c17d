"""The controller library. Every controller is one module in this package.

``names()`` lists the registered controllers, ``get(name)`` returns the class.
A module registers its controller by subclassing ``Controller`` with a ``name``; the
registry imports every module of the package, so adding a controller is adding one file.
"""

from __future__ import annotations

import importlib
import pkgutil

from ..errors import ValidationError
from .base import Controller, Measurement, Reference, SimContext

__all__ = ["Controller", "Measurement", "Reference", "SimContext", "names", "get"]

_loaded = False


def _load_all() -> None:
    global _loaded
    if _loaded:
        return
    for mod in pkgutil.iter_modules(__path__):
        if mod.name != "base" and not mod.name.startswith("_"):
            importlib.import_module(f"{__name__}.{mod.name}")
    _loaded = True


def _registry() -> dict[str, type[Controller]]:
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
