"""slope_scheduler_node: publishes the plane's slope ``slope_state`` (pdsr_msgs/SlopeState).

``slope_scheduler_node --ros-args --params-file config/robot.yaml ... --params-file
config/slope.yaml``

- ``mode: lockstep``: driven by ``/clock``. On ``/clock = t`` it computes
  ``k = round(t / Ts)`` and publishes the samples for steps ``k`` and ``k + 1`` that it has not
  sent yet (one step ahead, so the slope is off the critical path), each evaluated at
  ``k * Ts`` and stamped with it. A repeated ``/clock`` for the same ``k`` (the plant asking
  again) re-sends both.
- ``mode: realtime``: a wall-clock timer at ``slope.realtime_rate_hz`` (default
  ``DEFAULT_REALTIME_RATE_HZ``, at most ``control_rate_hz``) on the plant's time base, ``/clock``:
  each tick publishes the profile at the plant's current time, estimated as the latest
  ``/clock`` plus the wall time since it arrived (at most one publishing period), rounded to the
  step grid (stamp = that time).
  Before the first ``/clock`` (plant not started) it offers the ``t = 0`` sample every
  ``STARTUP_REPUBLISH_PERIOD_S``, which the plant needs to start; when ``/clock`` stops (the plant
  has finished) it publishes nothing more. So stamps and a bag's log times share the plant's
  clock (formerly the scheduler's own start, seconds before the plant's, ran ahead of it and
  kept publishing after the run). The plant extrapolates the latest sample to each of its steps
  with the sample's derivatives (plant_node), so the slope need not come at the control rate.
- A ``/clock`` frame that does not decode, with nanoseconds not below 1e9 or a time outside
  ``[0, horizon]`` changes nothing: counted per publisher, logged at most once a second,
  reported (ERROR) on ``/diagnostics`` (once a second: ``bad_frames``; OK otherwise).
  Lockstep: a ``/clock`` earlier than the last one (a plant restarted, or another node's)
  sends from its step again.
- At start the profile is checked over ``[0, horizon]`` against the robot's climb limit
  (``robot.*``): an impossible profile is refused (error naming the slope and the limit, exit
  code 2); a holding torque outside ``actuator.*`` is warned about.
"""

from __future__ import annotations

import math
import sys
import time

from pdsr_common.cdr import CLOCK, SLOPE_STATE
from pdsr_common.diagnostics import ERROR, OK, DiagnosticsReporter
from pdsr_common.frame_guard import BadFrameError, BadFrameLog, ValueCheck
from pdsr_common.node_main import run_node
from pdsr_common.publisher_matches import match_logging
from pdsr_common.qos import STREAM_QOS
from pdsr_common.raw_messages import decode, publishers_of
from pdsr_common.ros_parameters import ParameterError, declare_parameters
from rclpy.node import Node
from rosgraph_msgs.msg import Clock

from pdsr_msgs.msg import SlopeState
from pdsr_sim.robot_parameters import ActuatorLimits, RobotParameters
from pdsr_sim.slope_profiles import (
    SLOPE_SCHEDULER_SPECS,
    SlopeProfileConfig,
    SlopeSchedulerOptions,
    make_slope_profile,
    validate_profile,
)

NODE_NAME = "slope_scheduler_node"
NANOSECONDS = 1_000_000_000

STARTUP_REPUBLISH_PERIOD_S = 0.1
"""Realtime, before the plant's first /clock: period of the t = 0 sample's re-publication [s]."""
DIAGNOSTICS_PERIOD_S = 1.0
"""Wall-clock period of the /diagnostics report [s]."""
GRAPH_LOOKUP_MIN_S = 0.1
"""Least wall time between two graph look-ups of the publisher of a bad frame [s]."""


