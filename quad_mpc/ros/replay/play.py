"""Playback: every recorded message back onto its topic, at its recorded pace."""

from __future__ import annotations

import argparse
import math
import sys
import time
from typing import Any

import yaml

from quad_mpc.ros.replay.common import BadInput, EXIT_OK, PROG, Runtime, SUBSCRIBER_SETTLE


_RELIABILITY = {1: "reliable", 2: "best_effort"}
_DURABILITY = {1: "transient_local", 2: "volatile"}


def _policy_name(value: Any, numeric: dict[int, str]) -> str:
    if isinstance(value, bool):
        return ""
    if isinstance(value, int):
        return numeric.get(value, "")
    return str(value).strip().lower()


def playback_qos(qos_yaml: str):
    """A publisher QoSProfile from recorded ``offered_qos_profiles`` (rosbag2's adaptation).

    Reliable unless some publisher was best effort; transient local only if every publisher
    was; keep_last with the largest recorded depth (10 if none is known). Accepts the string
    and the older integer enum spellings.
    """
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    try:
        profiles = yaml.safe_load(qos_yaml) if qos_yaml else []
    except yaml.YAMLError:
        profiles = []
    if not isinstance(profiles, list):
        profiles = []
    profiles = [p for p in profiles if isinstance(p, dict)]
    reliabilities = [_policy_name(p.get("reliability"), _RELIABILITY) for p in profiles]
    durabilities = [_policy_name(p.get("durability"), _DURABILITY) for p in profiles]
    depths = [p.get("depth") for p in profiles]
    depths = [d for d in depths if isinstance(d, int) and not isinstance(d, bool) and d > 0]
    latched = bool(profiles) and all(d == "transient_local" for d in durabilities)
    best_effort = any(r == "best_effort" for r in reliabilities)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=max(depths) if depths else 10,
        reliability=ReliabilityPolicy.BEST_EFFORT if best_effort
        else ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)


class Player:
    """Publishes a bag's messages with their recorded relative timing."""

    def __init__(self, node, reader, args: argparse.Namespace, runtime: Runtime) -> None:
        from rosgraph_msgs.msg import Clock

        from quad_mpc.bag import message_class
        from quad_sim.errors import ConfigError

        self.node, self.reader, self.args, self.runtime = node, reader, args, runtime
        recorded = reader.topics
        if getattr(args, "namespace", None):
            from quad_mpc.ros.replay.common import vehicle_namespace
            from quad_mpc.topics import role_of

            ns = vehicle_namespace(reader, args.namespace)
            recorded = {t: ty for t, ty in recorded.items()
                        if t.startswith(ns + "/") or (role_of(t) or ("/",))[0] == ""}
        if args.topics:
            unknown = sorted(set(args.topics) - set(recorded))
            if unknown:
                raise BadInput(f"topics not in the bag: {', '.join(unknown)} (it has "
                                f"{', '.join(sorted(recorded))})")
            recorded = {t: recorded[t] for t in args.topics}
        remap = dict(args.remap)
        meta = reader.channel_metadata
        self.publishers: dict[str, Any] = {}
        for topic, type_name in recorded.items():
            if not type_name:
                print(f"{PROG}: warning: {topic} has no schema; skipped", file=sys.stderr)
                continue
            try:
                cls = message_class(type_name)
            except ConfigError as exc:
                print(f"{PROG}: warning: {topic} skipped: {exc}", file=sys.stderr)
                continue
            qos = playback_qos(meta.get(topic, {}).get("offered_qos_profiles", ""))
            self.publishers[topic] = node.create_publisher(cls, remap.get(topic, topic), qos)
        if not self.publishers:
            raise BadInput("no topic of the bag can be replayed here")
        self.clock_pub = None
        self.clock_period = 0.0
        if args.clock is not None and "/clock" not in self.publishers:
            from quad_mpc.ros.qos import DATA

            self.clock_pub = node.create_publisher(Clock, remap.get("/clock", "/clock"), DATA)
            self.clock_period = 1.0 / args.clock
        self._clock_msg = Clock
        self.counts = {topic: 0 for topic in self.publishers}

    def wait_for_subscribers(self, timeout: float) -> None:
        deadline = time.monotonic() + timeout
        while True:
            missing = [t for t, p in self.publishers.items() if p.get_subscription_count() < 1]
            if not missing or time.monotonic() >= deadline:
                break
            self.runtime.sleep(0.02)
        if missing:
            print(f"{PROG}: warning: no subscriber after {timeout} s on: "
                  f"{', '.join(missing)}", file=sys.stderr)
        else:
            # The publishers see their subscribers; give the subscribers as long to see the
            # publishers (until then a reliable reader drops the data, and a volatile writer
            # re-sends it only on its next heartbeat, 3 s by default).
            self.runtime.sleep(SUBSCRIBER_SETTLE)

    def _publish_clock(self, log_ns: int) -> None:
        msg = self._clock_msg()
        msg.clock.sec, msg.clock.nanosec = divmod(int(log_ns), 1_000_000_000)
        self.clock_pub.publish(msg)
        self._last_clock = time.monotonic()

    def play_once(self) -> int:
        start_ns = (self.reader.start_time_ns or 0) + round(self.args.start * 1e9)
        rate = self.args.rate
        fast = self.args.fast
        wall0 = time.monotonic()
        self._last_clock = -math.inf
        sent = 0
        for message in self.reader.messages(list(self.publishers)):
            self.runtime.check()
            if message.log_time_ns < start_ns:
                continue
            offset = (message.log_time_ns - start_ns) * 1e-9 / rate
            if not fast:
                while True:
                    remaining = wall0 + offset - time.monotonic()
                    if remaining <= 0.0:
                        break
                    if self.clock_pub is not None:
                        now = time.monotonic()
                        if now - self._last_clock >= self.clock_period:
                            bag_ns = start_ns + round((now - wall0) * rate * 1e9)
                            self._publish_clock(min(bag_ns, message.log_time_ns))
                        remaining = min(remaining, self.clock_period)
                    self.runtime.sleep(remaining)
            if self.clock_pub is not None and (
                    fast or time.monotonic() - self._last_clock >= self.clock_period):
                self._publish_clock(message.log_time_ns)
            self.publishers[message.topic].publish(message.data)
            self.counts[message.topic] += 1
            sent += 1
        return sent

    def finish(self) -> None:
        from rclpy.duration import Duration

        deadline = time.monotonic() + self.args.ack_timeout
        for pub in self.publishers.values():
            left = max(0.0, deadline - time.monotonic())
            pub.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9)))


def play(reader, args: argparse.Namespace, runtime: Runtime) -> int:
    from rclpy.node import Node

    node = Node("replay")
    try:
        player = Player(node, reader, args, runtime)
        if args.wait_for_subscribers is not None:
            player.wait_for_subscribers(args.wait_for_subscribers)
        runtime.sleep(args.delay)
        started = time.monotonic()
        loops = 0
        while True:
            sent = player.play_once()
            loops += 1
            if not args.loop or sent == 0:
                break
        player.finish()
        elapsed = time.monotonic() - started
        total = sum(player.counts.values())
        print(f"{PROG}: published {total} messages in {elapsed:.3f} s"
              + (f" ({loops} loops)" if args.loop else ""))
        for topic, count in player.counts.items():
            print(f"  {topic}: {count}")
    finally:
        node.destroy_node()
    return EXIT_OK
