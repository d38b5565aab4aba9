#!/usr/bin/env bash
# tests/interop/run.sh - ROS 2 interop tests of gearbox_twin (rclpy, Fast DDS, rosbags).
#
# 1. builds or refreshes the ROS 2 Jazzy venv (launch_scripts/setup_ros_env.sh; seconds when
#    nothing changed);
# 2. runs pytest on tests/interop with the venv's python inside ONE private network namespace
#    (launch_scripts/netns.sh: loopback only), bounded by `timeout`.
# Extra arguments go to pytest, e.g. `tests/interop/run.sh -k golden -x`.
# Environment: GEARBOX_TWIN_VENV (venv path), GEARBOX_TWIN_INTEROP_TIMEOUT (seconds, default 900),
#              GEARBOX_TWIN_NODE_BIN (node binary; default: build the release one with DDS
#              Security), GEARBOX_TWIN_SECURE_PEER_BIN (the secured peer of the security tests),
#              GEARBOX_TWIN_CLI_BIN (gearbox_twin binary; default: build the release one),
#              GEARBOX_TWIN_SOAK_S (soak length, >= 60 s),
#              GEARBOX_TWIN_COLCON_WS (an already built colcon workspace; default: build
#              <target>/colcon_ws with launch_scripts/colcon_build.sh).
# Exit: pytest's exit code; "no tests collected" (pytest's 5) is turned into a failure (1);
#       124 if the time limit was hit.
set -euo pipefail

here="$(cd -- "$(dirname -- "${BASH_SOURCE[0]}")" && pwd -P)"
repo="$(cd -- "${here}/../.." && pwd -P)"
venv="${GEARBOX_TWIN_VENV:-${repo}/.venv-ros}"
limit="${GEARBOX_TWIN_INTEROP_TIMEOUT:-900}"
export GEARBOX_TWIN_VENV="${venv}"

"${repo}/launch_scripts/setup_ros_env.sh"

# The node under test (tests/interop/test_node_*.py): the release build with the cargo feature
# `security` (DDS Security, tests/interop/test_node_security.py; off unless ROS_SECURITY_ENABLE
# asks for it), unless GEARBOX_TWIN_NODE_BIN names one; and the secured DDS peer of those tests.
# The node is copied aside because the colcon build below links its own (featureless) build
# to the same path. Building opens no DDS, so it happens outside the namespace.
target_dir="${CARGO_TARGET_DIR:-${repo}/target}"
if [[ -z "${GEARBOX_TWIN_NODE_BIN:-}" || -z "${GEARBOX_TWIN_SECURE_PEER_BIN:-}" ]]; then
    echo "[interop] cargo build --release --bin gearbox_twin_node --bin gearbox_twin_secure_peer --features security"
    (cd "${repo}" && cargo build --release --bin gearbox_twin_node --bin gearbox_twin_secure_peer --features security)
    mkdir -p "${target_dir}/interop"
    cp -f "${target_dir}/release/gearbox_twin_node" "${target_dir}/interop/gearbox_twin_node"
    export GEARBOX_TWIN_NODE_BIN="${GEARBOX_TWIN_NODE_BIN:-${target_dir}/interop/gearbox_twin_node}"
    export GEARBOX_TWIN_SECURE_PEER_BIN="${GEARBOX_TWIN_SECURE_PEER_BIN:-${target_dir}/release/gearbox_twin_secure_peer}"
fi
# The offline program (tests/interop/test_offline_bag.py: bags written by `gearbox_twin run`).
if [[ -z "${GEARBOX_TWIN_CLI_BIN:-}" ]]; then
    # With the same features as the node, so that this is the same build (no second release
    # compile of the DDS stack).
    echo "[interop] cargo build --release --bin gearbox_twin --features security"
    (cd "${repo}" && cargo build --release --bin gearbox_twin --features security)
    export GEARBOX_TWIN_CLI_BIN="${CARGO_TARGET_DIR:-${repo}/target}/release/gearbox_twin"
fi

# The colcon workspace (tests/interop/test_colcon_install.py): `colcon build` of both packages
# against the venv, as a ROS user builds them. Opens no DDS; reuses the cargo target directory.
if [[ -z "${GEARBOX_TWIN_COLCON_WS:-}" ]]; then
    export GEARBOX_TWIN_COLCON_WS="${CARGO_TARGET_DIR:-${repo}/target}/colcon_ws"
    echo "[interop] colcon build of the workspace ${GEARBOX_TWIN_COLCON_WS}"
    # The cargo features of the release build above (GEARBOX_TWIN_COLCON_FEATURES), so that
    # colcon reuses it instead of compiling the DDS stack a second time without DDS Security.
    GEARBOX_TWIN_COLCON_FEATURES="${GEARBOX_TWIN_COLCON_FEATURES-security}" \
        "${repo}/launch_scripts/colcon_build.sh" "${GEARBOX_TWIN_COLCON_WS}"
fi

# Quote the arguments for the command line that netns.sh evaluates.
cmd="cd $(printf '%q' "${repo}") && exec $(printf '%q' "${venv}/bin/python") -m pytest"
cmd+=" -p no:cacheprovider -ra tests/interop"
if (($# > 0)); then
    cmd+="$(printf ' %q' "$@")"
fi

echo "[interop] pytest in a private network namespace (limit ${limit}s)"
rc=0
timeout --kill-after=10 "${limit}" "${repo}/launch_scripts/netns.sh" "${cmd}" || rc=$?
case "${rc}" in
    0) ;;
    5) echo "[interop] FAILED: pytest collected no tests" >&2; rc=1 ;;
    124) echo "[interop] FAILED: time limit of ${limit}s reached" >&2 ;;
    *) echo "[interop] FAILED: pytest exit code ${rc}" >&2 ;;
esac
exit "${rc}"
