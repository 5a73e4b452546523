#!/usr/bin/env bash
# long-functions.sh [LIMIT] [FILES...]: the functions longer than LIMIT
# lines (default 60), longest first, as "LINES FILE:LINE NAME", then their
# count. A function's lines run from the first line of its definition to
# its closing brace (Universal Ctags' line: and end: fields; Debian
# package universal-ctags). FILES default to the C files of src/. The
# measure of issue 11's closing note; exits 0 either way.
set -u
limit=${1:-60}; [ $# -gt 0 ] && shift
[ $# -gt 0 ] || set -- src/*/*.c
ctags --c-kinds=f --fields=+ne -o - "$@" |
  awk -F '\t' -v limit="$limit" '{
      line = end = 0
      for (i = 4; i <= NF; i++) {
        if ($i ~ /^line:/) line = substr($i, 6)
        if ($i ~ /^end:/) end = substr($i, 5)
      }
      if (line && end && end - line + 1 > limit) printf "%d %s:%d %s\n", end - line + 1, $2, line, $1
    }' | sort -k1,1nr | awk '{print} END {printf "%d functions over '"$limit"' lines\n", NR}'
