"""Scenario files: a run described in TOML, validated before anything is simulated.

A scenario file names the arm, the plant and sensor options, the reference, the events and
one or more controllers; each controller gives one :class:`armbench.Scenario`. The schema
is documented in ``docs/scenario-files.md``; in short::

    name = "pd-one-link"              # optional: name, description, seed, Ts, q0, qd0
    duration = 2.0                    # [s]; default: the reference's duration if finite

    [robot]
    name = "one-link"                 # a built-in arm, or urdf = "arm.urdf" (+ [[robot.actuators]])

    [reference]
    kind = "quintic"                  # see REFERENCE_KINDS
    q0 = [0.0]
    qf = [0.5]
    T = 1.0

    [[events]]
    kind = "torque_step"              # torque_step, torque_pulse, payload, power_failure, ...
    t = 1.5
    joint = 0
    torque = 1.0

    [[controllers]]
    name = "pd"                       # armbench.controllers.get(name)
    label = "PD"
    [controllers.gains]               # the controller class's fields (or plain keys)
    Kp = 100.0
    Kv = 20.0

Reading a file never executes code: TOML is data, every value is checked against the field
it feeds (the dataclass fields of the controller, sensor, plant and event classes), unknown
keys are errors that list the allowed ones, and errors name the key path
(``controllers[2].gains.Kp: must be positive, got -3``).

:func:`resolve` returns the document with every default filled in; writing it with
:func:`dumps_toml` and loading it again gives the same scenarios.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import re
import tomllib
import types
import typing
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from . import trajectory as tr
from .actuators import Actuator, DCMotor
from .controllers import Controller
from .controllers import get as get_controller
from .controllers import names as controller_names
from .errors import ArmbenchError, UnreachableError, ValidationError
from .events import Event, ParameterChange, Payload, PowerFailure, TorquePulse, TorqueStep
from .plant import PlantOptions
from .robot import Robot
from .sensors import Sensors
from .simulation import Scenario

__all__ = [
    "EVENT_KINDS",
    "REFERENCE_KINDS",
    "ScenarioSet",
    "dumps_toml",
    "load_document",
    "load_file",
    "load_scenarios",
    "read_document",
    "resolve",
    "simulate_all",
    "write_resolved",
]

_REQUIRED = object()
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
)
_PERTURBATION_KEYS = ("mass", "inertia", "com", "friction")
_CONTROLLER_RESERVED = ("name", "label", "model", "model_perturbation", "gains")


# --------------------------------------------------------------------------- value checks


def _toml_type(v: Any) -> str:
    if isinstance(v, bool):
        return "a boolean"
    if isinstance(v, int):
        return "an integer"
    if isinstance(v, float):
        return "a float"
    if isinstance(v, str):
        return "a string"
    if isinstance(v, list):
        return "an array"
    if isinstance(v, dict):
        return "a table"
    return type(v).__name__


def _bad(path: str, what: str, v: Any) -> ValidationError:
    return ValidationError(path, f"must be {what}, got {v!r} ({_toml_type(v)})")


def _number(v: Any, path: str, what: str = "a number") -> float:
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise _bad(path, what, v)
    return float(v)


def _integer(v: Any, path: str, what: str = "an integer") -> int:
    if isinstance(v, bool) or not isinstance(v, int):
        raise _bad(path, what, v)
    return int(v)


def _string(v: Any, path: str, what: str = "a string") -> str:
    if not isinstance(v, str):
        raise _bad(path, what, v)
    return v


def _boolean(v: Any, path: str) -> bool:
    if not isinstance(v, bool):
        raise _bad(path, "true or false", v)
    return v


def _table(v: Any, path: str) -> dict[str, Any]:
    if not isinstance(v, dict):
        raise _bad(path, "a table", v)
    return v


def _numeric_array(v: Any, path: str) -> Any:
    """A number or a (nested) array of numbers, as given."""

    def ok(x: Any) -> bool:
        if isinstance(x, list):
            return all(ok(y) for y in x)
        return isinstance(x, int | float) and not isinstance(x, bool)

    if not ok(v):
        raise _bad(path, "a number or an array of numbers", v)
    return v


def _choice(v: Any, path: str, allowed: tuple[str, ...]) -> str:
    if v not in allowed:
        raise ValidationError(path, f"must be one of {', '.join(map(repr, allowed))}, got {v!r}")
    return v


def _positive_time(v: Any, path: str) -> float:
    x = _number(v, path, "a positive time in seconds")
    if not (math.isfinite(x) and x > 0):
        raise ValidationError(path, f"must be a positive time in seconds, got {v!r}")
    return x


def _check_keys(tbl: Mapping[str, Any], allowed: tuple[str, ...] | list[str], path: str) -> None:
    for k in tbl:
        if k not in allowed:
            where = f"{path}.{k}" if path else k
            raise ValidationError(where, f"unknown key; allowed here: {', '.join(allowed)}")


def _join(path: str, key: str) -> str:
    return f"{path}.{key}" if path else key


def _reprefix(
    e: ValidationError, prefix: str, known: Callable[[str], str | None]
) -> typing.NoReturn:
    """Re-raise ``e`` (raised by a library constructor with a local field name) with the
    file's key path in front: ``known(head)`` maps the field's first segment to its path."""
    msg = str(e)
    field = getattr(e, "field", "")
    text = msg[len(field) + 2 :] if field and msg.startswith(field + ": ") else msg
    head = re.split(r"[.\[]", field, maxsplit=1)[0] if field else ""
    base = known(head) if head else None
    if base is not None:
        path = base + field[len(head) :]
    elif field:
        path = _join(prefix, field)
    else:
        path = prefix
    raise ValidationError(path, text) from e


# --------------------------------------------------------------------------- type hints


def _hints(cls: type) -> dict[str, Any]:
    try:
        return typing.get_type_hints(cls)
    except Exception:  # an unresolvable forward reference: fall back to no checking
        return {}


def _is_controller_hint(h: Any) -> bool:
    return isinstance(h, type) and issubclass(h, Controller)


def _hint_name(h: Any) -> str:
    if h is Any or h is None:
        return "any"
    origin = typing.get_origin(h)
    if origin is typing.Literal:
        return " | ".join(repr(a) for a in typing.get_args(h))
    if origin in (typing.Union, types.UnionType):
        return " | ".join(_hint_name(a) for a in typing.get_args(h))
    if h is type(None):
        return "None"
    if isinstance(h, type) and not typing.get_args(h):
        return h.__name__
    return re.sub(r"\b(typing|collections\.abc)\.", "", str(h)).replace("NoneType", "None")


def _coerce(v: Any, h: Any, path: str) -> Any:
    """Check a TOML value against a field's type hint; return the value to pass on."""
    if h is Any or h is None:
        return v
    origin = typing.get_origin(h)
    if origin is typing.Literal:
        return _choice(v, path, typing.get_args(h))
    if origin in (typing.Union, types.UnionType):
        members = [a for a in typing.get_args(h) if a is not type(None)]
        for a in members:
            try:
                return _coerce(v, a, path)
            except ValidationError:
                pass
        raise _bad(path, " or ".join(_describe(a) for a in members), v)
    if h is bool:
        return _boolean(v, path)
    if h is int:
        return _integer(v, path)
    if h is float:
        return _number(v, path)
    if h is str:
        return _string(v, path)
    if origin is tuple or h is tuple:
        if not isinstance(v, list):
            raise _bad(path, "an array", v)
        args = typing.get_args(h)
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_coerce(x, args[0], f"{path}[{i}]") for i, x in enumerate(v))
        if args and len(args) != len(v):
            raise ValidationError(path, f"must have {len(args)} entries, got {len(v)}")
        if args:
            return tuple(
                _coerce(x, a, f"{path}[{i}]") for i, (x, a) in enumerate(zip(v, args, strict=True))
            )
        return tuple(v)
    if origin in (dict, Mapping) or h in (dict, Mapping):
        return _table(v, path)
    return v


