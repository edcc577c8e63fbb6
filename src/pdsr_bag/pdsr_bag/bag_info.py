"""bag_info: a ``ros2 bag info``-style summary of a bag, with the rate of every topic.

    bag_info BAG

The counts, start, end and rates come from the messages in the file (read in full), not from
metadata.yaml, so a bag whose recorder was killed is summarised as it is on disk; the output
then says so and names ``ros2 bag reindex``. Integrity problems (corrupted chunks, CRC
mismatches, broken records: :mod:`pdsr_bag.mcap_scan`) are listed one line each on stderr,
counted in a ``Corrupted:`` line, and make the exit code 1; messages that do not decode are
counted in an ``Undecodable:`` line (exit code unchanged: the file holds what was received).
The layout is rosbag2's (fields padded to 19 columns, one ``Topic: ... | Type: ... | Count: ...
| Serialization Format: ...`` line per topic, sorted by name), with the topic's mean rate added
after its count.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

from pdsr_bag.bag_io import BagError, BagReader

INDENT = 19
"""Width of rosbag2's field names ("Topic information: ")."""
NANOSECONDS = 1_000_000_000
SIZE_UNITS = ("B", "KiB", "MiB", "GiB", "TiB")
SIZE_STEP = 1024


@dataclass
class TopicSummary:
    name: str
    msgtype: str
    count: int = 0
    first_ns: int = 0
    last_ns: int = 0
    serialization_format: str = "cdr"

    @property
    def rate_hz(self) -> float:
        """Mean rate: (count - 1) intervals over the first-to-last span [Hz]; 0 if undefined."""
        span = self.last_ns - self.first_ns
        return (self.count - 1) * NANOSECONDS / span if self.count > 1 and span > 0 else 0.0


@dataclass
class BagSummary:
    path: Path
    files: list[str]
    size_bytes: int
    storage: str
    ros_distro: str
    start_ns: int
    end_ns: int
    closed: bool
    topics: list[TopicSummary] = field(default_factory=list)
    corrupted_chunks: int = 0
    problems: int = 0
    """Integrity problems found (damaged chunks, CRC mismatches, broken records)."""
    skipped_messages: int = 0
    undecodable: dict[str, int] = field(default_factory=dict)
    cut_chunk_messages: int = 0
    warnings: list[str] = field(default_factory=list)

    @property
    def message_count(self) -> int:
        return sum(t.count for t in self.topics)

    @property
    def duration_ns(self) -> int:
        return max(0, self.end_ns - self.start_ns)


def summarize(path: str | os.PathLike[str]) -> BagSummary:
    """Read the whole bag at ``path`` and summarise it (BagError if it cannot be read); every
    message is decoded once to count those that do not decode."""
    reader = BagReader(path)
    firsts: dict[str, int] = {}
    lasts: dict[str, int] = {}
    for item in reader.messages(raw=True, validate=True):
        firsts.setdefault(item.topic, item.log_time_ns)
        lasts[item.topic] = item.log_time_ns
    topics = []
    for name, info in sorted(reader.topics.items()):
        topics.append(TopicSummary(name, info.msgtype, info.count, firsts.get(name, 0),
                                   lasts.get(name, 0)))
    metadata = reader.info.metadata or {}
    starts = [t.first_ns for t in topics if t.count]
    ends = [t.last_ns for t in topics if t.count]
    files = [p.name for p in reader.info.mcap_paths]
    return BagSummary(
        path=reader.path,
        files=files,
        size_bytes=sum(p.stat().st_size for p in reader.info.mcap_paths),
        storage=str(metadata.get("storage_identifier", "mcap")),
        ros_distro=str(metadata.get("ros_distro") or "unknown"),
        start_ns=min(starts) if starts else 0,
        end_ns=max(ends) if ends else 0,
        closed=not reader.truncated,
        topics=topics,
        corrupted_chunks=reader.corrupted_chunks,
        problems=len(reader.problems),
        skipped_messages=reader.skipped_messages,
        undecodable=dict(reader.undecodable),
        cut_chunk_messages=reader.cut_chunk_messages,
        warnings=reader.warnings(),
    )


def format_size(size_bytes: int) -> str:
    """rosbag2's size: bytes without decimals, else one decimal in KiB, MiB, ..."""
    size, index = float(size_bytes), 0
    while size >= SIZE_STEP and index < len(SIZE_UNITS) - 1:
        size /= SIZE_STEP
        index += 1
    return f"{size:.{0 if index == 0 else 1}f} {SIZE_UNITS[index]}"


