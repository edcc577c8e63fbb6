"""``ros2 bag record | info | reindex | play`` with the real recorder: record a running
publisher, SIGKILL the recorder, reindex, and check that nothing flushed was lost. Starts DDS
processes: run under the ROS lock. No timing is asserted."""

from __future__ import annotations

import signal
import time

import pytest
import yaml
from cli_testing import python_script, ros2, ros2_executable
from mcap.reader import make_reader
from pdsr_bag.bag_io import BagReader
from pdsr_common.testing import RosProcess, claim_domain
from rosbags.rosbag2 import Reader
from state_publisher import THETA_STEP

_DOMAIN_LEASE = claim_domain()  # held (flock) for the life of the test process
DOMAIN_ID = _DOMAIN_LEASE.domain_id

pytestmark = pytest.mark.ros  # starts nodes and ros2 commands
STARTUP_TIMEOUT_S = 60.0
MESSAGES_BEFORE_KILL = 60
"""The recorder is killed once the bag on disk holds at least this many plant states."""


def flushed_seqs(bag) -> list[int]:
    reader = BagReader(bag)  # streaming read: works without footer
    return [m.message.seq for m in reader.messages(["/plant_state"])]


def test_record_kill_reindex_info_play(tmp_path):
    bag = tmp_path / "bag"
    publisher = RosProcess([*python_script("state_publisher.py"), "--rate", "50"], DOMAIN_ID,
                     tmp_path / "publisher.log")
    recorder = RosProcess([ros2_executable(), "bag", "record", "/plant_state", "-o", bag,
                     "--storage-preset-profile", "zstd_fast"], DOMAIN_ID,
                    tmp_path / "recorder.log")
    try:
        assert recorder.wait_for_output("recording /plant_state", STARTUP_TIMEOUT_S), \
            recorder.output()
        seqs: list[int] = []
        for _ in range(600):  # until enough chunks are flushed (0.5 s each); no time asserted
            mcap = bag / "bag.mcap"
            if mcap.exists() and mcap.stat().st_size > 0:
                seqs = flushed_seqs(bag)
                if len(seqs) >= MESSAGES_BEFORE_KILL:
                    break
            assert recorder.process.poll() is None, recorder.output()
            time.sleep(0.1)
        recorder.send(signal.SIGKILL)
        recorder.process.wait(timeout=30)
    finally:
        recorder.stop()
        publisher.stop()

    before = flushed_seqs(bag)
    assert len(before) >= MESSAGES_BEFORE_KILL
    assert before == list(range(before[0], before[0] + len(before)))  # consecutive seq
    info = ros2(DOMAIN_ID, "bag", "info", str(bag)).stdout
    assert "Status:            not closed" in info

    recorded = (bag / "bag.mcap").read_bytes()
    out = ros2(DOMAIN_ID, "bag", "reindex", str(bag)).stdout
    assert f"reindexed {len(before)} messages" in out and "chunk compression zstd" in out
    assert (bag / "bag.mcap").read_bytes() == recorded  # the repair is written beside it
    assert flushed_seqs(bag) == before  # nothing lost, nothing added
    with (bag / "bag.reindexed.mcap").open("rb") as stream:
        indexed = [m for _s, _c, m in make_reader(stream).iter_messages(topics=["/plant_state"])]
    assert len(indexed) == len(before)
    with Reader(bag) as rosbag:
        plant = [c for c in rosbag.connections if c.topic == "/plant_state"]
        assert sum(1 for _ in rosbag.messages(connections=plant)) == len(before)
    metadata = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    counts = {t["topic_metadata"]["name"]: t["message_count"]
              for t in metadata["topics_with_message_count"]}
    assert counts["/plant_state"] == len(before) and metadata["ros_distro"] == "jazzy"
    info = ros2(DOMAIN_ID, "bag", "info", str(bag)).stdout
    assert "not closed" not in info
    assert f"Topic: /plant_state | Type: pdsr_msgs/msg/PlantState | Count: {len(before)} |" in info

    # Replay the repaired bag and hear one of its messages.
    player = RosProcess([ros2_executable(), "bag", "play", bag, "--loop"], DOMAIN_ID,
                  tmp_path / "player.log")
    try:
        echo = ros2(DOMAIN_ID, "topic", "echo", "/plant_state", "--once", "--timeout",
                    str(STARTUP_TIMEOUT_S), "--spin-time", str(STARTUP_TIMEOUT_S))
    finally:
        player.stop()
    message = yaml.safe_load(echo.stdout.partition("---\n")[0])
    assert message["seq"] in set(before)
    assert message["theta"] == THETA_STEP * message["seq"]
