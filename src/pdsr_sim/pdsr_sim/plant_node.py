"""plant_node: the simulated robot (thin ROS 2 wrapper of :class:`PlantSimulator`).

``plant_node --ros-args --params-file config/robot.yaml --params-file config/plant.yaml ...``

- Publishes ``plant_state`` (pdsr_msgs/PlantState), ``pose`` (geometry_msgs/PoseStamped, frame
  ``world``: shell centre on the tilted plane, shell rotation about z; every
  ``round(control_rate_hz / plant.pose_rate_hz)``-th state, default 50 Hz), ``/clock``
  (rosgraph_msgs/Clock: the plant is the simulation-time source) and ``/diagnostics`` (once a
  second, wall clock); with the sensor model on (``sensor.*``), ``plant_state`` is what the
  sensors report and ``plant_truth`` (pdsr_msgs/PlantState, same seq and stamp, published
  right after it) the true state, which ``pose`` shows. Subscribes ``torque_command`` and
  ``slope_state``. QoS ``pdsr_common.qos.STREAM_QOS``; relative names.
- ``mode: lockstep`` (default; docs/architecture.md): once the slope for ``t_n`` is there
  publish ``PlantState(seq=n)``, then ``/clock = t_n`` (the scheduler sends the slope one step
  ahead); on the command with ``state_seq == n`` integrate one period and go on. Before
  step 0 it waits for ``min_subscribers`` subscribers of ``plant_state`` (with the sensor
  model on also ``min_subscribers - 1`` of ``plant_truth``: all but the controller) and a
  ``torque_command`` publisher.
  If nothing arrives for ``LOCKSTEP_RESEND_PERIOD_S`` it re-publishes ``/clock`` (missing slope)
  or the state (missing command) once per period of that length, so a message lost while
  discovery was still matching cannot deadlock the run.
- ``mode: realtime``: wall-clock timer at the control rate (steps overdue by a whole period
  after a stall are taken at once, up to ``MAX_CATCH_UP_STEPS``); the latest command is held,
  the latest slope sample is extrapolated to ``t_n`` with its derivatives; the watchdog applies
  ``plant.safe_torque`` when the newest valid command is older than ``plant.command_timeout``
  (logged once, and once more on recovery). The step from ``t_n`` is late when the newest
  command does not answer ``PlantState(seq=n)`` (definition: docs/architecture.md); the late
  count, the achieved rate and the command round trips (publish of state n -> receipt of its
  command, plant's monotonic clock) are on ``/diagnostics`` and in the final log line.
- Non-finite commands and commands beyond ``plant.max_command_magnitude`` are never applied
  (the safe torque is, and they are counted as rejected); finite ones beyond the actuator limits
  are saturated by the actuator (counted as saturated).
- ``/diagnostics`` once a second: level ERROR while the watchdog applies the safe torque, WARN
  when commands were rejected in the last second or (realtime) the step rate of the last second
  is below ``RATE_WARN_SHARE`` of ``control_rate_hz`` or more than ``LATE_WARN_SHARE`` of its
  steps were late, else OK. Values: rates, late/rejected/saturated commands (totals and last
  second), watchdog trips and the age of the newest command at the last trip.
- A slope sample beyond the robot's climb limit stops the node with an error (exit code 1).
- Stops by itself at ``horizon`` after publishing the state at the horizon (seq
  ``round(horizon * rate)``: a run has that many periods plus one samples; log, exit 0).
  A bad parameter: error naming it, exit code 2.
"""

from __future__ import annotations

import math
import sys
import time

from geometry_msgs.msg import PoseStamped
from pdsr_common.diagnostics import ERROR, OK, WARN, DiagnosticsReporter
from pdsr_common.node_main import EXIT_FAILURE, EXIT_OK, run_node
from pdsr_common.qos import STREAM_QOS
from pdsr_common.ros_parameters import ParameterError, declare_parameters
from pdsr_common.spinning import spin_until_shutdown
from rclpy.duration import Duration
from rclpy.node import Node
from rosgraph_msgs.msg import Clock

from pdsr_msgs.msg import PlantState, SlopeState, TorqueCommand
from pdsr_sim.pose import shell_orientation, shell_position
from pdsr_sim.simulator import (
    NANOSECONDS,
    PLANT_NODE_SPECS,
    PlantConfig,
    PlantNodeOptions,
    PlantSample,
    PlantSimulator,
    step_stamp_ns,
)
from pdsr_sim.slope_profiles import SlopeSample, check_slope

