"""The spin loops side by side: the wait-set loop against rclpy's EventsExecutor (PDSR_SPIN).

Each repeat runs, for every loop of ``--loops`` (the order alternates from one repeat to the
next, so a change of the machine's load falls on both): the separate-process lockstep graph
(benchmarks/lockstep_throughput.py), the composed lockstep graph with the recorder
(benchmarks/composed.py), and for ``--realtime-seconds`` each the separate-process realtime
graph at 1 kHz (benchmarks/realtime_1khz.py) and the composed one. Reported per loop: median,
min and max over the repeats of lockstep steps/s and realtime late share, with the machine's
load average before every run (``uptime``).

    python benchmarks/spin_loops.py [--repeats 3] [--loops waitset,events] [--domain 150]
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import median, print_table, write_result
from composed import container
from lockstep_throughput import graph as separate_graph
from realtime_1khz import run_graph as separate_realtime

SPIN_ENV = "PDSR_SPIN"
KINDS = ("separate_lockstep", "composed_lockstep", "separate_realtime", "composed_realtime")


def one_run(kind: str, horizon: float, seconds: float, domain: int) -> dict[str, object]:
    with tempfile.TemporaryDirectory(prefix=f"pdsr-spin-{kind}-") as tmp:
        if kind == "separate_lockstep":
            return separate_graph(horizon, domain, Path(tmp))
        if kind == "composed_lockstep":
            return container(horizon, "lockstep", True, domain, Path(tmp))
        if kind == "separate_realtime":
            return separate_realtime(seconds, domain, Path(tmp))
        return container(seconds, "realtime", True, domain, Path(tmp))


def figure(kind: str, result: dict[str, object]) -> float:
    """Steps/s of a lockstep run, late share of a realtime one."""
    return float(result["steps_per_s" if kind.endswith("lockstep") else "late_share"])


def spread(values: list[float]) -> tuple[float, float, float]:
    return median(values), min(values), max(values)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--loops", default="waitset,events")
    parser.add_argument("--horizon", type=float, default=8.0, help="simulated s per lockstep run")
    parser.add_argument("--realtime-seconds", type=float, default=20.0)
    parser.add_argument("--domain", type=int, default=150)
    args = parser.parse_args()
    loops = args.loops.split(",")
    runs: list[dict[str, object]] = []
    for repeat in range(args.repeats):
        order = loops if repeat % 2 == 0 else loops[::-1]
        for kind in KINDS:
            for loop in order:
                os.environ[SPIN_ENV] = loop
                load = os.getloadavg()
                result = one_run(kind, args.horizon, args.realtime_seconds, args.domain)
                runs.append({"repeat": repeat, "loop": loop, "kind": kind,
                             "load_1_5_15": load, "figure": figure(kind, result),
                             "result": result})
                print(f"repeat {repeat} {kind} {loop}: {figure(kind, result):.4g} "
                      f"(load {load[0]:.2f})", file=sys.stderr, flush=True)
    rows = []
    summary: dict[str, object] = {}
    for kind in KINDS:
        for loop in loops:
            values = [r["figure"] for r in runs if r["kind"] == kind and r["loop"] == loop]
            mid, low, high = spread(values)
            summary[f"{kind}_{loop}"] = {"median": mid, "min": low, "max": high}
            unit = "steps/s" if kind.endswith("lockstep") else "late share"
            text = (f"{mid:.0f} ({low:.0f}-{high:.0f})" if kind.endswith("lockstep")
                    else f"{100 * mid:.2f} % ({100 * low:.2f}-{100 * high:.2f})")
            rows.append((f"{kind} [{loop}]", text, unit))
    loads = [r["load_1_5_15"][0] for r in runs]
    rows.append(("load average (1 min) before the runs", f"{min(loads):.2f}-{max(loads):.2f}",
                 "-"))
    print_table(f"Spin loops, median (min-max) of {args.repeats}", rows)
    write_result("spin_loops", {"summary": summary, "runs": runs,
                                "horizon_s": args.horizon,
                                "realtime_seconds": args.realtime_seconds})


if __name__ == "__main__":
    main()
