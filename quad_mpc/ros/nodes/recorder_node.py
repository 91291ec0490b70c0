"""``recorder_node``: records the quad_mpc graph into a rosbag2-compatible MCAP bag.

Every topic of the ``topics`` parameter (default: all of :data:`quad_mpc.topics.NAMES`,
relative names, so the recorder records its namespace's vehicle: ``/quad/...`` by default; a
fleet's recorder gets every vehicle's fully qualified names) is subscribed with a RAW
subscription: the callback receives the CDR bytes and hands them to
:class:`quad_mpc.bag.BagWriter` without deserializing. The project's topics have known types;
any other topic's type is looked up in the ROS graph every ``discovery_period`` seconds until a
publisher appears. Every vehicle's ``reference`` and ``reference_path`` are subscribed
TRANSIENT_LOCAL (the policies of :data:`~quad_mpc.ros.qos.LATCHED`, 10000 deep), so a recorder
started late still gets them; the other project topics use :data:`~quad_mpc.ros.qos.RECORD`
(reliable, 10000 deep); discovered topics adapt to their publishers (best effort / transient
local if all publishers are).

Times: the bag is in simulated time, so ``ros2 bag play``, Foxglove and ``replay`` play a run
at its real pace (``time_axis: sim``, the default). ``log_time`` of a message is

- for a message that starts with a stamp (``header.stamp``, ``Clock.clock``): that stamp, the
  simulated time it belongs to, unless it is negative or more than :data:`SIM_STAMP_LEAD`
  ahead of the latest ``/clock`` received (a stamp on another time axis, or a forged one);
- otherwise (no stamp, or one refused above): the latest ``/clock`` received, 0 before the
  first one. So messages received before the run's first ``/clock`` (e.g. the latched
  ``/quad/reference``) are logged at simulated time 0, the start of the run;
- never earlier than the topic's previous message, so each topic's order is its reception
  order under any log-time sort.

If ``/clock`` is not among the recorded topics, stamps are taken as they are (no lead check).
``publish_time`` is the wall-clock reception time (system clock, ns since the epoch, taken
when the message reaches the callback), so drop and latency analyses still have it;
metadata.yaml's ``duration``/``starting_time`` follow the log times (simulated), its
``custom_data`` holds ``publish_time_start_ns``/``publish_time_duration_ns`` (wall).
``time_axis: receive`` logs the wall-clock reception time instead (rosbag2's default). The
messages' CDR bytes are untouched.

A topic is added to the bag (MCAP schema + channel) when its first message arrives; its
``offered_qos_profiles`` are those of the publishers discovered then (reliability and
durability as offered; history/depth, which DDS does not advertise, from the project's profile
of that topic, else keep_last 10).

The bag goes to ``output_dir`` (default ``bags/<run_name>``, ``run_name`` default
``run_YYYYmmdd_HHMMSS``, local time), one chunk is written at least every ``flush_period``
seconds so a SIGKILL loses at most that much. The MCAP metadata record ``run_config`` holds the
``run_config`` parameter (a YAML/JSON mapping from the orchestrator: every top-level key becomes
one entry whose value is that key's value as JSON text) plus ``package_version``,
``git_revision``, ``provenance`` (quad_mpc.bag.provenance.collect: git revision and dirty
flag, package versions, hash of the run configuration, date, machine) and ``recorder_node``
(this node's own parameters). ``scenario_file``, if set,
is attached to the MCAP file.

On SIGINT/SIGTERM (or when ``stop_after_idle`` seconds passed without a message after the first
one) the node takes what is still queued (at most ``drain_timeout`` s), closes the bag complete
(summary, footer, metadata.yaml) and logs the message count per topic together with the drop
checks: missing messages inferred from gaps in the ``header.stamp`` sequence of regularly
stamped topics (per run token: the run's is the one announced on ``run_config``; messages of
other tokens, from foreign publishers or a replayed run, are counted apart), and a warning when
so many messages were taken between two 50 ms watchdog ticks that a subscription queue (depth
10000) may have overflowed. A message byte-identical to the last one of its run token on its
topic (a lockstep re-send of an unanswered measurement, or the repeated answer to it: sim_node
``resend_period``) is recorded once and counted in the stop summary.

Crash safety: the open chunk is written and flushed to the OS once its oldest message is
``flush_period`` s old (checked on every message and by a timer), so a SIGKILL loses at most
that much; the first message of every topic is written and flushed at once. How soon: for
each topic's first message the node measures the seconds (monotonic clock) from the start of
its callback to the return of the write + flush that put it into the OS page cache (not
fsynced) and logs them at once, ``first message of /quad/state on disk 0.000412 s after its
arrival (0.000380 s of CPU)``, the callback thread's CPU time beside it
(:data:`FIRST_ON_DISK_LOG`; :func:`parse_first_on_disk` reads a log, a killed recorder's
too); the stop summary repeats the recording's first and the slowest topic's, and
the metadata record ``recording`` holds them all as ``first_on_disk_s`` (JSON: topic ->
seconds; a clean stop only). A killed recorder's bag has no summary and no metadata.yaml;
``python -m quad_mpc.bag reindex BAG`` (alias: ``recorder_node --reindex BAG``), or just
``analyze``/``replay``, which do it by themselves, completes it in place.
"""

