"""The graph composed in one process (pdsr_bringup container) against the same run's floors.

Each repeat measures, back to back: (1) the ping-pong floor (benchmarks/ping_pong.py: PlantState
-> TorqueCommand between two processes); (2) the composed lockstep graph with the recorder
(plant_node, slope_scheduler_node, tsmc_node, bag_recorder in one container); (3) the same
without the recorder; (4) the separate-process lockstep graph (four processes, as
benchmarks/lockstep_throughput.py). Steps/s = steps / wall time between the plant's "starting at
t = 0" and "horizon ... reached" log lines; real-time factor = steps/s / control rate (1 kHz).
Then once: the composed graph in realtime mode at 1 kHz for ``--realtime-seconds`` (the plant's
late share, round trip p99 and the container's CPU), and with ``--demo`` the wall time of
scripts/demo.sh against two pdsr_offline runs of the same scenarios (same run).

    python benchmarks/composed.py [--repeats 3] [--horizon 8] [--realtime-seconds 60] [--demo]
"""

from __future__ import annotations

import argparse
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import (
    ROOT,
    cpu_seconds,
    median,
    param_args,
    print_table,
    ros_env,
    stop,
    write_result,
)
from lockstep_throughput import STAMP, ping_pong
from lockstep_throughput import graph as separate_graph
from realtime_1khz import FINAL_LINE

CONTROL_RATE_HZ = 1000.0
GRAPH = ("tsmc_node", "slope_scheduler_node", "plant_node")
NODE_PARAMETERS = """/plant_node:
  ros__parameters:
    min_subscribers: {min_subscribers}
/bag_recorder:
  ros__parameters:
    use_sim_time: true
"""
TARGETS = {"composed_recorded_rtf": 3.0, "composed_unrecorded_rtf": 5.0, "separate_rtf": 1.2,
           "realtime_late_share": 0.01, "realtime_rtt_p99_ms": 1.0, "realtime_cpu_cores": 0.8,
           "demo_wall_s": 90.0}


def container(horizon: float, mode: str, record: bool, domain: int,
              tmp: Path) -> dict[str, object]:
    """One container run; steps/s from the plant's log stamps, CPU of the process."""
    args = param_args("variable_slope", {"horizon": horizon, "mode": mode,
                                         "bag.path": str(tmp / "bag")}, tmp)
    node_params = tmp / "node_parameters.yaml"
    node_params.write_text(NODE_PARAMETERS.format(min_subscribers=2 if record else 1))
    nodes = [*GRAPH, "bag_recorder"] if record else list(GRAPH)
    log = tmp / "container.log"
    command = [str(ROOT / "scripts" / "ros2_run.sh"), "pdsr_bringup", "container", *nodes, *args,
               "--params-file", str(node_params)]
    with open(log, "w") as handle:
        proc = subprocess.Popen(command, env=ros_env(domain), stdout=handle,
                                stderr=subprocess.STDOUT)
    cpu0 = None
    try:
        deadline = time.monotonic() + 120 + 10 * horizon
        while proc.poll() is None:
            if cpu0 is None and "starting at t = 0" in log.read_text():
                cpu0, wall0 = cpu_seconds(proc.pid), time.monotonic()
            if cpu0 is not None:
                last_cpu, last_wall = cpu_seconds(proc.pid), time.monotonic()
            if time.monotonic() > deadline:
                raise RuntimeError("the container did not finish")
            time.sleep(0.02)
    finally:
        stop([proc])
    text = log.read_text()
    if proc.returncode != 0 or cpu0 is None:
        raise RuntimeError(f"container exited {proc.returncode}: {text[-2000:]}")
    start = end = None
    steps = 0
    for line in text.splitlines():
        match = STAMP.search(line)
        if not match:
            continue
        if "starting at t = 0" in match.group(2):
            start = float(match.group(1))
        reached = re.search(r"reached after (\d+) steps", match.group(2))
        if reached:
            end, steps = float(match.group(1)), int(reached.group(1))
    result = {"steps": steps, "wall_s": end - start, "steps_per_s": steps / (end - start),
              "cpu_cores": (last_cpu - cpu0) / max(last_wall - wall0, 1e-9)}
    if record:
        lost = re.search(r"closed .*: (\d+) messages, (\d+) lost", text)
        result["messages_recorded"] = int(lost.group(1)) if lost else None
        result["messages_lost"] = int(lost.group(2)) if lost else None
    if mode == "realtime":
        final = FINAL_LINE.search(text)
        if final is None:
            raise RuntimeError("no final timing line: " + text[-2000:])
        result.update({"achieved_rate_hz": float(final["rate"]),
                       "late_share": int(final["late"]) / max(1, int(final["steps"])),
                       "rtt_p50_ms": float(final["p50"]), "rtt_p99_ms": float(final["p99"]),
                       "rtt_max_ms": float(final["max"]),
                       "skipped_periods": int(final["skipped"])})
    return result