def format_seconds(nanoseconds: int) -> str:
    """``S.NNNNNNNNN`` (whole seconds and nine digits of nanoseconds)."""
    seconds, rest = divmod(nanoseconds, NANOSECONDS)
    return f"{seconds}.{rest:09d}"


def format_time_point(nanoseconds: int) -> str:
    """``Mon dd YYYY HH:MM:SS.NNNNNNNNN (S.NNNNNNNNN)`` in local time, as rosbag2 prints it."""
    seconds, rest = divmod(nanoseconds, NANOSECONDS)
    local = time.localtime(seconds)
    return (f"{time.strftime('%b %e %Y', local)} {time.strftime('%H:%M:%S', local)}.{rest:09d}"
            f" ({format_seconds(nanoseconds)})")


def format_summary(summary: BagSummary) -> str:
    pad = " " * INDENT
    lines = [""]
    lines.append("Files:             " + (summary.files[0] if summary.files else ""))
    lines.extend(pad + name for name in summary.files[1:])
    lines.append(f"Bag size:          {format_size(summary.size_bytes)}")
    lines.append(f"Storage id:        {summary.storage}")
    lines.append(f"ROS Distro:        {summary.ros_distro}")
    lines.append(f"Duration:          {format_seconds(summary.duration_ns)}s")
    lines.append(f"Start:             {format_time_point(summary.start_ns)}")
    lines.append(f"End:               {format_time_point(summary.end_ns)}")
    lines.append(f"Messages:          {summary.message_count}")
    topic_lines = [f"Topic: {t.name} | Type: {t.msgtype} | Count: {t.count} | "
                   f"Rate: {t.rate_hz:.2f} Hz | Serialization Format: {t.serialization_format}"
                   for t in summary.topics]
    lines.append("Topic information: " + (topic_lines[0] if topic_lines else ""))
    lines.extend(pad + line for line in topic_lines[1:])
    lines.append("Service:           0")
    lines.append("Service information: ")
    if not summary.closed:
        cut = (f"; {summary.cut_chunk_messages} messages read from its last chunk, cut short"
               if summary.cut_chunk_messages else "")
        lines.append("Status:            not closed (recording killed: no MCAP summary or "
                     f"index{cut}); repair with `ros2 bag reindex {summary.path}`")
    if summary.problems:
        lines.append(f"Corrupted:         {plural(summary.corrupted_chunks, 'corrupted chunk')}"
                     f", {plural(summary.skipped_messages, 'message')} skipped, "
                     f"{plural(summary.problems, 'integrity problem')} (listed on stderr); "
                     f"repair with `ros2 bag reindex {summary.path}` (writes the repaired "
                     "file beside the original)")
    if summary.undecodable:
        per_topic = ", ".join(f"{topic}: {count}" for topic, count in
                              sorted(summary.undecodable.items()))
        lines.append(f"Undecodable:       "
                     f"{plural(sum(summary.undecodable.values()), 'message')} ({per_topic}), "
                     "counted above, skipped by the readers")
    return "\n".join(lines)


def plural(count: int, noun: str) -> str:
    """``1 chunk``, ``2 chunks``."""
    return f"{count} {noun}{'' if count == 1 else 's'}"


class _ArgumentParser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, exit 2, no usage dump
        print(f"{self.prog}: error: {message}", file=sys.stderr)
        sys.exit(2)


def run(argv: Sequence[str] | None, prog: str = "bag_info") -> int:
    parser = _ArgumentParser(prog=prog, description="Print a summary of a bag (counts, "
                             "duration, rate per topic).")
    parser.add_argument("bag", help="rosbag2 directory or .mcap file")
    args = parser.parse_args(argv)
    try:
        summary = summarize(args.bag)
    except BagError as error:
        print(f"{prog}: error: {error}", file=sys.stderr)
        return 1
    for line in summary.warnings:
        print(f"{prog}: warning: {line}", file=sys.stderr)
    print(format_summary(summary))
    return 1 if summary.problems else 0


def main(argv: Sequence[str] | None = None) -> int:
    return run(sys.argv[1:] if argv is None else argv)


if __name__ == "__main__":
    sys.exit(main())
