"""The viewer's server without ROS: the host check, the throttle, the schemas, and a real
WebSocket client receiving relayed CDR bytes and the scene."""

from __future__ import annotations

import math

import pytest
from foxglove_client import FoxgloveClient
from pdsr_common.cdr import PLANT_STATE
from pdsr_viz.server import (
    SCENE_TOPIC,
    TRANSFORMS_TOPIC,
    HostRefusedError,
    SceneThrottle,
    VizServer,
    check_host,
    is_loopback,
    pose_from_plant_state,
    ros2msg_schema,
)


@pytest.mark.parametrize("host", ["127.0.0.1", "127.0.0.2", "::1", "localhost", "LOCALHOST"])
def test_loopback_addresses_are_accepted(host):
    assert is_loopback(host)
    assert check_host(host, allow_remote=False) == host


@pytest.mark.parametrize("host", ["0.0.0.0", "192.168.1.10", "::", "example.org"])
def test_other_addresses_are_refused_without_the_switch(host):
    with pytest.raises(HostRefusedError) as refused:
        check_host(host, allow_remote=False)
    message = str(refused.value)
    assert "\n" not in message and host in message and "--allow-remote" in message
    assert check_host(host, allow_remote=True) == host


def test_server_refuses_a_remote_host_before_binding():
    with pytest.raises(HostRefusedError):
        VizServer("0.0.0.0", 0)


def test_throttle_lets_one_update_through_per_period():
    now = [0.0]
    throttle = SceneThrottle(10.0, clock=lambda: now[0])
    passed = []
    for step in range(100):  # 1 s at 100 Hz
        now[0] = step * 0.01
        passed.append(throttle.due())
    assert sum(passed) == 10
    assert passed[0]


def plant_state_bytes(seq: int, theta: float, alpha: float, phi: float, x: float) -> bytes:
    return PLANT_STATE.pack(seq // 100, 0, "", seq, theta, 0.0, alpha, 0.0, 0.0, phi, 0.0, x,
                            0.25, seq - 1)


def test_pose_from_plant_state_and_garbage():
    pose = pose_from_plant_state(plant_state_bytes(7, 0.1, 0.2, 0.3, 1.5))
    assert (pose.theta, pose.alpha, pose.phi, pose.x) == (0.1, 0.2, 0.3, 1.5)
    assert pose_from_plant_state(b"\x00\x01\x00\x00\x01") is None


def test_schema_is_the_msg_file_with_its_dependencies():
    from pdsr_bag.bag_io import find_msg_text, make_typestore

    text = ros2msg_schema("pdsr_msgs/PlantState", make_typestore())
    assert "float64 theta" in text and "int64 applied_state_seq" in text
    assert "MSG: std_msgs/Header" in text and "MSG: builtin_interfaces/Time" in text
    assert find_msg_text("pdsr_msgs/msg/PlantState").split("\n")[0].split("#")[0].strip() in text
    assert ros2msg_schema("no_such_pkg/msg/Nothing", make_typestore()) is None


def test_a_client_receives_the_relayed_bytes_and_the_scene():
    from pdsr_bag.bag_io import make_typestore

    typestore = make_typestore()
    server = VizServer("127.0.0.1", 0, scene_rate_hz=1000.0)
    client = None
    try:
        server.add_topic("/plant_state", "pdsr_msgs/msg/PlantState",
                         ros2msg_schema("pdsr_msgs/msg/PlantState", typestore))
        client = FoxgloveClient(f"ws://127.0.0.1:{server.port}")
        assert client.wait_for_topics({"/plant_state", SCENE_TOPIC, TRANSFORMS_TOPIC}, 10)
        assert client.server_info is not None and client.server_info["name"] == "pdsr_viz"
        channel = client.channel_of("/plant_state")
        assert (channel["encoding"], channel["schemaEncoding"]) == ("cdr", "ros2msg")
        assert channel["schemaName"] == "pdsr_msgs/msg/PlantState"
        client.subscribe(["/plant_state", SCENE_TOPIC])
        client.receive(0.5)  # let the subscription settle (frames before it are not sent)
        frames = [plant_state_bytes(k, 0.01 * k, 0.1, 0.2, 1.0) for k in range(20)]
        got: dict[str, list[bytes]] = {"/plant_state": [], SCENE_TOPIC: []}
        for data in frames:
            server.relay("/plant_state", data)
        assert server.render_latest()  # the scene of the newest frame
        for _ in range(200):
            item = client.receive(5.0)
            if item is None:
                break
            got[client.channels[item[0]]["topic"]].append(item[2])
            if len(got["/plant_state"]) == len(frames):
                break
        assert got["/plant_state"] == frames  # passed through byte for byte
        # decoded with the advertised schema (rosbags, independent of pdsr_common.cdr)
        from rosbags.typesys import Stores, get_types_from_msg, get_typestore

        store = get_typestore(Stores.ROS2_JAZZY)
        own = channel["schema"].split("=" * 80)[0]
        store.register(get_types_from_msg(own, "pdsr_msgs/msg/PlantState"))
        decoded = store.deserialize_cdr(got["/plant_state"][5], "pdsr_msgs/msg/PlantState")
        assert decoded.seq == 5 and math.isclose(decoded.theta, 0.05)
        assert server.scene_updates >= 1
    finally:
        if client is not None:
            client.close()
        server.stop()


def _recording_builder(server: VizServer) -> list:
    """The poses the server draws (its scene builder wrapped)."""
    drawn = []
    build = server._builder.messages

    def messages(pose, stamp):
        drawn.append(pose)
        return build(pose, stamp)

    server._builder.messages = messages
    return drawn


def test_the_scene_is_drawn_once_per_frame_from_the_newest_state():
    from pdsr_bag.bag_io import make_typestore

    server = VizServer("127.0.0.1", 0)
    try:
        server.add_topic("/plant_state", "pdsr_msgs/msg/PlantState",
                         ros2msg_schema("pdsr_msgs/msg/PlantState", make_typestore()))
        drawn = _recording_builder(server)
        for k in range(1000):  # a backlog of 1000 states between two frames
            server.relay("/plant_state", plant_state_bytes(k, 0.001 * k, 0.1, 0.2, 1.0))
        assert server.counts["/plant_state"] == 1000  # every state relayed
        assert drawn == [] and server.scene_updates == 0  # no scene work per message
        assert server.render_latest()
        assert [pose.theta for pose in drawn] == [0.999]  # one frame, the newest state
        assert not server.render_latest()  # nothing new: no frame
        server.relay("/plant_state", plant_state_bytes(1000, 2.5, 0.1, 0.2, 1.0))
        assert server.render_latest() and drawn[-1].theta == 2.5
        assert server.scene_updates == 2
    finally:
        server.stop()


def test_render_due_draws_the_newest_state_at_most_once_per_period():
    from pdsr_bag.bag_io import make_typestore

    now = [0.0]
    server = VizServer("127.0.0.1", 0)
    try:
        server.add_topic("/plant_state", "pdsr_msgs/msg/PlantState",
                         ros2msg_schema("pdsr_msgs/msg/PlantState", make_typestore()))
        server._throttle = SceneThrottle(8.0, clock=lambda: now[0])
        drawn = _recording_builder(server)
        for step in range(96):  # 1.5 s of states at 64 Hz (exact binary times), frames at 8 Hz
            now[0] = step / 64
            server.relay("/plant_state", plant_state_bytes(step, float(step), 0.1, 0.2, 1.0))
            server.render_due()
        assert [pose.theta for pose in drawn] == [float(step) for step in range(0, 96, 8)]
    finally:
        server.stop()
