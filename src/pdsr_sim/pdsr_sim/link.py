"""Link model of the simulated plant: a radio between the controller and the robot (ROS-free).

The command answering state ``k`` (computed from the sample at ``t_k``) **arrives** at the plant
at ``t_k + state_delay + command_delay + j_k`` unless it is lost, with ``j_k`` drawn uniformly
in ``[0, jitter)``. The step over ``[t_n, t_{n+1}]`` applies the **newest** command (highest
``state_seq``) that has arrived by ``t_n``; a command older than the one already applied is
dropped when it arrives (it was overtaken). When nothing newer has arrived, the last applied
command is held under the plant's watchdog rules (``plant.command_timeout`` after its arrival,
``plant.max_command_age`` periods after the state it answers; then ``plant.safe_torque``).
Before the first command arrives the safe torque is applied. Times are compared in integer
nanoseconds with a tolerance of :data:`ARRIVAL_TOLERANCE_SHARE` of a period, so a delay of
exactly ``m`` periods makes the command of ``k`` act over ``[t_{k+m}, t_{k+m+1}]``.

Draws: ``numpy.random.default_rng(link.seed)``, two uniforms per command in the order
(loss, jitter), also when ``loss`` or ``jitter`` is 0, so one setting never changes the other's
stream; command ``k`` is lost when its loss draw is below ``loss``. One command per state in
seq order (lockstep, offline), so the stream is a function of the seed and the seq alone: the
node graph in lockstep and ``pdsr_offline`` apply the same commands when. Everything 0 (the
default) is off: the plant does not construct a link and steps as before, bit for bit.

docs/architecture.md ("Link model") states the same and the realtime form (plant_node delays
each received command in its own process).
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
from pdsr_common.parameter_schema import check_fields, from_parameters, parameter, specs_of
from pdsr_common.parameter_spec import ParameterSpec
from pdsr_driver.core import CommandWatchdog, HeldCommand
from pdsr_driver.timing import NANOSECONDS, step_stamp_ns

ARRIVAL_TOLERANCE_SHARE = 1e-3
"""A command counts as arrived by ``t_n`` when it arrives at most this share of a period after
``t_n`` (floating point of the delays; far below any physical meaning)."""
NO_COMMAND = -1
"""``applied_state_seq`` when the safe torque (or no command) was applied."""


@dataclass(frozen=True)
class LinkConfig:
    """Parameters of the link model (module docstring); all 0 = no link (default)."""

    PARAMETER_PREFIX: ClassVar[str] = "link."

    command_delay: float = parameter(
        0.0, "transport delay of each torque command from the controller to the plant",
        "s", min_value=0.0)
    state_delay: float = parameter(
        0.0, "transport delay of each state from the plant to the controller (added to the "
        "command's arrival: the state's stamp stays t_n)", "s", min_value=0.0)
    jitter: float = parameter(
        0.0, "extra delay of each command, drawn uniformly in [0, jitter)", "s",
        min_value=0.0)
    loss: float = parameter(
        0.0, "share of the commands lost on the way (never applied), in [0, 1)",
        min_value=0.0, max_value=1.0)
    seed: int = parameter(0, "seed of the loss and jitter draws (numpy default_rng)",
                          min_value=0)

    def __post_init__(self) -> None:
        check_fields(self)
        if not self.loss < 1.0:
            raise ValueError(f"parameter 'link.loss' = {self.loss!r} is outside the allowed "
                             "range [0, 1)")

    @property
    def enabled(self) -> bool:
        """True when any delay, jitter or loss is set (the seed alone changes nothing)."""
        return bool(self.command_delay or self.state_delay or self.jitter or self.loss)

    def refuse(self, where: str) -> None:
        """ValueError naming the first link parameter that is set, for a ``where`` (e.g. the
        batch loop) that has no link model; nothing when the link is off."""
        for name in ("command_delay", "state_delay", "jitter", "loss"):
            value = getattr(self, name)
            if value:
                raise ValueError(f"parameter 'link.{name}' = {value!r} is not supported by "
                                 f"{where} (it has no link model): set link.* to 0 there or "
                                 "run pdsr_offline without --batch/--sweep")

    @property
    def fixed_delay(self) -> float:
        """``state_delay + command_delay`` [s]: the loop delay without jitter."""
        return self.state_delay + self.command_delay

    def designed_delay_periods(self, control_rate_hz: float) -> int:
        """Periods by which the link makes every command act later than the next one, at most:
        ``floor((state_delay + command_delay + jitter) rate) + 1`` when any delay is set (a
        command delayed by ``D`` acts from the first tick after ``t_k + D`` plus its transport),
        else 0. A realtime plant does not count these as late steps."""
        delay = self.fixed_delay + self.jitter
        return math.floor(delay * control_rate_hz) + 1 if delay > 0.0 else 0

    @classmethod
    def from_parameters(cls, values: Mapping[str, Any]) -> LinkConfig:
        """Build from a flat parameter mapping (missing keys take the defaults)."""
        return from_parameters(cls, values)


LINK_PARAMETER_SPECS: tuple[ParameterSpec, ...] = specs_of(LinkConfig)


@dataclass(frozen=True)
class InFlight:
    """A command on its way: the state it answers, its torque [N m] (already judged by the
    plant's actuator), its arrival [ns]; ``valid`` False: an implausible command, which acts as
    the safe torque (``torque``) and reports no command."""

    state_seq: int
    torque: float
    arrival_ns: int
    valid: bool = True


class LinkDraws:
    """The per-command draws of :class:`LinkConfig` (two uniforms per command, fixed order)."""

    def __init__(self, config: LinkConfig) -> None:
        self.config = config
        self._rng = np.random.default_rng(config.seed)

    def draw(self) -> tuple[bool, float]:
        """(lost, total delay [s]) of the next command."""
        config = self.config
        loss_draw, jitter_draw = self._rng.random(2)
        return bool(loss_draw < config.loss), config.fixed_delay + config.jitter * jitter_draw


def delay_ns(seconds: float) -> int:
    """A delay [s] in integer nanoseconds (rounded)."""
    return round(seconds * NANOSECONDS)


class CommandLink:
    """Commands in, the command acting over each period out (module docstring).

    :meth:`send` once per answered state (in seq order), :meth:`select` once per step. Times
    are the plant's sample times ``t_n`` from ``stamp_ns(n)`` (integer ns).
    """

    def __init__(self, config: LinkConfig, control_rate_hz: float,
                 watchdog: CommandWatchdog) -> None:
        self.config = config
        self.rate = control_rate_hz
        self.watchdog = watchdog
        self.tolerance_ns = max(1, round(ARRIVAL_TOLERANCE_SHARE * NANOSECONDS
                                         / control_rate_hz))
        self._draws = LinkDraws(config)
        self._in_flight: list[InFlight] = []
        self.held: InFlight | None = None
        self.lost_commands = 0
        self.overtaken_commands = 0
        self.safe_steps = 0
        self.watchdog_trips = 0
        self._safe = False

    def stamp_ns(self, n: int) -> int:
        """``t_n`` [ns]: the plant's stamp of step ``n``."""
        return step_stamp_ns(n, self.rate)

    def send(self, state_seq: int, torque: float, valid: bool = True) -> None:
        """The command answering state ``state_seq`` (sent at ``t_state_seq``) enters the
        link: drawn lost, or in flight until its arrival. ``torque`` is what the actuator
        would apply for it; ``valid`` False for an implausible command (``torque`` is then the
        safe torque)."""
        lost, delay = self._draws.draw()
        if lost:
            self.lost_commands += 1
            return
        self._in_flight.append(InFlight(state_seq, torque,
                                        self.stamp_ns(state_seq) + delay_ns(delay), valid))

    def select(self, n: int) -> tuple[float, int] | None:
        """The (torque, applied_state_seq) acting over ``[t_n, t_{n+1}]``, or None for the safe
        torque (nothing arrived yet, or the held command is stale). An implausible command
        that arrived acts as ``(its safe torque, -1)``."""
        now_ns = self.stamp_ns(n)
        due = now_ns + self.tolerance_ns
        arrived = [c for c in self._in_flight if c.arrival_ns <= due]
        if arrived:
            self._in_flight = [c for c in self._in_flight if c.arrival_ns > due]
            newest = max(arrived, key=lambda c: c.state_seq)
            self.overtaken_commands += len(arrived) - 1
            if self.held is None or newest.state_seq > self.held.state_seq:
                self.held = newest
            else:
                self.overtaken_commands += 1
        held = self.held
        if held is None or self.watchdog.stale_reason(
                HeldCommand(held.torque, held.state_seq, held.arrival_ns / NANOSECONDS), n,
                now_ns / NANOSECONDS) is not None:
            self.safe_steps += 1
            if held is not None and not self._safe:
                self.watchdog_trips += 1
            self._safe = held is not None
            return None
        self._safe = False
        return held.torque, (held.state_seq if held.valid else NO_COMMAND)


class DelayLine:
    """The realtime form of the link (plant_node in ``mode: realtime``): each received message
    is lost or held until its receipt time plus its drawn delay (``state_delay +
    command_delay + jitter``: the state's delay is folded into the command's), then handed on;
    one whose ``key`` (the state it answers) is not above that of a message already handed on
    was overtaken and is dropped. Times: the caller's monotonic clock [s]."""

    def __init__(self, config: LinkConfig) -> None:
        self.config = config
        self._draws = LinkDraws(config)
        self._queue: list[tuple[float, int, int, Any]] = []
        self._count = 0
        self._newest_key: int | None = None
        self.lost_messages = 0
        self.overtaken_messages = 0

    def receive(self, key: int, payload: Any, now: float) -> None:
        """A message answering state ``key`` received at ``now`` [s]."""
        lost, delay = self._draws.draw()
        if lost:
            self.lost_messages += 1
            return
        self._count += 1
        heapq.heappush(self._queue, (now + delay, self._count, key, payload))

    def due(self, now: float) -> list[Any]:
        """The payloads whose time has come by ``now`` [s], in arrival order."""
        released = []
        queue = self._queue
        while queue and queue[0][0] <= now:
            _release, _count, key, payload = heapq.heappop(queue)
            if self._newest_key is not None and key <= self._newest_key:
                self.overtaken_messages += 1
                continue
            self._newest_key = key
            released.append(payload)
        return released

    @property
    def in_flight(self) -> int:
        """Messages still held."""
        return len(self._queue)
