"""Console-script entry points of the node executables (what ``ros2 run`` starts).

Before anything of ROS is loaded, the command line is checked: ``-h``/``--help`` prints the
node's usage, parameters (description, default, range; from the configuration schema) and
topics and exits 0, starting no DDS participant and creating no file; a ROS argument
(``-p``, ``--params-file``, ...) outside ``--ros-args`` exits 2 with one line.

Each then blocks SIGINT and SIGTERM *before* the node module (and so rclpy) is imported:
loading rclpy's extension starts threads, and a thread that accepts these signals can take a
Ctrl-C while OSQP has its own SIGINT handler installed during a solve, which then swallows it
(the node would keep running). Blocked everywhere, the signals wait for the one thread that
``main_for`` starts to take them with ``sigwait``; a signal that arrives while the node is
still importing stays pending and stops it as soon as it is up.
"""

from __future__ import annotations

import signal
import sys
from typing import Sequence

from quad_mpc.deps import load_main
from quad_mpc.signals import STOP_SIGNALS


#: ROS arguments that only mean something after --ros-args.
ROS_FLAGS = ("-p", "--param", "--params-file", "-r", "--remap", "--log-level", "-e",
             "--enclave")


def help_text(node: str) -> str:
    """Usage, parameters and topics of ``node`` (ROS-free: from the schema and topic table)."""
    from quad_mpc.config.nodes import NODES
    from quad_mpc.config.params import flatten
    from quad_mpc.topics import NAMESPACE, TOPICS

    spec, problems = NODES[node], []
    if node == "mpc_node":   # every installed controller's settings
        from quad_mpc.controllers.params import help_spec

        spec, problems = help_spec()
    lines = [f"usage: {node} [--ros-args [-p NAME:=VALUE]... [--params-file FILE] "
             "[-r FROM:=TO]...]", "",
             f"{node}: {spec.summary}.", "",
             "Examples:",
             f"  {node} --ros-args --params-file config/ros/fast.yaml",
             f"  {node} --ros-args -p NAME:=VALUE   (arrays: -p NAME:='[1.0, 2.0]')", "",
             "Every node follows the simulator's /clock unless -p use_sim_time:=false is given "
             "(sim_node is the clock).", "",
             "Parameters (ro = read-only at run time):"]
    for p in flatten(spec.schema, writable=spec.writable):
        default = "" if p.dynamic else f"  default {p.default!r}"
        rng = f"  range {p.range_text}" if p.range_text else ""
        flag = "" if p.dynamic else ("  ro" if p.read_only else "  rw")
        name = f"{p.name}<key>" if p.dynamic else p.name
        lines.append(f"  {name}{flag}{default}{rng}")
        lines.append(f"      {p.description}")
    lines += [f"  (controller not loadable: {p})" for p in problems]
    lines += ["", "Topics:", f"  (names in the node's namespace, default {NAMESPACE}: "
              "-r __ns:=/uav2 moves them all; /clock is global)"]
    for kind, roles in (("publishes", spec.publishes), ("subscribes", spec.subscribes)):
        for role in roles:
            lines.append(f"  {kind:10s} {TOPICS.get(role, role)}")
    return "\n".join(lines)


def check_command_line(node: str, argv: Sequence[str]) -> int | None:
    """Exit code for ``--help`` (0) or a misplaced ROS argument (2); None = go on."""
    args = list(argv[1:])
    ros = args.index("--ros-args") if "--ros-args" in args else len(args)
    before = args[:ros]
    if "-h" in before or "--help" in before:
        try:
            print(help_text(node))
        except BrokenPipeError:   # e.g. piped into head
            pass
        return 0
    for arg in before:
        if arg in ROS_FLAGS or arg.startswith(tuple(f + "=" for f in ROS_FLAGS)):
            print(f"{node}: {arg} must come after --ros-args, e.g. {node} --ros-args -p "
                  "NAME:=VALUE", file=sys.stderr)
            return 2
        if ":=" in arg:
            print(f"{node}: {arg!r} is not an argument; parameters go after --ros-args -p, "
                  f"e.g. {node} --ros-args -p {arg}", file=sys.stderr)
            return 2
    return _check_ros_args(node, args[ros + 1:])


def _check_ros_args(node: str, args: list[str]) -> int | None:
    """Params files and -p values that rcl would refuse with a multi-line log: one line."""
    import yaml

    it = iter(args)
    for arg in it:
        if arg == "--":
            break
        if arg in ("-p", "--param"):
            rule = next(it, "")
            name, sep, value = rule.partition(":=")
            problem = None if sep and name else "expected NAME:=VALUE"
            if problem is None:
                try:
                    parsed = yaml.safe_load(value)
                except yaml.YAMLError:
                    parsed = None
                if isinstance(parsed, dict) or (isinstance(parsed, list) and any(
                        isinstance(v, (list, dict)) for v in parsed)):
                    problem = ("a parameter value is a number, a string, a bool or a flat "
                               "array; give a structured value as nested parameters, e.g. "
                               "-p trajectory.radius:=2.0")
            if problem:
                print(f"{node}: -p {rule!r}: {problem}", file=sys.stderr)
                return 2
        elif arg == "--params-file":
            path = next(it, "")
            problem = None
            try:
                with open(path) as f:
                    data = yaml.safe_load(f)
            except OSError as exc:
                problem = exc.strerror or str(exc)
            except yaml.YAMLError as exc:
                problem = f"invalid YAML ({str(exc).splitlines()[0]})"
            else:
                if not isinstance(data, dict) or not all(
                        isinstance(v, dict) and isinstance(v.get("ros__parameters"), dict)
                        for v in data.values()):
                    problem = ("not a ROS params file: expected '<node name or /**>: "
                               "ros__parameters: {name: value, ...}' (see config/ros/*.yaml)")
            if problem:
                print(f"{node}: --params-file {path}: {problem}", file=sys.stderr)
                return 2
    return None


def _run(module: str) -> int:
    code = check_command_line(module, sys.argv)
    if code is not None:
        return code
    signal.pthread_sigmask(signal.SIG_BLOCK, STOP_SIGNALS)
    main = load_main(module, f"quad_mpc.ros.nodes.{module}")
    return main if isinstance(main, int) else main()


def sim_node() -> int:
    """``sim_node``: the plant simulator."""
    return _run("sim_node")


def fleet_node() -> int:
    """``fleet_node``: several vehicles on one clock (one sim_node per vehicle)."""
    return _run("fleet_node")


def mpc_node() -> int:
    """``mpc_node``: estimator and MPC."""
    return _run("mpc_node")


def reference_node() -> int:
    """``reference_node``: the trajectory publisher."""
    return _run("reference_node")


def recorder_node() -> int:
    """``recorder_node``: the MCAP recorder."""
    return _run("recorder_node")


def viewer_node() -> int:
    """``viewer_node``: the live view over the Foxglove WebSocket protocol."""
    return _run("viewer_node")
