"""A checking MCAP record walk, ROS-free: what pdsr_bag's readers and bag_reindex read with.

:class:`McapScan` walks an MCAP file held in a buffer (``bytes`` or an ``mmap``) record by record
and checks everything MCAP lets a reader check: the leading and trailing magic, every record's
length against the file and against its own fields, every chunk's ``uncompressed_crc``, the
data-section CRC in DataEnd and the summary CRC in the Footer (a CRC of 0 means "not written" and
is not checked). Each finding is a :class:`Problem` (one line; ``chunk`` when a chunk is damaged;
``messages``: how many messages it left out). After a damaged record the walk resynchronises on
the next record that checks out (a chunk whose fields agree, DataEnd, the footer). A file
without footer that ends inside a record (a killed recorder) is ``truncated``: the complete
records of the chunk cut short are read. What counts as a detected flip, and why damaged
chunks are left out, is in docs/reliability.md ("Bag integrity").
"""

from __future__ import annotations

import io
import struct
import zlib
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any, NamedTuple

from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.records import (
    Attachment,
    AttachmentIndex,
    Channel,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    MessageIndex,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
)

MAGIC = b"\x89MCAP0\r\n"
OP_HEADER = 0x01
OP_FOOTER = 0x02
OP_SCHEMA = 0x03
OP_CHANNEL = 0x04
OP_MESSAGE = 0x05
OP_CHUNK = 0x06
OP_DATA_END = 0x0F
PREFIX = struct.Struct("<BQ")
"""Every record starts with its opcode and the length of its body (little endian) [bytes]."""
CHUNK_FIXED = struct.Struct("<QQQII")
"""A Chunk's start and end time, uncompressed size, uncompressed CRC, compression name length."""
U64 = struct.Struct("<Q")
MESSAGE_FIXED = struct.Struct("<HIQQ")
"""A Message's channel id, sequence, log time and publish time; the data follows."""
FOOTER_BODY = struct.Struct("<QQI")
"""The Footer's summary start, summary offset start and summary CRC."""
FOOTER_CRC_OFFSET = PREFIX.size + 16
"""Bytes of the Footer record that its summary CRC covers (opcode, length, two offsets)."""
FOOTER_RECORD_BYTES = PREFIX.size + FOOTER_BODY.size
DATA_END_BODY = struct.Struct("<I")
DATA_END_RECORD_START = PREFIX.pack(OP_DATA_END, DATA_END_BODY.size)
DECOMPRESSORS = ("", "zstd", "lz4")
"""Chunk compressions read here (MCAP's well-known ones; "" is uncompressed)."""
MAX_COMPRESSION_NAME = max(map(len, DECOMPRESSORS))
"""Longest chunk compression name a chunk head may have (longer: not a chunk) [bytes]."""
_OTHER_RECORDS = {
    OP_HEADER: Header, OP_FOOTER: Footer, OP_SCHEMA: Schema, OP_CHANNEL: Channel,
    0x07: MessageIndex, 0x08: ChunkIndex, 0x09: Attachment, 0x0A: AttachmentIndex,
    0x0B: Statistics, 0x0C: Metadata, 0x0D: MetadataIndex, 0x0E: SummaryOffset,
    OP_DATA_END: DataEnd,
}
KNOWN_OPCODES = frozenset((*_OTHER_RECORDS, OP_MESSAGE, OP_CHUNK))


class RawMessage(NamedTuple):
    """A Message record (``data``: the serialized payload)."""

    channel_id: int
    sequence: int
    log_time: int
    publish_time: int
    data: bytes


@dataclass(frozen=True)
class Problem:
    """One integrity finding: ``text`` is one line (without the file name)."""

    offset: int
    text: str
    chunk: bool = False
    """A damaged chunk (``ros2 bag info`` counts these as corrupted chunks)."""
    messages: int = 0
    """Messages left out because of it (those whose records still parse)."""