from __future__ import annotations

import datetime
import json
import math
import re
import struct
import sys
import time
from pathlib import Path
from typing import Any

import yaml
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from quad_mpc.bag import BagWriter, message_class, qos_profile_yaml
from quad_mpc.bag.definitions import message_definition, type_description_hash
from quad_mpc.bag.qos import parse_qos_yaml
from quad_mpc.bag.provenance import collect as collect_provenance, git_revision, package_version
from quad_mpc.lockstep import announced_token
from quad_mpc.bag.stats import TopicStats, carries_run_token, starts_with_stamp
from quad_mpc.cdr import cdr_stamp_ns, leading_string
from quad_mpc.ros.health import RecorderHealth   # /diagnostics
from quad_mpc.ros.node import QuadNode, main_for
from quad_mpc.ros.qos import DATA, GRID, LATCHED, RECORD
from quad_mpc.topics import NAMES as TOPICS, is_latched, role_of, type_of
from quad_sim.errors import ConfigError

#: Message type of every project topic, in any vehicle namespace (the others are discovered
#: from the graph).
KNOWN_TYPES = type_of

#: How latched topics are recorded: qos.LATCHED's policies, but RECORD's depth, so that two
#: revisions arriving between two takes are both kept (a late joiner still gets only the
#: publisher's history, i.e. the last message).
LATCHED_RECORD = QoSProfile(history=LATCHED.history, depth=RECORD.depth,
                            reliability=LATCHED.reliability, durability=LATCHED.durability)

#: Watchdog period [s]: idle detection and the queue-overflow estimate.
WATCH_PERIOD = 0.05


#: The line logged when a topic's first message is on disk (BagWriter.first_on_disk: from the
#: callback's start to the return of the write + flush into the OS page cache, monotonic
#: clock); :func:`parse_first_on_disk` reads it back from a log, e.g. a killed recorder's.
FIRST_ON_DISK_LOG = "first message of {topic} on disk {seconds:.6f} s after its arrival"
_FIRST_ON_DISK_RE = re.compile(r"first message of (\S+) on disk ([0-9.]+) s after its arrival"
                               r"(?: \(([0-9.]+) s of CPU\))?")


def parse_first_on_disk(log: str, cpu: bool = False) -> dict[str, float]:
    """The :data:`FIRST_ON_DISK_LOG` figures in a recorder's log: topic -> seconds, in the
    order the topics' first messages came (the first is the recording's first message);
    ``cpu=True``: the CPU seconds the callback spent on it instead (NaN if not logged)."""
    out: dict[str, float] = {}
    for match in _FIRST_ON_DISK_RE.finditer(log):
        value = match.group(3 if cpu else 2)
        out.setdefault(match.group(1), float(value) if value else math.nan)
    return out


#: How far [ns] a stamp may lead the latest /clock received and still be its message's log time
#: (topics are taken in no fixed order, so a state can arrive before the /clock of its step).
SIM_STAMP_LEAD = 2_000_000_000


