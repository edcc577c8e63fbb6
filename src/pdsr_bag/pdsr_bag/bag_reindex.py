"""bag_reindex: repair a bag whose recorder was killed or whose file is damaged, like
``ros2 bag reindex``, without touching the recorded file.

    bag_reindex BAG [--compression keep|none|zstd] [--keep-corrupt]

A recorder that is SIGKILLed leaves an MCAP file without summary, index and footer (indexed
readers such as Foxglove's and ``mcap``'s ``make_reader(...).iter_messages()`` refuse it) and a
provisional metadata.yaml with no message counts. bag_reindex walks the file with the checking
walk of :mod:`pdsr_bag.mcap_scan` (recovery mode: past damaged records to the next one that
checks out, and record by record into a chunk cut short or whose end cannot be found) and
writes what it read into a new file **beside the original**, ``NAME.reindexed.mcap`` (chunk
indexes, message indexes, statistics, summary, footer, chunk, data and summary CRCs), then a
complete metadata.yaml that names the new file (counts, start, duration, per-file entry,
``ros_distro: jazzy``; ``custom_data`` keeps what the recording wrote and gains
``pdsr_bag.reindexed: "true"`` and ``pdsr_bag.reindexed_from``). The original file is never
written; a repaired file of that name already there (and not the input) is a refusal. A file
that is intact (footer, summary, no integrity problem) is not copied: only metadata.yaml is
rebuilt, unless ``--compression`` asks for another chunk compression.

Every message the readers read from the damaged file is in the repaired one; messages of a chunk
whose CRC does not match are left out (their bytes changed: the readers skip them too) unless
``--keep-corrupt``. What was recovered and what was not is printed, one line each.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence
from dataclasses import dataclass, field
from io import StringIO
from pathlib import Path
from typing import Any

from mcap.records import Channel, Header, Schema
from mcap.records import Metadata as McapMetadata
from mcap.writer import CompressionType, IndexType
from mcap.writer import Writer as McapWriter
from ruamel.yaml import YAML

from pdsr_bag.bag_io import (
    CHUNK_COMPRESSIONS,
    ROS_DISTRO,
    BagError,
    _load_metadata,
    _map_file,
    write_metadata,
)
from pdsr_bag.mcap_scan import (
    OP_CHANNEL,
    OP_HEADER,
    OP_MESSAGE,
    OP_SCHEMA,
    McapScan,
    RawMessage,
)

CHUNK_SIZE_BYTES = 1 << 20
"""Uncompressed size at which the rewritten file starts a new chunk (rosbags' size) [bytes]."""
ROSBAG2_METADATA_NAME = "rosbag2"
"""Name of the MCAP metadata record in which rosbag2 keeps its serialized metadata."""
REPAIRED_SUFFIX = ".reindexed"
"""The repaired file of ``NAME.mcap`` is ``NAME.reindexed.mcap``, in the same folder."""
_COMPRESSION_TYPES = {"none": CompressionType.NONE, "zstd": CompressionType.ZSTD}


@dataclass
class FileResult:
    """What bag_reindex found in one MCAP file and what it wrote."""

    source: Path
    output: Path
    """The file metadata.yaml names now: the repaired file, or ``source`` if it was intact."""
    had_footer: bool
    repaired: bool
    message_count: int = 0
    counts: dict[str, int] = field(default_factory=dict)
    start_ns: int = 0
    end_ns: int = 0
    compression: str = "none"
    recovered: int = 0
    """Messages read from chunks that could not be verified (cut short or damaged)."""
    left_out: int = 0
    """Messages found but not written (corrupt chunks, unknown channels)."""
    problems: list[str] = field(default_factory=list)


@dataclass
class ReindexResult:
    """What bag_reindex did to a bag (one or more MCAP files)."""

    files: list[FileResult]

    @property
    def mcap_path(self) -> Path:
        """The (first) file the bag now reads from."""
        return self.files[0].output

    @property
    def had_footer(self) -> bool:
        return all(f.had_footer for f in self.files)

    @property
    def message_count(self) -> int:
        return sum(f.message_count for f in self.files)

    @property
    def counts(self) -> dict[str, int]:
        total: dict[str, int] = {}
        for result in self.files:
            for topic, count in result.counts.items():
                total[topic] = total.get(topic, 0) + count
        return total

    @property
    def compression(self) -> str:
        return ",".join(sorted({f.compression for f in self.files}))


@dataclass
class _Recovered:
    header: Header | None = None
    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    messages: list[RawMessage] = field(default_factory=list)
    metadata: list[McapMetadata] = field(default_factory=list)
    chunk_compressions: set[str] = field(default_factory=set)
    unknown_channel: int = 0


def _take(found: _Recovered, opcode: int, record: Any) -> None:
    if opcode == OP_MESSAGE:
        if record.channel_id in found.channels:
            found.messages.append(record)
        else:
            found.unknown_channel += 1
    elif opcode == OP_SCHEMA:
        found.schemas.setdefault(record.id, record)
    elif opcode == OP_CHANNEL:
        found.channels.setdefault(record.id, record)
    elif opcode == OP_HEADER:
        found.header = record
    elif isinstance(record, McapMetadata):
        found.metadata.append(record)


def _recover(path: Path, keep_corrupt: bool) -> tuple[_Recovered, McapScan]:
    """Every record of ``path`` that the recovery walk reads, in file order."""
    found = _Recovered()
    buf, close = _map_file(path)
    try:
        scan = McapScan(buf, recover=True, keep_corrupt=keep_corrupt)
        try:
            for opcode, record in scan.summary_records():
                _take(found, opcode, record)
            for opcode, record in scan.records():
                _take(found, opcode, record)
        except ValueError as error:  # bad magic
            raise BagError(f"{path}: {error}") from None
        found.chunk_compressions = set(scan.compressions)
    finally:
        close()
    if found.header is None:
        raise BagError(f"{path}: no readable MCAP header, nothing to recover")
    return found, scan


def _bag_files(bag: Path) -> tuple[list[Path], Path | None]:
    """``(mcap files, metadata.yaml or None)`` of a bag directory or a bare ``.mcap``."""
    if not bag.exists():
        raise BagError(f"{bag}: no such bag")
    if bag.is_file():
        return [bag], None
    meta = bag / "metadata.yaml"
    if meta.is_file():
        names = _load_metadata(meta).get("relative_file_paths") or []
        files = [bag / str(name) for name in names]
        missing = [f for f in files if not f.is_file()]
        if missing:
            raise BagError(f"{bag}: bag file {missing[0].name} is missing")
        if files:
            return files, meta
    files = sorted(bag.glob("*.mcap"))
    if len(files) != 1:
        raise BagError(f"{bag}: expected one .mcap file, found {len(files)} (and no "
                       "metadata.yaml naming them)")
    return files, meta if meta.is_file() else None


def repaired_path(source: Path) -> Path:
    """``DIR/NAME.reindexed.mcap`` for ``DIR/NAME.mcap`` (and for itself)."""
    stem = source.stem
    if stem.endswith(REPAIRED_SUFFIX):
        stem = stem[:-len(REPAIRED_SUFFIX)]
    return source.with_name(f"{stem}{REPAIRED_SUFFIX}.mcap")


def _repair_file(source: Path, compression: str, keep_corrupt: bool,
                 info_for: Any) -> tuple[FileResult, _Recovered]:
    found, scan = _recover(source, keep_corrupt)
    kept = "zstd" if "zstd" in found.chunk_compressions else "none"
    wanted = kept if compression == "keep" else compression
    intact = (scan.has_trailer and scan.saw_footer and not scan.problems
              and not scan.truncated and not found.unknown_channel and wanted == kept)
    result = FileResult(source, source, scan.saw_footer, repaired=not intact,
                        compression=wanted, recovered=scan.recovered_messages,
                        left_out=scan.skipped_messages + found.unknown_channel,
                        problems=[problem.text for problem in scan.problems])
    if found.unknown_channel:
        result.problems.append(f"{found.unknown_channel} messages on channels the file never "
                               "defines: left out")
    topics = {cid: channel.topic for cid, channel in found.channels.items()}
    result.counts = {channel.topic: 0 for channel in found.channels.values()}
    for message in found.messages:
        result.counts[topics[message.channel_id]] += 1
    times = [message.log_time for message in found.messages]
    result.message_count = len(found.messages)
    result.start_ns = min(times) if times else 0
    result.end_ns = max(times) if times else 0
    if not intact:
        target = repaired_path(source)
        if target.exists() and target != source:
            raise BagError(f"{source}: {target.name} exists already (an earlier repair); "
                           "remove it to repair again, the original is left as it is")
        result.output = target
        tmp = target.with_name(target.name + ".tmp")
        try:
            _write_mcap(tmp, found, info_for(result, found), wanted)
            os.replace(tmp, target)
        except OSError as error:
            tmp.unlink(missing_ok=True)
            raise BagError(f"{target}: cannot write the repaired file ({error})") from None
    return result, found


def reindex(bag: str | os.PathLike[str], compression: str = "keep",
            keep_corrupt: bool = False) -> ReindexResult:
    """Repair ``bag`` beside its file(s) and rebuild its metadata.yaml (module docstring)."""
    if compression != "keep" and compression not in CHUNK_COMPRESSIONS:
        raise BagError(f"compression must be keep, {', '.join(CHUNK_COMPRESSIONS)}; "
                       f"got {compression!r}")
    bag = Path(bag)
    files, meta_path = _bag_files(bag)
    old_info = _load_metadata(meta_path) if meta_path is not None else {}
    results: list[FileResult] = []
    recovered: list[_Recovered] = []

    def info_for(result: FileResult, found: _Recovered) -> dict[str, Any]:
        return _complete_metadata(old_info, [*results, result], [*recovered, found])

    for source in files:
        result, found = _repair_file(source, compression, keep_corrupt, info_for)
        results.append(result)
        recovered.append(found)
    if bag.is_dir():
        write_metadata(bag / "metadata.yaml", _complete_metadata(old_info, results, recovered))
    return ReindexResult(results)


def _complete_metadata(old: dict[str, Any], results: list[FileResult],
                       found: list[_Recovered]) -> dict[str, Any]:
    """A complete rosbag2 v9 metadata.yaml body; topic metadata from the old file if it has it."""
    old_topics = {}
    for entry in old.get("topics_with_message_count") or []:
        meta = entry.get("topic_metadata", {}) if isinstance(entry, dict) else {}
        if "name" in meta:
            old_topics[meta["name"]] = meta
    topics: dict[str, dict[str, Any]] = {}
    for result, recovered in zip(results, found, strict=True):
        for channel in recovered.channels.values():
            if channel.topic in topics:
                topics[channel.topic]["message_count"] += result.counts[channel.topic]
                continue
            schema = recovered.schemas.get(channel.schema_id)
            meta = dict(old_topics.get(channel.topic, {}))
            meta.setdefault("name", channel.topic)
            meta.setdefault("type", schema.name if schema is not None else "")
            meta.setdefault("serialization_format", channel.message_encoding)
            meta.setdefault("offered_qos_profiles", _qos_list(channel))
            meta.setdefault("type_description_hash", "")
            topics[channel.topic] = {"topic_metadata": meta,
                                     "message_count": result.counts[channel.topic]}
    counted = [r for r in results if r.message_count]
    start = min((r.start_ns for r in counted), default=0)
    end = max((r.end_ns for r in counted), default=0)
    custom = dict(old.get("custom_data") or {})
    custom["pdsr_bag.reindexed"] = "true"
    repaired = [r.source.name for r in results if r.repaired]
    if repaired:
        custom["pdsr_bag.reindexed_from"] = ",".join(repaired)
    return {
        "version": 9,
        "storage_identifier": "mcap",
        "relative_file_paths": [r.output.name for r in results],
        "duration": {"nanoseconds": max(0, end - start)},
        "starting_time": {"nanoseconds_since_epoch": start},
        "message_count": sum(r.message_count for r in results),
        "topics_with_message_count": list(topics.values()),
        "compression_format": "",
        "compression_mode": "",
        "files": [{
            "path": r.output.name,
            "starting_time": {"nanoseconds_since_epoch": r.start_ns},
            "duration": {"nanoseconds": max(0, r.end_ns - r.start_ns)},
            "message_count": r.message_count,
        } for r in results],
        "custom_data": custom,
        "ros_distro": ROS_DISTRO,
    }


def _qos_list(channel: Channel) -> list[Any]:
    text = channel.metadata.get("offered_qos_profiles", "")
    if not text:
        return []
    try:
        loaded = YAML(typ="safe").load(text)
    except Exception:  # ruamel raises many types; an unreadable profile is just left out
        return []
    return loaded if isinstance(loaded, list) else []


def _write_mcap(path: Path, found: _Recovered, info: dict[str, Any], compression: str) -> None:
    header = found.header
    assert header is not None
    with path.open("wb") as stream:
        writer = McapWriter(stream, chunk_size=CHUNK_SIZE_BYTES,
                            compression=_COMPRESSION_TYPES[compression],
                            index_types=IndexType.ALL, enable_crcs=True, enable_data_crcs=True)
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
        prog=prog, description="Repair a bag whose recording did not close (recorder killed) "
        "or whose file is damaged: the repaired file is written beside the original "
        f"(NAME{REPAIRED_SUFFIX}.mcap) and metadata.yaml names it; the original is not touched.")
    parser.add_argument("bag", help="rosbag2 directory or .mcap file")
    parser.add_argument("--compression", choices=("keep", *CHUNK_COMPRESSIONS), default="keep",
                        help="chunk compression of the rewritten file (default: as recorded)")
    parser.add_argument("--keep-corrupt", action="store_true",
                        help="also keep the messages of chunks whose CRC does not match "
                        "(their bytes changed; left out by default, as the readers do)")
    return parser


