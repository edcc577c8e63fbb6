"""Cost of the sensor model (``sensor.*``): offline per step and in the lockstep node graph.

Each repeat, interleaved so that a change of load hits both alike:

1. offline: ``pdsr_offline``'s loop (:func:`pdsr_studies.offline.run`) over ``--horizon`` simulated
   seconds of the variable_slope scenario, sensor model off (the floor) and on (noise on all
   four channels, quantization, a delay of one period);
2. the reading alone: :meth:`pdsr_sim.sensors.Sensor.read` per call against
   :meth:`pdsr_sim.simulator.PlantSimulator.step` per call (the plant's own cost per step);
3. graph (unless ``--offline-only``): the lockstep graph of benchmarks/lockstep_throughput.py
   with the model off and on (on: one more PlantState per step, ``plant_truth``, published by
   the plant and taken by the recorder).

Results as ratios to the floor of the same repeat.

    python benchmarks/sensor_cost.py [--repeats 3] [--horizon 8] [--domain 44] [--offline-only]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import CONFIG, median, print_table, write_result

SENSOR_ON = {"sensor.seed": 1, "sensor.theta_noise_std": 2e-4,
             "sensor.theta_dot_noise_std": 5e-3, "sensor.phi_noise_std": 1e-3,
             "sensor.phi_dot_noise_std": 1e-2, "sensor.quantization_step": 1e-4,
             "sensor.delay_periods": 1}
"""The model with every part on."""
CALLS = 200_000
"""Calls of read() and step() timed per repeat."""


def offline_wall(horizon: float, sensors: bool) -> float:
    """Wall time [s] of pdsr_offline's loop over ``horizon`` simulated seconds."""
    from pdsr_sim.config_files import load_parameter_files
    from pdsr_studies.offline import parameter_files, resolve_scenario, run

    files = parameter_files(CONFIG, resolve_scenario("variable_slope", CONFIG), [])
    parameters = {**load_parameter_files(files), "horizon": horizon,
                  **(SENSOR_ON if sensors else {})}
    started = time.perf_counter()
    run(parameters)
    return time.perf_counter() - started


def per_call_us() -> tuple[float, float]:
    """(Sensor.read, PlantSimulator.step) per call [us]."""
    from pdsr_sim.sensors import Sensor, SensorConfig
    from pdsr_sim.simulator import PlantConfig, PlantSimulator
    from pdsr_sim.slope_profiles import SlopeSample

    sensor = Sensor(SensorConfig.from_parameters(SENSOR_ON))
    started = time.perf_counter()
    for n in range(CALLS):
        sensor.read(1e-3 * n, 0.5, 2e-3 * n, 0.1)
    read = time.perf_counter() - started
    sim = PlantSimulator(PlantConfig())
    slope = SlopeSample(0.0, 0.3, 0.0, 0.0)
    started = time.perf_counter()
    for _ in range(CALLS):
        sim.step(0.5, slope)
    step = time.perf_counter() - started
    return 1e6 * read / CALLS, 1e6 * step / CALLS


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--horizon", type=float, default=8.0, help="simulated seconds per run")
    parser.add_argument("--domain", type=int, default=44)
    parser.add_argument("--offline-only", action="store_true")
    args = parser.parse_args()
    offline_wall(0.1, True)  # warm-up: imports, numba's cache, the first allocations
    runs = []
    for i in range(args.repeats):
        run: dict[str, object] = {}
        off, on = offline_wall(args.horizon, False), offline_wall(args.horizon, True)
        run["offline_wall_s"] = {"off": off, "on": on, "ratio": on / off}
        read, step = per_call_us()
        run["per_call_us"] = {"sensor_read": read, "plant_step": step, "ratio": read / step}
        if not args.offline_only:
            from lockstep_throughput import graph

            graphs = {}
            for name, extra in (("off", {}), ("on", SENSOR_ON)):
                with tempfile.TemporaryDirectory(prefix="pdsr-sensor-") as tmp:
                    graphs[name] = graph(args.horizon, args.domain, Path(tmp), extra=extra)
            run["graph"] = {**graphs, "ratio": graphs["on"]["steps_per_s"]
                            / graphs["off"]["steps_per_s"]}
        runs.append(run)
        print(f"repeat {i}: {run}", file=sys.stderr)

    def med(*path: str) -> float:
        values = []
        for r in runs:
            value: object = r
            for key in path:
                value = value[key]  # type: ignore[index]
            values.append(float(value))  # type: ignore[arg-type]
        return median(values)

    rows = [
        ("offline loop, model off (floor)", f"{med('offline_wall_s', 'off'):.2f} s", "-"),
        ("offline loop, model on", f"{med('offline_wall_s', 'on'):.2f} s "
         f"(x{med('offline_wall_s', 'ratio'):.3f})", "-"),
        ("Sensor.read / PlantSimulator.step", f"{med('per_call_us', 'sensor_read'):.2f} / "
         f"{med('per_call_us', 'plant_step'):.2f} us (x{med('per_call_us', 'ratio'):.2f})", "-"),
    ]
    summary = {key: med(*key.split("/")) for key in (
        "offline_wall_s/off", "offline_wall_s/on", "offline_wall_s/ratio",
        "per_call_us/sensor_read", "per_call_us/plant_step", "per_call_us/ratio")}
    if not args.offline_only:
        rows += [("lockstep graph, model off (floor)",
                  f"{median([r['graph']['off']['steps_per_s'] for r in runs]):.0f} steps/s", "-"),
                 ("lockstep graph, model on",
                  f"{median([r['graph']['on']['steps_per_s'] for r in runs]):.0f} steps/s "
                  f"(x{med('graph', 'ratio'):.3f})", "-")]
        summary["graph/ratio"] = med("graph", "ratio")
    print_table(f"Sensor model cost (median of {len(runs)}, {args.horizon:g} s simulated)", rows)
    write_result("sensor_cost", {"summary": summary, "runs": runs, "horizon_s": args.horizon,
                                 "sensor": SENSOR_ON})


if __name__ == "__main__":
    main()
