#!/bin/bash
# snapshot-outputs.sh OUTDIR: the fit outputs of the bundled examples (demo
# beat, tutorial SphygmoCor fit, MIMIC beat, the pair) with time_s masked
# and plots dropped, for byte-comparing refactors: run at two commits and
# diff -r the two OUTDIRs.
# snap.sh OUTDIR: run the bundled examples and tutorial fits, strip time_s
set -u
out=$1; rm -rf $out; mkdir -p $out
B=${PULSEFIT:-build/pulsefit}
$B fit datasets/pwdb_subj0244_aortic_root.csv --params fits/aorta.ini -o $out/demo >/dev/null 2>&1
$B fit datasets/sphygmocor_named_pwa.txt --params fits/radial.ini -o $out/tut >/dev/null 2>&1
$B fit datasets/mimic_041s01_abp_beat1.csv --params fits/radial.ini -o $out/mimic >/dev/null 2>&1
$B fit aorta=datasets/pwdb_subj0244_aortic_root.csv radial=datasets/sphygmocor_named_pwa.txt --params fits/pair.ini -o $out/pair >/dev/null 2>&1
find $out -name '*.json' -exec sed -i -E 's/"time_s":\s*[0-9.e+-]+/"time_s": X/' {} \;
find $out -name '*.png' -delete
