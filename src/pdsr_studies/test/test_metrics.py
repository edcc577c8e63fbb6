"""Metrics on hand-made arrays (values worked out by hand in the comments)."""

import json
import math

import numpy as np
import pytest
from pdsr_studies.metrics import METRIC_KEYS, MetricsAccumulator, compute_metrics, write_metrics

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


# --- streaming (MetricsAccumulator) against a brute-force reading of the module docstring ---

RELATIVE = 1e-12


def brute_force(t, e, u, v, x, torque_min, torque_max):
    """Each metric straight from its docstring definition, with plain loops (no numpy)."""
    n = len(t)
    out = {}
    for key, tol in (("settling_time_1e-2", 1e-2), ("settling_time_1e-3", 1e-3)):
        value = None  # the first t_n such that |e_m| < tol for every m >= n
        for i in range(n):
            if all(abs(e[m]) < tol for m in range(i, n)):
                value = t[i]
                break
        out[key] = value
    rms = [e[i] for i in range(n) if t[i] - t[0] >= 1.0]
    out["rms_error_after_1s"] = math.sqrt(sum(a * a for a in rms) / len(rms)) if rms else None
    steady = [i for i in range(n) if t[i] - t[0] >= 2.0]
    out["max_abs_error_after_2s"] = max(abs(e[i]) for i in steady) if steady else None
    out["mean_error_after_2s"] = sum(e[i] for i in steady) / len(steady) if steady else None
    out["control_total_variation"] = sum(abs(u[i] - u[i - 1]) for i in range(1, n))
    span = t[steady[-1]] - t[steady[0]] if len(steady) >= 2 else 0.0
    pairs = sum(abs(u[i] - u[i - 1]) for i in steady if i - 1 in steady)
    out["control_variation_rate_after_2s"] = pairs / span if span > 0 else None
    out["saturated_fraction"] = sum(1 for a in v if a < torque_min or a > torque_max) / n
    out["u_min"], out["u_max"] = min(u), max(u)
    out["final_position_offset"] = x[-1] - x[0]
    out["duration"] = t[-1] - t[0]
    return out


def assert_close(expected, got):
    assert expected.keys() == got.keys()
    for key, value in expected.items():
        if value is None:
            assert got[key] is None, key
        else:
            assert got[key] is not None, key
            assert abs(got[key] - value) <= RELATIVE * abs(value), (key, value, got[key])


def random_runs(seed, runs=6, samples=700, dt=0.01):
    """Decaying noisy errors: run 0 never settles (its last sample is outside 1e-2), run 1 is
    inside both bands from the start, the others settle at different times."""
    rng = np.random.default_rng(seed)
    t = 0.25 + dt * np.arange(samples)
    decay = np.exp(-t[:, None] / rng.uniform(0.2, 2.0, runs))
    e = decay * rng.normal(0.0, 0.05, (samples, runs))
    e[:, 1] = rng.uniform(-5e-4, 5e-4, samples)
    e[-1, 0] = 0.02
    u = np.clip(rng.normal(0.3, 1.0, (samples, runs)), -1.0, 1.5)
    v = rng.normal(0.3, 1.2, (samples, runs))
    x = np.cumsum(rng.normal(0.0, 0.01, (samples, runs)), axis=0)
    return t, e, u, v, x


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_stored_series_metrics_match_the_definitions(seed):
    t, e, u, v, x = random_runs(seed)
    for i in range(e.shape[1]):
        got = compute_metrics(t, e[:, i], u[:, i], v[:, i], x[:, i], None, -1.0, 1.5)
        expected = brute_force(t.tolist(), e[:, i].tolist(), u[:, i].tolist(),
                               v[:, i].tolist(), x[:, i].tolist(), -1.0, 1.5)
        assert_close(expected, got)
    assert compute_metrics(t, e[:, 0], u[:, 0], v[:, 0], None, None, -1, 1.5)[
        "settling_time_1e-2"] is None
    assert compute_metrics(t, e[:, 1], u[:, 1], v[:, 1], None, None, -1, 1.5)[
        "settling_time_1e-3"] == t[0]


