"""The driver core with a fake clock: watchdog (both rules), rejection, limits, late steps,
catch-up, skipped periods, round trips and the lockstep stepper. No ROS, no wall clock.

Default numbers unless a test says otherwise: 1 kHz (Ts = 1 ms), command_timeout 0.1 s,
max_command_age 125 periods, actuator [-1, 1.5] N m, safe torque 0, bound 1e6 N m.
"""

from __future__ import annotations

import math

import pytest
from pdsr_driver.config import ActuatorLimits, CommandRules, DriverConfig
from pdsr_driver.core import CommandWatchdog, DriverCore, HeldCommand, Reception
from pdsr_driver.timing import (
    LockstepStepper,
    RealtimeSchedule,
    RoundTripMeter,
    stamp_step,
    step_stamp_ns,
)

GID_A = bytes(range(16))
GID_B = bytes(range(1, 17))
NODE_A = "/tsmc_node"


def realtime_core(**rules) -> DriverCore:
    """A realtime core with the command rules ``rules`` (the rest default)."""
    return DriverCore(DriverConfig(mode="realtime", commands=CommandRules(**rules)))


def send(core: DriverCore, torque: float, state_seq: int, now: float, n: int | None = None,
         gid: bytes = GID_A, node: str = NODE_A) -> Reception:
    return core.receive(torque, state_seq, gid, node, now, state_seq if n is None else n)


# -- watchdog ---------------------------------------------------------------------------------
def test_watchdog_arrival_rule_boundary():
    dog = CommandWatchdog(command_timeout=0.1, max_command_age=1000)
    held = HeldCommand(0.5, state_seq=10, received_at=0.0)
    assert dog.stale_reason(held, 10, 0.1) is None  # exactly the timeout: still fresh
    assert dog.stale_reason(held, 10, 0.1 + 1e-9) is not None  # just past it: stale
    assert dog.stale_reason(held, 10, 0.15) is not None  # 1.5 x timeout (2 x would pass)


def test_watchdog_state_age_rule_boundary():
    # Received just now (arrival rule passes), but the state it answers is old.
    dog = CommandWatchdog(command_timeout=0.1, max_command_age=5)
    held = HeldCommand(0.5, state_seq=100, received_at=7.0)
    assert dog.stale_reason(held, 105, 7.0) is None  # age 5 periods = the limit: fresh
    reason = dog.stale_reason(held, 106, 7.0)  # age 6 > 5: stale
    assert reason is not None and "6 periods" in reason


def test_watchdog_no_command_is_stale():
    assert CommandWatchdog(0.1, 5).stale_reason(None, 0, 0.0) is not None


def test_realtime_watchdog_trips_by_arrival_time_and_releases():
    core = realtime_core()
    assert send(core, 0.5, 0, now=0.0) is Reception.ACCEPTED
    # Steps 0..99 at t = n ms all apply the command (age <= 0.1 s by arrival at step 100).
    torques = [core.step_torque(n, n * 1e-3)[0] for n in range(101)]
    assert torques == [0.5] * 101  # at n = 100 the command is exactly 0.1 s old: fresh
    torque, event = core.step_torque(101, 0.101)
    assert torque == 0.0 and event is not None and event.startswith("tripped")
    assert core.watchdog_trips == 1 and core.last_trip_command_age == pytest.approx(0.101)
    assert "0.101 s old" in core.last_trip_reason
    assert core.step_torque(102, 0.102) == (0.0, None)  # trips once, stays tripped
    send(core, 0.25, 102, now=0.1025)
    assert core.step_torque(102, 0.103) == (0.25, "released")
    assert core.watchdog_trips == 1


def test_realtime_step_reports_which_command_it_applied():
    core = realtime_core(max_command_age=3)
    core.step_torque(0, 0.0)
    assert core.applied_state_seq == -1  # nothing held: the safe torque
    send(core, 0.5, 0, now=0.0005, n=1)
    for n in (1, 2, 3):  # the command of state 0, held while it is fresh
        core.step_torque(n, n * 1e-3)
        assert core.applied_state_seq == 0
    core.step_torque(4, 0.004)  # 4 periods old > 3: the safe torque
    assert core.applied_state_seq == -1
    send(core, 0.25, 4, now=0.0041, n=4)
    assert core.step_torque(4, 0.0042)[0] == 0.25 and core.applied_state_seq == 4


