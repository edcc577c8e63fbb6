"""Two checkouts side by side in one run: lockstep throughput and a realtime run's health.

Each repeat runs, for each kind, one ``scripts/run_scenario.sh`` of each checkout (built by
scripts/setup.sh; ``--before ROOT`` and ``--after ROOT``, default this one), in that
checkout's own environment (its run_scenario.sh sources its env.sh from a clean PATH, so
nothing of the other workspace leaks in). The two trees alternate run by run, and the order
of the pair flips from one repeat to the next (before, after | after, before), so that a change
of the machine's load falls on both. Kinds:

- ``separate_lockstep``: ``--mode lockstep`` of ``--lockstep-scenario`` for ``--horizon``
  simulated seconds, four processes with the recorder;
- ``composed_lockstep``: the same with ``--composed`` (one container process);
- ``realtime``: ``--mode realtime`` of ``--realtime-scenario`` for ``--realtime-seconds`` at
  the default realtime priority, separate processes.

Lockstep steps/s = steps / the wall time between the plant's "starting at t = 0" and "horizon
... reached" log lines (their rcutils stamps), as benchmarks/lockstep_throughput.py and
benchmarks/composed.py define it. Realtime figures from run_scenario.sh's health gate in
metrics.json: late share, round trip p50/p99, watchdog trips after the first command, skipped
periods, the gate's verdict, and the run's ``rms_error_after_1s``. Reported per kind and
figure: each tree's median (min-max) and after/before as the median of the per-pair ratios;
``uptime``'s load before every run. ``--no-figures`` is passed to a checkout whose
run_scenario.sh has it (the figures do not enter any measured figure).

    python benchmarks/side_by_side.py --before ROOT [--after ROOT] [--repeats 3]
        [--horizon 10] [--realtime-seconds 20] [--domain 150] [--keep DIR]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import HAND_DOMAINS, ROOT, lockstep_figures, median, print_table, write_result

KINDS = ("separate_lockstep", "composed_lockstep", "realtime")
TREES = ("before", "after")
CLEAN_PATH = "/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin"
KEPT_ENVIRONMENT = ("HOME", "USER", "LOGNAME", "LANG", "LC_ALL", "TERM", "TMPDIR", "PDSR_VENV",
                    "PDSR_PYTHON", "PYENV_ROOT")
RUN_TIMEOUT_S = 600
EXIT_DEGRADED = 3
"""run_scenario.sh's "completed, degraded": the run's figures are complete all the same."""
REALTIME_FIGURES = ("late_percent", "round_trip_p50_ms", "round_trip_p99_ms",
                    "rms_error_after_1s", "watchdog_trips_after_first_command",
                    "skipped_periods", "achieved_rate_hz")
THROUGHPUT_TOLERANCE = 0.05
"""After counts as no worse when its median steps/s ratio is >= 1 - this."""
LATE_TOLERANCE_POINTS = 0.1
"""... and its median late share at most this many percentage points above before's."""


def check_domain(domain: int) -> int:
    """The first of the run's two domains, inside the hand-run range (_common.HAND_DOMAINS)."""
    if not HAND_DOMAINS[0] <= domain <= HAND_DOMAINS[1] - 1:
        raise SystemExit(f"side_by_side: --domain must be {HAND_DOMAINS[0]}-"
                         f"{HAND_DOMAINS[1] - 1}, got {domain}")
    return domain


def clean_environment(path: str) -> dict[str, str]:
    """The caller's environment without any workspace: the kept names, a system PATH (plus
    the directory of the Python ``PDSR_PYTHON`` names, for setup.sh's check)."""
    env = {key: os.environ[key] for key in KEPT_ENVIRONMENT if key in os.environ}
    env["PATH"] = path
    return env


def system_path() -> str:
    """CLEAN_PATH with the directories of the caller's PATH that hold python3.11 or pyenv."""
    extra = [d for d in os.environ.get("PATH", "").split(":")
             if d and ("pyenv" in d or (Path(d) / "python3.11").exists())
             and "ros2_ws" not in d and not d.startswith(os.environ.get("PDSR_VENV", "//"))]
    return ":".join(dict.fromkeys([*extra, *CLEAN_PATH.split(":")]))


def has_no_figures(root: Path) -> bool:
    return "--no-figures" in (root / "scripts" / "run_scenario.sh").read_text()


