#!/usr/bin/env bash
# paper_report.sh - regenerate docs/paper/ (our results beside the paper's claims, with PNGs):
# builds the offline program and runs `gearbox_twin paper-report --out docs/paper`.
# Extra arguments go to the command, e.g. `launch_scripts/paper_report.sh --jobs 1`.
# Opens no network; takes about 5-10 s of wall time on 2 cores after the build.
set -euo pipefail
repo="$(cd -- "$(dirname -- "${BASH_SOURCE[0]}")/.." && pwd -P)"
cd "${repo}"
cargo build --release --no-default-features --bin gearbox_twin
exec "${CARGO_TARGET_DIR:-${repo}/target}/release/gearbox_twin" paper-report --out docs/paper "$@"
