"""bag_player: publish a bag's messages onto their topics at their recorded timing.

The serialized CDR bytes from the bag are published as they are (rclpy ``publish(bytes)``);
the Python message class is only needed for the type support and is imported by type name.
Messages recorded with an older schema of a type that has gained fields since (e.g. a
``PlantState`` without ``applied_state_seq``) are re-serialized in today's layout first, the new
fields at their defaults (:mod:`pdsr_bag.schema_upgrade`), so today's subscribers can decode them.
Publishers use the QoS offered by the recording (reliable/best effort, durability, depth).

    bag_player BAG [--rate R] [--clock [HZ]] [--topics T ...] [--loop]
               [--start-offset S] [--playback-duration S] [-e RE] [-x RE]
               [--wait-for-subscribers N] [--wait-timeout S] [--start-delay S]
               [--ros-args -r OLD:=NEW ...]

``--start-offset``/``--playback-duration`` cut the bag time as rosbag2's player does: the
messages from the first message's log time + offset up to that + duration (both ends
included; every round of ``--loop`` plays the same window). Topics are remapped by the node's
remapping rules (``ros2 bag play --remap OLD:=NEW`` passes ``-r OLD:=NEW``).
"""

from __future__ import annotations

import argparse
import re
import signal
import sys
import threading
import time

from pdsr_common.arguments import non_negative_int

from pdsr_bag.bag_io import BagError, BagMessage, BagReader, print_warnings

SUBSCRIBER_POLL_PERIOD_S = 0.02
"""How often ``--wait-for-subscribers`` looks at the subscriber counts [s]."""


class _ArgumentParser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, exit 2, no usage dump
        print(f"{self.prog}: error: {message}", file=sys.stderr)
        sys.exit(2)


