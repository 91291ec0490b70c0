"""Fleet scenarios: several vehicles in one graph, each with its own controller and estimator,
on one simulated clock (ROS-free).

A fleet file is a scenario file (:mod:`quad_mpc.scenario`) with a ``fleet`` section: vehicle
name -> that vehicle's overrides of the file's other sections. Each vehicle's scenario is the
file without ``fleet``, with its section merged in (mappings key by key, lists and scalars
replaced; a trajectory of another ``type`` replaces the file's one). Example (three vehicles,
phase-shifted on one circle)::

    name: fleet_circle
    duration: 20.0
    controller: {preset: fast}
    trajectory: {type: circle, radius: 2.0, omega: 0.3}
    fleet:
      uav1: {plant: {initial_state: [0, 2, -4, 0, 0, 0, 0, 0, 0, 0, 0, 0]}}
      uav2: {trajectory: {phase: 2.0943951}, seed: 2, plant: {initial_state: [...]}}
      uav3: {trajectory: {phase: 4.1887902}, seed: 3, plant: {initial_state: [...]}}

A vehicle's name is its namespace (``uav2`` -> ``/uav2/state``, ...: :mod:`quad_mpc.topics`).
The vehicles share what one clock needs: ``duration``, ``timing``, ``reference`` and the
control period (``mpc.Ts``). Each vehicle's scenario is a complete scenario of its own: flown
alone (:func:`quad_mpc.closed_loop.run`) it gives the numbers it gives in the fleet, bit for bit
(the fleet simulator steps one :class:`quad_sim.simulator.Simulator` per vehicle).

Bad input is one :class:`~quad_sim.errors.ConfigError` before anything starts: a vehicle name
that is not one ROS name token, two vehicles of the same name (also ``uav1`` and ``/uav1``; a
YAML key given twice is refused by :func:`quad_mpc.config.files.load_yaml`), a vehicle whose
section is missing (``uav2:`` with nothing: give ``{}`` for no overrides), a key a vehicle may not
override, a vehicle whose scenario is invalid (the message names ``fleet.<vehicle>``), and
vehicles with different control periods.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterator, Mapping

from quad_mpc.config.scenario import ScenarioSchema
from quad_mpc.config.files import config_dir, load_yaml
from quad_mpc.scenario import Scenario, resolve_files
from quad_mpc.topics import namespace as vehicle_namespace
from quad_sim.errors import ConfigError

__all__ = ["Fleet", "VEHICLE_KEYS", "load_scenario", "merge"]

#: The sections a vehicle may override; the others are shared by the fleet (one clock).
VEHICLE_KEYS = ("description", "seed", "controller", "vehicle", "plant", "sensor",
                "trajectory")


def merge(base: Mapping[str, Any], override: Mapping[str, Any]) -> dict[str, Any]:
    """``base`` with ``override`` laid over it: mappings merged key by key, anything else
    (lists, scalars) replaced; a ``trajectory`` of another ``type`` replaces the base's."""
    out = copy.deepcopy(dict(base))
    for key, value in override.items():
        old = out.get(key)
        if isinstance(old, Mapping) and isinstance(value, Mapping):
            other_type = key == "trajectory" and "type" in value and value["type"] != old.get(
                "type")
            out[key] = copy.deepcopy(dict(value)) if other_type else merge(old, value)
        else:
            out[key] = copy.deepcopy(value)
    return out


