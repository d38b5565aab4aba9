#!/usr/bin/env bash
# tests/run_all.sh — the whole test suite of gearbox_twin, from nothing (README, command two).
#
#   1. cargo fmt --check
#   2. cargo deny check                            (licences, bans, sources; advisories when the
#                                                   RustSec database can be fetched)
#      cargo clippy --workspace --all-targets      (all features: core, CLI and ROS node; and
#                                                   the core and CLI without the node)
#   3. cargo test --workspace                      (Rust unit and integration tests; none of
#                                                   them opens DDS outside a namespace)
#   4. cargo build --release --bins --features security
#                                                  (the node, the CLI and the secured DDS peer the
#                                                   interop tests run: one release build, which
#                                                   the interop and colcon builds reuse)
#   5. tests/interop/run.sh                        (sets up the ROS 2 Jazzy venv with pinned
#                                                   wheels and builds msg/ into it, then runs the
#                                                   rclpy interop tests inside ONE private
#                                                   network namespace, bounded in time)
#
# Needs: README.md "Prerequisites" (Rust with rustfmt and clippy, a C/C++ toolchain, python3 ≥
# 3.11 with venv and headers, unshare and ip; checked first by launch_scripts/check_prereqs.sh).
# Everything else (crates, cargo-deny, wheels, message package) it fetches itself.
set -euo pipefail

repo="$(cd -- "$(dirname -- "${BASH_SOURCE[0]}")/.." && pwd -P)"
cd "${repo}"
start=$(date +%s)
step() { printf '\n==[ %s ]== (%ds)\n' "$1" "$(( $(date +%s) - start ))"; }

step "prerequisites (launch_scripts/check_prereqs.sh)"
launch_scripts/check_prereqs.sh --tests

step "cargo fmt --check"
cargo fmt --all -- --check

step "cargo deny check (licences, bans, sources; advisories when the database can be fetched)"
# cargo-deny at a pinned version, built the first time (~5 min) into the user's cache
# directory (GEARBOX_TWIN_TOOLS_DIR, default ~/.cache/gearbox_twin/tools), which outlives the
# clone, as cargo's own registry cache does.
tools="${GEARBOX_TWIN_TOOLS_DIR:-${XDG_CACHE_HOME:-${HOME}/.cache}/gearbox_twin/tools}"
if ! PATH="${tools}/bin:${PATH}" cargo deny --version 2>/dev/null | grep -q "0.22.2"; then
    cargo install --locked --quiet cargo-deny@0.22.2 --root "${tools}"
fi
export PATH="${tools}/bin:${PATH}"
cargo deny --locked check --hide-inclusion-graph licenses bans sources
# The RustSec database is a git repository on GitHub: machines without access to it (these
# CI machines) skip the advisories check and say so.
if timeout 120 cargo deny fetch db >/dev/null 2>&1; then
    cargo deny --locked check --hide-inclusion-graph advisories
else
    echo "cargo deny check advisories: SKIPPED (the RustSec advisory database could not be fetched from GitHub)"
fi

step "cargo clippy --workspace --all-targets -- -D warnings (all features, then without the node)"
cargo clippy --locked --workspace --all-targets -- -D warnings
cargo clippy --locked -p gearbox_twin -p gearbox_twin_core --no-default-features --all-targets -- -D warnings

step "cargo test --workspace"
cargo test --locked --workspace

step "cargo build --release --bins --features security"
cargo build --locked --release --bins --features security

step "interop tests (ROS 2 Jazzy rclpy, private network namespace)"
tests/interop/run.sh

step "all tests passed"
