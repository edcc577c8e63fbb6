"""Batch Monte Carlo: same numbers as single offline runs; perturbations take effect."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from pdsr_sim.config_files import load_parameter_files
from pdsr_sim.offline import main, parameter_files, resolve_scenario, run

from pdsr_sim import batch, kernels

pytest.importorskip("pdsr_control.vector")
from pdsr_control.metrics import compute_metrics

CONFIG_DIR = Path(__file__).resolve().parents[3] / "config"
DURATION = 0.6
METRICS_TOLERANCE = 1e-9
BACKENDS = ["numpy"] + (["numba"] if kernels.numba_available() else [])


def _parameters(scenario: str = "variable_slope") -> dict:
    files = parameter_files(CONFIG_DIR, resolve_scenario(scenario, CONFIG_DIR), [])
    parameters = load_parameter_files(files)
    parameters["horizon"] = DURATION
    return parameters


def _scalar_metrics(parameters: dict) -> dict:
    series = run(dict(parameters))
    return compute_metrics(series["t"], series["error"], series["torque"],
                           series["torque_unsaturated"], series["x"], None, -1.0, 1.5)


def _assert_metrics_equal(expected: dict, got: dict) -> None:
    assert expected.keys() == got.keys()
    for key, value in expected.items():
        if value is None:
            assert got[key] is None, key
        else:
            assert abs(got[key] - value) <= METRICS_TOLERANCE * max(1.0, abs(value)), (
                key, value, got[key])


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("scenario", ["variable_slope", "variable_slope_smc"])
def test_batch_of_identical_runs_equals_scalar_runs(backend, scenario):
    parameters = _parameters(scenario)
    variants = batch.sample_variants(parameters, 3, seed=1, mass_spread=0.0,
                                     slope_offset_spread=0.0, slope_amplitude_spread=0.0)
    metrics = batch.batch_metrics(batch.run_batch(parameters, variants, backend), -1.0, 1.5)
    expected = _scalar_metrics(parameters)
    for got in metrics:
        _assert_metrics_equal(expected, got)


@pytest.mark.parametrize("backend", BACKENDS)
def test_each_perturbed_run_equals_its_scalar_run(backend):
    parameters = _parameters()
    variants = batch.sample_variants(parameters, 3, seed=5)
    metrics = batch.batch_metrics(batch.run_batch(parameters, variants, backend), -1.0, 1.5)
    for variant, got in zip(variants, metrics, strict=True):
        _assert_metrics_equal(_scalar_metrics({**parameters, **variant}), got)
    assert len({m["final_position_offset"] for m in metrics}) == 3  # the variants differ


def test_variants_follow_the_documented_distributions():
    parameters = _parameters()
    variants = batch.sample_variants(parameters, 400, seed=2, mass_spread=0.1,
                                     slope_offset_spread=0.02, slope_amplitude_spread=0.1)
    masses = [v["robot.pendulum_mass"] for v in variants]
    offsets = [v["profile.offset"] - parameters["profile.offset"] for v in variants]
    assert 1.7 * 0.9 <= min(masses) < 1.7 * 0.92 and 1.7 * 1.08 < max(masses) <= 1.7 * 1.1
    assert -0.02 <= min(offsets) < -0.018 and 0.018 < max(offsets) <= 0.02
    assert variants == batch.sample_variants(parameters, 400, seed=2)
    assert variants != batch.sample_variants(parameters, 400, seed=3)


def test_batch_of_one_equals_pdsr_offline(tmp_path):
    args = ["--scenario", "variable_slope", "--duration", str(DURATION), "--config-dir",
            str(CONFIG_DIR)]
    assert main([*args, "--out", str(tmp_path / "single")]) == 0
    assert main([*args, "--batch", "1", "--mass-spread", "0", "--slope-offset-spread", "0",
                 "--slope-amplitude-spread", "0", "--out", str(tmp_path / "batch")]) == 0
    single = json.loads((tmp_path / "single" / "metrics.json").read_text())
    document = json.loads((tmp_path / "batch" / "batch.json").read_text())
    _assert_metrics_equal(single, document["per_run"][0]["metrics"])
    assert document["summary"]["u_max"]["p50"] == pytest.approx(single["u_max"])


def test_batch_refuses_bad_arguments(tmp_path, capsys):
    assert main(["--batch", "0", "--config-dir", str(CONFIG_DIR), "--out", str(tmp_path)]) == 2
    assert "--batch must be >= 1" in capsys.readouterr().err
    assert main(["--batch", "2", "--mass-spread", "1.5", "--config-dir", str(CONFIG_DIR),
                 "--out", str(tmp_path)]) == 2
    assert "--mass-spread" in capsys.readouterr().err


def test_study_in_chunks_and_processes_keeps_every_run_in_order():
    parameters = _parameters()
    variants = batch.sample_variants(parameters, 5, seed=3)
    whole = batch.batch_metrics(batch.run_batch(parameters, variants), -1.0, 1.5)
    assert len({m["final_position_offset"] for m in whole}) == 5  # the variants differ
    for workers, chunk_runs in ((1, 2), (2, 2), (2, 512)):
        study = batch.run_study(parameters, variants, workers=workers, chunk_runs=chunk_runs)
        assert len(study) == len(variants)
        for expected, got in zip(whole, study, strict=True):
            _assert_metrics_equal(expected, got)
    with pytest.raises(ValueError, match="--workers must be >= 1"):
        batch.run_study(parameters, variants, workers=0)
