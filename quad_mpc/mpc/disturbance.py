"""The disturbance term ``w = Ed d`` of the MPC's prediction model, checked and cached."""

from __future__ import annotations

import math

import numpy as np

from quad_mpc.heading import HeadingFrame
from quad_mpc.linearization import LinearModel, disturbance_matrices, disturbance_size
from quad_mpc.mpc.config import float_array
from quad_sim.errors import ConfigError
from quad_sim.state import NX


class DisturbanceTerm:
    """Maps a disturbance estimate to the per-step additive term of the prediction model.

    Parameters
    ----------
    model : LinearModel
        The prediction model (supplies ``Ed`` for each disturbance model).
    """

    def __init__(self, model: LinearModel) -> None:
        self.model = model
        self._cache: dict[str, np.ndarray] = {}
        self._zero = np.zeros(NX)
        self._zero.setflags(write=False)

    def in_frame(self, disturbance: np.ndarray | None, kind: str,
                 frame: HeadingFrame) -> np.ndarray:
        """The term w, shape (12,), in the heading frame ``frame``.

        Parameters
        ----------
        disturbance : ndarray, shape (nd,), or None
            Disturbance estimate (world axes for the horizontal acceleration of
            ``"acceleration"`` and ``"input_lateral"``).
        kind : {"none", "input", "acceleration", "input_lateral"}
            How the disturbance enters the prediction model.
        frame : HeadingFrame

        Raises
        ------
        ConfigError
            An unknown or undetectable disturbance model, or a disturbance of the wrong size
            or not finite.
        """
        w = self(disturbance, kind)
        if not frame.identity and kind in ("acceleration", "input_lateral"):
            # (validated above) its horizontal components are world axes
            w = self(frame.disturbance_in(np.asarray(disturbance, dtype=float), kind), kind)
        return w

    def __call__(self, disturbance: np.ndarray | None, kind: str) -> np.ndarray:
        """The per-step additive term w = Ed d of the prediction model, shape (12,)."""
        if kind == "output":
            raise ConfigError("the MPC cannot use an 'output' disturbance model (it is not "
                              "detectable for this plant); use 'input_lateral', 'input' or "
                              "'acceleration'")
        cached = self._cache.get(kind)
        if cached is not None and disturbance is not None and cached.shape[1] > 0:
            d = float_array("disturbance", disturbance)
            if d.shape == (cached.shape[1],) and math.isfinite(d.sum()):
                return cached @ d
        nd = disturbance_size(self.model, kind)       # ConfigError for an unknown model
        if nd == 0:
            if disturbance is not None and np.size(disturbance) != 0:
                raise ConfigError(f"disturbance model 'none' takes no disturbance, got "
                                  f"{np.size(disturbance)} values")
            return self._zero
        if disturbance is None:
            raise ConfigError(f"disturbance model {kind!r} needs a disturbance of shape "
                              f"({nd},), got None")
        d = float_array(f"disturbance for model {kind!r}", disturbance)
        if d.shape != (nd,) or not np.all(np.isfinite(d)):
            raise ConfigError(f"disturbance for model {kind!r} must be finite with shape "
                              f"({nd},), got shape {d.shape}")
        ed = self._cache.get(kind)
        if ed is None:
            ed = self._cache[kind] = disturbance_matrices(self.model, kind)[0]
        return ed @ d


__all__ = ["DisturbanceTerm"]
