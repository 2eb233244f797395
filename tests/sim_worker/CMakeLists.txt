e2eaff_test(sim_worker_test
  SOURCES sim_worker_test.cc
  DEPS e2eaff_sim e2eaff_worker e2eaff_assets e2eaff_episode_diagnostics urdfdom::urdfdom_model
  LABELS sim
  TIMEOUT 300)