@dataclass(frozen=True)
class Fleet:
    """A validated fleet: its vehicles' namespaces and complete scenarios, in file order.

    Attributes
    ----------
    name : str
        The fleet's name (its bag's name); vehicle ``v``'s scenario is named ``<name>_<v>``.
    description : str
    vehicles : tuple of (str, Scenario)
        (namespace, e.g. ``"/uav1"``, scenario) per vehicle.
    """

    name: str
    description: str
    vehicles: tuple[tuple[str, Scenario], ...]

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_mapping(cls, data: Mapping[str, Any]) -> "Fleet":
        """Validate a fleet mapping (a scenario mapping with a ``fleet`` section).

        Raises
        ------
        ConfigError
            One line naming what is wrong (see the module docstring).
        """
        if not isinstance(data, Mapping):
            raise ConfigError(f"a fleet scenario must be a mapping, got {type(data).__name__}")
        sections = data.get("fleet")
        name = str(data.get("name", ""))
        if not isinstance(sections, Mapping) or not sections:
            raise ConfigError(f"fleet scenario {name!r}: fleet must map each vehicle name to "
                              f"its section (e.g. fleet: {{uav1: {{}}, uav2: {{seed: 2}}}}), "
                              f"got {sections!r}")
        base = {k: v for k, v in data.items() if k != "fleet"}
        base_name = Scenario.from_mapping(base).name   # the shared sections are valid alone
        vehicles: list[tuple[str, Scenario]] = []
        seen: dict[str, str] = {}
        for key, section in sections.items():
            try:
                ns = vehicle_namespace(key)
            except ValueError as exc:
                raise ConfigError(f"fleet: {exc}") from None
            if ns in seen:
                raise ConfigError(f"fleet: vehicles {seen[ns]!r} and {key!r} have the same "
                                  f"namespace {ns}: every vehicle needs its own name")
            seen[ns] = str(key)
            where = f"fleet.{ns[1:]}"
            if section is None:
                raise ConfigError(f"{where}: the vehicle's section is missing (give its "
                                  "overrides, or {} for none)")
            if not isinstance(section, Mapping):
                raise ConfigError(f"{where}: a vehicle's section must be a mapping of "
                                  f"overrides, got {type(section).__name__} {section!r}")
            others = sorted(map(str, set(section) - set(VEHICLE_KEYS)))
            if others:
                known = set(ScenarioSchema.model_fields)
                what = ("cannot differ between vehicles" if set(others) <= known
                        else "is not a scenario section")
                raise ConfigError(f"{where}: {', '.join(map(repr, others))} {what} (a vehicle "
                                  f"may override {', '.join(VEHICLE_KEYS)}; duration, timing "
                                  "and reference are the fleet's)")
            merged = merge(base, section)
            merged["name"] = f"{base_name}_{ns[1:]}"
            try:
                scenario = Scenario.from_mapping(merged)
            except ConfigError as exc:
                raise ConfigError(f"{where}: {exc}") from None
            vehicles.append((ns, scenario))
        first_ns, first = vehicles[0]
        for ns, s in vehicles[1:]:
            if not math.isclose(s.control_period, first.control_period, rel_tol=0.0,
                                abs_tol=1e-12):
                raise ConfigError(f"fleet.{ns[1:]}: control period mpc.Ts {s.control_period} s"
                                  f" differs from {first_ns[1:]}'s {first.control_period} s "
                                  "(the vehicles of a fleet step on one lockstep clock)")
        return cls(base_name, str(data.get("description", "")), tuple(vehicles))

    @classmethod
    def load(cls, path_or_name: str | Path) -> "Fleet":
        """From a YAML path, or the name of a file in ``config/scenarios/``."""
        found = load_scenario(path_or_name)
        if not isinstance(found, Fleet):
            raise ConfigError(f"{path_or_name}: not a fleet scenario (no fleet section)")
        return found

    # ------------------------------------------------------------------ access
    def __iter__(self) -> Iterator[tuple[str, Scenario]]:
        return iter(self.vehicles)

    def __len__(self) -> int:
        return len(self.vehicles)

    @property
    def namespaces(self) -> list[str]:
        return [ns for ns, _ in self.vehicles]

    def vehicle(self, namespace: str) -> Scenario:
        """The scenario of the vehicle ``namespace`` (``uav2`` or ``/uav2``)."""
        ns = vehicle_namespace(namespace)
        for key, scenario in self.vehicles:
            if key == ns:
                return scenario
        raise ConfigError(f"fleet {self.name!r} has no vehicle {ns} (vehicles: "
                          f"{', '.join(self.namespaces)})")

    @property
    def first(self) -> Scenario:
        """The first vehicle's scenario: what the vehicles share (duration, periods) is its."""
        return self.vehicles[0][1]

    @property
    def duration(self) -> float:
        return self.first.duration

    @property
    def control_period(self) -> float:
        return self.first.control_period

    @property
    def n_steps(self) -> int:
        return self.first.n_steps

    def to_mapping(self) -> dict[str, Any]:
        """Every vehicle's complete scenario, by vehicle name (what a bag's metadata holds)."""
        return {"name": self.name, "description": self.description,
                "fleet": {ns[1:]: s.to_mapping() for ns, s in self.vehicles}}


def load_scenario(path_or_name: str | Path) -> Scenario | Fleet:
    """A scenario or a fleet (a file with a ``fleet`` section) from a YAML path, or the name
    of a file in ``config/scenarios/``; relative ``file:`` entries of trajectories are made
    absolute against the file's folder."""
    p = Path(path_or_name)
    if not p.suffix:
        p = config_dir() / "scenarios" / f"{path_or_name}.yaml"
    data = load_yaml(p)
    if "fleet" not in data:
        return Scenario.load(p)
    base = p.resolve().parent
    if isinstance(data.get("trajectory"), Mapping):
        data["trajectory"] = resolve_files(data["trajectory"], base)
    sections = data.get("fleet")
    if isinstance(sections, Mapping):
        data["fleet"] = {k: ({**v, "trajectory": resolve_files(v["trajectory"], base)}
                             if isinstance(v, Mapping) and isinstance(v.get("trajectory"),
                                                                      Mapping) else v)
                         for k, v in sections.items()}
    return Fleet.from_mapping(data)
