#!/usr/bin/env bash
# One macmappo training run across the nodes of one Slurm job: the learner on the first node,
# worker processes (one host launcher per node) on every node's CPUs, CURVE keys made for the run
# and kept in its directory, the learner's address taken from the job's node list and the port
# the kernel gave it. Preemption the Slurm way: the signal before the time limit (--signal) makes
# the learner write a final checkpoint and the job requeue itself; the requeued job resumes from
# that checkpoint with every counter intact. As a job array, each task is one seed.
# With MACMAPPO_LEARNERS_PER_NODE=K, a learner group instead: K ranks on every node, each a
# `macmappo train --group` with its share of the node's CPUs as local workers (W = K x nodes).
#
#   MACMAPPO_RUN_DIR=runs/spread sbatch --nodes=2 --exclusive deploy/slurm/macmappo.sbatch [key=value ...]
#   MACMAPPO_RUN_DIR=runs/sweep sbatch --array=1-3 --exclusive deploy/slurm/macmappo.sbatch env_steps=2000000
#   MACMAPPO_RUN_DIR=runs/group MACMAPPO_LEARNERS_PER_NODE=1 sbatch --nodes=4 --exclusive deploy/slurm/macmappo.sbatch
#
# Environment: MACMAPPO_RUN_DIR (required; on a filesystem every node sees), MACMAPPO_BIN (the
# CLI, default `macmappo` on PATH, else build/bin/macmappo; macmappo-worker must sit beside it),
# MACMAPPO_CONFIG (default configs/simple_spread_macro.conf; ignored on resume, where the
# checkpoint's settings apply), MACMAPPO_LEARNER_CPUS (CPUs of the first node left to the
# learner, default 2; with a group: each rank's), MACMAPPO_LEARNERS_PER_NODE (0, the default: one
# learner and host launchers; K >= 1: a learner group of K ranks per node), MACMAPPO_GROUP_TIMEOUT
# (seconds, default 60). Arguments are key=value overrides. See docs/distributed.md.
#SBATCH --job-name=macmappo
#SBATCH --nodes=1
#SBATCH --ntasks-per-node=1
#SBATCH --requeue
#SBATCH --signal=B:USR1@120
#SBATCH --open-mode=append
#SBATCH --output=macmappo-%j.out
set -euo pipefail

die() { echo "macmappo.sbatch: $*" >&2; exit 2; }
[ -n "${MACMAPPO_RUN_DIR:-}" ] || die "set MACMAPPO_RUN_DIR to the run directory (on a shared filesystem)"
[ -n "${SLURM_JOB_ID:-}" ] || die "run this with sbatch (no SLURM_JOB_ID)"
bin="${MACMAPPO_BIN:-$(command -v macmappo || echo build/bin/macmappo)}"
[ -x "$bin" ] || die "MACMAPPO_BIN=$bin is not an executable"
config="${MACMAPPO_CONFIG:-configs/simple_spread_macro.conf}"
learner_cpus="${MACMAPPO_LEARNER_CPUS:-2}"
run_dir="$MACMAPPO_RUN_DIR"
overrides=("$@")
# a job array: one run (seed) per task
if [ -n "${SLURM_ARRAY_TASK_ID:-}" ]; then
  run_dir="$run_dir/seed_$SLURM_ARRAY_TASK_ID"
  overrides+=("seed=$SLURM_ARRAY_TASK_ID" "base_seed=$((SLURM_ARRAY_TASK_ID * 100000))")
fi
mkdir -p "$run_dir"

# the run's CURVE keys, made once (a requeued job keeps them); secret files are 0600
keys="$run_dir/keys"
(umask 077 && mkdir -p "$keys")
[ -f "$keys/learner.key" ] || "$bin" keygen --out "$keys/learner" > /dev/null
[ -f "$keys/worker.key" ] || "$bin" keygen --out "$keys/worker" > /dev/null
# and the learner group's shared secret (every rank proves it when it joins)
[ -f "$keys/group.secret" ] || (umask 077 && head -c 32 /dev/urandom | base64 > "$keys/group.secret")

