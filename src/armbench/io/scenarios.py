"""Scenario documents: a run described in TOML, validated and built into Scenarios.

A scenario document names the arm, the plant and sensor options, the reference, the events
and one or more controllers; each controller gives one :class:`armbench.Scenario`. The
schema is documented in ``docs/scenario-files.md``; in short::

    plugins = ["mypkg.laws"]          # optional: outside modules to import first
    name = "pd-one-link"              # optional: name, description, seed, Ts, q0, qd0
    duration = 2.0                    # [s]; default: the reference's duration if finite

    [robot]
    name = "one-link"                 # a built-in arm, or urdf = "arm.urdf" (+ [[robot.actuators]])

    [reference]
    kind = "quintic"                  # armbench.io.references.kinds()
    q0 = [0.0]
    qf = [0.5]
    T = 1.0

    [[events]]
    kind = "torque_step"              # armbench.sim.events.kinds()
    t = 1.5
    joint = 0
    torque = 1.0

    [[controllers]]
    name = "pd"                       # armbench.control.get(name)
    label = "PD"
    [controllers.gains]               # the controller class's fields (or plain keys)
    Kp = 100.0
    Kd = 20.0

Reading a file executes no code of its own: TOML is data. The one import it can cause is
the top-level ``plugins``, a list of installed modules named like ``import`` names
(:func:`armbench.util.plugins.use`), imported before the rest is read so that the
document can name the controllers, arms, events and reference kinds they register. Every
value is checked against the field it feeds (:mod:`armbench.util.schema` over the
dataclass fields of the controller, sensor, plant and event classes, and the reference
kinds' signatures), unknown keys are errors that list the allowed ones (a controller
parameter's old name, in the class's ``renamed``, says the new one:
``controllers[0].gains.Kpf: renamed Kp_f in armbench 0.3``), and errors name the key path
(``controllers[2].gains.Kp: must be positive, got -3``).

:func:`resolve` returns the document with every default filled in; writing it with
:func:`write_resolved` and loading it again gives the same scenarios.
"""

from __future__ import annotations

import dataclasses
import math
import os
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from armbench.control import Controller
from armbench.control import get as get_controller
from armbench.control import names as controller_names
from armbench.control.params import specs as param_specs
from armbench.io import references
from armbench.io.toml import read_document, write_document
from armbench.model.actuators import Actuator, DCMotor
from armbench.model.robot import Robot
from armbench.motion import trajectory as tr
from armbench.sim.environment import Environment
from armbench.sim.events import Event, ParameterChange
from armbench.sim.events import kinds as _event_kinds
from armbench.sim.force_sensor import ForceSensor
from armbench.sim.loop import drive_for
from armbench.sim.plant import PlantModel, PlantOptions
from armbench.sim.sensors import Sensors
from armbench.sim.simulate import Scenario, check_memory, simulate
from armbench.util import plugins as _plugins
from armbench.util.errors import ArmbenchError, UnreachableError, ValidationError
from armbench.util.json import plain
from armbench.util.schema import (
    REQUIRED,
    boolean,
    check_keys,
    coerce,
    dataclass_table,
    drop_none,
    finite,
    init_fields,
    integer,
    join,
    must_be,
    number,
    numeric_array,
    param_list,
    positive_time,
    reprefix,
    string,
    table,
)
from armbench.util.validate import choice

__all__ = [
    "IK_PARAMS",
    "ScenarioSet",
    "event_kinds",
    "load_document",
    "load_file",
    "load_scenarios",
    "read_document",
    "resolve",
    "simulate_all",
    "write_resolved",
]

_TOP_KEYS = (
    "name",
    "description",
    "duration",
    "Ts",
    "seed",
    "q0",
    "qd0",
    "robot",
    "plant",
    "sensors",
    "reference",
    "events",
    "controllers",
    "environment",
    "force_sensor",
    "plugins",
)
_PERTURBATION_KEYS = ("mass", "inertia", "com", "friction")


def _is_controller_hint(h: Any) -> bool:
    return isinstance(h, type) and issubclass(h, Controller)


# --------------------------------------------------------------------------- robot


