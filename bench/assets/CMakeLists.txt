# Assets benchmarks (print measured figures; not tests).
e2eaff_executable(canonical_cloud_bench
  SOURCES canonical_cloud_bench.cc
  DEPS e2eaff_assets e2eaff_geometry)
