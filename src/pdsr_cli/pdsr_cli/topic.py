"""``ros2 topic list | echo | hz | info | pub``."""

from __future__ import annotations

import argparse
import sys
import time

import yaml
from pdsr_common.arguments import non_negative_int
from pdsr_common.rclpy_compat import RCLError
from rclpy.executors import ExternalShutdownException
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message

from pdsr_cli.graph import (
    CliError,
    cli_node,
    is_hidden,
    message_class,
    wait_for_discovery,
)
from pdsr_cli.message_yaml import format_echo, get_field, set_message_fields
from pdsr_cli.rate import DEFAULT_WINDOW, RateWindow

SUBSCRIBE_DEPTH = 100
"""History depth of the echo/hz subscriptions."""
HZ_PRINT_PERIOD_S = 1.0
"""ros2 topic hz prints its statistics once a second."""
PUB_WAIT_STEP_S = 0.1
"""ros2 topic pub looks at the matching subscriptions this often while it waits [s]."""
ECHO_TRUNCATE_LENGTH = 128
"""ros2 topic echo keeps this many elements of an array and characters of a string (ros2cli's
default; bounds the formatting of one message)."""
SKIP_REPORT_PERIOD_S = 1.0
"""ros2 topic echo says at most once a second that it skipped malformed messages [s]."""


def add_verbs(subparsers, add_common) -> None:
    parser = subparsers.add_parser("list", help="Output a list of available topics")
    add_common(parser)
    parser.add_argument("-t", "--show-types", action="store_true",
                        help="Additionally show the topic type")
    parser.add_argument("-c", "--count-topics", action="store_true",
                        help="Only display the number of topics discovered")
    parser.add_argument("--include-hidden-topics", action="store_true",
                        help="Consider hidden topics as well")
    parser.set_defaults(func=list_topics)

    parser = subparsers.add_parser("echo", help="Output messages from a topic")
    add_common(parser)
    parser.add_argument("topic_name", help="Name of the ROS topic to listen to (e.g. '/chatter')")
    parser.add_argument("message_type", nargs="?",
                        help="Type of the ROS message (e.g. 'std_msgs/msg/String')")
    parser.add_argument("--once", action="store_true",
                        help="Print the first message received and then exit")
    parser.add_argument("--field", default=None,
                        help="Echo a selected field of a message, e.g. 'header.stamp'")
    parser.add_argument("--timeout", type=_positive, default=None, metavar="N",
                        help="Give up after N seconds without a message (exit 1)")
    parser.add_argument("--truncate-length", "-l", type=non_negative_int,
                        default=ECHO_TRUNCATE_LENGTH,
                        help="The length to truncate arrays, bytes, and string to (default: "
                        f"{ECHO_TRUNCATE_LENGTH})")
    parser.add_argument("--full-length", "-f", action="store_true",
                        help="Output all elements for arrays, bytes, and string with a length "
                        "> '--truncate-length', by default they are truncated after "
                        "'--truncate-length' elements with '...'")
    _add_reliability(parser)
    parser.set_defaults(func=echo)

    parser = subparsers.add_parser("hz", help="Print the average publishing rate to screen")
    add_common(parser)
    parser.add_argument("topic_name", help="Name of the ROS topic to listen to (e.g. '/chatter')")
    parser.add_argument("-w", "--window", type=int, default=DEFAULT_WINDOW,
                        help=f"window size, in # of messages (default: {DEFAULT_WINDOW})")
    _add_reliability(parser)
    parser.set_defaults(func=hz)

    parser = subparsers.add_parser("pub", help="Publish a message to a topic")
    add_common(parser)
    parser.add_argument("topic_name",
                        help="Name of the ROS topic to publish to (e.g. '/chatter')")
    parser.add_argument("message_type", help="Type of the ROS message (e.g. 'std_msgs/String')")
    parser.add_argument("values", nargs="?", default="{}",
                        help="Values to fill the message with in YAML format (e.g. 'data: Hello "
                        "World'), otherwise the message will be published with default values")
    parser.add_argument("-r", "--rate", metavar="N", type=_positive, default=1.0,
                        help="Publishing rate in Hz (default: 1)")
    parser.add_argument("-p", "--print", metavar="N", type=int, default=1,
                        help="Only print every N-th published message (default: 1)")
    group = parser.add_mutually_exclusive_group()
    group.add_argument("-1", "--once", action="store_true", help="Publish one message and exit")
    group.add_argument("-t", "--times", type=non_negative_int, default=0,
                       help="Publish this number of times and then exit")
    parser.add_argument("-w", "--wait-matching-subscriptions", type=non_negative_int,
                        default=None,
                        help="Wait until finding the specified number of matching "
                        'subscriptions. Defaults to 1 when using "-1"/"--once"/"--times", '
                        "otherwise defaults to 0.")
    parser.add_argument("--max-wait-time-secs", type=_positive, default=None,
                        help="This sets the maximum wait time in seconds if "
                        "--wait-matching-subscriptions is set. By default, this flag is not "
                        "set meaning the subscriber will wait endlessly.")
    parser.add_argument("--keep-alive", metavar="N", type=_positive, default=0.1,
                        help="Keep publishing node alive for N seconds after the last msg "
                        "(default: 0.1)")
    parser.add_argument("--qos-reliability", choices=("reliable", "best_effort"),
                        default="reliable", help="Quality of service reliability setting to "
                        "publish with (default: reliable)")
    parser.add_argument("--qos-durability", choices=("volatile", "transient_local"),
                        default="volatile", help="Quality of service durability setting to "
                        "publish with (default: volatile)")
    parser.add_argument("--qos-depth", type=_positive_int, default=10,
                        help="Queue size setting to publish with (default: 10)")
    parser.set_defaults(func=pub)

    parser = subparsers.add_parser("info", help="Print information about a topic")
    add_common(parser)
    parser.add_argument("topic_name", help="Name of the ROS topic to get info (e.g. '/chatter')")
    parser.add_argument("-v", "--verbose", action="store_true",
                        help="Prints detailed information like the node name, node namespace, "
                        "topic type, GUID and QoS Profile of the publishers and subscribers")
    parser.set_defaults(func=info)


