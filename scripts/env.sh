# Source me (bash): the pdsr venv, the built ros2_ws workspace and a host-local ROS environment.
#   source scripts/env.sh
#   PDSR_NETWORK=eth0,192.168.1.20 source scripts/env.sh   # also DDS on eth0, peer 192.168.1.20
# Run scripts/setup.sh first. ROS_DOMAIN_ID keeps a value already set; the default is 42.

_pdsr_root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
_pdsr_venv="${PDSR_VENV:-$_pdsr_root/.venv}"
if [[ ! -f "$_pdsr_venv/bin/activate" || ! -f "$_pdsr_root/ros2_ws/install/setup.bash" ]]; then
    echo "scripts/env.sh: not set up yet; run scripts/setup.sh first" >&2
    return 1 2>/dev/null || exit 1
fi
export PDSR_ROOT="$_pdsr_root"
# colcon's and venv's scripts read unset variables: relax `set -u` while sourcing them.
case $- in *u*) _pdsr_nounset=1; set +u ;; *) _pdsr_nounset=0 ;; esac
# shellcheck disable=SC1091
source "$_pdsr_venv/bin/activate"
_pdsr_prefix_paths() {
    # The PyPI wheels install ROS 2 into the venv prefix: CMake and the ament index must see it.
    if [[ "${ROS_DISTRO:-}" != "jazzy" || -d "$_pdsr_venv/share/ament_index" ]]; then
        case ":${AMENT_PREFIX_PATH:-}:" in *":$_pdsr_venv:"*) ;; *) export AMENT_PREFIX_PATH="$_pdsr_venv${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}" ;; esac
        case ":${CMAKE_PREFIX_PATH:-}:" in *":$_pdsr_venv:"*) ;; *) export CMAKE_PREFIX_PATH="$_pdsr_venv${CMAKE_PREFIX_PATH:+:$CMAKE_PREFIX_PATH}" ;; esac
    fi
}
_pdsr_prefix_paths
# shellcheck disable=SC1091
source "$_pdsr_root/ros2_ws/install/setup.bash"
_pdsr_prefix_paths
unset -f _pdsr_prefix_paths
# The nodes and command-line tools (plant_node, tsmc_node, pdsr_offline, pdsr_plot, bag_player,
# bag_info, bag_reindex, ...) on PATH.
for _pdsr_pkg in pdsr_sim pdsr_control pdsr_studies pdsr_bag pdsr_viz; do
    case ":$PATH:" in *":$_pdsr_root/ros2_ws/install/$_pdsr_pkg/lib/$_pdsr_pkg:"*) ;;
        *) PATH="$_pdsr_root/ros2_ws/install/$_pdsr_pkg/lib/$_pdsr_pkg:$PATH" ;; esac
done
# pdsr_cli's `ros2` (run, topic, node, param, bag) only where no real ros2cli is installed: with
# ROS 2 sourced, its own `ros2` stays the one on PATH.
_pdsr_cli_dir="$_pdsr_root/ros2_ws/install/pdsr_cli/lib/pdsr_cli"
_pdsr_ros2="$(command -v ros2 2>/dev/null || true)"
if [[ -x "$_pdsr_cli_dir/ros2" && ( -z "$_pdsr_ros2" || "$_pdsr_ros2" == "$_pdsr_cli_dir/ros2" ) ]]; then
    case ":$PATH:" in *":$_pdsr_cli_dir:"*) ;; *) PATH="$_pdsr_cli_dir:$PATH" ;; esac
fi
unset _pdsr_pkg _pdsr_cli_dir _pdsr_ros2
export PATH
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-42}"
export PYTHONUNBUFFERED=1
# DDS stays on this machine: config/fastdds_local.xml (shared memory, UDP on loopback only).
# PDSR_NETWORK=IFACE[,PEER...] is the one switch that also opens IFACE and discovers the PEERs
# (docs/reliability.md, "Security"); scripts/dds_profile.py writes the export lines.
if [[ -z "${PDSR_NETWORK:-}" && -n "${ROS_STATIC_PEERS:-}" ]]; then
    echo "scripts/env.sh: ROS_STATIC_PEERS='$ROS_STATIC_PEERS' cleared: DDS is restricted to this" \
         "machine; set PDSR_NETWORK=IFACE,PEER... to reach other computers" >&2
fi
if ! _pdsr_dds="$(python3 "$_pdsr_root/scripts/dds_profile.py" exports \
        ${PDSR_NETWORK:+--network "$PDSR_NETWORK" --dir "$_pdsr_venv/share/pdsr"})"; then
    [[ $_pdsr_nounset == 1 ]] && set -u
    unset _pdsr_root _pdsr_venv _pdsr_nounset _pdsr_dds
    return 1 2>/dev/null || exit 1
fi
eval "$_pdsr_dds"
[[ $_pdsr_nounset == 1 ]] && set -u
unset _pdsr_root _pdsr_venv _pdsr_nounset _pdsr_dds
