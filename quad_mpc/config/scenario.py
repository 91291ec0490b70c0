"""Scenario schema: one YAML file describes an experiment (see docs/configuration.md, which is
generated from this module by ``python -m quad_mpc.config``)."""

from __future__ import annotations

from typing import Annotated, Any

from pydantic import AfterValidator, ConfigDict, Field, PrivateAttr, model_validator

from quad_sim.config.base import Integer, Real, Schema, quantity, validate
from quad_mpc.config.estimator import EstimatorSchema
from quad_mpc.config.files import load_preset
from quad_mpc.config.mpc import MpcSchema
from quad_sim.config.sensor import SensorOutputs
from quad_sim.config.vehicle import MismatchSchema, VehicleSchema
from quad_sim.disturbances import parse_external, parse_input_disturbances

NAME_PATTERN = r"^[A-Za-z0-9_.-]+$"


def _input_disturbances(specs: list) -> list:
    parse_input_disturbances(specs)   # raises ConfigError (a ValueError) naming the problem
    return specs


def _external(specs: list) -> list:
    parse_external(specs)
    return specs


class ControllerSection(Schema):
    """The controller: a plugin by name, a preset (``config/<preset>.yaml``) and overrides."""

    name: str = quantity("mpc", "controller plugin by name (entry-point group "
                         "quad_mpc.controllers; shipped: mpc, pid, lqr; "
                         "docs/guides/controllers.md)",
                         pattern=r"^[a-z][a-z0-9_]*$")
    settings: dict[str, Any] = quantity({}, "the plugin's own settings (its ROS parameters "
                                        "<name>.*); the mpc plugin takes mpc: instead")
    preset: str = quantity("fast", "controller preset: config/<preset>.yaml supplies mpc: and "
                           "estimator: (shipped: paper, fast)", pattern=NAME_PATTERN)
    mpc: dict[str, Any] = quantity({}, "overrides of the preset's mpc settings (keys: the "
                                   "mpc section below)")
    estimator: dict[str, Any] = quantity({}, "overrides of the preset's estimator settings "
                                         "(keys: the estimator section below)")

    def mpc_settings(self) -> tuple[MpcSchema, EstimatorSchema]:
        """The preset merged with the overrides, validated."""
        base = load_preset(self.preset)
        return (validate(MpcSchema, {**base["mpc"], **self.mpc}, "controller.mpc"),
                validate(EstimatorSchema, {**base["estimator"], **self.estimator},
                         "controller.estimator"))

    def plugin_settings(self) -> Any:
        """The plugin's validated settings (None for ``mpc``, whose settings are ``mpc``).

        Raises
        ------
        ConfigError
            Unknown plugin (naming the installed ones), or settings it refuses.
        """
        from quad_mpc.controllers.registry import DEFAULT, load

        cls = load(self.name)
        if self.name == DEFAULT:
            if self.settings:
                raise ValueError("controller.settings: the mpc controller takes its "
                                 "settings from controller.mpc (and the preset)")
            return None
        return validate(cls.Settings, self.settings, f"controller.settings ({self.name})")


class PlantSection(Schema):
    """The simulated plant: model mismatch, integration step, initial state, disturbances."""

    mismatch: MismatchSchema = quantity(MismatchSchema(), "true vehicle = nominal vehicle x "
                                        "these factors (a deliberate model mismatch)")
    dt_internal: Real = quantity(1e-3, "RK4 integration step; divides timing.output_dt", "s",
                                 ge=1e-6, le=1.0)
    initial_state: tuple[Real, ...] = quantity(
        (0.0,) * 12, "initial state x y z vx vy vz phi theta psi p q r (NED/FRD)", "SI",
        min_length=12, max_length=12)
    input_disturbances: Annotated[list[dict[str, Any]], AfterValidator(
        _input_disturbances)] = quantity(
        [], "additive input disturbances, e.g. [{kind: constant, value: [0.1, 0.1, 0.1, "
        "0.1]}]; kinds constant, step, white, sine (quad_sim.disturbances)", "N, N m")
    external: Annotated[list[dict[str, Any]], AfterValidator(_external)] = quantity(
        [], "external force/torque (wind), e.g. [{kind: constant_force, force: [0.5, 0, 0]}] "
        "(quad_sim.disturbances)", "N, N m")


