"""The campaign file: a base scenario plus grids and seeded random distributions over dotted
paths into the scenario mapping (pydantic v2 models, checked before any run starts).

Format (YAML; unknown keys are an error)::

    name: mismatch_robustness          # identifier, [A-Za-z0-9_.-]
    description: free text
    base: circle                       # scenario name (config/scenarios/), a path relative to
                                       # this file, or an inline scenario mapping
    overrides: {duration: 20.0}        # dotted path -> value, applied to every run
    seed: 2024                         # seeds every random draw and every run's scenario seed
    samples: 40                        # random draws per grid point (common to all points)
    grid:                              # the cartesian product of these values
      controller.preset: [paper, fast]
      plant.input_disturbances.0.value: {linspace: [0.0, 1.0, 11]}
    random:                            # one draw per sample; a list value with size/repeat
      plant.mismatch.mass: {uniform: [0.7, 1.3]}
      plant.mismatch.inertia: {normal: [1.0, 0.1], clip: [0.5, 1.5]}
      plant.input_disturbances.0.value: {uniform: [0, 0.2], repeat: 4}   # [d, d, d, d]
      sensor.noise_std: {uniform: [0, 0.01], size: 6}                     # 6 draws
      controller.mpc.N: {integers: [10, 40]}                              # inclusive
      trajectory.omega: {choice: [0.1, 0.2]}
    failure: [lost]                    # verdict levels counted as failures ([lost] or
                                       # [degraded, lost])
    worst: 5                           # worst runs listed in the report

Paths are dotted keys of the scenario mapping (``quad_mpc.scenario``), with integer components
indexing lists (``plant.initial_state.2``). A path must exist in the base scenario (after
``overrides`` and, for ``random``, after each grid point) or be a setting the scenario schema
knows (mismatch factors, MpcConfig and EstimatorConfig fields, the trajectory family's
parameters, sensor noise); otherwise the error names the closest valid path.
"""

from __future__ import annotations

import copy
import dataclasses
import difflib
import inspect
import math
from pathlib import Path
from typing import Any, Literal, Mapping

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, \
    model_validator

from quad_mpc.config.files import config_dir, load_yaml
from quad_mpc.scenario import Scenario, resolve_files
from quad_sim.errors import ConfigError, QuadError

__all__ = ["CampaignFile", "Distribution", "Linspace", "load_campaign", "resolve_base",
           "set_path", "check_path", "resolved_mapping"]

_NAME = r"^[A-Za-z0-9_.-]+$"
_KINDS = ("uniform", "loguniform", "normal", "integers", "choice")


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class Distribution(_Strict):
    """One random parameter: exactly one of the kinds, optionally a list of draws.

    ``uniform: [low, high]``, ``loguniform: [low, high]`` (0 < low), ``normal: [mean, std]``,
    ``integers: [low, high]`` (inclusive), ``choice: [values...]``. ``clip: [lo, hi]`` clips a
    numeric draw; ``size: n`` makes the value a list of n independent draws; ``repeat: n`` a
    list of one draw repeated n times (e.g. the same bias on the four inputs).
    """

    uniform: tuple[float, float] | None = None
    loguniform: tuple[float, float] | None = None
    normal: tuple[float, float] | None = None
    integers: tuple[int, int] | None = None
    choice: list[Any] | None = None
    clip: tuple[float, float] | None = None
    size: int | None = Field(default=None, ge=1)
    repeat: int | None = Field(default=None, ge=1)

    @model_validator(mode="after")
    def _one_kind(self) -> "Distribution":
        given = [k for k in _KINDS if getattr(self, k) is not None]
        if len(given) != 1:
            raise ValueError(f"give exactly one of {list(_KINDS)}, got {given or 'none'}")
        kind = given[0]
        value = getattr(self, kind)
        if kind in ("uniform", "loguniform", "integers") and not value[0] < value[1] and not (
                kind == "integers" and value[0] == value[1]):
            raise ValueError(f"{kind}: empty range [{value[0]}, {value[1]}] (need low < high)")
        if kind == "loguniform" and value[0] <= 0:
            raise ValueError(f"loguniform: low must be > 0, got {value[0]}")
        if kind == "normal" and not value[1] > 0:
            raise ValueError(f"normal: std must be > 0, got {value[1]}")
        if kind == "choice" and not value:
            raise ValueError("choice: empty list of values")
        if self.clip is not None and not self.clip[0] < self.clip[1]:
            raise ValueError(f"clip: empty range {list(self.clip)}")
        if self.size is not None and self.repeat is not None:
            raise ValueError("give size (independent draws) or repeat (one draw), not both")
        for v in (value if kind != "choice" else []):
            if not math.isfinite(v):
                raise ValueError(f"{kind}: non-finite bound {v}")
        return self

    @property
    def kind(self) -> str:
        return next(k for k in _KINDS if getattr(self, k) is not None)


