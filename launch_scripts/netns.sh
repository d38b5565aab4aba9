#!/usr/bin/env bash
# netns.sh - run a shell command inside a fresh, private network namespace that has only a
# loopback interface (up, multicast on, route 224.0.0.0/4 via lo).
#
# Why: DDS (ROS 2 discovery) multicasts. Everything that opens DDS - the gearbox_twin node,
# rclpy scripts (status_monitor.py, tests), any peer - must run inside such a namespace so that
# no discovery or data traffic leaves the machine. All peers that must see each other have to
# be started inside the SAME call, because every call makes a new, empty namespace:
#
#   launch_scripts/netns.sh 'target/release/gearbox_twin_node & sleep 3;
#                            .venv-ros/bin/python launch_scripts/status_monitor.py --duration 10;
#                            kill %1; wait'
#
# Usage:   launch_scripts/netns.sh 'COMMAND ...'   (several arguments are joined with spaces)
# Exit:    the command's exit status; 2 on bad usage; 1 if the namespace cannot be set up.
# Needs:   util-linux `unshare` and iproute2 `ip`. As root it uses `unshare --net`; otherwise
#          it also maps the caller to root in a new user namespace (`--map-root-user`), which
#          needs unprivileged user namespaces enabled.
# The command runs in bash, in the caller's working directory and environment.
set -euo pipefail

if [[ $# -eq 0 || "${1:-}" == "-h" || "${1:-}" == "--help" ]]; then
    sed -n '2,20s/^# \{0,1\}//p' "${BASH_SOURCE[0]}" >&2
    exit 2
fi
for tool in unshare ip; do
    if ! command -v "${tool}" >/dev/null 2>&1; then
        echo "netns.sh: '${tool}' not found (Debian: apt-get install util-linux iproute2)" >&2
        exit 1
    fi
done

unshare_args=(--net)
if [[ "${EUID}" -ne 0 ]]; then
    unshare_args+=(--map-root-user)
fi

# shellcheck disable=SC2016  # $1 is expanded by the inner bash, on purpose
exec unshare "${unshare_args[@]}" bash -c '
    if ! { ip link set lo up && ip link set lo multicast on &&
           ip route replace 224.0.0.0/4 dev lo; }; then
        echo "netns.sh: could not configure loopback in the new network namespace" >&2
        exit 1
    fi
    eval "$1"
' netns.sh "$*"
