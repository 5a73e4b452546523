#!/usr/bin/env bash
# bench_batch.sh: the batch benchmark (make bench-batch, docs/scaling.md).
# Makes N synthetic recordings with `pulsefit synth` (fits/aorta.ini,
# 128 Hz, 0.5 mmHg noise, seeds 1..N), fits them with `pulsefit batch` at
# -j 1 and -j 2 in the same run (fast options: --starts 4 --no-profile) and
# reports files/s, CPU s per file, the speed-up and the peak RSS; then the
# peak RSS of -j 2 over the first 50 files, to show memory stays flat.
#
#   tests/bench/bench_batch.sh PULSEFIT [N_FILES] [REPEAT]
#
# REPEAT > 1 runs the -j 1 / -j 2 pair again (other jobs on the machine make
# single runs noisy) and reports each pair and the median speed-up. Each
# pair is bracketed by a measure of the free cores (two busy loops): a
# speed-up measured with fewer than ~1.9 free cores says little.
set -u
bin=$(readlink -f "$1")
n=${2:-200}
repeat=${3:-1}
fast=(--starts 4 --no-profile)
work=$(mktemp -d /tmp/pulsefit-bench-batch.XXXXXX)
trap 'rm -rf "$work"' EXIT
root=$(cd "$(dirname "$0")/../.." && pwd)

mkdir "$work/data" "$work/data50"
for ((i = 1; i <= n; i++)); do
  f=$(printf 'rec%04d.csv' "$i")
  "$bin" synth "$root/fits/aorta.ini" --rate 128 --noise-mmhg 0.5 --seed "$i" -o "$work/data/$f" ||
    exit 1
  [ "$i" -le 50 ] && cp "$work/data/$f" "$work/data50/"
done

# run DIR J TAG: fits DIR with -j J; prints "wall user sys maxrss_kB"
run() {
  rm -rf "$work/out"
  /usr/bin/time -f '%e %U %S %M' -o "$work/time" \
    "$bin" batch "$1" --params "$root/fits/aorta.ini" -o "$work/out" -j "$2" -q "${fast[@]}"
  local rc=$?
  if [ "$rc" -ne 0 ]; then
    echo "bench-batch: pulsefit batch -j $2 exited $rc" >&2
    exit 1
  fi
  cat "$work/time"
}

# free_cores: the CPU seconds two busy loops get in one second (2.0 on two
# idle cores); other jobs on the machine lower it, and the speed-up with it.
free_cores() {
  local a b
  /usr/bin/time -f %U -o "$work/loopa" timeout 1 sh -c 'while :; do :; done' &
  a=$!
  /usr/bin/time -f %U -o "$work/loopb" timeout 1 sh -c 'while :; do :; done' &
  b=$!
  wait "$a" "$b"
  awk '{ s += $1 } END { printf "%.2f", s }' "$work/loopa" "$work/loopb"
}

echo "bench-batch: $n recordings (pulsefit synth fits/aorta.ini --rate 128 --noise-mmhg 0.5" \
  "--seed 1..$n), pulsefit batch ${fast[*]}; $(nproc) cores, load $(cut -d' ' -f1-3 /proc/loadavg)"
ratios=()
for ((r = 1; r <= repeat; r++)); do
  echo "bench-batch: pair $r: free cores before $(free_cores) (two busy loops, 1 s)"
  read -r w1 u1 s1 m1 < <(run "$work/data" 1)
  read -r w2 u2 s2 m2 < <(run "$work/data" 2)
  awk -v n="$n" -v w1="$w1" -v u1="$u1" -v s1="$s1" -v m1="$m1" -v w2="$w2" -v u2="$u2" \
    -v s2="$s2" -v m2="$m2" 'BEGIN {
      printf "bench-batch: -j 1: %d files in %.1f s = %.2f files/s, CPU %.3f s/file, peak RSS %.1f MB\n",
        n, w1, n / w1, (u1 + s1) / n, m1 / 1024
      printf "bench-batch: -j 2: %d files in %.1f s = %.2f files/s, CPU %.3f s/file, peak RSS %.1f MB\n",
        n, w2, n / w2, (u2 + s2) / n, m2 / 1024
      printf "bench-batch: speed-up -j 2 / -j 1 = %.2f (goal >= 1.8 on 2 free cores)\n", w1 / w2 }'
  ratios+=("$(awk -v a="$w1" -v b="$w2" 'BEGIN { printf "%.3f", a / b }')")
  echo "bench-batch: pair $r: free cores after $(free_cores); -j 2 used $(awk -v u="$u2" -v s="$s2" \
    -v w="$w2" 'BEGIN { printf "%.2f", (u + s) / w }') cores on average"
done
if [ "$repeat" -gt 1 ]; then
  printf '%s\n' "${ratios[@]}" | sort -n |
    awk '{ v[NR] = $1 } END { m = NR % 2 ? v[(NR + 1) / 2] : (v[NR / 2] + v[NR / 2 + 1]) / 2;
           printf "bench-batch: median speed-up of %d pairs = %.2f\n", NR, m }'
fi
read -r _ _ _ m3 < <(run "$work/data50" 2)
awk -v m3="$m3" -v m2="$m2" -v n="$n" 'BEGIN {
  printf "bench-batch: peak RSS -j 2: 50 files %.1f MB, %d files %.1f MB (ratio %.2f)\n",
    m3 / 1024, n, m2 / 1024, m2 / m3 }'
echo "bench-batch: load after $(cut -d' ' -f1-3 /proc/loadavg)"
