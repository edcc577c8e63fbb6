"""The link model through the real node graph (lockstep) equals pdsr_offline, to the bit.

With 8 ms of command delay (two periods at 250 Hz), jitter and 2 % command loss, plant_node
still waits for the answer to each state (the lockstep handshake), feeds it into the link
model and steps on the command the link delivers; pdsr_offline does the same in one process.
The controller compensates the delay it measures from applied_state_seq.
The recorded streams must be those of pdsr_offline, and the applied_state_seq they carry must
show the delay and the losses that the documented draws give.
"""

from __future__ import annotations

from dataclasses import astuple

import numpy as np
import pytest
from graph_and_offline import run_graph_and_offline
from pdsr_bag.bag_io import read_messages
from repo_paths import REPO_ROOT

SCENARIO = "variable_slope_implicit_250hz"
DURATION_S = 1.0
CONTROL_RATE_HZ = 250.0
LINK = {"command_delay": 0.008, "jitter": 0.003, "loss": 0.02, "seed": 3}
CONTROL = {"implicit.sampled_surface": "true", "delay_compensation.periods": -1}
"""The controller measures the delay from applied_state_seq and compensates it: the graph must
carry seq and applied_state_seq into it as pdsr_offline does."""
TOPICS = ("/plant_state", "/torque_command", "/controller_state")

pytestmark = pytest.mark.ros


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """(graph run dir, offline run dir) of the same scenario with the link on."""
    tmp = tmp_path_factory.mktemp("link")
    scenario = tmp / f"{SCENARIO}_link.yaml"
    scenario.write_text(
        (REPO_ROOT / "config" / "scenarios" / f"{SCENARIO}.yaml").read_text()
        + "".join(f"    {k}: {v}\n" for k, v in CONTROL.items())
        + "    link:\n" + "".join(f"      {k}: {v!r}\n" for k, v in LINK.items()))
    return run_graph_and_offline(scenario, DURATION_S, tmp)


def _by_topic(bag) -> dict[str, list]:
    found: dict[str, list] = {topic: [] for topic in TOPICS}
    for topic, _msgtype, _time, msg in read_messages(bag, list(TOPICS)):
        found[topic].append(astuple(msg))
    return found


def test_graph_equals_offline_with_the_link_model(runs):
    graph, offline = runs
    recorded, written = _by_topic(graph / "bag"), _by_topic(offline / "bag")
    samples = round(DURATION_S * CONTROL_RATE_HZ) + 1
    for topic in TOPICS:
        assert len(written[topic]) == len(recorded[topic]) == samples, topic
        assert written[topic] == recorded[topic], topic
    # the controller node logs each change of the measured delay
    log = (graph / "logs" / "tsmc_node.log").read_text()
    assert "delay compensation: measured from applied_state_seq" in log
    assert "loop delay measured from applied_state_seq: " in log


def test_applied_state_seq_shows_the_delay_and_the_losses(runs):
    _graph, offline = runs
    states = sorted((m.seq, m.applied_state_seq) for _topic, _type, _time, m in
                    read_messages(offline / "bag", ["/plant_state"]))
    count = len(states)
    draws = np.random.default_rng(LINK["seed"]).random((count, 2))
    lost = draws[:, 0] < LINK["loss"]
    assert lost[:count - 4].any()
    applied = {seq: applied for seq, applied in states}
    # The first two periods (8 ms) nothing has arrived: the safe torque.
    assert applied[1] == applied[2] == -1
    # the controller's delay: the most frequent of the plant's reports over its window (ties:
    # the larger), from seq and applied_state_seq, compensated as measured
    delays = {m.state_seq: (m.measured_delay, m.compensated_delay) for _t, _type, _time, m in
              read_messages(offline / "bag", ["/controller_state"])}
    last = max(delays)
    shown = [seq - 1 - applied[seq] for seq in range(last - 14, last + 1) if applied[seq] >= 0]
    expected = max(set(shown), key=lambda d: (shown.count(d), d))
    assert expected in (2, 3) and delays[last] == (expected, expected)
    acted = {a for a in applied.values() if a >= 0}
    assert not any(lost[k] for k in acted)
    # Sample n + 1 reports [t_n, t_{n+1}]: the command of at most n - 2 (8 ms), at least
    # n - 3 when nothing was lost in between (8 + 3 ms of jitter < 3 periods).
    for seq in range(3, count):
        n = seq - 1
        assert applied[seq] <= n - 2
        if not lost[n - 3:n - 1].any():
            assert applied[seq] >= n - 3, seq
