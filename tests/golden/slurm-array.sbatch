#!/bin/bash
# Slurm job array of the sweep "golden": 4 points, 3 per array task, run one after the other, each as
# `tumble sweep SCENE --point I` into its own folder. Written by `tumble sweep --slurm`,
# which submits it leaving out the points that are done or queued (by hand:
# `sbatch --array=I,J,... THIS_FILE`). 300 s before its time limit a task stops with a
# checkpoint and requeues itself; its next job resumes from the checkpoint.
#SBATCH --job-name=golden
#SBATCH --array=0-1%8
#SBATCH --output=@WORKDIR@/results/golden/slurm/logs/%A_%a.out
#SBATCH --open-mode=append
#SBATCH --requeue
#SBATCH --signal=B:USR1@300
#SBATCH --cpus-per-task=2
#SBATCH --time=2-00:00:00
#SBATCH --partition=short
#SBATCH --mem=2G
#SBATCH --account=physics
#SBATCH --qos=normal

tumble=@TUMBLE@
scene=@SCENE@
workdir=@WORKDIR@
script=@WORKDIR@/results/golden/slurm/golden.sbatch
jobs=@WORKDIR@/results/golden/slurm/jobs.txt
points=4
per_task=3
cpus=2
checkpoint_seconds=600
output=(--output results/golden)
retry=(--retry-failed)
again='tumble sweep @SCENE@ --output results/golden --slurm'

task=${SLURM_ARRAY_TASK_ID:?this script is a Slurm job array: submit it with sbatch}
id=${SLURM_ARRAY_JOB_ID}_${task}
cd "$workdir" || exit 4

# A task that fails again after its requeue must not start its failed points over each time:
# --retry-failed holds for the first run of a submission only.
if [ "${SLURM_RESTART_COUNT:-0}" -gt 0 ] || [ -n "${TUMBLE_SLURM_CONTINUED:-}" ]; then
    retry=()
fi

# Why tumble was asked to stop: "time" (the time limit is near: Slurm sent USR1 to this
# shell alone, which passes one SIGTERM on) or "cancel" (scancel, or the limit itself: Slurm
# signals tumble directly, so the shell only waits; a second SIGTERM would stop tumble
# without its checkpoint).
stop=""
child=""
on_time_limit() {
    stop=time
    echo "== $(date -u '+%F %T') UTC: Slurm says the time limit is near: stopping with a checkpoint"
    [ -n "$child" ] && kill -TERM "$child" 2>/dev/null
}
trap on_time_limit USR1
trap 'stop=${stop:-cancel}' TERM INT

# Runs point $1 and waits for it through the signals above; its exit status in $rc.
run_point() {
    "$tumble" sweep "$scene" --point "$1" --threads "${SLURM_CPUS_PER_TASK:-$cpus}" \
        --checkpoint-seconds "$checkpoint_seconds" "${output[@]}" "${retry[@]}" &
    child=$!
    wait "$child"
    rc=$?
    while kill -0 "$child" 2>/dev/null; do
        wait "$child"
        rc=$?
    done
    child=""
}

failed=0
first=$((task * per_task))
for ((i = first; i < first + per_task && i < points; i++)); do
    [ -n "$stop" ] && break
    echo "== $(date -u '+%F %T') UTC: point $i, job $id (run ${SLURM_RESTART_COUNT:-0}) on $(hostname)"
    run_point "$i"
    if [ "$rc" -eq 7 ] && [ -z "$stop" ]; then
        # Its folder is locked: by a run of another job, or for an instant by a --status.
        echo "point $i is in use; trying again in 10 s"
        sleep 10
        run_point "$i"
    fi
    case $rc in
    0) ;;
    5) stop=${stop:-cancel} ;;
    7) echo "point $i is being run by another job: left to it" ;;
    *) failed=1 ;;
    esac
done

if [ "$stop" = time ]; then
    echo "== $(date -u '+%F %T') UTC: the time limit is near: requeueing $id"
    if scontrol requeue "$id"; then
        exit 0
    fi
    echo "scontrol requeue was refused: submitting the task again"
    if new=$(sbatch --parsable --array="$task" --export=ALL,TUMBLE_SLURM_CONTINUED=1 "$script"); then
        echo "${new%%;*} $task $per_task $(date -u '+%FT%TZ')" >>"$jobs"
        exit 0
    fi
    echo "error: the rest of this task could not be queued: run \`$again\`"
    exit 5
fi
if [ -n "$stop" ]; then
    echo "== $(date -u '+%F %T') UTC: stopped with checkpoints; \`$again\` submits what is left"
    exit 5
fi
[ "$failed" -eq 0 ] || exit 3
