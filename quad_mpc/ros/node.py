"""What every quad_mpc node shares: the Jazzy-style ``main()``, parameter declaration with
descriptors, and clean shutdown.

Shutdown: SIGINT and SIGTERM only set a flag (rclpy's own handlers are disabled), so the spin
loop returns and the node's :meth:`QuadNode.on_stop` still runs with a live context -- the
controller can publish its final safe command and the recorder can close its bag complete --
before ``destroy_node`` and ``rclpy.try_shutdown``. Exit code 0, no traceback.
"""

from __future__ import annotations

import os
import sys
import threading
import time
from pathlib import Path
from typing import Any, Callable, Sequence

import rclpy
from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                SetParametersResult)
from rclpy._rclpy_pybind11 import RCLError
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from quad_mpc import diagnostics
from quad_mpc.ros.dds import configure_dds
from quad_mpc.ros.serve import serve
from quad_mpc.signals import signals_set
from quad_sim.errors import ConfigError
from quad_mpc.stamps import Cause, Pairing, StampGuard, clip
from quad_mpc.topics import NAMESPACE

#: How long [s] a node name may be seen twice in the graph before it counts as two live nodes
#: (longer than the DDS lease of the loopback profile, 3 s: a killed node's entry goes by then).
TWIN_GRACE = 5.0

#: Executor used by the nodes: "events" (rclpy.experimental.EventsExecutor, measured ~2.5x faster
#: round trips here, see bench/) or "single" (SingleThreadedExecutor).
EXECUTOR_ENV = "QUAD_MPC_EXECUTOR"
#: "1" in a node process's environment: it serves one run after another (quad_mpc.ros.serve).
SERVE_ENV = "QUAD_MPC_SERVE"
#: [s wall] between two /diagnostics messages of a node (diagnostic_updater's default, 1 Hz).
DIAGNOSTICS_PERIOD = 1.0


def descriptor(p: Any) -> ParameterDescriptor:
    """The ParameterDescriptor of a :class:`quad_mpc.config.params.ParamSpec`.

    A float parameter is dynamically typed so that ``-p duration:=10`` (an integer) is
    accepted, and so is one whose default is an empty array; the schema then checks and
    converts it.
    """
    is_float = isinstance(p.default, float)
    # An empty array default has no element type for rclpy to infer: dynamic, the schema
    # checks the value (e.g. viewer_node's vehicles).
    empty = isinstance(p.default, (list, tuple)) and not p.default
    desc = ParameterDescriptor(description=p.description, read_only=p.read_only,
                               additional_constraints=p.range_text,
                               dynamic_typing=is_float or empty)
    if p.low is not None and not isinstance(p.default, bool):
        if isinstance(p.default, int):
            desc.integer_range = [IntegerRange(from_value=int(p.low), to_value=int(p.high),
                                               step=0)]
        elif is_float:
            desc.floating_point_range = [FloatingPointRange(
                from_value=float(p.low), to_value=float(p.high), step=0.0)]
    return desc


def cli_parameter_names(args: Sequence[str]) -> set[str]:
    """Names given with ``-p``/``--param`` inside ``--ros-args`` (``node:name`` -> name)."""
    names, inside = set(), False
    it = iter(args)
    for arg in it:
        if arg == "--ros-args":
            inside = True
        elif arg == "--":
            inside = False
        elif inside and arg in ("-p", "--param"):
            rule = next(it, "")
            name = rule.split(":=", 1)[0]
            names.add(name.rsplit(":", 1)[-1])
    return names


def check_overrides(node: str, overrides: set[str], declared: set[str],
                    args: Sequence[str], foreign: tuple[str, ...] = ()) -> None:
    """Refuse parameters nobody declares, and ``-p`` of parameters this node does not.

    A params file with the ``/**:`` wildcard holds every node's parameters, so a name another
    node declares is ignored when it comes from a file (as ROS does), but refused when given
    to this node with ``-p``, unless it starts with one of ``foreign``: the parameters of
    other nodes of the same process (a ``-p`` reaches every node of a process).
    """
    import difflib

    from quad_mpc.config.nodes import NODES
    from quad_mpc.config.params import flatten
    from quad_sim.errors import ConfigError

    everyone = {p.name for spec in NODES.values() for p in flatten(spec.schema)}
    prefixes = tuple(p.name for spec in NODES.values() for p in flatten(spec.schema)
                     if p.dynamic)
    cli = cli_parameter_names(args)
    for name in sorted(overrides - declared):
        known_elsewhere = name in everyone or name.startswith(prefixes)
        if known_elsewhere and (name not in cli or name.startswith(foreign)):
            continue
        close = difflib.get_close_matches(name, sorted(declared), n=3, cutoff=0.5)
        where = ("is not a parameter of " + node) if known_elsewhere else "is not a parameter"
        hint = f"; closest: {', '.join(close)}" if close else ""
        raise ConfigError(f"{name!r} {where}{hint} (all of them: {node} --help)")


