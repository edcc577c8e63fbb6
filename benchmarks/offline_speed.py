"""Offline runner speed against the bare integration floor, same run (no ROS).

Floor: a loop that only integrates the scenario's plant (model variant, disturbance, RK4
substeps, control period) over the horizon in pure Python, replaying a run's torques. Measured
in the same run: the ``pdsr_offline --scenario S`` command as a process (wall and CPU time,
imports and numba's cache included: the figure a user waits for), beside the process floor
``python -c "import numpy, numba"`` and, with ``--before ROOT``, the command of another
checkout built by scripts/setup.sh (e.g. main before a change; the runs alternate);
``pdsr_studies.offline.run`` in this process with the pure-Python kernels (``PDSR_NUMBA=0``),
with numba and the Python loop (``loop="python"``: ``PlantSimulator`` and the class-based
controller) and with numba's compiled loop (the default), median of ``--repeats``;
``--offline-only`` stops there. Then, once, the Monte Carlo study
(``pdsr_studies.batch.run_study``, as ``pdsr_offline --batch``: ``--batch-runs`` perturbed runs of
the full horizon, metrics included, numba or else numpy, ``--batch-workers`` processes) at the
configured RK4 substeps and at one substep per period, with the metric deviation that costs:
the fused compiled loop (the default with numba), the step-by-step loop with the compiled law
(one law call and one plant call per sample from Python) and the numpy law (the fallback
without numba) on ``--numpy-runs`` runs, and the implicit TSMC (``--implicit-scenario``); and
the CPU time per run of an in-process study (``--numpy-runs`` runs, one process). What
bounds the batch: the CPU time of one RK4 right-hand side of the numba plant (80 000 periods
replayed in one process), times the right-hand sides of a run (4 x substeps x samples), over
the processes: the plant's floor per run; and the same for one sample of the compiled law.
``/proc/loadavg`` is recorded at the start and the end. Memory
per run in flight: the peak of numpy's allocations (tracemalloc) of one in-process chunk at two
chunk sizes and two horizons, per added run, against the stored-series floor (the 4 float64
series per sample an 80 s run stored before). Engines: a ``--dask-runs`` study on a Dask
``LocalCluster`` of ``--batch-workers`` processes against the local pool, wall time (cluster
start included) and whether the results are identical.

    python benchmarks/offline_speed.py [--scenario variable_slope] [--repeats 3]
        [--batch-runs 512] [--numpy-runs 128] [--batch-workers N] [--dask-runs 1024]
        [--implicit-scenario variable_slope_implicit] [--batch-only | --offline-only]
        [--before ROOT]
"""

from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import tempfile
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
    from pdsr_sim.plant_model import make_accelerations, make_disturbance_force
    from pdsr_sim.simulator import PlantConfig, PlantSimulator
    from pdsr_sim.slope_profiles import SlopeProfileConfig, make_slope_profile
    from pdsr_studies.offline import run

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


def offline_run(parameters: dict[str, object], numba: bool, loop: str | None = None) -> float:
    """Wall time of ``pdsr_studies.offline.run`` in this process [s] (``loop``: its own)."""
    from pdsr_studies.offline import run

    os.environ[NUMBA_ENV] = "1" if numba else "0"
    try:
        started = time.perf_counter()
        run(dict(parameters), loop=loop)
        return time.perf_counter() - started
    finally:
        os.environ.pop(NUMBA_ENV, None)


OFFLINE_COMMAND_TARGET_S = 1.0
"""Issue 23: ``pdsr_offline --scenario variable_slope`` (80 s) within 1 s wall, quiet machine."""
IMPORT_FLOOR = ("-c", "import numpy, numba")
"""The process floor of a run on numba: the interpreter, numpy and numba imported."""


def checkout_environment(root: Path) -> dict[str, str]:
    """The environment ``source ROOT/scripts/env.sh`` gives (that checkout's built workspace
    and its ``pdsr_offline`` first on PATH), read once so the timed processes start directly."""
    done = subprocess.run(["bash", "-c", f'source "{root}/scripts/env.sh" >/dev/null && env -0'],
                          capture_output=True, check=True)
    return dict(item.split("=", 1) for item in done.stdout.decode().split("\0") if "=" in item)


