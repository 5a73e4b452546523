#!/bin/bash
# selftest.sh: brings up a one-node Slurm cluster on this machine (Debian's
# slurm-wlm and munge; munged, slurmctld and slurmd on localhost, every file
# in a temporary directory), runs a sharded pulsefit batch as a job array
# with a merge job after it (submit.sh), and checks that the merged
# summary.csv and summary.json equal those of one unsharded run apart from
# time_s. Installs the two packages when missing (needs root). Stops every
# daemon it started. Prints "selftest: PASS ..." and exits 0, else exits 1.
#
#   scripts/slurm/selftest.sh [N_FILES [N_SHARDS]]     (default 12 files, 3 shards)
#
# PULSEFIT (default build/pulsefit) is the binary under test; KEEP=1 keeps
# the temporary directory (logs, outputs). docs/scaling.md.
set -u
root=$(cd "$(dirname "$0")/../.." && pwd)
pulsefit=$(readlink -f "${PULSEFIT:-$root/build/pulsefit}")
nfiles=${1:-12} nshards=${2:-3}
fast=(--starts 4 --no-profile)
say() { echo "selftest: $*"; }
die() { echo "selftest: FAIL: $*" >&2; exit 1; }

[ -x "$pulsefit" ] || { echo "selftest: no $pulsefit (run make, or set PULSEFIT)" >&2; exit 2; }
[ "$(id -u)" -eq 0 ] || { echo "selftest: needs root (daemons, apt-get)" >&2; exit 2; }
for p in slurm-wlm munge; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q 'ok installed' && continue
  say "installing $p"
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends "$p" >/dev/null ||
    { apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq \
        --no-install-recommends "$p" >/dev/null; } || die "cannot install $p"
done

t0=$(date +%s)
tmp=$(mktemp -d /tmp/pulsefit-slurm.XXXXXX)
chmod 755 "$tmp"
pids=()
cleanup() {
  for p in "${pids[@]}"; do kill "$p" 2>/dev/null; done
  for p in "${pids[@]}"; do wait "$p" 2>/dev/null; done
  if [ "${KEEP:-0}" = 1 ]; then say "kept $tmp"; else rm -rf "$tmp"; fi
}
trap cleanup EXIT

# waits up to $1 seconds for the command "${@:2}" to succeed
wait_for() {
  local limit=$1 i
  shift
  for ((i = 0; i < limit * 4; i++)); do "$@" >/dev/null 2>&1 && return 0; sleep 0.25; done
  return 1
}

# munge: a fresh key and socket of our own
m=$tmp/munge
mkdir -m 700 "$m"
dd if=/dev/urandom of="$m/munge.key" bs=1024 count=1 2>/dev/null
chmod 400 "$m/munge.key"
munged --foreground --force --key-file="$m/munge.key" --socket="$m/munge.socket" \
  --pid-file="$m/munged.pid" --log-file="$m/munged.log" --seed-file="$m/munged.seed" \
  >"$m/munged.out" 2>&1 &
pids+=($!)
wait_for 20 test -S "$m/munge.socket" || die "munged did not start ($(tail -3 "$m/munged.log"))"
munge -S "$m/munge.socket" -n | unmunge -S "$m/munge.socket" >/dev/null || die "munge round trip"

# slurm: one node, this machine, CPUs as many as it has
host=$(hostname -s)
cpus=$(nproc)
mkdir -p "$tmp/state" "$tmp/spool"
cat > "$tmp/slurm.conf" <<CONF
ClusterName=pulsefit-selftest
SlurmctldHost=$host(127.0.0.1)
SlurmctldPort=16817
SlurmdPort=16818
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
AuthInfo=socket=$m/munge.socket
CredType=cred/munge
StateSaveLocation=$tmp/state
SlurmdSpoolDir=$tmp/spool
SlurmctldPidFile=$tmp/slurmctld.pid
SlurmdPidFile=$tmp/slurmd.pid
SlurmctldLogFile=$tmp/slurmctld.log
SlurmdLogFile=$tmp/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
MpiDefault=none
ReturnToService=2
MinJobAge=600
MailProg=/bin/true
NodeName=$host NodeAddr=127.0.0.1 CPUs=$cpus RealMemory=1000 State=UNKNOWN
PartitionName=selftest Nodes=$host Default=YES MaxTime=INFINITE State=UP
CONF
export SLURM_CONF=$tmp/slurm.conf
slurmctld -D -i >"$tmp/slurmctld.out" 2>&1 &
pids+=($!)
slurmd -D >"$tmp/slurmd.out" 2>&1 &
pids+=($!)
node_idle() { [ "$(sinfo -h -N -o %T 2>/dev/null)" = idle ]; }
wait_for 60 node_idle ||
  die "node not idle: $(sinfo -h -N -o %T 2>&1); $(tail -3 "$tmp/slurmctld.log" "$tmp/slurmd.log" 2>&1)"
