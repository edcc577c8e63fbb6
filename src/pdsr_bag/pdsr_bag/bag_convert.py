"""bag_convert: ``ros2 bag convert -i BAG [-i BAG ...] -o OUTPUT_OPTIONS.yaml`` (ROS-free).

The output-options file is rosbag2's: a top-level ``output_bags`` list, one entry per bag to
write. The keys taken here (any other key is refused, one line naming it):

- ``uri`` (required): the output bag directory (must not exist);
- ``storage_id``: ``mcap`` or empty;
- ``all_topics`` (or ``all``), ``topics``, ``regex``, ``exclude_regex``: which topics (as
  ``ros2 bag record``; one of the first three is needed);
- ``start_time_ns``, ``end_time_ns``: keep the messages whose log time lies in
  ``[start, end]`` [ns since the epoch], both ends included; -1 (the default): no bound;
- ``max_bagfile_size`` [bytes], ``max_bagfile_duration`` [s]: split as ``record -b/-d``;
- ``storage_preset_profile``: ``none``, ``zstd_fast`` or ``zstd_small`` (MCAP chunk
  compression), ``compression_mode``/``compression_format`` as for ``record``.

The messages of every input are merged in log-time order and copied byte for byte (CDR); the
types are the inputs' own schemas, the custom data (recorder parameters) the first input's.
"""

from __future__ import annotations

import argparse
import re
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rosbags.rosbag2.metadata import parse_qos
from ruamel.yaml import YAML

from pdsr_bag.bag_io import BagError, BagMessage, BagReader, BagWriter, print_warnings

NO_BOUND = -1
"""rosbag2's "no start/end time" value of ``start_time_ns``/``end_time_ns``."""
PRESETS = {"": "none", "none": "none", "zstd_fast": "zstd", "zstd_small": "zstd"}
"""``storage_preset_profile`` -> the MCAP chunk compression."""
KNOWN_KEYS = frozenset({"uri", "storage_id", "all_topics", "all", "topics", "regex",
                        "exclude_regex", "start_time_ns", "end_time_ns", "max_bagfile_size",
                        "max_bagfile_duration", "storage_preset_profile", "compression_mode",
                        "compression_format"})


@dataclass(frozen=True)
class OutputBag:
    """One entry of ``output_bags``."""

    uri: Path
    all_topics: bool = False
    topics: tuple[str, ...] = ()
    regex: str = ""
    exclude_regex: str = ""
    start_time_ns: int = NO_BOUND
    end_time_ns: int = NO_BOUND
    max_bagfile_size: int = 0
    max_bagfile_duration_s: float = 0.0
    compression: str = "none"

    def wants_topic(self, topic: str) -> bool:
        if self.exclude_regex and re.search(self.exclude_regex, topic):
            return False
        return (self.all_topics or topic in self.topics
                or bool(self.regex and re.search(self.regex, topic)))

    def wants_time(self, log_time_ns: int) -> bool:
        return ((self.start_time_ns == NO_BOUND or log_time_ns >= self.start_time_ns)
                and (self.end_time_ns == NO_BOUND or log_time_ns <= self.end_time_ns))


def _integer(entry: Mapping[str, Any], key: str, default: int, where: str) -> int:
    value = entry.get(key, default)
    if isinstance(value, bool) or not isinstance(value, int):
        raise BagError(f"{where}: {key} must be an integer, got {value!r}")
    return value


