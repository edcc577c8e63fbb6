"""The one-commander lock, alone and inside the driver core, with a fake clock (no ROS)."""

from __future__ import annotations

import math

from pdsr_driver.commander import CommanderLock, node_matches
from pdsr_driver.config import CommandRules, DriverConfig
from pdsr_driver.core import DriverCore, Reception

A, B, C, D, E, F = (letter * 16 for letter in (b"A", b"B", b"C", b"D", b"E", b"F"))


def test_first_valid_commander_locks_and_others_are_foreign():
    core = DriverCore(DriverConfig(mode="realtime"))
    # An implausible command of B does not lock (the lock goes to the first *valid* command).
    assert core.receive(math.nan, 0, B, "/rogue", 0.0, 0) is Reception.REJECTED
    assert core.lock.commander is None
    assert core.receive(0.5, 0, A, "/tsmc_node", 0.001, 0) is Reception.ACCEPTED
    assert core.lock.commander.gid == A
    # B's plausible command now changes nothing: not held, not counted as rejected.
    assert core.receive(1.0, 1, B, "/second", 0.0015, 1) is Reception.FOREIGN
    assert core.held.torque == 0.5 and core.rejected_commands == 1
    assert core.lock.foreign_commands == 1 and core.lock.foreign_nodes == {"/second": 1}
    assert core.lock.last_foreign == 0.0015
    # A foreign NaN does not clear the commander's held command either.
    assert core.receive(math.nan, 1, B, "/second", 0.0016, 1) is Reception.FOREIGN
    assert core.held.torque == 0.5 and core.rejected_commands == 1
    assert core.step_torque(1, 0.002) == (0.5, None)


def test_foreign_commands_in_lockstep_do_not_step():
    core = DriverCore(DriverConfig())
    core.lockstep.start(0.0)
    core.lockstep.published(0.0)
    assert core.receive(0.5, 0, A, "/tsmc_node", 0.0, 0) is Reception.ACCEPTED
    core.lockstep.stepped(0.0)
    core.lockstep.published(0.0)
    assert core.receive(0.7, 1, B, "/second", 0.0, 1) is Reception.FOREIGN
    assert core.lockstep.stale_commands == 0  # foreign is not stale: it never got that far
    assert core.receive(0.5, 1, A, "/tsmc_node", 0.0, 1) is Reception.ACCEPTED


def test_lock_released_when_the_commander_leaves_the_graph():
    lock = CommanderLock()
    assert lock.accepts(A, "/tsmc_node", 0.0) and lock.claim(A, "/tsmc_node", 0.0)
    assert not lock.graph([A, B])  # still there
    assert not lock.accepts(B, "/other", 50.0)  # silent for long, but another node name
    assert lock.graph([B])  # A is gone: released
    assert lock.commander is None and lock.releases == 1
    assert lock.accepts(B, "/other", 50.1) and lock.claim(B, "/other", 50.1)
    assert not lock.accepts(A, "/tsmc_node", 50.2)


def test_same_node_name_takes_over_only_after_the_commander_fell_silent():
    lock = CommanderLock(handover_silence_s=0.1)
    lock.claim(A, "/tsmc_node", 0.0)
    # A second tsmc_node (same name, new GID) while A still commands: foreign.
    assert not lock.accepts(C, "/tsmc_node", 0.05)
    # A restarted tsmc_node (D) first appears only 0.1 s + 1 ns after A's last command.
    assert not lock.accepts(D, "/tsmc_node", 0.1)  # first seen at exactly 0.1 s: never
    assert lock.accepts(F, "/tsmc_node", 0.1 + 1e-9)  # first seen after 0.1 s of silence
    assert lock.claim(F, "/tsmc_node", 0.2) and lock.commander.gid == F
    assert lock.takeovers == 1
    assert not lock.accepts(A, "/tsmc_node", 0.25)  # the old one, if it was only stalled
    assert lock.foreign_commands == 3


def test_a_same_name_publisher_present_during_a_stall_never_takes_over():
    """The issue's case: C, named like the controller, publishes all along; the live
    commander A stalls 0.5 s (five command timeouts) and then goes on: A keeps the lock."""
    lock = CommanderLock(handover_silence_s=0.1)
    lock.claim(A, "/tsmc_node", 0.0)
    for step in range(1, 100):  # C every 10 ms from 0.01 s to 0.99 s, A silent 0.0-0.5 s
        now = step * 0.01
        assert not lock.accepts(C, "/tsmc_node", now)
        if now > 0.5:
            assert lock.accepts(A, "/tsmc_node", now)
            lock.claim(A, "/tsmc_node", now)
    assert lock.commander.gid == A and lock.takeovers == 0 and lock.foreign_commands == 99