class Linspace(_Strict):
    """``{linspace: [start, stop, count]}``: ``count`` evenly spaced grid values."""

    linspace: tuple[float, float, int]

    @field_validator("linspace")
    @classmethod
    def _count(cls, v: tuple[float, float, int]) -> tuple[float, float, int]:
        if v[2] < 1:
            raise ValueError(f"linspace count must be >= 1, got {v[2]}")
        return v

    def values(self) -> list[float]:
        a, b, n = self.linspace
        return [a] if n == 1 else [round(a + (b - a) * i / (n - 1), 12) for i in range(n)]


class CampaignFile(_Strict):
    """A campaign file (see the module docstring for the format)."""

    name: str = Field(pattern=_NAME)
    description: str = ""
    base: str | dict[str, Any]
    overrides: dict[str, Any] = Field(default_factory=dict)
    seed: int = Field(default=0, ge=0)
    samples: int = Field(default=1, ge=1)
    grid: dict[str, list[Any] | Linspace] = Field(default_factory=dict)
    random: dict[str, Distribution] = Field(default_factory=dict)
    failure: list[Literal["degraded", "lost"]] = Field(default_factory=lambda: ["lost"])
    worst: int = Field(default=5, ge=0)

    @field_validator("grid")
    @classmethod
    def _non_empty(cls, grid: dict) -> dict:
        for path, values in grid.items():
            if isinstance(values, list) and not values:
                raise ValueError(f"grid {path!r}: empty list of values")
        return grid

    @model_validator(mode="after")
    def _disjoint(self) -> "CampaignFile":
        both = sorted(set(self.grid) & set(self.random))
        if both:
            raise ValueError(f"{both} is both a grid axis and a random parameter")
        if not self.failure:
            raise ValueError("failure: give at least one verdict level")
        return self

    def grid_values(self) -> dict[str, list[Any]]:
        """Every grid axis as its list of values (linspace expanded), in file order."""
        return {k: (v.values() if isinstance(v, Linspace) else list(v))
                for k, v in self.grid.items()}


# ---------------------------------------------------------------------- loading
def _first_error(exc: ValidationError) -> str:
    err = exc.errors()[0]
    where = ".".join(str(p) for p in err["loc"])
    msg = err["msg"].removeprefix("Value error, ")
    if err["type"] == "extra_forbidden":
        msg = "unknown key"
        allowed = list(CampaignFile.model_fields)
        if len(err["loc"]) == 1:
            close = difflib.get_close_matches(str(err["loc"][0]), allowed, n=1)
            msg += f" (did you mean {close[0]!r}?)" if close else f"; allowed: {allowed}"
        elif len(err["loc"]) >= 3 and err["loc"][0] == "random":
            msg += f"; a distribution takes {list(Distribution.model_fields)}"
    return f"{where}: {msg}" if where else msg


def load_campaign(path: str | Path) -> tuple[CampaignFile, Path]:
    """Read and validate a campaign file (structure only; see :func:`expand` for the runs).

    Returns
    -------
    (CampaignFile, Path)
        The model and the file's resolved path.

    Raises
    ------
    ConfigError
        Missing file, bad YAML, or a structural error, as one line naming the key.
    """
    p = Path(path).resolve()
    data = load_yaml(p)
    try:
        return CampaignFile.model_validate(data), p
    except ValidationError as exc:
        raise ConfigError(f"{path}: {_first_error(exc)}") from None


def resolve_base(campaign: CampaignFile, campaign_path: Path) -> dict[str, Any]:
    """The base scenario as the raw mapping of its file (presets not yet merged, so that a
    varied ``controller.preset`` selects the whole other preset), relative files resolved."""
    if isinstance(campaign.base, dict):
        raw, folder = copy.deepcopy(campaign.base), campaign_path.parent
    else:
        p = Path(campaign.base)
        if not p.suffix:
            p = config_dir() / "scenarios" / f"{campaign.base}.yaml"
        elif not p.is_absolute():
            p = campaign_path.parent / p
        raw, folder = load_yaml(p), p.resolve().parent
    if isinstance(raw.get("trajectory"), Mapping):
        raw["trajectory"] = resolve_files(raw["trajectory"], folder)
    raw.setdefault("name", campaign.name)
    return raw


def resolved_mapping(raw: Mapping[str, Any], where: str) -> dict[str, Any]:
    """``Scenario.from_mapping(raw).to_mapping()``, with ``where`` in the error."""
    try:
        return Scenario.from_mapping(raw).to_mapping()
    except QuadError as exc:
        raise ConfigError(f"{where}: {exc}") from None


