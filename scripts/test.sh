#!/usr/bin/env bash
# The test command of README.md: sets up what is missing, then runs every test of the workspace.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo test --workspace --all-targets --locked
