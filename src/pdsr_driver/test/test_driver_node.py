"""The node base in one process: the example driver of docs/driver-contract.md, publisher GIDs
taken through rcl, and the one-commander lock naming nodes from the graph.

Joins a DDS domain claimed from the test harness (host-local; marked ``ros``). No timing
assertion: waits are generous bounds on conditions.
"""

from __future__ import annotations

import os
import time

import pytest

rclpy = pytest.importorskip("rclpy")
from pdsr_common.qos import STREAM_QOS  # noqa: E402
from pdsr_common.rclpy_compat import WaitSetLoop, check_gid_taker, gid_taker  # noqa: E402
from pdsr_driver.example_driver import RIG_INERTIA, ExampleDriver  # noqa: E402

from pdsr_common import rclpy_compat  # noqa: E402
from pdsr_msgs.msg import TorqueCommand  # noqa: E402

WAIT_S = 20.0


@pytest.fixture
def context(ros_domain):
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=ros_domain, args=[
        "--ros-args", "-p", "mode:=realtime", "-p", "control_rate_hz:=50.0",
        "-p", "min_subscribers:=0"])
    try:
        yield ctx
    finally:
        rclpy.try_shutdown(context=ctx)


def make_driver(ctx) -> ExampleDriver:
    # DriverNode creates its node in the default context; build it inside ``ctx`` instead.
    original = rclpy.node.Node.__init__

    def init(self, name, **kwargs):
        original(self, name, context=ctx, **kwargs)

    rclpy.node.Node.__init__ = init
    try:
        return ExampleDriver()
    finally:
        rclpy.node.Node.__init__ = original


def test_example_driver_applies_the_commanded_torque_to_its_rig(context):
    driver = make_driver(context)
    try:
        assert driver.driver_config.mode == "realtime" and driver.rate == 50.0
        assert driver.get_parameter("plant.max_command_age").value == 125
        assert driver.publisher_identity  # rcl_take reached through ctypes in these wheels
        # Two periods of 0.5 N m on I = 0.01 kg m^2 at Ts = 0.02 s (explicit Euler):
        # theta_dot = 0.5 / 0.01 * 0.02 = 1.0 rad/s after one, theta = 1.0 * 0.02 after two.
        driver.apply_torque(0.5, 0)
        assert driver.read_state(1).theta_dot == pytest.approx(0.5 / RIG_INERTIA * 0.02)
        driver.apply_torque(0.5, 1)
        sample = driver.read_state(2)
        assert sample.theta == pytest.approx(1.0 * 0.02) and sample.theta_dot == pytest.approx(2.0)
    finally:
        driver.destroy_node()


def test_gid_take_and_one_commander_lock_in_process(context):
    driver = make_driver(context)
    commanders = [rclpy.create_node(name, context=context) for name in ("cmd_a", "cmd_b")]
    try:
        sub = driver._command_sub
        assert driver.custom_take(sub) is not None and gid_taker(sub) is not None
        pubs = [node.create_publisher(TorqueCommand, "torque_command", STREAM_QOS)
                for node in commanders]
        loop = WaitSetLoop([driver])
        deadline = time.monotonic() + WAIT_S
        # cmd_a alone until it holds the lock, then both.
        while driver.core.lock.commander is None and time.monotonic() < deadline:
            pubs[0].publish(TorqueCommand(torque=0.25, state_seq=driver.n))
            loop.round(int(0.02e9))
        assert driver.core.lock.commander is not None
        assert driver.core.lock.commander.node == "/cmd_a"
        a_gid = driver.core.lock.commander.gid
        assert a_gid in {bytes(i.endpoint_gid) for i in
                         driver.get_publishers_info_by_topic("/torque_command")
                         if i.node_name == "cmd_a"}
        while driver.core.lock.foreign_commands < 5 and time.monotonic() < deadline:
            pubs[0].publish(TorqueCommand(torque=0.25, state_seq=driver.n))
            pubs[1].publish(TorqueCommand(torque=-0.75, state_seq=driver.n))
            loop.round(int(0.02e9))
        lock = driver.core.lock
        assert lock.foreign_commands >= 5 and set(lock.foreign_nodes) == {"/cmd_b"}
        assert lock.commander.gid == a_gid
        assert driver.core.held is not None and driver.core.held.torque == 0.25
        loop.close()
    finally:
        for node in commanders:
            node.destroy_node()
        driver.destroy_node()


def test_gid_taker_refuses_a_subscription_that_is_not_raw(context):
    node = rclpy.create_node("gid_taker_not_raw", context=context)
    try:
        sub = node.create_subscription(TorqueCommand, "torque_command", lambda _m: None,
                                       STREAM_QOS)
        with pytest.raises(ValueError, match="raw=True"):
            gid_taker(sub)
    finally:
        node.destroy_node()


def _corrupting(make, corrupt):
    """A take factory like ``make`` whose takes pass their result through ``corrupt``."""
    def factory(subscription, functions):
        take = make(subscription, functions)

        def corrupted(msg_type=None, raw=True):
            taken = take(msg_type, raw)
            return None if taken is None else corrupt(*taken)

        corrupted.canary_intact = take.canary_intact
        return corrupted
    return factory


def test_gid_self_check_passes_here_and_catches_a_wrong_gid_or_wrong_bytes(context, monkeypatch):
    node = rclpy.create_node("gid_self_check", context=context)
    try:
        # The tested wheels: the GID read matches the graph (the driver relies on this).
        assert check_gid_taker(node, TorqueCommand) is None
        make = rclpy_compat._make_gid_take
        # A layout that read the GID one byte off: the graph's endpoint GID does not match.
        monkeypatch.setattr(rclpy_compat, "_make_gid_take", _corrupting(
            make, lambda data, info: (data, {**info, "publisher_gid":
                                             info["publisher_gid"][1:] + b"\0"})))
        assert "endpoint GID" in check_gid_taker(node, TorqueCommand)
        # A buffer length read from the wrong field: the bytes differ from rclpy's serializer.
        monkeypatch.setattr(rclpy_compat, "_make_gid_take", _corrupting(
            make, lambda data, info: (data[:-1], info)))
        assert "serialized bytes" in check_gid_taker(node, TorqueCommand)
        # Nothing is left on the node by the check (the graph may drop an endpoint late).
        deadline = time.monotonic() + WAIT_S
        while time.monotonic() < deadline and [
                t for t, _ in node.get_topic_names_and_types() if "_pdsr_gid_check" in t]:
            time.sleep(0.05)
        assert not [t for t, _ in node.get_topic_names_and_types() if "_pdsr_gid_check" in t]
    finally:
        node.destroy_node()


def test_a_named_commander_without_publisher_gids_is_refused_in_one_line(ros_domain, monkeypatch):
    """Where the version gate is off there are no GIDs: ``plant.commander`` cannot hold."""
    from pdsr_common.ros_parameters import ParameterError

    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=ros_domain, args=[
        "--ros-args", "-p", "mode:=realtime", "-p", "plant.commander:=/tsmc_node"])
    monkeypatch.setattr(rclpy_compat, "GATE", rclpy_compat.VersionGate(
        "7.2.0", rclpy_compat.TESTED_RMW, "2.14.5"))
    try:
        with pytest.raises(ParameterError, match=r"^parameter 'plant.commander' = '/tsmc_node' "
                                                 r"needs publisher GIDs.*ros-rclpy 7\.2\.0"):
            make_driver(ctx)
    finally:
        rclpy.try_shutdown(context=ctx)
