"""bag_recorder against a publisher process: complete recording, SIGKILL, SIGTERM, overwrite."""

from __future__ import annotations

import signal
import subprocess
import time
from collections import Counter
from pathlib import Path

from mcap.exceptions import EndOfFile
from mcap.reader import NonSeekingReader, make_reader
from mcap_ros2.decoder import DecoderFactory
from pdsr_bag.bag_io import BagReader, make_typestore
from pdsr_bag_testing import executable, publisher_command
from pdsr_common.testing import ros_environment, wait_until
from rosbags.rosbag2 import Reader
from ruamel.yaml import YAML
from stream_publisher import expected_values

STREAM_TOPICS = {"/plant_state", "/torque_command", "/controller_state", "/slope_state", "/clock"}
RECORD_TIMEOUT_S = 60.0
"""Generous wait for the recorder to have written what it was sent (no time asserted)."""


def recorded_counts(bag: Path) -> Counter:
    """Messages per topic in the flushed part of a bag still being recorded (none yet: empty)."""
    try:
        return Counter(m.topic for m in BagReader(bag).messages(raw=True))
    except Exception:  # no file yet, or its first bytes not written
        return Counter()


def wait_recorded(bag: Path, expected: dict[str, int]) -> None:
    """Until the recorder has flushed ``expected`` messages per topic. A stop closes the bag
    with what the recorder has taken so far: a starved recorder may still be taking samples the
    publisher's writer had already seen acknowledged (a fixed sleep lost some on CI)."""
    assert wait_until(lambda: all(recorded_counts(bag)[t] >= n for t, n in expected.items()),
                      RECORD_TIMEOUT_S, interval=0.2), (expected, recorded_counts(bag))


def recorder_command(bag, *params: str) -> list[str]:
    command = [executable("bag_recorder"), "--ros-args", "-p", f"bag.path:={bag}"]
    for param in params:
        command += ["-p", param]
    return command


