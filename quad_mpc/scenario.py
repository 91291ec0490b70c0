"""Scenario files: one YAML describes an experiment (vehicle, mismatch, disturbances, sensor,
trajectory, controller, timing); both the ROS nodes and the in-process loop build their core
objects from it through the same functions, so both paths compute the same numbers.

Schema (every key optional except ``name``; unknown keys are an error)::

    name: circle_paper                  # identifier, [A-Za-z0-9_.-]
    description: free text
    duration: 62.83                     # simulated time [s], > 0
    seed: 0                             # plant/sensor randomness, >= 0
    controller:
      preset: paper                     # config/<preset>.yaml supplies mpc: and estimator:
      mpc: {N: 30}                      # overrides of the preset (quad_mpc.mpc.MpcConfig keys)
      estimator: {disturbance_model: input}
    vehicle: {mass: 0.65, ...}          # nominal vehicle = the controller's model (VehicleParams)
    plant:
      mismatch: {mass: 1.1, inertia: 1.0, kf: 1.0, km: 1.0, drag: 1.0}  # true = nominal x factor
      dt_internal: 0.001                # RK4 step [s]
      initial_state: [12 numbers]       # default: at rest at the origin
      input_disturbances: [{kind: constant, value: [0.1, 0.1, 0.1, 0.1]}]
      external: [{kind: constant_force, force: [0.5, 0, 0]}]
    sensor: {indices: [0, 1, 2, 6, 7, 8], noise_std: [0, 0, 0, 0, 0, 0]}
    trajectory: {type: circle}          # quad_mpc.trajectories.make_trajectory spec
    reference: {dt: 0.01}               # grid of the published reference [s]
    timing: {output_dt: 0.01}           # state publication grid [s]; divides the control period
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

from quad_sim.errors import ConfigError, QuadError
from quad_sim.params import VehicleParams

_TOP_KEYS = {"name", "description", "duration", "seed", "controller", "vehicle", "plant",
             "sensor", "trajectory", "reference", "timing"}
_PLANT_KEYS = {"mismatch", "dt_internal", "initial_state", "input_disturbances", "external"}
_MISMATCH_KEYS = {"mass", "inertia", "kf", "km", "drag"}
_SENSOR_KEYS = {"indices", "noise_std"}
_CONTROLLER_KEYS = {"preset", "mpc", "estimator"}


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


def _check_keys(where: str, data: Any, allowed: set[str]) -> dict:
    if data is None:
        return {}
    if not isinstance(data, Mapping):
        raise ConfigError(f"{where} must be a mapping, got {type(data).__name__}")
    unknown = set(data) - allowed
    if unknown:
        raise ConfigError(f"{where}: unknown key(s) {sorted(unknown)}; allowed: {sorted(allowed)}")
    return dict(data)


def _number(where: str, value: Any, positive: bool = True, minimum: float = -math.inf) -> float:
    if isinstance(value, bool):
        raise ConfigError(f"{where} must be a number, got {value!r}")
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ConfigError(f"{where} must be a number, got {value!r}") from None
    if not math.isfinite(v) or (positive and v <= 0.0):
        raise ConfigError(f"{where} must be finite{' and > 0' if positive else ''}, got {value!r}")
    if v < minimum:
        raise ConfigError(f"{where} must be >= {minimum:g}, got {value!r}")
    return v


def load_yaml(path: str | Path) -> dict:
    """Read a YAML mapping with a clear error for missing files and syntax errors."""
    p = Path(path)
    try:
        data = yaml.safe_load(p.read_text())
    except FileNotFoundError:
        raise ConfigError(f"{p}: no such file") from None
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
        """Validate a scenario mapping (e.g. parsed YAML) and build it.

        Raises
        ------
        ConfigError
            For anything wrong, with the offending key where known; type errors deep inside
            (a list where a number belongs, ...) are reported as ConfigError too.
        """
        try:
            return cls._from_mapping(data)
        except QuadError:
            raise
        except (TypeError, ValueError, OverflowError, ArithmeticError, KeyError) as exc:
            name = data.get("name") if isinstance(data, Mapping) else None
            raise ConfigError(f"scenario {name!r}: a value has the wrong type or range "
                              f"({type(exc).__name__}: {exc}); see the schema in "
                              "quad_mpc/scenario.py") from None

    @classmethod
    def _from_mapping(cls, data: Mapping[str, Any]) -> "Scenario":
        top = _check_keys("scenario", data, _TOP_KEYS)
        name = top.get("name")
        if not isinstance(name, str) or not re.fullmatch(r"[A-Za-z0-9_.-]+", name):
            raise ConfigError(f"scenario name must match [A-Za-z0-9_.-]+, got {name!r}")
        ctrl = _check_keys("controller", top.get("controller"), _CONTROLLER_KEYS)
        preset = str(ctrl.get("preset", "fast"))
        base = load_preset(preset)
        for key in ("mpc", "estimator"):
            if ctrl.get(key) is not None and not isinstance(ctrl.get(key), Mapping):
                raise ConfigError(f"controller.{key} must be a mapping of settings, got "
                                  f"{ctrl.get(key)!r}")
        mpc = {**base["mpc"], **(ctrl.get("mpc") or {})}
        est = {**base["estimator"], **(ctrl.get("estimator") or {})}
        plant = _check_keys("plant", top.get("plant"), _PLANT_KEYS)
        mismatch = _check_keys("plant.mismatch", plant.get("mismatch"), _MISMATCH_KEYS)
        mismatch = {k: _number(f"plant.mismatch.{k}", v) for k, v in mismatch.items()}
        x0 = plant.get("initial_state", [0.0] * 12)
        if not isinstance(x0, (list, tuple)) or len(x0) != 12:
            raise ConfigError(f"plant.initial_state must be a list of 12 numbers, got {x0!r}")
        x0 = tuple(_number(f"plant.initial_state[{i}]", v, positive=False)
                   for i, v in enumerate(x0))
        sensor = _check_keys("sensor", top.get("sensor"), _SENSOR_KEYS)
        indices = sensor.get("indices", (0, 1, 2, 6, 7, 8))
        if not isinstance(indices, (list, tuple)) or not all(
                isinstance(i, int) and not isinstance(i, bool) for i in indices):
            raise ConfigError(f"sensor.indices must be a list of integers 0..11, got "
                              f"{indices!r}")
        indices = tuple(indices)
        noise = sensor.get("noise_std")
        noise = None if noise is None else tuple(
            _number(f"sensor.noise_std[{i}]", v, positive=False) for i, v in enumerate(noise))
        timing = _check_keys("timing", top.get("timing"), {"output_dt"})
        ref = _check_keys("reference", top.get("reference"), {"dt"})
        for key in ("input_disturbances", "external"):
            if not isinstance(plant.get(key, []), (list, tuple)):
                raise ConfigError(f"plant.{key} must be a list of mappings")
        scenario = cls(
            name=name,
            description=str(top.get("description", "")),
            duration=_number("duration", top.get("duration", 10.0)),
            seed=_int("seed", top.get("seed", 0)),
            preset=preset,
            mpc=mpc,
            estimator=est,
            vehicle=VehicleParams.from_mapping(top.get("vehicle")),
            mismatch=mismatch,
            dt_internal=_number("plant.dt_internal", plant.get("dt_internal", 1e-3),
                                minimum=1e-6),
            initial_state=x0,
            input_disturbances=tuple(dict(d) for d in plant.get("input_disturbances", [])),
            external=tuple(dict(d) for d in plant.get("external", [])),
            sensor_indices=indices,
            sensor_noise_std=noise,
            trajectory=dict(_check_keys("trajectory", top.get("trajectory", {"type": "hover"}),
                                        set(top.get("trajectory") or {"type": 0}))),
            reference_dt=_number("reference.dt", ref.get("dt", 0.01), minimum=1e-4),
            output_dt=_number("timing.output_dt", timing.get("output_dt", 0.01), minimum=1e-4),
        )
        scenario.validate()
        return scenario

    @classmethod
    def load(cls, path_or_name: str | Path) -> "Scenario":
        """From a YAML path, or the name of a file in ``config/scenarios/``."""
        p = Path(path_or_name)
        if not p.suffix:
            p = config_dir() / "scenarios" / f"{path_or_name}.yaml"
        data = load_yaml(p)
        if isinstance(data.get("trajectory"), Mapping):
            data["trajectory"] = _resolve_files(data["trajectory"], p.resolve().parent)
        return cls.from_mapping(data)

    def with_changes(self, **changes: Any) -> "Scenario":
        """A copy with some top-level fields replaced (validated again)."""
        import dataclasses

        new = dataclasses.replace(self, **changes)
        new.validate()
        return new

    def with_mpc(self, **overrides: Any) -> "Scenario":
        return self.with_changes(mpc={**self.mpc, **overrides})

    def validate(self) -> None:
        """Build every core object once so a bad scenario fails here, with the reason."""
        self.mpc_config()
        self.estimator_config()
        self.build_plant()
        self.build_sensor()
        self.build_trajectory()
        ts = self.control_period
        steps = ts / self.output_dt
        if abs(steps - round(steps)) > 1e-9 or round(steps) < 1:
            raise ConfigError(f"timing.output_dt ({self.output_dt}) must divide the control "
                              f"period Ts ({ts})")
        int_steps = self.output_dt / self.dt_internal
        if abs(int_steps - round(int_steps)) > 1e-9:
            raise ConfigError(f"plant.dt_internal ({self.dt_internal}) must divide "
                              f"timing.output_dt ({self.output_dt})")

    # ------------------------------------------------------------------ core objects
    def mpc_config(self):
        from quad_mpc.mpc import MpcConfig

        return MpcConfig.from_mapping(self.mpc)

    def estimator_config(self):
        from quad_mpc.estimator import EstimatorConfig

        return EstimatorConfig.from_mapping(self.estimator)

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
        return yaml.safe_dump(_plain(self.to_mapping()), sort_keys=False)


def _resolve_files(spec: Any, base: Path) -> Any:
    """``spec`` with every relative ``file:`` (at any depth, e.g. in switching segments) made
    absolute against ``base``, the scenario file's folder, so that the scenario means the same
    from any working directory and on the wire to reference_node."""
    if isinstance(spec, Mapping):
        out = {k: _resolve_files(v, base) for k, v in spec.items()}
        f = out.get("file")
        if isinstance(f, str) and f and not Path(f).expanduser().is_absolute():
            out["file"] = str(base / f)
        return out
    if isinstance(spec, list):
        return [_resolve_files(v, base) for v in spec]
    return spec


def _int(where: str, value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 0:
        raise ConfigError(f"{where} must be a non-negative integer, got {value!r}")
    return int(value)


def _plain(obj: Any) -> Any:
    """numpy scalars/arrays and tuples -> plain Python for YAML/JSON."""
    if isinstance(obj, Mapping):
        return {str(k): _plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_plain(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    return obj
