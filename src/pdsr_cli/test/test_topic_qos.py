"""The QoS of `ros2 topic echo/hz`: matched to the publishers, or the reliability asked for."""

from __future__ import annotations

from types import SimpleNamespace

import pytest

pytest.importorskip("rclpy")
from pdsr_cli.topic import _subscription_qos
from rclpy.qos import DurabilityPolicy, ReliabilityPolicy


class FakeNode:
    """Answers the graph query with publishers of the given reliabilities."""

    def __init__(self, *reliabilities: ReliabilityPolicy) -> None:
        self.infos = [SimpleNamespace(qos_profile=SimpleNamespace(
            reliability=r, durability=DurabilityPolicy.VOLATILE)) for r in reliabilities]

    def get_publishers_info_by_topic(self, _topic: str):
        return self.infos


RELIABLE, BEST_EFFORT = ReliabilityPolicy.RELIABLE, ReliabilityPolicy.BEST_EFFORT


def test_auto_is_reliable_only_when_every_publisher_is():
    assert _subscription_qos(FakeNode(RELIABLE), "/t").reliability == RELIABLE
    assert _subscription_qos(FakeNode(RELIABLE, BEST_EFFORT), "/t").reliability == BEST_EFFORT
    assert _subscription_qos(FakeNode(), "/t").reliability == BEST_EFFORT


def test_the_reliability_asked_for_wins():
    assert _subscription_qos(FakeNode(RELIABLE), "/t", "best_effort").reliability == BEST_EFFORT
    assert _subscription_qos(FakeNode(BEST_EFFORT), "/t", "reliable").reliability == RELIABLE
