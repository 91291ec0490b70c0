"""A test's ROS graph: node processes on one domain, the test's own node, waits and probes.

Every wait here polls the ROS graph (matched endpoints, nodes and their topics, messages
taken) up to a timeout and returns as soon as the condition holds: nothing sleeps for a fixed
time, and a timeout error says what was missing.
"""

from __future__ import annotations

import atexit
import contextlib
import os
import shutil
import signal
import subprocess
import tempfile
import time
from pathlib import Path
from typing import Any, Callable, Iterator, Mapping, Sequence

from quad_mpc.ros.process import NodeProcess
from quad_sim.errors import QuadError

#: Default wait [s] for a started node's endpoints (a cold start on a loaded 2-core machine
#: takes several seconds: the import of the controller, then DDS discovery).
READY_TIMEOUT = 60.0

#: Every :class:`Proc` without its own directory writes under one root per process (a test
#: session, a campaign), removed when it exits; QUAD_MPC_KEEP_TEST_LOGS=1 keeps it.
_LOG_ROOT = Path(tempfile.mkdtemp(prefix="quad_test_logs_"))


def _remove_log_root() -> None:
    if os.environ.get("QUAD_MPC_KEEP_TEST_LOGS"):
        print(f"test process logs kept in {_LOG_ROOT}")
    else:
        shutil.rmtree(_LOG_ROOT, ignore_errors=True)


atexit.register(_remove_log_root)


class GraphTimeout(QuadError, TimeoutError):
    """A wait on the ROS graph (endpoints, nodes, messages, an exit) timed out."""


class Proc(NodeProcess):
    """An executable in its own process, stdout and stderr in separate files in ``dir``.

    Parameters
    ----------
    name : str
        Executable of ``package`` (``lib/<package>/<name>``, as ``ros2 run`` finds it).
    args : sequence of str
        Command-line arguments, e.g. ``["--ros-args", "-p", "mode:=lockstep"]``.
    env : mapping, optional
        Extra environment variables.
    package : str
        The package holding the executable.
    log_dir : Path, optional
        Where ``<name>.out`` and ``<name>.err`` go (default: a fresh directory under a
        temporary root removed at exit).
    params : mapping, optional
        ROS parameters, written to a params file passed with ``--ros-args --params-file``.
    """

    def __init__(self, name: str, args: Sequence[str] = (), env: Mapping[str, str] | None = None,
                 package: str = "quad_mpc", log_dir: Path | None = None,
                 params: Mapping[str, Any] | None = None) -> None:
        if log_dir is None:
            log_dir = Path(tempfile.mkdtemp(prefix=f"{name}_", dir=_LOG_ROOT))
        self.dir = Path(log_dir)
        super().__init__(name, self.dir, params=params, args=args, env=dict(env or {}),
                         split_output=True, package=package)


@contextlib.contextmanager
def ros_context(domain_id: int | None = None) -> Iterator[Any]:
    """A fresh rclpy context (no signal handlers), shut down when the block ends.

    Parameters
    ----------
    domain_id : int, optional
        ROS domain of the context's nodes (default: ``ROS_DOMAIN_ID``, as set by the
        ``ros_domain`` fixture).
    """
    import rclpy
    from rclpy.context import Context
    from rclpy.signals import SignalHandlerOptions

    from quad_mpc.ros.dds import configure_dds

    configure_dds()
    ctx = Context()
    kwargs = {} if domain_id is None else {"domain_id": int(domain_id)}
    rclpy.init(context=ctx, signal_handler_options=SignalHandlerOptions.NO, **kwargs)
    try:
        yield ctx
    finally:
        rclpy.try_shutdown(context=ctx)


def spin_until(executor: Any, predicate: Callable[[], bool], timeout: float,
               step: float = 0.01) -> bool:
    """Spin ``executor`` until ``predicate()`` holds or ``timeout`` [s] passes.

    Returns
    -------
    bool
        ``predicate()`` at the end (False: timed out).
    """
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        executor.spin_once(timeout_sec=step)
    return bool(predicate())


