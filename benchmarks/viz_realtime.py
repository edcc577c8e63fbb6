"""pdsr_viz's cost to a realtime run: late commands with and without the viewer and a client.

Runs ``scripts/run_scenario.sh variable_slope_implicit_250hz --mode realtime --duration S``
alternately without and with ``pdsr_viz`` plus one WebSocket client (in this process, a thread)
subscribed to every channel the viewer advertises, and reads the plant's final line
(``late commands: N (x %)``). With the viewer it also counts the ``/plant_state`` messages the
client received against the samples of the run. Target (issue 21): the late share with the
viewer within 0.2 points of the run without; >= 95 % of /plant_state received. Not a test.

    python benchmarks/viz_realtime.py [--seconds 20] [--pairs 1] [--domain 190] [--port 8765]
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src" / "pdsr_viz" / "test"))
from _common import cpu_seconds, print_table, write_result
from foxglove_client import FoxgloveClient

ROOT = Path(__file__).resolve().parents[1]

SCENARIO = "variable_slope_implicit_250hz"
LATE = re.compile(r"achieved rate: ([\d.]+) Hz, late commands: (\d+) \(([\d.]+) ?%\)")
SAMPLES = re.compile(r"\((\d+) answered\)")
RELAYED = re.compile(r"/plant_state (\d+)")
"""The viewer's final line: messages relayed per topic."""


def load() -> str:
    return subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()


def run_env(domain: int) -> dict[str, str]:
    return dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
                PYTHONUNBUFFERED="1")


def scenario(seconds: float, domain: int, out: Path) -> dict[str, object]:
    """One run; the plant's final line parsed."""
    result = subprocess.run(
        ["bash", str(ROOT / "scripts" / "run_scenario.sh"), SCENARIO, "--mode", "realtime",
         "--duration", str(seconds), "--domain", str(domain), "--out", str(out)],
        capture_output=True, text=True, env=run_env(domain), timeout=600)
    text = result.stdout + result.stderr
    for log in (out / "logs").glob("plant*.log"):
        text += log.read_text(errors="replace")
    match = LATE.findall(text)
    if not match:
        raise RuntimeError(f"no 'late commands' line (exit {result.returncode}):\n{text[-2000:]}")
    rate, late, share = match[-1]
    answered = SAMPLES.findall(text)
    return {"rate_hz": float(rate), "late": int(late), "late_percent": float(share),
            "answered": int(answered[-1]) if answered else None, "load": load()}


class Client(threading.Thread):
    """Subscribes to every advertised channel and counts what arrives, until stopped."""

    def __init__(self, url: str) -> None:
        super().__init__(daemon=True)
        self.url = url
        self.counts: dict[str, int] = {}
        self.stop_event = threading.Event()
        self.error: str | None = None

    def run(self) -> None:
        deadline = time.monotonic() + 30
        client = None
        while client is None and time.monotonic() < deadline:
            try:
                client = FoxgloveClient(self.url)
            except OSError:
                time.sleep(0.2)
        if client is None:
            self.error = "could not connect"
            return
        try:
            while not self.stop_event.is_set():
                client.subscribe_all()
                item = client.receive(0.2)
                if item is not None:
                    topic = client.channels.get(item[0], {}).get("topic", "?")
                    self.counts[topic] = self.counts.get(topic, 0) + 1
        finally:
            client.close()


def with_viewer(seconds: float, domain: int, port: int, out: Path) -> dict[str, object]:
    env = run_env(domain)
    log = out.parent / f"{out.name}-viz.log"
    with log.open("w") as stream:
        viz = subprocess.Popen([str(ROOT / "ros2_ws" / "install" / "pdsr_viz" / "lib"
                                    / "pdsr_viz" / "pdsr_viz"), "--port", str(port),
                                "--ros-args", "-p", "viz.discovery_period:=0.2"],
                               env=env, stdout=stream, stderr=subprocess.STDOUT)
    client = Client(f"ws://127.0.0.1:{port}")
    try:
        client.start()
        time.sleep(2.0)  # the server is up and the client connected before the run starts
        cpu_before = cpu_seconds(viz.pid)
        result = scenario(seconds, domain, out)
        result["viewer_cpu_s"] = round(cpu_seconds(viz.pid) - cpu_before, 2)
    finally:
        client.stop_event.set()
        client.join(timeout=10)
        viz.send_signal(2)
        try:
            viz.wait(timeout=10)
        except subprocess.TimeoutExpired:
            viz.kill()
    relayed = RELAYED.findall(log.read_text(errors="replace"))
    result["plant_state_relayed"] = int(relayed[-1]) if relayed else None
    received = client.counts.get("/plant_state", 0)
    result.update(client_error=client.error, client_counts=dict(client.counts),
                  plant_state_received=received)
    return result


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=20.0)
    parser.add_argument("--pairs", type=int, default=1)
    parser.add_argument("--domain", type=int, default=190)
    parser.add_argument("--port", type=int, default=8765)
    args = parser.parse_args()
    runs: list[dict[str, object]] = []
    with tempfile.TemporaryDirectory() as tmp:
        for pair in range(args.pairs):
            base = scenario(args.seconds, args.domain, Path(tmp) / f"without{pair}")
            runs.append({"viewer": False, **base})
            print(f"without viewer: {base}", flush=True)
            viewed = with_viewer(args.seconds, args.domain, args.port, Path(tmp) / f"with{pair}")
            runs.append({"viewer": True, **viewed})
            print(f"with viewer:    {viewed}", flush=True)
    rows = [("with" if r["viewer"] else "without", f"{r['late_percent']:.2f} % late",
             f"{r['rate_hz']} Hz; {r['load']}") for r in runs]
    print_table("realtime 250 Hz, with and without pdsr_viz + one client", rows)
    write_result("viz_realtime", {"seconds": args.seconds, "runs": runs})
    return 0


if __name__ == "__main__":
    sys.exit(main())
