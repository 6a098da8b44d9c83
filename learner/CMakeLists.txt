add_subdirectory(nets)

# macmappo::learner_core — returns, advantages, ValueNorm, fleet pacing, the worker registry, the
# group's configuration and the run's record (metrics.csv and TensorBoard, the progress line, the
# episodes' figures). No LibTorch (fast to build and test; what these include cannot pull it in).
macmappo_add_library(learner_core
  config.cc
  episode_figures.cc
  event_writer.cc
  fleet_pacer.cc
  gae.cc
  group_config.cc
  progress.cc
  run_record.cc
  value_norm.cc
  worker_registry.cc
)
target_link_libraries(macmappo_learner_core PUBLIC macmappo::common PRIVATE spdlog::spdlog)

# macmappo::learner — the PPO update, checkpoints (LibTorch).
macmappo_add_library(learner
  batch_agreement.cc
  checkpoint.cc
  flat_adam.cc
  group.cc
  group_auth.cc
  learner.cc
  minibatch_steps.cc
  ppo_loss.cc
  server.cc
  update_batch.cc
  update_statistics.cc
)
# libsodium: the learner group's HMAC-SHA256 proofs of its shared secret (group_auth.cc)
find_package(PkgConfig REQUIRED)
pkg_check_modules(SODIUM REQUIRED IMPORTED_TARGET libsodium)
target_link_libraries(macmappo_learner
  PUBLIC macmappo::learner_core macmappo::learner_nets
  PRIVATE nlohmann_json::nlohmann_json spdlog::spdlog PkgConfig::SODIUM)
# group.cc includes c10d's ProcessGroupGloo, declared only with USE_C10D_GLOO (libgloo-dev)
set_source_files_properties(group.cc PROPERTIES COMPILE_DEFINITIONS USE_C10D_GLOO)
# the fused Adam loop: `omp simd` vectorizes it (no OpenMP runtime); its sqrt needs no errno
set_source_files_properties(flat_adam.cc PROPERTIES COMPILE_OPTIONS "-fopenmp-simd;-fno-math-errno")
