"""The driver's own parameters: watchdog, plausibility bound, actuator limits, commander.

ROS-free. :data:`DRIVER_PARAMETER_SPECS` are what a driver node built on
:class:`pdsr_driver.driver_node.DriverNode` declares; the simulator (pdsr_sim) declares the same
names from its own config (the ``plant.*`` watchdog and commander specs it imports from here).
Units: seconds, N m, control periods.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from pdsr_common.loop_statistics import (
    DEFAULT_EXECUTION_ERROR,
    DEFAULT_EXECUTION_WARN,
    DEFAULT_PERIOD_ERROR,
    DEFAULT_PERIOD_WARN,
)
from pdsr_common.parameter_spec import ParameterSpec, resolve_parameters
from pdsr_common.run_parameters import REALTIME_PRIORITY

MODES: tuple[str, ...] = ("lockstep", "realtime")
DEFAULT_CONTROL_RATE_HZ = 1000.0
"""Control rate [Hz]: one PlantState per period (the controller's ``control_rate_hz``)."""
DEFAULT_TORQUE_MIN = -1.0
"""Lower actuator limit [N m] (the paper's)."""
DEFAULT_TORQUE_MAX = 1.5
"""Upper actuator limit [N m] (the paper's)."""
DEFAULT_COMMAND_TIMEOUT = 0.1
"""Watchdog, arrival rule: a command received longer ago than this [s] is stale."""
DEFAULT_MAX_COMMAND_AGE = 125
"""Watchdog, state-age rule: a command that answers a state more than this many control periods
older than the current one is stale. 125 periods = 0.125 s at the default 1 kHz: it catches a
controller that answers states 150 ms late while the arrival rule (0.1 s) still trips first when
a controller falls silent (the state it answered is then older than the command by one round
trip); docs/driver-contract.md."""
DEFAULT_SAFE_TORQUE = 0.0
"""Torque applied when no valid, fresh command is held [N m]."""
DEFAULT_MAX_COMMAND_MAGNITUDE = 1.0e6
"""Plausibility bound [N m]: a command with a larger magnitude, or a non-finite one, is a fault,
not a torque request: rejected, counted, never applied. Exactly this magnitude is plausible."""
DEFAULT_MIN_SUBSCRIBERS = 1
"""plant_state subscribers to wait for before the first state."""

COMMAND_TIMEOUT_SPEC = ParameterSpec(
    "plant.command_timeout", DEFAULT_COMMAND_TIMEOUT,
    "realtime watchdog: older commands are replaced by the safe torque", "s",
    min_value=0.0, min_exclusive=True, read_only=True)
MAX_COMMAND_AGE_SPEC = ParameterSpec(
    "plant.max_command_age", DEFAULT_MAX_COMMAND_AGE,
    "realtime watchdog: a command answering a state more than this many periods older than "
    "the current state is stale (the safe torque is applied)", "periods", min_value=0,
    read_only=True)
SAFE_TORQUE_SPEC = ParameterSpec(
    "plant.safe_torque", DEFAULT_SAFE_TORQUE,
    "torque applied without a valid fresh command", "N m", read_only=True)
MAX_COMMAND_MAGNITUDE_SPEC = ParameterSpec(
    "plant.max_command_magnitude", DEFAULT_MAX_COMMAND_MAGNITUDE,
    "plausibility bound: a command beyond it (or non-finite) is rejected and counted, the safe "
    "torque applied (>= the actuator limits' magnitudes)", "N m",
    min_value=0.0, min_exclusive=True, read_only=True)
COMMANDER_SPEC = ParameterSpec(
    "plant.commander", "",
    "node name whose torque commands alone are accepted ('name' or '/namespace/name'); empty: "
    "the first publisher of a valid command", "", read_only=True)
SUMMARY_PATH_SPEC = ParameterSpec(
    "plant.summary_path", "",
    "realtime mode: JSON file the driver writes its timing summary to at the end of the run "
    "(late share, watchdog trips, round trips, skipped periods: the health gate of "
    "scripts/run_scenario.sh reads it); empty: none", "", read_only=True)
LOOP_THRESHOLD_SPECS: tuple[ParameterSpec, ...] = (
    ParameterSpec("plant.loop.period_warn", DEFAULT_PERIOD_WARN,
                  "realtime /diagnostics: WARN when the mean achieved loop period of the last "
                  "second is off control_rate_hz's period by more than this share",
                  min_value=0.0, min_exclusive=True, read_only=True),
    ParameterSpec("plant.loop.period_error", DEFAULT_PERIOD_ERROR,
                  "realtime /diagnostics: ERROR above this share (>= plant.loop.period_warn)",
                  min_value=0.0, min_exclusive=True, read_only=True),
    ParameterSpec("plant.loop.execution_warn", DEFAULT_EXECUTION_WARN,
                  "realtime /diagnostics: WARN when the mean execution time of the loop's "
                  "tick in the last second exceeds this share of the period",
                  min_value=0.0, min_exclusive=True, read_only=True),
    ParameterSpec("plant.loop.execution_error", DEFAULT_EXECUTION_ERROR,
                  "realtime /diagnostics: ERROR above this share (>= plant.loop.execution_warn)",
                  min_value=0.0, min_exclusive=True, read_only=True),
)
"""The WARN/ERROR bounds of the loop diagnostics (pdsr_common.loop_statistics)."""

DRIVER_PARAMETER_SPECS: tuple[ParameterSpec, ...] = (
    ParameterSpec("control_rate_hz", DEFAULT_CONTROL_RATE_HZ,
                  "control rate (one PlantState per period; shared with the controller)", "Hz",
                  min_value=0.0, min_exclusive=True, read_only=True),
    ParameterSpec("mode", "lockstep",
                  "lockstep: advance on each answered state; realtime: wall-clock timer", "",
                  choices=MODES, read_only=True),
    ParameterSpec("min_subscribers", DEFAULT_MIN_SUBSCRIBERS,
                  "plant_state subscribers to wait for before step 0", "", min_value=0,
                  read_only=True),
    ParameterSpec("actuator.torque_min", DEFAULT_TORQUE_MIN,
                  "lower motor torque limit applied by the actuator", "N m", read_only=True),
    ParameterSpec("actuator.torque_max", DEFAULT_TORQUE_MAX,
                  "upper motor torque limit applied by the actuator", "N m", read_only=True),
    COMMAND_TIMEOUT_SPEC,
    MAX_COMMAND_AGE_SPEC,
    SAFE_TORQUE_SPEC,
    MAX_COMMAND_MAGNITUDE_SPEC,
    COMMANDER_SPEC,
    REALTIME_PRIORITY,
    SUMMARY_PATH_SPEC,
    *LOOP_THRESHOLD_SPECS,
)
"""Every parameter of a driver built on the node base (names shared with plant_node)."""


@dataclass(frozen=True)
class DriverConfig:
    """The driver core's settings; raises ``ValueError`` naming a bad parameter."""

    control_rate_hz: float = DEFAULT_CONTROL_RATE_HZ
    mode: str = "lockstep"
    min_subscribers: int = DEFAULT_MIN_SUBSCRIBERS
    torque_min: float = DEFAULT_TORQUE_MIN
    torque_max: float = DEFAULT_TORQUE_MAX
    command_timeout: float = DEFAULT_COMMAND_TIMEOUT
    max_command_age: int = DEFAULT_MAX_COMMAND_AGE
    safe_torque: float = DEFAULT_SAFE_TORQUE
    max_command_magnitude: float = DEFAULT_MAX_COMMAND_MAGNITUDE
    commander: str = ""

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise ValueError(f"parameter 'mode' = {self.mode!r} is not one of {', '.join(MODES)}")
        for name, value in (("control_rate_hz", self.control_rate_hz),
                            ("plant.command_timeout", self.command_timeout)):
            if not math.isfinite(value) or value <= 0.0:
                raise ValueError(f"parameter '{name}' must be finite and > 0, got {value!r}")
        for name, value in (("min_subscribers", self.min_subscribers),
                            ("plant.max_command_age", self.max_command_age)):
            if isinstance(value, bool) or not isinstance(value, int) or value < 0:
                raise ValueError(f"parameter '{name}' must be an integer >= 0, got {value!r}")
        for name, value in (("actuator.torque_min", self.torque_min),
                            ("actuator.torque_max", self.torque_max),
                            ("plant.safe_torque", self.safe_torque)):
            if not math.isfinite(value):
                raise ValueError(f"parameter '{name}' must be finite, got {value!r}")
        if self.torque_min >= self.torque_max:
            raise ValueError(f"parameter 'actuator.torque_min' ({self.torque_min!r} N m) must be "
                             f"smaller than actuator.torque_max ({self.torque_max!r} N m)")
        if not self.torque_min <= self.safe_torque <= self.torque_max:
            raise ValueError(f"parameter 'plant.safe_torque' = {self.safe_torque!r} N m is outside "
                             f"the actuator range [{self.torque_min!r}, {self.torque_max!r}]")
        largest = max(abs(self.torque_min), abs(self.torque_max))
        if not (math.isfinite(self.max_command_magnitude)
                and self.max_command_magnitude >= largest):
            raise ValueError(f"parameter 'plant.max_command_magnitude' = "
                             f"{self.max_command_magnitude!r} N m is outside the allowed range "
                             f"[{largest!r}, inf) (at least the largest actuator limit)")
        if self.commander != self.commander.strip() or self.commander.endswith("/"):
            raise ValueError(f"parameter 'plant.commander' = {self.commander!r} is not a node "
                             "name ('name' or '/namespace/name')")

    @property
    def period(self) -> float:
        """Control period Ts = 1 / control_rate_hz [s]."""
        return 1.0 / self.control_rate_hz

    @classmethod
    def from_parameters(cls, values: Mapping[str, Any]) -> DriverConfig:
        """Build from flat parameter values (names of :data:`DRIVER_PARAMETER_SPECS`; missing
        keys take the defaults, other keys are not looked at)."""
        v = resolve_parameters(DRIVER_PARAMETER_SPECS, values)
        return cls(control_rate_hz=v["control_rate_hz"], mode=v["mode"],
                   min_subscribers=v["min_subscribers"], torque_min=v["actuator.torque_min"],
                   torque_max=v["actuator.torque_max"], command_timeout=v["plant.command_timeout"],
                   max_command_age=v["plant.max_command_age"], safe_torque=v["plant.safe_torque"],
                   max_command_magnitude=v["plant.max_command_magnitude"],
                   commander=v["plant.commander"])
