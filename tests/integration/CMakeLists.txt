# Integration tests: real e2eaff-server / sim_worker / e2eaffctl processes over
# loopback gRPC. They need the executables built first.
add_library(e2eaff_test_harness STATIC process.cc server_harness.cc netns.cc)
target_link_libraries(e2eaff_test_harness PUBLIC e2eaff_rpc e2eaff_proto nlohmann_json::nlohmann_json GTest::gtest)

foreach(t training_faults security evaluation multihost)
  e2eaff_test(${t}_test SOURCES ${t}_test.cc DEPS e2eaff_test_harness LABELS integration TIMEOUT 900)
  add_dependencies(${t}_test e2eaff-server sim_worker e2eaffctl)
endforeach()
# The multi-host test skips (reported as skipped by CTest) where network
# namespaces cannot be created.
set_tests_properties(multihost_test PROPERTIES SKIP_REGULAR_EXPRESSION "\\[  SKIPPED \\]")

# Affordance queries and the e2eaffctl commands that use them (issue 6).
e2eaff_test(query_test SOURCES query_test.cc DEPS e2eaff_test_harness e2eaff_geometry ZLIB::ZLIB
            LABELS integration TIMEOUT 600)
add_dependencies(query_test e2eaff-server e2eaffctl)

# The HTTP front: JSON API, /metrics, token, and the page in headless
# Chromium (skipped where chromium or dashboard/node_modules is missing).
e2eaff_test(dashboard_test SOURCES dashboard_test.cc DEPS e2eaff_test_harness PkgConfig::HTTPLIB
            LABELS integration TIMEOUT 600)
add_dependencies(dashboard_test e2eaff-server sim_worker e2eaffctl)
