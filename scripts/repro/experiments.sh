#!/usr/bin/env bash
# Reruns the experiments behind docs/results.md and regenerates its tables and plots.
#   bash scripts/repro/experiments.sh [--seeds N] [--only NAME[,NAME...]] [--runs DIR] [--report-only]
#                               [--reuse-old] [--history] [--workers W] [--scale F]
#   bash scripts/repro/experiments.sh --long-horizon [--runs DIR] ...   (the long-horizon tasks)
# Each experiment is a config x budget; each seed trains with `macmappo train` into
# DIR/NAME/seed_S (skipped when that run already finished: rerunning resumes the sweep), then
# `macmappo eval --episodes 100` (deterministic) writes DIR/NAME/seed_S/eval.json. A finished
# run is skipped only when the same binary made it (DIR/NAME/seed_S/binary.sha256); a run of
# another binary is trained again, unless --reuse-old keeps it (the report then names its binary).
# The report (docs/results.md, docs/img/results_*.png, and docs/data/results_runs.json: every
# run's config hash, seed, binary, final eval JSON and eval curve) is rebuilt from the runs there.
# --scale F multiplies every budget (e.g. 0.1 for a quick look; the report states the budgets).
# --long-horizon runs the long-horizon experiments instead (LONG_HORIZON below; default runs dir
# runs/long_horizon) and rebuilds only their report: docs/results_long_horizon.md and
# docs/data/long_horizon_runs.json (scripts/repro/long_horizon_report.py).
# An experiment's optional fifth field caps its seeds: the sweep variants run seed 1 only.
set -euo pipefail
cd "$(dirname "$0")/../.."
seeds=3
only=""
runs=runs/experiments
report_only=0
reuse_old=0
history=0
long_horizon=0
runs_set=0
workers="$(nproc)"
scale=1
while [ $# -gt 0 ]; do
  case "$1" in
    --seeds) seeds="$2"; shift 2 ;;
    --only) only="$2"; shift 2 ;;
    --runs) runs="$2"; runs_set=1; shift 2 ;;
    --long-horizon) long_horizon=1; shift ;;
    --report-only) report_only=1; shift ;;
    --reuse-old) reuse_old=1; shift ;;
    --history) history=1; shift ;;
    --workers) workers="$2"; shift 2 ;;
    --scale) scale="$2"; shift 2 ;;
    *) echo "experiments: unknown argument '$1' (allowed: --seeds N, --only NAMES, --runs DIR, --report-only, --reuse-old, --history, --long-horizon, --workers W, --scale F)" >&2; exit 2 ;;
  esac
done
bin="${MACMAPPO_BIN:-build/bin/macmappo}"  # MACMAPPO_BIN: a copy, so rebuilding does not disturb a sweep
[ -x "$bin" ] || bash scripts/build.sh
bin_sha="$(sha256sum "$bin" | cut -d' ' -f1)"

# name | config | env-step budget | extra overrides
# The experiments of docs/results.md: every shipped config in both modes (simple_spread with the
# fine evaluation grid the steps-to-0.7 figure needs: 100 deterministic episodes every 1,000
# training episodes) and the constrained simple_spread macro runs.
EXPERIMENTS=(
  "spread_macro|configs/simple_spread_macro.conf|2000000|eval_every_episodes=1000 eval_episodes=100"
  "spread_primitive|configs/simple_spread_primitive.conf|2000000|eval_every_episodes=1000 eval_episodes=100"
  "simple_macro|configs/simple_macro.conf|2000000|"
  "simple_primitive|configs/simple_primitive.conf|2000000|"
  "reference_macro|configs/simple_reference_macro.conf|2000000|"
  "reference_primitive|configs/simple_reference_primitive.conf|2000000|"
  "speaker_listener_macro|configs/simple_speaker_listener_macro.conf|2000000|"
  "speaker_listener_primitive|configs/simple_speaker_listener_primitive.conf|2000000|"
  # PPO-Lagrangian on simple_spread macro: the target limit, and the limit with headroom and
  # the PID multiplier 
  "spread_macro_cost0.5|configs/simple_spread_macro.conf|2000000|cost_limit=0.5"
  "spread_macro_cost0.4_pid|configs/simple_spread_macro.conf|2000000|cost_limit=0.4 lagrange_kp=1 lagrange_kd=1"
  "push_macro|configs/simple_push_macro.conf|2000000|"
  "push_primitive|configs/simple_push_primitive.conf|2000000|"
  "adversary_macro|configs/simple_adversary_macro.conf|2000000|"
  "adversary_primitive|configs/simple_adversary_primitive.conf|2000000|"
  "tag_macro|configs/simple_tag_macro.conf|2000000|"
  "tag_primitive|configs/simple_tag_primitive.conf|2000000|"
)
# Earlier variants (CHANGELOG.md tells what each showed): run only with
# --history; their rows then join the report.
HISTORY=(
  # PPO-Lagrangian on simple_spread macro: the target limit, and with a stronger avoidance push
  "spread_macro_gain4_cost0.5|configs/simple_spread_macro.conf|2000000|avoid_gain=4 cost_limit=0.5"
  # ... and the reward / cost trade-off over limits
  "spread_macro_cost0.25|configs/simple_spread_macro.conf|2000000|cost_limit=0.25"
  "spread_macro_cost1|configs/simple_spread_macro.conf|2000000|cost_limit=1"
  # simple_reference macro with macro-actions of at most 10 steps and the PD gain 1 
  "reference_macro_m10kd1|configs/simple_reference_macro.conf|2000000|max_macro_steps=10 pd_kd=1 comm_head=gaussian log_std_init=0"
  # simple_spread macro with the PD controller's default derivative gain 1 (before the
  # shipped pd_kd=0.25)
  "spread_macro_kd1|configs/simple_spread_macro.conf|2000000|pd_kd=1"
  "spread_macro_kd1_eval1000|configs/simple_spread_macro.conf|2000000|pd_kd=1 eval_every_episodes=1000 eval_episodes=100"
  "spread_macro_kd1_cost0.5|configs/simple_spread_macro.conf|2000000|pd_kd=1 cost_limit=0.5"
  "spread_macro_kd1_gain4_cost0.5|configs/simple_spread_macro.conf|2000000|pd_kd=1 avoid_gain=4 cost_limit=0.5"
  # (the shipped spread configs with the finer evaluation grid are the default spread_macro /
  # spread_primitive now; these keep the earlier default grid as spread_*_eval1000)
  # simple_spread with the earlier constant batches (macro 9600 env steps per update,
  # primitive the reference's 3200), before the growing macro batch and the primitive 1600
  "spread_macro_b9600|configs/simple_spread_macro.conf|2000000|batch_size=9600 batch_size_end=0 pd_kd=1"
  "spread_primitive_b3200|configs/simple_spread_primitive.conf|2000000|batch_size=3200"
  "spread_macro_b9600_cost0.5|configs/simple_spread_macro.conf|2000000|batch_size=9600 batch_size_end=0 cost_limit=0.5 pd_kd=1"
  "spread_macro_b9600_gain4_cost0.5|configs/simple_spread_macro.conf|2000000|batch_size=9600 batch_size_end=0 avoid_gain=4 cost_limit=0.5 pd_kd=1"
  # the first configs, with the reference MAPPO's discount 0.99
  "reference_macro_g0.99|configs/simple_reference_macro.conf|2000000|gamma=0.99 max_macro_steps=10 pd_kd=1 comm_head=gaussian log_std_init=0"
  "reference_primitive_g0.99|configs/simple_reference_primitive.conf|2000000|gamma=0.99 hidden=64"
  "speaker_listener_macro_g0.99|configs/simple_speaker_listener_macro.conf|2000000|gamma=0.99 log_std_init=0 end_on_comm_change=false"
  # simple_spread with gamma 0.99 (and 3200 env steps per update): both modes, the
  # Lagrangian, and the plain PD controller (no collision avoidance) over cost limits (the
  # trade-off curve)
  "spread_macro_g0.99|configs/simple_spread_macro.conf|2000000|gamma=0.99 batch_size=3200 batch_size_end=0 pd_kd=1"
  "spread_primitive_g0.99|configs/simple_spread_primitive.conf|10000000|gamma=0.99 batch_size=3200"
  "spread_macro_g0.99_cost0.5|configs/simple_spread_macro.conf|2000000|gamma=0.99 batch_size=3200 batch_size_end=0 cost_limit=0.5 pd_kd=1"
  "spread_macro_g0.99_gain4_cost0.5|configs/simple_spread_macro.conf|2000000|gamma=0.99 batch_size=3200 batch_size_end=0 avoid_gain=4 cost_limit=0.5 pd_kd=1"
  "spread_macro_plain_g0.99|configs/simple_spread_macro.conf|2000000|gamma=0.99 batch_size=3200 batch_size_end=0 avoid_radius=0 pd_kd=1"
  "spread_macro_plain_g0.99_cost0.5|configs/simple_spread_macro.conf|2000000|gamma=0.99 batch_size=3200 batch_size_end=0 avoid_radius=0 cost_limit=0.5 pd_kd=1"
  "spread_macro_plain_g0.99_cost0.25|configs/simple_spread_macro.conf|2000000|gamma=0.99 batch_size=3200 batch_size_end=0 avoid_radius=0 cost_limit=0.25 pd_kd=1"
  "spread_macro_plain_g0.99_cost1|configs/simple_spread_macro.conf|2000000|gamma=0.99 batch_size=3200 batch_size_end=0 avoid_radius=0 cost_limit=1 pd_kd=1"
  "spread_macro_plain_g0.99_cost2|configs/simple_spread_macro.conf|2000000|gamma=0.99 batch_size=3200 batch_size_end=0 avoid_radius=0 cost_limit=2 pd_kd=1"
)

