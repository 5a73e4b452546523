#!/usr/bin/env bash
# check-exports.sh [BUILD]: the library exports its API and nothing else.
#
# The rule (docs/architecture.md, include/pulsefit/export.h):
# 1. Every function declared in a public header (include/pulsefit/*.h) is
#    marked PF_API.
# 2. libpulsefit.so exports exactly those functions: each one, and no other
#    symbol (the library is compiled with -fvisibility=hidden, so internal
#    functions shared between its files stay inside).
# 3. Every global symbol that libpulsefit.a defines starts with pf_ (in a
#    static link the internal ones are visible too, so they keep the prefix).
# BUILD is the build directory (default build). EXPORT_ROOT, EXPORT_SO and
# EXPORT_A override the tree and the two libraries (tests/test_api.c runs
# the check on a library that breaks each rule). Prints each violation as
# one line and exits 1 if there was any.
set -u
cd "${EXPORT_ROOT:-$(dirname "$0")/..}"
build=${1:-build}
so=${EXPORT_SO:-$build/libpulsefit.so}
a=${EXPORT_A:-$build/libpulsefit.a}
CC=${CC:-cc}
bad=0
fail() { echo "$1"; bad=1; }
for f in "$so" "$a"; do [ -f "$f" ] || { echo "check-exports: no $f (build it first)"; exit 1; }; done
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT

# The public headers preprocessed together, PF_API kept as a marker (the
# guard of export.h predefined so that it does not define PF_API), then cut
# into declarations at ';': a declaration's function is its first
# "pf_NAME (" (typedefs skipped).
for h in include/pulsefit/*.h; do echo "#include \"${h#include/}\""; done >"$tmp/all.c"
"$CC" -E -P -Iinclude -DPULSEFIT_EXPORT_H -DPF_API=PF_API_MARK "$tmp/all.c" >"$tmp/all.i" 2>"$tmp/cc.log" ||
  { cat "$tmp/cc.log"; exit 1; }
awk 'BEGIN { RS = ";" } {
       gsub(/\n/, " ")
       if ($0 ~ /^[ ]*typedef/) next   # function-pointer types name no function
       if (match($0, /pf_[A-Za-z0-9_]+[ ]*\(/)) {
         name = substr($0, RSTART, RLENGTH); sub(/[ ]*\($/, "", name)
         print name, (index($0, "PF_API_MARK") ? "api" : "plain")
       }
     }' "$tmp/all.i" | sort -u >"$tmp/decl"
awk '{print $1}' "$tmp/decl" | sort -u >"$tmp/declared"
while read -r name kind; do
  [ "$kind" = api ] || fail "include/pulsefit: $name is declared without PF_API"
done <"$tmp/decl"

# 2. The .so's exports against the declarations.
# Reserved names (__x, _X: the compiler's and the sanitizers' own) are not
# the library's and are skipped.
reserved='^(__|_[A-Z])'
nm -D --defined-only "$so" | awk '{print $NF}' | grep -Ev "$reserved" | sort -u >"$tmp/exported"
comm -23 "$tmp/exported" "$tmp/declared" | while read -r s; do
  echo "$(basename "$so"): exports $s, which no public header declares"
done >"$tmp/extra"
comm -13 "$tmp/exported" "$tmp/declared" | while read -r s; do
  echo "$(basename "$so"): does not export $s of the public headers (not defined, or hidden)"
done >"$tmp/missing"
[ -s "$tmp/extra" ] && { cat "$tmp/extra"; bad=1; }
[ -s "$tmp/missing" ] && { cat "$tmp/missing"; bad=1; }

# 3. The .a's global definitions.
nm -g --defined-only -A "$a" 2>/dev/null | awk 'NF >= 3 && $(NF) !~ /^pf_/ && $(NF) !~ /^(__|_[A-Z])/ {
    split($1, p, ":"); print p[2] ": defines " $(NF) " without the pf_ prefix" }' >"$tmp/noprefix"
[ -s "$tmp/noprefix" ] && { sed "s|^|$(basename "$a"): |" "$tmp/noprefix"; bad=1; }

n_api=$(wc -l <"$tmp/declared")
[ $bad = 0 ] && echo "check-exports: libpulsefit.so exports exactly the $n_api API functions; libpulsefit.a defines only pf_ names"
exit $bad
