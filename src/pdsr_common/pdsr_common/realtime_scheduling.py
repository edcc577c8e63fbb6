"""Realtime scheduling of a node process: SCHED_FIFO and locked memory where permitted (ROS-free).

A node in realtime mode asks for ``SCHED_FIFO`` at ``realtime.priority`` for every thread of its
process (the DDS receive threads deliver the commands, so they need it as much as the loop) and
for ``mlockall(MCL_CURRENT | MCL_FUTURE)``. Either may be refused (an unprivileged user without
an rtprio / memlock limit or ``CAP_SYS_NICE`` / ``CAP_IPC_LOCK``): the run goes on at normal
priority and the node logs one line that says so. How a user grants it: docs/reliability.md,
"Realtime scheduling".

It may also ask the kernel to keep every CPU's wake-up latency at most
``realtime.cpu_latency_us`` (a PM QoS request on ``/dev/cpu_dma_latency``, held while the
process lives; -1: no request): an idle CPU then stays out of its deep idle states, and a
virtual machine's idle vCPU polls instead of halting (docs/reliability.md, "CPU wake-up
latency").

The operating-system calls are arguments (:class:`SystemCalls`, the opener of
:func:`request_cpu_latency`), so the decisions and the log lines are tested with fakes;
:func:`system_calls` gives the real ones (``os.sched_setscheduler``, ``mlockall`` from libc
through ctypes).
"""

from __future__ import annotations

import ctypes
import errno
import os
import resource
import struct
import threading
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path

MCL_CURRENT = 1
"""mlockall flag (Linux, <sys/mman.h>): lock the pages mapped now."""
MCL_FUTURE = 2
"""mlockall flag (Linux): lock the pages mapped from now on."""
MAX_PRIORITY = 99
"""Highest SCHED_FIFO priority on Linux (``sched_get_priority_max(SCHED_FIFO)``)."""
CAP_IPC_LOCK = 14
"""Capability bit that lets a process lock memory beyond RLIMIT_MEMLOCK (linux/capability.h)."""
DOCS = "docs/reliability.md"
"""Where the log line sends a user whose request was refused."""
TASK_DIR = Path("/proc/self/task")
STATUS_FILE = Path("/proc/self/status")
REALTIME_MODE = "realtime"
CPU_LATENCY_DEVICE = Path("/dev/cpu_dma_latency")
"""The kernel's PM QoS interface for the CPUs' wake-up latency: a 32-bit value in microseconds
written to it holds while the file stays open (Documentation/power/pm_qos_interface.rst)."""
NO_CPU_LATENCY_REQUEST = -1
"""``realtime.cpu_latency_us`` for "leave the kernel's idle states alone"."""


@dataclass(frozen=True)
class SystemCalls:
    """The operating-system calls a request makes (fakes in tests).

    Attributes:
        set_fifo: ``(tid, priority)``: put thread ``tid`` under SCHED_FIFO; raises OSError.
        thread_ids: the ids of the process's threads (the calling thread's first or among them).
        lock_memory: ``(flags)``: mlockall; raises OSError.
        may_lock_all: whether locking all memory is allowed without a limit in the way
            (``CAP_IPC_LOCK`` or an unlimited RLIMIT_MEMLOCK); with a finite limit a process
            that grows past it would see its allocations fail under ``MCL_FUTURE``.
    """

    set_fifo: Callable[[int, int], None]
    thread_ids: Callable[[], Iterable[int]]
    lock_memory: Callable[[int], None]
    may_lock_all: Callable[[], bool]


@dataclass(frozen=True)
class RealtimeOutcome:
    """What a request got: ``priority`` asked for (0: none asked), and per part whether it was
    granted and, if not, why (one short reason)."""

    priority: int
    scheduled: bool = False
    schedule_error: str = ""
    locked: bool = False
    lock_error: str = ""


@dataclass(frozen=True)
class CpuLatencyOutcome:
    """What a wake-up latency request got: ``latency_us`` asked for (-1: none), whether it is
    held and, if not, why; ``handle``: the open request (a file descriptor, closed by the
    process's exit, which ends the request)."""

    latency_us: int
    held: bool = False
    error: str = ""
    handle: int | None = None


def node_priority(mode: str, priority: int) -> int:
    """The SCHED_FIFO priority a node asks for: ``priority`` in realtime mode, else 0 (none)."""
    return priority if mode == REALTIME_MODE else 0


def recorder_priority(priority: int, below: int) -> int:
    """The recorder's priority: ``below`` under the control path's, 0 (normal scheduling) when
    that leaves no priority >= 1 or the control path asks for none."""
    lowered = priority - below
    return lowered if priority > 0 and lowered >= 1 else 0


def request_realtime(priority: int, calls: SystemCalls) -> RealtimeOutcome:
    """Ask for SCHED_FIFO ``priority`` for every thread and for locked memory (nothing for 0).

    The scheduling counts as granted when the calling thread (the first id) got it; a thread
    that ended meanwhile is skipped. Memory is locked only when :attr:`SystemCalls.may_lock_all`.
    """
    if priority <= 0:
        return RealtimeOutcome(0)
    if priority > MAX_PRIORITY:
        raise ValueError(f"SCHED_FIFO priority must be 1..{MAX_PRIORITY}, got {priority}")
    scheduled, schedule_error = True, ""
    for index, tid in enumerate(calls.thread_ids()):
        try:
            calls.set_fifo(tid, priority)
        except ProcessLookupError:
            continue  # the thread ended between the listing and the call
        except OSError as error:
            if index == 0:
                scheduled, schedule_error = False, _reason(error)
                break
    locked, lock_error = False, ""
    if not calls.may_lock_all():
        lock_error = "memlock limit is finite and no CAP_IPC_LOCK"
    else:
        try:
            calls.lock_memory(MCL_CURRENT | MCL_FUTURE)
            locked = True
        except OSError as error:
            lock_error = _reason(error)
    return RealtimeOutcome(priority, scheduled, schedule_error, locked, lock_error)


