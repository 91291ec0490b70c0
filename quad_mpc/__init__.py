"""quad_mpc: linear MPC of a simulated quadcopter over ROS 2 (core, nodes, tools)."""

__version__ = "0.1.0"
