"""ros2 bag record -d/-e/--start-paused, play --start-offset/--playback-duration/--topics/
--remap/--loop and ros2 topic pub with real processes: what is recorded and what a subscriber
receives, counted by content. Starts DDS processes: run under the ROS lock. No timing is
asserted (the loops below only bound how long a broken run may hang)."""

from __future__ import annotations

import json
import time

import pytest
import yaml
from cli_testing import python_script, ros2, ros2_executable, ros2_param
from mcap.reader import make_reader
from pdsr_bag.bag_io import BagReader, BagWriter, make_qos, make_typestore
from pdsr_common.testing import RosProcess, claim_domain
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import Reader

_DOMAIN_LEASE = claim_domain()  # held (flock) for the life of the test process
DOMAIN_ID = _DOMAIN_LEASE.domain_id

pytestmark = pytest.mark.ros
STARTUP_TIMEOUT_S = 60.0
POLL_S = 0.2
SPLIT_FILES = 5
"""The recording with -d 1 is stopped once its metadata lists this many files (4 closed)."""
STRING = "std_msgs/msg/String"
STEP_NS = 100_000_000
COUNT = 20
PUB_KEEP_ALIVE_S = STARTUP_TIMEOUT_S


def metadata(bag) -> dict:
    return yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]


def plant_seqs(bag) -> list[int]:
    return [m.message.seq for m in BagReader(bag).messages(["/plant_state"])]


def poll(predicate, what: str, attempts: int = 600) -> None:
    for _ in range(attempts):
        if predicate():
            return
        time.sleep(POLL_S)
    raise AssertionError(f"gave up waiting for {what}")


def test_record_split_by_duration_reads_as_one_bag(tmp_path):
    bag = tmp_path / "split"
    publisher = RosProcess([*python_script("state_publisher.py"), "--rate", "50"], DOMAIN_ID,
                           tmp_path / "publisher.log")
    recorder = RosProcess([ros2_executable(), "bag", "record", "-a", "-d", "1", "-o", bag],
                          DOMAIN_ID, tmp_path / "recorder.log")
    try:
        assert recorder.wait_for_output("recording /plant_state", STARTUP_TIMEOUT_S), \
            recorder.output()

        def enough_files() -> bool:
            assert recorder.process.poll() is None, recorder.output()
            try:
                return len(metadata(bag)["relative_file_paths"]) >= SPLIT_FILES
            except (OSError, KeyError, TypeError, yaml.YAMLError):
                return False

        poll(enough_files, f"{SPLIT_FILES} files")
        assert recorder.interrupt() == 0, recorder.output()
    finally:
        recorder.stop()
        publisher.stop()
    info = metadata(bag)
    names = info["relative_file_paths"]
    assert len(names) >= SPLIT_FILES and names == [f"split_{k}.mcap" for k in range(len(names))]
    assert [f["path"] for f in info["files"]] == names
    per_file = []
    for name in names:
        with (bag / name).open("rb") as stream:  # each file alone, with its summary
            summary = make_reader(stream).get_summary()
        assert summary is not None and summary.statistics is not None
        with Reader(bag / name) as single:  # rosbags opens each file on its own
            per_file.append(single.message_count)
        assert per_file[-1] == summary.statistics.message_count
    assert per_file == [f["message_count"] for f in info["files"]]
    seqs = plant_seqs(bag)  # the set reads as one bag: no gap and no repeat at a boundary
    assert len(seqs) >= 150 and seqs == list(range(seqs[0], seqs[0] + len(seqs)))
    with AnyReader([bag]) as reader:
        assert reader.message_count == sum(per_file) == info["message_count"]
    out = ros2(DOMAIN_ID, "bag", "info", str(bag)).stdout
    assert all(name in out for name in names)
    assert f"Topic: /plant_state | Type: pdsr_msgs/msg/PlantState | Count: {len(seqs)} |" in out


def test_record_regex_start_paused_then_resume(tmp_path):
    """Paused, the recorder takes nothing although subscribed: every recorded seq comes after
    one that a watcher got while it was paused."""
    bag = tmp_path / "paused"
    publisher = RosProcess([*python_script("state_publisher.py"), "--rate", "50"], DOMAIN_ID,
                           tmp_path / "publisher.log")
    recorder = RosProcess([ros2_executable(), "bag", "record", "-e", "state|rosout",
                           "--exclude-regex", "rosout", "--start-paused", "-o", bag],
                          DOMAIN_ID, tmp_path / "recorder.log")
    try:
        assert recorder.wait_for_output("recording /plant_state", STARTUP_TIMEOUT_S), \
            recorder.output()
        echo = ros2(DOMAIN_ID, "topic", "echo", "/plant_state", "--once", "--timeout",
                    str(STARTUP_TIMEOUT_S), "--spin-time", str(STARTUP_TIMEOUT_S))
        seen_while_paused = yaml.safe_load(echo.stdout.partition("---\n")[0])["seq"]
        ros2_param(DOMAIN_ID, "set", "/bag_recorder", "bag.paused", "false",
                   "--spin-time", str(STARTUP_TIMEOUT_S))

        def recorded() -> bool:
            assert recorder.process.poll() is None, recorder.output()
            return (bag / "paused.mcap").exists() and len(plant_seqs(bag)) >= 10

        poll(recorded, "messages after the resume")
        assert recorder.interrupt() == 0, recorder.output()
    finally:
        recorder.stop()
        publisher.stop()
    assert "resumed recording" in recorder.output()
    seqs = plant_seqs(bag)
    assert seqs[0] > seen_while_paused and seqs == list(range(seqs[0], seqs[0] + len(seqs)))
    recorded = {t["topic_metadata"]["name"] for t in metadata(bag)["topics_with_message_count"]}
    assert recorded == {"/plant_state"}  # /rosout matched -e but is excluded


