"""Scenario files: one YAML describes an experiment (vehicle, mismatch, disturbances, sensor,
trajectory, controller, timing); both the ROS nodes and the in-process loop build their core
objects from it through the same functions, so both paths compute the same numbers.

The keys, types, units, ranges and defaults are those of
:class:`quad_mpc.config.scenario.ScenarioSchema`; their reference is ``docs/configuration.md``
(generated from it). Example::

    name: circle_paper
    duration: 62.83
    controller: {preset: paper, mpc: {N: 30}}
    plant: {mismatch: {mass: 1.1}, input_disturbances: [{kind: constant, value: 0.1}]}
    trajectory: {type: circle}
"""

from __future__ import annotations

import copy
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import numpy as np
import yaml

from quad_mpc.config.base import build, validate
from quad_mpc.config.scenario import ScenarioSchema
from quad_sim.errors import ConfigError
from quad_sim.params import VehicleParams

def config_dir() -> Path:
    """The project's ``config/`` directory (source tree, else the installed share dir)."""
    here = Path(__file__).resolve().parent.parent / "config"
    if here.is_dir():
        return here
    try:
        from ament_index_python.packages import get_package_share_directory

        return Path(get_package_share_directory("quad_mpc")) / "config"
    except Exception as exc:  # noqa: BLE001 - any lookup failure means "not installed"
        raise ConfigError(f"cannot find quad_mpc's config directory: {exc}") from None


class _UniqueKeyLoader(yaml.SafeLoader):
    """safe_load that refuses a key given twice in one mapping (PyYAML keeps the last one
    silently: two fleet vehicles of the same name would become one)."""

    def construct_mapping(self, node, deep=False):  # noqa: ANN001 - PyYAML's signature
        seen: dict[Any, Any] = {}
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=True)
            try:
                first = seen.setdefault(key, key_node.start_mark.line + 1)
            except TypeError:   # an unhashable key: PyYAML's own error follows
                continue
            if first != key_node.start_mark.line + 1:
                raise ConfigError(f"line {key_node.start_mark.line + 1}: key {key!r} is "
                                  f"given twice in one mapping (first on line {first})")
        return super().construct_mapping(node, deep=deep)


def load_yaml(path: str | Path) -> dict:
    """Read a YAML mapping with a clear error for missing files, syntax errors and keys given
    twice in one mapping."""
    p = Path(path)
    try:
        data = yaml.load(p.read_text(), Loader=_UniqueKeyLoader)  # noqa: S506 - a SafeLoader
    except FileNotFoundError:
        raise ConfigError(f"{p}: no such file") from None
    except ConfigError as exc:
        raise ConfigError(f"{p}: {exc}") from None
    except yaml.YAMLError as exc:
        raise ConfigError(f"{p}: invalid YAML: {exc}") from None
    if not isinstance(data, Mapping):
        raise ConfigError(f"{p}: expected a mapping at the top level")
    return dict(data)


def load_preset(name: str) -> dict:
    """``config/<name>.yaml``'s ``mpc:`` and ``estimator:`` sections."""
    if not re.fullmatch(r"[A-Za-z0-9_.-]+", str(name)):
        raise ConfigError(f"controller preset must be a plain name, got {name!r}")
    path = config_dir() / f"{name}.yaml"
    if not path.is_file():
        known = sorted(p.stem for p in config_dir().glob("*.yaml"))
        raise ConfigError(f"unknown controller preset {name!r}; known: {known}")
    data = load_yaml(path)
    return {"mpc": dict(data.get("mpc") or {}), "estimator": dict(data.get("estimator") or {})}


