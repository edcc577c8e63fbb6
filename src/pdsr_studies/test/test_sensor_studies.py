"""The sensor model through pdsr_offline (and --bag), pdsr_plot and the batch (no ROS)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from pdsr_bag.bag_io import read_messages
from pdsr_common.config_files import load_parameter_files
from pdsr_studies.offline import main, parameter_files, resolve_scenario, run

from pdsr_sim import kernels
from pdsr_studies import batch

CONFIG_DIR = Path(__file__).resolve().parents[3] / "config"
NOISE = {"sensor.seed": 5, "sensor.theta_noise_std": 2e-4, "sensor.theta_dot_noise_std": 5e-3,
         "sensor.phi_noise_std": 1e-3, "sensor.phi_dot_noise_std": 1e-2,
         "sensor.quantization_step": 2.0 ** -12, "sensor.delay_periods": 2}
DURATION = 0.3
BACKENDS = ["numpy"] + (["numba"] if kernels.numba_available() else [])


def _parameters(extra: dict | None = None, scenario: str = "variable_slope") -> dict:
    files = parameter_files(CONFIG_DIR, resolve_scenario(scenario, CONFIG_DIR), [])
    parameters = load_parameter_files(files)
    parameters["horizon"] = DURATION
    parameters.update(extra or {})
    return parameters


def test_offline_controller_sees_the_reading_metrics_see_the_truth():
    noisy = run(_parameters(NOISE))
    again = run(_parameters(NOISE))
    assert noisy == again  # deterministic
    plain = run(_parameters())
    assert plain["theta_measured"] == plain["theta"]  # without sensors: the same values
    # With the model on, the reported theta is the truth's reading: the delay of 2 periods
    # makes the first three reports the reading of t_0 (theta(0) = 0 plus noise, quantized).
    step = NOISE["sensor.quantization_step"]
    measured = np.array(noisy["theta_measured"])
    assert measured[0] == measured[1] == measured[2]
    assert np.array_equal(measured / step, np.round(measured / step))
    assert not np.array_equal(measured, noisy["theta"])
    # The error is the true theta's.
    assert noisy["error"] == [th - eq for th, eq in zip(noisy["theta"], noisy["equilibrium"],
                                                         strict=True)]
    # The loop is closed through the sensor: the noise changes the commands.
    assert noisy["torque"] != plain["torque"]


@pytest.mark.slow  # an offline run with a bag, read back and measured by pdsr_plot's code
def test_offline_bag_has_truth_and_reading_and_pdsr_plot_measures_the_truth(tmp_path):
    params = tmp_path / "noise.yaml"
    params.write_text("/**:\n  ros__parameters:\n" + "".join(
        f"    {key}: {value!r}\n" for key, value in NOISE.items()))
    out = tmp_path / "run"
    assert main(["--scenario", "variable_slope", "--duration", str(DURATION), "--bag",
                 "--params-file", str(params), "--out", str(out),
                 "--config-dir", str(CONFIG_DIR)]) == 0
    series = run(_parameters(NOISE))
    states = sorted((m.seq, m) for _t, _ty, _time, m in read_messages(out / "bag",
                                                                       ["/plant_state"]))
    truths = sorted((m.seq, m) for _t, _ty, _time, m in read_messages(out / "bag",
                                                                       ["/plant_truth"]))
    samples = len(series["t"])
    assert [s for s, _ in states] == [s for s, _ in truths] == list(range(samples))
    assert [m.theta for _, m in truths] == series["theta"]
    assert [m.theta for _, m in states] == series["theta_measured"]
    assert [m.phi_dot for _, m in states] == series["phi_dot_measured"]
    assert [m.applied_torque for _, m in states] == [m.applied_torque for _, m in truths]
    assert [m.header.stamp for _, m in states] == [m.header.stamp for _, m in truths]

    from pdsr_studies.plot import load_run, run_metrics

    offline_metrics = json.loads((out / "metrics.json").read_text())
    bag_run = load_run(str(out / "bag"), "noisy", None, strict=True)
    assert bag_run.theta.tolist() == series["theta"]
    assert bag_run.theta_measured.tolist() == series["theta_measured"]
    plotted = run_metrics(bag_run)
    assert plotted.keys() == offline_metrics.keys()
    for key, value in offline_metrics.items():
        assert plotted[key] == (None if value is None else
                                pytest.approx(value, rel=1e-9, abs=1e-12)), key


def test_offline_bag_without_sensors_has_no_truth_topic(tmp_path):
    out = tmp_path / "run"
    assert main(["--scenario", "variable_slope", "--duration", "0.05", "--bag",
                 "--out", str(out), "--config-dir", str(CONFIG_DIR)]) == 0
    topics = {topic for topic, _ty, _time, _m in read_messages(out / "bag")}
    assert "/plant_state" in topics and "/plant_truth" not in topics


@pytest.mark.slow  # four batch runs and four scalar runs per backend
@pytest.mark.parametrize("backend", BACKENDS)
def test_batch_runs_with_their_own_sensors_equal_scalar_runs(backend):
    """Each run's own sensor.* (seed, noise, delay) in one batch: each run equals
    pdsr_offline's run with those parameters."""
    from pdsr_studies.metrics import compute_metrics

    parameters = _parameters()
    variants = [{**NOISE}, {**NOISE, "sensor.seed": 6}, {},
                {"sensor.theta_noise_std": 1e-3, "sensor.delay_periods": 1}]
    result = batch.run_batch(parameters, variants, backend, keep=range(len(variants)))
    for i, variant in enumerate(variants):
        scalar = run({**parameters, **variant})
        kept = result.series[i]
        assert np.allclose(kept["error"], scalar["error"], rtol=0, atol=1e-12), i
        assert np.allclose(kept["torque"], scalar["torque"], rtol=0, atol=1e-9), i
        expected = compute_metrics(scalar["t"], scalar["error"], scalar["torque"],
                                   scalar["torque_unsaturated"], scalar["x"], None, -1.0, 1.5)
        got = result.metrics[i]
        assert got.keys() == expected.keys()
        for key, value in expected.items():
            assert got[key] == (None if value is None else
                                pytest.approx(value, rel=1e-9, abs=1e-12)), (i, key)
    # The seeds matter: runs 0 and 1 differ only in sensor.seed.
    assert not np.array_equal(result.series[0]["torque"], result.series[1]["torque"])


def test_study_sweeps_sensor_noise():
    """run_study over variants that differ in sensor.* (what a noise sweep produces)."""
    parameters = _parameters()
    variants = [{"sensor.theta_noise_std": std, "sensor.seed": seed}
                for std in (0.0, 1e-4, 1e-3) for seed in (1, 2)]
    from pdsr_studies.metrics import compute_metrics

    study = batch.run_study(parameters, variants, workers=1)
    for variant, got in zip(variants, study.metrics, strict=True):
        scalar = run({**parameters, **variant})
        expected = compute_metrics(scalar["t"], scalar["error"], scalar["torque"],
                                   scalar["torque_unsaturated"], scalar["x"], None, -1.0, 1.5)
        for key, value in expected.items():
            assert got[key] == (None if value is None else
                                pytest.approx(value, rel=1e-9, abs=1e-12)), (variant, key)
    # Noise-free runs do not depend on the seed; noisy ones do.
    assert study.metrics[0] == study.metrics[1]
    assert study.metrics[4]["control_total_variation"] != study.metrics[5][
        "control_total_variation"]
