# OpenBLAS kernel choice (decision function and the three real programs) and
# child-exit descriptions (issue 17, item 8), the heap sample.
e2eaff_test(platform_test
  SOURCES platform_test.cc
  DEPS e2eaff_platform
  LABELS platform
  TIMEOUT 120)
add_dependencies(platform_test e2eaff-server sim_worker e2eaffctl)
