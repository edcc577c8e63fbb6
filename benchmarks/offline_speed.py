"""Offline runner speed against the bare integration floor, same run (no ROS).

Floor: a loop that only integrates the scenario's plant (model variant, disturbance, RK4
substeps, control period) over the horizon with a constant torque and slope sample. Measured:
``pdsr_sim.offline.run`` of the same scenario (TSMC). Median of ``--repeats``; the numbers are
wall time per simulated second and the ratio to the floor.

    python benchmarks/offline_speed.py [--scenario variable_slope] [--repeats 3]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import BASE_FILES, CONFIG, median, print_table, write_result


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
    sim = PlantSimulator(config)
    acc, dist, force = sim._accelerations, sim._disturbance, sim._disturbance_force
    state = sim.state
    started = time.perf_counter()
    for n, (torque, slope) in enumerate(zip(torques, slopes, strict=True)):
        state = rk4_period(acc, state, n * period, period, substeps, torque, slope.alpha,
                           slope.alpha_dot, slope.alpha_ddot, dist, force)
    return time.perf_counter() - started


def offline_run(parameters: dict[str, object]) -> float:
    from pdsr_sim.offline import run

    started = time.perf_counter()
    run(dict(parameters))
    return time.perf_counter() - started


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="variable_slope")
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    parameters = load(args.scenario)
    horizon = float(parameters.get("horizon", 80.0))
    floors, runs = [], []
    for _ in range(args.repeats):
        floors.append(floor_loop(parameters))
        runs.append(offline_run(parameters))
    floor, offline = median(floors), median(runs)
    result = {"scenario": args.scenario, "horizon_s": horizon,
              "floor_wall_s": floor, "offline_wall_s": offline,
              "floor_wall_per_sim_s": floor / horizon, "offline_wall_per_sim_s": offline / horizon,
              "ratio_to_floor": offline / floor, "floors": floors, "runs": runs,
              "target_offline_wall_s": 2.0, "met": offline < 2.0}
    print_table(f"Offline runner, {args.scenario} ({horizon:g} s simulated, median of "
                f"{args.repeats})", [
        ("floor (integrate only)", f"{floor:.2f} s ({1e3 * floor / horizon:.1f} ms/sim s)", "-"),
        ("pdsr_offline run", f"{offline:.2f} s ({1e3 * offline / horizon:.1f} ms/sim s)",
         "< 2 s"),
        ("run / floor", f"{offline / floor:.2f}", "-"),
    ])
    write_result("offline_speed", result)


if __name__ == "__main__":
    main()