class QuadNode(Node):
    """Base class: parameter helpers, a stop hook and an exit code."""

    #: The command line the node was started with (for the -p checks).
    cli_args: Sequence[str] = ()
    #: A served run's own ROS arguments (quad_mpc.ros.serve), instead of the process's.
    run_args: list[str] | None = None

    #: Follow the simulator's /clock unless use_sim_time is given (sim_node: it is the clock).
    sim_time_default = True

    def __init__(self, name: str, foreign: Sequence[str] = (), **kwargs: Any) -> None:
        # The vehicle's default namespace; -r __ns:=/uav2 (or namespace=) moves the node and
        # all its (relative) topic names.
        kwargs.setdefault("namespace", NAMESPACE)
        if QuadNode.run_args is not None:
            kwargs.setdefault("cli_args", QuadNode.run_args)
            kwargs.setdefault("use_global_arguments", False)
        super().__init__(name, **kwargs)
        self.foreign = tuple(foreign)   # parameters of the other nodes of this process
        #: Nodes of the same process that main_for spins, stops and destroys with this one.
        self.companions: list[QuadNode] = []
        self.kind = name              # the executable's node name (before any remapping)
        self._quiet_until: dict[str, float] = {}   # log key -> monotonic time it may log again
        self.schema: Any = None
        self.open_prefixes: tuple[str, ...] = ()
        if self.sim_time_default and "use_sim_time" not in self._parameter_overrides:
            from rclpy.parameter import Parameter

            self.set_parameters([Parameter("use_sim_time", value=True)])
        self.finished = False      # set True to end spinning (e.g. a run reached its duration)
        self.exit_code = 0
        self.qos_events: dict[str, int] = {}   # "<topic> <event>" -> count (logged at stop)
        self._twins_since: float | None = None
        self._start_diagnostics()

    # ------------------------------------------------------------------ QoS events
    def watch(self, topic: str, on_lost: Callable[[], None] | None = None,
              on_deadline: Callable[[], None] | None = None) -> SubscriptionEventCallbacks:
        """QoS event callbacks for a subscription to ``topic``, counted in ``qos_events``.

        ``on_lost`` runs when the last publisher goes away (its node stopped, or its process
        died and the DDS participant lease ran out); this needs no QoS agreement with the
        publisher, unlike liveliness. ``on_deadline`` runs on every requested-deadline miss
        (only with a subscription QoS that requests a deadline). rclpy's default
        incompatible-QoS warning stays on.

        rclpy's ``message_lost`` event (the DDS SAMPLE_LOST status) is deliberately not armed:
        with the Jazzy rmw_fastrtps of these wheels (8.4.3), taking that event while samples are
        being lost is an AB-BA deadlock between the executor (``take_event`` holds the event
        mutex, then wants the reader's) and the Fast DDS receive thread (``on_sample_lost``
        holds the reader's, then wants the event mutex); fixed upstream in ros2/rmw_fastrtps
        PR 890, not in these wheels. Measured: a sim_node under a 50,000-control flood hung
        for good in 2 of 10 runs (gdb: both threads in those two calls; docs/reliability.md). Lost
        samples are counted from what the messages carry instead: stamp grids (measurements),
        reference revisions, and sequence numbers (controls).
        """
        def count(event: str) -> None:
            key = f"{topic} {event}"
            self.qos_events[key] = self.qos_events.get(key, 0) + 1

        def matched(info) -> None:
            if info.current_count == 0 and info.current_count_change < 0:
                count("publishers lost")
                if on_lost is not None:
                    on_lost()

        def deadline(info) -> None:   # noqa: ARG001 - the totals are in qos_events
            count("deadline missed")
            if on_deadline is not None:
                on_deadline()

        return SubscriptionEventCallbacks(matched=matched, deadline=deadline)

    # ------------------------------------------------------------------ /diagnostics
    def diagnose(self, task: str, callback: Callable[[diagnostics.TaskStatus], None]) -> None:
        """Report task ``task`` on /diagnostics as ``"<node>: <task>"``: ``callback(status)``
        fills in a :class:`quad_mpc.diagnostics.TaskStatus` once a second (wall time), from the
        node's counters, off the lockstep path."""
        self.diagnostics.add(task, callback)

    def _start_diagnostics(self) -> None:
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.clock import Clock, ClockType
        from rclpy.qos import QoSProfile

        from quad_mpc.topics import NAMES

        vehicle = self.get_namespace().strip("/")
        self.diagnostics = diagnostics.Updater(self.get_name(), hardware_id=vehicle)
        self._qos_increase = diagnostics.Increase()
        self.diagnose("qos", self._qos_status)
        # diagnostic_updater's QoS (depth 10, reliable, volatile); wall time, so the rate
        # stays 1 Hz however fast simulated time runs, and stamps on the node's clock.
        self._pub_diagnostics = self.create_publisher(DiagnosticArray, NAMES["diagnostics"],
                                                      QoSProfile(depth=10))
        self.create_timer(DIAGNOSTICS_PERIOD, self.publish_diagnostics,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))

    def publish_diagnostics(self) -> None:
        """Run the diagnostic tasks and publish their statuses (the 1 Hz timer calls it)."""
        from quad_mpc.ros.conversions import diagnostics_to_msg

        self._pub_diagnostics.publish(diagnostics_to_msg(
            self.diagnostics.update(), self.get_clock().now().nanoseconds))

    def _qos_status(self, status: diagnostics.TaskStatus) -> None:
        """The QoS events of the node's subscriptions (:meth:`watch`): a deadline missed in
        the last period is a WARN."""
        missed = sum(n for key, n in self.qos_events.items() if key.endswith("deadline missed"))
        for key, n in sorted(self.qos_events.items()):
            status.add(key, n)
        if self._qos_increase(missed):
            status.summary(diagnostics.WARN, "QoS deadline missed")
        else:
            status.summary(diagnostics.OK, "no QoS deadline missed recently")

    # ------------------------------------------------------------------ graph
    def twins(self, *names: str | None) -> list[str] | None:
        """The fully qualified node names among ``names`` that more than one node of the graph
        has had for :data:`TWIN_GRACE` seconds (ROS allows twins, with a warning: two
        vehicles given the same namespace make them). ``[]``: none; None: a twin is seen, but
        not for that long yet (a node killed moments ago stays in the graph until its DDS
        lease runs out, 3 s with the project's profile)."""
        graph = [f"{ns.rstrip('/')}/{n}" for n, ns in self.get_node_names_and_namespaces()]
        seen = [name for name in dict.fromkeys(names) if name and graph.count(name) > 1]
        if not seen:
            self._twins_since = None
            return []
        now = time.monotonic()
        if self._twins_since is None:
            self._twins_since = now
            self.get_logger().warning(f"more than one node named {' and '.join(seen)} in the "
                                      f"graph; waiting up to {TWIN_GRACE} s for it to go")
        return seen if now - self._twins_since >= TWIN_GRACE else None

    # ------------------------------------------------------------------ logging
    def quiet(self, key: str, period: float = 1.0) -> bool:
        """True if a line of kind ``key`` was logged less than ``period`` s ago; else False,
        and the next ``period`` s are quiet for it.

        Called before the line is built: rclpy's own ``throttle_duration_sec`` decides only
        after the message is formatted and the caller's frame inspected, which measured
        1.4-8 ms per suppressed call here (a flood of 5,000 rejected messages took a
        simulator 7 s, and starved its timers)."""
        now = time.monotonic()
        if now < self._quiet_until.get(key, 0.0):
            return True
        self._quiet_until[key] = now + period
        return False

    # ------------------------------------------------------------------ received stamps
    def stamp_ok(self, guard: StampGuard, what: str, stamp_ns: int, now_ns: int | None = None,
                 **kwargs: Any) -> bool:
        """``guard.check`` on a received message's stamp; a rejection is logged (throttled,
        at most 1 KB). Returns True if the message may be used."""
        cause = guard.check(stamp_ns, now_ns, **kwargs)
        if cause is None:
            return True
        self.report_rejection(guard, what, cause, stamp_ns, now_ns)
        return False

    def paired_ok(self, guard: StampGuard, pairing: Pairing, what: str, token: int,
                  stamp: Any) -> bool:
        """The run-token check in front of the stamp rules: a message from outside the node's
        pairing is counted (``foreign``) in ``guard`` and logged (throttled, at most 1 KB).
        Returns True if the message is from the partner (or the node accepts any)."""
        if not pairing.foreign(token):
            return True
        guard.reject(Cause.FOREIGN)
        self.report_rejection(guard, what, Cause.FOREIGN, stamp.sec * 1_000_000_000
                              + stamp.nanosec, token=token, pairing=pairing)
        return False

    def report_rejection(self, guard: StampGuard, what: str, cause: Cause, stamp_ns: int,
                         now_ns: int | None = None, *, token: int | None = None,
                         pairing: Pairing | None = None) -> None:
        """Log a rejection ``guard`` counted already (throttled per kind, at most 1 KB)."""
        if self.quiet(f"{what} {cause.value}"):
            return
        if cause is Cause.FOREIGN:
            sec, nsec = divmod(int(stamp_ns), 1_000_000_000)
            paired = pairing.token if pairing is not None and pairing.paired else "none"
            text = (f"{what} from another run rejected: foreign (token {token}, paired with "
                    f"{paired}; stamp {sec} s {nsec} ns; {guard.counts[Cause.FOREIGN.value]} "
                    f"foreign so far, {guard.rejected} in all)")
        else:
            text = (f"{what} stamped {stamp_ns} ns rejected: {cause.value} (last accepted "
                    f"{guard.last_ns} ns, clock {now_ns} ns; {guard.counts[cause.value]} "
                    f"{cause.value} so far, {guard.rejected} in all)")
        self.get_logger().warning(clip(text))

    # ------------------------------------------------------------------ parameters
    def declare_schema(self, node: str | None = None, values: Any = None,
                       spec: Any = None) -> Any:
        """Declare every parameter of the node's schema (quad_mpc.config.nodes.NODES) and
        return the validated parameters (a schema instance).

        Descriptions, units, ranges and read-only flags come from the schema; nested
        overrides under an open prefix (``trajectory.<key>``,
        ``plant.input_disturbances.<i>.<key>``) are declared as given. An override no node
        declares, or a ``-p`` of a parameter this node does not declare, is a ConfigError
        naming the closest declared parameters. ``spec`` replaces the node's NodeSpec
        (``mpc_node`` with a controller plugin's section, quad_mpc.controllers.params).
        """
        from quad_sim.config.base import validate
        from quad_mpc.config.nodes import NODES
        from quad_mpc.config.params import flatten, unflatten

        spec = spec or NODES[node or self.kind]
        specs = flatten(spec.schema, values=values, writable=spec.writable)
        static = {p.name for p in specs if not p.dynamic}
        self.open_prefixes = tuple(p.name for p in specs if p.dynamic)
        self.schema = spec.schema
        declared: dict[str, Any] = {}
        for p in specs:
            if not p.dynamic:
                declared[p.name] = self._declare_checked(p.name, p.default, descriptor(p))
                continue
            for name in sorted(self._parameter_overrides):
                if name.startswith(p.name) and name not in static:
                    declared[name] = self._declare_checked(name, None, ParameterDescriptor(
                        description=p.description, read_only=p.read_only,
                        dynamic_typing=True))
        check_overrides(self.get_name(), set(self._parameter_overrides),
                        set(declared) | {"use_sim_time"}, self.cli_args, self.foreign)
        return validate(spec.schema, unflatten(declared, spec.schema), "")

    def _declare_checked(self, name: str, default: Any, desc: ParameterDescriptor) -> Any:
        from rclpy.exceptions import ParameterException

        from quad_sim.errors import ConfigError

        try:
            return self.declare_parameter(name, default, desc).value
        except (ParameterException, TypeError, ValueError) as exc:
            from rclpy.exceptions import InvalidParameterTypeException
            from rclpy.parameter import Parameter

            from quad_mpc.config.params import wrong_value

            given = self._parameter_overrides.get(name)
            shown = given.value if given is not None else default
            allowed = desc.additional_constraints or "see --help"
            if isinstance(exc, InvalidParameterTypeException):
                expected = Parameter.Type(desc.type).name if desc.type else None
                raise ConfigError(wrong_value(name, shown, expected, allowed)) from None
            raise ConfigError(f"{name}: {exc} (got {shown!r}; allowed: {allowed})") from None

    def schema_values(self, changes: dict[str, Any]) -> Any:
        """The node's parameters with ``changes`` applied, validated by its schema."""
        from quad_sim.config.base import validate
        from quad_mpc.config.params import unflatten

        # Only the schema's own parameters: rclpy declares use_sim_time and
        # start_type_description_service on every node, which the schema does not know.
        fields = self.schema.model_fields
        current = {name: p.value for name, p in self._parameters.items()
                   if name.split(".")[0] in fields}
        current.update(changes)
        return validate(self.schema, unflatten(current, self.schema), "")

    def refuse(self, reason: str) -> SetParametersResult:
        """A failed SetParametersResult, logged, for set-parameters callbacks."""
        self.get_logger().warning(f"parameter change refused: {reason}")
        return SetParametersResult(successful=False, reason=reason)

    # ------------------------------------------------------------------ lifecycle
    def on_stop(self) -> None:
        """Called once on SIGINT/SIGTERM or when ``finished`` is set, with a live context."""