def timed_process(command: list[str], env: dict[str, str] | None = None) -> tuple[float, float]:
    """Wall and CPU time (user + system, the child's own) of one process [s]."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    started = time.perf_counter()
    subprocess.run(command, env=env, check=True, stdout=subprocess.DEVNULL)
    wall = time.perf_counter() - started
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def command_runs(scenario: str, repeats: int, before: Path | None
                 ) -> dict[str, dict[str, list[float]]]:
    """Per process kind, the wall and CPU times [s] of ``repeats`` runs, alternating:
    ``command``: this checkout's ``pdsr_offline --scenario SCENARIO``; ``import_floor``:
    :data:`IMPORT_FLOOR`; ``before``: ``before``'s ``pdsr_offline`` (if given)."""
    with tempfile.TemporaryDirectory(prefix="offline_speed_") as tmp:
        kinds: dict[str, tuple[list[str], dict[str, str] | None]] = {
            "command": (["pdsr_offline", "--scenario", scenario, "--out", f"{tmp}/now"], None),
            "import_floor": ([sys.executable, *IMPORT_FLOOR], None)}
        if before is not None:
            kinds["before"] = (["pdsr_offline", "--scenario", scenario, "--out",
                                f"{tmp}/before"], checkout_environment(before))
        for command, env in kinds.values():  # numba's cache written, files in the page cache
            timed_process(command, env)
        times = {kind: {"wall": [], "cpu": []} for kind in kinds}
        for _ in range(repeats):
            for kind, (command, env) in kinds.items():
                wall, cpu = timed_process(command, env)
                times[kind]["wall"].append(wall)
                times[kind]["cpu"].append(cpu)
    return times


def batch_run(parameters: dict[str, object], backend: str, runs: int, workers: int,
              law: str | None = None, scheduler: str | None = None,
              loop: str | None = None) -> tuple[float, list]:
    """Wall time per run of a Monte Carlo study over the full horizon, metrics included [s],
    and the metrics: what ``pdsr_offline --batch RUNS --workers WORKERS [--scheduler ...]``
    spends, without writing the JSON (``law``, ``loop``: those of ``run_batch``)."""
    from pdsr_studies import batch

    started = time.perf_counter()
    variants = batch.sample_variants(parameters, runs, seed=0)
    study = batch.run_study(parameters, variants, backend, workers, scheduler=scheduler,
                            law=law, loop=loop)
    return (time.perf_counter() - started) / runs, study.metrics


def batch_cpu(parameters: dict[str, object], backend: str, runs: int) -> float:
    """CPU time per run of a study in this process (one worker, ``time.process_time``) [s]:
    what a run costs a core, less dependent on the other load of the machine than wall time
    (a core shared with other work still runs slower: caches, hyper-threads)."""
    from pdsr_studies import batch

    variants = batch.sample_variants(parameters, runs, seed=0)
    started = time.process_time()
    batch.run_study(parameters, variants, backend, 1)
    return (time.process_time() - started) / runs


BOUND_PERIODS = 80_000
"""Periods of the plant/law cost measurement (an 80 s run at 1 kHz)."""


