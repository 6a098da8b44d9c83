# macmappo::actor_worker — the rollout loop with batched LibTorch inference.
macmappo_add_library(actor_worker
  rollout_worker.cc
  worker_process.cc
)
target_link_libraries(macmappo_actor_worker
  PUBLIC macmappo::actor_macro macmappo::common_nets
  PRIVATE macmappo::actor_overrides spdlog::spdlog)