def parse_run_config(text: str) -> dict[str, Any]:
    """The ``run_config`` parameter (YAML or JSON mapping; empty = none) as a dict."""
    if not text.strip():
        return {}
    try:
        # JSON first: YAML 1.1 reads JSON numbers like 6e-05 (no dot) as strings.
        value = json.loads(text)
    except ValueError:
        value = None
    try:
        value = yaml.safe_load(text) if value is None else value
    except yaml.YAMLError as exc:
        raise ConfigError(f"run_config is not valid YAML/JSON: {exc}") from None
    if value is None:
        return {}
    if not isinstance(value, dict):
        raise ConfigError(f"run_config must be a mapping (YAML or JSON object), got "
                          f"{type(value).__name__}")
    return {str(k): v for k, v in value.items()}


def run_config_record(config: dict[str, Any], extra: dict[str, Any]) -> dict[str, str]:
    """The MCAP metadata record: every top-level key -> its value as JSON text."""
    merged = dict(config)
    merged.update(extra)
    try:
        return {key: json.dumps(value, default=str) for key, value in merged.items()}
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"run_config cannot be stored as JSON: {exc}") from None


def _policy(value: Any, allowed: tuple[str, ...], default: str) -> str:
    try:
        key = value.short_key
    except AttributeError:
        return default
    return key if key in allowed else default


