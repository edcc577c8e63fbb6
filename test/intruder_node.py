"""A rogue ROS 2 node for test_security.py: "another host" that knows our address and domain.

    python intruder_node.py TORQUE

It subscribes to ``plant_state`` and publishes ``torque_command`` with the plausible torque
TORQUE [N m] at 100 Hz, answering the newest state it has (seq 0 before any), as a controller
would. It prints ``intruder: spinning`` when set up, ``first plant_state received (seq N)``
once, and ``intruder: states=N commands=M`` at Ctrl-C. Its QoS matches any publisher and
subscriber: best effort to receive, reliable to send. It imports nothing of pdsr but the
messages.
"""

from __future__ import annotations

import sys

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy

from pdsr_msgs.msg import PlantState, TorqueCommand

COMMAND_PERIOD_S = 0.01
DEPTH = 10


class Intruder(Node):
    def __init__(self, torque: float) -> None:
        super().__init__("intruder")
        self.torque = torque
        self.states = 0
        self.commands = 0
        self.newest_seq = 0
        self.create_subscription(PlantState, "plant_state", self._on_state,
                                 QoSProfile(depth=DEPTH,
                                            reliability=ReliabilityPolicy.BEST_EFFORT))
        self.publisher = self.create_publisher(TorqueCommand, "torque_command",
                                               QoSProfile(depth=DEPTH,
                                                          reliability=ReliabilityPolicy.RELIABLE))
        self.create_timer(COMMAND_PERIOD_S, self._command)
        print("intruder: spinning", flush=True)

    def _on_state(self, msg: PlantState) -> None:
        if self.states == 0:
            print(f"first plant_state received (seq {msg.seq})", flush=True)
        self.states += 1
        self.newest_seq = msg.seq

    def _command(self) -> None:
        msg = TorqueCommand()
        msg.state_seq = self.newest_seq
        msg.torque = self.torque
        msg.torque_unsaturated = self.torque
        self.publisher.publish(msg)
        self.commands += 1


def main() -> int:
    torque = float(sys.argv[1])
    rclpy.init()
    node = Intruder(torque)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        print(f"intruder: states={node.states} commands={node.commands}", flush=True)
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
