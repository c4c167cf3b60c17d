"""One registry class (armbench.util.registry.Registry) for controllers, event kinds,
trajectory kinds, robots, studies and reference kinds: lazy entries imported on first use,
a miss that loads the upper-layer plugins and then the entry points, the unknown-name
error, duplicates refused; an outside package found through its entry points end to end
(a dist-info folder on the path, nothing installed); and no registry of another style left
in the package."""

from __future__ import annotations

import ast
import os
import subprocess
import sys
import textwrap
from pathlib import Path
from typing import Any

import pytest

import armbench
from armbench.util import plugins
from armbench.util import registry as reg
from armbench.util.errors import ValidationError
from armbench.util.registry import DuplicateNameError, Registry

SRC = Path(armbench.__file__).resolve().parents[1]
PKG = SRC / "armbench"


def _module(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, name: str, text: str) -> None:
    (tmp_path / f"{name}.py").write_text(textwrap.dedent(text))
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.delitem(sys.modules, name, raising=False)


# --------------------------------------------------------------------------- the class


def test_a_lazy_entry_is_imported_by_get_only(tmp_path, monkeypatch):
    _module(tmp_path, monkeypatch, "regtest_lazy", "VALUE = object()\n")
    r: Registry[Any] = Registry("thing", None)
    r.register_lazy("x", "regtest_lazy:VALUE")
    r.register_lazy("m", "regtest_lazy")
    assert r.names() == ["x", "m"] and "x" in r
    assert "regtest_lazy" not in sys.modules  # listing imports nothing
    assert r.target("x") == "regtest_lazy:VALUE"
    value = r.get("x")
    assert value is sys.modules["regtest_lazy"].VALUE and r.target("x") is None
    assert r.get("m") is sys.modules["regtest_lazy"]  # a module path: the module itself


def test_a_module_path_entry_is_what_its_import_registers(tmp_path, monkeypatch):
    r: Registry[Any] = Registry("thing", None)
    monkeypatch.setattr(reg, "_test_registry", r, raising=False)
    _module(
        tmp_path,
        monkeypatch,
        "regtest_self",
        """
        from armbench.util import registry

        class Thing:
            pass

        registry._test_registry.register("t", Thing)
        """,
    )
    r.register_lazy("t", "regtest_self")
    assert r.get("t") is sys.modules["regtest_self"].Thing


def test_a_miss_loads_the_plugins_then_the_entry_points_once(monkeypatch):
    calls: list[str] = []

    class EP:
        name, value = "fake", "fake_module"

        def load(self) -> None:
            calls.append("entry point")
            r.register("late", 2)

    monkeypatch.setattr(plugins, "load", lambda: calls.append("plugins"))
    monkeypatch.setattr(reg, "entry_point_modules", lambda group: [EP()])
    r: Registry[int] = Registry("thing", "armbench.things")
    r.register("a", 1)
    assert r.get("a") == 1 and calls == []  # a hit loads nothing
    assert r.get("late") == 2 and calls == ["plugins", "entry point"]
    with pytest.raises(ValidationError):
        r.get("nope")
    assert calls == ["plugins", "entry point", "plugins"]  # the entry points are read once


def test_a_plugin_that_registers_the_name_ends_the_search(monkeypatch):
    r: Registry[int] = Registry("thing", "armbench.things")
    monkeypatch.setattr(plugins, "load", lambda: r.register("upper", 3))
    monkeypatch.setattr(reg, "entry_point_modules", lambda group: pytest.fail("read"))
    assert r.get("upper") == 3


def test_an_unknown_name_names_the_kind_and_the_known_names(monkeypatch):
    monkeypatch.setattr(plugins, "load", lambda: None)
    r: Registry[int] = Registry("gadget", None, field="setup.gadget", sort=True)
    r.register("b", 1)
    r.register("a", 2)
    with pytest.raises(ValidationError) as e:
        r.get("zz")
    assert e.value.field == "setup.gadget"
    assert str(e.value) == "setup.gadget: unknown gadget 'zz'; known: a, b"
    with pytest.raises(ValidationError, match="^where: unknown gadget 'zz'"):
        r.get("zz", field="where")
    assert r.find("zz") is None
    with pytest.raises(ValidationError, match=r"unknown gadget \[1\]; known: a, b"):
        r.get([1])  # type: ignore[arg-type]
    r2: Registry[int] = Registry("robot", None, listed="built-in")
    r2.register("one", 1)
    with pytest.raises(ValidationError, match="unknown robot 'x'; built-in: one$"):
        r2.get("x")