def _describe(h: Any) -> str:
    return {
        bool: "true or false",
        int: "an integer",
        float: "a number",
        str: "a string",
    }.get(h, _hint_name(h))


def _fields(cls: type) -> dict[str, tuple[Any, Any]]:
    """name -> (default or _REQUIRED, type hint) for a dataclass (init fields only)."""
    hints = _hints(cls)
    out: dict[str, tuple[Any, Any]] = {}
    for f in dataclasses.fields(cls):
        if not f.init:
            continue
        if f.default is not dataclasses.MISSING:
            d = f.default
        elif f.default_factory is not dataclasses.MISSING:
            d = f.default_factory()
        else:
            d = _REQUIRED
        out[f.name] = (d, hints.get(f.name, Any))
    return out


def _plain(v: Any) -> Any:
    """A default value as TOML-able plain data (tuples and arrays to lists)."""
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, np.generic):
        return v.item()
    if isinstance(v, tuple | list):
        return [_plain(x) for x in v]
    if isinstance(v, dict):
        return {k: _plain(x) for k, x in v.items()}
    return v


def _dataclass_table(
    cls: type, tbl: Mapping[str, Any], path: str, *, skip: tuple[str, ...] = ()
) -> tuple[dict[str, Any], dict[str, Any]]:
    """Check ``tbl`` against ``cls``'s fields: (constructor kwargs, resolved table)."""
    fields = {k: v for k, v in _fields(cls).items() if k not in skip}
    _check_keys(tbl, list(fields), path)
    kwargs: dict[str, Any] = {}
    resolved: dict[str, Any] = {}
    for name, (default, hint) in fields.items():
        if name in tbl:
            kwargs[name] = _coerce(tbl[name], hint, _join(path, name))
            resolved[name] = tbl[name]
        elif default is _REQUIRED:
            raise ValidationError(_join(path, name), "required")
        else:
            kwargs[name] = default
            resolved[name] = _plain(default)
    return kwargs, resolved


