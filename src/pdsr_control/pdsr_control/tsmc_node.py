"""tsmc_node: answers every ``plant_state`` with a ``torque_command`` (thin wrapper of the core).

``ros2 run pdsr_control tsmc_node --ros-args --params-file config/tsmc.yaml``

- Subscribes ``plant_state`` (pdsr_msgs/PlantState); for every state it publishes at once a
  ``torque_command`` (TorqueCommand, ``state_seq`` = the state's ``seq``, stamp = its stamp) and
  a ``controller_state`` (ControllerState). Relative names, ``pdsr_common.qos.STREAM_QOS``.
- Parameters: :data:`pdsr_control.parameters.PARAMETER_SPECS` (``controller``,
  ``control_rate_hz`` fixed at start; the rest may change at run time, validated: a refused
  change keeps the old value), and a plug-in controller's own (``controller: NAME``,
  docs/controllers.md). A bad value at start: error naming it, exit code 2. A change of the
  other law's gains (``tsmc.k`` on an SMC node) is refused: it would never be read.
- Stale data: the node only acts on arriving states. When the stream resumes after a gap (the
  complete rule: :mod:`pdsr_control.stream_monitor`), the controller is reset (observer
  re-initialised from the new state, position hold re-latched) and this is logged. Only seq and
  the message stamps are used, never the wall clock, so lockstep runs stay deterministic.
- A frame that does not decode, or whose values are not finite/plausible
  (:mod:`pdsr_common.frame_guard`), changes nothing: no command, no observer step; it is counted
  per publisher, logged at most once a second and reported (ERROR) on ``/diagnostics``. A state
  with a slope the controller's model cannot hold gets no command (counted, logged at most
  once a second).
- A state received again (same ``seq`` and stamp: a lockstep plant re-sends after a stall) is
  answered again with the same command, without stepping the controller.
- ``/diagnostics`` once a second (wall clock): states, commands, resets, rejected states,
  saturation share, state rate and observer health since the last report. Levels: ERROR when
  states were rejected or the controller produced a non-finite output in the last second; WARN
  when no ``plant_state`` came for ``STATE_SILENCE_WARN_S`` (the message says for how long: the
  plant or the link is gone, and no command is sent), when the observer was re-initialised after
  a gap, when most commands were saturated, or when the measured loop delay exceeds
  ``delay_compensation.history``; else OK. The measured and compensated loop delays
  (``delay_compensation.*``) are reported, and changes of the measured one are logged (at
  most one line a second).
"""

from __future__ import annotations

import math
import sys
import time

from pdsr_common.cdr import CONTROLLER_STATE, PLANT_STATE, TORQUE_COMMAND
from pdsr_common.diagnostics import ERROR, OK, WARN, DiagnosticsReporter
from pdsr_common.frame_guard import PLANT_STATE_UNITS, BadFrameError, BadFrameLog, ValueCheck
from pdsr_common.loop_statistics import WindowStats
from pdsr_common.node_main import run_node
from pdsr_common.publisher_matches import match_logging
from pdsr_common.qos import STREAM_QOS
from pdsr_common.raw_messages import decode, publishers_of
from pdsr_common.ros_parameters import ParameterError, declare_parameters, on_parameter_change
from rclpy.node import Node

from pdsr_control.controller_base import Measurement
from pdsr_control.controllers import make_controller, update_parameters
from pdsr_control.delay_compensation import MEASURED
from pdsr_control.parameters import PARAMETER_SPECS, ControllerConfig, plugin_parameter_specs
from pdsr_control.sample_period import mean_stamp_period, stamp_period_mismatch
from pdsr_control.stream_monitor import StreamEvent, StreamMonitor
from pdsr_msgs.msg import ControllerState, PlantState, TorqueCommand

NODE_NAME = "tsmc_node"
DIAGNOSTICS_PERIOD_S = 1.0
"""Wall-clock period of the /diagnostics report [s]."""
LOG_THROTTLE_S = 1.0
"""At most one warning per this many seconds for repeated problems [s]."""
SATURATION_WARN_SHARE = 0.5
"""Share of saturated commands in a report period above which the status is WARN."""
STATE_SILENCE_WARN_S = 0.5
"""Wall time without a plant_state after which the status is WARN ("no state for X s") [s]."""
NANOSECONDS = 1_000_000_000
GRAPH_LOOKUP_MIN_S = 0.1
"""Least wall time between two graph look-ups of the publisher of a bad frame [s]."""