say "slurm up ($host, $cpus CPUs) after $(($(date +%s) - t0)) s"

# inputs: seeded synthetic beats and one corrupt file; the unsharded reference
mkdir "$tmp/data"
for ((i = 1; i <= nfiles; i++)); do
  "$pulsefit" synth "$root/fits/aorta.ini" --rate 128 --noise-mmhg 0.5 --seed "$i" \
    -o "$tmp/data/rec$(printf %03d "$i").csv" || die "synth"
done
printf 't_s,p_mmHg\n0,80\nfoo,bar\n' >"$tmp/data/corrupt.csv"
"$pulsefit" batch "$tmp/data" --params "$root/fits/aorta.ini" -o "$tmp/ref" -j "$cpus" -q "${fast[@]}"
[ $? -eq 4 ] || die "unsharded reference: expected exit 4 (one corrupt input)"

# the job array and the merge job
cd "$tmp" || die "cd $tmp"
t1=$(date +%s)
ids=$(PULSEFIT=$pulsefit SBATCH_ARRAY_OPTS="--cpus-per-task=1" \
  "$root/scripts/slurm/submit.sh" "$tmp/data" "$root/fits/aorta.ini" "$tmp/merged" "$nshards" \
  "${fast[@]}") || die "submit: $ids"
say "$ids"
array=$(echo "$ids" | sed -n 's/^array job \([0-9]*\).*/\1/p')
merge=$(echo "$ids" | sed -n 's/.*merge job \([0-9]*\)$/\1/p')
# the merge job's state (a transient failure of scontrol reads as "")
state_of() { scontrol show job "$1" 2>/dev/null | sed -n 's/.*JobState=\([A-Z_]*\).*/\1/p'; }
merge_ended() {
  case $(state_of "$merge") in
    COMPLETED | FAILED | CANCELLED | TIMEOUT | NODE_FAIL | OUT_OF_MEMORY | BOOT_FAIL | DEADLINE) return 0 ;;
  esac
  return 1
}
wait_for 600 merge_ended || die "merge job $merge not done: $(squeue 2>&1)"
state=$(state_of "$merge")
if [ "$state" != COMPLETED ]; then
  scontrol show job "$array" >&2
  tail -n 5 "$tmp"/pulsefit-*.log >&2
  die "merge job $merge: $state (its log and the shards' above)"
fi
for ((k = 1; k <= nshards; k++)); do
  [ -f "$tmp/merged.shards/shard-$k-of-$nshards/summary.json" ] || die "shard $k missing"
done
say "array of $nshards shards and merge done in $(($(date +%s) - t1)) s"

# merged = unsharded, apart from time_s
strip() {
  /usr/bin/python3 -c '
import csv, sys
rows = list(csv.reader(open(sys.argv[1], newline="")))
drop = rows[0].index("time_s")
w = csv.writer(sys.stdout, lineterminator="\n")
for r in rows: w.writerow(r[:drop] + r[drop + 1:])' "$1"
}
diff <(strip "$tmp/ref/summary.csv") <(strip "$tmp/merged/summary.csv") >&2 ||
  die "summary.csv differs"
diff <(grep -v '"time_s"' "$tmp/ref/summary.json") <(grep -v '"time_s"' "$tmp/merged/summary.json") >&2 ||
  die "summary.json differs"
rows=$(($(wc -l <"$tmp/merged/summary.csv") - 1))
say "PASS: $rows inputs in $nshards shards; merged summary = unsharded apart from time_s;" \
  "$(($(date +%s) - t0)) s in all (slurm $(sinfo -V | cut -d' ' -f2), munge $(munged -V | cut -d' ' -f1 | cut -d- -f2))"
