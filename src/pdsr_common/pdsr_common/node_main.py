"""A node process's ``main()``: one start-up and shut-down sequence and one exit-code policy.

Every pdsr node's ``main`` is ``run_node(NodeClass, NODE_NAME, args)`` (plus, where needed, its
own spin step or clean-up): ``rclpy.init``, construct, spin until done or Ctrl-C/SIGTERM,
destroy, ``rclpy.try_shutdown``. Exit codes (the same for every node):

- :data:`EXIT_OK` (0): finished or stopped by Ctrl-C/SIGTERM;
- :data:`EXIT_FAILURE` (1): the node stopped on an error of the run (``spin`` returned it, or one
  of ``failures`` was raised: logged as one FATAL line);
- :data:`EXIT_BAD_PARAMETER` (2): a parameter was refused at start
  (:class:`pdsr_common.ros_parameters.ParameterError`: one FATAL line "refusing to start: ..."),
  or a ``--params-file`` names no file (one line naming it and the current folder, before rcl
  would fail with a traceback).

During the spin, :func:`frozen_heap` keeps every object made before it (imports, the node) out
of the cyclic garbage collector's view, so that its collections during the run scan only what
the run makes (docs/performance.md).

Stopping (docs/reliability.md, "Stopping a node"): rclpy's own signal handlers are not
installed; SIGINT and SIGTERM raise ``KeyboardInterrupt`` (and set the event the default spin
stops on), so the context stays valid after a stop. Then every reliable publisher of the node is
flushed: :func:`flush_publishers` waits up to ``FLUSH_TIMEOUT_S`` for its subscribers (a
recorder) to acknowledge the last samples, which a writer deleted at once would take with it.
Once the node's own work is over (the flush and ``cleanup``), both signals get their default
action, so a further SIGINT or SIGTERM ends the process at once. The middleware teardown
(``destroy_node``, which deletes the DDS participant, and ``rclpy.try_shutdown``) then gets
``TEARDOWN_DEADLINE_S`` (a timer thread: exit with the run's code) and at most
``TEARDOWN_HARD_DEADLINE_S``, enforced by :mod:`faulthandler`'s watchdog thread, which needs
no GIL (rclpy's calls into rcl hold it, so a Python timer cannot run while one hangs): it
prints every thread's stack and exits with 1.
"""

from __future__ import annotations

import faulthandler
import gc
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import TypeVar

import rclpy
from rclpy.context import Context
from rclpy.duration import Duration
from rclpy.executors import ExternalShutdownException
from rclpy.logging import get_logger
from rclpy.node import Node
from rclpy.qos import ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions

from pdsr_common.config_files import check_parameter_files
from pdsr_common.parameter_spec import ParameterSpec
from pdsr_common.rclpy_compat import release_sigint_guards
from pdsr_common.realtime_scheduling import (
    NO_CPU_LATENCY_REQUEST,
    REALTIME_MODE,
    CpuLatencyOutcome,
    RealtimeOutcome,
    SystemCalls,
    cpu_latency_line,
    outcome_line,
    request_cpu_latency,
    request_realtime,
    system_calls,
)
from pdsr_common.ros_parameters import ParameterError
from pdsr_common.run_parameters import CPU_LATENCY_US, MODE, REALTIME_PRIORITY
from pdsr_common.spinning import spin_until_shutdown

EXIT_OK = 0
EXIT_FAILURE = 1
EXIT_BAD_PARAMETER = 2

NodeT = TypeVar("NodeT", bound=Node)

REALTIME_PRIORITY_ATTRIBUTE = "realtime_priority"
"""A node attribute that overrides the SCHED_FIFO priority :func:`requested_priority` finds in
its parameters (the recorder's lower one; 0 in a container)."""

FLUSH_TIMEOUT_S = 3.5
"""Longest wait at a stop for the reliable subscribers to acknowledge the node's last samples
[s]: a repair of samples a loaded subscriber dropped waits for the writer's next heartbeat
(docs/reliability.md, "Stopping a node"). Within run_scenario.sh's grace for the nodes."""
FLUSH_SLICE_S = 0.1
"""Longest single wait of the flush [s]: how soon a second Ctrl-C ends it."""
TEARDOWN_DEADLINE_S = 1.2
"""Longest ``destroy_node`` + ``rclpy.try_shutdown`` after the node's work has ended [s]; past
it a timer thread ends the process with the run's own exit code (when it can get the GIL)."""
TEARDOWN_HARD_DEADLINE_S = 1.5
"""Past this [s], faulthandler's watchdog (no GIL needed) prints every thread's stack and ends
the process with exit code 1: a teardown stuck in a GIL-holding call. Within run_scenario.sh's
grace after SIGINT, with the spin's wake-up and the flush."""