class SlopeSchedulerNode(Node):
    """The slope source (see the module docstring)."""

    def __init__(self) -> None:
        super().__init__(NODE_NAME)
        values = declare_parameters(self, SLOPE_SCHEDULER_SPECS)
        try:
            robot = RobotParameters.from_parameters(values)
            actuator = ActuatorLimits.from_parameters(values)
            config = SlopeProfileConfig.from_parameters(values)
            options = SlopeSchedulerOptions.from_parameters(values)
            self._profile = make_slope_profile(config)
            horizon = values["horizon"]
            warnings = validate_profile(self._profile, robot, actuator, horizon)
        except (ValueError, OSError) as error:
            raise ParameterError(
                f"profile.* (profile.type '{values['profile.type']}'): {error}") from None
        for warning in warnings:
            self.get_logger().warn(warning)
        self._rate = values["control_rate_hz"]
        self._period = 1.0 / self._rate
        self._horizon = float(horizon)
        self._mode = values["mode"]
        self._publisher = self.create_publisher(  # logs its matches (as tsmc_node's do)
            SlopeState, "slope_state", STREAM_QOS, event_callbacks=match_logging(
                self.get_logger(), self.resolve_topic_name("slope_state")))
        self._last_sent = -1
        self._bad_frames = BadFrameLog()
        self._check_clock = ValueCheck(CLOCK, {})
        self._clock_publishers = ("", -math.inf)
        self._diagnostics = DiagnosticsReporter(self, "slope", "pdsr_sim")
        self.create_timer(DIAGNOSTICS_PERIOD_S, self._publish_diagnostics)
        self._last_clock_step: int | None = None
        publish_rate = self._rate
        if self._mode == "lockstep":
            self.create_subscription(Clock, "/clock", self._on_clock, STREAM_QOS, raw=True)
        else:
            self._clock_ns: int | None = None  # latest /clock [ns]
            self._clock_wall = 0.0  # monotonic time when it arrived [s]
            self._published_clock_ns: int | None = None
            self._startup_published = -math.inf
            self.create_subscription(Clock, "/clock", self._on_realtime_clock, STREAM_QOS,
                                     raw=True)
            publish_rate = min(options.realtime_rate_hz, self._rate)
            self._publish_period = 1.0 / publish_rate
            self.create_timer(1.0 / publish_rate, self._on_timer)
        low, high = self._profile.alpha_range(horizon)
        self.get_logger().info(
            f"{self._mode} slope '{config.type}' at {publish_rate:g} Hz, alpha in "
            f"[{low:.4f}, {high:.4f}] rad over {horizon:g} s (climb limit "
            f"{robot.climb_limit:.4f} rad)")

    def _publish_step(self, k: int) -> None:
        sample = self._profile(k * self._period)  # t_k = k * Ts, as the plant computes it
        sec, nanosec = divmod(round(k * NANOSECONDS / self._rate), NANOSECONDS)
        # Serialized bytes (pdsr_common.cdr: what rclpy would send, without its conversion).
        self._publisher.publish(SLOPE_STATE.encode(
            sec=sec, nanosec=nanosec, frame_id="", alpha=sample.alpha,
            alpha_dot=sample.alpha_dot, alpha_ddot=sample.alpha_ddot))

    def _decode_clock(self, data: bytes) -> tuple[int, int] | None:
        """(sec, nanosec) of a /clock frame, or None for a bad frame (counted, logged)."""
        try:
            clock = decode(CLOCK, data)
            self._check_clock(clock)
            t = clock.sec + clock.nanosec / NANOSECONDS
            if not 0.0 <= t <= self._horizon + self._period:
                raise BadFrameError(f"/clock t = {t:.9f} s is outside the run [0, "
                                    f"{self._horizon:g}] s")
            return clock  # the named tuple (sec, nanosec)
        except BadFrameError as error:
            now = time.monotonic()
            names, looked_up = self._clock_publishers
            if now - looked_up >= GRAPH_LOOKUP_MIN_S:
                self._clock_publishers = names, _ = publishers_of(self, "/clock"), now
            line = self._bad_frames.record("/clock", names, str(error), now)
            if line is not None:
                self.get_logger().error(line)
            return None

    def _publish_diagnostics(self) -> None:
        count, sources = self._bad_frames.take_period()
        level, message = (ERROR, f"{count} bad frames ignored ({sources})") if count else (
            OK, "running")
        self._diagnostics.publish(level, message, (
            ("mode", self._mode), ("last_sent_step", self._last_sent),
            ("bad_frames_last_period", count), *self._bad_frames.values()))

    def _on_clock(self, data: bytes) -> None:
        values = self._decode_clock(data)
        if values is None:
            return
        sec, nanosec = values
        ns = sec * NANOSECONDS + nanosec
        k = round(ns * self._rate / NANOSECONDS)
        if k == self._last_clock_step:  # the plant asks again: re-send
            self._publish_step(k)
            self._publish_step(k + 1)
            return
        if self._last_clock_step is not None and k < self._last_clock_step:
            self._last_sent = k - 1  # the clock went back: send from its step again
        self._last_clock_step = k
        for step in range(max(self._last_sent + 1, k), k + 2):
            self._publish_step(step)
        self._last_sent = max(self._last_sent, k + 1)

    def _on_realtime_clock(self, data: bytes) -> None:
        values = self._decode_clock(data)
        if values is None:
            return
        sec, nanosec = values
        self._clock_ns = sec * NANOSECONDS + nanosec
        self._clock_wall = time.monotonic()

    def _on_timer(self) -> None:
        now = time.monotonic()
        if self._clock_ns is None:  # the plant has not started: offer the t = 0 sample
            if now - self._startup_published >= STARTUP_REPUBLISH_PERIOD_S:
                self._startup_published = now
                self._publish_step(0)
            return
        if self._clock_ns == self._published_clock_ns:
            return  # /clock stands still: the plant has finished (or stalls)
        self._published_clock_ns = self._clock_ns
        # The wall time since that /clock covers the timer's wait, at most one period of it.
        since = min(now - self._clock_wall, self._publish_period)
        plant_time_s = self._clock_ns / NANOSECONDS + since
        self._publish_step(round(plant_time_s * self._rate))


def main(args: list[str] | None = None) -> int:
    """Run the scheduler until Ctrl-C; return the exit code."""
    return run_node(SlopeSchedulerNode, NODE_NAME, args)


if __name__ == "__main__":
    sys.exit(main())
