#!/usr/bin/env bash
# A one-node Slurm cluster on localhost, for tests, that shares nothing with the machine's own
# Slurm or munge: its own munged (key, socket, pid file in DIR), its own slurm.conf, state,
# spool, logs and ports.
#
#   cluster.sh up DIR     start munged, slurmctld and slurmd; wait until the node is idle;
#                         print `SLURM_CONF=DIR/slurm.conf` (export it to use the cluster)
#   cluster.sh down DIR   cancel the cluster's jobs, then stop the daemons `up` started
#                         (by the pids in their pid files; nothing else is touched)
#
# Environment: SLURMCTLD_PORT and SLURMD_PORT (default 16817 and 16818); run as root
# (SlurmUser=root). Needs Debian's slurm-wlm and munge (apt-get install -y slurm-wlm munge).
set -euo pipefail
cmd=${1:?usage: cluster.sh up|down DIR}
dir=$(realpath -m "${2:?usage: cluster.sh up|down DIR}")
conf=$dir/slurm.conf

# Stops the process in pid file $1: TERM, then KILL if it is still there after 10 s.
stop_pid_file() {
    local file=$1 pid
    [ -s "$file" ] || return 0
    pid=$(cat "$file")
    if kill -0 "$pid" 2>/dev/null; then
        kill -TERM "$pid" 2>/dev/null || true
        for _ in $(seq 1 100); do
            kill -0 "$pid" 2>/dev/null || break
            sleep 0.1
        done
        kill -KILL "$pid" 2>/dev/null || true
    fi
    rm -f "$file"
}

down() {
    if [ -f "$conf" ] && [ -s "$dir/run/slurmctld.pid" ]; then
        export SLURM_CONF=$conf
        # Jobs first, so that no slurmstepd (or tumble) outlives slurmd.
        scancel --full --quiet --user="$(id -un)" 2>/dev/null || true
        for _ in $(seq 1 40); do
            [ -z "$(squeue -h -o %i 2>/dev/null)" ] && break
            sleep 0.5
        done
    fi
    stop_pid_file "$dir/run/slurmd.pid"
    stop_pid_file "$dir/run/slurmctld.pid"
    stop_pid_file "$dir/munge/munged.pid"
}

up() {
    for tool in munged slurmctld slurmd sbatch sinfo; do
        command -v "$tool" >/dev/null || { echo "cluster.sh: $tool is not installed (apt-get install -y slurm-wlm munge)" >&2; exit 1; }
    done
    mkdir -p "$dir"/{state,spool,log,run,munge}
    chmod 755 "$dir" "$dir/munge"
    if [ ! -s "$dir/munge/munge.key" ]; then
        dd if=/dev/urandom of="$dir/munge/munge.key" bs=1024 count=1 status=none
        chmod 400 "$dir/munge/munge.key"
    fi
    munged --force --key-file="$dir/munge/munge.key" --socket="$dir/munge/munge.socket" \
        --pid-file="$dir/munge/munged.pid" --log-file="$dir/munge/munged.log" \
        --seed-file="$dir/munge/munged.seed"
    local host cpus mem
    host=$(hostname -s)
    cpus=$(nproc)
    mem=$(awk '/MemTotal/ { print int($2 / 1024) - 512 }' /proc/meminfo)
    cat > "$conf" <<CONF
ClusterName=tumbletest
SlurmctldHost=$host
SlurmUser=root
AuthType=auth/munge
AuthInfo=socket=$dir/munge/munge.socket
CredType=cred/munge
StateSaveLocation=$dir/state
SlurmdSpoolDir=$dir/spool
SlurmctldPidFile=$dir/run/slurmctld.pid
SlurmdPidFile=$dir/run/slurmd.pid
SlurmctldLogFile=$dir/log/slurmctld.log
SlurmdLogFile=$dir/log/slurmd.log
SlurmctldPort=${SLURMCTLD_PORT:-16817}
SlurmdPort=${SLURMD_PORT:-16818}
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
ReturnToService=2
MpiDefault=none
SchedulerType=sched/backfill
SchedulerParameters=sched_interval=2
KillWait=10
MinJobAge=600
NodeName=$host CPUs=$cpus RealMemory=$mem State=UNKNOWN
PartitionName=debug Nodes=$host Default=YES MaxTime=INFINITE State=UP
CONF
    export SLURM_CONF=$conf
    slurmctld -i -f "$conf"
    slurmd -f "$conf"
    for _ in $(seq 1 60); do
        if sinfo -h -o %t 2>/dev/null | grep -qE '^(idle|mix|alloc)'; then
            echo "SLURM_CONF=$conf"
            return 0
        fi
        sleep 1
    done
    echo "cluster.sh: the one-node cluster did not come up within 60 s; logs in $dir/log" >&2
    return 1
}

case "$cmd" in
up) up || { down; exit 1; } ;;
down) down ;;
*) echo "usage: cluster.sh up|down DIR" >&2; exit 2 ;;
esac
