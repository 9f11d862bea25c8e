#!/bin/sh
# slurm.sh EMA ROOT OUT WORK - run contrib/ema-slurm.sh against a real,
# private Slurm on this machine, then stop it.
#
# Starts munged (when no munge daemon answers), slurmctld and slurmd as root
# with a minimal configuration in WORK (one node = this host,
# proctrack/linuxproc, task/none, ports of its own so that no other Slurm
# is disturbed), submits the job array over the sessions under ROOT into
# OUT, waits for the collector job's summary.csv, and stops the daemons it
# started (by their pid files).  Needs slurm-wlm and munge (Debian 12:
# 22.05) and root.  Exit 0 when the summary was written; 77 when Slurm
# cannot run here (not installed, not root); 1 otherwise.  The daemons'
# logs stay in WORK.
set -u
ema=$1 root=$2 out=$3 work=$4
here=$(cd "$(dirname "$0")/../.." && pwd)
for p in slurmctld slurmd sbatch munged; do
    command -v $p >/dev/null 2>&1 || PATH=$PATH:/usr/sbin
    command -v $p >/dev/null 2>&1 || { echo "slurm.sh: $p not installed"; exit 77; }
done
[ "$(id -u)" = 0 ] || { echo "slurm.sh: needs root to start slurmd"; exit 77; }
mkdir -p "$work/state" "$work/spool" "$work/munge"
host=$(hostname -s)
cpus=$(nproc)
mem=$(awk '/MemTotal/ {print int($2 / 1024 * 0.8)}' /proc/meminfo)
# ports of our own, from the pid, so two runs never meet
port=$((20000 + $$ % 20000))
conf="$work/slurm.conf"
cat >"$conf" <<CONF
ClusterName=ematest
SlurmctldHost=$host
SlurmUser=root
SlurmdUser=root
SlurmctldPort=$port
SlurmdPort=$((port + 1))
AuthType=auth/munge
CredType=cred/munge
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
ReturnToService=2
MpiDefault=none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
StateSaveLocation=$work/state
SlurmdSpoolDir=$work/spool
SlurmctldPidFile=$work/slurmctld.pid
SlurmdPidFile=$work/slurmd.pid
SlurmctldLogFile=$work/slurmctld.log
SlurmdLogFile=$work/slurmd.log
NodeName=$host CPUs=$cpus RealMemory=$mem State=UNKNOWN
PartitionName=ema Nodes=$host Default=YES MaxTime=INFINITE State=UP
CONF
export SLURM_CONF="$conf"

started_munge=""
if ! munge -n >/dev/null 2>&1; then
    mkdir -p /run/munge
    chown munge:munge /run/munge "$work/munge" 2>/dev/null
    # as the munge user when it exists (munged checks the key's owner)
    if id munge >/dev/null 2>&1; then
        su -s /bin/sh munge -c "munged --pid-file=$work/munge/munged.pid" 2>"$work/munged.err" ||
            munged --force --pid-file="$work/munge/munged.pid" 2>>"$work/munged.err"
    else
        munged --force --pid-file="$work/munge/munged.pid" 2>"$work/munged.err"
    fi
    started_munge=$work/munge/munged.pid
    i=0
    while ! munge -n >/dev/null 2>&1 && [ $i -lt 50 ]; do sleep 0.2; i=$((i + 1)); done
    munge -n >/dev/null 2>&1 || { echo "slurm.sh: munged did not start:"; cat "$work/munged.err"; exit 1; }
fi

stop() {
    for f in "$work/slurmd.pid" "$work/slurmctld.pid" $started_munge; do
        [ -s "$f" ] && kill "$(cat "$f")" 2>/dev/null
    done
    sleep 1
}
trap stop EXIT

slurmctld -f "$conf" -i || { echo "slurm.sh: slurmctld failed"; tail -20 "$work/slurmctld.log"; exit 1; }
slurmd -f "$conf" || { echo "slurm.sh: slurmd failed"; tail -20 "$work/slurmd.log"; exit 1; }
# the node registers within seconds
i=0
until sinfo -h -o %T 2>/dev/null | grep -qE '^(idle|mixed|allocated)'; do
    i=$((i + 1))
    [ $i -gt 60 ] && { echo "slurm.sh: the node never came up:"; sinfo; tail -20 "$work/slurmd.log"; exit 1; }
    sleep 1
done
t0=$(date +%s)
EMA="$ema" bash "$here/contrib/ema-slurm.sh" submit "$root" "$out" || exit 1
# wait for the collector (it runs after every task has ended)
i=0
while squeue -h 2>/dev/null | grep -q .; do
    i=$((i + 1))
    [ $i -gt 3600 ] && { echo "slurm.sh: jobs still queued after an hour"; squeue; exit 1; }
    sleep 1
done
t1=$(date +%s)
echo "slurm.sh: array and collector done in $((t1 - t0)) s"
[ -s "$out/summary.csv" ] || { echo "slurm.sh: no summary.csv"; cat "$out"/slurm-summary.log; exit 1; }
exit 0
