"""The nodes the container can construct: a table of names -> node classes (ROS-free).

The table is explicit (the package depends on pdsr_sim, pdsr_control and pdsr_bag; none of them
depends on this package, so the controller still never depends on the simulator). A name that
is not in the table may be given as ``package.module:ClassName`` (any rclpy ``Node`` subclass
whose constructor needs no arguments, e.g. a robot driver's node).
"""

from __future__ import annotations

import importlib
from collections.abc import Mapping
from dataclasses import dataclass, field


@dataclass(frozen=True)
class NodeEntry:
    """How the container constructs and stops one kind of node.

    ``kwargs`` are passed to the constructor in a container (e.g. ``standalone=False``: the node
    does not own the process, so it must not change process-wide settings such as the nice
    value). ``stop_method`` names a method called once after the loop ended, before the node is
    destroyed (the recorder closes its bag there). ``background``: its subscriptions are served
    after the other nodes' (pdsr_common.spinning), in batches, off the state-command path.
    """

    name: str
    module: str
    class_name: str
    kwargs: Mapping[str, object] = field(default_factory=dict)
    stop_method: str | None = None
    background: bool = False

    def load(self) -> type:
        """The node class (imports its module); ImportError/AttributeError if it is missing."""
        return getattr(importlib.import_module(self.module), self.class_name)


NODES: dict[str, NodeEntry] = {entry.name: entry for entry in (
    NodeEntry("plant_node", "pdsr_sim.plant_node", "PlantNode"),
    NodeEntry("slope_scheduler_node", "pdsr_sim.slope_scheduler_node", "SlopeSchedulerNode"),
    NodeEntry("tsmc_node", "pdsr_control.tsmc_node", "TsmcNode"),
    NodeEntry("bag_recorder", "pdsr_bag.bag_recorder", "BagRecorder",
              kwargs={"standalone": False}, stop_method="close_bag", background=True),
)}
"""The graph's nodes under their executable names (= their default node names)."""


def resolve(spec: str) -> NodeEntry:
    """The entry of a command-line node spec: a name of :data:`NODES` or ``module:Class``.

    Raises ValueError (one line, naming the spec and the known names) for anything else.
    """
    if spec in NODES:
        return NODES[spec]
    module, sep, class_name = spec.partition(":")
    if sep and module and class_name.isidentifier() and all(
            part.isidentifier() for part in module.split(".")):
        return NodeEntry(spec, module, class_name)
    raise ValueError(f"unknown node '{spec}' (known: {', '.join(NODES)}; or module:Class)")