def demo_wall(tmp: Path, domain: int) -> dict[str, float]:
    """Wall time of scripts/demo.sh (both scenarios, 80 s each) and of the offline floor."""
    started = time.monotonic()
    subprocess.run(["bash", str(ROOT / "scripts" / "demo.sh"), str(tmp / "demo")], check=True,
                   capture_output=True, env=ros_env(domain), timeout=1800)
    demo = time.monotonic() - started
    started = time.monotonic()
    for scenario in ("variable_slope", "variable_slope_smc"):
        subprocess.run(["pdsr_offline", "--scenario", scenario, "--out", str(tmp / scenario)],
                       check=True, capture_output=True, timeout=600)
    offline = time.monotonic() - started
    return {"demo_wall_s": demo, "offline_floor_s": offline, "ratio_to_offline": demo / offline}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--horizon", type=float, default=8.0, help="simulated s per lockstep run")
    parser.add_argument("--realtime-seconds", type=float, default=60.0,
                        help="wall s of the realtime run (0: skip it)")
    parser.add_argument("--demo", action="store_true", help="also time scripts/demo.sh")
    parser.add_argument("--domain", type=int, default=40, help="uses this and the next three")
    args = parser.parse_args()
    runs = []
    for i in range(args.repeats):
        floor = ping_pong(4.0, args.domain)
        run = {"ping_pong": floor}
        for key, record in (("composed_recorded", True), ("composed_unrecorded", False)):
            with tempfile.TemporaryDirectory(prefix="pdsr-composed-") as tmp:
                run[key] = container(args.horizon, "lockstep", record, args.domain + 1,
                                     Path(tmp))
        with tempfile.TemporaryDirectory(prefix="pdsr-separate-") as tmp:
            run["separate"] = separate_graph(args.horizon, args.domain + 2, Path(tmp))
        rate = floor["round_trips_per_s"]
        print(f"repeat {i}: ping-pong {rate:.0f}/s; steps/s composed+recorder "
              f"{run['composed_recorded']['steps_per_s']:.0f}, composed "
              f"{run['composed_unrecorded']['steps_per_s']:.0f}, separate "
              f"{run['separate']['steps_per_s']:.0f}", file=sys.stderr)
        runs.append(run)
    pp = median([r["ping_pong"]["round_trips_per_s"] for r in runs])
    summary: dict[str, object] = {"ping_pong_round_trips_per_s": pp}
    rows = [("ping-pong floor", f"{pp:.0f} round trips/s", "-")]
    for key, label in (("composed_recorded", "composed lockstep, every topic recorded"),
                       ("composed_unrecorded", "composed lockstep, no recorder"),
                       ("separate", "separate processes lockstep")):
        steps = median([r[key]["steps_per_s"] for r in runs])
        ratio = median([r[key]["steps_per_s"] / r["ping_pong"]["round_trips_per_s"]
                        for r in runs])
        summary[f"{key}_steps_per_s"] = steps
        summary[f"{key}_ratio_to_ping_pong"] = ratio
        summary[f"{key}_rtf"] = steps / CONTROL_RATE_HZ
        rows.append((label, f"{steps:.0f} steps/s = {steps / CONTROL_RATE_HZ:.2f}x real time, "
                     f"{ratio:.2f} of ping-pong", f">= {TARGETS[key + '_rtf']:g}x"))
    lost = [r["composed_recorded"]["messages_lost"] for r in runs]
    rows.append(("composed: messages lost", str(lost), "0"))
    summary["composed_messages_lost"] = lost
    realtime = None
    if args.realtime_seconds > 0:
        floor = ping_pong(4.0, args.domain + 3)  # then the container in the same domain
        with tempfile.TemporaryDirectory(prefix="pdsr-composed-rt-") as tmp:
            realtime = container(args.realtime_seconds, "realtime", True, args.domain + 3,
                                 Path(tmp))
        realtime["ping_pong"] = floor
        rows += [
            ("composed realtime: achieved rate", f"{realtime['achieved_rate_hz']:.1f} Hz",
             "1000 Hz"),
            ("composed realtime: late commands", f"{100 * realtime['late_share']:.2f} %",
             "< 1 %"),
            ("composed realtime: round trip p99", f"{realtime['rtt_p99_ms']:.3f} ms (ping-pong "
             f"{floor['rtt_p99_ms']:.3f})", "< 1 ms"),
            ("composed realtime: CPU", f"{realtime['cpu_cores']:.2f} cores", "< 0.8 cores"),
        ]
    demo = None
    if args.demo:
        with tempfile.TemporaryDirectory(prefix="pdsr-demo-") as tmp:
            demo = demo_wall(Path(tmp), args.domain + 3)
        rows.append(("scripts/demo.sh wall time", f"{demo['demo_wall_s']:.0f} s (offline floor "
                     f"{demo['offline_floor_s']:.1f} s, ratio {demo['ratio_to_offline']:.1f})",
                     "<= 90 s"))
    print_table(f"Composed graph (median of {len(runs)})", rows)
    write_result("composed", {"summary": summary, "runs": runs, "realtime": realtime,
                              "demo": demo, "targets": TARGETS, "horizon_s": args.horizon})


if __name__ == "__main__":
    main()
