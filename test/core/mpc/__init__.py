"""Tests of quad_mpc.mpc (a package, so that module names like test_config stay unique)."""
