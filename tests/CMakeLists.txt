macmappo_add_test(actor_env_test
  SOURCES
    actor/env/golden_test.cc
  LIBS macmappo::actor_env)
