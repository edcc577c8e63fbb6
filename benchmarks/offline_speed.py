"""Offline runner speed against the bare integration floor, same run (no ROS).

Floor: a loop that only integrates the scenario's plant (model variant, disturbance, RK4
substeps, control period) over the horizon in pure Python, replaying a run's torques. Measured
in the same run: ``pdsr_sim.offline.run`` with the pure-Python kernels (``PDSR_NUMBA=0``) and
with numba (if installed), median of ``--repeats``; and once, the Monte Carlo study
(``pdsr_sim.batch.run_study``, as ``pdsr_offline --batch``: ``--batch-runs`` perturbed runs of
the full horizon, metrics included, numba or else numpy, ``--batch-workers`` processes) at the
configured RK4 substeps and at one substep per period, with the metric deviation that costs,
and at one substep with the numpy law (the fallback without numba) for the law's share. Memory
per run in flight: the peak of numpy's allocations (tracemalloc) of one in-process chunk at two
chunk sizes and two horizons, per added run, against the stored-series floor (the 4 float64
series per sample an 80 s run stored before). Engines: a ``--dask-runs`` study on a Dask
``LocalCluster`` of ``--batch-workers`` processes against the local pool, wall time (cluster
start included) and whether the results are identical.

    python benchmarks/offline_speed.py [--scenario variable_slope] [--repeats 3]
        [--batch-runs 512] [--batch-workers N] [--dask-runs 1024]
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import CONFIG, base_files, median, print_table, write_result

NUMBA_ENV = "PDSR_NUMBA"
COARSE_SUBSTEPS = 1
"""The batch is also timed with one RK4 step per control period (1 ms at 1 kHz)."""


def load(scenario: str) -> dict[str, object]:
    from pdsr_sim.config_files import load_parameter_files

    return load_parameter_files([*base_files(), CONFIG / "scenarios" / f"{scenario}.yaml"])


def floor_loop(parameters: dict[str, object]) -> float:
    """Wall time of integrating the plant alone over the horizon [s].

    Same model, disturbance, step and trajectory as the run: the torques and slope samples of
    a prior offline run are replayed (a made-up constant torque lets theta run away, and
    ``math.sin`` of large arguments is slower, so the floor would not be comparable)."""
    from pdsr_sim.disturbances import make_disturbance
    from pdsr_sim.integrator import rk4_period
    from pdsr_sim.offline import run
    from pdsr_sim.plant_model import make_accelerations, make_disturbance_force
    from pdsr_sim.simulator import PlantConfig, PlantSimulator
    from pdsr_sim.slope_profiles import SlopeProfileConfig, make_slope_profile

    config = PlantConfig.from_parameters(parameters)
    profile = make_slope_profile(SlopeProfileConfig.from_parameters(parameters))
    torques = run(dict(parameters))["applied_torque"][1:]
    period, substeps = config.period, config.substeps
    slopes = [profile(n * period) for n in range(config.horizon_steps)]
    sim = PlantSimulator(config, backend="python")
    acc = make_accelerations(config.robot, config.model_variant)
    dist = make_disturbance(config.disturbance)
    force = make_disturbance_force(config.robot, config.disturbance.injection)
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


def batch_run(parameters: dict[str, object], backend: str, runs: int, workers: int,
              law: str | None = None, scheduler: str | None = None) -> tuple[float, list]:
    """Wall time per run of a Monte Carlo study over the full horizon, metrics included [s],
    and the metrics: what ``pdsr_offline --batch RUNS --workers WORKERS [--scheduler ...]``
    spends, without writing the JSON."""
    from pdsr_sim import batch

    started = time.perf_counter()
    variants = batch.sample_variants(parameters, runs, seed=0)
    study = batch.run_study(parameters, variants, backend, workers, scheduler=scheduler,
                            law=law)
    return (time.perf_counter() - started) / runs, study.metrics


MEMORY_RUNS = (64, 512)
MEMORY_HORIZONS_S = (1.0, 2.0)
SERIES_BYTES_PER_SAMPLE = 4 * 8
"""The floor of the memory row: 4 float64 per run and sample, what a run's stored series took."""


