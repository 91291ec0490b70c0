"""One damage-tolerant pass over an MCAP file: records, chunks, CRCs, where the intact part ends.

Record *contents* are decoded by ``mcap``'s record classes (``mcap.records.Header.read``, ...,
``Chunk.read``, ``Message.read``) and opcodes come from ``mcap.opcode.Opcode``. The walk over
the records, the chunk decompression and the CRC checks are this module's own, because
``mcap.stream_reader.StreamReader`` (mcap 1.6.0) cannot keep the reader's damage contract:

- It parses a record's fields straight from the file stream without bounding them by the
  record's length, and ``ReadDataStream.read`` returns short reads silently: a corrupted string
  or map length reads on into the following records (in a file, ``BufferedReader.read`` even
  allocates the claimed size first) instead of being reported as damage of that record.
- It skips unknown or invalid opcodes silently and never checks that the first record is a
  Header, so a flipped opcode byte in a bag without summary (a killed recorder) goes unnoticed.
- It checks neither the Footer's summary CRC nor an Attachment's CRC, so damage to the summary
  or an attachment of a complete bag goes unnoticed.
- ``breakup_chunk`` decompresses lz4 without an output bound and allocates zstd output of the
  declared, possibly corrupted, uncompressed size; an inner record whose length overruns its
  chunk is read short without an error.
- On damage it raises and its position is lost, so it cannot tell where the intact part ends:
  the second pass of :meth:`BagReader.messages` stops there, so that a file that is still
  growing yields the same messages as the first pass, and the warnings name the byte.

Everything here is bounded by the file size: no length field is trusted before it was checked
against the bytes that remain.
"""

from __future__ import annotations

import io
import os
import struct
import zlib
from collections.abc import Iterator
from pathlib import Path
from typing import Any, Callable

from mcap.opcode import Opcode
from mcap.records import (Attachment, Channel, Chunk, DataEnd, Footer, Header, Message,
                          Metadata, Schema, Statistics)



__all__ = ["FileScan", "MAX_CHUNK_UNCOMPRESSED", "MCAP_MAGIC", "scan_file"]

#: The 8-byte magic at the start and end of every MCAP file.
MCAP_MAGIC = b"\x89MCAP0\r\n"

#: Largest uncompressed chunk the reader accepts [bytes]; a larger declared size is treated as
#: corruption instead of being allocated (the writer's chunks are ~chunk_size, 1 MiB by default).
MAX_CHUNK_UNCOMPRESSED = 1 << 30

_RECORD_HEAD = 9                      # opcode (1 byte) + length (8 bytes)
_VALID_OPCODES = frozenset(int(op) for op in Opcode)
_INVALID_IN_CHUNK = frozenset({Opcode.CHUNK, Opcode.HEADER, Opcode.FOOTER})

#: (channel id, sequence, log time [ns], publish time [ns], CDR bytes)
MessageTuple = tuple[int, int, int, int, bytes]


class _Corrupt(Exception):
    """A record's content does not parse (internal; turned into a warning)."""


class _BoundedStream:
    """The reading interface of ``mcap.data_stream.ReadDataStream`` over an in-memory buffer,
    limited to the current record: a read past :attr:`end` raises instead of returning short
    (mcap's stream returns whatever is there, so an overrun would go unnoticed).

    Every ``read*`` method is called, by the ``read`` classmethods of ``mcap.records`` (e.g.
    ``read2`` for an opcode field, ``read_prefixed_string`` for a name), none by this project.
    """

    __slots__ = ("buf", "count", "end")

    def __init__(self, buf: bytes | memoryview) -> None:
        self.buf = memoryview(buf)
        self.count = 0
        self.end = len(self.buf)

    def record(self, length: int) -> None:
        """Limit reads to the next ``length`` bytes (one record's body)."""
        if length > len(self.buf) - self.count:
            raise _Corrupt(f"inner record claims {length} bytes, "
                           f"{len(self.buf) - self.count} left")
        self.end = self.count + length

    def skip_rest(self) -> None:
        """Continue after the current record (skipping fields a newer writer appended)."""
        self.count = self.end
        self.end = len(self.buf)

    def read(self, length: int) -> bytes:
        if length < 0 or length > self.end - self.count:
            raise _Corrupt(f"a field needs {length} bytes, only {self.end - self.count} left")
        start = self.count
        self.count += length
        return self.buf[start:self.count].tobytes()

    def _int(self, size: int) -> int:
        if size > self.end - self.count:
            raise _Corrupt(f"a field needs {size} bytes, only {self.end - self.count} left")
        start = self.count
        self.count += size
        return int.from_bytes(self.buf[start:self.count], "little")

    def read1(self) -> int:
        return self._int(1)

    def read2(self) -> int:
        return self._int(2)

    def read4(self) -> int:
        return self._int(4)

    def read8(self) -> int:
        return self._int(8)

    def read_prefixed_string(self) -> str:
        try:
            return self.read(self.read4()).decode("utf-8")
        except UnicodeDecodeError as exc:
            raise _Corrupt(f"string is not UTF-8: {exc}") from None


