#!/usr/bin/env bash
# README's test command: sets up what a fresh machine lacks (scripts/setup.sh), then runs every
# test of the workspace, the GUI and recording checks included.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
export XDG_RUNTIME_DIR="${XDG_RUNTIME_DIR:-$(mktemp -d)}"
export HELILAND_GUI_TESTS=1
export HELILAND_RERUN_TESTS=1
cargo test --workspace --all-targets --locked
