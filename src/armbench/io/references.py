"""The ``[reference]`` kinds of scenario files: what ``kind`` may be and what keys it takes.

A kind is a callable that returns a :class:`~armbench.motion.trajectory.Trajectory`, and its keys
are that callable's parameters, read from its signature (nothing here repeats one):

* every trajectory class declared with a kind (``class Quintic(Trajectory,
  kind="quintic")``, see :func:`armbench.motion.trajectory.kinds`), with the class's
  ``file_keys``, ``file_defaults`` and ``cartesian`` markers;
* every function registered with :func:`register_reference`: a study's own reference,
  e.g. ``study:scorbot``, registered by ``armbench.studies.scorbot_path`` when that module
  is imported. Registered plugin modules (:mod:`armbench.util.plugins`) are imported the first
  time a kind is not found, so this module imports no study; so are an outside package's
  modules named by the entry-point groups ``armbench.trajectories`` (trajectory classes)
  and ``armbench.references`` (modules that call :func:`register_reference`).

Parameter types come from the annotations: ``float`` is a number, ``str`` a string, and
an unannotated or ``Any`` parameter a number or an array of numbers (a per-joint vector or
a matrix of points). A default of None means the key is optional and absent by default.
"""

from __future__ import annotations

import inspect
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

from armbench.motion import trajectory as tr
from armbench.util import plugins, schema
from armbench.util.registry import DuplicateNameError, Registry
from armbench.util.validate import choice

__all__ = ["REGISTRY", "ReferenceKind", "get", "kinds", "register_reference"]


@dataclass(frozen=True)
class ReferenceKind:
    """One ``[reference]`` kind: ``factory(**params)`` builds the trajectory.

    ``params`` maps each file key to (default or :data:`~armbench.util.schema.REQUIRED`,
    type hint); ``argument`` maps a file key to the factory's parameter where they differ;
    ``cartesian``: the trajectory is a point path that the scenario maps to joints through
    the robot's inverse kinematics.
    """

    kind: str
    factory: Callable[..., tr.Trajectory]
    params: Mapping[str, tuple[Any, Any]]
    summary: str = ""
    cartesian: bool = False
    argument: Mapping[str, str] = field(default_factory=dict)

    def check(self, key: str, value: Any, path: str) -> Any:
        """A file value for parameter ``key``, checked against its annotation."""
        hint = self.params[key][1]
        if hint is Any:
            return schema.numeric_array(value, path)
        return schema.coerce(value, hint, path)

    def build(self, values: Mapping[str, Any]) -> tr.Trajectory:
        """The trajectory for checked file values (every key of ``params``)."""
        return self.factory(**{self.argument.get(k, k): v for k, v in values.items()})


def _summary(obj: Any) -> str:
    for line in (inspect.getdoc(obj) or "").splitlines():
        if line.strip():
            return line.strip()
    return ""


def _signature_params(
    factory: Callable[..., Any],
    rename: Mapping[str, str],
    defaults: Mapping[str, Any],
    where: str,
) -> tuple[dict[str, tuple[Any, Any]], dict[str, str]]:
    """(file key -> (default, hint), file key -> argument) from ``factory``'s signature."""
    try:
        sig = inspect.signature(factory, eval_str=True)
    except NameError:  # an annotation that does not resolve: check no types
        sig = inspect.signature(factory)
    params: dict[str, tuple[Any, Any]] = {}
    argument: dict[str, str] = {}
    for name, p in sig.parameters.items():
        if p.kind in (p.VAR_POSITIONAL, p.VAR_KEYWORD, p.POSITIONAL_ONLY):
            raise TypeError(f"{where}: parameter {name!r} cannot be given by a file key")
        key = rename.get(name, name)
        if key == "kind":
            raise TypeError(f"{where}: parameter 'kind' needs a file key (file_keys)")
        if p.default is not p.empty:
            default = p.default
        else:
            default = defaults.get(name, schema.REQUIRED)
        hint = Any if p.annotation is p.empty else p.annotation
        params[key] = (default, hint)
        if key != name:
            argument[key] = name
    return params, argument


def _from_class(kind: str, cls: type[tr.Trajectory]) -> ReferenceKind:
    params, argument = _signature_params(
        cls, cls.file_keys, cls.file_defaults, f"{cls.__name__} (kind {kind!r})"
    )
    return ReferenceKind(
        kind=kind,
        factory=cls,
        params=params,
        summary=_summary(cls),
        cartesian=cls.cartesian,
        argument=argument,
    )


#: the registered kinds (:func:`register_reference`), beside the trajectory classes' own
#: (:data:`armbench.motion.trajectory.REGISTRY`); outside packages' modules are named by
#: the entry-point group "armbench.references"
REGISTRY: Registry[ReferenceKind] = Registry(
    "reference kind", "armbench.references", field="reference.kind"
)


def register_reference(
    kind: str,
    factory: Callable[..., tr.Trajectory],
    *,
    summary: str | None = None,
    cartesian: bool = False,
) -> ReferenceKind:
    """Make ``kind`` a ``[reference]`` kind: ``factory(**keys)`` returns the trajectory.

    The keys are ``factory``'s parameters, with their defaults and annotations. ``summary``
    defaults to the first line of its docstring. A kind already taken is a ``TypeError``
    (:class:`~armbench.util.registry.DuplicateNameError`; registering the same factory
    again, as a module reload does, is allowed).
    """
    params, argument = _signature_params(factory, {}, {}, f"reference kind {kind!r}")
    entry = ReferenceKind(
        kind=kind,
        factory=factory,
        params=params,
        summary=_summary(factory) if summary is None else summary,
        cartesian=cartesian,
        argument=argument,
    )
    if kind in tr.REGISTRY:
        raise DuplicateNameError(
            "kind", f"reference kind {kind!r} is already registered (a trajectory class's)"
        )
    return REGISTRY.register(kind, entry, field="kind", origin=factory)


def kinds() -> dict[str, ReferenceKind]:
    """Every kind: the trajectory classes' in definition order, then the registered ones
    (pending plugin modules and entry points are imported first, so the list is
    complete)."""
    plugins.load()
    out = {k: _from_class(k, c) for k, c in tr.kinds().items()}
    out.update(REGISTRY.items())
    return out


def get(kind: Any, path: str = "reference.kind") -> ReferenceKind:
    """The kind named ``kind``; an unknown one is a ValidationError at ``path`` that lists
    the known ones. A trajectory class's kind is found without importing any plugin."""
    if isinstance(kind, str):
        cls = tr.REGISTRY.find(kind) if kind not in REGISTRY else None
        if cls is not None:
            return _from_class(kind, cls)
        entry = REGISTRY.find(kind)
        if entry is not None:
            return entry
    known = kinds()
    choice(path, kind, tuple(known))
    return known[kind]