def run_scenario(root: Path, kind: str, args: argparse.Namespace, domain: int,
                 out: Path) -> tuple[int, str]:
    """One run_scenario.sh of ``root``; its exit code and output (raises on a failed run)."""
    if kind == "realtime":
        options = [args.realtime_scenario, "--mode", "realtime",
                   "--duration", str(args.realtime_seconds)]
    else:
        options = [args.lockstep_scenario, "--mode", "lockstep", "--duration", str(args.horizon)]
        if kind == "composed_lockstep":
            options.append("--composed")
    if has_no_figures(root):
        options.append("--no-figures")
    command = ["bash", str(root / "scripts" / "run_scenario.sh"), *options, "--out", str(out),
               "--domain", str(domain)]
    done = subprocess.run(command, env=clean_environment(system_path()), capture_output=True,
                          text=True, timeout=RUN_TIMEOUT_S)
    text = done.stdout + done.stderr
    if done.returncode not in (0, EXIT_DEGRADED):
        raise RuntimeError(f"{' '.join(command)} exited {done.returncode}:\n{text[-3000:]}")
    return done.returncode, text


def realtime_figures(metrics_path: Path) -> dict[str, object]:
    """The health gate's summary and the tracking rms from a run's metrics.json."""
    metrics = json.loads(metrics_path.read_text())
    gate = metrics.get("realtime")
    if not isinstance(gate, dict):
        raise RuntimeError(f"{metrics_path} has no realtime summary")
    figures = {key: gate.get(key) for key in REALTIME_FIGURES if key in gate}
    figures["rms_error_after_1s"] = metrics.get("rms_error_after_1s")
    figures["degraded"] = bool(gate.get("degraded"))
    figures["degraded_reasons"] = gate.get("degraded_reasons", [])
    figures["recording"] = metrics.get("recording")
    return figures


def one_run(root: Path, kind: str, args: argparse.Namespace, domain: int,
            out: Path) -> dict[str, object]:
    code, text = run_scenario(root, kind, args, domain, out)
    if kind == "realtime":
        figures = realtime_figures(out / "metrics.json")
        figures["gate_line"] = next((line for line in text.splitlines()
                                     if line.startswith("[run] realtime:")), None)
    else:
        log = out / "logs" / ("container.log" if kind == "composed_lockstep"
                              else "plant_node.log")
        figures = lockstep_figures(log)
    figures["exit_code"] = code
    return figures


def spread(values: list[float]) -> dict[str, float]:
    return {"median": median(values), "min": min(values), "max": max(values)}


def pair_ratios(runs: list[dict[str, object]], kind: str, key: str) -> list[float]:
    """after/before of ``key`` per repeat (pairs where before's value is not 0)."""
    ratios = []
    for repeat in sorted({r["repeat"] for r in runs}):
        pair = {r["tree"]: r["figures"].get(key) for r in runs
                if r["repeat"] == repeat and r["kind"] == kind}
        before, after = pair.get("before"), pair.get("after")
        if isinstance(before, (int, float)) and isinstance(after, (int, float)) and before:
            ratios.append(after / before)
    return ratios


def figure_keys(kind: str) -> tuple[str, ...]:
    return ("steps_per_s",) if kind.endswith("lockstep") else (
        "late_percent", "round_trip_p50_ms", "round_trip_p99_ms", "rms_error_after_1s")


def summarize(runs: list[dict[str, object]]) -> dict[str, dict[str, object]]:
    summary: dict[str, dict[str, object]] = {}
    for kind in KINDS:
        for key in figure_keys(kind):
            entry: dict[str, object] = {}
            for tree in TREES:
                values = [r["figures"][key] for r in runs if r["kind"] == kind
                          and r["tree"] == tree and r["figures"].get(key) is not None]
                if values:
                    entry[tree] = spread(values)
            ratios = pair_ratios(runs, kind, key)
            entry["ratio_after_before"] = median(ratios) if ratios else None
            entry["pair_ratios"] = ratios
            summary[f"{kind}.{key}"] = entry
    return summary