RELIABILITY_CHOICES = ("auto", "reliable", "best_effort")


def _add_reliability(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--qos-reliability", choices=RELIABILITY_CHOICES, default="auto",
        help="auto (default): reliable when every publisher is; best_effort beside a realtime "
        "run: the publisher then never retransmits to a watcher that lags "
        "(docs/reliability.md, \"Watching a realtime run\")")


def _positive(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not value > 0:
        raise argparse.ArgumentTypeError(f"must be positive, got {text!r}")
    return value


def _positive_int(text: str) -> int:
    value = non_negative_int(text)
    if value == 0:
        raise argparse.ArgumentTypeError("must be > 0, got 0")
    return value


def pub_message(cls, values_text: str):
    """A ``cls`` message filled from the YAML ``values_text``; CliError (one line) if bad."""
    try:
        values = yaml.safe_load(values_text)
    except yaml.YAMLError as error:
        first = (str(error).strip().splitlines() or ["bad YAML"])[0]
        raise CliError(f"The passed value is not valid YAML ({first})") from None
    if values is None:
        values = {}
    if not isinstance(values, dict):
        raise CliError("The passed value needs to be a dictionary in YAML format")
    message = cls()
    try:
        set_message_fields(message, values)
    except ValueError as error:
        raise CliError(f"Failed to populate field: {error}") from None
    return message


def pub(args: argparse.Namespace) -> int:
    """``ros2 topic pub``: publish until Ctrl-C, or ``--once``/``--times N`` (each waits for
    one matching subscription first unless ``-w`` says otherwise)."""
    cls = message_class(args.message_type)
    message = pub_message(cls, args.values)
    times = 1 if args.once else args.times
    wait_for = (args.wait_matching_subscriptions if args.wait_matching_subscriptions is not None
                else int(times != 0))
    if wait_for == 0 and args.max_wait_time_secs is not None:
        raise CliError("--max-wait-time-secs option is only effective with "
                       "--wait-matching-subscriptions, --once or --times")
    qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=args.qos_depth,
                     reliability=(ReliabilityPolicy.RELIABLE if args.qos_reliability ==
                                  "reliable" else ReliabilityPolicy.BEST_EFFORT),
                     durability=(DurabilityPolicy.TRANSIENT_LOCAL if args.qos_durability ==
                                 "transient_local" else DurabilityPolicy.VOLATILE))
    with cli_node("ros2cli_pub") as (node, executor):
        publisher = node.create_publisher(cls, node.resolve_topic_name(args.topic_name), qos)
        try:
            _publish_loop(args, node, executor, publisher, message, times, wait_for)
        except (ExternalShutdownException, KeyboardInterrupt):  # Ctrl-C: a clean stop
            pass
        except RCLError:  # a publish as Ctrl-C shut the context down
            if node.context.ok():
                raise
    return 0