class TrajectorySection(Schema):
    """The reference trajectory: ``type`` plus that type's parameters (docs/trajectories.md)."""

    model_config = ConfigDict(frozen=True, extra="allow")

    type: str = quantity("hover", "trajectory family (quad_mpc.trajectories.TRAJECTORY_TYPES); "
                         "its parameters sit beside it, e.g. {type: circle, radius: 2.0}")


class ReferenceSection(Schema):
    dt: Real = quantity(0.01, "grid step of the published (sampled) reference", "s", ge=1e-4,
                        le=1.0)


class TimingSection(Schema):
    output_dt: Real = quantity(0.01, "state publication grid; divides the control period",
                               "s", ge=1e-4, le=10.0)


class ScenarioSchema(Schema):
    """An experiment: every key optional except ``name``; unknown keys are an error."""

    name: str = Field(description="identifier, [A-Za-z0-9_.-]", pattern=NAME_PATTERN,
                      json_schema_extra={"unit": ""})
    description: str = quantity("", "free text")
    duration: Real = quantity(10.0, "simulated time", "s", gt=0.0, le=1e7)
    seed: Integer = quantity(0, "seed of the plant's and the sensor's randomness", "1", ge=0,
                             le=2 ** 31 - 1)
    controller: ControllerSection = quantity(ControllerSection(), "the controller")
    vehicle: VehicleSchema = quantity(VehicleSchema(), "nominal vehicle = the controller's "
                                      "model")
    plant: PlantSection = quantity(PlantSection(), "the simulated plant")
    sensor: SensorOutputs = quantity(SensorOutputs(), "the sensor")
    trajectory: TrajectorySection = quantity(TrajectorySection(), "the reference trajectory")
    reference: ReferenceSection = quantity(ReferenceSection(), "the published reference")
    timing: TimingSection = quantity(TimingSection(), "publication timing")
    fleet: dict[str, Any] = quantity(
        {}, "fleet form: vehicle name (its namespace /<name>) -> that vehicle's overrides of "
        "this file's seed, description, controller, vehicle, plant, sensor and trajectory "
        "sections ({} for none); every vehicle shares duration, timing and reference, and "
        "flies with its own controller and estimator on one simulated clock "
        "(quad_mpc.fleet)")

    _mpc: MpcSchema = PrivateAttr()
    _estimator: EstimatorSchema = PrivateAttr()
    _plugin: Any = PrivateAttr()

    @property
    def mpc(self) -> MpcSchema:
        """The controller's validated MPC settings (preset + overrides)."""
        return self._mpc

    @property
    def estimator(self) -> EstimatorSchema:
        """The controller's validated estimator settings (preset + overrides)."""
        return self._estimator

    @model_validator(mode="after")
    def _grids_nest(self) -> "ScenarioSchema":
        mpc, self._estimator = self.controller.mpc_settings()
        self._mpc = mpc
        self._plugin = self.controller.plugin_settings()
        steps = mpc.Ts / self.timing.output_dt
        if abs(steps - round(steps)) > 1e-9 or round(steps) < 1:
            raise ValueError(f"timing.output_dt ({self.timing.output_dt}) must divide the "
                             f"control period Ts ({mpc.Ts})")
        int_steps = self.timing.output_dt / self.plant.dt_internal
        if abs(int_steps - round(int_steps)) > 1e-9:
            raise ValueError(f"plant.dt_internal ({self.plant.dt_internal}) must divide "
                             f"timing.output_dt ({self.timing.output_dt})")
        return self


__all__ = ["ControllerSection", "PlantSection", "ScenarioSchema", "TrajectorySection"]