@pytest.mark.parametrize("block", [1, 7, 256, 10000])
def test_streaming_sample_by_sample_equals_the_stored_series(block):
    t, e, u, v, x = random_runs(3)
    runs = e.shape[1]
    accumulator = MetricsAccumulator(runs, torque_min=-1.0, torque_max=1.5, block=block)
    for n in range(t.size):
        accumulator.add_sample(t[n], e[n], u[n], v[n], x[n])
    assert accumulator.samples == t.size
    streamed = accumulator.results()
    for i in range(runs):
        assert_close(compute_metrics(t, e[:, i], u[:, i], v[:, i], x[:, i], None, -1.0, 1.5),
                     streamed[i])
    # uneven blocks of many samples give the same again
    blocks = MetricsAccumulator(runs, torque_min=-1.0, torque_max=1.5)
    for lo, hi in ((0, 1), (1, 150), (150, 151), (151, t.size)):
        blocks.add_block(t[lo:hi], e[lo:hi], u[lo:hi], v[lo:hi], x[lo:hi])
    for a, b in zip(streamed, blocks.results(), strict=True):
        assert_close(a, b)


def test_streaming_windows_that_hold_no_sample():
    accumulator = MetricsAccumulator(torque_min=-1.0, torque_max=1.0, block=2)
    for t, e in ((0.0, 0.5), (0.5, 0.0), (1.5, 0.02)):  # ends outside 1e-2: unsettled
        accumulator.add_sample(t, e, 0.0, 2.0)
    (m,) = accumulator.results()
    assert m["settling_time_1e-2"] is None and m["max_abs_error_after_2s"] is None
    assert m["control_variation_rate_after_2s"] is None and m["final_position_offset"] is None
    assert m["rms_error_after_1s"] == pytest.approx(0.02)  # only t = 1.5 is 1 s after t_0
    assert m["saturated_fraction"] == 1.0  # 2.0 > 1.0 on every sample
    with pytest.raises(ValueError, match="at least one sample"):
        MetricsAccumulator(torque_min=-1.0, torque_max=1.0).results()


def test_a_block_without_positions_leaves_the_final_position_unknown():
    """Positions for the first samples only: the last sample's position is unknown, so is
    the offset (it is not taken from an earlier sample)."""
    accumulator = MetricsAccumulator(torque_min=-1.0, torque_max=1.0)
    accumulator.add_block([0.0, 0.1], [0.1, 0.1], [0.0, 0.0], [0.0, 0.0], [0.0, 0.5])
    accumulator.add_block([0.2, 0.3], [0.1, 0.1], [0.0, 0.0], [0.0, 0.0], None)
    assert accumulator.results()[0]["final_position_offset"] is None
    whole = MetricsAccumulator(torque_min=-1.0, torque_max=1.0)
    whole.add_block([0.0, 0.1], [0.1, 0.1], [0.0, 0.0], [0.0, 0.0], [0.0, 0.5])
    assert whole.results()[0]["final_position_offset"] == 0.5  # 0.5 - 0.0


def test_settling_time_by_hand_and_no_samples_refused():
    from pdsr_studies.metrics import settling_time

    t = np.array([0.0, 0.1, 0.2, 0.3])
    # |e| < 0.01 from t = 0.2 on (0.005, 0.001); 0.02 at t = 0.1 is outside
    assert settling_time(t, np.array([0.5, 0.02, 0.005, 0.001]), 0.01) == 0.2
    assert settling_time(t, np.array([0.5, 0.02, 0.005, 0.02]), 0.01) is None
    with pytest.raises(ValueError, match="at least one sample"):
        compute_metrics([], [], [], [], None, None, -1.0, 1.5)
