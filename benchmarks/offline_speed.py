"""Offline runner speed against the bare integration floor, same run (no ROS).

Floor: a loop that only integrates the scenario's plant (model variant, disturbance, RK4
substeps, control period) over the horizon in pure Python, replaying a run's torques. Measured
in the same run: ``pdsr_sim.offline.run`` with the pure-Python kernels (``PDSR_NUMBA=0``) and
with numba (if installed), and the batch mode (``pdsr_sim.batch``) per 80 s run, numpy and
numba, extrapolated from ``--batch-runs`` runs over ``--batch-horizon`` s (the cost per run and
simulated second is constant). Median of ``--repeats``.

    python benchmarks/offline_speed.py [--scenario variable_slope] [--repeats 3]
        [--batch-runs 128] [--batch-horizon 4]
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


def batch_run(parameters: dict[str, object], backend: str, runs: int, horizon: float) -> float:
    """Wall time per run, scaled to the scenario's horizon [s]."""
    from pdsr_sim import batch

    short = dict(parameters, horizon=horizon)
    variants = batch.sample_variants(short, runs, seed=0)
    started = time.perf_counter()
    batch.run_batch(short, variants, backend)
    wall = time.perf_counter() - started
    return wall / runs * float(parameters.get("horizon", 80.0)) / horizon


def main() -> None:
    from pdsr_sim import kernels

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="variable_slope")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--batch-runs", type=int, default=128)
    parser.add_argument("--batch-horizon", type=float, default=4.0)
    args = parser.parse_args()
    parameters = load(args.scenario)
    horizon = float(parameters.get("horizon", 80.0))
    has_numba = kernels.numba_available()
    if has_numba:  # compile (or load the cache) outside the timing
        offline_run(dict(parameters, horizon=0.01), numba=True)
        batch_run(parameters, "numba", 2, 0.01)
    samples: dict[str, list[float]] = {"floor": [], "offline_python": [], "offline_numba": [],
                                       "batch_numpy": [], "batch_numba": []}
    for _ in range(args.repeats):
        samples["floor"].append(floor_loop(parameters))
        samples["offline_python"].append(offline_run(parameters, numba=False))
        samples["batch_numpy"].append(batch_run(parameters, "numpy", args.batch_runs,
                                                args.batch_horizon))
        if has_numba:
            samples["offline_numba"].append(offline_run(parameters, numba=True))
            samples["batch_numba"].append(batch_run(parameters, "numba", args.batch_runs,
                                                    args.batch_horizon))
    med = {key: median(values) for key, values in samples.items()}
    floor = med["floor"]
    best_offline = med["offline_numba"] if has_numba else med["offline_python"]
    best_batch = med["batch_numba"] if has_numba else med["batch_numpy"]
    result = {"scenario": args.scenario, "horizon_s": horizon, "numba": has_numba,
              "batch_runs": args.batch_runs, "batch_horizon_s": args.batch_horizon,
              "floor_wall_s": floor, "medians_s": med, "samples_s": samples,
              "ratios_to_floor": {k: v / floor for k, v in med.items()},
              "target_offline_wall_s": 2.0, "offline_met": best_offline < 2.0,
              "target_batch_per_run_s": 0.020, "batch_met": best_batch < 0.020}

    def row(name: str, key: str, target: str) -> tuple[str, str, str]:
        value = med[key]
        if value != value:  # NaN: not measured
            return (name, "not measured (numba not installed)", target)
        return (name, f"{value:.3f} s ({value / floor:.3f} x floor)", target)

    print_table(f"Offline runner, {args.scenario} ({horizon:g} s simulated, median of "
                f"{args.repeats}; batch: {args.batch_runs} runs x {args.batch_horizon:g} s, "
                f"per {horizon:g} s run)", [
        row("floor (pure-Python integrate only)", "floor", "-"),
        row("pdsr_offline, pure Python", "offline_python", "< 2 s"),
        row("pdsr_offline, numba kernel", "offline_numba", "< 2 s"),
        row("batch per run, numpy", "batch_numpy", "< 0.020 s"),
        row("batch per run, numba", "batch_numba", "< 0.020 s"),
    ])
    write_result("offline_speed", result)


if __name__ == "__main__":
    main()