def memory_per_run(parameters: dict[str, object], backend: str) -> dict[str, object]:
    """Bytes per run in flight of one in-process chunk: numpy's peak allocations (tracemalloc)
    of ``run_batch`` at ``MEMORY_RUNS`` runs, per added run, at each of ``MEMORY_HORIZONS_S``
    (the same at both horizons: O(1) in the run's length)."""
    import tracemalloc

    from pdsr_sim import batch, kernels

    if kernels.numba_available():  # as in a study's process: one numba thread
        import numba

        numba.set_num_threads(1)

    per_run = {}
    for horizon in MEMORY_HORIZONS_S:
        peaks = []
        for runs in MEMORY_RUNS:
            short = dict(parameters, horizon=horizon)
            variants = batch.sample_variants(short, runs, seed=0)
            tracemalloc.start()
            batch.run_batch(short, variants, backend)
            peaks.append(tracemalloc.get_traced_memory()[1])
            tracemalloc.stop()
        per_run[horizon] = (peaks[1] - peaks[0]) / (MEMORY_RUNS[1] - MEMORY_RUNS[0])
    return {"bytes_per_run_by_horizon_s": per_run, "bytes_per_run": max(per_run.values())}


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
    parser.add_argument("--dask-runs", type=int, default=1024,
                        help="runs of the LocalCluster vs local pool comparison (0: skip)")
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
    # The batch studies run once each, over the full horizon (a minute or two each).
    med["batch"], _ = batch_run(parameters, backend, args.batch_runs, workers)
    coarse = dict(parameters, **{"plant.substeps": COARSE_SUBSTEPS})
    med["batch_coarse"], _ = batch_run(coarse, backend, args.batch_runs, workers)
    med["batch_coarse_numpy_law"], _ = batch_run(coarse, backend, args.batch_runs, workers,
                                                 law="numpy")
    deviation = coarse_step_deviation(parameters, COARSE_SUBSTEPS)
    memory = memory_per_run(parameters, backend)
    samples_80 = round(horizon * float(parameters.get("control_rate_hz", 1000.0))) + 1
    series_floor = SERIES_BYTES_PER_SAMPLE * samples_80
    engines: dict[str, object] = {"runs": args.dask_runs}
    if args.dask_runs:
        pool_wall, pool_metrics = batch_run(parameters, backend, args.dask_runs, workers)
        dask_wall, dask_metrics = batch_run(parameters, backend, args.dask_runs, workers,
                                            scheduler="local")
        engines.update(pool_per_run_s=pool_wall, dask_local_per_run_s=dask_wall,
                       dask_over_pool=dask_wall / pool_wall,
                       identical=dask_metrics == pool_metrics, target_ratio=1.3,
                       met=dask_wall / pool_wall <= 1.3 and dask_metrics == pool_metrics)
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
              "batch_coarse_met": med["batch_coarse"] < 0.020,
              "memory": {**memory, "stored_series_floor_bytes": series_floor,
                         "ratio_to_floor": memory["bytes_per_run"] / series_floor,
                         "target_bytes": 10_000, "met": memory["bytes_per_run"] <= 10_000},
              "engines": engines}

    def row(name: str, key: str, target: str) -> tuple[str, str, str]:
        value = med[key]
        if value != value:  # NaN: not measured
            return (name, "not measured (numba not installed)", target)
        return (name, f"{value:.3f} s ({value / floor:.4f} x floor)", target)

    rows = [
        row("floor (pure-Python integrate only)", "floor", "-"),
        row("pdsr_offline, pure Python", "offline_python", "< 2 s"),
        row("pdsr_offline, numba kernel", "offline_numba", "< 2 s"),
        row("batch per run, configured substeps", "batch", "< 0.020 s"),
        row(f"batch per run, plant.substeps {COARSE_SUBSTEPS} (metrics within "
            f"{deviation:.1e} relative)", "batch_coarse", "< 0.020 s"),
        row(f"batch per run, plant.substeps {COARSE_SUBSTEPS}, numpy law (fallback)",
            "batch_coarse_numpy_law", "-"),
        ("batch memory per run in flight",
         f"{memory['bytes_per_run']:.0f} B ({memory['bytes_per_run'] / series_floor:.5f} x "
         f"the {series_floor / 1e6:.2f} MB stored series)", "<= 10 kB"),
    ]
    if args.dask_runs:
        rows.append((f"{args.dask_runs} runs: Dask LocalCluster / local pool",
                     f"{engines['dask_over_pool']:.2f} ({1e3 * engines['dask_local_per_run_s']:.1f}"
                     f" vs {1e3 * engines['pool_per_run_s']:.1f} ms per run), identical: "
                     f"{engines['identical']}", "<= 1.3, identical"))
    print_table(f"Offline runner, {args.scenario} ({horizon:g} s simulated, median of "
                f"{args.repeats}; batch: {args.batch_runs} runs of {horizon:g} s, {backend}, "
                f"{workers} processes, metrics included, per run)", rows)
    write_result("offline_speed", result)


if __name__ == "__main__":
    main()
