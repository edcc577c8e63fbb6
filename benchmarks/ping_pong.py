"""Floor for the lockstep graph: a bare rclpy ping-pong of the project's message types.

Process A publishes ``PlantState`` and waits for the ``TorqueCommand`` answering it; process B
answers each state at once. Both single-threaded, same QoS as the graph. Prints and returns
round trips per second.

    python benchmarks/ping_pong.py [--seconds S] [--domain ID]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time

SERVER = """
import rclpy
from rclpy.node import Node
from pdsr_msgs.msg import PlantState, TorqueCommand
from pdsr_common.qos import STREAM_QOS
rclpy.init()
node = Node("pong")
pub = node.create_publisher(TorqueCommand, "torque_command", STREAM_QOS)
reply = TorqueCommand()
def answer(state):
    reply.header.stamp = state.header.stamp
    reply.state_seq = state.seq
    pub.publish(reply)
node.create_subscription(PlantState, "plant_state", answer, STREAM_QOS)
try:
    rclpy.spin(node)
except KeyboardInterrupt:
    pass
finally:
    node.destroy_node()
    rclpy.try_shutdown()
"""


def measure(seconds: float, domain_id: int) -> dict[str, float]:
    """Run the ping-pong for ``seconds`` of wall time; return rates and round-trip times."""
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    os.environ.update(ROS_DOMAIN_ID=str(domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    import rclpy
    from pdsr_common.qos import STREAM_QOS
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node

    from pdsr_msgs.msg import PlantState, TorqueCommand

    server = subprocess.Popen([sys.executable, "-c", SERVER], env=env)
    rclpy.init()
    node = Node("ping")
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    publisher = node.create_publisher(PlantState, "plant_state", STREAM_QOS)
    answered = {"seq": -1}
    node.create_subscription(
        TorqueCommand,
        "torque_command",
        lambda msg: answered.__setitem__("seq", msg.state_seq),
        STREAM_QOS,
    )
    state = PlantState()
    round_trips: list[float] = []
    try:
        deadline = time.monotonic() + 30.0
        while (
            publisher.get_subscription_count() == 0 or node.count_publishers("torque_command") == 0
        ):
            executor.spin_once(timeout_sec=0.05)
            if time.monotonic() > deadline:
                raise RuntimeError("ping-pong server not discovered")
        time.sleep(0.5)
        start = time.perf_counter()
        seq = 0
        while time.perf_counter() - start < seconds:
            state.seq = seq
            sent = time.perf_counter()
            publisher.publish(state)
            while answered["seq"] != seq:
                executor.spin_once(timeout_sec=1.0)
            round_trips.append(time.perf_counter() - sent)
            seq += 1
        elapsed = time.perf_counter() - start
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
        server.send_signal(2)
        try:
            server.wait(timeout=10)
        except subprocess.TimeoutExpired:
            server.kill()
    round_trips.sort()
    n = len(round_trips)
    return {
        "round_trips_per_s": n / elapsed,
        "rtt_p50_ms": 1e3 * round_trips[n // 2],
        "rtt_p99_ms": 1e3 * round_trips[int(0.99 * (n - 1))],
        "rtt_max_ms": 1e3 * round_trips[-1],
        "samples": n,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=5.0)
    parser.add_argument("--domain", type=int, default=90)
    args = parser.parse_args()
    print(json.dumps(measure(args.seconds, args.domain), indent=2))


if __name__ == "__main__":
    main()