class FileScan:
    """What one pass over one MCAP file found (schemas and channels are ``mcap.records``)."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.profile = ""
        self.library = ""
        self.schemas: dict[int, Schema] = {}
        self.channels: dict[int, Channel] = {}
        self.metadata: list[tuple[str, dict[str, str]]] = []
        self.attachments: list[Attachment] = []
        self.channel_counts: dict[int, int] = {}
        self.message_count = 0
        self.start_ns: int | None = None
        self.end_ns: int | None = None
        self.warnings: list[str] = []
        self.damaged = False
        self.complete = False       # footer and closing magic read
        self.readable_end = 0       # byte offset just after the last intact record
        self.statistics: Statistics | None = None
        # (filled in by the reader: the decode function of each channel)
        self.decoders: dict[int, Callable[[bytes], Any] | None] = {}
        self.decoder_factory: Any = None
        self._unknown_channels: set[int] = set()

    def damage(self, text: str) -> None:
        self.damaged = True
        self.warnings.append(f"{self.path.name}: {text}")


def _decompress(compression: str, data: bytes, size: int) -> bytes:
    """Decompress a chunk, never producing more than ``size + 1`` bytes (mcap's
    ``get_chunk_data_stream`` has no such bound for lz4 and allocates ``size`` for zstd)."""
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


def _add_schema(scan: FileScan, schema: Schema, where: str) -> None:
    if schema.id == 0:
        raise _Corrupt("schema id 0 is reserved")
    old = scan.schemas.get(schema.id)
    if old is not None and (old.name, old.data) != (schema.name, schema.data):
        raise _Corrupt(f"schema {schema.id} redefined differently ({where})")
    scan.schemas[schema.id] = schema


def _add_channel(scan: FileScan, channel: Channel, where: str) -> None:
    old = scan.channels.get(channel.id)
    if old is not None and (old.topic, old.schema_id) != (channel.topic, channel.schema_id):
        raise _Corrupt(f"channel {channel.id} redefined differently ({where})")
    scan.channels[channel.id] = channel


def _message(stream: _BoundedStream, length: int) -> MessageTuple:
    if length < 22:
        raise _Corrupt(f"message record of {length} bytes is shorter than its 22-byte header")
    m = Message.read(stream, length)
    return (m.channel_id, m.sequence, m.log_time, m.publish_time, m.data)


def _parse_chunk(scan: FileScan, body: bytes, offset: int) -> list[MessageTuple]:
    stream = _BoundedStream(body)
    chunk = Chunk.read(stream)
    data = _decompress(chunk.compression, chunk.data, chunk.uncompressed_size)
    size = chunk.uncompressed_size
    if len(data) != size:
        raise _Corrupt(f"decompresses to {len(data)}{'+' if len(data) > size else ''} bytes, "
                       f"declared {size}")
    if chunk.uncompressed_crc != 0:
        actual = zlib.crc32(data)
        if actual != chunk.uncompressed_crc:
            raise _Corrupt(f"CRC mismatch (stored {chunk.uncompressed_crc:#010x}, computed "
                           f"{actual:#010x})")
    inner = _BoundedStream(data)
    messages: list[MessageTuple] = []
    # Schemas/channels of a chunk are committed only if the whole chunk parses.
    new_schemas: list[Schema] = []
    new_channels: list[Channel] = []
    while inner.count < len(inner.buf):
        opcode = inner.read1()
        length = inner.read8()
        inner.record(length)
        if opcode == Opcode.MESSAGE:
            messages.append(_message(inner, length))
        elif opcode == Opcode.SCHEMA:
            new_schemas.append(Schema.read(inner))
        elif opcode == Opcode.CHANNEL:
            new_channels.append(Channel.read(inner))
        elif opcode == 0 or 0x10 <= opcode < 0x80 or opcode in _INVALID_IN_CHUNK:
            raise _Corrupt(f"invalid record opcode {opcode:#04x} inside the chunk")
        inner.skip_rest()
    where = f"chunk at byte {offset}"
    for schema in new_schemas:
        _add_schema(scan, schema, where)
    for channel in new_channels:
        _add_channel(scan, channel, where)
    return messages


def _record_name(opcode: int) -> str:
    try:
        return "".join(part.capitalize() for part in Opcode(opcode).name.split("_"))
    except ValueError:
        return f"record {opcode:#04x}"


def scan_file(scan: FileScan, limit: int | None = None,
              keep_attachments: bool = True) -> Iterator[MessageTuple]:
    """Yield the messages of one MCAP file in file order, recording damage in ``scan``.

    Parameters
    ----------
    scan : FileScan
        Filled in while iterating: schemas, channels, counts, metadata, damage.
    limit : int, optional
        Stop silently at this byte offset (the readable end found by a previous pass), so that
        a second pass over a file that is still growing yields the same messages.
    keep_attachments : bool
        Keep attachment contents in ``scan.attachments``.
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
            if size - pos < _RECORD_HEAD:
                scan.damage(f"record header at byte {pos} is cut off (file ends at byte "
                            f"{size})")
                return
            head = f.read(_RECORD_HEAD)
            opcode, length = head[0], int.from_bytes(head[1:], "little")
            if length > size - pos - _RECORD_HEAD:
                scan.damage(f"{_record_name(opcode)} at byte {pos} claims {length} bytes but "
                            f"only {size - pos - _RECORD_HEAD} remain: truncated or corrupted")
                return
            if opcode == 0 or 0x10 <= opcode < 0x80:
                scan.damage(f"invalid record opcode {opcode:#04x} at byte {pos}: corrupted")
                return
            if first and opcode != Opcode.HEADER:
                scan.damage(f"first record at byte {pos} is not a Header: corrupted")
                return
            body = f.read(length)
            if len(body) != length:  # the file shrank while we read it
                scan.damage(f"record at byte {pos} cut off while reading")
                return
            where = f"{_record_name(opcode)} at byte {pos}"
            stream = _BoundedStream(body)
            messages: list[MessageTuple] = []
            try:
                if opcode == Opcode.HEADER:
                    if not first:
                        raise _Corrupt("second Header record")
                    header = Header.read(stream)
                    scan.profile, scan.library = header.profile, header.library
                elif opcode == Opcode.CHUNK:
                    messages = _parse_chunk(scan, body, pos)
                elif opcode == Opcode.MESSAGE:
                    messages = [_message(stream, length)]
                elif opcode == Opcode.SCHEMA:
                    # (the summary repeats them: a topic without messages is only there)
                    _add_schema(scan, Schema.read(stream), where)
                elif opcode == Opcode.CHANNEL:
                    _add_channel(scan, Channel.read(stream), where)
                elif opcode == Opcode.METADATA:
                    record = Metadata.read(stream)
                    scan.metadata.append((record.name, record.metadata))
                elif opcode == Opcode.ATTACHMENT:
                    attachment = Attachment.read(stream)    # (mcap skips the CRC)
                    crc_end = stream.count - 4
                    crc = int.from_bytes(body[crc_end:crc_end + 4], "little")
                    if crc != 0 and zlib.crc32(memoryview(body)[:crc_end]) != crc:
                        raise _Corrupt("attachment CRC mismatch")
                    if keep_attachments:
                        scan.attachments.append(attachment)
                elif opcode == Opcode.DATA_END:
                    stored = DataEnd.read(stream).data_section_crc
                    if stored != 0 and stored != data_crc:
                        raise _Corrupt(f"data section CRC mismatch (stored {stored:#010x}, "
                                       f"computed {data_crc:#010x}): a record outside the "
                                       "chunks is corrupted")
                    in_summary = True
                    summary_start = pos + _RECORD_HEAD + length
                elif opcode == Opcode.STATISTICS:
                    scan.statistics = Statistics.read(stream)
                elif opcode == Opcode.FOOTER:
                    footer = Footer.read(stream)
                    if footer.summary_crc != 0:
                        _check_summary_crc(f, footer, pos, summary_start)
                        f.seek(pos + _RECORD_HEAD + length)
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
            pos += _RECORD_HEAD + length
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
            if opcode == Opcode.FOOTER:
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


