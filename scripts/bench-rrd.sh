#!/usr/bin/env bash
# The cost of recording a landing (BENCHMARKS.md, "Recording"): `airside land --seed S` with and
# without `--rrd`, alternating so machine load hits both alike. Reports wall time and CPU time
# (user + sys, all threads: the recorder's batcher and file writer included); on a shared
# machine the CPU time is the steadier figure.
# Usage: bash scripts/bench-rrd.sh [SEEDS...] (default 1 2 3); REPS=N (default 2); RRD_ARGS="..."
# (extra arguments of the recorded run, e.g. --rrd-camera-every 10);
# BIN=path/to/airside (default target/release/airside).
set -euo pipefail
cd "$(dirname "$0")/.."
bin=${BIN:-target/release/airside}
[ -x "$bin" ] || cargo build --release -p airside --locked
out=$(mktemp -d)
reps=${REPS:-2}
if [ $# -gt 0 ]; then seeds=("$@"); else seeds=(1 2 3); fi
measure() { /usr/bin/time -f "%e %U %S" -o "$out/t" "$@" >/dev/null; awk '{printf "%s %.2f", $1, $2 + $3}' "$out/t"; }
sum() { echo "$1 + $2" | bc; }
wp=0; cp=0; wr=0; cr=0
printf '%-5s %-4s %9s %9s %9s %9s %7s\n' seed rep wall_s cpu_s wall_rrd cpu_rrd rrd_MB
for s in "${seeds[@]}"; do
    for r in $(seq 1 "$reps"); do
        read -r w1 c1 <<<"$(measure "$bin" land --seed "$s" --json)"
        read -r w2 c2 <<<"$(measure "$bin" land --seed "$s" --json --rrd "$out/s$s.rrd" ${RRD_ARGS:-})"
        mb=$(du -m "$out/s$s.rrd" | cut -f1)
        wp=$(sum "$wp" "$w1"); cp=$(sum "$cp" "$c1"); wr=$(sum "$wr" "$w2"); cr=$(sum "$cr" "$c2")
        printf '%-5s %-4s %9.2f %9.2f %9.2f %9.2f %7s\n' "$s" "$r" "$w1" "$c1" "$w2" "$c2" "$mb"
    done
done
printf 'total: wall %.1f s -> %.1f s (%+.1f %%), cpu %.1f s -> %.1f s (%+.1f %%)\n' \
    "$wp" "$wr" "$(echo "($wr / $wp - 1) * 100" | bc -l)" \
    "$cp" "$cr" "$(echo "($cr / $cp - 1) * 100" | bc -l)"
rm -rf "$out"