def make_executor():
    """The executor selected by QUAD_MPC_EXECUTOR (default: events)."""
    if os.environ.get(EXECUTOR_ENV, "events") == "single":
        return SingleThreadedExecutor()
    from rclpy.experimental import EventsExecutor
    return EventsExecutor()


def main_for(factory: Callable[[], QuadNode], args: Sequence[str] | None = None) -> int:
    """Jazzy-style main: init, spin, stop hook, destroy, try_shutdown; returns the exit code.

    With ``QUAD_MPC_SERVE=1`` the process serves runs instead (:mod:`quad_mpc.ros.serve`).
    """
    try:
        configure_dds()
    except (OSError, ValueError) as exc:   # QUAD_MPC_DDS_PROFILE / _PEERS name no profile
        argv0 = (sys.argv if args is None else args)[:1]
        print(f"{Path(argv0[0]).name if argv0 else 'node'}: {exc}", file=sys.stderr)
        return 2
    stop = threading.Event()
    signals_set(stop)
    argv = list(sys.argv if args is None else args)
    QuadNode.cli_args = argv
    try:
        rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    except RCLError as exc:   # a malformed -p rule or params file
        print(f"{Path(argv[0]).name if argv else 'node'}: invalid --ros-args: "
              f"{str(exc).splitlines()[0]}", file=sys.stderr)
        return 2
    if os.environ.get(SERVE_ENV) == "1":
        def run_one(ros_args: list[str], stopped: Callable[[], bool]) -> int:
            QuadNode.run_args = ros_args
            QuadNode.cli_args = [argv[0], *ros_args]
            return run_node(factory, stopped, QuadNode.cli_args, served=True)

        return serve(run_one, stop)
    try:
        return run_node(factory, stop.is_set, argv)
    finally:
        rclpy.try_shutdown()


