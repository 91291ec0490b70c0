"""BagReader: reads a rosbag2 MCAP bag (any writer's), tolerating damage.

:class:`BagReader` reads record by record (:mod:`quad_mpc.bag.scan`), checking every length
against the bytes that remain and every CRC; a truncated or corrupted file is read up to its
last intact record and reported through ``truncated`` and ``warnings``. It raises nothing but
:class:`~quad_mpc.bag.errors.BagError`. Decoding uses ``mcap_ros2``'s pure-Python CDR decoder,
so no ROS runtime is needed.
"""

from __future__ import annotations

import os
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import yaml

from quad_mpc.bag.errors import BagError
from quad_mpc.bag.scan import MCAP_MAGIC, FileScan, scan_file

__all__ = ["BagAttachment", "BagMessage", "BagReader"]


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


def as_bag_error(exc: Exception, path: Any) -> BagError:
    """Any failure while reading ``path`` as the one error type the reader lets escape."""
    if isinstance(exc, BagError):
        return exc
    if isinstance(exc, MemoryError):
        return BagError(f"out of memory reading {path}")
    if isinstance(exc, OSError):
        return BagError(f"cannot read {path}: {exc.strerror or exc}")
    return BagError(f"cannot read {path}: {type(exc).__name__}: {exc}")


def _decoder(scan: FileScan, channel_id: int) -> Callable[[bytes], Any] | None:
    """A decode function for a channel's messages (None without schema), cached per scan."""
    if channel_id in scan.decoders:
        return scan.decoders[channel_id]
    channel = scan.channels[channel_id]
    schema = scan.schemas.get(channel.schema_id)
    decoder: Callable[[bytes], Any] | None = None
    if schema is not None:
        if scan.decoder_factory is None:
            from mcap_ros2.decoder import DecoderFactory

            scan.decoder_factory = DecoderFactory()
        factory = scan.decoder_factory

        def decode_message(data: bytes, _ch: Any = channel, _schema: Any = schema) -> Any:
            decode = factory.decoder_for(_ch.message_encoding, _schema)
            if decode is None:
                raise BagError(f"no decoder for message encoding {_ch.message_encoding!r} "
                               f"with schema encoding {_schema.encoding!r} on {_ch.topic}")
            return decode(data)
        decoder = decode_message
    scan.decoders[channel_id] = decoder
    return decoder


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
            self._scans: list[FileScan] = []
            for file in self._files:
                scan = FileScan(file)
                for _ in scan_file(scan, keep_attachments=True):
                    pass
                self._scans.append(scan)
        except Exception as exc:  # noqa: BLE001 - the contract: only BagError escapes
            raise as_bag_error(exc, path) from None
        self.warnings: list[str] = list(warnings)
        for scan in self._scans:
            self.warnings.extend(scan.warnings)
            stats = scan.statistics
            if scan.complete and stats is not None and not scan.damaged:
                if stats.message_count != scan.message_count:
                    self.warnings.append(
                        f"{scan.path.name}: the summary counts {stats.message_count} "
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

    def readable_extent(self) -> str:
        """How much of the bag is readable, as a sentence: messages and log-time span, against
        what ``metadata.yaml`` lists and the run's ``duration`` (``run_config``) where known.

        Examples
        --------
        A damaged bag's sentence reads like ``"readable: 1,507 of 2,884 messages, 10.4 s of
        log time of 20.0 s (metadata.yaml); the run was 20.0 s"``.
        """
        start, end = self.start_time_ns, self.end_time_ns
        span = 0.0 if start is None or end is None else (end - start) * 1e-9
        listed = self._listed_in_metadata()
        count = f"{self.message_count:,}" + (f" of {listed[0]:,}" if listed else "")
        text = f"readable: {count} messages, {span:.1f} s of log time"
        if listed:
            text += f" of {listed[1]:.1f} s (metadata.yaml)"
        duration = self.metadata.get("run_config", {}).get("duration")
        try:
            if duration is not None and float(duration) > 0:
                text += f"; the run was {float(duration):.1f} s"
        except ValueError:
            pass
        return text

    def _listed_in_metadata(self) -> tuple[int, float] | None:
        """(messages, duration [s]) of metadata.yaml, None without a usable one."""
        meta_path = self.path / "metadata.yaml"
        if not meta_path.is_file():
            return None
        try:
            info = yaml.safe_load(meta_path.read_text(encoding="utf-8"))
            info = info["rosbag2_bagfile_information"]
            return int(info["message_count"]), int(info["duration"]["nanoseconds"]) * 1e-9
        except Exception:  # noqa: BLE001 - a damaged metadata.yaml is already warned about
            return None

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
        return [BagAttachment(a.name, a.media_type, a.data, a.log_time, a.create_time)
                for scan in self._scans for a in scan.attachments]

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
                replay = FileScan(scan.path)
                for channel_id, sequence, log_time, publish_time, data in scan_file(
                        replay, limit=scan.readable_end, keep_attachments=False):
                    channel = replay.channels[channel_id]
                    if wanted is not None and channel.topic not in wanted:
                        continue
                    schema = replay.schemas.get(channel.schema_id)
                    yield BagMessage(channel.topic, schema.name if schema is not None else "",
                                     log_time, publish_time, data, sequence,
                                     _decoder(replay, channel_id))
        except Exception as exc:  # noqa: BLE001 - the contract: only BagError escapes
            raise as_bag_error(exc, self.path) from None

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


def check_complete(reader: BagReader, readable_part: bool = False) -> str | None:
    """The one rule of the tools for a damaged or truncated bag: refused, unless the user
    asked for its readable part (``--readable-part``).

    Parameters
    ----------
    reader : BagReader
        The bag, opened.
    readable_part : bool
        The user asked for the readable part of a damaged bag.

    Returns
    -------
    str or None
        None for an intact bag; for a damaged one read anyway, the warning to print (how much
        of it is readable).

    Raises
    ------
    BagError
        The bag is damaged or truncated and ``readable_part`` is false; the message says how
        much is readable and names ``--readable-part``.
    """
    if not reader.truncated:
        return None
    what = f"{reader.path} is damaged or truncated ({reader.readable_extent()})"
    if not readable_part:
        raise BagError(f"{what}: refusing to use it as the whole run; --readable-part uses "
                       "the readable part")
    return f"{what}: using the readable part (--readable-part)"

