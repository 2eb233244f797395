e2eaff_executable(learner_bench SOURCES learner_bench.cc DEPS e2eaff_learner)
