"""DriverNode: the rclpy base of a PDSR driver (real robot or simulator).

A driver subclasses :class:`DriverNode` and writes two methods:

- ``read_state(n)``: the sensors at sample ``n`` (an object with ``theta``, ``theta_dot``,
  ``alpha``, ``alpha_dot``, ``alpha_ddot``, ``phi``, ``phi_dot``, ``x``), or None when the
  sample is not ready yet (lockstep only: the state is published once it is);
- ``apply_torque(torque, n)``: apply ``torque`` [N m] over the period that starts at sample
  ``n`` (a motor holds it until the next call; the simulator integrates ``[t_n, t_{n+1}]``).

The base does the rest, exactly as docs/driver-contract.md states: parameters
(:data:`pdsr_driver.config.DRIVER_PARAMETER_SPECS`, plus the subclass's), ``plant_state``
with ``seq = n``, stamp ``n Ts`` (the scheduled sample time), ``applied_torque`` and
``applied_state_seq``;
``torque_command`` with the publisher GID of every command (the one-commander lock, checked
before a frame is decoded; a frame that does not decode is a counted bad frame that changes
nothing: :meth:`DriverNode.bad_frame`), the rejection of bad commands, the actuator limits
and, in realtime, the watchdog, late counting, catch-up and round trips
(:class:`pdsr_driver.core.DriverCore`); the lockstep start and re-send
rules; ``/diagnostics`` once a second. Optional hooks: :meth:`ready_to_start`,
:meth:`request_prerequisites`, :meth:`after_state`, :meth:`finished`,
:meth:`on_realtime_start`, :meth:`summary`, and for a simulated link :meth:`applied_command`,
:meth:`intercept_command` (with :meth:`deliver_command`) and :meth:`before_realtime_step`.
Relative topic names, ``STREAM_QOS``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from typing import Any, Protocol

from pdsr_common.cdr import PLANT_STATE, TORQUE_COMMAND
from pdsr_common.diagnostics import ERROR, OK, WARN, DiagnosticsReporter
from pdsr_common.frame_guard import BadFrameError, BadFrameLog
from pdsr_common.loop_statistics import LEVEL_ERROR as LOOP_ERROR
from pdsr_common.loop_statistics import LoopMonitor, LoopThresholds, loop_problems
from pdsr_common.node_main import EXIT_FAILURE, EXIT_OK, run_node
from pdsr_common.parameter_spec import ParameterSpec
from pdsr_common.qos import STREAM_QOS
from pdsr_common.raw_messages import decode, publishers_of
from pdsr_common.rclpy_compat import Take, checked_gid_taker
from pdsr_common.ros_parameters import ParameterError, declare_parameters
from pdsr_common.spinning import spin_until_shutdown
from rclpy.duration import Duration
from rclpy.node import Node

from pdsr_driver.config import DRIVER_PARAMETER_SPECS, SUMMARY_PATH_SPEC, DriverConfig
from pdsr_driver.core import DriverCore, Reception
from pdsr_driver.run_summary import RunSummary, write_summary
from pdsr_driver.start_wait import StartWaitReporter, missing_for_start
from pdsr_driver.timing import NANOSECONDS, step_stamp_ns
from pdsr_msgs.msg import PlantState, TorqueCommand

STARTUP_POLL_PERIOD_S = 0.05
"""Lockstep: wall-clock period of the start-up / re-send checks [s]."""
DIAGNOSTICS_PERIOD_S = 1.0
"""Wall-clock period of the /diagnostics report (and of the graph check of the commander) [s]."""
UNKNOWN_NODE_NAME = "_NODE_NAME_UNKNOWN_"
"""What the graph reports as the node of an endpoint whose node info is not discovered yet."""
GRAPH_REFRESH_MIN_S = 0.1
"""Least wall time between two graph look-ups triggered by commands of unknown publishers [s]."""
DELIVERY_TIMEOUT_S = 5.0
"""How long a finished driver waits for subscribers to acknowledge its last samples [s]."""
RATE_WARN_SHARE = 0.9
"""Realtime: a step rate below this share of control_rate_hz (last second) is a WARN."""
LATE_WARN_SHARE = 0.1
"""Realtime: more than this share of late steps (last second) is a WARN."""


class Sensors(Protocol):
    """What ``read_state`` returns (SI units, docs/driver-contract.md)."""

    theta: float
    theta_dot: float
    alpha: float
    alpha_dot: float
    alpha_ddot: float
    phi: float
    phi_dot: float
    x: float


def node_fqn(namespace: str, name: str) -> str:
    """Fully qualified node name from the graph's namespace and name."""
    return f"{namespace.rstrip('/')}/{name}"