class _ShortFieldError(Exception):
    """A field runs past the end of its record."""


class _StrictStream(ReadDataStream):
    """mcap's field reader over one record body, refusing short reads (mcap's returns them)."""

    def read(self, length: int) -> bytes:
        data = super().read(length) if length else b""
        if len(data) != length:
            raise _ShortFieldError
        return data


def parse_body(opcode: int, body: bytes | memoryview) -> Any:
    """The mcap record of ``opcode`` parsed from ``body``; ValueError if it does not parse."""
    if opcode == OP_MESSAGE:
        if len(body) < MESSAGE_FIXED.size:
            raise ValueError("Message record shorter than its fields")
        return RawMessage(*MESSAGE_FIXED.unpack_from(body), bytes(body[MESSAGE_FIXED.size:]))
    kind = _OTHER_RECORDS.get(opcode)
    if kind is None:
        raise ValueError(f"unknown opcode 0x{opcode:02x}")
    stream = _StrictStream(io.BytesIO(body))
    try:
        record = kind.read(stream)
    except _ShortFieldError:
        raise ValueError(f"{kind.__name__} record does not parse (a field runs past its "
                         "end)") from None
    except UnicodeDecodeError:
        raise ValueError(f"{kind.__name__} record does not parse (a string is not UTF-8)") \
            from None
    except (McapError, struct.error, ValueError) as error:
        raise ValueError(f"{kind.__name__} record does not parse ({type(error).__name__})") \
            from None
    if stream.count > len(body):  # pragma: no cover - the strict stream stops before
        raise ValueError(f"{kind.__name__} record overruns its length")
    return record


def decompress(compression: str, data: bytes | memoryview, size: int,
               partial: bool = False) -> bytes:
    """A chunk's records, uncompressed; ``partial``: as much as a cut-short chunk gives.

    ValueError if it cannot be decompressed to ``size`` bytes (or, partial, at all)."""
    if compression == "":
        return bytes(data)
    try:
        if compression == "zstd":
            try:
                from compression import zstd  # type: ignore[import-not-found]
            except ImportError:
                from backports import zstd  # type: ignore[import-not-found,no-redef]
            if partial:
                return zstd.ZstdDecompressor().decompress(bytes(data))
            out = zstd.decompress(bytes(data))
        elif compression == "lz4":
            import lz4.frame

            if partial:
                return lz4.frame.LZ4FrameDecompressor().decompress(bytes(data))
            out = lz4.frame.decompress(bytes(data))
        else:
            raise ValueError(f"unknown compression {compression!r}")
    except ValueError:
        raise
    except Exception as error:  # the codecs raise their own error types
        raise ValueError(f"{compression} data does not decompress ({type(error).__name__})") \
            from None
    if len(out) != size:
        raise ValueError(f"decompresses to {len(out)} bytes, its header says {size}")
    return out


def split_records(data: bytes) -> tuple[list[tuple[int, Any]], int, str]:
    """``(records, end, why)``: the records of a chunk's uncompressed data that parse, in order,
    as ``(opcode, record)``; ``end``: where parsing stopped; ``why``: "" or why it stopped."""
    records: list[tuple[int, Any]] = []
    pos, size = 0, len(data)
    view = memoryview(data)
    while pos < size:
        if size - pos < PREFIX.size:
            return records, pos, "ends inside a record"
        opcode, length = PREFIX.unpack_from(data, pos)
        end = pos + PREFIX.size + length
        if end > size:
            return records, pos, "ends inside a record"
        if opcode not in KNOWN_OPCODES or opcode == OP_CHUNK:
            return records, pos, f"unknown opcode 0x{opcode:02x}"
        try:
            records.append((opcode, parse_body(opcode, view[pos + PREFIX.size:end])))
        except ValueError as error:
            return records, pos, str(error)
        pos = end
    return records, pos, ""


def count_messages(records: list[tuple[int, Any]]) -> int:
    return sum(1 for opcode, _ in records if opcode == OP_MESSAGE)


