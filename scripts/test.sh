#!/usr/bin/env bash
# README's test command: sets up what a fresh machine lacks, then runs every test of the
# workspace.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo test --workspace --all-targets --locked