# The long-horizon tasks (--long-horizon). Each mode of each task got its
# starting config and three variants, seed 1 each (spread_100 four), the best seed 1 shipped (macro:
# the best whose realized mean duration is at least 4 steps, what the targets ask) and trained with
# 3 seeds; the winners replaced the starting configs of spread_100 primitive (lr 1e-3, from 7e-4),
# spread_n6_50 primitive (gamma 0.95, from 0.9) and reference_100 primitive (10 epochs, from 15).
# A second sweep of spread_100 (macro 62 runs, primitive 25: docs/results_long_horizon.md)
# shipped 4-step macro-actions (log_std_init=-1, waypoint_radius=0.75) and primitive's annealed
# learning rate. The variants name what they change from the shipped configs, so each reproduces
# its run. After training, the shipped spread_100 runs were evaluated on 1,000 episodes:
#   bash scripts/repro/eval1000.sh runs/long_horizon/spread100_{macro,primitive}/seed_{1,2,3}
LONG_HORIZON=(
  "spread100_primitive|configs/simple_spread_100_primitive.conf|2000000|"
  # an earlier shipped config (width 64), 3 seeds: the target rows until the current config
  "spread100_primitive_s17|configs/simple_spread_100_primitive.conf|2000000|hidden=64"
  # an older shipped config (constant learning rate), 3 seeds
  "spread100_primitive_lrconst|configs/simple_spread_100_primitive.conf|2000000|lr_schedule=constant eval_every_episodes=500 hidden=64"
  "spread100_macro|configs/simple_spread_100_macro.conf|2000000|"
  # an earlier shipped config (width 64, constant learning rate, 10 epochs), 3 seeds: the
  # target rows until the current config
  "spread100_macro_s17|configs/simple_spread_100_macro.conf|2000000|hidden=64 lr_schedule=constant ppo_epochs=10"
  # earlier shipped configs (4-step macro-actions all re-planning together; evaluation
  # every 500 episodes), 3 seeds each: the target rows until the current config
  "spread100_macro_s16|configs/simple_spread_100_macro.conf|2000000|stagger_start=false max_macro_steps=4 comm_hold_steps=4 eval_every_episodes=500 hidden=64 lr_schedule=constant ppo_epochs=10"
  "spread100_primitive_s16|configs/simple_spread_100_primitive.conf|2000000|eval_every_episodes=500 hidden=64"
  # the shipped config with waypoints up to 0.5 away (the first 4-step config), 3 seeds
  "spread100_macro_m4_r0.5|configs/simple_spread_100_macro.conf|2000000|waypoint_radius=0.5 stagger_start=false max_macro_steps=4 comm_hold_steps=4 eval_every_episodes=500 hidden=64 lr_schedule=constant ppo_epochs=10"
  # the shipped config as the build of 4ecf490 trained it, with the pacing of a share per version
  # (rerun with a later build, this entry trains the pacing by consumption like the shipped one)
  "spread100_macro_pace_before|configs/simple_spread_100_macro.conf|2000000|stagger_start=false max_macro_steps=4 comm_hold_steps=4 eval_every_episodes=500 hidden=64 lr_schedule=constant ppo_epochs=10"
  # an older shipped config (5-step macro-actions, the default initial noise), 3 seeds
  "spread100_macro_m5|configs/simple_spread_100_macro.conf|2000000|waypoint_radius=0.5 log_std_init=0 max_macro_steps=5 comm_hold_steps=5 reach_tolerance=0.01 stagger_start=false eval_every_episodes=500 hidden=64 lr_schedule=constant ppo_epochs=10"
  "spread100_primitive_g0.95|configs/simple_spread_100_primitive.conf|2000000|lr_schedule=constant gamma=0.95 lr=7e-4 critic_lr=7e-4 eval_every_episodes=500 hidden=64|1"
  "spread100_macro_learned8|configs/simple_spread_100_macro.conf|2000000|waypoint_radius=0.5 log_std_init=0 comm_hold_steps=5 reach_tolerance=0.01 learned_duration=true max_macro_steps=8 stagger_start=false eval_every_episodes=500 hidden=64 lr_schedule=constant ppo_epochs=10|1"
  "spread100_primitive_e15|configs/simple_spread_100_primitive.conf|2000000|lr_schedule=constant ppo_epochs=15 lr=7e-4 critic_lr=7e-4 eval_every_episodes=500 hidden=64|1"
  "spread100_macro_wp|configs/simple_spread_100_macro.conf|2000000|waypoint_radius=0.5 log_std_init=0 max_macro_steps=5 comm_hold_steps=5 reach_tolerance=0.01 observe_waypoints=on stagger_start=false eval_every_episodes=500 hidden=64 lr_schedule=constant ppo_epochs=10|1"
  "spread100_primitive_mb2|configs/simple_spread_100_primitive.conf|2000000|lr_schedule=constant num_minibatches=2 lr=7e-4 critic_lr=7e-4 eval_every_episodes=500 hidden=64|1"
  "spread100_macro_learned8_dc0.05|configs/simple_spread_100_macro.conf|2000000|waypoint_radius=0.5 log_std_init=0 comm_hold_steps=5 reach_tolerance=0.01 learned_duration=true max_macro_steps=8 decision_cost=0.05 stagger_start=false eval_every_episodes=500 hidden=64 lr_schedule=constant ppo_epochs=10|1"
  "spread100_primitive_lr7e-4|configs/simple_spread_100_primitive.conf|2000000|lr_schedule=constant lr=7e-4 critic_lr=7e-4 eval_every_episodes=500 hidden=64|1"
  "spread100_macro_abs|configs/simple_spread_100_macro.conf|2000000|waypoint_radius=0.5 log_std_init=0 max_macro_steps=5 comm_hold_steps=5 reach_tolerance=0.01 waypoint_mapping=absolute waypoint_scale=1 stagger_start=false eval_every_episodes=500 hidden=64 lr_schedule=constant ppo_epochs=10|1"
  # the macro config's update schedule (constant batches instead of the growing one, the
  # primitive winner's learning rate, more epochs), against as many primitive variants
  "spread100_macro_b1600|configs/simple_spread_100_macro.conf|2000000|waypoint_radius=0.5 log_std_init=0 max_macro_steps=5 comm_hold_steps=5 reach_tolerance=0.01 batch_size_end=0 stagger_start=false eval_every_episodes=500 hidden=64 lr_schedule=constant ppo_epochs=10|1"
  "spread100_macro_b3200|configs/simple_spread_100_macro.conf|2000000|waypoint_radius=0.5 log_std_init=0 max_macro_steps=5 comm_hold_steps=5 reach_tolerance=0.01 batch_size=3200 batch_size_end=0 stagger_start=false eval_every_episodes=500 hidden=64 lr_schedule=constant ppo_epochs=10|1"
  "spread100_macro_lr1e-3|configs/simple_spread_100_macro.conf|2000000|waypoint_radius=0.5 log_std_init=0 max_macro_steps=5 comm_hold_steps=5 reach_tolerance=0.01 lr=1e-3 critic_lr=1e-3 stagger_start=false eval_every_episodes=500 hidden=64 lr_schedule=constant ppo_epochs=10|1"
  "spread100_macro_e15|configs/simple_spread_100_macro.conf|2000000|waypoint_radius=0.5 log_std_init=0 max_macro_steps=5 comm_hold_steps=5 reach_tolerance=0.01 ppo_epochs=15 stagger_start=false eval_every_episodes=500 hidden=64 lr_schedule=constant|1"
  "spread100_macro_noavoid|configs/simple_spread_100_macro.conf|2000000|waypoint_radius=0.5 log_std_init=0 max_macro_steps=5 comm_hold_steps=5 reach_tolerance=0.01 avoid_radius=0 stagger_start=false eval_every_episodes=500 hidden=64 lr_schedule=constant ppo_epochs=10|1"
  "spread100_macro_b9600|configs/simple_spread_100_macro.conf|2000000|waypoint_radius=0.5 log_std_init=0 max_macro_steps=5 comm_hold_steps=5 reach_tolerance=0.01 batch_size=9600 batch_size_end=0 stagger_start=false eval_every_episodes=500 hidden=64 lr_schedule=constant ppo_epochs=10|1"
  # a stiffer waypoint controller: pd_kp=20 pd_kd=1.5 makes the linearized PD loop deadbeat (both
  # poles at 0 with MPE's damping 0.25, sensitivity 5, dt 0.1), kp=10 kd=1.25 and kp=6 kd=1 between
  "spread100_macro_kp20|configs/simple_spread_100_macro.conf|2000000|waypoint_radius=0.5 log_std_init=0 max_macro_steps=5 comm_hold_steps=5 reach_tolerance=0.01 pd_kp=20 pd_kd=1.5 stagger_start=false eval_every_episodes=500 hidden=64 lr_schedule=constant ppo_epochs=10|1"
  "spread100_macro_kp10|configs/simple_spread_100_macro.conf|2000000|waypoint_radius=0.5 log_std_init=0 max_macro_steps=5 comm_hold_steps=5 reach_tolerance=0.01 pd_kp=10 pd_kd=1.25 stagger_start=false eval_every_episodes=500 hidden=64 lr_schedule=constant ppo_epochs=10|1"
  "spread100_macro_kp6|configs/simple_spread_100_macro.conf|2000000|waypoint_radius=0.5 log_std_init=0 max_macro_steps=5 comm_hold_steps=5 reach_tolerance=0.01 pd_kp=6 pd_kd=1 stagger_start=false eval_every_episodes=500 hidden=64 lr_schedule=constant ppo_epochs=10|1"
  # exploration noise: a waypoint's noise is held for 5 steps
  "spread100_macro_ent0|configs/simple_spread_100_macro.conf|2000000|waypoint_radius=0.5 log_std_init=0 max_macro_steps=5 comm_hold_steps=5 reach_tolerance=0.01 entropy_coef=0 stagger_start=false eval_every_episodes=500 hidden=64 lr_schedule=constant ppo_epochs=10|1"
  "spread100_macro_lstd-1|configs/simple_spread_100_macro.conf|2000000|waypoint_radius=0.5 max_macro_steps=5 comm_hold_steps=5 reach_tolerance=0.01 log_std_init=-1 stagger_start=false eval_every_episodes=500 hidden=64 lr_schedule=constant ppo_epochs=10|1"
  "spread100_macro_g0.95|configs/simple_spread_100_macro.conf|2000000|waypoint_radius=0.5 log_std_init=0 max_macro_steps=5 comm_hold_steps=5 reach_tolerance=0.01 gamma=0.95 stagger_start=false eval_every_episodes=500 hidden=64 lr_schedule=constant ppo_epochs=10|1"
  "spread100_macro_lstd-1.5|configs/simple_spread_100_macro.conf|2000000|waypoint_radius=0.5 max_macro_steps=5 comm_hold_steps=5 reach_tolerance=0.01 log_std_init=-1.5 stagger_start=false eval_every_episodes=500 hidden=64 lr_schedule=constant ppo_epochs=10|1"
  "spread100_macro_lstd-2|configs/simple_spread_100_macro.conf|2000000|waypoint_radius=0.5 max_macro_steps=5 comm_hold_steps=5 reach_tolerance=0.01 log_std_init=-2 stagger_start=false eval_every_episodes=500 hidden=64 lr_schedule=constant ppo_epochs=10|1"
  # the PD loop whose rest point (pos + 0.3 vel with MPE's damping) reaches the waypoint in one step
  # in the linear region (kp=5 kd=1.5: poles 0 and 0.75, no overshoot), with the lower initial noise
  "spread100_macro_lstd-1_kp5|configs/simple_spread_100_macro.conf|2000000|waypoint_radius=0.5 max_macro_steps=5 comm_hold_steps=5 reach_tolerance=0.01 log_std_init=-1 pd_kp=5 pd_kd=1.5 stagger_start=false eval_every_episodes=500 hidden=64 lr_schedule=constant ppo_epochs=10|1"
  "spread100_macro_lstd-1_r1|configs/simple_spread_100_macro.conf|2000000|max_macro_steps=5 comm_hold_steps=5 reach_tolerance=0.01 log_std_init=-1 waypoint_radius=1 stagger_start=false eval_every_episodes=500 hidden=64 lr_schedule=constant ppo_epochs=10|1"
  # the deadbeat loop with the lower initial noise (kp=20 starts braking 0.2 before the waypoint at
  # full speed, near the time-optimal arrival), with the 0.5 and 1.0 waypoint radii
  "spread100_macro_lstd-1_kp20|configs/simple_spread_100_macro.conf|2000000|waypoint_radius=0.5 max_macro_steps=5 comm_hold_steps=5 reach_tolerance=0.01 log_std_init=-1 pd_kp=20 pd_kd=1.5 stagger_start=false eval_every_episodes=500 hidden=64 lr_schedule=constant ppo_epochs=10|1"
  "spread100_macro_lstd-1_kp20_r1|configs/simple_spread_100_macro.conf|2000000|max_macro_steps=5 comm_hold_steps=5 reach_tolerance=0.01 log_std_init=-1 pd_kp=20 pd_kd=1.5 waypoint_radius=1 stagger_start=false eval_every_episodes=500 hidden=64 lr_schedule=constant ppo_epochs=10|1"
  # the rest-point loop with waypoints up to 1 away: full force until the rest point nears the waypoint
  "spread100_macro_lstd-1_kp5_r1|configs/simple_spread_100_macro.conf|2000000|max_macro_steps=5 comm_hold_steps=5 reach_tolerance=0.01 log_std_init=-1 pd_kp=5 pd_kd=1.5 waypoint_radius=1 stagger_start=false eval_every_episodes=500 hidden=64 lr_schedule=constant ppo_epochs=10|1"
  "spread100_macro_lstd-1_kp5_r0.75|configs/simple_spread_100_macro.conf|2000000|max_macro_steps=5 comm_hold_steps=5 reach_tolerance=0.01 log_std_init=-1 pd_kp=5 pd_kd=1.5 waypoint_radius=0.75 stagger_start=false eval_every_episodes=500 hidden=64 lr_schedule=constant ppo_epochs=10|1"
  "spread100_macro_lstd-1_kp5_r1_h128|configs/simple_spread_100_macro.conf|2000000|max_macro_steps=5 comm_hold_steps=5 reach_tolerance=0.01 log_std_init=-1 pd_kp=5 pd_kd=1.5 waypoint_radius=1 hidden=128 stagger_start=false eval_every_episodes=500 lr_schedule=constant ppo_epochs=10|1"
  # quadratic waypoints (waypoint_mapping=relative_quadratic): far waypoints for
  # the approach, fine ones near the agent
  "spread100_macro_quad_r1|configs/simple_spread_100_macro.conf|2000000|max_macro_steps=5 comm_hold_steps=5 reach_tolerance=0.01 log_std_init=-1 pd_kp=5 pd_kd=1.5 waypoint_mapping=relative_quadratic waypoint_radius=1 stagger_start=false eval_every_episodes=500 hidden=64 lr_schedule=constant ppo_epochs=10|1"
  "spread100_macro_quad_r1.5|configs/simple_spread_100_macro.conf|2000000|max_macro_steps=5 comm_hold_steps=5 reach_tolerance=0.01 log_std_init=-1 pd_kp=5 pd_kd=1.5 waypoint_mapping=relative_quadratic waypoint_radius=1.5 stagger_start=false eval_every_episodes=500 hidden=64 lr_schedule=constant ppo_epochs=10|1"
  "spread100_macro_quad_r1_kp3|configs/simple_spread_100_macro.conf|2000000|max_macro_steps=5 comm_hold_steps=5 reach_tolerance=0.01 log_std_init=-1 waypoint_mapping=relative_quadratic waypoint_radius=1 stagger_start=false eval_every_episodes=500 hidden=64 lr_schedule=constant ppo_epochs=10|1"
  # a learned duration up to 16 steps with a deliberation cost (the lower initial noise): re-plan
  # while approaching, hold long at the landmark
  "spread100_macro_ld16_dc0.02|configs/simple_spread_100_macro.conf|2000000|waypoint_radius=0.5 comm_hold_steps=5 reach_tolerance=0.01 log_std_init=-1 learned_duration=true max_macro_steps=16 decision_cost=0.02 stagger_start=false eval_every_episodes=500 hidden=64 lr_schedule=constant ppo_epochs=10|1"
  "spread100_macro_ld16_dc0.03|configs/simple_spread_100_macro.conf|2000000|waypoint_radius=0.5 comm_hold_steps=5 reach_tolerance=0.01 log_std_init=-1 learned_duration=true max_macro_steps=16 decision_cost=0.03 stagger_start=false eval_every_episodes=500 hidden=64 lr_schedule=constant ppo_epochs=10|1"
  "spread100_macro_ld16_dc0.05|configs/simple_spread_100_macro.conf|2000000|waypoint_radius=0.5 comm_hold_steps=5 reach_tolerance=0.01 log_std_init=-1 learned_duration=true max_macro_steps=16 decision_cost=0.05 stagger_start=false eval_every_episodes=500 hidden=64 lr_schedule=constant ppo_epochs=10|1"
  "spread100_macro_ld8_dc0.03|configs/simple_spread_100_macro.conf|2000000|waypoint_radius=0.5 comm_hold_steps=5 reach_tolerance=0.01 log_std_init=-1 learned_duration=true max_macro_steps=8 decision_cost=0.03 stagger_start=false eval_every_episodes=500 hidden=64 lr_schedule=constant ppo_epochs=10|1"
  # annealing (both to 0 at the budget) for the final precision
  "spread100_macro_lstd-1_lrlin|configs/simple_spread_100_macro.conf|2000000|waypoint_radius=0.5 max_macro_steps=5 comm_hold_steps=5 reach_tolerance=0.01 log_std_init=-1 lr_schedule=linear stagger_start=false eval_every_episodes=500 hidden=64 ppo_epochs=10|1"
  "spread100_macro_lstd-1_entlin|configs/simple_spread_100_macro.conf|2000000|waypoint_radius=0.5 max_macro_steps=5 comm_hold_steps=5 reach_tolerance=0.01 log_std_init=-1 entropy_schedule=linear stagger_start=false eval_every_episodes=500 hidden=64 lr_schedule=constant ppo_epochs=10|1"
  "spread100_macro_lstd-1_kp5_r1_lrlin|configs/simple_spread_100_macro.conf|2000000|max_macro_steps=5 comm_hold_steps=5 reach_tolerance=0.01 log_std_init=-1 pd_kp=5 pd_kd=1.5 waypoint_radius=1 lr_schedule=linear stagger_start=false eval_every_episodes=500 hidden=64 ppo_epochs=10|1"
  "spread100_macro_lstd-1_m4|configs/simple_spread_100_macro.conf|2000000|waypoint_radius=0.5 reach_tolerance=0.01 log_std_init=-1 max_macro_steps=4 comm_hold_steps=4 stagger_start=false eval_every_episodes=500 hidden=64 lr_schedule=constant ppo_epochs=10|1"
  # ... with reaching hardly ever ending a macro-action early (3 seeds; in evaluation 5 of 75 per
  # episode still end on reaching the waypoint at rest: the shipped config has reach_tolerance=1e-9)
  "spread100_macro_m4_rt1e-4|configs/simple_spread_100_macro.conf|2000000|waypoint_radius=0.5 reach_tolerance=0.0001 stagger_start=false max_macro_steps=4 comm_hold_steps=4 eval_every_episodes=500 hidden=64 lr_schedule=constant ppo_epochs=10"
  # 3-seed checks of the shipped config's neighbours (the primitive ones below get as many)
  "spread100_macro_m4_r0.75|configs/simple_spread_100_macro.conf|2000000|waypoint_radius=0.75 stagger_start=false max_macro_steps=4 comm_hold_steps=4 eval_every_episodes=500 hidden=64 lr_schedule=constant ppo_epochs=10"
  "spread100_macro_m4_kp5_r1|configs/simple_spread_100_macro.conf|2000000|pd_kp=5 pd_kd=1.5 waypoint_radius=1 stagger_start=false max_macro_steps=4 comm_hold_steps=4 eval_every_episodes=500 hidden=64 lr_schedule=constant ppo_epochs=10"
  "spread100_macro_m4_g0.95|configs/simple_spread_100_macro.conf|2000000|waypoint_radius=0.5 gamma=0.95 stagger_start=false max_macro_steps=4 comm_hold_steps=4 eval_every_episodes=500 hidden=64 lr_schedule=constant ppo_epochs=10"
  # constant batches that are whole waves per worker (2 workers x 8 envs x 100 steps = 1,600): the
  # growing batch's shares (e.g. 1,200 of a 2,400 batch) are not, and with every macro-action 4
  # steps the envs end their episodes in the same decision round, so each worker handed in whole
  # waves past its share and the excess aged past max_policy_lag (lag 2-4, 7.5% stale; the
  # pacing below episode granularity, docs/architecture.md)
  "spread100_macro_m4_r0.75_b3200|configs/simple_spread_100_macro.conf|2000000|waypoint_radius=0.75 batch_size=3200 batch_size_end=0 stagger_start=false max_macro_steps=4 comm_hold_steps=4 eval_every_episodes=500 hidden=64 lr_schedule=constant ppo_epochs=10"
  "spread100_macro_m4_r0.75_b4800|configs/simple_spread_100_macro.conf|2000000|waypoint_radius=0.75 batch_size=4800 batch_size_end=0 stagger_start=false max_macro_steps=4 comm_hold_steps=4 eval_every_episodes=500 hidden=64 lr_schedule=constant ppo_epochs=10"
  # the avoidance push on the shipped 4-step config (collisions are a cost, not in the
  # score; the push keeps agents off landmarks closer than 2 x size + avoid_radius)
  "spread100_macro_m4_noavoid|configs/simple_spread_100_macro.conf|2000000|avoid_radius=0 stagger_start=false max_macro_steps=4 comm_hold_steps=4 eval_every_episodes=500 hidden=64 lr_schedule=constant ppo_epochs=10|1"
  "spread100_macro_m4_avoid0.05|configs/simple_spread_100_macro.conf|2000000|avoid_radius=0.05 stagger_start=false max_macro_steps=4 comm_hold_steps=4 eval_every_episodes=500 hidden=64 lr_schedule=constant ppo_epochs=10|1"
  # the min_time controller (full force, full braking, stops on the waypoint)
  "spread100_macro_mt|configs/simple_spread_100_macro.conf|2000000|controller=min_time stagger_start=false max_macro_steps=4 comm_hold_steps=4 eval_every_episodes=500 hidden=64 lr_schedule=constant ppo_epochs=10|1"
  # ... which lands exactly on its waypoint, so reach_tolerance 1e-9 ended macro-actions early (3.5
  # steps in training): with reach_tolerance=0 (new: reaching never ends one) every one is 4 steps
  "spread100_macro_mt_rt0|configs/simple_spread_100_macro.conf|2000000|controller=min_time reach_tolerance=0 stagger_start=false max_macro_steps=4 comm_hold_steps=4 eval_every_episodes=500 hidden=64 lr_schedule=constant ppo_epochs=10|1"
  # GAE's lambda applies per macro-action (lambda 0.95 over 4-step macro-actions is
  # 0.987 per primitive step); minibatches; clipping. Primitive: the same lambdas.
  # stagger_start (new): the agents' 4-step macro-actions re-plan at different steps
  "spread100_macro_stagger|configs/simple_spread_100_macro.conf|2000000|stagger_start=true max_macro_steps=4 comm_hold_steps=4 eval_every_episodes=500 hidden=64 lr_schedule=constant ppo_epochs=10"
  # ... with 5-step caps (first macro-actions 5, 4, 3: every duration >= 4 on average)
  "spread100_macro_stagger_m5|configs/simple_spread_100_macro.conf|2000000|stagger_start=true max_macro_steps=5 comm_hold_steps=5 eval_every_episodes=500 hidden=64 lr_schedule=constant ppo_epochs=10"
  # ... with the evaluation grid of the shipped configs (every 200 episodes), 3 seeds
  "spread100_macro_stagger_m5_e200|configs/simple_spread_100_macro.conf|2000000|stagger_start=true max_macro_steps=5 comm_hold_steps=5 hidden=64 lr_schedule=constant ppo_epochs=10"
  "spread100_macro_gae0.8|configs/simple_spread_100_macro.conf|2000000|gae_lambda=0.8 stagger_start=false max_macro_steps=4 comm_hold_steps=4 eval_every_episodes=500 hidden=64 lr_schedule=constant ppo_epochs=10|1"
  "spread100_macro_gae0.9|configs/simple_spread_100_macro.conf|2000000|gae_lambda=0.9 stagger_start=false max_macro_steps=4 comm_hold_steps=4 eval_every_episodes=500 hidden=64 lr_schedule=constant ppo_epochs=10|1"
  "spread100_macro_mb4|configs/simple_spread_100_macro.conf|2000000|num_minibatches=4 stagger_start=false max_macro_steps=4 comm_hold_steps=4 eval_every_episodes=500 hidden=64 lr_schedule=constant ppo_epochs=10|1"
  "spread100_macro_clip0.3|configs/simple_spread_100_macro.conf|2000000|clip=0.3 stagger_start=false max_macro_steps=4 comm_hold_steps=4 eval_every_episodes=500 hidden=64 lr_schedule=constant ppo_epochs=10|1"
  # the learning-rate schedule that gave primitive its last 0.012 (linear to 0 at the
  # budget), the width, entropy, epochs and initial noise on the shipped 4-step config, 3 seeds each
  "spread100_macro_lrlin|configs/simple_spread_100_macro.conf|2000000|lr_schedule=linear hidden=64 ppo_epochs=10"
  "spread100_macro_lr1e-3_lrlin|configs/simple_spread_100_macro.conf|2000000|lr=1e-3 critic_lr=1e-3 lr_schedule=linear hidden=64 ppo_epochs=10"
  "spread100_macro_h128|configs/simple_spread_100_macro.conf|2000000|hidden=128 lr_schedule=constant ppo_epochs=10"
  "spread100_macro_ent0.005|configs/simple_spread_100_macro.conf|2000000|entropy_coef=0.005 hidden=64 lr_schedule=constant ppo_epochs=10"
  "spread100_macro_e5|configs/simple_spread_100_macro.conf|2000000|ppo_epochs=5 hidden=64 lr_schedule=constant"
  "spread100_macro_lstd-0.5|configs/simple_spread_100_macro.conf|2000000|log_std_init=-0.5 hidden=64 lr_schedule=constant ppo_epochs=10"
  # ... the best two (linear schedule, width 128) together, with fewer epochs, wider, deeper
  "spread100_macro_h128_lrlin|configs/simple_spread_100_macro.conf|2000000|hidden=128 lr_schedule=linear ppo_epochs=10"
  "spread100_macro_h128_lrlin_e5|configs/simple_spread_100_macro.conf|2000000|hidden=128 lr_schedule=linear ppo_epochs=5"
  "spread100_macro_h256_lrlin|configs/simple_spread_100_macro.conf|2000000|hidden=256 lr_schedule=linear ppo_epochs=10"
  "spread100_macro_h128_l3_lrlin|configs/simple_spread_100_macro.conf|2000000|hidden=128 layers=3 lr_schedule=linear ppo_epochs=10"
  "spread100_macro_lrlin_e5|configs/simple_spread_100_macro.conf|2000000|lr_schedule=linear ppo_epochs=5 hidden=64"
  # ... around the best (width 128, linear schedule, 5 epochs): 3 epochs, one minibatch, a larger
  # learning rate, larger late batches
  "spread100_macro_h128_lrlin_e3|configs/simple_spread_100_macro.conf|2000000|hidden=128 lr_schedule=linear ppo_epochs=3"
  "spread100_macro_h128_lrlin_e5_mb1|configs/simple_spread_100_macro.conf|2000000|hidden=128 lr_schedule=linear ppo_epochs=5 num_minibatches=1"
  "spread100_macro_h128_lrlin_e5_lr1e-3|configs/simple_spread_100_macro.conf|2000000|hidden=128 lr_schedule=linear ppo_epochs=5 lr=1e-3 critic_lr=1e-3"
  "spread100_macro_h128_lrlin_e5_bend14400|configs/simple_spread_100_macro.conf|2000000|hidden=128 lr_schedule=linear ppo_epochs=5 batch_size_end=14400"
  # ... with the earlier single-seed gains (a weaker avoidance push, GAE lambda 0.9), 6 epochs,
  # less entropy
  "spread100_macro_h128_lrlin_e5_avoid0.05|configs/simple_spread_100_macro.conf|2000000|hidden=128 lr_schedule=linear ppo_epochs=5 avoid_radius=0.05"
  "spread100_macro_h128_lrlin_e5_gae0.9|configs/simple_spread_100_macro.conf|2000000|hidden=128 lr_schedule=linear ppo_epochs=5 gae_lambda=0.9"
  "spread100_macro_h128_lrlin_e6|configs/simple_spread_100_macro.conf|2000000|hidden=128 lr_schedule=linear ppo_epochs=6"
  "spread100_macro_h128_lrlin_e5_ent0.005|configs/simple_spread_100_macro.conf|2000000|hidden=128 lr_schedule=linear ppo_epochs=5 entropy_coef=0.005"
  # ... with the episode's time observed, the agent id in the actor's input, a faster critic
  "spread100_macro_h128_lrlin_e5_time|configs/simple_spread_100_macro.conf|2000000|hidden=128 lr_schedule=linear ppo_epochs=5 observe_time=on"
  "spread100_macro_h128_lrlin_e5_agentid|configs/simple_spread_100_macro.conf|2000000|hidden=128 lr_schedule=linear ppo_epochs=5 actor_agent_id=true"
  "spread100_macro_h128_lrlin_e5_clr1.5e-3|configs/simple_spread_100_macro.conf|2000000|hidden=128 lr_schedule=linear ppo_epochs=5 critic_lr=1.5e-3"
  # ... on the shipped config: smaller policy steps (clip 0.15, a KL stop at 0.01),
  # less initial noise, waypoints up to 1 away
  "spread100_macro_s18_clip0.15|configs/simple_spread_100_macro.conf|2000000|clip=0.15"
  "spread100_macro_s18_tkl0.01|configs/simple_spread_100_macro.conf|2000000|target_kl=0.01"
  "spread100_macro_s18_lstd-1.5|configs/simple_spread_100_macro.conf|2000000|log_std_init=-1.5"
  "spread100_macro_s18_r1|configs/simple_spread_100_macro.conf|2000000|waypoint_radius=1"
  # primitive's own axes for the same tuning budget as macro's (macro had 58 spread_100
  # configs, primitive 22): clipping, entropy, learning rates (actor and critic), batch, epochs,
  # width, depth, activation, GAE, KL stop, gradient norm, value-loss settings, agent id, feature
  # norm, observed time, envs, entropy schedule, gamma, policy lag; seed 1 each
  "spread100_primitive_clip0.1|configs/simple_spread_100_primitive.conf|2000000|clip=0.1 hidden=64|1"
  "spread100_primitive_clip0.3|configs/simple_spread_100_primitive.conf|2000000|clip=0.3 hidden=64|1"
  "spread100_primitive_ent0.005|configs/simple_spread_100_primitive.conf|2000000|entropy_coef=0.005 hidden=64|1"
  "spread100_primitive_ent0.02|configs/simple_spread_100_primitive.conf|2000000|entropy_coef=0.02 hidden=64|1"
  "spread100_primitive_lr1.5e-3|configs/simple_spread_100_primitive.conf|2000000|lr=1.5e-3 critic_lr=1.5e-3 hidden=64|1"
  "spread100_primitive_lr5e-4|configs/simple_spread_100_primitive.conf|2000000|lr=5e-4 critic_lr=5e-4 hidden=64|1"
  "spread100_primitive_lr2e-3_lrlin|configs/simple_spread_100_primitive.conf|2000000|lr=2e-3 critic_lr=2e-3 hidden=64|1"
  "spread100_primitive_clr2e-3|configs/simple_spread_100_primitive.conf|2000000|critic_lr=2e-3 hidden=64|1"
  "spread100_primitive_clr5e-4|configs/simple_spread_100_primitive.conf|2000000|critic_lr=5e-4 hidden=64|1"
  "spread100_primitive_b2400|configs/simple_spread_100_primitive.conf|2000000|batch_size=2400 hidden=64|1"
  "spread100_primitive_b4800|configs/simple_spread_100_primitive.conf|2000000|batch_size=4800 hidden=64|1"
  "spread100_primitive_bgrow_lrlin|configs/simple_spread_100_primitive.conf|2000000|batch_size_end=9600 hidden=64|1"
  "spread100_primitive_e7|configs/simple_spread_100_primitive.conf|2000000|ppo_epochs=7 hidden=64|1"
  "spread100_primitive_e12|configs/simple_spread_100_primitive.conf|2000000|ppo_epochs=12 hidden=64|1"
  "spread100_primitive_h96|configs/simple_spread_100_primitive.conf|2000000|hidden=96|1"
  "spread100_primitive_l3|configs/simple_spread_100_primitive.conf|2000000|layers=3 hidden=64|1"
  "spread100_primitive_relu|configs/simple_spread_100_primitive.conf|2000000|activation=relu hidden=64|1"
  "spread100_primitive_gae0.97|configs/simple_spread_100_primitive.conf|2000000|gae_lambda=0.97 hidden=64|1"
  "spread100_primitive_gae0.85|configs/simple_spread_100_primitive.conf|2000000|gae_lambda=0.85 hidden=64|1"
  "spread100_primitive_tkl0.02|configs/simple_spread_100_primitive.conf|2000000|target_kl=0.02 hidden=64|1"
  "spread100_primitive_gn0.5|configs/simple_spread_100_primitive.conf|2000000|max_grad_norm=0.5 hidden=64|1"
  "spread100_primitive_gn1|configs/simple_spread_100_primitive.conf|2000000|max_grad_norm=1 hidden=64|1"
  "spread100_primitive_noclipv|configs/simple_spread_100_primitive.conf|2000000|clip_value_loss=false hidden=64|1"
  "spread100_primitive_nohuber|configs/simple_spread_100_primitive.conf|2000000|use_huber=false hidden=64|1"
  "spread100_primitive_novn|configs/simple_spread_100_primitive.conf|2000000|use_valuenorm=false hidden=64|1"
  "spread100_primitive_agentid|configs/simple_spread_100_primitive.conf|2000000|actor_agent_id=true hidden=64|1"
  "spread100_primitive_nofn|configs/simple_spread_100_primitive.conf|2000000|feature_norm=false hidden=64|1"
  "spread100_primitive_time|configs/simple_spread_100_primitive.conf|2000000|observe_time=on hidden=64|1"
  "spread100_primitive_n16|configs/simple_spread_100_primitive.conf|2000000|num_envs=16 hidden=64|1"
  "spread100_primitive_lrlin_entlin|configs/simple_spread_100_primitive.conf|2000000|entropy_schedule=linear hidden=64|1"
  "spread100_primitive_g0.85|configs/simple_spread_100_primitive.conf|2000000|gamma=0.85 hidden=64|1"
  "spread100_primitive_lag2|configs/simple_spread_100_primitive.conf|2000000|max_policy_lag=2 hidden=64|1"
  # ... and 3 seeds of the best of them (a critic learning rate of 2e-3, from the first half)
  "spread100_primitive_3s_clr2e-3|configs/simple_spread_100_primitive.conf|2000000|critic_lr=2e-3 hidden=64"
  # ... and of width 96 (the best single seed, 0.948): 0.943 against 0.940 over 3 x 1,000
  # episodes, shipped now (its 3 seeds are spread100_primitive's)
  "spread100_primitive_gae0.99|configs/simple_spread_100_primitive.conf|2000000|gae_lambda=0.99 eval_every_episodes=500 hidden=64|1"
  "spread100_primitive_gae0.9|configs/simple_spread_100_primitive.conf|2000000|gae_lambda=0.9 eval_every_episodes=500 hidden=64|1"
  # primitive over the hyperparameter axes the macro sweep covered (batch, learning rate,
  # epochs, noise, annealing, width)
  "spread100_primitive_b3200|configs/simple_spread_100_primitive.conf|2000000|lr_schedule=constant batch_size=3200 eval_every_episodes=500 hidden=64|1"
  "spread100_primitive_bgrow|configs/simple_spread_100_primitive.conf|2000000|lr_schedule=constant batch_size_end=9600 eval_every_episodes=500 hidden=64|1"
  "spread100_primitive_lr2e-3|configs/simple_spread_100_primitive.conf|2000000|lr_schedule=constant lr=2e-3 critic_lr=2e-3 eval_every_episodes=500 hidden=64|1"
  "spread100_primitive_e5|configs/simple_spread_100_primitive.conf|2000000|lr_schedule=constant ppo_epochs=5 eval_every_episodes=500 hidden=64|1"
  "spread100_primitive_ent0|configs/simple_spread_100_primitive.conf|2000000|lr_schedule=constant entropy_coef=0 eval_every_episodes=500 hidden=64|1"
  "spread100_primitive_lstd-1|configs/simple_spread_100_primitive.conf|2000000|lr_schedule=constant log_std_init=-1 eval_every_episodes=500 hidden=64|1"
  "spread100_primitive_lrlin|configs/simple_spread_100_primitive.conf|2000000|lr_schedule=linear eval_every_episodes=500 hidden=64|1"
  "spread100_primitive_entlin|configs/simple_spread_100_primitive.conf|2000000|lr_schedule=constant entropy_schedule=linear eval_every_episodes=500 hidden=64|1"
  "spread100_primitive_h128|configs/simple_spread_100_primitive.conf|2000000|lr_schedule=constant hidden=128 eval_every_episodes=500|1"
  "spread100_primitive_g0.95_lr1e-3|configs/simple_spread_100_primitive.conf|2000000|lr_schedule=constant gamma=0.95 eval_every_episodes=500 hidden=64|1"
  # 3-seed checks of the primitive config's neighbours (as many as the macro ones)
  "spread100_primitive_3s_lrlin|configs/simple_spread_100_primitive.conf|2000000|lr_schedule=linear eval_every_episodes=500 hidden=64"
  "spread100_primitive_3s_lr7e-4|configs/simple_spread_100_primitive.conf|2000000|lr_schedule=constant lr=7e-4 critic_lr=7e-4 eval_every_episodes=500 hidden=64"
  "spread100_primitive_3s_g0.95|configs/simple_spread_100_primitive.conf|2000000|lr_schedule=constant gamma=0.95 eval_every_episodes=500 hidden=64"
  "spread_n6_50_primitive|configs/simple_spread_n6_50_primitive.conf|2000000|"
  # the shipped config (constant learning rates)
  "spread_n6_50_primitive_s18|configs/simple_spread_n6_50_primitive.conf|2000000|lr_schedule=constant"
  "spread_n6_50_macro|configs/simple_spread_n6_50_macro.conf|2000000|"
  # the config shipped before the current one (5-step holds, width 64, 10 epochs, constant rates), 3 seeds
  "spread_n6_50_macro_s17|configs/simple_spread_n6_50_macro.conf|2000000|max_macro_steps=5 comm_hold_steps=5 reach_tolerance=0.01 log_std_init=0 waypoint_radius=0.5 hidden=64 ppo_epochs=10 lr_schedule=constant"
  "spread_n6_50_primitive_g0.9|configs/simple_spread_n6_50_primitive.conf|2000000|gamma=0.9 lr_schedule=constant|1"
  "spread_n6_50_macro_learned8|configs/simple_spread_n6_50_macro.conf|2000000|learned_duration=true max_macro_steps=8 comm_hold_steps=5 reach_tolerance=0.01 log_std_init=0 waypoint_radius=0.5 hidden=64 ppo_epochs=10 lr_schedule=constant|1"
  "spread_n6_50_primitive_e15|configs/simple_spread_n6_50_primitive.conf|2000000|ppo_epochs=15 gamma=0.9 lr_schedule=constant|1"
  "spread_n6_50_macro_wp|configs/simple_spread_n6_50_macro.conf|2000000|observe_waypoints=on max_macro_steps=5 comm_hold_steps=5 reach_tolerance=0.01 log_std_init=0 waypoint_radius=0.5 hidden=64 ppo_epochs=10 lr_schedule=constant|1"
  "spread_n6_50_primitive_mb2|configs/simple_spread_n6_50_primitive.conf|2000000|num_minibatches=2 gamma=0.9 lr_schedule=constant|1"
  "spread_n6_50_macro_learned8_dc0.05|configs/simple_spread_n6_50_macro.conf|2000000|learned_duration=true max_macro_steps=8 decision_cost=0.05 comm_hold_steps=5 reach_tolerance=0.01 log_std_init=0 waypoint_radius=0.5 hidden=64 ppo_epochs=10 lr_schedule=constant|1"
  # the lower initial noise of the other tasks' findings
  "spread_n6_50_macro_lstd-1|configs/simple_spread_n6_50_macro.conf|2000000|log_std_init=-1 max_macro_steps=5 comm_hold_steps=5 reach_tolerance=0.01 waypoint_radius=0.5 hidden=64 ppo_epochs=10 lr_schedule=constant|1"
  # spread_100's shipped macro settings (holds never ended early, the lower noise,
  # waypoints up to 0.75, width 128, 5 epochs, the linear schedule) with 5-step caps are shipped
  # now (their 3 seeds are spread_n6_50_macro's); the last three alone
  # ... with 4-step caps as on spread_100: 50 steps in 4-step holds end in a 2-step flush (3.85
  # steps per macro-action, under the duration target), so the shipped config holds 5
  "spread_n6_50_macro_m4|configs/simple_spread_n6_50_macro.conf|2000000|max_macro_steps=4 comm_hold_steps=4"
  "spread_n6_50_macro_h128_lrlin_e5|configs/simple_spread_n6_50_macro.conf|2000000|hidden=128 ppo_epochs=5 lr_schedule=linear max_macro_steps=5 comm_hold_steps=5 reach_tolerance=0.01 log_std_init=0 waypoint_radius=0.5|1"
  "reference100_primitive|configs/simple_reference_100_primitive.conf|2000000|"
  # an earlier shipped config (width 64), 3 seeds
  "reference100_primitive_s16|configs/simple_reference_100_primitive.conf|2000000|hidden=64"
  "reference100_macro|configs/simple_reference_100_macro.conf|2000000|"
  # an earlier shipped config (Gaussian comm, macro-actions ended on reaching), 3 seeds
  "reference100_macro_s16|configs/simple_reference_100_macro.conf|2000000|comm_head=gaussian end_on_comm_change=false reach_tolerance=0.01"
  # an older shipped config (the default initial noise), 3 seeds
  "reference100_macro_lstd0|configs/simple_reference_100_macro.conf|2000000|log_std_init=0 comm_head=gaussian end_on_comm_change=false reach_tolerance=0.01"
  "reference100_primitive_g0.95|configs/simple_reference_100_primitive.conf|2000000|gamma=0.95 ppo_epochs=15 hidden=64|1"
  "reference100_macro_learned8|configs/simple_reference_100_macro.conf|2000000|log_std_init=0 learned_duration=true max_macro_steps=8 comm_head=gaussian end_on_comm_change=false reach_tolerance=0.01|1"
  # (the config trained 15 epochs before the sweep: an "e15" variant was a second run of its seed
  # 1, kept as a measure of run-to-run noise (e15_rerun); e10 won and is shipped)
  "reference100_primitive_e15|configs/simple_reference_100_primitive.conf|2000000|ppo_epochs=15 hidden=64|1"
  "reference100_primitive_e15_rerun|configs/simple_reference_100_primitive.conf|2000000|ppo_epochs=15 hidden=64|1"
  "reference100_macro_wp|configs/simple_reference_100_macro.conf|2000000|log_std_init=0 observe_waypoints=on comm_head=gaussian end_on_comm_change=false reach_tolerance=0.01|1"
  "reference100_primitive_mb2|configs/simple_reference_100_primitive.conf|2000000|num_minibatches=2 ppo_epochs=15 hidden=64|1"
  "reference100_macro_catcomm|configs/simple_reference_100_macro.conf|2000000|log_std_init=0 comm_head=categorical end_on_comm_change=false reach_tolerance=0.01|1"
  # spread_100's findings (the lower initial noise, log_std_init=-1: shipped, its 3
  # seeds are reference100_macro's; with 4-step holds and waypoints up to 0.75)
  "reference100_macro_lstd-1_catcomm|configs/simple_reference_100_macro.conf|2000000|log_std_init=-1 comm_head=categorical end_on_comm_change=false reach_tolerance=0.01|1"
  # a macro-action also ends when the heard comm changes (end_on_comm_change)
  "reference100_macro_ecc|configs/simple_reference_100_macro.conf|2000000|end_on_comm_change=true comm_head=gaussian reach_tolerance=0.01|1"
  "reference100_macro_catcomm_ecc|configs/simple_reference_100_macro.conf|2000000|comm_head=categorical end_on_comm_change=true reach_tolerance=0.01|1"
  # ... and with reaching ending one (reach_tolerance 0.01) but longer caps
  "reference100_macro_catcomm_ecc_m6|configs/simple_reference_100_macro.conf|2000000|comm_head=categorical end_on_comm_change=true max_macro_steps=6 reach_tolerance=0.01|1"
  "reference100_macro_catcomm_ecc_m8|configs/simple_reference_100_macro.conf|2000000|comm_head=categorical end_on_comm_change=true max_macro_steps=8 reach_tolerance=0.01|1"
  # primitive over the axes of the spread_100 sweeps (macro had 22 reference_100 runs,
  # primitive 7): learning rate and its schedule, batch, entropy, GAE, width, clipping, envs, epochs
  "reference100_primitive_lr1e-3|configs/simple_reference_100_primitive.conf|2000000|lr=1e-3 critic_lr=1e-3 hidden=64|1"
  "reference100_primitive_lrlin|configs/simple_reference_100_primitive.conf|2000000|lr_schedule=linear hidden=64|1"
  "reference100_primitive_lr1e-3_lrlin|configs/simple_reference_100_primitive.conf|2000000|lr=1e-3 critic_lr=1e-3 lr_schedule=linear hidden=64|1"
  "reference100_primitive_b1600|configs/simple_reference_100_primitive.conf|2000000|batch_size=1600 hidden=64|1"
  "reference100_primitive_b6400|configs/simple_reference_100_primitive.conf|2000000|batch_size=6400 hidden=64|1"
  "reference100_primitive_ent0.005|configs/simple_reference_100_primitive.conf|2000000|entropy_coef=0.005 hidden=64|1"
  "reference100_primitive_gae0.9|configs/simple_reference_100_primitive.conf|2000000|gae_lambda=0.9 hidden=64|1"
  "reference100_primitive_gae0.99|configs/simple_reference_100_primitive.conf|2000000|gae_lambda=0.99 hidden=64"
  "reference100_primitive_clip0.1|configs/simple_reference_100_primitive.conf|2000000|clip=0.1 hidden=64|1"
  "reference100_primitive_n8|configs/simple_reference_100_primitive.conf|2000000|num_envs=8 hidden=64|1"
  "reference100_primitive_e5|configs/simple_reference_100_primitive.conf|2000000|ppo_epochs=5 hidden=64|1"
  "reference100_macro_lstd-2|configs/simple_reference_100_macro.conf|2000000|log_std_init=-2 comm_head=gaussian end_on_comm_change=false reach_tolerance=0.01|1"
  # ... the categorical comm head with the lower noise, reaching never ending a macro-action early
  # (every one 5 steps, in evaluation too), 3 seeds
  # spread_100's findings (width 128, linear schedule) and faster early learning (the
  # env steps to 0.7: a larger learning rate, smaller batches, more entropy for the comm head), 3 seeds
  "reference100_macro_h128|configs/simple_reference_100_macro.conf|2000000|hidden=128"
  "reference100_macro_h128_lrlin|configs/simple_reference_100_macro.conf|2000000|hidden=128 lr_schedule=linear"
  "reference100_macro_lr1e-3|configs/simple_reference_100_macro.conf|2000000|lr=1e-3 critic_lr=1e-3"
  "reference100_macro_b1600|configs/simple_reference_100_macro.conf|2000000|batch_size=1600"
  "reference100_macro_ent0.02|configs/simple_reference_100_macro.conf|2000000|entropy_coef=0.02"
  "reference100_macro_lstd-1_catcomm_rt|configs/simple_reference_100_macro.conf|2000000|log_std_init=-1 comm_head=categorical reach_tolerance=1e-9 end_on_comm_change=false"
  "reference100_macro_spread16|configs/simple_reference_100_macro.conf|2000000|log_std_init=-1 max_macro_steps=4 comm_hold_steps=4 reach_tolerance=1e-9 waypoint_radius=0.75 comm_head=gaussian end_on_comm_change=false|1"
  # the 25-step comm tasks (their primitive runs and the shipped macro ones are docs/results.md's,
  # in docs/data/results_runs.json): the categorical comm head, with the default
  # noise; each names what it changes from the configs shipped since then
  "reference_macro_catcomm|configs/simple_reference_macro.conf|2000000|log_std_init=0"
  "speaker_listener_macro_catcomm|configs/simple_speaker_listener_macro.conf|2000000|comm_head=categorical log_std_init=0 end_on_comm_change=false"
  # with the lower initial noise of the long-horizon findings (reference: shipped since,
  # so its row is the shipped config's run by the binary before)
  "reference_macro_catcomm_lstd-1|configs/simple_reference_macro.conf|2000000|"
  "speaker_listener_macro_catcomm_lstd-1|configs/simple_speaker_listener_macro.conf|2000000|comm_head=categorical end_on_comm_change=false"
  # event-driven termination, the MacDec-POMDP condition: a listener's macro-action ends
  # when the comm it hears changes (its first one is chosen before the speaker's first word);
  # speaker_listener_macro_lstd-1_ecc is the config shipped since then (its rows here are of the
  # binary that chose it)
  "speaker_listener_macro_catcomm_lstd-1_ecc|configs/simple_speaker_listener_macro.conf|2000000|comm_head=categorical"
  "speaker_listener_macro_lstd-1_ecc|configs/simple_speaker_listener_macro.conf|2000000|"
  "reference_macro_catcomm_lstd-1_ecc|configs/simple_reference_macro.conf|2000000|end_on_comm_change=true|1"
  # primitive's share of the tuning budget: single-seed variants
  # of the shipped primitive configs over their own axes, then 3-seed checks of the best
  "reference100_primitive_h128_lrlin|configs/simple_reference_100_primitive.conf|2000000|lr_schedule=linear|1"
  "reference100_primitive_h128_lr1e-3|configs/simple_reference_100_primitive.conf|2000000|lr=1e-3 critic_lr=1e-3|1"
  "reference100_primitive_h128_ent0.02|configs/simple_reference_100_primitive.conf|2000000|entropy_coef=0.02"
  "reference100_primitive_h128_lrlin_ent0.02|configs/simple_reference_100_primitive.conf|2000000|lr_schedule=linear entropy_coef=0.02|1"
  "reference100_primitive_h128_ent0.005|configs/simple_reference_100_primitive.conf|2000000|entropy_coef=0.005|1"
  "reference100_primitive_h128_gae0.9|configs/simple_reference_100_primitive.conf|2000000|gae_lambda=0.9|1"
  "reference100_primitive_h128_clip0.3|configs/simple_reference_100_primitive.conf|2000000|clip=0.3|1"
  "reference100_primitive_h128_e15|configs/simple_reference_100_primitive.conf|2000000|ppo_epochs=15|1"
  "reference100_primitive_h128_e5|configs/simple_reference_100_primitive.conf|2000000|ppo_epochs=5|1"
  "reference100_primitive_h128_b1600|configs/simple_reference_100_primitive.conf|2000000|batch_size=1600|1"
  "reference100_primitive_h256|configs/simple_reference_100_primitive.conf|2000000|hidden=256|1"
  "reference100_primitive_h128_agentid|configs/simple_reference_100_primitive.conf|2000000|actor_agent_id=true|1"
  "spread_n6_50_primitive_h128|configs/simple_spread_n6_50_primitive.conf|2000000|hidden=128 lr_schedule=constant|1"
  # (spread_n6_50_primitive_lrlin, 3 seeds: shipped since, its runs are spread_n6_50_primitive's)
  "spread_n6_50_primitive_h128_lrlin|configs/simple_spread_n6_50_primitive.conf|2000000|hidden=128 lr_schedule=linear|1"
  "spread_n6_50_primitive_lr1e-3|configs/simple_spread_n6_50_primitive.conf|2000000|lr=1e-3 critic_lr=1e-3 lr_schedule=constant|1"
  "spread_n6_50_primitive_b3200|configs/simple_spread_n6_50_primitive.conf|2000000|batch_size=3200 lr_schedule=constant|1"
  "spread_n6_50_primitive_e5|configs/simple_spread_n6_50_primitive.conf|2000000|ppo_epochs=5 lr_schedule=constant|1"
  "spread100_primitive_h96_clip0.1|configs/simple_spread_100_primitive.conf|2000000|clip=0.1"
  "spread100_primitive_h96_clip0.15|configs/simple_spread_100_primitive.conf|2000000|clip=0.15|1"
  "spread100_primitive_h96_clip0.25|configs/simple_spread_100_primitive.conf|2000000|clip=0.25|1"
  "spread100_primitive_h96_clip0.3|configs/simple_spread_100_primitive.conf|2000000|clip=0.3|1"
  "spread100_primitive_h96_ent0|configs/simple_spread_100_primitive.conf|2000000|entropy_coef=0|1"
  "spread100_primitive_h96_ent0.005|configs/simple_spread_100_primitive.conf|2000000|entropy_coef=0.005|1"
  "spread100_primitive_h96_ent0.02|configs/simple_spread_100_primitive.conf|2000000|entropy_coef=0.02|1"
  "spread100_primitive_h96_lr7e-4|configs/simple_spread_100_primitive.conf|2000000|lr=7e-4 critic_lr=7e-4|1"
  "spread100_primitive_h96_lr1.5e-3|configs/simple_spread_100_primitive.conf|2000000|lr=1.5e-3 critic_lr=1.5e-3"
  "spread100_primitive_h96_lr2e-3|configs/simple_spread_100_primitive.conf|2000000|lr=2e-3 critic_lr=2e-3|1"
  "spread100_primitive_h96_clr5e-4|configs/simple_spread_100_primitive.conf|2000000|critic_lr=5e-4|1"
  "spread100_primitive_h96_clr2e-3|configs/simple_spread_100_primitive.conf|2000000|critic_lr=2e-3|1"
  "spread100_primitive_h96_alr1.5e-3|configs/simple_spread_100_primitive.conf|2000000|lr=1.5e-3|1"
  "spread100_primitive_h96_b800|configs/simple_spread_100_primitive.conf|2000000|batch_size=800|1"
  "spread100_primitive_h96_b2400|configs/simple_spread_100_primitive.conf|2000000|batch_size=2400"
  "spread100_primitive_h96_b3200|configs/simple_spread_100_primitive.conf|2000000|batch_size=3200|1"
  "spread100_primitive_h96_bgrow4800|configs/simple_spread_100_primitive.conf|2000000|batch_size_end=4800|1"
  "spread100_primitive_h96_e5|configs/simple_spread_100_primitive.conf|2000000|ppo_epochs=5|1"
  "spread100_primitive_h96_e7|configs/simple_spread_100_primitive.conf|2000000|ppo_epochs=7|1"
  "spread100_primitive_h96_e15|configs/simple_spread_100_primitive.conf|2000000|ppo_epochs=15|1"
  "spread100_primitive_h96_mb2|configs/simple_spread_100_primitive.conf|2000000|num_minibatches=2"
  "spread100_primitive_h96_mb4|configs/simple_spread_100_primitive.conf|2000000|num_minibatches=4|1"
  "spread100_primitive_w80|configs/simple_spread_100_primitive.conf|2000000|hidden=80|1"
  "spread100_primitive_w112|configs/simple_spread_100_primitive.conf|2000000|hidden=112|1"
  "spread100_primitive_w128|configs/simple_spread_100_primitive.conf|2000000|hidden=128|1"
  "spread100_primitive_w160|configs/simple_spread_100_primitive.conf|2000000|hidden=160|1"
  "spread100_primitive_h96_l3|configs/simple_spread_100_primitive.conf|2000000|layers=3|1"
  "spread100_primitive_h96_relu|configs/simple_spread_100_primitive.conf|2000000|activation=relu|1"
  "spread100_primitive_h96_gae0.9|configs/simple_spread_100_primitive.conf|2000000|gae_lambda=0.9|1"
  "spread100_primitive_h96_gae0.97|configs/simple_spread_100_primitive.conf|2000000|gae_lambda=0.97|1"
  "spread100_primitive_h96_gae0.99|configs/simple_spread_100_primitive.conf|2000000|gae_lambda=0.99|1"
  "spread100_primitive_h96_g0.85|configs/simple_spread_100_primitive.conf|2000000|gamma=0.85|1"
  "spread100_primitive_h96_g0.95|configs/simple_spread_100_primitive.conf|2000000|gamma=0.95|1"
  # the rest of primitive spread_100's share (62 runs): the axes above that the width-96
  # config had not had yet, ...
  "spread100_primitive_h96_tkl0.02|configs/simple_spread_100_primitive.conf|2000000|target_kl=0.02|1"
  "spread100_primitive_h96_gn0.5|configs/simple_spread_100_primitive.conf|2000000|max_grad_norm=0.5|1"
  "spread100_primitive_h96_gn1|configs/simple_spread_100_primitive.conf|2000000|max_grad_norm=1|1"
  "spread100_primitive_h96_agentid|configs/simple_spread_100_primitive.conf|2000000|actor_agent_id=true|1"
  "spread100_primitive_h96_nofn|configs/simple_spread_100_primitive.conf|2000000|feature_norm=false|1"
  "spread100_primitive_h96_time|configs/simple_spread_100_primitive.conf|2000000|observe_time=on|1"
  "spread100_primitive_h96_n16|configs/simple_spread_100_primitive.conf|2000000|num_envs=16|1"
  "spread100_primitive_h96_n4|configs/simple_spread_100_primitive.conf|2000000|num_envs=4|1"
  "spread100_primitive_h96_entlin|configs/simple_spread_100_primitive.conf|2000000|entropy_schedule=linear|1"
  "spread100_primitive_h96_lag2|configs/simple_spread_100_primitive.conf|2000000|max_policy_lag=2|1"
  "spread100_primitive_h96_novn|configs/simple_spread_100_primitive.conf|2000000|use_valuenorm=false|1"
  "spread100_primitive_h96_lrconst|configs/simple_spread_100_primitive.conf|2000000|lr_schedule=constant|1"
  # ... the loss and optimizer settings, the action parameterization (continuous forces), longer
  # and shorter updates, and the pairs of single-seed winners; then 3-seed checks of the four
  # single-seed runs that reached 0.7 soonest or ended highest (h96_clip0.1, h96_lr1.5e-3, h96_mb2,
  # h96_b2400: their entries above, no longer "|1"), and of the best of these (h96_huber1)
  "spread100_primitive_h96_adam1e-8|configs/simple_spread_100_primitive.conf|2000000|adam_eps=1e-8|1"
  "spread100_primitive_h96_noadvnorm|configs/simple_spread_100_primitive.conf|2000000|advantage_norm=false|1"
  "spread100_primitive_h96_noclipv|configs/simple_spread_100_primitive.conf|2000000|clip_value_loss=false|1"
  "spread100_primitive_h96_nohuber|configs/simple_spread_100_primitive.conf|2000000|use_huber=false|1"
  "spread100_primitive_h96_huber1|configs/simple_spread_100_primitive.conf|2000000|huber_delta=1"
  # huber_delta=1 again, 3 seeds with the machine alone (it had looked better over 3 x 1,000 episodes,
  # 0.944 against 0.943; these 0.940: not shipped)
  "spread100_primitive_h96_huber1_alone|configs/simple_spread_100_primitive.conf|2000000|huber_delta=1"
  "spread100_primitive_h96_vc0.5|configs/simple_spread_100_primitive.conf|2000000|value_loss_coef=0.5|1"
  "spread100_primitive_h96_vnb0.999|configs/simple_spread_100_primitive.conf|2000000|valuenorm_beta=0.999|1"
  "spread100_primitive_h96_sharedcritic|configs/simple_spread_100_primitive.conf|2000000|critic_per_agent=false|1"
  "spread100_primitive_h96_cont|configs/simple_spread_100_primitive.conf|2000000|continuous_actions=true|1"
  "spread100_primitive_h96_cont_lstd-1|configs/simple_spread_100_primitive.conf|2000000|continuous_actions=true log_std_init=-1|1"
  "spread100_primitive_h96_noboot|configs/simple_spread_100_primitive.conf|2000000|bootstrap_on_truncation=false|1"
  "spread100_primitive_h96_g0.99|configs/simple_spread_100_primitive.conf|2000000|gamma=0.99|1"
  "spread100_primitive_h96_gae0.8|configs/simple_spread_100_primitive.conf|2000000|gae_lambda=0.8|1"
  "spread100_primitive_h96_ent0.003|configs/simple_spread_100_primitive.conf|2000000|entropy_coef=0.003|1"
  "spread100_primitive_h96_lr5e-4|configs/simple_spread_100_primitive.conf|2000000|lr=5e-4 critic_lr=5e-4|1"
  "spread100_primitive_h96_lr3e-3|configs/simple_spread_100_primitive.conf|2000000|lr=3e-3 critic_lr=3e-3|1"
  "spread100_primitive_h96_b1200|configs/simple_spread_100_primitive.conf|2000000|batch_size=1200|1"
  "spread100_primitive_h96_b4800|configs/simple_spread_100_primitive.conf|2000000|batch_size=4800|1"
  "spread100_primitive_h96_e3|configs/simple_spread_100_primitive.conf|2000000|ppo_epochs=3|1"
  "spread100_primitive_h96_e20|configs/simple_spread_100_primitive.conf|2000000|ppo_epochs=20|1"
  "spread100_primitive_h96_mb8|configs/simple_spread_100_primitive.conf|2000000|num_minibatches=8|1"
  "spread100_primitive_h96_l1|configs/simple_spread_100_primitive.conf|2000000|layers=1|1"
  "spread100_primitive_w48|configs/simple_spread_100_primitive.conf|2000000|hidden=48|1"
  "spread100_primitive_w192|configs/simple_spread_100_primitive.conf|2000000|hidden=192|1"
  "spread100_primitive_h96_clip0.1_lr1.5e-3|configs/simple_spread_100_primitive.conf|2000000|clip=0.1 lr=1.5e-3 critic_lr=1.5e-3|1"
  "spread100_primitive_h96_clip0.1_b2400|configs/simple_spread_100_primitive.conf|2000000|clip=0.1 batch_size=2400|1"
  "spread100_primitive_h96_n12|configs/simple_spread_100_primitive.conf|2000000|num_envs=12|1"
  "spread100_primitive_h96_lag1|configs/simple_spread_100_primitive.conf|2000000|max_policy_lag=1|1"
  "spread100_primitive_h96_tkl0.01|configs/simple_spread_100_primitive.conf|2000000|target_kl=0.01|1"
  "spread100_primitive_h96_gn2|configs/simple_spread_100_primitive.conf|2000000|max_grad_norm=2|1"
  "spread100_primitive_h96_clip0.1_mb2|configs/simple_spread_100_primitive.conf|2000000|clip=0.1 num_minibatches=2|1"
  "spread100_primitive_h96_mb2_b3200|configs/simple_spread_100_primitive.conf|2000000|num_minibatches=2 batch_size=3200|1"
  "spread100_primitive_h96_lr1.5e-3_b2400|configs/simple_spread_100_primitive.conf|2000000|lr=1.5e-3 critic_lr=1.5e-3 batch_size=2400|1"
  "spread100_primitive_h96_g0.95_gae0.9|configs/simple_spread_100_primitive.conf|2000000|gamma=0.95 gae_lambda=0.9|1"
  "spread100_primitive_h96_ent0.02lin|configs/simple_spread_100_primitive.conf|2000000|entropy_coef=0.02 entropy_schedule=linear|1"
  "spread100_primitive_h96_e7_mb2|configs/simple_spread_100_primitive.conf|2000000|ppo_epochs=7 num_minibatches=2|1"
  "spread100_primitive_w128_clip0.1|configs/simple_spread_100_primitive.conf|2000000|hidden=128 clip=0.1|1"
  "spread100_primitive_h96_clip0.1_e15|configs/simple_spread_100_primitive.conf|2000000|clip=0.1 ppo_epochs=15|1"
  # the 25-step comm tasks: primitive variants, as many as macro got there in the long-horizon sweep
  "reference_primitive_lrlin|configs/simple_reference_primitive.conf|2000000|lr_schedule=linear hidden=64|1"
  "reference_primitive_h128|configs/simple_reference_primitive.conf|2000000|hidden=128"
  "reference_primitive_lr1e-3|configs/simple_reference_primitive.conf|2000000|lr=1e-3 critic_lr=1e-3 hidden=64|1"
  "reference_primitive_e10|configs/simple_reference_primitive.conf|2000000|ppo_epochs=10 hidden=64|1"
  "reference_primitive_ent0.005|configs/simple_reference_primitive.conf|2000000|entropy_coef=0.005 hidden=64|1"
  "speaker_listener_primitive_lrlin|configs/simple_speaker_listener_primitive.conf|2000000|lr_schedule=linear|1"
  "speaker_listener_primitive_h128|configs/simple_speaker_listener_primitive.conf|2000000|hidden=128|1"
  "speaker_listener_primitive_lr1e-3|configs/simple_speaker_listener_primitive.conf|2000000|lr=1e-3 critic_lr=1e-3|1"
  "speaker_listener_primitive_e10|configs/simple_speaker_listener_primitive.conf|2000000|ppo_epochs=10|1"
  "speaker_listener_primitive_ent0.005|configs/simple_speaker_listener_primitive.conf|2000000|entropy_coef=0.005|1"
  "speaker_listener_primitive_gae0.9|configs/simple_speaker_listener_primitive.conf|2000000|gae_lambda=0.9|1"
  "speaker_listener_primitive_b1600|configs/simple_speaker_listener_primitive.conf|2000000|batch_size=1600|1"
  "speaker_listener_primitive_g0.95|configs/simple_speaker_listener_primitive.conf|2000000|gamma=0.95|1"
  "speaker_listener_primitive_clip0.3|configs/simple_speaker_listener_primitive.conf|2000000|clip=0.3|1"
  "speaker_listener_primitive_n8|configs/simple_speaker_listener_primitive.conf|2000000|num_envs=8|1"
  "speaker_listener_primitive_mb2|configs/simple_speaker_listener_primitive.conf|2000000|num_minibatches=2|1"
  "speaker_listener_primitive_agentid|configs/simple_speaker_listener_primitive.conf|2000000|actor_agent_id=true|1"
)

