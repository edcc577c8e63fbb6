"""`ros2 topic echo` from a received frame to its text, without DDS.

``echo`` runs against a stand-in node and executor (``cli_node`` replaced): the executor hands
the subscription's callback one serialized frame per spin (rclpy's own ``serialize_message``
bytes, or malformed ones) on an injected clock, so the skip rule (docs/reliability.md: a frame
that does not decode is skipped, counted, one line at most once a second) is checked by the
clock, not by wall time.
"""

from __future__ import annotations

import argparse
from contextlib import contextmanager
from types import SimpleNamespace

import pytest
import yaml

pytest.importorskip("rclpy")
from builtin_interfaces.msg import Time
from pdsr_cli.graph import CliError
from rclpy.qos import DurabilityPolicy, ReliabilityPolicy
from rclpy.serialization import serialize_message

from pdsr_cli import topic
from pdsr_msgs.msg import PlantState

TOPIC = "/plant_state"
TYPE = "pdsr_msgs/msg/PlantState"


class Feed:
    """Executor and node stand-in: spin ``k`` sets the clock to ``frames[k][0]`` and delivers
    ``frames[k][1]`` (None: nothing arrives); after the last frame a spin is Ctrl-C."""

    def __init__(self, frames, types=((TOPIC, [TYPE]),), publishers=()) -> None:
        self.frames = list(frames)
        self.types = list(types)
        self.publishers = list(publishers)
        self.now = 0.0
        self.callback = None
        self.subscriptions = []

    # the clock (``topic.time``)
    def monotonic(self) -> float:
        return self.now

    # the node
    def resolve_topic_name(self, name: str) -> str:
        return name if name.startswith("/") else "/" + name

    def get_topic_names_and_types(self):
        return self.types

    def get_publishers_info_by_topic(self, _topic: str):
        return self.publishers

    def create_subscription(self, cls, name, callback, qos, raw=False):
        self.subscriptions.append(SimpleNamespace(cls=cls, topic=name, qos=qos, raw=raw))
        self.callback = callback

    # the executor
    def spin_once(self, timeout_sec: float = 0.0) -> None:
        if not self.frames:
            raise KeyboardInterrupt
        self.now, data = self.frames.pop(0)
        if data is not None and self.callback is not None:
            self.callback(data)


@pytest.fixture
def feed(monkeypatch):
    """Install a Feed (set its frames etc. before calling ``run``)."""
    state = {}

    def install(*args, **kwargs) -> Feed:
        fake = Feed(*args, **kwargs)
        state["feed"] = fake

        @contextmanager
        def cli_node(name: str = "ros2cli"):
            yield fake, fake

        def wait_for_discovery(node, executor, spin_time_s, until=None):
            return None  # the stand-in graph is complete from the start

        monkeypatch.setattr(topic, "cli_node", cli_node)
        monkeypatch.setattr(topic, "wait_for_discovery", wait_for_discovery)
        monkeypatch.setattr(topic, "time", SimpleNamespace(monotonic=fake.monotonic))
        return fake

    return install


def run(message_type=TYPE, once=False, field=None, timeout=None, reliability="auto",
        truncate_length=topic.ECHO_TRUNCATE_LENGTH, full_length=False) -> int:
    return topic.echo(argparse.Namespace(topic_name=TOPIC, message_type=message_type,
                                         once=once, field=field, timeout=timeout,
                                         qos_reliability=reliability, spin_time=0.1,
                                         truncate_length=truncate_length,
                                         full_length=full_length))


def state_frame(seq: int, frame_id: str = "plane") -> bytes:
    message = PlantState(seq=seq, theta=0.5, x=-2.0)
    message.header.stamp = Time(sec=3, nanosec=4)
    message.header.frame_id = frame_id
    return serialize_message(message)


def records(text: str) -> list:
    """The YAML documents of echo's output (records end in ``---``)."""
    return [yaml.safe_load(part) for part in text.split("---\n") if part.strip()]


def test_a_frame_is_printed_as_its_message_s_yaml(feed, capsys):
    feed([(0.0, state_frame(7)), (0.1, state_frame(8))])
    assert run() == 0
    out = capsys.readouterr().out
    assert out.endswith("---\n")
    first, second = records(out)
    assert first["seq"] == 7 and second["seq"] == 8
    assert first["theta"] == 0.5 and first["x"] == -2.0
    assert first["header"] == {"stamp": {"sec": 3, "nanosec": 4}, "frame_id": "plane"}


def test_once_stops_after_the_first_message(feed, capsys):
    fake = feed([(0.0, None), (0.1, state_frame(1)), (0.2, state_frame(2))])
    assert run(once=True) == 0
    assert [r["seq"] for r in records(capsys.readouterr().out)] == [1]
    assert len(fake.frames) == 1  # the third spin never happened


def test_a_field_is_printed_raw(feed, capsys):
    feed([(0.0, state_frame(1, frame_id="odom"))])
    assert run(field="header.frame_id") == 0
    assert capsys.readouterr().out == "odom\n---\n"


