e2eaff_test(learner_test
  SOURCES ops_networks_test.cc point_index_test.cc ppo_test.cc trainer_test.cc
  DEPS e2eaff_learner
  LABELS learner
  TIMEOUT 300)
