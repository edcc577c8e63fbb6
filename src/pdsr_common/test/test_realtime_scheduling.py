"""Realtime scheduling: the request's decisions and log line with fake system calls, and one
real request in a child process checked against the kernel's own view (no rclpy)."""

from __future__ import annotations

import errno
import json
import os
import subprocess
import sys

import pytest
from pdsr_common.realtime_scheduling import (
    CPU_LATENCY_DEVICE,
    MCL_CURRENT,
    MCL_FUTURE,
    CpuLatencyOutcome,
    RealtimeOutcome,
    SystemCalls,
    combined_cpu_latency,
    cpu_latency_line,
    has_capability,
    node_priority,
    open_cpu_latency_request,
    outcome_line,
    recorder_priority,
    request_cpu_latency,
    request_realtime,
)

DOCS_HINT = "see docs/reliability.md"


class FakeSystem:
    """Records the calls; refuses what it is told to."""

    def __init__(self, threads=(101, 102, 103), refuse_fifo: OSError | None = None,
                 refuse_lock: OSError | None = None, may_lock: bool = True,
                 gone: frozenset[int] = frozenset()) -> None:
        self.threads = threads
        self.refuse_fifo = refuse_fifo
        self.refuse_lock = refuse_lock
        self.may_lock = may_lock
        self.gone = gone
        self.fifo: list[tuple[int, int]] = []
        self.locks: list[int] = []

    def set_fifo(self, tid: int, priority: int) -> None:
        if tid in self.gone:
            raise ProcessLookupError(errno.ESRCH, "No such process")
        if self.refuse_fifo is not None:
            raise self.refuse_fifo
        self.fifo.append((tid, priority))

    def lock_memory(self, flags: int) -> None:
        if self.refuse_lock is not None:
            raise self.refuse_lock
        self.locks.append(flags)

    def calls(self) -> SystemCalls:
        return SystemCalls(set_fifo=self.set_fifo, thread_ids=lambda: self.threads,
                           lock_memory=self.lock_memory, may_lock_all=lambda: self.may_lock)


def test_permitted_every_thread_gets_fifo_and_memory_is_locked_current_and_future():
    fake = FakeSystem()
    outcome = request_realtime(50, fake.calls())
    assert fake.fifo == [(101, 50), (102, 50), (103, 50)]
    assert fake.locks == [1 | 2] == [MCL_CURRENT | MCL_FUTURE]
    assert outcome == RealtimeOutcome(50, scheduled=True, locked=True)
    assert outcome_line(outcome) == "SCHED_FIFO 50, memory locked"


def test_refused_is_one_line_saying_normal_priority_and_where_to_read():
    fake = FakeSystem(refuse_fifo=PermissionError(errno.EPERM, "Operation not permitted"))
    outcome = request_realtime(50, fake.calls())
    assert not outcome.scheduled and fake.fifo == []
    line = outcome_line(outcome)
    assert line.startswith("could not get SCHED_FIFO 50 (EPERM: Operation not permitted): "
                           "running at normal priority: latency not protected, " + DOCS_HINT)
    assert "\n" not in line


def test_memory_lock_refused_keeps_the_priority_and_says_so():
    fake = FakeSystem(refuse_lock=OSError(errno.ENOMEM, "Cannot allocate memory"))
    outcome = request_realtime(40, fake.calls())
    assert outcome.scheduled and not outcome.locked
    assert outcome_line(outcome) == ("SCHED_FIFO 40, memory not locked (ENOMEM: Cannot allocate "
                                     "memory): page faults may stall the loop, " + DOCS_HINT)


def test_a_finite_memlock_limit_is_not_locked_against():
    # MCL_FUTURE under a finite limit would make later allocations fail: not attempted.
    fake = FakeSystem(may_lock=False)
    outcome = request_realtime(50, fake.calls())
    assert outcome.scheduled and not outcome.locked and fake.locks == []
    assert "memlock limit is finite" in outcome_line(outcome)


def test_priority_zero_asks_for_nothing_and_logs_nothing():
    fake = FakeSystem()
    outcome = request_realtime(0, fake.calls())
    assert fake.fifo == [] and fake.locks == []
    assert outcome_line(outcome) == ""


def test_a_thread_that_ended_is_skipped_but_a_refusal_for_the_caller_is_not():
    fake = FakeSystem(gone=frozenset({102}))
    assert request_realtime(10, fake.calls()).scheduled
    assert fake.fifo == [(101, 10), (103, 10)]


def test_priority_above_99_is_an_error():
    with pytest.raises(ValueError, match=r"1\.\.99"):
        request_realtime(100, FakeSystem().calls())


def test_only_realtime_mode_asks_and_the_recorder_asks_for_less():
    assert node_priority("realtime", 50) == 50
    assert node_priority("lockstep", 50) == 0
    assert recorder_priority(50, 10) == 40
    assert recorder_priority(10, 10) == 0  # no priority >= 1 left below the control path
    assert recorder_priority(0, 10) == 0
    assert recorder_priority(5, 0) == 5


def test_capability_bits_from_a_status_text():
    # CapEff of a root shell (all 41 bits) and of a plain user (none).
    assert has_capability("Name:\tx\nCapEff:\t000001ffffffffff\n", 14)
    assert not has_capability("CapEff:\t0000000000000000\n", 14)
    assert has_capability("CapEff:\t0000000000004000\n", 14)  # 1 << 14 only
    assert not has_capability("CapEff:\t0000000000004000\n", 23)
    assert not has_capability("no such line", 14)


