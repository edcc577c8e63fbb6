"""plant_node: the simulated robot: :class:`PlantSimulator` plugged into the driver node base.

The driver contract (start and re-send rules, stamps, commands, watchdog, late steps, the
one-commander lock, /diagnostics) is :class:`pdsr_driver.driver_node.DriverNode`'s; this module adds
only what a simulator has beyond a robot: the slope input, ``/clock``, ``pose`` and the horizon.

``plant_node --ros-args --params-file config/robot.yaml --params-file config/plant.yaml ...``

- Publishes ``plant_state`` (pdsr_msgs/PlantState), ``pose`` (geometry_msgs/PoseStamped, frame
  ``world``: shell centre on the tilted plane, shell rotation about z; every ``round(control_rate_hz
  / plant.pose_rate_hz)``-th state, default 50 Hz), ``/clock`` (rosgraph_msgs/Clock: the plant is
  the simulation-time source) and ``/diagnostics`` (once a second, wall clock); with the sensor
  model on (``sensor.*``), ``plant_state`` is what the sensors report and ``plant_truth``
  (pdsr_msgs/PlantState, same seq and stamp, published right after it) the true state, which
  ``pose`` shows. Subscribes ``torque_command`` and ``slope_state``. QoS
  ``pdsr_common.qos.STREAM_QOS``; relative names.
- ``mode: lockstep`` (default; docs/architecture.md): once the slope for ``t_n`` is there publish
  ``PlantState(seq=n)``, then ``/clock = t_n`` (the scheduler sends the slope one step ahead); on
  the command with ``state_seq == n`` integrate one period and go on. Before step 0 it waits for
  ``min_subscribers`` subscribers of ``plant_state`` (with the sensor model on also
  ``min_subscribers - 1`` of ``plant_truth``: all but the controller) and a ``torque_command``
  publisher. If nothing
  arrives for 1 s (``pdsr_driver.timing.DEFAULT_RESEND_PERIOD_S``) it re-publishes ``/clock``
  (missing slope) or the state (missing command) once per period of that length, so a message lost
  while discovery was still matching cannot deadlock the run.
- ``mode: realtime``: wall-clock timer at the control rate (steps overdue by a whole period after a
  stall are taken at once, up to ``pdsr_driver.timing.DEFAULT_MAX_CATCH_UP_STEPS``); the latest
  command is held, the latest slope sample is carried from its stamp to ``t_n`` with its
  derivatives; the watchdog applies ``plant.safe_torque`` when the newest valid command is older
  than ``plant.command_timeout`` (logged once, and once more on recovery). The step from ``t_n``
  is late when the newest command does not answer ``PlantState(seq=n)`` (definition:
  docs/architecture.md); the late count, the achieved rate and the command round trips
  (publish of state n -> receipt of its command, plant's monotonic clock) are on
  ``/diagnostics`` and in the final log line.
- Non-finite commands and commands beyond ``plant.max_command_magnitude`` are never applied (the
  safe torque is, and they are counted as rejected); finite ones beyond the actuator limits are
  saturated by the actuator (counted as saturated). Realtime: the watchdog also applies the safe
  torque when the held command answers a state more than ``plant.max_command_age`` periods old.
- One commander: commands are taken from the first publisher of a valid command (or the node
  ``plant.commander``); others are rejected, counted and reported (ERROR) on /diagnostics.
- ``/diagnostics`` once a second: level ERROR while the watchdog applies the safe torque, WARN when
  commands were rejected in the last second or (realtime) the step rate of the last second is below
  ``RATE_WARN_SHARE`` of ``control_rate_hz`` or more than ``LATE_WARN_SHARE`` of its steps were late
  (constants of ``pdsr_driver.driver_node``); ERROR also when a second commander's commands were
  rejected in the last second; else OK. Values: rates, late/rejected/saturated commands (totals and
  last second), watchdog trips and the age of the newest command at the last trip, the commander and
  the foreign commands and nodes.
- Link model (``link.*``, default off; docs/architecture.md, "Link model"): in lockstep each
  answer enters the simulator's link model (:class:`pdsr_sim.link.CommandLink`) and the step
  applies what it delivers; in realtime each received command is held in this process for its
  drawn delay (:class:`pdsr_sim.link.DelayLine`) before the driver base handles it.
  ``applied_torque``/``applied_state_seq`` report what really acted.
- A ``slope_state`` or ``torque_command`` frame that does not decode, and a slope sample that is
  not finite/plausible or beyond the robot's climb limit, changes nothing: it is counted per
  publisher, logged at most once a second and reported (ERROR) on ``/diagnostics``
  (:mod:`pdsr_common.frame_guard`; the driver base for ``torque_command``).
- Stops by itself at ``horizon`` after publishing the state at the horizon (seq ``round(horizon *
  rate)``: a run has that many periods plus one samples; log, exit 0). A bad parameter: error naming
  it, exit code 2.
"""

