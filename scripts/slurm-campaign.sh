#!/usr/bin/env bash
# A landing campaign on a Slurm cluster: one job-array task per shard (`airside campaign --shard
# K/N`), then a merge job that depends on the array (`--dependency=afterany`) and either merges
# the shards (`airside campaign merge`) or resubmits the shards that did not finish, at most
# --retries times. Slurm does the scheduling; this script only says what to submit.
#
#   scripts/slurm-campaign.sh submit --dir DIR --runs R --shards N [--seed-base S]
#       [--profile P] [--config F] [--bin PATH] [--jobs-per-shard J] [--retries M]
#       [--max-parallel P] [-- SBATCH_OPTION...]
#   scripts/slurm-campaign.sh submit --dir DIR [--retries M] [-- SBATCH_OPTION...]   # resume
#   scripts/slurm-campaign.sh status DIR
#
# DIR must be on a file system the nodes share. The first submit stages the binary (default
# target/release/airside), the configuration and this script in DIR/bin, so a rebuild meanwhile
# changes nothing; each task copies them to its node with `sbcast`. A shard writes
# DIR/shards/K (and resumes there with --resume, keeping the runs it had finished), its log is
# DIR/logs/shard-K-jobJ.out, the merged campaign DIR/merged, and DIR/launcher.log says what was
# submitted. Submitting again to the same DIR resumes: only the shards not finished are
# submitted, then the merge. SBATCH_OPTIONs (e.g. --partition=P --time=2:00:00 --account=A) go
# to every job. Exit status 2 on bad arguments.
set -euo pipefail

die() { echo "slurm-campaign: $*" >&2; exit 2; }
log() { echo "$(date -u +%FT%TZ) $*" | tee -a "$DIR/launcher.log"; }

usage() {
    sed -n '2,/^set -euo/p' "$0" | sed '$d; s/^# \{0,1\}//' >&2
    exit 2
}

# Array indices as Slurm ranges: 1 2 3 5 -> 1-3,5.
ranges() {
    local out="" start="" prev="" k
    for k in "$@" ""; do
        if [ -n "$k" ] && [ -n "$prev" ] && [ "$k" -eq $((prev + 1)) ]; then prev=$k; continue; fi
        if [ -n "$start" ]; then
            if [ "$start" = "$prev" ]; then out+="${out:+,}$start"; else out+="${out:+,}$start-$prev"; fi
        fi
        start=$k
        prev=$k
    done
    echo "$out"
}

load() {
    [ -s "$DIR/campaign.env" ] || die "$DIR: no campaign here (campaign.env missing)"
    # shellcheck source=/dev/null
    . "$DIR/campaign.env"
    BIN="$DIR/bin/airside"
}

# The shards whose folder does not hold all their runs.
unfinished() {
    local k
    for ((k = 1; k <= SHARDS; k++)); do
        "$BIN" campaign status --quiet "$DIR/shards/$k" 2>/dev/null || echo "$k"
    done
}

submit_jobs() { # ATTEMPT SHARD...
    local attempt=$1 array merge
    shift
    local spec
    spec=$(ranges "$@")
    array=$(sbatch --parsable --job-name="$NAME" --array="$spec%$MAX_PARALLEL" \
        --cpus-per-task="$JOBS" --output="$DIR/logs/shard-%a-job%A.out" \
        "${SBATCH_ARGS[@]}" "$DIR/bin/slurm-campaign.sh" shard "$DIR")
    array=${array%%;*}
    merge=$(sbatch --parsable --job-name="$NAME-merge" --dependency="afterany:$array" \
        --cpus-per-task=1 --output="$DIR/logs/merge-job%j.out" \
        "${SBATCH_ARGS[@]}" "$DIR/bin/slurm-campaign.sh" finalize "$DIR" "$attempt")
    merge=${merge%%;*}
    log "attempt $attempt: array job $array for shards $spec; merge job $merge"
}

