e2eaff_executable(query_probe SOURCES query_probe.cc DEPS e2eaff_proto CLI11::CLI11)
