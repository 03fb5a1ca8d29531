#!/bin/bash
# Run a quadctl study on a Slurm cluster: one shard per array task, then a merge job that
# starts when every shard has finished. Submit with
#
#   STUDY=studies/mass-uncertainty.toml SHARDS=16 bash examples/slurm/sweep.sbatch
#
# (this script submits itself twice: the array, then the dependent merge). Each shard writes
# its own folder $OUT/shard-I-of-N; a task that is pre-empted or times out resumes where it
# stopped when it is requeued (the same command into the same folder keeps journaled rows).
# The merged $OUT/study has the same runs.parquet and study.json as a run on one machine.
#SBATCH --job-name=quadctl-sweep
#SBATCH --cpus-per-task=4
#SBATCH --time=02:00:00
#SBATCH --requeue
#SBATCH --output=slurm-%x-%A_%a.out

set -euo pipefail
STUDY=${STUDY:-studies/mass-uncertainty.toml}
SHARDS=${SHARDS:-8}
OUT=${OUT:-out/$(basename "$STUDY" .toml)}
QUADCTL=${QUADCTL:-quadctl}

if [[ -z "${SLURM_JOB_ID:-}" ]]; then
    # Submitting from a login node.
    mkdir -p "$OUT"
    array=$(sbatch --parsable --array=1-"$SHARDS" \
        --export=ALL,STUDY="$STUDY",SHARDS="$SHARDS",OUT="$OUT",QUADCTL="$QUADCTL",ROLE=shard "$0")
    sbatch --dependency=afterok:"$array" --cpus-per-task=1 --job-name=quadctl-merge \
        --export=ALL,STUDY="$STUDY",SHARDS="$SHARDS",OUT="$OUT",QUADCTL="$QUADCTL",ROLE=merge "$0"
    echo "submitted shards $array (1-$SHARDS) and a merge into $OUT/study"
    exit 0
fi

case "${ROLE:-shard}" in
shard)
    I=${SLURM_ARRAY_TASK_ID}
    "$QUADCTL" sweep "$STUDY" --shard "$I/$SHARDS" --threads "${SLURM_CPUS_PER_TASK:-1}" \
        --out "$OUT/shard-$I-of-$SHARDS"
    ;;
merge)
    parts=()
    for i in $(seq 1 "$SHARDS"); do parts+=("$OUT/shard-$i-of-$SHARDS"); done
    "$QUADCTL" merge "${parts[@]}" --out "$OUT/study"
    ;;
esac
