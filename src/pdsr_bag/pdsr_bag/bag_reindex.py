"""bag_reindex: repair a bag whose recorder was killed, like ``ros2 bag reindex``.

    bag_reindex BAG [--compression keep|none|zstd]

A recorder that is SIGKILLed leaves an MCAP file without summary, index and footer (indexed
readers such as Foxglove's and ``mcap``'s ``make_reader(...).iter_messages()`` refuse it) and a
provisional metadata.yaml with no message counts. bag_reindex reads every complete record of the
file in order (the chunks the recorder flushed), writes them into a new MCAP file with chunk
indexes, message indexes, statistics, summary, footer and CRCs, replaces the old file with it
(atomic rename) and writes a complete metadata.yaml (counts, start, duration, per-file entry,
``ros_distro: jazzy``). Nothing that was complete on disk is dropped; a chunk cut short by the
kill was never readable and stays lost. A bag that already has a footer is rewritten the same
way (idempotent). ``custom_data`` keeps what the recording wrote and gains
``pdsr_bag.reindexed: "true"``.
"""

from __future__ import annotations

import argparse
import os
import struct
import sys
from collections.abc import Sequence
from dataclasses import dataclass, field
from io import StringIO
from pathlib import Path
from typing import Any

from mcap.exceptions import EndOfFile, McapError
from mcap.records import Channel, Chunk, Footer, Header, Message, Schema
from mcap.records import Metadata as McapMetadata
from mcap.stream_reader import StreamReader, breakup_chunk
from mcap.writer import CompressionType, IndexType
from mcap.writer import Writer as McapWriter
from ruamel.yaml import YAML

from pdsr_bag.bag_io import (
    CHUNK_COMPRESSIONS,
    MCAP_MAGIC,
    ROS_DISTRO,
    BagError,
    _load_metadata,
    write_metadata,
)

CHUNK_SIZE_BYTES = 1 << 20
"""Uncompressed size at which the rewritten file starts a new chunk (rosbags' size) [bytes]."""
RECORD_SIZE_LIMIT_BYTES = 1 << 30
"""Largest record the reader accepts (a corrupt length field must not allocate more) [bytes]."""
ROSBAG2_METADATA_NAME = "rosbag2"
"""Name of the MCAP metadata record in which rosbag2 keeps its serialized metadata."""
_COMPRESSION_TYPES = {"none": CompressionType.NONE, "zstd": CompressionType.ZSTD}


@dataclass
class ReindexResult:
    """What bag_reindex found and wrote."""

    mcap_path: Path
    had_footer: bool
    message_count: int = 0
    counts: dict[str, int] = field(default_factory=dict)
    start_ns: int = 0
    end_ns: int = 0
    compression: str = "none"


@dataclass
class _Recovered:
    header: Header | None = None
    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    messages: list[Message] = field(default_factory=list)
    metadata: list[McapMetadata] = field(default_factory=list)
    chunk_compressions: set[str] = field(default_factory=set)
    had_footer: bool = False


def _recover(path: Path) -> _Recovered:
    """Every complete record of ``path`` in file order; stops quietly at a cut-off record."""
    found = _Recovered()
    with path.open("rb") as stream:
        if stream.read(len(MCAP_MAGIC)) != MCAP_MAGIC:
            raise BagError(f"{path}: not an MCAP file (bad magic)")
        stream.seek(0)
        reader = StreamReader(stream, emit_chunks=True, record_size_limit=RECORD_SIZE_LIMIT_BYTES)
        try:
            for record in reader.records:
                if isinstance(record, Chunk):
                    found.chunk_compressions.add(record.compression or "none")
                    try:
                        inner = breakup_chunk(record, validate_crc=True)
                    except (McapError, ValueError) as error:
                        raise BagError(f"{path}: corrupt chunk ({error})") from None
                    for item in inner:
                        _take(found, item)
                elif isinstance(record, Footer):
                    found.had_footer = True
                else:
                    _take(found, record)
        except (EndOfFile, struct.error):
            pass  # the kill cut this record short: everything before it is kept
        except McapError as error:
            if found.header is None:
                raise BagError(f"{path}: corrupt MCAP file ({error})") from None
    if found.header is None:
        raise BagError(f"{path}: truncated inside the MCAP header, nothing to recover")
    return found