NODE_NAME = "plant_node"
WORLD_FRAME = "world"
PROGRESS_REPORTS = 10
"""How many progress lines ("t = ... s of ... s") a run logs; scripts/run_scenario.sh shows them."""
DELIVERY_TIMEOUT_S = 5.0
"""How long the plant waits at the end for subscribers to acknowledge its last samples [s]."""
LOCKSTEP_RESEND_PERIOD_S = 1.0
"""Lockstep: wall time without progress after which /clock or the state is re-published [s]."""
STARTUP_POLL_PERIOD_S = 0.05
"""Lockstep: wall-clock period of the start-up / resend checks [s]."""
DIAGNOSTICS_PERIOD_S = 1.0
"""Wall-clock period of the /diagnostics report [s]."""
RATE_WARN_SHARE = 0.9
"""Realtime: a step rate below this share of control_rate_hz (last second) is a WARN."""
LATE_WARN_SHARE = 0.1
"""Realtime: more than this share of late steps (last second) is a WARN."""
MAX_CATCH_UP_STEPS = 50
"""Realtime: most steps one timer callback takes to catch up with the wall clock after a stall
(rcl drops timer periods that were missed); a longer stall moves the schedule on instead."""
SENT_RING = 256
"""Realtime: how many recent states keep their publish time for the round-trip measurement."""
def stamp_step(sec: int, nanosec: int, control_rate_hz: float) -> int:
    """The step index k = round(t / Ts) of a stamp."""
    return round((sec * NANOSECONDS + nanosec) * control_rate_hz / NANOSECONDS)


