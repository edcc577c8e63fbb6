"""bag_recorder in the test's process: a recorder stopped while messages wait in its
subscriptions writes them before it closes; a QoS override file sets its subscription.

The publisher and the recorder share one rclpy context, so each publish is in the recorder's
queue once the publisher's ``wait_for_all_acked`` returns; nothing is timed.
"""

from __future__ import annotations

import pytest

rclpy = pytest.importorskip("rclpy")
from pdsr_bag.bag_io import BagReader  # noqa: E402
from pdsr_bag.bag_recorder import BagRecorder, record_until  # noqa: E402
from pdsr_common.qos import STREAM_QOS  # noqa: E402
from pdsr_common.ros_parameters import ParameterError  # noqa: E402
from pdsr_common.testing import wait_until  # noqa: E402
from rclpy.duration import Duration  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.qos import ReliabilityPolicy  # noqa: E402

from pdsr_msgs.msg import PlantState  # noqa: E402

TOPIC = "/queued_state"
QUEUED = 2500
"""More than one round of the recorder's take (1000 per subscription) and of its own drain
(200), less than its queue (bag.queue_depth 10000) and than the publisher's history (1000 at
a time acknowledged before the next)."""
SETUP_TIMEOUT_S = 20.0


def test_messages_queued_at_the_stop_are_written(tmp_path, ros_context) -> None:
    bag = tmp_path / "bag"
    recorder = BagRecorder(context=ros_context, parameter_overrides=[
        Parameter("bag.path", value=str(bag)), Parameter("bag.topics", value=TOPIC)])
    sender = rclpy.create_node("queued_sender", context=ros_context)
    try:
        publisher = sender.create_publisher(PlantState, TOPIC, STREAM_QOS)

        def subscribed() -> bool:
            recorder._discover()
            return publisher.get_subscription_count() >= 1

        assert wait_until(subscribed, SETUP_TIMEOUT_S), "the recorder did not subscribe"
        for seq in range(QUEUED):
            publisher.publish(PlantState(seq=seq))
            if seq % 1000 == 999:  # never more than the writer's history outstanding
                assert publisher.wait_for_all_acked(Duration(seconds=SETUP_TIMEOUT_S))
        assert publisher.wait_for_all_acked(Duration(seconds=SETUP_TIMEOUT_S))
        assert recorder.message_counts() == {TOPIC: 0}  # queued, none taken yet

        written = record_until(recorder, lambda: True)  # the stop came before any take
        recorder.close_bag()
    finally:
        sender.destroy_node()
        recorder.destroy_node()
    assert written == QUEUED
    seqs = [m.message.seq for m in BagReader(bag).messages([TOPIC])]
    assert seqs == list(range(QUEUED))


def test_a_qos_override_sets_the_subscription_and_a_bad_file_refuses_to_start(
        tmp_path, ros_context) -> None:
    overrides = tmp_path / "qos.yaml"
    overrides.write_text(f"{TOPIC}:\n  reliability: best_effort\n  depth: 7\n")
    recorder = BagRecorder(context=ros_context, parameter_overrides=[
        Parameter("bag.path", value=str(tmp_path / "bag")), Parameter("bag.topics", value=TOPIC),
        Parameter("bag.qos_overrides_path", value=str(overrides))])
    sender = rclpy.create_node("override_sender", context=ros_context)
    try:
        # reliable, which the recorder would follow without the override
        sender.create_publisher(PlantState, TOPIC, STREAM_QOS)

        def subscribed() -> bool:
            recorder._discover()
            return TOPIC in recorder._subscriptions_by_topic

        assert wait_until(subscribed, SETUP_TIMEOUT_S), "the recorder did not subscribe"
        qos = recorder._subscriptions_by_topic[TOPIC].qos_profile
        assert (qos.reliability, qos.depth) == (ReliabilityPolicy.BEST_EFFORT, 7)
        recorder.close_bag()
    finally:
        sender.destroy_node()
        recorder.destroy_node()
    overrides.write_text(f"{TOPIC}:\n  reliability: sometimes\n")
    with pytest.raises(ParameterError, match=r"bag\.qos_overrides_path.*reliability .sometimes."):
        BagRecorder(context=ros_context, parameter_overrides=[
            Parameter("bag.path", value=str(tmp_path / "bag2")),
            Parameter("bag.qos_overrides_path", value=str(overrides))])
