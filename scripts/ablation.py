#!/usr/bin/env python3
"""The discretization ablation: explicit / implicit without / with the disturbance prediction.

    scripts/ablation.py [--duration S] [--rates 1000 500 250 100] [--jobs N] [--no-noise]
                        [--out DIR]                         (default: 80 s, runs/ablation)
    scripts/ablation.py --filter-study [--duration S] [--jobs N] [--out DIR]
    scripts/ablation.py --delay-study [--duration S] [--jobs N] [--out DIR]

Runs ``pdsr_offline``'s closed loop (full model, paper disturbance, saturation [-1, 1.5] N m,
variable slope) for every combination of controller (TSMC: explicit, implicit with
``y = s_n``, implicit with the prediction, the same with the measurement filters
``implicit.velocity_filter_hz: 20``, ``implicit.disturbance_filter_hz: 5``; SMC: explicit,
implicit, implicit with ``implicit.velocity_filter_hz: 20``), control rate (the plant
keeps its 1e-4 s RK4 step) and sensor (perfect; theta noise 2e-4 rad and theta_dot noise
5e-3 rad/s, seed 1). Writes ``DIR/ablation.json`` (every run's metrics), ``DIR/ablation.md``
(the table of docs/paper-reproduction.md) and ``DIR/figures/*.png`` (error, control input,
0.2 s zoom of the control input). ``--filter-study`` runs instead the noisy 1 kHz cases of
:data:`FILTER_STUDY` (the filters' cutoffs) -> ``DIR/filters.json``, ``DIR/filters.md``.
``--delay-study`` runs the implicit TSMC of ``variable_slope_implicit`` at every rate of
:data:`DELAY_STUDY_RATES` with 0-3 periods of loop delay (``link.command_delay``), for each
option of :data:`DELAY_VARIANTS` -> ``DIR/delays.json``, ``DIR/delays.md``.
Needs ``source scripts/env.sh``.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
CONFIG_DIR = ROOT / "config"
PLANT_STEP_S = 1e-4
"""RK4 step of the plant at every control rate [s] (substeps = 1 / (rate * step))."""
NOISE = {"sensor.seed": 1, "sensor.theta_noise_std": 2e-4, "sensor.theta_dot_noise_std": 5e-3}
"""The issue's sensor noise: theta [rad], theta_dot [rad/s] (standard deviations)."""
DIVERGED_RAD = 0.1
"""A run whose |e| exceeds this after 2 s counts as diverged."""
ZOOM_START_S, ZOOM_SPAN_S = 40.0, 0.2
FIGURE_DPI = 70
TITLES = {"error": "tracking error |e|", "control": "control input",
          "control_zoom": f"control input, {ZOOM_SPAN_S:g} s zoom at t = {ZOOM_START_S:g} s"}
VARIANTS = {
    # name: (scenario, parameters)
    "TSMC explicit": ("variable_slope", {"discretization": "explicit"}),
    "TSMC implicit, y = s_n": ("variable_slope", {"discretization": "implicit",
                                                  "implicit.disturbance_prediction": False}),
    "TSMC implicit + prediction": ("variable_slope", {"discretization": "implicit",
                                                      "implicit.disturbance_prediction": True}),
    "TSMC implicit + prediction + filters": (
        "variable_slope", {"discretization": "implicit", "implicit.disturbance_prediction": True,
                           "implicit.velocity_filter_hz": 20.0,
                           "implicit.disturbance_filter_hz": 5.0}),
    "SMC explicit": ("variable_slope_smc", {"discretization": "explicit"}),
    "SMC implicit": ("variable_slope_smc", {"discretization": "implicit"}),
    "SMC implicit + velocity filter": ("variable_slope_smc", {"discretization": "implicit",
                                                              "implicit.velocity_filter_hz": 20.0}),
}
FILTER_STUDY = [
    # (law, velocity_filter_hz, disturbance_filter_hz): the noisy 1 kHz runs of --filter-study
    *(("TSMC", fv, fv / 4.0) for fv in (0.0, 5.0, 10.0, 20.0, 50.0, 100.0, 200.0)),
    *(("TSMC", 20.0, fd) for fd in (0.0, 1.0, 2.0, 10.0, 20.0)),
    *(("SMC", fv, 0.0) for fv in (5.0, 10.0, 50.0, 100.0)),
]
"""The velocity cutoff with the disturbance cutoff at a quarter of it (the critically damped
estimator), then the disturbance cutoff at 20 Hz, then the SMC with the same velocity filter
(its 0 and 20 Hz rows are the ablation's)."""
DELAY_STUDY_RATES = (1000.0, 250.0, 100.0, 50.0, 25.0)
DELAY_STUDY_PERIODS = (0, 1, 2, 3)
DELAY_VARIANTS = {
    # name: overrides of variable_slope_implicit
    "implicit + prediction": {},
    "+ sampled surface": {"implicit.sampled_surface": True},
    "+ sampled surface + compensation": {"implicit.sampled_surface": True,
                                         "delay_compensation.periods": -1},
}
"""The options of --delay-study, each added to the one before; the compensation measures the
delay from applied_state_seq."""
METRICS = ("rms_error_after_1s", "max_abs_error_after_2s", "control_variation_rate_after_2s",
           "saturated_fraction", "settling_time_1e-3")