class PlantNode(Node):
    """The simulated plant (see the module docstring)."""

    def __init__(self) -> None:
        super().__init__(NODE_NAME)
        values = declare_parameters(self, PLANT_NODE_SPECS)
        try:
            self.config = PlantConfig.from_parameters(values)
            options = PlantNodeOptions.from_parameters(values)
        except ValueError as error:
            raise ParameterError(str(error)) from None
        config = self.config
        self.sim = PlantSimulator(config)
        self.exit_code: int | None = None
        self._rate = config.control_rate_hz
        self._rho = config.robot.shell_radius
        self._robot = config.robot
        self._pose_stride = max(1, round(self._rate / options.pose_rate_hz))
        self._progress_stride = max(1, round(config.horizon * self._rate / PROGRESS_REPORTS))
        self._period = config.period
        self._realtime = config.mode == "realtime"

        self._state_pub = self.create_publisher(PlantState, "plant_state", STREAM_QOS)
        # The true state only when it may differ from plant_state (sensor model on): no extra
        # publish on the step's path and no extra topic in the bags of a perfect sensor.
        self._truth_pub = (self.create_publisher(PlantState, "plant_truth", STREAM_QOS)
                           if self.sim.sensors_enabled else None)
        self._pose_pub = self.create_publisher(PoseStamped, "pose", STREAM_QOS)
        self._clock_pub = self.create_publisher(Clock, "/clock", STREAM_QOS)
        self._diagnostics = DiagnosticsReporter(self, "plant", "pdsr_sim")
        self.create_subscription(TorqueCommand, "torque_command", self._on_command, STREAM_QOS)
        self.create_subscription(SlopeState, "slope_state", self._on_slope, STREAM_QOS)

        # Prebuilt messages for the hot path.
        self._state_msg = PlantState()
        self._truth_msg = PlantState()
        self._pose_msg = PoseStamped()
        self._pose_msg.header.frame_id = WORLD_FRAME
        self._clock_msg = Clock()

        self._slopes: dict[int, SlopeSample] = {}
        self._latest_slope: SlopeSample | None = None
        self._latest_slope_seq = 0  # realtime: the plant's seq when the latest slope arrived
        self._started = False
        self._state_published = False
        self._last_progress = time.monotonic()
        self._stale_commands = 0
        self._rejected_on_receipt = 0
        self._rejection_logged = False
        # realtime
        self._command: float | None = None
        self._command_time = -math.inf
        self._watchdog_active = False
        self._watchdog_trips = 0
        self._command_seq = -1  # state_seq of the latest valid command
        self._late_commands = 0  # ticks where the answer to the previous state was missing
        self._start_wall = math.nan
        self._schedule_start = math.nan  # realtime: t_n is due at _schedule_start + n Ts
        self._skipped_periods = 0  # realtime: periods dropped after stalls > MAX_CATCH_UP_STEPS
        self._sent_at = [(-1, 0.0)] * SENT_RING  # (seq, monotonic time) of published states
        self._round_trips: list[float] = []  # s, publish of state n -> receipt of its command
        self._last_answered = -1
        self._last_trip_command_age = math.nan
        self._max_command = config.max_command_magnitude
        # /diagnostics: the counters at the previous report
        self._report_time = time.monotonic()
        self._report_seq = 0
        self._report_late = 0
        self._report_rejected = 0

        if config.mode == "lockstep":
            self.create_timer(STARTUP_POLL_PERIOD_S, self._lockstep_poll)
        else:
            self.create_timer(config.period, self._realtime_tick)
        self.create_timer(DIAGNOSTICS_PERIOD_S, self._publish_diagnostics)
        self.get_logger().info(
            f"{config.mode} plant, model '{config.model_variant}', {self._rate:g} Hz x "
            f"{config.substeps} RK4 substeps, disturbance '{config.disturbance.type}' "
            f"({config.disturbance.injection}), actuator [{config.actuator.torque_min:g}, "
            f"{config.actuator.torque_max:g}] N m, horizon {config.horizon:g} s, pose at "
            f"{self._rate / self._pose_stride:g} Hz"
            + (", sensor model on (plant_truth: the true state)" if self._truth_pub else "")
        )

    # -- helpers ---------------------------------------------------------------------------
    def _fail(self, message: str) -> None:
        self.get_logger().error(message)
        self.exit_code = EXIT_FAILURE

    def wait_for_delivery(self, timeout_s: float = DELIVERY_TIMEOUT_S) -> bool:
        """Block until every reliable subscriber acknowledged all published samples.

        The last samples of a run are still in flight when the plant stops at the horizon; a
        recorder that lags a few dozen messages would lose them if the process exited at once.
        """
        timeout = Duration(seconds=timeout_s)
        return all(publisher.wait_for_all_acked(timeout)
                   for publisher in (self._state_pub, self._truth_pub, self._pose_pub,
                                     self._clock_pub) if publisher is not None)

    def _achieved_rate_hz(self) -> float:
        """Realtime steps per wall-clock second since the start (NaN in lockstep/before start)."""
        elapsed = time.monotonic() - self._start_wall
        return self.sim.seq / elapsed if elapsed > 0 else math.nan

    def _finish(self) -> None:
        sim = self.sim
        timing = ""
        if self.config.mode == "realtime":
            late_share = self._late_commands / max(sim.seq, 1)
            trips = sorted(self._round_trips)

            def quantile(q: float) -> float:
                return 1e3 * trips[int(q * (len(trips) - 1))] if trips else math.nan

            timing = (f", achieved rate: {self._achieved_rate_hz():.1f} Hz, late commands: "
                      f"{self._late_commands} ({100 * late_share:.2f} %), command round trip "
                      f"p50/p99/max: {quantile(0.5):.3f}/{quantile(0.99):.3f}/{quantile(1.0):.3f}"
                      f" ms ({len(trips)} answered), skipped periods: {self._skipped_periods}")
        self.get_logger().info(
            f"horizon {self.config.horizon:g} s reached after {sim.seq} steps "
            f"(rejected commands: {sim.rejected_commands + self._rejected_on_receipt}, "
            f"saturated: {sim.saturated_commands}, watchdog trips: {self._watchdog_trips}"
            f"{timing})"
        )
        self.exit_code = EXIT_OK

    def _publish_clock(self) -> None:
        ns = step_stamp_ns(self.sim.seq, self._rate)
        stamp = self._clock_msg.clock
        stamp.sec, stamp.nanosec = divmod(ns, NANOSECONDS)
        self._clock_pub.publish(self._clock_msg)

    @staticmethod
    def _fill_state(msg: PlantState, sample: PlantSample, sec: int, nanosec: int) -> None:
        msg.header.stamp.sec = sec
        msg.header.stamp.nanosec = nanosec
        msg.seq = sample.seq
        msg.theta = sample.theta
        msg.theta_dot = sample.theta_dot
        msg.alpha = sample.alpha
        msg.alpha_dot = sample.alpha_dot
        msg.alpha_ddot = sample.alpha_ddot
        msg.phi = sample.phi
        msg.phi_dot = sample.phi_dot
        msg.x = sample.x
        msg.applied_torque = sample.applied_torque

    def _publish_state(self, slope: SlopeSample) -> None:
        sample = self.sim.sample(slope)
        sec, nanosec = divmod(step_stamp_ns(sample.seq, self._rate), NANOSECONDS)
        self._fill_state(self._state_msg, sample, sec, nanosec)
        self._state_pub.publish(self._state_msg)
        if self._truth_pub is not None:  # after the state: the controller's answer comes first
            sample = self.sim.true_sample(slope)
            self._fill_state(self._truth_msg, sample, sec, nanosec)
            self._truth_pub.publish(self._truth_msg)
        if not sample.seq % self._progress_stride:
            self.get_logger().info(f"t = {sample.t:g} s of {self.config.horizon:g} s")
        if sample.seq % self._pose_stride:
            return
        pose = self._pose_msg
        pose.header.stamp.sec = sec
        pose.header.stamp.nanosec = nanosec
        position = pose.pose.position
        position.x, position.y, position.z = shell_position(sample.x, sample.alpha, self._rho)
        orientation = pose.pose.orientation
        (orientation.x, orientation.y, orientation.z,
         orientation.w) = shell_orientation(sample.alpha, sample.phi)
        self._pose_pub.publish(pose)

    def _ready_to_start(self) -> bool:
        if self._state_pub.get_subscription_count() < self.config.min_subscribers:
            return False
        # Every plant_state subscriber but the controller (a recorder) is expected on
        # plant_truth too, so that a bag holds the true state from step 0.
        if self._truth_pub is not None and (self._truth_pub.get_subscription_count()
                                            < self.config.min_subscribers - 1):
            return False
        if self.config.mode == "realtime":
            return True
        # Lockstep: a controller and a slope source must be there, and something hears /clock.
        return (self.count_publishers("torque_command") > 0
                and self.count_publishers("slope_state") > 0
                and self._clock_pub.get_subscription_count() > 0)

    # -- subscriptions ---------------------------------------------------------------------
    def _on_slope(self, msg: SlopeState) -> None:
        k = stamp_step(msg.header.stamp.sec, msg.header.stamp.nanosec, self._rate)
        sample = SlopeSample(k * self.config.period, msg.alpha, msg.alpha_dot, msg.alpha_ddot)
        if not (math.isfinite(sample.alpha) and math.isfinite(sample.alpha_dot)
                and math.isfinite(sample.alpha_ddot)):
            self._fail(f"non-finite slope sample for step {k}: {sample}")
            return
        try:
            check_slope(sample.alpha, self._robot)
        except ValueError as error:
            self._fail(f"slope_state for t = {sample.t:.6f} s refused: {error}")
            return
        if self._realtime:
            self._latest_slope = sample
            self._latest_slope_seq = self.sim.seq
            return
        if k < self.sim.seq:
            return
        self._slopes[k] = sample
        if self._started and not self._state_published and k == self.sim.seq:
            self._try_publish_state()

    def _on_command(self, msg: TorqueCommand) -> None:
        if self._realtime:
            torque = msg.torque
            if not abs(torque) <= self._max_command:  # NaN, +-inf, absurd
                self._rejected_on_receipt += 1
                self._command = None  # the safe torque until a valid command arrives
                if not self._rejection_logged:
                    self.get_logger().warn(f"implausible torque command {torque!r} rejected "
                                           "(safe torque applied; logged once)")
                    self._rejection_logged = True
                return
            now = time.monotonic()
            seq = msg.state_seq
            if self._command_time == -math.inf:
                self.get_logger().info(f"first torque command received (answers state seq {seq})")
            self._command = torque
            self._command_time = now
            self._command_seq = seq
            if seq > self._last_answered:
                self._last_answered = seq
                sent_seq, sent_at = self._sent_at[seq % SENT_RING]
                if sent_seq == seq:
                    self._round_trips.append(now - sent_at)
            return
        sim = self.sim
        if not self._state_published or msg.state_seq != sim.seq:
            self._stale_commands += 1
            return
        rejected_before = sim.rejected_commands
        sim.step(msg.torque, self._slopes.pop(sim.seq))
        if sim.rejected_commands != rejected_before and not self._rejection_logged:
            self.get_logger().warn(f"implausible torque command {msg.torque!r} for seq "
                                   f"{msg.state_seq} rejected (safe torque applied; logged once)")
            self._rejection_logged = True
        self._state_published = False
        self._last_progress = time.monotonic()
        # The state first (the controller's answer is the critical path); the slope for this
        # step came one step ahead, so /clock only asks for the next one.
        self._try_publish_state()
        self._publish_clock()

    # -- lockstep --------------------------------------------------------------------------
    def _try_publish_state(self) -> None:
        slope = self._slopes.get(self.sim.seq)
        if slope is None:
            return
        self._publish_state(slope)
        self._state_published = True
        self._last_progress = time.monotonic()
        if self.sim.finished:  # the state at the horizon is the last one; its answer is unused
            self._finish()

    def _lockstep_poll(self) -> None:
        if self.exit_code is not None:
            return
        now = time.monotonic()
        if not self._started:
            if not self._ready_to_start():
                return
            self._started = True
            self.get_logger().info("subscribers and controller present: starting at t = 0")
            self._publish_clock()
            self._last_progress = now
            self._try_publish_state()
            return
        if now - self._last_progress < LOCKSTEP_RESEND_PERIOD_S:
            return
        self._last_progress = now
        if self._state_published:
            self.get_logger().warn(f"no torque_command for seq {self.sim.seq} within "
                                   f"{LOCKSTEP_RESEND_PERIOD_S:g} s: re-publishing the state",
                                   throttle_duration_sec=10.0)
            self._publish_state(self._slopes[self.sim.seq])
        else:
            self.get_logger().warn(f"no slope_state for t = {self.sim.t:.6f} s within "
                                   f"{LOCKSTEP_RESEND_PERIOD_S:g} s: re-publishing /clock",
                                   throttle_duration_sec=10.0)
            self._publish_clock()

    # -- realtime --------------------------------------------------------------------------
    def _realtime_slope(self) -> SlopeSample:
        """The latest slope sample extrapolated to t_n on the plant's own step clock.

        The scheduler publishes at ``slope.realtime_rate_hz`` (below the control rate); the
        sample is taken as valid when it arrived (at the plant's step ``m``) and carried to
        ``t_n`` as ``alpha + alpha_dot dt + alpha_ddot dt^2 / 2`` with ``dt = (n - m) Ts``.
        """
        slope = self._latest_slope
        dt = (self.sim.seq - self._latest_slope_seq) * self._period
        if dt <= 0.0:
            return slope
        alpha_ddot = slope.alpha_ddot
        return SlopeSample(self.sim.t, slope.alpha + (slope.alpha_dot + 0.5 * alpha_ddot * dt) * dt,
                           slope.alpha_dot + alpha_ddot * dt, alpha_ddot)

    def _realtime_tick(self) -> None:
        """Step until ``t_n`` has caught up with the wall clock since the start.

        Normally one step per timer period; after a stall (rcl drops missed periods) the steps
        that are overdue by a whole period are taken at once, up to ``MAX_CATCH_UP_STEPS``, so
        the achieved rate is the configured one unless the process is starved for longer.
        """
        if self.exit_code is not None:
            return
        now = time.monotonic()
        sim = self.sim
        if not self._started:
            if self._latest_slope is None or not self._ready_to_start():
                return
            self._started = True
            self._start_wall = self._schedule_start = now
            self._latest_slope_seq = 0
            self.get_logger().info("subscribers and slope present: starting at t = 0")
            self._publish_realtime_state(now)
            return
        # One step per timer period; more only when t_{n+1} is a whole period overdue (a tick
        # that is merely late must not take two steps: the second would always be late).
        due = max(1, math.floor((now - self._schedule_start) * self._rate) - sim.seq)
        if due > MAX_CATCH_UP_STEPS:  # a long stall: move the schedule on
            self._skipped_periods += due - MAX_CATCH_UP_STEPS
            self._schedule_start += (due - MAX_CATCH_UP_STEPS) * self._period
            due = MAX_CATCH_UP_STEPS
        for _ in range(due):
            # Late: the newest command does not answer the state this step starts from.
            if self._command_seq != sim.seq:
                self._late_commands += 1
            sim.step(self._realtime_torque(), self._realtime_slope())
            self._publish_realtime_state(time.monotonic())
            if sim.finished:  # the state at the horizon is the last one
                self._finish()
                return

    def _publish_realtime_state(self, now: float) -> None:
        self._sent_at[self.sim.seq % SENT_RING] = (self.sim.seq, now)
        self._publish_state(self._realtime_slope())
        self._publish_clock()

    def _realtime_torque(self) -> float:
        """The latest valid command, or the safe torque when it is missing or too old."""
        age = time.monotonic() - self._command_time
        fresh = self._command is not None and age <= self.config.command_timeout
        if fresh:
            if self._watchdog_active:
                self._watchdog_active = False
                self.get_logger().info("torque commands are back: watchdog released")
            return self._command
        if not self._watchdog_active:
            self._watchdog_active = True
            self._watchdog_trips += 1
            self._last_trip_command_age = age
            self.get_logger().warn(
                f"no valid torque command within {self.config.command_timeout:g} s (newest "
                f"{age:.3f} s old): applying the safe torque {self.config.safe_torque:g} N m")
        return self.config.safe_torque

    # -- diagnostics -----------------------------------------------------------------------
    def _publish_diagnostics(self) -> None:
        sim = self.sim
        config = self.config
        now = time.monotonic()
        rejected = sim.rejected_commands + self._rejected_on_receipt
        elapsed = now - self._report_time
        steps = sim.seq - self._report_seq
        rate = steps / elapsed if elapsed > 0 else 0.0
        late = self._late_commands - self._report_late
        rejected_now = rejected - self._report_rejected
        self._report_time, self._report_seq = now, sim.seq
        self._report_late, self._report_rejected = self._late_commands, rejected
        realtime = config.mode == "realtime"
        running = self._started and self.exit_code is None
        problems = []
        level = OK
        if running and self._watchdog_active:
            level = ERROR
            problems.append("watchdog: safe torque applied")
        if rejected_now:
            problems.append(f"{rejected_now} implausible commands rejected")
        if running and realtime and rate < RATE_WARN_SHARE * config.control_rate_hz:
            problems.append(f"rate {rate:.0f} Hz below {config.control_rate_hz:g} Hz")
        if running and realtime and steps and late > LATE_WARN_SHARE * steps:
            problems.append(f"{late} of {steps} steps late")
        if problems and level == OK:
            level = WARN
        message = ("; ".join(problems) if problems else
                   "running" if running else
                   "waiting to start" if not self._started else "finished")
        self._diagnostics.publish(level, message, (
            ("mode", config.mode), ("seq", sim.seq), ("t", f"{sim.t:.6f}"),
            ("configured_rate_hz", f"{config.control_rate_hz:g}"),
            ("achieved_rate_hz", f"{self._achieved_rate_hz():.1f}"),
            ("rate_last_period_hz", f"{rate:.1f}"),
            ("late_commands", self._late_commands), ("late_commands_last_period", late),
            ("rejected_commands", rejected), ("rejected_commands_last_period", rejected_now),
            ("saturated_commands", sim.saturated_commands),
            ("stale_commands", self._stale_commands),
            ("watchdog_active", self._watchdog_active), ("watchdog_trips", self._watchdog_trips),
            ("last_trip_command_age_s", f"{self._last_trip_command_age:.4f}"),
            ("command_timeout_s", f"{config.command_timeout:g}"),
        ))


def _spin(node: PlantNode) -> int | None:
    """Spin until the horizon, an error or Ctrl-C; the plant's exit code, if it finished."""
    spin_until_shutdown(node, done=lambda: node.exit_code is not None)
    if node.exit_code is not None and not node.wait_for_delivery():
        node.get_logger().warn("some subscribers did not acknowledge the last samples")
    return node.exit_code


def main(args: list[str] | None = None) -> int:
    """Run the plant until the horizon, an error or Ctrl-C; return the exit code."""
    return run_node(PlantNode, NODE_NAME, args, spin=_spin)


if __name__ == "__main__":
    sys.exit(main())