def _robot(tbl: Any, base_dir: Path) -> tuple[Robot, Robot, dict[str, Any]]:
    """(plant robot, nominal robot for controller models, resolved [robot] table)."""
    from armbench.model import robots

    if tbl is None:
        raise ValidationError(
            "robot", "required: [robot] with name = one of " + ", ".join(robots.names())
        )
    tbl = table(tbl, "robot")
    if "name" in tbl and "urdf" in tbl:
        raise ValidationError(
            "robot", "give either name (a built-in arm) or urdf (a file), not both"
        )
    res: dict[str, Any] = {}
    if "urdf" in tbl:
        check_keys(
            tbl,
            ["urdf", "tool_frame", "fixed_joints", "gravity", "actuators", "perturbation"],
            "robot",
        )
        p = Path(string(tbl["urdf"], "robot.urdf", "a path to a URDF file"))
        if not p.is_absolute():
            p = base_dir / p
        res["urdf"] = str(p.resolve())
        tool = tbl.get("tool_frame")
        if tool is not None:
            res["tool_frame"] = string(tool, "robot.tool_frame")
        fixed = tbl.get("fixed_joints", [])
        if not (isinstance(fixed, list) and all(isinstance(j, str) for j in fixed)):
            raise must_be("robot.fixed_joints", "an array of joint names", fixed)
        res["fixed_joints"] = list(fixed)
        # absent: the file's own (armbench:gravity), else (0, 0, -9.81)
        gravity = tbl.get("gravity")
        if gravity is not None:
            numeric_array(gravity, "robot.gravity")
            if not (isinstance(gravity, list) and len(gravity) == 3):
                raise must_be("robot.gravity", "an array of 3 numbers [m/s^2]", gravity)
            gravity = [float(g) for g in gravity]
        acts = None  # absent: the file's own (armbench:rotor and armbench:motor), if any
        if "actuators" in tbl:
            acts, res["actuators"] = _actuators(tbl["actuators"])
        try:
            robot = robots.from_urdf(
                res["urdf"],
                actuators=acts,
                tool_frame=tool,
                gravity=gravity,
                fixed_joints=res["fixed_joints"],
            )
        except ValidationError as e:
            reprefix(e, "robot", lambda h: "robot.urdf" if h == "urdf" else None)
        res["gravity"] = robot.gravity_acc.tolist()
    else:
        check_keys(tbl, ["name", "perturbation"], "robot")
        if "name" not in tbl:
            raise ValidationError(
                "robot.name", "required (or robot.urdf); built-in: " + ", ".join(robots.names())
            )
        name = string(tbl["name"], "robot.name")
        if name not in robots.names():
            raise ValidationError(
                "robot.name", f"unknown robot {name!r}; built-in: {', '.join(robots.names())}"
            )
        robot = robots.load(name)
        res["name"] = name
    factors, res["perturbation"] = _perturbation(
        tbl.get("perturbation"), "robot.perturbation", robot.n
    )
    plant = robot.perturbed(**factors) if factors else robot
    return plant, robot, res


def _perturbation(v: Any, path: str, n: int) -> tuple[dict[str, Any], dict[str, Any]]:
    """Scale factors for Robot.perturbed: (kwargs, or {} when all are 1; resolved table)."""
    tbl = {} if v is None else table(v, path)
    check_keys(tbl, _PERTURBATION_KEYS, path)
    resolved: dict[str, Any] = {}
    for k in _PERTURBATION_KEYS:
        x = tbl.get(k, 1.0)
        numeric_array(x, join(path, k))
        arr = np.atleast_1d(np.asarray(x, dtype=float))
        if arr.ndim != 1 or arr.size not in (1, n):
            raise ValidationError(
                join(path, k), f"must be a number or {n} numbers (one per link), got {x!r}"
            )
        if not np.all(np.isfinite(arr)):
            raise ValidationError(join(path, k), f"scale factors must be finite, got {x!r}")
        if k != "com" and np.any(arr <= 0):
            raise ValidationError(join(path, k), f"scale factors must be positive, got {x!r}")
        resolved[k] = x
    kwargs = {k: v for k, v in resolved.items() if np.any(np.asarray(v, float) != 1.0)}
    return kwargs, resolved


