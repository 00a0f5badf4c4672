#!/bin/bash
# The merge of a sharded run: checks that every part PARTS/part-1.json .. part-N.json is there,
# then `tether experiment merge` computes the whole run's statistics (bit for bit those of an
# unsharded run) into OUT. A missing part is named with its array task's log; nothing is merged.
#
#   sbatch --dependency=afterok:ARRAY_JOB scripts/slurm/merge.sbatch PARTS_DIR N OUT.json
#
# scripts/slurm/submit.sh submits it twice: afterok (the merge) and afternotok (when a task
# failed: the same checks, which then say which shard is missing and fail).
#SBATCH --job-name=tether-merge
set -euo pipefail
tether=${TETHER:-tether}
parts=${1:?usage: merge.sbatch PARTS_DIR N OUT.json}
n=${2:?usage: merge.sbatch PARTS_DIR N OUT.json}
out=${3:?usage: merge.sbatch PARTS_DIR N OUT.json}
missing=()
files=()
for ((k = 1; k <= n; k++)); do
  f="$parts/part-$k.json"
  if [ -s "$f" ]; then files+=("$f"); else missing+=("$k"); fi
done
if ((${#missing[@]})); then
  for k in "${missing[@]}"; do
    echo "tether-merge: shard $k/$n missing: $parts/part-$k.json was not written (array task $k failed or did not run; see its log)" >&2
  done
  echo "tether-merge: refusing to merge ${#files[@]} of $n parts" >&2
  exit 1
fi
"$tether" experiment merge "${files[@]}" --out "$out"
echo "tether-merge: merged $n parts into $out"
