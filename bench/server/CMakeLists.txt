e2eaff_executable(wire_size_bench SOURCES wire_size_bench.cc DEPS e2eaff_proto)
e2eaff_executable(query_bench SOURCES query_bench.cc DEPS e2eaff_proto CLI11::CLI11)
