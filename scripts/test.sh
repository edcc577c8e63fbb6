#!/usr/bin/env bash
# The project's test command: set-up if needed, then ruff and pytest over src/*/test and test/.
#   scripts/test.sh [--fast] [PYTEST ARGS...]   e.g. scripts/test.sh -k bag -x
#   scripts/test.sh -h|--help                   this text
#   --fast   the fast tier: unit tests only, without the slow ones (-m "not ros and not slow":
#            no DDS process or context, no test that takes seconds); about 3 minutes of CPU
#            (measured: docs/testing.md)
# Each test claims a ROS domain of its own (pdsr_common.testing: an flock per domain), so an
# exported ROS_DOMAIN_ID is ignored and concurrent runs never hear each other; on a shared
# machine still run one suite at a time for the CPU: flock /tmp/pdsr-ros-tests.lock scripts/test.sh
# The full run also repeats the node tests with rclpy's executor (PDSR_SPIN=executor).
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
case "${1:-}" in -h|--help) sed -n '2,10p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;; esac
cd "$ROOT"
fast=0
if [[ "${1:-}" == "--fast" ]]; then fast=1; shift; fi
bash scripts/setup.sh
# shellcheck disable=SC1091
source scripts/env.sh
echo "[test] ruff check"
ruff check src test scripts benchmarks
if [[ $fast == 1 ]]; then
    echo "[test] pytest (fast tier: -m 'not ros and not slow')"
    exec python -m pytest src test -m "not ros and not slow" "$@"
fi
echo "[test] pytest"
python -m pytest src test "$@"
echo "[test] node tests again with PDSR_SPIN=executor"
PDSR_SPIN=executor python -m pytest src/pdsr_sim/test/test_nodes.py \
    src/pdsr_control/test/test_tsmc_node.py test/test_executables.py "$@"
