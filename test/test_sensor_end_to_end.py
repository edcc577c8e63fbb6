"""The sensor model through the real node graph (lockstep) equals pdsr_offline, to the bit.

With noise, quantization and a delay on, plant_node publishes what the sensors report on
``plant_state`` and the true state on ``plant_truth``; the controller answers the readings. The
recorded bag must hold both topics, every sample of each, with the values that pdsr_offline
computes in one process, and pdsr_plot must measure the true state as pdsr_offline does.
"""

from __future__ import annotations

import json
import math
from dataclasses import astuple

import pytest
from graph_and_offline import run_graph_and_offline
from pdsr_bag.bag_io import read_messages
from repo_paths import REPO_ROOT

DURATION_S = 0.5
CONTROL_RATE_HZ = 1000.0
METRICS_TOLERANCE = 1e-9
SENSOR = {"seed": 3, "theta_noise_std": 2e-4, "theta_dot_noise_std": 5e-3,
          "phi_noise_std": 1e-3, "phi_dot_noise_std": 1e-2,
          "quantization_step": 2.0 ** -12, "delay_periods": 1}
TOPICS = ("/plant_state", "/plant_truth", "/torque_command", "/controller_state")


pytestmark = pytest.mark.ros


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """(graph run dir, offline run dir) of the same noisy scenario."""
    tmp = tmp_path_factory.mktemp("sensor")
    scenario = tmp / "variable_slope_sensed.yaml"
    scenario.write_text(
        (REPO_ROOT / "config" / "scenarios" / "variable_slope.yaml").read_text()
        + "    sensor:\n" + "".join(f"      {k}: {v!r}\n" for k, v in SENSOR.items()))
    return run_graph_and_offline(scenario, DURATION_S, tmp)


def _by_topic(bag) -> dict[str, list]:
    found: dict[str, list] = {topic: [] for topic in TOPICS}
    for topic, msgtype, _time, msg in read_messages(bag, list(TOPICS)):
        found[topic].append((msgtype, astuple(msg)))
    return found


def test_graph_bag_holds_truth_and_reading_of_every_step(runs):
    graph, _offline = runs
    topics = _by_topic(graph / "bag")
    samples = round(DURATION_S * CONTROL_RATE_HZ) + 1
    states = sorted(topics["/plant_state"], key=lambda m: m[1][1])  # fields: header, seq, ...
    truths = sorted(topics["/plant_truth"], key=lambda m: m[1][1])
    assert [m[1][1] for m in states] == [m[1][1] for m in truths] == list(range(samples))
    assert {m[0] for m in truths} == {"pdsr_msgs/msg/PlantState"}
    # Same stamps; the readings differ from the truth (noise on every step after the start).
    assert [m[1][0] for m in states] == [m[1][0] for m in truths]
    differing = sum(s[1][2] != t[1][2] for s, t in zip(states, truths, strict=True))
    assert differing >= samples - 2


def test_graph_equals_offline_with_the_sensor_model(runs):
    graph, offline = runs
    recorded, written = _by_topic(graph / "bag"), _by_topic(offline / "bag")
    for topic in TOPICS:
        assert len(written[topic]) == len(recorded[topic]) > 0, topic
        assert written[topic] == recorded[topic], topic


def test_metrics_of_the_graph_are_taken_on_the_true_state(runs):
    graph, offline = runs
    expected = json.loads((offline / "metrics.json").read_text())
    got = json.loads((graph / "metrics.json").read_text())
    assert got.keys() == expected.keys()
    for key, value in expected.items():
        if value is None:
            assert got[key] is None, key
        else:
            assert math.isclose(got[key], value, rel_tol=METRICS_TOLERANCE,
                                abs_tol=METRICS_TOLERANCE), key