def test_realtime_watchdog_trips_by_state_age_while_commands_keep_coming():
    # A controller that answers every state, always 8 periods late (8 ms at 1 kHz), commands
    # arriving each period: the arrival rule never trips, the state-age rule (max 5) does.
    core = realtime_core(max_command_age=5)
    tripped_at = None
    for n in range(8, 30):
        send(core, 0.5, n - 8, now=n * 1e-3 - 1e-4, n=n)
        torque, event = core.step_torque(n, n * 1e-3)
        assert torque == 0.0, n  # 8 > 5 at every step
        if event is not None:
            tripped_at = tripped_at if tripped_at is not None else n
    assert tripped_at == 8 and core.watchdog_trips == 1
    # The same controller 5 periods late: age 5 = the limit, applied.
    core = realtime_core(max_command_age=5)
    send(core, 0.5, 10, now=0.0149, n=15)
    assert core.step_torque(15, 0.015) == (0.5, None)


def test_default_max_command_age_catches_a_150_ms_lag_at_1khz():
    core = realtime_core()  # defaults: 125 periods, 0.1 s
    send(core, 0.5, 1000, now=1.1499, n=1150)  # answers a state 150 periods old
    torque, event = core.step_torque(1150, 1.150)
    assert torque == 0.0 and "150 periods" in event


# -- rejection, limits ------------------------------------------------------------------------
@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf, 1e6 * (1 + 1e-12), -2e6])
def test_realtime_rejected_command_clears_the_held_command(bad):
    core = realtime_core()
    send(core, 0.5, 0, now=0.0)
    assert core.step_torque(0, 0.001)[0] == 0.5
    assert send(core, bad, 1, now=0.0015) is Reception.REJECTED
    assert core.rejected_commands == 1 and core.held is None
    # The old 0.5 N m command is fresh by both rules, yet the safe torque is applied.
    torque, event = core.step_torque(1, 0.002)
    assert torque == 0.0 and event.startswith("tripped")
    send(core, 0.75, 1, now=0.0021)
    assert core.step_torque(1, 0.0022) == (0.75, "released")


@pytest.mark.parametrize("magnitude", [1e6, -1e6])
def test_exactly_the_plausibility_bound_is_applied_saturated(magnitude):
    core = realtime_core()
    assert send(core, magnitude, 0, now=0.0) is Reception.ACCEPTED
    assert core.rejected_commands == 0
    expected = 1.5 if magnitude > 0 else -1.0
    assert core.step_torque(0, 0.001) == (expected, None)
    assert core.saturated_commands == 1
    lockstep = DriverCore(DriverConfig(commands=CommandRules(max_command_magnitude=2.0)))
    assert lockstep.actuate(2.0) == 1.5 and lockstep.rejected_commands == 0
    assert lockstep.actuate(-2.0) == -1.0 and lockstep.rejected_commands == 0
    assert lockstep.actuate(2.0 + 1e-12) == 0.0 and lockstep.rejected_commands == 1


def test_actuator_limits_are_the_drivers_own():
    core = DriverCore(DriverConfig(actuator=ActuatorLimits(-0.2, 0.3),
                                     commands=CommandRules(safe_torque=0.1)))
    assert [core.actuate(u) for u in (-5.0, -0.2, 0.0, 0.3, 5.0, math.nan)] == \
        [-0.2, -0.2, 0.0, 0.3, 0.3, 0.1]
    assert core.saturated_commands == 2 and core.rejected_commands == 1


# -- late steps -------------------------------------------------------------------------------
def test_late_count_is_exact():
    core = realtime_core()
    # Steps 0..9; the command for state n arrives before step n for n in {0, 1, 2, 5, 6, 9}
    # (on time); for the others the held command answers n - 1 (late).
    on_time = {0, 1, 2, 5, 6, 9}
    for n in range(10):
        if n in on_time:
            send(core, 0.1, n, now=n * 1e-3 + 5e-4)
        core.step_torque(n, (n + 1) * 1e-3)
        if n not in on_time:  # the answer to n comes after its step
            send(core, 0.1, n, now=(n + 1) * 1e-3 + 1e-4, n=n + 1)
    assert core.late_commands == 10 - len(on_time)  # 3, 4, 7, 8


