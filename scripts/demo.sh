#!/usr/bin/env bash
# The main job: the paper's variable-slope scenario (Figs 6-8) with the TSMC, and its SMC
# comparison (Figs 11-13), each through the real node graph (plant_node, slope_scheduler_node,
# tsmc_node, bag_recorder as nodes of one pdsr_bringup container over DDS; --separate: as
# separate ROS 2 processes, the same bags but slower), recorded to MCAP bags and plotted,
# then both side by side.
#
#   scripts/demo.sh [OUT_DIR] [--duration S] [--separate]   (default: runs/demo, the paper's 80 s)
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
out="$ROOT/runs/demo"
duration=()
layout=(--composed)
while [[ $# -gt 0 ]]; do
    case "$1" in
        --duration) duration=(--duration "${2:?--duration needs a value}"); shift 2 ;;
        --separate) layout=(); shift ;;
        -h|--help) sed -n '2,8p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
        -*) echo "demo: unknown option '$1'" >&2; exit 2 ;;
        *) out="$1"; shift ;;
    esac
done
if [[ -e "$out" ]]; then
    echo "demo: $out exists already; remove it or give another OUT_DIR" >&2
    exit 2
fi

bash "$ROOT/scripts/setup.sh"
# shellcheck disable=SC1091
source "$ROOT/scripts/env.sh"

bash "$ROOT/scripts/run_scenario.sh" variable_slope "${duration[@]}" "${layout[@]}" --out "$out/tsmc"
bash "$ROOT/scripts/run_scenario.sh" variable_slope_smc "${duration[@]}" "${layout[@]}" --out "$out/smc"
pdsr_plot "$out/tsmc/bag" "$out/smc/bag" --labels TSMC SMC --out "$out/comparison" >/dev/null

echo
echo "[demo] figures:"
echo "  TSMC (paper Figs 6-8):        $out/tsmc/plots/"
echo "  SMC (paper Figs 11-13):       $out/smc/plots/"
echo "  side by side:                 $out/comparison/"
echo "  metrics: $out/tsmc/metrics.json $out/smc/metrics.json $out/comparison/metrics.json"
echo "  bags (replay with bag_player): $out/tsmc/bag $out/smc/bag"