# CPUs: every node's, less the learner's share on the first
cpus="${SLURM_CPUS_ON_NODE:-1}"
nodes="${SLURM_JOB_NUM_NODES:-1}"
first_workers=$((cpus - learner_cpus))
[ "$first_workers" -ge 1 ] || first_workers=1
expected=$((first_workers + (nodes - 1) * cpus))
host="$(scontrol show hostnames "$SLURM_JOB_NODELIST" | head -n 1)"
per_node="${MACMAPPO_LEARNERS_PER_NODE:-0}"
case "$per_node" in ''|*[!0-9]*) die "MACMAPPO_LEARNERS_PER_NODE=$per_node: expected 0 (one learner) or a number of ranks per node" ;; esac
group_timeout="${MACMAPPO_GROUP_TIMEOUT:-60}"
restart="${SLURM_RESTART_COUNT:-0}"

if [ "$per_node" -ge 1 ]; then
  # A learner group: one srun task per rank (block placement: ranks 0..K-1 on the first node),
  # each `train` with its local workers on loopback. Rank 0 serves the group's store on a port
  # the kernel picks and resumes from the newest complete checkpoint (--auto-resume); the other
  # ranks read the port from its log and take rank 0's resolved config.txt (and, on a resume,
  # its state), so every rank runs the same settings.
  ranks=$((per_node * nodes))
  rank_workers=$((cpus / per_node - learner_cpus))
  [ "$rank_workers" -ge 1 ] || rank_workers=1
  rank0_log="$run_dir/rank0-$SLURM_JOB_ID-$restart.log"
  : > "$rank0_log"
  echo "macmappo.sbatch: job $SLURM_JOB_ID (restart $restart): a learner group of $ranks ranks ($per_node per node), $rank_workers workers each, run dir $run_dir"
  srun --overlap --overcommit --nodes="$nodes" --ntasks="$ranks" --ntasks-per-node="$per_node" --kill-on-bad-exit=0 bash -c '
    bin="$1" run_dir="$2" config="$3" host="$4" ranks="$5" workers="$6" timeout="$7" rank0_log="$8" tag="$9"
    shift 9
    rank="$SLURM_PROCID"
    common=(--group-size "$ranks" --rank "$rank" --group-timeout "$timeout" --group-secret "$run_dir/keys/group.secret"
            --workers "$workers" --run-dir "$run_dir")
    if [ "$rank" = 0 ]; then
      exec "$bin" train --group "tcp://$host:0" "${common[@]}" --auto-resume --config "$config" "$@" >> "$rank0_log" 2>&1
    fi
    port=""
    for _ in $(seq 1 1200); do  # bounded: 120 s
      port="$(sed -n "s/.*serves the group.s store at tcp:\/\/[^:]*:\([0-9]*\).*/\1/p" "$rank0_log" | head -n 1)"
      [ -n "$port" ] && break
      sleep 0.1  # polling rank 0 log for the store address
    done
    [ -n "$port" ] || { echo "rank $rank: rank 0 did not serve the group store within 120 s" >&2; exit 1; }
    exec "$bin" train --group "tcp://$host:$port" "${common[@]}" --config "$run_dir/config.txt" \
      > "$run_dir/rank$rank-$tag.log" 2>&1
  ' group "$bin" "$run_dir" "$config" "$host" "$ranks" "$rank_workers" "$group_timeout" "$rank0_log" \
    "$SLURM_JOB_ID-$restart" "${overrides[@]}" &
  group_pid=$!
  preempted=0
  # SIGTERM to every rank through Slurm (srun itself would cancel the step on a SIGTERM): each
  # says so at the next update and all stop together, rank 0 with its final checkpoint
  on_group_signal() {
    [ "$preempted" -eq 1 ] && return
    preempted=1
    local steps
    steps="$(squeue -h -s -j "$SLURM_JOB_ID" -o %i 2> /dev/null | grep -E '^[0-9_]+\.[0-9]+$' || true)"
    if [ -n "$steps" ]; then
      for step in $steps; do scancel --signal=TERM "$step" || true; done
    else
      kill -TERM "$group_pid" 2> /dev/null || true
    fi
  }
  trap on_group_signal USR1 TERM
  status=0
  while kill -0 "$group_pid" 2> /dev/null; do
    wait "$group_pid" && status=0 || status=$?
  done
  if [ "$preempted" -eq 1 ]; then
    echo "macmappo.sbatch: preempted; rank 0 wrote its final checkpoint; requeueing job $SLURM_JOB_ID"
    scontrol requeue "$SLURM_JOB_ID"
    exit 0
  fi
  echo "macmappo.sbatch: the learner group exited with $status"
  exit "$status"