# --------------------------------------------------------------------------- robot


def _robot(tbl: Any, base_dir: Path) -> tuple[Robot, Robot, dict[str, Any]]:
    """(plant robot, nominal robot for controller models, resolved [robot] table)."""
    from . import robots

    if tbl is None:
        raise ValidationError(
            "robot", "required: [robot] with name = one of " + ", ".join(robots.names())
        )
    tbl = _table(tbl, "robot")
    if "name" in tbl and "urdf" in tbl:
        raise ValidationError(
            "robot", "give either name (a built-in arm) or urdf (a file), not both"
        )
    res: dict[str, Any] = {}
    if "urdf" in tbl:
        _check_keys(tbl, ["urdf", "tool_frame", "gravity", "actuators", "perturbation"], "robot")
        p = Path(_string(tbl["urdf"], "robot.urdf", "a path to a URDF file"))
        if not p.is_absolute():
            p = base_dir / p
        res["urdf"] = str(p.resolve())
        tool = tbl.get("tool_frame")
        if tool is not None:
            res["tool_frame"] = _string(tool, "robot.tool_frame")
        gravity = tbl.get("gravity", [0.0, 0.0, -9.81])
        _numeric_array(gravity, "robot.gravity")
        if not (isinstance(gravity, list) and len(gravity) == 3):
            raise _bad("robot.gravity", "an array of 3 numbers [m/s^2]", gravity)
        res["gravity"] = [float(g) for g in gravity]
        acts = None
        if "actuators" in tbl:
            acts, res["actuators"] = _actuators(tbl["actuators"])
        try:
            robot = robots.from_urdf(
                res["urdf"], actuators=acts, tool_frame=tool, gravity=tuple(res["gravity"])
            )
        except ValidationError as e:
            _reprefix(e, "robot", lambda h: "robot.urdf" if h == "urdf" else None)
        if acts is not None and len(acts) != robot.n:
            raise ValidationError(
                "robot.actuators",
                f"{robot.name} has {robot.n} joints, got {len(acts)} [[robot.actuators]]",
            )
    else:
        _check_keys(tbl, ["name", "perturbation"], "robot")
        if "name" not in tbl:
            raise ValidationError(
                "robot.name", "required (or robot.urdf); built-in: " + ", ".join(robots.names())
            )
        name = _string(tbl["name"], "robot.name")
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
    tbl = {} if v is None else _table(v, path)
    _check_keys(tbl, _PERTURBATION_KEYS, path)
    resolved: dict[str, Any] = {}
    for k in _PERTURBATION_KEYS:
        x = tbl.get(k, 1.0)
        _numeric_array(x, _join(path, k))
        arr = np.atleast_1d(np.asarray(x, dtype=float))
        if arr.ndim != 1 or arr.size not in (1, n):
            raise ValidationError(
                _join(path, k), f"must be a number or {n} numbers (one per link), got {x!r}"
            )
        if k != "com" and np.any(arr <= 0):
            raise ValidationError(_join(path, k), f"scale factors must be positive, got {x!r}")
        resolved[k] = x
    kwargs = {k: v for k, v in resolved.items() if np.any(np.asarray(v, float) != 1.0)}
    return kwargs, resolved


