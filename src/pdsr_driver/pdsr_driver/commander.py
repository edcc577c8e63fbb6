"""The one-commander lock: torque commands are taken from one publisher only (ROS-free).

A publisher is identified by its GID (the DDS writer's globally unique id, from the message
info) and named by its node's fully qualified name (from the ROS graph). The rules
(docs/driver-contract.md, "One commander"):

1. Unlocked, the first publisher of a *valid* command becomes the commander (:meth:`claim`);
   with ``pinned`` set, only a publisher of that node name may.
2. Locked, a command of another GID is foreign: rejected, counted, its node name recorded
   (the node reports it on /diagnostics as ERROR).
3. The lock is released when the commander's GID is gone from the graph (:meth:`graph`): a
   restarted controller (new GID) is then accepted.
4. A controller restarted faster than the graph forgets the old one (a killed process stays in
   the graph for the DDS lease, ~20 s): a publisher with the *same node name* as the commander
   takes over once the commander has been silent for longer than ``handover_silence_s`` (the
   watchdog's command timeout: the robot is under the safe torque by then anyway), and only
   if that publisher *first appeared* (its first command, or its first listing in the graph:
   :meth:`seen`) after the commander had already been silent that long. A same-name publisher
   that was there while the commander was alive never takes over, however long the commander
   stalls.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field


def node_matches(pinned: str, node: str) -> bool:
    """Whether fully qualified node name ``node`` is the pinned ``pinned`` ('name' matches any
    namespace, '/ns/name' only that one)."""
    if not node:
        return False
    if pinned.startswith("/"):
        return node == pinned
    return node.rsplit("/", 1)[-1] == pinned


@dataclass
class Commander:
    """A publisher of torque commands: GID (None if the transport does not tell) and node."""

    gid: bytes | None
    node: str = ""


@dataclass
class CommanderLock:
    """State of the lock (see the module docstring); times in seconds of an injected clock."""

    pinned: str = ""
    handover_silence_s: float = 0.1
    commander: Commander | None = None
    last_accepted: float = float("-inf")
    foreign_commands: int = 0
    foreign_nodes: dict[str, int] = field(default_factory=dict)
    last_foreign: float = float("-inf")
    releases: int = 0
    first_seen: dict[bytes | None, float] = field(default_factory=dict)
    """When each publisher (GID) was first seen: its first command or graph listing [s]."""
    takeovers: int = 0

    def accepts(self, gid: bytes | None, node: str, now: float) -> bool:
        """Whether a command from (``gid``, ``node``) may be used; counts a foreign one."""
        first_seen = self.first_seen.setdefault(gid, now)
        locked = self.commander
        if locked is None:
            if not self.pinned or node_matches(self.pinned, node):
                return True
        elif gid == locked.gid:
            return True
        elif self.may_take_over(node, first_seen, now):
            return True  # rule 4: the same node, restarted
        self.foreign_commands += 1
        name = node or "(unknown node)"
        self.foreign_nodes[name] = self.foreign_nodes.get(name, 0) + 1
        self.last_foreign = now
        return False

    def may_take_over(self, node: str, first_seen: float, now: float) -> bool:
        """Rule 4: a publisher of the commander's node name, first seen at ``first_seen``, may
        take the lock at ``now``: the commander silent for longer than the handover silence
        now *and* already when that publisher first appeared."""
        locked = self.commander
        silence = self.handover_silence_s
        return (locked is not None and bool(node) and node == locked.node
                and now - self.last_accepted > silence
                and first_seen - self.last_accepted > silence)

    def seen(self, present: Iterable[bytes], now: float) -> None:
        """Note the publishers listed in the graph at ``now`` (their first sighting counts for
        rule 4)."""
        for gid in present:
            self.first_seen.setdefault(gid, now)

    def claim(self, gid: bytes | None, node: str, now: float) -> bool:
        """Record an accepted valid command; returns True if this locked (or re-locked) it."""
        self.last_accepted = now
        locked = self.commander
        if locked is not None and locked.gid == gid:
            if node and not locked.node:
                locked.node = node
            return False
        if locked is not None:
            self.takeovers += 1
        self.commander = Commander(gid, node)
        return True

    def graph(self, present: Iterable[bytes]) -> bool:
        """Release the lock if the commander's GID is not among the ``present`` publishers'
        GIDs; returns True if it released."""
        locked = self.commander
        if locked is None or locked.gid is None or locked.gid in set(present):
            return False
        self.commander = None
        self.releases += 1
        return True
