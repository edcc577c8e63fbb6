"""The implicit TSMC at 250 Hz through the realtime graph: late commands, tracking, watchdog.

Runs the full graph (scenario ``variable_slope_implicit_250hz``, ``mode: realtime``) for
``--seconds`` of wall time, as benchmarks/realtime_1khz.py does, then reads the bag: the
tracking error ``theta - equilibrium`` (PlantState and ControllerState matched by seq) gives
``rms_error_after_1s`` (pdsr_studies.metrics), and the plant log gives the watchdog trips
after the first command. Targets (issue 11): late commands < 1 %, rms <= 1e-4 rad, no
watchdog trip after the first command. Round trips are reported with the ping-pong floor of
the same run.

    python benchmarks/realtime_implicit_250hz.py [--seconds 60] [--domain 36] [--keep DIR]
        [--scenario NAME] [--set KEY=VALUE ...]

``--scenario variable_slope_250hz_delay --set link.command_delay=0.008``: the issue-20 case,
8 ms of command delay in the realtime plant's link model with the measured compensation.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import yaml

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import print_table, write_result
from lockstep_throughput import ping_pong
from realtime_1khz import run_graph

SCENARIO = "variable_slope_implicit_250hz"
TRIP_LINE = "no valid torque command"
RELEASE_LINE = "torque commands are back"
MAX_LAG = 50
"""Most periods back a command is looked for when matching applied torques to commands."""


def tracking(bag: Path) -> dict[str, object]:
    """Metrics of the recorded run (error on the plant's published state)."""
    import numpy as np
    from pdsr_bag.bag_io import read_messages
    from pdsr_studies.metrics import compute_metrics

    states = {msg.seq: msg for _t, _ty, _ns, msg in read_messages(bag, ["/plant_state"])}
    internals = {msg.state_seq: msg for _t, _ty, _ns, msg in
                 read_messages(bag, ["/controller_state"])}
    seqs = sorted(set(states) & set(internals))
    t = np.array([states[n].header.stamp.sec + 1e-9 * states[n].header.stamp.nanosec
                  for n in seqs])
    error = np.array([states[n].theta - internals[n].equilibrium for n in seqs])
    torque = np.array([states[n].applied_torque for n in seqs])
    metrics = compute_metrics(t, error, torque, torque, None, None, -1.0, 1.5)
    periods = sorted({internals[n].sample_period for n in seqs})
    return {"samples": len(seqs), "metrics": metrics, **late_runs(bag, states),
            "sample_periods": periods[:3] + (["..."] if len(periods) > 3 else []),
            "prediction_dropped": sum(not internals[n].disturbance_prediction_valid
                                      for n in seqs)}


def late_runs(bag: Path, states: dict) -> dict[str, int]:
    """How late the applied torques were, from the bag: the step into state ``n + 1`` applied
    the command of state ``n - lag`` (``applied_torque`` equal to that command; the first
    match going back, at most ``MAX_LAG``). Returns the steps with ``lag > 0``, the longest run
    of consecutive such steps and the largest lag (the excursion of issue 11 followed a run of
    late steps: docs/implicit-discretization.md, "Late commands")."""
    from pdsr_bag.bag_io import read_messages

    commands: dict[int, float] = {}
    for _t, _ty, _ns, msg in read_messages(bag, ["/torque_command"]):
        commands.setdefault(msg.state_seq, msg.torque)
    late = longest = run = largest = 0
    for n in sorted(states):
        if n == 0 or n - 1 not in commands:
            continue
        applied = states[n].applied_torque
        lag = next((d for d in range(MAX_LAG) if commands.get(n - 1 - d) == applied), MAX_LAG)
        if lag:
            late += 1
            run += 1
            longest = max(longest, run)
            largest = max(largest, lag)
        else:
            run = 0
    return {"late_applied_steps": late, "longest_late_run": longest, "largest_lag": largest}


def trips_after_first_command(log: str) -> int:
    """Watchdog trips after the plant first held a valid command (the start-up one excluded)."""
    first_release = log.find(RELEASE_LINE)
    if first_release < 0:
        return log.count(TRIP_LINE)
    return log[first_release:].count(TRIP_LINE)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=60.0)
    parser.add_argument("--domain", type=int, default=36)
    parser.add_argument("--keep", type=Path, default=None,
                        help="keep the run's bag and logs in this directory (default: removed)")
    parser.add_argument("--scenario", default=SCENARIO, help=f"scenario ({SCENARIO})")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="a parameter over the scenario's (YAML value), repeatable")
    args = parser.parse_args()
    overrides = {}
    for item in args.set:
        key, sep, value = item.partition("=")
        if not sep or not key:
            parser.error(f"--set {item!r}: expected KEY=VALUE")
        overrides[key] = yaml.safe_load(value)
    floor = ping_pong(4.0, args.domain)
    with tempfile.TemporaryDirectory(prefix="pdsr-implicit-rt-") as scratch:
        tmp = args.keep or scratch
        Path(tmp).mkdir(parents=True, exist_ok=True)
        result = run_graph(args.seconds, args.domain + 1, Path(tmp), scenario=args.scenario,
                           overrides=overrides)
        log = (Path(tmp) / "plant_node.log").read_text()
        result["watchdog_trips_after_first_command"] = trips_after_first_command(log)
        result["tracking"] = tracking(Path(tmp) / "bag")
    metrics = result["tracking"]["metrics"]
    rms = metrics["rms_error_after_1s"]
    rows = [
        ("achieved rate", f"{result['achieved_rate_hz']:.1f} Hz", "250 Hz"),
        ("late commands", f"{100 * result['late_share']:.2f} % ({result['late_commands']} of "
         f"{result['steps']})", "< 1 %"),
        ("rms error after 1 s", f"{rms:.3g} rad", "<= 1e-4 rad"),
        ("max abs error after 2 s", f"{metrics['max_abs_error_after_2s']:.3g} rad", "-"),
        ("watchdog trips after the first command",
         str(result["watchdog_trips_after_first_command"]), "0"),
        ("samples without d_hat", str(result["tracking"]["prediction_dropped"]), "-"),
        ("late steps in the bag: longest run / largest lag",
         f"{result['tracking']['longest_late_run']} / {result['tracking']['largest_lag']} "
         "periods", "-"),
        ("round trip p99", f"{result['rtt_p99_ms']:.3f} ms "
         f"(ping-pong {floor['rtt_p99_ms']:.3f}, ratio "
         f"{result['rtt_p99_ms'] / floor['rtt_p99_ms']:.1f})", "-"),
        ("CPU whole graph", f"{result['cpu_cores_total']:.2f} cores", "-"),
    ]
    print_table(f"Realtime {args.scenario} {' '.join(args.set)} for {args.seconds:g} s", rows)
    met = (result["late_share"] < 0.01 and rms is not None and rms <= 1e-4
           and result["watchdog_trips_after_first_command"] == 0)
    write_result("realtime_implicit_250hz", {"seconds": args.seconds, "scenario": args.scenario,
                                             "overrides": overrides, "ping_pong": floor,
                                             "graph": result, "met": met})


if __name__ == "__main__":
    main()
