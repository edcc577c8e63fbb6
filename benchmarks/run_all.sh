#!/usr/bin/env bash
# Run every benchmark (each against a floor measured in the same run); JSON under results/.
#   bash benchmarks/run_all.sh [--quick] [--domain ID]
#   bash benchmarks/run_all.sh -h|--help
# --quick: realtime 20 s, 1 lockstep repeat. About 8 minutes on 2 cores. DDS processes use
# LOCALHOST discovery and are stopped by PID; their domains are --domain, else an exported
# ROS_DOMAIN_ID, else 30-59 (a fixed domain per benchmark).
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
usage() { sed -n '2,7p' "$0" | sed 's/^# \{0,1\}//'; }
die() { echo "run_all: $*" >&2; exit 2; }
exported_domain="${ROS_DOMAIN_ID:-}"   # before env.sh, which sets a default
repeats=3 realtime_s=60 domain=""
while [[ $# -gt 0 ]]; do
    arg="$1"; shift
    if [[ "$arg" == --*=* ]]; then set -- "${arg#*=}" "$@"; arg="${arg%%=*}"; fi
    case "$arg" in
        -h|--help) usage; exit 0 ;;
        --quick) repeats=1; realtime_s=20 ;;
        --domain) [[ $# -ge 1 && "$1" =~ ^[0-9]+$ && "$1" -le 232 ]] || die "--domain needs 0..232"
                  domain="$1"; shift ;;
        *) die "unknown argument '$arg' (see --help)" ;;
    esac
done
if [[ -z "$domain" && -n "$exported_domain" ]]; then
    [[ "$exported_domain" =~ ^[0-9]+$ && "$exported_domain" -le 232 ]] \
        || die "exported ROS_DOMAIN_ID must be 0..232, got '$exported_domain'"
    domain="$exported_domain"
fi
cd "$ROOT"
bash scripts/setup.sh >/dev/null
# shellcheck disable=SC1091
source scripts/env.sh
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
if [[ -n "$domain" ]]; then
    echo "[bench] domain $domain; listen from another terminal: source scripts/env.sh; export ROS_DOMAIN_ID=$domain; ros2 topic echo /plant_state"
fi
mkdir -p results
started=$SECONDS
python benchmarks/offline_speed.py --repeats "$repeats"
python benchmarks/cdr_codecs.py --repeats "$(( repeats * 5 ))"
python benchmarks/recorder_rate.py --domain "${domain:-38}"
python benchmarks/lockstep_throughput.py --repeats "$repeats" --domain "${domain:-30}"
python benchmarks/realtime_1khz.py --seconds "$realtime_s" --domain "${domain:-34}"
python benchmarks/realtime_implicit_250hz.py --seconds "$realtime_s" --domain "${domain:-36}"
python benchmarks/sensor_cost.py --repeats "$repeats" --domain "${domain:-44}"
python benchmarks/composed.py --repeats "$repeats" --realtime-seconds "$realtime_s" --domain "${domain:-40}"
echo "[bench] all done in $(( SECONDS - started )) s; JSON in results/"
