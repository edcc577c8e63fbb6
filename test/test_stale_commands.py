"""The stale-command rule in the realtime plant: a command is judged by the age of the state it
answers, not only by when it arrived (docs/driver-contract.md).

A publisher sends plausible commands every ~5 ms (so the arrival rule, 0.1 s, never trips),
first answering states 40 periods old (plant.max_command_age 20: stale, the safe torque is
applied), then answering the newest state (applied). The domain comes from the test harness; every
process is stopped by its PID. No timing assertion: the waits are generous bounds.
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
MAX_AGE = 20
LAG = 40
VALID = 0.5
SAFE_TORQUE = 0.0


def test_commands_answering_old_states_are_stale_and_fresh_ones_applied(processes):  # noqa: F811
    group = processes
    with Observer(group.domain_id, name="lagging_controller", commands=False) as controller:
        group.start("slope", "pdsr_sim", "slope_scheduler_node",
                    *ros_args("mode:=realtime", "horizon:=600.0", RATE))
        plant = group.start("plant", "pdsr_sim", "plant_node",
                            *ros_args("mode:=realtime", "horizon:=600.0", RATE,
                                      f"plant.max_command_age:={MAX_AGE}"))
        assert wait_until(lambda: controller.rogue.get_subscription_count() > 0
                          and len(controller.states) > LAG + 5, START_TIMEOUT_S), plant.output()

        def send_for(seconds: float, lag: int) -> float:
            end = time.monotonic() + seconds
            while time.monotonic() < end:
                controller.publish_command(VALID, state_seq=max(0, controller.states[-1][1] - lag))
                time.sleep(0.005)
            return end

        lagging_from = time.monotonic()
        sent_until = send_for(3.0, LAG)
        # A report made while the commands were still coming (/diagnostics is once a second).
        report = latest(controller, "plant", lagging_from + 1.0, START_TIMEOUT_S,
                        lambda d: d.wall < sent_until - 0.1)
        lagging = [a for w, _, a in controller.states if lagging_from + 0.5 < w < sent_until]
        print(f"\nlagging by {LAG} periods (max_command_age {MAX_AGE}): {len(lagging)} states, "
              f"applied {sorted(set(lagging))}; plant: level {report.level} "
              f"'{report.message}', now stale because '{report.values['stale_reason']}'")
        assert lagging and set(lagging) == {SAFE_TORQUE}
        assert report.values["watchdog_active"] == "True" and report.level == 2
        assert "periods old" in report.values["stale_reason"]

        fresh_from = time.monotonic()
        send_for(1.5, 0)
        fresh = [a for w, _, a in controller.states if w > fresh_from + 0.5]
        print(f"answering the newest state: applied {sorted(set(fresh))}")
        assert VALID in fresh
        assert int(latest(controller, "plant", fresh_from, START_TIMEOUT_S)
                   .values["rejected_commands"]) == 0
