"""Batch Monte Carlo: same numbers as single offline runs; perturbations take effect."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from pdsr_sim.config_files import load_parameter_files
from pdsr_sim.simulator import PlantConfig
from pdsr_studies.offline import main, parameter_files, resolve_scenario, run

from pdsr_sim import kernels
from pdsr_studies import batch

pytest.importorskip("pdsr_control.vector")
from pdsr_studies.metrics import compute_metrics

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
    """pdsr_offline's metrics of one run (saturation counted against the actuator's limits,
    as pdsr_offline and the batch do)."""
    series = run(dict(parameters))
    limits = PlantConfig.from_parameters(parameters).actuator
    return compute_metrics(series["t"], series["error"], series["torque"],
                           series["torque_unsaturated"], series["x"], None, limits.torque_min,
                           limits.torque_max)


def _assert_metrics_equal(expected: dict, got: dict) -> None:
    assert expected.keys() == got.keys()
    for key, value in expected.items():
        if value is None:
            assert got[key] is None, key
        else:
            assert abs(got[key] - value) <= METRICS_TOLERANCE * max(1.0, abs(value)), (
                key, value, got[key])


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("scenario", ["variable_slope", "variable_slope_smc",
                                      "variable_slope_implicit", "variable_slope_smc_implicit"])
def test_batch_of_identical_runs_equals_scalar_runs(backend, scenario):
    parameters = _parameters(scenario)
    variants = batch.sample_variants(parameters, 3, seed=1, mass_spread=0.0,
                                     slope_offset_spread=0.0, slope_amplitude_spread=0.0)
    metrics = batch.run_batch(parameters, variants, backend).metrics
    expected = _scalar_metrics(parameters)
    for got in metrics:
        _assert_metrics_equal(expected, got)


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("scenario", ["variable_slope", "variable_slope_implicit_250hz"])
def test_each_perturbed_run_equals_its_scalar_run(backend, scenario):
    parameters = _parameters(scenario)
    variants = batch.sample_variants(parameters, 3, seed=5)
    metrics = batch.run_batch(parameters, variants, backend).metrics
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


@pytest.mark.slow  # process pools
def test_study_in_chunks_and_processes_keeps_every_run_in_order():
    parameters = _parameters()
    variants = batch.sample_variants(parameters, 5, seed=3)
    whole = batch.run_batch(parameters, variants).metrics
    assert len({m["final_position_offset"] for m in whole}) == 5  # the variants differ
    for workers, chunk_runs in ((1, 2), (2, 2), (2, 512)):
        study = batch.run_study(parameters, variants, workers=workers, chunk_runs=chunk_runs)
        assert len(study.metrics) == len(variants) and not study.interrupted
        for expected, got in zip(whole, study.metrics, strict=True):
            _assert_metrics_equal(expected, got)
    with pytest.raises(ValueError, match="--workers must be >= 1"):
        batch.run_study(parameters, variants, workers=0)


STREAMING_RELATIVE = 1e-12
LONG_DURATION = 2.6  # [s] so that the windows from 1 s and 2 s after the start hold samples


@pytest.mark.slow  # 10 runs of 2.6 s with every series kept
def test_streaming_metrics_equal_the_metrics_of_the_stored_series():
    """Both laws, the nominal robot and robots far from the controller's model (the SMC
    never settles on those: its error stays outside both bands to the end)."""
    settled = []
    for scenario in ("variable_slope", "variable_slope_smc"):
        parameters = dict(_parameters(scenario), horizon=LONG_DURATION)
        variants = [{}, {"robot.gravity": 14.0}, {"robot.pendulum_length": 0.06},
                    *batch.sample_variants(parameters, 2, seed=7, mass_spread=0.3)]
        result = batch.run_batch(parameters, variants, "numpy", keep=range(len(variants)),
                                 block=97)
        for i, streamed in enumerate(result.metrics):
            stored = batch.series_metrics(result.series[i], -1.0, 1.5)
            assert stored.keys() == streamed.keys()
            for key, value in stored.items():
                if value is None:
                    assert streamed[key] is None, key
                else:
                    assert abs(streamed[key] - value) <= STREAMING_RELATIVE * abs(value), (
                        scenario, i, key, value, streamed[key])
            settled += [streamed["settling_time_1e-2"], streamed["settling_time_1e-3"]]
            assert streamed["mean_error_after_2s"] is not None
    # the check covers runs that settle and runs that never do
    assert None in settled and any(value is not None for value in settled)


def test_kept_series_are_those_of_the_scalar_run():
    parameters = _parameters()
    variants = batch.sample_variants(parameters, 3, seed=4)
    result = batch.run_batch(parameters, variants, "numpy", keep=[2])
    assert list(result.series) == [2]
    scalar = run({**parameters, **variants[2]})
    kept = result.series[2]
    assert kept["t"].size == len(scalar["t"]) == round(DURATION * 1000) + 1
    for key in batch.SERIES_KEYS:
        assert max(abs(a - b) for a, b in zip(kept[key], scalar[key], strict=True)) <= 1e-9


def test_sweep_names_are_validated_with_the_closest_known_one():
    parameters = _parameters()
    assert batch.parse_sweep("tsmc.k=500:1500:3", parameters).values == [500.0, 1000.0, 1500.0]
    with pytest.raises(ValueError, match=r"unknown parameter 'tsmc.kk' \(closest: tsmc.k\)"):
        batch.parse_sweep("tsmc.kk=1:2:2", parameters)
    with pytest.raises(ValueError, match=r"closest: profile\.amplitude"):
        batch.parse_sweep("profile.amplitud=0:0.1:2", parameters)
    with pytest.raises(ValueError, match="not a float parameter"):
        batch.parse_sweep("plant.substeps=1:10:2", parameters)
    with pytest.raises(ValueError, match="not a float parameter"):
        batch.parse_sweep("plant.command_timeout=0.1:0.2:2", parameters)  # realtime only
    for bad in ("tsmc.k", "tsmc.k=1:2", "tsmc.k=a:2:2", "tsmc.k=1:2:0", "tsmc.k=1:2:1",
                "tsmc.k=1:inf:2"):
        with pytest.raises(ValueError, match="--sweep"):
            batch.parse_sweep(bad, parameters)


def test_sweep_grid_runs_equal_their_scalar_runs(tmp_path):
    """Two swept parameters, one a controller gain (a group per value) and one the slope
    amplitude (vectorised within a group): every grid point equals pdsr_offline of it."""
    parameters = _parameters()
    sweeps = [batch.parse_sweep("tsmc.k=800:1000:2", parameters),
              batch.parse_sweep("profile.amplitude=0:0.3:3", parameters)]
    points = batch.sweep_points(sweeps)
    assert points == [{"tsmc.k": k, "profile.amplitude": a}
                      for k in (800.0, 1000.0) for a in (0.0, 0.15, 0.3)]
    variants = batch.sweep_variants(parameters, points, None, 0)
    assert [len(c) for c in batch.plan_chunks(variants, 64)] == [3, 3]
    study = batch.run_study(parameters, variants, workers=1)
    for variant, got in zip(variants, study.metrics, strict=True):
        _assert_metrics_equal(_scalar_metrics({**parameters, **variant}), got)
    assert len({m["control_total_variation"] for m in study.metrics}) == 6  # all differ


def test_sweep_with_monte_carlo_writes_one_row_per_run(tmp_path):
    out = tmp_path / "study"
    args = ["--scenario", "variable_slope", "--duration", "0.05", "--config-dir",
            str(CONFIG_DIR), "--sweep", "tsmc.delta=50:150:3", "--batch", "2", "--seed", "3",
            "--workers", "1", "--keep-series", "1,4", "--out", str(out)]
    assert main(args) == 0
    document = json.loads((out / "batch.json").read_text())
    assert document["runs"] == document["completed_runs"] == 6
    rows = document["per_run"]
    assert [r["sweep"]["tsmc.delta"] for r in rows] == [50.0, 50.0, 100.0, 100.0, 150.0, 150.0]
    # common random numbers: the same two draws at every point
    masses = [r["parameters"]["robot.shell_mass"] for r in rows]
    assert masses[0::2] == [masses[0]] * 3 and masses[1::2] == [masses[1]] * 3
    assert masses[0] != masses[1]
    import csv

    with (out / "batch.csv").open() as stream:
        table = list(csv.DictReader(stream))
    assert [int(r["run"]) for r in table] == list(range(6))
    assert [float(r["sweep.tsmc.delta"]) for r in table] == [50.0, 50.0, 100.0, 100.0,
                                                           150.0, 150.0]
    assert float(table[3]["u_max"]) == rows[3]["metrics"]["u_max"]
    import numpy as np

    for i in (1, 4):
        kept = np.load(out / "series" / f"run_{i}.npz")
        assert kept["t"].size == 51 and float(kept["torque"].max()) == pytest.approx(
            rows[i]["metrics"]["u_max"], rel=1e-12)
    assert sorted(p.name for p in (out / "series").iterdir()) == ["run_1.npz", "run_4.npz"]


def test_sweep_refusals_on_the_command_line(tmp_path, capsys):
    base = ["--scenario", "variable_slope", "--config-dir", str(CONFIG_DIR), "--out",
            str(tmp_path)]
    assert main([*base, "--sweep", "tsmc.gama=1:2:2"]) == 2
    assert "closest: tsmc.gamma" in capsys.readouterr().err
    assert main([*base, "--sweep", "tsmc.k=-1:1:2"]) == 2  # checked before the study starts
    assert "tsmc.k" in capsys.readouterr().err
    assert main([*base, "--batch", "2", "--keep-series", "5"]) == 2
    assert "--keep-series" in capsys.readouterr().err


COMPILED_RELATIVE = 1e-12


SCENARIO_FAMILIES = ["variable_slope", "variable_slope_smc", "variable_slope_implicit",
                     "variable_slope_smc_implicit", "variable_slope_implicit_250hz",
                     "constant_slope", "variable_slope_no_saturation",
                     "variable_slope_model_mismatch", "variable_slope_noisy",
                     "variable_slope_implicit_noisy"]
"""Every scenario the compiled law runs (all but position hold); the noisy ones run the
step-by-step loop (the sensor model is numpy), the others the fused loop."""
needs_numba = pytest.mark.skipif(not kernels.numba_available(), reason="numba not installed")


IMPLICIT_OPTIONS = {
    "implicit_without_prediction": {"implicit.disturbance_prediction": False},
    "implicit_filters": {"implicit.disturbance_filter_hz": 20.0,
                         "implicit.velocity_filter_hz": 5.0},
    "smc_implicit_velocity_filter": {"implicit.velocity_filter_hz": 20.0},
}
"""The implicit laws' options on variable_slope_implicit and variable_slope_smc_implicit (no
sensor noise: the fused loop)."""


def _scenario_parameters(scenario: str) -> dict:
    if scenario in IMPLICIT_OPTIONS:
        base = ("variable_slope_smc_implicit" if scenario.startswith("smc")
                else "variable_slope_implicit")
        return dict(_parameters(base), **IMPLICIT_OPTIONS[scenario])
    return _parameters(scenario)


def _fast_first(names: list[str]) -> list:
    """The first scenario in the fast tier, the others ``slow`` (2.6 s runs, each batch twice
    and every run alone)."""
    return [pytest.param(name, marks=() if i == 0 else pytest.mark.slow)
            for i, name in enumerate(names)]


@needs_numba
@pytest.mark.parametrize("scenario", _fast_first([*SCENARIO_FAMILIES, *IMPLICIT_OPTIONS]))
def test_compiled_batch_law_equals_the_scalar_runs(scenario):
    """The closed loop with the compiled law (the default with numba) against pdsr_offline's
    class-based controller, run by run (numba plant on both sides), to 1e-12 relative: the same
    functions compiled, the same libm (test_compiled explains the bound)."""
    parameters = dict(_scenario_parameters(scenario), horizon=LONG_DURATION)
    variants = batch.sample_variants(parameters, 3, seed=9)
    result = batch.run_batch(parameters, variants, "numba", law="compiled")
    assert result.metrics == batch.run_batch(parameters, variants, "numba").metrics  # default
    for variant, got in zip(variants, result.metrics, strict=True):
        expected = _scalar_metrics({**parameters, **variant})
        for key, value in expected.items():
            if value is None:
                assert got[key] is None, key
            else:
                assert abs(got[key] - value) <= COMPILED_RELATIVE * abs(value), (
                    key, value, got[key])


@needs_numba
@pytest.mark.parametrize("scenario", [*(s for s in SCENARIO_FAMILIES if "noisy" not in s),
                                      *IMPLICIT_OPTIONS])
def test_fused_loop_gives_the_bits_of_the_step_loop(scenario):
    """One compiled call per block of samples against one law call and one plant call per
    sample from Python: the same functions on the same numbers, so the same bits (metrics and
    kept series), also with a block that does not divide the run."""
    parameters = dict(_scenario_parameters(scenario), horizon=LONG_DURATION)
    variants = batch.sample_variants(parameters, 4, seed=2)
    steps = batch.run_batch(parameters, variants, "numba", keep=[1, 3], loop="steps")
    for block in (batch.METRICS_BLOCK, 97):
        fused = batch.run_batch(parameters, variants, "numba", keep=[1, 3], loop="fused",
                                block=block)
        if block == batch.METRICS_BLOCK:
            assert fused.metrics == steps.metrics
        else:  # another block: the sums run in another order; still the same to rounding
            for expected, got in zip(steps.metrics, fused.metrics, strict=True):
                for key, value in expected.items():
                    assert (got[key] is None) == (value is None), key
                    if value is not None:
                        assert abs(got[key] - value) <= STREAMING_RELATIVE * abs(value), key
        for i in (1, 3):
            for key in ("t", *batch.SERIES_KEYS):
                assert np.array_equal(fused.series[i][key], steps.series[i][key]), (i, key)
    assert len({m["final_position_offset"] for m in steps.metrics}) == 4  # the runs differ


@needs_numba
def test_fused_loop_refuses_a_slope_beyond_the_climb_limit():
    """A run whose slope leaves the climb limit of the controller's model during the run
    stops the batch with the scalar controller's message, in both loops."""
    # controller model m_p = 1 kg: r_G = 1 * 0.08 / 1.3 = 0.061538 m, climb limit
    # asin(r_G / rho) = asin(0.61538) = 0.66303 rad (the plant's: asin(0.68) = 0.74785 rad).
    # alpha(t) = 0.5 + 0.2 sin(t) reaches 0.66303 at sin(t) = 0.81515, t = 0.953 s, and stays
    # below the plant's limit (0.7); run 0, 0.3 + 0.2 sin(t) <= 0.5, never reaches it.
    parameters = dict(_parameters(), horizon=LONG_DURATION,
                      **{"profile.angular_frequency": 1.0, "model.pendulum_mass": 1.0})
    variants = [{"profile.offset": 0.3, "profile.amplitude": 0.2},
                {"profile.offset": 0.5, "profile.amplitude": 0.2}]
    for loop in ("fused", "steps"):
        with pytest.raises(ValueError, match=r"run 1: .*climb limit"):
            batch.run_batch(parameters, variants, "numba", loop=loop)
    with pytest.raises(ValueError, match="fused batch loop needs"):
        batch.run_batch(parameters, variants[:1], "numba", law="numpy", loop="fused")
    with pytest.raises(ValueError, match="unknown batch loop"):
        batch.run_batch(parameters, variants[:1], "numba", loop="fast")