def ros_args_values(argv: Sequence[str], options: Sequence[str]) -> list[str]:
    """The values that follow any of ``options`` (e.g. ``--params-file``) inside the
    ``--ros-args ... [--]`` parts of ``argv``, in order."""
    values = []
    in_ros_args = False
    items = list(argv)
    for index, item in enumerate(items):
        if item == "--ros-args":
            in_ros_args = True
        elif item == "--":
            in_ros_args = False
        elif in_ros_args and item in options and index + 1 < len(items):
            values.append(items[index + 1])
    return values


def params_files(argv: Sequence[str]) -> list[str]:
    """The ``--params-file`` arguments after ``--ros-args``, in order."""
    return ros_args_values(argv, ("--params-file",))


def check_params_files(argv: Sequence[str], name: str) -> bool:
    """Check the ``--params-file`` files of ``argv`` with the loader pdsr_offline uses
    (:func:`pdsr_common.config_files.check_parameter_files`) before rcl reads them: False after
    one FATAL line naming the file (YAML error with its line, unknown key, refused value);
    an empty file is a WARN line."""
    logger = get_logger(name)
    try:
        _merged, warnings = check_parameter_files(params_files(argv))
    except (ValueError, OSError) as error:
        logger.fatal(f"refusing to start: {error}")
        return False
    for warning in warnings:
        logger.warn(warning)
    return True


def missing_params_files(argv: Sequence[str], cwd: str | os.PathLike[str] = ".") -> list[str]:
    """The ``--params-file`` arguments (after ``--ros-args``) that name no file.

    A relative path is taken from ``cwd`` (the current folder), as rcl does."""
    return [name for name in params_files(argv)
            if not (Path(name) if Path(name).is_absolute() else Path(cwd) / name).is_file()]


@contextmanager
def frozen_heap() -> Iterator[None]:
    """Around a spin: collect once, then move every live object to the collector's permanent
    generation; give them back when the block ends (shut-down collects as it always did).

    A node process imports rclpy, numpy, numba and rosbags (a heap of some 10^5-10^6 objects)
    before its first step; Python's full collections scan all of it, which cost ~9 % of the
    composed lockstep loop in the profile. Frozen objects are still freed by reference
    counting; reference cycles among them wait for the end of the block."""
    gc.collect()
    gc.freeze()
    try:
        yield
    finally:
        gc.unfreeze()


def requested_priority(node: object) -> int:
    """The SCHED_FIFO priority ``node`` asks for: its :data:`REALTIME_PRIORITY_ATTRIBUTE` if it
    has one, else ``realtime.priority`` in realtime ``mode`` (both declared), else 0 (none)."""
    explicit = getattr(node, REALTIME_PRIORITY_ATTRIBUTE, None)
    if explicit is not None:
        return int(explicit)
    priority = _in_realtime_mode(node, REALTIME_PRIORITY)
    return 0 if priority is None else int(priority)


def requested_cpu_latency(node: object) -> int:
    """The CPU wake-up latency [us] ``node`` asks for: ``realtime.cpu_latency_us`` in realtime
    ``mode`` (both declared), else -1 (no request)."""
    latency = _in_realtime_mode(node, CPU_LATENCY_US)
    return NO_CPU_LATENCY_REQUEST if latency is None else int(latency)


def _in_realtime_mode(node: object, spec: ParameterSpec) -> object | None:
    """The value of ``spec`` when ``node`` declares it and ``mode`` and runs in realtime mode,
    else None."""
    has_parameter = getattr(node, "has_parameter", None)
    if (has_parameter is None or not has_parameter(MODE.name) or not has_parameter(spec.name)
            or str(node.get_parameter(MODE.name).value) != REALTIME_MODE):
        return None
    return node.get_parameter(spec.name).value