def _actuators(v: Any) -> tuple[list[Actuator], list[dict[str, Any]]]:
    if not isinstance(v, list):
        raise must_be("robot.actuators", "an array of tables ([[robot.actuators]])", v)
    acts, resolved = [], []
    for i, a in enumerate(v):
        path = f"robot.actuators[{i}]"
        a = table(a, path)
        if "motor" not in a:
            raise ValidationError(f"{path}.motor", "required: a table of DCMotor fields")
        mkw, mres = _fields(DCMotor, table(a["motor"], f"{path}.motor"), f"{path}.motor")
        rest = {k: x for k, x in a.items() if k != "motor"}
        akw, ares = _fields(Actuator, rest, path, skip=("motor",))
        try:
            motor = DCMotor(**mkw)
        except ValidationError as e:
            reprefix(e, f"{path}.motor", lambda h, p=path: f"{p}.motor" if h == "motor" else None)
        try:
            acts.append(Actuator(motor=motor, **akw))
        except ValidationError as e:
            reprefix(e, path, lambda h, p=path: p if h == "actuator" else None)
        resolved.append({**ares, "motor": mres})
    return acts, resolved


# --------------------------------------------------------------------------- reference

# The scenario's own keys for a Cartesian path's IK (trajectory.to_joint_trajectory's dt,
# max_step and q0, and the robot's IK branch), added to every Cartesian kind's keys.
IK_PARAMS: dict[str, Any] = {"ik_dt": 0.01, "branch": "up", "max_step": 0.5, "ik_guess": None}


def _check_ik(k: str, x: Any, path: str) -> Any:
    if k == "branch":
        return choice(path, string(x, path), ("up", "down"))
    if k == "ik_guess":
        return numeric_array(x, path)
    return number(x, path)


def _reference(v: Any, plant: Robot, nominal: Robot) -> tuple[tr.Trajectory, dict[str, Any]]:
    if v is None:
        raise ValidationError("reference", "required: [reference] with kind = ...")
    tbl = table(v, "reference")
    if "kind" not in tbl:
        known = ", ".join(references.kinds())
        raise ValidationError("reference.kind", f"required; allowed: {known}")
    ref = references.get(tbl["kind"], "reference.kind")
    ik_keys = IK_PARAMS if ref.cartesian else {}
    check_keys(tbl, ["kind", *ref.params, *ik_keys], "reference")
    params: dict[str, Any] = {}
    ik: dict[str, Any] = {}
    resolved: dict[str, Any] = {"kind": ref.kind}
    for k, default in [*((k, d) for k, (d, _) in ref.params.items()), *ik_keys.items()]:
        path = f"reference.{k}"
        if k in tbl:
            x = tbl[k]
            checked = _check_ik(k, x, path) if k in ik_keys else ref.check(k, x, path)
        elif default is REQUIRED:
            raise ValidationError(path, f"required for kind = {ref.kind!r}")
        else:
            x = checked = default
        (ik if k in ik_keys else params)[k] = checked
        if x is not None:
            resolved[k] = plain(x, keep_nonfinite=True)
    try:
        traj = ref.build(params)
    except ValidationError as e:
        file_key = {arg: key for key, arg in ref.argument.items()}
        reprefix(e, "reference", lambda h: f"reference.{file_key.get(h, h)}" if h else None)
    if ref.cartesian:
        try:
            traj = _through_ik(traj, nominal, ik)
        except UnreachableError as e:
            raise ValidationError("reference", f"unreachable Cartesian path: {e}") from e
        except ValidationError as e:
            field = getattr(e, "field", "")
            text = str(e)[len(field) + 2 :] if field else str(e)
            where = {"dt": "reference.ik_dt", "max_step": "reference.max_step"}
            raise ValidationError(where.get(field, "reference"), text) from e
    if traj.n != plant.n:
        raise ValidationError(
            "reference", f"has {traj.n} joints, the robot {plant.name} has {plant.n}"
        )
    return traj, resolved


