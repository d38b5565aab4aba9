#!/usr/bin/env bash
# soak.sh - the long soak of gearbox_twin_node (issue 17; not part of the test suite): the node
# at its defaults (realtime, rated load) inside a private network namespace, with
# launch_scripts/soak.py subscribed to every topic it publishes and setting a parameter every
# 10 s; prints soak.py's JSON line (gaps, non-finite values, RSS, CPU, RTF, failed sets).
#
#   launch_scripts/soak.sh [--duration SECONDS] [-- NODE ARGS...]     (default 1800 s)
#
# Builds what it needs: the release node, the ROS 2 Jazzy venv (setup_ros_env.sh) and the
# message package (colcon_build.sh). Exit: soak.py's status (0: passed) or the node's, if it
# did not exit cleanly.
set -euo pipefail
here="$(cd -- "$(dirname -- "${BASH_SOURCE[0]}")" && pwd -P)"
repo="$(cd -- "${here}/.." && pwd -P)"
duration=1800
while (($#)); do
    case "$1" in
        --duration) duration="$2"; shift ;;
        --) shift; break ;;
        -h|--help) sed -n '2,12s/^# \{0,1\}//p' "${BASH_SOURCE[0]}"; exit 0 ;;
        *) echo "soak.sh: unknown option $1" >&2; exit 2 ;;
    esac
    shift
done
target="${CARGO_TARGET_DIR:-${repo}/target}"
(cd "${repo}" && cargo build --release --bin gearbox_twin_node)
"${here}/setup_ros_env.sh"
ws="${GEARBOX_TWIN_COLCON_WS:-${target}/colcon_ws}"
[[ -f "${ws}/install/setup.bash" ]] || "${here}/colcon_build.sh" "${ws}"
venv="${GEARBOX_TWIN_VENV:-${repo}/.venv-ros}"
node_cmd="$(printf '%q ' "${target}/release/gearbox_twin_node" --ros-args -r __ns:=/soak "$@")"
peer="$(printf '%q ' "${venv}/bin/python" "${here}/soak.py" --ns /soak --duration "${duration}")"
exec "${here}/netns.sh" "source $(printf '%q' "${here}/ros_env.sh"); \
source $(printf '%q' "${ws}/install/setup.bash"); \
${node_cmd} 2>/tmp/gearbox_twin_soak_node.log & node=\$!; sleep 3; \
${peer} --pid \$node; rc=\$?; kill -INT \$node; wait \$node || rc=\$?; exit \$rc"
