"""One registry class for every named thing armbench looks up: controllers, event kinds,
trajectory kinds, robots, studies and reference kinds each keep one :class:`Registry`.

An entry is registered either eagerly, ``register(name, obj)`` (a controller class does it
when it is defined), or lazily by dotted path, ``register_lazy(name, "pkg.mod:attr")`` or
``register_lazy(name, "pkg.mod")``, so that listing the names imports nothing. A module
whose import registers entries whose names are not known beforehand (an uncatalogued
controller module) is named with :meth:`Registry.register_module`.

``get(name)`` imports a lazy entry on first use. On a miss it imports, once each and in this
order, the registry's pending modules, the upper-layer plugin modules
(:func:`armbench.util.plugins.load`) and the modules of the registry's entry-point group,
then looks again; a name still missing is a :class:`~armbench.util.errors.ValidationError`
that names the kind and lists the known names.

Entry points: a package outside armbench declares, in its ``pyproject.toml``::

    [project.entry-points."armbench.controllers"]
    mylaws = "mypackage.laws"

The value is a module. armbench imports it (``EntryPoint.load()``) the first time a lookup
misses or a full listing (:meth:`Registry.names`) is asked for, and importing it is what
registers: the module defines its classes or calls the register function as a built-in
module does. The entry point's own name is only a label. The groups are
``armbench.controllers``, ``armbench.events``, ``armbench.trajectories``,
``armbench.robots``, ``armbench.studies`` and ``armbench.references``.
"""

from __future__ import annotations

import importlib
import re
import types
import warnings
from collections.abc import Iterator, Mapping
from typing import Any, Generic, TypeVar

from armbench.util import plugins
from armbench.util.errors import ValidationError

__all__ = ["DuplicateNameError", "Registry", "entry_point_modules"]

T = TypeVar("T")


class DuplicateNameError(ValidationError, TypeError):
    """A name registered again for a different object. A ``ValidationError`` (``field``
    names what carries the name) and a ``TypeError``: it is raised by a definition (a class
    statement, a module's registration), not by data."""


class _Lazy:
    __slots__ = ("target",)

    def __init__(self, target: str):
        self.target = target

    @property
    def module(self) -> str:
        return self.target.partition(":")[0]


_ENTRY_POINTS: dict[str, list[Any]] | None = None


def entry_point_modules(group: str) -> list[Any]:
    """The installed entry points of ``group`` (``importlib.metadata``). Every armbench
    group is read in one scan of the installed distributions, once per process; only a
    distribution whose ``entry_points.txt`` names an ``armbench.`` group is parsed, and of
    two with one name the first on the path counts (as ``importlib.metadata`` does)."""
    global _ENTRY_POINTS
    if _ENTRY_POINTS is None:
        from importlib.metadata import distributions

        found: dict[str, list[Any]] = {}
        seen: set[str] = set()
        for dist in distributions():
            text = dist.read_text("entry_points.txt")
            if not text or "[armbench." not in text:
                continue
            name = re.sub(r"[-_.]+", "-", str(dist.metadata["Name"] or "")).lower()
            if name in seen:
                continue
            seen.add(name)
            for ep in dist.entry_points:
                if ep.group.startswith("armbench."):
                    found.setdefault(ep.group, []).append(ep)
        _ENTRY_POINTS = found
    return list(_ENTRY_POINTS.get(group, []))


def _origin(obj: Any) -> tuple[str | None, str | None]:
    """(module, qualified name) of a module, class or function: equal for the same
    definition run twice (a module reload); (None, None) for anything else."""
    if isinstance(obj, types.ModuleType):
        return obj.__name__, None
    qual = getattr(obj, "__qualname__", None)
    if not isinstance(qual, str):
        return None, None
    return getattr(obj, "__module__", None), qual


