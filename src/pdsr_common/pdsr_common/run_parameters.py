"""The run-wide parameters: one name, one default and one range for every node of a run.

They sit at the top level of the config files (config/run.yaml) so that every node of the graph
reads the same value: the plant and the controller step at ``control_rate_hz``, the slope
scheduler and the recorder follow ``mode``, the plant stops at ``horizon`` and waits for
``min_subscribers``; in realtime mode every node asks for ``realtime.priority`` and
``realtime.cpu_latency_us``. Config
dataclasses bind them with
:func:`pdsr_common.parameter_schema.shared`.
"""

from __future__ import annotations

from pdsr_common.parameter_spec import ParameterSpec

MODES: tuple[str, ...] = ("lockstep", "realtime")
"""``lockstep``: the plant advances on each answered state (deterministic); ``realtime``: on a
wall-clock timer."""

CONTROL_RATE_HZ = ParameterSpec(
    "control_rate_hz", 1000.0,
    "control rate: one PlantState per period; the controller's observer integrates with "
    "1/control_rate_hz (the paper's TSMC needs about 1 kHz: docs/model-notes.md#sampled-loop)",
    "Hz", min_value=0.0, min_exclusive=True, read_only=True)
MODE = ParameterSpec(
    "mode", "lockstep",
    "lockstep: the plant advances on each answered state; realtime: wall-clock timer",
    choices=MODES, read_only=True)
HORIZON = ParameterSpec(
    "horizon", 80.0, "simulated duration; the plant stops there (80 s: the paper's figures)",
    "s", min_value=0.0, min_exclusive=True, read_only=True)
MIN_SUBSCRIBERS = ParameterSpec(
    "min_subscribers", 1, "plant_state subscribers the plant waits for before step 0",
    min_value=0, read_only=True)

REALTIME_PRIORITY = ParameterSpec(
    "realtime.priority", 50,
    "realtime mode: SCHED_FIFO priority each node asks for, for all its threads, with its memory "
    "locked (mlockall); the recorder asks for bag.priority_below less. 0: normal scheduling. "
    "Refused (no CAP_SYS_NICE / rtprio limit): one warning line, the run goes on unprotected "
    "(docs/reliability.md, \"Realtime scheduling\"). Lockstep: not used",
    min_value=0, max_value=99, read_only=True)

CPU_LATENCY_US = ParameterSpec(
    "realtime.cpu_latency_us", -1,
    "realtime mode: the longest wake-up latency each node's process asks the kernel to keep "
    "the CPUs at while it runs (/dev/cpu_dma_latency; 0: idle CPUs poll, which costs power). "
    "-1: no request, the kernel's idle states as they are. Refused (not root): one warning "
    "line, the run goes on (docs/reliability.md, \"CPU wake-up latency\"). Lockstep: not used",
    "us", min_value=-1, max_value=2_000_000_000, read_only=True)

REALTIME_SPECS: tuple[ParameterSpec, ...] = (REALTIME_PRIORITY, CPU_LATENCY_US)
"""What a node's process asks for in realtime mode (pdsr_common.node_main)."""

RUN_PARAMETER_SPECS: tuple[ParameterSpec, ...] = (CONTROL_RATE_HZ, MODE, HORIZON,
                                                  MIN_SUBSCRIBERS, *REALTIME_SPECS)
"""Every run-wide parameter."""
