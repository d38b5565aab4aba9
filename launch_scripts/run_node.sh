#!/usr/bin/env bash
# run_node.sh - build (if needed) and start gearbox_twin_node with the project's ROS setup.
#
#   launch_scripts/run_node.sh [--netns] [--release|--debug] [--no-venv] [-- NODE ARGS...]
#
#   --netns      run inside a private network namespace with only loopback
#                (launch_scripts/netns.sh); needed on machines where DDS must not touch the
#                real network. Peers (rclpy, status_monitor.py) must then run in the same call:
#                put them in RUN_NODE_PEER, e.g.
#                RUN_NODE_PEER='.venv-ros/bin/python launch_scripts/status_monitor.py --duration 10' \
#                    launch_scripts/run_node.sh --netns
#   --no-venv    do not build/source the rclpy venv (the node itself needs no Python)
# Default node arguments: --ros-args --params-file config/gearbox_twin_node.yaml; anything
# after `--` is appended (e.g. -- -r __ns:=/gb1 -p time_mode:=fast).
# Environment: ROS_DOMAIN_ID, ROS_AUTOMATIC_DISCOVERY_RANGE (LOCALHOST keeps DDS on loopback),
# CARGO_TARGET_DIR.
set -euo pipefail
here="$(cd -- "$(dirname -- "${BASH_SOURCE[0]}")" && pwd -P)"
repo="$(cd -- "${here}/.." && pwd -P)"
netns=0 profile=release venv=1
while (($#)); do
    case "$1" in
        --netns) netns=1 ;;
        --release) profile=release ;;
        --debug) profile=debug ;;
        --no-venv) venv=0 ;;
        --) shift; break ;;
        -h|--help) sed -n '2,20s/^# \{0,1\}//p' "${BASH_SOURCE[0]}"; exit 0 ;;
        *) echo "run_node.sh: unknown option $1" >&2; exit 2 ;;
    esac
    shift
done
target="${CARGO_TARGET_DIR:-${repo}/target}"
cargo_flags=(--bin gearbox_twin_node)
[[ "${profile}" == release ]] && cargo_flags+=(--release)
(cd "${repo}" && cargo build "${cargo_flags[@]}")
bin="${target}/${profile}/gearbox_twin_node"
if ((venv)); then
    "${here}/setup_ros_env.sh"
    # shellcheck source=/dev/null
    source "${here}/ros_env.sh"
fi
node_cmd="$(printf '%q ' "${bin}" --ros-args --params-file "${repo}/config/gearbox_twin_node.yaml" "$@")"
if ((netns)); then
    if [[ -n "${RUN_NODE_PEER:-}" ]]; then
        exec "${here}/netns.sh" "${node_cmd} & node=\$!; sleep 2; ${RUN_NODE_PEER}; rc=\$?; kill -INT \$node; wait \$node; exit \$rc"
    fi
    exec "${here}/netns.sh" "exec ${node_cmd}"
fi
eval "exec ${node_cmd}"
