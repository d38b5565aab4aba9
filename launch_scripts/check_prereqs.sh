#!/usr/bin/env bash
# launch_scripts/check_prereqs.sh — checks, before anything is built, that this machine has the
# tools the README's two commands need, and prints the install command for what is missing.
#
#   launch_scripts/check_prereqs.sh [--tests]
#
#   --tests   also the tools of the test suite (rustfmt and clippy; pkg-config, OpenSSL headers
#             and openssl for the node built with DDS Security)
#
# Exit 0 when everything is there, 2 (with the list and the apt-get/rustup line) when not.
# The list is the README's "Prerequisites" (Debian 12 / Ubuntu 24.04 package names):
#   cargo, rustc >= 1.95 (rustup), for tests rustfmt and clippy
#   a C and C++ compiler and make     build-essential  (C parts of lz4/zstd; ROS message build)
#   python3 >= 3.11 with venv, pip    python3 python3-venv python3-dev (Python.h for rosidl)
#   unshare, ip                       util-linux iproute2 (the private network namespace)
#   sha256sum, git                    coreutils git
set -euo pipefail

want_tests=0
for a in "$@"; do
    case "${a}" in
        --tests) want_tests=1 ;;
        -h|--help) sed -n '2,16s/^# \{0,1\}//p' "${BASH_SOURCE[0]}"; exit 0 ;;
        *) echo "check_prereqs.sh: unknown option ${a}" >&2; exit 2 ;;
    esac
done

missing=()   # human-readable lines
apt=()       # Debian packages to install
rustup=()    # rustup steps

have() { command -v "$1" >/dev/null 2>&1; }
need_apt() { missing+=("$1"); apt+=("$2"); }

if ! have cargo || ! have rustc; then
    missing+=("cargo/rustc (Rust >= 1.95)")
    rustup+=("curl --proto '=https' --tlsv1.2 -sSf https://sh.rustup.rs | sh -s -- -y --default-toolchain 1.95")
else
    rv="$(rustc --version | awk '{print $2}')"
    if ! printf '1.95.0\n%s\n' "${rv%%-*}" | sort -V -C; then
        missing+=("rustc ${rv} is older than 1.95")
        rustup+=("rustup update stable")
    fi
fi
if ((want_tests)); then
    if have cargo && ! cargo fmt --version >/dev/null 2>&1; then
        missing+=("rustfmt"); rustup+=("rustup component add rustfmt")
    fi
    if have cargo && ! cargo clippy --version >/dev/null 2>&1; then
        missing+=("clippy"); rustup+=("rustup component add clippy")
    fi
fi
for t in cc c++ make; do
    have "${t}" || need_apt "${t} (C/C++ toolchain)" build-essential
done
if ! have python3; then
    need_apt "python3 >= 3.11 (with venv and headers)" python3
    apt+=(python3-venv python3-dev)
else
    if ! python3 -c 'import sys; sys.exit(0 if sys.version_info >= (3, 11) else 1)'; then
        missing+=("python3 >= 3.11 (found $(python3 -V 2>&1))")
    fi
    python3 -c 'import venv, ensurepip' >/dev/null 2>&1 \
        || need_apt "python3 venv module (with ensurepip)" python3-venv
    inc="$(python3 -c 'import sysconfig; print(sysconfig.get_paths()["include"])' 2>/dev/null || true)"
    [[ -n "${inc}" && -f "${inc}/Python.h" ]] \
        || need_apt "Python C headers (Python.h)" python3-dev
fi
if ((want_tests)); then
    # the test command builds the node with DDS Security (RustDDS's plugins link OpenSSL)
    have pkg-config || need_apt "pkg-config (finds OpenSSL for the node's security feature)" pkg-config
    { have pkg-config && pkg-config --exists openssl; } \
        || need_apt "OpenSSL headers (the node's security feature, built by the tests)" libssl-dev
    have openssl || need_apt "openssl (launch_scripts/make_keystore.sh, the security tests)" openssl
fi
have unshare || need_apt "unshare" util-linux
have ip || need_apt "ip" iproute2
have sha256sum || need_apt "sha256sum" coreutils
have git || need_apt "git" git

if ((${#missing[@]} == 0)); then
    exit 0
fi
{
    echo "gearbox_twin: this machine lacks what the build needs:"
    printf '  - %s\n' "${missing[@]}"
    if ((${#apt[@]})); then
        # shellcheck disable=SC2207  # word splitting of package names is intended
        uniq_apt=($(printf '%s\n' "${apt[@]}" | sort -u))
        echo "install with (Debian/Ubuntu):"
        echo "  sudo apt-get install -y ${uniq_apt[*]}"
    fi
    for r in "${rustup[@]}"; do echo "  ${r}"; done
    echo "(README.md, \"Prerequisites\")"
} >&2
exit 2