def test_an_unknown_field_is_refused_before_subscribing(feed):
    fake = feed([(0.0, state_frame(1))])
    with pytest.raises(CliError, match="has no field 'nope'"):
        run(field="header.nope")
    assert fake.subscriptions == []


def test_malformed_frames_are_skipped_counted_and_reported_once_a_second(feed, capsys):
    good = state_frame(5)
    # bad frames at 0, 0.4 and 1.5 s (the clock starts at 0): a line for the first (nothing
    # was said before), none for the second (0.4 s later), one for the third (1.5 s after the
    # first line), which counts all three
    feed([(0.0, b""), (0.4, good[:10]), (0.9, good), (1.5, b"\x00\x01\x00")])
    assert run() == 0
    captured = capsys.readouterr()
    assert [r["seq"] for r in records(captured.out)] == [5]
    lines = captured.err.splitlines()
    assert len(lines) == 2, lines
    assert TOPIC in lines[0] and "(0 bytes; 1 skipped so far)" in lines[0]
    assert "(3 bytes; 3 skipped so far)" in lines[1]
    assert all(line.startswith("ros2 topic echo: skipped a malformed message") for line in lines)
    assert "Traceback" not in captured.err


def test_a_bad_frame_then_a_good_one_with_once(feed, capsys):
    feed([(0.0, b"\x00\x01\x00\x00\xff"), (0.1, state_frame(9)), (0.2, state_frame(10))])
    assert run(once=True) == 0
    captured = capsys.readouterr()
    assert [r["seq"] for r in records(captured.out)] == [9]
    assert "1 skipped so far" in captured.err


def test_no_message_within_the_timeout_is_an_error(feed):
    # nothing arrives; the deadline is 2 s after the start (clock 0): 1.5 s is within it,
    # 2.5 s is past it
    feed([(1.5, None), (2.5, None), (3.0, state_frame(1))])
    with pytest.raises(CliError, match=f"no message on {TOPIC} within 2 s"):
        run(timeout=2.0)


def test_a_message_before_the_timeout_is_printed(feed, capsys):
    feed([(1.5, state_frame(4))])
    assert run(timeout=2.0, once=True) == 0
    assert records(capsys.readouterr().out)[0]["seq"] == 4


def test_the_type_comes_from_the_graph_when_not_given(feed, capsys):
    fake = feed([(0.0, state_frame(3))])
    assert run(message_type=None, once=True) == 0
    assert fake.subscriptions[0].cls is PlantState
    assert fake.subscriptions[0].raw  # decoded under the guard, not by rclpy's callback
    assert records(capsys.readouterr().out)[0]["seq"] == 3


def test_a_topic_without_a_type_or_with_two_is_refused(feed):
    feed([], types=[("/other", [TYPE])])
    with pytest.raises(CliError, match="Could not determine the type"):
        run(message_type=None)
    feed([], types=[(TOPIC, [TYPE, "std_msgs/msg/String"])])
    with pytest.raises(CliError, match="more than one type"):
        run(message_type=None)


def test_a_given_type_wins_over_the_graph(feed):
    fake = feed([], types=[(TOPIC, [TYPE, "std_msgs/msg/String"])])
    assert run(message_type="builtin_interfaces/msg/Time") == 0
    assert fake.subscriptions[0].cls is Time


def _publisher(reliability, durability):
    return SimpleNamespace(qos_profile=SimpleNamespace(reliability=reliability,
                                                       durability=durability))


@pytest.mark.parametrize("durabilities, expected", [
    # transient local only when every publisher offers it (and there is one), as ros2 topic echo
    ((DurabilityPolicy.TRANSIENT_LOCAL,), DurabilityPolicy.TRANSIENT_LOCAL),
    ((DurabilityPolicy.TRANSIENT_LOCAL, DurabilityPolicy.VOLATILE), DurabilityPolicy.VOLATILE),
    ((), DurabilityPolicy.VOLATILE),
])
def test_the_subscription_is_transient_local_only_when_every_publisher_is(
        feed, durabilities, expected):
    fake = feed([], publishers=[_publisher(ReliabilityPolicy.RELIABLE, d)
                                for d in durabilities])
    assert run() == 0
    qos = fake.subscriptions[0].qos
    assert qos.durability == expected
    assert qos.reliability == (ReliabilityPolicy.RELIABLE if durabilities
                               else ReliabilityPolicy.BEST_EFFORT)


def test_a_long_string_is_truncated_unless_full_length(feed, capsys):
    long_id = "f" * 1000
    feed([(0.0, state_frame(1, frame_id=long_id))])
    assert run() == 0
    (record,) = records(capsys.readouterr().out)
    assert record["header"]["frame_id"] == "f" * topic.ECHO_TRUNCATE_LENGTH + "..."
    feed([(0.0, state_frame(1, frame_id=long_id))])
    assert run(full_length=True) == 0
    (record,) = records(capsys.readouterr().out)
    assert record["header"]["frame_id"] == long_id
    feed([(0.0, state_frame(1, frame_id=long_id))])
    assert run(truncate_length=4) == 0
    (record,) = records(capsys.readouterr().out)
    assert record["header"]["frame_id"] == "ffff..."
