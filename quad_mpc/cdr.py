"""CDR, the bytes of a ROS 2 message, written once for the project (no rclpy needed).

* the lockstep loop's hot messages, packed and read with :mod:`struct` (below);
* the leading fields of any message, read from its bytes without decoding the rest:
  :func:`cdr_stamp_ns` (a leading Header or Time), :func:`cdr_run_token` (the ``run_token``
  after a Header), :func:`leading_string` (a leading string, e.g. std_msgs/String) -- what the
  recorder needs of every message it writes;
* :func:`message_encoder`: any message type from its definition, through ``mcap_ros2``'s
  serializer (tests, benches, tools that write bags).

The hot messages, packed with :mod:`struct`:

Why hand-written: in a lockstep run at 50 Hz every control step builds, publishes and takes
several messages, and rclpy's message objects are the dominant cost of a step (each field
setter validates, ``publish`` converts the whole object to C again, a taken message is built
field by field in Python). A message whose layout is fixed but for a few strings packs with
one precompiled :class:`struct.Struct` in about a microsecond, and ``Publisher.publish``
sends ``bytes`` as they are (``publish_raw``); a raw subscription hands over the bytes, of
which a node needs a few fields. ``bench/bench_lockstep.py`` measures the effect;
``test/nodes/test_cdr.py`` checks that every encoder's bytes deserialize (rclpy) to the message
that :mod:`quad_mpc.ros.conversions` builds from the same values, and that the decoders read
what rclpy serialized.

The encoding is what rmw_fastrtps writes: the 4-byte encapsulation header ``00 01 00 00``
(plain CDR, little endian), then the fields in order, each primitive aligned to its size
(at most 8) counted from the end of the header; a string is a uint32 length including the
terminating NUL, then the bytes and the NUL; a fixed array is its elements; a sequence is a
uint32 count, then the elements. Padding bytes are zero (rclpy leaves them unset: the bytes
differ there only, the messages do not).
"""

from __future__ import annotations

import struct
from collections.abc import Mapping
from functools import lru_cache
from types import SimpleNamespace
from typing import Any, Callable, Sequence

from quad_sim.errors import ConfigError
from quad_mpc.stamps import MAX_STAMP_NS

#: Encapsulation header of little-endian plain CDR (the one this module reads and writes).
CDR_LE = b"\x00\x01\x00\x00"

_SIZES = {"b": 1, "B": 1, "?": 1, "i": 4, "I": 4, "f": 4, "q": 8, "Q": 8, "d": 8}


def _split(ns: int) -> tuple[int, int]:
    """Integer ns -> (sec, nanosec), rejected where int32 seconds cannot hold it."""
    if not 0 <= ns <= MAX_STAMP_NS:
        raise ConfigError(f"stamp {ns} ns is not representable: allowed 0..{MAX_STAMP_NS} ns "
                          f"(int32 seconds)")
    return divmod(ns, 1_000_000_000)


class _Message:
    """A message layout built field by field with CDR alignment: strings known when it is
    built are constants of the layout, every other field is a value of ``pack``."""

    def __init__(self) -> None:
        self.parts = ["<4s"]   # the encapsulation header (not counted in the alignment)
        self.offset = 0
        self.order: list[bytes | None] = []   # None: the next value; bytes: a constant

    def _align(self, size: int) -> None:
        pad = -self.offset % size
        if pad:
            self.parts.append(f"{pad}x")
            self.offset += pad

    def field(self, code: str, count: int = 1) -> "_Message":
        """``count`` primitives of struct ``code`` (one of b B ? i I f q Q d)."""
        size = _SIZES[code]
        self._align(size)
        self.parts.append(f"{count}{code}")
        self.offset += size * count
        self.order.extend([None] * count)
        return self

    def stamp(self) -> "_Message":
        """builtin_interfaces/Time: int32 sec, uint32 nanosec."""
        return self.field("i").field("I")

    def text(self, value: str) -> "_Message":
        """A string of the layout: its length and bytes (NUL-terminated) are a constant."""
        data = value.encode() + b"\0"
        self._align(4)
        self.parts.append(f"{4 + len(data)}s")
        self.offset += 4 + len(data)
        self.order.append(struct.pack("<I", len(data)) + data)
        return self

    def compile(self) -> "Compiled":
        return Compiled(struct.Struct("".join(self.parts)), self.order)


