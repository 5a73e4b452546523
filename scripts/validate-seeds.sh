#!/usr/bin/env bash
# validate-seeds.sh: how much a fit's optimum depends on its seed. Fits the
# MIMIC ABP recordings (fits/radial.ini, 3 terms) and the bundled 041s01
# beat with seeds 1..N (default 4), --no-profile, and prints one markdown
# row per recording: the RMSE of each seed, their range, and the mean
# evaluations and time of one fit (docs/validation.md, "Seeds"). With
# --aorta it fits the ten PWDB aortic-root beats (fits/aorta.ini, 1 term)
# instead and ends with the median RMSE over all fits and the mean time:
# the comparison docs/fitting.md and docs/performance.md quote for
# changes to the one-term search (run it on two builds, back to back).
# The column "SSR max/min" is the largest sum of squares of the seeds over
# the smallest (issue 12's goal: at most 1.005 on every recording).
# Usage: scripts/validate-seeds.sh [--aorta] [N]   (PULSEFIT, PULSEFIT_SHARED as for validate.sh)
set -eu
cd "$(dirname "$0")/.."
shared=${PULSEFIT_SHARED:-../shared}/datasets/raw/physionet-mimicdb
bin=${PULSEFIT:-build/pulsefit}
aorta=0
if [ "${1:-}" = --aorta ]; then aorta=1; shift; fi
n=${1:-4}
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
if [ $aorta = 1 ]; then
  set -- "${PULSEFIT_SHARED:-../shared}"/datasets/raw/pwdb-sample/per_subject/*.csv
  preset=fits/aorta.ini
else
  set -- "$shared/041s01.hea" "$shared/041s02.hea" "$shared/03700181_ABP_0-10s.csv" \
         datasets/mimic_041s01_abp_beat1.csv
  preset=fits/radial.ini
fi
printf '| recording |'; for s in $(seq 1 "$n"); do printf ' seed %s |' "$s"; done
printf ' range (mmHg) | SSR max/min | evaluations | time (s) |\n|---|'; for s in $(seq 1 "$n"); do printf -- '---|'; done
printf -- '---|---|---|---|\n'
: >"$out/all"
for f in "$@"; do
  sig=(); case $f in *.hea) sig=(--signal ABP) ;; esac
  stem=$(basename "${f%.*}")
  for s in $(seq 1 "$n"); do
    "$bin" fit "$f" "${sig[@]}" --params "$preset" -o "$out/$s" --quiet --no-profile \
      --seed "$s" || [ $? -eq 4 ]
  done
  /usr/bin/python3 - "$out" "$stem" "$n" "$(basename "$f")" <<'PY'
import json, sys
out, stem, n, name = sys.argv[1], sys.argv[2], int(sys.argv[3]), sys.argv[4]
r, ev, t = [], 0, 0.0
for s in range(1, n + 1):
    d = json.load(open("%s/%d/%s.json" % (out, s, stem)))
    r.append(next(iter(d["sites"].values()))["rmse_mmHg"]); ev += d["evaluations"]; t += d["time_s"]
print("| %s | %s | %.3f–%.3f | %.4f | %d | %.3f |" % (name, " | ".join("%.4f" % x for x in r),
      min(r), max(r), (max(r) / min(r)) ** 2, ev / n, t / n))
with open(out + "/all", "a") as f:
    for x in r: f.write("%r %r\n" % (x, t / n))
PY
done
/usr/bin/python3 - "$out/all" <<'PY'
import statistics, sys
rows = [tuple(map(float, l.split())) for l in open(sys.argv[1])]
print("\n%d fits: median RMSE %.5f mmHg, mean time of a fit %.3f s" % (len(rows),
      statistics.median(r for r, _ in rows), statistics.mean(t for _, t in rows)))
PY
