"""bag_player replays a bag into a fresh subscriber: every message, in order, on time."""

from __future__ import annotations

import json
import signal
import sys
import time

from pdsr_bag_testing import TEST_DIR, executable
from test_bag_io import write_bag

EXIT_TIMEOUT_S = 60.0
"""Generous bound for a player or subscriber to finish (a starved one takes longer; no timing
is asserted but the replay's lower bound)."""


def test_replay_into_a_fresh_subscriber(tmp_path, processes):
    count = 400  # 2 topics, 10 ms apart: 4 s of recording, replayed at --rate 2
    bag = tmp_path / "bag"
    # Reliable and as deep as the replay: a sample published before the subscriber has matched
    # the player's writer is repaired from the writer's history, not lost, however loaded the
    # machine (the player waits for the acknowledgements before it exits).
    write_bag(bag, count=count, command_reliable=True, command_depth=count)
    received_path = tmp_path / "received.json"
    subscriber = processes("subscriber", [
        sys.executable, str(TEST_DIR / "stream_subscriber.py"), "--expect", str(2 * count),
        "--out", str(received_path)])
    assert subscriber.wait_for_output("stream_subscriber: ready", timeout=20)
    player = processes("player", [executable("bag_player"), str(bag), "--rate", "2",
                                  "--wait-for-subscribers", "1"])
    assert player.wait_for_output("replaying", timeout=20), player.output()
    started = time.monotonic()
    assert player.wait(timeout=EXIT_TIMEOUT_S) == 0, player.output()
    elapsed = time.monotonic() - started
    assert subscriber.wait(timeout=EXIT_TIMEOUT_S) == 0, subscriber.output()
    received = json.loads(received_path.read_text())
    plants = [(seq, value) for topic, seq, value in received if topic == "/plant_state"]
    commands = [(seq, value) for topic, seq, value in received if topic == "/torque_command"]
    assert plants == [(i, 2.0 + i) for i in range(count)]
    assert commands == [(i, 1.0 - i) for i in range(count)]
    # recorded timing: 3.99 s of bag at rate 2 is 2 s of replay; a loaded machine may take
    # longer, never less (the player sleeps to the recorded times)
    assert elapsed > 1.8, elapsed


def test_a_bag_recorded_before_applied_state_seq_replays_in_today_s_layout(tmp_path,
                                                                           processes):
    count = 50
    bag = tmp_path / "old"
    write_bag(bag, count=count, command_reliable=True, command_depth=count, old_layout=True)
    received_path = tmp_path / "received.json"
    subscriber = processes("subscriber", [
        sys.executable, str(TEST_DIR / "stream_subscriber.py"), "--expect", str(2 * count),
        "--out", str(received_path), "--plant-field", "applied_state_seq"])
    assert subscriber.wait_for_output("stream_subscriber: ready", timeout=20)
    player = processes("player", [executable("bag_player"), str(bag), "--rate", "10",
                                  "--wait-for-subscribers", "1"])
    assert player.wait(timeout=EXIT_TIMEOUT_S) == 0, player.output()
    assert "/plant_state was recorded with an older pdsr_msgs/msg/PlantState (without " \
        "applied_state_seq)" in player.output()
    assert subscriber.wait(timeout=EXIT_TIMEOUT_S) == 0, subscriber.output()
    received = json.loads(received_path.read_text())
    plants = [(seq, value) for topic, seq, value in received if topic == "/plant_state"]
    assert plants == [(i, -1) for i in range(count)]


def test_topic_filter_and_unknown_topic(tmp_path):
    import subprocess

    from pdsr_bag_testing import tool_env

    bag = tmp_path / "bag"
    write_bag(bag, count=5)
    result = subprocess.run([executable("bag_player"), str(bag), "--topics", "/nope"],
                            env=tool_env(), capture_output=True, text=True, timeout=30)
    assert result.returncode == 1
    assert result.stderr.strip() == "bag_player: error: topics not in the bag: /nope"


SIGINT_TRIES = 4
"""Ctrl-C sent to this many playing players, one after the other (issue 21: 4 of 4 failed)."""


def test_ctrl_c_while_playing_exits_0_with_one_line(tmp_path, processes):
    bag = tmp_path / "bag"
    write_bag(bag, count=3000)  # 30 s of recording: still playing when interrupted
    for attempt in range(SIGINT_TRIES):
        player = processes(f"player{attempt}", [executable("bag_player"), str(bag)])
        assert player.wait_for_output("replaying", timeout=30), player.output()
        time.sleep(0.1 * attempt)  # interrupt at different points of the replay
        player.send(signal.SIGINT)  # by PID
        assert player.wait(timeout=20) == 0, player.output()
        lines = [line for line in player.output().splitlines() if line.strip()]
        assert "Traceback" not in player.output()
        assert lines[-1] == "bag_player: interrupted", lines
        assert not any("error" in line.lower() for line in lines), lines