def _publish_loop(args, node, executor, publisher, message, times: int, wait_for: int) -> None:
    """Wait for ``wait_for`` subscriptions, then publish ``times`` messages (0: until Ctrl-C)
    at ``args.rate``."""
    waited = 0.0
    said = None
    while publisher.get_subscription_count() < wait_for:
        if said is None or waited - said >= 1.0:
            print(f"Waiting for at least {wait_for} matching subscription(s)...",
                  flush=True)
            said = waited
        if args.max_wait_time_secs is not None and waited >= args.max_wait_time_secs:
            raise CliError(f"Timed out waiting for subscribers: Expected {wait_for} "
                           f"subcribers but only got {publisher.get_subscription_count()} "
                           "subscribers")
        executor.spin_once(timeout_sec=PUB_WAIT_STEP_S)
        waited += PUB_WAIT_STEP_S
    print("publisher: beginning loop", flush=True)
    count = 0
    next_at = time.monotonic()
    while times == 0 or count < times:
        count += 1
        if args.print and count % args.print == 0:
            print(f"publishing #{count}: {message!r}\n", flush=True)
        publisher.publish(message)
        if times and count >= times:
            break
        next_at += 1.0 / args.rate
        while (delay := next_at - time.monotonic()) > 0:
            executor.spin_once(timeout_sec=delay)
    # give the messages time to reach the wire before the node goes
    deadline = time.monotonic() + args.keep_alive
    while (delay := deadline - time.monotonic()) > 0:
        executor.spin_once(timeout_sec=delay)


def _topics(node, include_hidden: bool) -> list[tuple[str, list[str]]]:
    return sorted((name, types) for name, types in node.get_topic_names_and_types()
                  if include_hidden or not is_hidden(name))


def list_topics(args: argparse.Namespace) -> int:
    with cli_node() as (node, executor):
        wait_for_discovery(node, executor, args.spin_time)
        topics = _topics(node, args.include_hidden_topics)
    if args.count_topics:
        print(len(topics))
        return 0
    for name, types in topics:
        print(f"{name} [{', '.join(types)}]" if args.show_types else name)
    return 0


def _subscription_qos(node, topic: str, reliability: str = "auto") -> QoSProfile:
    """Reliable/transient-local only when every publisher offers it (as ros2 topic echo);
    ``reliability`` "reliable" or "best_effort" overrides the first."""
    offered = [info.qos_profile for info in node.get_publishers_info_by_topic(topic)]
    reliable = (reliability == "reliable" if reliability != "auto" else
                bool(offered) and all(p.reliability == ReliabilityPolicy.RELIABLE
                                      for p in offered))
    transient = bool(offered) and all(
        p.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in offered)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=SUBSCRIBE_DEPTH,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if transient else DurabilityPolicy.VOLATILE)


def _topic_type(node, executor, topic: str, given: str | None, spin_time: float) -> str:
    if given:
        return given

    def known() -> list[str]:
        return dict(node.get_topic_names_and_types()).get(topic, [])

    wait_for_discovery(node, executor, spin_time, until=lambda: bool(known()))
    types = known()
    if not types:
        raise CliError(f"Could not determine the type for the passed topic {topic} (it does not "
                       "appear to be published yet; pass the type as the second argument)")
    if len(types) > 1:
        raise CliError(f"Cannot echo topic '{topic}', as it contains more than one type: "
                       f"[{', '.join(types)}]")
    return types[0]