def verdict(summary: dict[str, dict[str, object]]) -> dict[str, bool]:
    """No worse: each lockstep kind's ratio >= 1 - THROUGHPUT_TOLERANCE, and the realtime late
    share at most LATE_TOLERANCE_POINTS above before's (medians)."""
    result = {}
    for kind in ("separate_lockstep", "composed_lockstep"):
        ratio = summary[f"{kind}.steps_per_s"]["ratio_after_before"]
        result[kind] = ratio is not None and ratio >= 1.0 - THROUGHPUT_TOLERANCE
    late = summary["realtime.late_percent"]
    result["realtime_late"] = ("before" in late and "after" in late
                               and late["after"]["median"]
                               <= late["before"]["median"] + LATE_TOLERANCE_POINTS)
    return result


def rows(summary: dict[str, dict[str, object]]) -> list[tuple[str, str, str]]:
    def text(entry: dict[str, object], tree: str) -> str:
        if tree not in entry:
            return "-"
        s = entry[tree]
        return f"{s['median']:.4g} ({s['min']:.4g}-{s['max']:.4g})"

    table = []
    for name, entry in summary.items():
        ratio = entry["ratio_after_before"]
        table.append((name, f"before {text(entry, 'before')}, after {text(entry, 'after')}",
                      "-" if ratio is None else f"{ratio:.3f}"))
    return table


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--before", type=Path, required=True, metavar="ROOT",
                        help="the checkout to compare against (built by scripts/setup.sh)")
    parser.add_argument("--after", type=Path, default=ROOT, metavar="ROOT",
                        help="the checkout measured against it (default: this one)")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--horizon", type=float, default=10.0,
                        help="simulated seconds per lockstep run")
    parser.add_argument("--lockstep-scenario", default="variable_slope")
    parser.add_argument("--realtime-scenario", default="variable_slope_implicit_250hz")
    parser.add_argument("--realtime-seconds", type=float, default=20.0)
    parser.add_argument("--domain", type=int, default=150,
                        help="ROS domain of the before runs; the after runs use the next one")
    parser.add_argument("--keep", type=Path, default=None,
                        help="keep every run's directory here (default: removed)")
    args = parser.parse_args()
    domain = check_domain(args.domain)
    roots = {"before": args.before.resolve(), "after": args.after.resolve()}
    runs: list[dict[str, object]] = []
    started = time.monotonic()
    with tempfile.TemporaryDirectory(prefix="pdsr-side-by-side-") as scratch:
        base = args.keep or Path(scratch)
        for repeat in range(args.repeats):
            order = TREES if repeat % 2 == 0 else TREES[::-1]
            for kind in KINDS:
                for tree in order:
                    load = os.getloadavg()
                    out = base / f"{repeat}-{kind}-{tree}"
                    figures = one_run(roots[tree], kind, args, domain + TREES.index(tree), out)
                    runs.append({"repeat": repeat, "kind": kind, "tree": tree,
                                 "load_1_5_15": load, "figures": figures})
                    shown = (f"{figures['steps_per_s']:.0f} steps/s" if "steps_per_s" in figures
                             else figures.get("gate_line"))
                    print(f"repeat {repeat} {kind} {tree}: {shown} (load {load[0]:.2f}) "
                          f"{json.dumps(figures)}", file=sys.stderr, flush=True)
    summary = summarize(runs)
    met = verdict(summary)
    loads = [r["load_1_5_15"][0] for r in runs]
    table = rows(summary)
    table.append(("load average (1 min) before the runs", f"{min(loads):.2f}-{max(loads):.2f}",
                  "-"))
    table.append(("after no worse (lockstep separate, composed; realtime late)",
                  ", ".join(f"{k}: {'yes' if v else 'no'}" for k, v in met.items()), "-"))
    print_table(f"Side by side, median (min-max) of {args.repeats}; ratio = after/before, "
                f"median of the per-pair ratios ({time.monotonic() - started:.0f} s)", table)
    write_result("side_by_side", {
        "before": str(roots["before"]), "after": str(roots["after"]),
        "commits": {tree: commit(root) for tree, root in roots.items()},
        "repeats": args.repeats, "horizon_s": args.horizon,
        "lockstep_scenario": args.lockstep_scenario,
        "realtime_scenario": args.realtime_scenario,
        "realtime_seconds": args.realtime_seconds, "summary": summary, "met": met,
        "runs": runs})


def commit(root: Path) -> str | None:
    done = subprocess.run(["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True,
                          text=True)
    return done.stdout.strip() or None


if __name__ == "__main__":
    main()
