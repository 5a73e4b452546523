#!/usr/bin/env bash
# Regenerates the pictures of docs/paper-figures.md (Figs. 2-6 of the paper)
# into docs/figures/ (or $1), with the CSVs next to them in $2 (default a
# temporary directory). Usage: scripts/paper-figures.sh [FIGDIR] [CSVDIR]
set -euo pipefail
PF=${PULSEFIT:-build/pulsefit}
F=${1:-docs/figures}
C=${2:-$(mktemp -d)}
mkdir -p "$F" "$C"
# Fig. 3: axial velocity profiles for several kappa (radial, term F); the
# profile does not depend on c; kappa scales it as 1/kappa^2 (c_r, Eq. 35),
# so the smooth set's kappa gets a picture of its own.
$PF profile fits/figures/table1-radial.ini --term F --kappa 1,3,5 \
  --psi 2e-3 -o "$C/fig3-table1.csv" --plot "$F/fig3-table1.png"
$PF profile fits/figures/smooth-radial.ini --term F \
  --psi 2e-3 -o "$C/fig3-smooth.csv" --plot "$F/fig3-smooth.png"
for s in table1 smooth; do
  # the printed set oscillates at up to 5786 rad/s: a 0.1 ms grid resolves it
  dt=1ms; [ $s = table1 ] && dt=0.1ms
  for site in aorta radial; do   # Fig. 2: pressure with P_s + P_ref
    $PF model fits/figures/$s-$site.ini --dt $dt -o "$C/fig2-$s-$site.csv" \
      --plot "$F/fig2-$s-$site.png" --summary
  done
  # Figs. 4-6: pressure, wall shear stress, radius for several u_c (radial)
  for q in P:4 tau_s:5 R:6; do
    $PF model fits/figures/$s-radial.ini --dt $dt --vary radial.u_c=4,5,8,16m/s \
      --quantity ${q%:*} -o "$C/fig${q#*:}-$s.csv" --plot "$F/fig${q#*:}-$s.png"
  done
done
echo "figures in $F, CSVs in $C"
