"""ament_python package quad_mpc: the Python packages quad_mpc (controller, nodes, tools) and
quad_sim (plant). Build with colcon: ``colcon build --base-paths . quad_msgs``."""

from glob import glob

from setuptools import find_packages, setup

PACKAGE = "quad_mpc"
EXECUTABLES = {
    "sim_node": "quad_mpc.ros.entry:sim_node",
    "fleet_node": "quad_mpc.ros.entry:fleet_node",
    "mpc_node": "quad_mpc.ros.entry:mpc_node",
    "reference_node": "quad_mpc.ros.entry:reference_node",
    "recorder_node": "quad_mpc.ros.entry:recorder_node",
    "viewer_node": "quad_mpc.ros.entry:viewer_node",
    "replay": "quad_mpc.tools.entry:replay",
    "analyze": "quad_mpc.tools.entry:analyze",
    "reproduce": "quad_mpc.tools.entry:reproduce",
    "campaign": "quad_mpc.tools.entry:campaign",
}

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(include=["quad_mpc", "quad_mpc.*", "quad_sim", "quad_sim.*"]),
    package_data={"quad_mpc.ros": ["resources/*.xml"]},
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/config", glob("config/*.yaml")),
        (f"share/{PACKAGE}/config/scenarios", glob("config/scenarios/*.yaml")),
        (f"share/{PACKAGE}/config/foxglove", glob("config/foxglove/*.json")),
        (f"share/{PACKAGE}/config/ros", glob("config/ros/*.yaml")),
        (f"share/{PACKAGE}/config/campaigns", glob("config/campaigns/*.yaml")),
    ],
    install_requires=["setuptools"],
    # colcon test picks its pytest step from the "test" extra (ament_python convention).
    extras_require={"test": ["pytest"]},
    zip_safe=False,
    maintainer="quad_mpc maintainers",
    maintainer_email="maintainers@quad-mpc.dev",
    description="Quadcopter linear MPC (OSQP) over ROS 2: plant, controller, reference, recorder.",
    license="Apache-2.0",
    entry_points={"console_scripts": [f"{k} = {v}" for k, v in EXECUTABLES.items()]},
)
