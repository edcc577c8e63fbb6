"""Parameters of bag_recorder (``bag.*`` and the run-wide ``mode``), ROS-free.

Declared once, on the fields of :class:`RecorderConfig` (:mod:`pdsr_common.parameter_schema`);
the node declares :data:`PARAMETER_SPECS` and the project's unknown-key check knows them.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from pdsr_common.parameter_schema import check_fields, parameter, shared, specs_of
from pdsr_common.parameter_spec import ParameterSpec
from pdsr_common.run_parameters import MODE, REALTIME_PRIORITY

from pdsr_bag.bag_io import CHUNK_COMPRESSIONS


@dataclass(frozen=True)
class RecorderConfig:
    """What bag_recorder records, where, and how it shares the CPU."""

    PARAMETER_PREFIX: ClassVar[str] = "bag."

    path: str = parameter(
        "", "output bag directory; empty: rosbag2_YYYY_MM_DD-HH_MM_SS in the working directory")
    topics: str = parameter(
        "", "topics to record, separated by commas or spaces; empty: every topic (like -a)")
    compression: str = parameter(
        "none", "MCAP chunk compression: none, or zstd (smaller bags, more CPU at each flush); "
        "read by rosbags, mcap and Foxglove alike", choices=CHUNK_COMPRESSIONS)
    discovery_period: float = parameter(0.2, "period of the search for new topics", "s",
                                        min_value=0.01, max_value=60.0)
    flush_period: float = parameter(
        0.5, "period of the chunk flush to disk (a SIGKILL loses at most this much)", "s",
        min_value=0.01, max_value=1.0)
    queue_depth: int = parameter(10000, "history depth of the recorder's subscriptions",
                                 min_value=1, max_value=1000000)
    include_hidden: bool = parameter(
        False, "also record hidden topics (a name part starting with _)")
    niceness: int = parameter(
        10,
        "realtime mode: added to the process's nice value at start (0: unchanged), so that the "
        "plant and the controller get the CPU first when a state goes out (the recorder only "
        "has to keep up on average); not applied in lockstep, where nothing waits for it and a "
        "starved recorder could fall more than a publisher history behind",
        min_value=0, max_value=19)
    batch_period: float = parameter(
        0.005,
        "realtime mode: shortest wall time between two rounds of taking messages (0: wake for "
        "every message). Each wake costs the recorder a wait-set round; batching ~25 messages "
        "per wake at 1 kHz cut it from ~0.37 to ~0.15 cores. Without use_sim_time the receive "
        "times are the middleware's, so batching does not shift them; with use_sim_time they "
        "are the simulation time at the take, up to this much later. 0 in lockstep",
        "s", min_value=0.0, max_value=0.1)
    mode: str = shared(MODE)
    realtime_priority: int = shared(REALTIME_PRIORITY)
    priority_below: int = parameter(
        10,
        "realtime mode: the recorder (its own process) asks for SCHED_FIFO this much below "
        "realtime.priority, so that it keeps up with the stream but never delays a state or a "
        "command; none when that leaves no priority >= 1", min_value=0, max_value=98)

    def __post_init__(self) -> None:
        check_fields(self)


PARAMETER_SPECS: tuple[ParameterSpec, ...] = specs_of(RecorderConfig)
"""What bag_recorder declares (registered as the component ``recorder``)."""