def _actuators(v: Any) -> tuple[list[Actuator], list[dict[str, Any]]]:
    if not isinstance(v, list):
        raise _bad("robot.actuators", "an array of tables ([[robot.actuators]])", v)
    acts, resolved = [], []
    for i, a in enumerate(v):
        path = f"robot.actuators[{i}]"
        a = _table(a, path)
        if "motor" not in a:
            raise ValidationError(f"{path}.motor", "required: a table of DCMotor fields")
        mkw, mres = _dataclass_table(DCMotor, _table(a["motor"], f"{path}.motor"), f"{path}.motor")
        rest = {k: x for k, x in a.items() if k != "motor"}
        akw, ares = _dataclass_table(Actuator, rest, path, skip=("motor",))
        try:
            motor = DCMotor(**mkw)
        except ValidationError as e:
            _reprefix(e, f"{path}.motor", lambda h, p=path: f"{p}.motor" if h == "motor" else None)
        try:
            acts.append(Actuator(motor=motor, **akw))
        except ValidationError as e:
            _reprefix(e, path, lambda h, p=path: p if h == "actuator" else None)
        resolved.append({**ares, "motor": mres})
    return acts, resolved


# --------------------------------------------------------------------------- reference

# kind -> (parameters with defaults, builder(params) -> Trajectory); "cartesian" kinds
# are mapped to joints through the robot's IK with the _IK_PARAMS below.
_Spec = tuple[dict[str, Any], Callable[[dict[str, Any]], tr.Trajectory], str]
_R = _REQUIRED
_IK_PARAMS = {"ik_dt": 0.01, "branch": "up", "max_step": 0.5, "ik_guess": None}


def _scorbot_reference(p: dict[str, Any]) -> tr.Trajectory:
    from .studies.scorbot_path import joint_reference

    return joint_reference(float(p["dt"]))


REFERENCE_KINDS: dict[str, _Spec] = {
    "sinusoid": (
        {"amplitude": _R, "omega": _R, "phase": 0.0, "offset": 0.0},
        lambda p: tr.Sinusoid(**p),
        "q = offset + amplitude sin(omega t + phase), per joint",
    ),
    "quintic": (
        {"q0": _R, "qf": _R, "T": _R, "qd0": 0.0, "qdf": 0.0, "qdd0": 0.0, "qddf": 0.0},
        lambda p: tr.Quintic(**p),
        "fifth-order polynomial from q0 to qf in T s (Craig Eq. 7.19)",
    ),
    "cubic": (
        {"q0": _R, "qf": _R, "T": _R, "qd0": 0.0, "qdf": 0.0},
        lambda p: tr.Cubic(**p),
        "third-order polynomial from q0 to qf in T s (Craig Eq. 7.11)",
    ),
    "lspb": (
        {"q0": _R, "qf": _R, "qd_max": _R, "qdd_max": _R, "T": None},
        lambda p: tr.LSPB(**p),
        "linear segments with parabolic blends; T absent = the fastest feasible",
    ),
    "via_points": (
        {"points": _R, "times": _R, "interpolation": "cubic"},
        lambda p: tr.ViaPoints(p["points"], p["times"], kind=p["interpolation"]),
        "spline through joint via points (K x n) at times (K)",
    ),
    "step": (
        {"q0": _R, "qf": _R, "t_step": 0.0},
        lambda p: tr.Step(**p),
        "q0 before t_step, qf from t_step on",
    ),
    "constant": ({"q": _R}, lambda p: tr.Constant(**p), "a constant set-point q"),
    "cartesian_line": (
        {"p0": _R, "p1": _R, "T": _R, "profile": "quintic", **_IK_PARAMS},
        lambda p: tr.CartesianLine(p["p0"], p["p1"], p["T"], p["profile"]),
        "straight tool path from p0 to p1 [m] in T s, through the robot's IK",
    ),
    "cartesian_circle": (
        {
            "center": _R,
            "radius": _R,
            "normal": [0.0, 0.0, 1.0],
            "T": _R,
            "start_angle": 0.0,
            "turns": 1.0,
            "profile": "quintic",
            **_IK_PARAMS,
        },
        lambda p: tr.CartesianCircle(
            p["center"],
            p["radius"],
            p["normal"],
            p["T"],
            p["start_angle"],
            p["turns"],
            p["profile"],
        ),
        "circular tool path, through the robot's IK",
    ),
    "cartesian_via_points": (
        {"points": _R, "times": _R, "interpolation": "cubic", **_IK_PARAMS},
        lambda p: tr.CartesianViaPoints(p["points"], p["times"], kind=p["interpolation"]),
        "spline through tool via points (K x 3) [m], through the robot's IK",
    ),
    "study:scorbot": (
        {"dt": 0.01},
        _scorbot_reference,
        "the SCORBOT study's 24 s Cartesian path through the analytic IK (elbow up)",
    ),
    "study:planar-2link": (
        {},
        lambda p: tr.thesis_2link_reference(),
        "the 2-link thesis reference: theta1 = sin t, theta2 = cos t",
    ),
}
_STRING_PARAMS = {"profile", "interpolation", "branch"}