def plant_and_law_cost(parameters: dict[str, object]) -> dict[str, float]:
    """CPU time [ns] of one right-hand side of the numba plant and of one compiled law
    sample, in this process: ``BOUND_PERIODS`` periods of the scenario's RK4 at its substeps
    (torque and slope of a prior run replayed, so the trajectory is the real one), and the
    law on the same samples. What a batch run cannot go below: the plant's right-hand sides
    ``4 x substeps x samples`` and one law sample per sample."""
    import numpy as np
    from pdsr_control.parameters import ControllerConfig
    from pdsr_sim.disturbances import sinusoid_parameters
    from pdsr_sim.plant_model import injection_code, robot_constants, variant_code
    from pdsr_sim.simulator import PlantConfig
    from pdsr_studies.offline import run

    from pdsr_control import compiled
    from pdsr_sim import kernels

    config = PlantConfig.from_parameters(parameters)
    series = run(dict(parameters))
    n = min(BOUND_PERIODS, len(series["t"]) - 1)
    torques = np.array(series["applied_torque"][1:n + 1])
    alpha = np.array(series["alpha"][:n])
    state = np.array([series[k][:n] for k in ("phi", "theta", "phi_dot", "theta_dot")])
    rk4 = kernels.forms("numba")["rk4"]
    c = robot_constants(config.robot)
    head = (variant_code(config.model_variant), injection_code(config.disturbance.injection), c)
    disturbance = sinusoid_parameters(config.disturbance)
    period, substeps = config.period, config.substeps
    rk4((*head, 0.0, 0.0, 0.0, 0.0, 0.0, *disturbance), 0.0, 0.0, 0.0, 0.0, period, 1)
    started = time.process_time()
    for i in range(n):
        rk4((*head, i * period, torques[i], alpha[i], 0.0, 0.0, *disturbance), *state[:, i],
            period, substeps)
    plant_ns = (time.process_time() - started) / (n * 4 * substeps) * 1e9
    controller = ControllerConfig.from_parameters(parameters)
    key = compiled.law_key(controller)
    runs = compiled.kernels()[key].runs
    arguments = compiled.law_arguments(controller)
    law_state = np.zeros((compiled.LAW_STATE_ROWS, n))
    out = [np.empty(n) for _ in range(3)]
    valid = np.empty(n, dtype=np.bool_)
    zeros = np.zeros(n)
    # one call over n "runs" (one sample each): the law's own cost, no per-call overhead
    runs(law_state, True, period, True, state[1], state[3], alpha, zeros, zeros, torques,
         *arguments, *out, valid)
    started = time.process_time()
    runs(law_state, False, period, True, state[1], state[3], alpha, zeros, zeros, torques,
         *arguments, *out, valid)
    law_ns = (time.process_time() - started) / n * 1e9
    return {"plant_rhs_ns": plant_ns, "law_sample_ns": law_ns, "substeps": substeps,
            "samples_per_run": len(series["t"])}


MEMORY_RUNS = (64, 512)
MEMORY_HORIZONS_S = (1.0, 2.0)
SERIES_BYTES_PER_SAMPLE = 4 * 8
"""The floor of the memory row: 4 float64 per run and sample, what a run's stored series took."""


def memory_per_run(parameters: dict[str, object], backend: str) -> dict[str, object]:
    """Bytes per run in flight of one in-process chunk: numpy's peak allocations (tracemalloc)
    of ``run_batch`` at ``MEMORY_RUNS`` runs, per added run, at each of ``MEMORY_HORIZONS_S``
    (the same at both horizons: O(1) in the run's length)."""
    import tracemalloc

    from pdsr_sim import kernels
    from pdsr_studies import batch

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
    from pdsr_studies import batch

    def metrics(p: dict[str, object]) -> dict[str, float | None]:
        return batch.run_study(p, [{}]).metrics[0]  # one run with the actuator limits of ``p``

    fine, coarse = metrics(parameters), metrics(dict(parameters, **{"plant.substeps": substeps}))
    return max(abs(coarse[k] - v) / max(abs(v), 1e-300) for k, v in fine.items()
               if v is not None)


def offline_rows(med: dict[str, float], floor: float) -> list[tuple[str, str, str]]:
    """The table rows of the single-run measurements (absent ones: not measured)."""
    def row(name: str, key: str, target: str) -> tuple[str, str, str]:
        if key not in med:
            return (name, "not measured", target)
        value = med[key]
        text = f"{value:.3f} s ({value / floor:.4f} x floor)"
        if f"{key}_cpu" in med:
            text += f", CPU {med[key + '_cpu']:.3f} s"
        return (name, text, target)

    return [
        row("floor (pure-Python integrate only)", "floor", "-"),
        row("pdsr_offline command (process: imports, numba cache, run, files)",
            "process_command", f"<= {OFFLINE_COMMAND_TARGET_S:g} s"),
        row("the same command of --before ROOT", "process_before", "-"),
        row("process floor: python -c 'import numpy, numba'", "process_import_floor", "-"),
        row("pdsr_offline run in-process, pure Python", "offline_python", "< 2 s"),
        row("pdsr_offline run in-process, numba plant, Python loop", "offline_numba_python_loop",
            "-"),
        row("pdsr_offline run in-process, numba compiled loop (default)", "offline_numba",
            "< 2 s"),
    ]


