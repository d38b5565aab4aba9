# shellcheck shell=bash
# ros_env.sh - source this (bash) to use the ROS 2 Jazzy venv made by setup_ros_env.sh:
#
#   source launch_scripts/ros_env.sh        # venv: $GEARBOX_TWIN_VENV or <repo>/.venv-ros
#
# It sets:
#   VIRTUAL_ENV, PATH         the venv's python, pytest and cmake come first
#   AMENT_PREFIX_PATH         the venv is the ROS prefix (ament_index lookups, e.g.
#                             ament_index_python.get_package_share_directory)
#   CMAKE_PREFIX_PATH         so cmake finds ament_cmake and the message packages
#   LD_LIBRARY_PATH           <venv>/lib and the wheels' bundled ros_*.libs directories
#   RMW_IMPLEMENTATION        rmw_fastrtps_cpp (the only rmw in the venv)
#   ROS_DISTRO                jazzy
# Found by trying: rclpy in the venv's own python needs none of these (the ros_wheels_bootstrapper
# .pth re-execs python with LD_LIBRARY_PATH set), but ament_index_python fails without
# AMENT_PREFIX_PATH, and non-Python programs need LD_LIBRARY_PATH. PYTHONPATH is not needed and
# is left alone. Anything that then opens DDS must still run inside launch_scripts/netns.sh.
# Safe to source more than once (entries are not duplicated). Returns 1 if the venv is missing.

_gbt_env() {
    local here repo venv d
    here="$(cd -- "$(dirname -- "${BASH_SOURCE[0]}")" && pwd -P)" || return 1
    repo="$(cd -- "${here}/.." && pwd -P)" || return 1
    venv="${GEARBOX_TWIN_VENV:-${repo}/.venv-ros}"
    if [[ ! -x "${venv}/bin/python" ]]; then
        echo "ros_env.sh: no venv at ${venv}; run ${here}/setup_ros_env.sh first" >&2
        return 1
    fi
    venv="$(cd -- "${venv}" && pwd -P)"

    # _gbt_prepend VAR DIR: put DIR first in the colon list VAR, without duplicates.
    _gbt_prepend() {
        local var="$1" dir="$2" cur
        cur="${!var:-}"
        cur=":${cur}:"
        cur="${cur//:${dir}:/:}"
        cur="${cur#:}"
        cur="${cur%:}"
        printf -v "${var}" '%s' "${dir}${cur:+:${cur}}"
        export "${var?}"
    }

    for d in "${venv}"/lib/python3.*/site-packages/ros_*.libs; do
        if [[ -d "${d}" ]]; then _gbt_prepend LD_LIBRARY_PATH "${d}"; fi
    done
    _gbt_prepend LD_LIBRARY_PATH "${venv}/lib"
    _gbt_prepend PATH "${venv}/bin"
    _gbt_prepend AMENT_PREFIX_PATH "${venv}"
    _gbt_prepend CMAKE_PREFIX_PATH "${venv}"
    export VIRTUAL_ENV="${venv}"
    export RMW_IMPLEMENTATION="${RMW_IMPLEMENTATION:-rmw_fastrtps_cpp}"
    export ROS_DISTRO=jazzy
    export ROS_VERSION=2
    export ROS_PYTHON_VERSION=3
    unset -f _gbt_prepend
}
_gbt_env
_gbt_status=$?
unset -f _gbt_env
# shellcheck disable=SC2317  # return when sourced, exit when (wrongly) executed
return "${_gbt_status}" 2>/dev/null || exit "${_gbt_status}"