def _check_summary_crc(f: io.BufferedReader, footer: Footer, pos: int,
                       summary_start: int | None) -> None:
    """The footer's CRC covers the summary section up to and including the footer's
    summary offset fields (``mcap`` does not check it)."""
    begin = footer.summary_start if footer.summary_start else pos
    if not len(MCAP_MAGIC) <= begin <= pos:
        raise _Corrupt(f"footer points to a summary at byte {begin}, outside the file's data "
                       f"[8, {pos}]")
    if summary_start is not None and begin != summary_start:
        raise _Corrupt(f"footer points to a summary at byte {begin}, but the data section "
                       f"ends at byte {summary_start}")
    f.seek(begin)
    covered = f.read(pos + _RECORD_HEAD + 16 - begin)
    actual = zlib.crc32(covered)
    if actual != footer.summary_crc:
        raise _Corrupt(f"summary CRC mismatch (stored {footer.summary_crc:#010x}, computed "
                       f"{actual:#010x})")


def top_level_records(data: bytes) -> list[tuple[int, int, int]]:
    """(offset, opcode, length) of the top-level records of an intact MCAP file's bytes.

    For taking a file apart (corruption campaigns and tests); it assumes an intact file and does
    none of :func:`scan_file`'s checks.
    """
    out, pos = [], len(MCAP_MAGIC)
    while pos + 9 <= len(data) - len(MCAP_MAGIC):
        opcode, length = struct.unpack_from("<BQ", data, pos)
        out.append((pos, opcode, length))
        pos += 9 + length
    return out