def apply_cpu_latency(latency_us: int, logger,
                      open_request: Callable[[int], int] | None = None) -> CpuLatencyOutcome:
    """Hold the CPUs' wake-up latency at most ``latency_us`` for this process (nothing for
    -1; held until the process exits) and log the one line of the outcome: info when held,
    else a warning."""
    outcome = request_cpu_latency(latency_us, open_request)
    line = cpu_latency_line(outcome)
    if line:
        (logger.info if outcome.held else logger.warn)(line)
    return outcome


def apply_realtime_priority(priority: int, logger, calls: SystemCalls | None = None
                            ) -> RealtimeOutcome:
    """Ask for SCHED_FIFO ``priority`` and locked memory for this process (nothing for 0) and
    log the one line of the outcome: info when both were granted, else a warning
    (docs/reliability.md, "Realtime scheduling")."""
    outcome = request_realtime(priority, calls if calls is not None else system_calls())
    line = outcome_line(outcome)
    if line:
        (logger.info if outcome.scheduled and outcome.locked else logger.warn)(line)
    return outcome


def run_node(
    make_node: Callable[[], NodeT],
    name: str,
    args: list[str] | None = None,
    *,
    spin: Callable[[NodeT], int | None] | None = None,
    failures: tuple[type[Exception], ...] = (),
    cleanup: Callable[[NodeT], None] | None = None,
) -> int:
    """Run one node process and return its exit code (see the module docstring).

    ``make_node`` is called after ``rclpy.init(args=args)``; ``name`` is the logger name of the
    FATAL line when construction fails. ``spin(node)`` replaces the default
    ``spin_until_shutdown(node)`` and may return an exit code (``None``: :data:`EXIT_OK`).
    ``failures``: exception types (besides :class:`ParameterError`) that end the process with
    one FATAL line and :data:`EXIT_FAILURE` instead of a traceback. ``cleanup(node)`` runs
    before ``destroy_node`` whenever the node was constructed, also after an error.
    """
    argv = sys.argv if args is None else args
    missing = missing_params_files(argv)
    if missing:
        # rcl would fail inside rclpy.init with a traceback; say it in one line instead.
        print(f"{name}: --params-file {missing[0]}: no such file (a relative path is taken from "
              f"the current folder, {os.getcwd()})", file=sys.stderr)
        return EXIT_BAD_PARAMETER
    if not check_params_files(argv, name):
        return EXIT_BAD_PARAMETER
    node: NodeT | None = None
    code = EXIT_OK
    stop_received, restore_stop_signals = _record_stop_signals()
    try:
        # In the try: Ctrl-C while it runs is a clean stop too. rclpy's handlers would shut the
        # context down, and with it the publishers a stop flushes.
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
        node = make_node()
        # After construction: the DDS threads exist and get the priority too.
        apply_realtime_priority(requested_priority(node), get_logger(name))
        apply_cpu_latency(requested_cpu_latency(node), get_logger(name))
        with frozen_heap():
            if stop_received.is_set():
                pass  # Ctrl-C came during start-up and its KeyboardInterrupt was lost
            elif spin is None:
                spin_until_shutdown(node, done=stop_received.is_set)
            else:
                result = spin(node)
                if result is not None:
                    code = result
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except ParameterError as error:
        get_logger(name).fatal(f"refusing to start: {error}")
        code = EXIT_BAD_PARAMETER
    except failures as error:
        get_logger(name).fatal(f"error: {error}")
        code = EXIT_FAILURE
    finally:
        try:
            if node is not None:
                _flush_at_stop(node, get_logger(name))
            if node is not None and cleanup is not None:
                cleanup(node)
        finally:
            # The node's own work is done (the recorder's bag is closed): what is left is the
            # middleware's teardown, which must not keep a stopped process alive.
            restore_signals = _signals_stop_the_process(getattr(node, "context", None))
            timer = _exit_after(TEARDOWN_DEADLINE_S, name, code)
            _dump_and_exit_after(TEARDOWN_HARD_DEADLINE_S)
            try:
                if node is not None:
                    node.destroy_node()
                rclpy.try_shutdown()
            finally:
                timer.cancel()
                faulthandler.cancel_dump_traceback_later()
                restore_signals()
                restore_stop_signals()
    return code


