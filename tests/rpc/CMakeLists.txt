# rpc/ helpers without processes: the bounded echo of ids in error messages.
e2eaff_test(rpc_unit_test
  SOURCES echo_test.cc
  DEPS e2eaff_rpc
  LABELS rpc
  TIMEOUT 60)
