"""Test subscriber: receive PlantState and TorqueCommand, write what arrived as JSON.

``python stream_subscriber.py --expect N --out FILE`` exits 0 after N messages (all topics),
1 on timeout; FILE holds ``[[topic, seq, value], ...]`` in arrival order.
"""

from __future__ import annotations

import argparse
import json
import sys
import time


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("--expect", type=int, required=True)
    parser.add_argument("--out", required=True)
    parser.add_argument("--timeout", type=float, default=90.0,
                        help="liveness bound [s]: exit 1 if not all arrived by then")
    parser.add_argument("--plant-field", default="x",
                        help="the PlantState field recorded as the value (default x)")
    args = parser.parse_args()

    import rclpy
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    from pdsr_msgs.msg import PlantState, TorqueCommand

    qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                     reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.VOLATILE)
    received: list = []
    rclpy.init()
    node = rclpy.create_node("stream_subscriber")
    node.create_subscription(PlantState, "/plant_state",
                             lambda m: received.append(["/plant_state", m.seq,
                                                        getattr(m, args.plant_field)]), qos)
    node.create_subscription(TorqueCommand, "/torque_command",
                             lambda m: received.append(["/torque_command", m.state_seq,
                                                        m.torque]), qos)
    print("stream_subscriber: ready", flush=True)
    code = 1
    try:
        deadline = time.monotonic() + args.timeout
        while time.monotonic() < deadline and len(received) < args.expect:
            rclpy.spin_once(node, timeout_sec=0.05)
        code = 0 if len(received) == args.expect else 1
    except KeyboardInterrupt:
        pass
    finally:
        with open(args.out, "w") as stream:
            json.dump(received, stream)
        node.destroy_node()
        rclpy.try_shutdown()
    return code


if __name__ == "__main__":
    sys.exit(main())
