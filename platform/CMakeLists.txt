# Process start-up concerns shared by the three programs (no gRPC, no LibTorch,
# no Simbody): the OpenBLAS kernel choice before the library initialises, and
# naming how a child process ended, the heap and RSS as metrics, and Abseil's
# debug-only mutex deadlock detector switched off.
e2eaff_library(e2eaff_platform
  SOURCES openblas_core.cc exit_status.cc heap_usage.cc mutex_checks.cc
  DEPS absl::strings absl::synchronization)