def test_a_designed_loop_delay_is_not_late_but_more_is():
    core = realtime_core()
    core.late_allowance = 2
    # every answer acts two steps after its state (a radio of two periods), then one step of
    # three periods (state 5's answer lost: the held one answers 4 at step 8)
    for n in range(10):
        if 2 <= n and n - 2 != 5:
            send(core, 0.1, n - 2, now=n * 1e-3 - 1e-4, n=n)
        core.step_torque(n, n * 1e-3)
    # late: steps 0 and 1 (nothing held yet) and step 7 (holds 4 < 7 - 2)
    assert core.late_commands == 3


def test_no_command_at_all_is_late_every_step():
    core = realtime_core()
    for n in range(7):
        core.step_torque(n, n * 1e-3)
    assert core.late_commands == 7


def test_an_answer_to_a_newer_state_than_n_is_late_too():
    core = realtime_core()
    send(core, 0.1, 5, now=0.0, n=4)
    core.step_torque(4, 0.001)
    assert core.late_commands == 1


# -- realtime schedule ------------------------------------------------------------------------
def test_schedule_one_step_per_tick_even_when_the_tick_is_late():
    schedule = RealtimeSchedule(1000.0, max_catch_up=50)
    schedule.start(10.0)
    # Tick for t_1 fires 0.9 ms late (at 10.0019): floor(1.9) - 0 = 1 step.
    assert schedule.due(10.0019, 0) == 1
    # Tick at 10.0025 with n = 1: floor(2.5) - 1 = 1.
    assert schedule.due(10.0025, 1) == 1
    # At n = 2, a tick before the next due time still takes one step (never zero).
    assert schedule.due(10.0021, 2) == 1


def test_schedule_catches_up_whole_overdue_periods():
    schedule = RealtimeSchedule(1000.0, max_catch_up=50)
    schedule.start(0.0)
    # A 20.5 ms stall after step 3: floor(23.5) - 3 = 20 steps at once.
    assert schedule.due(0.0235, 3) == 20
    assert schedule.skipped_periods == 0


def test_schedule_skips_periods_beyond_the_cap_and_moves_on():
    schedule = RealtimeSchedule(1000.0, max_catch_up=50)
    schedule.start(0.0)
    # 0.2005 s stall at n = 0: floor(200.5) = 200 due -> 50 taken, 150 skipped.
    assert schedule.due(0.2005, 0) == 50
    assert schedule.skipped_periods == 150
    assert schedule.schedule_start == pytest.approx(0.150)
    # After the 50 steps (n = 50) the next tick 1 ms later is one step, not a new catch-up.
    assert schedule.due(0.2015, 50) == 1
    assert schedule.skipped_periods == 150


def test_achieved_rate():
    schedule = RealtimeSchedule(500.0)
    assert math.isnan(schedule.achieved_rate_hz(0.0, 0))
    schedule.start(1.0)
    assert schedule.achieved_rate_hz(3.0, 900) == pytest.approx(450.0)


# -- round trips ------------------------------------------------------------------------------
def test_round_trip_first_answer_only_and_ring_overwrite():
    meter = RoundTripMeter(ring=4)
    meter.sent(0, 1.000)
    meter.sent(1, 1.001)
    meter.answered(0, 1.0003)
    meter.answered(0, 1.0009)  # a second answer to 0: not a new round trip
    meter.answered(1, 1.0015)
    for n in range(2, 7):
        meter.sent(n, 1.0 + n * 1e-3)
    meter.answered(2, 1.010)  # state 2's slot now holds state 6: unknown, not measured
    assert meter.round_trips == pytest.approx([0.0003, 0.0005])
    assert meter.quantile_ms(0.0) == pytest.approx(0.3)
    assert meter.quantile_ms(1.0) == pytest.approx(0.5)


def test_realtime_core_measures_round_trips_of_accepted_commands():
    core = realtime_core()
    core.round_trips.sent(0, 5.0)
    send(core, 0.1, 0, now=5.002)
    send(core, math.nan, 1, now=5.003)
    assert core.round_trips.round_trips == pytest.approx([0.002])