def _through_ik(cart: tr.Trajectory, robot: Robot, ik: dict[str, Any]) -> tr.Trajectory:
    branch = ik["branch"]

    def solve(p: np.ndarray, q_guess: np.ndarray | None) -> np.ndarray:
        try:
            return robot.ik(p, q0=q_guess, branch=branch)
        except (ValueError, RuntimeError) as e:
            if isinstance(e, ArmbenchError) and not isinstance(e, ValidationError):
                raise
            raise UnreachableError(str(e)) from e

    guess = ik.get("ik_guess")
    if guess is not None and len(np.atleast_1d(guess)) != robot.n:
        raise ValidationError("ik_guess", f"must have {robot.n} entries, got {guess!r}")
    return tr.to_joint_trajectory(
        cart, solve, dt=float(ik["ik_dt"]), q0=guess, max_step=float(ik["max_step"])
    )


# --------------------------------------------------------------------------- events


def _contact(doc: Mapping[str, Any]) -> tuple[Environment | None, ForceSensor, dict[str, Any]]:
    """The ``[environment]`` table (an :class:`~armbench.sim.environment.Environment`: point,
    normal, ke, be, mu, v_s, present) and the ``[force_sensor]`` table (noise, tau,
    resolution), with their resolved tables (only those the file gives)."""
    resolved: dict[str, Any] = {}
    environment = None
    fs_kw: dict[str, Any] = {}
    try:
        if doc.get("environment") is not None:
            env_kw, resolved["environment"] = _fields(
                Environment, table(doc["environment"], "environment"), "environment",
                skip=("name",),
            )  # fmt: skip
            environment = Environment(**env_kw)
        if doc.get("force_sensor") is not None or environment is not None:
            fs_kw, res_fs = _fields(
                ForceSensor, table(doc.get("force_sensor", {}), "force_sensor"), "force_sensor"
            )
            if doc.get("force_sensor") is not None:
                resolved["force_sensor"] = res_fs
        return environment, ForceSensor(**fs_kw), resolved
    except ValidationError as e:
        reprefix(e, "", lambda h: None)


def event_kinds() -> dict[str, type[Event]]:
    """TOML ``kind`` -> event class: :func:`armbench.sim.events.kinds`, each class's own
    ``kind`` (outside packages' too). A new event type needs nothing here: its fields are
    checked as any dataclass's (``ParameterChange`` alone is special: the file gives scale
    factors)."""
    return _event_kinds()


def _events(v: Any, plant: Robot) -> tuple[tuple[Event, ...], list[dict[str, Any]]]:
    if v is None:
        return (), []
    if not isinstance(v, list):
        raise must_be("events", "an array of tables ([[events]])", v)
    kinds = event_kinds()
    out: list[Event] = []
    resolved: list[dict[str, Any]] = []
    current = plant
    for i, e in enumerate(v):
        path = f"events[{i}]"
        e = table(e, path)
        if "kind" not in e:
            raise ValidationError(f"{path}.kind", f"required; allowed: {', '.join(kinds)}")
        kind = choice(f"{path}.kind", e["kind"], tuple(kinds))
        cls = kinds[kind]
        body = {k: x for k, x in e.items() if k != "kind"}
        if issubclass(cls, ParameterChange):
            # the file gives scale factors; the event holds the changed plant itself
            check_keys(body, ["t", "perturbation"], path)
            if "t" not in body:
                raise ValidationError(f"{path}.t", "required")
            t = number(body["t"], f"{path}.t", "a time in seconds")
            factors, pres = _perturbation(body.get("perturbation"), f"{path}.perturbation", plant.n)
            current = current.perturbed(**factors, name=f"{plant.name} (changed at {t:g} s)")
            out.append(cls(t=t, robot=current))
            resolved.append({"kind": kind, "t": body["t"], "perturbation": pres})
            continue
        kwargs, res = _fields(cls, body, path)
        for k, x in body.items():
            finite(x, join(path, k))
        try:
            ev = cls(**kwargs)
            ev.check(plant.n, math.inf, path)
            apply = getattr(ev, "apply", None)
            if callable(apply):  # a plant change (payload...): its arm is built here, once
                apply(plant)
        except ValidationError as err:
            # the event's own fields, or those of what it builds (payload.com -> .com)
            known = {"payload": path, "robot": path, "events": "events"}
            reprefix(err, path, known.get)
        out.append(ev)
        resolved.append({"kind": kind, **res})
    return tuple(out), resolved


