"""Typed controller parameters (armbench.control.params): a law's field declares its kind,
shape rule, unit, bounds and meaning once; the constructor validates from it, the scenario
loader reads it and the listing is generated from it."""

from __future__ import annotations

import dataclasses
import typing
from typing import Any

import numpy as np
import pytest

from armbench.control import describe, get, names
from armbench.control.params import Spec, specs, type_text
from armbench.model import robots
from armbench.util.errors import ValidationError

ARM = robots.load("scorbot-er-v-plus")


def _declared() -> list[str]:
    """The registered laws whose every constructor field (but Ts, output_kind) is typed."""
    out = []
    for name in names():
        cls = get(name)
        init = [f.name for f in dataclasses.fields(cls) if f.init]
        own = [k for k in init if k not in ("Ts", "output_kind")]
        if own and all(k in specs(cls) for k in own):
            out.append(name)
    return out


DECLARED = _declared()


def test_every_built_in_law_is_declared():
    built_in = {n for n in names() if get(n).__module__.startswith("armbench.")}
    assert len(built_in) == 21 and built_in <= set(DECLARED), sorted(built_in - set(DECLARED))


@pytest.mark.parametrize("name", DECLARED)
def test_no_declared_field_is_typed_any(name: str):
    hints = typing.get_type_hints(get(name))
    for k in specs(get(name)):
        assert hints[k] is not Any, f"{name}.{k} is typed Any"


@pytest.mark.parametrize("name", DECLARED)
def test_describe_is_the_spec(name: str):
    sp = specs(get(name))
    rows = {p["name"]: p for p in describe(name)["parameters"]}
    for k, s in sp.items():
        assert rows[k]["type"] == type_text(s) and rows[k]["unit"] == s.unit
        assert rows[k]["description"] == s.text and s.text, f"{name}.{k} has no meaning"


# the constructor validates by the Spec: each bad value names its field and the rule
BAD = [
    ("pd", dict(Kp=-1.0, Kd=1.0), "Kp", "must be positive, got -1"),
    ("pd", dict(Kp=0.0, Kd=1.0), "Kp", "must be positive, got 0"),
    ("pd", dict(Kp=1.0, Kd=-0.5), "Kd", "must be non-negative, got -0.5"),
    ("pd", dict(Kp=True, Kd=1.0), "Kp", "must be a number or a list of numbers, got True"),
    ("pd", dict(Kp="100", Kd=1.0), "Kp", "must be a number or a list of numbers"),
    ("pd", dict(Kp=[1.0, float("nan")], Kd=1.0), "Kp", "must be finite"),
    ("pd", dict(Kp=[[1.0]], Kd=1.0), "Kp", "must be a number or a 1-D list"),
    ("pid", dict(Kp=1.0, form="positional"), "form", "must be one of 'parallel', 'velocity'"),
    ("bang-bang", dict(u_max=1.0, u_min=0.5), "u_min", "must be negative, got 0.5"),
    ("two-level", dict(servo=None, increments=0), "servo", "must be an armbench controller"),
    ("computed-torque", dict(model=ARM, Kp=[1.0, 2.0], Kd=1.0), "Kp", "must have 3 entries"),
    ("computed-torque", dict(model="arm", Kp=1.0, Kd=1.0), "model", "must be an armbench Robot"),
    ("computed-torque", dict(model=ARM, Kp=1.0, Kd=1.0, include_rotor=1), "include_rotor",
     "must be true or false, got 1"),
    ("mrac", dict(c=2.0), "c", "must be < 2, got 2"),
    ("mrac", dict(subsystem=True), "subsystem", "must be a whole number, got True"),
    ("mrac", dict(trace_max=float("nan")), "trace_max", "must be finite"),
    ("rule-based-supervisor", dict(robust="mrac", default=None), "robust",
     "must be an armbench controller"),
    ("resolved-rate", dict(model=ARM, Kx=[1.0, 2.0], Kd=1.0), "Kx",
     "must be a number or 3 numbers (x, y, z), got [1.0, 2.0]"),
    ("cartesian-pd", dict(model=ARM, Kp=1.0, Kd=1.0, Kq=[1.0, 2.0]), "Kq", "must have 3 entries"),
    ("mpc-g", dict(model=ARM, N2=14.5, Nu=3), "N2", "must be whole numbers of samples"),
    ("mpc-g", dict(model=ARM, dist_gain=1.5), "dist_gain", "must be <= 1, got 1.5"),
]  # fmt: skip


@pytest.mark.parametrize("name, kw, field, text", BAD)
def test_a_bad_value_names_its_field(name: str, kw: dict, field: str, text: str):
    with pytest.raises(ValidationError) as ei:
        get(name)(**kw)
    assert ei.value.field == field and text in str(ei.value), str(ei.value)


def test_gains_become_read_only_arrays_broadcast_to_the_model():
    ct = get("computed-torque")(model=ARM, Kp=100.0, Kd=[1.0, 2.0, 3.0])
    assert ct.Kp.tolist() == [100.0, 100.0, 100.0] and not ct.Kp.flags.writeable
    assert ct.Kd.tolist() == [1.0, 2.0, 3.0]
    pd = get("pd")(Kp=2.0, Kd=0.0)  # no model: the scalar stays one entry
    assert pd.Kp.shape == (1,) and pd.Kd.tolist() == [0.0]
    # equal descriptions are equal laws, however the numbers were written
    assert ct == get("computed-torque")(model=ARM, Kp=[100.0] * 3, Kd=np.array([1.0, 2, 3]))


def test_type_text_reads_like_the_listing():
    assert type_text(Spec()) == "float or list (per joint)"
    assert type_text(Spec(kind="choice", choices=("a", "b"), optional=True)) == "str: a | b or none"
    assert type_text(Spec(kind="integer")) == "int"
