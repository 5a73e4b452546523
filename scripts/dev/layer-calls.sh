#!/usr/bin/env bash
# layer-calls.sh [BUILD]: who calls whom, from the built objects (nm): for
# each pair of layers "N from -> to", N the distinct functions of `to` that
# objects of `from` call; with -f, the calls between the files of a layer.
# The figures of docs/architecture.md ("Who calls whom").
set -u
files=0; [ "${1:-}" = -f ] && { files=1; shift; }
b=${1:-build}
defs=$(mktemp) uses=$(mktemp); trap 'rm -f "$defs" "$uses"' EXIT
for o in "$b"/src/*/*.o; do
  u=${o#"$b"/}
  nm --defined-only "$o" | awk -v u="$u" '$2 ~ /^[TDBR]$/ {print $3, u}' >>"$defs"
  nm -u "$o" | awk -v u="$u" '{print $2, u}' >>"$uses"
done
sort -k1,1 "$defs" -o "$defs"; sort -k1,1 "$uses" -o "$uses"
if [ $files = 1 ]; then
  join "$uses" "$defs" | awk '{split($2, a, "/"); split($3, b, "/");
    if (a[2] == b[2] && $2 != $3) { sub(/\.o$/, "", $2); sub(/\.o$/, "", $3); print $2 " -> " $3 } }' |
    sed 's|src/||g' | sort -u
else
  join "$uses" "$defs" | awk '{split($2, a, "/"); split($3, b, "/");
    if (a[2] != b[2]) print a[2], b[2], $1}' | sort -u |
    awk '{n[$1 " -> " $2]++} END {for (k in n) printf "%3d %s\n", n[k], k}' | sort -k2
fi