def _f() -> None: ...


def test_a_taken_name_is_refused_and_a_reload_is_not(tmp_path, monkeypatch):
    r: Registry[Any] = Registry("thing", None, field="name")
    r.register("f", _f)
    r.register("f", _f)  # the same object again
    same_definition = type(_f)(_f.__code__, globals(), "_f")  # a reload's new function
    r.register("f", same_definition)
    assert r.get("f") is same_definition

    def other() -> None: ...

    with pytest.raises(DuplicateNameError) as e:
        r.register("f", other)
    assert isinstance(e.value, ValidationError) and isinstance(e.value, TypeError)
    assert e.value.field == "name" and f"already registered by {__name__}._f" in str(e.value)
    # a lazy entry: an object of its module takes it, any other is refused
    r.register_lazy("g", f"{__name__}:_f")
    r.register("g", other)  # of the lazy entry's module
    r.register_lazy("g2", f"{__name__}:_f")
    with pytest.raises(DuplicateNameError, match=f"already registered by {__name__}:_f"):
        r.register("g2", os.path.join)  # of another module
    r.register_lazy("h", "some.module")
    with pytest.raises(DuplicateNameError):
        r.register("h", _f)
    with pytest.raises(DuplicateNameError):
        r.register_lazy("f", "another.module:f")


def test_the_view_is_live_and_read_only():
    r: Registry[int] = Registry("thing", None, sort=True)
    v = r.view()
    r.register("b", 1)
    r.register("a", 2)
    assert list(v) == ["a", "b"] and dict(v) == {"a": 2, "b": 1} and len(v) == 2
    with pytest.raises(TypeError):
        v["c"] = 3  # type: ignore[index]
    with pytest.raises(KeyError):
        v["c"]


def test_a_broken_entry_point_warns_and_the_registry_works(monkeypatch):
    class Broken:
        name, value = "broken", "no_such_module"

        def load(self) -> None:
            raise ImportError("No module named 'no_such_module'")

    monkeypatch.setattr(reg, "entry_point_modules", lambda group: [Broken()])
    r: Registry[int] = Registry("thing", "armbench.things")
    r.register("a", 1)
    with pytest.warns(RuntimeWarning, match="broken = 'no_such_module'.*armbench.things"):
        assert r.names() == ["a"]


# --------------------------------------------------------------------------- the six


def test_every_registry_is_one_instance_of_the_class():
    import armbench.control as C
    import armbench.io.references as references
    import armbench.model.robots as robots
    import armbench.motion.trajectory as tr
    import armbench.sim.events as events
    import armbench.studies as studies

    modules = (C, references, robots, tr, events, studies)
    assert all(isinstance(m.REGISTRY, Registry) for m in modules)
    assert {m.REGISTRY.group: m.REGISTRY.kind for m in modules} == {
        "armbench.controllers": "controller",
        "armbench.events": "event kind",
        "armbench.trajectories": "trajectory kind",
        "armbench.robots": "robot",
        "armbench.studies": "study",
        "armbench.references": "reference kind",
    }
    assert events.EVENT_KINDS == events.kinds() and list(events.EVENT_KINDS) == sorted(
        events.EVENT_KINDS
    )


LISTING = """
import sys
import armbench.control as C, armbench.model.robots as R, armbench.studies as S
C.names(), C.catalog(), R.names(), R.catalog(), S.names()
print(sorted(m for m in sys.modules if m.startswith(("armbench.control.", "armbench.model.robots.",
      "armbench.studies.")) and m not in ("armbench.control._registry", "armbench.control.params",
      "armbench.studies.base", "armbench.studies.scorbot_path",
      "armbench.studies.planar2link_path")))
import importlib
before = C.names()
for m in C._modules():
    importlib.import_module("armbench.control." + m)
assert C.names() == before, set(C.names()) ^ set(before)  # the lazy listing is complete
print("ok")
"""


def _python(code: str, *path: Path, cache: Path | None = None) -> str:
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([*map(str, path), str(SRC)])}
    if cache is not None:
        env["XDG_CACHE_HOME"] = str(cache)
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=600, env=env
    )
    assert out.returncode == 0, out.stderr
    return out.stdout