# -- lockstep ---------------------------------------------------------------------------------
def test_lockstep_steps_only_on_the_answer_to_the_published_state():
    core = DriverCore(DriverConfig())
    core.lockstep.start(0.0)
    assert send(core, 0.5, 0, now=0.0, n=0) is Reception.STALE  # nothing published yet
    core.lockstep.published(0.0)
    assert send(core, 0.5, 3, now=0.0, n=0) is Reception.STALE  # answers another state
    assert send(core, 0.5, 0, now=0.0, n=0) is Reception.ACCEPTED
    assert send(core, math.nan, 0, now=0.0, n=0) is Reception.REJECTED
    assert core.lockstep.stale_commands == 2
    assert core.actuate(math.nan) == 0.0 and core.rejected_commands == 1


def test_lockstep_resend_rule():
    stepper = LockstepStepper(resend_period_s=1.0)
    assert stepper.poll(100.0) is None  # not started
    stepper.start(0.0)
    assert stepper.poll(0.999) is None
    assert stepper.poll(1.0) == "prerequisite"  # nothing published: ask again
    stepper.published(1.5)
    assert stepper.poll(2.4) is None
    assert stepper.poll(2.5) == "state"
    assert stepper.poll(3.4) is None  # once per resend period
    assert stepper.poll(3.5) == "state"
    stepper.stepped(3.75)
    assert stepper.poll(4.5) is None and stepper.poll(4.75) == "prerequisite"
    assert stepper.resends == 4


def test_stamps_are_scheduled_sample_times():
    # t_n = n / rate, rounded to the nanosecond, never accumulated: at 3 Hz step 1 is
    # 333333333 ns and step 3 exactly 1 s (accumulating 333333333 ns would give 999999999).
    assert step_stamp_ns(1, 3.0) == 333_333_333
    assert step_stamp_ns(3, 3.0) == 1_000_000_000
    assert step_stamp_ns(80_000, 1000.0) == 80_000_000_000
    assert step_stamp_ns(3, 1000.0) == 3_000_000
    assert step_stamp_ns(1, 300.0) == 3_333_333  # 3 333 333.33 ns, rounded down
    assert step_stamp_ns(2, 300.0) == 6_666_667  # 6 666 666.67 ns, rounded up
    assert stamp_step(333_333_333, 3.0) == 1 and stamp_step(1_000_000_000, 3.0) == 3


# -- config -----------------------------------------------------------------------------------
@pytest.mark.parametrize("overrides,name", [
    ({"plant.max_command_age": -1}, "plant.max_command_age"),
    ({"plant.max_command_age": 2.5}, "plant.max_command_age"),
    ({"plant.command_timeout": 0.0}, "plant.command_timeout"),
    ({"plant.safe_torque": 2.0}, "plant.safe_torque"),
    ({"plant.max_command_magnitude": 1.0}, "plant.max_command_magnitude"),
    ({"actuator.torque_min": 2.0}, "actuator.torque_min"),
    ({"plant.commander": "tsmc/"}, "plant.commander"),
])
def test_bad_driver_parameters_are_refused_naming_them(overrides, name):
    with pytest.raises(ValueError, match=name.replace(".", r"\.")):
        DriverConfig.from_parameters(overrides)


def test_driver_config_from_parameters_defaults():
    config = DriverConfig.from_parameters({"plant.max_command_age": 3, "mode": "realtime"})
    assert config.commands.max_command_age == 3 and config.mode == "realtime"
    assert config.commands.command_timeout == 0.1 and config.commands.commander == ""
    assert config.actuator == ActuatorLimits(-1.0, 1.5) and config.control_rate_hz == 1000.0


def test_driver_contract_lists_the_example_driver_verbatim():
    # docs/driver-contract.md shows the complete minimal driver; it must be the real file.
    from pathlib import Path

    root = Path(__file__).resolve().parents[3]
    doc = (root / "docs" / "driver-contract.md").read_text()
    source = (root / "src" / "pdsr_driver" / "pdsr_driver" / "example_driver.py").read_text()
    listing = doc.split("```python\n", 1)[1].split("```", 1)[0]
    assert listing == source[source.index("from __future__ import annotations"):]


