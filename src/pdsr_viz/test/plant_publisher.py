"""Test publisher: PlantState on ``plant_state`` and TorqueCommand on ``torque_command`` at a
fixed rate until stopped; sample ``i`` carries the values of :func:`expected`."""

from __future__ import annotations

import argparse
import time


def expected(i: int) -> dict[str, float]:
    """The numbers sample ``i`` carries (the test computes them the same way)."""
    return {"theta": 0.001 * i - 0.2, "alpha": 0.05, "phi": 0.01 * i, "x": 1.0 + 0.001 * i,
            "torque": 0.5 - 0.002 * (i % 100)}


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("--rate", type=float, default=100.0)
    args = parser.parse_args()

    import rclpy
    from builtin_interfaces.msg import Time
    from pdsr_common.qos import STREAM_QOS

    from pdsr_msgs.msg import PlantState, TorqueCommand

    rclpy.init()
    node = rclpy.create_node("plant_publisher")
    plant = node.create_publisher(PlantState, "plant_state", STREAM_QOS)
    command = node.create_publisher(TorqueCommand, "torque_command", STREAM_QOS)
    print("plant_publisher: publishing", flush=True)
    period = 1.0 / args.rate
    start = time.monotonic()
    i = 0
    try:
        while True:
            delay = start + i * period - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            v = expected(i)
            ns = round(i * period * 1e9)
            stamp = Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)
            state = PlantState(seq=i, theta=v["theta"], alpha=v["alpha"], phi=v["phi"],
                               x=v["x"])
            state.header.stamp = stamp
            plant.publish(state)
            answer = TorqueCommand(state_seq=i, torque=v["torque"])
            answer.header.stamp = stamp
            command.publish(answer)
            i += 1
    except KeyboardInterrupt:
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
