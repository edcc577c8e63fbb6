"""pdsr_offline: one run of plant + slope + controller in one process, no ROS (deterministic).

``pdsr_offline --scenario NAME|PATH [--controller NAME] [--duration S] --out DIR
[--params-file FILE ...] [--config-dir DIR]``

Executes exactly the lockstep protocol of docs/architecture.md with the same core objects as
the nodes: for ``n = 0, 1, ...``: slope sample at ``t_n = n Ts``; ``PlantSample`` at ``t_n``;
controller update; stop at the horizon (the sample at the horizon is the last one, as in a
lockstep bag); else integrate ``[t_n, t_{n+1}]`` with the command. So a lockstep bag and an
offline run give the same numbers. With the sensor model on (``sensor.*``) the controller gets
the sensor reading (``plant_state``) and the metrics are taken on the true state
(``plant_truth``), as ``pdsr_plot`` does with a bag.

Parameter layering (later overrides earlier): the base files listed in ``config/layers.txt``
(``run.yaml``, ``robot.yaml``, ...), the scenario (``config/scenarios/NAME.yaml`` or a path),
each ``--params-file``, then ``--duration`` (-> ``horizon``) and ``--controller``
(-> ``controller``). A key that no component of the project declares is refused (one line
naming it and the closest known key). Writes ``DIR/metrics.json``
(:mod:`pdsr_studies.metrics`, error = theta - controller equilibrium, limits = actuator) and
``DIR/parameters.yaml`` (the merged parameters), and with ``--bag`` ``DIR/bag``: a rosbag2
MCAP bag of the same topics, stamps and seqs as a recorded lockstep run. Exit codes: 0 ok,
1 output not writable, 2 bad arguments/parameters/files (always a one-line error, never a
traceback).

Studies (:mod:`pdsr_studies.batch`): ``--batch N`` (Monte Carlo) and/or ``--sweep
NAME=START:STOP:COUNT`` (grid) write ``DIR/batch.json`` and ``DIR/batch.csv`` (one row per
run), on ``--workers`` local processes or on a Dask cluster (``--scheduler local`` or
``tcp://HOST:PORT``); progress on stderr; ``--keep-series I,J`` also writes those runs'
series to ``DIR/series/run_I.npz``. Ctrl-C stops a study, writes the runs that finished and
exits 130.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import yaml
from pdsr_common.config_files import base_config_files, check_parameter_files
from pdsr_common.parameter_registry import check_known
from pdsr_sim.simulator import PlantConfig, PlantSimulator
from pdsr_sim.slope_profiles import SlopeProfileConfig, make_slope_profile, validate_profile

EXIT_OK = 0
EXIT_FAILURE = 1
EXIT_USAGE = 2


def default_config_dir() -> Path:
    """``$PDSR_ROOT/config`` (set by scripts/env.sh), else ``./config``."""
    root = os.environ.get("PDSR_ROOT")
    return Path(root) / "config" if root else Path.cwd() / "config"


def resolve_scenario(scenario: str, config_dir: Path) -> Path:
    """A path to an existing file, or ``config_dir/scenarios/NAME.yaml``."""
    path = Path(scenario)
    if path.is_file():
        return path
    named = config_dir / "scenarios" / f"{scenario}.yaml"
    if named.is_file():
        return named
    known = sorted(p.stem for p in (config_dir / "scenarios").glob("*.yaml"))
    raise FileNotFoundError(f"no scenario '{scenario}' (neither a file nor {named}; known: "
                            f"{', '.join(known) or 'none'})")


def parameter_files(config_dir: Path, scenario: Path | None,
                    extra: Sequence[str]) -> list[Path]:
    """The layered list of parameter files of a run."""
    files = base_config_files(config_dir)
    if scenario is not None:
        files.append(scenario)
    return files + [Path(p) for p in extra]


LOOPS = ("compiled", "python")
"""``compiled``: the whole run in one numba call (:mod:`pdsr_studies.offline_loop`); ``python``:
``PlantSimulator`` and the class-based controller stepped from Python, as the nodes run them."""


def run(parameters: dict[str, Any], bag_path: Path | None = None,
        loop: str | None = None) -> dict[str, list[float]]:
    """Run the closed loop over the horizon; return the per-sample series.

    ``theta``, ``theta_dot``, ``phi``, ``phi_dot``, ``x`` and ``error`` are the true state's;
    ``*_measured`` what the sensors reported to the controller (the same without a sensor model).

    With ``bag_path``, every step also goes into a bag in the layout of a recorded lockstep
    run (:mod:`pdsr_studies.offline_bag`). ``loop`` (one of :data:`LOOPS`): default
    ``compiled`` where :func:`pdsr_studies.offline_loop.unsupported` allows, else ``python``;
    both give the same series bit for bit. Raises ``ValueError`` for a bad parameter, a key
    that no component declares, an impossible slope profile or a ``compiled`` loop that cannot
    run the configuration, ``BagError`` when the bag cannot be written (e.g. it exists).
    """
    from pdsr_control.controller_base import Measurement
    from pdsr_control.controllers import make_controller
    from pdsr_control.parameters import ControllerConfig

    check_known(parameters)
    plant_config = PlantConfig.from_parameters(parameters)
    profile = make_slope_profile(SlopeProfileConfig.from_parameters(parameters))
    for warning in validate_profile(profile, plant_config.robot, plant_config.actuator,
                                    plant_config.horizon):
        print(f"pdsr_offline: warning: {warning}", file=sys.stderr)
    controller_config = ControllerConfig.from_parameters(parameters)
    if controller_config.control_rate_hz != plant_config.control_rate_hz:
        raise ValueError(f"the controller's control_rate_hz ({controller_config.control_rate_hz}) "
                         f"differs from the plant's ({plant_config.control_rate_hz})")
    controller = make_controller(controller_config)
    if loop not in (None, *LOOPS):
        raise ValueError(f"unknown offline loop {loop!r} (one of {', '.join(LOOPS)})")
    if loop != "python":
        from pdsr_studies import offline_loop

        reason = offline_loop.unsupported(plant_config, controller_config, bag_path is not None)
        if reason is None:
            return offline_loop.run_series(plant_config, controller_config, profile)
        if loop == "compiled":
            raise ValueError(f"the compiled offline loop does not run {reason}")
    sim = PlantSimulator(plant_config)
    bag = None
    if bag_path is not None:
        from pdsr_studies.offline_bag import OfflineBag

        bag = OfflineBag(bag_path, parameters, plant_config.control_rate_hz,
                         truth=sim.sensors_enabled)
    measured_keys = ("theta", "theta_dot", "phi", "phi_dot")
    series: dict[str, list[float]] = {key: [] for key in (
        "t", "theta", "theta_dot", "alpha", "phi", "phi_dot", "x", "applied_torque", "error",
        "equilibrium", "torque", "torque_unsaturated",
        *(f"{key}_measured" for key in measured_keys))}
    while True:
        slope = profile(sim.t)
        sample = sim.sample(slope)
        truth = sim.true_sample(slope) if sim.sensors_enabled else sample
        out = controller.update(Measurement(sample.t, sample.theta, sample.theta_dot,
                                            sample.alpha, sample.alpha_dot, sample.alpha_ddot,
                                            sample.phi, sample.phi_dot, sample.applied_torque,
                                            sample.applied_state_seq, sample.seq))
        for key in ("t", "theta", "theta_dot", "alpha", "phi", "phi_dot", "x",
                    "applied_torque"):
            series[key].append(getattr(truth, key))
        for key in measured_keys:
            series[f"{key}_measured"].append(getattr(sample, key))
        series["equilibrium"].append(out.equilibrium)
        series["error"].append(truth.theta - out.equilibrium)
        series["torque"].append(out.torque)
        series["torque_unsaturated"].append(out.torque_unsaturated)
        if bag is not None:
            bag.write_step(sample, slope, out, controller.name,
                           truth if sim.sensors_enabled else None)
        if sim.finished:
            break
        sim.step(out.torque, slope)
    if bag is not None:
        bag.close()
    series["rejected_commands"] = [sim.rejected_commands]
    series["watchdog_trips"] = [sim.link.watchdog_trips if sim.link is not None else 0]
    return series


class _ArgumentParser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, exit 2, no usage dump
        print(f"{self.prog}: error: {message}", file=sys.stderr)
        sys.exit(EXIT_USAGE)


def _parser() -> argparse.ArgumentParser:
    parser = _ArgumentParser(prog="pdsr_offline", description=__doc__.split("\n\n")[0])
    parser.add_argument("--scenario", help="config/scenarios/NAME.yaml or a path")
    parser.add_argument("--controller", metavar="NAME",
                        help="a registered controller: tsmc (default), smc or a plug-in "
                             "(docs/controllers.md)")
    parser.add_argument("--duration", type=float, help="horizon [s] (overrides the files)")
    parser.add_argument("--out", required=True, help="output directory (created)")
    parser.add_argument("--params-file", action="append", default=[],
                        help="extra ros__parameters file, layered after the scenario")
    parser.add_argument("--config-dir", type=Path, default=None,
                        help="directory of robot.yaml, ... (default $PDSR_ROOT/config)")
    parser.add_argument("--bag", action="store_true",
                        help="also write DIR/bag, a rosbag2 MCAP bag in the layout of a "
                             "recorded lockstep run (for pdsr_plot, bag_player)")
    parser.add_argument("--batch", type=int, default=None, metavar="N",
                        help="Monte Carlo: N perturbed runs (per --sweep point) -> "
                             "DIR/batch.json, DIR/batch.csv (pdsr_studies.batch documents the "
                             "distributions)")
    parser.add_argument("--seed", type=int, default=0, help="--batch random seed")
    parser.add_argument("--mass-spread", type=float, default=0.10,
                        help="--batch: masses x (1 + U(-F, F))")
    parser.add_argument("--slope-offset-spread", type=float, default=0.02,
                        help="--batch: profile.offset + U(-R, R) [rad]")
    parser.add_argument("--slope-amplitude-spread", type=float, default=0.10,
                        help="--batch: profile.amplitude x (1 + U(-F, F))")
    parser.add_argument("--sweep", action="append", default=[],
                        metavar="NAME=START:STOP:COUNT",
                        help="study over COUNT evenly spaced values of the float parameter "
                             "NAME (repeat for a grid); one nominal run per point, or --batch "
                             "N Monte Carlo runs per point")
    parser.add_argument("--workers", type=int, default=None,
                        help="--batch: processes, or LocalCluster workers with --scheduler "
                             "local (default: the CPUs available)")
    parser.add_argument("--scheduler", default=None, metavar="local|tcp://HOST:PORT",
                        help="--batch: run the chunks on a Dask cluster (local: a "
                             "LocalCluster of --workers processes)")
    parser.add_argument("--chunk-runs", type=int, default=None, metavar="R",
                        help="--batch: runs per chunk (default: about 4 chunks per worker, "
                             "64 to 4096 runs)")
    parser.add_argument("--keep-series", default="", metavar="I,J,...",
                        help="--batch: also write the per-sample series of these runs "
                             "(indices) to DIR/series/run_I.npz")
    return parser


EXIT_INTERRUPTED = 130
"""A study stopped by Ctrl-C (128 + SIGINT), after writing the runs that finished."""


def _parse_indices(text: str) -> list[int]:
    try:
        return [int(part) for part in text.replace(",", " ").split()]
    except ValueError:
        raise ValueError(f"--keep-series must be comma-separated run indices, got {text!r}"
                         ) from None


def run_batch_command(args: argparse.Namespace, parameters: dict[str, Any], out: Path) -> int:
    """``--batch N`` / ``--sweep``: run the study, write ``out/batch.json`` and
    ``out/batch.csv``; returns the exit code."""
    import json

    from pdsr_studies import batch

    started = time.perf_counter()
    spreads = {"mass_spread": args.mass_spread,
               "slope_offset_spread": args.slope_offset_spread,
               "slope_amplitude_spread": args.slope_amplitude_spread}
    try:
        if args.batch is not None and args.batch < 1:
            raise ValueError(f"--batch must be >= 1, got {args.batch}")
        if args.chunk_runs is not None and args.chunk_runs < 1:
            raise ValueError(f"--chunk-runs must be >= 1, got {args.chunk_runs}")
        # a plug-in's own parameters are not in the config files: their defaults make them
        # sweepable (--sweep pd_example.kp=...)
        from pdsr_control.parameters import plugin_parameter_specs

        plugin = plugin_parameter_specs(str(parameters.get("controller", "tsmc")))
        parameters = {**{spec.name: spec.default for spec in plugin}, **parameters}
        sweeps = [batch.parse_sweep(text, parameters) for text in args.sweep]
        points = batch.sweep_points(sweeps) if sweeps else []
        if sweeps:
            variants = batch.sweep_variants(parameters, points, args.batch, args.seed,
                                            **spreads)
        else:
            variants = batch.sample_variants(parameters, args.batch, args.seed, **spreads)
        per_point = 1 if args.batch is None else args.batch
        keep = _parse_indices(args.keep_series)
        for index in range(0, len(variants), per_point):  # fail before starting, not on a worker
            _validate_variant(parameters, variants[index])
        workers = batch.default_workers() if args.workers is None else args.workers
        study = batch.run_study(parameters, variants, workers=workers,
                                chunk_runs=args.chunk_runs, scheduler=args.scheduler,
                                keep_series=keep, progress=batch.StderrProgress())
    except ValueError as error:
        print(f"pdsr_offline: error: {error}", file=sys.stderr)
        return EXIT_USAGE
    wall = time.perf_counter() - started
    total = len(variants)
    rows = []
    for i, (variant, metrics) in enumerate(zip(variants, study.metrics, strict=True)):
        if metrics is None:
            continue
        row: dict[str, Any] = {"run": i}
        if points:
            row["sweep"] = points[i // per_point]
        row["parameters"] = variant
        row["metrics"] = metrics
        rows.append(row)
    document = {"runs": total, "completed_runs": study.completed,
                "interrupted": study.interrupted, "seed": args.seed, "engine": study.engine,
                "workers": workers, "scheduler": args.scheduler,
                "monte_carlo_runs_per_point": args.batch,
                "distributions": {"mass_spread": args.mass_spread,
                                  "slope_offset_spread_rad": args.slope_offset_spread,
                                  "slope_amplitude_spread": args.slope_amplitude_spread},
                "sweep": [{"name": s.name, "start": s.start, "stop": s.stop, "count": s.count,
                           "values": s.values} for s in sweeps],
                "wall_s": wall, "wall_per_run_s": wall / max(study.completed, 1),
                "summary": batch.summarise(study.metrics),
                "per_run": rows}
    try:
        out.mkdir(parents=True, exist_ok=True)
        (out / "batch.json").write_text(json.dumps(document, indent=2, allow_nan=False) + "\n")
        _write_csv(out / "batch.csv", rows)
        if study.series:
            import numpy as np

            (out / "series").mkdir(exist_ok=True)
            for i, series in sorted(study.series.items()):
                np.savez(out / "series" / f"run_{i}.npz", **series)
    except OSError as error:
        print(f"pdsr_offline: error: cannot write to {out}: {error.strerror or error}",
              file=sys.stderr)
        return EXIT_FAILURE
    horizon = PlantConfig.from_parameters(parameters).horizon
    if study.interrupted:
        print(f"pdsr_offline: interrupted: {study.completed} of {total} runs finished in "
              f"{wall:.1f} s wall; -> {out / 'batch.json'}", file=sys.stderr)
        return EXIT_INTERRUPTED
    print(f"pdsr_offline: {total} runs of {horizon:g} s in {wall:.1f} s wall "
          f"({1e3 * wall / total:.1f} ms per run, {workers} {study.engine} workers); -> "
          f"{out / 'batch.json'}")
    return EXIT_OK


def _validate_variant(parameters: dict[str, Any], variant: dict[str, float]) -> None:
    """The checks of a single run on ``parameters`` updated by ``variant`` (ValueError)."""
    from pdsr_control.parameters import ControllerConfig

    merged = {**parameters, **variant}
    plant = PlantConfig.from_parameters(merged)
    plant.link.refuse("batch studies")
    validate_profile(make_slope_profile(SlopeProfileConfig.from_parameters(merged)),
                     plant.robot, plant.actuator, plant.horizon)
    ControllerConfig.from_parameters(merged)


def _write_csv(path: Path, rows: list[dict[str, Any]]) -> None:
    """One row per finished run: ``run``, the sweep point (``sweep.NAME``), the run's
    parameters and metrics (empty cell: no value)."""
    import csv

    columns: dict[str, None] = {"run": None}
    for row in rows:
        for group in ("sweep", "parameters", "metrics"):
            for key in row.get(group, {}):
                columns[f"{group}.{key}" if group == "sweep" else key] = None
    with path.open("w", newline="") as stream:
        writer = csv.DictWriter(stream, fieldnames=list(columns))
        writer.writeheader()
        for row in rows:
            flat: dict[str, Any] = {"run": row["run"]}
            flat.update({f"sweep.{k}": v for k, v in row.get("sweep", {}).items()})
            flat.update(row["parameters"])
            flat.update({k: ("" if v is None else v) for k, v in row["metrics"].items()})
            writer.writerow(flat)


def _bag_errors(bag: bool) -> tuple[type[Exception], ...]:
    """The errors of writing a bag, for a run with ``--bag`` (pdsr_bag's writer, and with it
    rosbags and mcap, is imported only then)."""
    if not bag:
        return ()
    from pdsr_bag.bag_io import BagError

    return (BagError,)


def main(argv: Sequence[str] | None = None) -> int:
    """Command-line entry point; returns the exit code."""
    # Ctrl-C / SIGINT stops a study (exit 130, what finished written) even when this process
    # was started in the background by a shell without job control, which ignores SIGINT.
    signal.signal(signal.SIGINT, signal.default_int_handler)
    parser = _parser()
    args = parser.parse_args(argv)
    if args.duration is not None and not (0.0 < args.duration < float("inf")):
        parser.error(f"--duration must be a positive finite number, got {args.duration}")
    if args.controller is not None:
        from pdsr_control.plugins import controller_names

        if args.controller not in controller_names():
            parser.error(f"--controller: no controller {args.controller!r} is registered "
                         f"(registered: {', '.join(controller_names())})")
    config_dir = args.config_dir or default_config_dir()
    try:
        scenario = resolve_scenario(args.scenario, config_dir) if args.scenario else None
        files = parameter_files(config_dir, scenario, args.params_file)
        parameters, warnings = check_parameter_files(files)  # the check every start runs
        for warning in warnings:
            print(f"pdsr_offline: warning: {warning}", file=sys.stderr)
        if args.duration is not None:
            parameters["horizon"] = args.duration
        if args.controller is not None:
            parameters["controller"] = args.controller
        if args.batch is not None or args.sweep:
            return run_batch_command(args, parameters, Path(args.out))
        started = time.perf_counter()
        bag_path = None
        if args.bag:
            bag_path = Path(args.out) / "bag"
            bag_path.parent.mkdir(parents=True, exist_ok=True)
        series = run(parameters, bag_path)
    except (ValueError, OSError, *_bag_errors(args.bag)) as error:  # FileNotFoundError: OSError
        print(f"pdsr_offline: error: {error}", file=sys.stderr)
        return EXIT_USAGE
    from pdsr_studies.metrics import compute_metrics, write_metrics

    plant = PlantConfig.from_parameters(parameters)
    metrics = compute_metrics(series["t"], series["error"], series["torque"],
                              series["torque_unsaturated"], series["x"], None,
                              plant.actuator.torque_min, plant.actuator.torque_max)
    out = Path(args.out)
    try:
        out.mkdir(parents=True, exist_ok=True)
        write_metrics(out / "metrics.json", metrics)
        (out / "parameters.yaml").write_text(yaml.safe_dump(
            {"/**": {"ros__parameters": dict(sorted(parameters.items()))}}, sort_keys=False))
        (out / "parameter_files.txt").write_text("".join(f"{p}\n" for p in files))
    except OSError as error:
        print(f"pdsr_offline: error: cannot write to {out}: {error.strerror or error}",
              file=sys.stderr)
        return EXIT_FAILURE
    from pdsr_studies.metrics_table import format_metrics_table

    print(format_metrics_table(metrics))
    print(f"pdsr_offline: {len(series['t'])} samples ({series['t'][-1]:g} s) in "
          f"{time.perf_counter() - started:.1f} s wall; metrics -> {out / 'metrics.json'}")
    return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