# --------------------------------------------------------------------------- controllers


def _controller(
    tbl: Any, path: str, nominal: Robot, loop_Ts: float | None, *, top: bool
) -> tuple[Controller, dict[str, Any]]:
    tbl = table(tbl, path)
    if "name" not in tbl:
        raise ValidationError(f"{path}.name", f"required; known: {', '.join(controller_names())}")
    name = string(tbl["name"], f"{path}.name")
    if name not in controller_names():
        raise ValidationError(
            f"{path}.name", f"unknown controller {name!r}; known: {', '.join(controller_names())}"
        )
    cls = get_controller(name)
    if not dataclasses.is_dataclass(cls):
        raise ValidationError(f"{path}.name", f"{cls.__name__} is not a dataclass controller")
    fields = init_fields(cls)
    declared = param_specs(cls)  # the law's typed parameters (armbench.control.params)
    # the model a law carries is a declared field kind ("model"); undeclared: its name
    model_keys = [k for k, sp in declared.items() if sp.kind == "model" and k in fields]
    has_model = bool(model_keys) or ("model" in fields and "model" not in declared)
    mkey = model_keys[0] if model_keys else "model"  # the file's key is `model` for every law
    nested = [
        k
        for k, (_, h) in fields.items()
        if (declared[k].kind == "controller" if k in declared else _is_controller_hint(h))
    ]
    params = [k for k in fields if not (has_model and k == mkey) and k not in nested]
    reserved = [*(("name", "label") if top else ("name",)), "gains"]
    if has_model:
        reserved += ["model", "model_perturbation"]
    gains = table(tbl.get("gains", {}), f"{path}.gains")
    renamed = getattr(cls, "renamed", None) or {}  # a parameter's old name: say the new one
    for where_, keys in ((f"{path}.gains", gains), (path, tbl)):
        for k in keys:
            if k in renamed and k not in params:
                raise ValidationError(f"{where_}.{k}", renamed[k])
    check_keys(tbl, [*reserved, *nested, *params], path)

    check_keys(gains, params, f"{path}.gains")
    where: dict[str, str] = {}
    given: dict[str, Any] = {}
    for k in params:
        if k in gains and k in tbl:
            raise ValidationError(f"{path}.{k}", f"given twice: also as {path}.gains.{k}")
        if k in gains:
            given[k], where[k] = gains[k], f"{path}.gains.{k}"
        elif k in tbl:
            given[k], where[k] = tbl[k], f"{path}.{k}"

    kwargs: dict[str, Any] = {}
    res_gains: dict[str, Any] = {}
    for k in params:
        default, hint = fields[k]
        if k in given:
            sp = declared.get(k)
            if sp is not None:  # the constructor validates it by its Spec, naming the key
                kwargs[k] = given[k]
            else:
                kwargs[k] = coerce(given[k], hint, where[k])
                _untyped_numbers(given[k], default, hint, where[k])
            res_gains[k] = given[k]
        elif k == "Ts" and loop_Ts is not None:
            kwargs[k] = res_gains[k] = loop_Ts
        elif default is REQUIRED:
            raise ValidationError(
                f"{path}.gains.{k}",
                f"required by {name}; its parameters: {param_list(fields)}",
            )
        else:
            kwargs[k] = default
            res_gains[k] = plain(default, keep_nonfinite=True)
        where.setdefault(k, f"{path}.gains.{k}")

    resolved: dict[str, Any] = {"name": name}
    if top:
        resolved["label"] = string(tbl.get("label", name), f"{path}.label")
    if has_model:
        use = boolean(tbl.get("model", True), f"{path}.model")
        factors, pres = _perturbation(
            tbl.get("model_perturbation"), f"{path}.model_perturbation", nominal.n
        )
        if not use and "model_perturbation" in tbl:
            raise ValidationError(f"{path}.model_perturbation", "needs model = true")
        resolved["model"] = use
        if use:
            resolved["model_perturbation"] = pres
            kwargs[mkey] = nominal.perturbed(**factors) if factors else nominal
        elif fields[mkey][0] is REQUIRED:
            raise ValidationError(f"{path}.model", f"{name} needs a model: set model = true")
        else:
            kwargs[mkey] = fields[mkey][0]
    for k in nested:
        if k not in tbl:
            raise ValidationError(f"{path}.{k}", f"required by {name}: a controller table")
        inner, res_inner = _controller(tbl[k], f"{path}.{k}", nominal, loop_Ts, top=False)
        kwargs[k] = inner
        resolved[k] = res_inner
    resolved["gains"] = res_gains

    def known(head: str) -> str | None:
        if head in where:
            return where[head]
        if head in ("model", *nested):
            return f"{path}.{head}"
        return None

    try:
        ctrl = cls(**kwargs)
        ctrl.check(nominal.n)  # per-joint lengths against the arm, before any run
    except ValidationError as e:
        reprefix(e, path, known)
    except (TypeError, ValueError) as e:
        # a value the constructor could not read: name its key where one holds text
        bad = next((k for k in given if _holds_text(given[k])), None)
        if bad is not None:
            raise must_be(where[bad], "a number or an array of numbers", given[bad]) from e
        raise ValidationError(f"{path}.gains", f"invalid parameters for {name}: {e}") from e
    return ctrl, resolved


