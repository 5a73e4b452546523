#!/bin/bash
# submit.sh: submits a sharded pulsefit batch to Slurm: a job array of N
# shards (pulsefit-array.sbatch) and a merge job that runs after every
# shard has succeeded (pulsefit-merge.sbatch, --dependency=afterok).
#
#   scripts/slurm/submit.sh DIR PARAMS.ini OUT N [batch options...]
#
# Shards go to OUT.shards/shard-K-of-N, the merged output to OUT. Extra
# sbatch options (partition, account, time, CPUs) come from
# SBATCH_ARRAY_OPTS and SBATCH_MERGE_OPTS. Prints the two job ids.
set -eu
if [ $# -lt 4 ]; then
  echo "usage: $0 DIR PARAMS.ini OUT N [batch options...]" >&2
  exit 2
fi
here=$(cd "$(dirname "$0")" && pwd)
dir=$1 params=$2 out=$3 n=$4
shift 4
# shellcheck disable=SC2086
array=$(sbatch --parsable --array="1-$n" ${SBATCH_ARRAY_OPTS:-} \
  "$here/pulsefit-array.sbatch" "$dir" "$params" "$out.shards" "$@")
array=${array%%;*}
# shellcheck disable=SC2086
merge=$(sbatch --parsable --dependency="afterok:$array" --kill-on-invalid-dep=yes \
  ${SBATCH_MERGE_OPTS:-} "$here/pulsefit-merge.sbatch" "$out.shards" "$n" "$out")
merge=${merge%%;*}
echo "array job $array ($n shards), merge job $merge"
