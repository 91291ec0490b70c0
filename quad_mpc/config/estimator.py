"""Estimator schema: the Kalman filter's disturbance model and noise covariances."""

from __future__ import annotations

import math
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import BeforeValidator, Field, model_validator

from quad_sim.config.base import Real, Schema, quantity

Variance = Annotated[Real, Field(gt=0.0)]


def _as_tuple(value: Any) -> Any:
    """A single number is kept as a 1-tuple (broadcast by the estimator to the model's size)."""
    return (value,) if np.isscalar(value) and not isinstance(value, str) else value


Variances = Annotated[tuple[Variance, ...], BeforeValidator(_as_tuple)]


class EstimatorSchema(Schema):
    """Settings of the Kalman estimator (quad_mpc.estimator.KalmanEstimator)."""

    disturbance_model: Literal["none", "input", "acceleration", "input_lateral",
                               "output"] = quantity(
        "input_lateral", "constant disturbance states appended to the state: input (offset-free on "
        "u), acceleration, input_lateral (input + world-horizontal acceleration: offset-free "
        "on u and under a side force), none; output is refused for this plant (not "
        "detectable)")
    process_noise: Variances = quantity(
        (1e-6, 1e-6, 1e-6, 1e-4, 1e-4, 1e-4, 1e-6, 1e-6, 1e-6, 1e-3, 1e-3, 1e-3),
        "diagonal of the per-step process-noise covariance Q on the 12 states (1 value = "
        "all)", "squared state units", min_length=1)
    disturbance_noise: Variances = quantity(
        (1e-2,), "diagonal of the per-step random-walk covariance of the disturbance states "
        "(1 value = all, except the lateral pair of input_lateral, which takes 3e-3 of it)",
        "N^2, (N m)^2 or (m/s^2)^2", min_length=1)
    measurement_noise: Variances = quantity(
        (1e-4, 1e-4, 1e-4, 1e-5, 1e-5, 1e-5),
        "diagonal of the measurement-noise covariance R, one per measured output (1 value = "
        "all)", "m^2, rad^2", min_length=1)
    yaw_frame_threshold: Real = quantity(
        0.1, "heading frame re-centred on the estimated yaw when more than this away; 0 = off "
        "(one linearization yaw, the paper)", "rad", ge=0.0, le=math.pi)

    @model_validator(mode="after")
    def _sizes(self) -> "EstimatorSchema":
        if len(self.process_noise) not in (1, 12):
            raise ValueError(f"process_noise must have 1 or 12 entries, got "
                             f"{len(self.process_noise)}")
        return self


__all__ = ["EstimatorSchema"]
