"""Heading frame: the linear model re-used at any yaw by turning the world's horizontal axes.

The hover linearization depends on the yaw of its operating point only through the horizontal
axes: with T(a) the rotation by ``a`` of (x, y) and of (vx, vy),

    A(psi_m + a) = T(a) A(psi_m) T(a)^T,    B(psi_m + a) = T(a) B(psi_m)

(exact; checked in test/core/test_heading.py). So the model built at yaw ``psi_m`` is the exact
linearization at yaw ``psi_m + a`` in coordinates whose horizontal axes are turned by ``a``:
x_h = T(a)^T x, psi_h = psi - a. Roll, pitch, body rates and the inputs are body quantities and
do not change. The estimator and the MPC both work in such a frame and re-centre it on the current
yaw when they drift more than ``yaw_frame_threshold`` from it. Without this, the hover model at
yaw 0 drives a vehicle holding a setpoint at yaw 1 rad or more away (measured: 446 m off after
20 s at 1 rad, out of the model's validity at pi/2).

Everything here is in NED/FRD, SI units, angles in rad. ``a`` is :attr:`HeadingFrame.angle`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from quad_sim.errors import ConfigError
from quad_sim.state import NX, PSI, VX, VY, X, Y

#: Disturbance model -> the indices of its world-horizontal pair (turned with the frame); the
#: other components are body quantities (see quad_mpc.linearization.disturbance_matrices).
_WORLD_XY = {"acceleration": (0, 1), "input_lateral": (4, 5)}


def wrap(angle: float) -> float:
    """Wrap an angle [rad] to (-pi, pi] (a float, without numpy overhead)."""
    return math.pi - math.fmod(math.fmod(math.pi - angle, 2.0 * math.pi) + 2.0 * math.pi,
                               2.0 * math.pi)


def wrap_array(angle: np.ndarray | float) -> np.ndarray | float:
    """Wrap angles [rad] to (-pi, pi] (arrays)."""
    return np.pi - np.mod(np.pi - angle, 2.0 * np.pi)


def wrap_float(angle: float) -> float:
    """:func:`wrap_array` of one angle on Python floats: the same numbers bit for bit
    (Python's ``%`` and ``np.mod`` are both fmod with the divisor's sign), without numpy's
    per-call overhead."""
    return math.pi - (math.pi - float(angle)) % (2.0 * math.pi)


@dataclass(frozen=True)
class HeadingFrame:
    """Coordinates whose horizontal axes are turned by ``angle`` [rad] about the world z axis.

    Immutable: :meth:`followed` returns a new frame, so a snapshot of an object holding one is
    a real copy. ``angle == 0`` is the identity (no arithmetic at all, bit for bit).
    """

    angle: float = 0.0

    @property
    def identity(self) -> bool:
        return self.angle == 0.0

    def followed(self, yaw_offset: float, threshold: float) -> "HeadingFrame":
        """The frame re-centred on ``yaw_offset`` (the current yaw minus the model's yaw, rad)
        if it is more than ``threshold`` away from this one, else this frame."""
        if threshold <= 0.0 or abs(wrap(yaw_offset - self.angle)) <= threshold:
            return self
        return HeadingFrame(wrap(yaw_offset))

    # ------------------------------------------------------------------ rotations
    def _turn(self, a: np.ndarray, i: int, j: int, sign: float) -> None:
        """In place: components (i, j) along the last axis turned by sign * angle."""
        c, s = math.cos(self.angle), sign * math.sin(self.angle)
        ai, aj = a[..., i].copy(), a[..., j]
        a[..., i] = c * ai - s * aj
        a[..., j] = s * ai + c * aj

    def states_in(self, x: np.ndarray) -> np.ndarray:
        """World states (..., 12) -> frame states: (x, y), (vx, vy) turned by -angle,
        psi - angle."""
        out = np.array(x, dtype=float)
        if self.identity:
            return out
        self._turn(out, X, Y, -1.0)
        self._turn(out, VX, VY, -1.0)
        out[..., PSI] -= self.angle
        return out

    def states_out(self, x_h: np.ndarray) -> np.ndarray:
        """Inverse of :meth:`states_in`."""
        out = np.array(x_h, dtype=float)
        if self.identity:
            return out
        self._turn(out, X, Y, 1.0)
        self._turn(out, VX, VY, 1.0)
        out[..., PSI] += self.angle
        return out

    def vectors_in(self, v: np.ndarray) -> np.ndarray:
        """World vectors (..., 3) (positions, velocities, accelerations) -> frame."""
        out = np.array(v, dtype=float)
        if not self.identity:
            self._turn(out, 0, 1, -1.0)
        return out

    def vectors_out(self, v_h: np.ndarray) -> np.ndarray:
        """Inverse of :meth:`vectors_in`."""
        out = np.array(v_h, dtype=float)
        if not self.identity:
            self._turn(out, 0, 1, 1.0)
        return out

    def disturbance_in(self, d: np.ndarray, kind: str) -> np.ndarray:
        """A disturbance estimate (see linearization.disturbance_matrices) -> frame. Input
        disturbances are body quantities; of the acceleration disturbance (dvx, dvy, dvz,
        dp, dq, dr) the first two are world-horizontal, of ``"input_lateral"`` the last two."""
        out = np.array(d, dtype=float)
        if not self.identity and kind in _WORLD_XY:
            self._turn(out, *_WORLD_XY[kind], -1.0)
        return out

    def disturbance_out(self, d_h: np.ndarray, kind: str) -> np.ndarray:
        """Inverse of :meth:`disturbance_in`."""
        out = np.array(d_h, dtype=float)
        if not self.identity and kind in _WORLD_XY:
            self._turn(out, *_WORLD_XY[kind], 1.0)
        return out

    def measurement_in(self, y: np.ndarray, measured: Sequence[int]) -> np.ndarray:
        """Measured outputs ``x[measured]`` -> frame (needs both or neither of x, y and of vx,
        vy among ``measured``: see :func:`check_measured`)."""
        if self.identity:
            return np.array(y, dtype=float)
        full = np.zeros(NX)
        full[list(measured)] = y
        return self.states_in(full)[list(measured)]


def check_measured(measured: Sequence[int]) -> str | None:
    """Why a heading frame cannot turn these measured outputs, or None if it can."""
    for a, b in ((X, Y), (VX, VY)):
        if (a in measured) != (b in measured):
            return (f"measured outputs {sorted(measured)} hold only one of the state indices "
                    f"{a} and {b}; a heading frame needs both or neither")
    return None


class HeadingReference:
    """A reference (``sample_many``) seen from a heading frame: samples turned into it."""

    def __init__(self, reference: Any, frame: HeadingFrame) -> None:
        self.reference = reference
        self.frame = frame

    def sample_many(self, times: np.ndarray) -> Any:
        s = self.reference.sample_many(times)
        f = self.frame
        try:
            return _Samples(f.vectors_in(s.position), f.vectors_in(s.velocity),
                            f.vectors_in(s.acceleration),
                            np.asarray(s.yaw, dtype=float) - f.angle)
        except (TypeError, ValueError, IndexError, AttributeError) as exc:
            raise ConfigError(f"reference samples cannot be used: {exc}") from None


@dataclass(frozen=True)
class _Samples:
    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    yaw: np.ndarray
