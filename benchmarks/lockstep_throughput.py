"""Lockstep throughput of the full node graph against the bare ping-pong floor, same run.

Each repeat: (1) benchmarks/ping_pong.py for ``--pingpong-seconds`` (PlantState ->
TorqueCommand between two processes); (2) the graph (plant_node, slope_scheduler_node,
tsmc_node, bag_recorder; the variable_slope scenario) for ``--horizon`` simulated seconds.
Steps/s = steps / wall time between the plant's "starting at t = 0" and "horizon ... reached"
log lines (their rcutils timestamps). Also the CPU of each node over the graph run.

    python benchmarks/lockstep_throughput.py [--repeats 3] [--horizon 8] [--domain 30]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import (
    cpu_seconds,
    lockstep_figures,
    median,
    param_args,
    print_table,
    ros_env,
    start_node,
    stop,
    write_result,
)

NODES = (("bag_recorder", "pdsr_bag"), ("tsmc_node", "pdsr_control"),
         ("slope_scheduler_node", "pdsr_sim"))


def ping_pong(seconds: float, domain: int) -> dict[str, float]:
    out = subprocess.run([sys.executable, str(Path(__file__).with_name("ping_pong.py")),
                          "--seconds", str(seconds), "--domain", str(domain)],
                         env=ros_env(domain), capture_output=True, text=True, timeout=120,
                         check=True).stdout
    return json.loads(out[out.index("{"):])


def graph(horizon: float, domain: int, tmp: Path, scenario: str = "variable_slope",
          extra: dict[str, object] | None = None,
          profile_dir: Path | None = None) -> dict[str, object]:
    env = ros_env(domain)
    overrides = {"horizon": horizon, "mode": "lockstep", "bag.path": str(tmp / "bag"),
                 **(extra or {})}
    args = param_args(scenario, overrides, tmp)
    procs = {}
    try:
        for name, pkg in NODES:
            extra_args = ["-p", "use_sim_time:=true"] if name == "bag_recorder" else []
            procs[name] = start_node(pkg, name, args + extra_args, env, tmp / f"{name}.log")
        time.sleep(1.0)
        procs["plant_node"] = start_node("pdsr_sim", "plant_node",
                                         [*args, "-p", "min_subscribers:=2"], env,
                                         tmp / "plant_node.log")
        cpu0 = {}
        deadline = time.monotonic() + 120 + 10 * horizon
        log = tmp / "plant_node.log"
        while procs["plant_node"].poll() is None:
            if not cpu0 and "starting at t = 0" in log.read_text():
                cpu0 = {n: cpu_seconds(p.pid) for n, p in procs.items()}
                wall0 = time.monotonic()
                if profile_dir is not None:
                    profile(procs, profile_dir)
            if cpu0:
                last_cpu = {n: cpu_seconds(p.pid) for n, p in procs.items()}
                last_wall = time.monotonic()
            if time.monotonic() > deadline:
                raise RuntimeError("lockstep graph did not finish")
            time.sleep(0.02)
        wall = last_wall - wall0
        cpu = {n: last_cpu[n] - cpu0[n] for n in procs}
        if procs["plant_node"].returncode != 0:
            raise RuntimeError(f"plant_node exited {procs['plant_node'].returncode}: "
                               + log.read_text()[-2000:])
    finally:
        stop([p for n, p in procs.items() if n != "bag_recorder"])
        stop([p for n, p in procs.items() if n == "bag_recorder"])
    figures = lockstep_figures(log)
    steps, run_s = figures["steps"], figures["wall_s"]
    return {**figures, "cpu_cores_by_node": {n: c / wall for n, c in cpu.items()},
            "cpu_us_per_step": 1e6 * sum(cpu.values()) * run_s / (steps * wall)}


def profile(procs: dict[str, subprocess.Popen], out: Path, seconds: int = 4) -> None:
    """py-spy (if installed) samples every node for ``seconds``; flat text per node."""
    out.mkdir(parents=True, exist_ok=True)
    for name, proc in procs.items():
        subprocess.Popen(["py-spy", "record", "--nonblocking", "-d", str(seconds), "-r", "200",
                          "-f", "raw", "-o", str(out / f"{name}.txt"), "-p", str(proc.pid)],
                         stdout=subprocess.DEVNULL,
                         stderr=open(out / f"{name}.err", "w"))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--horizon", type=float, default=8.0, help="simulated seconds per run")
    parser.add_argument("--pingpong-seconds", type=float, default=4.0)
    parser.add_argument("--domain", type=int, default=30)
    parser.add_argument("--profile", type=Path, default=None,
                        help="py-spy each node of the first graph run into this directory")
    args = parser.parse_args()
    runs = []
    for i in range(args.repeats):
        floor = ping_pong(args.pingpong_seconds, args.domain)
        with tempfile.TemporaryDirectory(prefix="pdsr-lockstep-") as tmp:
            result = graph(args.horizon, args.domain + 1, Path(tmp),
                           profile_dir=args.profile if i == 0 else None)
        ratio = result["steps_per_s"] / floor["round_trips_per_s"]
        runs.append({"ping_pong": floor, "graph": result, "ratio": ratio})
        print(f"repeat {i}: ping-pong {floor['round_trips_per_s']:.0f}/s, graph "
              f"{result['steps_per_s']:.0f} steps/s, ratio {ratio:.2f}", file=sys.stderr)
    rate_hz = 1000.0
    pp = median([r["ping_pong"]["round_trips_per_s"] for r in runs])
    steps = median([r["graph"]["steps_per_s"] for r in runs])
    ratio = median([r["ratio"] for r in runs])
    summary = {"ping_pong_round_trips_per_s": pp, "graph_steps_per_s": steps,
               "ratio_to_ping_pong": ratio, "real_time_factor_at_1kHz": steps / rate_hz,
               "target_ratio": 0.7, "target_real_time_factor": 2.0,
               "met": ratio >= 0.7 and steps / rate_hz >= 2.0}
    print_table(f"Lockstep throughput (median of {len(runs)})", [
        ("ping-pong floor", f"{pp:.0f} round trips/s", "-"),
        ("full graph", f"{steps:.0f} steps/s", "-"),
        ("graph / ping-pong", f"{ratio:.2f}", ">= 0.70"),
        ("real-time factor at 1 kHz", f"{steps / rate_hz:.2f}x", ">= 2x"),
    ])
    write_result("lockstep_throughput", {"summary": summary, "runs": runs,
                                         "horizon_s": args.horizon})


if __name__ == "__main__":
    main()
