e2eaff_executable(mutex_bench SOURCES mutex_bench.cc DEPS absl::synchronization)
