#!/usr/bin/env bash
# launch_scripts/demo.sh — the README's command one: the embedded default gearbox (the paper's
# star gearbox at 9000 rpm and 9840 N·m) live on ROS 2, watched by a real rclpy subscriber.
#
#   launch_scripts/demo.sh [--duration S] [--ns NAME]
#
# Sets up everything it needs on a fresh machine, and is fast the second time:
#   - cargo build --release of gearbox_twin_node (incremental);
#   - the ROS 2 Jazzy venv with pinned wheels and the msg/ package built into it
#     (launch_scripts/setup_ros_env.sh; skipped when nothing changed);
# then starts the node and launch_scripts/status_monitor.py (rclpy) inside ONE private network
# namespace with only loopback (DDS discovery must not leave this machine). The monitor prints
# a live status line: real-time factor, mesh frequency measured from the vibration, load-sharing
# coefficients, vibration RMS, sample gaps.
#   --duration S   how long to watch (default 30; 0 = until Ctrl-C)
#   --ns NAME      ROS namespace of the node (default: none)
# To join a real ROS graph instead (no namespace isolation), use launch_scripts/run_node.sh.
set -euo pipefail
here="$(cd -- "$(dirname -- "${BASH_SOURCE[0]}")" && pwd -P)"
repo="$(cd -- "${here}/.." && pwd -P)"
duration=30 ns=""
while (($#)); do
    case "$1" in
        --duration) duration="${2:?--duration needs seconds}"; shift ;;
        --ns) ns="${2:?--ns needs a name}"; shift ;;
        -h|--help) sed -n '2,20s/^# \{0,1\}//p' "${BASH_SOURCE[0]}"; exit 0 ;;
        *) echo "demo.sh: unknown option $1 (see --help)" >&2; exit 2 ;;
    esac
    shift
done
[[ "${duration}" =~ ^[0-9]+([.][0-9]+)?$ ]] || { echo "demo.sh: --duration must be a number of seconds" >&2; exit 2; }

# every tool this needs, checked before anything is built (prints the install command)
"${here}/check_prereqs.sh"
echo "[demo] building gearbox_twin_node (release; the first build compiles for about 8 minutes)"
(cd "${repo}" && cargo build --release --bin gearbox_twin_node)
target="${CARGO_TARGET_DIR:-${repo}/target}"
node="${target}/release/gearbox_twin_node"
echo "[demo] ROS 2 Jazzy environment"
"${here}/setup_ros_env.sh"
venv="${GEARBOX_TWIN_VENV:-${repo}/.venv-ros}"

node_args=(--ros-args --params-file "${repo}/config/gearbox_twin_node.yaml")
monitor_args=()
if [[ -n "${ns}" ]]; then
    node_args+=(-r "__ns:=/${ns#/}")
    monitor_args+=(--ns "${ns}")
fi
if [[ "${duration}" != 0 ]]; then
    monitor_args+=(--duration "${duration}")
fi
node_cmd="$(printf '%q ' "${node}" "${node_args[@]}")"
mon_cmd="$(printf '%q ' "${venv}/bin/python" "${here}/status_monitor.py" "${monitor_args[@]}")"
echo "[demo] node + rclpy status monitor in a private network namespace (Ctrl-C stops)"
# The node stops cleanly on SIGINT; the monitor's exit code is the demo's.
exec "${here}/netns.sh" "${node_cmd} & node=\$!; trap 'kill -INT \$node 2>/dev/null' INT TERM; ${mon_cmd}; rc=\$?; kill -INT \$node 2>/dev/null; wait \$node; exit \$rc"
