"""Test publisher: known pdsr_msgs messages on several topics at a fixed rate.

Message ``i`` on every topic carries values computed by :func:`expected_values` (the tests
compute the same numbers independently of the recorder), stamped ``i * period``.
Run: ``python stream_publisher.py --count N --rate HZ [--min-subscribers K]``.
"""

from __future__ import annotations

import argparse
import sys
import time

TOPICS = ("plant_state", "torque_command", "controller_state", "slope_state", "/clock")


def expected_values(i: int) -> dict[str, float]:
    """The numbers message ``i`` carries (shared by publisher and tests)."""
    return {
        "theta": 0.001 * i - 0.5,
        "theta_dot": (i % 17) * 0.25,
        "x": 1e-4 * i * i,
        "torque": ((i % 50) - 20) / 20.0,
        "reference": 0.3 + 1e-3 * (i % 7),
        "alpha": 0.01 * (i % 11),
    }


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("--count", type=int, default=1000)
    parser.add_argument("--rate", type=float, default=500.0)
    parser.add_argument("--min-subscribers", type=int, default=1)
    parser.add_argument("--wait-topics", default=",".join(TOPICS),
                        help="comma-separated topics that need --min-subscribers before start")
    parser.add_argument("--forever", action="store_true", help="keep publishing past --count")
    args = parser.parse_args()

    import rclpy
    from builtin_interfaces.msg import Time
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    from rosgraph_msgs.msg import Clock

    from pdsr_msgs.msg import ControllerState, PlantState, SlopeState, TorqueCommand

    qos = QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=1000,
        reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE,
    )
    rclpy.init()
    node = rclpy.create_node("stream_publisher")
    pubs = {
        "plant_state": node.create_publisher(PlantState, "plant_state", qos),
        "torque_command": node.create_publisher(TorqueCommand, "torque_command", qos),
        "controller_state": node.create_publisher(ControllerState, "controller_state", qos),
        "slope_state": node.create_publisher(SlopeState, "slope_state", qos),
        "/clock": node.create_publisher(Clock, "/clock", qos),
    }
    try:
        deadline = time.monotonic() + 20.0
        waited = [pubs[name] for name in args.wait_topics.split(",") if name]
        while any(p.get_subscription_count() < args.min_subscribers for p in waited):
            if time.monotonic() > deadline:
                print("stream_publisher: no subscribers", file=sys.stderr)
                return 2
            time.sleep(0.02)
        time.sleep(0.3)  # let the subscriber's matching settle on both sides
        print("stream_publisher: publishing", flush=True)
        period = 1.0 / args.rate
        start = time.monotonic()
        i = 0
        while args.forever or i < args.count:
            target = start + i * period
            delay = target - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            v = expected_values(i)
            ns = round(i * period * 1e9)
            stamp = Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)
            pubs["/clock"].publish(Clock(clock=stamp))
            state = PlantState(seq=i, theta=v["theta"], theta_dot=v["theta_dot"], x=v["x"])
            state.header.stamp = stamp
            state.header.frame_id = "plane"
            pubs["plant_state"].publish(state)
            slope = SlopeState(alpha=v["alpha"])
            slope.header.stamp = stamp
            pubs["slope_state"].publish(slope)
            command = TorqueCommand(
                state_seq=i, torque=v["torque"], torque_unsaturated=2 * v["torque"]
            )
            command.header.stamp = stamp
            pubs["torque_command"].publish(command)
            cstate = ControllerState(state_seq=i, controller="tsmc", reference=v["reference"],
                                     error=v["theta"] - v["reference"])
            cstate.header.stamp = stamp
            pubs["controller_state"].publish(cstate)
            if i % 1000 == 999:
                print(f"stream_publisher: {i + 1}", flush=True)
            i += 1
        for pub in pubs.values():
            pub.wait_for_all_acked(rclpy.duration.Duration(seconds=5.0))
        print(f"stream_publisher: done {i}", flush=True)
        return 0
    except KeyboardInterrupt:
        return 0
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    sys.exit(main())
