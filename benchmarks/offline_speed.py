"""Offline runner speed against the bare integration floor, same run (no ROS).

Floor: a loop that only integrates the scenario's plant (model variant, disturbance, RK4
substeps, control period) over the horizon in pure Python, replaying a run's torques. Measured
in the same run: ``pdsr_sim.offline.run`` with the pure-Python kernels (``PDSR_NUMBA=0``) and
with numba (if installed), median of ``--repeats``; and once, the Monte Carlo study
(``pdsr_sim.batch.run_study``, as ``pdsr_offline --batch``: ``--batch-runs`` perturbed runs of
the full horizon, metrics included, numba or else numpy, ``--batch-workers`` processes) at the
configured RK4 substeps and at one substep per period, with the metric deviation that costs.

    python benchmarks/offline_speed.py [--scenario variable_slope] [--repeats 3]
        [--batch-runs 512] [--batch-workers N]
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import BASE_FILES, CONFIG, median, print_table, write_result

NUMBA_ENV = "PDSR_NUMBA"
COARSE_SUBSTEPS = 1
"""The batch is also timed with one RK4 step per control period (1 ms at 1 kHz)."""


def load(scenario: str) -> dict[str, object]:
    from pdsr_sim.config_files import load_parameter_files

    files = [CONFIG / name for name in BASE_FILES] + [CONFIG / "scenarios" / f"{scenario}.yaml"]
    return load_parameter_files([p for p in files if p.is_file()])


def floor_loop(parameters: dict[str, object]) -> float:
    """Wall time of integrating the plant alone over the horizon [s].

    Same model, disturbance, step and trajectory as the run: the torques and slope samples of
    a prior offline run are replayed (a made-up constant torque lets theta run away, and
    ``math.sin`` of large arguments is slower, so the floor would not be comparable)."""
    from pdsr_sim.integrator import rk4_period
    from pdsr_sim.offline import run
    from pdsr_sim.simulator import PlantConfig, PlantSimulator
    from pdsr_sim.slope_profiles import SlopeProfileConfig, make_slope_profile

    config = PlantConfig.from_parameters(parameters)
    profile = make_slope_profile(SlopeProfileConfig.from_parameters(parameters))
    torques = run(dict(parameters))["applied_torque"][1:]
    period, substeps = config.period, config.substeps
    slopes = [profile(n * period) for n in range(config.horizon_steps)]
    sim = PlantSimulator(config, backend="python")
    acc, dist, force = sim._accelerations, sim._disturbance, sim._disturbance_force
    state = sim.state
    started = time.perf_counter()
    for n, (torque, slope) in enumerate(zip(torques, slopes, strict=True)):
        state = rk4_period(acc, state, n * period, period, substeps, torque, slope.alpha,
                           slope.alpha_dot, slope.alpha_ddot, dist, force)
    return time.perf_counter() - started


def offline_run(parameters: dict[str, object], numba: bool) -> float:
    from pdsr_sim.offline import run

    os.environ[NUMBA_ENV] = "1" if numba else "0"
    try:
        started = time.perf_counter()
        run(dict(parameters))
        return time.perf_counter() - started
    finally:
        os.environ.pop(NUMBA_ENV, None)


def batch_run(parameters: dict[str, object], backend: str, runs: int, workers: int) -> float:
    """Wall time per run of a Monte Carlo study over the full horizon, metrics included [s]:
    what ``pdsr_offline --batch RUNS --workers WORKERS`` spends, without writing the JSON."""
    from pdsr_sim import batch

    started = time.perf_counter()
    variants = batch.sample_variants(parameters, runs, seed=0)
    batch.run_study(parameters, variants, backend, workers)
    return (time.perf_counter() - started) / runs


def coarse_step_deviation(parameters: dict[str, object], substeps: int) -> float:
    """Largest relative difference of a single run's metrics with ``plant.substeps`` =
    ``substeps`` against the configured substeps (the accuracy the faster batch trades)."""
    from pdsr_sim import batch

    def metrics(p: dict[str, object]) -> dict[str, float | None]:
        return batch.run_study(p, [{}]).metrics[0]  # one run with the actuator limits of ``p``

    fine, coarse = metrics(parameters), metrics(dict(parameters, **{"plant.substeps": substeps}))
    return max(abs(coarse[k] - v) / max(abs(v), 1e-300) for k, v in fine.items()
               if v is not None)


def main() -> None:
    from pdsr_sim import batch, kernels

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="variable_slope")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--batch-runs", type=int, default=512)
    parser.add_argument("--batch-workers", type=int, default=None,
                        help="processes of the batch study (default: the CPUs available)")
    args = parser.parse_args()
    parameters = load(args.scenario)
    horizon = float(parameters.get("horizon", 80.0))
    has_numba = kernels.numba_available()
    backend = "numba" if has_numba else "numpy"
    workers = args.batch_workers or batch.default_workers()
    if has_numba:  # compile (or load the cache) outside the timing
        offline_run(dict(parameters, horizon=0.01), numba=True)
        batch_run(dict(parameters, horizon=0.01), backend, 2, 1)
    samples: dict[str, list[float]] = {"floor": [], "offline_python": [], "offline_numba": []}
    for _ in range(args.repeats):
        samples["floor"].append(floor_loop(parameters))
        samples["offline_python"].append(offline_run(parameters, numba=False))
        if has_numba:
            samples["offline_numba"].append(offline_run(parameters, numba=True))
    med = {key: median(values) for key, values in samples.items()}
    # The batch study runs once, over the full horizon (it takes a minute).
    med["batch"] = batch_run(parameters, backend, args.batch_runs, workers)
    coarse = dict(parameters, **{"plant.substeps": COARSE_SUBSTEPS})
    med["batch_coarse"] = batch_run(coarse, backend, args.batch_runs, workers)
    deviation = coarse_step_deviation(parameters, COARSE_SUBSTEPS)
    floor = med["floor"]
    best_offline = med["offline_numba"] if has_numba else med["offline_python"]
    result = {"scenario": args.scenario, "horizon_s": horizon, "numba": has_numba,
              "batch_backend": backend, "batch_runs": args.batch_runs, "batch_workers": workers,
              "batch_coarse_substeps": COARSE_SUBSTEPS,
              "batch_coarse_max_relative_metric_deviation": deviation,
              "floor_wall_s": floor, "medians_s": med, "samples_s": samples,
              "ratios_to_floor": {k: v / floor for k, v in med.items()},
              "target_offline_wall_s": 2.0, "offline_met": best_offline < 2.0,
              "target_batch_per_run_s": 0.020, "batch_met": med["batch"] < 0.020,
              "batch_coarse_met": med["batch_coarse"] < 0.020}

    def row(name: str, key: str, target: str) -> tuple[str, str, str]:
        value = med[key]
        if value != value:  # NaN: not measured
            return (name, "not measured (numba not installed)", target)
        return (name, f"{value:.3f} s ({value / floor:.3f} x floor)", target)

    print_table(f"Offline runner, {args.scenario} ({horizon:g} s simulated, median of "
                f"{args.repeats}; batch: {args.batch_runs} runs of {horizon:g} s, {backend}, "
                f"{workers} processes, metrics included, per run)", [
        row("floor (pure-Python integrate only)", "floor", "-"),
        row("pdsr_offline, pure Python", "offline_python", "< 2 s"),
        row("pdsr_offline, numba kernel", "offline_numba", "< 2 s"),
        row("batch per run, configured substeps", "batch", "< 0.020 s"),
        row(f"batch per run, plant.substeps {COARSE_SUBSTEPS} (metrics within "
            f"{deviation:.1e} relative)", "batch_coarse", "< 0.020 s"),
    ])
    write_result("offline_speed", result)


if __name__ == "__main__":
    main()
