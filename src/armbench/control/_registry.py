"""The controller registry, in a module of its own: :class:`armbench.control.base.Controller`
registers every subclass that names itself here, and the package's listing
(:mod:`armbench.control`) reads it without importing the controllers."""

from __future__ import annotations

from typing import Any

from armbench.util.registry import Registry

#: controller name -> class (built-ins lazily, by module; :mod:`armbench.control`)
REGISTRY: Registry[Any] = Registry("controller", "armbench.controllers", sort=True)