[ "$history" -eq 1 ] && EXPERIMENTS+=("${HISTORY[@]}")
if [ "$long_horizon" -eq 1 ]; then
  EXPERIMENTS=("${LONG_HORIZON[@]}")
  [ "$runs_set" -eq 1 ] || runs=runs/long_horizon
fi
if [ "$report_only" -eq 0 ]; then
  for e in "${EXPERIMENTS[@]}"; do
    IFS='|' read -r name config budget extra max_seeds <<< "$e"
    if [ -n "$only" ] && [[ ",$only," != *",$name,"* ]]; then continue; fi
    steps=$(awk -v b="$budget" -v s="$scale" 'BEGIN { printf "%d", b * s }')
    n_seeds=$seeds
    [ -n "$max_seeds" ] && [ "$max_seeds" -lt "$n_seeds" ] && n_seeds=$max_seeds
    for ((s = 1; s <= n_seeds; s++)); do
      dir="$runs/$name/seed_$s"
      if [ -f "$dir/eval.json" ]; then
        if [ "$reuse_old" -eq 1 ] || [ "$(cat "$dir/binary.sha256" 2>/dev/null)" = "$bin_sha" ]; then
          echo "experiments: $dir done, skipped"; continue
        fi
        echo "experiments: $dir was made by another binary; training it again"
      fi
      rm -rf "$dir"
      mkdir -p "$(dirname "$dir")"
      echo "experiments: $name seed $s, $steps env steps -> $dir"
      # shellcheck disable=SC2086
      "$bin" train --workers "$workers" --config "$config" --run-dir "$dir" seed="$s" base_seed=$((s * 100000)) \
        env_steps="$steps" $extra > "$dir.log" 2>&1
      "$bin" eval --checkpoint "$dir" --episodes 100 --json 2> /dev/null | grep '^{' > "$dir/eval.json.tmp"
      mv "$dir/eval.json.tmp" "$dir/eval.json"
      echo "$bin_sha" > "$dir/binary.sha256"
    done
  done
