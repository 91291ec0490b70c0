"""ROS parameters from the schema (ROS-free): one flat parameter per setting, and back.

:func:`flatten` turns a schema into :class:`ParamSpec` declarations (name, default,
description with unit, range, read-only); ``quad_mpc.ros.node`` turns those into
``ParameterDescriptor`` objects. :func:`unflatten` turns the declared values back into the nested
mapping the schema validates. The mapping:

* a nested section is a name prefix: ``vehicle.mass``, ``mpc.N``;
* a tuple of numbers is a double (or integer) array: ``mpc.input_weights: [0.0, 3.0, 3.0, 0.0]``;
* a mapping with fixed keys is one parameter per key: ``mpc.soft_limits.phi: [-0.5, 0.5]``
  (``[-.inf, .inf]`` = no limit);
* an open structure (the trajectory's parameters, the disturbance lists) is given as real
  nested parameters that the node collects from its overrides:
  ``trajectory.radius:=2.0``, ``plant.input_disturbances.0.kind:=constant``,
  ``plant.input_disturbances.0.value:=[0.1, 0.1, 0.1, 0.1]``.

So every value passes ``-p name:=value`` with one level of shell quoting, as in ROS's docs
(``-p mpc.input_weights:='[0.0, 3.0, 3.0, 0.0]'``), and a params file holds plain YAML.
"""

from __future__ import annotations

import math
import sys
import types
import typing
from dataclasses import dataclass
from typing import Any, Iterable, Literal, Mapping

from pydantic import BaseModel

from quad_sim.config.base import unit_of

#: Largest finite double: the open end of a one-sided range (ROS ranges are closed intervals).
FLOAT_MAX = sys.float_info.max


@dataclass(frozen=True)
class ParamSpec:
    """One ROS parameter declaration.

    Attributes
    ----------
    name : str
        Full parameter name, e.g. ``"mpc.N"``.
    default : Any
        ROS-typed default (float, int, bool, str or a homogeneous list of them).
    description : str
        What it is, with its unit in brackets.
    low, high : float or int or None
        Closed range (``FloatingPointRange``/``IntegerRange``), or None.
    read_only : bool
        A change at run time is not supported.
    choices : tuple of str, optional
        Allowed strings.
    dynamic : bool
        Not declared itself: the name is a prefix under which nested overrides are collected
        (e.g. ``trajectory.`` for the trajectory type's parameters).
    """

    name: str
    default: Any
    description: str
    low: float | int | None = None
    high: float | int | None = None
    read_only: bool = True
    choices: tuple[str, ...] | None = None
    dynamic: bool = False

    @property
    def range_text(self) -> str:
        if self.choices:
            return " | ".join(self.choices)
        if self.low is None and self.high is None:
            return ""
        lo = "-inf" if self.low is None or self.low <= -FLOAT_MAX else f"{self.low:g}"
        hi = "inf" if self.high is None or self.high >= FLOAT_MAX else f"{self.high:g}"
        if isinstance(self.low, float) and 0.0 < self.low < 1e-300:
            return f"(0, {hi}]"                       # > 0 (gt=0 in the schema)
        return f"[{lo}, {hi}]"


def _bounds(field: Any, integer: bool) -> tuple[Any, Any]:
    low = high = None
    for m in field.metadata:
        if getattr(m, "ge", None) is not None:
            low = m.ge
        if getattr(m, "gt", None) is not None:
            low = m.gt + 1 if integer else math.nextafter(float(m.gt), math.inf)
        if getattr(m, "le", None) is not None:
            high = m.le
        if getattr(m, "lt", None) is not None:
            high = m.lt - 1 if integer else math.nextafter(float(m.lt), -math.inf)
    if low is None and high is None:
        return None, None
    if integer:
        return (int(low) if low is not None else -(2 ** 63),
                int(high) if high is not None else 2 ** 63 - 1)
    return (float(low) if low is not None else -FLOAT_MAX,
            float(high) if high is not None else FLOAT_MAX)


def _strip(annotation: Any) -> Any:
    """The plain type under Annotated / Optional."""
    while typing.get_origin(annotation) is typing.Annotated:
        annotation = typing.get_args(annotation)[0]
    return annotation


def _union_args(annotation: Any) -> tuple:
    annotation = _strip(annotation)
    if typing.get_origin(annotation) in (typing.Union, types.UnionType):
        return tuple(_strip(a) for a in typing.get_args(annotation))
    return (annotation,)


def _nested_model(annotation: Any) -> type[BaseModel] | None:
    for a in _union_args(annotation):
        if isinstance(a, type) and issubclass(a, BaseModel):
            return a
    return None


