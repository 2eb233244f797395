# Process start-up concerns shared by the three programs (no gRPC, no LibTorch,
# no Simbody): the OpenBLAS kernel choice before the library initialises, and
# naming how a child process ended, and the heap and RSS as metrics.
e2eaff_library(e2eaff_platform
  SOURCES openblas_core.cc exit_status.cc heap_usage.cc
  DEPS absl::strings)
