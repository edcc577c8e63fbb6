"""The driver's own parameters: actuator limits, watchdog, plausibility bound, commander.

ROS-free. Declared once, as schema fields (:mod:`pdsr_common.parameter_schema`):
:class:`ActuatorLimits` (``actuator.*``) and :class:`CommandRules` (``plant.*``), grouped with the
run-wide keys in :class:`DriverConfig`. The simulator's ``PlantConfig`` (pdsr_sim) includes the
same two groups, so plant_node and any driver read these parameters through one schema and one
set of checks (:func:`check_command_rules`). :data:`DRIVER_PARAMETER_SPECS` are what a driver
node built on :class:`pdsr_driver.driver_node.DriverNode` declares (registered as the component
``driver``). Units: seconds, N m, control periods.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, ClassVar

from pdsr_common.loop_statistics import (
    DEFAULT_EXECUTION_ERROR,
    DEFAULT_EXECUTION_WARN,
    DEFAULT_PERIOD_ERROR,
    DEFAULT_PERIOD_WARN,
)
from pdsr_common.parameter_schema import (
    POSITIVE,
    check_fields,
    from_parameters,
    group,
    parameter,
    shared,
    specs_of,
)
from pdsr_common.parameter_spec import ParameterSpec
from pdsr_common.run_parameters import (
    CONTROL_RATE_HZ,
    MIN_SUBSCRIBERS,
    MODE,
    REALTIME_SPECS,
)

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
"""Plausibility bound [N m]: a command with a larger magnitude, or a non-finite one, is a fault
(a rogue publisher, a broken controller), not a torque request: rejected, counted, never
applied. Exactly this magnitude is plausible. Commands between the actuator limits and this
bound are physics: the actuator saturates them. 1e6 keeps the "no saturation" scenario's 1e6 N m
limits valid; docs/reliability.md."""


@dataclass(frozen=True)
class ActuatorLimits:
    """Saturation of the motor torque [N m], applied by the actuator (driver or simulated plant),
    not the controller. Raises ``ValueError`` naming ``actuator.torque_min`` if
    ``torque_min >= torque_max``."""

    PARAMETER_PREFIX: ClassVar[str] = "actuator."

    torque_min: float = parameter(DEFAULT_TORQUE_MIN,
                                  "lower motor torque limit applied by the actuator", "N m")
    torque_max: float = parameter(DEFAULT_TORQUE_MAX,
                                  "upper motor torque limit applied by the actuator", "N m")

    def __post_init__(self) -> None:
        check_fields(self)
        if self.torque_min >= self.torque_max:
            raise ValueError(
                f"parameter 'actuator.torque_min' ({self.torque_min!r} N m) must be smaller than "
                f"actuator.torque_max ({self.torque_max!r} N m)"
            )

    def clamp(self, torque: float) -> float:
        """Return ``torque`` saturated to ``[torque_min, torque_max]``."""
        return min(max(torque, self.torque_min), self.torque_max)

    def contains(self, torque: float) -> bool:
        """True if ``torque`` lies inside the limits (inclusive)."""
        return self.torque_min <= torque <= self.torque_max

    @classmethod
    def from_parameters(cls, values: Mapping[str, Any]) -> ActuatorLimits:
        """Build from a flat ``{"actuator.torque_min": ...}`` mapping (missing -> defaults)."""
        return from_parameters(cls, values)


@dataclass(frozen=True)
class CommandRules:
    """What the driver does with torque commands: the watchdog (arrival and state-age rules),
    the safe torque, the plausibility bound and the one commander (``plant.*``)."""

    PARAMETER_PREFIX: ClassVar[str] = "plant."

    command_timeout: float = parameter(
        DEFAULT_COMMAND_TIMEOUT,
        "realtime watchdog: older commands are replaced by the safe torque", "s", **POSITIVE)
    max_command_age: int = parameter(
        DEFAULT_MAX_COMMAND_AGE,
        "realtime watchdog: a command answering a state more than this many periods older than "
        "the current state is stale (the safe torque is applied)", "periods", min_value=0)
    safe_torque: float = parameter(
        DEFAULT_SAFE_TORQUE,
        "torque applied without a valid fresh command (within the actuator limits)", "N m")
    max_command_magnitude: float = parameter(
        DEFAULT_MAX_COMMAND_MAGNITUDE,
        "plausibility bound: a command beyond it (or non-finite) is rejected and counted, the "
        "safe torque applied (>= the actuator limits' magnitudes)", "N m", **POSITIVE)
    commander: str = parameter(
        "", "node name whose torque commands alone are accepted ('name' or '/namespace/name'); "
        "empty: the first publisher of a valid command")

    def __post_init__(self) -> None:
        check_fields(self)
        if self.commander != self.commander.strip() or self.commander.endswith("/"):
            raise ValueError(f"parameter 'plant.commander' = {self.commander!r} is not a node "
                             "name ('name' or '/namespace/name')")


def check_command_rules(rules: CommandRules, limits: ActuatorLimits) -> None:
    """The rules that join the two groups: the safe torque within the actuator limits, the
    plausibility bound at least the largest limit (``ValueError`` naming the parameter)."""
    if not limits.torque_min <= rules.safe_torque <= limits.torque_max:
        raise ValueError(f"parameter 'plant.safe_torque' = {rules.safe_torque!r} N m is outside "
                         f"the actuator range [{limits.torque_min!r}, {limits.torque_max!r}]")
    largest = max(abs(limits.torque_min), abs(limits.torque_max))
    if rules.max_command_magnitude < largest:
        raise ValueError(f"parameter 'plant.max_command_magnitude' = "
                         f"{rules.max_command_magnitude!r} N m is outside the allowed range "
                         f"[{largest!r}, inf) (at least the largest actuator limit)")


@dataclass(frozen=True)
class DriverConfig:
    """The driver core's settings; raises ``ValueError`` naming a bad parameter."""

    actuator: ActuatorLimits = group(ActuatorLimits)
    commands: CommandRules = group(CommandRules)
    control_rate_hz: float = shared(CONTROL_RATE_HZ)
    mode: str = shared(MODE)
    min_subscribers: int = shared(MIN_SUBSCRIBERS)

    def __post_init__(self) -> None:
        check_fields(self)
        check_command_rules(self.commands, self.actuator)

    @property
    def period(self) -> float:
        """Control period Ts = 1 / control_rate_hz [s]."""
        return 1.0 / self.control_rate_hz

    @classmethod
    def from_parameters(cls, values: Mapping[str, Any]) -> DriverConfig:
        """Build from flat parameter values (missing keys take the defaults; keys that are not
        the config's are not looked at: a driver node passes all it declares)."""
        own = {spec.name for spec in specs_of(cls)}
        return from_parameters(cls, {name: value for name, value in values.items()
                                     if name in own})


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

DRIVER_PARAMETER_SPECS: tuple[ParameterSpec, ...] = (*specs_of(DriverConfig), *REALTIME_SPECS,
                                                   SUMMARY_PATH_SPEC, *LOOP_THRESHOLD_SPECS)
"""Every parameter of a driver built on the node base (plant_node declares them too)."""
