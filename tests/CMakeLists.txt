# One test binary per library; every test registers through macmappo_add_test.
macmappo_add_test(actor_env_test
  SOURCES
    actor/env/env_test.cc
    actor/env/golden_test.cc
    actor/env/numpy_rng_test.cc
  LIBS macmappo::actor_env nlohmann_json::nlohmann_json)

# the CLI driven from outside, as a user runs it (tests/cli_test_util.h)
macmappo_add_test(cli_test
  SOURCES
    actor/cli/env_commands_test.cc
    actor/cli/macro_commands_test.cc
    app/plot_command_test.cc
    app/render_command_test.cc
    app/run_commands_test.cc
    deploy/compose_test.cc
  LIBS macmappo::common nlohmann_json::nlohmann_json
  LABELS cli)
add_dependencies(cli_test macmappo)

macmappo_add_test(actor_macro_test
  SOURCES
    actor/macro/controller_test.cc
    actor/macro/macro_env_test.cc
    actor/worker/rollout_worker_test.cc
  LIBS macmappo::actor_macro macmappo::actor_worker nlohmann_json::nlohmann_json)

macmappo_add_test(learner_core_test
  SOURCES
    learner/episode_figures_test.cc
    learner/event_writer_test.cc
    learner/fleet_pacer_test.cc
    learner/gae_test.cc
    learner/progress_test.cc
    learner/run_record_test.cc
    learner/worker_registry_test.cc
  LIBS macmappo::learner_core)

macmappo_add_test(learner_test
  SOURCES
    learner/nets/networks_test.cc
    common/policy/eigen_actor_vs_torch_test.cc
    learner/group_test.cc
    learner/nets/act_norm_test.cc
    learner/nets/critic_ensemble_test.cc
    learner/learner_test.cc
    learner/learner_wiring_test.cc
    learner/learning_test.cc
    learner/batch_agreement_test.cc
    learner/update_batch_test.cc
    learner/update_statistics_test.cc
  LIBS macmappo::learner macmappo::actor_worker nlohmann_json::nlohmann_json
  LABELS torch)

macmappo_add_test(common_test
  SOURCES
    common/codec_test.cc
    common/curve_test.cc
    common/transport_test.cc
    common/weights_blob_test.cc
  LIBS macmappo::common)

macmappo_add_test(common_policy_test
  SOURCES
    common/policy/eigen_actor_test.cc
  LIBS macmappo::common_policy)

macmappo_add_test(runtime_test
  SOURCES
    runtime/fleet_runtime_test.cc
    runtime/group_runtime_test.cc
    runtime/runtime_test.cc
  LIBS macmappo::common macmappo::actor_macro nlohmann_json::nlohmann_json
  LABELS runtime)
add_dependencies(runtime_test macmappo)

macmappo_add_test(slurm_test
  SOURCES
    slurm/slurm_test.cc
  LIBS macmappo::common nlohmann_json::nlohmann_json
  LABELS slurm)
add_dependencies(slurm_test macmappo)