def merge_specs(*groups: Sequence[ParameterSpec]) -> tuple[ParameterSpec, ...]:
    """The specs of all groups, each name once (the first group naming it wins)."""
    seen: set[str] = set()
    merged = []
    for group in groups:
        for spec in group:
            if spec.name not in seen:
                seen.add(spec.name)
                merged.append(spec)
    return tuple(merged)


class DriverNode(Node):
    """Base of a driver node (see the module docstring)."""

    def __init__(self, node_name: str,
                 parameter_specs: Sequence[ParameterSpec] = DRIVER_PARAMETER_SPECS,
                 status_name: str = "driver", hardware_id: str = "pdsr_driver") -> None:
        super().__init__(node_name)
        specs = merge_specs(parameter_specs, DRIVER_PARAMETER_SPECS)
        self.parameter_values = declare_parameters(self, specs)
        try:
            self.driver_config = DriverConfig.from_parameters(self.parameter_values)
        except ValueError as error:
            raise ParameterError(str(error)) from None
        config = self.driver_config
        values = self.parameter_values
        try:
            self._loop_thresholds = LoopThresholds(
                values["plant.loop.period_warn"], values["plant.loop.period_error"],
                values["plant.loop.execution_warn"], values["plant.loop.execution_error"])
        except ValueError as error:
            raise ParameterError(f"parameters 'plant.loop.*': {error}") from None
        self._loop = LoopMonitor(config.period)
        self.core = DriverCore(config)
        self.realtime = self.core.realtime
        self.rate = config.control_rate_hz
        self.period = config.period
        self.exit_code: int | None = None
        self.n = 0
        self.applied_torque = 0.0
        self.applied_state_seq = -1  # seq answered by applied_torque (-1: safe torque / none)
        self.command_seq = -1  # seq answered by the torque apply_torque is given (-1: safe)
        self.started = False
        self.states_sent = 0  # plant_state publishes (re-sends included)
        # Given by the wait-set loop of a container (attach_serve_pending): handles what is
        # queued for the other nodes of the process. Realtime: called right after each state
        # is published, so that a controller in the process answers it before the driver's
        # other publishes and before a catch-up step.
        self.serve_pending: Callable[[], None] | None = None

        self._state_pub = self.create_publisher(PlantState, "plant_state", STREAM_QOS)
        self._diagnostics = DiagnosticsReporter(self, status_name, hardware_id)
        # Raw: the commands are read with pdsr_common.cdr (no rclpy message conversion).
        self._command_sub = self.create_subscription(TorqueCommand, "torque_command",
                                                     self._on_command, STREAM_QOS, raw=True)
        # The publisher GID of every command, through rcl (self-checked here, once).
        self._command_take, problem = checked_gid_taker(self, self._command_sub)
        self.publisher_identity = self._command_take is not None
        commander = config.commands.commander
        if problem is not None and commander:
            # A named commander is a rule that cannot hold without publisher identities.
            raise ParameterError(f"parameter 'plant.commander' = {commander!r} needs "
                                 f"publisher GIDs, which are not available here ({problem})")
        if problem is not None:
            self.get_logger().warn(f"publisher GIDs are not available ({problem}): the "
                                   "one-commander rule cannot tell commanders apart")
        self.state_stamp = (0, 0)  # (sec, nanosec) of the last published state
        self._names: dict[bytes, str] = {}  # publisher GID -> node name, from the graph
        self._discovering: set[bytes] = set()  # GIDs listed in the graph without a node name
        self._graph_checked = -math.inf
        self._start_wait = StartWaitReporter()
        self._rejection_logged = False
        self._foreign_logged: set[str] = set()
        # /diagnostics: counters at the previous report
        self._report_time = time.monotonic()
        self._report_n = 0
        self._report_late = 0
        self._report_rejected = 0
        self._report_foreign = 0
        self.bad_frames = BadFrameLog()  # frames that did not decode / held unusable values
        self._topic_publishers: dict[str, tuple[str, float]] = {}

        if self.realtime:
            self.create_timer(self.period, self._realtime_tick)
        else:
            self.create_timer(STARTUP_POLL_PERIOD_S, self._lockstep_poll)
        self.create_timer(DIAGNOSTICS_PERIOD_S, self._publish_diagnostics)

    # -- the spin loop's Protocols (pdsr_common.rclpy_compat) ---------------------------------
    def custom_take(self, subscription: Any) -> Take | None:
        """The GID take for the command subscription (CustomTakes)."""
        return self._command_take if subscription is self._command_sub else None

    def attach_serve_pending(self, serve: Callable[[], None] | None) -> None:
        """ServesPending: what the container's loop gives (see ``serve_pending``)."""
        self.serve_pending = serve

    # -- what a driver writes ----------------------------------------------------------------
    def read_state(self, n: int) -> Sensors | None:
        """The sensors at sample ``n`` (None: not ready yet, lockstep)."""
        raise NotImplementedError

    def apply_torque(self, torque: float, n: int) -> None:
        """Apply ``torque`` [N m] (plausible, limited) over the period starting at sample n."""
        raise NotImplementedError

    # -- optional hooks ----------------------------------------------------------------------
    def ready_to_start(self) -> bool:
        """Extra start condition of the driver (the base checks subscribers and, in lockstep,
        a torque_command publisher)."""
        return True

    def waiting_for(self) -> list[str]:
        """What the driver's own start condition still waits for, in words (empty: ready);
        logged every few seconds while the start waits. Default: :meth:`ready_to_start`."""
        return [] if self.ready_to_start() else ["the driver's own start condition"]

    def request_prerequisites(self) -> None:
        """Lockstep: ask again for what ``read_state(n)`` waits for (at start, after each step,
        and on a re-send without a published state)."""

    def after_state(self, n: int, sample: Sensors) -> None:
        """Called after each published state (e.g. extra topics)."""

    def on_realtime_start(self) -> None:
        """Called once when the realtime schedule starts (before state 0 is read)."""

    def finished(self, n: int) -> bool:
        """True when the state ``n`` just published is the last one (a simulator's horizon)."""
        return False

    def summary(self) -> str:
        """Text of the final log line (after ``... steps``)."""
        return ""

    def applied_command(self) -> tuple[float, int] | None:
        """(torque [N m], state_seq) that really acted over the period just stepped, when the
        driver knows better than the base (a simulator's link model); None: the torque given
        to ``apply_torque`` and :attr:`command_seq`."""
        return None

    def intercept_command(self, data: bytes, info: dict[str, Any]) -> bool:
        """True when the driver takes a received command itself (a simulated radio that
        delays it) and hands it on later with :meth:`deliver_command`; False: handle it now."""
        return False

    def before_realtime_step(self, now: float) -> None:
        """Realtime: called before each step's torque is chosen (``now``: monotonic [s])."""

    # -- helpers -----------------------------------------------------------------------------
    def fail(self, message: str) -> None:
        """Log an error and stop the node with exit code 1."""
        self.get_logger().error(message)
        self.exit_code = EXIT_FAILURE

    def wait_for_delivery(self, timeout_s: float = DELIVERY_TIMEOUT_S) -> bool:
        """Block until every reliable subscriber acknowledged the published states."""
        return self._state_pub.wait_for_all_acked(Duration(seconds=timeout_s))

    def timing_summary(self) -> str:
        """Realtime: achieved rate, late commands, round trips, skipped periods."""
        core = self.core
        late_share = core.late_commands / max(self.n, 1)
        meter = core.round_trips
        return (f"achieved rate: {self.achieved_rate_hz():.1f} Hz, late commands: "
                f"{core.late_commands} ({100 * late_share:.2f} %), command round trip "
                f"p50/p99/max: {meter.quantile_ms(0.5):.3f}/{meter.quantile_ms(0.99):.3f}/"
                f"{meter.quantile_ms(1.0):.3f} ms ({len(meter.round_trips)} answered), "
                f"skipped periods: {core.schedule.skipped_periods}")

    def run_summary(self) -> RunSummary:
        """Realtime: the run's timing so far (what :meth:`timing_summary` logs)."""
        core = self.core
        meter = core.round_trips
        return RunSummary(
            steps=self.n, control_rate_hz=self.rate, achieved_rate_hz=self.achieved_rate_hz(),
            late_commands=core.late_commands, watchdog_trips=core.watchdog_trips,
            watchdog_trips_after_first_command=core.trips_after_first_command,
            skipped_periods=core.schedule.skipped_periods, answered=len(meter.round_trips),
            round_trip_p50_ms=meter.quantile_ms(0.5), round_trip_p99_ms=meter.quantile_ms(0.99),
            round_trip_max_ms=meter.quantile_ms(1.0), states_published=self.states_sent)

    def achieved_rate_hz(self) -> float:
        """Realtime steps per wall-clock second since the start (NaN before / in lockstep)."""
        return self.core.schedule.achieved_rate_hz(time.monotonic(), self.n)

    def _finish(self) -> None:
        core = self.core
        timing = f", {self.timing_summary()}" if self.realtime else ""
        self.get_logger().info(
            f"{self.summary()}after {self.n} steps (rejected commands: "
            f"{core.rejected_commands}, saturated: {core.saturated_commands}, foreign commands: "
            f"{core.lock.foreign_commands}, watchdog trips: {core.watchdog_trips}{timing})")
        summary_path = str(self.parameter_values.get(SUMMARY_PATH_SPEC.name, ""))
        if self.realtime and summary_path:
            try:
                write_summary(self.run_summary(), summary_path)
            except OSError as error:
                self.get_logger().error(f"plant.summary_path: cannot write {summary_path}: "
                                        f"{error}")
        self.exit_code = EXIT_OK

    def _ready(self) -> bool:
        missing = missing_for_start(
            self._state_pub.get_subscription_count(), self.driver_config.min_subscribers,
            0 if self.realtime else self.count_publishers(self._command_sub.topic_name),
            needs_command_publisher=not self.realtime, driver_missing=self.waiting_for())
        line = self._start_wait.line(time.monotonic(), missing)
        if line is not None:
            self.get_logger().warn(line)
        return not missing

    def _publish_state(self, sample: Sensors, serve: Callable[[], None] | None = None) -> None:
        # Published as serialized bytes (pdsr_common.cdr: the bytes rclpy would send, without
        # its conversion of a Python message, most of a publish's cost).
        sec, nanosec = self.state_stamp = divmod(step_stamp_ns(self.n, self.rate), NANOSECONDS)
        self._state_pub.publish(PLANT_STATE.encode(
            sec=sec, nanosec=nanosec, frame_id="", seq=self.n, theta=sample.theta,
            theta_dot=sample.theta_dot, alpha=sample.alpha, alpha_dot=sample.alpha_dot,
            alpha_ddot=sample.alpha_ddot, phi=sample.phi, phi_dot=sample.phi_dot, x=sample.x,
            applied_torque=self.applied_torque, applied_state_seq=self.applied_state_seq))
        self.states_sent += 1
        if serve is not None:
            serve()
        self.after_state(self.n, sample)

    def _step(self, torque: float, state_seq: int) -> None:
        self.command_seq = state_seq
        self.apply_torque(torque, self.n)
        applied = self.applied_command()
        self.applied_torque, self.applied_state_seq = (
            (torque, state_seq) if applied is None else applied)
        self.n += 1

    # -- commander identity --------------------------------------------------------------------
    def _refresh_graph(self, now: float) -> list[bytes]:
        self._graph_checked = now
        infos = self.get_publishers_info_by_topic(self._command_sub.topic_name)
        gids = []
        for info in infos:
            gid = bytes(info.endpoint_gid)
            gids.append(gid)
            if info.node_name != UNKNOWN_NODE_NAME:  # node info not discovered yet
                self._names[gid] = node_fqn(info.node_namespace, info.node_name)
            else:
                self._discovering.add(gid)
        self.core.lock.seen(gids, now)  # first sightings (the same-name takeover rule)
        return gids

    def bad_frame(self, topic: str, reason: str, publisher: str | None = None) -> None:
        """Count and log (throttled) a received frame of ``topic`` that does not decode or
        holds unusable values; it changes nothing else. ``publisher``: its node, if known
        (else the topic's publishers from the graph)."""
        now = time.monotonic()
        if not publisher:
            publisher, looked_up = self._topic_publishers.get(topic, ("", -math.inf))
            if now - looked_up >= GRAPH_REFRESH_MIN_S:
                publisher = publishers_of(self, topic)
                self._topic_publishers[topic] = (publisher, now)
        line = self.bad_frames.record(topic, publisher, reason, now)
        if line is not None:
            self.get_logger().error(line)

    def _publisher_name(self, gid: bytes | None, now: float) -> str:
        if gid is None:
            return ""
        name = self._names.get(gid)
        if name is None and now - self._graph_checked >= GRAPH_REFRESH_MIN_S:
            self._refresh_graph(now)
            name = self._names.get(gid)
        return name or ""

    # -- commands ----------------------------------------------------------------------------
    def _on_command(self, data: bytes, info: dict[str, Any]) -> None:
        if not self.intercept_command(data, info):
            self.deliver_command(data, info)

    def deliver_command(self, data: bytes, info: dict[str, Any]) -> None:
        """Handle a received ``torque_command`` (serialized ``data``, message ``info``)."""
        if self.exit_code is not None:
            return
        now = time.monotonic()
        gid = info.get("publisher_gid")
        node = self._publisher_name(gid, now)
        core = self.core
        before = core.lock.commander
        # The publisher first: a foreign frame is rejected before its bytes are read.
        admitted = core.admit(gid, node, now)
        if admitted:
            try:
                command = decode(TORQUE_COMMAND, data)
            except BadFrameError as error:  # changes nothing: no command, held one kept
                locked = core.lock.commander
                commander = locked.node if locked is not None and locked.gid == gid else ""
                self.bad_frame(self._command_sub.topic_name, str(error), node or commander)
                return
            state_seq, torque = command.state_seq, command.torque
            reception = core.receive(torque, state_seq, gid, node, now, self.newest_state,
                                     admitted=True)
        else:
            reception = Reception.FOREIGN
        if reception is Reception.FOREIGN:
            name = node or "(unknown node)"
            if name not in self._foreign_logged:
                self._foreign_logged.add(name)
                locked = core.lock.commander
                self.get_logger().error(
                    f"torque commands of a second commander {name} rejected (commander: "
                    f"{locked.node if locked is not None and locked.node else 'unnamed'}; "
                    "logged once per node)")
            return
        if core.lock.commander is not before and core.lock.commander is not None:
            self.get_logger().info(f"torque commands locked to {node or 'an unnamed publisher'}")
        if reception is Reception.STALE:
            return
        if reception is Reception.REJECTED and not self._rejection_logged:
            self.get_logger().warn(f"implausible torque command {torque!r} for seq "
                                   f"{state_seq} rejected (safe torque applied; logged once)")
            self._rejection_logged = True
        if self.realtime:
            if reception is Reception.ACCEPTED and core.accepted_commands == 1:
                self.get_logger().info(
                    f"first torque command received (answers state seq {state_seq})")
            return
        # Lockstep: the answer to state n (valid or not): step with what the actuator applies.
        self._step(core.actuate(torque), state_seq if core.plausible(torque) else -1)
        core.lockstep.stepped(time.monotonic())
        # The state first (the controller's answer is the critical path).
        self._try_publish_state()
        self.request_prerequisites()

    @property
    def newest_state(self) -> int:
        """The seq of the newest published state (-1 before the first)."""
        return self.n if self.states_sent else -1

    # -- lockstep ----------------------------------------------------------------------------
    def try_publish_state(self) -> None:
        """Lockstep: publish state n if it is not published yet and ready (call it when a
        prerequisite of ``read_state`` arrives)."""
        if self.started and not self.core.lockstep.state_published and self.exit_code is None:
            self._try_publish_state()

    def _try_publish_state(self) -> None:
        sample = self.read_state(self.n)
        if sample is None:
            return
        self._publish_state(sample)
        self.core.lockstep.published(time.monotonic())
        if self.finished(self.n):
            self._finish()

    def _lockstep_poll(self) -> None:
        if self.exit_code is not None:
            return
        now = time.monotonic()
        stepper = self.core.lockstep
        if not self.started:
            if not self._ready():
                return
            self.started = True
            stepper.start(now)
            self.get_logger().info("subscribers and controller present: starting at t = 0")
            self.request_prerequisites()
            self._try_publish_state()
            return
        action = stepper.poll(now)
        if action == "state":
            self.get_logger().warn(f"no torque_command for seq {self.n} within "
                                   f"{stepper.resend_period_s:g} s: re-publishing the state",
                                   throttle_duration_sec=10.0)
            sample = self.read_state(self.n)
            if sample is not None:
                self._publish_state(sample)
        elif action == "prerequisite":
            self.get_logger().warn(f"state {self.n} not ready within "
                                   f"{stepper.resend_period_s:g} s: asking again",
                                   throttle_duration_sec=10.0)
            self.request_prerequisites()

    # -- realtime ----------------------------------------------------------------------------
    def _realtime_tick(self) -> None:
        start = time.monotonic()
        self._realtime_steps(start)
        if self.started:  # the loop's periodicity and execution time (/diagnostics)
            self._loop.tick(start, time.monotonic())

    def _realtime_steps(self, now: float) -> None:
        if self.exit_code is not None:
            return
        core = self.core
        if not self.started:
            if not self._ready():
                return
            self.started = True
            core.schedule.start(now)
            self.on_realtime_start()
            self.get_logger().info("subscribers present: starting at t = 0")
            self._publish_realtime_state(now)
            return
        for _ in range(core.schedule.due(now, self.n)):
            self.before_realtime_step(time.monotonic())
            torque, event = core.step_torque(self.n, time.monotonic())
            if event == "released":
                self.get_logger().info("torque commands are back: watchdog released")
            elif event is not None:
                rules = self.driver_config.commands
                self.get_logger().warn(
                    f"no valid torque command within {rules.command_timeout:g} s "
                    f"(newest {core.last_trip_command_age:.3f} s old): {core.last_trip_reason}; "
                    f"applying the safe torque {rules.safe_torque:g} N m")
            self._step(torque, core.applied_state_seq)
            self._publish_realtime_state(time.monotonic())
            if self.exit_code is not None:
                return

    def _publish_realtime_state(self, now: float) -> None:
        self.core.round_trips.sent(self.n, now)
        sample = self.read_state(self.n)
        self._publish_state(sample, self.serve_pending)
        if self.finished(self.n):
            self._finish()

    # -- diagnostics -------------------------------------------------------------------------
    def diagnostic_values(self) -> list[tuple[str, Any]]:
        """Extra key/values of the driver's status (a subclass adds its own)."""
        return []

    def _publish_diagnostics(self) -> None:
        now = time.monotonic()
        core = self.core
        config = self.driver_config
        gids = self._refresh_graph(now)
        locked = core.lock.commander
        # Release only a commander the graph has listed before (not one whose endpoint is
        # still being discovered when its first command arrives).
        if (locked is not None and (locked.gid in self._names or locked.gid in self._discovering)
                and core.lock.graph(gids)):
            self.get_logger().info("the commander left the graph: the next valid commander "
                                   "takes the lock")
            self._foreign_logged.clear()
        elapsed = now - self._report_time
        steps = self.n - self._report_n
        rate = steps / elapsed if elapsed > 0 else 0.0
        late = core.late_commands - self._report_late
        rejected_now = core.rejected_commands - self._report_rejected
        foreign_now = core.lock.foreign_commands - self._report_foreign
        self._report_time, self._report_n = now, self.n
        self._report_late, self._report_rejected = core.late_commands, core.rejected_commands
        self._report_foreign = core.lock.foreign_commands
        bad_frames, bad_sources = self.bad_frames.take_period()
        running = self.started and self.exit_code is None
        problems = []
        level = OK
        if bad_frames:
            level = ERROR
            problems.append(f"{bad_frames} bad frames ignored ({bad_sources})")
        if running and core.watchdog_active:
            level = ERROR
            problems.append("watchdog: safe torque applied")
        if foreign_now:
            level = ERROR
            names = ", ".join(sorted(core.lock.foreign_nodes))
            problems.append(f"{foreign_now} commands of a second commander rejected ({names})")
        if rejected_now:
            problems.append(f"{rejected_now} implausible commands rejected")
        if running and self.realtime and rate < RATE_WARN_SHARE * config.control_rate_hz:
            problems.append(f"rate {rate:.0f} Hz below {config.control_rate_hz:g} Hz")
        if running and self.realtime and steps and late > LATE_WARN_SHARE * steps:
            problems.append(f"{late} of {steps} steps late")
        loop = self._loop.report()
        if running and self.realtime:
            loop_level, loop_messages = loop_problems(loop, self.period, self._loop_thresholds)
            problems += loop_messages
            if loop_level == LOOP_ERROR:
                level = ERROR
        if problems and level == OK:
            level = WARN
        locked = core.lock.commander
        message = ("; ".join(problems) if problems else
                   "running" if running else
                   "waiting to start" if not self.started else "finished")
        self._diagnostics.publish(level, message, (
            ("mode", config.mode), ("seq", self.n), ("t", f"{self.n * self.period:.6f}"),
            ("configured_rate_hz", f"{config.control_rate_hz:g}"),
            ("achieved_rate_hz", f"{self.achieved_rate_hz():.1f}"),
            ("rate_last_period_hz", f"{rate:.1f}"),
            ("late_commands", core.late_commands), ("late_commands_last_period", late),
            ("rejected_commands", core.rejected_commands),
            ("rejected_commands_last_period", rejected_now),
            ("saturated_commands", core.saturated_commands),
            ("stale_commands", core.lockstep.stale_commands),
            ("watchdog_active", core.watchdog_active), ("watchdog_trips", core.watchdog_trips),
            ("last_trip_command_age_s", f"{core.last_trip_command_age:.4f}"),
            ("last_trip_reason", core.last_trip_reason),
            ("stale_reason", core.stale_reason),
            ("command_timeout_s", f"{config.commands.command_timeout:g}"),
            ("max_command_age_periods", config.commands.max_command_age),
            ("commander", (locked.node or "(unnamed)") if locked is not None else ""),
            ("commander_pinned", config.commands.commander),
            ("publisher_identity", self.publisher_identity),
            ("foreign_commands", core.lock.foreign_commands),
            ("foreign_commands_last_period", foreign_now),
            ("foreign_nodes", ", ".join(sorted(core.lock.foreign_nodes))),
            ("loop_period_mean_ms", f"{1e3 * loop.period_mean:.4f}"),
            ("loop_period_max_deviation_ms", f"{1e3 * loop.period_max_deviation:.4f}"),
            ("step_execution_mean_ms", f"{1e3 * loop.execution_mean:.4f}"),
            ("step_execution_max_ms", f"{1e3 * loop.execution_max:.4f}"),
            ("overruns_last_period", loop.overruns), ("overruns", loop.overruns_total),
            ("future_commands", core.future_commands),
            ("bad_frames_last_period", bad_frames), *self.bad_frames.values(),
            *self.diagnostic_values(),
        ))


def _spin(node: DriverNode) -> int | None:
    """Spin until the driver is done, an error or Ctrl-C; its exit code, if it finished."""
    spin_until_shutdown(node, done=lambda: node.exit_code is not None)
    if node.exit_code is not None and not node.wait_for_delivery():
        node.get_logger().warn("some subscribers did not acknowledge the last samples")
    return node.exit_code


def run(make_node: Callable[[], DriverNode], node_name: str,
        args: list[str] | None = None) -> int:
    """main() of a driver (pdsr_common.node_main.run_node's exit codes: 0 done or interrupted,
    1 failure, 2 refused parameter)."""
    return run_node(make_node, node_name, args, spin=_spin)