def echo(args: argparse.Namespace) -> int:
    field = [part for part in args.field.split(".") if part] if args.field else None
    with cli_node() as (node, executor):
        topic = node.resolve_topic_name(args.topic_name)
        msgtype = _topic_type(node, executor, topic, args.message_type, args.spin_time)
        cls = message_class(msgtype)
        if field:
            _check_field(cls, field)
        state = {"done": False, "error": None, "skipped": 0, "said": -SKIP_REPORT_PERIOD_S}

        def on_data(data: bytes) -> None:
            # Raw, deserialized here: a frame that does not decode is skipped and counted
            # (one line on stderr at most once a second), never a traceback.
            try:
                message = deserialize_message(data, cls)
            except Exception as error:  # rclpy raises several types for malformed data
                state["skipped"] += 1
                now = time.monotonic()
                if now - state["said"] >= SKIP_REPORT_PERIOD_S:
                    state["said"] = now
                    reason = (str(error).strip().splitlines() or [type(error).__name__])[0]
                    print(f"ros2 topic echo: skipped a malformed message on {topic} "
                          f"({len(data)} bytes; {state['skipped']} skipped so far): {reason}",
                          file=sys.stderr, flush=True)
                return
            on_message(message)

        truncate = None if args.full_length else args.truncate_length

        def on_message(message) -> None:
            try:
                text = format_echo(message, field, truncate)
            except ValueError as error:
                state["error"], state["done"] = str(error), True
                return
            sys.stdout.write(text)
            sys.stdout.flush()
            if args.once:
                state["done"] = True

        node.create_subscription(cls, topic, on_data,
                                 _subscription_qos(node, topic, args.qos_reliability), raw=True)
        deadline = None if args.timeout is None else time.monotonic() + args.timeout
        try:
            while not state["done"]:
                executor.spin_once(timeout_sec=0.1)
                if deadline is not None and time.monotonic() > deadline:
                    raise CliError(f"no message on {topic} within {args.timeout:g} s")
        except (KeyboardInterrupt, ExternalShutdownException):
            return 0
    if state["error"]:
        raise CliError(state["error"])
    return 0


def _check_field(cls, field: list[str]) -> None:
    """Check a --field path against a default-constructed message before subscribing."""
    try:
        get_field(cls(), field)
    except ValueError as error:
        raise CliError(str(error)) from None


def hz(args: argparse.Namespace) -> int:
    if args.window < 1:
        raise CliError(f"window must be >= 1, got {args.window}")
    with cli_node() as (node, executor):
        topic = node.resolve_topic_name(args.topic_name)
        msgtype = _topic_type(node, executor, topic, None, args.spin_time)
        cls = message_class(msgtype)
        window = RateWindow(args.window)
        node.create_subscription(cls, topic, lambda _data: window.add(time.monotonic()),
                                 _subscription_qos(node, topic, args.qos_reliability), raw=True)
        next_print = time.monotonic() + HZ_PRINT_PERIOD_S
        try:
            while True:
                executor.spin_once(timeout_sec=0.05)
                now = time.monotonic()
                if now >= next_print:
                    next_print = now + HZ_PRINT_PERIOD_S
                    stats = window.stats()
                    if stats is not None:
                        print(stats.format(), flush=True)
        except (KeyboardInterrupt, ExternalShutdownException):
            return 0


def info(args: argparse.Namespace) -> int:
    with cli_node() as (node, executor):
        topic = node.resolve_topic_name(args.topic_name)
        wait_for_discovery(node, executor, args.spin_time)
        types = dict(node.get_topic_names_and_types()).get(topic)
        if not types:
            raise CliError(f"Unknown topic '{topic}'")
        line_end = "\n\n" if args.verbose else "\n"
        print(f"Type: {'; '.join(types)}", end=line_end)
        print(f"Publisher count: {node.count_publishers(topic)}", end=line_end)
        if args.verbose:
            for endpoint in node.get_publishers_info_by_topic(topic):
                print(endpoint, end=line_end)
        subscriptions = [e for e in node.get_subscriptions_info_by_topic(topic)
                         if e.node_name != node.get_name()]
        print(f"Subscription count: {len(subscriptions)}", end=line_end)
        if args.verbose:
            for endpoint in subscriptions:
                print(endpoint, end=line_end)
    return 0