def _element_is_int(annotation: Any) -> bool:
    for a in _union_args(annotation):
        if typing.get_origin(a) is tuple:
            args = [x for x in typing.get_args(a) if x is not Ellipsis]
            return bool(args) and all(_strip(x) is int for x in args)
    return False


def _description(field: Any) -> str:
    unit = unit_of(field)
    text = field.description or ""
    return f"{text} [{unit}]" if unit and unit != "1" else text


def _ros_value(value: Any, integer_elements: bool = False) -> Any:
    """A homogeneous ROS array: ints, strings or floats (an int in a float array is a float)."""
    if isinstance(value, (tuple, list)):
        if integer_elements:
            return [int(v) for v in value]
        if value and all(isinstance(v, str) for v in value):
            return list(value)
        return [float(v) for v in value]
    return value


def flatten(model: type[BaseModel], prefix: str = "", values: BaseModel | None = None, *,
            writable: Iterable[str] = (), skip: Iterable[str] = ()) -> list[ParamSpec]:
    """ROS parameter declarations of ``model``'s fields, defaults from ``values``.

    Parameters
    ----------
    model : pydantic model class
        A schema section (nested sections become name prefixes).
    prefix : str
        Name prefix, e.g. ``"mpc."``.
    values : model instance, optional
        Where the defaults come from (default: ``model()``).
    writable : iterable of str
        Full names (or prefixes ending in ``.``) that may change at run time; every other
        parameter is read-only. ``"!name"`` makes ``name`` read-only again (inside a prefix).
    skip : iterable of str
        Full names not to declare.
    """
    values = model() if values is None else values
    writable, skip = tuple(writable), set(skip)
    out: list[ParamSpec] = []
    for key, field in model.model_fields.items():
        name = f"{prefix}{key}"
        if name in skip:
            continue
        read_only = f"!{name}" in writable or not any(
            name == w or (w.endswith(".") and f"{name}.".startswith(w)) for w in writable)
        value = getattr(values, key)
        nested = _nested_model(field.annotation)
        extra = field.json_schema_extra if isinstance(field.json_schema_extra, dict) else {}
        plain = _strip(field.annotation)
        if nested is not None and isinstance(value, BaseModel):
            if nested.model_config.get("extra") == "allow":
                out.append(ParamSpec(f"{name}.", None, f"{_description(field)}: any parameter "
                                     "of the selected type, as " + f"{name}.<key>:=<value>",
                                     read_only=read_only, dynamic=True))
            out.extend(flatten(nested, f"{name}.", value, writable=writable, skip=skip))
            continue
        if "keys" in extra:                          # mapping with fixed keys, e.g. soft limits
            given = {entry[0]: entry[1:] for entry in value}
            for k in extra["keys"]:
                lo, hi = given.get(k, (-math.inf, math.inf))
                out.append(ParamSpec(f"{name}.{k}", [float(lo), float(hi)],
                                     f"{field.description} for {k}: [lower, upper]; "
                                     f"[-.inf, .inf] = none [{extra.get('unit', '')}]",
                                     read_only=read_only))
            continue
        if typing.get_origin(plain) is list:          # open list of mappings: nested overrides
            out.append(ParamSpec(f"{name}.", None, f"{_description(field)}; entry i as "
                                 f"{name}.<i>.<key>:=<value>", read_only=read_only,
                                 dynamic=True))
            continue
        if value is None:
            if not any(typing.get_origin(a) is tuple for a in _union_args(field.annotation)):
                continue                              # optional and unset: not a parameter
            value = (0.0,)                            # e.g. sensor.noise_std: null = 0 = off
        choices = None
        if typing.get_origin(plain) is Literal:
            choices = tuple(typing.get_args(plain))
        is_int = isinstance(value, int) and not isinstance(value, bool)
        low, high = (None, None) if isinstance(value, (bool, str, tuple)) else _bounds(
            field, is_int)
        if isinstance(value, float) and not isinstance(value, bool):
            value = float(value)
        out.append(ParamSpec(name, _ros_value(value, _element_is_int(field.annotation)),
                             _description(field), low, high, read_only, choices))
    return out


def _nested_items(prefix: str, value: Any) -> dict[str, Any]:
    """{"a": {"b": 1}, "c": [{"k": 2}]} under ``p.`` -> {"p.a.b": 1, "p.c.0.k": 2}; numeric
    lists stay arrays."""
    if isinstance(value, Mapping):
        out: dict[str, Any] = {}
        for k, v in value.items():
            out.update(_nested_items(f"{prefix}{k}.", v))
        return out
    if isinstance(value, (list, tuple)) and any(isinstance(v, (Mapping, list, tuple))
                                                for v in value):
        out = {}
        for i, v in enumerate(value):
            out.update(_nested_items(f"{prefix}{i}.", v))
        return out
    name = prefix[:-1]
    if isinstance(value, (list, tuple)):
        return {name: _ros_value(value, all(isinstance(v, int) and not isinstance(v, bool)
                                            for v in value))}
    return {name: value}