def case_parameters(variant: str, rate_hz: float, noisy: bool, duration: float) -> dict:
    """The merged parameters of one run (the scenario's files, then the overrides)."""
    from pdsr_sim.config_files import load_parameter_files
    from pdsr_studies.offline import parameter_files, resolve_scenario

    scenario, overrides = VARIANTS[variant]
    files = parameter_files(CONFIG_DIR, resolve_scenario(scenario, CONFIG_DIR), [])
    parameters = load_parameter_files(files)
    parameters.update(overrides)
    parameters.update({"control_rate_hz": rate_hz, "horizon": duration,
                       "plant.substeps": round(1.0 / (rate_hz * PLANT_STEP_S))})
    if noisy:
        parameters.update(NOISE)
    return parameters


def filter_case_parameters(law: str, velocity_hz: float, disturbance_hz: float,
                           duration: float) -> dict:
    """The parameters of one --filter-study run (1 kHz, noisy)."""
    overrides = {"implicit.velocity_filter_hz": velocity_hz}
    if law == "TSMC":
        overrides["implicit.disturbance_filter_hz"] = disturbance_hz
    variant = "SMC implicit" if law == "SMC" else "TSMC implicit + prediction"
    parameters = case_parameters(variant, 1000.0, True, duration)
    parameters.update(overrides)
    return parameters


def run_filter_case(case: tuple[str, float, float, float]) -> dict:
    """Metrics of one --filter-study run."""
    law, velocity_hz, disturbance_hz, duration = case
    series = _run(filter_case_parameters(law, velocity_hz, disturbance_hz, duration))
    return {"law": law, "velocity_filter_hz": velocity_hz,
            "disturbance_filter_hz": disturbance_hz if law == "TSMC" else None,
            "metrics": _metrics(series)}


def delay_case_parameters(variant: str, rate_hz: float, periods: int,
                          duration: float) -> dict:
    """The parameters of one --delay-study run: ``periods`` whole periods of command delay."""
    parameters = case_parameters("TSMC implicit + prediction", rate_hz, False, duration)
    parameters.update(DELAY_VARIANTS[variant])
    parameters["link.command_delay"] = periods / rate_hz
    return parameters


def run_delay_case(case: tuple[str, float, int, float]) -> dict:
    """Metrics of one --delay-study run."""
    variant, rate_hz, periods, duration = case
    try:
        metrics = _metrics(_run(delay_case_parameters(variant, rate_hz, periods, duration)))
    except (ValueError, ArithmeticError) as error:  # the loop went beyond what it models
        metrics = {key: None for key in METRICS} | {"diverged": True, "error": str(error)}
    metrics = {key: value if not isinstance(value, float) or math.isfinite(value) else None
               for key, value in metrics.items()}  # a lost run's NaN: no number
    return {"variant": variant, "rate_hz": rate_hz, "delay_periods": periods,
            "metrics": metrics}


