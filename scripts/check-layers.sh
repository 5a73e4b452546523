#!/usr/bin/env bash
# check-layers.sh [BUILD]: the layer rule of docs/architecture.md, checked.
#
# The library's layers, lowest first, are the folders of src/:
#   base io input model fit report batch   (and the CLI, src/cli, on top)
# 1. Includes: a file in src/L/ includes only headers of L or of a layer
#    below it ("io/csvio.h", or a public "pulsefit/x.h", whose layer is
#    listed in PUBLIC below).
# 2. Calls: with BUILD given (the build directory, default build), every
#    pf_ symbol an object of layer L uses is defined in L or below, and the
#    calls between the files of one layer run one way (no cycle).
# Prints each violation as "FILE: ..." and exits 1 if there was any.
set -u
cd "${LAYER_ROOT:-$(dirname "$0")/..}"
build=${1:-build}
layers="base io input model fit report batch cli"
# RANK[L]: the layer's index in $layers (none: not a layer), built once
# (no subshell per lookup: the check runs in make test).
declare -A RANK=()
i=0; for l in $layers; do RANK[$l]=$i; i=$((i + 1)); done
# The layer each public header belongs to.
declare -A PUBLIC=([status]=base [units]=base [version]=base [export]=base [waveform]=input
  [indices]=input [params]=model [model]=model [synth]=model [fit]=fit
  [recover]=fit [clinical]=report [batch]=batch [pulsefit]=batch)
bad=0
fail() { echo "$1"; bad=1; }

# 0. The table and include/pulsefit/ match: no entry without its header
# (a header without an entry is caught below).
for h in "${!PUBLIC[@]}"; do
  [ -f "include/pulsefit/$h.h" ] || fail "scripts/check-layers.sh: PUBLIC lists $h, but include/pulsefit/$h.h does not exist"
done

# 1. Includes. Each file's layer first, then one pass over every include
# line of every file (one grep: the check runs in make test, where a
# process per file was most of its time on a loaded machine).
declare -A OWN=()
files=$(ls src/*/*.[ch] include/pulsefit/*.h 2>/dev/null)
for f in $files; do
  case $f in
    include/*) b=${f##*/}; b=${b%.h}; own=${PUBLIC[$b]:-}
               [ -n "$own" ] || { fail "$f: public header with no layer in scripts/check-layers.sh"; continue; } ;;
    *) own=${f%/*}; own=${own##*/} ;;
  esac
  [ -n "${RANK[$own]:-}" ] || { fail "$f: folder '$own' is not a layer"; continue; }
  OWN[$f]=$own
done
while IFS=: read -r f line inc; do
  own=${OWN[$f]:-}
  [ -n "$own" ] || continue
  r=${RANK[$own]}
  dir=${inc%%/*} name=${inc##*/}; name=${name%.h}
  if [ "$dir" = pulsefit ]; then hl=${PUBLIC[$name]:-}
    [ -n "$hl" ] || { fail "$f:$line: includes unknown public header $inc"; continue; }
  elif [ "$dir" = "$inc" ]; then continue   # same-folder include
  else hl=$dir; fi
  hr=${RANK[$hl]:--1}
  if [ "$hr" -lt 0 ]; then fail "$f:$line: includes $inc outside the layers"
  elif [ "$hr" -gt "$r" ]; then fail "$f:$line: layer $own includes $inc of the higher layer $hl"; fi
done < <([ -z "$files" ] || grep -Hn '^#include "' $files | sed -E 's/^([^:]+):([0-9]+):#include "([^"]+)".*/\1:\2:\3/')

# 2. Calls between objects.
if [ -d "$build/src" ]; then
  defs=$(mktemp) uses=$(mktemp) edges=$(mktemp)
  # nm -A prefixes each symbol with its object: "build/src/L/f.o:ADDR T sym".
  objs=$(ls "$build"/src/*/*.o 2>/dev/null)
  if [ -n "$objs" ]; then
    nm -A --defined-only $objs | awk -v b="$build/" '$2 ~ /^[TDBR]$/ {o = $1; sub(/:[^:]*$/, "", o); sub("^" b, "", o); print $3, o}' >"$defs"
    nm -A -u $objs | awk -v b="$build/" '{o = $1; sub(/:.*$/, "", o); sub("^" b, "", o); print $NF, o}' >"$uses"
  fi
  sort -k1,1 "$defs" -o "$defs"; sort -k1,1 "$uses" -o "$uses"
  join "$uses" "$defs" | awk '$2 != $3 {print $2, $3, $1}' | sort -u >"$edges"
  while read -r from to sym; do
    lf=${from%/*}; lf=${lf##*/}; lt=${to%/*}; lt=${lt##*/}
    if [ "${RANK[$lt]:--1}" -gt "${RANK[$lf]:--1}" ]; then
      fail "src/${from#src/}: calls $sym of the higher layer ${to%.o}.c"
    fi
  done <"$edges"
  # One way within a library layer: tsort reports a cycle among the files.
  # (The CLI is the program's root: main.c's command table and man.c,
  # which prints it, refer to each other.)
  cyc=$(awk '$1 !~ /^src\/cli\// {print $1, $2}' "$edges" | sort -u | tsort 2>&1 >/dev/null | grep -v '^tsort: .*input contains a loop' | sed 's/^tsort: //')
  [ -z "$cyc" ] || fail "call cycle between: $(echo $cyc | sed "s|$build/||g")"
  rm -f "$defs" "$uses" "$edges"
fi
if [ $bad = 0 ]; then echo "check-layers: the layer rule holds"; fi
exit $bad
