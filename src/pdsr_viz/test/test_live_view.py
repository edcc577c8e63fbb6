"""pdsr_viz against a live graph: a test node publishes PlantState and TorqueCommand in the
test's domain, pdsr_viz relays them, a real WebSocket client checks the server info, the
advertised channels, subscribes and decodes what arrives with the advertised schema."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import pytest
from foxglove_client import FoxgloveClient, free_port
from pdsr_common.testing import executable_path
from plant_publisher import expected

TEST_DIR = Path(__file__).resolve().parent



pytestmark = pytest.mark.ros

SCENE = "/pdsr_viz/scene"
TOPICS = {"/plant_state", "/torque_command", SCENE, "/pdsr_viz/tf"}


def test_a_client_sees_the_graph_and_the_scene(ros_processes):
    publisher = ros_processes("publisher", [sys.executable, str(TEST_DIR / "plant_publisher.py"),
                                            "--rate", "100"])
    assert publisher.wait_for_output("plant_publisher: publishing", timeout=30), \
        publisher.output()
    port = free_port()
    viz = ros_processes("viz", [str(executable_path("pdsr_viz", "pdsr_viz")), "--port",
                                str(port), "--ros-args", "-p", "viz.discovery_period:=0.2"])
    assert viz.wait_for_output("relaying /torque_command", timeout=60), viz.output()
    assert viz.wait_for_output("relaying /plant_state", timeout=30), viz.output()
    client = FoxgloveClient(f"ws://127.0.0.1:{port}")
    try:
        assert client.wait_for_topics(TOPICS, timeout=30), sorted(
            c["topic"] for c in client.channels.values())
        assert client.server_info["name"] == "pdsr_viz"
        plant = client.channel_of("/plant_state")
        assert (plant["encoding"], plant["schemaEncoding"], plant["schemaName"]) == (
            "cdr", "ros2msg", "pdsr_msgs/msg/PlantState")
        client.subscribe(["/plant_state", "/torque_command", SCENE])
        from rclpy.serialization import deserialize_message
        from rosbags.typesys import Stores, get_types_from_msg, get_typestore

        from pdsr_msgs.msg import PlantState, TorqueCommand

        # The advertised schema decodes the bytes (rosbags, from the schema text alone).
        store = get_typestore(Stores.ROS2_JAZZY)
        store.register(get_types_from_msg(plant["schema"].split("=" * 80)[0],
                                          "pdsr_msgs/msg/PlantState"))
        got: dict[str, list[bytes]] = {"/plant_state": [], "/torque_command": [], SCENE: []}
        for _ in range(2000):
            item = client.receive(10.0)
            assert item is not None, viz.output()
            got[client.channels[item[0]]["topic"]].append(item[2])
            if min(len(v) for v in got.values()) >= 3 and len(got["/plant_state"]) >= 50:
                break
        states = [store.deserialize_cdr(data, "pdsr_msgs/msg/PlantState")
                  for data in got["/plant_state"]]
        for state in states:
            v = expected(int(state.seq))
            assert math.isclose(state.theta, v["theta"], abs_tol=1e-12)
            assert math.isclose(state.x, v["x"], abs_tol=1e-12)
        same = deserialize_message(got["/plant_state"][0], PlantState)
        assert same.seq == states[0].seq
        command = deserialize_message(got["/torque_command"][-1], TorqueCommand)
        assert math.isclose(command.torque, expected(int(command.state_seq))["torque"],
                            abs_tol=1e-12)
        seqs = [int(s.seq) for s in states]
        assert seqs == sorted(seqs)
        assert got[SCENE]
    finally:
        client.close()
    assert viz.stop() is not None


def test_a_remote_host_is_refused_in_one_line(ros_processes):
    viz = ros_processes("viz", [str(executable_path("pdsr_viz", "pdsr_viz")), "--host",
                                "0.0.0.0"])
    assert viz.wait(timeout=60) == 2
    refusals = [line for line in viz.output().splitlines() if "0.0.0.0" in line]
    assert len(refusals) == 1 and "--allow-remote" in refusals[0], viz.output()