def _untyped_numbers(v: Any, default: Any, hint: Any, path: str) -> None:
    """A field without a type whose default says it holds numbers (an array-like gain, a
    contact point) holds numbers: ``"100"`` or ``true`` is refused there, not read as 100
    or 1 by the constructor's ``np.asarray(..., float)``."""
    if hint is Any and _numeric(default):
        numeric_array(v, path)


def _fields(
    cls: type, tbl: Mapping[str, Any], path: str, *, skip: tuple[str, ...] = ()
) -> tuple[dict[str, Any], dict[str, Any]]:
    """:func:`armbench.util.schema.dataclass_table`, and each untyped field given holds
    numbers where its default does (:func:`_untyped_numbers`)."""
    kwargs, resolved = dataclass_table(cls, tbl, path, skip=skip)
    for k, (default, hint) in init_fields(cls).items():
        if k in tbl and k not in skip:
            _untyped_numbers(tbl[k], default, hint, join(path, k))
    return kwargs, resolved


def _numeric(default: Any) -> bool:
    """A field whose default (or absence of one) says it holds numbers."""
    if default is REQUIRED or isinstance(default, np.ndarray):
        return True
    if isinstance(default, list | tuple):
        return all(_numeric(x) and x is not REQUIRED for x in default)
    return isinstance(default, int | float) and not isinstance(default, bool)


def _holds_text(v: Any) -> bool:
    return isinstance(v, list) and any(isinstance(x, str) or _holds_text(x) for x in v)


# --------------------------------------------------------------------------- the document


@dataclass(frozen=True)
class ScenarioSet:
    """A loaded scenario file: one Scenario per controller, with its label.

    ``doc`` is the resolved document (every default filled in); ``warnings`` lists what an
    override changed (e.g. events dropped by a shorter duration).
    """

    name: str
    description: str
    labels: tuple[str, ...]
    scenarios: tuple[Scenario, ...]
    doc: dict[str, Any]
    source: str = ""
    warnings: tuple[str, ...] = ()

    def items(self) -> list[tuple[str, Scenario]]:
        return list(zip(self.labels, self.scenarios, strict=True))

    def __len__(self) -> int:
        return len(self.scenarios)


def _plugin_modules(v: Any) -> list[str]:
    """The top-level ``plugins``: outside modules imported before anything else of the
    document is read (:func:`armbench.util.plugins.use`), so that it can name what they
    register; an unimportable one is an error at ``plugins[i]`` naming the module."""
    if v is None:
        return []
    if not isinstance(v, list):
        raise must_be("plugins", 'an array of module names (plugins = ["mypkg.laws"])', v)
    return list(_plugins.use(v, "plugins"))


