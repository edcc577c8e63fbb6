"""The stale-command rule in the realtime plant: a command is judged by the age of the state it
answers, not only by when it arrived (docs/driver-contract.md).

A publisher sends plausible commands every ~5 ms (so the arrival rule, 0.1 s, trips only when
this process stalls), first answering states 300 periods older than the newest one seen
(plant.max_command_age 100: stale, the safe torque is applied), then answering the newest state
seen (applied). The domain comes from the test harness; every process is stopped by its PID.
No timing assertion: the waits are generous bounds on conditions.
"""

from __future__ import annotations

import time

from fault_observer import Observer
from pdsr_common.testing import wait_until
from test_faults import (  # noqa: F401  (processes: the fixture)
    START_TIMEOUT_S,
    latest,
    processes,
    ros_args,
)

RATE = "control_rate_hz:=200.0"
MAX_AGE = 100
"""plant.max_command_age [periods] (0.5 s at 200 Hz): wide enough that a command answering the
newest state this (normal-priority, possibly lagging) observer has seen is fresh."""
LAG = 300
"""How many periods older than the observer's newest state the lagging commands answer: stale
however far the observer itself lags."""
VALID = 0.5
SAFE_TORQUE = 0.0
SEND_PERIOD_S = 0.005
REPORT_TIMEOUT_S = 60.0
"""Generous bound for the awaited report or state (no timing asserted)."""


def test_commands_answering_old_states_are_stale_and_fresh_ones_applied(processes):  # noqa: F811
    group = processes
    with Observer(group.domain_id, name="lagging_controller", commands=False) as controller:
        group.start("slope", "pdsr_sim", "slope_scheduler_node",
                    *ros_args("mode:=realtime", "horizon:=600.0", RATE))
        plant = group.start("plant", "pdsr_sim", "plant_node",
                            *ros_args("mode:=realtime", "horizon:=600.0", RATE,
                                      f"plant.max_command_age:={MAX_AGE}"))
        assert wait_until(lambda: controller.rogue.get_subscription_count() > 0
                          and controller.states and controller.states[-1][1] > LAG + 5,
                          START_TIMEOUT_S), plant.output()

        def send(lag: int) -> None:
            controller.publish_command(VALID, state_seq=max(0, controller.states[-1][1] - lag))
            time.sleep(SEND_PERIOD_S)

        def sending(lag: int, done) -> bool:
            """Send commands answering states ``lag`` periods old until ``done()`` holds (or
            REPORT_TIMEOUT_S passed): a starved sender or observer only makes it take longer."""
            return wait_until(lambda: send(lag) or done(), REPORT_TIMEOUT_S, interval=0.0)

        lagging_from = time.monotonic()
        # A report made while the lagging commands were coming (/diagnostics is once a second)
        # that names the state-age rule: a stall of this process past plant.command_timeout
        # makes the arrival rule the reason for a while instead, so wait for one that names it.
        found = []

        def state_age_report() -> bool:
            found[:] = [d for d in controller.diagnostics_of("plant", lagging_from + 1.0)
                        if "periods old" in d.values["stale_reason"]]
            return bool(found)

        assert sending(LAG, state_age_report), controller.diagnostics_of("plant")[-2:]
        sent_until = time.monotonic()
        report = found[0]
        lagging = [a for w, _, a in controller.states if lagging_from + 0.5 < w < sent_until]
        print(f"\nlagging by {LAG} periods (max_command_age {MAX_AGE}): {len(lagging)} states, "
              f"applied {sorted(set(lagging))}; plant: level {report.level} "
              f"'{report.message}', now stale because '{report.values['stale_reason']}'")
        assert lagging and set(lagging) == {SAFE_TORQUE}
        assert report.values["watchdog_active"] == "True" and report.level == 2

        fresh_from = time.monotonic()
        assert sending(0, lambda: any(w > fresh_from and a == VALID
                                      for w, _, a in controller.states[-50:])), \
            controller.diagnostics_of("plant")[-2:]
        fresh = [a for w, _, a in controller.states if w > fresh_from]
        print(f"answering the newest state: applied {sorted(set(fresh))}")
        assert VALID in fresh
        assert int(latest(controller, "plant", fresh_from, START_TIMEOUT_S)
                   .values["rejected_commands"]) == 0