def _reference(v: Any, plant: Robot, nominal: Robot) -> tuple[tr.Trajectory, dict[str, Any]]:
    if v is None:
        raise ValidationError("reference", "required: [reference] with kind = ...")
    tbl = _table(v, "reference")
    if "kind" not in tbl:
        raise ValidationError("reference.kind", f"required; allowed: {', '.join(REFERENCE_KINDS)}")
    kind = _choice(tbl["kind"], "reference.kind", tuple(REFERENCE_KINDS))
    spec, build, _ = REFERENCE_KINDS[kind]
    _check_keys(tbl, ["kind", *spec], "reference")
    params: dict[str, Any] = {}
    resolved: dict[str, Any] = {"kind": kind}
    for k, default in spec.items():
        path = f"reference.{k}"
        if k in tbl:
            x = tbl[k]
            if k in _STRING_PARAMS:
                _string(x, path)
            elif k == "ik_guess":
                _numeric_array(x, path)
            elif k in ("T", "ik_dt", "dt", "max_step", "radius", "t_step"):
                _number(x, path)
            else:
                _numeric_array(x, path)
        elif default is _REQUIRED:
            raise ValidationError(path, f"required for kind = {kind!r}")
        else:
            x = default
        params[k] = x
        if x is not None:
            resolved[k] = x
    ik = {k: params.pop(k) for k in _IK_PARAMS if k in params}
    if ik:
        _choice(ik["branch"], "reference.branch", ("up", "down"))
    try:
        traj = build(params)
    except ValidationError as e:
        rename = {"kind": "interpolation"}
        _reprefix(e, "reference", lambda h: f"reference.{rename.get(h, h)}" if h else None)
    if ik:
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

EVENT_KINDS: dict[str, type[Event]] = {
    "torque_step": TorqueStep,
    "torque_pulse": TorquePulse,
    "payload": Payload,
    "power_failure": PowerFailure,
    "parameter_change": ParameterChange,
}


def _events(v: Any, plant: Robot) -> tuple[tuple[Event, ...], list[dict[str, Any]]]:
    if v is None:
        return (), []
    if not isinstance(v, list):
        raise _bad("events", "an array of tables ([[events]])", v)
    out: list[Event] = []
    resolved: list[dict[str, Any]] = []
    current = plant
    for i, e in enumerate(v):
        path = f"events[{i}]"
        e = _table(e, path)
        if "kind" not in e:
            raise ValidationError(f"{path}.kind", f"required; allowed: {', '.join(EVENT_KINDS)}")
        kind = _choice(e["kind"], f"{path}.kind", tuple(EVENT_KINDS))
        cls = EVENT_KINDS[kind]
        body = {k: x for k, x in e.items() if k != "kind"}
        if cls is ParameterChange:
            # the new plant is the current one with scaled parameters
            _check_keys(body, ["t", "perturbation"], path)
            if "t" not in body:
                raise ValidationError(f"{path}.t", "required")
            t = _number(body["t"], f"{path}.t", "a time in seconds")
            factors, pres = _perturbation(body.get("perturbation"), f"{path}.perturbation", plant.n)
            current = current.perturbed(**factors, name=f"{plant.name} (changed at {t:g} s)")
            out.append(ParameterChange(t=t, robot=current))
            resolved.append({"kind": kind, "t": body["t"], "perturbation": pres})
            continue
        kwargs, res = _dataclass_table(cls, body, path)
        try:
            out.append(cls(**kwargs))
        except ValidationError as err:
            _reprefix(err, path, lambda h: None)
        resolved.append({"kind": kind, **res})
    return tuple(out), resolved


