"""The wait-set loop with several nodes of one process (the component container's loop).

Each test makes its own rclpy context in ROS domain 224 (this module's), host-local; nothing is
timed: the checks are on what was delivered, in which order.
"""

from __future__ import annotations

import time

import pytest

rclpy = pytest.importorskip("rclpy")
from pdsr_common.qos import STREAM_QOS  # noqa: E402
from pdsr_common.rclpy_compat import WaitSetLoop  # noqa: E402
from pdsr_common.spinning import drain_nodes, spin_nodes_until_shutdown  # noqa: E402
from rclpy.node import Node  # noqa: E402
from std_msgs.msg import Int64  # noqa: E402

STEPS = 300
MATCH_TIMEOUT_S = 20.0


@pytest.fixture
def context(monkeypatch, ros_domain):
    monkeypatch.setenv("ROS_DOMAIN_ID", str(ros_domain))
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    context = rclpy.context.Context()
    rclpy.init(context=context, signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    yield context
    rclpy.shutdown(context=context)


class Stepper(Node):
    """Publishes ``state`` n and sends n + 1 when the ``command`` answering n arrives."""

    def __init__(self, context) -> None:
        super().__init__("stepper", context=context)
        self.exit_code = None
        self.answered: list[int] = []
        self._pub = self.create_publisher(Int64, "state", STREAM_QOS)
        self.create_subscription(Int64, "command", self._on_command, STREAM_QOS)
        self._started = False
        self.create_timer(0.01, self._start)

    def _start(self) -> None:
        if not self._started and self._pub.get_subscription_count() >= 2:
            self._started = True
            self._pub.publish(Int64(data=0))

    def _on_command(self, msg: Int64) -> None:
        self.answered.append(msg.data)
        if msg.data + 1 == STEPS:
            self.exit_code = 0
            return
        self._pub.publish(Int64(data=msg.data + 1))


class Answerer(Node):
    def __init__(self, context) -> None:
        super().__init__("answerer", context=context)
        self._pub = self.create_publisher(Int64, "command", STREAM_QOS)
        self.create_subscription(Int64, "state", lambda m: self._pub.publish(m), STREAM_QOS)


class Listener(Node):
    """Keeps every message of ``state`` and ``command`` it takes (a recorder)."""

    def __init__(self, context) -> None:
        super().__init__("listener", context=context)
        self.heard: dict[str, list[int]] = {"state": [], "command": []}
        for topic in self.heard:
            self.create_subscription(Int64, topic, lambda m, t=topic: self.heard[t].append(m.data),
                                     STREAM_QOS)


def wait_matched(nodes, context) -> None:
    """Until every subscription of the nodes is matched (the graph cache is asynchronous)."""
    deadline = time.monotonic() + MATCH_TIMEOUT_S
    while time.monotonic() < deadline:
        if all(sub.get_publisher_count() > 0 for node in nodes for sub in node.subscriptions
               if sub.topic_name in ("/state", "/command")):
            return
        time.sleep(0.05)
    raise AssertionError("subscriptions not matched")


@pytest.mark.parametrize("background", [False, True])
def test_three_nodes_on_one_loop_run_the_protocol_and_hear_everything(context,
                                                                      background) -> None:
    stepper, answerer, listener = Stepper(context), Answerer(context), Listener(context)
    nodes = [stepper, answerer, listener]
    wait_matched(nodes, context)
    spin_nodes_until_shutdown(nodes, done=lambda: stepper.exit_code is not None,
                              background=[listener] if background else [])
    # The listener may lag (background): what is queued for it is taken after the run ends.
    drain_nodes([answerer, listener])
    assert stepper.answered == list(range(STEPS))
    assert listener.heard == {"state": list(range(STEPS)), "command": list(range(STEPS))}
    for node in nodes:
        node.destroy_node()


def test_nodes_of_different_contexts_are_refused(context) -> None:
    other = rclpy.context.Context()
    rclpy.init(context=other, signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    try:
        first, second = Answerer(context), Listener(other)
        with pytest.raises(ValueError, match="share one context"):
            spin_nodes_until_shutdown([first, second])
        with pytest.raises(ValueError, match="no nodes"):
            spin_nodes_until_shutdown([])
        first.destroy_node()
        second.destroy_node()
    finally:
        rclpy.shutdown(context=other)


def test_queued_messages_are_handled_before_a_ready_timer(context) -> None:
    """A message and a due timer ready in the same round: the subscription goes first, also
    when the subscription belongs to a node listed after the timer's node."""
    events: list[str] = []
    timer_node = Node("timer_node", context=context)
    sub_node = Node("sub_node", context=context)
    pub = timer_node.create_publisher(Int64, "state", STREAM_QOS)
    sub_node.create_subscription(Int64, "state", lambda m: events.append(f"message {m.data}"),
                                 STREAM_QOS)
    wait_matched([sub_node], context)
    timer_node.create_timer(0.001, lambda: events.append("timer"))
    pub.publish(Int64(data=7))
    time.sleep(0.05)  # both ready before the round (no bound on how late: only the order)
    loop = WaitSetLoop([timer_node, sub_node])
    try:
        assert loop.round(0)
    finally:
        loop.close()
    assert events[:2] == ["message 7", "timer"]
    timer_node.destroy_node()
    sub_node.destroy_node()


class CatchingUp(Node):
    """A driver's view: publishes ``state`` and keeps the ``command`` answers it takes."""

    def __init__(self, context) -> None:
        super().__init__("catching_up", context=context)
        self.serve_pending = None  # the loop of several nodes fills it in (ServesPending)
        self.answers: list[int] = []
        self.pub = self.create_publisher(Int64, "state", STREAM_QOS)
        self.create_subscription(Int64, "command", lambda m: self.answers.append(m.data),
                                 STREAM_QOS)

    def attach_serve_pending(self, serve) -> None:
        self.serve_pending = serve


def test_serve_pending_lets_a_node_of_the_process_answer_between_two_steps(context) -> None:
    """What a realtime driver calls between catch-up steps: the answerer's callback and then
    the driver's own run in it, without the loop's wait (nothing timed: only who ran)."""
    driver, answerer = CatchingUp(context), Answerer(context)
    wait_matched([driver, answerer], context)
    alone = WaitSetLoop([driver])
    assert driver.serve_pending is None  # alone in its process: nothing to serve
    alone.close()
    loop = WaitSetLoop([driver, answerer])
    try:
        assert driver.serve_pending is not None
        for n in range(3):
            driver.pub.publish(Int64(data=n))
            deadline = time.monotonic() + MATCH_TIMEOUT_S
            while driver.answers[-1:] != [n] and time.monotonic() < deadline:
                driver.serve_pending()  # the state to the answerer, its command to the driver
            assert driver.answers == list(range(n + 1))
    finally:
        loop.close()
    assert driver.serve_pending is None  # not left pointing at a closed loop
    driver.destroy_node()
    answerer.destroy_node()
