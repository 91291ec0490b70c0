"""Tests of quad_mpc.trajectories, one module per module of the package."""
