"""Reference trajectories (ROS-free): the paper's section 4 references and more.

Every trajectory is a :class:`Trajectory` (``base``): ``sample(t)`` returns the reference
position, velocity, acceleration, yaw and yaw rate at time ``t`` (analytic derivatives where
they exist), ``sample_many(times)`` does the same vectorized. World frame NED (z down), SI
units, yaw in rad. Before ``t0`` a trajectory holds its start, after its end its end point.

One family a module: ``circle``, ``helix``, ``complex_helix``, ``figure_eight``,
``lissajous`` (on the shared machinery of ``analytic``), ``setpoint`` (setpoint, hover,
setpoint sequence) and ``waypoints`` (on ``point_list``). :class:`SampledTrajectory`
(``base``) is a trajectory on a uniform time grid (what goes over the wire);
``Trajectory.discretize(dt)`` builds one, on the grid of ``grid``, and sampling it at a grid
time returns the stored numbers bit for bit. ``make_trajectory(spec)`` (``factory``) builds any
trajectory from a plain mapping (scenario YAML) and accepts what ``to_spec()`` returns;
``check_limits`` (``limits``) compares one with vehicle limits; ``splice`` (``switching``)
joins the old and new reference of a run-time switch. See docs/trajectories.md.
"""

from quad_mpc.trajectories.base import (SampledTrajectory, Trajectory, TrajectorySample,
                                        TrajectorySamples)
from quad_mpc.trajectories.circle import Circle
from quad_mpc.trajectories.complex_helix import ComplexHelix
from quad_mpc.trajectories.factory import TRAJECTORY_TYPES, make_trajectory
from quad_mpc.trajectories.figure_eight import FigureEight
from quad_mpc.trajectories.grid import MAX_GRID_POINTS, grid_size, reference_duration
from quad_mpc.trajectories.helix import Helix
from quad_mpc.trajectories.limits import LimitViolation, check_limits
from quad_mpc.trajectories.lissajous import Lissajous
from quad_mpc.trajectories.setpoint import Hover, Setpoint, SetpointSequence
from quad_mpc.trajectories.switching import published_span, sample_reference, splice
from quad_mpc.trajectories.waypoints import Waypoints, load_waypoints_file

__all__ = [
    "TrajectorySample", "TrajectorySamples", "Trajectory", "Circle", "Helix", "ComplexHelix",
    "Setpoint", "Hover", "SetpointSequence", "FigureEight", "Lissajous", "Waypoints",
    "SampledTrajectory", "LimitViolation", "make_trajectory", "load_waypoints_file",
    "check_limits", "TRAJECTORY_TYPES", "MAX_GRID_POINTS", "grid_size", "reference_duration",
    "published_span", "sample_reference", "splice",
]
