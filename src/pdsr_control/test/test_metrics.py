"""Metrics on hand-made arrays (values worked out by hand in the comments)."""

import json
import math

import pytest
from pdsr_control.metrics import METRIC_KEYS, compute_metrics, write_metrics

T = [0.0, 0.5, 1.0, 1.5, 2.0, 2.5, 3.0]
ERROR = [0.5, -0.02, 0.005, -0.0005, 0.0002, -0.0001, 0.0003]
TORQUE = [1.5, 1.5, -1.0, 0.0, 0.5, 0.5, 1.0]
UNSAT = [3.0, 1.5, -2.0, 0.0, 0.5, 0.5, 1.0]
X = [1.0, 0.9, 0.95, 1.0, 1.02, 1.03, 1.04]


def metrics():
    return compute_metrics(T, ERROR, TORQUE, UNSAT, X, 1.0, -1.0, 1.5)


def test_keys_are_exactly_the_issue_names():
    assert list(metrics()) == [
        "settling_time_1e-2",
        "settling_time_1e-3",
        "rms_error_after_1s",
        "max_abs_error_after_2s",
        "mean_error_after_2s",
        "control_total_variation",
        "control_variation_rate_after_2s",
        "saturated_fraction",
        "u_min",
        "u_max",
        "final_position_offset",
        "duration",
    ]
    assert tuple(metrics()) == METRIC_KEYS


def test_hand_computed_values():
    m = metrics()
    # |e| >= 1e-2 last at t = 0.5 (0.02) -> 1.0; |e| >= 1e-3 last at t = 1.0 (0.005) -> 1.5
    assert m["settling_time_1e-2"] == 1.0
    assert m["settling_time_1e-3"] == 1.5
    # t >= 1: e = 0.005, -0.0005, 0.0002, -0.0001, 0.0003; sum e^2 = 2.539e-5; /5 -> 5.078e-6
    assert m["rms_error_after_1s"] == pytest.approx(math.sqrt(5.078e-6))
    # t >= 2: 0.0002, -0.0001, 0.0003
    assert m["max_abs_error_after_2s"] == pytest.approx(0.0003)
    assert m["mean_error_after_2s"] == pytest.approx(0.0004 / 3)
    # |diffs|: 0, 2.5, 1, 0.5, 0, 0.5 -> 4.5
    assert m["control_total_variation"] == pytest.approx(4.5)
    # t >= 2: 0.5, 0.5, 1.0 -> 0.5 over span 1.0 s
    assert m["control_variation_rate_after_2s"] == pytest.approx(0.5)
    # unsaturated outside [-1, 1.5]: 3.0 and -2.0 (1.5 is on the limit, not outside) -> 2/7
    assert m["saturated_fraction"] == pytest.approx(2 / 7)
    assert m["u_min"] == -1.0 and m["u_max"] == 1.5
    assert m["final_position_offset"] == pytest.approx(0.04)
    assert m["duration"] == 3.0


def test_settling_is_null_when_the_last_sample_violates():
    m = compute_metrics([0, 1, 2], [0.0, 0.0, 0.02], [0, 0, 0], [0, 0, 0], None, None, -1, 1)
    assert m["settling_time_1e-2"] is None
    assert m["settling_time_1e-3"] is None
    assert m["final_position_offset"] is None


def test_settled_from_the_start():
    m = compute_metrics([5, 6], [0.0, 0.0], [0, 0], [0, 0], [2.0, 2.5], None, -1, 1)
    assert m["settling_time_1e-3"] == 5.0
    assert m["final_position_offset"] == pytest.approx(0.5)  # x0 defaults to x[0]
    assert m["duration"] == 1.0
    assert m["rms_error_after_1s"] == 0.0
    assert m["max_abs_error_after_2s"] is None  # no sample 2 s after the start


def test_json_has_null_and_exact_keys(tmp_path):
    path = tmp_path / "metrics.json"
    m = compute_metrics([0, 1, 2], [0.0, 0.0, 0.02], [0, 0, 0], [0, 0, 0], None, None, -1, 1)
    write_metrics(path, m)
    loaded = json.loads(path.read_text())
    assert loaded["settling_time_1e-2"] is None
    assert '"settling_time_1e-2": null' in path.read_text()


def test_mismatched_lengths_are_refused():
    with pytest.raises(ValueError, match="torque"):
        compute_metrics([0, 1], [0, 0], [0], [0, 0], None, None, -1, 1)
