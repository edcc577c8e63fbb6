"""One commander per robot (docs/driver-contract.md): a second tsmc_node on the same machine.

The realtime plant locks to the first controller; a second controller's commands are rejected
and counted, and /diagnostics names it (ERROR). Killing the first controller and starting a new
one (same node name) gives control back; the second stays locked out. The domain comes from the test
harness; every process is stopped by its PID. No timing assertion: the waits are generous
bounds on conditions.
"""

from __future__ import annotations

import time

from fault_observer import Observer
from pdsr_common.testing import wait_until
from test_faults import (  # noqa: F401  (processes: the fixture)
    REALTIME,
    SAFE_TORQUE,
    SLOW_SLOPE,
    START_TIMEOUT_S,
    kill,
    latest,
    processes,
    ros_args,
    steady_trip,
)

SECOND = "tsmc_second"
HANDOVER_BOUND_S = 60.0
"""Generous bound for a restarted controller to hold control again (not a timing figure): on a
loaded machine its discovery can take longer than the killed one's DDS lease (~20 s)."""


def test_second_controller_is_rejected_named_and_restart_regains_control(processes):  # noqa: F811
    group = processes
    with Observer(group.domain_id, commands=False) as observer:
        group.start("slope", "pdsr_sim", "slope_scheduler_node", *ros_args(*REALTIME, SLOW_SLOPE))
        first = group.start("tsmc_a", "pdsr_control", "tsmc_node", *ros_args(*REALTIME))
        plant = group.start("plant", "pdsr_sim", "plant_node",
                            *ros_args(*REALTIME, "min_subscribers:=2"))
        locked = latest(observer, "plant", 0.0, START_TIMEOUT_S,
                        lambda d: d.values["commander"] == "/tsmc_node")
        assert int(locked.values["foreign_commands"]) == 0, plant.output()

        second = group.start("tsmc_second", "pdsr_control", "tsmc_node",
                             *ros_args(*REALTIME), "-r", f"__node:={SECOND}")
        report = latest(observer, "plant", time.monotonic(), START_TIMEOUT_S,
                        lambda d: int(d.values["foreign_commands_last_period"]) > 0)
        print(f"\nsecond commander: plant diagnostics level {report.level} "
              f"('{report.message}'), foreign_commands {report.values['foreign_commands']}")
        assert report.level == 2, report  # ERROR
        # (A command that arrives before the graph knows its node is "(unknown node)".)
        assert f"/{SECOND}" in report.message and f"/{SECOND}" in report.values["foreign_nodes"]
        assert "/tsmc_node" not in report.values["foreign_nodes"].split(", ")
        assert report.values["commander"] == "/tsmc_node"
        assert int(report.values["rejected_commands"]) == 0  # foreign is not "implausible"
        assert f"second commander /{SECOND} rejected" in plant.output()
        # The second controller answers states too (it is not starved), and is not obeyed: the
        # foreign count keeps growing while the first one holds the lock (waited for: a starved
        # second controller may answer nothing for a report or two).
        later = latest(observer, "plant", report.wall + 1.5, START_TIMEOUT_S,
                       lambda d: int(d.values["foreign_commands"])
                       > int(report.values["foreign_commands"]))
        assert later.values["commander"] == "/tsmc_node"
        assert second.process.poll() is None

        kill(first)
        killed_at = time.monotonic()
        assert wait_until(lambda: observer.states and observer.states[-1][2] == SAFE_TORQUE
                          and observer.states[-1][0] > killed_at, START_TIMEOUT_S)
        # The second controller (another node name) does not take over the silent lock: from
        # a steady trip after the kill on, every state carries the safe torque. Judged by seq,
        # not by receipt time: the observer runs at normal priority beside SCHED_FIFO nodes,
        # and a backlog of states from before the trip that it reads late is not the plant
        # obeying anyone (docs/reliability.md, "Realtime scheduling"); nor is a transient trip
        # before the kill, read late, the kill's.
        tripped_seq = int(steady_trip(observer, killed_at, START_TIMEOUT_S)[0].values["seq"])

        def states_after_trip() -> int:
            return sum(1 for _, seq, _a in list(observer.states) if seq > tripped_seq)

        # A second of states after the trip (waited for: a lagging observer reads them late).
        assert wait_until(lambda: states_after_trip() >= 1000, START_TIMEOUT_S)
        states = list(observer.states)
        silent = [(seq, a) for _, seq, a in states if seq > tripped_seq]
        backlog = [seq for w, seq, a in states
                   if w > killed_at + 0.5 and seq < tripped_seq and a != SAFE_TORQUE]
        print(f"states of before the trip read more than 0.5 s after the kill: {len(backlog)}")
        assert silent and all(a == SAFE_TORQUE for _, a in silent), \
            [(seq, a) for seq, a in silent if a != SAFE_TORQUE][:5]

        # Rule 4 next: the same node name takes over the silent lock. The second controller
        # stops first: should the restart take longer than the DDS lease of the killed one (a
        # loaded CI run: 20 s), rule 3 frees the lock and the first valid publisher claims it,
        # which the second would win; that race is CommanderLock's unit tests' to pin down.
        kill(second)
        restarted = time.monotonic()
        group.start("tsmc_b", "pdsr_control", "tsmc_node", *ros_args(*REALTIME))
        # Control back, judged by the plant's own report (a normal-priority observer beside
        # SCHED_FIFO nodes may read states late); the restarted controller's name comes from
        # discovery, possibly after its lock.
        back = latest(observer, "plant", restarted, HANDOVER_BOUND_S,
                      lambda d: d.values["watchdog_active"] == "False"
                      and d.values["commander"] == "/tsmc_node")
        print(f"restart: control back {time.monotonic() - restarted:.1f} s after the new "
              f"controller's start; commander {back.values['commander']}, foreign "
              f"{back.values['foreign_commands']} from {back.values['foreign_nodes']}")
        assert f"/{SECOND}" in back.values["foreign_nodes"]


