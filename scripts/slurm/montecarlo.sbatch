#!/bin/bash
# One shard of a sharded Monte Carlo run, as a Slurm job array task: task K of an array 1-N
# runs `tether experiment montecarlo ... --shard K/N --out PARTS/part-K.json`.
#
#   sbatch --array=1-N scripts/slurm/montecarlo.sbatch PARTS_DIR [montecarlo options...]
#
# e.g. `... PARTS --scenario both --trials 100000 --seed 7` (every task gets the same options:
# the trials of shard K are K-1, K-1+N, ... with the whole run's per-trial seeds). PARTS_DIR must
# be on a filesystem the merge job also sees (the cluster's shared /home or scratch).
# scripts/slurm/submit.sh submits the array and the merge that depends on it.
#SBATCH --job-name=tether-mc
#SBATCH --cpus-per-task=1
set -euo pipefail
tether=${TETHER:-tether}
parts=${1:?usage: sbatch --array=1-N montecarlo.sbatch PARTS_DIR [montecarlo options...]}
shift
if [ -z "${SLURM_ARRAY_TASK_ID:-}" ]; then
  echo "montecarlo.sbatch: not an array task; submit with sbatch --array=1-N" >&2
  exit 2
fi
n=$SLURM_ARRAY_TASK_COUNT
# Shard K/N is task K: the array must be exactly 1-N (no gaps, no step, not from 0).
if [ "$SLURM_ARRAY_TASK_MIN" != 1 ] || [ "$SLURM_ARRAY_TASK_MAX" != "$n" ]; then
  echo "montecarlo.sbatch: array ${SLURM_ARRAY_TASK_MIN}-${SLURM_ARRAY_TASK_MAX} of $n tasks; expected --array=1-$n" >&2
  exit 2
fi
mkdir -p "$parts"
echo "tether-mc: shard $SLURM_ARRAY_TASK_ID/$n on $(hostname), job $SLURM_ARRAY_JOB_ID"
# As many threads as the task's CPUs, unless the options say.
threads=(--threads "${SLURM_CPUS_PER_TASK:-1}")
for a in "$@"; do
  case $a in --threads | --threads=*) threads=() ;; esac
done
exec "$tether" experiment montecarlo "$@" "${threads[@]}" \
  --shard "$SLURM_ARRAY_TASK_ID/$n" --out "$parts/part-$SLURM_ARRAY_TASK_ID.json"