def run_node(factory: Callable[[], QuadNode], stopped: Callable[[], bool],
             argv: Sequence[str], served: bool = False) -> int:
    """Make the node, spin it until ``stopped()`` or it finished, stop hook, destroy; returns
    the exit code (rclpy must be initialized; it stays so). ``served``: the process goes on
    to the next run, so the executor is shut down too."""
    node: QuadNode | None = None
    executor = None
    code = 0
    try:
        node = factory()
        executor = make_executor()
        for each in (node, *node.companions):
            executor.add_node(each)
        while rclpy.ok() and not stopped() and not node.finished:
            executor.spin_once(timeout_sec=0.05)
        code = node.exit_code
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except ConfigError as exc:   # a wrong parameter: one line, exit 2, nothing started
        name = node.get_name() if node is not None else Path(argv[0]).name if argv else "node"
        print(f"{name}: {exc}", file=sys.stderr)
        code = 2
        if os.environ.get("QUAD_MPC_DEBUG"):
            raise
    except Exception as exc:  # a clear one-line error instead of a traceback
        name = node.get_name() if node is not None else "node"
        print(f"{name}: fatal error: {type(exc).__name__}: {exc}", file=sys.stderr)
        if os.environ.get("QUAD_MPC_DEBUG"):
            raise
        code = 1
    finally:
        for each in () if node is None else (*node.companions, node):
            try:
                each.on_stop()
            except Exception as exc:  # keep shutting down; say what failed
                print(f"{each.get_name()}: error while stopping: {exc}", file=sys.stderr)
                code = code or 1
            if each.qos_events:
                each.get_logger().info(f"QoS events: {each.qos_events}")
            if served and executor is not None:
                executor.remove_node(each)
            each.destroy_node()
        if served and executor is not None:
            executor.shutdown()
    return code
