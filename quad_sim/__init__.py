"""quad_sim: ROS-free nonlinear 6-DOF quadcopter plant (NED/FRD, SI units)."""

from typing import Any

from quad_sim.errors import ConfigError, ModelValidityError, QuadError


def __getattr__(name: str) -> Any:
    # Lazy: quad_sim.params validates through quad_mpc.config, which imports quad_sim.errors.
    if name in ("PAPER_VEHICLE", "VehicleParams"):
        from quad_sim import params

        return getattr(params, name)
    raise AttributeError(f"module 'quad_sim' has no attribute {name!r}")


__all__ = ["ConfigError", "ModelValidityError", "QuadError", "PAPER_VEHICLE", "VehicleParams"]