from __future__ import annotations

import sys
import time
from dataclasses import replace
from typing import Any

from geometry_msgs.msg import PoseStamped
from pdsr_common.cdr import CLOCK, SLOPE_STATE, TORQUE_COMMAND
from pdsr_common.frame_guard import SLOPE_STATE_UNITS, BadFrameError, ValueCheck
from pdsr_common.qos import STREAM_QOS
from pdsr_common.raw_messages import decode
from pdsr_common.ros_parameters import ParameterError
from pdsr_driver.driver_node import DELIVERY_TIMEOUT_S, DriverNode, run
from pdsr_driver.timing import NANOSECONDS, step_stamp_ns
from pdsr_driver.timing import stamp_step as _stamp_step
from rclpy.duration import Duration
from rosgraph_msgs.msg import Clock

from pdsr_msgs.msg import PlantState, SlopeState
from pdsr_sim.link import DelayLine, LinkConfig
from pdsr_sim.pose import shell_orientation, shell_position
from pdsr_sim.simulator import (
    PLANT_NODE_SPECS,
    PlantConfig,
    PlantNodeOptions,
    PlantSample,
    PlantSimulator,
)
from pdsr_sim.slope_profiles import SlopeSample, carry_slope, check_slope

NODE_NAME = "plant_node"
WORLD_FRAME = "world"
SLOPE_STAMP_TOLERANCE_S = 1.0
"""Realtime: a slope sample stamped further than this from the plant's time is refused [s]."""
PROGRESS_REPORTS = 10
"""How many progress lines ("t = ... s of ... s") a run logs; scripts/run_scenario.sh shows them."""


def stamp_step(sec: int, nanosec: int, control_rate_hz: float) -> int:
    """The step index k = round(t / Ts) of a stamp."""
    return _stamp_step(sec * NANOSECONDS + nanosec, control_rate_hz)