def outcome_line(outcome: RealtimeOutcome) -> str:
    """The one log line of a request (empty for priority 0: nothing was asked)."""
    if outcome.priority <= 0:
        return ""
    memory = ("memory locked" if outcome.locked else
              f"memory not locked ({outcome.lock_error}): page faults may stall the loop, "
              f"see {DOCS}")
    if outcome.scheduled:
        return f"SCHED_FIFO {outcome.priority}, {memory}"
    return (f"could not get SCHED_FIFO {outcome.priority} ({outcome.schedule_error}): running at "
            f"normal priority: latency not protected, see {DOCS}; {memory}")


def combined_cpu_latency(requests: Iterable[int]) -> int:
    """One process's request for several nodes' [us]: the smallest one made, -1 for none."""
    made = [latency for latency in requests if latency != NO_CPU_LATENCY_REQUEST]
    return min(made, default=NO_CPU_LATENCY_REQUEST)


def request_cpu_latency(latency_us: int, open_request: Callable[[int], int] | None = None
                        ) -> CpuLatencyOutcome:
    """Hold the CPUs' wake-up latency at most ``latency_us`` [us] for this process's life
    (nothing for -1). ``open_request(latency_us)`` makes the request and returns its handle
    (default: :func:`open_cpu_latency_request`); an OSError from it is a refusal."""
    if latency_us == NO_CPU_LATENCY_REQUEST:
        return CpuLatencyOutcome(latency_us)
    if latency_us < 0:
        raise ValueError(f"CPU wake-up latency must be >= 0 us or {NO_CPU_LATENCY_REQUEST} "
                         f"(no request), got {latency_us}")
    opener = open_cpu_latency_request if open_request is None else open_request
    try:
        handle = opener(latency_us)
    except OSError as error:
        return CpuLatencyOutcome(latency_us, error=_reason(error))
    return CpuLatencyOutcome(latency_us, held=True, handle=handle)


def cpu_latency_line(outcome: CpuLatencyOutcome) -> str:
    """The one log line of a wake-up latency request (empty when none was asked)."""
    if outcome.latency_us == NO_CPU_LATENCY_REQUEST:
        return ""
    if outcome.held:
        return f"CPU wake-up latency held at <= {outcome.latency_us} us ({CPU_LATENCY_DEVICE})"
    return (f"could not hold the CPU wake-up latency at <= {outcome.latency_us} us "
            f"({outcome.error}): idle CPUs may wake late, see {DOCS}")


def open_cpu_latency_request(latency_us: int, device: Path = CPU_LATENCY_DEVICE) -> int:
    """Open ``device`` and write ``latency_us`` as the kernel reads it (a native 32-bit
    integer); returns the file descriptor, whose closing (at the latest, the process's exit)
    ends the request. Raises OSError."""
    descriptor = os.open(device, os.O_WRONLY)
    try:
        os.write(descriptor, struct.pack("=i", latency_us))
    except OSError:
        os.close(descriptor)
        raise
    return descriptor


def _reason(error: OSError) -> str:
    name = errno.errorcode.get(error.errno, "") if error.errno is not None else ""
    text = error.strerror or str(error)
    return f"{name}: {text}" if name else text


# -- the real calls ---------------------------------------------------------------------------
def _set_fifo(tid: int, priority: int) -> None:
    os.sched_setscheduler(tid, os.SCHED_FIFO, os.sched_param(priority))


def _thread_ids() -> list[int]:
    """The calling thread's id first, then the process's other threads (/proc/self/task)."""
    own = _gettid()
    try:
        others = sorted(int(entry.name) for entry in TASK_DIR.iterdir() if entry.name.isdigit())
    except OSError:
        others = []
    return [own, *(tid for tid in others if tid != own)]


def _gettid() -> int:
    return threading.get_native_id()


def _mlockall(flags: int) -> None:
    libc = ctypes.CDLL(None, use_errno=True)
    if libc.mlockall(ctypes.c_int(flags)) != 0:
        number = ctypes.get_errno()
        raise OSError(number, os.strerror(number))


def has_capability(status_text: str, bit: int) -> bool:
    """Whether the ``CapEff`` mask of a /proc/PID/status text has capability ``bit``."""
    for line in status_text.splitlines():
        if line.startswith("CapEff:"):
            return bool(int(line.split()[1], 16) >> bit & 1)
    return False


def _may_lock_all() -> bool:
    soft, _hard = resource.getrlimit(resource.RLIMIT_MEMLOCK)
    if soft == resource.RLIM_INFINITY:
        return True
    try:
        return has_capability(STATUS_FILE.read_text(), CAP_IPC_LOCK)
    except OSError:
        return False


def system_calls() -> SystemCalls:
    """The real calls of this process."""
    return SystemCalls(set_fifo=_set_fifo, thread_ids=_thread_ids, lock_memory=_mlockall,
                       may_lock_all=_may_lock_all)
