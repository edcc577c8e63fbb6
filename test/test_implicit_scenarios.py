"""Each scenario of the implicit discretization through the real node graph (lockstep).

scripts/run_scenario.sh runs the four nodes for a short horizon; the graph's metrics must equal
pdsr_offline's, every sample of the scenario's rate must be in the bag, and the controller's
internals must report the implicit law (its period, its disturbance prediction). The main
implicit scenario runs as separate processes over DDS, the others composed in one process
(~4x faster here; composed == separate bit for bit is test_end_to_end's).
"""

from __future__ import annotations

import json
import math
import subprocess

import pytest
from graph_and_offline import run_offline
from pdsr_bag.bag_io import read_messages
from repo_paths import REPO_ROOT

DURATION_S = 1.0
METRICS_TOLERANCE = 1e-9
RUN_TIMEOUT_S = 240.0
SCENARIOS = {
    # name: (control rate [Hz], controller, disturbance prediction reported)
    "variable_slope_implicit": (1000.0, "tsmc", True),
    "variable_slope_implicit_250hz": (250.0, "tsmc", True),
    "variable_slope_smc_implicit": (1000.0, "smc", False),
    "variable_slope_noisy": (1000.0, "tsmc", False),
    "variable_slope_implicit_noisy": (1000.0, "tsmc", True),
    "variable_slope_wireless": (50.0, "tsmc", True),  # sampled surface, link, compensation
}
SEPARATE_PROCESSES = {"variable_slope_implicit"}
"""Scenarios run as four processes; the others run with ``--composed``."""


@pytest.mark.parametrize("scenario", sorted(SCENARIOS))
def test_scenario_through_the_graph_equals_offline(scenario, tmp_path, ros_domain) -> None:
    rate_hz, controller, predicts = SCENARIOS[scenario]
    domain = ros_domain
    graph, offline = tmp_path / "graph", tmp_path / "offline"
    result = subprocess.run(
        ["bash", str(REPO_ROOT / "scripts" / "run_scenario.sh"), scenario, "--duration",
         str(DURATION_S), "--mode", "lockstep", "--domain", str(domain), "--out", str(graph),
         "--no-figures",  # the test compares metrics and the bag
         *(() if scenario in SEPARATE_PROCESSES else ("--composed",))],
        capture_output=True, text=True, timeout=RUN_TIMEOUT_S, stdin=subprocess.DEVNULL)
    assert result.returncode == 0, f"run_scenario failed:\n{result.stdout}\n{result.stderr}"
    run_offline("--scenario", scenario, "--duration", str(DURATION_S), "--out", str(offline))

    expected = json.loads((offline / "metrics.json").read_text())
    got = json.loads((graph / "metrics.json").read_text())
    assert got.keys() == expected.keys()
    for key, value in expected.items():
        if value is None:
            assert got[key] is None, key
        else:
            assert math.isclose(got[key], value, rel_tol=METRICS_TOLERANCE,
                                abs_tol=METRICS_TOLERANCE), (key, got[key], value)

    internals = sorted((msg.state_seq, msg) for _t, _ty, _time, msg in
                       read_messages(graph / "bag", ["/controller_state"]))
    samples = round(DURATION_S * rate_hz) + 1
    assert [seq for seq, _ in internals] == list(range(samples))
    assert {msg.controller for _, msg in internals} == {controller}
    # the nanosecond stamps t = n Ts are regular: the law integrates with 1 / rate exactly
    assert {msg.sample_period for _, msg in internals} == {1.0 / rate_hz}
    valid = [msg.disturbance_prediction_valid for _, msg in internals]
    if predicts:
        # d_hat = 0 on the first sample only (no previous one), then from consecutive states
        assert valid == [False] + [True] * (samples - 1)
        assert internals[0][1].observer_reset is True
    else:
        assert not any(valid)
