#!/usr/bin/env bash
# Run one of the paper's scenarios through the real node graph: plant_node, slope_scheduler_node,
# tsmc_node and bag_recorder as separate ROS 2 processes over DDS (or, with --composed, as nodes of
# one pdsr_bringup container process, still over DDS), recorded to an MCAP bag, then plotted and
# measured with pdsr_plot.
#
#   scripts/run_scenario.sh NAME|PATH [--duration S] [--mode lockstep|realtime]
#                           [--controller tsmc|smc] [--out DIR] [--domain ID] [--composed]
#
# NAME is a file of config/scenarios/ (without .yaml) or a path to a scenario file.
# Output: DIR/bag/, DIR/plots/*.png, DIR/metrics.json, DIR/logs/*.log, DIR/parameters.yaml.
# Each node is resolved through the ament index as `ros2 run` does (scripts/ros2_run.sh) and
# gets the same --params-file layering as pdsr_offline (docs/architecture.md).
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
usage() { sed -n '6,8p' "$0" | sed 's/^# \{0,1\}//' >&2; exit 2; }
die() { echo "run_scenario: $*" >&2; exit 2; }

[[ $# -ge 1 ]] || usage
scenario="$1"; shift
duration="" mode="" controller="" out="" domain="" composed=0
while [[ $# -gt 0 ]]; do
    case "$1" in
        --duration) duration="${2:?--duration needs a value}"; shift 2 ;;
        --mode) mode="${2:?--mode needs a value}"; shift 2 ;;
        --controller) controller="${2:?--controller needs a value}"; shift 2 ;;
        --out) out="${2:?--out needs a value}"; shift 2 ;;
        --domain) domain="${2:?--domain needs a value}"; shift 2 ;;
        --composed) composed=1; shift ;;
        -h|--help) usage ;;
        *) die "unknown argument '$1'" ;;
    esac
done

if [[ -f "$scenario" ]]; then
    scenario_file="$(cd "$(dirname "$scenario")" && pwd)/$(basename "$scenario")"
    name="$(basename "$scenario" .yaml)"
elif [[ -f "$ROOT/config/scenarios/$scenario.yaml" ]]; then
    scenario_file="$ROOT/config/scenarios/$scenario.yaml"
    name="$scenario"
else
    die "no scenario '$scenario' (known: $(cd "$ROOT/config/scenarios" && ls -- *.yaml | sed 's/\.yaml$//' | tr '\n' ' '))"
fi
[[ -z "$duration" || "$duration" =~ ^[0-9]+([.][0-9]+)?$ ]] || die "--duration must be a positive number of seconds, got '$duration'"
[[ -z "$mode" || "$mode" == lockstep || "$mode" == realtime ]] || die "--mode must be lockstep or realtime, got '$mode'"
[[ -z "$controller" || "$controller" == tsmc || "$controller" == smc ]] || die "--controller must be tsmc or smc, got '$controller'"
[[ -z "$domain" || ( "$domain" =~ ^[0-9]+$ && "$domain" -le 232 ) ]] || die "--domain must be 0..232, got '$domain'"
out="${out:-$ROOT/runs/$name${controller:+-$controller}}"
[[ ! -e "$out/bag" ]] || die "$out/bag exists already; choose another --out or remove it"

bash "$ROOT/scripts/setup.sh" >/dev/null
# shellcheck disable=SC1091
source "$ROOT/scripts/env.sh"
# A domain of the run's own, so that parallel runs don't hear each other.
export ROS_DOMAIN_ID="${domain:-$(( 10 + $$ % 90 ))}"
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST

mkdir -p "$out/logs" "$out/plots"
out="$(cd "$out" && pwd)"
overrides="$out/overrides.yaml"
{
    echo "# Command-line overrides of scripts/run_scenario.sh (last in the layering)."
    echo "/**:"
    echo "  ros__parameters:"
    [[ -n "$duration" ]] && echo "    horizon: $duration"
    [[ -n "$mode" ]] && echo "    mode: $mode"
    [[ -n "$controller" ]] && echo "    controller: $controller"
    echo "    bag.path: $out/bag"
} > "$overrides"
param_files=("$ROOT/config/robot.yaml" "$ROOT/config/plant.yaml" "$ROOT/config/slope.yaml"
             "$ROOT/config/tsmc.yaml" "$ROOT/config/recorder.yaml" "$scenario_file" "$overrides")
ros_params=()
for file in "${param_files[@]}"; do ros_params+=(--params-file "$file"); done
printf '%s\n' "${param_files[@]}" > "$out/parameter_files.txt"

