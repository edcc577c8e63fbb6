#!/usr/bin/env bash
# The main job: the paper's variable-slope scenario (Figs 6-8) with the TSMC, and its SMC
# comparison (Figs 11-13), each through the real node graph (plant_node, slope_scheduler_node,
# tsmc_node, bag_recorder as nodes of one pdsr_bringup container over DDS; --separate: as
# separate ROS 2 processes, the same bags but slower), recorded to MCAP bags and plotted,
# then both side by side.
#
#   scripts/demo.sh [OUT_DIR | --out DIR] [--duration S] [--domain ID] [--separate] [-h|--help]
#
# Default: runs/demo, the paper's 80 s. Options in any order (`--opt VALUE` or `--opt=VALUE`).
# The ROS domain is --domain, else an exported ROS_DOMAIN_ID, else one of each run's own.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
usage() { sed -n '8,11p' "$0" | sed 's/^# \{0,1\}//'; }
die() { echo "demo: $*" >&2; exit 2; }
exported_domain="${ROS_DOMAIN_ID:-}"   # before env.sh, which sets a default
out="" duration=() domain=() layout=(--composed)
while [[ $# -gt 0 ]]; do
    arg="$1"; shift
    if [[ "$arg" == --*=* ]]; then set -- "${arg#*=}" "$@"; arg="${arg%%=*}"; fi
    case "$arg" in
        -h|--help) usage; exit 0 ;;
        --separate) layout=() ;;
        --duration|--out|--domain)
            [[ $# -ge 1 && "$1" != --* ]] || die "$arg needs a value"
            case "$arg" in
                --duration) duration=(--duration "$1") ;;
                --domain) domain=(--domain "$1") ;;
                --out) [[ -z "$out" ]] || die "one output folder only"; out="$1" ;;
            esac
            shift ;;
        -*) die "unknown option '$arg' (see --help)" ;;
        *) [[ -z "$out" ]] || die "one output folder only, got '$out' and '$arg'"; out="$arg" ;;
    esac
done
out="${out:-$ROOT/runs/demo}"
[[ ${#domain[@]} -gt 0 || -z "$exported_domain" ]] || domain=(--domain "$exported_domain")
if [[ -e "$out" ]]; then
    die "$out exists already; remove it or give another OUT_DIR"
fi

bash "$ROOT/scripts/setup.sh"
# shellcheck disable=SC1091
source "$ROOT/scripts/env.sh"

# A run that completed degraded (run_scenario.sh exit 3: a realtime run whose health gate
# failed) does not stop the others; the script then exits 3 too. Any other failure stops it.
degraded=()
run_scenario() {
    local code=0
    bash "$ROOT/scripts/run_scenario.sh" "$@" || code=$?
    if [[ $code == 3 ]]; then degraded+=("$1"); elif [[ $code != 0 ]]; then exit "$code"; fi
}
run_scenario variable_slope "${duration[@]}" "${domain[@]}" "${layout[@]}" --out "$out/tsmc"
run_scenario variable_slope_smc "${duration[@]}" "${domain[@]}" "${layout[@]}" --out "$out/smc"
pdsr_plot "$out/tsmc/bag" "$out/smc/bag" --labels "variable_slope TSMC" "variable_slope SMC" --out "$out/comparison" >/dev/null

echo
echo "[demo] figures:"
echo "  TSMC (paper Figs 6-8):        $out/tsmc/plots/"
echo "  SMC (paper Figs 11-13):       $out/smc/plots/"
echo "  side by side:                 $out/comparison/"
echo "  metrics: $out/tsmc/metrics.json $out/smc/metrics.json $out/comparison/metrics.json"
echo "  bags (replay with ros2 bag play): $out/tsmc/bag $out/smc/bag"
if [[ ${#degraded[@]} -gt 0 ]]; then
    echo "[demo] completed, degraded (exit 3): ${degraded[*]}; see the realtime summaries above" >&2
    exit 3
fi