def flush_publishers(node: Node, timeout_s: float) -> list[str]:
    """Wait until the subscribers of every reliable publisher of ``node`` acknowledged all its
    samples, ``timeout_s`` [s] in all; returns the topics still unacknowledged then."""
    deadline = time.monotonic() + timeout_s
    unacknowledged = []
    for publisher in list(getattr(node, "publishers", ())):
        if publisher.qos_profile.reliability != ReliabilityPolicy.RELIABLE:
            continue
        # In slices: a signal's handler runs between two of them, not during a wait in C.
        while not publisher.wait_for_all_acked(Duration(seconds=min(
                FLUSH_SLICE_S, max(deadline - time.monotonic(), 0.0)))):
            if time.monotonic() >= deadline:
                unacknowledged.append(publisher.topic_name)
                break
    return unacknowledged


def _flush_at_stop(node: Node, logger) -> None:
    """:func:`flush_publishers` with ``FLUSH_TIMEOUT_S`` while the context is valid; one warning
    names what was not acknowledged; a second Ctrl-C ends the wait."""
    context = getattr(node, "context", None)
    if context is None or not context.ok():
        return
    try:
        unacknowledged = flush_publishers(node, FLUSH_TIMEOUT_S)
    except KeyboardInterrupt:
        return
    if unacknowledged:
        logger.warn(f"subscribers did not acknowledge the last samples of "
                    f"{', '.join(unacknowledged)} within {FLUSH_TIMEOUT_S:g} s")


def _exit_after(seconds: float, name: str, code: int) -> threading.Timer:
    """A started daemon timer that ends the process with ``code`` after ``seconds`` (it runs
    only when it can take the GIL: :func:`_dump_and_exit_after` covers the other case)."""

    def give_up() -> None:
        print(f"[{name}] middleware teardown did not finish within {seconds:g} s; exiting",
              file=sys.stderr, flush=True)
        os._exit(code)

    timer = threading.Timer(seconds, give_up)
    timer.daemon = True
    timer.start()
    return timer


def _record_stop_signals() -> tuple[threading.Event, Callable[[], None]]:
    """Make SIGINT and SIGTERM set the returned event and raise ``KeyboardInterrupt``; returns
    the event and the function that puts the previous handlers back.

    As Python's default SIGINT handler, also in a process that inherited SIGINT ignored (a
    background command of a shell without job control); the default spin stops on the event
    too, so the stop holds where library code swallows the exception (docs/reliability.md,
    "Stopping a node"). Off the main thread nothing changes."""
    received = threading.Event()
    if threading.current_thread() is not threading.main_thread():
        return received, lambda: None

    def on_stop(_signum: int, _frame: object) -> None:
        received.set()
        raise KeyboardInterrupt

    previous = {number: signal.signal(number, on_stop)
                for number in (signal.SIGINT, signal.SIGTERM)}

    def restore() -> None:
        for number, handler in previous.items():
            signal.signal(number, handler if handler is not None else signal.SIG_DFL)

    return received, restore


def _signals_stop_the_process(context: Context | None) -> Callable[[], None]:
    """Uninstall rclpy's SIGINT/SIGTERM handlers and give both signals their default action
    (terminate); returns the function that puts the Python handlers of before back. Then the
    SIGINT guard conditions of ``context``'s loops can go (:func:`release_sigint_guards`).

    Off the main thread (where Python cannot set handlers) nothing changes."""
    if threading.current_thread() is not threading.main_thread():
        return lambda: None
    from rclpy.signals import uninstall_signal_handlers

    if context is None:
        uninstall_signal_handlers()
    else:
        release_sigint_guards(context)  # uninstalls them first
    previous = {number: signal.signal(number, signal.SIG_DFL)
                for number in (signal.SIGINT, signal.SIGTERM)}

    def restore() -> None:
        for number, handler in previous.items():
            signal.signal(number, handler if handler is not None else signal.SIG_DFL)

    return restore


def _dump_and_exit_after(seconds: float) -> None:
    """Arm faulthandler's watchdog: after ``seconds`` it prints "Timeout (...)!" and every
    thread's stack to stderr and ends the process with exit code 1 (cancel with
    ``faulthandler.cancel_dump_traceback_later``)."""
    print_to = sys.stderr if _has_fileno(sys.stderr) else sys.__stderr__
    if not _has_fileno(print_to):
        return  # no file descriptor to print to (an embedding host): no watchdog
    faulthandler.dump_traceback_later(seconds, exit=True, file=print_to)


def _has_fileno(stream) -> bool:
    try:
        stream.fileno()
    except (AttributeError, OSError, ValueError):
        return False
    return True