@dataclass(frozen=True)
class Scenario:
    """A validated experiment description (see the module docstring for the YAML schema)."""

    name: str
    description: str = ""
    duration: float = 10.0
    seed: int = 0
    preset: str = "fast"
    mpc: Mapping[str, Any] = field(default_factory=dict)
    estimator: Mapping[str, Any] = field(default_factory=dict)
    vehicle: VehicleParams = field(default_factory=VehicleParams)
    mismatch: Mapping[str, float] = field(default_factory=dict)
    dt_internal: float = 1e-3
    initial_state: tuple[float, ...] = (0.0,) * 12
    input_disturbances: tuple[Mapping[str, Any], ...] = ()
    external: tuple[Mapping[str, Any], ...] = ()
    sensor_indices: tuple[int, ...] = (0, 1, 2, 6, 7, 8)
    sensor_noise_std: tuple[float, ...] | None = None
    trajectory: Mapping[str, Any] = field(default_factory=lambda: {"type": "hover"})
    reference_dt: float = 0.01
    output_dt: float = 0.01

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_mapping(cls, data: Mapping[str, Any]) -> "Scenario":
        """Validate a scenario mapping (e.g. parsed YAML) against
        :class:`~quad_mpc.config.scenario.ScenarioSchema` and build it.

        Raises
        ------
        ConfigError
            One line naming the key path, the value and what is allowed.
        """
        if not isinstance(data, Mapping):
            raise ConfigError(f"a scenario must be a mapping, got {type(data).__name__}")
        if data.get("fleet"):
            raise ConfigError(f"scenario {data.get('name', '')!r} is a fleet (it has a fleet "
                              "section): load it with quad_mpc.fleet.load_scenario or "
                              "Fleet.from_mapping")
        return cls.from_schema(validate(ScenarioSchema, data, ""))

    @classmethod
    def from_schema(cls, valid: ScenarioSchema) -> "Scenario":
        """The scenario of a validated schema (the core objects are built once, here)."""
        plant, ctrl = valid.plant, valid.controller
        noise = valid.sensor.noise_std
        from quad_mpc.estimator import EstimatorConfig
        from quad_mpc.mpc import MpcConfig

        configs = (build(MpcConfig, valid.mpc), build(EstimatorConfig, valid.estimator))
        scenario = cls(
            name=valid.name, description=valid.description, duration=valid.duration,
            seed=valid.seed, preset=ctrl.preset, mpc=configs[0].to_dict(),
            estimator=configs[1].to_dict(),
            vehicle=build(VehicleParams, valid.vehicle),
            mismatch=plant.mismatch.model_dump(exclude_unset=True),
            dt_internal=plant.dt_internal, initial_state=plant.initial_state,
            input_disturbances=tuple(dict(d) for d in plant.input_disturbances),
            external=tuple(dict(d) for d in plant.external),
            sensor_indices=valid.sensor.indices,
            sensor_noise_std=(noise,) * len(valid.sensor.indices)
            if isinstance(noise, float) else noise,
            trajectory=valid.trajectory.model_dump(),
            reference_dt=valid.reference.dt, output_dt=valid.timing.output_dt)
        object.__setattr__(scenario, "_configs", configs)
        scenario._build_core()
        return scenario

    @classmethod
    def load(cls, path_or_name: str | Path) -> "Scenario":
        """From a YAML path, or the name of a file in ``config/scenarios/``."""
        p = Path(path_or_name)
        if not p.suffix:
            p = config_dir() / "scenarios" / f"{path_or_name}.yaml"
        data = load_yaml(p)
        if isinstance(data.get("trajectory"), Mapping):
            data["trajectory"] = resolve_files(data["trajectory"], p.resolve().parent)
        return cls.from_mapping(data)

    def with_changes(self, **changes: Any) -> "Scenario":
        """A copy with some top-level fields replaced (validated again)."""
        import dataclasses

        return self.from_mapping(dataclasses.replace(self, **changes).to_mapping())

    def with_mpc(self, **overrides: Any) -> "Scenario":
        return self.with_changes(mpc={**self.mpc, **overrides})

    def validate(self) -> None:
        """Validate against the schema again (from_mapping already did)."""
        self.from_mapping(self.to_mapping())

    def _build_core(self) -> None:
        """Build every core object once so a bad scenario fails here, with the reason."""
        self.build_plant()
        self.build_sensor()
        self.build_trajectory()

    # ------------------------------------------------------------------ core objects
    def _validated(self) -> tuple:
        configs = self.__dict__.get("_configs")
        if configs is None:   # built directly, not through from_mapping: validate once
            configs = self.from_mapping(self.to_mapping())._configs
            object.__setattr__(self, "_configs", configs)
        return configs

    def mpc_config(self):
        """The validated :class:`~quad_mpc.mpc.MpcConfig` (built once, not per call)."""
        return self._validated()[0]

    def estimator_config(self):
        """The validated :class:`~quad_mpc.estimator.EstimatorConfig` (built once)."""
        return self._validated()[1]

    @property
    def control_period(self) -> float:
        return float(self.mpc_config().Ts)

    @property
    def n_steps(self) -> int:
        """Number of control steps: the run covers [0, n_steps * Ts]."""
        return int(math.ceil(self.duration / self.control_period - 1e-9))

    def plant_params(self) -> VehicleParams:
        """The true vehicle: nominal parameters scaled by the mismatch factors."""
        return self.vehicle.scaled(**self.mismatch) if self.mismatch else self.vehicle

    def build_plant(self):
        from quad_sim.plant import Plant

        return Plant(self.plant_params(), dt_internal=self.dt_internal,
                     input_disturbances=self.input_disturbances, external=self.external,
                     seed=self.seed)

    def build_sensor(self):
        from quad_sim.sensor import Sensor

        return Sensor(indices=self.sensor_indices, noise_std=self.sensor_noise_std,
                      seed=self.seed)

    def build_trajectory(self):
        from quad_mpc.trajectories import make_trajectory

        return make_trajectory(self.trajectory)

    def build_reference(self):
        """The sampled reference that goes over the wire: covers the run plus one horizon."""
        from quad_mpc.trajectories import reference_duration

        cfg = self.mpc_config()
        return self.build_trajectory().discretize(
            self.reference_dt, duration=reference_duration(self.duration, cfg.N, cfg.Ts))

    def build_pipeline(self):
        """The controller pipeline (estimator + MPC) on the nominal vehicle."""
        from quad_mpc.pipeline import ControlPipeline

        return ControlPipeline(self.vehicle, self.mpc_config(), self.estimator_config(),
                               self.sensor_indices, deterministic=True)

    # ------------------------------------------------------------------ export
    def to_mapping(self) -> dict:
        """The scenario as a plain mapping that :meth:`from_mapping` accepts."""
        return {
            "name": self.name,
            "description": self.description,
            "duration": self.duration,
            "seed": self.seed,
            "controller": {"preset": self.preset, "mpc": copy.deepcopy(dict(self.mpc)),
                           "estimator": copy.deepcopy(dict(self.estimator))},
            "vehicle": self.vehicle.to_dict(),
            "plant": {"mismatch": dict(self.mismatch), "dt_internal": self.dt_internal,
                      "initial_state": list(self.initial_state),
                      "input_disturbances": [dict(d) for d in self.input_disturbances],
                      "external": [dict(d) for d in self.external]},
            "sensor": {"indices": list(self.sensor_indices),
                       **({"noise_std": list(self.sensor_noise_std)}
                          if self.sensor_noise_std is not None else {})},
            "trajectory": copy.deepcopy(dict(self.trajectory)),
            "reference": {"dt": self.reference_dt},
            "timing": {"output_dt": self.output_dt},
        }

    def to_yaml(self) -> str:
        return yaml.safe_dump(plain(self.to_mapping()), sort_keys=False)


def resolve_files(spec: Any, base: Path) -> Any:
    """``spec`` with every relative ``file:`` (at any depth, e.g. in switching segments) made
    absolute against ``base``, the scenario file's folder, so that the scenario means the same
    from any working directory and on the wire to reference_node."""
    if isinstance(spec, Mapping):
        out = {k: resolve_files(v, base) for k, v in spec.items()}
        f = out.get("file")
        if isinstance(f, str) and f and not Path(f).expanduser().is_absolute():
            out["file"] = str(base / f)
        return out
    if isinstance(spec, list):
        return [resolve_files(v, base) for v in spec]
    return spec


def plain(obj: Any) -> Any:
    """numpy scalars/arrays and tuples -> plain Python for YAML/JSON."""
    if isinstance(obj, Mapping):
        return {str(k): plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [plain(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    return obj
