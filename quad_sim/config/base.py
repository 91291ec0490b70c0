"""Building blocks of the configuration schema: the frozen base model, typed quantities with
units and ranges, and the conversion of pydantic's errors into one :class:`ConfigError` line.

pydantic v2 does the validation (types, ranges, unknown keys, nested paths); this module only
fixes the project's conventions on top of it: numbers must be real numbers (no ``"1.5"``
strings, no booleans), integers must be integers (``5.0`` is refused), every field carries a
description and a unit, and an error is one line naming the key path, the value and what is
allowed.
"""

from __future__ import annotations

import dataclasses
import difflib
from typing import Annotated, Any, Mapping, TypeVar

import numpy as np
from pydantic import (BaseModel, BeforeValidator, ConfigDict, Field, Strict, ValidationError)

from quad_sim.errors import ConfigError

M = TypeVar("M", bound=BaseModel)


def _plain_number(value: Any) -> Any:
    """numpy scalars -> Python numbers (a numpy integer is an integer, not a 'wrong type')."""
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.floating):
        return float(value)
    if isinstance(value, np.bool_):
        return bool(value)
    return value


#: A finite real number (an int is accepted and converted; str and bool are refused).
Real = Annotated[float, BeforeValidator(_plain_number), Strict(),
                 Field(allow_inf_nan=False)]
#: An integer (5.0, "5" and True are refused).
Integer = Annotated[int, BeforeValidator(_plain_number), Strict()]
#: true / false only (not "yes", not 1).
Flag = Annotated[bool, BeforeValidator(_plain_number), Strict()]


class Schema(BaseModel):
    """Base of every section: frozen, unknown keys are an error."""

    model_config = ConfigDict(frozen=True, extra="forbid", validate_default=True)


def quantity(default: Any, description: str, unit: str = "", *, keys: list[str] | None = None,
             **constraints: Any) -> Any:
    """A field with its description, unit (``json_schema_extra['unit']``) and constraints.

    ``keys`` names the allowed keys of a mapping-valued field. ``constraints`` are pydantic's
    (``ge``, ``gt``, ``le``, ``lt``, ``min_length``, ...); they
    become the ROS parameter ranges and the documented ranges.
    """
    extra: dict[str, Any] = {"unit": unit}
    if keys is not None:   # a mapping whose keys are fixed: one ROS parameter per key
        extra["keys"] = list(keys)
    factory = None
    if isinstance(default, (list, dict)):
        factory, value = (lambda d=default: type(d)(d)), None
    else:
        value = default
    if factory is not None:
        return Field(default_factory=factory, description=description, json_schema_extra=extra,
                     **constraints)
    return Field(value, description=description, json_schema_extra=extra, **constraints)


# ---------------------------------------------------------------------------- errors
def _location(where: str, loc: tuple) -> str:
    path = where
    for part in loc:
        if isinstance(part, int):
            path += f"[{part}]"
        elif part:
            path = f"{path}.{part}" if path else str(part)
    return path


def _allowed_keys(model: type[BaseModel], loc: tuple) -> list[str] | None:
    """Field names of the (nested) model at ``loc``'s parent, for an unknown-key error."""
    cls: Any = model
    for part in loc[:-1]:
        if isinstance(part, int):
            continue
        field = getattr(cls, "model_fields", {}).get(part)
        if field is None:
            return None
        ann = field.annotation
        nested = [a for a in getattr(ann, "__args__", (ann,))
                  if isinstance(a, type) and issubclass(a, BaseModel)]
        if not nested:
            return None
        cls = nested[0]
    return list(getattr(cls, "model_fields", {}))


def error_line(exc: ValidationError, where: str, model: type[BaseModel]) -> str:
    """One line for a pydantic ValidationError: the key path, the value and what is allowed."""
    errors = exc.errors(include_url=False)
    first = errors[0]
    loc = tuple(first["loc"])
    path = _location(where, loc)
    kind = first["type"]
    if kind == "extra_forbidden":
        allowed = _allowed_keys(model, loc) or []
        key = str(loc[-1])
        close = difflib.get_close_matches(key, allowed, n=3)
        hint = f"; did you mean {', '.join(close)}?" if close else ""
        line = f"{path}: unknown key {key!r}{hint} (allowed: {', '.join(allowed)})"
    elif kind == "missing":
        line = f"{path}: required key missing"
    else:
        msg = first["msg"]
        for prefix in ("Value error, ", "Assertion failed, "):
            if msg.startswith(prefix):
                msg = msg[len(prefix):]
        if msg.startswith("Input should be "):
            msg = "must be " + msg[len("Input should be "):]
        whole = kind == "value_error" and not loc     # a check across several keys
        line = msg if whole and not path else f"{path or model.__name__}: {msg}"
        if not whole:
            line += f", got {first.get('input')!r}"
    if len(errors) > 1:
        line += f" (and {len(errors) - 1} more problem{'s' if len(errors) > 2 else ''})"
    return line


def validate(model: type[M], data: Any, where: str = "") -> M:
    """``model.model_validate(data)`` raising :class:`ConfigError` with one clear line.

    ``None`` means all defaults. ``where`` prefixes the key path (e.g. ``"mpc"``).
    """
    if data is None:
        data = {}
    if isinstance(data, Mapping):
        data = dict(data)
    elif not isinstance(data, BaseModel):
        raise ConfigError(f"{where or model.__name__} must be a mapping of settings, got "
                          f"{type(data).__name__} {data!r}")
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(error_line(exc, where, model)) from None


def defaults(model: type[BaseModel]) -> dict[str, Any]:
    """{field: validated default} of a schema; a runtime dataclass takes its defaults from
    here (normalised, immutable values: tuples, not lists)."""
    return dict(model())


def adopt(obj: Any, model: type[BaseModel], where: str) -> BaseModel:
    """Validate a frozen dataclass's fields with ``model`` and store the normalised values.

    Used in ``__post_init__`` of the core's runtime dataclasses, whose validation is the
    schema's; returns the validated model.
    """
    names = [f.name for f in dataclasses.fields(obj)]
    valid = validate(model, {n: getattr(obj, n) for n in names}, where)
    for n in names:
        object.__setattr__(obj, n, getattr(valid, n))
    return valid


def build(cls: type, model: BaseModel) -> Any:
    """The runtime dataclass ``cls`` holding an already validated ``model``'s values (not
    validated again)."""
    obj = object.__new__(cls)
    for f in dataclasses.fields(cls):
        object.__setattr__(obj, f.name, getattr(model, f.name))
    return obj


def unit_of(field: Any) -> str:
    extra = field.json_schema_extra or {}
    return str(extra.get("unit", "")) if isinstance(extra, dict) else ""


__all__ = ["Flag", "Integer", "Real", "Schema", "adopt", "build", "defaults", "error_line",
           "quantity", "unit_of", "validate"]
