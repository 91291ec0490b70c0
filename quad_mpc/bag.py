"""rosbag2-compatible MCAP bags without a ROS runtime: writer, damage-tolerant reader, recovery.

A bag is a directory in the rosbag2 layout (ROS 2 Jazzy, metadata version 9)::

    <directory>/
        metadata.yaml            rosbag2 bag information (written by BagWriter.close)
        <basename>_0.mcap        MCAP file, profile "ros2"

The MCAP file follows the ``ros2`` profile as rosbag2's MCAP storage plugin writes it: one schema
per message type (name ``pkg/msg/Type``, encoding ``ros2msg``, data = the full concatenated
``.msg`` definition, see :func:`message_definition`), one channel per topic (message encoding
``cdr``, metadata ``offered_qos_profiles`` and ``topic_type_hash``), messages = the CDR bytes a
ROS 2 serializer produces. Chunks carry CRCs of their uncompressed data and the data section and
summary carry CRCs too, so any damage is detected. The run configuration goes into MCAP metadata
records (:meth:`BagWriter.add_metadata`).

:class:`BagReader` reads such bags (and any other rosbag2 MCAP bag) record by record, checking
every length against the bytes that remain and every CRC; a truncated or corrupted file is read
up to its last intact record and reported through ``truncated`` and ``warnings``. It raises
nothing but :class:`~quad_sim.errors.BagError`. :func:`recover` rewrites the readable part of a
damaged bag (e.g. after the recorder was killed with SIGKILL) into a complete one.

This module does not import rclpy: decoding uses ``mcap_ros2``'s pure-Python CDR decoder.
"""

from __future__ import annotations

import io
import operator
import os
import re
import struct
import sys
import threading
import time
import zlib
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import yaml

from quad_sim.errors import BagError, ConfigError

__all__ = [
    "BagAttachment", "BagMessage", "BagReader", "BagWriter", "METADATA_VERSION",
    "message_definition", "message_encoder", "qos_profile_yaml", "recover",
    "type_description_hash",
]

#: rosbag2 metadata.yaml format version written (ROS 2 Jazzy writes 9).
METADATA_VERSION = 9

#: The 8-byte magic at the start and end of every MCAP file.
MCAP_MAGIC = b"\x89MCAP0\r\n"

#: Separator between the definitions of a concatenated ros2msg schema (80 '=' characters).
DEFINITION_SEPARATOR = "=" * 80 + "\n"

_COMPRESSIONS = ("zstd", "lz4", "none")

# MCAP opcodes (MCAP specification, "Records").
_OP_HEADER, _OP_FOOTER, _OP_SCHEMA, _OP_CHANNEL, _OP_MESSAGE = 0x01, 0x02, 0x03, 0x04, 0x05
_OP_CHUNK, _OP_MESSAGE_INDEX, _OP_CHUNK_INDEX, _OP_ATTACHMENT = 0x06, 0x07, 0x08, 0x09
_OP_ATTACHMENT_INDEX, _OP_STATISTICS, _OP_METADATA, _OP_METADATA_INDEX = 0x0A, 0x0B, 0x0C, 0x0D
_OP_SUMMARY_OFFSET, _OP_DATA_END = 0x0E, 0x0F
_OP_NAMES = {
    0x01: "Header", 0x02: "Footer", 0x03: "Schema", 0x04: "Channel", 0x05: "Message",
    0x06: "Chunk", 0x07: "MessageIndex", 0x08: "ChunkIndex", 0x09: "Attachment",
    0x0A: "AttachmentIndex", 0x0B: "Statistics", 0x0C: "Metadata", 0x0D: "MetadataIndex",
    0x0E: "SummaryOffset", 0x0F: "DataEnd",
}

#: Largest uncompressed chunk the reader accepts [bytes]; a larger declared size is treated as
#: corruption instead of being allocated (the writer's chunks are ~chunk_size, 1 MiB by default).
MAX_CHUNK_UNCOMPRESSED = 1 << 30

# rmw's RMW_DURATION_INFINITE as rosbag2 (Jazzy) records it for "no deadline/lifespan/lease".
_RMW_INFINITE = {"sec": 9223372036, "nsec": 854775807}


def _package_version() -> str:
    try:
        import quad_mpc

        version = getattr(quad_mpc, "__version__", None)
        if version:
            return str(version)
    except ImportError:  # pragma: no cover - we are inside quad_mpc
        pass
    try:
        from importlib.metadata import version as dist_version

        return dist_version("quad_mpc")
    except Exception:  # noqa: BLE001 - not installed as a distribution: a source checkout
        return "dev"


# --------------------------------------------------------------------------------------------
# Message definitions
# --------------------------------------------------------------------------------------------

# Same grammar rosbag2's LocalMessageDefinitionSource uses (Jazzy): a type name is
# "pkg/Type" or "pkg/msg/Type"; a field type is the first word of a line, with an optional
# array suffix, followed by whitespace. Comment lines start with '#' and never match.
_TYPE_NAME_RE = re.compile(r"^([a-zA-Z0-9_]+)/(?:msg/)?([a-zA-Z0-9_]+)$")
_FIELD_TYPE_RE = re.compile(r"(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+")
_HEADER_FIELD_RE = re.compile(r"(^|\n)([ \t]*)Header(\[[^\]]*\])?([ \t]+)")
_PRIMITIVE_TYPES = frozenset({
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
    "int32", "uint32", "int64", "uint64", "string", "wstring",
})
_MAX_DEFINITION_DEPTH = 50

_definition_cache: dict[tuple[str, tuple[str, ...]], str] = {}
_spec_cache: dict[tuple[str, tuple[str, ...]], tuple[str, tuple[str, ...]]] = {}
_cache_lock = threading.Lock()


def _search_prefixes(search_paths: Sequence[str] | None) -> tuple[str, ...]:
    if search_paths is not None:
        if isinstance(search_paths, (str, bytes, os.PathLike)):
            search_paths = [os.fsdecode(search_paths)]
        return tuple(os.fspath(p) for p in search_paths)
    env = os.environ.get("AMENT_PREFIX_PATH", "")
    prefixes = [p for p in env.split(os.pathsep) if p]
    # Without a sourced ROS environment (e.g. ROS 2 from PyPI in a venv) the interface
    # packages live in the interpreter's prefix.
    if sys.prefix not in prefixes:
        prefixes.append(sys.prefix)
    return tuple(prefixes)


