"""Parameters of bag_recorder (``bag.*`` and the run-wide ``mode``), ROS-free.

Declared once, on the fields of :class:`RecorderConfig` (:mod:`pdsr_common.parameter_schema`);
the node declares :data:`PARAMETER_SPECS` and the project's unknown-key check knows them.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, ClassVar

from pdsr_common.parameter_schema import check_fields, parameter, shared, specs_of
from pdsr_common.parameter_spec import ParameterSpec
from pdsr_common.run_parameters import CPU_LATENCY_US, MODE, REALTIME_PRIORITY

CHUNK_COMPRESSIONS = ("none", "zstd")
"""``bag.compression`` choices: MCAP chunk compression (rosbag2's storage-level compression, read
by rosbags, mcap and Foxglove); zstd comes with rosbags and mcap, no extra dependency. Defined
here, not in :mod:`pdsr_bag.bag_io`: the project's unknown-key check imports this module in
every tool that reads a parameter file, and bag_io imports rosbags and mcap."""


@dataclass(frozen=True)
class RecorderConfig:
    """What bag_recorder records, where, and how it shares the CPU."""

    PARAMETER_PREFIX: ClassVar[str] = "bag."

    path: str = parameter(
        "", "output bag directory; empty: rosbag2_YYYY_MM_DD-HH_MM_SS in the working directory")
    topics: str = parameter(
        "", "topics to record, separated by commas or spaces; empty: every topic (like -a)")
    compression: str = parameter(
        "none", "MCAP chunk compression: none, or zstd (smaller bags, more CPU at each flush); "
        "read by rosbags, mcap and Foxglove alike", choices=CHUNK_COMPRESSIONS)
    discovery_period: float = parameter(0.2, "period of the search for new topics", "s",
                                        min_value=0.01, max_value=60.0)
    flush_period: float = parameter(
        0.5, "period of the chunk flush to disk (a SIGKILL loses at most this much)", "s",
        min_value=0.01, max_value=1.0)
    queue_depth: int = parameter(10000, "history depth of the recorder's subscriptions",
                                 min_value=1, max_value=1000000)
    include_hidden: bool = parameter(
        False, "also record hidden topics (a name part starting with _)")
    regex: str = parameter(
        "", "record only topics a match of this regular expression is found in (Python re "
        "search, as ros2 bag record -e); with bag.topics: those and the matches; empty: no "
        "filter")
    exclude_regex: str = parameter(
        "", "do not record topics a match of this regular expression is found in (ros2 bag "
        "record --exclude-regex, on top of the other selection); empty: none excluded")
    max_bag_size: int = parameter(
        0, "split the bag into a new MCAP file once the current one holds this many bytes "
        "(ros2 bag record -b); 0: one file", "B", min_value=0, max_value=2**53)
    max_bag_duration: float = parameter(
        0.0, "split the bag into a new MCAP file at the first message more than this after the "
        "file's first (receive times; ros2 bag record -d); 0: one file", "s",
        min_value=0.0, max_value=1e9)
    paused: bool = parameter(
        False, "record nothing while true (ros2 bag record --start-paused starts with true); "
        "`ros2 param set /bag_recorder bag.paused false` resumes, true pauses again; topics "
        "are still discovered", read_only=False)
    niceness: int = parameter(
        10,
        "realtime mode: added to the process's nice value at start (0: unchanged), so that the "
        "plant and the controller get the CPU first when a state goes out (the recorder only "
        "has to keep up on average); not applied in lockstep, where nothing waits for it and a "
        "starved recorder could fall more than a publisher history behind",
        min_value=0, max_value=19)
    batch_period: float = parameter(
        0.005,
        "realtime mode: shortest wall time between two rounds of taking messages (0: wake for "
        "every message). Each wake costs the recorder a wait-set round; batching ~25 messages "
        "per wake at 1 kHz cut it from ~0.37 to ~0.15 cores. Without use_sim_time the receive "
        "times are the middleware's, so batching does not shift them; with use_sim_time they "
        "are the simulation time at the take, up to this much later. 0 in lockstep",
        "s", min_value=0.0, max_value=0.1)
    mode: str = shared(MODE)
    realtime_priority: int = shared(REALTIME_PRIORITY)
    cpu_latency_us: int = shared(CPU_LATENCY_US)
    priority_below: int = parameter(
        10,
        "realtime mode: the recorder (its own process) asks for SCHED_FIFO this much below "
        "realtime.priority, so that it keeps up with the stream but never delays a state or a "
        "command; none when that leaves no priority >= 1", min_value=0, max_value=98)

    qos_overrides_path: str = parameter(
        "", "YAML file of per-topic QoS for the recorder's subscriptions (ros2 bag record "
        "--qos-profile-overrides-path): topic -> history, depth, reliability, durability; "
        "empty: the QoS the publishers offer (docs/bags.md, \"QoS overrides\")")

    def __post_init__(self) -> None:
        check_fields(self)
        check_patterns(self.regex, self.exclude_regex)


def check_patterns(regex: str, exclude_regex: str) -> None:
    """ValueError naming the parameter if ``bag.regex``/``bag.exclude_regex`` does not compile."""
    for name, pattern in (("bag.regex", regex), ("bag.exclude_regex", exclude_regex)):
        try:
            re.compile(pattern)
        except re.error as error:
            raise ValueError(f"parameter '{name}': bad regular expression {pattern!r} "
                             f"({error})") from None


QOS_CHOICES: dict[str, tuple[str, ...]] = {
    "history": ("keep_last", "keep_all", "system_default"),
    "reliability": ("reliable", "best_effort", "system_default"),
    "durability": ("volatile", "transient_local", "system_default"),
}
"""The policies a QoS override may set, with their values (rosbag2's names, any case)."""
QOS_UNSUPPORTED = ("deadline", "lifespan", "liveliness", "liveliness_lease_duration",
                   "avoid_ros_namespace_conventions")
"""rosbag2 override keys this recorder does not apply (refused, not ignored)."""
MAX_QOS_DEPTH = 1000000


@dataclass(frozen=True)
class QosOverride:
    """One topic's override: each policy given (None: as the recorder would choose)."""

    history: str | None = None
    depth: int | None = None
    reliability: str | None = None
    durability: str | None = None


def parse_qos_overrides(data: object, source: str) -> dict[str, QosOverride]:
    """topic -> :class:`QosOverride` from the loaded YAML ``data`` of a rosbag2 QoS override
    file (``source``: its name, for the one-line ValueError naming file, topic and key)."""
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ValueError(f"{source}: expected a mapping of topic names to QoS profiles")
    overrides: dict[str, QosOverride] = {}
    for topic, profile in data.items():
        where = f"{source}: {topic}"
        if not isinstance(topic, str) or not topic.startswith("/"):
            raise ValueError(f"{source}: topic {topic!r} is not an absolute topic name")
        if not isinstance(profile, dict):
            raise ValueError(f"{where}: expected a mapping of QoS policies")
        values: dict[str, object] = {}
        for key, value in profile.items():
            if key in QOS_UNSUPPORTED:
                raise ValueError(f"{where}: '{key}' is not supported by this recorder "
                                 f"(supported: {', '.join([*QOS_CHOICES, 'depth'])})")
            if key == "depth":
                if isinstance(value, bool) or not isinstance(value, int) or \
                        not 1 <= value <= MAX_QOS_DEPTH:
                    raise ValueError(f"{where}: depth must be an integer 1..{MAX_QOS_DEPTH}, "
                                     f"got {value!r}")
                values[key] = value
            elif key in QOS_CHOICES:
                text = str(value).lower()
                if text not in QOS_CHOICES[key]:
                    raise ValueError(f"{where}: {key} {value!r} is none of "
                                     f"{', '.join(QOS_CHOICES[key])}")
                values[key] = text
            else:
                raise ValueError(f"{where}: unknown QoS policy '{key}'")
        overrides[topic] = QosOverride(**values)
    return overrides


def load_qos_overrides(path: str) -> dict[str, QosOverride]:
    """:func:`parse_qos_overrides` of the file ``path`` (empty: none); ValueError naming
    ``bag.qos_overrides_path`` and the file for a file that cannot be read."""
    if not path:
        return {}
    from ruamel.yaml import YAML

    name = f"parameter 'bag.qos_overrides_path': {path}"
    try:
        with open(path, encoding="utf-8") as stream:
            data = YAML(typ="safe").load(stream)
    except OSError as error:
        raise ValueError(f"{name}: cannot read ({error.strerror or error})") from None
    except Exception as error:  # ruamel raises many types
        first = (str(error).strip().splitlines() or [type(error).__name__])[0]
        raise ValueError(f"{name}: not valid YAML ({first})") from None
    return parse_qos_overrides(data, name)


@dataclass(frozen=True)
class TopicFilter:
    """Which topics a recording takes: ``topics`` (resolved names; empty with no ``regex``:
    every topic), plus those ``regex`` finds a match in, minus those ``exclude`` does;
    hidden topics only with ``include_hidden`` (or when named in ``topics``)."""

    topics: frozenset[str] = frozenset()
    regex: str = ""
    exclude: str = ""
    include_hidden: bool = False

    def wanted(self, topic: str) -> bool:
        if self.exclude and re.search(self.exclude, topic):
            return False
        if topic in self.topics:
            return True
        if not self.include_hidden and any(part.startswith("_") for part in topic.split("/")):
            return False
        if self.regex:
            return re.search(self.regex, topic) is not None
        return not self.topics

    def describe(self) -> str:
        """What is recorded, for the start line."""
        parts = [", ".join(sorted(self.topics))] if self.topics else []
        if self.regex:
            parts.append(f"topics matching {self.regex!r}")
        text = " and ".join(parts) or "all topics"
        return text + (f", except those matching {self.exclude!r}" if self.exclude else "")


def topic_filter(values: Mapping[str, Any], resolve=lambda name: name) -> TopicFilter:
    """The :class:`TopicFilter` of the recorder's parameter ``values`` (``resolve``: the node's
    topic name resolution); ValueError naming a bad pattern."""
    check_patterns(str(values["bag.regex"]), str(values["bag.exclude_regex"]))
    names = str(values["bag.topics"]).replace(",", " ").split()
    return TopicFilter(frozenset(resolve(name) for name in names), str(values["bag.regex"]),
                       str(values["bag.exclude_regex"]), bool(values["bag.include_hidden"]))


PARAMETER_SPECS: tuple[ParameterSpec, ...] = specs_of(RecorderConfig)
"""What bag_recorder declares (registered as the component ``recorder``)."""
