e2eaff_test(sim_worker_test
  SOURCES sim_worker_test.cc
  DEPS e2eaff_sim
  LABELS sim
  TIMEOUT 300)
e2eaff_executable(sim_probe SOURCES probe.cc DEPS e2eaff_sim)
