#!/usr/bin/env bash
# README's test command: sets up what a fresh machine lacks (scripts/setup.sh), then runs every
# test of the workspace, the GUI and recording checks included, with the station's gamepad
# support (the `gamepad` feature, which needs the libudev-dev that setup installs); then proves
# the README's run command on a fresh machine: the station's default build with the system's
# -dev packages hidden.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
bash scripts/check-features.sh
bash scripts/check-flight-deps.sh
bash scripts/check-recorder-deps.sh
# No import circles between the modules of any crate (tests included); and the check can fail:
# two modules that import each other are a circle.
for src in protocol/src airside/flight/src airside/record/src airside/src gcs/src tests/src; do
    python3 scripts/module-cycles.py "$src" --tests
done
circle=$(mktemp -d)
mkdir -p "$circle/src"
printf 'pub mod a;\npub mod b;\n' >"$circle/src/lib.rs"
printf 'use crate::b::B;\npub struct A;\n' >"$circle/src/a.rs"
printf 'use crate::a::A;\npub struct B;\n' >"$circle/src/b.rs"
if python3 scripts/module-cycles.py "$circle/src" >/dev/null; then
    echo "test: module-cycles.py missed a circle" >&2
    exit 1
fi
rm -rf "$circle"
export XDG_RUNTIME_DIR="${XDG_RUNTIME_DIR:-$(mktemp -d)}"
export HELILAND_GUI_TESTS=1
export HELILAND_RERUN_TESTS=1
cargo test --workspace --all-targets --locked --features gcs/gamepad

# MAVLink end to end with an independent implementation (pymavlink, from setup.sh): the
# `airside` binary the test build above made (its integration tests need it), over loopback,
# signed, compared with the QUIC telemetry of the `gcs` binary beside it (`gcs headless
# --observe`, also built above for gcs's tests); about a minute at the test's default speed x2.
python3 tests/mavlink/test_mavlink.py "${CARGO_TARGET_DIR:-target}/debug/airside"

# The fresh-machine path of `cargo run --release -p gcs`: its default build links no system
# library found through pkg-config (libudev-sys, which the gamepad feature brings, is not in its
# graph), and it builds with pkg-config made to fail and no .pc file to find. In the dev profile,
# where the test build above compiled every dependency with the same features (checked by
# scripts/check-features.sh): only the station itself is compiled again, without its gamepad
# feature. (A build script that does not watch these variables keeps its result from the build
# above; BENCHMARKS.md has the same build cold, in a fresh target dir, with them hidden.)
if cargo tree --locked -p gcs -e normal,build -i libudev-sys >/dev/null 2>&1; then
    echo "test: the station's default build links libudev (a system -dev package):" >&2
    cargo tree --locked -p gcs -e normal,build -i libudev-sys >&2
    exit 1
fi
PKG_CONFIG=false PKG_CONFIG_PATH=/nonexistent PKG_CONFIG_LIBDIR=/nonexistent \
    cargo build --locked -p gcs
echo "test: the station builds with the system's -dev packages hidden"

# The station without its embedded vehicle (`--no-default-features`: it connects to a vehicle
# elsewhere) links neither the simulator nor the flight stack, and builds.
nosim=$(cargo tree --locked -p gcs --no-default-features -e normal,build --prefix none |
    awk '{print $1}' | grep -xE 'airside|flight' || true)
if [ -n "$nosim" ]; then
    echo "test: the station without the embedded feature still links:" $nosim >&2
    exit 1
fi
cargo build --locked -p gcs --no-default-features
echo "test: the station builds without the embedded vehicle, on protocol and the recorder"
