#!/bin/bash
# pulsefit-merge.sbatch: the merge step after a pulsefit-array.sbatch job.
#
#   sbatch --dependency=afterok:ARRAY_JOB_ID pulsefit-merge.sbatch OUTROOT N OUT
#
# Runs `pulsefit merge OUTROOT/shard-1-of-N ... OUTROOT/shard-N-of-N -o OUT`
# (pulsefit merge refuses a missing shard). Exit 4 (some inputs failed)
# counts as success. Set PULSEFIT to the binary if it is not on PATH.
#SBATCH --job-name=pulsefit-merge
#SBATCH --cpus-per-task=1
#SBATCH --output=pulsefit-merge-%j.log
set -u
if [ $# -ne 3 ]; then
  echo "usage: sbatch --dependency=afterok:JOB $0 OUTROOT N OUT" >&2
  exit 2
fi
outroot=$1 n=$2 out=$3
shards=()
for ((k = 1; k <= n; k++)); do shards+=("$outroot/shard-$k-of-$n"); done
"${PULSEFIT:-pulsefit}" merge "${shards[@]}" -o "$out"
rc=$?
[ "$rc" -eq 4 ] && exit 0
exit "$rc"