class Compiled:
    """``pack(values)`` -> CDR bytes, the layout's constant strings in their places."""

    def __init__(self, st: struct.Struct, order: list[bytes | None]) -> None:
        self.struct = st
        self.const_at = [(i, c) for i, c in enumerate(order) if c is not None]

    def pack(self, values: list) -> bytes:
        """``values``: the layout's values in order (the list is modified)."""
        for i, c in self.const_at:   # ascending positions: each insert shifts the later ones
            values.insert(i, c)
        return self.struct.pack(CDR_LE, *values)


# ---------------------------------------------------------------------------- encoders
@lru_cache(maxsize=None)
def _quad_state(frame_id: str) -> Compiled:
    m = _Message().stamp().text(frame_id).field("Q")
    return m.field("d", 12).field("d", 4).compile()


def quad_state(x: Sequence[float], stamp_ns: int, rotor_speeds: Sequence[float],
               run_token: int, frame_id: str) -> bytes:
    """quad_msgs/QuadState: state (12,) NED/FRD, rotor speeds (4,)."""
    sec, nsec = _split(stamp_ns)
    return _quad_state(frame_id).pack([sec, nsec, run_token, *x, *rotor_speeds])


@lru_cache(maxsize=None)
def _odometry(frame_id: str, child: str) -> Compiled:
    m = _Message().stamp().text(frame_id).text(child)
    # pose: position (3), orientation (4), covariance (36); twist: linear, angular, covariance
    return m.field("d", 7).field("d", 36).field("d", 6).field("d", 36).compile()


_ZEROS36 = (0.0,) * 36


def odometry(position, orientation, linear, angular, stamp_ns: int, frame_id: str,
             child_frame_id: str) -> bytes:
    """nav_msgs/Odometry with zero covariances."""
    sec, nsec = _split(stamp_ns)
    return _odometry(frame_id, child_frame_id).pack(
        [sec, nsec, *position, *orientation, *_ZEROS36, *linear, *angular, *_ZEROS36])


_CLOCK = _Message().stamp().compile()


def clock(stamp_ns: int) -> bytes:
    """rosgraph_msgs/Clock."""
    return _CLOCK.pack(list(_split(stamp_ns)))


@lru_cache(maxsize=64)
def _measurement(frame_id: str, indices: bytes) -> Compiled:
    m = _Message().stamp().text(frame_id).field("Q", 2)   # run_token, sequence
    m.field("I").field("B", len(indices))            # uint8[] indices
    return m.field("I").field("d", len(indices)).compile()   # float64[] values


def measurement(indices: bytes, values: Sequence[float], stamp_ns: int, run_token: int,
                sequence: int, frame_id: str) -> bytes:
    """quad_msgs/Measurement (``indices``: one byte per measured component)."""
    if len(values) != len(indices):
        raise ConfigError(f"measurement has {len(indices)} indices but {len(values)} values")
    sec, nsec = _split(stamp_ns)
    n = len(indices)
    return _measurement(frame_id, indices).pack([sec, nsec, run_token, sequence, n, *indices,
                                                 n, *values])


@lru_cache(maxsize=8)
def _control(frame_id: str) -> Compiled:
    return _Message().stamp().text(frame_id).field("Q", 2).field("d", 4).stamp().compile()


