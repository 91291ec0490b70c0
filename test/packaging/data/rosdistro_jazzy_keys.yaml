# Excerpt of ros/rosdistro at the commit below, for quad_mpc's rosdep keys only.
# Written by test/packaging/pin_rosdistro.py; do not edit by hand.
rosdistro:
  repository: ros/rosdistro
  commit: 8468e88ccd523427f9131e39d2af0938f1c298b2
  commit_date: '2026-08-22T10:22:07-07:00'
  files:
  - rosdep/base.yaml
  - rosdep/python.yaml
  - jazzy/distribution.yaml
rosdep_keys:
  python3-hypothesis:
    file: rosdep/python.yaml
    ubuntu_noble:
      apt:
      - python3-hypothesis
  python3-matplotlib:
    file: rosdep/python.yaml
    ubuntu_noble:
      apt:
      - python3-matplotlib
  python3-numpy:
    file: rosdep/python.yaml
    ubuntu_noble:
      apt:
      - python3-numpy
  python3-pydantic:
    file: rosdep/python.yaml
    ubuntu_noble:
      apt:
      - python3-pydantic
  python3-pytest:
    file: rosdep/python.yaml
    ubuntu_noble:
      apt:
      - python3-pytest
  python3-rich:
    file: rosdep/python.yaml
    ubuntu_noble:
      apt:
      - python3-rich
  python3-rosbags-pip:
    file: rosdep/python.yaml
    ubuntu_noble:
      pip:
      - rosbags
  python3-scipy:
    file: rosdep/python.yaml
    ubuntu_noble:
      apt:
      - python3-scipy
  python3-tornado:
    file: rosdep/python.yaml
    ubuntu_noble:
      apt:
      - python3-tornado
  python3-wheel:
    file: rosdep/python.yaml
    ubuntu_noble:
      apt:
      - python3-wheel
  python3-yaml:
    file: rosdep/python.yaml
    ubuntu_noble:
      apt:
      - python3-yaml
ros_packages:
  ament_cmake:
    repository: ament_cmake
    release: 2.5.6-2
  ament_index_python:
    repository: ament_index
    release: 1.8.4-1
  builtin_interfaces:
    repository: rcl_interfaces
    release: 2.0.4-1
  diagnostic_msgs:
    repository: common_interfaces
    release: 5.3.8-1
  geometry_msgs:
    repository: common_interfaces
    release: 5.3.8-1
  nav_msgs:
    repository: common_interfaces
    release: 5.3.8-1
  rcl_interfaces:
    repository: rcl_interfaces
    release: 2.0.4-1
  rclpy:
    repository: rclpy
    release: 7.1.11-1
  rmw_fastrtps_cpp:
    repository: rmw_fastrtps
    release: 8.4.4-1
  rosgraph_msgs:
    repository: rcl_interfaces
    release: 2.0.4-1
  rosidl_default_generators:
    repository: rosidl_defaults
    release: 1.6.1-1
  rosidl_default_runtime:
    repository: rosidl_defaults
    release: 1.6.1-1
  std_msgs:
    repository: common_interfaces
    release: 5.3.8-1
  visualization_msgs:
    repository: common_interfaces
    release: 5.3.8-1
undefined:
- ament_python
- python3-casadi-pip
- python3-daqp-pip
- python3-dask-pip
- python3-distributed-pip
- python3-foxglove-sdk-pip
- python3-lz4
- python3-mcap-pip
- python3-mcap-ros2-support-pip
- python3-numba-pip
- python3-osqp-pip
- python3-pyarrow-pip
- python3-pydantic2-pip
- python3-zstandard
