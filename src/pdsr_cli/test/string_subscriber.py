"""Test subscriber: std_msgs/String on the given topics, writes what arrived as JSON.

``python string_subscriber.py --topics /a /b --out FILE [--expect N]`` prints "ready" once
subscribed; exits 0 after N messages (all topics) or at SIGINT, after taking every message
already delivered; FILE holds ``[[topic, data], ...]`` in arrival order.
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
import time


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("--topics", nargs="+", required=True)
    parser.add_argument("--out", required=True)
    parser.add_argument("--expect", type=int, default=0, help="0: until SIGINT")
    parser.add_argument("--timeout", type=float, default=120.0)
    args = parser.parse_args()

    import rclpy
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    from rclpy.signals import SignalHandlerOptions
    from std_msgs.msg import String

    qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                     reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.VOLATILE)
    received: list = []
    stop = {"now": False}
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    signal.signal(signal.SIGINT, lambda _s, _f: stop.update(now=True))
    node = rclpy.create_node("string_subscriber")
    for topic in args.topics:
        node.create_subscription(String, topic,
                                 lambda m, topic=topic: received.append([topic, m.data]), qos)
    print("string_subscriber: ready", flush=True)
    deadline = time.monotonic() + args.timeout
    try:
        while not stop["now"] and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.05)
            if args.expect and len(received) >= args.expect:
                break
        if stop["now"]:
            before = -1
            while before != len(received):  # take what has been delivered already
                before = len(received)
                for _ in range(50):
                    rclpy.spin_once(node, timeout_sec=0.01)
    finally:
        with open(args.out, "w") as stream:
            json.dump(received, stream)
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
