"""Shared helpers of the benchmark scripts (not a test module).

Every DDS process gets ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``, the machine-only DDS profile
(config/fastdds_local.xml, through scripts/dds_profile.py) and a ``ROS_DOMAIN_ID`` of its own
from 30-59 (or HAND_DOMAINS); processes are stopped by PID only (SIGINT, then SIGTERM, then
SIGKILL).
"""

from __future__ import annotations

import json
import os
import platform
import re
import signal
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "results"
CONFIG = ROOT / "config"
CLK_TCK = os.sysconf("SC_CLK_TCK")
sys.path.insert(0, str(ROOT / "scripts"))
from dds_profile import dds_environment  # noqa: E402  (scripts/ is not a package)


def base_files() -> list[Path]:
    """The base parameter files in layering order (config/layers.txt, the one list)."""
    from pdsr_sim.config_files import base_config_files

    return base_config_files(CONFIG)


HAND_DOMAINS = (150, 214)
"""Domains handed to people running benchmarks by hand beside others (outside the test pool)."""


def ros_env(domain: int) -> dict[str, str]:
    if not (30 <= domain <= 59 or HAND_DOMAINS[0] <= domain <= HAND_DOMAINS[1]):
        raise ValueError(f"benchmark domains are 30-59 or {HAND_DOMAINS[0]}-{HAND_DOMAINS[1]}, "
                         f"got {domain}")
    return dict(os.environ, **dds_environment(), ROS_DOMAIN_ID=str(domain),
                ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", PYTHONUNBUFFERED="1")


def machine() -> dict[str, object]:
    model = "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    try:
        load = os.getloadavg()[0]
    except OSError:
        load = float("nan")
    return {"nproc": os.cpu_count(), "cpu_model": model, "python": platform.python_version(),
            "loadavg_1min_at_start": load}


def cpu_seconds(pid: int) -> float:
    """utime + stime of ``pid`` [s] from /proc/<pid>/stat (0 if it is gone)."""
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return 0.0
    fields = text.rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / CLK_TCK


def param_args(scenario: str, overrides: dict[str, object], tmp: Path) -> list[str]:
    files = [*base_files(), CONFIG / "scenarios" / f"{scenario}.yaml"]
    override = tmp / "overrides.yaml"
    lines = ["/**:", "  ros__parameters:"] + [f"    {k}: {json.dumps(v)}"
                                               for k, v in overrides.items()]
    override.write_text("\n".join(lines) + "\n")
    args = ["--ros-args"]
    for path in [*files, override]:
        args += ["--params-file", str(path)]
    return args


def start_node(pkg: str, exe: str, args: list[str], env: dict[str, str],
               log: Path) -> subprocess.Popen:
    """``ros2 run pkg exe args`` (scripts/ros2_run.sh execs, so the PID is the node's)."""
    handle = open(log, "w")
    return subprocess.Popen([str(ROOT / "scripts" / "ros2_run.sh"), pkg, exe, *args], env=env,
                            stdout=handle, stderr=subprocess.STDOUT)


def stop(processes: list[subprocess.Popen], timeout: float = 10.0) -> None:
    """Stop ``processes`` by PID: SIGINT, then SIGTERM, then SIGKILL."""
    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
        alive = [p for p in processes if p.poll() is None]
        if not alive:
            return
        for p in alive:
            try:
                p.send_signal(sig)
            except ProcessLookupError:
                pass
        deadline = time.monotonic() + timeout
        for p in alive:
            try:
                p.wait(timeout=max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                pass


MATCHED_STATE_PUBLISHER = """
import sys, time, rclpy
from rclpy.node import Node
from pdsr_msgs.msg import PlantState
from pdsr_common.qos import STREAM_QOS
rate, seconds = float(sys.argv[1]), float(sys.argv[2])
rclpy.init()
node = Node("{node_name}")
pub = node.create_publisher(PlantState, "plant_state", STREAM_QOS)
deadline = time.monotonic() + 30
while pub.get_subscription_count() == 0:
    time.sleep(0.05)
    if time.monotonic() > deadline:
        sys.exit("no recorder")
time.sleep(1.0)
"""
"""Opening of a ``python -c`` script (argv: rate [Hz], seconds [s]): a PlantState publisher
with the plant's QoS, matched to a recorder, 1 s after the match; the benchmark adds its loop."""


def state_publisher_script(node_name: str, loop: str) -> str:
    """A ``python -c`` script: MATCHED_STATE_PUBLISHER as ``node_name``, then ``loop``."""
    return MATCHED_STATE_PUBLISHER.replace("{node_name}", node_name) + loop


PLANT_LOG_LINE = re.compile(r"\[(\d+\.\d+)\] \[plant_node\]: (.*)")
"""A plant_node log line: its stamp [s] and its text."""
REACHED = re.compile(r"reached after (\d+) steps")


def lockstep_figures(log: Path) -> dict[str, float]:
    """Steps, wall time [s] and steps/s from the plant's start and finish log lines."""
    start = end = None
    steps = 0
    for line in log.read_text().splitlines():
        match = PLANT_LOG_LINE.search(line)
        if not match:
            continue
        if "starting at t = 0" in match.group(2):
            start = float(match.group(1))
        reached = REACHED.search(match.group(2))
        if reached:
            end, steps = float(match.group(1)), int(reached.group(1))
    if start is None or end is None or end <= start:
        raise RuntimeError(f"{log} lacks the plant's start/finish lines")
    return {"steps": steps, "wall_s": end - start, "steps_per_s": steps / (end - start)}


def start_state_recorder(bag: Path, env: dict[str, str], log: Path) -> subprocess.Popen:
    """A bag_recorder of /plant_state alone into ``bag`` (the recorder benchmarks' subject)."""
    return start_node("pdsr_bag", "bag_recorder",
                      ["--ros-args", "-p", f"bag.path:={bag}", "-p", "bag.topics:=plant_state"],
                      env, log)


def median(values: list[float]) -> float:
    return statistics.median(values) if values else float("nan")


def percentile(sorted_values: list[float], q: float) -> float:
    if not sorted_values:
        return float("nan")
    return sorted_values[min(len(sorted_values) - 1, int(q * (len(sorted_values) - 1)))]


def print_table(title: str, rows: list[tuple[str, str, str]]) -> None:
    """Rows of (quantity, measured, target)."""
    width = [max(len(r[i]) for r in [*rows, ("quantity", "measured", "target")])
             for i in range(3)]
    print(f"\n{title}")
    header = ("quantity", "measured", "target")
    print("  " + "  ".join(h.ljust(w) for h, w in zip(header, width, strict=True)))
    for row in rows:
        print("  " + "  ".join(c.ljust(w) for c, w in zip(row, width, strict=True)))


def write_result(name: str, data: dict[str, object]) -> Path:
    RESULTS.mkdir(exist_ok=True)
    data = {"benchmark": name, "time": time.strftime("%Y-%m-%dT%H:%M:%S"),
            "machine": machine(), **data}
    path = RESULTS / f"{name}.json"
    path.write_text(json.dumps(data, indent=2) + "\n")
    print(f"-> {path}", file=sys.stderr)
    return path