cmd_submit() {
    local runs="" shards="" seed_base=1000 profile=default config="" bin="" jobs=1
    local retries="" max_parallel="" sbatch_args=() campaign_opts=0
    while [ $# -gt 0 ]; do
        case $1 in
        --dir) DIR=$2; shift 2 ;;
        --runs) runs=$2; campaign_opts=1; shift 2 ;;
        --shards) shards=$2; campaign_opts=1; shift 2 ;;
        --seed-base) seed_base=$2; campaign_opts=1; shift 2 ;;
        --profile) profile=$2; campaign_opts=1; shift 2 ;;
        --config) config=$2; campaign_opts=1; shift 2 ;;
        --bin) bin=$2; campaign_opts=1; shift 2 ;;
        --jobs-per-shard) jobs=$2; campaign_opts=1; shift 2 ;;
        --max-parallel) max_parallel=$2; shift 2 ;;
        --retries) retries=$2; shift 2 ;;
        --) shift; sbatch_args=("$@"); break ;;
        -h | --help) usage ;;
        *) die "unknown argument \`$1\` (see --help)" ;;
        esac
    done
    [ -n "${DIR:-}" ] || die "--dir DIR is required"
    [ -z "$retries" ] || [[ $retries =~ ^[0-9]+$ ]] || die "--retries $retries: expected a whole number"
    [ -z "$max_parallel" ] || [[ $max_parallel =~ ^[1-9][0-9]*$ ]] ||
        die "--max-parallel $max_parallel: expected a whole number, at least 1"
    command -v sbatch >/dev/null || die "sbatch not found: run this where Slurm's commands are"
    mkdir -p "$DIR"
    DIR=$(cd "$DIR" && pwd)
    if [ -s "$DIR/campaign.env" ]; then
        [ $campaign_opts = 0 ] || die "$DIR holds a campaign already: resume it with \`submit --dir $DIR\` alone (or give another --dir)"
        load
        [ -z "$retries" ] || RETRIES=$retries
        [ -z "$max_parallel" ] || MAX_PARALLEL=$max_parallel
        [ ${#sbatch_args[@]} = 0 ] || SBATCH_ARGS=("${sbatch_args[@]}")
        local queued
        queued=$(squeue -h -n "$NAME,$NAME-merge" -o %i | tr '\n' ' ')
        [ -z "$queued" ] || die "jobs of this campaign are still queued or running ($queued): wait for them, or scancel them first"
    else
        [[ $runs =~ ^[1-9][0-9]*$ ]] || die "--runs ${runs:-(missing)}: expected a whole number of runs, at least 1"
        [[ $shards =~ ^[1-9][0-9]*$ ]] || die "--shards ${shards:-(missing)}: expected a whole number of shards, at least 1"
        [ "$shards" -le "$runs" ] || die "--shards $shards: more shards than the $runs runs"
        [[ $seed_base =~ ^[0-9]+$ ]] || die "--seed-base $seed_base: expected a whole number"
        [[ $jobs =~ ^[1-9][0-9]*$ ]] || die "--jobs-per-shard $jobs: expected a whole number, at least 1"
        bin=${bin:-$(dirname "$0")/../target/release/airside}
        [ -x "$bin" ] || die "--bin $bin: not an executable (cargo build --release -p airside)"
        [ -z "$config" ] || [ -r "$config" ] || die "--config $config: cannot read it"
        mkdir -p "$DIR/bin" "$DIR/shards" "$DIR/logs"
        cp "$bin" "$DIR/bin/airside"
        cp "$0" "$DIR/bin/slurm-campaign.sh"
        if [ -n "$config" ]; then cp "$config" "$DIR/bin/config.toml"; fi
        # Refuse what airside refuses (profile, configuration, seeds) before anything is queued.
        "$DIR/bin/airside" campaign --dry-run --runs "$runs" --seed-base "$seed_base" \
            --profile "$profile" ${config:+--config "$DIR/bin/config.toml"} \
            --shard "1/$shards" --out "$DIR/shards/1" >/dev/null ||
            { rm -rf "$DIR/bin"; die "airside refused the campaign (above)"; }
        NAME="heliland-$(basename "$DIR")-$(od -An -N3 -tx1 /dev/urandom | tr -d ' \n')"
        RUNS=$runs SHARDS=$shards SEED_BASE=$seed_base PROFILE=$profile JOBS=$jobs
        MAX_PARALLEL=${max_parallel:-1000} RETRIES=${retries:-2} SBATCH_ARGS=("${sbatch_args[@]}")
        CONFIG=$([ -n "$config" ] && echo 1 || echo "")
        BIN="$DIR/bin/airside"
    fi
    write_env
    mapfile -t missing < <(unfinished)
    if [ ${#missing[@]} = 0 ]; then
        local merge
        merge=$(sbatch --parsable --job-name="$NAME-merge" --cpus-per-task=1 \
            --output="$DIR/logs/merge-job%j.out" "${SBATCH_ARGS[@]}" \
            "$DIR/bin/slurm-campaign.sh" finalize "$DIR" 0)
        log "every shard finished; merge job ${merge%%;*}"
    else
        submit_jobs 0 "${missing[@]}"
    fi
}

write_env() {
    {
        printf 'NAME=%q\nRUNS=%q\nSHARDS=%q\nSEED_BASE=%q\nPROFILE=%q\nJOBS=%q\n' \
            "$NAME" "$RUNS" "$SHARDS" "$SEED_BASE" "$PROFILE" "$JOBS"
        printf 'MAX_PARALLEL=%q\nRETRIES=%q\nCONFIG=%q\n' "$MAX_PARALLEL" "$RETRIES" "$CONFIG"
        printf 'SBATCH_ARGS=('
        [ ${#SBATCH_ARGS[@]} = 0 ] || printf '%q ' "${SBATCH_ARGS[@]}"
        printf ')\n'
    } >"$DIR/campaign.env.tmp"
    mv "$DIR/campaign.env.tmp" "$DIR/campaign.env"
}

# One array task: shard $SLURM_ARRAY_TASK_ID of the campaign, resumed where it stopped.
cmd_shard() {
    DIR=$1
    load
    local k=${SLURM_ARRAY_TASK_ID:?not in a Slurm array task} bin=$BIN config=()
    # Ship the binary and configuration to the node's own disk, as Slurm does for big jobs (a
    # task killed outright leaves its copy there, in the job's TMPDIR).
    NODE_DIR="${TMPDIR:-/tmp}/heliland-$SLURM_JOB_ID"
    trap 'rm -rf "$NODE_DIR"' EXIT
    if mkdir -p "$NODE_DIR" && sbcast --force "$BIN" "$NODE_DIR/airside"; then
        bin="$NODE_DIR/airside"
    else
        echo "sbcast failed: running $BIN from the shared folder"
    fi
    if [ -n "$CONFIG" ]; then
        config=(--config "$DIR/bin/config.toml")
        if sbcast --force "$DIR/bin/config.toml" "$NODE_DIR/config.toml"; then
            config=(--config "$NODE_DIR/config.toml")
        fi
    fi
    echo "shard $k/$SHARDS on $(hostname), job $SLURM_JOB_ID, binary $bin"
    "$bin" campaign --runs "$RUNS" --seed-base "$SEED_BASE" --profile "$PROFILE" "${config[@]}" \
        --jobs "${SLURM_CPUS_PER_TASK:-$JOBS}" --shard "$k/$SHARDS" --resume --out "$DIR/shards/$k"
}

# The merge job: merge when every shard finished, else resubmit the others (up to RETRIES).
cmd_finalize() {
    DIR=$1
    local attempt=$2
    load
    mapfile -t missing < <(unfinished)
    if [ ${#missing[@]} = 0 ]; then
        local dirs=() k
        for ((k = 1; k <= SHARDS; k++)); do dirs+=("$DIR/shards/$k"); done
        if ! "$BIN" campaign merge "${dirs[@]}" --out "$DIR/merged"; then
            log "failed: the merge (job ${SLURM_JOB_ID:-}) refused the shards: see its log in $DIR/logs"
            exit 1
        fi
        log "merged into $DIR/merged"
    elif [ "$attempt" -lt "$RETRIES" ]; then
        log "attempt $attempt: shards $(ranges "${missing[@]}") did not finish; resubmitting"
        submit_jobs $((attempt + 1)) "${missing[@]}"
    else
        log "failed: shards $(ranges "${missing[@]}") did not finish after $RETRIES retries (logs: $DIR/logs/shard-K-job*.out); resume with: scripts/slurm-campaign.sh submit --dir $DIR"
        exit 1
    fi
}

cmd_status() {
    DIR=$(cd "${1:?usage: status DIR}" && pwd)
    load
    local dirs=() k
    for ((k = 1; k <= SHARDS; k++)); do dirs+=("$DIR/shards/$k"); done
    squeue -h -n "$NAME,$NAME-merge" -o "%.12i %.10T %.20j %R" 2>/dev/null || true
    "$BIN" campaign status "${dirs[@]}"
}

[ $# -ge 1 ] || usage
case $1 in
submit) shift; cmd_submit "$@" ;;
shard) shift; cmd_shard "$@" ;;
finalize) shift; cmd_finalize "$@" ;;
status) shift; cmd_status "$@" ;;
-h | --help) usage ;;
*) die "unknown command \`$1\` (submit, status)" ;;
esac