def test_listing_imports_no_controller_arm_or_study_and_misses_none(tmp_path):
    # the first listing of an installation imports the law modules and caches what it read
    first = _python(LISTING, cache=tmp_path).split()
    assert first[-1] == "ok" and "'armbench.control.pd'," in first
    assert list((tmp_path / "armbench" / "listing").glob("controllers-*.json"))
    # every later one imports none, and still misses none
    assert _python(LISTING, cache=tmp_path).split() == ["[]", "ok"]


def test_a_controller_or_event_kind_or_trajectory_kind_name_is_taken_once():
    from dataclasses import dataclass
    from typing import ClassVar

    from armbench.control.base import Controller
    from armbench.motion.trajectory import Trajectory
    from armbench.sim.events import Event

    with pytest.raises(DuplicateNameError, match="name: controller 'pd' is already registered"):

        @dataclass(frozen=True, eq=False)
        class NotPD(Controller):
            name: ClassVar[str] = "pd"

    with pytest.raises(ValidationError, match="kind: event kind 'payload' is already"):

        @dataclass(frozen=True)
        class NotPayload(Event):
            kind: ClassVar[str] = "payload"

    with pytest.raises(TypeError, match="trajectory kind 'quintic' is already registered"):

        class NotQuintic(Trajectory, kind="quintic"):
            pass


# --------------------------------------------------------------------------- entry points

ENTRY_POINTS = """\
[armbench.controllers]
fake = fakeplugin_mod

[armbench.events]
fake = fakeplugin_mod

[armbench.trajectories]
fake = fakeplugin_mod

[armbench.robots]
fake = fakeplugin_arm

[armbench.studies]
fake = fakeplugin_study

[armbench.references]
fake = fakeplugin_ref
"""

PLUGIN_MOD = '''
"""Classes of an outside package: a controller, an event kind, a trajectory kind."""
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from armbench.control.base import Controller
from armbench.motion.trajectory import Constant
from armbench.sim.events import Event


@dataclass(frozen=True, eq=False)
class FakeLaw(Controller):
    """A law from outside armbench: u = -gain qd."""

    name: ClassVar[str] = "fake-law"
    gain: float = 1.0

    def step(self, state, t, y, r):
        return -self.gain * y.qd


@dataclass(frozen=True)
class Kick(Event):
    """A kick of nothing at t."""

    kind: ClassVar[str] = "fake_kick"

    def schedule(self, s):
        pass


class Level(Constant, kind="fake_level"):
    """A constant posture under another kind."""
'''

PLUGIN_ARM = '''
"""A one-link arm of an outside package."""
from armbench.model import robots


def build(**options):
    return robots.load("one-link", **options)


PLANT_PRESETS = {"stiff": lambda: {"integrator_substeps": 2}}
robots.register("fake-arm", __name__)
'''

PLUGIN_STUDY = '''
"""Study fake: a study of an outside package."""
import sys

import armbench.studies


def run(**options):
    return ("fake ran", options)


armbench.studies.register("fake-study", sys.modules[__name__])
'''

PLUGIN_REF = '''
from armbench.io.references import register_reference
from armbench.motion.trajectory import Constant


def hold(q0):
    """Hold q0."""
    return Constant(q0)


register_reference("fake:hold", hold)
'''

END_TO_END = """
import json, sys
from typer.testing import CliRunner

import armbench.control as C
import armbench.model.robots as R
import armbench.studies as S
from armbench.cli import app
from armbench.io import references, scenarios
from armbench.sim import events

mods = ("fakeplugin_mod", "fakeplugin_arm", "fakeplugin_study", "fakeplugin_ref")
assert not any(m in sys.modules for m in mods)
law = C.get("fake-law")  # a miss: plugins, then the entry points
assert law.__module__ == "fakeplugin_mod" and "fake-law" in C.names()
row = [x for x in C.catalog() if x["name"] == "fake-law"][0]
assert row["module"] == "fakeplugin_mod" and row["summary"].startswith("A law from outside")
rows = json.loads(CliRunner().invoke(app, ["controllers", "--json"]).stdout)
assert "fake-law" in [x["name"] for x in rows]
assert "gain" in [p["name"] for p in C.describe("fake-law")["parameters"]]

assert events.get("fake_kick").__name__ == "Kick" and "fake_kick" in events.EVENT_KINDS

assert "fake-arm" in R.names() and "fakeplugin_arm" in sys.modules
assert R.load("fake-arm").n == 1
row = [x for x in R.catalog() if x["name"] == "fake-arm"][0]
assert row["joints"] == "R" and row["n"] == 1
assert R.plant_preset("fake-arm/stiff") == {"integrator_substeps": 2}
assert "fake-arm/stiff" in R.plant_presets()

assert S.names()[-1] == "fake-study" and S.run("fake-study", x=1) == ("fake ran", {"x": 1})
assert S.summary("fake-study") == "Study fake: a study of an outside package."

doc = {
    "duration": 0.3,
    "robot": {"name": "fake-arm"},
    "reference": {"kind": "fake:hold", "q0": [0.2]},
    "events": [{"kind": "fake_kick", "t": 0.1}],
    "controllers": [{"name": "fake-law", "gains": {"gain": 2.0}}],
}
sc = scenarios.load_document(doc).scenarios[0]
assert type(sc.controller).__name__ == "FakeLaw" and sc.controller.gain == 2.0
assert type(sc.events[0]).__name__ == "Kick"
assert "fake_level" in references.kinds() and "fake:hold" in references.kinds()
doc["reference"] = {"kind": "fake_level", "q": [0.2]}
scenarios.load_document(doc)
print("ok")
"""