def string_bag(path, typestore=None):
    """/a message i ("a{i}") at i * 0.1 s, /b ("b{i}") 0.05 s later; both reliable."""
    ts = typestore or make_typestore()
    with BagWriter(path, ts) as writer:
        a = writer.add_topic("/a", STRING, [make_qos(depth=100)])
        b = writer.add_topic("/b", STRING, [make_qos(depth=100)])
        for i in range(COUNT):
            for connection, name, t in ((a, "a", i * STEP_NS), (b, "b", i * STEP_NS + 50_000_000)):
                data = ts.serialize_cdr(ts.types[STRING](data=f"{name}{i}"), STRING)
                writer.write(connection, 10**18 + t, bytes(data))
    return path


def received_while(tmp_path, topics: list[str], play_args: list[str], expect: int = 0,
                   name: str = "play") -> tuple[list, RosProcess]:
    """Start a subscriber on ``topics``, run ``ros2 bag play`` with ``play_args`` (waiting for
    it), and return what the subscriber took, with the player."""
    out = tmp_path / f"{name}.json"
    subscriber = RosProcess([*python_script("string_subscriber.py"), "--topics", *topics,
                             "--out", str(out), *(["--expect", str(expect)] if expect else [])],
                            DOMAIN_ID, tmp_path / f"{name}_subscriber.log")
    player = None
    try:
        assert subscriber.wait_for_output("string_subscriber: ready", STARTUP_TIMEOUT_S)
        player = RosProcess([ros2_executable(), "bag", "play", *play_args], DOMAIN_ID,
                            tmp_path / f"{name}_player.log")
        if expect:
            assert subscriber.wait(timeout=STARTUP_TIMEOUT_S) == 0, subscriber.output()
        else:
            assert player.wait(timeout=STARTUP_TIMEOUT_S) == 0, player.output()
            assert subscriber.interrupt() == 0, subscriber.output()
    finally:
        subscriber.stop()
        if player is not None and expect and player.process.poll() is None:
            player.exit_code = player.interrupt()  # Ctrl-C on a looping player
        if player is not None:
            player.stop()
    return json.loads(out.read_text()), player


def test_play_offset_duration_topics_remap(tmp_path):
    bag = string_bag(tmp_path / "strings")
    got, player = received_while(tmp_path, ["/a", "/b", "/c"], [
        str(bag), "--start-offset", "0.5", "--playback-duration", "0.5", "--remap", "/a:=/c",
        "--rate", "4", "--wait-for-subscribers", "1"])
    assert "bag_player: done" in player.output()
    # [0.5 s, 1.0 s] of the bag, both ends in: a5..a10 (now on /c) and b5..b9 (b10 is 1.05 s)
    assert [data for topic, data in got if topic == "/c"] == [f"a{i}" for i in range(5, 11)]
    assert [data for topic, data in got if topic == "/b"] == [f"b{i}" for i in range(5, 10)]
    assert not [data for topic, data in got if topic == "/a"]


def test_play_topics_loop_and_ctrl_c(tmp_path):
    bag = string_bag(tmp_path / "strings")
    got, player = received_while(tmp_path, ["/a", "/b"], [
        str(bag), "--topics", "/b", "--start-offset", "1.5", "--loop", "--rate", "4",
        "--wait-for-subscribers", "1"], expect=10, name="loop")
    assert got == [["/b", f"b{i}"] for i in range(15, 20)] * 2
    assert player.exit_code == 0
    err = player.output()
    assert "Traceback" not in err and "bag_player: interrupted" in err


def test_topic_pub_once_reaches_a_subscriber(tmp_path):
    out = tmp_path / "pub.json"
    subscriber = RosProcess([*python_script("string_subscriber.py"), "--topics", "/chatter",
                             "--out", str(out), "--expect", "1"], DOMAIN_ID,
                            tmp_path / "subscriber.log")
    try:
        assert subscriber.wait_for_output("string_subscriber: ready", STARTUP_TIMEOUT_S)
        # The subscriber is ready and the CLI waits for the match on its side, but the
        # subscriber's side of the match can come later on a loaded machine: the (reliable)
        # publisher stays alive to resend (the default 0.1 s lost it) until the subscriber has
        # the message, then Ctrl-C ends it (exit 0).
        pub = RosProcess([ros2_executable(), "topic", "pub", "--once", "--keep-alive",
                          str(PUB_KEEP_ALIVE_S), "/chatter", STRING, "{data: 'hello: world'}"],
                         DOMAIN_ID, tmp_path / "pub.log")
        try:
            assert subscriber.wait(timeout=STARTUP_TIMEOUT_S) == 0, subscriber.output()
            assert pub.interrupt() == 0, pub.output()
        finally:
            pub.stop()
    finally:
        subscriber.stop()
    assert json.loads(out.read_text()) == [["/chatter", "hello: world"]]
    assert "publishing #1: std_msgs.msg.String(data='hello: world')" in pub.output()
