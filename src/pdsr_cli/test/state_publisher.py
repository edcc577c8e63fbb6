"""Test publisher: ``PlantState(seq=i, theta=THETA_STEP * i)`` on plant_state at --rate Hz,
forever (until SIGINT). Run: ``python state_publisher.py [--rate HZ]``."""

from __future__ import annotations

import argparse
import sys
import time

THETA_STEP = 1e-3
"""theta of message i is THETA_STEP * i [rad] (the tests check it against seq)."""


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("--rate", type=float, default=20.0)
    args = parser.parse_args()

    import rclpy
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    from pdsr_msgs.msg import PlantState

    qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                     reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
    rclpy.init()
    node = rclpy.create_node("state_publisher")
    publisher = node.create_publisher(PlantState, "plant_state", qos)
    print("state_publisher: publishing", flush=True)
    try:
        i = 0
        start = time.monotonic()
        while True:
            delay = start + i / args.rate - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            message = PlantState(seq=i, theta=THETA_STEP * i)
            message.header.frame_id = "plane"
            publisher.publish(message)
            i += 1
    except KeyboardInterrupt:
        return 0
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    sys.exit(main())
