"""A recorder stalled beside a 1 kHz stream with the plant's QoS: what the bag loses, and whether
the recorder and the health gate's count see it.

A publisher sends ``PlantState`` (``pdsr_common.qos.STREAM_QOS``: reliable, keep-last 1000) at
``--rate`` for ``--seconds``; ``--stall-at`` s after its first message the recorder process is
stopped with SIGSTOP (every thread, its DDS ones too) for each of ``--stalls`` seconds, then
continued. The bag's seqs are counted with ``pdsr_bag.stream_check`` against the published
count; the recorder's own lost-sample count is its bag's ``pdsr_bag.lost_messages``.
docs/reliability.md, "Recorder losses".

    python benchmarks/recorder_stall.py [--stalls 0.5,3] [--rate 1000] [--seconds 6]
"""

from __future__ import annotations

import argparse
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import (
    print_table,
    ros_env,
    start_state_recorder,
    state_publisher_script,
    stop,
    write_result,
)

PUBLISHER = state_publisher_script("stall_publisher", """
from rclpy.duration import Duration
print("publishing", flush=True)
msg = PlantState()
count = int(rate * seconds)
start = time.perf_counter()
for n in range(count):
    delay = start + n / rate - time.perf_counter()
    if delay > 0:
        time.sleep(delay)
    msg.seq = n
    pub.publish(msg)
pub.wait_for_all_acked(Duration(seconds=5.0))
print(f"published {count}", flush=True)
node.destroy_node()
rclpy.try_shutdown()
""")


def stalled_run(stall_s: float, args: argparse.Namespace, domain: int, tmp: Path
                ) -> dict[str, object]:
    from pdsr_bag.bag_io import BagReader
    from pdsr_bag.stream_check import stream_losses

    env = ros_env(domain)
    bag = tmp / f"bag_{stall_s:g}"
    recorder = start_state_recorder(bag, env, tmp / f"recorder_{stall_s:g}.log")
    try:
        publisher = subprocess.Popen([sys.executable, "-c", PUBLISHER, str(args.rate),
                                      str(args.seconds)], env=env, stdout=subprocess.PIPE,
                                     text=True)
        for line in publisher.stdout:
            if line.startswith("publishing"):
                break
        time.sleep(args.stall_at)
        recorder.send_signal(signal.SIGSTOP)
        time.sleep(stall_s)
        recorder.send_signal(signal.SIGCONT)
        tail = publisher.stdout.read()
        publisher.wait(timeout=120)
        time.sleep(1.0)
    finally:
        recorder.send_signal(signal.SIGCONT)
        stop([recorder])
    published = int(tail.split()[-1]) if tail.split() else 0
    reader = BagReader(bag)
    seqs = [int(item.message.seq) for item in reader.messages(["/plant_state"])]
    losses = stream_losses(seqs, published, "/plant_state")
    return {"stall_s": stall_s, "published": published, "recorded": losses.recorded,
            "lost": losses.lost, "missing": [list(pair) for pair in losses.missing],
            "recorder_lost_events": reader.custom_data.get("pdsr_bag.lost_messages"),
            "writer_history_s": 1000 / args.rate}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--stalls", default="0.5,3", help="stall lengths [s], comma-separated")
    parser.add_argument("--rate", type=float, default=1000.0)
    parser.add_argument("--seconds", type=float, default=6.0)
    parser.add_argument("--stall-at", type=float, default=1.5)
    parser.add_argument("--domain", type=int, default=39)
    args = parser.parse_args()
    runs = []
    with tempfile.TemporaryDirectory(prefix="pdsr-stall-") as tmp:
        for index, stall in enumerate(float(s) for s in args.stalls.split(",")):
            runs.append(stalled_run(stall, args, args.domain + index, Path(tmp)))
    rows = [(f"stall {run['stall_s']:g} s (history {run['writer_history_s']:g} s)",
             f"{run['recorded']} of {run['published']}, lost {run['lost']} "
             f"(missing {run['missing'][:2]})", f"recorder counted {run['recorder_lost_events']}")
            for run in runs]
    print_table("Recorder stalled beside a stream (PlantState, STREAM_QOS)", rows)
    write_result("recorder_stall", {"rate_hz": args.rate, "runs": runs})


if __name__ == "__main__":
    main()
