#!/bin/bash
# pulsefit-array.sbatch: one shard of a pulsefit batch per Slurm array task.
#
#   sbatch --array=1-N pulsefit-array.sbatch DIR PARAMS.ini OUTROOT [batch options...]
#
# Task K of N runs `pulsefit batch DIR --shard K/N -o OUTROOT/shard-K-of-N`
# with -j the task's CPUs and --resume (a requeued task goes on where it
# stopped). Exit 4 of pulsefit batch (some inputs failed; their rows say
# why) counts as success, so that the merge job (afterok) runs. Set
# PULSEFIT to the binary if it is not on PATH. See docs/scaling.md.
#SBATCH --job-name=pulsefit-shard
#SBATCH --cpus-per-task=2
#SBATCH --output=pulsefit-shard-%A_%a.log
set -u
if [ $# -lt 3 ] || [ -z "${SLURM_ARRAY_TASK_ID:-}" ]; then
  echo "usage: sbatch --array=1-N $0 DIR PARAMS.ini OUTROOT [batch options...]" >&2
  exit 2
fi
dir=$1 params=$2 outroot=$3
shift 3
k=$SLURM_ARRAY_TASK_ID
n=${PULSEFIT_SHARDS:-${SLURM_ARRAY_TASK_COUNT:-${SLURM_ARRAY_TASK_MAX:?}}}
mkdir -p "$outroot" || exit 1
"${PULSEFIT:-pulsefit}" batch "$dir" --params "$params" -o "$outroot/shard-$k-of-$n" \
  --shard "$k/$n" -j "${SLURM_CPUS_PER_TASK:-1}" --resume --quiet "$@"
rc=$?
if [ "$rc" -eq 4 ]; then
  echo "pulsefit-array: shard $k/$n done; some inputs failed (see its summary.csv)"
  exit 0
fi
exit "$rc"
