#!/usr/bin/env bash
# A single-node Slurm cluster on this machine, for trying the job scripts beside it
# (render-path.sbatch, submit.sh) without a real cluster. Debian or Ubuntu, as root, no
# systemd needed: it installs slurm-wlm and munge if missing, writes a minimal slurm.conf
# (root as SlurmUser, proctrack/linuxproc, task/none, no accounting store, one node with
# the machine's CPUs, at most 2 by default) and starts munged, slurmctld and slurmd.
#
#   contrib/slurm/local-cluster.sh start    # install, configure, start, wait for the node
#   contrib/slurm/local-cluster.sh status   # sinfo and the queue
#   contrib/slurm/local-cluster.sh stop     # stop the three daemons
#
# Without an accounting store `sacct` has nothing: read `scontrol show job ID` while a job
# is known to slurmctld (MinJobAge below keeps finished ones an hour) and the tasks' output
# files. Logs: /var/log/slurm/, /var/log/munge/. CPUS=N overrides the node's CPU count.
set -euo pipefail

CONF_DIR=/etc/slurm
STATE=/var/lib/slurm
LOGS=/var/log/slurm
NODE=$(hostname -s)
CPUS=${CPUS:-$(($(nproc) < 2 ? $(nproc) : 2))}

need_root() {
    if [ "$(id -u)" -ne 0 ]; then
        echo "local-cluster.sh: run as root (it installs packages and starts daemons)" >&2
        exit 1
    fi
}

install() {
    if command -v slurmctld >/dev/null && command -v munged >/dev/null; then
        return
    fi
    echo "local-cluster: installing slurm-wlm and munge"
    apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq slurm-wlm munge >/dev/null
}

configure() {
    mkdir -p "$CONF_DIR" "$STATE/slurmctld" "$STATE/slurmd" "$LOGS"
    cat >"$CONF_DIR/slurm.conf" <<EOF
# Written by radcast's contrib/slurm/local-cluster.sh: one node, no accounting store.
ClusterName=radcast-local
SlurmctldHost=$NODE
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
MpiDefault=none
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
ReturnToService=2
MinJobAge=3600
StateSaveLocation=$STATE/slurmctld
SlurmdSpoolDir=$STATE/slurmd
SlurmctldPidFile=/run/slurmctld.pid
SlurmdPidFile=/run/slurmd.pid
SlurmctldLogFile=$LOGS/slurmctld.log
SlurmdLogFile=$LOGS/slurmd.log
NodeName=$NODE CPUs=$CPUS State=UNKNOWN
PartitionName=local Nodes=$NODE Default=YES MaxTime=INFINITE State=UP
EOF
    # munge's key and folders: the packages make them when systemd runs their setup; make
    # sure they exist either way.
    mkdir -p /etc/munge /var/lib/munge /var/log/munge /run/munge
    if [ ! -s /etc/munge/munge.key ]; then
        dd if=/dev/urandom of=/etc/munge/munge.key bs=1024 count=1 status=none
    fi
    chown -R munge:munge /etc/munge /var/lib/munge /var/log/munge /run/munge
    chmod 0700 /etc/munge /var/lib/munge /var/log/munge
    chmod 0755 /run/munge
    chmod 0400 /etc/munge/munge.key
}

running() { [ -f "$1" ] && kill -0 "$(cat "$1")" 2>/dev/null; }

start() {
    need_root
    install
    configure
    if ! running /run/munge/munged.pid; then
        runuser -u munge -- munged
    fi
    munge -n | unmunge >/dev/null || {
        echo "local-cluster: munge does not authenticate (see /var/log/munge)" >&2
        exit 1
    }
    running /run/slurmctld.pid || slurmctld
    running /run/slurmd.pid || slurmd
    echo -n "local-cluster: waiting for node $NODE"
    for _ in $(seq 1 120); do
        state=$(sinfo -h -n "$NODE" -o %T 2>/dev/null || true)
        case "$state" in
        idle* | mixed* | allocated*)
            echo " $state"
            sinfo
            return
            ;;
        esac
        echo -n .
        sleep 1
    done
    echo
    echo "local-cluster: the node did not come up; see $LOGS/slurmd.log and $LOGS/slurmctld.log" >&2
    exit 1
}

stop() {
    need_root
    # Stops slurmctld and every slurmd.
    scontrol shutdown 2>/dev/null || true
    for f in /run/slurmd.pid /run/slurmctld.pid /run/munge/munged.pid; do
        if running "$f"; then
            pid=$(cat "$f")
            kill "$pid" 2>/dev/null || true
            for _ in $(seq 1 20); do
                kill -0 "$pid" 2>/dev/null || break
                sleep 0.5
            done
        fi
    done
    echo "local-cluster: stopped"
}

case "${1:-}" in
start) start ;;
stop) stop ;;
status) sinfo && squeue ;;
*)
    echo "usage: $0 start|status|stop" >&2
    exit 2
    ;;
esac