class RecorderNode(QuadNode):
    """Raw subscriptions -> :class:`BagWriter`; see the module docstring."""

    sim_time_default = False   # its timers (flush, idle watch) run on wall time

    def __init__(self) -> None:
        super().__init__("recorder_node")
        cfg = self.declare_schema()
        topics, run_name, output_dir = cfg.topics, cfg.run_name, cfg.output_dir
        compression, self.flush_period = cfg.compression, cfg.flush_period
        chunk_size, run_config, scenario_file = cfg.chunk_size, cfg.run_config, cfg.scenario_file
        self.stop_after_idle, discovery = cfg.stop_after_idle, cfg.discovery_period
        self.drain_timeout = cfg.drain_timeout
        config = parse_run_config(run_config)
        attachment = None
        if scenario_file:
            try:
                attachment = (Path(scenario_file).name, Path(scenario_file).read_bytes())
            except OSError as exc:
                raise ConfigError(f"scenario_file {scenario_file!r} cannot be read: "
                                  f"{exc.strerror or exc}") from None
        if not output_dir:
            name = run_name or datetime.datetime.now().strftime("run_%Y%m%d_%H%M%S")
            output_dir = str(Path("bags") / name)
        own = {"topics": list(topics), "output_dir": output_dir, "compression": compression,
               "flush_period": self.flush_period, "chunk_size": chunk_size,
               "scenario_file": scenario_file, "stop_after_idle": self.stop_after_idle}

        self.time_axis = cfg.time_axis
        own["time_axis"] = self.time_axis
        self.writer = BagWriter(output_dir, compression=compression, chunk_size=chunk_size,
                                flush_period=self.flush_period)
        self.writer.add_metadata("run_config", run_config_record(config, {
            "package_version": package_version(), "git_revision": git_revision(),
            "provenance": collect_provenance(config), "recorder_node": own}))
        if attachment is not None:
            media = ("application/yaml" if attachment[0].endswith((".yaml", ".yml"))
                     else "application/octet-stream")
            self.writer.add_attachment(attachment[0], attachment[1], media)

        self.stats: dict[str, TopicStats] = {}
        self.diagnose("recording", RecorderHealth(self))
        self.pending: list[str] = []          # topics whose type is not known yet
        self.subscriptions_raw: list[Any] = []
        self.first_rx: float | None = None
        self.first_topic: str | None = None   # the topic of the recording's first message
        self.first_state_stamp: int | None = None   # joined late if > 0
        self.last_rx = 0.0
        self.stopped = False
        self.clock_topic = self.resolve_topic_name(TOPICS["clock"])
        self.clock_recorded = self.clock_topic in {self.resolve_topic_name(t) for t in topics}
        self.sim_ns = 0                       # latest /clock received [ns]
        self.run_tokens: dict[str, set[int]] = {}   # announced on each namespace's run_config
        for topic in dict.fromkeys(topics):
            full = self.resolve_topic_name(topic)
            if full in self.stats or full in self.pending:
                continue
            if KNOWN_TYPES(full):
                qos = LATCHED_RECORD if is_latched(full) else RECORD
                self._subscribe(full, KNOWN_TYPES(full), qos)
            else:
                self.pending.append(full)
        self.discovery_timer = None
        if self.pending:
            self.discovery_timer = self.create_timer(discovery, self._discover)
            self._discover()
        self.create_timer(self.flush_period / 2.0, self.writer.flush_due)
        self.create_timer(WATCH_PERIOD, self._watch)
        self.get_logger().info(
            f"recording {len(self.stats) + len(self.pending)} topics to {self.writer.path} "
            f"({compression}, flush every {self.flush_period} s)"
            + (f"; waiting for the types of {self.pending}" if self.pending else ""))

    # ------------------------------------------------------------------ subscriptions
    def _subscribe(self, topic: str, type_name: str, qos: QoSProfile) -> None:
        cls = message_class(type_name)
        stats = TopicStats(topic, type_name, starts_with_stamp(cls), carries_run_token(cls))
        self.stats[topic] = stats
        writer = self.writer
        is_clock = topic == self.clock_topic
        last_log = [0]

        namespace, role = role_of(topic) or ("", "")
        first_state = role == "state"   # of any vehicle
        announces = role == "run_config"
        # What registering the topic needs, found now: its first message comes at the run's
        # start together with every other topic's, when a recorder short of CPU has none to
        # spare (the cached YAML too: see bag.qos.qos_profile_yaml).
        definition = message_definition(type_name)
        type_hash = type_description_hash(type_name)
        parse_qos_yaml(topic, self._offered_qos(topic))
        latched = qos.durability == DurabilityPolicy.TRANSIENT_LOCAL
        # Health reports come every wall second whether a run goes on or not: no sign of one.
        run_sign = not latched and role != "diagnostics"

        def on_message(data: bytes) -> None:
            arrived = time.monotonic()
            now = time.time_ns()
            if stats.repeated(data):
                return   # a lockstep re-send (or its repeated answer): recorded once
            if first_state and self.first_state_stamp is None:
                self.first_state_stamp = cdr_stamp_ns(data)
            first = not stats.registered
            if first:
                cpu = time.thread_time()
                writer.add_topic(topic, type_name, self._offered_qos(topic), definition,
                                 type_hash)
                stats.registered = True
            if self.time_axis == "receive":
                log_ns = now
            else:
                log_ns = last_log[0] = max(last_log[0], self._sim_log_time(
                    cdr_stamp_ns(data) if stats.has_stamp else None, is_clock))
            writer.write(topic, data, log_ns, now, arrived)
            if first:
                self._log_first_on_disk(topic, time.thread_time() - cpu)
            stats.count += 1
            stats.tick_count += 1
            if stats.has_stamp:
                stats.note_stamp(data)
            if announces:
                self._note_run_token(namespace, data)
            if run_sign:   # a latched message comes on joining: no sign of a run
                self.last_rx = arrived
                if self.first_rx is None:
                    self.first_rx = self.last_rx

        sub = self.create_subscription(cls, topic, on_message, qos, raw=True)
        self.subscriptions_raw.append((sub, on_message))

    def _log_first_on_disk(self, topic: str, cpu: float) -> None:
        """Log (:data:`FIRST_ON_DISK_LOG`) when the topic's first message reached the OS page
        cache, at once: a SIGKILL later leaves the line in the log (the writer flushes a
        topic's first message in its write, so it is known when the callback returns).
        ``cpu``: the thread's CPU time [s] for registering and writing it (the rest of the wall
        figure is waiting for a CPU or the kernel)."""
        if self.first_topic is None:
            self.first_topic = topic        # the recording's first message
        delay = self.writer.first_on_disk.get(topic)
        if delay is not None:
            self.get_logger().info(FIRST_ON_DISK_LOG.format(topic=topic, seconds=delay)
                                   + f" ({cpu:.6f} s of CPU)")

    def _note_run_token(self, namespace: str, data: bytes) -> None:
        """The run token a /quad/run_config message announces (std_msgs/String CDR: uint32
        length with the NUL, then the JSON text); the gap statistics count that run's
        messages, the other tokens' apart (bag.stats)."""
        try:
            text = leading_string(data)
        except (ValueError, IndexError, struct.error):
            return
        token = announced_token(text)
        if token is None:
            return   # not an announcement of a run: nothing to pair the statistics with
        self.run_tokens.setdefault(namespace, set()).add(token)

    def _sim_log_time(self, stamp: int | None, is_clock: bool) -> int:
        """A message's log time on the simulated time axis (rules in the module docstring)."""
        if stamp is None or stamp < 0 or (self.clock_recorded and not is_clock
                                          and stamp > self.sim_ns + SIM_STAMP_LEAD):
            return self.sim_ns
        if is_clock:
            self.sim_ns = max(self.sim_ns, stamp)
        return stamp

    def _offered_qos(self, topic: str) -> str:
        """offered_qos_profiles of the topic's publishers, as rosbag2 records them."""
        known = DATA if KNOWN_TYPES(topic) else None
        if known is not None and (role_of(topic) or ("", ""))[1] == "state":
            known = GRID
        if is_latched(topic):
            known = LATCHED
        profiles: list[str] = []   # one YAML list each: concatenated, they are the list
        try:
            infos = self.get_publishers_info_by_topic(topic)
        except Exception:  # noqa: BLE001 - graph query failed: record without QoS
            infos = []
        for info in infos:
            q = info.qos_profile
            history = _policy(q.history, ("keep_last", "keep_all"), "keep_last")
            depth = int(q.depth) if q.depth > 0 else (known.depth if known else 10)
            profiles.append(qos_profile_yaml(
                _policy(q.reliability, ("reliable", "best_effort"), "reliable"),
                _policy(q.durability, ("volatile", "transient_local"), "volatile"),
                history, depth))
        if not profiles and known is not None:
            profiles = [qos_profile_yaml(
                "reliable", "transient_local" if known is LATCHED else "volatile",
                "keep_last", known.depth)]
        return "".join(profiles)

    def _discover(self) -> None:
        if not self.pending:
            return
        graph = dict(self.get_topic_names_and_types())
        for topic in list(self.pending):
            types = graph.get(topic)
            if not types or self.count_publishers(topic) == 0:
                continue        # wait for a publisher: its QoS decides the subscription's
            if len(types) > 1:
                self.get_logger().warning(f"{topic} has several types {types}; recording "
                                          f"{types[0]}")
            self.pending.remove(topic)
            try:
                self._subscribe(topic, types[0], self._adapted_qos(topic))
            except ConfigError as exc:
                self.get_logger().error(f"not recording {topic}: {exc}")
                continue
            self.get_logger().info(f"recording {topic} ({types[0]})")
        if not self.pending and self.discovery_timer is not None:
            self.discovery_timer.cancel()

    def _adapted_qos(self, topic: str) -> QoSProfile:
        """Subscription QoS matching every publisher (as rosbag2 adapts it)."""
        infos = self.get_publishers_info_by_topic(topic)
        best_effort = any(i.qos_profile.reliability == ReliabilityPolicy.BEST_EFFORT
                          for i in infos)
        latched = bool(infos) and all(
            i.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for i in infos)
        return QoSProfile(
            depth=RECORD.depth, history=RECORD.history,
            reliability=ReliabilityPolicy.BEST_EFFORT if best_effort
            else ReliabilityPolicy.RELIABLE,
            durability=DurabilityPolicy.TRANSIENT_LOCAL if latched
            else DurabilityPolicy.VOLATILE)

    # ------------------------------------------------------------------ timers
    def _watch(self) -> None:
        for stats in self.stats.values():
            stats.peak_tick = max(stats.peak_tick, stats.tick_count)
            stats.tick_count = 0
        if (self.stop_after_idle > 0.0 and self.first_rx is not None
                and time.monotonic() - self.last_rx > self.stop_after_idle):
            self.get_logger().info(f"no message for {self.stop_after_idle} s: stopping")
            self.finished = True

    # ------------------------------------------------------------------ stop
    def _report_join(self) -> None:
        """Metadata 'recording': whether the recording holds the run from its start."""
        first = self.first_state_stamp
        late = first is not None and first > 0
        self.writer.add_metadata("recording", {
            "first_state_stamp_ns": json.dumps(first), "joined_late": json.dumps(late),
            "first_on_disk_s": json.dumps(self.writer.first_on_disk)})
        if late:
            self.get_logger().warning(f"joined the run late: the first recorded state is at "
                                      f"t = {first * 1e-9:.3f} s (metadata 'recording')")

    def _drain(self) -> int:
        """Take what the subscriptions still hold (the executor no longer spins)."""
        deadline = time.monotonic() + self.drain_timeout
        taken = 0
        busy = True
        while busy and time.monotonic() < deadline:
            busy = False
            for sub, callback in self.subscriptions_raw:
                try:
                    with sub.handle:
                        item = sub.handle.take_message(sub.msg_type, sub.raw)
                except Exception:  # noqa: BLE001 - an invalid handle: nothing to take
                    item = None
                if item is not None:
                    callback(item[0])
                    taken += 1
                    busy = True
        return taken

    def on_stop(self) -> None:
        if self.stopped:
            return
        self.stopped = True
        log = self.get_logger()
        drained = self._drain() if not self.writer.closed else 0
        if not self.writer.closed:
            self._report_join()
        self.writer.close()
        counts = self.writer.counts
        total = sum(counts.values())
        lines = [f"bag closed: {self.writer.directory} ({total} messages, {drained} taken "
                 "after the stop signal)"] + [f"  {topic}: {n}" for topic, n in counts.items()]
        on_disk = self.writer.first_on_disk
        if on_disk:
            first = self.first_topic
            slowest = max(on_disk, key=on_disk.get)
            lines.append(f"  first messages on disk (write + flush to the OS page cache) after "
                         f"their arrival: the recording's first ({first}) "
                         f"{on_disk.get(first, math.nan):.6f} s, slowest topic ({slowest}) "
                         f"{on_disk[slowest]:.6f} s")
        silent = [t for t, s in self.stats.items() if s.count == 0] + self.pending
        if silent:
            lines.append(f"  no message on: {', '.join(silent)}")
        log.info("\n".join(lines))
        for stats in self.stats.values():
            stats.peak_tick = max(stats.peak_tick, stats.tick_count)
            stats.run_tokens = self.run_tokens.get((role_of(stats.name) or ("", ""))[0], set())
            if stats.foreign:
                log.warning(f"{stats.name}: {stats.foreign} message(s) of "
                            f"{stats.foreign_tokens} other run token(s) than the run's "
                            f"({stats.run_token}): foreign publishers or a replayed run, "
                            "recorded, left out of the gap count")
            gaps = stats.gaps()
            if stats.interleaved:
                log.warning(f"{stats.name}: the header.stamp went back {stats.backwards} "
                            "time(s): several time lines interleave (two simulators publish "
                            "it?); gaps not counted")
            elif gaps is not None and gaps[0]:
                log.warning(f"{stats.name}: {gaps[0]} message(s) missing: gaps in the "
                            f"header.stamp sequence (period {gaps[1] * 1e-9:.6g} s)")
            if stats.rejected:
                log.warning(f"{stats.name}: {stats.rejected} message(s) with an unbelievable "
                            f"header.stamp (negative or far ahead) left out of the gap count")
            if stats.repeats:
                log.info(f"{stats.name}: {stats.repeats} repeated message(s) (byte-identical "
                         "to the one before of their run token: lockstep re-sends) recorded "
                         "once")
            if stats.peak_tick >= RECORD.depth // 2:
                log.warning(f"{stats.name}: {stats.peak_tick} messages were taken within one "
                            f"{WATCH_PERIOD} s watchdog period: the subscription queue (depth "
                            f"{RECORD.depth}) may have overflowed")


def main(args=None) -> int:
    argv = list(sys.argv if args is None else args)
    if "--reindex" in argv[1:]:     # an alias of `python -m quad_mpc.bag reindex` (no ROS)
        from quad_mpc.bag.cli import main as bag_main

        rest = argv[1:]
        rest.remove("--reindex")
        return bag_main(["reindex", *rest], prog="recorder_node --reindex",
                        name="recorder_node")
    return main_for(RecorderNode, args)


if __name__ == "__main__":
    sys.exit(main())