@pytest.mark.slow  # a Python process without numba, its plant in pure Python
def test_batch_runs_the_implicit_laws_without_numba(tmp_path):
    """The numpy fallback: in a process where numba cannot be imported, a study of the
    implicit TSMC runs the numpy law and plant and equals the scalar runs (pure-Python plant
    there) to the vector forms' 1e-9."""
    script = tmp_path / "no_numba.py"
    script.write_text(f"""
import json, sys
sys.modules["numba"] = None  # import numba -> ImportError
from pdsr_control import compiled
from pdsr_sim import kernels
from pdsr_studies import batch
sys.path.insert(0, {str(Path(__file__).parent)!r})
import test_batch
assert not kernels.numba_available() and not compiled.available()
out = {{}}
for scenario in ("variable_slope_implicit", "variable_slope_smc_implicit"):
    parameters = test_batch._parameters(scenario)
    variants = batch.sample_variants(parameters, 2, seed=4)
    got = batch.run_study(parameters, variants).metrics
    expected = [test_batch._scalar_metrics({{**parameters, **v}}) for v in variants]
    out[scenario] = [got, expected]
print(json.dumps(out))
""")
    import subprocess
    import sys

    done = subprocess.run([sys.executable, str(script)], capture_output=True, text=True,
                          timeout=600, check=False)
    assert done.returncode == 0, done.stderr
    results = json.loads(done.stdout.splitlines()[-1])
    for scenario, (got, expected) in results.items():
        assert len(got) == 2, scenario
        for e, g in zip(expected, got, strict=True):
            _assert_metrics_equal(e, g)


def test_batch_law_falls_back_to_numpy_where_it_must():
    parameters = _parameters("variable_slope_position_hold")
    variants = batch.sample_variants(parameters, 2, seed=1)
    held = batch.run_batch(parameters, variants, "numpy").metrics  # numpy law, position hold
    for variant, got in zip(variants, held, strict=True):
        _assert_metrics_equal(_scalar_metrics({**parameters, **variant}), got)
    with pytest.raises(ValueError, match="position_hold"):
        batch.run_batch(parameters, variants, "numpy", law="compiled")
    with pytest.raises(ValueError, match="unknown batch law"):
        batch.run_batch(parameters, variants, "numpy", law="fast")