def describe(result: FileResult) -> list[str]:
    """What happened to one file, one line each: problems first, then the outcome."""
    lines = [f"{result.source}: {text}" for text in result.problems]
    state = "closed" if result.had_footer else "had no footer (recording killed)"
    counts = (f"{result.message_count} messages on {len(result.counts)} topics, chunk "
              f"compression {result.compression}")
    if not result.repaired:
        lines.append(f"{result.source}: {state}, intact; reindexed {counts}; metadata.yaml "
                     "rebuilt, the file is unchanged")
        return lines
    extra = []
    if result.recovered:
        extra.append(f"{result.recovered} recovered from chunks cut short or damaged")
    if result.left_out:
        extra.append(f"{result.left_out} could not be recovered")
    detail = f" ({'; '.join(extra)})" if extra else ""
    lines.append(f"{result.source}: {state}; reindexed {counts}{detail} into "
                 f"{result.output}; the original is unchanged")
    return lines


def run(argv: Sequence[str] | None, prog: str = "bag_reindex") -> int:
    args = build_parser(prog).parse_args(argv)
    try:
        result = reindex(args.bag, args.compression, args.keep_corrupt)
    except BagError as error:
        print(f"{prog}: error: {error}", file=sys.stderr)
        return 1
    for file_result in result.files:
        for line in describe(file_result):
            print(line)
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    return run(sys.argv[1:] if argv is None else argv)


if __name__ == "__main__":
    sys.exit(main())
