"""Realtime mode at 1 kHz: achieved rate, late commands, command round trip, CPU per node.

Runs the full graph (plant_node, slope_scheduler_node, tsmc_node, bag_recorder; the
variable_slope scenario, ``mode: realtime``) for ``--seconds`` of wall time. The recorder runs
on the wall clock (no ``use_sim_time``), so its receive times are a common time base for both
directions: round trip of step n = receipt of ``TorqueCommand(state_seq=n)`` - receipt of
``PlantState(seq=n)``; a command is late when it arrives after ``PlantState(seq=n+1)`` (the
plant has then already stepped with the previous command) or never. The floor (same run): the
ping-pong's round trip. CPU per node from /proc/<pid>/stat over the run.

    python benchmarks/realtime_1khz.py [--seconds 60] [--domain 34]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import (
    cpu_seconds,
    param_args,
    percentile,
    print_table,
    ros_env,
    start_node,
    stop,
    write_result,
)
from lockstep_throughput import NODES, ping_pong


def run_graph(seconds: float, domain: int, tmp: Path) -> dict[str, object]:
    env = ros_env(domain)
    args = param_args("variable_slope", {"horizon": seconds, "mode": "realtime",
                                         "bag.path": str(tmp / "bag")}, tmp)
    procs = {}
    try:
        for name, pkg in NODES:
            procs[name] = start_node(pkg, name, args, env, tmp / f"{name}.log")
        time.sleep(1.0)
        procs["plant_node"] = start_node("pdsr_sim", "plant_node",
                                         [*args, "-p", "min_subscribers:=2"], env,
                                         tmp / "plant_node.log")
        log = tmp / "plant_node.log"
        cpu0 = None
        deadline = time.monotonic() + seconds + 60
        while procs["plant_node"].poll() is None:
            if cpu0 is None and "starting at t = 0" in log.read_text():
                cpu0 = {n: cpu_seconds(p.pid) for n, p in procs.items()}
                wall0 = time.monotonic()
            if cpu0 is not None:
                last = {n: cpu_seconds(p.pid) for n, p in procs.items()}
                wall = time.monotonic() - wall0
            if time.monotonic() > deadline:
                raise RuntimeError("realtime graph did not finish")
            time.sleep(0.05)
    finally:
        stop([p for n, p in procs.items() if n != "bag_recorder"])
        stop([p for n, p in procs.items() if n == "bag_recorder"])
    if cpu0 is None:
        raise RuntimeError("the plant never started: " + log.read_text()[-2000:])
    cpu = {n: (last[n] - cpu0[n]) / wall for n in procs}

    from pdsr_bag.bag_io import read_messages

    state_time: dict[int, int] = {}
    command_time: dict[int, int] = {}
    for topic, _type, log_ns, msg in read_messages(tmp / "bag",
                                                   ["/plant_state", "/torque_command"]):
        if topic == "/plant_state":
            state_time.setdefault(msg.seq, log_ns)
        else:
            command_time.setdefault(msg.state_seq, log_ns)
    seqs = sorted(state_time)
    rtts = []
    late = 0
    for n in seqs[:-1]:
        answered = command_time.get(n)
        if answered is None or (n + 1 in state_time and answered > state_time[n + 1]):
            late += 1
        if answered is not None:
            rtts.append((answered - state_time[n]) / 1e6)
    rtts.sort()
    span = (state_time[seqs[-1]] - state_time[seqs[0]]) / 1e9
    return {"states": len(seqs), "commands": len(command_time),
            "achieved_rate_hz": (len(seqs) - 1) / span if span > 0 else float("nan"),
            "late_share": late / max(1, len(seqs) - 1),
            "rtt_p50_ms": percentile(rtts, 0.5), "rtt_p99_ms": percentile(rtts, 0.99),
            "rtt_max_ms": rtts[-1] if rtts else float("nan"),
            "cpu_cores_by_node": cpu, "cpu_cores_total": sum(cpu.values())}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=60.0)
    parser.add_argument("--domain", type=int, default=34)
    args = parser.parse_args()
    floor = ping_pong(4.0, args.domain)
    with tempfile.TemporaryDirectory(prefix="pdsr-realtime-") as tmp:
        result = run_graph(args.seconds, args.domain + 1, Path(tmp))
    cpu = result["cpu_cores_by_node"]
    rows = [
        ("achieved rate", f"{result['achieved_rate_hz']:.1f} Hz", "1000 Hz"),
        ("late commands", f"{100 * result['late_share']:.2f} %", "< 2 %"),
        ("round trip p50", f"{result['rtt_p50_ms']:.3f} ms "
         f"(ping-pong {floor['rtt_p50_ms']:.3f})", "-"),
        ("round trip p99", f"{result['rtt_p99_ms']:.3f} ms "
         f"(ping-pong {floor['rtt_p99_ms']:.3f})", "< 2 ms"),
        ("round trip max", f"{result['rtt_max_ms']:.1f} ms "
         f"(ping-pong {floor['rtt_max_ms']:.1f})", "-"),
    ] + [(f"CPU {name}", f"{value:.2f} cores", "-") for name, value in sorted(cpu.items())] + [
        ("CPU whole graph", f"{result['cpu_cores_total']:.2f} cores", "< 1.2 cores")]
    print_table(f"Realtime 1 kHz for {args.seconds:g} s", rows)
    met = (result["late_share"] < 0.02 and result["rtt_p99_ms"] < 2.0
           and result["cpu_cores_total"] < 1.2)
    write_result("realtime_1khz", {"seconds": args.seconds, "ping_pong": floor,
                                   "graph": result, "met": met})


if __name__ == "__main__":
    main()
