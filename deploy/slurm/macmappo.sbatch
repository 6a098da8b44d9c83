#!/usr/bin/env bash
# One macmappo training run across the nodes of one Slurm job: the learner on the first node,
# worker processes (one host launcher per node) on every node's CPUs, CURVE keys made for the run
# and kept in its directory, the learner's address taken from the job's node list and the port
# the kernel gave it. Preemption the Slurm way: the signal before the time limit (--signal) makes
# the learner write a final checkpoint and the job requeue itself; the requeued job resumes from
# that checkpoint with every counter intact. As a job array, each task is one seed.
#
#   MACMAPPO_RUN_DIR=runs/spread sbatch --nodes=2 --exclusive deploy/slurm/macmappo.sbatch [key=value ...]
#   MACMAPPO_RUN_DIR=runs/sweep sbatch --array=1-3 --exclusive deploy/slurm/macmappo.sbatch env_steps=2000000
#
# Environment: MACMAPPO_RUN_DIR (required; on a filesystem every node sees), MACMAPPO_BIN (the
# CLI, default `macmappo` on PATH, else build/bin/macmappo; macmappo-worker must sit beside it),
# MACMAPPO_CONFIG (default configs/simple_spread_macro.conf; ignored on resume, where the
# checkpoint's settings apply), MACMAPPO_LEARNER_CPUS (CPUs of the first node left to the
# learner, default 2). Arguments are key=value overrides. See docs/distributed.md.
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

# CPUs: every node's, less the learner's share on the first
cpus="${SLURM_CPUS_ON_NODE:-1}"
nodes="${SLURM_JOB_NUM_NODES:-1}"
first_workers=$((cpus - learner_cpus))
[ "$first_workers" -ge 1 ] || first_workers=1
expected=$((first_workers + (nodes - 1) * cpus))
host="$(scontrol show hostnames "$SLURM_JOB_NODELIST" | head -n 1)"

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
