"""quad_sim: ROS-free nonlinear 6-DOF quadcopter plant (NED/FRD, SI units)."""

from quad_sim.errors import ConfigError, ModelValidityError, QuadError
from quad_sim.params import PAPER_VEHICLE, VehicleParams

__all__ = ["ConfigError", "ModelValidityError", "QuadError", "PAPER_VEHICLE", "VehicleParams"]