def parameters(values: BaseModel, prefix: str = "", **flatten_args: Any) -> dict[str, Any]:
    """Every ROS parameter (name -> value) of a validated section, open structures included
    as nested parameters: what a params file for ``values`` holds."""
    out: dict[str, Any] = {}
    for p in flatten(type(values), prefix, values, **flatten_args):
        if not p.dynamic:
            out[p.name] = p.default
            continue
        obj: Any = values
        for part in p.name[len(prefix):-1].split("."):
            obj = getattr(obj, part)
        data = obj.model_extra if isinstance(obj, BaseModel) else obj
        out.update(_nested_items(p.name, data or {}))
    return out


def _set(tree: dict, parts: list[str], value: Any) -> None:
    for i, part in enumerate(parts[:-1]):
        tree = tree.setdefault(part, {})
    tree[parts[-1]] = value


def _listify(tree: Any) -> Any:
    """{"0": a, "1": b} -> [a, b] (nested overrides of a list)."""
    if not isinstance(tree, dict):
        return tree
    tree = {k: _listify(v) for k, v in tree.items()}
    if tree and all(k.isdigit() for k in tree):
        return [tree[k] for k in sorted(tree, key=int)]
    return tree


def unflatten(values: Mapping[str, Any], model: type[BaseModel], prefix: str = "") -> dict:
    """Declared parameter values (full names) -> the nested mapping ``model`` validates.

    Names outside ``prefix`` are ignored. Fixed-key mappings drop ``[-inf, inf]`` entries; a
    one-element array of a field that also takes a single number becomes that number.
    """
    tree: dict = {}
    for name, value in values.items():
        if not name.startswith(prefix):
            continue
        _set(tree, name[len(prefix):].split("."), list(value) if isinstance(
            value, (list, tuple)) else value)
    return _normalise(_listify(tree), model)


def _normalise(tree: dict, model: type[BaseModel]) -> dict:
    for key, field in model.model_fields.items():
        if key not in tree:
            continue
        nested = _nested_model(field.annotation)
        extra = field.json_schema_extra if isinstance(field.json_schema_extra, dict) else {}
        if nested is not None and isinstance(tree[key], dict):
            tree[key] = _normalise(tree[key], nested)
        elif "keys" in extra and isinstance(tree[key], dict):
            tree[key] = {k: [None if math.isinf(b) else b for b in v]
                         for k, v in tree[key].items()
                         if not (isinstance(v, list) and len(v) == 2
                                 and all(isinstance(b, float) and math.isinf(b) for b in v))}
        elif isinstance(tree[key], list) and len(tree[key]) == 1 and float in _union_args(
                field.annotation):
            tree[key] = tree[key][0]
    return tree


__all__ = ["FLOAT_MAX", "ParamSpec", "flatten", "parameters", "unflatten", "wrong_value"]

#: What each ROS parameter type accepts, for an error message (rcl_interfaces ParameterType
#: names without the PARAMETER_ prefix).
EXPECTED = {"BOOL": "true or false", "INTEGER": "an integer", "DOUBLE": "a number",
            "STRING": "a string", "BYTE_ARRAY": "a list of bytes",
            "BOOL_ARRAY": "a list of true/false", "INTEGER_ARRAY": "a list of integers",
            "DOUBLE_ARRAY": "a list of numbers", "STRING_ARRAY": "a list of strings"}


def wrong_value(name: str, given: Any, expected_type: str | None, allowed: str) -> str:
    """The one line for a parameter given a value of the wrong type.

    rclpy's own message (``Trying to set parameter 'mpc.N' to 'abc' of type 'STRING',
    expecting type 'INTEGER'``) repeats the name and the value the line already states.

    Parameters
    ----------
    name : str
        Parameter name.
    given : Any
        The value as given.
    expected_type : str or None
        The declared ROS type (``"INTEGER"``, ``"DOUBLE_ARRAY"``, ...); None: not known.
    allowed : str
        The allowed range or choices ("see --help" when there are none).

    Examples
    --------
    >>> wrong_value("mpc.N", "abc", "INTEGER", "[1, 1000]")
    "mpc.N: expected an integer, got 'abc'; allowed: [1, 1000]"
    """
    expected = EXPECTED.get(str(expected_type or "").removeprefix("PARAMETER_"),
                            "another type")
    return f"{name}: expected {expected}, got {given!r}; allowed: {allowed}"
