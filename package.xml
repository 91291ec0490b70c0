<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>quad_mpc</name>
  <version>0.1.0</version>
  <description>
    Simulated quadcopter control with linear model predictive control (OSQP) and a Kalman
    estimator: nonlinear 6-DOF plant, MPC, reference, recorder and analysis nodes, reproducing
    Islam, Okasha and Idres, "Dynamics and control of quadcopter using linear model predictive
    control approach".
  </description>
  <maintainer email="maintainers@quad-mpc.dev">quad_mpc maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>quad_msgs</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>tf2_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>rmw_fastrtps_cpp</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-rich</exec_depend>
  <!-- Keys rosdistro does not define (or, for pydantic, whose apt package may be 1.x): the
       project's own rosdep source rosdep/quad_mpc.yaml defines them, see the README. -->
  <exec_depend>python3-osqp-pip</exec_depend>
  <exec_depend>python3-daqp-pip</exec_depend>
  <exec_depend>python3-pydantic2-pip</exec_depend>
  <exec_depend>python3-mcap-pip</exec_depend>
  <exec_depend>python3-mcap-ros2-support-pip</exec_depend>
  <exec_depend>python3-zstandard</exec_depend>
  <exec_depend>python3-lz4</exec_depend>

  <!-- The extras of setup.py (one a feature): installed unless QUAD_MPC_CORE_ONLY=1, e.g.
       `QUAD_MPC_CORE_ONLY=1 rosdep install ...` installs the core alone. -->
  <!-- ltv-nmpc: mpc.model ltv | nmpc -->
  <exec_depend condition="$QUAD_MPC_CORE_ONLY != 1">python3-casadi-pip</exec_depend>
  <!-- compiled: the plant's compiled RK4 sub-steps -->
  <exec_depend condition="$QUAD_MPC_CORE_ONLY != 1">python3-numba-pip</exec_depend>
  <!-- campaigns: Dask runs, Parquet tables -->
  <exec_depend condition="$QUAD_MPC_CORE_ONLY != 1">python3-dask-pip</exec_depend>
  <exec_depend condition="$QUAD_MPC_CORE_ONLY != 1">python3-distributed-pip</exec_depend>
  <exec_depend condition="$QUAD_MPC_CORE_ONLY != 1">python3-pyarrow-pip</exec_depend>
  <!-- viewer: the live view -->
  <exec_depend condition="$QUAD_MPC_CORE_ONLY != 1">python3-foxglove-sdk-pip</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-hypothesis</test_depend>
  <test_depend>python3-rosbags-pip</test_depend>
  <test_depend>python3-tornado</test_depend>
  <test_depend>python3-wheel</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
