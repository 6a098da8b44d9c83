# macmappo::common — what actor and learner both need. No LibTorch in this target.
macmappo_add_library(common
  check.cc
  kv.cc
  task_spec.cc
  transition.cc
)
