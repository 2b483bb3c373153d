#!/bin/bash
# A localbt batch as a Slurm job array: task K of N runs `localbt run --shard K/N` into its own
# folder; a last job, started only when every task of the array has ended, merges the folders.
#
#   sbatch examples/slurm-array.sh JOBS.jsonl OUT     # submits the array; its first task submits
#                                                     # the merge (with "$0", the spooled script)
#
# The shards are chosen by a hash of each job's id, so every task computes its own part without
# talking to the others; a task that was cut short (time limit, preemption) is resubmitted with
# `sbatch --array=K examples/slurm-array.sh JOBS OUT` and resumes where it stopped. OUT and the
# jobs file must be on a filesystem every node sees. Each task loads the models once and uses
# its allocation's cores (--cpus-per-task) as decoder threads; with more cores per task,
# --workers splits them over several processes of one node.
#
#SBATCH --job-name=localbt
#SBATCH --array=1-8
# At least 2 cores a task: the sentence encoder takes min(2, cores) threads, and its vectors
# differ between 1 and 2 threads (docs/benchmarks.md), so every shard should have the same.
#SBATCH --cpus-per-task=2
#SBATCH --mem=3G
#SBATCH --time=12:00:00
#SBATCH --output=localbt-%A_%a.log

set -euo pipefail

JOBS=${1:?usage: sbatch examples/slurm-array.sh JOBS OUT}
OUT=${2:?usage: sbatch examples/slurm-array.sh JOBS OUT}
LOCALBT=${LOCALBT:-localbt}   # e.g. LOCALBT=/path/to/localbt/.venv/bin/localbt

if [ "${LOCALBT_MERGE:-}" = 1 ]; then
    # The merge job: one folder per task of the array, all of them ended.
    shards=()
    for k in $(seq 1 "${LOCALBT_SHARDS:?}"); do shards+=("$OUT/shard-$k"); done
    exec "$LOCALBT" merge "${shards[@]}" --out "$OUT/merged"
fi

if [ -z "${SLURM_ARRAY_TASK_ID:-}" ]; then
    echo "submit this script with sbatch: it is a job array" >&2
    exit 2
fi

# Submitted once, by the array's first task: the merge waits until the whole array has ended
# (afterany: a task with failed jobs still wrote its folder; merge refuses an unfinished one and
# says which shard to resubmit).
if [ "$SLURM_ARRAY_TASK_ID" = "$SLURM_ARRAY_TASK_MIN" ] && [ ! -e "$OUT/.merge-submitted" ]; then
    mkdir -p "$OUT"
    touch "$OUT/.merge-submitted"
    sbatch --dependency="afterany:$SLURM_ARRAY_JOB_ID" --job-name=localbt-merge \
        --cpus-per-task=1 --time=1:00:00 --output="localbt-merge-%j.log" \
        --export="ALL,LOCALBT_MERGE=1,LOCALBT_SHARDS=$SLURM_ARRAY_TASK_COUNT" \
        "$0" "$JOBS" "$OUT"
fi

K=$SLURM_ARRAY_TASK_ID
N=$SLURM_ARRAY_TASK_COUNT
# --resume: a resubmitted task skips the jobs it finished before; a fresh folder is created.
# Exit code 1 means some jobs failed (each is recorded in the shard's summary.json); that is not a
# reason to stop the array, so it is reported and the task ends successfully.
status=0
"$LOCALBT" run "$JOBS" --out "$OUT/shard-$K" --shard "$K/$N" --resume \
    --threads "${SLURM_CPUS_PER_TASK:-2}" --quiet || status=$?
if [ "$status" -gt 1 ]; then exit "$status"; fi
echo "shard $K/$N done (exit $status)"