def check_values(topic: str, i: int, msg) -> None:
    v = expected_values(i)
    ns = round(i * 0.002 * 1e9)
    stamp = msg.clock if topic == "/clock" else msg.header.stamp
    assert (stamp.sec, stamp.nanosec) == (ns // 10**9, ns % 10**9), (topic, i)
    if topic == "/plant_state":
        assert (msg.seq, msg.theta, msg.theta_dot, msg.x) == (i, v["theta"], v["theta_dot"], v["x"])
        assert msg.header.frame_id == "plane"
    elif topic == "/torque_command":
        assert (msg.state_seq, msg.torque, msg.torque_unsaturated) == (
            i, v["torque"], 2 * v["torque"])
    elif topic == "/controller_state":
        assert (msg.state_seq, msg.reference, msg.controller) == (i, v["reference"], "tsmc")
        assert msg.error == v["theta"] - v["reference"]
    elif topic == "/slope_state":
        assert msg.alpha == v["alpha"]


def test_records_every_message_of_a_500_hz_stream(tmp_path, processes):
    count = 1500
    bag = tmp_path / "run"
    recorder = processes("recorder", recorder_command(bag, "bag.flush_period:=0.2"))
    publisher = processes("publisher", publisher_command("--count", str(count), "--rate", "500"))
    assert publisher.wait(timeout=40) == 0, publisher.output()
    wait_recorded(bag, dict.fromkeys(STREAM_TOPICS, count))
    recorder.send(signal.SIGINT)
    assert recorder.wait(timeout=15) == 0, recorder.output()
    assert "bag_recorder summary" in recorder.output()

    meta = YAML(typ="safe").load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["version"] == 9 and meta["storage_identifier"] == "mcap"
    assert meta["custom_data"]["pdsr_bag.complete"] == "true"
    assert meta["custom_data"]["pdsr_bag.lost_messages"] == "0"
    by_topic = {t["topic_metadata"]["name"]: t for t in meta["topics_with_message_count"]}
    assert STREAM_TOPICS <= set(by_topic)
    for topic in STREAM_TOPICS:
        assert by_topic[topic]["message_count"] == count, topic
        offered = by_topic[topic]["topic_metadata"]["offered_qos_profiles"]
        # DDS discovery carries reliability and durability, not the history depth (rosbag2 also
        # stores depth 0 for discovered publishers).
        assert offered[0]["reliability"] == "reliable", topic
        assert offered[0]["durability"] == "volatile", topic

    # rosbags, with the types registered from pdsr_msgs
    ts = make_typestore()
    per_topic: dict[str, list] = {}
    with Reader(bag) as reader:
        for connection, _t, raw in reader.messages():
            per_topic.setdefault(connection.topic, []).append(
                ts.deserialize_cdr(raw, connection.msgtype))
    for topic in STREAM_TOPICS:
        assert len(per_topic[topic]) == count, topic
        for i, msg in enumerate(per_topic[topic]):
            check_values(topic, i, msg)

    # mcap + mcap-ros2-support, decoding with the schemas stored in the file
    decoded: dict[str, list] = {}
    with (bag / "run.mcap").open("rb") as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        for _s, channel, _m, msg in reader.iter_decoded_messages():
            decoded.setdefault(channel.topic, []).append(msg)
    for topic in STREAM_TOPICS:
        assert len(decoded[topic]) == count, topic
        for i, msg in enumerate(decoded[topic]):
            check_values(topic, i, msg)


def test_sigkill_keeps_what_was_flushed(tmp_path, processes):
    rate = 500
    bag = tmp_path / "killed"
    recorder = processes("recorder", recorder_command(bag, "bag.flush_period:=0.5"))
    publisher = processes("publisher", publisher_command("--forever", "--rate", str(rate)))
    assert publisher.wait_for_output("stream_publisher: publishing", timeout=30), publisher.output()
    started = time.monotonic()
    # Killed once the bag on disk holds some flushed chunks (waited for: a starved recorder
    # lags its publisher, so a wall-clock bound on what it lost would judge the load).
    wait_recorded(bag, {"/plant_state": 3 * rate})
    flushed_before_kill = recorded_counts(bag)["/plant_state"]
    recorder.send(signal.SIGKILL)
    published_at_kill = (time.monotonic() - started) * rate  # an upper bound
    assert recorder.wait(timeout=5) == -signal.SIGKILL
    publisher.stop()

    reader = BagReader(bag)
    seqs = [m.message.seq for m in reader.messages(["/plant_state"])]
    print(f"\nrecorder SIGKILL: {len(seqs)} plant states in the bag of at most "
          f"{published_at_kill:.0f} published ({flushed_before_kill} flushed just before)")
    assert reader.truncated
    assert seqs == list(range(len(seqs)))  # nothing lost in the middle
    assert len(seqs) >= flushed_before_kill  # nothing flushed is lost by the kill

    with (bag / "killed.mcap").open("rb") as stream:
        mcap_seqs = []
        try:
            for _s, channel, message in NonSeekingReader(
                stream, decoder_factories=[DecoderFactory()]
            ).iter_messages(log_time_order=False):
                if channel.topic == "/plant_state":
                    mcap_seqs.append(message.sequence)
        except EndOfFile:
            pass
    # mcap's reader stops at a chunk the kill cut short; ours also reads its complete records
    assert len(mcap_seqs) == len(seqs) - reader.cut_chunk_messages


def test_sigterm_closes_the_bag(tmp_path, processes):
    bag = tmp_path / "term"
    recorder = processes("recorder", recorder_command(bag, "bag.topics:=plant_state,/clock"))
    publisher = processes("publisher", publisher_command(
        "--count", "300", "--rate", "500", "--wait-topics", "plant_state,/clock"))
    assert publisher.wait(timeout=30) == 0
    wait_recorded(bag, {"/plant_state": 300, "/clock": 300})
    recorder.send(signal.SIGTERM)
    assert recorder.wait(timeout=15) == 0, recorder.output()
    with Reader(bag) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
    assert counts == {"/plant_state": 300, "/clock": 300}


def test_refuses_to_overwrite_an_existing_bag(tmp_path, ros_domain):
    bag = tmp_path / "exists"
    bag.mkdir()
    (bag / "keep.txt").write_text("precious")
    result = subprocess.run(recorder_command(bag), env=ros_environment(ros_domain),
                            capture_output=True, text=True, timeout=30)
    assert result.returncode == 1
    errors = [line for line in result.stderr.splitlines() if "error" in line]
    assert len(errors) == 1 and "exists already" in errors[0], result.stderr
    assert "Traceback" not in result.stderr
    assert (bag / "keep.txt").read_text() == "precious"
