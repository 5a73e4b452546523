#!/usr/bin/env bash
# bench_peer.sh: times the peer fit (scripts/reference/fit_peer.py: scipy
# differential evolution, then least_squares) on one core, on the given
# beats, and prints one line per beat:
#   beat terms rmse_mmHg evals time_s
# Usage: scripts/reference/bench_peer.sh [BEAT.csv TERMS]...
#   default: the PWDB aortic-root beat of subject 244 (1 term) and one beat
#   of PhysioNet 041s01 ABP (tests/data/reference/041s01_beat1.csv, 3 terms).
# Environment: PEER_SEED (default 1), PEER_MAXITER (default 300),
#   PEER_OUT (directory for the JSON reports; default a temporary one),
#   PULSEFIT_SHARED (default ../shared).
set -eu
cd "$(dirname "$0")/../.."
shared=${PULSEFIT_SHARED:-../shared}
if [ $# -eq 0 ]; then
  set -- "$shared/datasets/raw/pwdb-sample/per_subject/PWs_AorticRoot_P_sample_subj0244.csv" 1 \
         tests/data/reference/041s01_beat1.csv 3
fi
if [ $(( $# % 2 )) -ne 0 ]; then
  echo "usage: $0 [BEAT.csv TERMS]..." >&2
  exit 2
fi
/usr/bin/python3 -c 'import numpy, scipy' 2>/dev/null || {
  echo "bench_peer: error: /usr/bin/python3 lacks numpy/scipy (make deps)" >&2
  exit 1
}
out=${PEER_OUT:-$(mktemp -d)}
mkdir -p "$out"
export OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 MKL_NUM_THREADS=1
echo "beat terms rmse_mmHg evals time_s"
while [ $# -gt 0 ]; do
  beat=$1 terms=$2
  shift 2
  json="$out/$(basename "$beat" .csv).peer.json"
  /usr/bin/python3 scripts/reference/fit_peer.py "$beat" --terms "$terms" \
    --seed "${PEER_SEED:-1}" --maxiter "${PEER_MAXITER:-300}" -o "$json"
  /usr/bin/python3 -c '
import json, sys
d = json.load(open(sys.argv[1]))
print("%s %d %.4f %d %.2f" % (sys.argv[2], d["terms"], d["rmse_mmHg"],
                              d["evaluations"], d["wall_time_s"]))' \
    "$json" "$(basename "$beat" .csv)"
done