def control(u: Sequence[float], stamp_ns: int, valid_until_ns: int, run_token: int,
            sequence: int, frame_id: str) -> bytes:
    """quad_msgs/ControlInput."""
    sec, nsec = _split(stamp_ns)
    vsec, vnsec = _split(valid_until_ns)
    return _control(frame_id).pack([sec, nsec, run_token, sequence, *u, vsec, vnsec])


@lru_cache(maxsize=16)
def _path(frame_id: str, n: int) -> Compiled:
    m = _Message().stamp().text(frame_id).field("I")
    for _ in range(n):   # geometry_msgs/PoseStamped: header, position (3), orientation (4)
        m.stamp().text(frame_id).field("d", 7)
    return m.compile()


def path(stamp_ns: int, stamps_ns: Sequence[int], positions: Sequence[Sequence[float]],
         orientations: Sequence[Sequence[float]], frame_id: str) -> bytes:
    """nav_msgs/Path: poses (position (3), quaternion xyzw (4)) stamped ``stamps_ns``, all in
    ``frame_id``."""
    n = len(stamps_ns)
    if not len(positions) == len(orientations) == n:
        raise ConfigError(f"path has {n} stamps, {len(positions)} positions and "
                          f"{len(orientations)} orientations")
    values: list = [*_split(stamp_ns), n]
    for s, p, q in zip(stamps_ns, positions, orientations):
        values.extend(_split(s))
        values.extend(p)
        values.extend(q)
    return _path(frame_id, n).pack(values)


def pose_stamped(stamp_ns: int, position: Sequence[float], orientation: Sequence[float],
                 frame_id: str) -> bytes:
    """geometry_msgs/PoseStamped."""
    return _pose_stamped(frame_id).pack([*_split(stamp_ns), *position, *orientation])


@lru_cache(maxsize=8)
def _pose_stamped(frame_id: str) -> Compiled:
    return _Message().stamp().text(frame_id).field("d", 7).compile()


@lru_cache(maxsize=64)
def _tf_message(frame_id: str, child_frame_id: str) -> Compiled:
    # uint32 count (1), geometry_msgs/TransformStamped: header, child frame, translation (3),
    # rotation (4)
    m = _Message().field("I").stamp().text(frame_id).text(child_frame_id)
    return m.field("d", 7).compile()


def tf_message(stamp_ns: int, frame_id: str, child_frame_id: str,
               translation: Sequence[float], rotation: Sequence[float]) -> bytes:
    """tf2_msgs/TFMessage holding one transform, ``frame_id`` -> ``child_frame_id``
    (translation (3) [m], rotation quaternion xyzw (4))."""
    return _tf_message(frame_id, child_frame_id).pack(
        [1, *_split(stamp_ns), *translation, *rotation])


@lru_cache(maxsize=64)
def _marker_array(layout: tuple[tuple[str, str, int], ...]) -> Compiled:
    """visualization_msgs/MarkerArray of markers ``(frame_id, ns, number of points)``: the
    fields quad_mpc sets, the rest empty."""
    m = _Message().field("I")
    for frame_id, ns, n in layout:
        m.stamp().text(frame_id).text(ns).field("i", 3)   # header, ns, id, type, action
        m.field("d", 7).field("d", 3).field("f", 4)       # pose, scale, color (float32)
        m.stamp().field("?").field("I")                   # lifetime, frame_locked, points:
        if n:                                             # (no alignment for no element)
            m.field("d", 3 * n)
        m.field("I").text("")                             # colors, texture_resource
        m.stamp().text("").text("").field("I")            # texture: header, format, data
        m.field("I").text("").text("")                    # uv_coordinates, text, mesh_resource
        m.text("").field("I").field("?")                  # mesh_file, use_embedded_materials
    return m.compile()


