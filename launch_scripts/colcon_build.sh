#!/usr/bin/env bash
# colcon_build.sh - build gearbox_twin and gearbox_twin_msgs as a colcon workspace, the way a ROS
# user does (`colcon build`), against the ROS 2 Jazzy venv of setup_ros_env.sh as the underlay.
#
#   launch_scripts/colcon_build.sh [WORKSPACE]      (default: <cargo target dir>/colcon_ws)
#
# The workspace gets src/gearbox_twin -> <repo> (package.xml at the root: build type ament_cargo,
# built by colcon-ros-cargo through cargo-ament-build) and src/gearbox_twin_msgs -> <repo>/msg
# (ament_cmake + rosidl). Then:
#   colcon build --cargo-args --release
# installs, among others:
#   install/gearbox_twin/lib/gearbox_twin/gearbox_twin_node   (where `ros2 run` looks)
#   install/gearbox_twin/share/gearbox_twin/{config,launch_scripts,package.xml}
#   install/gearbox_twin/share/ament_index/resource_index/packages/gearbox_twin
#   install/gearbox_twin_msgs/...                            (C, C++ and Python message types)
# Use it with `source WORKSPACE/install/setup.bash`. With a full ROS 2 Jazzy install the same
# workspace is started with `ros2 run gearbox_twin gearbox_twin_node` or
# `ros2 launch gearbox_twin gearbox_twin.launch.py`; the wheels have no ros2 CLI, so
# tests/interop/test_colcon_install.py finds the executable the way `ros2 run` does
# (ament index prefix + lib/<package>/) and runs it.
#
# Cargo's build directory of the workspace (build/gearbox_twin) is a link to the repository's
# target directory (CARGO_TARGET_DIR or <repo>/target), so a colcon build after a cargo build
# reuses the compiled dependencies.
# GEARBOX_TWIN_COLCON_FEATURES (default empty): cargo features of gearbox_twin for this build,
# for example `security` (DDS Security; needs libssl-dev), passed as `--features`.
# Nothing here opens DDS. Needs what setup_ros_env.sh needs, plus cargo.
set -euo pipefail

script_dir="$(cd -- "$(dirname -- "${BASH_SOURCE[0]}")" && pwd -P)"
repo="$(cd -- "${script_dir}/.." && pwd -P)"
ws="${1:-${CARGO_TARGET_DIR:-${repo}/target}/colcon_ws}"
target_dir="${CARGO_TARGET_DIR:-${repo}/target}"

log() { printf '[colcon_build] %s\n' "$*"; }

"${script_dir}/setup_ros_env.sh"
# shellcheck source=launch_scripts/ros_env.sh
source "${script_dir}/ros_env.sh"
command -v colcon >/dev/null || { echo "[colcon_build] ERROR: colcon not in the venv" >&2; exit 1; }
command -v cargo-ament-build >/dev/null \
    || { echo "[colcon_build] ERROR: cargo-ament-build not in the venv" >&2; exit 1; }

mkdir -p -- "${ws}/src" "${ws}/build" "${target_dir}"
ws="$(cd -- "${ws}" && pwd -P)"
ln -sfn -- "${repo}" "${ws}/src/gearbox_twin"
ln -sfn -- "${repo}/msg" "${ws}/src/gearbox_twin_msgs"
ln -sfn -- "$(cd -- "${target_dir}" && pwd -P)" "${ws}/build/gearbox_twin"

log "workspace ${ws}: $(cd -- "${ws}" && colcon list --names-only | tr '\n' ' ')"
cd -- "${ws}"
cargo_args=(--release)
if [[ -n "${GEARBOX_TWIN_COLCON_FEATURES:-}" ]]; then
    cargo_args+=(--features "${GEARBOX_TWIN_COLCON_FEATURES}")
fi
log "colcon build --cargo-args ${cargo_args[*]}"
colcon build --cargo-args "${cargo_args[@]}"

exe="${ws}/install/gearbox_twin/lib/gearbox_twin/gearbox_twin_node"
[[ -x "${exe}" ]] || { echo "[colcon_build] ERROR: ${exe} was not installed" >&2; exit 1; }
log "installed ${exe}"
log "use: source ${ws}/install/setup.bash"
