#!/usr/bin/env bash
# The project's test command: set-up if needed, then ruff and pytest over src/*/test and test/.
#   scripts/test.sh [PYTEST ARGS...]      e.g. scripts/test.sh -k bag -x
#   scripts/test.sh -h|--help             this text
# The tests ignore an exported ROS_DOMAIN_ID: every test module that starts ROS processes uses
# fixed domains of its own (so two modules never hear each other); run one suite at a time per
# machine (`flock /tmp/pdsr-ros-tests.lock scripts/test.sh`).
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
case "${1:-}" in -h|--help) sed -n '2,7p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;; esac
cd "$ROOT"
bash scripts/setup.sh
# shellcheck disable=SC1091
source scripts/env.sh
echo "[test] ruff check"
ruff check src test scripts benchmarks
echo "[test] pytest"
exec python -m pytest src test "$@"