def missing_subscribers(node: Any, subscribers: Mapping[str, set[str]]) -> dict[str, set[str]]:
    """Topic -> the nodes of ``subscribers[topic]`` without a subscription on it (``node``'s
    view of the graph)."""
    out = {}
    for topic, names in subscribers.items():
        have = {i.node_name for i in node.get_subscriptions_info_by_topic(topic)}
        if not set(names) <= have:
            out[topic] = set(names) - have
    return out


def wait_for_subscribers(node: Any, subscribers: Mapping[str, set[str]],
                         timeout: float = READY_TIMEOUT) -> None:
    """Wait until every topic has subscriptions from (at least) the named nodes: a run
    starts only once the recorder and the controller listen, not just anybody. ``node``
    need not spin (the graph is updated by discovery).

    Raises
    ------
    GraphTimeout
        Some node's subscription is missing after ``timeout`` [s].
    """
    deadline = time.monotonic() + timeout
    while missing_subscribers(node, subscribers):
        if time.monotonic() > deadline:
            raise GraphTimeout(f"subscriptions missing after {timeout:g} s: "
                               f"{missing_subscribers(node, subscribers)}")
        time.sleep(0.02)


def wait_for_output(process: NodeProcess, text: str, timeout: float) -> bool:
    """True once ``text`` is in the output of ``process`` (a node's ready signal, a log line
    a test waits for); False if the process exits first or ``timeout`` [s] passes."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if not process.alive():
            return text in "".join(process.output())
        if text in "".join(process.output()):
            return True
        time.sleep(0.02)
    return False


class TopicProbe:
    """A subscription that keeps every message of one topic, and waits for them.

    Made by :meth:`RosGraph.probe`. ``messages`` holds what arrived, in order;
    ``times`` the wall time [s, ``time.monotonic``] of each arrival.
    """

    def __init__(self, graph: "RosGraph", topic: str, msg_type: type, qos: Any = None) -> None:
        from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

        if qos is None:     # keep every message (a busy test process must not drop any)
            qos = QoSProfile(history=HistoryPolicy.KEEP_ALL,
                             reliability=ReliabilityPolicy.RELIABLE)
        self.graph, self.topic = graph, topic
        self.messages: list[Any] = []
        self.times: list[float] = []
        self.subscription = graph.node.create_subscription(msg_type, topic, self._take, qos)

    def _take(self, msg: Any) -> None:
        self.messages.append(msg)
        self.times.append(time.monotonic())

    def wait_for_publishers(self, count: int = 1, timeout: float = READY_TIMEOUT) -> None:
        """Wait until ``count`` publishers are matched with this probe.

        Raises
        ------
        GraphTimeout
            Fewer were matched within ``timeout`` [s].
        """
        if not self.graph.spin_until(
                lambda: self.subscription.get_publisher_count() >= count, timeout):
            raise GraphTimeout(
                f"{self.topic}: {self.subscription.get_publisher_count()} matched publisher(s) "
                f"after {timeout:g} s, expected at least {count}{self.graph.hint()}")

    def wait(self, count: int = 1, timeout: float = 30.0,
             where: Callable[[Any], bool] | None = None) -> list[Any]:
        """Wait until ``count`` messages (those for which ``where(msg)`` holds, if given) have
        arrived since the probe was made; returns them (the first ``count``).

        Raises
        ------
        GraphTimeout
            Fewer arrived within ``timeout`` [s]; the message says how many, and how many
            publishers were matched.
        """
        def chosen() -> list[Any]:
            return [m for m in self.messages if where is None or where(m)]

        if not self.graph.spin_until(lambda: len(chosen()) >= count, timeout):
            raise GraphTimeout(
                f"{self.topic}: {len(chosen())} of {count} message(s) within {timeout:g} s "
                f"({len(self.messages)} in all, {self.subscription.get_publisher_count()} "
                f"matched publisher(s)){self.graph.hint()}")
        return chosen()[:count]

    def clear(self) -> None:
        """Forget what arrived so far."""
        self.messages.clear()
        self.times.clear()


class RosGraph:
    """Processes of one test on one ROS domain, and the test's own node to watch them.

    Parameters
    ----------
    log_dir : Path
        Each started process writes ``<log_dir>/<label>/<executable>.out`` and ``.err``.
    domain_id : int, optional
        ROS domain of the processes and of the test's node (default: ``ROS_DOMAIN_ID``).
    node_name : str
        Name of the test's own node (in the root namespace).

    Notes
    -----
    The ``ros_graph`` fixture makes one per test on the test's reserved domain and closes it
    afterwards; on a failure, each process's output is added to the test report. Used
    directly, close it (or use it as a context manager).

    Examples
    --------
    >>> from quad_msgs.msg import MpcStatus                      # doctest: +SKIP
    >>> graph.start("mpc_node", params={"mode": "realtime"})   # doctest: +SKIP
    >>> graph.probe("/quad/mpc/status", MpcStatus).wait(3)     # doctest: +SKIP
    """

    def __init__(self, log_dir: Path, domain_id: int | None = None,
                 node_name: str = "test_graph") -> None:
        self.log_dir = Path(log_dir)
        self.domain_id = domain_id
        self.node_name = node_name
        self.processes: dict[str, NodeProcess] = {}
        self._stack = contextlib.ExitStack()
        self._node = self._executor = self.context = None

    # ------------------------------------------------------------------ the test's node
    @property
    def node(self) -> Any:
        """The test's own rclpy node (made on first use): create publishers and subscriptions
        on it; :meth:`spin_until` spins it."""
        if self._node is None:
            from rclpy.executors import SingleThreadedExecutor
            from rclpy.node import Node

            self.context = self._stack.enter_context(ros_context(self.domain_id))
            self._node = Node(self.node_name, context=self.context)
            self._executor = SingleThreadedExecutor(context=self.context)
            self._executor.add_node(self._node)
        return self._node

    @property
    def executor(self) -> Any:
        """The executor spinning :attr:`node`."""
        self.node
        return self._executor

    def spin_until(self, predicate: Callable[[], bool], timeout: float,
                   step: float = 0.01) -> bool:
        """Spin the test's node until ``predicate()`` holds or ``timeout`` [s] passes; returns
        ``predicate()``."""
        return spin_until(self.executor, predicate, timeout, step)

    def spin_for(self, seconds: float) -> None:
        """Spin the test's node for ``seconds`` (take what arrives meanwhile)."""
        self.spin_until(lambda: False, seconds)

    def publisher(self, topic: str, msg_type: type, qos: Any, subscribers: int = 1,
                  timeout: float = READY_TIMEOUT) -> Any:
        """A publisher on the test's node, returned once ``subscribers`` subscriptions are
        matched with it (what is published then reaches them: none is sent in vain while the
        endpoints discover each other).

        Raises
        ------
        GraphTimeout
            Fewer were matched within ``timeout`` [s].
        """
        pub = self.node.create_publisher(msg_type, topic, qos)
        if not self.spin_until(lambda: pub.get_subscription_count() >= subscribers, timeout):
            raise GraphTimeout(f"{topic}: {pub.get_subscription_count()} matched "
                               f"subscription(s) after {timeout:g} s, expected at least "
                               f"{subscribers}{self.hint()}")
        return pub

    def probe(self, topic: str, msg_type: type, qos: Any = None) -> TopicProbe:
        """A :class:`TopicProbe` on ``topic`` (default QoS: reliable, keep all)."""
        return TopicProbe(self, topic, msg_type, qos)

    # ------------------------------------------------------------------ processes
    def start(self, executable: str, params: Mapping[str, Any] | None = None,
              args: Sequence[str] = (), *, package: str = "quad_mpc",
              env: Mapping[str, str] | None = None, label: str | None = None,
              namespace: str | None = None, ready: bool = True, node: str | None = None,
              timeout: float = READY_TIMEOUT) -> NodeProcess:
        """Start ``executable`` of ``package`` as a process on the graph's domain.

        Parameters
        ----------
        executable : str
            E.g. ``"mpc_node"``, or a user package's executable (``package=``).
        params : mapping, optional
            ROS parameters (a params file applying to every node of the process).
        args : sequence of str
            Further arguments (inside ``--ros-args`` when ``params`` is given).
        package : str
            Package of the executable (found through the ament index, as ``ros2 run`` does).
        env : mapping, optional
            Extra environment variables.
        label : str, optional
            Key in :attr:`processes` and log subdirectory (default: ``executable``, numbered
            if taken).
        namespace : str, optional
            Pushes the node into this namespace (``-r __ns:=<namespace>``).
        ready : bool
            For the package's own nodes: wait until the node is on the graph with every
            publisher its description (``quad_mpc.config.nodes.NODES``) lists; for other
            executables, until the node ``node`` is on the graph. (Which subscriptions a node
            makes depends on its parameters: wait for those a test needs with
            :meth:`publisher`, :meth:`wait_for_endpoints` or
            :meth:`TopicProbe.wait_for_publishers`.)
        node : str, optional
            Name of the node the process runs (default: ``executable``).
        timeout : float
            Longest wait [s] for ``ready``.

        Returns
        -------
        NodeProcess
            The running process (``output()`` gives its stdout and stderr so far).

        Raises
        ------
        GraphTimeout
            Not ready within ``timeout`` (the process is stopped; its log is in the report).
        quad_mpc.ros.process.LaunchError
            No such executable.
        """
        label = label or executable
        n = 2
        while label in self.processes:
            label, n = f"{label.rsplit('#', 1)[0]}#{n}", n + 1
        argv = list(args)
        if namespace:
            if params is None and "--ros-args" not in argv:
                argv.insert(0, "--ros-args")
            argv += ["-r", f"__ns:={namespace}"]
        domain = {} if self.domain_id is None else {"ROS_DOMAIN_ID": str(self.domain_id)}
        proc = Proc(executable, argv, env={**domain, **(env or {})}, package=package,
                    log_dir=self.log_dir / label.replace("/", "_"), params=params)
        self.processes[label] = proc
        if ready:
            self.wait_for_node(node or executable, namespace=namespace,
                               description=executable if package == "quad_mpc" else "",
                               timeout=timeout, process=proc)
        return proc

    def wait_for_node(self, name: str, namespace: str | None = None,
                      description: str | None = None, timeout: float = READY_TIMEOUT,
                      process: NodeProcess | None = None) -> None:
        """Wait until node ``name`` is on the graph (in ``namespace`` if given) with every
        publisher of the package node ``description`` (default: ``name``, if it is one of
        the package's nodes; ``""``: none), e.g. an ``mpc_node`` renamed ``-r __node:=...``.

        Raises
        ------
        GraphTimeout
            Not there within ``timeout`` [s], or ``process`` exited meanwhile.
        """
        from quad_mpc.config.nodes import NODES
        from quad_mpc.topics import topics_in

        spec = NODES.get(name if description is None else description)
        missing: list[str] = ["the node itself"]

        def ready() -> bool:
            if process is not None and not process.alive():
                return True
            found = [ns for n, ns in self.node.get_node_names_and_namespaces()
                     if n == name and (namespace is None or ns == namespace)]
            if not found:
                return False
            if spec is None:
                missing.clear()
                return True
            table = topics_in(found[0])
            pubs = {t for t, _ in self.node.get_publisher_names_and_types_by_node(
                name, found[0])}
            missing[:] = [f"publisher {table[r]}" for r in spec.publishes
                          if r in table and table[r] not in pubs]
            return not missing

        ok = self.spin_until(ready, timeout, step=0.02)
        if process is not None and not process.alive():
            raise GraphTimeout(f"{name} exited with code {process.returncode} before it was "
                               f"ready: {process.last_lines()}")
        if not ok:
            raise GraphTimeout(f"{name} not ready within {timeout:g} s; missing: "
                               f"{', '.join(missing)}{self.hint()}")

    def wait_for_endpoints(self, publishers: Mapping[str, int] | None = None,
                           subscribers: Mapping[str, int] | None = None,
                           timeout: float = READY_TIMEOUT) -> None:
        """Wait until each topic of ``publishers`` has at least that many publishers and each of
        ``subscribers`` that many subscriptions on the graph (anyone's, the test's own too).

        Raises
        ------
        GraphTimeout
            Some count was short within ``timeout`` [s]; the message lists which.
        """
        want = [(t, n, self.node.count_publishers, "publisher")
                for t, n in (publishers or {}).items()]
        want += [(t, n, self.node.count_subscribers, "subscription")
                 for t, n in (subscribers or {}).items()]

        def short() -> list[str]:
            return [f"{t}: {count(t)} {kind}(s) of {n}" for t, n, count, kind in want
                    if count(t) < n]

        if not self.spin_until(lambda: not short(), timeout, step=0.02):
            raise GraphTimeout(f"graph incomplete after {timeout:g} s: {'; '.join(short())}"
                               f"{self.hint()}")

    def wait_for_subscribers(self, subscribers: Mapping[str, set[str]],
                             timeout: float = READY_TIMEOUT) -> None:
        """Wait until every topic has subscriptions from (at least) the named nodes: a run
        starts only once the recorder and the controller listen, not just anybody.

        Raises
        ------
        GraphTimeout
            Some node's subscription is missing after ``timeout`` [s].
        """
        def missing() -> dict[str, set[str]]:
            return missing_subscribers(self.node, subscribers)

        if not self.spin_until(lambda: not missing(), timeout, step=0.02):
            raise GraphTimeout(f"subscriptions missing after {timeout:g} s: {missing()}"
                               f"{self.hint()}")

    def wait_for_exit(self, process: NodeProcess, timeout: float) -> int:
        """Spin the test's node until ``process`` exits; returns its exit code.

        Raises
        ------
        GraphTimeout
            Still running after ``timeout`` [s].
        """
        if not self.spin_until(lambda: not process.alive(), timeout, step=0.02):
            raise GraphTimeout(f"{process.name} still running after {timeout:g} s: "
                               f"{process.last_lines()}")
        return int(process.returncode)

    def hint(self) -> str:
        """`` (exited: ...)`` naming the processes that are no longer running, else ``""``."""
        gone = [f"{k} exit {p.returncode}" for k, p in self.processes.items() if not p.alive()]
        return f" (exited: {', '.join(gone)})" if gone else ""

    def report_sections(self) -> list[tuple[str, str]]:
        """``(title, text)`` of each process's stdout and stderr (the last 20,000 characters),
        for a test report."""
        sections = []
        for label, proc in self.processes.items():
            state = "running" if proc.alive() else f"exit code {proc.returncode}"
            for stream, text in zip(("stdout", "stderr"), proc.output()):
                sections.append((f"{label} {stream} ({state})", text[-20_000:] or "(empty)\n"))
        return sections

    def stop(self, label: str, timeout: float = 10.0) -> int:
        """SIGINT the process ``label`` (SIGKILL after ``timeout`` [s]); returns its exit code."""
        proc = self.processes[label]
        code = proc.stop(timeout=timeout)
        proc.close()
        return code

    def close(self) -> None:
        """Stop every process still running (SIGINT, then SIGKILL after 10 s; all at once) and
        shut the test's node down (idempotent)."""
        for proc in self.processes.values():
            proc.send_signal(signal.SIGINT)
        deadline = time.monotonic() + 10.0
        for proc in self.processes.values():
            with contextlib.suppress(subprocess.TimeoutExpired):
                proc.stop(timeout=max(0.05, deadline - time.monotonic()))
            proc.close()
        if self._executor is not None:
            self._executor.shutdown()
            self._node.destroy_node()
            self._node = self._executor = None
        self._stack.close()

    def __enter__(self) -> "RosGraph":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
