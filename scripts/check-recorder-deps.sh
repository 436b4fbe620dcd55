#!/usr/bin/env bash
# The recorder knows the vehicle only through the protocol: the `recorder` crate's dependency
# tree (its tests' included) holds neither the simulator (`airside`) nor the flight stack
# (`flight`), nor the station, so the station can record a remote vehicle without linking a
# simulated one, and a recording draws what the vehicle says about itself.
set -euo pipefail
cd "$(dirname "$0")/.."
tree=$(cargo tree --locked -p recorder -e normal,build,dev --prefix none | awk '{print $1}' | sort -u)
bad=$(grep -xE 'airside|flight|gcs|eframe|egui.*|wgpu.*|nalgebra' <<<"$tree" || true)
if [ -n "$bad" ]; then
    echo "check-recorder-deps: the recorder crate depends on:" $bad >&2
    for c in $bad; do cargo tree --locked -p recorder -e normal,build,dev -i "$c" >&2; done
    exit 1
fi
echo "check-recorder-deps: recorder depends on no simulator, flight stack or station"
