"""Every pdsr_msgs message goes out of this process and comes back from another one intact."""

from __future__ import annotations

import sys
import time

import pytest
import rclpy
from builtin_interfaces.msg import Time
from pdsr_common.qos import STREAM_QOS
from pdsr_common.testing import RosProcess
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node

from pdsr_msgs.msg import ControllerState, PlantState, SlopeState, TorqueCommand

ROUND_TRIP_TIMEOUT_S = 20.0

# A second process that subscribes to echo_in/<Type> and republishes each message unchanged on
# echo_out/<Type>: the message crosses the process boundary both ways.
ECHO_NODE = """
import sys
from rclpy.node import Node
from pdsr_msgs.msg import ControllerState, PlantState, SlopeState, TorqueCommand
from pdsr_common.node_main import run_node
from pdsr_common.qos import STREAM_QOS


def make_node():
    node = Node("echo")
    for msg_type in (PlantState, SlopeState, TorqueCommand, ControllerState):
        name = msg_type.__name__
        publisher = node.create_publisher(msg_type, "echo_out/" + name, STREAM_QOS)
        node.create_subscription(msg_type, "echo_in/" + name,
                                 lambda msg, p=publisher: p.publish(msg), STREAM_QOS)
    return node


sys.exit(run_node(make_node, "echo", []))
"""


def _stamp(seconds: int, nanoseconds: int) -> Time:
    return Time(sec=seconds, nanosec=nanoseconds)


def _sample_messages() -> list:
    plant = PlantState(
        seq=2**40 + 7,
        theta=-0.123456789,
        theta_dot=1e-300,
        alpha=0.39269908169872414,
        alpha_dot=-0.02,
        alpha_ddot=3.5e-4,
        phi=-12.5,
        phi_dot=0.75,
        x=-0.25,
        applied_torque=1.5,
        applied_state_seq=2**40 + 5,
    )
    plant.header.stamp = _stamp(80, 999_999_999)
    plant.header.frame_id = "plane"
    slope = SlopeState(alpha=0.6544984694978736, alpha_dot=0.0206, alpha_ddot=-1.6e-4)
    slope.header.stamp = _stamp(1, 1)
    command = TorqueCommand(state_seq=123456, torque=-1.0, torque_unsaturated=-37.25)
    command.header.stamp = _stamp(2, 500_000_000)
    controller = ControllerState(
        state_seq=99,
        controller="tsmc",
        equilibrium=0.11,
        reference=0.1,
        reference_dot=-0.2,
        reference_ddot=0.3,
        error=-0.4,
        error_dot=0.5,
        s1=-0.6,
        s2=0.7,
        observer_z=-0.8,
        observer_s=0.9,
        disturbance_estimate=-5.5,
        drift=-12.0,
        input_gain=33.0,
        virtual_control=4.25,
        observer_reset=True,
        sample_period=0.004,
        disturbance_prediction=-2.75,
        disturbance_prediction_valid=True,
        compensated_delay=3,
        measured_delay=-1,
    )
    controller.header.stamp = _stamp(3, 3)
    return [plant, slope, command, controller]


def test_every_message_round_trips_between_processes(tmp_path, ros_domain) -> None:
    messages = _sample_messages()
    received: dict[str, object] = {}
    context = Context()
    rclpy.init(context=context, domain_id=ros_domain)
    node = Node("echo_client", context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    publishers = {}
    for message in messages:
        name = type(message).__name__
        publishers[name] = node.create_publisher(type(message), "echo_in/" + name, STREAM_QOS)
        node.create_subscription(
            type(message),
            "echo_out/" + name,
            lambda msg, key=name: received.setdefault(key, msg),
            STREAM_QOS,
        )
    try:
        with RosProcess(
            [sys.executable, "-c", ECHO_NODE], ros_domain, tmp_path / "echo.log"
        ) as echo:
            deadline = time.monotonic() + ROUND_TRIP_TIMEOUT_S
            while len(received) < len(messages) and time.monotonic() < deadline:
                assert echo.process.poll() is None, f"echo process died:\n{echo.output()}"
                for message in messages:
                    name = type(message).__name__
                    if name not in received and publishers[name].get_subscription_count():
                        publishers[name].publish(message)
                executor.spin_once(timeout_sec=0.1)
            missing = sorted({type(m).__name__ for m in messages} - set(received))
            assert not missing, f"no round trip for {missing}:\n{echo.output()}"
            code = echo.interrupt()
            assert code == 0, f"echo process exited {code} at Ctrl-C:\n{echo.output()}"
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.shutdown(context=context)
    for message in messages:
        assert received[type(message).__name__] == message


@pytest.mark.parametrize("message", _sample_messages(), ids=lambda m: type(m).__name__)
def test_message_fields_match_the_contract(message) -> None:
    """Field names are a contract for the tools and outside users: guard them."""
    contract = {
        "PlantState": [
            "header",
            "seq",
            "theta",
            "theta_dot",
            "alpha",
            "alpha_dot",
            "alpha_ddot",
            "phi",
            "phi_dot",
            "x",
            "applied_torque",
            "applied_state_seq",
        ],
        "SlopeState": ["header", "alpha", "alpha_dot", "alpha_ddot"],
        "TorqueCommand": ["header", "state_seq", "torque", "torque_unsaturated"],
        "ControllerState": [
            "header",
            "state_seq",
            "controller",
            "equilibrium",
            "reference",
            "reference_dot",
            "reference_ddot",
            "error",
            "error_dot",
            "s1",
            "s2",
            "observer_z",
            "observer_s",
            "disturbance_estimate",
            "drift",
            "input_gain",
            "virtual_control",
            "observer_reset",
            "sample_period",
            "disturbance_prediction",
            "disturbance_prediction_valid",
            "compensated_delay",
            "measured_delay",
        ],
    }
    assert list(message.get_fields_and_field_types()) == contract[type(message).__name__]
