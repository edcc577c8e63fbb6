"""pdsr_viz: the graph (or a bag) on a Foxglove WebSocket server, with a 3D scene of the robot.

    pdsr_viz [--host H] [--port P] [--allow-remote] [--scene-rate HZ] [--ros-args ...]
    pdsr_viz --bag BAG [--rate R] [--loop] [--wait-for-client] [--host H] [--port P] ...

Live: every topic of the graph (found every ``viz.discovery_period``, hidden ones left out) is
taken raw by a best-effort subscription and relayed as it came (CDR, ros2msg schema); the scene
(:data:`pdsr_viz.server.SCENE_TOPIC`, :data:`pdsr_viz.server.TRANSFORMS_TOPIC`) is drawn by a
timer at ``viz.scene_rate_hz`` from the newest state. The node
is composable: ``container ... pdsr_viz.viz_node:VizNode`` (it stops its server in
``destroy_node``). ``--bag``: no ROS graph (the ROS-free :mod:`pdsr_viz.replay`), the bag's
messages paced by their log times. A non-loopback ``--host`` is refused (exit 2, one line)
without ``--allow-remote``.
"""

from __future__ import annotations

import argparse
import sys
import threading

from pdsr_bag.bag_io import make_typestore
from pdsr_bag.bag_recorder import message_class
from pdsr_common.node_main import EXIT_BAD_PARAMETER, EXIT_FAILURE, EXIT_OK, run_node
from pdsr_common.ros_parameters import ParameterError, declare_parameters
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.utilities import remove_ros_args

from pdsr_viz.config import PARAMETER_SPECS, VizConfig
from pdsr_viz.scene import RobotPose
from pdsr_viz.server import HostRefusedError, VizServer, ros2msg_schema

NODE_NAME = "pdsr_viz"
EXIT_USAGE = 2


def _is_hidden(topic: str) -> bool:
    return any(part.startswith("_") for part in topic.split("/"))


def _rclpy_pose(data: bytes) -> RobotPose | None:
    """A PlantState in another encapsulation, deserialized by rclpy."""
    from rclpy.serialization import deserialize_message

    from pdsr_msgs.msg import PlantState

    message = deserialize_message(data, PlantState)
    return RobotPose(message.alpha, message.phi, message.theta, message.x)


class VizNode(Node):
    """Relays the graph's topics raw to a Foxglove WebSocket server, with the scene."""

    def __init__(self) -> None:
        super().__init__(NODE_NAME)
        params = declare_parameters(self, PARAMETER_SPECS)
        rho = float(params["robot.shell_radius"])
        r = float(params["robot.pendulum_length"])
        try:
            self.server = VizServer(
                str(params["viz.host"]), int(params["viz.port"]),
                allow_remote=bool(params["viz.allow_remote"]),
                scene_rate_hz=float(params["viz.scene_rate_hz"]), shell_radius=rho,
                pendulum_length=r, trail_length=int(params["viz.trail_length"]),
                fallback_pose=_rclpy_pose)
        except HostRefusedError as error:
            raise ParameterError(str(error)) from None
        except Exception as error:  # the port is taken, the address not ours, ...
            raise RuntimeError(f"cannot serve on {params['viz.host']}:"
                               f"{params['viz.port']}: {error}") from None
        self._typestore = make_typestore()
        self._qos = QoSProfile(history=HistoryPolicy.KEEP_LAST,
                               depth=int(params["viz.queue_depth"]),
                               reliability=ReliabilityPolicy.BEST_EFFORT)
        self._subscribed: dict[str, object] = {}
        self._skipped: set[str] = set()
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(float(params["viz.discovery_period"]), self._discover,
                          clock=steady)
        # The scene at its frame rate, from the newest state (the subscriptions only relay).
        self.create_timer(1.0 / float(params["viz.scene_rate_hz"]), self.server.render_latest,
                          clock=steady)
        self.get_logger().info(f"serving ws://{params['viz.host']}:{self.server.port} "
                               f"(scene on /pdsr_viz/scene)")
        self._discover()

    def _discover(self) -> None:
        for topic, types in self.get_topic_names_and_types():
            if topic in self._subscribed or topic in self._skipped or _is_hidden(topic):
                continue
            if len(types) != 1:
                self.get_logger().warn(f"not relaying {topic}: several types {types}")
                self._skipped.add(topic)
                continue
            if not self.get_publishers_info_by_topic(topic):
                continue  # subscribers only so far: look again later
            self._subscribe(topic, types[0])

    def _subscribe(self, topic: str, msgtype: str) -> None:
        cls = message_class(msgtype)
        schema = ros2msg_schema(msgtype, self._typestore) if cls is not None else None
        if schema is None:
            self.get_logger().warn(f"not relaying {topic}: unknown type {msgtype}")
            self._skipped.add(topic)
            return
        self.server.add_topic(topic, msgtype, schema)
        relay = self.server.relay

        def on_message(data: bytes) -> None:  # hot path: the bytes as they came
            relay(topic, data)

        self._subscribed[topic] = self.create_subscription(cls, topic, on_message,
                                                           self._qos, raw=True)
        self.get_logger().info(f"relaying {topic} [{msgtype}]")

    def destroy_node(self) -> None:
        server = getattr(self, "server", None)
        if server is not None:
            server.stop()
            # after Ctrl-C the context is shut down and /rosout is gone: stderr
            print(f"[{NODE_NAME}] {server.summary()}", file=sys.stderr, flush=True)
            self.server = None
        super().destroy_node()