def load_document(
    doc: Mapping[str, Any],
    *,
    base_dir: str | os.PathLike[str] = ".",
    source: str = "",
    duration: float | None = None,
) -> ScenarioSet:
    """Validate a scenario document (a dict as read from TOML) and build its scenarios.

    ``duration`` overrides the file's; events after the shortened end are then dropped and
    listed in ``warnings``.
    """
    doc = drop_none(dict(table(doc, "scenario")))  # JSON null = absent, as in TOML
    check_keys(doc, _TOP_KEYS, "")
    # first: the rest of the document may name the plugins' controllers, arms, events...
    plugin_modules = _plugin_modules(doc.get("plugins"))
    warnings: list[str] = []
    if duration is not None:
        duration = positive_time(duration, "duration")
        doc["duration"] = duration
        evs = doc.get("events")
        if isinstance(evs, list):
            keep = []
            for i, e in enumerate(evs):
                t = e.get("t") if isinstance(e, dict) else None
                if isinstance(t, int | float) and not isinstance(t, bool) and t > duration:
                    warnings.append(
                        f"events[{i}] ({e.get('kind', '?')} at t = {t:g} s) dropped: after "
                        f"the shortened end ({duration:g} s)"
                    )
                else:
                    keep.append(e)
            doc["events"] = keep

    name = string(doc.get("name", ""), "name")
    description = string(doc.get("description", ""), "description")
    what = "an integer >= 0 (the sensor-noise seed)"
    seed = integer(doc.get("seed", 0), "seed", what)
    if seed < 0:  # numpy's generators take none: refused here, not when the run starts
        raise ValidationError("seed", f"must be {what}, got {seed}")
    Ts = doc.get("Ts")
    Ts = None if Ts is None else positive_time(Ts, "Ts")

    plant_robot, nominal, res_robot = _robot(doc.get("robot"), Path(base_dir))
    plant_kw, res_plant = _fields(PlantOptions, table(doc.get("plant", {}), "plant"), "plant")
    sens_kw, res_sens = _fields(Sensors, table(doc.get("sensors", {}), "sensors"), "sensors")
    try:
        plant_opts = PlantOptions(**plant_kw)
        sensors = Sensors(**sens_kw)
    except ValidationError as e:
        reprefix(e, "", lambda h: None)
    from armbench.model.robots import check_preset

    check_preset(plant_opts.preset, nominal)  # the arm as named, before any perturbation
    if "sensors" not in doc:  # the arm's own sensing (encoders only on the SCORBOT, PUMA 560)
        sensors = Sensors.for_arm(plant_robot)
        res_sens = {k: getattr(sensors, k) for k in res_sens}
    reference, res_ref = _reference(doc.get("reference"), plant_robot, nominal)
    events, res_events = _events(doc.get("events"), plant_robot)
    environment, force_sensor, res_contact = _contact(doc)

    if "duration" in doc:
        dur = positive_time(doc["duration"], "duration")
    elif math.isfinite(reference.duration) and reference.duration > 0:
        dur = float(reference.duration)
    else:
        raise ValidationError(
            "duration", "required: the reference has no finite end (give the run time in s)"
        )
    q0 = doc.get("q0")
    qd0 = doc.get("qd0")
    for k, v in (("q0", q0), ("qd0", qd0)):
        if v is not None:
            numeric_array(v, k)
            if not (isinstance(v, list) and len(v) == plant_robot.n):
                raise ValidationError(k, f"must be {plant_robot.n} numbers, got {v!r}")

    ctrls = doc.get("controllers")
    if not isinstance(ctrls, list) or not ctrls:
        raise ValidationError(
            "controllers",
            "required: at least one [[controllers]] table; known: " + ", ".join(controller_names()),
        )
    built: list[tuple[str, Controller]] = []
    res_ctrls: list[dict[str, Any]] = []
    seen: dict[str, int] = {}
    for i, c in enumerate(ctrls):
        ctrl, res = _controller(c, f"controllers[{i}]", nominal, Ts, top=True)
        label = res["label"]
        if label in seen:
            raise ValidationError(
                f"controllers[{i}].label",
                f"duplicate label {label!r} (also controllers[{seen[label]}]); give each "
                "controller its own label",
            )
        seen[label] = i
        built.append((label, ctrl))
        res_ctrls.append(res)

    loop_Ts = Ts if Ts is not None else min(c.Ts for _, c in built)
    scenarios = []
    for i, (_, ctrl) in enumerate(built):
        try:
            sc = Scenario(
                robot=plant_robot,
                controller=ctrl,
                reference=reference,
                duration=dur,
                Ts=loop_Ts,
                plant=plant_opts,
                sensors=sensors,
                events=events,
                q0=None if q0 is None else np.array(q0, float),
                qd0=None if qd0 is None else np.array(qd0, float),
                seed=seed,
                name=name,
                environment=environment,
                force_sensor=force_sensor,
            )
            check_memory(sc)  # a run too large for the machine is refused here, by size
            # the plant's per-joint settings (stribeck, drivetrain) against this arm and
            # drive: a batch refused once here, not by each of its runs
            PlantModel.build(sc.robot, drive_for(ctrl, sc.robot), plant_opts, loop_Ts)
            scenarios.append(sc)
        except ValidationError as e:
            ctrl_path = f"controllers[{i}]"
            reprefix(
                e,
                "",
                lambda h, p=ctrl_path: (
                    p
                    if h == "controller"
                    else ("events" if h == "events" else h if h in _TOP_KEYS else None)
                ),
            )

    resolved: dict[str, Any] = {"plugins": plugin_modules} if plugin_modules else {}
    resolved.update({
        "name": name,
        "description": description,
        "duration": dur,
        "Ts": loop_Ts,
        "seed": seed,
    })  # fmt: skip
    if q0 is not None:
        resolved["q0"] = q0
    if qd0 is not None:
        resolved["qd0"] = qd0
    resolved.update(
        robot=res_robot,
        plant=res_plant,
        sensors=res_sens,
        reference=res_ref,
        events=res_events,
        controllers=res_ctrls,
        **res_contact,
    )
    return ScenarioSet(
        name=name,
        description=description,
        labels=tuple(label for label, _ in built),
        scenarios=tuple(scenarios),
        doc=resolved,
        source=source,
        warnings=tuple(warnings),
    )


