"""ament_python package quad_mpc: the Python packages quad_mpc (controller, nodes, tools) and
quad_sim (plant). Build with colcon: ``colcon build --base-paths . quad_msgs``."""

from glob import glob

from setuptools import find_packages, setup

PACKAGE = "quad_mpc"
#: Tools whose SIGINT/SIGTERM must end them with 128 + signum whenever they arrive.
HOLD_SIGNALS_FIRST = ("reproduce", "replay")

# The console-script wrapper that colcon's `setup.py develop`/`install` writes: setuptools'
# own, with one block first. setuptools' wrapper spends 0.1 s idle (over 0.5 s at load 12)
# importing importlib.metadata and scanning the installed distributions before any project
# code runs; a Ctrl-C meanwhile ended `reproduce` in a KeyboardInterrupt traceback and a
# SIGTERM killed it outright. For the tools above, the block holds both signals from the
# wrapper's first line; quad_mpc.tools.entry picks up what it held
# (quad_mpc.signals.held_signals). The block is written out, not imported, so that the signals
# are held before the first import runs. (pip's own wrappers import the entry directly; there
# the entry holds them itself.)
# Where setuptools keeps that template differs between versions (newer ones dropped
# easy_install): without it the wrappers stay setuptools' own and the entry holds the signals
# itself, a little later; the build never fails for it.
try:
    from setuptools.command.easy_install import ScriptWriter as _ScriptWriter
    _TEMPLATE = _ScriptWriter.template
except (ImportError, AttributeError):
    _ScriptWriter = _TEMPLATE = None
if isinstance(_TEMPLATE, str) and "_Held" not in _TEMPLATE:
    _ScriptWriter.template = (
        "# EASY-INSTALL-ENTRY-SCRIPT: %(spec)r,%(group)r,%(name)r\n"
        f"if %(name)r in {HOLD_SIGNALS_FIRST!r}:\n"
        "    import signal as _signal\n"
        "\n"
        "    class _Held(list):\n"
        "        \"\"\"Remembers SIGINT/SIGTERM; quad_mpc.tools.entry acts on them.\"\"\"\n"
        "\n"
        "        def __call__(self, signum, frame):\n"
        "            self.append(signum)\n"
        "\n"
        "    _signal.signal(_signal.SIGINT, _Held())\n"
        "    _signal.signal(_signal.SIGTERM, _signal.getsignal(_signal.SIGINT))\n"
        + _TEMPLATE.split("\n", 1)[1])

#: The Python packages of the core install: the four nodes, the hover MPC, bags, analysis and
#: `reproduce` of Table 2 (beside ROS 2 Jazzy itself: rclpy and the message packages, from ROS
#: or, in this repository, from requirements.txt's wheels). Versions: constraints.txt.
CORE = ["numpy", "scipy", "osqp", "daqp", "mcap", "mcap-ros2-support", "zstandard", "lz4",
        "pyyaml", "matplotlib", "pydantic", "rich"]
#: One extra a feature, and the tests' packages. requirements.txt (what scripts/bootstrap.sh
#: installs) holds the core and every extra; a feature whose extra is missing says which
#: (quad_mpc.deps.EXTRA_OF, checked against this by test/packaging/test_packaging_extras.py).
EXTRAS = {
    "ltv-nmpc": ["casadi"],                          # mpc.model ltv | nmpc (and their EKF)
    "compiled": ["numba"],                           # the plant's compiled RK4 sub-steps
    "campaigns": ["dask", "distributed", "pyarrow"],  # campaign: Dask runs, Parquet tables
    "viewer": ["foxglove-sdk"],                      # viewer_node, the live view
    # colcon test picks its pytest step from the "test" extra (ament_python convention).
    "test": ["pytest", "hypothesis", "rosbags", "tornado", "wheel"],
}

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
    "lockstep-check": "quad_mpc.tools.entry:lockstep_check",
    "controller-bench": "quad_mpc.tools.entry:controller_bench",
}

#: Controller plugins of this package (other packages register theirs the same way).
CONTROLLERS = {
    "mpc": "quad_mpc.controllers.mpc:MpcController",
    "pid": "quad_mpc.controllers.pid:CascadedPid",
    "lqr": "quad_mpc.controllers.lqr:HoverLqr",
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
        (f"share/{PACKAGE}/config/rviz", glob("config/rviz/*.rviz")),
        (f"share/{PACKAGE}/config/ros", glob("config/ros/*.yaml")),
        (f"share/{PACKAGE}/config/campaigns", glob("config/campaigns/*.yaml")),
    ],
    install_requires=["setuptools", *CORE],
    extras_require=EXTRAS,
    zip_safe=False,
    maintainer="quad_mpc maintainers",
    maintainer_email="maintainers@quad-mpc.dev",
    description="Quadcopter linear MPC (OSQP) over ROS 2: plant, controller, reference, recorder.",
    license="Apache-2.0",
    entry_points={"console_scripts": [f"{k} = {v}" for k, v in EXECUTABLES.items()],
                  # installing the package makes the fixtures of quad_mpc.testing available
                  "pytest11": ["quad_mpc = quad_mpc.testing.plugin"],
                  # quad_mpc.controllers.registry: the controllers mpc_node can fly
                  "quad_mpc.controllers": [f"{k} = {v}" for k, v in CONTROLLERS.items()]},
)