def marker_array(stamp_ns: int, markers: Sequence[tuple]) -> bytes:
    """visualization_msgs/MarkerArray, every marker ADD with an identity pose and no
    lifetime. ``markers``: ``(frame_id, ns, id, type, scale (3), color rgba (4), frame_locked,
    points)`` each, ``points`` the n points' coordinates in one flat list (x0, y0, z0, x1, ...)
    [m]."""
    sec, nsec = _split(stamp_ns)
    values: list = [len(markers)]
    layout = []
    for frame_id, ns, ident, kind, scale, color, locked, points in markers:
        if len(points) % 3:
            raise ConfigError(f"marker {ns}/{ident}: {len(points)} coordinates, not 3 per point")
        values += [sec, nsec, ident, kind, 0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, *scale,
                   *color, 0, 0, bool(locked), len(points) // 3, *points,
                   0, 0, 0, 0, 0, 0, False]
        layout.append((frame_id, ns, len(points) // 3))
    return _marker_array(tuple(layout)).pack(values)


#: MpcStatus fields after the header, in message order: (name, struct code); "s" a string
#: (mode_text, solver_status, disturbance_model: ``mpc_status`` packs them in this order),
#: "D" the float64[] disturbance estimate.
STATUS_FIELDS = (
    ("mode", "B"), ("mode_text", "s"), ("solver_status", "s"), ("iterations", "I"),
    ("solve_time", "d"), ("step_time", "d"), ("cost", "d"), ("fallback", "?"),
    ("clipped", "?"), ("disturbance_estimate", "D"), ("disturbance_model", "s"),
    ("predicted_length", "I"), ("state_age", "d"), ("reference_age", "d"),
    ("solver_failures_total", "Q"), ("fallbacks_total", "Q"), ("rejected_inputs_total", "Q"),
    ("stamp_rejections_total", "Q"), ("rejected_out_of_range", "Q"),
    ("rejected_duplicate", "Q"), ("rejected_out_of_order", "Q"), ("rejected_stale", "Q"),
    ("rejected_future", "Q"), ("rejected_foreign", "Q"), ("messages_lost_total", "Q"))
_STATUS_DEFAULTS = {"s": "", "D": (), "?": False, "d": 0.0}
_STATUS_NAMES = frozenset(name for name, _ in STATUS_FIELDS)


@lru_cache(maxsize=256)
def _status(frame_id: str, texts: tuple[str, ...], n_dist: int
            ) -> tuple[Compiled, tuple[tuple[str, object], ...], tuple[tuple[str, object], ...]]:
    """The layout for these strings and estimate length, and the (name, default) of the
    fields before and after the disturbance estimate."""
    m = _Message().stamp().text(frame_id)
    it = iter(texts)
    before: list[tuple[str, object]] = []
    after: list[tuple[str, object]] = []
    names = before
    for name, code in STATUS_FIELDS:
        if code == "s":
            m.text(next(it))
        elif code == "D":
            m.field("I")
            if n_dist:
                m.field("d", n_dist)
            names = after
        else:
            m.field(code)
            names.append((name, _STATUS_DEFAULTS.get(code, 0)))
    return m.compile(), tuple(before), tuple(after)


def mpc_status(stamp_ns: int, frame_id: str = "", **fields) -> bytes:
    """quad_msgs/MpcStatus from keyword fields named as in the message (the others zero,
    false or empty, as in a new message)."""
    if not fields.keys() <= _STATUS_NAMES:
        raise ConfigError(f"MpcStatus has no field(s) {sorted(set(fields) - _STATUS_NAMES)}")
    get = fields.get
    texts = (str(get("mode_text", "")), str(get("solver_status", "")),
             str(get("disturbance_model", "")))
    dist = list(map(float, get("disturbance_estimate", ())))
    packer, before, after = _status(frame_id, texts, len(dist))
    values = [*_split(stamp_ns), *[get(n, d) for n, d in before], len(dist), *dist,
              *[get(n, d) for n, d in after]]
    return packer.pack(values)


# ---------------------------------------------------------------------------- decoders
_U32 = struct.Struct("<I")
_2U64 = struct.Struct("<2Q")
_STAMP_STR = struct.Struct("<iII")     # sec, nanosec, frame_id length
_CONTROL_TAIL = struct.Struct("<QQddddiI")


def little_endian(data: bytes) -> bool:
    """The bytes are plain little-endian CDR (what this module reads)."""
    return data[:2] == CDR_LE[:2]


def _after_header(data: bytes) -> tuple[int, int, str, int]:
    """(sec, nanosec, frame_id, offset after the frame_id) of a message starting with a
    std_msgs/Header; offsets count from the end of the encapsulation header."""
    sec, nsec, n = _STAMP_STR.unpack_from(data, 4)
    end = 16 + n
    if n < 1 or end > len(data) or data[end - 1] != 0:
        raise ConfigError("malformed message: bad header frame_id")
    return sec, nsec, data[16:end - 1].decode(errors="replace"), end - 4


def _aligned(offset: int, size: int) -> int:
    return offset + (-offset % size)


_TIME = struct.Struct("<iI")


def read_clock(data: bytes) -> int:
    """The time [ns] of little-endian CDR rosgraph_msgs/Clock bytes (ConfigError if they are
    malformed)."""
    try:
        sec, nsec = _TIME.unpack_from(data, 4)
    except struct.error as exc:
        raise ConfigError(f"malformed Clock ({len(data)} bytes): {exc}") from None
    return sec * 1_000_000_000 + nsec


class Control:
    """The fields of a quad_msgs/ControlInput that sim_node reads (``stamp``: has ``sec`` and
    ``nanosec``, like the message's ``header.stamp``)."""

    __slots__ = ("stamp_ns", "sec", "nanosec", "frame_id", "run_token", "sequence", "u",
                 "valid_until_ns")

    def __init__(self, sec: int, nanosec: int, frame_id: str, run_token: int, sequence: int,
                 u: tuple[float, ...], valid_until_ns: int) -> None:
        self.sec, self.nanosec, self.frame_id = sec, nanosec, frame_id
        self.stamp_ns = sec * 1_000_000_000 + nanosec
        self.run_token, self.sequence, self.u = run_token, sequence, u
        self.valid_until_ns = valid_until_ns

    @property
    def stamp(self) -> "Control":
        return self

    @classmethod
    def read(cls, data: bytes) -> "Control":
        """From little-endian CDR bytes; ConfigError if they are malformed."""
        try:
            sec, nsec, frame_id, off = _after_header(data)
            (token, seq, u1, u2, u3, u4, vs, vn) = _CONTROL_TAIL.unpack_from(
                data, 4 + _aligned(off, 8))
        except (struct.error, ConfigError) as exc:
            raise ConfigError(f"malformed ControlInput ({len(data)} bytes): {exc}") from None
        return cls(sec, nsec, frame_id, token, seq, (u1, u2, u3, u4),
                   vs * 1_000_000_000 + vn)

    @classmethod
    def of(cls, msg) -> "Control":
        """From a quad_msgs/ControlInput message object."""
        s, v = msg.header.stamp, msg.valid_until
        return cls(s.sec, s.nanosec, msg.header.frame_id, msg.run_token, msg.sequence,
                   (msg.u1, msg.u2, msg.u3, msg.u4), v.sec * 1_000_000_000 + v.nanosec)


class MeasurementData:
    """The fields of a quad_msgs/Measurement that mpc_node reads."""

    __slots__ = ("stamp_ns", "sec", "nanosec", "run_token", "sequence", "indices", "values")

    def __init__(self, sec: int, nanosec: int, run_token: int, sequence: int, indices: bytes,
                 values: tuple[float, ...]) -> None:
        self.sec, self.nanosec = sec, nanosec
        self.stamp_ns = sec * 1_000_000_000 + nanosec
        self.run_token, self.sequence = run_token, sequence
        self.indices, self.values = indices, values

    @property
    def stamp(self) -> "MeasurementData":
        return self

    @classmethod
    def read(cls, data: bytes) -> "MeasurementData":
        """From little-endian CDR bytes; ConfigError if they are malformed."""
        try:
            sec, nsec, _, off = _after_header(data)
            off = _aligned(off, 8)
            token, seq = _2U64.unpack_from(data, 4 + off)
            (n,) = _U32.unpack_from(data, 20 + off)
            off += 20
            indices = bytes(data[4 + off:4 + off + n])
            if len(indices) != n:
                raise ConfigError("truncated indices")
            off = _aligned(off + n, 4)
            (k,) = _U32.unpack_from(data, 4 + off)
            off = _aligned(off + 4, 8) if k else off + 4
            values = struct.unpack_from(f"<{k}d", data, 4 + off)
        except (struct.error, ConfigError) as exc:
            raise ConfigError(f"malformed Measurement ({len(data)} bytes): {exc}") from None
        return cls(sec, nsec, token, seq, indices, values)

    @classmethod
    def of(cls, msg) -> "MeasurementData":
        """From a quad_msgs/Measurement message object."""
        s = msg.header.stamp
        return cls(s.sec, s.nanosec, msg.run_token, msg.sequence, bytes(msg.indices),
                   tuple(msg.values))


# ---------------------------------------------------------------------------- any message
def cdr_stamp_ns(data: bytes) -> int | None:
    """The leading stamp of a CDR-serialized message [ns], None if too short.

    Own code because ``rclpy.serialization.deserialize_message`` (and ``mcap_ros2``'s decoder)
    decode the whole message, far more than the two integers needed per received message.
    CDR: a 4-byte encapsulation header (byte 1 = 0x01: little endian), then the first field;
    a leading Header/Time starts with ``int32 sec, uint32 nanosec``.
    """
    if len(data) < 12:
        return None
    fmt = "<iI" if data[1] == 1 else ">iI"
    sec, nsec = struct.unpack_from(fmt, data, 4)
    return sec * 1_000_000_000 + nsec


def cdr_run_token(data: bytes) -> int | None:
    """The ``run_token`` after the leading Header of a CDR-serialized message, None if too
    short (only for types where :func:`quad_mpc.bag.stats.carries_run_token` holds).

    Header: ``int32 sec, uint32 nanosec, string frame_id`` (uint32 length with the NUL, then
    the bytes); the uint64 is aligned to 8 bytes from the start of the data (after the
    4-byte encapsulation header), as CDR aligns primitives to their size.
    """
    if len(data) < 16:
        return None
    order = "<" if data[1] == 1 else ">"
    (length,) = struct.unpack_from(order + "I", data, 12)
    offset = ((12 + length + 7) & ~7) + 4       # body offset 8 + 4 + length, aligned
    if len(data) < offset + 8:
        return None
    return struct.unpack_from(order + "Q", data, offset)[0]


def leading_string(data: bytes) -> str:
    """The string that starts a CDR-serialized message (e.g. std_msgs/String's ``data``):
    uint32 length with the NUL, then the bytes. ValueError or struct.error if malformed."""
    (length,) = struct.unpack_from("<I" if data[1] == 1 else ">I", data, 4)
    return bytes(data[8:8 + length]).rstrip(b"\0").decode()


# ---------------------------------------------------------------------------- any type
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

    # Here, not on top: quad_mpc.bag's __init__ loads this module (bag.stats), and
    # bag.definitions would load that __init__ first.
    from quad_mpc.bag.definitions import message_definition, split_type_name

    text = message_definition(type_name, search_paths) if definition is None else definition
    package, name = split_type_name(type_name)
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
    if isinstance(value, Mapping):
        return SimpleNamespace(**{str(k): _as_fields(v) for k, v in value.items()})
    if isinstance(value, (list, tuple)):
        return [_as_fields(v) for v in value]
    if hasattr(value, "tolist") and hasattr(value, "ndim"):  # numpy array or scalar
        return value.tolist()
    return value