def _split_type_name(type_name: str) -> tuple[str, str]:
    match = _TYPE_NAME_RE.match(type_name)
    if match is None:
        raise ConfigError(f"message type name {type_name!r} is not of the form 'pkg/msg/Type' "
                          "or 'pkg/Type'")
    return match.group(1), match.group(2)


def _find_interface_file(package: str, name: str, suffix: str,
                         prefixes: tuple[str, ...]) -> Path | None:
    for prefix in prefixes:
        for candidate in (Path(prefix, "share", package, "msg", name + suffix),
                          Path(prefix, package, "msg", name + suffix)):
            if candidate.is_file():
                return candidate
    return None


def _load_spec(short_name: str, prefixes: tuple[str, ...]) -> tuple[str, tuple[str, ...]]:
    """Text of ``pkg/Type``'s .msg file (Header shorthand rewritten) and its sorted deps."""
    key = (short_name, prefixes)
    with _cache_lock:
        cached = _spec_cache.get(key)
    if cached is not None:
        return cached
    package, name = _split_type_name(short_name)
    path = _find_interface_file(package, name, ".msg", prefixes)
    if path is None:
        raise ConfigError(
            f"no definition of {package}/msg/{name} found: looked for share/{package}/msg/"
            f"{name}.msg and {package}/msg/{name}.msg under {list(prefixes)} (source the "
            "workspace, set AMENT_PREFIX_PATH or pass search_paths)")
    try:
        text = path.read_bytes().decode("utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"cannot read message definition {path}: {exc}") from exc
    own_header = _find_interface_file(package, "Header", ".msg", prefixes) is not None
    if package != "std_msgs" and not own_header:
        # ROS 1 style 'Header' means std_msgs/Header; spell it out so that every decoder
        # (mcap_ros2, rosbags) resolves it without knowing the shorthand.
        text = _HEADER_FIELD_RE.sub(
            lambda m: f"{m.group(1)}{m.group(2)}std_msgs/Header{m.group(3) or ''}{m.group(4)}",
            text)
    deps: set[str] = set()
    for match in _FIELD_TYPE_RE.finditer(text):
        field_type = match.group(1)
        if field_type in _PRIMITIVE_TYPES:
            continue
        deps.add(field_type if "/" in field_type else f"{package}/{field_type}")
    spec = (text, tuple(sorted(deps)))
    with _cache_lock:
        _spec_cache[key] = spec
    return spec


def message_definition(type_name: str, search_paths: Sequence[str] | None = None) -> str:
    """Full ros2msg definition text of a message type, as rosbag2 writes it into MCAP schemas.

    The text is the type's ``.msg`` file verbatim, then for every nested type, once, in the
    order of a depth-first walk over the alphabetically sorted field types::

        \\n================================================================================
        MSG: pkg/Type
        <pkg/Type's .msg text>

    Parameters
    ----------
    type_name : str
        ``"pkg/msg/Type"`` (or ``"pkg/Type"``), e.g. ``"quad_msgs/msg/QuadState"``.
    search_paths : sequence of str, optional
        Install prefixes to search for ``share/<pkg>/msg/<Type>.msg`` (also
        ``<prefix>/<pkg>/msg/<Type>.msg``, i.e. a source tree). Default: the entries of
        ``AMENT_PREFIX_PATH``, then ``sys.prefix``.

    Returns
    -------
    str
        The concatenated definition (cached per type and search path).

    Raises
    ------
    ConfigError
        The type name is malformed, a definition file is missing, or nesting is too deep.
    """
    prefixes = _search_prefixes(search_paths)
    key = (type_name, prefixes)
    with _cache_lock:
        cached = _definition_cache.get(key)
    if cached is not None:
        return cached
    package, name = _split_type_name(type_name)
    seen: set[str] = set()

    def append_recursive(short_name: str, depth: int) -> str:
        if depth <= 0:
            raise ConfigError(f"message definition of {type_name} nests deeper than "
                              f"{_MAX_DEFINITION_DEPTH} levels (recursive type?)")
        text, deps = _load_spec(short_name, prefixes)
        parts = [text]
        for dep in deps:
            if dep not in seen:
                seen.add(dep)
                parts.append("\n" + DEFINITION_SEPARATOR + f"MSG: {dep}\n")
                parts.append(append_recursive(dep, depth - 1))
        return "".join(parts)

    result = append_recursive(f"{package}/{name}", _MAX_DEFINITION_DEPTH)
    with _cache_lock:
        _definition_cache[key] = result
    return result


def type_description_hash(type_name: str, search_paths: Sequence[str] | None = None) -> str:
    """The RIHS01 type hash rosidl generated for a type (``share/<pkg>/msg/<Type>.json``).

    Returns ``""`` when no generated ``.json`` is found (rosbag2 then records ``""`` too).
    """
    import json

    try:
        package, name = _split_type_name(type_name)
    except ConfigError:
        return ""
    path = _find_interface_file(package, name, ".json", _search_prefixes(search_paths))
    if path is None:
        return ""
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
        for entry in data.get("type_hashes", []):
            if entry.get("type_name") == f"{package}/msg/{name}":
                return str(entry.get("hash_string", ""))
    except (OSError, ValueError, AttributeError, TypeError):
        pass
    return ""


def message_encoder(type_name: str, search_paths: Sequence[str] | None = None,
                    definition: str | None = None) -> Callable[[Any], bytes]:
    """A ROS-free CDR serializer for a message type (``mcap_ros2``'s, from the definition).

    Parameters
    ----------
    type_name : str
        ``"pkg/msg/Type"``.
    search_paths : sequence of str, optional
        As for :func:`message_definition`.
    definition : str, optional
        Full definition text (default: :func:`message_definition`).

    Returns
    -------
    callable
        ``encode(message) -> bytes`` where ``message`` is a mapping (nested mappings for
        nested types; missing fields take their defaults) or an object with the fields as
        attributes. The bytes are what ``rclpy.serialization.serialize_message`` produces.
    """
    from mcap_ros2._dynamic import serialize_dynamic

    text = message_definition(type_name, search_paths) if definition is None else definition
    package, name = _split_type_name(type_name)
    try:
        encoders = serialize_dynamic(type_name, text)
    except Exception as exc:  # noqa: BLE001 - the vendored parser raises various types
        raise ConfigError(f"cannot build a CDR encoder for {type_name}: {exc}") from exc
    encoder = encoders.get(type_name) or encoders.get(f"{package}/{name}")
    if encoder is None:
        raise ConfigError(f"definition text does not define {type_name}")

    def encode(message: Any) -> bytes:
        try:
            return encoder(_as_fields(message))
        except Exception as exc:  # noqa: BLE001 - wrong field types surface as various errors
            raise ConfigError(f"cannot serialize {type_name}: {type(exc).__name__}: {exc}"
                              ) from exc

    return encode


def _as_fields(value: Any) -> Any:
    """Mappings -> attribute objects (mcap_ros2 would read dict methods such as ``values``
    as fields), numpy arrays -> lists, recursively."""
    from types import SimpleNamespace

    if isinstance(value, Mapping):
        return SimpleNamespace(**{str(k): _as_fields(v) for k, v in value.items()})
    if isinstance(value, (list, tuple)):
        return [_as_fields(v) for v in value]
    if hasattr(value, "tolist") and hasattr(value, "ndim"):  # numpy array or scalar
        return value.tolist()
    return value


def qos_profile_yaml(reliability: str = "reliable", durability: str = "volatile",
                     history: str = "keep_last", depth: int = 10) -> str:
    """An ``offered_qos_profiles`` string as rosbag2 (Jazzy) records it for one publisher.

    Parameters
    ----------
    reliability : {"reliable", "best_effort"}
    durability : {"volatile", "transient_local"}
    history : {"keep_last", "keep_all"}
    depth : int
        History depth (>= 0).

    Returns
    -------
    str
        YAML list with one QoS mapping (deadline, lifespan and liveliness lease infinite).
    """
    allowed = {"reliability": ("reliable", "best_effort", "system_default"),
               "durability": ("volatile", "transient_local", "system_default"),
               "history": ("keep_last", "keep_all", "system_default")}
    for name, value in (("reliability", reliability), ("durability", durability),
                        ("history", history)):
        if value not in allowed[name]:
            raise ConfigError(f"QoS {name} {value!r} is not one of {allowed[name]}")
    if not isinstance(depth, int) or isinstance(depth, bool) or depth < 0:
        raise ConfigError(f"QoS depth must be an integer >= 0, got {depth!r}")
    profile = {
        "history": history, "depth": depth, "reliability": reliability,
        "durability": durability, "deadline": dict(_RMW_INFINITE),
        "lifespan": dict(_RMW_INFINITE), "liveliness": "automatic",
        "liveliness_lease_duration": dict(_RMW_INFINITE),
        "avoid_ros_namespace_conventions": False,
    }
    return yaml.safe_dump([profile], sort_keys=False, default_flow_style=False)


def _parse_qos_yaml(topic: str, qos_yaml: str) -> list[Any]:
    if not qos_yaml:
        return []
    try:
        value = yaml.safe_load(qos_yaml)
    except yaml.YAMLError as exc:
        raise ConfigError(f"offered_qos_profiles of {topic} is not valid YAML: {exc}") from exc
    if value is None:
        return []
    if not isinstance(value, list) or not all(isinstance(p, dict) for p in value):
        raise ConfigError(f"offered_qos_profiles of {topic} must be a YAML list of QoS "
                          f"mappings (see qos_profile_yaml), got {type(value).__name__}")
    return value


# --------------------------------------------------------------------------------------------
# Writer
# --------------------------------------------------------------------------------------------

@dataclass
class _Topic:
    name: str
    type_name: str
    channel_id: int
    qos_yaml: str
    type_hash: str
    count: int = 0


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
        A chunk is written when its uncompressed size exceeds this [bytes]. Call
        :meth:`flush` periodically to bound what a crash can lose.
    metadata_extra : mapping of str to str, optional
        Goes into metadata.yaml's ``custom_data``.
    search_paths : sequence of str, optional
        Where :func:`message_definition` looks for ``.msg`` files (default AMENT_PREFIX_PATH).
    fsync : bool
        Also ``os.fsync`` the file on every :meth:`flush` (survives power loss, not just a
        killed process).

    Notes
    -----
    Thread-safe: every public method takes an internal lock.
    """

    def __init__(self, directory: str | os.PathLike[str], compression: str = "zstd",
                 chunk_size: int = 1 << 20, metadata_extra: Mapping[str, str] | None = None,
                 search_paths: Sequence[str] | None = None, fsync: bool = False) -> None:
        from mcap.writer import CompressionType, Writer

        if compression not in _COMPRESSIONS:
            raise ConfigError(f"compression {compression!r} is not one of {_COMPRESSIONS}")
        if not isinstance(chunk_size, int) or isinstance(chunk_size, bool) or chunk_size < 1:
            raise ConfigError(f"chunk_size must be a positive integer [bytes], got "
                              f"{chunk_size!r}")
        self._custom_data = _check_str_dict("metadata_extra", metadata_extra or {})
        self._compression = compression
        self._search_paths = search_paths
        self._fsync = bool(fsync)
        self.directory = Path(directory)
        if self.directory.exists() and (not self.directory.is_dir()
                                        or any(self.directory.iterdir())):
            raise ConfigError(f"bag directory {self.directory} already exists and is not an "
                              "empty directory; choose a new path")
        basename = self.directory.resolve().name or "bag"
        self.path = self.directory / f"{basename}_0.mcap"
        try:
            self.directory.mkdir(parents=True, exist_ok=True)
            self._stream = open(self.path, "wb")  # noqa: SIM115 - closed in close()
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

        self.library = (f"quad_mpc/{_package_version()} "
                        f"(mcap-python/{getattr(mcap, '__version__', '?')})")
        self._writer.start(profile="ros2", library=self.library)
        self._stream.flush()
        self._lock = threading.RLock()
        self._topics: dict[str, _Topic] = {}
        self._schemas: dict[str, int] = {}
        self._start_ns: int | None = None
        self._end_ns: int | None = None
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
            _split_type_name(type_name)
            existing = self._topics.get(topic)
            if existing is not None:
                if existing.type_name != type_name:
                    raise ConfigError(f"topic {topic} is already recorded with type "
                                      f"{existing.type_name}, not {type_name}")
                return existing.channel_id
            if not isinstance(qos_yaml, str):
                raise ConfigError(f"qos_yaml of {topic} must be a str, got {qos_yaml!r}")
            _parse_qos_yaml(topic, qos_yaml)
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
              publish_time_ns: int | None = None) -> None:
        """Append one CDR-serialized message.

        Parameters
        ----------
        topic : str
            A topic registered with :meth:`add_topic`.
        data : bytes-like
            The serialized message (as ``rclpy.serialization.serialize_message`` returns it,
            or a raw subscription delivers it).
        log_time_ns : int
            Receive time [ns] (rosbag2: the recorder's clock when the message arrived).
        publish_time_ns : int, optional
            Send time [ns]; default ``log_time_ns``.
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
            entry.count += 1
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
            if self._closed:
                return
            self._writer.flush()
            if self._fsync:
                os.fsync(self._stream.fileno())

    def bag_info(self) -> dict[str, Any]:
        """The ``rosbag2_bagfile_information`` mapping (metadata.yaml content) as of now."""
        with self._lock:
            start = self._start_ns or 0
            duration = (self._end_ns - self._start_ns) if self._start_ns is not None else 0
            total = sum(t.count for t in self._topics.values())
            custom = dict(self._custom_data)
            custom.setdefault("mcap_chunk_compression", self._compression)
            return {
                "version": METADATA_VERSION,
                "storage_identifier": "mcap",
                "duration": {"nanoseconds": duration},
                "starting_time": {"nanoseconds_since_epoch": start},
                "message_count": total,
                "topics_with_message_count": [
                    {"topic_metadata": {
                        "name": t.name, "type": t.type_name, "serialization_format": "cdr",
                        "offered_qos_profiles": _parse_qos_yaml(t.name, t.qos_yaml),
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
            finally:
                self._stream.close()
            text = yaml.safe_dump({"rosbag2_bagfile_information": info}, sort_keys=False,
                                  default_flow_style=False)
            tmp = self.directory / "metadata.yaml.tmp"
            tmp.write_text(text, encoding="utf-8")
            os.replace(tmp, self.directory / "metadata.yaml")


# --------------------------------------------------------------------------------------------
# Reader
# --------------------------------------------------------------------------------------------

class _Corrupt(Exception):
    """A record's content does not parse (internal; turned into a warning)."""


class _Cursor:
    """Bounds-checked little-endian reads from a bytes buffer."""

    __slots__ = ("buf", "pos", "end")

    def __init__(self, buf: bytes, pos: int = 0, end: int | None = None) -> None:
        self.buf = buf
        self.pos = pos
        self.end = len(buf) if end is None else end

    def remaining(self) -> int:
        return self.end - self.pos

    def _need(self, n: int) -> None:
        if n < 0 or n > self.end - self.pos:
            raise _Corrupt(f"needs {n} bytes, only {self.end - self.pos} left")

    def u8(self) -> int:
        self._need(1)
        value = self.buf[self.pos]
        self.pos += 1
        return value

    def u16(self) -> int:
        self._need(2)
        (value,) = struct.unpack_from("<H", self.buf, self.pos)
        self.pos += 2
        return value

    def u32(self) -> int:
        self._need(4)
        (value,) = struct.unpack_from("<I", self.buf, self.pos)
        self.pos += 4
        return value

    def u64(self) -> int:
        self._need(8)
        (value,) = struct.unpack_from("<Q", self.buf, self.pos)
        self.pos += 8
        return value

    def take(self, n: int) -> bytes:
        self._need(n)
        value = bytes(self.buf[self.pos:self.pos + n])
        self.pos += n
        return value

    def string(self) -> str:
        raw = self.take(self.u32())
        try:
            return raw.decode("utf-8")
        except UnicodeDecodeError as exc:
            raise _Corrupt(f"string is not UTF-8: {exc}") from None

    def str_map(self) -> dict[str, str]:
        length = self.u32()
        self._need(length)
        end = self.pos + length
        out: dict[str, str] = {}
        while self.pos < end:
            key = self.string()
            out[key] = self.string()
        if self.pos != end:
            raise _Corrupt("map overruns its declared length")
        return out


@dataclass(frozen=True)
class BagAttachment:
    """An MCAP attachment: name, media type, content, times [ns]."""

    name: str
    media_type: str
    data: bytes
    log_time_ns: int
    create_time_ns: int


class BagMessage:
    """One message of a bag.

    Attributes
    ----------
    topic, type_name : str
    log_time_ns, publish_time_ns : int
        Receive and send times [ns].
    data : bytes
        The CDR-serialized message.
    decoded : object
        The message decoded (lazily, on first access) by ``mcap_ros2`` into an object with the
        message's fields as attributes; raises BagError if it cannot be decoded.
    """

    __slots__ = ("topic", "type_name", "log_time_ns", "publish_time_ns", "data", "sequence",
                 "_decode", "_decoded")

    def __init__(self, topic: str, type_name: str, log_time_ns: int, publish_time_ns: int,
                 data: bytes, sequence: int = 0,
                 decode: Callable[[bytes], Any] | None = None) -> None:
        self.topic = topic
        self.type_name = type_name
        self.log_time_ns = log_time_ns
        self.publish_time_ns = publish_time_ns
        self.data = data
        self.sequence = sequence
        self._decode = decode
        self._decoded: Any = _UNSET

    @property
    def decoded(self) -> Any:
        if self._decoded is _UNSET:
            if self._decode is None:
                raise BagError(f"no decoder for {self.topic} ({self.type_name or 'no schema'})")
            try:
                self._decoded = self._decode(self.data)
            except BagError:
                raise
            except Exception as exc:  # noqa: BLE001 - the decoder raises anything on garbage
                raise BagError(f"cannot decode {self.type_name} message on {self.topic} at "
                               f"log time {self.log_time_ns} ns: {type(exc).__name__}: "
                               f"{exc}") from None
        return self._decoded

    def __repr__(self) -> str:
        return (f"BagMessage(topic={self.topic!r}, type_name={self.type_name!r}, "
                f"log_time_ns={self.log_time_ns}, {len(self.data)} bytes)")


_UNSET = object()


class _FileScan:
    """What one pass over one MCAP file found."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.profile = ""
        self.library = ""
        self.schemas: dict[int, Any] = {}
        self.channels: dict[int, Any] = {}
        self.metadata: list[tuple[str, dict[str, str]]] = []
        self.attachments: list[BagAttachment] = []
        self.channel_counts: dict[int, int] = {}
        self.message_count = 0
        self.start_ns: int | None = None
        self.end_ns: int | None = None
        self.warnings: list[str] = []
        self.damaged = False
        self.complete = False       # footer and closing magic read
        self.readable_end = 0       # byte offset just after the last intact record
        self.statistics: dict[str, Any] | None = None
        self._decoders: dict[int, Callable[[bytes], Any] | None] = {}
        self._factory: Any = None
        self._unknown_channels: set[int] = set()

    def damage(self, text: str) -> None:
        self.damaged = True
        self.warnings.append(f"{self.path.name}: {text}")

    def decoder(self, channel_id: int) -> Callable[[bytes], Any] | None:
        if channel_id in self._decoders:
            return self._decoders[channel_id]
        channel = self.channels[channel_id]
        schema = self.schemas.get(channel.schema_id)
        decoder: Callable[[bytes], Any] | None = None
        if schema is not None:
            if self._factory is None:
                from mcap_ros2.decoder import DecoderFactory

                self._factory = DecoderFactory()
            factory = self._factory

            def decode_message(data: bytes, _ch: Any = channel, _schema: Any = schema) -> Any:
                decode = factory.decoder_for(_ch.message_encoding, _schema)
                if decode is None:
                    raise BagError(f"no decoder for message encoding {_ch.message_encoding!r} "
                                   f"with schema encoding {_schema.encoding!r} on {_ch.topic}")
                return decode(data)
            decoder = decode_message
        self._decoders[channel_id] = decoder
        return decoder


def _decompress(compression: str, data: bytes, size: int) -> bytes:
    """Decompress a chunk, never producing more than ``size + 1`` bytes."""
    if size > MAX_CHUNK_UNCOMPRESSED:
        raise _Corrupt(f"declares {size} uncompressed bytes (limit {MAX_CHUNK_UNCOMPRESSED})")
    if compression == "":
        return data
    piece = 1 << 20
    if compression == "zstd":
        import zstandard

        out = io.BytesIO()
        try:
            with zstandard.ZstdDecompressor().stream_reader(io.BytesIO(data)) as reader:
                while out.tell() <= size:
                    block = reader.read(min(piece, size + 1 - out.tell()))
                    if not block:
                        break
                    out.write(block)
        except zstandard.ZstdError as exc:
            raise _Corrupt(f"zstd decompression failed: {exc}") from None
        return out.getvalue()
    if compression == "lz4":
        try:
            import lz4.frame
        except ImportError:
            raise _Corrupt("chunk is lz4-compressed but the lz4 package is not installed"
                           ) from None
        out = io.BytesIO()
        try:
            dec = lz4.frame.LZ4FrameDecompressor()
            pending = data
            while out.tell() <= size and not dec.eof:
                block = dec.decompress(pending, max_length=min(piece, size + 1 - out.tell()))
                pending = b""
                if not block and dec.needs_input:
                    break
                out.write(block)
        except RuntimeError as exc:
            raise _Corrupt(f"lz4 decompression failed: {exc}") from None
        return out.getvalue()
    raise _Corrupt(f"unknown chunk compression {compression!r}")


def _schema_record(cur: _Cursor) -> Any:
    from mcap.records import Schema

    schema_id = cur.u16()
    name = cur.string()
    encoding = cur.string()
    data = cur.take(cur.u32())
    return Schema(id=schema_id, name=name, encoding=encoding, data=data)


def _channel_record(cur: _Cursor) -> Any:
    from mcap.records import Channel

    channel_id = cur.u16()
    schema_id = cur.u16()
    topic = cur.string()
    encoding = cur.string()
    metadata = cur.str_map()
    return Channel(id=channel_id, topic=topic, message_encoding=encoding, metadata=metadata,
                   schema_id=schema_id)


_MessageTuple = tuple[int, int, int, int, bytes]


def _add_schema(scan: _FileScan, schema: Any, where: str) -> None:
    if schema.id == 0:
        raise _Corrupt("schema id 0 is reserved")
    old = scan.schemas.get(schema.id)
    if old is not None and (old.name, old.data) != (schema.name, schema.data):
        raise _Corrupt(f"schema {schema.id} redefined differently ({where})")
    scan.schemas[schema.id] = schema


def _add_channel(scan: _FileScan, channel: Any, where: str) -> None:
    old = scan.channels.get(channel.id)
    if old is not None and (old.topic, old.schema_id) != (channel.topic, channel.schema_id):
        raise _Corrupt(f"channel {channel.id} redefined differently ({where})")
    scan.channels[channel.id] = channel


def _parse_chunk(scan: _FileScan, body: bytes, offset: int) -> list[_MessageTuple]:
    cur = _Cursor(body)
    cur.u64()  # message_start_time
    cur.u64()  # message_end_time
    size = cur.u64()
    crc = cur.u32()
    compression = cur.string()
    records_length = cur.u64()
    records = cur.take(records_length)
    data = _decompress(compression, records, size)
    if len(data) != size:
        raise _Corrupt(f"decompresses to {len(data)}{'+' if len(data) > size else ''} bytes, "
                       f"declared {size}")
    if crc != 0:
        actual = zlib.crc32(data)
        if actual != crc:
            raise _Corrupt(f"CRC mismatch (stored {crc:#010x}, computed {actual:#010x})")
    inner = _Cursor(data)
    messages: list[_MessageTuple] = []
    # Schemas/channels of a chunk are committed only if the whole chunk parses.
    new_schemas: list[Any] = []
    new_channels: list[Any] = []
    while inner.remaining():
        opcode = inner.u8()
        length = inner.u64()
        if length > inner.remaining():
            raise _Corrupt(f"inner record claims {length} bytes, {inner.remaining()} left")
        rec = _Cursor(data, inner.pos, inner.pos + length)
        inner.pos += length
        if opcode == _OP_MESSAGE:
            channel_id = rec.u16()
            sequence = rec.u32()
            log_time = rec.u64()
            publish_time = rec.u64()
            messages.append((channel_id, sequence, log_time, publish_time,
                             rec.take(rec.remaining())))
        elif opcode == _OP_SCHEMA:
            new_schemas.append(_schema_record(rec))
        elif opcode == _OP_CHANNEL:
            new_channels.append(_channel_record(rec))
        elif opcode == 0 or 0x10 <= opcode < 0x80 or opcode in (_OP_CHUNK, _OP_HEADER,
                                                                _OP_FOOTER):
            raise _Corrupt(f"invalid record opcode {opcode:#04x} inside the chunk")
    where = f"chunk at byte {offset}"
    for schema in new_schemas:
        _add_schema(scan, schema, where)
    for channel in new_channels:
        _add_channel(scan, channel, where)
    return messages


def _scan_file(scan: _FileScan, limit: int | None = None,
               keep_attachments: bool = True) -> Iterator[_MessageTuple]:
    """Yield the messages of one MCAP file in file order, recording damage in ``scan``.

    ``limit``: stop silently at this byte offset (the readable end found by a previous pass),
    so that a second pass over a file that is still growing yields the same messages.
    """
    path = scan.path
    with open(path, "rb") as f:
        size = os.fstat(f.fileno()).st_size
        if limit is not None:
            size = min(size, limit)
        f.seek(len(MCAP_MAGIC))
        pos = len(MCAP_MAGIC)
        scan.readable_end = pos
        data_crc = zlib.crc32(MCAP_MAGIC)
        summary_start: int | None = None
        first = True
        in_summary = False
        while True:
            if pos == size:
                if limit is None:
                    scan.damage(f"ends at byte {size} without a footer: the writer did not "
                                "finish (killed?); read up to the last complete record")
                return
            if size - pos < 9:
                scan.damage(f"record header at byte {pos} is cut off (file ends at byte "
                            f"{size})")
                return
            head = f.read(9)
            opcode, length = struct.unpack("<BQ", head)
            if length > size - pos - 9:
                scan.damage(f"{_OP_NAMES.get(opcode, f'record {opcode:#04x}')} at byte {pos} "
                            f"claims {length} bytes but only {size - pos - 9} remain: "
                            "truncated or corrupted")
                return
            if opcode == 0 or 0x10 <= opcode < 0x80:
                scan.damage(f"invalid record opcode {opcode:#04x} at byte {pos}: corrupted")
                return
            if first and opcode != _OP_HEADER:
                scan.damage(f"first record at byte {pos} is not a Header: corrupted")
                return
            body = f.read(length)
            if len(body) != length:  # the file shrank while we read it
                scan.damage(f"record at byte {pos} cut off while reading")
                return
            name = _OP_NAMES.get(opcode, f"record {opcode:#04x}")
            where = f"{name} at byte {pos}"
            cur = _Cursor(body)
            messages: list[_MessageTuple] = []
            try:
                if opcode == _OP_HEADER:
                    if not first:
                        raise _Corrupt("second Header record")
                    scan.profile = cur.string()
                    scan.library = cur.string()
                elif opcode == _OP_CHUNK:
                    messages = _parse_chunk(scan, body, pos)
                elif opcode == _OP_MESSAGE:
                    channel_id, sequence = cur.u16(), cur.u32()
                    log_time, publish_time = cur.u64(), cur.u64()
                    messages = [(channel_id, sequence, log_time, publish_time,
                                 cur.take(cur.remaining()))]
                elif opcode == _OP_SCHEMA:
                    # (the summary repeats them: a topic without messages is only there)
                    _add_schema(scan, _schema_record(cur), where)
                elif opcode == _OP_CHANNEL:
                    _add_channel(scan, _channel_record(cur), where)
                elif opcode == _OP_METADATA:
                    record_name = cur.string()
                    scan.metadata.append((record_name, cur.str_map()))
                elif opcode == _OP_ATTACHMENT:
                    log_time, create_time = cur.u64(), cur.u64()
                    att_name, media_type = cur.string(), cur.string()
                    content = cur.take(cur.u64())
                    crc_end = cur.pos
                    crc = cur.u32()
                    if crc != 0 and zlib.crc32(memoryview(body)[:crc_end]) != crc:
                        raise _Corrupt("attachment CRC mismatch")
                    if keep_attachments:
                        scan.attachments.append(BagAttachment(att_name, media_type, content,
                                                              log_time, create_time))
                elif opcode == _OP_DATA_END:
                    stored = cur.u32()
                    if stored != 0 and stored != data_crc:
                        raise _Corrupt(f"data section CRC mismatch (stored {stored:#010x}, "
                                       f"computed {data_crc:#010x}): a record outside the "
                                       "chunks is corrupted")
                    in_summary = True
                    summary_start = pos + 9 + length
                elif opcode == _OP_STATISTICS:
                    stats = {"message_count": cur.u64(), "schema_count": cur.u16(),
                             "channel_count": cur.u32(), "attachment_count": cur.u32(),
                             "metadata_count": cur.u32(), "chunk_count": cur.u32(),
                             "message_start_time": cur.u64(), "message_end_time": cur.u64()}
                    counts_len = cur.u32()
                    counts_cur = _Cursor(cur.take(counts_len))
                    per_channel = {}
                    while counts_cur.remaining():
                        per_channel[counts_cur.u16()] = counts_cur.u64()
                    stats["channel_message_counts"] = per_channel
                    scan.statistics = stats
                elif opcode == _OP_FOOTER:
                    footer_summary_start = cur.u64()
                    cur.u64()   # summary offset start: not needed
                    summary_crc = cur.u32()
                    if summary_crc != 0:
                        begin = footer_summary_start if footer_summary_start else pos
                        if not len(MCAP_MAGIC) <= begin <= pos:
                            raise _Corrupt(f"footer points to a summary at byte {begin}, "
                                           f"outside the file's data [8, {pos}]")
                        if summary_start is not None and begin != summary_start:
                            raise _Corrupt(f"footer points to a summary at byte {begin}, but "
                                           f"the data section ends at byte {summary_start}")
                        f.seek(begin)
                        covered = f.read(pos + 9 + 16 - begin)
                        actual = zlib.crc32(covered)
                        if actual != summary_crc:
                            raise _Corrupt(f"summary CRC mismatch (stored {summary_crc:#010x},"
                                           f" computed {actual:#010x})")
                        f.seek(pos + 9 + length)
                # Index records (MessageIndex, ChunkIndex, ...) are redundant with the data
                # and are skipped; their length was checked above.
            except _Corrupt as exc:
                scan.damage(f"{where} is corrupted: {exc}")
                return
            except Exception as exc:  # noqa: BLE001 - e.g. a decompressor's own error type
                scan.damage(f"{where} is corrupted: {type(exc).__name__}: {exc}")
                return
            first = False
            if not in_summary:
                data_crc = zlib.crc32(body, zlib.crc32(head, data_crc))
            pos += 9 + length
            scan.readable_end = pos
            for message in messages:
                channel_id = message[0]
                if channel_id not in scan.channels:
                    if channel_id not in scan._unknown_channels:
                        scan._unknown_channels.add(channel_id)
                        scan.warnings.append(f"{path.name}: messages on unknown channel id "
                                             f"{channel_id} skipped")
                    continue
                scan.message_count += 1
                scan.channel_counts[channel_id] = scan.channel_counts.get(channel_id, 0) + 1
                log_time = message[2]
                if scan.start_ns is None or log_time < scan.start_ns:
                    scan.start_ns = log_time
                if scan.end_ns is None or log_time > scan.end_ns:
                    scan.end_ns = log_time
                yield message
            if opcode == _OP_FOOTER:
                tail = f.read(len(MCAP_MAGIC) + 1)
                if tail[:len(MCAP_MAGIC)] != MCAP_MAGIC:
                    scan.damage(f"closing magic after the footer at byte {pos} is missing or "
                                "wrong")
                    return
                if len(tail) > len(MCAP_MAGIC):
                    scan.warnings.append(f"{path.name}: extra bytes after the closing magic "
                                         "ignored")
                scan.readable_end = pos + len(MCAP_MAGIC)
                scan.complete = True
                return


def _check_magic(path: Path) -> None:
    try:
        size = path.stat().st_size
        with open(path, "rb") as f:
            magic = f.read(len(MCAP_MAGIC))
    except OSError as exc:
        raise BagError(f"cannot read {path}: {exc.strerror or exc}") from None
    if size == 0:
        raise BagError(f"{path} is empty (0 bytes)")
    if len(magic) < len(MCAP_MAGIC):
        raise BagError(f"{path} is not an MCAP file: only {size} bytes")
    if magic != MCAP_MAGIC:
        raise BagError(f"{path} is not an MCAP file (bad magic {magic[:8]!r})")


def _bag_files(path: Path) -> tuple[list[Path], list[str]]:
    warnings: list[str] = []
    if not path.exists():
        raise BagError(f"no such bag: {path} does not exist")
    if path.is_file():
        return [path], warnings
    if not path.is_dir():
        raise BagError(f"{path} is neither a file nor a directory")
    files: list[Path] = []
    meta_path = path / "metadata.yaml"
    if meta_path.is_file():
        try:
            meta = yaml.safe_load(meta_path.read_text(encoding="utf-8"))
            listed = meta["rosbag2_bagfile_information"]["relative_file_paths"]
            for name in listed:
                candidate = path / str(name)
                if candidate.is_file():
                    files.append(candidate)
                else:
                    warnings.append(f"metadata.yaml lists {name}, which does not exist")
        except Exception as exc:  # noqa: BLE001 - any damage to metadata.yaml: fall back
            warnings.append(f"metadata.yaml unusable ({type(exc).__name__}); using the .mcap "
                            "files in the directory")
            files = []
    if not files:
        files = sorted(p for p in path.glob("*.mcap") if p.is_file())
    if not files:
        raise BagError(f"bag directory {path} contains no .mcap file")
    return files, warnings


class BagReader:
    """Reads a rosbag2 MCAP bag (a bag directory or one ``.mcap`` file), tolerating damage.

    Opening scans every file once, checking lengths and CRCs; damage stops the scan of that
    file at the last intact record, sets :attr:`truncated` and adds a line to :attr:`warnings`.

    Parameters
    ----------
    path : str or Path
        Bag directory (uses metadata.yaml's file list, else every ``*.mcap`` in it) or an
        ``.mcap`` file.

    Raises
    ------
    BagError
        Missing path, not MCAP (bad magic), empty file, directory without ``.mcap``, or any
        other failure to read. No other exception escapes this class.
    """

    def __init__(self, path: str | os.PathLike[str]) -> None:
        try:
            self.path = Path(path)
            self._files, warnings = _bag_files(self.path)
            for file in self._files:
                _check_magic(file)
            self._scans: list[_FileScan] = []
            for file in self._files:
                scan = _FileScan(file)
                for _ in _scan_file(scan, keep_attachments=True):
                    pass
                self._scans.append(scan)
        except BagError:
            raise
        except MemoryError:
            raise BagError(f"out of memory reading {path}") from None
        except OSError as exc:
            raise BagError(f"cannot read {path}: {exc.strerror or exc}") from None
        except Exception as exc:  # noqa: BLE001 - the contract: only BagError escapes
            raise BagError(f"cannot read {path}: {type(exc).__name__}: {exc}") from None
        self.warnings: list[str] = list(warnings)
        for scan in self._scans:
            self.warnings.extend(scan.warnings)
            stats = scan.statistics
            if scan.complete and stats is not None and not scan.damaged:
                if stats["message_count"] != scan.message_count:
                    self.warnings.append(
                        f"{scan.path.name}: the summary counts {stats['message_count']} "
                        f"messages, {scan.message_count} were read")
        self.truncated: bool = any(scan.damaged or not scan.complete for scan in self._scans)

    # -- summary -----------------------------------------------------------------------------
    @property
    def files(self) -> list[Path]:
        """The MCAP files read, in order."""
        return list(self._files)

    @property
    def profile(self) -> str:
        """MCAP profile of the first file (``"ros2"`` for rosbag2 bags)."""
        return self._scans[0].profile

    @property
    def library(self) -> str:
        """Writer library string of the first file."""
        return self._scans[0].library

    @property
    def topics(self) -> dict[str, str]:
        """Topic name -> message type name (``pkg/msg/Type``; ``""`` without schema)."""
        out: dict[str, str] = {}
        for scan in self._scans:
            for channel in scan.channels.values():
                schema = scan.schemas.get(channel.schema_id)
                out.setdefault(channel.topic, schema.name if schema is not None else "")
        return out

    @property
    def channel_metadata(self) -> dict[str, dict[str, str]]:
        """Topic name -> channel metadata (``offered_qos_profiles``, ``topic_type_hash``)."""
        out: dict[str, dict[str, str]] = {}
        for scan in self._scans:
            for channel in scan.channels.values():
                out.setdefault(channel.topic, dict(channel.metadata))
        return out

    @property
    def definitions(self) -> dict[str, tuple[str, str]]:
        """Type name -> (schema encoding, schema text) as stored in the bag."""
        out: dict[str, tuple[str, str]] = {}
        for scan in self._scans:
            for schema in scan.schemas.values():
                out.setdefault(schema.name, (schema.encoding,
                                             schema.data.decode("utf-8", "replace")))
        return out

    @property
    def counts(self) -> dict[str, int]:
        """Readable messages per topic."""
        out: dict[str, int] = {}
        for scan in self._scans:
            for channel_id, count in scan.channel_counts.items():
                topic = scan.channels[channel_id].topic
                out[topic] = out.get(topic, 0) + count
        return out

    @property
    def message_count(self) -> int:
        """Total readable messages."""
        return sum(scan.message_count for scan in self._scans)

    @property
    def start_time_ns(self) -> int | None:
        """Smallest message log time [ns] (None without messages)."""
        values = [s.start_ns for s in self._scans if s.start_ns is not None]
        return min(values) if values else None

    @property
    def end_time_ns(self) -> int | None:
        """Largest message log time [ns] (None without messages)."""
        values = [s.end_ns for s in self._scans if s.end_ns is not None]
        return max(values) if values else None

    @property
    def metadata(self) -> dict[str, dict[str, str]]:
        """MCAP metadata records: name -> key/value dict (a repeated name: the last record)."""
        out: dict[str, dict[str, str]] = {}
        for scan in self._scans:
            for name, data in scan.metadata:
                out[name] = dict(data)
        return out

    @property
    def attachments(self) -> list[BagAttachment]:
        """MCAP attachments, in file order."""
        return [a for scan in self._scans for a in scan.attachments]

    # -- messages ----------------------------------------------------------------------------
    def messages(self, topics: Sequence[str] | str | None = None) -> Iterator[BagMessage]:
        """Yield the readable messages in file order (per file: the order they were written).

        Parameters
        ----------
        topics : str or sequence of str, optional
            Only these topics (default all).

        Yields
        ------
        BagMessage
            With ``decoded`` decoded lazily. Raises only BagError (e.g. the file vanished).
        """
        wanted = {topics} if isinstance(topics, str) else (
            None if topics is None else set(topics))
        try:
            for scan in self._scans:
                replay = _FileScan(scan.path)
                for channel_id, sequence, log_time, publish_time, data in _scan_file(
                        replay, limit=scan.readable_end, keep_attachments=False):
                    channel = replay.channels[channel_id]
                    if wanted is not None and channel.topic not in wanted:
                        continue
                    schema = replay.schemas.get(channel.schema_id)
                    yield BagMessage(channel.topic, schema.name if schema is not None else "",
                                     log_time, publish_time, data, sequence,
                                     replay.decoder(channel_id))
        except BagError:
            raise
        except MemoryError:
            raise BagError(f"out of memory reading {self.path}") from None
        except OSError as exc:
            raise BagError(f"cannot read {self.path}: {exc.strerror or exc}") from None
        except Exception as exc:  # noqa: BLE001 - the contract: only BagError escapes
            raise BagError(f"cannot read {self.path}: {type(exc).__name__}: {exc}") from None

    def summary(self) -> dict[str, Any]:
        """A JSON-friendly description: files, topics, counts, times, truncated, warnings."""
        return {
            "path": str(self.path), "files": [str(p) for p in self._files],
            "profile": self.profile, "library": self.library, "topics": self.topics,
            "counts": self.counts, "message_count": self.message_count,
            "start_time_ns": self.start_time_ns, "end_time_ns": self.end_time_ns,
            "metadata_records": sorted(self.metadata), "truncated": self.truncated,
            "warnings": list(self.warnings),
        }


# --------------------------------------------------------------------------------------------
# Recovery
# --------------------------------------------------------------------------------------------

def recover(src: str | os.PathLike[str], dst: str | os.PathLike[str],
            compression: str = "zstd") -> dict[str, Any]:
    """Rewrite the readable part of a (damaged) bag into a new, complete bag directory.

    Typical use: the recorder was killed (SIGKILL, power loss) so the MCAP file has no summary
    and the directory no metadata.yaml. Everything up to the last intact chunk is copied with
    its schemas (definitions from the source), QoS, metadata records and attachments.

    Parameters
    ----------
    src : str or Path
        Damaged bag directory or .mcap file.
    dst : str or Path
        New bag directory (must not exist or be empty).
    compression : {"zstd", "lz4", "none"}

    Returns
    -------
    dict
        ``source``, ``destination``, ``messages`` (copied), ``counts`` (per topic),
        ``truncated`` (whether the source was damaged) and ``warnings`` (the source's).

    Raises
    ------
    BagError
        The source cannot be read at all. ConfigError: the destination cannot be created.
    """
    reader = BagReader(src)
    types = reader.topics
    meta = reader.channel_metadata
    definitions = reader.definitions
    copied = 0
    with BagWriter(dst, compression=compression,
                   metadata_extra={"recovered_from": str(Path(src).resolve())}) as writer:
        for name, data in reader.metadata.items():
            if name != "rosbag2":  # regenerated by the writer
                writer.add_metadata(name, data)
        for attachment in reader.attachments:
            writer.add_attachment(attachment.name, attachment.data, attachment.media_type)
        for topic, type_name in types.items():
            if not type_name:
                continue
            qos = meta.get(topic, {}).get("offered_qos_profiles", "")
            try:
                _parse_qos_yaml(topic, qos)
            except ConfigError:
                qos = ""
            writer.add_topic(topic, type_name, qos, definition=definitions[type_name][1],
                             type_hash=meta.get(topic, {}).get("topic_type_hash", ""))
        for message in reader.messages():
            if not message.type_name:
                continue
            writer.write(message.topic, message.data, message.log_time_ns,
                         message.publish_time_ns)
            copied += 1
        counts = writer.counts
    return {"source": str(src), "destination": str(dst), "messages": copied,
            "counts": counts, "truncated": reader.truncated, "warnings": list(reader.warnings)}


# --------------------------------------------------------------------------------------------
# Command line: python -m quad_mpc.bag {info,recover}
# --------------------------------------------------------------------------------------------

def main(argv: Sequence[str] | None = None) -> int:
    """``python -m quad_mpc.bag info BAG`` | ``recover SRC DST``; returns the exit code.

    Exit codes: 0 done (``info`` of a damaged bag too: it says so), 2 unusable input.
    """
    import argparse
    import json

    parser = argparse.ArgumentParser(prog="python -m quad_mpc.bag",
                                     description="Inspect or recover a rosbag2 MCAP bag.")
    sub = parser.add_subparsers(dest="command", required=True)
    info = sub.add_parser("info", help="topics, counts, metadata records, damage (JSON)")
    info.add_argument("bag")
    rec = sub.add_parser("recover", help="rewrite the readable part of a damaged bag")
    rec.add_argument("src")
    rec.add_argument("dst", help="new bag directory")
    rec.add_argument("--compression", choices=_COMPRESSIONS, default="zstd")
    args = parser.parse_args(argv)
    try:
        if args.command == "info":
            result = BagReader(args.bag).summary()
        else:
            result = recover(args.src, args.dst, compression=args.compression)
    except (BagError, ConfigError) as exc:
        print(f"quad_mpc.bag: {' '.join(str(exc).split())}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
    try:
        print(json.dumps(result, indent=2))
        sys.stdout.flush()
    except BrokenPipeError:   # e.g. `... info BAG | head`: the reader left, not an error
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    return 0


if __name__ == "__main__":
    sys.exit(main())