def parse_output_bag(entry: Any, where: str, base: Path) -> OutputBag:
    """One ``output_bags`` entry; BagError (one line, naming ``where`` and the key) if bad.
    A relative ``uri`` is taken from ``base``."""
    if not isinstance(entry, dict):
        raise BagError(f"{where}: an output bag must be a mapping, got {entry!r}")
    unknown = sorted(set(map(str, entry)) - KNOWN_KEYS)
    if unknown:
        raise BagError(f"{where}: option '{unknown[0]}' is not supported here (supported: "
                       f"{', '.join(sorted(KNOWN_KEYS))})")
    if not isinstance(entry.get("uri"), str) or not entry["uri"]:
        raise BagError(f"{where}: uri (the output bag) is required")
    if str(entry.get("storage_id", "") or "") not in ("", "mcap"):
        raise BagError(f"{where}: storage_id '{entry['storage_id']}' is not available (only mcap)")
    topics = entry.get("topics", []) or []
    if not isinstance(topics, list) or not all(isinstance(t, str) for t in topics):
        raise BagError(f"{where}: topics must be a list of topic names")
    patterns = {key: str(entry.get(key, "") or "") for key in ("regex", "exclude_regex")}
    for key, pattern in patterns.items():
        try:
            re.compile(pattern)
        except re.error as error:
            raise BagError(f"{where}: {key}: bad regular expression {pattern!r} "
                           f"({error})") from None
    all_topics = bool(entry.get("all_topics", False) or entry.get("all", False))
    if not (all_topics or topics or patterns["regex"]):
        raise BagError(f"{where}: no topic selected (give all_topics: true, topics or regex)")
    start = _integer(entry, "start_time_ns", NO_BOUND, where)
    end = _integer(entry, "end_time_ns", NO_BOUND, where)
    for key, value in (("start_time_ns", start), ("end_time_ns", end)):
        if value < NO_BOUND:
            raise BagError(f"{where}: {key} must be >= 0 (or -1: no bound), got {value}")
    if start != NO_BOUND and end != NO_BOUND and end < start:
        raise BagError(f"{where}: end_time_ns {end} is before start_time_ns {start}")
    size = _integer(entry, "max_bagfile_size", 0, where)
    duration = entry.get("max_bagfile_duration", 0)
    if size < 0 or isinstance(duration, bool) or not isinstance(duration, (int, float)) \
            or not 0 <= duration < float("inf"):
        raise BagError(f"{where}: max_bagfile_size and max_bagfile_duration must be >= 0")
    preset = str(entry.get("storage_preset_profile", "") or "")
    if preset not in PRESETS:
        raise BagError(f"{where}: storage_preset_profile '{preset}' is not one of "
                       f"{', '.join(p for p in PRESETS if p)}")
    mode = str(entry.get("compression_mode", "") or "none").lower()
    if mode not in ("none", "file", "message"):
        raise BagError(f"{where}: compression_mode '{mode}' is not none, file or message")
    if str(entry.get("compression_format", "") or "") not in ("", "zstd"):
        raise BagError(f"{where}: compression_format must be zstd")
    compression = "zstd" if mode != "none" else PRESETS[preset]
    uri = Path(entry["uri"])
    return OutputBag(uri if uri.is_absolute() else base / uri, all_topics, tuple(topics),
                     patterns["regex"], patterns["exclude_regex"], start, end, size,
                     float(duration), compression)


def load_output_options(path: Path, base: Path | None = None) -> list[OutputBag]:
    """The output bags of the options file at ``path``; BagError (one line) if bad."""
    try:
        data = YAML(typ="safe").load(path.read_text())
    except OSError as error:
        raise BagError(f"{path}: cannot read ({error.strerror or error})") from None
    except Exception as error:  # ruamel raises many types
        first = str(error).strip().splitlines()[0] if str(error).strip() else type(error).__name__
        raise BagError(f"{path}: not valid YAML ({first})") from None
    if not isinstance(data, dict) or not isinstance(data.get("output_bags"), list) \
            or not data["output_bags"]:
        raise BagError(f"{path}: needs a top-level key output_bags with a list of bags")
    base = Path.cwd() if base is None else base
    bags = [parse_output_bag(entry, f"{path}: output_bags[{index}]", base)
            for index, entry in enumerate(data["output_bags"])]
    uris = [bag.uri for bag in bags]
    for bag in bags:
        if uris.count(bag.uri) > 1:
            raise BagError(f"{path}: output bag {bag.uri} is given twice")
        if bag.uri.exists():
            raise BagError(f"{bag.uri} exists already, not overwriting it")
    return bags