def _take(found: _Recovered, record: Any) -> None:
    if isinstance(record, Message):
        found.messages.append(record)
    elif isinstance(record, Schema):
        found.schemas.setdefault(record.id, record)
    elif isinstance(record, Channel):
        found.channels.setdefault(record.id, record)
    elif isinstance(record, Header):
        found.header = record
    elif isinstance(record, McapMetadata):
        found.metadata.append(record)


def _mcap_file(bag: Path) -> tuple[Path, Path | None]:
    """``(mcap file, metadata.yaml or None)`` of a bag directory or a bare ``.mcap``."""
    if not bag.exists():
        raise BagError(f"{bag}: no such bag")
    if bag.is_file():
        return bag, None
    files = sorted(bag.glob("*.mcap"))
    if len(files) != 1:
        raise BagError(f"{bag}: expected one .mcap file, found {len(files)}")
    meta = bag / "metadata.yaml"
    return files[0], meta if meta.is_file() else None


def _qos_list(channel: Channel) -> list[Any]:
    text = channel.metadata.get("offered_qos_profiles", "")
    if not text:
        return []
    try:
        loaded = YAML(typ="safe").load(text)
    except Exception:  # ruamel raises many types; an unreadable profile is just left out
        return []
    return loaded if isinstance(loaded, list) else []


def reindex(bag: str | os.PathLike[str], compression: str = "keep") -> ReindexResult:
    """Rebuild index, summary and metadata.yaml of ``bag`` (see the module docstring)."""
    if compression != "keep" and compression not in CHUNK_COMPRESSIONS:
        raise BagError(f"compression must be keep, {', '.join(CHUNK_COMPRESSIONS)}; "
                       f"got {compression!r}")
    bag = Path(bag)
    mcap_path, meta_path = _mcap_file(bag)
    old_info = _load_metadata(meta_path) if meta_path is not None else {}
    found = _recover(mcap_path)
    if compression == "keep":
        compression = "zstd" if "zstd" in found.chunk_compressions else "none"
    result = ReindexResult(mcap_path, found.had_footer, compression=compression)

    topics = {cid: ch.topic for cid, ch in found.channels.items()}
    counts = {ch.topic: 0 for ch in found.channels.values()}
    for message in found.messages:
        if message.channel_id not in topics:
            raise BagError(f"{mcap_path}: message on unknown channel {message.channel_id}")
        counts[topics[message.channel_id]] += 1
    times = [m.log_time for m in found.messages]
    result.counts = counts
    result.message_count = len(found.messages)
    result.start_ns = min(times) if times else 0
    result.end_ns = max(times) if times else 0

    info = _complete_metadata(old_info, mcap_path.name, found, result)
    tmp = mcap_path.with_name(mcap_path.name + ".reindex.tmp")
    try:
        _write_mcap(tmp, found, info, compression)
        os.replace(tmp, mcap_path)
    except OSError as error:
        tmp.unlink(missing_ok=True)
        raise BagError(f"{mcap_path}: cannot write the reindexed file ({error})") from None
    if mcap_path.parent == bag:  # a bag directory: its metadata.yaml too
        write_metadata(bag / "metadata.yaml", info)
    return result