# --------------------------------------------------------------------------- controllers


def _controller(
    tbl: Any, path: str, nominal: Robot, loop_Ts: float | None, *, top: bool
) -> tuple[Controller, dict[str, Any]]:
    tbl = _table(tbl, path)
    if "name" not in tbl:
        raise ValidationError(f"{path}.name", f"required; known: {', '.join(controller_names())}")
    name = _string(tbl["name"], f"{path}.name")
    if name not in controller_names():
        raise ValidationError(
            f"{path}.name", f"unknown controller {name!r}; known: {', '.join(controller_names())}"
        )
    cls = get_controller(name)
    if not dataclasses.is_dataclass(cls):
        raise ValidationError(f"{path}.name", f"{cls.__name__} is not a dataclass controller")
    fields = _fields(cls)
    has_model = "model" in fields
    nested = [k for k, (_, h) in fields.items() if _is_controller_hint(h)]
    params = [k for k in fields if k != "model" and k not in nested]
    reserved = [*(("name", "label") if top else ("name",)), "gains"]
    if has_model:
        reserved += ["model", "model_perturbation"]
    _check_keys(tbl, [*reserved, *nested, *params], path)

    gains = _table(tbl.get("gains", {}), f"{path}.gains")
    _check_keys(gains, params, f"{path}.gains")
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
            kwargs[k] = _coerce(given[k], hint, where[k])
            res_gains[k] = given[k]
        elif k == "Ts" and loop_Ts is not None:
            kwargs[k] = res_gains[k] = loop_Ts
        elif default is _REQUIRED:
            raise ValidationError(
                f"{path}.gains.{k}",
                f"required by {name}; its parameters: {_param_list(fields)}",
            )
        else:
            kwargs[k] = default
            res_gains[k] = _plain(default)
        where.setdefault(k, f"{path}.gains.{k}")

    resolved: dict[str, Any] = {"name": name}
    if top:
        resolved["label"] = _string(tbl.get("label", name), f"{path}.label")
    if has_model:
        use = _boolean(tbl.get("model", True), f"{path}.model")
        factors, pres = _perturbation(
            tbl.get("model_perturbation"), f"{path}.model_perturbation", nominal.n
        )
        if not use and "model_perturbation" in tbl:
            raise ValidationError(f"{path}.model_perturbation", "needs model = true")
        resolved["model"] = use
        if use:
            resolved["model_perturbation"] = pres
            kwargs["model"] = nominal.perturbed(**factors) if factors else nominal
        elif fields["model"][0] is _REQUIRED:
            raise ValidationError(f"{path}.model", f"{name} needs a model: set model = true")
        else:
            kwargs["model"] = fields["model"][0]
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
    except ValidationError as e:
        _reprefix(e, path, known)
    except (TypeError, ValueError) as e:
        raise ValidationError(f"{path}.gains", f"invalid parameters for {name}: {e}") from e
    return ctrl, resolved


def _param_list(fields: dict[str, tuple[Any, Any]]) -> str:
    out = []
    for k, (d, _) in fields.items():
        out.append(f"{k} (required)" if d is _REQUIRED else k)
    return ", ".join(out)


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


def read_document(path: str | os.PathLike[str]) -> dict[str, Any]:
    """The raw document of a ``.toml`` (or ``.json``) scenario file."""
    p = Path(path)
    if not p.exists():
        raise ValidationError("scenario", f"no such file: {p}")
    if not p.is_file():
        raise ValidationError("scenario", f"not a file: {p}")
    text = p.read_bytes()
    if p.suffix.lower() == ".json":
        try:
            doc = json.loads(text)
        except json.JSONDecodeError as e:
            raise ValidationError("scenario", f"{p.name} is not valid JSON: {e}") from e
    else:
        try:
            doc = tomllib.loads(text.decode("utf-8"))
        except UnicodeDecodeError as e:
            raise ValidationError("scenario", f"{p.name} is not UTF-8 text: {e}") from e
        except tomllib.TOMLDecodeError as e:
            raise ValidationError("scenario", f"{p.name} is not valid TOML: {e}") from e
    if not isinstance(doc, dict):
        raise ValidationError("scenario", f"{p.name} must hold a table at the top level")
    return doc