class Registry(Generic[T]):
    """Name -> object, registered eagerly or lazily (see the module docstring).

    kind: what an entry is, in messages ("controller", "event kind", ...); group: the
    entry-point group read on a miss (None: none); field: the error field of an unknown
    name (default: ``kind``); listed: the word before the known names in that error
    ("known"); sort: :meth:`names` sorted (else in registration order).
    """

    def __init__(
        self,
        kind: str,
        group: str | None,
        *,
        field: str | None = None,
        listed: str = "known",
        sort: bool = False,
    ):
        self.kind, self.group = kind, group
        self.field = kind if field is None else field
        self.listed, self.sort = listed, sort
        self._entries: dict[str, T | _Lazy] = {}
        self._origins: dict[str, tuple[str | None, str | None]] = {}
        self._modules: list[str] = []  # pending modules whose import registers entries
        self._entry_points_read = group is None

    # ------------------------------------------------------------------ registering
    def register(self, name: str, obj: T, *, field: str | None = None, origin: Any = None) -> T:
        """Register ``obj`` as ``name`` and return it. The same definition again (a module
        reload: same module and qualified name of ``origin``, the definition ``obj`` stands
        for, default ``obj`` itself) replaces it; a lazy entry is replaced by an object of
        its module (that module being imported); any other object under a taken name is a
        :class:`DuplicateNameError` at ``field`` (default: the registry's)."""
        new = _origin(obj if origin is None else origin)
        old = self._entries.get(name)
        if old is not None and old is not obj:
            if isinstance(old, _Lazy):
                same = new[0] == old.module
            else:
                same = new[0] is not None and new == self._origins.get(name)
            if not same:
                raise DuplicateNameError(
                    self.field if field is None else field,
                    f"{self.kind} {name!r} is already registered by {self._holder(name)}",
                )
        self._entries[name] = obj
        self._origins[name] = new
        return obj

    def register_lazy(self, name: str, target: str) -> None:
        """Register ``name`` as ``"pkg.mod:attr"`` (the attribute) or ``"pkg.mod"`` (what
        importing the module registers as ``name``, else the module itself), imported by
        the first :meth:`get`. A name already taken is refused as by :meth:`register`."""
        old = self._entries.get(name)
        if old is None or (isinstance(old, _Lazy) and old.target == target):
            self._entries[name] = _Lazy(target)
        elif isinstance(old, _Lazy) or self._origins[name][0] != target.partition(":")[0]:
            raise DuplicateNameError(
                self.field, f"{self.kind} {name!r} is already registered by {self._holder(name)}"
            )
        # else: already imported from that module, and registered by it

    def register_module(self, module: str) -> None:
        """Import ``module`` (a dotted path) before the next full listing or on the next
        miss: its import registers entries whose names are not known beforehand."""
        if module not in self._modules:
            self._modules.append(module)

    def _holder(self, name: str) -> str:
        """What holds ``name``, in words: a dotted path, else the object's repr."""
        e = self._entries[name]
        if isinstance(e, _Lazy):
            return e.target
        mod, qual = self._origins.get(name, (None, None))
        if mod is None:
            return repr(e)
        return mod if qual is None else f"{mod}.{qual}"

    # ------------------------------------------------------------------ looking up
    def __contains__(self, name: object) -> bool:
        """Registered now, eagerly or lazily (imports nothing, loads no plugin)."""
        return name in self._entries

    def find(self, name: str) -> T | None:
        """The object registered as ``name``, or None; a miss loads the pending modules,
        the plugins and the entry points first (a name that is no string is None)."""
        if not isinstance(name, str):
            return None
        if name not in self._entries:
            self._load_pending()
            if name not in self._entries:
                plugins.load()
            if name not in self._entries:
                self._load_entry_points()
        if name not in self._entries:
            return None
        return self._resolve(name)

    def get(self, name: str, *, field: str | None = None) -> T:
        """The object registered as ``name``; unknown: a ValidationError at ``field``
        (default: the registry's) listing the known names."""
        obj = self.find(name)
        if obj is None:
            raise ValidationError(
                self.field if field is None else field,
                f"unknown {self.kind} {name!r}; {self.listed}: {', '.join(self.names())}",
            )
        return obj

    def names(self) -> list[str]:
        """Every registered name (pending modules and entry points loaded first; lazy
        entries are not imported), sorted or in registration order."""
        self._load_pending()
        self._load_entry_points()
        return self.known()

    def known(self) -> list[str]:
        """The names registered now, loading nothing."""
        out = list(self._entries)
        return sorted(out) if self.sort else out

    def items(self) -> dict[str, T]:
        """Every entry, name -> object, in the order of :meth:`names` (imports every lazy
        entry)."""
        return {n: self._resolve(n) for n in self.names()}

    def target(self, name: str) -> str | None:
        """The dotted path of a lazy entry not imported yet (None otherwise)."""
        e = self._entries.get(name)
        return e.target if isinstance(e, _Lazy) else None

    def view(self) -> Mapping[str, T]:
        """A read-only live mapping over the registered entries (:meth:`known`); reading
        a lazy one imports it."""
        return _View(self)

    # ------------------------------------------------------------------ loading
    def _resolve(self, name: str) -> T:
        e = self._entries[name]
        if not isinstance(e, _Lazy):
            return e
        mod, _, attr = e.target.partition(":")
        module = importlib.import_module(mod)
        now = self._entries.get(name)
        if now is not None and not isinstance(now, _Lazy):
            return now  # the import registered it
        obj: Any = getattr(module, attr) if attr else module
        self._entries[name] = obj
        self._origins[name] = _origin(obj)
        return obj

    def _load_pending(self) -> None:
        while self._modules:
            importlib.import_module(self._modules.pop(0))

    def _load_entry_points(self) -> None:
        if self._entry_points_read:
            return
        self._entry_points_read = True  # first: a plugin's import may list this registry
        assert self.group is not None
        for ep in entry_point_modules(self.group):
            try:
                ep.load()
            except Exception as exc:  # a broken plugin must not break armbench
                warnings.warn(
                    f"armbench plugin {ep.name} = {ep.value!r} (entry point group "
                    f"{self.group}) failed to load: {type(exc).__name__}: {exc}",
                    RuntimeWarning,
                    stacklevel=3,
                )


class _View(Mapping[str, T]):
    """Read-only live mapping over a :class:`Registry`."""

    def __init__(self, registry: Registry[T]):
        self._registry = registry

    def __getitem__(self, name: str) -> T:
        if name not in self._registry:
            raise KeyError(name)
        obj = self._registry.find(name)
        assert obj is not None
        return obj

    def __iter__(self) -> Iterator[str]:
        return iter(self._registry.known())

    def __len__(self) -> int:
        return len(self._registry.known())

    def __repr__(self) -> str:
        return f"<{self._registry.kind} registry: {', '.join(self._registry.known())}>"