def delay_markdown(results: list[dict]) -> str:
    """rms after 1 s per rate (rows) and delay (columns), one table per option."""
    lines = []
    for variant in DELAY_VARIANTS:
        lines += [f"**{variant}** (rms e after 1 s [rad]; saturated share where > 1 %)", "",
                  "| rate | " + " | ".join(f"{d} period{'s' if d != 1 else ''}"
                                           for d in DELAY_STUDY_PERIODS) + " |",
                  "| --- |" + " --- |" * len(DELAY_STUDY_PERIODS)]
        for rate in DELAY_STUDY_RATES:
            cells = []
            for periods in DELAY_STUDY_PERIODS:
                r = next(r for r in results if (r["variant"], r["rate_hz"],
                                                r["delay_periods"]) == (variant, rate, periods))
                m = r["metrics"]
                if m["diverged"] or m["rms_error_after_1s"] is None:
                    cells.append("lost")
                    continue
                cell = fmt(m["rms_error_after_1s"], "rms_error_after_1s")
                if m["saturated_fraction"] > 0.01:
                    cell += f" ({fmt(m['saturated_fraction'], 'saturated_fraction')})"
                cells.append(cell)
            lines.append(f"| {rate:g} Hz | " + " | ".join(cells) + " |")
        lines.append("")
    return "\n".join(lines)


def delay_study(duration: float, jobs: int, out: Path) -> int:
    cases = [(variant, rate, periods, duration) for variant in DELAY_VARIANTS
             for rate in DELAY_STUDY_RATES for periods in DELAY_STUDY_PERIODS]
    results = []
    with ProcessPoolExecutor(max_workers=max(1, jobs)) as pool:
        for r in pool.map(run_delay_case, cases):
            rms = r["metrics"]["rms_error_after_1s"]
            print(f"{r['variant']:34s} {r['rate_hz']:6g} Hz delay {r['delay_periods']}: rms "
                  f"{'lost' if rms is None or r['metrics']['diverged'] else f'{rms:.3g}'}",
                  flush=True)
            results.append(r)
    out.mkdir(parents=True, exist_ok=True)
    (out / "delays.json").write_text(json.dumps(
        {"duration_s": duration, "plant_step_s": PLANT_STEP_S, "runs": results}, indent=2,
        allow_nan=False) + "\n")
    (out / "delays.md").write_text(delay_markdown(results))
    print(f"table: {out / 'delays.md'}")
    return 0


def _run(parameters: dict) -> dict:
    from pdsr_studies.offline import run

    return run(parameters)


def _metrics(series: dict) -> dict:
    from pdsr_studies.metrics import compute_metrics

    t = np.asarray(series["t"])
    error = np.asarray(series["error"])
    metrics = compute_metrics(t, error, np.asarray(series["torque"]),
                              np.asarray(series["torque_unsaturated"]),
                              np.asarray(series["x"]), None, -1.0, 1.5)
    late = np.abs(error[t >= 2.0])
    metrics["diverged"] = bool(late.size and (not np.all(np.isfinite(late))
                                              or late.max() > DIVERGED_RAD))
    return metrics


def filter_markdown(results: list[dict]) -> str:
    lines = ["| law | velocity filter [Hz] | disturbance filter [Hz] | rms e after 1 s [rad] | "
             "max abs e after 2 s [rad] | TV/s after 2 s [N m/s] | saturated |",
             "| --- | --- | --- | --- | --- | --- | --- |"]
    for r in results:
        m = r["metrics"]
        fd = "-" if r["disturbance_filter_hz"] is None else f"{r['disturbance_filter_hz']:g}"
        lines.append(f"| {r['law']} implicit | {r['velocity_filter_hz']:g} | {fd} | "
                     + " | ".join(fmt(m[key], key) for key in (
                         "rms_error_after_1s", "max_abs_error_after_2s",
                         "control_variation_rate_after_2s", "saturated_fraction")) + " |")
    return "\n".join(lines) + "\n"


