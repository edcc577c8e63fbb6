"""The driver core: what a driver does with torque commands, without ROS.

One :class:`DriverCore` per driver. The node (or a test) feeds it every received command with
its publisher and receipt time, and asks it for the torque of each step. It implements the
driver contract (docs/driver-contract.md):

- **One commander** (:class:`pdsr_driver.commander.CommanderLock`): commands of any other
  publisher are foreign: rejected and counted, they change nothing.
- **Bad commands**: a non-finite command or one with ``|u| > max_command_magnitude`` is
  rejected and counted; in realtime it also clears the held command (the safe torque is applied
  until a valid command comes), in lockstep the step it answers applies the safe torque.
  ``|u| == max_command_magnitude`` is plausible.
- **Actuator limits**: a plausible command is clamped to ``[torque_min, torque_max]``
  (counted as saturated when that changes it).
- **Watchdog** (realtime; :class:`CommandWatchdog`): the held command is stale when it was
  received more than ``command_timeout`` ago *or* the state it answers is more than
  ``max_command_age`` periods older than the current one; then the safe torque is applied.
- **Late commands** (realtime): the step from ``t_n`` is late when the held command answers a
  state older than ``n - late_allowance`` (or none is held); ``late_allowance`` [periods] is 0
  unless the setup delays every command by design (a simulated link: plant_node sets it).
- **Lockstep**: a command steps the driver only if it answers the published state ``n``;
  other commands are stale (counted).
- **Future or unknown states** (realtime): a command answering a state not published yet
  (``state_seq`` beyond the newest, or any before the first state) is stale: counted
  (``future_commands``), not applied, not held, and it does not claim the lock.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

from pdsr_driver.commander import CommanderLock
from pdsr_driver.config import DriverConfig
from pdsr_driver.timing import LockstepStepper, RealtimeSchedule, RoundTripMeter


class Reception(enum.Enum):
    """What became of a received command."""

    ACCEPTED = "accepted"  # realtime: now held; lockstep: a valid answer to state n (step)
    REJECTED = "rejected"  # implausible (non-finite or too large); lockstep: step, safe torque
    FOREIGN = "foreign"  # not from the commander
    STALE = "stale"  # lockstep: not the published state; realtime: a future/unknown state


@dataclass(frozen=True)
class HeldCommand:
    """The newest valid command: torque [N m], the seq of the state it answers, receipt [s]."""

    torque: float
    state_seq: int
    received_at: float


@dataclass(frozen=True)
class CommandWatchdog:
    """Staleness of the held command by arrival time and by the age of the state it answers."""

    command_timeout: float
    """Arrival rule: stale when received more than this long ago [s]."""
    max_command_age: int
    """State-age rule: stale when ``n - state_seq`` exceeds this [periods]."""

    def stale_reason(self, held: HeldCommand | None, n: int, now: float) -> str | None:
        """Why ``held`` must not be applied at step ``n`` and time ``now``, or None."""
        if held is None:
            return "no valid command held"
        age = now - held.received_at
        if age > self.command_timeout:
            return f"newest command {age:.3f} s old (timeout {self.command_timeout:g} s)"
        state_age = n - held.state_seq
        if state_age > self.max_command_age:
            return (f"newest command answers a state {state_age} periods old "
                    f"(max_command_age {self.max_command_age})")
        return None


class DriverCore:
    """Commands in, torques out (see the module docstring). Times are arguments [s]."""

    def __init__(self, config: DriverConfig) -> None:
        self.config = config
        self.realtime = config.mode == "realtime"
        rules = config.commands
        self.lock = CommanderLock(rules.commander, rules.command_timeout)
        self.watchdog = CommandWatchdog(rules.command_timeout, rules.max_command_age)
        self.lockstep = LockstepStepper()
        self.schedule = RealtimeSchedule(config.control_rate_hz)
        self.round_trips = RoundTripMeter()
        self.held: HeldCommand | None = None
        self.accepted_commands = 0
        self.rejected_commands = 0
        self.saturated_commands = 0
        self.late_commands = 0
        self.late_allowance = 0  # periods of loop delay that are by design, not late
        self.future_commands = 0  # realtime: commands answering a state not published yet
        self.watchdog_active = False
        self.watchdog_trips = 0
        self.trips_after_first_command = 0  # the health gate's (the start-up trip is expected)
        self.last_trip_command_age = math.nan
        self.last_trip_reason = ""
        self.stale_reason = ""  # why the held command is stale now ("" while fresh)
        self.applied_state_seq = -1  # seq answered by the torque of the last realtime step

    # -- commands ----------------------------------------------------------------------------
    def plausible(self, torque: float) -> bool:
        """False for NaN, +-inf and ``|torque| > max_command_magnitude``."""
        return abs(torque) <= self.config.commands.max_command_magnitude

    def limit(self, torque: float) -> float:
        """The actuator's own limits (counts a saturated command)."""
        limited = self.config.actuator.clamp(torque)
        if limited != torque:
            self.saturated_commands += 1
        return limited

    def actuate(self, torque: float) -> float:
        """What the actuator applies for a command: safe torque if implausible (counted), else
        the command within the limits."""
        if not self.plausible(torque):
            self.rejected_commands += 1
            torque = self.config.commands.safe_torque
        return self.limit(torque)

    def admit(self, gid: bytes | None, node: str, now: float) -> bool:
        """Whether the publisher (``gid``/``node``) may command (the lock; counts a foreign
        one). The node asks before it decodes the frame."""
        return self.lock.accepts(gid, node, now)

    def receive(self, torque: float, state_seq: int, gid: bytes | None, node: str,
                now: float, n: int, admitted: bool = False) -> Reception:
        """Judge a received command (publisher ``gid``/``node``) while the driver is at step
        ``n`` (realtime: the newest published state, -1 before the first). Lockstep:
        ACCEPTED or REJECTED mean "step now with :meth:`actuate`". ``admitted``: the
        publisher was already checked with :meth:`admit`."""
        if not admitted and not self.admit(gid, node, now):
            return Reception.FOREIGN
        if not self.realtime:
            if not self.lockstep.answers(state_seq, n):
                return Reception.STALE
            if not self.plausible(torque):
                return Reception.REJECTED  # actuate() counts it when the step applies it
            self.lock.claim(gid, node, now)
            self.accepted_commands += 1
            return Reception.ACCEPTED
        if not 0 <= state_seq <= n:  # answers a state this driver has not published
            self.future_commands += 1
            return Reception.STALE
        if not self.plausible(torque):
            self.rejected_commands += 1
            self.held = None  # the safe torque until a valid command arrives
            return Reception.REJECTED
        self.lock.claim(gid, node, now)
        self.accepted_commands += 1
        self.held = HeldCommand(torque, state_seq, now)
        self.round_trips.answered(state_seq, now)
        return Reception.ACCEPTED

    # -- realtime steps ----------------------------------------------------------------------
    def step_torque(self, n: int, now: float) -> tuple[float, str | None]:
        """Torque for the realtime step from ``t_n`` at time ``now`` and the watchdog event
        (``"tripped: <reason>"``, ``"released"`` or None); counts a late step. Sets
        :attr:`applied_state_seq`: the held command's ``state_seq``, -1 for the safe torque."""
        held = self.held
        if held is None or held.state_seq < n - self.late_allowance:
            self.late_commands += 1
        reason = self.watchdog.stale_reason(held, n, now)
        self.stale_reason = reason or ""
        if reason is not None:
            event = None
            if not self.watchdog_active:
                self.watchdog_active = True
                self.watchdog_trips += 1
                if self.accepted_commands:
                    self.trips_after_first_command += 1
                self.last_trip_command_age = (now - held.received_at if held is not None
                                              else math.inf)
                self.last_trip_reason = reason
                event = f"tripped: {reason}"
            self.applied_state_seq = -1
            return self.config.commands.safe_torque, event
        event = None
        if self.watchdog_active:
            self.watchdog_active = False
            event = "released"
        self.applied_state_seq = held.state_seq
        return self.limit(held.torque), event
