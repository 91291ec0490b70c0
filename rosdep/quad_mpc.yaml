# quad_mpc's own rosdep source: the keys of package.xml that rosdistro does not define.
#
# Add it once (see the README, "Building in a regular ROS 2 Jazzy workspace"):
#   echo "yaml file://$HOME/ws/src/quad_mpc/rosdep/quad_mpc.yaml" \
#     | sudo tee /etc/ros/rosdep/sources.list.d/50-quad-mpc.list && rosdep update
# The file name sorts after rosdep's 20-default.list, so should rosdistro ever define one of
# these keys, its definition wins (rosdep: the first source that defines a key is used).
#
# rosdep installs pip keys with `pip install -U <package>`, system wide. On Ubuntu 24.04 that
# needs PIP_BREAK_SYSTEM_PACKAGES=1 (rosdep's documented answer to PEP 668).
# test/packaging/test_packaging_rosdep_keys.py checks this file against package.xml and
# against the pinned rosdistro excerpt in test/packaging/data/.

# OSQP 1.x (the sparse QP solver of quad_mpc.mpc). No distribution package.
python3-osqp-pip:
  debian:
    pip:
      packages: [osqp]
  osx:
    pip:
      packages: [osqp]
  ubuntu:
    pip:
      packages: [osqp]

# DAQP (dense QP backend for the condensed problem). No distribution package.
python3-daqp-pip:
  debian:
    pip:
      packages: [daqp]
  osx:
    pip:
      packages: [daqp]
  ubuntu:
    pip:
      packages: [daqp]

# numba (the plant's compiled RK4 sub-steps, quad_sim.kernel). rosdistro's python3-numba is the
# distribution's apt package; pip gives the release the pinned numpy needs.
python3-numba-pip:
  debian:
    pip:
      packages: [numba]
  osx:
    pip:
      packages: [numba]
  ubuntu:
    pip:
      packages: [numba]

# CasADi with IPOPT (nonlinear MPC, symbolic model of the LTV MPC). No distribution package.
python3-casadi-pip:
  debian:
    pip:
      packages: [casadi]
  osx:
    pip:
      packages: [casadi]
  ubuntu:
    pip:
      packages: [casadi]

# pydantic 2 (configuration schema). rosdistro's python3-pydantic resolves to the distribution's
# apt package, whose major version it does not fix; quad_mpc is written against pydantic 2.
# The specifier makes rosdep's "already installed?" probe (`pip show <package>`) miss, so
# `rosdep install` always runs `pip install -U "pydantic>=2"`, which is a no-op once it holds,
# and it also upgrades a 1.x that an apt package brought in.
python3-pydantic2-pip:
  debian:
    pip:
      packages: [pydantic>=2]
  osx:
    pip:
      packages: [pydantic>=2]
  ubuntu:
    pip:
      packages: [pydantic>=2]

# MCAP reader/writer (the recorder's bags). No distribution package.
python3-mcap-pip:
  debian:
    pip:
      packages: [mcap]
  osx:
    pip:
      packages: [mcap]
  ubuntu:
    pip:
      packages: [mcap]

# MCAP ROS 2 message decoding (bag reading and analysis). No distribution package.
python3-mcap-ros2-support-pip:
  debian:
    pip:
      packages: [mcap-ros2-support]
  osx:
    pip:
      packages: [mcap-ros2-support]
  ubuntu:
    pip:
      packages: [mcap-ros2-support]

# Chunk compression of the bags: Debian packages both (and so Ubuntu, which imports Debian's
# archive); rosdistro has no key.
python3-zstandard:
  debian: [python3-zstandard]
  osx:
    pip:
      packages: [zstandard]
  ubuntu: [python3-zstandard]

python3-lz4:
  debian: [python3-lz4]
  osx:
    pip:
      packages: [lz4]
  ubuntu: [python3-lz4]

# Foxglove SDK (viewer_node's WebSocket server). No distribution package.
python3-foxglove-sdk-pip:
  debian:
    pip:
      packages: [foxglove-sdk]
  osx:
    pip:
      packages: [foxglove-sdk]
  ubuntu:
    pip:
      packages: [foxglove-sdk]
# Dask (campaign runs). rosdistro defines no key. distributed requires exactly its own dask
# release (dask>=2026.11.0,<2026.11.1 for distributed 2026.11.0), so both come from PyPI.
python3-dask-pip:
  debian:
    pip:
      packages: [dask]
  osx:
    pip:
      packages: [dask]
  ubuntu:
    pip:
      packages: [dask]

# Dask distributed (the campaign's local cluster and --scheduler). rosdistro defines no key;
# from PyPI together with dask (see above).
python3-distributed-pip:
  debian:
    pip:
      packages: [distributed]
  osx:
    pip:
      packages: [distributed]
  ubuntu:
    pip:
      packages: [distributed]

# Apache Arrow / Parquet (campaign results tables). rosdistro defines no key.
python3-pyarrow-pip:
  debian:
    pip:
      packages: [pyarrow]
  osx:
    pip:
      packages: [pyarrow]
  ubuntu:
    pip:
      packages: [pyarrow]
