#!/usr/bin/env bash
# Runs every cmocka test binary given, then prints one closing line
# "N passed, N failed" summed over all of them. Exit 1 if anything failed.
# VALGRIND=1 runs each binary (and the CLI it starts) under valgrind memcheck
# (errors and definite/indirect leaks fail the run).
set -u
passed=0 failed=0 broken=0
for t in "$@"; do
  log=$(mktemp)
  if [ "${VALGRIND:-0}" = 1 ]; then
    # Children too: the CLI runs that pf_run_cli starts are checked (their
    # errors exit 99, which fails the test; their reports go to this log
    # through fd 9, not to the stderr the test captures); sh and python are
    # skipped.
    valgrind --quiet --log-fd=9 --error-exitcode=99 --leak-check=full --errors-for-leak-kinds=definite,indirect \
      --suppressions="$(dirname "$0")/../tests/sanitizer/valgrind.supp" \
      --trace-children=yes --trace-children-skip='/bin/sh,/usr/bin/*python*,/usr/bin/env' \
      "$t" >"$log" 2>&1 9>&2
  else
    "$t" >"$log" 2>&1
  fi
  rc=$?
  cat "$log"
  p=$(sed -n 's/^\[  PASSED  \] \([0-9]*\) test.*/\1/p' "$log" | tail -1)
  f=$(sed -n 's/^\[  FAILED  \] \([0-9]*\) test.*/\1/p' "$log" | tail -1)
  passed=$((passed + ${p:-0}))
  failed=$((failed + ${f:-0}))
  if [ "$rc" -ne 0 ] && [ -z "$f" ]; then
    echo "run-tests: $t exited with status $rc" >&2
    broken=$((broken + 1))
  fi
  rm -f "$log"
done
failed=$((failed + broken))
echo "$passed passed, $failed failed"
[ "$failed" -eq 0 ]
