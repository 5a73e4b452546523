#!/usr/bin/env bash
# validate.sh: fits every shared real recording with the default options
# and prints the markdown table of docs/validation.md: PWDB aortic-root
# beats with fits/aorta.ini (1 term, resampled from 500 Hz to 128 Hz) and
# the MIMIC arterial-line (ABP) recordings with fits/radial.ini (3 terms,
# 125 Hz, ensemble-averaged beat): the WFDB records 041s01, 041s02 (8 s)
# and 03700181 (600 s), and the 0-10 s CSV of 037; plus the medians the
# issue's bars use.
# Usage: scripts/validate.sh [OUTDIR]   (default: a temporary directory)
set -eu
cd "$(dirname "$0")/.."
shared=${PULSEFIT_SHARED:-../shared}/datasets/raw
bin=${PULSEFIT:-build/pulsefit}
out=${1:-$(mktemp -d)}
mkdir -p "$out"
rows=$out/rows.txt
: >"$rows"
fit() { # preset group file [options]
  "$bin" fit "$3" --params "$1" -o "$out/$2" --quiet "${@:4}" || [ $? -eq 4 ]
  /usr/bin/python3 - "$out/$2/$(basename "${3%.*}").json" "$2" >>"$rows" <<'PY'
import json, sys
d = json.load(open(sys.argv[1]))
s = next(iter(d["sites"].values()))
uc = next(v for k, v in d["parameters"].items() if k.endswith(".u_c"))
print("%s|%s|%s|%d|%.3f|%.3f|%.3f|%.3f|%.4f|%.3g [%.3g, %.3g]|%d|%.2f" % (
    sys.argv[2], d["inputs"][0]["path"].split("/")[-1], d["status"], s["samples"],
    s["rmse_mmHg"], s["max_abs_residual_mmHg"], s["dense_max_dev_mmHg"],
    s["dense_max_dev_mmHg"] - s["max_abs_residual_mmHg"], s["r2"], uc["value"],
    uc["ci95"][0], uc["ci95"][1], d["evaluations"], d["time_s"]))
PY
}
for f in "$shared"/pwdb-sample/per_subject/*.csv; do fit fits/aorta.ini pwdb "$f"; done
for f in 041s01.hea 041s02.hea 03700181.hea; do   # the WFDB records, ABP signal
  fit fits/radial.ini mimic "$shared/physionet-mimicdb/$f" --signal ABP
done
fit fits/radial.ini mimic "$shared/physionet-mimicdb/03700181_ABP_0-10s.csv"
echo "| set | recording | status | samples | RMSE (mmHg) | max abs residual | dense-grid max dev | dense - max residual | R² | u_c (m/s) [95% CI] | evaluations | time (s) |"
echo "|---|---|---|---|---|---|---|---|---|---|---|---|"
sed 's/|/ | /g; s/^/| /; s/$/ |/' "$rows"
/usr/bin/python3 - "$rows" <<'PY'
import statistics as st, sys
rows = [l.strip().split("|") for l in open(sys.argv[1])]
for g, label in (("pwdb", "PWDB aortic beats, 1 term"), ("mimic", "MIMIC ABP, 3 terms")):
    r = [x for x in rows if x[0] == g]
    print("\n%s: n = %d, median RMSE %.3f mmHg, worst dense-grid excess %.3f mmHg, median time %.2f s"
          % (label, len(r), st.median(float(x[4]) for x in r), max(float(x[7]) for x in r),
             st.median(float(x[11]) for x in r)))
PY
