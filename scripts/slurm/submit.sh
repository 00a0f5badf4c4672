#!/bin/bash
# Submits a sharded tether run to Slurm: a job array of N shards and the merge that depends on
# it (--dependency=afterok), plus a report job (afternotok) that runs only when a shard failed
# and names the missing shard(s). Prints the three job ids as JSON.
#
#   scripts/slurm/submit.sh montecarlo|sweep N PARTS_DIR OUT.json [experiment options...]
#
#   scripts/slurm/submit.sh montecarlo 100 $SCRATCH/mc $HOME/mc.json --scenario both --trials 100000 --seed 7
#
# Extra sbatch options for every job (partition, account, time) come from SBATCH_* environment
# variables (sbatch reads them: SBATCH_PARTITION, SBATCH_ACCOUNT, SBATCH_TIMELIMIT). Logs go to
# PARTS_DIR/logs/. TETHER=/path/to/tether selects the binary (default: tether on PATH).
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
usage="usage: submit.sh montecarlo|sweep N PARTS_DIR OUT.json [experiment options...]"
kind=${1:?$usage}
n=${2:?$usage}
parts=${3:?$usage}
out=${4:?$usage}
shift 4
case $kind in montecarlo | sweep) ;; *)
  echo "submit.sh: $kind: expected montecarlo or sweep" >&2
  exit 2
  ;;
esac
if ! [[ $n =~ ^[1-9][0-9]*$ ]]; then
  echo "submit.sh: N = $n: expected a whole number of shards >= 1" >&2
  exit 2
fi
mkdir -p "$parts/logs"
parts=$(cd "$parts" && pwd)
case $out in /*) ;; *) out="$PWD/$out" ;; esac
# A part of an earlier run in the same folder would be merged as this run's: refuse.
if compgen -G "$parts/part-*.json" >/dev/null; then
  echo "submit.sh: $parts already holds part files; use an empty folder per run" >&2
  exit 2
fi
array=$(sbatch --parsable --array="1-$n" --output="$parts/logs/%x-%A_%a.out" \
  "$here/$kind.sbatch" "$parts" "$@")
array=${array%%;*}
merge=$(sbatch --parsable --dependency="afterok:$array" --kill-on-invalid-dep=yes \
  --output="$parts/logs/%x-%j.out" "$here/merge.sbatch" "$parts" "$n" "$out")
merge=${merge%%;*}
report=$(sbatch --parsable --dependency="afternotok:$array" --kill-on-invalid-dep=yes \
  --job-name=tether-missing --output="$parts/logs/%x-%j.out" \
  "$here/merge.sbatch" "$parts" "$n" "$out")
report=${report%%;*}
printf '{"array": %s, "merge": %s, "report": %s, "parts": "%s", "out": "%s"}\n' \
  "$array" "$merge" "$report" "$parts" "$out"
