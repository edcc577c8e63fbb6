"""Realtime mode at 1 kHz: achieved rate, late commands, command round trip, CPU per node.

Runs the full graph (plant_node, slope_scheduler_node, tsmc_node, bag_recorder; the
variable_slope scenario, ``mode: realtime``) for ``--seconds`` of wall time. Rate, late commands
and round trips are the plant's own figures (its final log line; definitions in
docs/architecture.md): achieved rate = steps / wall time since step 0; a step from ``t_n`` is
late when the newest command the plant holds then does not answer ``PlantState(seq=n)``; round
trip of state n = plant's monotonic clock from publishing ``PlantState(seq=n)`` to receiving
``TorqueCommand(state_seq=n)``, the same measurement as the ping-pong floor (same run). The bag
is checked for completeness (every state recorded). CPU per node from /proc/<pid>/stat.

    python benchmarks/realtime_1khz.py [--seconds 60] [--domain 34]
"""

from __future__ import annotations

import argparse
import re
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import (
    cpu_seconds,
    param_args,
    print_table,
    ros_env,
    start_node,
    stop,
    write_result,
)
from lockstep_throughput import NODES, ping_pong

FINAL_LINE = re.compile(
    r"reached after (?P<steps>\d+) steps .*achieved rate: (?P<rate>[\d.]+) Hz, late commands: "
    r"(?P<late>\d+) .*round trip p50/p99/max: (?P<p50>[\d.na]+)/(?P<p99>[\d.na]+)/"
    r"(?P<max>[\d.na]+) ms \((?P<answered>\d+) answered\), skipped periods: (?P<skipped>\d+)")


def run_graph(seconds: float, domain: int, tmp: Path, scenario: str = "variable_slope",
              overrides: dict[str, object] | None = None) -> dict[str, object]:
    env = ros_env(domain)
    args = param_args(scenario, {**(overrides or {}), "horizon": seconds, "mode": "realtime",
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

    final = FINAL_LINE.search(log.read_text())
    if final is None:
        raise RuntimeError("no final timing line in the plant log: " + log.read_text()[-2000:])
    steps = int(final["steps"])

    from pdsr_bag.bag_io import read_messages

    recorded = {msg.seq for _t, _ty, _ns, msg in read_messages(tmp / "bag", ["/plant_state"])}
    return {"steps": steps, "states_recorded": len(recorded),
            "achieved_rate_hz": float(final["rate"]),
            "late_commands": int(final["late"]), "late_share": int(final["late"]) / max(1, steps),
            "answered": int(final["answered"]), "skipped_periods": int(final["skipped"]),
            "rtt_p50_ms": float(final["p50"]), "rtt_p99_ms": float(final["p99"]),
            "rtt_max_ms": float(final["max"]),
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
        ("late commands", f"{100 * result['late_share']:.2f} % ({result['late_commands']} of "
         f"{result['steps']})", "< 2 %"),
        ("states recorded", f"{result['states_recorded']} of {result['steps'] + 1}", "all"),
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
