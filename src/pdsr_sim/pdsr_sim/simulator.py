"""The simulated plant: actuator, disturbance and RK4 integration per control period (ROS-free).

One source of truth for the physics: ``plant_node`` and the offline runner both drive a
:class:`PlantSimulator`. Step ``n`` covers ``[t_n, t_{n+1}]`` with ``t_n = n * Ts`` computed from
``n`` (never accumulated).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, ClassVar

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
    CPU_LATENCY_US,
    HORIZON,
    MIN_SUBSCRIBERS,
    MODE,
    REALTIME_PRIORITY,
)
from pdsr_driver.config import (
    LOOP_THRESHOLD_SPECS,
    SUMMARY_PATH_SPEC,
    CommandRules,
    check_command_rules,
)
from pdsr_driver.core import CommandWatchdog

from pdsr_sim import kernels
from pdsr_sim.disturbances import DisturbanceConfig, sinusoid_parameters
from pdsr_sim.link import NO_COMMAND, CommandLink, LinkConfig
from pdsr_sim.plant_model import (
    DEFAULT_MODEL_VARIANT,
    MODEL_VARIANTS,
    injection_code,
    robot_constants,
    variant_code,
)
from pdsr_sim.robot_parameters import ActuatorLimits, RobotParameters
from pdsr_sim.sensors import Sensor, SensorConfig
from pdsr_sim.slope_profiles import SlopeSample

DEFAULT_SUBSTEPS = 10
"""RK4 substeps per control period (1e-4 s at 1 kHz)."""
DEFAULT_POSE_RATE_HZ = 50.0
"""Default rate of plant_node's ``pose`` [Hz]: enough for a viewer; every published pose costs a
publish in the plant and a take in the recorder, on the critical path of each step."""

@dataclass(frozen=True)
class PlantConfig:
    """Everything the plant needs (``plant.*``, the robot, actuator and disturbance, and the
    run-wide keys); defaults are the reference set of docs/model-notes.md. ``actuator`` and
    ``commands`` (watchdog, safe torque, plausibility bound, commander) are the driver's schema
    groups (:mod:`pdsr_driver.config`): plant_node is a driver."""

    PARAMETER_PREFIX: ClassVar[str] = "plant."

    robot: RobotParameters = group(RobotParameters)
    actuator: ActuatorLimits = group(ActuatorLimits)
    disturbance: DisturbanceConfig = group(DisturbanceConfig)
    sensor: SensorConfig = group(SensorConfig)
    link: LinkConfig = group(LinkConfig)
    commands: CommandRules = group(CommandRules)
    model_variant: str = parameter(
        DEFAULT_MODEL_VARIANT,
        "full: corrected model; paper: eqs 12-13 as printed; reduced: eqs 34-35",
        choices=MODEL_VARIANTS)
    control_rate_hz: float = shared(CONTROL_RATE_HZ)
    substeps: int = parameter(DEFAULT_SUBSTEPS, "RK4 substeps per control period", min_value=1)
    initial_theta: float = parameter(0.0, "initial pendulum angle", "rad")
    initial_theta_dot: float = parameter(0.0, "initial pendulum rate", "rad/s")
    initial_phi: float = parameter(0.0, "initial shell rotation", "rad")
    initial_phi_dot: float = parameter(0.0, "initial shell rate", "rad/s")
    horizon: float = shared(HORIZON)
    mode: str = shared(MODE)
    min_subscribers: int = shared(MIN_SUBSCRIBERS)

    def __post_init__(self) -> None:
        check_fields(self)
        check_command_rules(self.commands, self.actuator)

    @property
    def period(self) -> float:
        """Control period Ts = 1 / control_rate_hz [s]."""
        return 1.0 / self.control_rate_hz

    @property
    def horizon_steps(self) -> int:
        """Number of control periods until the horizon."""
        return round(self.horizon * self.control_rate_hz)

    @classmethod
    def from_parameters(cls, values: Mapping[str, Any]) -> PlantConfig:
        """Build from a flat parameter mapping (``robot.*``, ``actuator.*``, ``disturbance.*``,
        ``sensor.*``, ``plant.*``, run-wide keys); missing keys take the defaults; raises
        ``ValueError`` naming a bad one. Keys of other components are ignored here."""
        return from_parameters(cls, values)


PARAMETER_SPECS: tuple[ParameterSpec, ...] = specs_of(PlantConfig)
"""Every parameter of the plant simulator (plant_node adds :data:`PLANT_NODE_SPECS`)."""


@dataclass(frozen=True)
class PlantNodeOptions:
    """Parameters of plant_node alone (the simulator core does not use them)."""

    PARAMETER_PREFIX: ClassVar[str] = "plant."

    pose_rate_hz: float = parameter(
        DEFAULT_POSE_RATE_HZ,
        "rate of the pose topic: the pose of every round(control_rate_hz / pose_rate_hz)-th "
        "state (capped at control_rate_hz)", "Hz", **POSITIVE)
    realtime_priority: int = shared(REALTIME_PRIORITY)
    cpu_latency_us: int = shared(CPU_LATENCY_US)
    summary_path: str = shared(SUMMARY_PATH_SPEC)

    def __post_init__(self) -> None:
        check_fields(self)

    @classmethod
    def from_parameters(cls, values: Mapping[str, Any]) -> PlantNodeOptions:
        """Build from a flat parameter mapping (missing keys take the defaults)."""
        return from_parameters(cls, values)


PLANT_NODE_SPECS: tuple[ParameterSpec, ...] = (PARAMETER_SPECS + specs_of(PlantNodeOptions)
                                               + LOOP_THRESHOLD_SPECS)
"""What plant_node declares (registered as the component ``plant``)."""


@dataclass(frozen=True)
class PlantSample:
    """One sample of the plant, with the fields of ``pdsr_msgs/PlantState``.

    ``applied_torque`` [N m] is what the actuator applied over the period that ended at ``t``
    and ``applied_state_seq`` the seq of the state whose command that was (-1: the safe torque
    or none); always the true values, also in a sensor reading.
    """

    seq: int
    t: float
    theta: float
    theta_dot: float
    alpha: float
    alpha_dot: float
    alpha_ddot: float
    phi: float
    phi_dot: float
    x: float
    applied_torque: float
    applied_state_seq: int = NO_COMMAND


class PlantSimulator:
    """The plant stepped one control period at a time.

    ``sample(slope)`` reports the state at ``t_n``; ``step(command, slope)`` applies the actuator
    (non-finite commands and those beyond ``max_command_magnitude`` rejected and counted, the
    safe torque applied instead; then the actuator limits), integrates ``[t_n, t_{n+1}]`` and
    increments ``n``. With the link model on (``config.link``, :mod:`pdsr_sim.link`) the
    command of ``step`` enters the link and the step applies the command the link delivers.
    The slope sample is taken as valid at ``t_n`` (its own ``t`` is not used for the
    extrapolation).

    Sensors (``config.sensor``, :mod:`pdsr_sim.sensors`): ``sample`` is what the sensors report
    for ``t_n`` (theta, theta_dot, phi, phi_dot and ``x = x0 + rho phi`` from the reading; the
    slope and ``applied_torque`` as they are), ``true_sample`` the true state. The reading of
    ``t_n`` is taken once, when the plant reaches ``t_n`` (reset, step), so calling ``sample``
    again (a re-sent state) reports the same values. With the sensor model off (default) both
    are the same object's values and nothing is drawn.

    The arithmetic is :func:`pdsr_sim.kernels.rk4` on :func:`pdsr_sim.kernels.plant_rhs`, in
    the form ``backend`` (default :func:`pdsr_sim.kernels.default_scalar_backend`: numba when
    installed and not disabled with ``PDSR_NUMBA=0``, else pure Python; the forms agree to the
    bit in the tests). plant_node and pdsr_offline both use this class, so both paths always
    run the same form on the same machine.
    """

    def __init__(self, config: PlantConfig, backend: str | None = None) -> None:
        self.config = config
        self.period = config.period
        self.backend = backend or kernels.default_scalar_backend()
        if self.backend == "numpy":
            raise ValueError("PlantSimulator is scalar: use backend 'python' or 'numba'")
        self._rk4 = kernels.forms(self.backend)["rk4"]
        self._constants = robot_constants(config.robot)
        self._variant = variant_code(config.model_variant)
        self._injection = injection_code(config.disturbance.injection)
        self._disturbance_parameters = sinusoid_parameters(config.disturbance)
        self._substeps = config.substeps
        if self.backend == "numba":  # compile / load numba's cache now, not in the first step
            self._rk4((self._variant, self._injection, self._constants, 0.0, 0.0, 0.0, 0.0, 0.0,
                       *self._disturbance_parameters), 0.0, 0.0, 0.0, 0.0, self.period, 1)
        self._rho = config.robot.shell_radius
        self._x0 = config.robot.initial_position
        self._max_command = config.commands.max_command_magnitude
        self._sensor = Sensor(config.sensor) if config.sensor.enabled else None
        self.reset()

    def reset(self) -> None:
        """Back to the initial state at ``n = 0``; counters cleared."""
        c = self.config
        self.seq = 0
        self.state = (float(c.initial_phi), float(c.initial_theta), float(c.initial_phi_dot),
                      float(c.initial_theta_dot))
        self.applied_torque = 0.0
        self.applied_state_seq = NO_COMMAND
        self.link = (CommandLink(c.link, c.control_rate_hz,
                                 CommandWatchdog(c.commands.command_timeout,
                                                 c.commands.max_command_age))
                     if c.link.enabled else None)
        self.rejected_commands = 0
        self.saturated_commands = 0
        if self._sensor is not None:
            self._sensor.reset()
            self._read_sensors()

    @property
    def sensors_enabled(self) -> bool:
        """True when ``sample`` reports a sensor reading that may differ from the truth."""
        return self._sensor is not None

    def _read_sensors(self) -> None:
        phi, theta, phi_dot, theta_dot = self.state
        self._reading = self._sensor.read(theta, theta_dot, phi, phi_dot)

    @property
    def t(self) -> float:
        """t_n = n * Ts [s]."""
        return self.seq * self.period

    @property
    def finished(self) -> bool:
        """True once ``t_n`` has reached the horizon."""
        return self.seq >= self.config.horizon_steps

    @property
    def x(self) -> float:
        """Position along the plane x = x0 + rho phi [m]."""
        return self._x0 + self._rho * self.state[0]

    def sample(self, slope: SlopeSample) -> PlantSample:
        """What the sensors report for ``t_n``, with the slope ``slope`` (the sample for
        ``t_n``); the true state when the sensor model is off."""
        if self._sensor is None:
            return self.true_sample(slope)
        theta, theta_dot, phi, phi_dot = self._reading
        return PlantSample(self.seq, self.t, theta, theta_dot, slope.alpha, slope.alpha_dot,
                           slope.alpha_ddot, phi, phi_dot, self._x0 + self._rho * phi,
                           self.applied_torque, self.applied_state_seq)

    def true_sample(self, slope: SlopeSample) -> PlantSample:
        """The true state at ``t_n`` with the slope ``slope`` (the sample for ``t_n``)."""
        phi, theta, phi_dot, theta_dot = self.state
        return PlantSample(self.seq, self.t, theta, theta_dot, slope.alpha, slope.alpha_dot,
                           slope.alpha_ddot, phi, phi_dot, self._x0 + self._rho * phi,
                           self.applied_torque, self.applied_state_seq)

    def actuate(self, torque_command: float) -> float:
        """What the actuator applies for ``torque_command`` [N m] (counts rejections)."""
        return self._judge(torque_command)[0]

    def _judge(self, torque_command: float) -> tuple[float, bool]:
        """(applied torque, plausible) for ``torque_command`` (counts rejections, saturation)."""
        limits = self.config.actuator
        plausible = abs(torque_command) <= self._max_command  # False: NaN, +-inf, absurd
        if not plausible:
            self.rejected_commands += 1
            torque_command = self.config.commands.safe_torque
        torque = limits.clamp(torque_command)
        if torque != torque_command:
            self.saturated_commands += 1
        return torque, plausible

    def step(self, torque_command: float, slope: SlopeSample,
             command_seq: int | None = None) -> float:
        """Apply ``torque_command`` [N m] over ``[t_n, t_{n+1}]``; return the applied torque.

        ``command_seq``: the seq of the state the command answers (default ``n``, the lockstep
        answer); -1: ``torque_command`` is the safe torque standing in for no valid command.
        It becomes ``applied_state_seq`` (-1 for a rejected command). With the link model on,
        the command answering ``n`` enters the link and the step applies what the link
        delivers (the safe torque when nothing has arrived or the held command is stale)."""
        torque, plausible = self._judge(torque_command)
        valid = plausible and command_seq != NO_COMMAND
        seq = self.seq if command_seq is None else command_seq
        applied_seq = seq if valid else NO_COMMAND
        if self.link is not None:
            self.link.send(self.seq, torque, valid)
            delivered = self.link.select(self.seq)
            torque, applied_seq = ((self.config.commands.safe_torque, NO_COMMAND)
                                   if delivered is None else delivered)
        ctx = (self._variant, self._injection, self._constants, self.seq * self.period, torque,
               slope.alpha, slope.alpha_dot, slope.alpha_ddot, *self._disturbance_parameters)
        self.state = self._rk4(ctx, *self.state, self.period, self._substeps)
        self.applied_torque = torque
        self.applied_state_seq = applied_seq
        self.seq += 1
        if self._sensor is not None:
            self._read_sensors()
        return torque
