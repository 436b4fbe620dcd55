#!/usr/bin/env bash
# The flight stack stays apart from its simulator: the `flight` crate's dependency tree (its
# tests' included) holds no simulation, no randomness, no I/O runtime, link or recorder, so a
# real helicopter or another simulator can take the plant's place and nothing else changes.
set -euo pipefail
cd "$(dirname "$0")/.."
tree=$(cargo tree --locked -p flight -e normal,build,dev --prefix none | awk '{print $1}' | sort -u)
bad=$(grep -xE 'airside|gcs|protocol|recorder|rand|rand_.*|re_.*|rerun|tokio|quinn|eframe|egui.*|wgpu.*|ctrlc' \
    <<<"$tree" || true)
if [ -n "$bad" ]; then
    echo "check-flight-deps: the flight crate depends on:" $bad >&2
    for c in $bad; do cargo tree --locked -p flight -e normal,build,dev -i "$c" >&2; done
    exit 1
fi
echo "check-flight-deps: flight depends on no simulation, randomness, runtime, link or recorder"
