# macmappo::common — what actor and learner both need. No LibTorch in this target.
find_package(cppzmq REQUIRED)

macmappo_add_library(common
  check.cc
  codec.cc
  curve.cc
  kv.cc
  policy_config.cc
  policy_overrides.cc
  task_spec.cc
  transition.cc
  transport.cc
  weights_blob.cc
)
target_link_libraries(macmappo_common PUBLIC macmappo::proto PRIVATE cppzmq)

# macmappo::common_nets — the LibTorch networks (actor inference in workers, training in the
# learner). Only targets that need LibTorch link it.
macmappo_add_library(common_nets
  nets/networks.cc
  nets/policy_bank.cc
)
target_link_libraries(macmappo_common_nets PUBLIC macmappo::common ${TORCH_LIBRARIES})