def load_file(path: str | os.PathLike[str], *, duration: float | None = None) -> ScenarioSet:
    """Read, validate and build a scenario file (see :func:`load_document`)."""
    p = Path(path)
    doc = read_document(p, "scenario")
    return load_document(doc, base_dir=p.resolve().parent, source=str(p), duration=duration)


def load_scenarios(
    path: str | os.PathLike[str], *, duration: float | None = None
) -> list[Scenario]:
    """One :class:`~armbench.Scenario` per ``[[controllers]]`` entry of the file."""
    return list(load_file(path, duration=duration).scenarios)


def simulate_all(
    sset: ScenarioSet, *, progress: Callable[[str], Callable[[float], Any]] | None = None
) -> dict[str, Any]:
    """Simulate every scenario of a set: label -> Result, in the file's order.

    ``progress(label)`` may return a callback ``f(fraction)`` for that run (closed with its
    ``close()`` method, if it has one, when the run ends). A failing run is reported with
    its controller's key path and label.
    """
    out: dict[str, Any] = {}
    for i, (label, sc) in enumerate(sset.items()):
        cb = progress(label) if progress is not None else None
        try:
            out[label] = simulate(sc, progress=cb)
        except ArmbenchError as e:
            raise ArmbenchError(f"controllers[{i}] ({label}): {e}") from e
        finally:
            close = getattr(cb, "close", None)
            if callable(close):
                close()
    return out


def resolve(path: str | os.PathLike[str], *, duration: float | None = None) -> dict[str, Any]:
    """The file's document with every default filled in (absent keys mean "none")."""
    return load_file(path, duration=duration).doc


def write_resolved(path: str | os.PathLike[str], doc: Mapping[str, Any]) -> Path:
    """Write a resolved document as TOML (or JSON for a ``.json`` path), atomically."""
    return write_document(
        path, doc, header="armbench scenario, every default filled in (absent keys mean none)"
    )