# ---------------------------------------------------------------------- dotted paths
def _parts(path: str) -> list[str | int]:
    if not path or any(not p for p in path.split(".")):
        raise ConfigError(f"bad parameter path {path!r}: dotted keys such as "
                          "plant.mismatch.mass")
    return [int(p) if p.isdigit() else p for p in path.split(".")]


def _schema_keys(resolved: Mapping[str, Any], prefix: tuple) -> set[str]:
    """Keys the scenario schema accepts under ``prefix`` beyond those present in it."""
    from quad_mpc.estimator import EstimatorConfig
    from quad_mpc.mpc import MpcConfig
    from quad_mpc.trajectories import TRAJECTORY_TYPES
    from quad_sim.params import VehicleParams

    if prefix == ("plant", "mismatch"):
        return {n for n in inspect.signature(VehicleParams.scaled).parameters if n != "self"}
    if prefix == ("controller", "mpc"):
        return {f.name for f in dataclasses.fields(MpcConfig)}
    if prefix == ("controller", "estimator"):
        return {f.name for f in dataclasses.fields(EstimatorConfig)}
    if prefix == ("sensor",):
        return {"indices", "noise_std"}
    if prefix == ("controller",):
        return {"name", "settings"}
    if prefix == ("controller", "settings"):
        return _plugin_keys(resolved.get("controller", {}).get("name", "mpc"))
    if prefix == ("trajectory",):
        cls = TRAJECTORY_TYPES.get(resolved.get("trajectory", {}).get("type"))
        return {f.name for f in dataclasses.fields(cls)} if cls else set()
    return set()


def _plugin_keys(name: Any) -> set[str]:
    """The settings of the controller plugin ``name`` (none if it does not load)."""
    from quad_mpc.controllers import load

    try:
        return set(load(name).Settings.model_fields)
    except ConfigError:
        return set()


def _all_paths(node: Any, prefix: str = "") -> list[str]:
    out = []
    if isinstance(node, Mapping):
        for k, v in node.items():
            out.append(f"{prefix}{k}")
            out.extend(_all_paths(v, f"{prefix}{k}."))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            out.append(f"{prefix}{i}")
            out.extend(_all_paths(v, f"{prefix}{i}."))
    return out


def check_path(resolved: Mapping[str, Any], path: str, where: str) -> None:
    """Raise ConfigError unless ``path`` names a setting of the scenario ``resolved``.

    The message names the closest valid path (difflib over every path of the scenario and
    the schema's optional settings).
    """
    parts = _parts(path)
    node: Any = resolved
    for depth, part in enumerate(parts):
        here = tuple(parts[:depth])
        if isinstance(node, Mapping):
            if part in node:
                node = node[part]
                continue
            if depth == len(parts) - 1 and part in _schema_keys(resolved, here):
                return
        elif isinstance(node, list) and isinstance(part, int) and part < len(node):
            node = node[part]
            continue
        elif isinstance(node, list):
            raise ConfigError(f"{where}: {path!r}: {'.'.join(map(str, here))} is a list of "
                              f"{len(node)} item(s); index it with 0..{len(node) - 1}")
        else:
            raise ConfigError(f"{where}: {path!r}: {'.'.join(map(str, here))} is a value, "
                              "not a mapping")
        known = _all_paths(resolved)
        for pre in (("plant", "mismatch"), ("controller", "mpc"), ("controller", "estimator"),
                    ("controller",), ("controller", "settings"), ("sensor",),
                    ("trajectory",)):
            known += [".".join(pre + (k,)) for k in _schema_keys(resolved, pre)]
        close = difflib.get_close_matches(path, sorted(set(known)), n=1, cutoff=0.5)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        raise ConfigError(f"{where}: unknown parameter path {path!r}{hint}")


def set_path(raw: dict[str, Any], resolved: Mapping[str, Any], path: str, value: Any) -> None:
    """Set ``path`` in the raw scenario mapping ``raw`` (in place). Missing mappings on the way
    are created empty (so a preset still supplies the rest); missing lists are copied from the
    resolved scenario ``resolved`` first (so ``plant.initial_state.2`` keeps the other 11)."""
    parts = _parts(path)
    node: Any = raw
    res: Any = resolved
    for depth, part in enumerate(parts[:-1]):
        res = res[part] if isinstance(res, (Mapping, list)) and _has(res, part) else None
        if isinstance(node, Mapping) and part not in node:
            node[part] = copy.deepcopy(res) if isinstance(res, list) else {}
        node = node[part]
    node[parts[-1]] = copy.deepcopy(value)


def _has(node: Any, part: str | int) -> bool:
    if isinstance(node, Mapping):
        return part in node
    return isinstance(part, int) and part < len(node)