def merged_messages(readers: Sequence[BagReader]) -> list[BagMessage]:
    """Every message of every input (raw CDR), in log-time order (stable: file order within
    equal times, inputs in the order given)."""
    items = [item for reader in readers for item in reader.messages(raw=True)]
    items.sort(key=lambda item: item.log_time_ns)
    return items


def convert(inputs: Sequence[Path], outputs: Sequence[OutputBag]) -> dict[Path, int]:
    """Write every output bag; the messages written per output."""
    readers = [BagReader(path) for path in inputs]
    items = merged_messages(readers)
    typestore = readers[0].typestore
    topics: dict[str, Any] = {}
    for reader in readers:
        for name, definition in reader.typestore.fielddefs.items():
            if name not in typestore.fielddefs:
                typestore.register({name: definition})
        for topic, info in reader.topics.items():
            known = topics.setdefault(topic, info)
            if known.msgtype != info.msgtype:
                raise BagError(f"{topic} is {known.msgtype} in one input and {info.msgtype} "
                               "in another")
    written: dict[Path, int] = {}
    for output in outputs:
        count = 0
        with BagWriter(output.uri, typestore, compression=output.compression,
                       max_bag_size=output.max_bagfile_size,
                       max_bag_duration_ns=round(output.max_bagfile_duration_s * 1e9)) as writer:
            for key, value in readers[0].custom_data.items():
                if key != "pdsr_bag.complete":
                    writer.set_custom_data(key, value)
            writer.set_custom_data("pdsr_bag.converted_from",
                                   ",".join(str(path) for path in inputs))
            connections = {}
            for topic, info in sorted(topics.items()):
                if output.wants_topic(topic):
                    connections[topic] = writer.add_topic(topic, info.msgtype,
                                                          parse_qos(info.offered_qos))
            for item in items:
                connection = connections.get(item.topic)
                if connection is not None and output.wants_time(item.log_time_ns):
                    writer.write(connection, item.log_time_ns, item.message)
                    count += 1
            writer.set_custom_data("pdsr_bag.complete", "true")
        written[output.uri] = count
    for reader in readers:
        print_warnings(reader, "ros2 bag convert")
    return written


def build_parser(prog: str = "bag_convert") -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog=prog, description="Given an input bag, write out a "
                                     "new bag with different settings")
    add_arguments(parser)
    return parser


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("-i", "--input", required=True, action="append", nargs="+",
                        metavar=("uri", "storage_id"),
                        help="URI (and optional storage ID) of an input bag. May be provided "
                        "more than once")
    parser.add_argument("-o", "--output-options", required=True,
                        help="YAML file with options for output bags. Must have one top-level "
                        'key "output_bags", which contains a sequence of output bags (uri, '
                        "topics/all_topics/regex, start_time_ns, end_time_ns, ...: "
                        "docs/bags.md, \"Bag verbs\")")


def run(options: argparse.Namespace, prog: str = "bag_convert") -> int:
    """Convert; the exit code (errors: one line)."""
    try:
        inputs = []
        for given in options.input:
            if len(given) > 2:
                raise BagError(f"--input expects 1 or 2 arguments, {len(given)} provided")
            if len(given) == 2 and given[1] not in ("", "mcap"):
                raise BagError(f"storage '{given[1]}' of {given[0]} is not available (only mcap)")
            inputs.append(Path(given[0]))
        outputs = load_output_options(Path(options.output_options))
        written = convert(inputs, outputs)
    except BagError as error:
        print(f"{prog}: error: {error}", file=sys.stderr)
        return 1
    for uri, count in written.items():
        print(f"{prog}: wrote {count} messages to {uri}")
    return 0


def main(args: list[str] | None = None) -> int:
    return run(build_parser().parse_args(sys.argv[1:] if args is None else args))


if __name__ == "__main__":
    sys.exit(main())
