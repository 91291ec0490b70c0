"""The plant's configuration schema (pydantic v2): the building blocks every section uses
(:mod:`.base`) and the sections of the plant itself, :class:`VehicleSchema` (+
:class:`MismatchSchema`) and :class:`SensorSchema`.

``quad_sim`` validates its runtime objects (``VehicleParams``, ``SensorConfig``) with these;
``quad_mpc.config`` builds the controller's and the scenario's sections on the same base.
"""

from quad_sim.config.base import ConfigError, validate
from quad_sim.config.sensor import SensorOutputs, SensorSchema
from quad_sim.config.vehicle import MismatchSchema, VehicleSchema

__all__ = ["ConfigError", "MismatchSchema", "SensorOutputs", "SensorSchema", "VehicleSchema",
           "validate"]
