"""BagWriter: a rosbag2 (Jazzy) bag directory with one MCAP file, profile ``ros2``.

Layout::

    <directory>/
        metadata.yaml            rosbag2 bag information (written by BagWriter.close)
        <basename>_0.mcap        MCAP file, profile "ros2"

The MCAP file follows the ``ros2`` profile as rosbag2's MCAP storage plugin writes it: one schema
per message type (name ``pkg/msg/Type``, encoding ``ros2msg``, data = the full concatenated
``.msg`` definition, see :func:`~quad_mpc.bag.definitions.message_definition`), one channel per
topic (message encoding ``cdr``, metadata ``offered_qos_profiles`` and ``topic_type_hash``),
messages = the CDR bytes a ROS 2 serializer produces. Chunks carry CRCs of their uncompressed
data and the data section and summary carry CRCs too, so any damage is detected. The run
configuration goes into MCAP metadata records (:meth:`BagWriter.add_metadata`). Records are
written by ``mcap``'s ``Writer``.
"""

from __future__ import annotations

import operator
import os
import threading
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from quad_mpc.bag.definitions import message_definition, split_type_name, type_description_hash
from quad_mpc.bag.provenance import package_version
from quad_mpc.bag.qos import parse_qos_yaml
from quad_sim.errors import ConfigError

__all__ = ["BagWriter", "COMPRESSIONS", "METADATA_VERSION"]

#: rosbag2 metadata.yaml format version written (ROS 2 Jazzy writes 9).
METADATA_VERSION = 9

#: Chunk compressions the writer offers.
COMPRESSIONS = ("zstd", "lz4", "none")


@dataclass
class _Topic:
    name: str
    type_name: str
    channel_id: int
    qos_yaml: str
    type_hash: str
    count: int = 0
    first_received: float | None = None   # monotonic [s] its first message was received
    first_on_disk: float | None = None    # ... to the return of the flush that wrote it [s]


def _check_str_dict(what: str, data: Mapping[str, str]) -> dict[str, str]:
    if not isinstance(data, Mapping):
        raise ConfigError(f"{what} must be a mapping of str to str, got {type(data).__name__}")
    out = {}
    for key, value in data.items():
        if not isinstance(key, str) or not isinstance(value, str):
            raise ConfigError(f"{what} must map str to str; entry {key!r}: {value!r} is "
                              f"{type(key).__name__} -> {type(value).__name__}")
        out[key] = value
    return out


