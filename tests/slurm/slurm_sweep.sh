#!/usr/bin/env bash
# A real single-node Slurm on localhost for `tessera sweep --slurm`: generates a munge key and a slurm.conf in
# a temporary folder, starts munged, slurmctld and slurmd, runs a 4-point sweep as a job array (and its merge
# as a dependent job), waits, checks its sweep.csv equals a local --jobs run's, and stops the daemons.
# Installs nothing (bash scripts/setup.sh --test installs slurm-wlm and munge).
# Usage: slurm_sweep.sh TESSERA_BINARY WORK_DIR [SWEEP.toml] (default: a 4-point sweep written here).
# Exit 0: passed; 1: failed; 77: Slurm cannot run here (skip).
set -uo pipefail
tessera=$1
work=$(realpath -m "$2")
skip() { echo "slurm_sweep: skipped: $*"; exit 77; }
fail() { echo "slurm_sweep: FAILED: $*"; for f in "$work"/slurm/*.log; do [ -f "$f" ] && { echo "--- $f"; tail -n 15 "$f"; }; done; exit 1; }
for b in munged slurmctld slurmd sbatch squeue sinfo; do
  command -v "$b" >/dev/null 2>&1 || skip "$b not installed (bash scripts/setup.sh --test installs slurm-wlm and munge)"
done
[ "$(id -u)" -eq 0 ] || skip "the daemons are started as root here (slurmd runs jobs as their user)"

s="$work/slurm"
rm -rf "$s"
mkdir -p "$s/state" "$s/spool" "$s/munge"
chmod 711 "$s/munge"
pids=()
cleanup() {
  # Only the daemons this script started, by their pids.
  for p in "${pids[@]}"; do kill "$p" 2>/dev/null; done
  sleep 1
  for p in "${pids[@]}"; do kill -9 "$p" 2>/dev/null; done
}
trap cleanup EXIT

# munge: a fresh key, our own socket.
dd if=/dev/urandom of="$s/munge/munge.key" bs=1024 count=1 status=none
chmod 400 "$s/munge/munge.key"
munged --foreground --force --key-file="$s/munge/munge.key" --socket="$s/munge/munge.sock" \
  --pid-file="$s/munge/munged.pid" --log-file="$s/munged.log" --seed-file="$s/munge/seed" 2>>"$s/munged.log" &
pids+=($!)
for _ in $(seq 50); do [ -S "$s/munge/munge.sock" ] && break; sleep 0.1; done
[ -S "$s/munge/munge.sock" ] || skip "munged did not start ($(tail -n 1 "$s/munged.log" 2>/dev/null))"

host=$(hostname -s)
# Ports away from Slurm's defaults, so a real installation on this machine is not disturbed.
base=$((20000 + RANDOM % 20000))
node=$(slurmd -C 2>/dev/null | head -n 1)
[[ "$node" == NodeName=* ]] || skip "slurmd -C cannot describe this node"
node="${node/NodeName=$host/NodeName=$host NodeAddr=127.0.0.1}"
cat > "$s/slurm.conf" <<CONF
ClusterName=tessera-test
SlurmctldHost=$host(127.0.0.1)
SlurmUser=root
SlurmctldPort=$base
SlurmdPort=$((base + 1))
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$s/munge/munge.sock
StateSaveLocation=$s/state
SlurmdSpoolDir=$s/spool
SlurmctldPidFile=$s/slurmctld.pid
SlurmdPidFile=$s/slurmd.pid
SlurmctldLogFile=$s/slurmctld.log
SlurmdLogFile=$s/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
SchedulerType=sched/backfill
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
MpiDefault=none
ReturnToService=2
SlurmdTimeout=30
$node
PartitionName=test Nodes=$host Default=YES MaxTime=INFINITE State=UP
CONF
export SLURM_CONF="$s/slurm.conf"
slurmctld -D -i -f "$SLURM_CONF" >>"$s/slurmctld.log" 2>&1 &
pids+=($!)
slurmd -D -f "$SLURM_CONF" >>"$s/slurmd.log" 2>&1 &
pids+=($!)
up=""
for _ in $(seq 60); do
  state=$(sinfo -h -n "$host" -o %t 2>/dev/null | head -n 1)
  if [[ "$state" == idle* || "$state" == mix* ]]; then up=1; break; fi
  sleep 0.5
done
[ -n "$up" ] || skip "slurmctld/slurmd did not bring node $host up (state '${state:-none}'; $(tail -n 1 "$s/slurmctld.log" 2>/dev/null))"
echo "slurm_sweep: single-node Slurm up on $host (ports $base, $((base + 1)))"

sweep="$work/sweep.toml"
if [ $# -ge 3 ]; then sweep=$(realpath "$3"); else cat > "$work/sweep.toml" <<'TOML'
# 2 tile-buffer sizes x 2 workloads, an IMR baseline and a tiler.
[run]
width = 40
height = 24
camera = 0
arch = ["desktop-imr", "mali-g710-like"]
[grid]
"arch.tile.buffer_bytes" = [8192, 32768]
workload = ["forward", "deferred"]
TOML
fi
rm -rf "$work/local" "$work/onslurm"
"$tessera" sweep "$sweep" --out "$work/local" --jobs 2 >/dev/null || fail "the local sweep failed"
"$tessera" sweep "$sweep" --out "$work/onslurm" --slurm --partition test || fail "sbatch of the sweep failed"
for _ in $(seq $(( ${SLURM_SWEEP_WAIT_S:-120} * 2 ))); do
  [ -f "$work/onslurm/sweep.csv" ] && [ -z "$(squeue -h -n tessera-sweep-merge 2>/dev/null)" ] && break
  sleep 0.5
done
[ -f "$work/onslurm/sweep.csv" ] || fail "no sweep.csv after ${SLURM_SWEEP_WAIT_S:-120} s ($(squeue -h 2>&1 | head -n 3))"
[ -f "$work/onslurm/report.html" ] || fail "the merge job wrote no report.html"
for d in "$work"/local/points/*/; do [ -f "$work/onslurm/points/$(basename "$d")/done" ] || fail "point $(basename "$d") has no done marker"; done
cmp "$work/local/sweep.csv" "$work/onslurm/sweep.csv" || fail "sweep.csv on Slurm differs from the local run's"
echo "slurm_sweep: $(ls "$work/onslurm/points" | wc -l) points as array job $(sed -n 's/.*"array_job":"\([^"]*\)".*/\1/p' "$work/onslurm/slurm/jobs.json"), merge after it; sweep.csv equals the local run's"
exit 0
