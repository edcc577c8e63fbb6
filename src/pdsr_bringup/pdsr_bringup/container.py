"""container: several pdsr nodes in one process, served by one wait-set loop (composition).

``ros2 run pdsr_bringup container plant_node slope_scheduler_node tsmc_node bag_recorder
--ros-args --params-file A --params-file B ...``

- Constructs the named nodes (:data:`pdsr_bringup.registry.NODES`, or ``module:Class``) in one
  context, in the order given, and serves all of them from one thread
  (:func:`pdsr_common.spinning.spin_nodes_until_shutdown`: ready subscriptions of every node
  before any timer; the recorder's after the others', in batches). Topics stay DDS topics:
  outside processes see and may join the graph.
- Arguments: the global ``--ros-args`` (parameter files, ``-p``, remappings, ``__ns``) apply to
  every node, exactly as when each runs alone. To one node apply the ``/NODE_NAME:`` keys of a
  parameter file (``-p`` takes no node prefix) and node-prefixed remappings
  (``-r NODE:__node:=NEW``, ``-r NODE:FROM:=TO``). A global ``__node:=`` is refused when more
  than one node is named (they would all get that name).
- The run-ending node is an ``EndsRun`` (pdsr_common.rclpy_compat: plant_node, or a driver):
  when it sets it, the container waits until that node's samples are acknowledged, takes what
  is still queued (the answer to the last state, the recorder's copies), stops every node
  (the recorder closes its bag) and exits with that code. Without such a node it runs until
  SIGINT/SIGTERM.
- SIGINT/SIGTERM stop every node cleanly (the bag is closed with complete metadata); exit 0.
- The ``--params-file`` files are checked first (pdsr_common.config_files, as every node
  does): a YAML error, an unknown key or a refused value is one line naming the file, exit 2.
- A node that fails to construct stops the container with one error line naming it: exit 2
  for a refused parameter, 1 otherwise (pdsr_common.node_main's policy); a bad command line
  exits 2 with usage.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence

import rclpy
from pdsr_common.node_main import (
    EXIT_BAD_PARAMETER,
    EXIT_FAILURE,
    EXIT_OK,
    apply_cpu_latency,
    apply_realtime_priority,
    check_params_files,
    frozen_heap,
    requested_cpu_latency,
    requested_priority,
    ros_args_values,
)
from pdsr_common.rclpy_compat import EndsRun, RCLInvalidROSArgsError, release_sigint_guards
from pdsr_common.realtime_scheduling import combined_cpu_latency
from pdsr_common.ros_parameters import ParameterError
from pdsr_common.spinning import drain_nodes, spin_nodes_until_shutdown
from rclpy.executors import ExternalShutdownException
from rclpy.logging import get_logger
from rclpy.utilities import get_default_context, remove_ros_args

from pdsr_bringup.registry import NODES, NodeEntry, resolve

LOGGER_NAME = "container"
EXIT_USAGE = 2
USAGE = ("usage: container NODE [NODE ...] [--ros-args ...]\n"
         f"  NODE: {', '.join(NODES)}, or module:Class (a Node subclass)")
GLOBAL_NAME_REMAPS = ("__node:=", "__name:=")


def global_node_renames(args: Sequence[str]) -> list[str]:
    """The ``-r __node:=NAME`` rules of ``args`` that carry no node prefix (apply to all)."""
    return [rule for rule in ros_args_values(args, ("-r", "--remap"))
            if rule.startswith(GLOBAL_NAME_REMAPS)]


def parse_command_line(args: Sequence[str]) -> list[NodeEntry]:
    """The node entries named on the command line (``args`` without the program name).

    ValueError (one line) for no nodes, an unknown node, a node named twice or a global
    ``__node:=`` with several nodes.
    """
    specs = remove_ros_args(["container", *args])[1:]
    if not specs:
        raise ValueError("no node named")
    entries = [resolve(spec) for spec in specs]
    seen = set()
    for entry in entries:
        if entry.name in seen:
            raise ValueError(f"node '{entry.name}' named twice (one node of each name; run "
                             "another container, or rename it with NODE:__node:=NEW)")
        seen.add(entry.name)
    renames = global_node_renames(args)
    if renames and len(entries) > 1:
        raise ValueError(f"'{renames[0]}' would give every node that name; prefix it with the "
                         "node, e.g. -r plant_node:__node:=plant")
    return entries


def first_line(error: BaseException) -> str:
    """``Type: first line of the message``, for one-line error reports."""
    text = str(error).strip().splitlines()
    return f"{type(error).__name__}: {text[0]}" if text else type(error).__name__


def run(entries: Sequence[NodeEntry], args: Sequence[str]) -> int:
    """Construct, spin and stop the nodes of ``entries``; returns the exit code."""
    rclpy.init(args=["container", *args])
    context = get_default_context()
    logger = get_logger(LOGGER_NAME)
    constructed: list[tuple[NodeEntry, object]] = []
    code = EXIT_OK
    try:
        for entry in entries:
            try:
                node = entry.load()(**entry.kwargs)
            except (KeyboardInterrupt, ExternalShutdownException):
                raise
            except Exception as error:  # any failure: one line naming the node, then stop
                logger.fatal(f"node '{entry.name}' failed to start: {first_line(error)}")
                return EXIT_BAD_PARAMETER if isinstance(error, ParameterError) else EXIT_FAILURE
            constructed.append((entry, node))
        nodes = [node for _entry, node in constructed]
        enders = [node for node in nodes if isinstance(node, EndsRun)]

        def ended() -> bool:  # called after every message taken: kept cheap
            for node in enders:
                if node.exit_code is not None:
                    return True
            return False

        # One process: the highest priority any of its nodes asks for (the plant's), the
        # shortest wake-up latency.
        apply_realtime_priority(max((requested_priority(node) for node in nodes), default=0),
                                logger)
        apply_cpu_latency(combined_cpu_latency(map(requested_cpu_latency, nodes)), logger)
        logger.info(f"serving {', '.join(n.get_fully_qualified_name() for n in nodes)}"
                    f" on one thread{'' if enders else ' until SIGINT/SIGTERM'}")
        background = [node for entry, node in constructed if entry.background]
        with frozen_heap():
            spin_nodes_until_shutdown(nodes, done=ended, background=background)
        ender = next((node for node in enders if node.exit_code is not None), None)
        if ender is not None:
            code = ender.exit_code
            wait_for_delivery = getattr(ender, "wait_for_delivery", None)
            if wait_for_delivery is not None and not wait_for_delivery():
                logger.warn("some subscribers did not acknowledge the last samples")
            # The ender is done: its callbacks must not run again (a plant would step on).
            drain_nodes([node for node in nodes if node is not ender])
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        for entry, node in reversed(constructed):
            if entry.stop_method is not None:
                try:
                    getattr(node, entry.stop_method)()
                except Exception as error:
                    print(f"[{LOGGER_NAME}] node '{entry.name}': {entry.stop_method} failed: "
                          f"{first_line(error)}", file=sys.stderr, flush=True)
                    code = code or EXIT_FAILURE
            node.destroy_node()
        rclpy.try_shutdown()
        release_sigint_guards(context)
    return code


def main(args: list[str] | None = None) -> int:
    args = sys.argv[1:] if args is None else list(args)
    if not check_params_files(args, LOGGER_NAME):  # before rcl or any node reads them
        return EXIT_BAD_PARAMETER
    try:
        if any(arg in ("-h", "--help") for arg in remove_ros_args(["container", *args])[1:]):
            print(USAGE)
            return EXIT_OK
        entries = parse_command_line(args)
    except (ValueError, RCLInvalidROSArgsError) as error:
        print(f"container: error: {error}\n{USAGE}", file=sys.stderr)
        return EXIT_USAGE
    return run(entries, args)


if __name__ == "__main__":
    sys.exit(main())