CHILD = """
import json, os, threading
from pdsr_common.realtime_scheduling import outcome_line, request_realtime, system_calls
started = threading.Event()
worker = threading.Thread(target=started.wait, daemon=True)
worker.start()
outcome = request_realtime(7, system_calls())
status = open('/proc/self/status').read()
locked_kb = next(int(line.split()[1]) for line in status.splitlines() if line.startswith('VmLck'))
print(json.dumps({'scheduled': outcome.scheduled, 'locked': outcome.locked,
                  'line': outcome_line(outcome), 'policy': os.sched_getscheduler(0),
                  'priority': os.sched_getparam(0).sched_priority,
                  'worker_policy': os.sched_getscheduler(worker.native_id),
                  'locked_kb': locked_kb}))
started.set()
"""


def test_a_real_request_is_what_the_kernel_then_reports():
    # In a child process: the test process itself must not become a realtime task.
    result = subprocess.run([sys.executable, "-c", CHILD], capture_output=True, text=True,
                            timeout=60, check=True)
    seen = json.loads(result.stdout)
    if seen["scheduled"]:
        assert seen["policy"] == seen["worker_policy"] == os.SCHED_FIFO
        assert seen["priority"] == 7
        assert seen["line"].startswith("SCHED_FIFO 7, ")
    else:  # an unprivileged machine: refused, and the kernel agrees
        assert seen["policy"] == seen["worker_policy"] == os.SCHED_OTHER
        assert seen["line"].startswith("could not get SCHED_FIFO 7 (")
    if seen["locked"]:
        assert seen["locked_kb"] > 0 and "memory locked" in seen["line"]
    else:
        assert "memory not locked" in seen["line"]


# -- the CPU wake-up latency request ----------------------------------------------------------
def test_no_latency_request_opens_nothing_and_logs_nothing():
    def opener(_latency_us: int) -> int:
        raise AssertionError("opened although -1 asks for nothing")

    outcome = request_cpu_latency(-1, opener)
    assert outcome == CpuLatencyOutcome(-1) and cpu_latency_line(outcome) == ""
    with pytest.raises(ValueError, match="-1"):
        request_cpu_latency(-2, opener)


def test_a_process_of_several_nodes_asks_for_the_smallest_latency_any_asks_for():
    assert combined_cpu_latency([-1, 50, 0, 20]) == 0
    assert combined_cpu_latency([-1, 50]) == 50
    assert combined_cpu_latency([-1, -1]) == -1
    assert combined_cpu_latency([]) == -1


def test_a_held_latency_keeps_its_handle_and_says_so():
    opened: list[int] = []

    def opener(latency_us: int) -> int:
        opened.append(latency_us)
        return 42

    outcome = request_cpu_latency(0, opener)
    assert opened == [0] and outcome.held and outcome.handle == 42
    assert cpu_latency_line(outcome) == "CPU wake-up latency held at <= 0 us (/dev/cpu_dma_latency)"


def test_a_refused_latency_is_one_warning_line_and_the_run_goes_on():
    def opener(_latency_us: int) -> int:
        raise PermissionError(errno.EACCES, "Permission denied")

    outcome = request_cpu_latency(10, opener)
    assert not outcome.held and outcome.handle is None
    assert cpu_latency_line(outcome) == (
        "could not hold the CPU wake-up latency at <= 10 us (EACCES: Permission denied): idle "
        "CPUs may wake late, " + DOCS_HINT)


def test_the_request_is_the_32_bit_integer_the_kernel_reads(tmp_path):
    # The kernel takes a native 32-bit value (or a hex string); 100 us = 0x64.
    device = tmp_path / "cpu_dma_latency"
    device.write_bytes(b"")
    descriptor = open_cpu_latency_request(100, device)
    os.close(descriptor)
    expected = b"\x64\x00\x00\x00" if sys.byteorder == "little" else b"\x00\x00\x00\x64"
    assert device.read_bytes() == expected
    with pytest.raises(OSError):
        open_cpu_latency_request(100, tmp_path / "missing")


LATENCY_CHILD = """
import json, struct, sys
from pdsr_common.realtime_scheduling import (CPU_LATENCY_DEVICE, cpu_latency_line,
                                             request_cpu_latency)
outcome = request_cpu_latency(int(sys.argv[1]))
held = None
if outcome.held:  # the kernel's aggregate request while this one is open
    with open(CPU_LATENCY_DEVICE, 'rb') as device:
        held = struct.unpack('=i', device.read(4))[0]
print(json.dumps({'held': outcome.held, 'line': cpu_latency_line(outcome), 'aggregate': held}))
"""
HARMLESS_LATENCY_US = 1_500_000_000
"""A request far above any idle state's exit latency: it changes no CPU's behaviour."""


def test_a_real_latency_request_is_what_the_kernel_then_holds():
    if not CPU_LATENCY_DEVICE.exists():
        pytest.skip(f"{CPU_LATENCY_DEVICE} does not exist on this kernel")
    result = subprocess.run([sys.executable, "-c", LATENCY_CHILD, str(HARMLESS_LATENCY_US)],
                            capture_output=True, text=True, timeout=60, check=True)
    seen = json.loads(result.stdout)
    if seen["held"]:  # the aggregate is the smallest request of all processes, ours included
        assert seen["aggregate"] <= HARMLESS_LATENCY_US
        assert seen["line"].startswith(f"CPU wake-up latency held at <= {HARMLESS_LATENCY_US}")
    else:  # not permitted here: the device refused the opening
        assert not os.access(CPU_LATENCY_DEVICE, os.W_OK)
        assert seen["line"].startswith("could not hold the CPU wake-up latency")
