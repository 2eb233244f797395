# Runs the real e2eaffctl binary (built first via add_dependencies).
e2eaff_test(cli_test
  SOURCES e2eaffctl_test.cc
  DEPS e2eaff_geometry nlohmann_json::nlohmann_json
  LABELS cli
  TIMEOUT 300)
add_dependencies(cli_test e2eaffctl)