@dataclass
class _ChunkHead:
    """The fixed fields of a Chunk record at ``offset``."""

    offset: int
    start_time: int
    end_time: int
    uncompressed_size: int
    crc: int
    compression: str
    records_start: int
    records_length: int

    @property
    def length_from_fields(self) -> int:
        """The record length its own fields imply [bytes]."""
        return self.records_start + self.records_length - self.offset - PREFIX.size


class McapScan:
    """One checking walk over ``buf`` (see the module docstring).

    ``records()`` yields ``(opcode, record)`` for every Header, Schema, Channel, Message
    (:class:`RawMessage`), Metadata and other record read, chunk contents inline. Messages of a
    chunk whose CRC does not match are left out unless ``keep_corrupt``; with ``recover``, the
    records that parse at the start of a chunk whose end cannot be found are read too (the
    reader leaves them out: nothing verifies them).
    """

    def __init__(self, buf: bytes | Any, *, recover: bool = False,
                 keep_corrupt: bool = False) -> None:
        self.buf = buf
        self.size = len(buf)
        self.recover = recover
        self.keep_corrupt = keep_corrupt
        self.problems: list[Problem] = []
        self.truncated = False
        self.saw_header = False
        self.saw_footer = False
        self.saw_data_end = False
        self.chunks = 0
        self.chunks_with_crc = 0
        self.compressions: set[str] = set()
        """Compressions of the chunks whose fields parse ("none" for uncompressed)."""
        self.recovered_messages = 0
        """Messages read from chunks the walk could not verify (cut short or damaged)."""
        self.cut_chunk_messages = 0
        """Complete messages read from a last chunk that the end of the file cuts short."""
        self.has_trailer = self._trailer_ok()
        self.looks_closed = self.has_trailer or (
            self.size >= 2 * len(MAGIC) and bytes(buf[self.size - len(MAGIC):]) == MAGIC)
        """Ends with the magic: a walk that stops short is damage, not a killed recorder."""

    # ------------------------------------------------------------------ helpers
    def _problem(self, offset: int, text: str, *, chunk: bool = False, messages: int = 0) -> None:
        self.problems.append(Problem(offset, text, chunk, messages))

    @property
    def corrupted_chunks(self) -> int:
        return sum(1 for p in self.problems if p.chunk)

    @property
    def skipped_messages(self) -> int:
        return sum(p.messages for p in self.problems)

    def _trailer_ok(self) -> bool:
        """Whether the file ends with a Footer record and the magic (it was closed)."""
        start = self.size - len(MAGIC) - FOOTER_RECORD_BYTES
        if start < len(MAGIC):
            return False
        if bytes(self.buf[self.size - len(MAGIC):]) != MAGIC:
            return False
        return PREFIX.unpack_from(self.buf, start) == (OP_FOOTER, FOOTER_BODY.size)

    def _chunk_head(self, offset: int) -> _ChunkHead | None:
        """The Chunk fields at ``offset`` if they are in the file and name a known compression."""
        body = offset + PREFIX.size
        if body + CHUNK_FIXED.size > self.size:
            return None
        start, end, usize, crc, name_length = CHUNK_FIXED.unpack_from(self.buf, body)
        name_start = body + CHUNK_FIXED.size
        if name_length > MAX_COMPRESSION_NAME or name_start + name_length + U64.size > self.size:
            return None
        try:
            compression = bytes(self.buf[name_start:name_start + name_length]).decode("ascii")
        except UnicodeDecodeError:
            return None
        if compression not in DECOMPRESSORS:
            return None
        (records_length,) = U64.unpack_from(self.buf, name_start + name_length)
        return _ChunkHead(offset, start, end, usize, crc, compression,
                          name_start + name_length + U64.size, records_length)

    def _starts_record(self, offset: int) -> bool:
        """Whether a record can start at ``offset``: the end of the file, or a known opcode."""
        return offset == self.size or (offset < self.size and self.buf[offset] in KNOWN_OPCODES)

    def _plausible_chunk(self, offset: int) -> bool:
        head = self._chunk_head(offset)
        if head is None:
            return False
        (length,) = U64.unpack_from(self.buf, offset + 1)
        end = head.records_start + head.records_length
        return length == head.length_from_fields and end <= self.size and self._starts_record(end)

    def _resync(self, offset: int) -> int:
        """The next offset after ``offset`` where a record that checks out starts: a Chunk whose
        fields agree, DataEnd, or the Footer (closed file); the file size if none."""
        best = self.size
        if self.has_trailer:
            best = self.size - len(MAGIC) - FOOTER_RECORD_BYTES
        end = self.buf.find(DATA_END_RECORD_START, offset + 1, best)
        if end >= 0:
            best = end
        candidate = self.buf.find(b"\x06", offset + 1, best)
        while candidate >= 0:
            if self._plausible_chunk(candidate):
                return candidate
            candidate = self.buf.find(b"\x06", candidate + 1, best)
        return best

    # ------------------------------------------------------------------ the walk
    def records(self) -> Iterator[tuple[int, Any]]:
        buf, size = self.buf, self.size
        if size < len(MAGIC) or bytes(buf[:len(MAGIC)]) != MAGIC:
            raise ValueError("not an MCAP file (bad magic)")
        pos = len(MAGIC)
        first = True
        while pos < size:
            if size - pos < PREFIX.size:
                pos = yield from self._cut(pos, "the file ends inside a record prefix")
                continue
            opcode, length = PREFIX.unpack_from(buf, pos)
            if first and opcode != OP_HEADER:
                self._problem(pos, f"offset {pos}: the first record is not a Header "
                              f"(opcode 0x{opcode:02x})")
            first = False
            if opcode == OP_CHUNK:
                pos = yield from self._chunk(pos, length)
                continue
            end = pos + PREFIX.size + length
            if end > size:
                if not self.has_trailer:
                    pos = yield from self._cut(pos, "the file ends inside a record")
                    continue
                pos = self._skip(pos, f"record (opcode 0x{opcode:02x}) claims {length} bytes, "
                                 "past the end of the file")
                continue
            if opcode not in KNOWN_OPCODES:
                if self._starts_record(end):
                    self._problem(pos, f"offset {pos}: unknown record opcode 0x{opcode:02x} "
                                  f"({length} bytes skipped)")
                    pos = end
                else:
                    pos = self._skip(pos, f"unknown record opcode 0x{opcode:02x}")
                continue
            try:
                record = parse_body(opcode, memoryview(buf)[pos + PREFIX.size:end])
            except ValueError as error:
                if self._starts_record(end):
                    self._problem(pos, f"offset {pos}: {error} ({length} bytes skipped)")
                    pos = end
                else:
                    pos = self._skip(pos, str(error))
                continue
            if opcode == OP_HEADER:
                self.saw_header = True
            elif opcode == OP_DATA_END:
                self._check_data_crc(pos, record)
            elif opcode == OP_FOOTER:
                self._check_footer(pos, record, end)
                return
            yield opcode, record
            pos = end
        if self.looks_closed:
            self._problem(size, "the walk did not reach the footer of a closed file")
        self.truncated = True

    def _cut(self, pos: int, why: str) -> Iterator[tuple[int, Any]]:
        """The end of a file that stops inside a record; returns the file size."""
        if self.looks_closed:
            self._problem(pos, f"offset {pos}: {why}, but the file ends with the MCAP magic")
        return self.size  # the walk ends: ``records`` marks the file truncated
        yield  # pragma: no cover - a generator for ``yield from``

    def _skip(self, pos: int, why: str, messages: int = 0, chunk: bool = False) -> int:
        """Resynchronise after a damaged record at ``pos``; returns where the walk goes on."""
        target = self._resync(pos)
        self._problem(pos, f"offset {pos}: {why}; {target - pos} bytes skipped to the next "
                      "record that checks out", chunk=chunk, messages=messages)
        return target

    def _check_data_crc(self, pos: int, record: DataEnd) -> None:
        self.saw_data_end = True
        if record.data_section_crc:
            actual = zlib.crc32(memoryview(self.buf)[:pos])
            if actual != record.data_section_crc:
                self._problem(pos, f"offset {pos}: data section CRC mismatch (stored "
                              f"{record.data_section_crc:08x}, computed {actual:08x}): the file "
                              "changed after it was written")

    def _check_footer(self, pos: int, footer: Footer, end: int) -> None:
        self.saw_footer = True
        if not self.saw_data_end:
            self._problem(pos, f"offset {pos}: footer without a DataEnd record before it")
        if footer.summary_start > pos or (footer.summary_start and
                                          footer.summary_start < len(MAGIC)):
            self._problem(pos, f"offset {pos}: footer's summary start {footer.summary_start} is "
                          "not in the file")
        elif footer.summary_crc:
            start = footer.summary_start or pos
            actual = zlib.crc32(memoryview(self.buf)[start:pos + FOOTER_CRC_OFFSET])
            if actual != footer.summary_crc:
                self._problem(pos, f"offset {pos}: summary CRC mismatch (stored "
                              f"{footer.summary_crc:08x}, computed {actual:08x})")
        if bytes(self.buf[end:]) != MAGIC:
            self._problem(end, f"offset {end}: the footer is not followed by the MCAP magic "
                          "and the end of the file")

    def _chunk(self, pos: int, length: int) -> Iterator[tuple[int, Any]]:
        """Read the Chunk at ``pos``; returns where the walk goes on."""
        self.chunks += 1
        ordinal = self.chunks
        name = f"chunk {ordinal} at offset {pos}"
        head = self._chunk_head(pos)
        if head is None:
            if pos + PREFIX.size + length > self.size and not self.has_trailer:
                return (yield from self._cut(pos, f"{name}: cut short"))
            return self._skip(pos, f"{name}: its fields do not parse", chunk=True)
        self.compressions.add(head.compression or "none")
        if head.crc:
            self.chunks_with_crc += 1
        from_fields = head.length_from_fields
        lengths = [length] if length == from_fields else [length, from_fields]
        fitting = [n for n in lengths if pos + PREFIX.size + n <= self.size
                   and n >= from_fields - head.records_length]
        if not fitting:
            if not self.has_trailer:
                return (yield from self._cut_chunk(head, name))
            return (yield from self._damaged_chunk(head, name,
                                                   "its length runs past the end of the file"))
        # The length to read it by: the one whose data matches its CRC, else one after which a
        # record starts (the walk must not go on from inside the next record).
        best: tuple[tuple[bool, bool, bool], int, bytes] | None = None
        for candidate in fitting:
            records_length = candidate - (from_fields - head.records_length)
            raw = memoryview(self.buf)[head.records_start:head.records_start + records_length]
            try:
                data = decompress(head.compression, raw, head.uncompressed_size)
            except ValueError:
                continue
            crc_ok = not head.crc or zlib.crc32(data) == head.crc
            follows = self._starts_record(pos + PREFIX.size + candidate)
            score = (crc_ok and head.crc != 0, crc_ok and follows, follows)
            if best is None or score > best[0]:
                best = (score, candidate, data)
        if best is None:
            return (yield from self._damaged_chunk(
                head, name, f"its records do not decompress ({head.compression or 'none'})"))
        (verified, _, follows), used, data = best
        if not (verified or follows):
            return (yield from self._damaged_chunk(head, name, "no record follows it under "
                                                   "any of its lengths"))
        crc_ok = not head.crc or zlib.crc32(data) == head.crc
        end = pos + PREFIX.size + used
        records, stop, why = split_records(data)
        messages = count_messages(records)
        if length != from_fields:
            self._problem(pos, f"{name}: its record length {length} and its fields "
                          f"({from_fields}) disagree; read as {used} bytes", chunk=True)
        if len(data) != head.uncompressed_size:
            self._problem(pos, f"{name}: {len(data)} bytes of records, its uncompressed size "
                          f"field says {head.uncompressed_size}", chunk=True)
        if not crc_ok:
            kept = "kept (--keep-corrupt)" if self.keep_corrupt else "skipped"
            self._problem(pos, f"{name}: CRC mismatch (stored {head.crc:08x}, computed "
                          f"{zlib.crc32(data):08x}); its {messages} messages {kept}", chunk=True,
                          messages=0 if self.keep_corrupt else messages)
            if not self.keep_corrupt:
                return end
            self.recovered_messages += messages
        elif why:
            self._problem(pos, f"{name}: a record at byte {stop} of its data does not parse "
                          f"({why}); read the {messages} messages before it", chunk=True)
        yield from records
        return end

    def _cut_chunk(self, head: _ChunkHead, name: str) -> Iterator[tuple[int, Any]]:
        """A chunk the end of the file cuts short: its complete records (killed recorder)."""
        records = self._partial_records(head)
        messages = count_messages(records)
        self.recovered_messages += messages
        self.cut_chunk_messages += messages
        if self.looks_closed:
            self._problem(head.offset, f"{name}: cut short by the end of a file that ends with "
                          f"the MCAP magic; read its {messages} complete messages", chunk=True)
        yield from records
        return self.size

    def _damaged_chunk(self, head: _ChunkHead, name: str,
                       why: str) -> Iterator[tuple[int, Any]]:
        """A chunk whose end cannot be found: resync; with ``recover``, read what parses."""
        records = self._partial_records(head)
        messages = count_messages(records)
        target = self._resync(head.offset)
        skipped = f"{target - head.offset} bytes skipped to the next record that checks out"
        if self.recover:
            self._problem(head.offset, f"{name}: {why}; read the {messages} messages whose "
                          f"records parse; {skipped}", chunk=True)
            self.recovered_messages += messages
            yield from records
        else:
            self._problem(head.offset, f"{name}: {why}; its {messages} messages left out; "
                          f"{skipped}", chunk=True, messages=messages)
        return target

    def _partial_records(self, head: _ChunkHead) -> list[tuple[int, Any]]:
        """The records that parse from the start of a chunk's data (up to the file's end)."""
        end = min(self.size, head.records_start + head.records_length)
        if end <= head.records_start:
            return []
        raw = memoryview(self.buf)[head.records_start:end]
        try:
            data = decompress(head.compression, raw, head.uncompressed_size, partial=True)
        except ValueError:
            return []
        return split_records(data)[0]

    def summary_records(self) -> list[tuple[int, Any]]:
        """The Schema and Channel records of the summary section of a closed file (empty if
        there is none, or its CRC does not match)."""
        if not self.has_trailer:
            return []
        footer_at = self.size - len(MAGIC) - FOOTER_RECORD_BYTES
        start, _offsets, crc = FOOTER_BODY.unpack_from(self.buf, footer_at + PREFIX.size)
        if not len(MAGIC) <= start <= footer_at:
            return []
        if crc and zlib.crc32(memoryview(self.buf)[start:footer_at + FOOTER_CRC_OFFSET]) != crc:
            return []
        found: list[tuple[int, Any]] = []
        pos = start
        while pos + PREFIX.size <= footer_at:
            opcode, length = PREFIX.unpack_from(self.buf, pos)
            end = pos + PREFIX.size + length
            if end > footer_at:
                break
            if opcode in (OP_SCHEMA, OP_CHANNEL):
                try:
                    found.append((opcode, parse_body(opcode,
                                                     memoryview(self.buf)[pos + 9:end])))
                except ValueError:
                    break
            pos = end
        return found
