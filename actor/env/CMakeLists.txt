# macmappo::actor_env — MPE physics and the nine scenarios. No LibTorch, no sockets.
macmappo_add_library(actor_env
  env.cc
  golden.cc
  numpy_rng.cc
  scenario.cc
  scenario_util.cc
  scenarios_competitive.cc
  scenarios_cooperative.cc
  vec_env.cc
  world.cc
)
# bit-exact float math with the reference (SPEC §9.2): no fused multiply-add, no fast-math
target_compile_options(macmappo_actor_env PRIVATE -ffp-contract=off -fno-fast-math)
target_link_libraries(macmappo_actor_env PUBLIC macmappo::common PRIVATE nlohmann_json::nlohmann_json)