fi

if [ "$long_horizon" -eq 1 ]; then
  MACMAPPO_BIN="$bin" python3 scripts/repro/long_horizon_report.py "$runs" docs/results_long_horizon.md docs/data/long_horizon_runs.json
  echo "experiments: report in docs/results_long_horizon.md"
  exit 0
fi

# plots first (the report lists them): task | experiments | metrics
PLOTS=(
  "spread|spread_macro spread_primitive|eval_team_return team_return macro_actions_per_episode"
  "reference|reference_macro reference_primitive|eval_team_return team_return macro_actions_per_episode"
  "speaker_listener|speaker_listener_macro speaker_listener_primitive|eval_return train_return"
  "simple|simple_macro simple_primitive|eval_return train_return"
  "spread_cost|spread_macro spread_macro_cost0.5 spread_macro_cost0.4_pid|eval_team_return collisions"
  "spread_lagrange|spread_macro_cost0.5 spread_macro_cost0.4_pid|lagrange_multiplier episode_cost"
)
for p in "${PLOTS[@]}"; do
  IFS='|' read -r task names metrics <<< "$p"
  dirs=()
  for n in $names; do for d in "$runs/$n"/seed_*; do [ -f "$d/eval.json" ] && dirs+=("$d"); done; done
  [ ${#dirs[@]} -gt 0 ] || continue
  for metric in $metrics; do
    "$bin" plot "${dirs[@]}" --metric "$metric" --x env_steps --out "docs/img/results_${task}_${metric}.png" \
      --title "$task: $metric" > /dev/null 2>&1 || echo "experiments: plot $task $metric failed" >&2
  done
done
python3 scripts/repro/results_report.py "$runs" docs/results.md docs/img docs/data/results_runs.json
echo "experiments: report in docs/results.md"