def _complete_metadata(old: dict[str, Any], file_name: str, found: _Recovered,
                       result: ReindexResult) -> dict[str, Any]:
    """A complete rosbag2 v9 metadata.yaml body; topic metadata from the old file if it has it."""
    old_topics = {}
    for entry in old.get("topics_with_message_count") or []:
        meta = entry.get("topic_metadata", {}) if isinstance(entry, dict) else {}
        if "name" in meta:
            old_topics[meta["name"]] = meta
    schemas = found.schemas
    topics = []
    for channel in found.channels.values():
        schema = schemas.get(channel.schema_id)
        meta = dict(old_topics.get(channel.topic, {}))
        meta.setdefault("name", channel.topic)
        meta.setdefault("type", schema.name if schema is not None else "")
        meta.setdefault("serialization_format", channel.message_encoding)
        meta.setdefault("offered_qos_profiles", _qos_list(channel))
        meta.setdefault("type_description_hash", "")
        topics.append({"topic_metadata": meta, "message_count": result.counts[channel.topic]})
    duration = max(0, result.end_ns - result.start_ns)
    custom = dict(old.get("custom_data") or {})
    custom["pdsr_bag.reindexed"] = "true"
    return {
        "version": 9,
        "storage_identifier": "mcap",
        "relative_file_paths": [file_name],
        "duration": {"nanoseconds": duration},
        "starting_time": {"nanoseconds_since_epoch": result.start_ns},
        "message_count": result.message_count,
        "topics_with_message_count": topics,
        "compression_format": "",
        "compression_mode": "",
        "files": [{
            "path": file_name,
            "starting_time": {"nanoseconds_since_epoch": result.start_ns},
            "duration": {"nanoseconds": duration},
            "message_count": result.message_count,
        }],
        "custom_data": custom,
        "ros_distro": ROS_DISTRO,
    }


def _write_mcap(path: Path, found: _Recovered, info: dict[str, Any], compression: str) -> None:
    header = found.header
    assert header is not None
    with path.open("wb") as stream:
        writer = McapWriter(stream, chunk_size=CHUNK_SIZE_BYTES,
                            compression=_COMPRESSION_TYPES[compression],
                            index_types=IndexType.ALL, enable_crcs=True)
        writer.start(profile=header.profile or "ros2", library=header.library or "pdsr_bag")
        schema_ids: dict[int, int] = {}
        for old_id, schema in found.schemas.items():
            schema_ids[old_id] = writer.register_schema(schema.name, schema.encoding, schema.data)
        channel_ids: dict[int, int] = {}
        for old_id, channel in found.channels.items():
            channel_ids[old_id] = writer.register_channel(
                channel.topic, channel.message_encoding,
                schema_ids.get(channel.schema_id, 0), dict(channel.metadata))
        for message in found.messages:
            writer.add_message(channel_ids[message.channel_id], message.log_time, message.data,
                               message.publish_time, message.sequence)
        yaml = YAML(typ="safe")
        yaml.default_flow_style = False
        text = StringIO()
        yaml.dump(info, text)
        writer.add_metadata(ROSBAG2_METADATA_NAME, {"serialized_metadata": text.getvalue().strip()})
        for record in found.metadata:
            if record.name != ROSBAG2_METADATA_NAME:
                writer.add_metadata(record.name, dict(record.metadata))
        writer.finish()
        stream.flush()
        os.fsync(stream.fileno())


class _ArgumentParser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, exit 2, no usage dump
        print(f"{self.prog}: error: {message}", file=sys.stderr)
        sys.exit(2)


def build_parser(prog: str = "bag_reindex") -> argparse.ArgumentParser:
    parser = _ArgumentParser(
        prog=prog, description="Rebuild the index, summary and metadata.yaml of a bag whose "
        "recording did not close (recorder killed).")
    parser.add_argument("bag", help="rosbag2 directory or .mcap file")
    parser.add_argument("--compression", choices=("keep", *CHUNK_COMPRESSIONS), default="keep",
                        help="chunk compression of the rewritten file (default: as recorded)")
    return parser


def run(argv: Sequence[str] | None, prog: str = "bag_reindex") -> int:
    args = build_parser(prog).parse_args(argv)
    try:
        result = reindex(args.bag, args.compression)
    except BagError as error:
        print(f"{prog}: error: {error}", file=sys.stderr)
        return 1
    state = "closed" if result.had_footer else "had no footer (recording killed)"
    print(f"{result.mcap_path}: {state}; reindexed {result.message_count} messages on "
          f"{len(result.counts)} topics, chunk compression {result.compression}")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    return run(sys.argv[1:] if argv is None else argv)


if __name__ == "__main__":
    sys.exit(main())