def _plugin(tmp_path: Path) -> Path:
    info = tmp_path / "fakeplugin-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: fakeplugin\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text(ENTRY_POINTS)
    for name, text in [
        ("fakeplugin_mod", PLUGIN_MOD),
        ("fakeplugin_arm", PLUGIN_ARM),
        ("fakeplugin_study", PLUGIN_STUDY),
        ("fakeplugin_ref", PLUGIN_REF),
    ]:
        (tmp_path / f"{name}.py").write_text(text)
    return tmp_path


def test_an_outside_package_is_found_through_its_entry_points(tmp_path):
    """A dist-info folder with entry points, on the path: its controller, event kind,
    trajectory kind, arm (with a plant preset), study and reference kind are found by name,
    listed, and usable in a scenario file."""
    assert _python(END_TO_END, _plugin(tmp_path)).strip() == "ok"


def test_the_entry_points_are_read_once_per_distribution(tmp_path, monkeypatch):
    """The fake distribution is one importlib.metadata sees (what the end-to-end test
    relies on), read through the registry's own reader; a second copy of it further down
    the path does not count twice."""
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    monkeypatch.syspath_prepend(str(_plugin(tmp_path / "b")))
    monkeypatch.syspath_prepend(str(_plugin(tmp_path / "a")))
    monkeypatch.setattr(reg, "_ENTRY_POINTS", None)
    eps = reg.entry_point_modules("armbench.controllers")
    assert [(e.name, e.value) for e in eps] == [("fake", "fakeplugin_mod")]
    assert [e.value for e in reg.entry_point_modules("armbench.robots")] == ["fakeplugin_arm"]
    assert reg.entry_point_modules("armbench.nothing") == []


# --------------------------------------------------------------------------- one style


def _module_level_dicts(tree: ast.Module) -> list[tuple[str, int]]:
    out = []
    for node in tree.body:
        if isinstance(node, ast.Assign):
            targets, value = node.targets, node.value
        elif isinstance(node, ast.AnnAssign) and node.value is not None:
            targets, value = [node.target], node.value
        else:
            continue
        is_dict = isinstance(value, ast.Dict | ast.DictComp) or (
            isinstance(value, ast.Call) and getattr(value.func, "id", "") == "dict"
        )
        for t in targets:
            if isinstance(t, ast.Name) and is_dict:
                out.append((t.id, node.lineno))
    return out


def test_no_registry_of_another_style_is_left():
    """No module-level dict named like a registry (``_REGISTRY``, ``REGISTRY``,
    ``*_KINDS``, ``_registered``), and every module-level ``names``, ``get`` or ``kinds``
    function of the registry modules reads a ``REGISTRY`` (a
    :class:`~armbench.util.registry.Registry`)."""
    bad, unregistered = [], []
    for path in sorted(PKG.rglob("*.py")):
        tree = ast.parse(path.read_text())
        rel = path.relative_to(PKG)
        for name, line in _module_level_dicts(tree):
            if name in ("_REGISTRY", "REGISTRY", "_registered") or name.endswith("_KINDS"):
                bad.append(f"{rel}:{line} {name}")
        for node in tree.body:
            if isinstance(node, ast.FunctionDef) and node.name in ("names", "get", "kinds"):
                used = {n.id for n in ast.walk(node) if isinstance(n, ast.Name)}
                if "REGISTRY" not in used:
                    unregistered.append(f"{rel}:{node.lineno} {node.name}()")
    assert bad == [], bad
    assert unregistered == [], unregistered