def _drop_none(x: Any) -> Any:
    if isinstance(x, dict):
        return {k: _drop_none(v) for k, v in x.items() if v is not None}
    if isinstance(x, list):
        return [_drop_none(v) for v in x]
    return x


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
    doc = _drop_none(dict(_table(doc, "scenario")))  # JSON null = absent, as in TOML
    _check_keys(doc, _TOP_KEYS, "")
    warnings: list[str] = []
    if duration is not None:
        duration = _positive_time(duration, "duration")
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

    name = _string(doc.get("name", ""), "name")
    description = _string(doc.get("description", ""), "description")
    seed = _integer(doc.get("seed", 0), "seed", "an integer (the sensor-noise seed)")
    Ts = doc.get("Ts")
    Ts = None if Ts is None else _positive_time(Ts, "Ts")

    plant_robot, nominal, res_robot = _robot(doc.get("robot"), Path(base_dir))
    plant_kw, res_plant = _dataclass_table(
        PlantOptions, _table(doc.get("plant", {}), "plant"), "plant"
    )
    sens_kw, res_sens = _dataclass_table(
        Sensors, _table(doc.get("sensors", {}), "sensors"), "sensors"
    )
    try:
        plant_opts = PlantOptions(**plant_kw)
        sensors = Sensors(**sens_kw)
    except ValidationError as e:
        _reprefix(e, "", lambda h: None)
    reference, res_ref = _reference(doc.get("reference"), plant_robot, nominal)
    events, res_events = _events(doc.get("events"), plant_robot)

    if "duration" in doc:
        dur = _positive_time(doc["duration"], "duration")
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
            _numeric_array(v, k)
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
            scenarios.append(
                Scenario(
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
                )
            )
        except ValidationError as e:
            ctrl_path = f"controllers[{i}]"
            _reprefix(
                e,
                "",
                lambda h, p=ctrl_path: (
                    p
                    if h == "controller"
                    else ("events" if h == "events" else h if h in _TOP_KEYS else None)
                ),
            )

    resolved: dict[str, Any] = {
        "name": name,
        "description": description,
        "duration": dur,
        "Ts": loop_Ts,
        "seed": seed,
    }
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
    doc = read_document(p)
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
    from .simulation import simulate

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


# --------------------------------------------------------------------------- writing

_BARE = re.compile(r"^[A-Za-z0-9_-]+$")


def _key(k: str) -> str:
    return k if _BARE.match(k) else json.dumps(k)


def _value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_value(x) for x in v if x is not None) + "]"
    if isinstance(v, dict):
        items = [f"{_key(k)} = {_value(x)}" for k, x in v.items() if x is not None]
        return "{" + ", ".join(items) + "}"
    raise TypeError(f"cannot write {type(v).__name__} as TOML")


def _is_table_array(v: Any) -> bool:
    return isinstance(v, list) and bool(v) and all(isinstance(x, dict) for x in v)


def dumps_toml(doc: Mapping[str, Any]) -> str:
    """The document as TOML text (None values are left out: absent means none)."""
    lines: list[str] = []

    def emit(prefix: str, tbl: Mapping[str, Any]) -> None:
        for k, v in tbl.items():
            if v is None or isinstance(v, dict) or _is_table_array(v):
                continue
            lines.append(f"{_key(k)} = {_value(v)}")
        for k, v in tbl.items():
            full = f"{prefix}.{_key(k)}" if prefix else _key(k)
            if isinstance(v, dict):
                lines.extend(["", f"[{full}]"])
                emit(full, v)
            elif _is_table_array(v):
                for item in v:
                    lines.extend(["", f"[[{full}]]"])
                    emit(full, item)

    emit("", doc)
    return "\n".join(lines).lstrip("\n") + "\n"


def write_resolved(path: str | os.PathLike[str], doc: Mapping[str, Any]) -> Path:
    """Write a resolved document as TOML (or JSON for a ``.json`` path), atomically."""
    from .io import atomic_write_text

    p = Path(path)
    if p.suffix.lower() == ".json":
        text = json.dumps(doc, indent=2, allow_nan=True) + "\n"
    else:
        text = "# armbench scenario, every default filled in (absent keys mean none)\n"
        text += dumps_toml(doc)
    out = atomic_write_text(p, text)
    os.chmod(out, 0o644)  # the temporary file was private; this one is to share
    return out