class BagWriter:
    """Writes a rosbag2 (Jazzy) bag directory with one MCAP file.

    Parameters
    ----------
    directory : str or Path
        Bag directory to create (must not exist, or be empty). The MCAP file is
        ``<directory>/<basename>_0.mcap``.
    compression : {"zstd", "lz4", "none"}
        Chunk compression.
    chunk_size : int
        A chunk is written when its uncompressed size exceeds this [bytes].
    flush_period : float, optional
        Also write the open chunk (and flush it to the OS) once its oldest message is this old
        [s, wall clock], checked on every :meth:`write` and :meth:`flush_due`. Bounds what a
        killed process loses whatever the message rate; the first message of every topic is
        flushed at once (:attr:`first_on_disk`). ``None`` = size-based chunks only (call
        :meth:`flush` yourself).
    metadata_extra : mapping of str to str, optional
        Goes into metadata.yaml's ``custom_data``.
    search_paths : sequence of str, optional
        Where :func:`message_definition` looks for ``.msg`` files (default AMENT_PREFIX_PATH).
    fsync : bool
        Also ``os.fsync`` the file on every :meth:`flush` (survives power loss, not just a
        killed process).
    basename : str, optional
        File name stem: the MCAP file is ``<basename>_0.mcap`` (default: the directory's
        name, as rosbag2 names it).

    Notes
    -----
    Thread-safe: every public method takes an internal lock. While the writer is open it holds
    an exclusive advisory lock (``flock``) on the MCAP file, released by the kernel when the
    process ends however it ends, so :func:`~quad_mpc.bag.recovery.reindex` can tell a bag
    being recorded from one whose recorder was killed.
    """

    def __init__(self, directory: str | os.PathLike[str], compression: str = "zstd",
                 chunk_size: int = 1 << 20, metadata_extra: Mapping[str, str] | None = None,
                 search_paths: Sequence[str] | None = None, fsync: bool = False,
                 flush_period: float | None = None, basename: str | None = None) -> None:
        import fcntl

        from mcap.writer import CompressionType, Writer

        if compression not in COMPRESSIONS:
            raise ConfigError(f"compression {compression!r} is not one of {COMPRESSIONS}")
        if not isinstance(chunk_size, int) or isinstance(chunk_size, bool) or chunk_size < 1:
            raise ConfigError(f"chunk_size must be a positive integer [bytes], got "
                              f"{chunk_size!r}")
        if flush_period is not None and not (isinstance(flush_period, (int, float))
                                             and 0.0 < flush_period < float("inf")):
            raise ConfigError(f"flush_period must be a positive number of seconds or None, "
                              f"got {flush_period!r}")
        self._flush_period = flush_period
        self._pending_since: float | None = None   # monotonic time of the open chunk's first
        self._awaiting_disk: list[_Topic] = []     # topics whose first message is not flushed
        self._custom_data = _check_str_dict("metadata_extra", metadata_extra or {})
        self._compression = compression
        self._search_paths = search_paths
        self._fsync = bool(fsync)
        self.directory = Path(directory)
        if self.directory.exists() and (not self.directory.is_dir()
                                        or any(self.directory.iterdir())):
            raise ConfigError(f"bag directory {self.directory} already exists and is not an "
                              "empty directory; choose a new path")
        basename = basename or self.directory.resolve().name or "bag"
        self.path = self.directory / f"{basename}_0.mcap"
        try:
            self.directory.mkdir(parents=True, exist_ok=True)
            self._stream = open(self.path, "wb")  # noqa: SIM115 - closed in close()
            fcntl.flock(self._stream.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            raise ConfigError(f"cannot create bag {self.path}: {exc}") from exc
        kind = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4,
                "none": CompressionType.NONE}[compression]
        try:
            self._writer = Writer(self._stream, chunk_size=chunk_size, compression=kind,
                                  use_chunking=True, enable_crcs=True, enable_data_crcs=True)
        except Exception as exc:  # mcap raises UnsupportedCompressionError
            self._stream.close()
            raise ConfigError(f"cannot write {compression} chunks: {exc}") from exc
        import mcap

        self.library = (f"quad_mpc/{package_version()} "
                        f"(mcap-python/{getattr(mcap, '__version__', '?')})")
        self._writer.start(profile="ros2", library=self.library)
        self._stream.flush()
        self._lock = threading.RLock()
        self._topics: dict[str, _Topic] = {}
        self._schemas: dict[str, int] = {}
        self._start_ns: int | None = None
        self._end_ns: int | None = None
        self._wall_ns: list[int] = []            # [first, last] publish time written
        self._closed = False

    # -- context manager ---------------------------------------------------------------------
    def __enter__(self) -> "BagWriter":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @property
    def closed(self) -> bool:
        """True after :meth:`close`."""
        return self._closed

    @property
    def first_on_disk(self) -> dict[str, float]:
        """Per topic, the seconds [monotonic clock] from the reception of its first message
        (``received`` of :meth:`write`, default: the call) to the return of the write + flush
        that put that message's chunk into the OS page cache (with ``fsync=True``: on the
        device); topics whose first message is not flushed yet are absent."""
        with self._lock:
            return {name: t.first_on_disk for name, t in self._topics.items()
                    if t.first_on_disk is not None}

    @property
    def unflushed_age(self) -> float:
        """How long [s, monotonic] the oldest message not yet handed to the OS has waited in
        the open chunk (0.0: none waits): how far the file lags behind the reception."""
        since = self._pending_since
        return 0.0 if since is None else max(0.0, time.monotonic() - since)

    @property
    def counts(self) -> dict[str, int]:
        """Messages written per topic so far."""
        with self._lock:
            return {name: topic.count for name, topic in self._topics.items()}

    def _check_open(self) -> None:
        if self._closed:
            raise ConfigError(f"bag {self.path} is closed")

    def add_topic(self, topic: str, type_name: str, qos_yaml: str = "",
                  definition: str | None = None, type_hash: str | None = None) -> int:
        """Register a topic (MCAP schema + channel); returns its channel id.

        Parameters
        ----------
        topic : str
            Topic name, e.g. ``"/quad/state"``.
        type_name : str
            ``"pkg/msg/Type"``.
        qos_yaml : str
            ``offered_qos_profiles`` (YAML list, see :func:`qos_profile_yaml`); ``""`` = none
            known.
        definition : str, optional
            Full ros2msg definition text; default :func:`message_definition` of the type.
        type_hash : str, optional
            RIHS01 type hash; default :func:`type_description_hash` of the type.

        Raises
        ------
        ConfigError
            Bad names, unknown type definition, QoS not YAML, or the topic already exists with
            another type.
        """
        with self._lock:
            self._check_open()
            if not isinstance(topic, str) or not topic:
                raise ConfigError(f"topic must be a non-empty string, got {topic!r}")
            split_type_name(type_name)
            existing = self._topics.get(topic)
            if existing is not None:
                if existing.type_name != type_name:
                    raise ConfigError(f"topic {topic} is already recorded with type "
                                      f"{existing.type_name}, not {type_name}")
                return existing.channel_id
            if not isinstance(qos_yaml, str):
                raise ConfigError(f"qos_yaml of {topic} must be a str, got {qos_yaml!r}")
            parse_qos_yaml(topic, qos_yaml)
            if type_hash is None:
                type_hash = type_description_hash(type_name, self._search_paths)
            schema_id = self._schemas.get(type_name)
            if schema_id is None:
                text = (message_definition(type_name, self._search_paths)
                        if definition is None else definition)
                if not isinstance(text, str):
                    raise ConfigError(f"definition of {type_name} must be a str")
                schema_id = self._writer.register_schema(type_name, "ros2msg",
                                                         text.encode("utf-8"))
                self._schemas[type_name] = schema_id
            channel_id = self._writer.register_channel(
                topic, "cdr", schema_id,
                {"offered_qos_profiles": qos_yaml, "topic_type_hash": type_hash})
            self._topics[topic] = _Topic(topic, type_name, channel_id, qos_yaml, type_hash)
            return channel_id

    def write(self, topic: str, data: bytes | bytearray | memoryview, log_time_ns: int,
              publish_time_ns: int | None = None, received: float | None = None) -> None:
        """Append one CDR-serialized message.

        Parameters
        ----------
        topic : str
            A topic registered with :meth:`add_topic`.
        data : bytes-like
            The serialized message (as ``rclpy.serialization.serialize_message`` returns it,
            or a raw subscription delivers it).
        log_time_ns : int
            Log time [ns]: what players pace by (the recorder: simulated time, see
            :mod:`quad_mpc.ros.nodes.recorder_node`; rosbag2: the receive time).
        publish_time_ns : int, optional
            Publish time [ns]; default ``log_time_ns`` (the recorder: wall-clock receive
            time).
        received : float, optional
            When the message was received [s, ``time.monotonic()``]; default: this call. Only
            a topic's first message uses it (:attr:`first_on_disk`).
        """
        with self._lock:
            self._check_open()
            entry = self._topics.get(topic)
            if entry is None:
                raise ConfigError(f"topic {topic!r} was not added (call add_topic first)")
            log_time_ns = self._check_time("log_time_ns", log_time_ns)
            publish_time_ns = (log_time_ns if publish_time_ns is None
                               else self._check_time("publish_time_ns", publish_time_ns))
            if not isinstance(data, (bytes, bytearray, memoryview)):
                raise ConfigError(f"data for {topic} must be bytes, got {type(data).__name__}")
            self._writer.add_message(entry.channel_id, log_time=log_time_ns, data=bytes(data),
                                     publish_time=publish_time_ns,
                                     sequence=entry.count & 0xFFFFFFFF)
            if entry.count == 0:
                entry.first_received = time.monotonic() if received is None else received
                self._awaiting_disk.append(entry)
            entry.count += 1
            if not self._wall_ns:
                self._wall_ns = [publish_time_ns, publish_time_ns]
            self._wall_ns = [min(self._wall_ns[0], publish_time_ns),
                             max(self._wall_ns[1], publish_time_ns)]
            if self._flush_period is not None:
                now = time.monotonic()
                if self._awaiting_disk:
                    # a topic's first message: on disk at once (a few tiny chunks per run)
                    self._flush_locked()
                elif self._pending_since is None:
                    self._pending_since = now
                elif now - self._pending_since >= self._flush_period:
                    self._flush_locked()
            if self._start_ns is None or log_time_ns < self._start_ns:
                self._start_ns = log_time_ns
            if self._end_ns is None or log_time_ns > self._end_ns:
                self._end_ns = log_time_ns

    @staticmethod
    def _check_time(name: str, value: int) -> int:
        try:
            number = operator.index(value)  # ints and numpy integers, not floats
        except TypeError:
            number = None
        if isinstance(value, bool) or number is None or not 0 <= number < 1 << 64:
            raise ConfigError(f"{name} must be an integer number of nanoseconds in "
                              f"[0, 2**64), got {value!r}")
        return number

    def add_metadata(self, name: str, data: Mapping[str, str]) -> None:
        """Write an MCAP metadata record (e.g. ``"run_config"``: parameters, scenario, seed).

        Written immediately (outside chunks) and flushed to the OS.
        """
        with self._lock:
            self._check_open()
            if not isinstance(name, str) or not name:
                raise ConfigError(f"metadata name must be a non-empty str, got {name!r}")
            self._writer.add_metadata(name, _check_str_dict(f"metadata {name!r}", data))
            self._stream.flush()

    def add_attachment(self, name: str, data: bytes, media_type: str = "application/octet-stream"
                       ) -> None:
        """Write an MCAP attachment (e.g. the scenario YAML file), flushed to the OS."""
        with self._lock:
            self._check_open()
            if not isinstance(name, str) or not name:
                raise ConfigError(f"attachment name must be a non-empty str, got {name!r}")
            if not isinstance(data, (bytes, bytearray, memoryview)):
                raise ConfigError(f"attachment {name!r} must be bytes")
            if not isinstance(media_type, str):
                raise ConfigError(f"media_type of attachment {name!r} must be a str")
            now = time.time_ns()
            self._writer.add_attachment(create_time=now, log_time=now, name=name,
                                        media_type=media_type, data=bytes(data))
            self._stream.flush()

    def flush(self) -> None:
        """Write the open chunk (if it holds messages) and flush the file to the OS.

        After this returns, a reader sees every message written so far even if the process is
        killed (SIGKILL) before :meth:`close`. With ``fsync=True`` also forces it to disk.
        """
        with self._lock:
            if not self._closed:
                self._flush_locked()

    def flush_due(self) -> None:
        """:meth:`flush` if the open chunk's oldest message is ``flush_period`` s old (call it
        from a timer: :meth:`write` checks only when a message comes)."""
        with self._lock:
            if (not self._closed and self._pending_since is not None
                    and self._flush_period is not None
                    and time.monotonic() - self._pending_since >= self._flush_period):
                self._flush_locked()

    def _flush_locked(self) -> None:
        self._writer.flush()
        self._pending_since = None
        if self._fsync:
            os.fsync(self._stream.fileno())
        self._note_on_disk()

    def _note_on_disk(self) -> None:
        """The first messages written so far are on disk now: their :attr:`first_on_disk`."""
        if self._awaiting_disk:
            done = time.monotonic()
            for entry in self._awaiting_disk:
                entry.first_on_disk = done - entry.first_received
            self._awaiting_disk.clear()

    def bag_info(self) -> dict[str, Any]:
        """The ``rosbag2_bagfile_information`` mapping (metadata.yaml content) as of now."""
        with self._lock:
            start = self._start_ns or 0
            duration = (self._end_ns - self._start_ns) if self._start_ns is not None else 0
            total = sum(t.count for t in self._topics.values())
            custom = dict(self._custom_data)
            custom.setdefault("mcap_chunk_compression", self._compression)
            if self._wall_ns:
                # The publish times' span (the recorder: wall-clock receive times), next to
                # duration/starting_time, which follow the log times (simulated time).
                custom.setdefault("publish_time_start_ns", str(self._wall_ns[0]))
                custom.setdefault("publish_time_duration_ns",
                                  str(self._wall_ns[1] - self._wall_ns[0]))
            return {
                "version": METADATA_VERSION,
                "storage_identifier": "mcap",
                "duration": {"nanoseconds": duration},
                "starting_time": {"nanoseconds_since_epoch": start},
                "message_count": total,
                "topics_with_message_count": [
                    {"topic_metadata": {
                        "name": t.name, "type": t.type_name, "serialization_format": "cdr",
                        "offered_qos_profiles": parse_qos_yaml(t.name, t.qos_yaml),
                        "type_description_hash": t.type_hash},
                     "message_count": t.count}
                    for t in self._topics.values()],
                # rosbag2-level (file/message) compression: none. MCAP compresses its chunks
                # internally, which rosbag2 does not list here (see custom_data).
                "compression_format": "",
                "compression_mode": "",
                "relative_file_paths": [self.path.name],
                "files": [{"path": self.path.name,
                           "starting_time": {"nanoseconds_since_epoch": start},
                           "duration": {"nanoseconds": duration},
                           "message_count": total}],
                "custom_data": custom,
                "ros_distro": os.environ.get("ROS_DISTRO", "jazzy"),
            }

    def close(self) -> None:
        """Finish the MCAP file (summary, footer) and write metadata.yaml. Idempotent."""
        with self._lock:
            if self._closed:
                return
            self._closed = True
            try:
                info = self.bag_info()
                # rosbag2's MCAP plugin stores the bag information in the file too, so a
                # lone .mcap still carries it.
                self._writer.add_metadata("rosbag2", {
                    "serialized_metadata": yaml.safe_dump(info, sort_keys=False)})
                self._writer.finish()
                self._stream.flush()
                if self._fsync:
                    os.fsync(self._stream.fileno())
                self._note_on_disk()
            finally:
                self._stream.close()
            text = yaml.safe_dump({"rosbag2_bagfile_information": info}, sort_keys=False,
                                  default_flow_style=False)
            tmp = self.directory / "metadata.yaml.tmp"
            tmp.write_text(text, encoding="utf-8")
            os.replace(tmp, self.directory / "metadata.yaml")
