#!/usr/bin/env bash
# bench-peer.sh (`make bench-peer`): the scipy peer (scripts/reference/
# fit_peer.py: differential evolution, then least_squares) and pulsefit fit
# the same samples on one core, side by side: the peer's resampled 128 Hz
# beat is written out and given to pulsefit unchanged. Prints per beat the
# two RMSEs, the two wall times (pulsefit's the median of 3 runs of the same
# seeded fit, the peer's one run of seconds) and the speed ratio
# peer/pulsefit, measured in the same run; then the CPU seconds of both
# processes (/usr/bin/time: user + system; pulsefit's whole run, writing its
# report and plot, the peer's whole python run) and their ratio, which a
# shared machine's load stretches much less than wall times. Environment:
# PEER_SEED (default 1), PULSEFIT_SHARED, PULSEFIT.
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
printf '%-40s %5s %10s %9s %10s %9s %8s %9s %8s %8s\n' beat terms peer_rmse peer_s pf_rmse pf_s speedup \
  peer_cpu pf_cpu cpu_x
while [ $# -gt 0 ]; do
  beat=$1 terms=$2 preset=$3
  shift 3
  name=$(basename "$beat" .csv)
  /usr/bin/time -f "%U %S" -o "$out/$name.peer.cpu" \
    /usr/bin/python3 scripts/reference/fit_peer.py "$beat" --terms "$terms" --seed "${PEER_SEED:-1}" \
    -o "$out/$name.peer.json" --resampled-out "$out/$name.csv" >/dev/null
  for r in 1 2 3; do # pulsefit 3 times (the same fit: seeded), its median time
    /usr/bin/time -f "%U %S" -o "$out/pf$r.cpu" \
      "$bin" fit "$out/$name.csv" --params "$preset" -o "$out/pf$r" --no-profile --quiet || [ $? -eq 4 ]
  done
  /usr/bin/python3 - "$out/$name.peer.json" "$out/pf" "$name" "$terms" "$out/$name.peer.cpu" <<'PY'
import json, sys
def cpu(path):
    u, s = open(path).read().split()[-2:]
    return float(u) + float(s)
peer = json.load(open(sys.argv[1]))
peer_cpu = cpu(sys.argv[5])
pf_cpu = sorted(cpu("%s%d.cpu" % (sys.argv[2], r)) for r in (1, 2, 3))[1]
runs = [json.load(open("%s%d/%s.json" % (sys.argv[2], r, sys.argv[3]))) for r in (1, 2, 3)]
pf_s = sorted(d["time_s"] for d in runs)[1]
site = next(iter(runs[0]["sites"].values()))
print("%-40s %5s %10.4f %9.2f %10.4f %9.3f %7.0fx %9.2f %8.3f %7.0fx" % (sys.argv[3], sys.argv[4],
      peer["rmse_mmHg"], peer["wall_time_s"], site["rmse_mmHg"], pf_s, peer["wall_time_s"] / pf_s,
      peer_cpu, pf_cpu, peer_cpu / pf_cpu))
PY
done
