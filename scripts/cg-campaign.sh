#!/usr/bin/env bash
# Instructions per simulated second of a campaign's landings, a load-independent measure of the
# closed loop's cost (BENCHMARKS.md, "Full stack, camera in the loop"): valgrind's callgrind on
# `airside campaign --runs N --jobs 1`, over the simulated seconds the campaign reports.
# Usage: bash scripts/cg-campaign.sh [RUNS] (default 5); BIN=path/to/airside; OUT=dir (kept:
# cg.out for callgrind_annotate); CAMPAIGN_ARGS="..." (e.g. --config F).
set -euo pipefail
cd "$(dirname "$0")/.."
runs=${1:-5}
bin=${BIN:-target/release/airside}
[ -x "$bin" ] || cargo build --release -p airside --locked
command -v valgrind >/dev/null || { echo "valgrind is needed" >&2; exit 2; }
out=${OUT:-$(mktemp -d)}
mkdir -p "$out"
rm -rf "$out/c"
# shellcheck disable=SC2086
valgrind --tool=callgrind --callgrind-out-file="$out/cg.out" "$bin" campaign --runs "$runs" \
    --jobs 1 --out "$out/c" ${CAMPAIGN_ARGS:-} >"$out/log" 2>&1
ir=$(grep "refs" "$out/log" | awk '{print $NF}' | tr -d ,)
python3 - "$out" "$ir" <<'PY'
import csv, json, sys
out, ir = sys.argv[1], float(sys.argv[2])
rows = list(csv.DictReader(open(out + "/c/runs.csv")))
sim = json.load(open(out + "/c/timing.json"))["simulated_s"]
print(f"{len(rows)} runs, {sim:.1f} simulated s, {ir / 1e9:.2f} G instructions, "
      f"{ir / 1e6 / sim:.1f} M per simulated second (profile: {out}/cg.out)")
PY
