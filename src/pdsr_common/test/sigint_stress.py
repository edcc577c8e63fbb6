"""Stop a node by SIGINT many times in one process, as a recorder stops: the spin ends on the
signal while rclpy's signal thread is still handling it, then the clean-up allocates.

Exit code 0 if every stop was clean; a use-after-free of a SIGINT guard condition ends the
process with SIGSEGV instead (docs/reliability.md, "Stopping a node"). Usage:
``sigint_stress.py STOPS``.
"""

from __future__ import annotations

import os
import signal
import sys

from pdsr_common.node_main import EXIT_OK, run_node
from pdsr_common.spinning import spin_until_shutdown
from rclpy.node import Node

ALLOCATIONS = 2000
"""Small objects the clean-up makes (the recorder's metadata dump does the like)."""


def signal_self() -> bool:
    os.kill(os.getpid(), signal.SIGINT)
    return False


def main(stops: int) -> int:
    for stop in range(stops):
        code = run_node(
            lambda: Node("sigint_stress"), "sigint_stress", [],
            spin=lambda node: spin_until_shutdown(node, done=signal_self),
            cleanup=lambda node: [bytes(64) for _ in range(ALLOCATIONS)],
        )
        if code != EXIT_OK:
            print(f"stop {stop}: exit code {code}", file=sys.stderr)
            return 1
    print(f"{stops} clean stops")
    return 0


if __name__ == "__main__":
    sys.exit(main(int(sys.argv[1])))
