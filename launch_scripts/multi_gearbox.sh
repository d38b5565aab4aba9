#!/usr/bin/env bash
# multi_gearbox.sh - start N gearbox_twin nodes under namespaces /gb1 ... /gbN (default 4),
# all inside ONE private network namespace (loopback only), optionally with a peer command,
# and stop them all cleanly (SIGINT) at the end.
#
#   launch_scripts/multi_gearbox.sh [-n N] [-d SECONDS] [-- PEER COMMAND...]
#
#   -n N         number of gearboxes (default 4)
#   -d SECONDS   run this long when no peer command is given (default: until Ctrl-C)
#   PEER         runs in the same namespace after the nodes are up, e.g.
#                launch_scripts/multi_gearbox.sh -n 4 -- .venv-ros/bin/python \
#                    launch_scripts/status_monitor.py --ns /gb1 --duration 30
# Each node gets -r __ns:=/gbK and the project's config/gearbox_twin_node.yaml; extra node
# arguments can be passed in MULTI_GEARBOX_NODE_ARGS. Logs: ${MULTI_GEARBOX_LOG_DIR:-/tmp}/gbK.log
set -euo pipefail
here="$(cd -- "$(dirname -- "${BASH_SOURCE[0]}")" && pwd -P)"
repo="$(cd -- "${here}/.." && pwd -P)"
n=4 duration=""
while getopts "n:d:h" opt; do
    case "${opt}" in
        n) n="${OPTARG}" ;;
        d) duration="${OPTARG}" ;;
        h) sed -n '2,16s/^# \{0,1\}//p' "${BASH_SOURCE[0]}"; exit 0 ;;
        *) exit 2 ;;
    esac
done
shift $((OPTIND - 1))
[[ "${1:-}" == "--" ]] && shift
target="${CARGO_TARGET_DIR:-${repo}/target}"
(cd "${repo}" && cargo build --release --bin gearbox_twin_node)
bin="${target}/release/gearbox_twin_node"
logs="${MULTI_GEARBOX_LOG_DIR:-/tmp}"
peer=""
if (($#)); then peer="$(printf '%q ' "$@")"; fi
inner="pids=();"
for k in $(seq 1 "${n}"); do
    # started half a second apart: a node started within milliseconds of another was at times
    # never discovered by a Fast DDS peer (docs/ros_node.md, "Known problems")
    inner+=" $(printf '%q' "${bin}") --ros-args -r __ns:=/gb${k} --params-file $(printf '%q' "${repo}/config/gearbox_twin_node.yaml") ${MULTI_GEARBOX_NODE_ARGS:-} > $(printf '%q' "${logs}/gb${k}.log") 2>&1 & pids+=(\$!); sleep 0.5;"
done
inner+=" trap 'kill -INT \${pids[@]} 2>/dev/null' INT TERM; sleep 2; rc=0;"
if [[ -n "${peer}" ]]; then
    inner+=" ${peer} || rc=\$?;"
elif [[ -n "${duration}" ]]; then
    inner+=" sleep $(printf '%q' "${duration}");"
else
    inner+=" wait -n \${pids[@]} || true;"
fi
inner+=" kill -INT \${pids[@]} 2>/dev/null || true; for p in \${pids[@]}; do wait \$p || rc=1; done; exit \$rc"
exec "${here}/netns.sh" "${inner}"
