#!/usr/bin/env bash
# validate-seeds.sh: how much a fit's optimum depends on its seed. Fits the
# MIMIC ABP recordings (fits/radial.ini, 3 terms) and the bundled 041s01
# beat with seeds 1..N (default 4), --no-profile, and prints one markdown
# row per recording: the RMSE of each seed, their range, and the mean
# evaluations and time of one fit (docs/validation.md, "Seeds").
# Usage: scripts/validate-seeds.sh [N]   (PULSEFIT, PULSEFIT_SHARED as for validate.sh)
set -eu
cd "$(dirname "$0")/.."
shared=${PULSEFIT_SHARED:-../shared}/datasets/raw/physionet-mimicdb
bin=${PULSEFIT:-build/pulsefit}
n=${1:-4}
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
printf '| recording |'; for s in $(seq 1 "$n"); do printf ' seed %s |' "$s"; done
printf ' range (mmHg) | evaluations | time (s) |\n|---|'; for s in $(seq 1 "$n"); do printf -- '---|'; done
printf -- '---|---|---|\n'
for f in "$shared/041s01.hea" "$shared/041s02.hea" "$shared/03700181_ABP_0-10s.csv" \
         datasets/mimic_041s01_abp_beat1.csv; do
  sig=(); case $f in *.hea) sig=(--signal ABP) ;; esac
  stem=$(basename "${f%.*}")
  for s in $(seq 1 "$n"); do
    "$bin" fit "$f" "${sig[@]}" --params fits/radial.ini -o "$out/$s" --quiet --no-profile \
      --seed "$s" || [ $? -eq 4 ]
  done
  /usr/bin/python3 - "$out" "$stem" "$n" "$(basename "$f")" <<'PY'
import json, sys
out, stem, n, name = sys.argv[1], sys.argv[2], int(sys.argv[3]), sys.argv[4]
r, ev, t = [], 0, 0.0
for s in range(1, n + 1):
    d = json.load(open("%s/%d/%s.json" % (out, s, stem)))
    r.append(next(iter(d["sites"].values()))["rmse_mmHg"]); ev += d["evaluations"]; t += d["time_s"]
print("| %s | %s | %.3f–%.3f | %d | %.2f |" % (name, " | ".join("%.3f" % x for x in r),
      min(r), max(r), ev / n, t / n))
PY
done