class TsmcNode(Node):
    """The controller node (see the module docstring)."""

    def __init__(self) -> None:
        super().__init__(NODE_NAME)
        values = declare_parameters(self, PARAMETER_SPECS)
        try:
            # a plug-in controller's own parameters (its prefix), declared like the others
            plugin_specs = plugin_parameter_specs(values["controller"])
            values.update(declare_parameters(self, plugin_specs))
            self._config = ControllerConfig.from_parameters(values)
        except ValueError as error:
            raise ParameterError(str(error)) from None
        self._controller = make_controller(self._config)
        self.add_on_set_parameters_callback(
            on_parameter_change(PARAMETER_SPECS + plugin_specs, self._apply_parameters)
        )
        # Each publisher logs its matches: run_scenario.sh starts the plant once the recorder is
        # matched (pdsr_common.publisher_matches).
        self._command_publisher = self.create_publisher(
            TorqueCommand, "torque_command", STREAM_QOS, event_callbacks=match_logging(
                self.get_logger(), self.resolve_topic_name("torque_command")))
        self._state_publisher = self.create_publisher(
            ControllerState, "controller_state", STREAM_QOS, event_callbacks=match_logging(
                self.get_logger(), self.resolve_topic_name("controller_state")))
        self._diagnostics = DiagnosticsReporter(self, "controller", "pdsr")
        # Raw: the state is read and the answers are published as serialized bytes
        # (pdsr_common.cdr: the same bytes, without rclpy's message conversions).
        self.create_subscription(PlantState, "plant_state", self._on_plant_state, STREAM_QOS,
                                 raw=True)
        self.create_timer(DIAGNOSTICS_PERIOD_S, self._publish_diagnostics)

        self._monitor = StreamMonitor(self._config.gap_threshold, self._config.control_rate_hz)
        self._states = 0
        self._commands = 0
        self._resets = 0
        self._duplicates = 0  # states received again (same seq and stamp), answered again
        self._last_answer: tuple[bytes, bytes] | None = None  # serialized command, internals
        self._publish_command = self._command_publisher.publish
        self._publish_internals = self._state_publisher.publish
        self._rejected = 0
        self._saturated_in_period = 0
        self._commands_in_period = 0
        self._last_state_wall = math.nan
        self._non_finite_outputs = 0
        self._max_observer_error = 0.0  # max |s| of the observer in the report period
        self._report_time = time.monotonic()
        self._report_states = 0
        self._report_rejected = 0
        self._report_resets = 0
        self._report_non_finite = 0
        self._measured_delay = -1  # delay_compensation: the last measured loop delay
        self._compensated_delay = self._config.delay_compensation.periods
        self._answer_times = WindowStats()  # state received -> command published [s]
        self._last_stamp: tuple[int, int] | None = None  # (seq, stamp_ns) of the newest state
        self._report_stamp: tuple[int, int] | None = None
        self._bad_frames = BadFrameLog()
        self._check_state = ValueCheck(PLANT_STATE, PLANT_STATE_UNITS)
        self._state_sources = ("", -math.inf)  # plant_state's publishers, when last looked up
        self.get_logger().info(
            f"{self._config.controller} controller at {self._config.control_rate_hz:g} Hz, "
            f"output limits [{self._config.limits.torque_min:g}, "
            f"{self._config.limits.torque_max:g}] N m, "
            f"position hold {'on' if self._config.position_hold.enabled else 'off'}, "
            f"boundary layer {self._config.boundary_width:g}, "
            f"{self._config.discretization.method} discretization"
            + (f" (disturbance prediction "
               f"{'on' if self._config.discretization.disturbance_prediction else 'off'}, "
               f"filters: disturbance {self._config.discretization.disturbance_filter_hz:g} Hz, "
               f"velocity {self._config.discretization.velocity_filter_hz:g} Hz"
               f"{', sampled surface' if self._config.discretization.sampled_surface else ''})"
               if self._config.discretization.implicit else "")
            + _delay_compensation_text(self._config.delay_compensation.periods)
        )

    # -- parameters ----------------------------------------------------------------------------
    def _apply_parameters(self, changed: dict) -> None:
        """Validate and apply run-time changes (ValueError refuses the whole change)."""
        self._config = update_parameters(self._controller, self._config, changed)
        self._monitor.gap_threshold = self._config.gap_threshold
        self.get_logger().info(
            "parameters changed: " + ", ".join(f"{k}={v!r}" for k, v in sorted(changed.items()))
        )

    # -- the control loop ----------------------------------------------------------------------
    def _on_plant_state(self, data: bytes) -> None:
        try:
            state = decode(PLANT_STATE, data)
            self._check_state(state)
        except BadFrameError as error:  # changes nothing: no command, no observer step
            self._on_bad_frame(str(error))
            return
        sec, nanosec, frame_id, seq = state.sec, state.nanosec, state.frame_id, state.seq
        self._states += 1
        received = self._last_state_wall = time.monotonic()
        stamp_ns = sec * NANOSECONDS + nanosec
        self._last_stamp = (seq, stamp_ns)
        verdict = self._monitor.observe(seq, stamp_ns)
        if verdict.event is StreamEvent.RESEND and self._last_answer:
            # The same state again (a lockstep plant re-sends after a stall): answer it again
            # without stepping the observer, so a re-send cannot change the run.
            command, internals = self._last_answer
            self._publish_command(command)
            self._publish_internals(internals)
            self._duplicates += 1
            return
        self._last_answer = None
        if verdict.event is StreamEvent.GAP:
            self._controller.reset()
            self._resets += 1
            self.get_logger().warn(f"state stream interrupted ({verdict.reason}): "
                                   "controller reset")

        measurement = Measurement(
            t=stamp_ns / NANOSECONDS, theta=state.theta, theta_dot=state.theta_dot,
            alpha=state.alpha, alpha_dot=state.alpha_dot, alpha_ddot=state.alpha_ddot,
            phi=state.phi, phi_dot=state.phi_dot, applied_torque=state.applied_torque,
            applied_state_seq=state.applied_state_seq, seq=seq)
        try:
            out = self._controller.update(measurement)
        except ValueError as error:  # slope beyond the model's climb limit
            self._reject(seq, str(error))
            return
        except ArithmeticError as error:  # the law's numbers left the floats (a lost loop)
            self._controller.reset()
            self._non_finite_outputs += 1
            self._reject(seq, f"the law overflowed ({error}): controller reset")
            return
        if not math.isfinite(out.torque):
            self._controller.reset()
            self._non_finite_outputs += 1
            self._reject(seq, "non-finite command (controller reset)")
            return
        if out.measured_delay != self._measured_delay:
            self._log_delay_change(out.measured_delay, out.compensated_delay)
        observer_error = abs(out.observer_s)
        if observer_error > self._max_observer_error:
            self._max_observer_error = observer_error

        command = TORQUE_COMMAND.encode(
            sec=sec, nanosec=nanosec, frame_id=frame_id, state_seq=seq, torque=out.torque,
            torque_unsaturated=out.torque_unsaturated)
        self._publish_command(command)
        self._answer_times.add(time.monotonic() - received)
        self._commands += 1
        self._commands_in_period += 1
        if out.torque != out.torque_unsaturated:
            self._saturated_in_period += 1

        internals = CONTROLLER_STATE.encode(
            sec=sec, nanosec=nanosec, frame_id=frame_id, state_seq=seq,
            controller=self._controller.name, equilibrium=out.equilibrium,
            reference=out.reference, reference_dot=out.reference_dot,
            reference_ddot=out.reference_ddot, error=out.error, error_dot=out.error_dot,
            s1=out.s1, s2=out.s2, observer_z=out.observer_z, observer_s=out.observer_s,
            disturbance_estimate=out.disturbance_estimate, drift=out.drift,
            input_gain=out.input_gain, virtual_control=out.virtual_control,
            observer_reset=out.observer_reset, sample_period=out.sample_period,
            disturbance_prediction=out.disturbance_prediction,
            disturbance_prediction_valid=out.disturbance_prediction_valid,
            compensated_delay=out.compensated_delay, measured_delay=out.measured_delay)
        self._publish_internals(internals)
        self._last_answer = (command, internals)
        self._monitor.answered()

    def _log_delay_change(self, measured: int, compensated: int) -> None:
        """One line when the measured loop delay changes (delay_compensation.periods = -1; at
        most one a second: a loaded link makes it change often)."""
        period_ms = 1e3 / self._config.control_rate_hz
        text = (f"loop delay measured from applied_state_seq: {measured} period(s) "
                f"({measured * period_ms:g} ms beyond the next period), compensating "
                f"{compensated}")
        if compensated < measured:
            self.get_logger().warn(text + " (delay_compensation.history is the largest "
                                   "compensated)", throttle_duration_sec=LOG_THROTTLE_S)
        else:
            self.get_logger().info(text, throttle_duration_sec=LOG_THROTTLE_S)
        self._measured_delay = measured
        self._compensated_delay = compensated

    def _on_bad_frame(self, reason: str) -> None:
        now = time.monotonic()
        names, looked_up = self._state_sources
        if now - looked_up >= GRAPH_LOOKUP_MIN_S:
            self._state_sources = names, _ = publishers_of(self, "plant_state"), now
        line = self._bad_frames.record("plant_state", names, reason, now)
        if line is not None:
            self.get_logger().error(line)

    def _reject(self, seq: int, why: str) -> None:
        self._rejected += 1
        self.get_logger().warn(
            f"no command for state {seq}: {why}", throttle_duration_sec=LOG_THROTTLE_S
        )

    # -- diagnostics ---------------------------------------------------------------------------
    def _publish_diagnostics(self) -> None:
        now = time.monotonic()
        commands = self._commands_in_period
        share = self._saturated_in_period / commands if commands else 0.0
        elapsed = now - self._report_time
        rate = (self._states - self._report_states) / elapsed if elapsed > 0 else 0.0
        rejected = self._rejected - self._report_rejected
        resets = self._resets - self._report_resets
        non_finite = self._non_finite_outputs - self._report_non_finite
        observer_error = self._max_observer_error
        silence = now - self._last_state_wall  # NaN before the first state
        self._commands_in_period = 0
        self._saturated_in_period = 0
        self._max_observer_error = 0.0
        self._report_time, self._report_states = now, self._states
        self._report_rejected, self._report_resets = self._rejected, self._resets
        self._report_non_finite = self._non_finite_outputs
        stamp_period = mean_stamp_period(self._report_stamp, self._last_stamp)
        self._report_stamp = self._last_stamp
        mismatch = stamp_period_mismatch(stamp_period, self._config.control_rate_hz)
        answers = self._answer_times
        answer_mean_ms, answer_max_ms = 1e3 * answers.mean, 1e3 * answers.max
        answers.reset()
        bad_frames, bad_sources = self._bad_frames.take_period()
        if bad_frames:
            level = ERROR
            message = f"{bad_frames} bad frames ignored ({bad_sources})"
        elif rejected or non_finite:
            level = ERROR
            message = (f"{rejected} states rejected"
                       + (f", {non_finite} non-finite outputs" if non_finite else ""))
        elif self._states == 0:
            level = WARN
            message = "no plant_state received"
        elif silence > STATE_SILENCE_WARN_S:
            level = WARN
            message = f"no state for {silence:.1f} s: not commanding"
        elif mismatch is not None:
            level = WARN
            message = mismatch
        elif resets:
            level = WARN
            message = f"observer re-initialised after {resets} gap(s)"
        elif share > SATURATION_WARN_SHARE:
            level = WARN
            message = "command mostly saturated"
        elif self._compensated_delay < self._measured_delay:
            level = WARN
            message = (f"loop delay {self._measured_delay} periods, beyond "
                       "delay_compensation.history")
        else:
            level = OK
            message = "running"
        self._diagnostics.publish(level, message, (
            ("controller", self._controller.name),
            ("states", self._states),
            ("commands", self._commands),
            ("configured_rate_hz", f"{self._config.control_rate_hz:g}"),
            ("state_rate_last_period_hz", f"{rate:.1f}"),
            ("seconds_since_last_state", f"{silence:.3f}"),
            ("controller_resets", self._resets),
            ("duplicate_states", self._duplicates),
            ("rejected_states", self._rejected),
            ("rejected_states_last_period", rejected),
            ("non_finite_outputs", self._non_finite_outputs),
            ("observer_max_abs_s_last_period", f"{observer_error:.6g}"),
            ("saturated_share_last_period", f"{share:.3f}"),
            ("last_seq", self._monitor.last_seq),
            ("loop_delay_measured_periods", self._measured_delay),
            ("loop_delay_compensated_periods", max(self._compensated_delay, 0)),
            ("stamp_period_last_period_ms", f"{1e3 * stamp_period:.4f}"),
            ("answer_time_mean_ms", f"{answer_mean_ms:.4f}"),
            ("answer_time_max_ms", f"{answer_max_ms:.4f}"),
            ("bad_frames_last_period", bad_frames),
            *self._bad_frames.values(),
        ))


def _delay_compensation_text(periods: int) -> str:
    """The start line's words for ``delay_compensation.periods``."""
    if periods == 0:
        return ""
    if periods == MEASURED:
        return ", delay compensation: measured from applied_state_seq"
    return f", delay compensation: {periods} period(s)"


def main(args: list[str] | None = None) -> int:
    """Run the controller until Ctrl-C; return the exit code."""
    return run_node(TsmcNode, NODE_NAME, args)


if __name__ == "__main__":
    sys.exit(main())