declare -A pids=()
stop_all() {
    # Stop every process this script started, by PID: SIGINT, then SIGTERM, then SIGKILL.
    local name pid sig tries
    for sig in INT TERM KILL; do
        for name in "$@"; do
            pid="${pids[$name]:-}"
            [[ -n "$pid" ]] && kill -0 "$pid" 2>/dev/null && kill -"$sig" "$pid" 2>/dev/null || true
        done
        for tries in $(seq 50); do
            local alive=0
            for name in "$@"; do
                pid="${pids[$name]:-}"
                [[ -n "$pid" ]] && kill -0 "$pid" 2>/dev/null && alive=1
            done
            [[ $alive == 0 ]] && return 0
            sleep 0.1
        done
    done
}
cleanup() {
    if [[ ${#pids[@]} -gt 0 ]]; then stop_all "${!pids[@]}"; fi
}
trap cleanup EXIT
trap 'echo "run_scenario: interrupted" >&2; exit 130' INT TERM

start() {
    local name="$1" pkg="$2" exe="$3"; shift 3
    "$ROOT/scripts/ros2_run.sh" "$pkg" "$exe" --ros-args "${ros_params[@]}" "$@" \
        > "$out/logs/$name.log" 2>&1 &
    pids[$name]=$!
}
check_alive() {
    local name
    for name in "$@"; do
        if ! kill -0 "${pids[$name]}" 2>/dev/null; then
            local code=0
            wait "${pids[$name]}" || code=$?
            unset "pids[$name]"
            echo "run_scenario: node '$name' died (exit $code); last lines of $out/logs/$name.log:" >&2
            tail -n 15 "$out/logs/$name.log" >&2
            exit 1
        fi
    done
}

wait_for_plant() {
    # Show the plant's progress lines (from LOG) while process NAME runs; then its exit code.
    local name="$1" log="$2" progress started=$SECONDS
    while kill -0 "${pids[$name]}" 2>/dev/null; do
        [[ $# -gt 2 ]] && check_alive "${@:3}"
        progress="$(grep -o 't = [0-9.]* s.*' "$log" 2>/dev/null | tail -n 1 || true)"
        printf '\r[run] %4d s wall  %s' "$(( SECONDS - started ))" "$progress"
        sleep 1
    done
    echo
    plant_code=0
    wait "${pids[$name]}" || plant_code=$?
    unset "pids[$name]"
    if [[ $plant_code != 0 ]]; then
        echo "run_scenario: node '$name' failed (exit $plant_code); last lines of $log:" >&2
        tail -n 15 "$log" >&2
        exit 1
    fi
}

run_composed() {
    # One process: the container constructs every node before it serves any, so the recorder
    # (constructed last) subscribes to all topics before the plant's first step. The
    # node-specific parameters of the separate layout's -p go in /NODE: keys.
    local composed_params="$out/composed.yaml"
    printf '%s\n' "# Node-specific parameters of the composed run (scripts/run_scenario.sh)." \
        "/plant_node:" "  ros__parameters:" "    min_subscribers: 2" \
        "/bag_recorder:" "  ros__parameters:" "    use_sim_time: true" > "$composed_params"
    echo "[run] scenario $name (composed, domain $ROS_DOMAIN_ID) -> $out"
    "$ROOT/scripts/ros2_run.sh" pdsr_bringup container tsmc_node slope_scheduler_node plant_node \
        bag_recorder --ros-args "${ros_params[@]}" --params-file "$composed_params" \
        > "$out/logs/container.log" 2>&1 &
    pids[container]=$!
    wait_for_plant container "$out/logs/container.log"
}

run_separate() {
echo "[run] scenario $name (domain $ROS_DOMAIN_ID) -> $out"
start bag_recorder pdsr_bag bag_recorder -p use_sim_time:=true
start tsmc_node pdsr_control tsmc_node
start slope_scheduler_node pdsr_sim slope_scheduler_node
# Start the plant only once the recorder records the streams of the other nodes, or the bag
# would miss their first samples; then leave DDS a moment to match the subscriptions.
RECORDER_READY_TIMEOUT_S=30
RECORDER_MATCH_DELAY_S=0.5
for (( waited = 0; ; waited++ )); do
    check_alive bag_recorder tsmc_node slope_scheduler_node
    ready=1
    for topic in /torque_command /controller_state /slope_state; do
        grep -q "recording $topic " "$out/logs/bag_recorder.log" 2>/dev/null || ready=0
    done
    [[ $ready == 1 ]] && break
    if (( waited >= RECORDER_READY_TIMEOUT_S * 10 )); then
        echo "run_scenario: node 'bag_recorder' did not subscribe to the graph's topics within ${RECORDER_READY_TIMEOUT_S} s (see $out/logs/bag_recorder.log)" >&2
        exit 1
    fi
    sleep 0.1
done
sleep "$RECORDER_MATCH_DELAY_S"
# The plant waits for the controller and the recorder on plant_state before its first step.
start plant_node pdsr_sim plant_node -p min_subscribers:=2

wait_for_plant plant_node "$out/logs/plant_node.log" bag_recorder tsmc_node slope_scheduler_node
check_alive bag_recorder tsmc_node slope_scheduler_node
stop_all tsmc_node slope_scheduler_node
stop_all bag_recorder
for name in tsmc_node slope_scheduler_node bag_recorder; do
    code=0; wait "${pids[$name]}" || code=$?; unset "pids[$name]"
    [[ $code == 0 ]] || { echo "run_scenario: node '$name' exited $code at shutdown (see $out/logs/$name.log)" >&2; exit 1; }
done
}

if [[ $composed == 1 ]]; then run_composed; else run_separate; fi
echo "[run] bag closed: $out/bag"

pdsr_plot "$out/bag" --labels "$name" --out "$out/plots" --metrics "$out/metrics.json"
python3 - "$out/metrics.json" <<'PYEOF'
import json, sys
metrics = json.load(open(sys.argv[1]))
width = max(map(len, metrics))
for key, value in metrics.items():
    print(f"  {key:<{width}}  {value if not isinstance(value, float) else f'{value:.6g}'}")
PYEOF
echo "[run] figures: $out/plots"