IMPOSTOR_TORQUE = 0.777
"""The same-name impostor's plausible torque [N m] (test/intruder_node.py)."""
STALL_S = 0.5
"""How long the live controller is stopped (SIGSTOP ... SIGCONT): five command timeouts."""


def test_a_same_name_publisher_beside_a_live_controller_stalled_never_commands(processes):  # noqa: F811
    """The issue's case: a node named like the controller publishes all along; the live
    controller stalls 0.5 s. The plant applies the safe torque during the stall (the watchdog)
    and never the impostor's torque; the controller keeps its lock and commands again."""
    import signal
    import sys
    from pathlib import Path

    group = processes
    with Observer(group.domain_id, commands=False) as observer:
        group.start("slope", "pdsr_sim", "slope_scheduler_node", *ros_args(*REALTIME, SLOW_SLOPE))
        controller = group.start("tsmc", "pdsr_control", "tsmc_node", *ros_args(*REALTIME))
        plant = group.start("plant", "pdsr_sim", "plant_node",
                            *ros_args(*REALTIME, "min_subscribers:=2"))
        latest(observer, "plant", 0.0, START_TIMEOUT_S,
               lambda d: d.values["commander"] == "/tsmc_node")
        impostor = group._start("impostor", [
            sys.executable, str(Path(__file__).with_name("intruder_node.py")),
            str(IMPOSTOR_TORQUE), "--ros-args", "-r", "__node:=tsmc_node"])
        assert impostor.wait_for_output("first plant_state received", START_TIMEOUT_S), \
            impostor.output()
        seen = latest(observer, "plant", time.monotonic(), START_TIMEOUT_S,
                      lambda d: int(d.values["foreign_commands"]) > 0)
        assert "/tsmc_node" in seen.values["foreign_nodes"], seen.values  # same name, refused
        controller.send(signal.SIGSTOP)
        stalled_at = time.monotonic()
        time.sleep(STALL_S)
        controller.send(signal.SIGCONT)
        resumed_at = time.monotonic()
        # The controller commands again (a state after the stall with a non-safe torque that
        # is not the impostor's), and keeps the lock.
        assert wait_until(lambda: any(w > resumed_at and a not in (SAFE_TORQUE, IMPOSTOR_TORQUE)
                                      for w, _s, a in observer.states[-200:]),
                          START_TIMEOUT_S), plant.output()[-3000:]
        # The watchdog held the robot during the stall: the plant's own count (the observer,
        # below the SCHED_FIFO nodes, may lose states when it lags past the stream's depth).
        trips_before = int(seen.values["watchdog_trips"])
        after = latest(observer, "plant", time.monotonic(), START_TIMEOUT_S,
                       lambda d: int(d.values["watchdog_trips"]) > trips_before)
        applied = {a for w, _s, a in observer.states if w > stalled_at}
        print(f"\nstall: {STALL_S} s; plant applied {len(applied)} distinct torques after it "
              f"(observed), watchdog trips {trips_before} -> {after.values['watchdog_trips']}, "
              f"foreign_commands {after.values['foreign_commands']}, commander "
              f"{after.values['commander']}")
        assert IMPOSTOR_TORQUE not in {a for _w, _s, a in observer.states}
        assert after.values["commander"] == "/tsmc_node"
        assert plant.output().count("torque commands locked to") == 1  # never re-locked