def test_stale_reason_follows_the_held_command_while_tripped():
    core = realtime_core(max_command_age=5)
    core.step_torque(0, 0.0)  # nothing held: tripped for that reason
    assert core.last_trip_reason == core.stale_reason == "no valid command held"
    send(core, 0.5, 0, now=0.0095, n=10)  # arrives fresh, answers a state 10 periods old
    assert core.step_torque(10, 0.010) == (0.0, None)  # still tripped, no new event
    assert "10 periods" in core.stale_reason and core.last_trip_reason == "no valid command held"
    send(core, 0.5, 11, now=0.0105, n=11)
    assert core.step_torque(11, 0.011) == (0.5, "released") and core.stale_reason == ""


# -- edges that the protocol tests above do not reach ----------------------------------------
def test_a_fresh_core_reports_no_stale_reason_and_no_trip():
    """Diagnostics read these before any step: empty strings, not missing."""
    core = realtime_core()
    assert core.stale_reason == "" and core.last_trip_reason == ""
    assert core.watchdog_trips == 0 and math.isnan(core.last_trip_command_age)


def test_a_fresh_core_has_applied_no_command():
    """Aimed at mutation sample 6's survivor (core.py:104, written after its run): before its
    first step the core has applied no command, which docs/driver-contract.md's table writes
    as ``applied_state_seq`` -1 ("no command yet")."""
    assert realtime_core().applied_state_seq == -1
    assert DriverCore(DriverConfig(mode="lockstep")).applied_state_seq == -1


def test_schedule_parameters_at_their_edges():
    assert RealtimeSchedule(1000.0, max_catch_up=1).max_catch_up == 1  # one step per tick
    for rate, cap in ((1000.0, 0), (0.0, 50), (-1.0, 50)):
        with pytest.raises(ValueError, match="max_catch_up >= 1"):
            RealtimeSchedule(rate, max_catch_up=cap)


def test_achieved_rate_within_the_first_second():
    # 50 steps in 0.25 s: 200 Hz (the rate is defined from the first moment after the start)
    schedule = RealtimeSchedule(1000.0)
    schedule.start(2.0)
    assert schedule.achieved_rate_hz(2.25, 50) == pytest.approx(200.0)
    assert math.isnan(schedule.achieved_rate_hz(2.0, 0))  # no time elapsed yet


def test_the_default_round_trip_ring_remembers_256_states():
    """DEFAULT_ROUND_TRIP_RING (its docstring: the recent states that keep their publish time)
    is 256: an answer to a state 255 publishes old is measured, 256 old is not."""
    for age, measured in ((255, True), (256, False)):
        meter = RoundTripMeter()
        for n in range(age + 1):
            meter.sent(n, n * 1e-3)
        meter.answered(0, age * 1e-3 + 0.5)
        assert bool(meter.round_trips) is measured, age


def test_a_stale_answer_is_false_not_just_falsy():
    stepper = LockstepStepper()
    stepper.published(0.0)
    assert stepper.answers(3, 3) is True
    assert stepper.answers(2, 3) is False and stepper.stale_commands == 1


def test_lockstep_counts_the_accepted_answers():
    core = DriverCore(DriverConfig())
    for n in range(3):
        core.lockstep.published(n * 1e-3)
        assert send(core, 0.2, n, now=n * 1e-3 + 1e-4) is Reception.ACCEPTED
        core.lockstep.stepped(n * 1e-3 + 2e-4)
    assert core.accepted_commands == 3 and core.rejected_commands == 0


def test_realtime_counts_the_accepted_commands_not_the_rejected():
    core = realtime_core()
    for n, torque in enumerate((0.1, math.nan, 0.2, 2e6, 0.3)):
        send(core, torque, n, now=n * 1e-3)
    assert core.accepted_commands == 3 and core.rejected_commands == 2


def test_only_trips_after_the_first_command_count_for_the_health_gate():
    core = realtime_core()
    # Start-up: no command yet, the watchdog trips at step 0 and stays tripped.
    assert core.step_torque(0, 0.0)[1].startswith("tripped")
    assert core.step_torque(1, 0.001) == (0.0, None)
    assert (core.watchdog_trips, core.trips_after_first_command) == (1, 0)
    send(core, 0.5, 1, now=0.0015)
    assert core.step_torque(1, 0.002) == (0.5, "released")
    # The controller falls silent: a second trip, the first after a command.
    assert core.step_torque(200, 0.2)[1].startswith("tripped")
    assert (core.watchdog_trips, core.trips_after_first_command) == (2, 1)
