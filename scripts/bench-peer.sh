#!/usr/bin/env bash
# bench-peer.sh (`make bench-peer`): the scipy peer (scripts/reference/
# fit_peer.py: differential evolution, then least_squares) and pulsefit fit
# the same samples on one core, side by side: the peer's resampled 128 Hz
# beat is written out and given to pulsefit unchanged. Prints per beat the
# two RMSEs, the two wall times (pulsefit's the median of 3 runs of the same
# seeded fit, the peer's one run of seconds) and the speed ratio
# peer/pulsefit, measured in the same run. Environment: PEER_SEED (default 1), PULSEFIT_SHARED.
set -eu
cd "$(dirname "$0")/.."
shared=${PULSEFIT_SHARED:-../shared}
bin=${PULSEFIT:-build/pulsefit}
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
export OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 MKL_NUM_THREADS=1
set -- "$shared/datasets/raw/pwdb-sample/per_subject/PWs_AorticRoot_P_sample_subj0244.csv" 1 fits/aorta.ini \
       "$shared/datasets/raw/pwdb-sample/per_subject/PWs_AorticRoot_P_sample_subj0327.csv" 1 fits/aorta.ini \
       tests/data/reference/041s01_beat1.csv 3 fits/radial.ini
printf '%-40s %5s %10s %9s %10s %9s %8s\n' beat terms peer_rmse peer_s pf_rmse pf_s speedup
while [ $# -gt 0 ]; do
  beat=$1 terms=$2 preset=$3
  shift 3
  name=$(basename "$beat" .csv)
  /usr/bin/python3 scripts/reference/fit_peer.py "$beat" --terms "$terms" --seed "${PEER_SEED:-1}" \
    -o "$out/$name.peer.json" --resampled-out "$out/$name.csv" >/dev/null
  for r in 1 2 3; do # pulsefit 3 times (the same fit: seeded), its median time
    "$bin" fit "$out/$name.csv" --params "$preset" -o "$out/pf$r" --no-profile --quiet || [ $? -eq 4 ]
  done
  /usr/bin/python3 - "$out/$name.peer.json" "$out/pf" "$name" "$terms" <<'PY'
import json, sys
peer = json.load(open(sys.argv[1]))
runs = [json.load(open("%s%d/%s.json" % (sys.argv[2], r, sys.argv[3]))) for r in (1, 2, 3)]
pf_s = sorted(d["time_s"] for d in runs)[1]
site = next(iter(runs[0]["sites"].values()))
print("%-40s %5s %10.4f %9.2f %10.4f %9.3f %7.0fx" % (sys.argv[3], sys.argv[4], peer["rmse_mmHg"],
      peer["wall_time_s"], site["rmse_mmHg"], pf_s, peer["wall_time_s"] / pf_s))
PY
done
