"""Issue targets of the implicit TSMC on the offline runner (full model, paper disturbance).

Over 4 s instead of the targets' 80 s, so the suite stays fast; the 80 s figures are in
docs/paper-reproduction.md (scripts/ablation.py). Each target below also fails for the
explicit (paper) discretization, which is checked too, so the tests can fail. The noisy
target runs ``pdsr_offline`` itself over the full 80 s (seeded noise: deterministic) against
the explicit TSMC and the implicit SMC with the same noise.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from pdsr_sim.config_files import load_parameter_files
from pdsr_studies.offline import parameter_files, resolve_scenario, run

pytest.importorskip("pdsr_control")
from pdsr_studies.metrics import compute_metrics

CONFIG_DIR = Path(__file__).resolve().parents[3] / "config"
DURATION_S = 4.0
TRANSIENT_S = 0.2
"""The saturated samples must all lie in the start transient (target settling <= 0.2 s)."""


def metrics_of(scenario: str, **overrides) -> tuple[dict, dict]:
    files = parameter_files(CONFIG_DIR, resolve_scenario(scenario, CONFIG_DIR), [])
    parameters = {**load_parameter_files(files), "horizon": DURATION_S, **overrides}
    series = run(parameters)
    metrics = compute_metrics(series["t"], series["error"], series["torque"],
                              series["torque_unsaturated"], series["x"], None, -1.0, 1.5)
    return metrics, series


def saturated_after(series: dict, t0: float) -> int:
    t = np.asarray(series["t"])
    torque = np.asarray(series["torque"])
    raw = np.asarray(series["torque_unsaturated"])
    return int(np.count_nonzero((torque != raw)[t > t0]))


@pytest.mark.parametrize("scenario", ["variable_slope_implicit", "variable_slope_implicit_250hz"])
def test_implicit_tsmc_meets_the_targets(scenario):
    metrics, series = metrics_of(scenario)
    assert metrics["rms_error_after_1s"] <= 1e-6
    assert metrics["settling_time_1e-3"] <= TRANSIENT_S
    assert metrics["control_variation_rate_after_2s"] <= 1.0
    assert saturated_after(series, TRANSIENT_S) == 0


def test_implicit_tsmc_at_100_hz_does_not_diverge():
    metrics, _ = metrics_of("variable_slope_implicit", control_rate_hz=100.0,
                            **{"plant.substeps": 100})
    assert metrics["rms_error_after_1s"] <= 1e-4
    assert metrics["max_abs_error_after_2s"] <= 1e-3


def test_the_explicit_tsmc_misses_the_same_targets():
    metrics, series = metrics_of("variable_slope")
    assert metrics["rms_error_after_1s"] > 1e-4  # the O(Ts) bias of the observer
    assert metrics["control_variation_rate_after_2s"] > 100.0  # bang-bang
    assert saturated_after(series, TRANSIENT_S) > 0.2 * len(series["t"])



NOISE = {"sensor.seed": 1, "sensor.theta_noise_std": 2e-4, "sensor.theta_dot_noise_std": 5e-3}
"""The noise of variable_slope_noisy / variable_slope_implicit_noisy (seeded: deterministic)."""
NOISY_DURATION_S = "80"
"""The targets' own horizon (a few seconds per run; the command variation is a statistic of the
noise, 78000 samples)."""


def offline_metrics(tmp_path: Path, name: str, scenario: str, overrides: dict) -> dict:
    """``pdsr_offline --scenario SCENARIO --params-file (overrides) --duration 80``, end to end
    (files, layering, sensor model, metrics on the true state), read back from metrics.json."""
    import json

    import yaml
    from pdsr_studies.offline import main

    extra = tmp_path / f"{name}.yaml"
    extra.write_text(yaml.safe_dump({"/**": {"ros__parameters": overrides}}))
    out = tmp_path / name
    assert main(["--scenario", scenario, "--config-dir", str(CONFIG_DIR), "--params-file",
                 str(extra), "--duration", NOISY_DURATION_S, "--out", str(out)]) == 0
    return json.loads((out / "metrics.json").read_text())


@pytest.mark.slow  # four pdsr_offline runs of 80 s
def test_noisy_implicit_tsmc_meets_the_targets_and_beats_both_baselines(tmp_path):
    tsmc = offline_metrics(tmp_path, "tsmc", "variable_slope_implicit_noisy", {})
    explicit = offline_metrics(tmp_path, "explicit", "variable_slope_noisy", {})
    smc = offline_metrics(tmp_path, "smc", "variable_slope_smc_implicit", NOISE)
    unfiltered = offline_metrics(tmp_path, "unfiltered", "variable_slope_implicit_noisy",
                                 {"implicit.velocity_filter_hz": 0.0,
                                  "implicit.disturbance_filter_hz": 0.0})
    rms, rate = "rms_error_after_1s", "control_variation_rate_after_2s"
    assert tsmc[rms] <= 1e-4 and tsmc[rate] <= 300.0
    for baseline in (explicit, smc):  # both metrics better than each baseline
        assert tsmc[rms] < baseline[rms] and tsmc[rate] < baseline[rate]
    # what the filters buy: the raw estimates differentiate the velocity noise (the command
    # varies more than the SMC's), the filtered ones do not, at no cost in accuracy
    assert unfiltered[rate] > smc[rate] > 2.0 * tsmc[rate]
    assert tsmc[rms] < 1.5 * unfiltered[rms]
    assert tsmc["saturated_fraction"] <= 0.01  # the start transient only
