#!/usr/bin/env bash
# make-tutorial.sh: regenerates docs/tutorial.md from docs/tutorial.md.in
# by running every "$ COMMAND" line of its ```console blocks from the top
# of the checkout and writing each command's real output under it. A
# trailing "# exit N" says the command is expected to exit with N.
# tests/test_tutorial.c runs the same commands in make test.
set -u
cd "$(dirname "$0")/.."
rm -rf tutorial
in=docs/tutorial.md.in out=docs/tutorial.md
tmp=$(mktemp)
inblock=0
while IFS= read -r line; do
  case "$line" in
    '```console') inblock=1; echo "$line" >>"$tmp"; continue ;;
    '```') inblock=0 ;;
  esac
  if [ $inblock = 1 ] && [ "${line#\$ }" != "$line" ]; then
    cmd=${line#\$ }
    want=0
    case "$cmd" in *'# exit '*) want=${cmd##*# exit }; cmd=${cmd%% # exit *} ;; esac
    echo "\$ $cmd" >>"$tmp"
    bash -c "$cmd" >>"$tmp" 2>&1 </dev/null
    rc=$?
    if [ "$rc" != "$want" ]; then
      echo "make-tutorial: '$cmd' exited $rc, expected $want" >&2
      rm -f "$tmp"
      exit 1
    fi
    continue
  fi
  echo "$line" >>"$tmp"
done <"$in"
mv "$tmp" "$out"
cp tutorial/fit/sphygmocor_named_pwa.png docs/figures/tutorial-fit.png
echo "wrote $out and docs/figures/tutorial-fit.png"