def run_case(case: tuple[str, float, bool, float]) -> dict:
    """Metrics (and a thinned trace for the figures) of one run."""
    variant, rate_hz, noisy, duration = case
    series = _run(case_parameters(variant, rate_hz, noisy, duration))
    t = np.asarray(series["t"])
    error = np.asarray(series["error"])
    torque = np.asarray(series["torque"])
    metrics = _metrics(series)
    stride = max(1, round(rate_hz / 100.0))  # 100 points per second for the full-run plots
    zoom_start = min(ZOOM_START_S, duration / 2)
    zoom = (t >= zoom_start) & (t <= zoom_start + ZOOM_SPAN_S)
    trace = {"t": t[::stride].tolist(), "error": error[::stride].tolist(),
             "torque": torque[::stride].tolist(), "zoom_t": t[zoom].tolist(),
             "zoom_torque": torque[zoom].tolist()}
    return {"variant": variant, "rate_hz": rate_hz, "noisy": noisy, "metrics": metrics,
            "trace": trace}


def fmt(value: float | None, key: str) -> str:
    if value is None:
        return "-"
    if key == "saturated_fraction":
        return f"{100 * value:.1f} %"
    if key.startswith("settling"):
        return f"{value:.3g}"
    return f"{value:.2g}"


def markdown(results: list[dict]) -> str:
    lines = ["| sensor | rate [Hz] | law | rms e after 1 s [rad] | max abs e after 2 s [rad] | "
             "TV/s after 2 s [N m/s] | saturated | settling 1e-3 [s] |",
             "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    for r in results:
        m = r["metrics"]
        cells = [fmt(m[key], key) for key in METRICS]
        if m["diverged"]:
            cells[0] += " (diverged)"
        lines.append(f"| {'noise' if r['noisy'] else 'perfect'} | {r['rate_hz']:g} | "
                     f"{r['variant']} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def figures(results: list[dict], out: Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    written = []
    rates = sorted({r["rate_hz"] for r in results}, reverse=True)
    for noisy in sorted({r["noisy"] for r in results}):
        tag = "noise" if noisy else "perfect"
        chosen = [r for r in results if r["noisy"] == noisy]
        for kind in ("error", "control", "control_zoom"):
            fig, axes = plt.subplots(len(rates), 2, figsize=(9, 1.9 * len(rates)),
                                     sharex=True, squeeze=False)
            for row, rate in enumerate(rates):
                for col, law in enumerate(("TSMC", "SMC")):
                    ax = axes[row][col]
                    for r in chosen:
                        if r["rate_hz"] != rate or not r["variant"].startswith(law):
                            continue
                        tr = r["trace"]
                        label = r["variant"].removeprefix(law + " ")
                        if kind == "error":
                            e = np.abs(np.asarray(tr["error"]))
                            ax.semilogy(tr["t"], np.maximum(e, 1e-12), lw=0.6, label=label)
                        elif kind == "control":
                            ax.plot(tr["t"], tr["torque"], lw=0.5, label=label)
                        else:
                            ax.step(tr["zoom_t"], tr["zoom_torque"], lw=0.7, where="post",
                                    label=label)
                    ax.set_title(f"{law}, {rate:g} Hz", fontsize=8)
                    ax.tick_params(labelsize=7)
                    if row == 0:
                        ax.legend(fontsize=6, loc="upper right")
            ylabel = {"error": "|e| [rad]", "control": "u [N m]",
                      "control_zoom": "u [N m]"}[kind]
            for ax in axes[:, 0]:
                ax.set_ylabel(ylabel, fontsize=7)
            for ax in axes[-1]:
                ax.set_xlabel("t [s]", fontsize=7)
            fig.suptitle(f"{TITLES[kind]} ({tag} sensor)", fontsize=9)
            fig.tight_layout()
            path = out / f"{kind}_{tag}.png"
            fig.savefig(path, dpi=FIGURE_DPI)
            plt.close(fig)
            written.append(path)
    return written


def run_in_pool(function: Callable[[tuple], dict], cases: list[tuple], jobs: int,
                describe: Callable[[dict], str]) -> list[dict]:
    """``function(case)`` for every case on ``jobs`` processes, in order; prints each result's
    ``describe`` with its rms error and command variation as it comes."""
    results = []
    with ProcessPoolExecutor(max_workers=max(1, jobs)) as pool:
        for result in pool.map(function, cases):
            m = result["metrics"]
            print(f"{describe(result)} rms {m['rms_error_after_1s']:.3g} "
                  f"TV/s {m['control_variation_rate_after_2s']:.3g}", flush=True)
            results.append(result)
    return results


def filter_study(duration: float, jobs: int, out: Path) -> int:
    cases = [(law, fv, fd, duration) for law, fv, fd in FILTER_STUDY]
    results = run_in_pool(
        run_filter_case, cases, jobs,
        lambda r: f"{r['law']} velocity {r['velocity_filter_hz']:g} Hz disturbance "
                  f"{r['disturbance_filter_hz']} Hz:")
    out.mkdir(parents=True, exist_ok=True)
    (out / "filters.json").write_text(json.dumps(
        {"duration_s": duration, "noise": NOISE, "runs": results}, indent=2,
        allow_nan=False) + "\n")
    (out / "filters.md").write_text(filter_markdown(results))
    print(f"table: {out / 'filters.md'}")
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="ablation.py", description=__doc__.split("\n\n")[0])
    parser.add_argument("--duration", type=float, default=80.0, help="horizon [s] (80)")
    parser.add_argument("--rates", type=float, nargs="+", default=[1000.0, 500.0, 250.0, 100.0],
                        help="control rates [Hz]")
    parser.add_argument("--jobs", type=int, default=1, help="processes (1)")
    parser.add_argument("--no-noise", action="store_true", help="only the perfect sensor")
    parser.add_argument("--out", type=Path, default=ROOT / "runs" / "ablation")
    parser.add_argument("--filter-study", action="store_true",
                        help="instead: the noisy 1 kHz runs of FILTER_STUDY (cutoffs of "
                             "implicit.velocity_filter_hz / disturbance_filter_hz) -> "
                             "DIR/filters.json, DIR/filters.md")
    parser.add_argument("--delay-study", action="store_true",
                        help="instead: the implicit TSMC at 1000-25 Hz with 0-3 periods of "
                             "loop delay, with and without the sampled surface and the delay "
                             "compensation -> DIR/delays.json, DIR/delays.md")
    args = parser.parse_args(argv)
    if not (math.isfinite(args.duration) and args.duration > 2.0):
        parser.error("--duration must be > 2 s (the metrics start at 2 s)")
    for rate in args.rates:
        steps = 1.0 / (rate * PLANT_STEP_S)
        if not (rate > 0 and abs(steps - round(steps)) < 1e-9):
            parser.error(f"--rates: {rate:g} Hz is not a whole number of {PLANT_STEP_S:g} s steps")
    if args.filter_study:
        return filter_study(args.duration, args.jobs, args.out)
    if args.delay_study:
        return delay_study(args.duration, args.jobs, args.out)
    noise = [False] if args.no_noise else [False, True]
    if True in noise:
        try:
            import pdsr_sim.sensors  # noqa: F401  (the sensor model that reads sensor.*)
        except ImportError:
            parser.error("this pdsr_sim has no sensor model (pdsr_sim.sensors): use --no-noise")
    cases = [(variant, rate, noisy, args.duration)
             for noisy in noise for rate in args.rates for variant in VARIANTS]
    results = run_in_pool(
        run_case, cases, args.jobs,
        lambda r: f"{'noise' if r['noisy'] else 'perfect':7s} {r['rate_hz']:6g} Hz "
                  f"{r['variant']:28s}")
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "figures").mkdir(exist_ok=True)
    table = [{k: v for k, v in r.items() if k != "trace"} for r in results]
    (args.out / "ablation.json").write_text(json.dumps(
        {"duration_s": args.duration, "noise": NOISE, "plant_step_s": PLANT_STEP_S,
         "runs": table}, indent=2, allow_nan=False) + "\n")
    (args.out / "ablation.md").write_text(markdown(results))
    for path in figures(results, args.out / "figures"):
        print(f"figure: {path}")
    print(f"table: {args.out / 'ablation.md'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
