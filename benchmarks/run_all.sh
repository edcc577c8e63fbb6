#!/usr/bin/env bash
# Run every benchmark (each against a floor measured in the same run); JSON under results/.
#   bash benchmarks/run_all.sh [--quick]      (--quick: realtime 20 s, 1 lockstep repeat)
# About 8 minutes on 2 cores. DDS processes use domains 30-59, LOCALHOST discovery, and are
# stopped by PID.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
bash scripts/setup.sh >/dev/null
# shellcheck disable=SC1091
source scripts/env.sh
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
repeats=3 realtime_s=60
[[ "${1:-}" == "--quick" ]] && { repeats=1; realtime_s=20; }
mkdir -p results
started=$SECONDS
python benchmarks/offline_speed.py --repeats "$repeats"
python benchmarks/recorder_rate.py --domain 38
python benchmarks/lockstep_throughput.py --repeats "$repeats" --domain 30
python benchmarks/realtime_1khz.py --seconds "$realtime_s" --domain 34
python benchmarks/realtime_implicit_250hz.py --seconds "$realtime_s" --domain 36
python benchmarks/sensor_cost.py --repeats "$repeats" --domain 44
python benchmarks/composed.py --repeats "$repeats" --realtime-seconds "$realtime_s" --domain 40
echo "[bench] all done in $(( SECONDS - started )) s; JSON in results/"
