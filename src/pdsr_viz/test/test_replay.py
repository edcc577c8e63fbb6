"""``pdsr_viz --bag``'s player (ROS-free): a written bag reaches a real WebSocket client byte
for byte, in order, with the scene."""

from __future__ import annotations

import threading

from foxglove_client import FoxgloveClient
from pdsr_bag.bag_io import BagReader, BagWriter, make_qos
from pdsr_common.cdr import PLANT_STATE
from pdsr_viz.replay import advertise_all, play, pose_decoder
from pdsr_viz.server import SCENE_TOPIC, VizServer

COUNT = 30
PERIOD_NS = 10_000_000


def sample(i: int) -> bytes:
    ns = i * PERIOD_NS
    return PLANT_STATE.pack(ns // 10**9, ns % 10**9, "", i, 0.01 * i, 0.0, 0.1, 0.0, 0.0,
                            0.02 * i, 0.0, 1.0 + 0.002 * i, 0.3, i - 1)


def write(path) -> list[bytes]:
    frames = [sample(i) for i in range(COUNT)]
    with BagWriter(path) as writer:
        connection = writer.add_topic("/plant_state", "pdsr_msgs/msg/PlantState", [make_qos()])
        for i, data in enumerate(frames):
            writer.write(connection, 10**18 + i * PERIOD_NS, data)
    return frames


def test_a_bag_reaches_the_client_in_order(tmp_path):
    frames = write(tmp_path / "bag")
    reader = BagReader(tmp_path / "bag")
    server = VizServer("127.0.0.1", 0, scene_rate_hz=1000.0, fallback_pose=pose_decoder(reader))
    client = None
    try:
        assert advertise_all(reader, server) == 1
        client = FoxgloveClient(f"ws://127.0.0.1:{server.port}")
        assert client.wait_for_topics({"/plant_state", SCENE_TOPIC}, 10)
        client.subscribe(["/plant_state"])
        client.receive(0.5)  # the subscription reaches the server
        player = threading.Thread(target=play, args=(reader, server), kwargs={"rate": 4.0})
        player.start()
        got = []
        while len(got) < COUNT:
            item = client.receive(10.0)
            assert item is not None, f"{len(got)} of {COUNT}"
            got.append(item)
        player.join(timeout=30)
        assert [data for _c, _t, data in got] == frames
        assert [t for _c, t, _d in got] == [10**18 + i * PERIOD_NS for i in range(COUNT)]
        assert server.scene_updates >= 1
    finally:
        if client is not None:
            client.close()
        server.stop()


def test_a_bag_of_the_older_plant_state_layout_still_places_the_robot(tmp_path):
    """PlantState before applied_state_seq (issue 20): not today's CDR layout, so the scene
    comes from the bag's own schema."""
    from pdsr_bag.bag_io import PROJECT_MSG_PACKAGES, find_msg_text
    from pdsr_viz.server import pose_from_plant_state
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    assert PROJECT_MSG_PACKAGES == ("pdsr_msgs",)
    text = find_msg_text("pdsr_msgs/msg/PlantState")
    store = get_typestore(Stores.ROS2_JAZZY)
    store.register(get_types_from_msg(text[:text.index("int64 applied_state_seq")],
                                      "pdsr_msgs/msg/PlantState"))
    cls = store.types["pdsr_msgs/msg/PlantState"]
    header = store.types["std_msgs/msg/Header"]
    stamp = store.types["builtin_interfaces/msg/Time"]
    data = bytes(store.serialize_cdr(cls(
        header=header(stamp=stamp(sec=0, nanosec=0), frame_id=""), seq=0, theta=0.25,
        theta_dot=0.0, alpha=0.125, alpha_dot=0.0, alpha_ddot=0.0, phi=0.5, phi_dot=0.0,
        x=1.5, applied_torque=0.0), "pdsr_msgs/msg/PlantState"))
    assert pose_from_plant_state(data) is None  # not today's layout
    with BagWriter(tmp_path / "old", typestore=store) as writer:
        connection = writer.add_topic("/plant_state", "pdsr_msgs/msg/PlantState", [make_qos()])
        writer.write(connection, 10**18, data)
    reader = BagReader(tmp_path / "old")
    server = VizServer("127.0.0.1", 0, fallback_pose=pose_decoder(reader))
    try:
        assert play(reader, server) == 1
        assert server.scene_updates == 1
    finally:
        server.stop()
    pose = pose_decoder(reader)(data)
    assert (pose.theta, pose.alpha, pose.phi, pose.x) == (0.25, 0.125, 0.5, 1.5)
