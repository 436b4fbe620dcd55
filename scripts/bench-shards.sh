#!/usr/bin/env bash
# One-machine `airside campaign --jobs 2` against a Slurm job array on the private single-node cluster
# (scripts/slurm-local.sh; root), same seeds; prints wall times, checks the outputs are identical.
#   [B=binary] [RUNS=100] [SHARDS=10] [SEED=1000] [OUT=dir] bash scripts/bench-shards.sh
set -euo pipefail
cd "$(dirname "$0")/.."
B=${B:-$PWD/target/release/airside}
RUNS=${RUNS:-100}; SHARDS=${SHARDS:-10}; SEED=${SEED:-1000}
R=${OUT:-/tmp/heliland-bench-shards}; rm -rf $R; mkdir -p $R
t0=$(date +%s.%N)
nice -n 10 $B campaign --runs $RUNS --seed-base $SEED --jobs 2 --out $R/one > $R/one.log
t1=$(date +%s.%N)
echo "one-machine wall $(echo "$t1 - $t0" | bc) s"
nice -n 10 bash scripts/slurm-local.sh start $R/slurm > /dev/null
export SLURM_CONF=$R/slurm/slurm.conf
t2=$(date +%s.%N)
bash scripts/slurm-campaign.sh submit --dir $R/camp --runs $RUNS --shards $SHARDS --seed-base $SEED --bin $B > /dev/null
until grep -q -e 'merged into' -e failed $R/camp/launcher.log; do sleep 0.2; done
t3=$(date +%s.%N)
echo "slurm wall $(echo "$t3 - $t2" | bc) s (submit to merged)"
for f in runs.csv summary.json scatter.png reports.cbor; do cmp $R/one/$f $R/camp/merged/$f && echo "$f identical"; done
python3 - $R <<'PY'
import json,sys,glob
r=sys.argv[1]
one=json.load(open(f"{r}/one/timing.json"))
sh=[json.load(open(f)) for f in glob.glob(f"{r}/camp/shards/*/timing.json")]
print("one: runs wall sum %.1f s, wall %.1f s"%(one["run_wall_s"],one["wall_s"]))
print("shards: runs wall sum %.1f s, shard walls sum %.1f s, n=%d"%(sum(s["run_wall_s"] for s in sh),sum(s["wall_s"] for s in sh),len(sh)))
PY
bash scripts/slurm-local.sh stop $R/slurm
