#!/usr/bin/env bash
# A single-node Slurm cluster on this machine, for trying `hydra/launcher=cluster` and for the
# Slurm test: munged, slurmctld and slurmd from Debian's packages, one partition `local` with
# this machine's cores, all state under $TRIP_EXP_SLURM_DIR (default /tmp/trip_exp-slurm).
#
#   scripts/local_slurm.sh start         # as root (or sudo); installs slurm-wlm and munge if missing
#   export SLURM_CONF=/tmp/trip_exp-slurm/slurm.conf   # what `start` prints: sbatch needs it
#   scripts/local_slurm.sh status
#   scripts/local_slurm.sh stop          # and the munged that start started
#
# Daemons run as root (slurmd starts each job as its submitter); no accounting database, so
# `sacct` is unavailable (submitit then follows jobs by their result files) and `squeue`
# shows only pending and running jobs.
set -euo pipefail

STATE=${TRIP_EXP_SLURM_DIR:-/tmp/trip_exp-slurm}
CONF=$STATE/slurm.conf
HOST=$(hostname -s)
PORT=${TRIP_EXP_SLURM_PORT:-6817}
export SLURM_CONF=$CONF

need_root() {
    if [ "$(id -u)" != 0 ]; then
        echo "local_slurm.sh $1: needs root (sudo), since slurmd runs each job as its user" >&2
        exit 2
    fi
}

install() {
    command -v slurmctld >/dev/null && command -v munged >/dev/null && return
    echo "installing Debian's slurm-wlm and munge" >&2
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq slurm-wlm munge >/dev/null
}

write_conf() {  # the same file for the same machine: `start` may rewrite it
    local cpus mem
    cpus=$(nproc)
    mem=$(awk '/MemTotal/ {print int($2 / 1024 * 0.9)}' /proc/meminfo)
    mkdir -p "$STATE/ctld" "$STATE/spool" "$STATE/log"
    cat >"$CONF" <<CONF
# Written by scripts/local_slurm.sh: a one-node test cluster, not a production set-up.
ClusterName=trip_exp
SlurmctldHost=$HOST
SlurmctldPort=$PORT
SlurmdPort=$((PORT + 1))
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
StateSaveLocation=$STATE/ctld
SlurmdSpoolDir=$STATE/spool
SlurmctldPidFile=$STATE/slurmctld.pid
SlurmdPidFile=$STATE/slurmd.pid
SlurmctldLogFile=$STATE/log/slurmctld.log
SlurmdLogFile=$STATE/log/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
MpiDefault=none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core_Memory
SchedulerType=sched/backfill
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
ReturnToService=2
JobRequeue=1
KillWait=15
SlurmdTimeout=20
NodeName=$HOST CPUs=$cpus RealMemory=$mem State=UNKNOWN
PartitionName=local Nodes=$HOST Default=YES MaxTime=INFINITE State=UP OverSubscribe=NO
CONF
}

running() { [ -f "$1" ] && kill -0 "$(cat "$1")" 2>/dev/null; }

start_munge() {
    if munge -n 2>/dev/null | unmunge >/dev/null 2>&1; then return; fi
    [ -s /etc/munge/munge.key ] || runuser -u munge -- mungekey --create >/dev/null
    mkdir -p "$STATE" /run/munge /var/log/munge /var/lib/munge
    chown munge:munge /run/munge /var/log/munge /var/lib/munge
    runuser -u munge -- munged
    touch "$STATE/munged.ours"  # `stop` stops it again
    for _ in $(seq 50); do munge -n 2>/dev/null | unmunge >/dev/null 2>&1 && return; sleep 0.1; done
    echo "local_slurm.sh: munged did not start (see /var/log/munge/munged.log)" >&2
    exit 1
}

wait_idle() {
    for _ in $(seq 100); do
        state=$(sinfo -h -n "$HOST" -o %T 2>/dev/null || true)
        case $state in idle*|mix*|alloc*) return ;; esac
        sleep 0.3
    done
    echo "local_slurm.sh: node $HOST not ready (state '${state:-none}'); see $STATE/log" >&2
    exit 1
}

case ${1:-start} in
start)
    need_root start
    install
    start_munge
    old=$(cat "$CONF" 2>/dev/null || true)
    write_conf
    if running "$STATE/slurmctld.pid"; then
        [ "$old" = "$(cat "$CONF")" ] || scontrol reconfigure
    else
        slurmctld -f "$CONF"
    fi
    for _ in $(seq 50); do scontrol ping >/dev/null 2>&1 && break; sleep 0.2; done
    running "$STATE/slurmd.pid" || slurmd -f "$CONF"
    wait_idle
    scontrol update nodename="$HOST" state=resume >/dev/null 2>&1 || true
    echo "Slurm up: partition local, $(nproc) CPUs on $HOST. Before sbatch or a sweep:"
    echo "export SLURM_CONF=$CONF"
    ;;
stop)
    need_root stop
    for daemon in slurmd slurmctld; do
        pidfile=$STATE/$daemon.pid
        if running "$pidfile"; then
            pid=$(cat "$pidfile")
            kill "$pid"
            for _ in $(seq 50); do kill -0 "$pid" 2>/dev/null || break; sleep 0.2; done
        fi
    done
    # A job step whose slurmd died (a killed node) is not stopped with it.
    pkill -x slurmstepd 2>/dev/null || true
    if [ -f "$STATE/munged.ours" ]; then
        pkill -u munge -x munged || true
        rm -f "$STATE/munged.ours"
    fi
    echo "Slurm stopped (state kept in $STATE; delete it for a fresh cluster)"
    ;;
status)
    if running "$STATE/slurmctld.pid" && running "$STATE/slurmd.pid"; then
        sinfo
        squeue
    else
        echo "Slurm not running (scripts/local_slurm.sh start)"
        exit 1
    fi
    ;;
*)
    echo "usage: scripts/local_slurm.sh start|stop|status" >&2
    exit 2
    ;;
esac
