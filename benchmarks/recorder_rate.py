"""bag_recorder: the sustained message rate it records without loss, against the writer alone.

Floor (same run): the rosbags MCAP writer alone (``pdsr_bag.bag_io.BagWriter.write``) writing
serialized ``PlantState`` messages in a loop, messages/s. Measured: a publisher process sends
``PlantState`` at a requested rate for ``--seconds`` into a running ``bag_recorder``; a rate
counts as sustained when every published message is in the bag (none lost) and the publisher
reached >= 95 % of the requested rate.

    python benchmarks/recorder_rate.py [--rates 1000,2000,5000,10000] [--seconds 3]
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
    print_table,
    ros_env,
    start_state_recorder,
    state_publisher_script,
    stop,
    write_result,
)

PUBLISHER = state_publisher_script("bench_publisher", """
msg = PlantState()
n = 0
start = time.perf_counter()
while True:
    now = time.perf_counter() - start
    if now >= seconds:
        break
    due = int(now * rate) + 1
    while n < due:
        msg.seq = n
        msg.theta = 1e-3 * n
        pub.publish(msg)
        n += 1
    time.sleep(0.0005)
elapsed = time.perf_counter() - start
print(f"{n} {elapsed}")
node.destroy_node()
rclpy.try_shutdown()
""")


def writer_alone(count: int = 200_000) -> float:
    """Messages/s of the bag writer alone on serialized PlantState bytes."""
    from pdsr_bag.bag_io import BagWriter
    from rclpy.serialization import serialize_message

    from pdsr_msgs.msg import PlantState

    data = serialize_message(PlantState())
    with tempfile.TemporaryDirectory(prefix="pdsr-writer-") as tmp:
        writer = BagWriter(Path(tmp) / "bag")
        writer.open()
        connection = writer.add_topic("/plant_state", "pdsr_msgs/msg/PlantState")
        started = time.perf_counter()
        for n in range(count):
            writer.write(connection, n, data)
        writer.close()
        return count / (time.perf_counter() - started)


def record(rate: float, seconds: float, domain: int, tmp: Path) -> dict[str, object]:
    from pdsr_bag.bag_io import message_counts

    env = ros_env(domain)
    bag = tmp / f"bag_{int(rate)}"
    recorder = start_state_recorder(bag, env, tmp / f"recorder_{int(rate)}.log")
    try:
        out = subprocess.run([sys.executable, "-c", PUBLISHER, str(rate), str(seconds)],
                             env=env, capture_output=True, text=True, timeout=120 + seconds,
                             check=True).stdout.split()
        time.sleep(1.0)  # let the recorder drain its queue
    finally:
        stop([recorder])
    published, elapsed = int(out[0]), float(out[1])
    summary = {}
    for line in (tmp / f"recorder_{int(rate)}.log").read_text().splitlines():
        if line.startswith("bag_recorder summary: "):
            summary = json.loads(line.split(": ", 1)[1])
    recorded = message_counts(bag).get("/plant_state", 0)
    return {"requested_hz": rate, "published": published, "published_hz": published / elapsed,
            "recorded": recorded, "lost": published - recorded,
            "lost_events": summary.get("lost_messages"),
            "sustained": recorded == published and published / elapsed >= 0.95 * rate}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rates", default="2000,5000,10000,20000,40000")
    parser.add_argument("--seconds", type=float, default=3.0)
    parser.add_argument("--domain", type=int, default=38)
    args = parser.parse_args()
    floor = writer_alone()
    steps = []
    with tempfile.TemporaryDirectory(prefix="pdsr-recorder-") as tmp:
        for i, rate in enumerate(float(r) for r in args.rates.split(",")):
            step = record(rate, args.seconds, args.domain + i, Path(tmp))
            steps.append(step)
            print(f"{rate:.0f} Hz: published {step['published_hz']:.0f}/s, lost {step['lost']}",
                  file=sys.stderr)
            if not step["sustained"]:
                break
    sustained = max((s["requested_hz"] for s in steps if s["sustained"]), default=0.0)
    rows = [("rosbags writer alone", f"{floor:.0f} msg/s", "-"),
            ("recorder, sustained without loss", f"{sustained:.0f} msg/s", "-"),
            ("recorder / writer", f"{sustained / floor:.3f}", "-")]
    rows += [(f"  at {s['requested_hz']:.0f} Hz", f"published {s['published_hz']:.0f}/s, "
              f"lost {s['lost']}", "") for s in steps]
    print_table("Recorder rate (PlantState)", rows)
    write_result("recorder_rate", {"writer_alone_msg_per_s": floor,
                                   "sustained_msg_per_s": sustained,
                                   "ratio": sustained / floor, "steps": steps,
                                   "graph_needs_msg_per_s_at_1kHz": 7000})


if __name__ == "__main__":
    main()
