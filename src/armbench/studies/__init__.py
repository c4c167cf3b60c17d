"""Reproducible studies: named comparisons of controllers on one arm and one test.

``names()`` lists them, ``run(name, **options)`` runs one and returns a
:class:`StudyResult` (per-controller :class:`~armbench.sim.result.Result` objects, a metrics
table, figures on request). Each study is one module of this package with a
``run(**options) -> StudyResult`` function; its docstring says what it reproduces. The
studies are one :class:`armbench.util.registry.Registry` (``REGISTRY``), the built-ins
registered lazily by module path; an outside package adds one with :func:`register`, called
from a module it names in the entry-point group ``armbench.studies``.

Importing this package registers the studies' own reference kinds for scenario files
(``study:scorbot``, ``study:planar-2link``: :mod:`armbench.io.references`); the scenario
loader finds them through :mod:`armbench.util.plugins` and imports no study by name.
"""

from __future__ import annotations

from typing import Any

from armbench.io.references import register_reference
from armbench.studies import scorbot_path  # noqa: F401  (registers the reference kind "study:scorbot")
from armbench.studies.base import StudyResult, error_metrics, metrics_table
from armbench.studies.planar2link_path import thesis_reference
from armbench.util.registry import Registry

__all__ = [
    "REGISTRY",
    "StudyResult",
    "register",
    "names",
    "describe",
    "summary",
    "run",
    "error_metrics",
    "metrics_table",
]

#: study name -> its module (``run(**options) -> StudyResult``, a docstring saying what it
#: reproduces): the built-ins lazily by module path, an outside package's through
#: :func:`register` from a module named by the entry-point group "armbench.studies"
REGISTRY: Registry[Any] = Registry("study", "armbench.studies")
for _name, _module in {
    "scorbot": "scorbot",
    "planar-2link": "planar2link",
    "textbook": "textbook",
    "stanford": "stanford",
    "force": "force",
}.items():
    REGISTRY.register_lazy(_name, f"{__name__}.{_module}")


def register(name: str, module: Any) -> None:
    """Make ``name`` a study: ``module`` (a module or its dotted path) has
    ``run(**options) -> StudyResult`` and a docstring saying what it reproduces. A name
    taken by another module is refused."""
    if isinstance(module, str):
        REGISTRY.register_lazy(name, module)
    else:
        REGISTRY.register(name, module)


register_reference(
    "study:planar-2link",
    thesis_reference,
    summary="the 2-link thesis reference: theta1 = sin t, theta2 = cos t",
)


def names() -> list[str]:
    """Names of the registered studies."""
    return REGISTRY.names()


def describe(name: str) -> str:
    """What study ``name`` reproduces: its module's docstring."""
    return REGISTRY.get(name).__doc__ or ""


def summary(name: str) -> str:
    """One plain line on what study ``name`` reproduces: the first sentence of its module
    docstring, without markup (:func:`armbench.util.text.summary`)."""
    from armbench.util.text import summary as one_line

    return one_line(describe(name))


def run(name: str, **options: Any) -> StudyResult:
    """Run study ``name`` (see :func:`names`) with its options."""
    return REGISTRY.get(name).run(**options)
