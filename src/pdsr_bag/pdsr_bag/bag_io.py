"""ROS-free bag writing and reading: rosbag2 (version 9) directories with MCAP storage.

Writing uses ``rosbags`` (``Writer(path, version=9, storage_plugin=StoragePlugin.MCAP)``) with
the pdsr_msgs types registered from their ``.msg`` files in the ament index, so the RIHS01 type
hashes are the ones rosidl generated. ``rosbags``' MCAP writer only closes a chunk when it
reaches 1 MiB and writes the summary and footer at close; :meth:`BagWriter.flush` closes the
pending chunk and flushes the file, so a killed recorder leaves complete chunks on disk. Every
chunk carries its CRC, and a closed file its data-section and summary CRCs.

Reading uses :mod:`pdsr_bag.mcap_scan` (the checking record walk: CRCs, lengths, resync after
damage) and ``rosbags``' CDR deserializer with the types taken from the file's own schemas.
It reads bags written here, bags without a footer (recorder killed) and
bare ``.mcap`` files written by other tools (``ros2msg``/``ros2idl`` schemas, ``cdr`` encoding).
Every failure is a :class:`BagError` with a one-line message.
"""

from __future__ import annotations

import io
import mmap
import os
import signal
import struct
import sys
import time
import zlib
from collections import defaultdict
from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mcap.records import Schema as McapSchema
from rosbags.interfaces import (
    Nodetype,
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from rosbags.rosbag2 import CompressionFormat, CompressionMode, StoragePlugin, Writer, WriterError
from rosbags.rosbag2.metadata import dump_qos_v9
from rosbags.rosbag2.storage_mcap import McapWriter, PendingChunk, write_channel, write_schema
from rosbags.typesys import Stores, get_types_from_idl, get_types_from_msg, get_typestore
from ruamel.yaml import YAML

from pdsr_bag.mcap_scan import OP_CHANNEL, OP_MESSAGE, OP_SCHEMA, McapScan, Problem
from pdsr_bag.recorder_config import CHUNK_COMPRESSIONS

MCAP_MAGIC = b"\x89MCAP0\r\n"
PROJECT_MSG_PACKAGES = ("pdsr_msgs",)
ROS_DISTRO = "jazzy"
"""The ``ros_distro`` written into metadata.yaml: the distribution whose messages and type hashes
the bags carry (rosbags itself writes "rosbags" there)."""


_MESSAGE_RECORD = struct.Struct("<BQHIQQ")
"""An MCAP Message record's opcode, record length, then channel id, sequence, log time and publish
time (little endian, no padding), as rosbags' ``McapWriter.write`` writes them."""
_MESSAGE_OPCODE = 0x05
_MESSAGE_FIXED_BYTES = 2 + 4 + 8 + 8
"""Bytes of a Message record before its data (channel id, sequence, two times)."""
_CHUNK_BYTES = 2**20
"""rosbags closes a chunk once its uncompressed size exceeds this [bytes]."""
_RECORD_PREFIX = struct.Struct("<BQ")
_CHUNK_OPCODE = 0x06
_MESSAGE_INDEX_OPCODE = 0x07
_CHUNK_HEAD = struct.Struct("<QQQII")
"""A Chunk's start and end time, uncompressed size, uncompressed CRC, compression name length."""
_FOOTER_RECORD = struct.Struct("<BQQQI")
"""The Footer record: opcode, length, summary start, summary offset start, summary CRC."""
_FOOTER_CRC_AT = 1 + 8 + 8 + 8
"""Offset of the summary CRC in the Footer record; the CRC covers the bytes before it."""
_DATA_END_RECORD = struct.Struct("<BQI")
"""The DataEnd record: opcode, length, data-section CRC."""
_DATA_END_OPCODE = 0x0F
_NO_MESSAGE_YET = 2**63 - 1
"""rosbags' start time of a file or chunk without messages [ns]."""
_CRC_READ_BYTES = 1 << 20
"""Block size of the CRC read-back at close [bytes]."""

INFINITE_DURATION = QosTime(9223372036, 854775807)
"""rosbag2's "infinite" QoS duration (what ``ros2 bag`` stores for unset deadlines etc.)."""


class BagError(Exception):
    """A bag that cannot be written or read; the message is one line, for the user."""


# --------------------------------------------------------------------------- message types


def normalize_msgtype(name: str) -> str:
    """``pkg/Type`` or ``pkg/msg/Type`` -> ``pkg/msg/Type``."""
    parts = name.strip().split("/")
    if len(parts) == 2:
        return f"{parts[0]}/msg/{parts[1]}"
    return name.strip()


def _share_directories(package: str) -> list[Path]:
    """Share directories of ``package``: the ament index first, then this source tree."""
    found: list[Path] = []
    try:
        from ament_index_python.packages import (
            PackageNotFoundError,
            get_package_share_directory,
        )

        try:
            found.append(Path(get_package_share_directory(package)))
        except PackageNotFoundError:
            pass
    except ImportError:  # pragma: no cover - ament_index_python ships with every ROS install
        pass
    source = Path(__file__).resolve().parents[2] / package
    if source.is_dir():
        found.append(source)
    return found


def find_msg_text(msgtype: str) -> str | None:
    """The ``.msg`` text of ``pkg/msg/Type`` from the package's share directory, or ``None``."""
    package, _, name = normalize_msgtype(msgtype).split("/")
    for share in _share_directories(package):
        path = share / "msg" / f"{name}.msg"
        if path.is_file():
            return path.read_text()
    return None


def _referenced_types(fields: Any) -> Iterator[str]:
    """Names of the message types that the parsed ``fields`` refer to."""
    for _name, desc in fields:
        kind, rest = desc
        if kind == Nodetype.NAME:
            yield rest
        elif kind in (Nodetype.ARRAY, Nodetype.SEQUENCE):
            sub_kind, sub_rest = rest[0]
            if sub_kind == Nodetype.NAME:
                yield sub_rest


def ensure_type(typestore: Any, msgtype: str) -> bool:
    """Register ``msgtype`` (and the types it uses) from the ament index if it is missing."""
    msgtype = normalize_msgtype(msgtype)
    pending = [msgtype]
    collected: dict[str, Any] = {}
    while pending:
        name = pending.pop()
        if name in typestore.fielddefs or name in collected:
            continue
        text = find_msg_text(name)
        if text is None:
            return False
        types = get_types_from_msg(text, name)
        collected.update(types)
        for _consts, fields in types.values():
            pending.extend(_referenced_types(fields))
    if collected:
        typestore.register(collected)
    return True


def make_typestore(msgtypes: Iterable[str] = ()) -> Any:
    """A Jazzy typestore with the project's messages (and ``msgtypes``) registered."""
    typestore = get_typestore(Stores.ROS2_JAZZY)
    for package in PROJECT_MSG_PACKAGES:
        for share in _share_directories(package):
            msg_dir = share / "msg"
            if msg_dir.is_dir():
                for path in sorted(msg_dir.glob("*.msg")):
                    ensure_type(typestore, f"{package}/msg/{path.stem}")
                break
    for msgtype in msgtypes:
        ensure_type(typestore, msgtype)
    return typestore


# --------------------------------------------------------------------------- QoS


def make_qos(
    *,
    reliable: bool = True,
    transient_local: bool = False,
    depth: int = 1000,
    keep_all: bool = False,
) -> Qos:
    """A rosbags ``Qos`` (for the metadata's ``offered_qos_profiles``) with infinite durations."""
    infinite = INFINITE_DURATION
    return Qos(
        history=QosHistory.KEEP_ALL if keep_all else QosHistory.KEEP_LAST,
        depth=depth,
        reliability=QosReliability.RELIABLE if reliable else QosReliability.BEST_EFFORT,
        durability=QosDurability.TRANSIENT_LOCAL if transient_local else QosDurability.VOLATILE,
        deadline=infinite,
        lifespan=infinite,
        liveliness=QosLiveliness.AUTOMATIC,
        liveliness_lease_duration=infinite,
        avoid_ros_namespace_conventions=False,
    )


def qos_from_profile(profile: Any) -> Qos:
    """A publisher's offered QoS (an rclpy ``QoSProfile``) as a rosbags ``Qos`` for the metadata.

    Durations that are unset or infinite become rosbag2's infinite duration; unknown enum
    values become ``UNKNOWN``.
    """

    def duration(value: Any) -> QosTime:
        nanoseconds = int(getattr(value, "nanoseconds", 0))
        if nanoseconds <= 0 or nanoseconds >= 2**63 - 1:
            return INFINITE_DURATION
        return QosTime(nanoseconds // 1_000_000_000, nanoseconds % 1_000_000_000)

    def enum(kind: Any, value: Any, default: Any) -> Any:
        try:
            return kind[value.name.upper()]
        except (KeyError, AttributeError):
            return default

    return Qos(
        history=enum(QosHistory, profile.history, QosHistory.UNKNOWN),
        depth=int(profile.depth),
        reliability=enum(QosReliability, profile.reliability, QosReliability.UNKNOWN),
        durability=enum(QosDurability, profile.durability, QosDurability.UNKNOWN),
        deadline=duration(profile.deadline),
        lifespan=duration(profile.lifespan),
        liveliness=enum(QosLiveliness, profile.liveliness, QosLiveliness.UNKNOWN),
        liveliness_lease_duration=duration(profile.liveliness_lease_duration),
        avoid_ros_namespace_conventions=bool(profile.avoid_ros_namespace_conventions),
    )


# --------------------------------------------------------------------------- writing


class _DataCrc:
    """The running CRC-32 of an MCAP file's bytes from its start up to ``end`` [bytes]."""

    def __init__(self, head: bytes) -> None:
        self.value = zlib.crc32(head)
        self.end = len(head)
        self.valid = True

    def add(self, offset: int, data: bytes | memoryview) -> None:
        if offset != self.end:  # something else wrote to the file: recompute at close
            self.valid = False
        self.value = zlib.crc32(data, self.value)
        self.end = offset + len(data)


def close_chunk_with_crc(storage: Any, crc: _DataCrc) -> None:
    """rosbags' ``McapWriter.close_chunk`` (pinned 0.11.x: the same records, chunk index and
    bookkeeping) with the chunk's ``uncompressed_crc`` written, and the bytes added to ``crc``."""
    chunk = storage.chunk
    raw = chunk.bio.getbuffer()
    compressed = storage.compressor(raw.tobytes()) if storage.compression else raw
    name = storage.compression.encode()
    head = (_CHUNK_HEAD.pack(chunk.message_start_time, chunk.message_end_time, len(raw),
                             zlib.crc32(raw), len(name))
            + name + len(compressed).to_bytes(8, "little"))
    record = _RECORD_PREFIX.pack(_CHUNK_OPCODE, len(head) + len(compressed)) + head
    bio = storage.bio
    chunk_start = bio.tell()
    bio.write(record)
    bio.write(compressed)
    crc.add(chunk_start, record)
    crc.add(chunk_start + len(record), compressed)
    chunk_end = bio.tell()
    offsets: list[tuple[int, int]] = []
    for cid, msgs in chunk.msgs.items():
        offsets.append((cid, bio.tell()))
        index = struct.pack(f"<HI{2 * len(msgs)}Q", cid, 16 * len(msgs),
                            *(value for pair in msgs for value in pair))
        index_record = _RECORD_PREFIX.pack(_MESSAGE_INDEX_OPCODE, len(index)) + index
        crc.add(bio.tell(), index_record)
        bio.write(index_record)
    entry = io.BytesIO()
    entry.write(struct.pack("<QQQQI", chunk.message_start_time, chunk.message_end_time,
                            chunk_start, chunk_end - chunk_start, 10 * len(offsets)))
    for cid, offset in offsets:
        entry.write(struct.pack("<HQ", cid, offset))
    entry.write(struct.pack("<QI", bio.tell() - chunk_end, len(name)) + name)
    entry.write(struct.pack("<QQ", len(compressed), len(raw)))
    storage.chunks.append(entry)
    storage.chunk = PendingChunk(2**63 - 1, 0, io.BytesIO(), defaultdict(list))


def write_closing_crcs(path: Path, crc: _DataCrc) -> None:
    """Write the data-section CRC (DataEnd) and the summary CRC (Footer) into the MCAP file
    rosbags has just closed at ``path`` (it writes both as 0, "not computed")."""
    with path.open("r+b") as stream:
        size = stream.seek(0, os.SEEK_END)
        footer_at = size - len(MCAP_MAGIC) - _FOOTER_RECORD.size
        stream.seek(footer_at)
        footer = stream.read(_FOOTER_RECORD.size)
        opcode, _length, summary_start, _offsets, _crc = _FOOTER_RECORD.unpack(footer)
        data_end_at = summary_start - _DATA_END_RECORD.size
        stream.seek(data_end_at)
        opcode, length, _stored = _DATA_END_RECORD.unpack(stream.read(_DATA_END_RECORD.size))
        if (opcode, length) != (_DATA_END_OPCODE, 4):
            raise BagError(f"{path}: no DataEnd record before the summary; CRCs not written")
        value, start = (crc.value, crc.end) if crc.valid else (0, 0)
        stream.seek(start)
        while start < data_end_at:
            block = stream.read(min(_CRC_READ_BYTES, data_end_at - start))
            value = zlib.crc32(block, value)
            start += len(block)
        stream.seek(data_end_at + _DATA_END_RECORD.size - 4)
        stream.write(value.to_bytes(4, "little"))
        stream.seek(summary_start)
        summary = stream.read(footer_at + _FOOTER_CRC_AT - summary_start)
        stream.seek(footer_at + _FOOTER_CRC_AT)
        stream.write(zlib.crc32(summary).to_bytes(4, "little"))


def split_due(file_start_ns: int | None, file_bytes: int, log_time_ns: int, *, max_bytes: int = 0,
              max_duration_ns: int = 0) -> bool:
    """Whether a message at ``log_time_ns`` [ns] starts a new file, as rosbag2's
    ``SequentialWriter::should_split_bagfile``: the current file holds ``file_bytes`` [bytes]
    >= ``max_bytes``, or the message is more than ``max_duration_ns`` [ns] after the file's
    first message (``file_start_ns``; ``None``: the file is empty and never split). 0: off."""
    if file_start_ns is None:
        return False
    if max_bytes and file_bytes >= max_bytes:
        return True
    return bool(max_duration_ns) and log_time_ns - file_start_ns > max_duration_ns


@dataclass
class SplitFile:
    """One MCAP file of a split bag as metadata.yaml's ``files`` lists it."""

    name: str
    start_ns: int = 0
    end_ns: int = 0
    message_count: int = 0

    def metadata(self) -> dict[str, Any]:
        return {"path": self.name,
                "starting_time": {"nanoseconds_since_epoch": self.start_ns},
                "duration": {"nanoseconds": max(0, self.end_ns - self.start_ns)},
                "message_count": self.message_count}


class BagWriter:
    """A rosbag2 v9 MCAP bag written with rosbags, flushed in complete chunks.

    ``open()`` refuses an existing path. ``write()`` is the hot path (one call per message).
    Call ``flush()`` at least once a second: it closes the pending chunk (a complete MCAP chunk
    with its message index) and hands it to the OS, so a SIGKILL loses only what came after.
    ``close()`` writes the MCAP summary, the footer and the final ``metadata.yaml``. Every
    chunk carries its CRC; at close the data-section and summary CRCs are written too
    (docs/reliability.md, "Bag integrity").

    ``max_bag_size`` [bytes] / ``max_bag_duration_ns`` [ns] (0: off, the default) split the bag
    as ``ros2 bag record -b/-d`` does, by :func:`split_due` on the messages' log times: the
    files are ``NAME_0.mcap``, ``NAME_1.mcap``, ... (each a complete MCAP with its own schemas,
    channels and summary), listed in metadata.yaml's ``relative_file_paths`` and ``files``.
    """

    def __init__(self, path: str | os.PathLike[str], typestore: Any | None = None,
                 compression: str = "none", *, max_bag_size: int = 0,
                 max_bag_duration_ns: int = 0) -> None:
        if compression not in CHUNK_COMPRESSIONS:
            raise BagError(f"compression must be one of {', '.join(CHUNK_COMPRESSIONS)}, "
                           f"got {compression!r}")
        if max_bag_size < 0 or max_bag_duration_ns < 0:
            raise BagError("max_bag_size and max_bag_duration must be >= 0 (0: no split)")
        self.path = Path(path)
        self.compression = compression
        self.max_bag_size = int(max_bag_size)
        self.max_bag_duration_ns = int(max_bag_duration_ns)
        self.files: list[SplitFile] = []
        """The files closed so far and the one being written (split bags only)."""
        self.typestore = typestore if typestore is not None else make_typestore()
        self._writer: Writer | None = None
        self._connections: dict[str, Any] = {}
        self._crc: _DataCrc | None = None
        self.counts: dict[str, int] = {}
        self.custom_data: dict[str, str] = {}
        self._last_flush = time.monotonic()

    # context manager ------------------------------------------------------------------
    def __enter__(self) -> BagWriter:
        self.open()
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()

    @property
    def is_open(self) -> bool:
        return self._writer is not None

    def open(self) -> None:
        if self.path.exists():
            raise BagError(f"{self.path} exists already, not overwriting it")
        if not self.path.parent.is_dir():
            raise BagError(f"cannot create {self.path}: {self.path.parent} is not a directory")
        writer = Writer(self.path, version=9, storage_plugin=StoragePlugin.MCAP)
        if self.compression == "zstd":  # chunk compression ("storage" mode for MCAP)
            writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
        try:
            writer.open()
        except (WriterError, OSError) as error:
            raise BagError(f"cannot create bag {self.path}: {error}") from None
        storage = writer.storage
        if not (hasattr(storage, "close_chunk") and hasattr(storage, "bio")):
            raise BagError("this rosbags version has no chunk flush; pin rosbags 0.11.x")
        if self.splitting:  # rosbag2's names: NAME_0.mcap, NAME_1.mcap, ...
            first = self.path / self._split_name(0)
            storage.path.rename(first)  # the open file keeps being written
            storage.path = first
            self.files = [SplitFile(first.name)]
        self._hook_crc(storage)
        self._writer = writer
        self._write_provisional_metadata()

    @property
    def splitting(self) -> bool:
        return bool(self.max_bag_size or self.max_bag_duration_ns)

    def _split_name(self, index: int) -> str:
        return f"{self.path.name}_{index}.mcap"

    def _hook_crc(self, storage: Any) -> None:
        """Start the data CRC of ``storage``'s file and have its chunks carry theirs."""
        storage.bio.flush()
        with storage.path.open("rb") as head:  # the magic and the Header rosbags wrote
            crc = _DataCrc(head.read(storage.bio.tell()))
        self._crc = crc
        storage.close_chunk = lambda: close_chunk_with_crc(storage, crc)

    @property
    def mcap_path(self) -> Path:
        """The MCAP file being written (the last one of a split bag)."""
        if self.files:
            return self.path / self.files[-1].name
        return self.path / f"{self.path.name}.mcap"

    def _file_metadata_text(self, storage: Any, entry: SplitFile) -> str:
        """The ``rosbag2`` metadata record of one closed split file (that file alone)."""
        counts = storage.channel_stats
        info = {"version": 9, "storage_identifier": "mcap", "relative_file_paths": [entry.name],
                "message_count": entry.message_count,
                "topics_with_message_count": [
                    {"topic_metadata": {"name": conn.topic, "type": conn.msgtype},
                     "message_count": counts.get(conn.id, 0)}
                    for conn in self._connections.values()],
                "files": [entry.metadata()]}
        stream = io.StringIO()
        yaml = YAML(typ="safe")
        yaml.default_flow_style = False
        yaml.dump(info, stream)
        return stream.getvalue().strip()

    def _next_file(self) -> None:
        """Close the current file of a split bag (summary, footer, CRCs) and go on in the next
        one, which repeats every schema and channel so that it reads on its own. SIGINT and
        SIGTERM wait until the switch is done (the nodes' handlers raise KeyboardInterrupt
        wherever the thread is: half a switch would leave a closed file as the current one)."""
        held = {signal.SIGINT, signal.SIGTERM}
        previous = signal.pthread_sigmask(signal.SIG_BLOCK, held)
        try:
            self._switch_file()
        finally:
            signal.pthread_sigmask(signal.SIG_SETMASK, previous)

    def _switch_file(self) -> None:
        writer = self._writer
        old = writer.storage
        self._record_file_stats(old)
        old.close(9, self._file_metadata_text(old, self.files[-1]))
        write_closing_crcs(old.path, self._crc)
        name = self._split_name(len(self.files))
        scratch = self.path / name.removesuffix(".mcap")  # McapWriter writes DIR/DIR.mcap
        scratch.mkdir()
        new = McapWriter(scratch, writer.compression_mode)
        target = self.path / name
        new.path.rename(target)
        scratch.rmdir()
        new.path = target
        new.schemas = list(old.schemas)
        new.channels = list(old.channels)
        for schema in new.schemas:
            write_schema(new.chunk.bio, schema)
        for channel in new.channels:
            write_channel(new.chunk.bio, channel, new.schemas)
        new.channel_stats = dict.fromkeys(old.channel_stats, 0)
        writer.storage = new
        self._hook_crc(new)
        self.files.append(SplitFile(name))
        self._write_provisional_metadata()

    def _record_file_stats(self, storage: Any) -> None:
        entry = self.files[-1]
        entry.message_count = sum(storage.channel_stats.values())
        if entry.message_count:
            entry.start_ns, entry.end_ns = storage.message_start_time, storage.message_end_time

    def has_topic(self, topic: str) -> bool:
        return topic in self._connections

    def add_topic(
        self,
        topic: str,
        msgtype: str,
        offered_qos: Sequence[Qos] = (),
        *,
        msgdef: str | None = None,
        rihs01: str | None = None,
    ) -> Any:
        """Add ``topic``; returns the connection to pass to :meth:`write`.

        Without ``msgdef``/``rihs01`` the type must be known to the typestore or found in the
        ament index; otherwise :class:`BagError`.
        """
        if self._writer is None:
            raise BagError("bag is not open")
        msgtype = normalize_msgtype(msgtype)
        if msgdef is None and not ensure_type(self.typestore, msgtype):
            raise BagError(f"unknown message type {msgtype} for topic {topic}")
        try:
            connection = self._writer.add_connection(
                topic,
                msgtype,
                typestore=self.typestore,
                msgdef=msgdef,
                rihs01=rihs01,
                offered_qos_profiles=list(offered_qos),
            )
        except WriterError as error:
            raise BagError(f"cannot add topic {topic}: {error}") from None
        self._connections[topic] = connection
        self.counts[topic] = 0
        self._write_provisional_metadata()
        return connection

    def connection(self, topic: str) -> Any:
        return self._connections[topic]

    def write(self, connection: Any, log_time_ns: int, data: bytes | memoryview) -> None:
        """Append one serialized (CDR) message.

        The same bytes and bookkeeping as ``rosbags``' ``Writer.write`` with its MCAP storage
        (the record layout of ``McapWriter.write``, pinned rosbags 0.11.x), in one
        ``struct.pack``: the recorder calls this for every message (docs/performance.md).
        ``connection`` must come from :meth:`add_topic` of this bag.
        """
        writer = self._writer
        if writer is None:
            raise BagError("bag is not open")
        if writer.compression_mode == CompressionMode.MESSAGE:  # not used here: rosbags' path
            writer.write(connection, log_time_ns, data)
            return
        storage = writer.storage
        if self.files and split_due(
                None if storage.message_start_time == _NO_MESSAGE_YET else
                storage.message_start_time,
                storage.bio.tell() + storage.chunk.bio.tell(), log_time_ns,
                max_bytes=self.max_bag_size, max_duration_ns=self.max_bag_duration_ns):
            self._next_file()
            storage = writer.storage
        chunk = storage.chunk
        cid = connection.id
        if log_time_ns < storage.message_start_time:
            storage.message_start_time = log_time_ns
        if log_time_ns > storage.message_end_time:
            storage.message_end_time = log_time_ns
        storage.channel_stats[cid] += 1
        if log_time_ns < chunk.message_start_time:
            chunk.message_start_time = log_time_ns
        if log_time_ns > chunk.message_end_time:
            chunk.message_end_time = log_time_ns
        bio = chunk.bio
        chunk.msgs[cid].append((log_time_ns, bio.tell()))
        bio.write(_MESSAGE_RECORD.pack(_MESSAGE_OPCODE, _MESSAGE_FIXED_BYTES + len(data), cid, 0,
                                       log_time_ns, log_time_ns))
        bio.write(data)
        if bio.tell() > _CHUNK_BYTES:
            storage.close_chunk()
        writer.counts[cid] += 1
        if log_time_ns < writer.min_timestamp:
            writer.min_timestamp = log_time_ns
        if log_time_ns > writer.max_timestamp:
            writer.max_timestamp = log_time_ns

    def flush(self) -> None:
        """Close the pending chunk and push the file to the OS (survives SIGKILL)."""
        writer = self._writer
        if writer is None:
            return
        storage = writer.storage
        if storage.chunk.bio.tell():  # type: ignore[union-attr]
            storage.close_chunk()  # type: ignore[union-attr]
        storage.bio.flush()  # type: ignore[union-attr]
        self._last_flush = time.monotonic()

    def flush_if_due(self, period_s: float) -> None:
        if time.monotonic() - self._last_flush >= period_s:
            self.flush()

    def set_custom_data(self, key: str, value: str) -> None:
        self.custom_data[key] = str(value)

    def message_counts(self) -> dict[str, int]:
        """Messages written per topic."""
        writer = self._writer
        if writer is None:
            return dict(self.counts)
        return {topic: writer.counts[conn.id] for topic, conn in self._connections.items()}

    def close(self) -> None:
        writer, self._writer = self._writer, None
        if writer is None:
            return
        self.counts = {topic: writer.counts[conn.id] for topic, conn in self._connections.items()}
        for key, value in self.custom_data.items():
            writer.set_custom_data(key, value)
        if self.files:
            self._record_file_stats(writer.storage)
        writer.close()
        if self._crc is not None:
            write_closing_crcs(self.mcap_path, self._crc)
        set_ros_distro(self.path / "metadata.yaml")
        if len(self.files) > 1 and not self.files[-1].message_count:
            # A split whose first message never made it into the file (the recorder stopped
            # between the two): nothing to keep.
            self.mcap_path.unlink()
            self.files.pop()
        if self.files:
            info = _load_metadata(self.path / "metadata.yaml")
            info["relative_file_paths"] = [entry.name for entry in self.files]
            info["files"] = [entry.metadata() for entry in self.files]
            write_metadata(self.path / "metadata.yaml", info)

    def _write_provisional_metadata(self) -> None:
        """A ``metadata.yaml`` while recording (message counts 0, ``custom_data.complete``
        false), so a killed recording is still a recognisable rosbag2 directory."""
        writer = self._writer
        if writer is None:
            return
        info = {
            "version": 9,
            "storage_identifier": "mcap",
            "relative_file_paths": ([entry.name for entry in self.files] if self.files
                                    else [self.mcap_path.name]),
            "duration": {"nanoseconds": 0},
            "starting_time": {"nanoseconds_since_epoch": 0},
            "message_count": 0,
            "topics_with_message_count": [
                {
                    "topic_metadata": {
                        "name": conn.topic,
                        "type": conn.msgtype,
                        "serialization_format": "cdr",
                        "offered_qos_profiles": dump_qos_v9(conn.ext.offered_qos_profiles),
                        "type_description_hash": conn.digest,
                    },
                    "message_count": 0,
                }
                for conn in self._connections.values()
            ],
            "compression_format": "",
            "compression_mode": "",
            "files": [],
            "custom_data": {"pdsr_bag.complete": "false"},
            "ros_distro": ROS_DISTRO,
        }
        write_metadata(self.path / "metadata.yaml", info)


def write_metadata(path: Path, info: Mapping[str, Any]) -> None:
    """Write ``{"rosbag2_bagfile_information": info}`` to ``path`` atomically (tmp + rename)."""
    yaml = YAML(typ="safe")
    yaml.default_flow_style = False
    stream = io.StringIO()
    yaml.dump({"rosbag2_bagfile_information": dict(info)}, stream)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(stream.getvalue())
    tmp.replace(path)


def set_ros_distro(path: Path, distro: str = ROS_DISTRO) -> None:
    """Rewrite the ``ros_distro`` of the metadata.yaml at ``path`` (rosbags writes "rosbags")."""
    info = _load_metadata(path)
    if info.get("ros_distro") != distro:
        info["ros_distro"] = distro
        write_metadata(path, info)


# --------------------------------------------------------------------------- reading


@dataclass(frozen=True)
class BagMessage:
    topic: str
    msgtype: str
    log_time_ns: int
    message: Any  # deserialized rosbags message, or bytes with raw=True


@dataclass
class TopicInfo:
    name: str
    msgtype: str
    count: int = 0
    offered_qos: str = ""


@dataclass
class BagInfo:
    path: Path
    mcap_paths: list[Path]
    metadata: dict[str, Any] | None
    custom_data: dict[str, str] = field(default_factory=dict)


def _load_metadata(path: Path) -> dict[str, Any]:
    try:
        data = YAML(typ="safe").load(path.read_text())
    except Exception as error:  # ruamel raises many types
        first = str(error).strip().splitlines()[0] if str(error).strip() else type(error).__name__
        raise BagError(f"{path}: not a valid metadata.yaml ({first})") from None
    if not isinstance(data, dict) or "rosbag2_bagfile_information" not in data:
        raise BagError(f"{path}: not a rosbag2 metadata.yaml")
    info = data["rosbag2_bagfile_information"]
    if not isinstance(info, dict):
        raise BagError(f"{path}: not a rosbag2 metadata.yaml")
    return info


def locate_bag(path: str | os.PathLike[str]) -> BagInfo:
    """Find the MCAP file(s) of a rosbag2 directory or a bare ``.mcap``; BagError otherwise."""
    path = Path(path)
    if not path.exists():
        raise BagError(f"{path}: no such bag (neither a rosbag2 directory nor an .mcap file)")
    if path.is_file():
        return BagInfo(path, [path], None)
    meta_path = path / "metadata.yaml"
    metadata = _load_metadata(meta_path) if meta_path.is_file() else None
    if metadata is not None:
        storage = str(metadata.get("storage_identifier", ""))
        if storage != "mcap":
            raise BagError(f"{path}: storage '{storage}' is not supported (only mcap)")
        names = metadata.get("relative_file_paths") or []
        files = [path / str(name) for name in names]
        if not files:
            files = sorted(path.glob("*.mcap"))
        missing = [f for f in files if not f.is_file()]
        if missing:
            raise BagError(f"{path}: bag file {missing[0].name} is missing")
    else:
        files = sorted(path.glob("*.mcap"))
        if not files:
            raise BagError(f"{path}: not a bag (no metadata.yaml and no .mcap file)")
    custom = {}
    if metadata is not None and isinstance(metadata.get("custom_data"), dict):
        custom = {str(k): str(v) for k, v in metadata["custom_data"].items()}
    return BagInfo(path, files, metadata, custom)


class BagReader:
    """Read a rosbag2 MCAP directory or a bare ``.mcap``.

    ``messages()`` yields :class:`BagMessage` in file order (rosbag2 writes in arrival order).
    A file without its footer (recording killed) is read up to its last complete record and
    ``truncated`` becomes true; with ``allow_truncated=False`` that is a :class:`BagError`.
    After a read, ``problems`` lists what the integrity checks found (damaged chunks are left
    out, ``corrupted_chunks`` counts them) and ``undecodable`` the messages per topic that did
    not decode (skipped); :meth:`warnings` words them, one line each.
    """

    def __init__(self, path: str | os.PathLike[str], *, allow_truncated: bool = True) -> None:
        self.info = locate_bag(path)
        self.path = self.info.path
        self.allow_truncated = allow_truncated
        self.truncated = False
        self.topics: dict[str, TopicInfo] = {}
        self.problems: list[tuple[Path, Problem]] = []
        self.undecodable: dict[str, int] = {}
        self.corrupted_chunks = 0
        self.cut_chunk_messages = 0
        """Complete messages read from the chunk a killed recorder left cut short."""
        self.typestore = get_typestore(Stores.ROS2_JAZZY)
        self._registered: set[str] = set()
        for mcap_path in self.info.mcap_paths:
            _check_magic(mcap_path)

    @property
    def custom_data(self) -> dict[str, str]:
        return self.info.custom_data

    @property
    def skipped_messages(self) -> int:
        """Messages left out by damaged chunks and records (those whose records parse)."""
        return sum(problem.messages for _path, problem in self.problems)

    def _register_schema(self, schema: McapSchema, source: Path) -> str:
        name = normalize_msgtype(schema.name)
        if name in self._registered:
            return name
        text = schema.data.decode("utf-8", errors="replace")
        try:
            if schema.encoding == "ros2msg":
                types = get_types_from_msg(text, name)
            elif schema.encoding == "ros2idl":
                types = get_types_from_idl(text)
            else:
                raise BagError(
                    f"{source}: schema encoding '{schema.encoding}' of {schema.name} is not ROS 2"
                )
        except BagError:
            raise
        except Exception as error:
            raise BagError(f"{source}: cannot parse the schema of {schema.name}: {error}") from None
        for type_name, definition in types.items():
            if type_name in self.typestore.fielddefs:
                continue
            try:
                self.typestore.register({type_name: definition})
            except Exception as error:
                raise BagError(f"{source}: bad type {type_name}: {error}") from None
        self._registered.add(name)
        return name

    def messages(
        self, topics: Iterable[str] | None = None, *, raw: bool = False, validate: bool = False
    ) -> Iterator[BagMessage]:
        """Every message (of ``topics``) in file order; ``raw``: the CDR bytes. A message that
        does not decode is skipped and counted in ``undecodable`` (with ``raw``, only checked
        with ``validate``); damaged chunks and records are skipped and listed in ``problems``
        (:meth:`warnings`)."""
        wanted = set(topics) if topics is not None else None
        self.topics = {}
        self.truncated = False
        self.problems = []
        self.undecodable = {}
        self.corrupted_chunks = 0
        self.cut_chunk_messages = 0
        for mcap_path in self.info.mcap_paths:
            yield from self._messages_of(mcap_path, wanted, raw, validate)

    def warnings(self) -> list[str]:
        """One line per integrity problem and per topic with undecodable messages."""
        lines = [f"{path}: {problem.text}" for path, problem in self.problems]
        lines += [f"{self.path}: {count} message{'s' if count != 1 else ''} on {topic} do not "
                  f"decode as {self.topics[topic].msgtype}: skipped"
                  for topic, count in sorted(self.undecodable.items())]
        return lines

    def _messages_of(self, path: Path, wanted: set[str] | None, raw: bool,
                     validate: bool) -> Iterator[BagMessage]:
        channels: dict[int, tuple[str, str]] = {}  # id -> (topic, msgtype)
        schemas: dict[int, McapSchema] = {}
        unknown: dict[int, int] = {}  # messages on a channel id never defined
        deserialize = self.typestore.deserialize_cdr
        decode = validate or not raw
        buf, closer = _map_file(path)
        scan = McapScan(buf)
        try:
            for _opcode, record in scan.summary_records():  # closed files: defined up front
                self._define(path, record, schemas, channels)
            for opcode, record in scan.records():
                if opcode == OP_MESSAGE:
                    channel = channels.get(record.channel_id)
                    if channel is None:
                        unknown[record.channel_id] = unknown.get(record.channel_id, 0) + 1
                        continue
                    topic, msgtype = channel
                    info = self.topics[topic]
                    info.count += 1
                    if wanted is not None and topic not in wanted:
                        continue
                    data = record.data
                    message: Any = data
                    if decode:
                        try:
                            decoded = deserialize(data, msgtype)
                        except Exception:  # rosbags raises many types on garbage
                            self.undecodable[topic] = self.undecodable.get(topic, 0) + 1
                            continue
                        if not raw:
                            message = decoded
                    yield BagMessage(topic, msgtype, record.log_time, message)
                elif opcode in (OP_SCHEMA, OP_CHANNEL):
                    self._define(path, record, schemas, channels)
        except ValueError as error:  # bad magic
            raise BagError(f"{path}: {error}") from None
        finally:
            closer()
        if scan.truncated and not scan.saw_header:
            raise BagError(f"{path}: truncated inside the MCAP header")
        for channel_id, count in sorted(unknown.items()):
            scan.problems.append(Problem(0, f"{count} messages on channel {channel_id}, which "
                                         "the file never defines: skipped", messages=count))
        self.problems.extend((path, problem) for problem in scan.problems)
        self.corrupted_chunks += scan.corrupted_chunks
        self.cut_chunk_messages += scan.cut_chunk_messages
        if scan.truncated:
            self._truncated(path, "no footer")

    def _define(self, path: Path, record: Any, schemas: dict[int, McapSchema],
                channels: dict[int, tuple[str, str]]) -> None:
        """Take a Schema or Channel record (the first definition of an id counts)."""
        if isinstance(record, McapSchema):
            schemas.setdefault(record.id, record)
            return
        if record.id in channels:
            return
        schema = schemas.get(record.schema_id)
        if schema is None:
            raise BagError(f"{path}: topic {record.topic} has no schema (not a ROS 2 bag)")
        if record.message_encoding != "cdr":
            raise BagError(f"{path}: topic {record.topic} is encoded as "
                           f"'{record.message_encoding}', not ROS 2 cdr")
        msgtype = self._register_schema(schema, path)
        channels[record.id] = (record.topic, msgtype)
        qos = record.metadata.get("offered_qos_profiles", "")
        self.topics.setdefault(record.topic, TopicInfo(record.topic, msgtype, 0, qos))

    def _truncated(self, path: Path, why: str) -> None:
        self.truncated = True
        if not self.allow_truncated:
            raise BagError(f"{path}: truncated MCAP file ({why}); the recording did not close")

    def read_all(self, topics: Iterable[str] | None = None) -> dict[str, list[BagMessage]]:
        """All messages grouped by topic."""
        grouped: dict[str, list[BagMessage]] = {}
        for item in self.messages(topics):
            grouped.setdefault(item.topic, []).append(item)
        return grouped


def _map_file(path: Path) -> tuple[Any, Any]:
    """``(buffer, close)``: the file mapped read-only (``b""`` when empty)."""
    try:
        with path.open("rb") as stream:
            if os.fstat(stream.fileno()).st_size == 0:
                return b"", lambda: None
            mapped = mmap.mmap(stream.fileno(), 0, access=mmap.ACCESS_READ)
    except OSError as error:
        raise BagError(f"{path}: cannot read ({error.strerror or error})") from None

    def close() -> None:
        try:
            mapped.close()
        except BufferError:  # a view of it is still alive: the collector closes it
            pass

    return mapped, close


def _check_magic(path: Path) -> None:
    try:
        with path.open("rb") as stream:
            head = stream.read(len(MCAP_MAGIC))
    except OSError as error:
        raise BagError(f"{path}: cannot read ({error.strerror or error})") from None
    if not head:
        raise BagError(f"{path}: empty file (truncated before the MCAP header)")
    if len(head) < len(MCAP_MAGIC) and MCAP_MAGIC.startswith(head):
        raise BagError(f"{path}: truncated inside the MCAP magic")
    if head != MCAP_MAGIC:
        raise BagError(f"{path}: not an MCAP file (bad magic)")


def print_warnings(reader: BagReader, prog: str) -> None:
    """Each of the reader's warnings as one ``PROG: warning: ...`` line on stderr."""
    for line in reader.warnings():
        print(f"{prog}: warning: {line}", file=sys.stderr)


def read_messages(
    path: str | os.PathLike[str], topics: Iterable[str] | None = None
) -> Iterator[tuple[str, str, int, Any]]:
    """``(topic, msgtype, log_time_ns, message)`` for every message of the bag."""
    reader = BagReader(path)
    for item in reader.messages(topics):
        yield item.topic, item.msgtype, item.log_time_ns, item.message


def message_counts(path: str | os.PathLike[str]) -> Mapping[str, int]:
    reader = BagReader(path)
    for _ in reader.messages(raw=True):
        pass
    return {name: info.count for name, info in reader.topics.items()}
