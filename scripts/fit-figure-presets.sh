#!/usr/bin/env bash
# fit-figure-presets.sh: makes the "fitted" parameter sets of
# docs/paper-figures.md by fitting shared recordings: the PWDB aortic-root
# beat of subject 244 (fits/aorta.ini, one term) and the MIMIC 041s01 ABP
# recording (fits/radial.ini, three terms). Writes
# fits/figures/fitted-aorta.ini and fits/figures/fitted-radial.ini.
set -euo pipefail
cd "$(dirname "$0")/.."
PF=${PULSEFIT:-build/pulsefit}
shared=${PULSEFIT_SHARED:-../shared}/datasets/raw
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
$PF fit "$shared/pwdb-sample/per_subject/PWs_AorticRoot_P_sample_subj0244.csv" \
  --params fits/aorta.ini -o "$out" --quiet
$PF fit "$shared/physionet-mimicdb/041s01_ABP.csv" --params fits/radial.ini -o "$out" --quiet
{ echo "; Fitted by scripts/fit-figure-presets.sh to the PWDB aortic-root beat of"
  echo "; subject 244 (fits/aorta.ini); a smooth-regime set from the shared data."
  cat "$out/PWs_AorticRoot_P_sample_subj0244.ini"; } > fits/figures/fitted-aorta.ini
{ echo "; Fitted by scripts/fit-figure-presets.sh to the MIMIC 041s01 ABP recording"
  echo "; (fits/radial.ini); a smooth-regime set from the shared data."
  cat "$out/041s01_ABP.ini"; } > fits/figures/fitted-radial.ini
echo "wrote fits/figures/fitted-aorta.ini fits/figures/fitted-radial.ini"