class _ArgumentParser(argparse.ArgumentParser):
    def error(self, message: str) -> None:
        print(f"{self.prog}: error: {message}", file=sys.stderr)
        sys.exit(EXIT_USAGE)


def build_parser() -> argparse.ArgumentParser:
    defaults = VizConfig()
    parser = _ArgumentParser(prog="pdsr_viz", description=__doc__.split("\n\n")[0])
    parser.add_argument("--host", default=None,
                        help=f"address to bind (default {defaults.host}; viz.host)")
    parser.add_argument("--port", type=int, default=None,
                        help=f"TCP port (default {defaults.port}, 0: any free; viz.port)")
    parser.add_argument("--allow-remote", action="store_true",
                        help="allow a non-loopback --host (viz.allow_remote)")
    parser.add_argument("--scene-rate", type=float, default=None, metavar="HZ",
                        help=f"most scene updates per second (default {defaults.scene_rate_hz})")
    parser.add_argument("--bag", default=None, help="replay this bag instead of the live graph")
    parser.add_argument("--rate", type=float, default=1.0, help="--bag: playback rate factor")
    parser.add_argument("--loop", action="store_true", help="--bag: start again at the end")
    parser.add_argument("--wait-for-client", action="store_true",
                        help="--bag: play once a client has subscribed to a channel")
    return parser


def _override_args(options: argparse.Namespace) -> list[str]:
    """The command-line options as ``-p viz.*:=`` parameter overrides."""
    pairs = [("viz.host", options.host), ("viz.port", options.port),
             ("viz.scene_rate_hz", options.scene_rate),
             ("viz.allow_remote", "true" if options.allow_remote else None)]
    args: list[str] = []
    for key, value in pairs:
        if value is not None:
            args += ["-p", f"{key}:={value}"]
    return ["--ros-args", *args] if args else []


def replay_main(options: argparse.Namespace) -> int:
    """``--bag``: serve the bag (ROS-free); the exit code."""
    from pdsr_bag.bag_io import BagError, BagReader

    from pdsr_viz.replay import advertise_all, play, pose_decoder

    defaults = VizConfig()
    if not (options.rate > 0):
        print("pdsr_viz: error: --rate must be positive", file=sys.stderr)
        return EXIT_USAGE
    host = options.host if options.host is not None else defaults.host
    port = options.port if options.port is not None else defaults.port
    try:
        config = VizConfig(host=host, port=port, allow_remote=options.allow_remote,
                           scene_rate_hz=(options.scene_rate if options.scene_rate is not None
                                          else defaults.scene_rate_hz))
        reader = BagReader(options.bag)
    except (ValueError, BagError) as error:
        print(f"pdsr_viz: error: {error}", file=sys.stderr)
        return EXIT_BAD_PARAMETER if isinstance(error, ValueError) else EXIT_FAILURE
    from foxglove.websocket import ServerListener

    subscribed = threading.Event()

    class Listener(ServerListener):
        def on_subscribe(self, client, channel) -> None:
            subscribed.set()

    try:
        server = VizServer(config.host, config.port, allow_remote=config.allow_remote,
                           scene_rate_hz=config.scene_rate_hz, shell_radius=config.shell_radius,
                           pendulum_length=config.pendulum_length, trail_length=config.trail_length,
                           fallback_pose=pose_decoder(reader), listener=Listener())
    except HostRefusedError as error:
        print(f"pdsr_viz: refusing to start: {error}", file=sys.stderr)
        return EXIT_BAD_PARAMETER
    except Exception as error:
        print(f"pdsr_viz: error: cannot serve on {config.host}:{config.port}: {error}",
              file=sys.stderr)
        return EXIT_FAILURE
    stop = threading.Event()
    print(f"pdsr_viz: serving {options.bag} on ws://{config.host}:{server.port}", flush=True)
    try:
        if options.wait_for_client:
            advertise_all(reader, server)
            print("pdsr_viz: waiting for a client to subscribe", flush=True)
            while not subscribed.wait(0.1):
                pass
        sent = play(reader, server, rate=options.rate, loop=options.loop, stop=stop)
        print(f"pdsr_viz: sent {sent} messages; {server.summary()}", flush=True)
    except KeyboardInterrupt:
        stop.set()
        print("pdsr_viz: stopped", file=sys.stderr, flush=True)
    except BagError as error:
        print(f"pdsr_viz: error: {error}", file=sys.stderr)
        return EXIT_FAILURE
    finally:
        server.stop()
    return EXIT_OK


def main(args: list[str] | None = None) -> int:
    args = sys.argv[1:] if args is None else list(args)
    own = remove_ros_args(["pdsr_viz", *args])[1:]
    options = build_parser().parse_args(own)
    if options.bag is not None:
        return replay_main(options)
    ros_args = args[args.index("--ros-args"):] if "--ros-args" in args else []
    return run_node(VizNode, NODE_NAME,
                    ["pdsr_viz", *ros_args, *_override_args(options)],
                    failures=(RuntimeError,))


if __name__ == "__main__":
    sys.exit(main())