def report_offline(args: argparse.Namespace, parameters: dict[str, object], has_numba: bool,
                   load_start: tuple[float, float, float], med: dict[str, float],
                   samples: dict[str, list[float]]) -> None:
    """Print and save the single-run measurements (``--offline-only``)."""
    horizon = float(parameters.get("horizon", 80.0))
    floor = med["floor"]
    result = {"scenario": args.scenario, "horizon_s": horizon, "numba": has_numba,
              "repeats": args.repeats, "before": str(args.before) if args.before else None,
              "loadavg_start": load_start, "loadavg_end": os.getloadavg(),
              "floor_wall_s": floor, "medians_s": med, "samples_s": samples,
              "ratios_to_floor": {k: v / floor for k, v in med.items()},
              "target_offline_command_wall_s": OFFLINE_COMMAND_TARGET_S,
              "offline_command_met": med.get("process_command", float("inf"))
              <= OFFLINE_COMMAND_TARGET_S}
    print_table(f"Offline runner, {args.scenario} ({horizon:g} s simulated, median of "
                f"{args.repeats}; load {load_start[0]:.1f} -> {result['loadavg_end'][0]:.1f})",
                offline_rows(med, floor))
    write_result("offline_speed", result)


def main() -> None:
    from pdsr_sim import kernels
    from pdsr_studies import batch

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="variable_slope")
    parser.add_argument("--implicit-scenario", default="variable_slope_implicit")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--batch-runs", type=int, default=512)
    parser.add_argument("--numpy-runs", type=int, default=128,
                        help="runs of the slower batch rows (numpy law, step loop)")
    parser.add_argument("--batch-only", action="store_true",
                        help="skip the single-run rows and the Dask comparison (the floor "
                             "is still measured, once per repeat)")
    parser.add_argument("--offline-only", action="store_true",
                        help="only the single-run rows: the command, its floors, in-process")
    parser.add_argument("--before", type=Path, default=None, metavar="ROOT",
                        help="also time ROOT's pdsr_offline (a checkout built by setup.sh)")
    parser.add_argument("--batch-workers", type=int, default=None,
                        help="processes of the batch study (default: the CPUs available)")
    parser.add_argument("--dask-runs", type=int, default=1024,
                        help="runs of the LocalCluster vs local pool comparison (0: skip)")
    args = parser.parse_args()
    load_start = os.getloadavg()
    parameters = load(args.scenario)
    horizon = float(parameters.get("horizon", 80.0))
    has_numba = kernels.numba_available()
    backend = "numba" if has_numba else "numpy"
    workers = args.batch_workers or batch.default_workers()
    coarse = dict(parameters, **{"plant.substeps": COARSE_SUBSTEPS})
    implicit = load(args.implicit_scenario)
    commands = {} if args.batch_only else command_runs(args.scenario, args.repeats,
                                                         args.before)
    if has_numba:  # compile (or load the cache) outside the timing
        offline_run(dict(parameters, horizon=0.01), numba=True)
        offline_run(dict(parameters, horizon=0.01), numba=True, loop="python")
        if not args.offline_only:
            for p, loop in ((parameters, None), (parameters, "steps"), (implicit, None)):
                batch_run(dict(p, horizon=0.01), backend, 2, 1, loop=loop)
    samples: dict[str, list[float]] = {"floor": [], "offline_python": [], "offline_numba": [],
                                       "offline_numba_python_loop": []}
    for _ in range(args.repeats):
        samples["floor"].append(floor_loop(parameters))
        if not args.batch_only:
            samples["offline_python"].append(offline_run(parameters, numba=False))
            if has_numba:
                samples["offline_numba"].append(offline_run(parameters, numba=True))
                samples["offline_numba_python_loop"].append(
                    offline_run(parameters, numba=True, loop="python"))
    for kind, times in commands.items():
        samples[f"process_{kind}"] = times["wall"]
        samples[f"process_{kind}_cpu"] = times["cpu"]
    med = {key: median(values) for key, values in samples.items() if values}
    if args.offline_only:
        report_offline(args, parameters, has_numba, load_start, med, samples)
        return
    # The batch studies run once each, over the full horizon (a minute or two each).
    med["batch"], _ = batch_run(parameters, backend, args.batch_runs, workers)
    med["batch_coarse"], _ = batch_run(coarse, backend, args.batch_runs, workers)
    med["batch_implicit"], _ = batch_run(implicit, backend, args.batch_runs, workers)
    med["batch_numpy_law"], _ = batch_run(parameters, backend, args.numpy_runs, workers,
                                          law="numpy")
    med["batch_coarse_numpy_law"], _ = batch_run(coarse, backend, args.numpy_runs, workers,
                                                 law="numpy")
    if has_numba:
        med["batch_coarse_steps_loop"], _ = batch_run(coarse, backend, args.numpy_runs,
                                                      workers, loop="steps")
    med["batch_cpu_1_process"] = batch_cpu(parameters, backend, args.numpy_runs)
    med["batch_coarse_cpu_1_process"] = batch_cpu(coarse, backend, args.numpy_runs)
    cost = plant_and_law_cost(parameters) if has_numba else {}
    if cost:
        rhs_per_run = 4 * cost["substeps"] * cost["samples_per_run"]
        cost["plant_cpu_per_run_s"] = rhs_per_run * cost["plant_rhs_ns"] * 1e-9
        cost["law_cpu_per_run_s"] = cost["samples_per_run"] * cost["law_sample_ns"] * 1e-9
        cost["bound_per_run_s"] = (cost["plant_cpu_per_run_s"] + cost["law_cpu_per_run_s"]
                                   ) / workers
        cost["rhs_per_run"] = rhs_per_run
    deviation = coarse_step_deviation(parameters, COARSE_SUBSTEPS)
    memory = memory_per_run(parameters, backend)
    samples_80 = round(horizon * float(parameters.get("control_rate_hz", 1000.0))) + 1
    series_floor = SERIES_BYTES_PER_SAMPLE * samples_80
    engines: dict[str, object] = {"runs": 0 if args.batch_only else args.dask_runs}
    if engines["runs"]:
        pool_wall, pool_metrics = batch_run(parameters, backend, args.dask_runs, workers)
        dask_wall, dask_metrics = batch_run(parameters, backend, args.dask_runs, workers,
                                            scheduler="local")
        engines.update(pool_per_run_s=pool_wall, dask_local_per_run_s=dask_wall,
                       dask_over_pool=dask_wall / pool_wall,
                       identical=dask_metrics == pool_metrics, target_ratio=1.3,
                       met=dask_wall / pool_wall <= 1.3 and dask_metrics == pool_metrics)
    floor = med["floor"]
    best_offline = med["offline_numba"] if has_numba else med["offline_python"]
    result = {"scenario": args.scenario, "implicit_scenario": args.implicit_scenario,
              "horizon_s": horizon, "numba": has_numba,
              "batch_backend": backend, "batch_runs": args.batch_runs,
              "numpy_runs": args.numpy_runs, "batch_workers": workers,
              "loadavg_start": load_start, "loadavg_end": os.getloadavg(),
              "batch_coarse_substeps": COARSE_SUBSTEPS,
              "batch_coarse_max_relative_metric_deviation": deviation,
              "floor_wall_s": floor, "medians_s": med, "samples_s": samples,
              "ratios_to_floor": {k: v / floor for k, v in med.items()},
              "bound": cost,
              "target_offline_wall_s": 2.0, "offline_met": best_offline < 2.0,
              "target_offline_command_wall_s": OFFLINE_COMMAND_TARGET_S,
              "offline_command_met": med.get("process_command", float("inf"))
              <= OFFLINE_COMMAND_TARGET_S,
              "target_batch_per_run_s": 0.020, "batch_met": med["batch"] < 0.020,
              "batch_coarse_met": med["batch_coarse"] < 0.020,
              "memory": {**memory, "stored_series_floor_bytes": series_floor,
                         "ratio_to_floor": memory["bytes_per_run"] / series_floor,
                         "target_bytes": 10_000, "met": memory["bytes_per_run"] <= 10_000},
              "engines": engines}

    def row(name: str, key: str, target: str) -> tuple[str, str, str]:
        value = med.get(key, float("nan"))
        if value != value:  # NaN: not measured
            return (name, "not measured", target)
        return (name, f"{1e3 * value:.1f} ms ({value / floor:.5f} x floor)", target)

    substeps = int(parameters.get("plant.substeps", 10))
    rows = [
        *offline_rows(med, floor),
        row(f"batch per run, {substeps} substeps (fused compiled loop)", "batch", "< 20 ms"),
        row(f"batch per run, plant.substeps {COARSE_SUBSTEPS} (metrics within "
            f"{deviation:.1e} relative)", "batch_coarse", "< 20 ms"),
        row(f"batch per run, {args.implicit_scenario}", "batch_implicit", "-"),
        row(f"batch per run, {substeps} substeps, numpy law (fallback)", "batch_numpy_law",
            "-"),
        row(f"batch per run, plant.substeps {COARSE_SUBSTEPS}, numpy law (fallback)",
            "batch_coarse_numpy_law", "-"),
        row(f"batch per run, plant.substeps {COARSE_SUBSTEPS}, compiled law, step loop",
            "batch_coarse_steps_loop", "-"),
        row(f"batch CPU per run, 1 process, {substeps} substeps", "batch_cpu_1_process", "-"),
        row(f"batch CPU per run, 1 process, plant.substeps {COARSE_SUBSTEPS}",
            "batch_coarse_cpu_1_process", "-"),
        ("batch memory per run in flight",
         f"{memory['bytes_per_run']:.0f} B ({memory['bytes_per_run'] / series_floor:.5f} x "
         f"the {series_floor / 1e6:.2f} MB stored series)", "<= 10 kB"),
    ]
    if cost:
        rows.append(("bound: plant RK4 right-hand side / law sample (CPU, 1 process)",
                     f"{cost['plant_rhs_ns']:.1f} ns x {cost['rhs_per_run'] / 1e6:.2f} M = "
                     f"{1e3 * cost['plant_cpu_per_run_s']:.0f} ms; {cost['law_sample_ns']:.0f} "
                     f"ns x {cost['samples_per_run']} = {1e3 * cost['law_cpu_per_run_s']:.0f} "
                     f"ms; / {workers} processes = {1e3 * cost['bound_per_run_s']:.1f} ms per "
                     "run", "-"))
    if engines["runs"]:
        rows.append((f"{args.dask_runs} runs: Dask LocalCluster / local pool",
                     f"{engines['dask_over_pool']:.2f} ({1e3 * engines['dask_local_per_run_s']:.1f}"
                     f" vs {1e3 * engines['pool_per_run_s']:.1f} ms per run), identical: "
                     f"{engines['identical']}", "<= 1.3, identical"))
    print_table(f"Offline runner, {args.scenario} ({horizon:g} s simulated, median of "
                f"{args.repeats}; batch: {args.batch_runs} runs of {horizon:g} s "
                f"({args.numpy_runs} for the numpy-law and step-loop rows), {backend}, "
                f"{workers} processes, metrics included, per run; load "
                f"{load_start[0]:.1f} -> {result['loadavg_end'][0]:.1f})", rows)
    write_result("offline_speed", result)


if __name__ == "__main__":
    main()