fi

# the learner, in this batch shell's node; it resumes once the run has a complete checkpoint
# (--auto-resume: a requeued job), else starts the run from --config
start=(--auto-resume --config "$config")
learner_log="$run_dir/learner-$SLURM_JOB_ID-${SLURM_RESTART_COUNT:-0}.log"
"$bin" learner --bind tcp://0.0.0.0:0 --run-dir "$run_dir" "${start[@]}" --expected-workers "$expected" \
  --curve-secret "$keys/learner.key" --curve-allow "$keys/worker.pub" "${overrides[@]}" > "$learner_log" 2>&1 &
learner_pid=$!
preempted=0
on_signal() {
  preempted=1
  kill -TERM "$learner_pid" 2> /dev/null || true
}
trap on_signal USR1 TERM

# the port the kernel gave it (bounded: 120 s)
port=""
for _ in $(seq 1 1200); do
  port="$(sed -n 's/.*learner: bound tcp:\/\/[^:]*:\([0-9]*\).*/\1/p' "$learner_log" | head -n 1)"
  [ -n "$port" ] && break
  kill -0 "$learner_pid" 2> /dev/null || break
  sleep 0.1  # polling the learner's log for its address
done
if [ -z "$port" ]; then
  cat "$learner_log" >&2
  die "the learner did not bind (log above: $learner_log)"
fi
echo "macmappo.sbatch: job $SLURM_JOB_ID (restart ${SLURM_RESTART_COUNT:-0}): learner tcp://$host:$port, $expected workers on $nodes node(s), run dir $run_dir"

# one host launcher per node; the first node leaves the learner its CPUs
srun --overlap --nodes="$nodes" --ntasks-per-node=1 --kill-on-bad-exit=0 bash -c '
  n="$1"; [ "${SLURM_NODEID:-0}" = 0 ] && n="$2"
  exec "$3" worker --connect "$4" --processes "$n" --curve-secret "$5" --curve-server "$6"
' workers "$cpus" "$first_workers" "$bin" "tcp://$host:$port" "$keys/worker.key" "$keys/learner.pub" \
  > "$run_dir/workers-$SLURM_JOB_ID-${SLURM_RESTART_COUNT:-0}.log" 2>&1 &
workers_pid=$!

# wait for the learner (a trapped signal interrupts `wait`; the learner then checkpoints and stops)
status=0
while kill -0 "$learner_pid" 2> /dev/null; do
  wait "$learner_pid" && status=0 || status=$?
done
# the workers stop on the learner's stop broadcast; give them 30 s
for _ in $(seq 1 300); do
  kill -0 "$workers_pid" 2> /dev/null || break
  sleep 0.1  # polling the worker step's exit
done
kill -TERM "$workers_pid" 2> /dev/null || true
wait "$workers_pid" 2> /dev/null || true

if [ "$preempted" -eq 1 ]; then
  echo "macmappo.sbatch: preempted; the learner wrote its final checkpoint; requeueing job $SLURM_JOB_ID"
  scontrol requeue "$SLURM_JOB_ID"
  exit 0
fi
echo "macmappo.sbatch: learner exited with $status"
exit "$status"