def test_a_graph_sighting_counts_as_first_appearance():
    """C listed in the graph while A commands, silent until A stalls: it never takes over;
    D listed for the first time after A's silence (a restart) does."""
    lock = CommanderLock(handover_silence_s=0.1)
    lock.claim(A, "/tsmc_node", 0.0)
    lock.seen([A, C], 0.05)
    lock.seen([A, C, D], 0.3)
    lock.seen([A, C, D], 0.4)  # a later sighting does not move the first one
    assert lock.first_seen[D] == 0.3 and lock.first_seen[C] == 0.05
    assert not lock.accepts(C, "/tsmc_node", 0.5)
    assert lock.accepts(D, "/tsmc_node", 0.5)


def test_commands_for_future_or_unknown_states_are_stale():
    """Realtime, newest published state n: a command answering n + 1 (or any state before the
    first, n = -1) is stale: not held, not applied, does not lock; state n and older are used
    (older ones as the watchdog's age rule says)."""
    core = DriverCore(DriverConfig(mode="realtime",
                                     commands=CommandRules(command_timeout=0.1)))
    assert core.receive(0.5, 0, A, "/tsmc_node", 0.0, -1) is Reception.STALE  # no state yet
    assert core.lock.commander is None and core.held is None
    assert core.receive(0.5, 0, A, "/tsmc_node", 0.001, 0) is Reception.ACCEPTED
    assert core.receive(0.9, 6, A, "/tsmc_node", 0.002, 5) is Reception.STALE  # future
    assert core.receive(0.9, 2**64 - 1, A, "/tsmc_node", 0.002, 5) is Reception.STALE
    assert core.held.torque == 0.5 and core.future_commands == 3
    assert core.receive(0.7, 5, A, "/tsmc_node", 0.003, 5) is Reception.ACCEPTED
    assert core.step_torque(5, 0.004) == (0.7, None)
    # An implausible command for a future state is stale too: the held command stays.
    assert core.receive(math.nan, 9, A, "/tsmc_node", 0.005, 5) is Reception.STALE
    assert core.held.torque == 0.7 and core.rejected_commands == 0


def test_admit_checks_the_publisher_before_anything_is_read():
    core = DriverCore(DriverConfig(mode="realtime"))
    assert core.receive(0.5, 0, A, "/tsmc_node", 0.0, 0) is Reception.ACCEPTED
    assert not core.admit(B, "/intruder", 0.001) and core.lock.foreign_commands == 1
    assert core.admit(A, "/tsmc_node", 0.002)
    assert core.receive(0.6, 0, A, "/tsmc_node", 0.002, 0, admitted=True) is Reception.ACCEPTED
    assert core.lock.foreign_commands == 1


def test_pinned_commander():
    lock = CommanderLock(pinned="tsmc_node")
    assert not lock.accepts(B, "/rogue", 0.0)  # first, valid, but not the pinned node
    assert not lock.accepts(B, "", 0.0)  # name not known yet: not accepted
    assert lock.foreign_nodes == {"/rogue": 1, "(unknown node)": 1}
    assert lock.accepts(A, "/robot1/tsmc_node", 0.1)
    pinned_ns = CommanderLock(pinned="/robot1/tsmc_node")
    assert not pinned_ns.accepts(A, "/robot2/tsmc_node", 0.0)
    assert pinned_ns.accepts(A, "/robot1/tsmc_node", 0.0)


def test_node_matches():
    assert node_matches("tsmc_node", "/tsmc_node")
    assert node_matches("tsmc_node", "/a/b/tsmc_node")
    assert not node_matches("tsmc_node", "/tsmc_node_2")
    assert not node_matches("/a/tsmc_node", "/b/tsmc_node")
    assert not node_matches("tsmc_node", "")
    assert node_matches("tsmc_node", "tsmc_node")  # a name without namespace (no "/")


def test_a_foreign_command_is_refused_with_false():
    lock = CommanderLock()
    assert lock.accepts(A, "/tsmc_node", 0.0) is True
    lock.claim(A, "/tsmc_node", 0.0)
    assert lock.accepts(B, "/other", 0.001) is False and lock.foreign_commands == 1


def test_unknown_identity_is_one_commander():
    # A transport that gives no GID: every command has gid None and counts as the commander.
    lock = CommanderLock()
    lock.claim(None, "", 0.0)
    assert lock.accepts(None, "", 0.01)
    assert not lock.graph([A])  # nothing to compare: never released


def test_claim_says_whether_it_locked():
    """claim() is True when it (re)locks, False for the commander already locked; a first
    claim without a node name learns the name from a later one."""
    lock = CommanderLock()
    assert lock.claim(A, "", 0.0) is True
    assert lock.claim(A, "/tsmc_node", 0.001) is False
    assert lock.commander.node == "/tsmc_node"
    assert lock.claim(B, "/other", 0.002) is True and lock.commander.gid == B
