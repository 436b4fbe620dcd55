#!/usr/bin/env bash
# The cost of recording a landing (BENCHMARKS.md, "Recording"): wall time of
# `airside land --seed S` with and without `--rrd`, release build, alternating so machine load
# hits both alike. Usage: bash scripts/bench-rrd.sh [SEEDS...] (default 1 2 3), REPS=N (default 2).
set -euo pipefail
cd "$(dirname "$0")/.."
bin=target/release/airside
[ -x "$bin" ] || cargo build --release -p airside --locked
out=$(mktemp -d)
reps=${REPS:-2}
seeds=("${@:-1 2 3}")
[ $# -gt 0 ] || seeds=(1 2 3)
wall() { local t0 t1; t0=$(date +%s.%N); "$@" >/dev/null; t1=$(date +%s.%N); echo "$t1 - $t0" | bc; }
total_plain=0; total_rrd=0
printf '%-6s %-4s %10s %10s %8s %10s\n' seed rep plain_s rrd_s ratio rrd_MB
for s in "${seeds[@]}"; do
    for r in $(seq 1 "$reps"); do
        p=$(wall "$bin" land --seed "$s" --json)
        q=$(wall "$bin" land --seed "$s" --json --rrd "$out/s$s.rrd")
        mb=$(du -m "$out/s$s.rrd" | cut -f1)
        total_plain=$(echo "$total_plain + $p" | bc); total_rrd=$(echo "$total_rrd + $q" | bc)
        printf '%-6s %-4s %10.2f %10.2f %8.3f %10s\n' "$s" "$r" "$p" "$q" "$(echo "$q / $p" | bc -l)" "$mb"
    done
done
printf 'total  plain %.2f s  with --rrd %.2f s  overhead %+.1f %%\n' "$total_plain" "$total_rrd" \
    "$(echo "($total_rrd / $total_plain - 1) * 100" | bc -l)"
rm -rf "$out"