def _positive(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not value > 0 or value == float("inf"):
        raise argparse.ArgumentTypeError(f"must be a positive finite number, got {text!r}")
    return value


def _non_negative(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not 0 <= value < float("inf"):
        raise argparse.ArgumentTypeError(f"must be >= 0, got {text!r}")
    return value


def _regex(text: str) -> str:
    try:
        re.compile(text)
    except re.error as error:
        raise argparse.ArgumentTypeError(f"bad regular expression {text!r} ({error})") from None
    return text


def playback_window(items: list[BagMessage], start_offset_s: float = 0.0,
                    duration_s: float = -1.0, origin_ns: int | None = None) -> list[BagMessage]:
    """The messages (sorted by log time) from ``origin_ns`` (the bag's start; ``None``: the
    first message's log time) + ``start_offset_s`` [s] to that + ``duration_s`` [s]
    (negative: to the end), both ends included."""
    if not items:
        return []
    origin = items[0].log_time_ns if origin_ns is None else origin_ns
    begin = origin + round(start_offset_s * 1e9)
    end = begin + round(duration_s * 1e9) if duration_s >= 0 else None
    return [item for item in items
            if item.log_time_ns >= begin and (end is None or item.log_time_ns <= end)]


def select_topics(topics: list[str], regex: str = "", exclude_regex: str = "") -> list[str]:
    """``topics`` that ``regex`` finds a match in (empty: all) and ``exclude_regex`` does not
    (empty: none excluded)."""
    return [topic for topic in topics
            if (not regex or re.search(regex, topic))
            and not (exclude_regex and re.search(exclude_regex, topic))]


def build_parser() -> argparse.ArgumentParser:
    parser = _ArgumentParser(prog="bag_player", description=__doc__.split("\n\n")[0])
    parser.add_argument("bag", help="rosbag2 directory or .mcap file")
    parser.add_argument("--rate", type=_positive, default=1.0, help="playback speed factor")
    parser.add_argument(
        "--clock", type=_positive, nargs="?", const=100.0, default=None, metavar="HZ",
        help="publish /clock from the bag time at HZ (default 100 Hz); the bag's own /clock "
        "is then not replayed",
    )
    parser.add_argument("--topics", nargs="+", default=None, help="replay only these topics")
    parser.add_argument("--loop", action="store_true", help="replay again and again")
    parser.add_argument("--start-offset", type=_non_negative, default=0.0, metavar="S",
                        help="start this many seconds into the bag")
    parser.add_argument("--playback-duration", type=float, default=-1.0, metavar="S",
                        help="play this many seconds of bag time (negative: to the end)")
    parser.add_argument("-e", "--regex", type=_regex, default="",
                        help="replay only topics a match of this regular expression is found in")
    parser.add_argument("-x", "--exclude-regex", type=_regex, default="",
                        help="do not replay topics a match of this regular expression is found in")
    parser.add_argument(
        "--wait-for-subscribers", type=non_negative_int, default=0, metavar="N",
        help="before starting, wait until every publisher has N subscribers",
    )
    parser.add_argument("--wait-timeout", type=_positive, default=30.0, metavar="S")
    parser.add_argument("--start-delay", type=float, default=0.2, metavar="S",
                        help="pause after discovery before the first message")
    parser.add_argument("--ros-args", nargs=argparse.REMAINDER, default=None,
                        help="ROS arguments (remappings, parameters)")
    return parser


def _qos_from_text(text: str, depth_default: int = 1000):
    """rclpy QoS from the bag's offered_qos_profiles YAML (first profile); a reliable
    keep-last 1000 profile when the bag has none."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    from ruamel.yaml import YAML

    profile: dict = {}
    try:
        loaded = YAML(typ="safe").load(text) if text else None
        if isinstance(loaded, list) and loaded and isinstance(loaded[0], dict):
            profile = loaded[0]
    except Exception:
        profile = {}
    reliable = str(profile.get("reliability", "reliable")).lower() != "best_effort"
    transient = str(profile.get("durability", "volatile")).lower() == "transient_local"
    depth = int(profile.get("depth", depth_default) or depth_default)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=max(depth, 1),
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if transient else DurabilityPolicy.VOLATILE,
    )


def load_messages(path: str, topics: list[str] | None) -> tuple[BagReader, list]:
    """The bag's messages (of ``topics``) in log-time order, raw; each is decoded once so that a
    frame that does not decode is skipped and counted (one warning line), not replayed."""
    reader = BagReader(path)
    items = list(reader.messages(topics, raw=True, validate=True))
    print_warnings(reader, "bag_player")
    if reader.truncated:
        print(f"bag_player: warning: {path} is truncated (recording did not close); "
              f"replaying its {len(items)} complete messages", file=sys.stderr)
    items.sort(key=lambda item: item.log_time_ns)
    return reader, upgrade_old_layouts(reader, items)


def bag_start_ns(reader: BagReader) -> int | None:
    """The bag's starting time from its metadata.yaml [ns]; ``None`` without one."""
    metadata = reader.info.metadata or {}
    try:
        start = int(metadata["starting_time"]["nanoseconds_since_epoch"])
    except (KeyError, TypeError, ValueError):
        return None
    return start if metadata.get("message_count") else None


def upgrade_old_layouts(reader: BagReader, items: list[BagMessage]) -> list[BagMessage]:
    """``items`` with the messages of topics recorded in an older layout of their type
    re-serialized in today's (one note per topic on stderr); BagError if impossible."""
    from pdsr_bag.schema_upgrade import SchemaUpgrade

    upgrade = SchemaUpgrade(reader.typestore)
    old = {}
    for topic, info in sorted(reader.topics.items()):
        missing = upgrade.missing_fields(info.msgtype)
        if missing:
            old[topic] = info.msgtype
            print(f"bag_player: note: {topic} was recorded with an older {info.msgtype} "
                  f"(without {', '.join(missing)}): replayed with the defaults",
                  file=sys.stderr)
    if not old:
        return items
    return [BagMessage(item.topic, item.msgtype, item.log_time_ns,
                       upgrade.upgrade(bytes(item.message), item.msgtype))
            if item.topic in old else item for item in items]


def main(args=None) -> int:
    """Replay; exit code 0 also after Ctrl-C or SIGTERM (one line, no traceback)."""
    try:
        return _main(args)
    except KeyboardInterrupt:  # before the player's own handler is in place
        print("bag_player: interrupted", file=sys.stderr, flush=True)
        return 0


def _main(args) -> int:
    options = build_parser().parse_args(args if args is not None else sys.argv[1:])
    try:
        reader, items = load_messages(options.bag, options.topics)
    except BagError as error:
        print(f"bag_player: error: {error}", file=sys.stderr)
        return 1
    if options.topics:
        unknown = sorted(set(options.topics) - set(reader.topics))
        if unknown:
            print(f"bag_player: error: topics not in the bag: {' '.join(unknown)}",
                  file=sys.stderr)
            return 1
    if options.clock is not None:
        items = [item for item in items if item.topic != "/clock"]
    if options.regex or options.exclude_regex:
        kept = set(select_topics(sorted(reader.topics), options.regex, options.exclude_regex))
        items = [item for item in items if item.topic in kept]
    items = playback_window(items, options.start_offset, options.playback_duration,
                            bag_start_ns(reader))
    if not items:
        print("bag_player: error: no messages to replay", file=sys.stderr)
        return 1

    import rclpy
    from rclpy.signals import SignalHandlerOptions

    from pdsr_bag.bag_recorder import message_class

    ros_args = ["--ros-args", *options.ros_args] if options.ros_args else None
    # rclpy's handlers would shut the context down under a publish in flight (RCLError
    # "publisher's context is invalid"); the player's own only ask the loop to stop.
    stop = threading.Event()
    rclpy.init(args=ros_args, signal_handler_options=SignalHandlerOptions.NO)
    previous = {sig: signal.signal(sig, lambda _sig, _frame: stop.set())
                for sig in (signal.SIGINT, signal.SIGTERM)}
    node = None
    code = 0
    try:
        node = rclpy.create_node("bag_player")
        publishers = {}
        for topic in sorted({item.topic for item in items}):
            info = reader.topics[topic]
            cls = message_class(info.msgtype)
            if cls is None:
                raise BagError(f"cannot import message type {info.msgtype} of {topic}")
            publishers[topic] = node.create_publisher(cls, topic, _qos_from_text(info.offered_qos))
        clock_publisher = None
        clock_class = None
        if options.clock is not None:
            from rosgraph_msgs.msg import Clock

            clock_class = Clock
            clock_publisher = node.create_publisher(
                Clock, "/clock", _qos_from_text("", depth_default=1000)
            )
        if options.wait_for_subscribers:
            deadline = time.monotonic() + options.wait_timeout
            waiting = list(publishers.values())
            while any(p.get_subscription_count() < options.wait_for_subscribers for p in waiting):
                if time.monotonic() > deadline:
                    missing = [p.topic_name for p in waiting
                               if p.get_subscription_count() < options.wait_for_subscribers]
                    raise BagError(f"timed out waiting for subscribers on {' '.join(missing)}")
                # Matching needs no spin (rmw counts the subscribers).
                if stop.wait(SUBSCRIBER_POLL_PERIOD_S):
                    break
        if options.start_delay > 0:
            stop.wait(options.start_delay)
        if not stop.is_set():
            print(f"bag_player: replaying {len(items)} messages", flush=True)
        while not stop.is_set():
            _play_once(items, publishers, clock_publisher, clock_class, options, stop)
            if not options.loop:
                break
        if stop.is_set():
            print("bag_player: interrupted", file=sys.stderr, flush=True)
        else:
            for publisher in publishers.values():
                publisher.wait_for_all_acked(rclpy.duration.Duration(seconds=5.0))
            print("bag_player: done", flush=True)
    except BagError as error:
        print(f"bag_player: error: {error}", file=sys.stderr)
        code = 1
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    return code


def _play_once(items, publishers, clock_publisher, clock_class, options,
               stop: threading.Event) -> None:
    """Publish ``items`` at their recorded spacing divided by ``--rate``, until ``stop``."""
    from builtin_interfaces.msg import Time

    first_ns = items[0].log_time_ns
    start = time.monotonic()
    rate = options.rate
    clock_period_ns = int(1e9 / options.clock) if options.clock else 0
    next_clock_ns = first_ns

    def publish_clock(bag_ns: int) -> None:
        clock = clock_class(clock=Time(sec=bag_ns // 1_000_000_000, nanosec=bag_ns % 1_000_000_000))
        clock_publisher.publish(clock)

    for item in items:
        bag_ns = item.log_time_ns
        if clock_publisher is not None:
            while next_clock_ns <= bag_ns:
                if _sleep_until(start + (next_clock_ns - first_ns) / 1e9 / rate, stop):
                    return
                publish_clock(next_clock_ns)
                next_clock_ns += clock_period_ns
        if _sleep_until(start + (bag_ns - first_ns) / 1e9 / rate, stop):
            return
        publishers[item.topic].publish(bytes(item.message))
    if clock_publisher is not None:
        publish_clock(items[-1].log_time_ns)


def _sleep_until(target: float, stop: threading.Event) -> bool:
    """Sleep until the monotonic time ``target``; True if ``stop`` was set (at once or during)."""
    delay = target - time.monotonic()
    if delay > 0:
        return stop.wait(delay)
    return stop.is_set()


if __name__ == "__main__":
    sys.exit(main())