class PlantNode(DriverNode):
    """The simulated plant (see the module docstring)."""

    def __init__(self) -> None:
        super().__init__(NODE_NAME, PLANT_NODE_SPECS, status_name="plant",
                         hardware_id="pdsr_sim")
        values = self.parameter_values
        try:
            self.config = PlantConfig.from_parameters(values)
            options = PlantNodeOptions.from_parameters(values)
        except ValueError as error:
            raise ParameterError(str(error)) from None
        config = self.config
        # Realtime: the link delays each received command in this process (DelayLine), so the
        # simulator steps on what the driver base holds; lockstep: the simulator's link model.
        self._radio = (DelayLine(config.link) if self.realtime and config.link.enabled
                       else None)
        if self._radio is not None:  # the link's delay is by design: not a late step
            self.core.late_allowance = config.link.designed_delay_periods(self.rate)
        self.sim = PlantSimulator(replace(config, link=LinkConfig()) if self.realtime
                                  else config)
        self._rho = config.robot.shell_radius
        self._robot = config.robot
        self._pose_stride = max(1, round(self.rate / options.pose_rate_hz))
        self._progress_stride = max(1, round(config.horizon * self.rate / PROGRESS_REPORTS))

        # The true state only when it may differ from plant_state (sensor model on): no extra
        # publish on the step's path and no extra topic in the bags of a perfect sensor.
        self._truth_pub = (self.create_publisher(PlantState, "plant_truth", STREAM_QOS)
                           if self.sim.sensors_enabled else None)
        self._truth_msg = PlantState()
        self._pose_pub = self.create_publisher(PoseStamped, "pose", STREAM_QOS)
        self._clock_pub = self.create_publisher(Clock, "/clock", STREAM_QOS)
        # Raw, read with pdsr_common.cdr (no rclpy message conversion per step); the state and
        # /clock are published as serialized bytes likewise.
        self._slope_sub = self.create_subscription(SlopeState, "slope_state", self._on_slope,
                                                   STREAM_QOS, raw=True)
        self._check_slope = ValueCheck(SLOPE_STATE, SLOPE_STATE_UNITS)
        self._pose_msg = PoseStamped()
        self._pose_msg.header.frame_id = WORLD_FRAME

        self._slopes: dict[int, SlopeSample] = {}  # lockstep: slope samples by step
        self._latest_slope: SlopeSample | None = None  # realtime (t: its stamp)
        self._read_slope: SlopeSample | None = None  # the slope of the last read_state
        self.get_logger().info(
            f"{config.mode} plant, model '{config.model_variant}', {self.rate:g} Hz x "
            f"{config.substeps} RK4 substeps, disturbance '{config.disturbance.type}' "
            f"({config.disturbance.injection}), actuator [{config.actuator.torque_min:g}, "
            f"{config.actuator.torque_max:g}] N m, horizon {config.horizon:g} s, pose at "
            f"{self.rate / self._pose_stride:g} Hz"
            + (", sensor model on (plant_truth: the true state)" if self._truth_pub else "")
            + (f", link model on (delay {config.link.fixed_delay:g} s + jitter "
               f"{config.link.jitter:g} s, loss {config.link.loss:g})"
               if config.link.enabled else "")
        )

    # -- the driver's two methods --------------------------------------------------------------
    def read_state(self, n: int) -> PlantSample | None:
        slope = self._realtime_slope() if self.realtime else self._slopes.get(n)
        self._read_slope = slope
        return None if slope is None else self.sim.sample(slope)

    def apply_torque(self, torque: float, n: int) -> None:
        slope = self._realtime_slope() if self.realtime else self._slopes.pop(n)
        self.sim.step(torque, slope, self.command_seq)

    def intercept_command(self, data: bytes, info: dict[str, Any]) -> bool:
        if self._radio is None:
            return False
        try:
            state_seq = decode(TORQUE_COMMAND, data).state_seq
        except BadFrameError:
            return False  # not a command: the base's handling of bad frames decides
        self._radio.receive(state_seq, (bytes(data), info), time.monotonic())
        return True

    def before_realtime_step(self, now: float) -> None:
        if self._radio is not None:
            for data, info in self._radio.due(now):
                self.deliver_command(data, info)

    def applied_command(self) -> tuple[float, int]:
        # The simulator's own account: with the link model on (lockstep) the command that
        # acted is the one the link delivered, not the answer just received.
        return self.sim.applied_torque, self.sim.applied_state_seq

    # -- hooks ---------------------------------------------------------------------------------
    def ready_to_start(self) -> bool:
        return not self.waiting_for()

    def waiting_for(self) -> list[str]:
        missing = []
        # Every plant_state subscriber but the controller (a recorder) is expected on
        # plant_truth too, so that a bag holds the true state from step 0.
        wanted = self.driver_config.min_subscribers - 1
        if self._truth_pub is not None and self._truth_pub.get_subscription_count() < wanted:
            missing.append(f"plant_truth subscribers: {self._truth_pub.get_subscription_count()}"
                           f" of {wanted}")
        if self.realtime:
            if self._latest_slope is None:
                missing.append("a slope_state sample")
            return missing
        # Lockstep: a slope source must be there, and something hears /clock.
        if self.count_publishers("slope_state") == 0:
            missing.append("a slope_state publisher")
        if self._clock_pub.get_subscription_count() == 0:
            missing.append("a /clock subscriber")
        return missing

    def request_prerequisites(self) -> None:
        # The slope for t_n comes as the scheduler's answer to /clock = t_n (one step ahead).
        self._publish_clock()

    def after_state(self, n: int, sample: PlantSample) -> None:
        if self._truth_pub is not None:  # after the state: the controller's answer comes first
            sample = self.sim.true_sample(self._read_slope)
            msg = self._truth_msg
            msg.header.stamp.sec, msg.header.stamp.nanosec = self.state_stamp
            msg.seq = sample.seq
            msg.theta, msg.theta_dot = sample.theta, sample.theta_dot
            msg.alpha, msg.alpha_dot, msg.alpha_ddot = (sample.alpha, sample.alpha_dot,
                                                        sample.alpha_ddot)
            msg.phi, msg.phi_dot, msg.x = sample.phi, sample.phi_dot, sample.x
            msg.applied_torque = sample.applied_torque
            msg.applied_state_seq = sample.applied_state_seq
            self._truth_pub.publish(msg)
        if not n % self._progress_stride:
            self.get_logger().info(f"t = {sample.t:g} s of {self.config.horizon:g} s")
        if not n % self._pose_stride:
            pose = self._pose_msg
            pose.header.stamp.sec, pose.header.stamp.nanosec = self.state_stamp
            position = pose.pose.position
            position.x, position.y, position.z = shell_position(sample.x, sample.alpha, self._rho)
            orientation = pose.pose.orientation
            (orientation.x, orientation.y, orientation.z,
             orientation.w) = shell_orientation(sample.alpha, sample.phi)
            self._pose_pub.publish(pose)
        if self.realtime:
            self._publish_clock()

    def finished(self, n: int) -> bool:
        return self.sim.finished  # the state at the horizon is the last one

    def diagnostic_values(self) -> list[tuple[str, Any]]:
        if self._radio is not None:
            return [("link_lost_commands", self._radio.lost_messages),
                    ("link_overtaken_commands", self._radio.overtaken_messages),
                    ("link_in_flight", self._radio.in_flight)]
        link = self.sim.link
        if link is None:
            return []
        return [("link_lost_commands", link.lost_commands),
                ("link_overtaken_commands", link.overtaken_commands),
                ("link_safe_steps", link.safe_steps), ("link_watchdog_trips", link.watchdog_trips)]

    def summary(self) -> str:
        return f"horizon {self.config.horizon:g} s reached "

    def wait_for_delivery(self, timeout_s: float = DELIVERY_TIMEOUT_S) -> bool:
        """Block until every reliable subscriber acknowledged all published samples.

        The last samples of a run are still in flight when the plant stops at the horizon; a
        recorder that lags a few dozen messages would lose them if the process exited at once.
        """
        timeout = Duration(seconds=timeout_s)
        return super().wait_for_delivery(timeout_s) and all(
            publisher.wait_for_all_acked(timeout)
            for publisher in (self._truth_pub, self._pose_pub, self._clock_pub)
            if publisher is not None)

    # -- the simulator's inputs and outputs ----------------------------------------------------
    def _publish_clock(self) -> None:
        sec, nanosec = divmod(step_stamp_ns(self.sim.seq, self.rate), NANOSECONDS)
        self._clock_pub.publish(CLOCK.encode(sec=sec, nanosec=nanosec))

    def _on_slope(self, data: bytes) -> None:
        try:
            slope = decode(SLOPE_STATE, data)
            self._check_slope(slope)
            check_slope(slope.alpha, self._robot)
        except ValueError as error:  # BadFrameError, or beyond the climb limit: ignored
            self.bad_frame(self._slope_sub.topic_name, str(error))
            return
        k = stamp_step(slope.sec, slope.nanosec, self.rate)
        sample = SlopeSample(k * self.config.period, slope.alpha, slope.alpha_dot,
                             slope.alpha_ddot)
        if self.realtime and abs(sample.t - self.sim.t) > SLOPE_STAMP_TOLERANCE_S:
            # Carried from so far away, its derivatives would make up any slope.
            self.bad_frame(self._slope_sub.topic_name,
                           f"stamp t = {sample.t:.6f} s is more than "
                           f"{SLOPE_STAMP_TOLERANCE_S:g} s from the plant's t = "
                           f"{self.sim.t:.6f} s")
            return
        if self.realtime:
            self._latest_slope = sample
            return
        if k < self.sim.seq:
            return
        self._slopes[k] = sample
        if k == self.sim.seq:
            self.try_publish_state()

    def _realtime_slope(self) -> SlopeSample:
        """The latest slope sample carried from its stamp to t_n (slope_profiles.carry_slope).

        The scheduler publishes at ``slope.realtime_rate_hz`` (below the control rate), stamped
        on the plant's time base with the profile at that stamp; carried from the stamp (not
        from its arrival), consecutive samples give the same slope at ``t_n`` to third order,
        however late one arrives.
        """
        return carry_slope(self._latest_slope, self.sim.t)


def main(args: list[str] | None = None) -> int:
    """Run the plant until the horizon, an error or Ctrl-C; return the exit code."""
    return run(PlantNode, NODE_NAME, args)


if __name__ == "__main__":
    sys.exit(main())
